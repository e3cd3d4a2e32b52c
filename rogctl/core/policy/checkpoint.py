"""Student checkpoints: one ``torch.save`` file of ``{'header': JSON, 'state_dict': tensors}`` (DESIGN §1, §8).

The header (a JSON string, so the file holds nothing but strings and tensors) records the format
and its version, the featurizer and model configs, the featurizer signature and the provenance.
Files are always read with ``torch.load(..., weights_only=True)``: a file carrying pickled objects
is refused, never executed. Every refusal is a :class:`CheckpointError` whose one-line message
names the file.
"""

from __future__ import annotations

import json
import os
import pickle
import re
from pathlib import Path
from typing import Any, Mapping

import torch

from rogctl.core.policy.featurizer import FeaturizerConfig
from rogctl.core.policy.model import ModelConfig, StudentModel

CHECKPOINT_FORMAT = "rogctl-checkpoint"
CHECKPOINT_VERSION = 1


class CheckpointError(ValueError):
    """A checkpoint that cannot be used; ``str()`` is one line: ``"<path>: <problem>"``."""

    def __init__(self, path: os.PathLike | str, problem: str) -> None:
        self.path = Path(path)
        self.problem = " ".join(str(problem).split())
        super().__init__(f"{self.path}: {self.problem}")


def make_header(featurizer_config: FeaturizerConfig, model_config: ModelConfig, provenance: Mapping[str, Any]) -> dict[str, Any]:
    return {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "featurizer": featurizer_config.to_dict(),
        "featurizer_signature": featurizer_config.signature(),
        "model": model_config.to_dict(),
        "provenance": dict(provenance),
    }


def save_checkpoint(
    path: os.PathLike | str,
    model: StudentModel,
    featurizer_config: FeaturizerConfig,
    model_config: ModelConfig,
    provenance: Mapping[str, Any],
) -> Path:
    """Write ``model``'s weights with a header to ``path`` atomically (``PATH.tmp`` then ``os.replace``)."""
    path = Path(path)
    header = json.dumps(make_header(featurizer_config, model_config, provenance), sort_keys=True, default=str)
    state = {k: v.detach().cpu().clone() for k, v in model.state_dict().items()}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    try:
        torch.save({"header": header, "state_dict": state}, tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def _first_line(err: BaseException) -> str:
    lines = [line.strip() for line in str(err).splitlines() if line.strip()]
    text = lines[0] if lines else type(err).__name__
    return text[:200]


def _unpickler_reason(err: BaseException) -> str:
    """The informative part of torch's long weights_only error, without its boilerplate."""
    text = re.sub(r"\x1b\[[0-9;]*m", "", str(err))
    text = text.split("Check the documentation", 1)[0]
    for marker in ("WeightsUnpickler error:", "trusted source."):
        if marker in text:
            text = text.split(marker, 1)[1]
            break
    text = text.split(". Please use", 1)[0]
    return (" ".join(text.split()) or type(err).__name__)[:200]


def read_header(path: os.PathLike | str) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
    """``(header, state_dict)`` of a checkpoint file, checked for format and version only."""
    path = Path(path)
    if not path.exists():
        raise CheckpointError(path, "no such file; expected a rogctl checkpoint (.pt)")
    if not path.is_file():
        raise CheckpointError(path, "not a file; expected a rogctl checkpoint (.pt)")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as err:
        # weights_only refuses any pickled object that is not a tensor or a plain container; random or
        # tampered bytes fail in the same unpickler, with another reason.
        reason = _unpickler_reason(err)
        if "global" in reason.lower():  # a class or function the file wants to build
            raise CheckpointError(path, f"refused: the file holds pickled objects that weights_only loading does not allow ({reason})") from None
        raise CheckpointError(path, f"not a torch checkpoint or corrupted ({reason})") from None
    except Exception as err:  # noqa: BLE001 — arbitrary bytes reach torch's legacy reader, which fails in any way
        # (KeyError on a text file, IndexError on 3 bytes, …): all of them mean the same to the user
        raise CheckpointError(path, f"not a torch checkpoint or corrupted ({type(err).__name__}: {_first_line(err)})") from None
    if not isinstance(payload, dict) or "header" not in payload or "state_dict" not in payload:
        raise CheckpointError(path, "not a rogctl checkpoint: expected a dict with 'header' and 'state_dict'")
    raw = payload["header"]
    try:
        header = json.loads(raw) if isinstance(raw, str) else None
    except json.JSONDecodeError as err:
        raise CheckpointError(path, f"checkpoint header is not JSON ({err})") from None
    if not isinstance(header, dict):
        raise CheckpointError(path, "checkpoint header must be a JSON object string")
    if header.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(path, f"header format is {header.get('format')!r}, expected {CHECKPOINT_FORMAT!r}")
    if header.get("version") != CHECKPOINT_VERSION:
        raise CheckpointError(path, f"checkpoint version {header.get('version')!r} is not supported; expected {CHECKPOINT_VERSION}")
    for key in ("featurizer", "featurizer_signature", "model"):
        if key not in header:
            raise CheckpointError(path, f"checkpoint header lacks {key!r}")
    state = payload["state_dict"]
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise CheckpointError(path, "'state_dict' must map names to tensors")
    return header, state


def load_checkpoint(path: os.PathLike | str) -> tuple[StudentModel, FeaturizerConfig, ModelConfig, dict[str, Any]]:
    """``(model in eval mode, featurizer config, model config, header)`` from ``path``."""
    path = Path(path)
    header, state = read_header(path)
    try:
        featurizer_config = FeaturizerConfig.from_dict(header["featurizer"])
        model_config = ModelConfig.from_dict(header["model"])
    except (TypeError, ValueError) as err:
        raise CheckpointError(path, f"invalid config in checkpoint header ({err})") from None
    if featurizer_config.signature() != header["featurizer_signature"]:
        raise CheckpointError(
            path, f"header featurizer signature {header['featurizer_signature']} does not match its config ({featurizer_config.signature()})"
        )
    try:
        model = StudentModel(model_config, featurizer_config)
    except (AssertionError, ValueError, RuntimeError) as err:
        raise CheckpointError(path, f"model config cannot build a model ({_first_line(err)})") from None
    try:
        model.load_state_dict(state, strict=True)
    except RuntimeError as err:
        problem = " ".join(str(err).split())[:300]
        raise CheckpointError(path, f"state_dict does not match the model config ({problem})") from None
    model.eval()
    return model, featurizer_config, model_config, header


def check_featurizer(header_or_config: Mapping[str, Any] | FeaturizerConfig, data_signature: str, path: os.PathLike | str) -> None:
    """Refuse data whose featurizer signature differs from the checkpoint's (``path`` names the checkpoint)."""
    if isinstance(header_or_config, FeaturizerConfig):
        trained = header_or_config.signature()
    else:
        trained = header_or_config.get("featurizer_signature")
    if trained != data_signature:
        raise CheckpointError(path, f"checkpoint was trained on featurizer {trained}, data has {data_signature}")
