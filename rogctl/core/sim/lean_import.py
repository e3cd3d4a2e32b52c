"""Enter the highway-env package without its gym-env registration.

``import highway_env.road.lane`` first runs ``highway_env/__init__.py``, which imports every gym env
it registers, and with them pandas and matplotlib.pyplot: 0.5 s of a 0.8 s ``import rogctl.core.evaluate``
here, paid by every CLI call and every fan-out worker. rogctl builds its world from highway-env's road
and vehicle modules only (DESIGN §3) and never makes a highway-env gym env, so :func:`enter_highway_env`
puts the package into ``sys.modules`` as a namespace for its submodules, without running that
``__init__``. Code that does want highway-env's gym envs in the same process calls
:func:`register_highway_env_gym_envs`, which runs the real ``__init__`` in place.
"""

from __future__ import annotations

import importlib.util
import sys
import types

_MARK = "_rogctl_lean"  # set on a package entered by enter_highway_env and not yet initialised


def enter_highway_env() -> None:
    """Make ``highway_env`` importable without running its ``__init__`` (a no-op once it is imported)."""
    if "highway_env" in sys.modules:
        return
    spec = importlib.util.find_spec("highway_env")
    if spec is None or spec.submodule_search_locations is None:
        return  # not installed: the first real import says so
    package = types.ModuleType("highway_env")
    package.__spec__, package.__file__, package.__path__ = spec, spec.origin, list(spec.submodule_search_locations)
    package.__package__ = "highway_env"
    setattr(package, _MARK, True)
    sys.modules["highway_env"] = package


def register_highway_env_gym_envs() -> None:
    """Run highway-env's own ``__init__`` (registering its gym envs) if :func:`enter_highway_env` skipped it."""
    package = sys.modules.get("highway_env")
    if package is None:
        import highway_env  # noqa: F401  (the real package: it registers its envs)

        return
    if getattr(package, _MARK, False):
        delattr(package, _MARK)
        package.__spec__.loader.exec_module(package)
