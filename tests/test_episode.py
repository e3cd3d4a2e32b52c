"""The DAgger episode loop (core/episode.py): what a takeover window keeps from each frame."""

from pathlib import Path

import numpy as np
import pytest

from rogctl.core.driver import DriverOutput, make_driver
from rogctl.core.episode import run_episode
from rogctl.core.sim.benchmarks import benchmark_routes, build_route_world
from rogctl.core.sim.world import WorldConfig
from rogctl.profiles import load_profile

TINY = Path(__file__).parent / "data" / "tiny.toml"


class FullThrottle:
    """A student that floors it straight ahead: it runs into whatever brakes in front of it."""

    name = "full_throttle"

    def reset(self, world) -> None:
        pass

    def act(self, world) -> DriverOutput:
        return DriverOutput(np.array([1.0, 0.0, 0.0]), np.zeros((10, 2)), np.zeros((10, 2)), 30.0)


@pytest.fixture(scope="module")
def infraction_episode():
    spec = next(s for s in benchmark_routes("train", load_profile(str(TINY))) if s.scenario == "hard_brake")
    world = build_route_world(spec, WorldConfig(ego_noise=0.0))
    # the hook runs at every frame before the step: what the world looked like at that frame
    hook = lambda w, out: {"frame": w.frame, "ego": w.ego_state.copy(), "ego_speed": float(w.ego_state[3]), "expert": out}  # noqa: E731
    return run_episode(world, FullThrottle(), make_driver("pdm_lite"), "infraction", "test", max_frames=300, frame_hook=hook)


def test_every_sample_records_the_ego_speed_of_its_own_frame(infraction_episode):
    # Pre-takeover rows are built when the window opens, frames after they were buffered: they must
    # still carry their own frame's speed, not the speed at the takeover.
    result = infraction_episode
    pre = [(s, a) for s, a in zip(result.samples, result.annotations) if s["phase"] == "pre"]
    assert result.events and len(pre) >= 10, "the full-throttle student should cause a takeover with pre-takeover frames"
    for sample, seen in zip(result.samples, result.annotations):
        assert sample["frame"] == seen["frame"]
        assert sample["ego_speed"] == seen["ego_speed"], (sample["phase"], sample["frame"])
    assert len({s["ego_speed"] for s, _ in pre}) > 1  # the student accelerates through its window


def test_every_sample_records_both_drivers_plans_and_controls_and_the_ego_pose(infraction_episode):
    """DESIGN §8: a frame's record has the student's and the expert's plan, controls and target speed,
    and the ego state — of its own frame, the pre-takeover rows included."""
    result = infraction_episode
    student = FullThrottle().act(None)
    for sample, seen in zip(result.samples, result.annotations):
        expert = seen["expert"]
        np.testing.assert_array_equal(sample["geo"], np.float32(expert.geo).ravel())
        assert (sample["expert_throttle"], sample["expert_brake"], sample["expert_steer"]) == tuple(np.float64(expert.controls))
        np.testing.assert_array_equal(sample["student_geo"], np.float32(student.geo).ravel())
        np.testing.assert_array_equal(sample["student_temp"], np.float32(student.temp).ravel())
        assert (sample["student_throttle"], sample["student_brake"], sample["student_target_speed"]) == (1.0, 0.0, 30.0)
        assert (sample["ego_x"], sample["ego_y"], sample["ego_yaw"], sample["ego_speed"]) == tuple(seen["ego"])
    assert {s["phase"] for s in result.samples} == {"pre", "post"}


def test_a_solvability_takeover_records_whether_the_student_saw_its_actor():
    from rogctl.core.sim.fov import in_fov

    spec = next(s for s in benchmark_routes("train", load_profile(str(TINY))) if s.scenario == "crossing_object")
    world = build_route_world(spec, WorldConfig(ego_noise=0.0))

    def hook(w, out):  # the ids in the student's FoV at this frame
        actors = w.actors()
        return {"frame": w.frame, "visible": set(actors.ids[in_fov(w.ego_state[:3], actors.boxes)].tolist())}

    result = run_episode(world, FullThrottle(), make_driver("rog"), "solvability", "test", max_frames=200, frame_hook=hook)
    events = [e for e in result.events if e.trigger == "solvability"]
    assert events, "the full-throttle student should need a solvability takeover for the crossing object"
    seen = {a["frame"]: a["visible"] for a in result.annotations}
    for event in events:
        assert event.actor_id >= 0
        assert event.actor_visible == (event.actor_id in seen[event.frame])
    assert any(e.actor_visible for e in events)  # the crossing object is ahead, in view


class ReportsOnCue:
    """PDM-Lite driving, its per-frame report replaced by ``reports[frame]`` = (emergency stop, R-TTC,
    replan success) where given (no emergency elsewhere): the solvability trigger's inputs on cue."""

    name = "pdm_lite"

    def __init__(self, reports: dict[int, tuple[bool, float, bool]]):
        self.expert, self.reports = make_driver("pdm_lite"), reports

    def reset(self, world) -> None:
        self.expert.reset(world)

    def act(self, world) -> DriverOutput:
        out = self.expert.act(world)
        stop, rttc, success = self.reports.get(world.frame, (False, np.inf, None))
        out.info.update(emergency_stop=stop, rttc=rttc, replan_success=success, actor_id=7)
        return out


def test_the_solvability_window_counts_expert_frames_so_an_old_success_does_not_repeat_after_a_takeover():
    """Repeated Replan Success needs 2 of the last 4 frames. A success at frame 10 (R-TTC 1.2 s: not yet
    imminent) and an imminent one at 11 (takeover, 40 expert frames) are 41 frames old when the
    student drives again at 51: a success there is 1 of 4, no takeover; one more at 52 is 2 of 4."""
    spec = next(s for s in benchmark_routes("train", load_profile(str(TINY))) if s.scenario == "cut_in")
    repeated = (True, 1.2, True)
    expert = ReportsOnCue({10: repeated, 11: (True, 0.5, True), 51: repeated, 52: repeated})
    world = build_route_world(spec, WorldConfig(ego_noise=0.0))
    result = run_episode(world, make_driver("pdm_lite"), expert, "solvability", "test", max_frames=120, restart_trigger=False)
    assert [(e.outcome, e.frame) for e in result.events] == [("replan_success", 11), ("repeated_replan_success", 52)]
    assert [e.post_frames for e in result.events] == [40, 40]
