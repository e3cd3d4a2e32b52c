"""Bicycle models of the ego vehicle and of the background actors (DESIGN §4).

Every function takes arrays with any leading batch shape ``(...)`` and returns new arrays; nothing is
mutated. The simulated ego, the expert's rollouts and the student's execution all step the ego through
:func:`ego_step`, so a rollout of the sim's own controls reproduces the sim exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

DT_S = 0.05
"""One simulation frame at 20 Hz [s] (CARLA LB2 / Bench2Drive frame rate)."""


class State(IntEnum):
    """Columns of an ego or actor state array ``(..., 4)``: metres, metres, radians, m/s."""

    X = 0
    Y = 1
    YAW = 2
    SPEED = 3


class Control(IntEnum):
    """Columns of an ego control array ``(..., 3)``: throttle ∈ [0, 1], brake ∈ [0, 1], steer ∈ [-1, 1]."""

    THROTTLE = 0
    BRAKE = 1
    STEER = 2


@dataclass(frozen=True)
class EgoParams:
    """Ego geometry and dynamics.

    ``front_wb``, ``rear_wb``, ``steer_gain`` and ``brake_accel`` are World on Rails' learned ego model
    (dotchen/WorldOnRails, ``ego_model.py``). WoR's learned throttle gain (0.563 m/s²) cannot reach highway
    speeds, so ``throttle_accel`` and ``drag`` are our documented deviation (DESIGN §4). Size is CARLA's
    Lincoln MKZ.
    """

    front_wb: float = -0.0907690  # [m]
    rear_wb: float = 1.4178275  # [m]
    steer_gain: float = 0.3684834  # wheel angle per unit steer [rad]
    brake_accel: float = -4.9523988  # full-brake deceleration [m/s²]
    throttle_accel: float = 3.5  # acceleration at full throttle [m/s²]
    drag: float = 0.05  # speed-proportional drag [1/s]
    brake_threshold: float = 0.5  # brake input above which the brake engages []
    length: float = 4.9  # [m]
    width: float = 2.1  # [m]


EGO_PARAMS = EgoParams()


def ego_step(
    state: np.ndarray, controls: np.ndarray, dt: float = DT_S, params: EgoParams = EGO_PARAMS
) -> np.ndarray:
    """Advance the ego bicycle model by one frame.

    Args:
        state: ``(..., 4)`` x [m], y [m], yaw [rad], speed [m/s] (see :class:`State`).
        controls: ``(..., 3)`` throttle, brake, steer (see :class:`Control`).
        dt: step [s].
    Returns:
        ``(..., 4)`` the next state. Speed never becomes negative.

    Position and yaw integrate the *mean* speed of the step (trapezoidal rule) rather than WoR's
    start-of-step speed: with v·dt integration a full stop overshoots v²/2a by v·dt/2, which is 25 % at
    1 m/s; the trapezoid keeps braking distances exact to a fraction of a centimetre.
    """
    state = np.asarray(state, dtype=np.float64)
    controls = np.asarray(controls, dtype=np.float64)
    assert state.shape[-1] == 4 and controls.shape[-1] == 3, (state.shape, controls.shape)
    x, y, yaw, v = np.moveaxis(state, -1, 0)
    throttle, brake, steer = np.moveaxis(controls, -1, 0)

    wheel = params.steer_gain * np.clip(steer, -1.0, 1.0)
    beta = np.arctan(params.rear_wb / (params.front_wb + params.rear_wb) * np.tan(wheel))
    accel = np.where(
        brake > params.brake_threshold,
        params.brake_accel,
        params.throttle_accel * np.clip(throttle, 0.0, 1.0) - params.drag * v,
    )
    v_next = np.maximum(0.0, v + accel * dt)
    # Time actually spent moving in this step: a stop within the step ends the motion early.
    moving_dt = np.where(v + accel * dt < 0.0, v / np.maximum(-accel, 1e-9), dt)
    v_mean = 0.5 * (v + v_next) * moving_dt / dt
    heading = yaw + beta
    return np.stack(
        [
            x + v_mean * np.cos(heading) * dt,
            y + v_mean * np.sin(heading) * dt,
            yaw + v_mean / params.rear_wb * np.sin(beta) * dt,
            v_next,
        ],
        axis=-1,
    )


def actor_step(
    state: np.ndarray,
    accel: np.ndarray,
    steering: np.ndarray,
    length: np.ndarray,
    dt: float = DT_S,
) -> np.ndarray:
    """Advance background actors with highway-env's own vehicle model (``Vehicle.step``), vectorized.

    Args:
        state: ``(..., 4)`` x, y, yaw, speed of each actor.
        accel: ``(...)`` longitudinal acceleration [m/s²].
        steering: ``(...)`` front wheel angle [rad].
        length: ``(...)`` vehicle length [m] (the model's wheelbase is half of it).
    Returns:
        ``(..., 4)``. Speed is clamped at zero: a braking actor stops instead of reversing, which is
        what our world's actors do too (see ``core/sim/actors.py``).
    """
    state = np.asarray(state, dtype=np.float64)
    x, y, yaw, v = np.moveaxis(state, -1, 0)
    beta = np.arctan(0.5 * np.tan(steering))
    return np.stack(
        [
            x + v * np.cos(yaw + beta) * dt,
            y + v * np.sin(yaw + beta) * dt,
            yaw + v * np.sin(beta) / (0.5 * np.asarray(length)) * dt,
            np.maximum(0.0, v + accel * dt),
        ],
        axis=-1,
    )
