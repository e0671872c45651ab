"""Continual runs from an initial skill library M_0, and extending a finished run with more
tasks: end to end through the CLI on real Meta-World with tiny budgets."""

from __future__ import annotations

import hashlib
import math
import shutil
from pathlib import Path

import pandas as pd
import pytest

from skill_builder.learn.library import reached_threshold
from skill_builder.plan.costs import edge_costs, with_bases
from skill_builder.plan.curriculum import plan
from skill_builder.store.files import read_json, write_json
from skill_builder.store.layout import run_dir
from skill_builder.store.records import RunRecord, load_records, read_record
from skill_builder.store.summary import read_summary

from .conftest import TINY, cli_in_process, copy_store, prime_random_returns, snapshot

RUN = [*TINY, "evaluation.episodes=1", "jobs=1"]
PAIR = ["reach-v3", "drawer-close-v3"]
DEMO = ["reach-v3", "drawer-close-v3", "window-open-v3"]


@pytest.fixture(scope="module")
def source(tiny_scratch_store) -> Path:
    """A store holding a tiny reach-v3 skill (which, like every tiny skill, failed); read-only."""
    return tiny_scratch_store


def make_library(source: Path, where: Path, outcome: str = "success") -> tuple[Path, str]:
    """A skill library holding a copy of the source's reach-v3 skill, which says it ended as
    `outcome` (tiny budgets never reach the threshold); returns the folder and the skill id."""
    (skill,) = (source / "skills").glob("reach-v3__*")
    shutil.copytree(skill, where / skill.name)
    (meta_path,) = where.glob("reach-v3__*/meta.json")
    meta = read_json(meta_path)
    meta.update(outcome=outcome, success_rate=1.0 if outcome == "success" else 0.0)
    write_json(meta_path, meta)
    return where, meta_path.parent.name


def digests(root: Path) -> dict[str, tuple[str, float]]:
    """Every file under `root` with its content hash and mtime."""
    return {
        str(p.relative_to(root)): (hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mtime)
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def planned(store: Path, tasks: list[str], held: dict[str, str], learned: dict[str, str]) -> dict:
    """The planner's optimal plan on the store's records, the `held` tasks' rows taken from
    the transfers of their own skills (task -> key) and the learned tasks contracted."""
    records, _ = load_records(store)
    records = with_bases(records, {f"{t}@{k}": t for t, k in held.items()}, drop=list(learned))
    weights = edge_costs(records, tasks, "expected", 0.9, 5000)
    return plan(weights, "optimal", tasks=tasks, learned=learned).to_dict()


def test_a_run_from_a_library_never_retrains_it_and_plans_with_it_in_the_root(source, tmp_path) -> None:
    library, skill_id = make_library(source, tmp_path / "library")
    before = digests(library)
    # drawer-close-v3's scratch run is in the store already; window-open-v3's is run here
    store = copy_store(source, tmp_path / "store", tasks=("drawer-close-v3",))
    result = cli_in_process(
        "task_set=demo", *RUN, f"library={library}", f"store={store}", f"outputs={tmp_path / 'out'}"
    )
    assert result.returncode == 0, result.stderr
    root = store / "continual" / "optimal" / "seed0"
    summary = read_summary(root)

    # reach-v3 is held from step 0: no attempt, no scratch run, no store transfer from it
    reach = summary.per_task["reach-v3"]
    assert (reach.base, reach.attempts, reach.env_steps, reach.skill) == ("library", [], 0, skill_id)
    assert summary.order[0] == "reach-v3" and summary.totals.library_tasks == 1
    assert not any(p.name.endswith("__reach-v3") for p in (root / "attempts").iterdir())
    assert not (store / "runs" / "scratch__reach-v3").exists()
    assert not list((store / "runs").glob("reach-v3__*"))
    key = summary.library["skills"]["reach-v3"]["key"]
    for target in ("drawer-close-v3", "window-open-v3"):
        record = read_record(run_dir(store, f"reach-v3@{key}", target, 0))
        assert record.base_skill == skill_id

    # only the missing costs: 1 x 2 library transfers and 2 among the new tasks, of 9
    costs = summary.costs
    assert (costs["library_transfer_runs"], costs["new_transfer_runs"], costs["transfer_runs_full"]) == (2, 2, 9)
    assert costs["transfer_runs_saved"] == 5 and (costs["scratch_runs"], costs["scratch_runs_full"]) == (2, 3)
    assert "5 transfer runs saved" in result.stdout

    # the plan is the planner's on that matrix with reach-v3 contracted into the root
    phase = summary.phases[0]
    assert phase.held == ["reach-v3"] and sorted(phase.tasks) == ["drawer-close-v3", "window-open-v3"]
    expected = planned(store, DEMO, {"reach-v3": key}, {"reach-v3": "scratch"})
    assert phase.curriculum["parent"] == expected["parent"]
    assert phase.curriculum["order"] == expected["order"]
    assert phase.curriculum["predicted_cost"] == pytest.approx(expected["predicted_cost"])

    # the library is untouched; the run copied the skill with its provenance
    assert digests(library) == before
    copy = read_json(root / "skills" / skill_id / "meta.json")
    assert copy["source"] == {
        "library": str(library.resolve()),
        "path": str((library / skill_id).resolve()),
        "id": skill_id,
        "key": key,
    }
    assert reach.source == copy["source"]
    assert (root / "skills" / skill_id / "model.zip").read_bytes() == (library / skill_id / "model.zip").read_bytes()

    # rerunning the finished run changes nothing
    kept = digests(root / "attempts") | digests(store / "runs")
    again = cli_in_process("task_set=demo", *RUN, f"library={library}", f"store={store}", f"outputs={tmp_path / 'out'}")
    assert again.returncode == 0, again.stderr
    assert digests(root / "attempts") | digests(store / "runs") == kept
    assert read_summary(root).totals == summary.totals


def test_a_library_run_with_the_race_measures_only_what_the_race_asks_for(source, tmp_path) -> None:
    library, _ = make_library(source, tmp_path / "library")
    store = copy_store(source, tmp_path / "store", tasks=("drawer-close-v3",))
    args = ["task_set=pair", *RUN, f"library={library}", f"store={store}", f"outputs={tmp_path / 'out'}"]
    result = cli_in_process(*args, "matrix_schedule=race", "race.first_rung=2000")
    assert result.returncode == 0, result.stderr
    assert "raced, only what the plan needs: 1 transfer runs (1 from the 1 held skill(s)" in result.stdout
    summary = read_summary(store / "continual" / "optimal" / "seed0")
    key = summary.library["skills"]["reach-v3"]["key"]
    record = read_record(run_dir(store, f"reach-v3@{key}", "drawer-close-v3", 0))
    parent = summary.curriculum["parent"]["drawer-close-v3"]
    # the one candidate races the scratch curve: behind it at the first rung, it stops there and
    # the plan learns drawer-close from scratch (the tree stands on no stopped run)
    assert (record.outcome, record.env_steps, parent) == ("outrun", 2000, "scratch")
    assert record.stopped_by == "behind the scratch curve at 2,000 env steps"
    # the seed rule looked, planned with the held task in the root, and found nothing worth a seed
    assert "no further seed is expected to lower the plan's total" in result.stdout + result.stderr


def test_a_library_skill_is_the_base_the_plan_gives_it(source, tmp_path) -> None:
    # the matrix says reach -> drawer-close is nearly free: the plan must clone the library's skill
    library, skill_id = make_library(source, tmp_path / "library")
    matrix = tmp_path / "costs.csv"
    frame = pd.DataFrame(
        {"reach-v3": [math.nan, math.nan, math.nan], "drawer-close-v3": [100_000, 10, math.nan]},
        index=["scratch", "reach-v3", "drawer-close-v3"],
    )
    frame.index.name = "base"
    frame.to_csv(matrix)
    store = prime_random_returns(tmp_path / "store", source)
    result = cli_in_process(
        "task_set=pair",
        *RUN,
        "transfer.rejection=false",
        f"matrix={matrix}",
        f"library={library}",
        f"store={store}",
        f"outputs={tmp_path / 'out'}",
    )
    assert result.returncode == 0, result.stderr
    root = store / "continual" / "optimal" / "seed0"
    summary = read_summary(root)
    assert summary.curriculum["parent"]["drawer-close-v3"] == "reach-v3"
    # tiny transfers never succeed, so drawer-close-v3 is then learned from scratch
    attempt, *_ = sorted((root / "attempts").iterdir())
    assert attempt.name == "01_reach-v3__drawer-close-v3"
    record = read_record(attempt)
    assert record.base_skill == skill_id and record.base == "reach-v3"
    assert not list(store.glob("runs/*/seed*/record.json"))  # the matrix came from the file: nothing else ran


@pytest.mark.parametrize("case", ["missing", "failed", "network", "corrupted", "no task", "other tasks"])
def test_a_bad_library_is_one_line_error_and_nothing_is_written(source, tmp_path, case) -> None:
    extra: list[str] = []
    library, skill_id = make_library(source, tmp_path / "library", "budget" if case == "failed" else "success")
    if case == "missing":
        shutil.rmtree(library)
    if case == "network":
        extra = ["ppo.policy_net=[64,64]", "ppo.value_net=[64,64]"]
    if case == "corrupted":
        model = library / skill_id / "model.zip"
        data = bytearray(model.read_bytes())
        data[len(data) // 2] ^= 0xFF
        model.write_bytes(bytes(data))
    if case == "no task":  # a skill folder whose meta.json names no task is corrupted, not absent
        write_json(library / skill_id / "meta.json", {})
    if case == "other tasks":  # a library with no skill of the task set: nothing to start from
        extra = ["task_set.tasks=[window-open-v3]"]
    store = tmp_path / "store"
    store.mkdir()
    before, lib_before = snapshot(store), (digests(library) if library.exists() else {})
    args = ["task_set=pair", *RUN, *extra, f"library={library}", f"store={store}", f"outputs={tmp_path / 'o'}"]
    result = cli_in_process(*args)
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert result.returncode == 2, result.stderr
    assert len(lines) == 1 and lines[0].startswith("error:"), result.stderr
    names = {
        "missing": "does not exist",
        "failed": "did not reach the threshold",
        "network": "has network",
        "corrupted": "corrupted",
        "no task": "names no task",
        "other tasks": "gives no usable skill for the tasks window-open-v3",
    }[case]
    assert names in lines[0] and (case in ("missing", "other tasks") or skill_id in lines[0])
    assert snapshot(store) == before
    assert (digests(library) if library.exists() else {}) == lib_before


def test_a_skipped_library_skill_is_learned_anew(source, tmp_path) -> None:
    library, skill_id = make_library(source, tmp_path / "library", "budget")
    store = prime_random_returns(tmp_path / "store", source)
    result = cli_in_process(
        "task_set.tasks=[reach-v3]",
        "curriculum=scratch",
        *RUN,
        "library_strict=false",
        f"library={library}",
        f"store={store}",
        f"outputs={tmp_path / 'out'}",
    )
    assert result.returncode == 0, result.stderr
    assert f"{skill_id} (reach-v3) did not reach the threshold 0.9" in result.stdout + result.stderr
    assert f"skipped: {skill_id}" in result.stdout
    summary = read_summary(store / "continual" / "scratch" / "seed0")
    assert summary.library["skipped"][0]["id"] == skill_id
    assert summary.per_task["reach-v3"].base == "scratch"
    assert len(summary.per_task["reach-v3"].attempts) == 1


def test_extending_a_finished_run_keeps_its_records_and_skills(tiny_scratch_store, tmp_path) -> None:
    # the store starts with the pair's scratch runs; the first run measures the transfers
    store, out = copy_store(tiny_scratch_store, tmp_path / "store"), tmp_path / "out"
    with_report = [a for a in RUN if a != "report_after=false"]  # the default: the store's report after the run
    first = cli_in_process("task_set=pair", *with_report, f"store={store}", f"outputs={out}")
    assert first.returncode == 0, first.stderr
    report = store / "report" / "summary.md"
    assert f"report of the whole store (matrix heatmap, trees, frontier, table): {report}" in first.stdout
    written = report.stat().st_mtime
    root = store / "continual" / "optimal" / "seed0"
    old = read_summary(root)
    kept = {
        name: digests(path)
        for name, path in (("attempts", root / "attempts"), ("skills", root / "skills"), ("runs", store / "runs"))
    }
    kept["store skills"] = digests(store / "skills")

    second = cli_in_process("task_set=demo", *RUN, f"store={store}", f"outputs={out}")
    assert second.returncode == 0, second.stderr
    assert report.stat().st_mtime == written and "report of the whole store" not in second.stdout  # report_after=false
    summary = read_summary(root)
    # what the first phase learned stays, file for file
    for name, path in (("attempts", root / "attempts"), ("skills", root / "skills"), ("runs", store / "runs")):
        now = digests(path)
        assert {k: now[k] for k in kept[name]} == kept[name], name
    now = digests(store / "skills")
    assert {k: now[k] for k in kept["store skills"]} == kept["store skills"]
    assert summary.order[:2] == old.order
    for task in PAIR:
        assert summary.per_task[task] == old.per_task[task]
    # the new task is learned in a second phase, its attempts numbered after the first phase's
    p1, p2 = summary.phases
    assert p1.tasks == old.order and p1.curriculum == old.curriculum
    assert p1.config == old.config and p2.config["task_set"]["name"] == "demo"
    assert p2.held == old.order and p2.tasks == ["window-open-v3"]
    assert p2.curriculum["learned"] == old.order
    first_new = sorted((root / "attempts").iterdir())[old.totals.attempts]
    assert first_new.name.startswith(f"{old.totals.attempts + 1:02d}_") and "window-open-v3" in first_new.name
    assert summary.totals.env_steps == p1.env_steps + p2.env_steps
    assert summary.totals.attempts == p1.attempts + p2.attempts
    assert "phase 2: 1 new task(s) (window-open-v3)" in second.stdout
    # only the missing costs: from each held skill into the new task, nothing among the old
    assert (p2.costs["library_transfer_runs"], p2.costs["new_transfer_runs"]) == (2, 0)
    assert p2.costs["transfer_runs_saved"] == 9 - 2
    held = {t: _key(root, old.per_task[t].skill) for t in PAIR}
    for task, key in held.items():
        assert (run_dir(store, f"{task}@{key}", "window-open-v3", 0) / "record.json").exists()
    learned = {t: old.per_task[t].base for t in old.order}
    expected = planned(store, DEMO, held, learned)
    assert p2.curriculum["parent"] == expected["parent"] and p2.curriculum["order"] == expected["order"]

    # rerunning either command changes nothing; a task set without the learned tasks is refused
    done = digests(root)
    for task_set in ("task_set=demo", "task_set=pair"):
        assert cli_in_process(task_set, *RUN, f"store={store}", f"outputs={out}").returncode == 0
    assert {k: v for k, v in digests(root).items() if not k.endswith(".png")} == {
        k: v for k, v in done.items() if not k.endswith(".png")
    }
    other = cli_in_process("task_set.tasks=[reach-v3,window-close-v3]", *RUN, f"store={store}", f"outputs={out}")
    assert other.returncode == 2 and "which the task set lacks" in other.stderr


def _key(root: Path, skill_id: str) -> str:
    from skill_builder.learn.library import skill_key

    return skill_key(read_json(root / "skills" / skill_id / "meta.json"))


def _record(base: str, task: str, outcome: str, cost: int | None, steps: int) -> RunRecord:
    return RunRecord(task=task, base=base, seed=0, outcome=outcome, cost=cost, env_steps=steps, threshold=0.9)


def test_library_transfers_are_the_held_tasks_edges_for_the_run() -> None:
    records = [
        _record("scratch", "push-v3", "success", 100, 100),
        _record("reach-v3", "push-v3", "success", 10, 10),  # the store's, from reach's scratch skill
        _record("reach-v3@abc", "push-v3", "rejected", None, 40),  # from the library's reach skill
        _record("reach-v3@other", "push-v3", "success", 1, 1),  # another library's: not this run's
    ]
    tasks = ["reach-v3", "push-v3"]
    store_view = edge_costs(records, tasks)
    assert store_view.loc["reach-v3", "push-v3"] == 10  # the store's own matrix is unchanged
    run_view = edge_costs(with_bases(records, {"reach-v3@abc": "reach-v3"}), tasks)
    assert run_view.loc["reach-v3", "push-v3"] == 40 + 100  # the failure, then scratch
    assert run_view.loc["scratch", "push-v3"] == 100


@pytest.mark.parametrize(
    ("meta", "reached"),
    [
        ({"outcome": "success", "success_rate": 0.92}, True),
        ({"outcome": "success"}, True),
        ({"outcome": "success", "success_rate": 0.8}, False),  # a success at a lower threshold
        ({"outcome": "budget", "success_rate": 0.5}, False),
        ({"outcome": "snapshot", "snapshot_threshold": 0.9}, True),
        ({"outcome": "snapshot", "snapshot_threshold": 0.85}, False),
    ],
)
def test_which_skills_reached_the_threshold(meta, reached) -> None:
    assert reached_threshold(meta, 0.9) is reached


def test_library_outside_the_continual_mode_is_an_error(tmp_path) -> None:
    result = cli_in_process("mode=train", "task=reach-v3", *TINY, f"library={tmp_path}", f"store={tmp_path / 'store'}")
    assert result.returncode == 2 and "library=" in result.stderr
