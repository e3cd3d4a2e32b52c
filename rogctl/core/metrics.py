"""Route and benchmark scoring: DS/RC/SR, penalties, efficiency, comfort, bootstrap CIs (DESIGN §9).

Per route (CARLA Leaderboard 2.0 / Bench2Drive):

    DS_route = RC × P,   P = Π_type factor_type^count_type × (1 − off-lane distance / distance driven)
                             × Π_{min-speed checkpoints with pct < 100} (0.7 + 0.3·pct/100)

Per benchmark every aggregate is a mean over routes (failed routes included) with a 95 % percentile
bootstrap confidence interval over routes; two drivers on the same routes are compared with a paired
bootstrap. Everything here is pure numpy/scipy: arrays in, numbers out; randomness only through an
explicit ``seed`` fed to ``np.random.default_rng``.

Units: RC, SR, efficiency and comfort are percentages in [0, 100] (efficiency may exceed 100);
speeds are m/s, distances metres, time seconds, angles radians.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

# --- infraction types (the `type` column of eval_events, `n_<type>` columns of eval_routes) -------------
COLLISION_PEDESTRIAN = "collision_pedestrian"
COLLISION_VEHICLE = "collision_vehicle"
COLLISION_STATIC = "collision_static"
RED_LIGHT = "red_light"
STOP_SIGN = "stop_sign"
SCENARIO_TIMEOUT = "scenario_timeout"
OUTSIDE_LANES = "outside_lanes"
ROUTE_DEVIATION = "route_deviation"
AGENT_BLOCKED = "agent_blocked"
ROUTE_TIMEOUT = "route_timeout"
MIN_SPEED = "min_speed"

INFRACTION_TYPES: tuple[str, ...] = (
    COLLISION_PEDESTRIAN,
    COLLISION_VEHICLE,
    COLLISION_STATIC,
    RED_LIGHT,
    STOP_SIGN,
    SCENARIO_TIMEOUT,
    OUTSIDE_LANES,
    ROUTE_DEVIATION,
    AGENT_BLOCKED,
    ROUTE_TIMEOUT,
    MIN_SPEED,
)


@dataclass(frozen=True)
class PenaltyFactors:
    """Multiplicative infraction penalties of the CARLA Leaderboard 2.0.

    Source: CARLA Leaderboard 2.0 "Evaluation and metrics" (leaderboard.carla.org/get_started/ and
    ``leaderboard/utils/statistics_manager.py``: ``PENALTY_VALUE_DICT``, ``MIN_SPEED_PERCENTAGE``),
    also used unchanged by Bench2Drive. Each factor is applied once per occurrence.

    ``route_deviation``, ``agent_blocked`` and ``route_timeout`` carry no factor: they end the route,
    and their cost is the route completion lost after the stop. ``outside_lanes`` scales P by the
    fraction of the distance driven inside the lanes; ``min_speed`` (LB2, ``long`` benchmark only)
    multiplies P by ``min_speed_base + min_speed_slope·pct/100`` per checkpoint below 100 %.
    """

    collision_pedestrian: float = 0.50
    collision_vehicle: float = 0.60
    collision_static: float = 0.65
    red_light: float = 0.70
    stop_sign: float = 0.80
    scenario_timeout: float = 0.70
    min_speed_base: float = 0.7  # factor at 0 % of the background speed
    min_speed_slope: float = 0.3  # factor rises linearly to 1.0 at 100 %

    def per_count(self) -> dict[str, float]:
        """Infraction type → factor applied per occurrence (types without a factor are absent)."""
        return {
            COLLISION_PEDESTRIAN: self.collision_pedestrian,
            COLLISION_VEHICLE: self.collision_vehicle,
            COLLISION_STATIC: self.collision_static,
            RED_LIGHT: self.red_light,
            STOP_SIGN: self.stop_sign,
            SCENARIO_TIMEOUT: self.scenario_timeout,
        }


@dataclass(frozen=True)
class ComfortLimits:
    """Per-frame comfort bounds of nuPlan's ``ego_is_comfortable`` metric, as used by Bench2Drive.

    Source: nuPlan devkit ``planning/metrics/evaluation_metrics/common/ego_*`` metric configs
    (also ``tuplan_garage`` ``pdm_comfort_metrics.py``); Bench2Drive applies them per 20-frame chunk.
    Signals are smoothed/differentiated with a Savitzky-Golay filter of window 7, order 2.
    Bounds are strict (``lo < value < hi``).
    """

    min_lon_accel_mps2: float = -4.05
    max_lon_accel_mps2: float = 2.40
    max_abs_lat_accel_mps2: float = 4.89
    max_abs_jerk_mps3: float = 8.37
    max_abs_lon_jerk_mps3: float = 4.13
    max_abs_yaw_accel_radps2: float = 1.93
    max_abs_yaw_rate_radps: float = 0.95
    savgol_window: int = 7  # frames
    savgol_polyorder: int = 2
    chunk_frames: int = 20  # Bench2Drive comfort chunk, 1 s at 20 Hz


#: A background mean speed below this (m/s) makes a speed ratio meaningless: everyone is stopped.
_STOPPED_MPS = 1e-3
#: RC counts as complete at 100 % up to float noise of the arc-length computation.
_RC_COMPLETE_PCT = 100.0 - 1e-6


# ------------------------------------------------------------------------------------------------------
# route scoring
# ------------------------------------------------------------------------------------------------------
def _checked_counts(counts: Mapping[str, int]) -> dict[str, int]:
    """Validate an infraction-count mapping: known type names, non-negative integers."""
    unknown = sorted(set(counts) - set(INFRACTION_TYPES))
    if unknown:
        raise ValueError(f"unknown infraction type(s) {unknown}; expected a subset of {INFRACTION_TYPES}")
    out = {k: int(v) for k, v in counts.items()}
    negative = sorted(k for k, v in out.items() if v < 0)
    if negative:
        raise ValueError(f"negative infraction count(s) for {negative}")
    return out


def route_penalty(
    counts: Mapping[str, int],
    outside_lanes_m: float = 0.0,
    driven_m: float = 0.0,
    min_speed_pcts: Sequence[float] | np.ndarray | None = None,
    factors: PenaltyFactors = PenaltyFactors(),
) -> float:
    """Infraction penalty P ∈ [0, 1] of one route (LB2).

    counts: infraction type → occurrences (types from ``INFRACTION_TYPES``; absent means 0).
    outside_lanes_m: distance driven outside the lanes, metres (clipped to ``[0, driven_m]``).
    driven_m: total distance driven, metres; 0 disables the outside-lanes factor (nothing driven).
    min_speed_pcts: (K,) ego/background speed percentages of the min-speed checkpoints
        (``min_speed_checkpoints``), or None off the ``long`` benchmark.
    """
    counts = _checked_counts(counts)
    penalty = 1.0
    # 1. per-occurrence factors (collisions, red light, stop sign, scenario timeout)
    for infraction, factor in factors.per_count().items():
        penalty *= factor ** counts.get(infraction, 0)
    # 2. outside lanes: only the fraction driven inside the lanes is credited
    if driven_m > 0.0:
        off_fraction = min(max(float(outside_lanes_m), 0.0), float(driven_m)) / float(driven_m)
        penalty *= 1.0 - off_fraction
    # 3. LB2 min speed: every checkpoint slower than the background costs up to 30 %
    if min_speed_pcts is not None:
        pct = np.asarray(min_speed_pcts, dtype=np.float64).reshape(-1)
        pct = np.clip(pct[np.isfinite(pct)], 0.0, None)
        slow = pct[pct < 100.0]
        penalty *= float(np.prod(factors.min_speed_base + factors.min_speed_slope * slow / 100.0))
    return float(penalty)


def driving_score(rc_pct, penalty):
    """Driving score DS = RC × P, in percent. Scalars give a float; same-shaped arrays give an array."""
    ds = np.multiply(np.asarray(rc_pct, dtype=np.float64), np.asarray(penalty, dtype=np.float64))
    return float(ds) if ds.ndim == 0 else ds


def is_success(rc_pct: float, counts: Mapping[str, int]) -> bool:
    """Bench2Drive success: the route is completed (RC = 100 %) with no infraction except ``min_speed``."""
    counts = _checked_counts(counts)
    clean = all(n == 0 for infraction, n in counts.items() if infraction != MIN_SPEED)
    return bool(rc_pct >= _RC_COMPLETE_PCT and clean)


# ------------------------------------------------------------------------------------------------------
# speed ratios: LB2 min speed and Bench2Drive efficiency
# ------------------------------------------------------------------------------------------------------
def _speed_pair(ego_speed, background_speed) -> tuple[np.ndarray, np.ndarray]:
    ego = np.asarray(ego_speed, dtype=np.float64)
    bg = np.asarray(background_speed, dtype=np.float64)
    if ego.ndim != 1 or ego.shape != bg.shape:
        raise ValueError(f"ego_speed and background_speed must both be (T,); got {ego.shape} and {bg.shape}")
    return ego, bg


def min_speed_checkpoints(
    ego_speed, background_speed, progress_m, route_length_m: float, n: int = 4, final_fraction: float = 0.95
) -> tuple[np.ndarray, np.ndarray]:
    """LB2 min-speed checkpoints (``MinimumSpeedRouteTest``): ego mean speed as a percentage of the
    background mean speed, over the frames between checkpoints ``route_length_m / n`` apart along the route.

    ego_speed, background_speed, progress_m: ``(T,)`` per frame — m/s; m/s, NaN where no background
    traffic was near (such frames count for neither mean); route progress [m], non-decreasing.
    A checkpoint closes at the first frame whose progress is more than ``route_length_m / n`` past where
    the last one closed, over the frames before it; at the end of the route the open one closes too if
    progress exceeds ``final_fraction`` of the route (LB2: routes end at about 99 %). A route that ends
    early is scored only on the checkpoints it reached. A checkpoint without background traffic
    scores 100, i.e. no penalty; percentages are rounded to 0.01 as in LB2.

    Returns ``(pct (K,), close (K,))``: the K ≤ n + 1 checkpoints reached, each its percentage and the
    index of the frame that closed it (T for the final one).
    """
    ego, bg = _speed_pair(ego_speed, background_speed)
    progress = np.asarray(progress_m, dtype=np.float64)
    if progress.shape != ego.shape:
        raise ValueError(f"progress_m must be (T,) like the speeds; got {progress.shape} and {ego.shape}")
    t = ego.shape[0]
    counted = np.isfinite(bg)
    sums = [np.concatenate([[0.0], np.cumsum(np.where(counted, x, 0.0))]) for x in (ego, bg, counted)]
    step = float(route_length_m) / n
    close, at = [], 0.0
    while (k := int(np.searchsorted(progress, at + step, side="right"))) < t:  # ≤ n checkpoints, not frames
        close.append(k)
        at = float(progress[k])
    if t and progress[-1] > final_fraction * float(route_length_m):
        close.append(t)
    close = np.asarray(close, dtype=np.int64)
    start = np.concatenate([[0], close[:-1]]).astype(np.int64)
    ego_sum, bg_sum, frames = ((c[close] - c[start]) for c in sums)
    pct = np.full(len(close), 100.0)
    scored = (frames > 0) & (bg_sum > _STOPPED_MPS * np.maximum(frames, 1))
    pct[scored] = np.round(ego_sum[scored] / bg_sum[scored] * 100.0, 2)
    return pct, close


#: Bench2Drive's efficiency drops checkpoint percentages above this (a nearly stopped background makes
#: the ratio meaningless): ``tools/efficiency_smoothness_benchmark.py``.
EFFICIENCY_MAX_PCT = 1000.0


def efficiency(ego_speed, background_speed, progress_m, route_length_m: float, n: int = 20) -> float:
    """Bench2Drive efficiency: the mean percentage of its ``n`` = 20 min-speed checkpoints.

    Bench2Drive runs LB2's min-speed test with 20 checkpoints instead of 4 and, instead of penalising
    the slow ones, records every checkpoint; a route's efficiency is the mean of those percentages,
    each ≤ :data:`EFFICIENCY_MAX_PCT` (``tools/efficiency_smoothness_benchmark.py``). So this is
    :func:`min_speed_checkpoints` with ``n`` checkpoints — the same checkpoints along the route, the
    same background (every vehicle near the ego, stopped ones too; a checkpoint without traffic
    scores 100) — averaged. Arguments as there. Returns a percentage (may exceed 100), or nan where no
    checkpoint was reached or every one is above the limit (Bench2Drive skips such a route).
    """
    pct, _ = min_speed_checkpoints(ego_speed, background_speed, progress_m, route_length_m, n=n)
    pct = pct[pct <= EFFICIENCY_MAX_PCT]
    return float(pct.mean()) if pct.size else float("nan")


# ------------------------------------------------------------------------------------------------------
# comfort (nuPlan / Bench2Drive)
# ------------------------------------------------------------------------------------------------------
def comfort(
    x,
    y,
    yaw,
    dt: float = 0.05,
    chunk: int = ComfortLimits.chunk_frames,
    limits: ComfortLimits = ComfortLimits(),
) -> float:
    """Bench2Drive comfort: percentage of ``chunk``-frame chunks in which every frame is comfortable.

    x, y: (T,) ego position, metres, world frame; yaw: (T,) heading, radians (unwrapped here);
    dt: frame period, seconds; chunk: frames per chunk (Bench2Drive: 20). As Bench2Drive's
    ``seg_compute_comfort_metric``: each chunk is smoothed and judged on its own, a shorter last chunk
    is not judged, and a route of at most one chunk is judged whole. Returns a percentage in [0, 100],
    or nan when T is shorter than the Savitzky-Golay window (7 frames).

    Signals (Savitzky-Golay, window 7, order 2, ``delta=dt``):
    velocity and acceleration are the 1st/2nd derivative of the position, projected on the heading
    (longitudinal) and its normal (lateral); yaw rate / yaw acceleration the 1st/2nd derivative of the
    unwrapped yaw. Jerk is the 1st derivative of the acceleration magnitude and longitudinal jerk the
    1st derivative of the longitudinal acceleration, as in nuPlan: a 3rd derivative of an order-2
    fit would be identically zero.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    yaw = np.asarray(yaw, dtype=np.float64)
    if x.ndim != 1 or x.shape != y.shape or x.shape != yaw.shape:
        raise ValueError(f"x, y, yaw must all be (T,); got {x.shape}, {y.shape}, {yaw.shape}")
    chunk = int(chunk)
    if chunk < limits.savgol_window:  # each chunk is smoothed on its own
        raise ValueError(f"chunk must be at least the Savitzky-Golay window ({limits.savgol_window} frames), got {chunk}")
    n_frames = x.shape[0]
    if n_frames < limits.savgol_window:
        return float("nan")

    # imported here: scipy.signal costs ~1 s to import, and every stage process imports this module
    # (for the scores) while only route scoring in the workers needs the filter
    from scipy.signal import savgol_filter

    def sg(signal: np.ndarray, deriv: int) -> np.ndarray:  # along each chunk (the last axis)
        return savgol_filter(
            signal, limits.savgol_window, limits.savgol_polyorder, deriv=deriv, delta=dt, mode="interp", axis=-1
        )

    # 0. the chunks (K, size), the frames of a shorter last one left out
    size = n_frames if n_frames <= chunk else chunk
    k = n_frames // size
    cx, cy, heading = (a[: k * size].reshape(k, size) for a in (x, y, np.unwrap(yaw)))
    # 1. world-frame acceleration from the positions
    accel = sg(np.stack([cx, cy]), deriv=2)  # (2, K, size) m/s²
    # 2. heading frame: longitudinal along the yaw, lateral to its left
    cos, sin = np.cos(heading), np.sin(heading)
    lon_accel = accel[0] * cos + accel[1] * sin
    lat_accel = -accel[0] * sin + accel[1] * cos
    # 3. jerks as derivatives of accelerations (nuPlan's definition)
    jerk = sg(np.hypot(accel[0], accel[1]), deriv=1)
    lon_jerk = sg(lon_accel, deriv=1)
    # 4. yaw rate and yaw acceleration
    yaw_rate = sg(heading, deriv=1)
    yaw_accel = sg(heading, deriv=2)

    lim = limits
    ok = (
        (lon_accel > lim.min_lon_accel_mps2)
        & (lon_accel < lim.max_lon_accel_mps2)
        & (np.abs(lat_accel) < lim.max_abs_lat_accel_mps2)
        & (np.abs(jerk) < lim.max_abs_jerk_mps3)
        & (np.abs(lon_jerk) < lim.max_abs_lon_jerk_mps3)
        & (np.abs(yaw_accel) < lim.max_abs_yaw_accel_radps2)
        & (np.abs(yaw_rate) < lim.max_abs_yaw_rate_radps)
    )
    # 5. a chunk passes when all its frames do
    return float(np.mean(ok.all(axis=1)) * 100.0)


# ------------------------------------------------------------------------------------------------------
# aggregates with bootstrap confidence intervals
# ------------------------------------------------------------------------------------------------------
def _as_1d(values, name: str = "values") -> np.ndarray:
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 1:
        raise ValueError(f"{name} must be (N,), got shape {v.shape}")
    return v


def resample_means(values: np.ndarray, rng: np.random.Generator, n_boot: int) -> np.ndarray:
    """Bootstrap means of ``values`` (N,) or (N, K) with N ≥ 1 (rows resampled jointly): (n_boot,) or
    (n_boot, K); all resamples drawn in one call. The one resampling of every bootstrap here."""
    idx = rng.integers(0, values.shape[0], size=(n_boot, values.shape[0]))  # (n_boot, N) route indices
    return values[idx].mean(axis=1)


def percentile_interval(point: float, boots: np.ndarray, level: float) -> tuple[float, float]:
    """The percentile interval ``(lo, hi)`` of bootstrap statistics ``boots`` (finite) at ``level``,
    clamped so that float noise never puts the point estimate outside its own interval."""
    alpha = (1.0 - level) / 2.0
    lo, hi = np.quantile(boots, [alpha, 1.0 - alpha])
    return float(min(lo, point)), float(max(hi, point))


def _percentile_ci(values: np.ndarray, n_boot: int, level: float, seed: int) -> tuple[float, float, float]:
    """Percentile bootstrap of the mean of a finite (N,) array."""
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    n = values.shape[0]
    if n == 0:
        return (float("nan"),) * 3
    mean = float(values.mean())
    if n == 1:
        return mean, mean, mean
    return mean, *percentile_interval(mean, resample_means(values, np.random.default_rng(seed), n_boot), level)


def bootstrap_ci(
    values, n_boot: int = 2000, level: float = 0.95, seed: int = 0
) -> tuple[float, float, float]:
    """Mean of (N,) per-route values and its percentile-bootstrap CI: (mean, lo, hi).

    NaN entries (a metric undefined on that route, e.g. comfort of a 3-frame route) are dropped.
    N == 0 gives (nan, nan, nan); N == 1 gives a zero-width interval (v, v, v).
    """
    v = _as_1d(values)
    return _percentile_ci(v[~np.isnan(v)], n_boot, level, seed)


def paired_bootstrap_diff(
    a, b, n_boot: int = 2000, level: float = 0.95, seed: int = 0
) -> tuple[float, float, float]:
    """Paired comparison of two drivers on the same routes: mean of a − b and its bootstrap CI.

    a, b: (N,) per-route values, index i being the same route for both. Resampling route indices
    jointly keeps the route difficulty shared by both drivers out of the interval. Pairs with a
    NaN on either side are dropped.
    """
    a = _as_1d(a, "a")
    b = _as_1d(b, "b")
    if a.shape != b.shape:
        raise ValueError(f"a and b must be the same routes; got shapes {a.shape} and {b.shape}")
    diff = a - b
    return _percentile_ci(diff[~np.isnan(diff)], n_boot, level, seed)


def success_rate(success) -> float:
    """Success rate in percent of (N,) bool per-route successes; nan for N == 0."""
    s = np.asarray(success, dtype=bool).reshape(-1)
    return float(s.mean() * 100.0) if s.size else float("nan")


def multi_ability(success, abilities) -> dict[str, float]:
    """Bench2Drive multi-ability: success rate (percent) per ability, plus their unweighted "mean".

    success: (N,) bool; abilities: (N,) str, the ability of each route's scenario (DESIGN §3 table).
    A label naming several abilities separated by "/" ("Merging / Emergency Brake") counts toward
    each of them, as Bench2Drive scenarios do. Keys are sorted; "mean" is nan without routes.
    """
    s = np.asarray(success, dtype=bool).reshape(-1)
    labels = np.asarray(abilities, dtype=object).reshape(-1)
    if s.shape != labels.shape:
        raise ValueError(f"success and abilities must both be (N,); got {s.shape} and {labels.shape}")
    # Expand multi-ability labels into (route, ability) pairs.
    route_idx, names = [], []
    for i, label in enumerate(labels):
        for name in str(label).split("/"):
            if name.strip():
                route_idx.append(i)
                names.append(name.strip())
    route_idx = np.asarray(route_idx, dtype=np.int64)
    names = np.asarray(names, dtype=object)
    out = {name: success_rate(s[route_idx[names == name]]) for name in sorted(set(names.tolist()))}
    out["mean"] = float(np.mean(list(out.values()))) if out else float("nan")
    return out


def summarize(
    ds, success, rc, seed: int = 0, n_boot: int = 2000, level: float = 0.95
) -> dict[str, float | int]:
    """Benchmark summary over N routes: mean and bootstrap CI of DS, SR and RC, plus ``n_routes``.

    ds: (N,) driving scores, percent; success: (N,) bool; rc: (N,) route completion, percent.
    Keys: ``{ds,sr,rc}_mean``, ``{ds,sr,rc}_lo``, ``{ds,sr,rc}_hi`` (percent) and ``n_routes``.
    The three CIs use the same seed, hence the same route resamples.
    """
    ds = _as_1d(ds, "ds")
    rc = _as_1d(rc, "rc")
    sr = np.asarray(success, dtype=bool).astype(np.float64) * 100.0
    if not ds.shape == rc.shape == sr.shape:
        raise ValueError(f"ds, success, rc must all be (N,); got {ds.shape}, {sr.shape}, {rc.shape}")
    out: dict[str, float | int] = {}
    for key, values in (("ds", ds), ("sr", sr), ("rc", rc)):
        mean, lo, hi = bootstrap_ci(values, n_boot=n_boot, level=level, seed=seed)
        out[f"{key}_mean"], out[f"{key}_lo"], out[f"{key}_hi"] = mean, lo, hi
    out["n_routes"] = int(ds.shape[0])
    return out
