"""The value warm-up on real Meta-World: the batch, its episode split, the targets, and a
fit that stops on held-out episodes and leaves the policy bit-identical."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from skill_builder.config import PPOConfig
from skill_builder.env.meta_world import EPISODE_LENGTH, env_factories
from skill_builder.errors import UserError
from skill_builder.rl.training import build_model
from skill_builder.rl.warmup import (
    collect,
    critic_parameters,
    fit_value_function,
    mc_returns,
    prepare,
    segment_ids,
    split_episodes,
    warm_up_value_function,
)
from skill_builder.validate import validate

from .test_config import _compose

ACTOR = ("mlp_extractor.policy_net.", "action_net.", "log_std")


def _model(n_envs: int, task: str = "drawer-close-v3"):
    th.manual_seed(0)
    venv = VecNormalize(DummyVecEnv(env_factories(task, 0, n_envs)), gamma=0.99)
    return build_model(PPOConfig(n_envs=n_envs, policy_net=[32, 32], value_net=[32, 32]), venv, 0), venv


@pytest.fixture(scope="module")
def collected():
    """A fresh policy's batch of 2 envs x 1000 steps: 4 whole episodes."""
    model, venv = _model(2)
    return model, venv, collect(model, venv, 2000)


def _actor(model) -> dict[str, th.Tensor]:
    return {k: v.clone() for k, v in model.policy.state_dict().items() if k.startswith(ACTOR)}


def test_collect_returns_whole_episodes_with_their_ends(collected) -> None:
    _, _, batch = collected
    assert batch.obs.shape == (1000, 2, 39) and batch.final_obs.shape == (1000, 2, 39)
    assert batch.env_steps == 2000 and batch.seconds > 0
    ends = np.argwhere(batch.dones)
    assert sorted(map(tuple, ends)) == [(499, 0), (499, 1), (999, 0), (999, 1)]
    ids = batch.episode_ids()
    assert sorted(np.unique(ids)) == [0, 1, 2, 3]
    assert all((ids == e).sum() == EPISODE_LENGTH for e in range(4))
    # the end of an episode carries its success flag and the last obs before the reset
    assert all("is_success" in batch.infos[t][i] for t, i in ends)
    assert not np.allclose(batch.final_obs[499, 0], batch.obs[500, 0])
    np.testing.assert_array_equal(batch.final_obs[498, 0], batch.obs[499, 0])


def test_collect_keeps_an_episode_s_last_observation_raw_under_a_skill_s_frozen_statistics() -> None:
    """A cloned skill's statistics have near-constant features (std ~1e-4), under which VecNormalize
    clips the last observation of an episode it hands back; the warm-up's critic bootstraps from
    the raw one, as recorded beneath VecNormalize, and the policy acts on clipped observations."""
    from stable_baselines3.common.vec_env import VecEnvWrapper

    from skill_builder.rl.cloning import freeze

    class RawEnds(VecEnvWrapper):
        ends: list[np.ndarray] = []

        def reset(self):
            return self.venv.reset()

        def step_wait(self):
            obs, rewards, dones, infos = self.venv.step_wait()
            self.ends += [info["terminal_observation"].copy() for done, info in zip(dones, infos, strict=True) if done]
            return obs, rewards, dones, infos

    venv = VecNormalize(RawEnds(DummyVecEnv(env_factories("drawer-close-v3", 0, 2))), gamma=0.99)
    venv.obs_rms.var[:] = 1e-8  # every feature as a skill's near-constant ones: all clipped
    freeze(venv)
    model = build_model(PPOConfig(n_envs=2, policy_net=[32, 32], value_net=[32, 32]), venv, 0)
    batch = collect(model, venv, 1000)
    ends = batch.final_obs[batch.dones]
    assert len(ends) == 2 and venv.clip_obs == 10.0
    np.testing.assert_allclose(ends, np.array(RawEnds.ends), rtol=1e-5, atol=1e-6)
    assert np.abs(venv.normalize_obs(batch.obs[-1])).max() == 10.0  # what the policy saw: clipped


def test_collect_with_the_lean_forward_draws_what_sb3_draws() -> None:
    batches = []
    for lean in (True, False):
        model, venv = _model(2, "reach-v3")
        model._lean_ok = lean  # False: SB3's own policy forward
        batches.append(collect(model, venv, 200))
    a, b = batches
    np.testing.assert_array_equal(a.obs, b.obs)
    np.testing.assert_array_equal(a.rewards, b.rewards)


def test_targets_are_the_bootstrapped_monte_carlo_returns(collected) -> None:
    model, venv, batch = collected
    data = prepare(venv, batch, 0.99)
    T, n_envs = batch.rewards.shape
    with th.no_grad():
        boot = model.policy.predict_values(
            th.as_tensor(venv.normalize_obs(batch.final_obs.reshape(T * n_envs, -1)), dtype=th.float32)
        )
    expected = mc_returns(venv.normalize_reward(batch.rewards), batch.dones, boot.numpy().reshape(T, n_envs), 0.99)
    np.testing.assert_allclose(data.targets(model.policy).numpy(), expected.reshape(-1), rtol=1e-5, atol=1e-5)


def test_episode_ids_and_split_keep_episodes_whole() -> None:
    dones = np.zeros((6, 2), dtype=bool)
    dones[[1, 3], 0] = True  # env 0: episodes of 2, 2 and 2 steps; env 1: one unfinished episode
    ids = segment_ids(dones)
    assert ids[:, 0].tolist() == [0, 0, 1, 1, 2, 2] and ids[:, 1].tolist() == [3] * 6
    episode = np.repeat(np.arange(8), 500)
    held = split_episodes(episode, 0.25)
    assert len(np.unique(episode[held])) == 2
    assert not np.intersect1d(episode[held], episode[~held]).size  # no episode on both sides
    assert split_episodes(episode, 0.99).sum() == 7 * 500  # never every episode
    # a quarter of 3 episodes rounds down to none; of 4, to one
    assert not split_episodes(np.repeat(np.arange(3), 500), 0.25).any()
    assert split_episodes(np.repeat(np.arange(4), 500), 0.25).sum() == 500
    assert not split_episodes(episode, 0.0).any()


def test_fit_stops_on_heldout_episodes_and_leaves_the_policy_bit_identical(collected) -> None:
    model, venv, batch = collected
    actor = _actor(model)
    critic = [p.detach().clone() for p in critic_parameters(model.policy)]
    stats = fit_value_function(model, venv, batch)
    assert all(th.equal(v, model.policy.state_dict()[k]) for k, v in actor.items())
    assert any(not th.equal(a, b) for a, b in zip(critic, critic_parameters(model.policy), strict=True))
    assert (stats.episodes, stats.heldout_episodes, stats.env_steps) == (4, 1, 2000)
    # the critic kept is the one of the best held-out loss, and it is better than the fresh one
    assert 0 < stats.best_epoch <= stats.epochs < 500
    assert stats.heldout_value_loss_after < 0.5 * stats.heldout_value_loss_before
    assert stats.heldout_explained_variance_after > stats.heldout_explained_variance_before
    assert stats.value_loss_after < 0.5 * stats.value_loss_before
    assert 0 < stats.fit_seconds < stats.seconds and stats.collect_seconds == batch.seconds


def test_minibatch_fit_and_a_single_episode_batch() -> None:
    model, venv = _model(1, "reach-v3")
    actor = _actor(model)
    stats = warm_up_value_function(model, venv, 500, max_epochs=30, patience=5, lr=1e-3, batch_size=100)
    assert all(th.equal(v, model.policy.state_dict()[k]) for k, v in actor.items())
    assert (stats.episodes, stats.heldout_episodes) == (1, 0)
    assert math.isnan(stats.heldout_explained_variance_after)  # nothing held out: the in-sample loss decides
    assert stats.value_loss_after < stats.value_loss_before


@pytest.mark.parametrize(
    ("override", "needle"),
    [
        ("transfer.warmup_holdout=1.0", "transfer.warmup_holdout=1.0 is outside [0, 1)"),
        ("transfer.warmup_holdout=-0.1", "transfer.warmup_holdout=-0.1 is outside [0, 1)"),
        ("transfer.warmup_batch_size=-1", "transfer.warmup_batch_size=-1 must be >= 0"),
        ("transfer.warmup_patience=0", "transfer.warmup_patience=0 must be >= 1"),
        ("transfer.warmup_lr=0", "transfer.warmup_lr=0"),
    ],
)
def test_bad_warmup_settings_are_one_line_errors(override: str, needle: str) -> None:
    with pytest.raises(UserError) as err:
        validate(_compose([override, "store=/tmp/x"]))
    assert needle in str(err.value) and "\n" not in str(err.value)
