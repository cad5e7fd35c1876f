"""sail-experiment --engine ray on a local Ray (127.0.0.1): the same files and results as the local processes,
finished runs skipped, and a run whose worker is killed retried and resumed to the same end."""

from __future__ import annotations

import json
import os
from pathlib import Path
import signal

import numpy as np
import pytest
from sail_agent.core import AgentConfig
from sail_bringup.exp_config import ExperimentConfig, TrainerConfig
from sail_bringup.exp_files import CHECKPOINT_NAME, CSV_NAME, RUN_STATE_NAME, SUMMARY_NAME, TRACKS_NAME
from sail_bringup.exp_ray import init_ray
from sail_bringup.experiment import main, run_grid, run_one

GRID = ["--grid", "paper", "--grid-m", "10", "--grid-seeds", "0,1", "--steps", "3000", "--teach-rounds", "2",
        "--anchor-steps", "5000", "--progress", "log"]
RUNS = ("random_m010_seed0", "random_m010_seed1")
WALL_TIMES = ("wall_time_s", "boat_steps_per_s")  # the only values two runs of the same seed may differ in


def assert_same_run(a: Path, b: Path, differing: tuple[str, ...] = WALL_TIMES) -> None:
    """The two run folders hold the same files with the same values, but for the summary's ``differing``."""
    assert sorted(p.name for p in a.iterdir()) == sorted(p.name for p in b.iterdir())
    assert (a / CSV_NAME).read_bytes() == (b / CSV_NAME).read_bytes()
    for name in (CHECKPOINT_NAME, TRACKS_NAME):
        with np.load(a / name) as x, np.load(b / name) as y:
            assert x.files == y.files
            for key in x.files:
                np.testing.assert_array_equal(x[key], y[key], err_msg=f"{name}: {key}")
    sa, sb = (json.loads((f / SUMMARY_NAME).read_text()) for f in (a, b))
    for key in differing:
        sa.pop(key), sb.pop(key)
    assert sa == sb


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray for the module (its start takes seconds), on the loopback address, two CPUs."""
    assert init_ray(None, 2)
    import ray  # after init_ray, which sets Ray's environment before its import

    try:
        assert {n["NodeManagerAddress"] for n in ray.nodes()} == {"127.0.0.1"}
        yield ray
    finally:
        ray.shutdown()


def test_a_grid_on_ray_equals_the_grid_in_local_processes_and_is_then_skipped(local_ray, tmp_path, capsys):
    assert main([*GRID, "--jobs", "2", "--out", str(tmp_path / "local")]) == 0
    local = capsys.readouterr().out
    assert main([*GRID, "--engine", "ray", "--out", str(tmp_path / "ray")]) == 0
    on_ray = capsys.readouterr().out
    for run in RUNS:
        assert f"{run} [trained]" in local and f"{run} [trained]" in on_ray
        assert_same_run(tmp_path / "local" / run, tmp_path / "ray" / run)
    assert "(node 127.0.0.1)" in on_ray and "grid: 2 runs under" in on_ray
    before = {run: (tmp_path / "ray" / run / SUMMARY_NAME).read_bytes() for run in RUNS}
    assert main([*GRID, "--engine", "ray", "--out", str(tmp_path / "ray")]) == 0
    again = capsys.readouterr().out
    for run in RUNS:
        assert f"{run} [skipped]" in again
        assert (tmp_path / "ray" / run / SUMMARY_NAME).read_bytes() == before[run]


def test_address_needs_the_ray_engine(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main([*GRID, "--address", "127.0.0.1:1", "--out", str(tmp_path)])
    assert "--address needs --engine ray" in capsys.readouterr().err


def test_a_killed_worker_is_retried_and_its_run_resumes_to_the_uninterrupted_end(local_ray, tmp_path, capsys):
    every = 2_000  # frames between resume files; the run is 50 of them, so it is still running when killed
    agent = AgentConfig(m=10, seed=0, total_steps=100_000, teach_rounds=2, anchor_steps=5_000)
    config = ExperimentConfig(agent=agent, trainer=TrainerConfig(checkpoint_every_steps=every))
    killed = []

    def kill_once(run, step, pid, node):
        # A report of step 2 * every comes after the resume file of step every was written.
        if not killed and step >= 2 * every:
            os.kill(pid, signal.SIGKILL)
            killed.append((step, pid))

    assert run_grid([config], str(tmp_path / "ray"), 1, "log", engine="ray", on_report=kill_once) == 0
    out = capsys.readouterr().out
    assert killed, "no report reached the driver"
    assert f"{config.run_name}: its worker was lost; resuming from step" in out
    assert f"{config.run_name} [trained]" in out
    folder = tmp_path / "ray" / config.run_name
    assert not (folder / RUN_STATE_NAME).exists()
    summary = json.loads((folder / SUMMARY_NAME).read_text())
    kill_step = killed[0][0]
    # resumed from a resume file no older than one interval before the step the kill followed
    assert kill_step - every <= summary["resumed_from_step"] < config.agent.total_steps
    assert summary["resumed_from_step"] % every == 0
    assert run_one(config, tmp_path / "plain")["status"] == "trained"
    assert_same_run(folder, tmp_path / "plain" / config.run_name, (*WALL_TIMES, "resumed_from_step"))
    # finished: the grid again skips it, however often its worker was lost before
    assert run_grid([config], str(tmp_path / "ray"), 1, "log", engine="ray") == 0
    assert f"{config.run_name} [skipped]" in capsys.readouterr().out


def test_the_stop_flag_reaches_the_tasks_and_they_save(local_ray, tmp_path, capsys):
    agent = AgentConfig(m=10, seed=1, total_steps=60_000, teach_rounds=2, anchor_steps=5_000)
    config = ExperimentConfig(agent=agent, trainer=TrainerConfig(checkpoint_every_steps=50_000))

    def interrupt(run, step, pid, node):
        if step > 0:
            signal.raise_signal(signal.SIGTERM)  # the driver's StopFlag, as `kill` of the command sets it

    assert run_grid([config], str(tmp_path), 1, "log", engine="ray", on_report=interrupt) == 130
    assert f"{config.run_name}: interrupted at step" in capsys.readouterr().out
    assert (tmp_path / config.run_name / RUN_STATE_NAME).exists()
    assert run_grid([config], str(tmp_path), 1, "log", engine="ray") == 0
    assert run_one(config, tmp_path / "plain")["status"] == "trained"
    assert_same_run(tmp_path / config.run_name, tmp_path / "plain" / config.run_name,
                    (*WALL_TIMES, "resumed_from_step"))
