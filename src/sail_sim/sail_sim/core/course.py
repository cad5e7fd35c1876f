"""The course: navigable area, alternating target areas, start poses; loaded from YAML and validated."""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from pathlib import Path
import sys
from typing import Any

import numpy as np

from sail_sim.core import kernels

MIN_START_CLEARANCE_M = 2.0


class CourseError(ValueError):
    """A course that cannot be sailed; the message names the problem."""


def _polygon(name: str, points: Any) -> np.ndarray:
    try:
        arr = np.array(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise CourseError(f"{name}: not a list of [x, y] points ({exc})") from None
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise CourseError(f"{name}: expected a list of [x, y] points, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise CourseError(f"{name}: coordinates must be finite")
    if len(arr) >= 2 and np.array_equal(arr[0], arr[-1]):
        arr = arr[:-1]  # an explicitly closed ring: the closing vertex is implicit here
    return arr


def _segments_intersect(a, b, c, d) -> bool:
    """Do the closed segments ab and cd share a point?"""

    def orient(p, q, r):
        ux, uy, vx, vy = q[0] - p[0], q[1] - p[1], r[0] - p[0], r[1] - p[1]
        v = ux * vy - uy * vx
        # Collinear within rounding (e.g. two shore edges on one line after a rotation) counts as collinear.
        if abs(v) <= 1e-9 * math.hypot(ux, uy) * math.hypot(vx, vy):
            return 0
        return 1 if v > 0 else -1

    def on_segment(p, q, r):
        return min(p[0], q[0]) <= r[0] <= max(p[0], q[0]) and min(p[1], q[1]) <= r[1] <= max(p[1], q[1])

    o1, o2, o3, o4 = orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b)
    if o1 != o2 and o3 != o4:
        return True
    return ((o1 == 0 and on_segment(a, b, c)) or (o2 == 0 and on_segment(a, b, d))
            or (o3 == 0 and on_segment(c, d, a)) or (o4 == 0 and on_segment(c, d, b)))


def _check_simple(name: str, poly: np.ndarray) -> None:
    k = len(poly)
    if k < 3:
        raise CourseError(f"{name}: a closed polygon needs at least 3 distinct vertices, got {k}")
    for i in range(k):
        if np.array_equal(poly[i], poly[(i + 1) % k]):
            raise CourseError(f"{name}: vertices {i} and {(i + 1) % k} coincide")
    area = 0.5 * float(np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1]))
    if abs(area) < 1e-9:
        raise CourseError(f"{name}: the polygon has no area")
    for i in range(k):
        for j in range(i + 1, k):
            if j == i + 1 or (i == 0 and j == k - 1):
                continue  # neighbours share a vertex
            if _segments_intersect(poly[i], poly[(i + 1) % k], poly[j], poly[(j + 1) % k]):
                raise CourseError(f"{name}: edges {i} and {j} intersect (the polygon must not cross itself)")


def _pack(polygons: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray]:
    offsets = np.zeros(len(polygons) + 1, dtype=np.int64)
    offsets[1:] = np.cumsum([len(p) for p in polygons])
    return np.ascontiguousarray(np.concatenate(polygons)), offsets


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Course:
    """Navigable area and targets in map metres (ENU), start poses (x m, y m, yaw rad).

    ``targets`` are sailed in order and cyclically: entering the current one makes the next one
    current; entering the last one completes a round. Boat b starts at ``starts[b % len(starts)]``.
    Polygons are implicitly closed and may be concave; orientation does not matter.
    """

    boundary: np.ndarray
    targets: tuple[np.ndarray, ...]
    starts: np.ndarray
    target_names: tuple[str, ...] = ("east", "west")
    _packed: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False)
    _polygons: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        boundary = _frozen(_polygon("boundary", self.boundary))
        targets = tuple(_frozen(_polygon(f"target {i}", t)) for i, t in enumerate(self.targets))
        starts = np.array(self.starts, dtype=np.float64)
        if starts.ndim != 2 or starts.shape[1] != 3 or len(starts) == 0:
            raise CourseError(f"starts: expected a list of [x, y, yaw] rows, got shape {starts.shape}")
        if len(self.target_names) != len(targets):
            raise CourseError(f"target_names: {len(self.target_names)} names for {len(targets)} targets")
        object.__setattr__(self, "boundary", boundary)
        object.__setattr__(self, "targets", targets)
        object.__setattr__(self, "starts", _frozen(starts))
        object.__setattr__(self, "target_names", tuple(str(n) for n in self.target_names))
        if len(targets) < 2:
            raise CourseError(f"targets: the course needs at least two target areas, got {len(targets)}")
        for name, polygons in (("_packed", targets), ("_polygons", (boundary, *targets))):
            verts, offsets = _pack(polygons)
            verts.setflags(write=False)
            offsets.setflags(write=False)
            object.__setattr__(self, name, (verts, offsets))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Course):
            return NotImplemented
        return (np.array_equal(self.boundary, other.boundary) and np.array_equal(self.starts, other.starts)
                and self.target_names == other.target_names and len(self.targets) == len(other.targets)
                and all(np.array_equal(a, b) for a, b in zip(self.targets, other.targets, strict=True)))

    __hash__ = None  # type: ignore[assignment]

    @property
    def packed_targets(self) -> tuple[np.ndarray, np.ndarray]:
        """All target vertices in one (N, 2) array and the (T + 1,) offsets of each target."""
        return self._packed

    @property
    def packed_polygons(self) -> tuple[np.ndarray, np.ndarray]:
        """The boundary and then every target in one (N, 2) array, and the (T + 2,) offsets of each."""
        return self._polygons

    def validate(self) -> Course:
        """Raise CourseError naming the first problem; return self when the course is sound."""
        _check_simple("boundary", self.boundary)
        for i, (name, target) in enumerate(zip(self.target_names, self.targets, strict=True)):
            label = f"target {i} ({name})"
            _check_simple(label, target)
            outside = ~self.inside_area(target)
            if outside.any():
                raise CourseError(f"{label}: vertex {int(np.argmax(outside))} lies outside the navigable area")
            k, n = len(target), len(self.boundary)
            for a in range(k):
                for b in range(n):
                    if _segments_intersect(target[a], target[(a + 1) % k], self.boundary[b],
                                           self.boundary[(b + 1) % n]):
                        raise CourseError(f"{label}: edge {a} crosses or touches boundary edge {b}")
        _check_starts(self)
        return self

    def inside_target(self, target_index, xy) -> np.ndarray:
        """Which points xy (N, 2) lie inside target ``target_index`` (an int or (N,) ints).

        This is the referee's own test: a boat has entered its current target exactly when
        ``inside_target(obs.target_index, obs.pose[:, :2])`` holds after a frame.
        """
        xy = np.ascontiguousarray(np.atleast_2d(xy), dtype=np.float64)
        index = np.broadcast_to(np.asarray(target_index, dtype=np.int64), (len(xy),))
        if ((index < 0) | (index >= len(self.targets))).any():
            raise IndexError(f"target index out of range 0..{len(self.targets) - 1}")
        out = np.empty(len(xy), dtype=np.bool_)
        verts, offsets = self._packed
        kernels.points_in_polygons(xy, np.ascontiguousarray(index), verts, offsets, out)
        return out

    def inside_area(self, xy) -> np.ndarray:
        """Which points xy (N, 2) lie inside the navigable area."""
        xy = np.ascontiguousarray(np.atleast_2d(xy), dtype=np.float64)
        out = np.empty(len(xy), dtype=np.bool_)
        offsets = np.array([0, len(self.boundary)], dtype=np.int64)
        kernels.points_in_polygons(xy, np.zeros(len(xy), dtype=np.int64), self.boundary, offsets, out)
        return out

    def distance_to_boundary(self, xy) -> np.ndarray:
        """Shortest distance (m) from each point xy (N, 2) to the boundary's outline."""
        xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        return np.array([kernels.distance_to_edges(x, y, self.boundary, 0, len(self.boundary)) for x, y in xy])

    def to_dict(self) -> dict:
        """The YAML form: lists of [x, y] in m, starts as [x m, y m, yaw deg]."""
        return {
            "boundary": self.boundary.tolist(),
            "targets": {name: t.tolist() for name, t in zip(self.target_names, self.targets, strict=True)},
            "starts": [[float(x), float(y), math.degrees(yaw)] for x, y, yaw in self.starts],
        }

    @classmethod
    def from_dict(cls, data: Any, source: str = "course") -> Course:
        """Build and validate a course from its YAML form (see ``to_dict``)."""
        if not isinstance(data, dict):
            raise CourseError(f"{source}: expected a mapping with boundary, targets, starts")
        missing = [k for k in ("boundary", "targets", "starts") if k not in data]
        if missing:
            raise CourseError(f"{source}: missing {', '.join(missing)}")
        unknown = set(data) - {"boundary", "targets", "starts"}
        if unknown:
            raise CourseError(f"{source}: unknown keys {sorted(unknown)}")
        targets = data["targets"]
        if not isinstance(targets, dict):
            raise CourseError(f"{source}: targets must map a name to a polygon, in sailing order")
        try:
            starts = np.array(data["starts"], dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise CourseError(f"{source}: starts must be [x, y, yaw_deg] rows ({exc})") from None
        if starts.ndim != 2 or starts.shape[1] != 3:
            raise CourseError(f"{source}: starts must be [x, y, yaw_deg] rows, got shape {starts.shape}")
        starts[:, 2] = np.deg2rad(starts[:, 2])
        course = cls(boundary=data["boundary"], targets=tuple(targets.values()), starts=starts,
                     target_names=tuple(targets.keys()))
        return course.validate()

    @classmethod
    def from_yaml(cls, path: str | Path) -> Course:
        """Load and validate a course file; CourseError names the file and the problem."""
        import yaml

        try:
            data = yaml.safe_load(Path(path).read_text())
        except (OSError, yaml.YAMLError) as exc:
            raise CourseError(f"{path}: cannot read the course ({exc})") from None
        try:
            return cls.from_dict(data, source=str(path))
        except CourseError as exc:
            msg = str(exc)
            raise CourseError(msg if msg.startswith(str(path)) else f"{path}: {msg}") from None


def _check_starts(course: Course) -> None:
    xy = course.starts[:, :2]
    if not np.isfinite(course.starts).all():
        raise CourseError("starts: poses must be finite")
    inside = course.inside_area(xy)
    clearance = course.distance_to_boundary(xy)
    for s in range(len(xy)):
        if not inside[s]:
            raise CourseError(f"start {s} at {tuple(xy[s])} lies outside the navigable area")
        if clearance[s] < MIN_START_CLEARANCE_M:
            raise CourseError(f"start {s} at {tuple(xy[s])} is {clearance[s]:.2f} m from the boundary "
                              f"(needs {MIN_START_CLEARANCE_M} m clear)")
        for i, name in enumerate(course.target_names):
            if course.inside_target(i, xy[s:s + 1])[0]:
                raise CourseError(f"start {s} at {tuple(xy[s])} lies inside target {i} ({name})")


def default_course() -> Course:
    """A course like the paper's Fig. 1: a wide area 200 m x 80 m (a shallow concave notch in the
    north shore), a 20 m x 30 m target near each end (east first, then west), and three starts
    in the middle, 25 m apart, heading across the wind (-67.5 deg, SSE, on starboard tack)."""
    boundary = [(-100.0, -40.0), (100.0, -40.0), (100.0, 40.0), (20.0, 40.0), (0.0, 30.0),
                (-20.0, 40.0), (-100.0, 40.0)]
    east = [(60.0, -15.0), (80.0, -15.0), (80.0, 15.0), (60.0, 15.0)]
    west = [(-80.0, -15.0), (-60.0, -15.0), (-60.0, 15.0), (-80.0, 15.0)]
    yaw = math.radians(-67.5)
    starts = [(0.0, 10.0, yaw), (-25.0, 10.0, yaw), (25.0, 10.0, yaw)]
    return Course(boundary=boundary, targets=(east, west), starts=starts, target_names=("east", "west"))


def shipped_course(name: str) -> Path:
    """The path of a course file shipped in sail_sim's ``config/`` (``name`` without ``.yaml``): the source
    tree's when run from it, else the installed ``share/sail_sim/config/``."""
    candidates = [Path(__file__).resolve().parents[2] / "config" / f"{name}.yaml",
                  Path(sys.prefix) / "share" / "sail_sim" / "config" / f"{name}.yaml"]
    for path in candidates:
        if path.is_file():
            return path
    raise CourseError(f"no shipped course {name!r} (looked in {', '.join(str(p.parent) for p in candidates)})")
