"""One versioned checkpoint file per run: an uncompressed .npz with a JSON header and a SHA-256.

Layout: ``header`` (uint8, UTF-8 JSON: format name, version, every AgentConfig
value, the world's among them, boats, state size, step, schedule counters, the RNG's
bit-generator state), the arrays of the agent (Q, generators, recorded states while still
recording, per-boat transition memory, measurements so far) and ``sha256``, the
digest of the header and of every array's name, dtype, shape and bytes in name
order. Writing is atomic: a temporary file in the same directory, flushed and
fsynced, renamed over the target, then the directory fsynced, so a crash leaves
either the old or the new file. Reading refuses (``CheckpointError`` subclasses,
naming the problem) truncated or corrupt files, foreign files, newer versions and
files that do not match the expected run; it never writes.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from pathlib import Path
import tempfile
import zipfile

import numpy as np

from sail_agent.core.config import WORLD_FIELDS

FORMAT = "sail_agent.checkpoint"
VERSION = 2
# Config values that may differ between a checkpoint and the run resuming it.
MAY_DIFFER_ON_RESUME = ("evaluate", "total_steps")


class CheckpointError(Exception):
    """A checkpoint cannot be used; the message names the file and the problem."""


class CheckpointCorrupt(CheckpointError):
    """Truncated, unreadable or failing its checksum."""


class CheckpointForeign(CheckpointError):
    """Not a sail_agent checkpoint, or of a newer format version."""


class CheckpointMismatch(CheckpointError):
    """A valid checkpoint of a different run (other m, state size, boats, parameters or world)."""


def _digest(header_bytes: bytes, arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256(header_bytes)
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def write_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write bytes to ``path`` atomically: a temp file in the same folder, fsync, rename, fsync the folder.

    A reader sees the old file or the new one, never a part; a crash leaves no partial file behind."""
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    directory.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fchmod(f.fileno(), 0o644)  # mkstemp makes 0600; results are for everybody to read
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    dir_fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def write_checkpoint(path: str | os.PathLike, header: dict, arrays: dict[str, np.ndarray]) -> None:
    """Write ``header`` and ``arrays`` to ``path`` atomically (temp file, fsync, rename, fsync dir)."""
    path = Path(path)
    header = {"format": FORMAT, "version": VERSION, **header}
    header_bytes = json.dumps(header, sort_keys=True).encode()
    payload = {name: np.ascontiguousarray(a) for name, a in arrays.items()}
    digest = _digest(header_bytes, payload)
    buffer = io.BytesIO()
    np.savez(buffer, header=np.frombuffer(header_bytes, dtype=np.uint8),
             sha256=np.frombuffer(digest.encode(), dtype=np.uint8), **payload)
    write_atomic(path, buffer.getvalue())


def read_checkpoint(path: str | os.PathLike) -> tuple[dict, dict[str, np.ndarray]]:
    """The header and arrays of a checkpoint; CheckpointError if it is unusable."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint at {path}")
    try:
        with np.load(path, allow_pickle=False) as npz:
            contents = {name: npz[name] for name in npz.files}
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError) as exc:
        raise CheckpointCorrupt(f"{path}: not a readable checkpoint (truncated or not an .npz): {exc}") from exc
    if "header" not in contents or "sha256" not in contents:
        raise CheckpointForeign(f"{path}: not a {FORMAT} file (no header/sha256 entries)")
    header_bytes = contents.pop("header").tobytes()
    stored_digest = contents.pop("sha256").tobytes().decode(errors="replace")
    try:
        header = json.loads(header_bytes)
    except ValueError as exc:
        raise CheckpointCorrupt(f"{path}: header is not valid JSON: {exc}") from exc
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        found = header.get("format") if isinstance(header, dict) else None
        raise CheckpointForeign(f"{path}: format {found!r} is not {FORMAT!r}")
    if header.get("version") != VERSION:
        raise CheckpointForeign(f"{path}: format version {header.get('version')!r}, this code reads {VERSION}")
    if _digest(header_bytes, contents) != stored_digest:
        raise CheckpointCorrupt(f"{path}: SHA-256 mismatch, the file is corrupt")
    return header, contents


def check_expectations(path, header: dict, saved_config, config=None, boat_names=None, teacher_boats=None,
                       state_size=None) -> None:
    """Raise CheckpointMismatch naming every expectation the checkpoint does not meet, with both values."""
    problems = []
    if state_size is not None and int(state_size) != header["state_size"]:
        problems.append(f"state size {header['state_size']} in the file, {state_size} expected")
    if boat_names is not None and list(boat_names) != header["boat_names"]:
        problems.append(f"boats {header['boat_names']} in the file, {list(boat_names)} expected")
    if teacher_boats is not None and list(teacher_boats) != header["teacher_boats"]:
        problems.append(f"teacher boats {header['teacher_boats']} in the file, {list(teacher_boats)} expected")
    if config is not None:
        problems += _config_differences(config.as_dict(), saved_config.as_dict())
    if problems:
        raise CheckpointMismatch(f"{path}: checkpoint does not match this run: " + "; ".join(problems))


def _config_differences(ours: dict, theirs: dict) -> list[str]:
    problems, world = [], []
    for name, value in ours.items():
        if name in MAY_DIFFER_ON_RESUME or value == theirs.get(name) or (name in WORLD_FIELDS and value is None):
            continue  # a config not yet in a world expects nothing of the world
        if name in WORLD_FIELDS:
            world.append(f"{name} = {theirs.get(name)!r} in the file, {value!r} in this world")
        else:
            problems.append(f"{name} = {theirs.get(name)!r} in the file, {value!r} expected")
    if world:
        problems.append("trained in another world: " + ", ".join(world))
    return problems
