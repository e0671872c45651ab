"""Costs from hand-made records: per-pair distributions, both cost models, censoring, the cap, files."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from skill_builder.env.tasks import SCRATCH
from skill_builder.errors import UserError
from skill_builder.plan.costs import (
    PAIR_COLUMNS,
    cap_records,
    cap_savings,
    cost_matrix,
    edge_costs,
    pair_table,
    probability_matrix,
    ratio_matrix,
    read_matrix,
    scratch_costs,
    write_matrix,
    write_pairs,
)
from skill_builder.store.files import write_json
from skill_builder.store.layout import run_dir
from skill_builder.store.records import RunRecord, load_records, write_record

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


# --------------------------------------------------------------------------- per-pair distributions

R, P = TASKS


def rec(base, task, seed, outcome, steps, cost=None, at=None, base_seed=None, threshold=0.9) -> RunRecord:
    """A record: `cost` = step the threshold was reached (success only); `at` = threshold_steps."""
    r = RunRecord(
        task=task,
        base=base,
        seed=seed,
        outcome=outcome,
        cost=cost,
        env_steps=steps,
        threshold=threshold,
        threshold_steps=at if at is not None else {"0.9": cost},
    )
    if base_seed is not None:
        r.base_seed = base_seed  # a field of newer records; old ones lack it
    return r


# reach: 3 scratch seeds, one out of budget (10,000): censored mean (1000 + 3000 + 10000) / 3.
# push: 2 scratch seeds reached at 8000 and 6000: 7000.
# reach -> push: 4 attempts from 2 base seeds: successes 2000, 4000; rejected after 1000, capped at 7000.
HAND = [
    rec(SCRATCH, R, 0, "success", 1000, 1000),
    rec(SCRATCH, R, 1, "success", 3000, 3000),
    rec(SCRATCH, R, 2, "budget", 10_000),
    rec(SCRATCH, P, 0, "success", 8000, 8000),
    rec(SCRATCH, P, 1, "success", 6000, 6000),
    rec(R, P, 0, "success", 2000, 2000, base_seed=0),
    rec(R, P, 1, "success", 4000, 4000, base_seed=1),
    rec(R, P, 2, "rejected", 1000, base_seed=0),
    rec(R, P, 3, "capped", 7000, base_seed=1),
    rec(P, R, 0, "rejected", 500),
]


def test_pair_table_distributions_and_expected_cost() -> None:
    pairs = pair_table(HAND, TASKS).set_index(["base", "target"])
    assert list(pairs.reset_index().columns) == PAIR_COLUMNS
    assert len(pairs) == 6  # scratch and both tasks as bases, into both targets
    s = pairs.loc[(SCRATCH, R)]
    assert (s.attempts, s.successes, s.budget) == (3, 2, 1)
    assert s.p == pytest.approx(2 / 3) and s.cost_success == 2000 and s.steps_failure == 10_000
    assert s.expected == pytest.approx(14_000 / 3) and s.scratch == pytest.approx(14_000 / 3)  # censored, not 2000
    assert s.ratio == pytest.approx(1.0)
    t = pairs.loc[(R, P)]
    assert (t.attempts, t.successes, t.rejected, t.capped, t.budget, t.base_seeds) == (4, 2, 1, 1, 0, 2)
    assert t.p == 0.5 and t.cost_success == 3000 and t.steps_failure == 4000 and t.scratch == 7000
    assert t.expected == pytest.approx(0.5 * 3000 + 0.5 * (4000 + 7000))
    assert t.ratio == pytest.approx(7000 / 7000)
    f = pairs.loc[(P, R)]
    assert f.p == 0 and np.isnan(f.cost_success) and f.expected == pytest.approx(500 + 14_000 / 3)
    never = pairs.loc[(P, P)]
    assert never.attempts == 0 and np.isnan(never.p) and np.isnan(never.expected)


def test_edge_costs_under_both_models() -> None:
    expected = edge_costs(HAND, TASKS, "expected")
    paper = edge_costs(HAND, TASKS, "paper", max_steps=10_000)
    assert list(expected.index) == [SCRATCH, *TASKS] and list(expected.columns) == TASKS
    assert expected.loc[SCRATCH, R] == pytest.approx(14_000 / 3)
    assert paper.loc[SCRATCH, R] == 2000  # the paper's: mean over the successes
    assert expected.loc[R, P] == pytest.approx(7000) and paper.loc[R, P] == 3000
    assert expected.loc[P, R] == pytest.approx(500 + 14_000 / 3) and np.isnan(paper.loc[P, R])  # failure priced
    assert np.isnan(expected.loc[P, P]) and np.isnan(paper.loc[P, P])  # never run: no edge in either
    with pytest.raises(UserError, match="unknown cost model 'mean'; allowed: expected, paper"):
        edge_costs(HAND, TASKS, "mean")


def test_paper_model_costs_an_unreached_scratch_task_the_budget() -> None:
    records = [
        rec(SCRATCH, R, 0, "budget", 9000),
        rec(SCRATCH, R, 1, "budget", 9000),
        rec(SCRATCH, P, 0, "success", 10, 10),
    ]
    assert edge_costs(records, TASKS, "paper", max_steps=12_000).loc[SCRATCH, R] == 12_000
    assert np.isnan(edge_costs(records, TASKS, "paper").loc[SCRATCH, R])
    assert edge_costs(records, TASKS, "expected").loc[SCRATCH, R] == 9000  # the steps they spent


@pytest.mark.parametrize("seed", range(20))
def test_expected_with_every_success_reduces_to_paper(seed) -> None:
    rng = np.random.default_rng(seed)
    tasks = ["a", "b", "c"]
    records = [
        rec(base, target, k, "success", int(c), int(c))
        for base in [SCRATCH, *tasks]
        for target in tasks
        if rng.random() < 0.8 or base == SCRATCH
        for k, c in enumerate(rng.integers(100, 10_000, size=rng.integers(1, 4)))
    ]
    expected, paper = edge_costs(records, tasks, "expected"), edge_costs(records, tasks, "paper")
    pd.testing.assert_frame_equal(expected, paper)


def test_higher_thresholds_censor_runs_that_stopped_on_success() -> None:
    frontier = {"0.8": 500, "0.9": 1000, "0.95": None}
    records = [
        rec(SCRATCH, R, 0, "success", 1000, 1000, at=frontier),  # stopped at 0.9: never tried for 0.95
        rec(SCRATCH, R, 1, "success", 4000, 2000, at={"0.8": 900, "0.9": 2000, "0.95": 4000}),  # went on
        rec(SCRATCH, P, 0, "rejected", 300, at={"0.8": 200, "0.9": None, "0.95": None}),  # reached 0.8 first
        rec(SCRATCH, P, 1, "success", 100, 100, at={"0.9": 100}),  # an old record: no 0.8 entry
    ]
    at95 = pair_table(records, TASKS, threshold=0.95).set_index(["base", "target"]).loc[(SCRATCH, R)]
    assert (at95.attempts, at95.successes, at95.stopped) == (2, 1, 1)
    assert at95.expected == pytest.approx((1000 + 4000) / 2)  # the stopped run counts its env steps
    at80 = pair_table(records, TASKS, threshold=0.8).set_index(["base", "target"]).loc[(SCRATCH, P)]
    assert (at80.attempts, at80.successes, at80.expected) == (1, 1, 200)  # the old record cannot tell
    assert scratch_costs(records, TASKS, 0.9).tolist() == [1500, pytest.approx((300 + 100) / 2)]


def test_old_records_without_the_new_fields_are_read(tmp_path) -> None:
    d = run_dir(tmp_path, R, P, 0)
    d.mkdir(parents=True)
    old = {"task": P, "base": R, "seed": 0, "outcome": "rejected", "cost": None, "env_steps": 700, "threshold": 0.9}
    write_json(d / "record.json", old)
    records, problems = load_records(tmp_path)
    assert not problems and pair_table(records, TASKS).set_index(["base", "target"]).loc[(R, P)].base_seeds == 1


def test_load_records_skips_replaced_folders(store) -> None:
    replaced = run_dir(store, "scratch", "reach-v3", 0).with_name("seed0.replaced-20260101-000000")
    replaced.mkdir()
    (replaced / "record.json").write_text((run_dir(store, "scratch", "reach-v3", 0) / "record.json").read_text())
    records, _ = load_records(store)
    assert len(records) == 6


# --------------------------------------------------------------------------- the cap


def test_cap_savings_and_capped_records() -> None:
    # Scratch: reach 14,000/3 (censored), push 7000. Cap 1x: reach -> push transfers over 7000: none
    # (the capped one is at 7000); push -> reach at 500 is under 4,667. Cap 0.5 is refused.
    none = cap_savings(HAND, 1.0)
    assert none == {
        "factor": 1.0,
        "transfers": 5,
        "over_cap": 0,
        "already_capped": 1,
        "env_steps": 14_500.0,
        "saved": 0.0,
        "saved_fraction": 0.0,
    }
    long = [*HAND, rec(R, P, 4, "success", 12_000, 11_000), rec(R, P, 5, "budget", 10_000)]
    c = cap_savings(long, 1.0)
    assert (c["over_cap"], c["saved"]) == (2, (12_000 - 7000) + (10_000 - 7000))
    assert cap_savings(long, 2.0)["saved"] == 0
    capped = cap_records(long, 1.0)
    assert [(r.outcome, r.env_steps, r.cost) for r in capped[-2:]] == [("capped", 7000, None), ("capped", 7000, None)]
    assert capped[-2].threshold_steps == {"0.9": None}
    assert capped[:-2] == long[:-2]  # scratch runs and transfers under the cap are unchanged
    kept = cap_records([*HAND, rec(R, P, 4, "success", 12_000, 6000, at={"0.9": 6000, "0.95": 12_000})], 1.0)[-1]
    assert (kept.outcome, kept.cost, kept.env_steps, kept.threshold_steps) == (
        "success",
        6000,
        7000,
        {"0.9": 6000, "0.95": None},
    )
    with pytest.raises(UserError, match=r"cap factor 0\.5 must be >= 1"):
        cap_records(HAND, 0.5)


# --------------------------------------------------------------------------- matrix files


def test_read_matrix_names_a_duplicated_row(tmp_path) -> None:
    path = tmp_path / "costs.csv"
    path.write_text("base,reach-v3,push-v3\nscratch,10,20\nreach-v3,,5\nreach-v3,1,2\n")
    with pytest.raises(UserError) as info:
        read_matrix(path, TASKS)
    assert str(info.value) == f"matrix file {path} has duplicate rows: reach-v3"
    path.write_text("base,reach-v3,reach-v3\nscratch,10,20\n")
    with pytest.raises(UserError, match="column 'reach-v3' appears more than once"):
        read_matrix(path)


def test_pairs_csv_round_trip(tmp_path) -> None:
    pairs = pair_table(HAND, TASKS)
    write_pairs(pairs, tmp_path / "pairs.csv")
    back = pd.read_csv(tmp_path / "pairs.csv")
    assert list(back.columns) == PAIR_COLUMNS and len(back) == len(pairs)
    assert back.set_index(["base", "target"]).loc[(R, P), "p"] == 0.5
    probs = probability_matrix(pairs, TASKS)
    assert probs.loc[R, P] == 0.5 and probs.loc[P, R] == 0 and np.isnan(probs.loc[P, P])


def test_a_plan_on_records_from_two_cpu_types_says_so(caplog) -> None:
    """Runs replay bit for bit only on the CPU type they were made on: a plan that mixes two says so."""
    from types import SimpleNamespace

    from skill_builder.learn.planning import record_weights

    settings = SimpleNamespace(budget=SimpleNamespace(threshold=0.9, max_steps=10_000))
    xeon, epyc = ({"cpu_model": name} for name in ("Intel(R) Xeon(R) Processor", "AMD EPYC"))
    records = [rec(SCRATCH, R, 0, "success", 4000, 4000), rec(SCRATCH, P, 0, "success", 6000, 6000)]
    records[0].machine = xeon
    with caplog.at_level("WARNING"):
        record_weights(records, [R, P], "expected", settings)
    assert "CPU types" not in caplog.text  # one type (and a record from before the field)
    records[1].machine = epyc
    with caplog.at_level("WARNING"):
        record_weights(records, [R, P], "expected", settings)
    assert "made on 2 CPU types (AMD EPYC; Intel(R) Xeon(R) Processor)" in caplog.text
