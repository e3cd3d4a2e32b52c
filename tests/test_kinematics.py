"""Kinematics properties (DESIGN §4): braking distance, heading, batching, non-negative speed."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rogctl.core.kinematics import EGO_PARAMS, actor_step, actor_steps, ego_step

speeds = st.floats(0.5, 35.0)
angles = st.floats(-np.pi, np.pi)
unit = st.floats(0.0, 1.0)


@given(v=speeds, yaw=angles)
@settings(max_examples=60, deadline=None)
def test_full_braking_stops_within_analytic_distance(v, yaw):
    state = np.array([0.0, 0.0, yaw, v])
    brake = np.array([0.0, 1.0, 0.0])
    for _ in range(int(v / 4.0 / 0.05) + 40):
        state = ego_step(state, brake)
    expected = v**2 / (2 * -EGO_PARAMS.brake_accel)
    assert state[3] == 0.0
    assert np.hypot(state[0], state[1]) == pytest.approx(expected, rel=0.02)


@given(v=speeds, yaw=angles, throttle=unit, brake=unit)
@settings(max_examples=60, deadline=None)
def test_zero_steer_keeps_heading(v, yaw, throttle, brake):
    state = np.array([1.0, -2.0, yaw, v])
    for _ in range(20):
        state = ego_step(state, np.array([throttle, brake, 0.0]))
    assert state[2] == pytest.approx(yaw, abs=1e-12)


@pytest.mark.parametrize("shape", [(), (1,), (7,), (3, 5)])
def test_batch_equals_single_calls(shape):
    rng = np.random.default_rng(0)
    states = np.concatenate([rng.normal(0, 10, shape + (2,)), rng.uniform(-3, 3, shape + (1,)), rng.uniform(0, 30, shape + (1,))], -1)
    controls = np.concatenate([rng.uniform(0, 1, shape + (2,)), rng.uniform(-1, 1, shape + (1,))], -1)
    batch = ego_step(states, controls)
    assert batch.shape == shape + (4,)
    flat_s, flat_c = states.reshape(-1, 4), controls.reshape(-1, 3)
    singles = np.array([ego_step(s, c) for s, c in zip(flat_s, flat_c)]).reshape(shape + (4,))
    np.testing.assert_array_equal(batch, singles)


def test_empty_batch():
    assert ego_step(np.zeros((0, 4)), np.zeros((0, 3))).shape == (0, 4)


@given(v=st.floats(0.0, 35.0), throttle=unit, brake=unit, steer=st.floats(-1, 1))
@settings(max_examples=80, deadline=None)
def test_speed_never_negative(v, throttle, brake, steer):
    state = np.array([0.0, 0.0, 0.0, v])
    for _ in range(30):
        state = ego_step(state, np.array([throttle, brake, steer]))
        assert state[3] >= 0.0


def test_positive_steer_turns_left():
    state = np.array([0.0, 0.0, 0.0, 10.0])
    for _ in range(20):
        state = ego_step(state, np.array([0.0, 0.0, 0.5]))
    assert state[2] > 0.1 and state[1] > 0.0


@given(v=st.floats(0.0, 30.0), accel=st.floats(-8, 3), steering=st.floats(-0.5, 0.5))
@settings(max_examples=60, deadline=None)
def test_actor_step_matches_highway_env_vehicle(v, accel, steering):
    """Our vectorized actor model is highway-env's Vehicle.step, in its order of operations (speed floored at 0)."""
    from highway_env.vehicle.kinematics import Vehicle

    veh = Vehicle(None, [0.0, 0.0], 0.3, v)
    veh.act({"acceleration": accel, "steering": steering})
    veh.step(0.05)
    ours = actor_step(np.array([0.0, 0.0, 0.3, v]), accel, steering, Vehicle.LENGTH)
    # to the bit on this project's machines; 1e-12: numpy's SIMD tan/arctan may round otherwise elsewhere
    np.testing.assert_allclose(ours, [*veh.position, veh.heading, max(0.0, veh.speed)], rtol=0, atol=1e-12)


@given(
    v=st.floats(0.0, 30.0), accel=st.floats(-8, 3), steering=st.floats(-0.5, 0.5),
    yaw=st.floats(-np.pi, np.pi), steps=st.integers(1, 60),
)
@settings(max_examples=60, deadline=None)
def test_actor_steps_is_the_frame_by_frame_recursion(v, accel, steering, yaw, steps):
    """All frames at once (running sums) equal ``steps`` single frames to the last bit, stops included."""
    state = np.array([[3.0, -2.0, yaw, v]])
    many = actor_steps(state, [accel], [steering], [4.5], steps)
    s = state[0]
    for k in range(steps):
        s = actor_step(s, accel, steering, 4.5)
        np.testing.assert_array_equal(many[0, k], s)
    assert (many[0, :, 3] >= 0.0).all()


@given(
    x=st.floats(-500.0, 500.0), y=st.floats(-500.0, 500.0), yaw=st.floats(-np.pi, np.pi), v=st.floats(0.0, 30.0),
    accel=st.floats(-8, 3), steering=st.floats(-0.5, 0.5), length=st.floats(3.0, 12.0),
)
@settings(max_examples=80, deadline=None)
def test_the_worlds_scalar_actor_step_is_actor_steps_to_the_bit(x, y, yaw, v, accel, steering, length):
    """One bicycle model: the world's per-vehicle float step (actor_bicycle_step) and the forecasts'
    vectorized actor_steps give the same numbers (speed floored at 0 by both callers): to the bit here,
    to 1e-12 where numpy's SIMD tan/arctan round otherwise than math's."""
    from rogctl.core.kinematics import actor_bicycle_step

    one = actor_bicycle_step(x, y, yaw, v, accel, steering, length)
    many = actor_steps(np.array([[x, y, yaw, v]]), [accel], [steering], [length], 1)[0, 0]
    np.testing.assert_allclose(many, [one[0], one[1], one[2], max(0.0, one[3])], rtol=0, atol=1e-12)
