"""Where a running study stands: per stage, its runs finished, paused or still to start, the env
steps spent, and the time left at the store's own measured rate.

    python tools/study_status.py [results/study_v3]

Stages are read off the store: scratch runs by seed group (the study's stages name them), the
matrix's transfers, and the continual runs per rule. The estimate of what is left uses the
protocol's budget (docs/study_v3.md) less what is spent, at the mean env steps/s of the store's
finished runs times two jobs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parents[1]
if str(PROJECT_ROOT) not in sys.path:
    sys.path.insert(0, str(PROJECT_ROOT))

from skill_builder.env.tasks import SCRATCH  # noqa: E402
from skill_builder.store.layout import load_summaries  # noqa: E402
from skill_builder.store.records import load_records  # noqa: E402

# study v3's stages (docs/study_v3.md): the scratch seeds of each, and the protocol's env-step budget
STAGES = {
    "reused (calibration)": ((0, 1, 2), 16.6e6),
    "scratch (bases)": ((3, 4), 11e6),
    "seeds": ((5, 6, 7, 8, 9, 10), 33e6),
}
MATRIX_BUDGET, CONTINUAL_BUDGET, TASKS = 20e6, 25e6, 10


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("store", type=Path, nargs="?", default=PROJECT_ROOT / "results" / "study_v3")
    args = parser.parse_args(argv)
    records, _ = load_records(args.store)
    rates = [r.steps_per_second for r in records if r.steps_per_second and r.machine]
    rate = 2 * sum(rates) / len(rates) if rates else float("nan")
    left = 0.0
    print(f"{'stage':<22} {'finished':>8} {'paused':>7} {'to start':>8} {'env steps':>12}")
    for name, (seeds, budget) in STAGES.items():
        runs = [r for r in records if r.base == SCRATCH and r.seed in seeds]
        done, paused = sum(r.outcome != "paused" for r in runs), sum(r.outcome == "paused" for r in runs)
        spent = sum(r.env_steps for r in runs)
        missing = TASKS * len(seeds) - len(runs)
        print(f"{name:<22} {done:>8} {paused:>7} {missing:>8} {spent:>12,}")
        left += max(budget - spent, 0) if name != "reused (calibration)" else 0
    transfers = [r for r in records if r.base != SCRATCH]
    spent = sum(r.env_steps for r in transfers)
    print(f"{'matrix (race)':<22} {len(transfers):>8} {'':>7} {'':>8} {spent:>12,}")
    summaries = load_summaries(args.store)
    continual = sum(s.totals.env_steps for s in summaries)
    print(f"{'continual':<22} {len(summaries):>8} {'':>7} {'':>8} {continual:>12,}")
    left += max(MATRIX_BUDGET - spent, 0) + max(CONTINUAL_BUDGET - continual, 0)
    hours = left / rate / 3600 if rate == rate else float("nan")
    print(f"left, at most about {left:,.0f} env steps: {hours:.1f} h at {rate:,.0f} env steps/s (two jobs, measured)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
