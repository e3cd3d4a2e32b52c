"""`rogctl render`: a bird's-eye PNG of one scene."""

from __future__ import annotations

from pathlib import Path

import typer

from rogctl.commands._common import UserError, console, refuse_overwrite


def render(
    scenario: str = typer.Option(..., "--scenario", help="Scenario type (see `rogctl scenarios`)."),
    seed: int = typer.Option(0, "--seed", min=0, max=2**63 - 1, help="Scene seed."),
    out: Path = typer.Option(..., "--out", help="Output PNG file."),
    variant: str = typer.Option("base", "--variant", help="Scenario variant."),
    frames: int = typer.Option(0, "--frames", min=0, max=2000, help="Let the traffic run this many frames first (the ego holds its speed)."),
    force: bool = typer.Option(False, "--force", help="Overwrite an existing picture."),
) -> None:
    """Draw lanes, route, the ego with its 110° FoV cone, actors, traffic lights and objects."""
    from rogctl.core.sim.render import render_scene
    from rogctl.core.sim.scenarios import build_scenario

    if out.suffix.lower() != ".png":
        raise UserError(f"--out {out}: expected a .png file")
    refuse_overwrite(out, force)
    world = build_scenario(scenario, seed, variant)
    for _ in range(frames):
        if world.done:
            break
        world.step(_hold_speed(world))
    render_scene(world, out)
    console.print(f"wrote {out}")


def _hold_speed(world):
    """Throttle that roughly balances drag, straight ahead: a neutral ego for previews."""
    import numpy as np

    v = world.ego_state[3]
    return np.array([min(1.0, world.config.ego.drag * v / world.config.ego.throttle_accel), 0.0, 0.0])


def register(app: typer.Typer) -> None:
    app.command("render")(render)
