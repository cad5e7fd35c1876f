"""The launch-file reader on small files, and sail_bringup's own launch files as the graph runner reads them."""

from __future__ import annotations

from pathlib import Path

import pytest
from sail_bringup.launch_file import LaunchFileError, LaunchReader, package_share
from sail_bringup.scenario import GraphConfig, graph_specs, launch_arguments

SHARE = {"demo_pkg": Path("/opt/demo_pkg_share")}


def reader(tmp_path: Path) -> LaunchReader:
    return LaunchReader(lambda pkg: tmp_path if pkg == "here" else SHARE[pkg])


def write(tmp_path: Path, name: str, body: str) -> Path:
    path = tmp_path / name
    path.write_text(f"<launch>\n{body}\n</launch>\n")
    return path


def test_arguments_substitutions_and_typed_parameters(tmp_path, monkeypatch):
    monkeypatch.setenv("SAIL_TEST_ENV", "from-env")
    path = write(tmp_path, "a.launch.xml", """
      <arg name="m" default="100"/>
      <arg name="who" default="robot1"/>
      <let name="ns" value="/$(var who)"/>
      <node pkg="p" exec="e" name="n" namespace="$(var ns)">
        <param name="m" value="$(var m)"/>
        <param name="rate" value="2.0"/>
        <param name="on" value="true"/>
        <param name="boats" value="[a, $(var who)]"/>
        <param name="empty" value="''"/>
        <param name="share" value="$(find-pkg-share demo_pkg)/x"/>
        <param name="env" value="$(env SAIL_TEST_ENV)"/>
        <param name="env_default" value="$(env SAIL_UNSET_ENV fallback)"/>
        <remap from="cmd_vel" to="/$(var who)/cmd_vel"/>
      </node>""")
    (spec,) = reader(tmp_path).specs(path, {"m": 30})
    assert (spec.package, spec.executable, spec.name, spec.namespace) == ("p", "e", "n", "/robot1")
    assert spec.parameters == {"m": 30, "rate": 2.0, "on": True, "boats": ["a", "robot1"], "empty": "",
                               "share": "/opt/demo_pkg_share/x", "env": "from-env", "env_default": "fallback"}
    assert spec.remaps == (("cmd_vel", "/robot1/cmd_vel"),)
    assert spec.ros_args(None) == ["--ros-args", "-r", "__ns:=/robot1", "-r", "__node:=n",
                                   "-r", "cmd_vel:=/robot1/cmd_vel"]


def test_conditions_parameter_files_and_includes(tmp_path):
    (tmp_path / "p.yaml").write_text("n:\n  ros__parameters:\n    a: 1\n    b: x\n/**:\n  ros__parameters:\n"
                                     "    c: 2.5\n")
    write(tmp_path, "inner.launch.xml", """
      <arg name="x" default="inner"/>
      <arg name="outer" default="unset"/>
      <node pkg="p" exec="inner"><param name="x" value="$(var x)"/><param name="outer" value="$(var outer)"/></node>""")
    path = write(tmp_path, "outer.launch.xml", """
      <arg name="outer" default="seen"/>
      <arg name="use" default="false"/>
      <node pkg="p" exec="e" name="n" if="$(var use)"/>
      <node pkg="p" exec="f" name="n" unless="$(var use)">
        <param from="$(find-pkg-share here)/p.yaml"/>
        <param name="b" value="y"/>
      </node>
      <include file="$(find-pkg-share here)/inner.launch.xml"><arg name="x" value="given"/></include>""")
    f, inner = reader(tmp_path).specs(path)
    assert f.executable == "f" and f.parameters == {"c": 2.5, "a": 1, "b": "y"}
    assert inner.parameters == {"x": "given", "outer": "seen"}  # an include sees the launch configurations
    (e, _inner) = reader(tmp_path).specs(path, {"use": True, "x": "cli"})
    assert e.executable == "e"


def test_a_parameter_file_reaches_a_node_by_its_qualified_name_and_wildcards(tmp_path):
    (tmp_path / "p.yaml").write_text(
        "/**:\n  ros__parameters:\n    a: 0\n    b: 0\n"
        "/**/n:\n  ros__parameters:\n    a: 1\n"
        "/robot1/*:\n  ros__parameters:\n    b: 2\n"
        "/robot2/n:\n  ros__parameters:\n    c: 3\n"
        "n:\n  ros__parameters:\n    d: 4\n")
    path = write(tmp_path, "a.launch.xml", """
      <node pkg="p" exec="e" name="n" namespace="/robot1"><param from="$(find-pkg-share here)/p.yaml"/></node>
      <node pkg="p" exec="e" name="n" namespace="robot2"><param from="$(find-pkg-share here)/p.yaml"/></node>
      <node pkg="p" exec="e" name="n"><param from="$(find-pkg-share here)/p.yaml"/></node>
      <node pkg="p" exec="e" name="m" namespace="/robot1"><param from="$(find-pkg-share here)/p.yaml"/></node>
      <node pkg="p" exec="e"><param from="$(find-pkg-share here)/p.yaml"/></node>""")
    robot1, robot2, plain, other, unnamed = reader(tmp_path).specs(path)
    assert robot1.parameters == {"a": 1, "b": 2}
    assert robot2.parameters == {"a": 1, "b": 0, "c": 3}
    assert plain.parameters == {"a": 1, "b": 0, "d": 4}  # a key without a leading slash is absolute
    assert other.parameters == {"a": 0, "b": 2}
    assert unnamed.parameters == {"a": 0, "b": 0}  # only what matches any name


def test_the_boat_launch_gives_each_driver_its_section_of_the_boat_parameters():
    specs = {s.name: s for s in LaunchReader(package_share).specs(package_share("sail_bringup") / "launch" /
                                                                   "boat.launch.xml", {"source": "file"})}
    assert specs["sail_nmea"].parameters["source"] == "file"  # the launch file's value after the file's
    assert specs["sail_nmea"].parameters["require_checksum"] is True
    assert "mount_offset_deg" in specs["sail_boat_wind"].parameters
    assert "source" not in specs["sail_boat_wind"].parameters


@pytest.mark.parametrize("body, words", [
    ('<group><node pkg="p" exec="e"/></group>', "element <group> not supported"),
    ('<node pkg="p" exec="e" respawn="true"/>', "attribute(s) ['respawn'] not supported"),
    ('<node pkg="p" exec="e"><env name="A" value="1"/></node>', "<node> child <env> not supported"),
    ('<node pkg="p" exec="e"><param name="a" value="$(eval 1 + 1)"/></node>', "substitution $(eval 1 + 1)"),
    ('<node pkg="p" exec="e"><param name="a" value="$(var nope)"/></node>', "$(var nope) names no argument"),
    ('<arg name="a"/>', "argument 'a' has no default"),
    ('<arg name="a" default="maybe"/><node pkg="p" exec="e" if="$(var a)"/>', "not true or false"),
    ('<node exec="e"/>', "lacks ['pkg']"),
])
def test_what_the_reader_does_not_do_is_refused_by_name(tmp_path, body, words):
    with pytest.raises(LaunchFileError) as error:
        reader(tmp_path).specs(write(tmp_path, "bad.launch.xml", body))
    assert words in str(error.value)


def test_an_argument_the_files_do_not_declare_is_refused(tmp_path):
    path = write(tmp_path, "a.launch.xml", '<arg name="m" default="1"/>')
    with pytest.raises(LaunchFileError, match=r"no argument \['mm'\]"):
        reader(tmp_path).specs(path, {"mm": 3})


def test_the_graph_runner_reads_the_shipped_launch_files():
    launch = package_share("sail_bringup") / "launch"
    assert {p.name for p in launch.glob("*.launch.xml")} == {"graph.launch.xml", "lockstep.launch.xml",
                                                             "teacher.launch.xml", "sim.launch.xml",
                                                             "split.launch.xml", "boat.launch.xml"}
    cfg = GraphConfig(m=30, seed=4, contact_resets_to_start=True, checkpoint_path="/tmp/a.npz",
                      learner="dqfd")
    specs = graph_specs(cfg)
    assert [(s.executable, s.namespace) for s in specs] == [
        ("sim_node", ""), ("perception_node", "/teacher"), ("perception_node", "/robot1"),
        ("perception_node", "/robot2"), ("agent_node", ""), ("autopilot_node", "")]
    sim, agent, autopilot = specs[0].parameters, specs[4].parameters, specs[5].parameters
    assert (sim["mode"], sim["seed"], sim["contact_resets_to_start"], sim["boats"]) == \
        ("lockstep", 4, True, ["teacher", "robot1", "robot2"])
    assert (agent["m"], agent["checkpoint_path"], agent["learner"], agent["teacher_boats"]) == \
        (30, "/tmp/a.npz", "dqfd", ["teacher"])
    assert autopilot == {"boat": "teacher", "mode": "lockstep", "takeover_boats": ["robot1", "robot2"]}
    keyboard = graph_specs(GraphConfig(teacher="keyboard", boats=("a", "b", "c"), teacher_boat="b"))
    assert keyboard[0].parameters["mode"] == "realtime" and keyboard[0].parameters["boats"] == ["a", "b", "c"]
    assert keyboard[-1].executable == "teleop_node"
    assert keyboard[-1].parameters == {"cmd_vel_topic": "/b/cmd_vel", "takeover_boats": ["a", "c"]}
    sim_alone = LaunchReader(package_share).specs(launch / "sim.launch.xml", {"mode": "lockstep"})
    assert [s.executable for s in sim_alone] == ["sim_node"] and sim_alone[0].parameters["mode"] == "lockstep"
    boat = LaunchReader(package_share).specs(launch / "boat.launch.xml", {"boat": "b", "file": "/tmp/a.nmea"})
    assert [(s.executable, s.namespace) for s in boat] == [
        ("world_node", ""), ("nmea_node", "/b"), ("odom_node", "/b"), ("wind_node", "/b"), ("chart_ranger_node", "/b"),
        ("referee_node", ""), ("perception_node", "/b"), ("agent_node", ""), ("rudder_node", "/b")]
    assert boat[0].parameters["boats"] == boat[7].parameters["boats"] == ["b"]
    assert boat[0].parameters["course_file"] == boat[2].parameters["course_file"]
    assert boat[1].parameters["file"] == "/tmp/a.nmea" and boat[7].parameters["evaluate"] is True


def test_a_graph_the_launch_files_cannot_run_is_refused():
    with pytest.raises(ValueError, match="three boats"):
        graph_specs(GraphConfig(boats=("teacher", "robot1")))


def test_shared_perception_is_one_perception_node_for_every_boat():
    launch = package_share("sail_bringup") / "launch" / "lockstep.launch.xml"
    specs = LaunchReader(package_share).specs(launch, {**launch_arguments(GraphConfig()), "shared_perception": True})
    perception = [s for s in specs if s.executable == "perception_node"]
    assert [(s.namespace, s.parameters) for s in perception] == [
        ("", {"mode": "lockstep", "boats": ["teacher", "robot1", "robot2"]})]
    assert [s.executable for s in specs] == ["sim_node", "perception_node", "agent_node", "autopilot_node"]


@pytest.mark.parametrize("name", ["graph", "lockstep", "teacher", "split", "boat"])
def test_every_launch_files_learner_argument_reaches_agent_node(name):
    """``learner:=NAME`` of each launch file that starts agent_node is agent_node's ``learner``, each preset's
    name as it is; without it the file's default (the paper's; a human teacher teaches bc_takeover)."""
    from sail_agent.core import LEARNERS

    path = package_share("sail_bringup") / "launch" / f"{name}.launch.xml"
    extra = {"file": "/tmp/a.nmea"} if name == "boat" else {}
    for learner in LEARNERS:
        specs = LaunchReader(package_share).specs(path, {**extra, "learner": learner})
        (agent,) = [s for s in specs if s.executable == "agent_node"]
        assert agent.parameters["learner"] == learner
    (agent,) = [s for s in LaunchReader(package_share).specs(path, extra) if s.executable == "agent_node"]
    assert agent.parameters["learner"] == ("bc_takeover" if name == "teacher" else "paper")
