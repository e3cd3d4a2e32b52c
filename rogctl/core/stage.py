"""One route stage (DESIGN §1, §12): the shard / resume / fan-out / assemble sequence that evaluate,
both collection modes and diagnose share.

A stage is a list of routes and a picklable task that turns one route into tables (name → rows).
:func:`run_route_stage` runs the routes not yet done — the longest first, so that two workers do not
wait on one long route at the end — and writes each finished route's shards as it arrives (a rerun
reuses them only if it is the same run: :func:`run_record`, ``ShardStore.claim``);
:func:`assemble_stage` then concatenates every table in route order into its final file, recording
each route's wall seconds in the provenance (``route_wall_s``, which ``rogctl report`` turns into the
paper profile's cost), and removes the shards. The order the routes ran in never shows in an artifact.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rogctl.core.dataset import ShardStore, sha256_file, warm_up_writes
from rogctl.core.parallel import TaskFailure, run_tasks, uses_pool
from rogctl.core.sim.benchmarks import RouteSpec, route_budget_s


@dataclass(frozen=True)
class _Timed:
    """``task`` plus the route's wall seconds, measured in the worker that ran it."""

    task: Callable[[RouteSpec], dict[str, list[dict]]]

    def __call__(self, spec: RouteSpec) -> tuple[dict[str, list[dict]], float]:
        t0 = time.perf_counter()
        tables = self.task(spec)
        return tables, time.perf_counter() - t0


@dataclass(frozen=True, kw_only=True)
class StageBackend:
    """Where a route stage's routes run (DESIGN §12): ``workers`` processes of the local pool, or Ray
    CPUs (``backend="ray"``) on a local instance started for the run or on the cluster at ``address``.

    The route stages' configs (evaluate, collect, DAgger, diagnose) are StageBackends: they inherit these
    three keyword-only fields and are handed to :func:`run_route_stage` as they are."""

    workers: int = 1
    backend: str = "local"  # local | ray
    address: str | None = None  # Ray cluster address; None starts a local Ray instance


def run_route_stage(
    specs: Sequence[RouteSpec],
    task: Callable[[RouteSpec], dict[str, list[dict]]],
    store: ShardStore,
    schemas: Mapping[str, str],
    backend: StageBackend,
    on_route: Callable[[str, dict[str, list[dict]]], None] | None = None,
    world_config=None,
    inputs: Sequence[os.PathLike | str] = (),
) -> tuple[list[TaskFailure], int]:
    """Run ``task`` on every route of ``specs`` that ``store`` has no finished shards of.

    ``schemas`` maps each table the task returns to its schema name. Each finished route is written
    at once (its shards, then its marker, with its wall seconds); ``on_route(route_id, tables)`` is
    called after. With more than one worker the routes are handed out longest time budget first.
    Finished shards are reused only if they were made by the same task on the same routes and
    ``inputs`` (files the task reads, e.g. the student's checkpoint; :func:`run_record`) — an
    ArtifactError otherwise. Returns ``(failures, routes already done before this run)``.
    """
    store.claim(run_record(task, specs, inputs))
    done = store.done_routes()
    todo = [s for s in specs if s.route_id not in done]

    def keep(route_id: str, result: tuple[dict[str, list[dict]], float]) -> None:
        tables, wall_s = result
        store.write_route(route_id, {name: (tables[name], schema) for name, schema in schemas.items()}, marker={"wall_s": wall_s})
        if on_route:
            on_route(route_id, tables)

    parallel = backend.backend == "ray" or backend.workers > 1
    cost = (lambda s: route_budget_s(s, world_config)) if parallel and len(todo) > 1 else None
    if uses_pool(backend.backend, backend.workers, len(todo)):
        warm_up_writes()  # while the pool's forkserver warms up (the command started it)
    failures = run_tasks(
        _Timed(task), todo, key=lambda s: s.route_id, on_result=keep,
        workers=backend.workers, backend=backend.backend, address=backend.address, cost=cost,
    )
    return failures, len(specs) - len(todo)


def run_record(task, specs: Sequence[RouteSpec], inputs: Sequence[os.PathLike | str] = ()) -> dict[str, Any]:
    """Everything a stage's shards depend on: the task's class and fields (a frozen dataclass: driver,
    expert options, world and trigger settings, …), the routes and the sha256 of each input file. How
    the routes are run (workers, backend) is left out: it never changes a shard."""
    return {
        "stage": type(task).__name__,
        **dataclasses.asdict(task),
        "routes": [spec.to_dict() for spec in specs],
        "inputs": {str(path): sha256_file(path) for path in inputs},
    }


def assemble_stage(
    store: ShardStore,
    specs: Sequence[RouteSpec],
    outputs: Sequence[tuple[str, str, Path]],
    provenance: dict[str, Any],
) -> None:
    """Write each ``(table, schema, path)`` of ``outputs`` from the shards, in route order, and remove
    the shards. The last output is the stage's main file: once it exists the artifact is whole (a run
    killed before resumes and assembles again). The routes' wall seconds go into the provenance."""
    order = [s.route_id for s in specs]
    provenance = dict(provenance) | {"route_wall_s": route_wall_seconds(store, order)}
    for table, schema, path in outputs:
        store.assemble(table, schema, provenance, path, order)
    store.remove()


def route_wall_seconds(store: ShardStore, order: Sequence[str]) -> dict[str, float]:
    """Wall seconds of each finished route of ``order`` (from its completion marker; routes finished by
    a version that did not record them are left out)."""
    out = {}
    for route_id in order:
        marker = store.marker_path(route_id)
        try:
            wall = json.loads(marker.read_text()).get("wall_s")
        except (OSError, ValueError):
            continue
        if isinstance(wall, (int, float)):
            out[route_id] = round(float(wall), 3)
    return out
