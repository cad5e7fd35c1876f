"""Evaluation round after round: every boat sails R rounds in a row from its varied start, the clean-round rate
over all K x R rounds beside the first round's, in the summary, sail-report's tables and the demo's last lines.

The robots are agents whose greedy action is known: one Voronoi cell whose Q-values make one action best
everywhere, so a robot sails straight on (or turns left for ever) whatever it sees."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from sail_agent.core import STRAIGHT, TURN_LEFT, AgentConfig, SharedAgent
from sail_agent.core.discretiser import Discretiser
from sail_bringup.demo import clean_rounds_line
from sail_bringup.exp_config import ExperimentConfig, TrainerConfig
from sail_bringup.exp_evaluate import evaluate_run, teacher_round_frames, wilson_interval
from sail_bringup.exp_files import CHECKPOINT_NAME
from sail_bringup.report import Run, evaluation_table, learner_table
from sail_perception.core import NearnessFourier
from sail_sim.core import WorldConfig

# A course laid along the straight track of a boat starting at (0, 0) heading -67.5 deg (a beam reach in the
# default wind; leeway sets the track about 7.6 deg further south): target a at 40 m, target b at 80 m, the
# south shore at y = -100 m just beyond. A boat sailing straight on completes its first round from the start
# without a contact, then meets the shore; put back to its start by the World, it sails the same line again.
LINE_COURSE = {"boundary": [[-50.0, -100.0], [100.0, -100.0], [100.0, 50.0], [-50.0, 50.0]],
               "targets": {"a": [[0.0, -45.0], [22.0, -45.0], [22.0, -35.0], [0.0, -35.0]],
                           "b": [[10.0, -85.0], [32.0, -85.0], [32.0, -75.0], [10.0, -75.0]]},
               "starts": [[0.0, 0.0, -67.5]]}
K, R = 2, 3  # evaluation rounds, rounds in a row
ROBOTS = ("robot1", "robot2")


def known_agent_run(folder: Path, action: int, course: dict | None = None, resets: bool = True,
                    **trainer) -> ExperimentConfig:
    """A run folder whose checkpoint's robots always choose ``action`` (one cell, that action's Q highest)."""
    values = {"evaluate_rounds_in_a_row": R, **trainer}
    config = ExperimentConfig(agent=AgentConfig(m=1), world=WorldConfig(contact_resets_to_start=resets),
                              trainer=TrainerConfig(**values), **({"course": course} if course else {}))
    t = config.trainer
    size = NearnessFourier(config.perception).state_size
    q = np.zeros((1, 3))
    q[0, action] = 1.0
    folder.mkdir(parents=True, exist_ok=True)
    SharedAgent(config.agent, t.boats, t.teacher_boats, size, Discretiser(np.zeros((1, size))), q).save(
        folder / CHECKPOINT_NAME)
    return config


def line_config(folder: Path, resets: bool = True, **trainer) -> ExperimentConfig:
    """Straight-on robots on the line course, every start exactly the course's."""
    values = {"evaluate_max_steps": 600, "evaluate_start_jitter_m": 0.0, "evaluate_heading_jitter_deg": 0.0,
              **trainer}
    return known_agent_run(folder, STRAIGHT, LINE_COURSE, resets, **values)


def robot_records(ev: dict) -> list[dict]:
    return [r for r in ev["records"] if r["boat"] in ROBOTS]


@pytest.fixture(scope="module")
def line_resets(tmp_path_factory):
    folder = tmp_path_factory.mktemp("line_resets")
    config = line_config(folder)
    return config, evaluate_run(config, folder, K)


def test_a_boat_put_back_after_each_contact_touches_once_in_every_round_after_its_first(line_resets):
    _, ev = line_resets
    for r in robot_records(ev):
        assert r["in_a_row"]["round_contacts"] == [0, 1, 1]
        assert (r["in_a_row"]["completed"], r["in_a_row"]["clean"], r["in_a_row"]["boundary_contacts"]) == (3, 1, 2)
        assert r["success"] and r["boundary_contacts"] == 0  # its first round is clean
    robots = ev["robots"]["in_a_row"]
    assert (robots["rounds"], robots["clean"], robots["completed"]) == (len(ROBOTS) * K * R, 4, 12)
    assert robots["rate"] == pytest.approx(1 / 3) and robots["completion_rate"] == 1.0
    assert ev["robots"]["success_rate"] == 1.0 and ev["robots"]["rounds"] == len(ROBOTS) * K
    for name in ROBOTS:
        assert (ev["per_boat"][name]["in_a_row"]["rounds"], ev["per_boat"][name]["in_a_row"]["clean"]) == (6, 2)


def test_the_rate_in_a_row_has_its_wilson_interval(line_resets):
    """4 clean of 12, z = 1.96: centre (1/3 + z^2/24) / (1 + z^2/12), half-width
    z sqrt(2/9/12 + z^2/576) / (1 + z^2/12): [0.1381, 0.6094]."""
    _, ev = line_resets
    interval = ev["robots"]["in_a_row"]["interval"]
    assert interval == wilson_interval(4, 12)
    assert interval == pytest.approx((0.1381, 0.6094), abs=1e-4)


def test_the_frames_in_a_row_stand_beside_the_teachers_alone_from_the_same_start(line_resets):
    config, ev = line_resets
    course = config.make_course()
    alone = teacher_round_frames(config, course, config.world, robot_records(ev)[0]["start"], R)
    assert len(alone) == R
    for r in robot_records(ev):
        assert r["teacher_steps"] == alone[0] and r["in_a_row"]["teacher_steps"] == alone[-1]
    robots = ev["robots"]["in_a_row"]
    steps = [r["in_a_row"]["steps"] for r in robot_records(ev)]
    assert robots["steps_ratio_to_teacher"] == pytest.approx(sum(steps) / (len(steps) * alone[-1]))
    assert robots["teacher_steps_same_starts"] == pytest.approx(alone[-1] / R)
    assert robots["mean_steps_per_round"] == pytest.approx(np.mean(steps) / R)


def test_without_resets_a_boat_on_the_shore_completes_no_later_round(tmp_path):
    """The sim's own rule: the boat is put back just inside, stopped, and the leeway holds it there."""
    ev = evaluate_run(line_config(tmp_path, resets=False), tmp_path, K)
    for r in robot_records(ev):
        sequence = r["in_a_row"]
        assert (sequence["completed"], sequence["clean"], sequence["round_contacts"]) == (1, 1, [0])
        assert sequence["steps"] is None and sequence["frames"] == R * 600 and sequence["boundary_contacts"] == 1
    robots = ev["robots"]["in_a_row"]
    assert (robots["rounds"], robots["clean"], robots["completed"]) == (12, 4, 4)
    assert robots["steps_ratio_to_teacher"] is None and ev["robots"]["success_rate"] == 1.0


def test_the_teacher_sails_every_round_in_a_row_clean_on_the_default_course(tmp_path):
    """The scripted teacher from varied starts, R rounds each; the robots turning left for ever complete none."""
    config = known_agent_run(tmp_path, TURN_LEFT, evaluate_max_steps=2_000)
    ev = evaluate_run(config, tmp_path, K)
    teacher = ev["teacher"]["in_a_row"]
    assert (teacher["rounds"], teacher["clean"], teacher["rate"]) == (K * R, K * R, 1.0)
    assert teacher["interval"] == wilson_interval(K * R, K * R)
    course = config.make_course()
    for r in ev["records"]:
        if r["boat"] == "teacher":
            assert r["in_a_row"]["round_contacts"] == [0] * R
            # no boat meets another here: the teacher among the robots sails as it sails alone
            assert r["in_a_row"]["steps"] == teacher_round_frames(config, course, config.world, r["start"], R)[-1]
        else:
            assert r["in_a_row"]["completed"] == 0 and r["in_a_row"]["frames"] == R * 2_000
    robots = ev["robots"]["in_a_row"]
    assert (robots["rounds"], robots["clean"], robots["rate"]) == (len(ROBOTS) * K * R, 0, 0.0)


FIRST_ROUND_KEYS = ("rounds", "successes", "success_rate", "success_interval", "completion_rate",
                    "mean_steps_per_round", "teacher_steps_same_starts", "steps_ratio_to_teacher",
                    "contacts_per_10k_frames")


def jittered_line(folder: Path, rounds: int) -> dict:
    """Straight-on robots from starts within 5 m and 20 deg of the line's: some meet both targets, some the
    shore first."""
    config = line_config(folder, evaluate_rounds_in_a_row=rounds, evaluate_start_jitter_m=5.0,
                         evaluate_heading_jitter_deg=20.0)
    return evaluate_run(config, folder, 4)


def circling(folder: Path, rounds: int) -> dict:
    """Robots turning left for ever on the default course, kept where they touch: no round, and contacts after
    the first round's frames that a first round must not count."""
    config = known_agent_run(folder, TURN_LEFT, resets=False, evaluate_rounds_in_a_row=rounds,
                             evaluate_max_steps=1_500)
    return evaluate_run(config, folder, 2)


@pytest.mark.parametrize("scenario", [jittered_line, circling])
def test_one_round_in_a_row_is_the_first_round_and_more_leave_the_first_rounds_figures_as_they_are(tmp_path,
                                                                                                   scenario):
    one, three = scenario(tmp_path / "one", 1), scenario(tmp_path / "three", R)
    for figures in (one["robots"], one["teacher"], *one["per_boat"].values()):
        row = figures["in_a_row"]
        assert (row["rounds"], row["clean"], row["rate"], row["interval"], row["completion_rate"]) == \
            (figures["rounds"], figures["successes"], figures["success_rate"], figures["success_interval"],
             figures["completion_rate"])
        for key in ("mean_steps_per_round", "teacher_steps_same_starts", "steps_ratio_to_teacher",
                    "contacts_per_10k_frames"):
            assert row[key] == figures[key], key
    for name in ("robots", "teacher"):
        assert {k: three[name][k] for k in FIRST_ROUND_KEYS} == {k: one[name][k] for k in FIRST_ROUND_KEYS}
    strip = [{k: v for k, v in r.items() if k != "in_a_row"} for r in three["records"]]
    assert strip == [{k: v for k, v in r.items() if k != "in_a_row"} for r in one["records"]]
    robots = [(r["in_a_row"], r["boundary_contacts"]) for r in robot_records(three)]
    if scenario is jittered_line:  # a mixed outcome, not a trivial one
        assert 0 < one["robots"]["successes"] < one["robots"]["rounds"]
    else:  # the first round judged by its own frames' contacts, the sequence by all of them
        assert all(seq["completed"] == 0 and seq["boundary_contacts"] > first for seq, first in robots)
        assert any(first > 0 for _, first in robots)


def report_run(config: ExperimentConfig, ev: dict, name: str) -> Run:
    evaluation = json.loads(json.dumps({k: v for k, v in ev.items() if k != "_track"}))
    summary = {"run": name, "config": config.as_dict(), "evaluation": evaluation, "wall_time_s": 1.0}
    return Run(Path(name), summary, np.zeros((0, 2)))


def without_in_a_row(run: Run) -> Run:
    """The run as a summary from before the figure existed."""
    ev = json.loads(json.dumps(run.summary["evaluation"]))
    for figures in (ev["robots"], ev["teacher"], *ev["per_boat"].values()):
        del figures["in_a_row"]
    for r in ev["records"]:
        del r["in_a_row"]
    return Run(Path("old"), {**run.summary, "run": "old", "evaluation": ev}, run.rows)


def test_the_reports_tables_show_the_rate_in_a_row_beside_the_first_rounds_when_a_summary_has_it(line_resets):
    config, ev = line_resets
    new = report_run(config, ev, "line")
    old = without_in_a_row(new)
    table = evaluation_table([new, old])
    assert "robots' clean rounds in a row" in table[0] and table[1].count("---") == 8
    assert table[2] == "| line | 2 | 100% | 33% [14%, 61%] (4/12) | 100% | 242 | 100% | 242 |"
    assert table[3].startswith("| old | 2 | 100% | - | 100% |")
    assert table[4] == "| **all random runs** | 8 robot rounds | 100.0% (8) | 33% [14%, 61%] (4/12) | 100.0% | - | " \
                       "100% | - |"
    assert "in a row" not in "\n".join(evaluation_table([old]))
    learners = learner_table([new])
    assert "| clean rounds in a row, training course |" in learners[0] and learners[1].count("---") == 9
    assert "| 100% [51%, 100%] (4/4) | 33% [14%, 61%] (4/12) |" in learners[2]
    assert "in a row" not in "\n".join(learner_table([old]))


def test_the_demo_ends_with_each_robots_rounds_clean_rounds_and_their_share():
    assert clean_rounds_line("robot1", 12, 10) == \
        "[demo] robot1: 12 rounds, 10 clean, clean share 83% (95 % Wilson interval 55%-95%)"
    assert clean_rounds_line("robot2", 0, 0) == "[demo] robot2: 0 rounds, 0 clean, clean share -"
