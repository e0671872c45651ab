"""Estimate the compute of the full-scale MT10 study (the current protocol) from what was measured.

Reads a reduced-scale study's records (the share of its per-run budget each kind of run used:
scratch runs, matrix transfers with their cap, continual runs per task learned) and a training
rate, and scales them to the paper's setting: 10 tasks, 12M env steps per run, 3 scratch seeds,
`--matrix-seeds` base seeds per edge, 4 rules x `--seeds` continual runs. Prints a markdown table.

    python tools/estimate_cost.py [--store results/study_v2] [--bench outputs/bench/bench.json] [--rate N]
    python tools/estimate_cost.py --race-share 0.30   # the matrix measured by the race instead
    python tools/estimate_cost.py --scratch-from results/calibration/rollout10k --race-share 0.27

`--scratch-from` takes MT10's own scratch costs from a store of measured scratch runs (the PPO
calibration's, under `ppo=mt10`) instead of scaling the study's budget shares: the scratch stage
costs what those runs spent (a seed that never reached the threshold counts the whole 12M), and a
transfer or a continual run costs the study's ratio of its steps to the scratch cost it stands
against, times MT10's scratch cost of the same task(s). Steps to a threshold do not grow with the
budget, so this is the estimate to read once those runs exist; the share model is its upper
envelope.

`--race-share` scales the matrix stage by the share of the full matrix's transfer steps a race
spends, as `tools/replay_schedule.py` measures it on the committed stores (docs/race.md).

The rate is the benchmark's mean `train` rate when its JSON exists (`make bench` writes it), else
`--rate` (default 1,400 env steps/s per one-core job: the low end of the default preset's rate
measured by `make bench` on a 2-core VM).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from skill_builder.env.tasks import SCRATCH  # noqa: E402
from skill_builder.plan.costs import scratch_costs  # noqa: E402
from skill_builder.store.layout import load_summaries  # noqa: E402
from skill_builder.store.records import load_records  # noqa: E402

DEFAULT_RATE = 1_400.0


def training_rate(bench: Path, fallback: float) -> tuple[float, str]:
    """Env steps/s per one-core job, and where the number comes from."""
    if not bench.exists():
        return fallback, f"--rate {fallback:,.0f} (no {bench})"
    data = json.loads(bench.read_text())
    rates = [v["train"]["steps_per_s"] for v in data["results"].values()]
    return float(np.mean(rates)), f"{bench} ({data['machine'].get('cpu_model', '?')})"


def shares(store: Path) -> dict[str, float]:
    """The mean share of the per-run budget used by each kind of run of the measured study."""
    records, _ = load_records(store)
    if not records:
        raise SystemExit(f"no run records in {store}")
    budget = max(r.config.get("budget", {}).get("max_steps", 0) for r in records)
    summaries = load_summaries(store)
    per_task = [s.totals.env_steps / budget / len(s.tasks) for s in summaries if s.tasks]
    return {
        "budget": float(budget),
        "scratch": float(np.mean([r.env_steps / budget for r in records if r.base == SCRATCH])),
        "transfer": float(np.mean([r.env_steps / budget for r in records if r.base != SCRATCH])),
        "continual": float(np.mean(per_task)) if per_task else 1.0,
    }


def ratios(store: Path) -> dict[str, float]:
    """The study's steps per kind of run over the scratch cost they stand against: a transfer's
    over its target's (censored mean of the scratch seeds), a continual run's per task over the
    mean scratch cost of its tasks."""
    records, _ = load_records(store)
    scratch = scratch_costs(records)
    transfers = [r.env_steps / scratch[r.task] for r in records if r.base != SCRATCH and r.task in scratch]
    continual = [s.totals.env_steps / float(scratch[s.tasks].sum()) for s in load_summaries(store) if s.tasks]
    return {"transfer": float(np.mean(transfers)), "continual": float(np.mean(continual)) if continual else 1.0}


def measured_scratch(store: Path, max_steps: float) -> tuple[float, int]:
    """(the mean over tasks of a task's scratch cost, tasks) of a store of measured scratch runs:
    the scratch cost's one definition (plan.costs.scratch_costs, the censored mean), with a run
    that never reached the threshold spending the whole `max_steps`, as it would at that budget."""
    records = [r for r in load_records(store)[0] if r.base == SCRATCH]
    if not records:
        raise SystemExit(f"no scratch records in {store}")
    at_budget = [r if r.cost is not None else dataclasses.replace(r, env_steps=int(max_steps)) for r in records]
    per_task = scratch_costs(at_budget)
    return float(per_task.mean()), len(per_task)


def cost_rows(args: argparse.Namespace) -> list[tuple[str, int, float]]:
    """(stage, runs, env steps) from MT10's measured scratch costs and the study's ratios."""
    per_task, n = measured_scratch(args.scratch_from, args.max_steps)
    ratio, s = ratios(args.store), args.seeds
    print(
        f"study ratios: a transfer {ratio['transfer']:.2f} x its target's scratch cost, a continual run "
        f"{ratio['continual']:.2f} x its tasks' per task; MT10's mean scratch cost per task {per_task:,.0f}\n"
    )
    share = args.race_share or 1.0
    matrix = n * (n - 1) * args.matrix_seeds
    raced = f", raced: {args.race_share:.0%} of their steps" if args.race_share else ""
    return [
        (f"scratch runs (measured: {args.scratch_from})", n * s, n * s * per_task),
        (
            f"matrix transfers (every ordered pair, {args.matrix_seeds} base seeds){raced}",
            matrix,
            matrix * ratio["transfer"] * per_task * share,
        ),
        (
            f"continual runs ({args.rules} rules x {s} seeds, per task)",
            args.rules * s * n,
            args.rules * s * n * ratio["continual"] * per_task,
        ),
    ]


def print_rows(rows: list[tuple[str, int, float]], rate: float, note: str) -> None:
    """The table: per stage its runs, env steps and core-hours, then the total."""
    print(f"| stage | runs | {note} | env steps | core-hours |")
    print("|---|---:|---:|---:|---:|")
    total_steps = total_hours = 0.0
    for name, runs, steps in rows:
        total_steps, total_hours = total_steps + steps, total_hours + steps / rate / 3600
        print(f"| {name} | {runs} | {steps / runs:,.0f} | {steps / 1e9:.3f}B | {steps / rate / 3600:,.0f} |")
    print(f"| **total** | | | **{total_steps / 1e9:.3f}B** | **{total_hours:,.0f}** |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--store", type=Path, default=ROOT / "results" / "study_v2")
    parser.add_argument("--bench", type=Path, default=ROOT / "outputs" / "bench" / "bench.json")
    parser.add_argument("--rate", type=float, default=DEFAULT_RATE, help="env steps/s per job without a bench JSON")
    parser.add_argument("--tasks", type=int, default=10)
    parser.add_argument("--seeds", type=int, default=3, help="scratch seeds and continual seeds per rule")
    parser.add_argument("--rules", type=int, default=4, help="curriculum rules run (the race serves optimal, scratch)")
    parser.add_argument("--matrix-seeds", type=int, default=3, help="base seeds per edge of the matrix")
    parser.add_argument("--max-steps", type=float, default=12e6)
    parser.add_argument("--race-share", type=float, default=None, help="the race's share of the matrix's steps")
    parser.add_argument("--scratch-from", type=Path, default=None, help="a store of measured MT10 scratch runs")
    args = parser.parse_args()
    if args.race_share is not None and not 0 < args.race_share <= 1:
        parser.error(f"--race-share={args.race_share} must be in (0, 1]")

    rate, source = training_rate(args.bench, args.rate)
    if args.scratch_from is not None:
        print(f"ratios from: {args.store}; scratch costs from: {args.scratch_from}; training rate {rate:,.0f} env")
        print(f"steps/s per one-core job, from {source}\n")
        print_rows(cost_rows(args), rate, "env steps per run (mean)")
        return
    share = shares(args.store)
    n, s, m = args.tasks, args.seeds, args.max_steps
    rows = [
        ("scratch runs", n * s, share["scratch"]),
        (
            f"matrix transfers (every ordered pair, {args.matrix_seeds} base seeds)"
            + (f", raced: {args.race_share:.0%} of their steps" if args.race_share else ""),
            n * (n - 1) * args.matrix_seeds,
            share["transfer"] * (args.race_share or 1.0),
        ),
        (f"continual runs ({args.rules} rules x {s} seeds, per task)", args.rules * s * n, share["continual"]),
    ]
    print(
        f"measured study: {args.store} ({share['budget']:,.0f} env steps per run); "
        f"training rate {rate:,.0f} env steps/s per one-core job, from {source}\n"
    )
    label = (
        "share of the budget used (measured; the matrix's scaled by --race-share)"
        if args.race_share
        else ("share of the budget used (measured)")
    )
    print(f"| stage | runs | {label} | env steps | core-hours |")
    print("|---|---:|---:|---:|---:|")
    total_steps = total_hours = 0.0
    for name, runs, used in rows:
        steps = runs * used * m
        total_steps, total_hours = total_steps + steps, total_hours + steps / rate / 3600
        print(f"| {name} | {runs} | {used:.2f} | {steps / 1e9:.2f}B | {steps / rate / 3600:,.0f} |")
    print(f"| **total** | | | **{total_steps / 1e9:.2f}B** | **{total_hours:,.0f}** |")
    worst = sum(runs for _, runs, _ in rows) * m / rate / 3600
    print(
        f"\nupper bound (every run spends its {m / 1e6:.0f}M): {worst:,.0f} core-hours; "
        f"on 64 parallel one-core jobs about {total_hours / 64 / 24:.1f} days"
    )


if __name__ == "__main__":
    main()
