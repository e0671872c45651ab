"""One Meta-World task as a gymnasium env, and its vectorised, normalised form."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

EPISODE_LENGTH = 500  # Meta-World's max_path_length; stepping past it raises ValueError


@functools.lru_cache(maxsize=32)
def _benchmark(task: str, goal_seed: int) -> Any:
    import metaworld

    return metaworld.MT1(task, seed=goal_seed)


@functools.lru_cache(maxsize=32)
def goal_variations(task: str, goal_seed: int) -> tuple[list[Any], type]:
    """The task's 50 goal variations (MT1's train tasks) and its env class. With the exact fast paths
    on, the variations come from a file MT1 wrote before (`goal_cache`: the same Task objects, data
    bytes and all, for this Meta-World and numpy), else MT1 makes them (0.8 s: 50 env resets) and,
    with the fast paths on, writes that file."""
    from metaworld.env_dict import ALL_V3_ENVIRONMENTS

    from skill_builder.env import fast_env, goal_cache

    if not fast_env.enabled():
        benchmark = _benchmark(task, goal_seed)
        return [t for t in benchmark.train_tasks if t.env_name == task], benchmark.train_classes[task]
    goals = goal_cache.load(task, goal_seed)
    if goals is None:
        goals = [t for t in _benchmark(task, goal_seed).train_tasks if t.env_name == task]
        goal_cache.save(task, goal_seed, goals)
    return goals, ALL_V3_ENVIRONMENTS[task]


class MetaWorldTask(gym.Env):
    """A Meta-World task whose goal is drawn among its 50 variations on every reset.

    `goal_index` freezes one variation instead. Episodes are truncated at 500 steps and
    the final step's info carries `is_success`: whether Meta-World's `success` flag was 1
    at any step of the episode.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, task: str, seed: int = 0, goal_seed: int = 0, goal_index: int | None = None) -> None:
        from skill_builder.env import fast_env

        fast_env.install()
        goals, env_class = goal_variations(task, goal_seed)
        self.task = task
        self._goals = list(goals)
        if goal_index is not None and not 0 <= goal_index < len(self._goals):
            raise ValueError(f"goal_index {goal_index} outside [0, {len(self._goals)})")
        self._goal_index = goal_index
        self._env = env_class()
        self._env.set_task(self._goals[goal_index or 0])
        self._seed = int(seed)
        self._env.seed(self._seed)  # Meta-World ignores reset(seed=...)
        self._rng = np.random.default_rng(self._seed)
        self.observation_space = gym.spaces.Box(
            -np.inf, np.inf, shape=self._env.observation_space.shape, dtype=np.float32
        )
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        self.action_space.seed(int(seed))
        self._steps = 0
        self._succeeded = False
        self.goal = 0
        self.episode_successes: list[bool] = []  # one entry per finished episode

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            # SB3 reseeds every vectorised env with `model seed + env index` (set_random_seed), so
            # env i of seed s would replay env i-1 of seed s+1; mixing in the env's own
            # construction seed keeps every (seed, env index) stream independent.
            mixed = np.random.SeedSequence([self._seed, int(seed)])
            self._rng = np.random.default_rng(mixed)
            self._env.seed(int(mixed.generate_state(1)[0] % (2**31)))
        if self._goal_index is None:
            self.goal = int(self._rng.integers(len(self._goals)))
        else:
            self.goal = self._goal_index
        self._env.set_task(self._goals[self.goal])
        obs, info = self._env.reset()
        self._steps = 0
        self._succeeded = False
        return obs.astype(np.float32), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, _, _, info = self._env.step(np.asarray(action, dtype=np.float32))
        truncated = self.after_step(info)
        return obs.astype(np.float32), float(reward), False, truncated, info

    def after_step(self, info: dict[str, Any]) -> bool:
        """The bookkeeping after the Meta-World env's step (also the batched vec env's): the step count,
        the success flag, the time limit. Returns whether the episode is truncated."""
        self._steps += 1
        self._succeeded = self._succeeded or bool(info.get("success", 0.0))
        truncated = self._steps >= EPISODE_LENGTH
        if truncated:
            info["is_success"] = self._succeeded
            self.episode_successes.append(self._succeeded)
        return truncated

    def close(self) -> None:
        self._env.close()


def _make(task: str, seed: int, goal_seed: int, goal_index: int | None) -> gym.Env:
    from stable_baselines3.common.monitor import Monitor

    return Monitor(MetaWorldTask(task, seed, goal_seed, goal_index), info_keywords=("is_success",))


def env_seed(seed: int, rank: int) -> int:
    """Independent per-env seeds, so seed s rank 1 never equals seed s+1 rank 0."""
    return int(np.random.SeedSequence([seed, rank]).generate_state(1)[0])


def env_factories(
    task: str, seed: int, n_envs: int, goal_seed: int = 0, goal_index: int | None = None
) -> list[Callable[[], gym.Env]]:
    """Picklable env factories (plain arguments only: envs must never be pickled)."""
    return [functools.partial(_make, task, env_seed(seed, rank), goal_seed, goal_index) for rank in range(n_envs)]


def make_vec_env(
    task: str,
    seed: int,
    n_envs: int,
    vec_env: str = "dummy",
    goal_seed: int = 0,
    goal_index: int | None = None,
):
    """A DummyVecEnv or SubprocVecEnv of `n_envs` copies of `task`; with the exact fast paths of
    `fast_env` on (unless `fast_env.disable()` was called), the dummy layout is a
    `BatchedMetaWorldVecEnv`, which steps all envs in one call with the same bits."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    from skill_builder.env import fast_env
    from skill_builder.env.batched import BatchedMetaWorldVecEnv

    factories = env_factories(task, seed, n_envs, goal_seed, goal_index)
    if vec_env == "subproc":
        return SubprocVecEnv(factories, start_method="forkserver")
    if not fast_env.enabled():
        return DummyVecEnv(factories)
    return BatchedMetaWorldVecEnv(factories, task_type=MetaWorldTask)
