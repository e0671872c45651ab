"""Checks on a composed config that need several keys at once (or the task list).

The checks of one value alone sit next to the schema (the fields' `checks` in config.py, run by
`check_values`); the allowed values of a choice are enums there, refused at composition.
"""

from __future__ import annotations

import sys
from typing import Any

from hydra.experimental.callback import Callback

from skill_builder.config import check_values
from skill_builder.env.tasks import MT10, check_base, check_task
from skill_builder.errors import UserError


def _require(ok: bool, message: str) -> None:
    """Raise a UserError with `message` unless `ok`."""
    if not ok:
        raise UserError(message)


def validate(cfg: Any) -> None:
    """Raise a one-line UserError for the first bad value in `cfg`."""
    check_values(cfg)
    _check_tasks(cfg)
    _check_budget(cfg.budget)
    _check_ppo(cfg.ppo, cfg.budget)
    _check_transfer(cfg)
    _check_curriculum(cfg.curriculum, cfg.matrix)
    _check_online(cfg)
    _check_top_level(cfg)


class ValidateBeforeWriting(Callback):
    """A single run's config is validated before Hydra creates the run's output folder, so a bad
    value writes nothing (config.yaml's hydra.callbacks). A multirun's jobs differ: the app
    validates each (Hydra reports a failed job and runs the others)."""

    def on_run_start(self, config: Any, **kwargs: Any) -> None:
        try:
            validate(config)
        except UserError as ex:  # as the app reports it; raised, Hydra would only warn and run on
            sys.stderr.write(f"error: {ex}\n")
            sys.exit(2)


def _check_tasks(cfg: Any) -> None:
    """The task set's tasks, the task, target and base: MT10 names (the set is non-empty and
    without duplicates by its schema)."""
    for t in cfg.task_set.tasks:
        check_task(t, MT10, what="task in task_set")
    if cfg.task is not None:
        check_task(cfg.task, MT10)
    if cfg.target is not None:
        check_task(cfg.target, MT10, what="target")
    check_base(cfg.base, MT10)


def _check_budget(b: Any) -> None:
    """The rejection offset below the step budget; stop_at one of the recorded thresholds."""
    _require(
        b.rejection_offset < b.max_steps,
        f"budget.rejection_offset={b.rejection_offset} must be in [0, budget.max_steps={b.max_steps})",
    )
    _require(
        b.stop_at is None or b.threshold <= b.stop_at <= 1,
        f"budget.stop_at={b.stop_at} must be null or in [budget.threshold={b.threshold}, 1]",
    )
    _require(
        b.stop_at is None or any(abs(b.stop_at - f) < 1e-9 for f in [*b.frontier, b.threshold]),
        f"budget.stop_at={b.stop_at} must be one of the thresholds the runs record: budget.frontier "
        f"{list(b.frontier)} or budget.threshold={b.threshold}",
    )


def _check_ppo(p: Any, b: Any) -> None:
    """The log-std bounds in order; the minibatch divides the rollout, the rollout fits the budget."""
    lo, hi = p.log_std_min, p.log_std_max
    _require(lo is None or hi is None or lo < hi, f"ppo.log_std_min={lo} must be below ppo.log_std_max={hi}")
    rollout = p.n_envs * p.n_steps
    _require(
        p.batch_size <= rollout,
        f"ppo.batch_size={p.batch_size} exceeds the rollout size n_envs*n_steps={rollout}",
    )
    _require(
        rollout % p.batch_size == 0,
        f"ppo.batch_size={p.batch_size} does not divide the rollout size n_envs*n_steps={rollout}; "
        "choose a divisor (otherwise every epoch ends on a short minibatch)",
    )
    # a run collects whole rollouts: a longer one would train far past the budget unnoticed
    _require(
        rollout <= b.max_steps,
        f"the rollout ppo.n_envs*ppo.n_steps={p.n_envs}*{p.n_steps}={rollout} env steps exceeds "
        f"budget.max_steps={b.max_steps}; a run trains on whole rollouts (use a smaller ppo preset or a larger budget)",
    )


def _check_transfer(cfg: Any) -> None:
    """The warm-up below the step budget where transfers run; the expected rule's offset."""
    tr, b = cfg.transfer, cfg.budget
    _require(
        cfg.mode.name not in ("transfer", "continual", "matrix") or not tr.warmup or tr.warmup_steps < b.max_steps,
        f"transfer.warmup_steps={tr.warmup_steps} must be below budget.max_steps={b.max_steps}",
    )
    _require(
        tr.rejection_rule != "expected" or not tr.rejection or b.rejection_offset > 0,
        "budget.rejection_offset=0 leaves transfer.rejection_rule=expected no progress to measure; "
        "give a positive offset (or transfer.rejection_rule=paper)",
    )


def _check_curriculum(c: Any, matrix: str | None) -> None:
    """The simulated planner needs the optimal rule, a predictive distribution and the store's records."""
    _require(
        c.planner == "edmonds" or (c.rule == "optimal" and c.draws > 0),
        f"curriculum.planner=simulated needs curriculum.rule=optimal and curriculum.draws > 0 "
        f"(got rule '{c.rule}', draws {c.draws})",
    )
    _require(
        c.planner == "edmonds" or matrix is None,
        "curriculum.planner=simulated plans on the store's records, not on matrix=PATH; drop one",
    )


def _check_online(cfg: Any) -> None:
    """The online rule plans as it learns: no matrix, no plan mode; its rungs start after the probe."""
    if cfg.curriculum.rule != "online":
        return
    _require(
        cfg.matrix is None,
        "curriculum.rule=online measures as it learns and plans on no matrix; drop matrix=PATH",
    )
    _require(
        cfg.mode.name in ("continual", "report"),
        f"curriculum.rule=online has no plan before its run; mode={cfg.mode.name} does nothing with it "
        "(use mode=continual)",
    )
    _require(cfg.transfer.warmup, "curriculum.rule=online probes a skill with its warm-up: set transfer.warmup=true")
    rung, warmup = cfg.curriculum.online.first_rung, cfg.transfer.warmup_steps
    _require(
        rung > warmup,
        f"curriculum.online.first_rung={rung} must exceed transfer.warmup_steps={warmup} (the probe)",
    )


def _check_top_level(cfg: Any) -> None:
    """A library only in continual mode; the race only for the rules it measures for."""
    if cfg.library is not None:
        _require(
            cfg.mode.name == "continual",
            f"library= starts a continual run from a skill library; it does nothing in mode={cfg.mode.name}",
        )
    if cfg.matrix_schedule == "race" and cfg.mode.name == "continual":
        _require(
            cfg.curriculum.rule in ("optimal", "scratch"),
            f"matrix_schedule=race measures only what the optimal curriculum needs; curriculum.rule="
            f"{cfg.curriculum.rule} needs the full matrix (matrix_schedule=full)",
        )
