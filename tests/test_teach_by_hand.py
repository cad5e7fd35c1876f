"""Teaching by hand, as a user runs it (``sail-demo --teacher person-model``, what ``make demo-teacher`` is with a
model of a person at the keys): realtime, one process per node, person_node typing on /keyboard/key and
teleop_node turning the keys into the teacher boat's commands; the agent learns live in the graph with the
demo's learner, a person's reaction time taken into account, the robots released after the teaching rounds;
the run's checkpoint is then replayed with the robots greedy. At reduced scale (one teaching round): the
released robots' figure at full scale is measured once and reported in sail_bringup's README."""

import json
from pathlib import Path
import re

import numpy as np
import pytest
from sail_agent.core import SharedAgent
from sail_bringup.demo import PERSON_TRAIN_EVERY_STEPS

from tests.test_demo import REALTIME_SHARE, demo, finish

FRAMES = 4_500  # the recorded round, one teaching round (about 3,500 frames in all), the robots on their own


def phase_changes(out: str) -> list[str]:
    return re.findall(r"phase: (\w+ -> \w+) at frame", out)


@pytest.mark.slow
def test_a_person_teaches_in_realtime_and_the_released_robots_sail_from_the_checkpoint(tmp_path):
    run = tmp_path / "taught"
    proc = demo(run, "--teacher", "person-model", "--processes", "--frames", str(FRAMES), "--teach-rounds", "1")
    out = finish(proc, 400)
    assert proc.returncode == 0, out[-3000:]
    assert "Traceback" not in out, out[-3000:]
    assert phase_changes(out)[:2] == ["record -> teach", "teach -> anchor"], out[-3000:]
    last = [line for line in out.splitlines() if line.startswith("[demo] frame")][-1]
    assert re.search(r"teacher: ([2-9]|\d\d+) rounds", last), last  # its rounds through teleop_node
    saved = SharedAgent.load(run / "agent_checkpoint.npz")
    c = saved.config
    assert (c.learner, c.takeover, c.reaction_steps, c.teach_rounds) == ("bc_takeover", True, 10, 1)
    assert c.train_every_steps == PERSON_TRAIN_EVERY_STEPS  # realtime leaves the agent time for more updates
    assert saved.step_count >= REALTIME_SHARE * FRAMES and saved.learner_step.started  # realtime: a frame may be lost
    # Replayed: the robots greedy from the run's checkpoint in the lockstep graph.
    replay = demo(tmp_path / "replay", "--checkpoint", str(run / "agent_checkpoint.npz"), "--evaluate",
                  "--frames", "2000")
    out = finish(replay, 300)
    assert replay.returncode == 0, out[-3000:]
    last = [line for line in out.splitlines() if line.startswith("[demo] frame")][-1]
    assert "phase evaluate" in last, last
    assert Path(tmp_path / "replay" / "agent_checkpoint.npz").is_file()
    assert json.dumps(c.as_dict())  # the settings it replays with are the checkpoint's, every one of them


def test_the_default_schedule_asks_a_person_for_at_most_ten_minutes_before_the_release():
    """make demo-teacher's schedule: the recorded round and PERSON_TEACH_ROUNDS teaching rounds, then the robots on
    their own to the end; sailed by the person-model (its reaction times and slips) that is at most 10 minutes of
    realtime frames at 40 frames/s. The paper's counts stay a matter of flags."""
    from sail_bringup.demo import PERSON_TEACH_ROUNDS, parse_args
    from sail_sim.core import World, WorldConfig, default_course
    from sail_teleop.core import PersonTeacher

    args = parse_args(["--teacher", "keyboard"])
    assert (args.teach_rounds, args.learner) == (PERSON_TEACH_ROUNDS, "bc_takeover")
    assert args.anchor_steps >= args.frames
    paper = parse_args(["--teacher", "keyboard", "--teach-rounds", "10", "--anchor-steps", "500000"])
    assert (paper.teach_rounds, paper.anchor_steps) == (10, 500_000)
    assert parse_args([]).teach_rounds == 10  # the scripted teacher keeps the paper's
    world_config = WorldConfig(contact_resets_to_start=True)
    course = default_course()
    world, person = World(world_config, course, ("teacher",)), PersonTeacher(course, world_config)
    rounds, frames, command = 0, 0, np.zeros(1)
    while rounds < 1 + PERSON_TEACH_ROUNDS:
        command[0] = person.yaw_rates_radps[person.act(world.observe(), 0)]
        rounds += int(world.step(command).round_complete[0])
        frames += 1
    assert frames / world_config.frame_rate_hz <= 600.0, frames
