"""The continual learner (Algorithm 2 of Zentner et al. 2021).

Plan a curriculum from the cost matrix, then learn the tasks in its order, each from its
parent's skill. A rejected (or budget-exhausted) transfer removes that edge; the rest is
re-planned with the learned skills available as bases. Every attempt is kept; skills
are stored in the run's own library and never overwritten.

Layout: ``<store>/continual/<rule>/seed<k>/`` holds ``summary.json``, ``skills/`` and
``attempts/NN_<base>__<target>/`` (a record and curve each). Rerunning the same command
reuses the attempts already recorded, so an interrupted run continues where it stopped.
"""

from __future__ import annotations

import logging
import shutil
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .config import EvalConfig
from .curriculum import Curriculum, plan
from .errors import UserError
from .io import read_json, write_json
from .records import RunRecord, read_curve, read_record, run_dir, write_record
from .runs import Settings, cap_steps, random_return, scratch_curve, threshold_skill
from .skills import Skill, SkillLibrary
from .tasks import SCRATCH
from .training import train_run

log = logging.getLogger(__name__)


class OffsetTracker:
    """Forwards to a tracker with steps shifted, so a continual run has one step axis."""

    def __init__(self, tracker: Any, offset: int = 0) -> None:
        self.tracker, self.offset = tracker, offset

    def log(self, metrics: dict[str, Any], step: int | None = None) -> None:
        if self.tracker is not None:
            self.tracker.log(metrics, None if step is None else step + self.offset)


def continual_dir(store: Path, rule: str, seed: int) -> Path:
    """Where a continual run of `rule` with `seed` lives."""
    return Path(store) / "continual" / rule / f"seed{seed}"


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
    out = root / "attempts" / f"{number:02d}_{base}__{target}"
    if (out / "record.json").exists():
        record = read_record(out)
        log.info("reusing attempt %s (%s)", out.name, record.outcome)
        return record, out
    if base == SCRATCH:
        reused = _reuse_scratch_run(settings, target, seed, out, library)
        if reused is not None:
            return reused, out
    transfer = base != SCRATCH
    reference = scratch_curve(settings, target) if transfer and settings.transfer.rejection else None
    spec = settings.spec(
        target,
        seed,
        out,
        library,
        base=base,
        base_skill=skills.get(base),
        base_library=library,
        base_seed=seed if transfer else None,
        scratch_reference=reference,
        random_return=random_return(settings, target) if transfer else None,
        cap_steps=cap_steps(settings, target) if transfer else None,
        # a scratch run that ran out of budget still yields the skill later tasks build on
        save_skill="success" if transfer else "always",
    )
    spec.budget = replace(spec.budget, stop_at=None)  # a continual learner stops at the threshold
    return train_run(spec, tracker), out


def _reuse_scratch_run(settings: Settings, task: str, seed: int, out: Path, library: SkillLibrary) -> RunRecord | None:
    """A scratch attempt is the store's scratch run of the same task, seed and settings: runs
    are deterministic, so when that run is recorded it is copied in instead of trained again.
    A run that went on past the threshold (`budget.stop_at`) is cut at the threshold: its
    skill snapshot there, its curve up to there, and its steps to there are what counts."""
    source = run_dir(settings.store, SCRATCH, task, seed)
    if not (source / "record.json").exists():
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
    copied = library.root / skill.id
    if not copied.exists():
        library.root.mkdir(parents=True, exist_ok=True)
        tmp = library.root / f".{skill.id}.copy"
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.copytree(skill.path, tmp)
        tmp.rename(copied)
    curve = read_curve(source)
    if record.cost is not None and record.env_steps > record.cost:
        curve = curve[curve["env_steps"] <= record.cost]
        cut = {t: s for t, s in record.threshold_steps.items() if s is not None and s <= record.cost}
        record = replace(record, env_steps=int(record.cost), skill=skill.id, threshold_steps=cut)
    write_record(out, record, curve)
    log.info("scratch attempt %s: reusing the identical run %s", out.name, source)
    return record


def check_rejection_inputs(settings: Settings, tasks: list[str]) -> None:
    """The rejection rule needs each target's from-scratch curve: fail before training."""
    if not settings.transfer.rejection:
        return
    missing = [t for t in tasks if scratch_curve(settings, t) is None]
    if missing:
        raise UserError(
            f"no from-scratch record in {settings.store} for {', '.join(missing)} (the rejection rule needs "
            f"them); run: python -m skill_builder -m sweep=scratch store={settings.store}, "
            "or set transfer.rejection=false"
        )


def run_continual(
    settings: Settings,
    costs: pd.DataFrame,
    rule: str,
    seed: int,
    plan_seed: int | None = None,
    evaluation: EvalConfig | None = None,
    tracker: Any = None,
    cost_model: str = "expected",
) -> dict[str, Any]:
    """Learn every task of `settings.tasks` continually; write and return summary.json.
    `cost_model` names how `costs` priced the edges (kept in the summary)."""
    tasks = settings.tasks
    root = continual_dir(settings.store, rule, seed)
    summary_path = root / "summary.json"
    if summary_path.exists() and not settings.force:
        done = read_json(summary_path)
        if done.get("cost_model", "paper") != cost_model:
            raise UserError(
                f"{root} was planned with curriculum.cost_model={done.get('cost_model', 'paper')}, not {cost_model}; "
                "use another store= or force=true to run it again"
            )
        log.info("continual run %s already finished; force=true to run it again", root)
        return done
    if settings.force and root.exists():
        root.rename(root.with_name(f"{root.name}.replaced-{time.strftime('%Y%m%d-%H%M%S')}"))
    if rule != "scratch":
        check_rejection_inputs(settings, tasks)
    plan_seed = seed if plan_seed is None else plan_seed
    library = SkillLibrary(root / "skills")
    t0 = time.time()

    current = plan(costs, rule, seed=plan_seed, tasks=tasks)
    initial = current
    log.info("curriculum (%s):\n%s", rule, current.render())
    learned: dict[str, str] = {}
    skills: dict[str, Skill] = {}
    reached: dict[str, bool] = {}
    removed: set[tuple[str, str]] = set()
    attempts: dict[str, list[dict[str, Any]]] = {t: [] for t in tasks}
    replans: list[dict[str, Any]] = []
    total, number = 0, 0
    steps_per_task: dict[str, int] = {}
    while len(learned) < len(tasks):
        target = next(t for t in current.order if t not in learned)
        base = current.parent[target]
        number += 1
        record, out = _attempt(
            settings, root, number, base, target, seed, library, skills, OffsetTracker(tracker, total)
        )
        total += record.env_steps
        steps_per_task[target] = steps_per_task.get(target, 0) + record.env_steps
        attempts[target].append(
            {
                "base": base,
                "outcome": record.outcome,
                "env_steps": record.env_steps,
                "cost": record.cost,
                "rejected_at": record.rejected_at,
                "run_dir": str(out.relative_to(root)),
            }
        )
        if tracker is not None:
            tracker.log({"continual/tasks_learned": len(learned), "continual/attempts": number}, step=total)
        if record.outcome == "success" or base == SCRATCH:
            # A scratch edge is never removed: if it ran out of budget, the task keeps its
            # best effort (marked as not reached) so the others can still be learned.
            learned[target] = base
            reached[target] = record.outcome == "success"
            if record.skill is not None:
                skills[target] = library.get(record.skill)
            if not reached[target] and not settings.transfer.allow_failed_base:
                # a skill that never reached the threshold is no base for the others
                removed.update((target, t) for t in tasks if t != target and t not in learned)
                current = plan(costs, rule, seed=plan_seed, tasks=tasks, learned=dict(learned), removed=set(removed))
            continue
        removed.add((base, target))
        log.info("%s -> %s %s: removing the edge and re-planning", base, target, record.outcome)
        current = plan(costs, rule, seed=plan_seed, tasks=tasks, learned=dict(learned), removed=set(removed))
        replans.append({"after_attempt": number, "removed": [base, target], "curriculum": current.to_dict()})

    evaluation = evaluation or EvalConfig()
    per_task = {}
    for task in tasks:
        skill = skills.get(task)
        at_end = None
        if skill is not None and evaluation.episodes > 0:
            from .evaluation import success_rate

            at_end = success_rate(
                library,
                skill,
                evaluation.episodes,
                seed + 10_000,
                evaluation.deterministic,
                goal_seed=settings.env.goal_seed,
            )
        per_task[task] = {
            "base": learned[task],
            "reached_threshold": reached[task],
            "attempts": attempts[task],
            "env_steps": steps_per_task.get(task, 0),
            "skill": skill.id if skill else None,
            "success_when_stored": skill.meta.get("success_rate") if skill else None,
            "success_at_end": at_end,
        }
    scratch_total = float(np.nansum([costs.loc[SCRATCH, t] for t in tasks]))
    summary = {
        "kind": "continual",
        "rule": rule,
        "seed": seed,
        "plan_seed": plan_seed,
        "cost_model": cost_model,
        "threshold": settings.budget.threshold,
        "tasks": tasks,
        "order": list(learned),
        "per_task": per_task,
        "totals": {
            "env_steps": total,
            "predicted": initial.predicted_cost,
            "unmeasured_edges": initial.unmeasured,
            "scratch": scratch_total,
            "rejections": sum(a["outcome"] == "rejected" for v in attempts.values() for a in v),
            "failed_attempts": sum(a["outcome"] != "success" for v in attempts.values() for a in v),
            "attempts": number,
            "all_reached": all(reached.values()),
            "wall_time": time.time() - t0,
        },
        "curriculum": initial.to_dict(),
        "replans": replans,
        "config": settings.config,
    }
    write_json(summary_path, summary)
    return summary


def load_summaries(store: Path) -> list[dict[str, Any]]:
    """Every finished continual summary in a store."""
    out = []
    for path in sorted(Path(store).glob("continual/*/seed*/summary.json")):
        if not path.parent.name[4:].isdigit():
            continue
        try:
            summary = read_json(path)
            summary["_dir"] = str(path.parent)
            out.append(summary)
        except UserError as ex:
            log.warning("skipped %s: %s", path, ex)
    return out


def initial_curriculum(summary: dict[str, Any]) -> Curriculum:
    """The curriculum a continual run started from."""
    return Curriculum.from_dict(summary["curriculum"])
