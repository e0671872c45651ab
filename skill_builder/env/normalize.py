"""SB3's VecNormalize with a leaner step that computes the same numbers.

Per vec step VecNormalize spends more time in Python than in arithmetic on its (n_envs, 39) arrays:
`np.mean` / `np.var` through their dispatchers, a `deepcopy` of the observations that normalisation
replaces anyway, `np.clip` through its wrapper. `LeanVecNormalize.step_wait` calls the same numpy
functions (`_methods._mean`, `_methods._var`, the `clip` ufunc) on the same arrays in the same order,
without the detours; anything but a flat array observation with plain `RunningMeanStd` statistics
goes to VecNormalize's own step. `tests/test_batched_env.py` checks a whole rollout against it.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from numpy._core import _methods
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.vec_env import VecNormalize
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from skill_builder.env.fast_step import clip


def update(rms: RunningMeanStd, arr: np.ndarray) -> None:
    """RunningMeanStd.update: np.mean and np.var's own implementations on the batch, then its moments."""
    if type(rms) is not RunningMeanStd:  # e.g. frozen statistics (rl/cloning.py): their own update
        rms.update(arr)
        return
    batch_mean = _methods._mean(arr, axis=0, dtype=None, out=None)
    batch_var = _methods._var(arr, axis=0, dtype=None, out=None, ddof=0)
    rms.update_from_moments(batch_mean, batch_var, arr.shape[0])


class LeanVecNormalize(VecNormalize):
    """VecNormalize whose step skips the dispatch wrappers and the discarded deepcopy."""

    def _lean(self) -> bool:
        return isinstance(self.observation_space, spaces.Box) and isinstance(self.obs_rms, RunningMeanStd)

    def _normalize(self, obs: np.ndarray) -> np.ndarray:
        """normalize_obs of an array (its deepcopy is replaced by the result, so it is left out)."""
        rms = self.obs_rms
        return clip((obs - rms.mean) / np.sqrt(rms.var + self.epsilon), -self.clip_obs, self.clip_obs).astype(
            np.float32
        )

    def step_wait(self) -> VecEnvStepReturn:
        if not self._lean():
            return super().step_wait()
        obs, rewards, dones, infos = self.venv.step_wait()
        self.old_obs = obs
        self.old_reward = rewards
        if self.training and self.norm_obs:
            update(self.obs_rms, obs)
        obs = self._normalize(obs) if self.norm_obs else np.copy(obs)
        if self.training:
            self.returns = self.returns * self.gamma + rewards
            update(self.ret_rms, self.returns)
        rewards = self.normalize_reward(rewards)
        for idx in np.flatnonzero(dones).tolist():
            if "terminal_observation" in infos[idx]:
                terminal = infos[idx]["terminal_observation"]
                infos[idx]["terminal_observation"] = self._normalize(terminal) if self.norm_obs else np.copy(terminal)
        self.returns[dones] = 0
        return obs, rewards, dones, infos

    def normalize_reward(self, reward: np.ndarray) -> np.ndarray:
        if self.norm_reward:
            reward = clip(reward / np.sqrt(self.ret_rms.var + self.epsilon), -self.clip_reward, self.clip_reward)
        return reward.astype(np.float32)
