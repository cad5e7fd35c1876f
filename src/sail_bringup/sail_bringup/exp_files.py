"""The files of a run folder: their names, atomic writes, and the resume file.

Resume: ``run_state.pkl`` beside the agent checkpoint holds everything a run needs to go
on bit for bit: the World and Autopilot objects, the agent's own checkpoint bytes (its
official format, restored with ``SharedAgent.load``), the trainer's counters and the last
rewards. It is one file, written atomically (temp, fsync, rename, fsync dir), with a
format name, a version and a SHA-256 of the payload; a corrupt, foreign or mismatched
file is refused with ``RunStateError``.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from pathlib import Path
import pickle
import tempfile

import numpy as np
from sail_agent.core import SharedAgent
from sail_agent.core.checkpoint import write_atomic

from sail_bringup.exp_config import ExperimentConfig
from sail_bringup.exp_loop import FrameLoop

RUN_STATE_FORMAT = "sail_bringup.run_state"
RUN_STATE_VERSION = 1
RUN_STATE_MAGIC = b"SAILRUNSTATE\n"
CHECKPOINT_NAME = "checkpoint.npz"
RUN_STATE_NAME = "run_state.pkl"
CSV_NAME = "summed_reward.csv"
SUMMARY_NAME = "summary.json"
TRACKS_NAME = "tracks.npz"
CURVE_CHECKPOINT_NAME = ".curve_checkpoint.npz"  # the agent copy a learning-curve point evaluates


class RunStateError(RuntimeError):
    """A resume file that cannot be used; the message names the file and the problem."""


def _agent_checkpoint_bytes(agent: SharedAgent, folder: Path) -> bytes:
    fd, tmp = tempfile.mkstemp(prefix=".agent.", suffix=".npz", dir=folder)
    os.close(fd)
    try:
        agent.save(tmp)
        return Path(tmp).read_bytes()
    finally:
        Path(tmp).unlink(missing_ok=True)


def _agent_from_bytes(data: bytes, config: ExperimentConfig, folder: Path, state_size: int) -> SharedAgent:
    fd, tmp = tempfile.mkstemp(prefix=".agent.", suffix=".npz", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        return SharedAgent.load(tmp, config.agent, config.trainer.boats, config.trainer.teacher_boats, state_size)
    finally:
        Path(tmp).unlink(missing_ok=True)


def write_npz(path: Path, **arrays) -> None:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    write_atomic(path, buffer.getvalue())


def attach_evaluation(folder: str | os.PathLike, evaluation: dict) -> dict:
    """Put an evaluation into a trained run's summary.json (and its first round's track into tracks.npz)."""
    folder = Path(folder)
    evaluation = dict(evaluation)
    track = evaluation.pop("_track", None)
    if track is not None:
        with np.load(folder / TRACKS_NAME) as npz:
            arrays = {name: npz[name] for name in npz.files}
        arrays["evaluation"] = track
        arrays["evaluation_every_steps"] = evaluation["track_every_steps"]
        write_npz(folder / TRACKS_NAME, **arrays)
    summary = json.loads((folder / SUMMARY_NAME).read_text())
    summary["evaluation"] = evaluation
    summary["config"]["trainer"].update(evaluation["settings"])
    write_atomic(folder / SUMMARY_NAME, json.dumps(summary, indent=2).encode())
    return summary




def save_run_state(folder: Path, config: ExperimentConfig, loop: FrameLoop, track: np.ndarray,
                   wall_time_s: float, curve: list[dict]) -> None:
    """Write run_state.pkl (world, teacher, agent, counters) atomically, with a SHA-256."""
    payload = pickle.dumps({
        "format": RUN_STATE_FORMAT, "version": RUN_STATE_VERSION, "config": config.as_dict(),
        "step": loop.agent.step_count, "world": loop.world, "autopilot": loop.autopilot,
        "agent_checkpoint": _agent_checkpoint_bytes(loop.agent, folder), "rewards": loop.rewards,
        "counts": loop.counts, "round_log": loop.round_log, "frame": loop.frame,
        "anchoring_known": loop.anchoring_known, "track": track, "wall_time_s": wall_time_s, "curve": curve,
    }, protocol=pickle.HIGHEST_PROTOCOL)
    digest = hashlib.sha256(payload).hexdigest().encode()
    write_atomic(folder / RUN_STATE_NAME, RUN_STATE_MAGIC + digest + b"\n" + payload)


def _read_run_state(path: Path) -> dict:
    data = path.read_bytes()
    head = len(RUN_STATE_MAGIC)
    if not data.startswith(RUN_STATE_MAGIC):
        raise RunStateError(f"{path}: not a {RUN_STATE_FORMAT} file (wrong magic); delete it to start afresh")
    digest, payload = data[head:head + 64], data[head + 65:]
    if len(data) < head + 65 or hashlib.sha256(payload).hexdigest().encode() != digest:
        raise RunStateError(f"{path}: SHA-256 mismatch, the resume file is corrupt or truncated; "
                            "delete it to start the run afresh")
    try:
        state = pickle.loads(payload)
    except Exception as exc:  # any unpickling failure means an unusable file
        raise RunStateError(f"{path}: cannot be read ({exc}); delete it to start afresh") from exc
    if state.get("format") != RUN_STATE_FORMAT or state.get("version") != RUN_STATE_VERSION:
        raise RunStateError(f"{path}: format {state.get('format')!r} version {state.get('version')!r}, "
                            f"this code reads {RUN_STATE_FORMAT!r} version {RUN_STATE_VERSION}")
    return state


def load_run_state(path: Path, config: ExperimentConfig, state_size: int,
                   track: np.ndarray) -> tuple[FrameLoop, float, list[dict]]:
    """The FrameLoop a resume file holds (``track`` filled in place), the run's wall time and learning curve."""
    state = _read_run_state(path)
    differences = config.training_differences(ExperimentConfig.from_dict(state["config"]))
    if differences:
        raise RunStateError(f"{path}: the interrupted run was configured differently: "
                            + "; ".join(differences) + " (use another --out, or delete the run folder)")
    agent = _agent_from_bytes(state["agent_checkpoint"], config, path.parent, state_size)
    if agent.step_count != state["step"]:
        raise RunStateError(f"{path}: agent at step {agent.step_count}, run state at {state['step']}")
    loop = FrameLoop(config, state["world"], agent, state["autopilot"], state["rewards"])
    loop.counts[:] = state["counts"]
    loop.round_log = list(state["round_log"])
    loop.frame = state["frame"]
    loop.anchoring_known = state["anchoring_known"]
    if state["track"].shape == track.shape:
        track[:] = state["track"]
    return loop, float(state["wall_time_s"]), list(state.get("curve", []))
