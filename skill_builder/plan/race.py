"""Measure only what the plan needs: a race per target instead of the full matrix.

For one target and one transfer seed, every candidate base's transfer advances in lockstep (in
env steps). The first to reach the threshold is the cheapest edge of that seed by definition;
the others stop once it has, give or take a `margin` (they go on to (1 + margin) x its cost, so
the runner-ups are measured a little further). A stopped run is censored: it never reached the
threshold within the steps it was given, which the cost models read as a failure at those steps.
Then the plan is made on the raced records, and every edge of the chosen tree that holds a
censored run is measured to its end (its run carried on), and the plan made again, until the
tree stands on complete runs only (the second-cheapest edges are measured only where the tree
needs them, e.g. where the cheapest edges form a cycle).

With `Halving`, the race also stops the worse half of its arms at geometric rungs (successive
halving on a signal of their curves), so a race whose arms all fail, or one with a slow winner,
does not run every loser to its end.

Runs are deterministic, so a run stopped at k steps is the prefix of the same run carried on:
the race is replayed exactly on the recorded runs of a full matrix (`replay`). Plain data only.
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from skill_builder.env.tasks import SCRATCH
from skill_builder.plan.curriculum import Curriculum, plan_checked, validate_matrix
from skill_builder.plan.predict import Model
from skill_builder.store.layout import run_dir, scratch_dirs
from skill_builder.store.records import OUTRUN, RunRecord, read_curve


def spent_at(record: RunRecord) -> int:
    """The env steps a run needs for the plan at its threshold: to the threshold if it reached
    it (a run that went on past it, for the frontier, is cut there), else all it spent."""
    return int(record.cost) if record.cost is not None else int(record.env_steps)


Signal = Callable[[RunRecord, int], tuple[float, ...]]
NO_SIGNAL = (-math.inf, -math.inf)


def curve_signal(curve: pd.DataFrame, steps: int) -> tuple[float, float]:
    """The halving's signal of a learning curve at `steps`: (success rate, mean return) at its
    last point within them (NO_SIGNAL before its first point). Higher is better."""
    within = curve[curve["env_steps"] <= steps]
    if not len(within):
        return NO_SIGNAL
    return float(within["success_rate"].iloc[-1]), float(within["mean_return"].iloc[-1])


def mean_signal(curves: Sequence[pd.DataFrame], steps: int) -> tuple[float, float]:
    """The signal of learning from scratch at `steps`: the mean over the scratch seeds' curves."""
    points = [curve_signal(c, steps) for c in curves]
    if not points:
        return NO_SIGNAL
    return float(sum(p[0] for p in points) / len(points)), float(sum(p[1] for p in points) / len(points))


def recorded_signals(store: Path) -> tuple[Signal, Callable[[str, int], tuple[float, ...]]]:
    """The halving's signals from a store's recorded curves (`curve_signal`, `mean_signal`): an
    arm's at the given env steps, and learning the target from scratch (its scratch seeds)."""
    curves: dict[Path, pd.DataFrame] = {}

    def curve(folder: Path) -> pd.DataFrame:
        if folder not in curves:
            curves[folder] = read_curve(folder)
        return curves[folder]

    def signal(record: RunRecord, steps: int) -> tuple[float, ...]:
        return curve_signal(curve(run_dir(store, record.base, record.task, record.seed)), steps)

    def scratch(task: str, steps: int) -> tuple[float, ...]:
        return mean_signal([curve(d) for d in scratch_dirs(store, task)], steps)

    return signal, scratch


@dataclass(frozen=True)
class Halving:
    """Successive halving inside each race: at `first` env steps, and every `factor` times further
    on, the arms still running are ranked by `signal` (the arm's learning curve up to then, higher
    is better: e.g. its success rate, then its return) and only the better half goes on; the last
    arm left runs to its own end (unless it falls behind `scratch`). An arm that ends (rejected,
    capped) before a rung drops out. Once an arm reaches the threshold the race ends as without
    halving (the others stop at the margin), with no further rungs. Ties keep the arms' order."""

    signal: Signal
    first: int
    factor: float = 2.0
    # the signal learning from scratch gives at that many env steps on the arm's target: an arm
    # below it at a rung stops too (the scratch arm of the race, which the plan always has)
    scratch: Callable[[str, int], tuple[float, ...]] | None = None

    def __post_init__(self) -> None:
        if self.first <= 0 or self.factor <= 1:
            raise ValueError(f"halving needs first > 0 and factor > 1 (got first={self.first}, factor={self.factor})")


Stops = dict[Any, tuple[int | None, str]]  # arm -> (the steps it stops at, None: its own end; why)


def decide_rung(
    at: float,
    hits: dict[Any, int],
    running: Sequence[Any],
    signal: Callable[[Any], tuple[float, ...]],
    margin: float,
    scratch: Callable[[], tuple[float, ...]] | None = None,
) -> tuple[list[Any], Stops]:
    """One rung of a race, the replay's and the real race's: the arms that go on, and where the
    others stop. `hits`: the arms that reached the threshold by the rung, with their steps to it;
    `running`: the arms that had not ended by then; `signal`: an arm's curve at the rung;
    `scratch`: the target's scratch signal there (None: no scratch arm). A hit ends the race: the
    arms still running go on to (1 + margin) x the first's steps, at least to the rung (an infinite
    margin: to their own ends). Else the worse half stops (ties keep the arms' order), and every arm
    below the scratch curve; a lone arm runs to its own end unless the scratch arm can stop it."""
    if hits:
        winner = min(hits, key=lambda k: (hits[k], str(k)))
        stop = None if math.isinf(margin) else max(int(hits[winner] * (1 + margin)), int(at))
        why = f"outrun by {winner} (threshold at {hits[winner]:,} env steps, margin {margin:g})"
        return [], {k: (stop, why) for k in running}
    if not running or (len(running) == 1 and scratch is None):
        return [], {k: (None, "") for k in running}
    now = {k: signal(k) for k in running}
    ranked = sorted(running, key=lambda k: now[k], reverse=True)
    keep = ranked[: math.ceil(len(ranked) / 2)]
    rung, n = f"{int(at):,} env steps", len(ranked)
    dropped = [(i, k) for i, k in enumerate(ranked) if k not in keep]
    stops: Stops = {k: (int(at), f"halving at {rung}: ranked {i + 1} of {n}") for i, k in dropped}
    if scratch is not None:
        line = scratch()
        for k in [k for k in keep if not now[k] >= line]:  # a NaN signal counts as behind
            keep.remove(k)
            stops[k] = (int(at), f"behind the scratch curve at {rung}")
    return keep, stops


def race_steps(arms: Sequence[RunRecord], margin: float, halving: Halving | None = None) -> list[int]:
    """The env steps each arm of one race gets: all advance in lockstep, and the ones still
    running stop at (1 + margin) x the first arm's steps to the threshold (an infinite margin,
    or no arm reaching it, runs every arm to its own end); with `halving`, the worse half of the
    arms still running also stops at each of its rungs (`decide_rung`)."""
    if margin < 0:
        raise ValueError(f"margin={margin} must be at least 0 (the winner runs to its own cost)")
    ends = [spent_at(r) for r in arms]
    given = list(ends)
    if halving is None:  # one decision, once every arm has ended: the first to the threshold
        hits = {i: int(r.cost) for i, r in enumerate(arms) if r.cost is not None}
        if hits and not math.isinf(margin):
            stop = int(min(hits.values()) * (1 + margin))
            given = [min(g, stop) for g in given]
        return given
    alive, at = list(range(len(arms))), float(halving.first)
    scratch = halving.scratch
    while alive:
        hits = {i: int(arms[i].cost) for i in alive if arms[i].cost is not None and arms[i].cost <= at}
        line = None if scratch is None else (lambda at=at: scratch(arms[0].task, int(at)))
        alive, stops = decide_rung(
            at,
            hits,
            [i for i in alive if ends[i] > at],
            lambda i, at=at: halving.signal(arms[i], int(at)),
            margin,
            line,
        )
        for i, (steps, _) in stops.items():
            given[i] = given[i] if steps is None else min(given[i], steps)
        at *= halving.factor
    return given


def cut(record: RunRecord, steps: int) -> RunRecord:
    """The record as the race leaves it after `steps` env steps: unchanged when it reached the
    threshold or ended within them, else censored at `steps` (outcome `outrun`)."""
    if steps >= spent_at(record):
        return dataclasses.replace(record, env_steps=spent_at(record))
    return dataclasses.replace(record, outcome=OUTRUN, cost=None, env_steps=int(steps), threshold_steps={})


def races(records: Sequence[RunRecord], tasks: Sequence[str]) -> dict[tuple[str, int], list[RunRecord]]:
    """The transfer records of every race: by (target, transfer seed), the runs into the target
    from another task of `tasks` (scratch runs and a task into itself are no candidates)."""
    out: dict[tuple[str, int], list[RunRecord]] = {}
    for r in records:
        if r.base != SCRATCH and r.base != r.task and r.base in tasks and r.task in tasks:
            out.setdefault((r.task, r.seed), []).append(r)
    return out


@dataclass
class RaceResult:
    """The records a race leaves (scratch runs as they are), the env steps it spent, and how many
    edges the verification carried on to their end."""

    records: list[RunRecord]
    spent: int
    verified: int


def run_race(
    records: Sequence[RunRecord],
    tasks: Sequence[str],
    margin: float,
    tree_edges: Callable[[list[RunRecord]], list[tuple[str, str]]],
    first_seeds: int | None = None,
    halving: Halving | None = None,
    seeds: tuple[SeedRule, Weights] | None = None,
) -> RaceResult:
    """Race every target on the recorded runs, then carry on the censored runs of the chosen
    tree's edges (`tree_edges`: the plan's edges on some records) until it stands on complete runs.

    With `first_seeds`, only the races of the lowest `first_seeds` transfer seeds are run at first.
    The other seeds of an edge are measured (to their end) once the tree chooses that edge, or,
    with `seeds` (a SeedRule and the planner's weights on some records), one at a time where the
    rule values a new seed at its `min_gain` or more, until none is or its budget is spent."""
    kept = [r for r in records if r.base == SCRATCH or r.base == r.task or r.base not in tasks]
    seed_list = sorted({seed for _, seed in races(records, tasks)})
    opened = set(seed_list if first_seeds is None else seed_list[:first_seeds])
    given: dict[int, int] = {}
    by_id: dict[int, RunRecord] = {}
    for (_, seed), arms in races(records, tasks).items():
        for r, steps in zip(arms, race_steps(arms, margin, halving), strict=True):
            by_id[id(r)] = r
            given[id(r)] = steps if seed in opened else 0
    verified: set[tuple[str, str]] = set()
    extra = 0
    while True:
        raced = kept + [cut(by_id[i], s) for i, s in given.items() if s > 0]
        tree = set(tree_edges(raced))
        # with a seed rule, the tree stands on its measured runs; the rule adds seeds
        short = [i for i, s in given.items() if (by_id[i].base, by_id[i].task) in tree and s < spent_at(by_id[i])]
        short = [i for i in short if given[i] > 0] if seeds else short
        if not short and seeds and (seeds[0].budget is None or extra < seeds[0].budget):
            rule, weights_of = seeds
            pick = next_measurement(raced, tasks, weights_of, rule, _open(by_id, given))
            short = [i for i, r in by_id.items() if pick and (r.base, r.task, r.seed) == pick[:3]]
            extra += sum(spent_at(by_id[i]) - given[i] for i in short)
        if not short:
            return RaceResult(raced, sum(given.values()), len(verified))
        for i in short:
            given[i] = spent_at(by_id[i])
            verified.add((by_id[i].base, by_id[i].task))


def _open(by_id: dict[int, RunRecord], given: dict[int, int]) -> dict[tuple[str, str], list[int]]:
    """Per edge measured to its end so far, the seeds it has not run yet (an edge the race
    stopped is the race's decision, carried on only if the tree chooses it)."""
    seeds: dict[tuple[str, str], list[int]] = {}
    censored = set()
    for i, r in by_id.items():
        if given[i] == 0:
            seeds.setdefault((r.base, r.task), []).append(r.seed)
        elif given[i] < spent_at(r):
            censored.add((r.base, r.task))
    measured = {(r.base, r.task) for i, r in by_id.items() if given[i] > 0}
    return {e: sorted(v) for e, v in seeds.items() if e in measured and e not in censored}


def full_spent(records: Sequence[RunRecord], tasks: Sequence[str]) -> int:
    """The env steps the full matrix's transfers need for the plan at their threshold."""
    return sum(spent_at(r) for arms in races(records, tasks).values() for r in arms)


def rank_correlation(race: pd.DataFrame, full: pd.DataFrame) -> float:
    """The mean over targets of the Spearman correlation between the race's edge weights into the
    target and the full matrix's (bases with a weight in both; targets with fewer than 3 skipped)."""
    values = []
    for target in full.columns:
        both = pd.concat([race[target], full[target]], axis=1, keys=["race", "full"]).dropna()
        both = both.drop(index=[b for b in (SCRATCH, target) if b in both.index])
        if len(both) >= 3 and both["race"].nunique() > 1 and both["full"].nunique() > 1:
            values.append(both["race"].rank().corr(both["full"].rank()))
    return float(sum(values) / len(values)) if values else math.nan


# --------------------------------------------------------------------------- seeds where the decision needs them


@dataclass(frozen=True)
class SeedRule:
    """More seeds only where they can change the decision: the value of one more measurement of
    an edge (the knowledge gradient) is the expected drop of the plan's total when its outcome,
    drawn `samples` times from the edge's posterior (plan/predict.py's Model, the same one the
    predictions use), is added to the records and the tree planned again. The edges it is
    computed for are those that tell the chosen tree from the cheapest tree of some of `draws`
    matrices drawn from the posteriors. The edge of highest value is measured while that value
    is at least `min_gain` of the tree's total, until `budget` extra env steps are spent."""

    min_gain: float = 0.01
    samples: int = 16
    draws: int = 200
    prior_strength: float = 2.0
    seed: int = 0
    budget: int | None = None  # env steps the extra seeds may spend in all (None: no limit)

    def __post_init__(self) -> None:
        if self.min_gain < 0 or self.draws < 1 or self.samples < 1:
            raise ValueError(
                f"a seed rule needs min_gain >= 0, samples >= 1 and draws >= 1 "
                f"(got min_gain={self.min_gain}, samples={self.samples}, draws={self.draws})"
            )


@dataclass
class Confidence:
    """How sure the plan is of its tree, and which edges the doubt is about."""

    tree: Curriculum
    probability: float  # share of the drawn matrices on which the tree is the cheapest
    regret: float  # the tree's expected regret over the drawn cheapest (its expected opportunity loss)
    pivotal: dict[tuple[str, str], float]  # edge -> the expected regret of the draws where it tells the trees apart


def _total(parent: dict[str, str], weights: pd.DataFrame, held: Sequence[str] = ()) -> float:
    """A tree's total on `weights`: the weights of its edges into the tasks not `held`."""
    return float(sum(weights.at[base, target] for target, base in parent.items() if target not in held))


def _optimal(checked: pd.DataFrame, held: Sequence[str]) -> Curriculum:
    """The optimal tree on weights `validate_matrix` returned (or drawn from such); `held` tasks
    are learned already (a library's), fixed in the root."""
    return plan_checked(checked, "optimal", learned={h: SCRATCH for h in held})


def tree_confidence(
    records: Sequence[RunRecord],
    tasks: Sequence[str],
    weights: pd.DataFrame,
    rule: SeedRule,
    held: Sequence[str] = (),
) -> Confidence:
    """The optimal tree on `weights` and how often it stays cheapest on the posterior's draws
    (`held`: tasks learned already, whose skills are bases only)."""
    tasks = list(tasks)
    weights = validate_matrix(weights, tasks)
    tree = _optimal(weights, held)
    model = Model(records, tasks, rule.prior_strength)
    rng = np.random.default_rng(rule.seed)
    mine = {(b, t) for t, b in tree.parent.items() if b != SCRATCH}
    near, loss, apart = 0, 0.0, Counter[tuple[str, str]]()
    for _ in range(rule.draws):
        drawn = model.drawn_weights(weights, rng, cost_noise=True)
        best = _optimal(drawn, held)
        regret = _total(tree.parent, drawn, held) / _total(best.parent, drawn, held) - 1
        near += regret <= 1e-9
        loss += regret
        for edge in mine ^ {(b, t) for t, b in best.parent.items() if b != SCRATCH}:
            apart[edge] += regret
    return Confidence(tree, near / rule.draws, loss / rule.draws, {e: v / rule.draws for e, v in apart.items()})


Weights = Callable[[list[RunRecord]], pd.DataFrame]


def measurement_value(
    records: Sequence[RunRecord],
    tasks: Sequence[str],
    weights_of: Weights,
    edge: tuple[str, str],
    seed: int,
    rule: SeedRule,
    held: Sequence[str] = (),
) -> float:
    """The expected drop of the plan's total (a share of it) from measuring `edge` on a new
    `seed`: its run drawn from the posterior `rule.samples` times, the tree planned again on each,
    the old tree's total against the new one's."""
    tasks = list(tasks)
    base, target = edge
    current = validate_matrix(weights_of(list(records)), tasks)
    now = _optimal(current, held)
    model = Model(records, tasks, rule.prior_strength)
    scratch = float(current.at[SCRATCH, target])
    threshold = records[0].threshold if records else 0.9
    rng = np.random.default_rng([rule.seed, seed, *map(ord, base + target)])
    gain = 0.0
    for _ in range(rule.samples):
        success, steps = model.draw_attempt(base, target, scratch, rng)
        outcome = "success" if success else "capped"
        drawn = RunRecord(target, base, seed, outcome, int(steps) if success else None, int(steps), threshold)
        weights = validate_matrix(weights_of([*records, drawn]), tasks)
        after = _optimal(weights, held)
        gain += _total(now.parent, weights, held) / _total(after.parent, weights, held) - 1
    return gain / rule.samples


def next_measurements(
    records: Sequence[RunRecord],
    tasks: Sequence[str],
    weights_of: Weights,
    rule: SeedRule,
    open_runs: dict[tuple[str, str], list[int]],
    n: int = 1,
    held: Sequence[str] = (),
) -> list[tuple[str, str, int, str]]:
    """(base, target, seed, why) of the runs to measure next: the `n` most valuable edges in doubt
    (an edge in doubt tells the chosen tree from a drawn cheapest tree), each worth its `min_gain`
    and more than nothing; none when no edge with a run left to measure is. `open_runs`: per
    edge, the seeds it may still measure, the first one next."""
    confidence = tree_confidence(records, tasks, weights_of(list(records)), rule, held)
    doubt = [e for e in confidence.pivotal if open_runs.get(e)]
    values = {e: measurement_value(records, tasks, weights_of, e, open_runs[e][0], rule, held) for e in doubt}
    worth = sorted((e for e, v in values.items() if v > 0 and v >= rule.min_gain), key=lambda e: (-values[e], e))
    return [
        (
            base,
            target,
            open_runs[(base, target)][0],
            f"extra seed: measuring {base}->{target} again is expected to lower the plan's total by "
            f"{values[(base, target)]:.1%} (at least {rule.min_gain:.1%} asked); the tree is cheapest in "
            f"{confidence.probability:.0%} of {rule.draws} posterior draws",
        )
        for base, target in worth[:n]
    ]


def next_measurement(
    records: Sequence[RunRecord],
    tasks: Sequence[str],
    weights_of: Weights,
    rule: SeedRule,
    open_runs: dict[tuple[str, str], list[int]],
) -> tuple[str, str, int, str] | None:
    """The one run to measure next (`next_measurements` with n = 1), or None."""
    picks = next_measurements(records, tasks, weights_of, rule, open_runs)
    return picks[0] if picks else None
