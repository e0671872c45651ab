"""Structured-config schemas for every Hydra group, registered in the ConfigStore.

Each group's YAML files in `conf/` extend these schemas, so an unknown key or a value of
the wrong type is an error at composition time, never a silent default.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, OmegaConf

OBS_NORM = ("copy", "preserve", "retarget")  # the normaliser at the clone (see cloning.py)
OBS_NORM_UPDATE = ("continue", "freeze", "restart")  # how it moves during fine-tuning

CONF_DIR = Path(__file__).resolve().parent / "conf"  # the Hydra config groups, shipped in the package


def _project_root() -> Path:
    """A source checkout (pyproject.toml beside the package), else the working directory at start:
    the default home of `outputs/` (an installed package never writes into site-packages)."""
    checkout = Path(__file__).resolve().parents[1]
    return checkout if (checkout / "pyproject.toml").exists() else Path.cwd().resolve()


PROJECT_ROOT = _project_root()
MODES = ("train", "transfer", "matrix", "plan", "continual", "report")


@dataclass
class TaskSetConfig:
    name: str = MISSING
    tasks: list[str] = MISSING


@dataclass
class PPOConfig:
    policy_net: list[int] = field(default_factory=lambda: [128, 128])
    value_net: list[int] = field(default_factory=lambda: [128, 128])
    activation: str = "tanh"
    n_envs: int = 4
    vec_env: str = "dummy"
    n_steps: int = 250
    batch_size: int = 250
    n_epochs: int = 10
    learning_rate: float = 1e-3
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    log_std_init: float = 0.0
    normalize_obs: bool = True
    normalize_reward: bool = True
    clip_obs: float = 10.0
    torch_threads: int = 1
    # Bounds on the policy's log-std, enforced before every rollout (null: none). garage's
    # Meta-World PPO bounds the std to [0.5, 1.5]: log_std_min=-0.693, log_std_max=0.405.
    log_std_min: float | None = None
    log_std_max: float | None = None
    # VecNormalize divides by sqrt(var + obs_norm_epsilon): 1e-2 floors every feature's std at 0.1
    # (raw Meta-World observations lie in [-1, 1]), so a feature that never moved early in training
    # does not jump to the clip the first time it moves (experiments/diagnose_env.py, check 5).
    obs_norm_epsilon: float = 1e-8


# PPO fields added after records were made: left out of the config hash at these values, so
# every earlier record keeps its hash (see rl.training.config_hash).
HASH_NEUTRAL_PPO: dict[str, Any] = {"log_std_min": None, "log_std_max": None, "obs_norm_epsilon": 1e-8}
HASH_NEUTRAL_TRANSFER: dict[str, Any] = {"rejection_rule": "paper"}
REJECTION_RULES = ("paper", "expected")
MATRIX_SCHEDULES = ("full", "race")
EXTRA_SEEDS = ("tree", "posterior")


@dataclass
class BudgetConfig:
    name: str = MISSING
    threshold: float = 0.9
    max_steps: int = 12_000_000
    success_window: int = 40
    rejection_offset: int = 1_200_000
    # Keep training past `threshold` until this success rate, so one run also records the
    # steps to higher thresholds (the frontier). null = stop at `threshold`.
    stop_at: float | None = None
    frontier: list[float] = field(default_factory=lambda: [0.8, 0.85, 0.9, 0.95])
    checkpoint_every: int = 100_000


@dataclass
class TransferConfig:
    warmup: bool = True
    warmup_steps: int = 4000
    warmup_max_epochs: int = 500
    warmup_tol: float = 1e-3
    warmup_patience: int = 50
    warmup_lr: float = 1e-2
    warmup_batch_size: int = 0  # 0: full-batch steps
    value_init: str = "fresh"  # fresh | base
    rejection: bool = True
    base_seed: int | None = None  # seed of the base skill to clone; null = the run's seed
    # The observation normaliser at the clone: copy | preserve | retarget (docs/method.md, The pieces).
    obs_norm: str = "preserve"
    obs_norm_tol: float = 1e-6  # a feature whose data std on the base is below this is "near-constant"
    # How the normaliser moves during fine-tuning: continue | freeze | restart.
    obs_norm_update: str = "continue"
    obs_norm_restart_count: int = 4000  # with `restart`: the base statistics weigh as this many steps
    learning_rate: float | None = None  # a transfer's own PPO learning rate; null = ppo.learning_rate
    # Which rule rejects (rl/rejection.py): paper (below (1 - margin) x the scratch reference,
    # `offset` steps earlier) | expected (the expected remaining steps above the scratch cost);
    # either for `patience` consecutive checks. `expected` is the default: on the committed curves
    # recorded without rejection it paid fewer env steps (experiments/replay_rejection.py).
    rejection_rule: str = "expected"
    rejection_margin: float = 0.05
    rejection_patience: int = 2
    allow_failed_base: bool = False  # clone a base skill that never reached the threshold
    cap: str = "none"  # none | scratch: stop a transfer once it spent cap_factor x the target's scratch cost
    cap_factor: float = 1.0
    # Share of the warm-up batch's episodes held out of the critic fit, for its early stopping
    # and the held-out explained variance in the record (split by episode, never by step).
    warmup_holdout: float = 0.25


@dataclass
class CurriculumConfig:
    rule: str = "optimal"
    seed: int | None = None  # for `random` and `random_informed`; null = the run's seed
    # Edge weights: expected (failures priced, several seeds per edge) | paper (mean over successes).
    cost_model: str = "expected"
    # The predictive distribution of a plan's total (plan/predict.py): simulated continual runs
    # (0: none), each edge's success probability with a Beta prior pooled over the store's
    # transfers and worth `prior_strength` attempts.
    draws: int = 1000
    prior_strength: float = 2.0
    # How `optimal` picks its first tree: edmonds (the arborescence of the point-estimate weights)
    # | simulated (the candidate tree the simulated learner pays least on, plan.predict.Model.cheapest;
    # re-plans after a rejection stay Edmonds's, as the simulation assumes)
    planner: str = "edmonds"


@dataclass
class RaceConfig:
    """How `matrix_schedule=race` measures (learn/race.py; chosen by experiments/replay_schedule.py)."""

    # the runner-ups go on to (1 + margin) x the winner's steps to the threshold
    margin: float = 0.5
    # successive halving: at this many env steps, and every `factor` times further on, the worse
    # half of the arms still running stops; the rungs are also where the race looks for a winner
    first_rung: int = 25_000
    factor: float = 2.0
    vs_scratch: bool = True  # an arm below the target's scratch curve at a rung stops too
    first_seeds: int = 1  # seeds raced at first; an edge's other seeds are measured once the tree needs it
    # where the other seeds go: tree (every seed of each edge the tree stands on) | posterior (up to
    # `jobs` runs at a time, each where its outcome drawn from the edges' posteriors is expected to
    # lower the plan's total by min_gain or more, until extra_steps env steps are spent; SeedRule)
    extra_seeds: str = "posterior"
    min_gain: float = 0.01
    extra_steps: int | None = None


@dataclass
class LoggerConfig:
    backend: str = "wandb"  # wandb | none
    mode: str = "offline"  # offline | online | disabled
    project: str = "skill-builder"
    entity: str | None = None
    group: str | None = None
    log_every: int = 20_000  # env steps between progress lines
    init_timeout: float = 60.0  # seconds wandb.init may take before the run goes on untracked


@dataclass
class EvalConfig:
    episodes: int = 20  # episodes per skill when re-evaluating stored skills (forgetting)
    deterministic: bool = False


@dataclass
class ModeConfig:
    name: str = "continual"


@dataclass
class EnvConfig:
    goal_seed: int = 0  # which 50 goal variations (metaworld.MT1 seed)
    goal_index: int | None = None  # freeze one goal; null = resample on every reset


@dataclass
class Config:
    mode: ModeConfig = field(default_factory=ModeConfig)
    task_set: TaskSetConfig = field(default_factory=TaskSetConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    budget: BudgetConfig = field(default_factory=BudgetConfig)
    transfer: TransferConfig = field(default_factory=TransferConfig)
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    evaluation: EvalConfig = field(default_factory=EvalConfig)
    task: str | None = None
    base: str = "scratch"
    target: str | None = None
    seed: int = 0
    outputs: str = "${sb_root:}/outputs"
    store: str = "${outputs}/store"
    matrix: str | None = None  # a costs.csv for planning; null = build it from the store
    report_dir: str | None = None  # where mode=report writes; null = <store>/report
    report_after: bool = True  # a continual run rebuilds the store's report when it ends
    # The initial skill library M_0 of a continual run: a skill-library folder, a store or a
    # continual run folder; its skills that reached the threshold are learned tasks at step 0.
    library: str | None = None
    library_strict: bool = True  # false: skip a library skill that cannot be used, with a warning
    # seeds of the runs a missing matrix needs: transfer seed k clones the seed-k scratch skill, so
    # every edge is measured from several base skills (one seed per edge overfits the plan)
    matrix_seeds: list[int] = field(default_factory=lambda: [0, 1, 2])
    # how a missing matrix is measured: full (every ordered pair, every seed) | race (only what
    # the optimal curriculum needs: a race per target; `race.*`)
    matrix_schedule: str = "full"
    race: RaceConfig = field(default_factory=RaceConfig)
    force: bool = False
    jobs: int = 1  # parallel processes for the scratch and transfer runs a missing matrix needs


def register() -> None:
    """Register the config schema (idempotent) and the `sb_root` resolver. The top-level schema
    types every group (`Config.ppo` is a PPOConfig, ...), so a group's YAML needs no schema of
    its own and `--help` lists only the real presets."""
    if not OmegaConf.has_resolver("sb_root"):
        OmegaConf.register_new_resolver("sb_root", lambda: str(PROJECT_ROOT))
    if not OmegaConf.has_resolver("sb_join"):
        OmegaConf.register_new_resolver("sb_join", lambda items: ",".join(str(i) for i in items))
    cs = ConfigStore.instance()
    cs.store(name="config_schema", node=Config)


def compose_config(overrides: list[str] | tuple[str, ...] = ()) -> Any:
    """The config `python -m skill_builder OVERRIDES` composes, outside the app (for scripts)."""
    from hydra import compose, initialize_config_dir

    register()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def to_container(cfg: Any) -> dict[str, Any]:
    """The resolved config as plain Python containers (for JSON, wandb and subprocesses)."""
    return OmegaConf.to_container(cfg, resolve=True, throw_on_missing=False)  # type: ignore[return-value]
