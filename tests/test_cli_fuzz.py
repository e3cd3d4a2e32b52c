"""Random option values thrown at every command: whatever hypothesis draws, no traceback escapes; a
refusal is one line with exit code 2 and leaves no file behind.

Outputs of the long stages point at files that already exist, so a drawn combination that happens to
be valid stops at the overwrite check (exit 2) instead of simulating; filter, mix, render, scenarios
and report may also run for real on the tiny inputs.
"""

from __future__ import annotations

import contextlib
import io
import os
import shutil

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rogctl.cli import main
from test_bad_input import TINY, make_inputs

text = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=12)
integers = st.one_of(st.integers(-3, 5), st.sampled_from([-1, 0, 401, 2**31, 10**19, 10**30])).map(str) | st.sampled_from(["", "1.5", "1e3", "nan", "-", "٣", "0x10"]) | text
floats = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.sampled_from(["0", "-1", "1e-12", "inf", "nan", "1,5"]), text)
names = lambda *valid: st.sampled_from(valid) | text  # noqa: E731
FILES = ["samples.parquet", "empty.parquet", "nan.parquet", "other_featurizer.parquet", "garbage.parquet", "plain.parquet", "eval.parquet",
         "samples_v99.parquet", "model.pt", "other_featurizer.pt", "edited.pt", "pickle.pt", "tampered.pt", "truncated.pt", "garbage.pt", "absent.pt", "absent.parquet"]
paths = st.sampled_from(FILES).map(lambda name: f"{{in}}/{name}") | text
profiles = st.sampled_from([TINY, "nope", "{in}/bad.toml", "{in}/incomplete.toml", "{in}/absent.toml"]) | text
flag = st.just(None)
BACKEND = {"--backend": names("local", "ray"), "--address": text | st.just("127.0.0.1:1")}

# option → values; a None value is a flag. Outputs are fixed per command (see the module docstring).
COMMANDS = {
    "evaluate": ({"--out": st.just("{in}/existing.parquet")}, {
        "--driver": names("pdm_lite", "rog", "{in}/model.pt", "{in}/garbage.pt", "{in}/absent.pt"), "--benchmark": names("id", "long", "ood", "train"),
        "--profile": profiles, "--workers": integers, "--max-frames": integers, "--seed": integers,
        "--no-expansion": flag, "--no-fov-alignment": flag, **BACKEND}),
    "collect": ({"--out": st.just("{in}/existing.parquet")}, {
        "--driver": names("expert"), "--trigger": names("infraction", "solvability"), "--model": paths, "--expert": names("pdm_lite", "rog"),
        "--pre-window": integers, "--post-window": integers, "--profile": profiles, "--benchmark": names("train", "id"),
        "--every": integers, "--workers": integers, "--max-frames": integers, "--seed": integers, "--no-expansion": flag, **BACKEND}),
    "diagnose": ({"--out": st.just("{in}/existing.parquet")}, {
        "--model": paths, "--window": integers, "--post-window": integers, "--profile": profiles, "--benchmark": names("train"),
        "--workers": integers, "--max-frames": integers, **BACKEND}),
    "finetune": ({"--out": st.sampled_from(["{in}/existing.pt", "{scratch}/m.txt"])}, {
        "--init": paths, "--from-scratch": flag, "--profile": profiles, "--epochs": integers, "--batch-size": integers, "--lr": floats,
        "--seed": integers, "--max-steps": integers}),
    "filter": ({"--out": st.sampled_from(["{in}/existing.parquet", "{scratch}/f.parquet"])}, {"--no-observability-filter": flag}),
    "mix": ({"--out": st.sampled_from(["{in}/existing.parquet", "{scratch}/x.parquet"])}, {
        "--pretrain": paths, "--ratio": st.sampled_from(["3:1", "0:1", "1:0", "-1:2", "1:1:1", ":", "a:b", "10**9:1"]) | text,
        "--post-only": flag, "--phase": names("pre", "post"), "--seed": integers}),
    "render": ({"--out": st.sampled_from(["{scratch}/s.png", "{scratch}/s.jpg"])}, {
        "--scenario": names("cut_in", "roundabout"), "--seed": integers, "--variant": names("base"),
        "--frames": st.sampled_from(["-3", "0", "2", "2001", "x"])}),
    "scenarios": ({}, {"--benchmark": names("train", "id", "long", "ood"), "--profile": profiles}),
    "report": ({"--out": st.just("{scratch}/reports")}, {
        # no --event: run_report writes the tables before it resolves the event, so a bad event
        # is refused after files were written (reported to the report's owner)
        "--data": st.sampled_from(["{in}", "{in}/absent"]) | text, "--table": names("main", "claims", "ood"), "--seed": integers, "--tables": flag}),
}
REPEATABLE = ("--window", "--phase", "--table")
POSITIONAL = {"finetune": st.lists(paths, max_size=2), "filter": st.lists(paths, max_size=2), "mix": st.lists(paths, max_size=1)}


@st.composite
def command_lines(draw) -> list[str]:
    command = draw(st.sampled_from(sorted(COMMANDS)))
    fixed, options = COMMANDS[command]
    argv = [command, *draw(POSITIONAL.get(command, st.just([])))]
    chosen = draw(st.lists(st.sampled_from(sorted(options)), unique=True, max_size=len(options)))
    for option in chosen:
        if options[option] is flag:
            argv.append(option)
            continue
        repeats = draw(st.integers(1, 2)) if option in REPEATABLE else 1
        for _ in range(repeats):
            argv += [option, draw(options[option])]
    for option, value in fixed.items():
        argv += [option, draw(value)]
    return argv


@pytest.fixture(scope="module")
def places(tmp_path_factory):
    return make_inputs(tmp_path_factory.mktemp("inputs")), tmp_path_factory.mktemp("scratch")


def test_random_options_never_raise_a_traceback(places):
    inputs, scratch = places

    @settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(command_lines())
    def check(argv):
        args = [a.replace("{in}", str(inputs)).replace("{scratch}", str(scratch)) for a in argv]
        before = sorted(p.name for p in inputs.iterdir())
        out, err = io.StringIO(), io.StringIO()
        cwd = os.getcwd()
        os.chdir(scratch)  # default outputs (data/..., reports/) land here
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                try:
                    main(args)
                    code = 0
                except SystemExit as exc:
                    code = exc.code
        finally:
            os.chdir(cwd)
            left = sorted(p.name for p in scratch.iterdir())
            for leftover in scratch.iterdir():  # what a successful run wrote (render, filter, mix, report)
                shutil.rmtree(leftover) if leftover.is_dir() else leftover.unlink()
        err_text = err.getvalue()
        assert "Traceback" not in out.getvalue() + err_text, args
        assert code in (0, 2), (args, code, err_text)
        if code == 2:
            lines = [line for line in err_text.splitlines() if line.strip()]
            assert len(lines) == 1, (args, err_text)
            assert left == [], (args, left, "a refused command left files behind")
        assert sorted(p.name for p in inputs.iterdir()) == before, args

    check()
