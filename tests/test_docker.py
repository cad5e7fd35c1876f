"""docker/ cannot be built here (no Docker engine); check it stays consistent with the workspace."""

import yaml

from tests.workspace import EXECUTABLES, REPO


def test_dockerfile_builds_the_workspace_on_jazzy():
    text = (REPO / "docker" / "Dockerfile").read_text()
    assert text.splitlines()[[line.startswith("FROM") for line in text.splitlines()].index(True)] == (
        "FROM ros:jazzy-ros-base"
    )
    assert "colcon build" in text
    assert "python3-numpy" in text and "python3-scipy" in text
    assert 'CMD ["ros2", "run", "sail_sim", "sim_node"]' in text


def test_compose_runs_known_executables():
    compose = yaml.safe_load((REPO / "docker" / "compose.yaml").read_text())
    known = {(p, e) for p, exes in EXECUTABLES.items() for e in exes}
    for name, service in compose["services"].items():
        words = service["command"].split()
        assert words[:2] == ["ros2", "run"], name
        assert (words[2], words[3]) in known, name
        assert service["environment"]["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
