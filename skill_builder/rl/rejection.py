"""The rejection rules: give up a transfer that is not worth carrying on.

`paper` (RejectionRule, the paper's): a transfer at env step `t` is compared with the target's
from-scratch reference curve (the mean over the store's scratch seeds) taken `offset` steps
earlier. It is *below* when its mean return over its success window is under `(1 - margin)` x
the reference; it is rejected after `patience` consecutive checks below. Nothing is checked
before the transfer's own window is full and the reference at `t - offset` rests on at least a
full window of episodes in every scratch seed.

`expected` (ExpectedCostRule): a transfer is given up when the steps it is still expected to
need exceed what learning the target from scratch is expected to cost. Its mean return places
it on each scratch seed's curve (the first step that seed's return got there); the scratch seeds
still needed, from there, the rest of their cost. The transfer moves along those curves at its
own pace, measured over the last `offset` steps, so the expected remaining steps are the
scratch seeds' mean remaining steps scaled by how much slower (or faster) it moved. A cap on
the transfer is left to the cap (bounding the expected steps by the steps left before it gave
up more good transfers on the committed curves, tools/replay_rejection.py). Both rules
take `check` calls the same way; plain data only: the SB3 callback is a thin adapter.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd


@dataclass
class Reference:
    """A from-scratch reference curve: mean return, and the fewest episodes any seed had seen."""

    steps: np.ndarray
    mean_return: np.ndarray
    episodes: np.ndarray

    @classmethod
    def from_curves(cls, curves: list[pd.DataFrame]) -> Reference | None:
        """The mean of several scratch curves on their common step grid (each held at its last
        value past its end); None when there is no curve."""
        curves = [c for c in curves if not c.empty]
        if not curves:
            return None
        grid = np.unique(np.concatenate([c["env_steps"].to_numpy(dtype=float) for c in curves]))
        returns = [np.interp(grid, c["env_steps"], c["mean_return"].ffill().bfill()) for c in curves]
        # Episodes seen by each seed at each grid step (a step function: the last row at or before it).
        episodes = []
        for c in curves:
            steps, counts = c["env_steps"].to_numpy(dtype=float), c["episodes"].to_numpy(dtype=float)
            idx = np.searchsorted(steps, grid, side="right") - 1
            episodes.append(np.where(idx >= 0, counts[np.clip(idx, 0, None)], 0.0))
        return cls(grid, np.mean(returns, axis=0), np.min(episodes, axis=0))

    def at(self, step: float) -> tuple[float, float]:
        """(mean return, episodes) of the reference at `step` (interpolated, held at the ends)."""
        ret = float(np.interp(step, self.steps, self.mean_return))
        idx = int(np.searchsorted(self.steps, step, side="right")) - 1
        return ret, float(self.episodes[idx]) if idx >= 0 else 0.0

    def to_frame(self) -> pd.DataFrame:
        return pd.DataFrame({"env_steps": self.steps, "mean_return": self.mean_return, "episodes": self.episodes})


def _tally(rule: Any, below: bool, step: int) -> bool:
    """Count one check of `rule` (below or not); True, and the step kept, once it has been below
    for `patience` checks in a row."""
    rule.checks += 1
    rule.below = rule.below + 1 if below else 0
    if rule.below >= rule.patience:
        rule.rejected_at = int(step)
        return True
    return False


def _restore_tally(rule: Any, state: dict[str, Any]) -> None:
    """The counts and the last check of `rule` as a checkpoint's `state` (its summary) has them."""
    rule.checks, rule.below = int(state["checks"]), int(state["below"])
    rule.last = dict(state.get("last_check") or {})


@dataclass
class RejectionRule:
    """Reject when the transfer stays below (1 - margin) x the shifted reference for
    `patience` consecutive checks. Feed it with `check` each time episodes end."""

    reference: Reference
    offset: int
    window: int
    margin: float  # no defaults here: the config's transfer.rejection_margin / _patience are the one source
    patience: int
    checks: int = 0
    below: int = 0
    rejected_at: int | None = None
    last: dict[str, Any] = field(default_factory=dict)

    def check(self, step: int, value: float, window_full: bool) -> bool:
        """True when the transfer is rejected at this check."""
        if self.rejected_at is not None:
            return True
        if not window_full or step < self.offset:
            return False
        ref, episodes = self.reference.at(step - self.offset)
        if episodes < self.window:
            return False
        self.last = {"step": int(step), "value": float(value), "reference": ref, "reference_step": step - self.offset}
        return _tally(self, value < (1 - self.margin) * ref, step)

    def restore(self, state: dict[str, Any], rows: list[dict[str, Any]]) -> None:
        """Continue from a checkpoint's `state` (this rule needs no curve `rows`)."""
        _restore_tally(self, state)

    def summary(self) -> dict[str, Any]:
        """What goes into the run record."""
        return {
            "rule": "paper",
            "margin": self.margin,
            "patience": self.patience,
            "offset": self.offset,
            "checks": self.checks,
            "below": self.below,
            "rejected_at": self.rejected_at,
            "last_check": dict(self.last),
        }


@dataclass
class ScratchSeeds:
    """The target's scratch seeds, for the expected-cost rule: each seed's curve (its return's
    running maximum, so a return maps to the first step the seed got there) and its cost (the
    steps to the threshold, or the steps it spent when it never got there: censored)."""

    steps: list[np.ndarray]
    best_return: list[np.ndarray]
    costs: np.ndarray

    @classmethod
    def from_curves(cls, curves: list[pd.DataFrame], costs: list[float]) -> ScratchSeeds | None:
        """From each seed's curve and cost (same order); None without a curve."""
        pairs = [(c, float(k)) for c, k in zip(curves, costs, strict=True) if not c.empty]
        if not pairs:
            return None
        steps = [c["env_steps"].to_numpy(dtype=float) for c, _ in pairs]
        best = [np.maximum.accumulate(c["mean_return"].ffill().bfill().to_numpy(dtype=float)) for c, _ in pairs]
        return cls(steps, best, np.array([k for _, k in pairs]))

    @property
    def cost(self) -> float:
        """The expected cost of learning the target from scratch: the censored mean."""
        return float(self.costs.mean())

    def position(self, value: float) -> np.ndarray:
        """Per seed, the first step its return reached `value` (its cost if it never did, or
        if it got there only after its cost)."""
        out = []
        for steps, best, cost in zip(self.steps, self.best_return, self.costs, strict=True):
            i = int(np.searchsorted(best, value, side="left"))
            out.append(min(steps[i], cost) if i < len(steps) else cost)
        return np.array(out)


@dataclass
class ExpectedCostRule:
    """Reject once, for `patience` consecutive checks, the transfer's expected remaining steps
    exceed the scratch cost."""

    seeds: ScratchSeeds
    offset: int  # the look-back over which the transfer's pace is measured
    patience: int
    checks: int = 0
    below: int = 0
    rejected_at: int | None = None
    last: dict[str, Any] = field(default_factory=dict)
    history: list[tuple[int, float]] = field(default_factory=list)

    def expected_remaining(self, step: int, value: float) -> float | None:
        """The steps the transfer is expected to still need at `step` with mean return `value`;
        None before its history covers `offset` steps back."""
        back = step - self.offset
        if not self.history or self.history[0][0] > back:
            return None
        then = self._value_at(back)
        now_pos, then_pos = self.seeds.position(value), self.seeds.position(then)
        remaining = float(np.mean(self.seeds.costs - now_pos))
        moved = float(np.mean(now_pos) - np.mean(then_pos))
        if remaining <= 0:
            return 0.0
        return math.inf if moved <= 0 else remaining * self.offset / moved

    def _value_at(self, step: float) -> float:
        """The transfer's mean return at `step` (>= its first check), linearly interpolated
        between its checks and held after the last; a bisection, as a check runs every few
        hundred env steps of a run of millions."""
        i = bisect.bisect_right(self.history, step, key=lambda h: h[0])
        if i == len(self.history):
            return self.history[-1][1]
        (s0, v0), (s1, v1) = self.history[i - 1], self.history[i]
        return v0 + (v1 - v0) * (step - s0) / (s1 - s0)

    def check(self, step: int, value: float, window_full: bool) -> bool:
        """True when the transfer is rejected at this check."""
        if self.rejected_at is not None:
            return True
        if not window_full:
            return False
        expected = self.expected_remaining(step, value)
        self.history.append((int(step), float(value)))
        if expected is None:
            return False
        limit = self.seeds.cost
        finite = expected if math.isfinite(expected) else None  # None: no progress
        self.last = {"step": int(step), "value": float(value), "expected_remaining": finite, "limit": limit}
        return _tally(self, expected > limit, step)

    def restore(self, state: dict[str, Any], rows: list[dict[str, Any]]) -> None:
        """Continue from a checkpoint's `state`, the history rebuilt from the curve's `rows`."""
        _restore_tally(self, state)
        self.history = [(int(r["env_steps"]), float(r["mean_return"])) for r in rows if r["window_full"]]

    def summary(self) -> dict[str, Any]:
        """What goes into the run record."""
        return {
            "rule": "expected",
            "patience": self.patience,
            "offset": self.offset,
            "scratch_cost": self.seeds.cost,
            "checks": self.checks,
            "below": self.below,
            "rejected_at": self.rejected_at,
            "last_check": dict(self.last),
        }


Rule = RejectionRule | ExpectedCostRule


def make_rule(
    name: str,
    reference: Reference | None,
    seeds: ScratchSeeds | None,
    offset: int,
    window: int,
    margin: float,
    patience: int,
) -> Rule:
    """The rejection rule `name` (`transfer.rejection_rule`): `paper` on the target's scratch
    `reference` (its margin and success window), `expected` on its scratch `seeds`."""
    if name == "expected":
        return ExpectedCostRule(seeds, offset, patience)
    return RejectionRule(reference, offset, window, margin, patience)


def replay(rule: Rule, curve: pd.DataFrame) -> Rule:
    """Run `rule` over a recorded transfer curve (its rows as the checks); for choosing settings
    on committed records without training."""
    for row in curve.itertuples(index=False):
        if rule.check(int(row.env_steps), float(row.mean_return), bool(row.window_full)):
            break
    return rule
