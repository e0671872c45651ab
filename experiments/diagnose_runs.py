"""What a failing run does: the PPO calibration's runs of the hard tasks, read from their records.

    python experiments/diagnose_runs.py [--tasks push-v3 ...] [--presets default rollout10k] [--at 100000 ...]

For each task and preset, every seed's learning curve and per-update PPO diagnostics (ppo.csv,
written by every calibration run) at a few env steps: the success rate and mean return over the
success window, the policy's mean log-std, the critic's explained variance and value loss, the
share of normalised inputs at VecNormalize's clip, and the approximate KL and clip fraction of
the last update before that step. Prints one markdown table and writes it to `--out`
(default results/calibration/diagnosis.md).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

PROJECT_ROOT = Path(__file__).resolve().parents[1]
if str(PROJECT_ROOT) not in sys.path:
    sys.path.insert(0, str(PROJECT_ROOT))

from skill_builder.store.layout import scratch_dirs, seed_of  # noqa: E402
from skill_builder.store.records import read_curve  # noqa: E402

CALIBRATION = PROJECT_ROOT / "results" / "calibration"
HARD = ["push-v3", "pick-place-v3", "peg-insert-side-v3", "drawer-open-v3"]
COLUMNS = ["log_std_mean", "explained_variance", "value_loss", "obs_clip_share", "approx_kl", "clip_fraction"]


def at_step(frame: pd.DataFrame, steps: int) -> pd.Series | None:
    """The last row of `frame` at or before `steps` env steps (None when the run had not got there)."""
    if frame.empty or frame["env_steps"].iloc[-1] < steps:
        return None
    return frame[frame["env_steps"] <= steps].iloc[-1]


def rows(preset: str, task: str, steps: list[int]) -> list[dict[str, object]]:
    """One row per seed and step of `preset` on `task`."""
    out = []
    for folder in scratch_dirs(CALIBRATION / preset, task):
        curve = read_curve(folder)
        ppo = pd.read_csv(folder / "ppo.csv") if (folder / "ppo.csv").exists() else pd.DataFrame()
        for k in steps:
            point = at_step(curve, k)
            if point is None:
                continue
            update = at_step(ppo, k) if not ppo.empty else None
            row = {"preset": preset, "task": task, "seed": seed_of(folder), "env steps": k}
            row |= {"success": point["success_rate"], "return": point["mean_return"]}
            row |= {c: (update[c] if update is not None else float("nan")) for c in COLUMNS}
            out.append(row)
    return out


def markdown(frame: pd.DataFrame) -> str:
    """The table as markdown, numbers rounded for reading."""
    head = "| " + " | ".join(frame.columns) + " |"
    lines = [head, "|" + "---|" * len(frame.columns)]
    for r in frame.itertuples(index=False):
        cells = []
        for v in r:
            if isinstance(v, float):
                cells.append(f"{v:,.0f}" if abs(v) >= 100 else f"{v:.3g}")
            elif isinstance(v, int) and v >= 1000:
                cells.append(f"{v // 1000}k")
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--tasks", nargs="+", default=HARD)
    parser.add_argument("--presets", nargs="+", default=["default", "rollout10k"])
    parser.add_argument("--at", type=int, nargs="+", default=[100_000, 300_000, 1_000_000])
    parser.add_argument("--out", type=Path, default=CALIBRATION / "diagnosis.md")
    args = parser.parse_args()
    frame = pd.DataFrame([r for t in args.tasks for p in args.presets for r in rows(p, t, args.at)])
    text = markdown(frame)
    print(text)
    args.out.write_text(f"`python experiments/diagnose_runs.py` on the committed calibration records\n\n{text}\n")


if __name__ == "__main__":
    main()
