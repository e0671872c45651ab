"""Runs stopped at `pause_at` go on later from their checkpoint; bounded log-std; the new PPO
settings leave every committed record's config hash as it was."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from skill_builder.config import CONF_DIR, register
from skill_builder.learn.jobs import Settings, run_scratch
from skill_builder.rl.skill_models import load_skill
from skill_builder.store.layout import run_dir
from skill_builder.store.records import load_records, read_curve

from .conftest import ROOT, copy_store
from .conftest import tiny_settings as settings


def test_a_paused_run_goes_on_from_its_checkpoint_to_the_budget(tiny_scratch_store, tmp_path) -> None:
    store = copy_store(tiny_scratch_store, tmp_path / "store")
    s = replace(settings(store, "budget.checkpoint_every=100000"), pause_at=2000, diagnostics=True)
    folder = run_dir(store, "scratch", "reach-v3", 1)
    paused = run_scratch(s, "reach-v3", 1)
    assert paused.outcome == "paused" and paused.env_steps == 2000 and paused.skill is None
    assert (folder / "checkpoint" / "state.json").exists()
    assert run_scratch(s, "reach-v3", 1).created == paused.created  # asked for no more steps: reused

    done = run_scratch(replace(s, pause_at=None), "reach-v3", 1)
    assert done.outcome == "budget" and done.env_steps == 5000 and done.skill is not None
    assert not (folder / "checkpoint").exists()
    steps = read_curve(folder)["env_steps"].to_numpy()
    assert steps[0] <= 2000 < steps[-1] and (np.diff(steps) > 0).all()  # the step count went on
    updates = (folder / "ppo.csv").read_text().splitlines()
    assert len(updates) - 1 == 5 and "obs_clip_share" in updates[0]  # one row per update, both segments


def test_log_std_stays_within_its_bounds(tiny_scratch_store, tmp_path) -> None:
    store = copy_store(tiny_scratch_store, tmp_path / "store")
    s = settings(
        store, "ppo.log_std_init=0.5", "ppo.log_std_min=-0.1", "ppo.log_std_max=0.05", "ppo.learning_rate=0.05"
    )
    record = run_scratch(s, "drawer-close-v3", 1)
    model, _ = load_skill(s.library, record.skill)
    log_std = model.policy.log_std.detach().numpy()
    assert (log_std >= -0.1 - 1e-7).all() and (log_std <= 0.05 + 1e-7).all()
    assert record.config_hash != settings(store).hash_for("scratch")  # a bound is a different run


# the stores on today's defaults: study v2 whole, the demo's scratch runs (its transfers and the
# first study were made under earlier transfer defaults, before these hashes; see docs/store.md)
ON_TODAYS_DEFAULTS = [("study_v2", ["experiment=study_v2"], None), ("demo_prediction", [], "scratch")]


@pytest.mark.parametrize(("study", "overrides", "only"), ON_TODAYS_DEFAULTS)
def test_committed_records_keep_their_config_hash(study: str, overrides: list[str], only: str | None) -> None:
    register()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=overrides)
    s = Settings.from_cfg(cfg)
    records, problems = load_records(ROOT / "results" / study)
    records = [r for r in records if only is None or r.base == only]
    assert records and not problems
    assert all(r.config_hash == s.hash_for(r.base) for r in records)
