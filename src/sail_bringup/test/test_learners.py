"""The learner comparison's plumbing: the Wilson interval, ``--learner NAME``, the learners grid's runs,
and a short run of a network learner with its learning curve and held-out evaluation."""

from __future__ import annotations

import json

import pytest
from sail_agent.core import AgentConfig, SharedAgent, preset_values
from sail_bringup.exp_config import ExperimentConfig, TrainerConfig, config_from_args
from sail_bringup.exp_evaluate import wilson_interval
from sail_bringup.exp_files import CHECKPOINT_NAME, SUMMARY_NAME
from sail_bringup.experiment import build_parser, grid_configs, run_one


def parse(*argv: str):
    args = build_parser().parse_args(["--out", "unused", *argv])
    return config_from_args(args, args.m, args.seed, args.discretiser)


def test_wilson_interval_by_hand():
    """n = 50, z = 1.96: 0/50 -> [0, z^2 / (n + z^2)] = [0, 0.0714]; 45/50 -> [0.786, 0.957]."""
    low, high = wilson_interval(0, 50)
    z2 = 1.959963984540054 ** 2
    assert low == pytest.approx(0.0, abs=1e-12) and high == pytest.approx(z2 / (50 + z2))
    assert wilson_interval(45, 50) == pytest.approx((0.7864, 0.9565), abs=1e-4)
    assert wilson_interval(50, 50)[1] == 1.0 and wilson_interval(0, 0) is None


def test_learner_names_a_variant_under_the_agent_flags_given():
    bc = parse("--learner", "bc")
    for name, value in preset_values("bc").items():
        assert getattr(bc.agent, name) == value, name
    assert bc.run_name == "bc_seed0"
    assert parse("--learner", "bc", "--learning-rate", "0.01", "--seed", "2").agent.learning_rate == 0.01
    paper = parse("--learner", "paper")
    assert paper.agent == parse().agent and paper.run_name == "random_m100_seed0"
    with pytest.raises(SystemExit):
        parse("--learner", "deep")


def test_the_learners_grid_runs_every_variant_on_every_seed_with_the_flags_under_it():
    args = build_parser().parse_args(["--out", "unused", "--grid", "learners", "--grid-learners", "paper,bc",
                                      "--grid-seeds", "0,2", "--train-every-steps", "3"])
    configs = grid_configs(args)
    assert [c.run_name for c in configs] == ["paper_seed0", "paper_seed2", "bc_seed0", "bc_seed2"]
    assert [c.agent.learner for c in configs] == ["paper", "paper", "bc", "bc"]
    assert all(c.agent.train_every_steps == 3 and c.trainer.evaluate_held_out for c in configs)
    assert configs[3].agent.seed == configs[3].world.seed == 2


@pytest.fixture(scope="module")
def bc_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bc")
    agent = AgentConfig(total_steps=12_000, teach_rounds=2, anchor_steps=3_000, pretrain_updates=200,
                        **preset_values("bc"))
    trainer = TrainerConfig(label="bc", evaluate_rounds=1, evaluate_max_steps=2_000, evaluate_held_out=True,
                            curve_every_steps=5_000, curve_rounds=1)
    config = ExperimentConfig(agent=agent, trainer=trainer)
    result = run_one(config, out)
    return config, out / config.run_name, result


def test_a_network_run_records_its_learner_and_a_learning_curve(bc_run):
    config, folder, result = bc_run
    assert result["status"] == "trained"
    summary = json.loads((folder / SUMMARY_NAME).read_text())
    assert [p["step"] for p in summary["learning_curve"]] == [5_000, 10_000]
    for point in summary["learning_curve"]:
        assert point["rounds"] == 2 and 0.0 <= point["success_rate"] <= 1.0
        low, high = point["success_interval"]
        assert low <= point["success_rate"] <= high
    saved = SharedAgent.load(folder / CHECKPOINT_NAME)
    assert (saved.config.learner, saved.config.demo_loss, saved.config.td_weight) == ("bc", "cross_entropy", 0.0)


def test_held_out_conditions_are_evaluated_beside_the_training_course(bc_run):
    config, folder, _ = bc_run
    evaluation = json.loads((folder / SUMMARY_NAME).read_text())["evaluation"]
    assert set(evaluation["held_out"]) == {"wind", "course"}
    for name, condition in evaluation["held_out"].items():
        robots = condition["robots"]
        assert robots["rounds"] == 2, name
        assert robots["successes"] == sum(r["success"] for r in condition["records"] if r["boat"] != "teacher")
        assert condition["teacher"]["rounds"] == 1, name
    assert evaluation["settings"]["evaluate_held_out"] is True
