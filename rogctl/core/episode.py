"""The closed-loop DAgger driver (DESIGN §8): the student proposes, the expert runs in shadow, triggers
decide who is in control, and takeover windows become training samples.

Per frame: 1. the expert plans (always: labels and triggers); 2. the student plans (always: in shadow
while the expert drives); 3. the frame is buffered (observation, both plans, context); 4. triggers fire on the
student's frames — solvability-aware and restart before the step, infractions after it; 5. the
chosen controls step the world. A fired trigger opens a post-takeover window with the expert in
control (40 frames; 80 for restart) and, for infractions, keeps the 40 student frames before it,
labelled with the expert's counterfactual plans. Afterwards the student drives again and the route
goes on. A frame belongs to at most one window (first claim wins), so nothing is duplicated.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from rogctl.core.collect import claimed_row, sample_row
from rogctl.core.driver import Driver, DriverOutput
from rogctl.core.policy.featurizer import FeaturizerConfig, featurize
from rogctl.core.sim.fov import in_fov
from rogctl.core.sim.world import World
from rogctl.core.triggers import InfractionTrigger, RestartTrigger, SolvabilityTrigger, TriggerConfig

TRIGGER_MODES = ("infraction", "solvability")


@dataclass
class BufferedFrame:
    """What a frame leaves behind until we know whether a window claims it."""

    frame: int
    row: dict  # its sample_row, built at the frame; a window that claims it sets the phase/event fields
    visible_ids: frozenset
    annotation: dict


@dataclass
class TakeoverEvent:
    """One takeover: the trigger, its outcome, the frame, the responsible actor and its visibility."""

    event_id: int
    trigger: str
    outcome: str
    frame: int
    actor_id: int
    actor_visible: bool
    pre_frames: int = 0
    post_frames: int = 0

    def to_row(self, route_id: str, run_id: str) -> dict:
        return {"run_id": run_id, "route_id": route_id, **{k: getattr(self, k) for k in ("event_id", "trigger", "outcome", "frame", "actor_id", "actor_visible", "pre_frames", "post_frames")}}


@dataclass
class EpisodeResult:
    samples: list[dict] = field(default_factory=list)
    events: list[TakeoverEvent] = field(default_factory=list)
    annotations: list[dict] = field(default_factory=list)
    frames: int = 0
    student_frames: int = 0


def run_episode(
    world: World,
    student: Driver,
    expert: Driver,
    mode: str,
    run_id: str,
    config: TriggerConfig = TriggerConfig(),
    featurizer: FeaturizerConfig = FeaturizerConfig(),
    max_frames: int = 2400,
    *,
    infraction_types: tuple[str, ...] | None = None,
    restart_trigger: bool = True,
    frame_hook: Callable[[World, DriverOutput], dict] | None = None,
) -> EpisodeResult:
    """Drive ``world`` with takeovers (``mode`` 'infraction' or 'solvability'; restart is on unless
    ``restart_trigger`` is False). ``infraction_types`` narrows the infraction trigger (the diagnose
    study uses collisions only). ``frame_hook(world, expert_out)`` runs on every frame before the step;
    its dict is kept per sample in ``result.annotations`` (aligned with ``result.samples``)."""
    from rogctl.core.ttc import nuplan_ttc

    assert mode in TRIGGER_MODES, mode
    student.reset(world)
    expert.reset(world)
    infraction = InfractionTrigger(config, infraction_types) if infraction_types else InfractionTrigger(config)
    solvability, restart = SolvabilityTrigger(config), RestartTrigger(config)
    buffer: deque[BufferedFrame] = deque(maxlen=config.pre_window)  # student frames not yet claimed
    result = EpisodeResult()
    takeover_left, active = 0, None  # frames of expert control still to go, and their event
    size = (world.ego.LENGTH, world.ego.WIDTH)

    def open_window(trigger: str, outcome: str, actor_id: int, pre: bool, post: int, visible: frozenset) -> None:
        """``visible``: the actor ids in the student's FoV at its last frame before the takeover."""
        nonlocal takeover_left, active
        ev = TakeoverEvent(len(result.events), trigger, outcome, world.frame, actor_id, actor_id >= 0 and actor_id in visible)
        if pre:
            # The pre-takeover frames: the last student frames, labelled with the expert's counterfactual plans.
            for b in buffer:
                result.samples.append(claimed_row(b.row, phase="pre", trigger=trigger, event_type=outcome, event_id=ev.event_id, frames_to_event=ev.frame - b.frame, actor_id=actor_id, actor_visible=actor_id in b.visible_ids))
                result.annotations.append(b.annotation)
                ev.pre_frames += 1
        buffer.clear()
        result.events.append(ev)
        takeover_left, active = post, ev

    while not world.done and world.frame < max_frames:
        # 1.–2. plans: the student also proposes while the expert drives (shadow), so the discrepancy
        # filter can compare the two on every sample
        expert_out: DriverOutput = expert.act(world)
        student_in_control = takeover_left == 0
        student_out = student.act(world)
        obs = student_out.info["obs"] if "obs" in student_out.info else featurize(world, featurizer)
        ttc = nuplan_ttc(world.ego_state, size, world.actors(), world.in_junction)
        actors = world.actors()
        visible_ids = frozenset(actors.ids[in_fov(world.ego_state[:3], actors.boxes, featurizer.fov)].tolist()) if len(actors) else frozenset()
        info = expert_out.info
        annotation = frame_hook(world, expert_out) if frame_hook is not None else {}
        # 3.–4. triggers before the step (student frames only)
        if student_in_control:
            outcome = None
            if mode == "solvability":
                outcome = solvability.update(bool(info.get("emergency_stop", False)), float(info.get("rttc", np.inf)), info.get("replan_success"))
                if outcome is not None:
                    open_window("solvability", outcome, int(info.get("actor_id", -1)), pre=False, post=config.post_window, visible=visible_ids)
            if outcome is None and restart_trigger and restart.update(world.ego_state[3], expert_out.target_speed):
                open_window("restart", RestartTrigger.RESTART, -1, pre=False, post=config.restart_post_window, visible=visible_ids)
            student_in_control = takeover_left == 0
        else:
            solvability.update(False, np.inf, None)  # keep the 2-of-4 window aligned with time
        # The frame's row is built now, as it reads the world's state (which the step changes); a
        # window claiming it later sets its phase and event fields.
        row = sample_row(world, run_id, obs, expert_out, phase="", controller="student" if student_in_control else "expert", ttc=ttc, student=student_out)
        # 5. step with whoever is in control
        if student_in_control:
            buffer.append(BufferedFrame(world.frame, row, visible_ids, annotation))
            controls = student_out.controls
            result.student_frames += 1
        else:
            result.samples.append(claimed_row(row, phase="post", trigger=active.trigger, event_type=active.outcome, event_id=active.event_id, frames_to_event=active.frame - world.frame))
            result.annotations.append(annotation)
            active.post_frames += 1
            takeover_left -= 1
            controls = expert_out.controls
        events = world.step(controls)
        if student_in_control and mode == "infraction":
            # outside_lanes events are logged when the excursion ends; the trigger fires when it starts.
            started = [(e.type, e.actor_id) for e in events if e.type != "outside_lanes"]
            if world.outside_started:
                started.append(("outside_lanes", -1))
            fired = infraction.update([t for t, _ in started])
            if fired is not None:
                actor = next(int(a) for t, a in started if t == fired)
                # this frame was the student's last: its FoV is that of the newest pre-takeover sample
                open_window("infraction", fired, actor, pre=True, post=config.post_window, visible=visible_ids)
    world.finalize()
    result.frames = world.frame
    return result
