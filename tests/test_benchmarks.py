"""Arithmetic of the benchmark scripts (their timings are measured by ``make bench``, never in tests)."""

import importlib.util
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

_SPEC = importlib.util.spec_from_file_location("scale_benchmark", Path(__file__).parents[1] / "benchmarks" / "scale.py")
scale = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(scale)


def test_speedup_parts_of_a_measured_run():
    # make bench at 6df7726: 1 worker 121.19 s wall, 118.75 s of routes; 2 workers 74.99 s, 140.58 s
    parts = scale.speedup_parts((121.19, 118.75), (74.99, 140.58))
    assert parts == {"route_time_1_over_n": 0.845, "busy_share_1": 0.98, "busy_share_n": 0.937}


@given(
    wall_n=st.floats(1.0, 1000.0),
    busy_n=st.floats(0.5, 1.0),
    slowdown=st.floats(0.3, 1.5),
    busy_1=st.floats(0.5, 1.0),
    workers=st.integers(1, 64),
)
def test_speedup_parts_multiply_to_the_speedup(wall_n, busy_n, slowdown, busy_1, workers):
    route_n = busy_n * workers * wall_n
    route_1 = slowdown * route_n
    wall_1 = route_1 / busy_1
    parts = scale.speedup_parts((wall_1, route_1), (wall_n, route_n), workers)
    product = workers * parts["route_time_1_over_n"] * parts["busy_share_n"] / parts["busy_share_1"]
    # each part is rounded to 3 decimals, off by at most 0.17 % (≥ 0.3) or 0.1 % (≥ 0.5)
    assert product == pytest.approx(wall_1 / wall_n, rel=5e-3)


def test_the_training_benchmark_writes_samples_of_the_current_schema(tmp_path):
    """``benchmarks/train.py`` writes its own training data: it must stay a valid ``samples`` table."""
    import numpy as np

    from rogctl.core.dataset import read_table
    from rogctl.core.policy.featurizer import FeaturizerConfig, obs_dim

    spec = importlib.util.spec_from_file_location("train_benchmark", Path(__file__).parents[1] / "benchmarks" / "train.py")
    train = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(train)
    config = FeaturizerConfig()
    obs, geo = np.zeros((3, obs_dim(config)), np.float32), np.ones((3, 20), np.float32)
    table = read_table(train.write_bench_samples(tmp_path / "s.parquet", obs, geo, 7, config), "samples")
    assert table.num_rows == 7 and table.column("geo").to_pylist()[4] == [1.0] * 20
