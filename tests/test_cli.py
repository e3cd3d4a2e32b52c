"""The command line: scenarios and render produce their outputs; user mistakes give one line, exit 2."""

import subprocess
import sys

import matplotlib.image as mpimg
import pytest

from rogctl.cli import main


def run(args, capsys):
    try:
        main(args)
        code = 0
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def test_version(capsys):
    code, out, _ = run(["--version"], capsys)
    assert code == 0 and out.startswith("rogctl ")


def test_scenarios_lists_types_and_benchmarks(capsys):
    code, out, _ = run(["scenarios"], capsys)
    assert code == 0
    for name in ("highway_dense", "roundabout", "signalized_junction", "train", "ood"):
        assert name in out
    lines = [line.strip() for line in out.splitlines()]
    assert "Benchmarks (profile quick)" in lines  # its title on one line (titled_table), over a 4-column table


def test_scenarios_benchmark_lists_routes(capsys):
    code, out, _ = run(["scenarios", "--benchmark", "long", "--profile", "quick"], capsys)
    assert code == 0
    assert out.count("long_route") >= 2
    lengths = [int(tok) for tok in out.split() if tok.isdigit() and int(tok) > 1000 and int(tok) < 10000]
    assert lengths, out
    assert "length [m]" in out  # the unit, not eaten as rich markup


def test_scenarios_prints_every_route_id_whole_in_80_columns(capsys, monkeypatch):
    """The route id is what a user copies (report --event, a shard's name): never cut or wrapped."""
    from rogctl.core.sim.benchmarks import benchmark_routes
    from rogctl.profiles import load_profile

    monkeypatch.setenv("COLUMNS", "80")
    code, out, _ = run(["scenarios", "--benchmark", "ood", "--profile", "quick"], capsys)
    assert code == 0
    for spec in benchmark_routes("ood", load_profile("quick")):
        assert spec.route_id in out


def test_render_writes_a_picture(tmp_path, capsys):
    out_png = tmp_path / "scene.png"
    code, _, _ = run(["render", "--scenario", "signalized_junction", "--seed", "1", "--out", str(out_png)], capsys)
    assert code == 0
    img = mpimg.imread(out_png)
    assert img.shape[0] > 400 and img.shape[1] > 600
    assert img[..., :3].std() > 0.05  # not a blank canvas
    assert not list(tmp_path.glob("*.tmp*"))


@pytest.mark.parametrize(
    "args,needle",
    [
        (["render", "--scenario", "nope", "--out", "x.png"], "valid: highway_dense"),
        (["scenarios", "--benchmark", "nope"], "valid: train, id, long, ood"),
        (["scenarios", "--profile", "nope"], "valid: paper, quick"),
        (["render", "--scenario", "cut_in", "--variant", "weird", "--out", "x.png"], "valid: base"),
        (["render", "--scenario", "cut_in", "--frames", "-3", "--out", "x.png"], "--frames"),
        (["scenarios", "--no-such-option"], "No such option"),
    ],
)
def test_user_mistakes_exit_2_with_one_line(args, needle, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(args, capsys)
    assert code == 2
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and needle in lines[0], err
    assert "Traceback" not in err + out
    assert not (tmp_path / "x.png").exists()


def test_console_script_entry_point(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "rogctl", "scenarios", "--benchmark", "idx"], capture_output=True, text=True)
    assert proc.returncode == 2 and "unknown benchmark 'idx'" in proc.stderr


_CONSOLE_SCRIPT = """
import sys
from rogctl.__main__ import main  # the first lines of the script pip writes for the rogctl command


class LoadedInWorker:  # a task: whether the process that runs it has imported the CLI (typer)
    def __call__(self, x):
        return "typer" in sys.modules


if __name__ == "__main__":
    from rogctl.core.parallel import run_tasks
    out = {}
    run_tasks(LoadedInWorker(), range(2), key=str, on_result=out.__setitem__, workers=2)
    print(sorted(set(out.values())), "typer" in sys.modules)
"""


def test_pool_workers_of_the_rogctl_command_do_not_import_the_cli(tmp_path):
    """A pool worker runs its parent's main script again before its first task; the rogctl script's
    module (rogctl/__main__.py) imports the CLI only when called, so its workers skip typer and rich."""
    script = tmp_path / "rogctl_script.py"
    script.write_text(_CONSOLE_SCRIPT)
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["[False]", "False"]
    version = subprocess.run([sys.executable, "-m", "rogctl", "--version"], capture_output=True, text=True, timeout=60)
    assert version.returncode == 0 and version.stdout.startswith("rogctl ")


@pytest.mark.parametrize(
    "argv,starts",
    [
        (["evaluate", "--driver", "rog"], True),  # default: all (here 2) cores
        (["collect", "--trigger", "infraction", "--workers", "2"], True),
        (["diagnose", "--backend=local", "--workers=2"], True),
        (["evaluate", "--workers", "1"], False),
        (["evaluate", "--workers=1"], False),
        (["collect", "--backend", "ray"], False),
        (["evaluate", "--workers", "0"], False),  # refused by the command itself
        (["evaluate", "--workers", "two"], False),
        (["evaluate", "--help"], False),
        (["report", "--workers", "2"], False),  # not a route stage
        ([], False),
    ],
)
def test_the_rogctl_script_starts_the_pools_forkserver_before_the_cli_only_for_a_pooled_stage(argv, starts, monkeypatch):
    """``rogctl/__main__.py`` reads ``--workers`` and ``--backend`` itself to start the forkserver's warm-up
    before typer is imported; it must start it exactly when the command's own check would
    (``start_route_workers``, here with 2 cores)."""
    import rogctl.__main__ as script
    from rogctl.core import parallel

    started = []
    monkeypatch.setattr(parallel, "start_worker_server", lambda: started.append(True))
    monkeypatch.setattr(parallel, "default_workers", lambda: 2)
    script.start_route_workers_early(argv)
    assert started == ([True] if starts else [])


_EXIT_PROBE = """
import atexit, sys, threading, time
from rogctl.cli import run
atexit.register(lambda: print("exit handler ran", flush=True))
if sys.argv[1] == "thread":  # a non-daemon thread still working when the command returns
    threading.Thread(target=lambda: (time.sleep(0.5), print("thread finished", flush=True))).start()
sys.argv = ["rogctl", *sys.argv[2:]]
run()
"""


@pytest.mark.parametrize(
    "args,code,needle",
    [(["--version"], 0, "rogctl "), (["scenarios", "--benchmark", "idx"], 2, "unknown benchmark 'idx'")],
)
def test_console_script_exits_with_the_commands_status_and_output_after_the_exit_handlers(args, code, needle):
    """``run`` skips the interpreter's teardown but not the exit handlers, the exit status, the
    buffered output (stdout is a pipe here), or a non-daemon thread that is still working."""
    for mode in ("plain", "thread"):
        proc = subprocess.run([sys.executable, "-c", _EXIT_PROBE, mode, *args], capture_output=True, text=True, timeout=120)
        assert proc.returncode == code, proc.stderr
        assert needle in proc.stdout + proc.stderr and "exit handler ran" in proc.stdout
        assert ("thread finished" in proc.stdout) == (mode == "thread")
        assert "Traceback" not in proc.stderr


def test_pretraining_collection_drives_the_ablated_expert_it_is_asked_for(tmp_path, capsys, monkeypatch):
    import json
    from pathlib import Path

    import pyarrow.parquet as pq

    from rogctl.core import collect as collect_module

    built = []
    original = collect_module.make_driver

    def recording(name, **options):
        driver = original(name, **options)
        built.append((name, getattr(driver, "expansion", None), getattr(driver, "fov_alignment", None)))
        return driver

    monkeypatch.setattr(collect_module, "make_driver", recording)  # --workers 1 runs the routes here
    tiny = str(Path(__file__).parent / "data" / "tiny.toml")
    out = tmp_path / "pretrain.parquet"
    code, _, err = run(["collect", "--driver", "expert", "--expert", "rog", "--no-expansion", "--profile", tiny, "--benchmark", "id",
                        "--max-frames", "6", "--workers", "1", "--out", str(out)], capsys)
    assert code == 0, err
    assert built and set(built) == {("rog", False, True)}
    provenance = json.loads(pq.read_schema(out).metadata[b"rogctl.provenance"])
    assert provenance["expert_options"] == {"expansion": False, "fov_alignment": True}


def test_evaluate_summary_fits_an_80_column_terminal(monkeypatch, tmp_path):
    from pathlib import Path

    from rich.console import Console

    from rogctl.commands import evaluate as evaluate_command

    screen = Console(width=80, record=True, color_system=None)
    monkeypatch.setattr(evaluate_command, "console", screen)
    summary = {"n_routes": 18, "ds_mean": 92.4, "ds_lo": 85.1, "ds_hi": 98.5, "sr_mean": 77.8, "sr_lo": 55.6, "sr_hi": 94.4,
               "rc_mean": 96.9, "rc_lo": 91.4, "rc_hi": 100.0}
    evaluate_command._print_summary("abl_no_solvability", "ood", summary, Path("data/eval/abl_no_solvability_ood.parquet"))
    lines = [line.strip() for line in screen.export_text().splitlines()]
    assert "abl_no_solvability on ood: 18 routes" in lines  # the title on one line, not wrapped
    assert any("95 % bootstrap CI" in line for line in lines)
    assert any(line.startswith("│    Driving score │ 92.4 │") and "[85.1, 98.5]" in line for line in lines)
    assert any("[55.6, 94.4]" in line for line in lines) and any("[91.4, 100.0]" in line for line in lines)


def test_a_progress_bar_on_a_log_prints_its_line_as_it_goes(capsys, monkeypatch):
    """On a console that is no terminal (make demo > log) rich draws a bar only when it stops; the
    bar prints its line every LOG_EVERY_S instead, so a long stage does not leave its log silent."""
    from rich.progress import MofNCompleteColumn, TextColumn

    from rogctl.commands import _common

    monkeypatch.setattr(_common, "LOG_EVERY_S", 0.0)
    with _common.progress_bar(TextColumn("[bold]stage[/]"), MofNCompleteColumn()) as bar:
        task = bar.add_task("routes", total=3)
        for _ in range(3):
            bar.update(task, advance=1)
    lines = [line.strip() for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert lines[:3] == ["stage 1/3", "stage 2/3", "stage 3/3"]
