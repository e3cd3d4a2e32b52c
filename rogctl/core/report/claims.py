"""The paper's claims C1–C9, each measured on our artifacts with a 95 % CI and a verdict.

A claim is an effect with an expected sign (e.g. RoG-DAgger − pre-trained DS > 0). The verdict is
:func:`verdict` of its estimate: 'holds' when the CI lies on the expected side of zero, 'reversed'
when it lies on the other side, 'not significant' when it contains zero. A claim whose inputs are
missing gets 'missing input' and the make target(s) that build them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import polars as pl

from rogctl.core.report.artifacts import (
    ABLATIONS,
    DIAGNOSE,
    DRIVERS,
    FULL,
    PRETRAIN,
    PRETRAINED,
    Artifacts,
    eval_path,
)
from rogctl.core.report.render import Column, ReportTable, Tabular
from rogctl.core.report.stats import Estimate, boot_means, boot_sums, from_boot, paired_ci, paired_values, rng_for
from rogctl.core.report.tables import diagnose_rates, diagnose_windows, split_routes, stream

HOLDS = "holds"
NOT_SIGNIFICANT = "not significant"
REVERSED = "reversed"
UNDEFINED = "undefined"
MISSING = "missing input"
#: TTC threshold of the paper's Fig. 1 [s].
TTC_CRITICAL_S = 2.0


def verdict(mean: float, lo: float, hi: float, expected_sign: int) -> str:
    """The verdict on an effect ``mean`` with CI ``[lo, hi]`` whose claim says ``sign(effect) ==
    expected_sign`` (+1 or −1): 'holds' if the whole CI is on the expected side of 0, 'reversed' if
    it is on the other side, 'not significant' if it contains 0, 'undefined' if any bound is not
    finite (no data to compare)."""
    if expected_sign not in (1, -1):
        raise ValueError(f"expected_sign must be +1 or -1, got {expected_sign!r}")
    if not all(np.isfinite(v) for v in (mean, lo, hi)):
        return UNDEFINED
    low, high = sorted((expected_sign * lo, expected_sign * hi))
    if low > 0:
        return HOLDS
    if high < 0:
        return REVERSED
    return NOT_SIGNIFICANT


@dataclass(frozen=True)
class Claim:
    id: str
    claim: str
    measure: str
    expected_sign: int
    estimate: Estimate | None  # None when an input is missing
    missing: tuple[str, ...] = ()  # the make commands that build the missing inputs

    @property
    def verdict(self) -> str:
        if self.estimate is None:
            return MISSING
        e = self.estimate
        return verdict(e.mean, e.lo, e.hi, self.expected_sign)


# ------------------------------------------------------------------------------------------------------
# the measurements
# ------------------------------------------------------------------------------------------------------
def diagnose_effects(art: Artifacts, seed: int) -> tuple[Estimate, Estimate, tuple[int, int]]:
    """C1: (pre(W_max) − post, pre(W_min) − pre(W_max)) collision rates [pp], events resampled
    jointly (one event contributes to all rows), and the two windows used."""
    df = art.diagnose()
    windows = diagnose_windows(art)
    keys, point, boots = diagnose_rates(df, windows, seed)
    n_events = df.select("route_id", "event_id").unique().height
    short, long_ = keys.index(("pre-takeover", min(windows))), keys.index(("pre-takeover", max(windows)))
    post = len(keys) - 1
    pre_post = from_boot(float(point[long_] - point[post]), boots[:, long_] - boots[:, post], n_events)
    short_long = from_boot(float(point[short] - point[long_]), boots[:, short] - boots[:, long_], n_events)
    return pre_post, short_long, (min(windows), max(windows))


def gain_difference(art: Artifacts, seed: int) -> Estimate:
    """C7: (RoG-DAgger − pre-trained DS on generalization) − (same on base), paired within each split,
    the splits resampled independently."""
    full, pre = art.eval_routes(FULL, "ood"), art.eval_routes(PRETRAINED, "ood")
    d_base = paired_values(split_routes(full, "base"), split_routes(pre, "base"), "ds")
    d_gen = paired_values(split_routes(full, "generalization"), split_routes(pre, "generalization"), "ds")
    if d_base.size == 0 or d_gen.size == 0:
        return Estimate.missing()
    rng = rng_for(seed, stream("claim", "C7"))
    boots = boot_means(d_gen, rng) - boot_means(d_base, rng)
    return from_boot(float(d_gen.mean() - d_base.mean()), boots, d_base.size + d_gen.size)


def critical_ttc_counts(df: pl.DataFrame, threshold_s: float = TTC_CRITICAL_S) -> np.ndarray:
    """Per route: (frames, frames with TTC ≤ threshold) as (R, 2); inf TTC (no overlap) is not critical."""
    counts = df.group_by("route_id").agg(pl.len().alias("n"), (pl.col("ttc") <= threshold_s).sum().alias("c")).sort("route_id")
    return counts.select("n", "c").to_numpy().astype(np.float64)


def ttc_shift_effect(art: Artifacts, seed: int) -> Estimate:
    """C9: share of frames with TTC ≤ 2 s in the pre-trained student's closed-loop id runs minus the
    share in the pre-training data [pp]; routes resampled (independently in the two sources)."""
    closed = critical_ttc_counts(art.eval_frames(PRETRAINED, "id"))
    data = critical_ttc_counts(art.samples(PRETRAIN, ["route_id", "ttc"]))
    if closed.size == 0 or data.size == 0:
        return Estimate.missing()
    rng = rng_for(seed, stream("claim", "C9"))
    b_closed, b_data = boot_sums(closed, rng), boot_sums(data, rng)
    with np.errstate(invalid="ignore", divide="ignore"):
        boots = 100.0 * (b_closed[:, 1] / b_closed[:, 0] - b_data[:, 1] / b_data[:, 0])
    point = 100.0 * (closed[:, 1].sum() / closed[:, 0].sum() - data[:, 1].sum() / data[:, 0].sum())
    return from_boot(float(point), boots, len(closed) + len(data))


# ------------------------------------------------------------------------------------------------------
# the claims
# ------------------------------------------------------------------------------------------------------
def _paired(art: Artifacts, a: str, b: str, bench: str, column: str, seed: int) -> Callable[[], Estimate]:
    return lambda: paired_ci(art.eval_routes(a, bench), art.eval_routes(b, bench), column, seed)


def _id_pair(a: str, b: str) -> tuple[str, str]:
    return eval_path(a, "id"), eval_path(b, "id")


def measure_claims(art: Artifacts, seed: int) -> list[Claim]:
    """Every claim, in order, measured on the artifacts that exist."""
    specs: list[tuple[str, str, str, int, tuple[str, ...], Callable[[], Estimate]]] = []
    c1: dict[str, Estimate] = {}

    def c1_part(k: int) -> Callable[[], Estimate]:
        def compute() -> Estimate:
            if not c1:
                pre_post, short_long, _ = diagnose_effects(art, seed)
                c1.update(pre_post=pre_post, short_long=short_long)
            return c1["pre_post" if k == 0 else "short_long"]

        return compute

    w_min, w_max = (min(diagnose_windows(art)), max(diagnose_windows(art))) if art.exists(DIAGNOSE) else (20, 40)
    specs += [
        ("C1", "PDM-Lite's plans at pre-takeover states often still collide; after takeover they rarely do (App. D.1)",
         f"collision rate pre (W={w_max}) − post [pp]", +1, (DIAGNOSE,), c1_part(0)),
        ("C1", "Closer to the collision, pre-takeover plans collide more often (App. D.1)",
         f"collision rate pre (W={w_min}) − pre (W={w_max}) [pp]", +1, (DIAGNOSE,), c1_part(1)),
    ]
    for col, unit in (("ds", "DS"), ("success", "SR")):
        specs.append(("C2", "RoG-DAgger improves the pre-trained student (Sec. 4.2, Tab. 1)", f"id {unit}: RoG-DAgger − pre-trained [pp]",
                      +1, _id_pair(FULL, PRETRAINED), _paired(art, FULL, PRETRAINED, "id", col, seed)))
    for col, unit in (("ds", "DS"), ("success", "SR")):
        specs.append(("C3", "RoG-DAgger beats conventional DAgger with PDM-Lite (Sec. 4.4, Tab. 3)", f"id {unit}: RoG-DAgger − PDM-Lite DAgger [pp]",
                      +1, _id_pair(FULL, "pdm_dagger"), _paired(art, FULL, "pdm_dagger", "id", col, seed)))
    for abl in ABLATIONS:
        for col, unit in (("ds", "DS"), ("success", "SR")):
            specs.append(("C4", "Each RoG component helps: removing it lowers the score (Sec. 4.4, Tab. 3)",
                          f"id {unit}: {DRIVERS[abl]} − full [pp]", -1, _id_pair(abl, FULL), _paired(art, abl, FULL, "id", col, seed)))
    for col, unit in (("ds", "DS"), ("success", "SR")):
        specs.append(("C5", "Pre-takeover supervision helps: post-takeover-only data scores lower (Sec. 4.4, Tab. 3)",
                      f"id {unit}: post-takeover only − full [pp]", -1, _id_pair("post_only", FULL), _paired(art, "post_only", FULL, "id", col, seed)))
    specs += [
        ("C6", "RoG-Expert alone scores below PDM-Lite alone (Sec. 4.2, Tab. 1)", "id DS: RoG-Expert − PDM-Lite [pp]",
         -1, _id_pair("rog", "pdm_lite"), _paired(art, "rog", "pdm_lite", "id", "ds", seed)),
        ("C7", "Post-training gains more on OOD generalization than on base scenarios (Sec. 4.3, Tab. 2)",
         "ood DS gain (RoG-DAgger − pre-trained): generalization − base [pp]", +1,
         (eval_path(FULL, "ood"), eval_path(PRETRAINED, "ood")), lambda: gain_difference(art, seed)),
        ("C8", "RoG-DAgger improves long-horizon driving (Sec. 4.2, Tab. 1)", "long DS: RoG-DAgger − pre-trained [pp]", +1,
         (eval_path(FULL, "long"), eval_path(PRETRAINED, "long")), _paired(art, FULL, PRETRAINED, "long", "ds", seed)),
        ("C9", "Closed-loop inference visits lower TTCs than the pre-training data (Fig. 1)",
         f"share of frames with TTC ≤ {TTC_CRITICAL_S:g} s: closed loop − pre-training data [pp]", +1,
         (eval_path(PRETRAINED, "id", "frames"), PRETRAIN), lambda: ttc_shift_effect(art, seed)),
    ]
    claims = []
    for cid, text, measure, sign, inputs, compute in specs:
        missing = tuple(art.make_command(r) for r in inputs if not art.exists(r))
        claims.append(Claim(cid, text, measure, sign, None if missing else compute(), missing))
    return claims


def claims_table(claims: list[Claim]) -> ReportTable:
    rows = []
    for c in claims:
        verdict_text = c.verdict
        if c.missing:
            verdict_text += " (" + ", ".join(f"`{command}`" for command in c.missing) + ")"
        rows.append([c.id, c.claim, c.measure, "> 0" if c.expected_sign > 0 else "< 0", c.estimate, None if c.estimate is None else c.estimate.n, verdict_text])
    columns = [Column("ID", "text"), Column("Claim (paper)", "text"), Column("Measured effect", "text"), Column("Expected", "text"),
               Column("Effect [95 % CI]", "diff", digits=2), Column("n", "int"), Column("Verdict", "text")]
    return ReportTable(
        "claims",
        "The paper's claims, measured",
        "Each claim's effect on our artifacts with its 95 % bootstrap CI (paired over the same routes where "
        "two drivers are compared; over events for C1; over routes of each source for C7 and C9). n: routes, "
        "or events for C1. Verdict: 'holds' when the CI excludes 0 on the expected side, 'reversed' when it "
        "excludes 0 on the other side, 'not significant' otherwise.",
        [Tabular(columns, rows)],
    )
