"""The race, run for real: measure only what the optimal curriculum needs (`matrix_schedule=race`).

The same rules as the offline replay (plan/race.py), on runs that train: every scratch run of the
matrix seeds first (the costs, caps and references every plan needs); then, for each target and
each of the first `race.first_seeds` seeds, every candidate base's transfer advances in lockstep
from rung to rung (`race.first_rung`, then x `race.factor`; each rung a `pause_at`, so a run
stops there with its checkpoint and later goes on from it). At each rung:

- an arm that reached the threshold wins its race: the others still running go on to
  (1 + `race.margin`) x its steps (or stay at the rung, if they are already past that) and stop;
- otherwise the worse half of the arms still running (by success rate, then mean return) stops,
  and with `race.vs_scratch` so does every arm below the target's scratch curve at the rung.

A stopped run is `outrun` (censored, resumable; its record says why). Then the optimal tree is
planned on the records, and every edge of it with a censored run is run to its end, and the tree
planned again, until it stands on complete runs. The other seeds go where they can change the tree
(`race.extra_seeds=posterior`, `add_seeds`: plan/race.py's SeedRule), or with `tree` to every edge
the tree chooses, measured like the censored ones. The races' rungs for all
targets run together, `jobs` at a time. Every decision is a function of the records, so a killed
race resumes: the runs already at a rung are reused and the same decisions are taken again.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import pandas as pd

from skill_builder.config import RaceConfig
from skill_builder.env.tasks import SCRATCH
from skill_builder.learn.dispatch import Dispatcher, RunKey, Want, clonable
from skill_builder.learn.jobs import Settings, scratch_cost
from skill_builder.learn.matrix import ensure_scratch
from skill_builder.plan.costs import edge_costs, fill_scratch
from skill_builder.plan.curriculum import Curriculum, plan
from skill_builder.plan.race import SeedRule, Weights, curve_signal, decide_rung, mean_signal, next_measurements
from skill_builder.store.layout import has_record, run_dir, scratch_dirs
from skill_builder.store.records import (
    MISSING,
    OUTRUN,
    PAUSED,
    RunRecord,
    planning_records,
    read_curve,
    read_record,
    status,
    write_record,
)

log = logging.getLogger(__name__)


@dataclass
class Race:
    """One target's race on one seed: the bases still running."""

    target: str
    seed: int
    alive: list[str]
    stops: dict[str, tuple[int | None, str]] = field(default_factory=dict)  # base -> (steps or None: its end, why)
    at: float = 0.0  # its current rung (0: not started, the first is `first_rung`)


Key = Callable[[str, str, int], RunKey]  # (base as recorded, target, seed) -> the run that measures it
TreeRuns = Callable[[], list[tuple[str, str, int]]]


def ensure_race(dispatcher: Dispatcher, seeds: list[int], race: RaceConfig, cost_model: str = "expected") -> None:
    """Measure the store's matrix by racing (module docstring)."""
    ensure_scratch(dispatcher, dispatcher.settings.tasks, seeds)
    dispatcher = dispatcher.using(dispatcher.settings.to_threshold())
    settings = dispatcher.settings
    races = [
        Race(t, s, [b for b in settings.tasks if b != t and clonable(settings, b, s)])
        for s in seeds[: race.first_seeds]
        for t in settings.tasks
    ]
    run_races(dispatcher, races, race, RunKey)

    def weights_of(records: list[RunRecord]) -> pd.DataFrame:
        return fill_scratch(edge_costs(records, settings.tasks, cost_model), settings.budget.max_steps)

    def optimal_tree() -> Curriculum:
        return plan(weights_of(planning_records(settings.store)), "optimal", tasks=settings.tasks)

    def tree_runs() -> list[tuple[str, str, int]]:
        edges = [(b, t) for t, b in optimal_tree().parent.items() if b != SCRATCH]
        return standing(settings, [(b, t, s) for b, t in edges for s in seeds if clonable(settings, b, s)], race)

    verify(dispatcher, tree_runs, RunKey)
    if race.extra_seeds == "posterior":
        pairs = [(b, t) for t in settings.tasks for b in settings.tasks if b != t]
        extra = Extra(lambda: planning_records(settings.store), weights_of, lambda: open_runs(settings, pairs, seeds))
        add_seeds(dispatcher, seed_rule(race), extra, tree_runs)
    log_spent(settings, seeds, len(settings.tasks) * (len(settings.tasks) - 1))


def standing(settings: Settings, runs: list[tuple[str, str, int]], race: RaceConfig) -> list[tuple[str, str, int]]:
    """Of the (base as recorded, target, seed) runs of the tree's edges, those it must stand on
    complete: every one under the tree rule; under the posterior rule only those already run
    (the rule decides which new seeds are worth running)."""
    return [r for r in runs if has_record(run_dir(settings.store, *r))] if race.extra_seeds == "posterior" else runs


def seed_rule(race: RaceConfig) -> SeedRule:
    """The extra-seed rule of the race's settings."""
    return SeedRule(min_gain=race.min_gain, budget=race.extra_steps)


def open_runs(
    settings: Settings,
    pairs: list[tuple[str, str]],
    seeds: list[int],
    label: Callable[[str], str] = lambda base: base,
    can_clone: Callable[[str, int], bool] | None = None,
) -> dict[tuple[str, str], list[int]]:
    """Per edge measured to its end so far (none of its runs stopped by the race), the seeds not
    run yet, of a base skill the transfers may clone (`label`: the base's name in the runs)."""
    can_clone = can_clone or (lambda base, seed: clonable(settings, base, seed))
    out: dict[tuple[str, str], list[int]] = {}
    for base, target in pairs:
        ran = [s for s in seeds if has_record(run_dir(settings.store, label(base), target, s))]
        if ran and not any(_censored(settings, label(base), target, s) for s in ran):
            new = [s for s in seeds if s not in ran and can_clone(base, s)]
            if new:
                out[(base, target)] = new
    return out


@dataclass
class Extra:
    """What the seed rule needs of one race: the records and the weights it plans on (in task
    names), the runs it may still measure, how a pick becomes a run (`key`, with `label`: the
    base's name in the store's runs) and the tasks already held."""

    records: Callable[[], list[RunRecord]]
    weights: Weights
    open_runs: Callable[[], dict[tuple[str, str], list[int]]]
    key: Key = field(default=RunKey)
    label: Callable[[str], str] = field(default=lambda base: base)
    held: tuple[str, ...] = ()


def add_seeds(dispatcher: Dispatcher, rule: SeedRule, extra: Extra, tree_runs: TreeRuns) -> None:
    """Measure where a run can change the tree (plan/race.py SeedRule): the `jobs` most valuable
    edges at a time, each run to its end, its record saying why, until no run is worth it or the
    budget is spent; the tree's censored runs are carried on after each round."""
    settings = dispatcher.settings
    spent, n = 0, max(dispatcher.jobs, 1)
    while rule.budget is None or spent < rule.budget:
        picks = next_measurements(
            extra.records(), settings.tasks, extra.weights, rule, extra.open_runs(), n, extra.held
        )
        if not picks:
            log.info(
                "race: no further seed is expected to lower the plan's total by %.1f%% or more", 100 * rule.min_gain
            )
            return
        runs = [(extra.label(b), t, s, why) for b, t, s, why in picks]
        for base, target, seed, why in runs:
            log.info("race: %s->%s seed %d: %s", base, target, seed, why)
        _advance(dispatcher, [(b, t, s, None) for b, t, s, _ in runs], extra.key)
        for base, target, seed, why in runs:  # new seeds: open_runs offers no run already recorded
            folder = run_dir(settings.store, base, target, seed)
            record = read_record(folder)
            write_record(folder, replace(record, scheduled_by=why), read_curve(folder))
            spent += record.env_steps
        verify(dispatcher, tree_runs, extra.key)


def first_rung(settings: Settings, target: str, cfg: RaceConfig) -> float:
    """The first rung of `target`'s race: `race.first_rung`, or with `race.first_rung_share` that
    share of the target's scratch cost, rounded up to whole rollouts (`first_rung` without scratch runs)."""
    cost = scratch_cost(settings, target) if cfg.first_rung_share is not None else None
    if cost is None:
        return float(cfg.first_rung)
    rollout = settings.ppo.n_envs * settings.ppo.n_steps  # a run pauses at a rollout's end anyway
    return float(rollout * max(1, math.ceil(cfg.first_rung_share * cost / rollout)))


def run_races(dispatcher: Dispatcher, races: list[Race], cfg: RaceConfig, key: Key) -> None:
    """Run every race from rung to rung until none has an arm left (`key`: an arm's run); each
    race's rungs start at its own first rung (`first_rung`) and grow by `race.factor`."""
    settings = dispatcher.settings
    for r in races:
        r.at = r.at or first_rung(settings, r.target, cfg)
    while any(r.alive for r in races):
        _advance(dispatcher, [(b, r.target, r.seed, int(r.at)) for r in races for b in r.alive], key)
        for r in races:
            if r.alive:
                _decide(settings, r, int(r.at), cfg)
        stops = [(b, r.target, r.seed, steps) for r in races for b, (steps, _) in r.stops.items()]
        _advance(dispatcher, stops, key)
        for r in races:
            _mark_outrun(settings, r)
            r.at *= cfg.factor


def log_spent(settings: Settings, seeds: list[int], pairs: int) -> None:
    """One line: how many transfer runs the race measured, of how many, and their env steps."""
    transfers = [r for r in planning_records(settings.store) if r.base not in (SCRATCH, r.task)]
    stopped = sum(r.outcome == OUTRUN for r in transfers)
    steps = f"{sum(r.env_steps for r in transfers):,}"
    possible = len(seeds) * pairs
    log.info(
        "race: %d of %d possible transfer runs measured (%d stopped), %s env steps",
        len(transfers),
        possible,
        stopped,
        steps,
    )


def _advance(dispatcher: Dispatcher, arms: list[tuple[str, str, int, int | None]], key: Key) -> None:
    """Run every (base, target, seed) to its `pause_at` (None: to its end)."""
    dispatcher.run(Want(key(b, t, s), p) for b, t, s, p in arms)


def _decide(settings: Settings, race: Race, at: int, cfg: RaceConfig) -> None:
    """The race's decision at rung `at` (plan/race.py's `decide_rung`, on the records)."""
    records = {b: read_record(run_dir(settings.store, b, race.target, race.seed)) for b in race.alive}
    hits = {b: r.cost for b, r in records.items() if r.cost is not None and r.cost <= at}
    # still running at this rung: paused there, or stopped by the scheduler (a race resumed from
    # its records meets the arms it stopped at this rung as outrun), or ended later (a race run
    # again meets its winner and the runs carried to their end): the same decision every time
    running = [b for b, r in records.items() if r.outcome in ("paused", OUTRUN) or r.env_steps > at]

    def signal(base: str) -> tuple[float, ...]:
        return curve_signal(read_curve(run_dir(settings.store, base, race.target, race.seed)), at)

    def scratch() -> tuple[float, ...]:
        return mean_signal([read_curve(d) for d in scratch_dirs(settings.store, race.target)], at)

    race.alive, stops = decide_rung(at, hits, running, signal, cfg.margin, scratch if cfg.vs_scratch else None)
    race.stops.update(stops)


def _mark_outrun(settings: Settings, race: Race) -> None:
    """Every run the race stopped, still paused: outcome outrun, with why."""
    for base, (_, why) in race.stops.items():
        folder = run_dir(settings.store, base, race.target, race.seed)
        record = read_record(folder)
        if why and record.outcome == "paused":
            write_record(folder, replace(record, outcome=OUTRUN, stopped_by=why), read_curve(folder))
            log.info(
                "race %s seed %d: %s->%s stopped at %s env steps: %s",
                race.target,
                race.seed,
                base,
                race.target,
                f"{record.env_steps:,}",
                why,
            )
    race.stops.clear()


def verify(dispatcher: Dispatcher, tree_runs: TreeRuns, key: Key) -> None:
    """Carry on the runs the tree stands on (`tree_runs`: (base as recorded, target, seed) of its
    edges) that are censored or missing, planning again after each round, until none is."""
    while True:
        todo = [(b, t, s, None) for b, t, s in tree_runs() if _censored(dispatcher.settings, b, t, s)]
        if not todo:
            return
        log.info("the race's tree needs %d more run(s) measured to their end: %s", len(todo), todo)
        _advance(dispatcher, todo, key)


def _censored(settings: Settings, base: str, target: str, seed: int) -> bool:
    """No record, or one the race stopped before the threshold."""
    folder = run_dir(settings.store, base, target, seed)
    state = status(folder)
    return state == MISSING or (state in (PAUSED, OUTRUN) and read_record(folder).cost is None)
