"""The paper's claims, one row each, checked against a store's records: reproduced, not
reproduced or not testable, with the numbers and the reason. Plain numpy/pandas.

A claim counts as reproduced only when its 95% interval over seeds (or pairs) is on the
claimed side; an interval that straddles the line is "not reproduced" with the reason that no
difference is detectable at this number of seeds.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from skill_builder.analysis import metrics
from skill_builder.store.summary import ContinualSummary

REPRODUCED, NOT_REPRODUCED, NOT_TESTABLE = "reproduced", "not reproduced", "not testable"
PREDICTION_TOLERANCE = 0.15  # the optimal total within 15% of its prediction
FORGETTING_TOLERANCE = 0.05  # mean drop in success rate between storing and the end


@dataclass
class Evidence:
    """What the claims are checked on; any part may be missing (empty or None)."""

    threshold: float
    summaries: list[ContinualSummary] = field(default_factory=list)
    predicted: pd.DataFrame | None = None  # metrics.frontier_stats of the predicted totals
    table: pd.DataFrame | None = None  # metrics.summary_table
    ablations: pd.DataFrame | None = None  # ablations.ablation_table
    rejection: pd.DataFrame | None = None  # ablations.rejection_table
    forgetting: pd.DataFrame | None = None  # metrics.forgetting rows of every run
    reps: int = metrics.BOOTSTRAP_REPS
    planned_ratio: float | None = None  # optimal / scratch of the plans on the pooled matrix


def _runs(ev: Evidence, rule: str) -> list[ContinualSummary]:
    return [s for s in ev.summaries if s.rule == rule and metrics._same(s.threshold, ev.threshold)]


def _totals(ev: Evidence, rule: str) -> np.ndarray:
    return np.array([float(s.totals.env_steps) for s in _runs(ev, rule)], dtype=float)


def _totals_by_seed(ev: Evidence, rule: str) -> dict[Any, float]:
    runs = _runs(ev, rule)
    return metrics.totals_by_seed([s.seed for s in runs], [s.totals.env_steps for s in runs])


def _ci(v: float, lo: float, hi: float) -> str:
    return f"{v:.2f} [{lo:.2f}, {hi:.2f}]"


def _side(lo: float, hi: float, line: float, claimed_below: bool) -> str:
    """reproduced if the interval lies on the claimed side of `line`, else not reproduced."""
    return REPRODUCED if (hi < line if claimed_below else lo > line) else NOT_REPRODUCED


def _why(lo: float, hi: float, line: float, claimed_below: bool, n: str) -> str:
    if lo <= line <= hi:
        return f"the interval contains {line:g}: no difference detectable with {n}"
    wrong = lo > line if claimed_below else hi < line
    return "the interval lies on the other side" if wrong else ""


def _ratio_row(ev: Evidence, claim: str, a: str, b: str) -> dict[str, str]:
    """`a` needs fewer env steps than `b` (ratio of mean totals below 1)."""
    x, y = _totals(ev, a), _totals(ev, b)
    if not len(x) or not len(y):
        return dict(claim=claim, measured=f"no continual runs of {a} and {b}", verdict=NOT_TESTABLE, reason="")
    r, lo, hi = metrics.ratio_of_means(x, y, ev.reps)
    p, plo, phi = metrics.probability_fewer(x, y, ev.reps)
    n = f"{len(x)} and {len(y)} seeds"
    measured = f"{a} / {b} total = {_ci(r, lo, hi)}; P({a} fewer) = {_ci(p, plo, phi)} ({n})"
    pr, plo_, phi_, pairs = metrics.paired_ratio_of_means(_totals_by_seed(ev, a), _totals_by_seed(ev, b), ev.reps)
    if pairs >= 2 and np.isfinite(pr):
        # the verdict takes the paired interval: runs of one seed share their scratch runs
        n = f"{pairs} seeds, paired"
        measured += f"; paired by seed {_ci(pr, plo_, phi_)} ({n})"
        mde, _ = metrics.detectable_ratio(_totals_by_seed(ev, a), _totals_by_seed(ev, b))
        measured += f"; detectable at 80% power: a ratio of {mde:.2f} or below"
        lo, hi = plo_, phi_
    return dict(claim=claim, measured=measured, verdict=_side(lo, hi, 1.0, True), reason=_why(lo, hi, 1.0, True, n))


def _frontier_row(ev: Evidence) -> dict[str, str]:
    claim = "Predicted from the matrix, the optimal curriculum beats scratch at every threshold 0.80-0.95"
    pred = ev.predicted
    if pred is None or pred.empty or not {"optimal", "scratch"} <= set(pred["rule"]):
        return dict(claim=claim, measured="no matrix", verdict=NOT_TESTABLE, reason="")
    means = pred.pivot(index="threshold", columns="rule", values="mean")
    ratios = (means["optimal"] / means["scratch"]).dropna()
    listed = ", ".join(f"{t:g}: {v:.2f}" for t, v in ratios.items())
    ok = bool((ratios < 1).all())
    if ev.planned_ratio is not None:
        listed += f" (per-seed matrices); {ev.planned_ratio:.2f} at {ev.threshold:g} on the pooled matrix"
    return dict(
        claim=claim,
        measured=f"predicted optimal / scratch {listed}",
        verdict=REPRODUCED if ok else NOT_REPRODUCED,
        reason="" if ok else "predicted no saving at " + ", ".join(f"{t:g}" for t, v in ratios.items() if v >= 1),
    )


def in_sample(summary: ContinualSummary) -> bool:
    """A continual run whose transfers replay the matrix's own runs: its seed is one of the matrix's
    base seeds (same base seed, transfer seed and settings: identical runs)."""
    seeds = (summary.config or {}).get("matrix_seeds") or []
    return summary.rule != "scratch" and summary.seed in seeds


def _actual_over_predicted(runs: list[ContinualSummary]) -> list[float]:
    """Each run's total over its plan's prediction (runs without one left out)."""
    return [s.totals.env_steps / s.totals.predicted for s in runs if s.totals.predicted]


def _aop(runs: list[ContinualSummary], reps: int) -> str:
    values = _actual_over_predicted(runs)
    if not values:
        return "none"
    lo, hi = metrics.interval(values, reps=reps)
    return f"{_ci(float(np.mean(values)), lo, hi)} ({len(values)} seeds)"


def _prediction_row(ev: Evidence) -> dict[str, str]:
    claim = (
        f"(This project's goal, not the paper's) the optimal curriculum's actual total is within "
        f"{PREDICTION_TOLERANCE:.0%} of its prediction, on seeds the matrix has not seen"
    )
    t = ev.table
    if t is None or t.empty or "optimal" not in set(t["rule"]):
        return dict(claim=claim, measured="no optimal continual runs", verdict=NOT_TESTABLE, reason="")
    r = t.set_index("rule").loc["optimal"]
    v, lo, hi = float(r["actual_over_predicted"]), float(r["aop_lo"]), float(r["aop_hi"])
    runs = _runs(ev, "optimal")
    seen, new = [s for s in runs if in_sample(s)], [s for s in runs if not in_sample(s)]
    measured = (
        f"actual / predicted = {_ci(v, lo, hi)} ({int(r['n_seeds'])} seeds): in-sample (replaying the "
        f"matrix's transfers) {_aop(seen, ev.reps)}, new seeds {_aop(new, ev.reps)}"
    )
    if new:
        values = _actual_over_predicted(new)
        v = float(np.mean(values)) if values else v
    ok = abs(v - 1) <= PREDICTION_TOLERANCE
    return dict(
        claim=claim,
        measured=measured,
        verdict=REPRODUCED if ok else NOT_REPRODUCED,
        reason="" if ok else f"the mean {'on new seeds ' if new else ''}is {abs(v - 1):.0%} off",
    )


def _ablation_row(ev: Evidence, claim: str, setting: str) -> dict[str, str]:
    t = ev.ablations
    if t is None or t.empty or setting not in set(t["setting"]):
        return dict(claim=claim, measured=f"no `{setting}` ablation", verdict=NOT_TESTABLE, reason="")
    r = t.set_index("setting").loc[setting]
    d = t.set_index("setting").loc["default"]
    n = f"{int(r['pairs'])} pairs, one seed each"
    return dict(
        claim=claim,
        measured=(
            f"expected cost / scratch {r['ratio']:.2f} vs default {d['ratio']:.2f}; difference "
            f"{_ci(r['diff'], r['diff_lo'], r['diff_hi'])}; reached 0.9 {r['reached']:.2f} vs {d['reached']:.2f} ({n})"
        ),
        verdict=_side(r["diff_lo"], r["diff_hi"], 0.0, False),
        reason=_why(r["diff_lo"], r["diff_hi"], 0.0, False, n),
    )


def _variance_row(ev: Evidence) -> dict[str, str]:
    claim = 'Rejection makes continual runs "exhibit very low variance"'
    t = ev.rejection
    if t is None or t.empty or len(t) < 2:
        return dict(claim=claim, measured="no `rejection-false` ablation", verdict=NOT_TESTABLE, reason="")
    rows = t.set_index("setting")
    w, wo = rows.loc["default"], rows.loc["rejection-false"]
    n = int(wo["seeds"])
    measured = (
        f"coefficient of variation of the optimal total {w['cv']:.2f} with rejection, {wo['cv']:.2f} without; "
        f"difference {_ci(wo['cv_diff'], wo['cv_diff_lo'], wo['cv_diff_hi'])} ({n} seeds, paired); "
        f"{int(w['runs_with_rejection'])} of {n} runs rejected a transfer"
    )
    if int(w["runs_with_rejection"]) == 0:
        reason = "no transfer was rejected in these seeds, so the runs with and without the check are the same runs"
        return dict(claim=claim, measured=measured, verdict=NOT_TESTABLE, reason=reason)
    return dict(
        claim=claim,
        measured=measured,
        verdict=REPRODUCED if wo["cv_diff_lo"] > 0 else NOT_REPRODUCED,
        reason="reproduced if the interval of the paired difference (without - with) lies above 0",
    )


def _forgetting_row(ev: Evidence) -> dict[str, str]:
    claim = "Nothing is forgotten: every stored skill keeps its success rate"
    f = ev.forgetting
    if f is None or f.empty:
        return dict(claim=claim, measured="no continual runs", verdict=NOT_TESTABLE, reason="")
    drop = pd.to_numeric(f["forgetting"], errors="coerce").dropna()
    if not len(drop):
        return dict(claim=claim, measured="no re-evaluated skills", verdict=NOT_TESTABLE, reason="")
    lo, hi = metrics.interval(drop, "mean", ev.reps)
    return dict(
        claim=claim,
        measured=f"mean forgetting {_ci(float(drop.mean()), lo, hi)}, worst {drop.max():+.2f} over {len(drop)} skills",
        verdict=REPRODUCED if hi <= FORGETTING_TOLERANCE else NOT_REPRODUCED,
        reason=(
            f"reproduced if the interval's upper end is at most {FORGETTING_TOLERANCE:g}: skills are stored, never "
            "overwritten, and each is re-evaluated on its own episodes (single skills differ by re-evaluation noise)"
        ),
    )


def claims_table(ev: Evidence) -> pd.DataFrame:
    """One row per claim: claim, measured, verdict, reason."""
    rows = [
        _ratio_row(
            ev,
            "The optimal curriculum needs fewer env steps than learning every task from scratch",
            "optimal",
            "scratch",
        ),
        _ratio_row(ev, "The optimal curriculum needs fewer env steps than a random one", "optimal", "random"),
        _ratio_row(
            ev, "The curriculum matters: the optimal one needs fewer env steps than the pessimal", "optimal", "pessimal"
        ),
        _frontier_row(ev),
        _prediction_row(ev),
        _ablation_row(ev, 'The value warm-up "was necessary to perform transfer effectively with PPO"', "warmup-false"),
        _ablation_row(ev, "A fresh critic fitted in the warm-up beats keeping the base's critic", "value_init-base"),
        _variance_row(ev),
        _forgetting_row(ev),
    ]
    return pd.DataFrame(rows, columns=["claim", "measured", "verdict", "reason"])
