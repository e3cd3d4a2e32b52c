"""The student's observation: an object-level, FoV-restricted vector in the ego frame (DESIGN §3, §8).

One flat ``float32`` vector per frame (the ``samples.obs`` column), laid out as token blocks:

================  ==========================  ======================================================
block             shape                       features (scale)
================  ==========================  ======================================================
actors            ``(max_actors, 12)``        x, y (/ ``position_scale_m``); cos, sin of the yaw
                                              relative to the ego; vx, vy in the ego frame
                                              (/ ``speed_scale_mps``); length, width
                                              (/ ``size_scale_m``); kind one-hot (vehicle, static,
                                              pedestrian); valid flag (1 = a real actor)
route             ``(route_points, 2)``       x, y of the route centreline at 2, 4, … 20 m of arc
                                              length ahead of the ego's progress (/ ``position_scale_m``)
light             ``(5,)``                    one-hot green, amber, red, none; distance from the ego
                                              front to the stop line (/ ``light_distance_scale_m``)
ego               ``(2,)``                    ego speed, speed limit (/ ``speed_scale_mps``)
================  ==========================  ======================================================

Only actors with a box corner in the field of view (:func:`~rogctl.core.sim.fov.in_fov`) are kept,
nearest first, zero-padded; the light is "none" unless a small box on its stop line is in view. The
scales make every feature O(1) (actors reach 50 m / 20 m = 2.5, highway speeds ~1.5).

A :class:`FeaturizerConfig` fixes the layout; its :meth:`~FeaturizerConfig.signature` travels with
the data (:func:`featurizer_metadata`, key ``rogctl.featurizer``) and with every checkpoint, so a model
refuses data featurized differently.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, fields
from typing import Any, Mapping, NamedTuple

import numpy as np

from rogctl.core.geometry import interpolate_path, make_boxes, to_local
from rogctl.core.kinematics import State
from rogctl.core.sim.actors import ActorArrays, ActorKind
from rogctl.core.sim.fov import FOV, FieldOfView, in_fov
from rogctl.core.sim.traffic_lights import Signal

#: Layout version of :func:`featurize_state`; bump on any change of the vector's meaning.
FEATURIZER_VERSION = 1
#: File-level Parquet metadata key (and provenance key) holding :func:`featurizer_metadata`'s JSON.
FEATURIZER_KEY = "rogctl.featurizer"

ACTOR_FEATURES = 12  # x, y, cos, sin, vx, vy, length, width, 3 × kind, valid
N_KINDS = len(ActorKind)
LIGHT_FEATURES = 5  # green, amber, red, none, distance
EGO_FEATURES = 2  # speed, speed limit
POINT_FEATURES = 2  # x, y


class ActorFeature:
    """Column indices of an actor token ``(..., 12)``."""

    X, Y, COS, SIN, VX, VY, LENGTH, WIDTH = range(8)
    KIND = slice(8, 8 + N_KINDS)
    VALID = 8 + N_KINDS


class LightFeature:
    """Column indices of the light token ``(..., 5)``: one-hot (Signal order, then none), distance."""

    GREEN, AMBER, RED, NONE, DISTANCE = range(5)


@dataclass(frozen=True)
class FeaturizerConfig:
    """Layout and scales of the observation vector (DESIGN §8: 16 actors, 10 route points at 2 m;
    FoV as DESIGN §3 / :data:`~rogctl.core.sim.fov.FOV`)."""

    max_actors: int = 16
    route_points: int = 10
    route_spacing_m: float = 2.0  # [m] between route points, the first one this far ahead
    fov_deg: float = FOV.fov_deg  # horizontal opening [deg]
    fov_range_m: float = FOV.range_m  # [m]
    light_box_m: float = 1.0  # side of the square box on the stop line tested against the FoV [m]
    position_scale_m: float = 20.0  # positions are divided by this [m]
    speed_scale_mps: float = 20.0  # speeds and velocities are divided by this [m/s]
    size_scale_m: float = 5.0  # actor length and width are divided by this [m]
    light_distance_scale_m: float = 50.0  # stop-line distance is divided by this [m]
    version: int = FEATURIZER_VERSION

    @property
    def fov(self) -> FieldOfView:
        return FieldOfView(fov_deg=self.fov_deg, range_m=self.fov_range_m)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "FeaturizerConfig":
        """Inverse of :meth:`to_dict`; ValueError on unknown keys or a layout version this code lacks."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown featurizer config key(s) {unknown}")
        config = cls(**dict(data))
        if config.version != FEATURIZER_VERSION:
            raise ValueError(f"featurizer version {config.version} is not supported (this rogctl has {FEATURIZER_VERSION})")
        return config

    def signature(self) -> str:
        """Stable 16-hex-digit hash of :meth:`to_dict` (sorted-key JSON)."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def obs_dim(config: FeaturizerConfig = FeaturizerConfig()) -> int:
    """Length of the observation vector."""
    return config.max_actors * ACTOR_FEATURES + config.route_points * POINT_FEATURES + LIGHT_FEATURES + EGO_FEATURES


def featurizer_metadata(config: FeaturizerConfig) -> dict[str, str]:
    """``{"rogctl.featurizer": JSON}`` (signature and config) for a ``samples`` writer to record.

    ``dataset.write_table`` owns the file-level metadata, so writers pass this as provenance
    ``extra`` (``build_provenance(..., extra=featurizer_metadata(cfg))``); readers
    (:func:`data_featurizer`) accept it at file level or in the provenance.
    """
    value = {"signature": config.signature(), "config": config.to_dict()}
    return {FEATURIZER_KEY: json.dumps(value, sort_keys=True, separators=(",", ":"))}


def parse_featurizer_metadata(value: str | bytes | Mapping[str, Any]) -> tuple[str, FeaturizerConfig]:
    """``(signature, config)`` from a :func:`featurizer_metadata` value; ValueError if malformed or
    if the signature does not match the config (a hand-edited file)."""
    if isinstance(value, bytes):
        value = value.decode()
    record = json.loads(value) if isinstance(value, str) else dict(value)
    if not isinstance(record, dict) or "signature" not in record or "config" not in record:
        raise ValueError("featurizer metadata needs 'signature' and 'config'")
    config = FeaturizerConfig.from_dict(record["config"])
    if config.signature() != record["signature"]:
        raise ValueError(f"featurizer signature {record['signature']} does not match its config ({config.signature()})")
    return str(record["signature"]), config


# ------------------------------------------------------------------------------------------------------
# featurize
# ------------------------------------------------------------------------------------------------------
def featurize_state(
    ego_state: np.ndarray,
    actors: ActorArrays,
    route_points_ahead: np.ndarray,
    light_state: Signal | int | None,
    light_distance_m: float,
    speed_limit: float,
    config: FeaturizerConfig = FeaturizerConfig(),
    light_xy: np.ndarray | None = None,
) -> np.ndarray:
    """The observation of one frame (pure function of its arguments).

    Args:
        ego_state: ``(4,)`` x, y, yaw, speed [m, rad, m/s].
        actors: all actors; only those in the FoV are kept, nearest (centre distance) first.
        route_points_ahead: ``(route_points, 2)`` world route points ahead of the ego [m].
        light_state: the governing light's signal, or None when there is none.
        light_distance_m: ego front → its stop line [m] (ignored when there is no light).
        speed_limit: [m/s].
        light_xy: ``(2,)`` world stop-line centre; when given, the light counts only if a
            ``light_box_m`` box there is in the FoV (else the caller vouches it is in view).
    Returns:
        ``(obs_dim(config),)`` float32.
    """
    ego_state = np.asarray(ego_state, dtype=np.float64).reshape(4)
    pose = ego_state[:3]
    route_points_ahead = np.asarray(route_points_ahead, dtype=np.float64)
    assert route_points_ahead.shape == (config.route_points, 2), route_points_ahead.shape
    fov = config.fov

    # 1. Actors: FoV test, nearest first, ego-frame kinematics, zero padding.
    actor_tokens = np.zeros((config.max_actors, ACTOR_FEATURES))
    if len(actors):
        visible = actors.select(in_fov(pose, actors.boxes, fov))
        local = to_local(visible.xy, pose)
        order = np.argsort(np.hypot(local[:, 0], local[:, 1]), kind="stable")[: config.max_actors]
        visible, local = visible.select(order), local[order]
        n = len(order)
        rel_yaw = visible.yaw - pose[2]
        c, s = np.cos(pose[2]), np.sin(pose[2])
        vel = visible.velocity
        t = actor_tokens[:n]
        t[:, ActorFeature.X : ActorFeature.Y + 1] = local / config.position_scale_m
        t[:, ActorFeature.COS] = np.cos(rel_yaw)
        t[:, ActorFeature.SIN] = np.sin(rel_yaw)
        t[:, ActorFeature.VX] = (vel[:, 0] * c + vel[:, 1] * s) / config.speed_scale_mps
        t[:, ActorFeature.VY] = (-vel[:, 0] * s + vel[:, 1] * c) / config.speed_scale_mps
        t[:, ActorFeature.LENGTH] = visible.boxes[:, 2] / config.size_scale_m
        t[:, ActorFeature.WIDTH] = visible.boxes[:, 3] / config.size_scale_m
        t[np.arange(n), ActorFeature.KIND.start + visible.kind.astype(np.int64)] = 1.0
        t[:, ActorFeature.VALID] = 1.0

    # 2. Route points in the ego frame.
    route_tokens = to_local(route_points_ahead, pose) / config.position_scale_m

    # 3. Traffic light: only when the governing light's stop line is in view.
    light_token = np.zeros(LIGHT_FEATURES)
    seen = light_state is not None and np.isfinite(light_distance_m)
    if seen and light_xy is not None:
        box = make_boxes(np.asarray(light_xy, np.float64).reshape(1, 2), pose[2], config.light_box_m, config.light_box_m)
        seen = bool(in_fov(pose, box, fov)[0])
    if seen:
        light_token[int(Signal(light_state))] = 1.0
        light_token[LightFeature.DISTANCE] = light_distance_m / config.light_distance_scale_m
    else:
        light_token[LightFeature.NONE] = 1.0

    # 4. Ego.
    ego_token = np.array([ego_state[State.SPEED], speed_limit]) / config.speed_scale_mps

    return np.concatenate([actor_tokens.ravel(), route_tokens.ravel(), light_token, ego_token]).astype(np.float32)


def route_points_ahead(world, config: FeaturizerConfig = FeaturizerConfig()) -> np.ndarray:
    """``(route_points, 2)`` world points of the route at ``spacing, 2·spacing, …`` metres of arc
    length ahead of ``world.progress_s`` (extended straight past the route's end)."""
    route = world.route
    s_ahead = world.progress_s + config.route_spacing_m * np.arange(1, config.route_points + 1)
    i0 = int(route.index_at(world.progress_s - 1.0))
    i1 = int(route.index_at(s_ahead[-1] + 1.0)) + 1
    i1 = max(i1, i0 + 2)
    window, cum = route.points[i0:i1], route.s[i0:i1]
    if len(window) < 2:  # progress at the very last point: step back one point
        window, cum = route.points[-2:], route.s[-2:]
    return interpolate_path(window[None], s_ahead[None], cum[None])[0]


def featurize(world, config: FeaturizerConfig = FeaturizerConfig()) -> np.ndarray:
    """The observation of ``world``'s current frame, ``(obs_dim(config),)`` float32 (FoV-restricted)."""
    light, distance = world.route_light()
    speed_limit = float(world.route.speed_limit[world.route.index_at(world.progress_s)])
    return featurize_state(
        world.ego_state,
        world.actors(),
        route_points_ahead(world, config),
        None if light is None else light.state,
        distance,
        speed_limit,
        config,
        light_xy=None if light is None else light.position,
    )


# ------------------------------------------------------------------------------------------------------
# tokens
# ------------------------------------------------------------------------------------------------------
class ObsTokens(NamedTuple):
    """A batch of observations split into token blocks (numpy arrays or torch tensors alike).

    actors ``(N, max_actors, 12)`` · actor_valid ``(N, max_actors)`` bool · route ``(N, route_points, 2)``
    · light ``(N, 5)`` · ego ``(N, 2)``.
    """

    actors: Any
    actor_valid: Any
    route: Any
    light: Any
    ego: Any


def split_obs(obs, config: FeaturizerConfig = FeaturizerConfig()) -> ObsTokens:
    """Split flat observations ``(N, obs_dim)`` (numpy or torch) into :class:`ObsTokens` (views)."""
    assert obs.shape[-1] == obs_dim(config), f"obs has {obs.shape[-1]} features, layout needs {obs_dim(config)}"
    n = obs.shape[0]
    a_end = config.max_actors * ACTOR_FEATURES
    r_end = a_end + config.route_points * POINT_FEATURES
    l_end = r_end + LIGHT_FEATURES
    actors = obs[:, :a_end].reshape(n, config.max_actors, ACTOR_FEATURES)
    return ObsTokens(
        actors=actors,
        actor_valid=actors[..., ActorFeature.VALID] > 0.5,
        route=obs[:, a_end:r_end].reshape(n, config.route_points, POINT_FEATURES),
        light=obs[:, r_end:l_end],
        ego=obs[:, l_end:],
    )
