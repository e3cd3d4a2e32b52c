"""Lateral and longitudinal controllers (DESIGN §5), shared by the simulated ego and every rollout.

Each controller is one compiled (numba) function for one vehicle and one frame — :func:`lateral_update`,
:func:`longitudinal_update`, both with :func:`pid_update` — called by the sim's controllers for the
single ego (:meth:`DrivingController.controls`, through batched front ends) and by the rollout's
compiled frame loop (``rollout.ego_rollout``) for every candidate: one implementation, no numpy call
per frame in a rollout. PID state is explicit: a :class:`PIDState` holds one error window per batch
row, is passed in and a new one is returned.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from rogctl.core.geometry import PathTable, closest_on_path, point_along, segment_at
from rogctl.core.kinematics import State


class PIDState(NamedTuple):
    """Error windows of a batch of B PID controllers.

    ``window (B, W)``: the last W errors, newest last (zeros before ``count`` errors were seen);
    ``total (B,)``: their sum; ``count``: errors seen (at most W), one number for the batch, whose rows
    step together (a batch comes from :meth:`zeros` or :meth:`take` and only :func:`pid_step` advances it).
    """

    window: np.ndarray
    total: np.ndarray
    count: int

    @classmethod
    def zeros(cls, batch: int, size: int) -> "PIDState":
        return cls(np.zeros((batch, size)), np.zeros(batch), 0)

    def take(self, rows: np.ndarray) -> "PIDState":
        """Rows ``rows`` of the batch (e.g. ``np.zeros(B, int)`` replicates row 0 for B candidates)."""
        return PIDState(self.window[rows], self.total[rows], self.count)


@njit(cache=True, error_model="numpy")
def pid_update(window: np.ndarray, total: float, count: int, error: float, kp: float, ki: float, kd: float):
    """One step of the windowed PID of PDM-Lite/SimLingo for one controller: integral = window mean,
    derivative = last difference, both zero until two errors are in the window. ``window (W,)`` is
    shifted in place. Returns ``(output, total, count)``. Compiled: the one PID of the sim's controllers
    (:func:`pid_step`) and of the rollout's frame loop."""
    W = len(window)
    last, oldest = window[W - 1], window[0]
    for w in range(W - 1):
        window[w] = window[w + 1]
    window[W - 1] = error
    total = total + (error - oldest)
    count = min(count + 1, W)
    if count < 2:
        return kp * error, total, count
    return (kp + kd) * error + ((ki / count) * total - kd * last), total, count


@njit(cache=True, error_model="numpy")
def _pid_rows(window, total, count, error, kp, ki, kd):
    out, total = np.empty(len(error)), total.copy()
    new_count = min(count + 1, window.shape[1])  # also for an empty batch
    for b in range(len(error)):
        out[b], total[b], new_count = pid_update(window[b], total[b], count, error[b], kp, ki, kd)
    return out, total, new_count


def pid_step(error: np.ndarray, state: PIDState, kp: float, ki: float, kd: float):
    """:func:`pid_update` for a batch: ``error (B,)`` → ``(output (B,), new_state)``."""
    window = state.window.copy()
    out, total, count = _pid_rows(window, state.total, state.count, np.asarray(error, dtype=np.float64), kp, ki, kd)
    return out, PIDState(window, total, count)


@dataclass(frozen=True)
class LateralParams:
    """PDM-Lite's lateral PID (carla_garage ``lateral_controller.py`` / SimLingo config)."""

    kp: float = 3.118357247806046
    kd: float = 1.3782508892109167
    ki: float = 0.6406067986034124
    window: int = 6
    speed_scale: float = 0.9755321901954155  # look-ahead points per km/h
    speed_offset: float = 1.9152884533402488  # look-ahead points
    min_points: int = 24  # 2.4 m at 0.1 m spacing
    max_points: int = 105  # 10.5 m
    spacing_m: float = 0.1  # the route is resampled at 0.1 m in PDM-Lite

    def values(self) -> tuple:
        """The parameters as the compiled :func:`lateral_update` takes them."""
        return (self.kp, self.ki, self.kd, self.speed_scale, self.speed_offset, float(self.min_points), float(self.max_points), self.spacing_m)


@dataclass(frozen=True)
class LongitudinalParams:
    """SimLingo's longitudinal controller: brake rule with ratio ρ and a windowed throttle PID."""

    kp: float = 1.75
    ki: float = 1.0
    kd: float = 2.0
    window: int = 20
    brake_ratio: float = 1.1  # ρ: brake when v > ρ · desired speed
    plan_brake_speed: float = 0.4  # brake below this desired speed from a temporal plan [m/s]
    target_brake_speed: float = 1e-3  # brake below this target speed (expert plans, Alg. 1) [m/s]
    clip_delta: float = 1.0  # max speed error fed to the PID [m/s]
    clip_throttle: float = 1.0

    def values(self) -> tuple:
        """The parameters as the compiled :func:`longitudinal_update` takes them."""
        return (self.kp, self.ki, self.kd, self.brake_ratio, self.clip_delta, self.clip_throttle)


@njit(cache=True, error_model="numpy")
def lookahead(speed_mps, speed_scale: float, speed_offset: float, min_points: float, max_points: float, spacing_m: float):
    """The lateral controller's look-ahead distance [m] at ``speed_mps`` (scalar or array)."""
    return np.floor(np.minimum(np.maximum(speed_scale * speed_mps * 3.6 + speed_offset, min_points), max_points)) * spacing_m


_RAD_TO_ERROR = 2.0 / np.pi  # heading error in degrees / 90


@njit(cache=True, error_model="numpy")
def lateral_update(path, cum, x, y, yaw, speed, move, hint, window, total, count, params):
    """One frame of the lateral controller for one vehicle on ``path (P, 2)`` (arc lengths ``cum (P,)``):
    project the vehicle at (x, y) [m], heading ``yaw`` [rad], on the path (around segment ``hint``;
    < 0: the whole path), take the path point a speed-dependent look-ahead ahead of the projection, and
    feed the heading error to that point (degrees / 90) to the PID (``window`` shifted in place).

    Returns ``(steer ∈ [-1, 1], total, count, next_hint)``: the segment ``move`` [m] further along the path
    from the projection — where the vehicle will be next frame — or, with ``move < 0``, the projection's
    own segment. ``params``: :meth:`LateralParams.values`. Compiled: the one lateral controller of the
    sim's ego (:meth:`LateralController.step`) and of the rollout's frame loop."""
    kp, ki, kd, speed_scale, speed_offset, min_points, max_points, spacing_m = params
    s, seg = closest_on_path(x, y, path, cum, hint)
    s_target = s + lookahead(speed, speed_scale, speed_offset, min_points, max_points, spacing_m)
    tx, ty = point_along(path, cum, s_target, segment_at(cum, s_target, seg))  # both lie ahead of the projection
    next_hint = segment_at(cum, s + move, seg) if move >= 0.0 else seg
    c, sn = np.cos(yaw), np.sin(yaw)
    dx, dy = tx - x, ty - y
    error = np.arctan2(dy * c - dx * sn, dx * c + dy * sn) * _RAD_TO_ERROR  # the target in the ego frame
    out, total, count = pid_update(window, total, count, error, kp, ki, kd)
    return min(max(out, -1.0), 1.0), total, count, next_hint


@njit(cache=True, error_model="numpy")
def _lateral_rows(paths, cum, rows, xy, yaw, speed, hint, window, total, count, params):
    B = len(rows)
    steer, total, seg = np.empty(B), total.copy(), np.empty(B, dtype=np.int64)
    new_count = min(count + 1, window.shape[1])  # also for an empty batch
    for b in range(B):
        g = rows[b]
        steer[b], total[b], new_count, seg[b] = lateral_update(
            paths[g], cum[g], xy[b, 0], xy[b, 1], yaw[b], speed[b], -1.0, hint[b], window[b], total[b], count, params
        )
    return steer, total, new_count, seg


class LateralController:
    """Steer towards the path point a speed-dependent look-ahead ahead of the ego's projection."""

    def __init__(self, params: LateralParams = LateralParams()):
        self.params = params
        self.values = params.values()

    def initial_state(self, batch: int) -> PIDState:
        return PIDState.zeros(batch, self.params.window)

    def step(self, paths: PathTable, xy: np.ndarray, yaw: np.ndarray, speed: np.ndarray, state: PIDState, hint: np.ndarray | None = None):
        """:func:`lateral_update` for B vehicles, vehicle b on the path of query b of ``paths``.

        Args: ``xy (B, 2)`` positions [m]; ``yaw (B,)`` [rad]; ``speed (B,)`` [m/s]; ``state``; ``hint (B,)``
        segments to search around (None: the whole path). Returns ``(steer (B,) ∈ [-1, 1], new_state,
        segment (B,))``: the closest segments, a hint for the next call."""
        B = len(paths.rows)
        hint = np.full(B, -1, dtype=np.int64) if hint is None else np.asarray(hint, dtype=np.int64)
        window = state.window.copy()
        steer, total, count, seg = _lateral_rows(
            paths.paths, paths.cum, paths.rows, np.ascontiguousarray(xy, dtype=np.float64),
            np.asarray(yaw, dtype=np.float64), np.asarray(speed, dtype=np.float64), hint, window, state.total, state.count, self.values,
        )
        return steer, PIDState(window, total, count), seg

    def __call__(self, ego: np.ndarray, path: np.ndarray | PathTable, state: PIDState, cum: np.ndarray | None = None):
        """Args: ego ``(B, 4)`` state; path ``(B, P, 2)`` world polylines, or a :class:`PathTable` of B
        queries on them; state; optional ``cum (B, P)``. Returns ``(steer (B,) ∈ [-1, 1], new_state)``."""
        paths = path if isinstance(path, PathTable) else PathTable(path, cum)
        steer, state, _ = self.step(paths, ego[:, [State.X, State.Y]], ego[:, State.YAW], ego[:, State.SPEED], state)
        return steer, state


@njit(cache=True, error_model="numpy")
def longitudinal_inputs(speed, desired, brake_below, params):
    """What the longitudinal controller makes of the desired speed [m/s] at ``speed`` [m/s]:
    ``(brake, error)`` — brake when the desired speed is below ``brake_below`` or the vehicle is ρ× too
    fast; the PID's error, the speed error clipped to [0, clip_delta]. All that the desired speed does
    in :func:`longitudinal_update`: two vehicles in the same state whose inputs agree take the same step
    (which the rollout's candidates that share a path use, ``rollout._rollout_rows``)."""
    kp, ki, kd, brake_ratio, clip_delta, clip_throttle = params
    return desired < brake_below or speed > brake_ratio * desired, min(max(desired - speed, 0.0), clip_delta)


@njit(cache=True, error_model="numpy")
def longitudinal_update(speed, desired, brake_below, window, total, count, params):
    """One frame of the longitudinal controller for one vehicle: brake, or throttle from the PID of the
    speed error, as :func:`longitudinal_inputs` says. The PID steps every frame, braking or not, as in
    SimLingo, so its window stays continuous across brake phases. Returns ``(throttle, brake, total,
    count)``; ``params``: :meth:`LongitudinalParams.values`. Compiled, like :func:`lateral_update`."""
    kp, ki, kd, brake_ratio, clip_delta, clip_throttle = params
    brake, error = longitudinal_inputs(speed, desired, brake_below, params)
    out, total, count = pid_update(window, total, count, error, kp, ki, kd)
    throttle = 0.0 if brake else min(max(out, 0.0), clip_throttle)  # no throttle while braking
    return throttle, 1.0 if brake else 0.0, total, count


@njit(cache=True, error_model="numpy")
def _longitudinal_rows(speed, desired, brake_below, window, total, count, params):
    B = len(speed)
    throttle, brake, total = np.empty(B), np.empty(B), total.copy()
    new_count = min(count + 1, window.shape[1])  # also for an empty batch
    for b in range(B):
        throttle[b], brake[b], total[b], new_count = longitudinal_update(speed[b], desired[b], brake_below, window[b], total[b], count, params)
    return throttle, brake, total, new_count


class LongitudinalController:
    """Throttle/brake from a desired speed: brake when it is ~0 or the ego is ρ× too fast, else PID."""

    def __init__(self, params: LongitudinalParams = LongitudinalParams()):
        self.params = params
        self.values = params.values()

    def initial_state(self, batch: int) -> PIDState:
        return PIDState.zeros(batch, self.params.window)

    def __call__(self, speed: np.ndarray, desired: np.ndarray, state: PIDState, brake_below: float):
        """:func:`longitudinal_update` for B vehicles: speed, desired ``(B,)`` [m/s]; ``brake_below`` [m/s]
        (0.4 for plans, 1e-3 for target speeds). Returns ``(throttle (B,), brake (B,), new_state)``."""
        window = state.window.copy()
        throttle, brake, total, count = _longitudinal_rows(
            np.asarray(speed, dtype=np.float64), np.asarray(desired, dtype=np.float64), float(brake_below), window, state.total, state.count, self.values
        )
        return throttle, brake, PIDState(window, total, count)


@dataclass(frozen=True)
class ControllerState:
    """PID windows of both controllers for a batch of vehicles."""

    lateral: PIDState
    longitudinal: PIDState

    def take(self, rows: np.ndarray) -> "ControllerState":
        return ControllerState(self.lateral.take(rows), self.longitudinal.take(rows))


class DrivingController:
    """Both controllers together: (path, desired speed) → (throttle, brake, steer)."""

    def __init__(self, lateral: LateralParams = LateralParams(), longitudinal: LongitudinalParams = LongitudinalParams()):
        self.lateral = LateralController(lateral)
        self.longitudinal = LongitudinalController(longitudinal)

    def initial_state(self, batch: int = 1) -> ControllerState:
        return ControllerState(self.lateral.initial_state(batch), self.longitudinal.initial_state(batch))

    def controls(
        self,
        ego: np.ndarray,
        path: np.ndarray,
        desired_speed: np.ndarray,
        state: ControllerState,
        brake_below: float | None = None,
        cum: np.ndarray | None = None,
    ):
        """Args: ego ``(B, 4)``, path ``(B, P, 2)`` (or a :class:`PathTable` of them), desired_speed ``(B,)``
        [m/s]; ``brake_below`` defaults to the target-speed threshold (expert plans / Alg. 1).
        Returns ``(controls (B, 3), new_state)``."""
        brake_below = self.longitudinal.params.target_brake_speed if brake_below is None else brake_below
        steer, lat = self.lateral(ego, path, state.lateral, cum)
        throttle, brake, lon = self.longitudinal(ego[:, State.SPEED], desired_speed, state.longitudinal, brake_below)
        return np.stack([throttle, brake, steer], axis=-1), ControllerState(lat, lon)


def plan_desired_speed(temporal: np.ndarray) -> np.ndarray:
    """SimLingo's desired speed from a temporal plan ``(B, 10, 2)`` at 0.25 s steps: ‖w0 − w2‖ · 2 [m/s]."""
    return np.linalg.norm(temporal[:, 0] - temporal[:, 2], axis=-1) * 2.0
