"""The trainer's teaching from the robots' own states on a short bc run with the world's restarts on: the teacher's
supervision runs in every phase but its offers are taken only while its own boat is anchored, and the agent
learns exactly those frames as demonstrations, each run of taken frames one takeover; every boat is restarted in
the first frame it is not anchored after each round, in every phase; the evaluation sails without restarts or
takeover; the takeover and the world's restart draws resume bit for bit, and a resume file whose teaching or
restart state was tampered with is refused naming the field."""

from __future__ import annotations

from dataclasses import fields, replace
import json
import math
import shutil

import numpy as np
import pytest
from sail_agent.core import NO_TEACHER, STRAIGHT, AgentConfig, Phase, SharedAgent, preset_values
from sail_agent.core.checkpoint import encode_checkpoint, read_checkpoint
from sail_bringup.exp_config import ExperimentConfig, TrainerConfig
from sail_bringup.exp_evaluate import _evaluation_loop, evaluate_condition
from sail_bringup.exp_files import CHECKPOINT_NAME, CSV_NAME, RUN_STATE_NAME, SUMMARY_NAME, RunStateError
from sail_bringup.exp_loop import C_ROUNDS, FrameLoop, make_autopilot
from sail_bringup.exp_resume import RUN_STATE_FORMAT, RUN_STATE_VERSION
from sail_bringup.exp_teaching import make_takeover, teacher_takes
from sail_bringup.exp_trainer import Trainer
from sail_sim.core import World, WorldConfig
from sail_sim.core.starts import jittered_start
from sail_sim.core.world import RESTART_SEED_WORD, world_state
from sail_teleop.core.takeover import Takeover

STEPS = 9_000  # RECORD, TEACH, ANCHOR, TEACH, ANCHOR, TEACH, DONE
BC = {**preset_values("bc"), "pretrain_updates": 20, "hidden_units": 8, "batch_size": 8, "replay_capacity": 500}
WORLD = WorldConfig(restart_every_rounds=1, restart_start_jitter_m=5.0, restart_heading_jitter_deg=45.0)


def teaching_config(world: WorldConfig = WORLD, takeover: bool = True, **trainer) -> ExperimentConfig:
    agent = AgentConfig(m=10, seed=0, total_steps=STEPS, teach_rounds=1, anchor_steps=2_500, **BC, takeover=takeover)
    values = {"checkpoint_every_steps": 500, "track_last_steps": 0, **trainer}
    return ExperimentConfig(agent=agent, world=world, trainer=TrainerConfig(**values))


CONFIG = teaching_config()


def new_loop(config: ExperimentConfig = CONFIG) -> FrameLoop:
    course = config.make_course()
    boats = config.trainer.boats
    return FrameLoop(config, World(config.world, course, boats),
                     SharedAgent(config.agent, boats, config.trainer.teacher_boats, 72), make_autopilot(config, course))


def fresh_restart_state(seed: int = 0) -> dict:
    return np.random.Generator(np.random.PCG64([seed, RESTART_SEED_WORD])).bit_generator.state


@pytest.fixture(scope="module")
def frames():
    """The run stepped frame by frame: per frame the phase from it on, the robots the teacher sailed, the boat in
    its control and for how long, the takeover and demonstration counters, the boats that completed a round, and
    the world's poses, yaw rates applied, anchoring and rounds since each boat's start; the loop."""
    loop = new_loop()
    rows = []
    for _ in range(STEPS):
        rounds_before = len(loop.round_log)
        loop.run(1)
        rows.append({"phase": loop.agent.phase, "taught": loop.taught.copy(), "in_control": loop.takeover.in_control,
                     "held_frames": loop.takeover.held_frames, "takeovers": loop.takeover.takeovers,
                     "frames_in_control": loop.takeover.frames_in_control, "demos": len(loop.agent.learner_step.demos),
                     "rounds": [boat for _, boat, _ in loop.round_log[rounds_before:]],
                     "pose": loop.world.observe().pose, "applied": loop.world.observe().applied_yaw_rate_radps,
                     "anchored": loop.world.anchored,
                     "since_start": loop.world.rounds_completed})
    return rows, loop


def test_the_loop_watches_the_robots_only():
    takeover = make_takeover(CONFIG, CONFIG.make_course())
    assert isinstance(takeover, Takeover) and takeover.robots.tolist() == [1, 2]
    assert sorted(takeover.pilots) == [1, 2]
    assert new_loop(teaching_config(takeover=False)).takeover is None
    assert "restart_every_rounds" not in {f.name for f in fields(TrainerConfig)}  # the world's rule now


A, T = Phase.ANCHOR, Phase.TEACH


@pytest.mark.parametrize("taught_before, phases, counts", [
    # taken, taken again (the same takeover), not taken, taken again: a second takeover in the same hold
    ([False, False, False], (A, A, T, A), [(1, 1, 1), (2, 1, 2), (3, 1, 2), (4, 2, 3)]),
    # the hold begun while the teacher's boat sails, held over into ANCHOR: one takeover, at its first taken frame
    ([False, False, False], (T, T, A, A), [(1, 0, 0), (2, 0, 0), (3, 1, 1), (4, 1, 2)]),
    # robot1 taken the frame before (as ``taught`` says): its frames go on, no new takeover
    ([False, True, False], (A, A), [(1, 0, 1), (2, 0, 2)]),
    # another robot taken the frame before: robot1's first frame is a new takeover
    ([False, False, True], (A, A), [(1, 1, 1), (2, 1, 2)]),
], ids=["interrupted", "held-over", "going-on", "other-robot"])
def test_teacher_takes_applies_the_proposal_in_anchor_only_and_counts_what_it_takes(taught_before, phases, counts):
    """robot1 heading for the east shore 5 m off: the supervision proposes it every frame; in ANCHOR the proposal
    replaces robot1's action and its frame is counted, a takeover when robot1 was not taken the frame before; in
    TEACH it is not taken (and the hold goes on)."""
    course = CONFIG.make_course()
    world = World(CONFIG.world, course, CONFIG.trainer.boats)
    world.place_boat(1, 95.0, 0.0, 0.0)
    world.place_boat(2, 0.0, 0.0, 0.0)
    obs = world.observe()
    takeover, twin = make_takeover(CONFIG, course), make_takeover(CONFIG, course)
    taught, offers = np.array(taught_before), np.zeros(3, dtype=np.int64)
    got = []
    for phase in phases:
        boat, action = twin.propose(obs)
        assert boat == 1 and action != STRAIGHT
        actions = np.full(3, STRAIGHT)
        teacher_takes(takeover, obs, phase, actions, taught, offers)
        assert offers.tolist() == [NO_TEACHER, action, NO_TEACHER]
        taken = phase is Phase.ANCHOR
        assert actions.tolist() == [STRAIGHT, action if taken else STRAIGHT, STRAIGHT]
        assert taught.tolist() == [False, taken, False]
        got.append((takeover.held_frames, takeover.takeovers, takeover.frames_in_control))
    assert got == counts


def test_teacher_takes_nobody_when_nobody_is_in_trouble():
    course = CONFIG.make_course()
    world = World(CONFIG.world, course, CONFIG.trainer.boats)
    world.place_boat(1, -20.0, 0.0, 0.0)
    world.place_boat(2, 0.0, 0.0, 0.0)
    taught, offers = np.ones(3, dtype=bool), np.zeros(3, dtype=np.int64)
    nobody = make_takeover(CONFIG, course)
    actions = np.full(3, STRAIGHT)
    teacher_takes(nobody, world.observe(), Phase.ANCHOR, actions, taught, offers)
    assert offers.tolist() == [NO_TEACHER] * 3 and not taught.any() and actions.tolist() == [STRAIGHT] * 3
    assert (nobody.in_control, nobody.takeovers, nobody.frames_in_control) == (-1, 0, 0)


def test_the_teacher_takes_robots_over_in_anchor_and_never_outside_it(frames):
    rows, loop = frames
    phases = [r["phase"] for r in rows]
    assert {Phase.RECORD, Phase.TEACH, Phase.ANCHOR, Phase.DONE} <= set(phases)
    taught_frames = watched_outside = 0
    for k, r in enumerate(rows):
        before = rows[k - 1] if k else {"takeovers": 0, "frames_in_control": 0, "taught": np.zeros(3, dtype=bool)}
        if r["phase"] is not Phase.ANCHOR:
            assert not r["taught"].any(), k
            assert r["takeovers"] == before["takeovers"] and r["frames_in_control"] == before["frames_in_control"], k
            watched_outside += int(r["in_control"] >= 0)
            continue
        assert r["taught"].sum() <= 1 and not r["taught"][0]  # one robot at a time, never the teacher's boat
        if r["taught"].any():
            taught_frames += 1
            assert r["in_control"] == int(np.flatnonzero(r["taught"])[0])
        else:
            assert r["in_control"] == -1  # in ANCHOR every proposal is taken
        assert r["frames_in_control"] - before["frames_in_control"] == int(r["taught"].any())
        assert r["takeovers"] - before["takeovers"] == int((r["taught"] & ~before["taught"]).any()), k
    assert rows[-1]["takeovers"] >= 2 and taught_frames == rows[-1]["frames_in_control"] > 0
    assert watched_outside > 0  # the supervision runs on outside ANCHOR; its proposals are not taken there
    assert loop.takeover.takeovers == rows[-1]["takeovers"]


def test_a_takeover_held_over_from_teach_into_anchor_is_counted_once(frames):
    """Each run of frames in which the teacher sails a robot is one takeover; two of the runs begin in the first
    frame of ANCHOR with the hold begun in TEACH (the proposals not taken there): counted at their first taken
    frame, once each."""
    rows, loop = frames
    runs, held_over = [], []
    for k, r in enumerate(rows):
        before = rows[k - 1]["taught"] if k else np.zeros(3, dtype=bool)
        for b in np.flatnonzero(r["taught"] & ~before):
            runs.append(k)
            if r["held_frames"] > 1:
                assert rows[k - 1]["phase"] is Phase.TEACH and r["phase"] is Phase.ANCHOR, k
                assert rows[k - 1]["in_control"] == b and rows[k - 1]["held_frames"] == r["held_frames"] - 1, k
                held_over.append((k, int(b), r["held_frames"]))
    assert held_over == [(2608, 1, 1409), (6414, 2, 760)]
    assert loop.takeover.takeovers == rows[-1]["takeovers"] == len(runs) == 11
    assert loop.takeover.frames_in_control == sum(int(r["taught"].any()) for r in rows) == 4051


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


def restart_draws(seed: int = 0) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64([seed, RESTART_SEED_WORD]))


def next_start(course, boat: int, rng: np.random.Generator) -> np.ndarray:
    """``boat``'s varied start from ``rng``'s next draw, as the World's restart draws it."""
    return jittered_start(course, course.start_poses(3)[boat], WORLD.restart_start_jitter_m,
                          WORLD.restart_heading_jitter_deg, rng)


def sailed_from(course, boat: int, start, yaw_rate: float) -> list[float]:
    """The pose ``boat`` reaches in one frame at ``yaw_rate`` from ``start`` at rest, in the run's steady wind (a
    world of its own: the boats do not meet)."""
    world = World(replace(WORLD, restart_every_rounds=0), course, CONFIG.trainer.boats)
    world.place_boat(boat, *start)
    rates = np.zeros(3)
    rates[boat] = yaw_rate
    world.step(rates)
    return world.observe().pose[boat].tolist()


def test_every_round_restarts_its_boat_in_every_phase(frames):
    """Each round completed (the teacher's in RECORD and TEACH, the robots' in TEACH and ANCHOR) is seen in the
    boat's last target, a round since its start; the boat is held there while it is anchored (the teacher through
    ANCHOR after its round in TEACH) and sails from its next varied start, the restarts' draws in their order, in
    the first frame it is not, its rounds since the start cleared; anchored boats complete none."""
    rows, loop = frames
    course = CONFIG.make_course()
    rng = restart_draws()
    rounds, held, restarted = set(), set(), set()
    due: set[int] = set()
    n_restarts = 0
    for k, r in enumerate(rows):
        for b in sorted(due):
            if r["anchored"][b]:
                assert r["pose"][b].tolist() == rows[k - 1]["pose"][b].tolist(), (k, b)
                held.add((r["phase"], b))
            else:
                start = next_start(course, b, rng)
                assert r["pose"][b].tolist() == sailed_from(course, b, start, r["applied"][b]), (k, b)
                restarted.add((r["phase"], b))
                due.remove(b)
                n_restarts += 1
        for b in r["rounds"]:
            assert not r["anchored"][b] and b not in due, (k, b)
            assert course.inside_target(1, r["pose"][b][:2]).tolist() == [True], (k, b)
            rounds.add((r["phase"], b))
            assert (r["phase"] is not Phase.ANCHOR) if b == 0 else (r["phase"] is not Phase.RECORD), (k, b)
            due.add(b)
        assert r["since_start"].tolist() == [int(b in due) for b in range(3)], k
    assert rounds == {(Phase.RECORD, 0), (Phase.TEACH, 0), (Phase.ANCHOR, 1), (Phase.ANCHOR, 2)}
    assert held == {(Phase.ANCHOR, 0)}
    # the teacher's round in RECORD ends RECORD: it sails from its start in TEACH
    assert restarted == {(Phase.TEACH, 0), (Phase.ANCHOR, 1), (Phase.ANCHOR, 2)}
    assert n_restarts == len(loop.round_log) == int(loop.counts[C_ROUNDS].sum()) == 10 and not due
    assert loop.world.restart_rng.bit_generator.state == rng.bit_generator.state != fresh_restart_state()


def test_a_round_completed_in_done_restarts_the_boat_too(frames):
    _, loop = frames
    course = CONFIG.make_course()
    assert loop.agent.phase is Phase.DONE
    assert loop.world.rounds_completed.tolist() == [0, 0, 0]  # nobody due: the boat placed stays where it is put
    loop.world.place_boat(1, -58.0, 0.0, math.pi, velocity_body_mps=(3.0, 0.0), target_index=1)
    rounds = int(loop.counts[C_ROUNDS, 1])
    for _ in range(40):
        loop.run(1)
        if loop.counts[C_ROUNDS, 1] > rounds:
            break
    assert loop.counts[C_ROUNDS, 1] == rounds + 1
    pose = loop.world.observe().pose[1]
    assert course.inside_target(1, pose[:2]).tolist() == [True] and loop.world.rounds_completed.tolist() == [0, 1, 0]
    rng = restart_draws()
    rng.bit_generator.state = loop.world.restart_rng.bit_generator.state
    start = next_start(course, 1, rng)
    loop.run(1)
    obs = loop.world.observe()
    assert obs.pose[1].tolist() == sailed_from(course, 1, start, obs.applied_yaw_rate_radps[1])  # from its start
    assert loop.world.rounds_completed.tolist() == [0, 0, 0]
    assert loop.world.restart_rng.bit_generator.state == rng.bit_generator.state


# --- resume ------------------------------------------------------------------------------------------------


def interrupted(folder) -> tuple[Trainer, dict]:
    """The run stopped at the first resume file at which the teacher sails a robot; the teaching and world state
    then."""
    trainer = Trainer(CONFIG, folder)
    outcome = trainer.train(should_stop=lambda step: bool(trainer.loop.taught.any()))
    assert outcome.status == "interrupted" and (folder / RUN_STATE_NAME).exists()
    assert trainer.loop.agent.phase is Phase.ANCHOR and trainer.loop.takeover.in_control >= 0
    return trainer, {"takeover": trainer.loop.takeover.state(), "taught": trainer.loop.taught.tolist(),
                     "restart_rng": trainer.loop.world.restart_rng.bit_generator.state}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """An uninterrupted run's folder, a stopped run's resume file, and that run resumed to its end."""
    base = tmp_path_factory.mktemp("teaching")
    plain = Trainer(CONFIG, base / "plain")
    assert plain.train().status == "trained"
    plain.write_results()
    _, teaching = interrupted(base / "resumed")
    assert teaching["restart_rng"] != fresh_restart_state()  # boats were restarted before the stop
    stopped = base / "stopped_state.npz"
    shutil.copyfile(base / "resumed" / RUN_STATE_NAME, stopped)
    resumed = Trainer(CONFIG, base / "resumed")
    assert resumed.resumed_from_step is not None and resumed.resumed_from_step < STEPS
    restored = {"takeover": resumed.loop.takeover.state(), "taught": resumed.loop.taught.tolist(),
                "restart_rng": resumed.loop.world.restart_rng.bit_generator.state}
    assert restored == teaching
    assert resumed.train().status == "trained"
    resumed.write_results()
    assert resumed.loop.world.restart_rng.bit_generator.state != teaching["restart_rng"]  # and after it
    return base / "plain", base / "resumed", stopped, (plain, resumed)


def test_the_resume_file_holds_the_teaching_and_the_worlds_restart_draws(runs):
    _, _, stopped, _ = runs
    header, _ = read_checkpoint(stopped, "stopped", RUN_STATE_FORMAT, RUN_STATE_VERSION)
    assert set(header["loop"]["teaching"]) == {"takeover", "taught"}
    assert set(header["world"]) == {"frame", "rng", "wind_shift_rad", "wind_gust_fraction", "restart_rng"}
    assert header["world"]["restart_rng"]["bit_generator"] == "PCG64"
    assert header["config"]["world"]["restart_every_rounds"] == 1


def test_a_resumed_run_ends_as_the_uninterrupted_one(runs):
    plain, resumed, _, trainers = runs
    assert (plain / CHECKPOINT_NAME).read_bytes() == (resumed / CHECKPOINT_NAME).read_bytes()
    assert (plain / CSV_NAME).read_bytes() == (resumed / CSV_NAME).read_bytes()
    a, b = (json.loads((f / SUMMARY_NAME).read_text()) for f in (plain, resumed))
    for key in ("per_boat", "phases", "takeover", "steps"):
        assert a[key] == b[key], key
    assert "restarts" not in a
    assert a["takeover"]["takeovers"] >= 2 and a["per_boat"]["robot1"]["rounds"] >= 1
    params = [SharedAgent.load(f / CHECKPOINT_NAME).network.params for f in (plain, resumed)]
    for name, value in params[0].items():
        np.testing.assert_array_equal(params[1][name], value, err_msg=name)
    first, second = trainers
    assert first.loop.takeover.state() == second.loop.takeover.state()
    assert first.loop.round_log == second.loop.round_log
    (values, arrays), (again, again_arrays) = world_state(first.loop.world), world_state(second.loop.world)
    assert values == again
    for key, array in arrays.items():
        np.testing.assert_array_equal(again_arrays[key], array, err_msg=key)


def write_state(folder, stopped, change) -> None:
    """``folder``'s resume file: the stopped run's, with ``change(header)`` applied."""
    header, arrays = read_checkpoint(stopped, "stopped", RUN_STATE_FORMAT, RUN_STATE_VERSION)
    change(header)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / RUN_STATE_NAME).write_bytes(encode_checkpoint(header, arrays, RUN_STATE_FORMAT, RUN_STATE_VERSION))


def test_the_teaching_state_decides_the_resumed_run(runs, tmp_path):
    """A resume file with a valid teaching state that is not the run's (the robot in the teacher's hands given
    back) resumes, and ends elsewhere: what resumes the run bit for bit is the saved state."""
    plain, _, stopped, _ = runs

    def give_back(header):
        teaching = header["loop"]["teaching"]
        assert teaching["takeover"]["in_control"] in (1, 2)
        teaching["takeover"]["in_control"] = -1
        teaching["taught"] = [False, False, False]

    write_state(tmp_path, stopped, give_back)
    trainer = Trainer(CONFIG, tmp_path)
    assert trainer.loop.takeover.in_control == -1
    assert trainer.train().status == "trained"
    trainer.write_results()
    assert (plain / CHECKPOINT_NAME).read_bytes() != (tmp_path / CHECKPOINT_NAME).read_bytes()


def test_the_restart_draws_decide_the_resumed_run(runs, tmp_path):
    """The world's restart generator put back to its seeded start: the run resumes, and its rounds after the stop
    (and so its end) differ from the uninterrupted run's."""
    plain, _, stopped, trainers = runs

    def rewind(header):
        header["world"]["restart_rng"] = fresh_restart_state()

    write_state(tmp_path, stopped, rewind)
    trainer = Trainer(CONFIG, tmp_path)
    assert trainer.loop.world.restart_rng.bit_generator.state == fresh_restart_state()
    stop = trainer.resumed_from_step
    assert trainer.train().status == "trained"
    logs = (trainer.loop.round_log, trainers[0].loop.round_log)
    before_stop = [[row for row in log if row[0] <= stop] for log in logs]
    assert before_stop[0] == before_stop[1] and len(before_stop[0]) >= 1
    assert logs[0] != logs[1]
    trainer.write_results()
    assert (plain / CHECKPOINT_NAME).read_bytes() != (tmp_path / CHECKPOINT_NAME).read_bytes()


def _at(path):
    """The node of the resume file's header at ``path`` but the last key, and that key."""
    def node_of(header):
        *parents, last = path
        node = header
        for key in parents:
            node = node[key]
        return node, last
    return node_of


def _set(path, value):
    def change(header):
        node, last = _at(path)(header)
        node[last] = value
    return change


def _delete(path):
    def change(header):
        node, last = _at(path)(header)
        del node[last]
    return change


TEACHING = ("loop", "teaching")
TAKEOVER = (*TEACHING, "takeover")
LAST_XY = (*TAKEOVER, "last_xy")
NOT_POSITIONS = r"'loop\.teaching\.takeover\.last_xy' is not null or \[x, y\] per robot"


@pytest.mark.parametrize("change, match", [
    (_set((*TAKEOVER, "in_control"), 7), r"'loop\.teaching\.takeover\.in_control' is 7, not -1 or a robot"),
    (_set((*TAKEOVER, "in_control"), 0), r"'loop\.teaching\.takeover\.in_control' is 0, not -1 or a robot"),
    (_delete((*TAKEOVER, "since")), r"'loop\.teaching\.takeover' is not the takeover's state"),
    (_delete((*TAKEOVER, "target")), r"'loop\.teaching\.takeover' is not the takeover's state"),
    (_set((*TAKEOVER, "held_frames"), -1), r"loop\.teaching\.takeover\.held_frames"),
    (_set((*TAKEOVER, "mark_m"), [1.0]), r"'loop\.teaching\.takeover\.mark_m' is not a distance"),
    (_set((*TAKEOVER, "mark_m"), [-1.0, None]), r"loop\.teaching\.takeover\.mark_m"),
    (_set((*TAKEOVER, "since"), [0, -5]), r"loop\.teaching\.takeover\.since"),
    (_set((*TAKEOVER, "since"), [[0, 0], [0, 0]]), r"loop\.teaching\.takeover\.since"),
    (_set((*TAKEOVER, "since"), [0]), r"'loop\.teaching\.takeover\.since' is not a count per robot"),
    (_set((*TAKEOVER, "target"), [0, 2]), r"loop\.teaching\.takeover\.target"),
    (_set((*TAKEOVER, "target"), [-1, 0]), r"loop\.teaching\.takeover\.target"),
    (_set((*TAKEOVER, "target"), [0, 1, 0]), r"'loop\.teaching\.takeover\.target' is not a count per robot"),
    (_delete(LAST_XY), r"'loop\.teaching\.takeover' is not the takeover's state"),
    (_set(LAST_XY, None), NOT_POSITIONS),
    (_set(LAST_XY, [[0.0, 0.0]]), NOT_POSITIONS),
    (_set(LAST_XY, [[0.0, 0.0], [1.0]]), NOT_POSITIONS),
    (_set(LAST_XY, [None, 3.0]), NOT_POSITIONS),
    (_set(LAST_XY, [[0.0, "x"], None]), r"'loop\.teaching\.takeover\.last_xy' is 'x', expected a number"),
    (_set(LAST_XY, [None, [True, 0.0]]), r"'loop\.teaching\.takeover\.last_xy' is True, expected a number"),
    (_set(LAST_XY, [[1e16, 0.0], None]), r"'loop\.teaching\.takeover\.last_xy' is 1e\+16, expected a number"),
    (_delete((*TAKEOVER, "pilots", "2")), r"'loop\.teaching\.takeover\.pilots' is not a teacher's state per robot"),
    (_set((*TAKEOVER, "pilots", "1", "target_index"), 2), r"loop\.teaching\.takeover\.pilots\.1\.target_index"),
    (_set((*TAKEOVER, "pilots", "2", "side"), 3), r"loop\.teaching\.takeover\.pilots\.2\.side"),
    (_set(TAKEOVER, None), r"'loop\.teaching\.takeover' does not match the run's configuration"),
    (_set((*TEACHING, "taught"), [False, True]), r"'loop\.teaching\.taught' is not a bool per boat"),
    (_set((*TEACHING, "taught"), [0, 1, 0]), r"'loop\.teaching\.taught' is not a bool per boat"),
    (_delete((*TEACHING, "taught")), r"'loop\.teaching' is not the teaching's state"),
    (_set((*TEACHING, "restarts"), None), r"'loop\.teaching' is not the teaching's state"),
    (_set(("world", "restart_rng"), {"bit_generator": "MT19937"}), r"field 'world\.restart_rng' is not a PCG64"),
    (_set(("world", "restart_rng", "state", "inc"), 2), r"field 'world\.restart_rng' is not a PCG64"),
    (_delete(("world", "restart_rng")), r"field 'world' is not a world's state"),
])
def test_a_tampered_teaching_or_restart_state_is_refused_naming_the_field(runs, tmp_path, change, match):
    _, _, stopped, _ = runs
    write_state(tmp_path, stopped, lambda header: None)
    Trainer(CONFIG, tmp_path)  # the untouched state resumes
    write_state(tmp_path, stopped, change)
    with pytest.raises(RunStateError, match=match):
        Trainer(CONFIG, tmp_path)


def test_a_resume_file_without_the_teaching_state_is_refused(runs, tmp_path):
    _, _, stopped, _ = runs
    write_state(tmp_path, stopped, _delete(TEACHING))
    with pytest.raises(RunStateError, match="field 'loop' is not the frame loop's state"):
        Trainer(CONFIG, tmp_path)


@pytest.mark.parametrize("config, match", [
    (teaching_config(takeover=False), "takeover"),
    (teaching_config(world=replace(WORLD, restart_every_rounds=0)), "restart_every_rounds"),
    (teaching_config(world=replace(WORLD, restart_start_jitter_m=2.0)), "restart_start_jitter_m"),
], ids=["takeover", "restarts", "jitter"])
def test_a_state_does_not_resume_a_run_configured_otherwise(runs, tmp_path, config, match):
    """The configurations differ: the run's own check refuses the file before its teaching state is read."""
    _, _, stopped, _ = runs
    shutil.copyfile(stopped, tmp_path / RUN_STATE_NAME)
    with pytest.raises(RunStateError, match=match):
        Trainer(config, tmp_path)


# --- the evaluation ----------------------------------------------------------------------------------------


def test_the_evaluation_sails_without_restarts_or_takeover(runs):
    """The trained robots and the teacher, two rounds in a row each, in the run's world (restarts on) and in the
    same world with restarts off: the same records, although the teacher completed a round before its second
    (where a restart would have put it back). The evaluation's loop has no takeover."""
    plain, _, _, _ = runs
    checkpoint, course = plain / CHECKPOINT_NAME, CONFIG.make_course()
    assert _evaluation_loop(CONFIG, checkpoint, course, CONFIG.world).takeover is None
    short = replace(CONFIG, trainer=replace(CONFIG.trainer, evaluate_max_steps=2_500))
    results = [evaluate_condition(short, checkpoint, 1, course, world, with_teacher=False, in_a_row=2)
               for world in (CONFIG.world, replace(CONFIG.world, restart_every_rounds=0))]
    assert results[0] == results[1]
    (teacher,) = [r for r in results[0]["records"] if r["boat"] == "teacher"]
    assert teacher["completed"] and teacher["in_a_row"]["completed"] == 2
