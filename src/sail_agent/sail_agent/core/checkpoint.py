"""One versioned checkpoint file per run: an uncompressed .npz with a JSON header and a SHA-256.

Layout: ``header`` (uint8, UTF-8 JSON: format name, version, every AgentConfig
value, the world's among them, boats, state size, step, schedule counters, the RNG's
bit-generator state), the arrays of the agent (Q, generators, recorded states while still
recording, per-boat transition memory, measurements so far) and ``sha256``, the
digest of the header and of every array's name, dtype, shape and bytes in name
order. Writing is atomic: a temporary file in the same directory, flushed and
fsynced, renamed over the target, then the directory fsynced, so a crash leaves
either the old or the new file (and at worst a temporary file, which
``remove_stale_temporaries`` deletes when a run starts). Reading refuses (``CheckpointError``
subclasses, naming the problem) truncated or corrupt files, foreign files, newer versions
and files that do not match the expected run; it never writes. The SHA-256 only tells an
intact file from a damaged one (anybody can recompute it), so readers check every field
before use (``checkpoint_fields``); the container holds plain arrays only: every member
is an uncompressed .npy of a dtype without objects whose declared size is what the member
holds, read with pickles disallowed. The same container, under another format name, is
sail-experiment's resume file.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from pathlib import Path
import re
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


class CheckpointInvalid(CheckpointError):
    """An intact file (its SHA-256 holds) with a field this code never writes: missing, of another shape or
    dtype, out of range or not finite."""


def _digest(header_bytes: bytes, arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256(header_bytes)
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _temporary_pattern(name: str) -> re.Pattern:
    """The names ``write_atomic`` gives its temporary files for a target called ``name`` (mkstemp: 8 letters)."""
    return re.compile(rf"\.{re.escape(name)}\.[A-Za-z0-9_]{{8}}\.tmp")


def remove_stale_temporaries(path: str | os.PathLike) -> list[Path]:
    """Delete the temporary files that ``write_atomic`` left beside ``path`` when killed mid-write; the removed.

    Only a run's start calls it: then no write of that file can be under way."""
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    pattern = _temporary_pattern(path.name)
    removed = []
    try:
        entries = list(os.scandir(directory))
    except OSError:
        return removed  # no folder yet: nothing was left in it
    for entry in entries:
        if pattern.fullmatch(entry.name) and entry.is_file(follow_symlinks=False):
            try:
                os.unlink(entry.path)
                removed.append(Path(entry.path))
            except FileNotFoundError:
                pass
    return removed


def write_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write bytes to ``path`` atomically: a temp file in the same folder, fsync, rename, fsync the folder.

    A reader sees the old file or the new one, never a part; a failed write removes its temporary file."""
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


def encode_checkpoint(header: dict, arrays: dict[str, np.ndarray], format_name: str = FORMAT,
                      version: int = VERSION) -> bytes:
    """The file's bytes: ``header`` (with the format name and version) and ``arrays``, with their SHA-256."""
    header = {"format": format_name, "version": version, **header}
    header_bytes = json.dumps(header, sort_keys=True, allow_nan=False).encode()
    payload = {name: np.ascontiguousarray(a) for name, a in arrays.items()}
    digest = _digest(header_bytes, payload)
    buffer = io.BytesIO()
    np.savez(buffer, header=np.frombuffer(header_bytes, dtype=np.uint8),
             sha256=np.frombuffer(digest.encode(), dtype=np.uint8), **payload)
    return buffer.getvalue()


def write_checkpoint(path: str | os.PathLike, header: dict, arrays: dict[str, np.ndarray]) -> None:
    """Write ``header`` and ``arrays`` to ``path`` atomically (temp file, fsync, rename, fsync dir)."""
    write_atomic(path, encode_checkpoint(header, arrays))


def _read_member(archive: zipfile.ZipFile, info: zipfile.ZipInfo, label) -> np.ndarray:
    """One member as an array, after checking that it is a plain .npy that holds exactly what it declares."""
    if info.compress_type != zipfile.ZIP_STORED:
        raise CheckpointCorrupt(f"{label}: entry {info.filename!r} is compressed (checkpoints are written stored)")
    with archive.open(info) as f:
        version = np.lib.format.read_magic(f)
        if version not in ((1, 0), (2, 0)):
            raise ValueError(f"npy format version {version}")
        read_header = np.lib.format.read_array_header_1_0 if version == (1, 0) else \
            np.lib.format.read_array_header_2_0
        shape, _, dtype = read_header(f)
        if dtype.hasobject or dtype.fields is not None or dtype.subdtype is not None:
            raise CheckpointCorrupt(f"{label}: entry {info.filename!r} has dtype {dtype}, not a plain number type")
        if f.tell() + int(np.prod(shape, dtype=object)) * dtype.itemsize != info.file_size:
            raise CheckpointCorrupt(f"{label}: entry {info.filename!r} declares shape {shape} of {dtype}, "
                                    f"which is not the {info.file_size} bytes it holds")
        f.seek(0)
        return np.lib.format.read_array(f, allow_pickle=False)


def _read_members(source, label) -> dict[str, np.ndarray]:
    with zipfile.ZipFile(io.BytesIO(source) if isinstance(source, bytes) else source) as archive:
        contents = {}
        for info in archive.infolist():
            name = info.filename[:-4] if info.filename.endswith(".npy") else None
            if name is None or name in contents:
                raise CheckpointForeign(f"{label}: entry {info.filename!r} is not an array of a {FORMAT} file")
            contents[name] = _read_member(archive, info, label)
        return contents


def _no_constant(name: str):
    raise ValueError(f"{name} is not a number JSON allows")


def read_checkpoint(source: str | os.PathLike | bytes, label=None, format_name: str = FORMAT,
                    version: int = VERSION) -> tuple[dict, dict[str, np.ndarray]]:
    """The header and arrays of a checkpoint (a file, or its bytes, called ``label`` in messages);
    CheckpointError if it is unusable."""
    label = label if label is not None else source
    if not isinstance(source, bytes):
        source = Path(source)
        if not source.is_file():
            raise FileNotFoundError(f"no checkpoint at {source}")
    try:
        contents = _read_members(source, label)
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError, NotImplementedError) as exc:
        raise CheckpointCorrupt(f"{label}: not a readable {format_name} file (truncated, corrupt or not an .npz): "
                                f"{exc}") from exc
    if "header" not in contents or "sha256" not in contents:
        raise CheckpointForeign(f"{label}: not a {format_name} file (no header/sha256 entries)")
    header_bytes = contents.pop("header").tobytes()
    stored_digest = contents.pop("sha256").tobytes().decode(errors="replace")
    try:
        header = json.loads(header_bytes, parse_constant=_no_constant)
    except (ValueError, RecursionError) as exc:
        raise CheckpointCorrupt(f"{label}: header is not valid JSON: {exc}") from exc
    if not isinstance(header, dict) or header.get("format") != format_name:
        found = header.get("format") if isinstance(header, dict) else None
        raise CheckpointForeign(f"{label}: format {found!r} is not {format_name!r}")
    if header.get("version") != version:
        raise CheckpointForeign(f"{label}: format version {header.get('version')!r}, this code reads {version}")
    if _digest(header_bytes, contents) != stored_digest:
        raise CheckpointCorrupt(f"{label}: SHA-256 mismatch, the file is corrupt")
    return header, contents


def check_expectations(path, header: dict, saved_config, config=None, boat_names=None, teacher_boats=None,
                       state_size=None) -> None:
    """Raise CheckpointMismatch naming every expectation the checkpoint does not meet, with both values."""
    problems = []
    if state_size is not None and int(state_size) != header["state_size"]:
        problems.append(f"state size {header['state_size']} in the file, {state_size} expected")
    if boat_names is not None and list(boat_names) != header["boat_names"]:
        problems.append(f"boats {header['boat_names']} in the file, {list(boat_names)} expected "
                        "(other boats only to evaluate)")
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
