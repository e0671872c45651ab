"""The race per target (plan/race.py) on synthetic records whose runs are known."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pandas as pd
import pytest

from skill_builder.env.tasks import SCRATCH
from skill_builder.plan.costs import edge_costs, fill_scratch
from skill_builder.plan.curriculum import plan
from skill_builder.plan.race import (
    OUTRUN,
    Halving,
    SeedRule,
    cut,
    full_spent,
    measurement_value,
    next_measurement,
    next_measurements,
    race_steps,
    run_race,
    tree_confidence,
)
from skill_builder.store.layout import run_dir
from skill_builder.store.records import RunRecord, load_records, planning_records, read_curve, write_record

TASKS = ["a", "b", "c"]


def run(base: str, task: str, cost: int | None, end: int, seed: int = 0) -> RunRecord:
    outcome = "success" if cost is not None else "capped"
    return RunRecord(task=task, base=base, seed=seed, outcome=outcome, cost=cost, env_steps=end, threshold=0.9)


def test_the_first_to_the_threshold_stops_the_others() -> None:
    arms = [run("a", "c", 30_000, 30_000), run("b", "c", None, 100_000), run("c", "c", 50_000, 60_000)]
    assert race_steps(arms, 0.0) == [30_000, 30_000, 30_000]
    assert race_steps(arms, 0.5) == [30_000, 45_000, 45_000]
    assert race_steps(arms, math.inf) == [30_000, 100_000, 50_000]  # a success is counted to the threshold
    assert race_steps([run("a", "c", None, 80_000), run("b", "c", None, 20_000)], 0.0) == [80_000, 20_000]
    stopped = cut(arms[1], 30_000)
    assert stopped.outcome == OUTRUN and stopped.cost is None and stopped.env_steps == 30_000
    assert cut(arms[0], 30_000) == arms[0]


def test_halving_stops_the_worse_half_at_each_rung_and_the_arms_behind_scratch() -> None:
    # four arms into d; success rates known at every step: a learns fastest, c never moves
    arms = [run("a", "d", 90_000, 90_000), run("b", "d", 120_000, 120_000)]
    arms += [run("c", "d", None, 200_000), run("e", "d", None, 150_000)]
    speed = {"a": 1e-5, "b": 8e-6, "c": 0.0, "e": 2e-6}

    def signal(record: RunRecord, steps: int) -> tuple[float, ...]:
        return (min(1.0, speed[record.base] * steps),)

    # rung 20k: a, b go on (c, e stop there); rung 40k: a goes on (b stops); a reaches it at 90k
    assert race_steps(arms, 0.0, Halving(signal, 20_000)) == [90_000, 40_000, 20_000, 20_000]
    assert race_steps(arms, 0.0) == [90_000, 90_000, 90_000, 90_000]  # without halving: lockstep to a's cost
    # a lone arm that stays behind learning from scratch stops at the first rung where it is
    behind = Halving(signal, 20_000, scratch=lambda task, steps: (min(1.0, 4e-6 * steps),))
    assert race_steps([arms[3]], 0.0, behind) == [20_000]
    assert race_steps([arms[0]], 0.0, behind) == [90_000]  # ahead of scratch: runs to the threshold
    assert race_steps([arms[3]], 0.0, Halving(signal, 20_000)) == [150_000]  # no scratch arm: its own end
    with pytest.raises(ValueError, match="first > 0 and factor > 1"):
        Halving(signal, 0)
    # an arm that ends before a rung (b, rejected at 15k) drops out with its own steps; at 20k the
    # better two of a, e, c go on; the race looks for a winner at the rungs only, so by the next
    # rung (200k), where it sees that a reached the threshold at 90k, e has run to its own end
    early = [run("a", "d", 90_000, 90_000), run("b", "d", None, 15_000)]
    early += [run("e", "d", None, 150_000), run("c", "d", None, 200_000)]
    assert race_steps(early, 0.5, Halving(signal, 20_000, factor=10)) == [90_000, 15_000, 150_000, 20_000]


def _matrix(seeds: int = 1) -> list[RunRecord]:
    """Scratch is dear; a <-> b are each other's cheapest bases (a cycle), c learns best from a."""
    out = [run("scratch", t, 100_000, 100_000, s) for t in TASKS for s in range(3)]
    for s in range(seeds):
        out += [
            run("b", "a", 10_000, 10_000, s),
            run("c", "a", None, 100_000, s),
            run("a", "b", 12_000, 12_000, s),
            run("c", "b", 40_000, 40_000, s),
            run("a", "c", 20_000, 20_000, s),
            run("b", "c", 60_000, 60_000, s),
        ]
    return out


def _tree(records: list[RunRecord]) -> dict[str, str]:
    return plan(edge_costs(records, TASKS, "expected"), "optimal", tasks=TASKS).parent


def test_the_race_keeps_the_optimal_tree_when_the_cheapest_edges_form_a_cycle() -> None:
    records = _matrix()
    full = _tree(records)
    assert full["c"] == "a" and {full["a"], full["b"]} & {"scratch", "c"}  # the cycle is broken
    result = run_race(records, TASKS, 0.0, lambda recs: [(b, t) for t, b in _tree(recs).items() if b != "scratch"])
    assert _tree(result.records) == full
    assert result.spent < full_spent(records, TASKS)  # c -> a and the runner-ups stopped early
    outrun = {(r.base, r.task) for r in result.records if r.outcome == OUTRUN}
    assert ("c", "a") in outrun and ("b", "c") in outrun
    assert all(r.outcome != OUTRUN for r in result.records if full.get(r.task) == r.base)  # the tree is complete


def test_extra_seeds_only_for_the_edges_the_tree_chooses() -> None:
    records = _matrix(seeds=3)

    def edges(recs: list[RunRecord]) -> list[tuple[str, str]]:
        return [(b, t) for t, b in _tree(recs).items() if b != "scratch"]

    result = run_race(records, TASKS, 0.0, edges, first_seeds=1)
    tree = _tree(result.records)
    assert tree == _tree(records)
    seeds = {(r.base, r.task): set() for r in result.records if r.base != "scratch"}
    for r in result.records:
        if r.base != "scratch":
            seeds[(r.base, r.task)].add(r.seed)
    assert all(seeds[(b, t)] == {0, 1, 2} for t, b in tree.items() if b != "scratch")
    assert all(s == {0} for e, s in seeds.items() if tree.get(e[1]) != e[0])


def test_the_seed_rule_asks_for_the_edge_whose_next_seed_can_change_the_tree() -> None:
    # one seed per edge; into b, a (30k) and c (33k) are near equals; a -> c failed once
    records = [run("scratch", t, 100_000, 100_000, s) for t in TASKS for s in range(3)]
    records += [run("a", "b", 30_000, 30_000), run("c", "b", 33_000, 33_000), run("b", "a", 90_000, 90_000)]
    records += [run("a", "c", None, 40_000), run("b", "c", 50_000, 50_000), run("c", "a", 95_000, 95_000)]
    records += [run("a", "b", 28_000, 28_000, 1), run("a", "b", 31_000, 31_000, 2)]  # seeds for the cost spread

    def weights(recs: list[RunRecord]) -> pd.DataFrame:
        return edge_costs(recs, TASKS, "expected")

    doubt = tree_confidence(records, TASKS, weights(records), SeedRule())
    assert doubt.tree.parent["b"] == "a" and 0 < doubt.probability < 1 and doubt.regret > 0
    everything = {(b, t): [1, 2] for b in TASKS for t in TASKS if b != t}
    base, target, seed, why = next_measurement(records, TASKS, weights, SeedRule(min_gain=0.0), everything)
    assert (base, target) in doubt.pivotal and seed == 1 and "expected to lower the plan's total" in why
    gain = measurement_value(records, TASKS, weights, (base, target), 1, SeedRule())
    assert gain > 0 and all(measurement_value(records, TASKS, weights, e, 1, SeedRule()) <= gain for e in doubt.pivotal)
    # with jobs to fill, the most valuable edges in doubt, each once, the best first
    picks = next_measurements(records, TASKS, weights, SeedRule(min_gain=0.0), everything, n=len(everything))
    assert picks[0][:2] == (base, target) and len({p[:2] for p in picks}) == len(picks) <= len(doubt.pivotal)
    # a measurement no outcome of which can change the tree is worth nothing
    assert measurement_value(records, TASKS, weights, ("b", "a"), 1, SeedRule()) <= gain
    # not worth its least gain, or nothing left to measure where the doubt lies: no measurement
    assert next_measurement(records, TASKS, weights, SeedRule(min_gain=1.0), everything) is None
    assert next_measurement(records, TASKS, weights, SeedRule(min_gain=0.0), {e: [] for e in everything}) is None
    with pytest.raises(ValueError, match="min_gain >= 0"):
        SeedRule(min_gain=-0.1)


def test_posterior_seeds_go_only_where_the_tree_is_in_doubt() -> None:
    records = _matrix(seeds=3)

    def edges(recs: list[RunRecord]) -> list[tuple[str, str]]:
        return [(b, t) for t, b in _tree(recs).items() if b != "scratch"]

    def weights(recs: list[RunRecord]) -> pd.DataFrame:
        return edge_costs(recs, TASKS, "expected")

    lax = run_race(records, TASKS, 0.0, edges, first_seeds=1, seeds=(SeedRule(min_gain=1.0), weights))
    assert {r.seed for r in lax.records if r.base != "scratch"} == {0}  # never in doubt: no extra seed
    strict = run_race(records, TASKS, 0.0, edges, first_seeds=1, seeds=(SeedRule(min_gain=0.0), weights))
    assert _tree(strict.records) == _tree(records)
    extra = {(r.base, r.task) for r in strict.records if r.seed > 0 and r.base != "scratch"}
    tree_rule = run_race(records, TASKS, 0.0, edges, first_seeds=1)  # every seed of the tree's edges
    assert extra and lax.spent < strict.spent < tree_rule.spent
    # here the seeds go to the tree's own edges: nothing else can change it
    assert extra <= {(b, t) for t, b in _tree(records).items() if b != "scratch"}


# --------------------------------------------------------------------------- the race, run for real


def _write_arm(store, base: str, target: str, success: list[float], outcome: str = "paused", cost=None) -> None:
    steps = [10_000 * (i + 1) for i in range(len(success))]
    curve = pd.DataFrame({"env_steps": steps, "episodes": steps, "success_rate": success, "mean_return": success})
    record = RunRecord(task=target, base=base, seed=0, outcome=outcome, cost=cost, env_steps=steps[-1], threshold=0.9)
    write_record(run_dir(store, base, target, 0), record, curve)


def test_a_rung_halves_the_race_and_drops_arms_behind_scratch(tmp_path) -> None:
    from skill_builder.config import RaceConfig
    from skill_builder.learn.race import Race, _decide

    settings = SimpleNamespace(store=tmp_path)
    _write_arm(tmp_path, SCRATCH, "d", [0.0, 0.2])  # the target's scratch curve: 0.2 at 20k
    for base, success in {"a": [0.0, 0.5], "b": [0.1, 0.3], "c": [0.0, 0.1], "e": [0.0, 0.0]}.items():
        _write_arm(tmp_path, base, "d", success)
    race = Race("d", 0, ["a", "b", "c", "e"])
    _decide(settings, race, 20_000, RaceConfig(vs_scratch=False))
    assert race.alive == ["a", "b"] and set(race.stops) == {"c", "e"}  # the better half goes on
    assert race.stops["e"] == (20_000, "halving at 20,000 env steps: ranked 4 of 4")
    race = Race("d", 0, ["a", "b", "c", "e"])
    _decide(settings, race, 20_000, RaceConfig(vs_scratch=True))
    assert race.alive == ["a", "b"]  # both at or above the scratch curve's 0.2
    race = Race("d", 0, ["c", "e"])
    _decide(settings, race, 20_000, RaceConfig(vs_scratch=True))
    assert race.alive == [] and race.stops["c"][1] == "behind the scratch curve at 20,000 env steps"


def test_a_resumed_race_takes_the_same_decision_on_the_arms_it_stopped(tmp_path) -> None:
    from skill_builder.config import RaceConfig
    from skill_builder.learn.race import Race, _decide, _mark_outrun

    settings = SimpleNamespace(store=tmp_path)
    for base, success in {"a": [0.0, 0.5], "b": [0.1, 0.3], "c": [0.0, 0.1], "e": [0.0, 0.0]}.items():
        _write_arm(tmp_path, base, "d", success)
    first = Race("d", 0, ["a", "b", "c", "e"])
    _decide(settings, first, 20_000, RaceConfig(vs_scratch=False))
    stopped = dict(first.stops)
    _mark_outrun(settings, first)  # c and e are now outrun, as a killed race leaves them
    again = Race("d", 0, ["a", "b", "c", "e"])
    _decide(settings, again, 20_000, RaceConfig(vs_scratch=False))
    assert again.alive == first.alive == ["a", "b"] and again.stops == stopped


def test_a_finished_race_run_again_trains_nothing(tmp_path) -> None:
    """Every continual seed after the first races the store again: over a finished race's records
    (the winner and a run carried to its end, past the rung they were ranked at) the same
    decisions are taken, and no arm goes on."""
    from skill_builder.config import RaceConfig
    from skill_builder.learn.dispatch import Dispatcher, RunKey
    from skill_builder.learn.race import Race, _decide, run_races

    settings, cfg = SimpleNamespace(store=tmp_path), RaceConfig(vs_scratch=False, first_rung=20_000, margin=0.25)
    for base, success in {"a": [0.0, 0.5], "b": [0.1, 0.3], "c": [0.0, 0.1], "e": [0.0, 0.0]}.items():
        _write_arm(tmp_path, base, "d", success)
    fresh = Race("d", 0, ["a", "b", "c", "e"])
    _decide(settings, fresh, 20_000, cfg)
    # the race's end: a won at 30k, b stopped at the next rung (40k, past the margin), c and e at the first
    _write_arm(tmp_path, "a", "d", [0.0, 0.5, 0.95], outcome="success", cost=30_000)
    _write_arm(tmp_path, "b", "d", [0.1, 0.3, 0.4, 0.5], outcome=OUTRUN)
    for base, success in {"c": [0.0, 0.1], "e": [0.0, 0.0]}.items():
        _write_arm(tmp_path, base, "d", success, outcome=OUTRUN)
    again = Race("d", 0, ["a", "b", "c", "e"])
    _decide(settings, again, 20_000, cfg)
    assert again.alive == fresh.alive == ["a", "b"] and again.stops == fresh.stops

    class NoTraining(Dispatcher):
        def run(self, wants, *_, **__):
            wants = list(wants)
            assert not self.todo(wants), f"a finished race trained {self.todo(wants)}"
            return []

    settings.force = False
    run_races(NoTraining(settings), [Race("d", 0, ["a", "b", "c", "e"])], cfg, RunKey)


def test_a_winner_ends_its_race_and_the_others_go_on_to_the_margin(tmp_path) -> None:
    from skill_builder.config import RaceConfig
    from skill_builder.learn.race import Race, _decide

    _write_arm(tmp_path, "a", "d", [0.5, 0.95], outcome="success", cost=20_000)
    _write_arm(tmp_path, "b", "d", [0.1, 0.3])
    race = Race("d", 0, ["a", "b"])
    _decide(SimpleNamespace(store=tmp_path), race, 20_000, RaceConfig(margin=0.5))
    assert race.alive == [] and race.stops == {"b": (30_000, "outrun by a (threshold at 20,000 env steps, margin 0.5)")}


def test_the_online_race_measures_the_tree_and_a_stopped_run_goes_on_later(tiny_scratch_store, tmp_path) -> None:
    from skill_builder.config import RaceConfig
    from skill_builder.learn.dispatch import Dispatcher
    from skill_builder.learn.jobs import run_transfer
    from skill_builder.learn.race import ensure_race

    from .conftest import copy_store, tiny_settings

    store = copy_store(tiny_scratch_store, tmp_path / "store")
    settings = tiny_settings(store)
    ensure_race(Dispatcher(settings), [0], RaceConfig(first_rung=2000))
    weights = fill_scratch(edge_costs(planning_records(store), settings.tasks, "expected"), settings.budget.max_steps)
    tree = plan(weights, "optimal", tasks=settings.tasks)
    records = {r.pair: r for r in load_records(store)[0] if r.base != SCRATCH}
    assert set(records) == {"reach-v3->drawer-close-v3", "drawer-close-v3->reach-v3"}
    stopped = [pair for pair, r in records.items() if r.outcome == OUTRUN]
    assert stopped, "no arm was stopped: the test's rungs no longer make the race stop one"
    for pair in stopped:
        base, target = pair.split("->")
        assert tree.parent[target] != base  # the tree stands on complete runs only
        assert records[pair].env_steps in (2000, 4000) and "scratch curve" in records[pair].stopped_by
    # a later run that asks for the whole budget carries a stopped run on from its checkpoint
    base, target = stopped[0].split("->")
    after = run_transfer(settings, base, target, 0)
    assert after.outcome != OUTRUN and after.env_steps > records[stopped[0]].env_steps and after.stopped_by is None
    assert read_curve(run_dir(store, base, target, 0))["env_steps"].is_monotonic_increasing


def test_an_extra_seed_runs_to_its_end_and_says_why(tiny_scratch_store, tmp_path) -> None:
    """The online rule on records whose costs are set by hand (tiny runs never reach the
    threshold): scratch costs 4,000 on seeds 0-1, reach -> drawer-close succeeded cheaply on seed 0
    and drawer-close -> reach failed. The pick trains for real from the seed-1 skill,
    to its end, and its record says why; the step budget stops the rule after it."""
    from dataclasses import replace

    from skill_builder.learn.dispatch import Dispatcher
    from skill_builder.learn.jobs import run_scratch
    from skill_builder.learn.race import Extra, add_seeds, open_runs
    from skill_builder.plan.costs import fill_scratch
    from skill_builder.store.records import planning_records, read_record

    from .conftest import copy_store, tiny_settings

    store = copy_store(tiny_scratch_store, tmp_path / "store")
    settings = tiny_settings(store)
    pair = ["reach-v3", "drawer-close-v3"]
    for task in pair:
        run_scratch(settings, task, 1)
        for seed in (0, 1):
            folder = run_dir(store, "scratch", task, seed)
            r = read_record(folder)
            hand = replace(r, outcome="success", cost=4000, threshold_steps={"0.9": 4000}, snapshots={"0.9": r.skill})
            write_record(folder, hand, read_curve(folder))
    for base, target, cost, end in (
        ("reach-v3", "drawer-close-v3", 2000, 2000),
        ("drawer-close-v3", "reach-v3", None, 3000),
    ):
        folder = run_dir(store, "scratch", target, 0)
        write_record(run_dir(store, base, target, 0), run(base, target, cost, end), read_curve(folder))

    def weights(recs: list[RunRecord]) -> pd.DataFrame:
        return fill_scratch(edge_costs(recs, pair, "expected"), settings.budget.max_steps)

    edges = [(b, t) for t in pair for b in pair if b != t]
    assert open_runs(settings, edges, [0, 1]) == {e: [1] for e in edges}
    extra = Extra(lambda: planning_records(store), weights, lambda: open_runs(settings, edges, [0, 1]))
    add_seeds(Dispatcher(settings), SeedRule(min_gain=0.0, budget=1), extra, lambda: [])
    seeded = [r for r in load_records(store)[0] if r.base != SCRATCH and r.seed == 1]
    assert len(seeded) == 1, "the budget of one env step allows one extra run"
    assert seeded[0].outcome not in ("paused", OUTRUN) and "extra seed" in seeded[0].scheduled_by


def test_each_targets_first_rung_can_be_a_share_of_its_scratch_cost(tiny_scratch_store) -> None:
    from skill_builder.config import RaceConfig
    from skill_builder.learn.jobs import scratch_cost
    from skill_builder.learn.race import first_rung

    from .conftest import tiny_settings

    settings = tiny_settings(tiny_scratch_store)
    cost = scratch_cost(settings, "reach-v3")  # the tiny run never reached 0.9: its steps, censored
    assert cost == 5000
    assert first_rung(settings, "reach-v3", RaceConfig(first_rung=3000)) == 3000
    assert first_rung(settings, "reach-v3", RaceConfig(first_rung_share=0.5)) == 3000  # whole rollouts of 1,000
    assert first_rung(settings, "reach-v3", RaceConfig(first_rung_share=0.05)) == 1000  # a rollout at least
    assert first_rung(settings, "window-open-v3", RaceConfig(first_rung=3000, first_rung_share=0.5)) == 3000


@pytest.mark.slow
def test_matrix_mode_races_the_matrix_when_asked(tiny_scratch_store, tmp_path) -> None:
    """`mode=matrix matrix_schedule=race` measures by racing, then writes the matrices; no continual run."""
    from skill_builder.store.layout import run_dirs

    from .conftest import TINY, cli_in_process, copy_store

    store = copy_store(tiny_scratch_store, tmp_path / "store")
    args = ("mode=matrix", "task_set=pair", *TINY, "matrix_schedule=race", "race.first_rung=2000", f"store={store}")
    result = cli_in_process(*args)
    assert result.returncode == 0, result.stderr
    transfers = [d for d in run_dirs(store) if not d.parent.name.startswith("scratch__")]
    assert len(transfers) == 2 and (store / "matrix" / "expected.csv").exists()
    assert not (store / "continual").exists()
