"""The highway-env driving world (DESIGN §3). ``RogEnv`` is imported lazily (it needs the featurizer)."""

from rogctl.core.sim.lean_import import enter_highway_env

enter_highway_env()  # before any highway_env import below: see lean_import

from rogctl.core.sim.scenarios import SCENARIO_TYPES, build_scenario
from rogctl.core.sim.world import World, WorldConfig

__all__ = ["SCENARIO_TYPES", "RogEnv", "World", "WorldConfig", "build_scenario"]


def __getattr__(name: str):
    if name == "RogEnv":
        from rogctl.core.sim.env import RogEnv

        return RogEnv
    raise AttributeError(name)
