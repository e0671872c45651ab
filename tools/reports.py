"""Rebuild every committed study report from its records, or check that today's code rebuilds it.

    python tools/reports.py            # rebuild each report in place (results/<study>/report)
    python tools/reports.py --check    # rebuild into a temporary folder; exit 1 on a difference

The check compares the text files (CSV and Markdown); figures are drawn but not compared (PNG
bytes depend on the matplotlib build). Each store's report command is the one its study uses.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parents[1]
# store -> the overrides its report is built with
REPORTS = {
    "results/study_v2": ["experiment=study_v2"],
    "results/study_small": ["experiment=study_small"],
    "results/demo_prediction": ["store=results/demo_prediction"],
    "results/study_v2_online": ["experiment=study_v2", "store=results/study_v2_online"],
}


def report_args(store: str, out: Path) -> list[str]:
    """The arguments of `python -m skill_builder` (run from the project root) for `store`'s report into `out`."""
    return [*REPORTS[store], "mode=report", "logger=disabled", f"report_dir={out}"]


def build(store: str, out: Path) -> None:
    """`mode=report` of `store` into `out`."""
    args = [sys.executable, "-m", "skill_builder", *report_args(store, out)]
    done = subprocess.run(args, cwd=PROJECT_ROOT, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"report of {store} failed: {done.stderr.strip().splitlines()[-1:]}")


def _same(name: str, old: str | None, new: str | None) -> bool:
    """Markdown equal as text; CSV equal as tables up to float rounding (rtol 1e-9)."""
    if old is None or new is None or not name.endswith(".csv"):
        return old == new
    import io

    import pandas as pd

    a, b = pd.read_csv(io.StringIO(old)), pd.read_csv(io.StringIO(new))
    try:
        pd.testing.assert_frame_equal(a, b, check_exact=False, rtol=1e-9, check_dtype=False)
    except AssertionError:
        return False
    return True


def differences(store: str) -> list[str]:
    """The text files of `store`'s committed report that today's code writes differently (or not at all)."""
    committed = PROJECT_ROOT / store / "report"
    with tempfile.TemporaryDirectory() as tmp:
        build(store, Path(tmp))
        new = {p.name: p.read_text() for p in Path(tmp).iterdir() if p.suffix in (".csv", ".md")}
    old = {p.name: p.read_text() for p in committed.iterdir() if p.suffix in (".csv", ".md")}
    return sorted(name for name in old.keys() | new.keys() if not _same(name, old.get(name), new.get(name)))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", action="store_true", help="compare instead of rebuilding in place")
    parser.add_argument("stores", nargs="*", default=list(REPORTS), help="stores (default: every committed one)")
    args = parser.parse_args(argv)
    failed = 0
    for store in args.stores:
        if args.check:
            diff = differences(store)
            print(f"{store}: {'rebuilds identically' if not diff else 'differs in ' + ', '.join(diff)}")
            failed += bool(diff)
        else:
            build(store, PROJECT_ROOT / store / "report")
            print(f"{store}: rebuilt {store}/report")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
