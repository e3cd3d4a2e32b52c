"""The student: a PlanT-like object-level transformer (DESIGN §8; Renz et al., PlanT, CoRL 2022).

Tokens: one CLS readout token, one ego token (speed, speed limit), one traffic-light token, one
route token (the 10 route points together) and up to 16 actor tokens; each type has its own
embedding MLP plus a learned type embedding. Invalid (padding) actors are masked as keys, so they
never influence the readout. The CLS output feeds two MLP heads: ``geo`` (10 path points) and
``temp`` (10 positions at 0.25 s steps), both ``(N, 10, 2)`` in metres, ego frame.
"""

from __future__ import annotations

import copy
import warnings
from dataclasses import asdict, dataclass, fields
from enum import IntEnum
from typing import Any, Mapping

import torch
from torch import nn

from rogctl.core.policy.featurizer import (
    ACTOR_FEATURES,
    EGO_FEATURES,
    LIGHT_FEATURES,
    POINT_FEATURES,
    FeaturizerConfig,
    obs_dim,
    split_obs,
)


class Token(IntEnum):
    """Token types, in sequence order (actors last, so padding sits at the end)."""

    CLS = 0
    EGO = 1
    LIGHT = 2
    ROUTE = 3
    ACTOR = 4


@dataclass(frozen=True)
class ModelConfig:
    """Transformer size (DESIGN §8: 2–4 layers, width 64–128) and output layout.

    ``output_scale_m``: the heads predict waypoints divided by this [m], so the last layer works at O(1).
    ``dropout`` is 0 by default: training is then a deterministic function of the seed and data order.
    """

    d_model: int = 64
    n_layers: int = 3
    n_heads: int = 4
    ff_dim: int = 256
    dropout: float = 0.0
    n_waypoints: int = 10
    output_scale_m: float = 10.0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "ModelConfig":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown model config key(s) {unknown}")
        return cls(**dict(data))


def _mlp(n_in: int, width: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(n_in, width), nn.ReLU(), nn.Linear(width, width))


class StudentModel(nn.Module):
    """obs ``(N, obs_dim)`` float32 → (geo ``(N, n_waypoints, 2)``, temp ``(N, n_waypoints, 2)``) [m]."""

    def __init__(self, model_config: ModelConfig = ModelConfig(), featurizer_config: FeaturizerConfig = FeaturizerConfig()):
        super().__init__()
        self.model_config, self.featurizer_config = model_config, featurizer_config
        m, f = model_config, featurizer_config
        d = m.d_model
        self.obs_dim = obs_dim(f)
        self.cls = nn.Parameter(torch.zeros(1, 1, d))
        self.embed_ego = _mlp(EGO_FEATURES, d)
        self.embed_light = _mlp(LIGHT_FEATURES, d)
        self.embed_route = _mlp(f.route_points * POINT_FEATURES, d)
        self.embed_actor = _mlp(ACTOR_FEATURES, d)
        self.type_embedding = nn.Embedding(len(Token), d)
        layer = nn.TransformerEncoderLayer(
            d, m.n_heads, m.ff_dim, m.dropout, activation="relu", batch_first=True, norm_first=True
        )
        # enable_nested_tensor=False: the same math in training and inference (no padded-token shortcut).
        self.encoder = nn.TransformerEncoder(layer, m.n_layers, norm=nn.LayerNorm(d), enable_nested_tensor=False)
        out = m.n_waypoints * 2
        self.head_geo = nn.Sequential(nn.Linear(d, d), nn.ReLU(), nn.Linear(d, out))
        self.head_temp = nn.Sequential(nn.Linear(d, d), nn.ReLU(), nn.Linear(d, out))
        nn.init.normal_(self.cls, std=0.02)
        #: Drop trailing actor columns that no row of the batch uses (saves time in training); off
        #: for tracing, whose graph must not depend on the data.
        self.trim_padding = True

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        assert obs.ndim == 2 and obs.shape[1] == self.obs_dim, f"obs must be (N, {self.obs_dim}), got {tuple(obs.shape)}"
        n = obs.shape[0]
        shape = (n, self.model_config.n_waypoints, 2)
        if n == 0:  # torch's attention cannot reshape an empty batch's mask
            return obs.new_zeros(shape), obs.new_zeros(shape)
        tokens = split_obs(obs, self.featurizer_config)
        # Actors are nearest first with padding at the end: drop the trailing columns no row uses
        # (masked keys change nothing, so this only saves time).
        actors, valid = tokens.actors, tokens.actor_valid
        if self.trim_padding:
            used = valid.any(0).nonzero()
            n_actors = int(used[-1]) + 1 if len(used) else 0
            actors, valid = actors[:, :n_actors], valid[:, :n_actors]
        types = self.type_embedding.weight
        fixed = torch.stack(
            [
                self.cls.expand(n, 1, -1)[:, 0] + types[Token.CLS],
                self.embed_ego(tokens.ego) + types[Token.EGO],
                self.embed_light(tokens.light) + types[Token.LIGHT],
                self.embed_route(tokens.route.reshape(n, self.featurizer_config.route_points * POINT_FEATURES)) + types[Token.ROUTE],
            ],
            dim=1,
        )
        x = torch.cat([fixed, self.embed_actor(actors) + types[Token.ACTOR]], dim=1)
        pad = torch.cat([torch.zeros(n, fixed.shape[1], dtype=torch.bool, device=obs.device), ~valid], dim=1)
        h = self.encoder(x, src_key_padding_mask=pad)[:, Token.CLS]
        scale = self.model_config.output_scale_m
        return self.head_geo(h).reshape(shape) * scale, self.head_temp(h).reshape(shape) * scale


def build_model(model_config: ModelConfig, featurizer_config: FeaturizerConfig, seed: int | None = None) -> StudentModel:
    """A freshly initialised :class:`StudentModel`; with ``seed`` its initial weights depend only on
    the seed (the global torch RNG is forked, so nobody else's randomness changes)."""
    if seed is None:
        return StudentModel(model_config, featurizer_config)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return StudentModel(model_config, featurizer_config)


def trace_for_inference(model: StudentModel) -> torch.jit.ScriptModule:
    """A batch-1 ``torch.jit.trace`` of ``model`` (eval, no padding trim): the same outputs as the eager
    model, ~3× faster at batch 1 because the per-module Python overhead is gone. ``jit.trace`` is
    deprecated in torch 2.x but still the cheapest way to this on CPU (``torch.export`` runs slower
    than eager here, ``torch.compile`` takes tens of seconds per process); callers fall back to eager."""
    model = copy.deepcopy(model).eval()
    model.trim_padding = False
    example = torch.zeros(1, model.obs_dim)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # TracerWarning on shape asserts, DeprecationWarning of jit
        with torch.inference_mode():
            return torch.jit.trace(model, example, check_trace=False)


def parameter_count(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
