"""Run records: the learning curve (CSV) and the result (JSON) every run writes.

Layout inside a store::

    runs/<base>__<target>/seed<k>/record.json   the result (see RunRecord)
    runs/<base>__<target>/seed<k>/curve.csv     one row per batch of finished episodes
    skills/<skill id>/                          see skills.py

This module is plain data: no SB3 or MuJoCo, so analysis can read records copied from a cluster.
"""

from __future__ import annotations

import io
import logging
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from skill_builder.errors import UserError
from skill_builder.store.files import read_json, write_atomic, write_json
from skill_builder.store.layout import RECORD, has_record, run_dirs

log = logging.getLogger(__name__)

CURVE_COLUMNS = ["env_steps", "episodes", "success_rate", "mean_return", "window_full", "wall_time"]
# "paused": stopped at `pause_at` before the budget, its checkpoint kept; asking for more steps resumes it.
# "outrun": stopped by the race (learn/race.py: another candidate reached the threshold first, or
# it lost a halving rung), its checkpoint kept; a censored measurement the plan reads as a
# failure at its steps, carried on by any later run that asks for its whole budget.
OUTRUN = "outrun"
OUTCOMES = ("success", "rejected", "capped", "budget", "paused", OUTRUN)


@dataclass
class RunRecord:
    """The result of one run: scratch (base = 'scratch') or a transfer base -> target."""

    task: str
    base: str
    seed: int
    outcome: str  # success | rejected | capped | budget | paused | outrun
    cost: int | None  # env steps until the threshold was first reached (warm-up included)
    env_steps: int  # env steps the run used in all (warm-up included)
    threshold: float
    threshold_steps: dict[str, int | None] = field(default_factory=dict)
    final_success_rate: float | None = None
    rejected_at: int | None = None
    rejection: dict[str, Any] | None = None  # the rule's settings and its last check (transfers)
    warmup_steps: int = 0
    warmup: dict[str, Any] | None = None
    jumpstart: dict[str, Any] | None = None  # the clone before any policy update (warm-up episodes)
    inputs: dict[str, Any] | None = None  # how the clone's observation normaliser was set up
    first_window_return: float | None = None  # mean return of the first full success window
    random_return: float | None = None  # a uniformly random policy's mean return on the task
    collapsed: bool | None = None  # first window below the random policy (transfers)
    cap_steps: int | None = None
    stop_cap: int | None = None  # where a transfer past the threshold stopped unless it reached stop_at
    base_seed: int | None = None
    stopped_by: str | None = None  # why the race stopped it (outcome outrun)
    scheduled_by: str | None = None  # why the race measured it past its first seeds (an extra seed)
    snapshots: dict[str, str] = field(default_factory=dict)  # threshold -> skill id when first reached
    wall_time: float = 0.0
    steps_per_second: float = 0.0
    machine: dict[str, Any] | None = None  # the machine type it ran on (store/machine.py): runs replay only there
    skill: str | None = None
    base_skill: str | None = None
    config_hash: str = ""
    config: dict[str, Any] = field(default_factory=dict)
    created: float = field(default_factory=time.time)
    kind: str = "run"

    @property
    def pair(self) -> str:
        return f"{self.base}->{self.task}"

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RunRecord:
        known = {f for f in cls.__dataclass_fields__}
        return cls(**{k: v for k, v in d.items() if k in known})


def write_record(directory: Path, record: RunRecord, curve: pd.DataFrame) -> None:
    """Write curve.csv, then record.json (the record's presence marks a finished run: layout.has_record)."""
    buf = io.StringIO()
    curve.reindex(columns=CURVE_COLUMNS).to_csv(buf, index=False)
    write_atomic(Path(directory) / "curve.csv", buf.getvalue())
    write_json(Path(directory) / RECORD, record.to_dict())


def read_record(directory: Path) -> RunRecord:
    """Read a run's record.json (raises UserError if corrupted, FileNotFoundError if absent)."""
    return RunRecord.from_dict(read_json(Path(directory) / RECORD))


def read_curve(directory: Path) -> pd.DataFrame:
    """Read a run's learning curve."""
    return pd.read_csv(Path(directory) / "curve.csv")


def load_records(store: Path) -> tuple[list[RunRecord], list[tuple[Path, str]]]:
    """Every run record of a store (seed folders only); unreadable ones are returned as problems
    and logged, so a caller can say how many it planned without."""
    records, problems = [], []
    for folder in run_dirs(store):
        try:
            records.append(read_record(folder))
        except (UserError, OSError, TypeError, ValueError) as ex:
            problems.append((folder / RECORD, " ".join(str(ex).split())))
    for path, why in problems:
        log.warning("skipped unreadable record %s: %s", path, why)
    return records, problems


def planning_records(store: Path) -> list[RunRecord]:
    """The store's finished records for planning: a plan never silently drops a measurement, so an
    unreadable record is an error naming it (fix it, or move it aside, and run again); a paused
    run (stopped at `pause_at`, to go on later) is no measurement yet and is left out."""
    records, problems = load_records(store)
    records = [r for r in records if r.outcome != "paused"]
    if problems:
        path, why = problems[0]
        more = f" and {len(problems) - 1} more" if len(problems) > 1 else ""
        raise UserError(f"unreadable run record {path}{more} ({why}); fix or move it aside, then run again")
    return records


FINISHED, PAUSED, MISSING = "finished", "paused", "missing"
STATUSES = (FINISHED, PAUSED, OUTRUN, MISSING)


def status(folder: Path) -> str:
    """Where a run folder stands: `finished` (its record says success, rejected, capped or
    budget), `paused` (stopped at `pause_at`, resumable), `outrun` (stopped by the race,
    resumable) or `missing` (no record yet). An unreadable record is a UserError naming it."""
    if not has_record(folder):
        return MISSING
    outcome = read_record(folder).outcome
    return outcome if outcome in (PAUSED, OUTRUN) else FINISHED


def short_of(folder: Path, pause_at: int | None) -> bool:
    """Whether the run must (still) be trained to reach `pause_at` (None: its whole budget): no
    record yet, or paused or outrun short of it."""
    return not has_record(folder) or goes_on(read_record(folder), pause_at)


def goes_on(record: RunRecord, pause_at: int | None) -> bool:
    """A paused or outrun run that stopped short of what is asked (`pause_at`; None: its whole
    budget): it goes on from its checkpoint instead of being reused."""
    return record.outcome in ("paused", OUTRUN) and (pause_at is None or pause_at > record.env_steps)


def check_settings(directory: Path, record: RunRecord, config_hash: str) -> None:
    """A record made with other settings is an error rather than silently reused."""
    if record.config_hash and record.config_hash != config_hash:
        raise UserError(
            f"{directory} was made with other settings (config hash {record.config_hash}, now "
            f"{config_hash}); use another store= or force=true to rerun it"
        )
