"""`rogctl scenarios`: the scenario catalogue, variants and benchmarks; `--benchmark` lists its routes."""

from __future__ import annotations

import typer

from rogctl.commands._common import ProfileOption, console, load_profile_or_fail, titled_table


def scenarios(
    benchmark: str = typer.Option(None, "--benchmark", help="List this benchmark's routes: train, id, long or ood."),
    profile: str = ProfileOption,
) -> None:
    """List scenario types and benchmarks, or one benchmark's routes."""
    from rogctl.core.sim.benchmarks import BENCHMARKS, benchmark_routes, build_route_world
    from rogctl.core.sim.scenarios import COMPOSITE_TYPES, SCENARIO_TYPES, VARIANTS, UnknownName

    prof = load_profile_or_fail(profile)
    if benchmark is None:
        table = titled_table("Scenario types")
        for col in ("type", "ability", "situation"):
            table.add_column(col)
        for t in [*SCENARIO_TYPES.values(), *COMPOSITE_TYPES.values()]:
            table.add_row(t.name, t.ability, t.description)
        console.print(table)
        table = titled_table("Variants (OOD generalization)")
        for col in ("variant", "class"):
            table.add_column(col)
        for v in VARIANTS.values():
            table.add_row(v.name, v.ood_class)
        console.print(table)
        table = titled_table(f"Benchmarks (profile {prof['name']})")
        table.add_column("benchmark")
        table.add_column("routes", justify="right")
        for b in BENCHMARKS:
            table.add_row(b, str(len(benchmark_routes(b, prof))))
        console.print(table)
        return
    if benchmark not in BENCHMARKS:
        raise UnknownName(f"unknown benchmark '{benchmark}'; valid: {', '.join(BENCHMARKS)}")
    routes = benchmark_routes(benchmark, prof)
    table = titled_table(f"{benchmark} benchmark, profile {prof['name']}: {len(routes)} routes")
    # The id is what a user copies (--event, a shard's name): never cut or wrapped. It names the type,
    # the variant and the seed already (benchmark/[split/]type/[variant/]seed), so they get no columns.
    table.add_column("route id", no_wrap=True)
    table.add_column("length \\[m]", justify="right")
    table.add_column("ability")
    for spec in routes:
        world = build_route_world(spec)
        table.add_row(spec.route_id, f"{world.route.length_m:.0f}", spec.ability)
    console.print(table)


def register(app: typer.Typer) -> None:
    app.command("scenarios")(scenarios)
