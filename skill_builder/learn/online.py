"""The online curriculum, run for real (`curriculum=online`): no matrix, every env step counted.

Task by task (plan/online.py decides which and how), the run probes its held skills on the next
task, races the best of them beside a from-scratch arm of the task, and keeps the winner's skill
in its own library (never overwritten). Every probe and arm is a run of the store, trained by
the dispatcher (learn/dispatch.py), `jobs` at a time:

- a probe of held skill `h` on task `t` is the transfer `h@<key> -> t` paused right after its
  value warm-up: its record's `jumpstart` (the clone's episodes before any policy update) is the
  probe, and a raced candidate goes on from that very checkpoint;
- the scratch arm is the store's scratch run of `t` with the run's seed, the same run the
  scratch rule of that seed learns `t` with (paired by construction);
- a transfer arm runs without the rejection rule and the cap: both need the target's scratch
  curve, which online learning does not have; the live scratch arm takes their place.

Every decision is a function of the runs' records (`settle`), so a killed run, rerun with the same
command, finds its runs at their pauses and takes the same decisions. Layout: the arms and
probes under `<store>/runs/` like every run; `<store>/continual/online/seed<k>/` holds
`summary.json` (each task's arms as its attempts, with the steps the race gave them, and its
probes), `skills/` and `library.json` (an initial library, if any).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from skill_builder.config import EvalConfig, OnlineConfig
from skill_builder.env.tasks import SCRATCH
from skill_builder.errors import UserError
from skill_builder.learn.continual import success_at_end
from skill_builder.learn.dispatch import Dispatcher, RunKey, Tracking, Want
from skill_builder.learn.jobs import Settings, threshold_skill
from skill_builder.learn.library import LIBRARY, LibrarySkill, install, own_skill
from skill_builder.learn.start import Start
from skill_builder.plan.curriculum import Curriculum
from skill_builder.plan.online import Probe, Settled, choose_candidates, next_task, settle
from skill_builder.plan.race import curve_signal, spent_at
from skill_builder.store.files import write_json
from skill_builder.store.layout import continual_dir, has_record, move_aside
from skill_builder.store.records import OUTRUN, RunRecord, read_curve, read_record, write_record
from skill_builder.store.skills import SkillLibrary
from skill_builder.store.summary import Attempt, ContinualSummary, Phase, TaskResult, Totals, write_summary

log = logging.getLogger(__name__)

ONLINE = "online"


def arm_settings(settings: Settings) -> Settings:
    """The settings of the online runs: to the threshold, transfers without rejection or cap."""
    transfer = replace(settings.transfer, rejection=False, cap="none")
    return replace(settings.to_threshold(), transfer=transfer)


def check_online(settings: Settings, rule: OnlineConfig) -> None:
    """Settings the online rule cannot run with: a one-line error."""
    if not settings.transfer.warmup:
        raise UserError("curriculum=online probes a skill with its transfer's warm-up: set transfer.warmup=true")
    if rule.first_rung <= settings.transfer.warmup_steps:
        raise UserError(
            f"curriculum.online.first_rung={rule.first_rung} must exceed transfer.warmup_steps="
            f"{settings.transfer.warmup_steps} (the probe)"
        )


@dataclass
class _Run:
    """An online run's state: where it is, what it holds, what it learned."""

    settings: Settings
    rule: OnlineConfig
    seed: int
    root: Path
    dispatcher: Dispatcher
    library: SkillLibrary
    held: dict[str, LibrarySkill]  # task -> its skill in the run's own library (a base)
    learned: dict[str, str]  # task -> the base it was learned from, in learning order
    reached: dict[str, bool]
    results: dict[str, TaskResult] = field(default_factory=dict)

    def key(self, arm: str, task: str) -> RunKey:
        """The run of `arm` (a held task, or scratch) into `task`."""
        return RunKey(SCRATCH, task, self.seed) if arm == SCRATCH else RunKey.held(self.held[arm], task, self.seed)

    def record(self, arm: str, task: str) -> RunRecord:
        """The arm's record; one not started yet counts as paused at 0 env steps."""
        folder = self.key(arm, task).folder(self.settings)
        if not has_record(folder):
            return RunRecord(task, arm, self.seed, "paused", None, 0, self.settings.budget.threshold)
        return read_record(folder)


def run_online(
    settings: Settings,
    rule: OnlineConfig,
    seed: int,
    start: Start,
    evaluation: EvalConfig,
    tracking: Tracking | None = None,
    jobs: int = 1,
) -> ContinualSummary:
    """Learn every task of the task set online from `start` (module docstring); write and return summary.json."""
    check_online(settings, rule)
    root = continual_dir(settings.store, ONLINE, seed)
    if start.done:
        log.info("online run %s already finished; force=true to run it again", root)
        return start.previous
    dispatcher = Dispatcher(arm_settings(settings), tracking, jobs)
    run, started = _begin(settings, rule, seed, start, root, dispatcher), time.time()
    while len(run.learned) < len(settings.tasks):
        todo = [t for t in settings.tasks if t not in run.learned]
        probes = _probe(run, todo if rule.order == "least_known" else todo[:1])
        task = next_task(todo, probes, rule)
        mine = {h: probes[(h, task)] for h in run.held}
        arms = [*choose_candidates(mine, rule), SCRATCH]
        log.info("online: %s; arms %s (probes %s)", task, ", ".join(arms), _probe_text(mine))
        settled, records = _race(run, task, arms)
        _keep(run, task, records, settled, mine)
    summary = _summary(run, start, evaluation, time.time() - started)
    write_summary(root, summary)
    return summary


def _begin(settings: Settings, rule: OnlineConfig, seed: int, start: Start, root: Path, dispatcher: Dispatcher) -> _Run:
    """Set the run up: a fresh folder with `force`, the initial library installed, its state from `start`."""
    if settings.force and root.exists():
        move_aside(root)
    library = SkillLibrary(root / "skills")
    if start.install is not None:
        for skill in start.install.skills.values():
            install(skill, library, start.install.source)
        write_json(root / "library.json", {"kind": "initial_library", **start.install.to_dict()})
    held = {t: own_skill(library, t, sid) for t, sid in start.skills.items() if t in start.bases}
    run = _Run(settings, rule, seed, root, dispatcher, library, held, dict(start.learned), dict(start.reached))
    run.results = dict(start.earlier)
    for task in [t for t in start.learned if t not in start.earlier]:  # M_0's: held from step 0
        skill = library.get(start.skills[task])
        run.results[task] = TaskResult(
            base=LIBRARY,
            reached_threshold=start.reached[task],
            skill=skill.id,
            success_when_stored=skill.meta.get("success_rate"),
            source=skill.meta.get("source"),
        )
    return run


def _probe(run: _Run, tasks: list[str]) -> dict[tuple[str, str], Probe]:
    """Every held skill's probe on `tasks`, each a transfer paused after its warm-up (run once)."""
    warmup = run.settings.transfer.warmup_steps
    pairs = [(h, t) for h in run.held for t in tasks]
    run.dispatcher.run((Want(run.key(h, t), warmup) for h, t in pairs), stage="probes", max_steps=warmup)
    out = {}
    for h, t in pairs:
        jumpstart = run.record(h, t).jumpstart or {}
        out[(h, t)] = (float(jumpstart.get("success_rate", 0.0)), float(jumpstart.get("mean_return", 0.0)))
    return out


def _probe_text(probes: dict[str, Probe]) -> str:
    return ", ".join(f"{h} {s:.2f}/{r:.0f}" for h, (s, r) in probes.items()) or "none held"


def _race(run: _Run, task: str, arms: list[str]) -> tuple[Settled, dict[str, RunRecord]]:
    """Run the race of `arms` on `task` until `settle` needs nothing more; mark the stopped arms
    outrun. The settled race and the arms' records it was settled on."""
    while True:
        records = {a: run.record(a, task) for a in arms}

        def signal(arm: str, steps: int) -> tuple[float, ...]:
            return curve_signal(read_curve(run.key(arm, task).folder(run.settings)), steps)

        settled = settle(records, run.rule, signal)
        if settled.done:
            break
        run.dispatcher.run((Want(run.key(a, task), at) for a, at in settled.need.items()), stage=f"race {task}")
    for arm in arms:
        record, folder = records[arm], run.key(arm, task).folder(run.settings)
        if record.outcome == "paused" and settled.given[arm] <= record.env_steps:
            records[arm] = replace(record, outcome=OUTRUN, stopped_by=settled.why[arm])
            write_record(folder, records[arm], read_curve(folder))
    return settled, records


def _keep(run: _Run, task: str, records: dict[str, RunRecord], settled: Settled, probes: dict[str, Probe]) -> None:
    """Keep the winner's skill in the run's library, and the task's result with every arm and probe."""
    arms = list(records)
    winner = settled.winner(records)
    won = records[winner]
    reached = won.cost is not None and settled.given[winner] >= won.cost
    skill_id, kept = threshold_skill(won, run.settings.budget.threshold) or won.skill, None
    if skill_id is not None and (reached or (run.settings.library.root / skill_id).exists()):
        source = run.settings.library.get(skill_id)  # a skill at the threshold must be there: an error names it
        kept = run.library.copy_in(source.path, source.id)
        run.held[task] = own_skill(run.library, task, kept.id)
    elif skill_id is not None:  # a clone of the repository keeps only the skills a later stage needs
        log.warning("online: %s's skill %s (short of the threshold) is not in the store; none kept", task, skill_id)
    run.learned[task], run.reached[task] = winner, reached
    if not reached and not run.settings.transfer.allow_failed_base:
        run.held.pop(task, None)  # a skill short of the threshold is no base
    attempts = [_attempt(run, a, task, records[a], settled.given[a], a == winner) for a in arms]
    probed = [_probe_entry(run, h, task, probes[h], h in arms) for h in probes]
    steps = sum(a.env_steps for a in attempts) + sum(p["env_steps"] for p in probed if not p["raced"])
    run.results[task] = TaskResult(
        base=winner,
        reached_threshold=reached,
        attempts=attempts,
        env_steps=steps,
        skill=kept.id if kept else None,
        success_when_stored=kept.meta.get("success_rate") if kept else None,
        probes=probed,
    )
    log.info("online: %s learned from %s (%s env steps with its probes and arms)", task, winner, f"{steps:,}")


def _tree(run: _Run, order: list[str]) -> Curriculum:
    """The tree the run learned along, each edge priced at what its task cost (probes and arms)."""
    parent = {t: SCRATCH if run.learned[t] == LIBRARY else run.learned[t] for t in order}
    edges = [(parent[t], t, float(run.results[t].env_steps)) for t in order]
    held = [t for t in order if run.learned[t] == LIBRARY]
    return Curriculum(ONLINE, parent, order, edges, float(sum(c for _, t, c in edges if t not in held)), held)


def _relative(run: _Run, folder: Path) -> str:
    """A store run's folder relative to the continual run's (how attempts name their runs)."""
    return str(Path("..", "..", "..") / folder.relative_to(run.settings.store))


def _attempt(run: _Run, arm: str, task: str, record: RunRecord, given: int, won: bool) -> Attempt:
    """One arm of a task's race as an attempt: the steps the race gave it, and how it ended
    (success for a winner at the threshold, outrun for an arm the race stopped)."""
    reached = won and record.cost is not None and given >= record.cost
    stopped = given < spent_at(record) or record.outcome in ("paused", OUTRUN)
    return Attempt(
        base=arm,
        outcome="success" if reached else OUTRUN if stopped and not won else record.outcome,
        env_steps=int(given),
        cost=int(record.cost) if reached else None,
        run_dir=_relative(run, run.key(arm, task).folder(run.settings)),
    )


def _probe_entry(run: _Run, held: str, task: str, probe: Probe, raced: bool) -> dict[str, Any]:
    folder = run.key(held, task).folder(run.settings)
    return {
        "base": held,
        "success_rate": probe[0],
        "mean_return": probe[1],
        "env_steps": run.settings.transfer.warmup_steps,
        "raced": raced,  # a raced probe's steps are its arm's first
        "run_dir": _relative(run, folder),
    }


def _summary(run: _Run, start: Start, evaluation: EvalConfig, wall_time: float) -> ContinualSummary:
    """The run's summary.json: every task's arms and probes; its env steps are all of them."""
    s, tasks = run.settings, run.settings.tasks
    for task, result in run.results.items():
        if task not in start.earlier and result.skill and result.success_at_end is None:
            result.success_at_end = success_at_end(s, run.seed, run.library, run.library.get(result.skill), evaluation)
    new = [t for t in run.learned if t not in start.learned]
    steps = sum(run.results[t].env_steps for t in new)
    every = [a for t in new for a in run.results[t].attempts]
    previous = start.previous.totals if start.previous is not None else Totals()
    phase = Phase(
        phase=len(start.previous.phases) + 1 if start.previous else 1,
        task_set=list(tasks),
        held=start.held,
        tasks=new,
        env_steps=steps,
        attempts=len(every),
        wall_time=wall_time,
        config=s.config,
    )
    totals = Totals(
        env_steps=previous.env_steps + steps,
        attempts=previous.attempts + len(every),
        failed_attempts=previous.failed_attempts + sum(a.outcome != "success" for a in every),
        all_reached=all(run.reached.values()),
        wall_time=(previous.wall_time or 0.0) + wall_time,
        library_tasks=sum(b == LIBRARY for b in run.learned.values()),
        phases=phase.phase,
        measurement=0,  # every probe and arm is in env_steps: the run measured as it learned
        end_to_end=previous.env_steps + steps,
    )
    order = list(run.learned)
    return ContinualSummary(
        rule=ONLINE,
        seed=run.seed,
        plan_seed=run.seed,
        cost_model=str(s.config.get("curriculum", {}).get("cost_model", "expected")),  # kept for resuming
        planner="online",
        threshold=s.budget.threshold,
        tasks=list(tasks),
        order=order,
        per_task={t: run.results[t] for t in tasks},
        totals=totals,
        curriculum=_tree(run, order).to_dict(),
        phases=[*(start.previous.phases if start.previous else []), phase],
        library=start.library,
        basis=[],  # no run but its own: every probe and arm is in its env steps
        config=s.config,
        folder=run.root,
    )
