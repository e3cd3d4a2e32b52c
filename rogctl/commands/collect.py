"""`rogctl collect`: training data. `--driver expert` is the pre-training collection (DESIGN §8)."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from rogctl.commands._common import ProfileOption, UserError, command_line, console, err_console, load_profile_or_fail, refuse_overwrite


def collect(
    out: Path = typer.Option(..., "--out", help="Output samples Parquet."),
    driver: str = typer.Option(None, "--driver", help="'expert': the expert drives every route (pre-training data)."),
    expert: str = typer.Option("pdm_lite", "--expert", help="The expert: pdm_lite or rog."),
    profile: str = ProfileOption,
    benchmark: str = typer.Option("train", "--benchmark", help="Routes to collect on (the train benchmark)."),
    every: int = typer.Option(None, "--every", min=1, help="Keep every k-th frame (default: the profile's pretrain_every)."),
    workers: int = typer.Option(None, "--workers", min=1, help="Worker processes (default: all cores)."),
    max_frames: int = typer.Option(None, "--max-frames", min=1, help="Frame cap per route (default: the profile's)."),
    seed: int = typer.Option(0, "--seed", help="Recorded seed (scenes are seeded by their routes)."),
    force: bool = typer.Option(False, "--force", help="Overwrite an existing output and discard unfinished shards."),
) -> None:
    """Collect labelled samples on the train routes."""
    from rogctl.core.collect import CollectConfig, run_collect_expert
    from rogctl.core.dataset import ShardStore
    from rogctl.core.driver import EXPERT_DRIVERS
    from rogctl.core.parallel import default_workers
    from rogctl.core.sim.benchmarks import BENCHMARKS, benchmark_routes
    from rogctl.core.sim.scenarios import UnknownName
    from rogctl.core.sim.world import WorldConfig

    if driver != "expert":
        raise UserError("collect needs --driver expert (pre-training collection)")
    if expert not in EXPERT_DRIVERS:
        raise UserError(f"unknown --expert '{expert}'; valid: {', '.join(EXPERT_DRIVERS)}")
    if benchmark not in BENCHMARKS:
        raise UnknownName(f"unknown benchmark '{benchmark}'; valid: {', '.join(BENCHMARKS)}")
    prof = load_profile_or_fail(profile)
    refuse_overwrite(out, force)
    if force:
        ShardStore(out).remove()
    cfg = CollectConfig(
        out=out, profile=prof, expert=expert, benchmark=benchmark,
        every=every or int(prof["collect"]["pretrain_every"]), workers=workers or default_workers(),
        max_frames=max_frames or int(prof["collect"]["max_frames"]), world=WorldConfig(ego_noise=float(prof["world"]["ego_noise"])),
        command=tuple(command_line()), seed=seed,
    )
    total = len(benchmark_routes(benchmark, prof))
    with Progress(TextColumn("[bold]collect[/] {task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[n]} samples"), TimeElapsedColumn(), console=err_console) as bar:
        task = bar.add_task(f"{expert} on {benchmark}", total=total, n=0)
        bar.update(task, advance=len(ShardStore(out).done_routes()))
        n = [0]

        def on_route(route_id: str, samples: int) -> None:
            n[0] += samples
            bar.update(task, advance=1, n=n[0])

        result = run_collect_expert(cfg, on_route)
    if result.failures:
        table = Table(title=f"{len(result.failures)} route(s) failed (rerun to retry only these)")
        table.add_column("route")
        table.add_column("error")
        for f in result.failures:
            table.add_row(f.key, f.error)
        err_console.print(table)
        raise typer.Exit(1)
    table = Table(title=f"pre-training samples ({expert}, every {cfg.every} frames)")
    table.add_column("scenario")
    table.add_column("samples", justify="right")
    for name, count in result.per_scenario.items():
        table.add_row(name, str(count))
    table.add_row("[bold]total", f"[bold]{result.samples}")
    console.print(table)
    console.print(f"wrote {out}")


def register(app: typer.Typer) -> None:
    app.command("collect")(collect)
