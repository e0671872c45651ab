"""How well a zero-shot probe ranks a target's bases by what their transfer costs, on the
committed matrices.

    python tools/probe_rank.py [--out results/probe_rank.md] [STORE ...]

Every transfer record holds its zero-shot probe: `jumpstart`, the cloned policy's success rate
and mean return over the warm-up's episodes (8), before any policy update. Per store and target,
the bases are ranked by their probe (mean success over the edge's seeds, then mean return) and
by the planner's expected cost of the edge (plan.costs.edge_costs: failures priced); the table
gives the Spearman correlation of the two rankings (probe high against cost low: 1 is a perfect
ranking; also with the bases ranked by the probe's mean return alone), whether the probe's best
base is the cheapest, what picking it costs over the cheapest (regret), and its cost against
learning the target from scratch. The probe's own price is the episodes it runs: 8 episodes of
500 steps, 4,000 env steps per held skill.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import pandas as pd

PROJECT_ROOT = Path(__file__).resolve().parents[1]
if str(PROJECT_ROOT) not in sys.path:
    sys.path.insert(0, str(PROJECT_ROOT))

from skill_builder.env.tasks import SCRATCH  # noqa: E402
from skill_builder.plan.costs import edge_costs  # noqa: E402
from skill_builder.store.records import RunRecord, load_records  # noqa: E402

# the committed full matrices whose transfer records hold the probe (study_small's predate it)
STORES = ["results/study_v2", "results/demo_prediction"]


def probes(records: list[RunRecord]) -> pd.DataFrame:
    """Per (base, target) transfer edge: its seeds' mean probe success and return."""
    rows = [
        {"base": r.base, "target": r.task, "success": r.jumpstart["success_rate"], "ret": r.jumpstart["mean_return"]}
        for r in records
        if r.base not in (SCRATCH, r.task) and "@" not in r.base and r.jumpstart
    ]
    frame = pd.DataFrame(rows, columns=["base", "target", "success", "ret"])
    return frame.groupby(["base", "target"], as_index=False).mean()


def target_rows(store: str) -> list[dict[str, object]]:
    """One row per target of `store` with at least two probed bases."""
    records, _ = load_records(PROJECT_ROOT / store)
    tasks = sorted({r.task for r in records})
    weights = edge_costs(records, tasks, "expected")
    probed = probes(records)
    out = []
    for target, group in probed.groupby("target"):
        group = group.assign(cost=[weights.at[b, target] for b in group["base"]]).dropna(subset=["cost"])
        if len(group) < 2:
            continue
        by_probe = group.sort_values(["success", "ret"], ascending=False)
        probe_rank = pd.Series(range(len(by_probe)), index=by_probe["base"])
        cost_rank = group.set_index("base")["cost"].rank()
        by_return = group.set_index("base")["ret"].rank(ascending=False)
        top, cost = by_probe["base"].iloc[0], group.set_index("base")["cost"]
        out.append(
            {
                "store": store,
                "target": target,
                "bases": len(group),
                "spearman": _spearman(probe_rank, cost_rank),
                "spearman_return": _spearman(by_return, cost_rank),
                "top_is_cheapest": cost[top] <= cost.min(),
                "regret": cost[top] / cost.min() - 1,
                "top_vs_scratch": cost[top] / weights.at[SCRATCH, target],
            }
        )
    return out


def _spearman(a: pd.Series, b: pd.Series) -> float:
    """Rank correlation of two rankings of the same bases (NaN if either has no spread)."""
    a, b = a.rank(), b.reindex(a.index).rank()
    if a.nunique() < 2 or b.nunique() < 2:
        return math.nan
    return float(a.corr(b))


def markdown(rows: list[dict[str, object]]) -> str:
    """The per-target table and, per store, the means."""
    table = pd.DataFrame(rows)
    lines = [
        "| store | target | bases | Spearman | Spearman, return alone | probe's best is the cheapest | regret "
        "| its cost / scratch |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['store']} | {r['target']} | {r['bases']} | {r['spearman']:.2f} | {r['spearman_return']:.2f} | "
            f"{'yes' if r['top_is_cheapest'] else 'no'} | {r['regret']:.0%} | {r['top_vs_scratch']:.2f} |"
        )
    lines += [
        "",
        "| store | targets | mean Spearman | return alone | probe's best is the cheapest | mean regret |",
        "|---|---|---|---|---|---|",
    ]
    for store, part in table.groupby("store", sort=False):
        lines.append(
            f"| {store} | {len(part)} | {part['spearman'].mean():.2f} | {part['spearman_return'].mean():.2f} | "
            f"{int(part['top_is_cheapest'].sum())} of "
            f"{len(part)} | {part['regret'].mean():.0%} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("stores", nargs="*", default=STORES)
    parser.add_argument("--out", type=Path, default=None, help="also write the tables here (markdown)")
    args = parser.parse_args(argv)
    text = markdown([row for store in args.stores for row in target_rows(store)])
    print(text, end="")
    if args.out is not None:
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
