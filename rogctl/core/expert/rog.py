"""RoG-Expert: PDM-Lite + solution-space expansion (paper Alg. 2) + FoV alignment (DESIGN §7).

When PDM-Collision requests an emergency stop (ego faster than 0.4 m/s, target speed below 1e-3),
:meth:`RogExpert.expand` runs Alg. 2:

1. nominal braking — the Alg. 1 rollout of (nominal path, v_target = 0); collision-free → keep it;
2. candidates — target speeds {0.5 v, 0.25 v, 0} inside a junction, {0} outside, times lateral offsets
   d = 0.2 … 3.0 m of ``Local-Shift`` (the nominal path moved sideways around the predicted overlap,
   away from the responsible actor's direction of motion, with cosine ease-in/out);
3. lane validity — a shifted path must stay within w_lane/2 + 0.2 m of a lane of the route's road;
4. one batched rollout of nominal braking and every lane-valid candidate, checked against every
   predicted actor as it goes (a candidate is dropped at its first collision, so its rollout stops
   there; nominal braking, which is reported, is rolled out in full);
5. the first collision-free candidate in the order (higher target speed, then smaller offset) is the
   plan; none → nominal braking (replan failure).

FoV alignment: the whole plan (PDM-Lite included) uses only the actors inside the student's field of
view (:func:`~rogctl.core.sim.fov.in_fov`). Both parts are switchable (``expansion``, ``fov_alignment``);
with ``expansion=False`` Alg. 2 still runs for the per-frame report but PDM-Lite's plan is driven.

The overlap interval that Local-Shift works around is that of nominal braking with the responsible
actor (App. D.3: "collision prediction is then performed assuming a target speed of zero. Given the
resulting predicted collision interval, we locally modify the affected portion"): the braking rollout
is PDM-Lite's own plan rollout in an emergency stop, so nominal braking and every candidate still go in
one batch. Where braking misses that actor, PDM-Collision's interval is used.

Choices the paper leaves open (:class:`~rogctl.core.expert.config.RogConfig`): the collision-free test
uses PDM-Lite's inflated boxes (actors and ego, App. D.7) and leaves out followers on the route;
an actor that hardly moves sideways is avoided on the side away from where it stands, and on both
sides when it stands dead ahead (the side with more lane-valid room first at each offset); and a
replanned path is held until its shifted segment is passed, so the manoeuvre is not dropped when the
ego slows below the emergency speed or the actor leaves the field of view.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rogctl.core.control import ControllerState, DrivingController
from rogctl.core.driver import DriverOutput
from rogctl.core.expert.config import PDMLiteConfig, RogConfig
from rogctl.core.expert.pdm_lite import NominalPlan, PDMLiteExpert, path_frame, plan_points, temporal_points
from rogctl.core.geometry import Box, arc_length, as_complex, path_headings, point_along, segment_at
from rogctl.core.kinematics import EGO_PARAMS, EgoParams, State
from rogctl.core.rollout import ActorRollout, EgoRollout, collision_table, rollout_from_states, rollout_to_collision
from rogctl.core.sim.fov import FOV, FieldOfView, in_fov
from rogctl.core.sim.lanes import on_route_lanes
from rogctl.core.sim.route import ROUTE_SPACING_M, cosine_ease
from rogctl.core.ttc import rttc_from_frame

# ------------------------------------------------------------------------------------ Local-Shift


def shift_weights(cum: np.ndarray, s_from: float, s_to: float, ease_m: float) -> np.ndarray:
    """``(P,)`` share of the full offset at each path point: 0 outside [s_from, s_to], 1 inside, with the
    cosine ease E(u) = (1 − cos πu)/2 over ``ease_m`` at both ends (paper App. D.3)."""
    return cosine_ease((cum - s_from) / ease_m) * cosine_ease((s_to - cum) / ease_m)


def path_normals(path: np.ndarray) -> np.ndarray:
    """``(P, 2)`` left unit normals of the local path direction."""
    h = path_headings(path)
    return np.stack([-np.sin(h), np.cos(h)], axis=-1)


def local_shift(path: np.ndarray, weights: np.ndarray, offsets_m: np.ndarray, side: float, normals: np.ndarray | None = None) -> np.ndarray:
    """``Local-Shift`` for D offsets at once: ``(D, P, 2)`` = path + side·d·w(s)·n(s) (n = left normal,
    :func:`path_normals` of the path unless given)."""
    normals = path_normals(path) if normals is None else normals
    return path[None] + (side * np.asarray(offsets_m))[:, None, None] * (weights[:, None] * normals)[None]


def lane_valid(world, route_i0: int, shifted: np.ndarray, weights: np.ndarray, config: RogConfig) -> np.ndarray:
    """``(D,)`` bool: every shifted point lies within w_lane/2 + 0.2 m of an admissible lane — a lane of
    the route's road at that point (or within ±5 m of it along the route), vectorized over candidates ×
    points with one pass per lane of the few roads involved. Unshifted points are the route itself."""
    D = shifted.shape[0]
    moved = np.flatnonzero(weights > 0.0)
    # Every 5th shifted point (0.5 m on the 0.1 m route) and the last: the shift is smooth at that scale.
    moved = np.unique(np.r_[moved[:: config.lane_check_every], moved[-1:]])
    if D == 0 or len(moved) == 0:
        return np.ones(D, dtype=bool)
    route = world.route
    look = int(round(config.lane_lookaround_m / ROUTE_SPACING_M))
    ridx = np.clip(route_i0 + moved[None, :] + np.array([-look, 0, look])[:, None], 0, len(route.s) - 1)
    roads_at = np.tile(route.road[ridx], D)  # (3, D·K): the roads around each point, for every candidate
    ok = on_route_lanes(world.road.network, route.roads, roads_at, shifted[:, moved].reshape(-1, 2), config.lane_margin_m)
    return ok.reshape(D, -1).all(1)


# ------------------------------------------------------------------------------ candidate evaluation


@dataclass(frozen=True)
class Candidates:
    """Alg. 2's plans: row 0 is nominal braking, then candidates by (target speed desc, offset asc).

    paths: ``(G, P, 2)`` distinct paths (0 = nominal) · path_index, v_targets, offsets_m: ``(B,)``."""

    paths: np.ndarray
    path_index: np.ndarray
    v_targets: np.ndarray
    offsets_m: np.ndarray
    sides: np.ndarray | None = None  # (B,) +1 left, −1 right, 0 for nominal braking

    def __len__(self) -> int:
        return len(self.path_index)


def make_candidates(path: np.ndarray, shifted: np.ndarray, offsets_m: np.ndarray, speeds: list[float], sides: np.ndarray | None = None) -> Candidates:
    """Nominal braking + every (speed, shifted path) pair; ``shifted (D, P, 2)`` in the order tried at each
    speed, with its ``offsets_m (D,)`` and ``sides (D,)`` (+1 left, −1 right; default all 0)."""
    D = len(shifted)
    paths = np.concatenate([path[None], shifted], 0)
    path_index = np.concatenate([[0], np.tile(np.arange(1, D + 1), len(speeds))]).astype(np.int64)
    v_targets = np.concatenate([[0.0], np.repeat(np.asarray(speeds, dtype=np.float64), D)])
    offsets = np.concatenate([[0.0], np.tile(np.asarray(offsets_m, dtype=np.float64), len(speeds))])
    sides = np.zeros(D) if sides is None else np.asarray(sides, dtype=np.float64)
    return Candidates(paths, path_index, v_targets, offsets, np.concatenate([[0.0], np.tile(sides, len(speeds))]))


def evaluate_candidates(
    ego: np.ndarray,
    candidates: Candidates,
    horizon: int,
    controller_state: ControllerState,
    controller: DrivingController,
    actors: ActorRollout,
    ego_size: tuple[float, float],
    inflate_ego: bool = False,
    params: EgoParams = EGO_PARAMS,
):
    """One batched Alg. 1 rollout of all candidates, checked against all predicted actors as it goes
    (:func:`~rogctl.core.rollout.rollout_to_collision`): a candidate stops at its first collision — it
    is dropped there, its later frames are NaN —, nominal braking (row 0) is rolled out in full (its
    rollout is reported). ``params``: the ego model (the world's). Returns ``(rollout, collides (B,),
    frame (B,), actor (B,))``."""
    keep = np.arange(len(candidates)) == 0
    return rollout_to_collision(ego, candidates.paths, candidates.v_targets, horizon, actors, ego_size[0], ego_size[1], inflate_ego,
                                controller_state, controller, keep=keep, path_index=candidates.path_index, params=params)  # fmt: skip


def evaluate_candidates_loop(ego, candidates: Candidates, horizon, controller_state, controller, actors, ego_size, inflate_ego=False, params: EgoParams = EGO_PARAMS):
    """:func:`evaluate_candidates` one candidate at a time (the reference for tests and the benchmark)."""
    rolls, out = [], []
    for b in range(len(candidates)):
        path = candidates.paths[candidates.path_index[b]][None]
        roll, *check = rollout_to_collision(ego, path, candidates.v_targets[b : b + 1], horizon, actors, ego_size[0], ego_size[1],
                                            inflate_ego, controller_state, controller, keep=b == 0, params=params)  # fmt: skip
        rolls.append(roll)
        out.append(check)
    roll = EgoRollout(
        np.concatenate([r.poses for r in rolls]), np.concatenate([r.speeds for r in rolls]),
        np.concatenate([r.controls for r in rolls]), np.asarray(ego, dtype=np.float64),
    )
    collides, frame, actor = (np.concatenate([o[i] for o in out]) for i in range(3))
    return roll, collides, frame, actor


# ------------------------------------------------------------------------------------------ expert


@dataclass
class Replan:
    """Alg. 2's outcome for one frame.

    rttc: R-TTC of nominal braking [s] (∞ if it is collision-free) · success: True / False, None when
    nominal braking sufficed or there was no responsible actor · path: ``(P, 2)`` chosen path (world) ·
    v_target, offset_m: chosen target speed and offset · rollout: its Alg. 1 rollout (B = 1) ·
    braking: the nominal-braking rollout (B = 1) · overlap_frames: PDM-Collision's first/last overlap
    with the responsible actor · shift_m: the shifted interval (s_from, s_to) on the nominal path ·
    n_candidates: how many plans were rolled out (nominal braking included).
    """

    rttc: float
    success: bool | None
    path: np.ndarray
    v_target: float
    offset_m: float
    rollout: EgoRollout
    braking: EgoRollout
    overlap_frames: tuple[int, int]
    shift_m: tuple[float, float]
    side: float
    n_candidates: int


class RogExpert(PDMLiteExpert):
    """PDM-Lite + Alg. 2 + FoV alignment as a :class:`~rogctl.core.driver.Driver` (``name = "rog"``)."""

    name = "rog"

    def __init__(
        self,
        expansion: bool = True,
        fov_alignment: bool = True,
        config: PDMLiteConfig = PDMLiteConfig(),
        rog_config: RogConfig = RogConfig(),
        controller: DrivingController | None = None,
        fov: FieldOfView = FOV,
    ):
        super().__init__(config, controller)
        self.expansion = expansion
        self.fov_alignment = fov_alignment
        self.rog_config = rog_config
        self.fov = fov  # the student's field of view (its featurizer's, in a DAgger run)

    def reset(self, world) -> None:
        super().reset(world)
        self._held: tuple[np.ndarray, int, float] | None = None  # (path, route index of path[0], s_to)

    def act(self, world) -> DriverOutput:
        ego = world.ego_state
        all_actors = world.actors()
        mask = in_fov(ego[:3], all_actors.boxes, self.fov) if self.fov_alignment else None
        # A replanned path is held until its shifted segment is passed (RogConfig.hold_replan), so the
        # manoeuvre is not abandoned when the ego slows below the emergency speed or the actor leaves
        # the field of view; a new emergency stop on it replans from the route again.
        held = None
        if self.expansion and self.rog_config.hold_replan and getattr(self, "_held", None) is not None:
            path, i0, s_to = self._held
            held = self.plan(world, mask, path=(path, i0))
            if held.emergency_stop or held.s_ego > s_to:
                held, self._held = None, None
        plan = held if held is not None else self.plan(world, mask)
        replan = self.expand(world, plan) if plan.emergency_stop else None
        path, table, target, geo, temp = plan.path, plan.table, plan.target_speed, plan.geo, plan.temp
        applied = bool(replan is not None and replan.success and self.expansion)
        if applied:
            path, target = replan.path, replan.v_target
            _, table, s_ego = path_frame(path, ego)
            geo = plan_points(table, s_ego, ego[:3], self.config)
            temp = temporal_points(replan.rollout, 0, ego[:3], self.config)
            # the end of the shifted segment, as an arc length on the shifted path (which the held plan
            # measures the ego on): its ease-in makes it longer than the nominal path up to there
            s_to = float(np.interp(replan.shift_m[1], plan.cum, arc_length(path)))
            self._held = (path, plan.route_i0, s_to)
        controls = self.drive(plan.ego, table, target)
        info = self.info(plan)
        actor_id = plan.actor_id
        visible = None
        if actor_id >= 0:
            row = np.flatnonzero(all_actors.ids == actor_id)
            visible = bool(in_fov(ego[:3], all_actors.boxes[row], self.fov)[0]) if len(row) else False
        info.update(
            rttc=replan.rttc if replan is not None else float("inf"),
            replan_success=replan.success if replan is not None else None,
            replan_applied=applied,
            holding=held is not None,
            offset_m=replan.offset_m if replan is not None and replan.success else 0.0,
            replan_speed=replan.v_target if replan is not None and replan.success else float(plan.target_speed),
            actor_visible=visible,
            chosen_path=path,
            overlap_frames=plan.overlap_frames,
            braking_xy=None if replan is None else replan.braking.poses[0, :, :2],
            chosen_xy=None if replan is None else replan.rollout.poses[0, :, :2],
        )
        return DriverOutput(controls, geo, temp, target, info)

    # --- Alg. 2 ----------------------------------------------------------------------------------------
    def predicted_actors(self, plan: NominalPlan) -> ActorRollout:
        """The actor forecast candidates are validated against: every considered actor (followers on the
        route aside, see :class:`RogConfig`, unless it is the responsible actor — near a lane change a
        follower can be PDM-Collision's hazard, and Alg. 2 validates against it) over the plan horizon."""
        rc = self.rog_config
        keep = ~plan.where.trailing if rc.ignore_trailing else np.ones(len(plan.actors), dtype=bool)
        if plan.actor_index >= 0:
            keep[plan.actor_index] = True
        H = self.config.plan_horizon
        return rollout_from_states(plan.actors.select(keep), plan.states[keep, :H], rc.validate_inflated_actors, plan.near_lane_change, self.config.inflation)

    def candidates(self, world, plan: NominalPlan, actors: ActorRollout | None = None) -> tuple[Candidates, float, tuple[float, float]]:
        """Alg. 2's plans for this frame: nominal braking, then every lane-valid ``Local-Shift`` of the
        nominal path around the predicted overlap with the responsible actor, at each target speed.
        ``actors``: :meth:`predicted_actors` of the plan, when the caller has it already.
        Returns ``(candidates, side, (s_from, s_to))``; without a responsible actor only nominal braking."""
        rc = self.rog_config
        o = plan.actor_index
        if o < 0:
            return make_candidates(plan.path, np.zeros((0,) + plan.path.shape), np.zeros(0), []), 0.0, (np.nan, np.nan)
        actors = self.predicted_actors(plan) if actors is None else actors
        length = world.ego.LENGTH
        forecast = actors.select(actors.ids == plan.actors.ids[o])  # the responsible actor is always kept
        s_first, s_last = self._overlap_arc(plan, o, (length, world.ego.WIDTH), forecast)
        half = 0.5 * (length + float(plan.actors.boxes[o, Box.LENGTH]))
        s_from, s_to = s_first - rc.shift_before_m - half, s_last + rc.shift_after_m + half
        weights = shift_weights(plan.cum, s_from, s_to, rc.ease_m)
        offsets = rc.offsets_m
        sides = self._shift_sides(world.route, plan, o, s_first)
        normals = path_normals(plan.path)
        shifted = [local_shift(plan.path, weights, offsets, side, normals) for side in sides]
        valid = np.split(lane_valid(world, plan.route_i0, np.concatenate(shifted), weights, rc), len(sides))  # both sides in one pass
        tried = list(zip(sides, shifted, valid))
        tried.sort(key=lambda t: -int(t[2].sum()))  # stable: the side with more lane-valid room first
        # at each offset one candidate per side, so the order is (speed desc, offset asc, side)
        shifted = np.stack([t[1] for t in tried], axis=1).reshape(-1, *plan.path.shape)
        valid = np.stack([t[2] for t in tried], axis=1).reshape(-1)
        side_of = np.tile([t[0] for t in tried], len(offsets))
        offset_of = np.repeat(offsets, len(tried))
        v = float(plan.ego[State.SPEED])
        speeds = [f * v for f in (rc.junction_speed_factors if world.in_junction else rc.speed_factors)]
        return make_candidates(plan.path, shifted[valid], offset_of[valid], speeds, side_of[valid]), float(tried[0][0]), (s_from, s_to)

    def expand(self, world, plan: NominalPlan) -> Replan:
        """Alg. 2 for this frame's nominal plan (called when PDM-Collision requests an emergency stop)."""
        actors = self.predicted_actors(plan)
        cands, side, shift = self.candidates(world, plan, actors)
        # One batched rollout, checked against every predicted actor as it goes.
        roll, collides, frame, _ = evaluate_candidates(
            plan.ego, cands, self.config.plan_horizon, self.state, self.controller, actors,
            (world.ego.LENGTH, world.ego.WIDTH), self.rog_config.validate_inflated_ego, world.ego.params,
        )
        braking = roll.select([0])
        base = dict(braking=braking, overlap_frames=plan.overlap_frames, shift_m=shift, side=side, n_candidates=len(cands))
        if not collides[0]:  # nominal braking is collision-free: keep it, no replanning needed
            return Replan(float("inf"), None, plan.path, 0.0, 0.0, braking, **base)
        rttc = float(rttc_from_frame(frame[:1])[0])
        if plan.actor_index < 0:  # nothing to shift away from (a red light, say): braking it is
            return Replan(rttc, None, plan.path, 0.0, 0.0, braking, **base)
        free = np.flatnonzero(~collides[1:]) + 1
        if len(free) == 0:  # replan failure: nominal path with full braking
            return Replan(rttc, False, plan.path, 0.0, 0.0, braking, **base)
        b = int(free[0])  # candidates are ordered by (target speed desc, offset asc)
        chosen = cands.paths[cands.path_index[b]]
        base["side"] = float(cands.sides[b])
        return Replan(rttc, True, chosen, float(cands.v_targets[b]), float(cands.offsets_m[b]), roll.select([b]), **base)

    def _overlap_arc(self, plan: NominalPlan, o: int, ego_size: tuple[float, float], forecast: ActorRollout) -> tuple[float, float]:
        """Arc lengths on the nominal path of the ego at the first and last predicted overlap with actor o:
        of nominal braking (the plan's rollout in an emergency stop) against o's ``forecast`` as the
        collision-free test sees it (App. D.3); where braking misses o, of PDM-Collision's forecast; where
        that misses it too, the actor's place on the route."""
        rc = self.rog_config
        first, last = collision_table(plan.rollout, forecast, *ego_size, rc.validate_inflated_ego, self.config.inflation)
        rollout, (f0, f1) = plan.rollout, (int(first[0, 0]), int(last[0, 0]))
        if f0 < 0:
            rollout, (f0, f1) = plan.forecast, plan.overlap_frames
        if f0 >= 0:
            xy = rollout.poses[0, [f0, f1], :2]
            s, _ = plan.table.for_rows(np.zeros(2, dtype=np.int64)).project(as_complex(xy))
            return float(s[0]), float(s[1])
        s_actor = plan.s_ego + float(plan.where.s_rel[o])
        half = 0.5 * (ego_size[0] + float(plan.actors.boxes[o, Box.LENGTH]))
        return s_actor - half, s_actor + half

    def _shift_sides(self, route, plan: NominalPlan, o: int, s_first: float) -> list[float]:
        """The side (+1 left, −1 right) away from actor o's direction of motion — away from where it
        stands when it hardly moves sideways —, or both when it stands still dead ahead.

        Sideways is across the lane at the first overlap (the route's ``lane_heading``), not across the
        nominal path: through a scripted lane change the path cuts across the lanes at a slant, so a car
        driving straight down the target lane beside the ego moved "sideways" against the path, and the
        shift went towards it (ood/base/highway_dense/300000: every offset to the right collided, the
        larger the sooner)."""
        rc = self.rog_config
        cum, path = plan.cum, plan.path
        # one point and one actor, in Python floats: numpy calls on 2-vectors cost more than their sums
        px, py = point_along(path, cum, s_first, segment_at(cum, s_first))
        i = min(max(int(np.searchsorted(cum, s_first)), 0), len(cum) - 2)
        heading = float(route.lane_heading[min(plan.route_i0 + i, len(route.lane_heading) - 1)])
        nx, ny = -math.sin(heading), math.cos(heading)
        x, y, _, _, yaw = plan.actors.boxes[o].tolist()
        speed = float(plan.actors.speed[o])
        v_lat = speed * math.cos(yaw) * nx + speed * math.sin(yaw) * ny
        pos_lat = (x - px) * nx + (y - py) * ny
        if abs(v_lat) >= rc.min_lateral_speed_mps:
            return [float(-np.sign(v_lat))]
        if abs(pos_lat) > 0.1:
            return [float(-np.sign(pos_lat))]
        return [1.0, -1.0]
