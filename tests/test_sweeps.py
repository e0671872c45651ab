"""Whole sweeps through Hydra multirun: scratch + every pair, then the matrix."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest

from skill_builder.costs import load_records

from .conftest import TINY, cli, snapshot

PAIR = ["task_set=pair", *TINY, "budget.threshold=0.5", "budget.success_window=2"]
TASKS = ["reach-v3", "drawer-close-v3"]


def _sweep(store, launcher: list[str], outputs) -> None:
    common = [*PAIR, f"store={store}", f"outputs={outputs}", *launcher]
    first = cli("-m", "sweep=scratch", *common)
    assert first.returncode == 0, first.stderr[-2000:]
    second = cli("-m", "sweep=pairs", *common)
    assert second.returncode == 0, second.stderr[-2000:]


def _check_matrix(store, outputs) -> pd.DataFrame:
    result = cli("mode=matrix", *PAIR, f"store={store}", f"outputs={outputs}")
    assert result.returncode == 0, result.stderr
    costs = pd.read_csv(store / "matrix" / "costs.csv", index_col="base")
    assert list(costs.index) == ["scratch", *TASKS] and list(costs.columns) == TASKS
    ratios = pd.read_csv(store / "matrix" / "ratios.csv", index_col="base")
    assert ratios.shape == costs.shape
    records, problems = load_records(store)
    assert len(records) == 6 and not problems  # 2 scratch + 2x2 transfers
    return costs


def test_sweep_with_basic_launcher_gives_the_matrix(tmp_path) -> None:
    store, outputs = tmp_path / "store", tmp_path / "out"
    _sweep(store, [], outputs)
    _check_matrix(store, outputs)
    # rerunning the whole sweep is a no-op: every record exists
    before = snapshot(store / "runs")
    again = cli("-m", "sweep=pairs", *PAIR, f"store={store}", f"outputs={outputs}")
    assert again.returncode == 0 and snapshot(store / "runs") == before


@pytest.mark.slow
def test_sweep_through_submitit_local_gives_the_matrix(tmp_path) -> None:
    store, outputs = tmp_path / "store", tmp_path / "out"
    _sweep(store, ["hydra/launcher=slurm_local"], outputs)
    _check_matrix(store, outputs)


@pytest.mark.slow
def test_sweep_through_joblib_gives_the_matrix(tmp_path) -> None:
    store, outputs = tmp_path / "store", tmp_path / "out"
    _sweep(store, ["hydra/launcher=local"], outputs)
    _check_matrix(store, outputs)


@pytest.mark.slow
def test_killed_sweep_rerun_completes_only_what_is_missing(tmp_path) -> None:
    store, outputs = tmp_path / "store", tmp_path / "out"
    common = [*PAIR, f"store={store}", f"outputs={outputs}"]
    assert cli("-m", "sweep=scratch", *common).returncode == 0
    proc = subprocess.Popen(
        [sys.executable, "-m", "skill_builder", "-m", "sweep=pairs", *common],
        cwd="/",
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.time() + 300
    while len(list(store.glob("runs/*/seed0/record.json"))) < 3:  # scratch x2 + one transfer
        assert proc.poll() is None and time.time() < deadline
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done = {p.parent.parent.name: p.stat().st_mtime for p in store.glob("runs/*/seed0/record.json")}
    assert cli("-m", "sweep=pairs", *common).returncode == 0
    after = {p.parent.parent.name: p.stat().st_mtime for p in store.glob("runs/*/seed0/record.json")}
    assert len(after) == 6
    assert all(after[k] == v for k, v in done.items())  # finished records untouched
    records, problems = load_records(store)
    assert len(records) == 6 and not problems
