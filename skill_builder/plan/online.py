"""The online curriculum's decisions, on plain data: no matrix up front, every env step counted.

For each task still to learn, the held skills are probed on it (zero-shot: the clone's episodes
before any policy update, which are a transfer's warm-up batch), the best `candidates` by their
probe are raced beside a from-scratch arm of the target, and the winner's skill is kept. The
race (`settle`) advances every arm in lockstep from rung to rung (`first_rung`, then x `factor`):

- an arm that reached the threshold by a rung wins: the others go on to (1 + `margin`) x its
  steps (at least to the rung) and stop;
- otherwise the worse half of the candidates still running stops (plan/race.py's `decide_rung`),
  and so does every candidate behind the scratch arm's own curve at the rung: the scratch arm is
  the live reference, the target's scratch curve being unknown online;
- the scratch arm is never halved: once no candidate is left it runs on to its end, so a task is
  always learned, from scratch if no transfer beats it.

Which task comes next is a rule too: the task set's order, or the task the library knows least
about first (the lowest best probe), as the paper's MT10 tree learned the hard tasks first.

`settle` is a function of the arms' records as far as they go: it returns the steps it could
decide and the steps each arm must still be run to, so the real runner (learn/online.py) and
the offline replay (tools/replay_online.py) take the same decisions from the same records.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

from skill_builder.config import OnlineConfig
from skill_builder.env.tasks import SCRATCH
from skill_builder.plan.race import decide_rung, spent_at
from skill_builder.store.records import OUTRUN, RunRecord

PROBE_STEPS = 4_000  # env steps of one probe in the replay: the default warm-up batch
Probe = tuple[float, float]  # (success rate, mean return) of a held skill's zero-shot episodes
ArmSignal = Callable[[str, int], tuple[float, ...]]  # (arm, env steps) -> its curve's signal there


def choose_candidates(probes: Mapping[str, Probe], rule: OnlineConfig) -> list[str]:
    """The held skills to race: the best `rule.candidates` probes above `rule.min_probe` (ties in
    the held order)."""
    ranked = sorted(probes, key=lambda base: probes[base], reverse=True)
    return [b for b in ranked if probes[b][0] > rule.min_probe][: rule.candidates]


def next_task(todo: Sequence[str], probes: Mapping[tuple[str, str], Probe], rule: OnlineConfig) -> str:
    """The task to learn next: the first of `todo` (order `given`), or the one whose best probe
    among the held skills is lowest (`least_known`; `probes`: (held, task) -> probe; a task no
    held skill was probed on counts as least known)."""
    if rule.order == "given":
        return todo[0]

    def best(task: str) -> Probe:
        known = [p for (_, t), p in probes.items() if t == task]
        return max(known) if known else (-1.0, float("-inf"))

    return min(todo, key=lambda task: (best(task), todo.index(task)))


@dataclass
class Settled:
    """Where a race stands on its arms' records: the steps each arm is given (final once
    `need` is empty), the steps each arm must still be run to (None: to its end) and why each
    stopped arm stopped."""

    given: dict[str, int] = field(default_factory=dict)
    need: dict[str, int | None] = field(default_factory=dict)
    why: dict[str, str] = field(default_factory=dict)

    @property
    def done(self) -> bool:
        return not self.need

    def winner(self, arms: Mapping[str, RunRecord]) -> str:
        """The arm the task is learned from: the first to the threshold within its steps (the
        scratch arm when none reached it)."""
        won = [b for b, g in self.given.items() if arms[b].cost is not None and g >= arms[b].cost]
        return min(won, key=lambda b: (arms[b].cost, b != SCRATCH, b)) if won else SCRATCH


def _open(record: RunRecord) -> bool:
    """A run stopped on request (paused, or outrun), whose curve goes on if asked."""
    return record.outcome in ("paused", OUTRUN)


def settle(arms: Mapping[str, RunRecord], rule: OnlineConfig, signal: ArmSignal) -> Settled:
    """Play the race of `arms` (the candidates, and `scratch`) on their records as far as they
    go (module docstring): what each arm is given, or how far each must still run first."""
    out, alive, at = Settled(), [b for b in arms if b != SCRATCH], float(rule.first_rung)

    def ended_by(b: str, steps: float) -> bool:  # the run ended (not just paused) within `steps`
        return not _open(arms[b]) and spent_at(arms[b]) <= steps

    def give(b: str, steps: int | None, why: str) -> None:  # None: to its end
        r = arms[b]
        if _open(r) and (steps is None or r.env_steps < steps):
            out.need[b] = steps
        out.given[b] = spent_at(r) if steps is None else min(spent_at(r), steps)
        out.why[b] = why

    if not alive:
        give(SCRATCH, None, "no candidate")
        return out
    while alive or SCRATCH not in out.given:
        live = [*alive, *([SCRATCH] if SCRATCH not in out.given else [])]
        short = {b: int(at) for b in live if _open(arms[b]) and arms[b].env_steps < at}
        if short:
            out.need.update(short)
            return out
        hits = {b: int(arms[b].cost) for b in live if arms[b].cost is not None and arms[b].cost <= at}
        running = [b for b in live if not ended_by(b, at)]
        for b in [b for b in live if b not in running and b not in hits]:
            give(b, None, "ended")  # rejected, capped or out of budget before the rung
        if hits:
            first = min(hits, key=lambda b: (hits[b], b != SCRATCH, b))
            stop = None if math.isinf(rule.margin) else max(int(hits[first] * (1 + rule.margin)), int(at))
            for b in [b for b in live if b in running or b in hits]:
                give(b, hits[b] if b == first else stop, "won" if b == first else f"outrun by {first}")
            return out
        scratch_on = SCRATCH in running and SCRATCH in live
        keep, stops = decide_rung(
            at,
            {},
            [b for b in alive if b in running],
            lambda b, at=at: signal(b, int(at)),
            rule.margin,
            (lambda at=at: signal(SCRATCH, int(at))) if scratch_on else None,
        )
        for b, (steps, why) in stops.items():
            give(b, steps, why)
        alive = keep
        if scratch_on and not alive:
            give(SCRATCH, None, "no candidate left")
            if SCRATCH in out.need:
                return out
        at *= rule.factor
    return out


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
    rule: OnlineConfig,
    signal: Callable[[RunRecord, int], tuple[float, ...]],
    probed: int | None = None,
    probe_steps: int = PROBE_STEPS,
) -> Outcome:
    """Learn `task` from complete recorded runs `arms` (base -> run into `task`; `scratch` among
    them): the candidates by their probe race beside the scratch arm (`settle`). `probed`: how
    many probes not raced are paid here (default: every held skill not raced)."""
    chosen = {b: arms[b] for b in [*choose_candidates(probes, rule), SCRATCH]}
    settled = settle(chosen, rule, lambda b, steps: signal(chosen[b], steps))
    if not settled.done:
        raise ValueError(f"the recorded runs of {task} end before the race does: {settled.need}")
    paid = len(probes) - (len(chosen) - 1) if probed is None else probed
    return Outcome(task, settled.winner(chosen), settled.given, paid * probe_steps)
