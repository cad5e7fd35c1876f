"""Seeded generated lakes: irregular courses of varied size, shape and heading to the wind.

``draw_lake(seed, attempt)`` draws one course from ``np.random.default_rng([seed, attempt])``: the same
(seed, attempt) gives the same lake everywhere, bit for bit. The shore is a star-shaped polygon about the
lake's centre: the radii of an ellipse of random aspect, wandered by a few smooth harmonics and by noise
per vertex, sometimes cut by a deep indent (a bay), rotated arbitrarily and scaled so that its diameter
(the longest distance between two vertices) is a uniform draw from the config's range (``diameter_m``). Two or three
square-ish targets lie anywhere well clear of the shore and far apart, so that the legs between them
meet the wind at any angle over many lakes (beats, reaches and runs); three starts lie clear of shore and
targets, heading outside the wind's dead zone. The wind and its dead zone are the WorldConfig's.
Coordinates are rounded to 0.1 m (COORDINATE_DECIMALS), start headings to whole tenths of a degree.

A shape on which the targets or starts do not fit is redrawn from the same generator, SHAPE_GROWTH larger (up
to the largest size): a lake too small for its targets grows until they fit, and the draw stays
deterministic. Whether the scripted teacher can sail a lake is sail_teleop's check (``sailable_lake``).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
import math

import numpy as np
import shapely

from sail_sim.core.config import WorldConfig
from sail_sim.core.course import Course, CourseError

COORDINATE_DECIMALS = 1  # lake coordinates are rounded to 0.1 m (readable YAML)
TARGET_NAMES = ("a", "b", "c", "d", "e", "f")
SHAPE_GROWTH = 0.02  # a shape that cannot hold the targets and starts is redrawn this much larger


class LakeError(ValueError):
    """No lake could be drawn with this config (its targets or starts never fit)."""


@dataclass(frozen=True)
class LakeConfig:
    """The generator's ranges; every draw is uniform within its range."""

    across_min_m: float = 120.0  # the lake's diameter: the longest distance between two shore vertices
    across_max_m: float = 400.0
    aspect_min: float = 0.45  # width / length of the ellipse the shore wanders about
    aspect_max: float = 1.0
    width_min_m: float = 75.0  # a small lake's aspect is raised so that it is at least about this wide
    vertices_min: int = 10
    vertices_max: int = 18
    irregularity: float = 0.15  # amplitude of the shore's smooth wander, a fraction of the ellipse's radius
    vertex_jitter: float = 0.05  # the standard deviation of each vertex's own radius noise, a fraction
    angle_jitter: float = 0.3  # a vertex's angle wanders by up to this fraction of the even angular step
    indent_probability: float = 0.5  # the chance of a deep indent (a bay of one or two vertices)
    indent_depth_min: float = 0.3  # the indent takes this fraction of the vertices' radii away, at least...
    indent_depth_max: float = 0.55  # ...and at most
    targets_min: int = 2
    targets_max: int = 3
    target_side_min_m: float = 20.0  # each side of a rectangular target
    target_side_max_m: float = 25.0
    target_spacing_m: float = 60.0  # between the centres of any two targets, at least
    target_clearance_m: float = 15.0  # between a target and the shore, at least
    n_starts: int = 3
    start_clearance_m: float = 15.0  # between a start and the shore, at least
    start_target_clearance_m: float = 10.0  # between a start and any target, at least
    start_spacing_m: float = 10.0  # between two starts, at least
    start_heading_margin_deg: float = 15.0  # a start heads at least dead zone + this off the wind
    placement_tries: int = 300  # positions tried for one target or start before the shape is redrawn
    shape_tries: int = 200  # shapes drawn before LakeError

    def __post_init__(self):
        problems = [f"{f.name} = {getattr(self, f.name)} must be finite and >= 0" for f in fields(self)
                    if not (math.isfinite(getattr(self, f.name)) and getattr(self, f.name) >= 0)]
        problems += [f"{name} must be > 0" for name in ("across_min_m", "aspect_min", "target_side_min_m",
                                                         "n_starts", "placement_tries", "shape_tries")
                     if not getattr(self, name) > 0]
        for low, high in (("across_min_m", "across_max_m"), ("aspect_min", "aspect_max"),
                          ("vertices_min", "vertices_max"), ("targets_min", "targets_max"),
                          ("target_side_min_m", "target_side_max_m"), ("indent_depth_min", "indent_depth_max")):
            if getattr(self, low) > getattr(self, high):
                problems.append(f"{low} = {getattr(self, low)} exceeds {high} = {getattr(self, high)}")
        if self.aspect_max > 1.0 or self.indent_depth_max >= 1.0 or self.indent_probability > 1.0:
            problems.append("aspect_max and indent_probability must be <= 1, indent_depth_max < 1")
        if self.vertices_min < 3 or self.targets_min < 2 or self.targets_max > len(TARGET_NAMES):
            problems.append(f"at least 3 vertices, 2 to {len(TARGET_NAMES)} targets")
        if problems:
            raise ValueError("invalid LakeConfig: " + "; ".join(problems))


def draw_lake(seed: int, attempt: int = 0, config: LakeConfig | None = None,
              world_config: WorldConfig | None = None) -> Course:
    """The lake of (seed, attempt): a validated Course, the same for the same arguments everywhere."""
    config = config or LakeConfig()
    world_config = world_config or WorldConfig()
    rng = np.random.default_rng([seed, attempt])
    across = rng.uniform(config.across_min_m, config.across_max_m)
    aspect = rng.uniform(min(config.aspect_max, max(config.aspect_min, config.width_min_m / across)),
                         config.aspect_max)
    count = int(rng.integers(config.targets_min, config.targets_max + 1))
    for _ in range(config.shape_tries):
        boundary = _shore(rng, config, across, aspect)
        course = _furnish(rng, boundary, count, config, world_config)
        try:
            if course is not None:
                return course.validate()
        except CourseError:
            pass
        across = min(config.across_max_m, across * (1.0 + SHAPE_GROWTH))
    raise LakeError(f"lake seed {seed} attempt {attempt}: no shape of {config.shape_tries} held its targets "
                    "and starts")


def diameter_m(polygon) -> float:
    """The longest distance between two vertices of ``polygon`` (K, 2): how far a lake is across."""
    xy = np.asarray(polygon, dtype=np.float64)
    return float(np.max(np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=2)))


def _rounded(values) -> np.ndarray:
    return np.round(np.asarray(values, dtype=np.float64), COORDINATE_DECIMALS)


def _shore(rng: np.random.Generator, config: LakeConfig, across: float, aspect: float) -> np.ndarray:
    """(K, 2) the shore: star-shaped about the origin, wandering about an ellipse of ``aspect``, rotated, its
    diameter scaled to ``across`` m."""
    n = int(rng.integers(config.vertices_min, config.vertices_max + 1))
    step = 2.0 * math.pi / n
    angles = np.arange(n) * step + rng.uniform(-config.angle_jitter, config.angle_jitter, n) * 0.5 * step
    radii = 1.0 / np.sqrt(np.cos(angles) ** 2 + (np.sin(angles) / aspect) ** 2)
    wander = np.zeros(n)
    for k in (2, 3, 4):
        wander += rng.uniform(-1.0, 1.0) / (k - 1) * np.cos(k * angles + rng.uniform(0.0, 2.0 * math.pi))
    radii *= np.clip(1.0 + config.irregularity * wander + config.vertex_jitter * rng.standard_normal(n), 0.3, None)
    if rng.random() < config.indent_probability:
        first = int(rng.integers(n))
        bay = [first, (first + 1) % n] if rng.random() < 0.5 else [first]
        radii[bay] *= 1.0 - rng.uniform(config.indent_depth_min, config.indent_depth_max)
    turn = rng.uniform(0.0, 2.0 * math.pi)
    xy = np.stack([radii * np.cos(angles + turn), radii * np.sin(angles + turn)], axis=1)
    xy *= across / diameter_m(xy)
    xy -= 0.5 * (xy.min(axis=0) + xy.max(axis=0))
    return _rounded(xy)


def _furnish(rng: np.random.Generator, boundary: np.ndarray, count: int, config: LakeConfig,
             world_config: WorldConfig) -> Course | None:
    """The course on this shore with its targets and starts, or None when they do not fit."""
    area = shapely.Polygon(boundary)
    shore = area.exterior
    shapely.prepare(area)
    targets = _targets(rng, area, shore, boundary, count, config)
    if targets is None:
        return None
    starts = _starts(rng, area, shore, boundary, targets, config)
    if starts is None:
        return None
    yaws = [_start_yaw(rng, config, world_config) for _ in starts]
    return Course(boundary=boundary, targets=tuple(targets), target_names=TARGET_NAMES[:len(targets)],
                  starts=[(x, y, yaw) for (x, y), yaw in zip(starts, yaws, strict=True)])


def _uniform_point(rng: np.random.Generator, boundary: np.ndarray) -> np.ndarray:
    lo, hi = boundary.min(axis=0), boundary.max(axis=0)
    return lo + (hi - lo) * rng.random(2)


def _targets(rng, area, shore, boundary, count: int, config: LakeConfig) -> list[np.ndarray] | None:
    """``count`` rectangles, each well clear of the shore and far from the others (sailing order = drawing order)."""
    centres, targets = [], []
    for _ in range(count):
        for _ in range(config.placement_tries):
            centre = _uniform_point(rng, boundary)
            sides = rng.uniform(config.target_side_min_m, config.target_side_max_m, 2)
            turn = rng.uniform(0.0, 0.5 * math.pi)
            if any(math.dist(centre, c) < config.target_spacing_m for c in centres):
                continue
            c, s = math.cos(turn), math.sin(turn)
            corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * 0.5 * sides
            target = _rounded(centre + corners @ np.array([[c, s], [-s, c]]))
            polygon = shapely.Polygon(target)
            if area.contains(polygon) and polygon.distance(shore) >= config.target_clearance_m:
                centres.append(centre)
                targets.append(target)
                break
        else:
            return None
    return targets


def _starts(rng, area, shore, boundary, targets, config: LakeConfig) -> list[np.ndarray] | None:
    """``n_starts`` points clear of the shore, of every target and of each other."""
    keep_off = [shapely.Polygon(t) for t in targets]
    starts = []
    for _ in range(config.n_starts):
        for _ in range(config.placement_tries):
            xy = _rounded(_uniform_point(rng, boundary))
            point = shapely.Point(xy)
            if (area.contains(point) and point.distance(shore) >= config.start_clearance_m
                    and all(point.distance(t) >= config.start_target_clearance_m for t in keep_off)
                    and all(math.dist(xy, p) >= config.start_spacing_m for p in starts)):
                starts.append(xy)
                break
        else:
            return None
    return starts


def _start_yaw(rng: np.random.Generator, config: LakeConfig, world_config: WorldConfig) -> float:
    """A heading (rad) at least dead zone + margin off the wind, on either tack, in whole tenths of a degree
    that survive the YAML form (degrees and back) exactly."""
    least = world_config.dead_zone_half_angle_deg + config.start_heading_margin_deg
    off_wind = rng.uniform(least, 180.0) * (1.0 if rng.random() < 0.5 else -1.0)
    tenths = round(10.0 * ((world_config.true_wind_from_deg + off_wind + 180.0) % 360.0 - 180.0))
    while True:
        deg = tenths / 10.0
        yaw = float(np.deg2rad(deg))
        if math.degrees(yaw) == deg and float(np.deg2rad(math.degrees(yaw))) == yaw:
            return yaw
        tenths += 1 if off_wind > 0 else -1  # further off the wind, never into the dead zone
