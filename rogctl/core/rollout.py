"""Controller-in-the-loop ego rollout (paper Alg. 1), non-reactive actor rollout and the batched
collision check (DESIGN §6).

Everything is batched: ``ego_rollout`` steps B candidate plans together and loops over the H frames only;
``actor_rollout`` steps N actors together; ``collision_table`` tests every (candidate, frame, actor)
triple in one pass — a per-frame bounding-circle (radius) filter, then the exact separating-axis test
(:func:`obb_overlap`, the closed form of :func:`~rogctl.core.geometry.boxes_overlap`) on the survivors.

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

from rogctl.core.control import ControllerState, DrivingController, LongitudinalParams, PIDState
from rogctl.core.geometry import Box, make_boxes
from rogctl.core.kinematics import DT_S, EGO_PARAMS, EgoParams, State, actor_step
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


_RAD_TO_ERROR = 180.0 / np.pi / 90.0  # LateralController: heading error in degrees / 90


def _pid_window(state: PIDState) -> tuple[np.ndarray, int]:
    """The (batch 1) error window with its unfilled (older than ``count``) entries zeroed, and the count
    — what ``take(np.zeros(B, int))`` replicates for every candidate."""
    assert state.window.shape[0] == 1, "a rollout continues one controller: pass a batch-1 state"
    size = state.window.shape[1]
    count = int(state.count[0])
    window = state.window[0] * (np.arange(size) >= size - count)
    return window, count


def _speed_profile(v0: float, v_target: float, allow_brake: bool, window: np.ndarray, count: int,
                   horizon: int, lon: LongitudinalParams, params: EgoParams, dt: float) -> list[tuple]:
    """The longitudinal half of the rollout for one (target speed, brake mode), in scalar arithmetic.

    The brake rule, the throttle PID (``LongitudinalController`` / ``pid_step``) and the speed update of
    :func:`ego_step` depend on speed, target and PID window only — never on the path or the steering —
    so candidates that share a target speed share one speed profile, and a handful of scalar loops is
    cheaper than numpy calls. Returns H tuples (throttle, brake, speed at the start of the step, the mean
    speed :func:`ego_step` integrates positions with, speed after the step)."""
    size = len(window)
    errors = [float(e) for e in window]  # unfilled entries are zero
    running = sum(errors)
    v = float(v0)
    brake_target = v_target < lon.target_brake_speed
    rho_v = lon.brake_ratio * v_target
    out = []
    for _ in range(horizon):
        brake = brake_target or v > rho_v
        delta = min(max(v_target - v, 0.0), lon.clip_delta)
        prev = errors[-1]
        running += delta - errors[0]
        errors = errors[1:] + [delta]
        count = min(count + 1, size)
        pid = lon.kp * delta
        if count >= 2:
            pid += lon.ki * (running / count) + lon.kd * (delta - prev)
        throttle = 0.0 if brake else min(max(pid, 0.0), lon.clip_throttle)
        brake = brake and allow_brake
        accel = params.brake_accel if brake else params.throttle_accel * throttle - params.drag * v
        v_raw = v + accel * dt
        v_next = max(0.0, v_raw)
        moving_dt = v / max(-accel, 1e-9) if v_raw < 0.0 else dt  # a stop within the step ends it early
        out.append((throttle, float(brake), v, 0.5 * (v + v_next) * moving_dt / dt, v_next))
        v = v_next
    return out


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
            target speed then share the per-path precomputation).
        v_targets: ``(B,)`` (or scalar) target speeds [m/s].
        horizon: H frames.
        controller_state: the sim ego's controller windows (batch 1); replicated for every candidate
            (``take(np.zeros(B, int))``), so each rollout continues where the deployed controller stands.
        controller: the shared :class:`DrivingController` (its parameters are used).
        allow_brake: ``(B,)`` or scalar. False → PDM-Lite's throttle-only forecast: the brake command is
            forced to 0 (the throttle PID still runs and gives no throttle when the brake rule fires,
            so the ego coasts on drag).
    Returns:
        :class:`EgoRollout` with ``(B, H, ...)`` arrays.

    This is :meth:`DrivingController.controls` followed by :func:`ego_step`, frame by frame, written
    out for speed — a numpy call costs about a microsecond whatever the batch, so the number of calls
    per frame is the cost:

    - the longitudinal half (brake rule, throttle PID, speed update) does not depend on the path, so it
      runs once per distinct (target speed, brake mode) in scalar arithmetic (:func:`_speed_profile`);
    - arc lengths, segment tables and search offsets are computed once per call (once per shared path);
    - the closest-point search runs in a window of segments around the previous frame's projection (the
      ego moves less than the window per frame) instead of over the whole path. This equals the
      controller's global search except on a path that comes back within reach of the ego, which a
      20–100 m path window never does.

    ``tests/test_rollout.py`` pins this function to :meth:`DrivingController.controls` + :func:`ego_step`
    and to the simulated ego.
    """
    controller = controller or DrivingController()
    state = np.asarray(state, dtype=np.float64).reshape(4)
    paths = np.ascontiguousarray(paths, dtype=np.float64)
    assert paths.ndim == 3 and paths.shape[2] == 2 and paths.shape[1] >= 2, paths.shape
    G, P, _ = paths.shape
    path_index = np.arange(G) if path_index is None else np.asarray(path_index, dtype=np.int64)
    B = len(path_index)
    H = int(horizon)
    v_t = np.broadcast_to(np.asarray(v_targets, dtype=np.float64), (B,))
    allow = np.broadcast_to(np.asarray(allow_brake, dtype=bool), (B,))
    if B == 0 or H == 0:
        return EgoRollout(np.empty((B, H, 3)), np.empty((B, H)), np.empty((B, H, 3)), state)
    cs = controller_state if controller_state is not None else controller.initial_state(1)
    lat_p, lon_p = controller.lateral.params, controller.longitudinal.params

    # --- 1. the speed profile of every distinct (target speed, brake mode) -----------------------------
    lon_w, lon_n = _pid_window(cs.longitudinal)
    keys = list(zip(v_t.tolist(), allow.tolist()))
    distinct = list(dict.fromkeys(keys))
    profiles = np.array([_speed_profile(state[State.SPEED], vt, al, lon_w, lon_n, H, lon_p, params, dt) for vt, al in distinct])
    which = np.array([distinct.index(key) for key in keys]) if len(distinct) > 1 else np.zeros(B, dtype=np.int64)
    throttle, brake, v_start, v_mean, v_next = profiles[which].transpose(2, 1, 0)  # (H, B) each
    lookahead = np.floor(np.clip(lat_p.speed_scale * v_start * 3.6 + lat_p.speed_offset, lat_p.min_points, lat_p.max_points)) * lat_p.spacing_m
    step_m = v_mean * dt

    # --- 2. once per call: per-path tables in a padded "block" layout --------------------------------
    # Path g owns Q entries from blk = g·Q; entry off + i holds vertex i (the others hold far-away
    # vertices that never win the nearest-vertex search); the segments before and after vertex entry f
    # are at entries f − 1 and f (the first and last segment repeat at the ends). The padding lets the
    # search window slide and the look-ahead index run without any clipping.
    zp = paths[..., 0] + 1j * paths[..., 1]  # (G, P)
    ab = zp[:, 1:] - zp[:, :-1]  # (G, P-1)
    cum = np.zeros((G, P))
    np.cumsum(np.abs(ab), axis=1, out=cum[:, 1:])  # arc_length(paths)
    mean_seg = max(float(cum[:, -1].min()) / (P - 1), 1e-3)
    back = 3  # search window: from 3 vertices behind the last one to the farthest the ego gets in a
    W = int(np.ceil(float(step_m.max()) / (0.7 * mean_seg))) + back + 3  # frame at 0.7× spacing
    off = back + 1
    Q = off + P + W
    inner = slice(off, off + P - 1)  # entries of segments 0 … P-2

    def table(values, first, last, fill):
        out = np.full((G, Q), fill, dtype=values.dtype)
        out[:, inner], out[:, off - 1], out[:, off + P - 1] = values, first, last
        return out.ravel()

    tab_a = table(zp[:, :-1], zp[:, 0], zp[:, -2], 0.0)
    tab_ab = table(ab, ab[:, 0], ab[:, -1], 1.0)
    tab_abc = tab_ab.conj()
    len2 = np.maximum(ab.real**2 + ab.imag**2, 1e-12)
    seg_len = np.sqrt(len2)
    tab_inv = table(1.0 / len2, 1.0 / len2[:, 0], 1.0 / len2[:, -1], 1.0)
    tab_len = table(seg_len, seg_len[:, 0], seg_len[:, -1], 0.0)
    tab_cum0 = table(cum[:, :-1], cum[:, 0], cum[:, -2], 0.0)
    inv_dcum = 1.0 / np.maximum(cum[:, 1:] - cum[:, :-1], 1e-9)
    tab_inv_dcum = table(inv_dcum, inv_dcum[:, 0], inv_dcum[:, -1], 1.0)
    vert = np.full((G, Q), 1e12 + 0j)
    vert[:, off : off + P] = zp
    tab_vert = vert.ravel()
    # Look-ahead interpolation (interpolate_path): one batched searchsorted over all paths' arc
    # lengths, path g's living in [g·span, g·span + span/2); searchsorted index i (≥ 1) → segment i − 1.
    lookahead_max = lat_p.max_points * lat_p.spacing_m
    span = 2.0 * (float(cum[:, -1].max()) + lookahead_max + 1.0)
    cum_search = (cum + (np.arange(G) * span)[:, None]).ravel()
    s_off = path_index * span
    blk = path_index * Q
    i_off = blk + off - 1 - path_index * P
    i_max = blk + off + P - 2  # entry of the last segment
    win = np.arange(W)[None, :] - back
    # First projection: the nearest vertex over the whole path.
    f = (np.abs(zp - (state[0] + 1j * state[1])).argmin(1) + off)[path_index] + blk
    yaw_gain = step_m / params.rear_wb

    # --- 3. the lateral half, frame by frame --------------------------------------------------------
    lat_w, lat_n = _pid_window(cs.lateral)
    errors = [np.full(B, e) for e in lat_w]  # the lateral window, oldest first
    running = np.full(B, float(lat_w.sum()))
    size = len(errors)
    k_beta = params.rear_wb / (params.front_wb + params.rear_wb)
    rows = np.arange(B)
    pair = np.array([-1, 0])
    z = np.full(B, state[0] + 1j * state[1])
    yaw = np.full(B, state[2])
    zs, yaws, steers = [], [], []
    for k in range(H):
        # 3a. project_on_path: the nearest vertex in the window, then the exact foot point on the two
        # segments that meet there (the closest segment of a dense path touches its closest vertex)
        jv = f[:, None] + win
        f = jv[rows, np.abs(z[:, None] - tab_vert[jv]).argmin(1)]
        e2 = f[:, None] + pair  # (B, 2) block entries of the two segments
        ap = z[:, None] - tab_a[e2]
        t = np.minimum(np.maximum((ap * tab_abc[e2]).real * tab_inv[e2], 0.0), 1.0)
        d = np.abs(ap - t * tab_ab[e2])
        second = d[:, 1] < d[:, 0]  # argmin: the earlier segment on a tie
        e = f - 1 + second
        s = tab_cum0[e] + np.where(second, t[:, 1], t[:, 0]) * tab_len[e]
        # 3b. the look-ahead point (interpolate_path) and the heading error to it (degrees / 90)
        s_t = s + lookahead[k]
        ei = np.minimum(cum_search.searchsorted(s_t + s_off, side="right") + i_off, i_max)
        target = tab_a[ei] + (s_t - tab_cum0[ei]) * tab_inv_dcum[ei] * tab_ab[ei]
        w = (target - z) * np.exp(-1j * yaw)  # the look-ahead point in the ego frame
        error = np.arctan2(w.imag, w.real) * _RAD_TO_ERROR
        # 3c. the lateral PID (pid_step: integral = mean of the window, whose unfilled entries are 0)
        prev = errors[-1]
        running = running + (error - errors[0])
        errors = errors[1:] + [error]
        lat_n = min(lat_n + 1, size)
        steer = lat_p.kp * error
        if lat_n >= 2:
            steer = steer + (lat_p.ki * (running / lat_n) + lat_p.kd * (error - prev))
        steer = np.minimum(np.maximum(steer, -1.0), 1.0)
        # 3d. the pose update of ego_step (its speed update is in the profile)
        beta = np.arctan(k_beta * np.tan(params.steer_gain * steer))
        z = z + step_m[k] * np.exp(1j * (yaw + beta))
        yaw = yaw + yaw_gain[k] * np.sin(beta)
        zs.append(z), yaws.append(yaw), steers.append(steer)
    zs = np.stack(zs, 1)
    poses = np.stack([zs.real, zs.imag, np.stack(yaws, 1)], -1)
    speeds = v_next.T.copy()
    controls = np.stack([throttle.T, brake.T, np.stack(steers, 1)], -1)
    return EgoRollout(poses, speeds, controls, state)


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
    :func:`actor_step`: vehicles keep their last (steering, acceleration) — exactly what highway-env
    would do if they kept them; static objects (speed 0) stay; crossing objects keep their velocity
    (zero steering and acceleration: a straight line along the heading)."""
    N, H = len(actors), int(horizon)
    out = np.empty((N, H, 4))
    if N == 0 or H == 0:
        return out
    vehicle = actors.kind == ActorKind.VEHICLE
    accel = np.where(vehicle, actors.accel, 0.0)
    steering = np.where(vehicle, actors.steering, 0.0)
    length = actors.boxes[:, Box.LENGTH]
    s = actors.state
    for k in range(H):
        s = actor_step(s, accel, steering, length, dt)
        out[:, k] = s
    return out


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
    the separating-axis test (:func:`obb_overlap`). Actor boxes are used as given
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
    ego_r = 0.5 * np.hypot(length, width)
    abox = actors.boxes[:, :H]
    # 1. (frame, actor) pairs within reach of any candidate at that frame.
    centre = ego.xy.mean(0)  # (H, 2)
    spread = np.sqrt(((ego.xy - centre) ** 2).sum(-1).max(0))  # (H,)
    reach = spread + ego_r + 0.5 * np.hypot(abox[..., Box.LENGTH], abox[..., Box.WIDTH])  # (N, H)
    near = ((abox[..., :2] - centre) ** 2).sum(-1) <= reach**2
    n_idx, t_idx = np.nonzero(near)  # actor-major, frames ascending
    if len(n_idx) == 0:
        return first, last
    # 2. every candidate against the surviving pairs: the separating-axis test in closed form.
    hit = obb_overlap(ego.poses[:, t_idx], 0.5 * length, 0.5 * width, abox[n_idx, t_idx])  # (B, K)
    # 3. per actor: first and last overlapping frame (pairs are grouped by actor).
    starts = np.flatnonzero(np.r_[True, n_idx[1:] != n_idx[:-1]])
    cols = n_idx[starts]
    f = np.minimum.reduceat(np.where(hit, t_idx, H), starts, axis=1)
    l = np.maximum.reduceat(np.where(hit, t_idx, -1), starts, axis=1)
    first[:, cols] = np.where(f < H, f, -1)
    last[:, cols] = l
    return first, last


def obb_overlap(pose: np.ndarray, half_l: float, half_w: float, boxes: np.ndarray) -> np.ndarray:
    """Separating-axis test of ego boxes at ``pose (B, K, 3)`` against ``boxes (K, 5)`` → ``(B, K)``.

    The 2-D OBB form of :func:`~rogctl.core.geometry.boxes_overlap`'s test: on each of the four box axes
    the centre distance is compared with the sum of both boxes' projected half-extents (|cos|, |sin| of
    the relative yaw) — the same separating axes as projecting corners, without building corners, about
    ten times cheaper on the thousands of close pairs of an Alg. 2 batch. Touching counts as overlap.
    ``tests/test_rollout.py`` pins it to ``boxes_overlap`` and to shapely."""
    dx = boxes[:, 0] - pose[..., 0]
    dy = boxes[:, 1] - pose[..., 1]
    ca, sa = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    cb, sb = np.cos(boxes[:, 4]), np.sin(boxes[:, 4])
    bl, bw = 0.5 * boxes[:, 2], 0.5 * boxes[:, 3]
    c = np.abs(ca * cb + sa * sb)  # |cos(Δyaw)|
    s = np.abs(sa * cb - ca * sb)  # |sin(Δyaw)|
    apart = np.abs(dx * ca + dy * sa) > half_l + bl * c + bw * s  # ego heading axis
    apart |= np.abs(dy * ca - dx * sa) > half_w + bl * s + bw * c  # ego lateral axis
    apart |= np.abs(dx * cb + dy * sb) > bl + half_l * c + half_w * s  # actor heading axis
    apart |= np.abs(dy * cb - dx * sb) > bw + half_l * s + half_w * c  # actor lateral axis
    return ~apart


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
