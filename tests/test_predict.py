"""The predictive simulation of the continual learner (plan/predict.py) on records whose outcome is known."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from skill_builder.plan.costs import edge_costs
from skill_builder.plan.curriculum import plan, validate_matrix
from skill_builder.plan.predict import Model
from skill_builder.store.records import RunRecord

TASKS = ["a", "b", "c"]


def run(base: str, task: str, cost: int | None, end: int, seed: int = 0) -> RunRecord:
    outcome = "success" if cost is not None else "rejected"
    return RunRecord(task=task, base=base, seed=seed, outcome=outcome, cost=cost, env_steps=end, threshold=0.9)


def _store(extra: list[RunRecord] = ()) -> list[RunRecord]:
    scratch = [
        run("scratch", "a", 50_000, 50_000),
        run("scratch", "b", 80_000, 80_000),
        run("scratch", "c", 60_000, 60_000),
    ]
    edges = [run("a", "b", 20_000, 20_000, s) for s in range(3)] + [run("a", "c", 30_000, 30_000, s) for s in range(3)]
    edges += [run("b", "c", None, 25_000, s) for s in range(3)] + [run("c", "a", None, 10_000, s) for s in range(3)]
    return scratch + edges + list(extra)


def test_certain_edges_give_the_deterministic_prediction_exactly() -> None:
    records = _store()
    weights = edge_costs(records, TASKS, "expected")
    deterministic = plan(weights, "optimal", tasks=TASKS).predicted_cost
    prediction = Model(records, TASKS, prior_strength=0.0).simulate(weights, "optimal", draws=50, seed=3)
    assert np.all(prediction.totals == deterministic) and deterministic == 50_000 + 20_000 + 30_000


def test_an_uncertain_edge_widens_the_interval_and_a_failure_is_paid_then_replanned() -> None:
    records = _store()
    weights = edge_costs(records, TASKS, "expected")
    prediction = Model(records, TASKS, prior_strength=2.0).simulate(weights, "optimal", draws=400, seed=0)
    lo90, hi90 = prediction.interval(0.9)
    assert lo90 == 100_000  # both transfers succeed: the deterministic total
    # a failed a -> b pays its borrowed failure steps, then b comes from scratch (80k) or c
    assert hi90 > 100_000 and prediction.mean > 100_000
    assert prediction.totals.max() <= 50_000 + 2 * 80_000 + 2 * 60_000


def test_a_seeded_simulation_is_reproducible() -> None:
    records = _store()
    weights = edge_costs(records, TASKS, "expected")
    model = Model(records, TASKS)
    first, again = model.simulate(weights, "optimal", 100, seed=7), model.simulate(weights, "optimal", 100, seed=7)
    assert np.array_equal(first.totals, again.totals)
    assert not np.array_equal(first.totals, model.simulate(weights, "optimal", 100, seed=8).totals)


class _Forgetful(dict):
    """A plan cache that never finds a plan: every state is planned afresh."""

    def __contains__(self, key: object) -> bool:
        return False


@pytest.mark.parametrize("rule", ["optimal", "pessimal", "random", "random_informed"])
def test_the_simulation_keeps_a_plan_per_state_and_pays_what_planning_every_state_afresh_pays(rule: str) -> None:
    records = _store([run("a", "b", None, 15_000, 3), run("b", "a", 40_000, 40_000)])
    weights = edge_costs(records, TASKS, "expected")
    model = Model(records, TASKS)
    kept = model.simulate(weights, rule, 300, seed=5).totals
    C = validate_matrix(weights, TASKS)
    streams = np.random.SeedSequence(5).spawn(300)
    afresh = [model._one(C, rule, np.random.default_rng(s), 5, _Forgetful()) for s in streams]
    assert np.array_equal(kept, afresh)
    assert len(set(afresh)) > 2  # failures and re-plans happen: the states differ between runs


def test_the_model_reads_the_records_at_the_plan_s_threshold() -> None:
    from dataclasses import replace

    strict = [replace(r, threshold_steps={"0.95": None if r.cost is None else r.cost + 5_000}) for r in _store()]
    weights = edge_costs(strict, TASKS, "expected", threshold=0.95)
    model = Model(strict, TASKS, prior_strength=0.0, threshold=0.95)
    assert model.scratch["a"] == [55_000] and model.edge("a", "b").costs == [25_000] * 3
    prediction = model.simulate(weights, "optimal", draws=20, seed=0)
    assert np.all(prediction.totals == 55_000 + 25_000 + 35_000)  # the deterministic total at 0.95
    assert Model(strict, TASKS).scratch["a"] == [50_000]  # None: each record's own threshold


def test_the_posterior_reads_three_of_three_as_likely_and_moves_with_a_new_attempt() -> None:
    model = Model(_store(), TASKS, prior_strength=2.0)
    assert model.pooled == 0.5 and abs(model.posterior_mean("a", "b") - 0.8) < 1e-12  # (2 x 0.5 + 3) / 5
    after = Model(_store([run("a", "b", None, 15_000, seed=3)]), TASKS, prior_strength=2.0)
    assert after.posterior_mean("a", "b") < model.posterior_mean("a", "b")
    assert abs(after.posterior_mean("a", "b") - (2 * after.pooled + 3) / 6) < 1e-12


def test_the_cheapest_tree_under_the_posterior_avoids_a_cheap_edge_whose_failure_is_dear() -> None:
    # a -> b succeeded once (10k, against 100k from scratch): Edmonds on the point estimates
    # takes it; but transfers here fail two times in three, and a failure spends 150k before it
    # is given up, so the learner pays less, on average, by learning b from scratch
    records = [run("scratch", "a", 100_000, 100_000), run("scratch", "b", 100_000, 100_000)]
    records += [run("a", "b", 10_000, 10_000)] + [run("b", "a", None, 150_000, s) for s in range(2)]
    tasks = ["a", "b"]
    weights = edge_costs(records, tasks, "expected")
    assert plan(weights, "optimal", tasks=tasks).parent == {"a": "scratch", "b": "a"}
    ranked = Model(records, tasks, prior_strength=2.0).cheapest(weights, draws=400)
    assert ranked[0][0].parent == {"a": "scratch", "b": "scratch"}
    assert {tuple(sorted(t.parent.items())) for t, _ in ranked} >= {(("a", "scratch"), ("b", "a"))}
    # certain edges: the simulated cheapest is Edmonds's tree
    certain = Model(_store(), TASKS, prior_strength=0.0).cheapest(edge_costs(_store(), TASKS, "expected"), draws=20)
    assert certain[0][0].parent == plan(edge_costs(_store(), TASKS, "expected"), "optimal", tasks=TASKS).parent


def test_every_candidate_tree_is_priced_on_the_point_estimate_weights() -> None:
    records = _store([run("b", "a", 45_000, 45_000), run("c", "b", 60_000, 60_000)])
    weights = validate_matrix(edge_costs(records, TASKS, "expected"), TASKS)
    trees = Model(records, TASKS).candidates(weights, draws=30, seed=0)
    assert len(trees) > 3  # Edmonds, its neighbours and trees of drawn matrices
    for tree in trees:
        costs = [weights.at[tree.parent[t], t] for t in tree.order]
        assert [c for _, _, c in tree.edges] == costs and tree.predicted_cost == pytest.approx(sum(costs))


def test_mode_plan_prints_the_predictive_distribution_and_the_simulated_cheapest_tree(tmp_path) -> None:
    from skill_builder.store.files import read_json

    from .conftest import ROOT, cli_in_process

    store = ROOT / "results" / "demo_prediction"  # committed records, only read
    result = cli_in_process(
        "mode=plan", f"store={store}", "curriculum.draws=200", "logger=disabled", f"outputs={tmp_path}"
    )
    assert result.returncode == 0, result.stderr
    assert "predictive distribution (200 simulated runs, prior strength 2)" in result.stdout
    (path,) = tmp_path.rglob("curriculum.json")
    saved = read_json(path)
    cheapest = saved["simulated_cheapest"]
    assert cheapest["line"] in result.stdout and cheapest["same_as_edmonds"] == (cheapest["parent"] == saved["parent"])
    # the Edmonds tree, simulated as a candidate, is the rule's own prediction: the same runs
    assert cheapest["edmonds_mean"] == pytest.approx(saved["prediction"]["mean"], rel=1e-12)


def test_planner_simulated_starts_the_continual_run_on_the_cheapest_tree(tmp_path) -> None:
    """curriculum.planner=simulated: the first tree is the simulated learner's cheapest, here not
    Edmonds's (the store of the test above, on two MT10 tasks)."""
    from hydra import compose, initialize_config_dir

    from skill_builder.config import CONF_DIR, register
    from skill_builder.learn.jobs import Settings
    from skill_builder.learn.planning import ContinualPlan, PlanOptions, record_weights
    from skill_builder.learn.start import Start
    from skill_builder.store.layout import run_dir
    from skill_builder.store.records import planning_records, write_record

    a, b = "reach-v3", "drawer-close-v3"
    store = tmp_path / "store"
    runs = [run("scratch", a, 100_000, 100_000), run("scratch", b, 100_000, 100_000), run(a, b, 10_000, 10_000)]
    runs += [run(b, a, None, 150_000, s) for s in range(2)]
    for r in runs:
        write_record(run_dir(store, r.base, r.task, r.seed), r, pd.DataFrame({"env_steps": [r.env_steps]}))
    register()
    overrides = ["task_set=pair", f"store={store}", "curriculum.planner=simulated", "curriculum.draws=400"]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=overrides)
    settings = Settings.from_cfg(cfg)
    weights = record_weights(planning_records(store), [a, b], "expected", settings)
    assert plan(weights, "optimal", tasks=[a, b]).parent == {a: "scratch", b: a}
    options = PlanOptions.from_cfg(cfg)
    first, prediction = ContinualPlan(settings, options, 0, Start(), weights).forecast()
    assert first.parent == {a: "scratch", b: "scratch"}
    assert prediction["draws"] == 400  # the prediction is the chosen tree's simulation
    held = Start(learned={a: "scratch"})  # a run that holds learned tasks: Edmonds plans around them
    assert ContinualPlan(settings, options, 0, held, weights).forecast() == (None, None)


def test_the_blind_random_rule_attempts_edges_no_record_measured() -> None:
    """The real learner trains a transfer the blind rule picks whether or not it was measured; the
    simulation attempts it at the pooled prior (here a certain success: prior strength 0, every
    recorded transfer succeeded) for the store's ratio to scratch (a -> b: 20k of 80k)."""
    scratch = {"a": 50_000, "b": 80_000, "c": 60_000}
    records = [run("scratch", t, c, c) for t, c in scratch.items()]
    records += [run("a", "b", 20_000, 20_000, s) for s in range(3)]
    weights = edge_costs(records, TASKS, "expected")
    totals = Model(records, TASKS, prior_strength=0.0).simulate(weights, "random", draws=200, seed=0).totals
    options = [{c, c / 4} for c in scratch.values()]  # from scratch, or an unmeasured transfer
    possible = {x + y + z for x in options[0] for y in options[1] for z in options[2]}
    assert set(totals) <= possible and totals.min() < sum(scratch.values()) - 60_000  # a transfer paid a quarter
    # no prior and no attempt: an unmeasured edge succeeds at the store's rate, not surely
    model = Model(_store(), TASKS, prior_strength=0.0)
    rng = np.random.default_rng(0)
    wins = [model.draw_attempt("b", "a", 50_000, rng)[0] for _ in range(400)]
    assert model.posterior_mean("b", "a") == model.pooled == 0.5 and 0.4 < np.mean(wins) < 0.6


def test_the_fitted_prior_strength_tells_all_or_nothing_edges_from_edges_alike() -> None:
    tasks = ["a", "b", "c", "d"]
    scratch = [run("scratch", t, 50_000, 50_000) for t in tasks]
    pairs = [(b, t) for b in tasks for t in tasks if b != t]

    def edges(successes: list[int]) -> list[RunRecord]:  # each edge 4 attempts, `successes[i]` of them succeed
        return [
            run(b, t, 10_000 if s < k else None, 10_000, s)
            for (b, t), k in zip(pairs, successes, strict=True)
            for s in range(4)
        ]

    split = Model(scratch + edges([4, 0] * 6), tasks).fitted_prior_strength()  # each edge sure or hopeless
    alike = Model(scratch + edges([2] * 12), tasks).fitted_prior_strength()  # every edge a coin flip
    assert split < 1 and alike >= 100
    assert Model(scratch + edges([4] * 12), tasks).fitted_prior_strength() == float("inf")


def test_the_mean_of_a_study_shares_its_edges_draws() -> None:
    records = _store()
    weights = edge_costs(records, TASKS, "expected")
    certain = Model(records, TASKS, prior_strength=0.0).simulate_mean(weights, "optimal", runs=10, draws=20)
    assert np.all(certain.totals == 100_000)  # every edge certain: the deterministic total again
    model = Model(records, TASKS, prior_strength=2.0)
    single = model.simulate(weights, "optimal", draws=400, seed=0)
    means = model.simulate_mean(weights, "optimal", runs=10, draws=60, seed=0)
    assert abs(means.mean - single.mean) < 0.1 * single.mean
    # ten runs of one study meet the same success probabilities: their mean keeps that part of
    # the spread, so it varies more than the mean of ten independent runs would
    assert means.totals.std() > 1.3 * single.totals.std() / np.sqrt(10)


def test_an_edge_that_never_succeeded_is_avoided_by_the_simulated_tree() -> None:
    # the weights say a -> b is cheap (a stale or hand-made matrix); the records say it failed
    # 3 of 3 times: with no prior (p = 0 exactly) every simulated attempt fails, pays its 5k and
    # falls back to scratch, so the simulated cheapest tree learns b from scratch
    records = [run("scratch", "a", 100_000, 100_000), run("scratch", "b", 100_000, 100_000)]
    records += [run("a", "b", None, 5_000, s) for s in range(3)]
    tasks = ["a", "b"]
    weights = pd.DataFrame({"a": [100_000.0, np.nan, np.nan], "b": [100_000.0, 10_000.0, np.nan]})
    weights.index = ["scratch", "a", "b"]
    assert plan(weights, "optimal", tasks=tasks).parent == {"a": "scratch", "b": "a"}
    model = Model(records, tasks, prior_strength=0.0)
    ranked = model.cheapest(weights, draws=50)
    assert ranked[0][0].parent == {"a": "scratch", "b": "scratch"} and ranked[0][1].mean == 200_000
    edmonds = model.simulate(weights, "optimal", draws=50)
    assert np.all(edmonds.totals == 100_000 + 5_000 + 100_000)
