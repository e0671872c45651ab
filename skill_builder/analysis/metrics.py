"""Metrics over run records and continual summaries: frontiers, forward transfer, forgetting, tables.

Plain numpy/pandas (frontier_predicted also uses the planner in curriculum.py): no SB3, torch,
MuJoCo or Meta-World, so it runs on records and summaries copied from a cluster.

Spread conventions: every standard deviation here is the population one (ddof=0), so a single
sample has std 0 rather than NaN. Intervals are 95% percentile bootstrap intervals over seeds
(rliable's stratified bootstrap, drawn at once and seeded so a report is reproducible); one sample gives a
zero-width interval.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Sequence
from statistics import NormalDist
from typing import Any

import numpy as np
import pandas as pd

from skill_builder.env.tasks import SCRATCH
from skill_builder.errors import UserError
from skill_builder.plan.costs import cost_matrix, edge_costs
from skill_builder.plan.curriculum import RULES
from skill_builder.store.records import RunRecord
from skill_builder.store.summary import Attempt, ContinualSummary

log = logging.getLogger(__name__)

DEFAULT_RULES = RULES
FRONTIER_COLUMNS = ["rule", "threshold", "seed", "total"]
BOOTSTRAP_REPS = 2000
CONFIDENCE = 0.95
_TOL = 1e-9


def _same(a: float | None, b: float | None) -> bool:
    return a is not None and b is not None and abs(float(a) - float(b)) < _TOL


def _planned_total(costs: pd.DataFrame, rule: str, seed: int | None, tasks: list[str] | None) -> float:
    """The predicted cost of `rule`'s plan on `costs`; NaN (with a warning) if no plan exists."""
    from skill_builder.plan.curriculum import plan

    try:
        return float(plan(costs, rule, seed, tasks=tasks).predicted_cost)
    except UserError as ex:  # e.g. a task whose scratch runs never reached this threshold
        log.warning("no %s plan (seed %s): %s", rule, seed, " ".join(str(ex).split()))
        return float("nan")


def _seed_matrix(
    records: list[RunRecord], seed: int, tasks: list[str], threshold: float, pooled: pd.DataFrame, model: str
) -> pd.DataFrame:
    """Weights from the records of one seed; pairs that seed never ran take the pooled (all-seed) weight."""
    mine = [r for r in records if r.seed == seed]
    own = edge_costs(mine, tasks, model, threshold)
    _, counts = cost_matrix(mine, tasks, threshold=threshold)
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
    model: str = "expected",
) -> pd.DataFrame:
    """Predicted total cost of each rule's plan at each success threshold (columns rule, threshold,
    seed, total).

    At every threshold the weight matrix (cost ``model``, see costs.edge_costs) is rebuilt from
    the records' ``threshold_steps`` and each rule re-planned; ``total`` is the plan's
    ``predicted_cost``. Every rule is planned on the same matrices: one per *record* seed ``s``
    (the records with seed ``s``; a pair that seed never ran takes the pooled all-seed weight, a
    pair it ran but failed stays failed), so the spread comes from the training seeds. The random
    rules are planned with every plan seed in ``seeds`` on each of those matrices. ``censor``
    (the budget; ``paper`` model only): a task whose scratch runs never reached the threshold
    costs that many steps, as the continual learner plans it; without it such a plan is NaN.
    """
    if tasks is None:
        tasks = sorted({r.task for r in records} | {r.base for r in records if r.base != SCRATCH})
    tasks = list(tasks)
    record_seeds = sorted({r.seed for r in records}) or [0]
    rows: list[dict[str, Any]] = []
    for thr in thresholds:
        thr = float(thr)
        pooled = edge_costs(records, tasks, model, thr)
        for s in record_seeds:
            costs = pooled if len(record_seeds) == 1 else _seed_matrix(records, s, tasks, thr, pooled, model)
            if censor is not None:
                costs = costs.copy()
                costs.loc[SCRATCH] = costs.loc[SCRATCH].fillna(float(censor))
            for rule in rules:
                plan_seeds = list(seeds) if rule.startswith("random") else [None]
                for p in plan_seeds:
                    total = _planned_total(costs, rule, p, tasks)
                    # random rows are labelled by their plan seed, the others by the record seed
                    rows.append(dict(rule=rule, threshold=thr, seed=int(s if p is None else p), total=total))
    return pd.DataFrame(rows, columns=FRONTIER_COLUMNS)


def frontier_actual(summaries: list[ContinualSummary]) -> pd.DataFrame:
    """Measured total env steps of each continual run (columns rule, threshold, seed, total)."""
    rows = [
        dict(rule=s.rule, threshold=float(s.threshold), seed=int(s.seed), total=float(s.totals.env_steps))
        for s in summaries
    ]
    return pd.DataFrame(rows, columns=FRONTIER_COLUMNS)


def frontier_stats(df: pd.DataFrame, reps: int = BOOTSTRAP_REPS) -> pd.DataFrame:
    """Per rule and threshold: mean, std (ddof=0; 0 for one sample), n, and the 95% bootstrap
    interval of the mean (lo, hi) of the finite totals."""
    finite = df[np.isfinite(df["total"].astype(float))]
    rows = []
    for (rule, thr), x in finite.groupby(["rule", "threshold"], sort=True)["total"]:
        values = x.to_numpy(dtype=float)
        lo, hi = interval(values, reps=reps)
        rows.append(
            dict(rule=rule, threshold=thr, mean=values.mean(), std=float(np.std(values)), n=len(values), lo=lo, hi=hi)
        )
    stats = pd.DataFrame(rows, columns=["rule", "threshold", "mean", "std", "n", "lo", "hi"])
    stats["n"] = stats["n"].astype(int)
    return stats


# --------------------------------------------------------------------------- interval estimates


def _bootstrap(samples: tuple[np.ndarray, ...], stat: Any, reps: int, seed: int) -> tuple[float, float]:
    """The 95% percentile interval of `stat` over `reps` resamples of the 1-D `samples` (each
    resampled with replacement, independently of the others).

    It is rliable's stratified bootstrap (`get_interval_estimates`, one task, percentile method)
    drawn at once: rliable seeds numpy's global generator and draws, resample after resample,
    each sample's indices in turn; the same draws come from one call here, so `stat` gets every
    resample together, arrays (reps, n) in, estimates (reps,) out, instead of one Python call
    per resample (which made the bootstraps most of a report's time)."""
    sizes = np.array([len(x) for x in samples])
    highs = np.repeat(sizes, sizes)  # each draw's range: its sample's size
    draws = np.random.RandomState(seed).randint(0, np.broadcast_to(highs, (reps, len(highs))))
    cuts = np.cumsum(sizes)[:-1]
    resampled = [x[idx] for x, idx in zip(samples, np.split(draws, cuts, axis=1), strict=True)]
    estimates = np.asarray(stat(*resampled), dtype=float)
    alpha = (1.0 - CONFIDENCE) / 2
    lo, hi = np.percentile(estimates, [100 * alpha, 100 * (1.0 - alpha)])
    return float(lo), float(hi)


def _finite(values: Iterable[float]) -> np.ndarray:
    x = np.asarray([float(v) for v in values], dtype=float)
    return x[np.isfinite(x)]


def _iqm(x: np.ndarray) -> np.ndarray:
    """Interquartile mean along the last axis (rliable's `aggregate_iqm`: scipy's 25% trimmed mean)."""
    from scipy.stats import trim_mean

    return trim_mean(x, proportiontocut=0.25, axis=-1)


def interval(
    values: Iterable[float], stat: str = "mean", reps: int = BOOTSTRAP_REPS, seed: int = 0
) -> tuple[float, float]:
    """95% bootstrap interval of the mean (`stat="mean"`) or interquartile mean (`"iqm"`) of the
    finite `values`; (v, v) for one value, (NaN, NaN) for none."""
    x = _finite(values)
    if len(x) <= 1 or (x == x[0]).all():  # every resample of equal values is that value
        v = float(x[0]) if len(x) else float("nan")
        return v, v
    return _bootstrap((x,), _iqm if stat == "iqm" else (lambda s: s.mean(axis=-1)), reps, seed)


def iqm(values: Iterable[float]) -> float:
    """Interquartile mean (rliable's: the mean of the middle 50%) of the finite values."""
    x = _finite(values)
    return float(_iqm(x)) if len(x) else float("nan")


def ratio_of_means(
    a: Iterable[float], b: Iterable[float], reps: int = BOOTSTRAP_REPS, seed: int = 0
) -> tuple[float, float, float]:
    """mean(a) / mean(b) with a 95% interval, a and b resampled independently (different runs)."""
    x, y = _finite(a), _finite(b)
    if not len(x) or not len(y) or not y.mean():
        return (float("nan"),) * 3
    point = float(x.mean() / y.mean())
    if len(x) == 1 and len(y) == 1:
        return point, point, point
    lo, hi = _bootstrap((x, y), lambda s, t: s.mean(axis=-1) / t.mean(axis=-1), reps, seed)
    return point, lo, hi


def paired_interval(
    a: Sequence[float], b: Sequence[float], func: Any, reps: int = BOOTSTRAP_REPS, seed: int = 0
) -> tuple[float, float, float]:
    """func(a, b) with a 95% interval, the pairs (a[i], b[i]) resampled together (runs of the same
    seeds). `func` reduces the last axis: it gets (n,) arrays for the point and (reps, n) arrays
    of matching resampled values for the interval."""
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if len(x) != len(y) or not len(x):
        return (float("nan"),) * 3
    point = float(func(x, y))
    if len(x) == 1:
        return point, point, point
    lo, hi = _bootstrap((np.arange(len(x)),), lambda rows: func(x[rows], y[rows]), reps, seed)
    return point, lo, hi


def paired_ratio_of_means(
    a: dict[Any, float], b: dict[Any, float], reps: int = BOOTSTRAP_REPS, seed: int = 0
) -> tuple[float, float, float, int]:
    """mean(a) / mean(b) over the keys (seeds) both have, the pairs resampled together, with a
    95% interval and the number of pairs: continual runs of one seed share their scratch runs
    (each rule's scratch attempts reuse the same recorded runs), so pairing by seed takes that
    shared noise out of the comparison. NaN with fewer than two pairs."""
    keys = sorted(set(a) & set(b))
    x = np.array([float(a[k]) for k in keys])
    y = np.array([float(b[k]) for k in keys])
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if len(x) < 2 or not y.mean():
        return float("nan"), float("nan"), float("nan"), len(x)
    point, lo, hi = paired_interval(x, y, lambda u, v: u.mean(axis=-1) / v.mean(axis=-1), reps, seed)
    return point, lo, hi, len(x)


def detectable_difference(
    values: Iterable[float], n: int | None = None, power: float = 0.8, alpha: float = 0.05
) -> float:
    """The smallest true shift of the mean of `values` that a study of `n` of them (default: as
    many as there are) detects with `power` at two-sided level `alpha`: (z_{1-alpha/2} + z_power)
    x sd / sqrt(n), a normal approximation from their spread. NaN with fewer than two values."""
    x = _finite(values)
    if len(x) < 2:
        return float("nan")
    z = NormalDist().inv_cdf(1 - alpha / 2) + NormalDist().inv_cdf(power)
    return float(z * np.std(x, ddof=1) / np.sqrt(n if n is not None else len(x)))


def detectable_ratio(
    a: dict[Any, float], b: dict[Any, float], power: float = 0.8, alpha: float = 0.05, seeds: int | None = None
) -> tuple[float, int]:
    """The largest true ratio mean(a) / mean(b) below 1 that a paired comparison of `seeds` seeds
    (default: as many as `a` and `b` share) detects with `power` at two-sided level `alpha`: 1 -
    detectable_difference(a - b) / mean(b). With it, the number of pairs the spread was measured
    on; NaN with fewer than two."""
    keys = sorted(set(a) & set(b))
    x, y = np.array([float(a[k]) for k in keys]), np.array([float(b[k]) for k in keys])
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if len(x) < 2 or not y.mean():
        return float("nan"), len(x)
    return 1 - detectable_difference(x - y, seeds, power, alpha) / float(y.mean()), len(x)


def coefficient_of_variation(values: np.ndarray) -> Any:
    """Standard deviation (ddof 0) over mean, along the last axis."""
    return np.std(values, axis=-1) / np.mean(values, axis=-1)


def probability_fewer(
    a: Iterable[float], b: Iterable[float], reps: int = BOOTSTRAP_REPS, seed: int = 0
) -> tuple[float, float, float]:
    """P(a run of `a` needs fewer env steps than a run of `b`), ties counting half (rliable's
    probability of improvement of b over a, where more steps is worse), with a 95% interval."""
    x, y = _finite(a), _finite(b)
    if not len(x) or not len(y):
        return (float("nan"),) * 3
    point = float(_improvement(y, x))
    if len(x) == 1 and len(y) == 1:
        return point, point, point
    lo, hi = _bootstrap((y, x), _improvement, reps, seed)
    return point, lo, hi


def _improvement(x: np.ndarray, y: np.ndarray) -> Any:
    """rliable's `probability_of_improvement` of `x` over `y` along the last axis: the Mann-Whitney
    U of x over n_x n_y (pairs with x > y, ties counting half)."""
    pairs = x[..., :, None] - y[..., None, :]
    return ((pairs > 0).sum(axis=(-2, -1)) + 0.5 * (pairs == 0).sum(axis=(-2, -1))) / (x.shape[-1] * y.shape[-1])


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


def forward_transfer(
    transfer_curve: pd.DataFrame, scratch_curve: pd.DataFrame | Sequence[pd.DataFrame], budget: float
) -> float:
    """Forward transfer as in Continual World (Wołczyk et al. 2021):
    FT = (AUC_transfer - AUC_scratch) / (1 - AUC_scratch).

    AUC is the area under success rate vs env steps over [0, budget] divided by budget (in [0, 1]);
    given several scratch curves (one per seed), AUC_scratch is their mean.
    Each curve is linear between its rows, 0 before its first row and held at its last value after
    its last row (a run that stopped at the threshold keeps its final success rate). FT is 1 for a
    transfer that succeeds from the start, 0 for no gain, negative when the transfer learns slower.
    Returns 0.0 if AUC_scratch is 1 (nothing to gain)."""
    if budget <= 0:
        raise ValueError(f"budget must be > 0, got {budget}")
    scratch = [scratch_curve] if isinstance(scratch_curve, pd.DataFrame) else list(scratch_curve)
    if not scratch:
        raise ValueError("forward_transfer needs at least one scratch curve")
    auc_t = success_auc(transfer_curve, budget)
    auc_s = float(np.mean([success_auc(c, budget) for c in scratch]))
    if auc_s >= 1.0 - 1e-12:
        return 0.0
    return (auc_t - auc_s) / (1.0 - auc_s)


def _num(v: Any) -> float:
    return float("nan") if v is None else float(v)


def forgetting(summary: ContinualSummary) -> pd.DataFrame:
    """Per task of a continual summary: success when stored, at the end, and forgetting = the drop."""
    per_task = summary.per_task
    order = [t for t in summary.tasks if t in per_task] + [t for t in per_task if t not in summary.tasks]
    rows = []
    for task in order:
        info = per_task[task]
        stored, end = _num(info.success_when_stored), _num(info.success_at_end)
        rows.append(
            dict(task=task, base=info.base, success_when_stored=stored, success_at_end=end, forgetting=stored - end)
        )
    return pd.DataFrame(rows, columns=["task", "base", "success_when_stored", "success_at_end", "forgetting"])


SUMMARY_COLUMNS = [
    "rule",
    "total_mean",
    "total_std",
    "n_seeds",
    "incomplete",
    "total_mean_lo",
    "total_mean_hi",
    "total_iqm",
    "total_iqm_lo",
    "total_iqm_hi",
    "ratio_to_scratch",
    "ratio_lo",
    "ratio_hi",
    "ratio_paired",
    "ratio_paired_lo",
    "ratio_paired_hi",
    "p_fewer_than_scratch",
    "p_fewer_lo",
    "p_fewer_hi",
    "predicted_mean",
    "actual_over_predicted",
    "aop_lo",
    "aop_hi",
    "rejections_mean",
    "wall_time_mean",
]


def summary_table(
    summaries: list[ContinualSummary], threshold: float | None = 0.9, reps: int = BOOTSTRAP_REPS, seed: int = 0
) -> pd.DataFrame:
    """One row per rule over the continual runs at `threshold` (None: all runs), with 95%
    bootstrap intervals over seeds (`*_lo`, `*_hi`): the total env steps (mean, std with ddof 0,
    number of seeds, IQM); the ratio of the mean total to the scratch rule's (the two resampled
    independently; NaN without scratch runs); the probability that a run of the rule needs fewer
    env steps than a scratch run (ties half); the mean predicted total and the mean over runs of
    actual / predicted (each run against its own plan's prediction); mean rejections and wall time;
    `incomplete`: the runs that never learned every task (`all_reached` false), whose totals are
    in the means all the same (they are what the rule paid)."""
    chosen = [s for s in summaries if threshold is None or _same(s.threshold, threshold)]
    rows = []
    for s in chosen:
        totals = s.totals
        rows.append(
            dict(
                rule=s.rule,
                seed=s.seed,
                total=_num(totals.env_steps),
                predicted=_num(totals.predicted),
                rejections=_num(totals.rejections),
                wall_time=_num(totals.wall_time),
                incomplete=totals.all_reached is False,
            )
        )
    columns = ["rule", "seed", "total", "predicted", "rejections", "wall_time", "incomplete"]
    frame = pd.DataFrame(rows, columns=columns)
    if frame.empty:
        return pd.DataFrame(columns=SUMMARY_COLUMNS)
    scratch = frame.loc[frame.rule == "scratch", "total"].to_numpy(dtype=float)
    scratch_by_seed = _by_seed(frame[frame.rule == "scratch"])
    out = []
    for rule, g in frame.groupby("rule", sort=False):
        total = g["total"].to_numpy(dtype=float)
        finite = total[np.isfinite(total)]
        predicted = g["predicted"].to_numpy(dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            aop = np.where(predicted > 0, total / predicted, np.nan)
        row: dict[str, Any] = dict(
            rule=rule,
            total_mean=float(finite.mean()) if len(finite) else np.nan,
            total_std=float(np.std(finite, ddof=0)) if len(finite) else np.nan,
            n_seeds=len(g),
            incomplete=int(g["incomplete"].sum()),
            total_iqm=iqm(total),
            predicted_mean=float(np.nanmean(predicted)) if np.isfinite(predicted).any() else np.nan,
            actual_over_predicted=float(np.nanmean(aop)) if np.isfinite(aop).any() else np.nan,
            rejections_mean=g["rejections"].mean(),
            wall_time_mean=g["wall_time"].mean(),
        )
        row["total_mean_lo"], row["total_mean_hi"] = interval(total, "mean", reps, seed)
        row["total_iqm_lo"], row["total_iqm_hi"] = interval(total, "iqm", reps, seed)
        row["aop_lo"], row["aop_hi"] = interval(aop, "mean", reps, seed)
        if rule == "scratch":
            row["ratio_to_scratch"] = row["ratio_lo"] = row["ratio_hi"] = 1.0 if len(finite) else np.nan
            row["ratio_paired"] = row["ratio_paired_lo"] = row["ratio_paired_hi"] = row["ratio_to_scratch"]
            row["p_fewer_than_scratch"] = row["p_fewer_lo"] = row["p_fewer_hi"] = np.nan
        else:
            row["ratio_to_scratch"], row["ratio_lo"], row["ratio_hi"] = ratio_of_means(total, scratch, reps, seed)
            paired = paired_ratio_of_means(_by_seed(g), scratch_by_seed, reps, seed)
            row["ratio_paired"], row["ratio_paired_lo"], row["ratio_paired_hi"] = paired[:3]
            row["p_fewer_than_scratch"], row["p_fewer_lo"], row["p_fewer_hi"] = probability_fewer(
                total, scratch, reps, seed
            )
        out.append(row)
    table = pd.DataFrame(out).set_index("rule")
    known = [r for r in DEFAULT_RULES if r in table.index]
    table = table.reindex(known + [r for r in table.index if r not in known])
    table["n_seeds"] = table["n_seeds"].astype(int)
    table["incomplete"] = table["incomplete"].astype(int)
    return table.rename_axis("rule").reset_index()[SUMMARY_COLUMNS]


def totals_by_seed(seeds: Sequence[Any], totals: Sequence[float]) -> dict[Any, float]:
    """Total per seed of one rule's runs, for pairing by seed (a seed run twice keeps neither)."""
    seeds = list(seeds)
    return {k: float(t) for k, t in zip(seeds, totals, strict=True) if k is not None and seeds.count(k) == 1}


def _by_seed(runs: pd.DataFrame) -> dict[Any, float]:
    return totals_by_seed(runs["seed"].tolist(), runs["total"].tolist())


def _steps(v: float) -> str:
    return "n/a" if not np.isfinite(v) else f"{v:,.0f}"


def _ci(point: float, lo: float, hi: float, fmt: Any) -> str:
    if not np.isfinite(point):
        return "n/a"
    return f"{fmt(point)} [{fmt(lo)}, {fmt(hi)}]"


def summary_markdown(table: pd.DataFrame, labels: dict[str, str] | None = None) -> str:
    """The summary table as a compact markdown table: each estimate with its 95% interval."""
    labels = labels or {}

    def ratio(v: float) -> str:
        return f"{v:.2f}"

    def seeds(r: Any) -> str:
        missing = int(getattr(r, "incomplete", 0) or 0)
        return f"{int(r.n_seeds)} ({missing} never learned every task)" if missing else str(int(r.n_seeds))

    def identity(r: Any, text: str) -> str:  # the scratch rule against itself, or its own scratch runs
        return f"{text} (identity)" if r.rule == "scratch" else text

    rows = [
        {
            "rule": labels.get(r.rule, r.rule),
            "seeds": seeds(r),
            "total, mean [95% CI]": _ci(r.total_mean, r.total_mean_lo, r.total_mean_hi, _steps),
            "total, IQM [95% CI]": _ci(r.total_iqm, r.total_iqm_lo, r.total_iqm_hi, _steps),
            "/ scratch [95% CI]": identity(r, _ci(r.ratio_to_scratch, r.ratio_lo, r.ratio_hi, ratio)),
            "/ scratch, paired by seed [95% CI]": identity(
                r, _ci(r.ratio_paired, r.ratio_paired_lo, r.ratio_paired_hi, ratio)
            ),
            "P(fewer steps than scratch) [95% CI]": _ci(r.p_fewer_than_scratch, r.p_fewer_lo, r.p_fewer_hi, ratio),
            "predicted": _steps(r.predicted_mean),
            "actual / predicted [95% CI]": identity(r, _ci(r.actual_over_predicted, r.aop_lo, r.aop_hi, ratio)),
            "rejections": r.rejections_mean,
        }
        for r in table.itertuples(index=False)
    ]
    return to_markdown(pd.DataFrame(rows))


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


ATTEMPT_KINDS = (
    "transfer reached",
    "transfer rejected",
    "transfer capped",
    "transfer budget",
    "scratch reached",
    "scratch budget",
)


def attempt_kind(attempt: Attempt) -> str:
    """An attempt of a continual run as the steps breakdown names it: `transfer` or `scratch`
    and its outcome (`success` shown as `reached`)."""
    source = "scratch" if attempt.base == SCRATCH else "transfer"
    outcome = "reached" if attempt.outcome == "success" else attempt.outcome
    return f"{source} {outcome}"


def steps_breakdown(summaries: list[ContinualSummary], threshold: float | None = 0.9) -> pd.DataFrame:
    """Where each rule's env steps went: per rule the mean over its runs of the env steps (and
    the mean number) of attempts of each kind (ATTEMPT_KINDS, then any other), and the mean total."""
    rows = []
    for s in summaries:
        if threshold is not None and not _same(s.threshold, threshold):
            continue
        for info in s.per_task.values():
            for a in info.attempts:
                rows.append(dict(rule=s.rule, seed=s.seed, kind=attempt_kind(a), steps=float(a.env_steps)))
    if not rows:
        return pd.DataFrame(columns=["rule", "runs", "total"])
    frame = pd.DataFrame(rows)
    runs = frame.groupby("rule")["seed"].nunique()
    steps = frame.pivot_table(index="rule", columns="kind", values="steps", aggfunc="sum", fill_value=0.0)
    count = frame.pivot_table(index="rule", columns="kind", values="steps", aggfunc="count", fill_value=0)
    kinds = [k for k in ATTEMPT_KINDS if k in steps.columns] + [k for k in steps.columns if k not in ATTEMPT_KINDS]
    out = pd.DataFrame({"rule": steps.index, "runs": runs.reindex(steps.index).to_numpy()})
    for k in kinds:
        out[f"{k} steps"] = (steps[k] / runs).round().astype(int).to_numpy()
        out[f"{k} n"] = (count[k] / runs).to_numpy()
    out["total"] = (steps[kinds].sum(axis=1) / runs).round().astype(int).to_numpy()
    order = [r for r in DEFAULT_RULES if r in set(out.rule)] + [r for r in out.rule if r not in DEFAULT_RULES]
    return out.set_index("rule").loc[order].reset_index()
