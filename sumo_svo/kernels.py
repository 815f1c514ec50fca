"""Compiled per-step loops of the simulation core (numba, `cache=True`: compiled once per machine).

Why compiled: at 20 agents a decision step works on arrays of 20 rows, where a numpy call costs its
dispatch (about a microsecond) rather than its arithmetic; the dynamics alone made some 250 such calls
per step (10 control substeps). These kernels do the same arithmetic as one loop each and are what the
simulation core calls; the batched numpy forms in `geometry` stay the reference the tests compare them
with (tests/test_kernels.py). Only active rows are ever passed in, so finished agents cost nothing.
"""
from __future__ import annotations

import math
import os
import tempfile

import numpy as np

if not os.access(os.path.dirname(__file__), os.W_OK):
    # A read-only install: numba keeps its cache under ~/.cache/numba, or here when that is not writable either.
    os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(tempfile.gettempdir(), "sumo-svo-numba"))

from numba import njit  # noqa: E402

_PI = math.pi
_TWO_PI = 2.0 * math.pi


# ---------------------------------------------------------------------------------------- dynamics
@njit(cache=True)
def pid_bicycle(x, y, th, v, steer, s_int, s_prev, w_int, w_prev, target_speed, target_steer, dt, substeps,
                lr, half_ratio, kp_v, ki_v, kd_v, v_int_limit, max_accel, kp_s, ki_s, kd_s, max_steer_rate, max_steer):
    """`substeps` control steps of the speed and steering PIDs and the kinematic bicycle, in place on
    the (n,) state arrays (see dynamics.AgentDynamics.step for the model)."""
    for i in range(x.shape[0]):
        xi, yi, ti, vi, st = x[i], y[i], th[i], v[i], steer[i]
        si, sp, wi, wp = s_int[i], s_prev[i], w_int[i], w_prev[i]
        tv, ts = target_speed[i], target_steer[i]
        for _ in range(substeps):
            # Speed PID -> acceleration; the integral grows only while the output is not saturated.
            e = tv - vi
            grown = min(max(si + e * dt, -v_int_limit), v_int_limit)
            u = kp_v * e + ki_v * grown
            if abs(u) < max_accel:
                si = grown
            u = kp_v * e + ki_v * si
            if kd_v != 0.0:  # no derivative kick in an agent's first control step (no previous error)
                if not math.isnan(sp):
                    u += kd_v * ((e - sp) / dt)
                sp = e
            accel = min(max(u, -max_accel), max_accel)
            # Steering PID -> steering rate, limited by the actuator.
            es = ts - st
            w = kp_s * es
            if ki_s != 0.0:
                wi = wi + es * dt
                w += ki_s * wi
            if kd_s != 0.0:
                if not math.isnan(wp):
                    w += kd_s * ((es - wp) / dt)
                wp = es
            rate = min(max(w, -max_steer_rate), max_steer_rate)
            st = min(max(st + rate * dt, -max_steer), max_steer)
            # Kinematic bicycle, semi-implicit Euler; no reversing.
            vi = max(vi + accel * dt, 0.0)
            beta = math.atan(half_ratio * math.tan(st))
            step = vi * dt
            xi = xi + step * math.cos(ti + beta)
            yi = yi + step * math.sin(ti + beta)
            ti = ti + step / lr * math.sin(beta)
        x[i], y[i], v[i], steer[i] = xi, yi, vi, st
        th[i] = (ti + _PI) % _TWO_PI - _PI
        s_int[i], s_prev[i], w_int[i], w_prev[i] = si, sp, wi, wp


@njit(cache=True)
def direct_bicycle(x, y, th, v, steer, accel, steer_cmd, dt, substeps, wheelbase, max_speed):
    """`substeps` control steps of control "direct", in place on the (n,) state arrays: the authors' vehicle
    as coded (Universe `vehicle_model.py`, `BicycleModel.forward`), driven by an acceleration and a steering
    angle applied at once (no PID, no steering-rate limit). Their model has no slip angle: the pose point
    moves along the heading and turns at v tan(delta) / L, by explicit Euler (position and heading with
    the old speed, then the speed), the speed clipped to [0, max_speed]."""
    for i in range(x.shape[0]):
        xi, yi, ti, vi = x[i], y[i], th[i], v[i]
        st = steer_cmd[i]
        yaw = math.tan(st) / wheelbase
        for _ in range(substeps):
            step = vi * dt
            xi = xi + step * math.cos(ti)
            yi = yi + step * math.sin(ti)
            ti = ti + step * yaw
            vi = min(max(vi + accel[i] * dt, 0.0), max_speed)
        x[i], y[i], v[i], steer[i] = xi, yi, vi, st
        th[i] = (ti + _PI) % _TWO_PI - _PI


# ---------------------------------------------------------------------------------------- geometry
@njit(cache=True, inline="always")
def _segment(px, py, ax, ay, bx, by):
    """Distance from (px, py) to segment a-b and the position t in [0, 1] of the nearest point."""
    dx, dy = bx - ax, by - ay
    rx, ry = px - ax, py - ay
    length2 = max(dx * dx + dy * dy, 1e-12)
    t = min(max((rx * dx + ry * dy) / length2, 0.0), 1.0)
    ex, ey = px - (ax + t * dx), py - (ay + t * dy)
    return math.sqrt(ex * ex + ey * ey), t


@njit(cache=True)
def project_rows(xy, route_index, pts, cum, valid):
    """Lateral distance to and arc length along each agent's route polyline: xy (n, 2), route_index
    (n,), pts (R, P, 2), cum (R, P), valid (R, P-1) -> (lateral (n,), progress (n,)); the first
    nearest segment wins ties, as geometry.project_on_polylines."""
    n = xy.shape[0]
    lateral = np.empty(n)
    progress = np.empty(n)
    for i in range(n):
        r = route_index[i]
        best, best_t, best_k = np.inf, 0.0, 0
        for k in range(valid.shape[1]):
            if not valid[r, k]:
                continue
            d, t = _segment(xy[i, 0], xy[i, 1], pts[r, k, 0], pts[r, k, 1], pts[r, k + 1, 0], pts[r, k + 1, 1])
            if d < best:
                best, best_t, best_k = d, t, k
        lateral[i] = best
        progress[i] = cum[r, best_k] + best_t * (cum[r, best_k + 1] - cum[r, best_k])
    return lateral, progress


@njit(cache=True)
def nearest_segment_heading(xy, seg_a, seg_b, seg_heading):
    """Heading of the nearest of the segments (first one on ties) for each point of xy (n, 2)."""
    n = xy.shape[0]
    out = np.empty(n)
    for i in range(n):
        best, h = np.inf, 0.0
        for k in range(seg_a.shape[0]):
            d, _ = _segment(xy[i, 0], xy[i, 1], seg_a[k, 0], seg_a[k, 1], seg_b[k, 0], seg_b[k, 1])
            if d < best:
                best, h = d, seg_heading[k]
        out[i] = h
    return out


@njit(cache=True)
def wrong_way(xy, heading, seg_a, seg_b, seg_heading, max_angle, junction, x0, y0, res):
    """(n,) bool: outside the junction raster, the heading differs from the nearest lane segment's by
    more than max_angle (events.py, "wrong lane")."""
    lane = nearest_segment_heading(xy, seg_a, seg_b, seg_heading)
    out = np.zeros(xy.shape[0], dtype=np.bool_)
    for i in range(xy.shape[0]):
        diff = abs((heading[i] - lane[i] + _PI) % _TWO_PI - _PI)
        out[i] = diff > max_angle and not raster_lookup(junction, x0, y0, res, xy[i, 0], xy[i, 1])
    return out


@njit(cache=True)
def raster_lookup(mask, x0, y0, res, px, py):
    """One point in a boolean raster (False outside it), as scenario.Raster.lookup."""
    ix = int(math.floor((px - x0) / res))
    iy = int(math.floor((py - y0) / res))
    if ix < 0 or iy < 0 or iy >= mask.shape[0] or ix >= mask.shape[1]:
        return False
    return mask[iy, ix]


@njit(cache=True, inline="always")
def _corners(x, y, h, half_length, half_width, out):
    c, s = math.cos(h), math.sin(h)
    lx = (1.0, -1.0, -1.0, 1.0)
    ly = (1.0, 1.0, -1.0, -1.0)
    for p in range(4):
        out[p, 0] = x + c * lx[p] * half_length - s * ly[p] * half_width
        out[p, 1] = y + s * lx[p] * half_length + c * ly[p] * half_width


@njit(cache=True)
def box_inside(mask, x0, y0, res, xy, heading, half_length, half_width):
    """(n,) bool: the 4 corners and 4 edge midpoints of each oriented box lie in the raster."""
    n = xy.shape[0]
    out = np.ones(n, dtype=np.bool_)
    box = np.empty((4, 2))
    for i in range(n):
        # Corners counter-clockwise from front-left, then the midpoints of the edges between them,
        # computed as geometry.box_edge_points does (the mean of two corners), so that a point on a
        # cell border falls into the same cell.
        _corners(xy[i, 0], xy[i, 1], heading[i], half_length, half_width, box)
        for p in range(8):
            if p < 4:
                px, py = box[p, 0], box[p, 1]
            else:
                q = (p - 3) % 4
                px, py = 0.5 * (box[p - 4, 0] + box[q, 0]), 0.5 * (box[p - 4, 1] + box[q, 1])
            if not raster_lookup(mask, x0, y0, res, px, py):
                out[i] = False
                break
    return out


@njit(cache=True)
def _boxes_overlap(a, b):
    """Separating-axis test of two (4, 2) boxes (as geometry.box_pairs_overlap)."""
    for box in range(2):
        q = a if box == 0 else b
        for e in range(2):
            ax, ay = q[e + 1, 0] - q[e, 0], q[e + 1, 1] - q[e, 1]
            norm = max(math.sqrt(ax * ax + ay * ay), 1e-12)
            ax, ay = ax / norm, ay / norm
            amin, amax, bmin, bmax = np.inf, -np.inf, np.inf, -np.inf
            for p in range(4):
                pa = ax * a[p, 0] + ay * a[p, 1]
                pb = ax * b[p, 0] + ay * b[p, 1]
                amin, amax = min(amin, pa), max(amax, pa)
                bmin, bmax = min(bmin, pb), max(bmax, pb)
            if amax <= bmin + 1e-9 or bmax <= amin + 1e-9:
                return False
    return True


@njit(cache=True)
def box_collisions(poses, background, length, width):
    """(n,) bool: boxes of poses (n, >=3) that overlap another one's or a background box (B, >=3).
    Only pairs closer than a body diagonal are tested exactly."""
    n, nb = poses.shape[0], background.shape[0]
    hit = np.zeros(n, dtype=np.bool_)
    hl, hw = length / 2, width / 2
    reach = math.hypot(length, width)
    a = np.empty((4, 2))
    b = np.empty((4, 2))
    for i in range(n):
        for j in range(i + 1, n + nb):
            other = poses[j] if j < n else background[j - n]
            if math.hypot(poses[i, 0] - other[0], poses[i, 1] - other[1]) >= reach:
                continue
            _corners(poses[i, 0], poses[i, 1], poses[i, 2], hl, hw, a)
            _corners(other[0], other[1], other[2], hl, hw, b)
            if _boxes_overlap(a, b):
                hit[i] = True
                if j < n:
                    hit[j] = True
    return hit


# ---------------------------------------------------------------------------------------- features
@njit(cache=True)
def nearest_vehicles(cur, present, ego_xy, rows, max_range, k):
    """(n, k) indices of the k nearest present vehicles of cur (U, 2) within max_range of each ego
    (n, 2), nearest first (lower index on ties), the ego itself (rows) excluded; -1 pads."""
    n, u = ego_xy.shape[0], cur.shape[0]
    out = np.full((n, k), -1, dtype=np.int64)
    d = np.empty(u)
    for i in range(n):
        for j in range(u):
            dx, dy = cur[j, 0] - ego_xy[i, 0], cur[j, 1] - ego_xy[i, 1]
            dj = math.sqrt(dx * dx + dy * dy)
            d[j] = dj if (present[j] and dj <= max_range and j != rows[i]) else np.inf
        order = np.argsort(d, kind="mergesort")
        for m in range(min(k, u)):
            if d[order[m]] == np.inf:
                break
            out[i, m] = order[m]
    return out


@njit(cache=True)
def nearest_elements(xy, far, candidates, k, max_range):
    """(n, k) element indices of the k nearest candidate polylines with a point within max_range, nearest
    first (lower index on ties), -1 pads. far (E+1, P, 2) float32 points (padding far away, last row a
    dummy); candidates (n, C) element indices."""
    n, c_count, p_count = xy.shape[0], candidates.shape[1], far.shape[1]
    out = np.full((n, k), -1, dtype=np.int64)
    d2 = np.empty(c_count)
    r2 = max_range * max_range
    for i in range(n):
        px, py = np.float32(xy[i, 0]), np.float32(xy[i, 1])
        for c in range(c_count):
            e = candidates[i, c]
            best = np.float32(np.inf)
            for p in range(p_count):
                dx, dy = far[e, p, 0] - px, far[e, p, 1] - py
                best = min(best, dx * dx + dy * dy)
            d2[c] = np.inf if best > r2 else float(best) + e * 1e-9
        order = np.argsort(d2, kind="mergesort")
        for m in range(min(k, c_count)):
            if d2[order[m]] == np.inf:
                break
            out[i, m] = candidates[i, order[m]]
    return out


@njit(cache=True, inline="always")
def _angle_difference(a, b):
    d = a - b
    if d >= _PI:
        d -= _TWO_PI
    elif d < -_PI:
        d += _TWO_PI
    return d


@njit(cache=True, inline="always")
def _ego_frame(x, y, heading, scale):
    """The rotation (c, s) divided by scale and the rotated origin of an ego frame (to_frame_scaled)."""
    c, s = math.cos(heading) / scale, math.sin(heading) / scale
    return c, s, x * c + y * s, x * -s + y * c


@njit(cache=True, inline="always")
def _in_frame(px, py, frame, bound):
    """A world point in the ego frame, scaled and clipped to +-bound."""
    c, s, ox, oy = frame
    return min(max((px * c + py * s) - ox, -bound), bound), min(max((px * -s + py * c) - oy, -bound), bound)


@njit(cache=True)
def vehicle_tokens(poses, valid, slots, ego, svo, n_agents, scale, bound, max_speed):
    """The "vehicles" features and mask (features.py) of each ego (n, 4) for the vehicle rows `slots`
    (n, V) of the history poses (U, H, 4) / valid (U, H) (-1 = empty slot): positions in the ego frame
    divided by `scale` and clipped to +-bound, heading relative to the ego by pi, speed by max_speed
    (clipped), the SVO of agent rows (< n_agents; 0 for background), element and step index."""
    n, v_count = slots.shape
    h_count = poses.shape[1]
    out = np.zeros((n, v_count, h_count, 7), dtype=np.float32)
    mask = np.zeros((n, v_count, h_count), dtype=np.bool_)
    v_den, h_den = max(v_count - 1, 1), max(h_count - 1, 1)
    for i in range(n):
        frame = _ego_frame(ego[i, 0], ego[i, 1], ego[i, 2], scale)
        for m in range(v_count):
            j = slots[i, m]
            if j < 0:
                continue
            phi = svo[j] if j < n_agents else 0.0
            for h in range(h_count):
                if not valid[j, h]:
                    continue
                mask[i, m, h] = True
                out[i, m, h, 0], out[i, m, h, 1] = _in_frame(poses[j, h, 0], poses[j, h, 1], frame, bound)
                out[i, m, h, 2] = _angle_difference(poses[j, h, 2], ego[i, 2]) / _PI
                out[i, m, h, 3] = min(poses[j, h, 3] / max_speed, bound)
                out[i, m, h, 4] = phi
                out[i, m, h, 5] = m / v_den
                out[i, m, h, 6] = h / h_den
    return out, mask


@njit(cache=True)
def element_poses(frames, idx, ego, scale, bound):
    """"static_pose" (features.py): each element's frame (E, 3) [x, y, heading] picked by idx (n, S)
    (-1 = empty, zeros) as [x, y, cos, sin] in the ego frame (x, y divided by scale, clipped)."""
    n, s_count = idx.shape
    out = np.zeros((n, s_count, 4), dtype=np.float32)
    for i in range(n):
        frame = _ego_frame(ego[i, 0], ego[i, 1], ego[i, 2], scale)
        for m in range(s_count):
            e = idx[i, m]
            if e < 0:
                continue
            out[i, m, 0], out[i, m, 1] = _in_frame(frames[e, 0], frames[e, 1], frame, bound)
            rel = _angle_difference(frames[e, 2], ego[i, 2])
            out[i, m, 2] = math.cos(rel)
            out[i, m, 3] = math.sin(rel)
    return out


# ---------------------------------------------------------------------------------------- reward
@njit(cache=True)
def neighbours_within(xy, active, distance):
    """(N, N) bool: j != i, both active, ||xy_i - xy_j|| <= distance (reward.neighbour_mask)."""
    n = xy.shape[0]
    out = np.zeros((n, n), dtype=np.bool_)
    for i in range(n):
        if not active[i]:
            continue
        for j in range(i + 1, n):
            if active[j]:
                dx, dy = xy[i, 0] - xy[j, 0], xy[i, 1] - xy[j, 1]
                if math.sqrt(dx * dx + dy * dy) <= distance:
                    out[i, j] = out[j, i] = True
    return out
