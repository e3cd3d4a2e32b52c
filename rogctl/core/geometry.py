"""Oriented boxes, separating-axis overlap, polylines and ego-frame transforms (DESIGN §6).

Boxes are ``(..., 5)`` arrays of x, y, length, width, yaw (:class:`Box`). Polylines are ``(..., P, 2)``.
Every function broadcasts over leading batch axes; nothing loops over boxes or points in Python.

Each idea is here once: the separating-axis test (:func:`obb_apart`) behind every collision check —
:func:`boxes_overlap` (world contacts, TTC, diagnose, experts) and ``rollout.collision_table`` — and the
closest point / point at an arc length of a polyline (:func:`closest_on_path`, :func:`point_along`,
compiled with numba for the lateral controller and the rollout's frame loop) behind :class:`PathTable`,
:func:`project_on_path` and :func:`interpolate_path`.
"""

from __future__ import annotations

from copy import copy
from enum import IntEnum

import numpy as np
from numba import njit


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


CONTACT_M = 1e-9
"""Boxes closer than this count as touching, i.e. overlapping [m]: whether boxes in exact contact (a
gap closed at exactly a sampled time, corners meeting) overlap must not depend on rounding."""

PREFILTER_SLACK_M = 1e-6
"""Slack of the bounding-circle pre-filters [m]: a pre-filter may keep a pair that is apart, never drop
one the exact test calls touching (boxes touching corner to corner have half-diagonals summing to
exactly their centre distance)."""


def box_radius(boxes: np.ndarray) -> np.ndarray:
    """Half-diagonal ``(...)`` of boxes ``(..., 5)``: the circle that encloses each box."""
    return 0.5 * np.hypot(boxes[..., Box.LENGTH], boxes[..., Box.WIDTH])


def boxes_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether oriented boxes ``a`` and ``b`` (broadcastable ``(..., 5)``) overlap, shape ``(...)``.

    A radius pre-filter (centre distance > sum of half-diagonals → apart) settles most pairs; the exact
    separating-axis test (:func:`separating_axis_overlap`) runs on the survivors only. Touching boxes
    count as overlapping.
    """
    a, b = np.broadcast_arrays(np.asarray(a, np.float64), np.asarray(b, np.float64))
    shape = a.shape[:-1]
    d2 = (a[..., Box.X] - b[..., Box.X]) ** 2 + (a[..., Box.Y] - b[..., Box.Y]) ** 2
    near = d2 <= (box_radius(a) + box_radius(b) + PREFILTER_SLACK_M) ** 2
    result = np.zeros(shape, dtype=bool)
    if not near.any():
        return result
    result[near] = separating_axis_overlap(a[near], b[near])
    return result


def separating_axis_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Exact separating-axis test of oriented boxes ``a`` and ``b`` (broadcastable ``(..., 5)``) → ``(...)`` bool.

    Touching counts as overlap. ``tests/test_geometry.py`` pins it to shapely. See :func:`obb_apart`."""
    ya, yb = a[..., Box.YAW], b[..., Box.YAW]
    return ~obb_apart(
        b[..., Box.X] - a[..., Box.X], b[..., Box.Y] - a[..., Box.Y],
        np.cos(ya), np.sin(ya), 0.5 * a[..., Box.LENGTH], 0.5 * a[..., Box.WIDTH],
        np.cos(yb), np.sin(yb), 0.5 * b[..., Box.LENGTH], 0.5 * b[..., Box.WIDTH],
    )  # fmt: skip


@njit(cache=True, error_model="numpy")
def obb_apart(dx, dy, ca, sa, al, aw, cb, sb, bl, bw) -> np.ndarray:
    """The separating-axis test itself, on broadcastable parts of two oriented boxes: centre offset
    ``dx, dy`` (b − a) [m], heading cosines/sines ``ca, sa`` and ``cb, sb``, half-lengths and half-widths
    ``al, aw`` and ``bl, bw`` [m]. True where the boxes are apart (touching — closer than
    :data:`CONTACT_M` — is not apart).

    Two rectangles are apart iff one of their four edge directions separates them, and on each axis the
    test needs no corners: the centre offset projected on the axis against the sum of both boxes'
    projected half-extents — box b's on a's heading axis is ``bl·|cos Δ| + bw·|sin Δ|`` (Δ = relative
    yaw), and so on. Callers that test many pairs of few boxes pass the cosines and sines precomputed.
    Compiled (numba) for arrays — :func:`separating_axis_overlap` — and for one pair of boxes at a time —
    the rollout's collision loop (``rollout._collision_rows``)."""
    al, aw = al + CONTACT_M, aw + CONTACT_M  # a grown by CONTACT_M: every axis' threshold grows by ≥ that
    c = np.abs(ca * cb + sa * sb)  # |cos Δ|
    s = np.abs(sa * cb - ca * sb)  # |sin Δ|
    apart = np.abs(dx * ca + dy * sa) > al + bl * c + bw * s  # a's heading axis
    apart |= np.abs(dy * ca - dx * sa) > aw + bl * s + bw * c  # a's lateral axis
    apart |= np.abs(dx * cb + dy * sb) > bl + al * c + aw * s  # b's heading axis
    apart |= np.abs(dy * cb - dx * sb) > bw + al * s + aw * c  # b's lateral axis
    return apart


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
    """Cumulative arc length ``(..., P)`` of polylines ``(..., P, 2)``, starting at 0.

    Compiled (:func:`_arc_length_rows`): in numpy its five passes and their temporaries cost ~0.1 ms for
    the 16 × 571-point candidate paths of an Alg. 2 step, several times the arithmetic."""
    path = np.asarray(path, dtype=np.float64)
    P = path.shape[-2]
    if path.size == 0:
        return np.zeros(path.shape[:-1])
    rows = np.ascontiguousarray(path).reshape(-1, P, 2)
    return _arc_length_rows(rows).reshape(path.shape[:-1])


@njit(cache=True, error_model="numpy")
def _arc_length_rows(paths):
    """``(G, P, 2)`` → ``(G, P)``: per polyline, 0 and then the running sum of its segment lengths
    √(dx² + dy²), summed in order — the values of ``cumsum(sqrt(dx·dx + dy·dy))``, bit for bit."""
    G, P = paths.shape[0], paths.shape[1]
    cum = np.zeros((G, P))
    for g in range(G):
        total = 0.0
        for k in range(1, P):
            dx, dy = paths[g, k, 0] - paths[g, k - 1, 0], paths[g, k, 1] - paths[g, k - 1, 1]
            total += np.sqrt(dx * dx + dy * dy)
            cum[g, k] = total
    return cum


def as_complex(points: np.ndarray) -> np.ndarray:
    """Points ``(..., 2)`` as complex numbers ``x + iy`` ``(...)``."""
    points = np.asarray(points, dtype=np.float64)
    return points[..., 0] + 1j * points[..., 1]


def as_points(z: np.ndarray) -> np.ndarray:
    """Complex numbers ``(...)`` as points ``(..., 2)``."""
    return np.stack([z.real, z.imag], axis=-1)


# --------------------------------------------------------------------------- path queries (compiled)
# The closest point and the point at an arc length of a polyline, for one query at a time: the lateral
# controller asks both every frame, for the simulated ego and for every rollout candidate, and the
# rollout runs them inside its compiled frame loop (``rollout._rollout_rows``). Compiled with numba:
# in numpy, a rollout frame of a few dozen candidates costs its ~40 calls' overhead (~2 µs each), not
# their arithmetic. :class:`PathTable` is the batched front end for Python callers.

SLIDE = 8
"""Segments a search looks at per slide beyond the edge of what it has looked at (:func:`closest_on_path`)."""


@njit(cache=True, error_model="numpy")
def _closest_between(x: float, y: float, path: np.ndarray, lo: int, hi: int):
    """The closest of segments ``lo … hi − 1`` of ``path (P, 2)`` to the point (x, y): ``(segment, foot
    parameter t ∈ [0, 1], squared distance)``. Ties go to the earlier segment; zero-length segments never
    win (their neighbours hold the same point); none left → ``(lo, 0, ∞)``."""
    best, best_t, best_d = lo, 0.0, np.inf
    for j in range(lo, hi):
        ax, ay = path[j + 1, 0] - path[j, 0], path[j + 1, 1] - path[j, 1]
        len2 = ax * ax + ay * ay
        if not len2 > 0.0:
            continue
        qx, qy = x - path[j, 0], y - path[j, 1]
        t = min(max((qx * ax + qy * ay) / len2, 0.0), 1.0)
        ex, ey = qx - t * ax, qy - t * ay
        d = ex * ex + ey * ey
        if d < best_d:
            best, best_t, best_d = j, t, d
    return best, best_t, best_d


@njit(cache=True, error_model="numpy")
def closest_on_path(x: float, y: float, path: np.ndarray, cum: np.ndarray, hint: int):
    """Closest point of ``path (P, 2)`` (arc lengths ``cum (P,)``) to (x, y): ``(s [m], segment)``.

    ``hint < 0`` searches every segment. Otherwise the search looks at segments ``hint − 2 … hint + 2``
    and slides on, :data:`SLIDE` segments at a time, while the closest is at the edge of what it has
    looked at (the distance may fall further beyond). That is the global answer whenever it lies in the
    valley of the distance around the hint — always, unless another stretch of the path comes as close.
    Ties go to the earlier segment.
    """
    n = len(cum) - 1
    if hint < 0:
        j, t, d = _closest_between(x, y, path, 0, n)
    else:
        lo, hi = max(hint - 2, 0), min(hint + 3, n)
        j, t, d = _closest_between(x, y, path, lo, hi)
        if d == np.inf:  # only zero-length segments in the window: nothing to slide from
            j, t, d = _closest_between(x, y, path, 0, n)
        elif j == hi - 1:
            while j == hi - 1 and hi < n:
                lo, hi = hi, min(hi + SLIDE, n)
                j2, t2, d2 = _closest_between(x, y, path, lo, hi)
                if not d2 < d:  # the edge segment is the closest after all
                    break
                j, t, d = j2, t2, d2
        elif j == lo:
            while j == lo and lo > 0:
                lo, hi = max(lo - SLIDE, 0), lo
                j2, t2, d2 = _closest_between(x, y, path, lo, hi)
                if not d2 <= d:  # the earlier segment wins a tie
                    break
                j, t, d = j2, t2, d2
    return cum[j] + t * (cum[j + 1] - cum[j]), j


@njit(cache=True, error_model="numpy")
def segment_at(cum: np.ndarray, s: float, lo: int = 0) -> int:
    """The segment of arc length ``s`` [m] on a path with arc lengths ``cum (P,)``; before the start and
    past the end, the end segments (which :func:`point_along` extends straight). A bisection over
    ``cum[lo:]`` — ``lo``: a segment known to start at or before ``s`` (the lateral controller's
    projection, for a point ahead of it), else the whole path — as ``np.searchsorted(cum, s, "right") − 1``."""
    if not cum[lo] <= s:
        lo = 0
    a, b = lo, len(cum)  # cum[a] ≤ s (or a = 0), and the last knot ≤ s is before b
    while b - a > 1:
        m = (a + b) // 2
        if cum[m] <= s:
            a = m
        else:
            b = m
    return min(a, len(cum) - 2)


@njit(cache=True, error_model="numpy")
def point_along(path: np.ndarray, cum: np.ndarray, s: float, j: int):
    """The point ``(x, y)`` at arc length ``s`` [m] on segment ``j`` (:func:`segment_at` of ``s``) of
    ``path (P, 2)``; before the start and past the end the path extends along its end segments."""
    k = (s - cum[j]) / max(cum[j + 1] - cum[j], 1e-9)
    return path[j, 0] + k * (path[j + 1, 0] - path[j, 0]), path[j, 1] + k * (path[j + 1, 1] - path[j, 1])


@njit(cache=True, error_model="numpy")
def _project_rows(paths, cum, rows, xy, hints):
    B = len(rows)
    s, seg = np.empty(B), np.empty(B, dtype=np.int64)
    for b in range(B):
        g = rows[b]
        s[b], seg[b] = closest_on_path(xy[b, 0], xy[b, 1], paths[g], cum[g], hints[b])
    return s, seg


@njit(cache=True, error_model="numpy")
def _points_at_rows(paths, cum, rows, s):
    B, K = s.shape
    out = np.empty((B, K, 2))
    for b in range(B):
        g = rows[b]
        for k in range(K):
            out[b, k, 0], out[b, k, 1] = point_along(paths[g], cum[g], s[b, k], segment_at(cum[g], s[b, k]))
    return out


class PathTable:
    """Closest-point and arc-length queries on ``G`` polylines ``(G, P, 2)``: B queries, query b on path
    ``rows[b]`` — the batched front end of :func:`closest_on_path` and :func:`point_along`, which the
    lateral controller and the rollout call per query in compiled code.

    Arc lengths before the start or past the end land on the end segments, extended straight.
    """

    def __init__(self, paths: np.ndarray, cum: np.ndarray | None = None, rows: np.ndarray | None = None):
        """``paths (G, P, 2)`` (P ≥ 2) with arc lengths ``cum (G, P)`` (computed when None); queries on paths
        ``rows (B,)`` (None: one per path)."""
        self.paths = np.ascontiguousarray(paths, dtype=np.float64)
        assert self.paths.ndim == 3 and self.paths.shape[1] >= 2 and self.paths.shape[2] == 2, self.paths.shape
        self.cum = np.ascontiguousarray(arc_length(self.paths) if cum is None else cum, dtype=np.float64)
        self.rows = np.arange(len(self.paths)) if rows is None else np.asarray(rows, dtype=np.int64)
        self.n_points = self.paths.shape[1]

    @property
    def points(self) -> np.ndarray:
        """``(G, P)`` the paths as complex numbers x + iy."""
        return self.paths.view(np.complex128)[..., 0]

    def for_rows(self, rows: np.ndarray) -> "PathTable":
        """The same paths queried on ``rows (B,)`` (e.g. ``np.zeros(B, int)``: B queries on path 0)."""
        other = copy(self)
        other.rows = np.asarray(rows, dtype=np.int64)
        return other

    def project(self, z: np.ndarray, hint: np.ndarray | None = None):
        """Closest points on the queries' paths to points ``z (B,)`` (complex): every segment searched, or
        around ``hint (B,)`` segments (:func:`closest_on_path`). Returns ``(s (B,) [m], segment (B,))``."""
        z = np.asarray(z, dtype=np.complex128)
        xy = np.ascontiguousarray(as_points(z)).reshape(-1, 2)
        hints = np.full(len(xy), -1, dtype=np.int64) if hint is None else np.asarray(hint, dtype=np.int64)
        return _project_rows(self.paths, self.cum, self.rows, xy, hints)

    def offset(self, z: np.ndarray, seg: np.ndarray) -> np.ndarray:
        """Signed lateral offset ``(B,)`` [m] of points ``z (B,)`` from segments ``seg (B,)`` (their closest).

        The distance to the closest segment — the perpendicular distance where the foot falls inside it,
        the distance to the path's end point beyond either end — positive on the left of the segment's
        direction, negative on its right. A point on the segment's line (straight ahead of the path's
        end or behind its start) is on neither side and counts as left: it keeps its distance instead of
        getting 0."""
        a = self.points[self.rows, seg]
        ab = self.points[self.rows, seg + 1] - a
        ap = z - a
        q = ap * np.conj(ab) / np.maximum(ab.real * ab.real + ab.imag * ab.imag, 1e-12)
        # q's real part: position along the segment (0…1); imaginary: cross(ab, ap)/|ab|²
        dist = np.abs(ap - np.minimum(np.maximum(q.real, 0.0), 1.0) * ab)
        return np.where(q.imag < 0.0, -dist, dist)

    def points_along(self, s: np.ndarray) -> np.ndarray:
        """Points ``(B, ..., 2)`` at arc lengths ``s (B, ...)`` [m] along the queries' paths; before the start
        and past the end the paths extend along their end segments."""
        s = np.asarray(s, dtype=np.float64)
        flat = np.ascontiguousarray(s.reshape(len(self.rows), int(np.prod(s.shape[1:]))))
        return _points_at_rows(self.paths, self.cum, self.rows, flat).reshape(s.shape + (2,))

    def point_at(self, s: np.ndarray) -> np.ndarray:
        """:meth:`points_along` as complex numbers x + iy ``(B, ...)``."""
        out = self.points_along(s)
        return out[..., 0] + 1j * out[..., 1]


@njit(cache=True, error_model="numpy")
def nearest_vertex_segments(paths, x, y):
    """``(G,)`` per polyline of ``paths (G, P, 2)``, the segment that starts at its vertex nearest to the
    point (x, y) (the last segment for the last vertex; ties: the first vertex)."""
    G, P = paths.shape[0], paths.shape[1]
    out = np.empty(G, dtype=np.int64)
    for g in range(G):
        best, arg = np.inf, 0
        for k in range(P):
            dx, dy = paths[g, k, 0] - x, paths[g, k, 1] - y
            d2 = dx * dx + dy * dy
            if d2 < best:
                best, arg = d2, k
        out[g] = min(arg, P - 2)
    return out


def project_on_path(path: np.ndarray, points: np.ndarray, cum: np.ndarray | None = None):
    """Closest point of polylines to query points.

    Args:
        path: ``(B, P, 2)`` polylines; ``points``: ``(B, 2)``; ``cum``: optional ``(B, P)`` arc lengths.
    Returns:
        ``(s, d, seg)``: arc length of the projection ``(B,)`` [m], signed lateral offset ``(B,)`` [m] and
        the index of the closest segment ``(B,)`` (ties: the earlier one). ``d`` is the signed distance
        to the closest segment (:meth:`PathTable.offset`): positive left of its direction, negative
        right; beyond either end of the path it is the distance to the end point, and a point straight
        ahead of the end (or behind the start) on the line's extension counts as left.
    """
    table = PathTable(path, cum)
    z = as_complex(points)
    s, seg = table.project(z)
    return s, table.offset(z, seg), seg


def interpolate_path(path: np.ndarray, s: np.ndarray, cum: np.ndarray | None = None) -> np.ndarray:
    """Points ``(B, K, 2)`` at arc lengths ``s`` ``(B, K)`` along polylines ``(B, P, 2)``.

    Beyond the end the path is extended along its last segment, so look-ahead points never collapse
    onto the final point (a controller aiming at a fixed end point would swerve).
    """
    return PathTable(path, cum).points_along(s)


def resample_path(path: np.ndarray, spacing: float, length: float | None = None) -> np.ndarray:
    """Resample one polyline ``(P, 2)`` to equal arc-length ``spacing`` [m] (linear), ``(M, 2)``."""
    cum = arc_length(path)
    total = cum[-1] if length is None else length
    s = np.arange(0.0, total + 1e-9, spacing)
    return interpolate_path(path[None], s[None], cum[None])[0]


def pchip_resample(points: np.ndarray, spacing: float = 0.1) -> np.ndarray:
    """Smooth sparse waypoints ``(P, 2)`` with a PCHIP curve and resample at ``spacing`` [m] (PDM-Lite's
    lateral controller input). Duplicate consecutive points are dropped first.

    The curve is scipy's ``PchipInterpolator(cum, points, axis=0)`` over the points' arc lengths,
    sampled every ~5 cm and resampled linearly — computed by :func:`_pchip_curve`, which makes
    scipy's arithmetic operation for operation: the same numbers to the bit (tests/test_geometry.py
    holds it to scipy), in ~10 µs where building scipy's interpolator took ~0.2 ms of each student
    frame (a tenth of the frame), and without importing scipy.interpolate (~0.4 s) in every worker."""
    points = np.asarray(points, dtype=np.float64)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=-1) > 1e-6])
    points = np.ascontiguousarray(points[keep])
    if len(points) < 2:
        return np.repeat(points[:1], 2, axis=0)
    cum = arc_length(points)
    if not np.isfinite(cum[-1]):  # as scipy's interpolator refused them
        raise ValueError(f"pchip_resample: waypoints must be finite, got {points.tolist()}")
    fine = _pchip_curve(cum, points, np.linspace(0.0, cum[-1], max(2, int(cum[-1] / 0.05) + 2)))
    return resample_path(fine, spacing)


@njit(cache=True, error_model="numpy")
def _pchip_edge(h0, h1, m0, m1):
    """PCHIP's one-sided three-point end slope, shape-preserving (``PchipInterpolator._edge_case``)."""
    d = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    if np.sign(d) != np.sign(m0):
        return 0.0
    if np.sign(m0) != np.sign(m1) and np.abs(d) > 3.0 * np.abs(m0):
        return 3.0 * m0
    return d


@njit(cache=True, error_model="numpy")
def _pchip_curve(x, y, xs):
    """The PCHIP interpolant of knots ``x (n,)`` (strictly increasing, n ≥ 2), ``y (n, 2)`` at ``xs (K,)``
    within [x0, x_{n−1}]: ``(K, 2)``. scipy.interpolate's steps in scipy's order of operations —
    the knot slopes (``PchipInterpolator._find_derivatives``: the weighted harmonic mean of the
    neighbouring secants, 0 where they differ in sign or one is 0; :func:`_pchip_edge` at the ends;
    the secant with two knots), the cubic Hermite coefficients (``CubicHermiteSpline``) and their
    evaluation on the interval x_i ≤ x < x_{i+1}, the last one closed (``_ppoly.evaluate``)."""
    n, K = len(x), len(xs)
    slope = np.zeros((n, 2))
    for j in range(2):
        if n == 2:
            slope[0, j] = slope[1, j] = (y[1, j] - y[0, j]) / (x[1] - x[0])
            continue
        for k in range(1, n - 1):
            h0, h1 = x[k] - x[k - 1], x[k + 1] - x[k]
            m0, m1 = (y[k, j] - y[k - 1, j]) / h0, (y[k + 1, j] - y[k, j]) / h1
            if not (np.sign(m1) != np.sign(m0) or m1 == 0 or m0 == 0):
                w1, w2 = 2 * h1 + h0, h1 + 2 * h0
                slope[k, j] = 1.0 / ((w1 / m0 + w2 / m1) / (w1 + w2))
        h0, h1 = x[1] - x[0], x[2] - x[1]
        slope[0, j] = _pchip_edge(h0, h1, (y[1, j] - y[0, j]) / h0, (y[2, j] - y[1, j]) / h1)
        h0, h1 = x[n - 1] - x[n - 2], x[n - 2] - x[n - 3]
        slope[n - 1, j] = _pchip_edge(h0, h1, (y[n - 1, j] - y[n - 2, j]) / h0, (y[n - 2, j] - y[n - 3, j]) / h1)
    out = np.empty((K, 2))
    i = 0
    for q in range(K):
        v = xs[q]
        while i < n - 2 and v >= x[i + 1]:  # xs ascend: the interval only moves on
            i += 1
        s = v - x[i]
        dx = x[i + 1] - x[i]
        for j in range(2):
            secant = (y[i + 1, j] - y[i, j]) / dx
            t = (slope[i, j] + slope[i + 1, j] - 2 * secant) / dx
            c0, c1 = t / dx, (secant - slope[i, j]) / dx - t
            z = s * s
            out[q, j] = 0.0 + y[i, j] + slope[i, j] * s + c1 * z + c0 * (z * s)
    return out


def path_headings(path: np.ndarray) -> np.ndarray:
    """Tangent heading ``(..., P)`` [rad] of polylines ``(..., P, 2)`` (last point repeats the last segment)."""
    d = np.diff(path, axis=-2)
    d = np.concatenate([d, d[..., -1:, :]], axis=-2)
    return np.arctan2(d[..., 1], d[..., 0])
