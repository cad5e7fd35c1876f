"""Many lakes in one run (``train_lakes``): the run moves to the next lake every ``lake_every_steps`` frames with
its frame count, generators, wind and anchoring, every boat at the new lake's starts, no transition across the
move; a run resumed from a resume file written at a move ends as the run that was not interrupted; the
evaluation on lakes the run never sailed is pooled."""

from dataclasses import replace

import numpy as np
from sail_agent.core import AgentConfig, Phase, preset_values
from sail_bringup.exp_config import ExperimentConfig, TrainerConfig, lake_course
from sail_bringup.exp_evaluate import evaluate_run
from sail_bringup.exp_files import CHECKPOINT_NAME, CSV_NAME
from sail_bringup.exp_teaching import sail_to
from sail_bringup.exp_trainer import Trainer
from sail_sim.core import WorldConfig

LAKES = (0, 1, 2)
EVERY = 3_000
STEPS = 9_000
BC = {**preset_values("bc"), "pretrain_updates": 20, "hidden_units": 8, "batch_size": 8, "replay_capacity": 500}


def config(**trainer) -> ExperimentConfig:
    world = WorldConfig(contact_resets_to_start=True, wind_shift_std_deg=5.0, wind_gust_std_fraction=0.1)
    agent = AgentConfig(m=10, seed=0, total_steps=STEPS, teach_rounds=1, anchor_steps=2_500, **BC, takeover=True)
    values = {"train_lakes": LAKES, "lake_every_steps": EVERY, "checkpoint_every_steps": EVERY,
              "track_last_steps": 0, **trainer}
    c = ExperimentConfig(agent=agent, world=world, trainer=TrainerConfig(**values))
    return replace(c, course=lake_course(LAKES[0], world).to_dict())


def test_each_stretch_of_the_run_sails_its_lake():
    c = config()
    expected = [lake_course(LAKES[lake], c.world) for lake in (0, 0, 1, 0)]
    assert [c.course_at(step) for step in (0, 2_999, 3_000, 9_000)] == expected
    assert c.course_at(0) != c.course_at(EVERY)


def test_the_move_keeps_the_frame_generators_wind_and_anchoring_and_starts_every_boat_anew(tmp_path):
    trainer = Trainer(config(), tmp_path / "run")
    loop = trainer.loop
    loop.run(2_000)
    old = loop.world
    old.set_anchored(1, True)
    wind, frame, rng = old.true_wind_map, old.frame, old.rng.bit_generator.state
    loop.taught[:] = True
    sail_to(loop, lake_course(LAKES[1], old.config))
    new = loop.world
    assert new is not old and new.course == lake_course(LAKES[1], old.config)
    assert new.frame == frame and new.rng.bit_generator.state == rng
    np.testing.assert_array_equal(new.true_wind_map, wind)
    assert new.anchored.tolist() == old.anchored.tolist()
    np.testing.assert_array_equal(new.observe().pose, new.course.start_poses(3))
    assert not loop.taught.any() and not loop.agent.has_prev.any()
    assert loop.autopilot.course == new.course and loop.takeover.boundary.tolist() == new.course.boundary.tolist()


def test_a_run_over_three_lakes_resumed_at_a_move_ends_as_the_uninterrupted_run(tmp_path):
    whole = Trainer(config(), tmp_path / "whole")
    assert whole.train().status == "trained"
    whole.write_results()
    assert whole.loop.world.course == lake_course(LAKES[2], whole.config.world)
    assert whole.loop.agent.phase is Phase.DONE and whole.loop.takeover.frames_in_control > 0
    stopped = Trainer(config(), tmp_path / "parts")
    assert stopped.train(should_stop=lambda step: step >= EVERY).status == "interrupted"
    assert stopped.step == EVERY
    resumed = Trainer(config(), tmp_path / "parts")
    assert resumed.step == EVERY and resumed.loop.world.course == lake_course(LAKES[1], resumed.config.world)
    assert resumed.train().status == "trained"
    resumed.write_results()
    for name in (CHECKPOINT_NAME, CSV_NAME):
        assert (tmp_path / "whole" / name).read_bytes() == (tmp_path / "parts" / name).read_bytes(), name
    assert resumed.loop.takeover.frames_in_control == whole.loop.takeover.frames_in_control


def test_the_evaluation_on_lakes_never_sailed_is_pooled(tmp_path):
    c = config(evaluate_rounds=1, evaluate_rounds_in_a_row=1, evaluate_max_steps=1_500, evaluate_lakes=(5, 6))
    trainer = Trainer(c, tmp_path / "run")
    trainer.train()
    trainer.write_results()
    evaluation = evaluate_run(c, tmp_path / "run", 1)
    assert set(evaluation["held_out"]) == {"lake5", "lake6"}
    pooled = evaluation["held_out_lakes"]
    per_lake = [evaluation["held_out"][f"lake{seed}"]["robots"] for seed in (5, 6)]
    assert pooled["lakes"] == [5, 6] and pooled["rounds"] == sum(r["rounds"] for r in per_lake) == 4
    assert pooled["successes"] == sum(r["successes"] for r in per_lake)
