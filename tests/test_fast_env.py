"""The exact fast paths of skill_builder.env.fast_env give the same bits as the stock code."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from scipy.spatial.transform import Rotation
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from skill_builder.config import PPOConfig
from skill_builder.env import fast_env, fast_step
from skill_builder.env.meta_world import MetaWorldTask, env_factories
from skill_builder.rl.ppo import LeanPPO
from skill_builder.rl.training import ppo_kwargs

# observations through Rotation.from_matrix (one object in reach, two in stick-pull) and without
# (drawer-close); the slow test takes every other Meta-World task
TASKS = ("reach-v3", "stick-pull-v3", "drawer-close-v3")


def _every_task() -> list[str]:
    from metaworld.env_dict import ALL_V3_ENVIRONMENTS

    return sorted(set(ALL_V3_ENVIRONMENTS) - set(TASKS))


@pytest.fixture(autouse=True)
def _fast_paths_back_on():
    yield
    fast_env.enable()


def test_quaternions_match_scipy_bit_for_bit() -> None:
    rng = np.random.default_rng(0)
    rotations = Rotation.random(1000, random_state=1).as_matrix()
    near = rotations + rng.normal(0.0, 1e-14, rotations.shape)  # like MuJoCo's xmat: orthogonal to ~1e-15
    off = rotations + rng.normal(0.0, 1e-6, rotations.shape)  # scipy orthogonalises these (SVD): the full path
    for matrix in (*rotations, *near, *off, np.eye(3), np.diag([1.0, -1.0, -1.0])):
        np.testing.assert_array_equal(fast_env.quat_from_matrix(matrix), Rotation.from_matrix(matrix).as_quat())
    assert fast_env._clearly_a_rotation(rotations[0]) and not fast_env._clearly_a_rotation(off[0])
    with pytest.raises(ValueError, match="determinant"):  # scipy's own error for a reflection
        fast_env.quat_from_matrix(np.diag([1.0, 1.0, -1.0]))


def test_fast_rotation_stands_in_for_scipy() -> None:
    matrix = Rotation.from_euler("xyz", [0.3, -0.2, 1.1]).as_matrix()
    stand_in = fast_env.FastRotation.from_matrix(matrix)
    np.testing.assert_array_equal(stand_in.as_quat(), Rotation.from_matrix(matrix).as_quat())
    np.testing.assert_array_equal(stand_in.as_euler("xyz"), Rotation.from_matrix(matrix).as_euler("xyz"))
    np.testing.assert_array_equal(
        stand_in.as_quat(scalar_first=True), Rotation.from_matrix(matrix).as_quat(scalar_first=True)
    )


def _step_both(task: str, steps: int, seed: int = 5) -> int:
    """Step a stock and a fast env of `task` in lockstep with the same actions; return the
    number of steps compared (resets included)."""
    fast_env.disable()
    stock = MetaWorldTask(task, seed)
    fast_env.enable()
    fast = MetaWorldTask(task, seed)
    actions = np.random.default_rng(seed).uniform(-1, 1, (steps, 4)).astype(np.float32)
    fast_env.disable()
    obs_stock, _ = stock.reset(seed=seed)
    fast_env.enable()
    obs_fast, _ = fast.reset(seed=seed)
    compared = 0
    for action in actions:
        np.testing.assert_array_equal(obs_stock, obs_fast)
        fast_env.disable()
        obs_stock, r_stock, _, trunc_stock, info_stock = stock.step(action)
        fast_env.enable()
        obs_fast, r_fast, _, trunc_fast, info_fast = fast.step(action)
        assert (r_stock, trunc_stock) == (r_fast, trunc_fast)
        assert info_stock.keys() == info_fast.keys()
        assert all(np.array_equal(info_stock[k], info_fast[k]) for k in info_stock)
        compared += 1
        if trunc_stock:
            fast_env.disable()
            obs_stock, _ = stock.reset()
            fast_env.enable()
            obs_fast, _ = fast.reset()
    return compared


@pytest.mark.parametrize("task", TASKS)
def test_observations_rewards_and_infos_are_bit_identical(task: str) -> None:
    """Through a whole episode and into the next (a new goal, a reset)."""
    assert _step_both(task, 520) == 520


@pytest.mark.slow
@pytest.mark.parametrize("task", _every_task())
def test_every_task_is_bit_identical_on_the_fast_paths(task: str) -> None:
    assert _step_both(task, 520) == 520


def test_the_fast_paths_are_switched_on_for_every_env_built() -> None:
    from gymnasium.envs.mujoco.mujoco_env import MujocoEnv
    from metaworld.envs import sawyer_reach_v3
    from metaworld.sawyer_xyz_env import SawyerXYZEnv

    fast_env.disable()
    MetaWorldTask("reach-v3", 0)
    assert sawyer_reach_v3.Rotation is Rotation and not fast_env.enabled()
    assert SawyerXYZEnv._initialize_simulation is MujocoEnv._initialize_simulation
    fast_env.enable()
    one, other = MetaWorldTask("reach-v3", 0), MetaWorldTask("reach-v3", 0)
    assert SawyerXYZEnv._initialize_simulation is fast_env._initialize_simulation
    one._env.model.body_pos[1, 0] += 1.0  # Meta-World moves bodies of its own model: never of another env's
    assert other._env.model.body_pos[1, 0] != one._env.model.body_pos[1, 0]
    assert fast_env.scipy_conversion_usable()  # this scipy's layout: CI fails if a new one changes it
    assert sawyer_reach_v3.Rotation is fast_env.FastRotation
    assert SawyerXYZEnv._get_curr_obs_combined_no_goal is fast_step.combined_obs_no_goal


def test_shallow_info_vec_env_steps_like_dummy_vec_env() -> None:
    """Same observations, rewards, dones and infos (terminal observations included), and every
    step's info dicts are new objects, so nothing returned earlier changes later."""
    factories = env_factories("drawer-close-v3", 2, 2)
    stock, fast = DummyVecEnv(factories), fast_env.ShallowInfoDummyVecEnv(factories)
    np.testing.assert_array_equal(stock.reset(), fast.reset())
    actions = np.random.default_rng(0).uniform(-1, 1, (520, 2, 4)).astype(np.float32)
    earlier: list[tuple[dict, dict]] = []
    for action in actions:
        (o1, r1, d1, i1), (o2, r2, d2, i2) = stock.step(action), fast.step(action)
        for a, b in zip((o1, r1, d1), (o2, r2, d2), strict=True):
            np.testing.assert_array_equal(a, b)
        for a, b in zip(i1, i2, strict=True):
            assert _same_info(a, b)
        earlier.append((i2[0], dict(i2[0])))
    assert all(kept == snapshot for kept, snapshot in earlier)
    assert any("terminal_observation" in info for info, _ in earlier)


def _same_info(a: dict, b: dict) -> bool:
    """Equal info dicts, except for the wall-clock time Monitor puts in an episode's summary."""
    if a.keys() != b.keys():
        return False
    for key in a:
        if key == "episode":
            if {k: v for k, v in a[key].items() if k != "t"} != {k: v for k, v in b[key].items() if k != "t"}:
                return False
        elif not np.array_equal(a[key], b[key]):
            return False
    return True


def test_training_on_the_fast_paths_learns_the_same_weights() -> None:
    """A short LeanPPO run (two updates) on the stock code and on the trainer's fast layout (the
    batched vec env, LeanVecNormalize): identical weights and statistics."""
    from skill_builder.env.batched import BatchedMetaWorldVecEnv
    from skill_builder.env.normalize import LeanVecNormalize

    ppo = PPOConfig(n_envs=2, n_steps=250, batch_size=250, policy_net=[32, 32], value_net=[32, 32])

    def learn() -> LeanPPO:
        fast = fast_env.enabled()
        vec_env, normalize = (BatchedMetaWorldVecEnv, LeanVecNormalize) if fast else (DummyVecEnv, VecNormalize)
        factories = env_factories("pick-place-v3", 1, 2)
        venv = normalize(vec_env(factories, task_type=MetaWorldTask) if fast else vec_env(factories))
        assert not fast or venv.venv.batched()
        return LeanPPO("MlpPolicy", venv, **ppo_kwargs(ppo, 1)).learn(1000)

    fast_env.disable()
    stock = learn()
    fast_env.enable()
    fast = learn()
    sa, sb = stock.policy.state_dict(), fast.policy.state_dict()
    assert [k for k in sa if not th.equal(sa[k], sb[k])] == []
    for stats in ("obs_rms", "ret_rms"):
        one, other = getattr(stock.get_env(), stats), getattr(fast.get_env(), stats)
        np.testing.assert_array_equal(one.mean, other.mean)
        np.testing.assert_array_equal(one.var, other.var)
    np.testing.assert_array_equal(stock.rollout_buffer.observations, fast.rollout_buffer.observations)


@pytest.mark.parametrize("task", ["pick-place-v3", "push-v3"])
def test_grasp_check_matches_while_a_scripted_policy_grasps(task: str) -> None:
    """Meta-World's scripted policy picks the object up: the contact check agrees with the stock
    one at every step, both while touching and not."""
    from metaworld.policies import ENV_POLICY_MAP
    from metaworld.sawyer_xyz_env import SawyerXYZEnv

    fast_env.enable()
    stock_check = fast_env._state["originals"]["touching"]
    env = MetaWorldTask(task, 0)
    policy = ENV_POLICY_MAP[task]()
    obs, _ = env.reset(seed=0)
    seen = set()
    for _ in range(200):
        obs, *_ = env.step(policy.get_action(obs))
        inner = env._env
        object_id = inner._get_id_main_object()
        fast = SawyerXYZEnv.touching_object(inner, object_id)
        assert fast == stock_check(inner, object_id)
        seen.add(fast)
    assert seen == {True, False}


def test_tolerance_and_norm_fast_paths_match_the_originals() -> None:
    """Random and edge inputs, both sigmoids the rewards use, floats and numpy floats: the same value
    and type as Meta-World's tolerance; numpy's norm on 1-D float64 arrays (and the fallbacks)."""
    from metaworld.utils import reward_utils

    fast_env.enable()
    original = fast_env._state["originals"]["tolerance"]
    fast = fast_step.make_tolerance(original)
    rng = np.random.default_rng(0)
    xs = [*rng.uniform(-1, 2, 2000), 0.0, 0.05, 1.0, float("nan"), float("inf")]
    for x in xs:
        for cast in (float, np.float64):
            for bounds, margin in (((0, 0.05), 0.3), ((0.0, 0.0), np.float64(0.7)), ((-0.1, 0.2), 0), ((0, 1), 1)):
                for sigmoid in ("long_tail", "gaussian"):
                    a = original(cast(x), bounds=bounds, margin=margin, sigmoid=sigmoid)
                    b = fast(cast(x), bounds=bounds, margin=margin, sigmoid=sigmoid)
                    assert type(a) is type(b) and (a == b or (a != a and b != b)), (x, bounds, margin, sigmoid)
    assert reward_utils.tolerance is not original  # installed
    norm = fast_step.make_norm(np.linalg.norm)
    for v in (*rng.normal(size=(500, 3)), np.zeros(3), rng.normal(size=7)):
        assert norm(v) == np.linalg.norm(v) and type(norm(v)) is type(np.linalg.norm(v))
    matrix = rng.normal(size=(3, 3))
    assert norm(matrix[:, 0]) == np.linalg.norm(matrix[:, 0])  # a strided column: numpy's own path
    np.testing.assert_array_equal(norm(matrix, axis=1), np.linalg.norm(matrix, axis=1))
