"""Vectorized lane-coordinate conversions and a cached lane lookup for highway-env lanes.

highway-env converts one position at a time (``lane.local_coordinates``) and finds a vehicle's lane by
scanning every lane of the network. These helpers convert ``(N, 2)`` positions at once and look up a
vehicle's lane starting from the lane it was on, which is what makes the world fast (DESIGN §3);
:func:`local_xy` converts one point on Python floats, as highway-env does, for the background
vehicles' per-frame calls.
"""

from __future__ import annotations

import math

import numpy as np
from highway_env import utils
from highway_env.road.lane import AbstractLane, CircularLane, SineLane, StraightLane
from highway_env.road.road import LaneIndex, RoadNetwork


def lane_coordinates(lane: AbstractLane, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Longitudinal and lateral lane coordinates ``(N,)``, ``(N,)`` [m] of world positions ``(N, 2)``.

    Matches ``lane.local_coordinates`` exactly on straight and sine lanes, and to the last bit on
    circular ones (``np.hypot`` rounds differently from highway-env's ``np.linalg.norm``: ≤ 3e-13 m
    1 km from the centre, on 14 % of 5,700 points here); other lane types fall back to the scalar
    method. One point on floats: :func:`local_xy`.
    """
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    if isinstance(lane, StraightLane):  # SineLane is a StraightLane subclass
        delta = positions - lane.start
        s = delta @ lane.direction
        lat = delta @ lane.direction_lateral
        if isinstance(lane, SineLane):
            lat = lat - lane.amplitude * np.sin(lane.pulsation * s + lane.phase)
        return s, lat
    if isinstance(lane, CircularLane):
        delta = positions - lane.center
        phi = np.arctan2(delta[:, 1], delta[:, 0])
        phi = lane.start_phase + utils.wrap_to_pi(phi - lane.start_phase)
        r = np.hypot(delta[:, 0], delta[:, 1])
        return lane.direction * (phi - lane.start_phase) * lane.radius, lane.direction * (lane.radius - r)
    coords = np.array([lane.local_coordinates(p) for p in positions]).reshape(-1, 2)
    return coords[:, 0], coords[:, 1]


def lane_positions(lane: AbstractLane, s: np.ndarray, lateral: float = 0.0) -> np.ndarray:
    """World points ``(N, 2)`` [m] at arc lengths ``s (N,)`` [m] and lateral offset ``lateral`` [m]:
    ``lane.position(s_k, lateral)`` for every k, with highway-env's operations in its order on arrays
    (straight, sine and circular lanes), so the same values to the bit; other lane types call the
    lane's own method point by point. Routes sample their legs every 5 cm with it (~5,000 points a
    route, ~3 µs each through the scalar method)."""
    s = np.asarray(s, dtype=np.float64).reshape(-1)
    if isinstance(lane, SineLane):  # before StraightLane: its subclass
        lateral = lateral + lane.amplitude * np.sin(lane.pulsation * s + lane.phase)
        return lane.start + s[:, None] * lane.direction + lateral[:, None] * lane.direction_lateral
    if isinstance(lane, StraightLane):
        return lane.start + s[:, None] * lane.direction + lateral * lane.direction_lateral
    if isinstance(lane, CircularLane):
        phi = lane.direction * s / lane.radius + lane.start_phase
        return lane.center + (lane.radius - lateral * lane.direction) * np.stack([np.cos(phi), np.sin(phi)], axis=-1)
    return np.array([lane.position(si, lateral) for si in s], dtype=np.float64).reshape(-1, 2)


def local_xy(lane: AbstractLane, x: float, y: float) -> tuple[float, float]:
    """``lane.local_coordinates((x, y))`` — longitudinal and lateral coordinate [m] of one world point —
    on Python floats: the same operations in the same order, for a fraction of the cost of highway-env's
    numpy calls on 2-vectors (it is called a few hundred times per frame: IDM gaps, steering, lane
    lookups, neighbour searches).

    Straight, sine and circular lanes; other lane types go through the lane's own method. highway-env's
    values to the last bit (tests/test_world.py): mostly the same bits, but libm's ``math.atan2`` and
    ``math.sqrt`` and the plain products here stand for numpy's ``np.arctan2``, ``np.linalg.norm`` and
    2-vector dot products, which on CPUs with AVX-512 run numpy's own SIMD kernels and fused
    multiply-adds. There ~11 % of points on circular lanes differ by an ulp (≤ 4e-14 m along the lane,
    ≤ 3e-13 m across it 1 km from the centre), and a point on a lane's centre line can get lateral
    0.0 for highway-env's 1e-30 m. numpy's functions would cost ~1.4 µs more per call."""
    p = lane.__dict__.get("_local_xy")
    if p is None:
        p = lane._local_xy = _local_xy_constants(lane)
    kind = p[0]
    if kind == _STRAIGHT or kind == _SINE:
        _, sx, sy, ux, uy, nx, ny, amplitude, pulsation, phase = p
        dx, dy = x - sx, y - sy
        s, lat = dx * ux + dy * uy, dx * nx + dy * ny
        if kind == _SINE:
            lat = lat - amplitude * math.sin(pulsation * s + phase)
        return s, lat
    if kind == _CIRCULAR:
        _, cx, cy, start_phase, direction, radius = p
        dx, dy = x - cx, y - cy
        phi = start_phase + (((math.atan2(dy, dx) - start_phase) + math.pi) % (2 * math.pi) - math.pi)  # utils.wrap_to_pi
        return direction * (phi - start_phase) * radius, direction * (radius - math.sqrt(dx * dx + dy * dy))
    s, lat = lane.local_coordinates(np.array([x, y]))
    return float(s), float(lat)


_STRAIGHT, _SINE, _CIRCULAR, _OTHER = range(4)


def _local_xy_constants(lane: AbstractLane) -> tuple:
    """The lane's constants for :func:`local_xy`, as Python floats (lanes never change once built)."""
    if isinstance(lane, StraightLane):
        sx, sy = lane.start.tolist()
        ux, uy = lane.direction.tolist()
        nx, ny = lane.direction_lateral.tolist()
        if isinstance(lane, SineLane):
            return (_SINE, sx, sy, ux, uy, nx, ny, float(lane.amplitude), float(lane.pulsation), float(lane.phase))
        return (_STRAIGHT, sx, sy, ux, uy, nx, ny, 0.0, 0.0, 0.0)
    if isinstance(lane, CircularLane):
        cx, cy = lane.center.tolist()
        return (_CIRCULAR, cx, cy, float(lane.start_phase), float(lane.direction), float(lane.radius))
    return (_OTHER,)


def lane_gap(lane: AbstractLane, rear: np.ndarray, front: np.ndarray) -> float:
    """``RoadObject.lane_distance_to`` on ``lane``: longitudinal coordinate of the ``front`` position
    ``(2,)`` minus that of the ``rear`` position [m], via :func:`local_xy`."""
    return local_xy(lane, *front.tolist())[0] - local_xy(lane, *rear.tolist())[0]


def on_lane_mask(lane: AbstractLane, s: np.ndarray, lat: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """``lane.on_lane`` for arrays of lane coordinates (assumes constant width, true of our lanes)."""
    return (np.abs(lat) <= lane.width_at(0.0) / 2 + margin) & (
        (s >= -lane.VEHICLE_LENGTH) & (s < lane.length + lane.VEHICLE_LENGTH)
    )


def within_lane(lane: AbstractLane, s, lat, lateral_margin_m: float = 0.0, longitudinal_margin_m: float = 0.0):
    """Whether lane coordinates ``(s, lat)`` (arrays or numbers, :func:`lane_coordinates`) lie within
    ``w/2 + lateral_margin_m`` of the lane's centre line and ``longitudinal_margin_m`` of its ends
    (closed intervals; constant-width lanes, true of ours). The one test of "on a lane" of the outside-
    lanes rule, Alg. 2's lane validity and PDM-Lite's traffic flow; highway-env's own ``on_lane`` (its
    neighbour search) is :func:`on_lane_mask`, and the lane a point belongs to is :class:`LaneLocator`'s."""
    return (
        (np.abs(lat) <= lane.width_at(0.0) / 2 + lateral_margin_m)
        & (s >= -longitudinal_margin_m)
        & (s <= lane.length + longitudinal_margin_m)
    )


#: How far past a lane's ends a point still counts as on it for :func:`on_route_lanes` [m].
ROUTE_LANE_END_SLACK_M = 1.0


def on_route_lanes(network: RoadNetwork, roads: list, roads_at: np.ndarray, points: np.ndarray, margin_m: float,
                   yaw: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """``(M,)`` bool: each of ``points (M, 2)`` lies within w/2 + ``margin_m`` of a lane (and 1 m of its
    ends) of one of its admissible roads — the route's roads ``roads_at (R, M)`` (ids into ``roads``,
    the route's ``(from, to)`` pairs) at R places around the point along the route. With headings
    ``yaw (M,)`` [rad], a point also has to drive along that lane, not against it.

    The one test behind the outside-lanes rule (the ego centre, ``World``) and Alg. 2's lane validity
    (every candidate path point, ``expert/rog.py``): one vectorized pass per lane of the few roads."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    ok = np.zeros(len(points), dtype=bool)
    for road_id in np.unique(roads_at):
        admissible = (roads_at == road_id).any(0)
        _from, _to = roads[int(road_id)]
        for lane in network.graph[_from][_to]:
            s, lat = lane_coordinates(lane, points)
            inside = within_lane(lane, s, lat, margin_m, ROUTE_LANE_END_SLACK_M) & admissible
            if yaw is not None and inside.any():
                inside &= np.cos(yaw - lane.heading_at(s)) > 0.0
            ok |= inside
    return ok


class LaneLocator:
    """Closest-lane lookup that tries the current lane, its neighbours and successors before a full scan.

    A vehicle inside its current lane (0 ≤ s < length, |lat| ≤ w/2) keeps it: on parallel lanes of
    equal width that is exactly the closest lane, and inside junctions it avoids flickering onto a
    crossing lane that happens to be nearer.
    """

    def __init__(self, network: RoadNetwork):
        self.network = network
        self._nearby: dict[LaneIndex, list[LaneIndex]] = {}
        self._lanes: list[tuple[LaneIndex, AbstractLane]] | None = None

    def _candidates(self, index: LaneIndex) -> list[LaneIndex]:
        if index not in self._nearby:
            _from, _to, _ = index
            near = list(self.network.side_lanes(index))
            for nxt, lanes in self.network.graph.get(_to, {}).items():
                near += [(_to, nxt, i) for i in range(len(lanes))]
            self._nearby[index] = near
        return self._nearby[index]

    @staticmethod
    def _inside(lane: AbstractLane, position: np.ndarray) -> bool:
        s, lat = local_xy(lane, *position.tolist())
        return 0.0 <= s < lane.length and abs(lat) <= lane.width_at(s) / 2

    def closest(self, position: np.ndarray, heading: float) -> LaneIndex:
        """``RoadNetwork.get_closest_lane_index(position, heading)``: the lane of least
        ``lane.distance_with_heading`` — |lateral| + the distance past either end + |heading error| —,
        the first of the network's order on a tie; on floats (:func:`local_xy`), the same sum in the same
        order. A vehicle that drove past the end of the road network is in no lane and so was scanned
        for every frame: 13 scans of 9 lanes a frame on the merge route once its traffic has left the
        road, ~0.1 ms each through highway-env's numpy calls on 2-vectors, a fifth of the world step."""
        if self._lanes is None:
            graph = self.network.graph
            self._lanes = [((_from, _to, i), lane) for _from, to_dict in graph.items() for _to, lanes in to_dict.items() for i, lane in enumerate(lanes)]
        x, y = position.tolist()
        best, best_d = None, math.inf
        for index, lane in self._lanes:
            s, r = local_xy(lane, x, y)
            angle = abs(utils.wrap_to_pi(heading - lane.heading_at(s)))
            d = abs(r) + max(s - lane.length, 0) + max(0 - s, 0) + 1.0 * angle
            if d != d:  # NaN: np.argmin's pick
                return index
            if d < best_d or best is None:
                best, best_d = index, d
        return best

    def locate(self, position: np.ndarray, heading: float, current: LaneIndex | None) -> LaneIndex:
        if current is not None:
            if self._inside(self.network.get_lane(current), position):
                return current
            for index in self._candidates(current):
                if self._inside(self.network.get_lane(index), position):
                    return index
        return self.closest(position, heading)
