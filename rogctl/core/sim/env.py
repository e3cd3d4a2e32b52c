"""A thin gymnasium wrapper, so the world is usable from other RL code.

Action: ``Box([0, 0, -1], [1, 1, 1])`` = throttle, brake, steer (DESIGN §4). Observation: the
student's object-level, FoV-restricted feature vector (``core/policy/featurizer``). Reward: route
progress in units of 10 m minus the leaderboard's penalty weight of each new infraction
(1 − factor: a vehicle collision costs 0.4). ``terminated`` when the route ends, ``truncated`` at
``max_frames``. ``info`` carries the new events and the route completion.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium.error import ResetNeeded

from rogctl.core.metrics import PenaltyFactors
from rogctl.core.policy.featurizer import FeaturizerConfig, featurize, obs_dim
from rogctl.core.sim.scenarios import SCENARIO_TYPES, VARIANTS, build_scenario


class RogEnv(gym.Env):
    """One scenario type (``scenario``, ``variant``) as a gymnasium environment: every ``reset`` builds
    a new scene of it (seeded by ``reset(seed=...)``, else drawn from the env's generator); an episode
    is one route, at most ``max_frames`` frames of 0.05 s. See the module docstring for the spaces."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, scenario: str = "highway_dense", variant: str = "base", max_frames: int = 2400, featurizer: FeaturizerConfig = FeaturizerConfig(), render_mode: str | None = None):
        if scenario not in SCENARIO_TYPES:
            raise ValueError(f"unknown scenario '{scenario}'; valid: {', '.join(SCENARIO_TYPES)}")
        if variant not in VARIANTS:
            raise ValueError(f"unknown variant '{variant}'; valid: {', '.join(VARIANTS)}")
        self.scenario, self.variant, self.max_frames, self.featurizer = scenario, variant, max_frames, featurizer
        self.render_mode = render_mode
        self.action_space = gym.spaces.Box(np.array([0.0, 0.0, -1.0], np.float32), np.array([1.0, 1.0, 1.0], np.float32))
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_dim(featurizer),), np.float32)
        self._penalty = {k: 1.0 - v for k, v in PenaltyFactors().per_count().items()}
        self.world = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        scene_seed = int(self.np_random.integers(2**31)) if seed is None else int(seed)
        self.world = build_scenario(self.scenario, scene_seed, self.variant)
        self._progress = self.world.progress_s
        return featurize(self.world, self.featurizer), {"seed": scene_seed, "route_id": self.world.meta.route_id}

    def _scene(self):
        if self.world is None:
            raise ResetNeeded("call reset() before step() or render()")
        return self.world

    def step(self, action):
        w = self._scene()
        events = w.step(np.clip(np.asarray(action, np.float64), self.action_space.low, self.action_space.high))
        reward = (w.progress_s - self._progress) / 10.0 - sum(self._penalty.get(e.type, 0.0) for e in events)
        self._progress = w.progress_s
        info = {"events": [e.type for e in events], "rc": w.rc_pct}
        return featurize(w, self.featurizer), float(reward), w.done, (not w.done and w.frame >= self.max_frames), info

    def render(self):
        import matplotlib.pyplot as plt

        from rogctl.core.sim.render import draw_scene

        fig, ax = plt.subplots(figsize=(8, 5), dpi=80)
        draw_scene(ax, self._scene())
        fig.canvas.draw()
        image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
        plt.close(fig)
        return image
