"""What every command shares: the rich consoles, user errors (one line, exit code 2), profile loading."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, ProgressColumn, TextColumn, TimeElapsedColumn

console = Console()
err_console = Console(stderr=True)


class UserError(Exception):
    """A user mistake: printed as one line, exit code 2, no traceback."""


#: What ``rogctl`` says after Ctrl-C (``rogctl/cli.py``, after ``rogctl: ``): true of every command
#: (outputs are written atomically), until a command that knows more says so (:func:`on_interrupt`).
_interrupt_note = ["interrupted; nothing was left half-written"]


def on_interrupt(note: str | Callable[[], str]) -> None:
    """Say ``note`` (that it was interrupted and what that leaves behind) if this command is interrupted;
    a callable is asked then, for a note that depends on how far the command got."""
    _interrupt_note[0] = note


def interrupt_note() -> str:
    note = _interrupt_note[0]
    return note() if callable(note) else note


def user_error_types() -> tuple[type[BaseException], ...]:
    """Exceptions that mean "the user asked for something wrong", from every layer."""
    from rogctl.core.dataset import ArtifactError
    from rogctl.core.driver import UnknownDriver
    from rogctl.core.parallel import BackendError
    from rogctl.core.sim.scenarios import UnknownName
    from rogctl.profiles import UnknownProfile

    types: list[type[BaseException]] = [UserError, ArtifactError, UnknownName, UnknownProfile, UnknownDriver, BackendError]
    try:
        from rogctl.core.policy.checkpoint import CheckpointError

        types.append(CheckpointError)
    except ImportError:  # the student package is optional for the sim-only commands
        pass
    return tuple(types)


def report_user_error(exc: BaseException) -> None:
    from rich.markup import escape

    message = " ".join(str(exc).split())  # always one line
    # escape: a message is plain text; "[ray]" or a "[0, 1]" list is not rich markup
    err_console.print(f"[bold red]rogctl: error:[/] {escape(message)}", highlight=False, soft_wrap=True)


def load_profile_or_fail(name: str) -> dict:
    """The profile, or a UserError when its TOML is broken or a value a command reads is missing or
    wrong (:func:`~rogctl.profiles.profile_problems`): a KeyError or ValueError deep inside a stage
    would be a traceback."""
    import tomllib

    from rogctl.profiles import load_profile, profile_problems

    try:
        prof = load_profile(name)
    except tomllib.TOMLDecodeError as err:
        raise UserError(f"{name}: not a valid TOML profile ({err})") from None
    problems = profile_problems(prof)
    if problems:
        raise UserError(f"profile {name}: {'; '.join(problems)} (see rogctl/profiles/quick.toml)")
    return prof


def world_config(prof: dict):
    """The :class:`~rogctl.core.sim.world.WorldConfig` of a checked profile: its ``[world]`` ego noise and,
    where given, the ego model's ``throttle_accel`` [m/s²] and ``drag`` [1/s] (DESIGN §4's documented
    deviation from World on Rails; the experts' rollouts use the world's ego model)."""
    from dataclasses import replace

    from rogctl.core.kinematics import EGO_PARAMS
    from rogctl.core.sim.world import WorldConfig

    world = prof["world"]
    ego = replace(EGO_PARAMS, **{key: float(world[key]) for key in ("throttle_accel", "drag") if key in world})
    return WorldConfig(ego_noise=float(world["ego_noise"]), ego=ego)


def refuse_nonfinite_features(df, source: str) -> None:
    """Refuse ``samples`` rows with NaN/inf in ``obs``, ``geo`` or ``temp`` where they enter a stage,
    before they reach a training set."""
    import polars as pl

    if df.height == 0:
        return
    bad = df.select(pl.sum_horizontal(*[pl.col(c).list.eval(~pl.element().is_finite()).list.any().fill_null(False) for c in ("obs", "geo", "temp")]) > 0).to_series().sum()
    if bad:
        raise UserError(f"{source}: {bad} of {df.height} samples have NaN/inf features or labels; fix the collection that wrote them")


def refuse_overwrite(path: Path, force: bool, option: str = "--out", suffix: str | None = None) -> None:
    """Nothing a user produced is silently overwritten: an existing output needs ``--force``. And an
    output that cannot be written is refused now, not after the stage's work: its nearest existing
    folder must be a folder this process can create a file in (tried with a temporary file). With
    ``suffix`` (``.parquet``), a path of another kind is refused too (a Parquet file named ``x.csv``)."""
    import tempfile

    if suffix is not None and path.suffix != suffix:
        raise UserError(f"{option} {path}: expected a {suffix} file")
    folder = path.parent
    try:  # stat calls raise where a folder on the way cannot be searched (EACCES)
        if path.is_dir():
            raise UserError(f"{option} {path}: is a folder; expected a file path")
        if path.exists() and not force:
            raise UserError(f"{path} exists; pass --force to overwrite it (or choose another {option})")
        folder = path.absolute().parent
        while not folder.exists():
            folder = folder.parent
        if not folder.is_dir():
            raise UserError(f"{option} {path}: {folder} is a file, not a folder")
        tempfile.TemporaryFile(dir=folder).close()
    except OSError as exc:
        raise UserError(f"{option} {path}: cannot write in {folder} ({exc.strerror or exc})") from None


def prepare_stage_output(out: Path, force: bool, tables: tuple[str, ...] = ()) -> None:
    """A route stage's ``--out`` (its main file; ``tables``: the sibling tables beside it).

    ``--force`` removes the old artifact and any shards now, so that a forced run that is interrupted
    resumes like any other on a plain rerun. Without it an existing artifact is refused — after
    removing shards left beside it: the main file is written last, so they are what the finished run's
    interrupted clean-up left, and nothing else reads them."""
    from rogctl.core.dataset import ShardStore, sibling_path

    refuse_overwrite(out, True, suffix=".parquet")  # a path of the right kind that can be written
    store = ShardStore(out)
    if force:
        for path in (*(sibling_path(out, t) for t in tables), out):
            path.unlink(missing_ok=True)
        store.remove()
    elif out.exists():
        left = store.exists()
        if left:
            store.remove()
        note = f" (its run finished; the shards its clean-up left, {store.parts_dir.name}/, were removed)" if left else ""
        raise UserError(f"{out} exists{note}; pass --force to overwrite it (or choose another --out)")


def titled_table(title: str):
    """A rich ``Table`` at least as wide as its title: rich wraps a title to the table's width, and a
    narrow summary (three columns of numbers) otherwise split its title over two lines."""
    from rich.table import Table

    return Table(title=title, min_width=len(title))


def print_failed_routes(failures) -> None:
    """The table of routes whose task raised (``parallel.TaskFailure``s); a rerun retries only these."""
    from rich.markup import escape

    table = titled_table(f"{len(failures)} route(s) failed (rerun to retry only these)")
    table.add_column("route")
    table.add_column("error")
    for f in failures:
        table.add_row(escape(f.key), escape(f.error))
    err_console.print(table)


def start_route_workers(workers: int | None, backend: str) -> None:
    """Start the process pool's forkserver (core/parallel.py) first thing in a route-stage command: its
    warm-up (:mod:`rogctl.core.warmup`, 3.5–5 s of CPU here) then runs while the command imports, checks
    its inputs and estimates the routes' costs, and every worker forks from it warm."""
    from rogctl.core.parallel import start_worker_server_for

    on_interrupt("interrupted; finished routes are kept and a rerun resumes")
    start_worker_server_for(backend, workers)


BackendOption = typer.Option("local", "--backend", help="local (process pool of --workers) or ray (needs the rogctl\\[ray] extra).")
AddressOption = typer.Option(None, "--address", help="Ray cluster address for --backend ray (default: start a local Ray instance of --workers CPUs; a cluster of yours runs routes at full speed when started with RAY_worker_niceness=0).")


#: Where stderr is no terminal (``make demo > log``, CI), how often a progress bar prints its line [s].
LOG_EVERY_S = 30.0


class _LoggedProgress(Progress):
    """rich draws nothing on a console that is no terminal until the bar stops, so a 10-minute stage
    left a log silent for 10 minutes: this one, without rich's live display, prints the bar's line at
    most every :data:`LOG_EVERY_S` and once when the stage finishes."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, disable=True, **kwargs)
        self._printed = time.monotonic()

    def update(self, task_id, **kwargs) -> None:
        super().update(task_id, **kwargs)
        if time.monotonic() - self._printed >= LOG_EVERY_S:
            self.print_line()

    def print_line(self) -> None:
        self._printed = time.monotonic()
        self.console.print(self.make_tasks_table(self.tasks))


@contextmanager
def progress_bar(*columns: str | ProgressColumn) -> Iterator[Progress]:
    """A rich progress bar on stderr that stays when the stage finishes and vanishes when it raises,
    so that a refused run prints only its one-line error; on a log, its line every 30 s and at the end."""
    if not err_console.is_terminal:
        logged = _LoggedProgress(*columns, console=err_console)
        with logged:
            yield logged
        logged.print_line()
        return
    bar = Progress(*columns, console=err_console, transient=True)
    with bar:
        yield bar
        bar.live.transient = False


@contextmanager
def route_progress(stage: str, label: str, total: int, out: Path, unit: str, table: str) -> Iterator[Callable[[str, int], None]]:
    """A progress bar over a stage's routes with a running count of ``unit`` (samples, frames: rows of
    ``table``); routes already done in ``out``'s shards count from the start, with their rows. Yields
    ``on_route(route_id, count)``."""
    from rogctl.core.dataset import ShardStore

    store = ShardStore(out)
    columns = (TextColumn(f"[bold]{stage}[/] {{task.description}}"), BarColumn(), MofNCompleteColumn(), TextColumn(f"{{task.fields[n]}} {unit}"), TimeElapsedColumn())
    with progress_bar(*columns) as bar:
        n = [len(store.done_column(table, "route_id"))]
        task = bar.add_task(label, total=total, n=n[0])
        bar.update(task, advance=len(store.done_routes()))

        def on_route(route_id: str, count: int) -> None:
            n[0] += count
            bar.update(task, advance=1, n=n[0])

        yield on_route


def command_line() -> list[str]:
    return ["rogctl", *sys.argv[1:]]


ProfileOption = typer.Option("quick", "--profile", help="Profile name (quick, paper) or path to a .toml profile.")
