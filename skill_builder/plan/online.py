"""The online curriculum's decisions, on plain data: no matrix up front, every env step counted.

For each task still to learn, the held skills are probed on it (a few episodes of each, zero-shot:
the clone before any policy update), the best `candidates` by their probe are raced beside a
from-scratch arm by successive halving (plan/race.py's rules: an arm that reaches the threshold
wins, the others stop at the margin; at each rung the worse half stops), and the winner's skill is
kept. Which task comes next is a rule too: the task set's order, or the task the library knows
least about first (the lowest best probe), as the paper's MT10 tree learned the hard tasks first.

The probe of a raced candidate is its transfer's warm-up batch, which the transfer's own env steps
count; the probe of a held skill that is not raced costs `probe_steps` more.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from skill_builder.env.tasks import SCRATCH
from skill_builder.plan.race import Halving, Signal, race_steps, spent_at
from skill_builder.store.records import RunRecord

ORDERS = ("given", "least_known")
Probe = tuple[float, float]  # (success rate, mean return) of a held skill's zero-shot episodes


@dataclass(frozen=True)
class OnlineRule:
    """The online rule's settings."""

    candidates: int = 2  # held skills raced beside the scratch arm, best probes first
    min_probe: float = -1.0  # a held skill is raced only if its probe's success rate is above this
    probe_steps: int = 4_000  # env steps of one probe (8 episodes of 500 steps)
    margin: float = 0.5
    first_rung: int = 25_000
    factor: float = 2.0
    order: str = "given"

    def __post_init__(self) -> None:
        if self.order not in ORDERS:
            raise ValueError(f"order '{self.order}'; allowed: {', '.join(ORDERS)}")
        if self.candidates < 0:
            raise ValueError(f"candidates={self.candidates} must be >= 0")


def choose_candidates(probes: Mapping[str, Probe], rule: OnlineRule) -> list[str]:
    """The held skills to race: the best `rule.candidates` probes above `rule.min_probe` (ties in
    the held order)."""
    ranked = sorted(probes, key=lambda base: probes[base], reverse=True)
    return [b for b in ranked if probes[b][0] > rule.min_probe][: rule.candidates]


def next_task(todo: Sequence[str], probes: Mapping[tuple[str, str], Probe], rule: OnlineRule) -> str:
    """The task to learn next: the first of `todo` (order `given`), or the one whose best probe
    among the held skills is lowest (`least_known`; `probes`: (held, task) -> probe; a task no
    held skill was probed on counts as least known)."""
    if rule.order == "given":
        return todo[0]

    def best(task: str) -> Probe:
        known = [p for (_, t), p in probes.items() if t == task]
        return max(known) if known else (-1.0, float("-inf"))

    return min(todo, key=lambda task: (best(task), todo.index(task)))


@dataclass(frozen=True)
class Outcome:
    """One task learned online: the base it was learned from (`scratch` or a held task), the env
    steps each arm got, and the probes' own steps."""

    task: str
    base: str
    arm_steps: dict[str, int]
    probe_steps: int

    @property
    def env_steps(self) -> int:
        return sum(self.arm_steps.values()) + self.probe_steps


def race_task(
    task: str,
    arms: Mapping[str, RunRecord],
    probes: Mapping[str, Probe],
    rule: OnlineRule,
    signal: Signal,
    probed: int | None = None,
) -> Outcome:
    """Learn `task` from the recorded runs `arms` (base -> run into `task`; `scratch` among them):
    the candidates by their probe and the scratch arm race (plan.race.race_steps with halving);
    if no arm reaches the threshold, the scratch arm is carried on to its end. `probed`: how many
    probes not raced are paid here (default: every held skill not raced)."""
    chosen = [*choose_candidates(probes, rule), SCRATCH]
    runs = [arms[b] for b in chosen]
    halving = Halving(signal, rule.first_rung, rule.factor)
    given = dict(zip(chosen, race_steps(runs, rule.margin, halving), strict=True))
    won = [b for b in chosen if arms[b].cost is not None and given[b] >= arms[b].cost]
    base = min(won, key=lambda b: (arms[b].cost, chosen.index(b))) if won else SCRATCH
    if not won:
        given[SCRATCH] = spent_at(arms[SCRATCH])  # the task is still learned: from scratch, to its end
    paid = len(probes) - (len(chosen) - 1) if probed is None else probed
    return Outcome(task, base, given, paid * rule.probe_steps)
