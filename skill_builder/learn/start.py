"""Where a continual run starts: nothing held, an initial library M_0 (`library=PATH`), an
unfinished run from a library to resume, or a finished run to extend with more tasks.

Read only: resolving the start writes nothing (`run_continual` installs M_0 when it begins).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from skill_builder.errors import UserError
from skill_builder.learn.jobs import Settings
from skill_builder.learn.library import LIBRARY, InitialLibrary, LibrarySkill, open_library, own_skill
from skill_builder.store.files import read_json
from skill_builder.store.layout import continual_dir
from skill_builder.store.skills import SkillLibrary
from skill_builder.store.summary import SUMMARY, ContinualSummary, TaskResult, read_summary

log = logging.getLogger(__name__)


@dataclass
class Start:
    """What a continual run holds at step 0: the tasks learned already (from an initial library,
    or from the finished phases of this run), in learning order, and which of their skills may
    be bases for the tasks still to learn."""

    learned: dict[str, str] = field(default_factory=dict)  # task -> base as in summary.json
    reached: dict[str, bool] = field(default_factory=dict)
    skills: dict[str, str] = field(default_factory=dict)  # task -> skill id in the run's own library
    bases: dict[str, LibrarySkill] = field(default_factory=dict)
    library: dict[str, Any] | None = None  # the initial library M_0 (library.InitialLibrary.to_dict)
    install: InitialLibrary | None = None  # M_0 still to copy into the run's own library
    previous: ContinualSummary | None = None  # the finished summary this run continues
    done: bool = False  # that summary already covers the task set: nothing to do

    @property
    def held(self) -> list[str]:
        """The tasks in the planner's root at step 0."""
        return list(self.learned)

    @property
    def earlier(self) -> dict[str, TaskResult]:
        """The per_task entries of the finished phases this run continues (none for a new run)."""
        return self.previous.per_task if self.previous is not None else {}

    def todo(self, tasks: list[str]) -> list[str]:
        """The tasks of `tasks` still to learn, in their order."""
        return [t for t in tasks if t not in self.learned]


def resolve_start(
    settings: Settings,
    rule: str,
    seed: int,
    library: str | None = None,
    strict: bool = True,
    cost_model: str = "expected",
) -> Start:
    """Where the continual run of `rule` and `seed` starts, from its folder and `library=`
    (read only: nothing is written). A finished run whose task set covers this one is done; one
    with fewer tasks is extended; an unfinished run started from a library keeps that library."""
    root = continual_dir(settings.store, rule, seed)
    source = str(Path(library).expanduser().resolve()) if library else None
    if settings.force:  # the old folder is moved aside: a fresh start
        return _fresh(open_library(library, settings, strict) if library else None)
    if (root / SUMMARY).exists():
        done = read_summary(root)
        _check_protocol(done, root, cost_model, settings.budget.threshold)
        _check_library(done.library, source, root)
        old = list(done.tasks)
        if set(settings.tasks) <= set(old):
            return Start(previous=done, done=True, library=done.library)
        lacking = [t for t in old if t not in settings.tasks]
        if lacking:
            raise UserError(
                f"{root} learned {', '.join(lacking)}, which the task set lacks; a finished run is extended "
                "with a task set that holds its tasks (or use another store= or force=true)"
            )
        return _extension(settings, root, done)
    if (root / "library.json").exists():  # an unfinished run from a library: resume with it
        recorded = read_json(root / "library.json")
        _check_library(recorded, source, root)
        lib = SkillLibrary(root / "skills")
        skills = {t: s["id"] for t, s in recorded["skills"].items()}
        return Start(
            learned={t: LIBRARY for t in skills},
            reached={t: True for t in skills},
            skills=skills,
            bases={t: own_skill(lib, t, sid) for t, sid in skills.items()},
            library={k: v for k, v in recorded.items() if k not in ("kind", "schema_version")},
        )
    if library and (root / "attempts").exists():
        raise UserError(
            f"{root} was started without a library; use another store= (or force=true) to start it from {source}"
        )
    return _fresh(open_library(library, settings, strict) if library else None)


def _fresh(given: InitialLibrary | None) -> Start:
    """A first start: nothing held, or the skills of the initial library `given`."""
    if given is None:
        return Start()
    return Start(
        learned={t: LIBRARY for t in given.skills},
        reached={t: True for t in given.skills},
        skills={t: s.id for t, s in given.skills.items()},
        bases=dict(given.skills),
        library=given.to_dict(),
        install=given,
    )


def _extension(settings: Settings, root: Path, done: ContinualSummary) -> Start:
    """A start extending the finished run `done` at `root`: its tasks stay learned."""
    per_task = done.per_task
    learned = {t: per_task[t].base for t in done.order}
    reached = {t: bool(per_task[t].reached_threshold) for t in learned}
    skills = {t: per_task[t].skill for t in learned if per_task[t].skill}
    lib = SkillLibrary(root / "skills")
    bases = {
        t: own_skill(lib, t, sid)
        for t, sid in skills.items()
        if reached[t] or settings.transfer.allow_failed_base  # a failed skill is no base
    }
    log.info(
        "extending %s: %s stay learned; new: %s",
        root,
        ", ".join(learned),
        ", ".join(t for t in settings.tasks if t not in learned),
    )
    return Start(learned, reached, skills, bases, library=done.library, previous=done)


def _check_protocol(done: ContinualSummary, root: Path, cost_model: str, threshold: float) -> None:
    """A finished run is continued only with its cost model and threshold."""
    if done.cost_model != cost_model:
        raise UserError(
            f"{root} was planned with curriculum.cost_model={done.cost_model}, not {cost_model}; "
            "use another store= or force=true to run it again"
        )
    if not math.isclose(float(done.threshold), threshold):
        raise UserError(
            f"{root} learned its tasks to budget.threshold={done.threshold:g}, not {threshold:g}; "
            "use another store= or force=true to run it again"
        )


def _check_library(recorded: dict[str, Any] | None, source: str | None, root: Path) -> None:
    """`library=` on a run that has one must name the same library; omitted, the run's is kept."""
    if source is None:
        return
    if recorded is None:
        raise UserError(f"{root} was started without a library; use another store= or force=true to use {source}")
    if recorded.get("source") != source:
        raise UserError(
            f"{root} was started from the library {recorded.get('source')}, not {source}; "
            "use another store= or force=true"
        )
