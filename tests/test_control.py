"""Controllers (DESIGN §5): path tracking error and per-row PID state."""

import numpy as np
import pytest

from rogctl.core.control import DrivingController, LateralController, PIDState, pid_step, pid_update
from rogctl.core.geometry import project_on_path, resample_path
from rogctl.core.kinematics import ego_step


def _track(path, v, frames, start_offset=0.5):
    ctrl = DrivingController()
    state = ctrl.initial_state(1)
    heading = np.arctan2(*(path[1] - path[0])[::-1])
    normal = np.array([-np.sin(heading), np.cos(heading)])
    p0 = path[0] + start_offset * normal
    ego = np.array([[p0[0], p0[1], heading, v]])
    errors = []
    for _ in range(frames):
        u, state = ctrl.controls(ego, path[None], np.array([v]), state)
        ego = ego_step(ego, u)
        errors.append(project_on_path(path[None], ego[:, :2])[1][0])
    return np.array(errors), ego


@pytest.mark.parametrize("v", [5.0, 10.0, 20.0])
def test_follows_straight_route(v):
    path = resample_path(np.array([[0.0, 0.0], [600.0, 0.0]]), 0.1)
    errors, ego = _track(path, v, int(200 / v / 0.05))
    assert np.abs(errors[len(errors) // 2 :]).max() < 0.3
    assert ego[0, 3] == pytest.approx(v, abs=0.5)


@pytest.mark.parametrize("radius,v", [(60.0, 8.0), (60.0, 12.0), (100.0, 15.0)])
def test_follows_curved_route(radius, v):
    th = np.linspace(0, 200 / radius, 4000)
    path = resample_path(np.stack([radius * np.sin(th), radius * (1 - np.cos(th))], -1), 0.1)
    errors, _ = _track(path, v, int(150 / v / 0.05))
    assert np.abs(errors[len(errors) // 2 :]).max() < 0.3


def test_pid_rows_are_independent():
    state = PIDState.zeros(3, 6)
    errors = np.array([[0.1, -0.5, 0.0], [0.2, -0.4, 0.0], [0.4, 0.3, 0.0]])
    for e in errors:
        out, state = pid_step(e, state, 1.0, 0.5, 2.0)
    single = PIDState.zeros(1, 6)
    for e in errors[:, 1]:
        out1, single = pid_step(np.array([e]), single, 1.0, 0.5, 2.0)
    assert out[1] == pytest.approx(out1[0])
    assert out[2] == pytest.approx(0.0)  # a row that saw no error stays at zero


def test_lateral_batch_matches_singles():
    rng = np.random.default_rng(1)
    lat = LateralController()
    paths = np.cumsum(rng.normal([1.0, 0.0], [0.05, 0.05], (4, 200, 2)), axis=1)
    ego = np.column_stack([rng.normal(0, 0.5, (4, 2)), rng.normal(0, 0.1, 4), rng.uniform(2, 20, 4)])
    steer, _ = lat(ego, paths, lat.initial_state(4))
    for i in range(4):
        s1, _ = lat(ego[i : i + 1], paths[i : i + 1], lat.initial_state(1))
        assert steer[i] == pytest.approx(s1[0])


def test_pid_update_of_one_window_equals_its_batch_row():
    """The compiled one-controller PID steps a window exactly like its row of the batch."""
    rng = np.random.default_rng(2)
    state = PIDState.zeros(3, 6)
    windows, totals, count = [np.zeros(6) for _ in range(3)], [0.0] * 3, 0
    for e in rng.normal(0.0, 1.0, (10, 3)):
        out, state = pid_step(e, state, 1.0, 0.5, 2.0)
        for i in range(3):
            out_i, totals[i], count_i = pid_update(windows[i], totals[i], count, float(e[i]), 1.0, 0.5, 2.0)
            assert out_i == out[i] and totals[i] == state.total[i]
        count = count_i
    np.testing.assert_array_equal(state.window, np.array(windows))
    assert state.count == count == 6


def test_hinted_lateral_step_equals_the_whole_path_search():
    """The rollout's search (around the last projection) steers exactly like the sim's whole-path one."""
    from rogctl.core.geometry import PathTable, nearest_vertex_segments
    from rogctl.core.kinematics import ego_step

    th = np.linspace(0, 1.5, 2000)
    path = resample_path(np.stack([40 * np.sin(th), 40 * (1 - np.cos(th))], -1), 0.1)
    lat = LateralController()
    ego = np.array([[0.0, 0.8, 0.1, 12.0]])
    s_sim, s_roll = lat.initial_state(1), lat.initial_state(1)
    table = PathTable(path[None])
    hint = nearest_vertex_segments(table.paths, ego[0, 0], ego[0, 1])[table.rows]
    for _ in range(60):
        steer, s_sim = lat(ego, path[None], s_sim)
        u = np.array([[0.3, 0.0, steer[0]]])
        steer_r, s_roll, hint = lat.step(table, ego[:, :2], ego[:, 2], ego[:, 3], s_roll, hint)
        assert steer_r[0] == steer[0]
        ego = ego_step(ego, u)
