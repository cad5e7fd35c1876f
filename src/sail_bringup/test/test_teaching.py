"""The trainer's teaching from the robots' own states on a short bc run: the teacher takes robots over only while
its own boat is anchored and the agent learns exactly those frames as demonstrations; robots are put back at
varied starts only while they learn; the takeover and the restarts resume bit for bit, and a resume file whose
teaching state was tampered with is refused naming the field."""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest
from sail_agent.core import AgentConfig, Phase, SharedAgent
from sail_agent.core.checkpoint import encode_checkpoint, read_checkpoint
from sail_bringup.exp_config import LEARNER_VARIANTS, ExperimentConfig, TrainerConfig
from sail_bringup.exp_files import CHECKPOINT_NAME, CSV_NAME, RUN_STATE_NAME, SUMMARY_NAME, RunStateError
from sail_bringup.exp_loop import C_ROUNDS, FrameLoop, make_autopilot
from sail_bringup.exp_resume import RUN_STATE_FORMAT, RUN_STATE_VERSION
from sail_bringup.exp_teaching import LEARNING_PHASES, make_takeover
from sail_bringup.exp_trainer import Trainer
from sail_sim.core import World
from sail_teleop.core.takeover import Takeover

STEPS = 9_000  # RECORD, TEACH, ANCHOR, TEACH, ANCHOR, DONE
BC = {**LEARNER_VARIANTS["bc"], "pretrain_updates": 20, "hidden_units": 8, "batch_size": 8, "replay_capacity": 500}


def teaching_config(**trainer) -> ExperimentConfig:
    agent = AgentConfig(m=10, seed=0, total_steps=STEPS, teach_rounds=1, anchor_steps=2_500, **BC)
    values = {"takeover": True, "restart_every_rounds": 1, "checkpoint_every_steps": 500, "track_last_steps": 0,
              **trainer}
    return ExperimentConfig(agent=agent, trainer=TrainerConfig(**values))


CONFIG = teaching_config()


def new_loop(config: ExperimentConfig = CONFIG) -> FrameLoop:
    course = config.make_course()
    boats = config.trainer.boats
    return FrameLoop(config, World(config.world, course, boats),
                     SharedAgent(config.agent, boats, config.trainer.teacher_boats, 72), make_autopilot(config, course))


@pytest.fixture(scope="module")
def frames():
    """The run stepped frame by frame: per frame the phase from it on, the robots the teacher sailed, the boat in
    its control, the takeover, restart and demonstration counters, and the rounds completed; the loop."""
    loop = new_loop()
    rows = []
    for _ in range(STEPS):
        rounds_before = len(loop.round_log)
        loop.run(1)
        rows.append({"phase": loop.agent.phase, "taught": loop.taught.copy(), "in_control": loop.takeover.in_control,
                     "takeovers": loop.takeover.takeovers, "frames_in_control": loop.takeover.frames_in_control,
                     "restarts": loop.restarts.restarts, "demos": len(loop.agent.learner_step.demos),
                     "rounds": [boat for _, boat, _ in loop.round_log[rounds_before:]],
                     "pose": loop.world.observe().pose, "since": loop.takeover.since.copy(),
                     "best": loop.takeover.best_m.copy()})
    return rows, loop


def test_the_loop_watches_the_robots_only():
    takeover = make_takeover(CONFIG, CONFIG.make_course())
    assert isinstance(takeover, Takeover) and takeover.robots.tolist() == [1, 2]
    plain = new_loop(teaching_config(takeover=False, restart_every_rounds=0))
    assert plain.takeover is None and plain.restarts is None


def test_the_teacher_takes_robots_over_in_anchor_and_never_outside_it(frames):
    rows, loop = frames
    phases = [r["phase"] for r in rows]
    assert {Phase.RECORD, Phase.TEACH, Phase.ANCHOR, Phase.DONE} <= set(phases)
    taught_frames = 0
    for k, r in enumerate(rows):
        before = rows[k - 1] if k else {"takeovers": 0, "frames_in_control": 0}
        if r["phase"] is not Phase.ANCHOR:
            assert not r["taught"].any() and r["in_control"] == -1, k
            assert r["takeovers"] == before["takeovers"] and r["frames_in_control"] == before["frames_in_control"]
            continue
        assert r["taught"].sum() <= 1 and not r["taught"][0]  # one robot at a time, never the teacher's boat
        if r["taught"].any():
            taught_frames += 1
            assert r["in_control"] == int(np.flatnonzero(r["taught"])[0])
        else:
            assert r["in_control"] == -1
        assert r["frames_in_control"] - before["frames_in_control"] == int(r["taught"].any())
    assert rows[-1]["takeovers"] >= 2 and taught_frames == rows[-1]["frames_in_control"] > 0
    assert loop.takeover.takeovers == rows[-1]["takeovers"]


def test_the_agent_learns_each_taught_frame_as_one_demonstration(frames):
    """With the teacher anchored (old phase ANCHOR) and no TD term, the demonstrations grow by the robots the
    teacher sailed in the frame before, and by nothing else."""
    rows, _ = frames
    checked = 0
    for k in range(1, len(rows)):
        if rows[k - 1]["phase"] is Phase.ANCHOR:
            assert rows[k]["demos"] - rows[k - 1]["demos"] == int(rows[k - 1]["taught"].sum()), k
            checked += int(rows[k - 1]["taught"].any())
    assert checked > 0


def test_restarts_happen_only_while_the_robots_learn_near_their_own_starts(frames):
    rows, loop = frames
    course = CONFIG.make_course()
    jitter, turn = CONFIG.trainer.evaluate_start_jitter_m, math.radians(CONFIG.trainer.evaluate_heading_jitter_deg)
    expected = 0
    for k, r in enumerate(rows):
        before = rows[k - 1]["restarts"] if k else 0
        due = [b for b in r["rounds"] if b != 0 and r["phase"] in LEARNING_PHASES and b != r["in_control"]]
        assert r["restarts"] - before == len(due), k
        expected += len(due)
        for b in due:
            x, y, yaw = course.starts[b % len(course.starts)]
            assert math.hypot(r["pose"][b, 0] - x, r["pose"][b, 1] - y) <= jitter
            assert abs(math.remainder(r["pose"][b, 2] - yaw, 2 * math.pi)) <= turn + 1e-9
            row = b - 1
            assert r["since"][row, 0] == 0 and r["best"][row] == math.inf  # its progress counted from there
    assert expected == rows[-1]["restarts"] == loop.restarts.restarts >= 1
    assert loop.restarts.rounds[0] == loop.counts[C_ROUNDS, 0] > 0  # the teacher's rounds counted, never restarted


def test_a_round_completed_in_done_restarts_nobody(frames):
    _, loop = frames
    assert loop.agent.phase is Phase.DONE
    held = loop.restarts.restarts
    loop.world.place_boat(1, -58.0, 0.0, math.pi, velocity_body_mps=(3.0, 0.0), target_index=1)
    rounds = int(loop.counts[C_ROUNDS, 1])
    for _ in range(40):
        loop.run(1)
        if loop.counts[C_ROUNDS, 1] > rounds:
            break
    assert loop.counts[C_ROUNDS, 1] == rounds + 1
    assert loop.restarts.restarts == held
    assert loop.world.observe().pose[1, 0] < -58.0  # left where it completed the round


# --- resume ------------------------------------------------------------------------------------------------


def interrupted(folder) -> tuple[Trainer, dict]:
    """The run stopped at the first resume file at which the teacher sails a robot; the teaching state then."""
    trainer = Trainer(CONFIG, folder)
    outcome = trainer.train(should_stop=lambda step: trainer.loop.takeover.in_control >= 0)
    assert outcome.status == "interrupted" and (folder / RUN_STATE_NAME).exists()
    assert trainer.loop.agent.phase is Phase.ANCHOR and trainer.loop.taught.any()
    return trainer, {"takeover": trainer.loop.takeover.state(), "restarts": trainer.loop.restarts.state(),
                     "taught": trainer.loop.taught.tolist()}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """An uninterrupted run's folder, a stopped run's resume file, and that run resumed to its end."""
    base = tmp_path_factory.mktemp("teaching")
    plain = Trainer(CONFIG, base / "plain")
    assert plain.train().status == "trained"
    plain.write_results()
    _, teaching = interrupted(base / "resumed")
    stopped = base / "stopped_state.npz"
    shutil.copyfile(base / "resumed" / RUN_STATE_NAME, stopped)
    resumed = Trainer(CONFIG, base / "resumed")
    assert resumed.resumed_from_step is not None and resumed.resumed_from_step < STEPS
    restored = {"takeover": resumed.loop.takeover.state(), "restarts": resumed.loop.restarts.state(),
                "taught": resumed.loop.taught.tolist()}
    assert restored == teaching
    assert resumed.train().status == "trained"
    resumed.write_results()
    return base / "plain", base / "resumed", stopped, (plain, resumed)


def test_a_resumed_run_ends_as_the_uninterrupted_one(runs):
    plain, resumed, _, trainers = runs
    assert (plain / CHECKPOINT_NAME).read_bytes() == (resumed / CHECKPOINT_NAME).read_bytes()
    assert (plain / CSV_NAME).read_bytes() == (resumed / CSV_NAME).read_bytes()
    a, b = (json.loads((f / SUMMARY_NAME).read_text()) for f in (plain, resumed))
    for key in ("per_boat", "phases", "takeover", "restarts", "steps"):
        assert a[key] == b[key], key
    assert a["takeover"]["takeovers"] >= 2 and a["restarts"] >= 1
    params = [SharedAgent.load(f / CHECKPOINT_NAME).network.params for f in (plain, resumed)]
    for name, value in params[0].items():
        np.testing.assert_array_equal(params[1][name], value, err_msg=name)
    first, second = trainers
    assert first.loop.takeover.state() == second.loop.takeover.state()
    assert first.loop.restarts.state() == second.loop.restarts.state()
    assert first.loop.round_log == second.loop.round_log


def write_teaching(folder, stopped, change) -> None:
    """``folder``'s resume file: the stopped run's, with ``change(teaching)`` applied to loop.teaching."""
    header, arrays = read_checkpoint(stopped, "stopped", RUN_STATE_FORMAT, RUN_STATE_VERSION)
    change(header["loop"]["teaching"])
    folder.mkdir(parents=True, exist_ok=True)
    (folder / RUN_STATE_NAME).write_bytes(encode_checkpoint(header, arrays, RUN_STATE_FORMAT, RUN_STATE_VERSION))


def test_the_teaching_state_decides_the_resumed_run(runs, tmp_path):
    """A resume file with a valid teaching state that is not the run's (the robot in the teacher's hands given
    back) resumes, and ends elsewhere: what resumes the run bit for bit is the saved state."""
    plain, _, stopped, _ = runs

    def give_back(teaching):
        assert teaching["takeover"]["in_control"] in (1, 2)
        teaching["takeover"]["in_control"] = -1
        teaching["taught"] = [False, False, False]

    write_teaching(tmp_path, stopped, give_back)
    trainer = Trainer(CONFIG, tmp_path)
    assert trainer.loop.takeover.in_control == -1
    assert trainer.train().status == "trained"
    trainer.write_results()
    assert (plain / CHECKPOINT_NAME).read_bytes() != (tmp_path / CHECKPOINT_NAME).read_bytes()


def _set(path, value):
    def change(teaching):
        *parents, last = path
        node = teaching
        for key in parents:
            node = node[key]
        node[last] = value
    return change


def _delete(path):
    def change(teaching):
        *parents, last = path
        node = teaching
        for key in parents:
            node = node[key]
        del node[last]
    return change


@pytest.mark.parametrize("change, match", [
    (_set(("takeover", "in_control"), 7), r"'loop\.teaching\.takeover\.in_control' is 7, not -1 or a robot"),
    (_set(("takeover", "in_control"), 0), r"'loop\.teaching\.takeover\.in_control' is 0, not -1 or a robot"),
    (_delete(("takeover", "since")), r"'loop\.teaching\.takeover' is not the takeover's state"),
    (_set(("takeover", "held_frames"), -1), r"loop\.teaching\.takeover\.held_frames"),
    (_set(("takeover", "best_m"), [1.0]), r"'loop\.teaching\.takeover\.best_m' is not a distance"),
    (_set(("takeover", "best_m"), [-1.0, None]), r"loop\.teaching\.takeover\.best_m"),
    (_set(("takeover", "since"), [[0, 0], [0, 5]]), r"loop\.teaching\.takeover\.since"),
    (_set(("takeover", "since"), [[0, 0], [0]]), r"'loop\.teaching\.takeover\.since' is not a pair per robot"),
    (_delete(("takeover", "pilots", "2")), r"'loop\.teaching\.takeover\.pilots' is not a teacher's state per robot"),
    (_set(("takeover", "pilots", "1", "target_index"), 2), r"loop\.teaching\.takeover\.pilots\.1\.target_index"),
    (_set(("takeover", "pilots", "2", "side"), 3), r"loop\.teaching\.takeover\.pilots\.2\.side"),
    (_set(("takeover",), None), r"'loop\.teaching\.takeover' does not match the run's configuration"),
    (_set(("taught",), [False, True]), r"'loop\.teaching\.taught' is not a bool per boat"),
    (_set(("taught",), [0, 1, 0]), r"'loop\.teaching\.taught' is not a bool per boat"),
    (_delete(("taught",)), r"'loop\.teaching' is not the teaching's state"),
    (_set(("restarts", "rounds"), [0, 0]), r"'loop\.teaching\.restarts\.rounds' is not a count per boat"),
    (_set(("restarts", "restarts"), -2), r"loop\.teaching\.restarts\.restarts"),
    (_delete(("restarts", "rng")), r"'loop\.teaching\.restarts' is not the restarts' state"),
    (_set(("restarts", "rng"), {"bit_generator": "MT19937"}), r"loop\.teaching\.restarts\.rng"),
])
def test_a_tampered_teaching_state_is_refused_naming_the_field(runs, tmp_path, change, match):
    _, _, stopped, _ = runs
    write_teaching(tmp_path, stopped, lambda teaching: None)
    Trainer(CONFIG, tmp_path)  # the untouched state resumes
    write_teaching(tmp_path, stopped, change)
    with pytest.raises(RunStateError, match=match):
        Trainer(CONFIG, tmp_path)


def test_a_resume_file_without_the_teaching_state_is_refused(runs, tmp_path):
    _, _, stopped, _ = runs
    header, arrays = read_checkpoint(stopped, "stopped", RUN_STATE_FORMAT, RUN_STATE_VERSION)
    del header["loop"]["teaching"]
    (tmp_path / RUN_STATE_NAME).write_bytes(encode_checkpoint(header, arrays, RUN_STATE_FORMAT, RUN_STATE_VERSION))
    with pytest.raises(RunStateError, match="field 'loop' is not the frame loop's state"):
        Trainer(CONFIG, tmp_path)


def test_a_takeover_runs_state_does_not_resume_a_run_without_one(runs, tmp_path):
    """The configurations differ: the run's own check refuses the file before its teaching state is read."""
    _, _, stopped, _ = runs
    shutil.copyfile(stopped, tmp_path / RUN_STATE_NAME)
    with pytest.raises(RunStateError, match="takeover"):
        Trainer(teaching_config(takeover=False), tmp_path)
