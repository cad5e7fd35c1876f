"""perception_node: a boat's scans and apparent wind, paired by stamp, to its stamped state record; one boat
(its namespace's) or, with ``boats``, several in one process.

Topics, parameters, pairing and validation are described in the package README.
"""

from __future__ import annotations

import array
from dataclasses import dataclass
import math
import sys
import time

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3Stamped
import numpy as np
from rclpy.node import Node
from sail_common.clock import stamp_ns
from sail_common.description import WorldListener
from sail_common.faults import FaultCounter
from sail_common.frames import FRAME_WINDOW_NS, Frame, FrameAssembler, jump_message
from sail_common.hops import hop_log
from sail_common.params import ParamSpec, declare
from sail_common.qos import STEPPING_MODES, stream_qos
from sail_common.records import RecordLayout
from sail_common.runtime import run
from sail_common.wire import subscribe
from sail_common.wire_out import RecordTemplate
from sail_common.world import WorldDescription, WorldMismatch
from sensor_msgs.msg import LaserScan, PointCloud2

from sail_perception.core import NearnessFourier, PerceptionConfig, scan_fault
from sail_perception.nodes.pairing import PairingFaults

TOPICS = {"target": "scan/target", "boundary": "scan/boundary", "wind": "apparent_wind"}
PARTS = tuple(TOPICS)
# LaserScan angles are float32: pi/180 is off by ~3e-10 rad there, an angle near pi by ~1e-7.
ANGLE_TOLERANCE_RAD = 1e-6

_DEFAULTS = PerceptionConfig()

SPECS = [
    ParamSpec("mode", "realtime", "stepping mode: realtime = sensor-data QoS (best effort), "
              "lockstep = reliable; must match the sim", choices=STEPPING_MODES, read_only=True),
    ParamSpec("harmonics_target", _DEFAULTS.harmonics_target, "N+: Fourier harmonics of the target nearness "
              "(2N+1 values), at most (n_rays - 1) / 2 of the world's scans", low=0, high=17999, read_only=True),
    ParamSpec("harmonics_boundary", _DEFAULTS.harmonics_boundary, "N-: Fourier harmonics of the boundary nearness "
              "(2N+1 values), at most (n_rays - 1) / 2 of the world's scans", low=0, high=17999, read_only=True),
    ParamSpec("length_scale_m", _DEFAULTS.length_scale_m, "lambda of the nearness exp(-d / lambda), metres",
              low=1e-3, high=1e6, read_only=True),
    ParamSpec("weight_a0", _DEFAULTS.weight_a0, "weight of both a0 in the state (paper: 0.5)",
              low=1e-6, high=1e6, read_only=True),
    ParamSpec("weight_harmonics", _DEFAULTS.weight_harmonics, "weight of every a_k, b_k in the state (paper: 2)",
              low=1e-6, high=1e6, read_only=True),
    ParamSpec("weight_wind", _DEFAULTS.weight_wind, "weight of the apparent wind in the state (paper: 0.5)",
              low=1e-6, high=1e6, read_only=True),
    ParamSpec("pairing_buffer", 8, "frames waiting for a missing part at most; opening one more drops the oldest",
              low=1, high=10000, read_only=True),
    ParamSpec("boats", [], "boats served, each on /<boat>/scan/target, ... -> /<boat>/state (one process for "
              "them all); [] = one boat, the node's namespace, on relative topics", read_only=True,
              check=lambda v: None if len(set(v)) == len(v) and all(v) else f"boats must be unique names, got {v}"),
]


@dataclass(frozen=True)
class PerceptionSettings:
    mode: str
    harmonics_target: int
    harmonics_boundary: int
    length_scale_m: float
    weight_a0: float
    weight_harmonics: float
    weight_wind: float
    pairing_buffer: int
    boats: list

    def config(self, n_rays: int) -> PerceptionConfig:
        """The core's config for the world's ``n_rays``-ray scans (ValueError if they cannot go together)."""
        return PerceptionConfig(
            n_rays=n_rays,
            harmonics_target=self.harmonics_target,
            harmonics_boundary=self.harmonics_boundary,
            length_scale_m=self.length_scale_m,
            weight_a0=self.weight_a0,
            weight_harmonics=self.weight_harmonics,
            weight_wind=self.weight_wind,
        )


class BoatPerception:
    """One boat's pairing by stamp and its state publisher, on topics under ``prefix`` ('' = the node's own)."""

    def __init__(self, node: PerceptionNode, index: int, prefix: str, boat: str, qos):
        self.prefix = prefix
        self.pairing = FrameAssembler(PARTS, time.monotonic, keep_incomplete=False,
                                      capacity=node.settings.pairing_buffer, window_ns=FRAME_WINDOW_NS)
        self.pairing_faults = PairingFaults(self.pairing, node.faults)
        self.publisher = node.create_publisher(PointCloud2, f"{prefix}state", qos)
        self.state = None  # the state record's template (sail_common.wire_out) and its frame id
        self.hop_events = (f"complete:{boat}", f"state:{boat}")
        # Raw: each message read from its bytes (sail_common.wire), not built as rclpy's Python message.
        for part in ("target", "boundary"):
            subscribe(node, LaserScan, prefix + TOPICS[part], lambda m, part=part: node.on_scan(part, m, index), qos,
                      node.faults.drop)
        subscribe(node, Vector3Stamped, prefix + TOPICS["wind"], lambda m: node.on_wind(m, index), qos,
                  node.faults.drop)


class PerceptionNode(Node):
    """Pairs each boat's scans and wind by stamp and publishes its state record with that stamp: one boat (its
    namespace's, relative topics) or, with ``boats``, every boat named (topics under ``/<boat>/``)."""

    def __init__(self, **kwargs):
        super().__init__("sail_perception", **kwargs)
        self.settings = declare(self, SPECS, PerceptionSettings)
        self.faults = FaultCounter(self)
        self.core: NearnessFourier | None = None
        self.served: list[BoatPerception] = []
        self.pairing: FrameAssembler | None = None  # the first boat's (the only one without ``boats``)
        self.states_published = 0
        self.hops = hop_log(self.get_fully_qualified_name())
        self.world = WorldListener(self, self._on_world, self.faults, on_restart=self._on_restart)

    def _on_restart(self) -> None:
        for served in self.served:
            self._publish_released(served, served.pairing.restart())

    def _on_world(self, world: WorldDescription) -> None:
        s = self.settings
        unknown = [b for b in s.boats if b not in world.boats]
        if unknown:
            raise WorldMismatch(f"boats: the world has {list(world.boats)}, perception_node serves {s.boats} "
                                f"({unknown} not in the world)")
        try:
            self.core = NearnessFourier(s.config(world.n_rays))
        except ValueError as exc:
            raise WorldMismatch(f"perception_node cannot make a state of the world's {world.n_rays}-ray scans: "
                                f"{exc}") from None
        self.n_rays = world.n_rays
        self.angle_increment_rad = 2.0 * math.pi / world.n_rays
        # Compile (or load from the numba cache) for the wire's read-only float32 views (sail_common.wire) now,
        # not on the first frame: numba types a read-only array apart from a writable one.
        no_hits = np.frombuffer(array.array("f", [math.inf] * world.n_rays).tobytes(), dtype=np.float32)
        self.core.state(no_hits, no_hits, np.zeros(2), dtype=np.float32)
        self.record = RecordLayout(self.core.layout)
        qos = stream_qos(s.mode)
        served = [(f"{b}/", b) for b in s.boats] or [("", self.get_namespace().strip("/"))]
        self.served = [BoatPerception(self, i, prefix, boat, qos) for i, (prefix, boat) in enumerate(served)]
        self.pairing, self.publisher = self.served[0].pairing, self.served[0].publisher
        self.get_logger().info(
            f"{s.mode}: {self.core.state_size} values from {world.n_rays}-ray scans "
            f"(N+ = {s.harmonics_target}, N- = {s.harmonics_boundary}, lambda = {s.length_scale_m} m)"
            + (f" for boats {list(s.boats)}" if s.boats else ""))

    def on_scan(self, part: str, msg: LaserScan, boat: int = 0) -> None:
        """A target or boundary scan of the ``boat``-th boat served: validate, then offer it as that part of its
        frame."""
        fault = self._scan_geometry_fault(msg)
        if fault is None:
            ranges = np.frombuffer(msg.ranges, dtype=np.float32)  # no copy; the message is not reused
            fault = scan_fault(ranges, self.n_rays, msg.range_min)
        if fault is not None:
            self.faults.drop(self.served[boat].prefix + TOPICS[part], fault)
            return
        # The target part carries the header: the state takes its stamp and frame.
        self._offer(boat, part, msg.header.stamp, (ranges, msg.header) if part == "target" else ranges)

    def _scan_geometry_fault(self, msg: LaserScan) -> str | None:
        """Why the scan's header fields are not the world's scan (comparisons written so that NaN fails)."""
        if len(msg.ranges) != self.n_rays:
            return "wrong ray count"
        if not abs(msg.angle_min) <= ANGLE_TOLERANCE_RAD:
            return "wrong angle_min"
        if not abs(msg.angle_increment - self.angle_increment_rad) <= ANGLE_TOLERANCE_RAD:
            return "wrong angle_increment"
        if not 0.0 <= msg.range_min <= msg.range_max:
            return "range_min and range_max not 0 <= range_min <= range_max"
        return None

    def on_wind(self, msg: Vector3Stamped, boat: int = 0) -> None:
        """The apparent wind (x, y) in the boat frame: validate, then offer it as its frame's wind."""
        x, y = msg.vector.x, msg.vector.y
        if not (math.isfinite(x) and math.isfinite(y)):
            self.faults.drop(self.served[boat].prefix + TOPICS["wind"], "non-finite apparent wind")
            return
        self._offer(boat, "wind", msg.header.stamp, np.array((x, y)))

    def _offer(self, boat: int, part: str, stamp, value) -> None:
        served = self.served[boat]
        released = served.pairing.offer(stamp_ns(stamp), part, value)
        served.pairing_faults.report(served.prefix + TOPICS[part])
        self._publish_released(served, released)

    def _publish_released(self, served: BoatPerception, released: list[Frame]) -> None:
        for frame in released:  # complete frames only (keep_incomplete=False), oldest first
            self.hops.mark(frame.stamp, served.hop_events[0])
            if frame.after_jump:
                self.get_logger().warning(jump_message(served.pairing))
            self._publish(served, frame)

    def _publish(self, served: BoatPerception, frame: Frame) -> None:
        target, header = frame.parts["target"]
        state = self.core.state(target, frame.parts["boundary"], frame.parts["wind"], dtype=np.float32)
        if served.state is None or served.state[1] != header.frame_id:
            first = self.record.message(state, Time(sec=header.stamp.sec, nanosec=header.stamp.nanosec),
                                        header.frame_id)
            served.state = (RecordTemplate(first), header.frame_id)
        served.publisher.publish(served.state[0].bytes_of(header.stamp, state))
        self.hops.mark(frame.stamp, served.hop_events[1])
        self.states_published += 1
        self.get_logger().debug(f"state of the frame stamped {frame.stamp} ns published")


def main(args=None):
    sys.exit(run(PerceptionNode, args))


if __name__ == "__main__":
    main()
