"""Oriented boxes, separating-axis overlap, polylines and ego-frame transforms (DESIGN §6).

Boxes are ``(..., 5)`` arrays of x, y, length, width, yaw (:class:`Box`). Polylines are ``(..., P, 2)``.
Every function broadcasts over leading batch axes; nothing loops over boxes or points in Python.

Each idea is here once: the separating-axis test (:func:`obb_apart`) behind every collision check —
:func:`boxes_overlap` (world contacts, TTC, diagnose, experts) and ``rollout.collision_table`` — and the
closest point / point at an arc length of a polyline (:class:`PathTable`) behind :func:`project_on_path`,
:func:`interpolate_path` and the lateral controller.
"""

from __future__ import annotations

from copy import copy
from enum import IntEnum
from functools import cached_property, lru_cache

import numpy as np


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


def obb_apart(dx, dy, ca, sa, al, aw, cb, sb, bl, bw) -> np.ndarray:
    """The separating-axis test itself, on broadcastable parts of two oriented boxes: centre offset
    ``dx, dy`` (b − a) [m], heading cosines/sines ``ca, sa`` and ``cb, sb``, half-lengths and half-widths
    ``al, aw`` and ``bl, bw`` [m]. True where the boxes are apart (touching — closer than
    :data:`CONTACT_M` — is not apart).

    Two rectangles are apart iff one of their four edge directions separates them, and on each axis the
    test needs no corners: the centre offset projected on the axis against the sum of both boxes'
    projected half-extents — box b's on a's heading axis is ``bl·|cos Δ| + bw·|sin Δ|`` (Δ = relative
    yaw), and so on. Callers that test many pairs of few boxes pass the cosines and sines precomputed."""
    al, aw = al + CONTACT_M, aw + CONTACT_M  # a grown by CONTACT_M: every axis' threshold grows by ≥ that
    c = np.abs(ca * cb + sa * sb)  # |cos Δ|
    s = np.abs(sa * cb - ca * sb)  # |sin Δ|
    apart = np.abs(dx * ca + dy * sa) > al + bl * c + bw * s  # a's heading axis
    apart |= np.abs(dy * ca - dx * sa) > aw + bl * s + bw * c  # a's lateral axis
    apart |= np.abs(dx * cb + dy * sb) > bl + al * c + aw * s  # b's heading axis
    apart |= np.abs(dy * cb - dx * sb) > bw + al * s + aw * c  # b's lateral axis
    return apart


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
    d = np.diff(path, axis=-2)
    return _cumulative_length(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1])


def _cumulative_length(len2: np.ndarray) -> np.ndarray:
    """``(..., P)`` arc lengths, starting at 0, from squared segment lengths ``(..., P − 1)``."""
    cum = np.zeros(len2.shape[:-1] + (len2.shape[-1] + 1,))
    np.cumsum(np.sqrt(len2), axis=-1, out=cum[..., 1:])
    return cum


def as_complex(points: np.ndarray) -> np.ndarray:
    """Points ``(..., 2)`` as complex numbers ``x + iy`` ``(...)``."""
    points = np.asarray(points, dtype=np.float64)
    return points[..., 0] + 1j * points[..., 1]


def as_points(z: np.ndarray) -> np.ndarray:
    """Complex numbers ``(...)`` as points ``(..., 2)``."""
    return np.stack([z.real, z.imag], axis=-1)


def _padded_empty(G: int, n: int, pad: int) -> tuple[np.ndarray, np.ndarray]:
    """An uninitialised complex ``(G, n + 2·pad)`` table and its middle ``(G, n)``, to be written in place;
    :func:`_fill_pads` then repeats each row's first and last entry ``pad`` times on either side."""
    out = np.empty((G, n + 2 * pad), dtype=np.complex128)
    return out, out[:, pad : pad + n]


def _fill_pads(out: np.ndarray, pad: int, left=None) -> np.ndarray:
    """Fill the pads of a table from :func:`_padded_empty` (``left``: a fill for the left pads instead of
    the first entry); returns the table flat ``(G·(n + 2·pad),)``."""
    out[:, :pad] = out[:, pad : pad + 1] if left is None else left
    out[:, -pad:] = out[:, -pad - 1 : -pad]
    return out.reshape(-1)


def _scale_into(out: np.ndarray, z: np.ndarray, k: np.ndarray, conj: bool = False) -> np.ndarray:
    """``out = z·k`` (or ``conj(z)·k``) for complex ``z`` and real ``k``, part by part: the complex product
    numpy would compute first casts ``k`` to complex and then multiplies by its zero imaginary part too,
    four times the work for the same numbers (equal for finite values, up to the sign of a zero)."""
    np.multiply(z.real, k, out=out.real)
    np.multiply(z.imag, k, out=out.imag)
    if conj:
        np.negative(out.imag, out=out.imag)
    return out


#: Bounds of per-frame clips as numpy scalars: a Python float is converted anew on every ufunc call
#: (a third of the call's cost on a 3-element array).
_ZERO, _ONE = np.float64(0.0), np.float64(1.0)


@lru_cache(maxsize=None)
def _row_starts(n: int, k: int) -> np.ndarray:
    """A shared, read-only ``np.arange(n) * k``: where each row starts in a flat ``(n, k)`` array."""
    out = np.arange(n) * k
    out.flags.writeable = False
    return out


@lru_cache(maxsize=None)
def _window_edges(size: int) -> np.ndarray:
    """``(size,)`` bool, True at the first and last entry of a search window."""
    out = np.zeros(size, dtype=bool)
    out[[0, -1]] = True
    out.flags.writeable = False
    return out


_SLIDE = 9
"""Segments a sliding search looks at per slide (:meth:`PathTable.project`): the closest so far, the one
behind it and 7 more in the direction the distance falls."""
_SLIDE_AHEAD, _SLIDE_BACK = np.arange(-1, _SLIDE - 1), np.arange(2 - _SLIDE, 2)


def _closest(z: np.ndarray, a: np.ndarray, ab: np.ndarray, f: np.ndarray):
    """The closest to points ``z (B,)`` of K candidate segments each, given by start ``a``, direction ``ab``
    and projection factor ``f = conj(ab)/|ab|²`` ``(B, K)`` (complex): ``(column (B,), foot parameter
    t ∈ [0, 1] (B,), flat index (B,) of the column in a (B, K) array)``. Ties go to the earlier column.
    The one foot-point computation of :class:`PathTable`, global or windowed."""
    ap = z[:, None] - a
    t = np.minimum(np.maximum((ap * f).real, _ZERO), _ONE)
    best = np.abs(ap - t * ab).argmin(1)
    flat = best + _row_starts(*a.shape)  # take() on it: half the cost of indexing by (rows, best)
    return best, t.take(flat), flat


def _tabulated(build):
    """A :class:`PathTable` table built on first use and kept in the table's ``_tables`` dict, which the
    copies of :meth:`PathTable.for_rows` share (``cached_property`` would cache per copy)."""
    name = build.__name__

    def get(self):
        tables = self._tables
        if name not in tables:
            tables[name] = build(self)
        return tables[name]

    get.__doc__ = build.__doc__
    return property(get)


class PathTable:
    """Closest-point and arc-length queries on ``G`` polylines, prepared once for many lookups: the lateral
    controller asks both every frame, for the simulated ego and for every rollout candidate (DESIGN §5).

    A table answers B queries, query b on path ``rows[b]``. Points are complex numbers ``x + iy`` here,
    so one numpy call moves a 2-D point. The segment tables are flat ``(G·Q,)``: segment j of path g
    (vertex j → j + 1) is row ``g·Q + pad + j``, ``Q = P − 1 + 2·pad``, and the ``pad`` rows on either side
    of a path's segments copy its first and last segment. A search window may therefore run off either
    end, and an arc length before the start or past the end lands on the end segment, extended straight,
    with no clipping: a copy interpolates exactly like its segment and, after the end, projects like it
    (ties go to the segment itself); the copies before the start never win a search.

    The tables are built on first use — and shared by the copies :meth:`for_rows` makes for other
    queries on the same paths —, in two groups: the closest-point search (``a`` segment start —
    moved far away where a segment must never win: the copies before the start and zero-length segments,
    whose neighbours hold the same point —, ``ab`` direction, ``f`` projection factor conj(ab)/|ab|²,
    ``s0_length`` arc length at the start + i·length [m]) and arc-length lookups (``c0``, ``c1`` the
    segment's line ``point(s) = c0 + s·c1``; ``knots (G·P,)`` every path's arc lengths, path g's shifted by
    ``g·span``, so one ``searchsorted`` finds the segments of arc lengths on all paths at once — queries
    stay within ``reach_m`` of their path's ends).
    """

    _FAR = 1e15 + 1e15j  # where a segment that must never win a search starts [m]

    def __init__(
        self,
        paths: np.ndarray,
        cum: np.ndarray | None = None,
        rows: np.ndarray | None = None,
        pad: int = 1,
        reach_m: float = 1000.0,
    ):
        """``paths (G, P, 2)`` (P ≥ 2) with arc lengths ``cum (G, P)`` (computed when None); queries on paths
        ``rows (B,)`` (None: one per path); ``pad`` ≥ the farthest a search reaches from a segment (see
        :meth:`project`);
        arc-length queries lie at most ``reach_m`` before or past a path's ends."""
        paths = np.ascontiguousarray(paths, dtype=np.float64)
        assert paths.ndim == 3 and paths.shape[1] >= 2 and paths.shape[2] == 2, paths.shape
        G, P = paths.shape[:2]
        self.pad = max(int(pad), 1)
        self.reach_m = float(reach_m)
        self.rows = np.arange(G) if rows is None else np.asarray(rows, dtype=np.int64)
        self.points = paths.view(np.complex128)[..., 0]  # (G, P), x + iy
        self.ab = self.points[:, 1:] - self.points[:, :-1]
        self.len2 = self.ab.real * self.ab.real + self.ab.imag * self.ab.imag
        if cum is None:  # arc_length(paths), from the segments at hand
            cum = _cumulative_length(self.len2)
        self.cum = np.asarray(cum, dtype=np.float64)
        self._tables = {}  # built on first use, shared with for_rows copies (see _tabulated)
        self.n_points = P
        self.rows_per_path = P - 1 + 2 * self.pad
        self.first_row = self.rows * self.rows_per_path + self.pad

    def _write_segments(self, a: np.ndarray, ab: np.ndarray, f: np.ndarray, s0_length: np.ndarray) -> None:
        """Write the search columns into ``(G, P − 1)`` complex arrays — plain ones (:attr:`_segments`) or
        the middles of padded tables (:attr:`_search`): search start, direction, projection factor, arc
        length at the start + i·length (see the class docstring)."""
        len2, s0 = self.len2, self.cum[:, :-1]
        np.copyto(a, self.points[:, :-1])
        np.copyto(a, self._FAR, where=~(len2 > 0.0))
        np.copyto(ab, self.ab)
        _scale_into(f, self.ab, 1.0 / np.maximum(len2, 1e-12), conj=True)
        s0_length.real = s0
        np.subtract(self.cum[:, 1:], s0, out=s0_length.imag)

    @_tabulated
    def _segments(self):
        """The search columns per path, ``(G, P − 1)`` each (global searches). A table made for windowed
        searches (``pad`` > 1) builds :attr:`_search` anyway, and these are views of its middles then."""
        if self.pad > 1:
            G, n = self.ab.shape
            return tuple(table.reshape(G, self.rows_per_path)[:, self.pad : self.pad + n] for table in self._search)
        columns = tuple(np.empty_like(self.ab) for _ in range(4))
        self._write_segments(*columns)
        return columns

    @_tabulated
    def _search(self):
        """The search columns as padded flat tables ``(G·Q,)`` (windowed searches), written straight into
        the padded tables: a rollout needs only these, never :attr:`_segments` itself."""
        G, n = self.ab.shape
        tables = [_padded_empty(G, n, self.pad) for _ in range(4)]
        self._write_segments(*(middle for _, middle in tables))
        (a, _), *rest = tables
        return (_fill_pads(a, self.pad, left=self._FAR), *(_fill_pads(table, self.pad) for table, _ in rest))

    def for_rows(self, rows: np.ndarray) -> "PathTable":
        """The same paths queried on ``rows (B,)`` (e.g. ``np.zeros(B, int)``: B queries on path 0), sharing
        every table built so far: one tabulation serves the sim's controller and a batch of rollouts."""
        other = copy(self)
        other.rows = np.asarray(rows, dtype=np.int64)
        other.first_row = other.rows * self.rows_per_path + self.pad
        other.__dict__.pop("_key_offset", None)
        return other

    @_tabulated
    def _arc_tables(self):
        """Arc-length lookups, whatever the queries: ``c0``, ``c1`` (flat, padded like the search tables)
        and ``knots (G·Q,)``, each path's arc lengths shifted by ``g·span`` and padded to its ``Q`` segment
        rows — ``pad − 1`` entries below and ``pad`` above any key of the path —, so that a key's
        ``searchsorted`` index is its segment row (before the start and past the end: the end copies)."""
        pad, G, P, Q = self.pad, len(self.cum), self.n_points, self.rows_per_path
        s0 = self.cum[:, :-1]
        c1, c1_mid = _padded_empty(G, P - 1, pad)
        _scale_into(c1_mid, self.ab, 1.0 / np.maximum(self.cum[:, 1:] - s0, 1e-9))
        c0, c0_mid = _padded_empty(G, P - 1, pad)  # point(s) = c0 + s·c1: c0 = start − s0·c1, part by part
        start = self.points[:, :-1]
        np.subtract(start.real, s0 * c1_mid.real, out=c0_mid.real)
        np.subtract(start.imag, s0 * c1_mid.imag, out=c0_mid.imag)
        span, reach = self._span, self.reach_m
        shift = (np.arange(G) * span)[:, None]
        knots = np.empty((G, Q))
        knots[:, : pad - 1] = shift - (reach + 0.5)
        knots[:, pad - 1 : pad - 1 + P] = self.cum + shift
        knots[:, pad - 1 + P :] = shift + (span - reach - 0.5)
        return _fill_pads(c0, pad), _fill_pads(c1, pad), knots.reshape(-1)

    @_tabulated
    def _span(self) -> float:
        """Arc length between the shifts of consecutive paths' knots [m]: each path's keys lie within
        ``reach_m`` of its own ends."""
        return float(self.cum[:, -1].max(initial=0.0)) + 2.0 * self.reach_m + 1.0

    @cached_property
    def _key_offset(self) -> np.ndarray | None:
        """``(B,)`` the shift of each query's path's knots; None when every query is on path 0."""
        return self.rows * self._span if self.rows.any() else None

    def project(self, z: np.ndarray, hint: np.ndarray | None = None, window: np.ndarray | None = None):
        """Closest points on the queries' paths to points ``z (B,)`` (complex).

        Searched: every segment of the path — or, with ``hint (B,)`` segment rows and ``window (W,)`` row
        offsets (``pad`` ≥ max(|offset|, 8)), the segments ``hint + window``, the search sliding on while
        its closest segment is at the edge of what it looked at (the distance may fall further beyond).
        That is the global answer whenever it lies in the valley of the distance around the hint —
        always, unless another stretch of the path comes as close. Ties go to the earlier segment.

        Returns ``(s (B,) [m], row (B,))``: arc length of the closest point and its segment row (a hint
        for the next search; :meth:`segment_index` gives the index in the path).
        """
        if hint is None:
            a, ab, f, s0_length = (column[self.rows] for column in self._segments)  # (B, P-1) each
            j, t, flat = _closest(z, a, ab, f)
            s0_length = s0_length.take(flat)
            return s0_length.real + t * s0_length.imag, self.first_row + j
        a, ab, f, s0_length = self._search
        idx = hint[:, None] + window
        best, t, flat = _closest(z, a.take(idx), ab.take(idx), f.take(idx))
        row = idx.take(flat)
        # Where the closest is at the window's edge, the distance may fall further beyond: search on in
        # that direction, a slide at a time. A slide starts one row behind the closest so far (a row
        # known to be farther, so only the far edge can be a new edge).
        edge = _window_edges(len(window))[best]
        if np.count_nonzero(edge):  # a third of ndarray.any()'s cost, which goes through Python
            forward = best == len(window) - 1  # each edge row's direction, kept while it slides
            while np.count_nonzero(edge):
                r = np.flatnonzero(edge)
                on = forward[r]
                idx = row[r, None] + np.where(on[:, None], _SLIDE_AHEAD, _SLIDE_BACK)
                best, t[r], flat = _closest(z[r], a.take(idx), ab.take(idx), f.take(idx))
                row[r] = idx.take(flat)
                edge = np.zeros(len(z), dtype=bool)
                edge[r] = np.where(on, best == _SLIDE - 1, best == 0)
        s0_length = s0_length.take(row)
        return s0_length.real + t * s0_length.imag, row

    def nearest_vertex_row(self, z: complex) -> np.ndarray:
        """A search hint ``(B,)`` for one point ``z``: the segment starting at each path's nearest vertex."""
        vertex = np.abs(self.points - z).argmin(1)
        return self.first_row + np.minimum(vertex, self.n_points - 2)[self.rows]

    def offset(self, z: np.ndarray, row: np.ndarray) -> np.ndarray:
        """Signed lateral offset ``(B,)`` [m] of points ``z (B,)`` from segment rows ``row (B,)`` (their closest).

        The distance to the closest segment — the perpendicular distance where the foot falls inside it,
        the distance to the path's end point beyond either end — positive on the left of the segment's
        direction, negative on its right. A point on the segment's line (straight ahead of the path's
        end or behind its start) is on neither side and counts as left: it keeps its distance instead of
        getting 0."""
        j = self.segment_index(row)
        _, ab, f, _ = (column[self.rows, j] for column in self._segments)
        ap = z - self.points[self.rows, j]
        q = ap * f  # real part: position along the segment (0…1); imaginary: cross(ab, ap)/|ab|²
        dist = np.abs(ap - np.minimum(np.maximum(q.real, 0.0), 1.0) * ab)
        return np.where(q.imag < 0.0, -dist, dist)

    def segment_index(self, row: np.ndarray) -> np.ndarray:
        """Segment index in its path ``(B,)`` of segment rows (copies map to the end segments)."""
        return np.clip(row % self.rows_per_path - self.pad, 0, self.n_points - 2)

    def rows_at(self, s: np.ndarray) -> np.ndarray:
        """Segment rows holding arc lengths ``s (B, ...)`` [m]; before the start and past the end, the end
        segments' copies."""
        keys, offset = s, self._key_offset
        if offset is not None:
            keys = s + (offset if s.ndim == 1 else offset.reshape((-1,) + (1,) * (s.ndim - 1)))
        return self._arc_tables[2].searchsorted(keys, side="right")

    def point_on(self, s: np.ndarray, row: np.ndarray) -> np.ndarray:
        """Complex points at arc lengths ``s`` on segment rows ``row`` (:meth:`rows_at` of ``s``), same shape."""
        c0, c1, _ = self._arc_tables
        return c0.take(row) + s * c1.take(row)

    def point_at(self, s: np.ndarray) -> np.ndarray:
        """Complex points at arc lengths ``s (B, ...)`` [m] along the queries' paths; before the start and
        past the end the paths extend along their end segments."""
        return self.point_on(s, self.rows_at(s))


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
    s, row = table.project(z)
    return s, table.offset(z, row), table.segment_index(row)


def interpolate_path(path: np.ndarray, s: np.ndarray, cum: np.ndarray | None = None) -> np.ndarray:
    """Points ``(B, K, 2)`` at arc lengths ``s`` ``(B, K)`` along polylines ``(B, P, 2)``.

    Beyond the end the path is extended along its last segment, so look-ahead points never collapse
    onto the final point (a controller aiming at a fixed end point would swerve).
    """
    s = np.asarray(s, dtype=np.float64)
    table = PathTable(path, cum, reach_m=float(np.abs(s).max(initial=0.0)) + 1.0)
    return as_points(table.point_at(s))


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
    from scipy.interpolate import PchipInterpolator  # here: ~0.4 s to import, and only the student needs it

    fine = PchipInterpolator(cum, points, axis=0)(np.linspace(0.0, cum[-1], max(2, int(cum[-1] / 0.05) + 2)))
    return resample_path(fine, spacing)


def path_headings(path: np.ndarray) -> np.ndarray:
    """Tangent heading ``(..., P)`` [rad] of polylines ``(..., P, 2)`` (last point repeats the last segment)."""
    d = np.diff(path, axis=-2)
    d = np.concatenate([d, d[..., -1:, :]], axis=-2)
    return np.arctan2(d[..., 1], d[..., 0])
