"""Controller-in-the-loop ego rollout (paper Alg. 1), non-reactive actor rollout and the batched
collision check (DESIGN §6).

Everything is batched: ``ego_rollout`` steps B candidate plans together and loops over the H frames only;
``actor_rollout`` steps N actors together; ``collision_table`` tests every (candidate, frame, actor)
triple in one pass — a per-frame bounding-circle (radius) filter, then the exact separating-axis test
(:func:`~rogctl.core.geometry.obb_apart`, the test behind
:func:`~rogctl.core.geometry.boxes_overlap`) on the survivors.

Frame convention: rollout frame ``k`` (0-based) is the state *after* ``k + 1`` steps, i.e. at time
``(k + 1) · dt``; a collision "at frame k" is an overlap of the boxes at that time.

Box inflation (PDM-Lite's forecast margins, :class:`InflationConfig`) is a choice of the caller:

- PDM-Collision (``expert/pdm_lite.py``) inflates both the ego (``inflate_ego=True``) and the actors;
- Alg. 2's collision-free test (``expert/rog.py``) uses the true ego box and the inflated actor
  forecasts (the margins model forecast uncertainty of the *actors*; inflating the ego too would call
  a plan that stops 1 m behind a car a collision);
- the diagnose study can ask for plain boxes on both sides (``actor_rollout(..., inflate=False)``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rogctl.core.control import ControllerState, DrivingController
from rogctl.core.geometry import PREFILTER_SLACK_M, Box, PathTable, make_boxes, obb_apart
from rogctl.core.kinematics import DT_S, EGO_PARAMS, EgoParams, State, actor_steps, ego_pose_step, ego_speed_step
from rogctl.core.sim.actors import ActorArrays, ActorKind

# ------------------------------------------------------------------------------------------ config


@dataclass(frozen=True)
class InflationConfig:
    """PDM-Lite's box inflation during forecasting (carla_garage ``config.py``, autopilot section; DESIGN §6).

    PDM-Lite scales half-extents; scaling full lengths by the same factors is the same thing.
    """

    ego_speed_threshold_mps: float = 5.0  # extent_ego_bbs_speed_threshold [m/s]
    ego_length_factor: float = 1.3  # high_speed_extent_factor_ego_x
    ego_width_factor: float = 1.2  # high_speed_extent_factor_ego_y
    actor_speed_threshold_mps: float = 1.0  # extent_other_vehicles_bbs_speed_threshold [m/s]
    actor_min_length_factor: float = 1.2  # high_speed_min_extent_x_other_vehicle
    actor_min_length_factor_lane_change: float = 2.0  # high_speed_min_extent_x_other_vehicle_lane_change
    actor_length_slope: float = 1.2  # PDM-Lite multiplies i/N by high_speed_min_extent_x_other_vehicle
    actor_min_width_factor: float = 1.0  # high_speed_min_extent_y_other_vehicle
    actor_width_slope: float = 1.3  # high_speed_extent_y_factor_other_vehicle
    pedestrian_min_size_m: float = 3.0  # 2 × pedestrian_minimum_extent (1.5 m half-extent) [m]


INFLATION = InflationConfig()


def ego_inflation(ego_speed_mps: float, config: InflationConfig = INFLATION) -> tuple[float, float]:
    """(length factor, width factor) of the ego box in PDM-Lite's forecast: ×1.3 / ×1.2 at ≥ 5 m/s, else 1.

    PDM-Lite decides on the ego's *current* speed, once for the whole forecast."""
    if ego_speed_mps >= config.ego_speed_threshold_mps:
        return config.ego_length_factor, config.ego_width_factor
    return 1.0, 1.0


# --------------------------------------------------------------------------------------- ego rollout


@dataclass(frozen=True)
class EgoRollout:
    """B rolled-out ego trajectories of H frames (frame k = state after k + 1 steps).

    poses: ``(B, H, 3)`` x [m], y [m], yaw [rad], world frame · speeds: ``(B, H)`` [m/s] ·
    controls: ``(B, H, 3)`` throttle, brake, steer applied at each step · initial_state: ``(4,)``.
    """

    poses: np.ndarray
    speeds: np.ndarray
    controls: np.ndarray
    initial_state: np.ndarray

    @property
    def batch(self) -> int:
        return self.poses.shape[0]

    @property
    def horizon(self) -> int:
        return self.poses.shape[1]

    @property
    def xy(self) -> np.ndarray:
        return self.poses[..., :2]

    def boxes(self, length_m: float, width_m: float) -> np.ndarray:
        """``(B, H, 5)`` ego boxes of the given size along the rollout."""
        return make_boxes(self.poses[..., :2], self.poses[..., 2], length_m, width_m)

    def select(self, rows) -> "EgoRollout":
        return EgoRollout(self.poses[rows], self.speeds[rows], self.controls[rows], self.initial_state)

    def head(self, horizon: int) -> "EgoRollout":
        """The first ``horizon`` frames."""
        return EgoRollout(self.poses[:, :horizon], self.speeds[:, :horizon], self.controls[:, :horizon], self.initial_state)


ROLLOUT_PAD = 8
"""Pad of a rollout's path table: the farthest :meth:`PathTable.project`'s slides reach from a segment."""


def rollout_table(paths: np.ndarray, cum: np.ndarray | None = None, reach_m: float = 1000.0) -> PathTable:
    """``paths (G, P, 2)`` tabulated for :func:`ego_rollout` (pass it as ``paths``). One table per frame
    can serve a plan's rollouts, the closest point and look-ahead of the deployed controller
    (:meth:`~rogctl.core.control.DrivingController.controls`) and its path points
    (:meth:`PathTable.point_at`): each is built once then, not once per use. ``reach_m`` ≥ the controller's
    look-ahead plus the distance a frame covers."""
    return PathTable(paths, cum, pad=ROLLOUT_PAD, reach_m=reach_m)


def ego_rollout(
    state: np.ndarray,
    paths: np.ndarray,
    v_targets: np.ndarray,
    horizon: int,
    controller_state: ControllerState | None = None,
    controller: DrivingController | None = None,
    *,
    allow_brake=True,
    path_index: np.ndarray | None = None,
    dt: float = DT_S,
    params: EgoParams = EGO_PARAMS,
) -> EgoRollout:
    """Alg. 1: roll B candidate (path, target speed) plans out through the deployed controllers.

    Each frame: lateral PID towards the look-ahead point of the candidate path; the brake rule of §5
    (brake when ``v_target < 1e-3`` or ``v > ρ·v_target``, else throttle PID); the ego bicycle model.

    Args:
        state: ``(4,)`` the ego's current x, y, yaw, speed.
        paths: ``(B, P, 2)`` candidate paths, world frame (P ≥ 2) — or ``(G, P, 2)`` shared paths when
            ``path_index (B,)`` says which path each candidate follows (candidates that differ only in
            target speed then share the per-path precomputation) — or those paths already tabulated
            (:func:`rollout_table`).
        v_targets: ``(B,)`` (or scalar) target speeds [m/s].
        horizon: H frames.
        controller_state: the sim ego's controller windows (batch 1); replicated for every candidate
            (``take(np.zeros(B, int))``), so each rollout continues where the deployed controller stands.
        controller: the shared :class:`DrivingController`.
        allow_brake: ``(B,)`` or scalar. False → PDM-Lite's throttle-only forecast: the brake command is
            forced to 0 (the throttle PID still runs and gives no throttle when the brake rule fires,
            so the ego coasts on drag).
    Returns:
        :class:`EgoRollout` with ``(B, H, ...)`` arrays.

    Frame by frame this is :meth:`DrivingController.controls` followed by :func:`ego_step` — the same
    functions, called in an order that avoids repeated work (a numpy call costs about a microsecond
    whatever the batch, so the number of calls per frame is the cost):

    1. the longitudinal half — :class:`LongitudinalController` and :func:`ego_speed_step` — depends on
       speed, target and PID window only, never on the path or the steering, so it runs once per
       distinct (target speed, brake mode) — once for both modes of a target where the brake rule
       never fires —, a handful of rows, and on Python floats: that plain-
       arithmetic code takes floats as well as arrays, and a numpy call would cost ten times the
       arithmetic;
    2. the paths are tabulated once (:class:`PathTable`), and the first search starts at each path's
       vertex nearest to the ego;
    3. the lateral half — :meth:`LateralController.step` and :func:`ego_pose_step` — runs on all B
       candidates; the closest-point search looks at five segments around where the ego is expected
       (the last projection plus the distance it travels in the frame), sliding on while the closest
       one is at the window's edge. That is the controller's global search whenever the global
       closest point lies in the valley of the distance the search follows, which it always did in
       tests and benchmarks except behind a Local-Shift of more than ~2.5 m over its 2 m ease: there
       the ramp's far side comes as close as its near side, the controller's projection jumps ahead
       and the rollout's follows a few frames later (≤ ~0.1 m of position; the inlined rollout this
       replaced had the same limit).

    Why the lateral half loops over frames: iterating all H frames at once towards the loop's fixed
    point (every frame's projection and error from the last iterate's poses, the PID and the poses by
    ``cumsum``, which sums in the loop's order, so the fixed point is the loop's result to the bit)
    was tried. From a start on the path it was 1.8–38 m off after 1–25 iterations and reached the loop's
    result only after 45–50 of them for H = 50, each costing ~13 frames of the loop (B = 3): an error in
    one frame's pose grows through the PID into the next frames instead of dying out.

    ``tests/test_rollout.py`` pins this function to :meth:`DrivingController.controls` + :func:`ego_step`
    and to the simulated ego.
    """
    controller = controller or DrivingController()
    state = np.asarray(state, dtype=np.float64).reshape(4)
    if isinstance(paths, PathTable):
        assert paths.pad >= ROLLOUT_PAD, "tabulate rollout paths with rollout_table()"
        G = len(paths.points)
    else:
        paths = np.ascontiguousarray(paths, dtype=np.float64)
        assert paths.ndim == 3 and paths.shape[2] == 2 and paths.shape[1] >= 2, paths.shape
        G = len(paths)
    path_index = np.arange(G) if path_index is None else np.asarray(path_index, dtype=np.int64)
    B = len(path_index)
    H = int(horizon)
    v_t = np.broadcast_to(np.asarray(v_targets, dtype=np.float64), (B,))
    allow = np.broadcast_to(np.asarray(allow_brake, dtype=bool), (B,))
    if B == 0 or H == 0:
        return EgoRollout(np.empty((B, H, 3)), np.empty((B, H)), np.empty((B, H, 3)), state)
    cs = controller_state if controller_state is not None else controller.initial_state(1)
    assert len(cs.lateral.total) == len(cs.longitudinal.total) == 1, "a rollout continues one controller: pass a batch-1 state"
    lateral, longitudinal = controller.lateral, controller.longitudinal

    # --- 1. the speed profile of every distinct (target speed, brake mode), in Python floats ------------
    keys = list(zip(v_t.tolist(), allow.tolist()))
    distinct = list(dict.fromkeys(keys))
    which = np.array([distinct.index(key) for key in keys]) if len(distinct) > 1 else np.zeros(B, dtype=np.int64)
    brake_below = longitudinal.params.target_brake_speed
    lon0, v0 = cs.longitudinal.row(0), float(state[State.SPEED])
    profiles = []  # per profile and frame: throttle, brake, speed at the start, distance [m], speed at the end
    unbraked = {}  # target speed → its profile, where the brake rule never fired in it
    for v_target, allow_d in distinct:
        # Where the brake rule never fires, allowing the brake or not changes nothing, frame by frame:
        # PDM-Lite's throttle-only forecast and its plan at the same target share one profile then.
        if v_target in unbraked:
            profiles.append(unbraked[v_target])
            continue
        v, lon, frames, fired = v0, lon0, [], False
        # A target below the brake threshold brakes every frame whatever the speed, and braking zeroes
        # the throttle: the PID's output cannot show, and its window is not part of the result.
        brakes = longitudinal.brakes_always(v_target, brake_below)
        for _ in range(H):
            if brakes:
                throttle, brake = 0.0, 1.0
            else:
                throttle, brake, lon = longitudinal(v, v_target, lon, brake_below)
            fired = fired or brake > 0.0
            brake = brake * allow_d
            v_next, step_m = ego_speed_step(v, throttle, brake, dt, params)
            frames.append((throttle, brake, v, step_m, v_next))
            v = v_next
        if not fired:
            unbraked[v_target] = frames
        profiles.append(frames)
    throttle, brake, v_start, distance, v_next = np.array(profiles)[which].transpose(2, 1, 0)  # (H, B) each

    # --- 2. the paths, tabulated once ---------------------------------------------------------------------
    # per frame and candidate: the look-ahead, and how far the ego moves (the next search's centre)
    ahead = np.stack([lateral.lookahead_m(v_start), distance], axis=-1)  # (H, B, 2)
    window = np.arange(-2, 3)  # segment rows searched around the one the ego is expected on
    reach = lateral.max_lookahead_m + float(distance.max())
    if isinstance(paths, PathTable):
        assert paths.reach_m >= reach, (paths.reach_m, reach)
        table = paths.for_rows(path_index)
    else:
        table = PathTable(paths, rows=path_index, pad=ROLLOUT_PAD, reach_m=reach)
    xy0 = state[State.X] + 1j * state[State.Y]
    hint = table.nearest_vertex_row(xy0)

    # --- 3. the lateral half, frame by frame ------------------------------------------------------------
    lat = cs.lateral.take(np.zeros(B, dtype=np.int64))
    xy = np.full(B, xy0)
    yaw = np.full(B, state[State.YAW])
    xys, yaws, steers = [], [], []
    for k in range(H):
        # the hint: where the ego will be on the path next frame (it moves distance[k] in this one)
        steer, lat, hint = lateral.step(table, xy, yaw, ahead[k], lat, hint, window)
        xy, yaw = ego_pose_step(xy, yaw, distance[k], steer, params)
        xys.append(xy), yaws.append(yaw), steers.append(steer)
    xys = np.array(xys)  # (H, B), written column by column below: one copy each, no stacked temporaries
    poses, controls = np.empty((B, H, 3)), np.empty((B, H, 3))
    poses[..., 0], poses[..., 1], poses[..., 2] = xys.real.T, xys.imag.T, np.array(yaws).T
    controls[..., 0], controls[..., 1], controls[..., 2] = throttle.T, brake.T, np.array(steers).T
    return EgoRollout(poses, v_next.T.copy(), controls, state)


# ------------------------------------------------------------------------------------- actor rollout


@dataclass(frozen=True)
class ActorRollout:
    """Forecast boxes of N actors over H frames (frame k = after k + 1 steps).

    boxes: ``(N, H, 5)`` x, y, length, width, yaw (inflated when requested) · ids: ``(N,)`` ·
    kind: ``(N,)`` :class:`ActorKind` · speeds: ``(N, H)`` forecast speeds [m/s].
    """

    boxes: np.ndarray
    ids: np.ndarray
    kind: np.ndarray
    speeds: np.ndarray

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def horizon(self) -> int:
        return self.boxes.shape[1]

    def select(self, mask) -> "ActorRollout":
        return ActorRollout(self.boxes[mask], self.ids[mask], self.kind[mask], self.speeds[mask])

    @classmethod
    def empty(cls, horizon: int) -> "ActorRollout":
        return cls(np.zeros((0, horizon, 5)), np.zeros(0, np.int64), np.zeros(0, np.int8), np.zeros((0, horizon)))


def forecast_actor_states(actors: ActorArrays, horizon: int, dt: float = DT_S) -> np.ndarray:
    """Non-reactive forecast ``(N, H, 4)`` (x, y, yaw, speed) of every actor, stepped with
    :func:`~rogctl.core.kinematics.actor_steps`: vehicles keep their last (steering, acceleration) —
    exactly what highway-env would do if they kept them; static objects (speed 0) stay; crossing
    objects keep their velocity (zero steering and acceleration: a straight line along the heading)."""
    N, H = len(actors), int(horizon)
    if N == 0 or H == 0:
        return np.empty((N, H, 4))
    vehicle = actors.kind == ActorKind.VEHICLE
    accel = np.where(vehicle, actors.accel, 0.0)
    steering = np.where(vehicle, actors.steering, 0.0)
    return actor_steps(actors.state, accel, steering, actors.boxes[:, Box.LENGTH], H, dt)


def inflate_actor_boxes(
    states: np.ndarray,
    actors: ActorArrays,
    near_lane_change: bool = False,
    config: InflationConfig = INFLATION,
) -> np.ndarray:
    """PDM-Lite's forecast boxes ``(N, H, 5)`` from forecast states ``(N, H, 4)``.

    At step i of N (0-based, as PDM-Lite), an actor whose forecast speed is ≥ 1 m/s gets
    length × max(1.2, 1.2·i/N) — 2.0 instead of 1.2 when it is changing lanes (``lane_changing``) or the
    ego is near a lane change (PDM-Lite's ``near_lane_change``) — and width × max(1.0, 1.3·i/N).
    Crossing objects are PDM-Lite walkers instead: at least 3 m × 3 m, no speed factors.
    """
    N, H = states.shape[:2]
    frac = np.arange(H) / max(H, 1)  # i / N
    lane_change = actors.lane_changing | bool(near_lane_change)
    min_len = np.where(lane_change, config.actor_min_length_factor_lane_change, config.actor_min_length_factor)
    fast = states[..., State.SPEED] >= config.actor_speed_threshold_mps
    f_len = np.where(fast, np.maximum(min_len[:, None], config.actor_length_slope * frac[None]), 1.0)
    f_wid = np.where(fast, np.maximum(config.actor_min_width_factor, config.actor_width_slope * frac[None]), 1.0)
    length = actors.boxes[:, None, Box.LENGTH] * f_len
    width = actors.boxes[:, None, Box.WIDTH] * f_wid
    walker = (actors.kind == ActorKind.PEDESTRIAN)[:, None]
    length = np.where(walker, np.maximum(actors.boxes[:, None, Box.LENGTH], config.pedestrian_min_size_m), length)
    width = np.where(walker, np.maximum(actors.boxes[:, None, Box.WIDTH], config.pedestrian_min_size_m), width)
    return np.stack([states[..., 0], states[..., 1], length, width, states[..., 2]], axis=-1)


def actor_rollout(
    actors: ActorArrays,
    horizon: int,
    ego_xy: np.ndarray | None = None,
    radius_m: float = 50.0,
    ego_speed: float = 0.0,
    *,
    inflate: bool = True,
    near_lane_change: bool = False,
    dt: float = DT_S,
    config: InflationConfig = INFLATION,
) -> ActorRollout:
    """Non-reactive forecast of the actors near the ego (PDM-Lite, DESIGN §6).

    Args:
        actors: the world's snapshot.
        horizon: H frames.
        ego_xy: ``(2,)``; when given, only actors within ``radius_m + ego_speed · H · dt`` are kept —
            PDM-Lite's 50 m detection radius, widened by the distance a fast ego covers in the horizon
            (with ``ego_speed = 0`` it is PDM-Lite's fixed radius).
        inflate: apply PDM-Lite's forecast inflation (:func:`inflate_actor_boxes`); False → true boxes.
        near_lane_change: PDM-Lite's ego flag that raises every moving actor's minimum length factor.
    """
    H = int(horizon)
    if ego_xy is not None and len(actors):
        actors = actors.select(actors_within(actors, ego_xy, radius_m + max(float(ego_speed), 0.0) * H * dt))
    return rollout_from_states(actors, forecast_actor_states(actors, H, dt), inflate, near_lane_change, config)


def actors_within(actors: ActorArrays, ego_xy: np.ndarray, radius_m: float) -> np.ndarray:
    """``(N,)`` bool: actor centre within ``radius_m`` of ``ego_xy``."""
    d = np.hypot(*(actors.xy - np.asarray(ego_xy, dtype=np.float64)[None, :2]).T)
    return d <= radius_m


def rollout_from_states(
    actors: ActorArrays,
    states: np.ndarray,
    inflate: bool = True,
    near_lane_change: bool = False,
    config: InflationConfig = INFLATION,
) -> ActorRollout:
    """An :class:`ActorRollout` from forecast states ``(N, H, 4)`` (a prefix of a longer forecast is fine:
    inflation depends on the horizon H it is given)."""
    H = states.shape[1]
    if len(actors) == 0:
        return ActorRollout.empty(H)
    if inflate:
        boxes = inflate_actor_boxes(states, actors, near_lane_change, config)
    else:
        shape = states.shape[:2]
        boxes = np.stack(
            [states[..., 0], states[..., 1], np.broadcast_to(actors.boxes[:, None, Box.LENGTH], shape),
             np.broadcast_to(actors.boxes[:, None, Box.WIDTH], shape), states[..., 2]],
            axis=-1,
        )
    return ActorRollout(boxes, actors.ids.copy(), actors.kind.copy(), states[..., State.SPEED].copy())


# ---------------------------------------------------------------------------------- collision check


def collision_table(
    ego: EgoRollout,
    actors: ActorRollout,
    ego_length: float,
    ego_width: float,
    inflate_ego: bool,
    config: InflationConfig = INFLATION,
) -> tuple[np.ndarray, np.ndarray]:
    """First and last overlapping frame of every (candidate, actor) pair, ``(B, N)`` each, −1 if none.

    One pass over (candidate, frame, actor): a per-frame bounding circle of all candidates discards
    (frame, actor) pairs that no candidate can reach (the radius pre-filter); the survivors go through
    the separating-axis test (:func:`~rogctl.core.geometry.obb_apart`). Actor boxes are used as given
    (inflated or not by :func:`actor_rollout`); ``inflate_ego`` applies :func:`ego_inflation` with the
    rollout's initial speed. The actor forecast must cover at least the ego horizon.
    """
    B, H = ego.speeds.shape
    N = len(actors)
    first = np.full((B, N), -1, dtype=np.int64)
    last = np.full((B, N), -1, dtype=np.int64)
    if B == 0 or N == 0 or H == 0:
        return first, last
    assert actors.horizon >= H, (actors.horizon, H)
    fl, fw = ego_inflation(float(ego.initial_state[State.SPEED]), config) if inflate_ego else (1.0, 1.0)
    length, width = ego_length * fl, ego_width * fw
    ego_r = 0.5 * np.hypot(length, width) + PREFILTER_SLACK_M
    abox = actors.boxes[:, :H]
    # 1. (frame, actor) pairs within reach of any candidate at that frame.
    centre = ego.xy.mean(0)  # (H, 2)
    spread = np.sqrt(((ego.xy - centre) ** 2).sum(-1).max(0))  # (H,)
    reach = spread + ego_r + 0.5 * np.hypot(abox[..., Box.LENGTH], abox[..., Box.WIDTH])  # (N, H)
    near = ((abox[..., :2] - centre) ** 2).sum(-1) <= reach**2
    n_idx, t_idx = np.nonzero(near)  # actor-major, frames ascending
    if len(n_idx) == 0:
        return first, last
    # 2. every candidate against the surviving pairs: the exact separating-axis test (the ego's cosines
    # and sines once per (candidate, frame), not per pair).
    pair = abox[n_idx, t_idx]  # (K, 5)
    yaw = ego.poses[..., 2]
    hit = ~obb_apart(
        pair[:, Box.X] - ego.poses[:, t_idx, 0], pair[:, Box.Y] - ego.poses[:, t_idx, 1],
        np.cos(yaw)[:, t_idx], np.sin(yaw)[:, t_idx], 0.5 * length, 0.5 * width,
        np.cos(pair[:, Box.YAW]), np.sin(pair[:, Box.YAW]), 0.5 * pair[:, Box.LENGTH], 0.5 * pair[:, Box.WIDTH],
    )  # (B, K)  # fmt: skip
    # 3. per actor: first and last overlapping frame (pairs are grouped by actor).
    starts = np.flatnonzero(np.r_[True, n_idx[1:] != n_idx[:-1]])
    cols = n_idx[starts]
    f = np.minimum.reduceat(np.where(hit, t_idx, H), starts, axis=1)
    l = np.maximum.reduceat(np.where(hit, t_idx, -1), starts, axis=1)
    first[:, cols] = np.where(f < H, f, -1)
    last[:, cols] = l
    return first, last


def first_collision(
    ego: EgoRollout,
    actors: ActorRollout,
    ego_length: float,
    ego_width: float,
    inflate_ego: bool,
    config: InflationConfig = INFLATION,
):
    """Per candidate: ``(collides (B,) bool, frame (B,) int (−1 if none), actor (B,) id (−1 if none))``.

    The actor is the one overlapping at the earliest frame (ties: the first in ``actors`` order)."""
    collides, f0, _, actor = collision_interval(ego, actors, ego_length, ego_width, inflate_ego, config)
    return collides, f0, actor


def collision_interval(
    ego: EgoRollout,
    actors: ActorRollout,
    ego_length: float,
    ego_width: float,
    inflate_ego: bool,
    config: InflationConfig = INFLATION,
):
    """Like :func:`first_collision`, plus the last overlapping frame with that same (responsible) actor:
    ``(collides (B,), first (B,), last (B,), actor (B,))`` — the overlap interval Local-Shift needs."""
    first, last = collision_table(ego, actors, ego_length, ego_width, inflate_ego, config)
    B, N = first.shape
    if N == 0:
        none = np.full(B, -1, dtype=np.int64)
        return np.zeros(B, bool), none, none.copy(), none.copy()
    H = ego.horizon
    key = np.where(first >= 0, first, H + 1)
    col = key.argmin(1)
    rows = np.arange(B)
    collides = key[rows, col] <= H
    f0 = np.where(collides, first[rows, col], -1)
    f1 = np.where(collides, last[rows, col], -1)
    actor = np.where(collides, actors.ids[col], -1)
    return collides, f0, f1, actor
