"""Calibrate PPO presets on every task of a task set by successive halving over a budget ladder.

    python tools/calibrate_ppo.py                     # run (or resume) the whole protocol
    python tools/calibrate_ppo.py --table             # only rebuild the table from the records
    python tools/calibrate_ppo.py --commit-files      # the checkpoints a fresh clone needs to resume

The protocol (every number a flag):

1. rung 0: every preset x task x seeds 0-1, from scratch, to 300k env steps;
2. rung 1: the better half of the presets (ranked below), and any preset alone best on some
   task, on to 1M;
3. rung 2: the best preset on to 3M, with a third seed.

A run that reaches the threshold stops there (its cost is known); one that does not is paused at
the rung (`pause_at`: its record says `paused` and its checkpoint stays), and the next rung resumes
it from the checkpoint. Presets are ranked on the records alone: first by runs that reached the
threshold, then by the censored mean of their steps to it (a run that never reached it counts its
steps), so the protocol resumes from any point, on any machine, from the committed store.

Each preset has its own store, `<out>/<preset>/` (runs/, skills/); `<out>/table.md` and
`<out>/table.csv` hold one row per preset and task. Jobs run `--jobs` at a time, one core each.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

PROJECT_ROOT = Path(__file__).resolve().parents[1]
if str(PROJECT_ROOT) not in sys.path:
    sys.path.insert(0, str(PROJECT_ROOT))

from skill_builder.env.tasks import SCRATCH  # noqa: E402
from skill_builder.learn.dispatch import Dispatcher, RunKey, Want  # noqa: E402
from skill_builder.learn.jobs import Settings  # noqa: E402
from skill_builder.store.layout import run_dir, run_dirs, scratch_dirs  # noqa: E402
from skill_builder.store.records import MISSING, PAUSED, RunRecord, read_curve, read_record, short_of, status  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from doc_tables import paste  # noqa: E402

DEFAULT_OUT = PROJECT_ROOT / "results" / "calibration"
DOC = PROJECT_ROOT / "docs" / "calibration.md"  # its table block is rebuilt with the table
PRESETS = ("default", "std_floor", "floors", "rollout10k", "wide_floor")
RUNGS = (300_000, 1_000_000, 3_000_000)


@dataclass(frozen=True)
class Rung:
    """One step of the ladder: how far, which presets, which seeds."""

    steps: int
    presets: tuple[str, ...]
    seeds: tuple[int, ...]


def settings_for(preset: str, task_set: str, out: Path) -> Settings:
    """The job settings of one preset: the composed config with the calibration budget."""
    from skill_builder.config import compose_config
    from skill_builder.validate import validate

    overrides = [f"ppo={preset}", "budget=calibrate", f"task_set={task_set}", f"store={out / preset}"]
    cfg = compose_config([*overrides, "logger=disabled", "mode=train"])
    validate(cfg)
    return replace(Settings.from_cfg(cfg), diagnostics=True)


def records(settings: Settings, seeds: tuple[int, ...] | None = None) -> list[RunRecord]:
    """The scratch records of a preset's store (optionally only `seeds`)."""
    out = []
    for task in settings.tasks:
        for folder in scratch_dirs(settings.store, task):
            record = read_record(folder)
            if seeds is None or record.seed in seeds:
                out.append(record)
    return out


def score(settings: Settings, seeds: tuple[int, ...], steps: int, task: str | None = None) -> tuple[int, float]:
    """(runs that reached the threshold within `steps`, censored mean steps to it): the ranking key,
    over every task or over one."""
    reached, spent = 0, []
    for r in records(settings, seeds):
        if task is not None and r.task != task:
            continue
        hit = r.cost is not None and r.cost <= steps
        reached += int(hit)
        spent.append(r.cost if hit else min(r.env_steps, steps))
    return reached, float(np.mean(spent)) if spent else math.inf


def success_at(settings: Settings, task: str, seeds: tuple[int, ...], steps: int) -> float:
    """The mean over `seeds` of a task's last recorded success rate within `steps` env steps."""
    last = []
    for seed in seeds:
        curve = read_curve(run_dir(settings.store, SCRATCH, task, seed))
        within = curve[curve["env_steps"] <= steps]
        last.append(float(within["success_rate"].iloc[-1]) if len(within) else 0.0)
    return float(np.mean(last))


def task_winners(all_settings: dict[str, Settings], rung: Rung) -> set[str]:
    """The presets that are alone best on some task at `rung`: most runs at the threshold, then the
    fewest censored steps, then the highest success at the rung's budget. A preset that learns a
    hard task slowly is kept for it even if it is slower on the easy ones."""
    winners = set()
    for task in next(iter(all_settings.values())).tasks:
        keys = {}
        for p in rung.presets:
            reached, spent = score(all_settings[p], rung.seeds, rung.steps, task)
            keys[p] = (reached, -spent, round(success_at(all_settings[p], task, rung.seeds, rung.steps), 6))
        best = max(keys.values())
        leaders = [p for p, k in keys.items() if k == best]
        if len(leaders) == 1:
            winners.add(leaders[0])
    return winners


def ladder(all_settings: dict[str, Settings], rungs: tuple[int, ...], seeds: int) -> list[Rung]:
    """The rungs as far as the records decide them: each rung's presets are the better half of
    the previous rung's and every preset alone best on some task (`task_winners`); the last rung
    takes the best one. A rung is ranked once every run of it is done (else the ladder stops)."""
    presets = tuple(all_settings)
    out = [Rung(rungs[0], presets, tuple(range(seeds)))]
    for i, steps in enumerate(rungs[1:], start=1):
        prev = out[-1]
        if not all(_done(all_settings[p], prev) for p in prev.presets):
            break
        keys = {p: score(all_settings[p], prev.seeds, prev.steps) for p in prev.presets}
        ranked = sorted(prev.presets, key=lambda p: (-keys[p][0], keys[p][1]))
        if i < len(rungs) - 1:
            kept = set(ranked[: max(1, math.ceil(len(ranked) / 2))]) | task_winners(all_settings, prev)
            keep = [p for p in ranked if p in kept]
        else:
            keep = ranked[:1]
        extra = (seeds,) if i == len(rungs) - 1 else ()
        out.append(Rung(steps, tuple(keep), prev.seeds + extra))
    return out


def _done(settings: Settings, rung: Rung) -> bool:
    """Every run of the rung reached the threshold, or ran to the rung's steps or its budget."""
    return not any(
        short_of(run_dir(settings.store, SCRATCH, t, s), rung.steps) for t in settings.tasks for s in rung.seeds
    )


def run_rung(all_settings: dict[str, Settings], rung: Rung, jobs: int) -> None:
    """Every missing or paused run of the rung, `jobs` at a time (seed-major, presets interleaved)."""
    tasks = next(iter(all_settings.values())).tasks
    wants = [
        Want(RunKey(SCRATCH, task, seed), rung.steps, all_settings[preset])
        for seed in rung.seeds
        for task in tasks
        for preset in rung.presets
    ]
    dispatcher = Dispatcher(all_settings[rung.presets[0]], jobs=jobs)
    todo = len(dispatcher.todo(wants))
    print(f"rung {rung.steps:,} steps: {todo} runs to go ({', '.join(rung.presets)}; seeds {rung.seeds})")
    dispatcher.run(wants, stage=f"rung {rung.steps:,}", max_steps=rung.steps)


def _row(preset: str, settings: Settings, task: str, rs: list[RunRecord]) -> dict[str, Any]:
    costs = sorted(r.cost for r in rs if r.cost is not None)
    last = [read_curve(run_dir(settings.store, SCRATCH, task, r.seed)).iloc[-1] for r in rs]
    return {
        "preset": preset,
        "task": task,
        "seeds": len(rs),
        "reached": len(costs),
        "median_steps": float(np.median(costs)) if costs else None,
        "min_steps": costs[0] if costs else None,
        "max_steps": costs[-1] if costs else None,
        "steps_run": int(max(r.env_steps for r in rs)),
        "final_success": float(np.mean([c["success_rate"] for c in last])),
        "final_return": float(np.mean([c["mean_return"] for c in last])),
        "steps_per_s": float(np.mean([r.steps_per_second for r in rs])),
    }


def table(all_settings: dict[str, Settings], out: Path) -> pd.DataFrame:
    """One row per preset and task over every recorded seed; written as table.csv and table.md."""
    rows = []
    for preset, settings in all_settings.items():
        by_task: dict[str, list[RunRecord]] = {}
        for r in records(settings):
            by_task.setdefault(r.task, []).append(r)
        rows += [_row(preset, settings, t, by_task[t]) for t in settings.tasks if t in by_task]
    frame = pd.DataFrame(rows)
    out.mkdir(parents=True, exist_ok=True)
    frame.to_csv(out / "table.csv", index=False)
    (out / "table.md").write_text(markdown(frame))
    if out == DEFAULT_OUT and DOC.exists():
        paste(DOC, "calibration-table", markdown(frame))
    return frame


def _k(v: Any) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v / 1000:,.0f}k"


def _range(lo: Any, hi: Any) -> str:
    return "-" if _k(lo) == "-" else f"{_k(lo)}-{_k(hi)}"


def markdown(frame: pd.DataFrame) -> str:
    """The table as docs/calibration.md shows it."""
    lines = [
        "| preset | task | reached 0.9 | median steps | range | run to | final success | final return | steps/s |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in frame.itertuples():
        lines.append(
            f"| {r.preset} | {r.task} | {r.reached}/{r.seeds} | {_k(r.median_steps)} | "
            f"{_range(r.min_steps, r.max_steps)} | {_k(r.steps_run)} | {r.final_success:.2f} | "
            f"{r.final_return:,.0f} | {r.steps_per_s:,.0f} |"
        )
    return "\n".join(lines) + "\n"


def commit_files(all_settings: dict[str, Settings]) -> list[Path]:
    """The checkpoints of paused and of unfinished runs (gitignored): what a fresh clone needs to
    go on from them rather than from step 0."""
    out = []
    for settings in all_settings.values():
        for folder in run_dirs(settings.store, SCRATCH, "*", "checkpoint/state.json"):
            if status(folder) in (PAUSED, MISSING):
                out += sorted(p for p in (folder / "checkpoint").glob("*") if p.is_file())
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--presets", nargs="+", default=list(PRESETS), help="conf/ppo presets to compare")
    parser.add_argument("--task-set", default="mt10", help="conf/task_set to calibrate on")
    parser.add_argument("--rungs", type=int, nargs="+", default=list(RUNGS), help="the budget ladder, env steps")
    parser.add_argument("--seeds", type=int, default=2, help="seeds per run at the first rungs (one more at the last)")
    parser.add_argument("--jobs", type=int, default=2, help="runs at a time (one core each)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="one store per preset under here")
    parser.add_argument("--table", action="store_true", help="only rebuild the table from the records")
    parser.add_argument("--commit-files", action="store_true", help="list the paused runs' checkpoint files")
    args = parser.parse_args(argv)
    out = args.out.resolve()
    all_settings = {p: settings_for(p, args.task_set, out) for p in args.presets}
    if args.commit_files:
        for path in commit_files(all_settings):
            print(path.relative_to(Path.cwd()) if path.is_relative_to(Path.cwd()) else path)
        return
    while not args.table:
        rungs = ladder(all_settings, tuple(args.rungs), args.seeds)
        todo = [r for r in rungs if not all(_done(all_settings[p], r) for p in r.presets)]
        print("ladder so far:", "; ".join(f"{r.steps:,}: {', '.join(r.presets)}" for r in rungs), flush=True)
        if not todo:
            break
        run_rung(all_settings, todo[0], args.jobs)
    frame = table(all_settings, out)
    print(markdown(frame))


if __name__ == "__main__":
    main()
