"""sail-experiment --teacher-bag: a recorded teacher in the scripted teacher's place.

The bags here are written from the headless trainer's own scripted teacher, with the messages the graph
publishes (the state and reward records, the odom) and the timestamps the recorder gives them, so a run
that learns from the bag can be compared with the live run to the bit without DDS in between (the
graph's own recording is tests/test_teacher_bag_graph.py). Wire-exact mode: the bag's state and reward are
float32, as the messages carry them.
"""

from __future__ import annotations

import json

from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sail_agent.core import AgentConfig, SharedAgent
from sail_bringup.exp_config import ExperimentConfig, TrainerConfig
from sail_bringup.exp_files import CHECKPOINT_NAME, CSV_NAME, SUMMARY_NAME
from sail_bringup.exp_loop import FrameLoop, make_autopilot
from sail_bringup.exp_teacher_bag import TeacherBagError
from sail_bringup.experiment import main, run_one
from sail_bringup.session_bag import SessionBagWriter, session_topics
from sail_common.clock import frame_stamp, stamp_ns
from sail_common.messages import set_yaw
from sail_common.records import REWARD, RecordLayout
from sail_perception.core import NearnessFourier
from sail_sim.core import World, WorldConfig
from std_msgs.msg import String

FRAMES = 6_000  # record a round, teach one round, 800 anchored frames, teach again
M = 20
SEED = 7


def config_of(steps: int = FRAMES, anchor_steps: int = 800, world: WorldConfig | None = None,
              **trainer) -> ExperimentConfig:
    agent = AgentConfig(m=M, seed=SEED, total_steps=steps, teach_rounds=1, anchor_steps=anchor_steps)
    values = {"wire_exact": True, "checkpoint_every_steps": 2_000, "track_last_steps": 0, **trainer}
    return ExperimentConfig(agent=agent, world=world or WorldConfig(seed=SEED), trainer=TrainerConfig(**values))


class TeacherTap:
    """Writes the teacher's messages of every frame of a FrameLoop into a bag, as sim_node and perception_node
    publish them and bag_recorder_node stamps them: the loop's world.observe and agent.step are wrapped."""

    def __init__(self, loop: FrameLoop, bag: SessionBagWriter):
        self.loop, self.bag = loop, bag
        self.teacher = loop.teacher
        self.boat = loop.config.trainer.boats[loop.teacher]
        self.rate = loop.config.world.frame_rate_hz
        self.state = RecordLayout(NearnessFourier(loop.config.perception).layout)
        self.obs = None
        observe, step = loop.world.observe, loop.agent.step

        def tapped_observe():
            self.obs = observe()
            return self.obs

        def tapped_step(states, rewards, applied, present=None, taught=None):
            self.write(np.asarray(states), np.asarray(rewards))
            return step(states, rewards, applied, present, taught)

        loop.world.observe, loop.agent.step = tapped_observe, tapped_step

    def write(self, states: np.ndarray, rewards: np.ndarray) -> None:
        obs, t = self.obs, self.teacher
        stamp = frame_stamp(obs.frame, self.rate)
        odom = Odometry()
        odom.header.stamp = stamp
        odom.header.frame_id = "map"
        odom.pose.pose.position.x, odom.pose.pose.position.y = float(obs.pose[t, 0]), float(obs.pose[t, 1])
        set_yaw(odom.pose.pose.orientation, float(obs.pose[t, 2]))
        odom.twist.twist.linear.x, odom.twist.twist.linear.y = (float(v) for v in obs.velocity_body[t])
        odom.twist.twist.angular.z = float(obs.applied_yaw_rate_radps[t])
        ns = stamp_ns(stamp)
        for part, msg in (("reward", REWARD.message(rewards[t:t + 1], stamp)), ("odom", odom),
                          ("state", self.state.message(states[t], stamp))):
            self.bag.write(f"/{self.boat}/{part}", ns, serialize_message(msg))


def record_teacher(config: ExperimentConfig, frames: int, path) -> None:
    """A bag of the live scripted teacher's first ``frames`` frames under ``config``'s schedule."""
    t = config.trainer
    course = config.make_course()
    agent = SharedAgent(config.agent, t.boats, t.teacher_boats, 72)
    loop = FrameLoop(config, World(config.world, course, t.boats), agent, make_autopilot(config, course))
    bag = SessionBagWriter(path)
    for topic in session_topics(t.boats):
        if topic.name == "/world_description" or topic.name.startswith(f"/{t.teacher_boats[0]}/"):
            bag.add(topic, "lockstep")
    bag.write("/world_description", 0, serialize_message(String(data=config.description.to_json())))
    TeacherTap(loop, bag)
    loop.run(frames)
    bag.close()


@pytest.fixture(scope="module")
def teacher_bag(tmp_path_factory):
    """The scripted teacher's frames 0 .. FRAMES (one past the run's, for its last step's events)."""
    path = tmp_path_factory.mktemp("bags") / "teacher"
    long_run = config_of(steps=10 * FRAMES)  # the same frames; no DONE phase inside them
    record_teacher(long_run, FRAMES + 1, path)
    return path


@pytest.fixture(scope="module")
def live_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("live")
    config = config_of()
    assert run_one(config, out)["status"] == "trained"
    return out / config.run_name


def test_a_bag_of_the_teacher_teaches_the_q_table_of_the_live_teacher(teacher_bag, live_run, tmp_path):
    out = tmp_path / "from_bag"
    code = main(["--teacher-bag", str(teacher_bag), "--m", str(M), "--seed", str(SEED), "--steps", str(FRAMES),
                 "--teach-rounds", "1", "--anchor-steps", "800", "--wire-exact", "--checkpoint-every-steps", "2000",
                 "--track-last-steps", "0", "--progress", "none", "--out", str(out)])
    assert code == 0
    folder = out / live_run.name
    live, bag = SharedAgent.load(live_run / CHECKPOINT_NAME), SharedAgent.load(folder / CHECKPOINT_NAME)
    assert np.count_nonzero(live.q) > 0
    np.testing.assert_array_equal(bag.q, live.q)
    np.testing.assert_array_equal(bag.discretiser.generators, live.discretiser.generators)
    assert (folder / CSV_NAME).read_bytes() == (live_run / CSV_NAME).read_bytes()
    a, b = (json.loads((f / SUMMARY_NAME).read_text()) for f in (live_run, folder))
    phases = [p["to"] for p in a["phases"]]
    assert phases[:4] == ["teach", "anchor", "teach", "done"] or phases[:3] == ["teach", "anchor", "teach"], phases
    assert b["phases"] == a["phases"]
    assert b["per_boat"] == a["per_boat"]  # the teacher's counts from the bag's rewards, the robots' simulated
    assert b["teacher_round_steps"] == a["teacher_round_steps"]
    assert b["config"]["trainer"]["teacher_bag"] == str(teacher_bag.resolve())
    assert b["teacher_bag"] == {"path": str(teacher_bag.resolve()), "world_differences": []}


def test_an_interrupted_run_from_a_bag_resumes_to_the_same_q_table(teacher_bag, live_run, tmp_path):
    config = config_of(teacher_bag=str(teacher_bag))
    stopped = run_one(config, tmp_path, should_stop=lambda step: step >= 3_000)
    assert stopped["status"] == "interrupted" and stopped["step"] == 4_000
    assert run_one(config, tmp_path)["status"] == "trained"
    resumed = SharedAgent.load(tmp_path / config.run_name / CHECKPOINT_NAME)
    np.testing.assert_array_equal(resumed.q, SharedAgent.load(live_run / CHECKPOINT_NAME).q)


def test_a_bag_recorded_under_another_schedule_is_refused_at_the_frame_they_part(teacher_bag, tmp_path):
    config = config_of(anchor_steps=1_000, teacher_bag=str(teacher_bag))
    with pytest.raises(TeacherBagError, match=r"the bag's teacher sailed in the step into frame \d+, but this "
                                              r"run's schedule anchored it"):
        run_one(config, tmp_path)


def test_a_bag_shorter_than_the_run_is_refused(teacher_bag, tmp_path):
    config = config_of(steps=FRAMES + 5, teacher_bag=str(teacher_bag))
    with pytest.raises(TeacherBagError, match=f"the bag ends before frame {FRAMES + 1}"):
        run_one(config, tmp_path)


def test_a_bag_of_a_world_the_agent_cannot_learn_in_is_refused(teacher_bag, tmp_path):
    config = config_of(world=WorldConfig(seed=SEED, reward_target=500.0), teacher_bag=str(teacher_bag))
    with pytest.raises(TeacherBagError, match="reward_target: bag 1000.0, this run 500.0"):
        run_one(config, tmp_path)


def test_a_bag_without_the_teachers_topics_or_no_bag_at_all_is_refused(tmp_path):
    bag = SessionBagWriter(tmp_path / "empty")
    bag.close()
    with pytest.raises(TeacherBagError, match="no topic /teacher/state"):
        run_one(config_of(teacher_bag=str(tmp_path / "empty")), tmp_path / "a")
    with pytest.raises(TeacherBagError, match="not a readable rosbag2 bag"):
        run_one(config_of(teacher_bag=str(tmp_path / "nothing")), tmp_path / "b")
    assert main(["--teacher-bag", str(tmp_path / "nothing"), "--steps", "100", "--out", str(tmp_path / "c"),
                 "--progress", "none"]) == 2


def test_anchoring_that_follows_the_schedule_late_is_taken_within_the_anchor_lag(teacher_bag, tmp_path):
    # The bag's teacher stays anchored 3 steps past this run's shorter anchor phases, as a realtime sim applies
    # the agent's anchoring late: refused with a lag of 2 steps, taken with 3.
    with pytest.raises(TeacherBagError, match="the bag's teacher was anchored in the step into frame"):
        run_one(config_of(anchor_steps=797, teacher_bag=str(teacher_bag), teacher_bag_anchor_lag=2), tmp_path / "a")
    late = run_one(config_of(anchor_steps=797, teacher_bag=str(teacher_bag), teacher_bag_anchor_lag=3), tmp_path / "b")
    assert late["status"] == "trained"
    assert [p["to"] for p in late["summary"]["phases"]][:3] == ["teach", "anchor", "teach"]
