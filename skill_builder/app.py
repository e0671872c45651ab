"""The Hydra entry point: compose, validate, dispatch on the mode, print.

Every mode's work is a library call that takes plain arguments (learn/ for what trains, plan/
and analysis/ for what reads records); nothing depends on the working directory.
"""

from __future__ import annotations

import dataclasses
import sys
from functools import partial
from pathlib import Path
from typing import Any

import hydra
import pandas as pd
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from skill_builder.analysis.console import continual_text, matrix_text, spread, versus_scratch_text
from skill_builder.analysis.figures import continual_figures, plot_trees
from skill_builder.analysis.report import build_report
from skill_builder.config import CONF_DIR, register, to_container
from skill_builder.env.tasks import SCRATCH
from skill_builder.errors import UserError
from skill_builder.plan.costs import cap_savings, matrices, write_matrices
from skill_builder.store.files import check_writable, write_json
from skill_builder.store.layout import continual_dir, scratch_dirs
from skill_builder.store.records import load_records
from skill_builder.tracking import Tracker
from skill_builder.validate import validate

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
    return Path(hc.sweep.dir).name if hc.mode.name == "MULTIRUN" else None


def tracking(cfg: DictConfig) -> dict[str, Any]:
    """The logger group as Tracker arguments plus the run group and the resolved config."""
    lg = cfg.logger
    args = {"backend": lg.backend, "mode": lg.mode, "project": lg.project, "entity": lg.entity}
    return {**args, "directory": Path(cfg.outputs), "init_timeout": lg.init_timeout, "group": lg.group or sweep_group()}


def _tracked(cfg: DictConfig, name: str, tags: list[str], fn: Any, group: str | None = None) -> Any:
    """Run `fn(tracker)` inside one tracker run, finished with the exit status whatever happens."""
    args = tracking(cfg)
    tracker = Tracker(**{k: v for k, v in args.items() if k != "group"})
    tracker.start(name, group or args["group"], tags, to_container(cfg))
    code = 1
    try:
        result = fn(tracker)
        code = 0
        return result
    finally:
        tracker.finish(code)


def _settings(cfg: DictConfig) -> Any:
    # the training side (torch, SB3, MuJoCo) loads only in the modes that need its settings:
    # report and matrix start in a second instead of four
    from skill_builder.learn.jobs import Settings

    return Settings.from_cfg(cfg)


def mode_train(cfg: DictConfig) -> None:
    """Train `task` (or every task of the task set) from scratch."""
    from skill_builder.learn.dispatch import RunKey
    from skill_builder.learn.jobs import run_scratch

    settings = _settings(cfg)
    for task in [cfg.task] if cfg.task else settings.tasks:
        key = RunKey(SCRATCH, task, cfg.seed)

        def job(tracker: Tracker, key: RunKey = key) -> Any:
            return _summarised(run_scratch(settings, key.target, key.seed, tracker), tracker)

        record = _tracked(cfg, key.name, key.tags, job)
        print(
            f"{task}: {record.outcome}; steps to {record.threshold:g} success: {record.cost}; "
            f"env steps {record.env_steps:,}; skill {record.skill} in {settings.library.root}"
        )


def mode_transfer(cfg: DictConfig) -> None:
    """Fine-tune a clone of `base`'s skill on `target`."""
    from skill_builder.learn.dispatch import RunKey
    from skill_builder.learn.jobs import run_transfer, scratch_cost

    if cfg.target is None:
        raise UserError("mode=transfer needs target=TASK (and base=TASK)")
    if cfg.base == SCRATCH:
        raise UserError("mode=transfer needs base=TASK; for base=scratch use mode=train task=TARGET")
    settings, key = _settings(cfg), RunKey(cfg.base, cfg.target, cfg.seed)

    def job(tracker: Tracker) -> Any:
        record = run_transfer(settings, key.base, key.target, key.seed, tracker)
        return _summarised(record, tracker, scratch_cost(settings, key.target))

    record = _tracked(cfg, key.name, key.tags, job)
    print(
        f"{key.base}->{key.target}: {record.outcome}; C = {record.cost}; env steps {record.env_steps:,}"
        + (f"; rejected at {record.rejected_at:,}" if record.rejected_at else "")
    )


def _summarised(record: Any, tracker: Tracker, scratch_cost: float | None = None) -> Any:
    values = {"outcome": record.outcome, "env_steps": record.env_steps, "C": record.cost}
    if scratch_cost and record.cost is not None:
        values["A"] = record.cost / scratch_cost
    tracker.summary(values)
    return record


def mode_matrix(cfg: DictConfig) -> None:
    """Aggregate every record of the store into the per-pair table and the C, A and expected-cost
    matrices; with `matrix_schedule=race`, race the matrix first (what the optimal tree needs)."""
    store, tasks, threshold = Path(cfg.store), list(cfg.task_set.tasks), float(cfg.budget.threshold)
    if cfg.matrix_schedule == "race":
        _race_matrix(cfg)
    records, problems = load_records(store)
    if not records:
        raise UserError(f"no run records in {store}/runs; run mode=train and mode=transfer first")
    frames = matrices(records, tasks, threshold)
    for folder in (store / "matrix", output_dir()):
        write_matrices(frames, folder)
    print(matrix_text(frames, threshold, _cap_savings(cfg, records)))
    if problems:
        print(f"\nskipped {len(problems)} unreadable record(s): " + "; ".join(str(p) for p, _ in problems))
    print(f"\nwrote {store}/matrix/costs.csv, ratios.csv, counts.csv, expected.csv, pairs.csv ({len(records)} records)")


def _race_matrix(cfg: DictConfig) -> None:
    """Measure the store's matrix by racing (learn/race.py), `jobs` runs at a time, resumable."""
    from skill_builder.learn.dispatch import Dispatcher
    from skill_builder.learn.race import ensure_race

    settings = dataclasses.replace(_settings(cfg), force=False)  # a matrix's runs are reused, never forced
    dispatcher = Dispatcher(settings, {**tracking(cfg), "config": to_container(cfg)}, int(cfg.jobs))
    race = OmegaConf.to_object(cfg.race)
    ensure_race(dispatcher, list(cfg.matrix_seeds), race, str(cfg.curriculum.cost_model))


def _cap_savings(cfg: DictConfig, records: list[Any]) -> dict[str, Any] | None:
    """What `transfer.cap_factor` saves on the store's transfers (None: no transfer, or no cap factor)."""
    factor = OmegaConf.select(cfg, "transfer.cap_factor", default=None)
    if factor is None or all(r.base == SCRATCH for r in records):
        return None
    return cap_savings(records, float(factor), float(cfg.budget.threshold))


def mode_plan(cfg: DictConfig) -> None:
    """Plan a curriculum from a matrix or the store's records; write curriculum.json into the run folder."""
    from skill_builder.learn.planning import ContinualPlan, PlanOptions

    options = PlanOptions.from_cfg(cfg)
    plan = ContinualPlan.from_store(_settings(cfg), options, cfg.seed)
    curriculum = plan.tree()
    simulated = plan.cheapest() if plan.prediction is not None and options.rule == "optimal" else None
    path = output_dir() / "curriculum.json"
    cost_model = None if options.matrix else options.cost_model
    extra = {"matrix": cfg.matrix, "cost_model": cost_model, "prediction": plan.prediction}
    write_json(path, {"kind": "curriculum", **curriculum.to_dict(), **extra, "simulated_cheapest": simulated})
    picture = plot_trees({options.rule: curriculum}, output_dir() / "curriculum.png")
    print(curriculum.render())
    n = curriculum.unmeasured
    unmeasured = f" ({n} unmeasured edge(s) counted at their scratch cost)" if n else ""
    model = "matrix file" if options.matrix else f"cost model {options.cost_model}"
    total = f"predicted total {curriculum.predicted_cost:,.0f} env steps{unmeasured}"
    print(f"\n{options.rule} ({model}): {total}; wrote {path} and {picture}")
    if (p := plan.prediction) is not None:
        strength = p["prior_strength"]
        print(f"predictive distribution ({p['draws']:.0f} simulated runs, prior strength {strength:g}): {spread(p)}")
    if simulated is not None:
        print(simulated["line"])


def mode_continual(cfg: DictConfig) -> None:
    """Learn every task of the task set along the chosen curriculum, re-planning on rejection;
    from an initial library (`library=PATH`), or continuing a finished run with more tasks.
    `force=true` starts this continual run afresh; the matrix runs it plans on are reused."""
    from skill_builder.learn.continual import run_continual
    from skill_builder.learn.planning import ContinualPlan, PlanOptions

    settings, options = _settings(cfg), PlanOptions.from_cfg(cfg)
    start = ContinualPlan.start_of(settings, options, cfg.seed)
    _print_start(start, settings.tasks)  # before measuring: what the run holds
    track = {**tracking(cfg), "config": to_container(cfg)}
    if options.rule == "online":
        learn = _online_job(cfg, settings, start, track)
    else:
        plan = ContinualPlan.build(settings, options, cfg.seed, track, int(cfg.jobs), start)
        learn = partial(run_continual, plan)
    root = continual_dir(settings.store, options.rule, cfg.seed)

    def job(tracker: Tracker) -> Any:
        summary = learn(tracker)
        tracker.summary({f"total/{k}": v for k, v in summary.totals.to_dict().items()})
        figures = continual_figures(summary, root)
        for p in figures:
            tracker.image(f"figures/{p.stem}", p)
        return summary, figures

    group = cfg.logger.group or sweep_group() or f"continual-{cfg.task_set.name}"
    summary, figures = _tracked(cfg, f"continual:{options.rule}:s{cfg.seed}", ["continual", options.rule], job, group)
    print(continual_text(summary))
    print(f"summary: {root / 'summary.json'}\nfigures: {', '.join(str(p) for p in figures)}")
    if sweep_group() is not None:
        # the jobs of a multirun would rebuild (and race to write) the same report: once, after it
        print("report of the whole store: run `mode=report` with the same overrides once the sweep is done")
    elif cfg.report_after:
        tasks = list(cfg.task_set.tasks)
        if summary.library:  # the store measures only the tasks learned here: report on those
            tasks = [t for t in tasks if scratch_dirs(Path(cfg.store), t)] or tasks
        report = _report(cfg, Path(cfg.store) / "report", tasks)
        print(f"report of the whole store (matrix heatmap, trees, frontier, table): {report['summary']}")
    if (lines := versus_scratch_text(summary, load_records(Path(cfg.store))[0])) is not None:
        print(lines)


def _online_job(cfg: DictConfig, settings: Any, start: Any, track: dict[str, Any]) -> Any:
    """The online learner of the config, as a function of the tracker."""
    from skill_builder.learn.online import run_online

    rule, evaluation = OmegaConf.to_object(cfg.curriculum.online), OmegaConf.to_object(cfg.evaluation)
    return lambda tracker: run_online(settings, rule, int(cfg.seed), start, evaluation, track, int(cfg.jobs))


def _print_start(start: Any, tasks: list[str]) -> None:
    """Say what a continual run starts from: an extended run, or an initial library."""
    new = start.todo(tasks)
    if start.previous is not None and not start.done:
        print(f"extending a finished run: {', '.join(start.held)} stay learned; new: {', '.join(new)}")
    elif start.library and not start.done:
        lib = start.library
        skipped = f"; skipped: {', '.join(s['id'] for s in lib['skipped'])}" if lib.get("skipped") else ""
        print(f"initial library {lib['source']}: {', '.join(lib['skills']) or 'no usable skill'}{skipped}")


def _report(cfg: DictConfig, out: Path, tasks: list[str]) -> dict[str, Path]:
    """The store's report on `tasks` into `out` (analysis/report.py)."""
    b = cfg.budget
    return build_report(
        Path(cfg.store), out, tasks, list(b.frontier), b.threshold, b.max_steps, cost_model=cfg.curriculum.cost_model
    )


def mode_report(cfg: DictConfig) -> None:
    """Every figure and the summary table of a store, from its records alone."""
    out = Path(cfg.report_dir) if cfg.report_dir else Path(cfg.store) / "report"
    written = _report(cfg, out, list(cfg.task_set.tasks))

    def job(tracker: Tracker) -> None:
        for key, path in written.items():
            if path.suffix == ".png":
                tracker.image(f"report/{key}", path)
        for name in ("ratios", "costs", "summary_table"):
            if (out / f"{name}.csv").exists():
                tracker.table(f"report/{name}", pd.read_csv(out / f"{name}.csv"))

    _tracked(cfg, f"report:{cfg.task_set.name}", ["report"], job)
    print((out / "summary.md").read_text())
    print("wrote " + ", ".join(str(p) for p in written.values()))


def _check_launcher(cfg: DictConfig) -> None:
    # loky (the joblib launcher's backend) has no forkserver/spawn context for SubprocVecEnv
    try:
        target = str(HydraConfig.get().launcher.get("_target_", ""))
    except ValueError:
        return
    if cfg.ppo.vec_env == "subproc" and "joblib" in target.lower():
        raise UserError(
            "ppo.vec_env=subproc does not work inside a joblib job; use ppo.vec_env=dummy or another launcher"
        )


MODES = {
    "train": mode_train,
    "transfer": mode_transfer,
    "matrix": mode_matrix,
    "plan": mode_plan,
    "continual": mode_continual,
    "report": mode_report,
}


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="config")
def main(cfg: DictConfig) -> None:
    """python -m skill_builder [mode=...] [group=option ...] [key=value ...]"""
    try:
        validate(cfg)
        _check_launcher(cfg)
        check_writable(Path(cfg.store))
        MODES[cfg.mode.name](cfg)
    except UserError as ex:
        if sweep_group() is not None:
            raise  # in a multirun, Hydra reports the failed job and runs the others
        sys.stderr.write(f"error: {ex}\n")
        sys.exit(2)
