"""Periodic checkpoints of a run, so a killed or preempted job resumes where it stopped.

A checkpoint is a folder ``<run dir>/checkpoint/`` with the SB3 model (weights, optimiser,
step counter), the VecNormalize statistics, and ``state.json`` (the learning curve so far,
the success window, thresholds reached, warm-up results, RNG states, wall time). It is
written next to the old one and swapped in by renames; a half-written one is never read.
"""

from __future__ import annotations

import base64
import logging
import pickle
import random
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from skill_builder.errors import UserError
from skill_builder.store.files import file_sha256, read_json, write_json

log = logging.getLogger(__name__)
FILES = ("model.zip", "vecnormalize.pkl")


def _rng_state() -> str:
    import torch as th

    state = {"torch": th.get_rng_state().numpy(), "numpy": np.random.get_state(), "python": random.getstate()}
    return base64.b64encode(pickle.dumps(state)).decode()


def restore_rng(blob: str) -> None:
    """Restore the torch, numpy and python RNG states saved with a checkpoint."""
    import torch as th

    state = pickle.loads(base64.b64decode(blob))
    th.set_rng_state(th.as_tensor(state["torch"]))
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])


@contextmanager
def kept_rng() -> Iterator[None]:
    """The torch, numpy and python RNG states after the block as before it (SB3's `load` reseeds
    them all with the saved model's seed)."""
    blob = _rng_state()
    try:
        yield
    finally:
        restore_rng(blob)


def save(run_dir: Path, model: Any, venv: Any, state: dict[str, Any]) -> None:
    """Write a checkpoint of `model` and `venv` (a VecNormalize) with `state`."""
    run_dir = Path(run_dir)
    new, cur, old = run_dir / "checkpoint.new", run_dir / "checkpoint", run_dir / "checkpoint.old"
    shutil.rmtree(new, ignore_errors=True)
    new.mkdir(parents=True)
    model.save(new / "model.zip")
    venv.save(str(new / "vecnormalize.pkl"))
    files = {name: file_sha256(new / name) for name in FILES}
    write_json(new / "state.json", {**state, "rng": _rng_state(), "files": files, "kind": "checkpoint"})
    shutil.rmtree(old, ignore_errors=True)
    if cur.exists():
        cur.rename(old)
    new.rename(cur)
    shutil.rmtree(old, ignore_errors=True)


def _valid(folder: Path) -> dict[str, Any] | None:
    if not (folder / "state.json").exists():
        return None
    try:
        state = read_json(folder / "state.json")
    except UserError as ex:
        log.warning("ignoring broken checkpoint %s: %s", folder, ex)
        return None
    for name, digest in state.get("files", {}).items():
        if not (folder / name).exists() or file_sha256(folder / name) != digest:
            log.warning("ignoring checkpoint %s: %s does not match its checksum", folder, name)
            return None
    return state


def latest(run_dir: Path) -> tuple[Path, dict[str, Any]] | None:
    """The newest complete checkpoint of a run (folder, state), or None."""
    for name in ("checkpoint", "checkpoint.old"):
        folder = Path(run_dir) / name
        state = _valid(folder)
        if state is not None:
            return folder, state
    return None


def remove(run_dir: Path) -> None:
    """Delete a run's checkpoints (after its record is written)."""
    for name in ("checkpoint", "checkpoint.old", "checkpoint.new"):
        shutil.rmtree(Path(run_dir) / name, ignore_errors=True)
