"""Bird's-eye picture of a scene: lanes, route, ego with its FoV cone, actors, lights, objects.

Drawn with matplotlib in highway-env's orientation (y axis pointing down), so traffic keeps to the
right as in highway-env's own viewer.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon, Wedge  # noqa: E402

from rogctl.core.geometry import box_corners  # noqa: E402
from rogctl.core.sim.actors import ActorKind  # noqa: E402
from rogctl.core.sim.fov import FOV, in_fov  # noqa: E402
from rogctl.core.sim.lanes import lane_positions  # noqa: E402
from rogctl.core.sim.traffic_lights import Signal  # noqa: E402

KIND_COLOR = {ActorKind.VEHICLE: "#4c72b0", ActorKind.STATIC: "#8c564b", ActorKind.PEDESTRIAN: "#e377c2"}
SIGNAL_COLOR = {Signal.GREEN: "#2ca02c", Signal.AMBER: "#ff9f1c", Signal.RED: "#d62728"}


def _view_box(world, ahead_m: float, behind_m: float):
    """Axis limits around the ego and the route ahead of it."""
    s = world.progress_s
    pts = world.route.window(max(0.0, s - behind_m), s + ahead_m)
    pts = np.vstack([pts, world.ego_state[None, :2]])
    lo, hi = pts.min(0) - 15.0, pts.max(0) + 15.0
    # At least a 70 m square, so junctions and roundabouts are seen whole.
    centre, half = (lo + hi) / 2, np.maximum((hi - lo) / 2, 35.0)
    return centre - half, centre + half


def draw_scene(ax, world, ahead_m: float = 90.0, behind_m: float = 25.0, title: str | None = None) -> None:
    lo, hi = _view_box(world, ahead_m, behind_m)
    # Lanes: centre dashed, borders solid.
    for lane in world.road.network.lanes_list():
        s = np.linspace(0.0, lane.length, max(2, int(lane.length / 1.0)))
        for lat, style in ((-lane.width_at(0) / 2, "-"), (lane.width_at(0) / 2, "-")):
            xy = lane_positions(lane, s, lat)
            if ((xy >= lo) & (xy <= hi)).all(1).any():
                ax.plot(xy[:, 0], xy[:, 1], style, color="#b0b0b0", lw=0.8, zorder=1)
    r = world.route.points[:: max(1, len(world.route.points) // 4000)]
    ax.plot(r[:, 0], r[:, 1], "-", color="#ffbf00", lw=2.5, alpha=0.7, zorder=2, label="route")
    # FoV cone (angles in the math frame; the inverted y axis mirrors it on screen correctly).
    ego = world.ego_state
    yaw_deg = np.degrees(ego[2])
    ax.add_patch(Wedge(ego[:2], FOV.range_m, yaw_deg - FOV.fov_deg / 2, yaw_deg + FOV.fov_deg / 2, color="#2ca02c", alpha=0.10, zorder=2, label="student FoV (110°, 50 m)"))
    actors = world.actors()
    visible = in_fov(ego[:3], actors.boxes)
    for i in range(len(actors)):
        kind = ActorKind(int(actors.kind[i]))
        corners = box_corners(actors.boxes[i])
        ax.add_patch(Polygon(corners, closed=True, facecolor=KIND_COLOR[kind], edgecolor="black" if visible[i] else "none", lw=1.0, alpha=0.9 if visible[i] else 0.45, zorder=3))
    ax.add_patch(Polygon(box_corners(world.ego_box), closed=True, facecolor="#2ca02c", edgecolor="black", lw=1.2, zorder=4, label="ego"))
    for light in world.lights:
        ax.plot(*light.position, "o", ms=7, color=SIGNAL_COLOR[light.state], mec="black", zorder=5)
    # Legend proxies for actor kinds and signals.
    for kind, color in KIND_COLOR.items():
        ax.plot([], [], "s", color=color, label=kind.name.lower())
    if world.lights:
        ax.plot([], [], "o", color="#777777", mec="black", label="traffic light (state colour)")
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(hi[1], lo[1])  # y down, as highway-env draws it
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    m = world.meta
    ax.set_title(title or f"{m.scenario} · variant {m.variant} · seed {m.seed} · frame {world.frame}")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, framealpha=0.9)


def render_scene(world, out: Path, ahead_m: float = 90.0) -> Path:
    """Write a PNG of the world's current frame to ``out`` (atomically) and return the path."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(10, 6), dpi=110)
    draw_scene(ax, world, ahead_m)
    fig.tight_layout()
    tmp = out.with_name(out.name + ".tmp.png")
    fig.savefig(tmp)
    plt.close(fig)
    tmp.replace(out)
    return out
