"""Where everything lives in a store: the one home of its folder names and filters.

    <store>/runs/<base>__<task>/seed<k>/        one run (record.json, curve.csv)
    <store>/runs/scratch__<task>/random_policy.json
    <store>/skills/<id>/                        one skill (meta.json, model.zip, obs_rms.npz)
    <store>/continual/<rule>/seed<k>/           one continual run (summary.json, attempts/, skills/)

A folder moved aside by `force=true` is renamed `seed<k>.replaced-<time>` and is never read again.
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import shutil
import time
from collections.abc import Iterable, Iterator
from pathlib import Path

from skill_builder.env.tasks import SCRATCH
from skill_builder.errors import UserError
from skill_builder.store.summary import SUMMARY, ContinualSummary, read_summary

log = logging.getLogger(__name__)
SEED_DIR = re.compile(r"^seed(\d+)$")
RECORD = "record.json"  # a run's result, written last: its presence marks a finished run


def is_seed_dir(path: Path) -> bool:
    """A `seed<k>` folder (not one moved aside as `seed<k>.replaced-<time>`)."""
    return SEED_DIR.match(Path(path).name) is not None


def seed_of(path: Path) -> int:
    """The k of a `seed<k>` folder."""
    match = SEED_DIR.match(Path(path).name)
    if match is None:
        raise ValueError(f"{path} is not a seed<k> folder")
    return int(match.group(1))


def seed_dirs(paths: Iterable[Path]) -> list[Path]:
    """The `seed<k>` folders among `paths`, in seed order."""
    return sorted((Path(p) for p in paths if is_seed_dir(p)), key=lambda p: (str(p.parent), seed_of(p)))


def run_dir(store: Path, base: str, task: str, seed: int) -> Path:
    """The folder of one run: `<store>/runs/<base>__<task>/seed<seed>`."""
    return Path(store) / "runs" / f"{base}__{task}" / f"seed{seed}"


def has_record(folder: Path) -> bool:
    """Whether the run folder holds its record, i.e. the run finished (it may still go on)."""
    return (Path(folder) / RECORD).exists()


def run_dirs(store: Path, base: str = "*", task: str = "*", filename: str = RECORD) -> list[Path]:
    """Every run folder of `base` -> `task` (globs allowed) that holds `filename` (a path inside
    it), seed folders only."""
    depth = len(Path(filename).parts)
    return seed_dirs(p.parents[depth - 1] for p in Path(store).glob(f"runs/{base}__{task}/seed*/{filename}"))


def scratch_dirs(store: Path, task: str, filename: str = RECORD) -> list[Path]:
    """The scratch run folders of `task` that hold `filename`, in seed order."""
    return run_dirs(store, SCRATCH, task, filename)


def random_policy_path(store: Path, task: str) -> Path:
    """Where a task's uniformly random policy return is kept, beside its scratch runs."""
    return Path(store) / "runs" / f"{SCRATCH}__{task}" / "random_policy.json"


def skills_dir(root: Path) -> Path:
    """The skill folder of a store or of a continual run."""
    return Path(root) / "skills"


def continual_dir(store: Path, rule: str, seed: int) -> Path:
    """The folder of one continual run: `<store>/continual/<rule>/seed<seed>`."""
    return Path(store) / "continual" / rule / f"seed{seed}"


def continual_dirs(store: Path, rule: str = "*", filename: str = SUMMARY) -> list[Path]:
    """Every continual run folder of `rule` (a glob) that holds `filename`, seed folders only."""
    return seed_dirs(p.parent for p in Path(store).glob(f"continual/{rule}/seed*/{filename}"))


def load_summaries(store: Path, rule: str = "*") -> list[ContinualSummary]:
    """Every finished continual summary in a store (each with its `folder`); unreadable ones
    are skipped with a warning."""
    out = []
    for folder in continual_dirs(store, rule):
        try:
            out.append(read_summary(folder))
        except UserError as ex:
            log.warning("skipped %s: %s", folder / SUMMARY, ex)
    return out


def move_aside(path: Path) -> Path:
    """Rename `path` to `<name>.replaced-<time>` (never deleted); returns the new path."""
    aside = Path(path).with_name(f"{Path(path).name}.replaced-{time.strftime('%Y%m%d-%H%M%S')}")
    shutil.move(path, aside)
    log.info("force=true: moved %s aside to %s", path, aside)
    return aside


@contextlib.contextmanager
def run_lock(folder: Path) -> Iterator[bool]:
    """Hold `<folder>/.lock` (an exclusive flock) while a run trains, so two jobs never train the
    same run: a second one waits, then sees the first's record. Yields whether it had to wait.
    The lock goes with its process, however it ends (kill -9 included); folders made only to hold
    it are removed again when nothing else was written (a run that failed before it started)."""
    import fcntl

    folder = Path(folder)
    made = [p for p in (folder.parent, folder) if not p.exists()]
    folder.mkdir(parents=True, exist_ok=True)
    lock = folder / ".lock"
    waited = False
    while True:
        handle = open(lock, "a+")  # noqa: SIM115  (held across the yield)
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            log.info("waiting for %s: another process is training this run", folder)
            fcntl.flock(handle, fcntl.LOCK_EX)
            waited = True
        # the holder may have removed the lock file (it wrote nothing): lock the file that is there
        if lock.exists() and os.fstat(handle.fileno()).st_ino == os.stat(lock).st_ino:
            break
        handle.close()
        folder.mkdir(parents=True, exist_ok=True)
    try:
        yield waited
    finally:
        if made and [p.name for p in folder.iterdir()] == [".lock"]:
            lock.unlink()
            for p in reversed(made):
                if p.exists() and not any(p.iterdir()):
                    p.rmdir()
        handle.close()  # releases the lock
