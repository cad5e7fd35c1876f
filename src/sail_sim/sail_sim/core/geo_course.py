"""Courses charted in latitude/longitude: the datum and GeoJSON course files, converted to the local ENU map.

A course's ``datum`` is the geodetic point (WGS 84, height 0) that is the origin of its ``map`` frame:
x east, y north, in metres on the plane tangent there (pymap3d's ``geodetic2enu``). A real boat's
drivers convert their GNSS fixes with the same datum, so the boat and the course share one frame.

A GeoJSON course (RFC 7946: positions are ``[longitude, latitude]`` in degrees) is a FeatureCollection
whose ``properties.datum`` is ``{lat_deg, lon_deg}`` and whose features are, by ``properties.role``:
one ``area`` Polygon (the navigable area), ``target`` Polygons in sailing order (``properties.name``,
default ``target<i>``), and ``start`` Points (``properties.yaw_deg``: ENU, counter-clockwise from
east, as in the YAML form). Polygons have one ring: a hole (an island) is refused, since the course
has none. ``geojson_course_dict`` converts it to the YAML form, which ``Course.from_dict`` validates.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

MAX_DATUM_DISTANCE_M = 50_000.0  # farther than this from its datum a tangent plane is no chart any more
ROLES = ("area", "target", "start")


class GeoCourseError(ValueError):
    """A geographic course that cannot be converted; ``Course.from_dict`` reports it as a CourseError."""


def _degrees(value: Any, name: str, limit: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise GeoCourseError(f"{name} must be a finite number of degrees, got {value!r}")
    if abs(value) > limit:
        raise GeoCourseError(f"{name} = {value} lies outside -{limit}..{limit} deg")
    return float(value)


def parse_datum(data: Any, source: str = "datum") -> tuple[float, float]:
    """``{lat_deg, lon_deg}`` as (lat_deg, lon_deg), both checked; GeoCourseError names the problem."""
    if not isinstance(data, dict) or set(data) != {"lat_deg", "lon_deg"}:
        raise GeoCourseError(f"{source}: expected a mapping of exactly lat_deg and lon_deg, got {data!r}")
    return _degrees(data["lat_deg"], f"{source}.lat_deg", 90.0), _degrees(data["lon_deg"], f"{source}.lon_deg", 180.0)


def enu_of_geodetic(lat_deg, lon_deg, datum: tuple[float, float]) -> np.ndarray:
    """(N, 2) east, north in metres of points at height 0 on the plane tangent at ``datum`` (lat, lon deg)."""
    import pymap3d

    east, north, _ = pymap3d.geodetic2enu(np.asarray(lat_deg, dtype=np.float64), np.asarray(lon_deg, dtype=np.float64),
                                          0.0, datum[0], datum[1], 0.0)
    return np.stack([np.atleast_1d(east), np.atleast_1d(north)], axis=1)


def _positions(coords: Any, name: str) -> np.ndarray:
    """[[lon, lat(, height)], ...] as (N, 2) lat, lon, checked."""
    try:
        arr = np.array(coords, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise GeoCourseError(f"{name}: positions must be [longitude, latitude] numbers") from None
    if arr.ndim != 2 or arr.shape[1] not in (2, 3) or len(arr) == 0:
        raise GeoCourseError(f"{name}: positions must be [longitude, latitude] pairs, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise GeoCourseError(f"{name}: positions must be finite")
    if (np.abs(arr[:, 1]) > 90.0).any() or (np.abs(arr[:, 0]) > 180.0).any():
        raise GeoCourseError(f"{name}: a position lies outside latitude -90..90 or longitude -180..180 "
                             "(GeoJSON gives [longitude, latitude])")
    return arr[:, [1, 0]]


def _geometry(feature: dict, kind: str, name: str) -> Any:
    geometry = feature.get("geometry")
    if not isinstance(geometry, dict) or geometry.get("type") != kind:
        got = geometry.get("type") if isinstance(geometry, dict) else geometry
        raise GeoCourseError(f"{name}: expected a {kind} geometry, got {got!r}")
    return geometry.get("coordinates")


def _ring(feature: dict, name: str) -> np.ndarray:
    rings = _geometry(feature, "Polygon", name)
    if not isinstance(rings, list) or not rings:
        raise GeoCourseError(f"{name}: a Polygon needs its outer ring")
    if len(rings) > 1:
        raise GeoCourseError(f"{name}: has {len(rings) - 1} hole(s); a course's polygons have none")
    return _positions(rings[0], name)


def _features(data: dict, source: str) -> dict[str, list[tuple[dict, dict]]]:
    """The features by role, each with its properties, in file order."""
    features = data.get("features")
    if not isinstance(features, list):
        raise GeoCourseError(f"{source}: a FeatureCollection needs a list of features")
    by_role: dict[str, list[tuple[dict, dict]]] = {role: [] for role in ROLES}
    for i, feature in enumerate(features):
        props = feature.get("properties") if isinstance(feature, dict) else None
        role = props.get("role") if isinstance(props, dict) else None
        if role not in ROLES:
            raise GeoCourseError(f"{source}: feature {i} needs properties.role, one of {list(ROLES)}, got {role!r}")
        by_role[role].append((feature, props))
    if len(by_role["area"]) != 1:
        raise GeoCourseError(f"{source}: expected exactly one area feature, got {len(by_role['area'])}")
    return by_role


def _starts(features: list[tuple[dict, dict]], datum: tuple[float, float], source: str) -> list[list[float]]:
    if not features:
        raise GeoCourseError(f"{source}: a course needs at least one start Point")
    starts = []
    for i, (feature, props) in enumerate(features):
        name = f"{source}: start {i}"
        lat_lon = _positions([_geometry(feature, "Point", name)], name)
        yaw = props.get("yaw_deg", 0.0)
        if isinstance(yaw, bool) or not isinstance(yaw, (int, float)) or not math.isfinite(yaw):
            raise GeoCourseError(f"{name}: yaw_deg must be a finite number, got {yaw!r}")
        x, y = enu_of_geodetic(lat_lon[:, 0], lat_lon[:, 1], datum)[0]
        starts.append([float(x), float(y), float(yaw)])
    return starts


def geojson_course_dict(data: dict, source: str = "course") -> dict:
    """The YAML form (map metres, with the datum) of a GeoJSON course; GeoCourseError names the problem."""
    props = data.get("properties")
    if not isinstance(props, dict) or "datum" not in props:
        raise GeoCourseError(f"{source}: a GeoJSON course needs properties.datum {{lat_deg, lon_deg}}")
    datum = parse_datum(props["datum"], f"{source}: properties.datum")
    by_role = _features(data, source)
    area = _ring(by_role["area"][0][0], f"{source}: area")
    targets: dict[str, np.ndarray] = {}
    for i, (feature, target_props) in enumerate(by_role["target"]):
        name = target_props.get("name", f"target{i}")
        if not isinstance(name, str) or not name or name in targets:
            raise GeoCourseError(f"{source}: target {i} needs a name of its own, got {name!r}")
        targets[name] = _ring(feature, f"{source}: target {i} ({name})")
    course = {
        "boundary": enu_of_geodetic(area[:, 0], area[:, 1], datum),
        "targets": {name: enu_of_geodetic(t[:, 0], t[:, 1], datum) for name, t in targets.items()},
        "starts": _starts(by_role["start"], datum, source),
        "datum": {"lat_deg": datum[0], "lon_deg": datum[1]},
    }
    for label, xy in (("area", course["boundary"]), *course["targets"].items()):
        far = float(np.hypot(xy[:, 0], xy[:, 1]).max())
        if far > MAX_DATUM_DISTANCE_M:
            raise GeoCourseError(f"{source}: {label} reaches {far:.0f} m from the datum (at most "
                                 f"{MAX_DATUM_DISTANCE_M:.0f} m: the map is a plane tangent at the datum)")
    course["boundary"] = course["boundary"].tolist()
    course["targets"] = {name: xy.tolist() for name, xy in course["targets"].items()}
    return course
