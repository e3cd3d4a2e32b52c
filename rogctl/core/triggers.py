"""The three takeover triggers of the paper's Tab. 7: infraction, solvability-aware and restart.

Each trigger is a small state machine fed one frame at a time; ``update`` returns the outcome that
fires this frame, or None. They know nothing of worlds or drivers, so they are tested on synthetic
frame sequences.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

INFRACTION_TRIGGER_TYPES = ("collision_vehicle", "collision_static", "collision_pedestrian", "red_light", "outside_lanes")


@dataclass(frozen=True)
class TriggerConfig:
    """Thresholds and windows of the paper's Tab. 7 and Sec. 3.2 (frames at 20 Hz)."""

    imminent_rttc_s: float = 1.0  # Replan Success / Failure: R-TTC below this
    repeated_rttc_s: float = 1.5  # Repeated Replan Success: R-TTC strictly between imminent and this
    repeat_window: int = 4  # ... replanning succeeded in `repeat_needed` of the last `repeat_window` frames
    repeat_needed: int = 2
    restart_frames: int = 200  # ego slower than restart_speed for all of the previous 200 frames
    restart_speed: float = 0.1  # [m/s]
    restart_target: float = 0.4  # mean and current expert target speed above this [m/s]
    pre_window: int = 40  # infraction: student frames kept before the takeover (2 s)
    post_window: int = 40  # infraction and solvability: expert frames after the takeover
    restart_post_window: int = 80


class InfractionTrigger:
    """Fires on a collision, red-light or outside-lanes infraction (the standard CARLA infractions)."""

    def __init__(self, config: TriggerConfig = TriggerConfig(), types: tuple[str, ...] = INFRACTION_TRIGGER_TYPES):
        self.config = config
        self.types = tuple(types)

    def update(self, event_types: list[str]) -> str | None:
        """``event_types``: infractions that started this frame. Returns the first triggering one."""
        for t in event_types:
            if t in self.types:
                return t
        return None


class SolvabilityTrigger:
    """Solvability-aware takeover: only when PDM-Collision requests an emergency stop *and* nominal
    braking still collides in rollout (finite R-TTC)."""

    REPLAN_SUCCESS = "replan_success"
    REPEATED_REPLAN_SUCCESS = "repeated_replan_success"
    REPLAN_FAILURE = "replan_failure"

    def __init__(self, config: TriggerConfig = TriggerConfig()):
        self.config = config
        self._success = deque(maxlen=config.repeat_window)

    def reset(self) -> None:
        self._success.clear()

    def update(self, emergency_stop: bool, rttc_s: float, replan_success: bool | None) -> str | None:
        """One frame of the expert's report: emergency stop requested, R-TTC of nominal braking
        (inf when it does not collide), whether replanning found a collision-free candidate — None
        when Alg. 2 did not replan (no collision-relevant actor o, e.g. a stop for a red light: Alg. 2
        returns ∅ there, so replanning neither succeeded nor failed and nothing triggers)."""
        c = self.config
        needs_replan = bool(emergency_stop) and np.isfinite(rttc_s) and replan_success is not None
        success = needs_replan and bool(replan_success)
        self._success.append(success)
        if not needs_replan:
            return None
        if rttc_s < c.imminent_rttc_s:
            return self.REPLAN_SUCCESS if success else self.REPLAN_FAILURE
        if c.imminent_rttc_s < rttc_s < c.repeated_rttc_s and success and sum(self._success) >= c.repeat_needed:  # strict: Tab. 7
            return self.REPEATED_REPLAN_SUCCESS
        return None


class RestartTrigger:
    """A persistent discrepancy: the ego has stood (< 0.1 m/s) for all of the previous 200 frames while
    the expert wanted to go (mean and current expert target speed > 0.4 m/s)."""

    RESTART = "restart"

    def __init__(self, config: TriggerConfig = TriggerConfig()):
        self.config = config
        self._speed = deque(maxlen=config.restart_frames)
        self._target = deque(maxlen=config.restart_frames)

    def reset(self) -> None:
        self._speed.clear()
        self._target.clear()

    def update(self, ego_speed: float, expert_target_speed: float) -> str | None:
        """Feed the *current* frame; the decision looks at the previous 200 frames plus the current
        expert target, then the current frame joins the history."""
        c = self.config
        fired = (
            len(self._speed) == c.restart_frames
            and max(self._speed) < c.restart_speed
            and float(np.mean(self._target)) > c.restart_target
            and expert_target_speed > c.restart_target
        )
        self._speed.append(float(ego_speed))
        self._target.append(float(expert_target_speed))
        if fired:
            self.reset()  # a new restart needs another 200 frames of standing
            return self.RESTART
        return None
