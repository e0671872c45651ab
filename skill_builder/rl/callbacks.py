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

from skill_builder.rl.rejection import Rule

log = logging.getLogger(__name__)


def at_least(rate: float, threshold: float) -> bool:
    """A success rate at or above `threshold`, up to float rounding (a mean of 0/1 flags may land
    a rounding step below the threshold it equals)."""
    return rate >= threshold - 1e-12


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
                if step is None and at_least(self.success_rate, t):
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
        if curve.new_row and curve.window_full and at_least(curve.success_rate, self.threshold):
            self.reached_at = int(self.num_timesteps)
            return False
        return True


class RejectIfBehindScratch(BaseCallback):
    """Stop a transfer when its rejection rule (see rejection.py) says so; checked each time
    episodes end, on the mean return over the success window."""

    def __init__(self, curve: RecordLearningCurve, rule: Rule):
        super().__init__()
        self.curve, self.rule = curve, rule

    def _on_step(self) -> bool:
        if not self.curve.new_row:
            return True
        if self.rule.check(int(self.num_timesteps), self.curve.mean_return, self.curve.window_full):
            log.info(
                "rejected at %d steps (%s rule, %d checks in a row): %s",
                self.rule.rejected_at,
                self.rule.summary()["rule"],
                self.rule.below,
                _describe(self.rule.last),
            )
            return False
        return True


def _describe(last: dict[str, Any]) -> str:
    """The last check of a rejection rule as one phrase."""
    if "reference" in last:
        ref, at = last["reference"], last["reference_step"]
        return f"mean return {last['value']:.1f} below the scratch reference {ref:.1f} at {at:,}"
    expected = last["expected_remaining"]
    more = "no progress" if expected is None else f"{expected:,.0f} more steps expected"
    return f"mean return {last['value']:.1f}, {more} against {last['limit']:,.0f} from scratch"


class StopAtCap(BaseCallback):
    """Stop a transfer that has spent `cap` env steps without reaching `threshold` (a capped
    transfer is censored: it would have cost more than learning the target from scratch)."""

    def __init__(self, curve: RecordLearningCurve, cap: int, threshold: float):
        super().__init__()
        self.curve, self.cap, self.threshold = curve, int(cap), float(threshold)

    def _on_step(self) -> bool:
        return self.num_timesteps < self.cap or self.curve.reached.get(self.threshold) is not None


class SaveSnapshots(BaseCallback):
    """Hand the model to `save(threshold, model)` the first time the curve reaches each of its
    thresholds, so later runs can start from the skill as it was at that threshold."""

    def __init__(self, curve: RecordLearningCurve, save: Any, skip: set[str] | None = None):
        super().__init__()
        self.curve, self.save = curve, save
        self.done = set(skip or ())

    def _on_step(self) -> bool:
        if self.curve.new_row:
            for threshold, step in self.curve.reached.items():
                key = f"{threshold:g}"
                if step is not None and key not in self.done:
                    self.done.add(key)
                    self.save(threshold, self.model)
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


class LogPPODiagnostics(BaseCallback):
    """Send PPO's diagnostics of every update to the tracker, against env steps: policy and
    value loss, entropy, approx KL, clip fraction, explained variance, mean log-std, learning
    rate, and env steps per second (the whole loop's, since the previous update).

    Reads `model.last_update` (skill_builder.rl.ppo.LeanPPO); for plain SB3 PPO, what its train()
    recorded in the logger.
    """

    def __init__(self, tracker: Any, prefix: str = "ppo/"):
        super().__init__()
        self.tracker, self.prefix = tracker, prefix
        self.logged = 0  # updates sent so far
        self._last_updates = 0
        self._clock = (time.perf_counter(), 0)

    def _on_training_start(self) -> None:
        self._last_updates = int(self.model._n_updates)
        self._clock = (time.perf_counter(), int(self.num_timesteps))

    def _on_rollout_start(self) -> None:
        self._send()

    def _on_training_end(self) -> None:
        self._send()

    def _on_step(self) -> bool:
        return True

    def _send(self) -> None:
        if int(self.model._n_updates) == self._last_updates:  # no update since the last call
            return
        self._last_updates = int(self.model._n_updates)
        stats = dict(getattr(self.model, "last_update", None) or _sb3_update(self.model))
        steps = int(stats.pop("env_steps", self.num_timesteps))
        now = time.perf_counter()
        t0, s0 = self._clock
        stats["env_steps_per_second"] = (steps - s0) / max(now - t0, 1e-9)
        self._clock = (now, steps)
        self.tracker.log({self.prefix + k: v for k, v in stats.items()}, step=steps)
        self.logged += 1


class ClampLogStd(BaseCallback):
    """Keep the policy's state-independent log-std within [low, high] (either may be None):
    projected before every rollout, so every action is drawn with a bounded std (garage's
    Meta-World PPO bounds the std to [0.5, 1.5])."""

    def __init__(self, low: float | None, high: float | None):
        super().__init__()
        self.low, self.high = low, high

    def _on_training_start(self) -> None:
        self._clamp()

    def _on_rollout_start(self) -> None:
        self._clamp()

    def _on_training_end(self) -> None:  # the stored skill is within the bounds too
        self._clamp()

    def _on_step(self) -> bool:
        return True

    def _clamp(self) -> None:
        import torch as th

        with th.no_grad():
            self.model.policy.log_std.clamp_(min=self.low, max=self.high)


class RecordDiagnostics(BaseCallback):
    """Append one row per PPO update to `rows`: the update's diagnostics (as LogPPODiagnostics),
    the share of normalised observation entries at the normaliser's clip in the rollout it
    learned from, and the reward normaliser's return std."""

    def __init__(self, rows: list[dict[str, Any]], clip_obs: float):
        super().__init__()
        self.rows, self.clip_obs = rows, float(clip_obs)
        self._last_updates = 0
        self._clip_share = float("nan")

    def _on_training_start(self) -> None:
        self._last_updates = int(self.model._n_updates)

    def _on_rollout_end(self) -> None:
        obs = np.asarray(self.model.rollout_buffer.observations)
        self._clip_share = float(np.mean(np.abs(obs) >= self.clip_obs - 1e-6))

    def _on_rollout_start(self) -> None:
        self._record()

    def _on_training_end(self) -> None:
        self._record()

    def _record(self) -> None:
        if int(self.model._n_updates) == self._last_updates:
            return
        self._last_updates = int(self.model._n_updates)
        stats = dict(getattr(self.model, "last_update", None) or _sb3_update(self.model))
        stats.pop("env_steps", None)
        ret_rms = getattr(self.model.get_env(), "ret_rms", None)
        row = {"env_steps": int(self.num_timesteps), **stats, "obs_clip_share": self._clip_share}
        row["return_std"] = float(np.sqrt(ret_rms.var)) if ret_rms is not None else float("nan")
        self.rows.append(row)

    def _on_step(self) -> bool:
        return True


def _sb3_update(model: Any) -> dict[str, float]:
    """The diagnostics plain SB3 PPO's train() left in its logger."""
    logged = model.logger.name_to_value
    stats = {
        "policy_loss": logged.get("train/policy_gradient_loss"),
        "value_loss": logged.get("train/value_loss"),
        "entropy": -logged["train/entropy_loss"] if "train/entropy_loss" in logged else None,
        "approx_kl": logged.get("train/approx_kl"),
        "clip_fraction": logged.get("train/clip_fraction"),
        "explained_variance": logged.get("train/explained_variance"),
        "learning_rate": logged.get("train/learning_rate"),
        "std": logged.get("train/std"),
    }
    log_std = getattr(model.policy, "log_std", None)
    if log_std is not None:
        stats["log_std_mean"] = float(log_std.detach().mean())
    return {k: float(v) for k, v in stats.items() if v is not None}
