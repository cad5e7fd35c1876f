"""Range sensors: exact ray-polygon distances, by hand and against the NumPy reference."""

import math

from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from sail_sim.core import Course, World, WorldConfig, default_course
from sail_sim.core.reference import reference_ranges, reference_scans

RECT = [(0.0, 0.0), (100.0, 0.0), (100.0, 50.0), (0.0, 50.0)]
TARGET = [(60.0, 10.0), (80.0, 10.0), (80.0, 30.0), (60.0, 30.0)]
OTHER = [(5.0, 5.0), (15.0, 5.0), (15.0, 15.0), (5.0, 15.0)]


def rect_world(x, y, yaw):
    world = World(course=Course(boundary=RECT, targets=(TARGET, OTHER), starts=[(50.0, 25.0, 0.0)]), boat_names=["b"])
    world.place_boat(0, x, y, yaw)
    return world.observe()


def test_hand_computed_ranges_in_a_rectangle_heading_east():
    obs = rect_world(30.0, 20.0, 0.0)
    b = obs.boundary_ranges[0]
    assert b[0] == pytest.approx(70.0, abs=1e-12)  # bow: east wall
    assert b[90] == pytest.approx(30.0, abs=1e-12)  # port: north wall
    assert b[180] == pytest.approx(30.0, abs=1e-12)  # stern: west wall
    assert b[270] == pytest.approx(20.0, abs=1e-12)  # starboard: south wall
    assert b[45] == pytest.approx(30.0 * math.sqrt(2.0), abs=1e-9)  # towards the north wall at 45 deg
    t = obs.target_ranges[0]
    assert t[0] == pytest.approx(30.0, abs=1e-12)  # the target's west edge, dead ahead
    assert np.isinf(t[90]) and np.isinf(t[180]) and np.isinf(t[270])
    assert t[18] == pytest.approx(30.0 / math.cos(math.radians(18.0)), abs=1e-9)
    # The target (x 60..80, y 10..30) spans atan(10/30) = 18.43 deg either side: rays 0..18 and 342..359 hit.
    hits = np.flatnonzero(np.isfinite(t))
    assert hits.tolist() == list(range(0, 19)) + list(range(342, 360))
    assert np.isfinite(b).all()


def test_hand_computed_ranges_heading_north_are_rotated():
    obs = rect_world(30.0, 20.0, math.pi / 2)
    b = obs.boundary_ranges[0]
    assert [b[0], b[90], b[180], b[270]] == pytest.approx([30.0, 30.0, 20.0, 70.0], abs=1e-12)
    t = obs.target_ranges[0]
    assert t[270] == pytest.approx(30.0, abs=1e-12) and np.isinf(t[0]) and np.isinf(t[90])


def test_inside_the_target_the_range_is_zero():
    obs = rect_world(70.0, 20.0, 0.3)
    assert (obs.target_ranges[0] == 0.0).all()


def test_rays_through_vertices_still_hit():
    # From the centre of a square, rays at 45, 135, 225, 315 deg pass exactly through corners.
    world = World(course=Course(boundary=[(-10.0, -10.0), (10.0, -10.0), (10.0, 10.0), (-10.0, 10.0)],
                                targets=([(-1, -1), (1, -1), (1, 1), (-1, 1)], [(-1, 4), (1, 4), (1, 6), (-1, 6)]),
                                starts=[(0.0, -5.0, 0.0)]), boat_names=["b"])
    world.place_boat(0, 0.0, 0.0, 0.0)
    b = world.observe().boundary_ranges[0]
    assert np.isfinite(b).all()
    for j in (45, 135, 225, 315):
        assert b[j] == pytest.approx(10.0 * math.sqrt(2.0), rel=1e-9)


def test_kernel_matches_the_numpy_reference_on_the_concave_default_course():
    course = default_course()
    world = World(course=course, boat_names=[f"b{i}" for i in range(8)])
    rng = np.random.default_rng(7)
    checked = 0
    while checked < 400:
        xy = rng.uniform([-100.0, -40.0], [100.0, 40.0], size=(8, 2))
        if not course.inside_area(xy).all():
            continue
        yaw = rng.uniform(-math.pi, math.pi, 8)
        for b in range(8):
            world.place_boat(b, float(xy[b, 0]), float(xy[b, 1]), float(yaw[b]))
        obs = world.observe()
        for b in range(8):
            x, y, psi = obs.pose[b]
            ref_boundary = reference_ranges(x, y, psi, course.boundary)
            ref_target = reference_ranges(x, y, psi, course.targets[obs.target_index[b]])
            np.testing.assert_allclose(obs.boundary_ranges[b], ref_boundary, rtol=1e-9, atol=1e-9)
            if course.inside_target(obs.target_index[b], obs.pose[b:b + 1, :2])[0]:
                assert (obs.target_ranges[b] == 0.0).all()
            else:
                np.testing.assert_array_equal(np.isinf(obs.target_ranges[b]), np.isinf(ref_target))
                np.testing.assert_allclose(obs.target_ranges[b], ref_target, rtol=1e-9, atol=1e-9)
        checked += 8


@pytest.mark.parametrize("n_rays", [4, 8, 36, 72, 720])
def test_other_ray_counts_match_the_reference(n_rays):
    course = default_course()
    world = World(WorldConfig(n_rays=n_rays), course, boat_names=[f"b{i}" for i in range(4)])
    rng = np.random.default_rng(n_rays)
    checked = 0
    while checked < 40:
        xy = rng.uniform([-100.0, -40.0], [100.0, 40.0], size=(4, 2))
        if not course.inside_area(xy).all():
            continue
        for b in range(4):
            world.place_boat(b, float(xy[b, 0]), float(xy[b, 1]), float(rng.uniform(-math.pi, math.pi)))
        obs = world.observe()
        assert obs.target_ranges.shape == obs.boundary_ranges.shape == (4, n_rays)
        inside = course.inside_target(obs.target_index, obs.pose[:, :2])
        ref_target, ref_boundary = reference_scans(obs.pose, course.boundary, list(course.targets), obs.target_index,
                                                   inside, n_rays)
        np.testing.assert_allclose(obs.boundary_ranges, ref_boundary, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(obs.target_ranges, ref_target, rtol=1e-9, atol=1e-9)
        checked += 4


def test_ray_j_of_a_coarse_scan_points_at_j_quarter_turns():
    world = World(WorldConfig(n_rays=4), Course(boundary=RECT, targets=(TARGET, OTHER), starts=[(50.0, 25.0, 0.0)]),
                  boat_names=["b"])
    world.place_boat(0, 30.0, 20.0, 0.0)
    assert world.observe().boundary_ranges[0] == pytest.approx([70.0, 30.0, 30.0, 20.0], abs=1e-12)


@pytest.mark.parametrize("n_rays", [0, 2, 6, 90, 361, 360.0, True])
def test_ray_counts_that_are_not_a_multiple_of_4_are_refused(n_rays):
    with pytest.raises(ValueError, match="n_rays must be a multiple of 4"):
        WorldConfig(n_rays=n_rays)


def test_the_scan_follows_the_current_target():
    world = World()
    yaw = math.radians(-20.0)  # close-hauled, clear of the dead zone
    world.place_boat(0, 50.0, 0.0, yaw, velocity_body_mps=(8.0, 0.0))
    before = world.observe().target_ranges[0, 0]
    assert before == pytest.approx(10.0 / math.cos(yaw), rel=1e-12)  # east target's west edge at x = 60
    for _ in range(200):
        if world.step(np.zeros(3)).target_reached[0]:
            break
    obs = world.observe()
    assert obs.target_index[0] == 1
    x, y, yaw = obs.pose[0]
    np.testing.assert_allclose(obs.target_ranges[0], reference_ranges(x, y, yaw, world.course.targets[1]),
                               rtol=1e-9)


def test_apparent_wind_is_true_wind_minus_boat_velocity_in_the_body_frame():
    world = World()
    world.place_boat(0, 0.0, 0.0, 0.7, velocity_body_mps=(3.0, -0.5))
    obs = world.observe()
    c, s = math.cos(0.7), math.sin(0.7)
    boat_map = np.array([c * 3.0 + s * 0.5, s * 3.0 - c * 0.5])
    rel = obs.true_wind_map - boat_map
    expected = np.array([c * rel[0] + s * rel[1], -s * rel[0] + c * rel[1]])
    np.testing.assert_allclose(obs.apparent_wind_body[0], expected, atol=1e-12)


def _star_polygon(radii, phase):
    """A simple (star-shaped about the origin, usually concave) polygon from radii at even angles."""
    angles = phase + np.linspace(0.0, 2 * math.pi, len(radii), endpoint=False)
    return np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1)


@settings(max_examples=60, deadline=None)
@given(radii=st.lists(st.floats(5.0, 60.0), min_size=3, max_size=14), phase=st.floats(0.0, 1.0),
       frac=st.floats(0.0, 0.9), bearing=st.floats(-math.pi, math.pi), yaw=st.floats(-math.pi, math.pi))
# Ray 0 from the centre runs exactly through vertex 0, where rounding can lose a hit on either edge.
@example(radii=[23.463173558429098, 18.0, 5.0], phase=0.0, frac=0.0, bearing=0.0, yaw=0.0)
def test_kernel_matches_the_reference_on_random_concave_polygons(radii, phase, frac, bearing, yaw):
    from sail_sim.core import kernels

    poly = np.ascontiguousarray(_star_polygon(np.array(radii), phase))
    # A point inside: along a bearing from the centre, a fraction of the way to the outline.
    to_outline = reference_ranges(0.0, 0.0, bearing, poly)[0]
    x, y = frac * to_outline * math.cos(bearing), frac * to_outline * math.sin(bearing)
    assume(kernels.distance_to_edges(x, y, poly, 0, len(poly)) > 1e-3)
    out = np.empty(360)
    kernels.cast_polygon(x, y, yaw, poly, out, kernels.ray_directions(360), np.empty(len(poly)))
    ref = reference_ranges(x, y, yaw, poly)
    assert np.isfinite(out).all()  # from inside, every ray meets the outline
    np.testing.assert_allclose(out, ref, rtol=1e-7, atol=1e-7)
    # From outside (beyond the farthest vertex), rays miss or hit exactly as the reference says.
    far = 1.5 * float(np.max(radii))
    ox, oy = far * math.cos(bearing), far * math.sin(bearing)
    kernels.cast_polygon(ox, oy, yaw, poly, out, kernels.ray_directions(360), np.empty(len(poly)))
    ref = reference_ranges(ox, oy, yaw, poly)
    grazing = np.isinf(out) != np.isinf(ref)
    assert grazing.sum() <= 2  # only rays that graze a vertex may differ in hit/miss
    both = np.isfinite(out) & np.isfinite(ref)
    np.testing.assert_allclose(out[both], ref[both], rtol=1e-6, atol=1e-6)
