"""A job's Meta-World envs stepped together: one call steps all `n_envs`, with the bits of their own steps.

`BatchedMetaWorldVecEnv` is the trainer's vec env when the exact fast paths are on (`make_vec_env`). Its
`step_wait` does, for all envs of the vec env at once, what `DummyVecEnv` -> `Monitor` -> `MetaWorldTask`
-> `SawyerXYZEnv.step` do env by env:

1. the actions as float32 (MetaWorldTask's cast), the mocap deltas (`clip(a, -1, 1) * action_scale`)
   for every env in one array operation: elementwise, so each env's row has the bits of its own step;
2. per env, the mocap and control writes and MuJoCo's `mj_step(nstep=frame_skip)`,
   `mj_rnePostConstraint` and `mj_forward`, one C call each with no Python in between substeps;
3. per env, the observation and Meta-World's own reward code (`evaluate_state`, on the exact fast
   helpers of `fast_step`): each task's reward is its own Python, kept as it is so every record keeps
   its meaning; the observations' float32 cast for all envs at once;
4. the time limit, success flag and episode statistics that MetaWorldTask and Monitor keep, in their
   own attributes (so `get_attr("episode_successes")`, `env_method("get_episode_rewards")` and resets
   work as before).

Anything it does not recognise (other wrappers, a Monitor writing a file, an env whose step or reward
helpers are not the fast paths) is stepped by the inherited `ShallowInfoDummyVecEnv.step_wait`.
`tests/test_batched_env.py` compares it with the stock `DummyVecEnv` step by step over whole episodes.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from skill_builder.env import fast_env, fast_step
from skill_builder.env.fast_env import ShallowInfoDummyVecEnv


class BatchedMetaWorldVecEnv(ShallowInfoDummyVecEnv):
    """ShallowInfoDummyVecEnv of Monitor(MetaWorldTask) envs whose step steps all envs in one call."""

    def __init__(self, env_fns: list[Any], task_type: type | None = None) -> None:
        """`task_type`: the class of the envs inside their Monitor (MetaWorldTask, which passes itself:
        the vec env never imports it); envs of another class are stepped one by one."""
        super().__init__(env_fns)
        self._layers = [_layers(env, task_type) for env in self.envs]

    def batched(self) -> bool:
        """Whether the next step takes the batched path (every env recognised, fast paths on)."""
        return fast_env.enabled() and all(layers is not None and _fast(layers[2]) for layers in self._layers)

    def step_wait(self) -> VecEnvStepReturn:
        if not self.batched():
            return super().step_wait()
        actions = np.asarray(self.actions, dtype=np.float32)
        deltas = _mocap_deltas([layers[2] for layers in self._layers], actions)  # type: ignore[index]
        for env_idx, layers in enumerate(self._layers):
            monitor, task, inner = layers  # type: ignore[misc]
            if monitor.needs_reset:
                raise RuntimeError("Tried to step environment that needs reset")
            fast_step.physics(inner, actions[env_idx], deltas[env_idx])
        steps = [fast_step.finish(layers[2], actions[i]) for i, layers in enumerate(self._layers)]  # type: ignore[index]
        obs32 = np.stack([step[0] for step in steps]).astype(np.float32)
        for env_idx, (layers, (_, reward, _, _, info)) in enumerate(zip(self._layers, steps, strict=True)):
            monitor, task, _ = layers  # type: ignore[misc]
            truncated = task.after_step(info)
            _monitor_step(monitor, float(reward), truncated, info)
            self.buf_rews[env_idx] = float(reward)
            self.buf_infos[env_idx] = info
            self.buf_dones[env_idx] = truncated
            info["TimeLimit.truncated"] = truncated
            obs = obs32[env_idx]
            if truncated:
                info["terminal_observation"] = obs.copy()
                obs, self.reset_infos[env_idx] = self.envs[env_idx].reset()
            self._save_obs(env_idx, obs)
        infos = [dict(info) for info in self.buf_infos]
        return self._obs_from_buf(), np.copy(self.buf_rews), np.copy(self.buf_dones), infos


def _layers(env: Any, task_type: type | None) -> tuple[Monitor, Any, Any] | None:
    """(Monitor, MetaWorldTask, Meta-World env) if `env` is exactly that stack, else None."""
    from metaworld.sawyer_xyz_env import SawyerXYZEnv

    if type(env) is not Monitor or env.results_writer is not None or tuple(env.info_keywords) != ("is_success",):
        return None
    task = env.env
    if task_type is None or type(task) is not task_type or not isinstance(task._env, SawyerXYZEnv):
        return None
    return env, task, task._env


def _fast(inner: Any) -> bool:
    """Whether `inner` steps through the fast paths (nothing in its class overrides them)."""
    cls = type(inner)
    return cls.step is fast_step.step and cls.set_xyz_action is fast_step.set_xyz_action


def _mocap_deltas(inners: list[Any], actions: np.ndarray) -> list[np.ndarray | None]:
    """set_xyz_action's `clip(action, -1, 1) * action_scale` for every env in one operation (every
    Sawyer env has the same scale; with another, each env computes its own)."""
    scales = {inner.action_scale for inner in inners}
    if len(scales) != 1:  # pragma: no cover
        return [None] * len(inners)
    return list(fast_step.clip(actions[:, :3], -1, 1) * scales.pop())


def _monitor_step(monitor: Monitor, reward: float, truncated: bool, info: dict[str, Any]) -> None:
    """Monitor.step's bookkeeping (never terminated: Meta-World's envs only truncate)."""
    monitor.rewards.append(reward)
    if truncated:
        monitor.needs_reset = True
        ep_rew = sum(monitor.rewards)
        ep_len = len(monitor.rewards)
        ep_info = {"r": round(ep_rew, 6), "l": ep_len, "t": round(time.time() - monitor.t_start, 6)}
        for key in monitor.info_keywords:
            ep_info[key] = info[key]
        monitor.episode_returns.append(ep_rew)
        monitor.episode_lengths.append(ep_len)
        monitor.episode_times.append(time.time() - monitor.t_start)
        ep_info.update(monitor.current_reset_info)
        info["episode"] = ep_info
    monitor.total_steps += 1
