"""Oriented boxes, separating-axis overlap, polylines and ego-frame transforms (DESIGN §6).

Boxes are ``(..., 5)`` arrays of x, y, length, width, yaw (:class:`Box`). Polylines are ``(..., P, 2)``.
Every function broadcasts over leading batch axes; nothing loops over boxes or points in Python.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
from scipy.interpolate import PchipInterpolator


class Box(IntEnum):
    """Columns of an oriented box array ``(..., 5)``: metres, metres, metres, metres, radians."""

    X = 0
    Y = 1
    LENGTH = 2
    WIDTH = 3
    YAW = 4


def make_boxes(xy: np.ndarray, yaw: np.ndarray, length, width) -> np.ndarray:
    """Stack centres ``(..., 2)``, yaw ``(...)`` and sizes (broadcastable) into boxes ``(..., 5)``."""
    xy = np.asarray(xy, dtype=np.float64)
    shape = xy.shape[:-1]
    return np.stack(
        [
            xy[..., 0],
            xy[..., 1],
            np.broadcast_to(length, shape),
            np.broadcast_to(width, shape),
            np.broadcast_to(yaw, shape),
        ],
        axis=-1,
    )


def box_corners(boxes: np.ndarray) -> np.ndarray:
    """Corners ``(..., 4, 2)`` of boxes ``(..., 5)``, counter-clockwise from front-left... front-right."""
    boxes = np.asarray(boxes, dtype=np.float64)
    c, s = np.cos(boxes[..., Box.YAW]), np.sin(boxes[..., Box.YAW])
    hl, hw = 0.5 * boxes[..., Box.LENGTH], 0.5 * boxes[..., Box.WIDTH]
    # Local corner signs: (front, left), (rear, left), (rear, right), (front, right).
    sl = np.array([1.0, -1.0, -1.0, 1.0])
    sw = np.array([1.0, 1.0, -1.0, -1.0])
    lx = sl * hl[..., None]
    ly = sw * hw[..., None]
    x = boxes[..., Box.X, None] + lx * c[..., None] - ly * s[..., None]
    y = boxes[..., Box.Y, None] + lx * s[..., None] + ly * c[..., None]
    return np.stack([x, y], axis=-1)


def box_radius(boxes: np.ndarray) -> np.ndarray:
    """Half-diagonal ``(...)`` of boxes ``(..., 5)``: the circle that encloses each box."""
    return 0.5 * np.hypot(boxes[..., Box.LENGTH], boxes[..., Box.WIDTH])


def boxes_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether oriented boxes ``a`` and ``b`` (broadcastable ``(..., 5)``) overlap, shape ``(...)``.

    A radius pre-filter (centre distance > sum of half-diagonals → apart) settles most pairs; the exact
    separating-axis test runs on the survivors only. Touching boxes count as overlapping.
    """
    a, b = np.broadcast_arrays(np.asarray(a, np.float64), np.asarray(b, np.float64))
    shape = a.shape[:-1]
    d2 = (a[..., Box.X] - b[..., Box.X]) ** 2 + (a[..., Box.Y] - b[..., Box.Y]) ** 2
    near = d2 <= (box_radius(a) + box_radius(b)) ** 2
    result = np.zeros(shape, dtype=bool)
    if not near.any():
        return result
    result[near] = _sat_overlap(a[near], b[near])
    return result


def _sat_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Exact separating-axis test for two sets of boxes ``(N, 5)`` → ``(N,)`` bool."""
    ca, cb = box_corners(a), box_corners(b)  # (N, 4, 2)
    # Candidate axes: each box's heading and its normal, (N, 4, 2).
    ya, yb = a[:, Box.YAW], b[:, Box.YAW]
    axes = np.stack(
        [
            np.stack([np.cos(ya), np.sin(ya)], -1),
            np.stack([-np.sin(ya), np.cos(ya)], -1),
            np.stack([np.cos(yb), np.sin(yb)], -1),
            np.stack([-np.sin(yb), np.cos(yb)], -1),
        ],
        axis=1,
    )
    pa = np.einsum("nkd,ncd->nkc", axes, ca)  # projections (N, 4 axes, 4 corners)
    pb = np.einsum("nkd,ncd->nkc", axes, cb)
    separated = (pa.max(-1) < pb.min(-1)) | (pb.max(-1) < pa.min(-1))
    return ~separated.any(-1)


def inflate_boxes(boxes: np.ndarray, length_factor, width_factor) -> np.ndarray:
    """Scale box length and width by (broadcastable) factors, keeping centre and yaw."""
    out = np.array(boxes, dtype=np.float64, copy=True)
    out[..., Box.LENGTH] = out[..., Box.LENGTH] * length_factor
    out[..., Box.WIDTH] = out[..., Box.WIDTH] * width_factor
    return out


# ----------------------------------------------------------------------------------------------- frames


def to_local(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """World points ``(..., N, 2)`` into the frame of ``pose`` ``(..., 3)`` (x, y, yaw): x ahead, y left."""
    pose = np.asarray(pose, dtype=np.float64)
    d = np.asarray(points, dtype=np.float64) - pose[..., None, :2]
    c, s = np.cos(pose[..., 2])[..., None], np.sin(pose[..., 2])[..., None]
    return np.stack([d[..., 0] * c + d[..., 1] * s, -d[..., 0] * s + d[..., 1] * c], axis=-1)


def to_world(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Inverse of :func:`to_local`: points ``(..., N, 2)`` in the frame of ``pose`` ``(..., 3)`` → world."""
    pose = np.asarray(pose, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64)
    c, s = np.cos(pose[..., 2])[..., None], np.sin(pose[..., 2])[..., None]
    return np.stack(
        [pose[..., 0, None] + p[..., 0] * c - p[..., 1] * s, pose[..., 1, None] + p[..., 0] * s + p[..., 1] * c],
        axis=-1,
    )


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Wrap angles to [-π, π)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


# -------------------------------------------------------------------------------------------- polylines


def arc_length(path: np.ndarray) -> np.ndarray:
    """Cumulative arc length ``(..., P)`` of polylines ``(..., P, 2)``, starting at 0."""
    seg = np.linalg.norm(np.diff(path, axis=-2), axis=-1)
    return np.concatenate([np.zeros(seg.shape[:-1] + (1,)), np.cumsum(seg, axis=-1)], axis=-1)


def project_on_path(path: np.ndarray, points: np.ndarray, cum: np.ndarray | None = None):
    """Closest point of polylines to query points.

    Args:
        path: ``(B, P, 2)`` polylines; ``points``: ``(B, 2)``; ``cum``: optional ``(B, P)`` arc lengths.
    Returns:
        ``(s, d, seg)``: arc length of the projection ``(B,)`` [m], signed lateral offset ``(B,)`` [m]
        (positive = left of the path direction) and the segment index ``(B,)``.
    """
    cum = arc_length(path) if cum is None else cum
    a, b = path[:, :-1], path[:, 1:]  # (B, P-1, 2)
    ab = b - a
    len2 = np.maximum((ab**2).sum(-1), 1e-12)
    ap = points[:, None, :] - a
    t = np.clip((ap * ab).sum(-1) / len2, 0.0, 1.0)
    foot = a + t[..., None] * ab
    dist2 = ((points[:, None, :] - foot) ** 2).sum(-1)
    seg = dist2.argmin(-1)
    rows = np.arange(path.shape[0])
    s = cum[rows, seg] + t[rows, seg] * np.sqrt(len2[rows, seg])
    cross = ab[rows, seg, 0] * ap[rows, seg, 1] - ab[rows, seg, 1] * ap[rows, seg, 0]
    d = np.sign(cross) * np.sqrt(dist2[rows, seg])
    return s, d, seg


def interpolate_path(path: np.ndarray, s: np.ndarray, cum: np.ndarray | None = None) -> np.ndarray:
    """Points ``(B, K, 2)`` at arc lengths ``s`` ``(B, K)`` along polylines ``(B, P, 2)``.

    Beyond the end the path is extended along its last segment, so look-ahead points never collapse
    onto the final point (a controller aiming at a fixed end point would swerve).
    """
    cum = arc_length(path) if cum is None else cum
    B, P = cum.shape
    # Batched searchsorted: offset each row by a multiple of a bound on the arc lengths.
    span = cum[:, -1:] + np.abs(s).max(initial=0.0) + 1.0
    off = np.arange(B)[:, None] * (span.max() * 2.0 + 1.0)
    idx = np.searchsorted((cum + off).ravel(), (s + off).ravel(), side="right").reshape(s.shape)
    idx = idx - np.arange(B)[:, None] * P
    i0 = np.clip(idx - 1, 0, P - 2)
    rows = np.arange(B)[:, None]
    c0, c1 = cum[rows, i0], cum[rows, i0 + 1]
    t = (s - c0) / np.maximum(c1 - c0, 1e-9)
    p0, p1 = path[rows, i0], path[rows, i0 + 1]
    return p0 + t[..., None] * (p1 - p0)


def resample_path(path: np.ndarray, spacing: float, length: float | None = None) -> np.ndarray:
    """Resample one polyline ``(P, 2)`` to equal arc-length ``spacing`` [m] (linear), ``(M, 2)``."""
    cum = arc_length(path)
    total = cum[-1] if length is None else length
    s = np.arange(0.0, total + 1e-9, spacing)
    return interpolate_path(path[None], s[None], cum[None])[0]


def pchip_resample(points: np.ndarray, spacing: float = 0.1) -> np.ndarray:
    """Smooth sparse waypoints ``(P, 2)`` with a PCHIP curve and resample at ``spacing`` [m] (PDM-Lite's
    lateral controller input). Duplicate consecutive points are dropped first."""
    points = np.asarray(points, dtype=np.float64)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=-1) > 1e-6])
    points = points[keep]
    if len(points) < 2:
        return np.repeat(points[:1], 2, axis=0)
    cum = arc_length(points)
    fine = PchipInterpolator(cum, points, axis=0)(np.linspace(0.0, cum[-1], max(2, int(cum[-1] / 0.05) + 2)))
    return resample_path(fine, spacing)


def path_headings(path: np.ndarray) -> np.ndarray:
    """Tangent heading ``(..., P)`` [rad] of polylines ``(..., P, 2)`` (last point repeats the last segment)."""
    d = np.diff(path, axis=-2)
    d = np.concatenate([d, d[..., -1:, :]], axis=-2)
    return np.arctan2(d[..., 1], d[..., 0])
