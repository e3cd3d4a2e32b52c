"""`rogctl filter`: the App. D.6 rules over collected takeover samples, with a per-rule report."""

from __future__ import annotations

from pathlib import Path

import typer

from rogctl.commands._common import UserError, command_line, console, refuse_nonfinite_features, refuse_overwrite, titled_table


def filter_cmd(
    inputs: list[Path] = typer.Argument(..., help="samples Parquet files from `rogctl collect --trigger ...`."),
    out: Path = typer.Option(..., "--out", help="Output samples Parquet."),
    no_observability_filter: bool = typer.Option(False, "--no-observability-filter", help="Keep pre-takeover collision frames whose actor was out of view (ablation)."),
    force: bool = typer.Option(False, "--force", help="Overwrite an existing output."),
) -> None:
    """Keep informative samples: discrepancy, stuck and observability rules."""
    from rogctl.core.filters import apply_filters
    from rogctl.core.samples_io import read_samples, write_samples

    refuse_overwrite(out, force, suffix=".parquet")
    df, featurizer = read_samples(inputs)
    if df.height == 0:
        raise UserError(f"{', '.join(map(str, inputs))}: no samples to filter")
    refuse_nonfinite_features(df, ", ".join(map(str, inputs)))
    refuse_nonfinite_speeds(df, ", ".join(map(str, inputs)))
    refuse_non_takeover_samples(df, ", ".join(map(str, inputs)))
    kept, report = apply_filters(df, observability=not no_observability_filter)
    table = titled_table(f"filter: {report.rows_in} samples in")
    table.add_column("rule (in order)")
    table.add_column("removed", justify="right")
    for name, n in report.removed:
        table.add_row(name, str(n))
    table.add_row("[bold]kept", f"[bold]{kept.height}")
    console.print(table)
    comp = titled_table("kept samples by trigger and phase (paper Tab. 8)")
    for col in ("trigger", "phase", "samples"):
        comp.add_column(col, justify="right" if col == "samples" else "left")
    for row in report.kept.iter_rows(named=True):
        comp.add_row(row["trigger"], row["phase"], str(row["samples"]))
    console.print(comp)
    write_samples(out, kept, featurizer, command_line(), list(inputs), {"filter": {"observability": not no_observability_filter, "removed": report.removed}})
    console.print(f"wrote {out}")


def refuse_nonfinite_speeds(df, source: str) -> None:
    """Refuse samples with a NaN/inf ego speed, counted, before the rules run: the stuck rules average
    it over an event, and one NaN would make the mean NaN and the event never stuck (NaN < x is false)."""
    import polars as pl

    bad = df.select((~pl.col("ego_speed").is_finite()).fill_null(False).sum()).item()
    if bad:
        raise UserError(f"{source}: {bad} of {df.height} samples have a NaN/inf ego_speed, which the stuck rules average; fix the collection that wrote them")


def refuse_non_takeover_samples(df, source: str) -> None:
    """The rules judge takeover windows (App. D.6): refuse samples of another phase (pre-training data)."""
    phases = sorted(set(df["phase"].unique().to_list()) - {"pre", "post"})
    if phases:
        raise UserError(f"{source}: holds {', '.join(map(repr, phases))} samples; filter takes DAgger samples (phases 'pre' and 'post', from `rogctl collect --trigger ...`)")


def register(app: typer.Typer) -> None:
    app.command("filter")(filter_cmd)
