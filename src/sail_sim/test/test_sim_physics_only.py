"""sim_node told to leave its scans and its referee's outputs to other nodes (``publish_scans``, ``publish_referee``
false): it publishes its physics only, and in lockstep frame 0 waits for publishers and listeners of what it
left."""

from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from sail_common.qos import COMMAND, stream_qos
from sail_common.testing import MessageCollector, spin_until, wait_for_count
from sail_sim.nodes.sim_node import SimNode, unready_boats
from sensor_msgs.msg import LaserScan, PointCloud2

QOS = stream_qos("lockstep")


@pytest.mark.parametrize("scans, referee", [(False, False), (False, True), (True, False)])
def test_what_the_sim_leaves_to_others_it_does_not_publish_and_frame_0_waits_for_it_to_be_published(
        ros_context, executor, scans, referee):
    sim = SimNode(context=ros_context, parameter_overrides=[
        Parameter("mode", value="lockstep"), Parameter("boats", value=["a"]), Parameter("lockstep_timeout", value=30.0),
        Parameter("publish_scans", value=scans), Parameter("publish_referee", value=referee)])
    peer = Node("peer", context=ros_context)
    executor.add_node(sim)
    executor.add_node(peer)
    left = ([] if scans else ["scan/target", "scan/boundary"]) + ([] if referee else ["reward"])
    assert sim.outputs.boats[0].left_to_others == [f"/a/{leaf}" for leaf in left]
    published = {t for t, _ in sim.get_publisher_names_and_types_by_node("sail_sim", "/")}
    assert ("/a/scan/target" in published) == scans and ("/a/reward" in published, "/a/event" in published) == (
        referee, referee)
    odom = MessageCollector(peer, Odometry, "/a/odom", QOS).messages
    MessageCollector(peer, Vector3Stamped, "/a/apparent_wind", QOS)
    for leaf, kind in (("scan/target", LaserScan), ("scan/boundary", LaserScan), ("reward", PointCloud2)):
        if leaf not in left:
            MessageCollector(peer, kind, f"/a/{leaf}", QOS)
    for pub in sim.outputs.boats[0].per_frame:
        wait_for_count(executor, pub.get_subscription_count, 1)
    peer.create_publisher(TwistStamped, "/a/cmd_vel", COMMAND)
    wait_for_count(executor, lambda: sim.count_publishers("/a/cmd_vel"), 1)
    # Its controller and listeners are up, but nothing publishes what it left: frame 0 would be lost to them.
    assert unready_boats(sim) == ["a"] and sim.frames_published == 0
    kinds = {leaf: LaserScan if leaf.startswith("scan") else PointCloud2 for leaf in left}
    others = [peer.create_publisher(kind, f"/a/{leaf}", QOS) for leaf, kind in kinds.items()]
    wait_for_count(executor, lambda: min(sim.count_publishers(f"/a/{leaf}") for leaf in left), 1)
    # ... and then nothing listens to it.
    assert unready_boats(sim) == ["a"] and sim.frames_published == 0
    for leaf, kind in kinds.items():
        MessageCollector(peer, kind, f"/a/{leaf}", QOS)
    spin_until(executor, lambda: sim.frames_published == 1 and odom, 10.0, "frame 0 once the others publish")
    assert others and sim.faults.total == 0


def test_by_default_the_sim_publishes_everything_and_leaves_nothing(ros_context):
    sim = SimNode(context=ros_context, parameter_overrides=[Parameter("boats", value=["a"])])
    assert (sim.params.publish_scans, sim.params.publish_referee) == (True, True)
    boat = sim.outputs.boats[0]
    assert boat.left_to_others == [] and len(boat.per_frame) == 5 and boat.referee.event_pub.topic_name == "/a/event"
