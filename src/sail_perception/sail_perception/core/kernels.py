"""Numba kernels of the nearness Fourier transform (the per-frame hot path).

Two kernels around one ``np.exp`` call on the whole batch (numpy's SIMD exp beats
numba's scalar one by about 5x):

1. ``scaled_exponents``: x = d * (-1/lambda) for every ray of every signal, clamped
   at ``FLUSH_EXPONENT`` so that ``np.exp`` stays on its fast vector path (+inf,
   -inf exponents and underflow fall back to a scalar path that costs 2-40x more).
2. ``fold_and_project``: nearness values at or below exp(FLUSH_EXPONENT) count as
   exactly 0 (so +inf ranges give exactly 0); each signal is folded into quadrants
   (mirror about the bow, then half turn), so that every harmonic is one dot product
   over R/4 + 1 rays, against a precomputed basis with the normalisation and the
   weights folded in.

Every row is computed by the same code whatever the batch size, so a boat's state
does not depend on the batch it was computed in (bit for bit).
"""

from __future__ import annotations

import math

import numba
import numpy as np

# exp(-700) ~ 1e-304: below it np.exp hits its slow underflow path; nearness that small is 0.
FLUSH_EXPONENT = -700.0
FLUSH_NEARNESS = math.exp(FLUSH_EXPONENT)


@numba.njit(cache=True, inline="always")
def _scale_into(ranges, offset, neg_inv_length_scale, exponents):  # pragma: no cover - compiled
    for b in range(ranges.shape[0]):
        for i in range(ranges.shape[1]):
            x = np.float64(ranges[b, i]) * neg_inv_length_scale
            if x < FLUSH_EXPONENT:  # False for NaN: NaN propagates
                x = FLUSH_EXPONENT
            exponents[b, offset + i] = x


@numba.njit(cache=True)
def scaled_exponents(ranges, neg_inv_length_scale, exponents):  # pragma: no cover - compiled
    """exponents[b, i] = max(ranges[b, i] * neg_inv_length_scale, FLUSH_EXPONENT), in float64."""
    _scale_into(ranges, 0, neg_inv_length_scale, exponents)


@numba.njit(cache=True)
def scaled_exponents_pair(first, second, neg_inv_length_scale, exponents):  # pragma: no cover - compiled
    """The same for two signals side by side: first in columns [0, R), second in [R, 2R)."""
    _scale_into(first, 0, neg_inv_length_scale, exponents)
    _scale_into(second, first.shape[1], neg_inv_length_scale, exponents)


@numba.njit(cache=True, inline="always")
def _flushed(value):  # pragma: no cover - compiled
    return 0.0 if value <= FLUSH_NEARNESS else value  # NaN is kept


@numba.njit(cache=True, inline="always")
def _fold(row, folded, b):  # pragma: no cover - compiled
    """Fold one signal's R = 4Q rays into ``folded[b]``'s four rows over the first quadrant's rays 0..Q.

    The mirror image about the bow (ray i and R - i) splits l into the parts that cos and sin
    see; the half turn (i and R/2 - i) splits each again into the parts that even and odd
    harmonics see: [0] cos part for even k, [1] cos part for odd k, [2] sin part for odd k,
    [3] sin part for even k.
    """
    n_rays = row.shape[0]
    half = n_rays // 2
    quarter = n_rays // 4
    # mirrored about the bow: c_i = l_i + l_(R-i), s_i = l_i - l_(R-i), for i in 0..R/2
    c0 = _flushed(row[0])
    ch = _flushed(row[half])
    folded[b, 0, 0] = c0 + ch
    folded[b, 1, 0] = c0 - ch
    folded[b, 2, 0] = 0.0
    folded[b, 3, 0] = 0.0
    for i in range(1, quarter):
        left = _flushed(row[i])
        right = _flushed(row[n_rays - i])
        left_far = _flushed(row[half - i])
        right_far = _flushed(row[half + i])
        c_near = left + right
        s_near = left - right
        c_far = left_far + right_far
        s_far = left_far - right_far
        folded[b, 0, i] = c_near + c_far
        folded[b, 1, i] = c_near - c_far
        folded[b, 2, i] = s_near + s_far
        folded[b, 3, i] = s_near - s_far
    # the beam rays (i = R/4) are their own half-turn images
    left = _flushed(row[quarter])
    right = _flushed(row[n_rays - quarter])
    folded[b, 0, quarter] = left + right
    folded[b, 1, quarter] = 0.0  # cos(k pi/2) = 0 for odd k
    folded[b, 2, quarter] = left - right
    folded[b, 3, quarter] = 0.0  # sin(k pi/2) = 0 for even k


@numba.njit(cache=True, inline="always", fastmath={"reassoc", "contract"})
def _project(folded, basis, n_harmonics, rotation, out, col):  # pragma: no cover - compiled
    """Harmonics 0..n_harmonics of one signal from every boat's ``folded`` rows into ``out[:, col:]``:
    a0, then a_k, b_k turned back from the rays' start angle to the bow frame by ``rotation``."""
    padded = basis.shape[2]
    for k in range(n_harmonics + 1):
        odd = k % 2
        cos_row = basis[0, k]
        sin_row = basis[1, k]
        ck = rotation[k, 0]
        sk = rotation[k, 1]
        n_boats = folded.shape[0]
        for b0 in range(0, n_boats, 2):
            b1 = min(b0 + 1, n_boats - 1)
            cos0 = folded[b0, odd]
            sin0 = folded[b0, 3 - odd]
            cos1 = folded[b1, odd]
            sin1 = folded[b1, 3 - odd]
            a0 = 0.0
            c0 = 0.0
            a1 = 0.0
            c1 = 0.0
            for i in range(padded):
                a0 += cos0[i] * cos_row[i]
                c0 += sin0[i] * sin_row[i]
                a1 += cos1[i] * cos_row[i]
                c1 += sin1[i] * sin_row[i]
            for b, a, c in ((b0, a0, c0), (b1, a1, c1)):
                if k == 0:
                    out[b, col] = a
                    continue
                out[b, col + 2 * k - 1] = a * ck - c * sk
                out[b, col + 2 * k] = a * sk + c * ck


@numba.njit(cache=True, fastmath={"reassoc", "contract"})
def fold_and_project(nearness, n_signals, basis, harmonics, rotation, wind, wind_weight, out):  # pragma: no cover
    """Weighted Fourier coefficients of each signal, then the weighted wind, into ``out`` rows.

    nearness (B, S*R) with R = 4Q; basis (S, 2, Kmax+1, P): cosine [s, 0] and sine [s, 1] rows
    over the rays 0..Q of the first quadrant, zero-padded to P >= Q+1 (a multiple of 16, so
    the SIMD loop has no scalar remainder); harmonics (S,) ints; rotation (Kmax+1, 2) cos, sin
    of k*angle_min (1, 0 when rays start at the bow: exact); wind (B, W) with W in {0, 2};
    out (B, sum(2N_s+1) + W).

    Every harmonic is one dot product over Q+1 folded rays (``_fold``) instead of R.
    Reassociation only lets those dot products use SIMD lanes; no NaN/inf assumption is made.
    """
    n_boats = nearness.shape[0]
    n_rays = nearness.shape[1] // n_signals
    folded = np.zeros((n_boats, 4, basis.shape[3]))
    col = 0
    for s in range(n_signals):
        base = s * n_rays
        for b in range(n_boats):
            _fold(nearness[b, base : base + n_rays], folded, b)
        _project(folded, basis[s], harmonics[s], rotation, out, col)
        col += 2 * harmonics[s] + 1
    for b in range(n_boats):
        for w in range(wind.shape[1]):
            out[b, col + w] = wind[b, w] * wind_weight
