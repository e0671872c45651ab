"""Replay the rejection rules on every committed transfer curve and price what each decides.

Each recorded transfer (matrix runs and continual attempts, duplicates of one run counted once)
is replayed under no rejection, the paper's rule (`transfer.rejection_rule=paper`, today's margin
and patience) and the expected-cost rule (`expected`), against its target's scratch seeds in the
same store. A transfer given up at step r costs r plus the target's scratch cost (the fallback);
one carried on costs its steps to the threshold, or, when it never got there (capped or out of
budget), the steps it spent plus the fallback. A *good transfer lost* is one the rule gives up
although it went on to reach the threshold.

Curves are only whole where no rule stopped them: runs recorded with `transfer.rejection=false`
(the no-rejection ablation, transfer_fidelity's variants) are an unbiased sample; the runs the
paper's rule let through in the other stores are survivors of it (reported apart); the runs it
rejected end there, so on them only "the expected rule also gives up by then" can be told.

    python tools/replay_rejection.py [--patience 1 2 3] [--out results/rejection_replay.md]
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from skill_builder.analysis.metrics import paired_interval
from skill_builder.config import TransferConfig
from skill_builder.env.tasks import SCRATCH
from skill_builder.learn.jobs import scratch_curve, scratch_seeds
from skill_builder.rl.rejection import make_rule, replay
from skill_builder.store.layout import RECORD, continual_dirs, has_record, run_dirs, scratch_dirs
from skill_builder.store.records import RunRecord, read_curve, read_record

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"


@dataclass
class Transfer:
    store: Path
    record: RunRecord
    curve: pd.DataFrame

    @property
    def whole(self) -> bool:
        """Its curve was not cut short by a rejection."""
        return self.record.outcome != "rejected"

    @property
    def sample(self) -> str:
        if not self.whole:
            return "rejected by the paper rule (cut short)"
        if not self.record.config.get("transfer", {}).get("rejection", True):
            return "recorded without rejection"
        return "let through by the paper rule"


def stores() -> list[Path]:
    """Every committed store with transfer records (a folder holding runs/)."""
    found = {p.parents[3] for p in RESULTS.glob(f"**/runs/*/seed*/{RECORD}") if "calibration" not in p.parts}
    return sorted(s for s in found if any(run_dirs(s, "*", "*")))


def transfers(store: Path) -> list[Transfer]:
    """The store's transfer records: matrix runs and continual attempts; a transfer whose target
    has no scratch run in the store (nothing to replay it against or to price its fallback) is
    left out, and counted."""
    folders = [d for d in run_dirs(store) if not d.parent.name.startswith(f"{SCRATCH}__")]
    for run in continual_dirs(store, filename="attempts"):
        folders += [d for d in sorted((run / "attempts").glob("*")) if has_record(d)]
    out, unreferenced = [], 0
    for d in folders:
        r = read_record(d)
        if r.base in (SCRATCH, r.task) or r.outcome == "paused":
            continue
        if not scratch_dirs(store, r.task):
            unreferenced += 1
            continue
        out.append(Transfer(store, r, read_curve(d)))
    if unreferenced:
        print(f"{store}: {unreferenced} transfers left out, no scratch run of their target in the store")
    return out


def unique(runs: list[Transfer]) -> list[Transfer]:
    """One of each run: runs are deterministic, so a continual attempt that replays a matrix run,
    or a store that links another's runs, holds the very same run (same settings, same result)."""
    seen, out = set(), []
    for t in runs:
        r = t.record
        key = (r.base, r.task, r.seed, r.base_seed, r.config_hash, r.env_steps, r.cost, r.outcome)
        if key not in seen:
            seen.add(key)
            out.append(t)
    return out


def decide(t: Transfer, rule: str, patience: int, cache: dict) -> int | None:
    """The step at which `rule` gives `t` up before it reached the threshold (None: it does not)."""
    r, budget = t.record, t.record.config["budget"]
    key = (str(t.store), r.task, r.threshold)
    if key not in cache:
        cache[key] = (scratch_curve(t.store, r.task), scratch_seeds(t.store, r.task, r.threshold))
    reference, seeds = cache[key]
    offset, window = int(budget["rejection_offset"]), int(budget["success_window"])
    checker = make_rule(rule, reference, seeds, offset, window, TransferConfig().rejection_margin, patience)
    end = r.cost if r.cost is not None else r.env_steps
    return replay(checker, t.curve[t.curve["env_steps"] <= end]).rejected_at


def priced(t: Transfer, stop: int | None, fallback: float) -> tuple[float, bool]:
    """(env steps paid, a good transfer lost) when the transfer is given up at `stop`."""
    r = t.record
    if stop is not None:
        return stop + fallback, r.cost is not None
    return (float(r.cost), False) if r.cost is not None else (r.env_steps + fallback, False)


def evaluate(runs: list[Transfer], patience: list[int]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Per transfer, each rule's decision and price; per sample and rule, the totals."""
    cache: dict = {}
    rows = []
    for t in runs:
        r = t.record
        fallback = float(scratch_seeds(t.store, r.task, r.threshold).cost)
        row = {"store": str(t.store.relative_to(ROOT)), "pair": r.pair, "seed": r.seed, "sample": t.sample}
        row.update(outcome=r.outcome, cost=r.cost, end=r.env_steps, fallback=fallback)
        row["none"] = priced(t, None, fallback)[0] if t.whole else float("nan")
        for rule in ("paper", "expected"):
            for k in patience:
                stop = decide(t, rule, k, cache)
                paid, lost = priced(t, stop, fallback) if t.whole else (float("nan"), False)
                name = f"{rule} p{k}"
                row.update({f"{name} stop": stop, f"{name} paid": paid, f"{name} lost": lost})
        rows.append(row)
    table = pd.DataFrame(rows)
    summary = []
    for sample, part in table.groupby("sample"):
        for rule in ("none", *[f"{x} p{k}" for x in ("paper", "expected") for k in patience]):
            line = {"sample": sample, "rule": rule, "transfers": len(part)}
            if rule == "none":
                line.update(rejected=0, good_lost=0, paid=part["none"].sum(), saved=0.0, median_stop=float("nan"))
            else:
                line.update(
                    rejected=int(part[f"{rule} stop"].notna().sum()),
                    good_lost=int(part[f"{rule} lost"].sum()),
                    paid=part[f"{rule} paid"].sum(),
                    saved=part["none"].sum() - part[f"{rule} paid"].sum(),
                    median_stop=part[f"{rule} stop"].dropna().median()
                    if part[f"{rule} stop"].notna().any()
                    else float("nan"),
                )
            summary.append(line)
    return table, pd.DataFrame(summary)


def markdown(summary: pd.DataFrame) -> str:
    """The totals as a markdown table (env steps)."""
    lines = [
        "| curves | rule | transfers | given up | median step given up | good lost | env steps paid "
        "| saved vs no rejection |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for row in summary.itertuples(index=False):
        whole = not row.sample.startswith("rejected")
        paid = f"{row.paid:,.0f}" if whole else "-"
        saved = f"{row.saved:+,.0f}" if whole else "-"
        lost = row.good_lost if whole else "-"
        stop = "-" if pd.isna(row.median_stop) else f"{row.median_stop:,.0f}"
        cells = [row.sample, row.rule, row.transfers, row.rejected, stop, lost, paid, saved]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(lines)


def head_to_head(table: pd.DataFrame, patience: int) -> str:
    """The expected rule against the paper's on the unbiased curves: env steps it saves more,
    with a 95% interval, the transfers resampled in pairs."""
    part = table[table["sample"] == "recorded without rejection"]
    a, b = part[f"paper p{patience} paid"], part[f"expected p{patience} paid"]
    point, lo, hi = paired_interval(a.to_numpy(), b.to_numpy(), lambda u, v: (u - v).sum(axis=-1))
    verb = f"{point:,.0f} env steps fewer" if point >= 0 else f"{-point:,.0f} env steps more"
    return (
        f"- patience {patience}: on the {len(part)} curves recorded without rejection the expected rule pays "
        f"{verb} than the paper rule ({point / part['none'].sum():.1%} of what no rejection pays; paper minus "
        f"expected, 95% interval [{lo:,.0f}, {hi:,.0f}], transfers resampled in pairs)"
    )


def by_store(table: pd.DataFrame, patience: int) -> str:
    """Per store, the unbiased curves' totals under each rule (markdown)."""
    part = table[table["sample"] == "recorded without rejection"]
    lines = [
        f"| store (recorded without rejection) | transfers | no rejection | paper p{patience} (good lost) "
        f"| expected p{patience} (good lost) |",
        "|---|---:|---:|---:|---:|",
    ]
    for store, rows in part.groupby("store"):
        cells = [
            f"{rows[f'{r} p{patience} paid'].sum():,.0f} ({int(rows[f'{r} p{patience} lost'].sum())})"
            for r in ("paper", "expected")
        ]
        lines.append(f"| {store} | {len(rows)} | {rows['none'].sum():,.0f} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--stores", type=Path, nargs="+", default=None, help="default: every committed store")
    parser.add_argument("--patience", type=int, nargs="+", default=[TransferConfig().rejection_patience])
    parser.add_argument("--out", type=Path, default=RESULTS / "rejection_replay.md")
    args = parser.parse_args()
    runs = unique([t for s in (args.stores or stores()) for t in transfers(s)])
    table, summary = evaluate(runs, args.patience)
    text = "\n\n".join(
        [markdown(summary), "\n".join(head_to_head(table, k) for k in args.patience), by_store(table, args.patience[0])]
    )
    print(text)
    csv = args.out.with_suffix(".csv")
    table.to_csv(csv, index=False)
    args.out.write_text(
        "# Rejection rules replayed on the committed transfer curves\n\n"
        f"`python tools/replay_rejection.py` ({len(runs)} transfers from {table['store'].nunique()} stores; "
        f"per transfer in `{csv.name}`)\n\n{text}\n"
    )


if __name__ == "__main__":
    main()
