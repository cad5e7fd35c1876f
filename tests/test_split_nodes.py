"""referee_node and chart_ranger_node beside a real sim_node, through one executor: their outputs are the sim's.

The sim publishes everything, its scans, rewards and events remapped under ``/sim/``; referee_node
judges every boat from the sim's odom, anchoring reports and true wind, and a chart_ranger_node
per boat scans from the sim's odom and the referee's rewards. A driver answers each lockstep frame
once both nodes have made it, with boats placed to enter a target, touch the boundary and stall,
and one boat anchored and released by the sim's service. Every reward (stamp and float32 value),
every event in order and every scan (header, angles, limits and ranges, to the byte) equal the sim's.
"""

import math

from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from sail_common.clock import stamp_ns
from sail_common.qos import COMMAND, stream_qos
from sail_common.records import REWARD
from sail_common.testing import spin_until
from sail_perception.nodes.chart_ranger_node import ChartRangerNode
from sail_sim.nodes.referee_node import RefereeNode
from sail_sim.nodes.sim_node import SimNode
from sensor_msgs.msg import LaserScan, PointCloud2
from std_msgs.msg import String
from std_srvs.srv import SetBool

BOATS = ("a", "b", "c", "d")
FRAMES = 80
OUTPUTS = {"reward": PointCloud2, "event": String, "scan/target": LaserScan, "scan/boundary": LaserScan}
ANCHORING = {5: ("d", True), 30: ("d", False)}  # frame -> (boat, anchored) requested before answering it
QOS = stream_qos("lockstep")


def scan_of(msg: LaserScan) -> tuple:
    return (stamp_ns(msg.header.stamp), msg.header.frame_id, msg.angle_min, msg.angle_max, msg.angle_increment,
            msg.time_increment, msg.scan_time, msg.range_min, msg.range_max, bytes(memoryview(msg.ranges)))


def reward_of(msg: PointCloud2) -> tuple:
    assert REWARD.fault(msg) is None
    return stamp_ns(msg.header.stamp), msg.header.frame_id, bytes(msg.data)


READ = {"reward": reward_of, "event": lambda m: m.data, "scan/target": scan_of, "scan/boundary": scan_of}


class Driver:
    """Answers frame k once every boat's odom, and the referee's reward and the ranger's scans, of it came."""

    def __init__(self, context, executor, sim: SimNode):
        self.node = Node("driver", context=context)
        executor.add_node(self.node)
        self.executor = executor
        self.got = {(source, b, leaf): [] for source in ("sim", "split") for b in BOATS for leaf in OUTPUTS}
        for (source, b, leaf), kept in self.got.items():
            topic = f"/sim/{b}/{leaf}" if source == "sim" else f"/{b}/{leaf}"
            self.node.create_subscription(OUTPUTS[leaf], topic, lambda m, k=kept, r=READ[leaf]: (k.append(r(m)),
                                                                                                  self._answer()), QOS)
        self.odoms = {b: [] for b in BOATS}
        for b in BOATS:
            self.node.create_subscription(Odometry, f"/{b}/odom", lambda m, b=b: (self.odoms[b].append(m),
                                                                                  self._answer()), QOS)
            self.node.create_subscription(Vector3Stamped, f"/{b}/apparent_wind", lambda m: None, QOS)
        self.cmd = {}
        self.anchor = {b: self.node.create_client(SetBool, f"/{b}/set_anchored") for b in BOATS}
        self.rate = sim.world.config.max_yaw_rate_radps
        self.answered = 0
        self._pending = False

    def start(self) -> None:
        """The commands' publishers: a lockstep sim starts once every boat's exist (and its outputs are heard)."""
        self.cmd = {b: self.node.create_publisher(TwistStamped, f"/{b}/cmd_vel", COMMAND) for b in BOATS}

    def _frame_made(self, k: int) -> bool:
        return all(len(self.odoms[b]) > k and len(self.got[("split", b, "reward")]) > k
                   and len(self.got[("split", b, "scan/boundary")]) > k for b in BOATS)

    def _answer(self) -> None:
        k = self.answered
        if self._pending or k >= FRAMES or not self._frame_made(k):
            return
        if k in ANCHORING:
            boat, anchored = ANCHORING[k]
            self._pending = True
            self.anchor[boat].call_async(SetBool.Request(data=anchored)).add_done_callback(
                lambda _: self._send(k))
        else:
            self._send(k)

    def _send(self, k: int) -> None:
        self._pending = False
        for b in BOATS:
            msg = TwistStamped()
            msg.header.stamp = self.odoms[b][k].header.stamp
            msg.twist.angular.z = self.rate if b == "b" and k >= 40 else 0.0  # b turns away from the boundary
            self.cmd[b].publish(msg)
        self.answered = k + 1
        self._answer()


def sim_node(context, resets: bool, varying_wind: bool) -> SimNode:
    remaps = [arg for b in BOATS for leaf in OUTPUTS for arg in ("-r", f"{b}/{leaf}:=/sim/{b}/{leaf}")]
    params = {"boats": list(BOATS), "mode": "lockstep", "lockstep_timeout": 30.0, "contact_resets_to_start": resets,
              "wind_shift_std_deg": 10.0 if varying_wind else 0.0, "wind_gust_std_fraction": 0.3 * varying_wind}
    sim = SimNode(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()],
                  cli_args=["--ros-args", *remaps])
    world = sim.world  # placed before frame 0: a enters the east target, b touches the boundary, c stalls
    world.place_boat("a", 59.0, 0.0, 0.0, (2.0, 0.0))
    world.place_boat("b", 0.0, -39.0, -math.pi / 2, (2.0, 0.0))
    world.place_boat("c", -30.0, 0.0, math.radians(world.config.true_wind_from_deg))
    world.place_boat("d", -50.0, 0.0, math.pi / 2)
    return sim


@pytest.mark.parametrize("resets, varying_wind", [(False, False), (True, True)])
def test_referee_and_chart_rangers_beside_the_sim_make_its_outputs(ros_context, executor, resets, varying_wind):
    sim = sim_node(ros_context, resets, varying_wind)
    lockstep = Parameter("mode", value="lockstep")
    nodes = [sim, RefereeNode(context=ros_context, parameter_overrides=[lockstep])]
    nodes += [ChartRangerNode(context=ros_context, namespace=f"/{b}", parameter_overrides=[lockstep]) for b in BOATS]
    for node in nodes:
        executor.add_node(node)
    driver = Driver(ros_context, executor, sim)
    # This sim publishes everything itself and does not wait for them: they must know the world before frame 0.
    spin_until(executor, lambda: nodes[1].referee is not None and all(n.ranger is not None for n in nodes[2:]), 10.0,
               "the world at the referee and the rangers")
    driver.start()
    spin_until(executor, lambda: driver.answered >= FRAMES, 60.0, f"{FRAMES} frames answered")
    spin_until(executor, lambda: all(len(v) >= FRAMES for (_, _, leaf), v in driver.got.items() if leaf != "event"),
               10.0, "every output of the frames answered")
    for b in BOATS:
        for leaf in OUTPUTS:
            sim_out, split_out = driver.got[("sim", b, leaf)], driver.got[("split", b, leaf)]
            n = FRAMES if leaf != "event" else len(sim_out)
            assert split_out[:n] == sim_out[:n], f"{b}/{leaf}"
    events = {b: driver.got[("sim", b, "event")] for b in BOATS}
    assert "target_reached:east" in events["a"] and "boundary_contact" in events["b"] and "stall" in events["c"]
    rewards_d = [np.frombuffer(r[2], dtype=np.float32)[0] for r in driver.got[("split", "d", "reward")]]
    assert rewards_d[6:31] == [0.0] * 25 and rewards_d[5] != 0.0 and rewards_d[31] != 0.0  # held frames 6 to 30
    assert sum(n.faults.total for n in nodes[1:]) == 0
