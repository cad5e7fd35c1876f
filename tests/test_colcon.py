"""The colcon path that ``ros2 run`` relies on: build, install layout, a node visible to a probe."""

from pathlib import Path
import sys

from rclpy.node import Node
from sail_bringup.launch_file import LaunchReader, install_share
from sail_bringup.scenario import BOAT_LAUNCH_FILE, GraphConfig, ReplayConfig, boat_specs, graph_specs
from sail_common.testing import spin_until

from tests.workspace import EXECUTABLES, NODE_NAMES, PACKAGES


def test_colcon_install_layout(colcon_install):
    for package in PACKAGES:
        marker = colcon_install.install / package / "share/ament_index/resource_index/packages"
        assert (marker / package).is_file(), f"no ament index marker for {package}"
        assert (colcon_install.install / package / "share" / package / "package.xml").is_file()
    for package, names in EXECUTABLES.items():
        for exe in names:
            path = colcon_install.executable(package, exe)
            assert path.is_file(), f"{path} missing"
            assert path.stat().st_mode & 0o111, f"{path} not executable"


def test_the_install_holds_the_launch_and_parameter_files_the_runner_reads(colcon_install):
    share = install_share({package: colcon_install.install / package for package in PACKAGES})
    for name in ("graph", "lockstep", "teacher", "sim"):
        assert (share("sail_bringup") / "launch" / f"{name}.launch.xml").is_file(), name
    for package, config in (("sail_sim", "sim.yaml"), ("sail_agent", "agent.yaml")):
        assert (share(package) / "config" / config).is_file(), config
    for teacher in ("autopilot", "keyboard"):
        cfg = GraphConfig(teacher=teacher, m=20)
        assert graph_specs(cfg, share) == graph_specs(cfg)  # the installed files start the graph the source's do


def test_the_installed_boat_launch_resolves_to_installed_files_and_executables(colcon_install):
    """boat.launch.xml of the install: its default course and parameter files are the install's, every node it starts
    is an installed executable, and the hardware replay's graph is the source tree's."""
    install = colcon_install.install
    share = install_share({package: install / package for package in PACKAGES})
    specs = LaunchReader(share).specs(share("sail_bringup") / "launch" / BOAT_LAUNCH_FILE)
    course = Path(specs[0].parameters["course_file"])
    assert course.is_file() and course.is_relative_to(install / "sail_sim" / "share"), course
    for package, config in (("sail_boat", "boat.yaml"), ("sail_agent", "agent.yaml")):
        assert (share(package) / "config" / config).is_file(), config
    for spec in specs:
        assert colcon_install.executable(spec.package, spec.executable).is_file(), spec.label
    replay = ReplayConfig(log_file="/logs/round.nmea", course_file="/logs/course.yaml", checkpoint_path="/logs/a.npz")
    assert boat_specs(replay, share) == boat_specs(replay)


def test_installed_node_is_visible_to_a_probe(colcon_install, launch, ros_context, executor):
    # The simulator: it needs no other node to come up.
    launch.start(
        [str(colcon_install.executable("sail_sim", "sim_node")), "--ros-args", "-r", "__node:=probe_target"],
        name="sim_node",
        env=colcon_install.env,
    )
    probe = Node("probe", context=ros_context)
    executor.add_node(probe)
    spin_until(
        executor,
        lambda: "probe_target" in probe.get_node_names(),
        timeout_s=30.0,
        what="node probe_target (sim_node) in the graph",
    )
    assert NODE_NAMES["sim_node"] not in probe.get_node_names()  # the remap took effect


def test_ros2_run_sail_demo_processes_starts_the_installed_nodes(colcon_install, tmp_path):
    """``ros2 run sail_bringup sail-demo --processes`` of a sourced install: each node from the install."""
    import subprocess

    env = {**colcon_install.env, "ROS_LOG_DIR": str(tmp_path / "ros_log")}
    probe = subprocess.run([str(colcon_install.executable("sail_bringup", "sail-demo")), "--help"], env=env,
                           capture_output=True, text=True, timeout=120)
    assert probe.returncode == 0, probe.stderr[-2000:]
    found = subprocess.run(
        [sys.executable, "-c", "from sail_bringup.graph import package_prefix; print(package_prefix('sail_sim'))"],
        env=env, capture_output=True, text=True, timeout=120)
    assert found.stdout.strip() == str(colcon_install.install / "sail_sim"), found.stderr[-2000:]
    run = subprocess.run([str(colcon_install.executable("sail_bringup", "sail-demo")), "--processes", "--learner",
                          "paper", "--frames", "300", "--out", str(tmp_path / "run")], env=env,
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, (run.stdout + run.stderr)[-3000:]
    assert (tmp_path / "run" / "agent_checkpoint.npz").is_file()


def test_nodes_log_each_frame_at_log_level_debug(colcon_install, tmp_path):
    """``ros2 run sail_sim sim_node --ros-args --log-level debug``: a line per frame; none at the default level."""
    import subprocess

    env = {**colcon_install.env, "ROS_LOG_DIR": str(tmp_path / "ros_log")}
    exe = str(colcon_install.executable("sail_sim", "sim_node"))
    outputs = {}
    for level in ("debug", "info"):
        proc = subprocess.Popen([exe, "--ros-args", "-p", "mode:=realtime", "--log-level", level], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
        lines = []
        for line in proc.stdout:  # the node logs its start, then (at debug) every frame it publishes
            lines.append(line)
            if "frame 5 published" in line or len(lines) > 2000 or ("realtime world" in line and level == "info"):
                break
        proc.terminate()
        proc.wait(timeout=30)
        outputs[level] = "".join(lines)
    assert "[DEBUG]" in outputs["debug"] and "frame 5 published" in outputs["debug"]
    assert "[DEBUG]" not in outputs["info"]
