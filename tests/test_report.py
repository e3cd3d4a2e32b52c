"""`rogctl report`: tables, figures, claims and README from a tiny synthetic study with known effects.

The synthetic study (built with dataset.write_table, no simulation) has, per id route r, a base
driving score b_r and per-driver offsets: RoG-DAgger +20 over the pre-trained student (C2 holds),
PDM-Lite DAgger equal to RoG-DAgger on average (C3 not significant), the ablations 10 below the full
method (C4 holds), post-takeover only 10 above it (C5 reversed), RoG-Expert 5 below PDM-Lite (C6 holds).
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from rogctl.cli import main
from rogctl.core.dataset import build_provenance, sha256_file, write_table
from rogctl.core.metrics import INFRACTION_TYPES
from rogctl.core.policy.featurizer import FeaturizerConfig, featurizer_metadata, obs_dim
from rogctl.core.report.artifacts import DRIVERS, Artifacts, MissingArtifact, make_target
from rogctl.core.report.claims import HOLDS, MISSING, NOT_SIGNIFICANT, REVERSED, UNDEFINED, measure_claims, verdict
from rogctl.core.report.figures import UnknownEvent, representative_event
from rogctl.core.report.render import latex_escape
from rogctl.core.report.tables import MAIN_DRIVERS
from rogctl.core.sim.benchmarks import benchmark_routes
from rogctl.profiles import load_profile

SCENARIOS = [("highway_dense", "Merging"), ("cut_in", "Emergency Brake"), ("obstacle_in_lane", "Overtaking"), ("signalized_junction", "Traffic Sign")]
OFFSETS = {"pdm_lite": 45.0, "rog": 40.0, "pretrained": 0.0, "pdm_dagger": 20.0, "abl_no_expansion": 10.0,
           "abl_no_solvability": 10.0, "abl_no_fov": 10.0, "post_only": 30.0, "rog_dagger": 20.0}
N_ID = 12
PROV = build_provenance(["rogctl", "test"], profile="synthetic")


def _noise(r: int, driver: str) -> float:
    if driver == "pdm_dagger":  # exactly RoG-DAgger ± 1 alternating: a zero mean difference
        return _noise(r, "rog_dagger") + (1.0 if r % 2 else -1.0)
    return ((r * 7 + len(driver)) % 5 - 2) * 0.5


def _route(route_id, bench, split, scenario, ability, variant, driver, ds, seed=0) -> dict:
    success = ds >= 50.0
    counts = {f"n_{t}": 0 for t in INFRACTION_TYPES}
    if not success:
        counts["n_collision_vehicle" if seed % 2 == 0 else "n_red_light"] = 1
    return {"route_id": route_id, "benchmark": bench, "split": split, "scenario": scenario, "ability": ability, "variant": variant,
            "seed": seed, "driver": driver, "rc": 100.0 if success else 80.0, "penalty": 1.0, "ds": ds, "success": success, **counts,
            "outside_lanes_m": 0.0, "driven_m": 300.0, "efficiency": 90.0 + seed, "comfort": 80.0 + (seed % 3), "frames": 50,
            "wall_s": 1.0, "end_reason": "completed" if success else "route_timeout"}


def _write_eval(d: Path, driver: str, bench: str, rows: list[dict]) -> None:
    write_table(d / "eval" / f"{driver}_{bench}.parquet", rows, "eval_routes", PROV)
    events = [{"route_id": r["route_id"], "driver": driver, "frame": 30, "type": t, "actor_id": 1, "value": 1.0}
              for r in rows for t in ("collision_vehicle", "red_light") if r[f"n_{t}"]]
    write_table(d / "eval" / f"{driver}_{bench}.events.parquet", events, "eval_events", PROV)
    # 50 frames per route; the pre-trained student spends 10 of them at TTC 1 s (20 %)
    critical = 10 if driver == "pretrained" else 0
    frames = [{"route_id": r["route_id"], "driver": driver, "frame": f, "ego_speed": 8.0, "ttc": 1.0 if f < critical else float("inf"),
               "rttc": float("inf"), "controller": "driver"} for r in rows for f in range(50)]
    write_table(d / "eval" / f"{driver}_{bench}.frames.parquet", frames, "eval_frames", PROV)


def _sample(route_id, frame, phase, trigger="", event_type="", event_id=-1, frames_to_event=0, ttc=float("inf"), geo_shift=0.0,
            rttc=float("inf"), source=None, run_id="run") -> dict:
    cfg = FeaturizerConfig()
    obs = np.zeros(obs_dim(cfg), np.float32)
    obs[0:12] = [15 / 20, 0.5 / 20, 1, 0, 0, 0, 4.5 / 5, 2.0 / 5, 1, 0, 0, 1]  # one vehicle 15 m ahead
    route0 = cfg.max_actors * 12
    obs[route0:route0 + 20] = np.column_stack([np.arange(1, 11) * 2.0 / 20, np.zeros(10)]).ravel()
    x = np.arange(1, 11) * 2.0
    geo = np.column_stack([x, geo_shift * np.sin(np.pi * x / 20.0)]).ravel()
    temp = np.column_stack([np.arange(1, 11) * 2.0, np.zeros(10)]).ravel()
    return {"run_id": run_id, "route_id": route_id, "scenario": "cut_in", "variant": "base", "seed": 1, "frame": frame, "phase": phase,
            "trigger": trigger, "event_type": event_type, "event_id": event_id, "frames_to_event": frames_to_event,
            "controller": "expert" if phase in ("post", "pretrain") else "student", "obs": obs.tolist(), "geo": geo.tolist(),
            "temp": temp.tolist(), "expert_target_speed": 8.0, "expert_steer": 0.0, "student_target_speed": 9.0, "student_steer": 0.1,
            "ego_speed": 8.0, "rttc": rttc, "ttc": ttc, "actor_id": 1, "actor_visible": True,
            "expert_throttle": 0.0, "expert_brake": 0.0, "student_geo": geo.tolist(), "student_temp": temp.tolist(), "student_throttle": 0.2,
            "student_brake": 0.0, "ego_x": 2.0 * frame, "ego_y": 0.0, "ego_yaw": 0.0,
            "source": source or ("pretrain" if phase == "pretrain" else "post")}


def build_study(d: Path) -> Path:
    # evaluations: id (every driver), long and ood (pre-trained and RoG-DAgger)
    for driver, offset in OFFSETS.items():
        rows = []
        for r in range(N_ID):
            scenario, ability = SCENARIOS[r % len(SCENARIOS)]
            rows.append(_route(f"id/{scenario}/{r}", "id", "id", scenario, ability, "base", driver, 20.0 + 2 * r + offset + _noise(r, driver), r))
        _write_eval(d, driver, "id", rows)
    for driver, gain in (("pretrained", 0.0), ("rog_dagger", 20.0)):
        _write_eval(d, driver, "long", [_route(f"long/long_route/{r}", "long", "long", "long_route", "Merging", "base", driver,
                                               30.0 + 3 * r + gain + _noise(r, driver), r) for r in range(6)])
        rows = []
        for r, variant in enumerate(("aggressive", "dense", "narrow", "blocked", "box", "unusual_side")):
            scenario, ability = SCENARIOS[r % len(SCENARIOS)]
            base_gain, gen_gain = (2.0, 15.0) if driver == "rog_dagger" else (0.0, 0.0)
            rows.append(_route(f"ood/base/{scenario}/{r}", "ood", "base", scenario, ability, "base", driver, 60.0 + r + base_gain + _noise(r, driver), r))
            rows.append(_route(f"ood/gen/{scenario}/{variant}/{r}", "ood", "generalization", scenario, ability, variant, driver,
                               40.0 + r + gen_gain + _noise(r, driver), r))
        _write_eval(d, driver, "ood", rows)
    # pre-training data: 1 of 100 samples at TTC ≤ 2 s (1 %, vs 20 % in closed loop)
    pre = [_sample(f"train/cut_in/{k % 5}", k, "pretrain", ttc=1.5 if k == 0 else float("inf")) for k in range(100)]
    fmeta = featurizer_metadata(FeaturizerConfig())
    write_table(d / "pretrain.parquet", pre, "samples", build_provenance(["rogctl", "collect"], profile="synthetic", extra=fmeta))
    # diagnose: 6 events; pre frames collide 50 % within 20 frames, 10 % at 21–40; post never
    diag = []
    for e in range(6):
        for f in range(1, 41):
            diag.append({"route_id": f"train/r{e}", "event_id": 0, "frame": 100 - f, "split": "pre", "frames_to_event": f,
                         "collides": f % 2 == 0 if f <= 20 else f % 10 == 0, "collision_frame": -1, "ego_speed": 5.0})
        for f in range(40):
            diag.append({"route_id": f"train/r{e}", "event_id": 0, "frame": 100 + f, "split": "post", "frames_to_event": -f,
                         "collides": False, "collision_frame": -1, "ego_speed": 5.0})
    write_table(d / "diagnose.parquet", diag, "diagnose", build_provenance(["rogctl", "diagnose"], profile="synthetic", extra={"windows": [20, 40]}))
    # collection runs: a solvability takeover (40 post frames, R-TTC rising) and a restart; an infraction takeover
    solv = [_sample("train/cut_in/1", 100 + k, "post", "solvability", "replan_success", 0, -k, geo_shift=min(k, 10) * 0.15,
                    rttc=0.6 + 0.05 * k if k < 20 else float("inf")) for k in range(40)]
    solv += [_sample("train/cut_in/1", 400 + k, "post", "restart", "restart", 1, -k) for k in range(80)]
    infr = [_sample("train/hard_brake/2", 200 - f, "pre", "infraction", "collision_vehicle", 0, f) for f in range(40, 0, -1)]
    infr += [_sample("train/hard_brake/2", 200 + k, "post", "infraction", "collision_vehicle", 0, -k) for k in range(40)]
    for name, rows in (("solvability", solv), ("infraction", infr)):
        write_table(d / f"collect_{name}.parquet", rows, "samples", build_provenance(["rogctl", "collect"], profile="synthetic", extra=fmeta))
    takeovers = {
        "solvability": [{"run_id": "run", "route_id": "train/cut_in/1", "event_id": 0, "trigger": "solvability", "outcome": "replan_success",
                         "frame": 100, "actor_id": 1, "actor_visible": True, "pre_frames": 0, "post_frames": 40},
                        {"run_id": "run", "route_id": "train/cut_in/1", "event_id": 1, "trigger": "restart", "outcome": "restart",
                         "frame": 400, "actor_id": -1, "actor_visible": False, "pre_frames": 0, "post_frames": 80}],
        "infraction": [{"run_id": "run", "route_id": "train/hard_brake/2", "event_id": 0, "trigger": "infraction", "outcome": "collision_vehicle",
                        "frame": 200, "actor_id": 1, "actor_visible": True, "pre_frames": 40, "post_frames": 40}],
    }
    for name, rows in takeovers.items():
        write_table(d / f"collect_{name}.takeovers.parquet", rows, "takeovers", PROV)
    kept = solv[:30] + infr[10:]  # 30 + 70 = 100 of 200 rows
    removed = [["stuck event (mean speed < 0.5 m/s)", 80], ["no discrepancy (speed / overspeed / steer)", 20]]
    write_table(d / "post.parquet", kept, "samples", build_provenance(["rogctl", "filter"], profile="synthetic",
                                                                   extra={"filter": {"observability": True, "removed": removed}, **fmeta}))
    mixed = kept + [_sample("train/cut_in/0", k, "pretrain") for k in range(33)]
    write_table(d / "mixed.parquet", mixed, "samples", PROV)
    # training logs of two models: 3 epochs of 10 steps, validation at each epoch's last step
    for name, scale in (("pretrained", 1.0), ("rog_dagger", 0.5)):
        log = [{"step": s, "epoch": s // 10, "loss": scale * (2.0 / (1 + s) + 0.3), "loss_geo": 0.1, "loss_temp": 0.2,
                "val_loss": scale * (2.0 / (1 + s) + 0.35) if s % 10 == 9 else float("nan"), "lr": 1e-3} for s in range(30)]
        write_table(d / "models" / f"{name}.log.parquet", log, "train_log", PROV)
    return d


def rogctl(args, capsys) -> tuple[int, str, str]:
    try:
        main([str(a) for a in args])
        code = 0
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> Path:
    return build_study(tmp_path_factory.mktemp("study"))


@pytest.fixture(scope="module")
def reports(study, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("reports")
    for args in ([], ["--event", "0"], ["--event", "train/hard_brake/2:0"]):
        try:
            main(["report", "--data", str(study), "--out", str(out), "--seed", "0", *args])
        except SystemExit as exc:
            assert exc.code in (0, None), args
    return out


TABLES = ("main", "ood", "ablation", "failures", "diagnose", "data", "abilities", "ood_scenarios", "cost", "claims")


# ------------------------------------------------------------------------------------------------------
# outputs
# ------------------------------------------------------------------------------------------------------
def test_the_replan_figure_shows_the_actors_across_the_road(study, tmp_path, monkeypatch):
    """The y range (stretched for the plans' shifts) covers the actors the student saw too: in a
    junction they stand 15 m beside the ego, where a range fitted to the plans alone left them out."""
    import polars as pl

    from rogctl.core.report import figures

    shutil.copytree(study, tmp_path / "study")
    path = tmp_path / "study" / "collect_solvability.parquet"
    df = pl.read_parquet(path)
    obs = np.stack(df["obs"].to_numpy()).copy()
    obs[:, 1] = 15.0 / 20.0  # the one vehicle: 15 m to the left
    write_table(path, df.with_columns(pl.Series("obs", list(obs.astype(np.float32)))).to_dict(as_series=False), "samples",
                build_provenance(["rogctl", "collect"], profile="synthetic", extra=featurizer_metadata(FeaturizerConfig())))
    drawn = []
    monkeypatch.setattr(figures, "_save", lambda fig, out: drawn.append(fig) or out)
    figures.draw_event(Artifacts(tmp_path / "study"), "0", tmp_path / "out")
    ax = drawn[0].axes[0]
    lo, hi = ax.get_ylim()
    corners = np.concatenate([patch.get_xy()[:, 1] for patch in ax.patches])
    assert corners.max() > 14.0 and lo <= corners.min() and corners.max() <= hi


def test_the_replan_figure_draws_the_recorded_ego_path_in_the_takeover_frame(study, tmp_path, monkeypatch):
    """The ego path is the samples' own world poses, in the ego frame at the takeover: the synthetic
    ego drives 2 m a frame along x, so the path lies at x = 2 · (frame − takeover frame), y = 0."""
    from rogctl.core.report import figures

    drawn = []
    monkeypatch.setattr(figures, "_save", lambda fig, out: drawn.append(fig) or out)
    figures.draw_event(Artifacts(study), "0", tmp_path / "out")
    (path,) = [line for line in drawn[0].axes[0].get_lines() if line.get_label() == "ego path (recorded poses)"]
    rows = figures.event_samples(Artifacts(study), figures.resolve_event(Artifacts(study), "0"))
    takeover = rows["frame"][int(np.argmin(np.abs(rows["frames_to_event"].to_numpy())))]
    np.testing.assert_allclose(path.get_xdata(), 2.0 * (rows["frame"].to_numpy() - takeover), atol=1e-9)
    np.testing.assert_allclose(path.get_ydata(), 0.0, atol=1e-9)


def test_an_event_both_runs_have_is_named_with_its_run(tmp_path):
    """Both runs number their events per route from 0: ROUTE:EVENT may name two takeovers."""
    from rogctl.core.report.figures import resolve_event

    write_table(tmp_path / "collect_solvability.takeovers.parquet", [_takeover(0, "replan_success"), _takeover(1, "restart")], "takeovers", PROV)
    write_table(tmp_path / "collect_infraction.takeovers.parquet", [_takeover(0, "collision_vehicle")], "takeovers", PROV)
    art = Artifacts(tmp_path)
    with pytest.raises(UnknownEvent, match="in both runs; name one: solvability:train/cut_in/1:0, infraction:train/cut_in/1:0"):
        resolve_event(art, "train/cut_in/1:0")
    assert resolve_event(art, "infraction:train/cut_in/1:0").row["outcome"] == "collision_vehicle"
    assert resolve_event(art, "solvability:train/cut_in/1:0").row["outcome"] == "replan_success"
    assert resolve_event(art, "train/cut_in/1:1").run == "solvability"  # one run alone has it
    with pytest.raises(UnknownEvent) as refused:
        resolve_event(art, "infraction:train/cut_in/1:1")
    valid = str(refused.value).split("valid: ")[1].split(", ")
    assert len(valid) == len(set(valid)) and "infraction:train/cut_in/1:0" in valid


_NUMBER = re.compile(r"(?<![\w.])-?\d+(?:\.\d+)?(?![\w.])")


def _numbers_of_markdown_rows(md: str) -> list[str]:
    rows = [line for line in md.splitlines() if line.startswith("|") and not re.fullmatch(r"\|[\s:|-]+\|", line)]
    return [n for line in rows for n in _NUMBER.findall(line.replace("−", "-"))]


def _numbers_of_latex_rows(tex: str) -> list[str]:
    rows = [line for body in re.findall(r"\\begin\{tabular\}(.*?)\\end\{tabular\}", tex, flags=re.S) for line in body.splitlines()
            if line.endswith(r"\\") and r"\multicolumn" not in line]  # fmt: skip
    return [n for line in rows for n in _NUMBER.findall(line.replace("$-$", "-"))]


@pytest.mark.e2e
@pytest.mark.parametrize("name", TABLES)
def test_markdown_and_latex_of_a_table_show_the_same_numbers(reports, name):
    """The two renderings of each table come from one ReportTable: every number of the Markdown rows
    (headers, cells, CIs, counts) appears in the LaTeX rows, in the same order — and there are numbers."""
    md = _numbers_of_markdown_rows((reports / "tables" / f"{name}.md").read_text())
    tex = _numbers_of_latex_rows((reports / "tables" / f"{name}.tex").read_text())
    assert len(md) >= 20 and md == tex
    assert not list(reports.rglob("*.tmp*"))  # no half-written output left behind


@pytest.mark.e2e
@pytest.mark.parametrize("name", ["ttc_shift", "scores", "training", "replan_0", "replan_train_hard_brake_2_0"])
def test_figures_are_nonblank_pictures_of_readable_size(reports, name):
    img = mpimg.imread(reports / "figures" / f"{name}.png")
    assert img.shape[0] >= 400 and img.shape[1] >= 800, img.shape
    assert img[..., :3].std() > 0.05  # not a blank canvas


@pytest.mark.e2e
@pytest.mark.parametrize("name", TABLES)
def test_latex_tables_have_balanced_booktabs_rules(reports, name):
    tex = (reports / "tables" / f"{name}.tex").read_text()
    tabulars = re.findall(r"\\begin\{tabular\}(.*?)\\end\{tabular\}", tex, flags=re.S)
    assert tabulars and tex.count(r"\begin{tabular}") == len(tabulars) == tex.count(r"\end{tabular}")
    for body in tabulars:
        for rule in (r"\toprule", r"\midrule", r"\bottomrule"):
            assert body.count(rule) == 1, (name, rule)
        # every row has as many cells as the column spec says
        spec = re.match(r"\{@\{\}([lcr]+)@\{\}\}", body).group(1)
        for line in body.splitlines():
            if line.endswith(r"\\") and r"\multicolumn" not in line:
                assert line.count(" & ") == len(spec) - 1, line
    assert tex.count(r"\begin{table}") == tex.count(r"\end{table}") == 1
    unescaped = re.sub(r"\\[{}]", "", tex)  # \{ and \} are literal braces
    depth = np.cumsum([{"{": 1, "}": -1}.get(ch, 0) for ch in unescaped])
    assert depth.min() >= 0 and depth[-1] == 0, "unbalanced braces"
    text = "\n".join(line for line in tex.splitlines() if not line.lstrip().startswith("%"))
    assert not re.search(r"[<>]", re.sub(r"\$[^$]*\$", "", text)), "a bare < or > prints as ¡ or ¿ in text mode"


@pytest.mark.e2e
@pytest.mark.parametrize("name,drivers", [("main", MAIN_DRIVERS), ("ablation", ("pretrained", "abl_no_expansion", "abl_no_solvability",
                                                                                  "abl_no_fov", "post_only", "pdm_dagger", "rog_dagger"))])
def test_latex_has_one_row_per_driver(reports, name, drivers):
    tex = (reports / "tables" / f"{name}.tex").read_text()
    rows = [line for line in tex.splitlines() if line.endswith(r"\\") and r"\multicolumn" not in line][1:]  # minus the header
    assert len(rows) == len(drivers)
    for d in drivers:
        assert sum(line.startswith(latex_escape(DRIVERS[d]) + " &") for line in rows) == 1, d


@pytest.mark.e2e
def test_main_table_shows_the_known_paired_gain(reports):
    md = (reports / "tables" / "main.md").read_text()
    row = next(line for line in md.splitlines() if line.startswith("| RoG-DAgger (full)"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[7].startswith("+20.0"), cells  # id DS, paired vs the pre-trained student
    assert cells[8].startswith("+20.0"), cells  # long DS
    assert cells[3] == str(N_ID)


@pytest.mark.e2e
def test_diagnose_table_has_measured_and_paper_rates(reports):
    md = (reports / "tables" / "diagnose.md").read_text()
    assert "| Pre-takeover | 20 | 120 | 60 | 50.00" in md
    assert "| Pre-takeover | 40 | 240 | 72 | 30.00" in md
    assert "| Post-takeover | 40 | 240 | 0 | 0.00" in md
    for paper in ("43.18", "29.58", "0.47"):
        assert paper in md
    assert "paper" in md.lower()


@pytest.mark.e2e
def test_data_table_counts_phases_triggers_and_filter_rules(reports):
    md = (reports / "tables" / "data.md").read_text()
    assert "| Pre-takeover | 40 | 30 | 30.0 |" in md
    assert "| Post-takeover | 160 | 70 | 70.0 |" in md
    assert "| Replan success |" not in md  # sub-rows are indented
    assert "&emsp;Replan success | 1 | 40 | 30 | 30.0 |" in md
    # the paper's rows are all there, an event type that never happened with zeros
    assert "&emsp;Out-of-lane infraction | 0 | 0 | 0 | 0.0 |" in md and "&emsp;Repeated replan success | 0 | 0 | 0 | 0.0 |" in md
    assert "| Restart | 1 | 80 | 0 | 0.0 |" in md and "&emsp;Restart" not in md  # restart has no event types below it
    assert "| stuck event (mean speed < 0.5 m/s) | 80 | 40.0 |" in md
    assert "| post | 100 |" in md and "| pretrain | 33 |" in md


@pytest.mark.e2e
def test_failures_table_splits_collisions_by_kind(reports):
    md = (reports / "tables" / "failures.md").read_text()
    assert "12 of 12 routes failed" in md  # the pre-trained student never reaches DS 50
    assert "| Collision with vehicle | 6 | 50.0" in md and "| Red light | 6 | 50.0" in md


@pytest.mark.e2e
def test_readme_lists_each_input_with_sha256_schema_and_command(reports, study):
    readme = (reports / "README.md").read_text()
    assert sha256_file(study / "eval" / "pretrained_id.parquet") in readme
    assert "eval_routes/1" in readme and "samples/2" in readme and "diagnose/1" in readme
    assert "rogctl report --data" in readme and "synthetic" in readme
    for name in ("main.md", "ttc_shift.png", "replan_0.png", "claims.md"):
        assert name in readme


# ------------------------------------------------------------------------------------------------------
# claims
# ------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "mean,lo,hi,sign,expected",
    [
        (5.0, 1.0, 9.0, +1, HOLDS),
        (0.0, -1.0, 1.0, +1, NOT_SIGNIFICANT),
        (-5.0, -9.0, -1.0, +1, REVERSED),
        (-5.0, -9.0, -1.0, -1, HOLDS),
        (5.0, 1.0, 9.0, -1, REVERSED),
        (0.0, 0.0, 0.0, +1, NOT_SIGNIFICANT),  # a CI touching 0 is not significant
        (2.0, 0.0, 4.0, +1, NOT_SIGNIFICANT),
        (float("nan"), float("nan"), float("nan"), +1, UNDEFINED),
    ],
)
def test_verdict_compares_the_ci_with_zero_on_the_expected_side(mean, lo, hi, sign, expected):
    assert verdict(mean, lo, hi, sign) == expected


def test_verdict_refuses_a_sign_other_than_plus_or_minus_one():
    with pytest.raises(ValueError, match="expected_sign"):
        verdict(1.0, 0.5, 1.5, 0)


def test_claims_on_known_effects(study):
    claims = measure_claims(Artifacts(study), seed=0)
    got: dict[str, list[str]] = {}
    for c in claims:
        got.setdefault(c.id, []).append(c.verdict)
    assert got["C1"] == [HOLDS, HOLDS]  # 30 − 0 pp and 50 − 30 pp
    assert got["C2"][0] == HOLDS  # +20 DS
    assert got["C3"][0] == NOT_SIGNIFICANT  # zero mean difference
    assert got["C4"][0::2] == [HOLDS] * 3  # DS: each ablation 10 below the full method
    assert got["C5"][0] == REVERSED  # post-only is 10 above the full method here
    assert got["C6"] == [HOLDS]  # RoG-Expert 5 below PDM-Lite
    assert got["C7"] == [HOLDS]  # +15 on generalization vs +2 on base
    assert got["C8"] == [HOLDS]
    assert got["C9"] == [HOLDS]  # 20 % vs 1 % of frames at TTC ≤ 2 s
    c2 = next(c for c in claims if c.id == "C2")
    assert c2.estimate.mean == pytest.approx(20.0) and c2.estimate.n == N_ID
    c9 = next(c for c in claims if c.id == "C9")
    assert c9.estimate.mean == pytest.approx(19.0)


def test_claims_without_inputs_say_which_make_target_builds_them(tmp_path):
    claims = measure_claims(Artifacts(tmp_path), seed=0)
    assert {c.verdict for c in claims} == {MISSING}
    c2 = next(c for c in claims if c.id == "C2")
    assert f"make D={tmp_path.as_posix()} {tmp_path.as_posix()}/eval/rog_dagger_id.parquet" in c2.missing


@pytest.mark.e2e
def test_claims_table_shows_verdicts(reports):
    md = (reports / "tables" / "claims.md").read_text()
    for word in (HOLDS, NOT_SIGNIFICANT, REVERSED):
        assert f"| {word} |" in md
    assert md.count("| C4 |") == 6


# ------------------------------------------------------------------------------------------------------
# errors and partial studies
# ------------------------------------------------------------------------------------------------------
def test_missing_required_artifact_exits_2_naming_the_make_target(study, tmp_path, capsys):
    partial = tmp_path / "data"
    (partial / "eval").mkdir(parents=True)
    (partial / "eval" / "pdm_lite_id.parquet").write_bytes((study / "eval" / "pdm_lite_id.parquet").read_bytes())
    code, _, err = rogctl(["report", "--data", partial, "--out", tmp_path / "out", "--table", "main"], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert f"pretrained_id.parquet is missing; build it with `make D={partial} {partial}/eval/pretrained_id.parquet`" in lines[0]


def test_partial_study_renders_the_rows_that_exist_and_skips_the_rest(study, tmp_path, capsys):
    partial = tmp_path / "data"
    (partial / "eval").mkdir(parents=True)
    for name in ("pdm_lite_id.parquet", "rog_id.parquet"):
        (partial / "eval" / name).write_bytes((study / "eval" / name).read_bytes())
    code, _, err = rogctl(["report", "--data", partial, "--out", tmp_path / "out", "--tables"], capsys)
    assert code == 0, err
    main_md = (tmp_path / "out" / "tables" / "main.md").read_text()
    assert "PDM-Lite (privileged)" in main_md and "RoG-Expert (privileged)" in main_md and "Pre-trained student |" not in main_md
    assert not (tmp_path / "out" / "tables" / "ood.md").exists()
    assert "table ood skipped" in (tmp_path / "out" / "README.md").read_text()
    claims = (tmp_path / "out" / "tables" / "claims.md").read_text()
    assert f"missing input (`make D={partial} {partial}/eval/rog_dagger_id.parquet`" in claims
    readme = (tmp_path / "out" / "README.md").read_text()
    assert f"artifacts under `{partial}/`" in readme and f"`make tables figures D={partial}`" in readme


def test_unknown_event_exits_2_listing_valid_ones(study, tmp_path, capsys):
    code, _, err = rogctl(["report", "--data", study, "--out", tmp_path, "--event", "nope:3"], capsys)
    assert code == 2
    assert "unknown event 'nope:3'" in err and "train/cut_in/1:0" in err and len(err.strip().splitlines()) == 1
    code, _, err = rogctl(["report", "--data", study, "--out", tmp_path, "--event", "7"], capsys)
    assert code == 2 and "0 … 1" in err
    assert not list(tmp_path.iterdir())  # refused before anything was written


def _takeover(event_id: int, outcome: str) -> dict:
    return {"run_id": "run", "route_id": "train/cut_in/1", "event_id": event_id, "trigger": "solvability", "outcome": outcome,
            "frame": 100, "actor_id": 1, "actor_visible": True, "pre_frames": 0, "post_frames": 40}


def test_figures_draw_the_first_successful_replanning_event(tmp_path):
    table = tmp_path / "collect_solvability.takeovers.parquet"
    with pytest.raises(MissingArtifact):
        representative_event(Artifacts(tmp_path))
    for outcomes, expected in ((["replan_failure", "restart", "replan_success", "replan_success"], "2"),
                               (["replan_failure", "repeated_replan_success"], "0"), (["replan_success"], "0")):
        write_table(table, [_takeover(e, o) for e, o in enumerate(outcomes)], "takeovers", PROV)
        assert representative_event(Artifacts(tmp_path)) == expected, outcomes
    write_table(table, [], "takeovers", PROV)
    with pytest.raises(UnknownEvent, match="has no takeovers"):
        representative_event(Artifacts(tmp_path))


@pytest.mark.e2e
def test_report_figures_include_a_replanning_event_or_say_why_not(study, tmp_path, capsys):
    code, _, err = rogctl(["report", "--data", study, "--out", tmp_path / "out", "--figures"], capsys)
    assert code == 0, err
    assert (tmp_path / "out" / "figures" / "replan_0.png").is_file()  # the study's takeover 0 replanned with success
    assert "replan_0.png" in (tmp_path / "out" / "README.md").read_text()
    partial = tmp_path / "data"
    shutil.copytree(study, partial, ignore=shutil.ignore_patterns("*takeovers*"))
    code, _, err = rogctl(["report", "--data", partial, "--out", tmp_path / "partial", "--figures"], capsys)
    assert code == 0, err
    assert (tmp_path / "partial" / "figures" / "scores.png").is_file()
    assert not list((tmp_path / "partial" / "figures").glob("replan_*"))
    assert "figure replan skipped" in err and "collect_solvability.takeovers.parquet" in err


def test_unknown_table_name_exits_2(study, tmp_path, capsys):
    code, _, err = rogctl(["report", "--data", study, "--out", tmp_path, "--table", "nope"], capsys)
    assert code == 2 and "valid: main, ood" in err


def test_same_seed_gives_identical_tables(study, tmp_path, capsys):
    for out in ("a", "b"):
        code, _, err = rogctl(["report", "--data", study, "--out", tmp_path / out, "--table", "ood", "--table", "abilities"], capsys)
        assert code == 0, err
    for name in ("ood.md", "abilities.tex"):
        assert (tmp_path / "a" / "tables" / name).read_text() == (tmp_path / "b" / "tables" / name).read_text()


def test_cost_scales_measured_seconds_per_scenario_type_to_the_paper_routes(tmp_path):
    """Per-type mean seconds applied to the paper profile's routes; an unmeasured type costs the mean
    route; wall time = core-seconds / cores, never below the longest route; trainings scale with data."""
    from rogctl.core.report.cost import stage_costs
    from rogctl.core.sim.benchmarks import benchmark_routes
    from rogctl.core.sim.scenarios import SCENARIO_TYPES
    from rogctl.profiles import load_profile

    walls = {"train/cut_in/2000": 2.0, "train/cut_in/2001": 4.0, "train/highway_dense/100000": 10.0}
    prov = build_provenance(["rogctl", "collect"], profile="quick", extra={"route_wall_s": walls, **featurizer_metadata(FeaturizerConfig())})
    write_table(tmp_path / "pretrain.parquet", [_sample("train/cut_in/2000", 0, "pretrain")], "samples", prov)
    log = [{"step": 1, "epoch": 0, "loss": 1.0, "loss_geo": 0.5, "loss_temp": 0.5, "val_loss": 1.0, "lr": 1e-3}]
    write_table(tmp_path / "models" / "pretrained.log.parquet", log, "train_log", build_provenance(["rogctl", "finetune"], profile="quick", extra={"train_wall_s": 60.0}))
    stages = {s.artifact: s for s in stage_costs(Artifacts(tmp_path))}
    collect, train = stages["pretrain.parquet"], stages["models/pretrained.log.parquet"]
    per_type = len(benchmark_routes("train", load_profile("paper"))) // len(SCENARIO_TYPES)
    expected = per_type * (3.0 + 10.0 + (len(SCENARIO_TYPES) - 2) * 16.0 / 3)
    assert collect.paper_core_s == pytest.approx(expected) and collect.measured_s == 16.0 and collect.routes == 3
    assert collect.wall_h(2) == pytest.approx(expected / 2 / 3600) and collect.wall_h(10**6) == pytest.approx(10.0 / 3600)
    paper, quick = load_profile("paper"), load_profile("quick")
    ratio = len(benchmark_routes("train", paper)) / len(benchmark_routes("train", quick))
    epochs = paper["finetune"]["pretrain_epochs"] / quick["finetune"]["pretrain_epochs"]
    assert train.paper_core_s == pytest.approx(60.0 * ratio * epochs) and train.wall_h(256) == train.wall_h(2)
    # a pre-training of fewer epochs than the paper's (tiny: 2 against 30) costs 15× more there
    tiny = str(Path(__file__).parent / "data" / "tiny.toml")
    write_table(tmp_path / "models" / "pretrained.log.parquet", log, "train_log", build_provenance(["rogctl", "finetune"], profile=tiny, extra={"train_wall_s": 60.0}))
    train = {s.artifact: s for s in stage_costs(Artifacts(tmp_path))}["models/pretrained.log.parquet"]
    tiny_ratio = len(benchmark_routes("train", paper)) / len(benchmark_routes("train", load_profile(tiny)))
    assert load_profile(tiny)["finetune"]["pretrain_epochs"] == 2
    assert train.paper_core_s == pytest.approx(60.0 * tiny_ratio * 30 / 2)


@pytest.mark.e2e
def test_readme_states_the_paper_profile_cost(reports):
    readme = (reports / "README.md").read_text()
    assert "## What the paper profile costs" in readme and "256 cores" in readme
    assert "| total |" in readme  # the whole study's wall time per core count


def test_make_targets_of_siblings_and_logs_are_their_main_files():
    assert make_target("eval/rog_id.frames.parquet") == "data/eval/rog_id.parquet"
    assert make_target("collect_solvability.takeovers.parquet") == "data/collect_solvability.parquet"
    assert make_target("models/pretrained.log.parquet") == "data/models/pretrained.pt"
    assert make_target("diagnose.parquet") == "data/diagnose.parquet"


def test_make_commands_point_the_makefile_at_the_data_folder_and_its_profile(tmp_path):
    """The Makefile's own ``data`` needs no variables; another folder is its D, with the built-in
    profile its pre-training data was made with (as ``make paper``: D=data/paper PROFILE=paper)."""
    assert Artifacts(Path("data")).make_command("eval/rog_id.events.parquet") == "make data/eval/rog_id.parquet"
    paper = tmp_path / "paper"
    assert Artifacts(paper).make_command("diagnose.parquet") == f"make D={paper} {paper}/diagnose.parquet"  # profile unknown
    write_table(paper / "pretrain.parquet", [_sample("train/cut_in/2000", 0, "pretrain")], "samples", build_provenance(["rogctl"], profile="paper"))
    assert Artifacts(paper).make_command("models/pretrained.log.parquet") == f"make D={paper} PROFILE=paper {paper}/models/pretrained.pt"
    tiny = tmp_path / "tiny"  # a profile file: the command cannot name it, the user knows it
    write_table(tiny / "pretrain.parquet", [_sample("train/cut_in/2000", 0, "pretrain")], "samples", build_provenance(["rogctl"], profile="tiny"))
    assert Artifacts(tiny).make_command("post.parquet") == f"make D={tiny} {tiny}/post.parquet"


# ------------------------------------------------------------------------------------------------------
# the replanning-event geometry
# ------------------------------------------------------------------------------------------------------
@pytest.mark.e2e
def test_ood_class_table_is_the_harmonic_mean_of_ds_and_sr(reports, study):
    import polars as pl

    from rogctl.core.sim.scenarios import VARIANTS

    def class_hms(driver: str) -> dict[str, float]:
        gen = pl.read_parquet(study / "eval" / f"{driver}_ood.parquet").filter(pl.col("split") == "generalization")
        gen = gen.with_columns(pl.col("variant").replace_strict({n: v.ood_class for n, v in VARIANTS.items()}).alias("ood_class"))
        out = {}
        for (c,), part in gen.group_by("ood_class"):
            ds, sr = part["ds"].mean(), 100.0 * part["success"].mean()
            out[c] = 2 * ds * sr / (ds + sr) if ds + sr > 0 else 0.0
        return out

    md = (reports / "tables" / "ood_scenarios.md").read_text()
    header = next(line for line in md.splitlines() if line.startswith("| Method"))
    names = [c.strip().removeprefix("Gen. HM(DS, SR) ") for c in header.strip("|").split("|")]
    cells = lambda prefix: [c.strip() for c in next(l for l in md.splitlines() if l.startswith(prefix)).strip("|").split("|")]  # noqa: E731,E741
    full, pre = class_hms("rog_dagger"), class_hms("pretrained")
    row, delta = cells("| RoG-DAgger (full)"), cells("| Δ RoG-DAgger")
    for c, hm in full.items():
        assert float(row[names.index(c)].split()[0]) == pytest.approx(hm, abs=0.05), c
        assert float(delta[names.index(c)].split()[0].replace("−", "-")) == pytest.approx(hm - pre[c], abs=0.05), c
    mean_delta = np.mean(list(full.values())) - np.mean(list(pre.values()))
    assert float(delta[names.index("Mean")].split()[0].replace("−", "-")) == pytest.approx(mean_delta, abs=0.05)
    assert "Base SR" in md and "Gen. SR" in md  # the per-scenario panel has both metrics, as the paper's


@pytest.mark.e2e
def test_ttc_figure_plots_shares_of_all_frames(study, monkeypatch, tmp_path):
    import matplotlib.axes

    from rogctl.core.report.figures import draw_ttc_shift

    drawn = []
    original = matplotlib.axes.Axes.hist

    def recording(self, x, *args, **kwargs):
        drawn.append((np.asarray(x), kwargs.get("weights"), kwargs.get("density")))
        return original(self, x, *args, **kwargs)

    monkeypatch.setattr(matplotlib.axes.Axes, "hist", recording)
    draw_ttc_shift(Artifacts(study), tmp_path / "ttc.png")
    pre = drawn[0]  # the pre-training data: 1 critical frame of 100
    assert not pre[2] and pre[1] is not None and pre[1].sum() == pytest.approx(1.0)  # 1 % of its frames, not a density of 1


def test_identical_results_of_two_drivers_get_identical_intervals(study, tmp_path):
    """The report's bootstrap streams leave the driver out: the same routes and scores give the same
    CIs whoever drove (common random numbers), here in the OOD and abilities tables."""
    import polars as pl

    from rogctl.core.report.tables import build_abilities, build_ood

    shutil.copytree(study, tmp_path / "study")
    for bench in ("ood", "id"):
        src = tmp_path / "study" / "eval" / f"rog_dagger_{bench}.parquet"
        dst = tmp_path / "study" / "eval" / f"pretrained_{bench}.parquet"
        df = pl.read_parquet(src).with_columns(pl.lit("pretrained").alias("driver"))
        write_table(dst, df.to_dict(as_series=False), "eval_routes", PROV)
    art = Artifacts(tmp_path / "study")
    for table in (build_ood(art, 0), build_abilities(art, 0)):
        rows = {}
        for tab in table.tabulars:
            for r in tab.rows:
                if isinstance(r, list) and r and str(r[0]) in (DRIVERS["rog_dagger"], DRIVERS["pretrained"]):
                    # the driver's own estimates (a Difference compares it to the pre-trained student)
                    rows.setdefault(str(r[0]), []).append([str(c) for c in r[1:] if c is not None and type(c).__name__ != "Difference"])
        assert rows[DRIVERS["rog_dagger"]] == rows[DRIVERS["pretrained"]], table.name
