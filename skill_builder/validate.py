"""Checks on a composed config that the schema's types cannot express."""

from __future__ import annotations

from typing import Any

from skill_builder.config import EXTRA_SEEDS, MATRIX_SCHEDULES, MODES, OBS_NORM, OBS_NORM_UPDATE, REJECTION_RULES
from skill_builder.env.tasks import MT10, check_base, check_task
from skill_builder.errors import UserError
from skill_builder.plan.costs import COST_MODELS
from skill_builder.plan.curriculum import RULES


def _require(ok: bool, message: str) -> None:
    """Raise a UserError with `message` unless `ok`."""
    if not ok:
        raise UserError(message)


def validate(cfg: Any) -> None:
    """Raise a one-line UserError for the first bad value in `cfg`."""
    _require(cfg.mode.name in MODES, f"unknown mode '{cfg.mode.name}'; allowed: {', '.join(MODES)}")
    _check_task_set(cfg)
    _check_budget(cfg.budget)
    _check_ppo(cfg.ppo)
    _check_warmup(cfg)
    _check_transfer(cfg.transfer)
    _require(
        cfg.transfer.rejection_rule != "expected" or not cfg.transfer.rejection or cfg.budget.rejection_offset > 0,
        "budget.rejection_offset=0 leaves transfer.rejection_rule=expected no progress to measure; "
        "give a positive offset (or transfer.rejection_rule=paper)",
    )
    _check_curriculum(cfg.curriculum)
    _check_logger(cfg.logger)
    _check_top_level(cfg)
    _check_race(cfg)


def _check_task_set(cfg: Any) -> None:
    """The task set (non-empty, known tasks, no duplicates) and the task, target and base."""
    tasks = list(cfg.task_set.tasks)
    _require(len(tasks) > 0, "task_set.tasks is empty; give at least one task")
    for t in tasks:
        check_task(t, MT10, what="task in task_set")
    _require(len(set(tasks)) == len(tasks), f"task_set.tasks has duplicates: {tasks}")
    if cfg.task is not None:
        check_task(cfg.task, MT10)
    if cfg.target is not None:
        check_task(cfg.target, MT10, what="target")
    check_base(cfg.base, MT10)


def _check_budget(b: Any) -> None:
    """The budget group: threshold, step counts, rejection offset, stop_at and frontier."""
    _require(0 < b.threshold <= 1, f"budget.threshold={b.threshold} is outside (0, 1]")
    _require(b.max_steps > 0, f"budget.max_steps={b.max_steps} must be a positive number of env steps")
    _require(b.success_window > 0, f"budget.success_window={b.success_window} must be a positive episode count")
    _require(
        0 <= b.rejection_offset < b.max_steps,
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
    for t in b.frontier:
        _require(0 < t <= 1, f"budget.frontier value {t} is outside (0, 1]")
    _require(b.checkpoint_every > 0, f"budget.checkpoint_every={b.checkpoint_every} must be positive")


def _check_ppo(p: Any) -> None:
    """The ppo group: positive sizes, the minibatch against the rollout, choices and rates."""
    for key in ("n_envs", "n_steps", "batch_size", "n_epochs", "torch_threads"):
        _require(getattr(p, key) > 0, f"ppo.{key}={getattr(p, key)} must be positive")
    _require(p.obs_norm_epsilon > 0, f"ppo.obs_norm_epsilon={p.obs_norm_epsilon} must be positive")
    lo, hi = p.log_std_min, p.log_std_max
    _require(lo is None or hi is None or lo < hi, f"ppo.log_std_min={lo} must be below ppo.log_std_max={hi}")
    _require(
        p.batch_size <= p.n_envs * p.n_steps,
        f"ppo.batch_size={p.batch_size} exceeds the rollout size n_envs*n_steps={p.n_envs * p.n_steps}",
    )
    _require(
        (p.n_envs * p.n_steps) % p.batch_size == 0,
        f"ppo.batch_size={p.batch_size} does not divide the rollout size n_envs*n_steps={p.n_envs * p.n_steps}; "
        "choose a divisor (otherwise every epoch ends on a short minibatch)",
    )
    _require(p.activation in ("tanh", "relu"), f"ppo.activation '{p.activation}'; allowed: tanh, relu")
    _require(p.vec_env in ("dummy", "subproc"), f"ppo.vec_env '{p.vec_env}'; allowed: dummy, subproc")
    _require(0 < p.gamma <= 1, f"ppo.gamma={p.gamma} is outside (0, 1]")
    _require(0 <= p.gae_lambda <= 1, f"ppo.gae_lambda={p.gae_lambda} is outside [0, 1]")
    for key in ("clip_range", "max_grad_norm", "clip_obs"):
        _require(getattr(p, key) > 0, f"ppo.{key}={getattr(p, key)} must be positive")
    for key in ("ent_coef", "vf_coef"):
        _require(getattr(p, key) >= 0, f"ppo.{key}={getattr(p, key)} must be >= 0")
    _require(p.learning_rate > 0, f"ppo.learning_rate={p.learning_rate} must be positive")
    _require(
        all(n > 0 for n in [*p.policy_net, *p.value_net]),
        f"ppo network sizes must be positive: policy_net={list(p.policy_net)}, value_net={list(p.value_net)}",
    )


def _check_warmup(cfg: Any) -> None:
    """The transfer group's value head and warm-up settings, the warm-up below the step budget."""
    tr, b = cfg.transfer, cfg.budget
    _require(tr.value_init in ("fresh", "base"), f"transfer.value_init '{tr.value_init}'; allowed: fresh, base")
    _require(tr.warmup_steps > 0, f"transfer.warmup_steps={tr.warmup_steps} must be positive")
    _require(tr.warmup_max_epochs > 0, f"transfer.warmup_max_epochs={tr.warmup_max_epochs} must be positive")
    _require(0 <= tr.warmup_holdout < 1, f"transfer.warmup_holdout={tr.warmup_holdout} is outside [0, 1)")
    _require(tr.warmup_patience >= 1, f"transfer.warmup_patience={tr.warmup_patience} must be >= 1")
    _require(tr.warmup_lr > 0, f"transfer.warmup_lr={tr.warmup_lr} must be positive")
    _require(tr.warmup_tol >= 0, f"transfer.warmup_tol={tr.warmup_tol} must be >= 0 (a relative improvement)")
    _require(
        tr.warmup_batch_size >= 0,
        f"transfer.warmup_batch_size={tr.warmup_batch_size} must be >= 0 (0: the whole batch in one step)",
    )
    _require(
        cfg.mode.name not in ("transfer", "continual", "matrix") or not tr.warmup or tr.warmup_steps < b.max_steps,
        f"transfer.warmup_steps={tr.warmup_steps} must be below budget.max_steps={b.max_steps}",
    )


def _check_transfer(tr: Any) -> None:
    """The rest of the transfer group: observation normalisation, learning rate, rejection, cap."""
    _require(tr.obs_norm in OBS_NORM, f"transfer.obs_norm '{tr.obs_norm}'; allowed: {', '.join(OBS_NORM)}")
    _require(
        tr.obs_norm_update in OBS_NORM_UPDATE,
        f"transfer.obs_norm_update '{tr.obs_norm_update}'; allowed: {', '.join(OBS_NORM_UPDATE)}",
    )
    _require(tr.obs_norm_tol >= 0, f"transfer.obs_norm_tol={tr.obs_norm_tol} must be >= 0 (a std)")
    _require(
        tr.obs_norm_restart_count > 0,
        f"transfer.obs_norm_restart_count={tr.obs_norm_restart_count} must be a positive step count",
    )
    _require(
        tr.learning_rate is None or tr.learning_rate > 0,
        f"transfer.learning_rate={tr.learning_rate} must be null or positive",
    )
    _require(
        tr.rejection_rule in REJECTION_RULES,
        f"transfer.rejection_rule '{tr.rejection_rule}'; allowed: {', '.join(REJECTION_RULES)}",
    )
    _require(0 <= tr.rejection_margin < 1, f"transfer.rejection_margin={tr.rejection_margin} is outside [0, 1)")
    _require(tr.rejection_patience >= 1, f"transfer.rejection_patience={tr.rejection_patience} must be >= 1")
    _require(tr.cap in ("none", "scratch"), f"transfer.cap '{tr.cap}'; allowed: none, scratch")
    _require(
        tr.cap_factor >= 1, f"transfer.cap_factor={tr.cap_factor} must be >= 1 (below 1 the cap can change the optimum)"
    )


PLANNERS = ("edmonds", "simulated")


def _check_curriculum(c: Any) -> None:
    """The curriculum group: a known rule and cost model, a prediction's draws and prior strength."""
    _require(
        c.rule in RULES,
        f"unknown curriculum rule '{c.rule}'; allowed: {', '.join(RULES)}",
    )
    _require(
        c.cost_model in COST_MODELS,
        f"unknown curriculum.cost_model '{c.cost_model}'; allowed: {', '.join(COST_MODELS)}",
    )
    _require(c.draws >= 0, f"curriculum.draws={c.draws} must be 0 (no prediction) or a positive number of draws")
    _require(c.prior_strength >= 0, f"curriculum.prior_strength={c.prior_strength} must be a non-negative weight")
    _require(c.planner in PLANNERS, f"unknown curriculum.planner '{c.planner}'; allowed: {', '.join(PLANNERS)}")
    _require(
        c.planner == "edmonds" or (c.rule == "optimal" and c.draws > 0),
        f"curriculum.planner=simulated needs curriculum.rule=optimal and curriculum.draws > 0 "
        f"(got rule '{c.rule}', draws {c.draws})",
    )


def _check_logger(lg: Any) -> None:
    """The logger group: backend, mode and a positive init timeout."""
    _require(
        lg.backend in ("wandb", "none"),
        f"logger.backend '{lg.backend}'; allowed: wandb, none",
    )
    _require(
        lg.mode in ("offline", "online", "disabled"),
        f"logger.mode '{lg.mode}'; allowed: offline, online, disabled",
    )
    _require(lg.init_timeout > 0, f"logger.init_timeout={lg.init_timeout} must be positive seconds")


def _check_top_level(cfg: Any) -> None:
    """The top-level keys: seed, jobs, library (continual mode only) and env.goal_index."""
    _require(cfg.seed >= 0, f"seed={cfg.seed} must be >= 0")
    _require(cfg.jobs >= 1, f"jobs={cfg.jobs} must be >= 1")
    if cfg.library is not None:
        _require(str(cfg.library).strip() != "", "library= is empty; give a skill-library folder, a store or null")
        _require(
            cfg.mode.name == "continual",
            f"library= starts a continual run from a skill library; it does nothing in mode={cfg.mode.name}",
        )
    if cfg.env.goal_index is not None:
        _require(0 <= cfg.env.goal_index < 50, f"env.goal_index={cfg.env.goal_index} must be in [0, 50) or null")


def _check_race(cfg: Any) -> None:
    """matrix_schedule and the race's settings; the race measures what the optimal rule needs."""
    r = cfg.race
    _require(
        cfg.matrix_schedule in MATRIX_SCHEDULES,
        f"matrix_schedule '{cfg.matrix_schedule}'; allowed: {', '.join(MATRIX_SCHEDULES)}",
    )
    _require(r.margin >= 0, f"race.margin={r.margin} must be >= 0 (the winner runs to its own cost)")
    _require(r.first_rung > 0, f"race.first_rung={r.first_rung} must be a positive step count")
    _require(r.factor > 1, f"race.factor={r.factor} must be > 1 (the rungs grow geometrically)")
    _require(r.first_seeds >= 1, f"race.first_seeds={r.first_seeds} must be >= 1")
    _require(r.extra_seeds in EXTRA_SEEDS, f"race.extra_seeds '{r.extra_seeds}'; allowed: {', '.join(EXTRA_SEEDS)}")
    _require(r.min_gain >= 0, f"race.min_gain={r.min_gain} must be >= 0 (a share of the plan's total)")
    _require(
        r.extra_steps is None or r.extra_steps >= 0, f"race.extra_steps={r.extra_steps} must be >= 0 or null (no limit)"
    )
    if cfg.matrix_schedule == "race" and cfg.mode.name == "continual":
        _require(
            cfg.curriculum.rule in ("optimal", "scratch"),
            f"matrix_schedule=race measures only what the optimal curriculum needs; curriculum.rule="
            f"{cfg.curriculum.rule} needs the full matrix (matrix_schedule=full)",
        )
