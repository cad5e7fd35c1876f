"""A trained run's summary (summary.json): configuration, regression, counts, rounds, timing."""

from __future__ import annotations

import math

import numpy as np
from sail_agent.core import Phase

from sail_bringup.exp_config import ExperimentConfig
from sail_bringup.exp_files import CHECKPOINT_NAME, CSV_NAME, TRACKS_NAME
from sail_bringup.exp_loop import C_CONTACTS, C_ROUNDS, C_STALLS, C_TARGETS, FrameLoop

PAPER_TEACHER_ROUND_STEPS = (1424.8, 36.1)


def _regression(rows: np.ndarray) -> dict | None:
    from scipy.stats import linregress

    if len(rows) < 2:
        return None
    fit = linregress(rows[:, 0], rows[:, 1])
    return {"slope": float(fit.slope), "intercept": float(fit.intercept), "rvalue": float(fit.rvalue),
            "stderr": float(fit.stderr), "windows": len(rows)}


def run_summary(config: ExperimentConfig, loop: FrameLoop, wall_time_s: float, resumed_from_step: int | None,
                evaluation: dict | None = None) -> dict:
    """The summary of a trained run, as summary.json holds it."""
    rows = loop.agent.measurements.summed_reward
    boats = config.trainer.boats
    steps = loop.agent.step_count
    boat_steps = steps * len(boats)
    return {
        "run": config.run_name,
        "status": "trained",
        "config": config.as_dict(),
        "steps": steps,
        "boat_steps": boat_steps,
        "regression": _regression(rows),
        "summed_reward": {"windows": len(rows), "every_steps": config.agent.measure_every_steps,
                          "total": float(rows[:, 1].sum()) if len(rows) else 0.0},
        "per_boat": {name: {"targets": int(loop.counts[C_TARGETS, b]), "rounds": int(loop.counts[C_ROUNDS, b]),
                            "boundary_contacts": int(loop.counts[C_CONTACTS, b]),
                            "stalls": int(loop.counts[C_STALLS, b])} for b, name in enumerate(boats)},
        "teacher_round_steps": teacher_round_steps(loop),
        "paper_teacher_round_steps": {"mean": PAPER_TEACHER_ROUND_STEPS[0], "std": PAPER_TEACHER_ROUND_STEPS[1]},
        "phases": [{"step": h.step, "from": h.previous.value, "to": h.phase.value, "reason": h.reason}
                   for h in loop.agent.schedule.history],
        "final_phase": loop.agent.phase.value,
        "wall_time_s": wall_time_s,
        "boat_steps_per_s": boat_steps / wall_time_s if wall_time_s > 0 else None,
        "resumed_from_step": resumed_from_step,
        "evaluation": evaluation,
        "takeover": None if loop.takeover is None else {"takeovers": loop.takeover.takeovers,
                                                        "frames_in_control": loop.takeover.frames_in_control},
        "files": {"csv": CSV_NAME, "checkpoint": CHECKPOINT_NAME, "tracks": TRACKS_NAME},
    }


def _anchor_intervals(history) -> list[tuple[float, float]]:
    anchors, start = [], None
    for h in history:
        if h.phase is Phase.ANCHOR:
            start = h.step
        elif start is not None:
            anchors.append((start, h.step))
            start = None
    if start is not None:
        anchors.append((start, math.inf))
    return anchors


def teacher_round_steps(loop: FrameLoop) -> dict:
    """Frames per teacher round during training, leaving out rounds an anchor phase interrupted."""
    ends = [frame for frame, boat, _ in loop.round_log if boat == loop.teacher]
    anchors = _anchor_intervals(loop.agent.schedule.history)
    durations = [end - begin for begin, end in zip([0, *ends[:-1]], ends, strict=True)
                 if not any(a < end and begin < b for a, b in anchors)]
    d = np.array(durations, dtype=np.float64)
    return {"rounds": len(d), "mean": float(d.mean()) if len(d) else None,
            "std": float(d.std(ddof=1)) if len(d) > 1 else None}
