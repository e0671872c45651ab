"""What the app prints: a store's matrices, a predictive distribution, a continual run's result
and what its measurements needed, as plain text from records and summaries."""

from __future__ import annotations

from typing import Any

import pandas as pd

from skill_builder.env.tasks import SCRATCH
from skill_builder.plan.costs import sample
from skill_builder.store.records import RunRecord
from skill_builder.store.summary import ContinualSummary, Totals


def _steps(v: float) -> str:
    return f"{v:,.0f}"


def _ratio(v: float) -> str:
    return f"{v:.2f}"


def matrix_text(frames: dict[str, pd.DataFrame], threshold: float, cap: dict[str, Any] | None = None) -> str:
    """`mode=matrix`'s tables (plan.costs.matrices) and, with `cap` (plan.costs.cap_savings), what the cap saves."""
    lines = [
        f"C[base -> target] (mean env steps to {threshold:g} success over the successes; empty = never reached):",
        frames["costs"].to_string(float_format=_steps, na_rep="-"),
        "\nA = C / C[scratch -> target]:",
        frames["ratios"].to_string(float_format=_ratio, na_rep="-"),
        "\nsuccess probability p (attempts that reached the threshold; counts.csv: reached/ran):",
        frames["p"].to_string(float_format=_ratio, na_rep="-"),
        "\nexpected cost p*C_success + (1-p)*(C_failure + C_scratch) (scratch: censored mean; "
        "the planner's weights with curriculum.cost_model=expected; empty = never run):",
        frames["expected"].to_string(float_format=_steps, na_rep="-"),
    ]
    if cap is not None:
        lines.append(
            f"\ncap at transfer.cap_factor={cap['factor']:g} x the scratch cost: {cap['over_cap']} of "
            f"{cap['transfers']} transfers ran past it (it saves or would save {cap['saved']:,.0f} of "
            f"{cap['env_steps']:,.0f} transfer env steps); {cap['already_capped']} were capped when run"
        )
    return "\n".join(lines)


def spread(p: dict[str, Any]) -> str:
    """A predictive distribution as one phrase: its mean and its 50% and 90% intervals."""
    return f"mean {p['mean']:,.0f}, 50% [{p['lo50']:,.0f}, {p['hi50']:,.0f}], 90% [{p['lo90']:,.0f}, {p['hi90']:,.0f}]"


def continual_text(summary: ContinualSummary) -> str:
    """A continual run's result: its order, each task's attempts, its phases, its totals, its
    prediction and what its measurements needed."""
    t, order = summary.totals, summary.order
    lines = [f"continual ({summary.rule}, seed {summary.seed}) learned {len(order)} tasks: " + " -> ".join(order)]
    for task, info in summary.per_task.items():
        tries = ", ".join(f"{a.base}:{a.outcome}@{a.env_steps:,}" for a in info.attempts)
        if info.base == "library":
            tries = f"skill {info.skill} of {(info.source or {}).get('library', '?')}"
        lines.append(f"  {task:<26} from {info.base:<26} {tries}")
    phases = summary.phases
    for p in phases if len(phases) > 1 or t.library_tasks else []:
        held = f", {len(p.held)} held at the start" if p.held else ""
        lines.append(
            f"  phase {p.phase}: {len(p.tasks)} new task(s) ({', '.join(p.tasks) or 'none'}){held}; "
            f"{p.env_steps:,} env steps (predicted {p.predicted:,.0f}), {p.attempts} attempt(s)"
        )
    lines.append(f"total env steps {t.env_steps:,}{_against(t)}; rejections {t.rejections}")
    if t.end_to_end is not None:
        lines.append(
            f"end to end {t.end_to_end:,} env steps: the continual run and {t.measurement:,} more in the "
            f"{len(summary.basis or [])} store run(s) its plan was built on"
        )
    if p := summary.prediction:
        where = "inside" if p["lo90"] <= t.env_steps <= p["hi90"] else "outside"
        draws = f"{p['draws']:.0f} simulated runs"
        lines.append(f"predictive distribution ({draws}): {spread(p)}; the total is {where} the 90%")
    if summary.costs:
        lines.append(measured_text(summary.costs))
    return "\n".join(lines)


def _against(t: Totals) -> str:
    """What a run's total is set against: its plan's prediction and all from scratch, when known."""
    known = [f"predicted {t.predicted:,.0f}" if t.predicted is not None else ""]
    known.append(f"all from scratch {t.scratch:,.0f}" if t.scratch is not None else "")
    return f" ({', '.join(k for k in known if k)})" if any(known) else ""


def measured_text(info: dict[str, Any]) -> str:
    """What a run's weights needed (an initial library's missing costs), against the full matrix."""
    if "transfer_runs" not in info:
        return f"costs from {info.get('matrix')}"
    head = "raced, only what the plan needs" if info.get("schedule") == "race" else "only the missing costs"
    return (
        f"{head}: {info['transfer_runs']} transfer runs ({info['library_transfer_runs']} from the "
        f"{len(info['library_bases'])} held skill(s), {info['new_transfer_runs']} among the new tasks) and "
        f"{info['scratch_runs']} scratch runs, against {info['transfer_runs_full']} and {info['scratch_runs_full']} "
        f"for the full matrix: {info['transfer_runs_saved']} transfer runs saved "
        f"({info['already_recorded']} of the needed ones were recorded already)"
    )


def versus_scratch_text(summary: ContinualSummary, records: list[RunRecord]) -> str | None:
    """The run against learning every task from scratch on the same seed (the store's scratch
    runs of that seed, which the scratch rule's run reuses step for step), on both axes: the
    continual run alone, and end to end with the runs its plan was built on; None when a task
    lacks that seed's scratch run."""
    tasks, seed = set(summary.tasks), summary.seed
    scratch = {r.task: r for r in records if r.base == SCRATCH and r.seed == seed and r.task in tasks}
    if set(scratch) != tasks:
        return None
    samples = [sample(r, summary.threshold) for r in scratch.values()]
    if any(s is None for s in samples):
        return None
    alone = sum(s.steps for s in samples)
    paid, t = summary.totals.env_steps, summary.totals
    lines = [
        f"{summary.rule} against learning every task from scratch, seed {seed}: {paid:,} env steps against "
        f"{alone:,.0f} ({paid / alone:.2f}x)"
    ]
    if t.end_to_end is not None:
        runs = len(summary.basis or [])
        lines.append(
            f"end to end, with the {runs} store run(s) its plan was built on: {t.end_to_end:,} env steps "
            f"({t.end_to_end / alone:.2f}x)"
        )
    return "\n".join(lines)
