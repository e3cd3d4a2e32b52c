"""PDM-Lite: the privileged rule-based expert that gives the nominal plan (DESIGN §7).

One frame of :meth:`PDMLiteExpert.plan`, as in PDM-Lite's ``get_brake_and_target_speed``:

1. nominal path — the route centreline window around the ego (0.1 m, with the scripted lane changes);
2. target speed — min(speed limit, flow speed, junction cap), then IDM towards the leading actor on
   the route and towards a non-green light's stop line;
3. PDM-Collision — forecast the ego along the nominal path at that speed with no braking and the
   actors non-reactively; an overlap with an actor that is neither leading nor (away from lane changes)
   trailing sets the target speed to 0: an emergency stop when the ego is still moving;
4. plan output — ``geo`` (path points at 2 … 20 m) and ``temp`` (the Alg. 1 rollout of (path, target
   speed) at 0.25 … 2.5 s), both in the ego frame;
5. controls — :meth:`PDMLiteExpert.act` drives (path, target speed) through the shared controller.

The expert sees every actor unless :meth:`plan` is given a mask (RoG's FoV alignment passes one).

Where this departs from PDM-Lite, and why (all switchable in :class:`PDMLiteConfig`):

- IDM is integrated over 0.5 s, not one frame: the §5 controller brakes only at 10 % over the target,
  so a one-frame IDM target brakes only when IDM asks for more than ~1.8·v m/s² — the ego coasted
  into hard-braking leads (hard_brake: 3/3 collisions) and red lights (red-light infractions);
- IDM's target is capped at the speed from which braking at 3.72 m/s² stops s0 short of the leader or
  the stop line (``idm_stop_decel_mps2``): with a = 24, IDM brakes late and then asks ~6 m/s², which
  CARLA's cars give and our ego (4.95 m/s² at full brake) does not — from a 20 m/s road limit the
  expert ran every red light of a test scene, and from 25 m/s it hit a parked car in its lane;
- a standing ego does not creep towards s0 (start/stop hysteresis, ``idm_start_mps``);
- at amber, the ego goes on when full braking cannot stop it before the line;
- the flow speed counts moving vehicles only; actors the ego already overlaps are ignored (no contact
  physics: stopping for them deadlocks both); near a lane change the car straight ahead of the ego in
  its own lane strip leads too (the route's centreline runs between the lanes there).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rogctl.core.control import ControllerState, DrivingController
from rogctl.core.driver import DriverOutput
from rogctl.core.expert.config import PDMLiteConfig
from rogctl.core.geometry import Box, PathTable, arc_length, as_complex, boxes_overlap, to_local, wrap_angle
from rogctl.core.idm import idm_speeds
from rogctl.core.kinematics import DT_S, State
from rogctl.core.rollout import (
    EgoRollout,
    actors_within,
    collision_table,
    ego_rollout,
    forecast_actor_states,
    rollout_from_states,
)
from rogctl.core.sim.actors import ActorArrays, ActorKind
from rogctl.core.sim.lanes import lane_coordinates, within_lane
from rogctl.core.sim.route import ROUTE_SPACING_M
from rogctl.core.sim.traffic_lights import Signal

# ------------------------------------------------------------------------------------------- rules


def idm_target_speed(
    v: float,
    v_desired: float,
    gap_m: np.ndarray,
    v_lead: np.ndarray,
    s0_m: float,
    headway_s: float,
    config: PDMLiteConfig,
) -> np.ndarray:
    """PDM-Lite's IDM target speed towards each of K leaders ``(K,)`` (``_compute_target_speed_idm``).

    ``s* = s0 + v·T + v·(v − v_lead) / (2√(a·b))``, ``dv/dt = a·(1 − (v/v_des)^δ − (s*/s)²)`` with the
    gap ``s = max(0.1, gap + t·v_lead − x)`` closing as the ego advances ``x``, integrated over
    ``idm_t_bound_s`` (PDM-Lite: RK45 to ``idm_t_bound``; here classical RK4, one step per frame). Clipped
    at 0, and capped at :func:`~rogctl.core.idm.stopping_speed` (``idm_stop_decel_mps2``; ours, see
    PDMLiteConfig). Compiled (:func:`~rogctl.core.idm.idm_speeds`): its 40 RK4 stages took ~45 µs a
    call on Python floats and ~0.6–1 ms on numpy arrays of several leaders, 6 % of a RoG-Expert
    route's time (now ~5 µs either way)."""
    gap_m = np.ascontiguousarray(gap_m, dtype=np.float64).reshape(-1)
    v_lead = np.ascontiguousarray(v_lead, dtype=np.float64).reshape(-1)
    if v_desired < 1e-3:
        return np.zeros_like(gap_m)
    a = config.idm_accel_mps2
    b = config.idm_brake_fast_mps2 if v > config.idm_brake_switch_mps else config.idm_brake_slow_mps2
    steps = max(1, int(round(config.idm_t_bound_s / DT_S)))
    return idm_speeds(
        gap_m, v_lead, float(v), float(v_desired), float(s0_m), float(headway_s), float(a), 2.0 * math.sqrt(a * b),
        float(config.idm_min_gap_m), float(config.idm_exponent), steps, config.idm_t_bound_s / steps, float(config.idm_stop_decel_mps2),
    )  # fmt: skip


@dataclass(frozen=True)
class RouteActors:
    """Where the actors are relative to the route: ``(N,)`` arrays.

    s_rel: arc length of the actor centre's projection minus the ego's [m] · lateral: signed offset [m] ·
    v_along: speed along the route direction [m/s] · leading / trailing: on the route corridor
    (|lateral| < w_lane/2 + half actor width), heading within 35° of the route, ahead / behind.
    """

    s_rel: np.ndarray
    lateral: np.ndarray
    v_along: np.ndarray
    leading: np.ndarray
    trailing: np.ndarray


def route_actors(world, actors: ActorArrays, config: PDMLiteConfig, lane_change: bool = False) -> RouteActors:
    """Project actor centres on the route around the ego (PDM-Lite ``compute_leading_vehicles`` /
    ``compute_trailing_vehicles``), vectorized over actors; ``lane_change``: the ego is near one."""
    route = world.route
    N = len(actors)
    if N == 0:
        z = np.zeros(0)
        return RouteActors(z, z, z, z.astype(bool), z.astype(bool))
    step = max(1, int(round(config.corridor_sample_m / ROUTE_SPACING_M)))
    i0 = int(route.index_at(world.progress_s - config.trailing_range_m))
    i1 = int(route.index_at(world.progress_s + config.leading_range_m)) + 1
    idx = np.arange(i0, max(i1, i0 + 2), step)
    idx = np.unique(np.r_[idx, min(i1, len(route.s) - 1)])
    if len(idx) < 2:
        idx = np.array([max(len(route.s) - 2, 0), len(route.s) - 1])
    # The line continues straight beyond both ends of the route window, so an actor past the route's
    # end gets its offset from that extension, not its distance to the route's end point (which is
    # what PathTable.offset reports there).
    line = route.points[idx]
    reach = config.leading_range_m + config.trailing_range_m
    head, tail = line[1] - line[0], line[-1] - line[-2]
    line = np.vstack([line[0] - reach * head / max(np.hypot(*head), 1e-9), line, line[-1] + reach * tail / max(np.hypot(*tail), 1e-9)])
    idx = np.r_[idx[0], idx, idx[-1]]
    cum = arc_length(line)
    # the ego and every actor on the one line: a table of N + 1 queries on a single path
    table = PathTable(line[None], cum[None], rows=np.zeros(N + 1, dtype=np.int64))
    pts = as_complex(np.vstack([world.ego_state[None, :2], actors.xy]))
    s, seg = table.project(pts)
    lat = table.offset(pts, seg)
    s_rel = s[1:] - s[0]
    lat = lat[1:]
    near = idx[seg[1:]]
    heading = route.heading[near]
    rel_heading = np.abs(wrap_angle(actors.yaw - heading))
    v_along = actors.speed * np.cos(actors.yaw - heading)
    corridor = np.abs(lat) < route.lane_width[near] / 2 + actors.boxes[:, Box.WIDTH] / 2
    # Parked cars and boxes have a heading too: one standing across the lane is not a "leader" but an
    # obstacle for PDM-Collision, exactly as in PDM-Lite's 35° rule.
    aligned = rel_heading < np.radians(config.leading_heading_deg)
    on_route = corridor & aligned
    leading = on_route & (s_rel > 0.0) & (s_rel <= config.leading_range_m)
    trailing = on_route & (s_rel <= 0.0) & (s_rel >= -config.trailing_range_m)
    if lane_change:
        # Mid lane change the route's centreline runs between two lanes, so a slow car just ahead in
        # the lane the ego is moving into is more than w/2 + half its width off the route, and the
        # 1.1 s lane-change forecast of PDM-Collision sees it too late: the car straight ahead of the
        # ego, in the ego's own lane strip, leads too (ours).
        ego = world.ego_state
        local = to_local(actors.xy, ego[:3])
        strip = np.abs(local[:, 1]) < route.lane_width[near] / 2 + actors.boxes[:, Box.WIDTH] / 2
        ahead = (local[:, 0] > 0.0) & (local[:, 0] <= config.lane_change_strip_m)
        ego_aligned = np.abs(wrap_angle(actors.yaw - ego[State.YAW])) < np.radians(config.leading_heading_deg)
        extra = strip & ahead & ego_aligned & ~leading
        leading = leading | extra
        s_rel = np.where(extra, local[:, 0], s_rel)
        v_along = np.where(extra, actors.speed * np.cos(actors.yaw - ego[State.YAW]), v_along)
    return RouteActors(s_rel, lat, v_along, leading, trailing)


def flow_speed(world, actors: ActorArrays, config: PDMLiteConfig) -> float:
    """Mean speed [m/s] of the moving vehicles on the ego's road ahead within 50 m (∞ if none)."""
    if len(actors) == 0:
        return float("inf")
    ego = world.ego_state
    rel = actors.xy - ego[None, :2]
    ahead = rel @ np.array([np.cos(ego[State.YAW]), np.sin(ego[State.YAW])]) > 0.0
    near = np.hypot(rel[:, 0], rel[:, 1]) <= config.flow_radius_m
    cand = (actors.kind == ActorKind.VEHICLE) & (actors.speed >= config.flow_min_speed_mps) & ahead & near
    if not cand.any():
        return float("inf")
    route = world.route
    _from, _to = route.roads[int(route.road[route.index_at(world.progress_s)])]
    xy, yaw = actors.xy[cand], actors.yaw[cand]
    on_road = np.zeros(len(xy), dtype=bool)
    for lane in world.road.network.graph[_from][_to]:
        s, lat = lane_coordinates(lane, xy)
        along = np.cos(yaw - lane.heading_at(np.clip(s, 0.0, lane.length)))  # highway-env lanes take arrays
        on_road |= within_lane(lane, s, lat) & (along > 0.0)
    return float(actors.speed[cand][on_road].mean()) if on_road.any() else float("inf")


def near_lane_change(world, config: PDMLiteConfig) -> bool:
    """PDM-Lite's ``is_near_lane_change``: a scripted lane change within 15 m behind or the braking
    distance ((v·3.6/10)²/2 + 10 m, at least 20 m) ahead."""
    v = float(world.ego_state[State.SPEED])
    braking = ((v * 3.6) / 10.0) ** 2 / 2.0 + config.lane_change_safety_m
    ahead = max(config.lane_change_min_ahead_m, braking)
    route = world.route
    i0, i1 = route.index_at(world.progress_s - config.lane_change_behind_m), route.index_at(world.progress_s + ahead)
    return bool(route.lane_change[i0 : i1 + 1].any())


# ---------------------------------------------------------------------------------------------- plan


@dataclass
class NominalPlan:
    """Everything PDM-Lite decided this frame; RoG reuses it.

    path: ``(P, 2)`` nominal path, world frame, at 0.1 m (route points ``route_i0 …``) · cum: ``(P,)`` ·
    table: the path tabulated once for the frame (a :class:`~rogctl.core.geometry.PathTable`: projections,
    rollouts, geo and the controls) ·
    s_ego: the ego's arc length on it · actors: the actors considered (mask and detection radius) ·
    where: their :class:`RouteActors` · states: ``(N, H_plan, 4)`` their forecast · speed_cap: min(limit,
    flow, junction cap) · idm_speed: after IDM · target_speed: after PDM-Collision · hazard_index: row of
    the actor PDM-Collision stops for (−1) · actor_index: the responsible actor (hazard, else the leader
    IDM stops for; −1) · overlap_frames: first/last forecast frame overlapping it (−1) · forecast: the
    collision forecast · rollout: Alg. 1 of (path, target) over the plan horizon · geo, temp: ``(10, 2)``
    ego frame.
    """

    ego: np.ndarray
    path: np.ndarray
    cum: np.ndarray
    table: PathTable
    route_i0: int
    s_ego: float
    actors: ActorArrays
    where: RouteActors
    states: np.ndarray
    near_lane_change: bool
    speed_cap: float
    idm_speed: float
    target_speed: float
    hazard_index: int
    actor_index: int
    overlap_frames: tuple[int, int]
    emergency_stop: bool
    forecast: EgoRollout
    rollout: EgoRollout
    geo: np.ndarray
    temp: np.ndarray

    @property
    def actor_id(self) -> int:
        return int(self.actors.ids[self.actor_index]) if self.actor_index >= 0 else -1


def plan_points(table: PathTable, s_ego: float, pose: np.ndarray, config: PDMLiteConfig) -> np.ndarray:
    """``geo``: ``(10, 2)`` points at 2 … 20 m of arc length past the ego's projection ``s_ego`` on the path
    of ``table`` (one query; extended straight past its end), ego frame."""
    s = s_ego + config.geo_spacing_m * np.arange(1, config.plan_points + 1)
    return to_local(table.points_along(s[None])[0], pose)


def path_frame(path: np.ndarray, ego: np.ndarray) -> tuple[np.ndarray, PathTable, float]:
    """A frame's path ``(P, 2)`` prepared once: ``(cum (P,), table, the ego's arc length on it)``."""
    cum = arc_length(path)
    table = PathTable(path[None], cum[None])
    s, _ = table.project(as_complex(ego[None, :2]))
    return cum, table, float(s[0])


def temporal_points(rollout: EgoRollout, row: int, pose: np.ndarray, config: PDMLiteConfig) -> np.ndarray:
    """``temp``: ``(10, 2)`` rollout positions at 0.25 … 2.5 s (every 5th frame), ego frame."""
    k = config.temp_every_frames * np.arange(1, config.plan_points + 1) - 1
    return to_local(rollout.poses[row, k, :2], pose)


class PDMLiteExpert:
    """The nominal expert as a :class:`~rogctl.core.driver.Driver` (``name = "pdm_lite"``)."""

    name = "pdm_lite"

    def __init__(self, config: PDMLiteConfig = PDMLiteConfig(), controller: DrivingController | None = None):
        self.config = config
        self.controller = controller or DrivingController()
        self.state: ControllerState = self.controller.initial_state(1)

    # --- Driver protocol ----------------------------------------------------------------------------
    def reset(self, world) -> None:
        self.state = self.controller.initial_state(1)

    def act(self, world) -> DriverOutput:
        # 1.–4. nominal path, target speed, PDM-Collision, plan output (see plan())
        plan = self.plan(world)
        # 5. controls: (nominal path, target speed) through the shared controller
        controls = self.drive(plan.ego, plan.table, plan.target_speed)
        return DriverOutput(controls, plan.geo, plan.temp, plan.target_speed, self.info(plan))

    def drive(self, ego: np.ndarray, path: PathTable, target_speed: float) -> np.ndarray:
        """Controls ``(3,)`` for (path, target speed) through the shared controller; steps its windows.
        ``path``: the frame's tabulated path (one query, :func:`path_frame`)."""
        controls, self.state = self.controller.controls(ego[None], path, np.array([target_speed]), self.state)
        return controls[0]

    @staticmethod
    def info(plan: NominalPlan) -> dict:
        return {
            "emergency_stop": bool(plan.emergency_stop),
            "target_speed": float(plan.target_speed),
            "actor_id": plan.actor_id,
            "hazard": plan.hazard_index >= 0,
            "near_lane_change": plan.near_lane_change,
            "nominal_path": plan.path,
            "nominal_temp": plan.temp,
            "plan_rollout": plan.rollout,  # Alg. 1 of (path, target speed) from the expert's controller state
        }

    # --- the plan ------------------------------------------------------------------------------------
    def plan(self, world, actor_mask: np.ndarray | None = None, path: tuple[np.ndarray, int] | None = None) -> NominalPlan:
        """PDM-Lite's decision for this frame; ``actor_mask (N,)`` over ``world.actors()`` limits what it sees.
        ``path = (points (P, 2), route index of points[0])`` replaces the route window (RoG holding a
        replanned path; its points correspond one to one to route points)."""
        cfg = self.config
        ego = world.ego_state.copy()
        v = float(ego[State.SPEED])
        route = world.route
        length, width = world.ego.LENGTH, world.ego.WIDTH

        # 1. Nominal path: the route window from a little behind the ego to the rollouts' reach.
        if path is None:
            target_guess = float(route.speed_limit[route.index_at(world.progress_s)])
            ahead = max(cfg.path_min_ahead_m, cfg.path_ahead_s * max(v, target_guess) + cfg.path_ahead_extra_m)
            route_i0 = int(route.index_at(world.progress_s - cfg.path_back_m))
            path = route.window(world.progress_s - cfg.path_back_m, world.progress_s + ahead)
        else:
            path, route_i0 = path
        cum, table, s_ego = path_frame(path, ego)

        # The actors PDM-Lite sees: the mask (FoV alignment) and the detection radius.
        actors = world.actors()
        if actor_mask is not None:
            actors = actors.select(np.asarray(actor_mask, dtype=bool))
        if len(actors):
            actors = actors.select(actors_within(actors, ego[:2], cfg.detection_radius_m))
        if len(actors):
            # An actor the ego already overlaps is a contact that has happened; the world has no contact
            # physics, so the only way out is to drive on — stopping for it would hold both forever.
            actors = actors.select(~boxes_overlap(world.ego_box[None], actors.boxes))
        lane_change = near_lane_change(world, cfg)
        where = route_actors(world, actors, cfg, lane_change)

        # 2. Target speed: speed limit, flow and junction cap, then IDM towards the leader / the light.
        i_ego = int(route.index_at(world.progress_s))
        junction_ahead = route.junction[i_ego : int(route.index_at(world.progress_s + cfg.junction_lookahead_m)) + 1].any()
        speed_cap = min(float(route.speed_limit[i_ego]), flow_speed(world, actors, cfg), cfg.junction_speed_mps if junction_ahead else np.inf)
        idm_speed, idm_index = speed_cap, -1
        if where.leading.any():
            lead = np.flatnonzero(where.leading)
            gap = where.s_rel[lead] - (actors.boxes[lead, Box.LENGTH] + length) / 2
            speeds = idm_target_speed(v, speed_cap, gap, where.v_along[lead], cfg.idm_vehicle_s0_m, cfg.idm_vehicle_headway_s, cfg)
            k = int(speeds.argmin())
            if speeds[k] < idm_speed:
                idm_speed, idm_index = float(speeds[k]), int(lead[k])
        light, light_m = world.route_light()
        if light is not None and light.state != Signal.GREEN:
            braking_m = v**2 / (2.0 * -world.ego.params.brake_accel)
            if not (light.state == Signal.AMBER and cfg.amber_go_if_cannot_stop and braking_m > light_m):
                # PDM-Lite measures from the ego's centre to the stop line, with no leader length.
                s_light = idm_target_speed(v, speed_cap, np.array([light_m + length / 2]), np.zeros(1), cfg.idm_light_s0_m, cfg.idm_light_headway_s, cfg)
                if s_light[0] < idm_speed:
                    idm_speed, idm_index = float(s_light[0]), -1

        standing, rolling = v < 0.1, v <= cfg.emergency_min_speed_mps
        if (standing and idm_speed < cfg.idm_start_mps) or (rolling and idm_speed < cfg.idm_min_target_mps):
            idm_speed = 0.0  # stand still rather than creep (see PDMLiteConfig.idm_start_mps)

        # 3. PDM-Collision: the ego at that speed without braking, against the non-reactive forecasts.
        horizon = cfg.collision_horizon_lane_change if lane_change else cfg.collision_horizon
        states = forecast_actor_states(actors, max(cfg.plan_horizon, horizon))
        rollouts = ego_rollout(
            ego, table, np.array([idm_speed, idm_speed, 0.0]), cfg.plan_horizon, self.state, self.controller,
            allow_brake=np.array([False, True, True]), path_index=np.zeros(3, dtype=np.int64), params=world.ego.params,
        )
        forecast = rollouts.select([0]).head(horizon)
        boxes = rollout_from_states(actors, states[:, :horizon], True, lane_change, cfg.inflation)
        first, last = collision_table(forecast, boxes, length, width, inflate_ego=True, config=cfg.inflation)
        first, last = first[0], last[0]
        # Leaders are IDM's job; followers too, except near a lane change (PDM-Lite).
        ignored = where.leading | (where.trailing & (not lane_change))
        hazards = np.flatnonzero((first >= 0) & ~ignored)
        hazard_index = int(hazards[np.argmin(first[hazards])]) if len(hazards) else -1
        target = 0.0 if hazard_index >= 0 else idm_speed
        emergency = v > cfg.emergency_min_speed_mps and target < cfg.emergency_max_target_mps
        actor_index = hazard_index if hazard_index >= 0 else (idm_index if emergency else -1)
        overlap = (int(first[actor_index]), int(last[actor_index])) if actor_index >= 0 else (-1, -1)

        # 4. Plan output: geo along the path, temp from the Alg. 1 rollout of (path, target speed).
        rollout = rollouts.select([1 if target == idm_speed else 2])
        pose = ego[:3]
        geo = plan_points(table, s_ego, pose, cfg)
        temp = temporal_points(rollout, 0, pose, cfg)
        return NominalPlan(
            ego=ego, path=path, cum=cum, table=table, route_i0=route_i0, s_ego=s_ego, actors=actors, where=where, states=states,
            near_lane_change=lane_change, speed_cap=float(speed_cap), idm_speed=float(idm_speed), target_speed=float(target),
            hazard_index=hazard_index, actor_index=actor_index, overlap_frames=overlap, emergency_stop=bool(emergency),
            forecast=forecast, rollout=rollout, geo=geo, temp=temp,
        )
