"""`rogctl evaluate`: closed-loop scores of a driver on a benchmark (DESIGN §9)."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn

from rogctl.commands._common import AddressOption, BackendOption, ProfileOption, UserError, command_line, console, load_profile_or_fail, print_failed_routes, prepare_stage_output, progress_bar, start_route_workers, titled_table, world_config


def evaluate(
    driver: str = typer.Option(..., "--driver", help="pdm_lite, rog, or a student checkpoint (.pt)."),
    benchmark: str = typer.Option("id", "--benchmark", help="id, long, ood (or train)."),
    profile: str = ProfileOption,
    out: Path = typer.Option(None, "--out", help="Output Parquet (default data/eval/<driver>_<benchmark>.parquet)."),
    workers: int = typer.Option(None, "--workers", min=1, help="Worker processes (default: all cores)."),
    backend: str = BackendOption,
    address: str = AddressOption,
    max_frames: int = typer.Option(None, "--max-frames", min=1, help="Frame cap per route (default: none; the route's time budget ends it, as on the leaderboard)."),
    no_expansion: bool = typer.Option(False, "--no-expansion", help="RoG expert without solution-space expansion."),
    no_fov_alignment: bool = typer.Option(False, "--no-fov-alignment", help="RoG expert planning with privileged (all) actors."),
    seed: int = typer.Option(0, "--seed", min=0, max=2**63 - 1, help="Seed of the bootstrap CIs."),
    force: bool = typer.Option(False, "--force", help="Remove an existing output and its unfinished shards first, then run."),
) -> None:
    """Drive every route of a benchmark and score it with the leaderboard's rules."""
    start_route_workers(workers, backend)
    from rogctl.core.driver import driver_name, make_driver
    from rogctl.core.dataset import MAIN_TABLE, ShardStore
    from rogctl.core.evaluate import TABLES, EvalConfig, run_evaluate, summarize_routes
    from rogctl.core.parallel import check_backend, default_workers
    from rogctl.core.sim.benchmarks import BENCHMARKS, benchmark_routes
    from rogctl.core.sim.scenarios import UnknownName

    prof = load_profile_or_fail(profile)
    if benchmark not in BENCHMARKS:
        raise UnknownName(f"unknown benchmark '{benchmark}'; valid: {', '.join(BENCHMARKS)}")
    expert_options = {}
    if no_expansion or no_fov_alignment:
        if driver != "rog":
            raise UserError("--no-expansion / --no-fov-alignment apply to --driver rog only")
        expert_options = {"expansion": not no_expansion, "fov_alignment": not no_fov_alignment}
    make_driver(driver, **expert_options)  # fail fast on a bad name or checkpoint, before any work
    if driver.endswith(".pt"):
        from rogctl.core.policy.checkpoint import load_checkpoint

        load_checkpoint(Path(driver))  # the student loads lazily in the workers: check the file here
    check_backend(backend, address)
    out = out or Path("data/eval") / f"{driver_name(driver)}_{benchmark}.parquet"
    prepare_stage_output(out, force, tuple(name for name in TABLES if name != MAIN_TABLE))
    cfg = EvalConfig(
        benchmark=benchmark,
        driver=driver,
        out=out,
        profile=prof,
        workers=workers or default_workers(),
        backend=backend,
        address=address,
        max_frames=max_frames or 10**9,
        world=world_config(prof),
        expert_options=expert_options,
        command=tuple(command_line()),
        seed=seed,
    )
    total = len(benchmark_routes(benchmark, prof))
    store = ShardStore(out)
    ds_so_far: list[float] = store.done_column(MAIN_TABLE, "ds")  # a resumed run's finished routes count too
    with progress_bar(TextColumn("[bold]evaluate[/] {task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn("DS so far {task.fields[ds]}"), TimeElapsedColumn()) as bar:
        task = bar.add_task(f"{driver_name(driver)} on {benchmark}", total=total, ds=f"{sum(ds_so_far) / len(ds_so_far):.1f}" if ds_so_far else "–")

        def on_route(route_id: str, row: dict) -> None:
            ds_so_far.append(row["ds"])
            bar.update(task, advance=1, ds=f"{sum(ds_so_far) / len(ds_so_far):.1f}")

        bar.update(task, advance=len(store.done_routes()))
        result = run_evaluate(cfg, on_route)
    if result.failures:
        print_failed_routes(result.failures)
        raise typer.Exit(1)
    _print_summary(driver_name(driver), benchmark, summarize_routes(result.routes, seed), out)


def _print_summary(name: str, benchmark: str, s: dict, out: Path) -> None:
    table = titled_table(f"{name} on {benchmark}: {s['n_routes']} routes")
    for col in ("metric", "mean", "95 % bootstrap CI"):
        table.add_column(col, justify="right")
    for key, label in (("ds", "Driving score"), ("sr", "Success rate"), ("rc", "Route completion")):
        table.add_row(label, f"{s[key + '_mean']:.1f}", f"[{s[key + '_lo']:.1f}, {s[key + '_hi']:.1f}]")
    console.print(table)
    from rogctl.core.dataset import sibling_path

    siblings = ", ".join(sibling_path(out, name).name for name in ("events", "frames"))
    console.print(f"wrote {out} (routes) with {siblings} beside it (infraction events, per-frame TTC)")


def register(app: typer.Typer) -> None:
    app.command("evaluate")(evaluate)
