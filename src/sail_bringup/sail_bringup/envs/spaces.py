"""The environments' spaces: the paper's three actions and a Box around every state the cores can produce.

The state (``sail_perception.core.NearnessFourier``) is, per nearness signal l(theta) = exp(-d / lambda)
in [0, 1] (d >= 0, a miss gives 0), ``weight_a0 * mean(l)`` then ``weight_harmonics * (2 / R) sum l cos``
and ``... sin`` for k = 1..N, then ``weight_wind`` times the apparent wind (x, y) in the boat frame. So:

- a0 lies in [0, weight_a0];
- every a_k, b_k in [-2 weight_harmonics, 2 weight_harmonics] (|(2 / R) sum l cos| <= (2 / R) sum 1 = 2);
- the apparent wind in the box of ``apparent_wind_bounds_mps`` (derived from the world's physics there).

Each finite bound is then widened by one float32 step away from zero, so that the float64 sums, rounded
once to the float32 the environments return, stay inside; exact zeros stay (a0 is a sum of non-negative
terms).
"""

from __future__ import annotations

import math

from gymnasium import spaces
import numpy as np
from sail_agent.core import N_ACTIONS
from sail_perception.core import PerceptionConfig
from sail_sim.core import WorldConfig


def action_space() -> spaces.Discrete:
    """Discrete(3): the agent's action indices (0 turn left, 1 straight, 2 turn right)."""
    return spaces.Discrete(N_ACTIONS)


def apparent_wind_bounds_mps(config: WorldConfig) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the apparent wind (x, y) in the boat frame (m/s) over every state a World can reach.

    With the true wind speed W constant (no gusts; direction shifts do not matter), k = dt / mass, c the
    sail coefficient and d_u the surge drag, the set 0 <= u <= U, |v| <= W of body velocities holds from
    rest (starts, contacts and anchoring zero the velocity, a turn keeps it), where
    U = max(2 W sqrt(c / d_u), W + 2 k c (1 + sqrt 2)^2 W^2), provided k c A <= 1 and 4 k^2 d_u c W^2 <= 1
    with A = W + sqrt(U^2 + W^2) (the defaults: U = 44.7 m/s, k c A = 0.70, 0.0125). Per frame, with the
    apparent wind a = W' - (u, v) (W' the true wind in the body frame) and drive D = c |a| (|a| + a_x) >= 0:

    - u stays >= 0: u' = (u + k D) / (1 + k d_u |u|);
    - |v| stays <= W: v + k c |a| (W'_y - v) is a convex combination of v and W'_y when k c |a| <= 1,
      and the drag's division only shrinks it;
    - u stays <= U: for u >= W, a_x <= 0 so D = c |a| a_y^2 / (|a| - a_x) <= c a_y^2 <= 4 c W^2, and
      (u + k D) / (1 + k d_u u) is increasing in u (4 k^2 d_u c W^2 <= 1) and <= U at u = U when
      U^2 >= 4 c W^2 / d_u; for u < W, D <= 2 c |a|^2 <= 2 c (1 + sqrt 2)^2 W^2 and u' <= u + k D.

    Hence a_x = W'_x - u in [-(W + U), W] and a_y = W'_y - v in [-2 W, 2 W]. With gusts (the wind speed
    follows an unbounded Ornstein-Uhlenbeck factor) or outside the two conditions there is no finite
    bound, and the answer is (-inf, +inf).
    """
    unbounded = (np.full(2, -np.inf), np.full(2, np.inf))
    if config.wind_gust_std_fraction > 0.0:
        return unbounded
    w = config.true_wind_speed_mps
    k = config.dt_s / config.boat_mass_kg
    c = config.sail_coeff_n_per_mps2
    d_u = config.surge_drag_coeff_n_per_mps2
    u_max = max(2.0 * w * math.sqrt(c / d_u), w + 2.0 * k * c * (1.0 + math.sqrt(2.0)) ** 2 * w * w)
    apparent_max = w + math.hypot(u_max, w)
    if k * c * apparent_max > 1.0 or 4.0 * k * k * d_u * c * w * w > 1.0:
        return unbounded
    return np.array([-(w + u_max), -2.0 * w]), np.array([w, 2.0 * w])


def state_bounds(world_config: WorldConfig, perception_config: PerceptionConfig) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) float64 of each of the state's values (see the module docstring), before widening."""
    p = perception_config
    lows, highs = [], []
    for harmonics in (p.harmonics_target, p.harmonics_boundary):
        lows += [0.0] + [-2.0 * p.weight_harmonics] * (2 * harmonics)
        highs += [p.weight_a0] + [2.0 * p.weight_harmonics] * (2 * harmonics)
    wind_low, wind_high = apparent_wind_bounds_mps(world_config)
    low = np.concatenate([lows, p.weight_wind * wind_low])
    high = np.concatenate([highs, p.weight_wind * wind_high])
    return low, high


def observation_space(world_config: WorldConfig, perception_config: PerceptionConfig) -> spaces.Box:
    """Box(state_size,) float32 holding every state the cores can produce in this world."""
    low, high = state_bounds(world_config, perception_config)
    low32 = low.astype(np.float32)
    high32 = high.astype(np.float32)
    low32 = np.where(low32 == 0, low32, np.nextafter(low32, np.float32(-np.inf)))
    high32 = np.where(high32 == 0, high32, np.nextafter(high32, np.float32(np.inf)))
    return spaces.Box(low=low32, high=high32, dtype=np.float32)
