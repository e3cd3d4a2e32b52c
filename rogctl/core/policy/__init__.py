"""The student policy (DESIGN §8): observation featurizer, PlanT-like model, checkpoint IO, driver.

- :mod:`.featurizer` — ``FeaturizerConfig``, ``featurize(world)``, ``featurize_state(...)``, ``obs_dim``,
  ``split_obs``, ``featurizer_metadata`` (numpy only: importing it does not import torch);
- :mod:`.model` — ``ModelConfig``, ``StudentModel``, ``build_model``;
- :mod:`.checkpoint` — ``save_checkpoint``, ``load_checkpoint``, ``check_featurizer``, ``CheckpointError``;
- :mod:`.student` — ``StudentDriver``.

Names are re-exported lazily, so ``from rogctl.core.policy import featurize`` stays torch-free.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "FeaturizerConfig": "featurizer",
    "featurize": "featurizer",
    "featurize_state": "featurizer",
    "featurizer_metadata": "featurizer",
    "obs_dim": "featurizer",
    "split_obs": "featurizer",
    "ModelConfig": "model",
    "StudentModel": "model",
    "build_model": "model",
    "CheckpointError": "checkpoint",
    "check_featurizer": "checkpoint",
    "load_checkpoint": "checkpoint",
    "save_checkpoint": "checkpoint",
    "StudentDriver": "student",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
