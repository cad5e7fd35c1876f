"""The paper's state vector: Fourier coefficients of two nearness signals plus the apparent wind.

``NearnessFourier(config).state(target_ranges, boundary_ranges, apparent_wind_body)``: rays
counter-clockwise from the bow (ray i at ``angle_min_rad + 2 pi i / n_rays``, coefficients always
in the bow frame), nearness exp(-d / lambda), a0, a1, b1, ..., aN, bN per signal, then the wind,
weighted as in the paper. The conventions, the float32 wire path and the speed are described in
the package README. One instance per thread (it keeps a scratch buffer).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import NamedTuple

import numpy as np

from sail_perception.core import kernels

TARGET_BLOCK = "target_coefficients"
BOUNDARY_BLOCK = "boundary_coefficients"
WIND_BLOCK = "apparent_wind"
_FLOAT64 = np.dtype(np.float64)
_FLOAT32 = np.dtype(np.float32)


@dataclass(frozen=True)
class PerceptionConfig:
    """What the perception computes (perception_node: the ray count from the world, the rest its parameters)."""

    n_rays: int = 360  # rays per scan over the full circle
    harmonics_target: int = 17  # N+ of the target nearness signal
    harmonics_boundary: int = 17  # N- of the boundary nearness signal
    length_scale_m: float = 25.0  # lambda of l = exp(-d / lambda), metres
    weight_a0: float = 0.5  # paper's weight of both a0
    weight_harmonics: float = 2.0  # paper's weight of every a_k, b_k (k >= 1)
    weight_wind: float = 0.5  # paper's weight of the apparent wind (x, y)
    angle_min_rad: float = 0.0  # direction of ray 0 in the boat frame (CCW from the bow)

    def __post_init__(self) -> None:
        problems = config_problems(self)
        if problems:
            raise ValueError("invalid PerceptionConfig: " + "; ".join(problems))


def max_harmonics(n_rays: int) -> int:
    """The highest harmonic that R samples resolve without aliasing (k < R/2)."""
    return (n_rays - 1) // 2


def config_problems(config: PerceptionConfig) -> list[str]:
    """Why ``config`` is unusable (empty when it is fine)."""
    problems = []
    if not isinstance(config.n_rays, int) or config.n_rays < 4 or config.n_rays % 4:
        problems.append(f"n_rays = {config.n_rays!r} must be a positive multiple of 4 (the kernel folds quadrants)")
        return problems
    top = max_harmonics(config.n_rays)
    for name in ("harmonics_target", "harmonics_boundary"):
        n = getattr(config, name)
        if not isinstance(n, int) or not 0 <= n <= top:
            problems.append(f"{name} = {n!r} must be an integer in [0, {top}] for {config.n_rays} rays")
    if not (math.isfinite(config.length_scale_m) and config.length_scale_m > 0):
        problems.append(f"length_scale_m = {config.length_scale_m} must be finite and > 0")
    for name in ("weight_a0", "weight_harmonics", "weight_wind"):
        w = getattr(config, name)
        if not (math.isfinite(w) and w > 0):
            problems.append(f"{name} = {w} must be finite and > 0 (reconstruct divides by it)")
    if not math.isfinite(config.angle_min_rad):
        problems.append(f"angle_min_rad = {config.angle_min_rad} must be finite")
    return problems


WRONG_RAY_COUNT = "wrong ray count"
NAN_RANGE = "NaN range"
NEGATIVE_RANGE = "negative range"
BELOW_RANGE_MIN = "range below range_min"


def scan_fault(ranges: np.ndarray, n_rays: int, range_min: float = 0.0) -> str | None:
    """Why a scan's ranges are unusable, or None; +inf (a miss) is valid.

    The answer is one of the fixed phrases WRONG_RAY_COUNT, NAN_RANGE, NEGATIVE_RANGE
    (-inf is negative), BELOW_RANGE_MIN (a range under the scan's ``range_min``), so that fault
    counts keyed by it stay few.
    """
    if ranges.ndim != 1 or ranges.shape[0] != n_rays:
        return WRONG_RAY_COUNT
    lowest = ranges.min()  # one pass: NaN propagates through min
    if lowest >= range_min:
        return None
    if np.isnan(lowest):
        return NAN_RANGE
    return NEGATIVE_RANGE if lowest < 0 else BELOW_RANGE_MIN


class Reconstruction(NamedTuple):
    """Nearness rebuilt from a state vector at ``angles_rad`` (boat frame, CCW from the bow)."""

    angles_rad: np.ndarray  # (n_angles,)
    target: np.ndarray  # (B, n_angles) target nearness
    boundary: np.ndarray  # (B, n_angles) boundary nearness
    apparent_wind: np.ndarray  # (B, 2) m/s, boat frame, unweighted


SIMD_PAD = 16  # the kernel's dot products run over a multiple of this many rays


def _basis(n_rays: int, harmonics: int, weight_a0: float, weight_harmonics: float, angle_min_rad: float):
    """(2, N+1, P) cosine and sine rows over the folded rays 0..R/4 (zero beyond), with the
    normalisation and weights folded in; and the (N+1, 2) rotation by angle_min."""
    quarter = n_rays // 4
    padded = -(-(quarter + 1) // SIMD_PAD) * SIMD_PAD
    alpha = 2.0 * np.pi * np.arange(quarter + 1) / n_rays  # ray angles from ray 0
    k = np.arange(harmonics + 1)[:, None]
    basis = np.zeros((2, harmonics + 1, padded))
    basis[0, :, : quarter + 1] = (2.0 * weight_harmonics / n_rays) * np.cos(k * alpha)
    basis[1, :, : quarter + 1] = (2.0 * weight_harmonics / n_rays) * np.sin(k * alpha)
    basis[0, 0, : quarter + 1] = weight_a0 / n_rays
    basis[1, 0] = 0.0
    rotation = np.stack([np.cos(k[:, 0] * angle_min_rad), np.sin(k[:, 0] * angle_min_rad)], axis=1)
    if angle_min_rad == 0.0:
        rotation[:, 1] = 0.0  # exactly the identity
    return basis, rotation


class NearnessFourier:
    """Ranges and apparent wind of B boats to their (B, state_size) state vectors."""

    def __init__(self, config: PerceptionConfig | None = None):
        self.config = config or PerceptionConfig()
        c = self.config
        self._neg_inv_length_scale = -1.0 / c.length_scale_m
        sizes = (2 * c.harmonics_target + 1, 2 * c.harmonics_boundary + 1, 2)
        self.layout: list[tuple[str, int]] = list(zip((TARGET_BLOCK, BOUNDARY_BLOCK, WIND_BLOCK), sizes, strict=True))
        self.state_size = sum(sizes)
        self.weights = np.concatenate(
            [self._coefficient_weights(c.harmonics_target), self._coefficient_weights(c.harmonics_boundary),
             np.full(2, c.weight_wind)]
        )
        self._bases = {True: self._pair_basis(weighted=True), False: self._pair_basis(weighted=False)}
        self._single_bases: dict[tuple[int, bool], tuple] = {}  # coefficients() bases by (N, weighted)
        self._scratch = np.empty((0, 2 * c.n_rays))
        self._no_wind = np.empty((0, 0))

    def _coefficient_weights(self, harmonics: int) -> np.ndarray:
        w = np.full(2 * harmonics + 1, self.config.weight_harmonics)
        w[0] = self.config.weight_a0
        return w

    def _weights_or_ones(self, weighted: bool) -> tuple[float, float, float]:
        c = self.config
        return (c.weight_a0, c.weight_harmonics, c.weight_wind) if weighted else (1.0, 1.0, 1.0)

    def _pair_basis(self, weighted: bool):
        c = self.config
        w0, wh, ww = self._weights_or_ones(weighted)
        k_max = max(c.harmonics_target, c.harmonics_boundary)
        parts = [_basis(c.n_rays, n, w0, wh, c.angle_min_rad) for n in (c.harmonics_target, c.harmonics_boundary)]
        basis = np.zeros((2, 2, k_max + 1, parts[0][0].shape[2]))
        for s, (rows, _) in enumerate(parts):
            basis[s, :, : rows.shape[1]] = rows
        rotation = _basis(c.n_rays, k_max, w0, wh, c.angle_min_rad)[1]
        harmonics = np.array([c.harmonics_target, c.harmonics_boundary], dtype=np.int64)
        return basis, harmonics, rotation, ww

    def _exponent_buffer(self, n_boats: int) -> np.ndarray:
        if self._scratch.shape[0] < n_boats:
            self._scratch = np.empty((max(n_boats, 2 * self._scratch.shape[0]), 2 * self.config.n_rays))
        return self._scratch[:n_boats]

    def _as_rows(self, ranges, name: str) -> np.ndarray:
        ranges = np.asarray(ranges)
        if ranges.ndim == 1:
            ranges = ranges.reshape(1, -1)
        if ranges.dtype is not _FLOAT64 and ranges.dtype is not _FLOAT32:
            ranges = ranges.astype(np.float64)
        if ranges.ndim != 2 or ranges.shape[1] != self.config.n_rays:
            raise ValueError(f"{name} has shape {ranges.shape}, expected (B, {self.config.n_rays})")
        return ranges

    def state(
        self,
        target_ranges: np.ndarray,
        boundary_ranges: np.ndarray,
        apparent_wind_body: np.ndarray,
        *,
        weighted: bool = True,
        dtype: type = np.float64,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """The (B, state_size) states of B boats; ranges (B, n_rays) m, wind (B, 2) m/s.

        1-D inputs (one boat) give a (state_size,) vector. ``weighted=False`` leaves out the
        paper's weights. The result is float64, or float32 (``dtype`` or a float32 ``out``,
        rounded once from float64). Inputs must be valid (``scan_fault``): NaN propagates.
        """
        single = np.ndim(target_ranges) == 1
        target = self._as_rows(target_ranges, "target_ranges")
        boundary = self._as_rows(boundary_ranges, "boundary_ranges")
        n_boats = target.shape[0]
        wind = apparent_wind_body
        if not (isinstance(wind, np.ndarray) and wind.dtype is _FLOAT64 and wind.ndim == 2 and wind.shape[1] == 2):
            wind = np.asarray(wind, dtype=np.float64).reshape(-1, 2)
        if boundary.shape[0] != n_boats or wind.shape[0] != n_boats:
            raise ValueError(
                f"batch sizes differ: {n_boats} target, {boundary.shape[0]} boundary, {wind.shape[0]} wind rows"
            )
        if out is None:
            out = np.empty((n_boats, self.state_size), dtype=dtype)
        elif out.shape != (n_boats, self.state_size) or (out.dtype is not _FLOAT64 and out.dtype is not _FLOAT32):
            raise ValueError(f"out must be a float32/float64 array of shape ({n_boats}, {self.state_size})")
        exponents = self._exponent_buffer(n_boats)
        kernels.scaled_exponents_pair(target, boundary, self._neg_inv_length_scale, exponents)
        np.exp(exponents, out=exponents)
        basis, harmonics, rotation, wind_weight = self._bases[weighted]
        kernels.fold_and_project(exponents, 2, basis, harmonics, rotation, wind, wind_weight, out)
        return out[0] if single else out

    def nearness(self, ranges: np.ndarray) -> np.ndarray:
        """l = exp(-d / lambda) of any (B, R) or (R,) ranges: exactly 0 for +inf."""
        ranges = np.asarray(ranges)
        flat = np.atleast_2d(ranges)
        if flat.dtype not in (np.float32, np.float64):
            flat = flat.astype(np.float64)
        result = np.empty(flat.shape)
        kernels.scaled_exponents(flat, self._neg_inv_length_scale, result)
        np.exp(result, out=result)
        result[result <= kernels.FLUSH_NEARNESS] = 0.0
        return result.reshape(ranges.shape)

    def coefficients(self, ranges: np.ndarray, n_harmonics: int, *, weighted: bool = False) -> np.ndarray:
        """a0, a1, b1, ..., aN, bN of one nearness signal per row: (B, 2N+1), or (2N+1,) for 1-D."""
        c = self.config
        if not 0 <= n_harmonics <= max_harmonics(c.n_rays):
            raise ValueError(f"n_harmonics = {n_harmonics} outside [0, {max_harmonics(c.n_rays)}]")
        single = np.ndim(ranges) == 1
        rows = self._as_rows(ranges, "ranges")
        key = (n_harmonics, weighted)
        if key not in self._single_bases:
            w0, wh, _ = self._weights_or_ones(weighted)
            basis, rotation = _basis(c.n_rays, n_harmonics, w0, wh, c.angle_min_rad)
            self._single_bases[key] = (basis[None], np.array([n_harmonics], dtype=np.int64), rotation)
        basis, harmonics, rotation = self._single_bases[key]
        exponents = np.empty(rows.shape)
        kernels.scaled_exponents(rows, self._neg_inv_length_scale, exponents)
        np.exp(exponents, out=exponents)
        out = np.empty((rows.shape[0], 2 * n_harmonics + 1))
        kernels.fold_and_project(exponents, 1, basis, harmonics, rotation, self._no_wind, 1.0, out)
        return out[0] if single else out

    def unweight(self, state: np.ndarray) -> np.ndarray:
        """The state without the paper's weights (the raw coefficients and wind)."""
        return np.asarray(state, dtype=np.float64) / self.weights

    def reconstruct(self, state: np.ndarray, n_angles: int = 360, *, weighted: bool = True) -> Reconstruction:
        """Rebuild l+(theta), l-(theta) at ``n_angles`` even angles from states (paper Fig. 9).

        ``state`` is (state_size,) or (B, state_size); ``weighted`` says whether it carries the
        paper's weights (as ``state()`` returns by default), which are divided out first.
        """
        raw = np.atleast_2d(np.asarray(state, dtype=np.float64))
        if raw.shape[1] != self.state_size:
            raise ValueError(f"state has {raw.shape[1]} values, expected {self.state_size}")
        if weighted:
            raw = raw / self.weights
        angles = 2.0 * np.pi * np.arange(n_angles) / n_angles
        signals = []
        start = 0
        for n in (self.config.harmonics_target, self.config.harmonics_boundary):
            k = np.arange(1, n + 1)[:, None]
            synthesis = np.empty((2 * n + 1, n_angles))
            synthesis[0] = 1.0
            synthesis[1::2] = np.cos(k * angles)
            synthesis[2::2] = np.sin(k * angles)
            signals.append(raw[:, start : start + 2 * n + 1] @ synthesis)
            start += 2 * n + 1
        wind = raw[:, start : start + 2].copy()
        if np.ndim(state) == 1:
            return Reconstruction(angles, signals[0][0], signals[1][0], wind[0])
        return Reconstruction(angles, signals[0], signals[1], wind)
