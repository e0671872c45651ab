"""Re-evaluate a stored skill on its own task (for forgetting)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .skills import Skill, SkillLibrary


def success_rate(
    library: SkillLibrary, skill: Skill, episodes: int, seed: int, deterministic: bool = False, **env_kw: Any
) -> float:
    """Success rate of `skill` over `episodes` fresh episodes of its task (goals resampled),
    with its stored observation statistics frozen."""
    from stable_baselines3.common.vec_env import VecNormalize

    from .envs import make_vec_env

    model, stats = library.load(skill)
    n_envs = min(episodes, 8)
    venv = VecNormalize(make_vec_env(skill.task, seed, n_envs, **env_kw), norm_reward=False, training=False)
    venv.obs_rms.mean, venv.obs_rms.var, venv.obs_rms.count = stats["mean"], stats["var"], float(stats["count"])
    obs = venv.reset()
    outcomes: list[float] = []
    while len(outcomes) < episodes:
        action, _ = model.predict(obs, deterministic=deterministic)
        obs, _, dones, infos = venv.step(action)
        outcomes.extend(float(info["is_success"]) for info, d in zip(infos, dones, strict=True) if d)
    venv.close()
    return float(np.mean(outcomes[:episodes]))
