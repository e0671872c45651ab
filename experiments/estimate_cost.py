"""Estimate the compute of the full-scale MT10 study (the current protocol) from what was measured.

Reads a reduced-scale study's records (the share of its per-run budget each kind of run used:
scratch runs, matrix transfers with their cap, continual runs per task learned) and a training
rate, and scales them to the paper's setting: 10 tasks, 12M env steps per run, 3 scratch seeds,
`--matrix-seeds` base seeds per edge, 4 rules x `--seeds` continual runs. Prints a markdown table.

    python experiments/estimate_cost.py [--store results/study_v2] [--bench outputs/bench/bench.json] [--rate N]
    python experiments/estimate_cost.py --race-share 0.30   # the matrix measured by the race instead

`--race-share` scales the matrix stage by the share of the full matrix's transfer steps a race
spends, as `experiments/replay_schedule.py` measures it on the committed stores (docs/race.md).

The rate is the benchmark's mean `train` rate when its JSON exists (`make bench` writes it), else
`--rate` (default 1,400 env steps/s per one-core job: the low end of the default preset's rate
measured by `make bench` on a 2-core VM).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from skill_builder.env.tasks import SCRATCH  # noqa: E402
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
    per_task = [s["totals"]["env_steps"] / budget / len(s["tasks"]) for s in summaries if s.get("tasks")]
    return {
        "budget": float(budget),
        "scratch": float(np.mean([r.env_steps / budget for r in records if r.base == SCRATCH])),
        "transfer": float(np.mean([r.env_steps / budget for r in records if r.base != SCRATCH])),
        "continual": float(np.mean(per_task)) if per_task else 1.0,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--store", type=Path, default=ROOT / "results" / "study_v2")
    parser.add_argument("--bench", type=Path, default=ROOT / "outputs" / "bench" / "bench.json")
    parser.add_argument("--rate", type=float, default=DEFAULT_RATE, help="env steps/s per job without a bench JSON")
    parser.add_argument("--tasks", type=int, default=10)
    parser.add_argument("--seeds", type=int, default=3, help="scratch seeds and continual seeds per rule")
    parser.add_argument("--matrix-seeds", type=int, default=3, help="base seeds per edge of the matrix")
    parser.add_argument("--max-steps", type=float, default=12e6)
    parser.add_argument("--race-share", type=float, default=None, help="the race's share of the matrix's steps")
    args = parser.parse_args()
    if args.race_share is not None and not 0 < args.race_share <= 1:
        parser.error(f"--race-share={args.race_share} must be in (0, 1]")

    share = shares(args.store)
    rate, source = training_rate(args.bench, args.rate)
    n, s, m = args.tasks, args.seeds, args.max_steps
    rows = [
        ("scratch runs", n * s, share["scratch"]),
        (
            f"matrix transfers (every ordered pair, {args.matrix_seeds} base seeds)"
            + (f", raced: {args.race_share:.0%} of their steps" if args.race_share else ""),
            n * (n - 1) * args.matrix_seeds,
            share["transfer"] * (args.race_share or 1.0),
        ),
        (f"continual runs (4 rules x {s} seeds, per task)", 4 * s * n, share["continual"]),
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
