"""The sailing world of the paper, vectorised over boats.

### Description
Boats sail in a navigable area under a true wind from East-North-East and must enter two
target areas in turn (east, then west: a round). Each boat senses exact ranges to its
current target area and to the boundary along ``n_rays`` rays (360 by default), and the apparent wind.

### Frames and units
REP-103: map is ENU (x east, y north, m), yaw CCW from east (rad, in [-pi, pi)); body frame
x forward, y left. Wind vectors are the air's velocity (the direction it flows TO); the
config's ``true_wind_from_deg`` is where it blows FROM. One frame lasts 1/frame_rate_hz s.

### State per boat
x, y (m), yaw (rad), surge u and sway v (m/s, body frame), the yaw rate applied during the
last frame (rad/s), the index of its current target, whether it is anchored.

### Action
A commanded yaw rate (rad/s) per boat, clamped to +-max_turn_deg_per_frame per frame:
heading += clamp(cmd) / frame_rate_hz (kinematic heading; non-finite commands are refused).

### Dynamics (per frame, in this order)
1. heading turns by the clamped command;
2. apparent wind = true wind - boat velocity; the sail is trimmed at half the apparent-wind
   angle phi, so drive = sail_coeff W^2 (1 - cos phi) and side force = sail_coeff W^2 sin phi
   (to leeward); water drag is quadratic, surge_drag_coeff u|u| and a much larger
   sway_drag_coeff v|v| (leeway is its own equation of motion); the velocity update is
   semi-implicit in the drag, so it is stable at 40 fps;
3. the position moves by the new velocity; the body velocity turns with the hull.

### Referee: exactly one reward per boat and frame, by precedence
1. boundary contact (the move reached the boundary): reward_boundary (-10000), event
   ``boundary_contact``. The velocity is zeroed at once and the boat is put contact_margin_m
   back along its path, just inside, free to turn away (or, with contact_resets_to_start,
   back to its start pose). A contact counts once: touching again counts again only after
   the boat has been more than contact_rearm_distance_m clear of the boundary.
2. stall: speed below stall_speed_mps while heading within dead_zone_half_angle_deg of the
   direction the true wind blows from: reward_stall (-2000), event ``stall``, once per stall;
   it re-arms when the boat is out of the stall. A stall that coincides with a contact is
   suppressed, not deferred.
3. entering the current target (the boat's position after the frame lies inside it, tested
   by ``Course.inside_target``): reward_target (+1000), event ``target_reached`` (and
   ``round_complete`` when it was the last target); the next target becomes current. Outranked
   by 1 or 2 it is detected on the next free frame, since the boat is still inside.
4. otherwise reward_step (-1).
Anchored boats do not move (velocity zero, heading and position held), apply yaw rate 0,
get reward 0 and no events; their scans and wind are still observed.

### Restarts (``restart_every_rounds`` > 0)
A boat not anchored that has completed restart_every_rounds rounds since its start is put back at a varied
start (its course start moved within restart_start_jitter_m and turned within +-restart_heading_jitter_deg,
at rest, its count of rounds since the start cleared; its target, the first after a round, is kept) at the
beginning of the next step: the frame in which it completed the round is observed in the target, as without
restarts, and the next one at its new start. Sailed by learners, the legs from the starts recur instead of
coming once.

### Observation (``observe()``)
pose, body velocity, applied yaw rate, apparent wind (body), true wind (map), ranges along
the R = n_rays rays (ray j at j * 360 / R deg CCW from the bow) to the current target area (0 when inside it)
and to the boundary, +inf where a ray misses; current target index; anchored flags.

### Determinism
Wind shifts and gusts (off by default) come from a numpy Generator seeded with ``seed``, the restarts'
starts from another (PCG64([seed, RESTART_SEED_WORD])); the same seed and the same commands give the same
trajectory, bit for bit. ``reset()``
restores the world as constructed (frame 0, generator reseeded, all boats released).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math

import numpy as np

from sail_sim.core import kernels
from sail_sim.core.config import WorldConfig
from sail_sim.core.course import Course, default_course

EVENT_NAMES = ("target_reached", "round_complete", "boundary_contact", "stall")
RESTART_SEED_WORD = 0x5EA7  # the restarts' Generator: PCG64([seed, RESTART_SEED_WORD])


@dataclass(slots=True)
class Observation:
    """What every boat observes at one frame; arrays are fresh copies, indexed by boat."""

    frame: int
    pose: np.ndarray  # (B, 3) x m, y m, yaw rad in map
    velocity_body: np.ndarray  # (B, 2) surge, sway m/s
    applied_yaw_rate_radps: np.ndarray  # (B,) yaw rate applied during the last frame
    apparent_wind_body: np.ndarray  # (B, 2) air velocity relative to the boat, body frame, m/s
    true_wind_map: np.ndarray  # (2,) air velocity in map, m/s
    target_ranges: np.ndarray  # (B, R) m to the current target area, +inf on a miss
    boundary_ranges: np.ndarray  # (B, R) m to the boundary, +inf on a miss
    target_index: np.ndarray  # (B,) int, index into Course.targets
    anchored: np.ndarray  # (B,) bool


@dataclass(slots=True)
class StepResult:
    """Rewards and events of one frame, indexed by boat."""

    reward: np.ndarray  # (B,) float64
    target_reached: np.ndarray  # (B,) bool
    round_complete: np.ndarray
    boundary_contact: np.ndarray
    stall: np.ndarray

    def events(self, boat: int) -> list[str]:
        """The names of boat ``boat``'s events this frame."""
        flags = (self.target_reached, self.round_complete, self.boundary_contact, self.stall)
        return [name for name, f in zip(EVENT_NAMES, flags, strict=True) if f[boat]]


class World:
    __doc__ = __doc__

    def __init__(self, config: WorldConfig | None = None, course: Course | None = None,
                 boat_names: Sequence[str] = ("teacher", "robot1", "robot2"), seed: int | None = None):
        self.config = config or WorldConfig()
        self.course = (course or default_course()).validate()
        self.boat_names = tuple(boat_names)
        if not self.boat_names:
            raise ValueError("World needs at least one boat")
        if len(set(self.boat_names)) != len(self.boat_names):
            raise ValueError(f"boat names must be unique, got {self.boat_names}")
        self.n_boats = len(self.boat_names)
        self.seed = self.config.seed if seed is None else int(seed)
        self._physics = self.config.physics()
        self._polygons, self._offsets = self.course.packed_polygons
        self._rays = kernels.ray_directions(self.config.n_rays)
        self.start_poses = self.course.start_poses(self.n_boats)
        self._state = np.zeros((self.n_boats, kernels.N_STATE))
        self._istate = np.zeros((self.n_boats, kernels.N_ISTATE), dtype=np.int64)
        self._index = {name: i for i, name in enumerate(self.boat_names)}
        self.reset()

    # --- state changes -------------------------------------------------------------------

    def reset(self) -> None:
        """The world as constructed: frame 0, generator reseeded, every boat released at its start."""
        self.frame = 0
        self.rng = np.random.default_rng(self.seed)
        self.restart_rng = np.random.Generator(np.random.PCG64([self.seed, RESTART_SEED_WORD]))
        self._wind_shift_rad = 0.0
        self._wind_gust_fraction = 0.0
        self._wind = self.config.true_wind_map()
        self._istate[:, kernels.I_ANCHORED] = 0
        self.reset_boats(np.ones(self.n_boats, dtype=bool))

    def reset_boats(self, mask) -> None:
        """Put the boats in ``mask`` (B,) back to their start: pose, zero velocity, first target,
        referee latches cleared. Anchoring, the frame count and the wind are kept."""
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != (self.n_boats,):
            raise ValueError(f"reset_boats: mask must have shape ({self.n_boats},), got {mask.shape}")
        self._state[mask] = 0.0
        self._state[mask, :3] = self.start_poses[mask]
        anchored = self._istate[mask, kernels.I_ANCHORED].copy()
        self._istate[mask] = 0
        self._istate[mask, kernels.I_ANCHORED] = anchored

    def boat_index(self, boat: int | str) -> int:
        """A boat's index from its index or name."""
        if isinstance(boat, str):
            if boat not in self._index:
                raise KeyError(f"no boat named {boat!r}; boats are {self.boat_names}")
            return self._index[boat]
        index = int(boat)
        if not 0 <= index < self.n_boats:
            raise IndexError(f"boat index {index} out of range 0..{self.n_boats - 1}")
        return index

    def set_anchored(self, boat: int | str, anchored: bool) -> None:
        """Anchor (stop and hold position and heading) or release a boat."""
        b = self.boat_index(boat)
        self._istate[b, kernels.I_ANCHORED] = 1 if anchored else 0
        if anchored:
            self._state[b, kernels.S_U:kernels.S_YAW_RATE + 1] = 0.0

    def place_boat(self, boat: int | str, x_m: float, y_m: float, yaw_rad: float,
                   velocity_body_mps: tuple[float, float] = (0.0, 0.0), target_index: int | None = None) -> None:
        """Put a boat at a pose (inside the navigable area) with a body velocity, and optionally make
        ``target_index`` its current target; for tests and tools (a scene drawn from recorded poses)."""
        b = self.boat_index(boat)
        if target_index is not None:
            if not 0 <= target_index < len(self.course.targets):
                raise ValueError(f"place_boat: target_index {target_index} outside 0..{len(self.course.targets) - 1}")
            self._istate[b, kernels.I_TARGET] = target_index
        values = (x_m, y_m, yaw_rad, *velocity_body_mps)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"place_boat: values must be finite, got {values}")
        if not self.course.inside_area([(x_m, y_m)])[0]:
            raise ValueError(f"place_boat: ({x_m}, {y_m}) lies outside the navigable area")
        self._state[b] = (x_m, y_m, kernels.wrap_angle(yaw_rad), velocity_body_mps[0], velocity_body_mps[1], 0.0)
        self._istate[b, kernels.I_STALL_LATCHED] = 0  # a placed boat is fresh: its next contact or stall counts
        self._istate[b, kernels.I_CONTACT_LATCHED] = 0

    # --- per frame -----------------------------------------------------------------------

    @property
    def true_wind_map(self) -> np.ndarray:
        """The true wind now (air velocity in map, m/s)."""
        return self._wind.copy()

    @property
    def anchored(self) -> np.ndarray:
        """(B,) bool: which boats are anchored."""
        return self._istate[:, kernels.I_ANCHORED].astype(bool)

    @property
    def target_index(self) -> np.ndarray:
        """(B,) int: each boat's current target."""
        return self._istate[:, kernels.I_TARGET].copy()

    @property
    def rounds_completed(self) -> np.ndarray:
        """(B,) int: rounds completed since the boat's last reset."""
        return self._istate[:, kernels.I_ROUNDS].copy()

    def observe(self) -> Observation:
        """The observation of the current frame (both scans, winds, poses)."""
        n = self.n_boats
        ranges = np.empty((2, n, self.config.n_rays))
        apparent = np.empty((n, 2))
        kernels.observe_kernel(self._state, self._istate, self._polygons, self._offsets, self._wind, self._rays,
                               ranges, apparent)
        state = self._state
        return Observation(
            frame=self.frame,
            pose=state[:, 0:3].copy(),
            velocity_body=state[:, 3:5].copy(),
            applied_yaw_rate_radps=state[:, kernels.S_YAW_RATE].copy(),
            apparent_wind_body=apparent,
            true_wind_map=self._wind.copy(),
            target_ranges=ranges[0],
            boundary_ranges=ranges[1],
            target_index=self._istate[:, kernels.I_TARGET].copy(),
            anchored=self._istate[:, kernels.I_ANCHORED].astype(bool),
        )

    def step(self, yaw_rate_cmd_radps) -> StepResult:
        """Advance one frame with a commanded yaw rate (rad/s) per boat; return rewards and events."""
        cmd = np.asarray(yaw_rate_cmd_radps, dtype=np.float64)
        if cmd.shape != (self.n_boats,):
            raise ValueError(f"step: expected {self.n_boats} yaw rates, got shape {cmd.shape}")
        if self.config.restart_every_rounds and np.isfinite(cmd).all():  # a refused step changes nothing
            restart_due(self)
        bad, reward, events = kernels.step_kernel(self._state, self._istate, cmd, self.start_poses, self._polygons,
                                                  self._offsets, self._physics, self._wind)
        if bad >= 0:
            raise ValueError(f"step: the yaw rate of boat {bad} ({self.boat_names[bad]}) is {cmd[bad]}, not finite")
        self.frame += 1
        if self.config.wind_shift_std_deg > 0.0 or self.config.wind_gust_std_fraction > 0.0:
            self._vary_wind()
        return StepResult(reward, events[0], events[1], events[2], events[3])

    def _vary_wind(self) -> None:
        """Ornstein-Uhlenbeck shift of direction and gust factor of speed, from the seeded generator."""
        cfg = self.config
        decay = math.exp(-cfg.dt_s / cfg.wind_variation_time_constant_s)
        kick = math.sqrt(1.0 - decay * decay)
        noise = self.rng.standard_normal(2)
        self._wind_shift_rad = decay * self._wind_shift_rad + kick * math.radians(cfg.wind_shift_std_deg) * noise[0]
        self._wind_gust_fraction = decay * self._wind_gust_fraction + kick * cfg.wind_gust_std_fraction * noise[1]
        speed = cfg.true_wind_speed_mps * max(0.0, 1.0 + self._wind_gust_fraction)
        self._wind = cfg.true_wind_map(speed, cfg.true_wind_from_deg + math.degrees(self._wind_shift_rad))


def restart_due(world: World) -> None:
    """Put the boats due for a restart back at varied starts (see Restarts in the module docstring)."""
    from sail_sim.core.starts import jittered_start

    istate, c = world._istate, world.config
    due = (istate[:, kernels.I_ROUNDS] >= c.restart_every_rounds) & (istate[:, kernels.I_ANCHORED] == 0)
    for b in np.flatnonzero(due):
        x, y, yaw = jittered_start(world.course, world.start_poses[b], c.restart_start_jitter_m,
                                   c.restart_heading_jitter_deg, world.restart_rng)
        world.place_boat(int(b), x, y, yaw)
        istate[b, kernels.I_ROUNDS] = 0


def compile_kernels(world: World) -> None:
    """Compile (or load from numba's cache) every kernel a frame of ``world`` runs, on a scratch copy of it,
    so that a node's first frame does not wait for the compiler (seconds with an empty cache)."""
    scratch = World(world.config, world.course, world.boat_names, seed=0)
    scratch.observe()
    scratch.step(np.zeros(len(world.boat_names)))
    scratch.observe()
    scratch._istate[:, kernels.I_ROUNDS] = max(1, world.config.restart_every_rounds)  # every boat due
    restart_due(scratch)  # a boat placed at a jittered start, as restarts and resets place them


def world_state(world: World) -> tuple[dict, dict[str, np.ndarray]]:
    """What a World holds beyond its constructor's arguments, as JSON values (frame, generator state, wind
    variation) and arrays (per-boat float and int state, the wind now), for ``restore_world_state``."""
    values = {"frame": world.frame, "rng": world.rng.bit_generator.state, "wind_shift_rad": world._wind_shift_rad,
              "wind_gust_fraction": world._wind_gust_fraction, "restart_rng": world.restart_rng.bit_generator.state}
    return values, {"state": world._state.copy(), "istate": world._istate.copy(), "wind": world._wind.copy()}


def restore_world_state(world: World, values: dict, arrays: dict[str, np.ndarray]) -> None:
    """Put ``world_state``'s values back into a World built with the same arguments; the caller has checked
    them (shapes, dtypes and ranges: what a World can hold)."""
    world.frame = int(values["frame"])
    world.rng.bit_generator.state = values["rng"]
    world.restart_rng.bit_generator.state = values["restart_rng"]
    world._wind_shift_rad = float(values["wind_shift_rad"])
    world._wind_gust_fraction = float(values["wind_gust_fraction"])
    world._state[...] = arrays["state"]
    world._istate[...] = arrays["istate"]
    world._wind = np.array(arrays["wind"], dtype=np.float64)


def steady_state_polar(config: WorldConfig, angles_off_wind_rad, settle_s: float = 60.0) -> np.ndarray:
    """The boat's steady speed through the water (m/s) holding each angle off the true wind
    (0 = head to wind, pi = dead downwind), from rest after ``settle_s`` of sim time, in the
    config's constant true wind. Symmetric in the sign of the angle."""
    angles = np.ascontiguousarray(np.abs(np.asarray(angles_off_wind_rad, dtype=np.float64)).ravel())
    n_frames = int(round(settle_s * config.frame_rate_hz))
    speeds = kernels.polar_kernel(angles, config.true_wind_speed_mps, config.physics(), n_frames)
    return speeds.reshape(np.shape(angles_off_wind_rad))
