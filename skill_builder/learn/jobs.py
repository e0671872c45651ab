"""One run over a store: its settings, its inputs (base skill, scratch reference, cap), reuse of a
finished record, then the run (scratch, transfer, or transfer from a held skill)."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from skill_builder.config import BudgetConfig, EnvConfig, PPOConfig, TransferConfig, to_container
from skill_builder.env.tasks import SCRATCH
from skill_builder.errors import UserError
from skill_builder.rl.rejection import Reference, ScratchSeeds
from skill_builder.rl.training import RunSpec, config_hash, train_run
from skill_builder.store.layout import has_record, move_aside, random_policy_path, run_dir, scratch_dirs
from skill_builder.store.records import RunRecord, check_settings, goes_on, read_curve, read_record
from skill_builder.store.skills import SkillLibrary

log = logging.getLogger(__name__)


@dataclass
class Settings:
    """The plain-value view of a composed config that jobs need."""

    ppo: PPOConfig
    budget: BudgetConfig
    transfer: TransferConfig
    env: EnvConfig
    store: Path
    tasks: list[str]
    force: bool = False
    progress_every: int = 20_000
    config: dict[str, Any] = field(default_factory=dict)
    pause_at: int | None = None  # runs stop here, resumable (see RunSpec.pause_at)
    diagnostics: bool = False  # runs write ppo.csv (see RunSpec.diagnostics)

    @classmethod
    def from_cfg(cls, cfg: Any) -> Settings:
        return cls(
            ppo=OmegaConf.to_object(cfg.ppo),
            budget=OmegaConf.to_object(cfg.budget),
            transfer=OmegaConf.to_object(cfg.transfer),
            env=OmegaConf.to_object(cfg.env),
            store=Path(cfg.store),
            tasks=list(cfg.task_set.tasks),
            force=bool(cfg.force),
            progress_every=int(cfg.logger.log_every),
            config=to_container(cfg),
        )

    @property
    def library(self) -> SkillLibrary:
        return SkillLibrary(self.store / "skills")

    def spec(self, task: str, seed: int, out_dir: Path, library: SkillLibrary | None = None, **extra: Any) -> RunSpec:
        """A RunSpec with this view's settings; `extra` sets the run-specific fields."""
        return RunSpec(
            task=task,
            seed=seed,
            ppo=self.ppo,
            budget=self.budget,
            out_dir=out_dir,
            library=library or self.library,
            transfer=self.transfer,
            env=self.env,
            progress_every=self.progress_every,
            config=self.config,
            pause_at=self.pause_at,
            diagnostics=self.diagnostics,
            **extra,
        )

    def hash_for(self, base: str) -> str:
        return config_hash(self.ppo, self.budget, self.env, self.transfer if base != SCRATCH else None)

    def base_seed(self, seed: int) -> int:
        """The seed of the scratch skill a transfer of seed `seed` clones: `transfer.base_seed`,
        else the transfer's own."""
        return self.transfer.base_seed if self.transfer.base_seed is not None else seed

    def to_threshold(self) -> Settings:
        """These settings with runs that stop at the threshold (no `budget.stop_at`): how the race
        measures and how a continual learner learns."""
        return replace(self, budget=replace(self.budget, stop_at=None))


def existing_record(settings: Settings, base: str, task: str, seed: int) -> RunRecord | None:
    """The finished record of base -> task (seed) if there is one to reuse.

    With `force`, an existing run folder is moved aside (never deleted) and None returned.
    A record made with different settings is an error rather than silently reused.
    """
    directory = run_dir(settings.store, base, task, seed)
    if not has_record(directory):
        return None
    if settings.force:
        move_aside(directory)
        return None
    record = read_record(directory)
    check_settings(directory, record, settings.hash_for(base))
    if goes_on(record, settings.pause_at):
        log.info("resuming %s->%s seed %d: paused at %s env steps", base, task, seed, f"{record.env_steps:,}")
        return None
    log.info("skipping %s->%s seed %d: finished record in %s (%s)", base, task, seed, directory, record.outcome)
    return record


def scratch_records(store: Path, task: str) -> list[tuple[Path, RunRecord]]:
    """Every scratch record of `task` in the store (seed folders only). An unreadable one is an
    error naming it, as in planning: a reference, cap or scratch cost never rests on fewer seeds
    than the store holds without a word."""
    out = []
    for folder in scratch_dirs(store, task):
        try:
            out.append((folder, read_record(folder)))
        except UserError as ex:
            why = f"unreadable scratch record in {folder} ({ex}); fix or move it aside, then run again"
            raise UserError(why) from None
    return out


def scratch_curve(store: Path, task: str) -> Reference | None:
    """The target's from-scratch reference curve: the mean over its scratch records."""
    return Reference.from_curves([read_curve(d) for d, _ in scratch_records(store, task)])


def scratch_seeds(store: Path, task: str, threshold: float) -> ScratchSeeds | None:
    """The target's scratch seeds for the expected-cost rule: each one's curve and its cost at
    `threshold` (censored at the steps it spent, as in the scratch cost's one definition)."""
    from skill_builder.plan.costs import sample

    runs = [(read_curve(d), sample(r, threshold)) for d, r in scratch_records(store, task)]
    runs = [(c, s.steps) for c, s in runs if s is not None]
    return ScratchSeeds.from_curves([c for c, _ in runs], [k for _, k in runs]) if runs else None


def scratch_cost(settings: Settings, task: str, threshold: float | None = None) -> float | None:
    """The scratch cost of `task` at `threshold` (None: the budget's), by the one definition
    (plan.costs.scratch_costs: the censored mean over its seeds); None without records."""
    from skill_builder.plan.costs import scratch_costs

    records = [r for _, r in scratch_records(settings.store, task)]
    value = float(scratch_costs(records, [task], threshold)[task]) if records else math.nan
    return None if math.isnan(value) else value


def cap_steps(settings: Settings, task: str, threshold: float | None = None) -> int | None:
    """Where a transfer into `task` stops under `transfer.cap` unless it reached `threshold`
    (None: the budget's threshold); None without a cap."""
    if settings.transfer.cap == "none":
        return None
    cost = scratch_cost(settings, task, threshold)
    if cost is None:
        raise UserError(
            f"transfer.cap={settings.transfer.cap} needs a from-scratch record of '{task}' in {settings.store}; run: "
            f"python -m skill_builder mode=train task={task} store={settings.store}, or set transfer.cap=none"
        )
    return math.ceil(settings.transfer.cap_factor * cost)


def stop_cap(settings: Settings, task: str) -> int | None:
    """Under `budget.stop_at` above the threshold, where a transfer that went on past the
    threshold stops unless it reached `stop_at`: the target's scratch cost at `stop_at`, so going
    on costs no more than a scratch run would to get there (None without a cap or `stop_at`)."""
    stop_at = settings.budget.stop_at
    if stop_at is None or stop_at <= settings.budget.threshold + 1e-9:
        return None
    return cap_steps(settings, task, stop_at)


def random_return(settings: Settings, task: str) -> float:
    """A uniformly random policy's mean return on `task` (8 episodes), measured once per store
    and kept beside its scratch records."""
    from skill_builder.rl.evaluation import random_policy_return
    from skill_builder.store.files import read_json, write_json

    path = random_policy_path(settings.store, task)
    if path.exists():
        try:
            return float(read_json(path)["mean_return"])
        except (UserError, KeyError) as ex:
            log.warning("measuring again: %s (%s)", path, ex)
    value = random_policy_return(task, episodes=8, seed=0, goal_seed=settings.env.goal_seed)
    write_json(path, {"kind": "random_policy", "task": task, "episodes": 8, "mean_return": value})
    return value


def run_scratch(settings: Settings, task: str, seed: int, tracker: Any = None) -> RunRecord:
    """Train `task` from scratch into the store, unless a finished record exists."""
    found = existing_record(settings, SCRATCH, task, seed)
    if found is not None:
        return found
    record = train_run(settings.spec(task, seed, run_dir(settings.store, SCRATCH, task, seed)), tracker)
    random_return(settings, task)
    return record


def threshold_skill(record: RunRecord, threshold: float) -> str | None:
    """The id of the skill a run held when it first reached `threshold` (its snapshot, or its
    final skill when it stopped there); None if it never reached it."""
    key = f"{threshold:g}"
    if record.snapshots.get(key):
        return record.snapshots[key]
    step = record.threshold_steps.get(key)
    if step is not None and record.skill and step == record.env_steps:
        return record.skill
    if record.outcome == "success" and abs(record.threshold - threshold) < 1e-9 and not record.snapshots:
        return record.skill  # a record from before snapshots: it stopped at the threshold
    return None


def base_skill_for(settings: Settings, base: str, seed: int) -> Any:
    """The scratch skill of `base` to clone (seed `transfer.base_seed`, default the run's): the
    skill as it was when it first reached the threshold. A base that never reached it is refused
    unless `transfer.allow_failed_base`."""
    want = settings.base_seed(seed)
    directory = run_dir(settings.store, SCRATCH, base, want)
    train = f"python -m skill_builder mode=train task={base} seed={want} store={settings.store}"
    if not has_record(directory):
        raise UserError(f"no skill for base '{base}' (seed {want}) in {settings.store}; train it with: {train}")
    record = read_record(directory)
    skill_id = threshold_skill(record, settings.budget.threshold)
    if skill_id is None:
        if not settings.transfer.allow_failed_base:
            raise UserError(
                f"the base skill '{base}' (seed {want}) never reached the threshold {settings.budget.threshold:g}; "
                "choose another base or set transfer.allow_failed_base=true"
            )
        skill_id = record.skill
    if skill_id is None:
        raise UserError(f"the scratch run {directory} stored no skill; rerun it with: {train} force=true")
    return settings.library.get(skill_id)


def transfer_spec(
    settings: Settings,
    base: str,
    target: str,
    seed: int,
    out_dir: Path,
    skill: Any,
    base_library: SkillLibrary,
    **extra: Any,
) -> RunSpec:
    """The one setup of a transfer of `skill` (recorded as base `base`) into `target`: the
    target's scratch curve or seeds for the rejection rule (an error without them), the random
    policy's return, the cap and the stop-cap; `extra` sets the other RunSpec fields."""
    reference = seeds = None
    if settings.transfer.rejection:  # the one input the chosen rule reads
        if settings.transfer.rejection_rule == "expected":
            seeds = scratch_seeds(settings.store, target, settings.budget.threshold)
        else:
            reference = scratch_curve(settings.store, target)
        if reference is None and seeds is None:
            raise UserError(
                f"no from-scratch record for target '{target}' in {settings.store} (the rejection rule "
                f"needs its curve); run: python -m skill_builder mode=train task={target} "
                f"store={settings.store}, or set transfer.rejection=false"
            )
    return settings.spec(
        target,
        seed,
        out_dir,
        base=base,
        base_skill=skill,
        base_library=base_library,
        base_seed=int(skill.meta.get("seed", seed)),
        scratch_reference=reference,
        scratch_seeds=seeds,
        random_return=random_return(settings, target),
        cap_steps=cap_steps(settings, target),
        stop_cap=stop_cap(settings, target),
        **extra,
    )


def run_transfer(settings: Settings, base: str, target: str, seed: int, tracker: Any = None) -> RunRecord:
    """Clone the base's scratch skill and fine-tune it on `target`, unless already done."""
    found = existing_record(settings, base, target, seed)
    if found is not None:
        return found
    skill = base_skill_for(settings, base, seed)
    out = run_dir(settings.store, base, target, seed)
    return train_run(transfer_spec(settings, base, target, seed, out, skill, settings.library), tracker)


def scratch_reached(settings: Settings, task: str, seed: int) -> bool:
    """Whether the store's scratch run of `task` and `seed` reached the threshold (a base to clone)."""
    directory = run_dir(settings.store, SCRATCH, task, seed)
    if not has_record(directory):
        return False
    return threshold_skill(read_record(directory), settings.budget.threshold) is not None


def base_skill_kept(settings: Settings, task: str, seed: int) -> bool:
    """Whether the store holds the skill a transfer would clone from the scratch run of `task`
    and `seed` (its threshold snapshot, or with `transfer.allow_failed_base` its final skill):
    records copied in without their skills are costs and references, not bases."""
    directory = run_dir(settings.store, SCRATCH, task, seed)
    if not has_record(directory):
        return False
    record = read_record(directory)
    skill_id = threshold_skill(record, settings.budget.threshold)
    if skill_id is None and settings.transfer.allow_failed_base:
        skill_id = record.skill
    return skill_id is not None and (settings.library.root / skill_id / "meta.json").exists()


def run_library_transfer(settings: Settings, skill: Any, target: str, seed: int, tracker: Any = None) -> RunRecord:
    """Clone a held skill (learn.library.LibrarySkill) and fine-tune it on `target` (transfer
    seed `seed`), recorded under the base label `<task>@<key>`, unless already done."""
    base = skill.label
    found = existing_record(settings, base, target, seed)
    if found is not None:
        return found
    out = run_dir(settings.store, base, target, seed)
    spec = transfer_spec(settings, base, target, seed, out, skill.get(), SkillLibrary(skill.path.parent))
    return train_run(spec, tracker)
