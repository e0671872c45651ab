"""Every figure and the summary table of a store, rebuilt from its records alone.

Reads ``runs/*/seed*/`` (the matrix runs) and ``continual/*/seed*/summary.json``; writes PNGs,
CSVs and ``summary.md`` into one folder. No SB3 or MuJoCo is imported.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from . import figures, metrics
from .continual import load_summaries
from .costs import cost_matrix, load_records, ratio_matrix, write_matrix
from .curriculum import RULES, plan
from .errors import UserError
from .io import write_atomic
from .records import read_curve
from .tasks import SCRATCH

log = logging.getLogger(__name__)


def _scratch_curves(store: Path, task: str) -> list[pd.DataFrame]:
    return [read_curve(p.parent) for p in sorted((store / "runs" / f"{SCRATCH}__{task}").glob("seed*/curve.csv"))]


def scratch_table(records: list[Any], tasks: list[str], threshold: float) -> pd.DataFrame:
    """Per task: env steps to `threshold` of every scratch seed (empty if not reached), mean, std."""
    rows = []
    for task in tasks:
        runs = sorted((r for r in records if r.base == SCRATCH and r.task == task), key=lambda r: r.seed)
        steps = {f"seed {r.seed}": r.threshold_steps.get(f"{threshold:g}") for r in runs}
        values = [v for v in steps.values() if v is not None]
        rows.append(
            {
                "task": task,
                **steps,
                "mean": float(np.mean(values)) if values else np.nan,
                "std": float(np.std(values)) if values else np.nan,
                "reached": f"{len(values)}/{len(runs)}",
            }
        )
    return pd.DataFrame(rows)


def _pair_curves(store: Path, target: str, seed: int = 0) -> dict[str, pd.DataFrame]:
    """Seed-`seed` curves of every run into `target`, scratch first."""
    dirs = sorted(
        store.glob(f"runs/*__{target}/seed{seed}/curve.csv"), key=lambda p: not p.parts[-3].startswith(SCRATCH)
    )
    return {p.parts[-3].split("__")[0]: read_curve(p.parent) for p in dirs}


def forward_transfer_table(store: Path, summaries: list[dict[str, Any]], budget: float) -> pd.DataFrame:
    """Forward transfer of each successful transfer attempt of the continual runs, against the
    target's first from-scratch curve (0 for tasks learned from scratch)."""
    rows = []
    for s in summaries:
        for task, info in s["per_task"].items():
            ok = [a for a in info["attempts"] if a["outcome"] == "success"]
            if not ok:
                continue
            attempt = ok[-1]
            ft = 0.0
            scratch = _scratch_curves(store, task)
            if attempt["base"] != SCRATCH and scratch:
                curve = read_curve(Path(s["_dir"]) / attempt["run_dir"])
                ft = metrics.forward_transfer(curve, scratch[0], budget)
            rows.append({"rule": s["rule"], "seed": s["seed"], "task": task, "base": attempt["base"], "ft": ft})
    return pd.DataFrame(rows, columns=["rule", "seed", "task", "base", "ft"])


def build_report(
    store: Path, out: Path, tasks: list[str], thresholds: list[float], threshold: float, budget: float
) -> dict[str, Path]:
    """Write every figure and summary.md for `store` into `out`; return what was written."""
    store, out = Path(store), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    records, problems = load_records(store)
    summaries = load_summaries(store)
    if not records and not summaries:
        raise UserError(f"no run records or continual summaries in {store}; nothing to report")
    written: dict[str, Path] = {}
    md = [f"# skill-builder report: `{store}`", ""]

    plans: dict[str, Any] = {}
    if records:
        costs, counts = cost_matrix(records, tasks, threshold=threshold)
        ratios = ratio_matrix(costs)
        scratch = scratch_table(records, tasks, threshold)
        scratch.to_csv(out / "scratch_table.csv", index=False)
        md += [f"## From scratch: env steps to {threshold:g} success, per seed", "", metrics.to_markdown(scratch), ""]
        for name, frame in (("costs", costs), ("ratios", ratios), ("counts", counts)):
            write_matrix(frame, out / f"{name}.csv")
        written["heatmap"] = Path(figures.plot_ratio_heatmap(ratios, out / "heatmap.png"))
        md += ["## Transfer-cost ratio A = C / C[scratch -> target]", "", _matrix_md(ratios, "{:.2f}"), ""]
        md += [
            "## Cost C (env steps to the threshold; seeds reached/ran in counts.csv)",
            "",
            _matrix_md(costs, "{:,.0f}"),
            "",
        ]
        try:
            plans = {rule: plan(costs, rule, tasks=tasks) for rule in ("optimal", "pessimal")}
            written["trees"] = figures.plot_trees(plans, out / "trees.png")
            md += ["## Planned curricula", ""]
            for rule, c in plans.items():
                md += [f"**{rule}** (predicted {c.predicted_cost:,.0f} env steps)", "", "```", c.render(), "```", ""]
        except UserError as ex:
            log.warning("no curriculum trees: %s", ex)
        predicted = metrics.frontier_predicted(records, tasks, thresholds, RULES, censor=budget)
        predicted.to_csv(out / "frontier_predicted.csv", index=False)
        pred_stats = metrics.frontier_stats(predicted)
        scratch_curves = {t: c[0] for t in tasks if (c := _scratch_curves(store, t))}
        if scratch_curves:
            written["scratch_curves"] = figures.plot_curves(
                scratch_curves, out / "scratch_curves.png", title="From scratch (seed of the first record)"
            )
        for target in tasks:
            pair_curves = _pair_curves(store, target)
            if len(pair_curves) > 1:
                written[f"pairs_{target}"] = figures.plot_curves(
                    pair_curves, out / f"pairs_{target}.png", title=f"Into {target}: scratch and every base (seed 0)"
                )
    else:
        pred_stats = None

    if summaries:
        actual = metrics.frontier_actual(summaries)
        actual.to_csv(out / "frontier_actual.csv", index=False)
        act_stats = metrics.frontier_stats(actual)
        table = metrics.summary_table(summaries, threshold)
        table.to_csv(out / "summary_table.csv", index=False)
        md += [f"## Continual runs at threshold {threshold:g}", "", metrics.to_markdown(table), ""]
        ft = forward_transfer_table(store, summaries, budget)
        if not ft.empty:
            ft.to_csv(out / "forward_transfer.csv", index=False)
            per_rule = ft.groupby("rule")["ft"].agg(["mean", "std", "count"]).reset_index()
            md += [
                "## Forward transfer (Continual World's normalised area vs scratch)",
                "",
                metrics.to_markdown(per_rule),
                "",
            ]
        forgetting = pd.concat(
            [metrics.forgetting(s).assign(rule=s["rule"], seed=s["seed"]) for s in summaries], ignore_index=True
        )
        forgetting.to_csv(out / "forgetting.csv", index=False)
        agg = forgetting.groupby("rule")[["success_when_stored", "success_at_end", "forgetting"]].mean()
        md += [
            "## Forgetting (success when stored vs re-evaluated at the end)",
            "",
            metrics.to_markdown(agg.reset_index()),
            "",
        ]
        for rule in RULES:
            runs = [s for s in summaries if s["rule"] == rule]
            if runs:
                curve, bounds = figures.continual_curve(runs[0], runs[0]["_dir"])
                if not curve.empty:
                    written[f"continual_{rule}"] = figures.plot_curves(
                        {f"{rule} seed {runs[0]['seed']}": curve},
                        out / f"continual_{rule}.png",
                        bounds,
                        title=f"Continual run, {rule} curriculum",
                    )
    else:
        act_stats = None
    if pred_stats is not None or act_stats is not None:
        written["frontier"] = figures.plot_frontier(pred_stats, act_stats, out / "frontier.png")
        md += claims(pred_stats, act_stats, costs if records else None, (plans or {}).get("optimal"))
    if problems:
        md += ["## Skipped records", ""] + [f"- `{p}`: {why}" for p, why in problems] + [""]
    md += ["Figures: " + ", ".join(f"`{p.name}`" for p in written.values()), ""]
    write_atomic(out / "summary.md", "\n".join(md))
    written["summary"] = out / "summary.md"
    return written


def claims(
    pred: pd.DataFrame | None, act: pd.DataFrame | None, costs: pd.DataFrame | None, optimal: Any = None
) -> list[str]:
    """The paper's claims, checked against this store's numbers (markdown lines)."""
    lines = ["## The paper's claims, checked", ""]

    def means(stats: pd.DataFrame | None) -> pd.DataFrame:
        if stats is None or stats.empty:
            return pd.DataFrame()
        return stats.pivot(index="threshold", columns="rule", values="mean")

    for label, stats in (("predicted", means(pred)), ("actual", means(act))):
        if stats.empty or "scratch" not in stats:
            continue
        for thr, row in stats.iterrows():
            parts = [f"{r} {row[r] / row['scratch']:.2f}" for r in RULES if r in row and np.isfinite(row[r])]
            verdicts = []
            if "optimal" in row:
                verdicts.append("optimal <= scratch" if row["optimal"] <= row["scratch"] else "optimal > scratch")
            others = [row[r] for r in RULES if r in row and r != "pessimal" and np.isfinite(row[r])]
            if "pessimal" in row and others:
                verdicts.append("pessimal worst" if row["pessimal"] >= max(others) else "pessimal not worst")
            lines.append(f"- {label} at {thr:g}: total / scratch total = {', '.join(parts)} ({'; '.join(verdicts)})")
    if optimal is not None and costs is not None:
        order = [t for t in optimal.order]
        scratch_cost = [float(costs.loc[SCRATCH, t]) for t in order]
        rank = pd.Series(scratch_cost).rank().to_numpy()
        rho = float(np.corrcoef(np.arange(len(order)), rank)[0, 1]) if len(order) > 2 else float("nan")
        listed = ", ".join(f"{t} ({c:,.0f})" for t, c in zip(order, scratch_cost, strict=True))
        lines.append(
            f"- optimal learning order with scratch costs: {listed}; rank correlation of position and "
            f"scratch cost {rho:+.2f} (negative: harder tasks first)"
        )
    if pred is not None and act is not None and not pred.empty and not act.empty:
        both = means(pred).join(means(act), lsuffix="_pred", rsuffix="_act", how="inner")
        for thr, row in both.iterrows():
            parts = [
                f"{r} {row[f'{r}_act'] / row[f'{r}_pred']:.2f}"
                for r in RULES
                if f"{r}_act" in row and f"{r}_pred" in row and np.isfinite(row[f"{r}_act"])
            ]
            lines.append(f"- actual / predicted at {thr:g}: {', '.join(parts)}")
    return [*lines, ""]


def _matrix_md(frame: pd.DataFrame, fmt: str) -> str:
    head = "| base | " + " | ".join(figures.short_name(c) for c in frame.columns) + " |"
    sep = "|---" * (len(frame.columns) + 1) + "|"
    rows = [
        f"| {figures.short_name(b)} | "
        + " | ".join("—" if not np.isfinite(v) else fmt.format(v) for v in frame.loc[b].to_numpy(dtype=float))
        + " |"
        for b in frame.index
    ]
    return "\n".join([head, sep, *rows])
