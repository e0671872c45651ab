"""Transfer costs: every run record of a store -> per-pair distributions and edge weights.

C[base -> target] is the env steps until the success threshold was first reached (warm-up
included); A = C / C[scratch -> target]. Rows: `scratch` then every task; columns: every target
task. Each run is one sample of its pair: reached (its steps to the threshold) or not (the env
steps it spent, a censored sample). Two cost models turn the samples into edge weights:

- `expected`: the expected env steps to learn the target when starting by trying that base,
  p * C_success + (1 - p) * (C_failure + C_scratch(target)); the scratch edge is the censored
  mean (an unreached scratch seed counts the steps it spent: it keeps its skill).
- `paper`: the mean over the successes; a pair that never succeeded is no edge (NaN), a task
  none of whose scratch seeds reached the threshold costs the budget.

Plain data only: no SB3, no MuJoCo.
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import logging
import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from skill_builder.config import COST_MODELS
from skill_builder.env.tasks import SCRATCH
from skill_builder.errors import UserError
from skill_builder.store.files import write_atomic
from skill_builder.store.records import RunRecord

log = logging.getLogger(__name__)

FAILURES = ("rejected", "budget", "capped")
PAIR_COLUMNS = [
    "base",
    "target",
    "attempts",
    "successes",
    "p",
    "cost_success",
    "steps_failure",
    "rejected",
    "budget",
    "capped",
    "stopped",
    "base_seeds",
    "scratch",
    "expected",
    "ratio",
]


def with_bases(records: list[RunRecord], bases: dict[str, str], drop: Iterable[str] = ()) -> list[RunRecord]:
    """The records as one continual run sees them when some tasks hold other skills than the
    store's scratch skills (an initial library): a record whose base is a key of `bases` (a
    library skill's label, see library.py) counts as an edge from its value (the task), and the
    store's own transfers from those tasks and from the tasks in `drop` are left out."""
    mine = set(bases.values()) | set(drop)
    out = []
    for r in records:
        if r.base in bases:
            out.append(dataclasses.replace(r, base=bases[r.base]))
        elif r.base not in mine:
            out.append(r)
    return out


@dataclass(frozen=True)
class Sample:
    """One run seen at one threshold: `steps` to the threshold if `reached`, else the env steps
    the run spent (censored). `kind` is success, rejected, budget, capped or stopped (the run
    ended on success at a lower threshold, so it never tried for this one)."""

    reached: bool
    steps: float
    kind: str


def sample(r: RunRecord, threshold: float | None = None) -> Sample | None:
    """`r` at `threshold` (None: the record's own); None when the record cannot tell (an old
    record without that threshold's entry)."""
    if threshold is None or abs(threshold - r.threshold) < 1e-9:
        step = r.cost
    else:
        key = f"{threshold:g}"
        if key not in r.threshold_steps:
            return None
        step = r.threshold_steps[key]
    if step is not None:
        return Sample(True, float(step), "success")
    return Sample(False, float(r.env_steps), "stopped" if r.outcome == "success" else str(r.outcome))


def _tasks_of(records: list[RunRecord], tasks: list[str] | None) -> list[str]:
    if tasks is not None:
        return list(tasks)
    return sorted({r.task for r in records} | {r.base for r in records if r.base != SCRATCH})


def _groups(
    records: list[RunRecord], tasks: list[str], threshold: float | None
) -> dict[tuple[str, str], list[tuple[RunRecord, Sample]]]:
    index = {SCRATCH, *tasks}
    groups: dict[tuple[str, str], list[tuple[RunRecord, Sample]]] = {}
    for r in records:
        if r.base in index and r.task in tasks:
            s = sample(r, threshold)
            if s is not None:
                groups.setdefault((r.base, r.task), []).append((r, s))
    return groups


def scratch_costs(
    records: list[RunRecord], tasks: list[str] | None = None, threshold: float | None = None
) -> pd.Series:
    """Per task, the censored mean of its scratch runs: every seed counts, an unreached one at the
    env steps it spent. NaN for a task without scratch records."""
    tasks = _tasks_of(records, tasks)
    groups = _groups([r for r in records if r.base == SCRATCH], tasks, threshold)
    out = pd.Series(np.nan, index=tasks, dtype=float)
    for (_, task), runs in groups.items():
        out[task] = float(np.mean([s.steps for _, s in runs]))
    return out


def pair_table(
    records: list[RunRecord], tasks: list[str] | None = None, threshold: float | None = None
) -> pd.DataFrame:
    """One row per (base, target), scratch rows first: attempts, successes, success probability
    p, mean cost of the successes, mean env steps of the failures, the failures by kind, the
    number of distinct base seeds, the target's censored scratch cost, the pair's expected cost
    and its ratio to scratch. A pair never run has 0 attempts and NaN statistics."""
    tasks = _tasks_of(records, tasks)
    groups = _groups(records, tasks, threshold)
    scratch = scratch_costs(records, tasks, threshold)
    rows = []
    for base in [SCRATCH, *tasks]:
        for target in tasks:
            runs = groups.get((base, target), [])
            ok = [s.steps for _, s in runs if s.reached]
            bad = [s.steps for _, s in runs if not s.reached]
            n = len(runs)
            p = len(ok) / n if n else math.nan
            c_ok = float(np.mean(ok)) if ok else math.nan
            c_bad = float(np.mean(bad)) if bad else math.nan
            s_cost = float(scratch[target])
            if base == SCRATCH:
                expected = s_cost
            elif n == 0:
                expected = math.nan
            else:
                expected = (p * c_ok if ok else 0.0) + ((1 - p) * (c_bad + s_cost) if bad else 0.0)
            seeds = {r.seed if base == SCRATCH else _base_seed(r) for r, _ in runs}
            rows.append(
                {
                    "base": base,
                    "target": target,
                    "attempts": n,
                    "successes": len(ok),
                    "p": p,
                    "cost_success": c_ok,
                    "steps_failure": c_bad,
                    **{kind: sum(s.kind == kind for _, s in runs) for kind in (*FAILURES, "stopped")},
                    "base_seeds": len(seeds),
                    "scratch": s_cost,
                    "expected": expected,
                    "ratio": expected / s_cost if s_cost else math.nan,
                }
            )
    return pd.DataFrame(rows, columns=PAIR_COLUMNS)


def _base_seed(r: RunRecord) -> int:
    seed = getattr(r, "base_seed", None)  # old records lack it: the base was the run's seed
    return int(r.seed if seed is None else seed)


def cost_matrix(
    records: list[RunRecord], tasks: list[str] | None = None, threshold: float | None = None
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The paper's cost matrix C (mean over the seeds that reached the threshold; NaN if none did)
    and the matching count matrix (how many seeds reached it, of how many ran)."""
    tasks = _tasks_of(records, tasks)
    index = [SCRATCH, *tasks]
    costs = pd.DataFrame(np.nan, index=index, columns=tasks, dtype=float)
    counts = pd.DataFrame("", index=index, columns=tasks, dtype=object)
    for (base, task), runs in _groups(records, tasks, threshold).items():
        ok = [s.steps for _, s in runs if s.reached]
        costs.loc[base, task] = float(np.mean(ok)) if ok else np.nan
        counts.loc[base, task] = f"{len(ok)}/{len(runs)}"
    costs.index.name = counts.index.name = "base"
    return costs, counts


def edge_costs(
    records: list[RunRecord],
    tasks: list[str] | None = None,
    model: str = "expected",
    threshold: float | None = None,
    max_steps: float | None = None,
) -> pd.DataFrame:
    """The planner's weight matrix (rows scratch then the tasks, columns the tasks) under a cost
    model (see the module docstring). NaN = no edge: never measured (either model) or never
    succeeded (`paper`). `max_steps` (the budget) is the `paper` model's scratch cost of a task
    none of whose scratch seeds reached the threshold."""
    check_cost_model(model)
    tasks = _tasks_of(records, tasks)
    if model == "paper":
        weights, _ = cost_matrix(records, tasks, threshold)
        return weights if max_steps is None else fill_scratch(weights, max_steps)
    table = pair_table(records, tasks, threshold)
    weights = table.pivot(index="base", columns="target", values="expected")
    weights = weights.reindex(index=[SCRATCH, *tasks], columns=tasks).astype(float)
    weights.index.name, weights.columns.name = "base", None
    return weights


def fill_scratch(costs: pd.DataFrame, max_steps: float, tasks: Iterable[str] | None = None) -> pd.DataFrame:
    """The one rule for a task with no scratch cost (no scratch record, or, in the paper's model,
    no seed that reached the threshold): it costs the budget, so it can still be planned (logged
    as a warning). Only the columns `tasks` (default: all) are filled."""
    wanted = list(costs.columns) if tasks is None else [t for t in tasks if t in costs.columns]
    empty = [t for t in wanted if math.isnan(float(costs.loc[SCRATCH, t]))]
    if not empty:
        return costs
    log.warning("no scratch cost for %s: planning with cost = budget (%d)", ", ".join(empty), max_steps)
    costs = costs.copy()
    costs.loc[SCRATCH, empty] = float(max_steps)
    return costs


def check_cost_model(model: str) -> None:
    """A UserError unless `model` is one of COST_MODELS."""
    if model not in COST_MODELS:
        raise UserError(f"unknown cost model '{model}'; allowed: {', '.join(COST_MODELS)}")


def cap_records(records: list[RunRecord], factor: float, threshold: float | None = None) -> list[RunRecord]:
    """What the records would be had every transfer been stopped once it spent `factor` x its
    target's censored scratch cost: a longer transfer becomes `capped` (a failure whose env steps
    are the cap) unless it reached the threshold by then; scratch runs are unchanged."""
    if not factor >= 1:
        raise UserError(f"cap factor {factor} must be >= 1 (a cap below the scratch cost can change the optimum)")
    scratch = scratch_costs(records, None, threshold)
    out = []
    for r in records:
        cap = factor * float(scratch.get(r.task, math.nan)) if r.base != SCRATCH else math.nan
        if math.isnan(cap) or r.env_steps <= cap:
            out.append(r)
            continue
        reached = r.cost is not None and r.cost <= cap
        out.append(
            dataclasses.replace(
                r,
                env_steps=int(cap),
                outcome="success" if reached else "capped",
                cost=r.cost if reached else None,
                threshold_steps={k: (v if v is not None and v <= cap else None) for k, v in r.threshold_steps.items()},
            )
        )
    return out


def cap_savings(records: list[RunRecord], factor: float, threshold: float | None = None) -> dict[str, Any]:
    """Env steps a cap of `factor` x the target's censored scratch cost saves (or would save) on
    the transfers of `records`: the sum over transfers of max(0, env_steps - cap). Transfers
    already capped count 0 (what they would have spent is unknown) and are counted apart."""
    scratch = scratch_costs(records, None, threshold)
    transfers = [r for r in records if r.base != SCRATCH]
    saved, cut = 0.0, 0
    for r in transfers:
        cap = factor * float(scratch.get(r.task, math.nan))
        if not math.isnan(cap) and r.env_steps > cap:
            saved += r.env_steps - cap
            cut += 1
    spent = float(sum(r.env_steps for r in transfers))
    return {
        "factor": float(factor),
        "transfers": len(transfers),
        "over_cap": cut,
        "already_capped": sum(r.outcome == "capped" for r in transfers),
        "env_steps": spent,
        "saved": saved,
        "saved_fraction": saved / spent if spent else math.nan,
    }


def ratio_matrix(costs: pd.DataFrame) -> pd.DataFrame:
    """A = C / C[scratch -> target], column by column."""
    ratios = costs.div(costs.loc[SCRATCH], axis=1)
    ratios.index.name = "base"
    return ratios


def probability_matrix(pairs: pd.DataFrame, tasks: Iterable[str] | None = None) -> pd.DataFrame:
    """The success probability p of every pair of a `pair_table`, as a matrix (NaN = not run)."""
    frame = pairs.pivot(index="base", columns="target", values="p").astype(float)
    tasks = list(tasks) if tasks is not None else [t for t in pairs["target"].drop_duplicates()]
    frame = frame.reindex(index=[SCRATCH, *tasks], columns=tasks)
    frame.index.name, frame.columns.name = "base", None
    return frame


def write_matrix(frame: pd.DataFrame, path: Path) -> None:
    """CSV with first column `base`; failures are empty cells."""
    write_atomic(Path(path), frame.to_csv(index=True, index_label="base", float_format="%.6g"))


def write_pairs(pairs: pd.DataFrame, path: Path) -> None:
    """The per-pair table as CSV (one row per pair; empty cells for NaN)."""
    write_atomic(Path(path), pairs.to_csv(index=False, float_format="%.6g"))


def read_matrix(path: Path, tasks: list[str] | None = None) -> pd.DataFrame:
    """Read a cost-matrix CSV (as written by `write_matrix`): its cells parsed here, the matrix
    checked by `curriculum.validate_matrix` (errors name the file)."""
    from skill_builder.plan.curriculum import validate_matrix

    path = Path(path)
    if not path.exists():
        raise UserError(f"matrix file {path} does not exist")
    try:
        with open(path, newline="") as f:
            header = next(csv.reader(f), [])
        raw = pd.read_csv(path, dtype=str, keep_default_na=False)
    except Exception as ex:
        raise UserError(f"matrix file {path} is not a readable CSV: {' '.join(str(ex).split())}") from ex
    if raw.empty or raw.columns[0] != "base":
        raise UserError(
            f"matrix file {path}: first column must be 'base', got '{raw.columns[0] if len(raw.columns) else ''}'"
        )
    repeated = sorted({c for c in header if header.count(c) > 1})  # pandas renames them: checked here
    if repeated:
        raise UserError(f"matrix file {path}: column '{repeated[0]}' appears more than once; one column per target")
    raw = raw.set_index("base")
    costs = pd.DataFrame(index=raw.index, columns=raw.columns, dtype=float)
    for (i, base), (j, task) in itertools.product(enumerate(raw.index), enumerate(raw.columns)):
        cell = str(raw.iat[i, j]).strip()
        try:
            costs.iat[i, j] = np.nan if cell == "" or cell.lower() == "nan" else float(cell)
        except ValueError:
            raise UserError(
                f"matrix file {path}: non-numeric cost '{cell}' at {base} -> {task}; costs are env steps"
            ) from None
    return validate_matrix(costs, tasks, name=f"matrix file {path}")


MATRICES = ("costs", "ratios", "counts", "expected")  # the CSVs of `mode=matrix`, beside pairs.csv


def matrices(records: list[RunRecord], tasks: list[str], threshold: float) -> dict[str, pd.DataFrame]:
    """A store's matrices at `threshold`: C (costs), A (ratios), the counts, the expected costs,
    the per-pair table (pairs) and the success probabilities (p)."""
    costs, counts = cost_matrix(records, tasks, threshold)
    pairs = pair_table(records, tasks, threshold)
    return {
        "costs": costs,
        "ratios": ratio_matrix(costs),
        "counts": counts,
        "expected": edge_costs(records, tasks, "expected", threshold),
        "pairs": pairs,
        "p": probability_matrix(pairs, tasks),
    }


def write_matrices(frames: dict[str, pd.DataFrame], folder: Path) -> None:
    """Write `matrices`' frames into `folder`: costs, ratios, counts, expected and pairs CSVs."""
    for name in MATRICES:
        write_matrix(frames[name], Path(folder) / f"{name}.csv")
    write_pairs(frames["pairs"], Path(folder) / "pairs.csv")
