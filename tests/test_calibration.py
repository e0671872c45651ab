"""The PPO calibration's budget ladder (tools/calibrate_ppo.py), decided from records alone."""

from __future__ import annotations

import importlib.util
import sys

import pandas as pd

from skill_builder.env.tasks import SCRATCH
from skill_builder.store.layout import run_dir
from skill_builder.store.records import RunRecord, read_curve, write_record

from .conftest import ROOT

sys.path.insert(0, str(ROOT / "tools"))  # calibrate_ppo imports its neighbour doc_tables
_spec = importlib.util.spec_from_file_location("calibrate_ppo", ROOT / "tools" / "calibrate_ppo.py")
calibrate = importlib.util.module_from_spec(_spec)
sys.modules["calibrate_ppo"] = calibrate  # its dataclasses look their module up
_spec.loader.exec_module(calibrate)

RUNGS = (300_000, 1_000_000, 3_000_000)
PRESETS = ("default", "std_floor", "floors", "rollout10k")


def _run(settings, task: str, seed: int, cost: int | None, steps: int, success: float) -> None:
    """A scratch record: reached the threshold at `cost`, or paused at `steps` with `success`;
    its curve goes on from the run's earlier one, as a resumed run's does."""
    record = RunRecord(
        task=task,
        base=SCRATCH,
        seed=seed,
        outcome="success" if cost else "paused",
        cost=cost,
        env_steps=cost or steps,
        threshold=0.9,
        threshold_steps={"0.9": cost},
    )
    folder = run_dir(settings.store, SCRATCH, task, seed)
    earlier = read_curve(folder) if (folder / "curve.csv").exists() else pd.DataFrame()
    row = pd.DataFrame({"env_steps": [cost or steps], "success_rate": [0.9 if cost else success]})
    curve = pd.concat([earlier[earlier["env_steps"] < (cost or steps)] if len(earlier) else earlier, row])
    write_record(run_dir(settings.store, SCRATCH, task, seed), record, curve)


def test_the_ladder_keeps_the_better_half_and_each_tasks_best_then_one_preset(tmp_path) -> None:
    every = {p: calibrate.settings_for(p, "pair", tmp_path) for p in PRESETS}
    runs = {  # preset -> task -> (cost, success at the pause), the same for seeds 0 and 1
        "default": {"reach-v3": (50_000, 0.9), "drawer-close-v3": (None, 0.1)},
        "std_floor": {"reach-v3": (None, 0.2), "drawer-close-v3": (None, 0.3)},
        "floors": {"reach-v3": (40_000, 0.9), "drawer-close-v3": (None, 0.0)},
        "rollout10k": {"reach-v3": (None, 0.5), "drawer-close-v3": (None, 0.6)},  # slow, but best on one
    }
    for preset, tasks in runs.items():
        for task, (cost, success) in tasks.items():
            for seed in (0, 1):
                _run(every[preset], task, seed, cost, RUNGS[0], success)
    rungs = calibrate.ladder(every, RUNGS, seeds=2)
    assert len(rungs) == 2  # rung 1 has no records yet: the ladder stops there
    # floors and default are the better half (two runs at the threshold each); rollout10k is kept
    # because it is alone best on drawer-close (highest success at 300k); std_floor is dropped
    assert rungs[1] == calibrate.Rung(RUNGS[1], ("floors", "default", "rollout10k"), (0, 1))

    for preset in rungs[1].presets:  # at 1M rollout10k learns both tasks; the others only keep reach
        for task in runs[preset]:
            for seed in (0, 1):
                learned = preset == "rollout10k" or runs[preset][task][0]
                _run(every[preset], task, seed, runs[preset][task][0] or (600_000 if learned else None), RUNGS[1], 0.2)
    rungs = calibrate.ladder(every, RUNGS, seeds=2)
    assert rungs[2] == calibrate.Rung(RUNGS[2], ("rollout10k",), (0, 1, 2))  # one preset, a third seed


def test_the_mt10_preset_is_the_calibrated_one_and_its_records_serve_it(tmp_path) -> None:
    """`ppo=mt10` is `rollout10k` unchanged: same config hash, so the committed calibration
    records are its records (a store with ppo=mt10 budget=calibrate reuses them)."""
    from skill_builder.rl.training import config_hash
    from skill_builder.store.records import read_record

    def hash_of(preset: str) -> str:
        s = calibrate.settings_for(preset, "mt10", tmp_path)
        return config_hash(s.ppo, s.budget, s.env)

    assert hash_of("mt10") == hash_of("rollout10k") != hash_of("default")
    committed = read_record(ROOT / "results/calibration/rollout10k/runs/scratch__reach-v3/seed0")
    assert committed.config_hash == hash_of("mt10")


def test_study_v3_reuses_the_calibration_records_under_their_hash(tmp_path) -> None:
    """experiment=study_v3 (docs/study_v3.md) runs its scratch runs with the settings the
    calibration's rollout10k records were made with: the same config hash, every task."""
    from skill_builder.config import compose_config
    from skill_builder.learn.jobs import Settings
    from skill_builder.store.records import read_record

    settings = Settings.from_cfg(compose_config(["experiment=study_v3", f"store={tmp_path}"]))
    hashes = {
        read_record(d).config_hash for d in (ROOT / "results/calibration/rollout10k/runs").glob("scratch__*/seed*")
    }
    assert hashes == {settings.hash_for("scratch")} and len(settings.tasks) == 10


def test_the_cost_estimate_stands_on_the_measured_scratch_costs() -> None:
    """`estimate_cost.py --scratch-from` charges the scratch stage what the committed MT10 runs
    spent (an unreached seed at the whole budget), on a fresh clone (no bench JSON)."""
    import subprocess

    script = str(ROOT / "tools" / "estimate_cost.py")
    args = [sys.executable, script, "--scratch-from", str(ROOT / "results/calibration/rollout10k")]
    out = subprocess.run([*args, "--bench", "/nonexistent.json"], capture_output=True, text=True, check=True).stdout
    from skill_builder.store.records import load_records

    records, _ = load_records(ROOT / "results/calibration/rollout10k")
    spent = [r.cost or 12_000_000 for r in records if r.base == SCRATCH]
    assert len(spent) == 30
    assert f"| 30 | {sum(spent) / 30:,.0f} |" in out  # 3 seeds x 10 tasks, every run counted
    assert "**total**" in out and "raced" not in out
