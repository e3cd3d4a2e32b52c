"""The learned student as a :class:`~rogctl.core.driver.Driver` (DESIGN §5, §8).

Per frame: 1. featurize the FoV-restricted scene · 2. the model predicts ``geo`` and ``temp`` ·
3. lateral control on the geo path (ego position prepended, PCHIP-resampled at 0.1 m, to the world
frame) · 4. longitudinal control from the temporal plan (SimLingo: desired speed ‖w0 − w2‖·2,
brake below 0.4 m/s or above ρ = 1.1 × desired) — through the shared
:class:`~rogctl.core.control.DrivingController`, the same code the experts and rollouts use.

A :class:`StudentDriver` holds only the checkpoint path until its first ``reset``/``act``, and drops
the loaded model when pickled, so it can be shipped to worker processes.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch

from rogctl.core.control import ControllerState, DrivingController, plan_desired_speed
from rogctl.core.driver import DriverOutput
from rogctl.core.geometry import pchip_resample, to_world
from rogctl.core.kinematics import Control
from rogctl.core.policy.checkpoint import load_checkpoint
from rogctl.core.policy.featurizer import featurize
from rogctl.core.policy.model import trace_for_inference


class StudentDriver:
    """Drive with a trained checkpoint. ``name`` is the checkpoint's stem (``rog_dagger.pt`` → ``rog_dagger``).

    ``torch_threads``: intra-op threads to use for inference (1 by default: a batch-1 forward of this
    small model is fastest single-threaded, and collection workers each own a core). The setting is
    applied around each forward and the caller's setting is restored afterwards. None leaves torch alone.
    ``trace``: run a ``torch.jit.trace`` of the model (same outputs, ~3× faster at batch 1; falls back
    to the eager model if tracing fails).
    """

    def __init__(
        self,
        checkpoint: os.PathLike | str,
        controller: DrivingController | None = None,
        torch_threads: int | None = 1,
        trace: bool = True,
    ):
        self.path = Path(checkpoint)
        self.name = self.path.stem
        self.controller = controller or DrivingController()
        self.torch_threads = torch_threads
        self.trace = trace
        self._forward = None  # the traced (or eager) model that ``plan`` calls
        self._model = None
        self._featurizer = None
        self._state: ControllerState | None = None
        self.header: dict | None = None

    # pickling: ship the path, not the weights (each worker loads its own copy lazily)
    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_model"] = state["_forward"] = state["_featurizer"] = state["_state"] = state["header"] = None
        return state

    def load(self) -> None:
        """Load the checkpoint now (CheckpointError on a bad file)."""
        if self._model is None:
            self._model, self._featurizer, _, self.header = load_checkpoint(self.path)
            self._forward = self._model
            if self.trace:
                try:
                    self._forward = trace_for_inference(self._model)
                except Exception:  # noqa: BLE001 - tracing is an optimisation; eager gives the same plan
                    self._forward = self._model

    @property
    def featurizer_config(self):
        self.load()
        return self._featurizer

    def reset(self, world) -> None:
        self.load()
        self._state = self.controller.initial_state(1)

    def plan(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Model forward for one observation ``(obs_dim,)`` → (geo ``(10, 2)``, temp ``(10, 2)``) float64 [m]."""
        self.load()
        previous = torch.get_num_threads()
        if self.torch_threads is not None and previous != self.torch_threads:
            torch.set_num_threads(self.torch_threads)
        try:
            with torch.inference_mode():
                geo, temp = self._forward(torch.from_numpy(np.ascontiguousarray(obs, dtype=np.float32))[None])
        finally:
            if self.torch_threads is not None and previous != self.torch_threads:
                torch.set_num_threads(previous)
        return geo[0].numpy().astype(np.float64), temp[0].numpy().astype(np.float64)

    def act(self, world) -> DriverOutput:
        if self._state is None:
            self.reset(world)
        # 1.–2. observe and plan
        obs = featurize(world, self._featurizer)
        geo, temp = self.plan(obs)
        # 3. lateral path: ego (origin of the ego frame) + geo, smoothed and resampled, in the world frame
        ego = world.ego_state
        path_local = pchip_resample(np.vstack([np.zeros((1, 2)), geo]), spacing=self.controller.lateral.params.spacing_m)
        path = to_world(path_local, ego[:3])
        # 4. longitudinal: SimLingo's desired speed from the temporal plan
        desired = plan_desired_speed(temp[None])
        brake_below = self.controller.longitudinal.params.plan_brake_speed
        controls, self._state = self.controller.controls(ego[None], path[None], desired, self._state, brake_below=brake_below)
        controls = controls[0]
        return DriverOutput(
            controls=controls,
            geo=geo,
            temp=temp,
            target_speed=float(desired[0]),
            info={"steer": float(controls[Control.STEER]), "desired_speed": float(desired[0]), "obs": obs},
        )
