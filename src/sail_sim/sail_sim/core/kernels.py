"""Numba kernels of the world: boat physics, referee, exact ray casting, point-in-polygon.

Everything per frame for all boats happens in two calls (``step_kernel``, ``observe_kernel``)
so that the Python overhead per frame stays a few microseconds. Polygons are (K, 2) vertex
arrays, implicitly closed; several polygons are packed as one vertex array plus offsets (the
course's: 0 the boundary, 1 + k target k). The world's constants come as ``physics``, a (1,)
array of one ``config.PHYSICS_DTYPE`` record read by field name (an array dispatches much
faster than a tuple of the same values). The per-boat loops call helpers of scalars and records
only: every array argument of a call costs its reference counting, per boat.
"""

from __future__ import annotations

import math

import numba
import numpy as np

# float state columns per boat: position (m), heading (rad), body velocity (m/s), applied yaw rate (rad/s)
S_X, S_Y, S_YAW, S_U, S_V, S_YAW_RATE = range(6)
N_STATE = 6
# integer state columns per boat
I_TARGET, I_ANCHORED, I_STALL_LATCHED, I_CONTACT_LATCHED, I_ROUNDS = range(5)
N_ISTATE = 5
# event rows
E_TARGET, E_ROUND, E_BOUNDARY, E_STALL = range(4)
N_EVENTS = 4

TWO_PI = 2.0 * math.pi


def ray_directions(n_rays: int) -> np.ndarray:
    """(2, n_rays): cos and sin of each ray's angle from the bow, ray j at j * 360 / n_rays deg CCW."""
    angles = np.deg2rad(np.arange(n_rays) * (360.0 / n_rays))
    return np.ascontiguousarray(np.stack([np.cos(angles), np.sin(angles)]))


@numba.njit(cache=True, inline="always")
def wrap_angle(a):
    """An angle in [-pi, pi)."""
    return (a + math.pi) % TWO_PI - math.pi


@numba.njit(cache=True)
def apparent_wind_body(u, v, yaw, wind_x, wind_y):
    """The air's velocity relative to the boat, in the body frame (m/s)."""
    c = math.cos(yaw)
    s = math.sin(yaw)
    return c * wind_x + s * wind_y - u, -s * wind_x + c * wind_y - v


@numba.njit(cache=True)
def advance_velocity(u, v, yaw, wind_x, wind_y, physics):
    """One frame of surge and sway, semi-implicit in the quadratic drag (stable at any dt).

    Sail trimmed at half the apparent-wind angle phi: drive c W^2 (1 - cos phi), side force
    c W^2 sin phi to leeward. With f = -apparent wind (where the air comes from) in the body
    frame, W cos phi = f_x and W sin phi = f_y, so no trigonometry is needed.
    """
    p = physics[0]
    aw_x, aw_y = apparent_wind_body(u, v, yaw, wind_x, wind_y)
    w = math.sqrt(aw_x * aw_x + aw_y * aw_y)
    drive = p.sail_coeff_n_per_mps2 * w * (w + aw_x)
    side = p.sail_coeff_n_per_mps2 * w * aw_y
    dt_per_m = p.dt_s / p.boat_mass_kg
    u_new = (u + dt_per_m * drive) / (1.0 + dt_per_m * p.surge_drag_coeff_n_per_mps2 * abs(u))
    v_new = (v + dt_per_m * side) / (1.0 + dt_per_m * p.sway_drag_coeff_n_per_mps2 * abs(v))
    return u_new, v_new


@numba.njit(cache=True)
def point_in_polygon(x, y, verts, start, end):
    """Even-odd rule: is (x, y) inside the polygon verts[start:end]?"""
    inside = False
    j = end - 1
    for i in range(start, end):
        xi = verts[i, 0]
        yi = verts[i, 1]
        xj = verts[j, 0]
        yj = verts[j, 1]
        if (yi > y) != (yj > y):
            x_cross = xi + (y - yi) * (xj - xi) / (yj - yi)
            if x < x_cross:
                inside = not inside
        j = i
    return inside


@numba.njit(cache=True)
def points_in_polygons(xy, polygon_index, verts, offsets, out):
    """out[n] = point xy[n] inside packed polygon polygon_index[n]."""
    for n in range(xy.shape[0]):
        k = polygon_index[n]
        out[n] = point_in_polygon(xy[n, 0], xy[n, 1], verts, offsets[k], offsets[k + 1])


@numba.njit(cache=True)
def distance_to_edges(x, y, verts, start, end):
    """Shortest distance from (x, y) to the outline of the polygon verts[start:end]."""
    best = np.inf
    j = end - 1
    for i in range(start, end):
        ax = verts[j, 0]
        ay = verts[j, 1]
        ex = verts[i, 0] - ax
        ey = verts[i, 1] - ay
        length2 = ex * ex + ey * ey
        t = ((x - ax) * ex + (y - ay) * ey) / length2 if length2 > 0.0 else 0.0
        t = min(1.0, max(0.0, t))
        dx = ax + t * ex - x
        dy = ay + t * ey - y
        d = math.sqrt(dx * dx + dy * dy)
        if d < best:
            best = d
        j = i
    return best


@numba.njit(cache=True)
def first_crossing(x0, y0, x1, y1, verts):
    """Smallest fraction s in [0, 1] of the move (x0, y0) -> (x1, y1) at which it meets an edge, else 2."""
    best = 2.0
    mx = x1 - x0
    my = y1 - y0
    k = verts.shape[0]
    j = k - 1
    for i in range(k):
        ax = verts[j, 0]
        ay = verts[j, 1]
        ex = verts[i, 0] - ax
        ey = verts[i, 1] - ay
        denom = mx * ey - my * ex
        if denom != 0.0:
            qx = ax - x0
            qy = ay - y0
            s = (qx * ey - qy * ex) / denom  # along the move
            r = (qx * my - qy * mx) / denom  # along the edge
            if 0.0 <= s <= 1.0 and 0.0 <= r <= 1.0 and s < best:
                best = s
        j = i
    return best


@numba.njit(cache=True, error_model="numpy")
def cast_polygon(px, py, yaw, polygon, out, rays, bearing):
    """Exact ranges from (px, py) along the body-frame rays ``rays`` (2, R) to the polygon's outline.

    Each edge is tested only against the rays inside the angular span it covers seen from the
    boat; out[j] stays +inf where no edge is hit. ``bearing`` is scratch (>= K).
    """
    n_rays = out.shape[0]
    rays_per_deg = n_rays / 360.0
    half_turn = 0.5 * n_rays
    for j in range(n_rays):
        out[j] = np.inf
    n = polygon.shape[0]
    for i in range(n):
        a = math.atan2(polygon[i, 1] - py, polygon[i, 0] - px) - yaw
        bearing[i] = (math.degrees(a) % 360.0) * rays_per_deg  # in rays from the bow
    c = math.cos(yaw)
    s = math.sin(yaw)
    for i in range(n):
        ib = (i + 1) % n
        ax = polygon[i, 0]
        ay = polygon[i, 1]
        ex = polygon[ib, 0] - ax
        ey = polygon[ib, 1] - ay
        qcross = (ax - px) * ey - (ay - py) * ex  # cross(a - p, e)
        da = bearing[i]
        delta = bearing[ib] - da
        if delta > half_turn:
            delta -= n_rays
        elif delta < -half_turn:
            delta += n_rays
        lo = da
        if delta < 0.0:
            lo = da + delta
            delta = -delta
        first = math.ceil(lo)
        end = math.floor(lo + delta) + 1
        # lo is above -half a turn and a span below half a turn: one wrap at most, either way
        edge = (ex, ey, qcross)
        _hit_rays(out, rays, c, s, edge, max(first, -n_rays) + n_rays, min(end, 0) + n_rays)
        _hit_rays(out, rays, c, s, edge, max(first, 0), min(end, n_rays))
        _hit_rays(out, rays, c, s, edge, max(first, n_rays) - n_rays, min(end, 2 * n_rays) - n_rays)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _hit_rays(out, rays, c, s, edge, start, stop):
    """The rays start..stop - 1 (body frame, turned by the heading's cos c and sin s) against one edge
    ``edge`` = (e_x, e_y, cross(a - p, e)) seen from a point p: out[j] lowered to the range t where the ray
    meets the edge at t >= 0.
    A ray parallel to the edge (denominator 0) gives an infinite or NaN t, which lowers nothing: no branch,
    so the loop vectorises."""
    ex, ey, qcross = edge
    for j in range(np.uint64(max(start, 0)), np.uint64(max(stop, start, 0))):
        dx = c * rays[0, j] - s * rays[1, j]
        dy = s * rays[0, j] + c * rays[1, j]
        t = qcross / (dx * ey - dy * ex)
        current = out[j]
        out[j] = t if 0.0 <= t < current else current


@numba.njit(cache=True, error_model="numpy", inline="always")
def _observe_boat(b, k, boats, course, wind, rays, out, bearing):
    """Boat b's two scans (ranges[0, k] to its current target, ranges[1, k] to the boundary) and apparent wind
    (row k); ``boats`` is (state, istate), ``course`` (polygons, offsets, boundary), ``wind`` the true wind (x, y),
    ``out`` (ranges, apparent_wind)."""
    state, istate = boats
    wind_x, wind_y = wind
    polygons, offsets, boundary = course
    ranges, apparent_wind = out
    x = state[b, S_X]
    y = state[b, S_Y]
    yaw = state[b, S_YAW]
    aw_x, aw_y = apparent_wind_body(state[b, S_U], state[b, S_V], yaw, wind_x, wind_y)
    apparent_wind[k, 0] = aw_x
    apparent_wind[k, 1] = aw_y
    cast_polygon(x, y, yaw, boundary, ranges[1, k], rays, bearing)
    t = istate[b, I_TARGET] + 1
    if point_in_polygon(x, y, polygons, offsets[t], offsets[t + 1]):
        ranges[0, k, :] = 0.0  # inside the area: it is at distance 0 in every direction
    else:
        cast_polygon(x, y, yaw, polygons[offsets[t]:offsets[t + 1]], ranges[0, k], rays, bearing)


@numba.njit(cache=True, error_model="numpy")
def observe_kernel(state, istate, polygons, offsets, wind, rays, ranges, apparent_wind):
    """Both scans of every boat, ranges[0] (B, R) to its current target and ranges[1] to the boundary,
    and its apparent wind (B, 2)."""
    course = (polygons, offsets, polygons[offsets[0]:offsets[1]])
    bearing = np.empty(polygons.shape[0])
    for b in range(state.shape[0]):
        _observe_boat(b, b, (state, istate), course, (wind[0], wind[1]), rays, (ranges, apparent_wind), bearing)


@numba.njit(cache=True, error_model="numpy")
def observe_runs_kernel(rows, state, istate, polygons, offsets, winds, rays, ranges, apparent_wind):  # noqa: PLR0913
    """``observe_kernel`` of the boats ``rows`` of several worlds on one course, their boats stacked run after run
    (boat b of run b // (N / K) for N boats and K = len(winds)), run r in the true wind winds[r]: boat rows[k]'s
    scans into ranges[:, k] and its apparent wind into apparent_wind[k], its numbers those of its world alone."""
    course = (polygons, offsets, polygons[offsets[0]:offsets[1]])
    bearing = np.empty(polygons.shape[0])
    boats_per_run = state.shape[0] // winds.shape[0]
    for k in range(rows.shape[0]):
        b = rows[k]
        r = b // boats_per_run
        _observe_boat(b, k, (state, istate), course, (winds[r, 0], winds[r, 1]), rays, (ranges, apparent_wind),
                      bearing)


@numba.njit(cache=True)
def _put_back(x0, y0, x1, y1, hit, margin_m):
    """The point margin_m back along the move (x0, y0) -> (x1, y1) from where it met the boundary
    (at the fraction ``hit`` of it), but not behind its start."""
    length = math.sqrt((x1 - x0) ** 2 + (y1 - y0) ** 2)
    back = max(0.0, hit - margin_m / length)
    return x0 + back * (x1 - x0), y0 + back * (y1 - y0)


@numba.njit(cache=True)
def _stalled(yaw, u, v, wind_from, p):
    """Heading within the dead zone (of the direction the wind blows from) below the stall speed."""
    in_dead_zone = abs(wrap_angle(yaw - wind_from)) <= p.dead_zone_half_angle_rad
    return in_dead_zone and math.sqrt(u * u + v * v) < p.stall_speed_mps


@numba.njit(cache=True)
def _next_target(istate, b, n_targets, events):
    """Boat b has entered its current target: the next one is current (a round after the last one)."""
    k = istate[b, I_TARGET]
    events[E_TARGET, b] = True
    if k == n_targets - 1:
        events[E_ROUND, b] = True
        istate[b, I_ROUNDS] += 1
    istate[b, I_TARGET] = (k + 1) % n_targets


@numba.njit(cache=True, inline="always")
def referee_frame(istate, b, contact, sailed, polygons, offsets, p, events):
    """The referee of one boat's frame: its reward, its events (events[:, b]) and its latches and target
    (istate[b]). ``contact``: the frame's move met the boundary; ``sailed``: the boat's x, y, yaw, surge u and
    sway v after the frame and the direction the true wind blew from during it. An anchored boat is held:
    reward 0, no events, latches unchanged. The sim's step and ``referee_kernel`` (a boat observed from
    outside) both call this, so there is one referee."""
    if istate[b, I_ANCHORED]:
        return 0.0
    x, y, yaw, u, v, wind_from = sailed
    contact_counted = False
    if contact:
        contact_counted = p.contact_resets_to_start or istate[b, I_CONTACT_LATCHED] == 0
        istate[b, I_CONTACT_LATCHED] = 0 if p.contact_resets_to_start else 1
    elif istate[b, I_CONTACT_LATCHED] and distance_to_edges(x, y, polygons, offsets[0], offsets[1]) > \
            p.contact_rearm_distance_m:
        istate[b, I_CONTACT_LATCHED] = 0
    # The stall latch follows the stall state every frame, even when a contact outranks it.
    stalled = _stalled(yaw, u, v, wind_from, p)
    stall_counted = stalled and istate[b, I_STALL_LATCHED] == 0
    istate[b, I_STALL_LATCHED] = 1 if stalled else 0
    k = istate[b, I_TARGET] + 1  # its polygon
    if contact_counted:
        events[E_BOUNDARY, b] = True
        return p.reward_boundary
    if stall_counted:
        events[E_STALL, b] = True
        return p.reward_stall
    if not contact and point_in_polygon(x, y, polygons, offsets[k], offsets[k + 1]):
        _next_target(istate, b, offsets.shape[0] - 2, events)
        return p.reward_target
    return p.reward_step


@numba.njit(cache=True, inline="always")
def _step_boat(b, boats, rate_cmd, course, physics, wind, events):
    """Advance boat b one frame (its command finite); its reward. ``boats`` is (state, istate, starts), ``course``
    (polygons, offsets, boundary), ``wind`` (x, y, the direction it blows from)."""
    state, istate, starts = boats
    polygons, offsets, boundary = course
    wind_x, wind_y, wind_from = wind
    p = physics[0]
    if istate[b, I_ANCHORED]:  # held: no motion, and from the referee no reward and no events
        state[b, S_U] = state[b, S_V] = state[b, S_YAW_RATE] = 0.0
        return referee_frame(istate, b, False, (state[b, S_X], state[b, S_Y], state[b, S_YAW], 0.0, 0.0, wind_from),
                             polygons, offsets, p, events)
    rate = min(p.max_yaw_rate_radps, max(-p.max_yaw_rate_radps, rate_cmd))
    yaw = wrap_angle(state[b, S_YAW] + rate * p.dt_s)
    u, v = advance_velocity(state[b, S_U], state[b, S_V], yaw, wind_x, wind_y, physics)
    x0 = state[b, S_X]
    y0 = state[b, S_Y]
    x1 = x0 + p.dt_s * (math.cos(yaw) * u - math.sin(yaw) * v)
    y1 = y0 + p.dt_s * (math.sin(yaw) * u + math.cos(yaw) * v)
    hit = first_crossing(x0, y0, x1, y1, boundary)
    contact = hit <= 1.0
    if contact:  # stopped, put back just inside (or at the start)
        u = 0.0
        v = 0.0
        if p.contact_resets_to_start:
            x1, y1, yaw = starts[b, 0], starts[b, 1], starts[b, 2]
        else:
            x1, y1 = _put_back(x0, y0, x1, y1, hit, p.contact_margin_m)
    state[b, S_X], state[b, S_Y], state[b, S_YAW] = x1, y1, yaw
    state[b, S_U], state[b, S_V], state[b, S_YAW_RATE] = u, v, rate
    return referee_frame(istate, b, contact, (x1, y1, yaw, u, v, wind_from), polygons, offsets, p, events)


@numba.njit(cache=True)
def step_kernel(state, istate, cmd, starts, polygons, offsets, physics, wind):
    """Advance every boat one frame. Returns (bad, reward (B,), events (4, B)): bad is -1, or the
    index of the first boat whose command is not finite (then nothing has changed)."""
    n_b = state.shape[0]
    reward = np.empty(n_b)
    events = np.zeros((N_EVENTS, n_b), dtype=np.bool_)
    for b in range(n_b):
        if not math.isfinite(cmd[b]):
            return b, reward, events
    course = (polygons, offsets, polygons[offsets[0]:offsets[1]])
    blowing = (wind[0], wind[1], math.atan2(-wind[1], -wind[0]))
    for b in range(n_b):
        reward[b] = _step_boat(b, (state, istate, starts), cmd[b], course, physics, blowing, events)
    return -1, reward, events


@numba.njit(cache=True)
def step_runs_kernel(state, istate, cmd, starts, polygons, offsets, physics, runs):
    """``step_kernel`` of several worlds on one course and physics, stacked as in ``observe_runs_kernel``:
    ``runs`` is (winds (K, 2), reward (N,), events (4, N)), the frame's rewards and events written into the
    last two (events cleared first). Returns -1, or the first boat whose command is not finite (then nothing
    has changed)."""
    winds, reward, events = runs
    for b in range(state.shape[0]):
        if not math.isfinite(cmd[b]):
            return b
    events[:] = False
    course = (polygons, offsets, polygons[offsets[0]:offsets[1]])
    boats_per_run = state.shape[0] // winds.shape[0]
    for r in range(winds.shape[0]):
        blowing = (winds[r, 0], winds[r, 1], math.atan2(-winds[r, 1], -winds[r, 0]))
        for b in range(r * boats_per_run, (r + 1) * boats_per_run):
            reward[b] = _step_boat(b, (state, istate, starts), cmd[b], course, physics, blowing, events)
    return -1


# Within this of the contact margin from the boundary a boat stopped dead has been put back by a contact:
# far below any move of a frame, far above the rounding of a put-back point at course scale.
CONTACT_TOLERANCE_M = 1e-6


@numba.njit(cache=True)
def referee_kernel(istate, b, frame, polygons, offsets, starts, physics, events):
    """The referee of boat b's frame as seen from outside the world, in its poses: ``frame`` is (x0, y0) before,
    (x, y, yaw, u, v) after, and the true wind (air velocity in map) it sailed in. The contact is what the
    sim's physics leaves of one: the move from (x0, y0) meets the boundary (a boat nothing puts back), or the
    boat stopped dead within the contact margin of the boundary (put back just inside) or, with
    contact_resets_to_start, at its start. Returns the reward; events[:, b], istate[b] as ``referee_frame``."""
    x0, y0, x, y, yaw, u, v, wind_x, wind_y = frame
    p = physics[0]
    contact = first_crossing(x0, y0, x, y, polygons[offsets[0]:offsets[1]]) <= 1.0
    if not contact and u == 0.0 and v == 0.0:
        if p.contact_resets_to_start:
            contact = x == starts[b, 0] and y == starts[b, 1]
        else:
            contact = distance_to_edges(x, y, polygons, offsets[0], offsets[1]) <= \
                p.contact_margin_m + CONTACT_TOLERANCE_M
    wind_from = math.atan2(-wind_y, -wind_x)
    return referee_frame(istate, b, contact, (x, y, yaw, u, v, wind_from), polygons, offsets, p, events)


@numba.njit(cache=True)
def polar_kernel(angles_off_wind, wind_speed, physics, n_frames):
    """Steady-state speed (m/s) at fixed headings, the true wind blowing from angle 0."""
    out = np.empty(angles_off_wind.shape[0])
    wind_x = -wind_speed  # from +x, flowing to -x
    for n in range(angles_off_wind.shape[0]):
        yaw = angles_off_wind[n]
        u = 0.0
        v = 0.0
        for _ in range(n_frames):
            u, v = advance_velocity(u, v, yaw, wind_x, 0.0, physics)
        out[n] = math.sqrt(u * u + v * v)
    return out
