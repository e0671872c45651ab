"""Figures of the analysis: ratio heatmap, curriculum trees, cost frontier, learning curves.

Matplotlib's Agg canvas on bare Figure objects: no pyplot, so no display and no change to the
caller's backend; no SB3, torch, MuJoCo or Meta-World either. Every
plot function takes plain data and an output path, writes a small PNG and returns its path
(`plot_ratio_heatmap` returns a path-like `HeatmapResult` that also tells which cells are masked
and where they are in the image).
"""

from __future__ import annotations

import logging
import math
import os
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.colors as mcolors
import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter

from skill_builder.env.tasks import SCRATCH
from skill_builder.store.records import read_curve
from skill_builder.store.summary import ContinualSummary

log = logging.getLogger(__name__)

DPI = 110
RULE_COLORS = {
    "optimal": "#2ca02c",
    "pessimal": "#d62728",
    "random": "#1f77b4",
    "random_informed": "#17becf",
    "scratch": "#555555",
}
# The matrix-aware random rule is not the paper's baseline: every figure says so.
RULE_LABELS = {"random_informed": "random_informed (matrix-aware)"}


def rule_label(rule: str) -> str:
    """A rule's name as figures and tables show it."""
    return RULE_LABELS.get(rule, rule)


def short_name(task: str) -> str:
    """A task name without its Meta-World version suffix ('push-v3' -> 'push')."""
    return re.sub(r"-v\d+$", "", task)


def fmt_steps(v: float) -> str:
    """Env steps compactly: 850, 8.5k, 31k, 1.2M ('?' for NaN)."""
    if v is None or not math.isfinite(v):
        return "?"
    a = abs(v)
    if a < 1000:
        return f"{v:.0f}"
    if a < 10_000:
        return f"{v / 1e3:.1f}k"
    if a < 1_000_000:
        return f"{v / 1e3:.0f}k"
    return f"{v / 1e6:.1f}M"


def _steps_axis(ax: Any, axis: str = "x") -> None:
    fmt = FuncFormatter(lambda v, _pos: fmt_steps(v))
    (ax.xaxis if axis == "x" else ax.yaxis).set_major_formatter(fmt)


def _figure(**kwargs: Any) -> Figure:
    fig = Figure(dpi=DPI, **kwargs)
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, path: Path | str) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    return path


def _rule_color(rule: str, i: int) -> str:
    return RULE_COLORS.get(rule, f"C{(i + 4) % 10}")


# --------------------------------------------------------------------------- ratio heatmap


@dataclass
class HeatmapResult:
    """What `plot_ratio_heatmap` drew; path-like (``os.fspath`` gives the PNG's path).

    `values` is the masked array shown (masked = NaN = black cell), `rows` / `cols` its labels
    (full task names) and `centers` maps (base, target) to the (row, column) pixel of that cell's
    centre in the PNG."""

    path: Path
    values: np.ma.MaskedArray
    rows: list[str]
    cols: list[str]
    centers: dict[tuple[str, str], tuple[int, int]] = field(default_factory=dict)

    def __fspath__(self) -> str:
        return os.fspath(self.path)

    @property
    def mask(self) -> pd.DataFrame:
        """True where the cell is masked (a failed or missing transfer)."""
        return pd.DataFrame(np.ma.getmaskarray(self.values), index=self.rows, columns=self.cols)


def plot_ratio_heatmap(
    ratios: pd.DataFrame,
    path: Path | str,
    title: str = "Transfer cost ratio A = C[base→target] / C[scratch→target]",
    short_labels: bool = True,
    probabilities: pd.DataFrame | None = None,
) -> HeatmapResult:
    """Heatmap of A (rows: bases, scratch first; columns: targets) with each value written in
    its cell. NaN cells (failed transfer, or not run) are black; green is cheaper than scratch,
    red dearer, on a log scale centred on 1. With `probabilities` (the success probability p of
    each edge, same layout), each measured cell also shows its p (in grey on a black cell)."""
    frame = ratios.astype(float).copy()
    if SCRATCH not in frame.index:
        frame = pd.concat([pd.DataFrame(1.0, index=[SCRATCH], columns=frame.columns), frame])
    frame = frame.reindex([SCRATCH, *[r for r in frame.index if r != SCRATCH]])
    rows, cols = [str(r) for r in frame.index], [str(c) for c in frame.columns]
    data = frame.to_numpy(dtype=float)
    values = np.ma.masked_invalid(data)

    positive = data[np.isfinite(data) & (data > 0)]
    span = max(
        2.0,
        float(positive.max()) if positive.size else 2.0,
        1 / float(positive.min()) if positive.size else 2.0,
    )
    norm = mcolors.LogNorm(vmin=1 / span, vmax=span)
    shown = np.ma.masked_array(np.clip(values.filled(1.0), 1 / span, span), mask=np.ma.getmaskarray(values))
    cmap = matplotlib.colormaps["RdYlGn_r"].with_extremes(bad="black")

    n_r, n_c = data.shape
    fig = _figure(figsize=(2.2 + 0.62 * n_c, 1.9 + 0.5 * n_r))
    ax = fig.subplots()
    image = ax.imshow(shown, cmap=cmap, norm=norm, aspect="auto", interpolation="nearest")
    label = short_name if short_labels else str
    ax.set_xticks(range(n_c), [label(c) for c in cols], rotation=40, ha="right", rotation_mode="anchor", fontsize=8)
    ax.set_yticks(range(n_r), [label(r) for r in rows], fontsize=8)
    ax.set_xlabel("target", fontsize=9)
    ax.set_ylabel("base", fontsize=9)
    ax.set_title(title, fontsize=9)
    ax.set_xticks(np.arange(-0.5, n_c), minor=True)
    ax.set_yticks(np.arange(-0.5, n_r), minor=True)
    ax.grid(which="minor", color="white", linewidth=0.6)
    ax.tick_params(which="minor", length=0)
    probs = None
    if probabilities is not None:
        probs = probabilities.reindex(index=rows, columns=cols).to_numpy(dtype=float)
    for i in range(n_r):
        for j in range(n_c):
            v = data[i, j]
            p = probs[i, j] if probs is not None else math.nan
            if not np.isfinite(v):
                if np.isfinite(p):  # below the centre, so the centre of a black cell stays black
                    ax.text(j, i + 0.25, f"p={p:.2f}", ha="center", va="center", fontsize=5.5, color="0.6")
                continue
            r, g, b, _ = cmap(norm(shown[i, j]))
            ink = "black" if 0.299 * r + 0.587 * g + 0.114 * b > 0.5 else "white"
            text = f"{v:.2f}" if abs(v) < 10 else f"{v:.1f}"
            lift = 0.12 if np.isfinite(p) else 0.0
            ax.text(j, i - lift, text, ha="center", va="center", fontsize=7, color=ink)
            if np.isfinite(p):
                ax.text(j, i + 0.28, f"p={p:.2f}", ha="center", va="center", fontsize=5.5, color=ink)
    bar = fig.colorbar(image, ax=ax, fraction=0.05, pad=0.02)
    ticks = [t for t in (0.125, 0.25, 0.5, 1, 2, 4, 8, 16) if 1 / span <= t <= span]
    bar.ax.minorticks_off()
    bar.set_ticks(ticks, labels=[f"{t:g}" for t in ticks])
    bar.ax.tick_params(labelsize=7)
    bar.set_label("ratio to scratch (log scale)", fontsize=8)
    note = "black: transfer failed or not run" + ("; p: success probability" if probs is not None else "")
    fig.text(0.01, 0.01, note, fontsize=7, color="0.3")
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    out = _save(fig, path)

    height = fig.canvas.get_width_height()[1]
    centers = {}
    for i, base in enumerate(rows):
        for j, target in enumerate(cols):
            x, y = ax.transData.transform((j, i))
            centers[(base, target)] = (round(float(height - y)), round(float(x)))
    return HeatmapResult(out, values, rows, cols, centers)


# --------------------------------------------------------------------------- curriculum trees


def _tree_parts(c: Any) -> tuple[str, dict[str, str], list[str], dict[str, float], float, set[str]]:
    """(rule, parent, order, edge costs, predicted cost, learned) of a Curriculum or its dict."""
    if isinstance(c, Mapping):
        edges = {e["target"]: (math.nan if e["cost"] is None else float(e["cost"])) for e in c["edges"]}
        return (
            c["rule"],
            dict(c["parent"]),
            list(c["order"]),
            edges,
            float(c["predicted_cost"]),
            set(c.get("learned", [])),
        )
    edges = {t: float(cost) for _, t, cost in c.edges}
    return (
        c.rule,
        dict(c.parent),
        list(c.order),
        edges,
        float(c.predicted_cost),
        set(getattr(c, "learned", [])),
    )


def tree_layout(
    parent: Mapping[str, str], order: Sequence[str], width: Callable[[str], float] | None = None
) -> tuple[dict[str, tuple[float, int]], float]:
    """(x, depth) of scratch and every task, and the total width. Depth 0 is scratch; children
    sit side by side in `order`, each subtree as wide as the larger of its node (`width`, default
    1) and its children together, each node centred over its subtree."""
    width = width or (lambda _node: 1.0)
    rank = {t: i for i, t in enumerate(order)}
    children: dict[str, list[str]] = {}
    for task in sorted(parent, key=lambda t: rank.get(t, len(rank))):
        children.setdefault(parent[task], []).append(task)
    span: dict[str, float] = {}

    def measure(node: str, seen: frozenset[str]) -> float:
        kids = [k for k in children.get(node, []) if k not in seen]
        span[node] = max(width(node), sum(measure(k, seen | {node}) for k in kids))
        return span[node]

    pos: dict[str, tuple[float, int]] = {}

    def place(node: str, left: float, depth: int, seen: frozenset[str]) -> None:
        pos[node] = (left + span[node] / 2.0, depth)
        kids = [k for k in children.get(node, []) if k not in seen]
        x = left + (span[node] - sum(span[k] for k in kids)) / 2.0
        for k in kids:
            place(k, x, depth + 1, seen | {node})
            x += span[k]

    total = measure(SCRATCH, frozenset())
    place(SCRATCH, 0.0, 0, frozenset())
    for task in parent:  # not reachable from scratch (malformed input): park it on the right
        if task not in pos:
            measure(task, frozenset())
            place(task, total, 1, frozenset())
            total += span[task]
    return pos, total


def _node_label(task: str) -> str:
    name = short_name(task)
    if len(name) <= 11 or "-" not in name:
        return name
    parts = name.split("-")
    cut = min(range(1, len(parts)), key=lambda k: abs(len("-".join(parts[:k])) - len(name) / 2))
    return "-".join(parts[:cut]) + "-\n" + "-".join(parts[cut:])


def plot_trees(curricula: Mapping[str, Any], path: Path | str, names: Sequence[str] | None = None) -> Path:
    """The curricula as trees side by side (usually optimal and pessimal): scratch on top, each
    task under its base, edges labelled with their transfer cost, the learning rank before each
    task's name. `curricula` maps a panel title to a Curriculum (or its to_dict()); `names`
    picks and orders the panels (default: all, in mapping order)."""
    names = list(curricula) if names is None else [n for n in names if n in curricula]
    if not names:
        raise ValueError("plot_trees needs at least one curriculum")
    parts = {n: _tree_parts(curricula[n]) for n in names}
    texts: dict[str, dict[str, str]] = {}
    layouts = {}
    for n, (_rule, parent, order, *_rest) in parts.items():
        rank = {t: i + 1 for i, t in enumerate(order)}
        texts[n] = {SCRATCH: SCRATCH, **{t: f"{rank.get(t, '?')}. {_node_label(t)}" for t in parent}}
        # about 0.062 in per character at 7 pt, plus the box's padding and a gap; 1 data unit = 1 in
        layouts[n] = tree_layout(
            parent, order, lambda t, tx=texts[n]: 0.062 * max(len(x) for x in tx[t].split("\n")) + 0.4
        )
    widths = [max(3.0, layouts[n][1]) for n in names]
    depth = max(max(d for _, d in layouts[n][0].values()) for n in names)
    fig = _figure(figsize=(min(sum(widths) + 0.4, 18.0), min(1.2 + 0.85 * (depth + 1), 9.0)))
    axes = fig.subplots(1, len(names), gridspec_kw={"width_ratios": widths}, squeeze=False)
    for ax, name in zip(axes[0], names, strict=True):
        rule, parent, order, costs, predicted, learned = parts[name]
        pos, total = layouts[name]
        boxes = {}
        for node, (x, d) in pos.items():
            face = "0.85" if node == SCRATCH else ("#e8e8e8" if node in learned else "#dfe9f5")
            boxes[node] = ax.text(
                x,
                -d,
                texts[name].get(node, node),
                ha="center",
                va="center",
                fontsize=7,
                zorder=3,
                bbox={"boxstyle": "round,pad=0.3", "facecolor": face, "edgecolor": "0.4", "linewidth": 0.7},
            )
        for task, base in parent.items():
            if task not in pos or base not in pos:
                continue
            (x0, d0), (x1, d1) = pos[base], pos[task]
            ax.annotate(
                "",
                xy=(x1, -d1),
                xytext=(x0, -d0),
                zorder=2,
                arrowprops={
                    "arrowstyle": "-|>",
                    "color": "0.35",
                    "linewidth": 0.9,
                    "shrinkA": 2,
                    "shrinkB": 2,
                    "patchA": boxes[base].get_bbox_patch(),
                    "patchB": boxes[task].get_bbox_patch(),
                },
            )
            ax.text(  # nearer the child than the parent, so a wide fan-out keeps its labels apart
                x0 + 0.62 * (x1 - x0),
                -(d0 + 0.62 * (d1 - d0)),
                fmt_steps(costs.get(task, math.nan)),
                ha="center",
                va="center",
                fontsize=6.5,
                color="0.15",
                zorder=4,
                bbox={"boxstyle": "round,pad=0.12", "facecolor": "white", "edgecolor": "none", "alpha": 0.85},
            )
        pad = (max(3.0, total) - total) / 2.0
        ax.set_xlim(-pad, total + pad)
        ax.set_ylim(-depth - 0.5, 0.5)
        ax.axis("off")
        title = rule_label(name) if name == rule else f"{name} ({rule_label(rule)})"
        ax.set_title(f"{title}: predicted {fmt_steps(predicted)} steps", fontsize=9)
    fig.tight_layout()
    fig.canvas.draw()  # places the node boxes, so the arrows are clipped at them when saving
    out = _save(fig, path)
    return out


# --------------------------------------------------------------------------- frontier


def _band(stats: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds: the frame's 95% interval (lo, hi) if it has one, else mean ± std."""
    mean = stats["mean"].to_numpy(dtype=float)
    if {"lo", "hi"} <= set(stats.columns):
        return stats["lo"].to_numpy(dtype=float), stats["hi"].to_numpy(dtype=float)
    std = stats["std"].fillna(0).to_numpy(dtype=float)
    return mean - std, mean + std


def plot_frontier(predicted_stats: pd.DataFrame | None, actual_stats: pd.DataFrame | None, path: Path | str) -> Path:
    """Total env steps against the success threshold, one colour per rule: the planner's
    prediction dashed with a shaded band, the measured continual runs as solid markers with
    error bars (frames as returned by metrics.frontier_stats; either may be None). Bands and
    bars are the 95% bootstrap intervals of the mean (mean ± std for frames without lo/hi)."""
    frames = [f for f in (predicted_stats, actual_stats) if f is not None and not f.empty]
    rules: list[str] = []
    for f in frames:
        rules += [r for r in f["rule"].drop_duplicates() if r not in rules]
    order = [r for r in RULE_COLORS if r in rules] + [r for r in rules if r not in RULE_COLORS]
    thresholds = sorted({float(t) for f in frames for t in f["threshold"]})
    gap = min(np.diff(thresholds)) if len(thresholds) > 1 else 0.05
    fig = _figure(figsize=(6.4, 5.6))
    ax = fig.subplots()
    for i, rule in enumerate(order):
        color = _rule_color(rule, i)
        dx = (i - (len(order) - 1) / 2) * gap * 0.06
        if predicted_stats is not None and not predicted_stats.empty:
            p = predicted_stats[predicted_stats["rule"] == rule].sort_values("threshold")
            if not p.empty:
                lo, hi = _band(p)
                ax.fill_between(p["threshold"] + dx, lo, hi, color=color, alpha=0.15, linewidth=0)
                ax.plot(
                    p["threshold"] + dx,
                    p["mean"],
                    color=color,
                    linestyle="--",
                    linewidth=1.3,
                    marker=".",
                    label=f"{rule_label(rule)} (predicted)",
                )
        if actual_stats is not None and not actual_stats.empty:
            a = actual_stats[actual_stats["rule"] == rule].sort_values("threshold")
            if not a.empty:
                lo, hi = _band(a)
                mean = a["mean"].to_numpy(dtype=float)
                ax.errorbar(
                    a["threshold"] + dx + gap * 0.025,
                    mean,
                    yerr=np.vstack([np.clip(mean - lo, 0, None), np.clip(hi - mean, 0, None)]),
                    color=color,
                    linestyle="none",
                    marker="o",
                    markersize=6,
                    capsize=3,
                    label=f"{rule_label(rule)} (actual)",
                )
    if thresholds:
        ax.set_xticks(thresholds, [f"{t:g}" for t in thresholds])
    _steps_axis(ax, "y")
    ax.set_xlabel("success-rate threshold")
    ax.set_ylabel("total env steps")
    ax.set_title("Cost of learning every task (95% intervals over seeds)", fontsize=10)
    ax.grid(alpha=0.3)
    if order:
        # below the axes: the bands fill the plot
        ax.legend(fontsize=7, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.14), frameon=False)
    fig.tight_layout()
    out = _save(fig, path)
    return out


# --------------------------------------------------------------------------- learning curves


def plot_prediction(runs: Sequence[Mapping[str, Any]], path: Path | str) -> Path:
    """Each continual run's total against its predictive distribution, grouped by rule: the 90%
    interval as a thin bar, the 50% as a thick one, the predicted mean as a tick, the actual total
    as a dot (hollow when the run is in-sample: it replays measurements the plan was built on).
    `runs`: dicts with rule, seed, total, in_sample and prediction (mean, lo50, hi50, lo90, hi90)."""
    order = [r for r in RULE_COLORS if any(x["rule"] == r for x in runs)]
    order += sorted({x["rule"] for x in runs} - set(order))
    fig = _figure(figsize=(max(5.0, 0.32 * len(runs) + 1.5), 4.2))
    ax = fig.subplots()
    x, ticks, names = 0.0, [], []
    for i, rule in enumerate(order):
        color = _rule_color(rule, i)
        group = sorted((r for r in runs if r["rule"] == rule), key=lambda r: r["seed"])
        start = x
        for run in group:
            p = run["prediction"]
            ax.vlines(x, p["lo90"], p["hi90"], color=color, alpha=0.35, linewidth=2)
            ax.vlines(x, p["lo50"], p["hi50"], color=color, alpha=0.7, linewidth=6)
            ax.hlines(p["mean"], x - 0.25, x + 0.25, color="black", linewidth=1)
            face = "white" if run["in_sample"] else color
            ax.plot(x, run["total"], marker="o", markersize=5, markerfacecolor=face, markeredgecolor="black", zorder=3)
            x += 1
        ticks.append((start + x - 1) / 2)
        names.append(rule_label(rule))
        x += 1
    ax.set_xticks(ticks, names)
    _steps_axis(ax, "y")
    ax.set_ylabel("total env steps")
    ax.set_title("Runs against their predictions (bars 50%, 90%; hollow: in-sample)", fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return _save(fig, path)


def plot_curves(
    curves: Mapping[str, pd.DataFrame],
    path: Path | str,
    boundaries: Sequence[tuple[float, str]] | None = None,
    title: str | None = None,
) -> Path:
    """Success rate (top) and mean return (bottom) against env steps for each named curve;
    `boundaries` draws a labelled vertical line at each (env step, label), e.g. task switches."""
    fig = _figure(figsize=(7.5, 5.2))
    top, bottom = fig.subplots(2, 1, sharex=True)
    for i, (name, curve) in enumerate(curves.items()):
        color = f"C{i % 10}"
        # a concatenated continual curve (see continual_curve): one unjoined segment per attempt
        parts = [g for _, g in curve.groupby("attempt", sort=True)] if "attempt" in curve else [curve]
        for k, part in enumerate(parts):
            c = part.sort_values("env_steps", kind="stable")
            label = name if k == 0 else None
            top.plot(c["env_steps"], c["success_rate"], color=color, linewidth=1.2, label=label)
            if "mean_return" in c:
                bottom.plot(c["env_steps"], c["mean_return"], color=color, linewidth=1.2, label=label)
    for x, label in boundaries or []:
        for ax in (top, bottom):
            ax.axvline(x, color="0.5", linestyle=":", linewidth=0.9)
        top.annotate(
            label,
            xy=(x, 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(2, -3),
            textcoords="offset points",
            rotation=90,
            ha="left",
            va="top",
            fontsize=6.5,
            color="0.25",
        )
    top.set_ylabel("success rate")
    top.set_ylim(-0.03, 1.03)
    bottom.set_ylabel("mean return")
    bottom.set_xlabel("env steps")
    _steps_axis(bottom, "x")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    if len(curves) > 1:
        top.legend(fontsize=7, loc="lower right")
    if title:
        top.set_title(title, fontsize=10)
    fig.tight_layout()
    out = _save(fig, path)
    return out


_LEADING_NUMBER = re.compile(r"^(\d+)")


def continual_curve(
    summary: ContinualSummary, summary_dir: Path | str | None = None
) -> tuple[pd.DataFrame, list[tuple[float, str]]]:
    """One curve for a whole continual run: every attempt's curve.csv, shifted by the env steps
    of the attempts before it, and the (start step, 'base→target') boundary of each attempt.
    `summary_dir`: the run's folder (default: the one the summary was read from).

    Attempts are ordered by the number their run_dir starts with ('attempts/01_...'); without
    such unique numbers, by task in the run's learning order (summary 'order', else the planned
    curriculum's, else 'tasks'), then in listed order. An attempt spans its summary env_steps;
    a missing curve.csv is skipped with a warning. Columns:
    env_steps (cumulative), local_steps, success_rate, mean_return, task, base, outcome, attempt."""
    summary_dir = Path(summary.folder if summary_dir is None else summary_dir)
    per_task = summary.per_task
    order = list(summary.order or summary.curriculum.get("order") or summary.tasks)
    order += [t for t in summary.tasks if t not in order]
    order += [t for t in per_task if t not in order]
    attempts = [(task, a) for task in order if task in per_task for a in per_task[task].attempts]
    numbers = [_LEADING_NUMBER.match(Path(a.run_dir).name) for _, a in attempts]
    if attempts and all(numbers) and len({int(m.group(1)) for m in numbers}) == len(numbers):
        keyed = sorted(zip((int(m.group(1)) for m in numbers), range(len(attempts)), attempts, strict=True))
        attempts = [a for _, _, a in keyed]

    frames, boundaries, offset = [], [], 0.0
    for k, (task, attempt) in enumerate(attempts):
        base, outcome = attempt.base, attempt.outcome
        label = f"{short_name(base)}→{short_name(task)}" + ("" if outcome == "success" else f" ({outcome})")
        boundaries.append((offset, label))
        curve = None
        directory = summary_dir / attempt.run_dir
        try:
            curve = read_curve(directory)
        except FileNotFoundError:
            log.warning("no curve.csv in %s; the attempt %s is left blank", directory, label)
        if curve is not None and not curve.empty:
            part = curve.sort_values("env_steps", kind="stable")
            frames.append(
                pd.DataFrame(
                    {
                        "env_steps": part["env_steps"].astype(float) + offset,
                        "local_steps": part["env_steps"].astype(float),
                        "success_rate": part["success_rate"].astype(float),
                        "mean_return": part.get("mean_return", pd.Series(np.nan, index=part.index)).astype(float),
                        "task": task,
                        "base": base,
                        "outcome": outcome,
                        "attempt": k,
                    }
                )
            )
        offset += float(attempt.env_steps)
    columns = [
        "env_steps",
        "local_steps",
        "success_rate",
        "mean_return",
        "task",
        "base",
        "outcome",
        "attempt",
    ]
    frame = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=columns)
    return frame[columns], boundaries


def continual_figures(summary: ContinualSummary, root: Path) -> list[Path]:
    """A continual run's figures in its folder: the tree it started from, and its learning curve
    on one step axis (when it trained anything)."""
    curve, bounds = continual_curve(summary, root)
    paths = [plot_trees({summary.rule: summary.curriculum}, root / "curriculum.png")]
    if not curve.empty:
        paths.append(plot_curves({summary.rule: curve}, root / "curves.png", bounds))
    return [Path(p) for p in paths]
