"""PDM-Lite and RoG-Expert on scripted scenes with a known right answer (DESIGN §7, paper Alg. 2)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rogctl.core.expert import PDMLiteConfig, PDMLiteExpert, RogExpert, make_expert
from rogctl.core.expert.pdm_lite import idm_target_speed
from rogctl.core.expert.rog import evaluate_candidates, evaluate_candidates_loop, lane_valid, local_shift, shift_weights
from rogctl.core.geometry import as_complex
from rogctl.core.rollout import collision_interval, first_collision
from rogctl.core.sim import networks
from rogctl.core.sim.route import RouteLeg
from rogctl.core.sim.scenarios import SceneBuilder, Variant, _junction_route
from rogctl.core.sim.traffic_lights import SignalController, SignalTiming, TrafficLight
from rogctl.core.sim.world import SceneMeta

META = SceneMeta("test", "base", 0, "-")
START = 50.0  # route start on the straight road [m]


def straight_road(n_lanes=2, limit=15.0):
    net, junction = networks.straight_road(n_lanes, 600.0, 4.0, limit)
    return SceneBuilder(net, junction, 0, Variant())


def ego_lane_route(length=200.0):
    return [RouteLeg(("a", "b", 1), START, START + length)]


def drive(world, expert, frames):
    expert.reset(world)
    outs = []
    for _ in range(frames):
        if world.done:
            break
        out = expert.act(world)
        world.step(out.controls)
        outs.append(out)
    return outs


def angled_obstacle_world(gap_x=18.0, ego_speed=15.0):
    """A crashed car standing 45° across the ego lane, its centre 1 m left of the lane centre, ``gap_x``
    ahead; the lane to the right is free. Full braking from 15 m/s needs 22.7 m: too long."""
    b = straight_road()
    b.static(("a", "b", 1), START + gap_x, 1.0, 4.6, 2.0, label="crashed_car", heading_offset=np.radians(45))
    return b.build(ego_lane_route(), ego_speed, META)


def test_experts_are_drivers():
    """The Driver protocol: act decides without stepping the world — controls in range, 10 geometric
    waypoints 2 … 20 m apart along the path and 10 temporal ones —, and reset forgets the route: the
    same scene after reset gets the same decisions."""
    for name in ("pdm_lite", "rog"):
        expert = make_expert(name)
        assert expert.name == name
        decisions = []
        for _ in range(2):
            world = straight_road(limit=15.0).build(ego_lane_route(), 10.0, META)
            expert.reset(world)
            outs = []
            for _ in range(5):
                frame, state = world.frame, world.ego_state.copy()
                out = expert.act(world)
                assert world.frame == frame and np.array_equal(world.ego_state, state)  # act does not step
                world.step(out.controls)
                outs.append(out)
            decisions.append(np.array([np.r_[o.controls, o.geo.ravel(), o.temp.ravel(), o.target_speed] for o in outs]))
        out = outs[-1]
        throttle, brake, steer = out.controls
        assert 0.0 <= throttle <= 1.0 and 0.0 <= brake <= 1.0 and -1.0 <= steer <= 1.0 and throttle > 0.0  # accelerating to the limit
        assert out.geo.shape == out.temp.shape == (10, 2)
        np.testing.assert_allclose(np.hypot(*out.geo.T), np.arange(2.0, 21.0, 2.0), atol=0.05)  # straight lane: 2 … 20 m ahead
        assert np.all(np.diff(out.temp[:, 0]) > 0.0)  # moving forward
        np.testing.assert_array_equal(decisions[0], decisions[1])


# ------------------------------------------------------------------------------------------ PDM-Lite


def test_idm_target_speed_reads_like_its_equation():
    cfg = PDMLiteConfig()
    gaps = np.array([-3.0, 0.0, 2.0, 5.0, 10.0, 20.0, 40.0, 1e4])
    speeds = idm_target_speed(10.0, 12.0, gaps, np.zeros_like(gaps), cfg.idm_vehicle_s0_m, cfg.idm_vehicle_headway_s, cfg)
    assert speeds[0] == speeds[1] == 0.0  # overlapping or touching: stop (no numerical blow-up)
    assert np.all(np.diff(speeds) >= 0.0)  # more room, no lower target
    assert speeds[-1] == pytest.approx(12.0, abs=0.3)  # free road: the desired speed
    # following at the same speed at the desired gap s* = s0 + v·T keeps the speed only at v = v_des
    s_star = cfg.idm_vehicle_s0_m + 10.0 * cfg.idm_vehicle_headway_s
    assert idm_target_speed(10.0, 10.0, np.array([s_star]), np.array([10.0]), cfg.idm_vehicle_s0_m, cfg.idm_vehicle_headway_s, cfg)[0] < 10.0
    assert idm_target_speed(5.0, 0.0, np.array([50.0]), np.zeros(1), 4.0, 0.25, cfg)[0] == 0.0


def test_idm_target_speed_never_exceeds_the_speed_that_stops_s0_short_at_the_cap_deceleration():
    """PDMLiteConfig.idm_stop_decel_mps2: approaching a red light at 14 m/s on a 20 m/s road, IDM (a = 24)
    still asks for more speed 30 m out, where stopping at the ego's full 4.95 m/s² takes 20 of the 24 m
    left before s0; the cap v_lead + √(2·3.72·(gap − s0)) binds instead. Far away it does not."""
    cfg, off = PDMLiteConfig(), PDMLiteConfig(idm_stop_decel_mps2=0.0)
    s0, headway = cfg.idm_light_s0_m, cfg.idm_light_headway_s
    gap = np.array([30.0])
    uncapped = idm_target_speed(14.0, 20.0, gap, np.zeros(1), s0, headway, off)[0]
    capped = idm_target_speed(14.0, 20.0, gap, np.zeros(1), s0, headway, cfg)[0]
    assert uncapped > 14.0
    assert capped == pytest.approx(np.sqrt(2.0 * 3.72 * (30.0 - s0))) and capped < 14.0
    # a standing car 30 m ahead (vehicle s0 = 4 m): capped too; one driving 8 m/s: IDM brakes harder itself
    gaps, leads = np.array([30.0, 30.0, 500.0]), np.array([0.0, 8.0, 8.0])
    capped = idm_target_speed(14.0, 20.0, gaps, leads, 4.0, 0.25, cfg)
    uncapped = idm_target_speed(14.0, 20.0, gaps, leads, 4.0, 0.25, off)
    assert capped[0] == pytest.approx(np.sqrt(2.0 * 3.72 * 26.0)) and capped[0] < uncapped[0]
    np.testing.assert_array_equal(capped[1:], uncapped[1:])


def _idm_reference(v, v_desired, gap, lead, s0, headway, cfg):
    """IDM's RK4 target speed for one leader, on Python floats: what the compiled kernel must reproduce
    bit for bit (δ through ``pow``, the square as a product)."""
    if v_desired < 1e-3:
        return 0.0
    a = cfg.idm_accel_mps2
    b = cfg.idm_brake_fast_mps2 if v > cfg.idm_brake_switch_mps else cfg.idm_brake_slow_mps2
    sqrt_ab = 2.0 * math.sqrt(a * b)

    def accel(t, x, vel):
        ratio = (s0 + vel * headway + vel * (vel - lead) / sqrt_ab) / max(gap + t * lead - x, cfg.idm_min_gap_m)
        return a * (1.0 - (vel / v_desired) ** cfg.idm_exponent - ratio * ratio)

    steps = max(1, round(cfg.idm_t_bound_s / 0.05))
    h = cfg.idm_t_bound_s / steps
    t, x, vel = 0.0, 0.0, v
    for _ in range(steps):
        k1x, k1v = vel, accel(t, x, vel)
        k2x = max(vel + h / 2 * k1v, 0.0)
        k2v = accel(t + h / 2, x + h / 2 * k1x, k2x)
        k3x = max(vel + h / 2 * k2v, 0.0)
        k3v = accel(t + h / 2, x + h / 2 * k2x, k3x)
        k4x = max(vel + h * k3v, 0.0)
        k4v = accel(t + h, x + h * k3x, k4x)
        x = x + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        vel = max(vel + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v), 0.0)
        t += h
    cap = cfg.idm_stop_decel_mps2
    return min(vel, max(lead, 0.0) + math.sqrt(2.0 * cap * max(gap - s0, 0.0))) if cap > 0.0 else vel


speeds_mps = st.floats(0.0, 25.0, allow_nan=False)
leaders = st.tuples(st.floats(-3.0, 80.0, allow_nan=False), st.floats(-1.0, 20.0, allow_nan=False))


@settings(max_examples=300, deadline=None)
@given(v=speeds_mps, v_desired=speeds_mps, cars=st.lists(leaders, min_size=1, max_size=4), light=st.booleans(), cap=st.sampled_from([0.0, 3.72]))
def test_compiled_idm_target_speed_is_the_float_integration_bit_for_bit(v, v_desired, cars, light, cap):
    """Each leader of a call gets the speed the float RK4 gives it alone (vehicle and red-light IDM
    parameters, with and without the stopping-speed cap); it fails if a power became a product."""
    cfg = PDMLiteConfig(idm_stop_decel_mps2=cap)
    s0, headway = (cfg.idm_light_s0_m, cfg.idm_light_headway_s) if light else (cfg.idm_vehicle_s0_m, cfg.idm_vehicle_headway_s)
    gaps, leads = (np.array(c, dtype=np.float64) for c in zip(*cars))
    got = idm_target_speed(v, v_desired, gaps, leads, s0, headway, cfg)
    want = [_idm_reference(v, v_desired, g, lead, s0, headway, cfg) for g, lead in cars]
    assert got.tolist() == want


@pytest.mark.parametrize("name", ["pdm_lite", "rog"])
def test_the_experts_stop_at_a_red_light_on_a_fast_road(name):
    """On a 20 m/s road, from 14 m/s, a red light 60 m ahead: uncapped, IDM held the throttle to 33 m
    and full braking then crossed the line at 4 m/s (the long routes' signal events)."""
    b = straight_road(limit=20.0)
    at = START + 60.0
    lights = [TrafficLight(200 + i, ("a", "b", i), at, 0, b.network.get_lane(("a", "b", i)).position(at, 0.0), 0.0) for i in range(2)]
    b.signals.append(SignalController(lights, SignalTiming(green_s=30.0, amber_s=2.0, all_red_s=1.0, offset_s=33.0)))
    world = b.build(ego_lane_route(), 14.0, META)
    drive(world, make_expert(name), 300)
    light, distance = world.route_light()
    assert not any(e.type == "red_light" for e in world.events)
    assert world.ego_state[3] < 0.1 and 0.0 < distance < 6.0


def test_pdm_lite_follows_a_free_route_at_the_speed_limit():
    world = straight_road(limit=15.0).build(ego_lane_route(), 10.0, META)
    outs = drive(world, PDMLiteExpert(), 100)
    speeds = np.array(world.log.state)[:, 3]
    lateral = np.array(world.log.state)[:, 1] - 4.0
    assert all(o.target_speed == pytest.approx(15.0) for o in outs)
    assert 14.0 < speeds[-20:].mean() < 15.5 and speeds.max() < 15.0 * 1.1 + 0.2
    assert np.abs(lateral).max() < 0.05
    assert world.events == []
    geo, temp = outs[-1].geo, outs[-1].temp
    assert geo.shape == temp.shape == (10, 2)
    np.testing.assert_allclose(geo[:, 0], 2.0 * np.arange(1, 11), atol=0.05)  # ego frame, straight ahead
    assert np.all(np.diff(temp[:, 0]) > 0) and temp[-1, 0] == pytest.approx(2.5 * speeds[-1], rel=0.1)


def test_pdm_lite_stops_behind_a_stopped_vehicle_without_colliding():
    b = straight_road(limit=12.0)
    b.static(("a", "b", 1), START + 32.0, 0.0, 4.6, 2.0, label="parked_car")
    world = b.build(ego_lane_route(), 10.0, META)
    drive(world, PDMLiteExpert(), 130)
    assert np.all(np.array(world.log.state)[-30:, 3] < 0.1)  # stands still, no creeping
    state = world.ego_state
    car = world.actors()
    gap = car.xy[0, 0] - state[0] - (car.boxes[0, 2] + world.ego.LENGTH) / 2
    assert state[3] < 0.1
    assert 0.5 < gap < 8.0
    assert not any(e.type.startswith("collision") for e in world.events)


def red_light_world():
    net, junction = networks.intersection(lane_width=4.0, speed_limit=12.0)
    b = SceneBuilder(net, junction, 0, Variant())
    lights = []
    for corner in range(4):
        lane = net.get_lane((f"o{corner}", f"ir{corner}", 0))
        lights.append(TrafficLight(100 + corner, (f"o{corner}", f"ir{corner}", 0), lane.length, corner % 2, lane.position(lane.length, 0.0), lane.heading_at(lane.length)))
    # green 30 s, amber 2 s, all-red 1 s; offset 33 s: the ego's group is red for the first 33 s
    b.signals.append(SignalController(lights, SignalTiming(green_s=30.0, amber_s=2.0, all_red_s=1.0, offset_s=33.0)))
    return b.build(_junction_route(net, 0, "straight", 45.0, 40.0), 10.0, META)


def test_pdm_lite_stops_at_a_red_light():
    world = red_light_world()
    light, distance = world.route_light()
    assert light is not None and light.state.name == "RED" and distance > 30.0
    drive(world, PDMLiteExpert(), 180)
    light, distance = world.route_light()
    assert world.ego_state[3] < 0.1
    assert 0.0 < distance < 6.0  # the front waits before the stop line
    assert not any(e.type == "red_light" for e in world.events)


def test_pdm_lite_emergency_brakes_for_an_obstacle_across_the_lane():
    world = angled_obstacle_world()
    expert = PDMLiteExpert()
    expert.reset(world)
    out = expert.act(world)
    assert out.info["emergency_stop"] and out.info["hazard"] and out.info["actor_id"] == world.actors().ids[0]
    assert out.target_speed == 0.0 and out.controls[1] == 1.0


# ---------------------------------------------------------------------------------------------- RoG


def test_rog_shifts_around_an_obstacle_that_braking_cannot_avoid():
    world = angled_obstacle_world()
    expert = RogExpert()
    expert.reset(world)
    plan = expert.plan(world)
    assert plan.emergency_stop
    replan = expert.expand(world, plan)
    assert replan.rttc < 1.5  # nominal braking runs into it
    assert replan.success is True and replan.offset_m > 0.0 and replan.v_target == 0.0
    assert replan.side == -1.0  # the car stands to the left of the lane centre: shift right
    collides, _, _ = first_collision(replan.rollout, expert.predicted_actors(plan), world.ego.LENGTH, world.ego.WIDTH, inflate_ego=False)
    assert not collides[0]
    out = expert.act(world)
    assert out.info["replan_success"] is True and out.info["replan_applied"] and out.info["offset_m"] == replan.offset_m
    assert out.controls[2] < -0.1  # steering right, away from the car
    assert out.temp[-1, 1] < -1.0  # the temporal plan moves right


def test_local_shift_works_around_where_nominal_braking_meets_the_actor():
    # App. D.3: the interval comes from the collision prediction at target speed zero, not from
    # PDM-Collision's no-brake forecast (both with PDM-Lite's inflated boxes, App. D.7)
    world = angled_obstacle_world()
    expert = RogExpert()
    expert.reset(world)
    plan = expert.plan(world)
    replan = expert.expand(world, plan)
    car = expert.predicted_actors(plan)
    collides, first, last, _ = collision_interval(replan.braking, car, world.ego.LENGTH, world.ego.WIDTH, inflate_ego=True)
    assert collides[0]
    project = plan.table.for_rows(np.zeros(2, dtype=np.int64)).project
    braking_meets, _ = project(as_complex(replan.braking.poses[0, [first[0], last[0]], :2]))
    no_brake_meets, _ = project(as_complex(plan.forecast.poses[0, list(plan.overlap_frames), :2]))
    half = 0.5 * (world.ego.LENGTH + 4.6)
    assert replan.shift_m[0] == pytest.approx(float(braking_meets[0]) - 5.0 - half, abs=1e-9)
    assert replan.shift_m[1] == pytest.approx(float(braking_meets[1]) + 2.0 + half, abs=1e-9)
    # the two forecasts meet the car at other places (by 0.16 and 0.36 m): the test tells them apart
    assert np.abs(no_brake_meets - braking_meets).min() > 0.1


def test_rog_tries_both_sides_of_an_actor_dead_ahead():
    # a box square across the middle lane, a car beside it on the left: the left shifts (tried first,
    # as much lane-valid room as the right) all collide, the right ones clear both
    b = straight_road(n_lanes=3)
    b.static(("a", "b", 1), START + 18.0, 0.0, 2.0, 1.0, label="box", heading_offset=np.radians(90))
    b.vehicle(("a", "b", 2), START + 2.0, 15.0, target_speed=15.0, lane_change=False)
    world = b.build(ego_lane_route(), 15.0, META)
    expert = RogExpert()
    expert.reset(world)
    plan = expert.plan(world)
    assert plan.emergency_stop
    cands, first_side, _ = expert.candidates(world, plan)
    assert first_side == 1.0 and set(cands.sides[1:].tolist()) == {1.0, -1.0}
    offsets = cands.offsets_m[1:]
    assert np.all(np.diff(offsets) >= 0.0) and cands.sides[1] == 1.0 and cands.sides[2] == -1.0  # offset, then side
    replan = expert.expand(world, plan)
    assert replan.success is True and replan.side == -1.0 and replan.offset_m >= 2.0


def test_a_held_replan_is_kept_until_its_shifted_segment_is_passed():
    world = angled_obstacle_world()
    expert = RogExpert()
    expert.reset(world)
    ends = []  # (route index of the path's start, end of the shifted segment on the nominal path [m])
    expand = expert.expand

    def recording(w, plan):
        replan = expand(w, plan)
        if replan.success:
            ends.append((plan.route_i0, replan.shift_m[1]))
        return replan

    expert.expand = recording
    held = False
    for _ in range(120):
        out = expert.act(world)
        if held and not out.info["holding"] and not out.info["emergency_stop"]:
            break
        held = held or out.info["holding"]
        world.step(out.controls)
    else:
        pytest.fail("the replanned path was never released")
    i0, s_to = ends[-1]
    # released where the shifted segment ends on the route, not where the (longer) shifted path's own
    # arc length reaches the nominal one's
    assert world.progress_s >= world.route.s[i0] + s_to - 0.2


def test_rog_without_expansion_brakes_and_only_reports():
    world = angled_obstacle_world()
    expert = RogExpert(expansion=False)
    expert.reset(world)
    out = expert.act(world)
    assert out.info["emergency_stop"] and out.info["replan_success"] is True and not out.info["replan_applied"]
    assert out.controls[1] == 1.0 and out.target_speed == 0.0
    assert abs(out.controls[2]) < 0.05  # keeps the lane


def test_rog_drives_around_the_obstacle_where_pdm_lite_hits_it():
    pdm_world, rog_world = angled_obstacle_world(), angled_obstacle_world()
    drive(pdm_world, PDMLiteExpert(), 60)
    drive(rog_world, RogExpert(), 60)
    assert any(e.type == "collision_static" for e in pdm_world.events)
    assert rog_world.events == []


def test_fov_alignment_ignores_an_actor_behind_the_ego():
    b = straight_road(limit=15.0)
    chaser = b.vehicle(("a", "b", 0), START - 8.0, 20.0, target_speed=20.0, lane_change=False)
    world = b.build(ego_lane_route(), 10.0, META)
    chaser.action = {"steering": 0.08, "acceleration": 0.0}  # swerving into the ego lane from behind
    privileged, aligned = RogExpert(fov_alignment=False), RogExpert()
    privileged.reset(world), aligned.reset(world)
    seen = privileged.act(world)
    unseen = aligned.act(world)
    assert seen.info["emergency_stop"] and seen.info["actor_id"] == chaser.actor_id and seen.info["actor_visible"] is False
    assert not unseen.info["emergency_stop"] and unseen.info["actor_id"] == -1
    # with a student that sees all around (its featurizer's field of view), so does the aligned expert
    from rogctl.core.sim.fov import FieldOfView

    all_round = RogExpert(fov=FieldOfView(fov_deg=359.0))
    all_round.reset(world)
    out = all_round.act(world)
    assert out.info["emergency_stop"] and out.info["actor_id"] == chaser.actor_id and out.info["actor_visible"] is True


def test_batched_candidate_evaluation_equals_a_per_candidate_loop():
    world = angled_obstacle_world()
    expert = RogExpert()
    expert.reset(world)
    plan = expert.plan(world)
    cands, _, _ = expert.candidates(world, plan)
    assert len(cands) == 16  # nominal braking + 15 lane-valid offsets (outside a junction: v_target = 0)
    actors = expert.predicted_actors(plan)
    args = (plan.ego, cands, 50, expert.state, expert.controller, actors, (world.ego.LENGTH, world.ego.WIDTH))
    batch = evaluate_candidates(*args)
    loop = evaluate_candidates_loop(*args)
    for name in ("poses", "speeds", "controls"):  # to the bit, NaN where a candidate stopped
        np.testing.assert_array_equal(getattr(batch[0], name), getattr(loop[0], name))
    for a, b in zip(batch[1:], loop[1:]):
        np.testing.assert_array_equal(a, b)
    collides, frame = batch[1], batch[2]
    assert collides[0] and not collides.all()  # braking collides, some shift does not
    # a colliding candidate is dropped at its first collision; nominal braking and the free ones go on
    rolled = ~np.isnan(batch[0].speeds)
    expected = np.where(collides & (np.arange(len(collides)) > 0), frame + 1, 50)
    assert (rolled.sum(1) == expected).all()


def test_lane_validity_rejects_shifts_off_the_road():
    world = angled_obstacle_world()
    expert = RogExpert()
    expert.reset(world)
    plan = expert.plan(world)
    weights = shift_weights(plan.cum, 10.0, 30.0, 2.0)
    offsets = expert.rog_config.offsets_m
    # the ego lane is the left one of two 4 m lanes: left of it is no road beyond 2.2 m
    left = lane_valid(world, plan.route_i0, local_shift(plan.path, weights, offsets, +1.0), weights, expert.rog_config)
    right = lane_valid(world, plan.route_i0, local_shift(plan.path, weights, offsets, -1.0), weights, expert.rog_config)
    np.testing.assert_array_equal(left, offsets <= 2.2 + 1e-9)
    assert right.all()


def test_the_responsible_actor_is_validated_against_even_when_it_follows():
    # near a lane change PDM-Collision may stop for a follower; the followers RoG otherwise leaves out
    # of its collision-free test must not include that one
    from dataclasses import replace

    world = angled_obstacle_world()
    expert = RogExpert()
    expert.reset(world)
    plan = expert.plan(world)
    o = plan.actor_index
    assert o >= 0
    trailing = np.ones(len(plan.actors), dtype=bool)  # every actor a follower, the responsible one too
    plan.where = replace(plan.where, trailing=trailing)
    kept = expert.predicted_actors(plan)
    assert list(kept.ids) == [plan.actors.ids[o]]


def test_the_diagnostic_checks_the_experts_own_plan_rollout():
    """App. D.1: the diagnostic executes PDM-Lite's plan with the controller-in-the-loop rollout — the
    expert's own rollout, which continues its PID windows (a fresh controller drives another path) —
    and checks it with PDM-Lite's inflation on both sides (App. D.7)."""
    from rogctl.core.diagnose import plan_collision
    from rogctl.core.rollout import actor_rollout, ego_rollout

    b = straight_road(limit=15.0)
    # a car parked 2.2 m beside the lane centre, ~37 m ahead when checked: the plan's true boxes pass
    # it, PDM-Lite's inflated ones (ego width × 1.2) overlap it
    b.static(("a", "b", 1), START + 55.0, 2.2, 4.6, 2.0, label="parked_car")
    world = b.build(ego_lane_route(), 14.2, META)  # near the limit: the throttle PID is not saturated
    expert = PDMLiteExpert()
    drive(world, expert, 25)
    ego, before = world.ego_state.copy(), expert.state
    out = expert.act(world)
    plan = out.info["plan_rollout"]
    path, target = out.info["nominal_path"], np.array([out.target_speed])
    own = ego_rollout(ego, path[None], target, plan.horizon, before, expert.controller)
    np.testing.assert_allclose(plan.poses, own.poses, atol=1e-9)
    fresh = ego_rollout(ego, path[None], target, plan.horizon)
    assert np.abs(fresh.poses[..., :2] - plan.poses[..., :2]).max() > 1e-3  # not the reset controller's rollout

    verdict = plan_collision(world, out)
    actors = actor_rollout(world.actors(), plan.horizon, ego[:2], ego_speed=float(ego[3]), near_lane_change=out.info["near_lane_change"])
    collides, frame, _ = first_collision(plan, actors, world.ego.LENGTH, world.ego.WIDTH, inflate_ego=True)
    assert verdict["collides"] and verdict["collision_frame"] == int(frame[0]) > 0
    plain = actor_rollout(world.actors(), plan.horizon, ego[:2], ego_speed=float(ego[3]), inflate=False)
    assert not first_collision(plan, plain, world.ego.LENGTH, world.ego.WIDTH, inflate_ego=False)[0][0]


@pytest.mark.parametrize("throttle_accel", [3.5, 1.0])
def test_the_experts_roll_out_the_worlds_own_ego_model(throttle_accel):
    """A profile may set the ego model (throttle_accel, drag): the plan's rollout is then that model's,
    so its first frame is where the world takes the ego with the expert's controls."""
    from dataclasses import replace

    from rogctl.core.kinematics import EGO_PARAMS
    from rogctl.core.sim.world import WorldConfig

    config = WorldConfig(ego=replace(EGO_PARAMS, throttle_accel=throttle_accel, drag=0.1))
    b = straight_road(limit=15.0)
    world = b.build(ego_lane_route(), 8.0, META, config)  # below the limit: the expert accelerates
    for expert in (PDMLiteExpert(), RogExpert()):
        expert.reset(world)
        out = expert.act(world)
        assert out.controls[0] > 0.5  # throttle: the model's throttle gain matters
        predicted = out.info["plan_rollout"].poses[0, 0]
        world.step(out.controls)
        np.testing.assert_allclose(predicted, world.ego_state[:3], atol=1e-6)


def test_rog_shifts_away_from_a_car_beside_it_in_the_lane_it_changes_into():
    # the route changes one lane right (y 8 → 4) while a car drives straight down that lane beside the
    # ego: across the lane it does not move at all, so the shift goes left, back into the ego's lane —
    # measured across the slanted lane-change path it seemed to move left, and every shift went right
    b = straight_road(n_lanes=3)
    b.vehicle(("a", "b", 1), START - 1.0, 13.5, target_speed=13.5, lane_change=False)
    legs = [RouteLeg(("a", "b", 2), START, START + 5.0), RouteLeg(("a", "b", 1), START + 45.0, START + 200.0)]
    world = b.build(legs, 15.0, META)
    expert = RogExpert(fov_alignment=False)  # the car is beside the ego, outside the student's view
    expert.reset(world)
    for _ in range(40):
        plan = expert.plan(world)
        if plan.emergency_stop:
            break
        world.step(expert.act(world).controls)
    assert plan.emergency_stop and plan.near_lane_change and plan.actor_id == world.actors().ids[0]
    replan = expert.expand(world, plan)
    assert replan.side == 1.0
    assert replan.success is True and replan.offset_m > 0.0
    drive(world, expert, 200)
    assert world.rc_pct > 60.0 and not [e for e in world.events if e.type.startswith("collision")]
