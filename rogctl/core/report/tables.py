"""The study's tables (DESIGN §10), each computed from the artifacts — never typed in.

One builder per paper table, ``build_<name>(art, seed) -> ReportTable``:

=================  ==========================================================================
main               Tab. 1: id DS/SR and long DS/RC per driver, privileged / pre-trained / post-trained
ood                Tab. 2: OOD base and generalization DS/SR and their harmonic means
ablation           Tab. 3: the ablations, PDM-Lite DAgger and the full method on id
failures           Tab. 5: why the pre-trained student fails on id
diagnose           App. D.1 (Tab. 6): PDM-Lite's pre/post-takeover plan collision rates
data               Tab. 8: post-training data by phase and trigger, filter removals, the mix
abilities          Tab. 10: efficiency, comfort, multi-ability success per driver on id
ood_scenarios      Tab. 9 and 11 (Fail2Drive): HM(DS, SR) per OOD class, DS and SR per scenario
=================  ==========================================================================

Every mean comes with its 95 % bootstrap CI and the number of routes (or events) behind it; each
post-trained driver is compared with the pre-trained student on the same routes (paired on
``route_id``). Drivers without an evaluation file are left out and listed in the table's notes.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable

import numpy as np
import polars as pl

from rogctl.core.diagnose import diagnose_table
from rogctl.core.metrics import INFRACTION_TYPES, MIN_SPEED
from rogctl.core.report.artifacts import (
    ABLATIONS,
    COLLECT_RUNS,
    DIAGNOSE,
    DRIVERS,
    FULL,
    GROUPS,
    MIXED,
    POST,
    POST_TRAINED,
    PRETRAIN,
    PRETRAINED,
    PRIVILEGED,
    Artifacts,
    collect_path,
    eval_path,
)
from rogctl.core.report.cost import build_cost
from rogctl.core.report.render import Column, ReportTable, Section, Tabular
from rogctl.core.report.stats import (
    N_BOOT,
    Difference,
    Estimate,
    boot_means,
    boot_sums,
    column_ci,
    from_boot,
    harmonic_mean,
    mean_ci,
    paired_ci,
    rng_for,
)

#: The paper's App. D.1 collision rates [%] for PDM-Lite's plans (Tab. 6), by (split, window).
PAPER_DIAGNOSE_RATES = {("pre-takeover", 20): 43.18, ("pre-takeover", 40): 29.58, ("post-takeover", 40): 0.47}
DIAGNOSE_WINDOWS = (20, 40)

INFRACTION_NAMES = {
    "collision_pedestrian": "Collision with pedestrian",
    "collision_vehicle": "Collision with vehicle",
    "collision_static": "Collision with static object",
    "red_light": "Red light",
    "stop_sign": "Stop sign",
    "scenario_timeout": "Scenario timeout",
    "outside_lanes": "Outside lanes",
    "route_deviation": "Route deviation",
    "agent_blocked": "Agent blocked",
    "route_timeout": "Route timeout",
    "min_speed": "Min speed",
}
COLLISIONS = ("collision_vehicle", "collision_static", "collision_pedestrian")
#: Bench2Drive's ability order (Tab. 10); abilities not listed follow alphabetically.
ABILITY_ORDER = ("Merging", "Overtaking", "Emergency Brake", "Give Way", "Traffic Sign")
OOD_CLASS_ORDER = ("behaviour", "visual-lateral", "visual-longitudinal", "robustness")
#: Ablation flags (trajectory-and-speed expansion, solvability-aware run, FoV alignment, takeover data)
#: of Tab. 3, per driver.
ABLATION_FLAGS = {
    "abl_no_expansion": ("−", "+", "+", "pre + post"),
    "abl_no_solvability": ("+", "−", "+", "pre + post"),
    "abl_no_fov": ("+", "+", "−", "pre + post"),
    "post_only": ("+", "+", "+", "post only"),
    "pdm_dagger": ("−", "−", "−", "pre + post"),
    FULL: ("+", "+", "+", "pre + post"),
}
EVENT_TYPE_NAMES = {
    "collision": "Collision",
    "red_light": "Red-light infraction",
    "outside_lanes": "Out-of-lane infraction",
    "replan_success": "Replan success",
    "repeated_replan_success": "Repeated replan success",
    "replan_failure": "Replan failure",
    "restart": "Restart",
}
TRIGGER_NAMES = {"infraction": "Infraction", "solvability": "Solvability-aware takeover", "restart": "Restart"}
#: The rows of the paper's Tab. 8 (b): each trigger and its event types (restart has none below it),
#: listed even where a run had none of them — a 0 says the trigger was on and never fired.
TRIGGER_EVENT_GROUPS = {"infraction": ("collision", "red_light", "outside_lanes"), "solvability": ("replan_success", "repeated_replan_success", "replan_failure"), "restart": ()}


def stream(*keys: object) -> int:
    """A stable bootstrap stream number for a statistic, from its name (independent resamples). The
    names leave the driver out: every driver's statistic on the same routes resamples them alike
    (common random numbers), so identical results get identical intervals."""
    return zlib.crc32("/".join(map(str, keys)).encode())


def _missing_drivers_note(art: Artifacts, drivers, bench: str) -> list[str]:
    absent = [d for d in drivers if not art.exists(eval_path(d, bench))]
    if not absent:
        return []
    return [f"Not evaluated on {bench} (left out): {', '.join(absent)}; build with `make data/eval/<driver>_{bench}.parquet`."]


def _grouped(drivers_present: list[str], row: Callable[[str], list]) -> list:
    """Rows in report order under the paper's group headings (groups without a driver are left out)."""
    rows: list = []
    for label, members in GROUPS:
        chosen = [d for d in members if d in drivers_present]
        if chosen:
            rows.append(Section(label))
            rows += [row(d) for d in chosen]
    return rows


# ------------------------------------------------------------------------------------------------------
# Tab. 1
# ------------------------------------------------------------------------------------------------------
MAIN_DRIVERS = (*PRIVILEGED, PRETRAINED, "pdm_dagger", FULL)


def build_main(art: Artifacts, seed: int) -> ReportTable:
    ids = art.evaluated("id", MAIN_DRIVERS)
    longs = art.evaluated("long", MAIN_DRIVERS)
    present = [d for d in MAIN_DRIVERS if d in ids or d in longs]

    def row(d: str) -> list:
        i, lg = ids.get(d), longs.get(d)
        post = d in POST_TRAINED
        return [
            DRIVERS[d],
            column_ci(i, "ds", seed), column_ci(i, "success", seed), None if i is None else i.height,
            column_ci(lg, "ds", seed), column_ci(lg, "rc", seed), None if lg is None else lg.height,
            paired_ci(i, ids.get(PRETRAINED), "ds", seed) if post else None,
            paired_ci(lg, longs.get(PRETRAINED), "ds", seed) if post else None,
        ]

    columns = [
        Column("Method", "text"),
        Column("DS", group="id"), Column("SR", group="id"), Column("n", "int", group="id"),
        Column("DS", group="long"), Column("RC", group="long"), Column("n", "int", group="long"),
        Column("id DS", "diff", group="Δ vs pre-trained"), Column("long DS", "diff", group="Δ vs pre-trained"),
    ]
    return ReportTable(
        "main",
        "Closed-loop performance on the id and long benchmarks (paper Tab. 1)",
        "id plays Bench2Drive's role (DS, SR), long plays Longest6 v2's (DS, RC, with the min-speed "
        "penalty). Means over routes with 95 % bootstrap CIs; n = routes. Δ: paired difference to the "
        "pre-trained student on the same routes.",
        [Tabular(columns, _grouped(present, row))],
        _missing_drivers_note(art, MAIN_DRIVERS, "id") + _missing_drivers_note(art, MAIN_DRIVERS, "long"),
    )


# ------------------------------------------------------------------------------------------------------
# Tab. 2
# ------------------------------------------------------------------------------------------------------
def split_routes(df: pl.DataFrame | None, split: str) -> pl.DataFrame | None:
    return None if df is None else df.filter(pl.col("split") == split)


def _ds_sr(df: pl.DataFrame, suffix: str = "") -> np.ndarray:
    """(N, 2) per-route DS and success [%] (columns ``ds``/``success`` + ``suffix``)."""
    return np.stack([df["ds" + suffix].to_numpy(), df["success" + suffix].to_numpy().astype(float) * 100.0], axis=1)


def _hm_ds_sr(df: pl.DataFrame, seed: int, key: str) -> Estimate:
    """Harmonic mean of a split's DS and SR (the paper's HM), routes resampled jointly."""
    if df.height == 0:
        return Estimate.missing()
    values = _ds_sr(df)
    point = harmonic_mean(values[:, 0].mean(), values[:, 1].mean())
    return from_boot(float(point), _hm_boots(df, rng_for(seed, stream("hm", key))), len(values))


def _hm_boots(df: pl.DataFrame, rng: np.random.Generator) -> np.ndarray:
    """(N_BOOT,) bootstrap harmonic means of a route set's DS and SR (routes resampled jointly)."""
    boots = boot_means(_ds_sr(df), rng)
    return harmonic_mean(boots[:, 0], boots[:, 1])


def _paired_hm(a: pl.DataFrame, b: pl.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) DS and SR [%] of ``a`` and of ``b`` on the routes both drove, in the same route order."""
    joined = a.select("route_id", "ds", "success").join(b.select("route_id", "ds", "success"), on="route_id", suffix="_b")
    return _ds_sr(joined), _ds_sr(joined, "_b")


def _paired_hm_diffs(a: pl.DataFrame, b: pl.DataFrame, rng: np.random.Generator) -> tuple[float, np.ndarray, int]:
    """HM(DS, SR) of ``a`` minus that of ``b`` on their shared routes, and its (N_BOOT,) bootstrap with
    the shared routes resampled jointly for both: ``(point, boots, n)``."""
    x, y = _paired_hm(a, b)
    if len(x) == 0:
        return float("nan"), np.full(N_BOOT, np.nan), 0
    point = float(harmonic_mean(*x.mean(0)) - harmonic_mean(*y.mean(0)))
    boots = boot_means(np.concatenate([x, y], axis=1), rng)  # (B, 4)
    return point, harmonic_mean(boots[:, 0], boots[:, 1]) - harmonic_mean(boots[:, 2], boots[:, 3]), len(x)


def _paired_hm_diff(a: pl.DataFrame, b: pl.DataFrame, seed: int, key: str) -> Difference:
    point, boots, n = _paired_hm_diffs(a, b, rng_for(seed, stream("hm-diff", key)))
    return Difference.of(from_boot(point, boots, n))


def _paired_hm_diff_mean(a: pl.DataFrame, b: pl.DataFrame, classes: list[str], seed: int) -> Difference:
    """The difference of the per-class HM means: the mean over classes of the per-class differences."""
    parts = [_paired_hm_diffs(a.filter(pl.col("ood_class") == c), b.filter(pl.col("ood_class") == c), rng_for(seed, stream("hm-diff-mean", c))) for c in classes]
    parts = [p for p in parts if p[2] > 0]
    if not parts:
        return Difference.of(Estimate.missing())
    point = float(np.mean([p[0] for p in parts]))
    return Difference.of(from_boot(point, np.mean(np.stack([p[1] for p in parts]), axis=0), sum(p[2] for p in parts)))


def _hm_base_gen_ds(base: pl.DataFrame, gen: pl.DataFrame, seed: int, key: str) -> Estimate:
    """Harmonic mean of base DS and generalization DS (the splits resampled independently)."""
    if base.height == 0 or gen.height == 0:
        return Estimate.missing()
    rng = rng_for(seed, stream("hm-ds", key))
    b, g = base["ds"].to_numpy(), gen["ds"].to_numpy()
    point = harmonic_mean(b.mean(), g.mean())
    return from_boot(float(point), harmonic_mean(boot_means(b, rng), boot_means(g, rng)), base.height + gen.height)


def build_ood(art: Artifacts, seed: int) -> ReportTable:
    ood = art.evaluated("ood")
    pre = ood.get(PRETRAINED)
    rows: list = []

    def row(d: str) -> list:
        df = ood[d]
        base, gen = split_routes(df, "base"), split_routes(df, "generalization")
        cells = [DRIVERS[d]]
        for part, name in ((base, "base"), (gen, "generalization")):
            cells += [column_ci(part, "ds", seed), column_ci(part, "success", seed), _hm_ds_sr(part, seed, name)]
        cells += [_hm_base_gen_ds(base, gen, seed, "base/generalization"), f"{base.height}/{gen.height}"]
        post = d in POST_TRAINED
        cells += [
            paired_ci(base, split_routes(pre, "base"), "ds", seed) if post else None,
            paired_ci(gen, split_routes(pre, "generalization"), "ds", seed) if post else None,
        ]
        return cells

    rows = _grouped(list(ood), row)
    columns = [
        Column("Method", "text"),
        Column("DS", group="Base"), Column("SR", group="Base"), Column("HM", group="Base"),
        Column("DS", group="Generalization"), Column("SR", group="Generalization"), Column("HM", group="Generalization"),
        Column("HM(base DS, gen DS)"), Column("n base/gen", "text"),
        Column("base DS", "diff", group="Δ vs pre-trained"), Column("gen DS", "diff", group="Δ vs pre-trained"),
    ]
    return ReportTable(
        "ood",
        "Closed-loop performance on the OOD benchmark (paper Tab. 2)",
        "ood plays Fail2Drive's role: Base = in-distribution variants, Generalization = shifted variants. "
        "HM per split = harmonic mean of its DS and SR (as the paper's Tab. 2); HM(base DS, gen DS) = "
        "harmonic mean of the two splits' DS. 95 % bootstrap CIs over routes; Δ: paired difference to the "
        "pre-trained student on the same routes.",
        [Tabular(columns, rows)],
        _missing_drivers_note(art, tuple(DRIVERS), "ood"),
    )


# ------------------------------------------------------------------------------------------------------
# Tab. 3
# ------------------------------------------------------------------------------------------------------
ABLATION_ROWS = (("Component", ABLATIONS), ("Takeover data", ("post_only",)), ("Baseline", ("pdm_dagger",)), ("Full method", (FULL,)))


def build_ablation(art: Artifacts, seed: int) -> ReportTable:
    ids = art.evaluated("id", (PRETRAINED, *POST_TRAINED))
    pre = ids.get(PRETRAINED)
    rows: list = []
    if pre is not None:
        rows += [Section("Reference"), [DRIVERS[PRETRAINED], "", "", "", "", column_ci(pre, "ds", seed), column_ci(pre, "success", seed), pre.height, None, None]]
    for label, members in ABLATION_ROWS:
        chosen = [d for d in members if d in ids]
        if chosen:
            rows.append(Section(label))
        for d in chosen:
            df = ids[d]
            rows.append([
                DRIVERS[d], *ABLATION_FLAGS[d],
                column_ci(df, "ds", seed), column_ci(df, "success", seed), df.height,
                paired_ci(df, pre, "ds", seed), paired_ci(df, pre, "success", seed),
            ])
    columns = [
        Column("Variant", "text"),
        Column("Traj.-speed", "text", group="RoG components", align="c"), Column("Solv.-aware", "text", group="RoG components", align="c"),
        Column("FoV align.", "text", group="RoG components", align="c"), Column("Takeover data", "text", align="c"),
        Column("DS", group="id"), Column("SR", group="id"), Column("n", "int", group="id"),
        Column("DS", "diff", group="Δ vs pre-trained"), Column("SR", "diff", group="Δ vs pre-trained"),
    ]
    return ReportTable(
        "ablation",
        "Ablations on the id benchmark (paper Tab. 3)",
        "+ / − : component on / off. PDM-Lite DAgger uses the PDM-Lite expert with the infraction and "
        "restart triggers only. Means with 95 % bootstrap CIs over routes; Δ: paired difference to the "
        "pre-trained student on the same routes. Differences to the full method are in claims C4/C5.",
        [Tabular(columns, rows)],
        _missing_drivers_note(art, (PRETRAINED, *POST_TRAINED), "id"),
    )


# ------------------------------------------------------------------------------------------------------
# Tab. 5
# ------------------------------------------------------------------------------------------------------
FAILURE_TYPES = tuple(t for t in INFRACTION_TYPES if t != MIN_SPEED)  # min speed never fails a route
NO_INFRACTION = "none (route not completed)"


def primary_failures(routes: pl.DataFrame, events: pl.DataFrame | None) -> pl.DataFrame:
    """Failed routes with their primary cause: the first failure-relevant infraction by frame (ties
    broken in INFRACTION_TYPES order); without an events table, the first type with a non-zero count."""
    failed = routes.filter(~pl.col("success")).select("route_id", *[f"n_{t}" for t in INFRACTION_TYPES])
    rank = {t: k for k, t in enumerate(FAILURE_TYPES)}
    if events is not None:
        first = (
            events.filter(pl.col("type").is_in(FAILURE_TYPES) & pl.col("route_id").is_in(failed["route_id"].implode()))
            .with_columns(pl.col("type").replace_strict(rank, return_dtype=pl.Int32).alias("_rank"))
            .sort("route_id", "frame", "_rank")
            .group_by("route_id", maintain_order=True)
            .first()
            .select("route_id", pl.col("type").alias("primary"))
        )
        failed = failed.join(first, on="route_id", how="left")
    else:
        primary = pl.lit(None, dtype=pl.String)
        for t in reversed(FAILURE_TYPES):
            primary = pl.when(pl.col(f"n_{t}") > 0).then(pl.lit(t)).otherwise(primary)
        failed = failed.with_columns(primary.alias("primary"))
    return failed.with_columns(pl.col("primary").fill_null(NO_INFRACTION))


def build_failures(art: Artifacts, seed: int) -> ReportTable:
    routes = art.eval_routes(PRETRAINED, "id")
    events = art.eval_events(PRETRAINED, "id")
    notes = []
    if events is None:
        notes.append(f"{eval_path(PRETRAINED, 'id', 'events')} not found: the primary cause is the first type with a count, in the leaderboard's type order.")
    failed = primary_failures(routes, events)
    n_failed = failed.height

    def share(mask) -> list:
        mask = np.asarray(mask, dtype=bool)
        return [int(mask.sum()), mean_ci(mask * 100.0, seed) if n_failed else Estimate.missing()]

    primary = failed["primary"].to_numpy()
    cause_rows: list = [[INFRACTION_NAMES.get(t, t), *share(primary == t)] for t in (*FAILURE_TYPES, NO_INFRACTION) if (primary == t).any()]
    any_collision = np.zeros(n_failed, dtype=bool)
    kinds = []
    for t in COLLISIONS:
        hit = failed[f"n_{t}"].to_numpy() > 0
        any_collision |= hit
        kinds.append([f"  with {INFRACTION_NAMES[t].split(' with ')[1]}", *share(hit)])
    collision_rows = [
        ["Collision-related failures", *share(any_collision)], *kinds, ["Non-collision failures", *share(~any_collision)],
    ]
    columns = [Column("Category", "text"), Column("Failed routes", "int"), Column("Share of failures [%]")]
    sr = column_ci(routes, "success", seed)
    return ReportTable(
        "failures",
        "Failure breakdown of the pre-trained student on id (paper Tab. 5)",
        f"{n_failed} of {routes.height} routes failed (SR {sr.mean:.1f} %). (a) primary cause: the first "
        "infraction of each failed route (exclusive). (b) collision-related failures: any collision on the "
        "route; the kinds are not exclusive. Shares with 95 % bootstrap CIs over failed routes.",
        [Tabular(columns, cause_rows, "(a) Primary cause (first infraction)"), Tabular(columns, collision_rows, "(b) Collision-related failures")],
        notes,
    )


# ------------------------------------------------------------------------------------------------------
# App. D.1
# ------------------------------------------------------------------------------------------------------
def diagnose_windows(art: Artifacts) -> tuple[int, ...]:
    return tuple(art.provenance(DIAGNOSE).get("windows") or DIAGNOSE_WINDOWS)


def diagnose_event_counts(df: pl.DataFrame, windows: tuple[int, ...]) -> tuple[list[tuple[str, int]], np.ndarray]:
    """Per event (route, event id): (samples, collisions) of each diagnose_table row, as (E, 2·R) with
    the rows (split, window) listed first — the clusters of the event bootstrap."""
    keys = [("pre-takeover", w) for w in sorted(windows)]
    post = df.filter(pl.col("split") == "post")
    post_w = int((-post["frames_to_event"]).max() + 1) if post.height else 0
    keys.append(("post-takeover", post_w))
    exprs = []
    for k, (split, w) in enumerate(keys):
        sel = (pl.col("split") == "pre") & (pl.col("frames_to_event") <= w) if split == "pre-takeover" else pl.col("split") == "post"
        exprs += [sel.sum().alias(f"n{k}"), (sel & pl.col("collides")).sum().alias(f"c{k}")]
    counts = df.group_by("route_id", "event_id").agg(exprs).sort("route_id", "event_id")
    return keys, counts.drop("route_id", "event_id").to_numpy().astype(np.float64)


def diagnose_rates(df: pl.DataFrame, windows: tuple[int, ...], seed: int) -> tuple[list[tuple[str, int]], np.ndarray, np.ndarray]:
    """(row keys, point rates (R,) [%], bootstrap rates (B, R) [%]) with events resampled jointly."""
    keys, counts = diagnose_event_counts(df, windows)
    sums = counts.sum(axis=0)
    boots = boot_sums(counts, rng_for(seed, stream("diagnose")))
    with np.errstate(invalid="ignore", divide="ignore"):
        point = 100.0 * sums[1::2] / sums[0::2]
        boot_rates = 100.0 * boots[:, 1::2] / boots[:, 0::2]
    return keys, point, boot_rates


def build_diagnose(art: Artifacts, seed: int) -> ReportTable:
    df = art.diagnose()
    windows = diagnose_windows(art)
    table = diagnose_table(df, windows)
    keys, point, boots = diagnose_rates(df, windows, seed)
    n_events = df.select("route_id", "event_id").unique().height
    rows = []
    for k, r in enumerate(table.iter_rows(named=True)):
        assert (r["split"], r["window"]) == keys[k]
        rows.append([r["split"].capitalize(), r["window"], r["samples"], r["collision"], from_boot(float(point[k]), boots[:, k], n_events),
                     PAPER_DIAGNOSE_RATES.get((r["split"], r["window"]))])
    columns = [Column("Split", "text"), Column("Window", "int"), Column("Samples", "int"), Column("Collision", "int"),
               Column("Rate [%]", digits=2), Column("Paper rate [%]", "num", digits=2)]
    return ReportTable(
        "diagnose",
        "PDM-Lite plans under rollout: pre- vs post-takeover collisions (paper App. D.1, Tab. 6)",
        f"Collision-triggered PDM-Lite takeovers of the pre-trained student; each frame's PDM-Lite plan is "
        f"rolled out (Alg. 1) against the actor forecasts. Window: the last W student frames before the "
        f"collision (pre) or the takeover window (post). Rate with a 95 % bootstrap CI over the {n_events} "
        f"events. 'Paper rate' is the paper's reported number (CARLA, SimLingo), for reference only.",
        [Tabular(columns, rows)],
    )


# ------------------------------------------------------------------------------------------------------
# Tab. 8
# ------------------------------------------------------------------------------------------------------
def _event_group(event_type: pl.Expr) -> pl.Expr:
    return pl.when(event_type.str.starts_with("collision")).then(pl.lit("collision")).otherwise(event_type)


def _composition(df: pl.DataFrame | None, keys: list[str]) -> dict[tuple, int]:
    if df is None or df.height == 0:
        return {}
    counted = df.with_columns(_event_group(pl.col("event_type")).alias("event_group")).group_by(keys).len()
    return {tuple(r[:-1]): int(r[-1]) for r in counted.iter_rows()}


def build_data(art: Artifacts, seed: int) -> ReportTable:
    post = art.samples(POST)
    collected = [s for s in (art.samples(collect_path(run)) for run in COLLECT_RUNS) if s is not None]
    raw = pl.concat(collected) if collected else None
    takeovers = [t for t in (art.takeovers(run) for run in COLLECT_RUNS) if t is not None]
    events = pl.concat(takeovers) if takeovers else None
    notes = []
    if raw is None:
        notes.append(art.missing_note([collect_path(r) for r in COLLECT_RUNS]) + "; the 'Collected' column is empty.")
    total_kept = post.height

    def cells(kept: int, collected_n: int) -> list:
        """Collected, kept and the kept share [%] of one category."""
        return [None if raw is None else collected_n, kept, 100.0 * kept / total_kept if total_kept else None]

    # (a) phase
    kept_phase, raw_phase = _composition(post, ["phase"]), _composition(raw, ["phase"])
    phase_rows = [[f"{p.capitalize()}-takeover", *cells(kept_phase.get((p,), 0), raw_phase.get((p,), 0))] for p in ("pre", "post")]
    # (b) trigger, then event type within it (collisions of any kind together, as the paper)
    kept_ev, raw_ev = _composition(post, ["trigger", "event_group"]), _composition(raw, ["trigger", "event_group"])
    n_events: dict[tuple, int] = {}
    if events is not None:
        grouped = events.with_columns(_event_group(pl.col("outcome")).alias("g")).group_by("trigger", "g").len()
        n_events = {(t, g): int(n) for t, g, n in grouped.iter_rows()}
    keys = set(kept_ev) | set(raw_ev) | set(n_events)
    order = list(EVENT_TYPE_NAMES)
    trigger_rows: list = []
    for trig in (*TRIGGER_NAMES, *sorted({t for t, _ in keys} - set(TRIGGER_NAMES))):
        seen = {g for t, g in keys if t == trig} - {trig}  # restart's samples are its own event type
        groups = sorted(seen | set(TRIGGER_EVENT_GROUPS.get(trig, ())), key=lambda g: (order.index(g) if g in order else len(order), g))
        rows = [(TRIGGER_NAMES.get(trig, trig), [k for k in keys if k[0] == trig])]
        rows += [(f"  {EVENT_TYPE_NAMES.get(g, g)}", [(trig, g)]) for g in groups]
        for label, members in rows:
            count = lambda d: sum(d.get(k, 0) for k in members)  # noqa: E731
            trigger_rows.append([label, None if events is None else count(n_events), *cells(count(kept_ev), count(raw_ev))])
    # (c) filter rules, from the filter's provenance
    record = art.provenance(POST).get("filter", {})
    removed = record.get("removed", [])
    rows_in = raw.height if raw is not None else total_kept + sum(int(n) for _, n in removed)
    filter_rows = [[str(rule), int(n), 100.0 * int(n) / rows_in if rows_in else None] for rule, n in removed]
    filter_rows.append(["kept", total_kept, 100.0 * total_kept / rows_in if rows_in else None])
    if not removed:
        notes.append(f"{POST} records no per-rule removals in its provenance ('filter': {{'removed': ...}}).")
    if record and "observability" in record:
        notes.append(f"Observability filter {'on' if record['observability'] else 'off'}.")
    tabulars = [
        Tabular([Column("Phase", "text"), Column("Collected", "int"), Column("Kept", "int"), Column("Kept share [%]", "num")], phase_rows, "(a) Takeover phase"),
        Tabular([Column("Trigger / event type", "text"), Column("Events", "int"), Column("Collected", "int"), Column("Kept", "int"), Column("Kept share [%]", "num")],
                trigger_rows, "(b) Collection trigger / event type"),
        Tabular([Column("Filter rule (App. D.6)", "text"), Column("Rows removed", "int"), Column("Share of collected [%]", "num")], filter_rows, "(c) Filter"),
    ]
    mixed = art.samples(MIXED)
    if mixed is not None:
        by_source = {s: n for s, n in mixed.group_by("source").len().iter_rows()}
        tabulars.append(Tabular([Column("Source", "text"), Column("Samples", "int"), Column("Share [%]", "num")],
                                [[s, n, 100.0 * n / mixed.height] for s, n in sorted(by_source.items(), key=lambda kv: kv[0] != "post")], "(d) Mixed training set"))
    return ReportTable(
        "data",
        "Composition of the post-training data (paper Tab. 8)",
        "Samples of the two DAgger collection runs (infraction, solvability; restart on in both) before "
        "('Collected') and after ('Kept', data/post.parquet) the App. D.6 filters; shares are of the kept "
        "samples and normalized within each panel. Events: takeovers in the collection runs. These are "
        "counts of the whole dataset, not estimates, so they carry no CI.",
        tabulars,
        notes,
    )


# ------------------------------------------------------------------------------------------------------
# Tab. 10 (Bench2Drive appendix)
# ------------------------------------------------------------------------------------------------------
def ability_labels(routes: dict[str, pl.DataFrame]) -> list[str]:
    names = {a.strip() for df in routes.values() for label in df["ability"].to_list() for a in str(label).split("/") if a.strip()}
    return [a for a in ABILITY_ORDER if a in names] + sorted(names - set(ABILITY_ORDER))


def ability_success(df: pl.DataFrame, ability: str) -> np.ndarray:
    """(N_a,) success [%] of the routes serving ``ability`` (a 'A / B' label serves both)."""
    serves = df["ability"].str.split("/").list.eval(pl.element().str.strip_chars()).list.contains(ability)
    return df.filter(serves)["success"].to_numpy().astype(np.float64) * 100.0


def multi_ability_ci(df: pl.DataFrame, abilities: list[str], seed: int, key: str) -> tuple[list[Estimate], Estimate]:
    """Success rate per ability and their unweighted mean (metrics.multi_ability's definition), the
    mean's CI by a bootstrap stratified by ability."""
    per, boots = [], []
    for a in abilities:
        v = ability_success(df, a)
        per.append(mean_ci(v, seed))
        if v.size:
            boots.append(boot_means(v, rng_for(seed, stream("ability", key, a))))
    if not boots:
        return per, Estimate.missing()
    point = float(np.mean([e.mean for e in per if e.defined]))
    return per, from_boot(point, np.mean(np.stack(boots), axis=0), df.height)


def build_abilities(art: Artifacts, seed: int) -> ReportTable:
    ids = art.evaluated("id")
    abilities = ability_labels(ids)

    def row(d: str) -> list:
        df = ids[d]
        per, mean = multi_ability_ci(df, abilities, seed, "id")
        efficiency = column_ci(df, "efficiency", seed)
        return [DRIVERS[d], efficiency, efficiency.n, column_ci(df, "comfort", seed), *per, mean, df.height]

    columns = [Column("Method", "text"), Column("Efficiency [%]"), Column("n eff.", "int"), Column("Comfort [%]"),
               *[Column(a, group="Multi-ability SR [%]") for a in abilities], Column("Mean", group="Multi-ability SR [%]"), Column("n", "int")]
    return ReportTable(
        "abilities",
        "Efficiency, comfort and multi-ability success on id (paper Tab. 10)",
        "Efficiency: mean ego / background speed of the 20 checkpoints along the route [%]; comfort: share "
        "of comfortable 20-frame chunks [%]; multi-ability: success rate over the routes of each ability and "
        "their unweighted mean. 95 % bootstrap CIs over routes (the mean's stratified by ability); n = routes; "
        "n eff. = routes with an efficiency: a checkpoint reached whose percentage Bench2Drive keeps (≤ 1000 %).",
        [Tabular(columns, _grouped(list(ids), row))],
        _missing_drivers_note(art, tuple(DRIVERS), "id"),
    )


# ------------------------------------------------------------------------------------------------------
# OOD per class and per scenario
# ------------------------------------------------------------------------------------------------------
def with_ood_class(df: pl.DataFrame) -> pl.DataFrame:
    """Adds ``ood_class`` from the variant (rogctl.core.sim.scenarios.VARIANTS)."""
    from rogctl.core.sim.scenarios import VARIANTS

    mapping = {name: v.ood_class for name, v in VARIANTS.items()}
    return df.with_columns(pl.col("variant").replace_strict(mapping, default="unknown", return_dtype=pl.String).alias("ood_class"))


def _ordered_classes(classes) -> list[str]:
    classes = set(classes)
    return [c for c in OOD_CLASS_ORDER if c in classes] + sorted(classes - set(OOD_CLASS_ORDER))


def build_ood_scenarios(art: Artifacts, seed: int) -> ReportTable:
    ood = {d: with_ood_class(df) for d, df in art.evaluated("ood").items()}
    gens = {d: split_routes(df, "generalization") for d, df in ood.items()}
    classes = _ordered_classes(c for df in gens.values() for c in df["ood_class"].to_list())

    # (a) per class: HM(DS, SR) on the generalization split (the paper's per-class table), the mean
    # over classes, and the paired difference of RoG-DAgger to the pre-trained student
    def class_cells(d: str) -> list:
        df = gens[d]
        per, boots = [], []
        for c in classes:
            part = df.filter(pl.col("ood_class") == c)
            per.append(_hm_ds_sr(part, seed, f"class/{c}"))
            if part.height:
                boots.append(_hm_boots(part, rng_for(seed, stream("class", c))))
        mean = Estimate.missing()
        if boots:
            mean = from_boot(float(np.mean([e.mean for e in per if e.defined])), np.mean(np.stack(boots), axis=0), df.height)
        return [DRIVERS[d], *per, mean, df.height]

    class_rows = _grouped(list(gens), class_cells)
    if PRETRAINED in gens and FULL in gens:
        pre, full = gens[PRETRAINED], gens[FULL]
        deltas = [_paired_hm_diff(full.filter(pl.col("ood_class") == c), pre.filter(pl.col("ood_class") == c), seed, f"class/{c}") for c in classes]
        class_rows += [Section("Paired difference"), [f"Δ {DRIVERS[FULL]} − {DRIVERS[PRETRAINED]}", *deltas, _paired_hm_diff_mean(full, pre, classes, seed), len(_paired_hm(full, pre)[0])]]
    class_columns = [Column("Method", "text"), *[Column(c, group="Gen. HM(DS, SR)") for c in classes], Column("Mean", group="Gen. HM(DS, SR)"), Column("n", "int")]

    # (b) per scenario: base DS of the scenario type, generalization DS of each shifted variant
    shown = [d for d in (PRETRAINED, FULL) if d in ood] or list(ood)[:2]
    keys = sorted({(c, s, v) for d in shown for c, s, v in gens[d].select("ood_class", "scenario", "variant").iter_rows()},
                  key=lambda k: (classes.index(k[0]), k[1], k[2]))
    scenario_rows = []
    for c, s, v in keys:
        cells: list = [c, s, v]
        for d in shown:
            base_routes = split_routes(ood[d], "base").filter(pl.col("scenario") == s)
            gen_routes = gens[d].filter((pl.col("scenario") == s) & (pl.col("variant") == v))
            for metric in ("ds", "success"):
                base, gen = column_ci(base_routes, metric, seed), column_ci(gen_routes, metric, seed)
                rel = 100.0 * (gen.mean - base.mean) / base.mean if base.defined and gen.defined and base.mean > 0 else None
                cells += [base, gen, rel]
        scenario_rows.append(cells)
    scenario_columns = [Column("Class", "text"), Column("Scenario", "text"), Column("Variant", "text")]
    for d in shown:
        name = DRIVERS[d]
        for metric in ("DS", "SR"):
            scenario_columns += [Column(f"Base {metric}", group=name), Column(f"Gen. {metric}", group=name), Column(f"{metric} Rel. [%]", "signed", group=name)]
    return ReportTable(
        "ood_scenarios",
        "OOD results per scenario class and per scenario (paper Tab. 9 and 11, Fail2Drive appendix)",
        "(a) harmonic mean of DS and SR on the generalization split per OOD class (the variant's class; "
        "as the paper's per-class table), the unweighted mean over classes, and the paired difference of "
        "RoG-DAgger to the pre-trained student (routes resampled jointly for both). (b) per scenario type "
        "and shifted variant: base DS and SR (the type's base routes), generalization DS and SR and their "
        "relative changes. 95 % bootstrap CIs over routes.",
        [Tabular(class_columns, class_rows, "(a) Per OOD class"), Tabular(scenario_columns, scenario_rows, "(b) Per scenario")],
        _missing_drivers_note(art, tuple(DRIVERS), "ood"),
    )


# ------------------------------------------------------------------------------------------------------
# registry
# ------------------------------------------------------------------------------------------------------
_ID = lambda d: eval_path(d, "id")  # noqa: E731


#: name → (builder, the artifacts it requires when asked for by name, every artifact it can use).
TABLES: dict[str, tuple[Callable[[Artifacts, int], ReportTable], tuple[str, ...], tuple[str, ...]]] = {
    "main": (build_main, (_ID("pdm_lite"), _ID(PRETRAINED)), tuple(eval_path(d, b) for d in MAIN_DRIVERS for b in ("id", "long"))),
    "ood": (build_ood, (eval_path(PRETRAINED, "ood"),), tuple(eval_path(d, "ood") for d in DRIVERS)),
    "ablation": (build_ablation, (_ID(PRETRAINED), _ID(FULL)), tuple(_ID(d) for d in (PRETRAINED, *POST_TRAINED))),
    "failures": (build_failures, (_ID(PRETRAINED), eval_path(PRETRAINED, "id", "events")), (_ID(PRETRAINED),)),
    "diagnose": (build_diagnose, (DIAGNOSE,), (DIAGNOSE,)),
    "data": (build_data, (POST,), (POST,)),
    "abilities": (build_abilities, (_ID(PRETRAINED),), tuple(_ID(d) for d in DRIVERS)),
    "ood_scenarios": (build_ood_scenarios, (eval_path(PRETRAINED, "ood"),), tuple(eval_path(d, "ood") for d in DRIVERS)),
    "cost": (build_cost, (PRETRAIN,), (PRETRAIN, DIAGNOSE, *(eval_path(d, b) for d in DRIVERS for b in ("id", "long", "ood")))),
}
