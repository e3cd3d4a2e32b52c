"""Controller-in-the-loop ego rollout (paper Alg. 1), non-reactive actor rollout and the batched
collision check (DESIGN §6).

``ego_rollout`` runs B candidate plans through the deployed controllers in one compiled frame loop
(the per-vehicle controller and ego-model functions the sim calls); ``actor_rollout`` steps N actors
together in numpy; ``collision_table`` tests every (candidate, frame, actor)
triple in one compiled pass — bounding-circle (radius) filters, then the exact separating-axis test
(:func:`~rogctl.core.geometry.obb_apart`, the test behind
:func:`~rogctl.core.geometry.boxes_overlap`) on the survivors. ``rollout_to_collision`` is the first
two in one pass for plans that are dropped at their first collision (Alg. 2's candidates): the frame
loop checks each frame with the same pair test as it goes and stops a candidate where it collides.

Frame convention: rollout frame ``k`` (0-based) is the state *after* ``k + 1`` steps, i.e. at time
``(k + 1) · dt``; a collision "at frame k" is an overlap of the boxes at that time.

Box inflation (PDM-Lite's forecast margins, :class:`InflationConfig`) is a choice of the caller:

- PDM-Collision (``expert/pdm_lite.py``) inflates both the ego (``inflate_ego=True``) and the actors;
- Alg. 2's collision-free test (``expert/rog.py``) and the diagnose study do too (App. D.7: the
  inflation accounts for the uncertainty of both the actor forecasts and the ego's execution);
  ``RogConfig.validate_inflated_ego`` / ``validate_inflated_actors`` switch either side off;
- plain boxes on both sides: ``actor_rollout(..., inflate=False)`` and ``inflate_ego=False``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from rogctl.core.control import ControllerState, DrivingController, lateral_update, longitudinal_inputs, longitudinal_update
from rogctl.core.geometry import PREFILTER_SLACK_M, Box, PathTable, make_boxes, nearest_vertex_segments, obb_apart
from rogctl.core.kinematics import DT_S, EGO_PARAMS, EgoParams, State, actor_steps, pose_step, speed_step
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


@njit(cache=True, error_model="numpy")
def _siblings(path_index, hint):
    """Candidates that start alike — the same path and the same first segment to search around — and so
    drive alike while their target speeds ask the same of the longitudinal controller. Returns
    ``first (B,)``: the first candidate that starts like b (b itself if none before it), and ``source
    (B,)`` bool: whether a later candidate starts like b (whose frames b may then hand on)."""
    B = len(path_index)
    first, last = np.arange(B), np.arange(B)
    for b in range(B):
        for j in range(b):
            if first[j] == j and path_index[j] == path_index[b] and hint[j] == hint[b]:
                first[b] = j
                last[j] = b
                break
    source = np.zeros(B, dtype=np.bool_)
    for b in range(B):
        source[b] = last[first[b]] > b
    return first, source


@njit(cache=True, error_model="numpy")
def _frames_alike(v0, speeds, s, b, v_targets, allow_brake, brake_below, lon_params, limit):
    """How many first frames (at most ``limit``, the frames s has) candidate b drives exactly as
    candidate s, which starts like it (:func:`_siblings`) and is rolled out (``speeds (B, H)``, ``v0``
    the speed before frame 0): frame after frame both are in the same state as long as
    :func:`longitudinal_inputs` of their target speeds agree at s's speed — and the brake, where it
    fires, is allowed for both or for neither."""
    for k in range(limit):
        v = v0 if k == 0 else speeds[s, k - 1]
        brake_b, error_b = longitudinal_inputs(v, v_targets[b], brake_below, lon_params)
        brake_s, error_s = longitudinal_inputs(v, v_targets[s], brake_below, lon_params)
        if brake_b != brake_s or brake_b * allow_brake[b] != brake_s * allow_brake[s] or error_b != error_s:
            return k
    return limit


@njit(cache=True, error_model="numpy")
def _rollout_rows(paths, cum, path_index, hint, state, v_targets, allow_brake, horizon, lat_window, lat_total, lat_count,
                  lon_window, lon_total, lon_count, brake_below, dt, lat_params, lon_params, ego_params,
                  boxes, reach, half_length, half_width, keep):  # fmt: skip
    """The frame loop of :func:`ego_rollout` and :func:`rollout_to_collision`, compiled: candidate by
    candidate, frame by frame, the deployed controllers (:func:`longitudinal_update`,
    :func:`lateral_update`) and the ego model (:func:`speed_step`, :func:`pose_step`) — the functions
    the sim calls, on one vehicle at a time.

    With actor ``boxes (N, H, 5)`` (N may be 0: no check), each frame is also checked against them
    (:func:`_first_overlap`, the collision check's own pair test) until the candidate's first collision,
    where a candidate that is not ``keep`` stops: its later frames stay NaN.

    A candidate that starts like an earlier one (:func:`_siblings`: Alg. 2's target speeds along one
    path, PDM-Lite's forecast and plan rows) takes the frames it would drive exactly as that one
    (:func:`_frames_alike`; of several, the longest run) and goes on from that one's state: the same
    numbers, computed once — and the same collision, when that one's first lies among them. So a
    candidate that may hand frames on records its controller state before each frame it has (``snap``:
    the PID windows and totals, the path segment; the pose and speed are the rollout's own).

    Returns ``poses, speeds, controls`` and per candidate the first colliding frame and actor (−1)."""
    B, H, N = len(path_index), horizon, boxes.shape[0]
    poses, speeds, controls = np.empty((B, H, 3)), np.empty((B, H)), np.empty((B, H, 3))
    hit_frame, hit_actor = np.full(B, -1, dtype=np.int64), np.full(B, -1, dtype=np.int64)
    frames = np.full(B, H, dtype=np.int64)  # frames rolled out (fewer where a candidate stopped)
    front_wb, rear_wb, steer_gain, brake_threshold, brake_accel, throttle_accel, drag = ego_params
    WL, WN = len(lat_window), len(lon_window)
    first, source = _siblings(path_index, hint)
    row = np.cumsum(source) - 1  # candidate b's row of ``snap`` (where source[b])
    snap = np.empty((source.sum(), H, WL + WN + 3))
    for b in range(B):
        g = path_index[b]
        path, c = paths[g], cum[g]
        start, src = 0, -1
        for s in range(first[b], b):
            if first[s] == first[b]:
                alike = _frames_alike(state[3], speeds, s, b, v_targets, allow_brake, brake_below, lon_params, frames[s])
                if alike > start:
                    start, src = alike, s
        if src >= 0:
            poses[b, :start], speeds[b, :start], controls[b, :start] = poses[src, :start], speeds[src, :start], controls[src, :start]
            if source[b]:
                snap[row[b], :start] = snap[row[src], :start]
            if 0 <= hit_frame[src] < start:  # b drives into s's first collision
                hit_frame[b], hit_actor[b] = hit_frame[src], hit_actor[src]
        stopped = hit_frame[b] >= 0 and not keep[b]
        if start < H and not stopped:
            if src >= 0:
                saved = snap[row[src], start]
                lat_w, lon_w = saved[:WL].copy(), saved[WL : WL + WN].copy()
                lat_t, lon_t, seg = saved[WL + WN], saved[WL + WN + 1], np.int64(saved[WL + WN + 2])
                xy, yaw, v = complex(poses[src, start - 1, 0], poses[src, start - 1, 1]), poses[src, start - 1, 2], speeds[src, start - 1]
            else:
                lat_w, lon_w = lat_window.copy(), lon_window.copy()
                lat_t, lon_t, seg = lat_total, lon_total, hint[b]
                xy, yaw, v = state[0] + 1j * state[1], state[2], state[3]
            lat_n, lon_n = min(lat_count + start, WL), min(lon_count + start, WN)  # the PIDs count one error a frame
            checking = N > 0 and hit_frame[b] < 0
            for k in range(start, H):
                if source[b]:  # also the state after a stop, for a sibling that keeps going
                    saved = snap[row[b], k]
                    saved[:WL], saved[WL : WL + WN] = lat_w, lon_w
                    saved[WL + WN], saved[WL + WN + 1], saved[WL + WN + 2] = lat_t, lon_t, seg
                if stopped:
                    break
                throttle, brake, lon_t, lon_n = longitudinal_update(v, v_targets[b], brake_below, lon_w, lon_t, lon_n, lon_params)
                brake = brake * allow_brake[b]
                v_next, distance = speed_step(v, throttle, brake, dt, brake_threshold, brake_accel, throttle_accel, drag)
                # the hint: where the ego will be on the path next frame (it moves ``distance`` in this one)
                steer, lat_t, lat_n, seg = lateral_update(path, c, xy.real, xy.imag, yaw, v, distance, seg, lat_w, lat_t, lat_n, lat_params)
                xy, yaw = pose_step(xy, yaw, distance, steer, front_wb, rear_wb, steer_gain)
                v = v_next
                poses[b, k, 0], poses[b, k, 1], poses[b, k, 2], speeds[b, k] = xy.real, xy.imag, yaw, v
                controls[b, k, 0], controls[b, k, 1], controls[b, k, 2] = throttle, brake, steer
                if checking:
                    n = _first_overlap(xy.real, xy.imag, np.cos(yaw), np.sin(yaw), boxes, reach, k, half_length, half_width)
                    if n >= 0:
                        hit_frame[b], hit_actor[b], checking, stopped = k, n, False, not keep[b]
        if stopped:
            frames[b] = hit_frame[b] + 1
            poses[b, frames[b] :], speeds[b, frames[b] :], controls[b, frames[b] :] = np.nan, np.nan, np.nan
    return poses, speeds, controls, hit_frame, hit_actor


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
            ``path_index (B,)`` says which path each candidate follows — or those paths in a
            :class:`PathTable` (one per frame serves the plan's rollouts, the deployed controller and
            its path points, with the arc lengths computed once).
        v_targets: ``(B,)`` (or scalar) target speeds [m/s].
        horizon: H frames.
        controller_state: the sim ego's controller windows (batch 1); every candidate continues where
            the deployed controller stands.
        controller: the shared :class:`DrivingController`.
        allow_brake: ``(B,)`` or scalar. False → PDM-Lite's throttle-only forecast: the brake command is
            forced to 0 (the throttle PID still runs and gives no throttle when the brake rule fires,
            so the ego coasts on drag).
    Returns:
        :class:`EgoRollout` with ``(B, H, ...)`` arrays.

    Frame by frame this is :meth:`DrivingController.controls` followed by :func:`ego_step`: the compiled
    loop (:func:`_rollout_rows`) calls the per-vehicle functions those two are made of. The one
    difference is the closest-point search: the sim's controller searches the whole path, a rollout
    searches around where the ego is expected (the last projection plus the distance it travels in the
    frame; the first frame around the path's vertex nearest to the ego) and slides on while the closest
    segment is at the edge of the search (:func:`~rogctl.core.geometry.closest_on_path`). That is the
    global answer whenever the global closest point lies in the valley of the distance the search
    follows, which it always did in tests and benchmarks except behind a Local-Shift of more than
    ~2.5 m over its 2 m ease: there the ramp's far side comes as close as its near side, the
    controller's projection jumps ahead and the rollout's follows a few frames later (≤ ~0.15 m of
    position).

    Why a compiled loop: in numpy, a frame costs its ~40 calls' overhead (~2 µs each) whatever the batch,
    ~5 ms for one candidate over 50 frames; iterating all H frames at once towards the loop's fixed point
    was tried and does not converge usefully (an error in one frame's pose grows through the PID into
    the next frames instead of dying out).

    Candidates on one path (``path_index``) drive alike for as long as their target speeds ask the
    same of the longitudinal controller — Alg. 2's {0.5 v, 0.25 v, 0} all brake at first; PDM-Lite's
    throttle-only forecast and its plan cruise alike until the brake rule fires —, and those frames
    are computed once (:func:`_rollout_rows`), to the same numbers: 46 % less time for the 46
    junction candidates of ``benchmarks/rollout.py``, none lost where no two candidates share a path.
    Alg. 2 also checks its candidates as they go (:func:`rollout_to_collision`): the 46 stop at their
    first collisions, 332 frames rolled out instead of 1220.

    ``tests/test_rollout.py`` pins this function to :meth:`DrivingController.controls` + :func:`ego_step`
    and to the simulated ego.
    """
    return _run_rollout(state, paths, v_targets, horizon, controller_state, controller, allow_brake, path_index, dt, params)[0]


def _per_row(values, B: int, dtype) -> np.ndarray:
    """``(B,)`` contiguous ``dtype`` values from one value or B of them (``np.broadcast_to`` costs ~7 µs)."""
    a = np.asarray(values, dtype=dtype)
    if a.shape == (B,):
        return np.ascontiguousarray(a)
    return np.full(B, a.reshape(-1)[0] if a.size == 1 else a, dtype=dtype)


_NO_BOXES, _NO_REACH = np.zeros((0, 0, 5)), np.zeros((0, 0))


def _run_rollout(state, paths, v_targets, horizon, controller_state, controller, allow_brake, path_index, dt, params,
                 boxes=_NO_BOXES, reach=_NO_REACH, half_extents=(0.0, 0.0), keep=None):  # fmt: skip
    """:func:`ego_rollout`'s inputs to :func:`_rollout_rows`, with the collision check's when actor
    ``boxes (N, H, 5)`` are given. Returns ``(EgoRollout, first frame (B,), first actor index (B,))``."""
    controller = controller or DrivingController()
    state = np.asarray(state, dtype=np.float64).reshape(4)
    table = paths if isinstance(paths, PathTable) else PathTable(paths)
    G = len(table.paths)
    path_index = np.arange(G) if path_index is None else np.asarray(path_index, dtype=np.int64)
    B = len(path_index)
    H = int(horizon)
    v_t, allow = _per_row(v_targets, B, np.float64), _per_row(allow_brake, B, np.float64)
    if B == 0 or H == 0:
        none = np.full(B, -1, dtype=np.int64)
        return EgoRollout(np.empty((B, H, 3)), np.empty((B, H)), np.empty((B, H, 3)), state), none, none.copy()
    keep = _per_row(True if keep is None else keep, B, np.bool_)
    cs = controller_state if controller_state is not None else controller.initial_state(1)
    assert len(cs.lateral.total) == len(cs.longitudinal.total) == 1, "a rollout continues one controller: pass a batch-1 state"
    hint = nearest_vertex_segments(table.paths, state[State.X], state[State.Y])[path_index]
    p = params
    poses, speeds, controls, hit_frame, hit_actor = _rollout_rows(
        table.paths, table.cum, path_index, hint, state, v_t, allow, H,
        cs.lateral.window[0], float(cs.lateral.total[0]), cs.lateral.count,
        cs.longitudinal.window[0], float(cs.longitudinal.total[0]), cs.longitudinal.count,
        controller.longitudinal.params.target_brake_speed, dt, controller.lateral.values, controller.longitudinal.values,
        (p.front_wb, p.rear_wb, p.steer_gain, p.brake_threshold, p.brake_accel, p.throttle_accel, p.drag),
        boxes, reach, half_extents[0], half_extents[1], keep,
    )  # fmt: skip
    return EgoRollout(poses, speeds, controls, state), hit_frame, hit_actor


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


@njit(cache=True, error_model="numpy")
def actor_reach(boxes, ego_radius):
    """``(N, H)`` the radius pre-filter's distance: ego radius + each actor box's bounding-circle radius."""
    return ego_radius + 0.5 * np.sqrt(boxes[:, :, 2] * boxes[:, :, 2] + boxes[:, :, 3] * boxes[:, :, 3])


@njit(cache=True, error_model="numpy")
def pair_overlaps(dx, dy, reach, cos_e, sin_e, half_length, half_width, box):
    """The collision check of one (ego, actor) pair: whether the ego box (heading cos/sin ``cos_e,
    sin_e``) and the actor's ``box (5,)`` overlap, centre offset ``dx, dy`` (actor − ego) — their
    bounding circles first (``reach``, :func:`actor_reach`), then the exact separating-axis test."""
    if dx * dx + dy * dy > reach * reach:
        return False
    return not obb_apart(dx, dy, cos_e, sin_e, half_length, half_width, np.cos(box[4]), np.sin(box[4]), 0.5 * box[2], 0.5 * box[3])


@njit(cache=True, error_model="numpy")
def _first_overlap(x, y, cos_e, sin_e, boxes, reach, t, half_length, half_width):
    """The first actor of ``boxes (N, H, 5)`` whose box at frame t overlaps the ego box at (x, y) with
    heading cos/sin ``cos_e, sin_e``; −1 if none (the rollout's per-frame check)."""
    for n in range(boxes.shape[0]):
        if pair_overlaps(boxes[n, t, 0] - x, boxes[n, t, 1] - y, reach[n, t], cos_e, sin_e, half_length, half_width, boxes[n, t]):
            return n
    return -1


@njit(cache=True, error_model="numpy")
def _collision_rows(poses, boxes, half_length, half_width, ego_radius, first, last):
    """The loop of :func:`collision_table`, compiled: per frame, the bounding circle of all candidates
    discards the actors no candidate can reach; per (candidate, actor) left, :func:`pair_overlaps`.
    Writes ``first``/``last`` (B, N)."""
    B, H, N = poses.shape[0], poses.shape[1], boxes.shape[0]
    cos_e, sin_e = np.cos(poses[:, :, 2]), np.sin(poses[:, :, 2])
    reach = actor_reach(boxes, ego_radius)
    for t in range(H):
        cx, cy = poses[:, t, 0].mean(), poses[:, t, 1].mean()
        spread = np.sqrt(((poses[:, t, 0] - cx) ** 2 + (poses[:, t, 1] - cy) ** 2).max())
        for n in range(N):
            box = boxes[n, t]
            if (box[0] - cx) ** 2 + (box[1] - cy) ** 2 > (spread + reach[n, t]) ** 2:
                continue
            for b in range(B):
                if pair_overlaps(box[0] - poses[b, t, 0], box[1] - poses[b, t, 1], reach[n, t], cos_e[b, t], sin_e[b, t], half_length, half_width, box):
                    if first[b, n] < 0:
                        first[b, n] = t
                    last[b, n] = t


def ego_half_extents(initial_speed: float, ego_length: float, ego_width: float, inflate_ego: bool, config: InflationConfig):
    """Half-length, half-width and pre-filter radius [m] of the ego box the collision check uses:
    inflated by :func:`ego_inflation` at the rollout's initial speed when ``inflate_ego``."""
    fl, fw = ego_inflation(initial_speed, config) if inflate_ego else (1.0, 1.0)
    length, width = ego_length * fl, ego_width * fw
    return 0.5 * length, 0.5 * width, 0.5 * float(np.hypot(length, width)) + PREFILTER_SLACK_M


def collision_table(
    ego: EgoRollout,
    actors: ActorRollout,
    ego_length: float,
    ego_width: float,
    inflate_ego: bool,
    config: InflationConfig = INFLATION,
) -> tuple[np.ndarray, np.ndarray]:
    """First and last overlapping frame of every (candidate, actor) pair, ``(B, N)`` each, −1 if none.

    One compiled pass over (candidate, frame, actor) (:func:`_collision_rows`): a per-frame bounding
    circle of all candidates discards (frame, actor) pairs that no candidate can reach, then each
    candidate's bounding circle (the radius pre-filters); the survivors go through the separating-axis
    test (:func:`~rogctl.core.geometry.obb_apart`). Actor boxes are used as given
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
    half_length, half_width, ego_r = ego_half_extents(float(ego.initial_state[State.SPEED]), ego_length, ego_width, inflate_ego, config)
    _collision_rows(ego.poses, np.ascontiguousarray(actors.boxes[:, :H]), half_length, half_width, ego_r, first, last)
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


def rollout_to_collision(
    state: np.ndarray,
    paths: np.ndarray,
    v_targets: np.ndarray,
    horizon: int,
    actors: ActorRollout,
    ego_length: float,
    ego_width: float,
    inflate_ego: bool,
    controller_state: ControllerState | None = None,
    controller: DrivingController | None = None,
    *,
    keep=True,
    allow_brake=True,
    path_index: np.ndarray | None = None,
    dt: float = DT_S,
    params: EgoParams = EGO_PARAMS,
    config: InflationConfig = INFLATION,
):
    """:func:`ego_rollout` and :func:`first_collision` in one pass, for plans that are dropped at their
    first collision (Alg. 2's candidates): each frame is checked as it is rolled out, and a candidate
    that is not ``keep (B,)`` (or scalar) stops at its first collision — its later frames are NaN.

    Same numbers as the two calls: poses, speeds and controls up to the first collision (all frames of a
    ``keep`` row), and ``(collides, frame, actor id)``. Returns ``(rollout, collides (B,), frame (B,),
    actor (B,))``; arguments as :func:`ego_rollout` and :func:`first_collision`."""
    H = int(horizon)
    if len(actors) == 0 or H == 0:
        roll = ego_rollout(state, paths, v_targets, H, controller_state, controller, allow_brake=allow_brake, path_index=path_index, dt=dt, params=params)
        none = np.full(roll.batch, -1, dtype=np.int64)
        return roll, np.zeros(roll.batch, bool), none, none.copy()
    assert actors.horizon >= H, (actors.horizon, H)
    speed = float(np.asarray(state, dtype=np.float64).reshape(4)[State.SPEED])
    half_length, half_width, ego_r = ego_half_extents(speed, ego_length, ego_width, inflate_ego, config)
    boxes = np.ascontiguousarray(actors.boxes[:, :H])
    roll, frame, index = _run_rollout(state, paths, v_targets, H, controller_state, controller, allow_brake, path_index, dt, params,
                                      boxes, actor_reach(boxes, ego_r), (half_length, half_width), keep)  # fmt: skip
    collides = frame >= 0
    return roll, collides, frame, np.where(collides, actors.ids[np.maximum(index, 0)], -1)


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
