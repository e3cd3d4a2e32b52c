"""Bad input to every command: one line on stderr, exit code 2, no traceback, nothing written.

Inputs are built once per module: a valid ``samples`` file and checkpoint, and their broken relatives
(missing, not Parquet, another schema or version, no rogctl metadata, empty, NaN features, another
featurizer, a checkpoint carrying pickled objects or tampered bytes). Each case runs one command in an
empty working directory, with ``{out}`` inside it, and checks that the directory stays empty.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import torch

from rogctl.cli import main
from rogctl.core.dataset import EVAL_ROUTES, SCHEMA_KEY, build_provenance, write_table
from rogctl.core.policy.checkpoint import save_checkpoint
from rogctl.core.policy.featurizer import FeaturizerConfig, featurizer_metadata, obs_dim
from rogctl.core.policy.model import ModelConfig, build_model

TINY = str(Path(__file__).parent / "data" / "tiny.toml")
SMALL_MODEL = ModelConfig(d_model=16, n_layers=1, n_heads=2, ff_dim=32)
OTHER_FEATURIZER = FeaturizerConfig(max_actors=8)


def samples_columns(n: int, config: FeaturizerConfig = FeaturizerConfig(), nan_obs: bool = False) -> dict:
    """``n`` valid ``samples`` rows over 4 routes (NaN in one feature of every other row with ``nan_obs``)."""
    rng = np.random.default_rng(0)
    obs = rng.normal(0.0, 0.5, (n, obs_dim(config))).astype(np.float32)
    if nan_obs:
        obs[::2, 3] = np.nan
    labels = rng.normal(0.0, 5.0, (n, 20)).astype(np.float32)
    speed = rng.uniform(0.0, 15.0, n).astype(np.float32)
    return {
        "run_id": ["run"] * n, "route_id": [f"r{i % 4}" for i in range(n)], "scenario": ["cut_in"] * n,
        "variant": ["base"] * n, "seed": np.arange(n) % 4, "frame": np.arange(n, dtype=np.int32),
        "phase": ["post"] * n, "trigger": ["solvability"] * n, "event_type": ["replan_success"] * n,
        "event_id": np.arange(n) // 8, "frames_to_event": np.zeros(n, np.int32), "controller": ["expert"] * n,
        "obs": list(obs), "geo": list(labels), "temp": list(labels),
        "expert_target_speed": speed, "expert_steer": np.zeros(n, np.float32),
        "student_target_speed": speed + 2.0, "student_steer": np.zeros(n, np.float32),
        "ego_speed": speed, "rttc": np.full(n, np.inf, np.float32), "ttc": np.full(n, np.inf, np.float32),
        "actor_id": np.full(n, -1), "actor_visible": np.zeros(n, bool), "source": ["post"] * n,
        "expert_throttle": np.zeros(n, np.float32), "expert_brake": np.zeros(n, np.float32),
        "student_geo": list(labels), "student_temp": list(labels), "student_throttle": np.zeros(n, np.float32),
        "student_brake": np.zeros(n, np.float32), "ego_x": np.arange(n, dtype=np.float64), "ego_y": np.zeros(n), "ego_yaw": np.zeros(n, np.float32),
    }


def write_samples(path: Path, n: int = 32, config: FeaturizerConfig = FeaturizerConfig(), nan_obs: bool = False) -> Path:
    return write_table(path, samples_columns(n, config, nan_obs), "samples", build_provenance(["test"], extra=featurizer_metadata(config)))


class Payload:
    """Would run ``os.mkdir(marker)`` if a checkpoint holding it were unpickled without weights_only."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return os.mkdir, (str(self.marker),)


def make_inputs(d: Path) -> Path:
    """Write the valid and broken inputs of the bad-input cases into ``d``."""
    write_samples(d / "samples.parquet")
    write_samples(d / "empty.parquet", n=0)
    write_samples(d / "nan.parquet", nan_obs=True)
    full = pq.read_table(d / "samples.parquet")
    pq.write_table(full.drop_columns(["route_id"]).replace_schema_metadata(full.schema.metadata), d / "no_route_id.parquet")
    pretrain = samples_columns(32)
    pretrain["phase"], pretrain["trigger"], pretrain["event_type"] = ["pretrain"] * 32, [""] * 32, [""] * 32
    write_table(d / "pretrain_samples.parquet", pretrain, "samples", build_provenance(["test"], extra=featurizer_metadata(FeaturizerConfig())))
    nan_speed = samples_columns(32)
    nan_speed["ego_speed"][5] = np.nan
    write_table(d / "nan_speed.parquet", nan_speed, "samples", build_provenance(["test"], extra=featurizer_metadata(FeaturizerConfig())))
    write_samples(d / "other_featurizer.parquet", config=OTHER_FEATURIZER)
    (d / "garbage.parquet").write_bytes(np.random.default_rng(1).bytes(2048))
    pq.write_table(pa.table({"x": [1, 2, 3]}), d / "plain.parquet")  # Parquet, but no rogctl metadata
    write_table(d / "eval.parquet", EVAL_ROUTES.empty(), "eval_routes", build_provenance(["test"]))
    table = pq.read_table(d / "samples.parquet")  # the same rows, tagged as a version this rogctl lacks
    pq.write_table(table.replace_schema_metadata({**table.schema.metadata, SCHEMA_KEY: b"samples/99"}), d / "samples_v99.parquet")

    model = build_model(SMALL_MODEL, FeaturizerConfig(), seed=0)
    save_checkpoint(d / "model.pt", model, FeaturizerConfig(), SMALL_MODEL, {"command": ["test"]})
    payload = torch.load(d / "model.pt", weights_only=True)
    header = json.loads(payload["header"])
    header["featurizer"]["version"] = 99  # a featurizer layout this rogctl does not have
    torch.save({"header": json.dumps(header), "state_dict": payload["state_dict"]}, d / "other_featurizer.pt")
    header = json.loads(payload["header"])
    header["featurizer"]["max_actors"] = 8  # edited config, stale signature
    torch.save({"header": json.dumps(header), "state_dict": payload["state_dict"]}, d / "edited.pt")
    torch.save({"header": Payload(d / "pwned"), "state_dict": payload["state_dict"]}, d / "pickle.pt")
    raw = bytearray((d / "model.pt").read_bytes())
    raw[100:140] = bytes(b ^ 0xFF for b in raw[100:140])  # flipped bytes in the pickled header
    (d / "tampered.pt").write_bytes(bytes(raw))
    (d / "truncated.pt").write_bytes(bytes(raw[: len(raw) // 2]))
    (d / "garbage.pt").write_bytes(np.random.default_rng(2).bytes(4096))
    (d / "text.pt").write_text("hello\n")  # torch's legacy reader: KeyError
    (d / "three_bytes.pt").write_bytes(b"abc")  # … IndexError
    (d / "bad.toml").write_text("name = [unclosed\n")
    (d / "incomplete.toml").write_text('name = "incomplete"\n')
    (d / "folder.pt").mkdir()
    tiny = Path(TINY).read_text()
    (d / "wordy.toml").write_text(tiny.replace("routes_per_type = 1", 'routes_per_type = "two"', 1))
    (d / "every0.toml").write_text(tiny.replace("pretrain_every = 2", "pretrain_every = 0"))
    (d / "noisy.toml").write_text(tiny.replace("ego_noise = 0.0", 'ego_noise = "x"'))
    (d / "typo_types.toml").write_text(tiny.replace('"cut_in", "crossing_object"]', '"cut-in"]'))
    (d / "nan_noise.toml").write_text(tiny.replace("ego_noise = 0.0", "ego_noise = nan"))
    (d / "nested_types.toml").write_text(tiny.replace('types = ["cut_in", "crossing_object"]', 'types = [["cut_in"]]'))
    (d / "existing.parquet").write_bytes(b"")
    (d / "existing.pt").write_bytes(b"")
    return d


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> Path:
    return make_inputs(tmp_path_factory.mktemp("inputs"))


def run_cli(args: list[str], capsys) -> tuple[int, str, str]:
    try:
        main(args)
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    captured = capsys.readouterr()
    return code, captured.out, captured.err


EVAL = ["evaluate", "--profile", TINY, "--out", "{out}/e.parquet"]
COLLECT = ["collect", "--profile", TINY, "--out", "{out}/c.parquet"]
DAGGER = [*COLLECT, "--trigger", "solvability", "--model"]
DIAGNOSE = ["diagnose", "--profile", TINY, "--out", "{out}/d.parquet", "--model"]
FINETUNE = ["finetune", "--out", "{out}/m.pt", "--profile", TINY]
FILTER = ["filter", "--out", "{out}/f.parquet"]
MIX = ["mix", "--out", "{out}/x.parquet"]

CASES = {
    # evaluate
    "evaluate/missing-checkpoint": ([*EVAL, "--driver", "{in}/absent.pt"], "no such checkpoint file"),
    "evaluate/not-a-checkpoint": ([*EVAL, "--driver", "{in}/garbage.pt"], "not a torch checkpoint"),
    "evaluate/text-as-checkpoint": ([*EVAL, "--driver", "{in}/text.pt"], "not a torch checkpoint"),
    "diagnose/three-bytes-as-checkpoint": ([*DIAGNOSE, "{in}/three_bytes.pt"], "not a torch checkpoint"),
    "finetune/text-as-init": ([*FINETUNE, "{in}/samples.parquet", "--init", "{in}/text.pt"], "not a torch checkpoint"),
    "evaluate/pickled-checkpoint": ([*EVAL, "--driver", "{in}/pickle.pt"], "refused: the file holds pickled objects"),
    "evaluate/tampered-checkpoint": ([*EVAL, "--driver", "{in}/tampered.pt"], "corrupted"),
    "evaluate/truncated-checkpoint": ([*EVAL, "--driver", "{in}/truncated.pt"], "corrupted"),
    "evaluate/other-featurizer": ([*EVAL, "--driver", "{in}/other_featurizer.pt"], "featurizer version 99 is not supported"),
    "evaluate/edited-header": ([*EVAL, "--driver", "{in}/edited.pt"], "does not match its config"),
    "evaluate/unknown-driver": ([*EVAL, "--driver", "nope"], "unknown driver 'nope'"),
    "evaluate/unknown-benchmark": ([*EVAL, "--driver", "pdm_lite", "--benchmark", "nope"], "unknown benchmark 'nope'"),
    "evaluate/missing-profile": ([*EVAL[:1], "--driver", "pdm_lite", "--profile", "{in}/absent.toml", "--out", "{out}/e.parquet"], "unknown profile"),
    "evaluate/broken-profile": ([*EVAL[:1], "--driver", "pdm_lite", "--profile", "{in}/bad.toml", "--out", "{out}/e.parquet"], "not a valid TOML profile"),
    "evaluate/incomplete-profile": ([*EVAL[:1], "--driver", "pdm_lite", "--profile", "{in}/incomplete.toml", "--out", "{out}/e.parquet"], "lacks"),
    "evaluate/profile-word-for-count": ([*EVAL[:1], "--driver", "pdm_lite", "--profile", "{in}/wordy.toml", "--out", "{out}/e.parquet"],
                                        "benchmarks.train.routes_per_type = 'two': expected an integer at least 1"),
    "evaluate/profile-noise-not-a-number": ([*EVAL[:1], "--driver", "pdm_lite", "--profile", "{in}/noisy.toml", "--out", "{out}/e.parquet"],
                                            "world.ego_noise = 'x': expected a number at least 0"),
    "evaluate/profile-unknown-type": ([*EVAL[:1], "--driver", "pdm_lite", "--profile", "{in}/typo_types.toml", "--out", "{out}/e.parquet"],
                                      "benchmarks.id.types = ['cut-in']: expected a list of scenario types"),
    "collect/profile-every-0": (["collect", "--profile", "{in}/every0.toml", "--out", "{out}/c.parquet", "--driver", "expert"],
                                "collect.pretrain_every = 0: expected an integer at least 1"),
    "evaluate/ray-address-unreachable": ([*EVAL, "--driver", "pdm_lite", "--backend", "ray", "--address", "127.0.0.1:1"], "cannot reach the Ray cluster at 127.0.0.1:1"),
    "evaluate/out-not-parquet": ([*EVAL[:3], "--driver", "pdm_lite", "--out", "{out}/e.csv"], "e.csv: expected a .parquet file"),
    "collect/expert-with-pre-window": (["collect", "--profile", TINY, "--driver", "expert", "--pre-window", "10", "--out", "{out}/c.parquet"],
                                       "--pre-window applies to a DAgger run (--trigger) only"),
    "collect/solvability-with-pre-window": ([*DAGGER, "{in}/model.pt", "--pre-window", "10"], "--pre-window applies to --trigger infraction only"),
    "evaluate/profile-nan": ([*EVAL[:1], "--driver", "pdm_lite", "--profile", "{in}/nan_noise.toml", "--out", "{out}/e.parquet"], "world.ego_noise = nan: expected a number at least 0"),
    "scenarios/profile-nested-types": (["scenarios", "--profile", "{in}/nested_types.toml"], "expected a list of scenario types"),
    "collect/dagger-with-every": ([*DAGGER, "{in}/model.pt", "--every", "2"], "--every applies to --driver expert only"),
    "collect/out-not-parquet": (["collect", "--profile", TINY, "--driver", "expert", "--out", "{out}/c.txt"], "expected a .parquet file"),
    "mix/out-not-parquet": (["mix", "{in}/samples.parquet", "--pretrain", "{in}/samples.parquet", "--out", "{out}/m.json"], "expected a .parquet file"),
    "filter/out-below-a-file": (["filter", "{in}/samples.parquet", "--out", "{in}/samples.parquet/f.parquet"], "is a file, not a folder"),
    "evaluate/out-below-a-file": (["evaluate", "--profile", TINY, "--driver", "pdm_lite", "--out", "{in}/samples.parquet/sub/e.parquet"], "is a file, not a folder"),
    "mix/out-in-proc": (["mix", "{in}/samples.parquet", "--pretrain", "{in}/samples.parquet", "--out", "/proc/x.parquet"], "/proc/x.parquet: cannot write in /proc"),
    "finetune/out-is-a-folder": (["finetune", "{in}/samples.parquet", "--from-scratch", "--profile", TINY, "--out", "{in}/folder.pt"], "is a folder"),
    "scenarios/profile-word-for-count": (["scenarios", "--profile", "{in}/wordy.toml"], "expected an integer"),
    "evaluate/workers-0": ([*EVAL, "--driver", "pdm_lite", "--workers", "0"], "--workers"),
    "evaluate/max-frames-negative": ([*EVAL, "--driver", "pdm_lite", "--max-frames", "-5"], "--max-frames"),
    "evaluate/unknown-backend": ([*EVAL, "--driver", "pdm_lite", "--backend", "dask"], "unknown backend 'dask'"),
    "evaluate/address-without-ray": ([*EVAL, "--driver", "pdm_lite", "--address", "127.0.0.1:6379"], "--address applies to --backend ray only"),
    "evaluate/ablation-on-wrong-driver": ([*EVAL, "--driver", "pdm_lite", "--no-expansion"], "--driver rog only"),
    "evaluate/existing-output": ([*EVAL[:-1], "{in}/existing.parquet", "--driver", "pdm_lite"], "--force"),
    # collect
    "collect/no-mode": (COLLECT, "give exactly one of"),
    "collect/unknown-driver": ([*COLLECT, "--driver", "student"], "collect only knows --driver expert"),
    "collect/unknown-trigger": ([*COLLECT, "--trigger", "nope", "--model", "{in}/model.pt"], "unknown --trigger 'nope'"),
    "collect/unknown-expert": ([*COLLECT, "--driver", "expert", "--expert", "nope"], "unknown --expert 'nope'"),
    "collect/unknown-benchmark": ([*COLLECT, "--driver", "expert", "--benchmark", "nope"], "unknown benchmark 'nope'"),
    "collect/missing-profile": ([*COLLECT[:1], "--driver", "expert", "--profile", "nope", "--out", "{out}/c.parquet"], "unknown profile 'nope'"),
    "collect/missing-checkpoint": ([*DAGGER, "{in}/absent.pt"], "no such checkpoint file"),
    "collect/not-a-checkpoint": ([*DAGGER, "{in}/garbage.pt"], "not a torch checkpoint"),
    "collect/pickled-checkpoint": ([*DAGGER, "{in}/pickle.pt"], "refused: the file holds pickled objects"),
    "collect/tampered-checkpoint": ([*DAGGER, "{in}/tampered.pt"], "corrupted"),
    "collect/other-featurizer": ([*DAGGER, "{in}/other_featurizer.pt"], "featurizer version 99 is not supported"),
    "collect/parquet-as-checkpoint": ([*DAGGER, "{in}/samples.parquet"], "not a torch checkpoint"),
    "collect/negative-window": ([*DAGGER, "{in}/model.pt", "--pre-window", "-1"], "--pre-window"),
    "collect/post-window-0": ([*DAGGER, "{in}/model.pt", "--post-window", "0"], "--post-window"),
    "collect/solvability-without-replanning-expert": ([*DAGGER, "{in}/model.pt", "--expert", "pdm_lite"], "--trigger solvability needs --expert rog"),
    "collect/every-0": ([*COLLECT, "--driver", "expert", "--every", "0"], "--every"),
    "collect/workers-0": ([*COLLECT, "--driver", "expert", "--workers", "0"], "--workers"),
    "collect/unknown-backend": ([*COLLECT, "--driver", "expert", "--backend", "spark"], "unknown backend 'spark'"),
    # diagnose
    "diagnose/missing-checkpoint": ([*DIAGNOSE, "{in}/absent.pt"], "no such checkpoint file"),
    "diagnose/not-a-checkpoint": ([*DIAGNOSE, "{in}/garbage.pt"], "not a torch checkpoint"),
    "diagnose/pickled-checkpoint": ([*DIAGNOSE, "{in}/pickle.pt"], "refused: the file holds pickled objects"),
    "diagnose/tampered-checkpoint": ([*DIAGNOSE, "{in}/tampered.pt"], "corrupted"),
    "diagnose/other-featurizer": ([*DIAGNOSE, "{in}/other_featurizer.pt"], "featurizer version 99 is not supported"),
    "diagnose/negative-window": ([*DIAGNOSE, "{in}/model.pt", "--window", "-20"], "--window -20"),
    "diagnose/window-0": ([*DIAGNOSE, "{in}/model.pt", "--window", "0"], "--window 0"),
    "diagnose/window-too-long": ([*DIAGNOSE, "{in}/model.pt", "--window", "401"], "--window 401"),
    "diagnose/post-window-0": ([*DIAGNOSE, "{in}/model.pt", "--post-window", "0"], "--post-window"),
    "diagnose/unknown-benchmark": ([*DIAGNOSE, "{in}/model.pt", "--benchmark", "nope"], "unknown benchmark 'nope'"),
    "diagnose/workers-0": ([*DIAGNOSE, "{in}/model.pt", "--workers", "0"], "--workers"),
    "diagnose/unknown-backend": ([*DIAGNOSE, "{in}/model.pt", "--backend", "nope"], "unknown backend 'nope'"),
    # finetune
    "finetune/missing-file": ([*FINETUNE, "{in}/absent.parquet", "--from-scratch"], "no such file"),
    "finetune/not-parquet": ([*FINETUNE, "{in}/garbage.parquet", "--from-scratch"], "not a Parquet file"),
    "finetune/no-rogctl-metadata": ([*FINETUNE, "{in}/plain.parquet", "--from-scratch"], "no 'rogctl.schema' metadata"),
    "finetune/other-schema": ([*FINETUNE, "{in}/eval.parquet", "--from-scratch"], "expected 'samples'"),
    "finetune/other-version": ([*FINETUNE, "{in}/samples_v99.parquet", "--from-scratch"], "version 99 is not supported; expected version(s) 2 (another rogctl version wrote it"),
    "finetune/empty": ([*FINETUNE, "{in}/empty.parquet", "--from-scratch"], "no samples to train on"),
    "finetune/column-missing": ([*FINETUNE, "{in}/no_route_id.parquet", "--from-scratch"], "column(s) 'route_id' of schema samples/2 missing"),
    "filter/column-missing": ([*FILTER, "{in}/no_route_id.parquet"], "route_id"),
    "finetune/nan-features": ([*FINETUNE, "{in}/nan.parquet", "--from-scratch"], "NaN/inf features"),
    "finetune/mixed-featurizers": ([*FINETUNE, "{in}/samples.parquet", "{in}/other_featurizer.parquet", "--from-scratch"], "cannot train on both"),
    "finetune/init-other-featurizer": ([*FINETUNE, "{in}/other_featurizer.parquet", "--init", "{in}/model.pt"], "checkpoint was trained on featurizer"),
    "finetune/init-pickled": ([*FINETUNE, "{in}/samples.parquet", "--init", "{in}/pickle.pt"], "refused: the file holds pickled objects"),
    "finetune/init-tampered": ([*FINETUNE, "{in}/samples.parquet", "--init", "{in}/tampered.pt"], "corrupted"),
    "finetune/init-missing": ([*FINETUNE, "{in}/samples.parquet", "--init", "{in}/absent.pt"], "no such file"),
    "finetune/both-modes": ([*FINETUNE, "{in}/samples.parquet", "--init", "{in}/model.pt", "--from-scratch"], "exactly one of"),
    "finetune/epochs-0": ([*FINETUNE, "{in}/samples.parquet", "--from-scratch", "--epochs", "0"], "--epochs"),
    "finetune/lr-0": ([*FINETUNE, "{in}/samples.parquet", "--from-scratch", "--lr", "0"], "--lr"),
    "finetune/batch-negative": ([*FINETUNE, "{in}/samples.parquet", "--from-scratch", "--batch-size", "-4"], "--batch-size"),
    "finetune/out-not-pt": (["finetune", "{in}/samples.parquet", "--from-scratch", "--out", "{out}/m.ckpt"], "expected a .pt"),
    # filter
    "filter/missing-file": ([*FILTER, "{in}/absent.parquet"], "no such file"),
    "filter/not-parquet": ([*FILTER, "{in}/garbage.parquet"], "not a Parquet file"),
    "filter/other-schema": ([*FILTER, "{in}/eval.parquet"], "expected 'samples'"),
    "filter/other-version": ([*FILTER, "{in}/samples_v99.parquet"], "version 99 is not supported"),
    "filter/no-rogctl-metadata": ([*FILTER, "{in}/plain.parquet"], "no 'rogctl.schema' metadata"),
    "filter/empty": ([*FILTER, "{in}/empty.parquet"], "no samples to filter"),
    "filter/nan-features": ([*FILTER, "{in}/nan.parquet"], "NaN/inf features"),
    "filter/pretraining-samples": ([*FILTER, "{in}/pretrain_samples.parquet"], "holds 'pretrain' samples; filter takes DAgger samples"),
    "filter/nan-ego-speed": ([*FILTER, "{in}/nan_speed.parquet"], "1 of 32 samples have a NaN/inf ego_speed"),
    "filter/mixed-featurizers": ([*FILTER, "{in}/samples.parquet", "{in}/other_featurizer.parquet"], "inputs must match"),
    # mix
    "mix/missing-post": ([*MIX, "{in}/absent.parquet", "--post-only"], "no such file"),
    "mix/missing-pretrain": ([*MIX, "{in}/samples.parquet", "--pretrain", "{in}/absent.parquet"], "no such file"),
    "mix/not-parquet": ([*MIX, "{in}/garbage.parquet", "--post-only"], "not a Parquet file"),
    "mix/other-schema": ([*MIX, "{in}/samples.parquet", "--pretrain", "{in}/eval.parquet"], "expected 'samples'"),
    "mix/other-version": ([*MIX, "{in}/samples_v99.parquet", "--post-only"], "version 99 is not supported"),
    "mix/empty": ([*MIX, "{in}/empty.parquet", "--post-only"], "no samples left to mix"),
    "mix/nan-features": ([*MIX, "{in}/samples.parquet", "--pretrain", "{in}/nan.parquet"], "NaN/inf features"),
    "mix/other-featurizer": ([*MIX, "{in}/samples.parquet", "--pretrain", "{in}/other_featurizer.parquet"], "differs from"),
    "mix/ratio-0-to-1": ([*MIX, "{in}/samples.parquet", "--pretrain", "{in}/samples.parquet", "--ratio", "0:1"], "both parts must be positive"),
    "mix/ratio-1-to-0": ([*MIX, "{in}/samples.parquet", "--pretrain", "{in}/samples.parquet", "--ratio", "1:0"], "both parts must be positive"),
    "mix/ratio-negative": ([*MIX, "{in}/samples.parquet", "--pretrain", "{in}/samples.parquet", "--ratio", "-3:1"], "both parts must be positive"),
    "mix/ratio-malformed": ([*MIX, "{in}/samples.parquet", "--pretrain", "{in}/samples.parquet", "--ratio", "3/1"], "expected POST:PRETRAIN"),
    "mix/unknown-phase": ([*MIX, "{in}/samples.parquet", "--post-only", "--phase", "during"], "--phase during"),
    # render, scenarios
    "render/unknown-scenario": (["render", "--scenario", "nope", "--out", "{out}/s.png"], "valid: highway_dense"),
    "render/unknown-variant": (["render", "--scenario", "cut_in", "--variant", "nope", "--out", "{out}/s.png"], "valid: base"),
    "render/negative-frames": (["render", "--scenario", "cut_in", "--frames", "-3", "--out", "{out}/s.png"], "--frames"),
    "render/not-png": (["render", "--scenario", "cut_in", "--out", "{out}/s.jpg"], "expected a .png"),
    "report/missing-data-dir": (["report", "--data", "{in}/absent", "--out", "{out}/reports"], "no such directory"),
    "report/unknown-table": (["report", "--data", "{in}", "--table", "nope", "--out", "{out}/reports"], "nope"),
    "report/negative-seed": (["report", "--data", "{in}", "--seed", "-1", "--out", "{out}/reports"], "--seed"),
    "scenarios/unknown-benchmark": (["scenarios", "--benchmark", "nope"], "unknown benchmark 'nope'"),
    "scenarios/broken-profile": (["scenarios", "--profile", "{in}/bad.toml"], "not a valid TOML profile"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_gives_one_line_exit_2_and_no_output(case, inputs, tmp_path, capsys, monkeypatch):
    template, needle = CASES[case]
    monkeypatch.chdir(tmp_path)  # default outputs (data/eval/...) would land here
    args = [a.replace("{in}", str(inputs)).replace("{out}", str(tmp_path)) for a in template]
    code, out, err = run_cli(args, capsys)
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2, f"exit {code}: {err or out}"
    assert len(lines) == 1 and needle in lines[0], err
    assert "Traceback" not in out + err
    assert list(tmp_path.iterdir()) == [], "a refused command left files behind"


def test_pickled_checkpoint_is_never_executed(inputs, capsys):
    for command in (["evaluate", "--driver", str(inputs / "pickle.pt"), "--profile", TINY, "--out", str(inputs / "never.parquet")],
                    ["finetune", str(inputs / "samples.parquet"), "--init", str(inputs / "pickle.pt"), "--out", str(inputs / "never.pt")]):
        assert run_cli(command, capsys)[0] == 2
    assert not (inputs / "pwned").exists()  # the payload's os.mkdir never ran


def test_ray_backend_without_ray_names_the_extra(monkeypatch, tmp_path, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now raises ImportError
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(["evaluate", "--driver", "pdm_lite", "--profile", TINY, "--backend", "ray", "--out", "e.parquet"], capsys)
    assert code == 2 and "pip install rogctl[ray]" in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_an_output_below_a_folder_that_cannot_be_searched_is_one_user_error(tmp_path, monkeypatch):
    """Path.is_dir/exists raise PermissionError below a folder without search permission (Python
    3.11): the check of --out turns that into its one-line refusal, not a traceback."""
    import pathlib

    from rogctl.commands._common import UserError, refuse_overwrite

    def locked(self):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(pathlib.Path, "is_dir", locked)
    with pytest.raises(UserError, match="cannot write in .*Permission denied"):
        refuse_overwrite(tmp_path / "locked" / "inner" / "out.parquet", False, suffix=".parquet")
