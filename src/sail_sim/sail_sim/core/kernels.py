"""Numba kernels of the world: boat physics, referee, exact ray casting, point-in-polygon.

Everything per frame for all boats happens in two calls (``step_kernel``, ``observe_kernel``)
so that the Python overhead per frame stays a few microseconds. Polygons are (K, 2) vertex
arrays, implicitly closed; several polygons are packed as one vertex array plus offsets.
"""

from __future__ import annotations

import math

import numba
import numpy as np

# physics_vector() indices (WorldConfig.physics_vector keeps this order)
P_DT, P_MAX_YAW_RATE, P_MASS, P_SAIL, P_SURGE_DRAG, P_SWAY_DRAG, P_DEAD_ZONE, P_STALL_SPEED = range(8)
P_MARGIN, P_REARM, P_RESET_TO_START, P_R_TARGET, P_R_BOUNDARY, P_R_STALL, P_R_STEP = range(8, 15)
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
RAY_COS = np.cos(np.deg2rad(np.arange(360)))
RAY_SIN = np.sin(np.deg2rad(np.arange(360)))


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
def advance_velocity(u, v, yaw, wind_x, wind_y, p):
    """One frame of surge and sway, semi-implicit in the quadratic drag (stable at any dt).

    Sail trimmed at half the apparent-wind angle phi: drive c W^2 (1 - cos phi), side force
    c W^2 sin phi to leeward. With f = -apparent wind (where the air comes from) in the body
    frame, W cos phi = f_x and W sin phi = f_y, so no trigonometry is needed.
    """
    aw_x, aw_y = apparent_wind_body(u, v, yaw, wind_x, wind_y)
    w = math.sqrt(aw_x * aw_x + aw_y * aw_y)
    drive = p[P_SAIL] * w * (w + aw_x)
    side = p[P_SAIL] * w * aw_y
    dt_per_m = p[P_DT] / p[P_MASS]
    u_new = (u + dt_per_m * drive) / (1.0 + dt_per_m * p[P_SURGE_DRAG] * abs(u))
    v_new = (v + dt_per_m * side) / (1.0 + dt_per_m * p[P_SWAY_DRAG] * abs(v))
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
def cast_polygon(px, py, yaw, verts, start, end, out, ray_cos, ray_sin, deg):
    """Exact ranges along 360 body-frame rays (1 deg, CCW from the bow) to the polygon's outline.

    Each edge is tested only against the integer-degree rays inside the angular span it covers
    seen from the boat; out[j] stays +inf where no edge is hit. ``deg`` is scratch (>= K).
    """
    for j in range(360):
        out[j] = np.inf
    n = end - start
    for i in range(n):
        a = math.atan2(verts[start + i, 1] - py, verts[start + i, 0] - px) - yaw
        deg[i] = math.degrees(a) % 360.0
    c = math.cos(yaw)
    s = math.sin(yaw)
    for i in range(n):
        ia = start + i
        ib = start + (i + 1) % n
        ax = verts[ia, 0]
        ay = verts[ia, 1]
        ex = verts[ib, 0] - ax
        ey = verts[ib, 1] - ay
        qcross = (ax - px) * ey - (ay - py) * ex  # cross(a - p, e)
        da = deg[i]
        delta = deg[(i + 1) % n] - da
        if delta > 180.0:
            delta -= 360.0
        elif delta < -180.0:
            delta += 360.0
        lo = da
        if delta < 0.0:
            lo = da + delta
            delta = -delta
        j0 = math.ceil(lo)
        j1 = math.floor(lo + delta)
        for jr in range(j0, j1 + 1):
            j = jr - 360 if jr >= 360 else jr  # lo is in [0, 360) and a span is below 180 deg
            dx = c * ray_cos[j] - s * ray_sin[j]
            dy = s * ray_cos[j] + c * ray_sin[j]
            denom = dx * ey - dy * ex
            if denom != 0.0:
                t = qcross / denom
                if 0.0 <= t < out[j]:
                    out[j] = t


@numba.njit(cache=True, error_model="numpy")
def observe_kernel(state, istate, boundary, target_verts, target_offsets, wind, ray_cos, ray_sin,
                   target_ranges, boundary_ranges, apparent_wind):
    """Both scans and the apparent wind of every boat."""
    n_b = state.shape[0]
    deg = np.empty(max(boundary.shape[0], target_verts.shape[0]))
    for b in range(n_b):
        x = state[b, S_X]
        y = state[b, S_Y]
        yaw = state[b, S_YAW]
        aw_x, aw_y = apparent_wind_body(state[b, S_U], state[b, S_V], yaw, wind[0], wind[1])
        apparent_wind[b, 0] = aw_x
        apparent_wind[b, 1] = aw_y
        cast_polygon(x, y, yaw, boundary, 0, boundary.shape[0], boundary_ranges[b], ray_cos, ray_sin, deg)
        k = istate[b, I_TARGET]
        t0 = target_offsets[k]
        t1 = target_offsets[k + 1]
        if point_in_polygon(x, y, target_verts, t0, t1):
            for j in range(360):
                target_ranges[b, j] = 0.0  # inside the area: it is at distance 0 in every direction
        else:
            cast_polygon(x, y, yaw, target_verts, t0, t1, target_ranges[b], ray_cos, ray_sin, deg)


@numba.njit(cache=True)
def step_kernel(state, istate, starts, cmd, boundary, target_verts, target_offsets, p, wind, reward, events):
    """Advance every boat one frame; fill reward (B,) and events (4, B). Returns -1, or the index
    of the first boat whose command is not finite (then nothing has changed)."""
    n_b = state.shape[0]
    for b in range(n_b):
        if not math.isfinite(cmd[b]):
            return b
    n_targets = target_offsets.shape[0] - 1
    wind_from = math.atan2(-wind[1], -wind[0])
    max_rate = p[P_MAX_YAW_RATE]
    dt = p[P_DT]
    for b in range(n_b):
        for e in range(4):
            events[e, b] = False
        if istate[b, I_ANCHORED]:
            state[b, S_U] = 0.0
            state[b, S_V] = 0.0
            state[b, S_YAW_RATE] = 0.0
            reward[b] = 0.0
            continue
        rate = min(max_rate, max(-max_rate, cmd[b]))
        yaw = wrap_angle(state[b, S_YAW] + rate * dt)
        state[b, S_YAW] = yaw
        state[b, S_YAW_RATE] = rate
        u, v = advance_velocity(state[b, S_U], state[b, S_V], yaw, wind[0], wind[1], p)
        x0 = state[b, S_X]
        y0 = state[b, S_Y]
        c = math.cos(yaw)
        s = math.sin(yaw)
        x1 = x0 + dt * (c * u - s * v)
        y1 = y0 + dt * (s * u + c * v)
        hit = first_crossing(x0, y0, x1, y1, boundary)
        contact_counted = False
        if hit <= 1.0:
            u = 0.0
            v = 0.0
            if p[P_RESET_TO_START] != 0.0:
                x1 = starts[b, 0]
                y1 = starts[b, 1]
                state[b, S_YAW] = starts[b, 2]
                contact_counted = True
                istate[b, I_CONTACT_LATCHED] = 0
            else:
                length = math.sqrt((x1 - x0) ** 2 + (y1 - y0) ** 2)
                back = max(0.0, hit - p[P_MARGIN] / length)
                x1 = x0 + back * (x1 - x0)
                y1 = y0 + back * (y1 - y0)
                contact_counted = istate[b, I_CONTACT_LATCHED] == 0
                istate[b, I_CONTACT_LATCHED] = 1
        elif istate[b, I_CONTACT_LATCHED]:
            if distance_to_edges(x1, y1, boundary, 0, boundary.shape[0]) > p[P_REARM]:
                istate[b, I_CONTACT_LATCHED] = 0
        state[b, S_X] = x1
        state[b, S_Y] = y1
        state[b, S_U] = u
        state[b, S_V] = v
        # The stall latch follows the stall state every frame, even when a contact outranks it.
        off_wind = abs(wrap_angle(state[b, S_YAW] - wind_from))
        stalled = off_wind <= p[P_DEAD_ZONE] and math.sqrt(u * u + v * v) < p[P_STALL_SPEED]
        stall_counted = stalled and istate[b, I_STALL_LATCHED] == 0
        istate[b, I_STALL_LATCHED] = 1 if stalled else 0
        if contact_counted:
            reward[b] = p[P_R_BOUNDARY]
            events[E_BOUNDARY, b] = True
        elif stall_counted:
            reward[b] = p[P_R_STALL]
            events[E_STALL, b] = True
        else:
            k = istate[b, I_TARGET]
            if hit > 1.0 and point_in_polygon(x1, y1, target_verts, target_offsets[k], target_offsets[k + 1]):
                reward[b] = p[P_R_TARGET]
                events[E_TARGET, b] = True
                if k == n_targets - 1:
                    events[E_ROUND, b] = True
                    istate[b, I_ROUNDS] += 1
                istate[b, I_TARGET] = (k + 1) % n_targets
            else:
                reward[b] = p[P_R_STEP]
    return -1


@numba.njit(cache=True)
def polar_kernel(angles_off_wind, wind_speed, p, n_frames):
    """Steady-state speed (m/s) at fixed headings, the true wind blowing from angle 0."""
    out = np.empty(angles_off_wind.shape[0])
    wind_x = -wind_speed  # from +x, flowing to -x
    for n in range(angles_off_wind.shape[0]):
        yaw = angles_off_wind[n]
        u = 0.0
        v = 0.0
        for _ in range(n_frames):
            u, v = advance_velocity(u, v, yaw, wind_x, 0.0, p)
        out[n] = math.sqrt(u * u + v * v)
    return out
