"""`rogctl mix`: post-training samples mixed with pre-training samples at a ratio (default 3:1)."""

from __future__ import annotations

from pathlib import Path

import typer

from rogctl.commands._common import UserError, command_line, console, refuse_nonfinite_features, refuse_overwrite


def mix_cmd(
    post: Path = typer.Argument(..., help="Filtered post-training samples."),
    pretrain: Path = typer.Option(None, "--pretrain", help="Pre-training samples to mix in."),
    ratio: str = typer.Option("3:1", "--ratio", help="post : pretrain."),
    post_only: bool = typer.Option(False, "--post-only", help="No pre-training samples at all."),
    phase: list[str] = typer.Option(None, "--phase", help="Keep only these phases of the post data (pre, post); repeatable."),
    seed: int = typer.Option(0, "--seed", min=0, max=2**63 - 1, help="Seed of the pre-training subsample."),
    out: Path = typer.Option(..., "--out", help="Output samples Parquet."),
    force: bool = typer.Option(False, "--force", help="Overwrite an existing output."),
) -> None:
    """Mix post and pre-training data; the `source` column says where each row came from."""
    from rogctl.core.mix import mix, parse_ratio, pretrain_wanted
    from rogctl.core.samples_io import read_samples, write_samples

    try:
        parsed = parse_ratio(ratio)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    if post_only == (pretrain is not None):
        raise UserError("give exactly one of --pretrain FILE and --post-only")
    bad = sorted(set(phase or []) - {"pre", "post"})
    if bad:
        raise UserError(f"--phase {bad[0]}: expected pre or post")
    refuse_overwrite(out, force, suffix=".parquet")
    post_df, featurizer = read_samples([post])
    refuse_nonfinite_features(post_df, str(post))
    inputs = [post]
    pre_df = None
    if pretrain is not None:
        pre_df, pre_feat = read_samples([pretrain])
        refuse_nonfinite_features(pre_df, str(pretrain))
        if pre_feat.signature() != featurizer.signature():
            raise UserError(f"{pretrain}: featurizer {pre_feat.signature()} differs from {post}'s {featurizer.signature()}")
        inputs.append(pretrain)
    mixed = mix(post_df, pre_df, parsed, seed, tuple(phase) if phase else None)
    if mixed.height == 0:
        raise UserError(f"{post}: no samples left to mix (phases {phase or 'all'})")
    n_post, n_pre = int((mixed["source"] == "post").sum()), int((mixed["source"] == "pretrain").sum())
    wanted = pretrain_wanted(n_post, parsed) if pre_df is not None else 0
    write_samples(out, mixed, featurizer, command_line(), inputs,
                  {"mix": {"ratio": ratio, "post_only": post_only, "phases": phase or [], "seed": seed, "pretrain_wanted": wanted, "pretrain_used": n_pre}})
    counts = mixed.group_by("source").len().sort("source")
    console.print("mixed " + ", ".join(f"{s}: {n}" for s, n in counts.iter_rows()) + f" · wrote {out}")
    if n_pre < wanted:  # the pool ran out: every one of its samples is in, and the ratio is not what was asked
        console.print(f"[yellow]warning:[/] {pretrain} holds only {n_pre} pre-training samples, {wanted} wanted: the mix is {n_post}:{n_pre}, not {ratio}")


def register(app: typer.Typer) -> None:
    app.command("mix")(mix_cmd)
