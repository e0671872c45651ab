"""Scratch and transfer jobs over a store: find inputs, skip finished work, run, record."""

from __future__ import annotations

import logging
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from .config import BudgetConfig, EnvConfig, PPOConfig, TransferConfig, to_container
from .errors import UserError
from .records import RunRecord, read_curve, read_record, run_dir
from .skills import SkillLibrary
from .tasks import SCRATCH
from .training import RunSpec, config_hash, scratch_reference, train_run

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
            **extra,
        )

    def hash_for(self, base: str) -> str:
        return config_hash(self.ppo, self.budget, self.env, self.transfer if base != SCRATCH else None)


def existing_record(settings: Settings, base: str, task: str, seed: int) -> RunRecord | None:
    """The finished record of base -> task (seed) if there is one to reuse.

    With `force`, an existing run folder is moved aside (never deleted) and None returned.
    A record made with different settings is an error rather than silently reused.
    """
    directory = run_dir(settings.store, base, task, seed)
    if not (directory / "record.json").exists():
        return None
    if settings.force:
        aside = directory.with_name(f"{directory.name}.replaced-{time.strftime('%Y%m%d-%H%M%S')}")
        shutil.move(directory, aside)
        log.info("force=true: moved the old record to %s", aside)
        return None
    record = read_record(directory)
    if record.config_hash and record.config_hash != settings.hash_for(base):
        raise UserError(
            f"{directory} was made with other settings (config hash {record.config_hash}, now "
            f"{settings.hash_for(base)}); use another store= or force=true to rerun it"
        )
    log.info("skipping %s->%s seed %d: finished record in %s (%s)", base, task, seed, directory, record.outcome)
    return record


def scratch_curve(settings: Settings, task: str) -> Any:
    """The target's from-scratch reference curve: the mean over its scratch records."""
    dirs = sorted(p.parent for p in (settings.store / "runs" / f"{SCRATCH}__{task}").glob("seed*/record.json"))
    dirs = [d for d in dirs if d.name[4:].isdigit()]
    return scratch_reference([read_curve(d) for d in dirs]) if dirs else None


def run_scratch(settings: Settings, task: str, seed: int, tracker: Any = None) -> RunRecord:
    """Train `task` from scratch into the store, unless a finished record exists."""
    found = existing_record(settings, SCRATCH, task, seed)
    if found is not None:
        return found
    return train_run(settings.spec(task, seed, run_dir(settings.store, SCRATCH, task, seed)), tracker)


def base_skill_for(settings: Settings, base: str, seed: int) -> Any:
    """The scratch skill of `base` to clone (seed `transfer.base_seed`, default the run's)."""
    want = settings.transfer.base_seed if settings.transfer.base_seed is not None else seed
    skill = settings.library.find(base, base=SCRATCH, seed=want)
    if skill is None:
        raise UserError(
            f"no skill for base '{base}' (seed {want}) in {settings.library.root}; train it with: "
            f"python -m skill_builder mode=train task={base} seed={want} store={settings.store}"
        )
    return skill


def run_transfer(settings: Settings, base: str, target: str, seed: int, tracker: Any = None) -> RunRecord:
    """Clone the base's scratch skill and fine-tune it on `target`, unless already done."""
    found = existing_record(settings, base, target, seed)
    if found is not None:
        return found
    skill = base_skill_for(settings, base, seed)
    reference = None
    if settings.transfer.rejection:
        reference = scratch_curve(settings, target)
        if reference is None:
            raise UserError(
                f"no from-scratch record for target '{target}' in {settings.store} (the rejection rule "
                f"needs its curve); run: python -m skill_builder mode=train task={target} "
                f"store={settings.store}, or set transfer.rejection=false"
            )
    spec = settings.spec(
        target,
        seed,
        run_dir(settings.store, base, target, seed),
        base=base,
        base_skill=skill,
        base_library=settings.library,
        scratch_curve=reference,
    )
    return train_run(spec, tracker)


def ensure_matrix(
    settings: Settings,
    seeds: list[int],
    transfers: bool = True,
    tracking: dict[str, Any] | None = None,
    jobs: int = 1,
) -> Any:
    """The cost matrix of the store, first running every missing scratch run (and, with
    `transfers`, every missing base -> target run) of the task set for `seeds`, `jobs` at a
    time (separate processes). `tracking` holds Tracker arguments plus `group` and `config`."""
    from .costs import cost_matrix, load_records

    stages = [[(SCRATCH, t, s) for s in seeds for t in settings.tasks]]
    if transfers:
        stages.append([(b, t, s) for s in seeds for b in settings.tasks for t in settings.tasks])
    for stage in stages:
        todo = [job for job in stage if not (run_dir(settings.store, *job) / "record.json").exists() or settings.force]
        if jobs > 1 and len(todo) > 1:
            from joblib import Parallel, delayed

            Parallel(n_jobs=jobs, backend="loky")(delayed(_matrix_job)(settings, *job, tracking) for job in todo)
        else:
            for job in stage:
                _matrix_job(settings, *job, tracking)
    records, _ = load_records(settings.store)
    costs, _ = cost_matrix(records, settings.tasks)
    return costs


def _matrix_job(settings: Settings, base: str, target: str, seed: int, tracking: dict[str, Any] | None) -> None:
    from .tracking import Tracker

    if not logging.getLogger().handlers:  # a fresh worker process: keep the progress lines
        logging.basicConfig(level=logging.INFO, format="[%(asctime)s][%(name)s][%(levelname)s] - %(message)s")

    if base == SCRATCH:
        name, tags, fn = f"train:{target}:s{seed}", ["train", "scratch"], run_scratch
        args: tuple[Any, ...] = (settings, target, seed)
    else:
        name, tags, fn = f"transfer:{base}->{target}:s{seed}", ["transfer"], run_transfer
        args = (settings, base, target, seed)
    tracking = dict(tracking or {})
    group, config = tracking.pop("group", None), tracking.pop("config", {})
    tracker = Tracker(**tracking) if tracking else None
    if tracker is None:
        fn(*args)
        return
    tracker.start(name, group, tags, config)
    code = 1
    try:
        fn(*args, tracker)
        code = 0
    finally:
        tracker.finish(code)
