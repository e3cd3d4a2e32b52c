"""World frames/s versus raw highway-env on the same road with the same IDM traffic (issue: ≥ 3×).

Raw: ``highway-v0`` with 50 vehicles at 20 Hz (simulation = policy frequency), stepped with the idle
action — what a user of highway-env pays per frame (IDM neighbour search, O(n²) collisions, lane
scans, the pandas Kinematics observation). World: the same road network and 50 IDM/MOBIL vehicles at
the same initial states, stepped by rogctl's World with a constant ego control. Both run in this
process one after the other; the ratio is what matters. Before the timed World run, an identical copy
drives the same frames untimed, so that numba's kernels are loaded — or compiled, where none are cached
yet — outside the timing (``compiled_while_timed`` lists any that still compiled in it).
"""

from __future__ import annotations

import json
import time
import warnings

import gymnasium as gym
import numpy as np

from rogctl.core.allocator import tune_malloc
from rogctl.core.compile_cache import compilations
from rogctl.core.sim.actors import NpcVehicle
from rogctl.core.sim.lean_import import register_highway_env_gym_envs
from rogctl.core.sim.road import FastRoad
from rogctl.core.sim.route import RouteLeg, build_route
from rogctl.core.sim.world import SceneMeta, World, WorldConfig

FRAMES = 400
VEHICLES = 50


def make_raw(seed: int = 0):
    register_highway_env_gym_envs()  # rogctl enters highway-env without them (rogctl/core/sim/lean_import.py)
    env = gym.make("highway-v0", config={"vehicles_count": VEHICLES, "simulation_frequency": 20, "policy_frequency": 20, "duration": 10_000, "lanes_count": 4})
    env.reset(seed=seed)
    return env


def raw_fps(env) -> float:
    t0 = time.perf_counter()
    for _ in range(FRAMES):
        env.step(1)  # IDLE
    return FRAMES / (time.perf_counter() - t0)


def make_world(env) -> World:
    """A World on the raw env's road network with NPCs at the raw env's initial vehicle states."""
    raw = env.unwrapped
    net = raw.road.network
    road = FastRoad(net, np.random.RandomState(0))
    ego = raw.vehicle
    for i, v in enumerate(raw.road.vehicles):
        if v is ego:
            continue
        npc = NpcVehicle(road, v.position.copy(), v.heading, v.speed, actor_id=i + 1, target_speed=v.target_speed)
        npc.target_lane_index = v.lane_index
        road.vehicles.append(npc)
    lane = ego.lane_index
    s0 = net.get_lane(lane).local_coordinates(ego.position)[0]
    route = build_route(net, [RouteLeg(lane, s0, s0 + 2000.0)])
    state = np.array([ego.position[0], ego.position[1], ego.heading, ego.speed])
    # No culling of vehicles left behind: both sides step the same 50 vehicles throughout.
    return World(road, route, state, SceneMeta("highway_raw", "base", 0, "Merging"), config=WorldConfig(cull_behind_m=np.inf))


def world_fps(world: World) -> float:
    controls = np.array([0.3, 0.0, 0.0])
    t0 = time.perf_counter()
    for _ in range(FRAMES):
        world.step(controls)
    return FRAMES / (time.perf_counter() - t0)


def main() -> dict:
    tune_malloc()  # as every rogctl process runs (rogctl/core/allocator.py)
    warnings.filterwarnings("ignore")
    env = make_raw()
    world = make_world(env)  # built from the same initial scene before the raw env moves
    # An identical copy drives the same frames untimed first: numba loads its kernels there — or compiles
    # them, where they are not cached yet (after a checkout or an edit of a compiled module).
    world_fps(make_world(env))
    raw = raw_fps(env)
    with compilations() as compiled:
        ours = world_fps(world)
    result = {
        "vehicles": VEHICLES,
        "frames": FRAMES,
        "raw_highway_env_fps": round(raw, 1),
        "world_fps": round(ours, 1),
        "ratio": round(ours / raw, 2),
        "target_ratio": 3.0,
        "compiled_while_timed": compiled,
    }
    return result


if __name__ == "__main__":
    print(json.dumps(main()))
