"""Fan-out of independent routes over workers (DESIGN §12): one function for collect, diagnose, evaluate.

A stage hands over a picklable ``task(item) -> result`` (a frozen dataclass with ``__call__``) and the
items; results come back to the parent, which alone writes shards (one writer, no races), so the
shards and the assembled artifact are the same whatever runs the tasks:

- ``backend="local"``, ``workers=1``: in this process (no pickling, easy debugging);
- ``backend="local"``, ``workers=N``: a pool of N worker processes, forked from a forkserver that
  imports and warms up the route stages once for all of them (:func:`start_worker_server`);
- ``backend="ray"``: Ray tasks of one CPU each, on a local Ray instance of ``workers`` CPUs started
  for the run, or on the cluster at ``address`` (optional extra ``rogctl[ray]``); each Ray worker
  warms up the route stages itself, while the parent estimates the routes' costs.

A task that raises is recorded as a :class:`TaskFailure` for its item while the others go on; so is
a worker process that dies mid-route. The caller decides what a failure means. An interrupt stops the
workers at once (the parent alone writes, so nothing half-written is left but the shard being written,
which has no ``.done`` marker and is redone on resume).
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import multiprocessing.forkserver as _forkserver
import os
import select
import signal
import socket
import threading
import traceback
from collections import deque
from collections.abc import Callable, Iterable
from contextlib import contextmanager
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from rogctl.core.allocator import tune_malloc

BACKENDS = ("local", "ray")
#: What the pool's forkserver imports before it forks a worker: the route stages' modules and a warm-up
#: of their compiled kernels (:mod:`rogctl.core.warmup`).
WORKER_PRELOAD = ("rogctl.core.warmup",)
RAY_INSTALL_HINT = "install the ray extra: pip install rogctl[ray]"
#: How often a pool worker checks that its parent is still alive, where it cannot wait on a pidfd [s].
_PARENT_POLL_S = 1.0
#: How long to try a Ray ``--address`` before giving up [s] (ray.init itself retries for minutes).
_RAY_CONNECT_TIMEOUT_S = 10.0


@dataclass(frozen=True)
class TaskFailure:
    key: str
    error: str  # the exception's one-line summary
    detail: str  # the worker's traceback


class BackendError(RuntimeError):
    """A backend that cannot run (unknown name, Ray missing, no cluster at the address); one-line message."""


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))


def _one_line(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {' '.join(str(exc).split())}"


def _call(task: Callable, item: Any):
    tune_malloc()  # in whatever process runs the route: pool worker, Ray worker or this one
    try:
        return True, task(item)
    except Exception as exc:  # noqa: BLE001 — reported per item, never swallowed
        return False, (_one_line(exc), traceback.format_exc())


def _import_ray():
    try:
        import ray
    except ImportError:
        raise BackendError(f"--backend ray needs Ray, which is not installed; {RAY_INSTALL_HINT}") from None
    return ray


def check_backend(backend: str, address: str | None = None, workers: int = 1) -> None:
    """Refuse an unknown backend, ``address`` without Ray, Ray not installed, ``workers < 1`` or an
    address nothing listens on (BackendError), before any work is done (or any shard folder made)."""
    if backend not in BACKENDS:
        raise BackendError(f"unknown backend '{backend}'; valid: {', '.join(BACKENDS)}")
    if address and backend != "ray":
        raise BackendError("--address applies to --backend ray only")
    if workers < 1:
        raise BackendError(f"--workers {workers}: expected at least 1")
    if backend == "ray":
        _import_ray()
        if address:
            _check_reachable(address)


def uses_pool(backend: str, workers: int, items: int = 2) -> bool:
    """Whether :func:`run_tasks` runs ``items`` items in a process pool (else in this process or on Ray):
    more than one, on more than one local worker."""
    return backend == "local" and workers > 1 and items > 1


def run_tasks(
    task: Callable[[Any], Any],
    items: Iterable[Any],
    key: Callable[[Any], str],
    on_result: Callable[[str, Any], None],
    workers: int = 1,
    backend: str = "local",
    address: str | None = None,
    cost: Callable[[Any], float] | None = None,
) -> list[TaskFailure]:
    """Run ``task`` on every item; call ``on_result(key, result)`` in the parent as each finishes.

    At most ``workers`` tasks are in flight (with a Ray ``address``: at least the cluster's CPUs), so
    an interrupt loses at most that many unfinished routes. ``cost(item)``, an estimate of what an item
    costs, hands the costliest out first (longest processing time first: the run does not end waiting
    on one long item started last); ties keep the given order. Results arrive in completion order;
    the caller makes the output order-independent (shards assembled in route order). Returns the
    failures.
    """
    check_backend(backend, address, workers)
    items = list(items)
    if not items:
        return []
    if backend == "ray":
        return _run_ray(task, items, key, on_result, workers, address, cost)
    pooled = uses_pool(backend, workers, len(items))
    if pooled:
        # The forkserver warms up while the costs are estimated here. The pool itself comes after:
        # starting a worker waits until the server has forked it, i.e. until its warm-up is done.
        start_worker_server()
    items = _costliest_first(items, cost)
    if not pooled:
        return _run_inline(task, items, key, on_result)
    return _run_pool(task, items, key, on_result, min(workers, len(items)))


def _costliest_first(items: list, cost: Callable[[Any], float] | None) -> list:
    """``items`` in decreasing ``cost`` (ties in the given order); as given without a cost."""
    if cost is None:
        return items
    costs = [float(cost(item)) for item in items]
    return [items[i] for i in sorted(range(len(items)), key=lambda i: -costs[i])]


def _settle(failures: list[TaskFailure], key: str, outcome: tuple[bool, Any], on_result: Callable[[str, Any], None]) -> None:
    ok, value = outcome
    if ok:
        on_result(key, value)
    else:
        failures.append(TaskFailure(key, *value))


def _run_inline(task, items, key, on_result) -> list[TaskFailure]:
    failures: list[TaskFailure] = []
    for item in items:
        _settle(failures, key(item), _call(task, item), on_result)
    return failures


# ------------------------------------------------------------------------------------------------------
# local process pool
# ------------------------------------------------------------------------------------------------------
def _worker_init(parent_pid: int) -> None:
    """Pool workers leave Ctrl-C to the parent (which stops them) and exit when the parent is gone
    (a SIGKILLed parent would otherwise leave them running routes nobody will write)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_exit_with, args=(parent_pid,), name="rogctl-parent-watch", daemon=True).start()


def _exit_with(pid: int) -> None:
    """Block until process ``pid`` ends, then end this one.

    The worker's own parent is the forkserver, which outlives the process that started it as long as
    a worker holds the end of its liveness pipe that each forked child inherits — so ``pid`` is
    watched itself: through a pidfd where the kernel has them (Linux ≥ 5.3), else by polling."""
    try:
        fd = os.pidfd_open(pid)
    except (AttributeError, OSError):
        while _pid_alive(pid):
            threading.Event().wait(_PARENT_POLL_S)
    else:
        select.select([fd], [], [])
    os._exit(1)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)  # signal 0: only whether it exists (PermissionError: it does, another user's)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    return True


def start_worker_server() -> None:
    """Start the process pool's forkserver now (the first pool starts it otherwise); a no-op while it runs.

    The pool's workers are forked from that one server process, not spawned: they start with what it
    imported before its first fork — :data:`WORKER_PRELOAD`, which also loads the compiled kernels —
    instead of each importing it again (3.5–5 s of CPU per worker here: :mod:`rogctl.core.warmup`).
    Not forked from this process: its threads (a progress bar's, torch's) make a plain fork unsafe;
    the server has none of them. The route stages' commands start it first thing, so that it warms
    up while they prepare the run. A forked worker begins as the server was, and takes this process's
    working directory and ``sys.path`` as a spawned one would (multiprocessing's preparation data), but
    not its environment variables, which are the server's from its start.
    """
    # Not "__main__" (multiprocessing's default): on CPython 3.11 the server never imports it anyway (it
    # looks for a "main_path" its preparation data never holds). Each worker runs the main script itself
    # before its first task, so tasks defined there unpickle — and the rogctl command's is light
    # (rogctl/__main__.py).
    mp.set_forkserver_preload(list(WORKER_PRELOAD))
    _forkserver.ensure_running()  # (re)starts it unless it runs


def start_worker_server_for(backend: str, workers: int | None) -> None:
    """:func:`start_worker_server` if a stage on ``backend`` with ``workers`` (None: all cores) runs its
    routes in the process pool: what a route-stage command does first thing, so that the server warms
    up while the command prepares the run (``rogctl/__main__.py`` does it before the CLI is imported)."""
    if uses_pool(backend, workers or default_workers()):
        start_worker_server()


def _new_pool(workers: int) -> ProcessPoolExecutor:
    start_worker_server()
    return ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("forkserver"), initializer=_worker_init, initargs=(os.getpid(),))


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel queued work and end the workers now, without waiting for their routes.

    The workers are read after the shutdown from the executor's own table (which ``shutdown`` drops
    from the executor but its manager thread still fills: it may have been starting one), and a worker
    that outlives SIGTERM by 5 s (a loaded machine, a worker still importing) gets SIGKILL."""
    table = getattr(pool, "_processes", None) or {}
    pool.shutdown(wait=False, cancel_futures=True)
    processes = list(table.copy().values())  # copy(): one step under the GIL, while the manager thread may write
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(timeout=5)
        if process.is_alive():
            process.kill()
            process.join(timeout=5)


def _run_pool(task, items, key, on_result, workers: int) -> list[TaskFailure]:
    failures: list[TaskFailure] = []
    queue = deque(items)
    pool = _new_pool(workers)
    running: dict = {}
    broken = False  # a worker died: the pool fails every task in flight; start a new one after them

    def hand_out() -> None:
        while queue and not broken and len(running) < workers:
            item = queue.popleft()
            running[pool.submit(_call, task, item)] = item

    try:
        while queue or running:
            if broken and not running:
                pool.shutdown(wait=False)
                pool, broken = _new_pool(workers), False
            hand_out()
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            finished = []
            for future in done:
                item = running.pop(future)
                try:
                    outcome = future.result()
                except BrokenProcessPool as exc:
                    broken = True
                    outcome = (False, (f"worker process died while this route ran ({_one_line(exc)})", ""))
                finished.append((item, outcome))
            # The free workers get their next routes before these results are written: a shard write
            # takes ~10 ms, the first one ~0.5 s (pyarrow imports pandas), which they would spend idle.
            hand_out()
            for item, outcome in finished:
                _settle(failures, key(item), outcome, on_result)
    except BaseException:
        _stop_pool(pool)
        raise
    pool.shutdown(wait=True)
    return failures


# ------------------------------------------------------------------------------------------------------
# Ray
# ------------------------------------------------------------------------------------------------------
def _check_reachable(address: str) -> None:
    """Refuse a ``host:port`` (or ``ray://host:port``) Ray address nothing listens on, in seconds
    rather than after ray.init's minutes of retries; ``auto``/``local`` are left to Ray."""
    host, sep, port = address.split("://", 1)[-1].rpartition(":")
    if not sep or not port.isdigit():
        if address in ("auto", "local"):
            return
        raise BackendError(f"--address {address}: expected HOST:PORT of a Ray cluster (or auto)")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=_RAY_CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        raise BackendError(f"cannot reach the Ray cluster at {address} ({_one_line(exc)})") from None


#: Ray starts its workers at niceness 15, below the driver and Ray's own processes; with as many
#: workers as cores every other process then preempts the routes (10–20 % slower routes on this 2-core
#: machine). The instance rogctl starts runs them at the local pool's priority. (A cluster's own
#: setting applies to ``--address``: ``RAY_worker_niceness=0 ray start ...`` does the same there.)
#: Read-only, and each start gets a copy: ``ray.init`` adds its session's object-spilling directory to
#: the dict it is given, which a later start in the same process would otherwise inherit.
LOCAL_RAY_SYSTEM_CONFIG = MappingProxyType({"worker_niceness": 0})


def start_local_ray(ray, workers: int) -> None:
    """Start (and connect to) a new local Ray instance of ``workers`` CPUs for this process: its GCS
    and raylet only (:func:`_lean_ray_node`)."""
    # address="local": a new instance even when RAY_ADDRESS is set or a `ray start` cluster runs here
    with _lean_ray_node(ray):
        ray.init(address="local", num_cpus=workers, include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING,
                 _system_config=dict(LOCAL_RAY_SYSTEM_CONFIG))


@contextmanager
def _lean_ray_node(ray):
    """While ``ray.init`` starts a local instance in the block, leave out the three head processes
    that a run on a fixed number of local CPUs never uses: the dashboard (its HTTP API — ``ray.init``
    starts it even with ``include_dashboard=False``, with its usage-stats module only, and waits for
    it to publish its address), the log monitor (it streams worker logs to the driver, which
    ``log_to_driver=False`` drops) and the autoscaler monitor (nothing to scale). Each is a Python
    process that imports Ray while the instance starts; on this 2-core machine they made ``ray.init``
    take 3.7–3.9 s instead of 1.7–2.0 s (``ray start`` has ``--no-monitor`` and
    ``--include-log-monitor`` for two of them).

    Done through Ray's private node class, which ``ray.init`` looks up when it starts the instance; on a
    Ray without it (another version) the block runs the plain ``ray.init``."""
    module = getattr(getattr(ray, "_private", None), "node", None)
    node_class = getattr(module, "Node", None)
    if node_class is None or not hasattr(node_class, "start_api_server"):
        yield
        return

    class LeanNode(node_class):
        def __init__(self, ray_params, head=False, *args, **kwargs):
            if head:  # RayParams' own names for ray start's --no-monitor, --include-log-monitor
                ray_params.no_monitor, ray_params.include_log_monitor = True, False
            super().__init__(ray_params, head, *args, **kwargs)

        def start_api_server(self, **_):  # no dashboard process
            return None

    module.Node = LeanNode
    try:
        yield
    finally:
        module.Node = node_class


def _ray_connect(ray, workers: int, address: str | None) -> bool:
    """Join the running Ray session, the cluster at ``address``, or start a local instance of
    ``workers`` CPUs. True when this call started a session (the caller shuts it down)."""
    if ray.is_initialized():
        return False
    if address:
        _check_reachable(address)
    try:
        if address:
            ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
        else:
            start_local_ray(ray, workers)
    except (ConnectionError, RuntimeError, ValueError, TimeoutError) as exc:
        where = f"the Ray cluster at {address}" if address else "a local Ray instance"
        raise BackendError(f"cannot start or join {where} ({_one_line(exc)})") from None
    return True


def _warm_up_ray_worker() -> bool:
    """Import and warm up the route stages in a Ray worker (:mod:`rogctl.core.warmup`). True if it ran."""
    from rogctl.core.warmup import WARMED

    return WARMED


def _run_ray(task, items, key, on_result, workers: int, address: str | None, cost: Callable[[Any], float] | None = None) -> list[TaskFailure]:
    ray = _import_ray()
    started = _ray_connect(ray, workers, address)
    failures: list[TaskFailure] = []
    running: dict = {}
    warming: list = []
    try:
        limit = workers
        if address:  # a cluster: keep all of its CPUs busy
            limit = max(workers, int(ray.cluster_resources().get("CPU", workers)))
        # A Ray worker is a fresh process, not a fork of a warm server as in the pool: it imports and
        # warms up the route stages itself, ~1.5 s here. One warm-up task per CPU starts that now, so
        # that it runs while this process estimates the routes' costs; the routes then go to the
        # warm workers (Ray reuses a job's workers). Best effort: a failed warm-up is never read.
        warm_up = ray.remote(num_cpus=1)(_warm_up_ray_worker)
        warming = [warm_up.remote() for _ in range(min(limit, len(items)))]
        items = _costliest_first(items, cost)
        remote = ray.remote(num_cpus=1)(_call)
        task_ref = ray.put(task)  # shipped once, not once per route
        queue = deque(items)

        def hand_out() -> None:
            while queue and len(running) < limit:
                item = queue.popleft()
                running[remote.remote(task_ref, item)] = item

        while queue or running:
            hand_out()
            done, _ = ray.wait(list(running), num_returns=1)
            finished = []
            for ref in done:
                item = running.pop(ref)
                try:
                    outcome = ray.get(ref)
                except ray.exceptions.RayError as exc:  # the worker died or the task was lost
                    outcome = (False, (f"Ray task failed ({_one_line(exc)[:300]})", str(exc)))
                finished.append((item, outcome))
            hand_out()  # before the writes, as in the pool (_run_pool)
            for item, outcome in finished:
                _settle(failures, key(item), outcome, on_result)
    except BaseException:
        for ref in [*warming, *running]:
            ray.cancel(ref, force=True)
        raise
    finally:
        if started:
            _end_ray_session(ray)
    return failures


def _end_ray_session(ray) -> None:
    """End the Ray session this run began: disconnect from a cluster (``--address``), or shut down the
    local instance it started without Ray's one-second wait on that instance's autoscaler.

    ``ray.shutdown()`` stops the GCS before the autoscaler monitor; the monitor's SIGTERM handler then
    tries to report to the stopped GCS until Ray gives up on it after 1 s and kills it — 0.9 of the
    1.3 s a shutdown takes here, on a 2-CPU instance of fixed size that has nothing to autoscale.
    So the monitor is killed first — where there is one: :func:`start_local_ray` starts none, unless
    Ray lacks the private class it leaves the monitor out through. The monitor is found through Ray's
    private node handle, which lists only processes this driver started (none when it joined a
    cluster); without that handle (another Ray version) the plain shutdown runs."""
    node = getattr(getattr(ray, "_private", None), "worker", None)
    node = getattr(node, "_global_node", None)
    for info in (getattr(node, "all_processes", None) or {}).get("monitor", []):
        process = getattr(info, "process", None)
        if process is not None and process.poll() is None:
            process.kill()
            process.wait(timeout=5)
    ray.shutdown()
