"""The study recipes run their stages through experiments/stages.sh with the commands their
committed records were made with (a rerun reuses every record): checked on a dry run."""

from __future__ import annotations

import os
import subprocess
import sys

from .conftest import ROOT

LOCAL = "hydra/launcher=local hydra.launcher.n_jobs=2"


def _commands(script: str, *stages: str) -> list[str]:
    """The `python -m skill_builder` arguments `script` runs, printed by DRY_RUN=1 (a clean
    environment: none of the recipes' variables set)."""
    env = {k: v for k, v in os.environ.items() if k in ("PATH", "HOME", "LANG", "TMPDIR")}
    done = subprocess.run(
        ["bash", str(ROOT / "experiments" / script), *stages],
        env={**env, "PY": sys.executable, "DRY_RUN": "1"},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    return [line.split(" -m skill_builder ", 1)[1] for line in done.stdout.splitlines() if " -m skill_builder " in line]


def test_study_small_runs_one_base_seed_per_edge_and_plans_on_the_paper_costs() -> None:
    store = ROOT / "results" / "study_small"
    assert _commands("study_small.sh") == [
        f"-m experiment=study_small sweep=scratch seed=0,1,2 budget.stop_at=0.95 {LOCAL}",
        f"-m experiment=study_small sweep=pairs seed=0 budget.stop_at=0.95 {LOCAL}",
        "experiment=study_small mode=matrix",
        "-m experiment=study_small mode=continual curriculum=optimal,pessimal,random,scratch seed=0,1,2 "
        f"curriculum.cost_model=paper matrix={store}/matrix/costs.csv {LOCAL}",
        "experiment=study_small mode=report",
    ]


def test_study_v2_side_stores_and_an_unknown_stage() -> None:
    store, seeds = ROOT / "results" / "study_v2", "0,1,2,3,4,5,6,7,8,9"
    new = ",".join(str(s) for s in range(100, 110))
    assert _commands("study_v2.sh", "matrix", "ablations", "out_of_sample") == [
        f"-m experiment=study_v2 sweep=pairs seed=0,1,2 budget.stop_at=0.95 {LOCAL}",
        "experiment=study_v2 mode=matrix",
        f"-m experiment=study_v2 sweep=pairs seed=0 store={store}/ablations/warmup-false transfer.warmup=false {LOCAL}",
        f"-m experiment=study_v2 sweep=pairs seed=0 store={store}/ablations/value_init-base transfer.value_init=base "
        f"{LOCAL}",
        "-m experiment=study_v2 sweep=pairs seed=0 store="
        f"{store}/ablations/obs_norm-copy-obs_norm_update-continue transfer.obs_norm=copy "
        f"transfer.obs_norm_update=continue {LOCAL}",
        f"-m experiment=study_v2 mode=continual curriculum=optimal seed={seeds} jobs=1 "
        f"store={store}/ablations/rejection-false transfer.rejection=false matrix={store}/matrix/expected.csv {LOCAL}",
        f"-m experiment=study_v2 mode=continual curriculum=optimal seed={new} jobs=1 store={store}/out_of_sample "
        f"matrix={store}/matrix/expected.csv hydra/launcher=local hydra.launcher.n_jobs=1",
    ]
    done = subprocess.run(["bash", str(ROOT / "experiments" / "stages.sh"), "scratch", "bogus"], capture_output=True)
    assert done.returncode == 2 and b"unknown stage 'bogus'" in done.stderr  # before any stage runs
