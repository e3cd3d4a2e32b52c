"""Routes: a centerline through the road network with scripted lane changes (DESIGN §3).

A route is built from legs — (lane, s_from, s_to) pieces of lane centerlines. Two consecutive legs on
the same road but different lanes are a lane change: the gap between them is bridged with the cosine
ease of the paper, E(u) = (1 − cos πu)/2, between the two lanes' centrelines. The result is resampled
at 0.1 m (the controllers' resolution) with per-point speed limit, junction mask, lane width, road and
the heading of the lane the point belongs to (through a lane change, the lanes' own direction, not the
blend's: what "across the road" means there).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rogctl.core.geometry import arc_length, path_headings, project_on_path
from rogctl.core.sim.lanes import lane_positions

ROUTE_SPACING_M = 0.1


@dataclass(frozen=True)
class RouteLeg:
    lane_index: tuple
    s_from: float
    s_to: float


def cosine_ease(u: np.ndarray) -> np.ndarray:
    """E(u) = (1 − cos πu) / 2 on [0, 1] (paper App. D.3)."""
    return 0.5 * (1.0 - np.cos(np.pi * np.clip(u, 0.0, 1.0)))


@dataclass
class Route:
    """Centerline ``points (M, 2)`` at 0.1 m with arc length ``s (M,)`` [m], ``heading (M,)`` [rad] (of
    the centerline), ``speed_limit (M,)`` [m/s], ``junction (M,)`` bool, ``lane_change (M,)`` bool,
    ``lane_width (M,)`` [m], ``road (M,)`` int, an index into ``roads`` (the (from, to) road of the point),
    and ``lane_heading (M,)`` [rad]: the direction of the lane there — the centerline's own heading except
    through a lane change, where the centerline cuts across the lanes at a slant."""

    points: np.ndarray
    s: np.ndarray
    heading: np.ndarray
    speed_limit: np.ndarray
    junction: np.ndarray
    lane_change: np.ndarray
    lane_width: np.ndarray
    road: np.ndarray
    roads: list
    lane_heading: np.ndarray
    legs: list = field(default_factory=list)

    @property
    def length_m(self) -> float:
        return float(self.s[-1])

    def index_at(self, s):
        """Index of the route point nearest to arc length ``s`` [m] (halves round to even), clipped to the
        route: an ``int`` for a number, an int64 array for an array ``(...)``."""
        last = len(self.s) - 1
        if np.ndim(s) == 0:
            # The experts and the world ask for one index about a dozen times a frame: numpy's clip and
            # round on one number cost ~20 µs, this ~1 µs. Python's round also rounds halves to even.
            return min(max(round(float(s) / ROUTE_SPACING_M), 0), last)
        return np.clip(np.round(np.asarray(s) / ROUTE_SPACING_M).astype(np.int64), 0, last)

    def window(self, s_from: float, s_to: float) -> np.ndarray:
        """Centerline points between two arc lengths, ``(K, 2)`` (at least 2 points)."""
        i0, i1 = self.index_at(s_from), self.index_at(s_to)
        i1 = max(i1, i0 + 1)
        return self.points[i0 : i1 + 1]

    def project(self, xy: np.ndarray, s_hint: float, back_m: float = 10.0, ahead_m: float = 40.0):
        """Project a point on the route near ``s_hint``: returns (s [m], signed lateral offset [m]).
        Searching a window around the last known progress keeps this O(window), not O(route)."""
        i0 = int(self.index_at(s_hint - back_m))
        i1 = int(self.index_at(s_hint + ahead_m)) + 1
        seg = self.points[i0 : max(i1, i0 + 2)]
        s, d, _ = project_on_path(seg[None], np.asarray(xy, np.float64)[None, :2])
        return float(s[0] + self.s[i0]), float(d[0])


def build_route(network, legs: list[RouteLeg], junction_lanes: set = frozenset(), default_speed_limit: float = 20.0) -> Route:
    """Sample ``legs`` through ``network`` into a :class:`Route` (see module docstring)."""
    pieces, limits, junc, change, width, road_ids, lane_dirs = [], [], [], [], [], [], []
    roads: list = []

    def road_id(lane_index):
        key = lane_index[:2]
        if key not in roads:
            roads.append(key)
        return roads.index(key)

    def sample_leg(leg: RouteLeg):
        lane = network.get_lane(leg.lane_index)
        n = max(2, int(np.ceil(abs(leg.s_to - leg.s_from) / 0.05)) + 1)
        s = np.linspace(leg.s_from, leg.s_to, n)
        return lane_positions(lane, s), lane

    for k, leg in enumerate(legs):
        pts, lane = sample_leg(leg)
        if k > 0 and legs[k - 1].lane_index[:2] == leg.lane_index[:2] and legs[k - 1].lane_index != leg.lane_index:
            prev = legs[k - 1]
            lane_a = network.get_lane(prev.lane_index)
            gap = np.linspace(prev.s_to, leg.s_from, max(2, int((leg.s_from - prev.s_to) / 0.05)))
            e = cosine_ease((gap - prev.s_to) / max(leg.s_from - prev.s_to, 1e-6))
            pa, pb = lane_positions(lane_a, gap), lane_positions(lane, gap)
            blend = (1 - e)[:, None] * pa + e[:, None] * pb
            pieces.append(blend)
            limits.append(np.full(len(blend), lane.speed_limit or default_speed_limit))
            junc.append(np.zeros(len(blend), bool))
            change.append(np.ones(len(blend), bool))
            width.append(np.full(len(blend), lane.width_at(0.0)))
            road_ids.append(np.full(len(blend), road_id(leg.lane_index)))
            lane_dirs.append(path_headings(pb))  # the lanes run side by side (one road)
        pieces.append(pts)
        limits.append(np.full(len(pts), lane.speed_limit or default_speed_limit))
        junc.append(np.full(len(pts), leg.lane_index in junction_lanes or leg.lane_index[:2] in junction_lanes))
        change.append(np.zeros(len(pts), bool))
        width.append(np.full(len(pts), lane.width_at(0.0)))
        road_ids.append(np.full(len(pts), road_id(leg.lane_index)))
        lane_dirs.append(path_headings(pts))

    dense = np.concatenate(pieces)
    attrs = [np.concatenate(a) for a in (limits, junc, change, width, road_ids, lane_dirs)]
    keep = np.concatenate([[True], np.linalg.norm(np.diff(dense, axis=0), axis=-1) > 1e-6])
    dense = dense[keep]
    attrs = [a[keep] for a in attrs]
    cum = arc_length(dense)
    s = np.arange(0.0, cum[-1], ROUTE_SPACING_M)
    # Resample positions and carry each attribute from the nearest dense sample.
    points = np.column_stack([np.interp(s, cum, dense[:, 0]), np.interp(s, cum, dense[:, 1])])
    nearest = np.clip(np.searchsorted(cum, s), 0, len(cum) - 1)
    limit, junction, lane_change, lane_width, road, lane_heading = (a[nearest] for a in attrs)
    return Route(
        points=points,
        s=s,
        heading=path_headings(points),
        speed_limit=limit.astype(np.float64),
        junction=junction.astype(bool),
        lane_change=lane_change.astype(bool),
        lane_width=lane_width.astype(np.float64),
        road=road.astype(np.int64),
        roads=roads,
        legs=list(legs),
        lane_heading=lane_heading.astype(np.float64),
    )
