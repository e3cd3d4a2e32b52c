"""Speed of Alg. 2's candidate evaluation: one batch versus a Python loop over candidates (not a test).

Scene: a 4-lane road, the ego at 15 m/s in lane 2, a crashed car across its lane 18 m ahead (braking
cannot avoid it) and 30 vehicles within 50 m. RoG runs with the junction target speeds {0.5 v, 0.25 v, 0}
so that Alg. 2 has its full 3 × 15 candidates + nominal braking = 46 plans × 50 frames × 30 actors.

Reports the batched and looped evaluation times (same inputs, the same results to the bit asserted), their ratio
(target ≥ 20×) and the median time of one full RoG replanning step — ``RogExpert.expand``: Local-Shift,
lane validity, the batched rollout checked against the actors as it goes, and the choice (target ≤ 5 ms).
The loop makes the same call (``rollout_to_collision``) once per candidate: each candidate stops at its
first collision either way, so the ratio is what batching alone buys. Its make-up: ``call_ms``, what
any call costs whatever its work (one candidate, one frame), which the loop pays once per candidate
and the batch once, and each side's work besides (``batched_work_ms``, ``loop_work_ms``);
``batched_work_for_target_ms`` is what the batch's work would have to shrink to for 20× against
this loop (which shrinks too when the per-frame code gets faster: it runs the same frames).

Two scenes, so that the ratio is not that of one layout: in ``blocked`` (the headline numbers) cars
stand every 10 m from 45 m behind to 45 m ahead in lanes 0, 1 and 3, so every candidate collides,
between frames 7 and 23, and Alg. 2 falls back to nominal braking; ``solvable`` (the ``*_solvable``
numbers) keeps lane 1 clear from 15 m behind to 45 m ahead, so Alg. 2 finds its 2.8 m shift at 0.5 v
and its 7 collision-free candidates run all 50 frames — more compiled work per candidate, which the
loop's per-call overhead hides less: the ratio is lower there.

    python benchmarks/rollout.py
"""

from __future__ import annotations

import json
import time

import numpy as np

from rogctl.core.allocator import tune_malloc
from rogctl.core.expert import RogConfig, RogExpert
from rogctl.core.expert.rog import Candidates, evaluate_candidates, evaluate_candidates_loop
from rogctl.core.sim import networks
from rogctl.core.sim.route import RouteLeg
from rogctl.core.sim.scenarios import SceneBuilder, Variant
from rogctl.core.sim.world import SceneMeta

START = 100.0  # route start [m]
TARGET_RATIO = 20.0  # batched over looped (issue)
N_ACTORS = 30


#: Background cars (lane, position relative to the ego [m]) — 29 of them, plus the crashed car: 30 actors.
SLOTS = {
    "blocked": ([(lane, s) for lane in (0, 1, 3) for s in np.arange(-45.0, 46.0, 10.0)])[:N_ACTORS - 1],
    "solvable": [(lane, s) for lane in (0, 3) for s in np.arange(-45.0, 46.0, 10.0)]
    + [(1, s) for s in (-45.0, -35.0, -25.0, 45.0)] + [(2, -40.0), (2, -25.0), (2, 45.0), (1, -15.0), (2, 35.0)],
}


def benchmark_world(scene: str = "blocked"):
    net, junction = networks.straight_road(4, 600.0, 4.0, 15.0)
    b = SceneBuilder(net, junction, 0, Variant())
    b.static(("a", "b", 2), START + 18.0, 1.0, 4.6, 2.0, label="crashed_car", heading_offset=np.radians(45))
    rng = np.random.default_rng(0)
    assert len(SLOTS[scene]) == N_ACTORS - 1, scene
    for lane, s in SLOTS[scene]:
        b.vehicle(("a", "b", lane), START + s + rng.uniform(-1.0, 1.0), float(rng.uniform(12.0, 16.0)), lane_change=False)
    return b.build([RouteLeg(("a", "b", 2), START, START + 200.0)], 15.0, SceneMeta("bench", "base", 0, "-"))


def median_ms(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def measure(scene: str) -> dict:
    """Batched and looped evaluation, one replanning step and one ``act`` on ``scene`` (:data:`SLOTS`)."""
    world = benchmark_world(scene)
    expert = RogExpert(fov_alignment=False, rog_config=RogConfig(speed_factors=(0.5, 0.25, 0.0)))
    expert.reset(world)
    plan = expert.plan(world)
    assert plan.emergency_stop, "the benchmark scene must request an emergency stop"
    cands, _, _ = expert.candidates(world, plan)
    actors = expert.predicted_actors(plan)
    args = (plan.ego, cands, expert.config.plan_horizon, expert.state, expert.controller, actors, (world.ego.LENGTH, world.ego.WIDTH))

    batch, loop = evaluate_candidates(*args), evaluate_candidates_loop(*args)
    for name in ("poses", "speeds", "controls"):  # to the bit: the batch computes each candidate's own numbers
        np.testing.assert_array_equal(getattr(batch[0], name), getattr(loop[0], name))
    for a, b in zip(batch[1:], loop[1:]):
        np.testing.assert_array_equal(a, b)

    # What any call costs, whatever its work: nominal braking alone, one frame (argument checks, the
    # path table and actor reach, the kernel's dispatch and allocations, the result's assembly).
    one = Candidates(cands.paths[:1], cands.path_index[:1], cands.v_targets[:1], cands.offsets_m[:1], cands.sides[:1])
    args_one = (plan.ego, one, 1, *args[3:])

    # Interleaved rounds, so a burst of load on the (shared, 2-core) machine hits both sides alike.
    batched, looped, replanned, fixed = [], [], [], []
    for _ in range(5):
        batched.append(median_ms(lambda: evaluate_candidates(*args), 20))
        looped.append(median_ms(lambda: evaluate_candidates_loop(*args), 2))
        replanned.append(median_ms(lambda: expert.expand(world, plan), 20))
        fixed.append(median_ms(lambda: evaluate_candidates(*args_one), 20))
    batched_ms, loop_ms, replan_ms, call_ms = (float(np.median(x)) for x in (batched, looped, replanned, fixed))
    act_ms = median_ms(lambda: (setattr(expert, "_held", None), expert.act(world)), 20)
    replan = expert.expand(world, plan)
    return {
        "candidates": len(cands),
        "frames": expert.config.plan_horizon,
        "actors": len(actors),
        "collision_free_candidates": int((batch[2] < 0).sum()),
        "batched_ms": round(batched_ms, 3),
        "loop_ms": round(loop_ms, 3),
        "ratio": round(loop_ms / batched_ms, 1),
        # The ratio's make-up: the loop pays ``call_ms`` once per candidate, the batch once; the rest is
        # each side's work (frames, checks, path tables). ``batched_work_for_target_ms``: what the
        # batch's work would have to shrink to for the 20× target against this loop.
        "call_ms": round(call_ms, 3),
        "batched_work_ms": round(batched_ms - call_ms, 3),
        "loop_work_ms": round(loop_ms - len(cands) * call_ms, 3),
        "batched_work_for_target_ms": round(loop_ms / TARGET_RATIO - call_ms, 3),
        "replan_step_ms": round(replan_ms, 3),
        "replan_step_min_ms": round(min(replanned), 3),
        "rog_act_ms": round(act_ms, 3),
        "replan_success": replan.success,
        "offset_m": replan.offset_m,
        "replan_speed_mps": replan.v_target,
    }


def main() -> dict:
    tune_malloc()  # as every rogctl process runs (rogctl/core/allocator.py)
    result = measure("blocked")
    result.update({f"{key}_solvable": value for key, value in measure("solvable").items() if key not in ("candidates", "frames", "actors")})
    result["targets"] = {"ratio": f">= {TARGET_RATIO:g}", "replan_step_ms": "<= 5"}
    return result


if __name__ == "__main__":
    print(json.dumps(main()))
