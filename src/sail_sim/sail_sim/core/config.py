"""The world's constants: one frozen dataclass, units in the names; ``physics()`` is the kernels' view of it."""

from __future__ import annotations

from dataclasses import dataclass, fields
import math

import numpy as np

# The constants the kernels read, by name: one record of this dtype (``WorldConfig.physics()``).
PHYSICS_DTYPE = np.dtype([
    ("dt_s", np.float64),
    ("max_yaw_rate_radps", np.float64),
    ("boat_mass_kg", np.float64),
    ("sail_coeff_n_per_mps2", np.float64),
    ("surge_drag_coeff_n_per_mps2", np.float64),
    ("sway_drag_coeff_n_per_mps2", np.float64),
    ("dead_zone_half_angle_rad", np.float64),
    ("stall_speed_mps", np.float64),
    ("contact_margin_m", np.float64),
    ("contact_rearm_distance_m", np.float64),
    ("reward_target", np.float64),
    ("reward_boundary", np.float64),
    ("reward_stall", np.float64),
    ("reward_step", np.float64),
    ("contact_resets_to_start", np.bool_),
])


@dataclass(frozen=True)
class WorldConfig:
    """Physics, referee and wind constants of the sailing world (SI units, angles in degrees).

    The boat model (per boat, body frame x forward, y left):
    surge  m du/dt = sail_coeff W^2 (1 - cos phi) - surge_drag_coeff |u| u
    sway   m dv/dt = -sail_coeff W^2 sin phi      - sway_drag_coeff |v| v
    with W the apparent wind speed and phi the angle off the bow the apparent wind comes from
    (sail trimmed at phi/2, as in the paper). Heading is kinematic.
    """

    frame_rate_hz: float = 40.0
    # True wind: speed, and the direction it blows FROM, CCW from east (22.5 = East-North-East).
    true_wind_speed_mps: float = 10.0
    true_wind_from_deg: float = 22.5
    # Heading: the commanded yaw rate is clamped to this many degrees per frame.
    max_turn_deg_per_frame: float = 1.0
    # Boat: mass and force coefficients (N per (m/s)^2).
    boat_mass_kg: float = 10.0
    sail_coeff_n_per_mps2: float = 5.0
    surge_drag_coeff_n_per_mps2: float = 1.0
    sway_drag_coeff_n_per_mps2: float = 200.0
    # Referee: a stall is speed below stall_speed_mps while heading within the dead zone,
    # i.e. within dead_zone_half_angle_deg of the direction the true wind blows from.
    dead_zone_half_angle_deg: float = 30.0
    stall_speed_mps: float = 1.0
    # Boundary contact: velocity zeroed, boat put contact_margin_m back along its path; a new
    # contact counts only after the boat has been contact_rearm_distance_m clear of the boundary.
    contact_resets_to_start: bool = False
    contact_margin_m: float = 0.05
    contact_rearm_distance_m: float = 1.0
    n_rays: int = 360
    reward_target: float = 1000.0
    reward_boundary: float = -10000.0
    reward_stall: float = -2000.0
    reward_step: float = -1.0
    # Optional seeded wind variation (Ornstein-Uhlenbeck), off when the std values are 0.
    wind_shift_std_deg: float = 0.0
    wind_gust_std_fraction: float = 0.0
    wind_variation_time_constant_s: float = 20.0
    # Restarts (off when 0): a boat that completes its restart_every_rounds-th round since its start is put back
    # at a varied start: its course start moved uniformly within restart_start_jitter_m and turned uniformly
    # within +-restart_heading_jitter_deg (sail_sim.core.starts.jittered_start).
    restart_every_rounds: int = 0
    restart_start_jitter_m: float = 5.0
    restart_heading_jitter_deg: float = 45.0
    seed: int = 0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"WorldConfig.{f.name} must be finite, got {value}")
        positive = ("frame_rate_hz", "boat_mass_kg", "sail_coeff_n_per_mps2", "surge_drag_coeff_n_per_mps2",
                    "sway_drag_coeff_n_per_mps2", "max_turn_deg_per_frame", "wind_variation_time_constant_s")
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(f"WorldConfig.{name} must be > 0, got {getattr(self, name)}")
        for name in ("true_wind_speed_mps", "stall_speed_mps", "contact_margin_m", "contact_rearm_distance_m",
                     "wind_shift_std_deg", "wind_gust_std_fraction", "restart_start_jitter_m",
                     "restart_heading_jitter_deg"):
            if getattr(self, name) < 0:
                raise ValueError(f"WorldConfig.{name} must be >= 0, got {getattr(self, name)}")
        if not 0.0 <= self.dead_zone_half_angle_deg <= 180.0:
            raise ValueError(f"WorldConfig.dead_zone_half_angle_deg must be in [0, 180], got "
                             f"{self.dead_zone_half_angle_deg}")
        too_high = [name for name in ("reward_boundary", "reward_stall", "reward_step")
                 if getattr(self, name) >= self.reward_target]
        if too_high:
            raise ValueError(f"WorldConfig: {', '.join(too_high)} must be below reward_target ({self.reward_target}): "
                             "a reward at or above it marks a target entry")
        if isinstance(self.restart_every_rounds, bool) or not isinstance(self.restart_every_rounds, int) or \
                self.restart_every_rounds < 0:
            raise ValueError(f"WorldConfig.restart_every_rounds must be an int >= 0, got {self.restart_every_rounds!r}")
        if isinstance(self.n_rays, bool) or not isinstance(self.n_rays, int) or self.n_rays < 4 or self.n_rays % 4:
            raise ValueError(f"WorldConfig.n_rays must be a multiple of 4 and >= 4 (the state's harmonics need "
                             f"a quarter turn to be a whole number of rays), got {self.n_rays!r}")

    @property
    def dt_s(self) -> float:
        """The duration of one frame."""
        return 1.0 / self.frame_rate_hz

    @property
    def max_yaw_rate_radps(self) -> float:
        """The largest yaw rate a command can apply (rad/s)."""
        return math.radians(self.max_turn_deg_per_frame) * self.frame_rate_hz

    def true_wind_map(self, speed_mps: float | None = None, from_deg: float | None = None) -> np.ndarray:
        """The true wind as the air's velocity (the direction it flows TO) in map, m/s."""
        speed = self.true_wind_speed_mps if speed_mps is None else speed_mps
        to_rad = math.radians((self.true_wind_from_deg if from_deg is None else from_deg) + 180.0)
        return np.array([speed * math.cos(to_rad), speed * math.sin(to_rad)])

    @property
    def ray_increment_rad(self) -> float:
        """The angle between neighbouring rays of a scan."""
        return math.radians(360.0 / self.n_rays)

    def physics(self) -> np.ndarray:
        """The constants the kernels read: a (1,) array of one ``PHYSICS_DTYPE`` record."""
        record = np.zeros(1, dtype=PHYSICS_DTYPE)
        record[0] = (
            self.dt_s,
            self.max_yaw_rate_radps,
            self.boat_mass_kg,
            self.sail_coeff_n_per_mps2,
            self.surge_drag_coeff_n_per_mps2,
            self.sway_drag_coeff_n_per_mps2,
            math.radians(self.dead_zone_half_angle_deg),
            self.stall_speed_mps,
            self.contact_margin_m,
            self.contact_rearm_distance_m,
            self.reward_target,
            self.reward_boundary,
            self.reward_stall,
            self.reward_step,
            self.contact_resets_to_start,
        )
        record.setflags(write=False)
        return record
