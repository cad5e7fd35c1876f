"""Property-based tests over random valid scans: finite output, right length, never an exception."""

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
import numpy as np
from sail_perception.core import NearnessFourier, PerceptionConfig, scan_fault

SETTINGS = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])

def valid_range(dtype):
    """Any non-negative float of that width (0, subnormals and the largest included) or +inf (a miss)."""
    width = np.finfo(dtype).bits
    return st.one_of(
        st.floats(min_value=0.0, allow_nan=False, allow_infinity=False, width=width),
        st.just(np.inf),
        st.sampled_from([0.0, float(np.finfo(dtype).tiny), float(np.finfo(dtype).max)]),
    )


def scans(n_boats, n_rays, dtype):
    return hnp.arrays(dtype, (n_boats, n_rays), elements=valid_range(dtype))


@st.composite
def problems(draw):
    n_rays = draw(st.sampled_from([4, 8, 36, 360]))
    top = (n_rays - 1) // 2
    config = PerceptionConfig(
        n_rays=n_rays,
        harmonics_target=draw(st.integers(0, min(top, 20))),
        harmonics_boundary=draw(st.integers(0, min(top, 20))),
        length_scale_m=draw(st.floats(1e-3, 1e4)),
        weight_a0=draw(st.floats(1e-3, 10.0)),
        weight_harmonics=draw(st.floats(1e-3, 10.0)),
        weight_wind=draw(st.floats(1e-3, 10.0)),
        angle_min_rad=draw(st.floats(-np.pi, np.pi)),
    )
    n_boats = draw(st.integers(1, 4))
    dtype = draw(st.sampled_from([np.float32, np.float64]))
    target = draw(scans(n_boats, n_rays, dtype))
    boundary = draw(scans(n_boats, n_rays, dtype))
    wind = draw(hnp.arrays(np.float64, (n_boats, 2), elements=st.floats(-100.0, 100.0)))
    return config, target, boundary, wind


@SETTINGS
@given(problems())
def test_any_valid_scan_gives_a_finite_state_of_the_right_length(problem):
    config, target, boundary, wind = problem
    for row in (*target, *boundary):
        assert scan_fault(row, config.n_rays) is None
    nf = NearnessFourier(config)
    state = nf.state(target, boundary, wind)
    assert state.shape == (target.shape[0], nf.state_size)
    assert nf.state_size == 2 * config.harmonics_target + 2 * config.harmonics_boundary + 4
    assert np.isfinite(state).all()
    # |a0| <= w0 and |a_k|, |b_k| <= 2 wh because 0 <= l <= 1.
    raw = nf.unweight(state)
    assert (raw[:, :-2] >= -2.0 - 1e-12).all() and (raw[:, :-2] <= 2.0 + 1e-12).all()
    narrow = nf.state(target, boundary, wind, dtype=np.float32)
    assert np.isfinite(narrow).all()
    np.testing.assert_array_equal(narrow, state.astype(np.float32))
    rebuilt = nf.reconstruct(state, 64)
    assert np.isfinite(rebuilt.target).all() and np.isfinite(rebuilt.boundary).all()
    assert rebuilt.target.shape == (target.shape[0], 64)


@SETTINGS
@given(
    hnp.arrays(np.float64, st.integers(0, 400), elements=st.floats(allow_nan=True, allow_infinity=True)),
)
def test_scan_fault_never_raises_and_only_passes_valid_scans(ranges):
    fault = scan_fault(ranges, 360)
    valid = ranges.size == 360 and not np.isnan(ranges).any() and (ranges >= 0).all()
    assert (fault is None) == valid
