"""Generated lakes: the same (seed, attempt) gives the same course; every lake is a sound course of the config's
sizes, targets and starts clear of the shore, and over many lakes the legs meet the wind at every angle."""

import math

import numpy as np
import pytest
from sail_sim.core import (
    Course,
    LakeConfig,
    LakeError,
    WorldConfig,
    default_course,
    diameter_m,
    draw_lake,
    write_course_yaml,
)
import shapely

SEEDS = range(0, 120)  # lake seeds 1000-1019 are the evaluation's: never drawn here
CONFIG = LakeConfig()


@pytest.fixture(scope="module")
def lakes():
    return [draw_lake(seed) for seed in SEEDS]


def test_the_same_seed_and_attempt_give_the_same_lake_and_others_differ():
    assert draw_lake(7) == draw_lake(7, 0) == draw_lake(7, 0, LakeConfig(), WorldConfig())
    assert draw_lake(7).to_dict() == draw_lake(7).to_dict()
    assert draw_lake(7) != draw_lake(8)
    assert draw_lake(7) != draw_lake(7, 1)


def test_every_lake_is_a_sound_course_of_the_configured_size(lakes):
    counts = {2: 0, 3: 0}
    for course in lakes:
        assert course.validate() is course
        assert CONFIG.across_min_m - 0.15 <= diameter_m(course.boundary) <= CONFIG.across_max_m + 0.15
        assert CONFIG.vertices_min <= len(course.boundary) <= CONFIG.vertices_max
        counts[len(course.targets)] += 1
        assert course.target_names == ("a", "b", "c")[:len(course.targets)]
        assert len(course.starts) == CONFIG.n_starts
        for polygon in (course.boundary, *course.targets, course.starts[:, :2]):
            assert np.array_equal(np.round(polygon, 1), polygon)  # 0.1 m: readable YAML
    assert counts[2] > 30 and counts[3] > 30
    sizes = [diameter_m(course.boundary) for course in lakes]
    assert min(sizes) < 160.0 and max(sizes) > 360.0


def test_some_lakes_are_not_convex(lakes):
    areas = [shapely.Polygon(course.boundary) for course in lakes]
    concave = sum(area.convex_hull.area > 1.03 * area.area for area in areas)
    assert len(lakes) // 4 < concave < len(lakes)


def test_targets_are_square_ish_far_apart_and_well_clear_of_the_shore(lakes):
    for course in lakes:
        shore = shapely.Polygon(course.boundary).exterior
        centres = [target.mean(axis=0) for target in course.targets]
        for target in course.targets:
            sides = np.linalg.norm(target - np.roll(target, -1, axis=0), axis=1)
            assert len(target) == 4
            assert np.all((sides > CONFIG.target_side_min_m - 0.15) & (sides < CONFIG.target_side_max_m + 0.15))
            assert shapely.Polygon(target).distance(shore) >= CONFIG.target_clearance_m
        for i in range(len(centres)):
            for j in range(i):
                assert math.dist(centres[i], centres[j]) >= CONFIG.target_spacing_m - 0.1


def _off_wind_deg(yaw_rad, wind_from_deg):
    return abs((math.degrees(yaw_rad) - wind_from_deg + 180.0) % 360.0 - 180.0)


def test_starts_are_clear_of_shore_targets_and_each_other_and_head_off_the_wind(lakes):
    world = WorldConfig()
    least = world.dead_zone_half_angle_deg + CONFIG.start_heading_margin_deg
    for course in lakes:
        area = shapely.Polygon(course.boundary)
        for k, (x, y, yaw) in enumerate(course.starts):
            point = shapely.Point(x, y)
            assert area.contains(point) and point.distance(area.exterior) >= CONFIG.start_clearance_m
            assert all(point.distance(shapely.Polygon(t)) >= CONFIG.start_target_clearance_m for t in course.targets)
            assert all(math.dist((x, y), course.starts[j, :2]) >= CONFIG.start_spacing_m for j in range(k))
            assert _off_wind_deg(yaw, world.true_wind_from_deg) >= least - 0.05
        assert Course.from_dict(course.to_dict()) == course  # headings survive the YAML form exactly


def test_the_wind_and_dead_zone_are_the_world_configs():
    world = WorldConfig(true_wind_from_deg=200.0, dead_zone_half_angle_deg=60.0)
    for seed in range(20):
        for yaw in draw_lake(seed, 0, None, world).starts[:, 2]:
            assert _off_wind_deg(yaw, 200.0) >= 60.0 + CONFIG.start_heading_margin_deg - 0.05


def test_the_legs_beat_reach_and_run(lakes):
    """The angle of each leg (target centre to the next, cyclically) off the direction the wind blows from."""
    wind_from = WorldConfig().true_wind_from_deg
    angles = []
    for course in lakes:
        centres = [target.mean(axis=0) for target in course.targets]
        for a, b in zip(centres, centres[1:] + centres[:1]):  # noqa: B905 - the same length
            angles.append(_off_wind_deg(math.atan2(b[1] - a[1], b[0] - a[0]), wind_from))
    angles = np.array(angles)
    beats, reaches, runs = (angles < 45.0), (angles > 60.0) & (angles < 120.0), (angles > 150.0)
    assert beats.mean() > 0.1 and reaches.mean() > 0.2 and runs.mean() > 0.05


def test_a_course_file_written_reads_back_equal(tmp_path):
    for course in (default_course(), draw_lake(3), draw_lake(4, 2)):
        path = write_course_yaml(course, tmp_path / "sub" / "course.yaml", "first line\nsecond line")
        text = path.read_text()
        assert text.startswith("# first line\n# second line\nboundary:\n- [")
        assert Course.from_yaml(path) == course


def test_a_config_whose_targets_never_fit_raises_naming_the_seed():
    with pytest.raises(LakeError, match="lake seed 5 attempt 1: no shape of 3"):
        draw_lake(5, 1, LakeConfig(across_min_m=120.0, across_max_m=130.0, target_spacing_m=500.0, shape_tries=3))


@pytest.mark.parametrize("values, problem", [
    ({"across_min_m": 500.0}, "across_min_m = 500.0 exceeds across_max_m"),
    ({"aspect_max": 1.5}, "aspect_max"),
    ({"targets_min": 1}, "2 to 6 targets"),
    ({"irregularity": -0.1}, "irregularity = -0.1 must be finite and >= 0"),
    ({"n_starts": 0}, "n_starts must be > 0"),
])
def test_an_unsound_config_is_refused_naming_the_field(values, problem):
    with pytest.raises(ValueError, match=problem):
        LakeConfig(**values)
