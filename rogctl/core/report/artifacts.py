"""What the report reads: the study's artifact layout, the make target of each file, and a reader that
opens every Parquet file once (DESIGN §1, §10, §11).

Paths are relative to the data directory (``data/`` by default); file names are the pipeline's
contract. A missing evaluation is normal in a partial study (only the experts evaluated, say): readers
return ``None`` and the tables show the rows that exist. :func:`Artifacts.require` turns a missing file
into a :class:`MissingArtifact` naming the ``make`` target that builds it.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Iterator
from pathlib import Path, PurePosixPath

import polars as pl

from rogctl.core.dataset import read_provenance, read_schema_tag, read_table, sha256_file

#: Drivers in report order, with their display names (paper Tab. 1 and Tab. 3).
DRIVERS: dict[str, str] = {
    "pdm_lite": "PDM-Lite (privileged)",
    "rog": "RoG-Expert (privileged)",
    "pretrained": "Pre-trained student",
    "pdm_dagger": "PDM-Lite DAgger",
    "abl_no_expansion": "− expansion",
    "abl_no_solvability": "− solvability-aware run",
    "abl_no_fov": "− FoV alignment",
    "post_only": "Post-takeover only",
    "rog_dagger": "RoG-DAgger (full)",
}
PRIVILEGED = ("pdm_lite", "rog")
PRETRAINED = "pretrained"
FULL = "rog_dagger"
ABLATIONS = ("abl_no_expansion", "abl_no_solvability", "abl_no_fov")
#: Every driver made by post-training the pre-trained student (compared with it, paired).
POST_TRAINED = ("pdm_dagger", *ABLATIONS, "post_only", FULL)
#: Driver groups of the paper's Tab. 1 / Tab. 10 (section rows).
GROUPS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("Privileged", PRIVILEGED),
    ("Pre-trained only", (PRETRAINED,)),
    ("Post-trained", POST_TRAINED),
)
BENCHMARKS = ("id", "long", "ood")
COLLECT_RUNS = ("infraction", "solvability")

PRETRAIN = "pretrain.parquet"
DIAGNOSE = "diagnose.parquet"
POST = "post.parquet"
MIXED = "mixed.parquet"
MODELS = "models"
#: Sibling tables (``NAME.<table>.parquet``) are built by the target of their main file.
_SIBLINGS = ("events", "frames", "takeovers")


def eval_path(driver: str, bench: str, table: str = "") -> str:
    """``eval/<driver>_<bench>.parquet`` or its ``.events`` / ``.frames`` sibling."""
    return f"eval/{driver}_{bench}{'.' + table if table else ''}.parquet"


def collect_path(run: str, table: str = "") -> str:
    """``collect_<run>.parquet`` (samples) or its ``.takeovers`` sibling."""
    return f"collect_{run}{'.' + table if table else ''}.parquet"


def make_target(rel: str) -> str:
    """The make target that builds the artifact at ``rel`` (relative to the data directory).

    Pattern rules name files by their path under ``data/``; a sibling table is built with its main
    file, and a training log with its checkpoint.
    """
    p = PurePosixPath(rel)
    name = p.name
    for table in _SIBLINGS:
        suffix = f".{table}.parquet"
        if name.endswith(suffix):
            name = name[: -len(suffix)] + ".parquet"
    if name.endswith(".log.parquet"):
        name = name[: -len(".log.parquet")] + ".pt"
    return str(PurePosixPath("data") / p.parent / name)


class ReportInputError(Exception):
    """Something the user asked the report for cannot be made from the artifacts (one-line message)."""


class MissingArtifact(ReportInputError):
    """A required input is absent; ``str()`` is one line naming the make command that builds it."""

    def __init__(self, path: Path, command: str) -> None:
        self.path, self.command = path, command
        super().__init__(f"{path} is missing; build it with `{command}`")


#: The Makefile's data folder (its ``D``) unless told otherwise.
MAKE_DATA_DIR = Path("data")


def make_data_variable(data_dir: Path) -> str:
    """``" D=DIR"``, which points the Makefile at ``data_dir``; '' for its own :data:`MAKE_DATA_DIR`."""
    return "" if Path(data_dir) == MAKE_DATA_DIR else f" D={Path(data_dir).as_posix()}"


#: Columns read per samples file: the report never needs the observation or label lists, except
#: for the replanning-event figure (which adds them, see ``Artifacts.samples``).
SAMPLE_SUMMARY_COLUMNS = ["run_id", "route_id", "event_id", "phase", "trigger", "event_type", "ttc", "source"]
SAMPLE_EVENT_COLUMNS = ["frame", "frames_to_event", "controller", "geo", "rttc", "ego_x", "ego_y", "ego_yaw", "obs"]
FRAME_COLUMNS = ["route_id", "ttc"]


class Artifacts:
    """Reads the study's artifacts under ``data_dir``, each file at most once, and remembers which
    files were read (for the README's provenance). Readers return polars frames, or None when the
    file does not exist; a file that exists but is not the expected artifact raises ArtifactError."""

    def __init__(self, data_dir: Path | str) -> None:
        self.data_dir = Path(data_dir)
        self._cache: dict[str, tuple[frozenset[str] | None, pl.DataFrame]] = {}
        self._used: list[set[str]] = []
        self._described: dict[str, dict] = {}

    # -- paths ---------------------------------------------------------------------------------------
    def path(self, rel: str) -> Path:
        return self.data_dir / rel

    def exists(self, rel: str) -> bool:
        return self.path(rel).is_file()

    def make_command(self, rel: str) -> str:
        """The make command that builds the artifact at ``rel``: ``make data/…`` in the Makefile's own
        data folder; elsewhere with that folder as ``D`` — and the built-in ``PROFILE`` its pre-training
        data was made with, when known — as ``make paper`` runs ``D=data/paper PROFILE=paper``."""
        target = make_target(rel)
        variables = make_data_variable(self.data_dir)
        if not variables:
            return f"make {target}"
        profile = self._builtin_profile
        return f"make{variables}{f' PROFILE={profile}' if profile else ''} {self.data_dir.as_posix()}/{target.split('/', 1)[1]}"

    @functools.cached_property
    def _builtin_profile(self) -> str | None:
        """The built-in profile (quick, paper) of the pre-training data here; None if unknown or a file.
        Read once: every missing input's hint asks for it."""
        from rogctl.profiles import profile_names

        try:
            name = read_provenance(self.path(PRETRAIN)).get("profile") if self.exists(PRETRAIN) else None
        except Exception:  # an unreadable file is reported where it is read; a hint does without
            return None
        return name if name in profile_names() else None

    def missing(self, rel: str) -> MissingArtifact:
        """The error for the absent artifact at ``rel``, naming the make command that builds it."""
        return MissingArtifact(self.path(rel), self.make_command(rel))

    def require(self, *rels: str) -> None:
        """MissingArtifact for the first of ``rels`` that does not exist."""
        for rel in rels:
            if not self.exists(rel):
                raise self.missing(rel)

    def missing_note(self, rels: list[str]) -> str:
        """'not found: a (make T), b (make U)' for the absent ones of ``rels``; '' if none is absent."""
        absent = [r for r in rels if not self.exists(r)]
        return "" if not absent else "not found: " + ", ".join(f"{r} (`{self.make_command(r)}`)" for r in absent)

    # -- usage tracking --------------------------------------------------------------------------------
    @contextlib.contextmanager
    def track(self) -> Iterator[set[str]]:
        """Collect the relative paths of the artifacts read inside the ``with`` block."""
        used: set[str] = set()
        self._used.append(used)
        try:
            yield used
        finally:
            self._used.remove(used)

    def _mark(self, rel: str) -> None:
        for used in self._used:
            used.add(rel)

    # -- reading -------------------------------------------------------------------------------------
    def _read(self, rel: str, schema: str, columns: list[str] | None = None) -> pl.DataFrame | None:
        if not self.exists(rel):
            return None
        self._mark(rel)
        want = None if columns is None else frozenset(columns)
        cached = self._cache.get(rel)
        if cached is not None and (cached[0] is None or (want is not None and want <= cached[0])):
            return cached[1] if columns is None else cached[1].select(columns)
        if cached is not None and want is not None and cached[0] is not None:
            want = want | cached[0]  # read the union once more (only the event figure needs this)
        table = read_table(self.path(rel), schema, columns=None if want is None else sorted(want))
        df = pl.from_arrow(table)
        self._cache[rel] = (want, df)
        return df if columns is None else df.select(columns)

    def eval_routes(self, driver: str, bench: str) -> pl.DataFrame | None:
        """One row per route (``eval_routes``) of ``driver`` on ``bench``, or None."""
        return self._read(eval_path(driver, bench), "eval_routes")

    def eval_events(self, driver: str, bench: str) -> pl.DataFrame | None:
        return self._read(eval_path(driver, bench, "events"), "eval_events")

    def eval_frames(self, driver: str, bench: str) -> pl.DataFrame | None:
        return self._read(eval_path(driver, bench, "frames"), "eval_frames", FRAME_COLUMNS)

    def evaluated(self, bench: str, drivers: tuple[str, ...] | None = None) -> dict[str, pl.DataFrame]:
        """Driver → routes of every driver (in report order) with an evaluation on ``bench``."""
        out = {}
        for driver in drivers or tuple(DRIVERS):
            df = self.eval_routes(driver, bench)
            if df is not None:
                out[driver] = df
        return out

    def samples(self, rel: str, columns: list[str] = SAMPLE_SUMMARY_COLUMNS) -> pl.DataFrame | None:
        return self._read(rel, "samples", columns)

    def takeovers(self, run: str) -> pl.DataFrame | None:
        return self._read(collect_path(run, "takeovers"), "takeovers")

    def diagnose(self) -> pl.DataFrame | None:
        return self._read(DIAGNOSE, "diagnose")

    def train_logs(self) -> dict[str, pl.DataFrame]:
        """Model name → its training log, for every ``models/<name>.log.parquet``, sorted by name."""
        logs = {}
        for path in sorted(self.path(MODELS).glob("*.log.parquet")):
            rel = f"{MODELS}/{path.name}"
            logs[path.name[: -len(".log.parquet")]] = self._read(rel, "train_log")
        return logs

    def provenance(self, rel: str) -> dict:
        """The provenance of the artifact at ``rel`` ({} when absent); reading it counts as using it."""
        if not self.exists(rel):
            return {}
        self._mark(rel)
        return read_provenance(self.path(rel))

    def describe(self, rel: str) -> dict:
        """sha256, schema tag, rows, profile and producing command of an input, for the README."""
        import pyarrow.parquet as pq

        if rel in self._described:
            return self._described[rel]
        path = self.path(rel)
        name, version = read_schema_tag(path)
        prov = read_provenance(path)
        self._described[rel] = {
            "sha256": sha256_file(path),
            "schema": f"{name}/{version}",
            "rows": pq.read_metadata(path).num_rows,
            "profile": prov.get("profile"),
            "command": " ".join(prov.get("command", [])),
        }
        return self._described[rel]
