"""The highway-env world (DESIGN §3): scenarios, collisions as events, red lights, outside lanes, seeds."""

import numpy as np
import pytest

from rogctl.core.sim.actors import ActorKind, StaticObject
from rogctl.core.sim.fov import in_fov
from rogctl.core.sim.infractions import CollisionDeduplicator, InfractionRules
from rogctl.core.sim.networks import roundabout, straight_road
from rogctl.core.sim.route import RouteLeg
from rogctl.core.sim.scenarios import SCENARIO_TYPES, VARIANTS, SceneBuilder, Variant, build_scenario, obstacle_in_lane
from rogctl.core.sim.traffic_lights import SignalController, SignalTiming, TrafficLight
from rogctl.core.sim.world import SceneMeta

CRUISE = np.array([0.25, 0.0, 0.0])


def _straight_scene(seed=0, lanes=2, length=400.0):
    net, junction = straight_road(lanes, length, 4.0, 20.0)
    return SceneBuilder(net, junction, seed, VARIANTS["base"])


@pytest.mark.parametrize("scenario", list(SCENARIO_TYPES))
@pytest.mark.parametrize("seed", [0, 7])
def test_every_scenario_builds_and_runs_200_frames(scenario, seed):
    world = build_scenario(scenario, seed)
    assert world.route.length_m > 50.0
    for _ in range(200):
        if world.done:
            break
        world.step(CRUISE)
    assert world.frame > 0 and 0.0 <= world.rc_pct <= 100.0


@pytest.mark.parametrize("scenario", [*SCENARIO_TYPES, "long_route"])
def test_a_world_config_reaches_the_scene_it_builds(scenario):
    """build_scenario(config=...) builds the world with it: the ego model, the infraction rules (the
    route's time budget) — not a config swapped in after the ego and the budget were made."""
    from dataclasses import replace

    from rogctl.core.kinematics import EGO_PARAMS
    from rogctl.core.sim.world import WorldConfig

    default = build_scenario(scenario, 3)
    rules = replace(default.config.rules, timeout_factor=2.0 * default.config.rules.timeout_factor)
    config = WorldConfig(ego=replace(EGO_PARAMS, throttle_accel=1.0), rules=rules)
    world = build_scenario(scenario, 3, config=config)
    assert world.config == config and world.ego.params.throttle_accel == 1.0
    assert world.time_budget_s > default.time_budget_s


def test_same_seed_same_scene():
    runs = []
    for _ in range(2):
        world = build_scenario("highway_dense", 3)
        for _ in range(60):
            world.step(CRUISE)
        runs.append(world.actors())
    np.testing.assert_array_equal(runs[0].boxes, runs[1].boxes)
    np.testing.assert_array_equal(runs[0].ids, runs[1].ids)
    assert not np.array_equal(build_scenario("highway_dense", 4).actors().boxes[:3], runs[0].boxes[:3])


def test_crash_into_stopped_vehicle_is_one_collision_event():
    b = _straight_scene()
    stopped = b.vehicle(("a", "b", 0), 90.0, 0.0, target_speed=0.0, lane_change=False)
    world = b.build([RouteLeg(("a", "b", 0), 50.0, 350.0)], 10.0, SceneMeta("test", "base", 0, "-"))
    for _ in range(80):  # drive through it: collisions do not end the route
        world.step(np.array([0.6, 0.0, 0.0]))
    events = [e for e in world.events if e.type.startswith("collision")]
    assert [e.type for e in events] == ["collision_vehicle"]
    assert events[0].actor_id == stopped.actor_id
    assert not world.done


def test_the_shifted_variants_cover_fail2drives_four_classes_as_the_paper_files_them():
    """Tab. 11 files Wall / Fully Blocked under Behavior, an obstacle on the unusual side (Right /
    Opposite Construction) under Robustness, other obstacle shapes under Visual-lat."""
    classes = {name: v.ood_class for name, v in VARIANTS.items() if name != "base"}
    assert set(classes.values()) == {"behaviour", "visual-lateral", "visual-longitudinal", "robustness"}
    assert (classes["blocked"], classes["unusual_side"], classes["box"]) == ("behaviour", "robustness", "visual-lateral")


@pytest.mark.parametrize(("parked_vehicle", "expected"), [(True, "collision_vehicle"), (False, "collision_static")])
def test_hitting_a_parked_vehicle_is_a_vehicle_collision_a_box_a_static_one(parked_vehicle, expected):
    """LB2's parked obstacles are vehicles: hitting one costs the vehicle factor (0.60), a construction
    box or a wall the static one (0.65)."""
    b = _straight_scene()
    obj = b.static(("a", "b", 0), 90.0, 0.0, 4.6, 2.0, label="obstacle", parked_vehicle=parked_vehicle)
    world = b.build([RouteLeg(("a", "b", 0), 50.0, 350.0)], 10.0, SceneMeta("test", "base", 0, "-"))
    for _ in range(80):
        world.step(np.array([0.6, 0.0, 0.0]))
    events = [e for e in world.events if e.type.startswith("collision")]
    assert [(e.type, e.actor_id) for e in events] == [(expected, obj.actor_id)]
    assert world.actors().kind[world.actors().ids == obj.actor_id].tolist() == [ActorKind.STATIC]  # planning sees an obstacle


def test_the_scenarios_park_vehicles_and_not_boxes_or_walls():
    for obstacle, parked in (("car", True), ("large", True), ("box", False), ("wall", False)):
        world = obstacle_in_lane(0, Variant(obstacle=obstacle), SceneMeta("test", "base", 0, "-"))
        statics = [o for o in world.road.objects if isinstance(o, StaticObject)]
        assert statics and all(o.parked_vehicle == parked for o in statics), obstacle


def test_a_held_vehicle_enters_relative_to_the_ego_when_the_ego_reaches_its_trigger():
    """A long route's event vehicle stays off the road until the ego's progress reaches its trigger,
    then enters its lane at the given offset and speed relative to the ego; background vehicles
    where it enters make room, and its behaviour's clock starts then."""
    from rogctl.core.sim.actors import Behaviour

    b = _straight_scene(lanes=2, length=600.0)
    blocker = b.vehicle(("a", "b", 0), 200.0, 10.0, lane_change=False)  # will be where the held one enters
    leader = b.vehicle(("a", "b", 0), 400.0, 14.0, lane_change=False, behaviour=Behaviour(brake_at_s=1.0, brake_decel=7.0))
    b.hold(leader, release_at_m=100.0, ahead_m=25.0)
    world = b.build([RouteLeg(("a", "b", 0), 50.0, 550.0)], 10.0, SceneMeta("test", "base", 0, "-"))
    assert leader.actor_id not in world.actors().ids.tolist()
    while world.progress_s < 100.0:
        world.step(np.array([0.3, 0.0, 0.0]))
        blocker.position[0] = world.ego.position[0] + 25.0  # keep the background car at the entry point
        assert leader.actor_id not in world.actors().ids.tolist()
    ego_x, ego_v = world.ego.position[0], world.ego.speed
    world.step(np.array([0.3, 0.0, 0.0]))
    actors = world.actors()
    assert leader.actor_id in actors.ids.tolist() and blocker.actor_id not in actors.ids.tolist()
    assert leader.position[0] == pytest.approx(ego_x + 25.0, abs=1.0) and leader.speed == pytest.approx(ego_v, abs=0.5)
    for _ in range(40):  # it brakes 1 s after it entered (its own clock), not 1 s after the start
        world.step(np.array([0.3, 0.0, 0.0]))
    assert leader.speed < ego_v - 3.0


@pytest.mark.parametrize("sync", [4.0, None])
def test_a_cut_in_vehicle_keeps_pace_above_the_limit_to_cut_in_and_gives_up_after_its_deadline(sync):
    """A long route's cut-in (Behaviour.cut_in_sync_mps, cut_in_within_s, HeldVehicle.clear_ahead_m): the
    ego drives the road's 20 m/s limit, the cutter enters 8 m behind it in the next lane with that lane
    cleared 40 m ahead. Keeping 4 m/s above the ego's speed, past the lane's limit, it gets ahead and
    cuts in. Held to the limit (no sync), it never gets ahead: it gives up after 20 s and never cuts in
    later (one that rode beside the ego for 33 s cut in during the next event, into its braking leader)."""
    from rogctl.core.geometry import to_local
    from rogctl.core.sim.actors import Behaviour

    b = _straight_scene(lanes=2, length=1500.0)
    blocker = b.vehicle(("a", "b", 1), 400.0, 14.0, lane_change=False)  # put 20 m ahead of the entry below
    behaviour = Behaviour(cut_in_lane=("a", "b", 0), cut_in_gap_m=(2.0, 6.0), aggressive=True, cut_in_within_s=20.0, cut_in_sync_mps=sync, lane_change_after=True)
    cutter = b.vehicle(("a", "b", 1), 600.0, 13.0, lane_change=False, behaviour=behaviour)
    b.hold(cutter, release_at_m=50.0, ahead_m=-8.0, speed_offset=4.0, target_offset=2.0, clear_ahead_m=40.0)
    world = b.build([RouteLeg(("a", "b", 0), 50.0, 1450.0)], 20.0, SceneMeta("test", "base", 0, "-"))
    cruise = np.array([20.0 / 70.0, 0.0, 0.0])  # holds 20 m/s: 3.5·throttle = 0.05·v
    while world.progress_s < 50.0:
        world.step(cruise)
        blocker.position[0] = world.ego.position[0] + 12.0
    world.step(cruise)
    assert blocker not in world.road.vehicles and cutter in world.road.vehicles
    cut_at, over_at = None, None
    for _ in range(30 * 20):
        if cutter.syncing:  # its target is the ego's speed + 4, and IDM heads for it past the 20 m/s limit
            assert cutter.target_speed == world.ego.speed + sync
            free = 3.0 * (1.0 - (cutter.speed / cutter.target_speed) ** 4)  # IDM's free-road term, a = 3
            front = world.road.neighbour_vehicles(cutter, cutter.lane_index)[0]
            assert front is not None or cutter.acceleration(cutter) == pytest.approx(free)
        world.step(cruise)
        if cutter.behaviour.cut_in_done and cut_at is None:
            cut_at = cutter.sim_time_s
        if cutter.script_over and over_at is None:
            over_at = cutter.sim_time_s
        assert cutter.script_over == (over_at is not None)  # once over, over: it may change lanes again
    if sync:
        assert cut_at is not None and cut_at <= 20.0 and over_at is not None and cutter.enable_lane_change
        cutter.force_lane_change(("a", "b", 1))  # it leaves the lane it cut into: its script stays over
        for _ in range(5 * 20):
            world.step(cruise)
        assert cutter.lane_index == ("a", "b", 1) and cutter.script_over
        return
    assert cut_at is None and not cutter.syncing and over_at == pytest.approx(20.0, abs=0.06)  # called off at its deadline
    passed = False  # now the ego slows down and the cutter passes through its gap window: too late
    for _ in range(10 * 20):
        world.step(np.array([0.0, 0.0, 0.0]) if world.ego.speed > 12.0 else cruise)
        gap = to_local(cutter.position[None], world.ego_state[:3])[0, 0] - (cutter.LENGTH + world.ego.LENGTH) / 2
        passed |= 2.0 <= gap <= 6.0
    assert passed and not cutter.behaviour.cut_in_done and cutter.lane_index == ("a", "b", 1) and cutter.script_over


@pytest.mark.parametrize("after", [True, False])
def test_a_scripted_car_changes_lanes_like_traffic_once_its_script_is_over(after):
    """Behaviour.lane_change_after: a hard-brake leader held to its lane brakes, waits out its hold and
    drives on; the next event's parked car stands in that lane. With lane changes after its script it
    goes round (MOBIL); without, it queued behind the parked car for good (paper long route 200001:
    three such cars, and the ego behind them, blocked at 87.8 % RC)."""
    from rogctl.core.sim.actors import Behaviour

    b = _straight_scene(lanes=3, length=800.0)
    b.static(("a", "b", 1), 400.0, 0.0, 4.6, 2.0, label="parked_car", parked_vehicle=True)
    leader = b.vehicle(("a", "b", 1), 200.0, 14.0, lane_change=False, behaviour=Behaviour(brake_at_s=1.0, brake_decel=7.0, brake_hold_s=3.0, lane_change_after=after))
    world = b.build([RouteLeg(("a", "b", 2), 20.0, 750.0)], 0.0, SceneMeta("test", "base", 0, "-"))
    assert not leader.script_over
    for _ in range(60 * 20):
        world.step(np.array([0.0, 1.0, 0.0]))
    assert leader.script_over and leader.enable_lane_change == after
    if after:
        assert leader.position[0] > 420.0 and leader.speed > 5.0
    else:
        assert leader.position[0] < 400.0 and leader.speed < 0.1 and leader.lane_index == ("a", "b", 1)


def test_a_long_routes_hard_brake_and_cut_in_vehicles_wait_for_the_ego():
    """Placed at the start, they drove off before the ego caught up and never fired (an audit found
    0 of 5 cut-ins firing); held, each enters as the ego comes within 60 m of its slot."""
    from rogctl.core.sim.actors import NpcVehicle
    from rogctl.core.sim.scenarios import LONG_EVENT_LEAD_M

    for seed in range(6):
        world = build_scenario("long_route", seed, events=6)
        scripted = [v for v in world.road.vehicles if isinstance(v, NpcVehicle) and (v.behaviour.cut_in_lane or v.behaviour.brake_at_s)]
        assert scripted == []  # none of them is on the road at the start
        for h in world._held:
            assert h.release_at_m > LONG_EVENT_LEAD_M and (h.vehicle.behaviour.cut_in_lane is not None or h.vehicle.behaviour.brake_at_s is not None)
    assert sum(len(build_scenario("long_route", seed, events=6)._held) for seed in range(6)) >= 6


def test_slow_traffic_speeds_up_past_its_stretch_each_vehicle_on_its_own():
    """A long route's slow traffic (Behaviour.resume_at_m): it drives 7 m/s, and past the end of its
    stretch its target speed becomes 15 m/s. Before, the ego kept to that stream's flow speed for the
    rest of the route (quick long route 200000: a route timeout at 92 % RC for PDM-Lite). Vehicles
    made from one Behaviour each get their own copy, so one that resumes does not resume the others."""
    from rogctl.core.sim.actors import Behaviour, NpcVehicle
    from rogctl.core.sim.scenarios import SLOW_RESUME_MPS, SLOW_STRETCH_M

    b = _straight_scene(lanes=2, length=600.0)
    resume = Behaviour(resume_at_m=120.0, resume_speed=15.0)
    ahead = b.vehicle(("a", "b", 0), 110.0, 7.0, target_speed=7.0, lane_change=False, behaviour=resume)
    behind = b.vehicle(("a", "b", 1), 40.0, 7.0, target_speed=7.0, lane_change=False, behaviour=resume)
    world = b.build([RouteLeg(("a", "b", 0), 20.0, 550.0)], 0.0, SceneMeta("test", "base", 0, "-"))
    assert len({id(ahead.behaviour), id(behind.behaviour), id(resume)}) == 3
    for _ in range(100):
        world.step(np.array([0.0, 1.0, 0.0]))
    assert ahead.target_speed == 15.0 and ahead.speed > 9.0 and ahead.script_over and not behind.script_over
    assert behind.target_speed == 7.0 and behind.speed == pytest.approx(7.0, abs=0.3) and behind.position[0] < 120.0
    n_slow = 0
    for seed in range(6):  # every vehicle of a long route's slow-traffic event carries its stretch's end
        world = build_scenario("long_route", seed, events=6)
        slow = [v for v in world.road.vehicles if isinstance(v, NpcVehicle) and v.target_speed in (7.0, 8.0)]
        assert all(v.behaviour.resume_at_m is not None and v.behaviour.resume_speed == SLOW_RESUME_MPS for v in slow)
        assert all(v.behaviour.resume_at_m - v.position[0] <= SLOW_STRETCH_M + 60.0 for v in slow)
        n_slow += len(slow)
    assert n_slow >= 10


def test_dense_slow_traffic_crawls_instead_of_standing_in_a_jam():
    """The dense variant packs streams 1.6× closer, but never below MIN_STREAM_SPACING_M (IDM's standstill
    distance + 1 m): the merge scene's slow stream (11–16 m apart at 5–7 m/s) used to be spawned 6.9 m
    apart, braked to a stand within 2.5 s (53 of 65 cars) and stood for over a minute; now it crawls."""
    from rogctl.core.sim.scenarios import MIN_STREAM_SPACING_M

    world = build_scenario("merge_slow_traffic", 303500, "dense")
    stream = np.abs(world.actors().state[:, 1] - 4.0) < 1.0  # the main road's slow lane
    xs = np.sort(world.actors().state[stream, 0])
    assert len(xs) > 40 and np.diff(xs).min() >= MIN_STREAM_SPACING_M - 1e-9
    for _ in range(100):
        world.step(np.array([0.0, 1.0, 0.0]))
    v = world.actors().state[stream, 3]
    assert (v < 0.05).sum() <= 2 and v.mean() > 1.0


def test_a_ring_car_measures_its_leader_down_the_exit_along_the_exit_not_across_the_arc():
    """A car at the end of a ring arc, about to take the exit, with a car ahead on the exit lane. The
    neighbour search finds that leader on the linked exit lane; highway-env then measures it along the
    car's own arc, where a car tens of metres down the exit folds to a few metres and IDM stops the
    ring car (roundabout seed 8000: 8 m for 36 m; paper id 8020 and 8029 timed out behind such a car).
    FastRoad.gap_along measures it where the search found it."""
    from rogctl.core.sim.lanes import lane_gap

    net, junction = roundabout()
    b = SceneBuilder(net, junction, 0, Variant(), npc_collisions=False, connected_lanes=True)
    arc = net.get_lane(("se", "ex", 0))
    car = b.vehicle(("se", "ex", 0), arc.length - 3.0, 7.0, target_speed=8.0, destination="exr", lane_change=False)
    leader = b.vehicle(("ex", "exs", 0), 30.0, 7.0, target_speed=8.0, destination="exr", lane_change=False)
    legs = [RouteLeg(("ser", "ses", 0), 60.0, 100.0)]
    world = b.build(legs, 0.0, SceneMeta("test", "base", 0, "-"))
    front, _ = world.road.neighbour_vehicles(car, car.lane_index)
    assert front is leader
    true_gap = np.hypot(*(leader.position - car.position))
    assert true_gap > 25.0 and lane_gap(car.lane, car.position, leader.position) < 15.0  # the fold
    assert world.road.gap_along(car, car.lane_index, front) == pytest.approx(3.0 + 30.0, abs=1.5)
    along, folded = car.acceleration(car, front, None, lane_index=car.lane_index), car.acceleration(car, front, None)
    assert folded < -2.0 and along > folded + 2.0  # highway-env's measure brakes it hard; 33 m ahead hardly does
    other = b.vehicle(("se", "ex", 0), 5.0, 7.0, target_speed=8.0, lane_change=False)  # a leader on the arc itself
    world.road.invalidate()
    front, _ = world.road.neighbour_vehicles(other, other.lane_index)
    assert front is car and world.road.gap_along(other, other.lane_index, car) == lane_gap(other.lane, other.position, car.position)


def test_contact_below_min_speed_is_ignored():
    b = _straight_scene()
    b.static(("a", "b", 0), 52.5, 0.0, 2.0, 2.0)  # touching the ego's front bumper at start
    world = b.build([RouteLeg(("a", "b", 0), 50.0, 350.0)], 0.0, SceneMeta("test", "base", 0, "-"))
    for _ in range(10):
        world.step(np.array([0.0, 1.0, 0.0]))
    assert world.events == []


def test_deduplication_same_actor_within_5s_or_5m():
    dedup = CollisionDeduplicator(InfractionRules())
    assert dedup.register(3, 0.0, np.array([0.0, 0.0]))
    assert not dedup.register(3, 4.0, np.array([20.0, 0.0]))  # within 5 s
    assert not dedup.register(3, 10.0, np.array([4.0, 0.0]))  # within 5 m
    assert dedup.register(3, 10.0, np.array([22.0, 0.0]))  # 10 s and 22 m past the collision at t = 0
    assert dedup.register(4, 10.0, np.array([22.0, 0.0]))  # another actor
    assert not dedup.register(3, 14.0, np.array([60.0, 0.0]))  # within 5 s of the one at t = 10


def test_deduplication_measures_from_the_last_counted_collision():
    # The leaderboard's CollisionTest forgets an actor 5 s after its collision was counted: contact
    # every 4 s (or every frame), each one within 5 s of the last, still counts again every ~8 s (~5 s).
    dedup = CollisionDeduplicator(InfractionRules())
    bumps = [dedup.register(7, t, np.array([2.5 * t, 0.0])) for t in np.arange(0.0, 24.0, 4.0)]
    assert bumps == [True, False, True, False, True, False]
    dedup = CollisionDeduplicator(InfractionRules())
    scrape = [k for k in range(400) if dedup.register(7, k * 0.05, np.array([3.0 * k * 0.05, 0.0]))]
    assert scrape == [0, 101, 202, 303]  # 20 s of contact at 3 m/s: counted at 0, 5.05, 10.1, 15.15 s


def _drive_along(world, path: np.ndarray, speed: float, frames: int) -> list:
    """Drive the ego along ``path (P, 2)`` at ``speed`` through the shared controller; the world's events."""
    from rogctl.core.control import DrivingController

    controller = DrivingController()
    state, events = controller.initial_state(1), []
    for _ in range(frames):
        controls, state = controller.controls(world.ego_state[None], path[None], np.array([speed]), state)
        events += world.step(controls[0])
        if world.done:
            break
    return events


def test_route_deviation_is_the_distance_to_the_route_even_where_progress_stands():
    # 10 m beside the route, inside its road's lanes: no deviation however far the ego drives there,
    # though progress (which counts route points passed within 8 m) stands still
    b = _straight_scene(lanes=4, length=1000.0)
    world = b.build([RouteLeg(("a", "b", 0), 50.0, 900.0)], 10.0, SceneMeta("test", "base", 0, "-"))
    beside = world.route.points + np.array([0.0, 10.0])
    events = _drive_along(world, beside, 12.0, 400)  # 20 s, ~200 m
    assert not world.done and "route_deviation" not in [e.type for e in events]
    assert abs(abs(world._lateral) - abs(world.ego_state[1] - world.route.points[0, 1])) < 0.05
    # ... and 30 m away it ends the route, measured as that distance
    b = _straight_scene(lanes=4, length=1000.0)
    world = b.build([RouteLeg(("a", "b", 0), 50.0, 900.0)], 10.0, SceneMeta("test", "base", 0, "-"))
    x = world.route.points[:, 0]
    away = np.stack([x, world.route.points[:, 1] + np.clip((x - 80.0) * 0.25, 0.0, 45.0)], axis=-1)
    events = _drive_along(world, away, 12.0, 600)
    deviation = [e for e in events if e.type == "route_deviation"]
    assert world.end_reason == "route_deviation" and len(deviation) == 1
    assert 30.0 < deviation[0].value < 31.0 and abs(world.ego_state[1] - world.route.points[0, 1]) > 30.0


def test_running_a_red_light():
    b = _straight_scene()
    lane = b.network.get_lane(("a", "b", 0))
    light = TrafficLight(1, ("a", "b", 0), 120.0, 0, lane.position(120.0, 0.0), 0.0)
    b.signals.append(SignalController([light], SignalTiming(green_s=0.0, amber_s=0.0, all_red_s=100.0)))
    world = b.build([RouteLeg(("a", "b", 0), 50.0, 350.0)], 10.0, SceneMeta("test", "base", 0, "-"))
    for _ in range(200):
        world.step(np.array([0.2, 0.0, 0.0]))
    assert [e.type for e in world.events] == ["red_light"]


def test_stopping_at_red_is_no_infraction_and_npcs_queue():
    b = _straight_scene()
    lane = b.network.get_lane(("a", "b", 1))
    light = TrafficLight(1, ("a", "b", 1), 150.0, 0, lane.position(150.0, 0.0), 0.0)
    b.signals.append(SignalController([light], SignalTiming(green_s=0.0, amber_s=0.0, all_red_s=100.0)))
    npc = b.vehicle(("a", "b", 1), 100.0, 10.0, target_speed=10.0, lane_change=False)
    world = b.build([RouteLeg(("a", "b", 0), 20.0, 350.0)], 0.0, SceneMeta("test", "base", 0, "-"))
    for _ in range(400):
        world.step(np.array([0.0, 1.0, 0.0]))
    assert world.events == []
    assert npc.speed < 0.5 and npc.position[0] < 150.0  # IDM stopped at the red stop line


def test_a_car_drawn_just_before_a_red_stop_line_starts_slow_enough_to_stop_there():
    """The barrier stands from the first frame: a car 8 m before it at 11 m/s could not stop (IDM brakes
    at most 6 m/s²) and ran the red across the cross traffic's green. It starts at the speed that stops
    1 m short at 4 m/s², the car behind it at the speed that brakes to it within its gap; a car with
    room, or before a green light, keeps its speed."""
    b = _straight_scene()
    red = TrafficLight(1, ("a", "b", 1), 150.0, 0, b.network.get_lane(("a", "b", 1)).position(150.0, 0.0), 0.0)
    green = TrafficLight(2, ("a", "b", 0), 150.0, 0, b.network.get_lane(("a", "b", 0)).position(150.0, 0.0), 0.0)
    b.signals.append(SignalController([red], SignalTiming(green_s=0.0, amber_s=0.0, all_red_s=100.0)))
    b.signals.append(SignalController([green], SignalTiming(green_s=100.0, amber_s=0.0, all_red_s=0.0)))
    close = b.vehicle(("a", "b", 1), 150.0 - 2.5 - 8.0, 11.0, lane_change=False)  # its front 8 m before the line
    follower = b.vehicle(("a", "b", 1), 150.0 - 2.5 - 8.0 - 5.0 - 5.0, 11.0, lane_change=False)  # 5 m bumper gap
    roomy = b.vehicle(("a", "b", 1), 80.0, 11.0, lane_change=False)
    at_green = b.vehicle(("a", "b", 0), 150.0 - 2.5 - 8.0, 11.0, lane_change=False)
    world = b.build([RouteLeg(("a", "b", 0), 20.0, 350.0)], 0.0, SceneMeta("test", "base", 0, "-"))
    assert close.speed == pytest.approx(np.sqrt(2.0 * 4.0 * 7.0)) and roomy.speed == 11.0 and at_green.speed == 11.0
    # the follower brakes to the slowed car ahead within its gap (at its own speed it ran into it)
    assert follower.speed == pytest.approx(np.sqrt(close.speed**2 + 2.0 * 4.0 * 4.0))
    for _ in range(100):
        world.step(np.array([0.0, 1.0, 0.0]))
    assert close.speed < 0.1 and close.position[0] + close.LENGTH / 2 < 150.0
    assert not close.crashed and not follower.crashed and follower.speed < 0.1
    assert at_green.position[0] > 150.0


def test_background_traffic_speed_counts_stopped_vehicles():
    """LB2's MinimumSpeedRouteTest — the min speed's and Bench2Drive efficiency's reference — averages
    every background vehicle, stopped ones included (DESIGN §9)."""
    b = _straight_scene()
    lane = b.network.get_lane(("a", "b", 1))
    light = TrafficLight(1, ("a", "b", 1), 60.0, 0, lane.position(60.0, 0.0), 0.0)
    b.signals.append(SignalController([light], SignalTiming(green_s=0.0, amber_s=0.0, all_red_s=100.0)))
    b.vehicle(("a", "b", 1), 50.0, 0.0, target_speed=10.0, lane_change=False)  # stands at the red light
    b.vehicle(("a", "b", 1), 25.0, 8.0, target_speed=8.0, lane_change=False)  # drives up behind it
    world = b.build([RouteLeg(("a", "b", 0), 20.0, 350.0)], 0.0, SceneMeta("test", "base", 0, "-"))
    world.step(np.array([0.0, 1.0, 0.0]))
    speeds = world.actors().speed
    log = world.log.arrays()
    assert log["traffic_speed"][0] == pytest.approx(speeds.mean()) and speeds.min() < 0.5 < speeds.max()


def test_leaving_the_road_is_outside_lanes():
    b = _straight_scene(lanes=1)
    world = b.build([RouteLeg(("a", "b", 0), 50.0, 350.0)], 8.0, SceneMeta("test", "base", 0, "-"))
    started = []
    for k in range(60):
        world.step(np.array([0.2, 0.0, 0.6 if k < 15 else 0.0]))
        if world.outside_started:
            started.append(world.frame)
    world.finalize()
    outside = [e for e in world.events if e.type == "outside_lanes"]
    assert len(outside) == 1 and outside[0].value > 1.0
    assert world.outside_m == pytest.approx(outside[0].value)
    assert len(started) == 1 and outside[0].frame == started[0] < world.frame  # stamped when it began


def test_on_route_lanes_is_within_half_a_width_plus_margin_of_an_admissible_lane_driving_along_it():
    from highway_env.road.lane import CircularLane, StraightLane
    from highway_env.road.road import RoadNetwork

    from rogctl.core.sim.lanes import on_route_lanes

    net = RoadNetwork()
    net.add_lane("a", "b", StraightLane([0.0, 0.0], [100.0, 0.0], width=4.0))  # road 0
    net.add_lane("b", "c", StraightLane([100.0, 0.0], [200.0, 0.0], width=4.0))  # road 1
    net.add_lane("c", "d", CircularLane([200.0, 50.0], 50.0, -np.pi / 2, 0.0, width=4.0))  # road 2, turning left
    roads = [("a", "b"), ("b", "c"), ("c", "d")]
    points = np.array([[50.0, 2.49], [50.0, -2.51], [100.9, 0.0], [101.1, 0.0], [150.0, 0.0], [50.0, 0.0], [250.0, 50.0], [250.0, 50.0]])
    only_road_0 = np.zeros((1, len(points)), dtype=np.int64)
    ok = on_route_lanes(net, roads, only_road_0, points, margin_m=0.5)
    # 2 + 0.5 m across; 1 m past the lane's end; a point on the next road is not on road 0
    assert ok.tolist()[:5] == [True, False, True, False, False]
    around = np.array([[0] * 8, [1, 1, 1, 1, 1, 1, 2, 2]])  # road 0 and the road further along the route
    yaw = np.array([0.0, 0.0, 0.0, 0.0, 0.0, np.pi, np.pi / 2, -np.pi / 2])
    assert on_route_lanes(net, roads, around, points, 0.5).tolist() == [True, False, True, True, True, True, True, True]
    # against the lane direction is not along it: the circle's end heads north (+y)
    assert on_route_lanes(net, roads, around, points, 0.5, yaw).tolist() == [True, False, True, True, True, False, True, False]


def test_standing_still_for_60_s_blocks_the_agent_at_frame_1200():
    b = _straight_scene(lanes=1, length=1000.0)  # an 800 m route: a 120 s budget
    world = b.build([RouteLeg(("a", "b", 0), 50.0, 850.0)], 0.0, SceneMeta("test", "base", 0, "-"))
    for _ in range(1300):
        world.step(np.array([0.0, 1.0, 0.0]))
        if world.done:
            break
    assert world.end_reason == "agent_blocked" and world.frame == 1200  # 60 s at 20 Hz, not one frame late
    assert [e.type for e in world.events] == ["agent_blocked"]


def test_route_completion_reaches_100():
    b = _straight_scene()
    world = b.build([RouteLeg(("a", "b", 0), 50.0, 120.0)], 10.0, SceneMeta("test", "base", 0, "-"))
    from rogctl.core.control import DrivingController

    ctrl = DrivingController()
    state = ctrl.initial_state(1)
    while not world.done:
        u, state = ctrl.controls(world.ego_state[None], world.route.points[None], np.array([10.0]), state)
        world.step(u[0])
    assert world.end_reason == "completed" and world.rc_pct == 100.0


def test_fov_cone():
    ego = np.array([0.0, 0.0, 0.0])
    boxes = np.array(
        [
            [20.0, 0.0, 4.0, 2.0, 0.0],  # ahead
            [-20.0, 0.0, 4.0, 2.0, 0.0],  # behind
            [10.0, 20.0, 4.0, 2.0, 0.0],  # 63° to the left: outside 55°
            [60.0, 0.0, 4.0, 2.0, 0.0],  # too far
            [50.5, 0.0, 4.0, 2.0, 0.0],  # rear corners at 48.5 m: visible
        ]
    )
    np.testing.assert_array_equal(in_fov(ego, boxes), [True, False, False, False, True])
    assert in_fov(ego, np.zeros((0, 5))).shape == (0,)


def test_gymnasium_wrapper_follows_the_api():
    from gymnasium.utils.env_checker import check_env

    from rogctl.core.sim import RogEnv

    env = RogEnv("cut_in", max_frames=50)
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    total, done, truncated = 0.0, False, False
    while not (done or truncated):
        obs, reward, done, truncated, info = env.step(np.array([0.3, 0.0, 0.0], np.float32))
        total += reward
    assert truncated and total > 0.5  # progress is rewarded
    assert env.render().shape[2] == 3


def test_gymnasium_wrapper_refuses_a_bad_variant_at_once_and_a_step_before_reset():
    from gymnasium.error import ResetNeeded

    from rogctl.core.sim import RogEnv

    with pytest.raises(ValueError, match="unknown variant 'weird'"):
        RogEnv("cut_in", "weird")
    with pytest.raises(ResetNeeded, match="call reset"):
        RogEnv("cut_in").step(np.zeros(3, np.float32))


# --- the background vehicles' float implementations equal highway-env's originals ---------------------
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


def _npc_scene(scenario: str):
    world = build_scenario(scenario, 1)
    for _ in range(30):
        world.step(CRUISE)
    from rogctl.core.sim.actors import NpcVehicle

    return world, [v for v in world.road.vehicles if isinstance(v, NpcVehicle)]


SCENES = {name: _npc_scene(name) for name in ("highway_dense", "roundabout")}  # straight and circular lanes


@given(scene=st.sampled_from(sorted(SCENES)), pick=st.integers(0, 10**6), dx=st.floats(-2.0, 2.0), dy=st.floats(-1.5, 1.5),
       dh=st.floats(-0.6, 0.6), speed=st.floats(0.0, 30.0), other=st.integers(0, 10**6), steer=st.floats(-0.7, 0.7), acc=st.floats(-6, 4))
@settings(max_examples=150, deadline=None)
def test_npc_float_control_equals_highway_env(scene, pick, dx, dy, dh, speed, other, steer, acc):
    """NpcVehicle's steering_control, acceleration, desired_gap and step are highway-env's
    ControlledVehicle / IDMVehicle / Vehicle methods on floats: same results on perturbed states."""
    from highway_env.vehicle.behavior import IDMVehicle
    from highway_env.vehicle.controller import ControlledVehicle
    from highway_env.vehicle.kinematics import Vehicle

    _, npcs = SCENES[scene]
    v, front = npcs[pick % len(npcs)], npcs[other % len(npcs)]
    saved = (v.position.copy(), v.heading, v.speed, dict(v.action), v.lane_index, v.lane, v.timer, v.crashed)
    try:
        v.position = saved[0] + np.array([dx, dy])
        v.heading, v.speed = saved[1] + dh, speed
        assert v.steering_control(v.target_lane_index) == pytest.approx(ControlledVehicle.steering_control(v, v.target_lane_index), abs=1e-12)
        if front is not v:
            assert v.desired_gap(v, front) == pytest.approx(IDMVehicle.desired_gap(v, v, front), rel=1e-12, abs=1e-12)
            assert v.acceleration(v, front) == pytest.approx(IDMVehicle.acceleration(v, v, front), rel=1e-12, abs=1e-12)
        assert v.acceleration(v) == pytest.approx(IDMVehicle.acceleration(v, v), rel=1e-12, abs=1e-12)
        # one step of the vehicle model from the same state and action
        v.action = {"steering": steer, "acceleration": acc}
        start = (v.position.copy(), v.heading, v.speed)
        v._vehicle_step(0.05)
        ours = (v.position.copy(), v.heading, v.speed, v.lane_index)
        v.position, v.heading, v.speed = start[0].copy(), start[1], start[2]
        v.action = {"steering": steer, "acceleration": acc}
        Vehicle.step(v, 0.05)
        np.testing.assert_allclose(ours[0], v.position, atol=1e-12)
        assert ours[1] == pytest.approx(v.heading, abs=1e-12) and ours[2] == pytest.approx(v.speed, abs=1e-12)
    finally:
        v.position, v.heading, v.speed, v.action, v.lane_index, v.lane, v.timer, v.crashed = saved


def test_scene_with_float_vehicles_drives_like_highway_env(monkeypatch):
    """100 frames of a dense highway: the float implementations against highway-env's own methods."""
    from highway_env.vehicle.behavior import IDMVehicle
    from highway_env.vehicle.controller import ControlledVehicle
    from highway_env.vehicle.kinematics import Vehicle

    from rogctl.core.sim.actors import NpcVehicle

    def drive():
        world = build_scenario("highway_dense", 5)
        for _ in range(100):
            world.step(CRUISE)
        return world.actors()

    ours = drive()
    for name, original in (("_idm_mobil_act", IDMVehicle.act), ("steering_control", ControlledVehicle.steering_control),
                           ("acceleration", IDMVehicle.acceleration), ("desired_gap", IDMVehicle.desired_gap), ("_vehicle_step", Vehicle.step)):
        monkeypatch.setattr(NpcVehicle, name, original)
    theirs = drive()
    np.testing.assert_array_equal(ours.ids, theirs.ids)
    np.testing.assert_allclose(ours.boxes, theirs.boxes, atol=1e-6)
    assert np.abs(ours.speed - theirs.speed).max() < 1e-6 and len(ours) > 20


def _networks():
    from rogctl.core.sim import networks

    return [networks.straight_road(3, 300.0)[0], networks.merge_road()[0], networks.intersection()[0], networks.roundabout()[0]]


NETWORKS = _networks()  # a straight road, the merge (sine ramp), the junction and the roundabout
LANES = [lane for net in NETWORKS for to in net.graph.values() for lanes in to.values() for lane in lanes]  # straight, sine, circular


@given(pick=st.integers(0, 10**6), s=st.floats(-0.2, 1.2), lat=st.floats(-8.0, 8.0), dx=st.floats(-1e3, 1e3), far=st.booleans())
@settings(max_examples=400, deadline=None)
def test_local_xy_is_highway_envs_local_coordinates(pick, s, lat, dx, far):
    """The float lane coordinates give highway-env's ``lane.local_coordinates`` to the last bit (libm and
    plain products against numpy's SIMD kernels and fused multiply-adds on AVX-512 CPUs), near the lane
    and anywhere on the map, on every lane type the networks use."""
    from highway_env.road.lane import CircularLane, SineLane

    from rogctl.core.sim.lanes import local_xy

    assert {type(lane) for lane in LANES} >= {CircularLane, SineLane}
    lane = LANES[pick % len(LANES)]
    xy = lane.position(s * lane.length, lat) + (np.array([dx, -0.7 * dx]) if far else 0.0)
    ours = local_xy(lane, *xy.tolist())
    theirs = tuple(float(v) for v in lane.local_coordinates(xy))
    assert ours == pytest.approx(theirs, rel=0.0, abs=1e-12)


@given(pick=st.integers(0, 10**6), s=st.lists(st.floats(-0.2, 1.2), min_size=1, max_size=40), lat=st.floats(-8.0, 8.0))
@settings(max_examples=300, deadline=None)
def test_lane_positions_are_highway_envs_positions_to_the_bit(pick, s, lat):
    """The routes' vectorized sampling gives ``lane.position`` point by point, bit for bit, on every lane
    type the networks use (so the routes are the ones highway-env's own method would give)."""
    from rogctl.core.sim.lanes import lane_positions

    lane = LANES[pick % len(LANES)]
    arc = np.asarray(s) * lane.length
    theirs = np.array([lane.position(si, lat) for si in arc])
    np.testing.assert_array_equal(lane_positions(lane, arc, lat), theirs)
    np.testing.assert_array_equal(lane_positions(lane, arc), np.array([lane.position(si, 0.0) for si in arc]))


@given(scene=st.sampled_from(sorted(SCENES)), pick=st.integers(0, 10**6), side=st.integers(0, 10**6), ds=st.floats(-12.0, 12.0),
       dy=st.floats(-2.5, 2.5), connected=st.booleans())
@settings(max_examples=200, deadline=None)
def test_neighbour_search_finds_highway_envs_front_and_rear_vehicle(scene, pick, side, ds, dy, connected):
    """FastRoad's bisection over each lane's road users sorted by s gives ``Road.neighbour_vehicles``'s
    answer — on the vehicle's own lane and on the lanes beside it (what MOBIL asks), with and without
    the search over connected lanes."""
    from highway_env.road.road import Road

    world, npcs = SCENES[scene]
    road = world.road
    v = npcs[pick % len(npcs)]
    lanes = [v.lane_index, *road.network.side_lanes(v.lane_index)]
    lane_index = lanes[side % len(lanes)]
    saved = (v.position.copy(), road.neighbour_vehicles_connected_lanes)
    try:
        v.position = saved[0] + np.array([ds, dy])
        road.neighbour_vehicles_connected_lanes = connected
        road._link_cache.clear()
        road.invalidate()
        front, rear = road.neighbour_vehicles(v, lane_index)
        assert (front, rear) == Road.neighbour_vehicles(road, v, lane_index)
        assert front is not v and rear is not v
    finally:
        v.position, road.neighbour_vehicles_connected_lanes = saved
        road._link_cache.clear()
        road.invalidate()


@given(dx=st.floats(-9.0, 9.0), dy=st.floats(-5.0, 5.0), ha=st.floats(-3.2, 3.2), hb=st.floats(-3.2, 3.2), va=st.floats(0.0, 40.0),
       vb=st.floats(0.0, 40.0), la=st.floats(0.5, 12.0), lb=st.floats(0.5, 12.0), wa=st.floats(0.5, 3.0), wb=st.floats(0.5, 3.0))
@settings(max_examples=500, deadline=None)
def test_npc_collision_prefilter_drops_only_pairs_highway_env_finds_apart(dx, dy, ha, hb, va, vb, la, lb, wa, wb):
    """A pair FastRoad does not hand to highway-env's ``handle_collisions`` is one whose polygon test
    (``_is_colliding``: intersecting now, or within the step at the current velocities) says neither."""
    from highway_env.vehicle.kinematics import Vehicle

    from rogctl.core.sim.road import FastRoad

    road = _straight_scene().road
    a, b = Vehicle(road, np.array([100.0, 2.0]), ha, va), Vehicle(road, np.array([100.0 + dx, 2.0 + dy]), hb, vb)
    (a.LENGTH, a.WIDTH), (b.LENGTH, b.WIDTH) = (la, wa), (lb, wb)
    dt = 0.05
    kept, _ = FastRoad._may_touch(FastRoad._collision_rows([a, b])[:, :5], np.array([0]), np.array([1]), np.array([va, vb]) * dt)
    if len(kept) == 0:
        intersecting, will_intersect, _ = a._is_colliding(b, dt)
        assert not intersecting and not will_intersect


def test_rogctl_enters_highway_env_without_its_gym_envs_and_can_register_them():
    """The world imports highway-env's road and vehicle modules only (no pandas, no matplotlib); a process
    that wants highway-env's gym envs too gets them registered in place."""
    import subprocess
    import sys

    code = (
        "import sys; import rogctl.core.evaluate; import gymnasium as gym\n"
        "assert 'pandas' not in sys.modules and 'matplotlib' not in sys.modules, 'heavy imports'\n"
        "assert 'highway-v0' not in gym.registry\n"
        "from rogctl.core.sim.lean_import import register_highway_env_gym_envs\n"
        "register_highway_env_gym_envs(); register_highway_env_gym_envs()\n"
        "import highway_env; assert highway_env.__version__\n"
        "gym.make('highway-v0').reset(seed=0); print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-2000:]


def _drive_through(world, speed: float, frames: int) -> None:
    """The ego follows its route at ``speed`` through the shared controller, braking for nothing."""
    _drive_along(world, world.route.points, speed, frames)


def test_a_fully_blocked_route_cannot_be_completed_without_hitting_the_wall():
    world = build_scenario("obstacle_in_lane", 0, "blocked")
    _drive_through(world, 10.0, 600)
    crash = [e for e in world.events if e.type == "collision_static"]
    assert crash, [e.type for e in world.events]  # a driver that ignores the wall is penalised ...
    assert world.end_reason == "completed" and crash[0].frame < world.frame  # ... before it completes


def test_a_crossing_object_meets_an_ego_at_the_limit_from_either_side():
    from rogctl.core.sim.actors import CrossingObject

    hits = {"near": 0, "far": 0}
    for seed in range(8):
        world = build_scenario("crossing_object", seed)
        obj = next(o for o in world.road.objects if isinstance(o, CrossingObject))
        side = "far" if obj.heading > 0 else "near"  # from −y it walks across lane 0 first
        world.road.vehicles[:] = [world.ego]  # nothing else to stop for
        _drive_through(world, 12.0, 260)
        hits[side] += any(e.type == "collision_pedestrian" for e in world.events)
    # a driver that does not brake meets the object whichever side it comes from (far: it was never
    # there in time before its trigger grew with its walk)
    assert hits["near"] >= 3 and hits["far"] >= 2, hits  # seeds 0-7: 5 of 5 near, 2 of 3 far


@pytest.mark.parametrize("scenario", ["merge_slow_traffic", "long_route"])
def test_traffic_streams_never_spawn_cars_into_each_other(scenario):
    # Two streams drawn independently (the merge's lane seam, the long route's slow traffic and its
    # faster background on the same lane) put cars on top of or right behind each other, and
    # highway-env leaves such pairs crashed for good.
    from rogctl.core.geometry import boxes_overlap
    from rogctl.core.sim.actors import NpcVehicle

    seeds = range(6) if scenario == "merge_slow_traffic" else range(200000, 200003)
    for seed in seeds:
        world = build_scenario(scenario, seed)
        boxes = world.actors().boxes
        overlap = boxes_overlap(boxes[:, None], boxes[None])
        np.fill_diagonal(overlap, False)
        assert not overlap.any(), seed
        for _ in range(40):  # 2 s, the ego standing
            world.step(np.array([0.0, 1.0, 0.0]))
        assert not [v for v in world.road.vehicles if isinstance(v, NpcVehicle) and v.crashed], seed


@pytest.mark.parametrize("profile", ["quick", "paper"])
def test_a_profiles_long_routes_are_at_least_ten_id_routes_long(profile):
    """DESIGN §3: the long benchmark (Longest6's role) has routes ≥ 10× an id route; the quick profile
    had 3 events a route, 6.7× its mean id route (233 m)."""
    from rogctl.core.sim.benchmarks import benchmark_routes, build_route_world
    from rogctl.profiles import load_profile

    p = load_profile(profile)
    id_m = np.mean([build_route_world(s).route.length_m for s in benchmark_routes("id", p)])
    for spec in benchmark_routes("long", p)[:2]:
        assert build_route_world(spec).route.length_m >= 10.0 * id_m


@given(net=st.integers(0, 3), pick=st.integers(0, 10**6), s=st.floats(-0.5, 2.0), lat=st.floats(-12.0, 12.0),
       heading=st.floats(-4.0, 4.0), far=st.floats(-300.0, 300.0))  # fmt: skip
@settings(max_examples=400, deadline=None)
def test_closest_lane_is_highway_envs_get_closest_lane_index(net, pick, s, lat, heading, far):
    """The float scan of every lane (a vehicle past the end of the road network is in no lane) picks the
    lane highway-env's ``get_closest_lane_index`` picks — near lanes, far off them, past their ends, at
    any heading, on straight, sine (merge ramp) and circular (roundabout, junction) lanes."""
    from rogctl.core.sim.lanes import LaneLocator

    network = NETWORKS[net]
    lanes = [lane for to in network.graph.values() for ls in to.values() for lane in ls]
    lane = lanes[pick % len(lanes)]
    xy = lane.position(s * lane.length, lat) + np.array([far, 0.3 * far])
    assert LaneLocator(network).closest(xy, heading) == network.get_closest_lane_index(xy, heading)


def test_a_car_past_the_road_end_keeps_the_lane_highway_env_gives_it():
    """The merge route's traffic drives past the end of the road: there it is in no lane and its lane comes
    from the scan of every lane, highway-env's pick (here: the last lane it drove on)."""
    from rogctl.core.sim.lanes import LaneLocator

    network = NETWORKS[1]
    locator = LaneLocator(network)
    checked = 0
    for _from, to_dict in network.graph.items():
        for _to, lanes in to_dict.items():
            if network.graph.get(_to):
                continue  # not a road end
            for i, lane in enumerate(lanes):
                for ahead in (1.0, 40.0, 400.0):
                    xy = lane.position(lane.length + ahead, 0.3)
                    heading = float(lane.heading_at(lane.length))
                    assert locator.locate(xy, heading, (_from, _to, i)) == network.get_closest_lane_index(xy, heading) == (_from, _to, i)
                    checked += 1
    assert checked >= 3
