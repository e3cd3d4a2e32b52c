"""Parquet artifacts: schema metadata, provenance, checked reads, atomic deterministic writes, shards."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import polars as pl
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from rogctl.core import dataset
from rogctl.core.dataset import (
    SCHEMAS,
    ArtifactError,
    Schema,
    ShardStore,
    build_provenance,
    get_schema,
    read_provenance,
    read_schema_tag,
    read_table,
    register_schema,
    sibling_path,
    write_table,
)
from rogctl.core.metrics import INFRACTION_TYPES


def _routes(route_ids: list[str], driver: str = "rog") -> dict:
    """An eval_routes column dict with one row per route id."""
    n = len(route_ids)
    cols = {
        "route_id": route_ids,
        "benchmark": ["id"] * n,
        "split": ["id"] * n,
        "scenario": ["hard_brake"] * n,
        "ability": ["Emergency Brake"] * n,
        "variant": ["v0"] * n,
        "seed": np.arange(n),
        "driver": [driver] * n,
        "rc": np.full(n, 100.0),
        "penalty": np.full(n, 0.6),
        "ds": np.full(n, 60.0),
        "success": np.zeros(n, dtype=bool),
        "outside_lanes_m": np.zeros(n),
        "driven_m": np.full(n, 120.0),
        "efficiency": np.full(n, np.nan),  # undefined metrics stay NaN, not null
        "comfort": np.full(n, 95.0),
        "frames": np.full(n, 400),
        "wall_s": np.full(n, 1.5),
        "end_reason": ["completed"] * n,
    }
    for infraction in INFRACTION_TYPES:
        cols[f"n_{infraction}"] = np.zeros(n, dtype=np.int64)
    cols["n_collision_vehicle"] = np.ones(n, dtype=np.int64)
    return cols


def _frames(route_id: str, n: int) -> dict:
    return {
        "route_id": [route_id] * n,
        "driver": ["rog"] * n,
        "frame": np.arange(n),
        "ego_speed": np.linspace(0.0, 10.0, n),
        "ttc": np.where(np.arange(n) % 2 == 0, np.inf, 1.5),
        "rttc": np.full(n, np.inf),
        "controller": ["student"] * n,
    }


PROV = {"command": ["rogctl", "evaluate"], "seeds": {"route": 3}}


def _one_line_naming(err: ArtifactError, path) -> str:
    msg = str(err)
    assert "\n" not in msg
    assert str(path) in msg
    return msg


# --- schemas --------------------------------------------------------------------------------------------
def test_eval_schemas_are_registered_with_one_count_column_per_infraction():
    assert {"eval_routes", "eval_events", "eval_frames"} <= set(SCHEMAS)
    routes = get_schema("eval_routes")
    assert routes.tag == "eval_routes/1"
    for infraction in INFRACTION_TYPES:
        assert routes.fields.field(f"n_{infraction}").type == pa.int32()
    assert get_schema("eval_frames").fields.field("ttc").type == pa.float32()


def test_unknown_schema_name_lists_known_ones():
    with pytest.raises(KeyError, match="eval_routes"):
        get_schema("no_such_schema")


def test_reregistering_a_name_with_other_fields_is_refused():
    same = Schema("eval_events", 1, get_schema("eval_events").fields)
    assert register_schema(same) == get_schema("eval_events")
    with pytest.raises(ValueError, match="already registered"):
        register_schema(Schema("eval_events", 1, pa.schema([("x", pa.int32())])))


# --- round trip -----------------------------------------------------------------------------------------
def test_round_trip_keeps_rows_types_and_metadata(tmp_path):
    path = tmp_path / "eval" / "rog_id.parquet"  # parent created on write
    prov = build_provenance(["rogctl", "evaluate", "--driver", "rog"], seeds={"route": 3}, profile="quick")
    write_table(path, _routes(["r0", "r1"]), "eval_routes", prov)
    table = read_table(path, "eval_routes")
    assert table.num_rows == 2
    assert table.schema.field("seed").type == pa.int64()
    assert table.schema.field("n_collision_vehicle").type == pa.int32()
    assert table.column("route_id").to_pylist() == ["r0", "r1"]
    assert np.isnan(table.column("efficiency").to_numpy()).all()
    assert table.column("efficiency").null_count == 0
    assert read_schema_tag(path) == ("eval_routes", 1)
    assert read_provenance(path) == json.loads(json.dumps(prov))


def test_polars_reads_the_artifact_directly(tmp_path):
    path = write_table(tmp_path / "frames.parquet", _frames("r0", 6), "eval_frames", PROV)
    df = pl.read_parquet(path)
    assert df.columns == get_schema("eval_frames").fields.names
    assert df["ttc"].dtype == pl.Float32
    assert df["ttc"].is_infinite().sum() == 3


@pytest.mark.parametrize("schema_name", ["eval_routes", "eval_events", "eval_frames"])
def test_empty_tables_round_trip_in_pyarrow_and_polars(tmp_path, schema_name):
    path = write_table(tmp_path / "empty.parquet", get_schema(schema_name).empty(), schema_name, PROV)
    table = read_table(path, schema_name)
    assert table.num_rows == 0
    assert table.schema.names == get_schema(schema_name).fields.names
    df = pl.read_parquet(path)
    assert df.height == 0 and df.columns == table.schema.names


def test_empty_column_dict_is_cast_to_the_schema(tmp_path):
    cols = {name: [] for name in get_schema("eval_events").fields.names}
    path = write_table(tmp_path / "ev.parquet", cols, "eval_events", PROV)
    assert read_table(path, "eval_events").schema.field("actor_id").type == pa.int64()


def test_polars_dataframe_is_accepted(tmp_path):
    df = pl.DataFrame(_frames("r0", 3))
    path = write_table(tmp_path / "f.parquet", df, "eval_frames", PROV)
    assert read_table(path, "eval_frames").schema.field("frame").type == pa.int32()


def test_missing_column_is_a_value_error_naming_it(tmp_path):
    cols = _routes(["r0"])
    del cols["comfort"]
    with pytest.raises(ValueError, match="comfort"):
        write_table(tmp_path / "x.parquet", cols, "eval_routes", PROV)


def test_unexpected_column_is_refused(tmp_path):
    cols = _frames("r0", 2) | {"typo_speed": [1.0, 2.0]}
    with pytest.raises(ValueError, match="typo_speed"):
        write_table(tmp_path / "x.parquet", cols, "eval_frames", PROV)


def test_lossy_cast_is_refused(tmp_path):
    cols = _frames("r0", 2) | {"frame": [0.5, 1.0]}
    with pytest.raises(ValueError, match="frame"):
        write_table(tmp_path / "x.parquet", cols, "eval_frames", PROV)


# --- atomic, deterministic writes -----------------------------------------------------------------------
def test_write_is_atomic_and_leaves_no_tmp(tmp_path):
    path = tmp_path / "a.parquet"
    write_table(path, _frames("r0", 4), "eval_frames", PROV)
    write_table(path, _frames("r0", 5), "eval_frames", PROV)  # overwrite in place
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.parquet"]
    assert read_table(path, "eval_frames").num_rows == 5


def test_failed_write_keeps_the_old_file_and_leaves_no_tmp(tmp_path, monkeypatch):
    path = write_table(tmp_path / "a.parquet", _frames("r0", 4), "eval_frames", PROV)

    def crash(table, where, **kwargs):
        Path(where).write_bytes(b"PAR1 half")
        raise OSError("disk full")

    monkeypatch.setattr(dataset.pq, "write_table", crash)
    with pytest.raises(OSError, match="disk full"):
        write_table(path, _frames("r0", 9), "eval_frames", PROV)
    monkeypatch.undo()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.parquet"]
    assert read_table(path, "eval_frames").num_rows == 4


def test_same_data_and_provenance_give_identical_bytes(tmp_path):
    prov = build_provenance("rogctl evaluate --driver rog", seeds={"route": 0}, profile="quick")
    a = write_table(tmp_path / "a.parquet", _routes(["r0", "r1", "r2"]), "eval_routes", prov)
    b = write_table(tmp_path / "b.parquet", _routes(["r0", "r1", "r2"]), "eval_routes", dict(prov))
    assert a.read_bytes() == b.read_bytes()


# --- refusals -------------------------------------------------------------------------------------------
def test_missing_file_is_refused_in_one_line(tmp_path):
    path = tmp_path / "nope.parquet"
    with pytest.raises(ArtifactError) as info:
        read_table(path, "eval_routes")
    msg = _one_line_naming(info.value, path)
    assert msg == f"{path}: no such file; expected a rogctl 'eval_routes' Parquet artifact"


def test_non_parquet_file_is_refused_in_one_line(tmp_path):
    path = tmp_path / "notes.parquet"
    path.write_text("route_id,ds\nr0,60\n")
    with pytest.raises(ArtifactError) as info:
        read_table(path, "eval_routes")
    assert "not a Parquet file" in _one_line_naming(info.value, path)
    with pytest.raises(ArtifactError):
        read_provenance(path)


def test_wrong_schema_is_refused_in_one_line(tmp_path):
    path = write_table(tmp_path / "frames.parquet", _frames("r0", 2), "eval_frames", PROV)
    with pytest.raises(ArtifactError) as info:
        read_table(path, "eval_routes")
    assert str(info.value) == f"{path}: schema is 'eval_frames/1', expected 'eval_routes'"


def test_unknown_version_is_refused_in_one_line(tmp_path):
    path = tmp_path / "future.parquet"
    table = (
        get_schema("eval_events")
        .empty()
        .replace_schema_metadata({b"rogctl.schema": b"eval_events/7", b"rogctl.provenance": b"{}"})
    )
    pq.write_table(table, path)
    with pytest.raises(ArtifactError) as info:
        read_table(path, "eval_events")
    msg = _one_line_naming(info.value, path)
    assert "version 7" in msg and "1" in msg


def test_parquet_without_rogctl_metadata_is_refused(tmp_path):
    path = tmp_path / "foreign.parquet"
    pq.write_table(pa.table({"x": [1, 2]}), path)
    with pytest.raises(ArtifactError) as info:
        read_table(path, "eval_routes")
    assert "rogctl.schema" in _one_line_naming(info.value, path)


def test_tagged_file_with_wrong_columns_is_refused(tmp_path):
    path = tmp_path / "edited.parquet"
    table = pa.table({"route_id": ["r0"]}).replace_schema_metadata({b"rogctl.schema": b"eval_events/1"})
    pq.write_table(table, path)
    with pytest.raises(ArtifactError) as info:
        read_table(path, "eval_events")
    assert "driver" in _one_line_naming(info.value, path)


def test_artifact_error_collapses_multiline_problems():
    err = ArtifactError("data/x.parquet", "line one\nline two")
    assert str(err) == "data/x.parquet: line one line two"


# --- provenance -----------------------------------------------------------------------------------------
def test_provenance_records_inputs_with_sha256_and_no_timestamp(tmp_path):
    src = tmp_path / "in.bin"
    src.write_bytes(b"abc")
    prov = build_provenance(["rogctl", "filter"], inputs=[src], seeds={"mix": 1}, profile="quick")
    assert prov["inputs"] == [
        {"path": str(src), "sha256": "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"}
    ]
    assert prov["command"] == ["rogctl", "filter"]
    assert prov["seeds"] == {"mix": 1} and prov["profile"] == "quick"
    assert isinstance(prov["rogctl_version"], str)
    assert prov["git_commit"] is None or len(prov["git_commit"]) == 40
    assert not any("time" in k or "created" in k for k in prov)
    again = build_provenance(["rogctl", "filter"], inputs=[src], seeds={"mix": 1}, profile="quick")
    assert again == prov


def test_provenance_extra_adds_wall_time_but_cannot_override(tmp_path):
    assert build_provenance("rogctl report", extra={"wall_s": 1.25})["wall_s"] == 1.25
    with pytest.raises(ValueError, match="seeds"):
        build_provenance("rogctl report", extra={"seeds": {}})


def test_provenance_of_missing_input_is_refused(tmp_path):
    with pytest.raises(ArtifactError, match="no such file"):
        build_provenance(["rogctl", "mix"], inputs=[tmp_path / "gone.parquet"])


# --- shards ---------------------------------------------------------------------------------------------
def test_sibling_paths_follow_the_main_file():
    main = Path("data/eval/rog_id.parquet")
    assert sibling_path(main, "routes") == main
    assert sibling_path(main, "events") == Path("data/eval/rog_id.events.parquet")
    assert sibling_path(main, "frames") == Path("data/eval/rog_id.frames.parquet")


def _route_tables(route_id: str, n_frames: int) -> dict:
    return {
        "routes": (_routes([route_id]), "eval_routes"),
        "events": (get_schema("eval_events").empty(), "eval_events"),
        "frames": (_frames(route_id, n_frames), "eval_frames"),
    }


def test_shards_live_under_parts_dir(tmp_path):
    store = ShardStore(tmp_path / "rog_id.parquet")
    assert store.parts_dir == tmp_path / "rog_id.parquet.parts"
    assert store.shard_path("r0", "frames").parent == store.parts_dir


def test_route_with_shards_but_no_marker_is_not_done(tmp_path):
    store = ShardStore(tmp_path / "rog_id.parquet")
    # Simulate a crash after the shards but before the marker.
    for table_name, (rows, schema_name) in _route_tables("r0", 3).items():
        write_table(store.shard_path("r0", table_name), rows, schema_name, PROV)
    assert not store.is_done("r0")
    assert store.done_routes() == set()
    store.write_route("r0", _route_tables("r0", 3))
    assert store.is_done("r0") and store.done_routes() == {"r0"}


def test_rewriting_a_route_clears_its_marker_first(tmp_path, monkeypatch):
    store = ShardStore(tmp_path / "rog_id.parquet")
    store.write_route("r0", _route_tables("r0", 3))

    def crash(*args, **kwargs):
        raise OSError("killed")

    monkeypatch.setattr(dataset, "write_table", crash)
    with pytest.raises(OSError):
        store.write_route("r0", _route_tables("r0", 4))
    assert not store.is_done("r0")


def test_assemble_concatenates_in_route_order_and_resumes(tmp_path):
    final = tmp_path / "rog_id.parquet"
    store = ShardStore(final)
    order = ["id/hard_brake/s2", "id/cut_in/s0", "id/hard_brake/s1"]  # odd characters in ids
    for i, route_id in enumerate(order[::-1]):
        store.write_route(route_id, _route_tables(route_id, n_frames=i + 1))
    assert store.done_routes() == set(order)

    # A resumed run reopens the store and finds every route done.
    resumed = ShardStore(final)
    assert all(resumed.is_done(r) for r in order)
    prov = build_provenance("rogctl evaluate", seeds={"route": 0})
    tables = (("routes", "eval_routes"), ("events", "eval_events"), ("frames", "eval_frames"))
    for table_name, schema_name in tables:
        resumed.assemble(table_name, schema_name, prov, sibling_path(final, table_name), route_order=order)

    routes = read_table(final, "eval_routes")
    assert routes.column("route_id").to_pylist() == order
    frames = pl.read_parquet(sibling_path(final, "frames"))
    assert frames["route_id"].unique(maintain_order=True).to_list() == order
    assert frames.height == 3 + 2 + 1
    assert read_table(sibling_path(final, "events"), "eval_events").num_rows == 0
    assert read_provenance(final) == json.loads(json.dumps(prov))

    resumed.remove()
    assert not resumed.parts_dir.exists()
    assert not list(tmp_path.glob("*.tmp"))


def test_assemble_refuses_an_unfinished_route(tmp_path):
    store = ShardStore(tmp_path / "rog_id.parquet")
    store.write_route("r0", _route_tables("r0", 2))
    with pytest.raises(ArtifactError) as info:
        store.assemble("routes", "eval_routes", PROV, tmp_path / "rog_id.parquet", ["r0", "r1"])
    assert "r1" in str(info.value) and "\n" not in str(info.value)


def test_assemble_of_no_routes_writes_an_empty_table(tmp_path):
    store = ShardStore(tmp_path / "rog_id.parquet")
    out = store.assemble("frames", "eval_frames", PROV, tmp_path / "rog_id.frames.parquet", [])
    assert read_table(out, "eval_frames").num_rows == 0
    assert pl.read_parquet(out).height == 0
