"""agent_node against a scripted frame source in one executor: the world, pairing by stamp, anchoring, faults.

The harness publishes what the sim and perception would (a latched /world_description, stamped
odom, REWARD and state records) and serves the sim's set_anchored services, with exact control of
every message; the graph with the real sim_node and perception_node is in test_agent_graph.py.
"""

import json

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sail_agent.core import TURN_LEFT, AgentConfig, Phase, SharedAgent
from sail_agent.nodes.agent_node import AgentNode
from sail_common.clock import frame_stamp, stamp_ns
from sail_common.description import publish_world
from sail_common.qos import COMMAND, LATCHED, LOCKSTEP, SENSOR
from sail_common.records import REWARD, RecordLayout
from sail_common.testing import MessageCollector, spin_until, wait_for_count
from sail_common.world import WorldDescription, WorldMismatch
from sail_sim.core import Course, WorldConfig, default_course, describe
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import SetBool, Trigger

BOATS = ["teacher", "robot1", "robot2"]
D = 4
STATE = RecordLayout([("target_coefficients", 2), ("apparent_wind", 2)])
PAPER_WORLD = describe(WorldConfig(), default_course(), BOATS)
# Stepped only after a lost message: longer than any stall of the test machine.
TIMEOUT = Parameter("missing_boat_timeout_s", value=1.0)
NODE_PARAMS = [Parameter("mode", value="lockstep"), Parameter("state_size", value=D), Parameter("m", value=5),
               Parameter("teach_rounds", value=1), Parameter("anchor_steps", value=6), TIMEOUT,
               Parameter("epsilon", value=0.5), Parameter("measure_every_steps", value=4)]


class Harness:
    """Publishes every boat's frames, serves set_anchored, and logs what the agent does, in order."""

    def __init__(self, node, executor, world=PAPER_WORLD, qos=LOCKSTEP):
        self.node, self.executor, self.world = node, executor, world
        self.world_pub = publish_world(node, world)
        self.log: list[tuple] = []
        self.pubs = {b: {"state": node.create_publisher(PointCloud2, f"/{b}/state", qos),
                         "reward": node.create_publisher(PointCloud2, f"/{b}/reward", qos),
                         "odom": node.create_publisher(Odometry, f"/{b}/odom", qos)} for b in BOATS}
        for b in BOATS:
            node.create_service(SetBool, f"/{b}/set_anchored", lambda req, res, b=b: self._anchor(b, req, res))
        self.cmds = {b: [] for b in BOATS[1:]}
        for b in BOATS[1:]:
            node.create_subscription(TwistStamped, f"/{b}/cmd_vel", lambda m, b=b: self._cmd(b, m), COMMAND)
        self.rng = np.random.default_rng(0)
        self.frame = 0

    def _anchor(self, boat, request, response):
        self.log.append(("anchor", boat, request.data, self.frame))
        response.success = True
        return response

    def _cmd(self, boat, msg):
        self.cmds[boat].append((stamp_ns(msg.header.stamp), msg.twist.angular.z))
        self.log.append(("cmd", boat, msg.twist.angular.z, self.frame))

    def stamp(self, frame=None):
        return frame_stamp(self.frame if frame is None else frame, self.world.frame_rate_hz)

    def send(self, boat, kind, value=None, frame=None, msg=None):
        """Publish ``boat``'s ``kind`` message of ``frame`` (default: the current one), or ``msg`` as it is."""
        stamp = self.stamp(frame)
        if msg is None and kind == "state":
            msg = STATE.message(self.rng.normal(size=D) if value is None else value, stamp)
        elif msg is None and kind == "reward":
            msg = REWARD.message(np.array([0.0 if value is None else value]), stamp)
        elif msg is None:
            msg = Odometry()
            msg.header.stamp = stamp
            msg.twist.twist.angular.z = 0.0 if value is None else value
        self.pubs[boat][kind].publish(msg)

    def publish(self, rewards=(-1.0, 0.0, 0.0), states=None, teacher_yaw=0.0, lose=()):
        """One frame in the graph's order: the sim's reward and odom, then perception's state.

        ``states`` maps boats to their state; ``lose`` holds the (boat, kind) pairs not sent."""
        for k, b in enumerate(BOATS):
            values = {"reward": rewards[k], "odom": teacher_yaw if b == "teacher" else 0.0,
                      "state": (states or {}).get(b)}
            for kind in ("reward", "odom", "state"):
                if (b, kind) not in lose and (b, "all") not in lose:
                    self.send(b, kind, values[kind])

    def frame_answered(self, timeout_s=10.0, **kwargs):
        """Publish one frame and wait until both robots got their command stamped with it."""
        stamp = stamp_ns(self.stamp())
        self.publish(**kwargs)
        spin_until(self.executor, lambda: all(c and c[-1][0] == stamp for c in self.cmds.values()), timeout_s,
                   f"commands for frame {self.frame}")
        self.frame += 1


def start(ros_context, executor, params=NODE_PARAMS, world=PAPER_WORLD, qos=LOCKSTEP, harness=Harness):
    """An agent_node and a ``harness`` (a Harness class) in ``executor``, matched, the agent in ``world``."""
    node = Node("agent_test_harness", context=ros_context)
    agent = AgentNode(context=ros_context, parameter_overrides=params)
    executor.add_node(agent)
    executor.add_node(node)
    harness = harness(node, executor, world, qos)
    spin_until(executor, lambda: agent.agent is not None, 10.0, "the world description")
    for b in BOATS:
        for kind in ("state", "reward", "odom"):
            wait_for_count(executor, lambda b=b, k=kind: node.count_subscribers(f"/{b}/{k}"), 1, what=f"{b}/{kind}")
    for b in BOATS[1:]:
        wait_for_count(executor, lambda b=b: node.count_publishers(f"/{b}/cmd_vel"), 1, what=f"{b}/cmd_vel")
    spin_until(executor, agent.anchoring.ready, 10.0, "set_anchored services")
    return agent, harness, node


@pytest.fixture
def graph(ros_context, executor, tmp_path):
    params = [*NODE_PARAMS, Parameter("checkpoint_path", value=str(tmp_path / "agent.npz")),
              Parameter("checkpoint_interval_steps", value=5)]
    return start(ros_context, executor, params)


def test_schedule_in_the_node_anchors_before_commanding(graph, executor):
    agent, harness, node = graph
    w = PAPER_WORLD.turn_rate_radps
    phases = MessageCollector(node, String, "/sail_agent/phase", LATCHED)
    phases.wait(executor, 1)  # matched before the frames start, so no phase message is missed
    harness.frame_answered()
    # Frame 0: robots anchored and teacher released before any command went out.
    first_cmd = next(k for k, e in enumerate(harness.log) if e[0] == "cmd")
    anchors = {(e[1], e[2]) for e in harness.log[:first_cmd] if e[0] == "anchor"}
    assert anchors == {("teacher", False), ("robot1", True), ("robot2", True)}
    assert harness.cmds["robot1"] == [(stamp_ns(harness.stamp(0)), 0.0)]  # anchored robots are answered too
    # The teacher enters two targets (one round): the partition is built and the robots are released.
    for k in range(1, 12):
        harness.frame_answered(rewards=(1000.0 if k in (4, 9) else -1.0, 0.0, 0.0), teacher_yaw=w)
    assert agent.agent.discretiser is not None
    released = [e for e in harness.log if e[0] == "anchor" and e[2] is False and e[1] != "teacher"]
    assert {e[1] for e in released} == {"robot1", "robot2"} and all(e[3] == 9 for e in released)
    # Every command answers its own frame with one of the three yaw rates.
    for b in harness.cmds:
        assert [c[0] for c in harness.cmds[b]] == [stamp_ns(harness.stamp(k)) for k in range(12)]
        assert {round(c[1] / w) for c in harness.cmds[b]} <= {-1, 0, 1}
    # Teach one more round, then the teacher is anchored for anchor_steps frames.
    for k in range(12, 30):
        harness.frame_answered(rewards=(1000.0 if k in (14, 19) else -1.0, -1.0, -1.0))
    assert np.count_nonzero(agent.agent.q) > 0
    spin_until(executor, lambda: len(phases.messages) >= 4, 5.0, "phase messages")
    assert [m.data for m in phases.messages][:4] == ["record", "teach", "anchor", "teach"]
    teacher = [e for e in harness.log if e[0] == "anchor" and e[1] == "teacher"]
    assert [(e[2], e[3]) for e in teacher] == [(False, 0), (True, 19), (False, 25)]


def test_malformed_and_missing_messages_never_stall_the_others(graph, executor):
    agent, harness, node = graph
    faults = MessageCollector(node, String, "/sail_agent/input_faults", LATCHED)
    faults.wait(executor, 1)
    long_state = RecordLayout([("target_coefficients", 5), ("apparent_wind", 2)]).message(np.zeros(7), harness.stamp(1))
    bad_reward = RecordLayout([("x", 1)]).message(np.zeros(1), harness.stamp(3))
    harness.frame_answered()
    harness.send("robot2", "state", msg=long_state)
    harness.frame_answered(lose=[("robot2", "state")])
    harness.frame_answered(states={"robot1": np.array([np.nan] * D)})
    harness.send("teacher", "reward", msg=bad_reward)
    harness.frame_answered(lose=[("teacher", "reward")])
    harness.frame_answered(lose=[("robot2", "all")])  # a silent boat: the steady-clock timeout lets the frame go on
    harness.frame_answered()
    assert agent.agent.step_count == 6
    expected = {"robot2/state:7 values, expected 4": 1, "robot1/state:non-finite value": 1,
                "teacher/reward:fields [('x', 1)], expected [('reward', 1)] of float32": 1,
                "frame:went on without robot2": 2, "frame:went on without robot1": 1,
                "frame:went on without teacher": 1}
    spin_until(executor, lambda: json.loads(faults.messages[-1].data) == expected, 5.0, "the fault counts")
    # The silent boat's messages of its frame, arriving after all, are late: dropped, counted, paired with nothing.
    for kind in ("state", "reward", "odom"):
        harness.send("robot2", kind, frame=4)
    harness.frame_answered()
    assert agent.agent.step_count == 7
    expected.update({"robot2/state:late": 1, "robot2/reward:late": 1, "robot2/odom:late": 1})
    spin_until(executor, lambda: json.loads(faults.messages[-1].data) == expected, 5.0, "the late counts")


def test_a_far_future_odom_or_a_bad_pose_never_stops_the_robots(graph, executor):
    agent, harness, node = graph
    harness.frame_answered()
    future = Odometry()
    future.header.stamp = harness.stamp(40 * 2**30)
    harness.send("robot1", "odom", msg=future)
    harness.frame_answered()
    bad = Odometry()
    bad.header.stamp = harness.stamp()
    bad.pose.pose.orientation.w = 2.0
    harness.send("robot2", "odom", msg=bad)
    harness.frame_answered(lose=[("robot2", "odom")])
    for _ in range(3):
        harness.frame_answered()
    assert agent.agent.step_count == 6
    assert agent.faults.counts == {"robot1/odom:stamp far ahead": 1,
                                   "robot2/odom:orientation not a unit quaternion": 1,
                                   "frame:went on without robot2": 1}


def test_a_lost_message_costs_its_boat_that_frame_only(graph, executor):
    agent, harness, node = graph
    harness.frame_answered()
    harness.frame_answered(lose=[("robot1", "state")])  # goes on after missing_boat_timeout_s
    harness.frame_answered(lose=[("robot2", "reward"), ("robot2", "odom")])
    for _ in range(4):
        harness.frame_answered()  # whole again: a frame that waited out the timeout would be counted below
    assert agent.agent.step_count == 7
    assert agent.faults.counts == {"frame:went on without robot1": 1, "frame:went on without robot2": 1}


def test_a_realtime_burst_steps_each_frame_with_its_own_state(ros_context, executor):
    """Best-effort streams: odom k, reward k, odom k+1, reward k+1, state k, state k+1 (perception a frame behind)."""
    params = [p for p in NODE_PARAMS if p.name != "mode"] + [Parameter("mode", value="realtime")]
    agent, harness, node = start(ros_context, executor, params, qos=SENSOR)
    # Best effort drops what is sent before a reader has matched: frames until one reaches the agent whole.
    for _ in range(20):
        before = agent.faults.total
        harness.frame_answered()
        if agent.faults.total == before:
            break
    else:
        pytest.fail(f"no frame reached the agent whole: {agent.faults.counts}")
    first, steps, before = harness.frame, agent.agent.step_count, agent.faults.counts
    states = {(b, k): np.array([i, first + k, 1.0, 2.0]) for i, b in enumerate(BOATS) for k in (0, 1)}
    for kind, k in [("odom", 0), ("reward", 0), ("odom", 1), ("reward", 1), ("state", 0), ("state", 1)]:
        for b in BOATS:
            harness.send(b, kind, states[b, k] if kind == "state" else None, frame=first + k)
    spin_until(executor, lambda: agent.agent.step_count == steps + 2, 10.0, "both frames stepped")
    # The teacher's states are recorded as each frame is stepped: each frame took its own.
    np.testing.assert_array_equal(agent.agent.recorded_states[-2:], [states["teacher", 0], states["teacher", 1]])
    answers = [stamp_ns(harness.stamp(first + k)) for k in (0, 1)]
    spin_until(executor, lambda: [c[0] for c in harness.cmds["robot1"][-2:]] == answers, 5.0, "both answers")
    assert agent.faults.counts == before


def test_checkpoint_interval_service_shutdown_and_resume(graph, executor, ros_context, tmp_path):
    agent, harness, node = graph
    for _ in range(12):
        harness.frame_answered(rewards=(1000.0, 0.0, 0.0))
    assert SharedAgent.load(tmp_path / "agent.npz").step_count == 10  # the interval: every 5 frames
    client = node.create_client(Trigger, "/sail_agent/save_checkpoint")
    spin_until(executor, client.service_is_ready, 10.0, "save_checkpoint service")
    future = client.call_async(Trigger.Request())
    spin_until(executor, future.done, 10.0, "save_checkpoint response")
    assert future.result().success, future.result().message
    saved = SharedAgent.load(tmp_path / "agent.npz")
    assert saved.step_count == 12 and saved.phase is Phase.ANCHOR  # record to 5, teach to 7, anchor 6 steps
    np.testing.assert_array_equal(saved.q, agent.agent.q)
    resumed = AgentNode(context=ros_context, namespace="other", parameter_overrides=[
        *NODE_PARAMS, Parameter("resume", value=True), Parameter("checkpoint_path", value=str(tmp_path / "agent.npz"))])
    executor.add_node(resumed)
    spin_until(executor, lambda: resumed.agent is not None, 10.0, "the resumed node's world")
    assert resumed.agent.step_count == 12
    np.testing.assert_array_equal(resumed.agent.q, agent.agent.q)
    executor.remove_node(resumed)
    resumed.destroy_node()
    # On shutdown: a last checkpoint and straight-ahead commands for every robot, stamped with the newest frame.
    harness.frame_answered(rewards=(1000.0, 0.0, 0.0))
    before = {b: len(c) for b, c in harness.cmds.items()}
    agent.on_shutdown()
    assert SharedAgent.load(tmp_path / "agent.npz").step_count == 13
    spin_until(executor, lambda: all(len(harness.cmds[b]) > before[b] for b in harness.cmds), 5.0, "last commands")
    assert all(harness.cmds[b][-1] == (stamp_ns(harness.stamp(12)), 0.0) for b in harness.cmds)


def test_summed_reward_topic(graph, executor):
    agent, harness, node = graph
    rewards = MessageCollector(node, Float64MultiArray, "/sail_agent/summed_reward", LATCHED)
    spin_until(executor, lambda: rewards.subscription.get_publisher_count() >= 1, 10.0, "summed_reward matched")
    for k in range(8):
        harness.frame_answered(rewards=(float(k), -1.0, 2.0))
    spin_until(executor, lambda: len(rewards.messages) >= 2, 5.0, "summed reward messages")
    assert [list(m.data) for m in rewards.messages] == [[4.0, 0 + 1 + 2 + 3 + 4.0], [8.0, 4 + 5 + 6 + 7 + 4.0]]


def three_target_world() -> WorldDescription:
    base = default_course()
    south = [(-10.0, -30.0), (10.0, -30.0), (10.0, -20.0), (-10.0, -20.0)]
    course = Course(boundary=base.boundary, targets=(*base.targets, south), starts=base.starts,
                    target_names=("east", "west", "south"))
    return describe(WorldConfig(frame_rate_hz=20.0, reward_target=500.0), course, BOATS)


def test_the_world_description_sets_turn_rate_target_reward_and_round(ros_context, executor):
    """20 frames/s (a turn is 20 deg/s), a target reward of 500 and a course of three targets."""
    world = three_target_world()
    agent, harness, node = start(ros_context, executor, world=world)
    w = world.turn_rate_radps
    for k in range(30):  # the teacher enters a target (500) every 10th frame, turning left all along
        harness.frame_answered(rewards=(500.0 if k % 10 == 9 else -1.0, 0.0, 0.0), teacher_yaw=w)
        assert agent.agent.actions[0] == TURN_LEFT, "the teacher's turn read with another turn rate"
        assert agent.agent.phase is (Phase.RECORD if k < 29 else Phase.TEACH), k  # a round: three targets
    assert int(agent.agent.targets[0]) == 3
    for _ in range(20):
        harness.frame_answered()
    rates = {c[1] for b in harness.cmds for c in harness.cmds[b]}
    assert rates <= {w, 0.0, -w} and rates != {0.0}  # released robots turn at the world's rate
    assert [c[0] for c in harness.cmds["robot1"]][-1] == stamp_ns(frame_stamp(49, 20.0))


def test_mismatched_checkpoints_and_worlds_refuse_to_start(ros_context, executor, tmp_path):
    path = tmp_path / "agent.npz"
    SharedAgent(AgentConfig(m=7).in_world(PAPER_WORLD), BOATS, ["teacher"], D).save(path)
    before = path.read_bytes()
    resume = [Parameter("state_size", value=D), Parameter("resume", value=True),
              Parameter("checkpoint_path", value=str(path))]
    node = Node("agent_test_world", context=ros_context)
    publisher = publish_world(node, three_target_world())
    executor.add_node(node)
    for params, words in [([Parameter("m", value=5)], "m = 7 in the file, 5 expected"),
                          ([Parameter("m", value=7)], "trained in another world: turn_rate_radps = "),
                          ([Parameter("m", value=7), Parameter("boats", value=["teacher", "robot9"])],
                           r"the world has \['teacher', 'robot1', 'robot2'\], .* \(\['robot9'\] not in the world\)")]:
        agent = AgentNode(context=ros_context, parameter_overrides=resume + params)
        executor.add_node(agent)
        with pytest.raises((InvalidParameterValueException, WorldMismatch), match=words):
            spin_until(executor, lambda: False, 10.0, "the refusal")
        executor.remove_node(agent)
        agent.destroy_node()
    assert path.read_bytes() == before
    with pytest.raises(InvalidParameterValueException, match="alpha"):
        AgentNode(context=ros_context, parameter_overrides=[Parameter("alpha", value=2.0)])
    with pytest.raises(InvalidParameterValueException, match="evaluate needs resume"):
        AgentNode(context=ros_context, parameter_overrides=[Parameter("evaluate", value=True)])
    del publisher


def test_config_file_lists_every_parameter_no_preset_sets_with_its_default():
    from pathlib import Path

    from sail_agent.nodes.agent_params import PRESET_FIELDS, SPECS
    import yaml

    path = Path(__file__).resolve().parents[1] / "config" / "agent.yaml"
    values = yaml.safe_load(path.read_text())["sail_agent"]["ros__parameters"]
    # The fields a preset sets are left to the learner's preset: listed, they would override it.
    assert list(values) == [s.name for s in SPECS if s.name not in PRESET_FIELDS]
    for spec in SPECS:
        if spec.name not in PRESET_FIELDS:
            assert values[spec.name] == spec.default, spec.name
    assert not {"turn_rate_radps", "target_reward", "pairing_window_s"} & set(values)


def test_progress_topic_follows_the_schedule(graph, executor):
    """~/progress: the phase, the teacher's rounds done and left, the frames left of ANCHOR, the release."""
    agent, harness, node = graph
    progress = MessageCollector(node, String, "/sail_agent/progress", LATCHED)
    progress.wait(executor, 1)
    assert json.loads(progress.messages[-1].data) == {"phase": "record", "step": 0, "teacher_rounds": 0,
                                                      "teacher_rounds_left": 2, "anchor_steps_left": 0,
                                                      "released": False}
    for k in range(25):  # a round recorded (targets at frames 4, 9), a round taught (14, 19), anchored from 19
        harness.frame_answered(rewards=(1000.0 if k in (4, 9, 14, 19) else -1.0, -1.0, -1.0))
    spin_until(executor, lambda: len(progress.messages) >= 3, 5.0, "progress messages")
    seen = [json.loads(m.data) for m in progress.messages]
    assert [(p["phase"], p["step"], p["teacher_rounds"], p["teacher_rounds_left"], p["released"])
            for p in seen] == [("record", 0, 0, 2, False), ("teach", 10, 1, 1, False), ("anchor", 20, 2, 0, True)]
    assert seen[-1]["anchor_steps_left"] == 6


@pytest.mark.parametrize(("learner", "given", "expected"), [
    ("paper", {}, {"learner": "paper", "td_weight": 1.0, "takeover": False}),
    ("bc", {}, {"learner": "bc", "td_weight": 0.0, "demo_loss": "cross_entropy", "learning_rate": 0.001,
                "train_every_steps": 16, "takeover": False}),
    ("bc", {"td_weight": 0.5}, {"learner": "bc", "td_weight": 0.5, "demo_loss": "cross_entropy"}),
    ("bc_takeover", {}, {"learner": "bc_takeover", "td_weight": 0.0, "takeover": True}),
])
def test_the_learner_parameter_takes_a_preset_whose_values_are_the_defaults(ros_context, learner, given, expected):
    params = [Parameter("learner", value=learner), *(Parameter(k, value=v) for k, v in given.items())]
    node = AgentNode(context=ros_context, parameter_overrides=params)
    config = node.params.agent_config()
    assert {name: getattr(config, name) for name in expected} == expected
    assert config == AgentConfig.preset(learner, **given)
    with pytest.raises(InvalidParameterValueException, match="learner"):
        AgentNode(context=ros_context, parameter_overrides=[Parameter("learner", value="dagger")])


def test_a_learner_that_takes_over_pairs_every_robots_takeover_record(ros_context, executor):
    agent, harness, node = start(ros_context, executor, [*NODE_PARAMS, Parameter("learner", value="bc_takeover"),
                                                         Parameter("pretrain_updates", value=1)])
    assert agent.inputs.takeover_boats == (1, 2)
    for robot in BOATS[1:]:
        wait_for_count(executor, lambda r=robot: node.count_subscribers(f"/{r}/takeover"), 1, what=f"{robot}/takeover")
    plain, _, _ = start(ros_context, executor, [*NODE_PARAMS, Parameter("learner", value="bc")])
    assert plain.inputs.takeover_boats == ()
