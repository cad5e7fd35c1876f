"""Runs trained together in one process (exp_batch) write, file for file, what each run writes alone: runs of
different m, seeds and learners (the paper's and bc) whose schedules diverge, an interrupted batch resumed, and a
batch's resume file resumed by its run alone."""

from __future__ import annotations

from dataclasses import replace
import json
from pathlib import Path
import shutil

import numpy as np
import pytest
from sail_agent.core import AgentConfig, preset_values
from sail_bringup.exp_batch import BatchTrainer, batch_key, dots_kernel
from sail_bringup.exp_config import ExperimentConfig, TrainerConfig
from sail_bringup.exp_files import CHECKPOINT_NAME, CSV_NAME, RUN_STATE_NAME, SUMMARY_NAME, TRACKS_NAME
from sail_bringup.exp_trainer import Trainer
from sail_bringup.experiment import batches, default_runs_per_process, run_batch
from sail_sim.core import WorldConfig

STEPS = 9_000
STOP_AT = 3_000  # the batch is interrupted at its first resume file
TIMING = ("wall_time_s", "boat_steps_per_s")  # the only values a run's files may differ in
BC = {**preset_values("bc"), "pretrain_updates": 50, "hidden_units": 8, "batch_size": 8, "replay_capacity": 2_000}


def config(m: int, seed: int, agent: dict, label: str = "") -> ExperimentConfig:
    """A short run of the paper's schedule; wind shifts and gusts from the world's seed make each run's teacher
    sail its own rounds."""
    agent = AgentConfig(m=m, seed=seed, total_steps=STEPS, measure_every_steps=500, **agent)
    world = WorldConfig(seed=seed, wind_shift_std_deg=10.0, wind_gust_std_fraction=0.2)
    trainer = TrainerConfig(checkpoint_every_steps=STOP_AT, track_last_steps=1_000, track_every_steps=4, label=label)
    return ExperimentConfig(agent=agent, world=world, trainer=trainer)


# Their schedules diverge: one run is still recording while the others teach, some anchor while others teach.
CONFIGS = [config(10, 0, {"teach_rounds": 1, "anchor_steps": 700}),
           config(50, 1, {"teach_rounds": 2, "anchor_steps": 1_100}),
           config(100, 2, {"record_rounds": 2, "teach_rounds": 1, "anchor_steps": 900}),
           config(20, 3, {**BC, "teach_rounds": 1, "anchor_steps": 800}, "bc")]


def train_alone(cfg: ExperimentConfig, out: Path) -> Path:
    trainer = Trainer(cfg, out / cfg.run_name)
    assert trainer.train().status == "trained"
    trainer.write_results()
    return trainer.folder


def train_batch(configs, out: Path, stop_at: int | None = None, observed: list | None = None) -> list[Path]:
    """The runs' folders, trained as one batch; ``observed`` gets the share of boat-frames observed."""
    trainers = [Trainer(c, out / c.run_name) for c in configs]
    batch = BatchTrainer(trainers)
    outcomes = batch.train(should_stop=None if stop_at is None else lambda step: True)
    for t, outcome in zip(trainers, outcomes, strict=True):
        if stop_at is None:
            assert outcome.status == "trained"
            t.write_results()
        else:
            assert (outcome.status, outcome.step) == ("interrupted", stop_at)
    if observed is not None:
        observed.append(batch.observed_boats / batch.boat_frames)
    return [t.folder for t in trainers]


def without_timing(summary: dict, resumed: bool) -> dict:
    """The summary but its timing (and, of a resumed run, the step it was resumed from)."""
    return {k: v for k, v in summary.items() if k not in TIMING and not (resumed and k == "resumed_from_step")}


def assert_same_files(folder: Path, alone: Path, resumed: bool = False) -> None:
    for name in (CHECKPOINT_NAME, CSV_NAME, TRACKS_NAME):
        assert (folder / name).read_bytes() == (alone / name).read_bytes(), f"{folder.name}: {name} differs"
    ours, theirs = (json.loads((f / SUMMARY_NAME).read_text()) for f in (folder, alone))
    if resumed:
        assert ours["resumed_from_step"] == STOP_AT
    assert without_timing(ours, resumed) == without_timing(theirs, resumed), f"{folder.name}: summary.json differs"
    assert not (folder / RUN_STATE_NAME).exists()


@pytest.fixture(scope="module")
def alone(tmp_path_factory):
    out = tmp_path_factory.mktemp("alone")
    return {c.run_name: train_alone(c, out) for c in CONFIGS}


def test_the_runs_share_a_batch_and_diverge():
    assert len({batch_key(c) for c in CONFIGS}) == 1
    assert batch_key(replace(CONFIGS[0], trainer=replace(CONFIGS[0].trainer, teacher_bag="/x.bag"))) is None


def test_batch_writes_the_files_of_each_run_alone(alone, tmp_path):
    observed = []
    for folder in train_batch(CONFIGS, tmp_path, observed=observed):
        assert_same_files(folder, alone[folder.name])
    assert observed[0] > 0.9, observed  # in winds of their own the runs' boats are hardly ever alike
    phases = [json.loads((alone[c.run_name] / SUMMARY_NAME).read_text())["phases"] for c in CONFIGS]
    assert len({tuple(p["step"] for p in run) for run in phases}) == len(CONFIGS)  # the schedules diverged


def test_runs_in_a_steady_wind_observe_the_boats_alike_once_and_write_the_files_alone(tmp_path):
    """In a steady wind the runs' teachers sail the same rounds (and their robots wait alike at the start):
    such boats are observed and sailed once for all runs, and each run's files stay those of the run alone."""
    configs = [replace(c, world=replace(c.world, wind_shift_std_deg=0.0, wind_gust_std_fraction=0.0))
               for c in CONFIGS]
    alone_folders = {c.run_name: train_alone(c, tmp_path / "alone") for c in configs}
    observed = []
    for folder in train_batch(configs, tmp_path / "batch", observed=observed):
        assert_same_files(folder, alone_folders[folder.name])
    assert observed[0] < 0.85, observed  # 12 boats, 4 teachers: the teachers as one while their schedules agree


def test_an_interrupted_batch_resumes_as_a_batch_and_alone(alone, tmp_path):
    folders = train_batch(CONFIGS, tmp_path / "batch", stop_at=STOP_AT)
    state_alone = tmp_path / "alone"
    for folder in folders:  # each resume file also serves its run alone
        shutil.copytree(folder, state_alone / folder.name)
    for folder in train_batch(CONFIGS, tmp_path / "batch"):
        assert_same_files(folder, alone[folder.name], resumed=True)
    for c in CONFIGS[1:3]:
        trainer = Trainer(c, state_alone / c.run_name)
        assert trainer.resumed_from_step == STOP_AT
        trainer.train()
        trainer.write_results()
        assert_same_files(trainer.folder, alone[c.run_name], resumed=True)


def test_the_grid_is_dealt_out_in_batches_of_alike_work():
    grid = [config(m, seed, {}) for m in (500, 200, 100, 50, 20, 10) for seed in (0, 1)]
    bag = replace(grid[0], trainer=replace(grid[0].trainer, teacher_bag="/x.bag"))
    dealt = batches([*grid, bag], 6)
    assert [[c.agent.m for c in b] for b in dealt] == [[500], [500, 200, 100, 50, 20, 10], [500, 200, 100, 50, 20, 10]]
    assert default_runs_per_process(12, 2) == 6 and default_runs_per_process(3, 8) == 1


def test_run_batch_trains_then_skips_the_runs(alone, tmp_path):
    reports = []
    results = run_batch(CONFIGS[:2], tmp_path, lambda i, step, total: reports.append((i, step)))
    assert [r["status"] for r in results] == ["trained", "trained"]
    assert {(0, STEPS), (1, STEPS)} <= set(reports) and (0, 0) in reports
    for c in CONFIGS[:2]:
        assert_same_files(tmp_path / c.run_name, alone[c.run_name])
    assert [r["status"] for r in run_batch(CONFIGS[:2], tmp_path)] == ["skipped", "skipped"]


def test_the_batch_products_are_np_matmul_s():
    """The compiled loop over runs gives every run's x . g_j as np.matmul of its own rows gives them, bit for bit
    (numpy's own cblas_dgemm: a product's last bits depend on the BLAS kernel, and a cell on them in a near-tie)."""
    kernel = dots_kernel()
    if kernel is None:
        pytest.skip("numpy is not built with the OpenBLAS whose cblas_dgemm exp_batch calls: np.matmul per run")
    rng = np.random.default_rng(0)
    m, n_boats, d = np.array([500, 10, 37, 2]), 3, 72
    norm_offsets = np.concatenate([[0], np.cumsum(m)])
    gts = [rng.normal(size=(d, k)) for k in m]
    x = rng.normal(size=(len(m) * n_boats, d)).astype(np.float32).astype(np.float64)
    dots = np.full(n_boats * norm_offsets[-1], np.nan)
    kernel(np.array([0, 1, 3]), x, np.concatenate([g.ravel() for g in gts]), norm_offsets, dots, n_boats * norm_offsets)
    for r in range(len(m)):
        mine = dots[n_boats * norm_offsets[r]:n_boats * norm_offsets[r + 1]].reshape(n_boats, m[r])
        if r == 2:  # not listed: untouched
            assert np.isnan(mine).all()
        else:
            assert mine.tobytes() == np.matmul(x[r * n_boats:(r + 1) * n_boats], gts[r]).tobytes()
