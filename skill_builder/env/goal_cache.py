"""MT1's goal variations of a task, kept in a file: building them resets an env 50 times (0.8 s of
every job's setup), and they are the same Task objects every time for one Meta-World and numpy.

The file holds the pickled list of `metaworld.Task` (env name and the pickled data `set_task` reads)
under `$SKILL_BUILDER_CACHE` (default `~/.cache/skill-builder`), named by the task, the goal seed and
the Meta-World and numpy versions; it is written aside and renamed in, and one that does not read
back as such a list is ignored (and rewritten).
"""

from __future__ import annotations

import os
import pickle
import tempfile
from pathlib import Path
from typing import Any


def cache_dir() -> Path:
    return Path(os.environ.get("SKILL_BUILDER_CACHE") or Path.home() / ".cache" / "skill-builder")


def path_for(task: str, goal_seed: int) -> Path:
    from importlib.metadata import version

    stamp = f"metaworld{version('metaworld')}-numpy{version('numpy')}"
    return cache_dir() / "goals" / f"{task}-seed{goal_seed}-{stamp}.pkl"


def load(task: str, goal_seed: int) -> list[Any] | None:
    """The cached variations, or None (none cached, or a file that is not what `save` writes)."""
    from metaworld.types import Task

    try:
        goals = pickle.loads(path_for(task, goal_seed).read_bytes())
    except Exception:  # missing, unreadable or from another layout: build them again
        return None
    if not (isinstance(goals, list) and goals and all(type(g) is Task and g.env_name == task for g in goals)):
        return None
    return goals


def save(task: str, goal_seed: int, goals: list[Any]) -> None:
    """Write the variations (best effort: a read-only home only costs the next job the 0.8 s)."""
    path = path_for(task, goal_seed)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path.parent, prefix=f".{path.name}.", delete=False) as tmp:
            tmp.write(pickle.dumps(list(goals)))
        os.replace(tmp.name, path)
    except OSError:
        pass
