"""Shared helpers: run the real CLI in a subprocess, snapshot a store, and a tiny scratch store
trained once per test session (shared by the xdist workers) that modules copy."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from filelock import FileLock

ROOT = Path(__file__).resolve().parents[1]
# tiny runs never reach the threshold, so their skills are bases only with allow_failed_base
# (and one seed per edge keeps the matrix small)
TINY = [
    "ppo=tiny",
    "budget=tiny",
    "logger=disabled",
    "transfer.warmup_steps=1000",
    "transfer.allow_failed_base=true",
    "matrix_seeds=[0]",
]


def cli(*args: str, timeout: float = 600, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """Run `python -m skill_builder ARGS` from an unrelated working directory."""
    full_env = {**os.environ, **(env or {})}
    full_env.pop("HYDRA_FULL_ERROR", None)
    return subprocess.run(
        [sys.executable, "-m", "skill_builder", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd="/",
        env=full_env,
    )


def snapshot(root: Path) -> dict[str, tuple[int, float]]:
    """Every file under `root` with its size and mtime."""
    return {
        str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime)
        for p in sorted(Path(root).rglob("*"))
        if p.is_file()
    }


@pytest.fixture
def store(tmp_path: Path) -> Path:
    path = tmp_path / "store"
    path.mkdir()
    return path


SCRATCH_TASKS = ("reach-v3", "drawer-close-v3")


@pytest.fixture(scope="session")
def tiny_scratch_store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A store with the TINY scratch runs (seed 0) of reach-v3 and drawer-close-v3, trained by the
    real CLI once per session: the first xdist worker trains it, the others wait and reuse it.
    Read-only: copy it with `copy_store` before changing anything."""
    shared = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        shared = shared.parent  # every worker's base temp sits in one session folder
    store = shared / "tiny-scratch-store"
    with FileLock(str(store) + ".lock"):
        if not (store / ".complete").exists():
            shutil.rmtree(store, ignore_errors=True)
            for task in SCRATCH_TASKS:
                result = cli("mode=train", f"task={task}", *TINY, f"store={store}", f"outputs={shared / 'outputs'}")
                assert result.returncode == 0, result.stderr
            (store / ".complete").touch()
    return store


def copy_store(source: Path, dest: Path) -> Path:
    """A private copy of a store at `dest` (its parent is created)."""
    dest.parent.mkdir(parents=True, exist_ok=True)
    shutil.copytree(source, dest, ignore=shutil.ignore_patterns(".complete"))
    return dest
