"""A continual run's summary.json: what it learned, from which bases, and at what cost.

Written at the end of learn/continual.run_continual; read by the analysis, the app, a run that
continues a finished one and a library taken from a continual run's folder.

Every version of the file loads: a key a file lacks takes its default (`cost_model` 'paper', a
summary from before phases were recorded gets its one phase from its totals), and a key this code
does not know is kept in `extra`, so that reading and writing a file loses nothing. Nested parts
that have their own type elsewhere stay dicts: the curricula (plan.curriculum.Curriculum.to_dict),
the prediction (plan.predict.Prediction.to_dict), the initial library (learn.library) and the
costs a run measured. Plain data: no SB3 or MuJoCo, so analysis can read summaries copied from a
cluster.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Self

from skill_builder.errors import UserError
from skill_builder.store.files import read_json, write_json

SUMMARY = "summary.json"


def _plain(value: Any) -> Any:
    """`value` as JSON-ready data: parts as their dicts, containers copied."""
    if isinstance(value, _Part):
        return value.to_dict()
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


@dataclass(kw_only=True)
class _Part:
    """A part of the summary: its known keys as fields, the others kept in `extra`."""

    extra: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def _saved(cls) -> list[str]:
        return [f.name for f in fields(cls) if f.name != "extra" and f.metadata.get("saved", True)]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form: the unknown keys as read, then every field."""
        return {**_plain(self.extra), **{name: _plain(getattr(self, name)) for name in self._saved()}}

    @classmethod
    def _split(cls, d: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
        """`d`'s known keys and the rest (its `extra`)."""
        known = set(cls._saved())
        return {k: v for k, v in d.items() if k in known}, {k: v for k, v in d.items() if k not in known}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Self:
        """Inverse of `to_dict`; absent keys take their defaults."""
        known, extra = cls._split(d)
        return cls(**known, extra=extra)


@dataclass(kw_only=True)
class Attempt(_Part):
    """One attempt at a task: its base, how it ended and what it spent (a run record's numbers)."""

    base: str
    outcome: str  # records.OUTCOMES
    env_steps: int
    cost: int | None = None  # env steps to the threshold (None: not reached)
    rejected_at: int | None = None
    run_dir: str = ""  # its folder, relative to the continual run's ('attempts/NN_<base>__<target>')


@dataclass(kw_only=True)
class TaskResult(_Part):
    """How one task was learned: its base (a task, 'scratch' or 'library'), every attempt and its skill."""

    base: str
    reached_threshold: bool = False
    attempts: list[Attempt] = field(default_factory=list)
    env_steps: int = 0  # of every attempt at the task
    skill: str | None = None  # the skill's id in the run's own library
    success_when_stored: float | None = None
    success_at_end: float | None = None  # re-evaluated at the end of the run
    source: dict[str, Any] | None = None  # where a skill of the initial library came from
    # the online rule's probes of held skills on the task (learn/online.py): a raced one's steps
    # are its arm's first, the others' are counted in env_steps beside the arms
    probes: list[dict[str, Any]] = field(default_factory=list)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TaskResult:
        known, extra = cls._split(d)
        known["attempts"] = [Attempt.from_dict(a) for a in known.get("attempts", [])]
        return cls(**known, extra=extra)


@dataclass(kw_only=True)
class Totals(_Part):
    """The run's counts over every phase (None: not recorded by the summary's version)."""

    env_steps: int = 0
    predicted: float | None = None  # the sum of the phases' planned totals
    unmeasured_edges: int = 0
    scratch: float | None = None  # every task from scratch
    rejections: int = 0
    failed_attempts: int = 0
    attempts: int = 0
    all_reached: bool | None = None
    wall_time: float | None = None
    library_tasks: int = 0  # tasks taken from the initial library
    phases: int = 1
    # what it took to know the plan, on top of env_steps (store/accounting.py): the env steps of
    # the runs the plan was built on that the continual run did not itself spend
    measurement: int | None = None
    end_to_end: int | None = None  # env_steps + measurement


@dataclass(kw_only=True)
class Phase(_Part):
    """One phase of a run: a first run, or an extension of a finished one by more tasks."""

    phase: int = 1
    task_set: list[str] = field(default_factory=list)
    held: list[str] = field(default_factory=list)  # learned at the phase's start
    tasks: list[str] = field(default_factory=list)  # learned in it, in order
    env_steps: int = 0
    attempts: int = 0
    rejections: int = 0
    predicted: float = 0.0
    unmeasured_edges: int = 0
    scratch: float = 0.0
    cost_model: str = "paper"
    curriculum: dict[str, Any] = field(default_factory=dict)
    replans: list[dict[str, Any]] = field(default_factory=list)
    costs: dict[str, Any] | None = None
    wall_time: float = 0.0
    config: dict[str, Any] = field(default_factory=dict)


@dataclass(kw_only=True)
class ContinualSummary(_Part):
    """A continual run's summary.json (`folder`: where it was read from, not written)."""

    kind: str = "continual"
    rule: str
    seed: int
    plan_seed: int | None = None
    cost_model: str = "paper"  # how the edges were priced (summaries before cost models: the paper's)
    planner: str = "edmonds"  # or 'simulated'
    threshold: float
    tasks: list[str] = field(default_factory=list)
    order: list[str] = field(default_factory=list)  # learning order, the held tasks first
    per_task: dict[str, TaskResult] = field(default_factory=dict)
    totals: Totals = field(default_factory=Totals)
    prediction: dict[str, Any] | None = None  # plan.predict's distribution, made before the run
    curriculum: dict[str, Any] = field(default_factory=dict)  # the last phase's initial plan
    replans: list[dict[str, Any]] = field(default_factory=list)  # every phase's
    phases: list[Phase] = field(default_factory=list)
    library: dict[str, Any] | None = None  # the initial library M_0 (learn.library.InitialLibrary.to_dict)
    costs: dict[str, Any] | None = None  # which runs the costs needed
    # the store's runs the plan was built on (store/accounting.py plan_basis; None: not recorded)
    basis: list[dict[str, Any]] | None = None
    config: dict[str, Any] = field(default_factory=dict)
    folder: Path | None = field(default=None, compare=False, repr=False, metadata={"saved": False})

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ContinualSummary:
        known, extra = cls._split(d)
        known["per_task"] = {t: TaskResult.from_dict(v) for t, v in known.get("per_task", {}).items()}
        known["totals"] = Totals.from_dict(known.get("totals", {}))
        if "phases" in known:
            known["phases"] = [Phase.from_dict(p) for p in known["phases"]]
        summary = cls(**known, extra=extra)
        if "phases" not in known:
            summary.phases = [summary._first_phase()]
        return summary

    def _first_phase(self) -> Phase:
        """The one phase of a summary from before phases were recorded, from its totals."""
        t = self.totals
        return Phase(
            phase=1,
            task_set=list(self.tasks),
            tasks=list(self.order),
            env_steps=t.env_steps,
            attempts=t.attempts,
            rejections=t.rejections,
            predicted=t.predicted or 0.0,
            unmeasured_edges=t.unmeasured_edges,
            scratch=t.scratch or 0.0,
            cost_model=self.cost_model,
            curriculum=self.curriculum,
            replans=list(self.replans),
            wall_time=t.wall_time or 0.0,
            config=self.config,
        )


def summary_path(folder_or_path: Path | str) -> Path:
    """The summary.json of a continual run folder (or the file itself)."""
    path = Path(folder_or_path)
    return path if path.name == SUMMARY or path.suffix == ".json" else path / SUMMARY


def read_summary(folder_or_path: Path | str) -> ContinualSummary:
    """Read a continual run's summary.json (its folder or the file): a UserError naming the file
    if it is corrupted or not a continual summary, FileNotFoundError if absent."""
    path = summary_path(folder_or_path)
    d = read_json(path)
    if d.get("kind", "continual") != "continual":
        raise UserError(f"{path} is not a continual run's summary (kind {d.get('kind')!r})")
    try:
        summary = ContinualSummary.from_dict(d)
    except (TypeError, AttributeError, ValueError) as ex:
        raise UserError(f"corrupted file {path}: {' '.join(str(ex).split())}") from ex
    return replace(summary, folder=path.parent)


def write_summary(folder: Path | str, summary: ContinualSummary) -> Path:
    """Write `summary` as `folder`/summary.json (atomically, checksummed); returns the file."""
    path = Path(folder) / SUMMARY
    write_json(path, summary.to_dict())
    return path
