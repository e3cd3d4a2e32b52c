"""Closed-loop evaluation of a driver on benchmark routes, scored with the leaderboard's rules (DESIGN §9).

``evaluate_route`` drives one route and returns its three tables (one ``eval_routes`` row, its
``eval_events`` and per-frame ``eval_frames``); ``run_evaluate`` fans the routes out, writes one shard
per route as it goes, resumes, and assembles the final artifacts.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rogctl.core import metrics
from rogctl.core.dataset import ShardStore, build_provenance, sibling_path
from rogctl.core.driver import driver_name, make_driver
from rogctl.core.parallel import TaskFailure
from rogctl.core.sim.benchmarks import RouteSpec, benchmark_routes, build_route_world
from rogctl.core.sim.world import World, WorldConfig
from rogctl.core.stage import StageBackend, assemble_stage, run_route_stage

TABLES = {"routes": "eval_routes", "events": "eval_events", "frames": "eval_frames"}


@dataclass(frozen=True)
class EvalConfig(StageBackend):
    """Everything ``run_evaluate`` needs; ``expert_options`` go to the RoG expert."""

    benchmark: str
    driver: str
    out: Path
    profile: dict
    max_frames: int = 2400
    world: WorldConfig = WorldConfig()
    expert_options: dict = field(default_factory=dict)
    command: tuple[str, ...] = ()
    seed: int = 0


def score_route(world: World, spec: RouteSpec, driver: str, frames: list[tuple], wall_s: float) -> dict[str, list[dict]]:
    """Score a finished route. ``frames``: per-frame (frame, ego_speed, ttc, rttc, controller)."""
    log = world.log.arrays()
    speed = log["state"][:, 3]
    events = [{"route_id": spec.route_id, "driver": driver, "frame": e.frame, "type": e.type, "actor_id": e.actor_id if e.actor_id >= 0 else None, "value": float(e.value)} for e in world.events]
    min_speed_pcts = None
    if spec.benchmark == "long":  # LB2 min speed applies to the long benchmark only
        min_speed_pcts, close = metrics.min_speed_checkpoints(speed, log["traffic_speed"], log["progress_m"], world.route.length_m, n=4)
        for pct, row in zip(min_speed_pcts.tolist(), close.tolist()):
            if pct < 100.0:  # at the frame that closed the checkpoint (log row i is frame i + 1)
                events.append({"route_id": spec.route_id, "driver": driver, "frame": min(row, len(speed) - 1) + 1, "type": "min_speed", "actor_id": None, "value": float(pct)})
    counts = Counter(e["type"] for e in events)
    counts = {t: counts.get(t, 0) for t in metrics.INFRACTION_TYPES}
    rc = world.rc_pct
    penalty = metrics.route_penalty({k: v for k, v in counts.items() if k not in ("outside_lanes", "min_speed")}, world.outside_m, world.driven_m, min_speed_pcts)
    row = {
        "route_id": spec.route_id,
        "benchmark": spec.benchmark,
        "split": spec.split,
        "scenario": spec.scenario,
        "ability": spec.ability,
        "variant": spec.variant,
        "seed": spec.seed,
        "driver": driver,
        "rc": rc,
        "penalty": penalty,
        "ds": metrics.driving_score(rc, penalty),
        "success": metrics.is_success(rc, counts),
        **{f"n_{t}": counts[t] for t in metrics.INFRACTION_TYPES},
        "outside_lanes_m": world.outside_m,
        "driven_m": world.driven_m,
        "efficiency": metrics.efficiency(speed, log["traffic_speed"], log["progress_m"], world.route.length_m),
        "comfort": metrics.comfort(log["state"][:, 0], log["state"][:, 1], log["state"][:, 2], world.config.dt_s),
        "frames": world.frame,
        "wall_s": wall_s,
        "end_reason": world.end_reason or "",
    }
    frame_rows = [{"route_id": spec.route_id, "driver": driver, "frame": f, "ego_speed": v, "ttc": ttc, "rttc": rttc, "controller": who} for f, v, ttc, rttc, who in frames]
    return {"routes": [row], "events": events, "frames": frame_rows}


def evaluate_route(spec: RouteSpec, driver_spec: str, max_frames: int, world_config: WorldConfig = WorldConfig(), expert_options: dict | None = None) -> dict[str, list[dict]]:
    """Drive one route closed-loop with the driver in control until the route ends or ``max_frames``."""
    from rogctl.core.ttc import nuplan_ttc

    t0 = time.perf_counter()
    driver = make_driver(driver_spec, **(expert_options or {}))
    world = build_route_world(spec, world_config)
    driver.reset(world)
    size = (world.ego.LENGTH, world.ego.WIDTH)
    frames = []
    while not world.done and world.frame < max_frames:
        out = driver.act(world)
        ttc = nuplan_ttc(world.ego_state, size, world.actors(), world.in_junction)
        frames.append((world.frame, float(world.ego_state[3]), float(ttc), float(out.info.get("rttc", np.inf)), "driver"))
        world.step(out.controls)
    world.finalize()
    return score_route(world, spec, driver_name(driver_spec), frames, time.perf_counter() - t0)


@dataclass(frozen=True)
class _RouteTask:
    """A picklable unit of work for the process pool."""

    driver: str
    max_frames: int
    world: WorldConfig
    expert_options: dict

    def __call__(self, spec: RouteSpec):
        return evaluate_route(spec, self.driver, self.max_frames, self.world, self.expert_options)


@dataclass
class EvalResult:
    out: Path
    routes: list[dict]
    failures: list[TaskFailure]
    skipped: int


def run_evaluate(cfg: EvalConfig, on_route: Callable[[str, dict], None] | None = None) -> EvalResult:
    """Evaluate ``cfg.driver`` on every route of ``cfg.benchmark``; resumable through per-route shards."""
    specs = benchmark_routes(cfg.benchmark, cfg.profile)
    store = ShardStore(cfg.out)
    task = _RouteTask(cfg.driver, cfg.max_frames, cfg.world, dict(cfg.expert_options))
    inputs = [Path(cfg.driver)] if cfg.driver.endswith(".pt") else []
    failures, skipped = run_route_stage(
        specs, task, store, TABLES, cfg,
        on_route=(lambda route_id, tables: on_route(route_id, tables["routes"][0])) if on_route else None, world_config=cfg.world, inputs=inputs,
    )
    if failures:
        return EvalResult(cfg.out, [], failures, skipped)
    provenance = build_provenance(
        list(cfg.command), inputs=inputs, seeds={"seed": cfg.seed}, profile=cfg.profile["name"], extra={"benchmark": cfg.benchmark, "driver": cfg.driver, "expert_options": cfg.expert_options}
    )
    # the main file last: once it exists the artifact is whole
    outputs = [(name, schema, sibling_path(cfg.out, name)) for name, schema in sorted(TABLES.items(), key=lambda t: t[0] == "routes")]
    assemble_stage(store, specs, outputs, provenance)
    import pyarrow.parquet as pq

    return EvalResult(cfg.out, pq.read_table(cfg.out).to_pylist(), [], skipped)


def summarize_routes(rows: list[dict], seed: int = 0) -> dict:
    """Benchmark DS / SR / RC with 95 % bootstrap CIs over the routes."""
    return metrics.summarize([r["ds"] for r in rows], [r["success"] for r in rows], [r["rc"] for r in rows], seed=seed)
