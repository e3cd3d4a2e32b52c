"""Parquet artifacts: schemas, provenance, atomic writes, checked reads and per-route shards (DESIGN §1).

Every rogctl artifact is one Parquet file written by pyarrow (readable by ``polars.read_parquet``
as is) whose file-level key/value metadata holds

- ``rogctl.schema``: ``"<name>/<version>"``, e.g. ``"eval_routes/1"``, naming a registered
  :class:`Schema`;
- ``rogctl.provenance``: a JSON object (:func:`build_provenance`): command line, rogctl version,
  git commit, input files with their sha256, seeds, profile (and wall time only when a caller
  adds it), serialized with sorted keys.

Writes are atomic (``NAME.tmp`` then ``os.replace``) and deterministic: the same rows and the same
provenance give byte-identical files (no timestamps; fixed zstd compression). Readers refuse a
wrong file with an :class:`ArtifactError`, a one-line message naming the file and what was expected.

Long stages write per-route shards through :class:`ShardStore` under ``NAME.parquet.parts/`` so an
interrupted run resumes, then assemble the final file(s) in route order.
"""

from __future__ import annotations

import hashlib
import json
import os
import shlex
import shutil
import subprocess
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any
from urllib.parse import quote, unquote

import pyarrow as pa
import pyarrow.parquet as pq

from rogctl.core.metrics import INFRACTION_TYPES

SCHEMA_KEY = b"rogctl.schema"
PROVENANCE_KEY = b"rogctl.provenance"
#: Fixed so that identical data give identical bytes across runs.
COMPRESSION = "zstd"
MAIN_TABLE = "routes"


class ArtifactError(Exception):
    """A rogctl artifact that cannot be used; ``str()`` is one line: ``"<path>: <problem>"``."""

    def __init__(self, path: os.PathLike | str, problem: str) -> None:
        self.path = Path(path)
        # One line, whatever the underlying library put into ``problem``: the CLI prints it as is.
        self.problem = " ".join(str(problem).split())
        super().__init__(f"{self.path}: {self.problem}")


# ------------------------------------------------------------------------------------------------------
# schemas
# ------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Schema:
    """A named, versioned Parquet table layout. Bump ``version`` on any incompatible change."""

    name: str
    version: int
    fields: pa.Schema

    @property
    def tag(self) -> str:
        """The ``rogctl.schema`` metadata value, ``"<name>/<version>"``."""
        return f"{self.name}/{self.version}"

    def empty(self) -> pa.Table:
        """A 0-row table with this layout."""
        return self.fields.empty_table()


#: Registered schemas by name (the current version of each). Modules register their own with
#: :func:`register_schema`; this module registers the evaluation tables.
SCHEMAS: dict[str, Schema] = {}


def register_schema(schema: Schema) -> Schema:
    """Add ``schema`` to :data:`SCHEMAS`; re-registering an identical schema is a no-op."""
    known = SCHEMAS.get(schema.name)
    if known is not None and known != schema:
        raise ValueError(f"schema {schema.name!r} is already registered as {known.tag} with other fields")
    SCHEMAS[schema.name] = schema
    return schema


def get_schema(name: str) -> Schema:
    """The registered schema called ``name`` (KeyError listing the known names otherwise)."""
    try:
        return SCHEMAS[name]
    except KeyError:
        raise KeyError(f"unknown schema {name!r}; known: {sorted(SCHEMAS)}") from None


EVAL_ROUTES = register_schema(
    Schema(
        name="eval_routes",
        version=1,
        fields=pa.schema(
            [
                ("route_id", pa.string()),
                ("benchmark", pa.string()),  # id | long | ood
                ("split", pa.string()),  # ood: base | generalization; others: the benchmark name
                ("scenario", pa.string()),  # scenario type, DESIGN §3
                ("ability", pa.string()),  # Bench2Drive ability of the scenario
                ("variant", pa.string()),
                ("seed", pa.int64()),
                ("driver", pa.string()),
                ("rc", pa.float64()),  # route completion, percent
                ("penalty", pa.float64()),  # infraction penalty P in [0, 1]
                ("ds", pa.float64()),  # driving score RC × P, percent
                ("success", pa.bool_()),
                *[(f"n_{infraction}", pa.int32()) for infraction in INFRACTION_TYPES],
                ("outside_lanes_m", pa.float64()),
                ("driven_m", pa.float64()),
                ("efficiency", pa.float64()),  # percent, may exceed 100; nan when undefined
                ("comfort", pa.float64()),  # percent; nan when undefined
                ("frames", pa.int32()),
                ("wall_s", pa.float64()),  # the only non-deterministic column
                ("end_reason", pa.string()),
            ]
        ),
    )
)

EVAL_EVENTS = register_schema(
    Schema(
        name="eval_events",
        version=1,
        fields=pa.schema(
            [
                ("route_id", pa.string()),
                ("driver", pa.string()),
                ("frame", pa.int32()),
                ("type", pa.string()),  # one of metrics.INFRACTION_TYPES
                ("actor_id", pa.int64()),  # null when no actor is involved
                ("value", pa.float64()),  # type-specific: metres outside lanes, min-speed pct, ...
            ]
        ),
    )
)

EVAL_FRAMES = register_schema(
    Schema(
        name="eval_frames",
        version=1,
        fields=pa.schema(
            [
                ("route_id", pa.string()),
                ("driver", pa.string()),
                ("frame", pa.int32()),
                ("ego_speed", pa.float32()),  # m/s
                ("ttc", pa.float32()),  # nuPlan TTC, s; inf when no predicted overlap
                ("rttc", pa.float32()),  # R-TTC of nominal braking, s; inf when none
                ("controller", pa.string()),  # who drove this frame
            ]
        ),
    )
)


# ------------------------------------------------------------------------------------------------------
# provenance
# ------------------------------------------------------------------------------------------------------
def _rogctl_version() -> str:
    try:
        from rogctl import __version__
    except ImportError:
        return "0.0.0"
    return str(__version__)


@lru_cache(maxsize=1)
def git_commit() -> str | None:
    """HEAD of the git checkout holding the rogctl package, or None (no git, not a checkout, ...)."""
    try:
        result = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=10,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    commit = result.stdout.strip()
    return commit if result.returncode == 0 and commit else None


def sha256_file(path: os.PathLike | str, block_bytes: int = 1 << 20) -> str:
    """Hex sha256 of a file, streamed in ``block_bytes`` blocks (artifacts may exceed memory)."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(block_bytes):
            digest.update(block)
    return digest.hexdigest()


_PROVENANCE_KEYS = ("command", "rogctl_version", "git_commit", "inputs", "seeds", "profile")


def build_provenance(
    command: list[str] | str,
    inputs: Iterable[os.PathLike | str] = (),
    seeds: Mapping[str, Any] | None = None,
    profile: str | None = None,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The ``rogctl.provenance`` record of an artifact.

    command: argv list (or a shell string, split with ``shlex``); inputs: files read, each recorded
    with its sha256; seeds: name → seed; profile: profile name; extra: more keys (e.g. ``wall_s``)
    merged at top level. No creation time is recorded, so identical commands give identical files.
    """
    argv = shlex.split(command) if isinstance(command, str) else [str(a) for a in command]
    records = []
    for path in inputs:
        if not Path(path).is_file():
            raise ArtifactError(path, "no such file; cannot record it as an input")
        records.append({"path": str(path), "sha256": sha256_file(path)})
    provenance: dict[str, Any] = {
        "command": argv,
        "rogctl_version": _rogctl_version(),
        "git_commit": git_commit(),
        "inputs": records,
        "seeds": dict(seeds or {}),
        "profile": profile,
    }
    clash = sorted(set(extra or {}) & set(_PROVENANCE_KEYS))
    if clash:
        raise ValueError(f"extra provenance keys {clash} would overwrite the standard ones")
    provenance.update(extra or {})
    return provenance


def _provenance_json(provenance: Mapping[str, Any]) -> str:
    # Sorted keys and fixed separators: the same record always serializes to the same bytes.
    return json.dumps(provenance, sort_keys=True, separators=(",", ":"), default=str, allow_nan=True)


def _write_json(path: Path, record: Mapping[str, Any]) -> None:
    """Write ``record`` to ``path`` atomically (``PATH.tmp``, then ``os.replace``)."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(_provenance_json(record))
    os.replace(tmp, path)


# ------------------------------------------------------------------------------------------------------
# write / read
# ------------------------------------------------------------------------------------------------------
TableLike = pa.Table | Mapping[str, Any]


def _conform(data: Any, schema: Schema) -> pa.Table:
    """``data`` (pa.Table, column dict, list of row dicts, or anything with ``to_arrow()`` such as a
    polars DataFrame)
    as a table with exactly ``schema``'s columns, in order, cast to its types."""
    if hasattr(data, "to_arrow") and not isinstance(data, pa.Table):
        data = data.to_arrow()
    if isinstance(data, list):  # rows as dicts: transpose into columns (an empty list is 0 rows)
        names = schema.fields.names
        rows = data
        data = {name: [row[name] for row in rows] for name in names} if rows else {name: [] for name in names}
        if rows:
            extra = sorted(set(rows[0]) - set(names))
            if extra:
                raise ValueError(f"rows for schema {schema.tag} have unexpected column(s) {extra}")
    if isinstance(data, Mapping):
        columns = dict(data)
    elif isinstance(data, pa.Table):
        columns = {name: data.column(name) for name in data.column_names}
    else:
        kind = type(data).__name__
        raise TypeError(f"expected a pyarrow Table or a column dict for {schema.name!r}, got {kind}")
    missing = [f.name for f in schema.fields if f.name not in columns]
    if missing:
        raise ValueError(f"table for schema {schema.tag} is missing column(s) {missing}")
    unexpected = sorted(set(columns) - set(schema.fields.names))
    if unexpected:
        raise ValueError(f"table for schema {schema.tag} has unexpected column(s) {unexpected}")
    arrays = []
    for field in schema.fields:
        values = columns[field.name]
        if not isinstance(values, (pa.Array, pa.ChunkedArray)):
            # No from_pandas: a NaN (undefined metric) must stay NaN, not become null.
            values = pa.array(values) if len(values) else pa.array([], type=field.type)
        try:
            arrays.append(values.cast(field.type))  # safe cast: refuses lossy float → int
        except (pa.ArrowInvalid, pa.ArrowNotImplementedError) as err:
            raise ValueError(
                f"column {field.name!r} of {schema.tag}: cannot cast {values.type} to {field.type}: {err}"
            ) from err
    lengths = {len(a) for a in arrays}
    if len(lengths) > 1:
        raise ValueError(f"table for schema {schema.tag} has columns of different lengths {sorted(lengths)}")
    return pa.Table.from_arrays(arrays, schema=schema.fields)


def warm_up_writes() -> None:
    """Pay now what this process's first table write would: pyarrow imports pandas on its first
    conversion of Python values (~0.2 s here, pandas objects or not) and loads its Parquet writer.

    A pooled route stage calls it while the pool's forkserver warms up, when this process would only
    wait: its first finished route is then written as soon as it arrives, like every later one,
    instead of ~0.2 s later while the next routes finish unrecorded (a Ctrl-C then loses them)."""
    pq.write_table(pa.Table.from_arrays([pa.array([0.0])], names=["x"]), pa.BufferOutputStream())


def write_table(
    path: os.PathLike | str, table_or_dict: TableLike, schema_name: str, provenance: Mapping[str, Any]
) -> Path:
    """Validate ``table_or_dict`` against schema ``schema_name`` and write it atomically to ``path``.

    Columns are cast to the schema's types (a missing or unexpected column is a ValueError naming
    it). The file gets the ``rogctl.schema`` and ``rogctl.provenance`` metadata. Parent directories
    are created. Returns the path written.
    """
    path = Path(path)
    schema = get_schema(schema_name)
    table = _conform(table_or_dict, schema)
    table = table.replace_schema_metadata(
        {SCHEMA_KEY: schema.tag.encode(), PROVENANCE_KEY: _provenance_json(provenance).encode()}
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    try:
        pq.write_table(table, tmp, compression=COMPRESSION)
        os.replace(tmp, path)
    finally:
        # Never leave a half-written NAME.tmp behind (it would be mistaken for debris of a crash).
        tmp.unlink(missing_ok=True)
    return path


def _expected(schema_name: str | None) -> str:
    return f"a rogctl '{schema_name}' Parquet artifact" if schema_name else "a rogctl Parquet artifact"


def _file_metadata(path: Path, schema_name: str | None) -> dict[bytes, bytes]:
    """Key/value metadata of a Parquet file, or an ArtifactError if it is missing or not Parquet."""
    if not path.exists():
        raise ArtifactError(path, f"no such file; expected {_expected(schema_name)}")
    if not path.is_file():
        raise ArtifactError(path, f"not a file; expected {_expected(schema_name)}")
    try:
        schema = pq.read_schema(path)
    except (pa.ArrowInvalid, OSError) as err:
        raise ArtifactError(path, f"not a Parquet file ({err}); expected {_expected(schema_name)}") from None
    return dict(schema.metadata or {})


def _parse_tag(path: Path, metadata: Mapping[bytes, bytes], schema_name: str | None) -> tuple[str, int]:
    raw = metadata.get(SCHEMA_KEY)
    if raw is None:
        raise ArtifactError(path, f"no 'rogctl.schema' metadata; expected {_expected(schema_name)}")
    tag = raw.decode(errors="replace")
    name, _, version = tag.rpartition("/")
    if not name or not version.isdigit():
        wanted = schema_name or "<name>"
        raise ArtifactError(path, f"malformed schema tag '{tag}'; expected '{wanted}/<version>'")
    return name, int(version)


def read_schema_tag(path: os.PathLike | str) -> tuple[str, int]:
    """``(name, version)`` from a rogctl artifact's ``rogctl.schema`` metadata (ArtifactError if absent)."""
    path = Path(path)
    return _parse_tag(path, _file_metadata(path, None), None)


def read_provenance(path: os.PathLike | str) -> dict[str, Any]:
    """The ``rogctl.provenance`` record of a rogctl artifact (ArtifactError if absent or not JSON)."""
    path = Path(path)
    raw = _file_metadata(path, None).get(PROVENANCE_KEY)
    if raw is None:
        raise ArtifactError(path, "no 'rogctl.provenance' metadata; not a rogctl artifact")
    try:
        return json.loads(raw)
    except json.JSONDecodeError as err:
        raise ArtifactError(path, f"'rogctl.provenance' metadata is not JSON ({err})") from None


def read_table(
    path: os.PathLike | str,
    schema_name: str,
    versions: Iterable[int] | None = None,
    columns: list[str] | None = None,
) -> pa.Table:
    """Read a rogctl artifact, refusing anything but schema ``schema_name`` at one of ``versions``
    (default: the registered one's current version).

    Every refusal is an :class:`ArtifactError` naming the file: missing, not Parquet, no rogctl
    metadata, another schema, an unsupported version, or columns that do not match the registered
    schema of that version. ``columns`` reads a subset.
    """
    path = Path(path)
    versions = (get_schema(schema_name).version,) if versions is None else tuple(versions)
    metadata = _file_metadata(path, schema_name)
    name, version = _parse_tag(path, metadata, schema_name)
    if name != schema_name:
        raise ArtifactError(path, f"schema is '{name}/{version}', expected '{schema_name}'")
    if version not in versions:
        supported = ", ".join(str(v) for v in versions)
        raise ArtifactError(
            path, f"schema '{name}' version {version} is not supported; expected version(s) {supported} "
            "(another rogctl version wrote it: make it again with this one, e.g. its stage with --force)",
        )
    if columns is not None:  # a subset the file lacks: say which, as a full read does (below)
        present = set(pq.read_schema(path).names)
        missing = [c for c in columns if c not in present]
        if missing:
            raise ArtifactError(path, f"column(s) {', '.join(repr(c) for c in missing)} of schema {schema_name}/{version} missing")
    try:
        table = pq.read_table(path, columns=columns)
    except (pa.ArrowInvalid, OSError, KeyError) as err:
        raise ArtifactError(path, f"cannot read as '{schema_name}/{version}' ({' '.join(str(err).split())[:200]})") from None
    registered = SCHEMAS.get(schema_name)
    if registered is not None and registered.version == version:
        _check_columns(path, table, registered, columns)
    return table


def _check_columns(path: Path, table: pa.Table, schema: Schema, columns: list[str] | None) -> None:
    # A file tagged with the right schema but different columns is corrupt or hand-edited: refuse it
    # here instead of failing with a KeyError deep inside a stage.
    wanted = schema.fields if columns is None else pa.schema([schema.fields.field(c) for c in columns])
    for field in wanted:
        if field.name not in table.column_names:
            raise ArtifactError(path, f"column '{field.name}' of schema {schema.tag} is missing")
        actual = table.schema.field(field.name).type
        if actual != field.type:
            raise ArtifactError(
                path, f"column '{field.name}' is {actual}, schema {schema.tag} says {field.type}"
            )


# ------------------------------------------------------------------------------------------------------
# per-route shards with resume
# ------------------------------------------------------------------------------------------------------
def sibling_path(path: os.PathLike | str, table_name: str, main: str = MAIN_TABLE) -> Path:
    """File of table ``table_name`` of a multi-table artifact whose main file is ``path``.

    The main table (``main``, default "routes") is ``path`` itself; another table ``T`` goes to
    ``<stem>.T.parquet`` next to it: ``data/eval/rog_id.parquet`` → ``data/eval/rog_id.events.parquet``.
    """
    path = Path(path)
    if table_name == main:
        return path
    return path.with_name(f"{path.stem}.{table_name}.parquet")


class ShardStore:
    """Per-route shards of the artifact ``FILE`` under ``FILE.parts/``, for resumable stages.

    A route's shards are ``<route>.<table>.parquet``; its completion marker ``<route>.done`` is
    written (atomically) only after all of its shards, so a route interrupted mid-write is never
    taken as done and is simply redone on resume. Route ids are percent-encoded in file names.

    ``run.json`` records what the shards were made with (:meth:`claim`): a rerun with other options
    or another model into the same ``FILE`` would otherwise take the finished routes of the first run
    into its artifact.
    """

    RUN_FILE = "run.json"

    def __init__(self, path: os.PathLike | str) -> None:
        self.path = Path(path)
        self.parts_dir = Path(str(self.path) + ".parts")

    def _stem(self, route_id: str) -> str:
        if not route_id:
            raise ValueError("route_id must be a non-empty string")
        return quote(str(route_id), safe="-_.")

    def shard_path(self, route_id: str, table_name: str) -> Path:
        """Shard file of one route's ``table_name`` table."""
        return self.parts_dir / f"{self._stem(route_id)}.{table_name}.parquet"

    def marker_path(self, route_id: str) -> Path:
        """Completion marker of one route."""
        return self.parts_dir / f"{self._stem(route_id)}.done"

    def is_done(self, route_id: str) -> bool:
        """True when the route's completion marker exists (all its shards were written)."""
        return self.marker_path(route_id).is_file()

    def done_routes(self) -> set[str]:
        """Ids of all completed routes."""
        if not self.parts_dir.is_dir():
            return set()
        return {unquote(p.name[: -len(".done")]) for p in self.parts_dir.glob("*.done") if p.is_file()}

    def done_column(self, table_name: str, column: str) -> list:
        """``column`` of ``table_name`` over the finished routes' shards (what a resumed run's progress
        starts from); a shard that cannot be read is left out here — assembling reports it."""
        values: list = []
        for route_id in sorted(self.done_routes()):
            try:
                values += pq.read_table(self.shard_path(route_id, table_name), columns=[column]).column(column).to_pylist()
            except (OSError, pa.ArrowException, KeyError):
                continue
        return values

    def claim(self, run: Mapping[str, Any]) -> None:
        """Tie the shards to the run that writes them: ``run``, a JSON description of everything a shard
        depends on (compared after a JSON round trip). Without finished routes the directory is this
        run's; with them it must have been claimed by an equal ``run`` — ArtifactError otherwise, naming
        what differs, so the caller resumes only its own run (``--force`` discards the shards)."""
        run = json.loads(_provenance_json(run))
        path = self.parts_dir / self.RUN_FILE
        done = self.done_routes()
        if done:
            try:
                recorded = json.loads(path.read_text())
            except (OSError, ValueError):
                recorded = None
            if not isinstance(recorded, dict):
                raise ArtifactError(self.parts_dir, f"holds {len(done)} finished route(s) of a run that recorded no options; pass --force to discard them")
            if recorded == run:
                return
            differ = sorted(k for k in recorded.keys() | run.keys() if recorded.get(k) != run.get(k))
            raise ArtifactError(
                self.parts_dir,
                f"holds {len(done)} finished route(s) of another run (recorded option(s) that differ: {', '.join(differ)}); "
                "rerun with that run's options to resume it, or pass --force to discard them",
            )
        self.parts_dir.mkdir(parents=True, exist_ok=True)
        _write_json(path, run)

    def write_route(
        self,
        route_id: str,
        tables: Mapping[str, tuple[TableLike, str]],
        provenance: Mapping[str, Any] | None = None,
        marker: Mapping[str, Any] | None = None,
    ) -> None:
        """Write a route's tables (table name → (rows, schema name)) as shards, then its marker (JSON,
        with ``marker``'s keys — e.g. the route's wall seconds — besides the route id and tables).

        Rewriting a done route first removes its marker, so a crash mid-rewrite leaves it not done.
        """
        extra = dict(marker or {})
        marker = self.marker_path(route_id)
        marker.unlink(missing_ok=True)
        self.parts_dir.mkdir(parents=True, exist_ok=True)
        shard_provenance = dict(provenance or {}) | {"route_id": route_id}
        for table_name, (rows, schema_name) in tables.items():
            write_table(self.shard_path(route_id, table_name), rows, schema_name, shard_provenance)
        _write_json(marker, extra | {"route_id": route_id, "tables": sorted(tables)})

    def assemble(
        self,
        table_name: str,
        schema_name: str,
        provenance: Mapping[str, Any],
        out_path: os.PathLike | str,
        route_order: Iterable[str],
    ) -> Path:
        """Concatenate ``table_name``'s shards of ``route_order`` (in that order) into ``out_path``.

        Every route must be done and have that table (ArtifactError naming the shard otherwise).
        An empty ``route_order`` writes a 0-row table. The write is atomic.
        """
        route_order = list(route_order)
        duplicates = sorted({r for r in route_order if route_order.count(r) > 1})
        if duplicates:
            raise ValueError(f"route_order lists route(s) {duplicates} more than once")
        schema = get_schema(schema_name)
        parts = []
        for route_id in route_order:
            shard = self.shard_path(route_id, table_name)
            if not self.is_done(route_id):
                raise ArtifactError(shard, f"route '{route_id}' is not complete; rerun the stage")
            part = read_table(shard, schema_name)
            # Shards carry their own (per-route) metadata; drop it so the tables concatenate.
            parts.append(part.replace_schema_metadata(None))
        table = pa.concat_tables(parts) if parts else schema.empty()
        return write_table(out_path, table, schema_name, provenance)

    @property
    def _removing_dir(self) -> Path:
        return self.parts_dir.with_name(self.parts_dir.name + ".removing")

    def exists(self) -> bool:
        """Whether shards (or a removal interrupted half-way) are left of this artifact."""
        return self.parts_dir.exists() or self._removing_dir.exists()

    def remove(self) -> None:
        """Delete the shard directory (after the final files are assembled, or on ``--force``).

        It is first renamed aside (atomic), so that a process killed while deleting leaves either the
        whole directory or none of it: never a half-deleted one that a rerun would take for a run's
        shards (``FILE.parts.removing/`` is never read, and goes at the next removal)."""
        if self._removing_dir.exists():  # an earlier removal's, interrupted
            shutil.rmtree(self._removing_dir)
        if self.parts_dir.exists():
            os.replace(self.parts_dir, self._removing_dir)
            shutil.rmtree(self._removing_dir)


# ------------------------------------------------------------------------------------------------------
# training data and training logs (core/policy, core/train.py; DESIGN §8, §9)
# ------------------------------------------------------------------------------------------------------
SAMPLES = register_schema(
    Schema(
        name="samples",
        version=2,  # 2: the student's plan and both drivers' throttle/brake, the ego pose (DESIGN §8)
        fields=pa.schema(
            [
                ("run_id", pa.string()),
                ("route_id", pa.string()),
                ("scenario", pa.string()),
                ("variant", pa.string()),
                ("seed", pa.int64()),
                ("frame", pa.int32()),
                ("phase", pa.string()),  # pretrain | pre | post
                ("trigger", pa.string()),  # '' for pretrain; infraction | solvability | restart
                ("event_type", pa.string()),  # collision_vehicle, replan_success, ..., restart; '' if none
                ("event_id", pa.int64()),  # -1 if none
                ("frames_to_event", pa.int32()),
                ("controller", pa.string()),  # expert | student
                ("obs", pa.list_(pa.float32())),  # policy.featurizer vector, obs_dim floats
                ("geo", pa.list_(pa.float32())),  # expert label: 10 × (x, y), ego frame [m], row-major
                ("temp", pa.list_(pa.float32())),  # expert label: 10 × (x, y), ego frame [m], row-major
                ("expert_target_speed", pa.float32()),  # m/s
                ("expert_throttle", pa.float32()),  # [0, 1]
                ("expert_brake", pa.float32()),  # 0 | 1
                ("expert_steer", pa.float32()),  # [-1, 1]
                ("student_geo", pa.list_(pa.float32())),  # the student's plans as geo / temp; null when no student
                ("student_temp", pa.list_(pa.float32())),
                ("student_target_speed", pa.float32()),  # m/s; NaN when no student
                ("student_throttle", pa.float32()),  # NaN when no student
                ("student_brake", pa.float32()),  # NaN when no student
                ("student_steer", pa.float32()),  # [-1, 1]; NaN when no student
                ("ego_x", pa.float64()),  # world frame [m]
                ("ego_y", pa.float64()),  # world frame [m]
                ("ego_yaw", pa.float32()),  # rad
                ("ego_speed", pa.float32()),  # m/s
                ("rttc", pa.float32()),  # s; inf when no predicted overlap
                ("ttc", pa.float32()),  # nuPlan TTC, s; inf when none
                ("actor_id", pa.int64()),  # responsible actor, -1 if none
                ("actor_visible", pa.bool_()),  # is that actor in the student's FoV
                ("source", pa.string()),  # pretrain | post
            ]
        ),
    )
)

TRAIN_LOG = register_schema(
    Schema(
        name="train_log",
        version=1,
        fields=pa.schema(
            [
                ("step", pa.int64()),
                ("epoch", pa.int32()),
                ("loss", pa.float64()),  # λ_geo · loss_geo + λ_temp · loss_temp
                ("loss_geo", pa.float64()),  # L1, mean over points and coordinates [m]
                ("loss_temp", pa.float64()),  # L1 [m]
                ("val_loss", pa.float64()),  # NaN except at the last step of an epoch
                ("lr", pa.float64()),
            ]
        ),
    )
)


# ------------------------------------------------------------------------------------------------------
# DAgger collection and diagnosis (core/episode.py, core/diagnose.py; DESIGN §8)
# ------------------------------------------------------------------------------------------------------
TAKEOVERS = register_schema(
    Schema(
        name="takeovers",
        version=1,
        fields=pa.schema(
            [
                ("run_id", pa.string()),
                ("route_id", pa.string()),
                ("event_id", pa.int64()),
                ("trigger", pa.string()),  # infraction | solvability | restart
                ("outcome", pa.string()),  # infraction type, replan_success, repeated_replan_success, replan_failure, restart
                ("frame", pa.int32()),  # frame of the takeover
                ("actor_id", pa.int64()),  # responsible actor, -1 if none
                ("actor_visible", pa.bool_()),  # in the student's FoV at the last student frame
                ("pre_frames", pa.int32()),  # pre-takeover samples kept
                ("post_frames", pa.int32()),  # post-takeover samples kept
            ]
        ),
    )
)

DIAGNOSE = register_schema(
    Schema(
        name="diagnose",
        version=1,
        fields=pa.schema(
            [
                ("route_id", pa.string()),
                ("event_id", pa.int64()),
                ("frame", pa.int32()),
                ("split", pa.string()),  # pre | post (takeover)
                ("frames_to_event", pa.int32()),  # collision frame − this frame (pre > 0, post ≤ 0)
                ("collides", pa.bool_()),  # PDM-Lite's plan of this frame overlaps an actor forecast in rollout
                ("collision_frame", pa.int32()),  # first overlapping rollout frame, −1 if none
                ("ego_speed", pa.float32()),  # m/s
            ]
        ),
    )
)
