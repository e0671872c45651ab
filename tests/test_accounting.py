"""End-to-end accounting (store/accounting.py): the runs a plan was built on, on real record files."""

from __future__ import annotations

import pandas as pd

from skill_builder.store.accounting import end_to_end, plan_basis
from skill_builder.store.layout import run_dir
from skill_builder.store.records import RunRecord, write_record
from skill_builder.store.summary import Attempt, ContinualSummary, TaskResult, Totals

CURVE = pd.DataFrame({"env_steps": [1000], "success_rate": [1.0], "mean_return": [1.0]})


def _run(store, base: str, task: str, seed: int, steps: int, outcome: str = "success") -> None:
    record = RunRecord(task, base, seed, outcome, steps if outcome == "success" else None, steps, 0.9)
    write_record(run_dir(store, base, task, seed), record, CURVE)


def _store(tmp_path):
    store = tmp_path / "store"
    for task, steps in (("a", 100), ("b", 200)):
        for seed in (0, 1, 5):
            _run(store, "scratch", task, seed, steps + seed)
    _run(store, "a", "b", 0, 50)
    _run(store, "b", "a", 0, 300, "outrun")  # stopped by the race: its steps were spent all the same
    _run(store, "a@k1", "b", 0, 40)  # from a held skill of task a
    _run(store, "b", "a", 1, 70, "paused")  # no measurement yet
    _run(store, "a", "c", 0, 999)  # outside the task set
    return store


def _summary(rule: str, seed: int, attempts: dict[str, list[Attempt]]) -> ContinualSummary:
    per_task = {
        t: TaskResult(base=a[-1].base, attempts=a, env_steps=sum(x.env_steps for x in a)) for t, a in attempts.items()
    }
    total = sum(r.env_steps for r in per_task.values())
    return ContinualSummary(
        rule=rule,
        seed=seed,
        threshold=0.9,
        tasks=["a", "b"],
        per_task=per_task,
        totals=Totals(env_steps=total),
        config={"matrix_seeds": [0, 1]},
    )


def test_the_matrix_rules_count_every_run_their_plan_stood_on_once(tmp_path) -> None:
    store = _store(tmp_path)
    names = {b["run_dir"]: b["env_steps"] for b in plan_basis(store, "optimal", ["a", "b"], [0, 1])}
    assert names == {
        "runs/scratch__a/seed0": 100,
        "runs/scratch__a/seed1": 101,
        "runs/scratch__b/seed0": 200,
        "runs/scratch__b/seed1": 201,
        "runs/a__b/seed0": 50,
        "runs/b__a/seed0": 300,
    }  # not a@k1 -> b: a transfer from a skill another run held
    held = plan_basis(store, "optimal", ["a", "b"], [0, 1], labels=["a@k1"])
    assert {b["run_dir"] for b in held} == set(names) | {"runs/a@k1__b/seed0"}
    # seed 0's run: a from scratch (a copy of the store's run of seed 0), b from a
    summary = _summary(
        "optimal",
        0,
        {
            "a": [Attempt(base="scratch", outcome="success", env_steps=100)],
            "b": [Attempt(base="a", outcome="success", env_steps=50)],
        },
    )
    spent, total, basis = end_to_end(summary, store)
    assert total == summary.totals.env_steps + sum(names.values()) - 100  # the copied scratch run once
    assert spent == total - summary.totals.env_steps and len(basis) == 6
    # seed 5 copies no basis run: its scratch run is not one the plan was built on
    other = _summary(
        "optimal",
        5,
        {
            "a": [Attempt(base="scratch", outcome="success", env_steps=105)],
            "b": [Attempt(base="scratch", outcome="success", env_steps=205)],
        },
    )
    assert end_to_end(other, store)[1] == 310 + sum(names.values())


def test_random_counts_its_references_and_scratch_and_online_nothing(tmp_path) -> None:
    store = _store(tmp_path)
    assert {b["run_dir"] for b in plan_basis(store, "random", ["a", "b"], [0])} == {
        "runs/scratch__a/seed0",
        "runs/scratch__b/seed0",
    }
    assert plan_basis(store, "scratch", ["a", "b"], [0, 1]) == plan_basis(store, "online", ["a", "b"], [0]) == []
    recorded = _summary("online", 0, {"a": [Attempt(base="scratch", outcome="success", env_steps=100)]})
    recorded.basis, recorded.totals.measurement, recorded.totals.end_to_end = [], 0, 100
    assert end_to_end(recorded, store) == (0, 100, [])
