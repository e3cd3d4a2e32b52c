"""Profiles: route counts, seeds, epochs (``quick.toml``, ``paper.toml``); ``--profile`` on every command."""

from __future__ import annotations

import math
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


#: What the commands read from a profile: ``(table, key) → (type, lowest value)``, the table dotted
#: (``benchmarks.id``). Integers are counts, seeds and frame caps. Optional keys are checked where given.
POSITIVE = 1e-300  # a learning rate: above 0
SCHEMA: dict[tuple[str, str], tuple[type, float]] = {
    ("benchmarks.train", "routes_per_type"): (int, 1),
    ("benchmarks.train", "seed_base"): (int, 0),
    ("benchmarks.id", "routes_per_type"): (int, 1),
    ("benchmarks.id", "seed_base"): (int, 0),
    ("benchmarks.long", "routes"): (int, 1),
    ("benchmarks.long", "seed_base"): (int, 0),
    ("benchmarks.long", "events"): (int, 1),
    ("benchmarks.ood", "base_routes_per_type"): (int, 0),
    ("benchmarks.ood", "generalization_routes_per_variant"): (int, 0),
    ("benchmarks.ood", "max_variants_per_type"): (int, 0),
    ("benchmarks.ood", "seed_base"): (int, 0),
    ("collect", "pretrain_every"): (int, 1),
    ("collect", "max_frames"): (int, 1),
    ("finetune", "pretrain_epochs"): (int, 1),
    ("finetune", "pretrain_lr"): (float, POSITIVE),
    ("finetune", "pretrain_batch"): (int, 1),
    ("world", "ego_noise"): (float, 0.0),
}
OPTIONAL = {("collect", "dagger_routes_per_type"): (int, 1), ("world", "throttle_accel"): (float, POSITIVE), ("world", "drag"): (float, 0.0)}


def profile_problems(profile: dict) -> list[str]:
    """What is missing or wrong in a loaded profile, one phrase each (empty: it is fine): every key of
    :data:`SCHEMA` present with a number of its type at or above its lowest value, the optional ones
    where given, and a benchmark's optional ``types`` a list of scenario type names."""
    from rogctl.core.sim.scenarios import SCENARIO_TYPES

    problems = [f"lacks {key}" for key in ("name", "benchmarks") if key not in profile]

    def table(name: str):
        node = profile
        for part in name.split("."):
            node = node.get(part) if isinstance(node, dict) else None
        return node if isinstance(node, dict) else None

    for ((name, key), (kind, minimum)), optional in [(item, False) for item in SCHEMA.items()] + [(item, True) for item in OPTIONAL.items()]:
        given = table(name)
        if given is None or key not in given:
            if not optional:
                problems.append(f"lacks {name}.{key}")
            continue
        value = given[key]
        number = isinstance(value, (int, float)) and not isinstance(value, bool) and (kind is float or isinstance(value, int))
        if not number or not math.isfinite(value) or value < minimum:  # TOML has nan and inf
            what = "an integer" if kind is int else "a number"
            bound = "above 0" if minimum == POSITIVE else f"at least {minimum:g}"
            problems.append(f"{name}.{key} = {value!r}: expected {what} {bound}")
    for bench in ("train", "id", "long", "ood"):
        types = (table(f"benchmarks.{bench}") or {}).get("types")
        if types is not None and (not isinstance(types, list) or not types or any(not isinstance(t, str) or t not in SCENARIO_TYPES for t in types)):
            problems.append(f"benchmarks.{bench}.types = {types!r}: expected a list of scenario types ({', '.join(SCENARIO_TYPES)})")
    return problems
