"""The headless trainer: one run of the paper's procedure on the cores the nodes use, in one process.

``Trainer(config, folder)`` trains up to ``total_steps`` frames with a ``FrameLoop``
(``exp_loop``), writing a resume file every ``checkpoint_every_steps`` frames and on request
(``exp_files``), and resumes from one bit for bit; ``write_results`` writes the run folder
(checkpoint, summed-reward CSV, tracks, summary.json last, since it marks the run trained). With
``curve_rounds``, every ``curve_every_steps`` frames a copy of the agent that does not learn sails
that many greedy rounds: the learning curve in summary.json. With ``teacher_bag`` the teacher's frames come
from that bag (exp_teacher_bag); ``close`` closes it.
"""

from __future__ import annotations

from dataclasses import dataclass
import json
import os
from pathlib import Path
import time

import numpy as np
from sail_agent.core import Phase, SharedAgent
from sail_agent.core.checkpoint import write_atomic
from sail_perception.core import NearnessFourier
from sail_sim.core import World

from sail_bringup.exp_config import ExperimentConfig
from sail_bringup.exp_evaluate import curve_point
from sail_bringup.exp_files import (
    CHECKPOINT_NAME,
    CSV_NAME,
    CURVE_CHECKPOINT_NAME,
    RUN_STATE_NAME,
    SUMMARY_NAME,
    TRACKS_NAME,
    write_npz,
)
from sail_bringup.exp_loop import FrameLoop, make_autopilot
from sail_bringup.exp_results import run_summary
from sail_bringup.exp_resume import load_run_state, save_run_state
from sail_bringup.exp_teacher_bag import open_teacher_bag
from sail_bringup.exp_teaching import sail_to

PROGRESS_EVERY_STEPS = 10_000


@dataclass
class TrainingOutcome:
    status: str  # "trained" or "interrupted"
    step: int
    total_steps: int


class Trainer:
    """One run: training with resume files, then the run folder's files."""

    def __init__(self, config: ExperimentConfig, folder: str | os.PathLike):
        self.config = config
        self.folder = Path(folder)
        t = config.trainer
        course = config.course_at(0)
        state_size = NearnessFourier(config.perception).state_size
        n_track = -(-t.track_last_steps // t.track_every_steps) if t.track_last_steps else 0
        self.track = np.full((n_track, len(t.boats), 3), np.nan)
        self.wall_time_s = 0.0
        self.resumed_from_step: int | None = None
        self.curve: list[dict] = []  # the learning curve's points so far
        state_path = self.folder / RUN_STATE_NAME
        if state_path.exists():
            self.loop, self.wall_time_s, self.curve = load_run_state(state_path, config, state_size, self.track)
            self.resumed_from_step = self.step
        else:
            world = World(config.world, course, t.boats)
            agent = SharedAgent(config.agent, t.boats, t.teacher_boats, state_size)
            self.loop = FrameLoop(config, world, agent, make_autopilot(config, course))
        self.loop.teacher_bag = open_teacher_bag(config)

    def close(self) -> None:
        """Close the teacher's bag, if the run has one."""
        if self.loop.teacher_bag is not None:
            self.loop.teacher_bag.close()

    @property
    def step(self) -> int:
        return self.loop.agent.step_count

    def save_state(self) -> None:
        """Write the resume file now."""
        save_run_state(self.folder, self.config, self.loop, self.track, self.wall_time_s, self.curve)

    def _chunk(self, step: int, total: int, track_start: int) -> int:
        """Frames to the next progress report, resume file, track start or the end."""
        t = self.config.trainer
        bounds = [total, (step // PROGRESS_EVERY_STEPS + 1) * PROGRESS_EVERY_STEPS,
                  (step // t.checkpoint_every_steps + 1) * t.checkpoint_every_steps]
        if step < track_start:
            bounds.append(track_start)
        if t.curve_rounds:
            bounds.append((step // t.curve_every_steps + 1) * t.curve_every_steps)
        if t.train_lakes:
            bounds.append((step // t.lake_every_steps + 1) * t.lake_every_steps)
        return min(bounds) - step

    def _curve_point(self) -> None:
        """Evaluate a copy of the agent as it is now (it does not learn), for the learning curve."""
        if self.loop.agent.phase is Phase.RECORD:
            return
        path = self.folder / CURVE_CHECKPOINT_NAME
        self.loop.agent.save(path)
        try:
            self.curve.append(curve_point(self.config, path, self.step))
        finally:
            path.unlink(missing_ok=True)

    def _run(self, n: int, track_start: int) -> None:
        step, every = self.step, self.config.trainer.track_every_steps
        if step < track_start:
            self.loop.run(n)
            return
        # keep the poses of frames track_start, track_start + every, ...: skip to the next one
        offset = step - track_start
        first = -(-offset // every)
        skip = min(n, first * every - offset)
        if skip:
            self.loop.run(skip)
        if n > skip:
            self.loop.run(n - skip, track=self.track[first:], track_every=every)

    def train(self, progress=None, should_stop=None) -> TrainingOutcome:
        """Train up to total_steps frames; ``progress(step, total)`` after every chunk; when
        ``should_stop(step)`` turns true, save the resume file and return 'interrupted'."""
        self.folder.mkdir(parents=True, exist_ok=True)
        t = self.config.trainer
        total = self.config.agent.total_steps
        track_start = total - t.track_last_steps
        started = time.perf_counter()
        wall_before = self.wall_time_s
        while self.step < total:
            self._run(self._chunk(self.step, total, track_start), track_start)
            if t.train_lakes and self.step < total and self.step % t.lake_every_steps == 0:
                sail_to(self.loop, self.config.course_at(self.step))
            if t.curve_rounds and self.step % t.curve_every_steps == 0:
                self._curve_point()
            self.wall_time_s = wall_before + time.perf_counter() - started
            if progress is not None:
                progress(self.step, total)
            if self.step < total and self.step % t.checkpoint_every_steps == 0:
                self.save_state()
            if self.step < total and should_stop is not None and should_stop(self.step):
                self.save_state()
                return TrainingOutcome("interrupted", self.step, total)
        self.wall_time_s = wall_before + time.perf_counter() - started
        return TrainingOutcome("trained", self.step, total)

    def write_results(self) -> dict:
        """Checkpoint, CSV, tracks and summary.json (written last: it marks the run trained);
        the resume file is removed."""
        agent = self.loop.agent
        agent.save(self.folder / CHECKPOINT_NAME)
        rows = agent.measurements.summed_reward
        csv = "step,summed_reward\n" + "".join(f"{int(s)},{v:.17g}\n" for s, v in rows)
        write_atomic(self.folder / CSV_NAME, csv.encode())
        t = self.config.trainer
        write_npz(self.folder / TRACKS_NAME, training=self.track, boats=np.array(t.boats),
                  training_every_steps=t.track_every_steps,
                  training_first_step=max(0, self.config.agent.total_steps - t.track_last_steps))
        summary = run_summary(self.config, self.loop, self.wall_time_s, self.resumed_from_step)
        summary["learning_curve"] = self.curve
        if self.loop.teacher_bag is not None:
            summary["teacher_bag"] = self.loop.teacher_bag.summary()
        write_atomic(self.folder / SUMMARY_NAME, json.dumps(summary, indent=2).encode())
        (self.folder / RUN_STATE_NAME).unlink(missing_ok=True)
        return summary
