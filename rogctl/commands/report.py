"""`rogctl report`: every table, figure and claim of the study from the artifacts (DESIGN §10)."""

from __future__ import annotations

from pathlib import Path

import typer

from rogctl.commands._common import UserError, console, err_console, titled_table


def report(
    tables: bool = typer.Option(False, "--tables", help="Write every table (tables/NAME.md and .tex under --out) and the claims."),
    figures: bool = typer.Option(False, "--figures", help="Write the figures: ttc_shift, scores, training and replan_N (the solvability run's first takeover whose replanning succeeded, else its first)."),
    table: list[str] = typer.Option(None, "--table", help="Only this table (repeatable): main, ood, ablation, failures, diagnose, data, abilities, ood_scenarios, cost, claims. Its inputs must exist."),
    event: str = typer.Option(None, "--event", help="Draw a replanning event: [RUN:]ROUTE_ID:EVENT_ID (RUN solvability or infraction; needed where both runs have that event), or an integer index into the solvability run's takeovers table."),
    data: Path = typer.Option(Path("data"), "--data", help="Directory of the artifacts."),
    out: Path = typer.Option(Path("reports"), "--out", help="Directory of the reports."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the bootstrap CIs."),
) -> None:
    """Tables (Markdown + booktabs LaTeX), figures and claims from the Parquet artifacts; never simulates.

    With none of --tables, --figures, --table, --event: all tables and figures; --table and --event make only what they name. A table without any input is skipped with a note; one asked for with --table whose inputs are missing, or an --event that does not exist, exits 2 with a one-line reason."""
    from rogctl.core.report import ReportConfig, ReportInputError, run_report

    if not data.is_dir():
        raise UserError(f"--data {data}: no such directory")
    everything = not (tables or figures or table or event is not None)  # a bare `rogctl report` makes everything
    cfg = ReportConfig(data=data, out=out, tables=tables or everything, figures=figures or everything, names=tuple(table or ()),
                       event=event, seed=seed, command=_resolved_command(tables, figures, table, event, data, out, seed))
    try:
        result = run_report(cfg)
    except ReportInputError as exc:  # a missing input, an unknown table or event: one line, exit 2
        raise UserError(str(exc)) from None
    if result.claims:
        summary = titled_table("Claims (95 % bootstrap CIs)")
        for col in ("ID", "measured effect", "effect", "verdict"):
            summary.add_column(col)
        for c in result.claims:
            e = c.estimate
            effect = "–" if e is None or not e.defined else f"{e.mean:+.2f} [{e.lo:+.2f}, {e.hi:+.2f}]"
            summary.add_row(c.id, c.measure, effect, c.verdict)
        console.print(summary)
    for note in result.notes:
        err_console.print(f"[yellow]note:[/] {note}", highlight=False, soft_wrap=True)
    console.print(f"wrote {len(result.written)} files under {out}: " + ", ".join(str(p.relative_to(out)) for p in result.written), soft_wrap=True)


def _resolved_command(tables: bool, figures: bool, table: list[str] | None, event: str | None, data: Path, out: Path, seed: int) -> tuple[str, ...]:
    """The command as resolved (every option explicit), for the README: it reruns to the same outputs
    whoever called us (a shell, make, or ``rogctl.cli.main`` in a test)."""
    argv = ["rogctl", "report", *(["--tables"] if tables else []), *(["--figures"] if figures else [])]
    for name in table or ():
        argv += ["--table", name]
    if event is not None:
        argv += ["--event", event]
    return (*argv, "--data", str(data), "--out", str(out), "--seed", str(seed))


def register(app: typer.Typer) -> None:
    app.command("report")(report)
