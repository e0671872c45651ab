"""Crash and resume: kill -9 a real run mid-training, rerun the command, get one continuous run.
Determinism: the same seed and config give the same curve and weights."""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import pandas as pd
import torch as th
from stable_baselines3 import PPO

from skill_builder.store.files import read_json
from skill_builder.store.layout import run_dir
from skill_builder.store.records import read_curve, read_record

from .conftest import TINY, cli, cli_in_process, kill_9_once, prime_random_returns

LONG = [
    "mode=train",
    "task=reach-v3",
    "ppo=tiny",
    "logger=disabled",
    "budget=tiny",
    "budget.max_steps=8000",
    "budget.checkpoint_every=2000",
    "budget.threshold=1.0",
    "budget.success_window=40",
]


def test_kill_9_then_rerun_resumes_a_continuous_run(tiny_scratch_store, store) -> None:
    prime_random_returns(store, tiny_scratch_store)
    args = [*LONG, f"store={store}"]
    directory = run_dir(store, "scratch", "reach-v3", 0)
    # a random moment after the first checkpoint, well before the run's end (6,000 more steps
    # take over a second at the tiny preset's fastest measured rate)
    ready = (directory / "checkpoint" / "state.json").exists
    kill_9_once(args, ready, "run ended before its first checkpoint", timeout=120, jitter=0.4)
    assert not (directory / "record.json").exists()
    state = read_json(directory / "checkpoint" / "state.json") if (directory / "checkpoint").exists() else None
    state = state or read_json(directory / "checkpoint.old" / "state.json")

    result = cli(*args)
    assert result.returncode == 0, result.stderr
    assert "resuming" in result.stdout + result.stderr
    record = read_record(directory)
    curve = read_curve(directory)
    steps = curve["env_steps"].to_numpy()
    assert (np.diff(steps) > 0).all(), "a step was counted twice"
    assert record.env_steps == 8000 and record.outcome == "budget"
    # the curve up to the checkpoint is exactly what the killed run had recorded
    before = pd.DataFrame(state["curve"]["rows"])
    pd.testing.assert_frame_equal(
        curve.iloc[: len(before)][["env_steps", "episodes", "success_rate"]],
        before[["env_steps", "episodes", "success_rate"]],
        check_dtype=False,
    )
    assert curve["episodes"].is_monotonic_increasing and len(curve) > len(before)
    assert not (directory / "checkpoint").exists()  # cleaned up once the record is written


def test_same_seed_same_curve_and_weights(tiny_scratch_store, tmp_path) -> None:
    # the session's store was trained by the same command in a fresh interpreter; this run is
    # made in the test's process, after whatever ran in it before
    stores = [tiny_scratch_store, prime_random_returns(tmp_path / "store", tiny_scratch_store)]
    assert cli_in_process("mode=train", "task=reach-v3", *TINY, f"store={stores[1]}").returncode == 0
    curves = [read_curve(run_dir(s, "scratch", "reach-v3", 0)).drop(columns="wall_time") for s in stores]
    pd.testing.assert_frame_equal(*curves)
    params = []
    for s in stores:
        skill = read_record(run_dir(s, "scratch", "reach-v3", 0)).skill
        params.append(PPO.load(s / "skills" / skill / "model.zip", device="cpu").policy.state_dict())
    assert all(th.equal(params[0][k], params[1][k]) for k in params[0])


def test_two_processes_never_train_one_run(tiny_scratch_store, store) -> None:
    """A rerun launcher's job may start while the first one's job still trains the same run (a
    killed launcher leaves its jobs running): the second waits and returns the first's record."""
    prime_random_returns(store, tiny_scratch_store)
    args = [*LONG, f"store={store}", "seed=1"]
    first = subprocess.Popen(
        [sys.executable, "-m", "skill_builder", *args],
        cwd="/",
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    directory = run_dir(store, "scratch", "reach-v3", 1)
    deadline = time.time() + 120
    while not (directory / ".lock").exists():
        assert first.poll() is None and time.time() < deadline, "the first run ended before it started training"
        time.sleep(0.05)
    second = cli(*args)
    out, _ = first.communicate(timeout=300)
    assert first.returncode == 0 and second.returncode == 0, out[-2000:] + second.stderr[-2000:]
    assert "trained by another process meanwhile" in second.stdout + second.stderr
    assert "waiting for" in second.stdout + second.stderr
    steps = read_curve(directory)["env_steps"].to_numpy()
    assert read_record(directory).env_steps == 8000 and (np.diff(steps) > 0).all()
