"""The study's figures (DESIGN §10), drawn with matplotlib's Agg backend from the artifacts.

- ``ttc_shift.png`` (paper Fig. 1): nuPlan TTC ≤ 2 s, pre-training data vs the pre-trained student's
  closed-loop runs on id, as densities;
- ``scores.png``: DS and SR per driver on id (and DS on long) with 95 % bootstrap CIs;
- ``training.png``: train and validation loss of every ``models/*.log.parquet``;
- ``replan_<ID>.png`` (paper Fig. 4/6/7/8): one takeover event of a DAgger collection run — the expert's
  geometric plans of the event's frames in the ego frame of the takeover frame, and R-TTC per frame;
  ``--event ID`` draws any, the figures draw one (:func:`representative_event`).

Each ``draw_*`` function takes the artifacts and an output path and returns the path written.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import polars as pl  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from rogctl.core.report.artifacts import (  # noqa: E402
    DRIVERS,
    GROUPS,
    PRETRAIN,
    PRETRAINED,
    SAMPLE_EVENT_COLUMNS,
    SAMPLE_SUMMARY_COLUMNS,
    Artifacts,
    ReportInputError,
    collect_path,
)
from rogctl.core.report.stats import column_ci  # noqa: E402

DPI = 150
EGO_SIZE_M = (4.9, 2.1)  # length, width (DESIGN §3)
TTC_MAX_S = 2.0  # Fig. 1 range
#: Solvability-aware trigger thresholds of the paper's Tab. 7 [s].
RTTC_REPLAN_S = 1.0
RTTC_REPEATED_S = 1.5
GROUP_COLOURS = {"Privileged": "#7f7f7f", "Pre-trained only": "#1f77b4", "Post-trained": "#d62728"}


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    tmp.replace(path)
    return path


# ------------------------------------------------------------------------------------------------------
# Fig. 1
# ------------------------------------------------------------------------------------------------------
def draw_ttc_shift(art: Artifacts, path: Path) -> Path:
    art.require(PRETRAIN, "eval/pretrained_id.frames.parquet")
    sources = [
        ("Pre-training data (expert drives)", art.samples(PRETRAIN, ["route_id", "ttc"])["ttc"].to_numpy(), "#1f77b4"),
        ("Closed-loop inference (pre-trained student, id)", art.eval_frames(PRETRAINED, "id")["ttc"].to_numpy(), "#d62728"),
    ]
    bins = np.linspace(0.0, TTC_MAX_S, 21)
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for label, ttc, colour in sources:
        ttc = np.asarray(ttc, dtype=np.float64)
        critical = ttc[np.isfinite(ttc) & (ttc <= TTC_MAX_S)]
        share = 100.0 * critical.size / ttc.size if ttc.size else float("nan")
        legend = f"{label}: {critical.size:,} of {ttc.size:,} frames ({share:.1f} %)"
        if critical.size:
            # each frame weighs 1 / all frames of its source: the bars are shares of all its frames, so the
            # two sources compare by how often they are critical (frames above 2 s are cut off, not
            # renormalised away)
            weights = np.full(critical.size, 100.0 / ttc.size)
            ax.hist(critical, bins=bins, weights=weights, color=colour, alpha=0.35, label=legend)
            ax.hist(critical, bins=bins, weights=weights, color=colour, histtype="step", linewidth=1.8)
        else:
            ax.plot([], [], color=colour, label=legend + " — none")
    ax.set_xlim(0.0, TTC_MAX_S)
    ax.set_xlabel("nuPlan time-to-collision [s] (frames with TTC ≤ 2 s)")
    ax.set_ylabel(f"share of all frames [%] per {bins[1] - bins[0]:.1f} s bin")
    ax.set_title("Closed-loop inference visits lower TTCs than the pre-training data (Fig. 1)")
    ax.legend(loc="upper left", fontsize=8, title="frames with TTC ≤ 2 s", title_fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, path)


# ------------------------------------------------------------------------------------------------------
# scores
# ------------------------------------------------------------------------------------------------------
def _group_of(driver: str) -> str:
    return next(label for label, members in GROUPS if driver in members)


def draw_scores(art: Artifacts, path: Path, seed: int) -> Path:
    ids = art.evaluated("id")
    if not ids:
        raise art.missing("eval/pretrained_id.parquet")
    longs = art.evaluated("long")
    panels = [("id", "ds", "Driving score [%]", ids), ("id", "success", "Success rate [%]", ids)]
    if longs:
        panels.append(("long", "ds", "Driving score [%]", longs))
    drivers = [d for d in DRIVERS if d in ids or d in longs]
    y = np.arange(len(drivers))[::-1]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels) + 2.2, 0.42 * len(drivers) + 1.8), sharey=True, squeeze=False)
    for ax, (bench, column, xlabel, routes) in zip(axes[0], panels):
        for yi, d in zip(y, drivers):
            if d not in routes:
                ax.text(1, yi, "not evaluated", va="center", fontsize=7, color="0.5")
                continue
            e = column_ci(routes[d], column, seed)
            colour = GROUP_COLOURS[_group_of(d)]
            ax.barh(yi, e.mean, color=colour, alpha=0.35, height=0.7)
            ax.errorbar(e.mean, yi, xerr=[[e.mean - e.lo], [e.hi - e.mean]], fmt="o", color=colour, capsize=3, markersize=4)
            ax.text(e.hi + 2.0, yi, f"{e.mean:.1f} (n={e.n})", va="center", fontsize=7)
        ax.set_xlim(0, 128)
        ax.set_xticks(range(0, 101, 20))
        ax.set_xlabel(xlabel)
        metric = "DS" if column == "ds" else "SR"
        ax.set_title(f"{metric} on {bench}", fontsize=10)
        ax.grid(axis="x", alpha=0.3)
    axes[0][0].set_yticks(y, [DRIVERS[d] for d in drivers])
    handles = [plt.Rectangle((0, 0), 1, 1, color=c, alpha=0.5) for c in GROUP_COLOURS.values()]
    fig.legend(handles, list(GROUP_COLOURS), loc="lower center", ncol=3, fontsize=8, bbox_to_anchor=(0.5, -0.02), frameon=False)
    fig.suptitle("Closed-loop scores per driver (mean with 95 % bootstrap CI over routes)", fontsize=11)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return _save(fig, path)


# ------------------------------------------------------------------------------------------------------
# training curves
# ------------------------------------------------------------------------------------------------------
def _running_mean(x: np.ndarray, window: int) -> np.ndarray:
    window = max(1, min(window, x.size))
    c = np.cumsum(np.insert(x, 0, 0.0))
    out = np.empty_like(x)
    k = np.arange(x.size)
    lo = np.maximum(0, k - window + 1)
    out[:] = (c[k + 1] - c[lo]) / (k + 1 - lo)
    return out


def draw_training(art: Artifacts, path: Path) -> Path:
    """Loss curves: pre-training (from scratch) and post-training runs in separate panels, since a
    post-training run is a few hundred steps next to thousands."""
    logs = {name: df for name, df in art.train_logs().items() if df is not None and df.height}
    if not logs:
        raise art.missing("models/pretrained.log.parquet")
    panels = [("Pre-training (from scratch)", {n: d for n, d in logs.items() if n == PRETRAINED}),
              ("Post-training (from the pre-trained student)", {n: d for n, d in logs.items() if n != PRETRAINED})]
    panels = [(title, group) for title, group in panels if group]
    fig, axes = plt.subplots(1, len(panels), figsize=(7.5 * len(panels), 4.8), squeeze=False)
    colours = plt.get_cmap("tab10")
    for ax, (title, group) in zip(axes[0], panels):
        lows, highs = [], []
        for k, (name, df) in enumerate(group.items()):
            df = df.sort("step")
            step, loss = df["step"].to_numpy(), df["loss"].to_numpy()
            epochs = max(1, df["epoch"].n_unique())
            colour = colours((list(logs).index(name)) % 10)
            ax.plot(step, loss, color=colour, alpha=0.2, linewidth=0.8)
            ax.plot(step, _running_mean(loss, max(1, step.size // (4 * epochs))), color=colour, linewidth=1.6, label=f"{name}: train (running mean)")
            val = df.filter(pl.col("val_loss").is_not_nan() & pl.col("val_loss").is_not_null())
            if val.height:  # post-training holds nothing out (--val-fraction 0): no markers, no legend entry
                ax.plot(val["step"].to_numpy(), val["val_loss"].to_numpy(), "o", color=colour, markeredgecolor="black", markersize=5, label=f"{name}: validation (epoch end)")
            finite = np.concatenate([loss, val["val_loss"].to_numpy()])
            finite = finite[np.isfinite(finite) & (finite > 0)]
            if finite.size:
                lows.append(finite.min())
                highs.append(finite.max())
        if lows and max(highs) / min(lows) > 20:
            ax.set_yscale("log")
        ax.set_xlabel("optimizer step")
        ax.set_ylabel("L1 loss (geo + temp) [m]")
        ax.set_title(title)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7, loc="best", ncol=2 if len(group) > 3 else 1, framealpha=0.8)
    fig.suptitle("Training curves of the student models")
    return _save(fig, path)


# ------------------------------------------------------------------------------------------------------
# a replanning event
# ------------------------------------------------------------------------------------------------------
class UnknownEvent(ReportInputError):
    """An --event that names no takeover; the message lists some that exist."""


@dataclass(frozen=True)
class TakeoverRef:
    run: str  # infraction | solvability
    row: dict  # the takeovers row


def resolve_event(art: Artifacts, ident: str) -> TakeoverRef:
    """``ident``: an integer index into the solvability run's takeovers table, ``RUN:ROUTE_ID:EVENT_ID``
    (RUN ``solvability`` or ``infraction``), or ``ROUTE_ID:EVENT_ID`` where one run alone has that
    event (both runs number their events per route from 0, so the same pair often names two)."""
    tables = {run: art.takeovers(run) for run in ("solvability", "infraction")}
    if all(t is None for t in tables.values()):
        rel = collect_path("solvability", "takeovers")
        raise art.missing(rel)
    solv = tables["solvability"]
    ident = ident.strip()
    if ident.isdigit():
        if solv is not None and int(ident) < solv.height:
            return TakeoverRef("solvability", solv.row(int(ident), named=True))
    else:
        head, sep, event = ident.rpartition(":")
        run, _, route = head.partition(":") if head.split(":", 1)[0] in tables else ("", "", head)
        if sep and event.lstrip("-").isdigit():
            hits = []
            for name, table in tables.items():
                if table is None or run not in ("", name):
                    continue
                hit = table.filter((pl.col("route_id") == route) & (pl.col("event_id") == int(event)))
                if hit.height:
                    hits.append(TakeoverRef(name, hit.row(0, named=True)))
            if len(hits) == 1:
                return hits[0]
            if len(hits) > 1:
                raise UnknownEvent(f"event '{ident}' is in both runs; name one: {', '.join(f'{h.run}:{ident}' for h in hits)}")
    examples = []
    if solv is not None and solv.height:
        examples.append(f"0 … {solv.height - 1} (index into the solvability takeovers)")
    for name, table in tables.items():
        if table is not None:
            examples += [f"{name}:{r}:{e}" for r, e in table.select("route_id", "event_id").unique(maintain_order=True).head(3).iter_rows()]
    raise UnknownEvent(f"unknown event '{ident}'; valid: {', '.join(examples) or 'none (no takeovers were collected)'}")


def representative_event(art: Artifacts) -> str:
    """The event the study's figures draw, as an ``--event`` index: the solvability run's first takeover
    whose replanning succeeded (what the paper's Fig. 4 shows), else its first takeover. Raises
    :class:`MissingArtifact` without that run's takeovers, :class:`UnknownEvent` when it has none."""
    rel = collect_path("solvability", "takeovers")
    art.require(rel)
    table = art.takeovers("solvability")
    if table.height == 0:
        raise UnknownEvent(f"{art.path(rel)} has no takeovers")
    succeeded = (table["outcome"] == "replan_success").arg_true()
    return str(int(succeeded[0]) if len(succeeded) else 0)


def event_samples(art: Artifacts, ref: TakeoverRef) -> pl.DataFrame:
    df = art.samples(collect_path(ref.run), SAMPLE_SUMMARY_COLUMNS + SAMPLE_EVENT_COLUMNS)
    if df is None:
        rel = collect_path(ref.run)
        raise art.missing(rel)
    r = ref.row
    rows = df.filter((pl.col("run_id") == r["run_id"]) & (pl.col("route_id") == r["route_id"]) & (pl.col("event_id") == r["event_id"])).sort("frame")
    if rows.height == 0:
        raise UnknownEvent(f"event {r['route_id']}:{r['event_id']} has no samples in {art.path(collect_path(ref.run))} (filtered out?)")
    return rows


def _in_frame(points: np.ndarray, pose: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Points (..., 2) given in the frame of ``pose`` (3,), expressed in the frame of ``ref`` (3,)."""
    from rogctl.core.geometry import to_local, to_world

    return to_local(to_world(points, pose), ref)


def _decode_obs(art: Artifacts, ref: TakeoverRef, obs: np.ndarray):
    """(route points (P, 2), actor boxes (A, 5), actor kinds (A,)) seen at one frame, in its ego
    frame, or None when the file does not say how its observations were featurized."""
    from rogctl.core.policy.featurizer import FEATURIZER_KEY, ActorFeature, parse_featurizer_metadata, split_obs

    raw = art.provenance(collect_path(ref.run)).get(FEATURIZER_KEY)
    if raw is None:
        return None
    try:
        _, cfg = parse_featurizer_metadata(raw)
        tokens = split_obs(np.asarray(obs, dtype=np.float64)[None], cfg)
    except (ValueError, AssertionError, TypeError):
        return None
    actors = tokens.actors[0][tokens.actor_valid[0]]
    route = tokens.route[0] * cfg.position_scale_m
    xy = actors[:, [ActorFeature.X, ActorFeature.Y]] * cfg.position_scale_m
    yaw = np.arctan2(actors[:, ActorFeature.SIN], actors[:, ActorFeature.COS])
    boxes = np.column_stack([xy, actors[:, ActorFeature.LENGTH] * cfg.size_scale_m, actors[:, ActorFeature.WIDTH] * cfg.size_scale_m, yaw])
    kinds = np.argmax(actors[:, ActorFeature.KIND], axis=1)
    return route, boxes, kinds


def _box_polygon(x: float, y: float, length: float, width: float, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * [length / 2.0, width / 2.0]
    return np.column_stack([x + local[:, 0] * c - local[:, 1] * s, y + local[:, 0] * s + local[:, 1] * c])


def draw_event(art: Artifacts, ident: str, out_dir: Path) -> Path:
    ref = resolve_event(art, ident)
    rows = event_samples(art, ref)
    frames = rows["frame"].to_numpy()
    to_event = rows["frames_to_event"].to_numpy()
    geo = np.stack(rows["geo"].to_numpy()).reshape(-1, 10, 2).astype(np.float64)
    rttc = rows["rttc"].to_numpy().astype(np.float64)
    poses = np.column_stack([rows["ego_x"], rows["ego_y"], rows["ego_yaw"]]).astype(np.float64)  # world frame, as recorded
    k_ref = int(np.argmin(np.abs(to_event)))  # the takeover frame (frames_to_event = 0)
    ref_pose = poses[k_ref]

    fig, (ax, ax_t) = plt.subplots(1, 2, figsize=(13, 5.8), gridspec_kw={"width_ratios": [1.7, 1.0]})
    cmap = plt.get_cmap("viridis")
    norm = matplotlib.colors.Normalize(vmin=float(to_event.min()), vmax=float(max(to_event.max(), to_event.min() + 1)))
    # 1. what the student saw at the takeover frame: route centreline and visible actors
    seen = _decode_obs(art, ref, rows["obs"][k_ref].to_numpy())
    if seen is not None:
        route, boxes, kinds = seen
        ax.plot(route[:, 0], route[:, 1], "--", color="0.2", linewidth=1.6, zorder=4, label="route centreline seen at takeover (nominal)")
        kind_colours = ("#ff7f0e", "#8c564b", "#e377c2")
        for j, (box, kind) in enumerate(zip(boxes, kinds)):
            ax.add_patch(Polygon(_box_polygon(*box[:2], box[2], box[3], box[4]), closed=True, fill=False, edgecolor=kind_colours[int(kind) % 3],
                                 linewidth=1.8, zorder=5, label="actors visible at takeover" if j == 0 else None))
    # 2. the expert's geometric plan of every frame, in the takeover frame's ego frame
    for k in range(len(rows)):
        pts = _in_frame(np.vstack([[0.0, 0.0], geo[k]]), poses[k], ref_pose)
        ax.plot(pts[:, 0], pts[:, 1], "-", color=cmap(norm(to_event[k])), linewidth=0.9, alpha=0.8)
        ax.plot(pts[1:, 0], pts[1:, 1], ".", color=cmap(norm(to_event[k])), markersize=3)
    ego_xy = _in_frame(poses[:, :2], np.zeros(3), ref_pose)
    ax.plot(ego_xy[:, 0], ego_xy[:, 1], "k-", linewidth=1.5, label="ego path (recorded poses)")
    ax.add_patch(Polygon(_box_polygon(0.0, 0.0, *EGO_SIZE_M, 0.0), closed=True, facecolor="#1f77b4", alpha=0.6, label="ego at takeover"))
    # Lateral shifts of a metre or two vanish at equal aspect over a 20 m plan: stretch y (labelled),
    # over the plans, the ego and the actors the student saw (in a junction they stand across the road).
    ys = np.concatenate([ax_line.get_ydata() for ax_line in ax.get_lines()] + [[-EGO_SIZE_M[1], EGO_SIZE_M[1]]]
                        + [patch.get_xy()[:, 1] for patch in ax.patches])
    centre, half = 0.5 * (ys.max() + ys.min()), max(4.0, 0.5 * (ys.max() - ys.min()) + 1.5)
    ax.set_ylim(centre - half, centre + half)
    ax.set_xlabel("x ahead of the ego at takeover [m]")
    ax.set_ylabel("y to its left [m] (stretched)")
    ax.set_title("Expert geometric plans (geo labels) per frame, in the takeover ego frame", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, frameon=False)
    bar = fig.colorbar(matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax, pad=0.01)
    bar.set_label("frames_to_event (> 0 before takeover, ≤ 0 after)")
    # 3. R-TTC per frame with the solvability-aware trigger thresholds
    finite = np.isfinite(rttc)
    top = max(3.0, float(rttc[finite].max()) * 1.1) if finite.any() else 3.0
    ax_t.scatter(frames[finite], rttc[finite], c=to_event[finite], cmap=cmap, norm=norm, s=18, zorder=3, label="R-TTC of nominal braking")
    if (~finite).any():
        ax_t.scatter(frames[~finite], np.full((~finite).sum(), top * 0.97), marker="^", color="0.5", s=18, zorder=3, label="no predicted collision (∞)")
    ax_t.axhline(RTTC_REPLAN_S, color="#d62728", linestyle="--", linewidth=1.2, label=f"replan trigger (R-TTC < {RTTC_REPLAN_S:g} s)")
    ax_t.axhline(RTTC_REPEATED_S, color="#ff7f0e", linestyle="--", linewidth=1.2, label=f"repeated-replan trigger (R-TTC < {RTTC_REPEATED_S:g} s)")
    ax_t.axvline(int(ref.row["frame"]), color="black", linestyle=":", linewidth=1.0, label="takeover frame")
    ax_t.set_ylim(0.0, top)
    ax_t.set_xlabel("frame (20 Hz)")
    ax_t.set_ylabel("R-TTC [s]")
    ax_t.set_title("Rollout time-to-collision per frame", fontsize=10)
    ax_t.grid(alpha=0.3)
    ax_t.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, frameon=False)
    r = ref.row
    fig.suptitle(f"Takeover {r['route_id']}:{r['event_id']} — {r['trigger']} / {r['outcome']} at frame {r['frame']} ({ref.run} run, {len(rows)} samples)", fontsize=11)
    fig.tight_layout()
    safe = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in ident)
    return _save(fig, out_dir / f"replan_{safe}.png")
