"""Analysis: metrics (frontiers, forward transfer, forgetting, tables) and figures, on hand-made data."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pandas as pd
import pytest

from skill_builder.analysis import figures, metrics
from skill_builder.env.tasks import SCRATCH
from skill_builder.plan.curriculum import plan
from skill_builder.store.records import RunRecord, write_record
from skill_builder.store.summary import ContinualSummary, Totals

NAN = math.nan
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
R, P = "reach-v3", "push-v3"


def assert_png(path: Path | os.PathLike) -> np.ndarray:
    """A non-empty PNG that matplotlib reads back; returns the image (rows x cols x channels)."""
    path = Path(os.fspath(path))
    assert path.is_file() and path.stat().st_size > 1000
    assert path.read_bytes()[:8] == PNG_MAGIC
    image = mpimg.imread(path)
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
    return image


def rec(base: str, task: str, seed: int, steps: dict[str, int | None], outcome: str = "success") -> RunRecord:
    """A record whose cost at 0.9 is steps['0.9'] (None = never reached)."""
    cost = steps.get("0.9")
    return RunRecord(
        task=task,
        base=base,
        seed=seed,
        outcome=outcome if cost is not None else "rejected",
        cost=cost,
        env_steps=cost or 500,
        threshold=0.9,
        threshold_steps=steps,
    )


def curve(steps: list[float], success: list[float], returns: list[float] | None = None) -> pd.DataFrame:
    n = len(steps)
    return pd.DataFrame(
        {
            "env_steps": steps,
            "episodes": range(1, n + 1),
            "success_rate": success,
            "mean_return": returns if returns is not None else [100.0 * s for s in success],
            "window_full": [True] * n,
            "wall_time": [float(i) for i in range(n)],
        }
    )


def summary(
    rule: str, seed: int, total: float, threshold: float = 0.9, per_task: dict | None = None, **totals: float
) -> ContinualSummary:
    """A hand-made continual summary, read as an old one would be (absent keys take their defaults)."""
    return ContinualSummary.from_dict(
        {
            "rule": rule,
            "seed": seed,
            "threshold": threshold,
            "tasks": [R, P],
            "per_task": per_task or {},
            "totals": {"env_steps": total, "predicted": total, "scratch": 300, **totals},
        }
    )


# --------------------------------------------------------------------------- metrics: frontiers

# Seed 0: at 0.9 the trees cost {s->r, s->p} 300, {s->r, r->p} 120, {s->p, p->r} 290;
#         at 0.8 they cost 230, 90, 220.
SEED0 = [
    rec(SCRATCH, R, 0, {"0.8": 80, "0.9": 100}),
    rec(SCRATCH, P, 0, {"0.8": 150, "0.9": 200}),
    rec(R, P, 0, {"0.8": 10, "0.9": 20}),
    rec(P, R, 0, {"0.8": 70, "0.9": 90}),
]


def test_frontier_predicted_one_seed_matches_hand_totals():
    df = metrics.frontier_predicted(SEED0, [R, P], [0.8, 0.9], seeds=(0, 1, 2))
    assert list(df.columns) == ["rule", "threshold", "seed", "total"]
    det = df[~df.rule.str.startswith("random")].set_index(["rule", "threshold"])["total"]
    assert det[("optimal", 0.9)] == 120 and det[("optimal", 0.8)] == 90
    assert det[("pessimal", 0.9)] == 300 and det[("pessimal", 0.8)] == 230
    assert det[("scratch", 0.9)] == 300 and det[("scratch", 0.8)] == 230
    assert len(det) == 6  # one row per deterministic rule and threshold
    rand = df[df.rule == "random"]
    assert sorted(rand[rand.threshold == 0.9].seed) == [0, 1, 2]
    assert set(rand[rand.threshold == 0.9].total) <= {300, 120, 290}
    assert set(rand[rand.threshold == 0.8].total) <= {230, 90, 220}


def test_frontier_predicted_per_record_seed_with_fallback_and_failures():
    # Seed 1 ran scratch (slower), failed reach -> push, and never ran push -> reach (pooled: 90).
    seed1 = [
        rec(SCRATCH, R, 1, {"0.9": 140}),
        rec(SCRATCH, P, 1, {"0.9": 240}),
        rec(R, P, 1, {"0.9": None}),
    ]
    df = metrics.frontier_predicted(SEED0 + seed1, [R, P], [0.9], rules=("optimal", "scratch"))
    opt = df[df.rule == "optimal"].set_index("seed")["total"]
    assert opt.to_dict() == {0: 120.0, 1: 330.0}  # seed 1: min(140 + 240, 240 + 90)
    scr = df[df.rule == "scratch"].set_index("seed")["total"]
    assert scr.to_dict() == {0: 300.0, 1: 380.0}
    stats = metrics.frontier_stats(df).set_index("rule")
    assert stats.loc["optimal", "mean"] == 225.0
    assert stats.loc["optimal", "std"] == 105.0  # ddof=0
    assert stats.loc["optimal", "n"] == 2


def test_frontier_predicted_unreached_threshold_is_nan_not_an_error():
    df = metrics.frontier_predicted(SEED0, [R, P], [0.95], rules=("optimal",), model="paper")
    assert len(df) == 1 and np.isnan(df.total.iloc[0])
    assert metrics.frontier_stats(df).empty


def test_frontier_actual_and_stats():
    runs = [summary("optimal", 0, 100), summary("optimal", 1, 140), summary("scratch", 0, 300, threshold=0.8)]
    df = metrics.frontier_actual(runs)
    assert df.to_dict("records")[1] == {"rule": "optimal", "threshold": 0.9, "seed": 1, "total": 140.0}
    stats = metrics.frontier_stats(df).set_index(["rule", "threshold"])
    assert stats.loc[("optimal", 0.9), ["mean", "std", "n"]].tolist() == [120.0, 20.0, 2]
    assert stats.loc[("scratch", 0.8), ["mean", "std", "n", "lo", "hi"]].tolist() == [300.0, 0.0, 1, 300.0, 300.0]
    lo, hi = stats.loc[("optimal", 0.9), ["lo", "hi"]]
    assert 100 <= lo <= 120 <= hi <= 140  # the bootstrap interval of the mean of {100, 140}


# --------------------------------------------------------------------------- metrics: transfer, forgetting

BUDGET = 10_000
LINEAR = curve(list(np.linspace(0, BUDGET, 11)), list(np.linspace(0, 1, 11)))


def test_auc_of_hand_curves():
    assert metrics.success_auc(LINEAR, BUDGET) == pytest.approx(0.5)
    # held at the last value after the last row: 0 -> 1 over half the budget, then 1
    assert metrics.success_auc(curve([0, 5000], [0, 1]), BUDGET) == pytest.approx(0.75)
    # 0 before the first row: success 1 from step 5000 on
    assert metrics.success_auc(curve([5000, 6000], [1, 1]), BUDGET) == pytest.approx(0.5)
    # rows beyond the budget are cut at the budget
    assert metrics.success_auc(curve([0, 2 * BUDGET], [0, 1]), BUDGET) == pytest.approx(0.25)
    assert metrics.success_auc(curve([], []), BUDGET) == 0.0


def test_forward_transfer_hand_examples():
    at_one = curve([0, 1000], [1.0, 1.0])
    assert metrics.forward_transfer(at_one, LINEAR, BUDGET) == pytest.approx(1.0)
    assert metrics.forward_transfer(LINEAR, LINEAR, BUDGET) == pytest.approx(0.0)
    assert metrics.forward_transfer(curve([0, 5000], [0, 1]), LINEAR, BUDGET) == pytest.approx(0.5)
    never = curve([0, BUDGET], [0.0, 0.0])
    assert metrics.forward_transfer(never, LINEAR, BUDGET) == pytest.approx(-1.0)
    assert metrics.forward_transfer(LINEAR, at_one, BUDGET) == 0.0  # scratch AUC 1: nothing to gain
    with pytest.raises(ValueError):
        metrics.forward_transfer(LINEAR, LINEAR, 0)


def test_forgetting_per_task():
    per_task = {
        P: {"base": R, "success_when_stored": 0.9, "success_at_end": 0.6},
        R: {"base": SCRATCH, "success_when_stored": 0.95, "success_at_end": None},
    }
    df = metrics.forgetting(summary("optimal", 0, 100, per_task=per_task))
    assert df.task.tolist() == [R, P]  # the summary's task order
    assert df.forgetting.iloc[1] == pytest.approx(0.3)
    assert np.isnan(df.forgetting.iloc[0])


# --------------------------------------------------------------------------- metrics: tables


def test_summary_table_and_markdown():
    runs = [
        summary("scratch", 0, 200_000, rejections=0, wall_time=100.0),
        summary("optimal", 0, 100_000, rejections=2, wall_time=60.0),
        summary("optimal", 0, 999_999, threshold=0.8, rejections=5, wall_time=1.0),  # other threshold
    ]
    table = metrics.summary_table(runs, threshold=0.9)
    assert table.rule.tolist() == ["optimal", "scratch"]
    opt = table.set_index("rule").loc["optimal"]
    assert opt.total_mean == 100_000 and opt.total_std == 0 and opt.n_seeds == 1
    assert opt.ratio_to_scratch == pytest.approx(0.5)
    assert opt.rejections_mean == 2 and opt.wall_time_mean == 60
    no_scratch = metrics.summary_table(runs[1:], threshold=0.9)
    assert np.isnan(no_scratch.ratio_to_scratch.iloc[0])
    assert metrics.summary_table([], threshold=0.9).empty

    text = metrics.to_markdown(no_scratch)
    lines = text.strip().split("\n")
    assert len(lines) == 3
    assert lines[0].startswith("| rule") and "ratio_to_scratch" in lines[0]
    assert set(lines[1]) <= set("|-:")
    assert "| optimal" in lines[2] and "100,000" in lines[2] and "n/a" in lines[2]
    assert all(line.count("|") == len(no_scratch.columns) + 1 for line in lines)


def test_analysis_modules_import_no_training_stack():
    heavy = ["stable_baselines3", "torch", "mujoco", "metaworld"]
    modules = ", ".join(
        f"skill_builder.{m}"
        for m in ("analysis.metrics", "analysis.figures", "analysis.report", "plan.costs", "plan.curriculum")
    )
    code = f"import sys, {modules}\nprint([m for m in {heavy!r} if m in sys.modules])"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == "[]"


# --------------------------------------------------------------------------- figures


def test_ratio_heatmap_black_cells(tmp_path: Path):
    tasks = [R, P, "door-open-v3"]
    ratios = pd.DataFrame(
        [[NAN, 0.4, 1.3], [2.0, NAN, 0.8], [NAN, 0.25, NAN]],  # no scratch row: it is added as 1.0
        index=tasks,
        columns=tasks,
    )
    result = figures.plot_ratio_heatmap(ratios, tmp_path / "heat.png", title="A")
    assert os.fspath(result) == str(tmp_path / "heat.png")
    image = assert_png(result)
    assert result.rows == [SCRATCH, *tasks] and result.cols == tasks
    expected = {(R, R), (P, P), ("door-open-v3", R), ("door-open-v3", "door-open-v3")}
    mask = result.mask
    assert {(b, t) for b in mask.index for t in mask.columns if mask.loc[b, t]} == expected
    assert np.all(result.values[0] == 1.0)  # scratch row

    h, w = image.shape[:2]
    cell_h = result.centers[(R, R)][0] - result.centers[(SCRATCH, R)][0]
    assert cell_h > 20
    for (base, target), (row, col) in result.centers.items():
        assert 0 <= row < h and 0 <= col < w
        pixel = image[row - cell_h // 4, col, :3]  # a quarter cell above the centre, clear of the number
        if (base, target) in expected:
            assert pixel.max() < 0.1, (base, target, pixel)
            assert image[row, col, :3].max() < 0.1  # nothing written on a black cell
        else:
            assert pixel.max() > 0.3, (base, target, pixel)


def test_tree_layout_spreads_siblings_under_their_parent():
    parent = {R: SCRATCH, P: R, "door-open-v3": R, "drawer-open-v3": SCRATCH}
    pos, total = figures.tree_layout(parent, [R, "drawer-open-v3", P, "door-open-v3"])
    assert {n: d for n, (_, d) in pos.items()} == {
        SCRATCH: 0,
        R: 1,
        "drawer-open-v3": 1,
        P: 2,
        "door-open-v3": 2,
    }
    assert total == 3.0
    assert pos[P][0] < pos["door-open-v3"][0] < pos["drawer-open-v3"][0]
    assert pos[R][0] == pytest.approx((pos[P][0] + pos["door-open-v3"][0]) / 2)
    assert pos[SCRATCH][0] == pytest.approx(total / 2)


def test_plot_trees(tmp_path: Path):
    costs = pd.DataFrame(
        [[100, 200, 150], [NAN, 20, 30], [90, NAN, 40], [80, 70, NAN]],
        index=[SCRATCH, R, P, "door-open-v3"],
        columns=[R, P, "door-open-v3"],
        dtype=float,
    )
    curricula = {"optimal": plan(costs, "optimal"), "pessimal": plan(costs, "pessimal").to_dict()}
    assert_png(figures.plot_trees(curricula, tmp_path / "trees.png"))
    assert_png(figures.plot_trees(curricula, tmp_path / "one.png", names=["optimal"]))
    with pytest.raises(ValueError):
        figures.plot_trees(curricula, tmp_path / "none.png", names=["nope"])


def test_plot_frontier(tmp_path: Path):
    pred = metrics.frontier_stats(metrics.frontier_predicted(SEED0, [R, P], [0.8, 0.9]))
    actual = metrics.frontier_stats(
        metrics.frontier_actual([summary("optimal", 0, 130), summary("optimal", 1, 150), summary("scratch", 0, 310)])
    )
    assert_png(figures.plot_frontier(pred, actual, tmp_path / "frontier.png"))
    assert_png(figures.plot_frontier(pred, None, tmp_path / "predicted_only.png"))


def test_continual_curve_and_plot_curves(tmp_path: Path):
    run = tmp_path / "continual" / "optimal" / "seed0"
    attempts = {
        "attempts/01_scratch__reach-v3": (SCRATCH, R, "success", curve([1000, 2000, 3000], [0.2, 0.6, 0.9])),
        "attempts/02_reach-v3__push-v3": (R, P, "rejected", curve([500, 1000], [0.0, 0.1])),
        "attempts/03_scratch__push-v3": (SCRATCH, P, "success", curve([2000, 4000], [0.5, 0.95])),
    }
    for rel, (base, task, outcome, c) in attempts.items():
        write_record(run / rel, rec(base, task, 0, {"0.9": int(c.env_steps.max())}, outcome), c)
    per_task = {
        P: {
            "base": SCRATCH,
            "attempts": [
                {
                    "base": R,
                    "outcome": "rejected",
                    "env_steps": 1000,
                    "run_dir": "attempts/02_reach-v3__push-v3",
                },
                {
                    "base": SCRATCH,
                    "outcome": "success",
                    "env_steps": 4000,
                    "run_dir": "attempts/03_scratch__push-v3",
                },
            ],
        },
        R: {
            "base": SCRATCH,
            "attempts": [
                {
                    "base": SCRATCH,
                    "outcome": "success",
                    "env_steps": 3000,
                    "run_dir": "attempts/01_scratch__reach-v3",
                }
            ],
        },
    }
    s = summary("optimal", 0, 8000, per_task=per_task)
    s.tasks = [P, R]  # not the learning order: the attempt numbers decide
    frame, bounds = figures.continual_curve(s, run)
    assert [x for x, _ in bounds] == [0.0, 3000.0, 4000.0]
    assert bounds[1][1] == "reach→push (rejected)" and bounds[2][1] == "scratch→push"
    assert frame.env_steps.tolist() == [1000, 2000, 3000, 3500, 4000, 6000, 8000]
    assert frame.attempt.tolist() == [0, 0, 0, 1, 1, 2, 2]
    assert frame.local_steps.iloc[-1] == 4000
    assert_png(figures.plot_curves({"optimal seed 0": frame}, tmp_path / "run.png", boundaries=bounds))
    both = {"scratch": LINEAR, "transfer": curve([0, 5000], [0, 1])}
    assert_png(figures.plot_curves(both, tmp_path / "curves.png"))


def test_frontier_predicted_censors_unreached_scratch_costs_at_the_budget():
    df = metrics.frontier_predicted(SEED0, [R, P], [0.95], rules=("optimal", "scratch"), censor=1000, model="paper")
    totals = df.set_index("rule")["total"]
    assert totals["scratch"] == 2000  # neither task reached 0.95: both cost the budget
    assert totals["optimal"] == 2000  # no transfer reached 0.95 either


# --------------------------------------------------------------------------- interval estimates


def runs_of(rule: str, totals: list[float], predicted: list[float] | None = None) -> list[ContinualSummary]:
    predicted = predicted or totals
    runs = [summary(rule, k, t) for k, t in enumerate(totals)]
    for s, t, p in zip(runs, totals, predicted, strict=True):
        s.totals = Totals(env_steps=t, predicted=p, rejections=0, wall_time=1.0)
    return runs


def test_summary_table_intervals_over_seeds():
    scratch = [1000.0, 1100, 1200, 1300, 1400, 1500, 1600, 1700, 1800, 5000]
    optimal = [500.0, 550, 600, 650, 700, 750, 800, 850, 900, 1050]
    runs = runs_of("scratch", scratch) + runs_of("optimal", optimal, [v / 2 for v in optimal])
    table = metrics.summary_table(runs, threshold=0.9, reps=500).set_index("rule")
    assert list(table.index) == ["optimal", "scratch"]
    s, o = table.loc["scratch"], table.loc["optimal"]
    assert s.n_seeds == 10 and s.total_mean == pytest.approx(np.mean(scratch))
    assert s.total_iqm == pytest.approx(np.mean(sorted(scratch)[2:8]))  # the middle 50%: robust to the 5000
    assert s.total_mean_lo < s.total_mean < s.total_mean_hi and s.total_iqm_lo <= s.total_iqm <= s.total_iqm_hi
    assert (s.ratio_to_scratch, s.ratio_lo, s.ratio_hi) == (1.0, 1.0, 1.0) and np.isnan(s.p_fewer_than_scratch)
    assert o.ratio_to_scratch == pytest.approx(np.mean(optimal) / np.mean(scratch))
    assert o.ratio_lo < o.ratio_to_scratch < o.ratio_hi < 1  # the interval excludes 1
    assert o.p_fewer_than_scratch == pytest.approx(0.99)  # of the 100 pairs of runs, only 1050 vs 1000 is worse
    assert 0.8 < o.p_fewer_lo <= o.p_fewer_than_scratch <= o.p_fewer_hi <= 1
    assert o.actual_over_predicted == pytest.approx(2.0) and (o.aop_lo, o.aop_hi) == (2.0, 2.0)

    assert o.predicted_mean == pytest.approx(np.mean(optimal) / 2)
    again = metrics.summary_table(runs, threshold=0.9, reps=500).set_index("rule")
    pd.testing.assert_frame_equal(again, table)  # seeded: a report is reproducible
    text = metrics.summary_markdown(table.reset_index(), figures.RULE_LABELS)
    assert "[" in text and "2.00 [2.00, 2.00]" in text and "n/a" in text


def test_pairing_by_seed_removes_the_noise_two_rules_share():
    """Seeds vary 10x but optimal is 0.9x scratch in every seed: independent resampling cannot
    tell the rules apart, resampling the seeds together can (and the claim follows the pairs)."""
    from skill_builder.analysis import claims

    scratch = [100.0 * 1.3**k for k in range(10)]
    runs = runs_of("scratch", scratch) + runs_of("optimal", [0.9 * v for v in scratch])
    o = metrics.summary_table(runs, threshold=0.9, reps=500).set_index("rule").loc["optimal"]
    assert o.ratio_lo < 1 < o.ratio_hi
    assert o.ratio_paired == pytest.approx(0.9) and o.ratio_paired_lo == pytest.approx(0.9)
    assert o.ratio_paired_hi == pytest.approx(0.9)
    row = claims._ratio_row(claims.Evidence(0.9, runs, reps=500), "x", "optimal", "scratch")
    assert row["verdict"] == claims.REPRODUCED and "10 seeds, paired" in row["measured"]
    # a seed only one rule ran is left out of the pairs
    assert metrics.paired_ratio_of_means({0: 1.0, 1: 2.0, 2: 4.0}, {0: 2.0, 1: 4.0}, reps=100) == (0.5, 0.5, 0.5, 2)


def test_interval_helpers_on_tiny_samples():
    assert metrics.interval([5.0]) == (5.0, 5.0)
    assert all(np.isnan(v) for v in metrics.interval([]))
    assert metrics.ratio_of_means([2.0], [4.0]) == (0.5, 0.5, 0.5)
    assert metrics.probability_fewer([1.0], [2.0]) == (1.0, 1.0, 1.0)
    assert metrics.probability_fewer([3.0, 3.0], [3.0, 3.0])[0] == 0.5  # ties count half
    assert metrics.iqm([1.0, 2, 3, 100]) == pytest.approx(2.5)


def _rliable_interval(scores, func, reps):
    """rliable's own interval (percentile, 95%), drawn from numpy's global generator seeded with 0."""
    from rliable import library as rly

    state = np.random.get_state()
    np.random.seed(0)
    try:
        _, intervals = rly.get_interval_estimates({"x": scores}, func, reps=reps, confidence_interval_size=0.95)
    finally:
        np.random.set_state(state)
    return tuple(float(v) for v in np.asarray(intervals["x"]).reshape(2))


def test_the_bootstraps_are_rliables_drawn_at_once():
    from rliable import metrics as rm

    rng = np.random.default_rng(0)
    a, b = rng.integers(50, 200, 10).astype(float), rng.integers(50, 200, 7).astype(float)  # with ties
    col = lambda v: v.reshape(-1, 1)  # noqa: E731  rliable's layout: runs x tasks
    reps = 300
    assert metrics.interval(a, "mean", reps) == _rliable_interval(col(a), lambda s: np.array([s.mean()]), reps)
    iqm = _rliable_interval(col(a), lambda s: np.array([rm.aggregate_iqm(s)]), reps)
    assert metrics.interval(a, "iqm", reps) == iqm
    ratio = _rliable_interval((col(a), col(b)), lambda s, t: np.array([s.mean() / t.mean()]), reps)
    assert metrics.ratio_of_means(a, b, reps)[1:] == pytest.approx(ratio, rel=1e-12)
    one = np.array([120.0])  # a one-run sample beside a larger one: its draws are all index 0
    ratio_one = _rliable_interval((col(one), col(b)), lambda s, t: np.array([s.mean() / t.mean()]), reps)
    assert metrics.ratio_of_means(one, b, reps)[1:] == pytest.approx(ratio_one, rel=1e-12)
    poi = _rliable_interval((col(b), col(a)), lambda s, t: np.array([rm.probability_of_improvement(s, t)]), reps)
    assert metrics.probability_fewer(a, b, reps)[1:] == poi
    assert metrics.probability_fewer(a, b)[0] == rm.probability_of_improvement(col(b), col(a))
    x, y = a[:7], b  # paired: the pair indices are resampled
    pairs = _rliable_interval(
        col(np.arange(7.0)),
        lambda r: np.array([x[r[:, 0].astype(int)].mean() / y[r[:, 0].astype(int)].mean()]),
        reps,
    )
    paired = metrics.paired_interval(x, y, lambda u, v: u.mean(-1) / v.mean(-1), reps)
    assert paired[1:] == pytest.approx(pairs, rel=1e-12)


def test_forward_transfer_against_the_mean_of_every_scratch_seed():
    slow, fast = curve([0, BUDGET], [0.0, 0.0]), curve([0, 1000], [1.0, 1.0])
    # AUC_scratch = mean(0, 1) = 0.5; the linear transfer has AUC 0.5: no gain.
    assert metrics.forward_transfer(LINEAR, [slow, fast], BUDGET) == pytest.approx(0.0)
    assert metrics.forward_transfer(LINEAR, [slow], BUDGET) == pytest.approx(0.5)
    with pytest.raises(ValueError):
        metrics.forward_transfer(LINEAR, [], BUDGET)


def test_frontier_predicted_expected_model_prices_failures_and_censors():
    records = [
        rec(SCRATCH, R, 0, {"0.9": 100, "0.95": None}),
        rec(SCRATCH, P, 0, {"0.9": 200, "0.95": 300}),
        rec(R, P, 0, {"0.9": None, "0.95": None}),  # failed after 500 steps
    ]
    records[0].env_steps = 100  # stopped at 0.9: at 0.95 it counts the 100 steps it spent
    df = metrics.frontier_predicted(records, [R, P], [0.9, 0.95], rules=("pessimal", "scratch"), model="expected")
    got = df.set_index(["rule", "threshold"])["total"]
    assert got[("scratch", 0.9)] == 300 and got[("scratch", 0.95)] == 400
    assert got[("pessimal", 0.9)] == 100 + 500 + 200  # the failed transfer, then scratch
    paper = metrics.frontier_predicted(records, [R, P], [0.95], rules=("scratch",), model="paper")
    assert np.isnan(paper.total.iloc[0])


def test_heatmap_with_success_probabilities(tmp_path: Path):
    tasks = [R, P]
    ratios = pd.DataFrame([[1.0, 1.0], [NAN, 0.5], [NAN, NAN]], index=[SCRATCH, *tasks], columns=tasks)
    probs = pd.DataFrame([[1.0, 1.0], [NAN, 0.5], [0.0, NAN]], index=[SCRATCH, *tasks], columns=tasks)
    result = figures.plot_ratio_heatmap(ratios, tmp_path / "heat.png", probabilities=probs)
    image = assert_png(result)
    row, col = result.centers[(P, R)]  # failed (p = 0): black, its p written below the centre
    assert image[row, col, :3].max() < 0.1
    cell_h = result.centers[(R, R)][0] - result.centers[(SCRATCH, R)][0]
    below = image[row + cell_h // 8 : row + cell_h // 2, col - cell_h // 3 : col + cell_h // 3, :3]
    assert below.max() > 0.4  # the grey p label
    never = result.centers[(P, P)]
    patch = image[never[0] : never[0] + cell_h // 2, never[1] - cell_h // 3 : never[1] + cell_h // 3, :3]
    assert patch.max() < 0.1  # not run: no label


def test_rule_labels_mark_the_matrix_aware_random_rule():
    assert figures.rule_label("random_informed") == "random_informed (matrix-aware)"
    assert figures.rule_label("random") == "random"
    assert set(figures.RULE_COLORS) == set(metrics.DEFAULT_RULES)


# --------------------------------------------------------------------------- the report of a store


def _store(tmp_path: Path) -> Path:
    from skill_builder.store.layout import run_dir
    from skill_builder.store.summary import write_summary

    store = tmp_path / "store"
    c = curve([100, 200, 300], [0.2, 0.6, 0.95])
    for r in [*SEED0, rec(SCRATCH, R, 1, {"0.8": 90, "0.9": 120}), rec(P, R, 1, {"0.9": None})]:
        write_record(run_dir(store, r.base, r.task, r.seed), r, c)
    replaced = run_dir(store, SCRATCH, R, 0).with_name("seed0.replaced-20260101-000000")
    write_record(replaced, rec(SCRATCH, R, 0, {"0.9": 99_999}), c)
    for rule, totals in (("optimal", [130, 150, 140]), ("scratch", [300, 310, 320]), ("random_informed", [200])):
        for k, total in enumerate(totals):
            per_task = {
                R: {"base": SCRATCH, "attempts": [], "success_when_stored": 0.9, "success_at_end": 0.9},
                P: {"base": R, "attempts": [], "success_when_stored": 0.9, "success_at_end": 0.8},
            }
            write_summary(store / "continual" / rule / f"seed{k}", summary(rule, k, total, per_task=per_task))
    write_summary(store / "continual" / "optimal" / "seed0.replaced-20260101-000000", summary("optimal", 0, 1))
    return store


def test_build_report_on_a_hand_made_store(tmp_path: Path):
    from skill_builder.analysis.report import build_report, store_label
    from skill_builder.store.layout import load_summaries

    store = _store(tmp_path)
    assert len(load_summaries(store)) == 7  # the replaced folder is skipped
    out = tmp_path / "report"
    written = build_report(store, out, [R, P], [0.8, 0.9], 0.9, 1000, reps=200)
    text = (out / "summary.md").read_text()
    assert str(tmp_path) not in text and "`store`" in text.splitlines()[0]
    assert "99,999" not in text  # the replaced scratch run is not read
    for name in ("pairs.csv", "expected.csv", "costs.csv", "counts.csv", "summary_table.csv"):
        assert (out / name).exists(), name
    pairs = pd.read_csv(out / "pairs.csv").set_index(["base", "target"])
    assert pairs.loc[(P, R), "attempts"] == 2 and pairs.loc[(P, R), "p"] == 0.5
    table = pd.read_csv(out / "summary_table.csv").set_index("rule")
    assert list(table.index) == ["optimal", "random_informed", "scratch"]
    assert table.loc["optimal", "ratio_to_scratch"] == pytest.approx(140 / 310)
    assert "random_informed (matrix-aware)" in text and "P(fewer steps than scratch)" in text
    assert "cap 1 x scratch" in text
    for key in ("heatmap", "trees", "frontier", "summary"):
        assert Path(written[key]).exists()
    frontier = pd.read_csv(out / "frontier_predicted.csv")
    assert set(frontier.rule) == set(metrics.DEFAULT_RULES)
    assert store_label(Path("/nowhere/else/my-store")) == "my-store"


def test_detectable_ratio_from_the_paired_spread() -> None:
    b = {k: 100.0 for k in range(4)}
    a = {0: 90.0, 1: 110.0, 2: 80.0, 3: 120.0}  # paired differences -10, 10, -20, 20: sd 18.26
    ratio, pairs = metrics.detectable_ratio(a, b)
    assert pairs == 4 and ratio == pytest.approx(1 - 2.8016 * 18.257 / (2 * 100), abs=1e-3)
    # four times the seeds halve the detectable difference
    assert metrics.detectable_ratio(a, b, seeds=16)[0] == pytest.approx(1 - 2.8016 * 18.257 / (4 * 100), abs=1e-3)
    assert np.isnan(metrics.detectable_ratio({0: 1.0}, {0: 2.0})[0])


def test_prediction_figure_draws_every_run_against_its_interval(tmp_path) -> None:
    p = {"mean": 300_000, "lo50": 250_000, "hi50": 350_000, "lo90": 200_000, "hi90": 500_000}
    runs = [
        {"rule": rule, "seed": seed, "total": 280_000 + 50_000 * seed, "in_sample": seed < 1, "prediction": p}
        for rule in ("optimal", "scratch")
        for seed in range(3)
    ]
    path = figures.plot_prediction(runs, tmp_path / "prediction.png")
    image = mpimg.imread(path)
    assert image.shape[1] > image.shape[0] > 100
