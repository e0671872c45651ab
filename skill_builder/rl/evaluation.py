"""Re-evaluate a stored skill on its own task (for forgetting)."""

from __future__ import annotations

from typing import Any

import numpy as np

from skill_builder.rl.skill_models import load_skill
from skill_builder.store.skills import Skill, SkillLibrary


def success_rate(
    library: SkillLibrary,
    skill: Skill,
    episodes: int,
    seed: int,
    deterministic: bool = False,
    ppo: Any = None,
    **env_kw: Any,
) -> float:
    """Success rate of `skill` over `episodes` fresh episodes of its task (goals resampled),
    with its stored observation statistics frozen and normalised as the preset `ppo` does
    (its clip and epsilon; None: VecNormalize's defaults). Its actions are drawn from `seed`,
    and the caller's random streams are left as they were."""
    from stable_baselines3.common.utils import set_random_seed

    from skill_builder.rl.checkpoint import kept_rng

    with kept_rng():
        set_random_seed(seed)
        return _success_rate(library, skill, episodes, seed, deterministic, ppo, **env_kw)


def _success_rate(
    library: SkillLibrary, skill: Skill, episodes: int, seed: int, deterministic: bool, ppo: Any, **env_kw: Any
) -> float:
    from stable_baselines3.common.vec_env import VecNormalize

    from skill_builder.env.meta_world import make_vec_env

    model, stats = load_skill(library, skill)
    n_envs = min(episodes, 8)
    norm = {"clip_obs": ppo.clip_obs, "epsilon": ppo.obs_norm_epsilon} if ppo is not None else {}
    venv = VecNormalize(make_vec_env(skill.task, seed, n_envs, **env_kw), norm_reward=False, training=False, **norm)
    venv.obs_rms.mean, venv.obs_rms.var, venv.obs_rms.count = stats["mean"], stats["var"], float(stats["count"])
    obs = venv.reset()
    outcomes: list[float] = []
    while len(outcomes) < episodes:
        action, _ = model.predict(obs, deterministic=deterministic)
        obs, _, dones, infos = venv.step(action)
        outcomes.extend(float(info["is_success"]) for info, d in zip(infos, dones, strict=True) if d)
    venv.close()
    return float(np.mean(outcomes[:episodes]))


def random_policy_return(task: str, episodes: int = 8, seed: int = 0, goal_seed: int = 0) -> float:
    """Mean episode return of uniformly random actions on `task` (goals resampled): the floor
    below which a transfer counts as collapsed."""
    from skill_builder.env.meta_world import EPISODE_LENGTH, MetaWorldTask

    env = MetaWorldTask(task, seed=seed, goal_seed=goal_seed)
    returns = []
    for _ in range(episodes):
        env.reset()
        total = 0.0
        for _ in range(EPISODE_LENGTH):
            _, reward, _, _, _ = env.step(env.action_space.sample())
            total += reward
        returns.append(total)
    env.close()
    return float(np.mean(returns))
