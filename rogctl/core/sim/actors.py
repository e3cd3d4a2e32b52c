"""Background actors: IDM/MOBIL vehicles with scenario behaviours, static objects, crossing objects.

All actors carry an integer ``actor_id`` (stable within a scene) and an :class:`ActorKind`. The world
snapshots them into :class:`ActorArrays`, the one object-level view that the experts, the featurizer
and the metrics read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np
from highway_env import utils
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import Obstacle

from rogctl.core.geometry import Box, make_boxes
from rogctl.core.kinematics import actor_bicycle_step
from rogctl.core.sim.lanes import lane_gap, local_xy


class ActorKind(IntEnum):
    """What an actor is; decides the collision infraction type (DESIGN §3)."""

    VEHICLE = 0
    STATIC = 1
    PEDESTRIAN = 2  # crossing objects: highway-env has no pedestrians


COLLISION_TYPE = {
    ActorKind.VEHICLE: "collision_vehicle",
    ActorKind.STATIC: "collision_static",
    ActorKind.PEDESTRIAN: "collision_pedestrian",
}


@dataclass
class Behaviour:
    """Scripted deviations from plain IDM/MOBIL that scenarios use.

    ``brake_at_s``/``brake_decel``: hard brake to a stop at that sim time, held ``brake_hold_s``.
    ``cut_in_lane``: the lane to force a lane change into once the ego is ``cut_in_gap_m`` behind —
    within ``cut_in_within_s`` of its start, else it drives on without cutting in. ``cut_in_sync_mps``:
    until then it cruises at the ego's speed + this, above the lane's limit if need be (LB2's cut-in
    actors likewise sync their speed with the ego's).
    ``aggressive``: shorter time headway and gap (the OOD "aggressive drivers").
    ``resume_at_m``/``resume_speed``: past that position along its lane [m], the target speed becomes
    ``resume_speed`` [m/s] (the end of a long route's slow-traffic stretch).
    ``lane_change_after``: once its script is over (:attr:`NpcVehicle.script_over`) it changes lanes as
    MOBIL says, like background traffic: a long route's scripted car held to its lane queued behind
    the next event's parked car for good, and the ego behind it.
    Times are the vehicle's own (:attr:`NpcVehicle.sim_time_s`): from its start on the road, which for
    a :class:`HeldVehicle` is its release.
    """

    brake_at_s: float | None = None
    brake_decel: float = 7.0  # [m/s²]
    brake_hold_s: float = 4.0  # [s]
    cut_in_lane: tuple | None = None
    cut_in_gap_m: tuple[float, float] = (4.0, 12.0)  # ego rear → npc rear gap window [m]
    cut_in_within_s: float = float("inf")  # [s]
    cut_in_sync_mps: float | None = None
    lane_change_after: bool = False
    aggressive: bool = False
    resume_at_m: float | None = None
    resume_speed: float = 0.0  # [m/s]
    # Runtime bookkeeping
    stopped_since_s: float | None = field(default=None, repr=False)
    cut_in_done: bool = field(default=False, repr=False)
    resumed: bool = field(default=False, repr=False)
    over: bool = field(default=False, repr=False)  # NpcVehicle.script_over, latched


class NpcVehicle(IDMVehicle):
    """highway-env's IDM/MOBIL vehicle with a cached lane lookup, a speed floor at zero (highway-env lets
    IDM vehicles reverse, which no forecast should have to model) and scenario :class:`Behaviour`."""

    kind = ActorKind.VEHICLE

    def __init__(self, road, position, heading=0.0, speed=0.0, actor_id: int = -1, behaviour: Behaviour | None = None, length: float = 5.0, width: float = 2.0, **kwargs):
        self.LENGTH, self.WIDTH = length, width
        super().__init__(road, position, heading, speed, **kwargs)
        self.actor_id = actor_id
        self.behaviour = behaviour or Behaviour()
        self.sim_time_s = 0.0
        if self.behaviour.aggressive:
            self.TIME_WANTED = 0.6
            self.DISTANCE_WANTED = 2.0 + self.LENGTH
            self.POLITENESS = 0.0
            self.LANE_CHANGE_MIN_ACC_GAIN = 0.05

    # --- highway-env's IDM/MOBIL and vehicle model, on Python floats ----------------------------------
    # IDMVehicle.act, ControlledVehicle.steering_control, IDMVehicle.acceleration / desired_gap and
    # Vehicle.step, line for line, with math instead of numpy calls on scalars (np.clip on a float
    # costs ~2 µs, a 2-vector np.array ~1 µs; they were most of a frame's cost with 30–50 vehicles).
    # tests/test_world.py checks each against the highway-env original on random states.

    def act(self, action=None):
        if not self.crashed:
            self._idm_mobil_act()
        b = self.behaviour
        if b.resume_at_m is not None and not b.resumed and local_xy(self.lane, *self.position.tolist())[0] > b.resume_at_m:
            self.target_speed, b.resumed = b.resume_speed, True
        if b.brake_at_s is not None and self.sim_time_s >= b.brake_at_s:
            if b.stopped_since_s is None and self.speed <= 0.05:
                b.stopped_since_s = self.sim_time_s
            if b.stopped_since_s is None or self.sim_time_s - b.stopped_since_s < b.brake_hold_s:
                self.action["acceleration"] = -b.brake_decel if self.speed > 0 else 0.0

    @property
    def cut_in_pending(self) -> bool:
        """Whether its cut-in (Behaviour.cut_in_lane) may still happen: not made, its time not up."""
        b = self.behaviour
        return b.cut_in_lane is not None and not b.cut_in_done and self.sim_time_s <= b.cut_in_within_s

    @property
    def syncing(self) -> bool:
        """Whether it is keeping pace with the ego for a pending cut-in (Behaviour.cut_in_sync_mps)."""
        return self.behaviour.cut_in_sync_mps is not None and self.cut_in_pending

    @property
    def script_over(self) -> bool:
        """Whether every scripted part of its :class:`Behaviour` has played out: the hard brake held to
        its end, the cut-in made (in the lane it cut into) or called off, the slow stretch left. Once
        true it stays true (``Behaviour.over``), wherever the vehicle drives afterwards."""
        b = self.behaviour
        if not b.over:
            braked = b.brake_at_s is None or (b.stopped_since_s is not None and self.sim_time_s - b.stopped_since_s >= b.brake_hold_s)
            cut = not self.cut_in_pending and (not b.cut_in_done or self.lane_index == b.cut_in_lane)
            b.over = braked and cut and (b.resume_at_m is None or b.resumed)
        return b.over

    def force_lane_change(self, lane_index) -> None:
        """Start a lane change now, whatever MOBIL says (cut-ins)."""
        self.target_lane_index = lane_index
        self.KP_LATERAL = 1 / 0.35  # a sharp cut-in: faster lateral response than highway-env's 0.6 s

    def step(self, dt: float) -> None:
        self.sim_time_s += dt
        self.timer += dt  # IDMVehicle.step
        self._vehicle_step(dt)
        if self.speed < 0.0:
            self.speed = 0.0

    def on_state_update(self) -> None:
        road = self.road
        if road is None:
            return
        locator = getattr(road, "locator", None)
        if locator is None:
            return super().on_state_update()
        self.lane_index = locator.locate(self.position, self.heading, getattr(self, "lane_index", None))
        self.lane = road.network.get_lane(self.lane_index)

    def follow_road(self) -> None:
        """``ControlledVehicle.follow_road``: at the end of the target lane (``lane.after_end``), on to the next."""
        lane = self.road.network.get_lane(self.target_lane_index)
        if local_xy(lane, *self.position.tolist())[0] > lane.length - lane.VEHICLE_LENGTH / 2:
            self.target_lane_index = self.road.network.next_lane(self.target_lane_index, route=self.route, position=self.position, np_random=self.road.np_random)

    def _idm_mobil_act(self) -> None:
        """``IDMVehicle.act``."""
        self.follow_road()
        if self.enable_lane_change:
            self.change_lane_policy()
        steering = min(max(self.steering_control(self.target_lane_index), -self.MAX_STEERING_ANGLE), self.MAX_STEERING_ANGLE)
        # each leader at its distance along the lane it was searched on (FastRoad.gap_along)
        front, rear = self.road.neighbour_vehicles(self, self.lane_index)
        acceleration = self.acceleration(ego_vehicle=self, front_vehicle=front, rear_vehicle=rear, lane_index=self.lane_index)
        if self.lane_index != self.target_lane_index:  # changing lane: the target lane's leader counts too
            front, rear = self.road.neighbour_vehicles(self, self.target_lane_index)
            acceleration = min(acceleration, self.acceleration(ego_vehicle=self, front_vehicle=front, rear_vehicle=rear, lane_index=self.target_lane_index))
        acceleration = min(max(acceleration, -self.ACC_MAX), self.ACC_MAX)
        Vehicle.act(self, {"steering": steering, "acceleration": acceleration})

    def steering_control(self, target_lane_index) -> float:
        """``ControlledVehicle.steering_control``: lateral P → heading reference → heading P → steering."""
        target_lane = self.road.network.get_lane(target_lane_index)
        longitudinal, lateral = local_xy(target_lane, *self.position.tolist())
        lane_future_heading = target_lane.heading_at(longitudinal + self.speed * self.TAU_PURSUIT)
        lateral_speed_command = -self.KP_LATERAL * lateral
        heading_command = math.asin(min(max(lateral_speed_command / utils.not_zero(self.speed), -1.0), 1.0))
        heading_ref = lane_future_heading + min(max(heading_command, -math.pi / 4), math.pi / 4)
        heading_rate_command = self.KP_HEADING * utils.wrap_to_pi(heading_ref - self.heading)
        slip_angle = math.asin(min(max(self.LENGTH / 2 / utils.not_zero(self.speed) * heading_rate_command, -1.0), 1.0))
        steering_angle = math.atan(2 * math.tan(slip_angle))
        return float(min(max(steering_angle, -self.MAX_STEERING_ANGLE), self.MAX_STEERING_ANGLE))

    def acceleration(self, ego_vehicle, front_vehicle=None, rear_vehicle=None, lane_index=None) -> float:
        """``IDMVehicle.acceleration``: free-road term towards the target speed, minus the gap term. The
        gap: along ``lane_index`` as the neighbour search found the leader there
        (:meth:`~rogctl.core.sim.road.FastRoad.gap_along`), or, without one, along the vehicle's lane
        (highway-env's ``lane_distance_to``)."""
        if not ego_vehicle or not isinstance(ego_vehicle, Vehicle):
            return 0
        ego_target_speed = getattr(ego_vehicle, "target_speed", 0)
        if ego_vehicle.lane and ego_vehicle.lane.speed_limit is not None and not getattr(ego_vehicle, "syncing", False):
            ego_target_speed = min(max(ego_target_speed, 0), ego_vehicle.lane.speed_limit)
        acceleration = self.COMFORT_ACC_MAX * (1 - (max(ego_vehicle.speed, 0) / abs(utils.not_zero(ego_target_speed))) ** self.DELTA)
        if front_vehicle:
            if lane_index is not None:
                d = self.road.gap_along(ego_vehicle, lane_index, front_vehicle)
            else:
                d = lane_gap(ego_vehicle.lane, ego_vehicle.position, front_vehicle.position)  # ego_vehicle.lane_distance_to(front_vehicle)
            acceleration -= self.COMFORT_ACC_MAX * (self.desired_gap(ego_vehicle, front_vehicle) / utils.not_zero(d)) ** 2
        return acceleration

    def desired_gap(self, ego_vehicle, front_vehicle=None, projected: bool = True) -> float:
        """``IDMVehicle.desired_gap``: d0 + v·τ + v·Δv / (2√(a·b)), Δv projected on the ego's heading."""
        ab = -self.COMFORT_ACC_MAX * self.COMFORT_ACC_MIN
        if projected:
            cos_e, sin_e = math.cos(ego_vehicle.heading), math.sin(ego_vehicle.heading)
            v_e, v_f, h_f = ego_vehicle.speed, front_vehicle.speed, front_vehicle.heading
            dv = (v_e * cos_e - v_f * math.cos(h_f)) * cos_e + (v_e * sin_e - v_f * math.sin(h_f)) * sin_e
        else:
            dv = ego_vehicle.speed - front_vehicle.speed
        return self.DISTANCE_WANTED + ego_vehicle.speed * self.TIME_WANTED + ego_vehicle.speed * dv / (2 * math.sqrt(ab))

    def _vehicle_step(self, dt: float) -> None:
        """``Vehicle.step``: the kinematic bicycle of highway-env (:func:`~rogctl.core.kinematics.actor_bicycle_step`)."""
        self.clip_actions()
        position = self.position
        position[0], position[1], self.heading, self.speed = actor_bicycle_step(
            float(position[0]), float(position[1]), self.heading, self.speed, self.action["acceleration"], self.action["steering"], self.LENGTH, dt
        )
        if self.impact is not None:
            self.position += self.impact
            self.crashed = True
            self.impact = None
        self.on_state_update()


#: Background vehicles this close [m] (centre to centre, along the lane) behind where a held vehicle
#: enters — and, unless it asks for more room, as close ahead — leave the road to make room for it.
HELD_CLEARANCE_M = 12.0


@dataclass
class HeldVehicle:
    """A scripted vehicle kept off the road until the ego's route progress reaches ``release_at_m``
    [m]; it then enters its own lane ``ahead_m`` [m] ahead of the ego (negative: behind) at the ego's
    speed + ``speed_offset`` [m/s], cruising at the ego's speed + ``target_offset`` (a cut-in that keeps
    pace, ``Behaviour.cut_in_sync_mps``, follows the ego's speed instead), as CARLA's route
    scenarios spawn their actors when the ego reaches the scenario's trigger point. (Placed at the
    start, an event of a long route far ahead drives off before the ego ever catches up with it.)
    Background vehicles in its lane from ``HELD_CLEARANCE_M`` behind to ``clear_ahead_m`` ahead of where it
    enters make room (LB2's background activity likewise leaves space for a scenario's actors)."""

    vehicle: "NpcVehicle"
    release_at_m: float
    ahead_m: float
    speed_offset: float = 0.0
    target_offset: float = 0.0
    clear_ahead_m: float = HELD_CLEARANCE_M


class StaticObject(Obstacle):
    """A parked vehicle, a construction box or a wall: never moves.

    ``parked_vehicle``: a contact with it is a vehicle collision, as in the leaderboard (LB2's parked
    obstacles are vehicles); to everything else it is a static object like the others."""

    kind = ActorKind.STATIC

    def __init__(self, road, position, heading=0.0, length=4.5, width=2.0, actor_id: int = -1, label: str = "obstacle", parked_vehicle: bool = False):
        self.LENGTH, self.WIDTH = length, width
        super().__init__(road, position, heading, 0.0)
        self.actor_id = actor_id
        self.label = label
        self.parked_vehicle = parked_vehicle


class CrossingObject(Obstacle):
    """A small slow pedestrian-like object that walks across the road at constant speed once triggered.

    It starts when the ego comes within ``trigger_m`` of it and stops after ``cross_m`` metres.
    It sits in ``road.objects`` so IDM vehicles stop for it like for any obstacle on their lane.
    """

    kind = ActorKind.PEDESTRIAN

    def __init__(self, road, position, heading, walk_speed=1.5, trigger_m=30.0, cross_m=14.0, size=(0.8, 0.8), actor_id: int = -1):
        self.LENGTH, self.WIDTH = size
        super().__init__(road, position, heading, 0.0)
        self.actor_id = actor_id
        self.walk_speed = walk_speed
        self.trigger_m = trigger_m
        self.cross_m = cross_m
        self.walked_m = 0.0
        self.started = False

    def advance(self, dt: float, ego_position: np.ndarray) -> None:
        if not self.started and np.linalg.norm(ego_position - self.position) <= self.trigger_m:
            self.started = True
        moving = self.started and self.walked_m < self.cross_m
        self.speed = self.walk_speed if moving else 0.0
        if moving:
            self.position = self.position + self.speed * dt * np.array([np.cos(self.heading), np.sin(self.heading)])
            self.walked_m += self.speed * dt


class StopLineBarrier(Obstacle):
    """An invisible stopped obstacle at a red stop line that IDM vehicles queue behind (highway-env has no
    traffic lights). Not an actor: the ego never collides with it and nobody observes it."""

    def __init__(self, road, position, heading):
        self.LENGTH, self.WIDTH = 0.5, 2.0
        super().__init__(road, position, heading, 0.0)
        self.collidable = False
        self.solid = False


@dataclass(frozen=True)
class ActorArrays:
    """Object-level snapshot of the actors (ego excluded), all arrays ``(N, ...)``.

    ids: ``(N,)`` int64 · kind: ``(N,)`` int8 :class:`ActorKind` · boxes: ``(N, 5)`` x, y, length,
    width, yaw [m, rad] · speed: ``(N,)`` [m/s] · accel: ``(N,)`` last commanded acceleration [m/s²] ·
    steering: ``(N,)`` last front-wheel angle [rad] · lane_changing: ``(N,)`` bool.
    """

    ids: np.ndarray
    kind: np.ndarray
    boxes: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    steering: np.ndarray
    lane_changing: np.ndarray

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def xy(self) -> np.ndarray:
        return self.boxes[:, :2]

    @property
    def yaw(self) -> np.ndarray:
        return self.boxes[:, Box.YAW]

    @property
    def state(self) -> np.ndarray:
        """``(N, 4)`` x, y, yaw, speed — the :class:`~rogctl.core.kinematics.State` layout."""
        return np.column_stack([self.boxes[:, 0], self.boxes[:, 1], self.boxes[:, Box.YAW], self.speed])

    @property
    def velocity(self) -> np.ndarray:
        return self.speed[:, None] * np.column_stack([np.cos(self.yaw), np.sin(self.yaw)])

    def select(self, mask: np.ndarray) -> "ActorArrays":
        return ActorArrays(*(getattr(self, f)[mask] for f in self.__dataclass_fields__))

    @classmethod
    def empty(cls) -> "ActorArrays":
        return cls(np.zeros(0, np.int64), np.zeros(0, np.int8), np.zeros((0, 5)), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, bool))

    @classmethod
    def gather(cls, actors: list) -> "ActorArrays":
        """Collect highway-env actors into arrays (one pass; the only per-actor loop of a frame)."""
        if not actors:
            return cls.empty()
        rows = np.array(
            [
                (
                    a.position[0], a.position[1], a.LENGTH, a.WIDTH, a.heading, a.speed,
                    a.action["acceleration"] if hasattr(a, "action") else 0.0,
                    a.action["steering"] if hasattr(a, "action") else 0.0,
                    float(getattr(a, "lane_index", None) != getattr(a, "target_lane_index", getattr(a, "lane_index", None))),
                    a.actor_id, int(a.kind),
                )
                for a in actors
            ],
            dtype=np.float64,
        )
        return cls(
            ids=rows[:, 9].astype(np.int64),
            kind=rows[:, 10].astype(np.int8),
            boxes=make_boxes(rows[:, :2], rows[:, 4], rows[:, 2], rows[:, 3]),
            speed=rows[:, 5],
            accel=rows[:, 6],
            steering=rows[:, 7],
            lane_changing=rows[:, 8] > 0.5,
        )
