"""The paper's PDM-Lite diagnostic (Sec. 3.4, App. D.1): is expert supervision at pre-takeover states
preventive?

The student drives the train routes; PDM-Lite runs in shadow and takes over on a *collision*
(40 post-takeover frames). For every frame, PDM-Lite's plan of that frame (nominal path, target
speed), rolled out with the controller-in-the-loop model (Alg. 1) over the plan horizon — the expert's
own rollout, which continues its controller's PID windows as executing the plan would —, is checked
against the actors' non-reactive forecasts with PDM-Lite's box inflation on both sides (App. D.7: the
rollout model's inflation accounts for the uncertainty of the actor forecasts and of the ego's
execution). The table counts, per window W (the last W student frames before each collision) and for
the post-takeover frames, how many of those plans still collide.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from rogctl.core.dataset import ShardStore, build_provenance
from rogctl.core.parallel import TaskFailure
from rogctl.core.sim.benchmarks import RouteSpec, build_route_world, dagger_routes
from rogctl.core.sim.world import WorldConfig
from rogctl.core.stage import StageBackend, assemble_stage, run_route_stage
from rogctl.core.triggers import TriggerConfig

if TYPE_CHECKING:
    import polars as pl

COLLISIONS = ("collision_vehicle", "collision_static", "collision_pedestrian")


def plan_collision(world, expert_out) -> dict:
    """Check this frame's PDM-Lite plan, as the expert rolled it out (``info["plan_rollout"]``, the
    plan horizon), against the actor forecasts; PDM-Lite's inflation on the ego and the actors."""
    from rogctl.core.geometry import boxes_overlap
    from rogctl.core.rollout import actor_rollout, first_collision

    rollout = expert_out.info["plan_rollout"]
    horizon = rollout.horizon
    ego = world.ego_state
    actors = world.actors()
    if len(actors):
        # An actor the ego already touches is a collision that happened, not one the plan could
        # prevent: our world lets the ego pass through (no contact physics), so leave it out.
        actors = actors.select(~boxes_overlap(world.ego_box[None], actors.boxes))
    actors = actor_rollout(actors, horizon, ego[:2], ego_speed=float(ego[3]), near_lane_change=bool(expert_out.info["near_lane_change"]))
    collides, frame, _ = first_collision(rollout, actors, world.ego.LENGTH, world.ego.WIDTH, inflate_ego=True)
    return {"collides": bool(collides[0]), "collision_frame": int(frame[0]), "ego_speed": float(ego[3])}


@dataclass(frozen=True)
class DiagnoseTask:
    model: str
    windows: tuple[int, ...]
    post_window: int
    max_frames: int
    world: WorldConfig

    def __call__(self, spec: RouteSpec) -> dict[str, list[dict]]:
        from rogctl.core.expert.pdm_lite import PDMLiteExpert
        from rogctl.core.episode import run_episode
        from rogctl.core.policy.student import StudentDriver

        student = StudentDriver(self.model)
        world = build_route_world(spec, self.world)
        config = TriggerConfig(pre_window=max(self.windows), post_window=self.post_window)
        result = run_episode(world, student, PDMLiteExpert(), "infraction", "diagnose", config, student.featurizer_config, self.max_frames,
                             infraction_types=COLLISIONS, restart_trigger=False, frame_hook=plan_collision)
        rows = [
            {"route_id": spec.route_id, "event_id": s["event_id"], "frame": s["frame"], "split": s["phase"], "frames_to_event": s["frames_to_event"], **a}
            for s, a in zip(result.samples, result.annotations)
        ]
        return {"diagnose": rows}


@dataclass(frozen=True)
class DiagnoseConfig(StageBackend):
    out: Path
    profile: dict
    model: Path
    windows: tuple[int, ...] = (20, 40)
    post_window: int = 40
    benchmark: str = "train"
    max_frames: int = 2400
    world: WorldConfig = WorldConfig()
    command: tuple[str, ...] = ()


@dataclass
class DiagnoseResult:
    out: Path
    table: pl.DataFrame | None
    failures: list[TaskFailure]


def diagnose_table(df: pl.DataFrame, windows: tuple[int, ...]) -> pl.DataFrame:
    """Split / Window / Samples / Collision / Rate [%] (the paper's pre/post collision statistics).
    A pre-takeover frame belongs to window W when it is at most W frames before its collision."""
    # polars is imported here, in the parent, not with the module: the pool's forkserver imports this
    # module for its workers (core/warmup.py), which would pay ~0.2 s for a library they never use.
    import polars as pl

    rows = []
    pre = df.filter(pl.col("split") == "pre")
    for w in sorted(windows):
        sel = pre.filter(pl.col("frames_to_event") <= w)
        rows.append(("pre-takeover", w, sel.height, int(sel["collides"].sum())))
    post = df.filter(pl.col("split") == "post")
    post_w = int((-post["frames_to_event"]).max() + 1) if post.height else 0
    rows.append(("post-takeover", post_w, post.height, int(post["collides"].sum())))
    return pl.DataFrame(rows, schema=["split", "window", "samples", "collision"], orient="row").with_columns(
        (100.0 * pl.col("collision") / pl.col("samples")).fill_nan(None).alias("rate_pct")
    )


def run_diagnose(cfg: DiagnoseConfig, on_route: Callable[[str, int], None] | None = None) -> DiagnoseResult:
    specs = dagger_routes(cfg.benchmark, cfg.profile)
    store = ShardStore(cfg.out)
    task = DiagnoseTask(str(cfg.model), tuple(cfg.windows), cfg.post_window, cfg.max_frames, cfg.world)
    failures, _ = run_route_stage(
        specs, task, store, {"diagnose": "diagnose"}, cfg,
        on_route=(lambda route_id, tables: on_route(route_id, len(tables["diagnose"]))) if on_route else None, world_config=cfg.world, inputs=[cfg.model],
    )
    if failures:
        return DiagnoseResult(cfg.out, None, failures)
    provenance = build_provenance(list(cfg.command), inputs=[Path(cfg.model)], profile=cfg.profile["name"], extra={"windows": list(cfg.windows), "post_window": cfg.post_window})
    assemble_stage(store, specs, [("diagnose", "diagnose", cfg.out)], provenance)
    import polars as pl

    return DiagnoseResult(cfg.out, diagnose_table(pl.read_parquet(cfg.out), cfg.windows), [])
