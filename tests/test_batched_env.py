"""BatchedMetaWorldVecEnv gives, env by env and step by step, the bits of Meta-World's own envs in SB3's
DummyVecEnv on the stock code: observations, rewards, dones, infos, terminal observations and resets."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from skill_builder.env import fast_env
from skill_builder.env.batched import BatchedMetaWorldVecEnv
from skill_builder.env.meta_world import MetaWorldTask, env_factories, make_vec_env
from skill_builder.env.tasks import MT10

GRASPING = ("pick-place-v3", "peg-insert-side-v3", "door-open-v3")  # the expert grasps or pulls: contact-heavy


def _other_v3_tasks() -> list[str]:
    from metaworld.env_dict import ALL_V3_ENVIRONMENTS

    return sorted(set(ALL_V3_ENVIRONMENTS) - set(MT10))


@pytest.fixture(autouse=True)
def _fast_paths_back_on():
    yield
    fast_env.enable()


def _expert(task: str):
    from metaworld.policies import ENV_POLICY_MAP

    return ENV_POLICY_MAP[task]()


def _same_infos(stock: list[dict], batched: list[dict]) -> None:
    """Equal info dicts, except for the wall-clock time Monitor puts in an episode's summary."""
    for a, b in zip(stock, batched, strict=True):
        assert a.keys() == b.keys()
        for key in a:
            if key == "episode":
                assert {k: v for k, v in a[key].items() if k != "t"} == {k: v for k, v in b[key].items() if k != "t"}
            else:
                np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def compare(task: str, steps: int, n_envs: int = 2, seed: int = 3, expert: bool = False) -> int:
    """Step the stock DummyVecEnv and the batched env of `task` in lockstep with the same actions
    (uniform random, or Meta-World's scripted expert on the shared observation); returns the episodes
    both finished."""
    factories = env_factories(task, seed, n_envs)
    fast_env.disable()
    stock = DummyVecEnv(factories)
    obs_stock = stock.reset()
    fast_env.enable()
    batched = BatchedMetaWorldVecEnv(factories, task_type=MetaWorldTask)
    obs_batched = batched.reset()
    assert batched.batched()
    policy = _expert(task) if expert else None
    rng = np.random.default_rng(seed)
    episodes = 0
    for _ in range(steps):
        np.testing.assert_array_equal(obs_stock, obs_batched)
        if policy is None:
            actions = rng.uniform(-1.0, 1.0, (n_envs, 4)).astype(np.float32)
        else:
            actions = np.clip([policy.get_action(o) for o in obs_stock], -1.0, 1.0).astype(np.float32)
        fast_env.disable()
        obs_stock, rew_stock, done_stock, info_stock = stock.step(actions)
        fast_env.enable()
        obs_batched, rew_batched, done_batched, info_batched = batched.step(actions)
        np.testing.assert_array_equal(rew_stock, rew_batched)
        np.testing.assert_array_equal(done_stock, done_batched)
        _same_infos(info_stock, info_batched)
        episodes += int(done_stock.sum())
    np.testing.assert_array_equal(obs_stock, obs_batched)
    assert stock.get_attr("episode_successes") == batched.get_attr("episode_successes")
    assert stock.env_method("get_episode_rewards") == batched.env_method("get_episode_rewards")
    return episodes


@pytest.mark.parametrize("task", MT10)
def test_every_mt10_task_steps_bit_for_bit(task: str) -> None:
    """A whole episode and into the next (a reset, a new goal), random actions (one env: the experts'
    test below batches two)."""
    assert compare(task, 505, n_envs=1) == 1


@pytest.mark.parametrize("task", GRASPING)
def test_the_scripted_expert_steps_bit_for_bit(task: str) -> None:
    """The expert reaches, grasps and succeeds: the reward's contact and success branches."""
    assert compare(task, 505, expert=True) == 2


@pytest.mark.slow
@pytest.mark.parametrize("task", sorted(MT10))
def test_every_mt10_task_with_its_expert_over_episodes(task: str) -> None:
    assert compare(task, 1010, n_envs=3, expert=True) == 6


@pytest.mark.slow
@pytest.mark.parametrize("task", _other_v3_tasks())
def test_every_other_v3_task_steps_bit_for_bit(task: str) -> None:
    assert compare(task, 505) == 2
    assert compare(task, 505, expert=True) == 2


def test_lean_vec_normalize_normalises_like_vec_normalize() -> None:
    """Observations, rewards, terminal observations and both running statistics over a whole episode."""
    from stable_baselines3.common.vec_env import VecNormalize

    from skill_builder.env.normalize import LeanVecNormalize

    stock, lean = (
        cls(DummyVecEnv(env_factories("reach-v3", 4, 2)), epsilon=1e-2) for cls in (VecNormalize, LeanVecNormalize)
    )
    np.testing.assert_array_equal(stock.reset(), lean.reset())
    actions = np.random.default_rng(1).uniform(-1, 1, (502, 2, 4)).astype(np.float32)
    for action in actions:
        (o1, r1, d1, i1), (o2, r2, d2, i2) = stock.step(action), lean.step(action)
        for a, b in ((o1, o2), (r1, r2), (d1, d2)):
            assert a.dtype == b.dtype
            np.testing.assert_array_equal(a, b)
        _same_infos(i1, i2)
    for stats in ("obs_rms", "ret_rms"):
        np.testing.assert_array_equal(getattr(stock, stats).var, getattr(lean, stats).var)
        np.testing.assert_array_equal(getattr(stock, stats).mean, getattr(lean, stats).mean)
    assert stock.ret_rms.count == lean.ret_rms.count


def test_the_trainer_gets_the_batched_env_only_on_the_fast_paths() -> None:
    assert type(make_vec_env("reach-v3", 0, 2)) is BatchedMetaWorldVecEnv
    fast_env.disable()
    assert type(make_vec_env("reach-v3", 0, 2)) is DummyVecEnv


def test_a_stack_it_does_not_know_is_stepped_env_by_env() -> None:
    """Without Monitor's exact layout (here: no Monitor) the inherited step runs, and still steps."""
    venv = BatchedMetaWorldVecEnv([lambda: MetaWorldTask("reach-v3", 0)], task_type=MetaWorldTask)
    assert not venv.batched()
    venv.reset()
    obs, *_ = venv.step(np.zeros((1, 4), dtype=np.float32))
    assert obs.shape == (1, 39)


def test_cached_goal_variations_are_mt1s(tmp_path, monkeypatch) -> None:
    """The file holds MT1's Task objects, data bytes and all; a file that is not such a list is ignored."""
    import metaworld

    from skill_builder.env import goal_cache

    monkeypatch.setenv("SKILL_BUILDER_CACHE", str(tmp_path))
    mt1 = [t for t in metaworld.MT1("drawer-close-v3", seed=0).train_tasks if t.env_name == "drawer-close-v3"]
    assert goal_cache.load("drawer-close-v3", 0) is None
    goal_cache.save("drawer-close-v3", 0, mt1)
    assert goal_cache.load("drawer-close-v3", 0) == mt1
    assert goal_cache.load("drawer-close-v3", 1) is None
    goal_cache.path_for("drawer-close-v3", 0).write_bytes(b"not a pickle")
    assert goal_cache.load("drawer-close-v3", 0) is None
