"""Plane geometry on arrays: angles, frames, polylines, point-to-segment distances, oriented boxes.

Conventions: headings are radians counter-clockwise from +x, wrapped to [-pi, pi). Every
function works on whole batches (leading axes) so that callers never loop over agents.
"""
from __future__ import annotations

import numpy as np


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Wrap radians to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def angle_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a - b wrapped to [-pi, pi) for angles a, b already in [-pi, pi] (cheaper than a modulo)."""
    d = a - b
    two_pi = d.dtype.type(2 * np.pi) if isinstance(d, np.ndarray) else 2 * np.pi
    d -= two_pi * (d >= np.pi)
    d += two_pi * (d < -np.pi)
    return d


def to_frame(points: np.ndarray, origin: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Express world points in frames at `origin` rotated by `heading`.

    points: (N, ..., 2); origin: (N, 2); heading: (N,)  ->  (N, ..., 2) in each frame.
    """
    extra = points.ndim - 2
    shape = (origin.shape[0],) + (1,) * extra
    c = np.cos(heading).reshape(shape)
    s = np.sin(heading).reshape(shape)
    d = points - origin.reshape(shape + (2,))
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)


def to_frame_scaled(points: np.ndarray, origin: np.ndarray, heading: np.ndarray, scale: float, bound: float) -> np.ndarray:
    """`to_frame` divided by `scale` and clipped to [-bound, bound], as one batched matrix product.

    points: (N, ..., 2); origin: (N, 2); heading: (N,). Keeps the dtype of `points`.
    """
    n = points.shape[0]
    c = np.cos(heading).astype(points.dtype) / scale
    s = np.sin(heading).astype(points.dtype) / scale
    rot = np.empty((n, 2, 2), dtype=points.dtype)  # row vectors: local = p @ rot - origin @ rot
    rot[:, 0, 0], rot[:, 0, 1], rot[:, 1, 0], rot[:, 1, 1] = c, -s, s, c
    flat = points.reshape(n, -1, 2)
    out = np.matmul(flat, rot)
    out -= np.matmul(origin.astype(points.dtype)[:, None, :], rot)
    np.minimum(out, bound, out=out)
    np.maximum(out, -bound, out=out)
    return out.reshape(points.shape)


def polyline_headings(points: np.ndarray) -> np.ndarray:
    """Direction at each vertex of a (P, 2) polyline: of the segment that starts there (the last reuses its incoming one)."""
    d = np.diff(points, axis=0)
    h = np.arctan2(d[:, 1], d[:, 0])
    return np.concatenate([h, h[-1:]]) if len(h) else np.zeros(len(points))


def resample_polyline(points: np.ndarray, spacing: float) -> np.ndarray:
    """Points every `spacing` metres along a (P, 2) polyline, both ends kept: (Q, 2)."""
    points = np.asarray(points, dtype=float)
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-9])
    points = points[keep]
    seg = seg[seg > 1e-9]
    if len(points) < 2:
        return points.copy()
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(int(np.ceil(s[-1] / spacing - 1e-9)), 1)
    t = np.linspace(0.0, s[-1], n + 1)
    return np.stack([np.interp(t, s, points[:, 0]), np.interp(t, s, points[:, 1])], axis=1)


def offset_polyline(points: np.ndarray, offset: float) -> np.ndarray:
    """Shift a (P, 2) polyline sideways by `offset` metres (positive = left), mitred at the vertices."""
    d = np.diff(points, axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    left = np.stack([-d[:, 1], d[:, 0]], axis=1)
    normals = np.concatenate([left[:1], left[:-1] + left[1:], left[-1:]])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    # Mitre: keep the offset distance to both adjacent segments.
    cos_half = np.concatenate([[1.0], np.einsum("ij,ij->i", normals[1:-1], left[1:]), [1.0]])
    return points + normals * (offset / np.clip(cos_half, 0.3, None))[:, None]


def split_polyline(points: np.ndarray, max_points: int) -> list[np.ndarray]:
    """Cut a (Q, 2) polyline into consecutive pieces of at most `max_points` points sharing their end points."""
    step = max_points - 1
    pieces = []
    start = 0
    while start < len(points) - 1:
        pieces.append(points[start : start + max_points])
        start += step
    return pieces or [points]


def point_segment_distance(points: np.ndarray, seg_start: np.ndarray, seg_end: np.ndarray):
    """Distances from points to segments, broadcast over leading axes.

    points: (..., 2); seg_start, seg_end: (..., 2) broadcastable to points.
    Returns (distance (...), t (...) in [0, 1] along each segment, signed lateral offset (...), left positive).
    """
    d = seg_end - seg_start
    rel = points - seg_start
    length2 = np.maximum(np.sum(d * d, axis=-1), 1e-12)
    t = np.clip(np.sum(rel * d, axis=-1) / length2, 0.0, 1.0)
    nearest = seg_start + t[..., None] * d
    dist = np.linalg.norm(points - nearest, axis=-1)
    cross = d[..., 0] * rel[..., 1] - d[..., 1] * rel[..., 0]
    return dist, t, np.sign(cross) * dist


def project_on_polylines(points: np.ndarray, polylines: np.ndarray, cumlen: np.ndarray, valid: np.ndarray):
    """Project points onto one polyline per row.

    points: (N, 2) or (N, M, 2); polylines: (N, P, 2) padded; cumlen: (N, P) arc length at each vertex;
    valid: (N, P-1) bool, True for real segments.
    Returns lateral distance, arc length of the projection and heading of the nearest segment,
    each (N,) or (N, M) like the points.
    """
    single = points.ndim == 2
    pts = points[:, None, :] if single else points  # (N, M, 2)
    a = polylines[:, None, :-1]  # (N, 1, S, 2)
    b = polylines[:, None, 1:]
    dist, t, _ = point_segment_distance(pts[:, :, None, :], a, b)  # (N, M, S)
    dist = np.where(valid[:, None, :], dist, np.inf)
    k = np.argmin(dist, axis=2)  # (N, M)
    d_min = np.take_along_axis(dist, k[..., None], axis=2)[..., 0]
    t_min = np.take_along_axis(t, k[..., None], axis=2)[..., 0]
    c0 = np.take_along_axis(cumlen, k, axis=1)
    c1 = np.take_along_axis(cumlen, k + 1, axis=1)
    s = c0 + t_min * (c1 - c0)
    seg = polylines[:, 1:] - polylines[:, :-1]  # (N, S, 2)
    seg_heading = np.arctan2(seg[..., 1], seg[..., 0])
    h = np.take_along_axis(seg_heading, k, axis=1)
    if single:
        return d_min[:, 0], s[:, 0], h[:, 0]
    return d_min, s, h


def interpolate_polylines(polylines: np.ndarray, cumlen: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Points at arc length s (N,) along padded polylines (N, P, 2) with cumlen (N, P); clamped to the ends: (N, 2)."""
    s = np.clip(s, cumlen[:, 0], cumlen[:, -1])
    k = np.clip((cumlen <= s[:, None]).sum(axis=1) - 1, 0, cumlen.shape[1] - 2)
    rows = np.arange(len(s))
    c0, c1 = cumlen[rows, k], cumlen[rows, k + 1]
    t = np.where(c1 > c0, (s - c0) / np.maximum(c1 - c0, 1e-12), 0.0)
    return polylines[rows, k] + t[:, None] * (polylines[rows, k + 1] - polylines[rows, k])


def box_corners(centres: np.ndarray, headings: np.ndarray, length: float | np.ndarray, width: float | np.ndarray) -> np.ndarray:
    """Corners of oriented boxes: centres (N, 2), headings (N,) -> (N, 4, 2), counter-clockwise from front-left."""
    c = np.cos(headings)[:, None]
    s = np.sin(headings)[:, None]
    hl = np.broadcast_to(np.asarray(length, dtype=float) / 2, headings.shape)[:, None]
    hw = np.broadcast_to(np.asarray(width, dtype=float) / 2, headings.shape)[:, None]
    lx = np.array([1.0, -1.0, -1.0, 1.0])[None, :] * hl
    ly = np.array([1.0, 1.0, -1.0, -1.0])[None, :] * hw
    x = centres[:, 0:1] + c * lx - s * ly
    y = centres[:, 1:2] + s * lx + c * ly
    return np.stack([x, y], axis=-1)


def box_edge_points(centres: np.ndarray, headings: np.ndarray, length: float, width: float) -> np.ndarray:
    """The 4 corners and 4 edge midpoints of oriented boxes: (N, 8, 2)."""
    corners = box_corners(centres, headings, length, width)
    mids = 0.5 * (corners + np.roll(corners, -1, axis=1))
    return np.concatenate([corners, mids], axis=1)


def box_pairs_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Separating-axis test between paired boxes a[k] and b[k], both (K, 4, 2) -> (K,) bool."""
    e = np.concatenate([a[:, 1:3] - a[:, 0:2], b[:, 1:3] - b[:, 0:2]], axis=1)  # (K, 4 axes, 2)
    e = e / np.maximum(np.linalg.norm(e, axis=-1, keepdims=True), 1e-12)
    pa = np.einsum("kad,kpd->kap", e, a)  # (K, 4 axes, 4 corners)
    pb = np.einsum("kad,kpd->kap", e, b)
    separated = (pa.max(-1) <= pb.min(-1) + 1e-9) | (pb.max(-1) <= pa.min(-1) + 1e-9)
    return ~separated.any(-1)
