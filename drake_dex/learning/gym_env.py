"""A single in-hand environment with the gymnasium API (for users and gymnasium tooling).

Training uses the batched `InHandEnv` directly; this wrapper runs one copy and returns
gymnasium's (obs, reward, terminated, truncated, info), reward = dense + sparse (both also
in `info`), and the ended episode's last observation on termination (gymnasium semantics).
"""

import gymnasium as gym
import numpy as np

from drake_dex.learning.inhand_env import InHandEnv, InHandEnvConfig
from drake_dex.observation import POLICY_OBS_DIM


class InHandGymEnv(gym.Env):
    """gymnasium.Env over one copy of the Drake in-hand task."""

    metadata = {"render_modes": []}

    def __init__(self, config: InHandEnvConfig | None = None):
        config = config or InHandEnvConfig()
        config.num_copies = 1
        self._env = InHandEnv(config)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (POLICY_OBS_DIM,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (12,), np.float32)
        self._needs_reset_seed = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(2**31))
        batch = self._env.reset(seed)
        return batch.policy_obs[0], {}

    def step(self, action):
        batch = self._env.step(np.asarray(action, float)[None])
        terminated, truncated = bool(batch.terminated[0]), bool(batch.truncated[0])
        obs = batch.info["final_policy_obs"][0] if terminated or truncated else batch.policy_obs[0]
        info = {
            "reward_dense": float(batch.reward_dense[0]),
            "reward_sparse": float(batch.reward_sparse[0]),
            "success": bool(batch.info["success"][0]),
            "drop": bool(batch.info["drop"][0]),
        }
        reward = info["reward_dense"] + info["reward_sparse"]
        return obs.astype(np.float32), reward, terminated, truncated, info
