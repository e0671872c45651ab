"""Where the default suite's CPU time goes, by kind: `bash dev.sh test -p tests.suite_cost`.

Each test process (every xdist worker, or the one process) counts its own CPU time, the CPU
time of the processes it started and waited for (the CLI runs that need a process of their own,
wandb's, the wheel build), the time inside in-process trainings (`rl.training._train`: one
thread, so wall time is CPU time) and inside Hydra's config composition (`compose` and the
entry point's two composes per command). The controller (or the one process) prints the sums,
so the floor of what the assertions need (trainings, processes, composes) can be read as a share
of the whole, and the time of trainings that repeat one another: the same run (base skill,
target, seed, config hash, budget) trained again by another test. It wraps two private
functions, which is why it is a measuring tool and not part of a default run.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import time
from pathlib import Path
from typing import Any

import pytest

KINDS = ("training", "processes", "composes")
_spent = dict.fromkeys(KINDS, 0.0)
_count = dict.fromkeys(KINDS, 0)
_trainings: list[tuple[str, float]] = []  # (what was trained, seconds)
_START = pytest.StashKey[tuple[float, float]]()  # this process's CPU and its children's at the start


def _timed(kind: str, fn: Any) -> Any:
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            seconds = time.perf_counter() - start
            _spent[kind] += seconds
            _count[kind] += 1
            if kind == "training":
                _trainings.append((_identity(args[0]), seconds))

    return wrapper


def _identity(spec: Any) -> str:
    """What a run trains: two runs with the same identity train the same thing."""
    from skill_builder.rl.training import run_hash

    base = getattr(spec.base_skill, "id", spec.base)
    budget = (spec.budget.max_steps, spec.pause_at, spec.cap_steps, spec.stop_cap)
    return f"{base}->{spec.task} s{spec.seed} {run_hash(spec)} {budget}"


def _cpu(who: int) -> float:
    usage = resource.getrusage(who)
    return usage.ru_utime + usage.ru_stime


def pytest_configure(config: pytest.Config) -> None:
    from hydra._internal.config_loader_impl import ConfigLoaderImpl

    from skill_builder.rl import training

    training._train = _timed("training", training._train)
    ConfigLoaderImpl.load_configuration = _timed("composes", ConfigLoaderImpl.load_configuration)
    config.stash[_START] = (_cpu(resource.RUSAGE_SELF), _cpu(resource.RUSAGE_CHILDREN))


def _folder(config: pytest.Config) -> Path:
    """This test run's folder: named after the xdist controller, the workers' parent."""
    run = str(os.getppid() if _worker() else os.getpid())
    folder = Path(config.rootpath) / ".pytest_suite_cost" / run
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def _worker() -> str | None:
    return os.environ.get("PYTEST_XDIST_WORKER")


def pytest_sessionfinish(session: pytest.Session) -> None:
    if _worker() is None and session.config.pluginmanager.hasplugin("dsession"):
        return  # the xdist controller runs no tests; it sums the workers' files below
    self_start, children_start = session.config.stash[_START]
    totals = {
        "cpu": _cpu(resource.RUSAGE_SELF) - self_start,
        "processes": _cpu(resource.RUSAGE_CHILDREN) - children_start,
        "training": _spent["training"],
        "composes": _spent["composes"],
        "counts": {**_count, "processes": None},
        "trainings": _trainings,
    }
    (_folder(session.config) / f"{_worker() or 'main'}.json").write_text(json.dumps(totals))


def pytest_terminal_summary(terminalreporter: Any, config: pytest.Config) -> None:
    if _worker() is not None:
        return
    folder = _folder(config)
    parts = [json.loads(p.read_text()) for p in sorted(folder.glob("*.json"))]
    shutil.rmtree(folder)
    if not parts:
        return
    total = {k: sum(p[k] for p in parts) for k in ("cpu", "processes", "training", "composes")}
    whole = total["cpu"] + total["processes"]
    floor = total["training"] + total["processes"] + total["composes"]
    count = {k: sum(p["counts"][k] for p in parts) for k in ("training", "composes")}
    write = terminalreporter.write_line
    write(f"suite cost ({len(parts)} test process(es)): {whole:.0f} s of CPU in all")
    write(f"  in-process trainings {total['training']:.0f} s ({count['training']} runs)")
    write(f"  processes the tests started {total['processes']:.0f} s")
    write(f"  Hydra composes {total['composes']:.0f} s ({count['composes']} composes)")
    write(f"  these three {floor:.0f} s = {floor / whole:.0%}; the rest {whole - floor:.0f} s")
    seen: set[str] = set()
    repeats = []
    for what, seconds in (t for p in parts for t in p["trainings"]):
        if what in seen:
            repeats.append(seconds)
        seen.add(what)
    write(f"  trainings that repeat an earlier one: {sum(repeats):.0f} s ({len(repeats)} runs)")
