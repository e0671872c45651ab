"""Shared helpers: run the real CLI in a subprocess, snapshot a store."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# tiny runs never reach the threshold, so their skills are bases only with allow_failed_base
TINY = ["ppo=tiny", "budget=tiny", "logger=disabled", "transfer.warmup_steps=1000", "transfer.allow_failed_base=true"]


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
