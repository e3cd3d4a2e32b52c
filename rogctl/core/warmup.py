"""What a fresh process pays before its first route runs at full speed, paid once for all pool workers.

The process pool (core/parallel.py) forks its workers from a forkserver that imports this module
first, so each worker starts with the route stages' modules imported and the compiled kernels loaded.
A spawned worker paid all of it itself, 3.5–5 s of CPU on this 2-core machine (importing the module
in a fresh process: 4.5–5.1 s), against a quick ``id`` benchmark's ~23 s of routes per worker:

- importing rogctl, highway-env and numba: ~0.7 s;
- numba's first call: ~0.75 s (it imports its numpy registries, scipy.linalg among them, and loads
  each kernel's cached machine code);
- scipy.signal, for the first route's comfort score: ~0.5 s with scipy 1.16 (1.1–1.2 s with 1.17, which
  parses the docstrings of its functions at import: pyproject.toml keeps scipy below 1.17);
- the first scenes and frames.

The route stages' commands start the forkserver first thing (``start_route_workers``), so that in a
``rogctl`` run this overlaps the parent's own start-up (imports, input checks, route cost estimates);
in a process that runs several stages (tests, notebooks) every later pool forks from the warm server.
On Ray nothing forks: each worker imports this module in a warm-up task that the run hands out
before it estimates the routes' costs (``parallel._run_ray``), so that there too the warm-up overlaps
the estimates and no route pays it.

Importing the module does the warm-up: both experts drive :data:`WARMUP_FRAMES` frames of one quick
``id`` route and are scored. It is best effort: an error here is the worker's to report on the route
that meets it, so it is not raised here (where it would stop the forkserver, and with it every pool
of the process).

In the forkserver, importing it also makes the server exit without Python's teardown of the
interpreter once its last client (the stage) has gone (:func:`~rogctl.core.process_exit.exit_now`).
The teardown of what the warm-up loaded takes 0.25–0.4 s here, during which the server still holds
the stage's stdout and stderr (it inherited them): a pipe or ``subprocess.run(capture_output=True)``
reading the stage's output waited that long after the stage itself had exited. The server has nothing
else to do at exit: its workers are plain forks that end by themselves (``os._exit``), and it writes
nothing but a failed fork's traceback, which the flush keeps.
"""

from __future__ import annotations

import atexit
import signal
import sys


def _in_forkserver() -> bool:
    """Whether this is the process pool's forkserver importing its preload (``multiprocessing.forkserver.main``
    is on the stack): the one process whose exit this module takes over."""
    from multiprocessing import forkserver

    frame = sys._getframe()
    while frame is not None:
        if frame.f_code is forkserver.main.__code__:
            return True
        frame = frame.f_back
    return False


IN_FORKSERVER = _in_forkserver()
if IN_FORKSERVER:
    # multiprocessing's forkserver ignores Ctrl-C, but only once its preload (this warm-up, ~1.5 s) is
    # done: a Ctrl-C meant for the stage would stop it here with a traceback mixed into the stage's
    # own message. The stage handles Ctrl-C, and the server exits when the stage has gone. (First
    # thing in the module: the window before it is the server's interpreter start-up alone.)
    signal.signal(signal.SIGINT, signal.SIG_IGN)

from rogctl.core.process_exit import exit_now  # noqa: E402

#: Modules that route stages' tasks pickle by reference (imported, not only warmed up).
STAGE_MODULES = ("rogctl.core.evaluate", "rogctl.core.collect", "rogctl.core.diagnose")
WARMUP_SCENARIO = "junction_turn"  # one of the cheapest scenes to build
WARMUP_FRAMES = 8  # enough for the comfort score's Savitzky-Golay filter (window 7): scipy.signal


def warm_up() -> bool:
    """Import the route stages and drive :data:`WARMUP_FRAMES` frames with each expert. True if it ran."""
    import importlib

    try:
        for name in STAGE_MODULES:
            importlib.import_module(name)
        from rogctl.core.driver import EXPERT_DRIVERS
        from rogctl.core.evaluate import evaluate_route
        from rogctl.core.sim.benchmarks import benchmark_routes
        from rogctl.profiles import load_profile

        spec = next(s for s in benchmark_routes("id", load_profile("quick")) if s.scenario == WARMUP_SCENARIO)
        for driver in EXPERT_DRIVERS:
            evaluate_route(spec, driver, WARMUP_FRAMES)
    except Exception:  # noqa: BLE001 — best effort, see the module docstring
        return False
    return True


#: Whether the warm-up of this process ran (False: it raised; the worker then warms up on its first route).
WARMED = warm_up()

if IN_FORKSERVER:
    atexit.register(exit_now, 0)  # registered last, so it runs first: the server's other exit handlers have nothing to do
