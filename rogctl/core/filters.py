"""The post-training data filters of App. D.6 as named polars expressions (TakeAD's rules plus the
observability rule), applied in order with the rows each removes reported.

Event-level statistics (mean speed of an event, mean and final speed of its post-takeover segment)
are computed on the unfiltered collection, so a rule's verdict does not depend on what an earlier
rule removed. An event is one takeover: (run_id, route_id, event_id).
"""

from __future__ import annotations

from dataclasses import dataclass

import polars as pl

from rogctl.core.kinematics import EGO_PARAMS

EVENT = ["run_id", "route_id", "event_id"]


@dataclass(frozen=True)
class FilterThresholds:
    """App. D.6 (after TakeAD): speed thresholds [m/s] and the steering threshold [rad]."""

    target_speed_disagreement: float = 0.5  # |student − expert target speed| above this is informative
    overspeed_ratio: float = 1.1  # ego faster than 1.1 × the expert's target speed is informative
    steer_deviation_rad: float = 0.2  # |student − expert steer| at least this (wheel angle) is informative
    stuck_event_speed: float = 0.5  # events whose mean speed is below this are stuck
    stuck_post_speed: float = 0.3  # post segments whose mean and final speed are below this are stuck
    steer_gain_rad: float = EGO_PARAMS.steer_gain  # normalized steer → wheel angle [rad]


def discrepancy(t: FilterThresholds) -> pl.Expr:
    """Keep: a meaningful student–expert discrepancy in speed OR steering (OR-combined)."""
    # polars orders NaN above every number, so a missing proposal (NaN) must become null first.
    col = lambda name: pl.col(name).fill_nan(None)  # noqa: E731
    speed = (col("student_target_speed") - col("expert_target_speed")).abs() > t.target_speed_disagreement
    overspeed = col("ego_speed") > t.overspeed_ratio * col("expert_target_speed")
    steer = (col("student_steer") - col("expert_steer")).abs() * t.steer_gain_rad >= t.steer_deviation_rad
    return (speed | overspeed | steer).fill_null(False)


def stuck_event(t: FilterThresholds) -> pl.Expr:
    """Drop: the whole event is (nearly) stationary."""
    return pl.col("ego_speed").mean().over(EVENT) < t.stuck_event_speed


def stuck_post_segment(t: FilterThresholds) -> pl.Expr:
    """Drop: a post-takeover segment whose mean and final speed both stay low."""
    post = pl.col("phase") == "post"
    seg = EVENT + ["phase"]
    mean_low = pl.col("ego_speed").mean().over(seg) < t.stuck_post_speed
    final_low = pl.col("ego_speed").sort_by("frame").last().over(seg) < t.stuck_post_speed
    return post & mean_low & final_low


def unobservable_pre_collision() -> pl.Expr:
    """Drop: pre-takeover collision frames whose responsible actor the student could not see."""
    return (pl.col("phase") == "pre") & pl.col("event_type").str.starts_with("collision") & ~pl.col("actor_visible")


@dataclass
class FilterReport:
    rows_in: int
    removed: list[tuple[str, int]]  # (rule, rows removed), in order
    kept: pl.DataFrame  # counts by phase and trigger (paper Tab. 8)


def apply_filters(df: pl.DataFrame, thresholds: FilterThresholds = FilterThresholds(), observability: bool = True) -> tuple[pl.DataFrame, FilterReport]:
    """Apply the rules in order: stuck events, stuck post segments, observability, discrepancy."""
    t = thresholds
    flagged = df.with_columns(
        stuck_event(t).alias("_stuck_event"),
        stuck_post_segment(t).alias("_stuck_post"),
        unobservable_pre_collision().alias("_unobservable"),
        discrepancy(t).alias("_discrepancy"),
    )
    rules = [("stuck event (mean speed < 0.5 m/s)", ~pl.col("_stuck_event")), ("stuck post segment (mean & final < 0.3 m/s)", ~pl.col("_stuck_post"))]
    if observability:
        rules.append(("observability (pre collision, actor not visible)", ~pl.col("_unobservable")))
    rules.append(("no discrepancy (speed / overspeed / steer)", pl.col("_discrepancy")))
    removed = []
    for name, keep in rules:
        before = flagged.height
        flagged = flagged.filter(keep)
        removed.append((name, before - flagged.height))
    out = flagged.drop([c for c in flagged.columns if c.startswith("_")])
    kept = out.group_by(["phase", "trigger"]).len().rename({"len": "samples"}).sort(["trigger", "phase"])
    return out, FilterReport(df.height, removed, kept)
