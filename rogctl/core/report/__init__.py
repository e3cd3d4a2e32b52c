"""`rogctl report`: the study's tables, figures, claims and README, from the artifacts only (DESIGN §10).

``run_report(cfg)`` reads the Parquet artifacts under ``cfg.data`` (each file once), never simulates,
and writes ``tables/NAME.{md,tex}``, ``figures/*.png``, ``tables/claims.{md,tex}`` and ``README.md``
under ``cfg.out``. A table none of whose inputs exist is skipped with a note; a table asked for by name
(``cfg.tables``) whose required inputs are missing raises :class:`MissingArtifact`, naming the make
target that builds the file.

Modules: ``artifacts`` (layout, make targets, reader), ``stats`` (estimates and bootstrap CIs),
``render`` (Markdown / booktabs LaTeX), ``tables`` (one builder per paper table), ``claims`` (C1–C9 and
:func:`~rogctl.core.report.claims.verdict`), ``figures``, ``readme``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from rogctl.core.report.artifacts import Artifacts, MissingArtifact, ReportInputError
from rogctl.core.report.claims import Claim, claims_table, measure_claims, verdict
from rogctl.core.report.render import ReportTable, to_latex, to_markdown

__all__ = ["ReportConfig", "ReportResult", "run_report", "MissingArtifact", "ReportInputError", "UnknownEvent", "UnknownTable", "verdict", "TABLE_NAMES"]

TABLE_NAMES = ("main", "ood", "ablation", "failures", "diagnose", "data", "abilities", "ood_scenarios", "cost", "claims")


class UnknownTable(ReportInputError):
    """A --table name that is not one of TABLE_NAMES."""


def __getattr__(name: str):
    if name == "UnknownEvent":  # figures imports matplotlib: only load it when asked
        from rogctl.core.report.figures import UnknownEvent

        return UnknownEvent
    raise AttributeError(name)


@dataclass(frozen=True)
class ReportConfig:
    data: Path = Path("data")
    out: Path = Path("reports")
    tables: bool = True  # all tables (and the claims)
    figures: bool = True  # ttc_shift, scores, training
    names: tuple[str, ...] = ()  # tables asked for by name: their required inputs must exist
    event: str | None = None  # a replanning event to draw
    seed: int = 0
    command: tuple[str, ...] = ()


@dataclass
class ReportResult:
    written: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    claims: list[Claim] = field(default_factory=list)


def _write_text(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
    return path


def run_report(cfg: ReportConfig) -> ReportResult:
    from rogctl.core.report.readme import write_readme
    from rogctl.core.report.tables import TABLES

    unknown = [n for n in cfg.names if n not in TABLE_NAMES]
    if unknown:
        raise UnknownTable(f"unknown table '{unknown[0]}'; valid: {', '.join(TABLE_NAMES)}")
    art = Artifacts(cfg.data)
    for name in cfg.names:  # everything asked for by name must be there before anything is written
        if name != "claims":
            art.require(*TABLES[name][1])
    if cfg.event is not None:  # so must the event to draw
        from rogctl.core.report.figures import event_samples, resolve_event

        event_samples(art, resolve_event(art, cfg.event))
    result = ReportResult()
    outputs: dict[str, dict] = {}

    def record(key: str, files: list[Path], used: set[str]) -> None:
        result.written += files
        outputs[key] = {
            "files": [str(f.relative_to(cfg.out)) for f in files],
            "command": list(cfg.command),
            "inputs": {str(art.path(rel)): art.describe(rel) for rel in sorted(used)},
        }

    def emit(table: ReportTable, used: set[str]) -> None:
        md = _write_text(cfg.out / "tables" / f"{table.name}.md", to_markdown(table))
        tex = _write_text(cfg.out / "tables" / f"{table.name}.tex", to_latex(table))
        record(f"tables/{table.name}", [md, tex], used)

    # 1. tables
    wanted = TABLE_NAMES if cfg.tables else cfg.names
    for name in wanted:
        if name == "claims":
            continue
        build, required, inputs = TABLES[name]
        if name not in cfg.names and not any(art.exists(rel) for rel in inputs):
            targets = ", ".join(f"`{art.make_command(rel)}`" for rel in required)
            result.notes.append(f"table {name} skipped: none of its inputs exist under {cfg.data} (build them with {targets})")
            continue
        with art.track() as used:
            table = build(art, cfg.seed)
        emit(table, used)
    # 2. claims (always computable: missing inputs become 'missing input' verdicts)
    if "claims" in wanted:
        with art.track() as used:
            result.claims = measure_claims(art, cfg.seed)
            emit(claims_table(result.claims), used)
    # 3. figures
    if cfg.figures or cfg.event is not None:
        from rogctl.core.report import figures

        fig_dir = cfg.out / "figures"
        jobs = []
        if cfg.figures:
            jobs += [
                ("ttc_shift", lambda: figures.draw_ttc_shift(art, fig_dir / "ttc_shift.png")),
                ("scores", lambda: figures.draw_scores(art, fig_dir / "scores.png", cfg.seed)),
                ("training", lambda: figures.draw_training(art, fig_dir / "training.png")),
            ]
            # Fig. 4: one replanning event; a run without takeovers (or their samples) skips it, as a
            # missing input skips any figure (--event asks for one and makes its absence an error)
            jobs.append(("replan", lambda: figures.draw_event(art, figures.representative_event(art), fig_dir)))
        for name, draw in jobs:
            try:
                with art.track() as used:
                    path = draw()
            except (MissingArtifact, figures.UnknownEvent) as exc:
                result.notes.append(f"figure {name} skipped: {exc}")
                continue
            record(f"figures/{path.stem}", [path], used)
        if cfg.event is not None:  # asked for explicitly: a missing input or unknown event is an error
            with art.track() as used:
                path = figures.draw_event(art, cfg.event, fig_dir)
            record(f"figures/{path.stem}", [path], used)
    # 4. README
    readme = write_readme(cfg.out, outputs, result.notes, cfg.data)
    result.written.append(readme)
    return result
