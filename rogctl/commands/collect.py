"""`rogctl collect`: training data. `--driver expert` is the pre-training collection (DESIGN §8)."""

from __future__ import annotations

from pathlib import Path

import typer

from rogctl.commands._common import AddressOption, BackendOption, ProfileOption, UserError, command_line, console, load_profile_or_fail, print_failed_routes, prepare_stage_output, route_progress, start_route_workers, titled_table, world_config


def collect(
    out: Path = typer.Option(..., "--out", help="Output samples Parquet."),
    driver: str = typer.Option(None, "--driver", help="'expert': the expert drives every route (pre-training data)."),
    trigger: str = typer.Option(None, "--trigger", help="DAgger run: 'infraction' or 'solvability' takeovers (restart is always on)."),
    model: Path = typer.Option(None, "--model", help="The student checkpoint driving a DAgger run."),
    expert: str = typer.Option(None, "--expert", help="pdm_lite or rog (default: pdm_lite with --driver expert, rog with --trigger; --trigger solvability needs rog)."),
    no_expansion: bool = typer.Option(False, "--no-expansion", help="RoG expert without solution-space expansion (ablation)."),
    no_fov_alignment: bool = typer.Option(False, "--no-fov-alignment", help="RoG expert with privileged perception (ablation)."),
    pre_window: int = typer.Option(None, "--pre-window", min=0, max=400, help="Pre-takeover student frames kept (infraction trigger; default 40)."),
    post_window: int = typer.Option(None, "--post-window", min=1, max=400, help="Post-takeover expert frames kept (default 40)."),
    profile: str = ProfileOption,
    benchmark: str = typer.Option("train", "--benchmark", help="Routes to collect on (the train benchmark)."),
    every: int = typer.Option(None, "--every", min=1, help="Keep every k-th frame (default: the profile's pretrain_every)."),
    workers: int = typer.Option(None, "--workers", min=1, help="Worker processes (default: all cores)."),
    backend: str = BackendOption,
    address: str = AddressOption,
    max_frames: int = typer.Option(None, "--max-frames", min=1, help="Frame cap per route (default: the profile's)."),
    seed: int = typer.Option(0, "--seed", min=0, max=2**63 - 1, help="Recorded seed (scenes are seeded by their routes)."),
    force: bool = typer.Option(False, "--force", help="Remove an existing output and its unfinished shards first, then run."),
) -> None:
    """Collect labelled samples on the train routes: pre-training (--driver expert) or DAgger (--trigger)."""
    start_route_workers(workers, backend)
    from rogctl.core.collect import CollectConfig, DaggerConfig, run_collect_dagger, run_collect_expert
    from rogctl.core.driver import EXPERT_DRIVERS
    from rogctl.core.parallel import check_backend, default_workers
    from rogctl.core.sim.benchmarks import BENCHMARKS, benchmark_routes, dagger_routes
    from rogctl.core.sim.scenarios import UnknownName

    if (driver is None) == (trigger is None):
        raise UserError("give exactly one of --driver expert (pre-training data) and --trigger infraction|solvability (DAgger)")
    if driver is not None and driver != "expert":
        raise UserError(f"--driver {driver}: collect only knows --driver expert")
    if trigger is not None and trigger not in ("infraction", "solvability"):
        raise UserError(f"unknown --trigger '{trigger}'; valid: infraction, solvability")
    if trigger is not None and model is None:
        raise UserError("--trigger needs --model MODEL.pt (the student that drives)")
    if trigger is not None and not model.is_file():
        raise UserError(f"--model {model}: no such checkpoint file")
    # options of the other kind of run would be silently ignored: refuse them
    if driver is not None:
        given = [name for name, value in (("--model", model), ("--pre-window", pre_window), ("--post-window", post_window)) if value is not None]
        if given:
            raise UserError(f"{', '.join(given)} {'applies' if len(given) == 1 else 'apply'} to a DAgger run (--trigger) only, not to --driver expert")
    elif every is not None:
        raise UserError("--every applies to --driver expert only; a DAgger run keeps its takeover windows' frames")
    elif trigger == "solvability" and pre_window is not None:
        raise UserError("--pre-window applies to --trigger infraction only: a solvability-aware takeover keeps post-takeover frames only")
    expert = expert or ("pdm_lite" if driver else "rog")
    if (no_expansion or no_fov_alignment) and expert != "rog":
        raise UserError("--no-expansion / --no-fov-alignment apply to --expert rog only")
    if expert not in EXPERT_DRIVERS:
        raise UserError(f"unknown --expert '{expert}'; valid: {', '.join(EXPERT_DRIVERS)}")
    if trigger == "solvability" and expert != "rog":
        # PDM-Lite does not replan: it reports no R-TTC or replanning outcome, so the trigger would never fire
        raise UserError(f"--trigger solvability needs --expert rog (the trigger reads its R-TTC and replanning outcome), not {expert}")
    if benchmark not in BENCHMARKS:
        raise UnknownName(f"unknown benchmark '{benchmark}'; valid: {', '.join(BENCHMARKS)}")
    check_backend(backend, address)
    prof = load_profile_or_fail(profile)
    prepare_stage_output(out, force, () if driver else ("takeovers",))
    common = dict(
        out=out, profile=prof, expert=expert, benchmark=benchmark, workers=workers or default_workers(), backend=backend, address=address,
        max_frames=max_frames or int(prof["collect"]["max_frames"]), world=world_config(prof),
        command=tuple(command_line()), seed=seed,
    )
    options = {"expansion": not no_expansion, "fov_alignment": not no_fov_alignment} if expert == "rog" else {}
    if trigger is None:
        cfg = CollectConfig(every=every or int(prof["collect"]["pretrain_every"]), expert_options=options, **common)
        run, label = run_collect_expert, f"{expert} on {benchmark}"
    else:
        from rogctl.core.policy.checkpoint import load_checkpoint
        from rogctl.core.triggers import TriggerConfig

        load_checkpoint(model)  # refuse a bad checkpoint before any work
        windows = {name: value for name, value in (("pre_window", pre_window), ("post_window", post_window)) if value is not None}  # else TriggerConfig's
        cfg = DaggerConfig(model=model, mode=trigger, expert_options=options, triggers=TriggerConfig(**windows), **common)
        run, label = run_collect_dagger, f"{trigger} takeovers, {model.stem} + {expert}"
    total = len(benchmark_routes(benchmark, prof) if trigger is None else dagger_routes(benchmark, prof))
    with route_progress("collect", label, total, out, "samples", "samples") as on_route:
        result = run(cfg, on_route)
    if result.failures:
        print_failed_routes(result.failures)
        raise typer.Exit(1)
    if trigger is None:
        table = titled_table(f"pre-training samples ({expert}, every {cfg.every} frames)")
        table.add_column("scenario")
        table.add_column("samples", justify="right")
        for name, count in result.per_scenario.items():
            table.add_row(name, str(count))
        table.add_row("[bold]total", f"[bold]{result.samples}")
        console.print(table)
    else:
        _print_dagger_summary(out)
    console.print(f"wrote {out}")


def _print_dagger_summary(out: Path) -> None:
    """Events and samples by trigger and outcome (and samples by phase), from the written artifacts."""
    import polars as pl

    from rogctl.core.dataset import sibling_path

    events = pl.read_parquet(sibling_path(out, "takeovers")).group_by(["trigger", "outcome"]).len().rename({"len": "events"})
    samples = pl.read_parquet(out, columns=["trigger", "event_type", "phase"]).rename({"event_type": "outcome"})
    by_phase = samples.group_by(["trigger", "outcome"]).agg((pl.col("phase") == "pre").sum().alias("pre"), (pl.col("phase") == "post").sum().alias("post"))
    summary = events.join(by_phase, on=["trigger", "outcome"], how="full", coalesce=True).fill_null(0).sort(["trigger", "outcome"])
    table = titled_table("takeover events and samples")
    for col in ("trigger", "outcome", "events", "pre samples", "post samples"):
        table.add_column(col, justify="left" if col in ("trigger", "outcome") else "right")
    for row in summary.iter_rows(named=True):
        table.add_row(row["trigger"], row["outcome"], str(row["events"]), str(row["pre"]), str(row["post"]))
    table.add_row("[bold]total", "", f"[bold]{summary['events'].sum()}", f"[bold]{summary['pre'].sum()}", f"[bold]{summary['post'].sum()}")
    console.print(table)


def register(app: typer.Typer) -> None:
    app.command("collect")(collect)
