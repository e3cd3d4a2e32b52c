"""App. D.6 filter rules on tiny hand-made tables with known survivors; mix ratio and determinism."""

import math

import polars as pl
import pytest

from rogctl.core.filters import apply_filters
from rogctl.core.mix import mix, parse_ratio


def rows(specs):
    """specs: (event_id, phase, frame, ego_speed, expert_v, student_v, expert_steer, student_steer, event_type, visible)."""
    out = []
    for ev, phase, frame, v, ev_t, st_t, e_s, s_s, etype, vis in specs:
        out.append(dict(run_id="r", route_id="a", event_id=ev, phase=phase, frame=frame, ego_speed=v, expert_target_speed=ev_t, student_target_speed=st_t, expert_steer=e_s, student_steer=s_s, event_type=etype, actor_visible=vis, trigger="infraction"))
    return pl.DataFrame(out)


def test_discrepancy_rule_keeps_speed_or_steer_disagreement():
    df = rows([
        (0, "post", 1, 5.0, 5.0, 5.2, 0.0, 0.0, "x", True),  # agrees: dropped
        (0, "post", 2, 5.0, 5.0, 6.0, 0.0, 0.0, "x", True),  # target speeds differ by 1.0: kept
        (0, "post", 3, 6.0, 5.0, 5.0, 0.0, 0.0, "x", True),  # ego 1.2 × expert target: kept
        (0, "post", 4, 5.0, 5.0, 5.0, 0.0, 0.6, "x", True),  # 0.6 · 0.368 = 0.22 rad ≥ 0.2: kept
        (0, "post", 5, 5.0, 5.0, 5.0, 0.0, 0.5, "x", True),  # 0.18 rad: dropped
        (0, "post", 6, 5.0, 5.0, math.nan, 0.0, math.nan, "x", True),  # no student proposal: dropped
    ])
    out, report = apply_filters(df)
    assert out["frame"].to_list() == [2, 3, 4]
    assert dict(report.removed)["no discrepancy (speed / overspeed / steer)"] == 3


def test_stuck_event_and_stuck_post_segment():
    df = rows([
        (1, "pre", 1, 0.2, 0.0, 3.0, 0, 0, "collision_vehicle", True),
        (1, "post", 2, 0.3, 0.0, 3.0, 0, 0, "collision_vehicle", True),  # event mean 0.25 < 0.5: all dropped
        (2, "pre", 1, 4.0, 0.0, 3.0, 0, 0, "collision_vehicle", True),
        (2, "post", 2, 0.2, 0.0, 3.0, 0, 0, "collision_vehicle", True),
        (2, "post", 3, 0.1, 0.0, 3.0, 0, 0, "collision_vehicle", True),  # post mean & final < 0.3: dropped
        (3, "pre", 1, 4.0, 0.0, 3.0, 0, 0, "collision_vehicle", True),
        (3, "post", 2, 0.1, 0.0, 3.0, 0, 0, "collision_vehicle", True),
        (3, "post", 3, 1.0, 0.0, 3.0, 0, 0, "collision_vehicle", True),  # final speed 1.0: kept
    ])
    out, report = apply_filters(df)
    assert sorted(zip(out["event_id"], out["frame"])) == [(2, 1), (3, 1), (3, 2), (3, 3)]
    removed = dict(report.removed)
    assert removed["stuck event (mean speed < 0.5 m/s)"] == 2
    assert removed["stuck post segment (mean & final < 0.3 m/s)"] == 2


def test_observability_rule_and_its_switch():
    df = rows([
        (4, "pre", 1, 5.0, 0.0, 3.0, 0, 0, "collision_vehicle", False),  # unobservable pre collision: dropped
        (4, "pre", 2, 5.0, 0.0, 3.0, 0, 0, "collision_vehicle", True),
        (4, "post", 3, 5.0, 0.0, 3.0, 0, 0, "collision_vehicle", False),  # post frames are kept
        (5, "pre", 1, 5.0, 0.0, 3.0, 0, 0, "red_light", False),  # not a collision: kept
    ])
    out, _ = apply_filters(df)
    assert sorted(zip(out["event_id"], out["frame"])) == [(4, 2), (4, 3), (5, 1)]
    out2, report2 = apply_filters(df, observability=False)
    assert out2.height == 4 and all("observability" not in name for name, _ in report2.removed)


def test_kept_counts_by_phase_and_trigger():
    infraction = rows([(6, "pre", 1, 5.0, 0.0, 3.0, 0, 0, "collision_vehicle", True), (6, "post", 2, 5.0, 0.0, 3.0, 0, 0, "collision_vehicle", True),
                       (6, "post", 3, 5.0, 0.0, 3.0, 0, 0, "collision_vehicle", True)])  # fmt: skip
    solvability = rows([(0, "post", f, 5.0, 0.0, 3.0, 0, 0, "replan_failure", True) for f in (1, 2, 3, 4)] +
                       [(0, "post", 5, 5.0, 5.0, 5.0, 0, 0, "replan_failure", True)])  # fmt: skip  # agrees: dropped
    solvability = solvability.with_columns(pl.lit("solvability").alias("trigger"), pl.lit("s").alias("run_id"))
    _, report = apply_filters(pl.concat([infraction, solvability]))
    assert report.kept.rows() == [("post", "infraction", 2), ("pre", "infraction", 1), ("post", "solvability", 4)]


def test_mix_ratio_and_determinism():
    post = pl.DataFrame({"x": list(range(30)), "phase": ["post"] * 20 + ["pre"] * 10, "source": ["post"] * 30})
    pre = pl.DataFrame({"x": list(range(100, 200)), "phase": ["pretrain"] * 100, "source": ["pretrain"] * 100})
    a = mix(post, pre, parse_ratio("3:1"), seed=1)
    b = mix(post, pre, parse_ratio("3:1"), seed=1)
    c = mix(post, pre, parse_ratio("3:1"), seed=2)
    assert a.equals(b) and not a.equals(c)
    assert (a["source"] == "post").sum() == 30 and (a["source"] == "pretrain").sum() == 10
    only = mix(post, None, (3, 1), seed=1, phases=("post",))
    assert only.height == 20 and set(only["phase"]) == {"post"}


@pytest.mark.parametrize("bad", ["0:1", "3:0", "3", "a:b", "-1:2"])
def test_bad_ratios_are_refused(bad):
    with pytest.raises(ValueError, match="--ratio"):
        parse_ratio(bad)
