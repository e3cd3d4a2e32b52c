"""The scenario catalogue (DESIGN §3): nine seeded builders of road, traffic, behaviours and route.

``build_scenario(type, seed, variant)`` returns a ready :class:`~rogctl.core.sim.world.World`. Every
random choice is drawn from ``np.random.default_rng(seed)`` (and highway-env's own ``np_random``,
seeded from it), so the same (type, variant, seed) is the same scene. Variants other than ``base``
are the OOD generalization shifts (``VARIANTS``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from rogctl.core.sim import networks
from rogctl.core.sim.actors import HELD_CLEARANCE_M, Behaviour, CrossingObject, HeldVehicle, NpcVehicle, StaticObject
from rogctl.core.sim.road import FastRoad
from rogctl.core.sim.route import RouteLeg, build_route
from rogctl.core.sim.traffic_lights import Signal, SignalController, SignalTiming, TrafficLight
from rogctl.core.sim.world import SceneMeta, World, WorldConfig


@dataclass(frozen=True)
class Variant:
    """Scenario shifts (Fail2Drive's role, DESIGN §3). ``density`` scales traffic; ``lane_width`` [m];
    ``obstacle``: 'car' | 'box' | 'wall' (a wall across all lanes: fully blocked) | 'large';
    ``obstacle_side``: 1 = usual, −1 = the unusual side; ``crossing_size``/``crossing_speed`` for
    crossing objects; ``ood_class`` groups variants (behaviour, visual-lateral, visual-longitudinal,
    robustness)."""

    name: str = "base"
    density: float = 1.0
    aggressive: bool = False
    lane_width: float = 4.0
    obstacle: str = "car"
    obstacle_side: int = 1
    crossing_size: tuple[float, float] = (0.8, 0.8)
    crossing_speed: tuple[float, float] = (1.0, 2.0)
    ood_class: str = "base"


#: The shifted variants and their Fail2Drive classes, after the paper's per-scenario table (Tab. 11):
#: a wall across all lanes is its "Wall" / "Fully Blocked" (Behavior: the task changes, stop instead
#: of bypassing); an obstacle on the unusual side its "Right" / "Opposite Construction" (Robustness); a
#: construction box instead of a car its "Construction Permutations" / "Custom Obstacles" (Visual-lat).
VARIANTS: dict[str, Variant] = {
    v.name: v
    for v in [
        Variant(),
        Variant("aggressive", aggressive=True, ood_class="behaviour"),
        Variant("dense", density=1.6, ood_class="robustness"),
        Variant("narrow", lane_width=3.3, ood_class="visual-lateral"),
        Variant("unusual_side", obstacle_side=-1, ood_class="robustness"),
        Variant("large_object", obstacle="large", crossing_size=(2.0, 1.2), crossing_speed=(2.0, 3.0), ood_class="visual-longitudinal"),
        Variant("blocked", obstacle="wall", ood_class="behaviour"),
        Variant("box", obstacle="box", ood_class="visual-lateral"),
    ]
}


#: The braking a spawned vehicle is assumed to manage to keep its distance [m/s²] (highway-env's IDM
#: brakes comfortably at 5, at most at 6).
SPAWN_DECEL_MPS2 = 4.0
#: The closest two vehicles of one traffic stream are spawned, centre to centre [m]: 1 m over IDM's
#: standstill distance (highway-env's d0 = 5 m + a 5 m car, centre to centre). Closer, IDM brakes every
#: car of the stream to a stop and a standing car starts only once the one ahead has left, so the jam
#: dissolves from its head, a car every ~1.5 s: the dense variant's slow merge traffic (11–16 m / 1.6)
#: stood still for over a minute from its second second.
MIN_STREAM_SPACING_M = NpcVehicle.DISTANCE_WANTED + 1.0


class SceneBuilder:
    """Collects the pieces of a scene on a :class:`FastRoad` and builds the :class:`World`."""

    def __init__(self, network, junction_lanes: set, seed: int, variant: Variant, npc_collisions: bool = True, connected_lanes: bool = False):
        self.network = network
        self.junction_lanes = junction_lanes
        self.rng = np.random.default_rng(seed)
        self.variant = variant
        self.seed = seed
        self.road = FastRoad(network, np.random.RandomState(int(self.rng.integers(2**31))), npc_collisions=npc_collisions, connected_lanes=connected_lanes)
        self.signals: list[SignalController] = []
        self.held: list[HeldVehicle] = []  # scripted vehicles that enter later (hold)
        self._next_id = 1

    def _id(self) -> int:
        self._next_id += 1
        return self._next_id - 1

    def vehicle(self, lane_index, s: float, speed: float, target_speed: float | None = None, destination: str | None = None, behaviour: Behaviour | None = None, lane_change: bool = True, length: float = 5.0) -> NpcVehicle:
        lane = self.network.get_lane(lane_index)
        behaviour = replace(behaviour or Behaviour())  # its own copy: a Behaviour also keeps the vehicle's script state
        behaviour.aggressive |= self.variant.aggressive
        v = NpcVehicle(self.road, lane.position(s, 0.0), lane.heading_at(s), speed, actor_id=self._id(), behaviour=behaviour, length=length, target_speed=target_speed if target_speed is not None else speed, enable_lane_change=lane_change)
        v.target_lane_index = lane_index
        v.lane_index, v.lane = lane_index, lane
        if destination is not None:
            v.plan_route_to(destination)
        self.road.vehicles.append(v)
        return v

    def traffic(self, lane_index, s_from: float, s_to: float, spacing: tuple[float, float], speed: tuple[float, float], **kwargs) -> list[NpcVehicle]:
        """A stream of vehicles along a lane with random gaps (scaled down by the variant's density, to
        no less than :data:`MIN_STREAM_SPACING_M`).

        A slot too close to a vehicle already on the road (another stream's, across a lane seam or on
        the same lane) is left empty (:meth:`_room_for`): two streams drawn independently would
        otherwise spawn cars into each other, and highway-env leaves such pairs crashed for good."""
        out, s = [], s_from + self.rng.uniform(0.0, spacing[1])
        lane = self.network.get_lane(lane_index)
        while s < s_to:
            v = float(self.rng.uniform(*speed))  # drawn either way: the scene's other draws stay the same
            if self._room_for(lane.position(s, 0.0), lane.heading_at(s), v):
                out.append(self.vehicle(lane_index, s, v, **kwargs))
            s += max(float(self.rng.uniform(*spacing)) / self.variant.density, MIN_STREAM_SPACING_M)
        return out

    def _room_for(self, xy: np.ndarray, heading: float, speed: float, length: float = 5.0, gap_m: float = 1.0, decel: float = SPAWN_DECEL_MPS2) -> bool:
        """Whether a vehicle at ``xy`` heading ``heading`` at ``speed`` keeps ``gap_m`` plus the distance
        that closes their speed difference at ``decel`` [m/s²] from every vehicle in its way (less than
        half a lane sideways): bumper to bumper, as IDM needs to brake in time."""
        for other in self.road.vehicles:
            d = other.position - xy
            if abs(-np.sin(heading) * d[0] + np.cos(heading) * d[1]) > 2.0:  # beside it, on another lane
                continue
            need = (length + other.LENGTH) / 2 + gap_m + (speed - other.speed) ** 2 / (2 * decel)
            if np.hypot(*d) < need:
                return False
        return True

    def _slow_for_lights(self, decel: float = SPAWN_DECEL_MPS2, margin_m: float = 1.0) -> None:
        """Vehicles that start before a stop line whose light is not green at t = 0 start no faster than
        they can stop ``margin_m`` short of it at ``decel`` [m/s²] — and, walking back from the line, no
        faster than they can brake to the (slowed) car ahead of them within their gap: the light's
        barrier is there from the first frame, and a car drawn 8 m before it at 11 m/s cannot stop
        (highway-env's IDM brakes at most 6 m/s²) — it ran the red in the first second, across the
        ego's green; and a follower left at its speed behind a slowed car ran into it."""
        for controller in self.signals:
            for light in controller.lights:
                if controller.signal_of(light.group, 0.0) == Signal.GREEN:
                    continue
                lane = self.network.get_lane(light.lane_index)
                queue = [(lane.local_coordinates(v.position)[0], v) for v in self.road.vehicles if v.lane_index == light.lane_index]
                queue = sorted((q for q in queue if q[0] + q[1].LENGTH / 2 <= light.stop_s), key=lambda q: -q[0])  # nearest the line first
                room_end, v_end = light.stop_s, 0.0  # where the one ahead stands (its rear) and its speed
                for s, v in queue:
                    room = room_end - (s + v.LENGTH / 2) - margin_m
                    v.speed = min(v.speed, float(np.sqrt(v_end**2 + 2.0 * decel * max(room, 0.0))))
                    room_end, v_end = s - v.LENGTH / 2, v.speed

    def static(self, lane_index, s: float, lateral: float = 0.0, length: float = 4.5, width: float = 2.0, label: str = "obstacle", heading_offset: float = 0.0, parked_vehicle: bool = False) -> StaticObject:
        lane = self.network.get_lane(lane_index)
        obj = StaticObject(self.road, lane.position(s, lateral), lane.heading_at(s) + heading_offset, length, width, actor_id=self._id(), label=label, parked_vehicle=parked_vehicle)
        self.road.objects.append(obj)
        return obj

    def crossing(self, position, heading: float, walk_speed: float, trigger_m: float, cross_m: float, size=(0.8, 0.8)) -> CrossingObject:
        obj = CrossingObject(self.road, position, heading, walk_speed, trigger_m, cross_m, size, actor_id=self._id())
        self.road.objects.append(obj)
        return obj

    def hold(self, vehicle: NpcVehicle, release_at_m: float, ahead_m: float, speed_offset: float = 0.0, target_offset: float = 0.0, clear_ahead_m: float = HELD_CLEARANCE_M) -> HeldVehicle:
        """Take ``vehicle`` off the road until the ego's route progress reaches ``release_at_m``
        (:class:`HeldVehicle`)."""
        self.road.vehicles.remove(vehicle)
        held = HeldVehicle(vehicle, release_at_m, ahead_m, speed_offset, target_offset, clear_ahead_m)
        self.held.append(held)
        return held

    def build(self, legs: list[RouteLeg], ego_speed: float, meta: SceneMeta, config: WorldConfig = WorldConfig()) -> World:
        self._slow_for_lights()
        route = build_route(self.network, legs, self.junction_lanes)
        ego_state = np.array([route.points[0, 0], route.points[0, 1], route.heading[0], ego_speed])
        return World(self.road, route, ego_state, meta, self.signals, self.junction_lanes, config, seed=int(self.rng.integers(2**31)), held=self.held)


# ------------------------------------------------------------------------------------------ scenarios
# Each builder: (rng-carrying SceneBuilder factory inputs) -> World. Distances in metres, speeds in m/s.

HIGHWAY_LIMIT = 25.0
URBAN_LIMIT = 12.0


def _highway(seed: int, variant: Variant, n_lanes: int = 4, length: float = 900.0):
    net, junction = networks.straight_road(n_lanes, length, variant.lane_width, HIGHWAY_LIMIT)
    return SceneBuilder(net, junction, seed, variant)


def highway_dense(seed: int, variant: Variant, meta: SceneMeta, config: WorldConfig = WorldConfig()) -> World:
    """Dense IDM/MOBIL traffic on a 4-lane highway; the route changes one lane."""
    b = _highway(seed, variant)
    start, ego_lane = 150.0, int(b.rng.integers(1, 3))
    target = ego_lane + (1 if b.rng.random() < 0.5 else -1)
    for lane in range(4):  # traffic where the ego can meet it: from 60 m behind to the route's end
        b.traffic(("a", "b", lane), start - 60.0, start + 420.0, spacing=(24.0, 42.0), speed=(17.0, 23.0))
    _clear_spawn(b, start, ego_lane)
    lc = start + float(b.rng.uniform(60.0, 100.0))
    legs = [RouteLeg(("a", "b", ego_lane), start, lc), RouteLeg(("a", "b", target), lc + 40.0, start + 320.0)]
    return b.build(legs, 18.0, meta, config)


def hard_brake(seed: int, variant: Variant, meta: SceneMeta, config: WorldConfig = WorldConfig()) -> World:
    """The lead vehicle brakes at 6–8 m/s² at a random time."""
    b = _highway(seed, variant, n_lanes=3)
    start = 100.0
    gap = float(b.rng.uniform(18.0, 28.0))
    b.vehicle(("a", "b", 1), start + gap, 17.0, target_speed=17.0, lane_change=False, behaviour=Behaviour(brake_at_s=float(b.rng.uniform(3.0, 7.0)), brake_decel=float(b.rng.uniform(6.0, 8.0))))
    for lane in (0, 2):
        b.traffic(("a", "b", lane), 20.0, 600.0, spacing=(30.0, 50.0), speed=(15.0, 20.0))
    return b.build([RouteLeg(("a", "b", 1), start, start + 280.0)], 17.0, meta, config)


def cut_in(seed: int, variant: Variant, meta: SceneMeta, config: WorldConfig = WorldConfig()) -> World:
    """An aggressive vehicle in the adjacent lane cuts in close ahead of the ego."""
    b = _highway(seed, variant, n_lanes=3)
    start = 100.0
    side = 0 if b.rng.random() < 0.5 else 2
    lo = float(b.rng.uniform(2.0, 6.0))
    b.vehicle(("a", "b", side), start - 8.0, 22.0, target_speed=20.0, lane_change=False, behaviour=Behaviour(cut_in_lane=("a", "b", 1), cut_in_gap_m=(lo, lo + 4.0), aggressive=True))
    b.vehicle(("a", "b", 1), start + 60.0, 17.0, target_speed=17.0, lane_change=False)
    b.traffic(("a", "b", 2 - side), 20.0, 600.0, spacing=(30.0, 50.0), speed=(15.0, 19.0))
    return b.build([RouteLeg(("a", "b", 1), start, start + 280.0)], 18.0, meta, config)


def merge_slow_traffic(seed: int, variant: Variant, meta: SceneMeta, config: WorldConfig = WorldConfig()) -> World:
    """The ego merges from an on-ramp into slow, dense traffic."""
    net, junction = networks.merge_road(600.0, variant.lane_width, 12.0)
    b = SceneBuilder(net, junction, seed, variant)
    b.traffic(("a", "b", 1), 60.0, 230.0, spacing=(11.0, 16.0), speed=(5.0, 7.0), target_speed=6.0, lane_change=False)
    b.traffic(("b", "c", 1), 0.0, 80.0, spacing=(11.0, 16.0), speed=(5.0, 7.0), target_speed=6.0, lane_change=False)
    b.traffic(("c", "d", 1), 0.0, 300.0, spacing=(11.0, 16.0), speed=(5.0, 7.0), target_speed=6.0, lane_change=False)
    b.traffic(("a", "b", 0), 0.0, 230.0, spacing=(25.0, 40.0), speed=(9.0, 12.0), lane_change=False)
    ramp = net.get_lane(("k", "b", 0))
    lc = float(b.rng.uniform(10.0, 30.0))
    legs = [RouteLeg(("j", "k", 0), 100.0, 150.0), RouteLeg(("k", "b", 0), 0.0, ramp.length), RouteLeg(("b", "c", 2), 0.0, lc), RouteLeg(("b", "c", 1), lc + 25.0, 80.0), RouteLeg(("c", "d", 1), 0.0, 50.0)]
    return b.build(legs, 10.0, meta, config)


TURNS = {"right": -1, "straight": 2, "left": 1}


def _junction_route(net, corner: int, turn: str, approach_m: float, exit_m: float):
    out = (corner + TURNS[turn]) % 4
    entry = net.get_lane((f"o{corner}", f"ir{corner}", 0))
    inner = net.get_lane((f"ir{corner}", f"il{out}", 0))
    return [
        RouteLeg((f"o{corner}", f"ir{corner}", 0), entry.length - approach_m, entry.length),
        RouteLeg((f"ir{corner}", f"il{out}", 0), 0.0, inner.length),
        RouteLeg((f"il{out}", f"o{out}", 0), 0.0, exit_m),
    ]


def junction_turn(seed: int, variant: Variant, meta: SceneMeta, config: WorldConfig = WorldConfig()) -> World:
    """Unsignalized junction: the ego turns or crosses while crossing/oncoming traffic has priority."""
    net, junction = networks.intersection(lane_width=variant.lane_width, speed_limit=URBAN_LIMIT)
    b = SceneBuilder(net, junction, seed, variant)
    turn = ("left", "straight", "right")[int(b.rng.integers(3))]
    # One conflicting stream per manoeuvre, so background vehicles never conflict with each other.
    stream = {"left": (2, 0), "straight": (1, 3), "right": (1, 3)}[turn]  # (approach, destination)
    entry = net.get_lane((f"o{stream[0]}", f"ir{stream[0]}", 0))
    b.traffic((f"o{stream[0]}", f"ir{stream[0]}", 0), 0.0, entry.length - 8.0, spacing=(18.0, 30.0), speed=(9.0, 11.0), target_speed=11.0, destination=f"o{stream[1]}", lane_change=False)
    return b.build(_junction_route(net, 0, turn, 45.0, 60.0), 8.0, meta, config)


def signalized_junction(seed: int, variant: Variant, meta: SceneMeta, config: WorldConfig = WorldConfig()) -> World:
    """Junction with traffic lights and cross traffic; running the red is an infraction."""
    net, junction = networks.intersection(lane_width=variant.lane_width, speed_limit=URBAN_LIMIT)
    b = SceneBuilder(net, junction, seed, variant)
    lights = []
    for corner in range(4):
        lane = net.get_lane((f"o{corner}", f"ir{corner}", 0))
        lights.append(TrafficLight(light_id=100 + corner, lane_index=(f"o{corner}", f"ir{corner}", 0), stop_s=lane.length, group=corner % 2, position=lane.position(lane.length, 0.0), heading=lane.heading_at(lane.length)))
    # Start anywhere in the cycle so the ego meets green, amber or red.
    timing = SignalTiming(green_s=8.0, amber_s=2.0, all_red_s=1.0, offset_s=float(b.rng.uniform(0.0, 22.0)))
    b.signals.append(SignalController(lights, timing))
    for corner, dest in ((1, 3), (3, 1)):
        entry = net.get_lane((f"o{corner}", f"ir{corner}", 0))
        b.traffic((f"o{corner}", f"ir{corner}", 0), 0.0, entry.length - 8.0, spacing=(16.0, 28.0), speed=(8.0, 11.0), target_speed=11.0, destination=f"o{dest}", lane_change=False)
    entry = net.get_lane(("o2", "ir2", 0))
    b.traffic(("o2", "ir2", 0), 0.0, entry.length - 8.0, spacing=(25.0, 40.0), speed=(8.0, 11.0), target_speed=11.0, destination="o0", lane_change=False)
    return b.build(_junction_route(net, 0, "straight", 70.0, 60.0), 10.0, meta, config)


def obstacle_in_lane(seed: int, variant: Variant, meta: SceneMeta, config: WorldConfig = WorldConfig()) -> World:
    """A parked vehicle or construction box blocks the ego lane; the route bypasses it via the next
    lane, which carries traffic."""
    net, junction = networks.straight_road(2, 700.0, variant.lane_width, URBAN_LIMIT + 3.0)
    b = SceneBuilder(net, junction, seed, variant)
    start = 80.0
    ego_lane, other = (1, 0) if variant.obstacle_side > 0 else (0, 1)
    s_obs = start + float(b.rng.uniform(70.0, 100.0))
    if variant.obstacle == "wall":
        for lane in (0, 1):
            b.static(("a", "b", lane), s_obs, 0.0, 0.6, variant.lane_width, label="wall")
    else:
        length, width, label = {"car": (4.6, 2.0, "parked_car"), "box": (1.2, 1.2, "construction"), "large": (9.0, 2.6, "truck")}[variant.obstacle]
        lateral = 0.3 * (1 if ego_lane == 1 else -1)
        b.static(("a", "b", ego_lane), s_obs, lateral, length, width, label=label, parked_vehicle=variant.obstacle != "box")
    b.traffic(("a", "b", other), 0.0, 600.0, spacing=(40.0, 70.0), speed=(10.0, 13.0), target_speed=12.0, lane_change=False)
    b.traffic(("a", "b", ego_lane), s_obs + 30.0, 600.0, spacing=(40.0, 60.0), speed=(10.0, 13.0), lane_change=False)
    legs = [RouteLeg(("a", "b", ego_lane), start, s_obs - 30.0), RouteLeg(("a", "b", other), s_obs - 12.0, s_obs + 12.0), RouteLeg(("a", "b", ego_lane), s_obs + 30.0, start + 260.0)]
    if variant.obstacle == "wall":
        # Fully blocked: the route ends just past the wall, so it cannot be completed without hitting
        # it. Stopping in front of it is the task: the route then ends (time budget or agent blocked)
        # with the RC of the stop and no penalty, while driving on costs the static-collision factor.
        # (A route that ended before the wall was completed, unpenalised, by a driver that never braked.)
        legs = [RouteLeg(("a", "b", ego_lane), start, s_obs + 5.0)]
    return b.build(legs, 10.0, meta, config)


CROSSING_START_M = 1.5  # a crossing object starts this far beside the road's edge [m]


def crossing_trigger_m(near_trigger_m: float, walk_m: float, lane_width: float) -> float:
    """How close the ego comes before a crossing object starts: ``near_trigger_m`` for an object that
    walks to the ego's lane from the curb beside it (half a lane), farther in proportion to a longer
    ``walk_m`` [m] to the ego's lane centre — from the far side the object needs about twice as long, and
    with the near side's trigger it arrived after the ego."""
    return near_trigger_m * walk_m / (0.5 * lane_width + CROSSING_START_M)


def crossing_object(seed: int, variant: Variant, meta: SceneMeta, config: WorldConfig = WorldConfig()) -> World:
    """A small slow pedestrian-like object crosses the road in front of the ego."""
    net, junction = networks.straight_road(2, 600.0, variant.lane_width, URBAN_LIMIT)
    b = SceneBuilder(net, junction, seed, variant)
    start = 60.0
    s_cross = start + float(b.rng.uniform(60.0, 110.0))
    from_left = b.rng.random() < 0.5
    lane = net.get_lane(("a", "b", 0))
    y0 = -lane.width_at(0) / 2 - CROSSING_START_M if from_left else 2 * variant.lane_width - lane.width_at(0) / 2 + CROSSING_START_M
    heading = np.pi / 2 if from_left else -np.pi / 2
    speed = float(b.rng.uniform(*variant.crossing_speed))
    to_ego_lane = abs(y0 - net.get_lane(("a", "b", 1)).position(s_cross, 0.0)[1])
    trigger = crossing_trigger_m(float(b.rng.uniform(25.0, 35.0)), to_ego_lane, variant.lane_width)
    b.crossing([s_cross, y0], heading, speed, trigger_m=trigger, cross_m=2 * variant.lane_width + 3.0, size=variant.crossing_size)
    b.traffic(("a", "b", 0), s_cross + 40.0, 500.0, spacing=(40.0, 60.0), speed=(9.0, 11.0), lane_change=False)
    return b.build([RouteLeg(("a", "b", 1), start, start + 220.0)], 10.0, meta, config)


def roundabout(seed: int, variant: Variant, meta: SceneMeta, config: WorldConfig = WorldConfig()) -> World:
    """Roundabout entry and exit with circulating traffic."""
    net, junction = networks.roundabout()
    # Entering and circulating vehicles meet on the ring's seams: let background pairs pass through
    # each other rather than pile up (the ego's own contacts are always detected).
    b = SceneBuilder(net, junction, seed, variant, npc_collisions=False, connected_lanes=True)
    ring = ["se", "ex", "ee", "nx", "ne", "wx", "we", "sx", "se"]
    exits = {"ex": "exr", "nx": "nxr", "wx": "wxr", "sx": "sxr"}
    for i in range(8):
        lane = (ring[i], ring[i + 1], 0)
        if b.rng.random() < 0.55 * variant.density:
            dest = list(exits.values())[int(b.rng.integers(4))]
            b.vehicle(lane, float(b.rng.uniform(0, net.get_lane(lane).length)), float(b.rng.uniform(6.0, 8.0)), target_speed=8.0, destination=dest, lane_change=False)
    for entry in ("eer", "ner", "wer"):
        if b.rng.random() < 0.7 * variant.density:
            lane = (entry, entry[0] + "es", 0)
            b.vehicle(lane, float(b.rng.uniform(40.0, 110.0)), 8.0, target_speed=8.0, destination=list(exits.values())[int(b.rng.integers(4))], lane_change=False)
    exit_node = ("ex", "nx", "wx")[int(b.rng.integers(3))]
    legs = [RouteLeg(("ser", "ses", 0), 60.0, net.get_lane(("ser", "ses", 0)).length), RouteLeg(("ses", "se", 0), 0.0, net.get_lane(("ses", "se", 0)).length)]
    k = 0
    while ring[k] != exit_node:
        legs.append(RouteLeg((ring[k], ring[k + 1], 0), 0.0, net.get_lane((ring[k], ring[k + 1], 0)).length))
        k += 1
    x_lane = (exit_node, exit_node + "s", 0)
    legs += [RouteLeg(x_lane, 0.0, net.get_lane(x_lane).length), RouteLeg((exit_node + "s", exits[exit_node], 0), 0.0, 40.0)]
    return b.build(legs, 8.0, meta, config)


LONG_EVENTS = ("hard_brake", "cut_in", "obstacle_in_lane", "crossing_object", "signal", "slow_traffic")
#: A long route's hard-brake and cut-in vehicles enter when the ego is this far before their slot [m]
#: (:class:`~rogctl.core.sim.actors.HeldVehicle`).
LONG_EVENT_LEAD_M = 60.0
#: A long route's cut-in vehicle enters with its lane clear this far ahead [m] (the stretch in which it
#: overtakes the ego), and cuts in within LONG_CUT_IN_WITHIN_S after it enters [s], or not at all.
LONG_CUT_IN_ROOM_M, LONG_CUT_IN_WITHIN_S = 40.0, 20.0
#: A long route's slow traffic drives at 6–8 m/s until this far past the event [m], then at
#: SLOW_RESUME_MPS (the background stream's mid speed).
SLOW_STRETCH_M, SLOW_RESUME_MPS = 250.0, 15.0


def long_route(seed: int, variant: Variant, meta: SceneMeta, events: int = 6, spacing_m: float = 420.0, config: WorldConfig = WorldConfig()) -> World:
    """A long route (Longest6's role, DESIGN §3): one 3-lane road chaining ``events`` situations of
    different types, drawn from :data:`LONG_EVENTS` without immediate repeats, every ``spacing_m``."""
    length = 200.0 + events * spacing_m + 300.0
    net, junction = networks.straight_road(3, length, variant.lane_width, 20.0)
    b = SceneBuilder(net, junction, seed, variant)
    start, ego_lane = 60.0, 1
    legs = []
    s_leg = start
    kinds: list[str] = []
    for k in range(events):
        options = [e for e in LONG_EVENTS if not kinds or e != kinds[-1]]
        kinds.append(options[int(b.rng.integers(len(options)))])
    for k, kind in enumerate(kinds):
        at = start + 200.0 + k * spacing_m
        if kind == "hard_brake":
            # as the id scenario: a leader 18–28 m ahead at the ego's speed brakes hard a few seconds later
            gap, brake_after = float(b.rng.uniform(18.0, 28.0)), float(b.rng.uniform(2.0, 4.0))
            leader = b.vehicle(("a", "b", ego_lane), at, 14.0, lane_change=False, behaviour=Behaviour(brake_at_s=brake_after, brake_decel=float(b.rng.uniform(6.0, 8.0)), brake_hold_s=3.0, lane_change_after=True))
            b.hold(leader, at - start - LONG_EVENT_LEAD_M, ahead_m=gap)
        elif kind == "cut_in":
            side = 0 if b.rng.random() < 0.5 else 2
            lo = float(b.rng.uniform(2.0, 6.0))
            # as the id scenario: from 8 m behind in the next lane, 4 m/s faster, it overtakes and cuts in.
            # Unlike there, the ego may drive the limit here, so the cutter keeps 4 m/s above the ego's
            # speed, its lane clear ahead; and it cuts in within LONG_CUT_IN_WITHIN_S or not at all (held
            # up by a car in its lane, one rode beside the ego for 33 s and cut in as the next event's
            # leader braked — into that leader; both stood for good and blocked the route)
            cutter = b.vehicle(("a", "b", side), at, 13.0, lane_change=False,
                               behaviour=Behaviour(cut_in_lane=("a", "b", ego_lane), cut_in_gap_m=(lo, lo + 4.0), aggressive=True,
                                                   cut_in_within_s=LONG_CUT_IN_WITHIN_S, cut_in_sync_mps=4.0, lane_change_after=True))  # fmt: skip
            b.hold(cutter, at - start - LONG_EVENT_LEAD_M, ahead_m=-8.0, speed_offset=4.0, clear_ahead_m=LONG_CUT_IN_ROOM_M)
        elif kind == "obstacle_in_lane":
            b.static(("a", "b", ego_lane), at, 0.0, 4.6, 2.0, label="parked_car", parked_vehicle=True)
            legs += [RouteLeg(("a", "b", ego_lane), s_leg, at - 35.0), RouteLeg(("a", "b", 0), at - 15.0, at + 12.0)]
            s_leg = at + 32.0
        elif kind == "crossing_object":
            y0 = -variant.lane_width / 2 - CROSSING_START_M
            speed = float(b.rng.uniform(*variant.crossing_speed))
            trigger = crossing_trigger_m(float(b.rng.uniform(28.0, 38.0)), 1.5 * variant.lane_width + CROSSING_START_M, variant.lane_width)  # across lane 0 to lane 1
            b.crossing([at, y0], np.pi / 2, speed, trigger_m=trigger, cross_m=3 * variant.lane_width + 3.0, size=variant.crossing_size)
        elif kind == "signal":
            lights = [TrafficLight(200 + 10 * k + i, ("a", "b", i), at, 0, net.get_lane(("a", "b", i)).position(at, 0.0), 0.0) for i in range(3)]
            b.signals.append(SignalController(lights, SignalTiming(green_s=10.0, amber_s=2.0, all_red_s=8.0, offset_s=float(b.rng.uniform(0.0, 30.0)))))
        elif kind == "slow_traffic":
            # a slow stretch: past at + SLOW_STRETCH_M its traffic speeds up again — the ego keeps to the
            # flow speed, so a stream that stayed slow held it at 6 m/s to the route's end (a timeout)
            resume = Behaviour(resume_at_m=at + SLOW_STRETCH_M, resume_speed=SLOW_RESUME_MPS, lane_change_after=True)
            for lane in (0, 2):
                b.traffic(("a", "b", lane), at - 60.0, at + 120.0, spacing=(14.0, 22.0), speed=(6.0, 8.0), target_speed=7.0, lane_change=False, behaviour=resume)
            b.vehicle(("a", "b", ego_lane), at + 40.0, 8.0, target_speed=8.0, lane_change=False, behaviour=resume)
    legs.append(RouteLeg(("a", "b", ego_lane), s_leg, start + 200.0 + events * spacing_m + 100.0))
    b.traffic(("a", "b", 2), 0.0, length - 100.0, spacing=(60.0, 120.0), speed=(13.0, 18.0), lane_change=False)
    return b.build(legs, 12.0, meta, config)


def _clear_spawn(b: SceneBuilder, s: float, lane: int, margin: float = 12.0) -> None:
    """Remove background vehicles spawned on top of (or right in front of) the ego's start."""
    for v in list(b.road.vehicles):
        if v.lane_index == ("a", "b", lane) and -margin <= v.position[0] - s <= margin + 6.0:
            b.road.vehicles.remove(v)


@dataclass(frozen=True)
class ScenarioType:
    name: str
    ability: str
    build: Callable[..., World]  # (seed, variant, meta, config=WorldConfig()) -> World
    description: str


SCENARIO_TYPES: dict[str, ScenarioType] = {
    t.name: t
    for t in [
        ScenarioType("highway_dense", "Merging", highway_dense, "multi-lane highway, dense IDM/MOBIL traffic, one lane change"),
        ScenarioType("hard_brake", "Emergency Brake", hard_brake, "the lead vehicle brakes at 6-8 m/s² at a random time"),
        ScenarioType("cut_in", "Emergency Brake", cut_in, "an aggressive vehicle cuts in close ahead"),
        ScenarioType("merge_slow_traffic", "Merging", merge_slow_traffic, "on-ramp merge into slow dense traffic"),
        ScenarioType("junction_turn", "Merging / Emergency Brake", junction_turn, "unsignalized junction, priority traffic"),
        ScenarioType("signalized_junction", "Traffic Sign", signalized_junction, "traffic lights and cross traffic"),
        ScenarioType("obstacle_in_lane", "Overtaking", obstacle_in_lane, "parked vehicle or box in the ego lane, bypass via next lane"),
        ScenarioType("crossing_object", "Emergency Brake", crossing_object, "a small slow pedestrian-like object crosses"),
        ScenarioType("roundabout", "Merging", roundabout, "roundabout entry and exit with circulating traffic"),
    ]
}


class UnknownName(ValueError):
    """A user asked for a scenario, variant or benchmark that does not exist (one-line message)."""


COMPOSITE_TYPES: dict[str, ScenarioType] = {
    "long_route": ScenarioType("long_route", "Long", long_route, "long route chaining several event types (the long benchmark)"),
}


def build_scenario(scenario: str, seed: int, variant: str = "base", route_id: str = "", config: WorldConfig = WorldConfig(), **kwargs) -> World:
    """Build one scene (one of ``SCENARIO_TYPES`` or ``COMPOSITE_TYPES``; ``kwargs`` go to the builder,
    e.g. ``events`` for ``long_route``). Raises :class:`UnknownName` naming the valid choices."""
    types = {**SCENARIO_TYPES, **COMPOSITE_TYPES}
    if scenario not in types:
        raise UnknownName(f"unknown scenario '{scenario}'; valid: {', '.join(types)}")
    if variant not in VARIANTS:
        raise UnknownName(f"unknown variant '{variant}'; valid: {', '.join(VARIANTS)}")
    t = types[scenario]
    meta = SceneMeta(scenario, variant, int(seed), t.ability, route_id or f"{scenario}-{variant}-{seed}")
    return t.build(int(seed), VARIANTS[variant], meta, config=config, **kwargs)

