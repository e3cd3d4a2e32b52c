"""Training-data collection: the pre-training run (expert in control, DESIGN §8 ``--driver expert``).

Every k-th frame of the PDM-Lite expert driving the ``train`` routes becomes a ``phase = pretrain``
sample labelled with the expert's plan. :func:`sample_row` is the one place a ``samples`` row is
made; the DAgger episodes (``core/episode.py``) use it too.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rogctl.core.dataset import ShardStore, build_provenance
from rogctl.core.driver import DriverOutput, make_driver
from rogctl.core.parallel import TaskFailure
from rogctl.core.policy.featurizer import FeaturizerConfig, featurize, featurizer_metadata
from rogctl.core.sim.benchmarks import RouteSpec, benchmark_routes, build_route_world, dagger_routes
from rogctl.core.sim.world import World, WorldConfig
from rogctl.core.stage import StageBackend, assemble_stage, run_route_stage
from rogctl.core.triggers import TriggerConfig

NAN = float("nan")


def sample_row(
    world: World,
    run_id: str,
    obs: np.ndarray,
    expert: DriverOutput,
    *,
    phase: str,
    controller: str,
    ttc: float,
    trigger: str = "",
    event_type: str = "",
    event_id: int = -1,
    frames_to_event: int = 0,
    student: DriverOutput | None = None,
    source: str | None = None,
) -> dict:
    """One ``samples`` row for the current frame of ``world``: observation, expert label, context.

    Built at that frame, since it reads the world's state then (a frame a takeover window claims
    later gets its window's fields from :func:`claimed_row`)."""
    info = expert.info
    ego = world.ego_state

    def plan(out: DriverOutput | None, name: str) -> list[float] | None:
        return None if out is None else np.asarray(getattr(out, name), np.float32).reshape(-1).tolist()

    return {
        "run_id": run_id,
        "route_id": world.meta.route_id,
        "scenario": world.meta.scenario,
        "variant": world.meta.variant,
        "seed": world.meta.seed,
        "frame": world.frame,
        "phase": phase,
        "trigger": trigger,
        "event_type": event_type,
        "event_id": event_id,
        "frames_to_event": frames_to_event,
        "controller": controller,
        "obs": np.asarray(obs, np.float32).tolist(),
        "geo": plan(expert, "geo"),
        "temp": plan(expert, "temp"),
        "expert_target_speed": float(expert.target_speed),
        "expert_throttle": float(expert.controls[0]),
        "expert_brake": float(expert.controls[1]),
        "expert_steer": float(expert.controls[2]),
        "student_geo": plan(student, "geo"),
        "student_temp": plan(student, "temp"),
        "student_target_speed": NAN if student is None else float(student.target_speed),
        "student_throttle": NAN if student is None else float(student.controls[0]),
        "student_brake": NAN if student is None else float(student.controls[1]),
        "student_steer": NAN if student is None else float(student.controls[2]),
        "ego_x": float(ego[0]),
        "ego_y": float(ego[1]),
        "ego_yaw": float(ego[2]),
        "ego_speed": float(ego[3]),
        "rttc": float(info.get("rttc", np.inf)),
        "ttc": float(ttc),
        "actor_id": int(info.get("actor_id", -1)),
        "actor_visible": bool(info.get("actor_visible", False)),
        "source": source or ("pretrain" if phase == "pretrain" else "post"),
    }


def claimed_row(row: dict, *, phase: str, trigger: str, event_type: str, event_id: int, frames_to_event: int, **overrides) -> dict:
    """A :func:`sample_row` of an earlier frame, claimed by a takeover window: its phase and event fields
    set, and ``overrides`` of other row fields (an infraction's ``actor_id``/``actor_visible`` for
    pre-takeover frames)."""
    unknown = set(overrides) - set(row)
    assert not unknown, f"not sample fields: {sorted(unknown)}"
    return {**row, "phase": phase, "trigger": trigger, "event_type": event_type, "event_id": event_id, "frames_to_event": frames_to_event, **overrides}


@dataclass(frozen=True)
class PretrainTask:
    """Drive one route with the expert in control and keep every ``every``-th frame."""

    expert: str
    every: int
    max_frames: int
    world: WorldConfig
    featurizer: FeaturizerConfig
    run_id: str
    expert_options: dict = field(default_factory=dict)  # the RoG expert's ablation switches

    def __call__(self, spec: RouteSpec) -> dict[str, list[dict]]:
        from rogctl.core.ttc import nuplan_ttc

        driver = make_driver(self.expert, **self.expert_options)
        world = build_route_world(spec, self.world)
        driver.reset(world)
        size = (world.ego.LENGTH, world.ego.WIDTH)
        rows = []
        while not world.done and world.frame < self.max_frames:
            out = driver.act(world)
            if world.frame % self.every == 0:
                ttc = nuplan_ttc(world.ego_state, size, world.actors(), world.in_junction)
                rows.append(sample_row(world, self.run_id, featurize(world, self.featurizer), out, phase="pretrain", controller="expert", ttc=ttc))
            world.step(out.controls)
        return {"samples": rows}


@dataclass(frozen=True)
class CollectConfig(StageBackend):
    out: Path
    profile: dict
    expert: str = "pdm_lite"
    expert_options: dict = field(default_factory=dict)
    benchmark: str = "train"
    every: int = 1
    max_frames: int = 2400
    world: WorldConfig = WorldConfig()
    featurizer: FeaturizerConfig = FeaturizerConfig()
    command: tuple[str, ...] = ()
    seed: int = 0


@dataclass
class CollectResult:
    out: Path
    samples: int
    failures: list[TaskFailure]
    per_scenario: dict[str, int]


def _result(out: Path) -> CollectResult:
    """Samples per scenario type of a finished collection, read from the written artifact."""
    import polars as pl

    counts = pl.read_parquet(out, columns=["scenario"]).group_by("scenario").len().sort("scenario")
    per = dict(zip(counts["scenario"].to_list(), counts["len"].to_list()))
    return CollectResult(out, sum(per.values()), [], per)


def run_collect_expert(cfg: CollectConfig, on_route: Callable[[str, int], None] | None = None) -> CollectResult:
    """The pre-training collection over the benchmark's routes, resumable per route."""
    specs = benchmark_routes(cfg.benchmark, cfg.profile)
    store = ShardStore(cfg.out)
    task = PretrainTask(cfg.expert, cfg.every, cfg.max_frames, cfg.world, cfg.featurizer, f"pretrain-{cfg.profile['name']}", dict(cfg.expert_options))
    failures, _ = run_route_stage(
        specs, task, store, {"samples": "samples"}, cfg,
        on_route=(lambda route_id, tables: on_route(route_id, len(tables["samples"]))) if on_route else None, world_config=cfg.world,
    )
    if failures:
        return CollectResult(cfg.out, 0, failures, {})
    provenance = build_provenance(list(cfg.command), seeds={"seed": cfg.seed}, profile=cfg.profile["name"], extra={"expert": cfg.expert, "expert_options": cfg.expert_options, "every": cfg.every, **featurizer_metadata(cfg.featurizer)})
    assemble_stage(store, specs, [("samples", "samples", cfg.out)], provenance)
    return _result(cfg.out)


@dataclass(frozen=True)
class DaggerTask:
    """One route of a DAgger collection run: the student drives, the expert takes over on triggers."""

    model: str
    mode: str  # 'infraction' | 'solvability'
    expert: str
    expert_options: dict
    max_frames: int
    world: WorldConfig
    trigger_config: object
    run_id: str

    def __call__(self, spec: RouteSpec) -> dict[str, list[dict]]:
        from rogctl.core.episode import run_episode
        from rogctl.core.policy.student import StudentDriver

        student = StudentDriver(self.model)
        # the RoG-Expert plans with what the student sees: its featurizer's field of view
        fov = {"fov": student.featurizer_config.fov} if self.expert == "rog" else {}
        expert = make_driver(self.expert, **self.expert_options, **fov)
        world = build_route_world(spec, self.world)
        result = run_episode(world, student, expert, self.mode, self.run_id, self.trigger_config, student.featurizer_config, self.max_frames)
        events = [e.to_row(spec.route_id, self.run_id) for e in result.events]
        return {"samples": result.samples, "takeovers": events, "frames": result.frames, "student_frames": result.student_frames}


def run_collect_dagger(cfg: "DaggerConfig", on_route: Callable[[str, int], None] | None = None) -> CollectResult:
    """A DAgger collection run over the benchmark's routes, resumable per route. The takeover events
    go to the sibling file ``FILE.takeovers.parquet``."""
    from rogctl.core.dataset import sibling_path
    from rogctl.core.policy.checkpoint import read_header

    specs = dagger_routes(cfg.benchmark, cfg.profile)
    store = ShardStore(cfg.out)
    run_id = f"{cfg.mode}-{cfg.expert}-{cfg.profile['name']}"
    task = DaggerTask(str(cfg.model), cfg.mode, cfg.expert, dict(cfg.expert_options), cfg.max_frames, cfg.world, cfg.triggers, run_id)
    failures, _ = run_route_stage(
        specs, task, store, {"samples": "samples", "takeovers": "takeovers"}, cfg,
        on_route=(lambda route_id, tables: on_route(route_id, len(tables["samples"]))) if on_route else None, world_config=cfg.world, inputs=[cfg.model],
    )
    if failures:
        return CollectResult(cfg.out, 0, failures, {})
    header, _ = read_header(cfg.model)
    featurizer = FeaturizerConfig.from_dict(header["featurizer"])
    provenance = build_provenance(list(cfg.command), inputs=[Path(cfg.model)], seeds={"seed": cfg.seed}, profile=cfg.profile["name"], extra={"mode": cfg.mode, "expert": cfg.expert, "expert_options": cfg.expert_options, "triggers": vars(cfg.triggers), **featurizer_metadata(featurizer)})
    assemble_stage(store, specs, [("takeovers", "takeovers", sibling_path(cfg.out, "takeovers")), ("samples", "samples", cfg.out)], provenance)
    return _result(cfg.out)


@dataclass(frozen=True)
class DaggerConfig(StageBackend):
    out: Path
    profile: dict
    model: Path
    mode: str
    expert: str = "rog"
    expert_options: dict = field(default_factory=dict)
    benchmark: str = "train"
    max_frames: int = 2400
    world: WorldConfig = WorldConfig()
    triggers: TriggerConfig = TriggerConfig()
    command: tuple[str, ...] = ()
    seed: int = 0
