"""Real PPO on real Meta-World: runs write records and skills; the stop callback is exact."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
from stable_baselines3 import PPO

from skill_builder.config import PPOConfig
from skill_builder.rl.callbacks import RecordLearningCurve, StopTrainingOnSuccessRate
from skill_builder.rl.training import build_model
from skill_builder.store.layout import run_dir
from skill_builder.store.records import read_curve, read_record

from .conftest import TINY, cli_in_process, copy_store


def test_tiny_train_run_writes_record_curve_and_loadable_skill(tiny_scratch_store) -> None:
    # the session's store holds what `mode=train` with the TINY settings wrote
    store = tiny_scratch_store
    directory = run_dir(store, "scratch", "reach-v3", 0)
    record = read_record(directory)
    assert record.task == "reach-v3" and record.base == "scratch" and record.seed == 0
    assert record.outcome in ("success", "budget")
    assert record.env_steps >= 5000 and record.steps_per_second > 0
    assert record.config["ppo"]["n_envs"] == 2  # the resolved config travels with the record
    curve = read_curve(directory)
    assert list(curve.columns)[:4] == ["env_steps", "episodes", "success_rate", "mean_return"]
    assert curve["env_steps"].is_monotonic_increasing and curve["episodes"].iloc[-1] == 10
    skill_dir = store / "skills" / record.skill
    model = PPO.load(skill_dir / "model.zip", device="cpu")  # plain SB3 loads it
    assert model.observation_space.shape == (39,)
    meta = json.loads((skill_dir / "meta.json").read_text())
    assert meta["task"] == "reach-v3" and meta["env_steps"] == record.env_steps
    assert np.load(skill_dir / "obs_rms.npz")["mean"].shape == (39,)


def test_rerun_skips_a_finished_record(tiny_scratch_store, tmp_path) -> None:
    store = copy_store(tiny_scratch_store, tmp_path / "store")  # made by the same command
    args = ("mode=train", "task=reach-v3", *TINY, f"store={store}")
    first = (run_dir(store, "scratch", "reach-v3", 0) / "record.json").read_text()
    again = cli_in_process(*args)
    assert again.returncode == 0 and "skipping" in again.stdout + again.stderr
    assert (run_dir(store, "scratch", "reach-v3", 0) / "record.json").read_text() == first


class _Infos:
    """Feeds hand-made episode ends to the real callbacks of a real (tiny) PPO model."""

    def __init__(self) -> None:
        from stable_baselines3.common.vec_env import DummyVecEnv

        from skill_builder.env.meta_world import env_factories

        self.model = build_model(
            PPOConfig(n_envs=1, policy_net=[8], value_net=[8]),
            DummyVecEnv(env_factories("reach-v3", 0, 1)),
            0,
        )

    def run(self, successes: list[bool], threshold: float, window: int) -> tuple[int | None, int]:
        curve = RecordLearningCurve(window, [threshold])
        stop = StopTrainingOnSuccessRate(curve, threshold)
        for cb in (curve, stop):
            cb.init_callback(self.model)
        for i, s in enumerate(successes, start=1):
            self.model.num_timesteps = 500 * i
            infos = [{"episode": {"r": 1.0, "l": 500, "t": 0.0}, "is_success": s}]
            for cb in (curve, stop):
                cb.update_locals({"infos": infos})
            curve.on_step()
            if not stop.on_step():
                return stop.reached_at, i
        return None, len(successes)


def test_stop_callback_stops_exactly_when_threshold_reached() -> None:
    feed = _Infos()
    # window 4, threshold 0.75: first full window with >= 3 successes is after episode 6
    pattern = [True, False, False, True, True, True, True, True]
    reached, episodes = feed.run(pattern, threshold=0.75, window=4)
    assert (reached, episodes) == (3000, 6)


def test_stop_callback_never_stops_below_threshold_or_before_window_full() -> None:
    feed = _Infos()
    assert feed.run([True, True, True], threshold=0.5, window=4) == (None, 3)
    assert feed.run([True, False] * 10, threshold=0.9, window=4) == (None, 20)


def test_reach_learns_to_90_percent_with_default_preset(store) -> None:
    # seed 3 reaches it in 46k env steps, seed 0 in 70k (results/study_v2): the same check, sooner
    result = cli_in_process("mode=train", "task=reach-v3", "logger=disabled", "budget=demo", "seed=3", f"store={store}")
    assert result.returncode == 0, result.stderr
    directory = run_dir(store, "scratch", "reach-v3", 3)
    record = read_record(directory)
    assert record.outcome == "success", record
    assert record.cost == record.env_steps <= 200_000
    curve = pd.read_csv(directory / "curve.csv")
    full = curve[curve["window_full"]]
    # stopped at the first full window at >= 90%, not before
    assert full["success_rate"].iloc[-1] >= 0.9
    assert (full["success_rate"].iloc[:-1] < 0.9).all()
    assert "steps to 0.9 success: " + str(record.cost) in result.stdout


def test_different_seeds_different_curves(tiny_scratch_store, tmp_path) -> None:
    store = copy_store(tiny_scratch_store, tmp_path / "store")  # holds seed 0
    assert cli_in_process("mode=train", "task=reach-v3", *TINY, "seed=1", f"store={store}").returncode == 0
    a = read_curve(run_dir(store, "scratch", "reach-v3", 0))
    b = read_curve(run_dir(store, "scratch", "reach-v3", 1))
    assert not np.allclose(a["mean_return"], b["mean_return"])


def test_speed_changes_leave_what_is_learned_identical() -> None:
    """build_model's speed-ups (LeanPPO, no distribution argument checks) are exact: same seed,
    same weights and Adam state as plain SB3 PPO with identical hyperparameters."""
    import torch as th
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from skill_builder.env.meta_world import env_factories
    from skill_builder.rl.ppo import LeanPPO
    from skill_builder.rl.training import ppo_kwargs

    ppo = PPOConfig(n_envs=2, n_steps=250, batch_size=250, policy_net=[32, 32], value_net=[32, 32])

    def venv():
        return VecNormalize(DummyVecEnv(env_factories("reach-v3", 0, ppo.n_envs)))

    th.distributions.Distribution.set_default_validate_args(True)
    plain = PPO("MlpPolicy", venv(), **ppo_kwargs(ppo, seed=3)).learn(1500)
    ours = build_model(ppo, venv(), seed=3).learn(1500)
    assert isinstance(ours, LeanPPO) and ours._lean_ok  # the lean paths ran, not SB3's fallback
    a, b = plain.policy.state_dict(), ours.policy.state_dict()
    assert all(th.equal(a[k], b[k]) for k in a)
    sa, sb = plain.policy.optimizer.state_dict()["state"], ours.policy.optimizer.state_dict()["state"]
    assert all(th.equal(sa[i][k], sb[i][k]) for i in sa for k in ("exp_avg", "exp_avg_sq", "step"))
