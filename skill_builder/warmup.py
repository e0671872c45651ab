"""Value-function warm-up: fit a fresh critic on the cloned policy's returns before any
policy update, so the first PPO advantages on the target task are meaningful."""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch as th

from .skills import CRITIC_PREFIXES


@dataclass
class WarmupStats:
    env_steps: int
    epochs: int
    value_loss_before: float
    value_loss_after: float
    explained_variance_before: float
    explained_variance_after: float
    seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class Batch:
    obs: np.ndarray  # (T, n_envs, obs_dim), raw
    rewards: np.ndarray  # (T, n_envs), raw
    dones: np.ndarray  # (T, n_envs): episode ended (all Meta-World ends are truncations)
    final_obs: np.ndarray  # (T, n_envs, obs_dim), raw: the obs after each step, pre-reset


def collect(model: Any, venv: Any, n_steps: int) -> Batch:
    """Step `venv` (a VecNormalize) with the model's stochastic policy for about `n_steps`
    env steps; return raw observations and rewards, plus what follows each step."""
    n_envs = venv.num_envs
    horizon = max(1, math.ceil(n_steps / n_envs))
    obs_norm = venv.reset()
    raw = venv.get_original_obs()
    obs, rewards, dones, final = [], [], [], []
    for _ in range(horizon):
        with th.no_grad():
            actions, _, _ = model.policy(th.as_tensor(obs_norm, dtype=th.float32))
        actions = np.clip(actions.numpy(), model.action_space.low, model.action_space.high)
        obs.append(raw)
        obs_norm, _, done, infos = venv.step(actions)
        next_raw = venv.get_original_obs()
        rewards.append(venv.get_original_reward())
        dones.append(done)
        after = next_raw.copy()
        for i, info in enumerate(infos):
            if done[i] and "terminal_observation" in info:
                after[i] = venv.unnormalize_obs(info["terminal_observation"])
        final.append(after)
        raw = next_raw
    return Batch(np.array(obs), np.array(rewards, dtype=np.float64), np.array(dones), np.array(final))


def mc_returns(rewards: np.ndarray, dones: np.ndarray, bootstrap: np.ndarray, gamma: float) -> np.ndarray:
    """Discounted returns; after every step that ends an episode by truncation, and after
    the batch's last step, the tail is the critic's value of the following observation."""
    T = rewards.shape[0]
    out = np.zeros_like(rewards)
    tail = bootstrap[-1]
    for t in range(T - 1, -1, -1):
        tail = np.where(dones[t] | (t == T - 1), bootstrap[t], tail)
        out[t] = rewards[t] + gamma * tail
        tail = out[t]
    return out


def _explained_variance(pred: np.ndarray, target: np.ndarray) -> float:
    var = np.var(target)
    return float("nan") if var == 0 else float(1 - np.var(target - pred) / var)


def warm_up_value_function(
    model: Any,
    venv: Any,
    n_steps: int,
    max_epochs: int = 500,
    tol: float = 1e-3,
    patience: int = 10,
    lr: float = 1e-3,
    batch_size: int = 500,
) -> WarmupStats:
    """Collect a batch with the (cloned) policy and fit the model's value network to
    convergence on its Monte-Carlo returns, in PPO's normalised reward scale.

    Only critic parameters get gradients, so the policy is left bit-identical. Converged
    means the full-batch loss improved by less than `tol` (relative) for `patience` epochs.
    """
    t0 = time.time()
    batch = collect(model, venv, n_steps)
    T, n_envs = batch.rewards.shape
    policy = model.policy
    obs = th.as_tensor(venv.normalize_obs(batch.obs.reshape(T * n_envs, -1)), dtype=th.float32)
    after = th.as_tensor(venv.normalize_obs(batch.final_obs.reshape(T * n_envs, -1)), dtype=th.float32)
    rewards = venv.normalize_reward(batch.rewards) if venv.norm_reward else batch.rewards
    params = [p for n, p in policy.named_parameters() if n.startswith(CRITIC_PREFIXES)]
    optimizer = th.optim.Adam(params, lr=lr)
    gamma = float(model.gamma)
    rng = np.random.default_rng(0)

    def targets() -> th.Tensor:
        with th.no_grad():
            boot = policy.predict_values(after).numpy().reshape(T, n_envs)
        return th.as_tensor(mc_returns(rewards, batch.dones, boot, gamma).reshape(-1), dtype=th.float32)

    def full_loss(target: th.Tensor) -> tuple[float, float]:
        with th.no_grad():
            pred = policy.predict_values(obs).flatten()
        loss = float(th.mean((pred - target) ** 2))
        return loss, _explained_variance(pred.numpy(), target.numpy())

    target = targets()
    loss_before, ev_before = full_loss(target)
    best, stale, epochs = loss_before, 0, 0
    n = T * n_envs
    for epochs in range(1, max_epochs + 1):  # noqa: B007 (the last value is reported)
        for idx in np.array_split(rng.permutation(n), max(1, n // batch_size)):
            pred = policy.predict_values(obs[idx]).flatten()
            loss = th.mean((pred - target[idx]) ** 2)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        target = targets()
        current, _ = full_loss(target)
        if current < best * (1 - tol):
            best, stale = current, 0
        else:
            stale += 1
            if stale >= patience:
                break
    loss_after, ev_after = full_loss(target)
    return WarmupStats(T * n_envs, epochs, loss_before, loss_after, ev_before, ev_after, time.time() - t0)
