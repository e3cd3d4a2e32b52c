"""The driving world: highway-env roads and IDM/MOBIL traffic, an ego driven by (throttle, brake, steer),
traffic lights, crossing objects, infractions and route completion at 20 Hz (DESIGN §3).

A frame is: scenario behaviours → every NPC decides (IDM/MOBIL, seeing the signals of the frame
before) → everything moves (the ego through :func:`~rogctl.core.kinematics.ego_step`) → signal update
→ the ego's contacts, route progress and the other infractions are detected. Nothing here uses highway-env's gym envs, rewards or
pandas observations.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from highway_env.vehicle.kinematics import Vehicle

from rogctl.core.geometry import boxes_overlap, make_boxes, to_local
from rogctl.core.kinematics import DT_S, EGO_PARAMS, EgoParams, State, ego_step
from rogctl.core.sim.actors import HELD_CLEARANCE_M, ActorArrays, ActorKind, CrossingObject, HeldVehicle, NpcVehicle, StaticObject
from rogctl.core.sim.infractions import (
    CollisionDeduplicator,
    InfractionEvent,
    InfractionRules,
    collision_events,
    route_time_budget_s,
)
from rogctl.core.sim.lanes import on_route_lanes
from rogctl.core.sim.road import FastRoad
from rogctl.core.sim.route import Route
from rogctl.core.sim.traffic_lights import Signal, SignalController, TrafficLight


@dataclass(frozen=True)
class SceneMeta:
    """What a scene is: scenario type, variant, seed, Bench2Drive ability, route id."""

    scenario: str
    variant: str
    seed: int
    ability: str
    route_id: str = ""


@dataclass(frozen=True)
class WorldConfig:
    """World settings; ``ego_noise`` is the std of an optional actuation noise on steer and throttle
    (off in tests) that makes rollouts approximate, as they are in CARLA (DESIGN §3)."""

    dt_s: float = DT_S
    rules: InfractionRules = InfractionRules()
    ego: EgoParams = EGO_PARAMS
    ego_noise: float = 0.0
    background_radius_m: float = 50.0  # vehicles this close define the background speed [m]
    completion_tolerance_m: float = 1.0  # the route is complete this close to its end [m]
    progress_max_offset_m: float = 8.0  # route points farther than this laterally are not "passed" [m]
    cull_behind_m: float = 120.0  # background vehicles this far behind the ego are removed [m]
    cull_every: int = 20  # ... checked every this many frames


class EgoVehicle(Vehicle):
    """The ego: a highway-env vehicle (so IDM traffic sees it) moved by :func:`ego_step`."""

    LENGTH = EGO_PARAMS.length
    WIDTH = EGO_PARAMS.width
    actor_id = 0

    def __init__(self, road, state: np.ndarray, params: EgoParams = EGO_PARAMS):
        super().__init__(road, state[:2], float(state[State.YAW]), float(state[State.SPEED]))
        self.params = params
        self.controls = np.zeros(3)

    @property
    def state(self) -> np.ndarray:
        return np.array([self.position[0], self.position[1], self.heading, self.speed])

    def act(self, action=None) -> None:  # the ego's controls come from World.step
        pass

    def step(self, dt: float) -> None:
        x, y, yaw, v = ego_step(self.state, self.controls, dt, self.params)
        self.position = np.array([x, y])
        self.heading, self.speed = float(yaw), float(v)
        locator = self.road.locator
        self.lane_index = locator.locate(self.position, self.heading, self.lane_index)
        self.lane = self.road.network.get_lane(self.lane_index)


@dataclass
class FrameLog:
    """Per-frame ego history kept for scoring: arrays grow by one row per frame."""

    state: list = field(default_factory=list)  # (4,) each
    controls: list = field(default_factory=list)  # (3,) each
    traffic_speed: list = field(default_factory=list)  # every vehicle near the ego, stopped ones too [m/s] (LB2 min speed, efficiency)
    speed_limit: list = field(default_factory=list)
    progress_m: list = field(default_factory=list)  # route progress after the frame [m]

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            "state": np.array(self.state).reshape(-1, 4),
            "controls": np.array(self.controls).reshape(-1, 3),
            "traffic_speed": np.array(self.traffic_speed, dtype=np.float64),
            "speed_limit": np.array(self.speed_limit, dtype=np.float64),
            "progress_m": np.array(self.progress_m, dtype=np.float64),
        }


class World:
    """One scene: road, traffic, ego, route, lights, infractions. Build with ``core.sim.scenarios``."""

    def __init__(
        self,
        road: FastRoad,
        route: Route,
        ego_state: np.ndarray,
        meta: SceneMeta,
        signals: list[SignalController] = (),
        junction_lanes: set = frozenset(),
        config: WorldConfig = WorldConfig(),
        seed: int = 0,
        held: Sequence[HeldVehicle] = (),
    ):
        self.road = road
        self._held = sorted(held, key=lambda h: h.release_at_m)  # off the road until the ego reaches them
        self.route = route
        self.meta = meta
        self.config = config
        self.signals = list(signals)
        self.junction_lanes = set(junction_lanes)
        self.rng = np.random.default_rng(seed)
        self.ego = EgoVehicle(road, np.asarray(ego_state, np.float64), config.ego)
        road.vehicles.insert(0, self.ego)
        road.ego = self.ego
        self.frame = 0
        self.time_s = 0.0
        self.events: list[InfractionEvent] = []
        self.end_reason: str | None = None
        self.log = FrameLog()
        self.driven_m = 0.0
        self.outside_m = 0.0
        self._outside_run_m: float | None = None
        self._outside_from = -1  # the frame the open excursion began (its event's frame)
        self.outside_started = False  # the ego left the lanes in this very frame
        self._still_frames = 0  # frames in a row below the blocked speed (frames: a sum of 0.05 s drifts)
        self._dedup = CollisionDeduplicator(config.rules)
        # Parked vehicles are static objects on the road but vehicles to the collision test
        self._parked_vehicles = np.array([o.actor_id for o in road.objects if isinstance(o, StaticObject) and o.parked_vehicle], dtype=np.int64)
        self.progress_s, self._lateral = route.project(self.ego.position, 0.0)
        self.progress_s = max(self.progress_s, 0.0)
        # Where the ego projects on the route now: the centre of the next projection's search window.
        # It follows the ego even where progress stands (more than progress_max_offset_m off the route),
        # so the lateral offset stays the distance to the route, not to the end of a window left behind.
        self._route_s = self.progress_s
        self.time_budget_s = route_time_budget_s(route.length_m, float(route.speed_limit.mean()), config.rules)
        self.route_lights = self._lights_on_route()
        self._update_signals()
        self._actors = None

    # ------------------------------------------------------------------------------------ queries
    @property
    def ego_state(self) -> np.ndarray:
        """``(4,)`` x, y, yaw, speed of the ego."""
        return self.ego.state

    @property
    def ego_box(self) -> np.ndarray:
        s = self.ego_state
        return make_boxes(s[None, :2], s[None, 2], self.ego.LENGTH, self.ego.WIDTH)[0]

    @property
    def lights(self) -> list[TrafficLight]:
        return [light for c in self.signals for light in c.lights]

    @property
    def done(self) -> bool:
        return self.end_reason is not None

    @property
    def rc_pct(self) -> float:
        """Route completion [%]: arc length of the furthest passed route point."""
        if self.end_reason == "completed":
            return 100.0
        return float(np.clip(100.0 * self.progress_s / self.route.length_m, 0.0, 100.0))

    @property
    def in_junction(self) -> bool:
        return bool(self.route.junction[self.route.index_at(self.progress_s)])

    def actors(self) -> ActorArrays:
        """All actors but the ego and invisible stop-line barriers, as arrays (cached per frame)."""
        if self._actors is None:
            users = [v for v in self.road.vehicles if v is not self.ego] + [o for o in self.road.objects if o.collidable and hasattr(o, "actor_id")]
            self._actors = ActorArrays.gather(users)
        return self._actors

    def route_light(self) -> tuple[TrafficLight | None, float]:
        """The next light on the route ahead of the ego front and the distance to its stop line [m]."""
        front = self.progress_s + self.ego.LENGTH / 2
        best, dist = None, np.inf
        for light, s_stop in self.route_lights:
            if s_stop >= front - 0.5 and s_stop - front < dist:
                best, dist = light, s_stop - front
        return best, float(dist)

    # ------------------------------------------------------------------------------------ stepping
    def step(self, controls: np.ndarray) -> list[InfractionEvent]:
        """Advance one frame with ego ``controls (3,)`` (throttle, brake, steer); returns new events."""
        if self.done:
            raise RuntimeError("route already ended: " + str(self.end_reason))
        controls = np.asarray(controls, dtype=np.float64).reshape(3)
        if self.config.ego_noise > 0:
            noise = self.rng.normal(0.0, self.config.ego_noise, 2)
            controls = controls + np.array([noise[0], 0.0, noise[1]])
        prev_xy = self.ego.position.copy()
        self._release_held()
        self._apply_behaviours()
        self.road.act()
        self.ego.controls = controls
        self.road.step(self.config.dt_s)
        for obj in self.road.objects:
            if isinstance(obj, CrossingObject):
                obj.advance(self.config.dt_s, self.ego.position)
        self.road.invalidate()
        self.frame += 1
        self.time_s = self.frame * self.config.dt_s
        self._update_signals()
        self._actors = None
        if self.frame % self.config.cull_every == 0:
            self._cull_far_behind()
        step_m = float(np.linalg.norm(self.ego.position - prev_xy))
        self.driven_m += step_m
        events = self._detect(step_m)
        self.events += events
        return events

    def _cull_far_behind(self) -> None:
        """Drop background vehicles far behind the ego: they can no longer interact with it, and
        highway-env's per-vehicle IDM/MOBIL is the world's main cost."""
        npcs = [v for v in self.road.vehicles if isinstance(v, NpcVehicle)]
        if not npcs:
            return
        local = to_local(np.array([v.position for v in npcs]), self.ego_state[:3])
        far = local[:, 0] < -self.config.cull_behind_m
        if far.any():
            gone = {id(v) for v, f in zip(npcs, far) if f}
            self.road.vehicles = [v for v in self.road.vehicles if id(v) not in gone]
            self.road.invalidate()

    def _update_signals(self) -> None:
        for controller in self.signals:
            controller.update(self.time_s, self.road)
        self.road.invalidate()

    def _release_held(self) -> None:
        """Put the held scenario vehicles (:class:`HeldVehicle`) whose trigger the ego's progress has
        reached on their lanes, relative to the ego; background vehicles where one enters make room."""
        while self._held and self.progress_s >= self._held[0].release_at_m:
            h = self._held.pop(0)
            v, lane = h.vehicle, h.vehicle.lane
            s = lane.local_coordinates(self.ego.position)[0] + h.ahead_m
            self.road.vehicles = [o for o in self.road.vehicles if not (
                isinstance(o, NpcVehicle) and o.lane_index == v.lane_index and -HELD_CLEARANCE_M < lane.local_coordinates(o.position)[0] - s < h.clear_ahead_m)]
            v.position, v.heading = np.array(lane.position(s, 0.0)), float(lane.heading_at(s))
            v.speed, v.target_speed = max(self.ego.speed + h.speed_offset, 0.0), max(self.ego.speed + h.target_offset, 0.0)
            self.road.vehicles.append(v)
            self.road.invalidate()

    def _apply_behaviours(self) -> None:
        ego_pose = self.ego_state[:3]
        for v in self.road.vehicles:
            if not isinstance(v, NpcVehicle):
                continue
            b = v.behaviour
            if v.syncing:
                v.target_speed = self.ego.speed + b.cut_in_sync_mps
            if b.lane_change_after and not v.enable_lane_change and v.script_over:
                v.enable_lane_change = True
            if v.cut_in_pending:
                ahead = to_local(v.position[None], ego_pose)[0, 0] - (v.LENGTH + self.ego.LENGTH) / 2
                lo, hi = v.behaviour.cut_in_gap_m
                if lo <= ahead <= hi:
                    v.force_lane_change(v.behaviour.cut_in_lane)
                    v.behaviour.cut_in_done = True

    def _detect(self, step_m: float) -> list[InfractionEvent]:
        rules = self.config.rules
        state = self.ego_state
        events: list[InfractionEvent] = []
        # 1. Collisions: the ego box against every actor box, one vectorized test.
        actors = self.actors()
        if len(actors):
            contact = boxes_overlap(self.ego_box[None], actors.boxes)
            if contact.any():
                ids = actors.ids[contact]
                kinds = np.where(np.isin(ids, self._parked_vehicles), ActorKind.VEHICLE, actors.kind[contact])
                events += collision_events(self.frame, self.time_s, state[:2], state[State.SPEED], ids, kinds, self._dedup)
        # 2. Route progress, red lights (front crosses a red stop line), deviation.
        prev_front = self.progress_s + self.ego.LENGTH / 2
        s, lateral = self.route.project(state[:2], self._route_s)
        self._route_s, self._lateral = s, lateral
        if abs(lateral) <= self.config.progress_max_offset_m:
            self.progress_s = max(self.progress_s, s)
        front = self.progress_s + self.ego.LENGTH / 2
        for light, s_stop in self.route_lights:
            if prev_front < s_stop <= front and light.state == Signal.RED:
                events.append(InfractionEvent(self.frame, "red_light", light.light_id, state[State.SPEED]))
        # 3. Outside lanes (junctions exempt); one event per excursion carrying its length, logged when
        # it ends (the length is known then) with the frame it began.
        outside = not self.in_junction and not self._on_route_road(state[:2], state[State.YAW])
        self.outside_started = outside and self._outside_run_m is None
        if self.outside_started:
            self._outside_from = self.frame
        if outside:
            self.outside_m += step_m
            self._outside_run_m = (self._outside_run_m or 0.0) + step_m
        else:
            self._close_excursion(events)
        # 4. The background traffic speed and the log. LB2's min speed and Bench2Drive's efficiency
        # (MinimumSpeedRouteTest): every background vehicle, stopped ones too — LB2's background
        # activity lives around the ego, here the vehicles within the radius.
        vehicle = actors.kind == ActorKind.VEHICLE
        near = vehicle & (np.hypot(*(actors.xy - state[:2]).T) <= self.config.background_radius_m) if len(actors) else np.zeros(0, bool)
        self.log.state.append(state)
        self.log.controls.append(self.ego.controls.copy())
        self.log.traffic_speed.append(float(actors.speed[near].mean()) if near.any() else np.nan)
        self.log.speed_limit.append(float(self.route.speed_limit[self.route.index_at(self.progress_s)]))
        self.log.progress_m.append(self.progress_s)
        # 5. Route-ending conditions.
        self._still_frames = self._still_frames + 1 if state[State.SPEED] < rules.blocked_speed else 0
        if self.route.length_m - self.progress_s <= self.config.completion_tolerance_m:
            self._end("completed", events)
        elif abs(lateral) > rules.deviation_m:
            events.append(InfractionEvent(self.frame, "route_deviation", -1, abs(lateral)))
            self._end("route_deviation", events)
        elif self._still_frames >= round(rules.blocked_s / self.config.dt_s):
            events.append(InfractionEvent(self.frame, "agent_blocked"))
            self._end("agent_blocked", events)
        elif self.time_s >= self.time_budget_s:
            events.append(InfractionEvent(self.frame, "route_timeout"))
            self._end("route_timeout", events)
        return events

    def _close_excursion(self, events: list[InfractionEvent]) -> None:
        """Log the open outside-lanes excursion, if any: its length, at the frame it began."""
        if self._outside_run_m is not None:
            events.append(InfractionEvent(self._outside_from, "outside_lanes", -1, self._outside_run_m))
            self._outside_run_m = None

    def _end(self, reason: str, events: list[InfractionEvent]) -> None:
        self._close_excursion(events)
        self.end_reason = reason

    def _on_route_road(self, xy: np.ndarray, yaw: float) -> bool:
        """Is the ego centre within w/2 + margin of a lane of the route's road here (or the roads just
        before/after it), driving along it? (:func:`~rogctl.core.sim.lanes.on_route_lanes`)"""
        idx = self.route.index_at([self.progress_s - 5.0, self.progress_s, self.progress_s + 5.0])
        roads_at = self.route.road[idx][:, None]  # (3, 1)
        return bool(on_route_lanes(self.road.network, self.route.roads, roads_at, xy, self.config.rules.outside_margin_m, yaw)[0])

    def _lights_on_route(self) -> list[tuple[TrafficLight, float]]:
        out = []
        for light in self.lights:
            s, lat = self.route.project(light.position, 0.0, back_m=0.0, ahead_m=self.route.length_m)
            if abs(lat) < 1.0:
                out.append((light, s))
        return out

    def finalize(self) -> None:
        """End an unfinished route (e.g. a frame cap) so the open outside-lanes run is logged."""
        if not self.done:
            self._end("frame_cap", self.events)
