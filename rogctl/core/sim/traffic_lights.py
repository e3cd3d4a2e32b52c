"""Traffic lights: a cyclic signal controller per junction whose red stop lines IDM vehicles obey.

highway-env has no traffic lights. A :class:`TrafficLight` governs one approach lane and its stop line;
a :class:`SignalController` cycles two phase groups (e.g. north–south and east–west) with green, amber
and an all-red clearance. While a light is not green, an invisible :class:`StopLineBarrier` sits on its
stop line, so IDM vehicles queue behind it exactly as behind a stopped vehicle (DESIGN §3).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from rogctl.core.sim.actors import StopLineBarrier


class Signal(IntEnum):
    GREEN = 0
    AMBER = 1
    RED = 2


@dataclass(frozen=True)
class SignalTiming:
    """Phase durations of a two-group junction [s]; ``offset_s`` shifts the cycle start."""

    green_s: float = 10.0
    amber_s: float = 2.0
    all_red_s: float = 1.0
    offset_s: float = 0.0

    @property
    def cycle_s(self) -> float:
        return 2.0 * (self.green_s + self.amber_s + self.all_red_s)


@dataclass
class TrafficLight:
    """One signal head: the lane it governs, the stop line's longitudinal position on that lane [m], its
    phase group (0 or 1) and its world pose (stop-line centre, lane heading)."""

    light_id: int
    lane_index: tuple
    stop_s: float
    group: int
    position: np.ndarray
    heading: float
    state: Signal = Signal.GREEN
    barrier: StopLineBarrier | None = field(default=None, repr=False)


class SignalController:
    """Cycles the lights of one junction: group 0 green first, then group 1."""

    def __init__(self, lights: list[TrafficLight], timing: SignalTiming = SignalTiming()):
        self.lights = lights
        self.timing = timing

    def signal_of(self, group: int, time_s: float) -> Signal:
        t = self.timing
        phase = (time_s + t.offset_s + group * t.cycle_s / 2) % t.cycle_s
        if phase < t.green_s:
            return Signal.GREEN
        if phase < t.green_s + t.amber_s:
            return Signal.AMBER
        return Signal.RED

    def update(self, time_s: float, road) -> None:
        """Set every light's state and place/remove its stop-line barrier on ``road.objects``."""
        for light in self.lights:
            light.state = self.signal_of(light.group, time_s)
            stop = light.state != Signal.GREEN
            if stop and light.barrier is None:
                light.barrier = StopLineBarrier(road, light.position, light.heading)
                road.objects.append(light.barrier)
            elif not stop and light.barrier is not None:
                road.objects.remove(light.barrier)
                light.barrier = None
