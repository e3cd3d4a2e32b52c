"""The one fan-out (core/parallel.py): the same results in-process, in a process pool and on Ray;
a raising or dying worker costs only its own route; an interrupt stops the workers; and collect and
evaluate write byte-identical data whatever the backend and worker count (DESIGN §12)."""

from __future__ import annotations

import importlib.util
import multiprocessing as mp
import os
import subprocess
import sys
import time
import types
from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from rogctl.cli import main
from rogctl.core.parallel import BackendError, run_tasks, start_local_ray

TINY = str(Path(__file__).parent / "data" / "tiny.toml")
HAS_RAY = importlib.util.find_spec("ray") is not None
needs_ray = pytest.mark.skipif(not HAS_RAY, reason="the ray extra is not installed (pip install rogctl[ray])")
BACKENDS = [("local", 1), ("local", 2), pytest.param("ray", 2, marks=needs_ray)]


@dataclass(frozen=True)
class Square:
    """A picklable task: ``x → x²``; raises on ``fail_on``, kills its worker process on ``die_on``."""

    fail_on: tuple[int, ...] = ()
    die_on: tuple[int, ...] = ()
    sleep_s: float = 0.0
    report_pid: bool = False  # return the worker's pid and its parent's instead
    quick_on: tuple[int, ...] = ()  # items that do not sleep
    mark_dir: str = ""  # touch mark_dir/x when item x starts

    def __call__(self, x: int) -> int:
        if self.mark_dir:
            Path(self.mark_dir, str(x)).touch()
        time.sleep(0.0 if x in self.quick_on else self.sleep_s)
        if x in self.die_on:
            os._exit(3)
        if x in self.fail_on:
            raise ValueError(f"route {x} is broken\nsecond line")
        return (os.getpid(), os.getppid()) if self.report_pid else x * x


@pytest.fixture
def ray_sees_tests(monkeypatch):
    """Ray workers import this module by name: put the tests folder on their path (the pool's workers get it from the pool)."""
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")]))


def fan_out(task, items, workers, backend="local"):
    results = {}
    failures = run_tasks(task, items, key=str, on_result=results.__setitem__, workers=workers, backend=backend)
    return results, failures


@pytest.mark.parametrize("backend,workers", BACKENDS[:2])  # Ray: in the next test, one Ray start less
def test_every_backend_returns_every_result_to_the_parent(backend, workers):
    results, failures = fan_out(Square(), range(5), workers, backend)
    assert results == {str(x): x * x for x in range(5)} and failures == []


@pytest.mark.parametrize("backend,workers", BACKENDS)
def test_raising_route_is_recorded_and_the_others_finish(backend, workers, ray_sees_tests, monkeypatch):
    stopped = []
    if backend == "ray":  # the instance this run starts is its GCS and raylet only, and it is stopped whole
        import ray

        import rogctl.core.parallel as parallel

        def stop(ray_module, stop=parallel._end_ray_session):
            stopped.extend((kind, info.process) for kind, infos in ray._private.worker._global_node.all_processes.items() for info in infos)
            stop(ray_module)

        monkeypatch.setattr(parallel, "_end_ray_session", stop)
        rays_node_class = ray._private.node.Node
    results, failures = fan_out(Square(fail_on=(2,)), range(5), workers, backend)
    if backend == "ray":
        kinds = {kind for kind, _ in stopped}
        assert not ray.is_initialized() and {"raylet", "gcs_server"} <= kinds
        assert not kinds & {"monitor", "log_monitor", "dashboard"}, kinds  # _lean_ray_node left them out
        assert all(process.poll() is not None for _, process in stopped), "a Ray process outlived the run"
        assert ray._private.node.Node is rays_node_class  # the private class is Ray's own again
    assert sorted(results) == ["0", "1", "3", "4"]
    assert [f.key for f in failures] == ["2"]
    assert failures[0].error == "ValueError: route 2 is broken second line"  # one line
    assert "Traceback" in failures[0].detail and "route 2 is broken" in failures[0].detail


def test_cost_hands_the_costliest_items_out_first():
    seen = []
    run_tasks(Square(), [1, 5, 2, 4, 3], key=str, on_result=lambda k, v: seen.append(k), cost=lambda x: {5: 9.0, 4: 9.0}.get(x, x))
    assert seen == ["5", "4", "3", "2", "1"]  # ties keep the given order
    seen.clear()
    run_tasks(Square(), [1, 5, 2], key=str, on_result=lambda k, v: seen.append(k))
    assert seen == ["1", "5", "2"]  # no cost: as given


@pytest.mark.e2e
def test_pool_run_keeps_route_order_and_records_route_seconds(tmp_path):
    """With a pool the routes run longest time budget first; the artifact still lists them in route
    order and records every route's wall seconds in its provenance (the report's cost estimate)."""
    import json

    from rogctl.core.sim.benchmarks import benchmark_routes, route_budget_s
    from rogctl.profiles import load_profile

    rogctl(*EVALUATE, *RUNS["w2"], "--out", tmp_path / "eval.parquet")
    specs = benchmark_routes("id", load_profile(TINY))
    table = pq.read_table(tmp_path / "eval.parquet")
    assert table.column("route_id").to_pylist() == [s.route_id for s in specs]
    provenance = json.loads(table.schema.metadata[b"rogctl.provenance"])
    walls = provenance["route_wall_s"]
    assert sorted(walls) == sorted(s.route_id for s in specs) and all(w > 0 for w in walls.values())
    assert all(route_budget_s(s) > 0 for s in specs)


def test_dead_worker_costs_only_the_routes_in_flight():
    results, failures = fan_out(Square(die_on=(1,), sleep_s=0.05), range(6), workers=2)
    failed = {f.key for f in failures}
    assert "1" in failed and all("worker process died" in f.error for f in failures)
    assert set(results) | failed == {str(x) for x in range(6)} and len(results) >= 4  # a new pool took over


def test_interrupt_stops_the_pool_workers_without_waiting_for_the_routes_in_flight(tmp_path):
    """Item 0 returns at once and its result's handler is interrupted while items 1 and 2 (60 s each)
    run: the workers are stopped, not waited for, and the queued items never start."""

    def interrupt(key, value):
        raise KeyboardInterrupt

    started = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        run_tasks(Square(sleep_s=60.0, quick_on=(0,), mark_dir=str(tmp_path)), range(8), key=str, on_result=interrupt, workers=2)
    assert time.perf_counter() - started < 40.0  # the 60 s items in flight were not waited for
    assert mp.active_children() == []
    assert {p.name for p in tmp_path.iterdir()} <= {"0", "1", "2"}  # nothing handed out after the interrupt


@dataclass(frozen=True)
class MarkStart:
    """A picklable task: touch ``folder/x`` when item x starts, then return x."""

    folder: str

    def __call__(self, x: int) -> int:
        Path(self.folder, str(x)).touch()
        return x


@pytest.mark.parametrize("backend,workers", [("local", 2), pytest.param("ray", 2, marks=needs_ray)])
def test_free_workers_get_their_next_route_before_the_results_are_written(backend, workers, tmp_path, ray_sees_tests):
    """A finished route's shards are written while the worker that ran it drives its next route (the
    first write imports pandas, ~0.5 s, which the worker used to spend idle): with two items running,
    the third starts while the first result is still being written."""
    seen_third = []

    def write(key, value):
        if not seen_third:
            deadline = time.perf_counter() + 30.0
            while not Path(tmp_path, "2").exists() and time.perf_counter() < deadline:
                time.sleep(0.02)
            seen_third.append(Path(tmp_path, "2").exists())

    failures = run_tasks(MarkStart(str(tmp_path)), range(3), key=str, on_result=write, workers=workers, backend=backend)
    assert failures == [] and seen_third == [True]


def test_costs_are_estimated_before_any_pool_worker_starts():
    """The forkserver warms up (seconds) while the parent estimates the routes' costs: a worker is
    started only after, since starting one waits for the server's first fork."""
    children = []

    def cost(x):
        children.append(len(mp.active_children()))
        return float(x)

    results, failures = {}, []
    failures = run_tasks(Square(), range(3), key=str, on_result=results.__setitem__, workers=2, cost=cost)
    assert failures == [] and results == {"0": 0, "1": 1, "2": 4}
    assert children == [0, 0, 0]


@dataclass(frozen=True)
class WorkerStart:
    """A picklable task: what the worker process that runs it has loaded, its pid and directory. Each
    waits (≤ 30 s) until ``meet_in`` holds a file per worker, so that the two tasks run in two workers."""

    meet_in: str

    def __call__(self, x: int) -> dict:
        Path(self.meet_in, str(os.getpid())).touch()
        deadline = time.perf_counter() + 30.0
        while len(os.listdir(self.meet_in)) < 2 and time.perf_counter() < deadline:
            time.sleep(0.05)
        warmup = sys.modules.get("rogctl.core.warmup")
        return {"warmed": getattr(warmup, "WARMED", None), "scipy.signal": "scipy.signal" in sys.modules, "pid": os.getpid(), "cwd": os.getcwd()}


def test_pool_workers_start_warmed_up_in_the_callers_directory(tmp_path, monkeypatch):
    """The workers fork from the forkserver after its warm-up (core/warmup.py): the route stages'
    modules and kernels loaded, scipy.signal imported — and run in the directory the caller is in now,
    not where the server started."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "meet").mkdir()
    results, failures = fan_out(WorkerStart(str(tmp_path / "meet")), range(2), workers=2)
    assert failures == []
    assert [r["warmed"] for r in results.values()] == [True, True]
    assert all(r["scipy.signal"] for r in results.values())
    assert len({r["pid"] for r in results.values()}) == 2 and {r["cwd"] for r in results.values()} == {str(tmp_path)}


@dataclass(frozen=True)
class RunExitHandlers:
    """A picklable task: run the exit handlers of the worker process that runs it, then return."""

    def __call__(self, x: int) -> str:
        import atexit

        atexit._run_exitfuncs()
        return "outlived its exit handlers"


def test_only_the_forkserver_exits_without_teardown():
    """The forkserver ends at once when its stage has gone (core/warmup.py, process_exit.exit_now), instead of
    holding the stage's stdout and stderr through Python's teardown. A pool worker is a fork of the
    server and has its exit handlers: running them ends the worker on the spot, which the pool
    reports as a dead worker. This process imported the warm-up module too, without that handler."""
    from rogctl.core import warmup

    assert not warmup._in_forkserver()
    results, failures = fan_out(RunExitHandlers(), range(2), workers=2)
    assert results == {} and len(failures) == 2
    assert all(f.error.startswith("worker process died") for f in failures)


_KILLED_PARENT = """
import sys, time
sys.path.insert(0, sys.argv[1])
from test_parallel import Square
from rogctl.core.parallel import run_tasks

def report(key, pids):
    print(*pids, flush=True)

run_tasks(Square(sleep_s=0.5, report_pid=True), range(20), key=str, on_result=report, workers=2)
"""


def test_pool_workers_exit_when_their_parent_is_killed():
    """A SIGKILLed stage leaves no workers running routes nobody will write, and no forkserver: the
    workers watch the process that started the pool, and once they are gone nothing holds the
    server's liveness pipe open."""
    proc = subprocess.Popen([sys.executable, "-c", _KILLED_PARENT, str(Path(__file__).parent)], stdout=subprocess.PIPE, text=True)
    workers, servers = set(), set()
    while len(workers) < 2:  # both workers have finished a task
        line = proc.stdout.readline()
        assert line, "the stage ended before both workers ran a task"
        worker, server = map(int, line.split())
        workers.add(worker)
        servers.add(server)
    assert len(servers) == 1 and proc.pid not in servers  # the workers' parent is the forkserver
    pids = workers | servers
    proc.kill()
    proc.wait()
    deadline = time.perf_counter() + 15.0
    while any(alive(pid) for pid in pids) and time.perf_counter() < deadline:
        time.sleep(0.2)
    assert not any(alive(pid) for pid in pids), "a worker or the forkserver outlived the killed stage"


def alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie no one has reaped yet does not)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.parametrize(
    "kwargs,needle",
    [
        (dict(backend="dask"), "unknown backend 'dask'"),
        (dict(address="127.0.0.1:6379"), "--address applies to --backend ray only"),
        (dict(workers=0), "--workers 0"),
    ],
)
def test_bad_backend_options_are_refused_before_any_work(kwargs, needle):
    ran = []
    with pytest.raises(BackendError, match=needle):
        run_tasks(ran.append, [1], key=str, on_result=lambda k, v: None, **kwargs)
    assert ran == []


@needs_ray
@pytest.mark.parametrize("address,needle", [("127.0.0.1:1", "cannot reach the Ray cluster at 127.0.0.1:1"), ("my-cluster", "expected HOST:PORT")])
def test_ray_address_nothing_listens_on_is_refused_in_seconds(address, needle):
    started = time.perf_counter()
    with pytest.raises(BackendError, match=needle):
        run_tasks(Square(), [1], key=str, on_result=lambda k, v: None, backend="ray", address=address)
    assert time.perf_counter() - started < 15.0  # ray.init alone would retry for minutes


def test_ray_backend_without_ray_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(BackendError, match=r"pip install rogctl\[ray\]"):
        run_tasks(Square(), [1], key=str, on_result=lambda k, v: None, backend="ray")


def test_each_local_ray_instance_starts_with_rogctls_own_system_config():
    """ray.init writes its session's spilling directory into the ``_system_config`` dict it is given
    (Ray 2.60); a second instance started by the same process must not inherit the first one's."""
    given = []

    class RayInit:  # records what each start is given, then changes it the way ray.init does
        def init(self, **kwargs):
            config = kwargs["_system_config"]
            given.append(dict(config))
            config["object_spilling_config"] = '{"type": "filesystem", "params": {"directory_path": "/tmp/ray/session_1"}}'

    start_local_ray(RayInit(), 2)
    start_local_ray(RayInit(), 2)  # a Ray without the private node class: the plain ray.init
    assert given == [{"worker_niceness": 0}, {"worker_niceness": 0}]


def test_local_ray_starts_without_dashboard_log_monitor_and_autoscaler_and_restores_rays_node_class():
    class Params:
        no_monitor, include_log_monitor = False, True

    class Node:  # Ray's private node class, as far as ray.init and the lean start see it
        def __init__(self, ray_params, head=False, shutdown_at_exit=True):
            self.params, self.api_server = ray_params, None
            self.start_api_server(include_dashboard=False, raise_on_failure=True)

        def start_api_server(self, *, include_dashboard, raise_on_failure):
            self.api_server = "started"

    made = []

    class FakeRay:
        _private = types.SimpleNamespace(node=types.SimpleNamespace(Node=Node))

        def init(self, **kwargs):
            node_class = self._private.node.Node
            made.extend([node_class(Params(), head=True, shutdown_at_exit=False), node_class(Params())])
            if kwargs.get("num_cpus") == 3:
                raise RuntimeError("raylet failed to start")

    start_local_ray(FakeRay(), 2)
    head, joined = made
    assert issubclass(type(head), Node) and type(head) is not Node and head.api_server is None
    assert (head.params.no_monitor, head.params.include_log_monitor) == (True, False)
    assert (joined.params.no_monitor, joined.params.include_log_monitor) == (False, True)  # head nodes only
    assert FakeRay._private.node.Node is Node
    with pytest.raises(RuntimeError, match="raylet"):
        start_local_ray(FakeRay(), 3)
    assert FakeRay._private.node.Node is Node  # restored when ray.init fails too


# ------------------------------------------------------------------------------------------------------
# determinism through the CLI on the tiny profile
# ------------------------------------------------------------------------------------------------------
def data_bytes(path: Path) -> bytes:
    """A Parquet artifact's data as bytes: provenance and schema metadata dropped, and ``wall_s``
    (eval_routes' one timing column), re-encoded the way rogctl writes."""
    table = pq.read_table(path)
    if "wall_s" in table.column_names:
        table = table.drop_columns(["wall_s"])
    sink = pa.BufferOutputStream()
    pq.write_table(table.replace_schema_metadata(None), sink, compression="zstd")
    return sink.getvalue().to_pybytes()


def rogctl(*args) -> None:
    try:
        main([str(a) for a in args])
    except SystemExit as exc:
        assert exc.code in (0, None), f"rogctl {' '.join(map(str, args))} exited {exc.code}"


RUNS = {"w1": ["--workers", 1], "w2": ["--workers", 2], "ray": ["--workers", 2, "--backend", "ray"]}
EVALUATE = ["evaluate", "--driver", "pdm_lite", "--benchmark", "id", "--profile", TINY]
COLLECT = ["collect", "--driver", "expert", "--profile", TINY, "--max-frames", 120]


@pytest.fixture(scope="module")
def in_process(tmp_path_factory):
    """The references: evaluate and collect with ``--workers 1`` (in this process), each made on first use."""
    d = tmp_path_factory.mktemp("w1")
    made = {}

    def reference(command: list, name: str) -> Path:
        if name not in made:
            rogctl(*command, *RUNS["w1"], "--out", d / name)
            made[name] = d / name
        return made[name]

    return reference


@pytest.mark.e2e
@pytest.mark.parametrize("run", ["w2", pytest.param("ray", marks=needs_ray)])
def test_evaluate_writes_the_same_data_on_every_backend(run, in_process, tmp_path):
    reference = in_process(EVALUATE, "eval.parquet")
    rogctl(*EVALUATE, *RUNS[run], "--out", tmp_path / "eval.parquet")
    for table in ("eval", "eval.events", "eval.frames"):
        assert data_bytes(reference.with_name(f"{table}.parquet")) == data_bytes(tmp_path / f"{table}.parquet"), table
    assert pq.read_table(tmp_path / "eval.parquet").num_rows == 2
    assert not list(tmp_path.glob("*.parts"))


@pytest.mark.e2e
@pytest.mark.parametrize("run", ["w2", pytest.param("ray", marks=needs_ray)])
def test_collect_writes_the_same_data_on_every_backend(run, in_process, tmp_path):
    reference = in_process(COLLECT, "samples.parquet")
    rogctl(*COLLECT, *RUNS[run], "--out", tmp_path / "samples.parquet")
    assert data_bytes(reference) == data_bytes(tmp_path / "samples.parquet")
    assert pq.read_table(tmp_path / "samples.parquet").num_rows > 100


@dataclass(frozen=True)
class WorkerState:
    """A picklable task: (allocator tuned before the route, niceness, route stages warmed up before the
    route) of the process running it."""

    def __call__(self, x: int) -> tuple[bool, int, bool]:
        from rogctl.core import allocator

        return allocator._tuned is True, os.nice(0), "rogctl.core.warmup" in sys.modules


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
@pytest.mark.parametrize("backend,workers", BACKENDS)
def test_every_route_runs_tuned_warm_and_at_the_parents_priority(backend, workers, ray_sees_tests):
    """Routes run with the tuned allocator wherever they run; in a worker process — forked from the warm
    forkserver, or a Ray worker warmed up before the routes are handed out — with the route stages
    already warmed up; and a Ray instance rogctl starts runs its workers at this process's priority
    (Ray's own default is niceness 15)."""
    from rogctl.core.allocator import tune_malloc

    assert tune_malloc() and tune_malloc()  # glibc takes the thresholds; a second call changes nothing
    results, failures = fan_out(WorkerState(), range(3), workers, backend)
    warm = "rogctl.core.warmup" in sys.modules if workers == 1 else True  # in this process: as it is
    assert failures == [] and results == {str(x): (True, os.nice(0), warm) for x in range(3)}
