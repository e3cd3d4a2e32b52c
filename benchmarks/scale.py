"""Fan-out speed (DESIGN §12): routes/s of ``rogctl evaluate`` on the quick ``id`` benchmark with 1 and 2
local workers and with Ray on 2 CPUs, in one run, and what the paper profile costs on 2, 32 and 256 cores.

Targets (issue): ≥ 1.8× routes/s from 1 to 2 workers; Ray within 15 % of the local pool. Each run is
one ``rogctl evaluate`` process, timed from its start to its exit, as a user runs it: every
configuration pays its own start-up — the imports and the first route's warm-up (the compiled kernels,
scipy; :mod:`rogctl.core.warmup`) in the process itself with 1 worker, in the pool's forkserver with
2, in each Ray worker with Ray (while the run estimates the routes' costs); and ``ray_2`` starts and
stops a local Ray instance (``ray.init`` starts the GCS and the raylet and waits on the raylet's two
Python agents; rogctl leaves out the dashboard, log monitor and autoscaler monitor,
:func:`rogctl.core.parallel.start_local_ray`: 1.7–1.8 s on this 2-core machine,
``ray_start_s_every_round``). ``ray_2_warm`` joins an instance started before the clock runs
(``--address``, as on a running cluster); that instance's ``ray.init`` and ``ray.shutdown`` are
timed: Ray's fixed cost. (The
runs used to be ``run_evaluate`` calls in this one process: the 1-worker run then reused the process
the run before had warmed up, while the pool's workers started cold, so the pool was charged a
start-up the 1-worker run did not pay.) All runs must write byte-identical data (provenance and
the ``wall_s`` timing column aside). ``cpu_scaling_control`` is what two CPU-bound processes got from
this machine's two cores just before and just after the runs (2.0 when both are free): a gauge of the
machine then, not a bound on the runs in between.
``speedup_1_to_2_parts`` says where a speedup below 2 comes from (:func:`speedup_parts`): routes that
drove slower with both workers busy than alone, or workers idle at start-up and in the tail.
``overhead_s_every_round`` is each run's wall time less its routes' driving time per worker: what the
configuration pays besides the routes (start-up, warm-up, tail), which a machine's changing speed
moves far less than the walls.

The four runs go round :data:`ROUNDS` times (``--rounds N``), one after another in each round, and each
configuration's routes/s is that of its fastest run: what else runs on the machine only ever adds time,
and on this project's shared 2-core machines it adds a lot — the same route took 12.2–16.5 s in a pool
worker from one run to the next —, so one run of each configuration cannot tell a 15 % difference from
the machine's load. Every run's wall time is reported, and each round's own ratios.

The paper-profile estimate scales the measured mean per-route cost (core-seconds of one PDM-Lite id
route, 1 worker) by the route-runs of the study (the Makefile's stages over the paper profile's route
counts), divided over ``cores`` at the measured 2-worker parallel efficiency, and never below the
longest measured route per stage (a stage cannot end before its longest route). It is a lower bound:
student, RoG-Expert and DAgger routes cost more per frame than PDM-Lite, and ``long`` routes are longer.
Run: ``python benchmarks/scale.py [--rounds N]`` (prints JSON; ``main()`` returns the dict).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager, nullcontext
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from rogctl.core.dataset import read_provenance
from rogctl.core.parallel import start_local_ray
from rogctl.core.report.artifacts import DRIVERS
from rogctl.core.report.cost import CORES
from rogctl.core.sim.benchmarks import BENCHMARKS, benchmark_routes, dagger_routes
from rogctl.profiles import load_profile

DRIVER = "pdm_lite"
BENCHMARK = "id"
TARGET_SPEEDUP = 1.8  # 1 → 2 local workers
TARGET_RAY_RATIO = 0.85  # Ray routes/s ≥ 85 % of the local pool's
ROUNDS = 2  # each configuration runs this many times; the fastest run counts
#: Route-runs of the study per benchmark (Makefile ``study``; tests/test_makefile.py checks them against
#: its dry run): train = expert collection + diagnose (dagger routes) + 7 DAgger runs (RoG infraction &
#: solvability, −expansion ×2, −FoV ×2, PDM-Lite infraction); id/long/ood = every evaluated driver.
STUDY_RUNS = {"train": {"collect_expert": 1, "diagnose": 1, "collect_dagger": 7}, **{bench: len(DRIVERS) for bench in ("id", "long", "ood")}}


def _data_bytes(path: Path) -> bytes:
    table = pq.read_table(path)
    table = table.drop_columns([c for c in ("wall_s",) if c in table.column_names]).replace_schema_metadata(None)
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="zstd")
    return sink.getvalue().to_pybytes()


def timed_evaluate(out: Path, workers: int, backend: str = "local", address: str | None = None) -> tuple[float, dict[str, float]]:
    """Wall seconds of one ``rogctl evaluate`` process, start to exit, and its routes' wall seconds in
    the workers (route id → s, from the artifact's provenance)."""
    # as a user runs it: no frame cap, the route's time budget ends it
    cmd = [sys.executable, "-m", "rogctl", "evaluate", "--driver", DRIVER, "--benchmark", BENCHMARK, "--profile", "quick",
           "--workers", str(workers), "--backend", backend, "--out", str(out)]
    cmd += ["--address", address] if address else []
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd[2:])} failed (exit code {proc.returncode}): {proc.stderr.strip()[-500:]}")
    return wall, read_provenance(out)["route_wall_s"]


_BURN = "import time; t = time.perf_counter(); x = sum(i * i % 7 for i in range(8_000_000)); print(time.perf_counter() - t)"


def cpu_scaling_control() -> float:
    """Throughput of 2 concurrent CPU-bound Python processes over 1 on this machine right now (2.0 on
    two free cores): the ceiling of the 1 → 2 worker speedup, which a busy or shared machine lowers."""
    run = lambda n: [subprocess.Popen([sys.executable, "-c", _BURN], stdout=subprocess.PIPE, text=True) for _ in range(n)]  # noqa: E731
    solo = float(run(1)[0].communicate()[0])
    pair = [float(p.communicate()[0]) for p in run(2)]
    return 2.0 * solo / max(pair)


@contextmanager
def running_ray(workers: int, start_s: list[float], stop_s: list[float]):
    """A local Ray instance of ``workers`` CPUs — the one rogctl itself would start — for the ``with``
    block, which gets its address; appends the seconds of ``ray.init`` and ``ray.shutdown`` to
    ``start_s`` and ``stop_s``."""
    import ray

    t0 = time.perf_counter()
    start_local_ray(ray, workers)
    start_s.append(time.perf_counter() - t0)
    try:
        yield ray.get_runtime_context().gcs_address
    finally:
        t0 = time.perf_counter()
        ray.shutdown()
        stop_s.append(time.perf_counter() - t0)


def speedup_parts(one: tuple[float, float], many: tuple[float, float], workers: int = 2) -> dict:
    """The 1 → ``workers`` speedup ``wall₁ / wall_N`` as a product of what makes it, from each run's
    ``(wall, summed route time)`` [s]: ``workers`` × ``route_time_1_over_n`` (how much faster each route
    drove alone than with ``workers`` at once: a shared machine's cores slow each other down) ×
    ``busy_share_n`` / ``busy_share_1`` (the share of the workers' wall time spent driving routes; the
    rest is start-up and the tail, when a worker has no route left)."""
    (wall_1, route_1), (wall_n, route_n) = one, many
    return {
        "route_time_1_over_n": round(route_1 / route_n, 3),
        "busy_share_1": round(route_1 / wall_1, 3),
        "busy_share_n": round(route_n / (workers * wall_n), 3),
    }


def paper_estimate(per_route_s: float, longest_route_s: float, efficiency: float) -> dict:
    """Hours of the paper profile on each of :data:`CORES`: one driver on the id benchmark, and the study."""
    paper = load_profile("paper")
    runs = []  # (name, routes) of every sequential stage run
    for bench in BENCHMARKS:
        if bench == "train":
            runs.append(("collect_expert", len(benchmark_routes("train", paper))))
            runs += [(stage, len(dagger_routes("train", paper))) for stage in ("diagnose", *["collect_dagger"] * STUDY_RUNS["train"]["collect_dagger"])]
        else:
            runs += [(f"evaluate_{bench}", len(benchmark_routes(bench, paper)))] * STUDY_RUNS[bench]

    def hours(n_routes: int, cores: int) -> float:
        return max(n_routes * per_route_s / (cores * efficiency), longest_route_s) / 3600.0

    id_routes = len(benchmark_routes("id", paper))
    return {
        "per_route_core_s": round(per_route_s, 2),
        "longest_route_s": round(longest_route_s, 2),
        "parallel_efficiency": round(efficiency, 3),
        "paper_id_routes": id_routes,
        "paper_study_route_runs": sum(n for _, n in runs),
        "evaluate_id_one_driver_h": {str(k): round(hours(id_routes, k), 3) for k in CORES},
        "study_h_lower_bound": {str(k): round(sum(hours(n, k) for _, n in runs), 2) for k in CORES},
        "assumption": "every route-run costs the measured mean PDM-Lite id route; stages run one after another, each on all cores; finetune not included",
    }


def main(rounds: int = ROUNDS) -> dict:
    profile = load_profile("quick")
    n_routes = len(benchmark_routes(BENCHMARK, profile))
    runs = [("local_1", 1, "local"), ("local_2", 2, "local")]
    has_ray = importlib.util.find_spec("ray") is not None
    if has_ray:
        runs += [("ray_2", 2, "ray"), ("ray_2_warm", 2, "ray")]
    workers_of = {name: workers for name, workers, _ in runs}
    done = {name: [] for name, _, _ in runs}  # name → (wall [s], route seconds) of each round's run
    ray_start_s, ray_stop_s = [], []  # the warm instance's ray.init and ray.shutdown, timed around its run
    first_data, identical = None, True  # every run's data against the first run's
    load_before = os.getloadavg()[0]  # other processes on the machine skew every timing
    control_before = cpu_scaling_control()
    with tempfile.TemporaryDirectory() as tmp:
        for round_ in range(rounds):
            for name, workers, backend in runs:
                out = Path(tmp) / f"{name}_{round_}.parquet"
                with running_ray(workers, ray_start_s, ray_stop_s) if name == "ray_2_warm" else nullcontext() as address:
                    done[name].append(timed_evaluate(out, workers, backend, address))
                data = [_data_bytes(out.with_name(out.stem + suffix + ".parquet")) for suffix in ("", ".events", ".frames")]
                first_data = first_data or data
                identical = identical and data == first_data
    control_after = cpu_scaling_control()
    all_walls = {name: [wall for wall, _ in ds] for name, ds in done.items()}
    fastest = {name: min(ds, key=lambda d: d[0]) for name, ds in done.items()}  # each configuration's fastest run
    walls = {name: wall for name, (wall, _) in fastest.items()}
    rps = {name: n_routes / wall for name, wall in walls.items()}
    speedup = rps["local_2"] / rps["local_1"]
    route_s = list(fastest["local_1"][1].values())

    def driving_s(route_wall_s: dict[str, float]) -> float:
        """A run's summed route time in the workers [s]."""
        return sum(route_wall_s.values())

    def per_round(base: str, other: str) -> list[float]:
        """Routes/s of ``other`` over ``base``, round by round."""
        return [round(b / o, 3) for b, o in zip(all_walls[base], all_walls[other])]

    result = {
        "benchmark": f"quick/{BENCHMARK}",
        "driver": DRIVER,
        "routes": n_routes,
        "rounds": rounds,
        "cpus": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
        "load_avg_1min": {"before": round(load_before, 2), "after": round(os.getloadavg()[0], 2)},
        "cpu_scaling_control": {"before": round(control_before, 2), "after": round(control_after, 2)},  # 2.0 = two free cores
        "wall_s": {name: round(w, 2) for name, w in walls.items()},  # the fastest run of each
        "wall_s_every_round": {name: [round(w, 2) for w in ws] for name, ws in all_walls.items()},
        # the routes' own driving time in the workers; wall − route_s / workers ≈ start-up + tail
        "route_s_every_round": {name: [round(driving_s(r), 2) for _, r in ds] for name, ds in done.items()},
        # what each run paid besides driving, wall − route_s / workers [s]: start-up, warm-up, tail. It
        # moves far less with the machine's speed than the walls do (a slower machine slows the routes).
        "overhead_s_every_round": {name: [round(w - driving_s(r) / workers_of[name], 2) for w, r in ds] for name, ds in done.items()},
        "routes_per_s": {name: round(r, 4) for name, r in rps.items()},
        "speedup_1_to_2": round(speedup, 3),
        "speedup_1_to_2_every_round": per_round("local_1", "local_2"),
        # the fastest runs' speedup = 2 × route_time_1_over_n × busy_share_n / busy_share_1
        "speedup_1_to_2_parts": speedup_parts(*((fastest[n][0], driving_s(fastest[n][1])) for n in ("local_1", "local_2"))),
        "target_speedup": TARGET_SPEEDUP,
        # the speedup over what the machine gave two CPU-bound processes around the runs
        "speedup_of_machine_ceiling": round(speedup / ((control_before + control_after) / 2.0), 3),
        "identical_data": identical,
    }
    if has_ray:
        result["ray_vs_local_2"] = round(rps["ray_2"] / rps["local_2"], 3)
        result["ray_vs_local_2_every_round"] = per_round("local_2", "ray_2")
        result["ray_warm_vs_local_2"] = round(rps["ray_2_warm"] / rps["local_2"], 3)
        result["target_ray_vs_local_2"] = TARGET_RAY_RATIO
        # Starting and stopping the instance is a fixed cost, timed around the warm run (ray.init and
        # ray.shutdown; the fastest of the rounds, as for the runs). The cold run's extra wall time over
        # the warm one is no measure of it here: the two runs' routes differ by more than that from one
        # run to the next. A projection (not a run): the pool's and the warm Ray run's wall times scaled
        # by the route count to the paper profile's id routes, the fixed cost added once to Ray's.
        fixed = min(ray_start_s) + min(ray_stop_s)
        scale = len(benchmark_routes(BENCHMARK, load_profile("paper"))) / n_routes
        result["ray_start_stop_s"] = round(fixed, 2)
        result["ray_start_s_every_round"] = [round(s, 2) for s in ray_start_s]
        result["ray_stop_s_every_round"] = [round(s, 2) for s in ray_stop_s]
        result["ray_vs_local_2_paper_id_projected"] = round(walls["local_2"] * scale / (walls["ray_2_warm"] * scale + fixed), 3)
    else:
        result["ray_vs_local_2"] = None  # the ray extra is not installed: pip install rogctl[ray]
    per_route = walls["local_1"] / n_routes  # start-up included: what a route costs a 1-worker run
    result["paper_estimate"] = paper_estimate(per_route, max(route_s), min(1.0, speedup / 2.0))
    est = result["paper_estimate"]
    print(
        f"scale: {rps['local_1']:.3f} → {rps['local_2']:.3f} routes/s (×{speedup:.2f}, target ×{TARGET_SPEEDUP}); "
        + (f"Ray {result['ray_vs_local_2']:.2f} of the local pool ({result['ray_warm_vs_local_2']:.2f} joining a running instance); " if has_ray else "Ray not installed; ")
        + f"paper id, one driver: {est['evaluate_id_one_driver_h']} h; paper study ≥ {est['study_h_lower_bound']} h on {list(CORES)} cores",
        flush=True,
    )
    return result


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=ROUNDS, help=f"runs of each configuration; the fastest counts (default {ROUNDS})")
    args = parser.parse_args()
    if args.rounds < 1:
        parser.error(f"--rounds {args.rounds}: expected at least 1")
    print(json.dumps(main(args.rounds), indent=2))
