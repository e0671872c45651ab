"""Does this tree learn what another commit learns? The same training runs in both, compared bit for bit.

    python tools/same_learning.py REF [--tasks pick-place-v3 door-open-v3] [--steps 30000] [OVERRIDE ...]

Checks out REF into a temporary git worktree, runs `python -m skill_builder mode=train task=T`
(with `ppo=mt10`, `budget=tiny` with `budget.max_steps=--steps`, seed 0 and the given overrides)
for every task in both trees, each in a store of its own, and compares: every record and curve
(`tools/compare_stores.py`), each curve.csv row for row on every column but the wall time, and each
saved skill's weights (every tensor in model.zip's policy) and observation statistics
(obs_rms.npz) for equality. Exit 1 on any difference.
"""

from __future__ import annotations

import argparse
import io
import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path
from typing import Any

PROJECT_ROOT = Path(__file__).resolve().parents[1]
if str(PROJECT_ROOT) not in sys.path:
    sys.path.insert(0, str(PROJECT_ROOT))

from compare_stores import differences  # noqa: E402

DEFAULT_TASKS = ("pick-place-v3", "door-open-v3")
TIMING_COLUMNS = ("wall_time",)


def worktree(ref: str, parent: Path) -> Path:
    """A detached worktree of `ref` under `parent`."""
    path = parent / f"tree-{ref}"
    subprocess.run(["git", "worktree", "add", "--detach", str(path), ref], cwd=PROJECT_ROOT, check=True)
    return path


def train(root: Path, store: Path, task: str, overrides: list[str]) -> None:
    """One training run of `task` by the code in `root`, into `store`."""
    cmd = [sys.executable, "-m", "skill_builder", "mode=train", f"task={task}", f"store={store}", *overrides]
    env = {**os.environ, "PYTHONPATH": str(root)}
    subprocess.run(cmd, cwd=root, env=env, check=True, capture_output=True)


def skill_arrays(store: Path) -> dict[str, dict[str, Any]]:
    """Skill (task/seed/outcome) -> its policy tensors and observation statistics."""
    import numpy as np
    import torch as th

    out = {}
    for meta_path in sorted(store.glob("skills/*/meta.json")):
        folder = meta_path.parent
        with zipfile.ZipFile(folder / "model.zip") as archive:
            policy = th.load(io.BytesIO(archive.read("policy.pth")), map_location="cpu", weights_only=True)
        stats = dict(np.load(folder / "obs_rms.npz"))
        key = folder.name.split("__")[0] + "/" + folder.name.split("__")[2]
        out.setdefault(key, []).append({**{f"policy.{k}": v.numpy() for k, v in policy.items()}, **stats})
    return out


def curve_differences(a: Path, b: Path) -> list[str]:
    """Run folders whose curve.csv differ in any column but the wall time."""
    import pandas as pd

    found = []
    for curve_a in sorted(a.glob("runs/**/curve.csv")):
        curve_b = b / curve_a.relative_to(a)
        frames = [pd.read_csv(path).drop(columns=list(TIMING_COLUMNS), errors="ignore") for path in (curve_a, curve_b)]
        if not frames[0].equals(frames[1]):
            found.append(f"{curve_a.relative_to(a)}: the curves differ")
    return found


def weight_differences(a: Path, b: Path) -> list[str]:
    import numpy as np

    skills_a, skills_b = skill_arrays(a), skill_arrays(b)
    if skills_a.keys() != skills_b.keys():
        return [f"skills differ: {sorted(skills_a)} against {sorted(skills_b)}"]
    found = []
    for key in skills_a:
        for one, other in zip(skills_a[key], skills_b[key], strict=True):
            found += [f"{key}: {name}" for name in one if not np.array_equal(one[name], other[name])]
    return found


def _summary(store: Path) -> list[str]:
    """One line per run compared: its env steps, curve rows and outcome."""
    import pandas as pd

    from skill_builder.store.records import read_record

    lines = []
    for record_path in sorted(store.glob("runs/**/record.json")):
        record, rows = read_record(record_path.parent), len(pd.read_csv(record_path.parent / "curve.csv"))
        lines.append(f"  {record.task}: {record.env_steps:,} env steps, {rows} curve rows, {record.outcome}")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("ref", help="the commit to compare with (e.g. 2dc4f31)")
    parser.add_argument("--tasks", nargs="+", default=list(DEFAULT_TASKS))
    parser.add_argument("--steps", type=int, default=30_000, help="budget.max_steps of each run")
    parser.add_argument("overrides", nargs="*", help="more Hydra overrides for both trees")
    args = parser.parse_args(argv)
    overrides = ["ppo=mt10", "budget=tiny", f"budget.max_steps={args.steps}", "seed=0", "logger=disabled"]
    overrides += args.overrides
    with tempfile.TemporaryDirectory(prefix="sb-same-") as tmp:
        other = worktree(args.ref, Path(tmp))
        try:
            stores = {"this tree": Path(tmp, "store-this"), args.ref: Path(tmp, "store-ref")}
            for task in args.tasks:
                for (name, store), root in zip(stores.items(), (PROJECT_ROOT, other), strict=True):
                    print(f"training {task} with {name} ...", flush=True)
                    train(root, store, task, overrides)
            a, b = stores.values()
            found = differences(a, b) + curve_differences(a, b) + weight_differences(a, b)
            runs, skills = len(list(a.glob("runs/**/record.json"))), sum(map(len, skill_arrays(a).values()))
            for line in _summary(a):
                print(line)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(other)], cwd=PROJECT_ROOT, check=False)
    if found or not runs:
        print("\n".join(["DIFFERENT:", *found] if found else ["nothing was compared"]))
        return 1
    what = f"{runs} run(s) and {skills} skill(s)"
    print(f"the same: {what}, records, curves and weights identical ({' '.join(overrides)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
