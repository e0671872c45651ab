"""What a number was measured on: the CPU, the platform and the versions of the numeric stack.

Runs are deterministic on one kind of CPU, not across them (docs/operations.md), so every run
record names the machine type it was made on, and the benchmarks name theirs.
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import os
import platform
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from skill_builder import __version__

VERSIONED = ("torch", "stable-baselines3", "metaworld", "mujoco", "gymnasium", "numpy")
THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def cpu_model() -> str | None:
    """The CPU's model name from /proc/cpuinfo (None where there is none)."""
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith(("model name", "hardware", "cpu model")):
                return line.split(":", 1)[1].strip()
    return None


def _mem_total_mib() -> float | None:
    with contextlib.suppress(OSError, ValueError, IndexError):
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                return int(line.split()[1]) / 1024
    return None


def version(package: str) -> str | None:
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return None


def machine_type(packages: tuple[str, ...] = VERSIONED) -> dict[str, Any]:
    """What decides a run's numbers besides its config: CPU model, platform, Python, versions
    (this package's among them)."""
    return {
        "cpu_model": cpu_model(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "versions": {"skill-builder": __version__, **{p: version(p) for p in packages}},
    }


def machine_info(packages: tuple[str, ...] = VERSIONED) -> dict[str, Any]:
    """The machine type, with what a benchmark also needs: cores, memory, host, threads, date."""
    return {
        "nproc": os.cpu_count(),
        "affinity": sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        **machine_type(packages),
        "mem_total_mib": _mem_total_mib(),
        "hostname": platform.node(),
        "thread_env": {v: os.environ.get(v) for v in THREAD_VARS},
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
    }


def machine_types(records: list[Any]) -> list[str]:
    """The distinct CPU models the run records name (records from before the field name none)."""
    return sorted({r.machine["cpu_model"] for r in records if r.machine and r.machine.get("cpu_model")})
