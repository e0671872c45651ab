"""The normaliser variants at the clone, on a real skill and real Meta-World observations."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch as th

from skill_builder.config import BudgetConfig, PPOConfig, TransferConfig
from skill_builder.env.meta_world import MetaWorldTask
from skill_builder.rl.cloning import FrozenRunningMeanStd, near_constant
from skill_builder.rl.skill_models import load_skill
from skill_builder.rl.training import RunSpec, build_model, clone_for_transfer
from skill_builder.store.skills import SkillLibrary

PPO = PPOConfig(n_envs=2, n_steps=500, batch_size=250, n_epochs=1, policy_net=[32, 32], value_net=[32, 32])


def _venv(task: str, seed: int):
    from stable_baselines3.common.vec_env import VecNormalize

    from skill_builder.env.meta_world import make_vec_env

    return VecNormalize(make_vec_env(task, seed, PPO.n_envs), gamma=PPO.gamma)


@pytest.fixture(scope="module")
def base_skill(tmp_path_factory):
    """A reach-v3 skill after a few PPO iterations, with its own observation statistics."""
    venv = _venv("reach-v3", 0)
    model = build_model(PPO, venv, 0)
    model.learn(4000)
    library = SkillLibrary(tmp_path_factory.mktemp("lib"))
    skill = library.save(model, venv.obs_rms, {"task": "reach-v3", "base": "scratch", "seed": 0})
    venv.close()
    return library, skill


def _raw_obs(task: str, n: int = 300) -> np.ndarray:
    env = MetaWorldTask(task, seed=7)
    obs = [env.reset()[0]]
    for _ in range(n - 1):
        obs.append(env.step(env.action_space.sample())[0])
    return np.array(obs, dtype=np.float64)


def _actions(policy, venv, raw: np.ndarray) -> np.ndarray:
    with th.no_grad():
        x = th.as_tensor(venv.normalize_obs(raw), dtype=th.float32)
        return policy.get_distribution(x).mode().numpy()


def _clone(library, skill, variant: str, update: str = "continue"):
    """A drawer-close-v3 model after a transfer's start, as train_run begins one."""
    transfer = TransferConfig(obs_norm=variant, obs_norm_update=update, warmup_steps=1000, warmup_max_epochs=5)
    spec = RunSpec(
        "drawer-close-v3",
        1,
        PPO,
        BudgetConfig(name="test"),
        Path("/unused"),
        library,
        "reach-v3",
        skill,
        library,
        transfer,
    )
    model, venv, info, _ = clone_for_transfer(spec)
    mask = near_constant(SimpleNamespace(**load_skill(library, skill)[1]), 1e-6)
    return model, venv, mask, _raw_obs("drawer-close-v3"), info["inputs"]


def test_loading_a_skill_leaves_the_random_streams_of_the_run_alone(base_skill) -> None:
    """SB3's load reseeds torch, numpy and python with the saved model's seed: two transfers of
    one base skill on seeds 1 and 2 would then share their action noise and minibatch order."""
    library, skill = base_skill
    draws = []
    for seed in (1, 2):
        model = build_model(PPO, _venv("drawer-close-v3", seed), seed)
        expected = th.get_rng_state().clone(), np.random.get_state()[1].copy()
        load_skill(library, skill)
        assert th.equal(th.get_rng_state(), expected[0]) and (np.random.get_state()[1] == expected[1]).all()
        draws.append((th.randn(1).item(), np.random.rand()))
        model.get_env().close()
    assert draws[0] != draws[1]


def test_evaluating_a_skill_draws_its_actions_from_its_own_seed(base_skill, monkeypatch) -> None:
    """The summary's success_at_end (forgetting) is a function of the skill and the evaluation
    seed, not of what the process drew before; and the caller's streams are left alone."""
    from skill_builder.rl import evaluation
    from skill_builder.rl.ppo import LeanPPO

    library, skill = base_skill
    seen, predict = [], LeanPPO.predict

    def record(self, obs, **kw):
        action, state = predict(self, obs, **kw)
        seen.append(action.copy())
        return action, state

    monkeypatch.setattr(LeanPPO, "predict", record)
    runs = []
    for caller in (1, 2):
        th.manual_seed(caller)
        before = th.get_rng_state().clone()
        evaluation.success_rate(library, skill, episodes=1, seed=0)
        assert th.equal(th.get_rng_state(), before)
        runs.append(np.array(seen))
        seen.clear()
    np.testing.assert_array_equal(runs[0], runs[1])


def test_preserve_acts_like_the_base_on_base_observations(base_skill) -> None:
    library, skill = base_skill
    base_model, stats = load_skill(library, skill)
    base_venv = _venv("reach-v3", 0)
    base_venv.obs_rms.mean, base_venv.obs_rms.var = stats["mean"], stats["var"]
    model, venv, mask, _, _ = _clone(library, skill, "preserve")
    assert mask.sum() > 0  # the base has near-constant features, so the variants differ from copy
    raw = _raw_obs("reach-v3")
    np.testing.assert_allclose(
        _actions(model.policy, venv, raw), _actions(base_model.policy, base_venv, raw), atol=1e-4
    )


def test_retarget_computes_the_same_function_as_preserve_up_to_the_clip(base_skill) -> None:
    library, skill = base_skill
    kept, kept_venv, mask, raw, _ = _clone(library, skill, "preserve")
    moved, moved_venv, *_ = _clone(library, skill, "retarget")
    assert not np.allclose(moved_venv.obs_rms.mean[~mask], kept_venv.obs_rms.mean[~mask])
    # the re-parametrisation is exact without the clip (with it, only where no weighted input clips)
    kept_venv.clip_obs = moved_venv.clip_obs = 1e12
    np.testing.assert_allclose(
        _actions(moved.policy, moved_venv, raw), _actions(kept.policy, kept_venv, raw), atol=1e-4
    )


def test_preserve_keeps_near_constant_features_off_the_clip(base_skill) -> None:
    library, skill = base_skill
    _, venv, mask, raw, inputs = _clone(library, skill, "preserve")
    normalised = venv.normalize_obs(raw)
    clipped = (np.abs(normalised) >= venv.clip_obs).mean(axis=0)
    assert clipped[mask].max() == 0.0
    assert inputs["clip_fraction"] <= inputs["clip_fraction_copied"]
    # the copy variant leaves the base's statistics, clipped inputs included
    _, venv_copy, _, _, copied = _clone(library, skill, "copy")
    assert np.allclose(venv_copy.obs_rms.mean, load_skill(library, skill)[1]["mean"])
    assert copied["clip_fraction"] == copied["clip_fraction_copied"]


def test_update_rules_move_the_statistics_as_documented(base_skill) -> None:
    library, skill = base_skill
    count = float(load_skill(library, skill)[1]["count"])
    _, frozen, *_ = _clone(library, skill, "preserve", "freeze")
    mean = frozen.obs_rms.mean.copy()
    frozen.reset()
    frozen.step(np.zeros((PPO.n_envs, 4), dtype=np.float32))
    assert isinstance(frozen.obs_rms, FrozenRunningMeanStd) and np.array_equal(frozen.obs_rms.mean, mean)
    _, restarted, *_ = _clone(library, skill, "preserve", "restart")
    assert restarted.obs_rms.count == 4000
    _, continued, *_ = _clone(library, skill, "preserve", "continue")
    assert continued.obs_rms.count == pytest.approx(count)
    continued.reset()
    continued.step(np.zeros((PPO.n_envs, 4), dtype=np.float32))
    assert continued.obs_rms.count > count
