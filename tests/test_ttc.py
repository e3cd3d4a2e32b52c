"""R-TTC and nuPlan's constant-velocity TTC on cases with a known answer (DESIGN §6)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rogctl.core.geometry import Box, boxes_overlap, make_boxes, wrap_angle
from rogctl.core.kinematics import EGO_PARAMS
from rogctl.core.sim.actors import ActorArrays, ActorKind
from rogctl.core.ttc import nuplan_ttc, rttc_from_frame

EGO_SIZE = (EGO_PARAMS.length, EGO_PARAMS.width)
CAR = 5.0  # actor length [m]


def actors(rows):
    """rows: (x, y, yaw, speed) of 5 m × 2 m vehicles."""
    r = np.asarray(rows, dtype=np.float64).reshape(-1, 4)
    n = len(r)
    return ActorArrays(
        ids=np.arange(1, n + 1), kind=np.full(n, ActorKind.VEHICLE, np.int8), boxes=make_boxes(r[:, :2], r[:, 2], CAR, 2.0),
        speed=r[:, 3], accel=np.zeros(n), steering=np.zeros(n), lane_changing=np.zeros(n, bool),
    )


def test_rttc_is_the_time_of_the_first_overlapping_frame():
    np.testing.assert_allclose(rttc_from_frame(np.array([0, 19, -1])), [0.05, 1.0, np.inf])


@pytest.mark.parametrize("distance_m,v_ego,v_actor", [(50.0, 10.0, 10.0), (35.0, 8.0, 4.0), (80.0, 15.0, 12.0)])
def test_head_on_ttc_matches_closing_speed(distance_m, v_ego, v_actor):
    ego = np.array([0.0, 0.0, 0.0, v_ego])
    ttc = nuplan_ttc(ego, EGO_SIZE, actors([(distance_m, 0.0, np.pi, v_actor)]), in_junction=False)
    expected = (distance_m - (EGO_SIZE[0] + CAR) / 2) / (v_ego + v_actor)
    assert ttc == pytest.approx(expected, abs=0.1)


@pytest.mark.parametrize("gap_m,v_ego,v_actor", [(20.0, 15.0, 5.0), (10.0, 12.0, 8.0), (30.0, 20.0, 10.0)])
def test_rear_end_ttc_matches_closing_speed(gap_m, v_ego, v_actor):
    ego = np.array([0.0, 0.0, 0.0, v_ego])
    ttc = nuplan_ttc(ego, EGO_SIZE, actors([(gap_m + (EGO_SIZE[0] + CAR) / 2, 0.0, 0.0, v_actor)]), in_junction=False)
    assert ttc == pytest.approx(gap_m / (v_ego - v_actor), abs=0.1)


def test_no_collision_within_three_seconds_is_infinite():
    ego = np.array([0.0, 0.0, 0.0, 10.0])
    assert nuplan_ttc(ego, EGO_SIZE, actors([(100.0, 0.0, 0.0, 5.0)]), in_junction=False) == np.inf


def test_actor_behind_is_ignored():
    ego = np.array([0.0, 0.0, 0.0, 5.0])
    chaser = actors([(-8.0, 0.0, 0.0, 20.0)])  # would run into the ego within a second
    assert nuplan_ttc(ego, EGO_SIZE, chaser, in_junction=False) == np.inf
    assert nuplan_ttc(ego, EGO_SIZE, chaser, in_junction=True) == np.inf


def test_stopped_ego_has_infinite_ttc():
    oncoming = actors([(10.0, 0.0, np.pi, 10.0)])
    assert nuplan_ttc(np.array([0.0, 0.0, 0.0, 0.0]), EGO_SIZE, oncoming, in_junction=False) == np.inf
    assert nuplan_ttc(np.array([0.0, 0.0, 0.0, 0.004]), EGO_SIZE, oncoming, in_junction=False) == np.inf


def test_crossing_actor_counts_only_inside_a_junction():
    ego = np.array([0.0, 0.0, 0.0, 10.0])
    # a car 20 m ahead and 15 m to the right, driving left across the ego's path: bearing ≈ 37°
    crossing = actors([(20.0, -15.0, np.pi / 2, 7.5)])
    assert nuplan_ttc(ego, EGO_SIZE, crossing, in_junction=False) == np.inf
    ttc = nuplan_ttc(ego, EGO_SIZE, crossing, in_junction=True)
    assert 1.5 < ttc < 2.5  # both reach the crossing point around 2 s


def test_no_actors():
    assert nuplan_ttc(np.array([0.0, 0.0, 0.0, 10.0]), EGO_SIZE, ActorArrays.empty(), in_junction=False) == np.inf


def _all_pairs_ttc(ego, ego_size, a, in_junction):
    """nuPlan TTC with every (time, actor) pair tested at once in numpy (boxes_overlap): the reference
    for the compiled first-overlap search."""
    v, yaw = ego[3], ego[2]
    if v <= 5e-3 or len(a) == 0:
        return np.inf
    rel = a.xy - ego[None, :2]
    ahead = np.abs(wrap_angle(np.arctan2(rel[:, 1], rel[:, 0]) - yaw)) < np.radians(150.0 if in_junction else 30.0)
    if not ahead.any():
        return np.inf
    a = a.select(ahead)
    times = np.arange(1, 31) * 0.1
    ego_xy = ego[:2] + v * times[:, None] * np.array([np.cos(yaw), np.sin(yaw)])
    ego_boxes = make_boxes(ego_xy, np.full(len(times), yaw), *ego_size)
    actor_xy = a.xy[None] + times[:, None, None] * a.velocity[None]
    actor_boxes = make_boxes(actor_xy, a.yaw[None], a.boxes[None, :, Box.LENGTH], a.boxes[None, :, Box.WIDTH])
    hit = boxes_overlap(ego_boxes[:, None], actor_boxes).any(1)
    return float(times[hit.argmax()]) if hit.any() else np.inf


scene_actor = st.tuples(
    st.floats(-10.0, 60.0), st.floats(-12.0, 12.0), st.floats(-np.pi, np.pi), st.floats(0.0, 20.0),  # x, y, yaw, speed
)


@settings(max_examples=300, deadline=None)
@given(rows=st.lists(scene_actor, max_size=12), speed=st.floats(0.0, 20.0), yaw=st.floats(-np.pi, np.pi), junction=st.booleans())
def test_nuplan_ttc_is_the_first_time_any_projected_pair_overlaps(rows, speed, yaw, junction):
    """The compiled search that stops at the first overlapping time gives the TTC of testing all 30 × N
    projected pairs (scenes of up to 12 cars around an ego at any heading, in and out of junctions)."""
    ego = np.array([1.0, -2.0, yaw, speed])
    a = actors(rows) if rows else ActorArrays.empty()
    # the cars are placed in the ego's frame, so that many of them are ahead of it
    if rows:
        c, s = np.cos(yaw), np.sin(yaw)
        b = a.boxes.copy()
        b[:, 0], b[:, 1] = ego[0] + c * a.boxes[:, 0] - s * a.boxes[:, 1], ego[1] + s * a.boxes[:, 0] + c * a.boxes[:, 1]
        b[:, Box.YAW] = wrap_angle(a.boxes[:, Box.YAW] + yaw)
        a = ActorArrays(a.ids, a.kind, b, a.speed, a.accel, a.steering, a.lane_changing)
    assert nuplan_ttc(ego, EGO_SIZE, a, in_junction=junction) == _all_pairs_ttc(ego, EGO_SIZE, a, junction)
