"""Analytic cases of the nearness Fourier state, against independent references."""

import math

import numpy as np
import pytest
from sail_perception.core import NearnessFourier, PerceptionConfig, scan_fault

R = 360
THETA = 2.0 * np.pi * np.arange(R) / R  # ray angles, CCW from the bow


def direct_coefficients(nearness: np.ndarray, n: int) -> np.ndarray:
    """The textbook sums a0 = mean, a_k, b_k = (2/R) sum l cos / sin, one row per signal."""
    rows = [nearness.mean(axis=-1)]
    for k in range(1, n + 1):
        rows.append(2.0 / R * (nearness * np.cos(k * THETA)).sum(axis=-1))
        rows.append(2.0 / R * (nearness * np.sin(k * THETA)).sum(axis=-1))
    return np.stack(rows, axis=-1)


def fft_coefficients(nearness: np.ndarray, n: int) -> np.ndarray:
    """The same from numpy's FFT: a_k = 2 Re F_k / R, b_k = -2 Im F_k / R."""
    spectrum = np.fft.rfft(nearness, axis=-1)[..., : n + 1]
    out = np.empty(nearness.shape[:-1] + (2 * n + 1,))
    out[..., 0] = spectrum[..., 0].real / R
    out[..., 1::2] = 2.0 * spectrum[..., 1:].real / R
    out[..., 2::2] = -2.0 * spectrum[..., 1:].imag / R
    return out


def random_scans(rng, n_boats, miss_fraction=0.5):
    ranges = rng.uniform(0.0, 150.0, (n_boats, R))
    ranges[rng.random((n_boats, R)) < miss_fraction] = np.inf
    return ranges


@pytest.fixture(scope="module")
def nf():
    return NearnessFourier()


def test_default_layout_is_the_papers_72_values(nf):
    assert nf.state_size == 72
    assert nf.layout == [("target_coefficients", 35), ("boundary_coefficients", 35), ("apparent_wind", 2)]
    expected = np.concatenate([[0.5], np.full(34, 2.0), [0.5], np.full(34, 2.0), [0.5, 0.5]])
    np.testing.assert_array_equal(nf.weights, expected)


def test_nearness_is_exp_minus_d_over_lambda_and_zero_for_misses(nf):
    d = np.array([0.0, 1.0, 25.0, 300.0, np.inf, 700 * 25.0 + 1.0])
    expected = np.exp(-d / 25.0)
    expected[-2:] = 0.0
    got = nf.nearness(d)
    np.testing.assert_allclose(got, expected, rtol=1e-15, atol=0)
    assert got[4] == 0.0 and got[5] == 0.0


def test_matches_direct_sums_and_fft(nf):
    rng = np.random.default_rng(1)
    target, boundary = random_scans(rng, 4), random_scans(rng, 4, 0.0)
    wind = rng.normal(size=(4, 2))
    raw = nf.state(target, boundary, wind, weighted=False)
    for block, ranges in ((slice(0, 35), target), (slice(35, 70), boundary)):
        l = nf.nearness(ranges)
        np.testing.assert_allclose(raw[:, block], direct_coefficients(l, 17), rtol=0, atol=1e-15)
        np.testing.assert_allclose(raw[:, block], fft_coefficients(l, 17), rtol=0, atol=1e-15)
        np.testing.assert_allclose(nf.coefficients(ranges, 17), raw[:, block], rtol=0, atol=1e-16)
    np.testing.assert_array_equal(raw[:, 70:], wind)


def test_weights_are_a_separate_step_and_reconstruct_undoes_them(nf):
    rng = np.random.default_rng(2)
    target, boundary, wind = random_scans(rng, 3), random_scans(rng, 3, 0.1), rng.normal(size=(3, 2))
    raw = nf.state(target, boundary, wind, weighted=False)
    weighted = nf.state(target, boundary, wind)
    np.testing.assert_allclose(weighted, raw * nf.weights, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(nf.unweight(weighted), raw, rtol=1e-13, atol=1e-15)
    a = nf.reconstruct(weighted)
    b = nf.reconstruct(raw, weighted=False)
    np.testing.assert_allclose(a.target, b.target, atol=1e-15)
    np.testing.assert_allclose(a.apparent_wind, wind, rtol=1e-15)
    custom = NearnessFourier(PerceptionConfig(weight_a0=1.0, weight_harmonics=3.0, weight_wind=4.0))
    np.testing.assert_allclose(custom.state(target, boundary, wind), raw * custom.weights, rtol=1e-13, atol=1e-15)
    assert custom.weights[0] == 1.0 and custom.weights[1] == 3.0 and custom.weights[-1] == 4.0


@pytest.mark.parametrize("distance_m", [0.0, 3.0, 40.0, 300.0])
def test_constant_distance_gives_only_a0(nf, distance_m):
    ranges = np.full(R, distance_m)
    coefficients = nf.coefficients(ranges, 17)
    assert coefficients[0] == pytest.approx(math.exp(-distance_m / 25.0), rel=1e-14)
    np.testing.assert_allclose(coefficients[1:], 0.0, atol=1e-15 * coefficients[0])  # float rounding only


def test_no_target_gives_an_all_zero_target_block(nf):
    rng = np.random.default_rng(3)
    state = nf.state(np.full(R, np.inf), rng.uniform(1, 90, R), np.array([1.0, -2.0]))
    assert np.all(state[:35] == 0.0)
    assert state[35] > 0.0


def test_signal_symmetric_about_the_bow_has_no_sine_terms(nf):
    rng = np.random.default_rng(4)
    half = rng.uniform(0.0, 120.0, R // 2 + 1)
    half[rng.random(half.size) < 0.3] = np.inf
    ranges = np.concatenate([half, half[1:-1][::-1]])  # d(theta) = d(-theta)
    assert np.array_equal(ranges[1:], ranges[1:][::-1])
    c = nf.coefficients(ranges, 17)
    assert np.all(c[2::2] == 0.0)  # every b_k exactly 0
    assert np.any(np.abs(c[1::2]) > 1e-3)


@pytest.mark.parametrize("shift_deg", [1, 17, 90, 200])
def test_rotating_the_scan_keeps_magnitudes_and_turns_phase_by_k_r(nf, shift_deg):
    rng = np.random.default_rng(5)
    ranges = random_scans(rng, 1, 0.4)[0]
    rotated = np.roll(ranges, shift_deg)  # the scene turned CCW by shift_deg: l'(theta) = l(theta - r)
    c, c_rot = nf.coefficients(ranges, 17), nf.coefficients(rotated, 17)
    z = c[1::2] + 1j * c[2::2]  # a_k cos + b_k sin = |z| cos(k theta - arg z)
    z_rot = c_rot[1::2] + 1j * c_rot[2::2]
    k = np.arange(1, 18)
    np.testing.assert_allclose(np.abs(z_rot), np.abs(z), rtol=1e-12, atol=1e-16)
    np.testing.assert_allclose(z_rot, z * np.exp(1j * k * np.radians(shift_deg)), rtol=0, atol=1e-15)
    assert c_rot[0] == pytest.approx(c[0], rel=1e-14)


@pytest.mark.parametrize("n_harmonics", [0, 5, 17, 60])
def test_band_limited_signal_is_rebuilt_to_float_precision(n_harmonics):
    rng = np.random.default_rng(6)
    a = rng.uniform(-1, 1, n_harmonics) * 0.4 / max(n_harmonics, 1)
    b = rng.uniform(-1, 1, n_harmonics) * 0.4 / max(n_harmonics, 1)

    def signal(theta):
        k = np.arange(1, n_harmonics + 1)[:, None]
        return 0.5 + a @ np.cos(k * theta) + b @ np.sin(k * theta)

    l = signal(THETA)
    assert l.min() > 0.05 and l.max() < 0.95
    ranges = -25.0 * np.log(l)  # distances whose nearness is exactly this signal
    config = PerceptionConfig(harmonics_target=n_harmonics, harmonics_boundary=n_harmonics)
    nf = NearnessFourier(config)
    state = nf.state(ranges, ranges, np.zeros(2))
    raw = nf.unweight(state)
    expected = np.empty(2 * n_harmonics + 1)
    expected[0], expected[1::2], expected[2::2] = 0.5, a, b
    np.testing.assert_allclose(raw[: 2 * n_harmonics + 1], expected, rtol=0, atol=1e-15)
    for n_angles in (360, 1000, 97):
        rebuilt = nf.reconstruct(state, n_angles)
        np.testing.assert_allclose(rebuilt.target, signal(rebuilt.angles_rad), rtol=0, atol=1e-14)
        np.testing.assert_allclose(rebuilt.boundary, signal(rebuilt.angles_rad), rtol=0, atol=1e-14)


def ray_to_segment(theta, p, q):
    """Distance along unit rays from the origin at angles theta to segment pq (+inf on a miss)."""
    direction = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    edge = np.asarray(q, float) - np.asarray(p, float)
    denom = direction[:, 0] * (-edge[1]) - direction[:, 1] * (-edge[0])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (p[0] * (-edge[1]) - p[1] * (-edge[0])) / denom
        s = (direction[:, 0] * p[1] - direction[:, 1] * p[0]) / denom
    hit = (np.abs(denom) > 1e-12) & (t > 0) & (s >= 0) & (s <= 1)
    return np.where(hit, t, np.inf)


# With lambda >= 300 m the target's nearness is nearly flat over +-45 deg and the 17-harmonic
# series rings on that plateau (its maxima move to +-9 deg): a reason for lambda well below d.
@pytest.mark.parametrize("length_scale_m", [25.0, 50.0, 100.0])
def test_paper_fig2_example_rebuilds_with_maxima_ahead_and_at_270(length_scale_m):
    # Target: a segment across the bow at 300 m, seen from 45 deg left to 45 deg right.
    end = 300.0 * (1 + 1e-9)  # so that the rays at +-45 deg both hit its ends
    target = ray_to_segment(THETA, (300.0, end), (300.0, -end))
    assert np.isfinite(target[:46]).all() and np.isfinite(target[315:]).all()
    assert np.isinf(target[46:315]).all() and target[0] == pytest.approx(300.0)
    # Boundary: a rectangle whose nearest side is 300 m off to starboard (270 deg).
    corners = [(900.0, 600.0), (-900.0, 600.0), (-900.0, -300.0), (900.0, -300.0)]
    boundary = np.min([ray_to_segment(THETA, corners[i], corners[(i + 1) % 4]) for i in range(4)], axis=0)
    assert np.isfinite(boundary).all() and boundary.argmin() == 270 and boundary.min() == pytest.approx(300.0)
    nf = NearnessFourier(PerceptionConfig(length_scale_m=length_scale_m))
    rebuilt = nf.reconstruct(nf.state(target, boundary, np.array([3.0, 1.0])), 3600)
    degrees = np.degrees(rebuilt.angles_rad)
    assert degrees[rebuilt.target.argmax()] == pytest.approx(0.0, abs=0.1)
    assert degrees[rebuilt.boundary.argmax()] == pytest.approx(270.0, abs=0.1)
    np.testing.assert_allclose(rebuilt.apparent_wind, [3.0, 1.0])


def test_each_signal_has_its_own_number_of_harmonics():
    nf = NearnessFourier(PerceptionConfig(harmonics_target=5, harmonics_boundary=11))
    assert nf.layout == [("target_coefficients", 11), ("boundary_coefficients", 23), ("apparent_wind", 2)]
    rng = np.random.default_rng(7)
    target, boundary, wind = random_scans(rng, 2), random_scans(rng, 2, 0.0), rng.normal(size=(2, 2))
    raw = nf.state(target, boundary, wind, weighted=False)
    assert raw.shape == (2, 36)
    np.testing.assert_allclose(raw[:, :11], direct_coefficients(nf.nearness(target), 5), atol=1e-15)
    np.testing.assert_allclose(raw[:, 11:34], direct_coefficients(nf.nearness(boundary), 11), atol=1e-15)
    np.testing.assert_array_equal(raw[:, 34:], wind)
    assert nf.reconstruct(raw[0], 90, weighted=False).boundary.shape == (90,)


def test_a_boats_state_does_not_depend_on_its_batch(nf):
    rng = np.random.default_rng(8)
    target, boundary, wind = random_scans(rng, 5), random_scans(rng, 5, 0.0), rng.normal(size=(5, 2))
    batched = nf.state(target, boundary, wind)
    for i in range(5):
        assert np.array_equal(nf.state(target[i], boundary[i], wind[i]), batched[i])


def test_float32_path_is_the_float64_result_rounded_once(nf):
    rng = np.random.default_rng(9)
    target = random_scans(rng, 3).astype(np.float32)
    boundary = random_scans(rng, 3, 0.0).astype(np.float32)
    wind = rng.normal(size=(3, 2))
    wide = nf.state(target, boundary, wind)
    np.testing.assert_array_equal(wide, nf.state(target.astype(np.float64), boundary.astype(np.float64), wind))
    narrow = nf.state(target, boundary, wind, dtype=np.float32)
    assert narrow.dtype == np.float32
    np.testing.assert_array_equal(narrow, wide.astype(np.float32))
    out = np.empty((3, 72), dtype=np.float32)
    assert nf.state(target, boundary, wind, out=out) is out
    np.testing.assert_array_equal(out, narrow)


def test_rays_that_start_elsewhere_give_bow_frame_coefficients():
    rng = np.random.default_rng(10)
    target, boundary = random_scans(rng, 2), random_scans(rng, 2, 0.0)
    wind = rng.normal(size=(2, 2))
    reference = NearnessFourier().state(target, boundary, wind)
    # A scanner whose first ray looks astern (angle_min = -pi, like many lidars).
    astern = NearnessFourier(PerceptionConfig(angle_min_rad=-math.pi))
    shifted = astern.state(np.roll(target, -180, axis=1), np.roll(boundary, -180, axis=1), wind)
    np.testing.assert_allclose(shifted, reference, rtol=0, atol=1e-14)
    quarter = NearnessFourier(PerceptionConfig(angle_min_rad=math.radians(30.0)))
    shifted = quarter.state(np.roll(target, -30, axis=1), np.roll(boundary, -30, axis=1), wind)
    np.testing.assert_allclose(shifted, reference, rtol=0, atol=1e-14)


@pytest.mark.parametrize(
    "kwargs, phrase",
    [
        ({"n_rays": 362}, "multiple of 4"),
        ({"harmonics_target": 180}, "harmonics_target"),
        ({"harmonics_boundary": -1}, "harmonics_boundary"),
        ({"length_scale_m": 0.0}, "length_scale_m"),
        ({"length_scale_m": math.inf}, "length_scale_m"),
        ({"weight_harmonics": 0.0}, "weight_harmonics"),
        ({"weight_wind": math.nan}, "weight_wind"),
    ],
)
def test_invalid_config_is_refused_with_the_reason(kwargs, phrase):
    with pytest.raises(ValueError, match=phrase):
        PerceptionConfig(**kwargs)


def test_other_ray_counts_work():
    nf = NearnessFourier(PerceptionConfig(n_rays=720, harmonics_target=3, harmonics_boundary=40))
    theta = 2 * np.pi * np.arange(720) / 720
    l = 0.3 + 0.1 * np.cos(3 * theta) - 0.05 * np.sin(40 * theta)
    raw = nf.unweight(nf.state(-25.0 * np.log(l), -25.0 * np.log(l), np.zeros(2)))
    assert raw[0] == pytest.approx(0.3) and raw[5] == pytest.approx(0.1)
    assert raw[7 + 80] == pytest.approx(-0.05)
    np.testing.assert_allclose(np.delete(raw[7:88], [0, 5, 80]), 0.0, atol=1e-15)


def test_shape_errors_are_reported(nf):
    with pytest.raises(ValueError, match="expected"):
        nf.state(np.ones((2, 359)), np.ones((2, 360)), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="batch sizes differ"):
        nf.state(np.ones((2, 360)), np.ones((3, 360)), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="expected 72"):
        nf.reconstruct(np.zeros(71))


def test_scan_fault_names_the_problem():
    ok = np.full(R, np.inf, dtype=np.float32)
    assert scan_fault(ok, R) is None
    assert scan_fault(np.zeros(R), R) is None
    assert scan_fault(np.zeros(359), R) == "wrong ray count"
    assert scan_fault(np.zeros((1, 360)), R) == "wrong ray count"
    bad = ok.copy()
    bad[10] = np.nan
    assert scan_fault(bad, R) == "NaN range"
    bad[10] = -0.5
    assert scan_fault(bad, R) == "negative range"
    bad[10] = -np.inf
    assert scan_fault(bad, R) == "negative range"
