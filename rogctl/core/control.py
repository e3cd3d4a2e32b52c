"""Lateral and longitudinal controllers (DESIGN §5), shared by the simulated ego and every rollout.

PID state is explicit: a :class:`PIDState` holds one error window per batch row, is passed in and a
new one is returned. One controller object therefore drives the sim's single ego (batch 1) and a batch
of B rollout candidates with the same code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rogctl.core.geometry import arc_length, interpolate_path, project_on_path
from rogctl.core.kinematics import State


@dataclass(frozen=True)
class PIDState:
    """Error windows of a batch of PID controllers: ``window (B, W)`` newest last, ``count (B,)`` filled."""

    window: np.ndarray
    count: np.ndarray

    @classmethod
    def zeros(cls, batch: int, size: int) -> "PIDState":
        return cls(np.zeros((batch, size)), np.zeros(batch, dtype=np.int64))

    def take(self, rows: np.ndarray) -> "PIDState":
        """Rows ``rows`` of the batch (e.g. ``np.zeros(B, int)`` replicates row 0 for B candidates)."""
        return PIDState(self.window[rows].copy(), self.count[rows].copy())


def pid_step(error: np.ndarray, state: PIDState, kp: float, ki: float, kd: float):
    """One step of the windowed PID of PDM-Lite/SimLingo: integral = window mean, derivative = last
    difference, both zero until two errors are in the window. Returns ``(output (B,), new_state)``."""
    size = state.window.shape[1]
    window = np.concatenate([state.window[:, 1:], error[:, None]], axis=1)
    count = np.minimum(state.count + 1, size)
    filled = np.arange(size)[None, :] >= size - count[:, None]
    integral = (window * filled).sum(1) / np.maximum(count, 1)
    derivative = window[:, -1] - window[:, -2]
    active = count >= 2
    out = kp * error + np.where(active, ki * integral + kd * derivative, 0.0)
    return out, PIDState(window, count)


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


class LateralController:
    """Steer towards the path point a speed-dependent look-ahead ahead of the ego's projection."""

    def __init__(self, params: LateralParams = LateralParams()):
        self.params = params

    def initial_state(self, batch: int) -> PIDState:
        return PIDState.zeros(batch, self.params.window)

    def lookahead_m(self, speed_mps: np.ndarray) -> np.ndarray:
        p = self.params
        points = np.clip(p.speed_scale * speed_mps * 3.6 + p.speed_offset, p.min_points, p.max_points)
        return np.floor(points) * p.spacing_m

    def __call__(self, ego: np.ndarray, path: np.ndarray, state: PIDState, cum: np.ndarray | None = None):
        """Args: ego ``(B, 4)`` state; path ``(B, P, 2)`` world polylines; state; optional ``cum (B, P)``.
        Returns ``(steer (B,) ∈ [-1, 1], new_state)``."""
        cum = arc_length(path) if cum is None else cum
        s, _, _ = project_on_path(path, ego[:, :2], cum)
        target = interpolate_path(path, (s + self.lookahead_m(ego[:, State.SPEED]))[:, None], cum)[:, 0]
        d = target - ego[:, :2]
        yaw = ego[:, State.YAW]
        angle = np.arctan2(-d[:, 0] * np.sin(yaw) + d[:, 1] * np.cos(yaw), d[:, 0] * np.cos(yaw) + d[:, 1] * np.sin(yaw))
        error = np.degrees(angle) / 90.0
        p = self.params
        steer, state = pid_step(error, state, p.kp, p.ki, p.kd)
        return np.clip(steer, -1.0, 1.0), state


class LongitudinalController:
    """Throttle/brake from a desired speed: brake when it is ~0 or the ego is ρ× too fast, else PID."""

    def __init__(self, params: LongitudinalParams = LongitudinalParams()):
        self.params = params

    def initial_state(self, batch: int) -> PIDState:
        return PIDState.zeros(batch, self.params.window)

    def __call__(self, speed: np.ndarray, desired: np.ndarray, state: PIDState, brake_below: float):
        """Args: speed, desired ``(B,)`` [m/s]; ``brake_below`` [m/s] (0.4 for plans, 1e-3 for target speeds).
        Returns ``(throttle (B,), brake (B,), new_state)``. The PID steps every frame, braking or not,
        as in SimLingo, so its window stays continuous across brake phases."""
        p = self.params
        brake = (desired < brake_below) | (speed > p.brake_ratio * desired)
        delta = np.clip(desired - speed, 0.0, p.clip_delta)
        throttle, state = pid_step(delta, state, p.kp, p.ki, p.kd)
        throttle = np.where(brake, 0.0, np.clip(throttle, 0.0, p.clip_throttle))
        return throttle, brake.astype(np.float64), state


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
        """Args: ego ``(B, 4)``, path ``(B, P, 2)``, desired_speed ``(B,)`` [m/s]; ``brake_below`` defaults
        to the target-speed threshold (expert plans / Alg. 1). Returns ``(controls (B, 3), new_state)``."""
        brake_below = self.longitudinal.params.target_brake_speed if brake_below is None else brake_below
        steer, lat = self.lateral(ego, path, state.lateral, cum)
        throttle, brake, lon = self.longitudinal(ego[:, State.SPEED], desired_speed, state.longitudinal, brake_below)
        return np.stack([throttle, brake, steer], axis=-1), ControllerState(lat, lon)


def plan_desired_speed(temporal: np.ndarray) -> np.ndarray:
    """SimLingo's desired speed from a temporal plan ``(B, 10, 2)`` at 0.25 s steps: ‖w0 − w2‖ · 2 [m/s]."""
    return np.linalg.norm(temporal[:, 0] - temporal[:, 2], axis=-1) * 2.0
