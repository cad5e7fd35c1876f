"""The course: navigable area, alternating target areas, start poses; loaded from YAML and validated.

A course file is read only when it is a regular file of at most ``MAX_COURSE_FILE_BYTES``, decoded as
UTF-8 and parsed by a safe YAML loader that refuses a document whose aliases repeat more than
``MAX_YAML_ALIAS_NODES`` nodes (a few hundred bytes of nested aliases can stand for billions of them).
Polygons are checked with GEOS (shapely): exact predicates, O(k log k) in the number of vertices.
A file named ``*.geojson`` or ``*.json`` is read as JSON: a course charted in latitude/longitude
(``sail_sim.core.geo_course``), converted to map metres about its datum and validated the same way.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import json
import math
import os
from pathlib import Path
import stat
import sys
from typing import Any

import numpy as np
import shapely

from sail_sim.core import kernels
from sail_sim.core.geo_course import GeoCourseError, geojson_course_dict, parse_datum

MIN_START_CLEARANCE_M = 2.0
MAX_COURSE_FILE_BYTES = 1 << 20  # a course of thousands of vertices is a few hundred kB
MAX_YAML_ALIAS_NODES = 10_000  # nodes that the aliases of one course file may repeat in all
JSON_SUFFIXES = (".geojson", ".json")  # course files read as JSON (a GeoJSON chart); any other is YAML
_QUERY_CHUNK = 256  # edges queried against the index at a time when naming the edges that touch


class CourseError(ValueError):
    """A course that cannot be sailed; the message names the problem."""


def _polygon(name: str, points: Any) -> np.ndarray:
    try:
        arr = np.array(points, dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as exc:
        raise CourseError(f"{name}: not a list of [x, y] points ({exc})") from None
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise CourseError(f"{name}: expected a list of [x, y] points, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise CourseError(f"{name}: coordinates must be finite")
    if len(arr) >= 2 and np.array_equal(arr[0], arr[-1]):
        arr = arr[:-1]  # an explicitly closed ring: the closing vertex is implicit here
    return arr


def _edges(poly: np.ndarray) -> np.ndarray:
    """The polygon's edges as shapely segments, edge i from vertex i to vertex i + 1 (cyclically)."""
    return shapely.linestrings(np.stack([poly, np.roll(poly, -1, axis=0)], axis=1))


def _first_touching_edges(a: np.ndarray, b: np.ndarray | None = None) -> tuple[int, int] | None:
    """The first pair (i, j) in loop order of an edge i of ``a`` sharing a point with an edge j of ``b``; with
    ``b`` None, of two edges of ``a`` that are not neighbours (j > i). An index (STRtree) finds the candidates,
    a chunk of ``a``'s edges at a time, so even a polygon crossing itself everywhere costs little memory."""
    a_edges = _edges(a)
    b_edges = a_edges if b is None else _edges(b)
    tree = shapely.STRtree(b_edges)
    k = len(a_edges)
    for start in range(0, k, _QUERY_CHUNK):
        i, j = tree.query(a_edges[start:start + _QUERY_CHUNK], predicate="intersects")
        i = i + start
        if b is None:
            keep = (j > i + 1) & ~((i == 0) & (j == k - 1))
            i, j = i[keep], j[keep]
        if len(i):
            first = np.lexsort((j, i))[0]
            return int(i[first]), int(j[first])
    return None


def _check_simple(name: str, poly: np.ndarray) -> None:
    """Refuse a polygon that is degenerate or crosses or touches itself; GEOS's simplicity test (exact
    predicates, O(k log k)) decides, the edges are named only for a refused polygon."""
    k = len(poly)
    if k < 3:
        raise CourseError(f"{name}: a closed polygon needs at least 3 distinct vertices, got {k}")
    same = np.flatnonzero(np.all(poly == np.roll(poly, -1, axis=0), axis=1))
    if len(same):
        i = int(same[0])
        raise CourseError(f"{name}: vertices {i} and {(i + 1) % k} coincide")
    area = 0.5 * float(np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1]))
    if abs(area) < 1e-9:
        raise CourseError(f"{name}: the polygon has no area")
    if shapely.is_simple(shapely.linearrings(poly)):
        return
    pair = _first_touching_edges(poly)  # a polygon folding back on itself also touches a non-neighbour edge
    edges = f"edges {pair[0]} and {pair[1]}" if pair is not None else "two edges"
    raise CourseError(f"{name}: {edges} intersect (the polygon must not cross itself)")


def _check_inside(label: str, target: np.ndarray, boundary: np.ndarray) -> None:
    """Refuse a target with a vertex outside the navigable area or an edge crossing or touching its outline."""
    area = shapely.polygons(boundary)
    shapely.prepare(area)
    outside = ~shapely.contains_xy(area, target[:, 0], target[:, 1])
    if outside.any():
        raise CourseError(f"{label}: vertex {int(np.argmax(outside))} lies outside the navigable area")
    if shapely.intersects(shapely.linearrings(target), shapely.linearrings(boundary)):
        a, b = _first_touching_edges(target, boundary)
        raise CourseError(f"{label}: edge {a} crosses or touches boundary edge {b}")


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
    Polygons are implicitly closed and may be concave; orientation does not matter. ``datum``
    (lat_deg, lon_deg), when given, is the geodetic origin of the map frame (``geo_course``).
    """

    boundary: np.ndarray
    targets: tuple[np.ndarray, ...]
    starts: np.ndarray
    target_names: tuple[str, ...] = ("east", "west")
    datum: tuple[float, float] | None = None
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
        if self.datum is not None:
            try:
                datum = parse_datum({"lat_deg": self.datum[0], "lon_deg": self.datum[1]})
            except (GeoCourseError, TypeError, IndexError, KeyError) as exc:
                raise CourseError(f"datum: expected (lat_deg, lon_deg) ({exc})") from None
            object.__setattr__(self, "datum", datum)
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
                and self.target_names == other.target_names and self.datum == other.datum
                and len(self.targets) == len(other.targets)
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
            _check_inside(label, target, self.boundary)
        _check_starts(self)
        return self

    def start_poses(self, n_boats: int) -> np.ndarray:
        """(n_boats, 3) read-only: boat b's start pose, ``starts[b % len(starts)]``."""
        return _frozen(self.starts[np.arange(n_boats) % len(self.starts)])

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
        """The YAML form: lists of [x, y] in m, starts as [x m, y m, yaw deg], and the datum if there is one."""
        data = {
            "boundary": self.boundary.tolist(),
            "targets": {name: t.tolist() for name, t in zip(self.target_names, self.targets, strict=True)},
            "starts": [[float(x), float(y), math.degrees(yaw)] for x, y, yaw in self.starts],
        }
        if self.datum is not None:
            data["datum"] = {"lat_deg": self.datum[0], "lon_deg": self.datum[1]}
        return data

    @classmethod
    def from_dict(cls, data: Any, source: str = "course") -> Course:
        """Build and validate a course from its YAML form (see ``to_dict``) or a GeoJSON FeatureCollection."""
        data, datum = _yaml_form(data, source)
        targets = data["targets"]
        if not isinstance(targets, dict):
            raise CourseError(f"{source}: targets must map a name to a polygon, in sailing order")
        try:
            starts = np.array(data["starts"], dtype=np.float64)
        except (TypeError, ValueError, OverflowError) as exc:
            raise CourseError(f"{source}: starts must be [x, y, yaw_deg] rows ({exc})") from None
        if starts.ndim != 2 or starts.shape[1] != 3:
            raise CourseError(f"{source}: starts must be [x, y, yaw_deg] rows, got shape {starts.shape}")
        starts[:, 2] = np.deg2rad(starts[:, 2])
        course = cls(boundary=data["boundary"], targets=tuple(targets.values()), starts=starts,
                     target_names=tuple(targets.keys()), datum=datum)
        return course.validate()

    @classmethod
    def from_yaml(cls, path: str | Path) -> Course:
        """Load and validate a course file (YAML, or JSON when named ``*.geojson``/``*.json``); CourseError names
        the file and the problem."""
        import yaml

        text = _read_course_text(path)
        try:
            data = _read_json(text) if Path(path).suffix.lower() in JSON_SUFFIXES else \
                yaml.load(text, Loader=_course_loader())
        except yaml.YAMLError as exc:
            raise CourseError(f"{path}: cannot read the course ({exc})") from None
        except RecursionError:
            raise CourseError(f"{path}: cannot read the course (nested too deeply)") from None
        except CourseError as exc:
            raise CourseError(f"{path}: {exc}") from None
        try:
            return cls.from_dict(data, source=str(path))
        except CourseError as exc:
            msg = str(exc)
            raise CourseError(msg if msg.startswith(str(path)) else f"{path}: {msg}") from None


def write_course_yaml(course: Course, path: str | Path, comment: str = "") -> Path:
    """Write ``course.to_dict()`` as a course file ``Course.from_yaml`` reads back equal, points as ``[x, y]``
    rows, after ``comment``'s lines as YAML comments; return the path."""
    import yaml

    head = "".join(f"# {line}".rstrip() + "\n" for line in comment.splitlines())
    text = yaml.safe_dump(course.to_dict(), sort_keys=False, default_flow_style=None, width=120)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(head + text)
    return path


def _yaml_form(data: Any, source: str) -> tuple[dict, tuple[float, float] | None]:
    """The YAML form of a course's data (a GeoJSON chart converted) with its keys checked, and its datum."""
    try:
        if isinstance(data, dict) and data.get("type") == "FeatureCollection":
            data = geojson_course_dict(data, source)
        if not isinstance(data, dict):
            raise CourseError(f"{source}: expected a mapping with boundary, targets, starts")
        missing = [k for k in ("boundary", "targets", "starts") if k not in data]
        if missing:
            raise CourseError(f"{source}: missing {', '.join(missing)}")
        unknown = set(data) - {"boundary", "targets", "starts", "datum"}
        if unknown:
            raise CourseError(f"{source}: unknown keys {sorted(unknown)}")
        return data, (parse_datum(data["datum"], f"{source}: datum") if "datum" in data else None)
    except GeoCourseError as exc:
        raise CourseError(str(exc)) from None


def _read_course_text(path: str | Path) -> str:
    """The text of a course file: a regular file (not a device, pipe or folder) of at most
    MAX_COURSE_FILE_BYTES, in UTF-8; else CourseError naming the file."""
    try:  # O_NONBLOCK: opening a named pipe must not wait for a writer
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError as exc:
        raise CourseError(f"{path}: cannot read the course ({exc.strerror})") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise CourseError(f"{path}: cannot read the course (not a regular file)")
    with os.fdopen(fd, "rb") as f:
        try:
            data = f.read(MAX_COURSE_FILE_BYTES + 1)
        except OSError as exc:
            raise CourseError(f"{path}: cannot read the course ({exc.strerror})") from None
    if len(data) > MAX_COURSE_FILE_BYTES:
        raise CourseError(f"{path}: larger than {MAX_COURSE_FILE_BYTES} bytes, the most a course file may be")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise CourseError(f"{path}: not UTF-8 text (byte {exc.start} cannot be decoded)") from None


def _read_json(text: str) -> Any:
    try:
        return json.loads(text)
    except ValueError as exc:
        raise CourseError(f"cannot read the course ({exc})") from None


def _expanded_size(node, sizes: dict[int, int]) -> int:
    """The number of nodes ``node`` stands for with every alias in it expanded (``sizes`` memoises by node)."""
    stack = [(node, False)]
    while stack:
        current, children_done = stack.pop()
        if id(current) in sizes:
            continue
        value = current.value
        children = [] if isinstance(value, str) else \
            [n for pair in value for n in (pair if isinstance(pair, tuple) else (pair,))]
        if children_done or not children:
            sizes[id(current)] = 1 + sum(sizes[id(c)] for c in children)
        else:
            stack.append((current, True))
            stack.extend((c, False) for c in children if id(c) not in sizes)
    return sizes[id(node)]


def _course_loader():
    """yaml.SafeLoader counting the nodes aliases repeat: a document repeating more than
    MAX_YAML_ALIAS_NODES, or an alias inside the node it names, is refused with CourseError."""
    import yaml

    class CourseLoader(yaml.SafeLoader):
        def __init__(self, stream):
            super().__init__(stream)
            self._sizes: dict[int, int] = {}
            self._repeated = 0
            self._open: set[str] = set()

        def compose_node(self, parent, index):
            event = self.peek_event()
            if isinstance(event, yaml.AliasEvent):
                if event.anchor in self._open:
                    raise CourseError(f"the alias *{event.anchor} lies inside the node it names")
                node = self.anchors.get(event.anchor)
                if node is not None:
                    self._repeated += _expanded_size(node, self._sizes)
                    if self._repeated > MAX_YAML_ALIAS_NODES:
                        raise CourseError(f"its aliases repeat more than {MAX_YAML_ALIAS_NODES} nodes")
                return super().compose_node(parent, index)
            anchor = getattr(event, "anchor", None)
            if anchor is not None:
                self._open.add(anchor)
            try:
                return super().compose_node(parent, index)
            finally:
                self._open.discard(anchor)

    return CourseLoader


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
    """The path of a course file shipped in sail_sim's ``config/`` (``name`` without ``.yaml`` or ``.geojson``):
    the source tree's when run from it, else the installed ``share/sail_sim/config/``."""
    folders = [Path(__file__).resolve().parents[2] / "config", Path(sys.prefix) / "share" / "sail_sim" / "config"]
    candidates = [folder / f"{name}{suffix}" for folder in folders for suffix in (".yaml", ".geojson")]
    for path in candidates:
        if path.is_file():
            return path
    raise CourseError(f"no shipped course {name!r} (looked in {', '.join(str(f) for f in folders)})")
