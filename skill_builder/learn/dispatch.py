"""One way to measure: every run a schedule wants goes through one dispatcher.

A schedule (the full matrix, the race, an initial library's missing costs, a calibration) says
which runs it wants, as `Want`s: a `RunKey` (base, target, seed, and for a transfer from a held
skill that skill) and a stop point (`pause_at`; None: the run's end). `Dispatcher.run` trains
those short of their stop point, `jobs` at a time in separate processes (one core each; joblib's
loky backend) or in this process with `jobs=1`, each in a tracker run of its own, with a line
per finished run, and returns their records.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from typing import Any

from joblib import Parallel, delayed

from skill_builder.env.tasks import SCRATCH
from skill_builder.learn.jobs import (
    Settings,
    base_skill_kept,
    run_library_transfer,
    run_scratch,
    run_transfer,
    scratch_reached,
)
from skill_builder.learn.progress import Progress, measured_rate
from skill_builder.store.layout import has_record, run_dir
from skill_builder.store.records import RunRecord, load_records, short_of
from skill_builder.tracking import Tracker

log = logging.getLogger(__name__)

Tracking = dict[str, Any]  # Tracker's arguments plus `group` and `config`; empty: untracked


@dataclass(frozen=True)
class RunKey:
    """One run of a store: `base` (scratch, a task of the store, or a held skill's label)
    -> `target`, seed `seed`; `skill` is the held skill (learn.library.LibrarySkill) a library
    transfer clones."""

    base: str
    target: str
    seed: int
    skill: Any = field(default=None, compare=False, hash=False)

    @classmethod
    def held(cls, skill: Any, target: str, seed: int) -> RunKey:
        """A transfer from a held skill, recorded under its label `<task>@<key>`."""
        return cls(skill.label, target, seed, skill)

    @property
    def kind(self) -> str:
        """scratch | library (from a held skill) | transfer (from the store's scratch skill)."""
        return SCRATCH if self.base == SCRATCH else "library" if self.skill is not None else "transfer"

    @property
    def name(self) -> str:
        """The run's name in the tracker."""
        if self.base == SCRATCH:
            return f"train:{self.target}:s{self.seed}"
        return f"transfer:{self.base}->{self.target}:s{self.seed}"

    @property
    def tags(self) -> list[str]:
        return {SCRATCH: ["train", "scratch"], "library": ["transfer", "library"]}.get(self.kind, ["transfer"])

    def folder(self, settings: Settings) -> Any:
        return run_dir(settings.store, self.base, self.target, self.seed)


@dataclass(frozen=True)
class Want:
    """A run a schedule wants, up to `pause_at` env steps (None: its end); `settings`: other
    settings than the dispatcher's (a calibration's presets)."""

    key: RunKey
    pause_at: int | None = None
    settings: Settings | None = None


def execute(settings: Settings, key: RunKey, tracking: Tracking | None = None) -> RunRecord:
    """Run `key` into the store (a finished record is reused), in a tracker run of its own."""
    if key.kind == SCRATCH:
        fn: Callable[..., RunRecord] = run_scratch
        args: tuple[Any, ...] = (settings, key.target, key.seed)
    elif key.kind == "library":
        fn, args = run_library_transfer, (settings, key.skill, key.target, key.seed)
    else:
        fn, args = run_transfer, (settings, key.base, key.target, key.seed)
    return run_tracked(fn, args, key.name, key.tags, tracking)


def run_tracked(fn: Any, args: tuple[Any, ...], name: str, tags: list[str], tracking: Tracking | None) -> Any:
    """`fn(*args)` inside one tracker run (none: untracked, called without a tracker), finished
    with the exit status whatever happens."""
    tracking = dict(tracking or {})
    group, config = tracking.pop("group", None), tracking.pop("config", {})
    if not tracking:
        return fn(*args)
    tracker = Tracker(**tracking)
    tracker.start(name, group, tags, config)
    code = 1
    try:
        result = fn(*args, tracker)
        code = 0
    finally:
        tracker.finish(code)
    return result


@dataclass
class Dispatcher:
    """Trains the runs schedules want (module docstring), `jobs` at a time."""

    settings: Settings
    tracking: Tracking | None = None
    jobs: int = 1

    def using(self, settings: Settings) -> Dispatcher:
        """The same dispatcher with other settings."""
        return replace(self, settings=settings)

    def run(self, wants: Iterable[Want], stage: str | None = None, max_steps: int | None = None) -> list[RunRecord]:
        """Train every want short of its stop point (all of them with `force`), with a progress
        report of the stage (`stage`: its name; default scratch or transfer runs); their records
        in the order they finish."""
        wants = list(wants)
        todo = self.todo(wants)
        if not todo:
            return []
        transfers = any(w.key.kind != SCRATCH for w in todo)
        progress = self.progress(len(todo), len(wants) - len(todo), transfers, stage, max_steps)
        calls = [(execute, (self._settings_of(w), w.key, self.tracking)) for w in todo]
        return run_jobs(calls, self.jobs, progress)

    def _settings_of(self, want: Want) -> Settings:
        return replace(want.settings or self.settings, pause_at=want.pause_at)

    def todo(self, wants: list[Want]) -> list[Want]:
        """The wants still to train: short of their stop point (all of them with `force`)."""
        return [
            w for w in wants if self.settings.force or short_of(w.key.folder(w.settings or self.settings), w.pause_at)
        ]

    def progress(
        self, todo: int, reused: int, transfers: bool, stage: str | None = None, max_steps: int | None = None
    ) -> Progress:
        """The progress of a stage of `todo` runs, timed at the store's measured rate of finished
        runs with the same settings."""
        settings = self.settings
        records, _ = load_records(settings.store)
        rate = measured_rate(records, settings.hash_for(settings.tasks[0] if transfers else SCRATCH))
        stage = stage or ("transfer runs" if transfers else "scratch runs")
        return Progress(stage, todo, reused, max_steps or settings.budget.max_steps, rate, self.jobs)


def clonable(settings: Settings, base: str, seed: int) -> bool:
    """Whether a transfer of seed `seed` may clone the store's scratch skill of `base`: it
    reached the threshold (unless `transfer.allow_failed_base`), and its skill is in the store."""
    want = settings.base_seed(seed)
    if not has_record(run_dir(settings.store, SCRATCH, base, want)):
        return settings.transfer.allow_failed_base
    reached = settings.transfer.allow_failed_base or scratch_reached(settings, base, want)
    return reached and base_skill_kept(settings, base, want)


def drop_failed_bases(settings: Settings, keys: list[RunKey]) -> list[RunKey]:
    """`keys` without the transfers from a store base skill that never reached the threshold
    (one warning per base skill), unless `transfer.allow_failed_base`."""
    failed = sorted({(k.base, k.seed) for k in keys if k.kind == "transfer" and not clonable(settings, k.base, k.seed)})
    for base, seed in sorted({(b, settings.base_seed(s)) for b, s in failed}):
        log.warning(
            "base %s seed %d never reached the threshold, or its skill is not in the store: its transfers are not run",
            base,
            seed,
        )
    return [k for k in keys if (k.base, k.seed) not in failed or k.kind != "transfer"]


def run_jobs(
    calls: list[tuple[Callable[..., Any], tuple[Any, ...]]], jobs: int = 1, progress: Progress | None = None
) -> list[Any]:
    """Run every `fn(*args)` of `calls`, `jobs` at a time in separate processes, or in this
    process with `jobs=1`; their results, in the order they finish (the dispatcher's pool)."""
    if progress is not None and calls:
        progress.begin()
    if jobs <= 1 or len(calls) <= 1:
        results = (fn(*args) for fn, args in calls)
    else:
        parallel = Parallel(n_jobs=jobs, backend="loky", return_as="generator_unordered")
        results = parallel(delayed(_in_worker)(fn, args) for fn, args in calls)
    out = []
    for result in results:
        out.append(result)
        if progress is not None:
            progress.update(result)
    return out


def _in_worker(fn: Callable[..., Any], args: tuple[Any, ...]) -> Any:
    if not logging.getLogger().handlers:  # a fresh worker process: keep the progress lines
        logging.basicConfig(level=logging.INFO, format="[%(asctime)s][%(name)s][%(levelname)s] - %(message)s")
    return fn(*args)
