"""Student policy: FoV-restricted featurizer, PlanT-like model, checkpoint IO, student driver."""

from __future__ import annotations

import os
import pickle
from dataclasses import replace

import numpy as np
import pytest
import torch

from rogctl.core.driver import DriverOutput
from rogctl.core.geometry import make_boxes
from rogctl.core.policy.checkpoint import CheckpointError, check_featurizer, load_checkpoint, save_checkpoint
from rogctl.core.policy.featurizer import (
    ACTOR_FEATURES,
    ActorFeature,
    FeaturizerConfig,
    LightFeature,
    featurize,
    featurize_state,
    featurizer_metadata,
    obs_dim,
    parse_featurizer_metadata,
    split_obs,
)
from rogctl.core.policy.model import ModelConfig, StudentModel, build_model
from rogctl.core.policy.student import StudentDriver
from rogctl.core.sim.actors import ActorArrays, ActorKind
from rogctl.core.sim.scenarios import build_scenario
from rogctl.core.sim.traffic_lights import Signal

EGO = np.array([10.0, 5.0, 0.0, 8.0])  # x, y, yaw, speed: heading +x
ROUTE = np.column_stack([EGO[0] + 2.0 * np.arange(1, 11), np.full(10, EGO[1])])
TINY = ModelConfig(d_model=32, n_layers=2, n_heads=2, ff_dim=64)


def actors(xy_local: list[tuple[float, float]], kind=ActorKind.VEHICLE, yaw: float = 0.0, speed: float = 5.0) -> ActorArrays:
    """Actors at ego-frame positions (the ego has yaw 0, so the frame is a shift)."""
    n = len(xy_local)
    xy = np.asarray(xy_local, dtype=np.float64).reshape(n, 2) + EGO[:2]
    return ActorArrays(
        ids=np.arange(1, n + 1, dtype=np.int64),
        kind=np.full(n, int(kind), np.int8),
        boxes=make_boxes(xy, np.full(n, yaw), 4.5, 2.0),
        speed=np.full(n, speed),
        accel=np.zeros(n),
        steering=np.zeros(n),
        lane_changing=np.zeros(n, bool),
    )


def featurize_simple(actor_arrays=ActorArrays.empty(), light=None, light_m=np.inf, light_xy=None, config=FeaturizerConfig()):
    return featurize_state(EGO, actor_arrays, ROUTE, light, light_m, 20.0, config, light_xy=light_xy)


# ---------------------------------------------------------------------------------------------- featurizer
def test_obs_dim_is_stable():
    assert obs_dim(FeaturizerConfig()) == 16 * 12 + 10 * 2 + 5 + 2 == 219
    assert featurize_simple().shape == (219,)
    assert featurize_simple().dtype == np.float32


def test_signature_is_stable_and_changes_with_the_layout():
    assert FeaturizerConfig().signature() == FeaturizerConfig().signature()
    assert FeaturizerConfig.from_dict(FeaturizerConfig().to_dict()) == FeaturizerConfig()
    assert FeaturizerConfig(max_actors=8).signature() != FeaturizerConfig().signature()
    sig, cfg = parse_featurizer_metadata(featurizer_metadata(FeaturizerConfig())["rogctl.featurizer"])
    assert sig == FeaturizerConfig().signature() and cfg == FeaturizerConfig()
    with pytest.raises(ValueError, match="unknown"):
        FeaturizerConfig.from_dict({"max_actors": 16, "colour": "red"})


def test_featurizer_drops_actors_outside_the_fov():
    # ahead (visible), behind, 80° to the side (outside the 55° half-angle), beyond 50 m
    obs = featurize_simple(actors([(20.0, 1.0), (-15.0, 0.0), (3.0, 20.0), (70.0, 0.0)]))
    tokens = split_obs(obs[None], FeaturizerConfig())
    assert tokens.actor_valid[0].tolist() == [True] + [False] * 15
    first = tokens.actors[0, 0]
    assert first[ActorFeature.X] == pytest.approx(20.0 / 20.0) and first[ActorFeature.Y] == pytest.approx(1.0 / 20.0)
    assert np.all(tokens.actors[0, 1:] == 0.0)  # padding is zeros


def test_featurizer_keeps_the_nearest_visible_actors_first():
    xs = [40.0, 10.0, 25.0] + [30.0 + 0.5 * i for i in range(20)]
    obs = featurize_simple(actors([(x, 0.0) for x in xs], kind=ActorKind.STATIC, speed=0.0))
    tokens = split_obs(obs[None], FeaturizerConfig())
    assert tokens.actor_valid[0].all()  # 23 visible, 16 kept
    x_m = tokens.actors[0, :, ActorFeature.X] * 20.0
    assert np.all(np.diff(x_m) >= 0) and x_m[0] == pytest.approx(10.0)
    assert tokens.actors[0, 0, ActorFeature.KIND].tolist() == [0.0, 1.0, 0.0]  # static one-hot


def test_actor_velocity_and_heading_are_in_the_ego_frame():
    ego = np.array([0.0, 0.0, np.pi / 2, 5.0])  # facing +y
    a = ActorArrays(np.array([7]), np.array([0], np.int8), make_boxes(np.array([[0.0, 20.0]]), np.array([np.pi / 2]), 4.5, 2.0),
                    np.array([10.0]), np.zeros(1), np.zeros(1), np.zeros(1, bool))
    route = np.column_stack([np.zeros(10), 2.0 * np.arange(1, 11)])
    tok = split_obs(featurize_state(ego, a, route, None, np.inf, 20.0)[None]).actors[0, 0]
    np.testing.assert_allclose(tok[[ActorFeature.X, ActorFeature.Y, ActorFeature.COS, ActorFeature.SIN]], [1.0, 0.0, 1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(tok[[ActorFeature.VX, ActorFeature.VY]], [0.5, 0.0], atol=1e-6)
    np.testing.assert_allclose(split_obs(featurize_state(ego, a, route, None, np.inf, 20.0)[None]).route[0, :, 1], 0.0, atol=1e-6)


@pytest.mark.parametrize("light_xy, visible", [((30.0, 5.0), True), ((-10.0, 5.0), False), ((100.0, 5.0), False)])
def test_light_counts_only_when_its_stop_line_is_in_view(light_xy, visible):
    obs = featurize_simple(light=Signal.RED, light_m=20.0, light_xy=np.array(light_xy))
    light = split_obs(obs[None], FeaturizerConfig()).light[0]
    if visible:
        assert light[LightFeature.RED] == 1.0 and light[LightFeature.DISTANCE] == pytest.approx(20.0 / 50.0)
    else:
        assert light.tolist() == [0.0, 0.0, 0.0, 1.0, 0.0]


def test_featurize_world_matches_layout_and_is_fov_restricted():
    world = build_scenario("highway_dense", 0)
    obs = featurize(world)
    assert obs.shape == (obs_dim(),) and np.isfinite(obs).all()
    tokens = split_obs(obs[None])
    n_valid = int(tokens.actor_valid.sum())
    assert 0 < n_valid <= 16
    assert (tokens.actors[0, :n_valid, ActorFeature.X] > -0.2).all()  # nothing far behind the ego
    np.testing.assert_allclose(np.diff(tokens.route[0, :, 0]) * 20.0, 2.0, atol=0.05)  # straight highway, 2 m


# ---------------------------------------------------------------------------------------------- model
@pytest.mark.parametrize("batch", [0, 1, 5])
def test_model_outputs_geo_and_temp_in_metres(batch):
    model = build_model(TINY, FeaturizerConfig(), seed=0).eval()
    rows = [featurize_simple(actors([(10.0 + i, 0.0)] * (i % 3))) for i in range(batch)]
    obs = torch.from_numpy(np.stack(rows) if rows else np.zeros((0, obs_dim()), np.float32))
    with torch.inference_mode():
        geo, temp = model(obs)
    assert geo.shape == temp.shape == (batch, 10, 2)
    # the heads predict waypoints / output_scale_m: the same weights (same seed; the scale is not a
    # parameter) at scale 1 m give the raw head output, so scale 10 m (TINY's default) is exactly 10 ×
    assert TINY.output_scale_m == 10.0
    unit = build_model(replace(TINY, output_scale_m=1.0), FeaturizerConfig(), seed=0).eval()
    with torch.inference_mode():
        geo_1, temp_1 = unit(obs)
    assert torch.equal(geo, geo_1 * 10.0) and torch.equal(temp, temp_1 * 10.0)
    if batch:
        assert (geo_1 != 0).any() and (temp_1 != 0).any() and not torch.equal(geo_1, temp_1)  # two different heads


def test_padding_actors_do_not_change_the_output():
    """Invalid actor tokens are masked as keys: garbage in them changes neither head. Row 0 of the
    batch uses two actors, so trimming keeps column 1 and row 1's garbage reaches the encoder."""
    model = build_model(TINY, FeaturizerConfig(), seed=0).eval()
    two = featurize_simple(actors([(12.0, 0.0), (25.0, 1.0)]))
    clean = featurize_simple(actors([(12.0, 0.0)]))
    garbage = clean.copy()
    tokens = garbage[: 16 * ACTOR_FEATURES].reshape(16, ACTOR_FEATURES)  # a view
    tokens[1:, : ActorFeature.VALID] = 7.0  # every padding token: invalid but not zero
    assert split_obs(garbage[None]).actor_valid[0].tolist() == [True] + [False] * 15
    obs = torch.from_numpy(np.stack([two, garbage, clean]))
    for trim in (True, False):  # untrimmed, all 15 garbage tokens reach the encoder
        model.trim_padding = trim
        with torch.inference_mode():
            geo, temp = model(obs)
        torch.testing.assert_close(geo[1], geo[2])
        torch.testing.assert_close(temp[1], temp[2])
    # and a batch of the clean row alone (trimmed to one actor column) plans the same
    model.trim_padding = True
    with torch.inference_mode():
        alone = model(torch.from_numpy(clean[None]))
    torch.testing.assert_close(alone[0][0], geo[1])
    torch.testing.assert_close(alone[1][0], temp[1])


def test_seeded_build_is_reproducible_and_leaves_the_global_rng_alone():
    state = torch.random.get_rng_state()
    a, b = build_model(TINY, FeaturizerConfig(), seed=3), build_model(TINY, FeaturizerConfig(), seed=3)
    assert torch.equal(torch.random.get_rng_state(), state)
    assert all(torch.equal(x, y) for x, y in zip(a.state_dict().values(), b.state_dict().values()))


# ---------------------------------------------------------------------------------------------- checkpoint
def _saved(tmp_path, name="model.pt", config=TINY):
    model = build_model(config, FeaturizerConfig(), seed=1).eval()
    path = save_checkpoint(tmp_path / name, model, FeaturizerConfig(), config, {"command": ["test"]})
    return model, path


def test_checkpoint_round_trip_gives_identical_outputs(tmp_path):
    model, path = _saved(tmp_path)
    loaded, fcfg, mcfg, header = load_checkpoint(path)
    assert isinstance(loaded, StudentModel) and not loaded.training  # ready to plan: eval mode (no dropout)
    assert fcfg == FeaturizerConfig() and mcfg == TINY and header["provenance"] == {"command": ["test"]}
    assert header["format"] == "rogctl-checkpoint" and header["version"] == 1
    obs = torch.from_numpy(np.stack([featurize_simple(actors([(15.0, 2.0)])), featurize_simple()]))
    with torch.inference_mode():
        for x, y in zip(model(obs), loaded(obs)):
            assert torch.equal(x, y)
    assert not (tmp_path / "model.pt.tmp").exists()


def test_mismatched_featurizer_is_refused(tmp_path):
    _, path = _saved(tmp_path)
    header = load_checkpoint(path)[3]
    check_featurizer(header, FeaturizerConfig().signature(), path)  # same: fine
    other = FeaturizerConfig(max_actors=8).signature()
    with pytest.raises(CheckpointError, match=f"model.pt: checkpoint was trained on featurizer {FeaturizerConfig().signature()}, data has {other}"):
        check_featurizer(header, other, path)


class Payload:  # a pickled object: weights_only loading must refuse to build it
    def __reduce__(self):
        return (os.system, ("echo pwned",))


@pytest.mark.parametrize(
    "content, message",
    [
        (lambda p: torch.save({"header": Payload(), "state_dict": {}}, p), "refused: the file holds pickled objects"),
        (lambda p: torch.save(Payload(), p), "refused"),
        (lambda p: p.write_bytes(np.random.default_rng(0).bytes(4096)), "not a torch checkpoint"),
        (lambda p: p.write_bytes(b""), "not a torch checkpoint"),
        (lambda p: torch.save({"weights": torch.zeros(3)}, p), "expected a dict with 'header' and 'state_dict'"),
        (lambda p: torch.save({"header": "{not json", "state_dict": {}}, p), "header is not JSON"),
        (lambda p: torch.save({"header": '{"format": "other"}', "state_dict": {}}, p), "header format"),
    ],
    ids=["pickled-header", "pickled-object", "random-bytes", "empty", "no-header", "bad-json", "wrong-format"],
)
def test_bad_files_are_refused_with_one_line_naming_the_file(tmp_path, content, message):
    path = tmp_path / "bad.pt"
    content(path)
    with pytest.raises(CheckpointError, match=message) as err:
        load_checkpoint(path)
    assert str(err.value).startswith(str(path)) and "\n" not in str(err.value)


def test_truncated_checkpoint_is_refused(tmp_path):
    _, path = _saved(tmp_path)
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(CheckpointError, match="not a torch checkpoint"):
        load_checkpoint(path)


def test_missing_checkpoint_is_refused(tmp_path):
    with pytest.raises(CheckpointError, match="no such file"):
        load_checkpoint(tmp_path / "absent.pt")


def test_state_dict_not_matching_the_model_config_is_refused(tmp_path):
    model, path = _saved(tmp_path)
    payload = torch.load(path, weights_only=True)
    payload["header"] = payload["header"].replace('"d_model": 32', '"d_model": 64')
    torch.save(payload, path)
    with pytest.raises(CheckpointError, match="state_dict does not match the model config"):
        load_checkpoint(path)


# ---------------------------------------------------------------------------------------------- driver
def test_student_drives_a_world_for_50_frames(tmp_path):
    _, path = _saved(tmp_path, "tiny_student.pt")
    driver = pickle.loads(pickle.dumps(StudentDriver(path)))  # as a worker process receives it
    assert driver.name == "tiny_student" and driver._model is None
    world = build_scenario("hard_brake", 1)
    driver.reset(world)
    for _ in range(50):
        out = driver.act(world)
        assert isinstance(out, DriverOutput)
        assert out.controls.shape == (3,) and out.geo.shape == (10, 2) and out.temp.shape == (10, 2)
        assert np.isfinite(out.controls).all() and -1.0 <= out.controls[2] <= 1.0
        assert out.info["steer"] == out.controls[2] and out.target_speed >= 0.0
        assert out.info["obs"].shape == (obs_dim(),)
        world.step(out.controls)
        if world.done:
            break
    assert world.frame >= 1
    assert pickle.loads(pickle.dumps(driver))._model is None  # the loaded model never travels


def test_student_driver_restores_the_callers_thread_count(tmp_path):
    _, path = _saved(tmp_path)
    original = torch.get_num_threads()

    def spied(driver, seen, fail=False):
        driver.load()
        real = driver._forward

        def forward(obs):
            seen.append(torch.get_num_threads())
            if fail:
                raise RuntimeError("forward failed")
            return real(obs)

        driver._forward = forward
        return driver

    try:
        torch.set_num_threads(3)
        for threads, inside in [(1, 1), (2, 2), (3, 3), (None, 3)]:  # None leaves torch alone
            seen: list[int] = []
            spied(StudentDriver(path, torch_threads=threads, trace=False), seen).plan(featurize_simple())
            assert seen == [inside] and torch.get_num_threads() == 3
        seen = []
        with pytest.raises(RuntimeError, match="forward failed"):  # restored when the forward raises, too
            spied(StudentDriver(path, torch_threads=1, trace=False), seen, fail=True).plan(featurize_simple())
        assert seen == [1] and torch.get_num_threads() == 3
    finally:
        torch.set_num_threads(original)


def test_traced_student_plans_like_the_eager_model(tmp_path):
    _, path = _saved(tmp_path, config=ModelConfig())
    traced, eager = StudentDriver(path, trace=True), StudentDriver(path, trace=False)
    for obs in [featurize_simple(), featurize_simple(actors([(12.0, 0.0), (30.0, -3.0)])),
                featurize_simple(actors([(5.0 + 2 * i, 0.5 * i) for i in range(20)]), Signal.AMBER, 12.0, np.array([22.0, 5.0]))]:
        for a, b in zip(traced.plan(obs), eager.plan(obs)):
            np.testing.assert_allclose(a, b, atol=1e-5)
    assert traced._forward is not traced._model
