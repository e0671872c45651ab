"""Every figure and the summary table of a store, rebuilt from its records alone.

Reads ``runs/*/seed<k>/`` (the matrix runs) and ``continual/*/seed<k>/summary.json`` (folders
moved aside as ``seed<k>.replaced-<time>`` are skipped); writes PNGs, CSVs and ``summary.md``
into one folder. No SB3 or MuJoCo is imported.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from skill_builder.analysis import ablations, end_to_end, figures, metrics
from skill_builder.analysis.claims import Evidence, claims_table, in_sample
from skill_builder.env.tasks import SCRATCH
from skill_builder.errors import UserError
from skill_builder.plan.costs import (
    cap_savings,
    check_cost_model,
    cost_matrix,
    edge_costs,
    pair_table,
    probability_matrix,
    ratio_matrix,
    sample,
    scratch_costs,
    write_matrix,
    write_pairs,
)
from skill_builder.plan.curriculum import RULES, plan
from skill_builder.store.files import write_atomic
from skill_builder.store.layout import load_summaries, scratch_dirs
from skill_builder.store.records import load_records, read_curve
from skill_builder.store.summary import ContinualSummary

log = logging.getLogger(__name__)
CAP_FACTORS = (1.0, 2.0)


def store_label(store: Path) -> str:
    """The store as summary.md names it: relative to the project root, else its folder name (a
    committed report never carries a machine's absolute path)."""
    from skill_builder.config import PROJECT_ROOT

    try:
        return str(Path(store).resolve().relative_to(PROJECT_ROOT))
    except ValueError:
        return Path(store).name


def _scratch_curves(store: Path, task: str) -> list[pd.DataFrame]:
    """The curve of every scratch seed of `task`, in seed order."""
    return [read_curve(d) for d in scratch_dirs(store, task, "curve.csv")]


def scratch_table(records: list[Any], tasks: list[str], threshold: float) -> pd.DataFrame:
    """Per task: env steps to `threshold` of every scratch seed (empty if not reached), how many
    reached it, and the scratch cost by its one definition (plan.costs.scratch_costs: the
    censored mean, a seed that never reached it counting the steps it spent) with its std."""
    scratch = [r for r in records if r.base == SCRATCH]
    costs = scratch_costs(scratch, tasks, threshold)
    rows = []
    for task in tasks:
        runs = sorted((r for r in scratch if r.task == task), key=lambda r: r.seed)
        samples = [sample(r, threshold) for r in runs]
        reached = [int(s.steps) if s and s.reached else None for s in samples]
        steps = {f"seed {r.seed}": v for r, v in zip(runs, reached, strict=True)}
        spent = [s.steps for s in samples if s is not None]
        rows.append(
            {
                "task": task,
                **steps,
                "mean": float(costs[task]),
                "std": float(np.std(spent)) if spent else np.nan,
                "reached": f"{sum(v is not None for v in reached)}/{len(runs)}",
            }
        )
    return pd.DataFrame(rows)


def _pair_curves(store: Path, target: str, seed: int = 0) -> dict[str, pd.DataFrame]:
    """Seed-`seed` curves of every run into `target`, scratch first."""
    dirs = sorted(
        store.glob(f"runs/*__{target}/seed{seed}/curve.csv"), key=lambda p: not p.parts[-3].startswith(SCRATCH)
    )
    return {p.parts[-3].split("__")[0]: read_curve(p.parent) for p in dirs}


def forward_transfer_table(store: Path, summaries: list[ContinualSummary], budget: float) -> pd.DataFrame:
    """Forward transfer of each successful transfer attempt of the continual runs, against the
    mean over every from-scratch seed of its target (0 for tasks learned from scratch)."""
    rows = []
    scratch_of: dict[str, list[pd.DataFrame]] = {}  # every run of a study shares its scratch seeds
    for s in summaries:
        for task, info in s.per_task.items():
            ok = [a for a in info.attempts if a.outcome == "success"]
            if not ok:
                continue
            attempt = ok[-1]
            ft = 0.0
            if task not in scratch_of:
                scratch_of[task] = _scratch_curves(store, task)
            scratch = scratch_of[task]
            if attempt.base != SCRATCH and scratch:
                curve = read_curve(Path(s.folder) / attempt.run_dir)
                ft = metrics.forward_transfer(curve, scratch, budget)
            rows.append({"rule": s.rule, "seed": s.seed, "task": task, "base": attempt.base, "ft": ft})
    return pd.DataFrame(rows, columns=["rule", "seed", "task", "base", "ft"])


def _heatmap_title(model: str) -> str:
    """The heatmap's title for cost model `model`."""
    if model == "expected":
        return "Expected cost / scratch, E[base→target] / E[scratch→target]"
    return "Transfer cost ratio A = C[base→target] / C[scratch→target]"


@dataclass
class _Report:
    """What build_report's sections share: its arguments, the summary.md lines and the files written."""

    store: Path
    out: Path
    tasks: list[str]
    thresholds: list[float]
    threshold: float
    budget: float
    cost_model: str
    reps: int
    md: list[str] = field(default_factory=list)
    written: dict[str, Path] = field(default_factory=dict)


def build_report(
    store: Path,
    out: Path,
    tasks: list[str],
    thresholds: list[float],
    threshold: float,
    budget: float,
    cost_model: str = "expected",
    reps: int = metrics.BOOTSTRAP_REPS,
) -> dict[str, Path]:
    """Write every figure and summary.md for `store` into `out`; return what was written.
    `cost_model` prices the edges the curricula are planned on (see costs.edge_costs); `reps`
    is the number of bootstrap resamples behind every interval."""
    check_cost_model(cost_model)
    store, out = Path(store), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    records, problems = load_records(store)
    summaries = load_summaries(store)
    if not records and not summaries:
        raise UserError(f"no run records or continual summaries in {store}; nothing to report")
    r = _Report(store, out, tasks, thresholds, threshold, budget, cost_model, reps)
    r.md += _header_md(r)
    plans: dict[str, Any] = {}
    planned_ratio, weights, pred_stats = None, None, None
    if records:
        weights = _matrix_sections(r, records)
        _cap_section(r, records)
        plans, planned_ratio = _tree_section(r, weights)
        pred_stats = _predicted_frontier(r, records)
        _curve_figures(r)
    act_stats, table, forgetting = None, None, None
    if summaries:
        act_stats, table = _continual_tables(r, summaries)
        _end_to_end_section(r, summaries)
        _forward_transfer_section(r, summaries)
        forgetting = _forgetting_section(r, summaries)
        _continual_figures(r, summaries)
        _prediction_figure(r, summaries)
    if pred_stats is not None or act_stats is not None:
        r.written["frontier"] = figures.plot_frontier(pred_stats, act_stats, out / "frontier.png")
    if weights is not None and plans.get("optimal") is not None:
        r.md += learning_order(weights, plans["optimal"])
    ablation, rejection = pd.DataFrame(), pd.DataFrame()
    if records:
        ablation = ablations.ablation_table(store, records, tasks, threshold, reps=reps)
        rejection = ablations.rejection_table(store, summaries, threshold, reps=reps)
        r.md += _ablation_md(ablation, rejection, out)
    evidence = Evidence(threshold, summaries, pred_stats, table, ablation, rejection, forgetting, reps, planned_ratio)
    _claims_section(r, evidence)
    _write_summary(r, problems)
    return r.written


def _header_md(r: _Report) -> list[str]:
    """The title (the store) and the line naming the cost model and the bootstrap."""
    return [
        f"# skill-builder report: `{store_label(r.store)}`",
        "",
        f"Cost model: `{r.cost_model}`; intervals: 95% bootstrap over seeds ({r.reps:,} resamples, rliable).",
        "",
    ]


def _matrix_sections(r: _Report, records: list[Any]) -> pd.DataFrame:
    """The scratch table, matrix CSVs, heatmap and matrix sections; returns the planned-on edge weights."""
    tasks, threshold, out = r.tasks, r.threshold, r.out
    costs, counts = cost_matrix(records, tasks, threshold=threshold)
    pairs = pair_table(records, tasks, threshold)
    expected = edge_costs(records, tasks, "expected", threshold)
    weights = expected if r.cost_model == "expected" else edge_costs(records, tasks, "paper", threshold, r.budget)
    ratios = ratio_matrix(costs)
    scratch = scratch_table(records, tasks, threshold)
    scratch.to_csv(out / "scratch_table.csv", index=False)
    r.md += [f"## From scratch: env steps to {threshold:g} success, per seed", "", metrics.to_markdown(scratch), ""]
    for name, frame in (("costs", costs), ("ratios", ratios), ("counts", counts), ("expected", expected)):
        write_matrix(frame, out / f"{name}.csv")
    write_pairs(pairs, out / "pairs.csv")
    probabilities = probability_matrix(pairs, tasks)
    r.written["heatmap"] = Path(
        figures.plot_ratio_heatmap(
            ratio_matrix(weights), out / "heatmap.png", _heatmap_title(r.cost_model), probabilities=probabilities
        )
    )
    r.md += [
        f"## Edge weights / scratch ({r.cost_model} model)",
        "",
        _matrix_md(ratio_matrix(weights), "{:.2f}"),
        "",
        "## Success probability p of each edge (attempts that reached the threshold)",
        "",
        _matrix_md(probabilities, "{:.2f}"),
        "",
        "## Cost C (mean over the successes; seeds reached/ran in counts.csv, every pair in pairs.csv)",
        "",
        _matrix_md(costs, "{:,.0f}"),
        "",
    ]
    return weights


def _cap_section(r: _Report, records: list[Any]) -> None:
    """What capping the transfers at each CAP_FACTORS multiple of the scratch cost would save."""
    transfers = [rec for rec in records if rec.base != SCRATCH]
    if transfers:
        r.md += ["## Capping transfers at the target's scratch cost", ""]
        for factor in CAP_FACTORS:
            c = cap_savings(records, factor, r.threshold)
            r.md.append(
                f"- cap {factor:g} x scratch: {c['over_cap']} of {c['transfers']} transfers ran past it; "
                f"it saves {c['saved']:,.0f} of {c['env_steps']:,.0f} transfer env steps "
                f"({c['saved_fraction']:.1%}); {c['already_capped']} were capped when run"
            )
        r.md.append("")


def _tree_section(r: _Report, weights: pd.DataFrame) -> tuple[dict[str, Any], float | None]:
    """The planned curricula (trees.png and their section); returns the plans and optimal / scratch."""
    plans: dict[str, Any] = {}
    planned_ratio = None
    try:
        plans = {rule: plan(weights, rule, tasks=r.tasks) for rule in ("optimal", "pessimal")}
        r.written["trees"] = figures.plot_trees(plans, r.out / "trees.png")
        r.md += ["## Planned curricula", ""]
        for rule, c in plans.items():
            r.md += [f"**{rule}** (predicted {c.predicted_cost:,.0f} env steps)", "", "```", c.render(), "```", ""]
        scratch_total = float(weights.loc[SCRATCH, r.tasks].sum())
        planned_ratio = plans["optimal"].predicted_cost / scratch_total
        r.md += [
            f"All from scratch: {scratch_total:,.0f} env steps. On this pooled matrix (every seed's "
            f"records; what the continual learner plans on) optimal / scratch = {planned_ratio:.2f}, "
            f"pessimal / scratch = {plans['pessimal'].predicted_cost / scratch_total:.2f}. The frontier "
            "below plans on each record seed's own matrix instead (its spread is the training seeds'), "
            "which favours the optimal rule: a minimum over single noisy samples is biased low.",
            "",
        ]
    except UserError as ex:
        log.warning("no curriculum trees: %s", ex)
    return plans, planned_ratio


def _predicted_frontier(r: _Report, records: list[Any]) -> Any:
    """Write frontier_predicted.csv; return its bootstrap statistics."""
    censor = r.budget if r.cost_model == "paper" else None
    predicted = metrics.frontier_predicted(records, r.tasks, r.thresholds, RULES, censor=censor, model=r.cost_model)
    predicted.to_csv(r.out / "frontier_predicted.csv", index=False)
    return metrics.frontier_stats(predicted, reps=r.reps)


def _curve_figures(r: _Report) -> None:
    """The scratch curves figure and one figure per target of its scratch and transfer curves."""
    scratch_curves = {t: c[0] for t in r.tasks if (c := _scratch_curves(r.store, t))}
    if scratch_curves:
        r.written["scratch_curves"] = figures.plot_curves(
            scratch_curves, r.out / "scratch_curves.png", title="From scratch (seed of the first record)"
        )
    for target in r.tasks:
        pair_curves = _pair_curves(r.store, target)
        if len(pair_curves) > 1:
            r.written[f"pairs_{target}"] = figures.plot_curves(
                pair_curves, r.out / f"pairs_{target}.png", title=f"Into {target}: scratch and every base (seed 0)"
            )


def _continual_tables(r: _Report, summaries: list[ContinualSummary]) -> tuple[Any, pd.DataFrame]:
    """The continual summary table and steps breakdown (with CSVs); returns the actual frontier's stats."""
    actual = metrics.frontier_actual(summaries)
    actual.to_csv(r.out / "frontier_actual.csv", index=False)
    act_stats = metrics.frontier_stats(actual, reps=r.reps)
    table = metrics.summary_table(summaries, r.threshold, reps=r.reps)
    table.to_csv(r.out / "summary_table.csv", index=False)
    r.md += [
        f"## Continual runs at threshold {r.threshold:g}",
        "",
        "Total env steps to learn every task (every attempt counted). `/ scratch`: mean total over the "
        "scratch rule's, the runs resampled independently; `paired by seed`: the same ratio over the seeds "
        "both rules ran, seeds resampled together (a seed's runs share their scratch runs, so this "
        "interval leaves out the noise they share); `P(fewer steps than scratch)`: probability that a run "
        "of the rule needs fewer env steps than a scratch run; `actual / predicted`: mean over runs of "
        "each run's total over its plan's prediction. All numbers in summary_table.csv.",
        "",
        metrics.summary_markdown(table, figures.RULE_LABELS),
        "",
    ]
    steps = metrics.steps_breakdown(summaries, r.threshold)
    steps.to_csv(r.out / "steps_breakdown.csv", index=False)
    r.md += [
        "## Where the steps went",
        "",
        "Mean over each rule's runs of the env steps (`steps`) and the number (`n`) of its attempts of "
        "each kind: a transfer that reached the threshold, one rejected behind the scratch curve, one "
        "capped at the target's scratch cost or stopped by the budget; a scratch run that reached the "
        "threshold or ran out of budget.",
        "",
        metrics.to_markdown(steps),
        "",
    ]
    return act_stats, table


def _end_to_end_section(r: _Report, summaries: list[ContinualSummary]) -> None:
    """end_to_end.csv and both axes per rule (analysis/end_to_end.py)."""
    runs = end_to_end.runs_table(summaries, r.store, r.threshold)
    if runs.empty:
        return
    runs.to_csv(r.out / "end_to_end.csv", index=False)
    r.md += end_to_end.markdown(end_to_end.axes_table(runs, r.reps), end_to_end.shared_runs(summaries, r.store))


def _forward_transfer_section(r: _Report, summaries: list[ContinualSummary]) -> None:
    """forward_transfer.csv and its per-rule section, if any transfer succeeded."""
    ft = forward_transfer_table(r.store, summaries, r.budget)
    if not ft.empty:
        ft.to_csv(r.out / "forward_transfer.csv", index=False)
        per_rule = ft.groupby("rule")["ft"].agg(["mean", "std", "count"]).reset_index()
        r.md += [
            "## Forward transfer (Continual World's normalised area vs the mean of every scratch seed)",
            "",
            metrics.to_markdown(per_rule),
            "",
        ]


def _forgetting_section(r: _Report, summaries: list[ContinualSummary]) -> pd.DataFrame:
    """forgetting.csv and its per-rule section; returns the per-task forgetting of every run."""
    forgetting = pd.concat(
        [metrics.forgetting(s).assign(rule=s.rule, seed=s.seed) for s in summaries], ignore_index=True
    )
    forgetting.to_csv(r.out / "forgetting.csv", index=False)
    agg = forgetting.groupby("rule")[["success_when_stored", "success_at_end", "forgetting"]].mean()
    r.md += [
        "## Forgetting (success when stored vs re-evaluated at the end)",
        "",
        metrics.to_markdown(agg.reset_index()),
        "",
    ]
    return forgetting


def _continual_figures(r: _Report, summaries: list[ContinualSummary]) -> None:
    """One figure per rule of the learning curve of its first continual run."""
    for rule in RULES:
        runs = [s for s in summaries if s.rule == rule]
        if runs:
            curve, bounds = figures.continual_curve(runs[0])
            if not curve.empty:
                r.written[f"continual_{rule}"] = figures.plot_curves(
                    {f"{figures.rule_label(rule)} seed {runs[0].seed}": curve},
                    r.out / f"continual_{rule}.png",
                    bounds,
                    title=f"Continual run, {figures.rule_label(rule)} curriculum",
                )


def _prediction_figure(r: _Report, summaries: list[ContinualSummary]) -> None:
    """Each continual run that holds its predictive distribution, against it (prediction.png)."""
    runs = [
        {
            "rule": s.rule,
            "seed": s.seed,
            "total": s.totals.env_steps,
            "in_sample": in_sample(s),
            "prediction": s.prediction,
        }
        for s in summaries
        if s.prediction and metrics._same(s.threshold, r.threshold)
    ]
    if not runs:
        return
    r.written["prediction"] = figures.plot_prediction(runs, r.out / "prediction.png")
    inside = sum(x["prediction"]["lo90"] <= x["total"] <= x["prediction"]["hi90"] for x in runs)
    r.md += [
        "## Each run against its prediction",
        "",
        f"{inside} of {len(runs)} continual runs ended inside the 90% predictive interval made before they "
        "started (hollow markers: in-sample runs). ![prediction](prediction.png)",
        "",
    ]


def _claims_section(r: _Report, evidence: Evidence) -> None:
    """claims.csv and the section checking the paper's claims against `evidence`."""
    claims = claims_table(evidence)
    claims.to_csv(r.out / "claims.csv", index=False)
    r.md += ["## The paper's claims, checked", "", metrics.to_markdown(claims), ""]


def _write_summary(r: _Report, problems: list[Any]) -> None:
    """The skipped records and the figure list, then summary.md itself."""
    if problems:
        r.md += ["## Skipped records", ""] + [f"- `{p}`: {why}" for p, why in problems] + [""]
    r.md += ["Figures: " + ", ".join(f"`{p.name}`" for p in r.written.values()), ""]
    write_atomic(r.out / "summary.md", "\n".join(r.md))
    r.written["summary"] = r.out / "summary.md"


def _ablation_md(ablation: pd.DataFrame, rejection: pd.DataFrame, out: Path) -> list[str]:
    """The ablation sections (and their CSVs), empty without ablation stores."""
    md: list[str] = []
    if not ablation.empty:
        ablation.to_csv(out / "ablations.csv", index=False)
        md += [
            "## Ablations of the transfer (matrix pairs, base seed 0, the same transfer seed)",
            "",
            "Per setting, on the pairs it shares with the default: the share of transfers that reached "
            "the threshold, the shares rejected and capped, the expected cost over the target's scratch "
            "cost (a failure pays its steps and then a scratch run), its paired difference from the "
            "default (> 0: the ablation costs more), and the clone's success in its first episodes. "
            "Intervals: 95% bootstrap over pairs.",
            "",
            ablations.ablation_markdown(ablation),
            "",
        ]
    if not rejection.empty:
        rejection.to_csv(out / "ablation_rejection.csv", index=False)
        md += [
            "## Ablation: no rejection (optimal continual runs, the same seeds)",
            "",
            metrics.to_markdown(rejection),
            "",
        ]
    return md


def learning_order(costs: pd.DataFrame, optimal: Any) -> list[str]:
    """The optimal learning order with each task's scratch cost, and the rank correlation of
    position and scratch cost (negative: the harder tasks first)."""
    order = list(optimal.order)
    scratch_cost = [float(costs.loc[SCRATCH, t]) for t in order]
    rank = pd.Series(scratch_cost).rank().to_numpy()
    rho = float(np.corrcoef(np.arange(len(order)), rank)[0, 1]) if len(order) > 2 else float("nan")
    listed = ", ".join(f"{t} ({c:,.0f})" for t, c in zip(order, scratch_cost, strict=True))
    return [
        "## Learning order",
        "",
        f"Optimal order with scratch costs: {listed}; rank correlation of position and scratch cost "
        f"{rho:+.2f} (negative: harder tasks first).",
        "",
    ]


def _matrix_md(frame: pd.DataFrame, fmt: str) -> str:
    """`frame` as a markdown table, its cells formatted with `fmt` (— where not finite)."""
    head = "| base | " + " | ".join(figures.short_name(c) for c in frame.columns) + " |"
    sep = "|---" * (len(frame.columns) + 1) + "|"
    rows = [
        f"| {figures.short_name(b)} | "
        + " | ".join("—" if not np.isfinite(v) else fmt.format(v) for v in frame.loc[b].to_numpy(dtype=float))
        + " |"
        for b in frame.index
    ]
    return "\n".join([head, sep, *rows])
