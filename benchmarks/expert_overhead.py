"""Expert overhead in closed loop: frames/s of the RoG expert driving versus the bare World step rate.

For a few quick `id` routes, the RoG expert drives once while we time its ``act`` and the world's
``step`` separately in the same run (same frames, same scene). Target (issue 3): the expert's cost per
frame at most the world's own step cost (overhead ratio ≤ 1×). ``rollout_share`` is the part of
``act`` spent in rollouts (PDM-Lite's per-frame forecast, ``ego_rollout``, and RoG's candidates,
``rollout_to_collision``), timed where the experts call them.

Compilation is not timed: where numba compiled a kernel during the pass (the first run after a
checkout or an edit of a compiled module, when the kernels are not cached yet: ~11 s in the first
route), the pass runs again, and ``compiled_in_first_pass`` names what it compiled.

    python benchmarks/expert_overhead.py
"""

from __future__ import annotations

import json
import time
from contextlib import contextmanager

import rogctl.core.expert.pdm_lite as pdm_lite_module
import rogctl.core.expert.rog as rog_module
from rogctl.core import rollout
from rogctl.core.allocator import tune_malloc
from rogctl.core.compile_cache import compilations
from rogctl.core.driver import make_driver
from rogctl.core.sim.benchmarks import benchmark_routes, build_route_world
from rogctl.profiles import load_profile

ROUTES_PER_TYPE = 1


@contextmanager
def timed_rollouts():
    """Yields a one-element list that sums the seconds of every rollout the experts call: PDM-Lite's
    ``ego_rollout`` and RoG's ``rollout_to_collision`` (its candidates, checked as they are rolled out)."""
    spent = [0.0]
    patched = [(pdm_lite_module, "ego_rollout"), (rog_module, "rollout_to_collision")]

    def timing(original):
        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                spent[0] += time.perf_counter() - t0

        return timed

    for module, name in patched:
        setattr(module, name, timing(getattr(rollout, name)))
    try:
        yield spent
    finally:
        for module, name in patched:
            setattr(module, name, getattr(rollout, name))


def drive(specs) -> dict:
    """One timed pass: the RoG expert drives every route of ``specs``."""
    act_s = step_s = 0.0
    frames = 0
    per_type = {}
    with timed_rollouts() as rollout_s:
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
        "rog_act_rollout_ms": round(1e3 * rollout_s[0] / frames, 2),  # of which in rollouts
        "rollout_share": round(rollout_s[0] / act_s, 3),
        "closed_loop_fps": round(frames / (act_s + step_s), 1),
        "bare_world_fps": round(frames / step_s, 1),
        "expert_overhead_ratio": round(act_s / step_s, 2),
        "target_overhead_ratio": 1.0,
        "per_type": per_type,
    }


def main() -> dict:
    tune_malloc()  # as every rogctl process runs (rogctl/core/allocator.py)
    profile = load_profile("quick")
    seen, specs = set(), []
    for spec in benchmark_routes("id", profile):
        if spec.scenario not in seen:
            seen.add(spec.scenario)
            specs.append(spec)
    with compilations() as compiled:
        result = drive(specs)
    if compiled:  # it timed numba's compiler: again, from the cache it just filled
        result = drive(specs)
    return {**result, "compiled_in_first_pass": compiled}


if __name__ == "__main__":
    print(json.dumps(main(), indent=2))
