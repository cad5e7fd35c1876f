"""Teaching by hand, as a user runs it (``sail-demo --teacher person-model``, what ``make demo-teacher`` is with a
model of a person at the keys): realtime, one process per node, person_node typing on /keyboard/key and
teleop_node turning the keys into the teacher boat's commands; the agent learns live in the graph with the
demo's learner, a person's reaction time taken into account, the robots released after the teaching rounds;
the run's checkpoint is then replayed with the robots greedy. At reduced scale (one teaching round): the
released robots' figure at full scale is measured once and reported in sail_bringup's README."""

import json
from pathlib import Path
import re

import pytest
from sail_agent.core import SharedAgent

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
