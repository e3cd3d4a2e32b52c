"""What every command shares: the rich consoles, user errors (one line, exit code 2), profile loading."""

from __future__ import annotations

import sys
from pathlib import Path

import typer
from rich.console import Console

console = Console()
err_console = Console(stderr=True)


class UserError(Exception):
    """A user mistake: printed as one line, exit code 2, no traceback."""


def user_error_types() -> tuple[type[BaseException], ...]:
    """Exceptions that mean "the user asked for something wrong", from every layer."""
    from rogctl.core.dataset import ArtifactError
    from rogctl.core.sim.scenarios import UnknownName
    from rogctl.profiles import UnknownProfile

    types: list[type[BaseException]] = [UserError, ArtifactError, UnknownName, UnknownProfile]
    try:
        from rogctl.core.policy.checkpoint import CheckpointError

        types.append(CheckpointError)
    except ImportError:  # the student package is optional for the sim-only commands
        pass
    return tuple(types)


def report_user_error(exc: BaseException) -> None:
    message = " ".join(str(exc).split())  # always one line
    err_console.print(f"[bold red]rogctl: error:[/] {message}", highlight=False, soft_wrap=True)


def load_profile_or_fail(name: str) -> dict:
    from rogctl.profiles import load_profile

    return load_profile(name)


def refuse_overwrite(path: Path, force: bool, option: str = "--out") -> None:
    """Nothing a user produced is silently overwritten: an existing output needs ``--force``."""
    if path.exists() and not force:
        raise UserError(f"{path} exists; pass --force to overwrite it (or choose another {option})")


def command_line() -> list[str]:
    return ["rogctl", *sys.argv[1:]]


ProfileOption = typer.Option("quick", "--profile", help="Profile name (quick, paper) or path to a .toml profile.")
