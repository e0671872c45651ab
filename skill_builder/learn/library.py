"""The initial skill library M_0 of a continual run, and the costs a run from it needs.

A continual run may start from skills learned elsewhere (`library=PATH`: a skill-library
folder, a store, or a continual run folder) or from the tasks a finished run of the same
store already learned (rerunning it with a larger task set). Those skills are learned tasks at
step 0: contracted into the planner's root, never retrained, usable as bases for the new tasks.

Only the missing costs are measured: library skills -> new tasks, new -> new (no diagonal: the
planner never uses it) and scratch -> new. A transfer from a library skill is recorded under its
own base label ``<task>@<key>`` (``runs/<task>@<key>__<target>/seed<k>/``; `key` is a short hash
of the skill's files), so it never mixes with the store's transfers from that task's scratch
skills; `costs.with_bases` makes the planner see it as an edge from the task.

Reading a library never writes to it: a run copies the skills it uses into its own library,
with where they came from in their meta.json.
"""

from __future__ import annotations

import functools
import hashlib
import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from skill_builder.config import RaceConfig
from skill_builder.env.tasks import SCRATCH
from skill_builder.errors import UserError
from skill_builder.learn.dispatch import Dispatcher, RunKey, Want, clonable, drop_failed_bases
from skill_builder.learn.jobs import Settings
from skill_builder.learn.matrix import ensure_scratch
from skill_builder.learn.race import (
    Extra,
    Race,
    add_seeds,
    log_spent,
    open_runs,
    run_races,
    seed_rule,
    standing,
    verify,
)
from skill_builder.plan.costs import edge_costs, fill_scratch, with_bases
from skill_builder.plan.curriculum import plan
from skill_builder.store.files import read_json
from skill_builder.store.layout import has_record, run_dir
from skill_builder.store.records import RunRecord, planning_records
from skill_builder.store.skills import Skill, SkillLibrary, checksum_problem
from skill_builder.store.summary import SUMMARY, read_summary

log = logging.getLogger(__name__)

LIBRARY = "library"  # the base of a task the run took from its initial library (summary.json)
_ACTIVATIONS = {"tanh": "Tanh", "relu": "ReLU"}  # ppo.activation -> the torch class name in meta


def skill_key(meta: dict[str, Any], fallback: str = "") -> str:
    """A short hash of a skill's files (their checksums): the same skill copied anywhere has the
    same key, so transfers measured from it are found again."""
    files = meta.get("files") or {"id": fallback}
    return hashlib.sha256(json.dumps(sorted(files.items())).encode()).hexdigest()[:10]


def base_label(task: str, key: str) -> str:
    """The base name of the transfers measured from the library skill `key` of `task`."""
    return f"{task}@{key}"


@dataclass(frozen=True)
class LibrarySkill:
    """One skill of an initial library: which task, where it is read from, its key."""

    task: str
    id: str
    path: Path
    key: str
    meta: dict[str, Any] = field(hash=False, compare=False)

    @property
    def label(self) -> str:
        """The base name of the transfers measured from this skill."""
        return base_label(self.task, self.key)

    def get(self) -> Skill:
        """The skill, its files checked against their checksums."""
        return SkillLibrary(self.path.parent).get(self.id)

    def to_dict(self) -> dict[str, Any]:
        """The skill as recorded in library.json and summary.json."""
        return {
            "task": self.task,
            "id": self.id,
            "path": str(self.path),
            "key": self.key,
            "seed": self.meta.get("seed"),
            "base": self.meta.get("base"),
            "outcome": self.meta.get("outcome"),
            "success_rate": self.meta.get("success_rate"),
            "env_steps": self.meta.get("env_steps"),
        }


@dataclass
class InitialLibrary:
    """M_0 as read from `source`: the skill chosen for each task of the task set it covers,
    the ones skipped (`library_strict=false`) and the tasks it has that the task set lacks."""

    source: str
    skills: dict[str, LibrarySkill]
    skipped: list[dict[str, str]] = field(default_factory=list)
    outside: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """M_0 as recorded in library.json and summary.json."""
        return {
            "source": self.source,
            "skills": {t: s.to_dict() for t, s in self.skills.items()},
            "skipped": list(self.skipped),
            "outside_task_set": list(self.outside),
        }


def reached_threshold(meta: dict[str, Any], threshold: float) -> bool:
    """Whether a skill reached `threshold`: a final skill of a run that succeeded there (its
    success rate at least the threshold, when known), or a snapshot taken at `threshold` or
    above."""
    snap = meta.get("snapshot_threshold")
    if snap is not None:
        return float(snap) >= threshold - 1e-9
    if meta.get("outcome") != "success":
        return False
    rate = meta.get("success_rate")
    return rate is None or float(rate) >= threshold - 1e-9


def _shape_wanted(settings: Settings, task: str) -> dict[str, Any]:
    """The network of this run's preset and the observation and action sizes of `task`."""
    from skill_builder.env.meta_world import MetaWorldTask

    env = MetaWorldTask(task, goal_seed=settings.env.goal_seed)
    try:
        obs_dim, act_dim = int(env.observation_space.shape[0]), int(env.action_space.shape[0])
    finally:
        env.close()
    return {
        "net_arch": {"pi": list(settings.ppo.policy_net), "vf": list(settings.ppo.value_net)},
        "activation": _ACTIVATIONS.get(settings.ppo.activation, settings.ppo.activation),
        "obs_dim": obs_dim,
        "act_dim": act_dim,
    }


def _shape_problem(meta: dict[str, Any], wanted: dict[str, Any]) -> str | None:
    """How a skill's network or spaces differ from `wanted` (None: they match)."""
    have = meta.get("policy_kwargs") or {}
    parts = []
    if have.get("net_arch") != wanted["net_arch"] or have.get("activation") != wanted["activation"]:
        parts.append(
            f"network {have.get('net_arch')} ({have.get('activation')}), this run uses "
            f"{wanted['net_arch']} ({wanted['activation']})"
        )
    for key, what in (("obs_dim", "observation"), ("act_dim", "action")):
        if have.get(key) != wanted[key]:
            parts.append(f"{what} size {have.get(key)}, this run's tasks have {wanted[key]}")
    return "has " + "; ".join(parts) if parts else None


def _candidates(root: Path) -> tuple[dict[str, list[Path]], str, Path]:
    """Skill folders by task hint (the id's first part), what kind of folder `root` is, and the
    folder the skills are in."""
    if (root / SUMMARY).exists():
        found: dict[str, list[Path]] = {}
        for task, info in read_summary(root).per_task.items():
            if info.skill:
                found.setdefault(task, []).append(root / "skills" / info.skill)
        return found, "continual run", root / "skills"
    kind = "skill library"
    if not any(p.parent.name[:1] != "." for p in root.glob("*/meta.json")) and (root / "skills").is_dir():
        root, kind = root / "skills", "store"
    found = {}
    for meta in sorted(root.glob("*/meta.json")):
        if meta.parent.name.startswith("."):
            continue  # a skill being written
        found.setdefault(meta.parent.name.split("__")[0], []).append(meta.parent)
    if not found:
        raise UserError(f"library {root} holds no skills (no <skill id>/meta.json folders and no skills/ folder)")
    return found, kind, root


@dataclass
class _Selection:
    """What open_library gathers over the tasks: the skills it skipped, and the shapes this run wants."""

    settings: Settings
    strict: bool  # a refused skill is a UserError, not a warning
    skipped: list[dict[str, str]] = field(default_factory=list)
    wanted: dict[str, Any] | None = None  # the network and space shapes, read once from a task's env

    def refuse(self, task: str, skill_id: str, why: str) -> None:
        """Refuse the skill `skill_id` of `task`: a UserError when strict, else a warning and a skip."""
        message = f"library skill {skill_id} ({task}) {why}"
        if self.strict:
            raise UserError(f"{message}; set library_strict=false to skip it")
        log.warning("%s: skipped", message)
        self.skipped.append({"task": task, "id": skill_id, "why": why})

    def problem(self, task: str, folder: Path, meta: dict[str, Any]) -> str | None:
        """What makes a skill of `task` unusable: its checksums, else its shapes (None: nothing)."""
        problem = checksum_problem(folder, meta)
        if problem is not None:
            problem = f"is corrupted: {problem}"
        else:
            self.wanted = self.wanted or _shape_wanted(self.settings, task)
            problem = _shape_problem(meta, self.wanted)
        return problem


def open_library(path: str | Path, settings: Settings, strict: bool = True) -> InitialLibrary:
    """Read M_0 from `path` for the tasks of `settings.tasks`, without writing anything.

    Per task, the newest skill that reached `budget.threshold` is chosen (in a continual run
    folder: the skill its summary lists); it must also have this run's network, observation and
    action shapes and match its checksums. A task whose skills never reached the threshold, or
    whose chosen skill fails a check, is a UserError naming the skill; with `strict=False` it is
    skipped with a warning (the next reached skill is tried, else the task is learned anew)."""
    root = Path(path).expanduser().resolve()
    if not root.is_dir():
        raise UserError(f"library folder {root} does not exist")
    found, kind, skills_dir = _candidates(root)
    if skills_dir == (settings.store / "skills").resolve():
        # the run's transfers would add their skills to it: a library is only ever read
        raise UserError(
            f"library {root} is this store's own skill folder; extend a finished continual run with a larger "
            "task set instead, or give library= a continual run folder or another store"
        )
    selection = _Selection(settings, strict)
    chosen: dict[str, LibrarySkill] = {}
    for task in settings.tasks:
        skill = _choose(task, _entries(task, found.get(task, []), selection), selection)
        if skill is not None:
            chosen[task] = skill
    if not chosen:
        message = f"library {root} gives no usable skill for the tasks {', '.join(settings.tasks)}"
        if strict:
            raise UserError(f"{message}; give another library= or set library_strict=false to learn them anew")
        log.warning("%s: every task is learned anew", message)
    outside = sorted(t for t in found if t not in settings.tasks)
    if outside:
        log.info("library %s also has skills of %s (not in the task set: not used)", root, ", ".join(outside))
    log.info(
        "initial library %s (%s): %s",
        root,
        kind,
        ", ".join(f"{t} <- {s.id}" for t, s in chosen.items()) or "no usable skill",
    )
    return InitialLibrary(str(root), chosen, selection.skipped, outside)


def _entries(task: str, folders: list[Path], selection: _Selection) -> list[tuple[Path, dict[str, Any]]]:
    """The skill folders of `task` with their meta.json; one missing or corrupted is refused."""
    entries = []
    for folder in folders:
        try:
            meta = read_json(folder / "meta.json")
        except FileNotFoundError:
            selection.refuse(task, folder.name, f"is missing: no {folder}")
            continue
        except UserError as ex:
            selection.refuse(task, folder.name, f"is corrupted: {ex}")
            continue
        if not isinstance(meta.get("task"), str):
            selection.refuse(task, folder.name, "is corrupted: its meta.json names no task")
        elif meta["task"] == task:
            entries.append((folder, meta))
    return entries


def _choose(task: str, entries: list[tuple[Path, dict[str, Any]]], selection: _Selection) -> LibrarySkill | None:
    """The newest of `entries` that reached the threshold and passes the checks (None: none does)."""
    threshold = selection.settings.budget.threshold
    entries = sorted(
        entries, key=lambda e: (reached_threshold(e[1], threshold), e[1].get("created", 0.0)), reverse=True
    )
    for folder, meta in entries:
        if not reached_threshold(meta, threshold):
            rate = meta.get("success_rate")
            selection.refuse(
                task,
                folder.name,
                f"did not reach the threshold {threshold:g} (outcome {meta.get('outcome')}, success rate "
                + (f"{rate:.2f})" if isinstance(rate, int | float) else "unknown)"),
            )
            break  # the rest are older failures
        problem = selection.problem(task, folder, meta)
        if problem is not None:
            selection.refuse(task, folder.name, problem)
            continue
        return LibrarySkill(task, folder.name, folder, skill_key(meta, folder.name), meta)
    return None


def install(skill: LibrarySkill, library: SkillLibrary, source: str) -> Skill:
    """Copy a library skill into a run's own `library` (same id and files), its meta.json
    gaining `source` (the library, folder, id and key it came from); an existing copy is kept."""
    meta = read_json(skill.path / "meta.json")
    meta = {k: v for k, v in meta.items() if k not in ("sha256", "schema_version")}
    if meta.get("source"):
        meta["origin"] = meta.get("origin") or meta["source"]  # where it first came from
    meta["source"] = {"library": source, "path": str(skill.path), "id": skill.id, "key": skill.key}
    return library.copy_in(skill.path, skill.id, meta)


def own_skill(library: SkillLibrary, task: str, skill_id: str) -> LibrarySkill:
    """A skill of a run's own library as a base for the run's new tasks."""
    skill = library.get(skill_id)
    return LibrarySkill(task, skill.id, skill.path, skill_key(skill.meta, skill.id), skill.meta)


def missing_keys(
    settings: Settings, bases: dict[str, LibrarySkill], new: list[str], seeds: list[int]
) -> tuple[list[RunKey], list[RunKey]]:
    """The runs a plan of the `new` tasks from the held skills `bases` needs beside the scratch
    runs: held skill -> new (under its label) and new -> new (no diagonal), the latter from base
    skills that reached the threshold."""
    held = [RunKey.held(bases[b], t, s) for s in seeds for b in bases for t in new]
    store = [RunKey(b, t, s) for s in seeds for b in new for t in new if b != t]
    return held, drop_failed_bases(settings, store)


def ensure_missing_costs(
    dispatcher: Dispatcher,
    bases: dict[str, LibrarySkill],
    new: list[str],
    seeds: list[int],
    transfers: bool = True,
) -> dict[str, Any]:
    """Run the missing runs a continual run from `bases` (M_0's skills that may be bases) needs
    to plan the `new` tasks: scratch -> new, then (with `transfers`) `missing_keys`. Returns how
    many runs that is against the full matrix of the task set."""
    settings = dispatcher.settings
    n_tasks, n_seeds = len(settings.tasks), len(seeds)
    scratch_ran = ensure_scratch(dispatcher, new, seeds)
    held, store = missing_keys(settings, bases, new, seeds) if transfers else ([], [])
    needed = held + store
    ran = dispatcher.run(Want(k, settings.pause_at) for k in needed)
    full_transfers = n_tasks * n_tasks * n_seeds if transfers else 0
    store_missing = sum(
        not has_record(run_dir(settings.store, b, t, s)) for s in seeds for b in settings.tasks for t in settings.tasks
    )
    info = {
        "seeds": list(seeds),
        "new_tasks": list(new),
        "library_bases": list(bases),
        "scratch_runs": len(new) * n_seeds,
        "scratch_runs_full": n_tasks * n_seeds,
        "transfer_runs": len(needed),
        "library_transfer_runs": len(held),
        "new_transfer_runs": len(store),
        "transfer_runs_full": full_transfers,
        "transfer_runs_saved": full_transfers - len(needed),
        "full_matrix_missing_here": store_missing if transfers else 0,
        "already_recorded": len(needed) - len(ran),
        "ran": len(scratch_ran) + len(ran),
    }
    return info


def race_missing_costs(
    dispatcher: Dispatcher,
    bases: dict[str, LibrarySkill],
    held: list[str],
    new: list[str],
    seeds: list[int],
    race: RaceConfig,
    cost_model: str = "expected",
) -> dict[str, Any]:
    """`ensure_missing_costs` measuring only what the race asks for (learn/race.py): scratch ->
    new, then a race into each new task among the held skills and the other new tasks, then the
    planned tree's censored edges to their end. Returns the same counts."""
    scratch_ran = ensure_scratch(dispatcher, new, seeds)
    dispatcher = dispatcher.using(dispatcher.settings.to_threshold())
    settings = dispatcher.settings
    lib = _LibraryRace(settings, bases, held, new, seeds, race, cost_model)
    before = len(lib.recorded())
    races = [Race(t, s, lib.arms(t, s)) for s in seeds[: race.first_seeds] for t in new]
    run_races(dispatcher, races, race, lib.key)
    verify(dispatcher, lib.tree_runs, lib.key)
    if race.extra_seeds == "posterior":
        extra = _library_extra(settings, bases, held, new, seeds, cost_model, lib.key)
        add_seeds(dispatcher, seed_rule(race), extra, lib.tree_runs)
    log_spent(settings, seeds, len(new) * (len(bases) + len(new) - 1))
    return lib.counts(len(new) * len(seeds), len(scratch_ran), before)


@dataclass
class _LibraryRace:
    """The race into the new tasks among the held skills (by label) and the other new tasks:
    its arms, its runs, the runs it has recorded and the tree's runs it must see to their end."""

    settings: Settings
    bases: dict[str, LibrarySkill]
    held: list[str]
    new: list[str]
    seeds: list[int]
    race: RaceConfig
    cost_model: str

    @functools.cached_property
    def by_label(self) -> dict[str, LibrarySkill]:
        return {skill.label: skill for skill in self.bases.values()}

    def key(self, base: str, target: str, seed: int) -> RunKey:
        """The run of an arm: from a held skill (by its label) or from the store's scratch skill."""
        if base in self.by_label:
            return RunKey.held(self.by_label[base], target, seed)
        return RunKey(base, target, seed)

    def arms(self, target: str, seed: int) -> list[str]:
        store = [b for b in self.new if b != target and clonable(self.settings, b, seed)]
        return [skill.label for skill in self.bases.values()] + store

    def recorded(self) -> list[tuple[str, str, int]]:
        candidates = [(b, t, s) for s in self.seeds for t in self.new for b in [*self.by_label, *self.new] if b != t]
        return [(b, t, s) for b, t, s in candidates if has_record(run_dir(self.settings.store, b, t, s))]

    def tree_runs(self) -> list[tuple[str, str, int]]:
        settings, bases = self.settings, self.bases
        weights = planning_costs(settings, bases, self.held, self.cost_model)
        tree = plan(weights, "optimal", tasks=settings.tasks, learned={h: SCRATCH for h in self.held})
        edges = [
            (bases[b].label if b in bases else b, t) for t, b in tree.parent.items() if t in self.new and b != SCRATCH
        ]
        runs = [(b, t, s) for b, t in edges for s in self.seeds if b in self.by_label or clonable(settings, b, s)]
        return standing(settings, runs, self.race)

    def counts(self, scratch: int, scratch_ran: int, before: int) -> dict[str, Any]:
        """What the race measured, in `ensure_missing_costs`'s counts (`before`: runs recorded already)."""
        measured, labels = self.recorded(), self.by_label
        full = len(self.settings.tasks) ** 2 * len(self.seeds)
        return {
            "seeds": list(self.seeds),
            "new_tasks": list(self.new),
            "library_bases": list(self.bases),
            "schedule": "race",
            "scratch_runs": scratch,
            "scratch_runs_full": len(self.settings.tasks) * len(self.seeds),
            "transfer_runs": len(measured),
            "library_transfer_runs": sum(b in labels for b, _, _ in measured),
            "new_transfer_runs": sum(b not in labels for b, _, _ in measured),
            "transfer_runs_full": full,
            "transfer_runs_saved": full - len(measured),
            "already_recorded": before,
            "ran": scratch_ran + len(measured) - before,
        }


def _library_extra(
    settings: Settings,
    bases: dict[str, LibrarySkill],
    held: list[str],
    new: list[str],
    seeds: list[int],
    model: str,
    key: Any,
) -> Any:
    """What the posterior rule needs to add seeds into the new tasks (learn/race.py Extra): the
    records in task names, the held tasks in the root, a held skill's runs under its label."""
    labels = {t: skill.label for t, skill in bases.items()}

    def label(base: str) -> str:
        return labels.get(base, base)

    def can_clone(base: str, seed: int) -> bool:
        return base in bases or clonable(settings, base, seed)

    pairs = [(b, t) for t in new for b in [*bases, *new] if b != t]
    return Extra(
        records=lambda: library_records(settings, bases, held),
        weights=lambda recs: library_weights(settings, recs, held, model),
        open_runs=lambda: open_runs(settings, pairs, seeds, label, can_clone),
        key=key,
        label=label,
        held=tuple(held),
    )


def planning_costs(
    settings: Settings,
    bases: dict[str, LibrarySkill],
    learned: list[str],
    model: str = "expected",
) -> pd.DataFrame:
    """The planner's weights for a run whose `learned` tasks hold their own skills: the rows of
    the tasks in `bases` come from the transfers measured from those skills, the store's
    transfers from any learned task are left out."""
    return library_weights(settings, library_records(settings, bases, learned), learned, model)


def library_records(settings: Settings, bases: dict[str, LibrarySkill], learned: list[str]) -> list[RunRecord]:
    """The store's records in task names: a transfer from a held skill reads as one from its task,
    the store's own transfers from a learned task are left out."""
    return with_bases(planning_records(settings.store), {s.label: t for t, s in bases.items()}, drop=learned)


def library_weights(settings: Settings, records: list[RunRecord], learned: list[str], model: str) -> pd.DataFrame:
    """The planner's weights on `records` (task names), every task not learned with a scratch cost."""
    weights = edge_costs(records, settings.tasks, model, settings.budget.threshold, float(settings.budget.max_steps))
    return fill_scratch(weights, settings.budget.max_steps, [t for t in settings.tasks if t not in learned])
