"""Every rule on both axes: the continual run alone (the paper's figure) and end to end, with
every run its plan was built on (store/accounting.py), paired by seed against the scratch rule.

The runs a plan stands on are the store's: the rules planned on one matrix share it. Each run's
figure counts the whole matrix (what one user of the rule pays to plan that run); the shared
section says which runs are shared by which rules, so a reader can amortise them over seeds.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from skill_builder.analysis.metrics import (
    BOOTSTRAP_REPS,
    _ci,
    _same,
    _steps,
    detectable_ratio,
    interval,
    paired_ratio_of_means,
    to_markdown,
)
from skill_builder.store.accounting import end_to_end
from skill_builder.store.summary import ContinualSummary

COLUMNS = ["rule", "seed", "continual", "measurement", "end_to_end", "basis_runs"]


def runs_table(summaries: list[ContinualSummary], store: Path, threshold: float | None) -> pd.DataFrame:
    """One row per continual run at `threshold` (None: all): its env steps on both axes."""
    rows = []
    for s in summaries:
        if threshold is not None and not _same(s.threshold, threshold):
            continue
        spent, total, basis = end_to_end(s, store)
        rows.append(
            dict(
                rule=s.rule,
                seed=s.seed,
                continual=s.totals.env_steps,
                measurement=spent,
                end_to_end=total,
                basis_runs=len(basis),
            )
        )
    return pd.DataFrame(rows, columns=COLUMNS)


def _by_seed(frame: pd.DataFrame, column: str) -> dict[Any, float]:
    return {int(s): float(v) for s, v in zip(frame["seed"], frame[column], strict=True)}


def axes_table(runs: pd.DataFrame, reps: int = BOOTSTRAP_REPS, seed: int = 0) -> pd.DataFrame:
    """Per rule: the mean continual and end-to-end totals with 95% intervals over seeds, each
    paired by seed against the scratch rule's (its end to end is its continual run), and the
    paired ratio 80% power detects at the rule's own number of seeds."""
    scratch = runs[runs.rule == "scratch"]
    rows = []
    for rule, g in runs.groupby("rule", sort=False):
        row: dict[str, Any] = {"rule": rule, "seeds": len(g), "basis_runs": int(g["basis_runs"].max())}
        for axis in ("continual", "end_to_end"):
            values = g[axis].to_numpy(dtype=float)
            row[axis], (row[f"{axis}_lo"], row[f"{axis}_hi"]) = (
                float(values.mean()),
                interval(values, "mean", reps, seed),
            )
            if rule == "scratch" or scratch.empty:
                row[f"{axis}_ratio"] = row[f"{axis}_ratio_lo"] = row[f"{axis}_ratio_hi"] = np.nan
                continue
            ratio = paired_ratio_of_means(_by_seed(g, axis), _by_seed(scratch, "continual"), reps, seed)
            row[f"{axis}_ratio"], row[f"{axis}_ratio_lo"], row[f"{axis}_ratio_hi"], row["pairs"] = ratio
            if axis == "end_to_end":
                row["detectable"] = detectable_ratio(_by_seed(g, axis), _by_seed(scratch, "continual"))[0]
        rows.append(row)
    return pd.DataFrame(rows)


def shared_runs(summaries: list[ContinualSummary], store: Path) -> pd.DataFrame:
    """The basis runs by the set of rules whose runs stood on them: how many, their env steps."""
    users: dict[str, set[str]] = defaultdict(set)
    steps: dict[str, int] = {}
    for s in summaries:
        for b in end_to_end(s, store)[2]:
            users[b["run_dir"]].add(s.rule)
            steps[b["run_dir"]] = int(b["env_steps"])
    groups: dict[str, list[str]] = defaultdict(list)
    for run, rules in users.items():
        groups[", ".join(sorted(rules))].append(run)
    rows = [{"rules": k, "runs": len(v), "env_steps": sum(steps[r] for r in v)} for k, v in sorted(groups.items())]
    return pd.DataFrame(rows, columns=["rules", "runs", "env_steps"])


def _detectable(value: float) -> str:
    """A detectable ratio as the table shows it: none when even a ratio near 0 is out of reach."""
    if not np.isfinite(value):
        return "n/a"
    return f"{value:.2f}" if value > 0 else "none (too few pairs)"


def markdown(axes: pd.DataFrame, shared: pd.DataFrame) -> list[str]:
    """The report's section: both axes per rule, then the shared runs."""

    def ratio(v: float) -> str:
        return f"{v:.2f}"

    rows = [
        {
            "rule": r.rule,
            "seeds": r.seeds,
            "continual run, mean [95% CI]": _ci(r.continual, r.continual_lo, r.continual_hi, _steps),
            "continual / scratch, paired [95% CI]": _ci(
                r.continual_ratio, r.continual_ratio_lo, r.continual_ratio_hi, ratio
            ),
            "end to end, mean [95% CI]": _ci(r.end_to_end, r.end_to_end_lo, r.end_to_end_hi, _steps),
            "end to end / scratch, paired [95% CI]": _ci(
                r.end_to_end_ratio, r.end_to_end_ratio_lo, r.end_to_end_ratio_hi, ratio
            ),
            "detectable at 80% power": _detectable(getattr(r, "detectable", np.nan)),
            "runs its plan stood on": r.basis_runs,
        }
        for r in axes.itertuples(index=False)
    ]
    lines = [
        "## Every env step: the continual run and end to end",
        "",
        "The continual run alone is the paper's figure. End to end adds the store's runs each run's plan "
        "was built on (the scratch runs of the matrix seeds and the matrix's or race's transfers for the "
        "rules planned on the matrix, the rejection references for `random`, nothing for `scratch`; "
        "`online` measures inside its own run), each counted once, whole, per run. Ratios are paired by "
        "seed against the scratch rule (whose end to end is its continual run); `detectable`: the "
        "smallest saving (as a ratio) a paired comparison of these seeds detects with 80% power at the "
        "5% level, from the pairs' own spread.",
        "",
        to_markdown(pd.DataFrame(rows)),
        "",
    ]
    if not shared.empty:
        lines += ["Runs the plans stood on, by the rules that used them:", "", to_markdown(shared), ""]
    return lines
