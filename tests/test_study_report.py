"""The study report's ablation table, steps breakdown and claims table, on a hand-made store."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from skill_builder.analysis import ablations, claims, metrics
from skill_builder.env.tasks import SCRATCH
from skill_builder.store.files import write_json
from skill_builder.store.layout import run_dir
from skill_builder.store.records import RunRecord, write_record

R, P, W = "reach-v3", "push-v3", "window-open-v3"
TASKS = [R, P, W]
SCRATCH_COST = {R: 100, P: 200, W: 400}
CURVE = pd.DataFrame(
    {
        "env_steps": [100, 200],
        "episodes": [1, 2],
        "success_rate": [0.5, 0.95],
        "mean_return": [1.0, 2.0],
        "window_full": [True, True],
        "wall_time": [0.0, 1.0],
    }
)


def transfer(base: str, task: str, cost: int | None, outcome: str = "success", js: float = 0.5) -> RunRecord:
    """A seed-0 transfer: `cost` steps to 0.9, or (cost None) a failure after 50 steps."""
    return RunRecord(
        task=task,
        base=base,
        seed=0,
        base_seed=0,
        outcome=outcome if cost is not None else "rejected",
        cost=cost,
        env_steps=cost if cost is not None else 50,
        threshold=0.9,
        threshold_steps={"0.9": cost},
        jumpstart={"episodes": 8, "success_rate": js, "mean_return": 1.0},
    )


def write(store: Path, records: list[RunRecord]) -> None:
    for r in records:
        write_record(run_dir(store, r.base, r.task, r.seed), r, CURVE)


def attempt(base: str, steps: int, outcome: str = "success") -> dict:
    return {"base": base, "env_steps": steps, "cost": steps if outcome == "success" else None, "outcome": outcome}


def continual(store: Path, rule: str, seed: int, attempts: dict[str, list[dict]]) -> None:
    total = sum(a["env_steps"] for task_attempts in attempts.values() for a in task_attempts)
    rejections = sum(a["outcome"] == "rejected" for task_attempts in attempts.values() for a in task_attempts)
    folder = store / "continual" / rule / f"seed{seed}"
    for task, task_attempts in attempts.items():
        for i, a in enumerate(task_attempts):
            a["run_dir"] = f"attempts/{task}_{i}"
            (folder / a["run_dir"]).mkdir(parents=True)
            CURVE.to_csv(folder / a["run_dir"] / "curve.csv", index=False)
    per_task = {
        t: {"base": a[-1]["base"], "attempts": a, "success_when_stored": 0.9, "success_at_end": 0.9}
        for t, a in attempts.items()
    }
    summary = {
        "rule": rule,
        "seed": seed,
        "threshold": 0.9,
        "tasks": TASKS,
        "per_task": per_task,
        "totals": {"env_steps": total, "predicted": 400, "rejections": rejections},
    }
    write_json(folder / "summary.json", summary)


@pytest.fixture
def store(tmp_path: Path) -> Path:
    """A main store (scratch runs, every pair at seed 0 succeeding cheaply, continual runs of
    optimal and scratch) and two ablation stores: no warm-up (every transfer rejected) and no
    rejection (optimal continual runs with a wider spread)."""
    main = tmp_path / "store"
    scratch = [
        RunRecord(task=t, base=SCRATCH, seed=k, outcome="success", cost=c + 10 * k, env_steps=c + 10 * k, threshold=0.9)
        for t, c in SCRATCH_COST.items()
        for k in range(3)
    ]
    pairs = [(b, t) for b in TASKS for t in TASKS if b != t]
    write(main, scratch + [transfer(b, t, SCRATCH_COST[t] // 2, js=0.75) for b, t in pairs])
    write(main, [transfer(R, R, 10)])  # the diagonal is left out of the ablation table
    for seed in range(10):
        # seed 1 rejects a transfer first
        p_attempts = [attempt(W, 20, "rejected"), attempt(R, 100)] if seed == 1 else [attempt(R, 100 + seed)]
        continual(main, "optimal", seed, {R: [attempt(SCRATCH, 100)], P: p_attempts, W: [attempt(R, 200)]})
        continual(
            main, "scratch", seed, {R: [attempt(SCRATCH, 100)], P: [attempt(SCRATCH, 200)], W: [attempt(SCRATCH, 400)]}
        )
    continual(main, "random", 0, {R: [attempt(SCRATCH, 100)], P: [attempt(W, 50, "rejected"), attempt(SCRATCH, 200)]})
    ablation = main / "ablations" / "warmup-false"
    write(ablation, scratch + [transfer(b, t, None, js=0.0) for b, t in pairs])
    no_rejection = main / "ablations" / "rejection-false"
    for seed, extra in enumerate([0, 300, 900, 50, 600, 150]):
        continual(no_rejection, "optimal", seed, {R: [attempt(SCRATCH, 100)], P: [attempt(R, 100 + extra)]})
    return main


def test_ablation_table_pairs_each_setting_with_the_default(store: Path):
    from skill_builder.store.records import load_records

    records, _ = load_records(store)
    table = ablations.ablation_table(store, records, TASKS, 0.9, reps=200).set_index("setting")
    assert list(table.index) == ["default", "warmup-false"]  # rejection-false is not a transfer setting
    default, ablated = table.loc["default"], table.loc["warmup-false"]
    assert default["pairs"] == ablated["pairs"] == 6
    assert default["reached"] == 1.0 and ablated["reached"] == 0.0 and ablated["rejected"] == 1.0
    # half the target's cost over its mean scratch cost (c + 10 over seeds 0-2)
    assert default["ratio"] == pytest.approx(sum(c // 2 / (c + 10) for c in SCRATCH_COST.values()) / 3)
    # a failure pays its 50 steps and then the target's mean scratch cost: ratio 1 + 50 / scratch
    assert ablated["ratio"] > 1.0 and ablated["diff"] > 0.5 and ablated["diff_lo"] > 0
    assert ablated["jumpstart"] == 0.0 and default["jumpstart"] == 0.75
    assert "no value warm-up" in ablations.ablation_markdown(table.reset_index())


def test_rejection_table_compares_the_same_seeds(store: Path):
    from skill_builder.store.layout import load_summaries

    table = ablations.rejection_table(store, load_summaries(store), 0.9, reps=200).set_index("setting")
    assert table.loc["default", "seeds"] == table.loc["rejection-false", "seeds"] == 6  # seeds 0-5 only
    assert table.loc["default", "total_mean"] == pytest.approx(100 + 200 + (100 + 120 + 102 + 103 + 104 + 105) / 6)
    assert table.loc["default", "runs_with_rejection"] == 1 and table.loc["rejection-false", "runs_with_rejection"] == 0
    without = table.loc["rejection-false"]
    assert without["cv"] > table.loc["default", "cv"] and 0 < without["cv_diff_lo"] <= without["cv_diff"]


def test_variance_claim_is_not_testable_when_no_transfer_was_rejected(store: Path):
    from skill_builder.store.layout import load_summaries

    table = ablations.rejection_table(store, load_summaries(store), 0.9, reps=200)
    ev = claims.Evidence(0.9, rejection=table, reps=200)
    assert claims._variance_row(ev)["verdict"] == claims.REPRODUCED
    table.loc[table.setting == "default", "runs_with_rejection"] = 0
    row = claims._variance_row(ev)
    assert row["verdict"] == claims.NOT_TESTABLE and "the same runs" in row["reason"]


def test_steps_breakdown_adds_up_to_each_rules_mean_total(store: Path):
    from skill_builder.store.layout import load_summaries

    summaries = load_summaries(store)
    steps = metrics.steps_breakdown(summaries).set_index("rule")
    assert steps.loc["scratch", "scratch reached steps"] == 700 and steps.loc["scratch", "total"] == 700
    assert steps.loc["random", "transfer rejected steps"] == 50 and steps.loc["random", "transfer rejected n"] == 1
    columns = [c for c in steps.columns if c.endswith(" steps")]
    for rule, row in steps.iterrows():
        mean_total = sum(s.totals.env_steps for s in summaries if s.rule == rule) / row["runs"]
        assert row[columns].sum() == row["total"] == pytest.approx(mean_total, abs=1), rule


def test_claims_verdicts_follow_the_intervals(store: Path):
    from skill_builder.store.layout import load_summaries
    from skill_builder.store.records import load_records

    records, _ = load_records(store)
    summaries = load_summaries(store)
    ev = claims.Evidence(
        0.9,
        summaries,
        table=metrics.summary_table(summaries, 0.9, reps=200),
        ablations=ablations.ablation_table(store, records, TASKS, 0.9, reps=200),
        rejection=ablations.rejection_table(store, summaries, 0.9, reps=200),
        reps=200,
    )
    table = claims.claims_table(ev)

    def verdict(start: str) -> str:
        (row,) = [r for r in table.itertuples() if r.claim.startswith(start)]
        return row.verdict

    assert verdict("The optimal curriculum needs fewer env steps than learning") == claims.REPRODUCED  # 500 vs 700
    assert verdict("The value warm-up") == claims.REPRODUCED  # every transfer fails without it
    assert verdict("A fresh critic") == claims.NOT_TESTABLE  # no value_init-base store
    assert verdict("Rejection makes") == claims.REPRODUCED
    assert verdict("The curriculum matters") == claims.NOT_TESTABLE  # no pessimal runs
    # a rule against itself: the interval contains 1
    row = claims._ratio_row(ev, "x", "optimal", "optimal")
    assert row["verdict"] == claims.NOT_REPRODUCED and "contains 1" in row["reason"]


def test_build_report_writes_the_study_sections(store: Path, tmp_path: Path):
    from skill_builder.analysis.report import build_report

    out = tmp_path / "report"
    build_report(store, out, TASKS, [0.9], 0.9, 1000, reps=200)
    text = (out / "summary.md").read_text()
    for heading in ("## Where the steps went", "## Ablations of the transfer", "## Ablation: no rejection"):
        assert heading in text
    assert "## The paper's claims, checked" in text
    for name in ("ablations.csv", "ablation_rejection.csv", "steps_breakdown.csv", "claims.csv"):
        assert (out / name).is_file(), name
    assert set(pd.read_csv(out / "claims.csv").verdict) <= {
        claims.REPRODUCED,
        claims.NOT_REPRODUCED,
        claims.NOT_TESTABLE,
    }
