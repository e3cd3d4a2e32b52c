"""Lateral and longitudinal controllers (DESIGN §5), shared by the simulated ego and every rollout.

PID state is explicit: a :class:`PIDState` holds one error window per batch row, is passed in and a
new one is returned. One controller object therefore drives the sim's single ego (batch 1) and a batch
of B rollout candidates with the same code: :meth:`DrivingController.controls` for the sim, and the
per-frame pieces it is made of for ``rollout.ego_rollout`` — :meth:`LateralController.step` on paths
tabulated once (:class:`~rogctl.core.geometry.PathTable`), with a search hint, and
:meth:`LongitudinalController.__call__`. The longitudinal half (with :func:`pid_step`) is plain
arithmetic, so it runs on arrays and, for a rollout's few distinct speed profiles, on Python floats.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from rogctl.core.geometry import PathTable
from rogctl.core.kinematics import State, clamp


class PIDState(NamedTuple):
    """Error windows of a batch of B PID controllers.

    ``errors``: the window, W arrays ``(B,)`` oldest first (a tuple: shifting an error in copies nothing);
    ``total (B,)``: their sum; ``count``: errors seen (at most W), one number for the batch, whose rows
    step together (a batch comes from :meth:`zeros` or :meth:`take` and only :func:`pid_step` advances
    it). Entries older than ``count`` are zero.
    """

    errors: tuple[np.ndarray, ...]
    total: np.ndarray
    count: int

    @classmethod
    def zeros(cls, batch: int, size: int) -> "PIDState":
        zero = np.zeros(batch)
        return cls((zero,) * size, zero, 0)

    @property
    def window(self) -> np.ndarray:
        """``(B, W)`` the window, newest last."""
        return np.stack(self.errors, axis=1)

    def take(self, rows: np.ndarray) -> "PIDState":
        """Rows ``rows`` of the batch (e.g. ``np.zeros(B, int)`` replicates row 0 for B candidates)."""
        return PIDState(tuple(e[rows] for e in self.errors), self.total[rows], self.count)

    def row(self, i: int) -> "PIDState":
        """Row ``i`` as Python floats (:func:`pid_step` is plain arithmetic and runs on those too)."""
        return PIDState(tuple(float(e[i]) for e in self.errors), float(self.total[i]), self.count)


def pid_step(error: np.ndarray, state: PIDState, kp: float, ki: float, kd: float):
    """One step of the windowed PID of PDM-Lite/SimLingo: integral = window mean, derivative = last
    difference, both zero until two errors are in the window. Returns ``(output (B,), new_state)``.
    Plain arithmetic: ``error`` may be an array ``(B,)`` or, with a :meth:`PIDState.row`, a float."""
    errors = state.errors[1:] + (error,)
    total = state.total + (error - state.errors[0])
    count = min(state.count + 1, len(errors))
    if count < 2:
        return kp * error, PIDState(errors, total, count)
    # kp·e + ki·total/count + kd·(e − last), gathered into five operations instead of seven: the lateral
    # PID runs every rollout frame on a few rows, where each numpy call costs more than its arithmetic.
    out = (kp + kd) * error + ((ki / count) * total - kd * state.errors[-1])
    return out, PIDState(errors, total, count)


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


_RAD_TO_ERROR = 2.0 / np.pi  # heading error in degrees / 90
_MINUS_ONE, _ONE = np.float64(-1.0), np.float64(1.0)  # steer bounds as numpy scalars: no conversion per call


class LateralController:
    """Steer towards the path point a speed-dependent look-ahead ahead of the ego's projection."""

    def __init__(self, params: LateralParams = LateralParams()):
        self.params = params

    def initial_state(self, batch: int) -> PIDState:
        return PIDState.zeros(batch, self.params.window)

    @property
    def max_lookahead_m(self) -> float:
        return self.params.max_points * self.params.spacing_m

    def lookahead_m(self, speed_mps: np.ndarray) -> np.ndarray:
        p = self.params
        points = np.clip(p.speed_scale * speed_mps * 3.6 + p.speed_offset, p.min_points, p.max_points)
        return np.floor(points) * p.spacing_m

    def step(
        self,
        paths: PathTable,
        xy: np.ndarray,
        yaw: np.ndarray,
        ahead_m: np.ndarray,
        state: PIDState,
        hint: np.ndarray | None = None,
        window: np.ndarray | None = None,
    ):
        """One frame for B vehicles, vehicle b on the path of query b of ``paths``.

        Args: ``xy (B,)`` positions as complex numbers x + iy [m]; ``yaw (B,)`` [rad]; ``ahead_m``: the
        look-ahead ``(B,)`` [m] (:meth:`lookahead_m` of the speed) — or ``(B, 2)``, the look-ahead and how far
        each vehicle moves before the next call, and the returned hint is then the segment that far along
        the path (the next search's centre; one arc-length lookup answers both); ``state``. The search
        hint: ``hint (B,)`` segment rows and ``window (W,)`` offsets narrow the closest-point search
        (:meth:`PathTable.project`) — None searches the whole path.
        Returns ``(steer (B,) ∈ [-1, 1], new_state, hint (B,))``.
        """
        s, seg = paths.project(xy, hint, window)
        if ahead_m.ndim == 1:
            target = paths.point_at(s + ahead_m)
        else:
            along = s[:, None] + ahead_m
            rows = paths.rows_at(along)
            target, seg = paths.point_on(along[:, 0], rows[:, 0]), rows[:, 1]
        local = (target - xy) * np.exp(-1j * yaw)  # the look-ahead point in the ego frame
        error = np.arctan2(local.imag, local.real) * _RAD_TO_ERROR
        p = self.params
        steer, state = pid_step(error, state, p.kp, p.ki, p.kd)
        return np.minimum(np.maximum(steer, _MINUS_ONE), _ONE), state, seg

    def __call__(self, ego: np.ndarray, path: np.ndarray | PathTable, state: PIDState, cum: np.ndarray | None = None):
        """Args: ego ``(B, 4)`` state; path ``(B, P, 2)`` world polylines, or a :class:`PathTable` of B
        queries on them (reach ≥ :attr:`max_lookahead_m`); state; optional ``cum (B, P)``.
        Returns ``(steer (B,) ∈ [-1, 1], new_state)``."""
        paths = path if isinstance(path, PathTable) else PathTable(path, cum, reach_m=self.max_lookahead_m)
        xy = ego[:, State.X] + 1j * ego[:, State.Y]
        steer, state, _ = self.step(paths, xy, ego[:, State.YAW], self.lookahead_m(ego[:, State.SPEED]), state)
        return steer, state


class LongitudinalController:
    """Throttle/brake from a desired speed: brake when it is ~0 or the ego is ρ× too fast, else PID."""

    def __init__(self, params: LongitudinalParams = LongitudinalParams()):
        self.params = params

    def initial_state(self, batch: int) -> PIDState:
        return PIDState.zeros(batch, self.params.window)

    @staticmethod
    def brakes_always(desired, brake_below: float):
        """Where the brake rule fires for ``desired (…)`` [m/s] whatever the speed (no throttle, every frame)."""
        return desired < brake_below

    def __call__(self, speed: np.ndarray, desired: np.ndarray, state: PIDState, brake_below: float):
        """Args: speed, desired ``(B,)`` [m/s]; ``brake_below`` [m/s] (0.4 for plans, 1e-3 for target speeds).
        Returns ``(throttle (B,), brake (B,), new_state)``. The PID steps every frame, braking or not,
        as in SimLingo, so its window stays continuous across brake phases.

        Plain arithmetic, like :func:`pid_step` and :func:`~rogctl.core.kinematics.ego_speed_step`: it also
        runs on Python floats (one row of :meth:`PIDState.row`), which is how a rollout steps its few
        distinct speed profiles."""
        p = self.params
        brake = self.brakes_always(desired, brake_below) | (speed > p.brake_ratio * desired)
        delta = clamp(desired - speed, 0.0, p.clip_delta)
        throttle, state = pid_step(delta, state, p.kp, p.ki, p.kd)
        throttle = clamp(throttle, 0.0, p.clip_throttle) * (1 - brake)  # no throttle while braking
        return throttle, brake * 1.0, state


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
