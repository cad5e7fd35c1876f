"""The headless trainer with a person's hands at the teacher's keys (``--teacher person-model``): sail_teleop's
PersonTeacher sails the teacher's boat, seeded by the run's seed; a run resumed from its resume file equals the
uninterrupted one, and a resume file whose person's state is not a person's is refused naming the field."""

from __future__ import annotations

from dataclasses import replace
import json
import shutil

import numpy as np
import pytest
from sail_agent.core import AgentConfig
from sail_agent.core.checkpoint import encode_checkpoint, read_checkpoint
from sail_bringup.exp_batch import batch_key
from sail_bringup.exp_config import ExperimentConfig, TrainerConfig, config_from_args
from sail_bringup.exp_files import CHECKPOINT_NAME, RUN_STATE_NAME, SUMMARY_NAME, RunStateError
from sail_bringup.exp_loop import make_autopilot
from sail_bringup.exp_resume import RUN_STATE_FORMAT, RUN_STATE_VERSION
from sail_bringup.exp_trainer import Trainer
from sail_bringup.experiment import build_parser, run_one
from sail_teleop.core import Autopilot, PersonTeacher

STOP_AT = 2_000


def person_config(steps: int = 3_000, seed: int = 0) -> ExperimentConfig:
    agent = AgentConfig(m=10, seed=seed, total_steps=steps, teach_rounds=2, anchor_steps=5_000)
    trainer = TrainerConfig(checkpoint_every_steps=STOP_AT, track_last_steps=0, teacher_model="person-model")
    return ExperimentConfig(agent=agent, trainer=trainer)


@pytest.fixture(scope="module")
def stopped(tmp_path_factory):
    config = person_config()
    out = tmp_path_factory.mktemp("person")
    assert run_one(config, out, should_stop=lambda step: True)["status"] == "interrupted"
    return config, out / config.run_name


def test_the_teacher_flag_picks_the_person_model_seeded_by_the_run():
    args = build_parser().parse_args(["--out", "unused", "--teacher", "person-model", "--seed", "3"])
    config = config_from_args(args, args.m, args.seed, args.discretiser)
    assert config.trainer.teacher_model == "person-model"
    teacher = make_autopilot(config, config.make_course())
    assert isinstance(teacher, PersonTeacher) and teacher.person.config.seed == 3
    assert batch_key(config) is None  # a person's teacher trains alone, not in a batch
    plain = config_from_args(build_parser().parse_args(["--out", "unused"]), 100, 0, "random")
    assert isinstance(make_autopilot(plain, plain.make_course()), Autopilot)
    with pytest.raises(SystemExit):
        build_parser().parse_args(["--out", "unused", "--teacher", "keyboard"])
    with pytest.raises(ValueError, match="teacher_model"):
        TrainerConfig(teacher_model="person")


def test_the_person_sails_the_rounds_of_the_schedule(tmp_path):
    config = replace(person_config(steps=6_000), trainer=replace(person_config().trainer, checkpoint_every_steps=6_000))
    assert run_one(config, tmp_path)["status"] == "trained"
    summary = json.loads((tmp_path / config.run_name / SUMMARY_NAME).read_text())
    teacher = summary["per_boat"]["teacher"]
    assert teacher["rounds"] >= 3 and teacher["boundary_contacts"] == 0, teacher


def test_a_resumed_person_run_equals_the_uninterrupted_one(tmp_path, stopped):
    config, folder = stopped
    resumed = tmp_path / "resumed" / config.run_name
    shutil.copytree(folder, resumed)
    assert run_one(config, resumed.parent)["status"] == "trained"
    assert run_one(config, tmp_path / "plain")["status"] == "trained"
    plain = tmp_path / "plain" / config.run_name
    (a_header, a_arrays), (b_header, b_arrays) = (read_checkpoint(f / CHECKPOINT_NAME) for f in (resumed, plain))
    assert a_header == b_header
    for name in a_arrays:
        np.testing.assert_array_equal(a_arrays[name], b_arrays[name], err_msg=name)
    assert (resumed / "summed_reward.csv").read_bytes() == (plain / "summed_reward.csv").read_bytes()


def _set(path: tuple, value):
    def change(header: dict) -> None:
        node = header
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
    return change


@pytest.mark.parametrize(("change", "field"), [
    (_set(("autopilot", "frame"), -1), "'autopilot.frame'"),
    (_set(("autopilot", "wanted"), 3), "'autopilot.wanted'"),
    (_set(("autopilot", "keys"), [2, None, None]), "'autopilot.keys'"),
    (_set(("autopilot", "person", "rng"), {"bit_generator": "MT19937"}), "'autopilot.person.rng'"),
    (_set(("autopilot", "person", "pending"), [[0.5, 1, 1]]), "'autopilot.person.pending'"),
    (_set(("autopilot", "person", "pending"), [[1e300, 1, 1, False]]), "autopilot.person.pending"),
    (_set(("autopilot", "person", "held"), 7), "'autopilot.person.held'"),
    (_set(("autopilot", "autopilot"), {}), "'autopilot.autopilot'"),
    (_set(("autopilot",), {"target_index": 0, "side": 0, "desired_heading_rad": None, "last_xy": None}),
     "'autopilot' is not the person teacher's state"),
])
def test_a_resume_file_whose_person_is_not_a_persons_is_refused(tmp_path, stopped, change, field):
    config, folder = stopped
    header, arrays = read_checkpoint(folder / RUN_STATE_NAME, "good", RUN_STATE_FORMAT, RUN_STATE_VERSION)
    header = json.loads(json.dumps(header))
    change(header)
    crafted = tmp_path / config.run_name
    shutil.copytree(folder, crafted)
    (crafted / RUN_STATE_NAME).write_bytes(encode_checkpoint(header, arrays, RUN_STATE_FORMAT, RUN_STATE_VERSION))
    with pytest.raises(RunStateError, match=field.replace("(", r"\(").replace(".", r"\.")):
        Trainer(config, crafted)


def test_a_person_takes_robots_over_and_a_resume_in_anchor_equals_the_uninterrupted_run(tmp_path):
    """bc_takeover with the person-model: the robots taken over are sailed by persons' hands too (a PersonTeacher
    each); a run resumed in ANCHOR, where the takeovers happen, ends as the uninterrupted one."""
    from sail_bringup.exp_teaching import make_takeover

    agent = AgentConfig.preset("bc_takeover", m=10, seed=1, total_steps=7_000, teach_rounds=1, anchor_steps=10_000,
                               pretrain_updates=20, hidden_units=8, batch_size=8, replay_capacity=500)
    trainer = TrainerConfig(checkpoint_every_steps=4_000, track_last_steps=0, teacher_model="person-model")
    config = ExperimentConfig(agent=agent, trainer=trainer)
    pilots = make_takeover(config, config.make_course()).pilots
    assert sorted(pilots) == [1, 2] and all(isinstance(p, PersonTeacher) for p in pilots.values())
    assert pilots[1].person.config.seed != pilots[2].person.config.seed
    assert run_one(config, tmp_path / "a", should_stop=lambda step: True)["status"] == "interrupted"
    header, _ = read_checkpoint(tmp_path / "a" / config.run_name / RUN_STATE_NAME, "resume", RUN_STATE_FORMAT,
                                RUN_STATE_VERSION)
    assert header["agent"]["schedule"]["phase"] == "anchor"
    assert run_one(config, tmp_path / "a")["status"] == "trained"
    assert run_one(config, tmp_path / "b")["status"] == "trained"
    (a, a_arrays), (b, b_arrays) = (read_checkpoint(tmp_path / f / config.run_name / CHECKPOINT_NAME) for f in "ab")
    assert a == b
    for name in a_arrays:
        np.testing.assert_array_equal(a_arrays[name], b_arrays[name], err_msg=name)
    summary = json.loads((tmp_path / "b" / config.run_name / SUMMARY_NAME).read_text())
    assert summary["takeover"]["frames_in_control"] > 0
