"""The continual learner (Algorithm 2 of Zentner et al. 2021, from an initial library M_0).

Plan a curriculum from the cost matrix, then learn the tasks in its order, each from its
parent's skill. A rejected (or budget-exhausted) transfer removes that edge; the rest is
re-planned with the learned skills available as bases. Every attempt is kept; skills
are stored in the run's own library and never overwritten.

A run may start from an initial library (`library=PATH`, see library.py): its skills are
learned tasks at step 0, contracted into the planner's root and never retrained. Rerunning a
finished run with a larger task set continues it: what it learned stays (records and skills
untouched) and the new tasks are planned with it in the root, as a new phase of the summary.

Layout: ``<store>/continual/<rule>/seed<k>/`` holds ``summary.json``, ``library.json`` (the
initial library, if any), ``skills/`` and ``attempts/NN_<base>__<target>/`` (a record and curve
each). Rerunning the same command reuses the attempts already recorded, so an interrupted run
continues where it stopped.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any

import pandas as pd

from skill_builder.config import EvalConfig
from skill_builder.env.tasks import SCRATCH
from skill_builder.errors import UserError
from skill_builder.learn.jobs import Settings, scratch_curve, threshold_skill, transfer_spec
from skill_builder.learn.library import LIBRARY, install
from skill_builder.learn.planning import ContinualPlan, evaluation_seed
from skill_builder.learn.start import Start
from skill_builder.plan.curriculum import Curriculum, plan
from skill_builder.rl.training import train_run
from skill_builder.store.accounting import measurement
from skill_builder.store.files import write_json
from skill_builder.store.layout import has_record, move_aside, run_dir
from skill_builder.store.records import RunRecord, check_settings, read_curve, read_record, write_record
from skill_builder.store.skills import Skill, SkillLibrary
from skill_builder.store.summary import (
    Attempt,
    ContinualSummary,
    Phase,
    TaskResult,
    Totals,
    write_summary,
)

log = logging.getLogger(__name__)


class OffsetTracker:
    """Forwards to a tracker with steps shifted, so a continual run has one step axis."""

    def __init__(self, tracker: Any, offset: int = 0) -> None:
        """Wrap `tracker` (None: log nothing), its steps shifted by `offset`."""
        self.tracker, self.offset = tracker, offset

    def log(self, metrics: dict[str, Any], step: int | None = None) -> None:
        """Log `metrics` at `step` plus the offset."""
        if self.tracker is not None:
            self.tracker.log(metrics, None if step is None else step + self.offset)


def _attempt(
    settings: Settings,
    root: Path,
    number: int,
    base: str,
    target: str,
    seed: int,
    library: SkillLibrary,
    skills: dict[str, Skill],
    tracker: Any,
) -> tuple[RunRecord, Path]:
    """Attempt `target` from `base` as attempt `number`: its record if already recorded, else train it."""
    out = root / "attempts" / f"{number:02d}_{base}__{target}"
    if has_record(out):
        record = read_record(out)
        check_settings(out, record, settings.hash_for(base))  # one run, one set of settings
        if record.skill is None or (library.root / record.skill / "meta.json").exists():
            log.info("reusing attempt %s (%s)", out.name, record.outcome)
            return record, out
        # a clone of the repository holds the records but not the skills (.gitignore): the
        # attempt is run again rather than building on a skill that is not there
        log.warning("attempt %s: its skill %s is missing; running it again", out.name, record.skill)
        move_aside(out)
    if base == SCRATCH:
        reused = _reuse_scratch_run(settings, target, seed, out, library)
        if reused is not None:
            return reused, out
    settings = settings.to_threshold()  # a continual learner stops there: no stop_at, so no stop-cap either
    if base == SCRATCH:
        # a scratch run that ran out of budget still yields the skill later tasks build on
        spec = settings.spec(target, seed, out, library, save_skill="always")
    else:
        spec = transfer_spec(
            settings, base, target, seed, out, skills[base], library, library=library, save_skill="success"
        )
    return train_run(spec, tracker), out


def _reuse_scratch_run(settings: Settings, task: str, seed: int, out: Path, library: SkillLibrary) -> RunRecord | None:
    """A scratch attempt is the store's scratch run of the same task, seed and settings: runs
    are deterministic, so when that run is recorded it is copied in instead of trained again.
    A run that went on past the threshold (`budget.stop_at`) is cut at the threshold: its
    skill snapshot there, its curve up to there, and its steps to there are what counts."""
    source = run_dir(settings.store, SCRATCH, task, seed)
    if not has_record(source):
        return None
    try:
        record = read_record(source)
        skill_id = threshold_skill(record, settings.budget.threshold) or record.skill
        skill = settings.library.get(skill_id) if skill_id else None
    except UserError as ex:
        log.warning("not reusing %s: %s", source, ex)
        return None
    if skill is None or record.config_hash != settings.hash_for(SCRATCH):
        return None
    library.copy_in(skill.path, skill.id)
    curve = read_curve(source)
    if record.cost is not None and record.env_steps > record.cost:
        curve = curve[curve["env_steps"] <= record.cost]
        cut = {t: s for t, s in record.threshold_steps.items() if s is not None and s <= record.cost}
        record = replace(record, env_steps=int(record.cost), threshold_steps=cut)
    # the attempt's skill is the one copied: the threshold snapshot even when the run ended at
    # that very step (then record.skill is its final save, a different folder)
    record = replace(record, skill=skill.id)
    write_record(out, record, curve)
    log.info("scratch attempt %s: reusing the identical run %s", out.name, source)
    return record


def check_rejection_inputs(settings: Settings, tasks: list[str]) -> None:
    """The rejection rule needs each target's from-scratch curve: fail before training."""
    if not settings.transfer.rejection:
        return
    missing = [t for t in tasks if scratch_curve(settings.store, t) is None]
    if missing:
        raise UserError(
            f"no from-scratch record in {settings.store} for {', '.join(missing)} (the rejection rule needs "
            f"them); run: python -m skill_builder -m sweep=scratch store={settings.store}, "
            "or set transfer.rejection=false"
        )


@dataclass
class _Progress:
    """A continual phase's running state: what is learned, every attempt, the removed edges and the counts."""

    learned: dict[str, str]  # task -> base, in learning order (the held tasks first)
    reached: dict[str, bool]
    skills: dict[str, Skill]
    attempts: dict[str, list[Attempt]]  # per task, every phase's
    steps: dict[str, int]  # env steps per task, every phase's
    total: int  # env steps of every phase: the tracker's step axis
    number: int  # attempts of every phase: the last attempt's number
    first: int  # `number` when this phase started
    started: float  # time.time() when this phase started
    phase_steps: int = 0
    removed: set[tuple[str, str]] = field(default_factory=set)  # edges the planner may not use
    replans: list[dict[str, Any]] = field(default_factory=list)

    @classmethod
    def resume(cls, start: Start, library: SkillLibrary, tasks: list[str], started: float) -> _Progress:
        """The state at a phase's start: the tasks `start` holds and the counts of the finished phases."""
        totals = start.previous.totals if start.previous is not None else Totals()
        earlier = start.earlier
        first = int(totals.attempts)
        return cls(
            learned=dict(start.learned),
            reached=dict(start.reached),
            skills={t: library.get(sid) for t, sid in start.skills.items()},
            attempts={t: list(earlier[t].attempts) if t in earlier else [] for t in tasks},
            steps={t: int(info.env_steps) for t, info in earlier.items()},
            total=int(totals.env_steps),
            number=first,
            first=first,
            started=started,
        )

    def count(self, target: str, base: str, record: RunRecord, folder: str) -> None:
        """Add an attempt at `target` from `base` (recorded in `folder`) to the counts and attempts."""
        self.total += record.env_steps
        self.phase_steps += record.env_steps
        self.steps[target] = self.steps.get(target, 0) + record.env_steps
        self.attempts[target].append(
            Attempt(
                base=base,
                outcome=record.outcome,
                env_steps=record.env_steps,
                cost=record.cost,
                rejected_at=record.rejected_at,
                run_dir=folder,
            )
        )


def run_continual(plan: ContinualPlan, tracker: Any = None) -> ContinualSummary:
    """Learn every task of the plan's task set continually, from the plan's start, weights and
    first tree (learn/planning.py); write and return summary.json. The re-plans after a
    rejection are the rule's on the weights."""
    settings, rule, seed, start, root = plan.settings, plan.rule, plan.seed, plan.start, plan.root
    costs, cost_model, plan_seed = plan.weights, plan.options.cost_model, plan.plan_seed
    first, prediction, costs_info = plan.first, plan.prediction, plan.measured
    if start.done:
        log.info("continual run %s already finished; force=true to run it again", root)
        return start.previous
    library, progress = _begin_phase(settings, root, rule, start)
    replan = partial(_replan, costs, rule, plan_seed, settings.tasks, progress)
    initial = first if first is not None and not progress.learned else replan()
    log.info("curriculum (%s):\n%s", rule, initial.render())
    _learn(settings, root, seed, library, progress, initial, replan, tracker)
    per_task = _per_task(settings, seed, library, progress, start, plan.options.evaluation)
    phases = _all_phases(settings, start, progress, initial, costs, cost_model, costs_info)
    summary = ContinualSummary(
        rule=rule,
        seed=seed,
        plan_seed=plan_seed,
        cost_model=cost_model,
        planner="simulated" if first is not None else "edmonds",
        threshold=settings.budget.threshold,
        tasks=list(settings.tasks),
        order=list(progress.learned),
        per_task=per_task,
        totals=_totals(progress, phases),
        prediction=prediction,
        # the last phase's initial plan: every task, those held at its start fixed
        curriculum=initial.to_dict(),
        replans=[{**r, "phase": p.phase} for p in phases for r in p.replans],
        phases=phases,
        library=start.library,
        costs=costs_info,
        basis=plan.basis,
        config=settings.config,
        folder=root,
    )
    if plan.basis is not None:
        spent = measurement(summary, plan.basis, settings.store)
        summary.totals = replace(summary.totals, measurement=spent, end_to_end=summary.totals.env_steps + spent)
    write_summary(root, summary)
    return summary


def _begin_phase(settings: Settings, root: Path, rule: str, start: Start) -> tuple[SkillLibrary, _Progress]:
    """Check the inputs, install M_0 in the run's own library and set up the phase's running state."""
    if settings.force and root.exists():
        move_aside(root)
    todo = start.todo(settings.tasks)
    if rule != "scratch":
        check_rejection_inputs(settings, todo)
    library = SkillLibrary(root / "skills")
    started = time.time()
    if start.install is not None:
        for skill in start.install.skills.values():
            install(skill, library, start.install.source)
        write_json(root / "library.json", {"kind": "initial_library", **start.install.to_dict()})
    progress = _Progress.resume(start, library, settings.tasks, started)
    if not settings.transfer.allow_failed_base:
        # a held skill that never reached the threshold is no base for the new tasks
        progress.removed.update((t, n) for t in progress.learned if not progress.reached[t] for n in todo)
    return library, progress


def _replan(costs: pd.DataFrame | None, rule: str, plan_seed: int, tasks: list[str], progress: _Progress) -> Curriculum:
    """The curriculum of every task, the learned ones fixed and the removed edges left out."""
    fixed = {t: SCRATCH if b == LIBRARY else b for t, b in progress.learned.items()}  # M_0 sits in the root
    return plan(costs, rule, seed=plan_seed, tasks=tasks, learned=fixed, removed=set(progress.removed))


def _learn(
    settings: Settings,
    root: Path,
    seed: int,
    library: SkillLibrary,
    progress: _Progress,
    current: Curriculum,
    replan: Callable[[], Curriculum],
    tracker: Any,
) -> None:
    """Learn the tasks in `current`'s order; a rejected or failed transfer removes its edge and re-plans."""
    tasks = settings.tasks
    while len(progress.learned) < len(tasks):
        target = next(t for t in current.order if t not in progress.learned)
        base = current.parent[target]
        progress.number += 1
        offset = OffsetTracker(tracker, progress.total)
        record, out = _attempt(settings, root, progress.number, base, target, seed, library, progress.skills, offset)
        progress.count(target, base, record, str(out.relative_to(root)))
        if tracker is not None:
            metrics = {"continual/tasks_learned": len(progress.learned), "continual/attempts": progress.number}
            tracker.log(metrics, step=progress.total)
        if record.outcome == "success" or base == SCRATCH:
            # A scratch edge is never removed: if it ran out of budget, the task keeps its
            # best effort (marked as not reached) so the others can still be learned.
            progress.learned[target] = base
            progress.reached[target] = record.outcome == "success"
            if record.skill is not None:
                progress.skills[target] = library.get(record.skill)
            out_of = [(target, t) for t in tasks if t != target and t not in progress.learned]
            if out_of and not progress.reached[target] and not settings.transfer.allow_failed_base:
                # a skill that never reached the threshold is no base for the others
                progress.removed.update(out_of)
                current = replan()
                progress.replans.append(
                    {"after_attempt": progress.number, "base_not_reached": target, "curriculum": current.to_dict()}
                )
            continue
        progress.removed.add((base, target))
        log.info("%s -> %s %s: removing the edge and re-planning", base, target, record.outcome)
        current = replan()
        progress.replans.append(
            {"after_attempt": progress.number, "removed": [base, target], "curriculum": current.to_dict()}
        )


def _per_task(
    settings: Settings, seed: int, library: SkillLibrary, progress: _Progress, start: Start, evaluation: EvalConfig
) -> dict[str, TaskResult]:
    """The summary's per_task: a task of a finished phase as it was, a new one with its attempts and skill."""
    per_task = {}
    for task in settings.tasks:
        if task in start.earlier:
            per_task[task] = start.earlier[task]  # learned in an earlier phase: kept as it was
            continue
        skill = progress.skills.get(task)
        per_task[task] = TaskResult(
            base=progress.learned[task],
            reached_threshold=progress.reached[task],
            attempts=list(progress.attempts[task]),
            env_steps=progress.steps.get(task, 0),
            skill=skill.id if skill else None,
            success_when_stored=skill.meta.get("success_rate") if skill else None,
            success_at_end=success_at_end(settings, seed, library, skill, evaluation),
            source=skill.meta.get("source") if skill and progress.learned[task] == LIBRARY else None,
        )
    return per_task


def success_at_end(
    settings: Settings, seed: int, library: SkillLibrary, skill: Skill | None, evaluation: EvalConfig
) -> float | None:
    """The success rate of a task's final skill at the end of the run (None: no skill or no episodes)."""
    if skill is None or evaluation.episodes <= 0:
        return None
    from skill_builder.rl.evaluation import success_rate

    return success_rate(
        library,
        skill,
        evaluation.episodes,
        evaluation_seed(seed),
        evaluation.deterministic,
        ppo=settings.ppo,
        goal_seed=settings.env.goal_seed,
    )


def _all_phases(
    settings: Settings,
    start: Start,
    progress: _Progress,
    initial: Curriculum,
    costs: pd.DataFrame | None,
    cost_model: str,
    costs_info: dict[str, Any] | None,
) -> list[Phase]:
    """The summary's phases: those of the summary this run continues, then this one."""
    tasks = settings.tasks
    todo = start.todo(tasks)
    earlier = start.earlier
    before = {t: len(earlier[t].attempts) if t in earlier else 0 for t in tasks}  # the finished phases'
    new_attempts = [a for t in tasks for a in progress.attempts[t][before[t] :]]
    previous = start.previous.phases if start.previous is not None else []
    phase = Phase(
        phase=len(previous) + 1,
        task_set=list(tasks),
        held=start.held,
        tasks=[t for t in progress.learned if t in todo],
        env_steps=progress.phase_steps,
        attempts=progress.number - progress.first,
        rejections=sum(a.outcome == "rejected" for a in new_attempts),
        predicted=initial.predicted_cost,
        unmeasured_edges=initial.unmeasured,
        scratch=float(sum(_scratch_cost(costs, t) for t in todo)),
        cost_model=cost_model,
        curriculum=initial.to_dict(),
        replans=progress.replans,
        costs=costs_info,
        wall_time=time.time() - progress.started,
        config=settings.config,  # a later phase may run with other settings
    )
    return [*previous, phase]


def _totals(progress: _Progress, phases: list[Phase]) -> Totals:
    """The summary's totals: over every phase of the run."""
    every = [a for v in progress.attempts.values() for a in v]
    return Totals(
        env_steps=progress.total,
        predicted=float(sum(p.predicted for p in phases)),
        unmeasured_edges=int(sum(p.unmeasured_edges for p in phases)),
        scratch=float(sum(p.scratch for p in phases)),
        rejections=sum(a.outcome == "rejected" for a in every),
        failed_attempts=sum(a.outcome != "success" for a in every),
        attempts=progress.number,
        all_reached=all(progress.reached.values()),
        wall_time=float(sum(p.wall_time for p in phases)),
        library_tasks=sum(b == LIBRARY for b in progress.learned.values()),
        phases=len(phases),
    )


def _scratch_cost(costs: pd.DataFrame, task: str) -> float:
    """The cost of learning `task` from scratch (0 when unknown)."""
    value = float(costs.loc[SCRATCH, task]) if task in costs.columns else math.nan
    return 0.0 if math.isnan(value) else value


def initial_curriculum(summary: ContinualSummary) -> Curriculum:
    """The curriculum a continual run started from."""
    return Curriculum.from_dict(summary.curriculum)
