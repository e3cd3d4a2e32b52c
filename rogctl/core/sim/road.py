"""A highway-env ``Road`` whose neighbour search and collision checks are vectorized.

highway-env's ``Road.neighbour_vehicles`` converts every vehicle's position into the queried lane one at
a time (O(N) Python calls per query, O(N²) per frame) and ``Road.step`` tests all vehicle pairs for
collisions. Here each lane's coordinates of all road users are computed once per frame with numpy
and reused by every query of that frame, and a query is a bisection over the lane's users sorted by
their along-lane coordinate; collisions between background vehicles go through highway-env's polygon
test only for pairs that pass a vectorized radius pre-filter and then one batched separating-axis
test of the boxes grown by the step's travel. The ego's contacts are the world's business
(``World._detect``), not highway-env's, so the ego never gets "crashed" and stays drivable.
"""

from __future__ import annotations

import math
from bisect import bisect_left

import numpy as np
from highway_env.road.road import Road
from highway_env.vehicle.objects import Landmark

from rogctl.core.geometry import PREFILTER_SLACK_M, Box, separating_axis_overlap
from rogctl.core.sim.lanes import LaneLocator, lane_coordinates, lane_gap, local_xy, on_lane_mask


class FastRoad(Road):
    def __init__(self, network, np_random, npc_collisions: bool = True, connected_lanes: bool = False):
        super().__init__(network=network, np_random=np_random, neighbour_vehicles_connected_lanes=connected_lanes)
        self.locator = LaneLocator(network)
        self.npc_collisions = npc_collisions
        self.ego = None
        self._users: list | None = None
        self._positions: np.ndarray | None = None
        self._lane_cache: dict = {}
        self._order_cache: dict = {}
        self._index: dict = {}
        self._link_cache: dict = {}

    # --- per-frame cache --------------------------------------------------------------------------
    def invalidate(self) -> None:
        """Positions changed: forget this frame's lane coordinates."""
        self._users = None
        self._lane_cache.clear()
        self._order_cache.clear()

    def _road_users(self):
        if self._users is None:
            self._users = [v for v in self.vehicles + self.objects if not isinstance(v, Landmark)]
            self._positions = np.array([v.position for v in self._users]).reshape(-1, 2)
            self._index = {id(v): i for i, v in enumerate(self._users)}
        return self._users, self._positions

    def _on_lane(self, lane_index):
        """(s (N,), on-lane mask (N,)) of every road user on ``lane_index``, cached for the frame."""
        cached = self._lane_cache.get(lane_index)
        if cached is None:
            lane = self.network.get_lane(lane_index)
            _, positions = self._road_users()
            s, lat = lane_coordinates(lane, positions)
            cached = (s, on_lane_mask(lane, s, lat, margin=1.0))
            self._lane_cache[lane_index] = cached
        return cached

    def _linked_lanes(self, lane_index):
        """[(lane_index, s offset)] searched for neighbours: the lane, then optionally its successors and
        predecessors (highway-env's ``neighbour_vehicles_connected_lanes``)."""
        if lane_index in self._link_cache:
            return self._link_cache[lane_index]
        links = [(lane_index, 0.0)]
        if self.neighbour_vehicles_connected_lanes:
            lane = self.network.get_lane(lane_index)
            _from, _to, _id = lane_index
            for nxt, lanes in self.network.graph.get(_to, {}).items():
                if lanes:
                    i = _id if _id < len(lanes) else 0
                    links.append(((_to, nxt, i), lane.length))
            for prv_from, to_dict in self.network.graph.items():
                lanes = to_dict.get(_from)
                if lanes:
                    i = _id if _id < len(lanes) else 0
                    links.append(((prv_from, _from, i), -lanes[i].length))
        self._link_cache[lane_index] = links
        return links

    def _lane_order(self, lane_index):
        """The road users on ``lane_index`` (or, first match wins, on its linked lanes) sorted by their
        along-lane coordinate: ``(s (K,), user indices (K,))`` as lists, cached for the frame, and per
        road user ``(N,)`` that coordinate and the offset of the lane it was found on (NaN: on none).

        The sort is stable, so users at equal ``s`` stay in road-user order — the order in which
        highway-env's argmin/argmax scan breaks ties."""
        cached = self._order_cache.get(lane_index)
        if cached is None:
            users, _ = self._road_users()
            s_best, offset_best = np.full(len(users), np.nan), np.full(len(users), np.nan)
            for index, offset in self._linked_lanes(lane_index):
                s, on = self._on_lane(index)
                take = on & np.isnan(s_best)  # first matching lane wins, as in highway-env
                s_best[take] = s[take] + offset
                offset_best[take] = offset
            found = np.flatnonzero(~np.isnan(s_best))
            order = found[np.argsort(s_best[found], kind="stable")]
            cached = (s_best[order].tolist(), order.tolist(), s_best, offset_best)
            self._order_cache[lane_index] = cached
        return cached

    def gap_along(self, vehicle, lane_index, other) -> float:
        """Distance [m] from ``vehicle`` to ``other`` along ``lane_index`` as :meth:`neighbour_vehicles`
        found ``other`` there: on the lane itself, ``RoadObject.lane_distance_to`` on that lane; on a
        linked lane, through that lane's offset.

        highway-env's IDM measures every leader along the vehicle's *current* lane instead. Where the
        leader was found on another lane — the target lane of a lane change or of the road's next
        segment, a connected lane — and the current lane is an arc, that folds a far car close: at a
        roundabout exit a car 36 m down the exit lane "stood" 8 m ahead across the ring's arc, and ring
        traffic stopped there for tens of seconds."""
        lane = self.network.get_lane(lane_index)
        _, _, s_best, offset_best = self._lane_order(lane_index)
        i = self._index.get(id(other))
        offset = float(offset_best[i]) if i is not None else 0.0
        if offset == 0.0 or math.isnan(offset):  # on the lane itself (or not on it at all)
            return lane_gap(lane, vehicle.position, other.position)
        return float(s_best[i]) - local_xy(lane, *vehicle.position.tolist())[0]

    # --- highway-env overrides --------------------------------------------------------------------
    def neighbour_vehicles(self, vehicle, lane_index=None):
        """Same contract as ``Road.neighbour_vehicles``: (preceding, following) road user on the lane."""
        lane_index = lane_index or vehicle.lane_index
        if not lane_index:
            return None, None
        users, _ = self._road_users()
        if not users:
            return None, None
        s_self = local_xy(self.network.get_lane(lane_index), *vehicle.position.tolist())[0]
        if s_self != s_self:  # NaN: nothing is ahead of or behind it
            return None, None
        s_sorted, order, _, _ = self._lane_order(lane_index)
        own = self._index.get(id(vehicle))
        # One bisection per query instead of numpy passes over every road user: the front is the first
        # user at s ≥ s_self, the rear the first (in road-user order) of those at the largest s < s_self.
        p = bisect_left(s_sorted, s_self)
        i = p + (p < len(order) and order[p] == own)
        front = users[order[i]] if i < len(order) else None
        j = p - 1 - (p > 0 and order[p - 1] == own)
        rear = None
        if j >= 0:
            q = bisect_left(s_sorted, s_sorted[j])
            q += order[q] == own  # own is not a candidate; a non-own user at the same s follows it (j > q)
            rear = users[order[q]]
        return front, rear

    def step(self, dt: float) -> None:
        for vehicle in self.vehicles:
            vehicle.step(dt)
        self.invalidate()
        if not self.npc_collisions:
            return
        npcs = [v for v in self.vehicles if v is not self.ego]
        others = npcs + [o for o in self.objects if o.collidable]
        if len(npcs) < 1 or len(others) < 2:
            return
        rows = self._collision_rows(others)
        pos, travel = rows[:, :2], rows[:, 5] * dt
        rad = rows[:, 6] / 2 + travel
        d2 = ((pos[:, None] - pos[None]) ** 2).sum(-1)
        close = d2 <= (rad[:, None] + rad[None]) ** 2
        n = len(npcs)
        ii, jj = np.nonzero(np.triu(close[:n], k=1))
        if len(ii):
            ii, jj = self._may_touch(rows[:, :5], ii, jj, travel)
        for i, j in zip(ii.tolist(), jj.tolist()):
            npcs[i].handle_collisions(others[j], dt)

    @staticmethod
    def _collision_rows(objects) -> np.ndarray:
        """``(N, 7)`` per object, in one pass: its box (x, y, length, width, yaw — the :class:`Box`
        layout), |speed| [m/s] and highway-env's ``diagonal`` [m]."""
        return np.array([(*o.position, o.LENGTH, o.WIDTH, o.heading, abs(getattr(o, "speed", 0.0)), o.diagonal) for o in objects], dtype=np.float64).reshape(-1, 7)

    @staticmethod
    def _may_touch(boxes: np.ndarray, ii: np.ndarray, jj: np.ndarray, travel: np.ndarray):
        """The pairs ``(ii, jj)`` of ``boxes (N, 5)`` that highway-env's polygon test could find touching in
        this step (or about to). Box i grown on every side by both objects' travel in the step (``travel
        (N,)`` [m]) plus :data:`PREFILTER_SLACK_M` still apart from box j (one exact separating-axis test
        for all pairs) → on that axis the two boxes stay apart however each moves in the step, so
        ``handle_collisions`` would find them neither intersecting nor about to and change nothing."""
        a, b = boxes[ii], boxes[jj]
        grow = 2.0 * (travel[ii] + travel[jj] + PREFILTER_SLACK_M)
        a[:, Box.LENGTH] += grow
        a[:, Box.WIDTH] += grow
        keep = separating_axis_overlap(a, b)
        return ii[keep], jj[keep]
