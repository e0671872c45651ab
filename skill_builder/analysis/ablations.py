"""Ablations of the transfer protocol, read from stores of their own under ``<store>/ablations/``.

Each ablation store (``ablations/<setting>/``, as the ablations stage of experiments/stages.sh writes them) holds
transfers that differ from the main store's only in their transfer settings, on the same pairs
with the same seed, and sees the main store's scratch runs; ``rejection-false`` holds optimal
continual runs without the rejection check instead. Everything here is paired against the main
store: the same pair and seed under the default and under the ablation. Plain numpy/pandas.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from skill_builder.analysis import metrics
from skill_builder.env.tasks import SCRATCH
from skill_builder.plan.costs import pair_table
from skill_builder.store.records import RunRecord, load_records
from skill_builder.store.summary import ContinualSummary

ABLATIONS_DIR = "ablations"
LABELS = {
    "default": "default (warm-up, fresh critic, preserved normaliser, rejection)",
    "warmup-false": "no value warm-up (`transfer.warmup=false`)",
    "value_init-base": "the base's critic kept (`transfer.value_init=base`)",
    "obs_norm-copy-obs_norm_update-continue": "normaliser copied (`transfer.obs_norm=copy`)",
    "rejection-false": "no rejection (`transfer.rejection=false`)",
}
ABLATION_COLUMNS = [
    "setting",
    "pairs",
    "reached",
    "reached_lo",
    "reached_hi",
    "rejected",
    "capped",
    "ratio",
    "ratio_lo",
    "ratio_hi",
    "diff",
    "diff_lo",
    "diff_hi",
    "jumpstart",
]


def ablation_stores(store: Path) -> dict[str, Path]:
    """The ablation stores of `store` by setting name (folder name), sorted."""
    root = Path(store) / ABLATIONS_DIR
    return {p.name: p for p in sorted(root.iterdir()) if p.is_dir()} if root.is_dir() else {}


def _transfers(records: list[RunRecord], seed: int) -> list[RunRecord]:
    """The scratch runs and the off-diagonal transfers of transfer seed `seed`."""
    return [r for r in records if r.base == SCRATCH or (r.seed == seed and r.base != r.task)]


def _pairs(records: list[RunRecord], tasks: list[str], threshold: float, seed: int) -> pd.DataFrame:
    pairs = pair_table(_transfers(records, seed), tasks, threshold)
    pairs = pairs[(pairs.base != SCRATCH) & (pairs.base != pairs.target) & (pairs.attempts > 0)]
    return pairs.set_index(["base", "target"])


def _jumpstart(records: list[RunRecord], seed: int) -> float:
    values = [
        float(r.jumpstart["success_rate"])
        for r in records
        if r.base not in (SCRATCH, r.task) and r.seed == seed and r.jumpstart and "success_rate" in r.jumpstart
    ]
    return float(np.mean(values)) if values else float("nan")


def _row(setting: str, pairs: pd.DataFrame, default: pd.DataFrame, jumpstart: float, reps: int) -> dict[str, Any]:
    common = pairs.index.intersection(default.index)
    p, d = pairs.loc[common], default.loc[common]
    diff = (p["ratio"] - d["ratio"]).to_numpy(dtype=float)
    row: dict[str, Any] = dict(
        setting=setting,
        pairs=len(common),
        reached=float(p["p"].mean()) if len(common) else float("nan"),
        rejected=float(p["rejected"].sum() / p["attempts"].sum()) if len(common) else float("nan"),
        capped=float(p["capped"].sum() / p["attempts"].sum()) if len(common) else float("nan"),
        ratio=float(p["ratio"].mean()) if len(common) else float("nan"),
        diff=float(np.mean(diff)) if len(diff) else float("nan"),
        jumpstart=jumpstart,
    )
    row["reached_lo"], row["reached_hi"] = metrics.interval(p["p"], "mean", reps)
    row["ratio_lo"], row["ratio_hi"] = metrics.interval(p["ratio"], "mean", reps)
    row["diff_lo"], row["diff_hi"] = metrics.interval(diff, "mean", reps)
    return row


def ablation_table(
    store: Path, records: list[RunRecord], tasks: list[str], threshold: float, seed: int = 0, reps: int = 2000
) -> pd.DataFrame:
    """One row per transfer setting on the pairs it shares with the main store's transfers of
    seed `seed`: the share of pairs that reached `threshold` (`reached`) and the shares rejected
    and capped; the expected cost over the target's scratch cost (`ratio`, one seed per pair:
    a failure pays its steps and then a scratch run); the mean paired difference of that ratio
    from the default's (`diff`, > 0: the ablation costs more); the clone's mean success in its
    first episodes (`jumpstart`). Intervals are 95% bootstrap over pairs. The first row is the
    default itself; empty without ablation stores."""
    stores = {k: v for k, v in ablation_stores(store).items() if k != "rejection-false"}
    if not stores:
        return pd.DataFrame(columns=ABLATION_COLUMNS)
    default = _pairs(records, tasks, threshold, seed)
    rows = [_row("default", default, default, _jumpstart(records, seed), reps)]
    for name, path in stores.items():
        ablated, _ = load_records(path)
        transfers = [r for r in ablated if r.base != SCRATCH]
        if transfers:
            rows.append(_row(name, _pairs(ablated, tasks, threshold, seed), default, _jumpstart(ablated, seed), reps))
    return pd.DataFrame(rows, columns=ABLATION_COLUMNS)


def rejection_table(store: Path, summaries: list[ContinualSummary], threshold: float, reps: int = 2000) -> pd.DataFrame:
    """The optimal continual runs with rejection (the main store's) against those without
    (`ablations/rejection-false`), on the seeds both have: per setting the seeds, the mean total
    env steps with its 95% interval, the standard deviation (ddof 0), the coefficient of variation,
    the mean number of rejections and the runs with at least one. The no-rejection row also holds
    the paired difference of the coefficients of variation (without - with) and its interval,
    seeds resampled together. Empty without that ablation."""
    from skill_builder.store.layout import load_summaries

    def optimal_by_seed(runs: list[ContinualSummary]) -> dict[int, ContinualSummary]:
        return {s.seed: s for s in runs if s.rule == "optimal" and metrics._same(s.threshold, threshold)}

    without = optimal_by_seed(load_summaries(Path(store) / ABLATIONS_DIR / "rejection-false"))
    with_ = optimal_by_seed(summaries)
    seeds = sorted(set(without) & set(with_))
    if not seeds:
        return pd.DataFrame()
    totals = {
        name: np.array([float(runs[k].totals.env_steps) for k in seeds])
        for name, runs in (("default", with_), ("rejection-false", without))
    }
    diff = metrics.paired_interval(
        totals["default"],
        totals["rejection-false"],
        lambda w, wo: metrics.coefficient_of_variation(wo) - metrics.coefficient_of_variation(w),
        reps,
    )
    rows = []
    for name, runs in (("default", with_), ("rejection-false", without)):
        x = totals[name]
        lo, hi = metrics.interval(x, "mean", reps)
        rejections = [int(runs[k].totals.rejections) for k in seeds]
        row = dict(
            setting=name,
            seeds=len(x),
            total_mean=float(x.mean()),
            total_lo=lo,
            total_hi=hi,
            total_std=float(np.std(x)),
            cv=metrics.coefficient_of_variation(x),
            rejections=float(np.mean(rejections)),
            runs_with_rejection=sum(r > 0 for r in rejections),
        )
        if name == "rejection-false":
            row.update(cv_diff=diff[0], cv_diff_lo=diff[1], cv_diff_hi=diff[2])
        rows.append(row)
    return pd.DataFrame(rows)


def ablation_markdown(table: pd.DataFrame) -> str:
    """The ablation table with each estimate's interval, settings by their labels."""

    def ci(v: float, lo: float, hi: float) -> str:
        return "n/a" if not np.isfinite(v) else f"{v:.2f} [{lo:.2f}, {hi:.2f}]"

    rows = [
        {
            "setting": LABELS.get(r.setting, r.setting),
            "pairs": int(r.pairs),
            "reached 0.9 [95% CI]": ci(r.reached, r.reached_lo, r.reached_hi),
            "rejected": r.rejected,
            "capped": r.capped,
            "expected cost / scratch [95% CI]": ci(r.ratio, r.ratio_lo, r.ratio_hi),
            "minus default [95% CI]": "—" if r.setting == "default" else ci(r.diff, r.diff_lo, r.diff_hi),
            "jumpstart success": r.jumpstart,
        }
        for r in table.itertuples(index=False)
    ]
    return metrics.to_markdown(pd.DataFrame(rows))
