"""Transfer fidelity: how the observation normaliser at the clone decides where a transfer starts.

From one store holding scratch skills of the tasks (seeds `--base-seeds`), run every
off-diagonal transfer under each combination of `transfer.obs_norm` (copy, preserve,
retarget) and `transfer.obs_norm_update` (continue, freeze, restart), with the same seeds,
and measure the clone's jumpstart on every pair (diagonal included). The transfers run
without rejection and are capped at the target's scratch cost (`transfer.cap=scratch`), so
their whole curves are recorded and any rejection setting can be replayed on them later
(`--replay`). Each variant gets its own store under `--out`, sharing the scratch runs and
skills of `--store` through symlinks.

    python experiments/transfer_fidelity.py --store outputs/fidelity/store --jobs 2
    python experiments/transfer_fidelity.py --store outputs/fidelity/store --report-only
    python experiments/transfer_fidelity.py --store results/transfer_fidelity/store \
        --out results/transfer_fidelity/variants --report-only     # the committed records
"""

from __future__ import annotations

import argparse
import itertools
import json
import logging
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
CLONES = ("copy", "preserve", "retarget")
UPDATES = ("continue", "freeze", "restart")


def settings_for(store: Path, tasks: list[str], budget: str, overrides: list[str]) -> Any:
    """The Settings of a composed config (as the CLI would build it)."""
    from skill_builder.config import compose_config
    from skill_builder.learn.jobs import Settings

    tasks_override = f"task_set.tasks=[{','.join(tasks)}]"
    cfg = compose_config([f"store={store}", f"budget={budget}", tasks_override, "logger=disabled", *overrides])
    return Settings.from_cfg(cfg)


def variant_store(out: Path, source: Path, clone: str, update: str, tasks: list[str]) -> Path:
    """A store for one variant that sees the source store's scratch runs and skills."""
    store = out / f"{clone}-{update}"
    (store / "runs").mkdir(parents=True, exist_ok=True)
    if not (store / "skills").exists() and (source / "skills").exists():
        (store / "skills").symlink_to((source / "skills").resolve())
    for task in tasks:
        link = store / "runs" / f"scratch__{task}"
        if not link.exists():
            link.symlink_to((source / "runs" / f"scratch__{task}").resolve())
    return store


def _job(store: str, tasks: list[str], budget: str, overrides: list[str], base: str, target: str, seed: int) -> None:
    logging.basicConfig(level=logging.INFO, format="[%(asctime)s][%(name)s] %(message)s", stream=sys.stdout)
    from skill_builder.errors import UserError
    from skill_builder.learn.jobs import run_transfer

    try:
        run_transfer(settings_for(Path(store), tasks, budget, overrides), base, target, seed)
    except UserError as ex:
        logging.getLogger("fidelity").warning("skipped %s -> %s seed %d: %s", base, target, seed, ex)


def jumpstart(settings: Any, base: str, target: str, seed: int) -> dict[str, Any]:
    """The clone's jumpstart on `target` (warm-up episodes), without training."""
    from skill_builder.learn.jobs import base_skill_for
    from skill_builder.rl.training import clone_for_transfer

    spec = settings.spec(target, seed, Path("/nonexistent"), base=base)
    spec.base_skill, spec.base_library = base_skill_for(settings, base, seed), settings.library
    _, venv, info, _ = clone_for_transfer(spec)
    venv.close()
    return {**info["jumpstart"], **info["inputs"]}


def variant_overrides(clone: str, update: str) -> list[str]:
    return [
        f"transfer.obs_norm={clone}",
        f"transfer.obs_norm_update={update}",
        "transfer.rejection=false",
        "transfer.cap=scratch",
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--store", type=Path, required=True, help="store with the scratch runs and skills")
    parser.add_argument("--out", type=Path, help="where the variant stores go (default: <store>/../fidelity)")
    parser.add_argument("--tasks", nargs="+", default=["reach-v3", "drawer-close-v3", "window-open-v3"])
    parser.add_argument("--base-seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--budget", default="demo")
    parser.add_argument("--clones", nargs="+", default=list(CLONES))
    parser.add_argument("--updates", nargs="+", default=list(UPDATES))
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--report-only", action="store_true")
    args = parser.parse_args()
    source = args.store.resolve()
    out = (args.out or source.parent / "variants").resolve()
    variants = list(itertools.product(args.clones, args.updates))
    pairs = [(b, t) for b in args.tasks for t in args.tasks if b != t]
    if not args.report_only:
        from joblib import Parallel, delayed

        jobs = []
        for clone, update in variants:
            store = variant_store(out, source, clone, update, args.tasks)
            for seed, (base, target) in itertools.product(args.base_seeds, pairs):
                jobs.append((str(store), args.tasks, args.budget, variant_overrides(clone, update), base, target, seed))
        t0 = time.time()
        Parallel(n_jobs=args.jobs, backend="loky")(delayed(_job)(*j) for j in jobs)
        print(f"{len(jobs)} transfers in {time.time() - t0:.0f} s")
    jump_path = out / "jumpstart.csv"
    if not jump_path.exists() and not (source / "skills").exists():
        print(f"no {jump_path} and no skills in {source}: the jumpstart tables are left out")
        pd.DataFrame(columns=["obs_norm", "base", "target", "seed", "success_rate"]).to_csv(jump_path, index=False)
    if not jump_path.exists():
        rows = []
        for clone, update in variants:
            if update != args.updates[0]:
                continue  # the jumpstart does not depend on the update rule
            settings = settings_for(
                variant_store(out, source, clone, update, args.tasks),
                args.tasks,
                args.budget,
                variant_overrides(clone, update),
            )
            for seed, base, target in itertools.product(args.base_seeds, args.tasks, args.tasks):
                rows.append(
                    {
                        "obs_norm": clone,
                        "base": base,
                        "target": target,
                        "seed": seed,
                        **jumpstart(settings, base, target, seed),
                    }
                )
        pd.DataFrame(rows).to_csv(jump_path, index=False)
    done = [v for v in variants if (out / f"{v[0]}-{v[1]}").exists()]
    report(out, done, args.tasks, pd.read_csv(jump_path))


def load_runs(out: Path, variants: list[tuple[str, str]], tasks: list[str]) -> pd.DataFrame:
    """One row per transfer record of every variant store."""
    from skill_builder.plan.costs import scratch_costs
    from skill_builder.store.records import load_records

    rows = []
    for clone, update in variants:
        records, _ = load_records(out / f"{clone}-{update}")
        scratch = scratch_costs(records, tasks)
        for r in records:
            if r.base == "scratch":
                continue
            rows.append(
                {
                    "obs_norm": clone,
                    "update": update,
                    "pair": f"{r.base}->{r.task}",
                    "seed": r.seed,
                    "outcome": r.outcome,
                    "cost": r.cost,
                    "env_steps": r.env_steps,
                    "scratch": scratch[r.task],
                    "A": r.cost / scratch[r.task] if r.cost is not None else np.nan,
                    # expected-cost view of one sample: a failure pays its steps, then scratch
                    "A_expected": (r.cost if r.cost is not None else r.env_steps + scratch[r.task]) / scratch[r.task],
                    "jump_success": (r.jumpstart or {}).get("success_rate"),
                    "jump_return": (r.jumpstart or {}).get("mean_return"),
                    "clip_fraction": (r.inputs or {}).get("clip_fraction"),
                    "collapsed": r.collapsed,
                }
            )
    return pd.DataFrame(rows)


def report(out: Path, variants: list[tuple[str, str]], tasks: list[str], jump: pd.DataFrame) -> None:
    runs = load_runs(out, variants, tasks)
    runs.to_csv(out / "runs.csv", index=False)
    pd.set_option("display.width", 220)
    if jump.empty:
        jump = pd.DataFrame(
            columns=[
                "obs_norm",
                "base",
                "target",
                "seed",
                "success_rate",
                "mean_return",
                "clip_fraction_copied",
                "clip_fraction",
            ]
        )
    diag = jump[jump["base"] == jump["target"]]
    print("diagonal jumpstart (a skill into its own task), success rate per variant and seed:")
    print(diag.pivot_table(index=["target", "seed"], columns="obs_norm", values="success_rate").to_string())
    off = jump[jump["base"] != jump["target"]]
    print("\noff-diagonal jumpstart: success / return / inputs at the clip (base statistics -> variant):")
    print(
        off.groupby("obs_norm")[["success_rate", "mean_return", "clip_fraction_copied", "clip_fraction"]]
        .median()
        .to_string(float_format=lambda v: f"{v:.3f}")
    )
    if runs.empty:
        return
    summary = (
        runs.groupby(["obs_norm", "update"])
        .agg(
            runs=("outcome", "size"),
            reached=("outcome", lambda s: int((s == "success").sum())),
            median_A=("A", "median"),
            mean_A_expected=("A_expected", "mean"),
            median_jump_success=("jump_success", "median"),
            median_jump_return=("jump_return", "median"),
            collapses=("collapsed", lambda s: int(s.fillna(False).astype(bool).sum())),
            env_steps=("env_steps", "sum"),
        )
        .reset_index()
    )
    print("\nper variant (no rejection, capped at the target's scratch cost):")
    print(summary.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    print("\nper pair: A (success) or outcome, by variant and seed:")
    runs["cell"] = [f"{a:.2f}" if a == a else o for a, o in zip(runs["A"], runs["outcome"], strict=True)]
    print(
        runs.pivot_table(
            index=["pair", "seed"], columns=["obs_norm", "update"], values="cell", aggfunc="first"
        ).to_string()
    )
    grid = replay_grid(out, variants, tasks)
    grid.to_csv(out / "rejection_grid.csv", index=False)
    print(
        "\nrejection settings replayed on the recorded curves (mean over variants; per variant in rejection_grid.csv):"
    )
    print(
        grid.groupby(["margin", "patience"])[["accepted", "lost_successes", "collapses_rejected", "mean_A_expected"]]
        .mean()
        .reset_index()
        .to_string(index=False, float_format=lambda v: f"{v:.3f}")
    )
    (out / "summary.json").write_text(json.dumps(summary.to_dict(orient="records"), indent=1, default=float))


def replay_grid(out: Path, variants: list[tuple[str, str]], tasks: list[str]) -> pd.DataFrame:
    """Every (margin, patience) replayed on every recorded transfer curve: a run the rule rejects
    before its success step becomes a failure at the rejection step."""
    from skill_builder.plan.costs import scratch_costs
    from skill_builder.rl.rejection import Reference, RejectionRule, replay
    from skill_builder.store.layout import run_dir, scratch_dirs
    from skill_builder.store.records import load_records, read_curve

    rows = []
    for clone, update in variants:
        store = out / f"{clone}-{update}"
        refs = {t: Reference.from_curves([read_curve(d) for d in scratch_dirs(store, t)]) for t in tasks}
        records, _ = load_records(store)
        scratch = scratch_costs(records, tasks)
        runs = [(r, read_curve(run_dir(store, r.base, r.task, r.seed))) for r in records if r.base != "scratch"]
        for margin, patience in itertools.product([0.0, 0.05, 0.1, 0.2, 0.3], [1, 2, 3, 5]):
            a_exp, accepted, lost, coll, coll_rej = [], 0, 0, 0, 0
            for r, curve in runs:
                budget = r.config["budget"]
                rule = RejectionRule(
                    refs[r.task], budget["rejection_offset"], budget["success_window"], margin, patience
                )
                at = replay(rule, curve[curve["env_steps"] <= (r.cost or r.env_steps)]).rejected_at
                rejected = at is not None
                success = r.cost is not None and not rejected
                accepted += success
                lost += r.cost is not None and rejected
                coll += bool(r.collapsed)
                coll_rej += bool(r.collapsed) and rejected
                spent = r.cost if success else (at if rejected else r.env_steps) + scratch[r.task]
                a_exp.append(spent / scratch[r.task])
            rows.append(
                {
                    "obs_norm": clone,
                    "update": update,
                    "margin": margin,
                    "patience": patience,
                    "runs": len(runs),
                    "accepted": accepted,
                    "lost_successes": lost,
                    "collapses": coll,
                    "collapses_rejected": coll_rej,
                    "mean_A_expected": float(np.mean(a_exp)) if a_exp else np.nan,
                }
            )
    return pd.DataFrame(rows)


if __name__ == "__main__":
    os.environ.setdefault("PYTHONWARNINGS", "ignore")
    main()
