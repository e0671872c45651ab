"""Curriculum planning: arborescences checked against exhaustive search, re-planning, validation."""

from __future__ import annotations

import itertools
import json
import math
import re
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from hydra.errors import ConfigCompositionException

from skill_builder.config import CONF_DIR
from skill_builder.env.tasks import SCRATCH
from skill_builder.errors import UserError, one_line
from skill_builder.plan.costs import cap_records, edge_costs
from skill_builder.plan.curriculum import RULES, Curriculum, plan, validate_matrix
from skill_builder.store.records import RunRecord

NAN = math.nan


def matrix(rows: dict[str, dict[str, float]], tasks: list[str]) -> pd.DataFrame:
    """Rows given as {base: {target: cost}}; unlisted cells are NaN."""
    return pd.DataFrame(
        [[rows[b].get(t, NAN) for t in tasks] for b in rows], index=list(rows), columns=tasks, dtype=float
    )


def random_matrix(rng: np.random.Generator, n: int, nan_p: float = 0.3) -> pd.DataFrame:
    """Integer costs (so ties happen and sums are exact), a finite scratch row, some NaN cells."""
    tasks = [f"t{i}" for i in range(n)]
    values = rng.integers(0, 30, size=(n + 1, n)).astype(float)
    values[1:][rng.random((n, n)) < nan_p] = NAN
    values[0] = rng.integers(5, 60, size=n)
    return pd.DataFrame(values, index=[SCRATCH, *tasks], columns=tasks)


def reaches_scratch(parent: dict[str, str]) -> bool:
    """True iff following parents from every task ends at scratch (no cycles)."""
    for task in parent:
        node, steps = task, 0
        while node != SCRATCH:
            node, steps = parent[node], steps + 1
            if steps > len(parent):
                return False
    return True


def edge_ok(C: pd.DataFrame, base: str, target: str, removed=frozenset()) -> bool:
    return base != target and base in C.index and not math.isnan(C.at[base, target]) and (base, target) not in removed


def assert_valid(cur: Curriculum, C: pd.DataFrame, removed=frozenset(), learned=None, blind=False) -> None:
    """A tree rooted at scratch over exactly the matrix's tasks, consistent in every field.
    `blind` (the `random` rule): any edge not removed may be chosen; one without a weight counts
    at its target's scratch weight."""
    learned = learned or {}
    tasks = list(C.columns)
    assert sorted(cur.parent) == sorted(tasks)
    assert sorted(cur.order) == sorted(tasks)
    assert reaches_scratch(cur.parent)
    seen = {SCRATCH}
    for task in cur.order:
        assert cur.parent[task] in seen, f"{task} comes before its base {cur.parent[task]}"
        seen.add(task)
    assert cur.order[: len(learned)] == list(learned)
    assert [(b, t) for b, t, _ in cur.edges] == [(cur.parent[t], t) for t in cur.order]
    total, unmeasured = 0.0, 0
    for base, target, cost in cur.edges:
        if target in learned:
            assert base == learned[target]
            continue
        if blind:
            assert base != target and (base, target) not in removed, f"chose removed edge {base} -> {target}"
        else:
            assert edge_ok(C, base, target, removed), f"chose unusable edge {base} -> {target}"
        if base in C.index and not math.isnan(C.at[base, target]):
            assert cost == C.at[base, target]
            total += cost
        else:
            assert math.isnan(cost)
            total += C.at[SCRATCH, target]
            unmeasured += 1
    assert cur.predicted_cost == pytest.approx(total)
    assert cur.unmeasured == unmeasured
    assert cur.learned == list(learned)


def exhaustive(C: pd.DataFrame, removed=frozenset(), learned=None) -> tuple[float, float]:
    """Min and max tree cost over every parent assignment (learned parents fixed, not counted)."""
    learned = learned or {}
    tasks = list(C.columns)
    todo = [t for t in tasks if t not in learned]
    options = [[b for b in [SCRATCH, *tasks] if edge_ok(C, b, t, removed)] for t in todo]
    totals = []
    for choice in itertools.product(*options):
        parent = {**learned, **dict(zip(todo, choice, strict=True))}
        if reaches_scratch(parent):
            totals.append(sum(C.at[parent[t], t] for t in todo))
    return min(totals), max(totals)


# Hand-made: a, b, c. Best: scratch->a->b->c = 10+1+2. Worst: scratch->c->a, scratch->b = 10+20+10.
HAND_TASKS = ["a", "b", "c"]
HAND = matrix(
    {
        SCRATCH: {"a": 10, "b": 10, "c": 10},
        "a": {"a": 0, "b": 1, "c": 8},
        "b": {"a": 9, "c": 2},
        "c": {"a": 20},
    },
    HAND_TASKS,
)


def test_hand_made_optimal_and_pessimal():
    best = plan(HAND, "optimal")
    assert best.parent == {"a": SCRATCH, "b": "a", "c": "b"}
    assert best.order == ["a", "b", "c"]
    assert best.predicted_cost == 13
    assert best.edges == [(SCRATCH, "a", 10.0), ("a", "b", 1.0), ("b", "c", 2.0)]
    worst = plan(HAND, "pessimal")
    assert worst.parent == {"a": "c", "b": SCRATCH, "c": SCRATCH}
    assert worst.order == ["b", "c", "a"]
    assert worst.predicted_cost == 40
    assert exhaustive(HAND) == (13, 40)


def test_hand_made_four_tasks_directed():
    # Costs are asymmetric (a->b 1, b->a 150): the tree must follow edge directions.
    tasks = ["a", "b", "c", "d"]
    C = matrix(
        {
            SCRATCH: {"a": 100, "b": 50, "c": 100, "d": 100},
            "a": {"b": 1, "c": 5},
            "b": {"a": 150, "d": 60},
            "c": {"d": 3},
            "d": {"a": 2},
        },
        tasks,
    )
    cur = plan(C, "optimal")
    assert_valid(cur, C)
    # scratch->c->d->a->b = 100+3+2+1 = 106 beats starting at a (100+1+5+3 = 109) and starting at the
    # cheap scratch->b (50+60+2+5 = 117).
    assert cur.parent == {"c": SCRATCH, "d": "c", "a": "d", "b": "a"}
    assert cur.order == ["c", "d", "a", "b"]
    assert cur.predicted_cost == 106 == exhaustive(C)[0]
    worst = plan(C, "pessimal")
    assert_valid(worst, C)
    # Most expensive: b->a (150) and everything else from scratch: 150+50+100+100 = 400.
    assert worst.parent == {"a": "b", "b": SCRATCH, "c": SCRATCH, "d": SCRATCH}
    assert worst.order == ["b", "c", "d", "a"]
    assert worst.predicted_cost == 400 == exhaustive(C)[1]


@pytest.mark.parametrize("seed", range(15))
def test_random_matrices_match_exhaustive_search(seed):
    rng = np.random.default_rng(seed)
    C = random_matrix(rng, n=3 + seed % 3)
    lo, hi = exhaustive(C)
    best, worst = plan(C, "optimal"), plan(C, "pessimal")
    assert_valid(best, C)
    assert_valid(worst, C)
    assert best.predicted_cost == lo
    assert worst.predicted_cost == hi
    assert worst.predicted_cost >= best.predicted_cost
    for s in range(3):
        for rule in ("random", "random_informed"):
            cur = plan(C, rule, seed=s)
            assert_valid(cur, C, blind=rule == "random")
            # an unmeasured edge is priced as its scratch edge: still the cost of some valid tree
            assert lo <= cur.predicted_cost <= hi


@pytest.mark.parametrize("seed", range(10))
def test_replanning_matches_exhaustive_search(seed):
    rng = np.random.default_rng(100 + seed)
    n = 4 + seed % 2
    C = random_matrix(rng, n=n)
    tasks = list(C.columns)
    # Learn a couple of tasks along the optimal plan, then reject some transfers.
    first = plan(C, "optimal")
    learned = {t: first.parent[t] for t in first.order[: 1 + seed % 2]}
    candidates = [(b, t) for b in tasks for t in tasks if t not in learned and edge_ok(C, b, t) and b != SCRATCH]
    picks = rng.choice(len(candidates), size=min(3, len(candidates)), replace=False)
    removed = {candidates[int(i)] for i in picks}
    lo, hi = exhaustive(C, removed, learned)
    for rule, expected in (("optimal", lo), ("pessimal", hi)):
        cur = plan(C, rule, learned=learned, removed=removed)
        assert_valid(cur, C, removed, learned)
        assert cur.predicted_cost == expected
    for s in range(3):
        assert_valid(plan(C, "random", s, learned=learned, removed=removed), C, removed, learned, blind=True)
        assert_valid(plan(C, "random_informed", s, learned=learned, removed=removed), C, removed, learned)
    assert_valid(plan(C, "scratch", learned=learned, removed=removed), C, removed, learned)


def test_nan_edges_never_chosen():
    # The NaN cells would be the cheapest/most expensive edges if they counted as 0 or inf.
    tasks = ["a", "b", "c"]
    C = matrix(
        {SCRATCH: {"a": 50, "b": 50, "c": 50}, "a": {"b": NAN, "c": 10}, "b": {"a": NAN, "c": NAN}},
        tasks,
    )
    for rule in (r for r in RULES if r != "random"):
        for seed in range(10):
            cur = plan(C, rule, seed)
            assert_valid(cur, C)
            assert all(not math.isnan(c) for _, _, c in cur.edges)
            assert cur.parent["b"] == SCRATCH
            assert cur.parent["a"] == SCRATCH


def test_blind_random_ignores_the_matrix_but_not_failed_attempts():
    # The paper's random rule: a uniformly random earlier base, whatever the matrix says.
    tasks = ["a", "b", "c"]
    C = matrix({SCRATCH: {"a": 50, "b": 50, "c": 50}, "a": {"c": 10}}, tasks)
    plans = [plan(C, "random", seed) for seed in range(60)]
    for cur in plans:
        assert_valid(cur, C, blind=True)
    chosen = {(cur.parent[t], t) for cur in plans for t in tasks}
    assert ("b", "a") in chosen and ("c", "b") in chosen  # edges the matrix has no weight for
    unmeasured = next(cur for cur in plans if cur.unmeasured)
    assert unmeasured.to_dict()["unmeasured"] == unmeasured.unmeasured
    assert Curriculum.from_dict(unmeasured.to_dict()).to_dict() == unmeasured.to_dict()
    removed = {("a", "b"), ("c", "b"), ("b", "a")}
    for seed in range(60):
        cur = plan(C, "random", seed, removed=removed)
        assert_valid(cur, C, removed, blind=True)


def test_task_with_only_scratch_edge_gets_scratch():
    C = matrix({SCRATCH: {"a": 5, "b": 7}, "b": {"a": 1}}, ["a", "b"])
    for rule in ("optimal", "pessimal", "random_informed"):
        assert plan(C, rule, 0).parent["b"] == SCRATCH


@pytest.mark.parametrize("rule", ["random", "random_informed"])
def test_random_is_reproducible_and_varies(rule):
    C = random_matrix(np.random.default_rng(7), n=5, nan_p=0.1)
    runs = [plan(C, rule, seed=s) for s in range(20)]
    for s, cur in enumerate(runs):
        assert_valid(cur, C, blind=rule == "random")
        again = plan(C, rule, seed=s)
        assert again.to_dict() == cur.to_dict()
    assert len({tuple(sorted(c.parent.items())) for c in runs}) > 1


def test_random_informed_only_uses_usable_edges():
    C = random_matrix(np.random.default_rng(3), n=5, nan_p=0.5)
    removed = {(b, t) for b in C.columns for t in C.columns if edge_ok(C, b, t)}
    removed = set(sorted(removed)[::2])
    for s in range(30):
        assert_valid(plan(C, "random_informed", s, removed=removed), C, removed)


def test_scratch_rule():
    C = random_matrix(np.random.default_rng(1), n=4)
    cur = plan(C, "scratch")
    assert_valid(cur, C)
    assert set(cur.parent.values()) == {SCRATCH}
    assert cur.order == list(C.columns)
    assert cur.predicted_cost == C.loc[SCRATCH].sum()


def test_ties_are_deterministic():
    tasks = ["a", "b", "c", "d"]
    C = pd.DataFrame(1.0, index=[SCRATCH, *tasks], columns=tasks)
    for rule in ("optimal", "pessimal"):
        first = plan(C, rule)
        assert_valid(first, C)
        for _ in range(3):
            again = plan(C.copy(), rule)
            assert (again.parent, again.order) == (first.parent, first.order)


def test_replan_after_removed_edge():
    first = plan(HAND, "optimal")
    assert first.parent["b"] == "a"
    # a is learned from scratch; the transfer a -> b was rejected.
    learned = {"a": SCRATCH}
    cur = plan(HAND, "optimal", learned=learned, removed={("a", "b")})
    assert_valid(cur, HAND, {("a", "b")}, learned)
    assert ("a", "b") not in [(b, t) for b, t, _ in cur.edges]
    assert cur.parent == {"a": SCRATCH, "b": SCRATCH, "c": "b"}
    assert cur.order == ["a", "b", "c"]
    # Only the edges into b and c count; a is already learned.
    assert cur.predicted_cost == 10 + 2


def test_learned_tasks_keep_parents_and_serve_as_bases():
    tasks = ["a", "b", "c"]
    C = matrix(
        {
            SCRATCH: {"a": 10, "b": NAN, "c": 30},
            "a": {"b": 5, "c": 20},
            "b": {"a": 1, "c": 2},
            "c": {"a": 0},
        },
        tasks,
    )
    # b was learned from a although b -> a or c -> a would be cheaper bases for a now; edges into
    # learned tasks are not considered, and b's NaN scratch cost does not matter once it is learned.
    learned = {"a": SCRATCH, "b": "a"}
    for rule in RULES:
        cur = plan(C, rule, seed=0, learned=learned)
        assert_valid(cur, C, learned=learned, blind=rule == "random")
        assert cur.order[:2] == ["a", "b"]
        assert cur.parent["a"] == SCRATCH and cur.parent["b"] == "a"
    best = plan(C, "optimal", learned=learned)
    assert best.parent["c"] == "b"
    assert best.predicted_cost == 2
    assert best.edges[:2] == [(SCRATCH, "a", 10.0), ("a", "b", 5.0)]
    assert plan(C, "pessimal", learned=learned).parent["c"] == SCRATCH


def test_learned_task_without_row_or_finite_edge():
    C = matrix({SCRATCH: {"a": 3, "b": 4}, "a": {"b": 1}}, ["a", "b"])
    # b learned from scratch, b has no row: it cannot be a base, but planning still works.
    cur = plan(C, "optimal", learned={"b": SCRATCH})
    assert cur.parent == {"b": SCRATCH, "a": SCRATCH}
    assert cur.predicted_cost == 3
    d = cur.to_dict()
    assert d["learned"] == ["b"]


def test_validate_matrix_orders_and_fills():
    raw = pd.DataFrame({"b": [1, 2], "a": [3, np.nan]}, index=["a", SCRATCH])  # rows out of order, b has no row
    out = validate_matrix(raw, tasks=["a", "b"])
    assert list(out.index) == [SCRATCH, "a"]
    assert list(out.columns) == ["a", "b"]
    assert out.dtypes.eq(float).all()
    assert out.at[SCRATCH, "b"] == 2 and out.at["a", "b"] == 1 and math.isnan(out.at[SCRATCH, "a"])
    assert raw.columns.tolist() == ["b", "a"]  # the input is not touched


def test_diagonal_is_ignored():
    C = matrix({SCRATCH: {"a": 5, "b": 5}, "a": {"a": 0}, "b": {"b": 0, "a": 1}}, ["a", "b"])
    cur = plan(C, "optimal")
    assert_valid(cur, C)
    assert cur.parent == {"b": SCRATCH, "a": "b"}


@pytest.mark.parametrize(
    "make, tasks, needle",
    [
        (lambda: HAND.drop(index=SCRATCH), None, "no 'scratch' row"),
        (lambda: HAND.assign(b=HAND["b"].where(HAND.index != "a", -1.0)), None, "-1.0 at a -> b"),
        (lambda: HAND.assign(c=HAND["c"].where(HAND.index != "a", np.inf)), None, "inf at a -> c"),
        (
            lambda: HAND.assign(c=pd.Series([10, "lots", 2, NAN], index=HAND.index, dtype=object)),
            None,
            "'lots' at a -> c",
        ),
        (lambda: HAND, ["a", "b", "d"], "missing: d; not in the task set: c"),
        (lambda: HAND.assign(**{SCRATCH: 1.0}), None, "'scratch' column"),
        (lambda: HAND.rename(index={"c": "zz"}), None, "row 'zz'"),
    ],
)
def test_bad_matrices(make, tasks, needle):
    with pytest.raises(UserError) as info:
        plan(make(), "optimal", tasks=tasks)
    assert needle in str(info.value)
    assert "\n" not in str(info.value)


def test_task_without_scratch_cost():
    C = HAND.copy()
    C.at[SCRATCH, "b"] = NAN
    for rule in RULES:
        with pytest.raises(UserError, match="task 'b' has no finite scratch cost"):
            plan(C, rule, 0)


def test_bad_arguments():
    with pytest.raises(UserError, match="unknown curriculum rule 'best'; allowed: optimal, pessimal, random"):
        plan(HAND, "best")
    with pytest.raises(UserError, match="scratch is every task's fallback"):
        plan(HAND, "optimal", removed={(SCRATCH, "a")})
    with pytest.raises(UserError, match="removed edge a -> zz"):
        plan(HAND, "optimal", removed={("a", "zz")})
    with pytest.raises(UserError, match="learned task 'b' has base 'a'"):
        plan(HAND, "optimal", learned={"b": "a"})
    with pytest.raises(UserError, match="learned task 'zz'"):
        plan(HAND, "optimal", learned={"zz": SCRATCH})


def test_round_trip_and_render():
    learned = {"a": SCRATCH}
    cur = plan(HAND, "optimal", learned=learned, removed={("a", "b")})
    d = json.loads(json.dumps(cur.to_dict(), allow_nan=False))
    assert set(d) >= {"rule", "parent", "order", "edges", "predicted_cost"}
    assert d["edges"][0] == {"base": SCRATCH, "target": "a", "cost": 10.0}
    back = Curriculum.from_dict(d)
    assert back == cur
    assert back.to_dict() == cur.to_dict()

    text = cur.render()
    lines = text.splitlines()
    assert lines[0] == SCRATCH
    for task in HAND_TASKS:
        assert any(line.strip().startswith(f"{task}  (cost ") for line in lines)
    # c is b's child, so it is indented one level deeper and listed right after it.
    b_line = next(i for i, line in enumerate(lines) if line.strip().startswith("b "))
    indent = len(lines[b_line]) - len(lines[b_line].lstrip())
    assert lines[b_line + 1] == " " * (indent + 2) + "c  (cost 2)"


def test_nan_edge_cost_round_trips_as_null():
    C = matrix({SCRATCH: {"a": 3, "b": 4}}, ["a", "b"])
    # A learned task whose edge the matrix calls a failure: the edge cost is NaN and exports as null.
    C.at[SCRATCH, "a"] = NAN
    cur = plan(C, "optimal", learned={"a": SCRATCH})
    d = cur.to_dict()
    assert d["edges"][0]["cost"] is None
    json.dumps(d, allow_nan=False)
    back = Curriculum.from_dict(d)
    assert math.isnan(back.edges[0][2]) and back.predicted_cost == 4
    assert "a  (cost ?, learned)" in back.render()


def test_module_imports_no_heavy_dependencies():
    code = (
        "import sys, skill_builder.plan.curriculum; "
        "bad = [m for m in ('torch', 'stable_baselines3', 'mujoco', 'metaworld', 'gymnasium') "
        "if m in sys.modules]; print(bad); sys.exit(1 if bad else 0)"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr


# --------------------------------------------------------------------------- planning on priced records


def run(base: str, target: str, seed: int, steps: float, reached: bool, outcome: str = "rejected") -> RunRecord:
    """A hand-made run record: reached the threshold at `steps`, or spent `steps` and failed."""
    return RunRecord(
        task=target,
        base=base,
        seed=seed,
        outcome="success" if reached else outcome,
        cost=int(steps) if reached else None,
        env_steps=int(steps),
        threshold=0.9,
        threshold_steps={"0.9": int(steps) if reached else None},
    )


def test_pessimal_under_priced_failures_walks_into_failing_edges():
    # Every successful transfer is cheaper than scratch; b -> a failed after 900 steps. The paper's
    # pessimal can only be all-scratch; priced, the failure costs 900 + 1000 > 1000, so pessimal takes it.
    records = [
        run(SCRATCH, "a", 0, 1000, True),
        run(SCRATCH, "b", 0, 1000, True),
        run("a", "b", 0, 300, True),
        run("b", "a", 0, 900, False),
    ]
    paper = edge_costs(records, ["a", "b"], "paper")
    expected = edge_costs(records, ["a", "b"], "expected")
    assert set(plan(paper, "pessimal").parent.values()) == {SCRATCH}
    worst = plan(expected, "pessimal")
    assert worst.parent == {"b": SCRATCH, "a": "b"} and worst.predicted_cost == 1000 + 1900
    assert plan(expected, "optimal").parent == {"a": SCRATCH, "b": "a"}


@pytest.mark.parametrize("seed", range(10))
def test_pessimal_contains_failing_edges_when_the_matrix_has_them(seed):
    rng = np.random.default_rng(500 + seed)
    tasks = [f"t{i}" for i in range(4)]
    records = [run(SCRATCH, t, 0, rng.uniform(1000, 5000), True) for t in tasks]
    failing = set()
    for b in tasks:
        for t in tasks:
            if b != t:
                reached = rng.random() < 0.6
                records.append(run(b, t, 0, rng.uniform(100, 900), reached))
                if not reached:
                    failing.add((b, t))
    weights = edge_costs(records, tasks, "expected")
    worst = plan(weights, "pessimal")
    assert_valid(worst, weights)
    chosen = {(worst.parent[t], t) for t in tasks}
    if failing:  # a failure costs its steps plus scratch: more than any edge of a tree without one
        assert chosen & failing
    assert worst.predicted_cost == pytest.approx(exhaustive(weights)[1])


def sampled_records(rng: np.random.Generator, n: int) -> tuple[list[str], list[RunRecord]]:
    """One scratch sample per task and one transfer sample per ordered pair (diagonal included):
    successes and failures whose steps reach well past the scratch cost, so caps bite."""
    tasks = [f"t{i}" for i in range(n)]
    records = [run(SCRATCH, t, 0, rng.uniform(1000, 4000), True) for t in tasks]
    for b in tasks:
        for t in tasks:
            reached = rng.random() < 0.6
            outcome = "rejected" if rng.random() < 0.5 else "budget"
            records.append(run(b, t, 0, rng.uniform(50, 9000), reached, outcome))
    return tasks, records


@pytest.mark.parametrize("model", ["expected", "paper"])
def test_capping_transfers_at_the_scratch_cost_never_changes_the_optimum(model):
    rng = np.random.default_rng(2021)
    changed_pessimal = 0
    for _ in range(200):
        tasks, records = sampled_records(rng, int(rng.integers(3, 6)))
        factor = float(rng.choice([1.0, rng.uniform(1.0, 3.0)]))
        capped = cap_records(records, factor)
        assert sum(r.outcome == "capped" for r in capped) > 0 or factor > 1
        before = edge_costs(records, tasks, model)
        after = edge_costs(capped, tasks, model)
        assert plan(after, "optimal").parent == plan(before, "optimal").parent
        changed_pessimal += plan(after, "pessimal").parent != plan(before, "pessimal").parent
    assert changed_pessimal > 0  # the cap does change what it may change: the maximum tree


# --------------------------------------------------------------------------- config


def _compose(overrides: list[str]):
    from hydra import compose, initialize_config_dir

    from skill_builder.config import register

    register()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=[*overrides, "store=/tmp/x"])


def test_config_rules_cost_model_and_batch_size_checks():
    from skill_builder import validate
    from skill_builder.analysis import metrics

    assert metrics.DEFAULT_RULES is RULES
    for rule in RULES:
        cfg = _compose([f"curriculum={rule}"])
        assert cfg.curriculum.rule == rule and cfg.curriculum.cost_model == "expected"
        validate.validate(cfg)
    validate.validate(_compose(["curriculum.cost_model=paper"]))
    with pytest.raises(ConfigCompositionException) as refused:  # by the schema, at composition
        _compose(["curriculum.cost_model=mean"])
    assert one_line(refused.value) == "unknown curriculum.cost_model 'mean'; allowed: expected, paper"
    with pytest.raises(
        UserError, match=re.escape("ppo.batch_size=300 does not divide the rollout size n_envs*n_steps=1000")
    ):
        validate.validate(_compose(["ppo.batch_size=300"]))
