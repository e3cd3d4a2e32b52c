"""Profiles: route counts, seeds, epochs (``quick.toml``, ``paper.toml``); ``--profile`` on every command."""

from __future__ import annotations

import tomllib
from pathlib import Path

PROFILE_DIR = Path(__file__).parent


class UnknownProfile(ValueError):
    pass


def profile_names() -> list[str]:
    return sorted(p.stem for p in PROFILE_DIR.glob("*.toml"))


def load_profile(name_or_path: str) -> dict:
    """A profile by name (``quick``, ``paper``) or by path to a TOML file of the same layout."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = PROFILE_DIR / f"{name_or_path}.toml"
    if not path.is_file():
        raise UnknownProfile(f"unknown profile '{name_or_path}'; valid: {', '.join(profile_names())} or a path to a .toml file")
    with path.open("rb") as f:
        return tomllib.load(f)
