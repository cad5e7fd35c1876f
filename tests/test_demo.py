"""make demo's runner, as a user starts it: both compositions, its run folder, Ctrl-C, no process left; a real
boat's graph replaying a recorded NMEA log."""

import csv
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from sail_agent.core import SharedAgent
from sail_bringup.demo import parse_args
from sail_bringup.launch_file import LaunchReader, package_share
from sail_bringup.nmea_log import sail_round, write_log
from sail_bringup.scenario import BOAT_LAUNCH_FILE
from sail_common.testing import ros_env

RUN_FILES = ("agent_checkpoint.npz", "scene.png", "summed_reward.csv", "summed_reward.png")
# A realtime graph of a process per node may lose a frame on a busy machine (a node that falls behind drops what its
# queue cannot hold, the agent goes on without a late state; the in-process replay of tests/test_hardware_replay.py
# counts them exactly): of a replayed log's frames, each node takes at least this share.
REALTIME_SHARE = 0.9


def demo(out: Path, *args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "sail_bringup.demo", "--out", str(out), "--progress-every", "1", *args],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=ros_env(), start_new_session=True,
    )


def children_of(pid: int) -> list[int]:
    """Live processes whose parent is ``pid`` (Linux /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                found.append(int(entry.name))
    return found


def finish(proc: subprocess.Popen, timeout_s: float) -> str:
    try:
        out, _ = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
        pytest.fail(f"the demo did not end in {timeout_s} s:\n{out[-3000:]}")
    return out


def check_run_folder(out: Path, frames: int) -> None:
    for name in RUN_FILES:
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    with open(out / "summed_reward.csv") as f:
        rows = list(csv.DictReader(f))
    steps = [int(r["step"]) for r in rows]
    # One row per 1,000-frame window, through the budget (the graph may run a few frames past it).
    assert steps == list(range(1000, steps[-1] + 1, 1000)) and steps[-1] >= frames, steps
    saved = SharedAgent.load(out / "agent_checkpoint.npz")
    assert saved.step_count >= frames


@pytest.mark.slow
@pytest.mark.parametrize("composition", [[], ["--processes"]], ids=["one-executor", "one-process-per-node"])
def test_demo_runs_its_frames_and_writes_the_run_folder(tmp_path, composition):
    frames = 3000
    proc = demo(tmp_path / "run", "--frames", str(frames), "--learner", "paper", *composition)
    out = finish(proc, 300)
    assert proc.returncode == 0, out[-3000:]
    assert "[demo] frame" in out and "frames/s" in out and "phase" in out
    assert "record -> teach" in out or "phase teach" in out
    check_run_folder(tmp_path / "run", frames)
    assert "Traceback" not in out, out[-3000:]


@pytest.mark.slow
def test_ctrl_c_ends_the_demo_cleanly_and_leaves_no_process(tmp_path):
    proc = demo(tmp_path / "run", "--frames", "10000000", "--processes", "--learner", "paper")
    lines = []
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        lines.append(line)
        if line.startswith("[demo] frame") and "phase record" in line or "phase teach" in line:
            break
    else:
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail("no progress line:\n" + "".join(lines[-50:]))
    children = children_of(proc.pid)
    assert len(children) >= 6  # sim, three perceptions, agent, autopilot
    os.kill(proc.pid, signal.SIGINT)
    out = "".join(lines) + finish(proc, 60)
    assert proc.returncode == 0, out[-3000:]
    assert "interrupted" in out
    for name in RUN_FILES:
        assert (tmp_path / "run" / name).is_file(), name
    for pid in children:
        assert not Path(f"/proc/{pid}").exists() or "Z" in Path(f"/proc/{pid}/stat").read_text().split()[2]
    saved = SharedAgent.load(tmp_path / "run" / "agent_checkpoint.npz")
    assert np.isfinite(saved.q).all()


@pytest.mark.slow
def test_the_default_demo_trains_headless_then_its_robots_sail_clean_rounds_in_the_graph(tmp_path):
    """Without a checkpoint the demo first trains its default learner headless (with a progress bar), then
    runs the graph with the robots greedy from that checkpoint: each completes a round without a contact."""
    proc = demo(tmp_path / "run", "--frames", "4000")
    out = finish(proc, 600)
    assert proc.returncode == 0, out[-3000:]
    assert "[demo] the robots learn headless first: learner bc_takeover, 600,000 frames" in out, out[-3000:]
    assert (tmp_path / "run" / "training" / "bc_takeover_seed0" / "checkpoint.npz").is_file()
    last = [line for line in out.splitlines() if line.startswith("[demo] frame")][-1]
    assert "phase evaluate" in last, last
    for robot in ("robot1", "robot2"):
        rounds, clean = re.search(rf"{robot}: (\d+) rounds \((\d+) clean\)", last).groups()
        assert int(clean) >= 1 and int(rounds) >= int(clean), last
    assert "Traceback" not in out, out[-3000:]


@pytest.mark.slow
def test_demo_shows_a_policy_from_a_sail_experiment_checkpoint(tmp_path):
    """sail-experiment trains headless; the demo starts the graph from its checkpoint, robots greedy."""
    subprocess.run(
        [sys.executable, "-m", "sail_bringup.experiment", "--m", "10", "--seed", "1", "--steps", "20000",
         "--anchor-steps", "5000", "--teach-rounds", "2", "--out", str(tmp_path / "exp"), "--progress", "none"],
        check=True, env=ros_env(), capture_output=True, timeout=300,
    )
    [checkpoint] = (tmp_path / "exp").glob("*/checkpoint.npz")
    trained = SharedAgent.load(checkpoint)
    proc = demo(tmp_path / "run", "--frames", "1500", "--checkpoint", str(checkpoint), "--evaluate")
    out = finish(proc, 300)
    assert proc.returncode == 0, out[-3000:]
    assert "m = 10" in out and "phase evaluate" in out, out[-3000:]
    shown = SharedAgent.load(tmp_path / "run" / "agent_checkpoint.npz")
    # Greedy acting without updates: the table is the trained one, untouched; the original file too.
    np.testing.assert_array_equal(shown.q, trained.q)
    np.testing.assert_array_equal(SharedAgent.load(checkpoint).q, trained.q)
    assert shown.step_count >= trained.step_count + 1500


@pytest.mark.slow
def test_a_killed_runner_leaves_no_node_process(tmp_path):
    """SIGKILL gives the runner no chance to stop its nodes: they end with it (parent-death signal)."""
    proc = demo(tmp_path / "run", "--frames", "10000000", "--processes", "--learner", "paper")
    deadline = time.monotonic() + 120
    while not proc.stdout.readline().startswith("[demo] frame"):
        if time.monotonic() > deadline or proc.poll() is not None:
            os.killpg(proc.pid, signal.SIGKILL)
            pytest.fail("no progress line")
    children = children_of(proc.pid)
    assert len(children) >= 6
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 30
    alive = children
    while alive and time.monotonic() < deadline:
        alive = [pid for pid in children if Path(f"/proc/{pid}").exists()
                 and Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"]
        time.sleep(0.1)
    for pid in alive:
        os.kill(pid, signal.SIGKILL)
    assert alive == [], f"node processes outlived the runner: {alive}"


@pytest.mark.parametrize("composition", [[], ["--processes"]], ids=["one-executor", "one-process-per-node"])
def test_record_bag_writes_the_session_from_frame_0(tmp_path, composition):
    from rosbags.rosbag2 import Reader
    from sail_bringup.session_bag import cdr_stamp_ns

    frames = 300
    proc = demo(tmp_path / "run", "--frames", str(frames), "--learner", "paper", "--record-bag",
                str(tmp_path / "bag"), *composition)
    out = finish(proc, 300)
    assert proc.returncode == 0 and "Traceback" not in out, out[-3000:]
    assert re.search(rf"\[demo\] recorded [\d,]+ messages to {re.escape(str(tmp_path / 'bag'))}", out), out[-3000:]
    with Reader(tmp_path / "bag") as reader:
        topics = {c.topic: c for c in reader.connections}
        assert topics["/teacher/odom"].msgtype == "nav_msgs/msg/Odometry"
        for name in ("/teacher/state", "/robot1/cmd_vel", "/clock"):
            stamps = [cdr_stamp_ns(data) for _, _, data in reader.messages(connections=[topics[name]])]
            assert stamps[:frames - 1] == [k * 25_000_000 for k in range(frames - 1)], name
        assert next(reader.messages(connections=[topics["/world_description"]]), None) is not None


def test_a_hardware_replay_runs_boat_launch_on_a_logged_round_and_writes_the_run_folder(tmp_path):
    """--hardware-replay FILE --processes: boat.launch.xml's nodes, one process each, replay a scripted round's noisy
    NMEA log (three times its pace, on its own clock) with the agent greedy from the checkpoint the demo trains
    headless first. The referee judges every fix and the round; the run folder holds the referee's summed rewards
    and the untouched Q-table; every node process started and ended cleanly."""
    log = tmp_path / "round.nmea"
    positions, _, n_lines = write_log(sail_round(), log)
    fixes, window = sum(p is not None for p in positions), 50
    proc = demo(tmp_path / "run", "--hardware-replay", str(log), "--processes", "--replay-rate", "3",
                "--learner", "paper", "--train-steps", "5000", "--measure-every", str(window))
    out = finish(proc, 300)
    assert proc.returncode == 0 and "Traceback" not in out, out[-3000:]
    run = tmp_path / "run"
    for name in RUN_FILES:
        assert (run / name).is_file() and (run / name).stat().st_size > 0, name
    judged = int(re.search(r"robot1: ([\d,]+) frames judged by the referee", out).group(1).replace(",", ""))
    assert REALTIME_SHARE * fixes <= judged <= fixes, (judged, fixes)  # each fix a frame, the referee's
    assert "1 rounds (1 clean), 0 contacts" in out, out[-3000:]
    with open(run / "summed_reward.csv") as f:
        steps = [int(r["step"]) for r in csv.DictReader(f)]
    assert steps == list(range(window, judged + 1, window)), steps
    trained = SharedAgent.load(run / "training" / "paper_seed0" / "checkpoint.npz")
    shown = SharedAgent.load(run / "agent_checkpoint.npz")
    np.testing.assert_array_equal(shown.q, trained.q)  # greedy: acted on every frame, learnt nothing
    assert shown.step_count - trained.step_count >= REALTIME_SHARE * judged  # the agent acted on the frames
    launch = package_share("sail_bringup") / "launch" / BOAT_LAUNCH_FILE
    labels = {spec.label for spec in LaunchReader(package_share).specs(launch)}
    ended = re.search(r"\[demo\] node processes ended: (.*) \(all cleanly\)$", out, re.MULTILINE)
    assert ended is not None, out[-3000:]
    assert dict(item.split(" ") for item in ended.group(1).split(", ")) == dict.fromkeys(labels, "0")
    for label in labels:  # each started as its own process (its log), and ended on the runner's SIGINT (0)
        assert "Traceback" not in (run / "logs" / f"{label}.log").read_text(), label
    assert f"replay of {log} done: {n_lines} lines" in (run / "logs" / "nmea_node_robot1.log").read_text()


def test_a_hardware_replay_of_a_log_that_is_not_there_is_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        parse_args(["--hardware-replay", str(tmp_path / "none.nmea")])
    assert exit_info.value.code == 2
    assert "none.nmea: no such file (without FILE the demo writes a scripted round's log" in capsys.readouterr().err

