"""Resume and faults (DESIGN §1, §12): a run killed at any point and started again ends with the artifact
of an uninterrupted run; a route that raises is named, the others are kept, and a rerun retries only it;
a half-written shard is never taken as complete."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from rogctl.cli import main
from rogctl.core import evaluate as evaluate_module
from rogctl.core.dataset import ArtifactError, ShardStore, build_provenance, read_table, write_table
from test_parallel import data_bytes

TINY = str(Path(__file__).parent / "data" / "tiny.toml")
EVALUATE = ["evaluate", "--driver", "pdm_lite", "--benchmark", "id", "--profile", TINY]
TABLES = ("", ".events", ".frames")  # eval.parquet and its siblings
ROUTE_IDS = ["id/cut_in/2000", "id/crossing_object/7000"]  # the tiny id benchmark, in order


def run_cli(args, capsys=None) -> int:
    try:
        main([str(a) for a in args])
        return 0
    except SystemExit as exc:
        return exc.code or 0


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("reference") / "eval.parquet"
    assert run_cli([*EVALUATE, "--workers", 1, "--out", out]) == 0
    assert [r["route_id"] for r in pq.read_table(out, columns=["route_id"]).to_pylist()] == ROUTE_IDS
    return out


@pytest.fixture
def routes_run(monkeypatch) -> list[str]:
    """The route ids that ``evaluate_route`` drives in this process (``--workers 1`` runs in-process)."""
    ran: list[str] = []
    original = evaluate_module.evaluate_route

    def counting(spec, *args, **kwargs):
        ran.append(spec.route_id)
        return original(spec, *args, **kwargs)

    monkeypatch.setattr(evaluate_module, "evaluate_route", counting)
    return ran


def assert_same_artifact(out: Path, reference: Path) -> None:
    for table in TABLES:
        a, b = (p.with_name(p.stem + table + ".parquet") for p in (out, reference))
        assert data_bytes(a) == data_bytes(b), f"{a.name} differs from the uninterrupted run"
    assert not ShardStore(out).parts_dir.exists()


def start_and_kill(args: list, out: Path, sig: signal.Signals, cwd: Path) -> subprocess.CompletedProcess:
    """Start ``rogctl ARGS`` in a subprocess, send ``sig`` once its first route is done, wait for it."""
    # Ctrl-C must reach Python: a shell's background job would ignore SIGINT
    proc = subprocess.Popen([sys.executable, "-m", "rogctl", *map(str, args)], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    store = ShardStore(out)
    deadline = time.monotonic() + 120
    while not store.done_routes() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    return subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)


@pytest.mark.e2e
def test_sigkill_after_the_first_route_then_rerun_gives_the_uninterrupted_artifact(uninterrupted, routes_run, tmp_path):
    out = tmp_path / "eval.parquet"
    killed = start_and_kill([*EVALUATE, "--workers", 1, "--out", out], out, signal.SIGKILL, tmp_path)
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    assert not out.exists() and ShardStore(out).done_routes() == {ROUTE_IDS[0]}
    assert run_cli([*EVALUATE, "--workers", 1, "--out", out]) == 0
    assert routes_run == ROUTE_IDS[1:]  # the finished route was not driven again
    assert_same_artifact(out, uninterrupted)
    # the route finished before the kill keeps its measured seconds (from its marker)
    provenance = json.loads(pq.read_schema(out).metadata[b"rogctl.provenance"])
    assert sorted(provenance["route_wall_s"]) == sorted(ROUTE_IDS)


@pytest.mark.e2e
def test_ctrl_c_stops_a_pool_run_and_a_rerun_finishes_it(tmp_path):
    # three short routes on two workers: when the first is done, the third has only just started (the
    # next marker comes ~0.25 s later here; the stage writes its first result at once: warm_up_writes)
    short = ["evaluate", "--driver", "pdm_lite", "--benchmark", "train", "--profile", TINY, "--max-frames", 300]
    reference = tmp_path / "reference.parquet"
    assert run_cli([*short, "--workers", 1, "--out", reference]) == 0
    out = tmp_path / "eval.parquet"
    stopped = start_and_kill([*short, "--workers", 2, "--out", out], out, signal.SIGINT, tmp_path)
    assert stopped.returncode == 130 and "interrupted" in stopped.stderr and "Traceback" not in stopped.stderr
    assert not out.exists() and 1 <= len(ShardStore(out).done_routes()) < 3
    assert run_cli([*short, "--workers", 2, "--out", out]) == 0
    assert_same_artifact(out, reference)


def run_with_the_first_route_failing(out: Path, monkeypatch) -> int:
    """``rogctl evaluate`` (pdm_lite) into ``out`` with ROUTE_IDS[0] raising: ROUTE_IDS[1] ends done.
    Returns the exit code; evaluate_route is the working one again afterwards."""
    counting = evaluate_module.evaluate_route

    def broken(spec, *args, **kwargs):
        if spec.route_id == ROUTE_IDS[0]:
            raise RuntimeError("simulator exploded")
        return counting(spec, *args, **kwargs)

    monkeypatch.setattr(evaluate_module, "evaluate_route", broken)
    code = run_cli([*EVALUATE, "--workers", 1, "--out", out])
    monkeypatch.setattr(evaluate_module, "evaluate_route", counting)
    return code


@pytest.mark.e2e
def test_raising_route_is_named_the_others_kept_and_a_rerun_retries_only_it(uninterrupted, routes_run, tmp_path, monkeypatch, capsys):
    out = tmp_path / "eval.parquet"
    assert run_with_the_first_route_failing(out, monkeypatch) == 1
    err = capsys.readouterr().err
    assert "1 route(s) failed" in err and ROUTE_IDS[0] in err and "RuntimeError: simulator exploded" in err
    assert not out.exists() and ShardStore(out).done_routes() == {ROUTE_IDS[1]}

    routes_run.clear()
    assert run_cli([*EVALUATE, "--workers", 1, "--out", out]) == 0
    assert routes_run == [ROUTE_IDS[0]]
    assert_same_artifact(out, uninterrupted)


@pytest.mark.e2e
def test_a_rerun_with_other_options_refuses_the_first_runs_shards(uninterrupted, routes_run, tmp_path, monkeypatch, capsys):
    out = tmp_path / "eval.parquet"
    assert run_with_the_first_route_failing(out, monkeypatch) == 1  # pdm_lite: route 1 done, route 0 failed
    capsys.readouterr()
    routes_run.clear()

    # another driver, or another frame cap, into the same --out: pdm_lite's finished route must not
    # become part of their artifact
    other_driver = [*EVALUATE[:2], "rog", *EVALUATE[3:]]
    for args, differs in ((other_driver, "driver"), ([*EVALUATE, "--max-frames", 40], "max_frames")):
        assert run_cli([*args, "--workers", 1, "--out", out]) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
        assert f"{out}.parts" in err and f"that differ: {differs}" in err and "--force" in err
    assert routes_run == [] and not out.exists() and ShardStore(out).done_routes() == {ROUTE_IDS[1]}

    # the first run's own options resume it
    assert run_cli([*EVALUATE, "--workers", 1, "--out", out]) == 0
    assert routes_run == [ROUTE_IDS[0]]
    assert_same_artifact(out, uninterrupted)


def test_shards_are_tied_to_the_input_files_they_were_made_from(tmp_path):
    from rogctl.core.evaluate import _RouteTask
    from rogctl.core.sim.benchmarks import benchmark_routes
    from rogctl.core.sim.world import WorldConfig
    from rogctl.core.stage import run_record
    from rogctl.profiles import load_profile

    model = tmp_path / "student.pt"
    model.write_bytes(b"weights, first training")
    specs = benchmark_routes("id", load_profile(TINY))
    task = _RouteTask(str(model), 100, WorldConfig(), {})
    store = ShardStore(tmp_path / "eval.parquet")
    store.claim(run_record(task, specs, [model]))
    rows = [{"route_id": "r", "driver": "d", "frame": 0, "type": "collision_vehicle", "actor_id": None, "value": 0.0}]
    store.write_route(ROUTE_IDS[0], {"events": (rows, "eval_events")})
    store.claim(run_record(task, specs, [model]))  # the same run resumes

    model.write_bytes(b"weights, retrained")  # same path, other checkpoint
    with pytest.raises(ArtifactError, match="that differ: inputs"):
        store.claim(run_record(task, specs, [model]))
    model.write_bytes(b"weights, first training")
    with pytest.raises(ArtifactError, match="that differ: routes"):
        store.claim(run_record(task, specs[:1], [model]))
    (store.parts_dir / ShardStore.RUN_FILE).unlink()  # shards of a version that recorded nothing
    with pytest.raises(ArtifactError, match="recorded no options"):
        store.claim(run_record(task, specs, [model]))
    assert store.done_routes() == {ROUTE_IDS[0]}  # refusing never deletes a shard


@pytest.mark.e2e
def test_half_written_shards_are_redone(uninterrupted, routes_run, tmp_path):
    out = tmp_path / "eval.parquet"
    store = ShardStore(out)
    store.parts_dir.mkdir()
    # what a crash mid-write leaves: a torn shard, a temp file, and no .done marker
    store.shard_path(ROUTE_IDS[0], "routes").write_bytes(b"PAR1 torn")
    Path(str(store.shard_path(ROUTE_IDS[0], "frames")) + ".tmp").write_bytes(b"half")
    assert store.done_routes() == set()
    assert run_cli([*EVALUATE, "--workers", 1, "--out", out]) == 0
    assert routes_run == ROUTE_IDS
    assert_same_artifact(out, uninterrupted)


@pytest.mark.e2e
def test_kill_while_assembling_leaves_no_final_file_and_a_rerun_finishes(uninterrupted, routes_run, tmp_path, monkeypatch):
    out = tmp_path / "eval.parquet"
    assemble = ShardStore.assemble
    calls = []

    def dies_on_the_last_table(self, *args, **kwargs):
        calls.append(args[0])
        if len(calls) == 3:
            raise KeyboardInterrupt  # as a Ctrl-C (or a SIGKILL) between the tables would
        return assemble(self, *args, **kwargs)

    monkeypatch.setattr(ShardStore, "assemble", dies_on_the_last_table)
    assert run_cli([*EVALUATE, "--workers", 1, "--out", out]) == 130
    assert calls[-1] == "routes" and not out.exists()  # the main file comes last: no half artifact
    monkeypatch.setattr(ShardStore, "assemble", assemble)
    routes_run.clear()
    assert run_cli([*EVALUATE, "--workers", 1, "--out", out]) == 0
    assert routes_run == []  # every route was done: the rerun only assembles
    assert_same_artifact(out, uninterrupted)


def test_route_is_done_only_after_all_its_shards(tmp_path, monkeypatch):
    store = ShardStore(tmp_path / "x.parquet")
    rows = [{"route_id": "r", "driver": "d", "frame": 0, "type": "collision_vehicle", "actor_id": None, "value": 0.0}]
    tables = {"events": (rows, "eval_events"), "more": (rows, "eval_events")}
    store.write_route("r", tables)
    assert store.is_done("r")

    calls = []

    def crash_on_second(path, *args, **kwargs):
        calls.append(path)
        if len(calls) == 2:
            raise OSError("disk full")
        return write_table(path, *args, **kwargs)

    monkeypatch.setattr("rogctl.core.dataset.write_table", crash_on_second)
    with pytest.raises(OSError):
        store.write_route("r", tables)  # a rewrite that dies between its shards
    assert not store.is_done("r") and store.done_routes() == set()
    monkeypatch.undo()
    with pytest.raises(Exception, match="not complete"):
        store.assemble("events", "eval_events", build_provenance(["t"]), tmp_path / "x.parquet", ["r"])
    assert not (tmp_path / "x.parquet").exists()
    store.write_route("r", tables)
    store.assemble("events", "eval_events", build_provenance(["t"]), tmp_path / "x.parquet", ["r"])
    assert read_table(tmp_path / "x.parquet", "eval_events").num_rows == 1


def test_a_removal_killed_half_way_never_leaves_shards_a_rerun_would_read(tmp_path):
    """The shard folder is renamed aside before it is deleted: a process killed while deleting leaves
    FILE.parts.removing/, which no run reads and the next removal deletes."""
    store = ShardStore(tmp_path / "eval.parquet")
    store.claim({"run": 1})
    store.write_route("a", {"routes": ([], "eval_routes")})
    aside = store.parts_dir.with_name(store.parts_dir.name + ".removing")
    store.parts_dir.rename(aside)  # where a kill inside remove() leaves it
    assert store.done_routes() == set() and store.exists()
    store.claim({"run": 2})  # a fresh run: nothing of the half-removed one counts
    store.remove()
    assert not store.exists() and not aside.exists()


@pytest.mark.e2e
def test_shards_left_beside_a_finished_artifact_are_removed_and_the_rerun_refused(uninterrupted, tmp_path, capsys):
    """Killed after its main file was written (the last one) but before its shards were removed: the
    artifact is whole, so a plain rerun removes the shards and refuses to overwrite it."""
    out = tmp_path / "eval.parquet"
    for suffix in TABLES:
        Path(f"{out.with_suffix('')}{suffix}.parquet").write_bytes(Path(f"{uninterrupted.with_suffix('')}{suffix}.parquet").read_bytes())
    store = ShardStore(out)
    store.claim({"run": "finished"})
    store.write_route(ROUTE_IDS[0], {"routes": ([], "eval_routes")})
    capsys.readouterr()
    assert run_cli([*EVALUATE, "--workers", 1, "--out", out]) == 2
    err = capsys.readouterr().err
    assert "eval.parquet exists (its run finished; the shards its clean-up left, eval.parquet.parts/, were removed); pass --force" in err
    assert not store.exists()
    assert_same_artifact(out, uninterrupted)  # untouched


@pytest.mark.e2e
def test_a_forced_run_killed_half_way_resumes_on_a_plain_rerun(uninterrupted, routes_run, tmp_path):
    """--force removes the old artifact and shards at once, so that the forced run's finished routes
    are the only shards, and a rerun without --force resumes them (it used to refuse: the old file
    was still there)."""
    out = tmp_path / "eval.parquet"
    for suffix in TABLES:
        Path(f"{out.with_suffix('')}{suffix}.parquet").write_bytes(b"an older run's file")
    killed = start_and_kill([*EVALUATE, "--workers", 1, "--out", out, "--force"], out, signal.SIGKILL, tmp_path)
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    assert not any(Path(f"{out.with_suffix('')}{s}.parquet").exists() for s in TABLES) and ShardStore(out).done_routes() == {ROUTE_IDS[0]}
    assert run_cli([*EVALUATE, "--workers", 1, "--out", out]) == 0
    assert routes_run == ROUTE_IDS[1:]
    assert_same_artifact(out, uninterrupted)
