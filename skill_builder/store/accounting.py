"""Every env step a continual run cost: the run itself, and what it took to know its plan.

The paper counts the continual run alone (`totals.env_steps`). End to end adds the runs of the
store its plan was built on (`plan_basis`): for the rules that plan on the matrix (optimal,
pessimal, random_informed) every scratch run of the matrix seeds and every transfer among the
task set's tasks (from the race, the extra seeds, and the skills of the run's initial library,
not those other runs held); for `random`
the scratch runs of the matrix seeds (its rejection rule's references); for `scratch` nothing,
and for `online` nothing either (its probes and arms are its own run). A basis run is counted
once, whole; a scratch attempt that copied one of them (learn/continual.py reuses the store's
identical run) is not counted a second time.

Plain data: no SB3 or MuJoCo, so the analysis can account for stores copied from a cluster.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from skill_builder.env.tasks import SCRATCH
from skill_builder.store.layout import run_dir, run_dirs
from skill_builder.store.records import RunRecord, read_record
from skill_builder.store.summary import ContinualSummary

ON_THE_MATRIX = ("optimal", "pessimal", "random_informed")  # the rules whose tree the weights choose
ON_REFERENCES = ("random",)  # the rules that read only the scratch runs (the rejection references)


def _base_task(base: str) -> str:
    """The task of a run's base: a held skill's label `<task>@<key>` is its task's."""
    return base.split("@", 1)[0]


def used_by(
    rule: str, record: RunRecord, tasks: Sequence[str], seeds: Sequence[int], labels: Sequence[str] = ()
) -> bool:
    """Whether a plan of `rule` on `tasks` with matrix seeds `seeds` (and the held skills
    `labels`, `<task>@<key>`) was built on `record`."""
    if record.outcome == "paused" or record.task not in tasks:
        return False
    if record.base == SCRATCH:
        return rule in (*ON_THE_MATRIX, *ON_REFERENCES) and record.seed in seeds
    if "@" in record.base and record.base not in labels:
        return False  # a transfer from a skill another run held (an online arm, another library)
    base = _base_task(record.base)
    return rule in ON_THE_MATRIX and base in tasks and base != record.task


def plan_basis(
    store: Path, rule: str, tasks: Sequence[str], seeds: Sequence[int], labels: Sequence[str] = ()
) -> list[dict[str, Any]]:
    """The runs of `store` a plan of `rule` was built on (module docstring), each with its env
    steps and its folder relative to the store."""
    out = []
    for folder in run_dirs(store):
        record = read_record(folder)
        if used_by(rule, record, tasks, seeds, labels):
            kind = SCRATCH if record.base == SCRATCH else "transfer"
            out.append({"run_dir": str(folder.relative_to(store)), "kind": kind, "env_steps": int(record.env_steps)})
    return out


def measurement(summary: ContinualSummary, basis: list[dict[str, Any]], store: Path) -> int:
    """The env steps of `basis` the continual run did not itself count: every basis run, less the
    scratch attempts that copied one of them."""
    folders = {b["run_dir"] for b in basis}
    copied = 0
    for task, result in summary.per_task.items():
        for attempt in result.attempts:
            source = run_dir(store, SCRATCH, task, summary.seed).relative_to(store)
            if attempt.base == SCRATCH and str(source) in folders:
                copied += attempt.env_steps
    return sum(int(b["env_steps"]) for b in basis) - copied


def matrix_seeds(summary: ContinualSummary) -> list[int]:
    """The matrix seeds the run's config measured (a summary without them: seed 0, the old default)."""
    return [int(s) for s in summary.config.get("matrix_seeds", [0])]


def end_to_end(summary: ContinualSummary, store: Path) -> tuple[int, int, list[dict[str, Any]]]:
    """(measurement, end to end, basis) of a continual run: from its summary when it recorded
    them, else rebuilt from the store (a summary from before they were recorded)."""
    basis = (
        summary.basis
        if summary.basis is not None
        else plan_basis(store, summary.rule, summary.tasks, matrix_seeds(summary))
    )
    if summary.totals.end_to_end is not None and summary.basis is not None:
        return int(summary.totals.measurement or 0), int(summary.totals.end_to_end), basis
    spent = measurement(summary, basis, store)
    return spent, int(summary.totals.env_steps) + spent, basis
