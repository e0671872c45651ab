"""SB3's PPO with a leaner rollout and update that learns exactly what SB3 learns.

`LeanPPO` is a subclass of `stable_baselines3.PPO`. For the policies this project builds (MLP
actor and critic, diagonal Gaussian, no gSDE, on CPU) it runs, per env step and per minibatch, the
tensor operations SB3 runs, in the same order, without the generic code around them, so the same
seed gives bit-identical weights and optimiser state (tested against plain SB3):

- the policy forward calls the layers directly instead of building `Normal` distributions;
- the rollout writes into the buffer without its intermediate copies;
- minibatches are indexed from tensors made once per update, not copied out of numpy arrays;
- the Adam step calls torch's multi-tensor Adam directly (on CPU it runs the same per-tensor
  kernels as the default loop) and gradient clipping calls the same foreach operations, both
  without their wrappers;
- without an entropy bonus the (exactly zero) entropy term is left out of the graph;
- the per-minibatch `.item()` logging calls become one reduction per update;
- torch's optimiser code imports `torch._dynamo` (1.5-2 s) on first use only to disable a
  compiler nothing here runs: construction, saving and loading skip that import.

Anything else (another policy or action space, value clipping, `target_kl`, optimiser hooks) runs
SB3's own code. Every update leaves its diagnostics in `last_update` (see `LeanPPO.train`).
"""

from __future__ import annotations

import contextlib
import functools
import inspect
import math
import sys
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.common.utils import explained_variance, obs_as_tensor
from stable_baselines3.common.vec_env import VecEnv
from torch.nn import functional as F
from torch.optim import optimizer as torch_optimizer
from torch.optim.adam import adam as adam_functional
from torch.optim.optimizer import Optimizer

_LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))
_HALF_LOG_2PI_E = 0.5 + 0.5 * math.log(2 * math.pi)
# Optimizer methods wrapped in `torch._disable_dynamo`, which imports torch._dynamo on first call.
_DYNAMO_DISABLED = ("add_param_group", "state_dict", "load_state_dict", "zero_grad")


@contextlib.contextmanager
def eager_optimizers() -> Iterator[None]:
    """Within this block, torch's optimiser methods run without their `torch._dynamo.disable`
    wrappers (which only matter under `torch.compile`), so they do not import torch._dynamo."""
    if "torch._dynamo" in sys.modules:  # already paid for: nothing to skip
        yield
        return
    saved = {}
    for name in _DYNAMO_DISABLED:
        wrapped = Optimizer.__dict__.get(name)
        raw = getattr(wrapped, "__wrapped__", None)
        if raw is not None:
            saved[name] = wrapped
            setattr(Optimizer, name, raw)
    try:
        yield
    finally:
        for name, wrapped in saved.items():
            setattr(Optimizer, name, wrapped)


def _sequential(net: th.nn.Sequential, x: th.Tensor) -> th.Tensor:
    """`net(x)` for a Sequential of Linear / Tanh / ReLU layers, without module-call overhead
    (the same functions nn.Linear, nn.Tanh and nn.ReLU call)."""
    for layer in net:
        if type(layer) is th.nn.Linear:
            x = F.linear(x, layer.weight, layer.bias)
        elif type(layer) is th.nn.Tanh:
            x = th.tanh(x)
        elif type(layer) is th.nn.ReLU:
            x = th.relu(x)
        else:
            x = layer(x)
    return x


def _linear(layer: th.nn.Linear, x: th.Tensor) -> th.Tensor:
    return F.linear(x, layer.weight, layer.bias)


def _clip_grad_norm(params: list[th.nn.Parameter], max_norm: float) -> None:
    """th.nn.utils.clip_grad_norm_ for CPU tensors of one dtype: the same foreach operations,
    without its per-call grouping by device and dtype."""
    with th.no_grad():
        grads = [p.grad for p in params if p.grad is not None]
        if not grads:
            return
        total_norm = th.linalg.vector_norm(th.stack(list(th._foreach_norm(grads, 2.0))), 2.0)
        clip_coef = max_norm / (total_norm + 1e-6)
        th._foreach_mul_(grads, th.clamp(clip_coef, max=1.0))


def _no_grad_call(fn: Callable[..., Any], *args: Any) -> None:
    with th.no_grad():
        fn(*args)


def _adam_step(optimizer: th.optim.Adam) -> None:
    """Adam.step() without its wrappers, through torch's multi-tensor implementation."""
    with th.no_grad():
        for group in optimizer.param_groups:
            params: list[th.Tensor] = []
            grads: list[th.Tensor] = []
            exp_avgs: list[th.Tensor] = []
            exp_avg_sqs: list[th.Tensor] = []
            max_exp_avg_sqs: list[th.Tensor] = []
            steps: list[th.Tensor] = []
            has_complex = optimizer._init_group(group, params, grads, exp_avgs, exp_avg_sqs, max_exp_avg_sqs, steps)
            beta1, beta2 = group["betas"]
            adam_functional(
                params,
                grads,
                exp_avgs,
                exp_avg_sqs,
                max_exp_avg_sqs,
                steps,
                amsgrad=group["amsgrad"],
                has_complex=has_complex,
                beta1=beta1,
                beta2=beta2,
                lr=group["lr"],
                weight_decay=group["weight_decay"],
                eps=group["eps"],
                maximize=group["maximize"],
                foreach=True,
                capturable=False,
                differentiable=False,
                fused=None,
                grad_scale=None,
                found_inf=None,
                decoupled_weight_decay=group["decoupled_weight_decay"],
            )


class LeanPPO(PPO):
    """stable_baselines3.PPO with the same learning and less Python per step and minibatch."""

    last_update: dict[str, float]

    def _setup_model(self) -> None:
        with eager_optimizers():
            super()._setup_model()
        self.last_update = {}
        self._lean_ok = self._lean_supported()
        self._raw_step = inspect.unwrap(type(self.policy.optimizer).step)

    def _excluded_save_params(self) -> list[str]:
        # set again by _setup_model on every load; the pickled optimiser step would tie a skill's
        # model.zip to this Python's bytecode, which plain PPO.load must not depend on
        return [*super()._excluded_save_params(), "last_update", "_lean_ok", "_raw_step"]

    def get_parameters(self) -> dict[str, dict]:
        with eager_optimizers():
            return super().get_parameters()

    def set_parameters(self, *args: Any, **kwargs: Any) -> None:
        with eager_optimizers():
            super().set_parameters(*args, **kwargs)

    def _lean_supported(self) -> bool:
        """Whether the policy is one the lean paths reproduce exactly."""
        p = self.policy
        if type(p) is not ActorCriticPolicy or type(p.features_extractor) is not FlattenExtractor:
            return False
        nets = (p.mlp_extractor.policy_net, p.mlp_extractor.value_net)
        return (
            self.device.type == "cpu"
            and isinstance(self.action_space, spaces.Box)
            and isinstance(self.observation_space, spaces.Box)
            and len(self.observation_space.shape) == 1
            and isinstance(p.action_dist, DiagGaussianDistribution)
            and not self.use_sde
            and not p.squash_output
            and p.share_features_extractor
            and all(type(net) is th.nn.Sequential for net in nets)
            and all(type(m) in (th.nn.Linear, th.nn.Tanh, th.nn.ReLU) for net in nets for m in net)
            and len({q.dtype for q in p.parameters()}) == 1
            and type(self.rollout_buffer) is RolloutBuffer
        )

    # ------------------------------------------------------------------ the policy, inlined

    def _forward(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """ActorCriticPolicy.forward (stochastic, no gradient): actions, values, log-probabilities.

        Without autograd only the values matter: the broadcast standard deviation of
        DiagGaussianDistribution (ones * exp(log_std)) holds exactly exp(log_std), so it is
        broadcast implicitly; the sample consumes the RNG like Normal.rsample."""
        p = self.policy
        features = obs.float().flatten(1)
        latent_pi = _sequential(p.mlp_extractor.policy_net, features)
        latent_vf = _sequential(p.mlp_extractor.value_net, features)
        values = _linear(p.value_net, latent_vf)
        mean = _linear(p.action_net, latent_pi)
        std = p.log_std.exp()
        eps = th.empty(mean.shape, dtype=mean.dtype, device=mean.device).normal_()
        actions = mean + eps * std
        log_prob = (-((actions - mean) ** 2) / (2 * std**2) - std.log() - _LOG_SQRT_2PI).sum(dim=1)
        return actions.reshape((-1, *self.action_space.shape)), values, log_prob

    def _evaluate(
        self, obs: th.Tensor, actions: th.Tensor, with_entropy: bool = True
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor | None]:
        """ActorCriticPolicy.evaluate_actions: values, log-probabilities, entropies (None
        without `with_entropy`)."""
        p = self.policy
        features = obs.float().flatten(1)
        latent_pi = _sequential(p.mlp_extractor.policy_net, features)
        latent_vf = _sequential(p.mlp_extractor.value_net, features)
        mean = _linear(p.action_net, latent_pi)
        loc, scale = th.broadcast_tensors(mean, th.ones_like(mean) * p.log_std.exp())
        # the operations of Normal.log_prob and Normal.entropy, in their order (autograd sums
        # gradients in the order the graph was built, so the order keeps the update bit-identical)
        var = scale**2
        log_scale = scale.log()
        log_prob = (-((actions - loc) ** 2) / (2 * var) - log_scale - _LOG_SQRT_2PI).sum(dim=1)
        values = _linear(p.value_net, latent_vf)
        entropy = (_HALF_LOG_2PI_E + th.log(scale)).sum(dim=1) if with_entropy else None
        return values, log_prob, entropy

    # ------------------------------------------------------------------ rollout

    def collect_rollouts(
        self, env: VecEnv, callback: BaseCallback, rollout_buffer: RolloutBuffer, n_rollout_steps: int
    ) -> bool:
        """OnPolicyAlgorithm.collect_rollouts with the inlined policy forward."""
        if not self._lean_ok:
            return super().collect_rollouts(env, callback, rollout_buffer, n_rollout_steps)
        assert self._last_obs is not None, "No previous observation was provided"
        self.policy.set_training_mode(False)
        n_steps = 0
        rollout_buffer.reset()
        callback.on_rollout_start()
        low, high = self.action_space.low, self.action_space.high
        while n_steps < n_rollout_steps:
            with th.no_grad():
                obs_tensor = obs_as_tensor(self._last_obs, self.device)  # type: ignore[arg-type]
                actions, values, log_probs = self._forward(obs_tensor)
            actions = actions.cpu().numpy()
            clipped_actions = np.clip(actions, low, high)
            new_obs, rewards, dones, infos = env.step(clipped_actions)
            self.num_timesteps += env.num_envs
            # callbacks read the rollout's local variables, under SB3's names
            callback.update_locals(locals())
            if not callback.on_step():
                return False
            self._update_info_buffer(infos, dones)
            n_steps += 1
            if dones.any():  # bootstrap truncated episodes with the value of their last observation
                for idx, done in enumerate(dones):
                    if (
                        done
                        and infos[idx].get("terminal_observation") is not None
                        and infos[idx].get("TimeLimit.truncated", False)
                    ):
                        terminal_obs = self.policy.obs_to_tensor(infos[idx]["terminal_observation"])[0]
                        with th.no_grad():
                            terminal_value = self.policy.predict_values(terminal_obs)[0]  # type: ignore[arg-type]
                        rewards[idx] += self.gamma * terminal_value
            # RolloutBuffer.add without its intermediate copies
            pos = rollout_buffer.pos
            rollout_buffer.observations[pos] = self._last_obs
            rollout_buffer.actions[pos] = actions.reshape((env.num_envs, rollout_buffer.action_dim))
            rollout_buffer.rewards[pos] = rewards
            rollout_buffer.episode_starts[pos] = self._last_episode_starts
            rollout_buffer.values[pos] = values.numpy().flatten()
            rollout_buffer.log_probs[pos] = log_probs.numpy()
            rollout_buffer.pos = pos + 1
            rollout_buffer.full = rollout_buffer.pos == rollout_buffer.buffer_size
            self._last_obs = new_obs  # type: ignore[assignment]
            self._last_episode_starts = dones
        with th.no_grad():
            values = self.policy.predict_values(obs_as_tensor(new_obs, self.device))  # type: ignore[arg-type]
        rollout_buffer.compute_returns_and_advantage(last_values=values, dones=dones)
        callback.update_locals(locals())
        callback.on_rollout_end()
        return True

    # ------------------------------------------------------------------ update

    def train(self) -> None:
        """PPO.train with minibatches indexed from tensors and one logging reduction per update.

        `last_update` then holds the update's diagnostics: policy_loss, value_loss, entropy
        (means over every minibatch), approx_kl (over the last epoch, as SB3 logs it),
        clip_fraction, explained_variance (of the rollout's values), log_std_mean, std,
        learning_rate, clip_range, n_updates, env_steps and update_seconds.
        """
        if not self._lean_ok or self.clip_range_vf is not None or self.target_kl is not None:
            start = time.perf_counter()
            super().train()
            self._record_sb3_update(time.perf_counter() - start)
            return
        start = time.perf_counter()
        policy = self.policy
        policy.set_training_mode(True)
        self._update_learning_rate(policy.optimizer)
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]
        rollout = self._flat_rollout()
        n = rollout["obs"].shape[0]
        batch_size = self.batch_size or n
        params = list(policy.parameters())
        optimizer_step = self._optimizer_step()
        # Without an entropy bonus SB3 adds 0 * entropy to the loss: an exact zero, in value and
        # gradient, so the entropy is left out of the graph (and reported from log_std instead).
        with_entropy = self.ent_coef != 0
        sums: dict[str, list[th.Tensor]] = {"pg": [], "vf": [], "ent": [], "clipped": [], "kl": []}
        for epoch in range(self.n_epochs):
            sums["kl"] = []  # SB3 logs the approximate KL of the last epoch
            indices = np.random.permutation(n)
            for begin in range(0, n, batch_size):
                idx = th.from_numpy(indices[begin : begin + batch_size])
                batch = {k: v[idx] for k, v in rollout.items()}
                loss = self._minibatch_loss(batch, clip_range, with_entropy, sums, epoch == self.n_epochs - 1)
                for p in params:
                    p.grad = None
                loss.backward()
                _clip_grad_norm(params, self.max_grad_norm)
                optimizer_step()
            self._n_updates += 1
        buf = self.rollout_buffer
        stats = {
            "policy_loss": float(th.stack(sums["pg"]).mean()),
            "value_loss": float(th.stack(sums["vf"]).mean()),
            "entropy": -float(th.stack(sums["ent"]).mean()) if sums["ent"] else self._entropy(),
            "approx_kl": float(th.stack(sums["kl"]).mean()),
            "clip_fraction": float(th.stack(sums["clipped"]).mean()),
            "loss": float(loss.detach()),
            "explained_variance": float(explained_variance(buf.values.flatten(), buf.returns.flatten())),
        }
        self._finish_update(stats, clip_range, time.perf_counter() - start)

    def _flat_rollout(self) -> dict[str, th.Tensor]:
        """The rollout buffer as flat tensors: obs, acts, old_log_prob, advantages, returns."""
        buf = self.rollout_buffer
        assert buf.full
        flat = {
            name: th.from_numpy(np.ascontiguousarray(buf.swap_and_flatten(getattr(buf, name))))
            for name in ("observations", "actions", "log_probs", "advantages", "returns")
        }
        return {
            "obs": flat["observations"],
            "acts": flat["actions"].float(),
            "old_log_prob": flat["log_probs"].flatten(),
            "advantages": flat["advantages"].flatten(),
            "returns": flat["returns"].flatten(),
        }

    def _minibatch_loss(
        self,
        batch: dict[str, th.Tensor],
        clip_range: float,
        with_entropy: bool,
        sums: dict[str, list[th.Tensor]],
        last_epoch: bool,
    ) -> th.Tensor:
        """SB3 PPO's loss on one minibatch; its parts are appended to `sums` (no graph kept)."""
        values, log_prob, entropy = self._evaluate(batch["obs"], batch["acts"], with_entropy)
        values = values.flatten()
        advantages = batch["advantages"]
        if self.normalize_advantage and len(advantages) > 1:
            advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
        ratio = th.exp(log_prob - batch["old_log_prob"])
        policy_loss_1 = advantages * ratio
        policy_loss_2 = advantages * th.clamp(ratio, 1 - clip_range, 1 + clip_range)
        policy_loss = -th.min(policy_loss_1, policy_loss_2).mean()
        value_loss = F.mse_loss(batch["returns"], values)
        if entropy is not None:
            entropy_loss = -th.mean(entropy)
            loss = policy_loss + self.ent_coef * entropy_loss + self.vf_coef * value_loss
        else:
            loss = policy_loss + self.vf_coef * value_loss
        with th.no_grad():
            sums["pg"].append(policy_loss.detach())
            sums["vf"].append(value_loss.detach())
            if entropy is not None:
                sums["ent"].append(entropy_loss.detach())
            sums["clipped"].append(th.mean((th.abs(ratio - 1) > clip_range).float()))
            if last_epoch:
                log_ratio = log_prob - batch["old_log_prob"]
                sums["kl"].append(th.mean((th.exp(log_ratio) - 1) - log_ratio))
        return loss

    def _entropy(self) -> float:
        """The policy's entropy, the same in every state (its std does not depend on the state)."""
        with th.no_grad():
            return float((_HALF_LOG_2PI_E + self.policy.log_std).sum())

    def _optimizer_step(self) -> Callable[[], None]:
        """The policy optimiser's step: for a plain Adam, torch's multi-tensor Adam called directly
        (on CPU it runs the same per-tensor kernels as the default single-tensor loop, in one
        call); for another plain optimiser, its undecorated step; else its own step()."""
        optimizer = self.policy.optimizer
        hooked = (
            optimizer._optimizer_step_pre_hooks
            or optimizer._optimizer_step_post_hooks
            or torch_optimizer._global_optimizer_pre_hooks
            or torch_optimizer._global_optimizer_post_hooks
        )
        if hooked or optimizer.defaults.get("differentiable", False):
            return optimizer.step
        if type(optimizer) is th.optim.Adam and all(
            not g["fused"] and not g["capturable"] and g["foreach"] is not False for g in optimizer.param_groups
        ):
            return functools.partial(_adam_step, optimizer)
        raw = self._raw_step
        return functools.partial(_no_grad_call, raw, optimizer)

    def _record_sb3_update(self, seconds: float) -> None:
        """`last_update` from what SB3's own train() logged."""
        logged = self.logger.name_to_value
        stats = {
            "policy_loss": logged.get("train/policy_gradient_loss", math.nan),
            "value_loss": logged.get("train/value_loss", math.nan),
            "entropy": -logged.get("train/entropy_loss", math.nan),
            "approx_kl": logged.get("train/approx_kl", math.nan),
            "clip_fraction": logged.get("train/clip_fraction", math.nan),
            "loss": logged.get("train/loss", math.nan),
            "explained_variance": logged.get("train/explained_variance", math.nan),
        }
        self._finish_update(stats, logged.get("train/clip_range", math.nan), seconds)

    def _finish_update(self, stats: dict[str, float], clip_range: float, seconds: float) -> None:
        with th.no_grad():
            log_std = self.policy.log_std if hasattr(self.policy, "log_std") else None
            if log_std is not None:
                stats["log_std_mean"] = float(log_std.mean())
                stats["std"] = float(th.exp(log_std).mean())
        stats.update(
            learning_rate=float(self.lr_schedule(self._current_progress_remaining)),
            clip_range=float(clip_range),
            n_updates=int(self._n_updates),
            env_steps=int(self.num_timesteps),
            update_seconds=seconds,
        )
        self.last_update = stats
        # SB3's usual logger keys, once per update
        for key in ("policy_gradient_loss", "value_loss", "approx_kl", "clip_fraction", "loss", "explained_variance"):
            self.logger.record(f"train/{key}", stats["policy_loss" if key == "policy_gradient_loss" else key])
        self.logger.record("train/entropy_loss", -stats["entropy"])
        if "std" in stats:
            self.logger.record("train/std", stats["std"])
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/clip_range", clip_range)
