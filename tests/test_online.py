"""The online curriculum's decisions (plan/online.py) on hand-made records."""

from __future__ import annotations

from skill_builder.config import OnlineConfig
from skill_builder.env.tasks import SCRATCH
from skill_builder.plan.online import PROBE_STEPS, choose_candidates, next_task, race_task
from skill_builder.store.records import RunRecord


def run(base: str, cost: int | None, end: int, task: str = "t") -> RunRecord:
    return RunRecord(task, base, 0, "success" if cost is not None else "budget", cost, end, 0.9)


def test_the_candidates_are_the_best_probes_above_the_gate() -> None:
    probes = {"a": (0.0, 10.0), "b": (0.5, 1.0), "c": (0.5, 3.0), "d": (0.0, 50.0)}
    assert choose_candidates(probes, OnlineConfig(candidates=3, min_probe=-1.0)) == ["c", "b", "d"]
    assert choose_candidates(probes, OnlineConfig(candidates=3, min_probe=0.0)) == ["c", "b"]
    assert choose_candidates(probes, OnlineConfig(candidates=0)) == []


def test_the_least_known_task_comes_first() -> None:
    probes = {("a", "x"): (0.9, 1.0), ("a", "y"): (0.1, 1.0), ("b", "y"): (0.2, 0.0), ("b", "x"): (0.0, 0.0)}
    assert next_task(["x", "y", "z"], probes, OnlineConfig(order="least_known")) == "z"  # no probe: least known
    assert next_task(["x", "y"], probes, OnlineConfig(order="least_known")) == "y"
    assert next_task(["x", "y"], probes, OnlineConfig(order="given")) == "x"


def test_a_live_scratch_arm_stops_a_hopeless_transfer_and_wins() -> None:
    """The transfer never learns; at the first rung it is behind the scratch arm and stops there,
    and the scratch arm runs on to the threshold: the task is learned from scratch, and the
    transfer cost only the rung's steps and the probe of the skill not raced."""
    arms = {"a": run("a", None, 200_000), "b": run("b", None, 200_000), SCRATCH: run(SCRATCH, 60_000, 60_000)}
    signals = {"a": (0.0, 1.0), "b": (0.0, 0.5), SCRATCH: (0.2, 5.0)}
    rule = OnlineConfig(candidates=1, first_rung=20_000)
    out = race_task("t", arms, {"a": (0.1, 1.0), "b": (0.0, 1.0)}, rule, lambda r, _: signals[r.base])
    assert out.base == SCRATCH and out.arm_steps == {"a": 20_000, SCRATCH: 60_000}
    assert out.probe_steps == PROBE_STEPS and out.env_steps == 80_000 + PROBE_STEPS


def test_a_transfer_that_reaches_the_threshold_first_wins_and_the_scratch_arm_stops_at_the_margin() -> None:
    arms = {"a": run("a", 30_000, 30_000), SCRATCH: run(SCRATCH, 100_000, 100_000)}
    rule = OnlineConfig(candidates=1, first_rung=40_000, margin=0.5)
    out = race_task("t", arms, {"a": (0.5, 1.0)}, rule, lambda r, _: (0.0, 0.0))
    assert out.base == "a" and out.arm_steps == {"a": 30_000, SCRATCH: 45_000} and out.probe_steps == 0


def test_with_no_winner_the_scratch_arm_is_carried_on_to_its_end() -> None:
    """Halving stops the scratch arm behind a transfer that then fails: the task is still learned,
    from scratch, its run carried on to the end it has."""
    arms = {"a": run("a", None, 50_000), SCRATCH: run(SCRATCH, None, 200_000)}
    signals = {"a": (0.5, 9.0), SCRATCH: (0.0, 1.0)}
    out = race_task(
        "t", arms, {"a": (0.5, 1.0)}, OnlineConfig(candidates=1, first_rung=10_000), lambda r, _: signals[r.base]
    )
    assert out.base == SCRATCH and out.arm_steps == {"a": 50_000, SCRATCH: 200_000}
