"""SB3 callbacks, one concern each: record the curve, stop at the success threshold,
reject a transfer that falls behind scratch, print progress, log to the tracker."""

from __future__ import annotations

import logging
import time
from collections import deque
from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

log = logging.getLogger(__name__)


class RecordLearningCurve(BaseCallback):
    """Keep the last `window` training episodes and add a curve row whenever episodes end.

    The success rate is over the window; it counts toward thresholds only once the
    window is full. `reached` holds the first env step each of `thresholds` was reached.
    """

    def __init__(self, window: int, thresholds: Sequence[float] = (), start_time: float | None = None):
        super().__init__()
        self.window = window
        self.successes: deque[float] = deque(maxlen=window)
        self.returns: deque[float] = deque(maxlen=window)
        self.episodes = 0
        self.rows: list[dict[str, Any]] = []
        self.reached: dict[float, int | None] = {float(t): None for t in thresholds}
        self.start_time = start_time or time.time()
        self.new_row = False

    @property
    def window_full(self) -> bool:
        return len(self.successes) >= self.window

    @property
    def success_rate(self) -> float:
        return float(np.mean(self.successes)) if self.successes else 0.0

    @property
    def mean_return(self) -> float:
        return float(np.mean(self.returns)) if self.returns else float("nan")

    def _on_step(self) -> bool:
        self.new_row = False
        ended = False
        for info in self.locals["infos"]:
            episode = info.get("episode")
            if episode is None:
                continue
            ended = True
            self.episodes += 1
            self.returns.append(float(episode["r"]))
            self.successes.append(float(bool(info.get("is_success", False))))
        if ended:
            self._add_row()
        return True

    def state(self) -> dict[str, Any]:
        """What a checkpoint needs to continue this curve."""
        return {
            "rows": self.rows,
            "episodes": self.episodes,
            "successes": list(self.successes),
            "returns": list(self.returns),
            "reached": {f"{t:g}": s for t, s in self.reached.items()},
        }

    def restore(self, state: dict[str, Any]) -> None:
        """Continue from `state()` of an earlier run."""
        self.rows = list(state["rows"])
        self.episodes = int(state["episodes"])
        self.successes.extend(state["successes"])
        self.returns.extend(state["returns"])
        for key, step in state["reached"].items():
            if float(key) in self.reached:
                self.reached[float(key)] = step

    def _add_row(self) -> None:
        steps = int(self.num_timesteps)
        self.rows.append(
            {
                "env_steps": steps,
                "episodes": self.episodes,
                "success_rate": self.success_rate,
                "mean_return": self.mean_return,
                "window_full": self.window_full,
                "wall_time": time.time() - self.start_time,
            }
        )
        self.new_row = True
        if self.window_full:
            for t, step in self.reached.items():
                if step is None and self.success_rate >= t - 1e-12:
                    self.reached[t] = steps


class StopTrainingOnSuccessRate(BaseCallback):
    """Stop as soon as the success rate over a full window reaches `threshold`."""

    def __init__(self, curve: RecordLearningCurve, threshold: float):
        super().__init__()
        self.curve = curve
        self.threshold = threshold
        self.reached_at: int | None = None

    def _on_step(self) -> bool:
        curve = self.curve
        if curve.new_row and curve.window_full and curve.success_rate >= self.threshold - 1e-12:
            self.reached_at = int(self.num_timesteps)
            return False
        return True


class RejectIfBehindScratch(BaseCallback):
    """Reject a transfer whose mean return falls below the target's from-scratch curve
    taken `offset` env steps earlier (interpolated; held constant past its ends)."""

    def __init__(
        self,
        curve: RecordLearningCurve,
        scratch_steps: Sequence[float],
        scratch_returns: Sequence[float],
        offset: int,
    ):
        super().__init__()
        order = np.argsort(np.asarray(scratch_steps, dtype=float))
        self.scratch_steps = np.asarray(scratch_steps, dtype=float)[order]
        self.scratch_returns = np.asarray(scratch_returns, dtype=float)[order]
        self.curve = curve
        self.offset = int(offset)
        self.rejected_at: int | None = None
        self.reference: float | None = None

    def reference_return(self, step: int) -> float:
        """The scratch curve's mean return at `step - offset`."""
        return float(np.interp(step - self.offset, self.scratch_steps, self.scratch_returns))

    def _on_step(self) -> bool:
        if not self.curve.new_row or len(self.scratch_steps) == 0:
            return True
        step = int(self.num_timesteps)
        if step < self.offset:
            return True
        ref = self.reference_return(step)
        if self.curve.mean_return < ref:
            self.rejected_at, self.reference = step, ref
            log.info(
                "rejected at %d steps: mean return %.1f < scratch %.1f at %d",
                step,
                self.curve.mean_return,
                ref,
                step - self.offset,
            )
            return False
        return True


class LogProgress(BaseCallback):
    """A one-line status (steps, success rate, return, steps/s) every `every` env steps."""

    def __init__(self, curve: RecordLearningCurve, label: str, total: int, every: int):
        super().__init__()
        self.curve, self.label, self.total, self.every = curve, label, total, max(1, every)
        self._next = every
        self._t0 = time.time()
        self._s0 = 0

    def _on_training_start(self) -> None:
        self._t0, self._s0 = time.time(), int(self.num_timesteps)
        self._next = self._s0 + self.every

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            self._next += self.every
            rate = (self.num_timesteps - self._s0) / max(time.time() - self._t0, 1e-9)
            log.info(
                "%s %s/%s steps  success %.2f  return %.1f  %.0f steps/s",
                self.label,
                f"{self.num_timesteps:,}",
                f"{self.total:,}",
                self.curve.success_rate,
                self.curve.mean_return,
                rate,
            )
        return True


class SaveCheckpoint(BaseCallback):
    """Every `every` env steps, at the start of a rollout (the model has learned from every
    step counted so far), hand the run's state to `save(model)`."""

    def __init__(self, every: int, save: Any):
        super().__init__()
        self.every, self.save = max(1, every), save
        self._next = every

    def _on_training_start(self) -> None:
        self._next = (int(self.num_timesteps) // self.every + 1) * self.every

    def _on_rollout_start(self) -> None:
        if self.num_timesteps >= self._next:
            self._next = (int(self.num_timesteps) // self.every + 1) * self.every
            self.save(self.model)

    def _on_step(self) -> bool:
        return True


class LogToTracker(BaseCallback):
    """Send each new curve row to the experiment tracker, against env steps."""

    def __init__(self, curve: RecordLearningCurve, tracker: Any):
        super().__init__()
        self.curve, self.tracker = curve, tracker

    def _on_step(self) -> bool:
        if self.curve.new_row:
            row = self.curve.rows[-1]
            self.tracker.log(
                {
                    "train/success_rate": row["success_rate"],
                    "train/mean_return": row["mean_return"],
                    "train/episodes": row["episodes"],
                },
                step=row["env_steps"],
            )
        return True
