"""What the paper profile costs, from what the study's stages cost here (DESIGN §11, §12).

Every route stage records each route's wall seconds in its artifact (``route_wall_s`` in the
provenance; evaluations also keep a ``wall_s`` column), and every training log its wall seconds. For
each stage artifact the estimate takes the measured seconds per route *of each scenario type* (per
chained event on ``long``), applies them to the routes the paper profile runs in that stage (its
route lists: ``benchmark_routes`` / ``dagger_routes`` of ``profiles/paper.toml``), and divides the
core-seconds over C cores — no stage ends before its longest route. Trainings scale with the samples
they read (the paper's route count over the measured one) and the epoch ratio, and do not divide over
cores. Measured seconds come from the runs as made (``make demo`` runs two workers on two cores, so
they include that contention); a stage has no estimate when its artifact predates the timing record.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from pathlib import PurePosixPath

import numpy as np
import polars as pl

from rogctl.core.report.artifacts import BENCHMARKS, DIAGNOSE, DRIVERS, MODELS, POST_TRAINED, PRETRAIN, PRETRAINED, Artifacts, eval_path
from rogctl.core.report.render import Column, ReportTable, Section, Tabular
from rogctl.core.report.stats import paired_ci

CORES = (2, 32, 256)
#: The DS difference the paper profile must resolve (issue 6): 95 % CI half-width at most this.
TARGET_HALF_WIDTH_DS = 3.0


@dataclass(frozen=True)
class StageCost:
    """One stage of the study: measured here and estimated for the paper profile."""

    stage: str
    artifact: str
    routes: int  # measured routes (0 for a training)
    measured_s: float  # core-seconds measured
    paper_routes: int
    paper_core_s: float
    longest_s: float  # the longest single paper route (or the whole training) [s]
    divides: bool  # a route stage: its routes spread over the cores

    def wall_h(self, cores: int) -> float:
        if not self.divides:
            return self.paper_core_s / 3600.0
        return max(self.paper_core_s / cores, self.longest_s) / 3600.0


def _scenario(route_id: str, known: set[str]) -> str:
    """The scenario type named in a route id (``id/cut_in/2000``, ``ood/gen/roundabout/dense/308500``)."""
    for part in route_id.split("/"):
        if part in known:
            return part
    return route_id.split("/")[0]


def _profiles(art: Artifacts, rel: str):
    """(measured profile, paper profile) dicts, or (None, paper) when the artifact's profile is unknown."""
    from rogctl.profiles import UnknownProfile, load_profile

    name = art.provenance(rel).get("profile")
    try:
        measured = load_profile(str(name)) if name else None
    except UnknownProfile:
        measured = None
    return measured, load_profile("paper")


def _route_seconds(art: Artifacts, rel: str) -> dict[str, float]:
    walls = art.provenance(rel).get("route_wall_s")
    if isinstance(walls, dict) and walls:
        return {str(k): float(v) for k, v in walls.items()}
    if rel.startswith("eval/"):  # evaluations made before route_wall_s: their wall_s column
        driver, _, bench = PurePosixPath(rel).stem.rpartition("_")
        df = art.eval_routes(driver, bench)
        if df is not None and "wall_s" in df.columns:
            return dict(zip(df["route_id"].to_list(), df["wall_s"].to_list()))
    return {}


def _route_stage(art: Artifacts, rel: str, stage: str, routes_of) -> StageCost | None:
    """``routes_of(profile) -> list[RouteSpec]``: the stage's routes under a profile."""
    from rogctl.core.sim.scenarios import SCENARIO_TYPES

    seconds = _route_seconds(art, rel)
    if not seconds:
        return None
    measured_profile, paper = _profiles(art, rel)
    known = {st.name for st in SCENARIO_TYPES.values()} | {"long_route"}
    events = {}
    if measured_profile is not None:
        events = {s.route_id: max(s.events, 1) for s in routes_of(measured_profile)}
    per_type: dict[str, list[float]] = defaultdict(list)
    for route_id, wall in seconds.items():
        per_type[_scenario(route_id, known)].append(wall / events.get(route_id, 1))  # per event on long
    mean_all = float(np.mean([w for ws in per_type.values() for w in ws]))
    paper_routes = routes_of(paper)
    estimates = [(float(np.mean(per_type[s.scenario])) if s.scenario in per_type else mean_all) * max(s.events, 1) for s in paper_routes]
    return StageCost(stage, rel, len(seconds), float(sum(seconds.values())), len(paper_routes), float(sum(estimates)), max(estimates, default=0.0), True)


def _training(art: Artifacts, rel: str, name: str, routes_of) -> StageCost | None:
    """A finetune run whose data came from the routes ``routes_of(profile)``: its wall time scaled by the
    paper's route count over the measured profile's (and, pre-training, the epoch ratio)."""
    wall = art.provenance(rel).get("train_wall_s")
    measured_profile, paper = _profiles(art, rel)
    if not isinstance(wall, (int, float)) or measured_profile is None:
        return None
    ratio = len(routes_of(paper)) / max(len(routes_of(measured_profile)), 1)
    if name == PRETRAINED:
        ratio *= float(paper["finetune"]["pretrain_epochs"]) / float(measured_profile["finetune"]["pretrain_epochs"])
    paper_s = float(wall) * ratio
    return StageCost(f"finetune {name}", rel, 0, float(wall), 0, paper_s, paper_s, False)


def stage_costs(art: Artifacts) -> list[StageCost]:
    """Every stage artifact under the data directory with a timing record, in pipeline order."""
    from rogctl.core.sim.benchmarks import benchmark_routes, dagger_routes

    stages: list[StageCost | None] = []
    train = lambda p: benchmark_routes("train", p)  # noqa: E731
    dagger = lambda p: dagger_routes("train", p)  # noqa: E731
    if art.exists(PRETRAIN):
        stages.append(_route_stage(art, PRETRAIN, "collect expert (pre-training data)", train))
    if art.exists(DIAGNOSE):
        stages.append(_route_stage(art, DIAGNOSE, "diagnose", dagger))
    collects = sorted(p.relative_to(art.data_dir).as_posix() for p in art.data_dir.glob("**/collect_*.parquet") if p.name.count(".") == 1)
    for rel in collects:
        variant = PurePosixPath(rel).parent.name if "/" in rel else "rog_dagger"
        stages.append(_route_stage(art, rel, f"DAgger collect {PurePosixPath(rel).stem[len('collect_'):]} ({variant})", dagger))
    # trainings: pre-training reads the train routes' data, post-training the DAgger routes'
    for path in sorted(art.path(MODELS).glob("*.log.parquet")) if art.path(MODELS).is_dir() else []:
        name = path.name[: -len(".log.parquet")]
        stages.append(_training(art, f"{MODELS}/{path.name}", name, train if name == PRETRAINED else dagger))
    for driver in DRIVERS:
        for bench in BENCHMARKS:
            if art.exists(eval_path(driver, bench)):
                stages.append(_route_stage(art, eval_path(driver, bench), f"evaluate {driver} on {bench}", lambda p, b=bench: benchmark_routes(b, p)))
    return [s for s in stages if s is not None]


def ci_sizing(art: Artifacts, seed: int) -> list[list]:
    """Rows (comparison, n here, SD of paired per-route DS differences, n paper, expected 95 % CI
    half-width at the paper's n) for every post-trained student against the pre-trained one on id."""
    from rogctl.core.sim.benchmarks import benchmark_routes
    from rogctl.profiles import load_profile

    pre = art.eval_routes(PRETRAINED, "id")
    if pre is None:
        return []
    n_paper = len(benchmark_routes("id", load_profile("paper")))
    rows = []
    for driver in POST_TRAINED:
        post = art.eval_routes(driver, "id")
        if post is None:
            continue
        joined = post.select("route_id", "ds").join(pre.select("route_id", pl.col("ds").alias("ds_pre")), on="route_id")
        diff = (joined["ds"] - joined["ds_pre"]).to_numpy()
        if len(diff) < 2:
            continue
        sd = float(np.std(diff, ddof=1))
        rows.append([f"{DRIVERS[driver]} − {DRIVERS[PRETRAINED]}", len(diff), sd, n_paper, 1.96 * sd / np.sqrt(n_paper), paired_ci(post, pre, "ds", seed)])
    return rows


def build_cost(art: Artifacts, seed: int) -> ReportTable:
    stages = stage_costs(art)
    rows: list = []
    for group, pick in (("Route stages", lambda s: s.divides), ("Trainings (not spread over cores)", lambda s: not s.divides)):
        chosen = [s for s in stages if pick(s)]
        if not chosen:
            continue
        rows.append(Section(group))
        for s in chosen:
            rows.append([s.stage, s.routes or None, s.measured_s / 60.0, s.paper_routes or None, s.paper_core_s / 3600.0, *[s.wall_h(c) for c in CORES]])
    if stages:
        rows += [Section("Whole study (stages one after another)"),
                 ["total", sum(s.routes for s in stages), sum(s.measured_s for s in stages) / 60.0, sum(s.paper_routes for s in stages),
                  sum(s.paper_core_s for s in stages) / 3600.0, *[sum(s.wall_h(c) for s in stages) for c in CORES]]]
    columns = [Column("Stage", "text"), Column("Routes", "int", group="Measured"), Column("core-min", "num", group="Measured"),
               Column("Routes", "int", group="Paper profile"), Column("core-h", "num", group="Paper profile", digits=2),
               *[Column(f"{c} cores", "num", group="Paper wall time [h]", digits=2) for c in CORES]]
    sizing = ci_sizing(art, seed)
    sizing_columns = [Column("Paired comparison on id", "text"), Column("n here", "int"), Column("SD of Δ DS", "num"),
                      Column("n paper", "int"), Column("CI ± at paper n", "num"), Column("Δ DS here")]
    notes = []
    if not stages:
        notes.append("no stage artifact with a timing record (route_wall_s / train_wall_s) under the data directory")
    if sizing:
        n_paper = sizing[0][3]
        pooled = float(np.sqrt(np.mean([r[2] ** 2 for r in sizing])))
        half = 1.96 * pooled / np.sqrt(n_paper)
        verdict = "separates" if half <= TARGET_HALF_WIDTH_DS else "does not separate"
        worst = max(sizing, key=lambda r: r[2])
        need = int(np.ceil((1.96 * worst[2] / TARGET_HALF_WIDTH_DS) ** 2))
        notes.append(f"paper id (n = {n_paper}): with the pooled SD of the paired differences measured here ({pooled:.1f} DS) the 95 % CI "
                     f"half-width is ±{half:.1f} DS — it {verdict} a {TARGET_HALF_WIDTH_DS:.0f}-point DS difference; the noisiest comparison "
                     f"({worst[0]}, SD {worst[2]:.1f} over {worst[1]} routes) would need {need} routes")
    return ReportTable(
        "cost",
        "What the paper profile costs (from the measured per-route costs of this study)",
        "Measured: routes and core-minutes of each stage as run here (the sum of its routes' seconds in the "
        "workers, not the stage's wall time; trainings: their wall time). Paper profile: the same stage over the paper "
        "profile's routes, each costing the mean measured route of its scenario type (per event on long), "
        "and the wall time on 2, 32 and 256 cores with the routes spread evenly (no stage shorter than its "
        "longest route; trainings scale with their data and epochs and are not spread). Lower section: "
        "the SD of paired per-route DS differences measured here and the 95 % CI half-width it implies at "
        "the paper profile's route count.",
        [Tabular(columns, rows, "(a) Cost per stage"), Tabular(sizing_columns, sizing, "(b) Sizing of the paper profile")],
        notes,
    )
