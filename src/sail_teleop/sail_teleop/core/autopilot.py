"""The scripted tacking teacher: sails the circuit the way a human sailor would, with the paper's three actions.

``Autopilot(course, world_config, config)`` drives one boat. It uses only what the boat can
observe: its pose and body velocity, the true wind, and the course it was given. It keeps
the current target itself, starting with target 0 (east) as the sim does, and advances it
with the referee's own test (the point-in-polygon kernel behind ``Course.inside_target``).

Each frame (``act``):

1. Candidate headings lie on either side of the wind ("tacks": the wind on the port or the
   starboard side), at angles off the wind from the dead zone plus a margin up to 180 deg in
   1 deg steps, plus the exact bearing to the target when it is sailable. Headings within
   ``dead_zone_half_angle_deg + dead_zone_margin_deg`` of the wind are never chosen.
2. Each candidate's value is its velocity made good toward the target's aim point, from the
   boat's speed polar (``sail_sim.core.steady_state_polar``, tabulated at construction). A
   candidate is allowed only if the ray along it reaches the boundary no sooner than
   ``lookahead_s`` of sailing at the larger of the polar and the current speed, plus
   ``lookahead_margin_m`` (exact ray against the boundary polygon, with sail_sim's
   ``first_crossing`` kernel). The best allowed candidate of each tack is kept.
3. Tacking (or gybing) with hysteresis: the boat stays on its tack unless (a) the other tack
   fetches the target (its best heading's ray meets the target before the boundary: the
   layline) and the current one does not, (b) the current tack has no allowed heading left
   (the boundary), or (c) the other tack is better by more than ``switch_margin`` of the
   polar's top speed. With no allowed heading at all it steers for the most open water.
   A tack also needs a way there: the turn to its heading, on the circle the boat turns at its
   speed and the maximum yaw rate, then ``path_straight_s`` of sailing on, must keep
   ``path_clearance_m`` from the boundary (else it counts as blocked, like (b)).
4. It turns toward the chosen heading the short way, unless that path is blocked and the long
   way round keeps clearer, or unless the short way would tack a boat slower than
   ``tack_min_speed_mps`` through the wind (it would stall head to wind); it outputs one of the
   three actions: 0 = +1 deg/frame (left), 1 = straight, 2 = -1 deg/frame (right), as in
   sail_agent.

Round the area's inward corners (a concave shore between the boat and its target) it steers
for waypoints ``waypoint_offset_m`` inside those corners, by the shortest way (precomputed);
the target is the aim whenever the straight line to it stays inside the area.

Against the boundary and nearly stopped (after a contact), it steers the heading whose first
second of sailing from rest, by the world's own velocity kernel, ends farthest from the shore.

A reset of the boat by the sim (a jump of more than ``reset_jump_m`` in one frame) puts the
target back to 0, unless the world resets boats to their start on boundary contact (then a
jump is a contact, and the target stays). ``reset()`` does the same explicitly.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numba
import numpy as np
from sail_sim.core import Course, WorldConfig, steady_state_polar
from sail_sim.core.kernels import P_DT, advance_velocity, distance_to_edges, first_crossing, point_in_polygon

LEFT, STRAIGHT, RIGHT = 0, 1, 2  # action indices, as sail_agent numbers them
TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class AutopilotConfig:
    """The scripted teacher's own constants (the world's come from WorldConfig)."""

    dead_zone_margin_deg: float = 8.0  # never head closer than dead zone + this to the wind
    lookahead_s: float = 2.5  # a heading is allowed if the boundary is this many seconds of sailing away...
    lookahead_margin_m: float = 6.0  # ...plus this
    tack_min_speed_mps: float = 2.5  # slower than this, turn away through downwind rather than through the wind
    switch_margin: float = 0.25  # other tack better by this fraction of the top polar speed: change tack anyway
    heading_deadband_deg: float = 0.5  # heading error below which the boat holds its course
    sweep_step_deg: float = 10.0  # planned turns are followed in chords of this many degrees
    path_straight_s: float = 1.5  # after a planned turn, this many seconds of sailing on must be clear...
    path_clearance_m: float = 3.0  # ...keeping this far from the boundary all along
    waypoint_offset_m: float = 15.0  # round an inward corner of the area this far inside it...
    waypoint_radius_m: float = 6.0  # ...and count a heading that passes this close as fetching the waypoint
    reset_jump_m: float = 5.0  # a jump larger than this in one frame is a reset by the sim
    escape_speed_mps: float = 1.0  # slower than this and within escape_distance_m of the boundary...
    escape_distance_m: float = 2.0  # ...the boat steers the heading that sails it clear soonest

    def __post_init__(self):
        for name in ("dead_zone_margin_deg", "lookahead_s", "lookahead_margin_m", "tack_min_speed_mps",
                     "switch_margin", "heading_deadband_deg", "reset_jump_m", "sweep_step_deg",
                     "escape_speed_mps", "escape_distance_m", "path_straight_s", "path_clearance_m",
                     "waypoint_offset_m", "waypoint_radius_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"AutopilotConfig.{name} must be finite and >= 0, got {value}")


@numba.njit(cache=True, inline="always")
def _wrap(a):
    return (a + math.pi) % TWO_PI - math.pi


@numba.njit(cache=True, inline="always")
def _polar_at(polar, alpha_rad):
    """Linear interpolation of the 1-deg polar table (index = degrees off the wind)."""
    d = min(180.0, abs(alpha_rad) * (180.0 / math.pi))
    k = min(179, int(d))
    f = d - k
    return polar[k] * (1.0 - f) + polar[k + 1] * f


@numba.njit(cache=True, inline="always")
def _free_distance(x, y, heading, boundary, reach):
    """Distance along the ray from (x, y) at ``heading`` to the boundary, or inf beyond ``reach``."""
    s = first_crossing(x, y, x + reach * math.cos(heading), y + reach * math.sin(heading), boundary)
    return s * reach if s <= 1.0 else np.inf


@numba.njit(cache=True)
def _turn_clearance(x, y, yaw, turn, radius, straight_m, boundary, step):
    """The least distance to the boundary along a turn by ``turn`` rad (signed, CCW positive) on a
    circle of ``radius`` m, in chords every ``step`` rad, then ``straight_m`` m on the final
    heading; -1 if that path crosses the boundary."""
    sign = 1.0 if turn >= 0.0 else -1.0
    cx = x - sign * radius * math.sin(yaw)
    cy = y + sign * radius * math.cos(yaw)
    n = int(abs(turn) / step) + 1
    px = x
    py = y
    least = distance_to_edges(x, y, boundary, 0, boundary.shape[0])
    heading = yaw
    for k in range(1, n + 1):
        heading = yaw + sign * min(abs(turn), k * step)
        nx = cx + sign * radius * math.sin(heading)
        ny = cy - sign * radius * math.cos(heading)
        if first_crossing(px, py, nx, ny, boundary) <= 1.0:
            return -1.0
        least = min(least, distance_to_edges(nx, ny, boundary, 0, boundary.shape[0]))
        px = nx
        py = ny
    ex = px + straight_m * math.cos(heading)
    ey = py + straight_m * math.sin(heading)
    if first_crossing(px, py, ex, ey, boundary) <= 1.0:
        return -1.0
    return min(least, distance_to_edges(ex, ey, boundary, 0, boundary.shape[0]))


ESCAPE_FRAMES = 40
ESCAPE_HEADINGS = 72


@numba.njit(cache=True)
def _escape_heading(x, y, wind_x, wind_y, alpha_min, wind_from, boundary, physics):
    """The heading, outside the dead zone, whose first second of sailing from rest (the world's own
    velocity kernel) ends farthest from the boundary without touching it; from rest the side force
    can push a boat sideways into the shore, so 'away from the shore' is not enough."""
    dt = physics[P_DT]
    best = -1.0
    best_heading = wind_from + math.pi
    for k in range(ESCAPE_HEADINGS):
        heading = k * (TWO_PI / ESCAPE_HEADINGS)
        if abs(_wrap(heading - wind_from)) < alpha_min:
            continue
        c = math.cos(heading)
        s = math.sin(heading)
        px = x
        py = y
        u = 0.0
        v = 0.0
        clear = True
        for _ in range(ESCAPE_FRAMES):
            u, v = advance_velocity(u, v, heading, wind_x, wind_y, physics)
            nx = px + dt * (c * u - s * v)
            ny = py + dt * (s * u + c * v)
            if first_crossing(px, py, nx, ny, boundary) <= 1.0:
                clear = False
                break
            px = nx
            py = ny
        if clear:
            d = distance_to_edges(px, py, boundary, 0, boundary.shape[0])
            if d > best:
                best = d
                best_heading = heading
    return best_heading


@numba.njit(cache=True, inline="always")
def _visible(x0, y0, x1, y1, boundary):
    return first_crossing(x0, y0, x1, y1, boundary) > 1.0


@numba.njit(cache=True)
def _route(x, y, aim_x, aim_y, waypoints, costs, boundary):
    """(x, y, via_waypoint): where to steer for now. The aim itself when the straight line to it
    stays inside the area; else the waypoint (set off the area's inward corners) that starts the
    shortest way round, ``costs`` holding each waypoint's shortest distance on to the aim."""
    if waypoints.shape[0] == 0 or _visible(x, y, aim_x, aim_y, boundary):
        return aim_x, aim_y, False
    best = np.inf
    bx = aim_x
    by = aim_y
    for n in range(waypoints.shape[0]):
        wx = waypoints[n, 0]
        wy = waypoints[n, 1]
        d = math.sqrt((wx - x) ** 2 + (wy - y) ** 2) + costs[n]
        if d < best and _visible(x, y, wx, wy, boundary):
            best = d
            bx = wx
            by = wy
    return bx, by, best < np.inf


@numba.njit(cache=True)
def _way_there(x, y, yaw, speed, vmg, heading, wind_from, radius, polar, boundary, params):
    """(signed turn, clearance) to reach ``heading``: on the circle of ``radius`` the boat turns on,
    then path_straight_s of sailing on. The short way, unless the long way is clear and the short
    one is not, or the short way would tack a boat slower than tack_min_speed through the wind."""
    if vmg == -np.inf:
        return 0.0, -1.0
    tack_min_speed = params[3]
    dead_zone = params[6]
    sweep_step = params[9]
    path_straight_s = params[12]
    path_clearance = params[13]
    straight = path_straight_s * max(speed, _polar_at(polar, _wrap(heading - wind_from)))
    short = _wrap(heading - yaw)
    c_short = _turn_clearance(x, y, yaw, short, radius, straight, boundary, sweep_step)
    to_wind = _wrap(wind_from - yaw)
    slow_tack = (speed < tack_min_speed and abs(to_wind) > dead_zone
                 and to_wind * short > 0.0 and abs(to_wind) < abs(short))
    if slow_tack or c_short < path_clearance:
        long = short - math.copysign(TWO_PI, short)
        c_long = _turn_clearance(x, y, yaw, long, radius, straight, boundary, sweep_step)
        if (slow_tack and c_long >= path_clearance) or (not slow_tack and c_long > c_short):
            return long, c_long
    return short, c_short


@numba.njit(cache=True)
def _decide(x, y, yaw, speed, wind_x, wind_y, aim_x, aim_y, side, polar, grid, boundary, target, params, physics,
            waypoints, waypoint_costs):
    """(action index, new tack, chosen heading) for one boat; see the module docstring."""
    alpha_min = params[0]
    lookahead_s = params[1]
    margin_m = params[2]
    switch_margin = params[4]
    deadband = params[5]
    top_speed = params[7]
    reach = params[8]  # longer than any ray inside the course
    escape_speed = params[10]
    escape_distance = params[11]
    path_clearance = params[13]
    max_yaw_rate = params[14]
    waypoint_radius = params[15]

    wind_from = math.atan2(-wind_y, -wind_x)
    aim_x, aim_y, via = _route(x, y, aim_x, aim_y, waypoints, waypoint_costs, boundary)
    beta = math.atan2(aim_y - y, aim_x - x)
    delta = _wrap(beta - wind_from)  # the target's bearing off the wind, signed
    step = math.pi / 180.0
    n_grid = grid.shape[1]
    best_vmg = np.full(2, -np.inf)  # per tack: 0 = wind on the starboard side (heading wind_from + alpha), 1 = port
    best_heading = np.zeros(2)
    # 1-2: the best allowed heading of each tack by velocity made good: candidates in order of
    # their VMG, each checked against the boundary until one is allowed (usually the first)
    n = n_grid + 1
    vmgs = np.empty(n)
    headings = np.empty(n)
    needs = np.empty(n)
    c0 = math.cos(wind_from - beta)
    s0 = math.sin(wind_from - beta)
    for si in range(2):
        s = 1.0 if si == 0 else -1.0
        for k in range(n_grid):  # cos(wind_from + s alpha - beta) from the tabulated cos, sin of alpha
            p = grid[1, k]
            headings[k] = wind_from + s * grid[0, k]
            needs[k] = lookahead_s * max(p, speed) + margin_m
            vmgs[k] = p * (grid[2, k] * c0 - s * grid[3, k] * s0)
        alpha = s * delta  # the exact bearing, when it lies on this tack outside the dead zone
        p = _polar_at(polar, alpha)
        headings[n_grid] = beta
        needs[n_grid] = lookahead_s * max(p, speed) + margin_m
        vmgs[n_grid] = p if alpha >= alpha_min else -np.inf
        for _ in range(n):
            k = np.argmax(vmgs)
            if vmgs[k] == -np.inf:
                break
            if _free_distance(x, y, headings[k], boundary, reach) >= needs[k]:
                best_vmg[si] = vmgs[k]
                best_heading[si] = headings[k]
                break
            vmgs[k] = -np.inf
    open_heading = yaw
    if best_vmg[0] == -np.inf and best_vmg[1] == -np.inf:  # boxed in: find the most open water
        open_distance = -1.0
        for k in range(360):
            heading = wind_from + k * step
            if abs(_wrap(heading - wind_from)) < alpha_min:
                continue
            free = _free_distance(x, y, heading, boundary, reach)
            if free > open_distance:
                open_distance = free
                open_heading = heading
    # the layline: does a tack's best heading meet the target before the boundary?
    fetches = np.zeros(2, dtype=np.bool_)
    for si in range(2):
        if best_vmg[si] > -np.inf:
            h = best_heading[si]
            ex = x + reach * math.cos(h)
            ey = y + reach * math.sin(h)
            if via:  # bound for a waypoint round a corner: fetching it means passing close by
                ahead = (aim_x - x) * math.cos(h) + (aim_y - y) * math.sin(h)
                off = abs((aim_y - y) * math.cos(h) - (aim_x - x) * math.sin(h))
                fetches[si] = ahead > 0.0 and off < waypoint_radius
            else:
                hit_target = first_crossing(x, y, ex, ey, target)
                fetches[si] = hit_target <= 1.0 and hit_target < first_crossing(x, y, ex, ey, boundary)
    # 3: tack or gybe with hysteresis; a tack needs a clear way to its heading (_way_there)
    radius = max(speed, _polar_at(polar, _wrap(yaw - wind_from))) / max_yaw_rate
    cur = side
    other = 1 - side
    turn_cur, clear_cur = _way_there(x, y, yaw, speed, best_vmg[cur], best_heading[cur], wind_from, radius, polar,
                                     boundary, params)
    cur_ok = clear_cur >= path_clearance
    wants_other = not cur_ok or (fetches[other] and not fetches[cur]) or \
        best_vmg[other] - best_vmg[cur] > switch_margin * top_speed
    turn = turn_cur
    if wants_other and best_vmg[other] > -np.inf:
        turn_other, clear_other = _way_there(x, y, yaw, speed, best_vmg[other], best_heading[other], wind_from,
                                             radius, polar, boundary, params)
        if clear_other >= path_clearance or (not cur_ok and clear_other > clear_cur) or best_vmg[cur] == -np.inf:
            cur = other
            turn = turn_other
    # 4: steer
    if speed < escape_speed and distance_to_edges(x, y, boundary, 0, boundary.shape[0]) < escape_distance:
        desired = _escape_heading(x, y, wind_x, wind_y, alpha_min, wind_from, boundary, physics)
        error = _wrap(desired - yaw)
    elif best_vmg[cur] > -np.inf:
        desired = best_heading[cur]
        error = turn
    else:
        desired = open_heading  # boxed in: steer for the most open water
        error = _wrap(desired - yaw)
    if error > deadband:
        action = 0
    elif error < -deadband:
        action = 2
    else:
        action = 1
    return action, cur, desired


@numba.njit(cache=True)
def _pole_of_polygon(verts, n_grid):
    """An interior point far from the outline (grid search): where the teacher aims inside a target."""
    x0 = verts[:, 0].min()
    x1 = verts[:, 0].max()
    y0 = verts[:, 1].min()
    y1 = verts[:, 1].max()
    best = -1.0
    bx = 0.5 * (x0 + x1)
    by = 0.5 * (y0 + y1)
    for i in range(n_grid + 1):
        for j in range(n_grid + 1):
            px = x0 + (x1 - x0) * i / n_grid
            py = y0 + (y1 - y0) * j / n_grid
            if point_in_polygon(px, py, verts, 0, verts.shape[0]):
                d = distance_to_edges(px, py, verts, 0, verts.shape[0])
                if d > best:
                    best = d
                    bx = px
                    by = py
    return bx, by


def _corner_waypoints(boundary: np.ndarray, aims: np.ndarray, offset_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Waypoints ``offset_m`` inside each inward (reflex) corner of the area, and (T, W) the
    shortest distance from each waypoint on to each target's aim point through the others
    (Floyd-Warshall over straight lines that stay inside the area)."""
    k = len(boundary)
    ccw = np.sum(boundary[:, 0] * np.roll(boundary[:, 1], -1) - np.roll(boundary[:, 0], -1) * boundary[:, 1]) > 0
    points = []
    for i in range(k):
        prev, here, nxt = boundary[i - 1], boundary[i], boundary[(i + 1) % k]
        e1 = (here - prev) / np.linalg.norm(here - prev)
        e2 = (nxt - here) / np.linalg.norm(nxt - here)
        turn = e1[0] * e2[1] - e1[1] * e2[0]
        if (turn < 0) != ccw or turn == 0:
            continue  # a convex corner (or none): the straight way never bends there
        inward = np.array([-e1[1] - e2[1], e1[0] + e2[0]]) * (1.0 if ccw else -1.0)  # sum of the inward normals
        point = here + offset_m * inward / np.linalg.norm(inward)
        if point_in_polygon(point[0], point[1], boundary, 0, k):
            points.append(point)
    waypoints = np.array(points, dtype=np.float64).reshape(-1, 2)
    nodes = np.concatenate([waypoints, aims])
    n = len(nodes)
    dist = np.full((n, n), np.inf)
    for a in range(n):
        dist[a, a] = 0.0
        for b in range(a + 1, n):
            if first_crossing(nodes[a, 0], nodes[a, 1], nodes[b, 0], nodes[b, 1], boundary) > 1.0:
                dist[a, b] = dist[b, a] = float(np.hypot(*(nodes[a] - nodes[b])))
    for m in range(n):
        dist = np.minimum(dist, dist[:, m:m + 1] + dist[m:m + 1, :])
    costs = np.ascontiguousarray(dist[len(waypoints):, :len(waypoints)])  # (T, W)
    return np.ascontiguousarray(waypoints), costs


class Autopilot:
    """The scripted tacking teacher of one boat; see the module docstring."""

    def __init__(self, course: Course, world_config: WorldConfig | None = None,
                 config: AutopilotConfig | None = None):
        self.course = course.validate()
        self.world_config = world_config or WorldConfig()
        self.config = config or AutopilotConfig()
        wc, c = self.world_config, self.config
        self.polar_mps = np.ascontiguousarray(steady_state_polar(wc, np.deg2rad(np.arange(181.0))))
        self.boundary = np.ascontiguousarray(self.course.boundary)
        self.targets = tuple(np.ascontiguousarray(t) for t in self.course.targets)
        self.aim_points = np.array([_pole_of_polygon(t, 40) for t in self.targets])
        self.waypoints, self.waypoint_costs = _corner_waypoints(self.boundary, self.aim_points, c.waypoint_offset_m)
        span = self.boundary.max(axis=0) - self.boundary.min(axis=0)
        self.params = np.array([
            math.radians(wc.dead_zone_half_angle_deg + c.dead_zone_margin_deg),
            c.lookahead_s,
            c.lookahead_margin_m,
            c.tack_min_speed_mps,
            c.switch_margin,
            math.radians(c.heading_deadband_deg),
            math.radians(wc.dead_zone_half_angle_deg),
            float(self.polar_mps.max()),
            2.0 * float(np.hypot(*span)) + 1.0,
            math.radians(c.sweep_step_deg),
            c.escape_speed_mps,
            c.escape_distance_m,
            c.path_straight_s,
            c.path_clearance_m,
            wc.max_yaw_rate_radps,
            c.waypoint_radius_m,
        ])
        self.physics = wc.physics_vector()
        # candidate angles off the wind, 1 deg apart from the dead zone's edge to dead downwind:
        # rows alpha (rad), polar speed (m/s), cos alpha, sin alpha
        alpha = np.minimum(math.pi, self.params[0] + np.deg2rad(np.arange(0.0, 181.0)))
        alpha = alpha[: int(np.searchsorted(alpha, math.pi)) + 1]
        speed = np.interp(np.rad2deg(alpha), np.arange(181.0), self.polar_mps)
        self.grid = np.ascontiguousarray(np.stack([alpha, speed, np.cos(alpha), np.sin(alpha)]))
        if not 0.0 < c.sweep_step_deg <= 90.0:
            raise ValueError(f"AutopilotConfig.sweep_step_deg must be in (0, 90], got {c.sweep_step_deg}")
        if self.params[0] >= math.pi:
            raise ValueError("the dead zone plus its margin leaves no heading to sail")
        self._resets_on_contact = wc.contact_resets_to_start
        rate = wc.max_yaw_rate_radps
        self.yaw_rates_radps = np.array([rate, 0.0, -rate])  # the commanded yaw rate of each action index
        self.yaw_rates_radps.setflags(write=False)
        self.reset()

    def reset(self) -> None:
        """Back to the first target, as after a reset of the boat by the sim."""
        self.target_index = 0
        self.side = 0
        self.desired_heading_rad = math.nan
        self._last_xy: tuple[float, float] | None = None

    def act(self, pose_xyyaw, velocity_body=None, true_wind_map=None) -> int:
        """The action index (0 left, 1 straight, 2 right) for this frame.

        Either ``act(pose_xyyaw (3,), velocity_body (2,), true_wind_map (2,))`` (what the
        node has from odom and /wind), or ``act(observation, boat_index)`` with a
        ``sail_sim.core.Observation`` (what the headless trainer has); both run the same code.
        """
        if true_wind_map is None:
            obs, b = pose_xyyaw, int(velocity_body)
            pose_xyyaw, velocity_body, true_wind_map = obs.pose[b], obs.velocity_body[b], obs.true_wind_map
        x, y, yaw = float(pose_xyyaw[0]), float(pose_xyyaw[1]), float(pose_xyyaw[2])
        last = self._last_xy
        if last is not None and not self._resets_on_contact and \
                (x - last[0]) ** 2 + (y - last[1]) ** 2 > self.config.reset_jump_m ** 2:
            self.reset()
        self._last_xy = (x, y)
        target = self.targets[self.target_index]
        if point_in_polygon(x, y, target, 0, target.shape[0]):  # the referee's test: entered the target
            self.target_index = (self.target_index + 1) % len(self.targets)
            target = self.targets[self.target_index]
        u, v = float(velocity_body[0]), float(velocity_body[1])
        aim = self.aim_points[self.target_index]
        action, self.side, self.desired_heading_rad = _decide(
            x, y, yaw, math.sqrt(u * u + v * v), float(true_wind_map[0]), float(true_wind_map[1]),
            aim[0], aim[1], self.side, self.polar_mps, self.grid, self.boundary, target, self.params, self.physics,
            self.waypoints, self.waypoint_costs[self.target_index])
        return action
