"""Metrics over run records and continual summaries: frontiers, forward transfer, forgetting, tables.

Plain numpy/pandas (frontier_predicted also uses the planner in curriculum.py): no SB3, torch,
MuJoCo or Meta-World, so it runs on records and summaries copied from a cluster.

Spread conventions: every standard deviation here is the population one (ddof=0), so a single
sample has std 0 rather than NaN.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import pandas as pd

from .costs import cost_matrix
from .errors import UserError
from .records import RunRecord
from .tasks import SCRATCH

log = logging.getLogger(__name__)

DEFAULT_RULES = ("optimal", "pessimal", "random", "scratch")
FRONTIER_COLUMNS = ["rule", "threshold", "seed", "total"]
_TOL = 1e-9


def _same(a: float | None, b: float | None) -> bool:
    return a is not None and b is not None and abs(float(a) - float(b)) < _TOL


def _planned_total(costs: pd.DataFrame, rule: str, seed: int | None, tasks: list[str] | None) -> float:
    """The predicted cost of `rule`'s plan on `costs`; NaN (with a warning) if no plan exists."""
    from .curriculum import plan  # imported late: the planner module is optional for the other metrics

    try:
        return float(plan(costs, rule, seed, tasks=tasks).predicted_cost)
    except UserError as ex:  # e.g. a task whose scratch runs never reached this threshold
        log.warning("no %s plan (seed %s): %s", rule, seed, " ".join(str(ex).split()))
        return float("nan")


def _seed_matrix(
    records: list[RunRecord], seed: int, tasks: list[str], threshold: float, pooled: pd.DataFrame
) -> pd.DataFrame:
    """C from the records of one seed; pairs that seed never ran take the pooled (all-seed) cost."""
    own, counts = cost_matrix([r for r in records if r.seed == seed], tasks, threshold=threshold)
    missing = counts.reindex(index=pooled.index, columns=pooled.columns).fillna("") == ""
    own = own.reindex(index=pooled.index, columns=pooled.columns)
    return own.mask(missing, pooled)


def frontier_predicted(
    records: list[RunRecord],
    tasks: list[str] | None,
    thresholds: Iterable[float],
    rules: Sequence[str] = DEFAULT_RULES,
    seeds: Sequence[int] = (0, 1, 2),
    censor: float | None = None,
) -> pd.DataFrame:
    """Predicted total cost of each rule's plan at each success threshold (columns rule, threshold,
    seed, total).

    At every threshold the cost matrix is rebuilt from the records' ``threshold_steps`` and each
    rule re-planned; ``total`` is the plan's ``predicted_cost``. Every rule is planned on the same
    matrices: one per *record* seed ``s`` (the records with seed ``s``; a pair that seed never ran
    takes the pooled all-seed cost, a pair it ran but failed stays failed), so the spread comes
    from the training seeds. ``random`` is planned with every plan seed in ``seeds`` on each of
    those matrices. ``censor``: a task whose scratch runs never reached the threshold costs that
    many steps (the budget), as the continual learner plans it; without it such a plan is NaN.
    """
    if tasks is None:
        tasks = sorted({r.task for r in records} | {r.base for r in records if r.base != SCRATCH})
    tasks = list(tasks)
    record_seeds = sorted({r.seed for r in records}) or [0]
    rows: list[dict[str, Any]] = []
    for thr in thresholds:
        thr = float(thr)
        pooled, _ = cost_matrix(records, tasks, threshold=thr)
        for s in record_seeds:
            costs = pooled if len(record_seeds) == 1 else _seed_matrix(records, s, tasks, thr, pooled)
            if censor is not None:
                costs = costs.copy()
                costs.loc[SCRATCH] = costs.loc[SCRATCH].fillna(float(censor))
            for rule in rules:
                plan_seeds = list(seeds) if rule == "random" else [None]
                for p in plan_seeds:
                    total = _planned_total(costs, rule, p, tasks)
                    # random rows are labelled by their plan seed, the others by the record seed
                    rows.append(dict(rule=rule, threshold=thr, seed=int(s if p is None else p), total=total))
    return pd.DataFrame(rows, columns=FRONTIER_COLUMNS)


def frontier_actual(summaries: list[dict[str, Any]]) -> pd.DataFrame:
    """Measured total env steps of each continual run (columns rule, threshold, seed, total)."""
    rows = [
        dict(
            rule=s["rule"],
            threshold=float(s["threshold"]),
            seed=int(s.get("seed", 0)),
            total=float(s["totals"]["env_steps"]),
        )
        for s in summaries
    ]
    return pd.DataFrame(rows, columns=FRONTIER_COLUMNS)


def frontier_stats(df: pd.DataFrame) -> pd.DataFrame:
    """Per rule and threshold: mean, std (ddof=0; 0 for one sample) and n of the finite totals."""
    finite = df[np.isfinite(df["total"].astype(float))]
    stats = (
        finite.groupby(["rule", "threshold"], sort=True)["total"]
        .agg(mean="mean", std=lambda x: float(np.std(x, ddof=0)), n="count")
        .reset_index()
    )
    stats["n"] = stats["n"].astype(int)
    return stats


def success_auc(curve: pd.DataFrame, budget: float) -> float:
    """Area under success rate vs env steps over [0, budget], divided by budget (so in [0, 1]).

    Linear between rows, 0 before the first row, held at the last row's value after it."""
    pts = curve[["env_steps", "success_rate"]].dropna().astype(float).sort_values("env_steps", kind="stable")
    pts = pts.drop_duplicates("env_steps", keep="last")
    x, y = pts["env_steps"].to_numpy(), pts["success_rate"].to_numpy()
    if len(x) == 0 or x[0] >= budget:
        return 0.0
    start = max(x[0], 0.0)  # [0, first row) contributes 0
    xs = np.concatenate([[start], x[(x > start) & (x < budget)], [budget]])
    ys = np.interp(xs, x, y)  # np.interp holds the last value after the last row
    area = float(np.sum((xs[1:] - xs[:-1]) * (ys[1:] + ys[:-1]) / 2.0))
    return area / float(budget)


def forward_transfer(transfer_curve: pd.DataFrame, scratch_curve: pd.DataFrame, budget: float) -> float:
    """Forward transfer as in Continual World (Wołczyk et al. 2021):
    FT = (AUC_transfer - AUC_scratch) / (1 - AUC_scratch).

    AUC is the area under success rate vs env steps over [0, budget] divided by budget (in [0, 1]).
    Each curve is linear between its rows, 0 before its first row and held at its last value after
    its last row (a run that stopped at the threshold keeps its final success rate). FT is 1 for a
    transfer that succeeds from the start, 0 for no gain, negative when the transfer learns slower.
    Returns 0.0 if AUC_scratch is 1 (nothing to gain)."""
    if budget <= 0:
        raise ValueError(f"budget must be > 0, got {budget}")
    auc_t, auc_s = success_auc(transfer_curve, budget), success_auc(scratch_curve, budget)
    if auc_s >= 1.0 - 1e-12:
        return 0.0
    return (auc_t - auc_s) / (1.0 - auc_s)


def _num(v: Any) -> float:
    return float("nan") if v is None else float(v)


def forgetting(summary: dict[str, Any]) -> pd.DataFrame:
    """Per task of a continual summary: success when stored, at the end, and forgetting = the drop."""
    per_task = summary.get("per_task", {})
    order = [t for t in summary.get("tasks", []) if t in per_task] + [
        t for t in per_task if t not in summary.get("tasks", [])
    ]
    rows = []
    for task in order:
        info = per_task[task]
        stored, end = _num(info.get("success_when_stored")), _num(info.get("success_at_end"))
        rows.append(
            dict(
                task=task,
                base=info.get("base"),
                success_when_stored=stored,
                success_at_end=end,
                forgetting=stored - end,
            )
        )
    return pd.DataFrame(rows, columns=["task", "base", "success_when_stored", "success_at_end", "forgetting"])


SUMMARY_COLUMNS = [
    "rule",
    "total_mean",
    "total_std",
    "n_seeds",
    "ratio_to_scratch",
    "rejections_mean",
    "wall_time_mean",
]


def summary_table(summaries: list[dict[str, Any]], threshold: float | None = 0.9) -> pd.DataFrame:
    """One row per rule over the continual runs at `threshold` (None: all runs): mean, std (ddof=0)
    and number of seeds of the total env steps, the ratio of the mean total to the scratch rule's
    (NaN without scratch runs), and the mean rejections and wall time."""
    chosen = [s for s in summaries if threshold is None or _same(s.get("threshold"), threshold)]
    rows = []
    for s in chosen:
        totals = s.get("totals", {})
        rows.append(
            dict(
                rule=s["rule"],
                total=_num(totals.get("env_steps")),
                rejections=_num(totals.get("rejections", 0)),
                wall_time=_num(totals.get("wall_time")),
            )
        )
    frame = pd.DataFrame(rows, columns=["rule", "total", "rejections", "wall_time"])
    if frame.empty:
        return pd.DataFrame(columns=SUMMARY_COLUMNS)
    g = frame.groupby("rule", sort=False)
    table = pd.DataFrame(
        {
            "total_mean": g["total"].mean(),
            "total_std": g["total"].agg(lambda x: float(np.std(x.dropna(), ddof=0)) if x.notna().any() else np.nan),
            "n_seeds": g["total"].size().astype(int),
            "rejections_mean": g["rejections"].mean(),
            "wall_time_mean": g["wall_time"].mean(),
        }
    )
    scratch = table["total_mean"].get("scratch", np.nan)
    table["ratio_to_scratch"] = table["total_mean"] / scratch if np.isfinite(scratch) and scratch else np.nan
    known = [r for r in DEFAULT_RULES if r in table.index]
    table = table.reindex(known + [r for r in table.index if r not in known])
    return table.rename_axis("rule").reset_index()[SUMMARY_COLUMNS]


def _cell(v: Any) -> str:
    if v is None or (isinstance(v, float) and np.isnan(v)):
        return "n/a"
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (int, np.integer)):
        return f"{int(v):,}"
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if abs(v) >= 1000:
            return f"{v:,.0f}"
        return f"{v:.3g}" if abs(v) >= 1 else f"{v:.3f}"
    return str(v).replace("|", "\\|")


def to_markdown(df: pd.DataFrame) -> str:
    """A GitHub pipe table of `df` (numbers right-aligned, thousands separated, NaN as 'n/a')."""
    cols = [str(c) for c in df.columns]
    numeric = [pd.api.types.is_numeric_dtype(df[c]) for c in df.columns]
    body = [[_cell(v) for v in row] for row in df.itertuples(index=False, name=None)]
    widths = [max([len(c)] + [len(r[i]) for r in body]) for i, c in enumerate(cols)]

    def line(cells: list[str]) -> str:
        padded = [c.rjust(w) if num else c.ljust(w) for c, w, num in zip(cells, widths, numeric, strict=True)]
        return "| " + " | ".join(padded) + " |"

    sep = (
        "|"
        + "|".join(("-" * (w + 1) + ":") if num else ("-" * (w + 2)) for w, num in zip(widths, numeric, strict=True))
        + "|"
    )
    return "\n".join([line(cols), sep, *(line(r) for r in body)]) + "\n"
