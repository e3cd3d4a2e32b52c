"""Bicycle models of the ego vehicle and of the background actors (DESIGN §4).

Every function takes arrays with any leading batch shape ``(...)`` and returns new arrays; nothing is
mutated. The simulated ego, the expert's rollouts and the student's execution all step the ego through
:func:`ego_step` — or, in a rollout's compiled frame loop, through its two halves :func:`speed_step` and
:func:`pose_step` — so a rollout of the sim's own controls reproduces the sim. Those two are compiled
with numba and are the only implementation of the ego model: :func:`ego_step`, :func:`ego_speed_step`
and :func:`ego_pose_step` call them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numba import njit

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


@njit(cache=True, error_model="numpy")
def select(cond, if_true, if_false):
    """``if_true`` where ``cond`` else ``if_false``, in plain arithmetic (exact for finite values), so that it
    compiles for scalars and for arrays alike — see :func:`ego_speed_step`."""
    return cond * if_true + (1 - cond) * if_false


@njit(cache=True, error_model="numpy")
def clamp(x, low: float, high: float):
    """``x`` clipped to [low, high], in plain arithmetic like :func:`select` (scalars and arrays alike)."""
    below, above = x < low, x > high
    return below * low + above * high + (1 - below - above) * x


@njit(cache=True, error_model="numpy")
def speed_step(speed, throttle, brake, dt, brake_threshold, brake_accel, throttle_accel, drag):
    """:func:`ego_speed_step` on the parameters' values (compiled, for the rollout's frame loop)."""
    accel = select(brake > brake_threshold, brake_accel, throttle_accel * throttle - drag * speed)
    v_raw = speed + accel * dt
    stops = v_raw < 0.0  # within the step: it ends the motion early (and accel < 0 then)
    moving_dt = select(stops, speed / select(accel < -1e-9, -accel, 1e-9), dt)
    v_next = select(stops, 0.0, v_raw)
    return v_next, 0.5 * (speed + v_next) * moving_dt


@njit(cache=True, error_model="numpy")
def pose_step(xy, yaw, distance_m, steer, front_wb, rear_wb, steer_gain):
    """:func:`ego_pose_step` on the parameters' values (compiled, for the rollout's frame loop)."""
    beta = np.arctan(rear_wb / (front_wb + rear_wb) * np.tan(steer_gain * steer))
    return xy + distance_m * np.exp(1j * (yaw + beta)), yaw + distance_m / rear_wb * np.sin(beta)


def ego_speed_step(speed, throttle, brake, dt: float = DT_S, params: EgoParams = EGO_PARAMS):
    """The longitudinal half of :func:`ego_step`: ``speed (...)`` [m/s] → ``(next speed, distance [m])``.

    ``throttle`` ∈ [0, 1] (already clipped); the brake engages above ``params.brake_threshold``. Speed
    never becomes negative. The distance is the trapezoidal mean speed of the step times the time
    actually spent moving: with v·dt integration a full stop overshoots v²/2a by v·dt/2, which is 25 %
    at 1 m/s; the trapezoid keeps braking distances exact to a fraction of a centimetre.

    One compiled function (:func:`speed_step`) for Python floats, arrays of any shape and the rollout's
    frame loop, so the sim's ego and every rollout step alike.
    """
    p = params
    return speed_step(speed, throttle, brake, dt, p.brake_threshold, p.brake_accel, p.throttle_accel, p.drag)


def ego_pose_step(xy, yaw, distance_m, steer, params: EgoParams = EGO_PARAMS):
    """The lateral half of :func:`ego_step`: the kinematic bicycle moves ``distance_m`` at slip angle β.

    Args: ``xy (...)`` positions as complex numbers x + iy [m]; ``yaw (...)`` [rad]; ``distance_m (...)``
    from :func:`ego_speed_step`; ``steer (...)`` ∈ [-1, 1] (already clipped).
    Returns ``(xy, yaw)`` after the step (:func:`pose_step`, compiled like :func:`ego_speed_step`).
    """
    return pose_step(xy, yaw, distance_m, steer, params.front_wb, params.rear_wb, params.steer_gain)


def ego_step(
    state: np.ndarray, controls: np.ndarray, dt: float = DT_S, params: EgoParams = EGO_PARAMS
) -> np.ndarray:
    """Advance the ego bicycle model by one frame: :func:`ego_speed_step`, then :func:`ego_pose_step`.

    Args:
        state: ``(..., 4)`` x [m], y [m], yaw [rad], speed [m/s] (see :class:`State`).
        controls: ``(..., 3)`` throttle, brake, steer (see :class:`Control`); throttle and steer are
            clipped to [0, 1] and [-1, 1].
        dt: step [s].
    Returns:
        ``(..., 4)`` the next state. Speed never becomes negative.
    """
    state = np.asarray(state, dtype=np.float64)
    controls = np.asarray(controls, dtype=np.float64)
    assert state.shape[-1] == 4 and controls.shape[-1] == 3, (state.shape, controls.shape)
    throttle, steer = clamp(controls[..., Control.THROTTLE], 0.0, 1.0), clamp(controls[..., Control.STEER], -1.0, 1.0)
    speed, distance = ego_speed_step(state[..., State.SPEED], throttle, controls[..., Control.BRAKE], dt, params)
    xy, yaw = ego_pose_step(state[..., State.X] + 1j * state[..., State.Y], state[..., State.YAW], distance, steer, params)
    # Columns written in place: np.moveaxis/np.stack would cost more than the model for the sim's one ego.
    out = np.empty(np.broadcast_shapes(state.shape[:-1], controls.shape[:-1]) + (4,))
    out[..., State.X], out[..., State.Y], out[..., State.YAW], out[..., State.SPEED] = xy.real, xy.imag, yaw, speed
    return out


def actor_bicycle_step(x: float, y: float, yaw: float, speed: float, accel: float, steering: float, length: float, dt: float = DT_S):
    """One frame of highway-env's vehicle model (``Vehicle.step``) for one actor, in Python floats:
    ``(x, y, yaw, speed)`` [m, m, rad, m/s] after ``dt`` [s] at ``accel`` [m/s²] and front wheel angle
    ``steering`` [rad], wheelbase half the ``length`` [m]; the speed is not clamped (the caller stops a
    braking vehicle at zero). The world steps its background vehicles one by one with this (cheaper
    than numpy on four numbers); :func:`actor_steps` is the same model over N actors and K frames, in
    the same order of operations (tests pin the two together, and both to highway-env)."""
    beta = math.atan(0.5 * math.tan(steering))
    direction = yaw + beta
    return (x + speed * math.cos(direction) * dt, y + speed * math.sin(direction) * dt,
            yaw + speed * math.sin(beta) / (0.5 * length) * dt, speed + accel * dt)


def actor_steps(
    state: np.ndarray,
    accel: np.ndarray,
    steering: np.ndarray,
    length: np.ndarray,
    steps: int,
    dt: float = DT_S,
) -> np.ndarray:
    """Advance background actors ``steps`` frames with highway-env's own vehicle model (``Vehicle.step``)
    at a constant (acceleration, steering), vectorized over actors and frames.

    Args:
        state: ``(N, 4)`` x, y, yaw, speed of each actor.
        accel: ``(N,)`` longitudinal acceleration [m/s²].
        steering: ``(N,)`` front wheel angle [rad].
        length: ``(N,)`` vehicle length [m] (the model's wheelbase is half of it).
        steps: K frames.
    Returns:
        ``(N, K, 4)``: the state after 1 … K frames. Speed is clamped at zero: a braking actor stops
        instead of reversing, which is what our world's actors do too (see ``core/sim/actors.py``).

    Frame k adds ``v_k·(cos, sin)(yaw_k + β)·dt`` to the position and ``v_k·sin β/(L/2)·dt`` to the yaw,
    and ``a·dt`` to the speed; with (a, β) constant the speeds and the yaw increments are known for all
    frames at once, so every frame comes out of running sums (``cumsum`` adds in frame order, so this is
    the frame-by-frame recursion to the last bit; the speed floor commutes with the sums because a
    negative acceleration keeps a stopped actor at zero).
    """
    state = np.asarray(state, dtype=np.float64)
    N, K = len(state), int(steps)
    accel = np.broadcast_to(np.asarray(accel, dtype=np.float64), (N,))
    beta = np.arctan(0.5 * np.tan(np.broadcast_to(np.asarray(steering, dtype=np.float64), (N,))))
    sin_beta, half_length = np.sin(beta), 0.5 * np.broadcast_to(np.asarray(length, dtype=np.float64), (N,))
    increments = np.empty((N, K + 1))
    increments[:, 0] = state[:, State.SPEED]
    increments[:, 1:] = (accel * dt)[:, None]
    speed = np.maximum(0.0, np.cumsum(increments, axis=1))  # (N, K + 1): speed at the start of frame k
    increments[:, 0] = state[:, State.YAW]
    increments[:, 1:] = speed[:, :-1] * sin_beta[:, None] / half_length[:, None] * dt  # highway-env's order of operations
    yaw = np.cumsum(increments, axis=1)  # (N, K + 1): yaw at the start of frame k
    direction = yaw[:, :-1] + beta[:, None]
    out = np.empty((N, K, 4))
    for column, trig in ((State.X, np.cos), (State.Y, np.sin)):
        increments[:, 0] = state[:, column]
        increments[:, 1:] = speed[:, :-1] * trig(direction) * dt
        out[..., column] = np.cumsum(increments, axis=1)[:, 1:]
    out[..., State.YAW] = yaw[:, 1:]
    out[..., State.SPEED] = speed[:, 1:]
    return out


def actor_step(
    state: np.ndarray,
    accel: np.ndarray,
    steering: np.ndarray,
    length: np.ndarray,
    dt: float = DT_S,
) -> np.ndarray:
    """One frame of :func:`actor_steps`: ``state (..., 4)`` → ``(..., 4)`` (accel, steering, length
    broadcast against ``state[..., 0]``)."""
    state = np.asarray(state, dtype=np.float64)
    shape = state.shape
    flat = state.reshape(-1, 4)
    n = len(flat)
    args = [np.broadcast_to(np.asarray(x, dtype=np.float64), shape[:-1]).reshape(n) for x in (accel, steering, length)]
    return actor_steps(flat, *args, 1, dt)[:, 0].reshape(shape)
