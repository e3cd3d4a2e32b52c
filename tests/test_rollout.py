"""Alg. 1 rollouts, the actor forecast and the batched collision check (DESIGN §6). The separating-axis
test itself is pinned to shapely in ``test_geometry.py``."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from rogctl.core.control import DrivingController
from rogctl.core.geometry import PathTable, arc_length, boxes_overlap, make_boxes
from rogctl.core.kinematics import EGO_PARAMS, actor_step, ego_speed_step, ego_step
from rogctl.core.rollout import (
    ActorRollout,
    EgoRollout,
    actor_rollout,
    collision_interval,
    collision_table,
    ego_inflation,
    ego_rollout,
    first_collision,
    forecast_actor_states,
    rollout_to_collision,
)
from rogctl.core.sim.actors import ActorArrays, ActorKind
from rogctl.core.sim.scenarios import build_scenario

L, W = EGO_PARAMS.length, EGO_PARAMS.width
BRAKE = -EGO_PARAMS.brake_accel  # full-brake deceleration [m/s²]


def straight(length_m=120.0, y=0.0, spacing=0.1):
    x = np.arange(-5.0, length_m, spacing)
    return np.stack([x, np.full_like(x, y)], -1)


def curved(radius=30.0, spacing=0.1, arc_m=90.0):
    phi = np.arange(0.0, arc_m, spacing) / radius
    return np.stack([radius * np.sin(phi), radius * (1 - np.cos(phi))], -1)


def reference_rollout(state, paths, v_targets, horizon, cs, controller, allow_brake=True):
    """DrivingController.controls + ego_step frame by frame: what the sim does."""
    B = len(paths)
    ego = np.repeat(np.asarray(state, float)[None], B, 0)
    cs = cs.take(np.zeros(B, dtype=int))
    out = []
    for _ in range(horizon):
        u, cs = controller.controls(ego, paths, np.asarray(v_targets, float), cs)
        u[:, 1] *= np.asarray(allow_brake, float)
        ego = ego_step(ego, u)
        out.append(ego)
    return np.stack(out, 1)


def warm_state(controller, state, path, v_target, frames=7):
    """A controller state with history (non-zero PID windows, part-filled lateral and longitudinal)."""
    cs = controller.initial_state(1)
    for _ in range(frames):
        _, cs = controller.controls(state[None], path[None], np.array([v_target]), cs)
    return cs


# ------------------------------------------------------------------------------------ ego rollout


@pytest.mark.parametrize("scenario,v_target", [("cut_in", 25.0), ("cut_in", 8.0), ("junction_turn", 6.0), ("roundabout", 0.0)])
def test_rollout_of_sim_controls_reproduces_sim_ego(scenario, v_target):
    world = build_scenario(scenario, 0)
    controller = DrivingController()
    route = world.route
    path = route.window(0.0, 140.0)
    cum = arc_length(path)
    cs = warm_state(controller, world.ego_state, path, v_target)
    start, start_cs = world.ego_state.copy(), cs
    sim = []
    for _ in range(60):
        u, cs = controller.controls(world.ego_state[None], path[None], np.array([v_target]), cs, cum=cum[None])
        world.step(u[0])
        sim.append(world.ego_state.copy())
    sim = np.array(sim)
    roll = ego_rollout(start, path[None], v_target, 60, start_cs, controller)
    assert np.abs(roll.poses[0, :, :2] - sim[:, :2]).max() < 1e-6
    assert np.abs(roll.poses[0, :, 2] - sim[:, 2]).max() < 1e-6
    assert np.abs(roll.speeds[0] - sim[:, 3]).max() < 1e-6


@pytest.mark.parametrize("allow_brake", [True, False])
def test_rollout_equals_controller_and_ego_step_on_a_batch(allow_brake):
    controller = DrivingController()
    base = curved()
    offsets = np.linspace(-2.5, 2.5, 7)
    paths = base[None] + offsets[:, None, None] * np.array([0.0, 1.0])
    v_targets = np.array([0.0, 3.0, 8.0, 12.0, 20.0, 0.5, 15.0])
    state = np.array([0.3, 0.4, 0.05, 11.0])
    cs = warm_state(controller, state, base, 12.0)
    ref = reference_rollout(state, paths, v_targets, 50, cs, controller, allow_brake)
    roll = ego_rollout(state, paths, v_targets, 50, cs, controller, allow_brake=allow_brake)
    np.testing.assert_allclose(roll.poses, ref[..., :3], atol=1e-9)
    np.testing.assert_allclose(roll.speeds, ref[..., 3], atol=1e-9)


def rog_candidates_scene():
    """benchmarks/rollout.py's scene: ego at 15 m/s, a crashed car across its lane 18 m ahead, 29 cars
    around; RoG with junction speed factors has 46 candidates, Local-Shifts of up to 3 m."""
    from rogctl.core.expert import RogConfig, RogExpert
    from rogctl.core.sim import networks
    from rogctl.core.sim.route import RouteLeg
    from rogctl.core.sim.scenarios import SceneBuilder, Variant
    from rogctl.core.sim.world import SceneMeta

    net, junction = networks.straight_road(4, 600.0, 4.0, 15.0)
    b = SceneBuilder(net, junction, 0, Variant())
    b.static(("a", "b", 2), 118.0, 1.0, 4.6, 2.0, label="crashed_car", heading_offset=np.radians(45))
    rng = np.random.default_rng(0)
    slots = [(lane, s) for lane in (0, 1, 3) for s in np.arange(-45.0, 46.0, 10.0)] + [(2, -40.0), (2, -25.0), (2, 45.0)]
    for lane, s in slots[:29]:
        b.vehicle(("a", "b", lane), 100.0 + s + rng.uniform(-1.0, 1.0), float(rng.uniform(12.0, 16.0)), lane_change=False)
    world = b.build([RouteLeg(("a", "b", 2), 100.0, 300.0)], 15.0, SceneMeta("bench", "base", 0, "-"))
    expert = RogExpert(fov_alignment=False, rog_config=RogConfig(speed_factors=(0.5, 0.25, 0.0)))
    expert.reset(world)
    plan = expert.plan(world)
    cands, _, _ = expert.candidates(world, plan)
    return expert, plan, cands


def test_rollout_equals_controller_on_every_rog_candidate():
    """Off a sharply shifted path the closest point runs ahead faster than the ego moves (15 segments in
    one frame here); the rollout's search slides after it and matches the controller's global search —
    to the bit, except where ``ego_rollout`` says it cannot: the ego here starts inside the shift's
    2 m ease-in, and behind a ramp of more than ~2.5 m its far side comes as close as its near side,
    so the controller's projection jumps ahead and the rollout's follows a few frames later."""
    expert, plan, cands = rog_candidates_scene()
    H = expert.config.plan_horizon
    paths = cands.paths[cands.path_index]
    ref = reference_rollout(plan.ego, paths, cands.v_targets, H, expert.state, expert.controller)
    roll = ego_rollout(plan.ego, cands.paths, cands.v_targets, H, expert.state, expert.controller, path_index=cands.path_index)
    assert len(cands) == 46 and cands.offsets_m.max() >= 2.5
    np.testing.assert_allclose(roll.speeds, ref[..., 3], atol=1e-9)
    exact = cands.offsets_m <= 2.5
    np.testing.assert_allclose(roll.poses[exact], ref[exact, :, :3], atol=1e-9)
    assert np.abs(roll.poses[~exact, :, :2] - ref[~exact, :, :2]).max() < 0.15  # the documented ≤ ~0.1 m


def test_speed_model_on_floats_equals_the_array_code():
    """``speed_step`` is compiled once for the rollout's per-vehicle floats and once for the sim's arrays:
    identical numbers, frame by frame, under the longitudinal controller's own commands."""
    lon = DrivingController().longitudinal
    speeds, targets = np.array([0.0, 3.0, 9.0, 14.0, 30.0]), np.array([0.0, 8.0, 9.0, 2.0, 31.0])
    state = lon.initial_state(5)
    v, vf = speeds.copy(), speeds.tolist()
    for _ in range(40):
        throttle, brake, state = lon(v, targets, state, 1e-3)
        v, distance = ego_speed_step(v, throttle, brake)
        for i in range(5):
            vf[i], d_i = ego_speed_step(vf[i], float(throttle[i]), float(brake[i]))
            assert (vf[i], d_i) == (v[i], distance[i])


def test_batch_of_candidates_equals_single_rollouts():
    controller = DrivingController()
    rng = np.random.default_rng(0)
    base = straight()
    paths = base[None] + rng.uniform(-3, 3, (9, 1, 1)) * np.array([0.0, 1.0]) * np.clip(base[None, :, :1] / 20.0, 0, 1)
    v_targets = rng.uniform(0.0, 20.0, 9)
    v_targets[:3] = 0.0
    state = np.array([0.0, 0.0, 0.0, 14.0])
    cs = warm_state(controller, state, base, 14.0)
    batch = ego_rollout(state, paths, v_targets, 50, cs, controller)
    for b in range(9):
        one = ego_rollout(state, paths[b : b + 1], v_targets[b : b + 1], 50, cs, controller)
        np.testing.assert_allclose(batch.poses[b], one.poses[0], atol=1e-9)
        np.testing.assert_allclose(batch.controls[b], one.controls[0], atol=1e-9)


@pytest.mark.parametrize("speed,v_target", [(10.0, 12.0), (10.0, 10.0), (14.0, 8.0), (3.0, 0.0)])
def test_brake_modes_at_one_target_equal_their_own_rollouts(speed, v_target):
    """PDM-Lite's rows — throttle-only forecast and plan at the same target — share a speed profile
    only where the brake rule never fires (cruising, accelerating); an ego too fast for the target (or
    a stop) brakes in one row and not in the other. Each row equals its own one-row rollout exactly."""
    controller = DrivingController()
    state = np.array([0.0, 0.3, 0.02, speed])
    cs = warm_state(controller, state, straight(), speed)
    both = ego_rollout(state, straight()[None], np.array([v_target, v_target]), 50, cs, controller,
                       allow_brake=np.array([False, True]), path_index=np.zeros(2, dtype=np.int64))
    for row, allow in enumerate((False, True)):
        one = ego_rollout(state, straight()[None], np.array([v_target]), 50, cs, controller, allow_brake=allow)
        for name in ("poses", "speeds", "controls"):
            assert np.array_equal(getattr(both, name)[row], getattr(one, name)[0]), (row, name)
    braked = bool(both.controls[1, :, 1].any())
    assert braked == (speed > 1.1 * v_target) and not both.controls[0, :, 1].any()
    assert np.array_equal(both.poses[0], both.poses[1]) == (not braked)


@settings(max_examples=60, deadline=None)
@given(
    speed=st.floats(0.0, 20.0),
    start_y=st.floats(-1.0, 1.0),
    history=st.sampled_from([0, 1, 4, 7, 25]),  # PID windows empty, part-filled (6 lateral, 20 longitudinal), full
    rows=st.lists(st.tuples(st.integers(0, 2), st.sampled_from([0.0, 0.25, 0.5, 1.0, 1.3]), st.booleans()), min_size=1, max_size=10),
)
@example(speed=14.0, start_y=0.5, history=0, rows=[(0, 0.5, True), (0, 0.25, True), (0, 0.0, True), (0, 1.0, False), (0, 1.0, True), (1, 0.5, False)])
def test_candidates_that_share_a_path_equal_their_own_rollouts_to_the_bit(speed, start_y, history, rows):
    """Candidates on one path whose target speeds ask the same of the controller for a while (all brake,
    or all far below their targets) are driven once for those frames and go on from there
    (``rollout._rollout_rows``): every row still equals its own one-row rollout to the last bit — with
    brakes allowed or not, from a controller with any history (``history`` frames: windows part-filled
    or full), whatever the order of the rows."""
    controller = DrivingController()
    paths = np.stack([p[:900] for p in (straight(), curved(), straight(y=1.5))])
    index = np.array([r[0] for r in rows])
    v_targets = np.array([f * speed for _, f, _ in rows])
    allow = np.array([r[2] for r in rows])
    state = np.array([0.0, start_y, 0.0, speed])
    cs = warm_state(controller, state, paths[0], speed, frames=history)
    batch = ego_rollout(state, paths, v_targets, 50, cs, controller, allow_brake=allow, path_index=index)
    for b in range(len(rows)):
        one = ego_rollout(state, paths[index[b]][None], v_targets[b : b + 1], 50, cs, controller, allow_brake=allow[b])
        for name in ("poses", "speeds", "controls"):
            assert np.array_equal(getattr(batch, name)[b], getattr(one, name)[0]), (b, name)


def _still_boxes(xs, ys, yaws, horizon):
    """Static actors ``(N, H, 5)`` at (x, y, yaw), 4.6 m × 2 m."""
    boxes = np.zeros((len(xs), horizon, 5))
    boxes[:] = np.stack([xs, ys, np.full(len(xs), 4.6), np.full(len(xs), 2.0), yaws], -1)[:, None]
    return ActorRollout(boxes, np.arange(100, 100 + len(xs)), np.zeros(len(xs), np.int8), np.zeros((len(xs), horizon)))


@settings(max_examples=60, deadline=None)
@given(
    speed=st.floats(2.0, 20.0),
    history=st.sampled_from([0, 4, 25]),
    rows=st.lists(st.tuples(st.integers(0, 2), st.sampled_from([0.0, 0.25, 0.5, 1.0]), st.booleans(), st.booleans()), min_size=1, max_size=10),
    actors=st.lists(st.tuples(st.floats(4.0, 60.0), st.floats(-3.0, 4.5), st.floats(-1.6, 1.6)), max_size=6),
    inflate_ego=st.booleans(),
)
@example(speed=14.0, history=0, rows=[(0, 0.5, True, False), (0, 0.25, True, True), (0, 0.0, True, False), (0, 0.0, True, True), (1, 0.5, True, False)],
         actors=[(18.0, 0.0, 0.0)], inflate_ego=False)  # fmt: skip
def test_rollout_to_collision_equals_rollout_then_first_collision(speed, history, rows, actors, inflate_ego):
    """The fused rollout-and-check (Alg. 2's candidate evaluation) gives what :func:`ego_rollout` followed
    by :func:`first_collision` gives, to the bit: the same first collisions, the same frames up to them
    — all frames of a ``keep`` row — and NaN after them in the others, whichever siblings share frames
    (one that stops hands its collision on, one that keeps going continues past it)."""
    controller = DrivingController()
    paths = np.stack([p[:900] for p in (straight(), curved(), straight(y=1.5))])
    index = np.array([r[0] for r in rows])
    v_targets = np.array([f * speed for _, f, _, _ in rows])
    allow, keep = np.array([r[2] for r in rows]), np.array([r[3] for r in rows])
    state = np.array([0.0, 0.2, 0.0, speed])
    cs = warm_state(controller, state, paths[0], speed, frames=history)
    forecast = _still_boxes(*(np.array([a[i] for a in actors]) for i in range(3)), 50)
    full = ego_rollout(state, paths, v_targets, 50, cs, controller, allow_brake=allow, path_index=index)
    expected = first_collision(full, forecast, L, W, inflate_ego)
    fused, *got = rollout_to_collision(state, paths, v_targets, 50, forecast, L, W, inflate_ego, cs, controller,
                                       keep=keep, allow_brake=allow, path_index=index)  # fmt: skip
    for a, b in zip(got, expected):
        assert np.array_equal(a, b)
    for b in range(len(rows)):
        n = 50 if keep[b] or not expected[0][b] else expected[1][b] + 1
        for name in ("poses", "speeds", "controls"):
            assert np.array_equal(getattr(fused, name)[b, :n], getattr(full, name)[b, :n]), (b, name)
            assert np.isnan(getattr(fused, name)[b, n:]).all(), (b, name)


def test_shared_paths_equal_repeated_paths():
    paths = np.stack([p[:900] for p in (straight(), curved(), straight(y=1.5))])
    index = np.array([0, 1, 2, 0, 1, 2])
    v = np.array([10.0, 10.0, 10.0, 0.0, 0.0, 5.0])
    state = np.array([0.0, 0.2, 0.0, 10.0])
    shared = ego_rollout(state, paths, v, 40, path_index=index)
    repeated = ego_rollout(state, paths[index], v, 40)
    np.testing.assert_allclose(shared.poses, repeated.poses, atol=1e-12)


def test_a_tabulated_path_rolls_out_and_steers_like_its_points():
    """One PathTable per frame — the experts' plan — gives the rollouts and the deployed controller's
    controls exactly what the raw path gives, whichever uses the table first."""
    controller = DrivingController()
    path = curved()[:900]
    state = np.array([0.0, 0.2, 0.0, 10.0])
    v, index = np.array([10.0, 10.0, 0.0]), np.zeros(3, dtype=np.int64)
    cs = controller.initial_state(1)
    raw = ego_rollout(state, path[None], v, 50, path_index=index)
    u_raw, _ = controller.controls(state[None], path[None], np.array([10.0]), cs)
    for rollout_first in (True, False):
        table = PathTable(path[None])
        if not rollout_first:
            u, _ = controller.controls(state[None], table, np.array([10.0]), cs)
        tab = ego_rollout(state, table, v, 50, path_index=index)
        if rollout_first:
            u, _ = controller.controls(state[None], table, np.array([10.0]), cs)
        np.testing.assert_array_equal(u, u_raw)
        for name in ("poses", "speeds", "controls"):
            np.testing.assert_array_equal(getattr(tab, name), getattr(raw, name))


@pytest.mark.parametrize("speed", [5.0, 10.0, 15.0, 20.0])
@pytest.mark.parametrize("margin_m", [-0.3, 0.3])
def test_nominal_braking_hits_stopped_car_exactly_when_braking_distance_exceeds_gap(speed, margin_m):
    braking_m = speed**2 / (2.0 * BRAKE)  # ego_step integrates a full stop exactly
    gap_m = braking_m + margin_m  # ego front → car rear
    car_length = 4.6
    x_car = L / 2 + gap_m + car_length / 2
    actors = ActorArrays(
        ids=np.array([7]), kind=np.array([ActorKind.VEHICLE], np.int8), boxes=np.array([[x_car, 0.0, car_length, 2.0, 0.0]]),
        speed=np.zeros(1), accel=np.zeros(1), steering=np.zeros(1), lane_changing=np.zeros(1, bool),
    )
    horizon = int(np.ceil(speed / BRAKE / 0.05)) + 10
    roll = ego_rollout(np.array([0.0, 0.0, 0.0, speed]), straight(150.0)[None], 0.0, horizon)
    assert np.all(roll.controls[0, :, 1] == 1.0)
    forecast = actor_rollout(actors, horizon)
    collides, frame, actor = first_collision(roll, forecast, L, W, inflate_ego=False)
    stop_x = roll.poses[0, -1, 0]
    assert stop_x == pytest.approx(braking_m, abs=0.01)
    assert bool(collides[0]) == (margin_m < 0)
    assert actor[0] == (7 if margin_m < 0 else -1)


def test_throttle_only_forecast_never_brakes():
    roll = ego_rollout(np.array([0.0, 0.0, 0.0, 15.0]), straight()[None], 0.0, 40, allow_brake=False)
    assert np.all(roll.controls[0, :, 1] == 0.0) and np.all(roll.controls[0, :, 0] == 0.0)
    # coasting on drag only: v' = -drag·v
    assert roll.speeds[0, -1] == pytest.approx(15.0 * (1 - EGO_PARAMS.drag * 0.05) ** 40, rel=1e-9)


def test_two_point_path():
    path = np.array([[[0.0, 0.0], [50.0, 0.0]]])
    roll = ego_rollout(np.array([1.0, 0.5, 0.0, 8.0]), path, 8.0, 30)
    ref = reference_rollout(np.array([1.0, 0.5, 0.0, 8.0]), path, [8.0], 30, DrivingController().initial_state(1), DrivingController())
    np.testing.assert_allclose(roll.poses, ref[..., :3], atol=1e-9)


@pytest.mark.parametrize("batch", [0, 1, 5])
def test_rollout_shapes(batch):
    paths = np.repeat(straight()[None], batch, 0)
    roll = ego_rollout(np.array([0.0, 0.0, 0.0, 5.0]), paths, np.full(batch, 5.0), 12)
    assert roll.poses.shape == (batch, 12, 3) and roll.speeds.shape == (batch, 12) and roll.controls.shape == (batch, 12, 3)


# ----------------------------------------------------------------------------------- actor rollout


def actor_arrays(rows, kind=None, lane_changing=None):
    """rows: (x, y, length, width, yaw, speed, accel, steering)."""
    r = np.asarray(rows, dtype=np.float64).reshape(-1, 8)
    n = len(r)
    return ActorArrays(
        ids=np.arange(10, 10 + n), kind=np.asarray(kind if kind is not None else [ActorKind.VEHICLE] * n, np.int8),
        boxes=make_boxes(r[:, :2], r[:, 4], r[:, 2], r[:, 3]), speed=r[:, 5], accel=r[:, 6], steering=r[:, 7],
        lane_changing=np.asarray(lane_changing if lane_changing is not None else [False] * n, bool),
    )


def test_vehicles_keep_last_steering_and_acceleration():
    a = actor_arrays([(0, 0, 5, 2, 0.3, 10, -2.0, 0.05), (20, 4, 4, 2, 0.0, 5, 1.0, -0.1)])
    states = forecast_actor_states(a, 30)
    s = a.state
    for k in range(30):
        s = actor_step(s, a.accel, a.steering, a.boxes[:, 2])
        np.testing.assert_array_equal(states[:, k], s)  # running sums are the recursion to the last bit


def test_static_objects_stay_and_crossing_objects_keep_velocity():
    a = actor_arrays([(10, 0, 4.5, 2, 0.2, 0, 0, 0), (5, -3, 0.8, 0.8, np.pi / 2, 1.5, 0, 0)], kind=[ActorKind.STATIC, ActorKind.PEDESTRIAN])
    states = forecast_actor_states(a, 20)
    np.testing.assert_allclose(states[0, :, :2], np.tile([10.0, 0.0], (20, 1)))
    t = 0.05 * np.arange(1, 21)
    np.testing.assert_allclose(states[1, :, 1], -3.0 + 1.5 * t, atol=1e-12)
    np.testing.assert_allclose(states[1, :, 0], 5.0, atol=1e-12)


def test_actor_rollout_keeps_only_actors_within_radius():
    a = actor_arrays([(10, 0, 5, 2, 0, 5, 0, 0), (70, 0, 5, 2, 0, 5, 0, 0)])
    assert list(actor_rollout(a, 10, ego_xy=np.zeros(2), radius_m=50.0).ids) == [10]
    # a fast ego reaches farther within the horizon
    assert list(actor_rollout(a, 40, ego_xy=np.zeros(2), radius_m=50.0, ego_speed=15.0).ids) == [10, 11]


def test_forecast_boxes_inflate_as_pdm_lite():
    a = actor_arrays([(0, 0, 5, 2, 0, 10, 0, 0), (0, 10, 5, 2, 0, 10, 0, 0), (0, 20, 5, 2, 0, 0.5, 0, 0), (0, 30, 0.8, 0.8, 0, 1.5, 0, 0)],
                     kind=[ActorKind.VEHICLE] * 3 + [ActorKind.PEDESTRIAN], lane_changing=[False, True, False, False])
    boxes = actor_rollout(a, 40).boxes
    i = np.arange(40) / 40
    np.testing.assert_allclose(boxes[0, :, 2], 5 * 1.2)
    np.testing.assert_allclose(boxes[1, :, 2], 5 * 2.0)  # lane change: 2.0 instead of 1.2
    np.testing.assert_allclose(boxes[0, :, 3], 2 * np.maximum(1.0, 1.3 * i))
    np.testing.assert_allclose(boxes[2, :, 2:4], np.tile([5, 2], (40, 1)))  # slower than 1 m/s: true size
    np.testing.assert_allclose(boxes[3, :, 2:4], 3.0)  # PDM-Lite walkers: at least 3 m × 3 m
    assert ego_inflation(4.9) == (1.0, 1.0) and ego_inflation(5.0) == (1.3, 1.2)
    assert np.all(actor_rollout(a, 40, inflate=False).boxes[0, :, 2:4] == [5, 2])


# --------------------------------------------------------------------------------- collision check


def test_collision_table_equals_brute_force_over_every_triple():
    rng = np.random.default_rng(3)
    B, H, N = 5, 30, 8
    poses = np.cumsum(np.concatenate([rng.uniform(0, 1, (B, H, 1)), rng.uniform(-0.2, 0.2, (B, H, 1)), rng.uniform(-0.05, 0.05, (B, H, 1))], -1), 1)
    ego = EgoRollout(poses, np.full((B, H), 10.0), np.zeros((B, H, 3)), np.array([0, 0, 0, 10.0]))
    boxes = np.concatenate([rng.uniform(0, 30, (N, H, 1)), rng.uniform(-3, 3, (N, H, 1)), rng.uniform(1, 5, (N, H, 2)), rng.uniform(-3, 3, (N, H, 1))], -1)
    actors = ActorRollout(boxes, np.arange(N), np.zeros(N, np.int8), np.zeros((N, H)))
    first, last = collision_table(ego, actors, L, W, inflate_ego=True)
    ego_boxes = make_boxes(poses[..., :2], poses[..., 2], L * 1.3, W * 1.2)  # 10 m/s: inflated
    hit = boxes_overlap(ego_boxes[:, :, None], boxes.transpose(1, 0, 2)[None])  # (B, H, N)
    frames = np.arange(H)[None, :, None]
    expect_first = np.where(hit.any(1), np.where(hit, frames, H).min(1), -1)
    expect_last = np.where(hit.any(1), np.where(hit, frames, -1).max(1), -1)
    assert hit.any()
    np.testing.assert_array_equal(first, expect_first)
    np.testing.assert_array_equal(last, expect_last)


def test_collision_table_counts_boxes_touching_corner_to_corner():
    """Corner contact puts the centres exactly a sum of half-diagonals apart: the bounding-circle
    filters must let the pair through to the separating-axis test, which calls it touching."""
    H = 3
    ego = EgoRollout(np.zeros((2, H, 3)), np.zeros((2, H)), np.zeros((2, H, 3)), np.zeros(4))
    ego.poses[1, :, 1] = 50.0  # a second candidate far away: the per-frame filter keeps the pair anyway
    corner = np.array([L, W])  # the actor, same size, diagonally offset by one box at frame 1 only
    boxes = np.zeros((1, H, 5))
    boxes[0, :, 2:4] = [L, W]
    boxes[0, :, :2] = [corner * 3.0, corner, corner * 3.0]
    actors = ActorRollout(boxes, np.array([7]), np.zeros(1, np.int8), np.zeros((1, H)))
    first, last = collision_table(ego, actors, L, W, inflate_ego=False)
    assert bool(boxes_overlap(make_boxes(np.zeros(2), 0.0, L, W), boxes[0, 1]))
    np.testing.assert_array_equal(first, [[1], [-1]])
    np.testing.assert_array_equal(last, [[1], [-1]])


def constructed_rollouts():
    """Two candidates along +x at 10 m/s (frame k at x = 0.5·(k+1)), the second 3.5 m to the left."""
    H = 40
    x = 0.5 * np.arange(1, H + 1)
    poses = np.zeros((2, H, 3))
    poses[:, :, 0] = x
    poses[1, :, 1] = 3.5
    ego = EgoRollout(poses, np.full((2, H), 10.0), np.zeros((2, H, 3)), np.array([0, 0, 0, 10.0]))
    # actor 1: static, its rear at x = 12 on the first candidate's line; actor 2: static on the second,
    # rear at x = 15; actor 3: far away.
    boxes = np.zeros((3, H, 5))
    boxes[0] = [14.0, 0.0, 4.0, 2.0, 0.0]
    boxes[1] = [17.0, 3.5, 4.0, 2.0, 0.0]
    boxes[2] = [100.0, 50.0, 4.0, 2.0, 0.0]
    actors = ActorRollout(boxes, np.array([101, 102, 103]), np.zeros(3, np.int8), np.zeros((3, H)))
    return ego, actors


def test_first_collision_frame_and_actor_on_a_constructed_case():
    ego, actors = constructed_rollouts()
    collides, frame, actor = first_collision(ego, actors, L, W, inflate_ego=False)
    # ego front = x + 2.45 reaches the rear at x = 12 when x ≥ 9.55 → frame k with 0.5(k+1) ≥ 9.55 → k = 19
    # second candidate: 0.5(k+1) ≥ 12.55 → k = 25
    assert collides.tolist() == [True, True]
    assert frame.tolist() == [19, 25]
    assert actor.tolist() == [101, 102]
    _, first, last, _ = collision_interval(ego, actors, L, W, inflate_ego=False)
    # the overlap lasts until the ego rear passes the actor front (x = 16; x = 19)
    assert first.tolist() == [19, 25] and last.tolist() == [35, 39]  # 0.5(k+1) − 2.45 ≤ 16 → k = 35; k = 41 > H
    table_first, _ = collision_table(ego, actors, L, W, inflate_ego=False)
    assert table_first.tolist() == [[19, -1, -1], [-1, 25, -1]]


def test_inflated_ego_collides_earlier():
    ego, actors = constructed_rollouts()
    _, frame, _ = first_collision(ego, actors, L, W, inflate_ego=True)
    # ×1.3 length at 10 m/s: front = x + 3.185 → 0.5(k+1) ≥ 8.815 → k = 17
    assert frame.tolist() == [17, 23]


def test_no_actors_no_collision():
    ego, _ = constructed_rollouts()
    collides, frame, actor = first_collision(ego, ActorRollout.empty(40), L, W, inflate_ego=True)
    assert not collides.any() and frame.tolist() == [-1, -1] and actor.tolist() == [-1, -1]
    empty = actor_rollout(ActorArrays.empty(), 40, ego_xy=np.zeros(2))
    assert len(empty) == 0 and empty.boxes.shape == (0, 40, 5)
