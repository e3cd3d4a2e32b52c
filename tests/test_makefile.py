"""The study as the Makefile runs it: every route stage (collect, diagnose, evaluate) fans out as
``WORKERS`` / ``BACKEND`` / ``ADDRESS`` say (README: ``make paper BACKEND=ray``)."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.skipif(shutil.which("make") is None, reason="needs GNU make")
@pytest.mark.parametrize(
    "variables,options",
    [
        ([], "--workers 2 --backend local"),
        (["WORKERS=4", "BACKEND=ray"], "--workers 4 --backend ray"),
        (["BACKEND=ray", "ADDRESS=auto"], "--workers 2 --backend ray --address auto"),
    ],
)
def test_every_route_stage_of_the_study_gets_the_fan_out_options(tmp_path, variables, options):
    dry_run = subprocess.run(
        ["make", "--no-print-directory", "-n", "-C", str(ROOT), "study", "PROFILE=quick", f"D={tmp_path}", *variables],
        capture_output=True, text=True, check=True,
    ).stdout
    stages = [line for line in dry_run.splitlines() if re.search(r"rogctl (collect|diagnose|evaluate) ", line)]
    evaluations = [line for line in stages if "rogctl evaluate " in line]
    assert len(evaluations) == 27 and len(stages) > len(evaluations)  # 9 drivers × 3 benchmarks, + collect/diagnose
    for line in stages:
        assert options in line, line
        if "--address" not in options:
            assert "--address" not in line


@pytest.mark.skipif(shutil.which("make") is None, reason="needs GNU make")
def test_only_the_fov_ablation_and_the_pdm_lite_baseline_skip_the_observability_filter(tmp_path):
    """The observability rule is part of FoV alignment (paper Sec. 3.4: it makes the RoG-Expert): the
    −FoV ablation and the conventional PDM-Lite DAgger baseline filter without it, every other run with it."""
    dry_run = subprocess.run(
        ["make", "--no-print-directory", "-n", "-C", str(ROOT), "study", "PROFILE=quick", f"D={tmp_path}"],
        capture_output=True, text=True, check=True,
    ).stdout
    filters = {re.search(r"--out (\S+)", line).group(1): line for line in dry_run.splitlines() if "rogctl filter " in line}
    without = {Path(out).parent.name for out, line in filters.items() if "--no-observability-filter" in line}
    assert len(filters) == 5 and without == {"abl_no_fov", "pdm_dagger"}, filters


@pytest.mark.skipif(shutil.which("make") is None, reason="needs GNU make")
def test_the_scale_benchmarks_study_run_counts_are_the_makefiles(tmp_path):
    """benchmarks/scale.py estimates the paper study from its route-runs per stage: the same as make runs."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("scale_benchmark", ROOT / "benchmarks" / "scale.py")
    scale = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(scale)
    dry_run = subprocess.run(
        ["make", "--no-print-directory", "-n", "-C", str(ROOT), "study", "PROFILE=quick", f"D={tmp_path}"],
        capture_output=True, text=True, check=True,
    ).stdout.splitlines()
    count = lambda pattern: sum(1 for line in dry_run if re.search(pattern, line))  # noqa: E731
    runs = scale.STUDY_RUNS
    assert count(r"rogctl collect --trigger ") == runs["train"]["collect_dagger"]
    assert count(r"rogctl collect --driver expert ") == runs["train"]["collect_expert"]
    assert count(r"rogctl diagnose ") == runs["train"]["diagnose"]
    for bench in ("id", "long", "ood"):
        assert count(rf"rogctl evaluate .*--benchmark {bench} ") == runs[bench]
