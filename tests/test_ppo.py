"""LeanPPO learns exactly what SB3's PPO learns, skips the torch._dynamo import, and logs its
diagnostics once per update to the tracker (read back from an offline wandb run)."""

from __future__ import annotations

import logging
import math
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from skill_builder.config import PPOConfig
from skill_builder.env.meta_world import env_factories
from skill_builder.rl.callbacks import LogPPODiagnostics
from skill_builder.rl.ppo import LeanPPO
from skill_builder.rl.training import ppo_kwargs
from skill_builder.tracking import Tracker

from .conftest import ROOT
from .test_tracking import offline_run, read_wandb_file

PPO_DIAGNOSTICS = (
    "policy_loss",
    "value_loss",
    "entropy",
    "approx_kl",
    "clip_fraction",
    "explained_variance",
    "log_std_mean",
    "learning_rate",
    "env_steps_per_second",
)


def _wait_for_exit_record(path: Path, timeout: float = 60.0) -> None:
    """Wait until wandb's service has written the run's last record: in-process, `finish()` can
    return before the offline file is flushed (a CLI run's exit waits for it)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if any(r.WhichOneof("record_type") == "exit" for r in read_wandb_file(path)):
                return
        except Exception:  # a record half written: read again
            pass
        time.sleep(0.2)


def _venv(task: str, n_envs: int) -> VecNormalize:
    return VecNormalize(DummyVecEnv(env_factories(task, 0, n_envs)))


def _same(a: th.nn.Module, b: th.nn.Module) -> list[str]:
    """Names of the parameters that differ."""
    sa, sb = a.state_dict(), b.state_dict()
    return [k for k in sa if not th.equal(sa[k], sb[k])]


def _adam_moments(model: PPO) -> list[th.Tensor]:
    state = model.policy.optimizer.state_dict()["state"]
    return [state[i][k] for i in sorted(state) for k in ("exp_avg", "exp_avg_sq")]


def _pair(ppo: PPOConfig, task: str, steps: int, seed: int = 3, **extra) -> tuple[PPO, LeanPPO]:
    kwargs = {**ppo_kwargs(ppo, seed), **extra}
    plain = PPO("MlpPolicy", _venv(task, ppo.n_envs), **kwargs).learn(steps)
    lean = LeanPPO("MlpPolicy", _venv(task, ppo.n_envs), **kwargs).learn(steps)
    return plain, lean


def test_lean_ppo_learns_bit_identical_weights_with_relu_and_entropy_bonus() -> None:
    """Another activation, an entropy bonus and a minibatch that does not divide the rollout:
    the lean update and rollout reproduce SB3's weights, Adam moments and rollout buffer."""
    ppo = PPOConfig(
        n_envs=3, n_steps=200, batch_size=256, policy_net=[32, 32], value_net=[16], activation="relu", ent_coef=0.01
    )
    plain, lean = _pair(ppo, "pick-place-v3", 1200)
    assert lean._lean_ok and lean.num_timesteps == plain.num_timesteps == 1200
    assert _same(plain.policy, lean.policy) == []
    assert all(th.equal(a, b) for a, b in zip(_adam_moments(plain), _adam_moments(lean), strict=True))
    # SB3 leaves its last rollout flattened env by env; the lean update leaves it as collected
    buf = lean.rollout_buffer
    for name in ("observations", "actions", "log_probs", "values", "returns"):
        np.testing.assert_array_equal(getattr(plain.rollout_buffer, name), buf.swap_and_flatten(getattr(buf, name)))


def test_sb3_fallback_paths_learn_the_same() -> None:
    """Settings the lean update does not cover (target_kl, value clipping) run SB3's own code."""
    ppo = PPOConfig(n_envs=2, n_steps=250, batch_size=250, policy_net=[16], value_net=[16])
    plain, lean = _pair(ppo, "reach-v3", 1000, target_kl=0.001, clip_range_vf=0.2)
    assert _same(plain.policy, lean.policy) == []
    assert set(lean.last_update) >= {"policy_loss", "value_loss", "approx_kl", "log_std_mean"}


def test_save_and_load_round_trip_with_plain_sb3(tmp_path) -> None:
    ppo = PPOConfig(n_envs=2, n_steps=250, batch_size=250, policy_net=[16], value_net=[16])
    model = LeanPPO("MlpPolicy", _venv("reach-v3", 2), **ppo_kwargs(ppo, 0)).learn(500)
    model.save(tmp_path / "m.zip")
    for cls in (PPO, LeanPPO):
        loaded = cls.load(tmp_path / "m.zip", device="cpu")
        assert _same(model.policy, loaded.policy) == []
        assert all(th.equal(a, b) for a, b in zip(_adam_moments(model), _adam_moments(loaded), strict=True))


def test_a_saved_lean_model_holds_no_pickled_internals(tmp_path) -> None:
    """A skill's model.zip is plain SB3 data: LeanPPO's derived attributes (the optimiser's raw
    step function among them, pickled as bytecode) are set again on load, never saved."""
    import json
    import zipfile

    from skill_builder.config import PPOConfig
    from skill_builder.env.meta_world import env_factories
    from skill_builder.rl.ppo import LeanPPO
    from skill_builder.rl.training import ppo_kwargs

    kw = ppo_kwargs(PPOConfig(n_envs=1, n_steps=100, batch_size=50, policy_net=[8], value_net=[8]), 0)
    model = LeanPPO("MlpPolicy", DummyVecEnv(env_factories("reach-v3", 0, 1)), **kw).learn(200)
    model.save(tmp_path / "m.zip")
    with zipfile.ZipFile(tmp_path / "m.zip") as z:
        data = json.loads(z.read("data"))
    assert not {"_raw_step", "_lean_ok", "last_update"} & set(data)
    loaded = LeanPPO.load(tmp_path / "m.zip", device="cpu")
    assert loaded._lean_ok and loaded.last_update == {} and loaded._raw_step is model._raw_step


def test_lean_ppo_never_imports_torch_dynamo() -> None:
    """Building, training, saving and loading LeanPPO leave torch._dynamo unimported (it costs
    1.5-2 s); plain SB3 imports it when it builds its optimiser, so the check can fail."""
    code = textwrap.dedent(
        """
        import sys, tempfile
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import DummyVecEnv
        from skill_builder.config import PPOConfig
        from skill_builder.env.meta_world import env_factories
        from skill_builder.rl.ppo import LeanPPO
        from skill_builder.rl.training import ppo_kwargs
        kw = ppo_kwargs(PPOConfig(n_envs=1, n_steps=100, batch_size=50, policy_net=[8], value_net=[8]), 0)
        model = LeanPPO("MlpPolicy", DummyVecEnv(env_factories("reach-v3", 0, 1)), **kw).learn(200)
        with tempfile.TemporaryDirectory() as tmp:
            model.save(tmp + "/m.zip")
            LeanPPO.load(tmp + "/m.zip", device="cpu")
        print("lean", "torch._dynamo" in sys.modules)
        PPO("MlpPolicy", DummyVecEnv(env_factories("reach-v3", 0, 1)), **kw)
        print("plain", "torch._dynamo" in sys.modules)
        """
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["lean", "False", "plain", "True"]


@pytest.mark.parametrize("cls", [LeanPPO, PPO])
def test_ppo_diagnostics_logged_once_per_update_to_offline_wandb(tmp_path, monkeypatch, caplog, cls) -> None:
    for var, sub in (("WANDB_CONFIG_DIR", "config"), ("WANDB_CACHE_DIR", "cache"), ("WANDB_DATA_DIR", "data")):
        monkeypatch.setenv(var, str(tmp_path / f"wandb-{sub}"))
    ppo = PPOConfig(n_envs=2, n_steps=250, batch_size=250, n_epochs=2, policy_net=[16], value_net=[16])
    tracker = Tracker("wandb", "offline", directory=tmp_path / "wandb")
    tracker.start("ppo-diagnostics", None, ["test"], {"seed": 0})
    assert tracker.run is not None
    model = cls("MlpPolicy", _venv("reach-v3", 2), **ppo_kwargs(ppo, 0))
    diagnostics = LogPPODiagnostics(tracker)
    with caplog.at_level(logging.WARNING, logger="skill_builder.tracking"):
        model.learn(2000, callback=diagnostics)
        assert tracker.run is not None, caplog.text  # no wandb failure turned the tracker off
        tracker.finish(0)

    (directory,) = (tmp_path / "wandb").rglob("offline-run-*")
    _wait_for_exit_record(next(directory.glob("run-*.wandb")))
    rows = [row for row in offline_run(directory)["history"] if "ppo/value_loss" in row]
    # 4 rollouts of 500 env steps, one update after each, logged at the step it happened
    assert diagnostics.logged == 4
    assert [row["env_steps"] for row in rows] == [500, 1000, 1500, 2000], rows
    for row in rows:
        assert all(math.isfinite(row[f"ppo/{k}"]) for k in PPO_DIAGNOSTICS), row
        assert row["ppo/learning_rate"] == pytest.approx(ppo.learning_rate)
        assert row["ppo/value_loss"] > 0 and row["ppo/entropy"] > 0 and row["ppo/env_steps_per_second"] > 0
        assert 0 <= row["ppo/clip_fraction"] <= 1
    assert rows[-1]["ppo/log_std_mean"] == pytest.approx(float(model.policy.log_std.detach().mean()))
    if cls is LeanPPO:
        assert rows[-1]["ppo/value_loss"] == pytest.approx(model.last_update["value_loss"])
