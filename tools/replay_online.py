"""Replay the online curriculum (skill_builder/plan/online.py) on the committed full matrices,
every env step counted, against the scratch rule and the optimal rule with its matrix included.

    python tools/replay_online.py [--out results/online_replay.md] [--choose results/study_v2]

Per store, transfer seed s and setting, the online learner starts with an empty library and, task
by task (the task set's order, or the least known first), probes the tasks it holds on the next
one (the probe is the transfer record's `jumpstart`), races its best candidates beside the
target's scratch run of seed s (the recorded curves: runs are deterministic, so a run stopped at
k steps is the prefix of the recorded one) and keeps the winner. Its end-to-end cost is every
probe and every arm's steps. The stand-in: a held task's skill is the store's scratch skill of
that task (seed s), whatever the online learner learned it from.

Against: the scratch rule (seed s's scratch run of every task: what `curriculum=scratch` pays,
nothing else), and the optimal rule end to end: every run of the store's matrix that its plan was
made on (the scratch runs of every seed and every transfer, to its threshold) plus the transfer
attempts of its continual run of seed s (its scratch attempts reuse the matrix's runs); the
scratch runs counted are those of the matrix's seeds, not the ones a study adds for its rules.

The settings are chosen on one store (`--choose`) and reported on the others apart.
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import sys
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parents[1]
if str(PROJECT_ROOT) not in sys.path:
    sys.path.insert(0, str(PROJECT_ROOT))

from skill_builder.config import OnlineConfig  # noqa: E402
from skill_builder.env.tasks import SCRATCH  # noqa: E402
from skill_builder.plan.online import Outcome, next_task, race_task  # noqa: E402
from skill_builder.plan.race import full_spent, recorded_signals, spent_at  # noqa: E402
from skill_builder.store.layout import continual_dir  # noqa: E402
from skill_builder.store.records import RunRecord, load_records  # noqa: E402
from skill_builder.store.summary import read_summary  # noqa: E402

STORES = ["results/study_v2", "results/demo_prediction"]


def grid() -> list[OnlineConfig]:
    """The settings replayed: candidates raced, the probe gate, the first rung, the margin, the order."""
    values = itertools.product([1, 2, 3], [-1.0, 0.0], [10_000, 25_000], [0.0, 0.5], ["given", "least_known"])
    return [OnlineConfig(c, g, first_rung=f, margin=m, order=o) for c, g, f, m, o in values]


def learn_online(runs: dict[tuple[str, str], RunRecord], tasks: list[str], rule: OnlineConfig, signal) -> list[Outcome]:
    """The online learner on one seed's runs ((base, target) -> record; base scratch or a task).
    Order `given` probes the held skills on the next task only (a raced one's probe is its
    transfer's warm-up); `least_known` probes every held skill on every task still to learn, each
    pair once, to choose the next task."""
    held: list[str] = []
    paid: set[tuple[str, str]] = set()
    out = []
    while len(held) < len(tasks):
        todo = [t for t in tasks if t not in held]
        probes = {
            (h, t): _probe(runs[(h, t)]) for h in held for t in (todo if rule.order == "least_known" else todo[:1])
        }
        task = next_task(todo, probes, rule)
        arms = {h: runs[(h, task)] for h in held} | {SCRATCH: runs[(SCRATCH, task)]}
        mine = {h: probes[(h, task)] for h in held}
        if rule.order == "given":
            outcome = race_task(task, arms, mine, rule, signal)
        else:
            new = [pair for pair in probes if pair not in paid]
            paid.update(new)
            outcome = race_task(task, arms, mine, rule, signal, probed=len(new))
        out.append(outcome)
        held.append(task)
    return out


def _probe(record: RunRecord) -> tuple[float, float]:
    return float(record.jumpstart["success_rate"]), float(record.jumpstart["mean_return"])


def seed_runs(records: list[RunRecord], tasks: list[str], seed: int) -> dict[tuple[str, str], RunRecord] | None:
    """Seed `seed`'s scratch run of every task and transfer of every ordered pair (None: one missing)."""
    runs = {(r.base, r.task): r for r in records if r.seed == seed and r.base in (SCRATCH, *tasks) and r.base != r.task}
    wanted = [(SCRATCH, t) for t in tasks] + [(b, t) for b in tasks for t in tasks if b != t]
    if any(w not in runs or (w[0] != SCRATCH and not runs[w].jumpstart) for w in wanted):
        return None
    return runs


def optimal_end_to_end(store: Path, records: list[RunRecord], tasks: list[str], seed: int) -> float | None:
    """The optimal rule's every env step for seed `seed`: the matrix's runs and its continual
    run's transfer attempts (None: the store has no such run)."""
    folder = continual_dir(store, "optimal", seed)
    if not (folder / "summary.json").exists():
        return None
    summary = read_summary(folder)
    matrix_seeds = {r.seed for r in records if r.base in tasks}
    scratch = sum(spent_at(r) for r in records if r.base == SCRATCH and r.task in tasks and r.seed in matrix_seeds)
    attempts = sum(a.env_steps for t in summary.per_task.values() for a in t.attempts if a.base != SCRATCH)
    return float(scratch + full_spent(records, tasks) + attempts)


def replay_store(store: str, rules: list[OnlineConfig]) -> list[dict[str, object]]:
    """One row per setting: the mean over seeds of online / scratch and optimal (end to end) / scratch."""
    path = PROJECT_ROOT / store
    records, _ = load_records(path)
    tasks = sorted({r.task for r in records if r.base != SCRATCH})
    signal, _ = recorded_signals(path)
    by_seed = {s: seed_runs(records, tasks, s) for s in sorted({r.seed for r in records})}
    by_seed = {s: runs for s, runs in by_seed.items() if runs is not None}
    scratch = {s: sum(spent_at(runs[(SCRATCH, t)]) for t in tasks) for s, runs in by_seed.items()}
    rows = []
    for rule in rules:
        ratios, transfers, probes = [], 0, 0
        for s, runs in by_seed.items():
            outcomes = learn_online(runs, tasks, rule, signal)
            ratios.append(sum(o.env_steps for o in outcomes) / scratch[s])
            transfers += sum(o.base != SCRATCH for o in outcomes)
            probes += sum(o.probe_steps for o in outcomes)
        rows.append(
            {
                "store": store,
                "rule": rule,
                "seeds": len(by_seed),
                "online": statistics.mean(ratios),
                "worst": max(ratios),
                "transfers": transfers / len(by_seed),
                "probe_steps": probes / len(by_seed),
            }
        )
    optimal = {s: optimal_end_to_end(path, records, tasks, s) for s in by_seed}
    known = [o / scratch[s] for s, o in optimal.items() if o is not None]
    for row in rows:
        row["optimal_e2e"] = statistics.mean(known) if known else float("nan")
    return rows


def _setting(rule: OnlineConfig) -> str:
    gate = "any" if rule.min_probe < 0 else f">{rule.min_probe:g}"
    return (
        f"{rule.candidates} cand., probe {gate}, rung {rule.first_rung // 1000}k, margin {rule.margin:g}, {rule.order}"
    )


def markdown(rows: list[dict[str, object]], chosen: str, top: int) -> str:
    """The `top` settings on the choosing store (one of each set that decides alike), and the best
    that races each number of candidates whatever their probe; each on every store."""
    mine = sorted((r for r in rows if r["store"] == chosen), key=lambda r: r["online"])
    ranked, seen = [], set()
    for r in mine:  # settings that decide alike on every store are listed once, the first
        same = tuple(round(x["online"], 6) for x in rows if x["rule"] == r["rule"])
        if same not in seen and len(ranked) < top:
            seen.add(same)
            ranked.append(r)
    for n in sorted({r["rule"].candidates for r in mine}):  # the best that races n candidates whatever their probe
        ranked += [next(r for r in mine if r["rule"].candidates == n and r["rule"].min_probe < 0)]
    lines = [
        "| store | setting | seeds | online / scratch (mean, worst) | tasks from a transfer | probe steps "
        "| optimal end to end / scratch |",
        "|---|---|---|---|---|---|---|",
    ]
    for best in ranked:
        for r in [x for x in rows if x["rule"] == best["rule"]]:
            lines.append(
                f"| {r['store']}{' (chose)' if r['store'] == chosen else ''} | {_setting(r['rule'])} | "
                f"{r['seeds']} | {r['online']:.2f}, {r['worst']:.2f} | {r['transfers']:.1f} | "
                f"{r['probe_steps']:,.0f} | {r['optimal_e2e']:.2f} |"
            )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("stores", nargs="*", default=STORES)
    parser.add_argument("--choose", default=STORES[0], help="the store the settings are ranked on")
    parser.add_argument("--top", type=int, default=5, help="how many of the best settings to list")
    parser.add_argument("--out", type=Path, default=None, help="also write the table here (markdown)")
    args = parser.parse_args(argv)
    rows = [row for store in args.stores for row in replay_store(store, grid())]
    text = markdown(rows, args.choose, args.top)
    print(text, end="")
    if args.out is not None:
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
