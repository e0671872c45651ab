"""The cost of a plan as a distribution: simulate the continual learner over what it may meet.

The matrix is a sample: an edge whose three transfers all succeeded may still fail on a new seed.
Each draw of the simulation gives every edge a success probability from its posterior, and every
attempt a cost resampled from the records, then runs the learner as implemented (Algorithm 2):
the tasks in the tree's order, each attempt a success (it pays its steps to the threshold) or a
failure (it pays the steps a failed attempt spends, its edge is removed and the rest re-planned,
down to the scratch fallback). The totals of all draws are the predictive distribution.

`Model.cheapest` ranks candidate trees by what the learner would pay on them (Edmonds on the
point-estimate weights, its neighbours without one of its transfer edges, Edmonds on matrices
drawn from the posteriors), each simulated on the same edge outcomes: the tree Edmonds picks
on mean weights is not always the one with the least expected total once its edges may fail.

- Success probability of an edge: Beta(s m + k, s (1 - m) + n - k) for k successes in n attempts,
  with m the pooled success rate of every transfer in the records and s = `prior_strength`
  attempts: pooled because a new seed of an edge behaves like the store's transfers until the
  edge's own attempts say otherwise, and weak (the default weighs two attempts) so that 3 of 3
  reads as likely, not certain (posterior mean 0.8 at m = 0.5, s = 2).
- A success costs one of the edge's recorded successes (uniformly); an edge with none recorded
  borrows a success ratio (cost / the target's scratch cost) of the store's transfers.
- A failure spends one of the edge's recorded failures' steps; an edge with none borrows a
  failure's share of the target's scratch cost from the store's transfers.
- A scratch attempt costs one of the task's scratch seeds (censored: a seed that never reached
  the threshold counts the steps it spent, and keeps its skill, as the learner does).
- Every record is read at the plan's threshold. A run the race stopped (`outrun`) counts as a
  failure of its edge at the steps it spent, as in the planner's expected costs: the cautious
  reading of a run that lost its race (left out, the race's winners alone would set the pooled
  rate, and on a small store make every edge certain).

The learner plans on the point-estimate weights it is given, as the real one does; a random
rule draws a new curriculum seed per simulated run, so its prediction covers the rule, not one
of its trees, and an edge it picks that no record measured is attempted like any other, at the
pooled prior. Not modelled yet: a scratch seed that never reached the threshold also removes the
edges out of its task (the learner's default `transfer.allow_failed_base=false`). With every
edge certain (`prior_strength=0`, every attempt a success, one cost each) the simulation is the
deterministic prediction exactly. Plain data only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from skill_builder.env.tasks import SCRATCH
from skill_builder.plan.costs import sample
from skill_builder.plan.curriculum import Curriculum, plan_checked, repriced, validate_matrix
from skill_builder.store.records import RunRecord


@dataclass
class EdgeModel:
    """What the records say of one edge: successes, attempts, the success costs and failure steps."""

    k: int
    n: int
    costs: list[float]
    failures: list[float]


@dataclass
class Prediction:
    """The predictive distribution of a plan's total env steps."""

    totals: np.ndarray

    @property
    def mean(self) -> float:
        return float(self.totals.mean())

    def interval(self, level: float) -> tuple[float, float]:
        """The central predictive interval holding `level` of the draws."""
        lo, hi = np.quantile(self.totals, [(1 - level) / 2, (1 + level) / 2])
        return float(lo), float(hi)

    def to_dict(self) -> dict[str, float]:
        (lo50, hi50), (lo90, hi90) = self.interval(0.5), self.interval(0.9)
        return {"mean": self.mean, "lo50": lo50, "hi50": hi50, "lo90": lo90, "hi90": hi90, "draws": len(self.totals)}


class Model:
    """The edges' posteriors and cost samples of a store's records, and the learner's simulation."""

    def __init__(
        self,
        records: Sequence[RunRecord],
        tasks: Sequence[str],
        prior_strength: float = 2.0,
        threshold: float | None = None,
    ) -> None:
        """`threshold`: the success threshold the plan is for (None: each record's own)."""
        self.tasks = list(tasks)
        self.edges: dict[tuple[str, str], EdgeModel] = {}
        self.scratch: dict[str, list[float]] = {t: [] for t in tasks}
        for r in records:
            s = sample(r, threshold)
            if s is None or r.task not in self.scratch:
                continue
            if r.base == SCRATCH:
                self.scratch[r.task].append(s.steps)
            elif r.base in self.scratch and r.base != r.task:
                e = self.edges.setdefault((r.base, r.task), EdgeModel(0, 0, [], []))
                e.n, e.k = e.n + 1, e.k + int(s.reached)
                (e.costs if s.reached else e.failures).append(s.steps)
        attempts = sum(e.n for e in self.edges.values())
        self.pooled = sum(e.k for e in self.edges.values()) / attempts if attempts else 0.5
        self.prior_strength = float(prior_strength)
        scratch_mean = {t: float(np.mean(v)) if v else math.nan for t, v in self.scratch.items()}
        known = {edge: e for edge, e in self.edges.items() if not math.isnan(scratch_mean[edge[1]])}
        self.success_ratios = [c / scratch_mean[t] for (_, t), e in known.items() for c in e.costs]
        self.failure_ratios = [f / scratch_mean[t] for (_, t), e in known.items() for f in e.failures]
        # how far one seed's cost lies from its edge's mean (log ratio), pooled over the edges with
        # two successes or more: the spread of an edge's mean cost measured on few seeds
        self.cost_spread = [
            math.log(c / np.mean(e.costs)) for e in self.edges.values() if len(e.costs) >= 2 for c in e.costs
        ]

    def edge(self, base: str, target: str) -> EdgeModel:
        """What the records say of the edge (nothing, for an edge never run)."""
        return self.edges.get((base, target), EdgeModel(0, 0, [], []))

    def fitted_prior_strength(self, grid: Sequence[float] = tuple(np.geomspace(0.1, 1000, 81))) -> float:
        """The prior strength the records themselves favour: the maximum, on `grid`, of the
        beta-binomial marginal likelihood of every edge's k successes in n attempts around the
        pooled rate (large: the edges look alike; small: each edge is all or nothing)."""
        from scipy.special import betaln

        counts = [(e.k, e.n) for e in self.edges.values() if e.n]
        m = self.pooled
        if not counts or not 0 < m < 1:
            return math.inf  # every attempt alike: nothing tells the edges apart

        def loglik(s: float) -> float:
            a, b = s * m, s * (1 - m)
            return sum(betaln(a + k, b + n - k) - betaln(a, b) for k, n in counts)

        return float(max(grid, key=loglik))

    def posterior_mean(self, base: str, target: str) -> float:
        """The edge's posterior mean success probability (the pooled rate for an edge never run)."""
        e = self.edge(base, target)
        weight = self.prior_strength + e.n
        return (self.prior_strength * self.pooled + e.k) / weight if weight > 0 else self.pooled

    def _p(self, edge: EdgeModel, rng: np.random.Generator) -> float:
        if edge.n == 0 and self.prior_strength <= 0:
            return self.pooled  # no prior and no attempt: the store's rate, as posterior_mean says
        a = self.prior_strength * self.pooled + edge.k
        b = self.prior_strength * (1 - self.pooled) + edge.n - edge.k
        if a <= 0 or b <= 0:  # no prior and all attempts alike: the edge is certain
            return 1.0 if b <= 0 else 0.0
        return float(rng.beta(a, b))

    def draw_attempt(self, base: str, target: str, scratch: float, rng: np.random.Generator) -> tuple[bool, float]:
        """One more attempt of the edge, drawn from what the records say of it (an edge never run
        has the pooled prior): whether it succeeds, and the env steps it pays."""
        success = bool(rng.random() < self._p(self.edge(base, target), rng))
        return success, self._pay(base, target, success, float(rng.random()), scratch)

    def _pay(self, base: str, target: str, success: bool, pick: float, scratch: float) -> float:
        """The steps an attempt of the edge pays: one of its recorded successes (or failures),
        the one at `pick` in [0, 1); an edge with none borrows the store's ratios to scratch."""
        e = self.edge(base, target)
        own = e.costs if success else e.failures
        if own:
            return float(own[int(pick * len(own))])
        pooled = self.success_ratios if success else self.failure_ratios
        return float(pooled[int(pick * len(pooled))]) * scratch if pooled else scratch

    def simulate(
        self, weights: pd.DataFrame, rule: str, draws: int, seed: int = 0, first: Curriculum | None = None
    ) -> Prediction:
        """The totals of `draws` simulated continual runs planned with `rule` on `weights`; with
        `first`, each run follows that tree until its first failed attempt, then re-plans.

        Run k has a generator of its own (spawned from `seed`) and draws every edge's outcome
        (success probability, the uniform that decides it, which recorded cost it pays) up front,
        before it plans: an edge is attempted at most once per run, so runs of different trees with
        one seed meet the same outcomes, and their difference is the trees', not the draws'."""
        streams = np.random.SeedSequence(seed).spawn(draws)
        C, trees = validate_matrix(weights, self.tasks), {}
        totals = [self._one(C, rule, np.random.default_rng(s), seed, trees, first) for s in streams]
        return Prediction(np.array(totals, dtype=float))

    def simulate_mean(self, weights: pd.DataFrame, rule: str, runs: int, draws: int, seed: int = 0) -> Prediction:
        """The predictive distribution of the mean total of `runs` continual runs: each of `draws`
        groups draws the edges' success probabilities once (the runs of one study meet the same
        edges), then `runs` runs with outcomes, costs and scratch costs of their own."""
        means = []
        C, trees = validate_matrix(weights, self.tasks), {}
        for stream in np.random.SeedSequence([seed, runs]).spawn(draws):
            group, *singles = stream.spawn(runs + 1)
            p = self._draw_p(np.random.default_rng(group))
            totals = [self._one(C, rule, np.random.default_rng(s), seed, trees, p=p) for s in singles]
            means.append(float(np.mean(totals)))
        return Prediction(np.array(means))

    def _draw_p(self, rng: np.random.Generator) -> dict[tuple[str, str], float]:
        return {edge: self._p(e, rng) for edge, e in self.edges.items()}

    def candidates(self, weights: pd.DataFrame, draws: int, seed: int = 0) -> list[Curriculum]:
        """Trees worth simulating: Edmonds on `weights`, each of its neighbours without one of its
        transfer edges, and Edmonds on `draws` matrices drawn from the edges' posteriors (each
        edge's expected cost at a drawn success probability); every tree once."""
        C = validate_matrix(weights, self.tasks)
        best = plan_checked(C, "optimal")
        trees = [best] + [plan_checked(C, "optimal", removed=[(b, t)]) for t, b in best.parent.items() if b != SCRATCH]
        rng = np.random.default_rng(seed)
        # a tree planned on a drawn matrix is priced on the point-estimate weights, as the others
        trees += [repriced(plan_checked(self.drawn_weights(C, rng), "optimal"), C) for _ in range(draws)]
        unique: dict[tuple[tuple[str, str], ...], Curriculum] = {}
        for tree in trees:
            unique.setdefault(tuple(sorted(tree.parent.items())), tree)
        return list(unique.values())

    def drawn_weights(self, weights: pd.DataFrame, rng: np.random.Generator, cost_noise: bool = False) -> pd.DataFrame:
        """`weights` with every recorded edge's weight redrawn: p from its posterior, then
        p x (mean success cost) + (1 - p) x (mean failure steps + the target's scratch weight).
        With `cost_noise`, the mean success cost is drawn too: the recorded mean times the mean of
        as many pooled seed deviations (`cost_spread`) as the edge has successes, so an edge
        measured on one seed is less certain than one measured on three."""
        drawn = weights.copy()
        for (base, target), e in self.edges.items():
            scratch = float(weights.at[SCRATCH, target])
            cost = np.mean(e.costs) if e.costs else np.mean(self.success_ratios or [1.0]) * scratch
            if cost_noise and e.costs and self.cost_spread:
                cost *= math.exp(float(np.mean(rng.choice(self.cost_spread, size=len(e.costs)))))
            fail = np.mean(e.failures) if e.failures else np.mean(self.failure_ratios or [1.0]) * scratch
            p = self._p(e, rng)
            drawn.at[base, target] = p * cost + (1 - p) * (fail + scratch)
        return drawn

    def cheapest(
        self, weights: pd.DataFrame, draws: int, seed: int = 0, tree_draws: int = 20
    ) -> list[tuple[Curriculum, Prediction]]:
        """The candidate trees with their simulated totals (run k of every tree meets the same edge
        outcomes, so their differences are not seed noise), cheapest mean first."""
        trees = self.candidates(weights, tree_draws, seed)
        ranked = [(tree, self.simulate(weights, "optimal", draws, seed, first=tree)) for tree in trees]
        return sorted(ranked, key=lambda tp: tp[1].mean)

    def _one(
        self,
        C: pd.DataFrame,
        rule: str,
        rng: np.random.Generator,
        seed: int,
        trees: dict[tuple, Curriculum],
        first: Curriculum | None = None,
        p: dict[tuple[str, str], float] | None = None,
    ) -> float:
        """One simulated run's total on the checked weights `C`; `p`, the edges' success
        probabilities, is drawn from their posteriors when not given (then they are drawn, and
        discarded, all the same, so the run's other draws do not depend on it). `trees` keeps the
        plans of the states met so far, which the runs of one simulation share: a plan depends
        only on the seed, the tasks learned (from which bases) and the edges removed."""
        drawn = self._draw_p(rng)
        p = drawn if p is None else p
        luck = {edge: (rng.random(), rng.random()) for edge in self.edges}  # decides success, picks a cost
        scratch = {t: float(rng.choice(v)) if v else float(C.at[SCRATCH, t]) for t, v in self.scratch.items()}
        learned: dict[str, str] = {}
        removed: set[tuple[str, str]] = set()
        total = 0.0
        plan_seed = int(rng.integers(2**31)) if rule.startswith("random") else seed  # a random rule's tree varies
        while len(learned) < len(self.tasks):
            if first is not None and not removed:
                tree = first
            else:
                state = (plan_seed, tuple(learned.items()), frozenset(removed))
                if state not in trees:
                    trees[state] = plan_checked(C, rule, plan_seed, learned=learned, removed=removed)
                tree = trees[state]
            task = next(t for t in tree.order if t not in learned)
            base = tree.parent[task]
            if base == SCRATCH:
                total += scratch[task]
                learned[task] = SCRATCH
                continue
            if (base, task) in self.edges:
                chance, pick = luck[(base, task)]
                success = bool(chance < p[(base, task)])
                total += self._pay(base, task, success, pick, scratch[task])
            else:  # an edge no record measured (the blind `random` rule picks them): the pooled prior
                success, paid = self.draw_attempt(base, task, scratch[task], rng)
                total += paid
            if success:
                learned[task] = base
            else:
                removed.add((base, task))
        return total
