"""One plan of a continual run: what it measures, the weights it plans on, its first tree and
the prediction of its total, built from the settings and the store.

`ContinualPlan.build` is the whole path from a config to what `run_continual` needs: where the
run starts (an empty library, an initial library, or a finished run to extend), the runs its
weights need (the full matrix, the race, or an initial library's missing costs; none with
`matrix=PATH`), the planning weights under `curriculum.cost_model`, and, before any task is
learned, the first tree and the predictive distribution of the total (plan/predict.py).
`mode=plan` uses the same weights and prediction without measuring anything.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import pandas as pd
from omegaconf import OmegaConf

from skill_builder.config import EvalConfig, MatrixSchedule, RaceConfig
from skill_builder.errors import UserError
from skill_builder.learn.dispatch import Dispatcher, Tracking
from skill_builder.learn.jobs import Settings
from skill_builder.learn.library import ensure_missing_costs, planning_costs, race_missing_costs
from skill_builder.learn.matrix import ensure_matrix
from skill_builder.learn.race import ensure_race
from skill_builder.learn.start import Start, resolve_start
from skill_builder.plan.costs import edge_costs, fill_scratch, read_matrix
from skill_builder.plan.curriculum import Curriculum, plan
from skill_builder.plan.predict import Model
from skill_builder.store.accounting import plan_basis
from skill_builder.store.layout import continual_dir
from skill_builder.store.machine import machine_types
from skill_builder.store.records import RunRecord, planning_records

log = logging.getLogger(__name__)

EVALUATION_OFFSET = 10_000  # a skill's re-evaluation draws from seed + this: episodes no run trained on


def evaluation_seed(seed: int) -> int:
    """The seed a continual run of seed `seed` re-evaluates its skills with (no run trains on it)."""
    return seed + EVALUATION_OFFSET


@dataclass(frozen=True)
class PlanOptions:
    """How a continual run plans: the curriculum group, the matrix file or schedule, the
    initial library and the re-evaluation of its skills."""

    rule: str = "optimal"
    cost_model: str = "expected"
    planner: str = "edmonds"
    draws: int = 1000
    prior_strength: float = 2.0
    curriculum_seed: int | None = None
    matrix: Path | None = None  # a weight matrix to plan on as it is
    schedule: str = "race"  # how missing costs are measured: full | race (matrix_schedule, resolved)
    race: RaceConfig = field(default_factory=RaceConfig)
    matrix_seeds: tuple[int, ...] = (0, 1)
    library: str | None = None
    library_strict: bool = True
    evaluation: EvalConfig = field(default_factory=EvalConfig)

    @classmethod
    def from_cfg(cls, cfg: Any) -> PlanOptions:
        c = cfg.curriculum
        return cls(
            rule=str(c.rule),
            cost_model=str(c.cost_model),
            planner=str(c.planner),
            draws=int(c.draws),
            prior_strength=float(c.prior_strength),
            curriculum_seed=c.seed,
            matrix=Path(cfg.matrix) if cfg.matrix else None,
            schedule=str(MatrixSchedule(cfg.matrix_schedule).for_rule(c.rule)),
            race=OmegaConf.to_object(cfg.race),
            matrix_seeds=tuple(cfg.matrix_seeds),
            library=cfg.library,
            library_strict=bool(cfg.library_strict),
            evaluation=OmegaConf.to_object(cfg.evaluation),
        )

    def plan_seed(self, seed: int) -> int:
        """The seed of the random rules' draws and of the prediction: `curriculum.seed`, else the run's."""
        return self.curriculum_seed if self.curriculum_seed is not None else seed


def record_weights(records: list[RunRecord], tasks: list[str], cost_model: str, settings: Settings) -> pd.DataFrame:
    """The planner's weights from run records under `cost_model`, every task with a scratch
    cost (a warning when the records come from more than one kind of CPU: they are samples,
    not replays)."""
    if len(kinds := machine_types(records)) > 1:
        log.warning(
            "the plan's records were made on %d CPU types (%s): runs replay bit for bit only on their own "
            "(docs/operations.md, Determinism)",
            len(kinds),
            "; ".join(kinds),
        )
    budget = settings.budget
    weights = edge_costs(records, tasks, cost_model, float(budget.threshold), float(budget.max_steps))
    return fill_scratch(weights, budget.max_steps)


def file_weights(path: Path, settings: Settings, new: list[str] | None = None) -> pd.DataFrame:
    """The weights of a matrix file, as it is (the scratch row filled for `new`: default every task)."""
    return fill_scratch(read_matrix(path, settings.tasks), settings.budget.max_steps, new)


@dataclass
class ContinualPlan:
    """What a continual run of `options.rule` and `seed` plans on (module docstring)."""

    settings: Settings
    options: PlanOptions
    seed: int
    start: Start
    weights: pd.DataFrame | None  # None: the run is finished already
    measured: dict[str, Any] | None = None  # which runs the weights needed (summary.json "costs")
    first: Curriculum | None = None  # the first tree when the simulated planner chose it
    prediction: dict[str, Any] | None = None  # the predictive distribution of the total
    basis: list[dict[str, Any]] | None = None  # the store's runs the weights were built on (store/accounting.py)

    @staticmethod
    def start_of(settings: Settings, options: PlanOptions, seed: int) -> Start:
        """Where the run starts (learn/start.py; reads only)."""
        return resolve_start(settings, options.rule, seed, options.library, options.library_strict, options.cost_model)

    @classmethod
    def build(
        cls,
        settings: Settings,
        options: PlanOptions,
        seed: int,
        tracking: Tracking | None = None,
        jobs: int = 1,
        start: Start | None = None,
    ) -> ContinualPlan:
        """From the start (default: `start_of`), measure what the weights need (`jobs` runs at a
        time; the matrix's runs are reused, never forced), plan the first tree and predict its total."""
        start = cls.start_of(settings, options, seed) if start is None else start
        plan_ = cls(settings, options, seed, start, None)
        if start.done:  # the finished run already covers the task set: nothing to measure
            return plan_
        dispatcher = Dispatcher(replace(settings, force=False), tracking, jobs)
        plan_.weights, plan_.measured = _measure(dispatcher, options, start)
        plan_.basis = _basis(settings, options, [b.label for b in start.bases.values()])
        plan_.first, plan_.prediction = plan_.forecast()
        return plan_

    @property
    def rule(self) -> str:
        return self.options.rule

    @property
    def plan_seed(self) -> int:
        return self.options.plan_seed(self.seed)

    @property
    def root(self) -> Path:
        """The run's folder."""
        return continual_dir(self.settings.store, self.rule, self.seed)

    def tree(self) -> Curriculum:
        """The first tree: the simulated planner's, else the rule's plan on the weights."""
        return self.first or plan(self.weights, self.rule, seed=self.plan_seed, tasks=self.settings.tasks)

    def forecast(self) -> tuple[Curriculum | None, dict[str, Any] | None]:
        """The first tree the simulated planner chooses (None: the rule's plan) and the predictive
        distribution of the run's total: `draws` simulated runs on the store's records (none with
        draws=0, on matrix=PATH, or for a run that holds learned tasks: the simulation starts from
        an empty library)."""
        o = self.options
        if self.start.learned and o.planner == "simulated":
            log.info("planner=simulated: this run holds learned tasks, so Edmonds plans its first tree")
        if o.matrix is not None or o.draws <= 0 or self.start.learned:
            return None, None
        if o.planner != "simulated":
            return None, self.predict()
        (first, prediction), *_ = self.model().cheapest(self.weights, o.draws, self.plan_seed)
        log.info("planner=simulated: first tree %s (simulated mean %s)", first.parent, f"{prediction.mean:,.0f}")
        return first, {**prediction.to_dict(), "prior_strength": o.prior_strength}

    def predict(self) -> dict[str, Any]:
        """The predictive distribution of the total of the rule's plan on the weights."""
        o = self.options
        prediction = self.model().simulate(self.weights, o.rule, o.draws, seed=self.plan_seed)
        return {**prediction.to_dict(), "prior_strength": o.prior_strength}

    def model(self) -> Model:
        """The simulated learner on the store's records (plan/predict.py)."""
        records = planning_records(self.settings.store)
        return Model(records, self.settings.tasks, self.options.prior_strength, self.settings.budget.threshold)

    def cheapest(self) -> dict[str, Any]:
        """The candidate tree the simulated learner would pay least on (Model.cheapest), and
        whether it is the one Edmonds picks on the point-estimate weights."""
        edmonds = plan(self.weights, "optimal", seed=self.plan_seed, tasks=self.settings.tasks)
        ranked = self.model().cheapest(self.weights, self.options.draws, self.plan_seed)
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

    @classmethod
    def from_store(cls, settings: Settings, options: PlanOptions, seed: int) -> ContinualPlan:
        """The plan `mode=plan` shows: on matrix=PATH or on the store's records as they are,
        measuring nothing, from an empty library."""
        if options.matrix is not None:
            weights = file_weights(options.matrix, settings)
        else:
            records = planning_records(settings.store)
            if not records:
                raise UserError(f"mode=plan needs matrix=PATH.csv or run records in {settings.store}/runs")
            weights = record_weights(records, settings.tasks, options.cost_model, settings)
        plan_ = cls(settings, options, seed, Start(), weights)
        if options.matrix is None and options.draws > 0:
            plan_.prediction = plan_.predict()
        return plan_


def _basis(settings: Settings, options: PlanOptions, labels: list[str]) -> list[dict[str, Any]]:
    """The store runs the weights stand on (store/accounting.py): a matrix file of this store's
    (`<store>/matrix/...`, written by `mode=matrix`) stands on the store's runs of the matrix seeds;
    one from elsewhere on runs this store does not hold, so none are counted."""
    matrix = options.matrix
    if matrix is not None and not Path(matrix).resolve().is_relative_to(Path(settings.store).resolve()):
        return []
    return plan_basis(settings.store, options.rule, settings.tasks, options.matrix_seeds, labels)


def _measure(dispatcher: Dispatcher, options: PlanOptions, start: Start) -> tuple[pd.DataFrame, dict[str, Any] | None]:
    """The weights a run plans on, measuring what is missing first, and which runs they needed."""
    settings = dispatcher.settings
    seeds, transfers = list(options.matrix_seeds), options.rule != "scratch"
    if start.learned:
        return _held_weights(dispatcher, options, start)
    if options.matrix is not None:
        return file_weights(options.matrix, settings), None
    if options.schedule == "race" and transfers:
        ensure_race(dispatcher, seeds, options.race, options.cost_model)
    else:
        ensure_matrix(dispatcher, seeds, transfers)
    records = planning_records(settings.store)
    return record_weights(records, settings.tasks, options.cost_model, settings), None


def _held_weights(dispatcher: Dispatcher, options: PlanOptions, start: Start) -> tuple[pd.DataFrame, dict[str, Any]]:
    """The weights of a run that holds tasks at step 0 and what they cost to measure: from
    matrix=PATH as it is, else only the missing runs (held -> new, new -> new, scratch -> new;
    with `matrix_schedule=race`, only those the race asks for)."""
    settings = dispatcher.settings
    new = start.todo(settings.tasks)
    if options.matrix is not None:
        return file_weights(options.matrix, settings, new), {"matrix": str(options.matrix), "new_tasks": new}
    seeds, transfers = list(options.matrix_seeds), options.rule != "scratch"
    if options.schedule == "race" and transfers:
        info = race_missing_costs(dispatcher, start.bases, start.held, new, seeds, options.race, options.cost_model)
    else:
        info = ensure_missing_costs(dispatcher, start.bases, new, seeds, transfers)
    return planning_costs(settings, start.bases, start.held, options.cost_model), info
