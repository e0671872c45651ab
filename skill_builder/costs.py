"""Transfer costs: every run record of a store -> the matrices C and A.

C[base -> target] is the env steps until the success threshold was first reached
(warm-up included); A = C / C[scratch -> target]. Rows: `scratch` then every task;
columns: every target task. A failed transfer (rejected, or budget spent) is NaN.
Plain data only: no SB3, no MuJoCo.
"""

from __future__ import annotations

import logging
import re
from pathlib import Path

import numpy as np
import pandas as pd

from .errors import UserError
from .io import write_atomic
from .records import RunRecord, read_record
from .tasks import SCRATCH

log = logging.getLogger(__name__)
_SEED_DIR = re.compile(r"^seed\d+$")


def load_records(root: Path) -> tuple[list[RunRecord], list[tuple[Path, str]]]:
    """Every record under `root/runs/*/seed*/`; unreadable ones are returned as problems."""
    records, problems = [], []
    for path in sorted(Path(root).glob("runs/*/seed*/record.json")):
        if not _SEED_DIR.match(path.parent.name):
            continue
        try:
            records.append(read_record(path.parent))
        except Exception as ex:
            problems.append((path, " ".join(str(ex).split())))
    for path, why in problems:
        log.warning("skipped unreadable record %s: %s", path, why)
    return records, problems


def _cost_at(r: RunRecord, threshold: float | None) -> float:
    if threshold is None or abs(threshold - r.threshold) < 1e-9:
        return float(r.cost) if r.cost is not None else np.nan
    step = r.threshold_steps.get(f"{threshold:g}")
    return float(step) if step is not None else np.nan


def cost_matrix(
    records: list[RunRecord], tasks: list[str] | None = None, threshold: float | None = None
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The cost matrix C (mean over the seeds that reached the threshold; NaN if none did)
    and the matching count matrix (how many seeds reached it, of how many ran)."""
    if tasks is None:
        tasks = sorted({r.task for r in records} | {r.base for r in records if r.base != SCRATCH})
    index = [SCRATCH, *tasks]
    costs = pd.DataFrame(np.nan, index=index, columns=tasks, dtype=float)
    counts = pd.DataFrame("", index=index, columns=tasks, dtype=object)
    groups: dict[tuple[str, str], list[float]] = {}
    for r in records:
        if r.base in index and r.task in tasks:
            groups.setdefault((r.base, r.task), []).append(_cost_at(r, threshold))
    for (base, task), values in groups.items():
        ok = [v for v in values if not np.isnan(v)]
        costs.loc[base, task] = float(np.mean(ok)) if ok else np.nan
        counts.loc[base, task] = f"{len(ok)}/{len(values)}"
    costs.index.name = counts.index.name = "base"
    return costs, counts


def ratio_matrix(costs: pd.DataFrame) -> pd.DataFrame:
    """A = C / C[scratch -> target], column by column."""
    ratios = costs.div(costs.loc[SCRATCH], axis=1)
    ratios.index.name = "base"
    return ratios


def write_matrix(frame: pd.DataFrame, path: Path) -> None:
    """CSV with first column `base`; failures are empty cells."""
    write_atomic(Path(path), frame.to_csv(index=True, index_label="base", float_format="%.6g"))


def read_matrix(path: Path, tasks: list[str] | None = None) -> pd.DataFrame:
    """Read and validate a cost-matrix CSV (as written by `write_matrix`)."""
    path = Path(path)
    if not path.exists():
        raise UserError(f"matrix file {path} does not exist")
    try:
        raw = pd.read_csv(path, dtype=str, keep_default_na=False)
    except Exception as ex:
        raise UserError(f"matrix file {path} is not a readable CSV: {ex}") from ex
    if raw.empty or raw.columns[0] != "base":
        raise UserError(
            f"matrix file {path}: first column must be 'base', got '{raw.columns[0] if len(raw.columns) else ''}'"
        )
    raw = raw.set_index("base")
    if SCRATCH not in raw.index:
        raise UserError(f"matrix file {path}: no '{SCRATCH}' row; rows are {', '.join(raw.index)}")
    costs = pd.DataFrame(index=raw.index, columns=raw.columns, dtype=float)
    for base in raw.index:
        for task in raw.columns:
            cell = raw.loc[base, task].strip()
            if cell == "" or cell.lower() == "nan":
                costs.loc[base, task] = np.nan
                continue
            try:
                value = float(cell)
            except ValueError:
                raise UserError(
                    f"matrix file {path}: non-numeric cost '{cell}' at {base} -> {task}; costs are env steps"
                ) from None
            if value < 0 or not np.isfinite(value):
                raise UserError(f"matrix file {path}: bad cost {cell} at {base} -> {task}; costs must be >= 0")
            costs.loc[base, task] = value
    if tasks is not None:
        missing = [t for t in tasks if t not in costs.columns]
        extra = [t for t in costs.columns if t not in tasks]
        if missing or extra:
            raise UserError(
                f"matrix file {path}: its tasks differ from the task set "
                f"(missing: {', '.join(missing) or 'none'}; not in the task set: {', '.join(extra) or 'none'})"
            )
        costs = costs.reindex(index=[SCRATCH, *[t for t in tasks if t in costs.index]], columns=tasks)
    costs.index.name = "base"
    return costs
