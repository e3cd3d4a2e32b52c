"""Mixing post-training and pre-training samples at a fixed ratio (DESIGN §9; paper 3 : 1)."""

from __future__ import annotations

import numpy as np
import polars as pl


def parse_ratio(text: str) -> tuple[int, int]:
    """'3:1' → (3, 1); both parts positive integers (ValueError with the expected form otherwise)."""
    try:
        post, pre = (int(p) for p in text.split(":"))
    except ValueError:
        raise ValueError(f"--ratio '{text}': expected POST:PRETRAIN, e.g. 3:1") from None
    if post <= 0 or pre <= 0:
        raise ValueError(f"--ratio '{text}': both parts must be positive (use --post-only for no pre-training data)")
    return post, pre


def pretrain_wanted(n_post: int, ratio: tuple[int, int]) -> int:
    """Pre-training samples the ratio asks for beside ``n_post`` post-training samples: round(n_post · pre / post)."""
    return int(round(n_post * ratio[1] / ratio[0]))


def mix(post: pl.DataFrame, pretrain: pl.DataFrame | None, ratio: tuple[int, int], seed: int, phases: tuple[str, ...] | None = None) -> pl.DataFrame:
    """All (selected-phase) post samples plus ``len(post) · pre / post`` pre-training samples drawn
    without replacement (all of them, if fewer) with ``np.random.default_rng(seed)``. ``source``
    says where each row came from; rows keep their original relative order within each source."""
    if phases:
        post = post.filter(pl.col("phase").is_in(list(phases)))
    post = post.with_columns(pl.lit("post").alias("source"))
    if pretrain is None:
        return post
    n = min(pretrain_wanted(post.height, ratio), pretrain.height)
    rng = np.random.default_rng(seed)
    rows = np.sort(rng.choice(pretrain.height, size=n, replace=False)) if n else np.zeros(0, dtype=np.int64)
    picked = pretrain[rows.tolist()].with_columns(pl.lit("pretrain").alias("source"))
    return pl.concat([post, picked], how="vertical")
