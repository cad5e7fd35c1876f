"""The colcon path that ``ros2 run`` relies on: build, install layout, a node visible to a probe."""

import pytest
from rclpy.node import Node

from tests.conftest import spin_until
from tests.workspace import NODE_NAMES, PACKAGES, existing_executables


def test_colcon_install_layout(colcon_install):
    for package in PACKAGES:
        marker = colcon_install.install / package / "share/ament_index/resource_index/packages"
        assert (marker / package).is_file(), f"no ament index marker for {package}"
        assert (colcon_install.install / package / "share" / package / "package.xml").is_file()
    exes = existing_executables()
    for package, names in exes.items():
        for exe in names:
            path = colcon_install.executable(package, exe)
            assert path.is_file(), f"{path} missing"
            assert path.stat().st_mode & 0o111, f"{path} not executable"


def test_installed_node_is_visible_to_a_probe(colcon_install, launch, ros_context, executor):
    exes = existing_executables()
    if not exes:
        pytest.skip("no node executable exists yet")
    # The simulator when it exists: it needs no other node to come up.
    package, names = ("sail_sim", exes["sail_sim"]) if "sail_sim" in exes else next(iter(exes.items()))
    exe = names[0]
    launch.start(
        [str(colcon_install.executable(package, exe)), "--ros-args", "-r", "__node:=probe_target"],
        name=exe,
        env=colcon_install.env,
    )
    probe = Node("probe", context=ros_context)
    executor.add_node(probe)
    spin_until(
        executor,
        lambda: "probe_target" in probe.get_node_names(),
        timeout_s=30.0,
        what=f"node probe_target ({exe}) in the graph",
    )
    assert NODE_NAMES[exe] not in probe.get_node_names()  # the remap took effect
