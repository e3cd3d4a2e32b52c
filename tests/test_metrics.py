"""Scoring as CARLA LB2 / Bench2Drive define it: hand-computed routes, speed ratios, comfort, CIs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rogctl.core import metrics
from rogctl.core.metrics import (
    INFRACTION_TYPES,
    ComfortLimits,
    PenaltyFactors,
    bootstrap_ci,
    comfort,
    driving_score,
    efficiency,
    is_success,
    min_speed_checkpoints,
    multi_ability,
    paired_bootstrap_diff,
    route_penalty,
    success_rate,
    summarize,
)

DT = 0.05  # s, one frame at 20 Hz


# --- route penalty and driving score -------------------------------------------------------------------
def test_one_vehicle_collision_with_full_rc_scores_60():
    p = route_penalty({"collision_vehicle": 1}, outside_lanes_m=0.0, driven_m=100.0, min_speed_pcts=None)
    assert driving_score(100.0, p) == pytest.approx(60.0)


def test_red_light_and_static_collision_multiply():
    p = route_penalty({"red_light": 1, "collision_static": 1}, 0.0, 250.0, None)
    assert driving_score(100.0, p) == pytest.approx(100.0 * 0.7 * 0.65)


def test_repeated_infractions_compound_per_occurrence():
    p = route_penalty({"collision_pedestrian": 2, "stop_sign": 1, "scenario_timeout": 1}, 0.0, 10.0)
    assert p == pytest.approx(0.5**2 * 0.8 * 0.7)


def test_quarter_of_distance_outside_lanes_scales_penalty_by_075():
    clean = route_penalty({"collision_vehicle": 1}, outside_lanes_m=0.0, driven_m=400.0)
    off = route_penalty({"collision_vehicle": 1}, outside_lanes_m=100.0, driven_m=400.0)
    assert off == pytest.approx(0.75 * clean)


def test_outside_lanes_ignored_when_nothing_driven():
    assert route_penalty({}, outside_lanes_m=5.0, driven_m=0.0) == 1.0


def test_outside_lanes_never_exceeds_distance_driven():
    assert route_penalty({}, outside_lanes_m=50.0, driven_m=40.0) == 0.0


def test_route_ending_infractions_carry_no_factor():
    counts = {"route_deviation": 1, "agent_blocked": 1, "route_timeout": 1, "outside_lanes": 3}
    assert route_penalty(counts, 0.0, 100.0) == 1.0


def test_min_speed_checkpoints_below_100_pct_multiply_penalty():
    p = route_penalty({}, 0.0, 100.0, min_speed_pcts=[100.0, 50.0, 120.0, 0.0])
    assert p == pytest.approx((0.7 + 0.3 * 0.5) * 0.7)


def test_min_speed_ignored_when_none():
    assert route_penalty({}, 0.0, 100.0, min_speed_pcts=None) == 1.0


def test_unknown_infraction_type_is_refused():
    with pytest.raises(ValueError, match="collision_car"):
        route_penalty({"collision_car": 1}, 0.0, 1.0)


def test_penalty_factors_are_leaderboard_values():
    f = PenaltyFactors()
    assert f.per_count() == {
        "collision_pedestrian": 0.50,
        "collision_vehicle": 0.60,
        "collision_static": 0.65,
        "red_light": 0.70,
        "stop_sign": 0.80,
        "scenario_timeout": 0.70,
    }
    assert set(f.per_count()) < set(INFRACTION_TYPES)


def test_driving_score_vectorizes_over_routes():
    ds = driving_score(np.array([100.0, 50.0]), np.array([0.6, 1.0]))
    np.testing.assert_allclose(ds, [60.0, 50.0])


# --- success --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("rc", "counts", "expected"),
    [
        (100.0, {}, True),
        (100.0, {t: 0 for t in INFRACTION_TYPES}, True),
        (100.0, {"min_speed": 3}, True),
        (99.9, {}, False),
        (100.0, {"collision_vehicle": 1}, False),
        (100.0, {"outside_lanes": 1}, False),
        (100.0 - 1e-9, {}, True),  # float noise in the arc length still counts as complete
    ],
)
def test_success_needs_full_rc_and_no_infraction_but_min_speed(rc, counts, expected):
    assert is_success(rc, counts) is expected


# --- speed ratios ---------------------------------------------------------------------------------------
def test_min_speed_checkpoints_close_a_quarter_of_the_route_apart():
    # 1 m per frame along a 400 m route: LB2 closes a checkpoint at the first frame more than 100 m past
    # where the last one closed (frames 101, 202, 303) and the open one at the end (progress > 95 %)
    progress = np.arange(400.0)
    ego, bg = np.full(400, 10.0), np.full(400, 10.0)
    ego[:101] = 5.0  # half the traffic's speed
    bg[202:303] = np.nan  # no traffic near: the checkpoint cannot be judged
    ego[303:], bg[303:] = 8.0, 4.0
    pct, close = min_speed_checkpoints(ego, bg, progress, 400.0, n=4)
    np.testing.assert_array_equal(close, [101, 202, 303, 400])
    np.testing.assert_allclose(pct, [50.0, 100.0, 100.0, 200.0])


def test_min_speed_scores_only_the_checkpoints_a_route_reached():
    # blocked at 150 m of 400: one checkpoint passed, the open one is not scored (LB2 terminate())
    progress = np.minimum(np.arange(300.0), 150.0)
    ego, bg = np.where(progress < 150.0, 6.0, 0.0), np.full(300, 8.0)
    pct, close = min_speed_checkpoints(ego, bg, progress, 400.0, n=4)
    np.testing.assert_array_equal(close, [101])
    np.testing.assert_allclose(pct, [75.0])
    assert route_penalty({}, 0.0, 150.0, pct) == pytest.approx(0.7 + 0.3 * 0.75)


def test_min_speed_frames_without_traffic_count_for_neither_mean():
    progress = np.arange(200.0)
    ego = np.where(np.arange(200) % 2 == 0, 4.0, 0.0)  # stands in every frame without traffic
    bg = np.where(np.arange(200) % 2 == 0, 8.0, np.nan)
    pct, _ = min_speed_checkpoints(ego, bg, progress, 200.0, n=1)
    np.testing.assert_allclose(pct, [50.0])
    with pytest.raises(ValueError, match="progress_m"):
        min_speed_checkpoints(ego, bg, progress[:-1], 200.0)


def test_efficiency_is_mean_ratio_over_checkpoints():
    t = 200
    ego = np.full(t, 6.0)
    bg = np.full(t, 8.0)
    assert efficiency(ego, bg) == pytest.approx(75.0)


def test_efficiency_skips_checkpoints_with_stopped_background():
    ego = np.concatenate([np.full(100, 5.0), np.full(100, 3.0)])
    bg = np.concatenate([np.full(100, 10.0), np.zeros(100)])
    assert efficiency(ego, bg, n=20) == pytest.approx(50.0)


def test_efficiency_of_empty_route_is_nan():
    assert math.isnan(efficiency(np.zeros(0), np.zeros(0)))
    assert math.isnan(efficiency(np.ones(5), np.zeros(5)))


# --- comfort --------------------------------------------------------------------------------------------
def _drive(t_frames: int, speed_mps: float, lateral_amp_m: float = 0.0, lateral_hz: float = 0.0):
    t = np.arange(t_frames) * DT
    x = speed_mps * t
    y = lateral_amp_m * np.sin(2 * np.pi * lateral_hz * t)
    dy = lateral_amp_m * 2 * np.pi * lateral_hz * np.cos(2 * np.pi * lateral_hz * t)
    yaw = np.arctan2(dy, np.full_like(t, speed_mps))
    return x, y, yaw


def test_smooth_constant_speed_straight_drive_is_fully_comfortable():
    assert comfort(*_drive(200, 10.0), dt=DT) == 100.0


def test_smooth_drive_heading_across_the_pi_wrap_is_comfortable():
    # Heading ≈ ±π: raw yaw jumps by 2π between frames, unwrapping must hide it.
    n = 100
    x = -10.0 * np.arange(n) * DT
    yaw = np.where(np.arange(n) % 2 == 0, np.pi - 1e-9, -np.pi + 1e-9)
    assert comfort(x, np.zeros(n), yaw, dt=DT) == 100.0


def test_violent_swerving_is_uncomfortable():
    score = comfort(*_drive(200, 10.0, lateral_amp_m=2.0, lateral_hz=1.0), dt=DT)
    assert score < 100.0


def test_single_hard_brake_fails_only_its_chunks():
    # Constant speed, then a 0.5 s burst of -8 m/s² (beyond -4.05), then constant speed again.
    n = 200
    accel = np.zeros(n)
    accel[100:110] = -8.0
    v = 20.0 + np.cumsum(accel) * DT
    x = np.cumsum(v) * DT
    score = comfort(x, np.zeros(n), np.zeros(n), dt=DT)
    assert 50.0 < score < 100.0


def test_comfort_needs_a_savgol_window_of_frames():
    assert math.isnan(comfort(*_drive(ComfortLimits().savgol_window - 1, 10.0)))
    assert comfort(*_drive(ComfortLimits().savgol_window, 10.0)) == 100.0


# --- bootstrap ------------------------------------------------------------------------------------------
def test_bootstrap_ci_contains_mean_and_narrows_with_n():
    rng = np.random.default_rng(1)
    small = rng.normal(50.0, 20.0, size=20)
    large = rng.normal(50.0, 20.0, size=2000)
    m_s, lo_s, hi_s = bootstrap_ci(small, seed=3)
    m_l, lo_l, hi_l = bootstrap_ci(large, seed=3)
    assert lo_s <= m_s <= hi_s and lo_l <= m_l <= hi_l
    assert m_s == pytest.approx(small.mean())
    assert (hi_l - lo_l) < (hi_s - lo_s) / 3  # width ~ 1/sqrt(N): 10x the routes, ~1/10 the width


def test_bootstrap_ci_is_deterministic_given_seed():
    v = np.arange(30.0)
    assert bootstrap_ci(v, seed=7) == bootstrap_ci(v, seed=7)
    assert bootstrap_ci(v, seed=7) != bootstrap_ci(v, seed=8)


def test_bootstrap_ci_degenerate_sizes():
    assert all(math.isnan(x) for x in bootstrap_ci(np.zeros(0)))
    assert bootstrap_ci(np.array([42.0])) == (42.0, 42.0, 42.0)
    assert bootstrap_ci(np.array([np.nan, 3.0])) == (3.0, 3.0, 3.0)  # undefined routes dropped


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(0.0, 100.0), min_size=1, max_size=40), st.integers(0, 2**31))
def test_bootstrap_ci_always_brackets_the_mean(values, seed):
    mean, lo, hi = bootstrap_ci(np.array(values), n_boot=200, seed=seed)
    assert lo <= mean <= hi
    assert min(values) - 1e-9 <= lo and hi <= max(values) + 1e-9


def test_paired_diff_of_identical_arrays_is_zero_with_zero_width_ci():
    a = np.random.default_rng(0).uniform(0, 100, size=50)
    assert paired_bootstrap_diff(a, a.copy()) == (0.0, 0.0, 0.0)


def test_paired_diff_detects_consistent_improvement_that_unpaired_cis_miss():
    rng = np.random.default_rng(2)
    difficulty = rng.uniform(0.0, 100.0, size=40)  # route difficulty dominates the spread
    a = difficulty + 2.0
    mean, lo, hi = paired_bootstrap_diff(a, difficulty, seed=0)
    assert mean == pytest.approx(2.0) and lo == pytest.approx(2.0) and hi == pytest.approx(2.0)
    _, lo_a, _ = bootstrap_ci(a, seed=0)
    _, _, hi_b = bootstrap_ci(difficulty, seed=0)
    assert lo_a < hi_b  # the unpaired intervals overlap


def test_paired_diff_refuses_different_route_counts():
    with pytest.raises(ValueError, match="same routes"):
        paired_bootstrap_diff(np.zeros(3), np.zeros(4))


# --- success rate, multi-ability, summary ---------------------------------------------------------------
def test_success_rate_in_percent():
    assert success_rate(np.array([True, False, True, True])) == 75.0
    assert math.isnan(success_rate(np.zeros(0, dtype=bool)))


def test_multi_ability_per_ability_and_mean():
    success = np.array([True, False, True, True, False])
    abilities = np.array(["Merging", "Merging", "Overtaking", "Emergency Brake", "Merging / Emergency Brake"])
    out = multi_ability(success, abilities)
    assert out["Merging"] == pytest.approx(100.0 / 3)
    assert out["Overtaking"] == 100.0
    assert out["Emergency Brake"] == 50.0
    assert out["mean"] == pytest.approx((100.0 / 3 + 100.0 + 50.0) / 3)
    assert list(out) == ["Emergency Brake", "Merging", "Overtaking", "mean"]


def test_multi_ability_empty():
    out = multi_ability(np.zeros(0, dtype=bool), np.zeros(0, dtype=str))
    assert list(out) == ["mean"] and math.isnan(out["mean"])


@pytest.mark.parametrize("n_routes", [0, 1, 7])
def test_summarize_reports_mean_ci_and_route_count(n_routes):
    rng = np.random.default_rng(n_routes)
    rc = rng.uniform(0.0, 100.0, size=n_routes)
    ds = rc * 0.6
    success = rc > 50.0
    out = summarize(ds, success, rc, seed=0)
    assert out["n_routes"] == n_routes
    assert set(out) == {f"{k}_{s}" for k in ("ds", "sr", "rc") for s in ("mean", "lo", "hi")} | {"n_routes"}
    if n_routes:
        assert out["ds_mean"] == pytest.approx(ds.mean())
        assert out["sr_mean"] == pytest.approx(success.mean() * 100.0)
        for k in ("ds", "sr", "rc"):
            assert out[f"{k}_lo"] <= out[f"{k}_mean"] <= out[f"{k}_hi"]
    else:
        assert math.isnan(out["ds_mean"])


def test_module_uses_no_global_rng():
    np.random.seed(123)
    first = bootstrap_ci(np.arange(10.0), seed=0)
    np.random.seed(456)
    assert bootstrap_ci(np.arange(10.0), seed=0) == first
    assert metrics.INFRACTION_TYPES[-1] == "min_speed"
