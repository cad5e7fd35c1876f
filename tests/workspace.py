"""What the workspace holds: its packages, their executables (``ros2 run PKG EXE``) and the node names."""

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ["sail_common", "sail_sim", "sail_perception", "sail_agent", "sail_teleop", "sail_bringup", "sail_boat"]
# package -> executables (ros2 run PKG EXE)
EXECUTABLES = {
    "sail_sim": ["sim_node", "referee_node", "world_node"],
    "sail_perception": ["perception_node", "chart_ranger_node"],
    "sail_agent": ["agent_node"],
    "sail_teleop": ["keyboard_node", "teleop_node", "autopilot_node", "web_console_node", "person_node"],
    "sail_bringup": ["bag_recorder_node"],
    "sail_boat": ["nmea_node", "odom_node", "wind_node", "rudder_node"],
}
# executable -> node name it must take
NODE_NAMES = {
    "sim_node": "sail_sim",
    "referee_node": "sail_referee",
    "world_node": "sail_world",
    "chart_ranger_node": "sail_chart_ranger",
    "perception_node": "sail_perception",
    "agent_node": "sail_agent",
    "keyboard_node": "sail_keyboard",
    "teleop_node": "sail_teleop",
    "autopilot_node": "sail_autopilot",
    "person_node": "sail_person",
    "web_console_node": "sail_web_console",
    "bag_recorder_node": "sail_bag_recorder",
    "nmea_node": "sail_nmea",
    "odom_node": "sail_boat_odom",
    "wind_node": "sail_boat_wind",
    "rudder_node": "sail_rudder",
}

