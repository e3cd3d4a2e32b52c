"""The one driver interface: experts and the student both ``reset`` on a world and ``act`` every frame.

``rogctl evaluate --driver pdm_lite|rog|MODEL.pt`` and the DAgger episode loop only ever talk to a
:class:`Driver`; what is behind it (a privileged rule-based expert or the learned student) does not
matter to them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
    from rogctl.core.sim.world import World


@dataclass
class DriverOutput:
    """One frame's decision.

    controls: ``(3,)`` throttle, brake, steer for the world.
    geo: ``(10, 2)`` geometric plan, path points at 2 … 20 m, ego frame [m].
    temp: ``(10, 2)`` temporal plan, positions at 0.25 … 2.5 s, ego frame [m].
    target_speed: the speed the plan asks for [m/s].
    info: driver-specific per-frame report (the experts: ``emergency_stop``, ``rttc``, ``replan_success``,
    ``offset_m``, ``replan_speed``, ``actor_id``, ``actor_visible``; see ``core/expert``).
    """

    controls: np.ndarray
    geo: np.ndarray
    temp: np.ndarray
    target_speed: float
    info: dict = field(default_factory=dict)


class Driver(Protocol):
    name: str

    def reset(self, world: "World") -> None:
        """Prepare for a new route (clear controller windows and any memory)."""

    def act(self, world: "World") -> DriverOutput:
        """Decide this frame's controls from the world's current state (does not step the world)."""
