"""Reading and writing ``samples`` artifacts as polars frames, keeping the featurizer they were made with."""

from __future__ import annotations

from pathlib import Path

import polars as pl

from rogctl.core.dataset import ArtifactError, build_provenance, read_table, write_table
from rogctl.core.policy.featurizer import featurizer_metadata
from rogctl.core.train import data_featurizer


def read_samples(paths: list[Path]) -> tuple[pl.DataFrame, object]:
    """Concatenate ``samples`` files; all must share one featurizer. Returns (frame, featurizer config)."""
    frames, signature, featurizer = [], None, None
    for path in paths:
        table = read_table(path, "samples")
        sig, cfg = data_featurizer(Path(path))
        if signature is not None and sig != signature:
            raise ArtifactError(path, f"written with featurizer {sig}, but {paths[0]} with {signature}; inputs must match")
        signature, featurizer = sig, cfg
        frames.append(pl.from_arrow(table))
    return pl.concat(frames, how="vertical") if frames else pl.DataFrame(), featurizer


def write_samples(path: Path, df: pl.DataFrame, featurizer, command: list[str], inputs: list[Path], extra: dict | None = None) -> Path:
    provenance = build_provenance(command, inputs=inputs, extra={**(extra or {}), **featurizer_metadata(featurizer)})
    return write_table(path, df.to_arrow(), "samples", provenance)
