"""The rogctl command line: one typer app, one command per module in ``rogctl/commands``."""

from __future__ import annotations

import atexit
import sys
import threading

import typer

from rogctl import __version__
from rogctl.commands import render, scenarios
from rogctl.core.allocator import tune_malloc
from rogctl.core.process_exit import exit_now

app = typer.Typer(
    name="rogctl",
    help="Rollout-guided DAgger post-training for end-to-end driving, on highway-env.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        print(f"rogctl {__version__}")
        raise typer.Exit()


@app.callback()
def root(version: bool = typer.Option(False, "--version", is_eager=True, callback=_version, help="Print the version and exit.")) -> None:
    """rogctl: collect, post-train, evaluate and report RoG-DAgger on highway-env."""
    tune_malloc()


for module in (scenarios, render):
    module.register(app)

for name in ("evaluate", "collect", "finetune", "diagnose", "filter", "mix", "report"):
    try:
        module = __import__(f"rogctl.commands.{name}", fromlist=["register"])
    except ModuleNotFoundError as exc:  # a stage not built yet (or its optional deps missing)
        if exc.name != f"rogctl.commands.{name}":
            raise
        continue
    module.register(app)


def main(argv: list[str] | None = None) -> None:
    """Entry point: user mistakes print one line and exit 2; everything else propagates."""
    from rogctl.commands._common import interrupt_note, report_user_error, user_error_types

    try:  # typer ≥ 0.25 vendors click; older releases depend on it
        from typer._click.exceptions import NoArgsIsHelpError, UsageError
        from typer.exceptions import Abort
    except ImportError:  # pragma: no cover
        from click.exceptions import Abort, UsageError

        NoArgsIsHelpError = ()  # type: ignore[assignment]

    try:
        result = app(args=argv, standalone_mode=False)
    except NoArgsIsHelpError:
        app(args=["--help"], standalone_mode=False)
        return
    except UsageError as exc:
        report_user_error(exc.format_message())
        sys.exit(2)
    except user_error_types() as exc:
        report_user_error(exc)
        sys.exit(2)
    except (Abort, KeyboardInterrupt):
        result = 130
    if result == 130:  # typer returns Ctrl-C as exit code 130 in non-standalone mode
        print(f"rogctl: {interrupt_note()}", file=sys.stderr)
    if isinstance(result, int) and result:
        sys.exit(result)


def run() -> None:
    """What the ``rogctl`` command runs (``rogctl/__main__.py``; also ``python -m rogctl.cli``): :func:`main`,
    then exit without Python's teardown of the interpreter.

    That teardown frees every module a stage imported, one object at a time, after its work is
    written: 0.3–1 s here once pandas (which pyarrow imports), highway-env, numba and scipy are in —
    a second on every command, 4 % of a quick evaluate. The exit handlers still run first (logging's
    flush, multiprocessing's, Ray's), and the standard streams are flushed; while a non-daemon thread
    still runs, the plain exit, which waits for it, is taken instead."""
    try:
        main()
        code = 0
    except SystemExit as exc:
        code = exc.code
    others = [t for t in threading.enumerate() if t is not threading.main_thread() and not t.daemon and t.is_alive()]
    if others:
        sys.exit(code)
    if code is None:
        code = 0
    elif not isinstance(code, int):  # sys.exit("message"): printed, status 1, as Python does
        print(code, file=sys.stderr)
        code = 1
    atexit._run_exitfuncs()
    exit_now(code)


if __name__ == "__main__":
    run()
