"""Estimates with 95 % bootstrap confidence intervals, as the report's tables and claims need them.

Plain means over routes and paired differences go through :mod:`rogctl.core.metrics`
(``bootstrap_ci``, ``paired_bootstrap_diff``), so a table shows the very numbers ``rogctl evaluate``
prints. Statistics that are not a mean of per-route values — a harmonic mean of two means, the mean
of per-ability success rates, a collision rate over events (a ratio of sums), a difference between two
independent samples — are bootstrapped here the same way: percentile intervals, all resamples drawn in
one ``rng.integers`` call, ``np.random.default_rng`` seeded explicitly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import polars as pl

from rogctl.core import metrics

N_BOOT = 2000
LEVEL = 0.95


@dataclass(frozen=True)
class Estimate:
    """A point estimate with its 95 % CI and the number of units (routes, events) behind it."""

    mean: float
    lo: float
    hi: float
    n: int

    @property
    def defined(self) -> bool:
        return bool(np.isfinite(self.mean))

    @classmethod
    def missing(cls) -> "Estimate":
        return cls(float("nan"), float("nan"), float("nan"), 0)


class Difference(Estimate):
    """An Estimate of a difference: rendered with its sign (+2.0) whatever the column."""

    @classmethod
    def of(cls, e: Estimate) -> "Difference":
        return cls(e.mean, e.lo, e.hi, e.n)


def mean_ci(values, seed: int) -> Estimate:
    """Mean of (N,) per-route values (NaN dropped) with its bootstrap CI (metrics.bootstrap_ci)."""
    v = np.asarray(values, dtype=np.float64)
    mean, lo, hi = metrics.bootstrap_ci(v, n_boot=N_BOOT, level=LEVEL, seed=seed)
    return Estimate(mean, lo, hi, int(np.isfinite(v).sum()))


def column_ci(df: pl.DataFrame | None, column: str, seed: int) -> Estimate:
    """Mean of a per-route column; success (bool) is taken in percent."""
    if df is None or df.height == 0:
        return Estimate.missing()
    return mean_ci(_values(df, column), seed)


def _values(df: pl.DataFrame, column: str) -> np.ndarray:
    values = df[column].to_numpy().astype(np.float64)
    return values * 100.0 if df.schema[column] == pl.Boolean else values


def paired_ci(a: pl.DataFrame | None, b: pl.DataFrame | None, column: str, seed: int) -> Difference:
    """Mean of ``a − b`` per route over the routes both drivers drove (joined on route_id), with the
    paired bootstrap CI of metrics.paired_bootstrap_diff; n is the number of shared routes."""
    if a is None or b is None:
        return Difference.of(Estimate.missing())
    joined = a.select("route_id", column).join(b.select("route_id", column), on="route_id", suffix="_b")
    if joined.height == 0:
        return Difference.of(Estimate.missing())
    x = _values(joined, column)
    y = _values(joined, column + "_b")
    mean, lo, hi = metrics.paired_bootstrap_diff(x, y, n_boot=N_BOOT, level=LEVEL, seed=seed)
    return Difference(mean, lo, hi, int(np.isfinite(x - y).sum()))


def paired_values(a: pl.DataFrame | None, b: pl.DataFrame | None, column: str) -> np.ndarray:
    """(N,) per-route ``a − b`` over the shared routes (NaN pairs dropped); empty when one is None."""
    if a is None or b is None:
        return np.zeros(0)
    joined = a.select("route_id", column).join(b.select("route_id", column), on="route_id", suffix="_b")
    d = _values(joined, column) - _values(joined, column + "_b")
    return d[np.isfinite(d)]


# ------------------------------------------------------------------------------------------------------
# bootstrap distributions of derived statistics
# ------------------------------------------------------------------------------------------------------
def boot_means(values: np.ndarray, rng: np.random.Generator, n_boot: int = N_BOOT) -> np.ndarray:
    """Bootstrap means of the columns of ``values`` (N,) or (N, K), rows resampled jointly.

    Returns (n_boot,) or (n_boot, K); NaN rows are dropped first (all-NaN → NaN means).
    """
    v = np.asarray(values, dtype=np.float64)
    squeeze = v.ndim == 1
    v = v.reshape(v.shape[0], -1)
    v = v[np.isfinite(v).all(axis=1)]
    out = np.full((n_boot, v.shape[1]), np.nan) if v.shape[0] == 0 else metrics.resample_means(v, rng, n_boot)  # (B, K)
    return out[:, 0] if squeeze else out


def boot_sums(values: np.ndarray, rng: np.random.Generator, n_boot: int = N_BOOT) -> np.ndarray:
    """Bootstrap column sums of (N, K) cluster totals (clusters resampled jointly): (n_boot, K)."""
    v = np.asarray(values, dtype=np.float64).reshape(len(values), -1)
    if v.shape[0] == 0:
        return np.zeros((n_boot, v.shape[1]))
    idx = rng.integers(0, v.shape[0], size=(n_boot, v.shape[0]))
    return v[idx].sum(axis=1)


def from_boot(point: float, boots: np.ndarray, n: int) -> Estimate:
    """Percentile CI of ``boots`` around ``point`` (clamped so the point lies inside its interval)."""
    if not np.isfinite(point):
        return Estimate(float("nan"), float("nan"), float("nan"), n)
    b = boots[np.isfinite(boots)]
    if b.size == 0:
        return Estimate(float(point), float(point), float(point), n)
    return Estimate(float(point), *metrics.percentile_interval(float(point), b, LEVEL), n)


def harmonic_mean(a, b):
    """Elementwise 2ab / (a + b); 0 where a + b = 0 (both scores zero)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        hm = np.where(a + b > 0, 2.0 * a * b / (a + b), 0.0)
    return np.where(np.isfinite(a) & np.isfinite(b), hm, np.nan)


def rng_for(seed: int, *stream: int) -> np.random.Generator:
    """An independent generator per statistic: ``default_rng([seed, *stream])``."""
    return np.random.default_rng([seed, *stream])
