"""Compare what two stores measured: every run's record and learning curve, every continual run.

    python tools/compare_stores.py STORE_A STORE_B     # exit 1 on a difference

Compared, per run folder (`runs/<base>__<task>/seed<k>`): the record's outcome, cost, env steps,
steps to each threshold and config hash, and the curve (env steps, episodes, success rate, mean
return); per continual run (`continual/<rule>/seed<k>`): the curriculum (parents, order, predicted
cost), the replans, each task's attempts (base, outcome, env steps) and the totals. Not compared:
timings, dates, hosts, paths and skill ids, which differ between any two runs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

PROJECT_ROOT = Path(__file__).resolve().parents[1]
if str(PROJECT_ROOT) not in sys.path:
    sys.path.insert(0, str(PROJECT_ROOT))

from skill_builder.store.layout import continual_dirs, run_dirs  # noqa: E402
from skill_builder.store.records import read_curve, read_record  # noqa: E402
from skill_builder.store.summary import ContinualSummary, read_summary  # noqa: E402

RECORD_FIELDS = ("outcome", "cost", "env_steps", "threshold_steps", "config_hash")
CURVE_COLUMNS = ["env_steps", "episodes", "success_rate", "mean_return"]


def runs(store: Path) -> dict[str, Any]:
    """Run folder (relative to the store) -> its record's fields and its curve's columns."""
    out = {}
    for folder in run_dirs(store):
        record = read_record(folder)
        # NaN (a mean return before the first episode) as None, so that equal rows compare equal
        curve = read_curve(folder)[CURVE_COLUMNS].round(9)
        curve = curve.astype(object).where(curve.notna(), None)
        fields = {k: getattr(record, k) for k in RECORD_FIELDS}
        out[str(folder.relative_to(store))] = {**fields, "curve": curve.to_dict("list")}
    return out


def _attempts(summary: ContinualSummary) -> dict[str, list[tuple[Any, ...]]]:
    return {task: [(a.base, a.outcome, a.env_steps) for a in info.attempts] for task, info in summary.per_task.items()}


def continual(store: Path) -> dict[str, Any]:
    """Continual run folder (relative to the store) -> what it planned, tried and spent."""
    out = {}
    for folder in continual_dirs(store):
        s = read_summary(folder)
        plan = {k: s.curriculum.get(k) for k in ("parent", "order", "predicted_cost")}
        replans = [(r.get("removed", r.get("base_not_reached")), r["curriculum"]["parent"]) for r in s.replans]
        totals = {k: getattr(s.totals, k) or 0 for k in ("env_steps", "attempts", "rejections")}
        out[str(folder.relative_to(store))] = {
            "curriculum": plan,
            "replans": replans,
            "attempts": _attempts(s),
            "totals": totals,
        }
    return out


def differences(a: Path, b: Path) -> list[str]:
    """One line per run or continual run that differs, or that only one store holds."""
    lines = []
    for kind, read in (("run", runs), ("continual run", continual)):
        left, right = read(a), read(b)
        for key in sorted(left.keys() | right.keys()):
            if key not in left or key not in right:
                lines.append(f"{kind} {key}: only in {a if key in left else b}")
            elif left[key] != right[key]:
                fields = [f for f in left[key] if left[key][f] != right[key].get(f)]
                lines.append(f"{kind} {key}: differs in {', '.join(fields)}")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("a", type=Path)
    parser.add_argument("b", type=Path)
    args = parser.parse_args(argv)
    for store in (args.a, args.b):
        if not (store / "runs").is_dir():
            print(f"error: {store} holds no runs/ folder: not a store", file=sys.stderr)
            return 2
    found = differences(args.a, args.b)
    n_runs, n_continual = len(run_dirs(args.a)), len(continual_dirs(args.a))
    for line in found:
        print(line)
    print(f"{n_runs} runs and {n_continual} continual runs compared: {len(found) or 'no'} difference(s)")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
