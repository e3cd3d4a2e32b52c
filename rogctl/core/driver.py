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


EXPERT_DRIVERS = ("pdm_lite", "rog")


class UnknownDriver(ValueError):
    """A driver name that is neither an expert nor a checkpoint file (one-line message)."""


def make_driver(spec: str, **expert_options) -> Driver:
    """A driver from its name: ``pdm_lite``, ``rog`` or a path to a student checkpoint (``.pt``).

    ``expert_options`` go to the RoG expert (``expansion``, ``fov_alignment``).
    """
    if spec == "pdm_lite":
        from rogctl.core.expert.pdm_lite import PDMLiteExpert

        return PDMLiteExpert()
    if spec == "rog":
        from rogctl.core.expert.rog import RogExpert

        return RogExpert(**expert_options)
    if spec.endswith(".pt"):
        from pathlib import Path

        from rogctl.core.policy.student import StudentDriver

        path = Path(spec)
        if not path.is_file():
            raise UnknownDriver(f"--driver {spec}: no such checkpoint file")
        return StudentDriver(path)
    raise UnknownDriver(f"unknown driver '{spec}'; valid: {', '.join(EXPERT_DRIVERS)} or a checkpoint path ending in .pt")


def driver_name(spec: str) -> str:
    """The name a driver is reported under: the expert name or the checkpoint's file stem."""
    from pathlib import Path

    return Path(spec).stem if spec.endswith(".pt") else spec
