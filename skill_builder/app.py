"""The Hydra entry point: validate the config, then dispatch on the mode.

Everything below this module takes plain arguments; nothing depends on the working
directory (every path comes from the config).
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path
from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from .config import PROJECT_ROOT, register, to_container
from .errors import UserError
from .io import check_writable
from .tasks import SCRATCH
from .tracking import Tracker
from .validate import validate

log = logging.getLogger("skill_builder")
register()


def output_dir() -> Path:
    """This job's Hydra output folder."""
    return Path(HydraConfig.get().runtime.output_dir)


def sweep_group() -> str | None:
    """A name shared by every job of one multirun (its sweep folder), else None."""
    try:
        hc = HydraConfig.get()
    except ValueError:
        return None
    if hc.mode.name == "MULTIRUN":
        return Path(hc.sweep.dir).name
    return None


def make_tracker(cfg: DictConfig) -> Tracker:
    """A tracker from the logger group; wandb files go under the outputs folder."""
    return Tracker(
        cfg.logger.backend,
        cfg.logger.mode,
        cfg.logger.project,
        cfg.logger.entity,
        Path(cfg.outputs),
    )


def _tracked(cfg: DictConfig, name: str, tags: list[str], fn: Any) -> Any:
    tracker = make_tracker(cfg)
    tracker.start(name, cfg.logger.group or sweep_group(), tags, to_container(cfg))
    code = 1
    try:
        result = fn(tracker)
        code = 0
        return result
    finally:
        tracker.finish(code)


def _summarise(tracker: Tracker, record: Any, scratch_cost: float | None = None) -> None:
    values = {"outcome": record.outcome, "env_steps": record.env_steps, "C": record.cost}
    if scratch_cost and record.cost is not None:
        values["A"] = record.cost / scratch_cost
    tracker.summary(values)


def mode_train(cfg: DictConfig) -> None:
    """Train `task` (or every task of the task set) from scratch."""
    from .runs import Settings, run_scratch

    settings = Settings.from_cfg(cfg)
    tasks = [cfg.task] if cfg.task else settings.tasks
    for task in tasks:

        def job(tracker: Tracker, task: str = task) -> Any:
            record = run_scratch(settings, task, cfg.seed, tracker)
            _summarise(tracker, record)
            return record

        record = _tracked(cfg, f"train:{task}:s{cfg.seed}", ["train", "scratch"], job)
        print(
            f"{task}: {record.outcome}; steps to {record.threshold:g} success: {record.cost}; "
            f"env steps {record.env_steps:,}; skill {record.skill} in {settings.library.root}"
        )


def mode_transfer(cfg: DictConfig) -> None:
    """Fine-tune a clone of `base`'s skill on `target`."""
    from .runs import Settings, run_transfer, scratch_curve

    if cfg.target is None:
        raise UserError("mode=transfer needs target=TASK (and base=TASK)")
    if cfg.base == SCRATCH:
        raise UserError("mode=transfer needs base=TASK; for base=scratch use mode=train task=TARGET")
    settings = Settings.from_cfg(cfg)

    def job(tracker: Tracker) -> Any:
        record = run_transfer(settings, cfg.base, cfg.target, cfg.seed, tracker)
        reference = scratch_curve(settings, cfg.target)
        del reference
        _summarise(tracker, record)
        return record

    record = _tracked(cfg, f"transfer:{cfg.base}->{cfg.target}:s{cfg.seed}", ["transfer"], job)
    print(
        f"{cfg.base}->{cfg.target}: {record.outcome}; C = {record.cost}; env steps {record.env_steps:,}"
        + (f"; rejected at {record.rejected_at:,}" if record.rejected_at else "")
    )


def mode_matrix(cfg: DictConfig) -> None:
    """Aggregate every record of the store into the C and A matrices."""
    from .costs import cost_matrix, load_records, ratio_matrix, write_matrix

    store = Path(cfg.store)
    records, problems = load_records(store)
    if not records:
        raise UserError(f"no run records in {store}/runs; run mode=train and mode=transfer first")
    tasks = list(cfg.task_set.tasks)
    costs, counts = cost_matrix(records, tasks)
    ratios = ratio_matrix(costs)
    out = store / "matrix"
    for name, frame in (("costs", costs), ("ratios", ratios), ("counts", counts)):
        write_matrix(frame, out / f"{name}.csv")
        write_matrix(frame, output_dir() / f"{name}.csv")
    print(f"C[base -> target] (env steps to {cfg.budget.threshold:g} success; empty = failed):")
    print(costs.to_string(float_format=lambda v: f"{v:,.0f}", na_rep="-"))
    print("\nA = C / C[scratch -> target]:")
    print(ratios.to_string(float_format=lambda v: f"{v:.2f}", na_rep="-"))
    if problems:
        print(f"\nskipped {len(problems)} unreadable record(s): " + "; ".join(str(p) for p, _ in problems))
    print(f"\nwrote {out}/costs.csv, ratios.csv, counts.csv ({len(records)} records)")


MODES = {"train": mode_train, "transfer": mode_transfer, "matrix": mode_matrix}


@hydra.main(version_base="1.3", config_path=str(PROJECT_ROOT / "conf"), config_name="config")
def main(cfg: DictConfig) -> None:
    """python -m skill_builder [mode=...] [group=option ...] [key=value ...]"""
    try:
        validate(cfg)
        check_writable(Path(cfg.store))
        MODES[cfg.mode.name](cfg)
    except UserError as ex:
        if sweep_group() is not None:
            raise  # in a multirun, Hydra reports the failed job and runs the others
        sys.stderr.write(f"error: {ex}\n")
        sys.exit(2)
