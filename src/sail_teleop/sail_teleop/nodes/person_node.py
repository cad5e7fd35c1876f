"""person_node (node ``sail_person``): a model of a person at the keyboard, sailing one boat through teleop_node.

For every frame of its boat (odom and true wind paired by stamp, as autopilot_node pairs them) it asks
``sail_teleop.core.Autopilot`` for the action it wants and ``sail_teleop.core.PersonModel`` which keys a person
types for it by the frame's sim time (``frame / frame_rate_hz``, the time ``PersonTeacher`` counts), and
publishes each key name as std_msgs/String on ``keyboard/key`` (``/keyboard/key``, what keyboard_node
publishes), for teleop_node to turn into the boat's commands. With ``takeover_boats`` it also pairs those robots'
odom into the frame and, while the agent's latched ``sail_agent/phase`` is ``anchor``, takes a robot in trouble
over by its selection key as ``sail_teleop.core.console_person.ConsolePerson`` decides. Topics and parameters are
in the package README.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
import sys
import time

from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.exceptions import InvalidParameterValueException
from sail_common.clock import frame_of, stamp_ns
from sail_common.description import WorldListener
from sail_common.faults import FaultCounter
from sail_common.frames import FRAME_WINDOW_NS, FrameAssembler, offer_counted
from sail_common.messages import odom_pose_velocity
from sail_common.params import ParamSpec, declare
from sail_common.qos import COMMAND, LATCHED, STEPPING_MODES, stream_qos
from sail_common.runtime import LastCommandNode, run
from sail_common.wire import subscribe
from sail_common.world import WorldDescription, WorldMismatch
from sail_sim.core import world_of
from std_msgs.msg import String

from sail_teleop.core import Autopilot, AutopilotConfig, PersonConfig, PersonModel
from sail_teleop.core.console_person import ConsolePerson
from sail_teleop.core.steering import MAX_ROBOTS
from sail_teleop.core.takeover import Sighting, Takeover, compile_kernels
from sail_teleop.nodes.autopilot_node import AUTOPILOT_SPECS
from sail_teleop.nodes.takeover_watch import sight_robots, subscribe_robots
from sail_teleop.nodes.teleop_node import KEY_TOPIC

PHASE_TOPIC = "sail_agent/phase"  # agent_node's latched phase; a robot is taken over only in ANCHOR_PHASE
ANCHOR_PHASE = "anchor"

_P = PersonConfig()
PERSON_SPECS = [
    ParamSpec(f.name, getattr(_P, f.name), f"PersonConfig.{f.name} (see the sail_teleop README)", low=0.0,
              high=1.0 if f.name.endswith("_fraction") else 10.0, read_only=True)
    for f in fields(PersonConfig) if f.name != "seed"
]
SPECS = [
    ParamSpec("boat", "teacher", "the boat the person sails: its <boat>/odom in, keys out for teleop_node",
              read_only=True),
    ParamSpec("mode", "realtime", "stepping mode of the sim (sets the QoS of odom and wind)", choices=STEPPING_MODES,
              read_only=True),
    ParamSpec("seed", _P.seed, "seed of the person's generator (reaction times, late and wrong presses)", low=0,
              high=2**31 - 1, read_only=True),
    ParamSpec("takeover_boats", [], "robots the person takes over by their selection keys 1..9 while the agent's "
              "phase is anchor: teleop_node's takeover_boats, in the same order; [] = none", read_only=True),
] + PERSON_SPECS + AUTOPILOT_SPECS


@dataclass(frozen=True)
class PersonSettings:
    boat: str
    mode: str
    takeover_boats: list


def _config(node, config_class, specs, extra=()):
    """``config_class`` of the node's parameters ``specs`` (and ``extra`` names); a refusal names its reason."""
    values = {s.name: node.get_parameter(s.name).value for s in specs}
    values.update({name: node.get_parameter(name).value for name in extra})
    try:
        return config_class(**values)
    except ValueError as exc:
        raise InvalidParameterValueException(f"{config_class.__name__} parameters", values, str(exc)) from None


class PersonNode(LastCommandNode):
    """The Autopilot's decisions typed by a PersonModel on ``keyboard/key`` (and the robots it takes over in
    ANCHOR, by ``ConsolePerson``); the stop key when it shuts down."""

    def __init__(self, **kwargs):
        super().__init__("sail_person", **kwargs)
        self.settings = declare(self, SPECS, PersonSettings)
        self.pilot_config = _config(self, AutopilotConfig, AUTOPILOT_SPECS)
        self.person = PersonModel(_config(self, PersonConfig, PERSON_SPECS, extra=("seed",)))
        self.faults = FaultCounter(self)
        self.autopilot: Autopilot | None = None
        self.frame_rate_hz = 0.0
        self.pairing = FrameAssembler(("odom", "wind"), time.monotonic, keep_incomplete=False,
                                      window_ns=FRAME_WINDOW_NS)
        self.console = ConsolePerson(self.person)  # the keys of each frame, robots or none
        self.phase: str | None = None  # the agent's, from its latched sail_agent/phase
        self._pose = self._velocity = None  # the robots' rows of a Sighting (with takeover_boats)
        self.frames_answered = 0  # frames the person has seen
        self.keys_sent = 0
        self.world = WorldListener(self, self._on_world, self.faults, on_restart=self._on_restart)

    def _on_restart(self) -> None:
        self._answer(self.pairing.restart())  # the person lets go once the frames' time runs back

    def _on_world(self, world: WorldDescription) -> None:
        boat, watched = self.settings.boat, list(self.settings.takeover_boats)
        if boat not in world.boats or boat in watched or not set(watched) <= set(world.boats) \
                or len(set(watched)) != len(watched) or len(watched) > MAX_ROBOTS:
            raise WorldMismatch(f"boat, takeover_boats: the world has boats {list(world.boats)}, person_node sails "
                                f"{boat!r} and takes over {watched} (distinct robots, at most {MAX_ROBOTS})")
        try:
            world_config, course = world_of(world)
            self.autopilot = Autopilot(course, world_config, self.pilot_config)
        except ValueError as exc:
            raise WorldMismatch(f"person_node cannot sail the world described: {exc}") from None
        # Compile (or load from numba's cache) its kernels now, before it listens: one decision at its start.
        self.autopilot.act(course.starts[world.boats.index(boat)], np.zeros(2), world_config.true_wind_map())
        self.autopilot.reset()
        self.frame_rate_hz = world_config.frame_rate_hz
        qos = stream_qos(self.settings.mode)
        self._odom_topic = f"{boat}/odom"
        subscribe(self, Odometry, self._odom_topic, self._on_odom, qos, self.faults.drop)
        subscribe(self, Vector3Stamped, "wind", self._on_wind, qos, self.faults.drop)
        if watched:
            self._watch(watched, world_config, course, qos)
        self.publisher = self.create_publisher(String, KEY_TOPIC, COMMAND)
        # A hand on the keys: the stop key once teleop_node listens, whatever frame came (the world may wait for the
        # teacher's first key at frame 0, and a best-effort frame 0 may have gone out before this node heard it).
        self._start_timer = self.create_timer(0.1, self._press_to_start)
        watching = f", taking over {watched} by keys 1..{len(watched)} in {ANCHOR_PHASE}" if watched else ""
        self.get_logger().info(f"sailing {boat} by keys on {self.publisher.topic_name} ({self.settings.mode}), "
                               f"reaction {self.person.config.reaction_mean_s} s{watching}")

    def _press_to_start(self) -> None:
        if self.publisher.get_subscription_count() > 0:
            self.publisher.publish(String(data=self.person.stop_key))
            self.keys_sent += 1
            self.destroy_timer(self._start_timer)

    def _watch(self, robots: list[str], world_config, course, qos) -> None:
        """The robots' odom paired into each frame with the teacher's and the wind; the agent's phase."""
        takeover = Takeover(course, world_config, range(len(robots)), self.pilot_config)
        compile_kernels(course, world_config, self.pilot_config)  # before it listens
        self.console = ConsolePerson(self.person, takeover)
        self.pairing = FrameAssembler(("odom", *range(len(robots)), "wind"), time.monotonic, keep_incomplete=False,
                                      window_ns=FRAME_WINDOW_NS)
        self._pose, self._velocity = np.zeros((len(robots), 3)), np.zeros((len(robots), 2))
        subscribe_robots(self, robots, qos, self._offer)
        self.create_subscription(String, PHASE_TOPIC, self._on_phase, LATCHED)

    def _on_phase(self, msg: String) -> None:
        self.phase = msg.data

    def _on_wind(self, msg: Vector3Stamped) -> None:
        wind = np.array([msg.vector.x, msg.vector.y])
        if not np.isfinite(wind).all():
            self.faults.drop("wind", "non-finite wind")
            return
        self._offer("wind", "wind", msg.header.stamp, wind)

    def _on_odom(self, msg: Odometry) -> None:
        fault, parts = odom_pose_velocity(msg)
        if fault is not None:
            self.faults.drop(self._odom_topic, fault)
            return
        self._offer("odom", self._odom_topic, msg.header.stamp, parts)

    def _offer(self, part: str, topic: str, stamp, value) -> None:
        """Offer a part to the pairing; count a stamp far from the current frame's; act on what it releases."""
        self._answer(offer_counted(self.pairing, stamp_ns(stamp), part, value, self.faults.drop, topic))

    def _answer(self, frames) -> None:
        """The person sees every frame whose odom and wind both came, and types the keys due by its time."""
        for frame in frames:
            pose, velocity = frame.parts["odom"]
            wanted = self.autopilot.act(pose, velocity, frame.parts["wind"])
            now_s = frame_of(frame.stamp, self.frame_rate_hz) / self.frame_rate_hz
            sighting = None
            if self.console.takeover is not None:
                sight_robots(frame, self._pose, self._velocity)
                sighting = Sighting(self._pose, self._velocity, frame.parts["wind"])
            for key in self.console.step(now_s, wanted, self.phase == ANCHOR_PHASE, sighting):
                self.publisher.publish(String(data=key))
                self.keys_sent += 1
            self.frames_answered += 1

    def last_command(self) -> String:
        """The stop key: the person lets go of the keys."""
        return String(data=self.person.stop_key)


def main(args=None):
    sys.exit(run(PersonNode, args))


if __name__ == "__main__":
    main()
