"""The cost matrix from hand-made records: failures, several seeds, a broken file."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from skill_builder.costs import cost_matrix, load_records, ratio_matrix, read_matrix, write_matrix
from skill_builder.errors import UserError
from skill_builder.records import RunRecord, run_dir, write_record

TASKS = ["reach-v3", "push-v3"]
CURVE = pd.DataFrame({"env_steps": [1000], "episodes": [2], "success_rate": [0.0], "mean_return": [1.0]})


def _record(store, base, task, seed, cost, outcome="success", steps=None):
    rec = RunRecord(
        task=task,
        base=base,
        seed=seed,
        outcome=outcome,
        cost=cost,
        env_steps=steps or cost or 5000,
        threshold=0.9,
        threshold_steps={"0.8": (cost or 0) // 2 or None, "0.9": cost},
    )
    write_record(run_dir(store, base, task, seed), rec, CURVE)


@pytest.fixture
def store(tmp_path):
    s = tmp_path / "store"
    _record(s, "scratch", "reach-v3", 0, 1000)
    _record(s, "scratch", "reach-v3", 1, 3000)  # two seeds: mean 2000
    _record(s, "scratch", "push-v3", 0, 8000)
    _record(s, "reach-v3", "push-v3", 0, 4000)
    _record(s, "reach-v3", "push-v3", 1, None, outcome="rejected", steps=1500)  # 1 of 2 reached
    _record(s, "push-v3", "reach-v3", 0, None, outcome="budget", steps=9000)  # failed: NaN
    broken = run_dir(s, "push-v3", "push-v3", 0)
    broken.mkdir(parents=True)
    (broken / "record.json").write_text('{"task": "push-v3", "base": ')
    return s


def test_matrix_means_counts_failures_and_broken_files(store) -> None:
    records, problems = load_records(store)
    assert len(records) == 6 and len(problems) == 1 and "push-v3__push-v3" in str(problems[0][0])
    costs, counts = cost_matrix(records, TASKS)
    assert list(costs.index) == ["scratch", *TASKS] and list(costs.columns) == TASKS
    assert costs.loc["scratch", "reach-v3"] == 2000 and counts.loc["scratch", "reach-v3"] == "2/2"
    assert costs.loc["reach-v3", "push-v3"] == 4000 and counts.loc["reach-v3", "push-v3"] == "1/2"
    assert np.isnan(costs.loc["push-v3", "reach-v3"]) and counts.loc["push-v3", "reach-v3"] == "0/1"
    assert np.isnan(costs.loc["push-v3", "push-v3"])  # only the broken record: never ran
    ratios = ratio_matrix(costs)
    assert ratios.loc["scratch"].tolist() == [1.0, 1.0]
    assert ratios.loc["reach-v3", "push-v3"] == 0.5


def test_matrix_at_another_threshold_uses_threshold_steps(store) -> None:
    records, _ = load_records(store)
    costs, _ = cost_matrix(records, TASKS, threshold=0.8)
    assert costs.loc["scratch", "reach-v3"] == 1000  # (500 + 1500) / 2
    assert costs.loc["reach-v3", "push-v3"] == 2000


def test_csv_round_trip_keeps_failures_empty(store, tmp_path) -> None:
    records, _ = load_records(store)
    costs, _ = cost_matrix(records, TASKS)
    path = tmp_path / "costs.csv"
    write_matrix(costs, path)
    text = path.read_text().splitlines()
    assert text[0] == "base,reach-v3,push-v3" and text[3].startswith("push-v3,,")
    back = read_matrix(path, TASKS)
    pd.testing.assert_frame_equal(back, costs, check_names=False)


def test_read_matrix_rejects_a_task_set_mismatch(store, tmp_path) -> None:
    records, _ = load_records(store)
    path = tmp_path / "costs.csv"
    write_matrix(cost_matrix(records, TASKS)[0], path)
    with pytest.raises(UserError, match="missing: door-open-v3"):
        read_matrix(path, [*TASKS, "door-open-v3"])
