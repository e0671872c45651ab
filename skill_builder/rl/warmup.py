"""Value-function warm-up: fit a fresh critic on the cloned policy's returns before any
policy update, so the first PPO advantages on the target task are meaningful.

`collect` steps the env with the cloned policy; `fit_value_function` fits the critic on the
batch's Monte-Carlo returns with early stopping on held-out episodes; `warm_up_value_function`
does both.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch as th

from skill_builder.rl.skill_models import CRITIC_PREFIXES


@dataclass
class WarmupStats:
    """What a warm-up did. `value_loss_*` and `explained_variance_*` are on the episodes the
    critic was fitted to, `heldout_*` on the held-out ones (NaN when the batch had too few
    episodes to hold any out); `epochs` ran, the critic of `best_epoch` was kept;
    `fit_seconds` is the fit's compute alone, `seconds` adds the collection's env steps."""

    env_steps: int
    epochs: int
    value_loss_before: float
    value_loss_after: float
    explained_variance_before: float
    explained_variance_after: float
    seconds: float = 0.0
    heldout_value_loss_before: float = math.nan
    heldout_value_loss_after: float = math.nan
    heldout_explained_variance_before: float = math.nan
    heldout_explained_variance_after: float = math.nan
    best_epoch: int = 0  # the epoch whose critic was kept (0: the initial one)
    episodes: int = 0
    heldout_episodes: int = 0
    fit_seconds: float = 0.0
    collect_seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class Batch:
    """Steps of `n_envs` envs, time-major. All Meta-World ends are truncations."""

    obs: np.ndarray  # (T, n_envs, obs_dim), raw
    rewards: np.ndarray  # (T, n_envs), raw
    dones: np.ndarray  # (T, n_envs): episode ended
    final_obs: np.ndarray  # (T, n_envs, obs_dim), raw: the obs after each step, pre-reset
    infos: list[list[dict[str, Any]]] = field(default_factory=list)  # per step, per env (is_success at ends)
    seconds: float = 0.0  # wall time of the collection

    @property
    def env_steps(self) -> int:
        return int(self.rewards.size)

    def episode_ids(self) -> np.ndarray:
        """(T, n_envs) ids of the episode each step belongs to, unique across envs; a batch's
        unfinished last episode of an env is an episode too."""
        return segment_ids(self.dones)


def collect(model: Any, venv: Any, n_steps: int) -> Batch:
    """Step `venv` (a VecNormalize) with the model's stochastic policy for about `n_steps`
    env steps; return raw observations and rewards, plus what follows each step."""
    t0 = time.perf_counter()
    clip = venv.clip_obs
    # VecNormalize hands back an episode's last observation normalised and clipped: unclipped,
    # unnormalize_obs recovers it exactly (clipped under a skill's near-constant features, it
    # would not); the policy still sees the observations clipped, as VecNormalize clips them
    venv.clip_obs = np.inf
    try:
        horizon = max(1, math.ceil(n_steps / venv.num_envs))
        steps = _steps(model, venv, horizon, clip if venv.norm_obs else np.inf)
    finally:
        venv.clip_obs = clip
    return Batch(*steps, time.perf_counter() - t0)


def _steps(
    model: Any, venv: Any, horizon: int, clip: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[list[dict[str, Any]]]]:
    """`collect`'s loop: observations, rewards, dones, following observations and infos."""
    obs_norm = np.clip(venv.reset(), -clip, clip)
    raw = venv.get_original_obs()
    obs, rewards, dones, final, all_infos = [], [], [], [], []
    # LeanPPO's inlined policy forward draws the very same actions, with less overhead
    forward = model._forward if getattr(model, "_lean_ok", False) else model.policy
    for _ in range(horizon):
        with th.no_grad():
            actions, _, _ = forward(th.as_tensor(obs_norm, dtype=th.float32))
        actions = np.clip(actions.numpy(), model.action_space.low, model.action_space.high)
        obs.append(raw)
        obs_norm, _, done, infos = venv.step(actions)
        obs_norm = np.clip(obs_norm, -clip, clip)
        next_raw = venv.get_original_obs()
        rewards.append(venv.get_original_reward())
        dones.append(done)
        after = next_raw.copy()
        for i, info in enumerate(infos):
            if done[i] and "terminal_observation" in info:
                after[i] = venv.unnormalize_obs(info["terminal_observation"])
        final.append(after)
        all_infos.append(list(infos))
        raw = next_raw
    return (
        np.array(obs),
        np.array(rewards, dtype=np.float64),
        np.array(dones),
        np.array(final),
        all_infos,
    )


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


def segment_ids(dones: np.ndarray) -> np.ndarray:
    """(T, n_envs) episode ids: a new episode starts after every done, per env column."""
    T, n_envs = dones.shape
    starts = np.zeros((T, n_envs), dtype=np.int64)
    starts[1:] = dones[:-1]
    per_env = np.cumsum(starts, axis=0)  # episode index within each env
    counts = per_env[-1] + 1
    offsets = np.concatenate([[0], np.cumsum(counts)[:-1]])
    return per_env + offsets[None, :]


def explained_variance(pred: np.ndarray, target: np.ndarray) -> float:
    """1 - Var(target - pred) / Var(target); NaN for a constant target."""
    var = np.var(target)
    return float("nan") if var == 0 else float(1 - np.var(target - pred) / var)


@dataclass
class FitData:
    """A batch as tensors for fitting: every sample's return is `base + discount * V(end obs
    of its episode)`, so the bootstrapped targets are cheap to recompute after each update."""

    obs: th.Tensor  # (N, obs_dim), normalised
    base: th.Tensor  # (N,) discounted normalised rewards to the episode's last step
    discount: th.Tensor  # (N,) gamma ** (steps to the episode's end, inclusive)
    end: th.Tensor  # (N,) index into end_obs
    end_obs: th.Tensor  # (E, obs_dim) normalised obs after each episode's last step
    episode: np.ndarray  # (N,) episode id of each sample

    def subset(self, mask: np.ndarray) -> FitData:
        """The samples of `mask` (episodes must be kept whole: ends are not re-indexed)."""
        idx = th.as_tensor(np.flatnonzero(mask))
        return FitData(
            self.obs[idx], self.base[idx], self.discount[idx], self.end[idx], self.end_obs, self.episode[mask]
        )

    def targets(self, policy: Any) -> th.Tensor:
        """The Monte-Carlo returns bootstrapped with the critic's current values (no gradient)."""
        with th.no_grad():
            boot = policy.predict_values(self.end_obs).flatten()
        return self.base + self.discount * boot[self.end]


def prepare(venv: Any, batch: Batch, gamma: float) -> FitData:
    """Normalise a batch with `venv`'s current statistics and decompose its returns (see
    `FitData`); rewards are in PPO's normalised scale when `venv` normalises them."""
    T, n_envs = batch.rewards.shape
    rewards = venv.normalize_reward(batch.rewards) if venv.norm_reward else batch.rewards
    episode = segment_ids(batch.dones)
    ends = np.asarray(batch.dones, dtype=bool).copy()
    ends[-1] = True
    base = np.zeros((T, n_envs))
    discount = np.zeros((T, n_envs))
    acc, disc = np.zeros(n_envs), np.ones(n_envs)
    for t in range(T - 1, -1, -1):
        acc = np.where(ends[t], 0.0, acc)
        disc = np.where(ends[t], 1.0, disc)
        acc = rewards[t] + gamma * acc
        disc = gamma * disc
        base[t], discount[t] = acc, disc
    # end_obs is ordered by episode id: the ids count episodes env by env, in time order
    end_t, end_env = np.nonzero(ends.T)[1], np.nonzero(ends.T)[0]
    end_obs = batch.final_obs[end_t, end_env]
    return FitData(
        obs=th.as_tensor(venv.normalize_obs(batch.obs.reshape(T * n_envs, -1)), dtype=th.float32),
        base=th.as_tensor(base.reshape(-1), dtype=th.float32),
        discount=th.as_tensor(discount.reshape(-1), dtype=th.float32),
        end=th.as_tensor(episode.reshape(-1)),
        end_obs=th.as_tensor(venv.normalize_obs(end_obs), dtype=th.float32),
        episode=episode.reshape(-1),
    )


def split_episodes(episode: np.ndarray, holdout: float, seed: int = 0) -> np.ndarray:
    """Mask of the samples whose episode is held out: `holdout` of the episodes, rounded down
    (so none of a batch with fewer than 1 / holdout episodes), never all of them."""
    ids = np.unique(episode)
    k = min(math.floor(holdout * len(ids) + 1e-9), len(ids) - 1)
    held = np.random.default_rng(seed).choice(ids, size=k, replace=False) if k > 0 else ids[:0]
    return np.isin(episode, held)


def critic_parameters(policy: Any) -> list[th.nn.Parameter]:
    """The value network's parameters (the actor's are never touched by the warm-up)."""
    return [p for n, p in policy.named_parameters() if n.startswith(CRITIC_PREFIXES)]


def evaluate(policy: Any, data: FitData) -> tuple[float, float]:
    """Value loss (MSE) and explained variance of the critic on `data`."""
    if len(data.base) == 0:
        return math.nan, math.nan
    target = data.targets(policy)
    with th.no_grad():
        pred = policy.predict_values(data.obs).flatten()
    return float(th.mean((pred - target) ** 2)), explained_variance(pred.numpy(), target.numpy())


def fit_value_function(
    model: Any,
    venv: Any,
    batch: Batch,
    max_epochs: int = 500,
    tol: float = 1e-3,
    patience: int = 50,
    lr: float = 1e-2,
    batch_size: int = 0,
    holdout: float = 0.25,
) -> WarmupStats:
    """Fit the model's value network on `batch`'s Monte-Carlo returns in PPO's normalised
    reward scale with Adam, and keep the critic of the best held-out loss.

    A `holdout` fraction of the batch's episodes is left out of the fit. An epoch is one pass
    over the other episodes in minibatches of `batch_size` (0: one full-batch step), with the
    bootstrapped targets recomputed first; after each, the held-out loss is checked, and the fit
    stops once it has not improved by `tol` (relative) for `patience` epochs (at most
    `max_epochs`). A batch with too few episodes to hold any out (see `split_episodes`) is
    fitted the same way on the in-sample loss.
    Only critic parameters get gradients, so the policy stays bit-identical.
    """
    t0 = time.perf_counter()
    policy = model.policy
    data = prepare(venv, batch, float(model.gamma))
    held = split_episodes(data.episode, holdout)
    train, valid = data.subset(~held), data.subset(held)
    watch = valid if held.any() else train
    loss_before, ev_before = evaluate(policy, train)
    held_before = evaluate(policy, valid)
    best_epoch, epochs = _fit(policy, train, watch, max_epochs, tol, patience, lr, batch_size)
    loss_after, ev_after = evaluate(policy, train)
    held_after = evaluate(policy, valid)
    fit_seconds = time.perf_counter() - t0
    return WarmupStats(
        env_steps=batch.env_steps,
        epochs=epochs,
        value_loss_before=loss_before,
        value_loss_after=loss_after,
        explained_variance_before=ev_before,
        explained_variance_after=ev_after,
        seconds=batch.seconds + fit_seconds,
        heldout_value_loss_before=held_before[0],
        heldout_value_loss_after=held_after[0],
        heldout_explained_variance_before=held_before[1],
        heldout_explained_variance_after=held_after[1],
        best_epoch=best_epoch,
        episodes=len(np.unique(data.episode)),
        heldout_episodes=len(np.unique(data.episode[held])),
        fit_seconds=fit_seconds,
        collect_seconds=batch.seconds,
    )


def _fit(
    policy: Any, train: Any, watch: Any, max_epochs: int, tol: float, patience: int, lr: float, batch_size: int
) -> tuple[int, int]:
    """Adam on the critic until the loss on `watch` stalls; the critic is left at its best epoch.
    Returns (best epoch, epochs run)."""
    params = critic_parameters(policy)
    optimizer = th.optim.Adam(params, lr=lr)
    rng = np.random.default_rng(0)
    n = len(train.base)
    chunks = 1 if batch_size <= 0 else max(1, n // batch_size)
    best, best_state, best_epoch, stale, epochs = evaluate(policy, watch)[0], _copy(params), 0, 0, 0
    for epochs in range(1, max_epochs + 1):
        _epoch(policy, optimizer, train, np.array_split(rng.permutation(n), chunks) if chunks > 1 else [None])
        current = evaluate(policy, watch)[0]
        if current < best * (1 - tol):
            best, best_state, best_epoch, stale = current, _copy(params), epochs, 0
        else:
            stale += 1
            if stale >= patience:
                break
    _restore(params, best_state)
    return best_epoch, epochs


def _epoch(policy: Any, optimizer: th.optim.Optimizer, train: Any, minibatches: list[Any]) -> None:
    """One pass over `train` in `minibatches` (index arrays; [None]: one full-batch step), the
    bootstrapped targets recomputed first."""
    target = train.targets(policy)
    for idx in minibatches:
        obs, tgt = (train.obs, target) if idx is None else (train.obs[idx], target[idx])
        loss = th.mean((policy.predict_values(obs).flatten() - tgt) ** 2)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()


def _copy(params: list[th.nn.Parameter]) -> list[th.Tensor]:
    return [p.detach().clone() for p in params]


def _restore(params: list[th.nn.Parameter], values: list[th.Tensor]) -> None:
    with th.no_grad():
        for p, v in zip(params, values, strict=True):
            p.copy_(v)


def warm_up_value_function(
    model: Any,
    venv: Any,
    n_steps: int,
    max_epochs: int = 500,
    tol: float = 1e-3,
    patience: int = 50,
    lr: float = 1e-2,
    batch_size: int = 0,
    holdout: float = 0.25,
) -> WarmupStats:
    """Collect a batch with the (cloned) policy (`collect`) and fit the critic on it
    (`fit_value_function`)."""
    batch = collect(model, venv, n_steps)
    return fit_value_function(model, venv, batch, max_epochs, tol, patience, lr, batch_size, holdout)
