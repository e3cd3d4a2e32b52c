"""`rogctl diagnose`: how often PDM-Lite's pre-takeover plans still collide (the paper's diagnostic)."""

from __future__ import annotations

from pathlib import Path

import typer

from rogctl.commands._common import AddressOption, BackendOption, ProfileOption, UserError, command_line, console, load_profile_or_fail, print_failed_routes, prepare_stage_output, route_progress, start_route_workers, titled_table, world_config

PAPER = {("pre-takeover", 20): 43.18, ("pre-takeover", 40): 29.58, ("post-takeover", 40): 0.47}


def diagnose(
    model: Path = typer.Option(..., "--model", help="The student checkpoint that drives."),
    window: list[int] = typer.Option(None, "--window", help="Pre-takeover window in frames; repeatable (default 20 and 40)."),
    post_window: int = typer.Option(40, "--post-window", min=1, max=400, help="Post-takeover frames."),
    out: Path = typer.Option(Path("data/diagnose.parquet"), "--out", help="Output Parquet (one row per diagnosed frame)."),
    profile: str = ProfileOption,
    benchmark: str = typer.Option("train", "--benchmark", help="Routes to drive."),
    workers: int = typer.Option(None, "--workers", min=1, help="Worker processes (default: all cores)."),
    backend: str = BackendOption,
    address: str = AddressOption,
    max_frames: int = typer.Option(None, "--max-frames", min=1, help="Frame cap per route."),
    force: bool = typer.Option(False, "--force", help="Remove an existing output and its unfinished shards first, then run."),
) -> None:
    """Collision-triggered PDM-Lite takeovers; roll out every window frame's plan and count collisions."""
    start_route_workers(workers, backend)
    from rogctl.core.diagnose import DiagnoseConfig, run_diagnose
    from rogctl.core.parallel import check_backend, default_workers
    from rogctl.core.policy.checkpoint import load_checkpoint
    from rogctl.core.sim.benchmarks import BENCHMARKS, dagger_routes
    from rogctl.core.sim.scenarios import UnknownName

    windows = tuple(sorted(set(window or [20, 40])))
    if any(w <= 0 or w > 400 for w in windows):
        raise UserError(f"--window {[w for w in windows if w <= 0 or w > 400][0]}: expected 1 … 400 frames")
    if benchmark not in BENCHMARKS:
        raise UnknownName(f"unknown benchmark '{benchmark}'; valid: {', '.join(BENCHMARKS)}")
    if not model.is_file():
        raise UserError(f"--model {model}: no such checkpoint file")
    load_checkpoint(model)
    check_backend(backend, address)
    prof = load_profile_or_fail(profile)
    prepare_stage_output(out, force)
    cfg = DiagnoseConfig(out=out, profile=prof, model=model, windows=windows, post_window=post_window, benchmark=benchmark,
                         workers=workers or default_workers(), backend=backend, address=address, max_frames=max_frames or int(prof["collect"]["max_frames"]),
                         world=world_config(prof), command=tuple(command_line()))
    total = len(dagger_routes(benchmark, prof))
    with route_progress("diagnose", "routes", total, out, "frames", "diagnose") as on_route:
        result = run_diagnose(cfg, on_route)
    if result.failures:
        print_failed_routes(result.failures)
        raise typer.Exit(1)
    table = titled_table("PDM-Lite plans under rollout: pre- vs post-takeover collisions")
    for col in ("Split", "Window", "Samples", "Collision", "Rate", "paper"):
        table.add_column(col, justify="left" if col == "Split" else "right")
    for row in result.table.iter_rows(named=True):
        rate = "–" if row["rate_pct"] is None else f"{row['rate_pct']:.2f} %"
        paper = PAPER.get((row["split"], row["window"]))
        table.add_row(row["split"], str(row["window"]), str(row["samples"]), str(row["collision"]), rate, "–" if paper is None else f"{paper:.2f} %")
    console.print(table)
    console.print(f"wrote {out}")


def register(app: typer.Typer) -> None:
    app.command("diagnose")(diagnose)
