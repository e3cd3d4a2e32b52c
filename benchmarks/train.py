"""Student speed: training throughput (samples/s) and closed-loop inference latency per frame, on CPU.

Targets (DESIGN §8, §11): inference ≤ 2 ms per frame (featurize + model + controls, batch 1); the
quick profile's pre-training (~20–40k samples) ≤ 3 minutes on 2 cores — divide the sample count ×
epochs by ``train_samples_per_s`` to check it.

Observations come from real frames of the scenario catalogue (so actor counts and padding are
realistic), driven by a route follower; labels are the route ahead (values do not affect speed).
Run: ``python benchmarks/train.py`` (prints JSON; ``main()`` returns the dict).
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from rogctl.core.allocator import tune_malloc
from rogctl.core.control import DrivingController
from rogctl.core.dataset import build_provenance, write_table
from rogctl.core.geometry import to_local
from rogctl.core.policy.checkpoint import save_checkpoint
from rogctl.core.policy.featurizer import FeaturizerConfig, featurize, featurizer_metadata, route_points_ahead
from rogctl.core.policy.model import ModelConfig, build_model, parameter_count
from rogctl.core.policy.student import StudentDriver
from rogctl.core.sim.scenarios import build_scenario
from rogctl.core.train import FinetuneConfig, run_finetune

SCENARIOS = ("highway_dense", "signalized_junction", "roundabout", "merge_slow_traffic")
TRAIN_THREADS = 2  # the "2 cores" of the quick-profile target
N_TRAIN_SAMPLES = 30_000


def route_follower_frames(frames_per_scenario: int = 300, config: FeaturizerConfig = FeaturizerConfig()):
    """Observations and route-ahead labels ``(obs (N, obs_dim), geo (N, 20))`` from driving the route."""
    controller = DrivingController()
    obs, geo = [], []
    for k, name in enumerate(SCENARIOS):
        world = build_scenario(name, k)
        state = controller.initial_state(1)
        for _ in range(frames_per_scenario):
            ego = world.ego_state
            obs.append(featurize(world, config))
            geo.append(to_local(route_points_ahead(world, config), ego[:3]).ravel())
            path = world.route.window(world.progress_s - 2.0, world.progress_s + 30.0)
            target = 0.8 * world.route.speed_limit[world.route.index_at(world.progress_s)]
            controls, state = controller.controls(ego[None], path[None], np.array([target]), state)
            world.step(controls[0])
            if world.done:
                break
    return np.array(obs, np.float32), np.array(geo, np.float32)


def write_bench_samples(path: Path, obs: np.ndarray, geo: np.ndarray, n: int, config: FeaturizerConfig) -> Path:
    reps = np.arange(n) % len(obs)
    f32 = lambda v: np.full(n, v, np.float32)  # noqa: E731
    columns = {
        "run_id": ["bench"] * n, "route_id": [f"r{i % 50}" for i in range(n)], "scenario": ["bench"] * n, "variant": ["base"] * n,
        "seed": np.zeros(n, np.int64), "frame": np.arange(n, dtype=np.int32), "phase": ["pretrain"] * n, "trigger": [""] * n,
        "event_type": [""] * n, "event_id": np.full(n, -1), "frames_to_event": np.full(n, -1, np.int32), "controller": ["expert"] * n,
        "obs": list(obs[reps]), "geo": list(geo[reps]), "temp": list(0.5 * geo[reps]),
        "expert_target_speed": f32(10.0), "expert_throttle": f32(0.5), "expert_brake": f32(0.0), "expert_steer": f32(0.0),
        "student_geo": [None] * n, "student_temp": [None] * n, "student_target_speed": f32(np.nan), "student_throttle": f32(np.nan),
        "student_brake": f32(np.nan), "student_steer": f32(np.nan), "ego_x": np.zeros(n), "ego_y": np.zeros(n), "ego_yaw": f32(0.0),
        "ego_speed": f32(10.0), "rttc": f32(np.inf), "ttc": f32(np.inf), "actor_id": np.full(n, -1), "actor_visible": np.zeros(n, bool),
        "source": ["pretrain"] * n,
    }
    return write_table(path, columns, "samples", build_provenance(["benchmarks/train.py"], extra=featurizer_metadata(config)))


def train_throughput(samples: Path, out: Path, batch_size: int, max_steps: int | None, model_config: ModelConfig) -> dict:
    timings = {}

    def start(total):
        timings["start"], timings["total"] = time.perf_counter(), total

    cfg = FinetuneConfig(data=[samples], out=out, from_scratch=True, epochs=1, batch_size=batch_size, lr=1e-4,
                         model=model_config, max_steps=max_steps)
    t0 = time.perf_counter()
    result = run_finetune(cfg, on_start=start)
    t1 = time.perf_counter()
    trained = result.steps * batch_size if max_steps is not None else result.n_train
    return {
        "batch_size": batch_size,
        "steps": result.steps,
        "samples_per_s": trained / (t1 - timings["start"]),
        "load_s": timings["start"] - t0,
    }


def inference_latency(checkpoint: Path, frames: int = 200) -> dict:
    """Median per-frame time of StudentDriver.act (featurize + model + controls), world stepping excluded."""
    driver = StudentDriver(checkpoint)
    times, model_times = [], []
    world = build_scenario("highway_dense", 11)
    driver.reset(world)
    for _ in range(20):  # warm-up
        driver.act(world)
    while len(times) < frames:
        t0 = time.perf_counter()
        out = driver.act(world)
        times.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        driver.plan(out.info["obs"])
        model_times.append(time.perf_counter() - t0)
        world.step(out.controls)
        if world.done:
            world = build_scenario("highway_dense", 12 + len(times))
            driver.reset(world)
    return {"act_ms_median": 1e3 * float(np.median(times)), "act_ms_p90": 1e3 * float(np.percentile(times, 90)),
            "model_ms_median": 1e3 * float(np.median(model_times))}


def main() -> dict:
    tune_malloc()  # as every rogctl process runs (rogctl/core/allocator.py)
    torch.set_num_threads(TRAIN_THREADS)
    featurizer, model_config = FeaturizerConfig(), ModelConfig()
    obs, geo = route_follower_frames(config=featurizer)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        samples = write_bench_samples(tmp / "samples.parquet", obs, geo, N_TRAIN_SAMPLES, featurizer)
        train24 = train_throughput(samples, tmp / "b24.pt", 24, None, model_config)
        train128 = train_throughput(samples, tmp / "b128.pt", 128, 100, model_config)
        checkpoint = save_checkpoint(tmp / "student.pt", build_model(model_config, featurizer, seed=0), featurizer, model_config, {})
        latency = inference_latency(checkpoint)
    result = {
        "bench": "train",
        "torch_threads_train": TRAIN_THREADS,
        "model_parameters": parameter_count(build_model(model_config, featurizer, seed=0)),
        "model_config": model_config.to_dict(),
        "real_frames": int(len(obs)),
        "mean_visible_actors": float(obs[:, 11 : 16 * 12 : 12].sum(1).mean()),
        "train_samples_per_s_batch24": train24["samples_per_s"],
        "train_samples_per_s_batch128": train128["samples_per_s"],
        "train_load_s_30k": train24["load_s"],
        "inference_ms_per_frame_median": latency["act_ms_median"],
        "inference_ms_per_frame_p90": latency["act_ms_p90"],
        "model_forward_ms_median": latency["model_ms_median"],
        "targets": {"inference_ms_per_frame": 2.0, "quick_pretrain_s_on_2_cores": 180.0},
    }
    print(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
    sys.exit(0)
