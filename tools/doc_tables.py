"""Paste generated tables into the docs between markers, so the docs' numbers are never typed by hand.

    python tools/doc_tables.py [--report results/study_v2/report/summary.md] [--doc docs/results.md]

The block of docs/results.md between `<!-- study-v2-continual -->` and `<!-- /study-v2-continual -->`
is replaced by the report's sections "Continual runs", "Where the steps went", "Ablation: no
rejection" and "The paper's claims", as `mode=report` wrote them: the page's numbers are the
report's, never typed by hand. (`--readme` is the old name of `--doc`.)
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# (heading prefix in summary.md, the line the page puts above its table)
SECTIONS = (
    ("## Continual runs at threshold", "Continual runs at 0.9 (95% bootstrap intervals over seeds, rliable):"),
    ("## Where the steps went", "Where the steps went (mean per run):"),
    ("## Ablation: no rejection", "No rejection (optimal, the same seeds; the difference is paired by seed):"),
    ("## The paper's claims", "The paper's claims, checked on the records:"),
)


def sections(report: str) -> dict[str, str]:
    """Each `## ` section's body (tables and text), by its heading line."""
    parts = re.split(r"^(## .*)$", report, flags=re.M)
    return {parts[i].strip(): parts[i + 1].strip() for i in range(1, len(parts) - 1, 2)}


def block(report: str) -> str:
    found = sections(report)
    out = []
    for prefix, intro in SECTIONS:
        heading = next((h for h in found if h.startswith(prefix)), None)
        if heading is None:
            continue
        table = "\n".join(line for line in found[heading].splitlines() if line.startswith("|"))
        out += [intro, "", table, ""]
    return "\n".join(out).rstrip() + "\n"


def paste(doc: Path, name: str, text: str) -> None:
    """Replace the block of `doc` between `<!-- name -->` and `<!-- /name -->` by `text`."""
    start, end = f"<!-- {name} -->", f"<!-- /{name} -->"
    page = doc.read_text()
    if start not in page or end not in page:
        raise SystemExit(f"{doc}: markers {start} ... {end} not found")
    head, rest = page.split(start, 1)
    _, tail = rest.split(end, 1)
    doc.write_text(head + start + "\n" + text.rstrip() + "\n" + end + tail)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--report", type=Path, default=ROOT / "results/study_v2/report/summary.md")
    parser.add_argument("--doc", "--readme", dest="doc", type=Path, default=ROOT / "docs" / "results.md")
    args = parser.parse_args()
    paste(args.doc, "study-v2-continual", block(args.report.read_text()))
    print(f"{args.doc}: study tables replaced from {args.report}")


if __name__ == "__main__":
    main()
