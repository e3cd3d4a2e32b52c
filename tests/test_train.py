"""Finetune: checked samples input, route-wise split, determinism, NaN guards, log and checkpoints."""

from __future__ import annotations

import math

import numpy as np
import pyarrow.parquet as pq
import pytest
import torch

from rogctl.core import train as train_module
from rogctl.core.dataset import ArtifactError, build_provenance, read_table, write_table
from rogctl.core.policy.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from rogctl.core.policy.featurizer import FeaturizerConfig, featurizer_metadata, obs_dim
from rogctl.core.policy.model import ModelConfig, build_model
from rogctl.core.train import FinetuneConfig, FinetuneError, load_samples, log_path_for, run_finetune, split_by_route

TINY = ModelConfig(d_model=32, n_layers=2, n_heads=2, ff_dim=64)


def samples_columns(n: int = 96, n_routes: int = 6, seed: int = 0, config: FeaturizerConfig = FeaturizerConfig()) -> dict:
    """A synthetic ``samples`` column dict whose labels depend on the features (route points, speed)."""
    rng = np.random.default_rng(seed)
    dim = obs_dim(config)
    obs = np.zeros((n, dim), np.float32)
    a = config.max_actors * 12
    obs[:, :a] = rng.normal(0.0, 0.5, (n, a))
    obs[:, 11:a:12] = (rng.random((n, config.max_actors)) < 0.4).astype(np.float32)  # valid flags
    curvature = rng.normal(0.0, 0.02, n)
    s = 2.0 * np.arange(1, 11)
    route = np.stack([s[None].repeat(n, 0), curvature[:, None] * s**2], -1)  # (n, 10, 2) metres
    obs[:, a : a + 20] = (route / 20.0).reshape(n, 20)
    obs[:, -5:-1] = np.eye(4, dtype=np.float32)[rng.integers(0, 4, n)][:, :4]
    speed = rng.uniform(0.0, 15.0, n)
    obs[:, -2] = speed / 20.0
    obs[:, -1] = 1.0
    t = 0.25 * np.arange(1, 11)
    temp = np.stack([speed[:, None] * t, curvature[:, None] * (speed[:, None] * t) ** 2], -1)
    return {
        "run_id": ["run"] * n, "route_id": [f"r{i % n_routes}" for i in range(n)], "scenario": ["highway_dense"] * n,
        "variant": ["base"] * n, "seed": np.arange(n) % n_routes, "frame": np.arange(n, dtype=np.int32),
        "phase": ["pretrain"] * n, "trigger": [""] * n, "event_type": [""] * n, "event_id": np.full(n, -1),
        "frames_to_event": np.full(n, -1, np.int32), "controller": ["expert"] * n,
        "obs": list(obs), "geo": list(route.reshape(n, 20).astype(np.float32)), "temp": list(temp.reshape(n, 20).astype(np.float32)),
        "expert_target_speed": speed.astype(np.float32), "expert_steer": np.zeros(n, np.float32),
        "student_target_speed": np.full(n, np.nan, np.float32), "student_steer": np.full(n, np.nan, np.float32),
        "ego_speed": speed.astype(np.float32), "rttc": np.full(n, np.inf, np.float32), "ttc": np.full(n, np.inf, np.float32),
        "actor_id": np.full(n, -1), "actor_visible": np.zeros(n, bool), "source": ["pretrain"] * n,
        "expert_throttle": np.zeros(n, np.float32), "expert_brake": np.zeros(n, np.float32), "student_geo": [None] * n,
        "student_temp": [None] * n, "student_throttle": np.full(n, np.nan, np.float32), "student_brake": np.full(n, np.nan, np.float32),
        "ego_x": np.arange(n, dtype=np.float64), "ego_y": np.zeros(n), "ego_yaw": np.zeros(n, np.float32),
    }


def write_samples(path, columns=None, config: FeaturizerConfig = FeaturizerConfig(), with_featurizer: bool = True):
    extra = featurizer_metadata(config) if with_featurizer else None
    return write_table(path, columns or samples_columns(config=config), "samples", build_provenance(["test"], extra=extra))


def scratch(tmp_path, data, name="m.pt", **kwargs) -> FinetuneConfig:
    options = dict(data=[data], out=tmp_path / name, from_scratch=True, epochs=2, batch_size=24, lr=1e-3, model=TINY, seed=7)
    return FinetuneConfig(**(options | kwargs))


@pytest.fixture
def samples(tmp_path):
    return write_samples(tmp_path / "pretrain.parquet")


def test_samples_load_once_into_tensors(samples):
    data = load_samples([samples])
    assert data.obs.shape == (96, obs_dim()) and data.geo.shape == data.temp.shape == (96, 10, 2)
    assert data.obs.dtype == torch.float32 and data.signature == FeaturizerConfig().signature()


def test_split_is_by_route_and_deterministic():
    route = np.array([f"r{i % 10}" for i in range(200)])
    train, val = split_by_route(route, 0.2, seed=1)
    assert set(route[train]).isdisjoint(route[val]) and len(set(route[val])) == 2
    assert len(train) + len(val) == 200
    np.testing.assert_array_equal(val, split_by_route(route, 0.2, seed=1)[1])
    assert len(split_by_route(np.array(["only"] * 5), 0.5, 0)[1]) == 0  # one route: no validation


def test_finetune_with_a_fixed_seed_gives_identical_weights(tmp_path, samples):
    a = run_finetune(scratch(tmp_path, samples, "a.pt"))
    b = run_finetune(scratch(tmp_path, samples, "b.pt"))
    wa, wb = load_checkpoint(a.checkpoint)[0].state_dict(), load_checkpoint(b.checkpoint)[0].state_dict()
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    assert a.log.column("loss").to_pylist() == b.log.column("loss").to_pylist()
    c = run_finetune(scratch(tmp_path, samples, "c.pt", seed=8))
    wc = load_checkpoint(c.checkpoint)[0].state_dict()
    assert not all(torch.equal(wa[k], wc[k]) for k in wa)


def test_training_reduces_the_loss_and_writes_the_log_next_to_the_checkpoint(tmp_path, samples):
    steps, starts = [], []
    result = run_finetune(scratch(tmp_path, samples, epochs=6), progress=lambda s, loss: steps.append((s, loss)), on_start=starts.append)
    assert result.log_path == tmp_path / "m.log.parquet" == log_path_for(tmp_path / "m.pt")
    log = read_table(result.log_path, "train_log")
    assert starts == [result.steps] and [s for s, _ in steps] == list(range(1, result.steps + 1))
    assert log.num_rows == result.steps == 6 * math.ceil(result.n_train / 24)
    val = np.array(log.column("val_loss").to_pylist())
    assert np.isfinite(val).sum() == 6 and np.isfinite(val[-1]) and result.final_val_loss == val[-1]
    loss = np.array(log.column("loss").to_pylist())
    assert loss[-3:].mean() < loss[:3].mean()
    header = load_checkpoint(result.checkpoint)[3]
    assert header["provenance"]["seeds"] == {"finetune": 7} and header["provenance"]["epoch"] == 5


def _applied_lrs(monkeypatch) -> list[float]:
    """The learning rate AdamW actually steps with, one entry per optimiser step."""
    applied: list[float] = []
    real_step = torch.optim.AdamW.step

    def step(self, *args, **kwargs):
        applied.append(self.param_groups[0]["lr"])
        return real_step(self, *args, **kwargs)

    monkeypatch.setattr(torch.optim.AdamW, "step", step)
    return applied


def test_constant_schedule_logs_and_applies_the_configured_lr(tmp_path, samples, monkeypatch):
    applied = _applied_lrs(monkeypatch)
    result = run_finetune(scratch(tmp_path, samples, lr=3e-4))
    lr = read_table(result.log_path, "train_log").column("lr").to_pylist()
    assert len(lr) == result.steps > 1 and lr == [3e-4] * result.steps and applied == lr


def test_cosine_schedule_decays_from_lr_towards_zero_over_the_run(tmp_path, samples, monkeypatch):
    # logged step s (1-based) trained with 0.5 · lr · (1 + cos(π · (s − 1) / total)): no warm-up, no floor
    applied = _applied_lrs(monkeypatch)
    result = run_finetune(scratch(tmp_path, samples, "cos.pt", schedule="cosine", epochs=2))
    log = read_table(result.log_path, "train_log").to_pydict()
    total = result.steps
    assert log["step"] == list(range(1, total + 1)) and total == 2 * math.ceil(result.n_train / 24) and total % 2 == 0
    expected = [0.5e-3 * (1.0 + math.cos(math.pi * (s - 1) / total)) for s in log["step"]]
    assert log["lr"] == pytest.approx(expected, rel=1e-12, abs=1e-18) and applied == log["lr"]
    assert log["lr"][0] == 1e-3 and log["lr"][total // 2] == pytest.approx(0.5e-3, rel=1e-12)  # cos 0 = 1, cos π/2 = 0
    assert np.all(np.diff(log["lr"]) < 0) and log["lr"][-1] > 0.0
    # max_steps shortens the run and the decay with it: total 3 → lr · (1, 3/4, 1/4)
    applied.clear()
    short = run_finetune(scratch(tmp_path, samples, "short.pt", schedule="cosine", epochs=2, max_steps=3, lr=2e-3))
    lr = read_table(short.log_path, "train_log").column("lr").to_pylist()
    assert lr == pytest.approx([2e-3, 1.5e-3, 0.5e-3], rel=1e-12) and applied == lr


def test_finetune_from_a_checkpoint_and_max_steps(tmp_path, samples):
    init = save_checkpoint(tmp_path / "init.pt", build_model(TINY, FeaturizerConfig(), seed=0), FeaturizerConfig(), TINY, {})
    result = run_finetune(FinetuneConfig(data=[samples], out=tmp_path / "post.pt", init=init, epochs=5, max_steps=3))
    assert result.steps == 3 and result.log.num_rows == 3 and np.isfinite(result.final_val_loss)
    assert load_checkpoint(result.checkpoint)[2] == TINY


def test_checkpoint_trained_on_another_featurizer_is_refused(tmp_path, samples):
    other = FeaturizerConfig(max_actors=8)
    init = save_checkpoint(tmp_path / "init.pt", build_model(TINY, other, seed=0), other, TINY, {})
    with pytest.raises(CheckpointError, match=f"init.pt: checkpoint was trained on featurizer {other.signature()}, data has"):
        run_finetune(FinetuneConfig(data=[samples], out=tmp_path / "post.pt", init=init))


def test_nan_features_are_refused_with_their_count(tmp_path):
    columns = samples_columns()
    for i in (3, 10, 11):
        columns["obs"][i] = columns["obs"][i].copy()
        columns["obs"][i][5] = np.nan
    columns["obs"][20] = columns["obs"][20].copy()
    columns["obs"][20][0] = np.inf
    path = write_samples(tmp_path / "nan.parquet", columns)
    with pytest.raises(ArtifactError, match=r"nan.parquet: 4 of 96 samples have NaN/inf features"):
        run_finetune(scratch(tmp_path, path))


def test_wrong_schema_parquet_is_refused_naming_the_file(tmp_path):
    path = write_table(tmp_path / "frames.parquet", {"route_id": ["r"], "driver": ["d"], "frame": [0], "ego_speed": [1.0],
                       "ttc": [1.0], "rttc": [1.0], "controller": ["expert"]}, "eval_frames", build_provenance(["test"]))
    with pytest.raises(ArtifactError, match=r"frames.parquet: schema is 'eval_frames/1', expected 'samples'"):
        run_finetune(scratch(tmp_path, path))


def test_obs_of_the_wrong_length_are_refused(tmp_path):
    columns = samples_columns()
    columns["obs"][4] = columns["obs"][4][:-1]
    path = write_samples(tmp_path / "short.parquet", columns)
    with pytest.raises(ArtifactError, match=r"1 row\(s\) of column 'obs' do not have 219 values"):
        load_samples([path])


def test_samples_without_featurizer_metadata_are_refused(tmp_path):
    path = write_samples(tmp_path / "anon.parquet", with_featurizer=False)
    with pytest.raises(ArtifactError, match="no 'rogctl.featurizer' metadata"):
        load_samples([path])


def test_files_of_different_featurizers_are_not_mixed(tmp_path, samples):
    other = FeaturizerConfig(max_actors=8)
    path = write_samples(tmp_path / "other.parquet", config=other)
    with pytest.raises(ArtifactError, match="cannot train on both"):
        load_samples([samples, path])


def test_nan_loss_stops_training_and_keeps_the_last_good_checkpoint(tmp_path, samples, monkeypatch):
    calls = {"n": 0}
    real = train_module._losses

    def poisoned(model, obs, geo, temp, cfg):
        calls["n"] += 1
        loss, lg, lt = real(model, obs, geo, temp, cfg)
        return (loss * math.nan, lg, lt) if calls["n"] == 6 else (loss, lg, lt)  # epoch 0 has 4 steps (+1 val)

    monkeypatch.setattr(train_module, "_losses", poisoned)
    with pytest.raises(FinetuneError, match=r"loss became nan at step 5 \(epoch 1\); stopped; last good state in .*m.partial.pt \(epoch 0\); .*m.pt was not written"):
        run_finetune(scratch(tmp_path, samples, epochs=3))
    header = load_checkpoint(tmp_path / "m.partial.pt")[3]
    assert header["provenance"]["epoch"] == 0
    assert read_table(tmp_path / "m.log.partial.parquet", "train_log").num_rows == 4
    assert not (tmp_path / "m.pt").exists() and not (tmp_path / "m.log.parquet").exists()  # no model that is not one


def test_an_interrupted_training_leaves_its_last_epoch_beside_the_checkpoint_path_not_at_it(tmp_path, samples):
    """Only a finished training writes MODEL.pt: a stage never takes a stopped one for a model."""
    seen = []

    def interrupt(step, loss):
        seen.append(step)
        if step == 6:  # in epoch 1 (4 steps an epoch)
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_finetune(scratch(tmp_path, samples, epochs=3), progress=interrupt)
    assert not (tmp_path / "m.pt").exists() and not (tmp_path / "m.log.parquet").exists()
    assert load_checkpoint(tmp_path / "m.partial.pt")[3]["provenance"]["epoch"] == 0
    from rogctl.core.report.artifacts import Artifacts

    assert Artifacts(tmp_path).train_logs() == {}  # the stopped run's log is no model's log for the report
    result = run_finetune(scratch(tmp_path, samples, epochs=3))  # a rerun starts over and finishes
    assert result.checkpoint == tmp_path / "m.pt" and load_checkpoint(result.checkpoint)[3]["provenance"]["epoch"] == 2
    assert not (tmp_path / "m.partial.pt").exists() and not (tmp_path / "m.log.partial.parquet").exists()


def test_the_checkpoint_is_promoted_last_so_a_finished_model_always_has_its_log(tmp_path, samples, monkeypatch):
    """Stopped between the final log and the checkpoint's promotion, the training leaves the log and the
    partial checkpoint, never a MODEL.pt without its log (which the report reads for the training cost)."""
    import os

    real_replace = os.replace

    def stop_at_the_checkpoint(src, dst):
        if str(dst).endswith("m.pt"):
            raise KeyboardInterrupt
        return real_replace(src, dst)

    monkeypatch.setattr(train_module.os, "replace", stop_at_the_checkpoint)
    with pytest.raises(KeyboardInterrupt):
        run_finetune(scratch(tmp_path, samples, epochs=2))
    assert not (tmp_path / "m.pt").exists() and (tmp_path / "m.partial.pt").exists()
    assert read_table(tmp_path / "m.log.parquet", "train_log").num_rows > 0


def test_config_needs_exactly_one_of_init_and_from_scratch(tmp_path, samples):
    with pytest.raises(ValueError, match="exactly one"):
        FinetuneConfig(data=[samples], out=tmp_path / "m.pt")


def test_post_training_learns_from_every_route_and_pre_training_holds_one_out(tmp_path, samples, capsys):
    from rogctl.cli import main

    init = save_checkpoint(tmp_path / "init.pt", build_model(TINY, FeaturizerConfig(), seed=0), FeaturizerConfig(), TINY, {})
    # 96 samples on 6 routes, batches of 16, one epoch: 6 steps on all routes, 5 with one held out
    common = ["--epochs", "1", "--batch-size", "16", "--lr", "1e-4", "--profile", "quick"]

    def steps(*mode: str) -> tuple[int, float]:
        out = tmp_path / f"run{len(list(tmp_path.glob('run*.pt')))}.pt"
        try:
            main(["finetune", str(samples), *mode, "--out", str(out), *common])
        except SystemExit as exc:
            assert exc.code in (0, None), capsys.readouterr().err
        log = pq.read_table(log_path_for(out)).to_pydict()
        return len(log["step"]), log["val_loss"][-1]

    post_steps, post_val = steps("--init", str(init))
    assert post_steps == 6 and math.isnan(post_val)  # the paper post-trains on all of its data
    scratch_steps, scratch_val = steps("--from-scratch")
    assert scratch_steps == 5 and math.isfinite(scratch_val)
    held, held_val = steps("--init", str(init), "--val-fraction", "0.2")
    assert held == 5 and math.isfinite(held_val)


def test_mix_says_when_the_pretraining_pool_cannot_fill_the_ratio(tmp_path, samples, capsys):
    import json

    from rogctl.cli import main

    small = write_samples(tmp_path / "small_pretrain.parquet", samples_columns(n=10, seed=3))
    out = tmp_path / "mixed.parquet"
    try:
        main(["mix", str(samples), "--pretrain", str(small), "--ratio", "3:1", "--out", str(out)])
    except SystemExit as exc:
        assert exc.code in (0, None)
    printed = " ".join(capsys.readouterr().out.split())
    assert "holds only 10 pre-training samples, 32 wanted: the mix is 96:10, not 3:1" in printed
    mix_record = json.loads(pq.read_schema(out).metadata[b"rogctl.provenance"])["mix"]
    assert mix_record["pretrain_wanted"] == 32 and mix_record["pretrain_used"] == 10


def test_the_cli_says_where_an_interrupted_training_left_its_last_epoch(tmp_path, samples, monkeypatch, capsys):
    from rogctl.cli import main

    def interrupted(cfg, progress=None, on_start=None):
        raise KeyboardInterrupt

    monkeypatch.setattr(train_module, "run_finetune", interrupted)
    with pytest.raises(SystemExit) as exit_:
        main(["finetune", str(samples), "--from-scratch", "--out", str(tmp_path / "m.pt"), "--profile", "quick"])
    assert exit_.value.code == 130
    err = capsys.readouterr().err
    assert "interrupted before training ended" in err and "m.pt was not written" in err and "m.partial.pt" in err

    def finished_then_interrupted(cfg, progress=None, on_start=None):  # Ctrl-C after the checkpoint appeared
        cfg.out.write_bytes(b"a finished checkpoint")
        raise KeyboardInterrupt

    monkeypatch.setattr(train_module, "run_finetune", finished_then_interrupted)
    with pytest.raises(SystemExit):
        main(["finetune", str(samples), "--from-scratch", "--out", str(tmp_path / "n.pt"), "--profile", "quick"])
    assert "interrupted after training ended: " in capsys.readouterr().err
