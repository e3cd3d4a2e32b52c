"""Benchmarks: fixed lists of routes (scenario type, variant, seed) sized by a profile (DESIGN §3).

``train`` (LB2 training routes' role), ``id`` (Bench2Drive's), ``long`` (Longest6 v2's) and ``ood``
(Fail2Drive's: a base split and a generalization split of shifted variants). Seed ranges are disjoint
across benchmarks, so no evaluation route is ever a training route.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from rogctl.core.sim.scenarios import COMPOSITE_TYPES, SCENARIO_TYPES, VARIANTS, UnknownName

BENCHMARKS = ("train", "id", "long", "ood")

# The shifted variants that make sense for each scenario type (OOD generalization split).
OOD_VARIANTS: dict[str, tuple[str, ...]] = {
    "highway_dense": ("dense", "aggressive", "narrow"),
    "hard_brake": ("aggressive", "dense"),
    "cut_in": ("aggressive", "narrow"),
    "merge_slow_traffic": ("dense", "aggressive"),
    "junction_turn": ("dense", "aggressive"),
    "signalized_junction": ("dense", "narrow"),
    "obstacle_in_lane": ("blocked", "unusual_side", "large_object", "box"),
    "crossing_object": ("large_object", "narrow"),
    "roundabout": ("dense", "aggressive"),
}


@dataclass(frozen=True)
class RouteSpec:
    """One benchmark route. ``split`` is 'base' or 'generalization' on ``ood``, else the benchmark."""

    route_id: str
    benchmark: str
    split: str
    scenario: str
    variant: str
    seed: int
    ability: str
    ood_class: str
    events: int = 0  # chained events (long routes only)

    def to_dict(self) -> dict:
        return asdict(self)


def benchmark_routes(benchmark: str, profile: dict) -> list[RouteSpec]:
    """The route list of ``benchmark`` under ``profile`` (a loaded profile dict). Deterministic."""
    if benchmark not in BENCHMARKS:
        raise UnknownName(f"unknown benchmark '{benchmark}'; valid: {', '.join(BENCHMARKS)}")
    cfg = profile["benchmarks"][benchmark]
    base = int(cfg["seed_base"])
    routes: list[RouteSpec] = []
    # An optional `types` list narrows a benchmark to some scenario types (tiny test profiles); the
    # seeds stay those of the full list, so a narrowed route is the same route.
    types = cfg.get("types")
    chosen_types = [(t, st) for t, st in enumerate(SCENARIO_TYPES.values()) if types is None or st.name in types]
    if benchmark in ("train", "id"):
        for t, st in chosen_types:
            for k in range(int(cfg["routes_per_type"])):
                seed = base + 1000 * t + k
                routes.append(RouteSpec(f"{benchmark}/{st.name}/{seed}", benchmark, benchmark, st.name, "base", seed, st.ability, "base"))
    elif benchmark == "long":
        st = COMPOSITE_TYPES["long_route"]
        for k in range(int(cfg["routes"])):
            seed = base + k
            routes.append(RouteSpec(f"long/{st.name}/{seed}", "long", "long", st.name, "base", seed, st.ability, "base", int(cfg["events"])))
    else:
        rng = np.random.default_rng(base)
        for t, st in chosen_types:
            for k in range(int(cfg["base_routes_per_type"])):
                seed = base + 1000 * t + k
                routes.append(RouteSpec(f"ood/base/{st.name}/{seed}", "ood", "base", st.name, "base", seed, st.ability, "base"))
            variants = list(OOD_VARIANTS[st.name])
            chosen = rng.permutation(len(variants))[: int(cfg["max_variants_per_type"])]
            for j in sorted(chosen.tolist()):
                name = variants[j]
                for k in range(int(cfg["generalization_routes_per_variant"])):
                    seed = base + 1000 * t + 500 + 10 * j + k
                    routes.append(RouteSpec(f"ood/gen/{st.name}/{name}/{seed}", "ood", "generalization", st.name, name, seed, st.ability, VARIANTS[name].ood_class))
    return routes


def dagger_routes(benchmark: str, profile: dict) -> list[RouteSpec]:
    """The routes DAgger collection and the diagnostic drive: the benchmark's routes, limited to the
    first ``collect.dagger_routes_per_type`` of each scenario type when the profile sets it (student
    runs cost more per route than expert runs, so the quick profile uses fewer of them)."""
    routes = benchmark_routes(benchmark, profile)
    limit = profile.get("collect", {}).get("dagger_routes_per_type")
    if limit is None:
        return routes
    seen: dict[str, int] = {}
    kept = []
    for r in routes:
        seen[r.scenario] = seen.get(r.scenario, 0) + 1
        if seen[r.scenario] <= int(limit):
            kept.append(r)
    return kept


def route_budget_s(spec: RouteSpec, config=None) -> float:
    """The route's time budget [s] (the most simulated time it can take): a stage's estimate of what a
    route costs, to hand the longest out first. Builds the scene (10–150 ms), never steps it."""
    return float(build_route_world(spec, config).time_budget_s)


def build_route_world(spec: RouteSpec, config=None):
    """The World of one benchmark route."""
    from rogctl.core.sim.scenarios import build_scenario
    from rogctl.core.sim.world import WorldConfig

    kwargs = {"events": spec.events} if spec.events else {}
    return build_scenario(spec.scenario, spec.seed, spec.variant, spec.route_id, config or WorldConfig(), **kwargs)
