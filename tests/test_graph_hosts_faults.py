"""The graph across hosts when the shore's link fails: it is cut at the bridge (a cable pulled at the switch)
and restored, on the three test hosts of ``tests/test_graph_hosts.py`` (boat: sim and perception, shore: the
agent, teacher: the autopilot).

- Lockstep: while the shore is unreachable the sim steps each frame once its lockstep timeout has passed
  without the robots' answers, counting each such frame per robot; the teacher, whose link holds, loses
  nothing; once the link is back the robots answer every frame again and the counts stop.
- Realtime, the robots greedy from a checkpoint, and robot1's rudder_node on the boat: while the shore is
  unreachable the sim steps on (frames without robot1's answer are counted) and the rudder, without
  commands for its ``command_timeout_s``, goes back to the centre and stays there; once the link is back the
  commands reach the boat again and the rudder steers by them.
"""

from __future__ import annotations

from dataclasses import replace
from functools import partial
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
import pytest
from sail_boat.core.rudder import RudderConfig
from sail_bringup.graph import NodeSpec
from sail_bringup.scenario import GraphConfig
from sail_common.qos import COMMAND
from sail_common.testing import DOMAIN_ID
from std_msgs.msg import Float64

from tests.graph_helpers import SIM, FaultWatch
from tests.test_graph_hosts import docked, headless_agent, host_specs, in_dock, three_hosts

ROBOTS = ("robot1", "robot2")
TIMEOUT_FAULT = "cmd_vel:no answer within lockstep_timeout"
LOST_WHILE_CUT = 3  # frames each robot must miss while the shore is cut
AFTER_RESTORE = 200  # frames without a loss once the link is back
RUDDER_TIMEOUT_S = 0.5
CENTRED = "rudder: centred"
CLOSED_LOOP = "rudder: closed loop"
SLEW_S = RudderConfig().max_angle_rad / RudderConfig().max_rate_radps  # from the limit to the centre


def timeouts(faults: FaultWatch) -> dict[str, int]:
    """The sim's frames stepped on its lockstep timeout, per boat."""
    counts = faults.counts(SIM)
    return {b: counts.get(f"{b}/{TIMEOUT_FAULT}", 0) for b in ("teacher", *ROBOTS)}


@pytest.mark.slow
def test_a_cut_shore_link_costs_counted_lockstep_frames_and_the_graph_recovers(colcon_install, tmp_path):
    cfg = replace(GraphConfig(), m=30, lockstep_timeout_s=1.0, checkpoint_interval_steps=0,
                  agent_parameters=(("missing_boat_timeout_s", 1.0),))
    with three_hosts() as hosts:
        while_cut, lost = in_dock(hosts, lockstep_cut, colcon_install, tmp_path / "logs", DOMAIN_ID, cfg)
    print(f"\nshore cut: {while_cut} frames stepped, lost {lost} answers (timeouts per boat) until the link was "
          f"back; none in the {AFTER_RESTORE} frames after")


def lockstep_cut(hosts, install, log_dir, domain_id: int, cfg: GraphConfig) -> tuple[int, dict[str, int]]:
    """In the dock: the frames stepped while the shore was cut, and the answers lost until it was back."""
    with docked(hosts, install, log_dir, domain_id) as dock:
        faults = FaultWatch(dock.probe, [SIM])
        monitor = dock.monitor
        dock.start(host_specs(cfg))
        dock.spin_until(lambda: monitor.frame >= 100 and SIM in faults.latest, 120.0, "100 frames")
        assert timeouts(faults) == dict.fromkeys(timeouts(faults), 0)

        hosts.cut("shore")
        cut_at = monitor.frame
        dock.spin_until(lambda: min(timeouts(faults)[r] for r in ROBOTS) >= LOST_WHILE_CUT, 60.0,
                        f"{LOST_WHILE_CUT} frames stepped without the robots")
        while_cut = monitor.frame - cut_at
        assert timeouts(faults)["teacher"] == 0

        hosts.restore("shore")
        restored_at = monitor.frame
        dock.spin_until(lambda: monitor.frame >= restored_at + 50, 60.0, "50 frames after the link is back")
        settled, settled_at = timeouts(faults), monitor.frame
        dock.spin_until(lambda: monitor.frame >= settled_at + AFTER_RESTORE, 60.0, f"{AFTER_RESTORE} more frames")
        assert timeouts(faults) == settled, (settled, faults.counts(SIM))
    return while_cut, settled


def realtime_specs(cfg: GraphConfig) -> list[NodeSpec]:
    """``cfg``'s graph in realtime, and robot1's rudder_node (on the boat)."""
    specs = [replace(s, parameters={**s.parameters, "mode": "realtime"}) if "mode" in s.parameters else s
             for s in host_specs(cfg)]
    return [*specs, NodeSpec("sail_boat", "rudder_node", namespace="/robot1",
                             parameters={"command_timeout_s": RUDDER_TIMEOUT_S})]


class BoatSide:
    """What the dock sees of robot1 in realtime: the sim's unanswered frames, the rudder's angles (with
    their arrival) and the number of commands."""

    def __init__(self, node):
        self.unanswered = 0
        self.rudder: list[tuple[float, float]] = []
        self.commands = 0
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        node.create_subscription(Float64, "/robot1/rudder/command", self._on_rudder, COMMAND)
        node.create_subscription(TwistStamped, "/robot1/cmd_vel", self._on_command, COMMAND)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.startswith("sail_sim:"):
                self.unanswered = int({kv.key: kv.value for kv in status.values}["unanswered_frames:robot1"])

    def _on_rudder(self, msg: Float64) -> None:
        self.rudder.append((time.monotonic(), msg.data))

    def _on_command(self, _msg: TwistStamped) -> None:
        self.commands += 1


@pytest.mark.slow
def test_while_the_shore_is_unreachable_the_boat_centres_its_rudder_and_steps_on(colcon_install, tmp_path):
    checkpoint = tmp_path / "agent.npz"
    cfg = replace(GraphConfig(), m=30, checkpoint_path=str(checkpoint), resume=True, evaluate=True,
                  checkpoint_interval_steps=0)
    headless_agent(cfg, 2_000).save(checkpoint)  # past the record phase: a partition to act greedily on
    with three_hosts() as hosts:
        centred_s, unanswered = in_dock(hosts, realtime_cut, colcon_install, tmp_path / "logs", DOMAIN_ID, cfg)
    print(f"\nrealtime, shore cut: the rudder centred {centred_s:.1f} s after the cut, {unanswered} frames stepped "
          f"without robot1")


def realtime_cut(hosts, install, log_dir, domain_id: int, cfg: GraphConfig) -> tuple[float, int]:
    """In the dock: the seconds from the cut to the rudder centred, and the frames stepped without robot1."""
    with docked(hosts, install, log_dir, domain_id, mode="realtime") as dock:
        boat = BoatSide(dock.probe)
        dock.start(realtime_specs(cfg))
        rudder_log = partial(dock.graphs[0].log_text, "rudder_node_robot1")
        dock.spin_until(lambda: boat.commands >= 100, 120.0, "robot1's commands at the dock")
        assert CLOSED_LOOP in rudder_log(), rudder_log()

        hosts.cut("shore")
        cut_at, unanswered = time.monotonic(), boat.unanswered
        dock.spin_until(lambda: CENTRED in rudder_log().split(CLOSED_LOOP, 1)[1] and boat.unanswered >= unanswered
                        + 40, 60.0, "the rudder centred and 40 frames stepped without robot1")
        centred_at = time.monotonic()
        back_at = centred_at + SLEW_S  # the blade back at the centre from any angle
        dock.spin_until(lambda: boat.rudder[-1][0] > back_at + 1.0, 10.0, "a second of the rudder at the centre")
        assert all(angle == 0.0 for at, angle in boat.rudder if at > back_at), "the rudder moved while centred"
        commands = boat.commands

        hosts.restore("shore")
        dock.spin_until(lambda: boat.commands >= commands + 40 and CLOSED_LOOP in rudder_log().rsplit(CENTRED, 1)[1],
                        60.0, "robot1's commands and the rudder's closed loop back")
        return centred_at - cut_at, boat.unanswered - unanswered
