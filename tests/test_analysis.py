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

from skill_builder import figures, metrics
from skill_builder.curriculum import plan
from skill_builder.records import RunRecord, write_record
from skill_builder.tasks import SCRATCH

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


def summary(rule: str, seed: int, total: float, threshold: float = 0.9, **extra: float) -> dict:
    return {
        "rule": rule,
        "seed": seed,
        "threshold": threshold,
        "tasks": [R, P],
        "per_task": {},
        "totals": {"env_steps": total, "predicted": total, "scratch": 300, **extra},
    }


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
    det = df[df.rule != "random"].set_index(["rule", "threshold"])["total"]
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
    df = metrics.frontier_predicted(SEED0, [R, P], [0.95], rules=("optimal",))
    assert len(df) == 1 and np.isnan(df.total.iloc[0])
    assert metrics.frontier_stats(df).empty


def test_frontier_actual_and_stats():
    runs = [summary("optimal", 0, 100), summary("optimal", 1, 140), summary("scratch", 0, 300, threshold=0.8)]
    df = metrics.frontier_actual(runs)
    assert df.to_dict("records")[1] == {"rule": "optimal", "threshold": 0.9, "seed": 1, "total": 140.0}
    stats = metrics.frontier_stats(df).set_index(["rule", "threshold"])
    assert stats.loc[("optimal", 0.9)].tolist() == [120.0, 20.0, 2]
    assert stats.loc[("scratch", 0.8)].tolist() == [300.0, 0.0, 1]  # one sample: std 0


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
    s = summary("optimal", 0, 100)
    s["per_task"] = {
        P: {"base": R, "success_when_stored": 0.9, "success_at_end": 0.6},
        R: {"base": SCRATCH, "success_when_stored": 0.95, "success_at_end": None},
    }
    df = metrics.forgetting(s)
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
    code = (
        f"import sys, skill_builder.metrics, skill_builder.figures\nprint([m for m in {heavy!r} if m in sys.modules])"
    )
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
    s = summary("optimal", 0, 8000)
    s["tasks"] = [P, R]  # not the learning order: the attempt numbers decide
    s["per_task"] = {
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
    df = metrics.frontier_predicted(SEED0, [R, P], [0.95], rules=("optimal", "scratch"), censor=1000)
    totals = df.set_index("rule")["total"]
    assert totals["scratch"] == 2000  # neither task reached 0.95: both cost the budget
    assert totals["optimal"] == 2000  # no transfer reached 0.95 either
