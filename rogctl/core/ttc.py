"""Time to collision: R-TTC from rollouts and nuPlan's constant-velocity TTC (DESIGN §6).

- **R-TTC** (paper Tab. 7) is the time of the first predicted overlap of an ego rollout with the actor
  forecast — for the experts, the rollout of nominal braking. It comes from
  :func:`~rogctl.core.rollout.first_collision`'s frame index.
- **nuPlan TTC** (the TTC histograms of the paper's Fig. 1) projects the ego and every actor ahead of it
  along their headings at constant speed for 0.1 … 3.0 s and reports the first time their boxes overlap
  (nuPlan ``time_to_collision_statistics``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from rogctl.core.kinematics import DT_S, State
from rogctl.core.rollout import INFLATION, actor_reach, ego_half_extents, pair_overlaps
from rogctl.core.sim.actors import ActorArrays


def rttc_from_frame(frame: np.ndarray, dt: float = DT_S) -> np.ndarray:
    """R-TTC [s] from first-collision frame indices ``(B,)`` (−1 = none): rollout frame k is the state
    after k + 1 steps, so the overlap happens at (k + 1)·dt; ∞ where nothing collides."""
    frame = np.asarray(frame)
    return np.where(frame >= 0, (frame + 1.0) * dt, np.inf)


@dataclass(frozen=True)
class NuplanTTCConfig:
    """nuPlan's TTC settings (nuplan-devkit ``time_to_collision_statistics.py``; DESIGN §6)."""

    step_s: float = 0.1  # projection step [s]
    horizon_s: float = 3.0  # projection horizon [s]
    ahead_angle_deg: float = 30.0  # an actor is "ahead" when its bearing is within this of the heading
    junction_angle_deg: float = 150.0  # in a junction, every actor not behind counts
    stopped_speed_mps: float = 5e-3  # a stopped ego has TTC = ∞


NUPLAN_TTC = NuplanTTCConfig()


def nuplan_ttc(
    ego_state: np.ndarray,
    ego_size: tuple[float, float],
    actors: ActorArrays,
    in_junction: bool,
    config: NuplanTTCConfig = NUPLAN_TTC,
) -> float:
    """nuPlan-style TTC [s] of one frame: ∞ if no overlap within the horizon or the ego is stopped.

    Args:
        ego_state: ``(4,)`` x, y, yaw, speed.
        ego_size: (length, width) [m].
        actors: the actors of the frame; those whose bearing from the ego is within 30° of its heading
            (150° in a junction) are projected.
        in_junction: whether the ego is inside a junction.
    """
    ego_state = np.asarray(ego_state, dtype=np.float64).reshape(4)
    v = float(ego_state[State.SPEED])
    if v <= config.stopped_speed_mps or len(actors) == 0:
        return float("inf")
    limit = np.radians(config.junction_angle_deg if in_junction else config.ahead_angle_deg)
    times = np.arange(1, int(round(config.horizon_s / config.step_s)) + 1) * config.step_s  # (T,)
    half_length, half_width, ego_radius = ego_half_extents(v, ego_size[0], ego_size[1], False, INFLATION)  # not inflated
    k = _first_overlap_time(
        ego_state, half_length, half_width, ego_radius, np.ascontiguousarray(actors.boxes), np.ascontiguousarray(actors.speed), float(limit), times,
    )  # fmt: skip
    return float(times[k]) if k >= 0 else float("inf")


@njit(cache=True, error_model="numpy")
def _first_overlap_time(ego_state, half_length, half_width, ego_radius, boxes, speed, limit, times):
    """Index into ``times (T,)`` [s] of the first time the ego box (half-extents [m], bounding-circle
    ``ego_radius`` [m]), moved from ``ego_state (4,)`` at its speed along its heading, overlaps one of
    the actor ``boxes (N, 5)`` that lie ahead (bearing from the ego within ``limit`` [rad] of its
    heading), each moved at its ``speed (N,)`` [m/s] along its own heading; −1 if none.

    Each pair goes through the rollouts' collision check (:func:`~rogctl.core.rollout.pair_overlaps`):
    the bounding circles, then the separating-axis test. The search stops at the first time with an
    overlap; in numpy, selecting the actors and testing all T × N pairs took 7 % of an evaluated
    route's time."""
    x, y, yaw, v = ego_state[0], ego_state[1], ego_state[2], ego_state[3]
    cos_e, sin_e = np.cos(yaw), np.sin(yaw)
    N = boxes.shape[0]
    reach = actor_reach(boxes.reshape(N, 1, 5), ego_radius)[:, 0]
    ahead = np.empty(N, dtype=np.int64)  # the actors ahead, and their velocities [m/s]
    vx, vy = np.empty(N), np.empty(N)
    n_ahead = 0
    for n in range(N):
        bearing = abs((np.arctan2(boxes[n, 1] - y, boxes[n, 0] - x) - yaw + np.pi) % (2.0 * np.pi) - np.pi)  # geometry.wrap_angle
        if bearing < limit:
            ahead[n_ahead] = n
            vx[n_ahead], vy[n_ahead] = speed[n] * np.cos(boxes[n, 4]), speed[n] * np.sin(boxes[n, 4])
            n_ahead += 1
    for k in range(len(times)):
        t = times[k]
        ego_x, ego_y = x + v * t * cos_e, y + v * t * sin_e
        for i in range(n_ahead):
            n = ahead[i]  # the pair check reads the box's size and heading; its centre moves
            dx, dy = boxes[n, 0] + t * vx[i] - ego_x, boxes[n, 1] + t * vy[i] - ego_y
            if pair_overlaps(dx, dy, reach[n], cos_e, sin_e, half_length, half_width, boxes[n]):
                return k
    return -1
