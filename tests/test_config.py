"""Every config composes; the schema rejects unknown keys, wrong types and values outside its checks."""

from __future__ import annotations

import json

import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf

from skill_builder.config import (
    CONF_DIR,
    PROJECT_ROOT,
    RULES,
    CostModel,
    ExtraSeeds,
    LoggerBackend,
    LoggerMode,
    MatrixSchedule,
    Mode,
    Planner,
    Rule,
    check_values,
    register,
    to_container,
    values,
)
from skill_builder.env.tasks import MT10
from skill_builder.errors import UserError
from skill_builder.validate import validate

register()
CONF = CONF_DIR
GROUPS = [d.name for d in CONF.iterdir() if d.is_dir() and any(d.glob("*.yaml"))]


def _compose(overrides: list[str]):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


@pytest.mark.parametrize(
    "override",
    [f"{g}={p.stem}" for g in GROUPS if g not in ("experiment", "sweep") for p in (CONF / g).glob("*.yaml")],
)
def test_every_group_option_composes_and_validates(override: str) -> None:
    cfg = _compose([override, "store=/tmp/x"])
    OmegaConf.to_container(cfg, resolve=True)
    validate(cfg)


def test_defaults_and_paths_do_not_depend_on_cwd(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    cfg = _compose([])
    assert cfg.mode.name == "continual"
    assert cfg.store == str(PROJECT_ROOT / "outputs" / "store")


def test_mt10_task_set_has_the_ten_v3_tasks() -> None:
    assert list(_compose(["task_set=mt10"]).task_set.tasks) == list(MT10)


def test_paper_budget_preset() -> None:
    b = _compose(["budget=paper"]).budget
    assert (b.threshold, b.max_steps, b.rejection_offset) == (0.9, 12_000_000, 1_200_000)


def test_unknown_key_is_an_error() -> None:
    with pytest.raises(ConfigCompositionException):
        _compose(["ppo.n_env=4"])


def test_wrong_type_is_an_error() -> None:
    with pytest.raises(ConfigCompositionException):
        _compose(["ppo.n_envs=four"])


@pytest.mark.parametrize("name", sorted(p.stem for p in (CONF / "experiment").glob("*.yaml")))
def test_every_experiment_composes_and_validates(name: str) -> None:
    cfg = _compose([f"experiment={name}"])
    OmegaConf.to_container(cfg, resolve=True)
    validate(cfg)


@pytest.mark.parametrize("name", sorted(p.stem for p in (CONF / "sweep").glob("*.yaml")))
def test_every_sweep_composes_and_validates(name: str) -> None:
    validate(_compose([f"sweep={name}"]))


def test_the_modes_are_listed_once() -> None:
    """conf/mode/*.yaml, the schema's Mode, the app's dispatch table and the help agree."""
    from skill_builder.app import MODES

    files = {p.stem: OmegaConf.load(p).name for p in (CONF / "mode").glob("*.yaml")}
    assert all(stem == name for stem, name in files.items())
    assert set(files) == set(Mode) == set(MODES)
    footer = OmegaConf.load(CONF / "hydra" / "help" / "skill_builder.yaml").footer
    listed = footer.split("Modes:")[1].split("Sweeps:")[0].split()
    assert set(Mode) <= set(listed)


def test_the_curriculum_presets_are_the_rules() -> None:
    presets = {p.stem: OmegaConf.load(p).rule for p in (CONF / "curriculum").glob("*.yaml")}
    assert all(stem == rule for stem, rule in presets.items()) and set(presets) == set(Rule) == set(RULES)


@pytest.mark.parametrize(
    "choice", [Mode, Rule, CostModel, Planner, MatrixSchedule, ExtraSeeds, LoggerBackend, LoggerMode]
)
def test_each_choice_is_named_by_its_value(choice) -> None:
    """OmegaConf matches a value to a member by name, and to_container writes the name."""
    assert [m.name for m in choice] == [m.value for m in choice] == list(values(choice))


def test_the_plain_config_holds_plain_strings() -> None:
    """The config written to records, summaries and wandb: a choice is its value, a plain str."""
    plain = to_container(_compose(["curriculum=random_informed", "logger=disabled", "matrix_schedule=race"]))
    chosen = [plain["mode"]["name"], plain["curriculum"]["rule"], plain["curriculum"]["planner"]]
    chosen += [plain["logger"]["backend"], plain["matrix_schedule"], plain["race"]["extra_seeds"]]
    assert chosen == ["continual", "random_informed", "edmonds", "none", "race", "posterior"]
    assert all(type(v) is str for v in chosen)
    assert json.loads(json.dumps(plain)) == plain
    assert f"continual/{_compose(['curriculum=pessimal']).curriculum.rule}/seed0" == "continual/pessimal/seed0"


def test_a_bad_value_names_its_key_and_what_is_allowed() -> None:
    """The single-key checks (config.py's `checked` fields) and the one generic check_values."""
    cases = {
        "ppo.gamma=1.5": "ppo.gamma=1.5 is outside (0, 1]",
        "ppo.value_net=[64,0]": "ppo.value_net[1]=0 must be a positive layer size",
        "budget.frontier=[0.8,0]": "budget.frontier[1]=0.0 is outside (0, 1]",
        "transfer.cap=half": "transfer.cap 'half'; allowed: none, scratch",
        "matrix_seeds=[2,0,2]": "matrix_seeds=[2, 0, 2] has duplicates: 2; give each once",
        "matrix_seeds=[]": "matrix_seeds is empty; give at least one",
        "matrix_seeds=[-1]": "matrix_seeds[0]=-1 must be >= 0",
        "race.extra_steps=-1": "race.extra_steps=-1 must be >= 0 or null (no limit)",
    }
    for override, message in cases.items():
        with pytest.raises(UserError) as refused:
            check_values(_compose([override]))
        assert str(refused.value) == message
    check_values(_compose(["race.extra_steps=null", "transfer.learning_rate=null"]))


@pytest.mark.parametrize(
    ("overrides", "schedule"),
    [
        ([], "race"),  # the default rule, optimal: only what its tree needs
        (["curriculum=random"], "full"),  # the rules that need every edge get the full matrix
        (["curriculum=pessimal"], "full"),
        (["matrix_schedule=full"], "full"),  # an explicit schedule is kept
        (["curriculum=scratch", "matrix_schedule=race"], "race"),
        (["experiment=study_v2"], "full"),  # the studies keep the schedule their runs were made with
    ],
)
def test_the_auto_schedule_races_for_optimal_and_measures_every_edge_for_the_others(overrides, schedule) -> None:
    from skill_builder.learn.planning import PlanOptions

    assert PlanOptions.from_cfg(_compose(overrides)).schedule == schedule
