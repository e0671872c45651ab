"""The continual learner and plan mode, end to end through the CLI on real Meta-World."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd
import pytest

from skill_builder.store.layout import run_dir
from skill_builder.store.records import read_record, write_record
from skill_builder.store.summary import read_summary

from .conftest import TINY, cli_in_process, copy_store, snapshot

PAIR = ["task_set=pair", *TINY, "evaluation.episodes=1"]


@pytest.fixture(scope="module")
def scratch_store(tmp_path_factory, tiny_scratch_store):
    """Tiny scratch records of both tasks, with drawer-close's curve made unbeatable."""
    store = copy_store(tiny_scratch_store, tmp_path_factory.mktemp("continual") / "store")
    directory = run_dir(store, "scratch", "drawer-close-v3", 0)
    record = read_record(directory)
    write_record(directory, record, pd.DataFrame({"env_steps": [1000, 2000], "mean_return": [1e9, 1e9]}))
    return store


def _matrix(path, rows: dict[str, dict[str, float | None]]) -> str:
    frame = pd.DataFrame(rows).T
    frame.index.name = "base"
    frame.to_csv(path)
    return str(path)


def test_rejected_transfer_is_removed_and_replanned(scratch_store, tmp_path) -> None:
    # the matrix says reach -> drawer-close is nearly free, so the optimal plan uses it;
    # drawer-close's unbeatable scratch curve then forces the rejection
    matrix = _matrix(
        tmp_path / "costs.csv",
        {
            "scratch": {"reach-v3": 1000, "drawer-close-v3": 100_000},
            "reach-v3": {"reach-v3": None, "drawer-close-v3": 10},
            "drawer-close-v3": {"reach-v3": None, "drawer-close-v3": None},
        },
    )
    result = cli_in_process("curriculum=optimal", *PAIR, f"matrix={matrix}", f"store={scratch_store}")
    assert result.returncode == 0, result.stderr
    summary = read_summary(scratch_store / "continual" / "optimal" / "seed0")
    assert summary.curriculum["parent"] == {"reach-v3": "scratch", "drawer-close-v3": "reach-v3"}
    attempts = summary.per_task["drawer-close-v3"].attempts
    assert (attempts[0].base, attempts[0].outcome) == ("reach-v3", "rejected")
    assert attempts[1].base == "scratch"  # re-planned without the rejected edge
    assert summary.replans[0]["removed"] == ["reach-v3", "drawer-close-v3"]
    assert summary.replans[0]["curriculum"]["parent"]["drawer-close-v3"] == "scratch"
    assert summary.order == ["reach-v3", "drawer-close-v3"]
    t = summary.totals
    assert t.rejections == 1 and t.env_steps == sum(a.env_steps for v in summary.per_task.values() for a in v.attempts)
    assert t.predicted == 1010 and t.scratch == 101_000
    # every attempt is kept on disk, and the run's skills are its own
    assert len(list((scratch_store / "continual" / "optimal" / "seed0" / "attempts").iterdir())) == 3
    assert "summary: " in result.stdout and "curves.png" in result.stdout

    # rerunning the finished run changes nothing
    before = snapshot(scratch_store / "continual")
    again = cli_in_process("curriculum=optimal", *PAIR, f"matrix={matrix}", f"store={scratch_store}")
    assert again.returncode == 0 and snapshot(scratch_store / "continual").keys() == before.keys()


def _scratch_curriculum(store: Path, tmp_path: Path) -> tuple[tuple[str, ...], Path]:
    """Run the scratch curriculum of the pair into `store`; its arguments and its folder."""
    matrix = _matrix(
        tmp_path / "costs.csv",
        {
            "scratch": {"reach-v3": 1000, "drawer-close-v3": 2000},
            "reach-v3": {"drawer-close-v3": None},
            "drawer-close-v3": {"reach-v3": None},
        },
    )
    args = ("curriculum=scratch", *PAIR, f"matrix={matrix}", f"store={store}")
    assert cli_in_process(*args).returncode == 0
    return args, store / "continual" / "scratch" / "seed0"


def test_a_base_that_never_reached_the_threshold_is_planned_around(tiny_scratch_store, tmp_path) -> None:
    """Under allow_failed_base=false, a scratch attempt that runs out of budget keeps its skill but
    is no base: the edges out of it leave the plan, and the summary says why it was re-planned."""
    store = copy_store(tiny_scratch_store, tmp_path / "store")
    matrix = _matrix(
        tmp_path / "costs.csv",
        {
            "scratch": {"reach-v3": 1000, "drawer-close-v3": 100_000},
            "reach-v3": {"drawer-close-v3": 10},
            "drawer-close-v3": {"reach-v3": None},
        },
    )
    args = ("curriculum=optimal", *PAIR, f"matrix={matrix}", f"store={store}", "transfer.allow_failed_base=false")
    result = cli_in_process(*args)
    assert result.returncode == 0, result.stderr
    summary = read_summary(store / "continual" / "optimal" / "seed0")
    assert summary.curriculum["parent"]["drawer-close-v3"] == "reach-v3"
    assert not summary.per_task["reach-v3"].reached_threshold  # the tiny budget never reaches it
    (replan,) = summary.replans  # none after drawer-close: no task was left to plan
    assert replan["after_attempt"] == 1 and replan["base_not_reached"] == "reach-v3"
    assert replan["curriculum"]["parent"]["drawer-close-v3"] == "scratch"
    assert summary.per_task["drawer-close-v3"].attempts[0].base == "scratch"


def test_interrupted_continual_run_resumes_from_recorded_attempts(scratch_store, tmp_path) -> None:
    args, root = _scratch_curriculum(scratch_store, tmp_path)
    first = read_record(root / "attempts" / "01_scratch__reach-v3")
    # simulate a crash after the first attempt: no summary, second attempt lost
    (root / "summary.json").unlink()
    second = root / "attempts" / "02_scratch__drawer-close-v3"
    for p in second.iterdir():
        p.unlink()
    second.rmdir()
    assert cli_in_process(*args).returncode == 0
    assert read_record(root / "attempts" / "01_scratch__reach-v3").created == first.created  # reused
    assert (root / "attempts" / "02_scratch__drawer-close-v3" / "record.json").exists()
    assert (root / "summary.json").exists()
    # resumed with other settings: an error, and the run's attempts as they were
    (root / "summary.json").unlink()
    before = snapshot(root)
    other = cli_in_process(*args, "budget.max_steps=8000")
    assert other.returncode == 2 and "made with other settings" in other.stderr, other.stderr
    assert snapshot(root) == before


def test_plan_mode_writes_curriculum_json(tmp_path) -> None:
    matrix = _matrix(
        tmp_path / "costs.csv",
        {
            "scratch": {"reach-v3": 100, "drawer-close-v3": 100, "window-open-v3": 300},
            "reach-v3": {"drawer-close-v3": 10, "window-open-v3": 500},
            "drawer-close-v3": {"reach-v3": 90, "window-open-v3": 20},
            "window-open-v3": {"reach-v3": 1000, "drawer-close-v3": 1000},
        },
    )
    out = tmp_path / "out"
    result = cli_in_process(
        "mode=plan",
        "curriculum=optimal",
        f"matrix={matrix}",
        "logger=disabled",
        f"hydra.run.dir={out}",
        f"store={tmp_path / 'store'}",
    )
    assert result.returncode == 0, result.stderr
    plan = json.loads((out / "curriculum.json").read_text())
    assert plan["parent"] == {
        "reach-v3": "scratch",
        "drawer-close-v3": "reach-v3",
        "window-open-v3": "drawer-close-v3",
    }
    assert plan["predicted_cost"] == 130 and "predicted total 130" in result.stdout
    assert (out / "curriculum.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("rows", "message"),
    [
        ({"reach-v3": {"reach-v3": 1}}, "no 'scratch' row"),
        ({"scratch": {"reach-v3": -5, "drawer-close-v3": 1, "window-open-v3": 1}}, "bad cost -5"),
        ({"scratch": {"reach-v3": "lots", "drawer-close-v3": 1, "window-open-v3": 1}}, "non-numeric"),
        ({"scratch": {"reach-v3": 1, "push-v3": 1}}, "differ from the task set"),
    ],
)
def test_bad_matrices_are_clear_errors(tmp_path, rows, message) -> None:
    matrix = _matrix(tmp_path / "bad.csv", rows)
    result = cli_in_process("mode=plan", f"matrix={matrix}", "logger=disabled", f"store={tmp_path / 'store'}")
    assert result.returncode == 2 and message in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_scratch_attempts_reuse_the_identical_store_run(scratch_store, tmp_path) -> None:
    matrix = _matrix(
        tmp_path / "costs.csv",
        {
            "scratch": {"reach-v3": 1000, "drawer-close-v3": 2000},
            "reach-v3": {"drawer-close-v3": None},
            "drawer-close-v3": {"reach-v3": None},
        },
    )
    result = cli_in_process(
        "curriculum=scratch", *PAIR, "seed=0", f"matrix={matrix}", f"store={scratch_store}", "force=true"
    )
    assert result.returncode == 0, result.stderr
    root = scratch_store / "continual" / "scratch" / "seed0"
    stored = read_record(run_dir(scratch_store, "scratch", "reach-v3", 0))
    attempt = read_record(root / "attempts" / "01_scratch__reach-v3")
    assert attempt.created == stored.created and attempt.env_steps == stored.env_steps
    assert (root / "skills" / stored.skill / "model.zip").exists()  # the run's own library has it
    summary = read_summary(root)
    assert summary.totals.env_steps == sum(
        read_record(run_dir(scratch_store, "scratch", t, 0)).env_steps for t in ("reach-v3", "drawer-close-v3")
    )


def test_an_attempt_whose_skill_is_missing_runs_again(tmp_path_factory, tiny_scratch_store, tmp_path) -> None:
    """A clone of the repository holds a continual run's records but not its skills (.gitignore)."""
    store = copy_store(tiny_scratch_store, tmp_path_factory.mktemp("clone") / "store")
    args, root = _scratch_curriculum(store, tmp_path)
    first = read_record(root / "attempts" / "01_scratch__reach-v3")
    (root / "summary.json").unlink()
    shutil.rmtree(root / "skills")
    result = cli_in_process(*args)
    assert result.returncode == 0, result.stderr
    assert "is missing; running it again" in result.stdout + result.stderr
    aside = [p.name for p in (root / "attempts").iterdir() if ".replaced-" in p.name]
    assert len(aside) == 2 and all(name.startswith(("01_", "02_")) for name in aside)
    again = read_record(root / "attempts" / "01_scratch__reach-v3")
    assert again.env_steps == first.env_steps and (root / "skills" / again.skill / "meta.json").exists()
    assert (root / "summary.json").exists()


def test_force_restarts_the_continual_run_and_reuses_the_matrix(tmp_path_factory, tiny_scratch_store) -> None:
    store = copy_store(tiny_scratch_store, tmp_path_factory.mktemp("force") / "store")
    args = ("curriculum=scratch", *PAIR, f"store={store}")
    assert cli_in_process(*args).returncode == 0
    runs, root = snapshot(store / "runs"), store / "continual" / "scratch" / "seed0"
    result = cli_in_process(*args, "force=true")
    assert result.returncode == 0, result.stderr
    assert snapshot(store / "runs") == runs  # the runs it plans on are neither retrained nor moved
    aside = [p for p in root.parent.iterdir() if p.name.startswith("seed0.replaced-")]
    assert len(aside) == 1 and (aside[0] / "summary.json").exists()
    assert (root / "summary.json").exists()  # and the continual run itself started afresh
    # its prediction, made before it started: every task from scratch, on the one seed the store
    # holds of each, so the distribution is a point and the run lands on it
    summary = read_summary(root)
    p = summary.prediction
    assert p["lo90"] == p["mean"] == p["hi90"] == summary.totals.env_steps
    assert "the total is inside the 90%" in result.stdout
