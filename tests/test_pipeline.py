"""A tiny end-to-end run through the CLI: collect → finetune → evaluate → DAgger collect → filter → mix
→ finetune → evaluate, on the tiny profile (three short routes), checking artifacts and determinism."""

from pathlib import Path

import polars as pl
import pytest

from rogctl.cli import main
from rogctl.core.dataset import read_provenance

TINY = str(Path(__file__).parent / "data" / "tiny.toml")
pytestmark = pytest.mark.e2e


def rogctl(*args):
    try:
        main([str(a) for a in args])
    except SystemExit as exc:
        assert exc.code in (0, None), f"rogctl {' '.join(map(str, args))} exited {exc.code}"


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    d = tmp_path_factory.mktemp("study")
    rogctl("collect", "--driver", "expert", "--profile", TINY, "--workers", 1, "--out", d / "pretrain.parquet")
    rogctl("finetune", d / "pretrain.parquet", "--from-scratch", "--profile", TINY, "--seed", 0, "--out", d / "pretrained.pt")
    rogctl("evaluate", "--driver", d / "pretrained.pt", "--benchmark", "id", "--profile", TINY, "--workers", 1, "--out", d / "eval_pre.parquet")
    rogctl("collect", "--trigger", "solvability", "--model", d / "pretrained.pt", "--profile", TINY, "--workers", 1, "--out", d / "solv.parquet")
    rogctl("collect", "--trigger", "infraction", "--model", d / "pretrained.pt", "--profile", TINY, "--workers", 1, "--out", d / "infr.parquet")
    rogctl("filter", d / "solv.parquet", d / "infr.parquet", "--out", d / "post.parquet")
    rogctl("mix", d / "post.parquet", "--pretrain", d / "pretrain.parquet", "--ratio", "3:1", "--seed", 0, "--out", d / "mixed.parquet")
    rogctl("finetune", d / "mixed.parquet", "--init", d / "pretrained.pt", "--epochs", 1, "--out", d / "post.pt")
    rogctl("evaluate", "--driver", d / "post.pt", "--benchmark", "id", "--profile", TINY, "--workers", 1, "--out", d / "eval_post.parquet")
    return d


def test_pretraining_samples_carry_expert_labels(study):
    df = pl.read_parquet(study / "pretrain.parquet")
    assert df.height > 100 and set(df["phase"]) == {"pretrain"} and set(df["controller"]) == {"expert"}
    for route in df.partition_by("route_id"):  # every 2nd frame (tiny's pretrain_every), from the start, no gaps
        assert route["frame"].to_list() == list(range(0, 2 * route.height, 2))
    assert df["geo"].list.len().unique().to_list() == [20] and df["temp"].list.len().unique().to_list() == [20]
    assert df["student_geo"].null_count() == df.height and df["student_throttle"].is_nan().all()  # no student drove
    assert df["ego_x"].is_finite().all() and df["ego_x"].n_unique() > 100  # the ego pose of each frame
    prov = read_provenance(study / "pretrain.parquet")
    assert prov["profile"] == "tiny" and "rogctl.featurizer" in prov


def test_evaluation_scores_every_route(study):
    routes = pl.read_parquet(study / "eval_pre.parquet")
    assert routes.height == 2 and set(routes["driver"]) == {"pretrained"}
    assert ((routes["ds"] >= 0) & (routes["ds"] <= 100)).all()
    assert (routes["ds"] <= routes["rc"] + 1e-9).all()
    frames = pl.read_parquet(study / "eval_pre.frames.parquet")
    assert frames.height == routes["frames"].sum()


def test_dagger_collection_has_windows_without_duplicates(study):
    """Both runs take over (the 2-epoch student drives badly); every takeover's samples are its windows
    exactly: the pre window (≤ 40 student frames) right before the takeover frame, counting down to 1
    frame to the event, and the post window (40 expert frames, 80 after a restart, fewer only where the
    route ends) from it, counting 0, −1, …"""
    from rogctl.core.triggers import TriggerConfig

    windows = TriggerConfig()
    for name in ("solv", "infr"):
        df = pl.read_parquet(study / f"{name}.parquet")
        assert df.select(["route_id", "frame"]).is_duplicated().sum() == 0
        takeovers = pl.read_parquet(study / f"{name}.takeovers.parquet")
        assert takeovers.height > 0 and set(df["phase"]) <= {"pre", "post"}
        assert df.height == takeovers["pre_frames"].sum() + takeovers["post_frames"].sum()  # no sample outside a window
        for t in takeovers.iter_rows(named=True):
            rows = df.filter((pl.col("route_id") == t["route_id"]) & (pl.col("event_id") == t["event_id"])).sort("frame")
            pre, post = rows.filter(pl.col("phase") == "pre"), rows.filter(pl.col("phase") == "post")
            post_window = windows.restart_post_window if t["outcome"] == "restart" else windows.post_window
            assert pre.height == t["pre_frames"] <= windows.pre_window and 0 < post.height == t["post_frames"] <= post_window, t
            assert pre["frame"].to_list() == list(range(t["frame"] - t["pre_frames"], t["frame"]))
            assert post["frame"].to_list() == list(range(t["frame"], t["frame"] + t["post_frames"]))
            assert pre["frames_to_event"].to_list() == list(range(t["pre_frames"], 0, -1))
            assert post["frames_to_event"].to_list() == list(range(0, -t["post_frames"], -1))
            assert (pre["controller"] == "student").all() and (post["controller"] == "expert").all()
            assert (rows["trigger"] == t["trigger"]).all()
    assert pl.read_parquet(study / "infr.takeovers.parquet")["pre_frames"].sum() > 0  # the infraction run has pre windows


def test_mixed_data_keeps_its_source(study):
    mixed = pl.read_parquet(study / "mixed.parquet")
    post = pl.read_parquet(study / "post.parquet")
    counts = dict(mixed.group_by("source").len().iter_rows())
    assert counts["post"] == post.height
    assert counts.get("pretrain", 0) == min(round(post.height / 3), pl.read_parquet(study / "pretrain.parquet").height)


def test_same_command_twice_gives_identical_artifacts(study, tmp_path):
    rogctl("evaluate", "--driver", study / "pretrained.pt", "--benchmark", "id", "--profile", TINY, "--workers", 1, "--out", tmp_path / "again.parquet")
    a = pl.read_parquet(study / "eval_pre.parquet").drop("wall_s")  # polars: NaN equals NaN
    b = pl.read_parquet(tmp_path / "again.parquet").drop("wall_s")
    assert a.equals(b)
    for sibling in ("frames", "events"):
        assert pl.read_parquet(study / f"eval_pre.{sibling}.parquet").equals(pl.read_parquet(tmp_path / f"again.{sibling}.parquet"))


def test_student_stages_on_the_pool_match_one_worker(study, tmp_path):
    """The student's stages on two pool workers (torch first imported in workers forked from the
    forkserver, which never imports it) write the data one in-process worker wrote."""
    rogctl("evaluate", "--driver", study / "pretrained.pt", "--benchmark", "id", "--profile", TINY, "--workers", 2, "--out", tmp_path / "eval.parquet")
    assert pl.read_parquet(study / "eval_pre.parquet").drop("wall_s").equals(pl.read_parquet(tmp_path / "eval.parquet").drop("wall_s"))
    rogctl("collect", "--trigger", "solvability", "--model", study / "pretrained.pt", "--profile", TINY, "--workers", 2, "--out", tmp_path / "solv.parquet")
    for sibling in ("", ".takeovers"):
        assert pl.read_parquet(study / f"solv{sibling}.parquet").equals(pl.read_parquet(tmp_path / f"solv{sibling}.parquet"))


def test_diagnose_counts_pdm_lite_plans_per_window_on_one_and_two_workers(study, tmp_path, capsys):
    """``rogctl diagnose``: the student drives the train routes, PDM-Lite takes over on collisions, and
    every window frame's plan is rolled out; the printed table is the artifact's counts, and two pool
    workers write the data one worker wrote."""
    from rogctl.core.diagnose import diagnose_table

    capsys.readouterr()
    rogctl("diagnose", "--model", study / "pretrained.pt", "--profile", TINY, "--window", 5, "--window", 10, "--post-window", 8,
           "--workers", 1, "--out", tmp_path / "d1.parquet")
    printed = capsys.readouterr().out
    df = pl.read_parquet(tmp_path / "d1.parquet")
    assert set(df["split"]) <= {"pre", "post"} and df.height > 0
    pre, post = df.filter(pl.col("split") == "pre"), df.filter(pl.col("split") == "post")
    assert (pre["frames_to_event"] > 0).all() and (pre["frames_to_event"] <= 10).all() and (post["frames_to_event"] <= 0).all()
    assert (post["frames_to_event"] > -8).all()
    assert ((df["collision_frame"] >= 0) == df["collides"]).all()
    table = diagnose_table(df, (5, 10))
    assert table["split"].to_list() == ["pre-takeover", "pre-takeover", "post-takeover"] and table["window"].to_list()[:2] == [5, 10]
    assert table["samples"].to_list()[:2] == [pre.filter(pl.col("frames_to_event") <= w).height for w in (5, 10)]
    assert table["samples"][2] == post.height and (table["collision"] <= table["samples"]).all()
    assert all(str(n) in printed for n in table["samples"].to_list())
    rogctl("diagnose", "--model", study / "pretrained.pt", "--profile", TINY, "--window", 5, "--window", 10, "--post-window", 8,
           "--workers", 2, "--out", tmp_path / "d2.parquet")
    assert df.equals(pl.read_parquet(tmp_path / "d2.parquet"))


def test_existing_output_is_not_overwritten(study, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["evaluate", "--driver", str(study / "pretrained.pt"), "--benchmark", "id", "--profile", TINY, "--out", str(study / "eval_pre.parquet")])
    assert exc.value.code == 2 and "--force" in capsys.readouterr().err
