"""Scoring as CARLA LB2 / Bench2Drive define it: hand-computed routes, speed ratios, comfort, CIs."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rogctl.core import metrics
from rogctl.core.evaluate import score_route
from rogctl.core.metrics import (
    EFFICIENCY_MAX_PCT,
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
from rogctl.core.sim.benchmarks import RouteSpec
from rogctl.core.sim.infractions import InfractionEvent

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


def test_efficiency_is_the_mean_of_twenty_min_speed_checkpoints():
    """Bench2Drive runs LB2's min-speed test with 20 checkpoints along the route and averages them."""
    rng = np.random.default_rng(3)
    progress = np.cumsum(rng.uniform(0.0, 1.0, 500))
    ego, bg = rng.uniform(0.0, 12.0, 500), np.where(rng.random(500) < 0.2, np.nan, rng.uniform(4.0, 12.0, 500))
    pct, _ = min_speed_checkpoints(ego, bg, progress, float(progress[-1]) + 1.0, n=20)
    assert len(pct) >= 19
    assert efficiency(ego, bg, progress, float(progress[-1]) + 1.0) == pytest.approx(pct.mean())
    t = 200  # constant speeds: every checkpoint at 6 / 8
    assert efficiency(np.full(t, 6.0), np.full(t, 8.0), np.arange(float(t)), float(t)) == pytest.approx(75.0)


def test_efficiency_charges_standing_still_to_the_checkpoint_it_happens_in():
    # 1 m per frame along 100 m at the traffic's 10 m/s, 300 frames stood at 50 m: the checkpoints close
    # every 6 frames (progress > 5 m past the last); the one from frame 48 to 354 holds the 300 standing
    # frames and 6 driving ones: 60 / 306 of the speed, 1.96 %; the 16 others score 100 %:
    # (16 · 100 + 1.96) / 17 = 94.23 % — not the share of time spent driving (100 / 400 frames of chunks).
    ego = np.concatenate([np.full(50, 10.0), np.zeros(300), np.full(50, 10.0)])
    progress = np.concatenate([np.arange(50.0), np.full(300, 50.0), 50.0 + np.arange(50.0)])
    assert efficiency(ego, np.full(400, 10.0), progress, 100.0) == pytest.approx((16 * 100.0 + 1.96) / 17)


def test_efficiency_checkpoints_without_traffic_score_100_and_absurd_ratios_are_dropped():
    progress = np.arange(200.0)
    ego = np.full(200, 5.0)
    bg = np.concatenate([np.full(100, np.nan), np.full(100, 10.0)])  # no vehicle near in the first half
    pct, _ = min_speed_checkpoints(ego, bg, progress, 200.0, n=20)
    assert 100.0 in pct and 50.0 in pct
    assert efficiency(ego, bg, progress, 200.0) == pytest.approx(pct.mean())
    crawl = np.concatenate([np.full(100, 0.005), np.full(100, 10.0)])  # traffic crawling at 5 mm/s
    pct, _ = min_speed_checkpoints(ego, crawl, progress, 200.0, n=20)
    assert pct.max() > EFFICIENCY_MAX_PCT  # 5 / 0.005 → 100 000 %: Bench2Drive drops such checkpoints
    assert efficiency(ego, crawl, progress, 200.0) == pytest.approx(pct[pct <= EFFICIENCY_MAX_PCT].mean())


def test_efficiency_of_a_route_without_a_checkpoint_is_nan():
    assert math.isnan(efficiency(np.zeros(0), np.zeros(0), np.zeros(0), 100.0))
    # blocked after 3 m of 100: no checkpoint (5 m) reached, and not 95 % of the route
    assert math.isnan(efficiency(np.ones(50), np.ones(50), np.minimum(np.arange(50.0), 3.0), 100.0))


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


def test_single_hard_brake_fails_only_its_chunk():
    # Constant speed, then a 0.5 s burst of -8 m/s² (beyond -4.05), then constant speed again.
    n = 200
    accel = np.zeros(n)
    accel[100:110] = -8.0
    v = 20.0 + np.cumsum(accel) * DT
    x = np.cumsum(v) * DT
    score = comfort(x, np.zeros(n), np.zeros(n), dt=DT)
    # Each 20-frame chunk is smoothed on its own (Bench2Drive): positions up to frame 99 lie on a line, so
    # chunk 4 (frames 80..99) passes although the brake starts right after it; in chunk 5 (100..119) the
    # central 2nd difference of x at frame k is accel[k+1] = −8 for k = 100..108, and the SG window-7
    # weights w = (5, 10, 12, 10, 5)/42 of those differences give < −4.05 m/s². 9 of 10 chunks pass.
    assert score == pytest.approx(90.0)
    # with the brake straddling chunks 4 and 5, both fail
    accel = np.zeros(n)
    accel[95:105] = -8.0
    v = 20.0 + np.cumsum(accel) * DT
    assert comfort(np.cumsum(v) * DT, np.zeros(n), np.zeros(n), dt=DT) == pytest.approx(80.0)


def test_comfort_does_not_judge_a_short_last_chunk():
    # 205 frames: a hard brake in the last 5 frames, which are no full chunk: Bench2Drive skips them
    n = 205
    accel = np.zeros(n)
    accel[200:] = -8.0
    v = 20.0 + np.cumsum(accel) * DT
    x = np.cumsum(v) * DT
    assert comfort(x, np.zeros(n), np.zeros(n), dt=DT) == 100.0
    # a route of at most one chunk is judged whole: the same brake in 15 frames fails it
    accel = np.zeros(15)
    accel[8:13] = -8.0
    v = 20.0 + np.cumsum(accel) * DT
    assert comfort(np.cumsum(v) * DT, np.zeros(15), np.zeros(15), dt=DT) == 0.0


def test_comfort_needs_a_savgol_window_of_frames():
    assert math.isnan(comfort(*_drive(ComfortLimits().savgol_window - 1, 10.0)))
    assert comfort(*_drive(ComfortLimits().savgol_window, 10.0)) == 100.0
    with pytest.raises(ValueError, match="Savitzky-Golay window"):  # every chunk is smoothed on its own
        comfort(*_drive(100, 10.0), chunk=ComfortLimits().savgol_window - 1)


# --- bootstrap ------------------------------------------------------------------------------------------
def _reference_interval(values, seed: int, n_boot: int = 2000, level: float = 0.95) -> tuple[float, float]:
    """Percentile bootstrap of the mean written out by hand, for comparison with ``bootstrap_ci``.

    Same random stream as the module (one ``default_rng(seed)``, one ``integers(0, N, (n_boot, N))``
    draw of route indices), but the means as explicit sums and the percentiles from the sorted
    resamples by linear interpolation between order statistics (position (B − 1)·q), with no clamping.
    """
    v = np.asarray(values, dtype=np.float64)
    n = v.shape[0]
    idx = np.random.default_rng(seed).integers(0, n, size=(n_boot, n))
    boots = np.sort(v[idx].sum(axis=1) / n)

    def percentile(q: float) -> float:
        h = (n_boot - 1) * q
        k = int(math.floor(h))
        upper = boots[min(k + 1, n_boot - 1)]
        return float(boots[k] + (h - k) * (upper - boots[k]))

    alpha = (1.0 - level) / 2.0
    return percentile(alpha), percentile(1.0 - alpha)


def test_bootstrap_ci_contains_mean_and_narrows_with_n():
    rng = np.random.default_rng(1)
    small = rng.normal(50.0, 20.0, size=20)
    large = rng.normal(50.0, 20.0, size=2000)
    m_s, lo_s, hi_s = bootstrap_ci(small, seed=3)
    m_l, lo_l, hi_l = bootstrap_ci(large, seed=3)
    assert lo_s <= m_s <= hi_s and lo_l <= m_l <= hi_l
    assert m_s == pytest.approx(small.mean()) and m_l == pytest.approx(large.mean())
    # the bounds are the plain percentile interval of the resampled means (no clamping kicked in)
    assert (lo_s, hi_s) == pytest.approx(_reference_interval(small, seed=3), rel=1e-12, abs=1e-9)
    assert (lo_l, hi_l) == pytest.approx(_reference_interval(large, seed=3), rel=1e-12, abs=1e-9)
    assert lo_s < m_s < hi_s and lo_l < m_l < hi_l  # a non-degenerate sample gives a non-degenerate CI
    assert (hi_l - lo_l) < (hi_s - lo_s) / 3  # width ~ 1/sqrt(N): 100x the routes, ~1/10 the width
    # large N: the bootstrap distribution of the mean is ~ normal with sd = sd(sample)/√N (plug-in sd,
    # ddof=0), so the 95 % interval is ~ 2·1.96·sd/√N wide (~1.75 here); 2000 resamples pin it to ~2 %
    assert (hi_l - lo_l) == pytest.approx(2 * 1.96 * large.std() / math.sqrt(large.size), rel=0.1)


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
def test_bootstrap_ci_is_the_percentile_interval_of_resampled_means(values, seed):
    mean, lo, hi = bootstrap_ci(np.array(values), n_boot=200, seed=seed)
    assert mean == pytest.approx(np.mean(values), abs=1e-9)
    # the bounds are the reference percentile interval; the module's clamp onto the mean may only
    # move them by float noise (values <= 100, so 1e-7 is far above rounding and far below any gap)
    ref_lo, ref_hi = _reference_interval(values, seed, n_boot=200)
    assert lo == pytest.approx(ref_lo, abs=1e-7) and hi == pytest.approx(ref_hi, abs=1e-7)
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
    noisy = a + rng.normal(0.0, 1.0, size=40)  # a paired diff with spread: compare with the reference
    mean_n, lo_n, hi_n = paired_bootstrap_diff(noisy, difficulty, seed=4)
    assert mean_n == pytest.approx(np.mean(noisy - difficulty))
    assert (lo_n, hi_n) == pytest.approx(_reference_interval(noisy - difficulty, seed=4), abs=1e-9)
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
        for k, values in (("ds", ds), ("sr", success * 100.0), ("rc", rc)):
            assert out[f"{k}_lo"] <= out[f"{k}_mean"] <= out[f"{k}_hi"]
            if n_routes == 1:  # a single route: zero-width interval at its value
                assert out[f"{k}_lo"] == out[f"{k}_hi"] == pytest.approx(values[0])
            else:  # every CI is the seed-0, 2000-resample percentile interval of its own values
                ref = _reference_interval(values, seed=0)
                assert (out[f"{k}_lo"], out[f"{k}_hi"]) == pytest.approx(ref, abs=1e-9)
    else:
        assert math.isnan(out["ds_mean"])


def test_module_uses_no_global_rng():
    values = np.random.default_rng(5).uniform(0.0, 100.0, size=30)
    saved = np.random.get_state()
    try:
        first = bootstrap_ci(values, seed=0)
        first_diff = paired_bootstrap_diff(values, values[::-1], seed=0)
        # any draw from numpy's legacy global generator would have advanced its state
        after = np.random.get_state()
        assert after[0] == saved[0] and np.array_equal(after[1], saved[1]) and after[2:] == saved[2:]
        np.random.random(777)  # move the global stream on (drawing, not seeding; restored below)
        assert bootstrap_ci(values, seed=0) == first
        assert paired_bootstrap_diff(values, values[::-1], seed=0) == first_diff
    finally:
        np.random.set_state(saved)
    assert metrics.INFRACTION_TYPES[-1] == "min_speed"


# --- one route's row as evaluate.score_route assembles it ------------------------------------------------
def _spec(benchmark: str) -> RouteSpec:
    return RouteSpec(f"{benchmark}_cut_in_0", benchmark, benchmark, "cut_in", "base", 3, "Emergency Brake", "")


def _finished_world(speed, traffic, progress, events, *, length_m, rc, driven_m, outside_m, end_reason):
    """A stand-in for a finished ``World``: just the attributes ``score_route`` reads. The ego drives a
    straight line at a constant 10 m/s (comfortable); ``speed`` is the logged speed column only."""
    t = len(speed)
    state = np.zeros((t, 4))
    state[:, 0] = 10.0 * DT * np.arange(1, t + 1)
    state[:, 3] = speed
    log = {
        "state": state,
        "traffic_speed": np.asarray(traffic, dtype=np.float64),
        "progress_m": np.asarray(progress, dtype=np.float64),
    }
    return SimpleNamespace(
        log=SimpleNamespace(arrays=lambda: log), events=list(events), route=SimpleNamespace(length_m=length_m),
        rc_pct=rc, outside_m=outside_m, driven_m=driven_m, config=SimpleNamespace(dt_s=DT), frame=t,
        end_reason=end_reason,
    )


def test_score_route_collision_and_off_lane_driving():
    t = 200
    speed = np.concatenate([np.full(100, 5.0), np.full(100, 8.0)])
    traffic = np.concatenate([np.full(100, 10.0), np.full(100, np.nan)])  # no vehicle near later
    progress = np.linspace(0.0, 160.0, t)
    events = [InfractionEvent(40, "collision_vehicle", 7, 4.5), InfractionEvent(120, "outside_lanes", -1, 30.0)]
    world = _finished_world(speed, traffic, progress, events,
                            length_m=200.0, rc=80.0, driven_m=200.0, outside_m=30.0, end_reason="frame_cap")
    frames = [(0, 5.0, math.inf, 1.5, "driver"), (1, 5.0, 2.0, math.inf, "driver")]
    out = score_route(world, _spec("id"), "rog", frames, wall_s=1.25)
    (row,) = out["routes"]
    assert row["n_collision_vehicle"] == 1 and row["n_outside_lanes"] == 1
    assert all(row[f"n_{k}"] == 0 for k in INFRACTION_TYPES if k not in ("collision_vehicle", "outside_lanes"))
    # P = 0.60 (one vehicle collision) × (1 − 30 m off-lane / 200 m driven) = 0.6 · 0.85 = 0.51
    assert row["penalty"] == pytest.approx(0.51)
    assert row["ds"] == pytest.approx(80.0 * 0.51)  # DS = RC × P = 40.8
    assert row["success"] is False and row["rc"] == 80.0
    # efficiency: checkpoints of 10 m, each 13 frames at 0.80 m a frame: the 8 to frame 104 at 5 vs
    # 10 m/s (the 8th's frames past 100 have no traffic and count for neither mean), the 7 after without
    # traffic at 100 %; at 160 of 200 m the open one is not scored
    pct, _ = min_speed_checkpoints(speed, traffic, progress, 200.0, n=20)
    np.testing.assert_array_equal(pct, [50.0] * 8 + [100.0] * 7)
    assert row["efficiency"] == pytest.approx((8 * 50.0 + 7 * 100.0) / 15)
    assert row["comfort"] == 100.0  # straight line at constant speed
    assert (row["outside_lanes_m"], row["driven_m"], row["frames"], row["end_reason"]) == (30.0, 200.0, 200, "frame_cap")
    assert (row["route_id"], row["benchmark"], row["driver"], row["wall_s"]) == ("id_cut_in_0", "id", "rog", 1.25)
    assert out["events"] == [
        {"route_id": "id_cut_in_0", "driver": "rog", "frame": 40, "type": "collision_vehicle", "actor_id": 7, "value": 4.5},
        {"route_id": "id_cut_in_0", "driver": "rog", "frame": 120, "type": "outside_lanes", "actor_id": None, "value": 30.0},
    ]
    assert [f["ttc"] for f in out["frames"]] == [math.inf, 2.0] and out["frames"][1]["frame"] == 1


def test_score_route_clean_completed_route_succeeds():
    t = 100
    world = _finished_world(np.full(t, 6.0), np.full(t, 8.0), np.linspace(0.0, 100.0, t), [],
                            length_m=100.0, rc=100.0, driven_m=100.0, outside_m=0.0, end_reason="completed")
    (row,) = score_route(world, _spec("id"), "pdm_lite", [], 0.0)["routes"]
    assert row["penalty"] == 1.0 and row["ds"] == pytest.approx(100.0) and row["success"] is True
    assert row["efficiency"] == pytest.approx(75.0)  # 6 / 8 at every checkpoint


def _slow_long_route():
    # 1 m of progress per frame along 400 m: checkpoints close at log rows 101, 202, 303 and 400 (the end,
    # progress 399 > 95 % of 400), as in test_min_speed_checkpoints_close_a_quarter_of_the_route_apart.
    t = 400
    speed = np.concatenate([np.full(101, 5.0), np.full(101, 10.0), np.full(101, 8.0), np.full(97, 6.0)])
    traffic = np.full(t, 10.0)  # every vehicle near, stopped ones too: the min speed's and efficiency's reference
    return _finished_world(speed, traffic, np.arange(400.0), [],
                           length_m=400.0, rc=100.0, driven_m=400.0, outside_m=0.0, end_reason="completed")


def test_score_route_long_benchmark_min_speed_penalty_applied_once():
    out = score_route(_slow_long_route(), _spec("long"), "rog", [], 0.0)
    (row,) = out["routes"]
    # checkpoint pcts vs traffic 10 m/s: 50, 100, 80, 60 -> three below 100 %, logged at the frame that
    # closed them (log row i is frame i + 1; the final one at the last frame, 400)
    assert [(e["frame"], e["type"], e["value"]) for e in out["events"]] == [
        (102, "min_speed", 50.0), (304, "min_speed", 80.0), (400, "min_speed", 60.0)
    ]
    assert all(e["actor_id"] is None for e in out["events"])
    assert row["n_min_speed"] == 3
    # P = (0.7 + 0.3·0.5)(0.7 + 0.3·0.8)(0.7 + 0.3·0.6) = 0.85 · 0.94 · 0.88 = 0.70312 (once, not squared)
    assert row["penalty"] == pytest.approx(0.85 * 0.94 * 0.88)
    assert row["ds"] == pytest.approx(100.0 * 0.70312)
    assert row["success"] is True  # complete, and min speed is the one infraction success ignores
    # efficiency: the same test with 20 checkpoints of 20 m, each 21 frames (the last one closed at the
    # end, one frame): frames 0–83 at 5 of 10 m/s, then 84–104 = 17 at 5 and 4 at 10 → 125/210 = 59.52 %,
    # 105–188 at 10, 189–209 = 13 at 10 and 8 at 8 → 92.38 %, 210–293 at 8, 294–314 = 9 at 8 and 12 at 6 →
    # 68.57 %, 315–399 at 6; mean (4·50 + 59.52 + 4·100 + 92.38 + 4·80 + 68.57 + 5·60) / 20 = 72.0235 %
    pct, close = min_speed_checkpoints(_slow_long_route().log.arrays()["state"][:, 3], np.full(400, 10.0), np.arange(400.0), 400.0, n=20)
    np.testing.assert_array_equal(close, [21 * k for k in range(1, 20)] + [400])
    np.testing.assert_array_equal(pct, [50.0] * 4 + [59.52] + [100.0] * 4 + [92.38] + [80.0] * 4 + [68.57] + [60.0] * 5)
    assert row["efficiency"] == pytest.approx(72.0235)


def test_score_route_min_speed_only_on_the_long_benchmark():
    spec = dataclasses.replace(_spec("long"), benchmark="id")
    out = score_route(_slow_long_route(), spec, "rog", [], 0.0)
    (row,) = out["routes"]
    assert out["events"] == [] and row["n_min_speed"] == 0
    assert row["penalty"] == 1.0 and row["ds"] == pytest.approx(100.0) and row["success"] is True
