"""sail-experiment end to end on short runs: files, CSV and summary, schedule, determinism, resume, grid."""

from __future__ import annotations

from dataclasses import replace
import io
import json
import math

import numpy as np
import pytest
from sail_agent.core import AgentConfig, Phase, SharedAgent, action_of_yaw_rate, yaw_rate_of_action
from sail_bringup.exp_config import ExperimentConfig, TrainerConfig
from sail_bringup.exp_evaluate import varied_starts
from sail_bringup.exp_files import CHECKPOINT_NAME, CSV_NAME, RUN_STATE_NAME, SUMMARY_NAME, TRACKS_NAME, RunStateError
from sail_bringup.exp_loop import FrameLoop, make_autopilot
from sail_bringup.exp_trainer import Trainer
from sail_bringup.experiment import RunMismatch, main, run_one
from sail_perception.core import NearnessFourier, PerceptionConfig
from sail_sim.core import MIN_START_CLEARANCE_M, World
from scipy.stats import linregress

STEPS = 30_000


def small_config(m: int = 10, seed: int = 0, steps: int = STEPS, **trainer) -> ExperimentConfig:
    """A paper run shrunk: two teacher rounds per teaching phase, 5,000 anchored frames."""
    agent = AgentConfig(m=m, seed=seed, total_steps=steps, teach_rounds=2, anchor_steps=5_000)
    values = {"checkpoint_every_steps": 7_000, "track_last_steps": 4_000, **trainer}
    return ExperimentConfig(agent=agent, trainer=TrainerConfig(**values))


def read_csv(folder):
    return np.loadtxt(folder / CSV_NAME, delimiter=",", skiprows=1, ndmin=2)


def final_q(folder) -> np.ndarray:
    return SharedAgent.load(folder / CHECKPOINT_NAME).q


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """One short run through run_one's steps, keeping the trainer for the exact reward accounting."""
    out = tmp_path_factory.mktemp("short")
    config = small_config(evaluate_rounds=2, evaluate_max_steps=4_000)
    trainer = Trainer(config, out / config.run_name)
    assert trainer.train().status == "trained"
    trainer.write_results()
    result = run_one(config, out)  # finds the trained run and adds the evaluation
    assert result["status"] == "evaluated"
    return config, out / config.run_name, trainer


def test_short_run_writes_every_file(short_run):
    config, folder, _ = short_run
    for name in (CSV_NAME, SUMMARY_NAME, CHECKPOINT_NAME, TRACKS_NAME):
        assert (folder / name).stat().st_size > 0, name
    assert not (folder / RUN_STATE_NAME).exists()  # the resume file goes once the run is finished
    assert folder.name == "random_m010_seed0"


def test_csv_has_one_row_per_10000_steps_and_the_summary_agrees(short_run):
    config, folder, _ = short_run
    rows = read_csv(folder)
    assert rows[:, 0].tolist() == [10_000, 20_000, 30_000]
    summary = json.loads((folder / SUMMARY_NAME).read_text())
    fit = linregress(rows[:, 0], rows[:, 1])
    assert summary["regression"]["slope"] == pytest.approx(fit.slope, rel=1e-12)
    assert summary["regression"]["intercept"] == pytest.approx(fit.intercept, rel=1e-12)
    assert summary["summed_reward"]["total"] == pytest.approx(rows[:, 1].sum())
    assert summary["steps"] == STEPS and summary["boat_steps"] == 3 * STEPS
    assert summary["config"] == config.as_dict()
    assert summary["wall_time_s"] > 0 and summary["boat_steps_per_s"] == pytest.approx(
        3 * STEPS / summary["wall_time_s"])
    # Every frame a moving boat gets exactly one reward and an anchored one 0: the windows add up from the
    # event counts and the anchored frames. Phase changes at agent step s act from world step s - 1 on;
    # the agent has seen the rewards of every world step but the last.
    w = config.world
    phases = summary["phases"]
    anchored = {"teacher": 0, "robot1": phases[0]["step"] - 1, "robot2": phases[0]["step"] - 1}
    for p, nxt in zip(phases, phases[1:], strict=False):
        if p["to"] == "anchor":
            anchored["teacher"] += nxt["step"] - p["step"]
    total = 0.0
    for boat, counts in summary["per_boat"].items():
        events = counts["targets"] + counts["boundary_contacts"] + counts["stalls"]
        plain = STEPS - anchored[boat] - events
        total += (counts["targets"] * w.reward_target + counts["boundary_contacts"] * w.reward_boundary
                  + counts["stalls"] * w.reward_stall + plain * w.reward_step)
    trainer = short_run[2]
    assert rows[:, 1].sum() == total - trainer.loop.rewards.sum()


def test_the_schedule_runs_its_phases_in_order(short_run):
    config, folder, _ = short_run
    phases = json.loads((folder / SUMMARY_NAME).read_text())["phases"]
    sequence = [p["to"] for p in phases]
    assert phases[0]["from"] == "record" and sequence[0] == "teach"
    assert sequence[-1] == "done" and phases[-1]["step"] == STEPS
    assert "anchor" in sequence
    for p, nxt in zip(phases, phases[1:], strict=False):
        assert (p["to"], nxt["to"]) in {("teach", "anchor"), ("anchor", "teach"), ("teach", "done"),
                                        ("anchor", "done")}
        if p["to"] == "anchor" and nxt["to"] == "teach":
            assert nxt["step"] - p["step"] == config.agent.anchor_steps


def test_final_checkpoint_loads_as_agent_node_loads_it(short_run):
    config, folder, _ = short_run
    # agent_node: SharedAgent.load(path, config, boats, teacher_boats, state_size) with its parameters
    agent = SharedAgent.load(folder / CHECKPOINT_NAME, config.agent, ["teacher", "robot1", "robot2"], ["teacher"],
                             72)
    assert agent.step_count == STEPS and agent.phase is Phase.DONE
    assert agent.discretiser.m == 10 and np.any(agent.q != 0.0)
    evaluating = SharedAgent.load(folder / CHECKPOINT_NAME, replace(config.agent, evaluate=True))
    assert evaluating.phase is Phase.EVALUATE


def test_tracks_hold_the_last_training_frames(short_run):
    config, folder, _ = short_run
    with np.load(folder / TRACKS_NAME) as npz:
        training = npz["training"]
        assert int(npz["training_first_step"]) == STEPS - 4_000
        assert "evaluation" in npz.files
    assert training.shape == (1_000, 3, 3) and np.all(np.isfinite(training))
    course = config.make_course()
    assert course.inside_area(training[:, :, :2].reshape(-1, 2)).all()


def test_evaluation_is_consistent_with_its_records(short_run):
    config, folder, _ = short_run
    ev = json.loads((folder / SUMMARY_NAME).read_text())["evaluation"]
    assert ev["rounds"] == 2 and len(ev["records"]) == 2 * 3
    for r in ev["records"]:
        assert r["success"] == (r["completed"] and r["boundary_contacts"] == 0)
        assert (r["steps"] is not None) == r["completed"]
        if r["completed"]:
            assert 0 < r["steps"] <= 4_000
    robots = [r for r in ev["records"] if r["boat"] != "teacher"]
    assert ev["robots"]["success_rate"] == pytest.approx(np.mean([r["success"] for r in robots]))
    assert ev["teacher"]["rounds"] == 2


def test_a_finished_run_is_skipped_and_a_differently_configured_one_refused(short_run):
    config, folder, _ = short_run
    before = (folder / CHECKPOINT_NAME).stat().st_mtime_ns
    again = run_one(config, folder.parent)
    assert again["status"] == "skipped"
    assert (folder / CHECKPOINT_NAME).stat().st_mtime_ns == before
    with pytest.raises(RunMismatch, match="alpha"):
        run_one(replace(config, agent=replace(config.agent, alpha=0.01)), folder.parent)


def test_same_seed_twice_gives_identical_outputs_and_resume_matches(short_run, tmp_path):
    config, folder, _ = short_run
    plain = small_config()  # the same training, without evaluation
    run_one(plain, tmp_path / "again")
    again = tmp_path / "again" / plain.run_name
    assert (again / CSV_NAME).read_bytes() == (folder / CSV_NAME).read_bytes()
    np.testing.assert_array_equal(final_q(again), final_q(folder))

    # Stopped between chunks (SIGINT path), then resumed in a fresh Trainer.
    stopped = tmp_path / "stopped"
    outcome = run_one(plain, stopped, should_stop=lambda step: step >= 12_000)
    assert outcome["status"] == "interrupted" and outcome["step"] == 14_000
    assert (stopped / plain.run_name / RUN_STATE_NAME).exists()
    assert run_one(plain, stopped)["status"] == "trained"
    resumed = stopped / plain.run_name
    np.testing.assert_array_equal(final_q(resumed), final_q(folder))
    assert (resumed / CSV_NAME).read_bytes() == (folder / CSV_NAME).read_bytes()
    with np.load(resumed / TRACKS_NAME) as a, np.load(folder / TRACKS_NAME) as b:
        np.testing.assert_array_equal(a["training"], b["training"])
    assert json.loads((resumed / SUMMARY_NAME).read_text())["resumed_from_step"] == 14_000


def test_a_crash_resumes_from_the_last_periodic_resume_file(short_run, tmp_path):
    config, folder, _ = short_run
    plain = small_config()

    def crash(step, total):
        if step >= 17_000:
            raise RuntimeError("simulated crash")

    with pytest.raises(RuntimeError, match="simulated crash"):
        run_one(plain, tmp_path, progress=crash)
    trainer = Trainer(plain, tmp_path / plain.run_name)
    assert trainer.step == 14_000  # the last multiple of checkpoint_every_steps (7,000)
    assert run_one(plain, tmp_path)["status"] == "trained"
    np.testing.assert_array_equal(final_q(tmp_path / plain.run_name), final_q(folder))


def test_corrupt_or_mismatched_resume_files_are_refused(tmp_path):
    config = small_config(steps=12_000)
    assert run_one(config, tmp_path, should_stop=lambda step: True)["status"] == "interrupted"
    state = tmp_path / config.run_name / RUN_STATE_NAME
    good = state.read_bytes()
    with pytest.raises(RunStateError, match="alpha"):
        Trainer(replace(config, agent=replace(config.agent, alpha=0.5)), state.parent)
    broken = bytearray(good)
    broken[len(broken) // 2] ^= 0xFF
    state.write_bytes(bytes(broken))
    with pytest.raises(RunStateError, match="truncated, corrupt or not an .npz.*Bad CRC-32"):
        Trainer(config, state.parent)
    with np.load(io.BytesIO(good)) as npz:  # a valid zip whose rewards no longer match the SHA-256
        contents = {name: npz[name] for name in npz.files}
    contents["rewards"] = contents["rewards"] + 1.0
    np.savez(state, **contents)
    with pytest.raises(RunStateError, match="SHA-256 mismatch"):
        Trainer(config, state.parent)
    state.write_bytes(good[: len(good) // 3])
    with pytest.raises(RunStateError, match="truncated"):
        Trainer(config, state.parent)
    state.write_bytes(b"something else entirely")
    with pytest.raises(RunStateError, match="not a readable sail_bringup.run_state file"):
        Trainer(config, state.parent)
    assert main(["--m", "10", "--steps", "3000", "--teach-rounds", "2", "--anchor-steps", "5000",
                 "--checkpoint-every-steps", "7000", "--track-last-steps", "4000", "--out", str(tmp_path),
                 "--progress", "none"]) == 2  # the CLI says why and exits 2


def test_wire_exact_states_are_float32_values(tmp_path):
    config = small_config(steps=4_000, wire_exact=True)
    trainer = Trainer(config, tmp_path)
    trainer.train()
    generators = trainer.loop.agent.discretiser.generators  # random picks of recorded (wire) states
    np.testing.assert_array_equal(generators, generators.astype(np.float32).astype(np.float64))
    plain = Trainer(small_config(steps=4_000), tmp_path / "plain")
    plain.train()
    assert not np.array_equal(plain.loop.agent.discretiser.generators, generators)


def test_the_loop_equals_the_plain_loop_of_the_architecture(tmp_path):
    """Memoised action conversions and phase-gated anchoring change nothing: the trainer's loop and the
    plain per-frame loop of docs/ARCHITECTURE.md (the world's turn rate) give the same Q-table, rewards and poses."""
    config = small_config(steps=6_000)
    boats = config.trainer.boats
    course = config.make_course()
    loop = FrameLoop(config, World(config.world, course, boats),
                     SharedAgent(config.agent, boats, ["teacher"], 72), make_autopilot(config, course))
    loop.run(6_000)

    world = World(config.world, course, boats)
    perception = NearnessFourier(config.perception)
    agent = SharedAgent(config.agent, boats, ["teacher"], 72)
    autopilot = make_autopilot(config, course)
    rewards = np.zeros(3)
    turn = config.world.max_yaw_rate_radps
    for _ in range(6_000):
        obs = world.observe()
        x = perception.state(obs.target_ranges, obs.boundary_ranges, obs.apparent_wind_body)
        decision = agent.step(x, rewards, action_of_yaw_rate(obs.applied_yaw_rate_radps, turn))
        for b in range(3):
            if world.anchored[b] != decision.anchored[b]:
                world.set_anchored(b, bool(decision.anchored[b]))
        actions = decision.actions.copy()
        actions[0] = autopilot.act(obs, 0)
        rewards = world.step(yaw_rate_of_action(actions, turn)).reward
    np.testing.assert_array_equal(loop.agent.q, agent.q)
    np.testing.assert_array_equal(loop.rewards, rewards)
    np.testing.assert_array_equal(loop.world.observe().pose, world.observe().pose)


def test_varied_starts_are_seeded_valid_and_varied():
    config = small_config()
    course = config.make_course()
    a = varied_starts(config, course, np.random.default_rng(3))
    b = varied_starts(config, course, np.random.default_rng(3))
    np.testing.assert_array_equal(a, b)
    assert course.inside_area(a[:, :2]).all()
    assert (course.distance_to_boundary(a[:, :2]) >= MIN_START_CLEARANCE_M).all()
    offsets = np.hypot(*(a[:, :2] - course.starts[:, :2]).T)
    assert (offsets <= config.trainer.evaluate_start_jitter_m + 1e-9).all() and offsets.max() > 0
    turn = np.abs((a[:, 2] - course.starts[:, 2] + math.pi) % (2 * math.pi) - math.pi)
    assert (turn <= math.radians(config.trainer.evaluate_heading_jitter_deg) + 1e-9).all()


def test_every_paper_parameter_has_a_flag_with_the_papers_default(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    for flag in ("--m", "--seed", "--steps", "--discretiser", "--alpha", "--gamma", "--epsilon", "--beta",
                 "--record-rounds", "--teach-rounds", "--anchor-steps", "--measure-every-steps",
                 "--world-frame-rate-hz", "--world-reward-boundary", "--world-reward-stall", "--world-reward-target",
                 "--world-reward-step", "--perception-harmonics-target", "--perception-harmonics-boundary",
                 "--perception-length-scale-m", "--wire-exact", "--evaluate", "--grid", "--jobs"):
        assert flag in text, flag
    config = ExperimentConfig()
    assert (config.agent.alpha, config.agent.gamma, config.agent.beta) == (0.001, 0.999, 0.1)
    assert (config.agent.teach_rounds, config.agent.anchor_steps, config.agent.total_steps) == (10, 500_000,
                                                                                                 3_000_000)
    assert (config.world.reward_boundary, config.world.reward_target, config.world.frame_rate_hz) == (-10_000.0,
                                                                                                      1_000.0, 40.0)


def test_grid_with_two_jobs_runs_each_run_once_and_then_skips(tmp_path, capsys):
    args = ["--grid", "paper", "--grid-m", "10", "--grid-seeds", "0,1", "--jobs", "2", "--steps", "3000",
            "--teach-rounds", "2", "--anchor-steps", "5000", "--out", str(tmp_path), "--progress", "log"]
    assert main(args) == 0
    first = capsys.readouterr().out
    assert "random_m010_seed0 [trained]" in first and "random_m010_seed1 [trained]" in first
    for seed in (0, 1):
        assert (tmp_path / f"random_m010_seed{seed}" / SUMMARY_NAME).exists()
    q0 = final_q(tmp_path / "random_m010_seed0")
    assert main(args) == 0
    second = capsys.readouterr().out
    assert "random_m010_seed0 [skipped]" in second and "random_m010_seed1 [skipped]" in second
    np.testing.assert_array_equal(final_q(tmp_path / "random_m010_seed0"), q0)


def test_the_world_decides_target_reward_targets_per_round_rays_and_turn_rate():
    from sail_bringup.exp_config import config_from_args
    from sail_bringup.experiment import build_parser

    args = build_parser().parse_args(["--out", "unused", "--world-reward-target", "500", "--world-frame-rate-hz", "20",
                                      "--world-n-rays", "720"])
    config = config_from_args(args, m=10, seed=0, discretiser="random")
    assert config.agent.target_reward == 500.0
    assert config.agent.turn_rate_radps == math.radians(1.0) * 20.0
    assert config.agent.targets_per_round == 2
    assert config.perception.n_rays == 720
    three = {"boundary": [[-100, -40], [100, -40], [100, 40], [-100, 40]],
             "targets": {"a": [[60, -15], [80, -15], [80, 15], [60, 15]], "b": [[-80, -15], [-60, -15], [-60, 15]],
                         "c": [[-10, 20], [10, 20], [10, 35], [-10, 35]]},
             "starts": [[0, 0, -67.5]]}
    assert ExperimentConfig(course=three).agent.targets_per_round == 3


def test_a_config_that_disagrees_with_its_world_is_refused_naming_both():
    from sail_common.world import WorldMismatch

    with pytest.raises(WorldMismatch, match="500.0.*1000.0|1000.0.*500.0"):
        ExperimentConfig(agent=AgentConfig(target_reward=500.0))
    with pytest.raises(WorldMismatch, match="n_rays"):
        ExperimentConfig(perception=PerceptionConfig(n_rays=720))
