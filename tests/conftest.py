"""Shared helpers: run the real CLI in a subprocess or its entry point in this process, snapshot
a store, and a tiny scratch store trained once per test session (shared by the xdist workers)
that modules copy; the longest tests are scheduled first."""

from __future__ import annotations

import contextlib
import io
import logging
import os
import random
import shutil
import signal
import subprocess
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import TextIO

import pytest
from filelock import FileLock

ROOT = Path(__file__).resolve().parents[1]
# tiny runs never reach the threshold, so their skills are bases only with allow_failed_base
# (and one seed per edge keeps the matrix small); a transfer's warm-up is short, its critic fit too
TINY = [
    "ppo=tiny",
    "budget=tiny",
    "logger=disabled",
    "transfer.warmup_steps=1000",
    "transfer.warmup_max_epochs=30",
    "transfer.allow_failed_base=true",
    "matrix_seeds=[0]",
    "matrix_schedule=full",  # the full matrix's path; the race's tests ask for it
    "report_after=false",  # the store report after a continual run: tests/test_library.py checks it once
    "curriculum.draws=100",  # a continual run's predictive distribution: 100 simulated runs, not 1,000
]


# The longest tests of the default suite, longest first. They start first, one per xdist
# worker in turn (`--dist worksteal` hands worker k the k-th of equal slices of the collection,
# then lets idle workers take tests from the others' queues), so the short tests are balanced
# around them instead of one of them starting last and setting the wall time on its own.
RUN_FIRST = (
    "tests/test_training.py::test_reach_learns_to_90_percent_with_default_preset",
    "tests/test_library.py::test_extending_a_finished_run_keeps_its_records_and_skills",
    "tests/test_library.py::test_a_run_from_a_library_never_retrains_it_and_plans_with_it_in_the_root",
    "tests/test_sweeps.py::test_sweep_with_basic_launcher_gives_the_matrix",
    "tests/test_resume.py::test_kill_9_then_rerun_resumes_a_continuous_run",
    "tests/test_library.py::test_a_library_skill_is_the_base_the_plan_gives_it",
    "tests/test_tracking.py::test_each_multirun_job_is_its_own_run_in_the_sweep_group",
    "tests/test_tracking.py::test_unreachable_wandb_only_warns",
)


@pytest.hookimpl(trylast=True)  # after `-m` and `-k` have deselected
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    rank = {nodeid: i for i, nodeid in enumerate(RUN_FIRST)}
    first = sorted((item for item in items if item.nodeid in rank), key=lambda item: rank[item.nodeid])
    rest = iter([item for item in items if item.nodeid not in rank])  # in their own order
    workers = max(1, int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")))
    ordered: list[pytest.Item] = []
    left = len(items)
    for k in range(workers):  # the slices worksteal deals out, each led by its long tests
        size = left // (workers - k)
        lead = first[k::workers]
        ordered += lead + [next(rest) for _ in range(max(0, size - len(lead)))]
        left -= size
    items[:] = ordered + list(rest)


@pytest.fixture(scope="session", autouse=True)
def one_torch_thread() -> None:
    """One torch thread in the test processes, as in every run of the app (ppo.torch_threads=1):
    with one test process per core, more threads only contend (small fits run many times slower)."""
    import torch

    torch.set_num_threads(1)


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


def kill_9_once(
    args: list[str], ready: Callable[[], bool], why: str, timeout: float = 300, jitter: float = 0.0
) -> None:
    """Start `python -m skill_builder ARGS` in a process group of its own, wait until `ready()`
    (failing with `why` if the run ends or `timeout` passes first), then after a random moment of
    up to `jitter` seconds kill the whole group with SIGKILL."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "skill_builder", *args],
        cwd="/",
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.time() + timeout
    while not ready():
        assert proc.poll() is None and time.time() < deadline, why
        time.sleep(0.1)
    time.sleep(random.uniform(0.0, jitter))
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()


def cli_in_process(*args: str, cwd: str | Path = "/") -> subprocess.CompletedProcess:
    """Run `python -m skill_builder ARGS` in this process: its entry point (the Hydra app with the
    one-line error report) from `cwd`, returning what `cli` would: the exit code, stdout and stderr
    (with the warnings a fresh interpreter prints). It saves the interpreter start, the imports
    and Meta-World's task setup (several seconds a call), so the many error checks and the
    continual, transfer, library and basic-launcher sweep runs use it; `cli` stays for what needs
    a process of its own: the entry point and its exit code, kill -9 and resume, the scratch
    store the others are compared with, wandb and the launchers that
    start processes."""
    from skill_builder.__main__ import run

    _keep_absl_off_the_capture()
    out, err = io.StringIO(), io.StringIO()
    root = logging.getLogger()
    handlers, level = list(root.handlers), root.level
    argv = sys.argv
    full_error = os.environ.pop("HYDRA_FULL_ERROR", None)
    code = 0
    try:
        with (
            contextlib.chdir(cwd),
            contextlib.redirect_stdout(out),
            contextlib.redirect_stderr(err),
            warnings.catch_warnings(),
        ):
            _fresh_warning_filters(err)
            sys.argv = ["skill_builder", *args]
            try:
                run()
            except SystemExit as ex:
                code = ex.code if isinstance(ex.code, int) else int(ex.code is not None)
    finally:
        sys.argv = argv
        os.environ.pop("HYDRA_FULL_ERROR", None)  # the entry point sets it
        if full_error is not None:
            os.environ["HYDRA_FULL_ERROR"] = full_error
        for handler in root.handlers:  # the job's console and log-file handlers
            if handler not in handlers:
                handler.close()
        root.handlers[:], root.level = handlers, level
    return subprocess.CompletedProcess(["skill_builder", *args], code, out.getvalue(), err.getvalue())


def _keep_absl_off_the_capture() -> None:
    """rliable imports absl, whose log handler keeps the stderr of its import (pytest's capture
    file) and closes it when Hydra resets logging under a redirected stderr; pointed at the real
    stderr, which absl never closes, the tests after it keep their capture."""
    absl = sys.modules.get("absl.logging")
    if absl is not None:
        absl.get_absl_handler().python_handler.stream = sys.__stderr__


def _fresh_warning_filters(stream: TextIO) -> None:
    """A fresh interpreter's warning filters, printing to `stream` (call inside catch_warnings)."""
    warnings.resetwarnings()
    for category in (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning):
        warnings.simplefilter("ignore", category)
    warnings.filterwarnings("default", category=DeprecationWarning, module="__main__")

    def show(
        message: Warning | str,
        category: type[Warning],
        filename: str,
        lineno: int,
        file: TextIO | None = None,
        line: str | None = None,
    ) -> None:
        stream.write(warnings.formatwarning(message, category, filename, lineno, line))

    warnings.showwarning = show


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


def shared_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder every xdist worker of this session sees (the session's base temp without xdist)."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


@pytest.fixture(scope="session")
def tiny_scratch_store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A store with the TINY scratch runs (seed 0) of reach-v3 and drawer-close-v3 (the pair task
    set), trained by one real `mode=train` CLI call once per session: the first xdist worker
    trains it, the others wait and reuse it. Read-only: copy it with `copy_store` before changing
    anything."""
    shared = shared_dir(tmp_path_factory)
    store = shared / "tiny-scratch-store"
    with FileLock(str(store) + ".lock"):
        if not (store / ".complete").exists():
            shutil.rmtree(store, ignore_errors=True)
            result = cli("mode=train", "task_set=pair", *TINY, f"store={store}", f"outputs={shared / 'outputs'}")
            assert result.returncode == 0, result.stderr
            (store / ".complete").touch()
    return store


def tiny_settings(store: Path, *overrides: str):
    """The package's Settings of the TINY preset on the pair task set in `store` (plus
    `overrides`), composed as the command line would: for calling the job functions in-process."""
    from skill_builder.config import compose_config
    from skill_builder.learn.jobs import Settings

    return Settings.from_cfg(compose_config([*TINY, "task_set=pair", f"store={store}", *overrides]))


def copy_store(source: Path, dest: Path, tasks: tuple[str, ...] | None = None) -> Path:
    """A private copy of a store at `dest` (its parent is created); with `tasks`, only the
    scratch runs and skills of those tasks."""
    dest.parent.mkdir(parents=True, exist_ok=True)
    if tasks is None:
        shutil.copytree(source, dest, ignore=shutil.ignore_patterns(".complete"))
        return dest
    for task in tasks:
        shutil.copytree(source / "runs" / f"scratch__{task}", dest / "runs" / f"scratch__{task}")
        for skill in (source / "skills").glob(f"{task}__*"):
            shutil.copytree(skill, dest / "skills" / skill.name)
    return dest


def prime_random_returns(store: Path, source: Path) -> Path:
    """Give `store` the random-policy returns `source` measured (runs/scratch__TASK/random_policy.json,
    which a scratch run writes once per store and task and reuses after), so a test whose checks
    do not involve them skips the 8 random episodes per task (the same values: seed 0, goal seed 0)."""
    for path in source.glob("runs/scratch__*/random_policy.json"):
        target = store / path.relative_to(source)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(path, target)
    return store
