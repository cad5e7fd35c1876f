"""perception_node: one boat's scans and apparent wind to its state vector.

One node per boat namespace (``-r __ns:=/robot1`` serves boat robot1); all names are relative.

- Subscribes ``scan/target``, ``scan/boundary`` (sensor_msgs/LaserScan) and ``apparent_wind``
  (geometry_msgs/Vector3Stamped, boat frame, the velocity of the air relative to the boat).
- Pairs the three by exact ``header.stamp``. Every topic arrives in order, so once the triple
  of stamp t is complete, an incomplete triple of an earlier stamp can never complete: it is
  discarded (counted as ``pairing:incomplete triple``). At most ``pairing_buffer`` stamps wait;
  a message older than the last state, or a second one for a stamp on the same topic, is
  dropped. Mismatched stamps never pair.
- Publishes ``state`` (std_msgs/Float32MultiArray): ``sail_perception.core.NearnessFourier``
  of float32 ranges, rounded once to float32. ``layout.dim`` lists the consecutive blocks
  (not nested dimensions): label, size, and stride = size; data_offset 0.
- QoS: ``sail_common.qos.stream_qos(mode)`` for the inputs and the state: sensor data (best
  effort) in realtime, where a late frame is worth less than the next; reliable in lockstep,
  where the sim waits for answers and a lost message would cost a timeout.
- Validation: a scan with the wrong ray count, angle_min or angle_increment, or with NaN or
  negative ranges, and a wind with a NaN/inf component, is dropped with a throttled warning
  and counted in ``~/input_faults`` (JSON ``{"topic:fault": count}``). +inf ranges are misses.
"""

from __future__ import annotations

import array
from dataclasses import dataclass
import math
import sys

from geometry_msgs.msg import Vector3Stamped
import numpy as np
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from sail_common.clock import stamp_ns
from sail_common.faults import FaultCounter
from sail_common.params import ParamSpec, declare
from sail_common.qos import STEPPING_MODES, stream_qos
from sail_common.runtime import run
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Float32MultiArray, MultiArrayDimension, MultiArrayLayout

from sail_perception.core import NearnessFourier, PerceptionConfig, scan_fault

TARGET_TOPIC = "scan/target"
BOUNDARY_TOPIC = "scan/boundary"
WIND_TOPIC = "apparent_wind"
TOPICS = (TARGET_TOPIC, BOUNDARY_TOPIC, WIND_TOPIC)
PAIRING = "pairing"
# LaserScan angles are float32: pi/180 is off by ~3e-10 rad there, an angle near pi by ~1e-7.
ANGLE_TOLERANCE_RAD = 1e-6

_DEFAULTS = PerceptionConfig()


def _multiple_of_four(n: int) -> str | None:
    return None if n % 4 == 0 else f"n_rays = {n} must be a multiple of 4 (the Fourier kernel folds quadrants)"


SPECS = [
    ParamSpec("mode", "realtime", "stepping mode: realtime = sensor-data QoS (best effort), "
              "lockstep = reliable; must match the sim", choices=STEPPING_MODES, read_only=True),
    ParamSpec("n_rays", _DEFAULTS.n_rays, "rays per scan expected, evenly over the full circle (a multiple of 4)",
              low=4, high=36000, read_only=True, check=_multiple_of_four),
    ParamSpec("angle_min_rad", _DEFAULTS.angle_min_rad, "expected LaserScan.angle_min: the direction of ray 0, "
              "CCW from the bow (rad)", low=-2 * math.pi, high=2 * math.pi, read_only=True),
    ParamSpec("angle_increment_rad", 2 * math.pi / _DEFAULTS.n_rays, "expected LaserScan.angle_increment (rad); "
              "n_rays * angle_increment_rad must be 2 pi", low=1e-6, high=math.pi / 2, read_only=True),
    ParamSpec("harmonics_target", _DEFAULTS.harmonics_target, "N+: Fourier harmonics of the target nearness "
              "(2N+1 values)", low=0, high=17999, read_only=True),
    ParamSpec("harmonics_boundary", _DEFAULTS.harmonics_boundary, "N-: Fourier harmonics of the boundary nearness "
              "(2N+1 values)", low=0, high=17999, read_only=True),
    ParamSpec("length_scale_m", _DEFAULTS.length_scale_m, "lambda of the nearness exp(-d / lambda), metres",
              low=1e-3, high=1e6, read_only=True),
    ParamSpec("weight_a0", _DEFAULTS.weight_a0, "weight of both a0 in the state (paper: 0.5)",
              low=1e-6, high=1e6, read_only=True),
    ParamSpec("weight_harmonics", _DEFAULTS.weight_harmonics, "weight of every a_k, b_k in the state (paper: 2)",
              low=1e-6, high=1e6, read_only=True),
    ParamSpec("weight_wind", _DEFAULTS.weight_wind, "weight of the apparent wind in the state (paper: 0.5)",
              low=1e-6, high=1e6, read_only=True),
    ParamSpec("pairing_buffer", 8, "stamps with an incomplete triple kept at most; the oldest is discarded",
              low=1, high=10000, read_only=True),
]


@dataclass(frozen=True)
class PerceptionParams:
    mode: str
    n_rays: int
    angle_min_rad: float
    angle_increment_rad: float
    harmonics_target: int
    harmonics_boundary: int
    length_scale_m: float
    weight_a0: float
    weight_harmonics: float
    weight_wind: float
    pairing_buffer: int

    def config(self) -> PerceptionConfig:
        return PerceptionConfig(
            n_rays=self.n_rays,
            harmonics_target=self.harmonics_target,
            harmonics_boundary=self.harmonics_boundary,
            length_scale_m=self.length_scale_m,
            weight_a0=self.weight_a0,
            weight_harmonics=self.weight_harmonics,
            weight_wind=self.weight_wind,
            angle_min_rad=self.angle_min_rad,
        )


class PerceptionNode(Node):
    """Pairs one boat's scans and wind by stamp and publishes its state vector."""

    def __init__(self, **kwargs):
        super().__init__("sail_perception", **kwargs)
        p = self.params = declare(self, SPECS, PerceptionParams)
        if abs(p.n_rays * p.angle_increment_rad - 2 * math.pi) > 1e-6:
            raise InvalidParameterValueException(
                "angle_increment_rad", p.angle_increment_rad,
                f"n_rays * angle_increment_rad = {p.n_rays * p.angle_increment_rad} must be 2 pi (a full circle)",
            )
        try:
            config = p.config()  # refuses e.g. more harmonics than n_rays resolves
        except ValueError as exc:
            raise InvalidParameterValueException(
                "harmonics_target/harmonics_boundary", (p.harmonics_target, p.harmonics_boundary), str(exc)
            ) from exc
        self.core = NearnessFourier(config)
        # Compile (or load from the numba cache) for the wire's read-only float32 views now, not on frame 1.
        no_hits = np.frombuffer(array.array("f", [math.inf] * p.n_rays), dtype=np.float32)
        self.core.state(no_hits, no_hits, np.zeros(2), dtype=np.float32)
        self.faults = FaultCounter(self)
        qos = stream_qos(p.mode)
        self._layout = MultiArrayLayout(
            dim=[MultiArrayDimension(label=label, size=size, stride=size) for label, size in self.core.layout],
            data_offset=0,
        )
        self._pending: dict[int, list] = {}  # stamp (ns) -> [target ranges, boundary ranges, wind]
        self._last_published_ns = -1
        self.states_published = 0
        self._publisher = self.create_publisher(Float32MultiArray, "state", qos)
        self.create_subscription(LaserScan, TARGET_TOPIC, lambda m: self.on_scan(0, m), qos)
        self.create_subscription(LaserScan, BOUNDARY_TOPIC, lambda m: self.on_scan(1, m), qos)
        self.create_subscription(Vector3Stamped, WIND_TOPIC, self.on_wind, qos)
        self.get_logger().info(
            f"{p.mode}: {self.core.state_size} values from {p.n_rays}-ray scans "
            f"(N+ = {p.harmonics_target}, N- = {p.harmonics_boundary}, lambda = {p.length_scale_m} m)"
        )

    def on_scan(self, slot: int, msg: LaserScan) -> None:
        """A target (slot 0) or boundary (slot 1) scan: validate, then offer it for pairing."""
        topic = TOPICS[slot]
        p = self.params
        if len(msg.ranges) != p.n_rays:
            self.faults.drop(topic, "wrong ray count")
            return
        if abs(msg.angle_min - p.angle_min_rad) > ANGLE_TOLERANCE_RAD:
            self.faults.drop(topic, "wrong angle_min")
            return
        if abs(msg.angle_increment - p.angle_increment_rad) > ANGLE_TOLERANCE_RAD:
            self.faults.drop(topic, "wrong angle_increment")
            return
        ranges = np.frombuffer(msg.ranges, dtype=np.float32)  # no copy; the message is not reused
        fault = scan_fault(ranges, p.n_rays)
        if fault is not None:
            self.faults.drop(topic, fault)
            return
        self._offer(slot, stamp_ns(msg.header.stamp), ranges)

    def on_wind(self, msg: Vector3Stamped) -> None:
        """The apparent wind (x, y) in the boat frame: validate, then offer it for pairing."""
        x, y = msg.vector.x, msg.vector.y
        if not (math.isfinite(x) and math.isfinite(y)):
            self.faults.drop(WIND_TOPIC, "non-finite apparent wind")
            return
        self._offer(2, stamp_ns(msg.header.stamp), np.array((x, y)))

    def _offer(self, slot: int, stamp: int, value) -> None:
        topic = TOPICS[slot]
        if stamp <= self._last_published_ns:
            self.faults.drop(topic, "stale stamp")
            return
        entry = self._pending.get(stamp)
        if entry is None:
            entry = self._pending[stamp] = [None, None, None]
            while len(self._pending) > self.params.pairing_buffer:
                del self._pending[min(self._pending)]
                self.faults.drop(PAIRING, "incomplete triple")
        elif entry[slot] is not None:
            self.faults.drop(topic, "duplicate stamp")
            return
        entry[slot] = value
        if entry[0] is None or entry[1] is None or entry[2] is None:
            return
        del self._pending[stamp]
        for older in [s for s in self._pending if s < stamp]:  # can never complete now
            del self._pending[older]
            self.faults.drop(PAIRING, "incomplete triple")
        self._last_published_ns = stamp
        self._publish(*entry)

    def _publish(self, target: np.ndarray, boundary: np.ndarray, wind: np.ndarray) -> None:
        state = self.core.state(target, boundary, wind, dtype=np.float32)
        msg = Float32MultiArray(layout=self._layout)
        msg.data = array.array("f", state.tobytes())
        self._publisher.publish(msg)
        self.states_published += 1


def main(args=None):
    sys.exit(run(PerceptionNode, args))


if __name__ == "__main__":
    main()
