"""The scripted tacking teacher: sails the circuit the way a human sailor would, with the paper's three actions.

``Autopilot(course, world_config, config)`` drives one boat from what it can observe (pose, body
velocity, true wind) and the course; ``act`` returns the action index of this frame. The steps of
a decision (candidate headings, lookahead, tacking with hysteresis, the way there, corner
waypoints, the escape from the shore) are described in the package README. The numba kernels
read their inputs by name: typed records (``TUNING``, ``SITUATION``, ``GRID``, ``ROUTE``) and, inside
the kernels, the named tuples ``Chart`` and ``Candidates``.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import NamedTuple

import numba
import numpy as np
from sail_sim.core import Course, WorldConfig, steady_state_polar
from sail_sim.core.kernels import advance_velocity, distance_to_edges, first_crossing, point_in_polygon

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
    # Taking over a robot in trouble (sail_teleop.core.takeover): the shore across its bow nearer than this many
    # seconds of sailing, or than this many metres, within this angle of its bow; the teacher keeps it this long.
    takeover_lookahead_s: float = 4.0
    takeover_min_distance_m: float = 8.0
    takeover_ahead_deg: float = 45.0
    takeover_hold_s: float = 10.0
    takeover_no_progress_s: float = 10.0  # ...and takes over a robot that has not come this much nearer its target
    takeover_progress_m: float = 40.0  # within this long

    def __post_init__(self):
        for name in ("dead_zone_margin_deg", "lookahead_s", "lookahead_margin_m", "tack_min_speed_mps",
                     "switch_margin", "heading_deadband_deg", "reset_jump_m", "sweep_step_deg",
                     "escape_speed_mps", "escape_distance_m", "path_straight_s", "path_clearance_m",
                     "waypoint_offset_m", "waypoint_radius_m", "takeover_lookahead_s", "takeover_min_distance_m",
                     "takeover_ahead_deg", "takeover_hold_s", "takeover_no_progress_s",
                     "takeover_progress_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"AutopilotConfig.{name} must be finite and >= 0, got {value}")
        if not 0.0 < self.sweep_step_deg <= 90.0:
            raise ValueError(f"AutopilotConfig.sweep_step_deg must be in (0, 90], got {self.sweep_step_deg}")


class Tuning(NamedTuple):
    """The decision's constants, from the world's config and AutopilotConfig (``Autopilot.tuning``); the
    kernels read them as one ``TUNING`` record with the same field names."""

    alpha_min_rad: float  # the closest a heading may point to the wind: dead zone + margin
    lookahead_s: float
    lookahead_margin_m: float
    tack_min_speed_mps: float
    switch_margin: float
    deadband_rad: float
    dead_zone_rad: float
    top_speed_mps: float  # the polar's maximum
    reach_m: float  # longer than any ray inside the course
    sweep_step_rad: float
    escape_speed_mps: float
    escape_distance_m: float
    path_straight_s: float
    path_clearance_m: float
    max_yaw_rate_radps: float
    waypoint_radius_m: float


class Chart(NamedTuple):
    """The arrays the decision kernels read (built inside the kernel from its arguments)."""

    polar: np.ndarray  # (181,) steady speed (m/s) at 0..180 deg off the wind
    grid: np.ndarray  # (G,) GRID records: the candidate angles off the wind
    boundary: np.ndarray  # (K, 2) the navigable area
    routes: np.ndarray  # (W,) ROUTE records: the waypoints off the area's inward corners
    physics: np.ndarray  # WorldConfig.physics(), for sail_sim's velocity kernel


# Typed records (numpy structured dtypes) of the kernels' arguments, read by field name.
TUNING = np.dtype([(name, np.float64) for name in Tuning._fields])
SITUATION = np.dtype([
    ("x", np.float64), ("y", np.float64), ("yaw", np.float64),  # pose in map
    ("speed_mps", np.float64),  # through the water
    ("wind_x", np.float64), ("wind_y", np.float64),  # true wind in map (the direction it flows to), m/s
    ("aim_x", np.float64), ("aim_y", np.float64),  # the current target's aim point
    ("side", np.int64),  # the tack: 0 the wind on the starboard side, 1 port
])
GRID = np.dtype([("alpha_rad", np.float64), ("speed_mps", np.float64), ("cos_alpha", np.float64),
                 ("sin_alpha", np.float64)])
ROUTE = np.dtype([("x", np.float64), ("y", np.float64), ("cost_m", np.float64)])  # cost: on to the aim


class Candidates(NamedTuple):
    """Scratch rows of one tack's candidate headings."""

    vmg: np.ndarray
    heading: np.ndarray
    need: np.ndarray  # the free distance a heading needs ahead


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
def _escape_heading(boat, wind_from, alpha_min, boundary, physics):
    """The heading, outside the dead zone, whose first second of sailing from rest (the world's own
    velocity kernel) ends farthest from the boundary without touching it; from rest the side force
    can push a boat sideways into the shore, so 'away from the shore' is not enough."""
    x = boat.x
    y = boat.y
    dt = physics[0].dt_s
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
            u, v = advance_velocity(u, v, heading, boat.wind_x, boat.wind_y, physics)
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
def _route(x, y, aim_x, aim_y, routes, boundary):
    """(x, y, via_waypoint): where to steer for now. The aim itself when the straight line to it
    stays inside the area; else the waypoint (set off the area's inward corners) that starts the
    shortest way round, each route record holding its waypoint's shortest distance on to the aim."""
    if routes.shape[0] == 0 or _visible(x, y, aim_x, aim_y, boundary):
        return aim_x, aim_y, False
    best = np.inf
    bx = aim_x
    by = aim_y
    for n in range(routes.shape[0]):
        wx = routes[n].x
        wy = routes[n].y
        d = math.sqrt((wx - x) ** 2 + (wy - y) ** 2) + routes[n].cost_m
        if d < best and _visible(x, y, wx, wy, boundary):
            best = d
            bx = wx
            by = wy
    return bx, by, best < np.inf


@numba.njit(cache=True)
def _way_there(boat, vmg, heading, wind_from, radius, chart, tuning):
    """(signed turn, clearance) to reach ``heading``: on the circle of ``radius`` the boat turns on,
    then path_straight_s of sailing on. The short way, unless the long way is clear and the short
    one is not, or the short way would tack a boat slower than tack_min_speed through the wind."""
    if vmg == -np.inf:
        return 0.0, -1.0
    speed = boat.speed_mps
    yaw = boat.yaw
    clearance = tuning.path_clearance_m
    straight = tuning.path_straight_s * max(speed, _polar_at(chart.polar, _wrap(heading - wind_from)))
    short = _wrap(heading - yaw)
    c_short = _turn_clearance(boat.x, boat.y, yaw, short, radius, straight, chart.boundary, tuning.sweep_step_rad)
    to_wind = _wrap(wind_from - yaw)
    slow_tack = (speed < tuning.tack_min_speed_mps and abs(to_wind) > tuning.dead_zone_rad
                 and to_wind * short > 0.0 and abs(to_wind) < abs(short))
    if slow_tack or c_short < clearance:
        long = short - math.copysign(TWO_PI, short)
        c_long = _turn_clearance(boat.x, boat.y, yaw, long, radius, straight, chart.boundary, tuning.sweep_step_rad)
        if (slow_tack and c_long >= clearance) or (not slow_tack and c_long > c_short):
            return long, c_long
    return short, c_short


@numba.njit(cache=True)
def _fill_candidates(boat, s, wind_from, beta, chart, tuning, cand):
    """One tack's candidates (s = 1: headings wind_from + alpha, the wind on the starboard side;
    s = -1: port): the grid's angles off the wind, and the exact bearing ``beta`` to the aim when it
    lies on this tack outside the dead zone; each with its VMG toward ``beta`` and the free distance
    it needs ahead."""
    grid = chart.grid
    n_grid = grid.shape[0]
    c0 = math.cos(wind_from - beta)
    s0 = math.sin(wind_from - beta)
    for k in range(n_grid):  # cos(wind_from + s alpha - beta) from the tabulated cos, sin of alpha
        g = grid[k]
        p = g.speed_mps
        cand.heading[k] = wind_from + s * g.alpha_rad
        cand.need[k] = tuning.lookahead_s * max(p, boat.speed_mps) + tuning.lookahead_margin_m
        cand.vmg[k] = p * (g.cos_alpha * c0 - s * g.sin_alpha * s0)
    alpha = s * _wrap(beta - wind_from)
    p = _polar_at(chart.polar, alpha)
    cand.heading[n_grid] = beta
    cand.need[n_grid] = tuning.lookahead_s * max(p, boat.speed_mps) + tuning.lookahead_margin_m
    cand.vmg[n_grid] = p if alpha >= tuning.alpha_min_rad else -np.inf


@numba.njit(cache=True)
def _first_allowed(boat, cand, boundary, reach):
    """The index of the best-VMG candidate with the free distance it needs ahead, or -1: candidates
    in order of VMG, each checked against the boundary until one is allowed (usually the first)."""
    for _ in range(cand.vmg.shape[0]):
        k = np.argmax(cand.vmg)
        if cand.vmg[k] == -np.inf:
            return -1
        if _free_distance(boat.x, boat.y, cand.heading[k], boundary, reach) >= cand.need[k]:
            return k
        cand.vmg[k] = -np.inf
    return -1


@numba.njit(cache=True)
def _best_headings(boat, wind_from, beta, chart, tuning):
    """Steps 1-2: per tack (0: the wind on the starboard side, 1: port) the best allowed heading by
    velocity made good toward ``beta``, and that VMG (-inf: the tack has no allowed heading)."""
    best_vmg = np.full(2, -np.inf)
    best_heading = np.zeros(2)
    n = chart.grid.shape[0] + 1
    cand = Candidates(np.empty(n), np.empty(n), np.empty(n))
    for si in range(2):
        _fill_candidates(boat, 1.0 if si == 0 else -1.0, wind_from, beta, chart, tuning, cand)
        k = _first_allowed(boat, cand, chart.boundary, tuning.reach_m)
        if k >= 0:
            best_vmg[si] = cand.vmg[k]
            best_heading[si] = cand.heading[k]
    return best_vmg, best_heading


@numba.njit(cache=True)
def _fetches(boat, aim, best_vmg, best_heading, target, boundary, tuning):
    """The layline: per tack, does its best heading meet the target before the boundary? Bound for a
    waypoint round a corner (``aim`` = x, y, via_waypoint), fetching it means passing close by."""
    aim_x, aim_y, via = aim
    x = boat.x
    y = boat.y
    reach = tuning.reach_m
    fetches = np.zeros(2, dtype=np.bool_)
    for si in range(2):
        if best_vmg[si] > -np.inf:
            h = best_heading[si]
            ex = x + reach * math.cos(h)
            ey = y + reach * math.sin(h)
            if via:
                ahead = (aim_x - x) * math.cos(h) + (aim_y - y) * math.sin(h)
                off = abs((aim_y - y) * math.cos(h) - (aim_x - x) * math.sin(h))
                fetches[si] = ahead > 0.0 and off < tuning.waypoint_radius_m
            else:
                hit_target = first_crossing(x, y, ex, ey, target)
                fetches[si] = hit_target <= 1.0 and hit_target < first_crossing(x, y, ex, ey, boundary)
    return fetches


@numba.njit(cache=True)
def _choose_tack(boat, side, wind_from, best_vmg, best_heading, fetches, chart, tuning):
    """Step 3, (tack, signed turn): stay on tack ``side`` unless the other fetches and this one does
    not, this one is blocked (no clear way to its heading), or the other is better by switch_margin."""
    radius = max(boat.speed_mps, _polar_at(chart.polar, _wrap(boat.yaw - wind_from))) / tuning.max_yaw_rate_radps
    cur = side
    other = 1 - side
    turn, clear_cur = _way_there(boat, best_vmg[cur], best_heading[cur], wind_from, radius, chart, tuning)
    cur_ok = clear_cur >= tuning.path_clearance_m
    wants_other = not cur_ok or (fetches[other] and not fetches[cur]) or \
        best_vmg[other] - best_vmg[cur] > tuning.switch_margin * tuning.top_speed_mps
    if wants_other and best_vmg[other] > -np.inf:
        turn_other, clear_other = _way_there(boat, best_vmg[other], best_heading[other], wind_from, radius, chart,
                                             tuning)
        if clear_other >= tuning.path_clearance_m or (not cur_ok and clear_other > clear_cur) or \
                best_vmg[cur] == -np.inf:
            return other, turn_other
    return cur, turn


@numba.njit(cache=True)
def _open_heading(boat, wind_from, boundary, tuning):
    """Boxed in (no allowed heading on either tack): the heading outside the dead zone with the most
    free water ahead, every degree (the current heading if none is outside it)."""
    open_heading = boat.yaw
    open_distance = -1.0
    step = math.pi / 180.0
    for k in range(360):
        heading = wind_from + k * step
        if abs(_wrap(heading - wind_from)) < tuning.alpha_min_rad:
            continue
        free = _free_distance(boat.x, boat.y, heading, boundary, tuning.reach_m)
        if free > open_distance:
            open_distance = free
            open_heading = heading
    return open_heading


@numba.njit(cache=True)
def _steer(boat, wind_from, cur, turn, best_vmg, best_heading, chart, tuning):
    """Step 4, (action index, desired heading): escape the shore when stopped against it, else turn
    by ``turn`` toward the tack's heading, or, boxed in, toward the most open water."""
    boundary = chart.boundary
    if boat.speed_mps < tuning.escape_speed_mps and \
            distance_to_edges(boat.x, boat.y, boundary, 0, boundary.shape[0]) < tuning.escape_distance_m:
        desired = _escape_heading(boat, wind_from, tuning.alpha_min_rad, boundary, chart.physics)
        error = _wrap(desired - boat.yaw)
    elif best_vmg[cur] > -np.inf:
        desired = best_heading[cur]
        error = turn
    else:
        desired = _open_heading(boat, wind_from, boundary, tuning)
        error = _wrap(desired - boat.yaw)
    if error > tuning.deadband_rad:
        return LEFT, desired
    if error < -tuning.deadband_rad:
        return RIGHT, desired
    return STRAIGHT, desired


@numba.njit(cache=True)
def _decide(situation, tuning, target, routes, polar, grid, boundary, physics):
    """(action index, new tack, chosen heading) for one boat: ``situation`` and ``tuning`` are
    one-record arrays (SITUATION, TUNING); the steps are in the package README."""
    boat = situation[0]
    t = tuning[0]
    chart = Chart(polar, grid, boundary, routes, physics)
    wind_from = math.atan2(-boat.wind_y, -boat.wind_x)
    aim = _route(boat.x, boat.y, boat.aim_x, boat.aim_y, routes, boundary)
    beta = math.atan2(aim[1] - boat.y, aim[0] - boat.x)
    best_vmg, best_heading = _best_headings(boat, wind_from, beta, chart, t)
    fetches = _fetches(boat, aim, best_vmg, best_heading, target, boundary, t)
    cur, turn = _choose_tack(boat, boat.side, wind_from, best_vmg, best_heading, fetches, chart, t)
    action, desired = _steer(boat, wind_from, cur, turn, best_vmg, best_heading, chart, t)
    return action, cur, desired


# Columns of the teachers' integer memory in ``act_runs``: the current target, the tack, whether a last
# position is known.
M_TARGET, M_SIDE, M_HAS_LAST = range(3)


@numba.njit(cache=True, inline="always")
def _same_float(a, b):
    """a and b are the same number: equal with the same sign, or both NaN."""
    return (a == b and math.copysign(1.0, a) == math.copysign(1.0, b)) or (a != a and b != b)


@numba.njit(cache=True)
def _same_floats(a, b):
    for i in range(a.shape[0]):
        if not _same_float(a[i], b[i]):
            return False
    return True


@numba.njit(cache=True)
def _same_ints(a, b):
    for i in range(a.shape[0]):
        if a[i] != b[i]:
            return False
    return True


@numba.njit(cache=True)
def _alike_teachers(state, teacher_rows, winds, memory, headings, last_xy):
    """Per run, an earlier run whose teacher has all the same inputs this frame (state row, wind and memory),
    or -1."""
    n = teacher_rows.shape[0]
    alike = np.full(n, -1, dtype=np.int64)
    for r in range(n):
        for q in range(r):
            if alike[q] < 0 and _same_floats(state[teacher_rows[q]], state[teacher_rows[r]]) and \
                    _same_floats(winds[q], winds[r]) and _same_ints(memory[q], memory[r]) and \
                    _same_float(headings[q], headings[r]) and _same_floats(last_xy[q], last_xy[r]):
                alike[r] = q
                break
    return alike


@numba.njit(cache=True)
def act_runs(state, teacher_rows, winds, memory, headings, last_xy, situation, tuning, targets, routes, aims,  # noqa: PLR0913
             polar, grid, boundary, physics, reset_jump_m, resets_on_contact, actions):
    # (Arrays as arguments, not packed: a tuple of arrays costs a per-frame kernel call twice the dispatch.)
    """``Autopilot.act`` of one teacher boat per run, all on one course: run r's boat is row teacher_rows[r] of
    the sim's stacked ``state`` (x, y, yaw, surge, sway), its wind winds[r], its memory row r (``M_*``
    columns; headings[r] and last_xy[r] the rest); its action goes into actions[teacher_rows[r]].
    ``situation`` is scratch of one SITUATION record per run. Each run's numbers are those of ``act``: a teacher
    whose inputs are an earlier run's, bit for bit (the runs of one grid sail the same teacher's rounds), takes
    that run's outcome instead of computing it again."""
    n_targets = len(targets)
    alike = _alike_teachers(state, teacher_rows, winds, memory, headings, last_xy)
    for r in range(teacher_rows.shape[0]):
        b = teacher_rows[r]
        q = alike[r]
        if q >= 0:
            memory[r, :] = memory[q, :]
            headings[r] = headings[q]
            last_xy[r, :] = last_xy[q, :]
            actions[b] = actions[teacher_rows[q]]
            continue
        x = state[b, 0]
        y = state[b, 1]
        if memory[r, M_HAS_LAST] and not resets_on_contact and \
                (x - last_xy[r, 0]) ** 2 + (y - last_xy[r, 1]) ** 2 > reset_jump_m ** 2:
            memory[r, M_TARGET] = 0  # a jump: the sim reset the boat (Autopilot.reset)
            memory[r, M_SIDE] = 0
            headings[r] = math.nan
        last_xy[r, 0] = x
        last_xy[r, 1] = y
        memory[r, M_HAS_LAST] = 1
        i = memory[r, M_TARGET]
        target = targets[i]
        if point_in_polygon(x, y, target, 0, target.shape[0]):
            i = (i + 1) % n_targets
            memory[r, M_TARGET] = i
        u = state[b, 3]
        v = state[b, 4]
        here = situation[r]
        here.x = x
        here.y = y
        here.yaw = state[b, 2]
        here.speed_mps = math.sqrt(u * u + v * v)
        here.wind_x = winds[r, 0]
        here.wind_y = winds[r, 1]
        here.aim_x = aims[i, 0]
        here.aim_y = aims[i, 1]
        here.side = memory[r, M_SIDE]
        action, side, desired = _decide(situation[r:r + 1], tuning, targets[i], routes[i], polar, grid, boundary,
                                        physics)
        memory[r, M_SIDE] = side
        headings[r] = desired
        actions[b] = action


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


def _tuning(wc: WorldConfig, c: AutopilotConfig, polar_mps: np.ndarray, boundary: np.ndarray) -> Tuning:
    span = boundary.max(axis=0) - boundary.min(axis=0)
    values = dict(
        alpha_min_rad=math.radians(wc.dead_zone_half_angle_deg + c.dead_zone_margin_deg),
        lookahead_s=c.lookahead_s,
        lookahead_margin_m=c.lookahead_margin_m,
        tack_min_speed_mps=c.tack_min_speed_mps,
        switch_margin=c.switch_margin,
        deadband_rad=math.radians(c.heading_deadband_deg),
        dead_zone_rad=math.radians(wc.dead_zone_half_angle_deg),
        top_speed_mps=polar_mps.max(),
        reach_m=2.0 * float(np.hypot(*span)) + 1.0,
        sweep_step_rad=math.radians(c.sweep_step_deg),
        escape_speed_mps=c.escape_speed_mps,
        escape_distance_m=c.escape_distance_m,
        path_straight_s=c.path_straight_s,
        path_clearance_m=c.path_clearance_m,
        max_yaw_rate_radps=wc.max_yaw_rate_radps,
        waypoint_radius_m=c.waypoint_radius_m,
    )
    return Tuning(**{name: float(value) for name, value in values.items()})


def _candidate_grid(alpha_min_rad: float, polar_mps: np.ndarray) -> np.ndarray:
    """GRID records of the candidate angles off the wind, 1 deg apart from the dead zone's edge to dead downwind."""
    alpha = np.minimum(math.pi, alpha_min_rad + np.deg2rad(np.arange(0.0, 181.0)))
    alpha = alpha[: int(np.searchsorted(alpha, math.pi)) + 1]
    grid = np.empty(alpha.shape, GRID)
    grid["alpha_rad"] = alpha
    grid["speed_mps"] = np.interp(np.rad2deg(alpha), np.arange(181.0), polar_mps)
    grid["cos_alpha"] = np.cos(alpha)
    grid["sin_alpha"] = np.sin(alpha)
    return grid


def _routes(waypoints: np.ndarray, costs: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per target, ROUTE records of the waypoints with each one's shortest distance on to that target's aim."""
    routes = []
    for row in costs:
        table = np.empty(len(waypoints), ROUTE)
        table["x"], table["y"], table["cost_m"] = waypoints[:, 0], waypoints[:, 1], row
        routes.append(table)
    return tuple(routes)


class Autopilot:
    """The scripted tacking teacher of one boat (the package README describes its decisions)."""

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
        self.tuning = _tuning(wc, c, self.polar_mps, self.boundary)
        if self.tuning.alpha_min_rad >= math.pi:
            raise ValueError("the dead zone plus its margin leaves no heading to sail")
        self._tuning = np.array([tuple(self.tuning)], TUNING)
        self._grid = _candidate_grid(self.tuning.alpha_min_rad, self.polar_mps)
        self._routes = _routes(self.waypoints, self.waypoint_costs)
        self._physics = wc.physics()
        self._situation = np.zeros(1, SITUATION)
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

    def state(self) -> dict:
        """What the teacher remembers between frames, as JSON values (``restore`` takes them back)."""
        heading = self.desired_heading_rad
        return {"target_index": self.target_index, "side": self.side,
                "desired_heading_rad": None if math.isnan(heading) else heading,
                "last_xy": None if self._last_xy is None else list(self._last_xy)}

    def restore(self, state: dict) -> None:
        """Undo ``state()``; the caller has checked the values (a target of the course, a side 0 or 1, finite)."""
        self.target_index = int(state["target_index"])
        self.side = int(state["side"])
        heading = state["desired_heading_rad"]
        self.desired_heading_rad = math.nan if heading is None else float(heading)
        last = state["last_xy"]
        self._last_xy = None if last is None else (float(last[0]), float(last[1]))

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
        self._follow_target(x, y)
        u, v = float(velocity_body[0]), float(velocity_body[1])
        aim = self.aim_points[self.target_index]
        self._situation[0] = (x, y, yaw, math.sqrt(u * u + v * v), float(true_wind_map[0]), float(true_wind_map[1]),
                              aim[0], aim[1], self.side)
        i = self.target_index
        action, self.side, self.desired_heading_rad = _decide(
            self._situation, self._tuning, self.targets[i], self._routes[i], self.polar_mps, self._grid, self.boundary,
            self._physics)
        return action

    def _follow_target(self, x: float, y: float) -> None:
        """Back to target 0 after a jump (a reset by the sim); on to the next once inside the current one."""
        last = self._last_xy
        if last is not None and not self._resets_on_contact and \
                (x - last[0]) ** 2 + (y - last[1]) ** 2 > self.config.reset_jump_m ** 2:
            self.reset()
        self._last_xy = (x, y)
        target = self.targets[self.target_index]
        if point_in_polygon(x, y, target, 0, target.shape[0]):  # the referee's test: entered the target
            self.target_index = (self.target_index + 1) % len(self.targets)
