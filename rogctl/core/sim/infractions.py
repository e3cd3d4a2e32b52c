"""Infraction detection with the CARLA leaderboard's rules (DESIGN §3, §9).

Collisions are events, not episode ends; a contact with the same actor within 5 s or 5 m of its
previous collision (the last one counted, as the leaderboard's ``CollisionTest`` measures) counts
once, and contacts below 0.1 m/s ego speed are ignored. Route deviation, agent blocked and
route timeout end the route.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rogctl.core.sim.actors import COLLISION_TYPE, ActorKind


@dataclass(frozen=True)
class InfractionRules:
    """Leaderboard thresholds (CARLA leaderboard 2.0 ``atomic_criteria.py``; DESIGN §3)."""

    collision_dedup_s: float = 5.0  # same actor again within this time counts once [s]
    collision_dedup_m: float = 5.0  # ... or within this distance of the previous collision [m]
    min_collision_speed: float = 0.1  # contacts while the ego is slower are ignored [m/s]
    outside_margin_m: float = 0.5  # tolerance beyond half a lane width [m]
    deviation_m: float = 30.0  # farther from the route ends it [m]
    blocked_speed: float = 0.1  # [m/s]
    blocked_s: float = 60.0  # standing still this long ends the route [s]
    timeout_min_s: float = 30.0  # route time budget: max(this, factor × length / speed limit) [s]
    timeout_factor: float = 3.0


@dataclass(frozen=True)
class InfractionEvent:
    """One infraction: ``frame``, ``type`` (a name of ``metrics.INFRACTION_TYPES``), ``actor_id`` (−1
    if none) and a type-specific ``value`` (distance outside lanes [m], ego speed at contact [m/s], …)."""

    frame: int
    type: str
    actor_id: int = -1
    value: float = float("nan")


class CollisionDeduplicator:
    """The leaderboard's collision de-duplication, per actor: a contact is measured against the actor's
    last *counted* collision, so contact that goes on (a scrape, or repeated bumps) counts again once it
    is 5 s and 5 m past it, as in the leaderboard's ``CollisionTest``."""

    def __init__(self, rules: InfractionRules):
        self.rules = rules
        self._last: dict[int, tuple[float, np.ndarray]] = {}  # actor id → time [s], ego position of its last collision

    def register(self, actor_id: int, time_s: float, position: np.ndarray) -> bool:
        """True when this contact is a new collision event (then it is the one later contacts are measured from)."""
        position = np.asarray(position, dtype=np.float64)
        last = self._last.get(actor_id)
        if last is not None:
            t, p = last
            if time_s - t <= self.rules.collision_dedup_s or np.linalg.norm(position - p) <= self.rules.collision_dedup_m:
                return False
        self._last[actor_id] = (time_s, position.copy())
        return True


def collision_events(frame: int, time_s: float, ego_xy: np.ndarray, ego_speed: float, contact_ids: np.ndarray, contact_kinds: np.ndarray, dedup: CollisionDeduplicator) -> list[InfractionEvent]:
    """Events for this frame's ego contacts ``contact_ids (K,)`` of kinds ``(K,)``."""
    if ego_speed < dedup.rules.min_collision_speed:
        return []
    events = []
    for actor_id, kind in zip(contact_ids.tolist(), contact_kinds.tolist()):
        if dedup.register(actor_id, time_s, ego_xy):
            events.append(InfractionEvent(frame, COLLISION_TYPE[ActorKind(kind)], actor_id, ego_speed))
    return events


def route_time_budget_s(route_length_m: float, mean_speed_limit: float, rules: InfractionRules) -> float:
    return max(rules.timeout_min_s, rules.timeout_factor * route_length_m / max(mean_speed_limit, 1e-3))
