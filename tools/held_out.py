"""The held-out check of a store's learned skills: every skill of every continual run, on one
fresh episode per goal variation of its task (50), with the stochastic and the deterministic
policy, after the runs end.

    python tools/held_out.py STORE [--rules optimal,scratch,online] [--goals 50]

The training window that decides "learned" (40 episodes at 0.9) is optimistic: a policy at a
true 0.8 crosses 0.9 within 100k env steps about 60% of the time. This check asks each stored
skill again, on episodes no run trained on (seed 20,000 + the run's seed), one per goal
variation. A skill shared by several runs (a scratch run's skill reused by every rule of its
seed) is evaluated once: results are kept per skill (by its files' key) in
`STORE/held_out/<key>.json`, so a rerun evaluates only new skills, and the skills themselves
(not committed) are needed only once. Writes `STORE/held_out.csv` (one row per run and task)
and prints, per rule, how many skills that reached the threshold in training hold 0.9 here, and
the env steps the check cost.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

PROJECT_ROOT = Path(__file__).resolve().parents[1]
if str(PROJECT_ROOT) not in sys.path:
    sys.path.insert(0, str(PROJECT_ROOT))

from skill_builder.env.meta_world import EPISODE_LENGTH  # noqa: E402
from skill_builder.learn.library import skill_key  # noqa: E402
from skill_builder.store.files import read_json, write_json  # noqa: E402
from skill_builder.store.layout import load_summaries  # noqa: E402
from skill_builder.store.skills import SkillLibrary  # noqa: E402

HELD_OUT_OFFSET = 20_000  # the check's seed: seed + this, apart from training and re-evaluation (+10,000)


def goal_sweep(library: SkillLibrary, skill_id: str, seed: int, goals: int, ppo: object) -> dict[str, float]:
    """One episode per goal variation 0..goals-1, stochastic and deterministic: their success rates."""
    from skill_builder.rl.evaluation import success_rate

    skill = library.get(skill_id)
    out = {}
    for mode, deterministic in (("stochastic", False), ("deterministic", True)):
        wins = [success_rate(library, skill, 1, seed + g, deterministic, ppo, goal_index=g) for g in range(goals)]
        out[mode] = sum(wins) / len(wins)
    return out


def check(store: Path, rules: list[str], goals: int) -> pd.DataFrame:
    """Every skill of the store's continual runs of `rules`, checked (cached per skill key)."""
    from omegaconf import OmegaConf

    from skill_builder.config import PPOConfig

    rows = []
    for summary in load_summaries(store):
        if summary.rule not in rules:
            continue
        library = SkillLibrary(Path(summary.folder) / "skills")
        ppo = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(PPOConfig), summary.config.get("ppo", {})))
        for task, result in summary.per_task.items():
            if not result.skill:
                continue
            meta_path = library.root / result.skill / "meta.json"
            cached = None
            if meta_path.exists():
                key = skill_key(read_json(meta_path), result.skill)
                path = store / "held_out" / f"{key}.json"
                if path.exists():
                    cached = read_json(path)
                else:
                    seed = summary.seed + HELD_OUT_OFFSET
                    cached = {
                        "skill": result.skill,
                        "task": task,
                        "goals": goals,
                        "seed": seed,
                        **goal_sweep(library, result.skill, seed, goals, ppo),
                        "env_steps": 2 * goals * EPISODE_LENGTH,
                    }
                    write_json(path, cached)
            rows.append(
                {
                    "rule": summary.rule,
                    "seed": summary.seed,
                    "task": task,
                    "skill": result.skill,
                    "reached_threshold": result.reached_threshold,
                    "stochastic": cached["stochastic"] if cached else None,
                    "deterministic": cached["deterministic"] if cached else None,
                    "env_steps": cached["env_steps"] if cached else 0,
                }
            )
    return pd.DataFrame(rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("store", type=Path)
    parser.add_argument("--rules", default="optimal,scratch,online")
    parser.add_argument("--goals", type=int, default=50)
    args = parser.parse_args(argv)
    frame = check(args.store, args.rules.split(","), args.goals)
    if frame.empty:
        print(f"no skill of {args.rules} in {args.store}'s continual runs")
        return 1
    frame.to_csv(args.store / "held_out.csv", index=False)
    learned = frame[frame.reached_threshold & frame.stochastic.notna()]
    for rule, g in learned.groupby("rule"):
        hold = int((g.stochastic >= 0.9).sum())
        print(
            f"{rule}: {hold} of {len(g)} learned skills hold 0.9 (stochastic; deterministic "
            f"{int((g.deterministic >= 0.9).sum())}); mean {g.stochastic.mean():.2f} / {g.deterministic.mean():.2f}"
        )
    spent = sum(read_json(p)["env_steps"] for p in (args.store / "held_out").glob("*.json"))
    print(f"the check cost {spent:,} env steps ({len(list((args.store / 'held_out').glob('*.json')))} skills)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
