"""world_node through a real rclpy executor: the description it publishes equals sim_node's for the same parameters."""

from pathlib import Path

import pytest
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sail_common.qos import LATCHED
from sail_common.testing import MessageCollector
from sail_common.world import TOPIC as WORLD_TOPIC
from sail_common.world import WorldDescription
from sail_sim.core import shipped_course
from sail_sim.nodes.sim_node import SimNode
from sail_sim.nodes.world_node import WorldNode
from std_msgs.msg import String

SIM_TOPIC = "/sim/world_description"  # sim_node's description remapped, so the two publishers stay apart


def descriptions(ros_context, executor, params: dict) -> tuple[str, str]:
    """The JSON text sim_node (lockstep, so it steps nothing without commands) and world_node publish."""
    overrides = [Parameter(k, value=v) for k, v in params.items()]
    sim = SimNode(context=ros_context, parameter_overrides=[*overrides, Parameter("mode", value="lockstep")],
                  cli_args=["--ros-args", "-r", f"{WORLD_TOPIC}:={SIM_TOPIC}"])
    world = WorldNode(context=ros_context, parameter_overrides=overrides)
    listener = Node("listener", context=ros_context)
    for node in (sim, world, listener):
        executor.add_node(node)
    [from_sim] = MessageCollector(listener, String, SIM_TOPIC, LATCHED).wait(executor, 1)
    [from_world] = MessageCollector(listener, String, WORLD_TOPIC, LATCHED).wait(executor, 1)
    return from_sim.data, from_world.data


@pytest.mark.parametrize("params", [
    {},
    {"course_file": str(shipped_course("course_lake_geo")), "boats": ["teacher", "robot1"], "seed": 7,
     "reward_target": 500.0, "reward_boundary": -40.0, "reward_stall": -30.0, "reward_step": -2.0,
     "frame_rate_hz": 10.0, "max_turn_deg_per_frame": 4.0, "n_rays": 180, "contact_resets_to_start": True,
     "true_wind_speed_mps": 6.0, "true_wind_from_deg": -45.0, "wind_shift_std_deg": 3.0},
    {"course_file": str(shipped_course("course_lake"))},
], ids=["defaults", "geojson-and-every-world-value", "yaml-course"])
def test_the_description_equals_the_sims_for_the_same_parameters(ros_context, executor, params):
    from_sim, from_world = descriptions(ros_context, executor, params)
    assert from_world == from_sim
    world = WorldDescription.from_json(from_world)
    assert world.boats == tuple(params.get("boats", ["teacher", "robot1", "robot2"]))
    if "reward_target" in params:
        assert (world.reward_target, world.frame_rate_hz, world.n_rays) == (500.0, 10.0, 180)
        assert world.course.get("datum") is not None


def test_a_course_that_does_not_load_is_refused_naming_it(ros_context, tmp_path: Path):
    bad = tmp_path / "bad.geojson"
    bad.write_text("{\"type\": \"FeatureCollection\"")
    with pytest.raises(InvalidParameterValueException, match="course_file"):
        WorldNode(context=ros_context, parameter_overrides=[Parameter("course_file", value=str(bad))])


def test_it_declares_the_world_parameters_only(ros_context):
    node = WorldNode(context=ros_context)
    names = {n for n in node._parameters if n != "use_sim_time"}
    assert "course_file" in names and "reward_target" in names and "n_rays" in names
    assert not names & {"mode", "lockstep_boats", "publish_scans", "lockstep_timeout"}
