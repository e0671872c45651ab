"""The Slurm path for real: a single-node cluster on this machine (tools/slurm/local_cluster.sh),
the Hydra submitit launcher submitting a job array to it, and a job requeued mid-run.

Marked `slurm` (not in the default suite): `bash dev.sh test -m slurm`. Skipped with a reason
where Slurm is not installed (INSTALL=1 lets the cluster script install it with apt-get) or the
tests do not run as root."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from skill_builder.store.layout import run_dir
from skill_builder.store.records import read_curve, read_record

from .conftest import ROOT, TINY, cli

pytestmark = pytest.mark.slurm
CLUSTER = ROOT / "tools" / "slurm" / "local_cluster.sh"
SLURM = [
    "hydra/launcher=slurm",
    "hydra.launcher.partition=local",
    "hydra.launcher.mem_gb=2",
    "hydra.launcher.timeout_min=20",
]


@pytest.fixture(scope="module")
def slurm_conf() -> str:
    """The local cluster, brought up once for the module (and left up: `local_cluster.sh down`)."""
    if os.geteuid() != 0:
        pytest.skip("the local Slurm cluster runs its daemons as root")
    if shutil.which("slurmctld") is None and os.environ.get("INSTALL") != "1":
        pytest.skip("Slurm is not installed (apt-get install slurm-wlm munge, or INSTALL=1)")
    up = subprocess.run(["bash", str(CLUSTER), "up"], capture_output=True, text=True, timeout=600)
    if up.returncode != 0:
        pytest.skip(f"the local Slurm cluster did not come up: {up.stderr.strip()}")
    conf = up.stdout.strip().rsplit("SLURM_CONF=", 1)[1]
    os.environ["SLURM_CONF"] = conf
    return conf


def _scontrol(*args: str) -> str:
    return subprocess.run(["scontrol", *args], capture_output=True, text=True, check=True).stdout


def _launch(args: list[str], log: Path) -> subprocess.Popen:
    """The launcher's process (`python -m skill_builder ARGS`), its output written to `log` (a
    file, not a pipe, so a launcher that is polled rather than read never blocks on it)."""
    command = [sys.executable, "-m", "skill_builder", *args]
    with log.open("w") as out:
        return subprocess.Popen(command, cwd="/", stdout=out, stderr=subprocess.STDOUT, text=True)


def _start_now(job: str, wait: float = 60) -> None:
    """A requeued job waits for its begin time (about two minutes): let it start now (if it is
    pending within `wait` seconds)."""
    for _ in range(int(wait * 2)):
        if "JobState=PENDING" in _scontrol("show", "job", job):
            # not checked: the job may start (or end) between the two calls, and then needs no release
            subprocess.run(["scontrol", "update", f"jobid={job}", "StartTime=now"], capture_output=True)
            return
        time.sleep(0.5)


def _curve(store: Path, task: str) -> pd.DataFrame:
    return read_curve(run_dir(store, "scratch", task, 0)).drop(columns="wall_time")


def test_a_job_array_gives_the_records_of_the_local_launcher(slurm_conf, tmp_path) -> None:
    args = ["-m", "sweep=scratch", "task_set=pair", *TINY, "seed=0"]
    on_slurm = cli(*args, *SLURM, f"store={tmp_path / 'slurm'}", f"outputs={tmp_path / 'o1'}")
    assert on_slurm.returncode == 0, on_slurm.stderr[-2000:]
    local = cli(*args, f"store={tmp_path / 'local'}", f"outputs={tmp_path / 'o2'}")
    assert local.returncode == 0, local.stderr[-2000:]
    for task in ("reach-v3", "drawer-close-v3"):  # runs are deterministic: the same curve on either
        pd.testing.assert_frame_equal(_curve(tmp_path / "slurm", task), _curve(tmp_path / "local", task))
    logs = list((tmp_path / "o1").rglob(".submitit/*/*_log.out"))
    assert len(logs) == 2 and len({p.parent.name.split("_")[0] for p in logs}) == 1  # one array of two tasks


def test_a_requeued_job_resumes_from_its_checkpoint(slurm_conf, tmp_path) -> None:
    store = tmp_path / "store"
    args = [
        "-m",
        "mode=train",
        "task=reach-v3",
        *TINY,
        "budget.max_steps=40000",
        "budget.checkpoint_every=2000",
        "budget.threshold=1.0",
        "budget.success_window=40",  # 1.0 over 40 episodes: out of a tiny policy's reach (over 4 it is not)
        "seed=0",
        f"store={store}",
        f"outputs={tmp_path / 'o'}",
        *SLURM,
    ]
    launcher = _launch(args, tmp_path / "launcher.log")
    try:
        folder = run_dir(store, "scratch", "reach-v3", 0)
        deadline = time.time() + 300
        while not (folder / "checkpoint" / "state.json").exists():
            assert launcher.poll() is None and time.time() < deadline, "the job ended before its first checkpoint"
            time.sleep(0.5)
        (job,) = {p.parent.name.split("_")[0] for p in (tmp_path / "o").rglob(".submitit/*/*_submitted.pkl")}
        _scontrol("requeue", job)
        _start_now(job)
        launcher.wait(timeout=600)
        out = (tmp_path / "launcher.log").read_text()
    finally:
        if launcher.poll() is None:  # a failed test leaves no launcher waiting on its jobs
            launcher.kill()
    assert launcher.returncode == 0, out[-2000:]
    record = read_record(folder)
    steps = read_curve(folder)["env_steps"].to_numpy()
    assert record.env_steps == 40_000 and record.outcome == "budget"
    assert (steps[1:] > steps[:-1]).all(), "a step was counted twice"
    log = "".join(p.read_text() for p in (tmp_path / "o").rglob(".submitit/*/*_log.out"))
    assert "resuming" in log and "from its checkpoint" in log


def test_a_job_past_its_time_limit_is_requeued_and_resumes(slurm_conf, tmp_path) -> None:
    """A 2-minute job of a run that needs longer: Slurm signals it 60 s before its limit, submitit's
    checkpoint requeues it, and the new start resumes the run from its last checkpoint. The run
    always trains to its budget (a success window of more episodes than the budget holds never
    fills), 250,000 steps: about 90 s at this machine's fastest (2,800 steps/s), so never inside
    the first start's 60 s; a machine 3x slower needs 5-6 starts of about 50 s each, so the test
    allows 10 requeues (the preset's 3 would fail there although every requeue worked)."""
    store, out, steps_needed = tmp_path / "store", tmp_path / "o", 250_000
    args = [
        "-m",
        "mode=train",
        "task=reach-v3",
        *TINY,
        f"budget.max_steps={steps_needed}",
        "budget.checkpoint_every=10000",
        "budget.success_window=1000",
        f"store={store}",
        f"outputs={out}",
        *SLURM,
        "hydra.launcher.timeout_min=2",
        "hydra.launcher.signal_delay_s=60",
        "hydra.launcher.max_num_timeout=10",
    ]
    launcher = _launch(args, tmp_path / "launcher.log")
    try:
        deadline = time.time() + 400
        while not [p for p in out.rglob(".submitit/*/*_log.out") if "Requeued job" in p.read_text()]:
            assert launcher.poll() is None and time.time() < deadline, "the job was never requeued"
            time.sleep(1)
        (job,) = {p.parent.name.split("_")[0] for p in out.rglob(".submitit/*/*_submitted.pkl")}
        deadline = time.time() + 1200
        while launcher.poll() is None:  # on a busy machine the job may time out again: release each requeue
            assert time.time() < deadline, "the launcher never ended"
            _start_now(job, wait=2)
        output = (tmp_path / "launcher.log").read_text()
    finally:
        if launcher.poll() is None:
            launcher.kill()
    assert launcher.returncode == 0, output[-2000:]
    (log,) = out.rglob("multirun/train/*/0/app.log")
    assert "from its checkpoint at" in log.read_text()  # the second start went on from the first's steps
    folder = run_dir(store, "scratch", "reach-v3", 0)
    record, steps = read_record(folder), read_curve(folder)["env_steps"].to_numpy()
    assert record.outcome == "budget" and record.env_steps == steps[-1] == steps_needed
    assert (steps[1:] > steps[:-1]).all(), "a step was counted twice"
    restarts = re.search(r"Restarts=(\d+)", _scontrol("show", "job", job))
    assert restarts and int(restarts[1]) >= 1  # on a busy machine a second 2-minute slot may time out too


def test_the_pipeline_on_slurm_gives_the_stores_of_the_local_launcher(slurm_conf, tmp_path) -> None:
    """experiments/pipeline_check.sh: every stage of experiments/stages.sh (scratch, matrix,
    costs, continual runs of every rule, report) on the basic launcher and through Slurm arrays,
    then the stores compared run by run and continual run by continual run."""
    env = {**os.environ, "OUT": str(tmp_path), "PY": sys.executable}
    done = subprocess.run(
        ["bash", str(ROOT / "experiments" / "pipeline_check.sh")],
        capture_output=True,
        text=True,
        timeout=1200,
        env=env,
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert "6 runs and 4 continual runs compared: no difference(s)" in done.stdout
    assert list((tmp_path / "slurm" / "multirun").glob("*/*/.submitit"))  # the Slurm half went through submitit
    assert (tmp_path / "slurm" / "store" / "report" / "summary.md").exists()
