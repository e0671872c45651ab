"""How well the predictive distribution (skill_builder/plan/predict.py) covers a store's continual runs.

    python tools/check_prediction.py [--store results/study_v2] [--runs STORE ...] [--rule optimal]
        [--in-sample 0 1 2] [--draws 2000] [--prior-strength 2]

Simulates the rule's continual runs on the records of `--store` and reports, for three kinds of
seed apart, how many totals fall in the 90% and 50% predictive intervals and the mean of
actual / predicted mean:

- in-sample: the seeds whose transfers replay the matrix's own runs (`--in-sample`, the
  matrix's base seeds); their scratch runs are in the records too;
- new transfers: the other seeds with a scratch run in the records (their transfers are new,
  their scratch runs are among those the prediction is made from);
- new: seeds none of whose runs is in the records (every transfer and scratch run new). For
  them the mean total is also checked against the predictive interval of a mean of that many
  runs (Model.simulate_mean: the runs of one study share the edges' success probabilities).

The continual runs are read from `--runs` (default: the store and its out_of_sample store).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

PROJECT_ROOT = Path(__file__).resolve().parents[1]
if str(PROJECT_ROOT) not in sys.path:
    sys.path.insert(0, str(PROJECT_ROOT))

from skill_builder.analysis import metrics  # noqa: E402
from skill_builder.env.tasks import SCRATCH  # noqa: E402
from skill_builder.plan.costs import edge_costs, fill_scratch  # noqa: E402
from skill_builder.plan.predict import Model  # noqa: E402
from skill_builder.store.layout import load_summaries  # noqa: E402
from skill_builder.store.records import load_records  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--store", type=Path, default=PROJECT_ROOT / "results" / "study_v2")
    parser.add_argument("--runs", type=Path, nargs="*", default=None, help="stores holding the continual runs")
    parser.add_argument("--rule", default="optimal")
    parser.add_argument("--in-sample", type=int, nargs="*", default=[0, 1, 2])
    parser.add_argument("--draws", type=int, default=2000)
    parser.add_argument("--prior-strength", type=float, default=2.0)
    args = parser.parse_args()
    records, _ = load_records(args.store)
    summaries = load_summaries(args.store, args.rule)
    tasks = list(summaries[0].tasks)
    budget = max(r.config.get("budget", {}).get("max_steps", 0) for r in records)
    weights = fill_scratch(edge_costs(records, tasks, "expected"), budget)
    model = Model(records, tasks, args.prior_strength)
    p = model.simulate(weights, args.rule, args.draws, seed=0).to_dict()
    print(
        f"{args.store.name}, {args.rule}: predictive mean {p['mean']:,.0f}, 50% [{p['lo50']:,.0f}, "
        f"{p['hi50']:,.0f}], 90% [{p['lo90']:,.0f}, {p['hi90']:,.0f}] ({args.draws} draws, prior strength "
        f"{args.prior_strength:g}; the records' own maximum-likelihood strength: {model.fitted_prior_strength():.2g})"
    )
    runs = args.runs if args.runs is not None else [args.store, args.store / "out_of_sample"]
    summaries = [s for store in runs if store.exists() for s in load_summaries(store, args.rule)]
    totals = {s.seed: s.totals.env_steps for s in summaries}
    planned = {s.seed: s.totals.predicted for s in summaries}
    unfinished = sorted(s.seed for s in summaries if s.totals.all_reached is False)
    scratch_seeds = {r.seed for r in records if r.base == SCRATCH}
    groups = {
        "in-sample": [s for s in totals if s in args.in_sample],
        "new transfers": [s for s in totals if s not in args.in_sample and s in scratch_seeds],
        "new": [s for s in totals if s not in scratch_seeds],
    }
    earlier = [totals[s] / p["mean"] for s in groups["new transfers"]]
    if len(earlier) > 1:
        n = max(len(groups["new"]), 10)
        shift, sd = metrics.detectable_difference(earlier, n), np.std(earlier, ddof=1)
        print(
            f"design: from the spread of the new-transfer seeds' actual / predicted (sd {sd:.2f}), {n} new "
            f"seeds detect a mean ratio off 1 by {shift:.2f} or more with 80% power (two-sided 5%)"
        )
    for name, seeds in groups.items():
        if not seeds:
            continue
        seeds = sorted(seeds)
        v = [totals[s] for s in seeds]
        in90 = sum(p["lo90"] <= x <= p["hi90"] for x in v)
        in50 = sum(p["lo50"] <= x <= p["hi50"] for x in v)
        lo, hi = metrics.interval([x / p["mean"] for x in v])
        point = [totals[s] / planned[s] for s in seeds if planned.get(s)]
        print(
            f"{name} seeds {seeds}: in the 90% interval {in90}/{len(v)}, in the 50% {in50}/{len(v)}, "
            f"mean actual / predicted mean {np.mean(v) / p['mean']:.2f} [{lo:.2f}, {hi:.2f}] (95% bootstrap); "
            f"actual / the plan's point estimate {np.mean(point):.2f}"
        )
        print("  " + ", ".join(f"{s}: {totals[s]:,.0f} ({totals[s] / p['mean']:.2f})" for s in seeds))
        if name == "new" and len(v) > 1:
            m = Model(records, tasks, args.prior_strength).simulate_mean(weights, args.rule, len(v), args.draws // 4)
            lo, hi = m.interval(0.9)
            inside = "inside" if lo <= np.mean(v) <= hi else "outside"
            band = f"[{lo:,.0f}, {hi:,.0f}]"
            print(f"  their mean {np.mean(v):,.0f}: {inside} the 90% interval of a mean of {len(v)} runs {band}")
    for name in ("new transfers", "new"):
        print(
            f"{name} seeds, transfer attempts by edge: {_attempts([s for s in summaries if s['seed'] in groups[name]])}"
        )
    if unfinished:
        print(f"seeds that did not learn every task (totals used as they are): {unfinished}")


def _attempts(summaries: list[dict]) -> str:
    """Every transfer attempt of these continual runs, counted by edge and outcome."""
    counts: dict[str, dict[str, int]] = {}
    for s in summaries:
        for task, info in s.per_task.items():
            for a in info.attempts:
                if a.base not in (SCRATCH, "library"):
                    edge = counts.setdefault(f"{a['base']} -> {task}", {})
                    edge[a.outcome] = edge.get(a.outcome, 0) + 1
    return "; ".join(f"{e}: " + ", ".join(f"{n} {o}" for o, n in sorted(c.items())) for e, c in sorted(counts.items()))


if __name__ == "__main__":
    main()
