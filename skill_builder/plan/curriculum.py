"""Curricula: which base each task is learned from, planned from a transfer-cost matrix.

A curriculum is a tree rooted at `scratch`: every task has one parent (its base), and
the cost of the tree is the sum of the edge weights W[parent -> task] (costs.edge_costs
builds W under a cost model). `optimal` / `pessimal` are the minimum / maximum spanning
arborescences (Edmonds) of the directed weight graph; the baselines are `scratch`,
`random` (the paper's: a uniformly random base among scratch and the tasks learned before,
blind to the matrix) and `random_informed` (the same, but only among edges the matrix has a
weight for). `plan` also re-plans mid-run (Algorithm 2 of Zentner et al. 2021): already
learned tasks stay fixed and serve as bases, rejected edges are excluded. Plain data only:
no SB3, no MuJoCo.
"""

from __future__ import annotations

import math
import numbers
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import networkx as nx
import numpy as np
import pandas as pd

from skill_builder.config import RULES as ALL_RULES
from skill_builder.config import Rule
from skill_builder.env.tasks import SCRATCH
from skill_builder.errors import UserError

# the rules a tree is planned by: config.Rule's values but `online`, which decides as it learns
# (the report and the figures use them)
RULES = tuple(r for r in ALL_RULES if r != Rule.online)

_Usable = Callable[[str, str], bool]  # (base, target) -> may this edge be chosen?


@dataclass
class Curriculum:
    """A planned curriculum. `learned` lists the tasks that were fixed when planning
    (already learned); their edges are in `edges` but not in `predicted_cost`. `unmeasured`
    counts the chosen edges the matrix has no weight for (possible only for `random`): their
    cost stays NaN in `edges` and counts as the target's scratch edge in `predicted_cost`."""

    rule: str
    parent: dict[str, str]
    order: list[str]
    edges: list[tuple[str, str, float]]
    predicted_cost: float
    learned: list[str] = field(default_factory=list)
    unmeasured: int = 0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (a NaN edge cost, possible only for a learned task, becomes None)."""
        return {
            "rule": self.rule,
            "parent": dict(self.parent),
            "order": list(self.order),
            "edges": [{"base": b, "target": t, "cost": _json_float(c)} for b, t, c in self.edges],
            "predicted_cost": float(self.predicted_cost),
            "learned": list(self.learned),
            "unmeasured": int(self.unmeasured),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Curriculum:
        """Inverse of `to_dict`."""
        try:
            return cls(
                rule=str(d["rule"]),
                parent={str(k): str(v) for k, v in d["parent"].items()},
                order=[str(t) for t in d["order"]],
                edges=[
                    (str(e["base"]), str(e["target"]), math.nan if e["cost"] is None else float(e["cost"]))
                    for e in d["edges"]
                ],
                predicted_cost=float(d["predicted_cost"]),
                learned=[str(t) for t in d.get("learned", [])],
                unmeasured=int(d.get("unmeasured", 0)),
            )
        except KeyError as ex:
            raise UserError(f"curriculum data is missing the key {ex}") from None

    def render(self) -> str:
        """A text tree: `scratch` on top, each child indented under its base."""
        cost = {t: c for _, t, c in self.edges}
        children: dict[str, list[str]] = {}
        for task in self.order:
            children.setdefault(self.parent[task], []).append(task)
        learned = set(self.learned)
        lines = [SCRATCH]
        stack = [(t, 1) for t in reversed(children.get(SCRATCH, []))]
        while stack:
            task, depth = stack.pop()
            note = ", learned" if task in learned else ""
            lines.append(f"{'  ' * depth}{task}  (cost {_fmt_cost(cost.get(task, math.nan))}{note})")
            stack.extend((c, depth + 1) for c in reversed(children.get(task, [])))
        return "\n".join(lines)


def _json_float(x: float) -> float | None:
    return None if math.isnan(x) else float(x)


def _fmt_cost(x: float) -> str:
    if math.isnan(x):
        return "?"
    return f"{x:,.0f}" if abs(x) >= 100 else f"{x:g}"


def validate_matrix(costs: pd.DataFrame, tasks: list[str] | None = None, name: str = "cost matrix") -> pd.DataFrame:
    """Check a cost matrix and return a float copy: rows `scratch` then the tasks that
    have a row, columns the tasks (in `tasks` order if given, else the matrix's). Errors name
    the matrix as `name` (a file's path, for one read from disk)."""
    if not isinstance(costs, pd.DataFrame):
        raise UserError(f"cost matrix must be a pandas DataFrame, got {type(costs).__name__}")
    columns = [str(c) for c in costs.columns]
    index = [str(r) for r in costs.index]
    for what, names in (("column", columns), ("row", index)):
        dups = sorted({n for n in names if names.count(n) > 1})
        if dups:
            raise UserError(f"{name} has duplicate {what}s: {', '.join(dups)}")
    if SCRATCH not in index:
        raise UserError(f"{name} has no '{SCRATCH}' row; rows are {', '.join(index) or 'none'}")
    if SCRATCH in columns:
        raise UserError(f"{name} has a '{SCRATCH}' column; columns must be tasks ('{SCRATCH}' is a base)")
    if tasks is not None:
        tasks = [str(t) for t in tasks]
        if SCRATCH in tasks or len(set(tasks)) != len(tasks):
            raise UserError(f"task list must be distinct tasks without '{SCRATCH}', got {', '.join(tasks)}")
        missing = [t for t in tasks if t not in columns]
        extra = [c for c in columns if c not in tasks]
        if missing or extra:
            raise UserError(
                f"{name}: its tasks differ from the task set (missing: "
                f"{', '.join(missing) or 'none'}; not in the task set: {', '.join(extra) or 'none'})"
            )
    else:
        tasks = columns
    stray = [r for r in index if r != SCRATCH and r not in tasks]
    if stray:
        raise UserError(f"{name}: row '{stray[0]}' is not a task; rows are '{SCRATCH}' or one of: {', '.join(tasks)}")

    frame = costs.copy()
    frame.index, frame.columns = index, columns
    out = pd.DataFrame(np.nan, index=[SCRATCH, *[t for t in tasks if t in index]], columns=tasks, dtype=float)
    for base in out.index:
        for task in tasks:
            cell = frame.at[base, task]
            # bool is a numbers.Real, and a numeric string is still a sign of an unparsed matrix.
            if cell is None or (not isinstance(cell, str) and pd.isna(cell)):
                continue
            if isinstance(cell, bool | np.bool_) or not isinstance(cell, numbers.Real):
                raise UserError(f"{name} has a non-numeric cost {cell!r} at {base} -> {task}; costs are env steps")
            value = float(cell)
            if not math.isfinite(value) or value < 0:
                raise UserError(f"{name} has a bad cost {value} at {base} -> {task}; costs must be finite and >= 0")
            out.at[base, task] = value
    out.index.name = "base"
    return out


def plan(
    costs: pd.DataFrame,
    rule: str,
    seed: int | None = None,
    *,
    tasks: list[str] | None = None,
    learned: dict[str, str] | None = None,
    removed: Iterable[tuple[str, str]] = frozenset(),
) -> Curriculum:
    """Plan a curriculum over the matrix's tasks with `rule` (one of RULES) on the weight
    matrix `costs` (NaN = no edge).

    `learned` maps tasks already learned to the base actually used, in learning order;
    they stay fixed (listed first in `order`), may be bases for the other tasks, and
    their edges are not counted: `predicted_cost` is the summed cost of the edges into
    the tasks still to learn. `removed` edges (rejected transfers) are never chosen;
    scratch edges cannot be removed. `seed` drives the random rules only. `random` may pick
    an edge without a weight: it counts at the target's scratch weight (see Curriculum).
    """
    _check_rule(rule)
    return plan_checked(validate_matrix(costs, tasks), rule, seed, learned=learned, removed=removed)


def plan_checked(
    C: pd.DataFrame,
    rule: str,
    seed: int | None = None,
    *,
    learned: dict[str, str] | None = None,
    removed: Iterable[tuple[str, str]] = frozenset(),
) -> Curriculum:
    """`plan` on a matrix `validate_matrix` returned (or a copy of one with other finite weights),
    without checking the matrix again: for the loops that plan on one matrix many times."""
    _check_rule(rule)
    all_tasks = list(C.columns)
    learned = dict(learned or {})
    _check_learned(learned, all_tasks)
    removed = set(removed)
    _check_removed(removed, all_tasks)
    todo = [t for t in all_tasks if t not in learned]
    for task in todo:
        if math.isnan(C.at[SCRATCH, task]):
            raise UserError(f"task '{task}' has no finite scratch cost in the matrix; every task needs one")

    def usable(base: str, target: str) -> bool:
        return (
            base != target and base in C.index and not math.isnan(C.at[base, target]) and (base, target) not in removed
        )

    def tried(base: str, target: str) -> bool:  # the blind rule knows only the failed attempts
        return base != target and (base, target) not in removed

    if rule == "scratch":
        chosen = {t: SCRATCH for t in todo}
    elif rule == "random":
        chosen = _random_parents(todo, list(learned), tried, seed)
    elif rule == "random_informed":
        chosen = _random_parents(todo, list(learned), usable, seed)
    else:
        chosen = _arborescence(C, todo, list(learned), usable, maximum=rule == "pessimal")

    return _priced(C, rule, {**learned, **chosen}, list(learned))


def repriced(tree: Curriculum, C: pd.DataFrame) -> Curriculum:
    """`tree` with its edge costs and predicted cost read from the checked matrix `C` (a tree
    planned on another matrix, e.g. one drawn from the edges' posteriors)."""
    return _priced(C, tree.rule, dict(tree.parent), list(tree.learned))


def _priced(C: pd.DataFrame, rule: str, parent: dict[str, str], learned: list[str]) -> Curriculum:
    """The curriculum of `parent` in breadth-first order, its edges priced on `C`."""
    order = learned + [t for t in _bfs(parent, list(C.columns)) if t not in learned]
    edges = [(parent[t], t, _cost(C, parent[t], t)) for t in order]
    priced = [(c, C.at[SCRATCH, t]) for _, t, c in edges if t not in learned]
    predicted = float(sum(s if math.isnan(c) else c for c, s in priced))
    unmeasured = sum(math.isnan(c) for c, _ in priced)
    return Curriculum(rule, {t: parent[t] for t in order}, order, edges, predicted, learned, unmeasured)


def _check_rule(rule: str) -> None:
    if rule not in RULES:
        raise UserError(f"unknown curriculum rule '{rule}'; allowed: {', '.join(RULES)}")


def _check_removed(removed: set[tuple[str, str]], tasks: list[str]) -> None:
    """Removed edges are edges of the matrix, and never a scratch edge (every task's fallback)."""
    for base, target in removed:
        if base not in (SCRATCH, *tasks) or target not in tasks:
            raise UserError(
                f"removed edge {base} -> {target} is not an edge of the cost matrix; "
                f"bases: {SCRATCH} or a task, targets: {', '.join(tasks)}"
            )
        if base == SCRATCH:
            raise UserError(f"cannot remove the edge {SCRATCH} -> {target}; scratch is every task's fallback")


def _cost(C: pd.DataFrame, base: str, target: str) -> float:
    return float(C.at[base, target]) if base in C.index else math.nan


def _check_learned(learned: dict[str, str], tasks: list[str]) -> None:
    seen: set[str] = set()
    for task, base in learned.items():
        if task not in tasks:
            raise UserError(f"learned task '{task}' is not in the cost matrix; tasks: {', '.join(tasks)}")
        if base != SCRATCH and base not in seen:
            raise UserError(
                f"learned task '{task}' has base '{base}', which is neither '{SCRATCH}' nor a task learned before it"
            )
        seen.add(task)


def _random_parents(todo: list[str], learned: list[str], usable: _Usable, seed: int | None) -> dict[str, str]:
    """Random order of the remaining tasks; each base uniform among the usable earlier ones."""
    rng = np.random.default_rng(seed)
    available = [SCRATCH, *learned]
    chosen: dict[str, str] = {}
    for i in rng.permutation(len(todo)):
        task = todo[int(i)]
        candidates = [b for b in available if b == SCRATCH or usable(b, task)]
        chosen[task] = candidates[int(rng.integers(len(candidates)))]
        available.append(task)
    return chosen


def _arborescence(
    C: pd.DataFrame, todo: list[str], learned: list[str], usable: _Usable, maximum: bool
) -> dict[str, str]:
    """Edmonds on the graph with scratch and the learned tasks contracted into the root.

    Contraction is exact: learned tasks are fixed, so an edge from any of them to a
    remaining task acts like an edge from the root, and only the best one per target
    can be in an optimal tree. Edges are inserted in matrix order so ties are stable.
    """
    root_bases = [SCRATCH, *[b for b in C.index if b in learned]]
    graph = nx.DiGraph()
    graph.add_node(SCRATCH)
    root_base: dict[str, str] = {}
    for target in todo:
        best = None
        for base in root_bases:
            if base == SCRATCH or usable(base, target):
                c = C.at[base, target]
                if best is None or (c > best[1] if maximum else c < best[1]):
                    best = (base, c)
        root_base[target] = best[0]
        graph.add_edge(SCRATCH, target, weight=float(best[1]))
    for base in C.index:
        if base in todo:
            for target in todo:
                if usable(base, target):
                    graph.add_edge(base, target, weight=float(C.at[base, target]))
    find = nx.maximum_spanning_arborescence if maximum else nx.minimum_spanning_arborescence
    tree = find(graph, attr="weight")
    chosen = {}
    for base, target in tree.edges:
        chosen[target] = root_base[target] if base == SCRATCH else base
    return chosen


def _bfs(parent: dict[str, str], tasks: list[str]) -> list[str]:
    """Tasks breadth-first from scratch, siblings in `tasks` order."""
    rank = {t: i for i, t in enumerate(tasks)}
    children: dict[str, list[str]] = {}
    for task in sorted(parent, key=rank.__getitem__):
        children.setdefault(parent[task], []).append(task)
    out, queue = [], deque([SCRATCH])
    while queue:
        node = queue.popleft()
        for child in children.get(node, []):
            out.append(child)
            queue.append(child)
    return out
