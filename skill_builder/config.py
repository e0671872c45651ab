"""Structured-config schemas for every Hydra group, registered in the ConfigStore.

Each group's YAML files in `conf/` extend these schemas, so an unknown key, a value of the
wrong type or a choice outside its enum (Mode, Rule, ...) is an error at composition time,
never a silent default. The checks of one value alone (ranges, positivity, the choices of the
hashed groups) sit on the fields (`checked`), run by `check_values`; validate.py holds the
checks that need several keys.
"""

from __future__ import annotations

import typing
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields, is_dataclass
from enum import StrEnum, auto
from pathlib import Path
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, OmegaConf

from skill_builder.errors import UserError

# Choices in the hashed groups (ppo, budget, env, transfer) stay plain strings checked against
# these tuples, so what rl.training.config_hash is computed from stays exactly what it was.
OBS_NORM = ("copy", "preserve", "retarget")  # the normaliser at the clone (see cloning.py)
OBS_NORM_UPDATE = ("continue", "freeze", "restart")  # how it moves during fine-tuning
REJECTION_RULES = ("paper", "expected")

CONF_DIR = Path(__file__).resolve().parent / "conf"  # the Hydra config groups, shipped in the package


def _project_root() -> Path:
    """A source checkout (pyproject.toml beside the package), else the working directory at start:
    the default home of `outputs/` (an installed package never writes into site-packages)."""
    checkout = Path(__file__).resolve().parents[1]
    return checkout if (checkout / "pyproject.toml").exists() else Path.cwd().resolve()


PROJECT_ROOT = _project_root()


# The allowed values of the other choices: Hydra refuses any other value at composition, naming
# these. Each member's name is its value (OmegaConf matches a value to a member by name).
class Mode(StrEnum):
    """What a run does: one conf/mode/<name>.yaml and one app.MODES entry each."""

    train = auto()
    transfer = auto()
    matrix = auto()
    plan = auto()
    continual = auto()
    report = auto()


class Rule(StrEnum):
    """Curriculum rules (plan/curriculum.py), one conf/curriculum/<name>.yaml each."""

    optimal = auto()
    pessimal = auto()
    random = auto()
    random_informed = auto()
    scratch = auto()
    online = auto()  # no matrix: probe, race and keep the winner task by task (learn/online.py)


class CostModel(StrEnum):
    """Edge weights (plan/costs.py): failures priced | the mean over successes."""

    expected = auto()
    paper = auto()


class Planner(StrEnum):
    """How `optimal` picks its first tree (see CurriculumConfig.planner)."""

    edmonds = auto()
    simulated = auto()


class MatrixSchedule(StrEnum):
    """How a missing matrix is measured (see Config.matrix_schedule)."""

    auto = "auto"  # a value, not enum.auto(): the member's name would shadow it below
    full = "full"
    race = "race"

    def for_rule(self, rule: str) -> MatrixSchedule:
        """The schedule a rule runs under: `auto` is the race for `optimal` (it measures what the
        optimal tree needs) and the full matrix for the rules that need every edge."""
        if self is not MatrixSchedule.auto:
            return self
        return MatrixSchedule.race if rule == "optimal" else MatrixSchedule.full


class ExtraSeeds(StrEnum):
    """Where the race's other seeds go (see RaceConfig.extra_seeds)."""

    tree = auto()
    posterior = auto()


class LoggerBackend(StrEnum):
    wandb = auto()
    none = auto()


class LoggerMode(StrEnum):
    offline = auto()
    online = auto()
    disabled = auto()


def values(choice: type[StrEnum]) -> tuple[str, ...]:
    """The allowed values of `choice` as plain strings, in declaration order."""
    return tuple(member.value for member in choice)


RULES = values(Rule)
COST_MODELS = values(CostModel)


@dataclass(frozen=True)
class Check:
    """A rule on one key's value: `ok(value)`, else the one-line message `says` (with {key} and
    {value} filled in). A null value passes: the schema's type says whether null is allowed."""

    ok: Callable[[Any], bool]
    says: str

    def problem(self, key: str, value: Any) -> str | None:
        return None if value is None or self.ok(value) else self.says.format(key=key, value=value)


@dataclass(frozen=True)
class Each:
    """`check` on every item of a list value, naming the first bad one as key[i]."""

    check: Check

    def problem(self, key: str, value: Any) -> str | None:
        return next((p for i, v in enumerate(value) if (p := self.check.problem(f"{key}[{i}]", v))), None)


@dataclass(frozen=True)
class Distinct:
    """No item of a list value twice."""

    def problem(self, key: str, value: Any) -> str | None:
        items = list(value)
        twice = sorted({str(v) for v in items if items.count(v) > 1})
        return f"{key}={items} has duplicates: {', '.join(twice)}; give each once" if twice else None


def positive(what: str = "positive") -> Check:
    return Check(lambda v: v > 0, f"{{key}}={{value}} must be {what}")


def at_least(lo: float, why: str = "") -> Check:
    return Check(lambda v: v >= lo, f"{{key}}={{value}} must be >= {lo}{why}")


def within(lo: float, hi: float, ends: str = "[]", why: str = "") -> Check:
    """lo..hi, each end closed ([ or ]) or open (( or ))."""

    def ok(v: float) -> bool:
        return (lo <= v if ends[0] == "[" else lo < v) and (v <= hi if ends[1] == "]" else v < hi)

    return Check(ok, f"{{key}}={{value}} is outside {ends[0]}{lo}, {hi}{ends[1]}{why}")


def one_of(allowed: Sequence[str]) -> Check:
    return Check(lambda v: v in allowed, f"{{key}} '{{value}}'; allowed: {', '.join(allowed)}")


NON_EMPTY = Check(lambda v: len(v) > 0, "{key} is empty; give at least one")
LAYER_SIZES = Each(positive("a positive layer size"))


def checks(*rules: Check | Each | Distinct) -> dict[str, Any]:
    """A schema field's metadata: the checks of its value alone (check_values runs them)."""
    return {"checks": rules}


def checked(default: Any, *rules: Check | Each | Distinct) -> Any:
    """A schema field with an immutable default and its checks (a list field: `field(...)`)."""
    return field(default=default, metadata=checks(*rules))


@dataclass
class TaskSetConfig:
    name: str = MISSING
    # the names are checked against MT10 in validate.py (the task list lives in env/, a layer up)
    tasks: list[str] = field(default=MISSING, metadata=checks(NON_EMPTY, Distinct()))


@dataclass
class PPOConfig:
    policy_net: list[int] = field(default_factory=lambda: [128, 128], metadata=checks(LAYER_SIZES))
    value_net: list[int] = field(default_factory=lambda: [128, 128], metadata=checks(LAYER_SIZES))
    activation: str = checked("tanh", one_of(("tanh", "relu")))
    n_envs: int = checked(4, positive())
    vec_env: str = checked("dummy", one_of(("dummy", "subproc")))
    n_steps: int = checked(250, positive())
    batch_size: int = checked(250, positive())
    n_epochs: int = checked(10, positive())
    learning_rate: float = checked(1e-3, positive())
    gamma: float = checked(0.99, within(0, 1, "(]"))
    gae_lambda: float = checked(0.95, within(0, 1))
    clip_range: float = checked(0.2, positive())
    ent_coef: float = checked(0.0, at_least(0))
    vf_coef: float = checked(0.5, at_least(0))
    max_grad_norm: float = checked(0.5, positive())
    log_std_init: float = 0.0
    normalize_obs: bool = True
    normalize_reward: bool = True
    clip_obs: float = checked(10.0, positive())
    torch_threads: int = checked(1, positive())
    # Bounds on the policy's log-std, enforced before every rollout (null: none). garage's
    # Meta-World PPO bounds the std to [0.5, 1.5]: log_std_min=-0.693, log_std_max=0.405.
    log_std_min: float | None = None
    log_std_max: float | None = None
    # VecNormalize divides by sqrt(var + obs_norm_epsilon): 1e-2 floors every feature's std at 0.1
    # (raw Meta-World observations lie in [-1, 1]), so a feature that never moved early in training
    # does not jump to the clip the first time it moves (experiments/diagnose_env.py at commit 3f123c3, check 5).
    obs_norm_epsilon: float = checked(1e-8, positive())


# PPO fields added after records were made: left out of the config hash at these values, so
# every earlier record keeps its hash (see rl.training.config_hash).
HASH_NEUTRAL_PPO: dict[str, Any] = {"log_std_min": None, "log_std_max": None, "obs_norm_epsilon": 1e-8}
HASH_NEUTRAL_TRANSFER: dict[str, Any] = {"rejection_rule": "paper"}


@dataclass
class BudgetConfig:
    name: str = MISSING
    threshold: float = checked(0.9, within(0, 1, "(]"))
    max_steps: int = checked(12_000_000, positive("a positive number of env steps"))
    success_window: int = checked(40, positive("a positive episode count"))
    rejection_offset: int = checked(1_200_000, at_least(0))  # and below max_steps (validate.py)
    # Keep training past `threshold` until this success rate, so one run also records the
    # steps to higher thresholds (the frontier). null = stop at `threshold`.
    stop_at: float | None = None
    frontier: list[float] = field(
        default_factory=lambda: [0.8, 0.85, 0.9, 0.95], metadata=checks(Each(within(0, 1, "(]")))
    )
    checkpoint_every: int = checked(100_000, positive())


@dataclass
class TransferConfig:
    warmup: bool = True
    warmup_steps: int = checked(4000, positive())
    warmup_max_epochs: int = checked(500, positive())
    warmup_tol: float = checked(1e-3, at_least(0, " (a relative improvement)"))
    warmup_patience: int = checked(50, at_least(1))
    warmup_lr: float = checked(1e-2, positive())
    warmup_batch_size: int = checked(0, at_least(0, " (0: the whole batch in one step)"))  # 0: full-batch steps
    value_init: str = checked("fresh", one_of(("fresh", "base")))
    rejection: bool = True
    base_seed: int | None = None  # seed of the base skill to clone; null = the run's seed
    # The observation normaliser at the clone: copy | preserve | retarget (docs/method.md, The pieces).
    obs_norm: str = checked("preserve", one_of(OBS_NORM))
    # a feature whose data std on the base is below this is "near-constant"
    obs_norm_tol: float = checked(1e-6, at_least(0, " (a std)"))
    # How the normaliser moves during fine-tuning: continue | freeze | restart.
    obs_norm_update: str = checked("continue", one_of(OBS_NORM_UPDATE))
    # with `restart`: the base statistics weigh as this many steps
    obs_norm_restart_count: int = checked(4000, positive("a positive step count"))
    # a transfer's own PPO learning rate; null = ppo.learning_rate
    learning_rate: float | None = checked(None, positive("positive or null"))
    # Which rule rejects (rl/rejection.py): paper (below (1 - margin) x the scratch reference,
    # `offset` steps earlier) | expected (the expected remaining steps above the scratch cost);
    # either for `patience` consecutive checks. `expected` is the default: on the committed curves
    # recorded without rejection it paid fewer env steps (tools/replay_rejection.py).
    rejection_rule: str = checked("expected", one_of(REJECTION_RULES))
    rejection_margin: float = checked(0.05, within(0, 1, "[)"))
    rejection_patience: int = checked(2, at_least(1))
    allow_failed_base: bool = False  # clone a base skill that never reached the threshold
    # none | scratch: stop a transfer once it spent cap_factor x the target's scratch cost
    cap: str = checked("none", one_of(("none", "scratch")))
    cap_factor: float = checked(1.0, at_least(1, " (below 1 the cap can change the optimum)"))
    # Share of the warm-up batch's episodes held out of the critic fit, for its early stopping
    # and the held-out explained variance in the record (split by episode, never by step).
    warmup_holdout: float = checked(0.25, within(0, 1, "[)"))


class OnlineOrder(StrEnum):
    """Which task `curriculum=online` learns next (plan/online.py next_task)."""

    given = auto()  # the task set's order
    least_known = auto()  # the one whose best probe among the held skills is lowest


@dataclass
class OnlineConfig:
    """How `curriculum=online` learns (plan/online.py; chosen by tools/replay_online.py)."""

    # held skills raced beside the scratch arm, best probes first, if their probe's success
    # rate is above min_probe (-1: whatever their probe)
    candidates: int = checked(1, at_least(0))
    min_probe: float = checked(0.0, within(-1, 1, "[)"))
    # the rungs: at first_rung env steps, and every factor times further on, the worse half of the
    # candidates stops, and every candidate behind the scratch arm; a winner's runner-ups go on to
    # (1 + margin) x its steps to the threshold
    first_rung: int = checked(25_000, positive("a positive step count"))
    factor: float = checked(2.0, Check(lambda v: v > 1, "{key}={value} must be > 1 (the rungs grow geometrically)"))
    margin: float = checked(0.0, at_least(0, " (the winner runs to its own cost)"))
    order: OnlineOrder = OnlineOrder.given


@dataclass
class CurriculumConfig:
    rule: Rule = Rule.optimal
    seed: int | None = None  # for `random` and `random_informed`; null = the run's seed
    # Edge weights: expected (failures priced, several seeds per edge) | paper (mean over successes).
    cost_model: CostModel = CostModel.expected
    # The predictive distribution of a plan's total (plan/predict.py): simulated continual runs
    # (0: none), each edge's success probability with a Beta prior pooled over the store's
    # transfers and worth `prior_strength` attempts.
    draws: int = checked(1000, at_least(0, " (0: no prediction)"))
    prior_strength: float = checked(2.0, at_least(0, " (a weight in attempts)"))
    # How `optimal` picks its first tree: edmonds (the arborescence of the point-estimate weights)
    # | simulated (the candidate tree the simulated learner pays least on, plan.predict.Model.cheapest;
    # re-plans after a rejection stay Edmonds's, as the simulation assumes)
    planner: Planner = Planner.edmonds
    online: OnlineConfig = field(default_factory=OnlineConfig)  # rule=online's settings


@dataclass
class RaceConfig:
    """How `matrix_schedule=race` measures (learn/race.py; chosen by tools/replay_schedule.py)."""

    # the runner-ups go on to (1 + margin) x the winner's steps to the threshold
    margin: float = checked(0.5, at_least(0, " (the winner runs to its own cost)"))
    # successive halving: at this many env steps, and every `factor` times further on, the worse
    # half of the arms still running stops; the rungs are also where the race looks for a winner
    first_rung: int = checked(25_000, positive("a positive step count"))
    # the first rung of each target's race at this share of the target's scratch cost instead
    # (the censored mean over its scratch runs; in whole rollouts): tasks whose scratch costs
    # differ tenfold, as MT10's do, are raced at comparable points of their learning (null: off)
    first_rung_share: float | None = checked(None, within(0, 1, "(]", " or null (off)"))
    factor: float = checked(2.0, Check(lambda v: v > 1, "{key}={value} must be > 1 (the rungs grow geometrically)"))
    vs_scratch: bool = True  # an arm below the target's scratch curve at a rung stops too
    # seeds raced at first; an edge's other seeds are measured once the tree needs it
    first_seeds: int = checked(1, at_least(1))
    # where the other seeds go: tree (every seed of each edge the tree stands on) | posterior (up to
    # `jobs` runs at a time, each where its outcome drawn from the edges' posteriors is expected to
    # lower the plan's total by min_gain or more, until extra_steps env steps are spent; SeedRule)
    extra_seeds: ExtraSeeds = ExtraSeeds.posterior
    min_gain: float = checked(0.01, at_least(0, " (a share of the plan's total)"))
    extra_steps: int | None = checked(None, at_least(0, " or null (no limit)"))


@dataclass
class LoggerConfig:
    backend: LoggerBackend = LoggerBackend.wandb
    mode: LoggerMode = LoggerMode.offline
    project: str = "skill-builder"
    entity: str | None = None
    group: str | None = None
    log_every: int = 20_000  # env steps between progress lines
    # seconds wandb.init may take before the run goes on untracked
    init_timeout: float = checked(60.0, positive("positive seconds"))


@dataclass
class EvalConfig:
    episodes: int = 20  # episodes per skill when re-evaluating stored skills (forgetting)
    deterministic: bool = False


@dataclass
class ModeConfig:
    name: Mode = Mode.continual


@dataclass
class EnvConfig:
    goal_seed: int = 0  # which 50 goal variations (metaworld.MT1 seed)
    # freeze one goal; null = resample on every reset
    goal_index: int | None = checked(None, within(0, 50, "[)", " (or null)"))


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
    seed: int = checked(0, at_least(0))
    outputs: str = "${sb_root:}/outputs"
    store: str = "${outputs}/store"
    matrix: str | None = None  # a costs.csv for planning; null = build it from the store
    report_dir: str | None = None  # where mode=report writes; null = <store>/report
    report_after: bool = True  # a continual run rebuilds the store's report when it ends
    # The initial skill library M_0 of a continual run: a skill-library folder, a store or a
    # continual run folder; its skills that reached the threshold are learned tasks at step 0.
    library: str | None = checked(
        None, Check(lambda v: str(v).strip() != "", "library= is empty; give a skill-library folder, a store or null")
    )
    library_strict: bool = True  # false: skip a library skill that cannot be used, with a warning
    # seeds of the runs a missing matrix needs: transfer seed k clones the seed-k scratch skill, so
    # an edge can be measured from several base skills (one seed per edge overfits the plan); two,
    # so the demo's scratch runs fit its few minutes (the studies set their own, docs/demo.md)
    matrix_seeds: list[int] = field(
        default_factory=lambda: [0, 1], metadata=checks(NON_EMPTY, Distinct(), Each(at_least(0)))
    )
    # how a missing matrix is measured: full (every ordered pair, every seed) | race (only what
    # the optimal curriculum needs: a race per target; `race.*`) | auto (the race for optimal,
    # the full matrix for the rules that need every edge)
    matrix_schedule: MatrixSchedule = MatrixSchedule.auto
    race: RaceConfig = field(default_factory=RaceConfig)
    force: bool = False
    jobs: int = checked(1, at_least(1))  # parallel processes for the scratch and transfer runs a missing matrix needs


def check_values(cfg: Any, schema: type = Config, prefix: str = "") -> None:
    """Raise a one-line UserError for the first value of `cfg` that a check of its schema field
    refuses (the fields' `checks` metadata, group by group in schema order)."""
    hints = typing.get_type_hints(schema)
    for f in fields(schema):
        key = prefix + f.name
        if is_dataclass(hints[f.name]):
            check_values(cfg[f.name], hints[f.name], key + ".")
        for rule in f.metadata.get("checks", ()):
            problem = rule.problem(key, cfg[f.name])
            if problem:
                raise UserError(problem)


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
    # enum_to_str: a choice becomes its member's name, which is its value (see Mode)
    return OmegaConf.to_container(cfg, resolve=True, throw_on_missing=False, enum_to_str=True)  # type: ignore[return-value]
