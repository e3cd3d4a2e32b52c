"""`rogctl finetune`: train the student on samples (pre-training from scratch or post-training)."""

from __future__ import annotations

import math
from pathlib import Path

import typer
from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn

from rogctl.commands._common import ProfileOption, UserError, command_line, console, load_profile_or_fail, on_interrupt, progress_bar, refuse_overwrite


def finetune(
    data: list[Path] = typer.Argument(..., help="samples Parquet file(s)."),
    out: Path = typer.Option(..., "--out", help="Output checkpoint (.pt), written when training ends (until then each finished epoch goes to NAME.partial.pt); the log goes to NAME.log.parquet."),
    init: Path = typer.Option(None, "--init", help="Start from this checkpoint (post-training)."),
    from_scratch: bool = typer.Option(False, "--from-scratch", help="Train a fresh model (pre-training; the profile's lr/epochs)."),
    profile: str = ProfileOption,
    epochs: int = typer.Option(None, "--epochs", min=1, help="Epochs (default: 5, or the profile's for --from-scratch)."),
    batch_size: int = typer.Option(None, "--batch-size", min=1, help="Batch (default: 24, or the profile's)."),
    lr: float = typer.Option(None, "--lr", min=1e-9, help="Learning rate (default: 1e-5, or the profile's)."),
    seed: int = typer.Option(0, "--seed", min=0, max=2**63 - 1, help="Seed of initialisation, shuffling and the validation split."),
    val_fraction: float = typer.Option(
        None, "--val-fraction", min=0.0, max=0.5,
        help="Share of the routes held out for the validation loss (default: 0.1 with --from-scratch; 0 with --init, so post-training learns from every sample, as in the paper).",
    ),
    max_steps: int = typer.Option(None, "--max-steps", min=1, help="Stop after this many steps."),
    force: bool = typer.Option(False, "--force", help="Overwrite an existing checkpoint."),
) -> None:
    """AdamW + L1 imitation on the geo and temp heads; deterministic with --seed."""
    from rogctl.core.train import FinetuneConfig, FinetuneError, partial_path_for, run_finetune

    if from_scratch == (init is not None):
        raise UserError("give exactly one of --init MODEL and --from-scratch")
    if out.suffix != ".pt":
        raise UserError(f"--out {out}: expected a .pt checkpoint path")
    prof = load_profile_or_fail(profile)
    refuse_overwrite(out, force)
    f = prof["finetune"]
    cfg = FinetuneConfig(
        data=list(data), out=out, init=init, from_scratch=from_scratch,
        epochs=epochs or (int(f["pretrain_epochs"]) if from_scratch else 5),
        batch_size=batch_size or (int(f["pretrain_batch"]) if from_scratch else 24),
        lr=lr or (float(f["pretrain_lr"]) if from_scratch else 1e-5),
        seed=seed, max_steps=max_steps, schedule="cosine" if from_scratch else "constant",
        val_fraction=(0.1 if from_scratch else 0.0) if val_fraction is None else val_fraction,
        command=command_line(), profile=prof["name"],
    )
    def interrupted() -> str:
        if out.exists():  # the checkpoint appears last, after its log
            return f"interrupted after training ended: {out} and its log were written"
        return f"interrupted before training ended: {out} was not written; finished epochs, if any, are in {partial_path_for(out)} (a rerun starts over)"

    on_interrupt(interrupted)
    with progress_bar(TextColumn("[bold]finetune[/]"), BarColumn(), MofNCompleteColumn(), TextColumn("loss {task.fields[loss]}"), TimeElapsedColumn()) as bar:
        task = bar.add_task("steps", total=None, loss="–")
        try:
            result = run_finetune(cfg, progress=lambda step, loss: bar.update(task, completed=step, loss=f"{loss:.3f}"), on_start=lambda total: bar.update(task, total=total))
        except FinetuneError as exc:
            raise UserError(str(exc)) from None
    validation = "no validation split" if math.isnan(result.final_val_loss) else f"final validation L1 {result.final_val_loss:.3f} m"
    plural = lambda n, word: f"{n} {word}{'' if n == 1 else 's'}"  # noqa: E731
    console.print(f"{plural(result.steps, 'step')}, {plural(result.epochs, 'epoch')}, {validation} · wrote {result.checkpoint} and {result.log_path}")


def register(app: typer.Typer) -> None:
    app.command("finetune")(finetune)
