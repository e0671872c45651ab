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

from skill_builder.config import CONF_DIR, register, to_container
from skill_builder.env.tasks import SCRATCH
from skill_builder.errors import UserError
from skill_builder.store.files import check_writable
from skill_builder.tracking import Tracker
from skill_builder.validate import validate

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
        cfg.logger.init_timeout,
    )


def _tracked(cfg: DictConfig, name: str, tags: list[str], fn: Any, group: str | None = None) -> Any:
    """Run `fn(tracker)` inside one tracker run, finished with the exit status whatever happens."""
    tracker = make_tracker(cfg)
    tracker.start(name, group or cfg.logger.group or sweep_group(), tags, to_container(cfg))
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
    from skill_builder.learn.jobs import Settings, run_scratch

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
    from skill_builder.learn.jobs import Settings, run_transfer, scratch_cost

    if cfg.target is None:
        raise UserError("mode=transfer needs target=TASK (and base=TASK)")
    if cfg.base == SCRATCH:
        raise UserError("mode=transfer needs base=TASK; for base=scratch use mode=train task=TARGET")
    settings = Settings.from_cfg(cfg)

    def job(tracker: Tracker) -> Any:
        record = run_transfer(settings, cfg.base, cfg.target, cfg.seed, tracker)
        _summarise(tracker, record, scratch_cost(settings, cfg.target))
        return record

    record = _tracked(cfg, f"transfer:{cfg.base}->{cfg.target}:s{cfg.seed}", ["transfer"], job)
    print(
        f"{cfg.base}->{cfg.target}: {record.outcome}; C = {record.cost}; env steps {record.env_steps:,}"
        + (f"; rejected at {record.rejected_at:,}" if record.rejected_at else "")
    )


def mode_matrix(cfg: DictConfig) -> None:
    """Aggregate every record of the store into the per-pair table and the C, A and expected-cost matrices."""
    from omegaconf import OmegaConf

    from skill_builder.plan.costs import (
        cap_savings,
        cost_matrix,
        edge_costs,
        pair_table,
        probability_matrix,
        ratio_matrix,
        write_matrix,
        write_pairs,
    )
    from skill_builder.store.records import load_records

    store = Path(cfg.store)
    records, problems = load_records(store)
    if not records:
        raise UserError(f"no run records in {store}/runs; run mode=train and mode=transfer first")
    tasks = list(cfg.task_set.tasks)
    threshold = float(cfg.budget.threshold)
    costs, counts = cost_matrix(records, tasks, threshold)
    ratios = ratio_matrix(costs)
    pairs = pair_table(records, tasks, threshold)
    expected = edge_costs(records, tasks, "expected", threshold)
    out = store / "matrix"
    frames = (("costs", costs), ("ratios", ratios), ("counts", counts), ("expected", expected))
    for name, frame in frames:
        write_matrix(frame, out / f"{name}.csv")
        write_matrix(frame, output_dir() / f"{name}.csv")
    write_pairs(pairs, out / "pairs.csv")
    write_pairs(pairs, output_dir() / "pairs.csv")
    print(f"C[base -> target] (mean env steps to {threshold:g} success over the successes; empty = never reached):")
    print(costs.to_string(float_format=lambda v: f"{v:,.0f}", na_rep="-"))
    print("\nA = C / C[scratch -> target]:")
    print(ratios.to_string(float_format=lambda v: f"{v:.2f}", na_rep="-"))
    print("\nsuccess probability p (attempts that reached the threshold; counts.csv: reached/ran):")
    print(probability_matrix(pairs, tasks).to_string(float_format=lambda v: f"{v:.2f}", na_rep="-"))
    print(
        "\nexpected cost p*C_success + (1-p)*(C_failure + C_scratch) (scratch: censored mean; "
        "the planner's weights with curriculum.cost_model=expected; empty = never run):"
    )
    print(expected.to_string(float_format=lambda v: f"{v:,.0f}", na_rep="-"))
    factor = OmegaConf.select(cfg, "transfer.cap_factor", default=None)
    if factor is not None and any(r.base != SCRATCH for r in records):
        c = cap_savings(records, float(factor), threshold)
        print(
            f"\ncap at transfer.cap_factor={c['factor']:g} x the scratch cost: {c['over_cap']} of "
            f"{c['transfers']} transfers ran past it (it saves or would save {c['saved']:,.0f} of "
            f"{c['env_steps']:,.0f} transfer env steps); {c['already_capped']} were capped when run"
        )
    if problems:
        print(f"\nskipped {len(problems)} unreadable record(s): " + "; ".join(str(p) for p, _ in problems))
    print(f"\nwrote {out}/costs.csv, ratios.csv, counts.csv, expected.csv, pairs.csv ({len(records)} records)")


def planning_weights(cfg: DictConfig, records: list[Any], tasks: list[str]) -> Any:
    """The planner's weight matrix from run records under `curriculum.cost_model` (with a warning
    when the records come from more than one kind of CPU: they are samples, not replays)."""
    from skill_builder.plan.costs import edge_costs
    from skill_builder.store.machine import machine_types

    if len(kinds := machine_types(records)) > 1:
        log.warning(
            "the plan's records were made on %d CPU types (%s): runs replay bit for bit only on their own "
            "(docs/operations.md, Determinism)",
            len(kinds),
            "; ".join(kinds),
        )
    return edge_costs(
        records, tasks, cfg.curriculum.cost_model, float(cfg.budget.threshold), float(cfg.budget.max_steps)
    )


def _costs_for(cfg: DictConfig, settings: Any, needs_transfers: bool) -> Any:
    """The weight matrix from matrix=PATH (used as it is), else from the store's records under
    `curriculum.cost_model` (running what is missing first: the full matrix, or with
    `matrix_schedule=race` only what the optimal curriculum needs)."""
    from skill_builder.learn.jobs import ensure_matrix
    from skill_builder.plan.costs import fill_scratch, read_matrix
    from skill_builder.store.records import planning_records

    if cfg.matrix:
        return fill_scratch(read_matrix(Path(cfg.matrix), settings.tasks), settings.budget.max_steps)

    tracking = {
        "backend": cfg.logger.backend,
        "mode": cfg.logger.mode,
        "project": cfg.logger.project,
        "entity": cfg.logger.entity,
        "directory": Path(cfg.outputs),
        "group": cfg.logger.group or sweep_group(),
        "config": to_container(cfg),
    }
    seeds, jobs = list(cfg.matrix_seeds), int(cfg.jobs)
    if cfg.matrix_schedule == "race" and needs_transfers:
        from skill_builder.learn.race import ensure_race

        ensure_race(settings, seeds, cfg.race, cfg.curriculum.cost_model, tracking, jobs)
    else:
        ensure_matrix(settings, seeds, needs_transfers, tracking, jobs=jobs)
    records = planning_records(settings.store)
    return fill_scratch(planning_weights(cfg, records, list(settings.tasks)), settings.budget.max_steps)


def mode_plan(cfg: DictConfig) -> None:
    """Plan a curriculum from a matrix; write curriculum.json into the run folder."""
    from skill_builder.plan.costs import fill_scratch, read_matrix
    from skill_builder.plan.curriculum import plan
    from skill_builder.store.files import write_json
    from skill_builder.store.records import planning_records

    tasks = list(cfg.task_set.tasks)
    if cfg.matrix:
        costs = fill_scratch(read_matrix(Path(cfg.matrix), tasks), cfg.budget.max_steps)
        model = "matrix file"
    else:
        records = planning_records(Path(cfg.store))
        if not records:
            raise UserError(f"mode=plan needs matrix=PATH.csv or run records in {cfg.store}/runs")
        costs = fill_scratch(planning_weights(cfg, records, tasks), cfg.budget.max_steps)
        model = f"cost model {cfg.curriculum.cost_model}"
    seed = cfg.curriculum.seed if cfg.curriculum.seed is not None else cfg.seed
    curriculum = plan(costs, cfg.curriculum.rule, seed=seed, tasks=tasks)
    prediction = simulated = None
    if not cfg.matrix and cfg.curriculum.draws > 0:
        from skill_builder.plan.predict import Model

        learner = Model(records, tasks, cfg.curriculum.prior_strength, float(cfg.budget.threshold))
        prediction = learner.simulate(costs, cfg.curriculum.rule, cfg.curriculum.draws, seed=seed).to_dict()
        if cfg.curriculum.rule == "optimal":
            simulated = _cheapest_tree(learner, costs, curriculum, cfg.curriculum.draws, seed)
    path = output_dir() / "curriculum.json"
    write_json(
        path,
        {
            "kind": "curriculum",
            **curriculum.to_dict(),
            "matrix": cfg.matrix,
            "cost_model": None if cfg.matrix else cfg.curriculum.cost_model,
            "prediction": prediction,
            "simulated_cheapest": simulated,
        },
    )
    from skill_builder.analysis.figures import plot_trees

    picture = plot_trees({cfg.curriculum.rule: curriculum}, output_dir() / "curriculum.png")
    print(curriculum.render())
    unmeasured = (
        f" ({curriculum.unmeasured} unmeasured edge(s) counted at their scratch cost)" if curriculum.unmeasured else ""
    )
    print(
        f"\n{cfg.curriculum.rule} ({model}): predicted total {curriculum.predicted_cost:,.0f} env steps{unmeasured}; "
        f"wrote {path} and {picture}"
    )
    if prediction is not None:
        p, strength = prediction, cfg.curriculum.prior_strength
        print(f"predictive distribution ({p['draws']:.0f} simulated runs, prior strength {strength:g}): {_spread(p)}")
    if simulated is not None:
        print(simulated["line"])


def _spread(p: dict[str, Any]) -> str:
    """A predictive distribution as one phrase: its mean and its 50% and 90% intervals."""
    return f"mean {p['mean']:,.0f}, 50% [{p['lo50']:,.0f}, {p['hi50']:,.0f}], 90% [{p['lo90']:,.0f}, {p['hi90']:,.0f}]"


def _cheapest_tree(learner: Any, costs: Any, edmonds: Any, draws: int, seed: int) -> dict[str, Any]:
    """The candidate tree the learner would pay least on (plan.predict.Model.cheapest), and
    whether it is the one Edmonds picks on the point-estimate weights."""
    ranked = learner.cheapest(costs, draws, seed)
    best, best_pred = ranked[0]
    ours = next(pred for tree, pred in ranked if tree.parent == edmonds.parent)
    same = best.parent == edmonds.parent
    edges = ", ".join(f"{b} -> {t}" for t, b in sorted(best.parent.items()) if edmonds.parent[t] != b)
    line = f"simulated cheapest of {len(ranked)} candidate trees: " + (
        f"the Edmonds tree (mean {ours.mean:,.0f})"
        if same
        else f"differs from Edmonds in {edges}: mean {best_pred.mean:,.0f} against {ours.mean:,.0f}"
    )
    return {
        "candidates": len(ranked),
        "same_as_edmonds": same,
        "parent": best.parent,
        "mean": best_pred.mean,
        "edmonds_mean": ours.mean,
        "line": line,
    }


def mode_continual(cfg: DictConfig) -> None:
    """Learn every task of the task set along the chosen curriculum, re-planning on rejection;
    from an initial library (`library=PATH`), or continuing a finished run with more tasks.
    `force=true` starts this continual run afresh; the matrix runs it plans on are reused."""
    from dataclasses import replace

    from omegaconf import OmegaConf

    from skill_builder.learn.continual import resolve_start, run_continual
    from skill_builder.learn.jobs import Settings
    from skill_builder.store.layout import continual_dir

    settings = Settings.from_cfg(cfg)
    rule = cfg.curriculum.rule
    start = resolve_start(
        settings, rule, cfg.seed, cfg.library, bool(cfg.library_strict), cost_model=cfg.curriculum.cost_model
    )
    _print_start(settings, start)
    costs, costs_info = _continual_costs(cfg, replace(settings, force=False), start, rule)
    plan_seed = cfg.curriculum.seed if cfg.curriculum.seed is not None else cfg.seed
    evaluation = OmegaConf.to_object(cfg.evaluation)
    root = continual_dir(settings.store, rule, cfg.seed)
    first, prediction = _first_tree_and_prediction(cfg, settings, costs, start, plan_seed)

    def job(tracker: Tracker) -> Any:
        summary = run_continual(
            settings,
            costs,
            rule,
            cfg.seed,
            plan_seed,
            evaluation,
            tracker,
            cost_model=cfg.curriculum.cost_model,
            start=start,
            costs_info=costs_info,
            first=first,
            prediction=prediction,
        )
        tracker.summary({f"total/{k}": v for k, v in summary.totals.to_dict().items()})
        return summary, _continual_figures(summary, root, tracker)

    group = cfg.logger.group or sweep_group() or f"continual-{cfg.task_set.name}"
    summary, figs = _tracked(cfg, f"continual:{rule}:s{cfg.seed}", ["continual", rule], job, group)
    _print_continual(summary, rule, cfg.seed)
    print(f"summary: {root / 'summary.json'}")
    print(f"figures: {', '.join(str(p) for p in figs)}")
    if sweep_group() is not None:
        # the jobs of a multirun would rebuild (and race to write) the same report: once, after it
        print("report of the whole store: run `mode=report` with the same overrides once the sweep is done")
    elif cfg.report_after:
        _store_report(cfg, settings, summary)


def _first_tree_and_prediction(
    cfg: DictConfig, settings: Any, costs: Any, start: Any, seed: int
) -> tuple[Any, dict[str, Any] | None]:
    """The run's first tree (None: the rule's plan) and the predictive distribution of its total
    (plan.predict, `curriculum.draws` simulated runs on the store's records; None with draws=0, on
    matrix=PATH, or for a run that holds learned tasks: the simulation starts from an empty
    library). With `curriculum.planner=simulated` the first tree is the candidate the simulated
    learner pays least on (Model.cheapest), and its simulation is the prediction."""
    simulated = cfg.curriculum.planner == "simulated" and costs is not None
    if simulated and cfg.matrix:
        raise UserError("curriculum.planner=simulated plans on the store's records, not on matrix=PATH; drop one")
    if simulated and start.learned:
        log.info("planner=simulated: this run holds learned tasks, so Edmonds plans its first tree")
    if costs is None or cfg.matrix or start.learned or cfg.curriculum.draws <= 0:
        return None, None
    from skill_builder.plan.predict import Model
    from skill_builder.store.records import planning_records

    records, threshold = planning_records(settings.store), float(cfg.budget.threshold)
    model = Model(records, list(settings.tasks), cfg.curriculum.prior_strength, threshold)
    first, draws = None, cfg.curriculum.draws
    if simulated:
        (first, prediction), *_ = model.cheapest(costs, draws, seed)
        log.info("planner=simulated: first tree %s (simulated mean %s)", first.parent, f"{prediction.mean:,.0f}")
    else:
        prediction = model.simulate(costs, cfg.curriculum.rule, draws, seed=seed)
    return first, {**prediction.to_dict(), "prior_strength": cfg.curriculum.prior_strength}


def _print_start(settings: Any, start: Any) -> None:
    """Say what a continual run starts from: an extended run, or an initial library."""
    new = [t for t in settings.tasks if t not in start.learned]
    if start.previous is not None and not start.done:
        print(f"extending a finished run: {', '.join(start.held)} stay learned; new: {', '.join(new)}")
    elif start.library and not start.done:
        lib = start.library
        skipped = f"; skipped: {', '.join(s['id'] for s in lib['skipped'])}" if lib.get("skipped") else ""
        print(f"initial library {lib['source']}: {', '.join(lib['skills']) or 'no usable skill'}{skipped}")


def _continual_costs(cfg: DictConfig, settings: Any, start: Any, rule: str) -> tuple[Any, Any]:
    """The weights a continual run plans on (measuring what is missing), and what they cost."""
    if start.done:
        return None, None  # the finished run already covers the task set: nothing to measure
    if start.learned:
        return _held_costs(cfg, settings, start)
    return _costs_for(cfg, settings, needs_transfers=rule != "scratch"), None


def _print_continual(summary: Any, rule: str, seed: int) -> None:
    """The run's result: its order, each task's attempts, its phases and its totals."""
    t = summary.totals
    print(f"continual ({rule}, seed {seed}) learned {len(summary.order)} tasks: " + " -> ".join(summary.order))
    for task, info in summary.per_task.items():
        tries = ", ".join(f"{a.base}:{a.outcome}@{a.env_steps:,}" for a in info.attempts)
        if info.base == "library":
            tries = f"skill {info.skill} of {(info.source or {}).get('library', '?')}"
        print(f"  {task:<26} from {info.base:<26} {tries}")
    phases = summary.phases
    if len(phases) > 1 or t.library_tasks:
        for p in phases:
            held = f", {len(p.held)} held at the start" if p.held else ""
            print(
                f"  phase {p.phase}: {len(p.tasks)} new task(s) ({', '.join(p.tasks) or 'none'}){held}; "
                f"{p.env_steps:,} env steps (predicted {p.predicted:,.0f}), {p.attempts} attempt(s)"
            )
    print(
        f"total env steps {t.env_steps:,} (predicted {t.predicted:,.0f}, all from scratch "
        f"{t.scratch:,.0f}); rejections {t.rejections}"
    )
    p = summary.prediction
    if p:
        where = "inside" if p["lo90"] <= t.env_steps <= p["hi90"] else "outside"
        print(f"predictive distribution ({p['draws']:.0f} simulated runs): {_spread(p)}; the total is {where} the 90%")
    if summary.costs:
        print(_savings_line(summary.costs))


def _store_report(cfg: DictConfig, settings: Any, summary: Any) -> None:
    """Rebuild the store's report after a continual run (on the tasks it measured)."""
    from skill_builder.analysis.report import build_report
    from skill_builder.store.layout import scratch_dirs

    tasks = settings.tasks
    if summary.library:  # the store measures only the tasks learned here: report on those
        tasks = [t for t in tasks if scratch_dirs(settings.store, t)] or tasks
    report = build_report(
        settings.store,
        settings.store / "report",
        tasks,
        list(cfg.budget.frontier),
        cfg.budget.threshold,
        cfg.budget.max_steps,
        cost_model=cfg.curriculum.cost_model,
    )
    print(f"report of the whole store (matrix heatmap, trees, frontier, table): {report['summary']}")


def _held_costs(cfg: DictConfig, settings: Any, start: Any) -> tuple[Any, dict[str, Any]]:
    """The weights of a run that holds tasks at step 0 and what they cost to measure: from
    matrix=PATH as it is, else only the missing runs (held -> new, new -> new, scratch -> new;
    with `matrix_schedule=race`, only those the race asks for)."""
    from skill_builder.learn.library import ensure_missing_costs, planning_costs
    from skill_builder.plan.costs import fill_scratch, read_matrix

    new = [t for t in settings.tasks if t not in start.learned]
    if cfg.matrix:
        costs = read_matrix(Path(cfg.matrix), settings.tasks)
        return fill_scratch(costs, settings.budget.max_steps, new), {"matrix": str(cfg.matrix), "new_tasks": new}
    tracking = {
        "backend": cfg.logger.backend,
        "mode": cfg.logger.mode,
        "project": cfg.logger.project,
        "entity": cfg.logger.entity,
        "directory": Path(cfg.outputs),
        "group": cfg.logger.group or sweep_group(),
        "config": to_container(cfg),
    }
    seeds, jobs, transfers = list(cfg.matrix_seeds), int(cfg.jobs), cfg.curriculum.rule != "scratch"
    if cfg.matrix_schedule == "race" and transfers:
        from skill_builder.learn.library import race_missing_costs

        info = race_missing_costs(
            settings, start.bases, start.held, new, seeds, cfg.race, cfg.curriculum.cost_model, tracking, jobs
        )
    else:
        info = ensure_missing_costs(settings, start.bases, new, seeds, transfers, tracking, jobs)
    print(_savings_line(info))
    return planning_costs(settings, start.bases, start.held, cfg.curriculum.cost_model), info


def _savings_line(info: dict[str, Any]) -> str:
    if "transfer_runs" not in info:
        return f"costs from {info.get('matrix')}"
    head = "raced, only what the plan needs" if info.get("schedule") == "race" else "only the missing costs"
    return (
        f"{head}: {info['transfer_runs']} transfer runs ({info['library_transfer_runs']} from the "
        f"{len(info['library_bases'])} held skill(s), {info['new_transfer_runs']} among the new tasks) and "
        f"{info['scratch_runs']} scratch runs, against {info['transfer_runs_full']} and {info['scratch_runs_full']} "
        f"for the full matrix: {info['transfer_runs_saved']} transfer runs saved "
        f"({info['already_recorded']} of the needed ones were recorded already)"
    )


def _continual_figures(summary: Any, root: Path, tracker: Tracker) -> list[Path]:
    from skill_builder.analysis import figures
    from skill_builder.learn.continual import initial_curriculum

    curve, bounds = figures.continual_curve(summary, root)
    paths = [figures.plot_trees({summary.rule: initial_curriculum(summary)}, root / "curriculum.png")]
    if not curve.empty:
        paths.append(figures.plot_curves({summary.rule: curve}, root / "curves.png", bounds))
    for p in paths:
        tracker.image(f"figures/{Path(p).stem}", Path(p))
    return [Path(p) for p in paths]


def mode_report(cfg: DictConfig) -> None:
    """Every figure and the summary table of a store, from its records alone."""
    from skill_builder.analysis.report import build_report

    store = Path(cfg.store)
    out = Path(cfg.report_dir) if cfg.report_dir else store / "report"
    written = build_report(
        store,
        out,
        list(cfg.task_set.tasks),
        list(cfg.budget.frontier),
        cfg.budget.threshold,
        cfg.budget.max_steps,
        cost_model=cfg.curriculum.cost_model,
    )

    def job(tracker: Tracker) -> None:
        import pandas as pd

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
