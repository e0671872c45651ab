"""Train one skill with SB3 PPO: from scratch, or as a transfer from a base skill.

`train_run` is the one place a run happens; the Hydra modes and the continual learner
call it with plain arguments and get a RunRecord back (also written to disk).
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from skill_builder.config import (
    HASH_NEUTRAL_PPO,
    HASH_NEUTRAL_TRANSFER,
    BudgetConfig,
    EnvConfig,
    PPOConfig,
    TransferConfig,
)
from skill_builder.env.tasks import SCRATCH
from skill_builder.errors import UserError
from skill_builder.rl.callbacks import (
    ClampLogStd,
    LogPPODiagnostics,
    LogProgress,
    LogToTracker,
    RecordDiagnostics,
    RecordLearningCurve,
    RejectIfBehindScratch,
    SaveCheckpoint,
    SaveSnapshots,
    StopAtCap,
    StopTrainingOnSuccessRate,
    at_least,
)
from skill_builder.rl.rejection import Reference, Rule, ScratchSeeds, make_rule
from skill_builder.rl.skill_models import clone_into
from skill_builder.store.files import write_atomic
from skill_builder.store.layout import has_record, run_lock
from skill_builder.store.machine import machine_type
from skill_builder.store.records import RunRecord, check_settings, goes_on, read_record, write_record
from skill_builder.store.skills import Skill, SkillLibrary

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
    base_seed: int | None = None  # the seed of the base skill (transfers)
    scratch_reference: Reference | None = None  # the target's from-scratch curve, for the paper rule
    scratch_seeds: ScratchSeeds | None = None  # its seeds' curves and costs, for the expected-cost rule
    random_return: float | None = None  # a uniformly random policy's mean return on the task
    cap_steps: int | None = None  # stop a transfer here unless it reached the threshold (`capped`)
    stop_cap: int | None = None  # past the threshold, stop here unless it reached budget.stop_at
    save_skill: str = "always"  # always | success | never
    pause_at: int | None = None  # stop here, keeping the checkpoint; a later call with more steps resumes
    diagnostics: bool = False  # write PPO's per-update diagnostics to ppo.csv beside the curve
    progress_every: int = 20_000
    config: dict[str, Any] = field(default_factory=dict)


def config_hash(ppo: PPOConfig, budget: BudgetConfig, env: EnvConfig, transfer: TransferConfig | None = None) -> str:
    """A short hash of what determines a run's result (not paths, not logging).

    `budget.stop_at` is left out: it only lets a run go on past the threshold, and every
    threshold's first step and skill snapshot are kept, so a run that went on serves both.
    """
    budget_part = {k: v for k, v in asdict(budget).items() if k != "stop_at"}
    ppo_part = _without_neutral(asdict(ppo), HASH_NEUTRAL_PPO)
    parts = [ppo_part, budget_part, asdict(env)]
    if transfer is not None:
        transfer_part = _without_neutral(asdict(transfer), HASH_NEUTRAL_TRANSFER)
        if not transfer.rejection:
            transfer_part.pop("rejection_rule", None)  # which rule would have rejected changes nothing
        parts.append(transfer_part)
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()[:12]


def _without_neutral(fields: dict[str, Any], neutral: dict[str, Any]) -> dict[str, Any]:
    """The fields, less those added after records were made and left at their neutral value."""
    return {k: v for k, v in fields.items() if not (k in neutral and v == neutral[k])}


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
    """A fresh PPO for the preset `ppo` on `venv`: `LeanPPO`, SB3's PPO with a leaner rollout
    and update that learns the same weights (see ppo.py and docs/throughput.md)."""
    import torch as th

    from skill_builder.rl.ppo import LeanPPO

    # torch.distributions re-checks every Normal's arguments on creation; the checks change no
    # number. LeanPPO's own paths build no distributions; SB3's (predict, evaluation) still do.
    th.distributions.Distribution.set_default_validate_args(False)
    return LeanPPO("MlpPolicy", venv, **ppo_kwargs(ppo, seed))


def make_training_env(spec: RunSpec) -> Any:
    """The vectorised, normalised env of a run (with the fast paths on, `LeanVecNormalize`: the
    same numbers)."""
    from stable_baselines3.common.vec_env import VecNormalize

    from skill_builder.env import fast_env
    from skill_builder.env.meta_world import make_vec_env
    from skill_builder.env.normalize import LeanVecNormalize

    venv = make_vec_env(
        spec.task,
        spec.seed,
        spec.ppo.n_envs,
        spec.ppo.vec_env,
        spec.env.goal_seed,
        spec.env.goal_index,
    )
    return (LeanVecNormalize if fast_env.enabled() else VecNormalize)(
        venv,
        norm_obs=spec.ppo.normalize_obs,
        norm_reward=spec.ppo.normalize_reward,
        clip_obs=spec.ppo.clip_obs,
        gamma=spec.ppo.gamma,
        epsilon=spec.ppo.obs_norm_epsilon,
    )


@dataclass
class Start:
    """Where a run's training starts: a fresh model, a transfer's clone, or a checkpoint."""

    model: Any
    venv: Any
    warmup_steps: int = 0
    elapsed: float = 0.0
    transfer: dict[str, Any] | None = None  # warm-up, jumpstart and input statistics of a clone
    checkpoint: dict[str, Any] | None = None  # the state of the checkpoint resumed from


@dataclass
class _Run:
    """A run in progress: what its checkpoints hold and its record is built from."""

    spec: RunSpec
    digest: str
    start: Start
    curve: RecordLearningCurve
    stop_at: float
    snapshots: dict[str, str] = field(default_factory=dict)
    diagnostics: list[dict[str, Any]] = field(default_factory=list)
    reject: RejectIfBehindScratch | None = None

    @classmethod
    def begin(cls, spec: RunSpec, tracker: Any) -> _Run:
        """A fresh model, a transfer's clone or a checkpoint, with the curve so far."""
        t0, digest, budget = time.time(), run_hash(spec), spec.budget
        start = _start(spec, digest, tracker)
        thresholds = sorted({*budget.frontier, budget.threshold})
        curve = RecordLearningCurve(budget.success_window, thresholds, t0 - start.elapsed)
        run = cls(spec, digest, start, curve, max(budget.threshold, budget.stop_at or 0.0))
        if start.checkpoint is not None:
            curve.restore(start.checkpoint["curve"])
            run.snapshots.update(start.checkpoint.get("snapshots", {}))
            run.diagnostics.extend(start.checkpoint.get("diagnostics", []))
        return run

    def save_checkpoint(self, model: Any) -> None:
        from skill_builder.rl import checkpoint

        state = {
            "config_hash": self.digest,
            "env_steps": int(model.num_timesteps),
            "warmup_steps": self.start.warmup_steps,
            "transfer": self.start.transfer,
            "elapsed": time.time() - self.curve.start_time,
            "curve": self.curve.state(),
            "snapshots": self.snapshots,
            "rejection": self.reject.rule.summary() if self.reject else None,
            "diagnostics": self.diagnostics,
        }
        checkpoint.save(self.spec.out_dir, model, self.start.venv, state)


def train_run(spec: RunSpec, tracker: Any = None) -> RunRecord:
    """Run PPO on `spec.task` until the success threshold (or rejection, the cap, the budget or
    `pause_at`), then write the record and the curve to `spec.out_dir` and store the skill.

    A checkpoint in `spec.out_dir` (from a killed or paused run with the same settings) is
    resumed: the step count, curve, success window and optimiser continue where they were. Two
    processes never train one run: the second waits for the first and returns its record.
    """
    with run_lock(spec.out_dir):
        done = _finished_meanwhile(spec)
        return done if done is not None else _train(spec, tracker)


def _finished_meanwhile(spec: RunSpec) -> RunRecord | None:
    """The record another process wrote before this one got the run's lock, if it is all `spec`
    asks for (a caller checks for a record first, but another job may finish in between)."""
    if not has_record(spec.out_dir):
        return None
    record = read_record(spec.out_dir)
    check_settings(spec.out_dir, record, run_hash(spec))
    if goes_on(record, spec.pause_at):
        return None  # it stopped short of what is asked: go on from its checkpoint
    log.info("%s: trained by another process meanwhile (%s)", _label(spec), record.outcome)
    return record


def _train(spec: RunSpec, tracker: Any) -> RunRecord:
    import torch as th
    from stable_baselines3.common.callbacks import CallbackList

    th.set_num_threads(spec.ppo.torch_threads)
    run = _Run.begin(spec, tracker)
    callbacks, run.reject = _callbacks(
        spec, run.curve, run.stop_at, run.save_checkpoint, run.snapshots, run.start, tracker
    )
    if spec.diagnostics:  # first: an update's row is in the checkpoint saved at the next rollout's start
        callbacks.insert(0, RecordDiagnostics(run.diagnostics, spec.ppo.clip_obs))
    model = run.start.model
    limit = spec.budget.max_steps if spec.pause_at is None else min(spec.budget.max_steps, spec.pause_at)
    remaining = limit - int(model.num_timesteps)
    if remaining > 0 and not _already_stopped(run.curve, run.stop_at):
        # reset_num_timesteps=False keeps warm-up (and pre-resume) steps on the run's step axis
        model.learn(total_timesteps=remaining, callback=CallbackList(callbacks), reset_num_timesteps=False)
    record = _finish(run)
    log.info(
        "%s %s after %s env steps (cost %s, %.0f s, %.0f steps/s)",
        _label(spec),
        record.outcome,
        f"{record.env_steps:,}",
        record.cost,
        record.wall_time,
        record.steps_per_second,
    )
    return record


def _finish(run: _Run) -> RunRecord:
    """The run's record, skill and files: a paused run keeps its checkpoint instead of a skill."""
    from skill_builder.rl import checkpoint

    spec, model = run.spec, run.start.model
    record = _record(spec, run.start, run.curve, run.reject, run.digest)
    record.snapshots = dict(run.snapshots)
    paused = record.outcome == "budget" and record.env_steps < spec.budget.max_steps
    if paused:
        record.outcome = "paused"
        run.save_checkpoint(model)  # the run goes on from here when asked for more steps
    elif spec.save_skill == "always" or (spec.save_skill == "success" and record.outcome == "success"):
        skill = _save_skill(spec, model, run.start.venv, record.outcome, record.final_success_rate, run.digest)
        record.skill = skill.id
    run.start.venv.close()
    if spec.diagnostics:
        write_atomic(spec.out_dir / "ppo.csv", pd.DataFrame(run.diagnostics).to_csv(index=False))
    write_record(spec.out_dir, record, pd.DataFrame(run.curve.rows))
    if not paused:
        checkpoint.remove(spec.out_dir)
    return record


def run_hash(spec: RunSpec) -> str:
    """The config hash of a run: a transfer's includes the transfer settings."""
    return config_hash(spec.ppo, spec.budget, spec.env, spec.transfer if spec.base != SCRATCH else None)


def _label(spec: RunSpec) -> str:
    return f"[{spec.base}->{spec.task} s{spec.seed}]" if spec.base != SCRATCH else f"[{spec.task} s{spec.seed}]"


def _start(spec: RunSpec, digest: str, tracker: Any) -> Start:
    """Resume the run's checkpoint if it has one with the same settings, else build the model
    (for a transfer: clone the base and warm up the critic)."""
    from skill_builder.rl import checkpoint

    resume = checkpoint.latest(spec.out_dir)
    if resume is not None and resume[1].get("config_hash") != digest:
        log.warning("ignoring checkpoint in %s: made with other settings", spec.out_dir)
        resume = None
    if resume is not None:
        folder, state = resume
        model, venv = _resume(spec, folder, state)
        log.info("resuming %s from its checkpoint at %s env steps", spec.out_dir, f"{model.num_timesteps:,}")
        return Start(model, venv, state["warmup_steps"], state["elapsed"], state.get("transfer"), state)
    if spec.base == SCRATCH:
        venv = make_training_env(spec)
        return Start(build_model(spec.ppo, venv, spec.seed), venv)
    model, venv, info, steps = clone_for_transfer(spec, tracker)
    model.num_timesteps = steps
    return Start(model, venv, steps, 0.0, info)


def clone_for_transfer(spec: RunSpec, tracker: Any = None) -> tuple[Any, Any, dict[str, Any], int]:
    """A transfer's start, without training: the fresh model and env holding the base's clone
    after the value warm-up, what the record keeps of it (jumpstart, inputs, warm-up) and the
    env steps it used."""
    venv = make_training_env(spec)
    ppo = spec.ppo
    if spec.transfer.learning_rate is not None:
        ppo = replace(ppo, learning_rate=spec.transfer.learning_rate)
    model = build_model(ppo, venv, spec.seed)
    info, steps = _clone(spec, model, venv, tracker)
    return model, venv, info, steps


def _clone(spec: RunSpec, model: Any, venv: Any, tracker: Any) -> tuple[dict[str, Any], int]:
    """A transfer's start: the base's actor and statistics, the normaliser variant, the value
    warm-up. Returns what the record keeps of it and the env steps it used."""
    from skill_builder.rl.cloning import adapt_inputs, freeze, near_constant, zero_inputs
    from skill_builder.rl.warmup import collect

    assert spec.base_skill is not None and spec.base_library is not None
    t = spec.transfer
    keep_critic = t.value_init == "base"
    clone_into(spec.base_library, spec.base_skill, model, venv.obs_rms, keep_critic=keep_critic)
    if t.obs_norm != "copy":
        zero_inputs(model.policy, near_constant(venv.obs_rms, t.obs_norm_tol), critic=keep_critic)
    info: dict[str, Any] = {"log_std_mean": float(model.policy.log_std.detach().mean())}
    variant = (t.obs_norm_update, t.obs_norm_tol, t.obs_norm_restart_count, keep_critic)
    if not t.warmup and t.obs_norm == "copy":
        if t.obs_norm_update != "continue":
            adapt_inputs(model.policy, venv, venv.obs_rms.mean[None], "copy", *variant)
        return info, 0
    # The warm-up batch: the clone acts with exactly the base's statistics (no update), so it
    # also measures the jumpstart, and gives the target's statistics for the variants.
    freeze(venv)
    before = _episode_counts(venv)
    batch = collect(model, venv, t.warmup_steps)
    info["jumpstart"] = _jumpstart(venv, before)
    raw = batch.obs.reshape(-1, batch.obs.shape[-1])
    inputs = adapt_inputs(model.policy, venv, raw, t.obs_norm, *variant)
    info["inputs"] = inputs.to_dict()
    if t.warmup:
        info["warmup"] = _warm_up(spec, model, venv, batch)
    _log_clone(spec, info, inputs, int(raw.shape[0]), tracker)
    return info, int(raw.shape[0])


def _warm_up(spec: RunSpec, model: Any, venv: Any, batch: Any) -> dict[str, Any]:
    """Fit the fresh critic to the warm-up batch's returns (see warmup.py); what the record keeps."""
    from skill_builder.rl.warmup import fit_value_function

    # every transfer.warmup_<name> setting but the step count is fit_value_function's <name>
    t = spec.transfer
    fit = {k[len("warmup_") :]: v for k, v in asdict(t).items() if k.startswith("warmup_") and k != "warmup_steps"}
    warm = fit_value_function(model, venv, batch, **fit)
    log.info(
        "%s value warm-up: %d epochs in %.1f s, loss %.4f -> %.4f, explained variance %.3f -> %.3f",
        _label(spec),
        warm.epochs,
        warm.seconds,
        warm.value_loss_before,
        warm.value_loss_after,
        warm.explained_variance_before,
        warm.explained_variance_after,
    )
    return warm.to_dict()


def _log_clone(spec: RunSpec, info: dict[str, Any], inputs: Any, steps: int, tracker: Any) -> None:
    """The clone's jumpstart and inputs in the log, and with the warm-up to the tracker."""
    js = info["jumpstart"]
    log.info(
        "%s jumpstart: success %.2f, return %.1f over %d episodes; inputs %s: %d near-constant, clip %.3f -> %.3f",
        _label(spec),
        js["success_rate"],
        js["mean_return"],
        js["episodes"],
        spec.transfer.obs_norm,
        inputs.near_constant,
        inputs.clip_fraction_copied,
        inputs.clip_fraction,
    )
    if tracker is not None:
        flat = {f"jumpstart/{k}": v for k, v in js.items()}
        flat.update({f"inputs/{k}": v for k, v in inputs.to_dict().items() if not isinstance(v, str)})
        flat.update({f"warmup/{k}": v for k, v in info.get("warmup", {}).items()})
        tracker.log(flat, step=steps)


def _episode_counts(venv: Any) -> list[int]:
    return [len(s) for s in venv.get_attr("episode_successes")]


def _jumpstart(venv: Any, before: list[int]) -> dict[str, Any]:
    """Success rate and mean return of the episodes finished since `before` (the clone's own,
    before any policy update)."""
    successes = [s[n:] for s, n in zip(venv.get_attr("episode_successes"), before, strict=True)]
    returns = [r[n:] for r, n in zip(venv.env_method("get_episode_rewards"), before, strict=True)]
    flat_s = [float(x) for s in successes for x in s]
    flat_r = [float(x) for r in returns for x in r]
    return {
        "episodes": len(flat_s),
        "success_rate": float(np.mean(flat_s)) if flat_s else float("nan"),
        "mean_return": float(np.mean(flat_r)) if flat_r else float("nan"),
    }


def _callbacks(
    spec: RunSpec,
    curve: RecordLearningCurve,
    stop_at: float,
    save_checkpoint: Any,
    snapshots: dict[str, str],
    start: Start,
    tracker: Any,
) -> tuple[list[Any], RejectIfBehindScratch | None]:
    """The run's callbacks; the rejection callback (transfers only) is also returned."""
    budget = spec.budget
    callbacks = [
        curve,
        StopTrainingOnSuccessRate(curve, stop_at),
        LogProgress(curve, _label(spec), budget.max_steps, spec.progress_every),
        SaveCheckpoint(budget.checkpoint_every, save_checkpoint),
    ]
    if spec.base == SCRATCH and spec.save_skill != "never":

        def snapshot(threshold: float, model: Any) -> None:
            if at_least(threshold, stop_at):
                return  # the run stops here: its final skill is this snapshot
            skill = _save_skill(spec, model, start.venv, "snapshot", curve.success_rate, run_hash(spec), threshold)
            snapshots[f"{threshold:g}"] = skill.id

        callbacks.append(SaveSnapshots(curve, snapshot, skip=set(snapshots)))
    reject = None
    rule = _rejection_rule(spec)
    if rule is not None:
        if start.checkpoint is not None and start.checkpoint.get("rejection"):
            rule.restore(start.checkpoint["rejection"], curve.rows)
        reject = RejectIfBehindScratch(curve, rule)
        callbacks.append(reject)
    if spec.ppo.log_std_min is not None or spec.ppo.log_std_max is not None:
        callbacks.append(ClampLogStd(spec.ppo.log_std_min, spec.ppo.log_std_max))
    if spec.cap_steps is not None:
        callbacks.append(StopAtCap(curve, spec.cap_steps, budget.threshold))
    if spec.stop_cap is not None:
        callbacks.append(StopAtCap(curve, spec.stop_cap, stop_at))
    if tracker is not None:
        callbacks.append(LogToTracker(curve, tracker))
        callbacks.append(LogPPODiagnostics(tracker))
    return callbacks, reject


def _rejection_rule(spec: RunSpec) -> Rule | None:
    """The transfer's rejection rule (`transfer.rejection_rule`); None for a scratch run or with
    rejection off. A transfer with rejection on needs the target's scratch records."""
    tr, budget = spec.transfer, spec.budget
    if spec.base == SCRATCH or not tr.rejection:
        return None
    if (spec.scratch_seeds if tr.rejection_rule == "expected" else spec.scratch_reference) is None:
        raise UserError(
            f"transfer {spec.base} -> {spec.task} has rejection on but no scratch records of its target "
            "to compare with; train them first, or set transfer.rejection=false"
        )
    offset, window = budget.rejection_offset, budget.success_window
    reference, seeds = spec.scratch_reference, spec.scratch_seeds
    return make_rule(tr.rejection_rule, reference, seeds, offset, window, tr.rejection_margin, tr.rejection_patience)


def _record(
    spec: RunSpec, start: Start, curve: RecordLearningCurve, reject: RejectIfBehindScratch | None, digest: str
) -> RunRecord:
    """The run's record from its curve and how it stopped."""
    budget = spec.budget
    env_steps = int(start.model.num_timesteps)
    wall = time.time() - curve.start_time
    cost = curve.reached.get(float(budget.threshold))
    if cost is not None:
        outcome = "success"
    elif reject is not None and reject.rule.rejected_at is not None:
        outcome = "rejected"
    elif spec.cap_steps is not None and spec.cap_steps <= env_steps < budget.max_steps:
        outcome = "capped"
    else:
        outcome = "budget"
    info = start.transfer or {}
    first = next((r for r in curve.rows if r["window_full"]), None)
    collapsed = None
    if spec.base != SCRATCH and first is not None and spec.random_return is not None:
        collapsed = bool(first["mean_return"] < spec.random_return)
    return RunRecord(
        task=spec.task,
        base=spec.base,
        seed=spec.seed,
        outcome=outcome,
        cost=cost if outcome == "success" else None,
        env_steps=env_steps,
        threshold=budget.threshold,
        threshold_steps={f"{t:g}": s for t, s in curve.reached.items()},
        final_success_rate=curve.success_rate if curve.successes else None,
        rejected_at=reject.rule.rejected_at if reject else None,
        rejection=reject.rule.summary() if reject else None,
        warmup_steps=start.warmup_steps,
        warmup=info.get("warmup"),
        jumpstart={**info.get("jumpstart", {}), "log_std_mean": info.get("log_std_mean")} if info else None,
        inputs=info.get("inputs"),
        first_window_return=first["mean_return"] if first else None,
        random_return=spec.random_return,
        collapsed=collapsed,
        cap_steps=spec.cap_steps,
        stop_cap=spec.stop_cap,
        base_seed=spec.base_seed,
        wall_time=wall,
        steps_per_second=env_steps / max(wall, 1e-9),
        machine=machine_type(),
        base_skill=spec.base_skill.id if spec.base_skill else None,
        config_hash=digest,
        config=spec.config,
    )


def _save_skill(
    spec: RunSpec,
    model: Any,
    venv: Any,
    outcome: str,
    success_rate: float | None,
    digest: str,
    threshold: float | None = None,
) -> Skill:
    meta = {
        "task": spec.task,
        "base": spec.base,
        "base_skill": spec.base_skill.id if spec.base_skill else None,
        "seed": spec.seed,
        "env_steps": int(model.num_timesteps),
        "success_rate": success_rate,
        "outcome": outcome,
        "config_hash": digest,
    }
    if threshold is not None:
        meta["snapshot_threshold"] = float(threshold)
    return spec.library.save(model, venv.obs_rms, meta)


def _already_stopped(curve: Any, stop_at: float) -> bool:
    """A resumed run whose curve already reached the stopping success rate."""
    return curve.window_full and at_least(curve.success_rate, stop_at) and bool(curve.rows)


def _resume(spec: RunSpec, folder: Path, state: dict[str, Any]) -> tuple[Any, Any]:
    """The model and normalised env of a checkpoint; envs get fresh seeds derived from the
    seed and the step count, so a resumed run does not replay the episodes it already saw."""
    from stable_baselines3.common.vec_env import VecNormalize

    from skill_builder.env.meta_world import make_vec_env
    from skill_builder.rl.checkpoint import restore_rng
    from skill_builder.rl.ppo import LeanPPO

    steps = int(state["env_steps"])
    seed = int(np.random.SeedSequence([spec.seed, steps]).generate_state(1)[0] % (2**31))
    raw = make_vec_env(spec.task, seed, spec.ppo.n_envs, spec.ppo.vec_env, spec.env.goal_seed, spec.env.goal_index)
    venv = VecNormalize.load(str(folder / "vecnormalize.pkl"), raw)
    venv.training = True
    model = LeanPPO.load(folder / "model.zip", env=venv, device="cpu")
    restore_rng(state["rng"])
    return model, venv
