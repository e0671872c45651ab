"""Bad input to the real CLI: one `error:` line naming the bad value, exit code 2, no
traceback, and the store left exactly as it was. Each case runs the Hydra app in this process
(nothing trains before the error); a few cases also run as real `python -m skill_builder`
subprocesses, for the entry point and its exit code."""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path

import pytest

from skill_builder.store.files import write_atomic

from .conftest import TINY, cli, cli_in_process, copy_store, snapshot

PLAN = ["mode=plan", "task_set=pair"]
TRANSFER = ["mode=transfer", "base=reach-v3", "target=drawer-close-v3"]

# A matrix CSV per bad case, written once into the module folder as {dir}/NAME.csv.
MATRICES = {
    "no_scratch": "base,reach-v3,drawer-close-v3\nreach-v3,,10\ndrawer-close-v3,90,\n",
    "negative": "base,reach-v3,drawer-close-v3\nscratch,-5,100\nreach-v3,,10\n",
    "non_numeric": "base,reach-v3,drawer-close-v3\nscratch,lots,100\nreach-v3,,10\n",
    "other_tasks": "base,reach-v3,push-v3\nscratch,100,100\nreach-v3,,10\n",
    "no_base_column": "task,reach-v3,drawer-close-v3\nscratch,100,100\n",
    "empty": "",
}

CASES = [
    # tasks and bases
    ("unknown-task", ["mode=train", "task=foo-v3"], "unknown task 'foo-v3'"),
    ("unknown-target", ["mode=transfer", "base=reach-v3", "target=foo-v3"], "unknown target 'foo-v3'"),
    ("unknown-base", ["mode=transfer", "base=foo-v3", "target=reach-v3"], "unknown base 'foo-v3'"),
    ("unknown-task-in-task-set", ["mode=train", "task_set.tasks=[reach-v3,foo-v3]"], "'foo-v3'"),
    ("empty-task-set", ["mode=train", "task_set.tasks=[]"], "task_set.tasks is empty"),
    ("duplicate-task-in-task-set", ["mode=train", "task_set.tasks=[reach-v3,reach-v3]"], "duplicates"),
    ("transfer-without-target", ["mode=transfer", "base=reach-v3"], "needs target="),
    ("transfer-from-scratch", ["mode=transfer", "base=scratch", "target=reach-v3"], "needs base=TASK"),
    (
        "missing-skill",
        ["mode=transfer", "base=window-open-v3", "target=reach-v3"],
        "no skill for base 'window-open-v3'",
    ),
    # groups and modes
    ("unknown-curriculum-group", ["mode=plan", "curriculum=best"], "unknown curriculum 'best'"),
    ("unknown-planner", ["mode=plan", "curriculum.planner=best"], "unknown curriculum.planner 'best'"),
    (
        "simulated-planner-of-a-random-rule",
        ["mode=plan", "curriculum=random", "curriculum.planner=simulated"],
        "curriculum.planner=simulated needs curriculum.rule=optimal",
    ),
    (
        "simulated-planner-on-a-matrix-file",
        ["mode=continual", "curriculum.planner=simulated", "matrix=some.csv"],
        "curriculum.planner=simulated plans on the store's records, not on matrix=PATH",
    ),
    ("unknown-matrix-schedule", ["mode=plan", "matrix_schedule=half"], "matrix_schedule 'half'; allowed: auto, full"),
    (
        "unknown-curriculum-rule",
        [*PLAN, "curriculum.rule=best"],
        "unknown curriculum.rule 'best'; allowed: optimal, pessimal",
    ),
    ("unknown-mode", ["mode=fly"], "unknown mode 'fly'"),
    ("unknown-budget-preset", ["mode=train", "task=reach-v3", "budget=huge"], "unknown budget 'huge'"),
    (
        "unknown-extra-seeds-rule",
        ["mode=plan", "race.extra_seeds=more"],
        "race.extra_seeds 'more'; allowed: tree, posterior",
    ),
    ("negative-min-gain", ["mode=plan", "race.min_gain=-0.1"], "race.min_gain=-0.1 must be >= 0"),
    # the budget
    ("threshold-zero", ["mode=train", "task=reach-v3", "budget.threshold=0"], "budget.threshold=0.0"),
    ("threshold-above-one", ["mode=train", "task=reach-v3", "budget.threshold=1.5"], "budget.threshold=1.5"),
    ("threshold-negative", ["mode=train", "task=reach-v3", "budget.threshold=-0.1"], "budget.threshold=-0.1"),
    ("max-steps-zero", ["mode=train", "task=reach-v3", "budget.max_steps=0"], "budget.max_steps=0"),
    ("max-steps-negative", ["mode=train", "task=reach-v3", "budget.max_steps=-5"], "budget.max_steps=-5"),
    ("max-steps-not-integer", ["mode=train", "task=reach-v3", "budget.max_steps=1.5"], "budget.max_steps=1.5"),
    ("max-steps-not-a-number", ["mode=train", "task=reach-v3", "budget.max_steps=abc"], "budget.max_steps=abc"),
    (
        "offset-not-below-max-steps",
        ["mode=train", "task=reach-v3", "budget.rejection_offset=5000"],
        "budget.rejection_offset=5000",
    ),
    ("offset-negative", ["mode=train", "task=reach-v3", "budget.rejection_offset=-1"], "budget.rejection_offset=-1"),
    ("success-window-zero", ["mode=train", "task=reach-v3", "budget.success_window=0"], "budget.success_window=0"),
    ("stop-at-below-threshold", ["mode=train", "task=reach-v3", "budget.stop_at=0.5"], "budget.stop_at=0.5"),
    ("stop-at-not-recorded", ["mode=train", "task=reach-v3", "budget.stop_at=0.97"], "budget.stop_at=0.97"),
    # unknown keys and wrong types
    ("unknown-ppo-key", ["mode=train", "task=reach-v3", "ppo.n_env=4"], "unknown config key 'ppo.n_env'"),
    ("unknown-top-level-key", ["mode=train", "task=reach-v3", "foo=1"], "unknown config key 'foo'"),
    ("seed-not-a-number", ["mode=train", "task=reach-v3", "seed=abc"], "seed=abc"),
    ("seed-negative", ["mode=train", "task=reach-v3", "seed=-1"], "seed=-1"),
    ("n-envs-not-a-number", ["mode=train", "task=reach-v3", "ppo.n_envs=two"], "ppo.n_envs=two"),
    ("bool-not-a-bool", ["mode=train", "task=reach-v3", "ppo.normalize_obs=maybe"], "ppo.normalize_obs=maybe"),
    # PPO, transfer and logger values
    ("batch-above-rollout", ["mode=train", "task=reach-v3", "ppo.batch_size=2000"], "ppo.batch_size=2000"),
    ("unknown-activation", ["mode=train", "task=reach-v3", "ppo.activation=gelu"], "'gelu'"),
    ("unknown-vec-env", ["mode=train", "task=reach-v3", "ppo.vec_env=ray"], "'ray'"),
    ("gamma-zero", ["mode=train", "task=reach-v3", "ppo.gamma=0"], "ppo.gamma=0.0"),
    ("gae-lambda-above-one", ["mode=train", "task=reach-v3", "ppo.gae_lambda=1.5"], "ppo.gae_lambda=1.5"),
    ("clip-range-zero", ["mode=train", "task=reach-v3", "ppo.clip_range=0"], "ppo.clip_range=0.0"),
    ("clip-obs-negative", ["mode=train", "task=reach-v3", "ppo.clip_obs=-1"], "ppo.clip_obs=-1.0"),
    ("ent-coef-negative", ["mode=train", "task=reach-v3", "ppo.ent_coef=-0.1"], "ppo.ent_coef=-0.1"),
    ("offset-zero-expected-rule", [*TRANSFER, "budget.rejection_offset=0"], "budget.rejection_offset=0 leaves"),
    ("warmup-past-budget-in-matrix-mode", ["mode=matrix", "transfer.warmup_steps=9000"], "transfer.warmup_steps=9000"),
    ("unknown-value-init", [*TRANSFER, "transfer.value_init=bad"], "transfer.value_init 'bad'"),
    # the clone's normaliser, the rejection rule and the cap
    ("unknown-obs-norm", [*TRANSFER, "transfer.obs_norm=keep"], "transfer.obs_norm 'keep'"),
    ("unknown-obs-norm-update", [*TRANSFER, "transfer.obs_norm_update=never"], "transfer.obs_norm_update 'never'"),
    ("negative-obs-norm-tol", [*TRANSFER, "transfer.obs_norm_tol=-1e-6"], "transfer.obs_norm_tol=-1e-06"),
    ("zero-restart-count", [*TRANSFER, "transfer.obs_norm_restart_count=0"], "transfer.obs_norm_restart_count=0"),
    ("negative-transfer-lr", [*TRANSFER, "transfer.learning_rate=-0.1"], "transfer.learning_rate=-0.1"),
    ("unknown-rejection-rule", [*TRANSFER, "transfer.rejection_rule=late"], "transfer.rejection_rule 'late'"),
    ("margin-one", [*TRANSFER, "transfer.rejection_margin=1.0"], "transfer.rejection_margin=1.0"),
    ("patience-zero", [*TRANSFER, "transfer.rejection_patience=0"], "transfer.rejection_patience=0"),
    ("unknown-cap", [*TRANSFER, "transfer.cap=half"], "transfer.cap 'half'"),
    ("cap-factor-below-one", [*TRANSFER, "transfer.cap_factor=0.5"], "transfer.cap_factor=0.5"),
    ("unknown-logger-mode", ["mode=train", "task=reach-v3", "logger.mode=bad"], "logger.mode 'bad'"),
    ("unknown-logger-backend", ["mode=train", "task=reach-v3", "logger.backend=bad"], "logger.backend 'bad'"),
    ("init-timeout-zero", ["mode=train", "task=reach-v3", "logger.init_timeout=0"], "logger.init_timeout=0"),
    ("goal-index-out-of-range", ["mode=train", "task=reach-v3", "env.goal_index=50"], "env.goal_index=50"),
    # the new PPO bounds and the predictive simulation
    (
        "log-std-bounds-crossed",
        ["mode=train", "task=reach-v3", "ppo.log_std_min=0.5", "ppo.log_std_max=0.1"],
        "ppo.log_std_min=0.5",
    ),
    ("obs-norm-epsilon-zero", ["mode=train", "task=reach-v3", "ppo.obs_norm_epsilon=0"], "ppo.obs_norm_epsilon=0"),
    ("draws-negative", ["mode=train", "task=reach-v3", "curriculum.draws=-1"], "curriculum.draws=-1"),
    (
        "prior-strength-negative",
        ["mode=train", "task=reach-v3", "curriculum.prior_strength=-2"],
        "curriculum.prior_strength=-2",
    ),
    # matrix files
    ("matrix-without-scratch-row", [*PLAN, "matrix={dir}/no_scratch.csv"], "no 'scratch' row"),
    ("matrix-negative-cost", [*PLAN, "matrix={dir}/negative.csv"], "bad cost -5"),
    ("matrix-non-numeric-cost", [*PLAN, "matrix={dir}/non_numeric.csv"], "non-numeric cost 'lots'"),
    ("matrix-other-tasks", [*PLAN, "matrix={dir}/other_tasks.csv"], "not in the task set: push-v3"),
    ("matrix-without-base-column", [*PLAN, "matrix={dir}/no_base_column.csv"], "first column must be 'base'"),
    ("matrix-empty-file", [*PLAN, "matrix={dir}/empty.csv"], "empty.csv"),
    ("matrix-does-not-exist", [*PLAN, "matrix={dir}/nope.csv"], "nope.csv does not exist"),
    # the skill and the store
    (
        "skill-with-other-network",
        [*TRANSFER, "ppo.policy_net=[64,64]", "ppo.value_net=[64,64]"],
        "network",
    ),
    ("store-not-writable", ["mode=train", "task=reach-v3", "store={dir}/file.txt/store"], "not writable"),
]


@pytest.fixture(scope="module")
def world(tmp_path_factory, tiny_scratch_store) -> dict[str, Path]:
    """A store with tiny scratch records of reach-v3 and drawer-close-v3, plus bad inputs."""
    root = tmp_path_factory.mktemp("bad_input")
    store, outputs = copy_store(tiny_scratch_store, root / "store"), root / "outputs"
    for name, text in MATRICES.items():
        (root / f"{name}.csv").write_text(text)
    (root / "file.txt").write_text("a regular file, not a folder\n")
    return {"dir": root, "store": store, "outputs": outputs}


def assert_one_line_error(result, names: str) -> None:
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert result.returncode == 2, (result.returncode, result.stderr)
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error:"), lines[0]
    assert names in lines[0]
    assert "Traceback" not in result.stderr + result.stdout


def _bad_input(world: dict[str, Path], args: list[str]) -> list[str]:
    """The CLI arguments of one case, against the module's store."""
    args = [a.format(dir=world["dir"]) for a in args]
    return [*TINY, f"store={world['store']}", f"outputs={world['outputs']}", *args]


@pytest.mark.parametrize(("args", "names"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_error_and_leaves_the_store_alone(world, args, names) -> None:
    before = snapshot(world["store"])
    result = cli_in_process(*_bad_input(world, args))
    assert_one_line_error(result, names)
    assert snapshot(world["store"]) == before


# one case per kind of failure: a value the app validates, a key Hydra's schema rejects at
# composition, and a skill the store holds that cannot be used
SUBPROCESS_CASES = ["unknown-task", "unknown-ppo-key", "skill-with-other-network"]


@pytest.mark.parametrize("case", SUBPROCESS_CASES)
def test_bad_input_through_the_real_entry_point(world, case) -> None:
    ((args, names),) = [c[1:] for c in CASES if c[0] == case]
    before = snapshot(world["store"])
    result = cli(*_bad_input(world, args), timeout=120)
    assert_one_line_error(result, names)
    assert snapshot(world["store"]) == before


def test_corrupted_skill_is_one_line_error(world, tmp_path) -> None:
    store = tmp_path / "store"
    shutil.copytree(world["store"], store)
    (model,) = store.glob("skills/reach-v3__from-scratch__*/model.zip")
    data = bytearray(model.read_bytes())
    data[len(data) // 2] ^= 0xFF
    model.write_bytes(bytes(data))
    before = snapshot(store)
    result = cli_in_process(
        *TINY, *TRANSFER, "transfer.rejection=false", f"store={store}", f"outputs={tmp_path / 'out'}"
    )
    assert_one_line_error(result, "corrupted")
    assert model.parent.name in result.stderr
    assert snapshot(store) == before
    assert not (store / "runs" / "reach-v3__drawer-close-v3").exists()


def test_a_corrupted_scratch_record_of_the_target_is_one_line_error(world, tmp_path) -> None:
    """The transfer's rejection reference, cap and scratch cost rest on every scratch seed of its
    target: a corrupted record is named, not skipped."""
    store = copy_store(world["store"], tmp_path / "store")
    record = store / "runs" / "scratch__drawer-close-v3" / "seed0" / "record.json"
    record.write_text(record.read_text()[:40])
    before = snapshot(store)
    result = cli_in_process(*TINY, *TRANSFER, f"store={store}", f"outputs={tmp_path / 'out'}")
    assert_one_line_error(result, "unreadable scratch record")
    assert "scratch__drawer-close-v3" in result.stderr and snapshot(store) == before


def test_full_disk_keeps_the_old_file_and_leaves_no_temp_file(tmp_path, monkeypatch) -> None:
    # a full disk cannot be simulated across the CLI's subprocess without root tricks, so
    # fail the write in-process: the fsync before the rename reports ENOSPC
    target = tmp_path / "record.json"
    write_atomic(target, "old\n")

    def full(fd: int) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OSError) as info:
        write_atomic(target, "new content that does not fit\n")
    assert info.value.errno == errno.ENOSPC
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["record.json"]


def test_subproc_envs_inside_a_joblib_job_is_a_clear_error(tmp_path) -> None:
    result = cli(
        "-m",
        "mode=train",
        "task=reach-v3",
        *TINY,
        "ppo.vec_env=subproc",
        "hydra/launcher=local",
        f"store={tmp_path / 'store'}",
        f"outputs={tmp_path / 'out'}",
    )
    assert result.returncode != 0
    assert "ppo.vec_env=subproc does not work inside a joblib job" in result.stderr
    assert not (tmp_path / "store" / "runs").exists()


# Refused before Hydra makes the run's folder (at composition, or by the check before the run
# starts): no output folder, no store. The plan reads a matrix that does not exist, so a case
# that got through would fail at once, leaving a run folder behind.
NOTHING_WRITTEN = [
    (
        "unknown-experiment",
        ["experiment=study_v9"],
        "unknown experiment 'study_v9'; allowed: paper_mt10, pipeline_tiny, study_small, study_v2",
    ),
    ("unknown-sweep", ["sweep=every"], "unknown sweep 'every'; allowed: bases, pairs, scratch, targets"),
    ("duplicate-matrix-seeds", ["matrix_seeds=[0,1,0]"], "matrix_seeds=[0, 1, 0] has duplicates: 0"),
    (
        "rollout-past-the-budget",
        ["ppo=mt10", "budget=tiny"],
        "the rollout ppo.n_envs*ppo.n_steps=4*2500=10000 env steps exceeds budget.max_steps=5000",
    ),
    ("unknown-rule-value", ["curriculum.rule=best"], "unknown curriculum.rule 'best'; allowed: optimal, pessimal"),
    ("unknown-mode-name", ["mode.name=fly"], "unknown mode.name 'fly'; allowed: train, transfer, matrix"),
    ("value-out-of-range", ["ppo.gamma=0"], "ppo.gamma=0.0 is outside (0, 1]"),
]


def _nothing_written_args(tmp_path: Path, args: list[str]) -> list[str]:
    where = [f"store={tmp_path / 'store'}", f"outputs={tmp_path / 'out'}", "matrix=/nonexistent/costs.csv"]
    return ["mode=plan", "task_set=pair", "logger=disabled", *where, *args]


@pytest.mark.parametrize(("args", "names"), [c[1:] for c in NOTHING_WRITTEN], ids=[c[0] for c in NOTHING_WRITTEN])
def test_a_bad_value_writes_nothing(tmp_path, args, names) -> None:
    result = cli_in_process(*_nothing_written_args(tmp_path, args))
    assert_one_line_error(result, names)
    assert list(tmp_path.iterdir()) == []


def test_a_rollout_past_the_budget_writes_nothing_through_the_real_entry_point(tmp_path) -> None:
    ((args, names),) = [c[1:] for c in NOTHING_WRITTEN if c[0] == "rollout-past-the-budget"]
    assert_one_line_error(cli(*_nothing_written_args(tmp_path, args), timeout=120), names)
    assert list(tmp_path.iterdir()) == []
