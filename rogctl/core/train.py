"""Finetune (and pre-train from scratch) the student on ``samples`` Parquet (DESIGN §8, §9; paper Sec. 3.1).

``run_finetune(cfg)`` reads as the steps of the stage:

1. read every ``samples`` file once (only the route_id, obs, geo, temp columns), check the featurizer
   signature each file records (``rogctl.featurizer``), the vector lengths and that nothing is NaN/inf;
2. build the model: a fresh one seeded by ``cfg.seed`` (``--from-scratch``) or the ``init`` checkpoint,
   whose featurizer must match the data's;
3. split train/validation by route (a deterministic function of the seed), so no route is in both;
4. AdamW on the L1 imitation loss λ_geo·|geo − geo*| + λ_temp·|temp − temp*|, shuffled by a seeded
   ``torch.Generator``; at each epoch end the validation loss is computed and the state saved to
   ``MODEL.partial.pt`` (:func:`partial_path_for`, its log :func:`partial_log_path_for`), so the file on disk is always the
   last good state — and the checkpoint path itself only ever holds a finished run: the partial file
   is moved there when training ends (an interrupted run leaves nothing a stage would take for a model);
5. a non-finite loss stops training with :class:`FinetuneError` (the last good state stays in the
   partial file);
6. the per-step log (``train_log``) is written next to the checkpoint as ``MODEL.log.parquet``.

Same data and seed → identical weights (dropout is 0 by default; any other randomness draws from a
forked, seeded torch RNG, never the caller's).
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import torch

from rogctl.core.dataset import PROVENANCE_KEY, ArtifactError, build_provenance, read_table, write_table
from rogctl.core.policy.checkpoint import check_featurizer, load_checkpoint, save_checkpoint
from rogctl.core.policy.featurizer import FEATURIZER_KEY, FeaturizerConfig, obs_dim, parse_featurizer_metadata
from rogctl.core.policy.model import ModelConfig, StudentModel, build_model

LABEL_DIM = 20  # 10 waypoints × (x, y)


class FinetuneError(RuntimeError):
    """Training could not finish (e.g. the loss became NaN); one-line message."""


@dataclass
class FinetuneConfig:
    """One finetune run (paper/DESIGN §9 defaults: AdamW, batch 24, lr 1e-5, 5 epochs, L1, λ = 1).

    ``init``: checkpoint to start from; ``from_scratch``: build a fresh model of ``model`` instead
    (exactly one of the two). ``featurizer``: only for from-scratch, to insist on a layout (default:
    the data's). ``max_steps``: stop after that many optimizer steps (smoke tests, budgets).
    ``schedule``: 'constant' or 'cosine' (cosine decay to 0 over the run, for pre-training).
    ``command``/``profile`` go into the provenance of the checkpoint and the log.
    """

    data: list[Path]
    out: Path
    init: Path | None = None
    from_scratch: bool = False
    epochs: int = 5
    batch_size: int = 24
    lr: float = 1e-5
    weight_decay: float = 0.01  # AdamW's default
    seed: int = 0
    val_fraction: float = 0.1  # of the routes
    lambda_geo: float = 1.0
    lambda_temp: float = 1.0
    model: ModelConfig = field(default_factory=ModelConfig)
    featurizer: FeaturizerConfig | None = None
    max_steps: int | None = None
    schedule: str = "constant"
    command: list[str] = field(default_factory=list)
    profile: str | None = None

    def __post_init__(self) -> None:
        self.data = [Path(p) for p in ([self.data] if isinstance(self.data, (str, Path)) else self.data)]
        self.out = Path(self.out)
        self.init = None if self.init is None else Path(self.init)
        if not self.data:
            raise ValueError("finetune needs at least one samples file")
        if self.from_scratch == (self.init is not None):
            raise ValueError("give exactly one of init (a checkpoint) and from_scratch")
        if self.epochs < 1 or self.batch_size < 1 or self.lr <= 0 or (self.max_steps is not None and self.max_steps < 1):
            raise ValueError("epochs, batch_size and max_steps must be >= 1 and lr > 0")
        if not 0.0 <= self.val_fraction < 1.0:
            raise ValueError("val_fraction must be in [0, 1)")
        if self.schedule not in ("constant", "cosine"):
            raise ValueError(f"unknown schedule {self.schedule!r}; valid: constant, cosine")


@dataclass
class FinetuneResult:
    checkpoint: Path
    log_path: Path
    log: pa.Table
    final_val_loss: float  # NaN when there is no validation split
    steps: int
    epochs: int  # epochs finished
    n_train: int
    n_val: int
    wall_s: float


def log_path_for(checkpoint: Path) -> Path:
    """``data/models/NAME.pt`` → ``data/models/NAME.log.parquet``."""
    checkpoint = Path(checkpoint)
    return checkpoint.with_name(checkpoint.stem + ".log.parquet")


def partial_path_for(checkpoint: Path) -> Path:
    """``data/models/NAME.pt`` → ``data/models/NAME.partial.pt``: a running (or stopped) training's last
    finished epoch, moved to ``NAME.pt`` when the training ends."""
    checkpoint = Path(checkpoint)
    return checkpoint.with_name(checkpoint.stem + ".partial" + checkpoint.suffix)


def partial_log_path_for(checkpoint: Path) -> Path:
    """``data/models/NAME.pt`` → ``data/models/NAME.log.partial.parquet``: the log of the epochs in
    :func:`partial_path_for` (not ``*.log.parquet``, which the report reads as a finished model's log)."""
    checkpoint = Path(checkpoint)
    return checkpoint.with_name(checkpoint.stem + ".log.partial.parquet")


# ------------------------------------------------------------------------------------------------------
# data
# ------------------------------------------------------------------------------------------------------
@dataclass
class TrainingData:
    """All samples in memory: obs ``(N, obs_dim)``, geo and temp ``(N, 10, 2)`` float32 tensors,
    route ``(N,)`` route ids, and the featurizer the data was written with."""

    obs: torch.Tensor
    geo: torch.Tensor
    temp: torch.Tensor
    route: np.ndarray
    signature: str
    featurizer: FeaturizerConfig


def data_featurizer(path: Path) -> tuple[str, FeaturizerConfig]:
    """The featurizer a ``samples`` file was written with: file-level ``rogctl.featurizer`` metadata,
    else the ``rogctl.featurizer`` key of its provenance (ArtifactError when neither is there)."""
    metadata = pq.read_schema(path).metadata or {}
    raw = metadata.get(FEATURIZER_KEY.encode())
    if raw is None:
        try:
            raw = json.loads(metadata.get(PROVENANCE_KEY, b"{}")).get(FEATURIZER_KEY)
        except (json.JSONDecodeError, AttributeError):
            raw = None
    if raw is None:
        raise ArtifactError(path, f"no '{FEATURIZER_KEY}' metadata; cannot tell which featurizer wrote the obs column")
    try:
        return parse_featurizer_metadata(raw)
    except (ValueError, TypeError) as err:
        raise ArtifactError(path, f"invalid '{FEATURIZER_KEY}' metadata ({err})") from None


def _fixed_lists(path: Path, table: pa.Table, name: str, width: int) -> np.ndarray:
    """A list<float32> column as an ``(N, width)`` array in one flatten (no per-row Python)."""
    column = table.column(name).combine_chunks()
    if column.null_count:
        raise ArtifactError(path, f"column '{name}' has {column.null_count} null row(s)")
    lengths = pc.list_value_length(column).to_numpy(zero_copy_only=False)
    bad = int((lengths != width).sum())
    if bad:
        found = sorted(set(lengths[lengths != width].tolist()))[:5]
        raise ArtifactError(path, f"{bad} row(s) of column '{name}' do not have {width} values (found lengths {found})")
    values = pc.list_flatten(column).to_numpy(zero_copy_only=False)
    return np.asarray(values, dtype=np.float32).reshape(len(table), width)


def load_samples(paths: list[Path]) -> TrainingData:
    """Read and check ``samples`` files (see the module docstring, step 1)."""
    obs, geo, temp, route = [], [], [], []
    signature = featurizer = None
    for path in paths:
        table = read_table(path, "samples", columns=["route_id", "obs", "geo", "temp"])
        sig, cfg = data_featurizer(path)
        if signature is None:
            signature, featurizer = sig, cfg
        elif sig != signature:
            raise ArtifactError(path, f"written with featurizer {sig}, but {paths[0]} has {signature}; cannot train on both")
        o = _fixed_lists(path, table, "obs", obs_dim(cfg))
        g = _fixed_lists(path, table, "geo", LABEL_DIM)
        t = _fixed_lists(path, table, "temp", LABEL_DIM)
        bad_obs = int((~np.isfinite(o)).any(1).sum())
        if bad_obs:
            raise ArtifactError(path, f"{bad_obs} of {len(o)} samples have NaN/inf features; filter them out before training")
        bad_labels = int(((~np.isfinite(g)).any(1) | (~np.isfinite(t)).any(1)).sum())
        if bad_labels:
            raise ArtifactError(path, f"{bad_labels} of {len(g)} samples have NaN/inf geo/temp labels; filter them out before training")
        obs.append(o), geo.append(g), temp.append(t)
        route.append(table.column("route_id").to_numpy(zero_copy_only=False).astype(str))
    n = sum(len(o) for o in obs)
    if n == 0:
        raise ArtifactError(paths[0], "no samples to train on")
    return TrainingData(
        obs=torch.from_numpy(np.concatenate(obs)),
        geo=torch.from_numpy(np.concatenate(geo)).reshape(n, 10, 2),
        temp=torch.from_numpy(np.concatenate(temp)).reshape(n, 10, 2),
        route=np.concatenate(route),
        signature=signature,
        featurizer=featurizer,
    )


def split_by_route(route: np.ndarray, val_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Row indices ``(train, val)``: a seeded ``val_fraction`` of the distinct routes (at least one
    when there are two or more routes and the fraction is > 0) goes to validation."""
    routes, inverse = np.unique(route, return_inverse=True)
    n_val = 0 if val_fraction <= 0 or len(routes) < 2 else max(1, int(round(val_fraction * len(routes))))
    n_val = min(n_val, len(routes) - 1)
    val_routes = np.random.default_rng(seed).permutation(len(routes))[:n_val]
    is_val = np.isin(inverse, val_routes)
    return np.flatnonzero(~is_val), np.flatnonzero(is_val)


# ------------------------------------------------------------------------------------------------------
# training
# ------------------------------------------------------------------------------------------------------
def _losses(model: StudentModel, obs, geo, temp, cfg: FinetuneConfig):
    pred_geo, pred_temp = model(obs)
    loss_geo = (pred_geo - geo).abs().mean()
    loss_temp = (pred_temp - temp).abs().mean()
    return cfg.lambda_geo * loss_geo + cfg.lambda_temp * loss_temp, loss_geo, loss_temp


@torch.no_grad()
def evaluate_loss(model: StudentModel, data: TrainingData, rows: np.ndarray, cfg: FinetuneConfig, batch: int = 4096) -> float:
    """Mean (per sample) validation loss over ``rows``; NaN when empty."""
    if len(rows) == 0:
        return math.nan
    was_training = model.training
    model.eval()
    total = 0.0
    for start in range(0, len(rows), batch):
        idx = torch.from_numpy(rows[start : start + batch])
        loss, _, _ = _losses(model, data.obs[idx], data.geo[idx], data.temp[idx], cfg)
        total += float(loss) * len(idx)
    model.train(was_training)
    return total / len(rows)


def run_finetune(
    cfg: FinetuneConfig,
    progress: Callable[[int, float], None] | None = None,
    on_start: Callable[[int], None] | None = None,
) -> FinetuneResult:
    """Train (see the module docstring). ``on_start(total_steps)`` is called once before the first
    step and ``progress(step, loss)`` after every step (a rich progress bar). Raises ArtifactError
    (bad data), CheckpointError (bad or mismatched init) and FinetuneError (non-finite loss)."""
    t0 = time.perf_counter()
    # 1. data
    data = load_samples(cfg.data)

    # 2. model
    if cfg.from_scratch:
        if cfg.featurizer is not None and cfg.featurizer.signature() != data.signature:
            raise ArtifactError(cfg.data[0], f"written with featurizer {data.signature}, the run asks for {cfg.featurizer.signature()}")
        featurizer_cfg, model_cfg = data.featurizer, cfg.model
        model = build_model(model_cfg, featurizer_cfg, seed=cfg.seed)
    else:
        model, featurizer_cfg, model_cfg, header = load_checkpoint(cfg.init)
        check_featurizer(header, data.signature, cfg.init)

    # 3. split
    train_rows, val_rows = split_by_route(data.route, cfg.val_fraction, cfg.seed)
    if len(train_rows) == 0:
        raise ArtifactError(cfg.data[0], "no training samples left after the validation split")
    steps_per_epoch = math.ceil(len(train_rows) / cfg.batch_size)
    total_steps = steps_per_epoch * cfg.epochs if cfg.max_steps is None else min(cfg.max_steps, steps_per_epoch * cfg.epochs)
    inputs = list(cfg.data) + ([cfg.init] if cfg.init is not None else [])
    provenance = build_provenance(
        cfg.command or ["rogctl", "finetune"],
        inputs=inputs,
        seeds={"finetune": cfg.seed},
        profile=cfg.profile,
        extra={
            "finetune": {
                "epochs": cfg.epochs, "batch_size": cfg.batch_size, "lr": cfg.lr, "weight_decay": cfg.weight_decay,
                "val_fraction": cfg.val_fraction, "lambda_geo": cfg.lambda_geo, "lambda_temp": cfg.lambda_temp,
                "schedule": cfg.schedule, "max_steps": cfg.max_steps, "from_scratch": cfg.from_scratch,
                "n_train": int(len(train_rows)), "n_val": int(len(val_rows)),
            }
        },
    )

    # 4. optimise
    optimizer = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    generator = torch.Generator().manual_seed(cfg.seed)
    train_index = torch.from_numpy(train_rows)
    log = {name: [] for name in ("step", "epoch", "loss", "loss_geo", "loss_temp", "val_loss", "lr")}
    log_path, partial = log_path_for(cfg.out), partial_path_for(cfg.out)
    step, epochs_done, val_loss = 0, 0, math.nan
    saved_epoch: int | None = None
    if on_start is not None:
        on_start(total_steps)

    def write_log(final: bool = False) -> pa.Table:
        # the final log also records the training's wall seconds (the report's cost estimate)
        extra = {"checkpoint": str(cfg.out)} | ({"train_wall_s": round(time.perf_counter() - t0, 2)} if final else {})
        path = log_path if final else partial_log_path_for(cfg.out)
        write_table(path, log, "train_log", provenance | extra)
        return read_table(path, "train_log")

    model.train()
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(cfg.seed)  # dropout, if enabled, draws from here, not from the caller's RNG
        for epoch in range(cfg.epochs):
            order = train_index[torch.randperm(len(train_index), generator=generator)]
            epoch_start_step = step
            for start in range(0, len(order), cfg.batch_size):
                if step >= total_steps:
                    break
                lr = cfg.lr if cfg.schedule == "constant" else 0.5 * cfg.lr * (1.0 + math.cos(math.pi * step / total_steps))
                for group in optimizer.param_groups:
                    group["lr"] = lr
                idx = order[start : start + cfg.batch_size]
                loss, loss_geo, loss_temp = _losses(model, data.obs[idx], data.geo[idx], data.temp[idx], cfg)
                # 5. a NaN/inf loss would poison the weights: stop before the update
                if not torch.isfinite(loss):
                    write_log()
                    kept = f"last good state in {partial} (epoch {saved_epoch})" if saved_epoch is not None else "no checkpoint was written"
                    raise FinetuneError(f"loss became {loss.item()} at step {step + 1} (epoch {epoch}); stopped; {kept}; {cfg.out} was not written")
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                optimizer.step()
                step += 1
                values = {"step": step, "epoch": epoch, "loss": loss.item(), "loss_geo": loss_geo.item(),
                          "loss_temp": loss_temp.item(), "val_loss": math.nan, "lr": lr}
                for name, value in values.items():
                    log[name].append(value)
                if progress is not None:
                    progress(step, values["loss"])
            # epoch end (or the step budget ran out mid-epoch): validate and keep this state on disk
            if step > epoch_start_step:
                val_loss = evaluate_loss(model, data, val_rows, cfg)
                log["val_loss"][-1] = val_loss
                save_checkpoint(partial, model, featurizer_cfg, model_cfg, provenance | {"epoch": epoch, "step": step, "val_loss": val_loss})
                saved_epoch = epoch
                epochs_done = epoch + 1
                write_log()
            if step >= total_steps:
                break

    # 6. the finished log, then the checkpoint: the checkpoint path is the last to appear, so a finished
    # checkpoint always has its log beside it (a process killed in between leaves the partial checkpoint)
    table = write_log(final=True)
    os.replace(partial, cfg.out)
    partial_log_path_for(cfg.out).unlink(missing_ok=True)
    return FinetuneResult(
        checkpoint=cfg.out,
        log_path=log_path,
        log=table,
        final_val_loss=val_loss,
        steps=step,
        epochs=epochs_done,
        n_train=int(len(train_rows)),
        n_val=int(len(val_rows)),
        wall_s=time.perf_counter() - t0,
    )
