"""The skill library: round trip, atomic writes, corruption detection, network shapes."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.vec_env import DummyVecEnv

from skill_builder.config import PPOConfig
from skill_builder.env.meta_world import env_factories
from skill_builder.errors import UserError
from skill_builder.rl.skill_models import clone_into, load_skill
from skill_builder.rl.training import build_model
from skill_builder.store.skills import SkillLibrary

META = {"task": "reach-v3", "base": "scratch", "seed": 0, "env_steps": 1, "outcome": "success"}


def _model(net=(16, 16), seed=0):
    venv = DummyVecEnv(env_factories("reach-v3", 0, 1))
    return build_model(PPOConfig(n_envs=1, policy_net=list(net), value_net=list(net)), venv, seed)


def _stats() -> RunningMeanStd:
    rms = RunningMeanStd(shape=(39,))
    rms.update(np.random.default_rng(0).normal(size=(50, 39)))
    return rms


def test_round_trip_acts_identically(tmp_path) -> None:
    lib = SkillLibrary(tmp_path)
    model = _model()
    skill = lib.save(model, _stats(), META)
    loaded, stats = load_skill(lib, skill)
    obs = np.random.default_rng(1).normal(size=(20, 39)).astype(np.float32)
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])
    np.testing.assert_allclose(stats["mean"], _stats().mean)
    assert [s.id for s in lib.list()] == [skill.id]
    assert lib.find("reach-v3", base="scratch", seed=0).id == skill.id
    assert lib.find("push-v3") is None


def test_skills_are_never_overwritten(tmp_path) -> None:
    lib = SkillLibrary(tmp_path)
    a = lib.save(_model(), _stats(), META)
    b = lib.save(_model(seed=1), _stats(), META)
    assert a.id != b.id and len(lib.list()) == 2


def test_crash_mid_write_leaves_no_skill(tmp_path, monkeypatch) -> None:
    lib = SkillLibrary(tmp_path)
    model = _model()

    def broken_save(path, *args, **kwargs):
        with open(path, "wb") as f:
            f.write(b"half a zip")
        raise OSError("disk full")

    monkeypatch.setattr(model, "save", broken_save)
    with pytest.raises(OSError):
        lib.save(model, _stats(), META)
    assert lib.list() == [] and list(tmp_path.iterdir()) == []


def test_a_skill_copied_in_keeps_its_id_and_a_failed_copy_leaves_nothing(tmp_path, monkeypatch) -> None:
    import skill_builder.store.skills as skills

    source = SkillLibrary(tmp_path / "source").save(_model(), _stats(), META)
    lib = SkillLibrary(tmp_path / "run")
    monkeypatch.setattr(skills, "write_json", lambda *a, **k: (_ for _ in ()).throw(OSError("disk full")))
    with pytest.raises(OSError):
        lib.copy_in(source.path, source.id, {**source.meta, "source": "elsewhere"})
    assert lib.list() == [] and list(lib.root.iterdir()) == []  # no half-written folder, listed or not
    monkeypatch.undo()
    copied = lib.copy_in(source.path, source.id, {**source.meta, "source": "elsewhere"})
    assert copied.id == source.id and copied.meta["source"] == "elsewhere"
    assert lib.copy_in(source.path, source.id).meta["source"] == "elsewhere"  # an existing copy is kept


def test_corrupted_skill_is_detected(tmp_path) -> None:
    lib = SkillLibrary(tmp_path)
    skill = lib.save(_model(), _stats(), META)
    with open(skill.path / "model.zip", "r+b") as f:
        f.seek(100)
        f.write(b"\x00\x01\x02")
    with pytest.raises(UserError, match="checksum"):
        load_skill(lib, skill)


def test_clone_copies_actor_not_critic_and_checks_shapes(tmp_path) -> None:
    lib = SkillLibrary(tmp_path)
    source = _model(seed=0)
    skill = lib.save(source, _stats(), META)
    fresh = _model(seed=1)
    rms = RunningMeanStd(shape=(39,))
    clone_into(lib, skill, fresh, rms)
    src, dst = source.policy.state_dict(), fresh.policy.state_dict()
    assert all(np.array_equal(src[k], dst[k]) for k in src if k.startswith(("mlp_extractor.policy_net", "action_net")))
    assert not np.array_equal(src["value_net.weight"], dst["value_net.weight"])
    np.testing.assert_allclose(rms.mean, _stats().mean)
    with pytest.raises(UserError, match="network"):
        clone_into(lib, skill, _model(net=(32, 32)), RunningMeanStd(shape=(39,)))
