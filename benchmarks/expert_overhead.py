"""Expert overhead in closed loop: frames/s of the RoG expert driving versus the bare World step rate.

For a few quick `id` routes, the RoG expert drives once while we time its ``act`` and the world's
``step`` separately in the same run (same frames, same scene). Target (issue 3): the expert's cost per
frame at most the world's own step cost (overhead ratio ≤ 1×).

    python benchmarks/expert_overhead.py
"""

from __future__ import annotations

import json
import time

from rogctl.core.allocator import tune_malloc
from rogctl.core.driver import make_driver
from rogctl.core.sim.benchmarks import benchmark_routes, build_route_world
from rogctl.profiles import load_profile

ROUTES_PER_TYPE = 1


def main() -> dict:
    tune_malloc()  # as every rogctl process runs (rogctl/core/allocator.py)
    profile = load_profile("quick")
    seen, specs = set(), []
    for spec in benchmark_routes("id", profile):
        if spec.scenario not in seen:
            seen.add(spec.scenario)
            specs.append(spec)
    act_s = step_s = 0.0
    frames = 0
    per_type = {}
    for spec in specs:
        world = build_route_world(spec)
        driver = make_driver("rog")
        driver.reset(world)
        a0, s0, f0 = act_s, step_s, frames
        while not world.done and world.frame < 3000:
            t0 = time.perf_counter()
            out = driver.act(world)
            t1 = time.perf_counter()
            world.step(out.controls)
            t2 = time.perf_counter()
            act_s += t1 - t0
            step_s += t2 - t1
            frames += 1
        n = frames - f0
        per_type[spec.scenario] = {"frames": n, "expert_ms": round(1e3 * (act_s - a0) / n, 2), "world_ms": round(1e3 * (step_s - s0) / n, 2)}
    return {
        "routes": len(specs),
        "frames": frames,
        "world_step_ms": round(1e3 * step_s / frames, 2),
        "rog_act_ms": round(1e3 * act_s / frames, 2),
        "closed_loop_fps": round(frames / (act_s + step_s), 1),
        "bare_world_fps": round(frames / step_s, 1),
        "expert_overhead_ratio": round(act_s / step_s, 2),
        "target_overhead_ratio": 1.0,
        "per_type": per_type,
    }


if __name__ == "__main__":
    print(json.dumps(main(), indent=2))
