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

from rogctl.core.geometry import Box, boxes_overlap, make_boxes, wrap_angle
from rogctl.core.kinematics import DT_S, State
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
    yaw = float(ego_state[State.YAW])
    rel = actors.xy - ego_state[None, :2]
    bearing = np.abs(wrap_angle(np.arctan2(rel[:, 1], rel[:, 0]) - yaw))
    limit = np.radians(config.junction_angle_deg if in_junction else config.ahead_angle_deg)
    ahead = bearing < limit
    if not ahead.any():
        return float("inf")
    a = actors.select(ahead)
    times = np.arange(1, int(round(config.horizon_s / config.step_s)) + 1) * config.step_s  # (T,)
    heading = np.array([np.cos(yaw), np.sin(yaw)])
    ego_xy = ego_state[:2] + v * times[:, None] * heading  # (T, 2)
    ego_boxes = make_boxes(ego_xy, np.full(len(times), yaw), ego_size[0], ego_size[1])  # (T, 5)
    actor_xy = a.xy[None] + times[:, None, None] * a.velocity[None]  # (T, N, 2)
    actor_boxes = make_boxes(actor_xy, a.yaw[None], a.boxes[None, :, Box.LENGTH], a.boxes[None, :, Box.WIDTH])
    hit = boxes_overlap(ego_boxes[:, None], actor_boxes).any(1)  # (T,)
    return float(times[hit.argmax()]) if hit.any() else float("inf")
