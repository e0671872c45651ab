"""Train one skill with SB3 PPO: from scratch, or as a transfer from a base skill.

`train_run` is the one place a run happens; the Hydra modes and the continual learner
call it with plain arguments and get a RunRecord back (also written to disk).
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .config import BudgetConfig, EnvConfig, PPOConfig, TransferConfig
from .records import RunRecord, write_record
from .skills import Skill, SkillLibrary
from .tasks import SCRATCH

log = logging.getLogger(__name__)


@dataclass
class RunSpec:
    """Everything one run needs, as plain values."""

    task: str
    seed: int
    ppo: PPOConfig
    budget: BudgetConfig
    out_dir: Path  # where record.json and curve.csv go
    library: SkillLibrary  # where the trained skill is stored
    base: str = SCRATCH
    base_skill: Skill | None = None
    base_library: SkillLibrary | None = None
    transfer: TransferConfig = field(default_factory=TransferConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    scratch_curve: pd.DataFrame | None = None  # the target's from-scratch curve, for rejection
    save_skill: str = "always"  # always | success | never
    progress_every: int = 20_000
    config: dict[str, Any] = field(default_factory=dict)


def config_hash(ppo: PPOConfig, budget: BudgetConfig, env: EnvConfig, transfer: TransferConfig | None = None) -> str:
    """A short hash of what determines a run's result (not paths, not logging)."""
    parts = [asdict(ppo), asdict(budget), asdict(env)] + ([asdict(transfer)] if transfer else [])
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()[:12]


def ppo_kwargs(ppo: PPOConfig, seed: int) -> dict[str, Any]:
    """The keyword arguments of SB3's PPO for a preset: separate policy and value networks."""
    import torch as th

    return {
        "n_steps": ppo.n_steps,
        "batch_size": ppo.batch_size,
        "n_epochs": ppo.n_epochs,
        "learning_rate": ppo.learning_rate,
        "gamma": ppo.gamma,
        "gae_lambda": ppo.gae_lambda,
        "clip_range": ppo.clip_range,
        "ent_coef": ppo.ent_coef,
        "vf_coef": ppo.vf_coef,
        "max_grad_norm": ppo.max_grad_norm,
        "policy_kwargs": {
            "net_arch": {"pi": list(ppo.policy_net), "vf": list(ppo.value_net)},
            "activation_fn": {"tanh": th.nn.Tanh, "relu": th.nn.ReLU}[ppo.activation],
            "log_std_init": ppo.log_std_init,
        },
        "seed": seed,
        "device": "cpu",
        "verbose": 0,
    }


def build_model(ppo: PPOConfig, venv: Any, seed: int) -> Any:
    """A fresh SB3 PPO for the preset `ppo` on `venv`."""
    import torch as th
    from stable_baselines3 import PPO

    # torch.distributions re-checks every Normal's arguments on creation, twice per env step
    # and once per minibatch; the checks change no number and cost about a third of the
    # policy's forward time here (see README, Throughput).
    th.distributions.Distribution.set_default_validate_args(False)
    return PPO("MlpPolicy", venv, **ppo_kwargs(ppo, seed))


def make_training_env(spec: RunSpec) -> Any:
    """The vectorised, normalised env of a run."""
    from stable_baselines3.common.vec_env import VecNormalize

    from .envs import make_vec_env

    venv = make_vec_env(
        spec.task,
        spec.seed,
        spec.ppo.n_envs,
        spec.ppo.vec_env,
        spec.env.goal_seed,
        spec.env.goal_index,
    )
    return VecNormalize(
        venv,
        norm_obs=spec.ppo.normalize_obs,
        norm_reward=spec.ppo.normalize_reward,
        clip_obs=spec.ppo.clip_obs,
        gamma=spec.ppo.gamma,
    )


def train_run(spec: RunSpec, tracker: Any = None) -> RunRecord:
    """Run PPO on `spec.task` until the success threshold (or rejection, or the budget),
    then write the record and the curve to `spec.out_dir` and store the skill.

    A checkpoint in `spec.out_dir` (from a killed run with the same settings) is resumed:
    the step count, curve, success window and optimiser continue where they were.
    """
    import torch as th
    from stable_baselines3.common.callbacks import CallbackList

    from . import checkpoint
    from .callbacks import (
        LogProgress,
        LogToTracker,
        RecordLearningCurve,
        RejectIfBehindScratch,
        SaveCheckpoint,
        StopTrainingOnSuccessRate,
    )

    th.set_num_threads(spec.ppo.torch_threads)
    t0 = time.time()
    transfer = spec.base != SCRATCH
    budget = spec.budget
    digest = config_hash(spec.ppo, budget, spec.env, spec.transfer if transfer else None)
    resume = checkpoint.latest(spec.out_dir)
    if resume is not None and resume[1].get("config_hash") != digest:
        log.warning("ignoring checkpoint in %s: made with other settings", spec.out_dir)
        resume = None
    if resume is None:
        venv = make_training_env(spec)
        model = build_model(spec.ppo, venv, spec.seed)
        warm = _clone_and_warm_up(spec, model, venv, tracker) if transfer else None
        warmup_steps, elapsed = (warm.env_steps if warm else 0), 0.0
        model.num_timesteps = warmup_steps
        warm_dict = warm.to_dict() if warm else None
    else:
        folder, state = resume
        model, venv = _resume(spec, folder, state)
        warmup_steps, elapsed, warm_dict = state["warmup_steps"], state["elapsed"], state["warmup"]
        log.info("resuming %s from its checkpoint at %s env steps", spec.out_dir, f"{model.num_timesteps:,}")

    stop_at = max(budget.threshold, budget.stop_at or 0.0)
    curve = RecordLearningCurve(budget.success_window, sorted({*budget.frontier, budget.threshold}), t0 - elapsed)
    if resume is not None:
        curve.restore(resume[1]["curve"])
    stop = StopTrainingOnSuccessRate(curve, stop_at)
    label = f"[{spec.base}->{spec.task} s{spec.seed}]" if transfer else f"[{spec.task} s{spec.seed}]"

    def save_checkpoint(m: Any) -> None:
        state = {
            "config_hash": digest,
            "env_steps": int(m.num_timesteps),
            "warmup_steps": warmup_steps,
            "warmup": warm_dict,
            "elapsed": time.time() - curve.start_time,
            "curve": curve.state(),
        }
        checkpoint.save(spec.out_dir, m, venv, state)

    callbacks = [
        curve,
        stop,
        LogProgress(curve, label, budget.max_steps, spec.progress_every),
        SaveCheckpoint(budget.checkpoint_every, save_checkpoint),
    ]
    reject = None
    if transfer and spec.transfer.rejection and spec.scratch_curve is not None:
        reject = RejectIfBehindScratch(
            curve, spec.scratch_curve["env_steps"], spec.scratch_curve["mean_return"], budget.rejection_offset
        )
        callbacks.append(reject)
    if tracker is not None:
        callbacks.append(LogToTracker(curve, tracker))

    remaining = budget.max_steps - int(model.num_timesteps)
    if remaining > 0 and not _already_stopped(curve, stop_at):
        # reset_num_timesteps=False keeps warm-up (and pre-resume) steps on the run's step axis
        model.learn(total_timesteps=remaining, callback=CallbackList(callbacks), reset_num_timesteps=False)
    env_steps = int(model.num_timesteps)
    wall = time.time() - curve.start_time

    cost = curve.reached.get(float(budget.threshold))
    if cost is not None:
        outcome = "success"
    elif reject is not None and reject.rejected_at is not None:
        outcome = "rejected"
    else:
        outcome = "budget"
    record = RunRecord(
        task=spec.task,
        base=spec.base,
        seed=spec.seed,
        outcome=outcome,
        cost=cost if outcome == "success" else None,
        env_steps=env_steps,
        threshold=budget.threshold,
        threshold_steps={f"{t:g}": s for t, s in curve.reached.items()},
        final_success_rate=curve.success_rate if curve.successes else None,
        rejected_at=reject.rejected_at if reject else None,
        warmup_steps=warmup_steps,
        warmup=warm_dict,
        wall_time=wall,
        steps_per_second=env_steps / max(wall, 1e-9),
        base_skill=spec.base_skill.id if spec.base_skill else None,
        config_hash=digest,
        config=spec.config,
    )
    if spec.save_skill == "always" or (spec.save_skill == "success" and outcome == "success"):
        skill = spec.library.save(
            model,
            venv.obs_rms,
            {
                "task": spec.task,
                "base": spec.base,
                "base_skill": record.base_skill,
                "seed": spec.seed,
                "env_steps": env_steps,
                "success_rate": record.final_success_rate,
                "outcome": outcome,
                "config_hash": record.config_hash,
            },
        )
        record.skill = skill.id
    venv.close()
    write_record(spec.out_dir, record, pd.DataFrame(curve.rows))
    checkpoint.remove(spec.out_dir)
    log.info(
        "%s %s after %s env steps (cost %s, %.0f s, %.0f steps/s)",
        label,
        outcome,
        f"{env_steps:,}",
        cost,
        wall,
        record.steps_per_second,
    )
    return record


def _already_stopped(curve: Any, stop_at: float) -> bool:
    """A resumed run whose curve already reached the stopping success rate."""
    return curve.window_full and curve.success_rate >= stop_at - 1e-12 and bool(curve.rows)


def _clone_and_warm_up(spec: RunSpec, model: Any, venv: Any, tracker: Any) -> Any:
    """Load the base skill's actor and observation statistics; warm up a fresh critic."""
    from .warmup import warm_up_value_function

    assert spec.base_skill is not None and spec.base_library is not None
    keep_critic = spec.transfer.value_init == "base"
    spec.base_library.clone_into(spec.base_skill, model, venv.obs_rms, keep_critic=keep_critic)
    if not spec.transfer.warmup:
        return None
    t = spec.transfer
    warm = warm_up_value_function(
        model,
        venv,
        t.warmup_steps,
        t.warmup_max_epochs,
        t.warmup_tol,
        t.warmup_patience,
        t.warmup_lr,
        t.warmup_batch_size,
    )
    log.info(
        "value warm-up: %d steps, %d epochs in %.1f s, loss %.4f -> %.4f, explained variance %.3f -> %.3f",
        warm.env_steps,
        warm.epochs,
        warm.seconds,
        warm.value_loss_before,
        warm.value_loss_after,
        warm.explained_variance_before,
        warm.explained_variance_after,
    )
    if tracker is not None:
        tracker.log({f"warmup/{k}": v for k, v in warm.to_dict().items()}, step=warm.env_steps)
    return warm


def _resume(spec: RunSpec, folder: Path, state: dict[str, Any]) -> tuple[Any, Any]:
    """The model and normalised env of a checkpoint; envs get fresh seeds derived from the
    seed and the step count, so a resumed run does not replay the episodes it already saw."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from .checkpoint import restore_rng
    from .envs import make_vec_env

    steps = int(state["env_steps"])
    seed = int(np.random.SeedSequence([spec.seed, steps]).generate_state(1)[0] % (2**31))
    raw = make_vec_env(spec.task, seed, spec.ppo.n_envs, spec.ppo.vec_env, spec.env.goal_seed, spec.env.goal_index)
    venv = VecNormalize.load(str(folder / "vecnormalize.pkl"), raw)
    venv.training = True
    model = PPO.load(folder / "model.zip", env=venv, device="cpu")
    restore_rng(state["rng"])
    return model, venv


def scratch_reference(curves: list[pd.DataFrame]) -> pd.DataFrame | None:
    """Mean from-scratch curve of several seeds on a common step grid (each curve held at
    its last value past its end), for the rejection rule."""
    curves = [c for c in curves if not c.empty]
    if not curves:
        return None
    if len(curves) == 1:
        return curves[0][["env_steps", "mean_return"]]
    grid = np.unique(np.concatenate([c["env_steps"].to_numpy() for c in curves]))
    returns = np.mean([np.interp(grid, c["env_steps"], c["mean_return"].ffill().bfill()) for c in curves], axis=0)
    return pd.DataFrame({"env_steps": grid, "mean_return": returns})
