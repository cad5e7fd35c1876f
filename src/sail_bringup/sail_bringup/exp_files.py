"""The files of a run folder: their names, and the writes that add an evaluation to a trained run.

The resume file ``run_state.npz`` (beside the agent checkpoint, holding everything a run needs to go
on bit for bit) is written and read by ``exp_resume``; a corrupt, foreign, crafted or mismatched one is
refused with ``RunStateError``.
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path

import numpy as np
from sail_agent.core.checkpoint import remove_stale_temporaries, write_atomic

CHECKPOINT_NAME = "checkpoint.npz"
RUN_STATE_NAME = "run_state.npz"
CSV_NAME = "summed_reward.csv"
SUMMARY_NAME = "summary.json"
TRACKS_NAME = "tracks.npz"
CURVE_CHECKPOINT_NAME = ".curve_checkpoint.npz"  # the agent copy a learning-curve point evaluates


class RunStateError(RuntimeError):
    """A resume file that cannot be used; the message names the file and the problem."""


def remove_stale_files(folder: Path) -> None:
    """Delete what a killed run left in its folder: the temporary files of its atomic writes and the agent
    copy of a learning-curve point. Only a run's start calls it: then nothing writes there."""
    for name in (CHECKPOINT_NAME, RUN_STATE_NAME, CSV_NAME, SUMMARY_NAME, TRACKS_NAME, CURVE_CHECKPOINT_NAME):
        remove_stale_temporaries(folder / name)
    (folder / CURVE_CHECKPOINT_NAME).unlink(missing_ok=True)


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
