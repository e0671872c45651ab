"""Replay the race (skill_builder/plan/race.py) on the committed transfer curves of every store.

    python tools/replay_schedule.py [--margins 0 0.5] [--halving 0 10000 20000] [--gain 0 0.02]
    python tools/replay_schedule.py --doubt     # how sure each full matrix is of its tree

Per store and setting (seeds raced first; margin; the halving's first rung, 0 = no halving, its
signal an arm's success rate, then its mean return, at the rung; whether an arm below the
target's scratch curve at a rung stops too; and where the seeds not raced go: every seed of the
tree's edges, or the posterior rule, plan.race.SeedRule, at a least expected gain): the share of the
full matrix's transfer env steps the race spends (both counted to the threshold, as the plan
needs them; the scratch runs every plan needs are left out of both), how many edges were carried
on past the race, whether the race's optimal tree is the full matrix's, its regret (the tree's
expected total on the full matrix over the optimum's, minus 1) and the rank correlation of the
edge weights per target. Runs are deterministic, so the replay is what the race would have
measured. Writes the table to `--out` (markdown) as well, and the trade-off over every store
(mean share of the steps against the worst regret, per setting) into docs/race.md.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parents[1]
if str(PROJECT_ROOT) not in sys.path:
    sys.path.insert(0, str(PROJECT_ROOT))

from skill_builder.env.tasks import SCRATCH  # noqa: E402
from skill_builder.plan.costs import edge_costs, fill_scratch  # noqa: E402
from skill_builder.plan.curriculum import Curriculum, plan  # noqa: E402
from skill_builder.plan.race import (  # noqa: E402
    Halving,
    SeedRule,
    full_spent,
    rank_correlation,
    recorded_signals,
    run_race,
    tree_confidence,
)
from skill_builder.store.records import RunRecord, load_records  # noqa: E402

STORES = [
    "results/study_v2",
    "results/demo_prediction",
    *sorted(
        str(p.parent.relative_to(PROJECT_ROOT)) for p in PROJECT_ROOT.glob("results/transfer_fidelity/variants/*/runs")
    ),
]


def weights(records: list[RunRecord], tasks: list[str]) -> object:
    """The planner's expected-cost weights on `records` (a task without a scratch cost at the budget)."""
    budget = max(r.config.get("budget", {}).get("max_steps", 0) for r in records)
    return fill_scratch(edge_costs(records, tasks, "expected"), budget)


def optimal(records: list[RunRecord], tasks: list[str]) -> Curriculum:
    return plan(weights(records, tasks), "optimal", tasks=tasks)


def total_on(tree: Curriculum, full: object) -> float:
    """A tree's expected total on the full matrix's weights."""
    return float(sum(full.at[base, target] for target, base in tree.parent.items()))


Setting = tuple[int | None, float, int, bool, float | None]


def settings(
    first_seeds: list[int | None], margins: list[float], rungs: list[int], gains: list[float | None]
) -> list[Setting]:
    """(first seeds, margin, the halving's first rung, against scratch, extra seeds): without
    halving, the scratch arm does not apply; extra seeds None = every seed of the tree's edges, a
    number = the posterior rule at that least gain (only where some seeds are not raced)."""
    return [
        (s, m, f, vs, c)
        for s in first_seeds
        for m in margins
        for f in rungs
        for vs in ((False, True) if f else (False,))
        for c in (gains if s is not None else [None])
    ]


def replay_store(store: Path, grid: list[Setting]) -> list[dict[str, object]]:
    """One row per setting of `grid` for `store`."""
    records, _ = load_records(store)
    tasks = sorted({r.task for r in records if r.base != SCRATCH} | {r.base for r in records if r.base != SCRATCH})
    full_w = weights(records, tasks)
    best = optimal(records, tasks)
    full = full_spent(records, tasks)

    def tree_edges(recs: list[RunRecord]) -> list[tuple[str, str]]:
        return [(b, t) for t, b in optimal(recs, tasks).parent.items() if b != SCRATCH]

    signal, scratch = recorded_signals(store)
    rows = []
    for seeds, margin, first, vs_scratch, gain in grid:
        halving = Halving(signal, first, scratch=scratch if vs_scratch else None) if first else None
        rule = None if gain is None else (SeedRule(min_gain=gain), lambda recs: weights(recs, tasks))
        result = run_race(records, tasks, margin, tree_edges, seeds, halving, rule)
        race_w = weights(result.records, tasks)
        tree = plan(race_w, "optimal", tasks=tasks)
        rows.append(
            {
                "store": str(store.relative_to(PROJECT_ROOT)) if store.is_relative_to(PROJECT_ROOT) else str(store),
                "first_seeds": "all" if seeds is None else seeds,
                "margin": margin,
                "halving": first,
                "vs_scratch": vs_scratch,
                "extra": "tree" if gain is None else f"gain>={gain:.1%}",
                "spent": result.spent,
                "full": full,
                "share": result.spent / full if full else math.nan,
                "verified_edges": result.verified,
                "same_tree": tree.parent == best.parent,
                "regret": total_on(tree, full_w) / total_on(best, full_w) - 1,
                "rank_corr": rank_correlation(race_w, full_w),
            }
        )
    return rows


def doubt(store: Path) -> str:
    """One line: the store's optimal tree on all its records, its probability of being cheapest and
    its expected regret under the edges' posteriors (plan.race.tree_confidence)."""
    records, _ = load_records(store)
    tasks = sorted({r.task for r in records if r.base != SCRATCH} | {r.base for r in records if r.base != SCRATCH})
    c = tree_confidence(records, tasks, weights(records, tasks), SeedRule())
    name = store.relative_to(PROJECT_ROOT) if store.is_relative_to(PROJECT_ROOT) else store
    odds = f"cheapest in {c.probability:.0%} of the draws, expected regret {c.regret:.1%}"
    return f"{name}: the full matrix's tree is {odds}"


def markdown(rows: list[dict[str, object]]) -> str:
    lines = [
        "| store | first seeds | margin | halving from | vs scratch | extra seeds | env steps (race / full) | share "
        "| edges carried on | same tree | regret | rank corr. |",
        "|---|---:|---:|---:|---|---|---:|---:|---:|---|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['store']} | {r['first_seeds']} | {r['margin']:g} | {_rung(r['halving'])} "
            f"| {'yes' if r['vs_scratch'] else 'no'} | {r['extra']} | {r['spent']:,} / {r['full']:,} "
            f"| {r['share']:.0%} | "
            f"{r['verified_edges']} | {'yes' if r['same_tree'] else 'no'} | {r['regret']:.1%} | {r['rank_corr']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def _rung(first: object) -> str:
    return f"{int(first) // 1000}k" if first else "off"


def tradeoff(rows: list[dict[str, object]]) -> str:
    """Per setting, over every store: the mean share of the full matrix's steps, the worst and the
    mean regret, and the stores whose optimal tree the race recovered."""
    import pandas as pd

    frame = pd.DataFrame(rows)
    lines = [
        "| first seeds | margin | halving from | vs scratch | extra seeds | mean share | worst regret | mean regret "
        "| same tree |",
        "|---:|---:|---:|---|---|---:|---:|---:|---:|",
    ]
    keys = ["first_seeds", "margin", "halving", "vs_scratch", "extra"]
    for (seeds, margin, first, vs, extra), g in frame.groupby(keys, sort=False):
        lines.append(
            f"| {seeds} | {margin:g} | {_rung(first)} | {'yes' if vs else 'no'} | {extra} | {g['share'].mean():.0%} "
            f"| {g['regret'].max():.1%} "
            f"| {g['regret'].mean():.1%} | {int(g['same_tree'].sum())}/{len(g)} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--margins", type=float, nargs="+", default=[0.0, 0.5])
    rungs = [0, 10_000, 20_000, 25_000]
    parser.add_argument("--halving", type=int, nargs="+", default=rungs, help="first rung; 0: none")
    parser.add_argument("--first-seeds", type=int, nargs="+", default=[1, 0], help="0: every seed from the start")
    parser.add_argument(
        "--gain",
        type=float,
        nargs="+",
        default=[0, 0.01, 0.05],
        help="extra seeds: the least expected gain of one; 0: every seed of the tree's edges",
    )
    parser.add_argument("--stores", type=Path, nargs="+", default=[PROJECT_ROOT / s for s in STORES])
    parser.add_argument("--doc", type=Path, default=PROJECT_ROOT / "docs" / "race.md", help="its table is rebuilt")
    parser.add_argument("--out", type=Path, default=PROJECT_ROOT / "results" / "race_replay.md")
    parser.add_argument("--doubt", action="store_true", help="only the full matrices' doubt about their trees")
    args = parser.parse_args()
    if args.doubt:
        for store in args.stores:
            if store.exists():
                print(doubt(store.resolve()))
        return
    first = [s or None for s in args.first_seeds]
    gains = [c or None for c in args.gain]
    rows = [
        row
        for store in args.stores
        if store.exists()
        for row in replay_store(store.resolve(), settings(first, args.margins, args.halving, gains))
    ]
    text, summary = markdown(rows), tradeoff(rows)
    args.out.write_text(text)
    if args.doc.exists():
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from doc_tables import paste

        paste(args.doc, "race-tradeoff", summary)
    print(text + "\n" + summary + f"wrote {args.out}")


if __name__ == "__main__":
    main()
