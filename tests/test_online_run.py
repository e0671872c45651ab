"""The online curriculum run for real (learn/online.py): tiny PPO on real Meta-World, through the CLI."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from skill_builder.store.layout import run_dir
from skill_builder.store.records import read_record, write_record
from skill_builder.store.summary import ContinualSummary, read_summary

from .conftest import TINY, cli, cli_in_process, copy_store, kill_9_once

# the tasks in the pair's order: reach-v3, then drawer-close-v3, whose probe is reach-v3's skill;
# a probe is the transfer's 1,000-step warm-up (TINY), the rungs are at 2,000 and 4,000 env steps
ONLINE = [
    "curriculum=online",
    "task_set=pair",
    *TINY,
    "evaluation.episodes=1",
    "curriculum.online.first_rung=2000",
    "curriculum.online.min_probe=-1",  # race the held skill whatever its probe
]


def _hopeless_store(source: Path, dest: Path) -> Path:
    """A copy of the tiny scratch store whose drawer-close scratch curve no transfer can match."""
    store = copy_store(source, dest)
    folder = run_dir(store, "scratch", "drawer-close-v3", 0)
    curve = pd.DataFrame({"env_steps": [1000, 2000], "success_rate": [1.0, 1.0], "mean_return": [1e9, 1e9]})
    write_record(folder, read_record(folder), curve)
    return store


@pytest.fixture(scope="module")
def online_run(tmp_path_factory, tiny_scratch_store) -> tuple[Path, ContinualSummary]:
    store = _hopeless_store(tiny_scratch_store, tmp_path_factory.mktemp("online") / "store")
    result = cli_in_process(*ONLINE, f"store={store}")
    assert result.returncode == 0, result.stderr
    assert "end to end" in result.stdout
    return store, read_summary(store / "continual" / "online" / "seed0")


def test_a_live_scratch_arm_stops_a_hopeless_transfer(online_run) -> None:
    store, summary = online_run
    (arm, scratch) = summary.per_task["drawer-close-v3"].attempts
    assert (arm.base, arm.outcome, arm.env_steps) == ("reach-v3", "outrun", 2000)
    transfer = read_record(store / "continual" / "online" / "seed0" / arm.run_dir)
    assert transfer.outcome == "outrun" and transfer.env_steps == 2000
    assert "behind the scratch curve at 2,000" in transfer.stopped_by
    assert scratch.base == "scratch" and summary.per_task["drawer-close-v3"].base == "scratch"
    # the scratch arm is the store's scratch run of the seed: the run the scratch rule reuses
    root = store / "continual" / "online" / "seed0"
    assert (root / scratch.run_dir).resolve() == run_dir(store, "scratch", "drawer-close-v3", 0).resolve()


def test_every_probe_and_arm_is_counted(online_run) -> None:
    store, summary = online_run
    root = store / "continual" / "online" / "seed0"
    (probe,) = summary.per_task["drawer-close-v3"].probes
    assert probe["base"] == "reach-v3" and probe["raced"] and probe["env_steps"] == 1000
    assert read_record(root / probe["run_dir"]).jumpstart["episodes"] > 0
    assert summary.per_task["reach-v3"].probes == []  # nothing was held yet
    for task, result in summary.per_task.items():
        unraced = sum(p["env_steps"] for p in result.probes if not p["raced"])
        assert result.env_steps == sum(a.env_steps for a in result.attempts) + unraced, task
        for a in result.attempts:  # each run named went at least as far as the steps counted
            assert read_record(root / a.run_dir).env_steps >= a.env_steps
    t = summary.totals
    assert t.env_steps == sum(r.env_steps for r in summary.per_task.values()) == 5000 + 2000 + 5000
    assert t.measurement == 0 and t.end_to_end == t.env_steps and summary.basis == []
    assert summary.order == ["reach-v3", "drawer-close-v3"]


def test_kill_9_in_an_online_run_reruns_to_the_same_result(online_run, tiny_scratch_store, tmp_path) -> None:
    _, whole = online_run
    store = _hopeless_store(tiny_scratch_store, tmp_path / "store")
    args = [*ONLINE, f"store={store}"]

    def ready() -> bool:
        return bool(list((store / "runs").glob("reach-v3@*__drawer-close-v3/seed0")))

    # somewhere in the probe or the race
    kill_9_once(args, ready, "the run ended before its probe began", jitter=3.0)
    result = cli(*args)
    assert result.returncode == 0, result.stderr
    again = read_summary(store / "continual" / "online" / "seed0")
    assert again.order == whole.order and again.totals.env_steps == whole.totals.env_steps
    for task in whole.tasks:
        assert [a.to_dict() for a in again.per_task[task].attempts] == [
            a.to_dict() for a in whole.per_task[task].attempts
        ]


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["curriculum.online.first_rung=1000"], "curriculum.online.first_rung=1000 must exceed transfer.warmup_steps"),
        (["curriculum.online.order=best"], "allowed: given, least_known"),
        (["curriculum.online.factor=1"], "curriculum.online.factor=1"),
        (["transfer.warmup=false"], "set transfer.warmup=true"),
        (["mode=plan"], "curriculum.rule=online has no plan before its run"),
    ],
)
def test_bad_online_settings_are_one_line_errors(overrides, message, tmp_path) -> None:
    result = cli_in_process(*ONLINE, f"store={tmp_path / 'store'}", *overrides)
    assert result.returncode == 2 and message in result.stderr, result.stderr
    assert not (tmp_path / "store").exists()


def test_an_online_run_from_a_library_probes_and_races_its_skill(tiny_scratch_store, tmp_path) -> None:
    """`library=PATH`: reach-v3 is held from step 0, never retrained; drawer-close-v3 is learned
    with the library's skill probed and raced beside the scratch arm."""
    from .test_library import make_library

    library, skill_id = make_library(tiny_scratch_store, tmp_path / "library")
    store = copy_store(tiny_scratch_store, tmp_path / "store", tasks=("drawer-close-v3",))
    result = cli_in_process(*ONLINE, f"library={library}", f"store={store}", "jobs=2")
    assert result.returncode == 0, result.stderr
    summary = read_summary(store / "continual" / "online" / "seed0")
    reach, drawer = summary.per_task["reach-v3"], summary.per_task["drawer-close-v3"]
    assert (reach.base, reach.attempts, reach.env_steps, reach.skill) == ("library", [], 0, skill_id)
    assert not (store / "runs" / "scratch__reach-v3").exists()
    (probe,) = drawer.probes
    assert probe["base"] == "reach-v3" and probe["raced"]
    assert [a.base for a in drawer.attempts] == ["reach-v3", "scratch"]
    assert summary.totals.library_tasks == 1 and summary.order == ["reach-v3", "drawer-close-v3"]
    assert summary.totals.env_steps == drawer.env_steps == sum(a.env_steps for a in drawer.attempts)


def test_the_held_out_check_evaluates_each_skill_once_per_goal(online_run, tmp_path) -> None:
    """tools/held_out.py on the online run's skills: one episode per goal variation in each
    mode, its steps counted, each skill cached by its key (a rerun evaluates nothing)."""
    import importlib.util

    from .conftest import ROOT

    spec = importlib.util.spec_from_file_location("held_out", ROOT / "tools" / "held_out.py")
    held_out = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(held_out)
    store = copy_store(online_run[0], tmp_path / "store")
    assert held_out.main([str(store), "--rules", "online", "--goals", "2"]) == 0
    frame = pd.read_csv(store / "held_out.csv")
    assert sorted(frame.task) == ["drawer-close-v3", "reach-v3"]
    assert frame.stochastic.between(0, 1).all() and (frame.env_steps == 2 * 2 * 500).all()
    cached = sorted((store / "held_out").glob("*.json"))
    assert len(cached) == 2
    before = [p.stat().st_mtime for p in cached]
    assert held_out.main([str(store), "--rules", "online", "--goals", "2"]) == 0
    assert [p.stat().st_mtime for p in cached] == before
