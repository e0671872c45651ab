"""Throughput benchmark of skill-builder's training loop against its simulator and plain SB3.

    python tools/bench.py [--tasks reach-v3 pick-place-v3] [--steps N] [--raw-steps N] [--out PATH] [--quick]
    python tools/bench.py --profile TASK [--steps N]     # where the time goes, via pyinstrument
    python tools/bench.py --demo [--out PATH]            # the demo's wall time from an empty store

For every task, one after another and each in a fresh subprocess (no shared caches or threads):

1. raw:      random actions through the trainer's vec env layout (PPOConfig().n_envs envs from make_vec_env),
   raw_stock: the same on Meta-World's and SB3's own code (skill_builder.env.fast_env disabled),
   raw_norm: the raw layout wrapped in VecNormalize like the trainer; resets included, setup excluded;
2. train:    skill_builder.rl.training.train_run with the default PPO preset and a budget it never stops early;
3. sb3:      plain stable_baselines3.PPO with the same hyperparameters, VecNormalize and no callbacks, on the
             stock code (fast_env disabled): what a plain SB3 user gets;
   sb3_fast: the same PPO on skill-builder's env (fast_env on): train/sb3_fast is the PPO side's share;
4. transfer: a whole transfer into the task (clone of a drawer-close-v3 skill, value warm-up, fine-tuning,
             rejection off) of the same env steps as `train` (warm-up included), against that scratch run;
5. sweep:    two `train` jobs of the task (seeds 0 and 1) started together, against the solo `train` job;
6. memory:   each job's peak RSS (ru_maxrss).

The transfer's base skill is trained once per bench, before anything is timed (BASE_STEPS env steps).

`--demo` times `python -m skill_builder` (the README's quickstart: the demo task set, its matrix with two jobs,
the optimal continual run) in an empty temporary store and writes `demo.json` beside the bench JSON.

Training rates are env steps / wall of the whole call (env and model construction included); the learn-only rate
is reported too. Timings are only meaningful on an otherwise idle machine: the load average is recorded.
Internal: `--worker KIND TASK N [--seed S] [--store PATH] [--wait-go]` runs one measurement and prints one JSON line.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict
from datetime import datetime
from pathlib import Path
from typing import Any

PROJECT_ROOT = Path(__file__).resolve().parents[1]
if str(PROJECT_ROOT) not in sys.path:
    sys.path.insert(0, str(PROJECT_ROOT))

from skill_builder.store import machine  # noqa: E402

DEFAULT_TASKS = ("reach-v3", "pick-place-v3")
DEFAULT_OUT = PROJECT_ROOT / "outputs" / "bench" / "bench.json"
TRAIN_STEPS, RAW_STEPS, QUICK_STEPS, PROFILE_STEPS = 40_000, 20_000, 4_000, 20_000
KINDS = ("raw", "raw_stock", "raw_norm", "train", "sb3", "sb3_fast", "transfer")
STOCK_KINDS = ("raw_stock", "sb3")  # measured on Meta-World's and SB3's own code (fast_env disabled)
BASE_TASK, BASE_STEPS = "drawer-close-v3", 8_000  # the transfers' base skill (trained, not timed)
LABELS = {
    "raw": "raw DummyVecEnv",
    "raw_stock": "raw DummyVecEnv, stock code",
    "raw_norm": "raw DummyVecEnv+VecNormalize",
    "train": "skill-builder train_run",
    "sb3": "plain SB3 PPO, stock code",
    "sb3_fast": "plain SB3 PPO, fast env",
    "transfer": "transfer, warm-up included",
    "sweep0": "sweep job A (parallel)",
    "sweep1": "sweep job B (parallel)",
}
# (name, numerator, denominator or "sweep", target or None): training >= 0.8 x raw, >= 1.2 x plain SB3,
# sweep >= 1.8x; the rest are informational (where a gain comes from).
TARGETS = (
    ("train/raw", "train", "raw", 0.8),
    ("train/sb3", "train", "sb3", 1.2),
    ("train/sb3_fast (PPO side)", "train", "sb3_fast", None),
    ("raw/raw_stock (env side)", "raw", "raw_stock", None),
    ("sweep speed-up", "sweep", "train", 1.8),
)
RESULT_TAG = "BENCH_RESULT "


# --------------------------------------------------------------------------- worker side (one measurement)


def _preimport() -> None:
    """Import everything a measurement uses, so import time is outside every timed region."""
    import metaworld  # noqa: F401
    import stable_baselines3
    import stable_baselines3.common.callbacks
    import stable_baselines3.common.monitor
    import stable_baselines3.common.vec_env  # noqa: F401
    import torch as th

    import skill_builder.env.meta_world
    import skill_builder.rl.callbacks
    import skill_builder.rl.training
    import skill_builder.rl.warmup  # noqa: F401

    th.set_num_threads(1)


def _normalized(venv: Any, ppo: Any) -> Any:
    """`venv` in VecNormalize with the trainer's settings (see make_training_env)."""
    from stable_baselines3.common.vec_env import VecNormalize

    return VecNormalize(
        venv, norm_obs=ppo.normalize_obs, norm_reward=ppo.normalize_reward, clip_obs=ppo.clip_obs, gamma=ppo.gamma
    )


def _measure_raw(task: str, steps: int, seed: int, normalize: bool) -> dict[str, Any]:
    """Step the trainer's vec env with uniform random actions; resets included, construction excluded."""
    import numpy as np

    from skill_builder.config import PPOConfig
    from skill_builder.env.meta_world import make_vec_env

    ppo = PPOConfig()
    t0 = time.perf_counter()
    venv = make_vec_env(task, seed, ppo.n_envs, ppo.vec_env)
    if normalize:
        venv = _normalized(venv, ppo)
    venv.reset()
    rng = np.random.default_rng(seed)
    shape = (ppo.n_envs, *venv.action_space.shape)
    vec_steps = -(-steps // ppo.n_envs)
    episodes = 0
    start, t1 = time.time(), time.perf_counter()
    for _ in range(vec_steps):
        _, _, dones, _ = venv.step(rng.uniform(-1.0, 1.0, shape).astype(np.float32))
        episodes += int(dones.sum())
    wall = time.perf_counter() - t1
    end = time.time()
    venv.close()
    env_steps = vec_steps * ppo.n_envs
    return {
        "env_steps": env_steps,
        "wall_s": wall,
        "steps_per_s": env_steps / wall,
        "setup_s": t1 - t0,
        "episodes": episodes,
        "n_envs": ppo.n_envs,
        "vec_env": ppo.vec_env,
        "t_start": start,
        "t_end": end,
    }


class _LearnTimer:
    """Time every PPO.learn call (patched on the class) to separate learning from setup and saving."""

    def __init__(self) -> None:
        self.seconds = 0.0

    def __enter__(self) -> _LearnTimer:
        from stable_baselines3 import PPO

        self._orig = orig = PPO.learn

        def learn(model: Any, *args: Any, **kwargs: Any) -> Any:
            t = time.perf_counter()
            try:
                return orig(model, *args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - t

        PPO.learn = learn  # type: ignore[method-assign]
        return self

    def __exit__(self, *exc: object) -> None:
        from stable_baselines3 import PPO

        PPO.learn = self._orig  # type: ignore[method-assign]


def ppo_preset(name: str) -> Any:
    """The PPOConfig of the `conf/ppo` preset `name`."""
    from omegaconf import OmegaConf

    from skill_builder.config import compose_config

    return OmegaConf.to_object(compose_config([f"ppo={name}"]).ppo)


def _bench_spec(
    task: str, steps: int, seed: int, root: Path, base_store: Path | None = None, preset: str = "default"
) -> Any:
    """A RunSpec with the PPO preset `preset` and a budget that always runs to `steps` env steps;
    with `base_store`, a transfer from its BASE_TASK skill (default transfer settings, rejection off)."""
    from dataclasses import replace

    from skill_builder.config import BudgetConfig, PPOConfig, TransferConfig
    from skill_builder.rl.training import RunSpec
    from skill_builder.store.skills import SkillLibrary

    budget = BudgetConfig(name="bench", threshold=1.0, max_steps=steps, success_window=10**9)
    spec = RunSpec(
        task=task,
        seed=seed,
        ppo=PPOConfig() if preset == "default" else ppo_preset(preset),
        budget=budget,
        out_dir=root / "run",
        library=SkillLibrary(root / "skills"),
    )
    if base_store is not None:
        library = SkillLibrary(base_store / "skills")
        spec.base, spec.base_skill, spec.base_library = BASE_TASK, library.find(BASE_TASK), library
        spec.base_seed, spec.transfer = seed, replace(TransferConfig(), rejection=False)
    return spec


def _measure_train(
    task: str, steps: int, seed: int, base_store: Path | None = None, preset: str = "default"
) -> dict[str, Any]:
    """skill-builder's whole training call: env, model, learn with its callbacks, record and skill save
    (with `base_store`: a transfer, its clone and value warm-up included)."""
    from skill_builder.rl.training import train_run

    with tempfile.TemporaryDirectory(prefix="sb-bench-") as tmp, _LearnTimer() as timer:
        spec = _bench_spec(task, steps, seed, Path(tmp), base_store, preset)
        start, t0 = time.time(), time.perf_counter()
        record = train_run(spec, tracker=None)
        wall = time.perf_counter() - t0
        end = time.time()
    warm = (record.warmup or {}) if base_store is not None else {}
    extra = {
        "warmup_steps": record.warmup_steps,
        "warmup_s": warm.get("seconds"),
        "warmup_fit_s": warm.get("fit_seconds"),
        "warmup_epochs": warm.get("epochs"),
    }
    return {
        **({k: v for k, v in extra.items() if v is not None} if base_store is not None else {}),
        "env_steps": record.env_steps,
        "wall_s": wall,
        "steps_per_s": record.env_steps / wall,
        "learn_s": timer.seconds,
        "learn_steps_per_s": record.env_steps / timer.seconds if timer.seconds > 0 else None,
        "setup_s": wall - timer.seconds,
        "record_wall_time": record.wall_time,
        "outcome": record.outcome,
        "t_start": start,
        "t_end": end,
    }


def _measure_sb3(task: str, steps: int, seed: int, lean: bool = False, preset: str = "default") -> dict[str, Any]:
    """Plain SB3 PPO (or, with `lean`, the project's LeanPPO) with the preset's hyperparameters, the same
    VecNormalize'd env and no callbacks."""
    import torch as th
    from stable_baselines3 import PPO

    from skill_builder.config import PPOConfig
    from skill_builder.env.meta_world import make_vec_env
    from skill_builder.rl.ppo import LeanPPO
    from skill_builder.rl.training import ppo_kwargs

    ppo = PPOConfig() if preset == "default" else ppo_preset(preset)
    th.set_num_threads(ppo.torch_threads)
    start, t0 = time.time(), time.perf_counter()
    venv = _normalized(make_vec_env(task, seed, ppo.n_envs, ppo.vec_env), ppo)
    # the same hyperparameters as the trainer, none of its changes (argument validation stays on)
    model = (LeanPPO if lean else PPO)("MlpPolicy", venv, **ppo_kwargs(ppo, seed))
    t1 = time.perf_counter()
    model.learn(steps)
    t2 = time.perf_counter()
    venv.close()
    wall = time.perf_counter() - t0
    env_steps = int(model.num_timesteps)
    return {
        "env_steps": env_steps,
        "wall_s": wall,
        "steps_per_s": env_steps / wall,
        "learn_s": t2 - t1,
        "learn_steps_per_s": env_steps / (t2 - t1),
        "setup_s": wall - (t2 - t1),
        "t_start": start,
        "t_end": time.time(),
    }


def _make_base(steps: int, store: Path) -> dict[str, Any]:
    """Train the transfers' base skill (a short scratch run of BASE_TASK) into `store`."""
    from skill_builder.rl.training import train_run

    spec = _bench_spec(BASE_TASK, steps, 0, store)
    t0 = time.perf_counter()
    record = train_run(spec, tracker=None)
    return {"env_steps": record.env_steps, "wall_s": time.perf_counter() - t0, "skill": record.skill}


def run_worker(
    kind: str, task: str, steps: int, seed: int, wait_go: bool, store: Path | None = None, preset: str = "default"
) -> None:
    """One measurement in this process; prints `BENCH_RESULT {json}` as its last stdout line."""
    _preimport()
    if wait_go:  # barrier: the parent starts both jobs of a pair only once both have imported
        print("READY", flush=True)
        sys.stdin.readline()
    if kind in STOCK_KINDS:
        from skill_builder.env import fast_env

        fast_env.disable()
    if kind in ("raw", "raw_stock", "raw_norm"):
        result = _measure_raw(task, steps, seed, normalize=kind == "raw_norm")
    elif kind == "train":
        result = _measure_train(task, steps, seed, preset=preset)
    elif kind in ("sb3", "sb3_fast", "lean_fast"):
        result = _measure_sb3(task, steps, seed, lean=kind == "lean_fast", preset=preset)
    elif kind == "transfer":
        assert store is not None, "a transfer measurement needs --store (the base skill's store)"
        result = _measure_train(task, steps, seed, base_store=store)
    elif kind == "base":
        assert store is not None
        result = _make_base(steps, store)
    else:
        raise SystemExit(f"unknown worker kind '{kind}'; allowed: {', '.join(KINDS)}")
    import torch as th

    rss_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    result.update(
        kind=kind,
        task=task,
        seed=seed,
        pid=os.getpid(),
        torch_threads=th.get_num_threads(),
        maxrss_mib=rss_kib / 1024,
    )
    print(RESULT_TAG + json.dumps(result), flush=True)


# --------------------------------------------------------------------------- parent side (orchestration)


def _worker_cmd(
    kind: str,
    task: str,
    steps: int,
    seed: int,
    wait_go: bool = False,
    store: Path | None = None,
    preset: str = "",
    root: Path = PROJECT_ROOT,
) -> list[str]:
    cmd = [sys.executable, str(root / "tools" / "bench.py"), "--worker", kind, task, str(steps), "--seed", str(seed)]
    cmd += ["--store", str(store)] if store is not None else []
    cmd += ["--ppo", preset] if preset else []
    return [*cmd, "--wait-go"] if wait_go else cmd


def _parse_result(stdout: str, stderr: str, returncode: int, what: str) -> dict[str, Any]:
    for line in reversed(stdout.splitlines()):
        if line.startswith(RESULT_TAG):
            return json.loads(line[len(RESULT_TAG) :])
    tail = "\n".join(stderr.strip().splitlines()[-25:])
    raise RuntimeError(f"{what} failed (exit code {returncode}) without a result:\n{tail}")


# Runs a worker with train_run wrapped to record the CPU time it took (any tree's bench.py: the wrap is
# outside it), printed after the worker's result line.
CPU_SHIM = """
import json, runpy, sys, time
import skill_builder.rl.training as training
original, spent = training.train_run, {}
def timed(*args, **kwargs):
    start = time.process_time()
    try:
        return original(*args, **kwargs)
    finally:
        spent["cpu_s"] = time.process_time() - start
training.train_run = timed
sys.argv = sys.argv[1:]
try:
    runpy.run_path(sys.argv[0], run_name="__main__")
finally:
    print("BENCH_CPU " + json.dumps(spent), flush=True)
"""


def measure(
    kind: str,
    task: str,
    steps: int,
    seed: int = 0,
    store: Path | None = None,
    preset: str = "",
    root: Path = PROJECT_ROOT,
) -> dict[str, Any]:
    """Run one measurement in a fresh subprocess (of the code in `root`) and return its result."""
    cmd = _worker_cmd(kind, task, steps, seed, store=store, preset=preset, root=root)
    if kind == "train":
        cmd = [cmd[0], "-c", CPU_SHIM, *cmd[1:]]
    env = {**os.environ, "PYTHONPATH": str(root)}
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=root, env=env)
    result = _parse_result(done.stdout, done.stderr, done.returncode, f"worker {kind} {task} ({root})")
    cpu = [line for line in done.stdout.splitlines() if line.startswith("BENCH_CPU ")]
    if cpu and json.loads(cpu[-1][len("BENCH_CPU ") :]).get("cpu_s"):
        result["cpu_s"] = json.loads(cpu[-1][len("BENCH_CPU ") :])["cpu_s"]
        result["steps_per_cpu_s"] = result["env_steps"] / result["cpu_s"]
    return result


def measure_pair(task: str, steps: int, seeds: tuple[int, int] = (0, 1)) -> list[dict[str, Any]]:
    """Two `train` jobs of `task` in parallel subprocesses, released together once both have imported."""
    with contextlib.ExitStack() as stack:
        procs, errs = [], []
        for seed in seeds:
            err = stack.enter_context(tempfile.TemporaryFile(mode="w+"))
            cmd = _worker_cmd("train", task, steps, seed, wait_go=True)
            proc = subprocess.Popen(
                cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=err, text=True, cwd=PROJECT_ROOT
            )
            stack.callback(_kill_if_running, proc)
            procs.append(proc)
            errs.append(err)
        for proc in procs:
            assert proc.stdout is not None
            for line in proc.stdout:
                if line.strip() == "READY":
                    break
        for proc in procs:
            assert proc.stdin is not None
            proc.stdin.write("GO\n")
            proc.stdin.close()
        results = []
        for proc, err, seed in zip(procs, errs, seeds, strict=True):
            assert proc.stdout is not None
            out = proc.stdout.read()
            proc.wait()
            err.seek(0)
            results.append(_parse_result(out, err.read(), proc.returncode, f"sweep job {task} seed {seed}"))
        return results


def _kill_if_running(proc: subprocess.Popen[str]) -> None:
    if proc.poll() is None:
        proc.kill()
        proc.wait()


def sweep_summary(jobs: list[dict[str, Any]], solo: dict[str, Any]) -> dict[str, Any]:
    """Speed-up of two parallel jobs: the sum of their steps/s over the solo job's steps/s."""
    start, end = min(j["t_start"] for j in jobs), max(j["t_end"] for j in jobs)
    overlap = min(j["t_end"] for j in jobs) - max(j["t_start"] for j in jobs)
    total = sum(j["steps_per_s"] for j in jobs)
    return {
        "jobs": jobs,
        "solo_steps_per_s": solo["steps_per_s"],
        "sum_steps_per_s": total,
        "speedup": total / solo["steps_per_s"],
        "aggregate_steps_per_s": sum(j["env_steps"] for j in jobs) / (end - start),
        "overlap_fraction": max(overlap, 0.0) / (end - start),
        "start_skew_s": max(j["t_start"] for j in jobs) - start,
    }


def ratios(task_results: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The target ratios of one task: value, target and whether it is met."""
    out = {}
    for name, num, den, target in TARGETS:
        if num == "sweep":
            value = task_results["sweep"]["speedup"]
        else:
            value = task_results[num]["steps_per_s"] / task_results[den]["steps_per_s"]
        entry = {"value": value, "target": target, "met": None if target is None else bool(value >= target)}
        if num == "train":  # informational: PPO.learn alone (setup and saving left out of the training rates)
            other = task_results[den]
            entry["value_learn_only"] = task_results[num]["learn_steps_per_s"] / other.get(
                "learn_steps_per_s", other["steps_per_s"]
            )
        out[name] = entry
    return out


def transfer_summary(task_results: dict[str, Any]) -> dict[str, Any]:
    """A transfer's wall time against the scratch run of the same env steps, and its warm-up's share."""
    tr, scratch = task_results["transfer"], task_results["train"]
    return {
        "env_steps": tr["env_steps"],
        "transfer_wall_s": tr["wall_s"],
        "scratch_wall_s": scratch["wall_s"],
        "ratio": tr["wall_s"] / scratch["wall_s"] * scratch["env_steps"] / tr["env_steps"],
        "warmup_steps": tr.get("warmup_steps"),
        "warmup_s": tr.get("warmup_s"),
        "warmup_fit_s": tr.get("warmup_fit_s"),
        "warmup_epochs": tr.get("warmup_epochs"),
    }


def print_transfer(transfer: dict[str, dict[str, Any]]) -> None:
    """One line per task: transfer wall / scratch wall of the same env steps, and the warm-up."""
    head = f"{'task':<16} {'env steps':>9} {'transfer s':>10} {'scratch s':>9} {'ratio':>6}"
    head += f" {'warm-up s':>9} {'of it fit s':>11}"
    print("\n" + head + "\n" + "-" * len(head))
    for task, t in transfer.items():
        warm = f"{t['warmup_s']:9.2f}" if t.get("warmup_s") is not None else f"{'-':>9}"
        fit = f"{t['warmup_fit_s']:11.2f}" if t.get("warmup_fit_s") is not None else f"{'-':>11}"
        print(
            f"{task:<16} {t['env_steps']:>9,} {t['transfer_wall_s']:10.1f} {t['scratch_wall_s']:9.1f}"
            f" {t['ratio']:6.2f} {warm} {fit}"
        )
    print(
        f"transfer: clone of a {BASE_TASK} skill, value warm-up (its env steps counted), fine-tuning to the same"
        " env steps as the scratch run; ratio: wall per env step, transfer / scratch."
    )


def machine_info() -> dict[str, Any]:
    """What the numbers were measured on (the package's, with pyinstrument's version too)."""
    return machine.machine_info((*machine.VERSIONED, "pyinstrument"))


def _row(task: str, label: str, r: dict[str, Any]) -> str:
    learn = r.get("learn_steps_per_s")
    learn_txt = f"{learn:>9.0f}" if learn is not None else f"{'-':>9}"
    return (
        f"{task:<16} {label:<30} {r['env_steps']:>9,} {r['wall_s']:>8.1f} {r['setup_s']:>8.1f}"
        f" {r['steps_per_s']:>9.0f} {learn_txt}"
        f" {r['maxrss_mib']:>8.0f}"
    )


def print_table(results: dict[str, dict[str, Any]], rat: dict[str, dict[str, Any]]) -> None:
    """The measurements, then the ratios next to their targets."""
    cols = f"{'env steps':>9} {'wall s':>8} {'setup s':>8} {'steps/s':>9} {'learn/s':>9} {'peak MiB':>8}"
    head = f"{'task':<16} {'measurement':<30} {cols}"
    print("\n" + head + "\n" + "-" * len(head))
    for task, res in results.items():
        for kind in KINDS:
            print(_row(task, LABELS[kind], res[kind]))
        for i, job in enumerate(res["sweep"]["jobs"]):
            print(_row(task, LABELS[f"sweep{i}"], job))
        sw = res["sweep"]
        print(
            f"{'':<16} {'  sweep: sum of both':<30} {'':>9} {'':>8} {'':>8} {sw['sum_steps_per_s']:>9.0f}"
            f"   (overlap {sw['overlap_fraction']:.0%}, start skew {sw['start_skew_s'] * 1000:.0f} ms)"
        )
    head = f"{'task':<16} {'ratio':<30} {'value':>9} {'target':>9}  {'status':<8} learn-only"
    print("\n" + head + "\n" + "-" * len(head))
    for task, tr in rat.items():
        for name, r in tr.items():
            status = {True: "met", False: "NOT MET", None: ""}[r["met"]]
            learn = f"{r['value_learn_only']:.2f}" if "value_learn_only" in r else "-"
            target = "-" if r["target"] is None else ">= " + format(r["target"], ".1f")
            print(f"{task:<16} {name:<30} {r['value']:>9.2f} {target:>9}  {status:<8} {learn}")
    print(
        "\ntrain/raw: whole train_run rate / raw DummyVecEnv stepping rate; train/sb3: / plain SB3 PPO rate on the"
        "\nstock code; train/sb3_fast: / plain SB3 PPO on the same (fast) env; raw/raw_stock: the env's own gain;"
        "\nsweep speed-up: (sum of the 2 parallel train jobs' steps/s) / (solo train job's steps/s);"
        "\nlearn-only: the same with PPO.learn's time alone (env/model construction and saving left out)."
    )


def run_bench(tasks: list[str], steps: int, raw_steps: int, out: Path, quick: bool) -> dict[str, Any]:
    """All measurements, one after another (except the parallel pair), then the table and the JSON."""
    from skill_builder.config import PPOConfig, TransferConfig

    load_start = os.getloadavg()
    ncpu = os.cpu_count() or 1
    if load_start[0] > 0.3 * ncpu:
        print(f"WARNING: machine not idle (1-min load {load_start[0]:.2f} on {ncpu} CPUs): timings are unreliable")
    plan = [(task, kind) for task in tasks for kind in (*KINDS, "sweep")]
    results: dict[str, dict[str, Any]] = {task: {} for task in tasks}
    t_bench = time.perf_counter()
    base_dir = Path(tempfile.mkdtemp(prefix="sb-bench-base-"))
    # a transfer needs some fine-tuning past its warm-up (only --quick runs fewer steps than that)
    transfer_steps = max(steps, 2 * TransferConfig().warmup_steps)
    print(f"[setup] base skill: {BASE_TASK}, {BASE_STEPS:,} env steps (not timed) ...", end=" ", flush=True)
    base = measure("base", BASE_TASK, BASE_STEPS, store=base_dir)
    print(f"{base['wall_s']:.1f} s", flush=True)
    for i, (task, kind) in enumerate(plan, 1):
        print(f"[{i}/{len(plan)}] {task} {kind} ...", end=" ", flush=True)
        if kind == "sweep":
            jobs = measure_pair(task, steps)
            results[task]["sweep"] = sw = sweep_summary(jobs, results[task]["train"])
            rates = " + ".join(f"{j['steps_per_s']:.0f}" for j in jobs)
            print(f"{rates} steps/s = {sw['speedup']:.2f}x solo", flush=True)
        else:
            store = base_dir if kind == "transfer" else None
            n = raw_steps if kind.startswith("raw") else transfer_steps if kind == "transfer" else steps
            r = measure(kind, task, n, store=store)
            results[task][kind] = r
            print(f"{r['steps_per_s']:.0f} steps/s ({r['wall_s']:.1f} s, {r['maxrss_mib']:.0f} MiB)", flush=True)
        if kind == "train" and results[task]["train"].get("outcome") != "budget":
            print(f"  note: train_run ended with outcome {results[task]['train']['outcome']!r}, not 'budget'")
    shutil.rmtree(base_dir, ignore_errors=True)
    rat = {task: ratios(res) for task, res in results.items()}
    transfer = {task: transfer_summary(res) for task, res in results.items()}
    report = {
        "schema": 1,
        "machine": machine_info(),
        "settings": {
            "tasks": tasks,
            "train_steps": steps,
            "raw_steps": raw_steps,
            "quick": quick,
            "ppo": asdict(PPOConfig()),
            "sweep_seeds": [0, 1],
        },
        "load_avg": {"start": list(load_start), "end": list(os.getloadavg())},
        "bench_wall_s": time.perf_counter() - t_bench,
        "results": results,
        "ratios": rat,
        "transfer": transfer,
        "all_met": {name: all(tr[name]["met"] for tr in rat.values()) for name, *_ in TARGETS},
    }
    print_table(results, rat)
    print_transfer(transfer)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2) + "\n")
    copy = out.with_name(f"{out.stem}-{datetime.now().strftime('%Y%m%d-%H%M%S')}{out.suffix}")
    shutil.copyfile(out, copy)
    print(f"\nwrote {out}\ncopy  {copy}")
    return report


# --------------------------------------------------------------------------- profile mode

# (category, function names, path suffix): the outermost matching frame takes the time of its whole subtree.
PROFILE_RULES = (
    ("PPO update (PPO.train)", {"train"}, "stable_baselines3/ppo/ppo.py"),
    ("PPO update (PPO.train)", {"train"}, "skill_builder/rl/ppo.py"),
    ("env stepping (VecEnv step/reset)", {"step", "reset"}, "stable_baselines3/common/vec_env/base_vec_env.py"),
    ("env stepping (VecEnv step/reset)", {"reset"}, "stable_baselines3/common/vec_env/vec_normalize.py"),
    ("policy forward", {"forward", "predict_values", "predict", "_predict"}, "stable_baselines3/common/policies.py"),
    ("policy forward", {"_forward"}, "skill_builder/rl/ppo.py"),
    ("callbacks", {"on_step", "on_rollout_start", "on_rollout_end"}, "stable_baselines3/common/callbacks.py"),
    ("rollout buffer", {"add", "compute_returns_and_advantage", "reset"}, "stable_baselines3/common/buffers.py"),
    ("other, inside learn", {"learn"}, "stable_baselines3/common/on_policy_algorithm.py"),
)


# Finer views, each counted on its own (outermost occurrence): (label, function names, path suffix).
PROFILE_DETAILS = (
    ("env: Meta-World + Monitor (Monitor.step/reset)", {"step", "reset"}, "stable_baselines3/common/monitor.py"),
    ("env: MuJoCo mj_step (anywhere, setup included)", {"PyCapsule.mj_step", "mj_step"}, ""),
    ("setup: make_training_env", {"make_training_env"}, "skill_builder/rl/training.py"),
    ("setup: build_model", {"build_model"}, "skill_builder/rl/training.py"),
    ("setup: torch._dynamo import (in Adam)", {"<module>"}, "torch/_dynamo/__init__.py"),
    ("saving: SkillLibrary.save", {"save"}, "skill_builder/store/skills.py"),
    ("saving: write_record", {"write_record"}, "skill_builder/store/records.py"),
)


def outermost_time(frame: Any, functions: set[str], suffix: str) -> float:
    """Total time of the outermost frames of `functions` in files ending with `suffix`."""
    path = (frame.file_path or "").replace("\\", "/")
    if frame.function in functions and path.endswith(suffix):
        return frame.time
    return sum(outermost_time(child, functions, suffix) for child in frame.children)


def _categorise(frame: Any, totals: dict[str, float], inside_learn: bool = False) -> None:
    path = (frame.file_path or "").replace("\\", "/")
    for name, functions, suffix in PROFILE_RULES:
        if frame.function in functions and path.endswith(suffix):
            if name != "other, inside learn":
                totals[name] = totals.get(name, 0.0) + frame.time
                return
            if not inside_learn:  # learn's own time, less the categories found below it
                totals[name] = totals.get(name, 0.0) + frame.time
            inside_learn = True
            break
    for child in frame.children:
        _categorise(child, totals, inside_learn)


def time_breakdown(root: Any) -> dict[str, float]:
    """Seconds per category; setup (env, model, saving) is whatever lies outside PPO.learn."""
    totals: dict[str, float] = {}
    _categorise(root, totals)
    learn = totals.pop("other, inside learn", 0.0)
    inner = sum(totals.values())
    totals["other, inside learn"] = max(learn - inner, 0.0)
    totals["setup, saving, outside learn"] = max(root.time - learn, 0.0)
    order = [*dict.fromkeys(name for name, *_ in PROFILE_RULES), "setup, saving, outside learn"]
    return {name: totals.get(name, 0.0) for name in order}


def run_profile(task: str, steps: int, preset: str = "default") -> None:
    """A short train_run (PPO preset `preset`) under pyinstrument; writes the profile (text and HTML) and prints
    the top entries."""
    from pyinstrument import Profiler

    _preimport()
    from skill_builder.rl.training import train_run

    out_dir = PROJECT_ROOT / "outputs" / "bench"
    out_dir.mkdir(parents=True, exist_ok=True)
    profiler = Profiler(interval=0.001)
    with tempfile.TemporaryDirectory(prefix="sb-bench-") as tmp:
        spec = _bench_spec(task, steps, 0, Path(tmp), preset=preset)
        t0 = time.perf_counter()
        profiler.start()
        record = train_run(spec, tracker=None)
        profiler.stop()
        wall = time.perf_counter() - t0
    session = profiler.last_session
    root = session.root_frame(trim_stem=False) if session is not None else None
    breakdown = time_breakdown(root) if root is not None else {}
    tree = profiler.output_text(unicode=True, color=False, show_all=False)  # the HTML profile has every frame
    flat = profiler.output_text(unicode=True, color=False, flat=True, flat_time="self")
    total = root.time if root is not None else wall
    lines = [f"profile of train_run({task}, ppo={preset}, {record.env_steps:,} env steps): {wall:.1f} s, "]
    lines[0] += f"{record.env_steps / wall:.0f} steps/s under the profiler"
    lines += ["", "time by category (outermost matching frame; seconds, share of the profiled time):"]
    lines += [f"  {name:<48} {sec:>8.2f}  {sec / total:>6.1%}" for name, sec in breakdown.items()]
    if root is not None:
        lines += ["", "details (each on its own, overlapping the categories above):"]
        for name, functions, suffix in PROFILE_DETAILS:
            sec = outermost_time(root, functions, suffix)
            lines.append(f"  {name:<48} {sec:>8.2f}  {sec / total:>6.1%}")
    summary = "\n".join(lines)
    stem = f"profile-{task}" if preset == "default" else f"profile-{task}-{preset}"
    text_path, html_path = out_dir / f"{stem}.txt", out_dir / f"{stem}.html"
    text_path.write_text(f"{summary}\n\n== call tree ==\n{tree}\n== flat, by self time ==\n{flat}")
    html_path.write_text(profiler.output_html())
    print(summary)
    print("\ntop functions by self time:")
    print("\n".join(line for line in flat.splitlines()[:40] if line.strip()))
    print(f"\nwrote {text_path}\n      {html_path}")


# --------------------------------------------------------------------------- the demo from an empty store


def run_demo(out: Path, overrides: list[str]) -> dict[str, Any]:
    """Time the quickstart demo (`python -m skill_builder`) in an empty store; write `demo.json`."""
    from skill_builder.env.tasks import SCRATCH
    from skill_builder.store.layout import load_summaries
    from skill_builder.store.records import OUTRUN, load_records

    load_start = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="sb-bench-demo-") as tmp:
        cmd = [sys.executable, "-m", "skill_builder", f"store={tmp}/store", f"hydra.run.dir={tmp}/hydra", *overrides]
        print("timing:", " ".join(cmd), flush=True)
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, cwd=PROJECT_ROOT, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            sys.exit(f"the demo failed (exit {proc.returncode}):\n{proc.stderr[-2000:]}")
        summaries = load_summaries(Path(tmp, "store"))
        records, _ = load_records(Path(tmp, "store"))
        runs = len(records)
        transfers = [r for r in records if r.base not in (SCRATCH, r.task)]
        outrun = sum(r.outcome == OUTRUN for r in transfers)
    report = {
        "schema": 1,
        "machine": machine_info(),
        "command": "python -m skill_builder " + " ".join(overrides),
        "load_avg": {"start": list(load_start), "end": list(os.getloadavg())},
        "wall_s": wall,
        "matrix_runs": runs,
        "transfer_runs": len(transfers),
        "transfer_env_steps": sum(r.env_steps for r in transfers),
        "transfers_outrun": outrun,
        "continual_env_steps": summaries[0].totals.env_steps if summaries else None,
        "continual_order": summaries[0].order if summaries else None,
        # every env step the run cost: the continual run and the store runs its plan stood on
        "end_to_end_env_steps": summaries[0].totals.end_to_end if summaries else None,
        "all_store_env_steps": sum(r.env_steps for r in records),
    }
    path = out.with_name("demo.json")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=2) + "\n")
    out.with_name("demo_stdout.txt").write_text(proc.stdout)  # what the quickstart prints
    print(
        f"demo from an empty store: {wall / 60:.1f} min ({runs} matrix runs; {len(transfers)} transfers, "
        f"{report['transfer_env_steps']:,} env steps, {outrun} stopped by a race; continual run "
        f"{report['continual_env_steps'] or 0:,} env steps, end to end {report['end_to_end_env_steps'] or 0:,}); "
        f"wrote {path}"
    )
    return report


# --------------------------------------------------------------------------- side by side with another commit

HARD_TASKS = ("pick-place-v3", "door-open-v3", "peg-insert-side-v3", "push-v3", "drawer-open-v3")
AGAINST_TRAIN_STEPS, AGAINST_RAW_STEPS = 20_000, 10_000  # ppo=mt10: two 10,000-step rollouts and updates
ENVPOOL_CHECK = PROJECT_ROOT / "tools" / "envpool_check.py"


def envpool_rate(python: str, task: str, steps: int) -> dict[str, Any]:
    """EnvPool's native Meta-World raw stepping rate (4 envs, one thread, partially_observable=False),
    measured by `python` (a virtualenv with envpool) running tools/envpool_check.py --rate-only."""
    cmd = [python, str(ENVPOOL_CHECK), "--rate-only", "--tasks", task, "--steps", str(steps)]
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=PROJECT_ROOT)
    if done.returncode != 0:
        raise RuntimeError(f"EnvPool's rate of {task} failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


@contextlib.contextmanager
def worktree(ref: str) -> Any:
    """A detached git worktree of `ref`, removed afterwards."""
    with tempfile.TemporaryDirectory(prefix="sb-bench-ref-") as tmp:
        path = Path(tmp) / "tree"
        subprocess.run(["git", "worktree", "add", "--detach", str(path), ref], cwd=PROJECT_ROOT, check=True)
        try:
            yield path
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(path)], cwd=PROJECT_ROOT, check=False)


def _side_by_side(task: str, preset: str, trees: dict[str, Path], steps: int, raw_steps: int, first: int) -> dict:
    """One task's measurements: raw stepping and training by both trees (alternating which goes first),
    plain SB3 at the preset's settings on the stock code."""
    order = list(trees) if first % 2 == 0 else list(trees)[::-1]
    result: dict[str, Any] = {"order": order}
    for kind, n in (("raw", raw_steps), ("train", steps)):
        for name in order:
            result[f"{kind}_{name}"] = measure(kind, task, n, preset=preset, root=trees[name])
    result["sb3"] = measure("sb3", task, steps, preset=preset)
    return result


def against_ratios(entry: dict[str, Any]) -> dict[str, float]:
    """The ratios of one task's side-by-side measurements."""
    rate = {k: v["steps_per_s"] for k, v in entry.items() if isinstance(v, dict) and "steps_per_s" in v}
    return {
        "train_after_over_before": rate["train_after"] / rate["train_before"],
        "train_cpu_after_over_before": entry["train_after"]["steps_per_cpu_s"]
        / entry["train_before"]["steps_per_cpu_s"],
        "raw_after_over_before": rate["raw_after"] / rate["raw_before"],
        "train_after_over_envpool": rate["train_after"] / rate["envpool"],
        "train_before_over_envpool": rate["train_before"] / rate["envpool"],
        "train_after_over_sb3": rate["train_after"] / rate["sb3"],
        "train_before_over_sb3": rate["train_before"] / rate["sb3"],
        "peak_mib_after": entry["train_after"]["maxrss_mib"],
        "peak_mib_before": entry["train_before"]["maxrss_mib"],
    }


def _geomean(values: list[float]) -> float:
    import math

    return math.exp(sum(math.log(v) for v in values) / len(values)) if values else float("nan")


def run_against(
    ref: str, tasks: list[str], preset: str, default_tasks: list[str], envpool_python: str, out: Path, steps: int
) -> dict[str, Any]:
    """This tree against commit `ref`, side by side in one run: per task raw stepping and training by both,
    plain SB3 at identical settings and EnvPool's raw stepping; the ratios; JSON to `out` (against.json)."""
    load_start, t0 = os.getloadavg(), time.perf_counter()
    plan = [(task, preset) for task in tasks] + [(task, "default") for task in default_tasks]
    results: dict[str, Any] = {}
    with worktree(ref) as other:
        trees = {"after": PROJECT_ROOT, "before": other}
        for i, (task, p) in enumerate(plan):
            entry = _side_by_side(task, p, trees, steps, AGAINST_RAW_STEPS, i)
            entry["envpool"] = envpool_rate(envpool_python, task, AGAINST_RAW_STEPS)
            entry["ratios"] = against_ratios(entry)
            results[f"{task} ppo={p}"] = entry
            print(_against_row(f"{task} ppo={p}", entry), flush=True)
    hard = [results[f"{t} ppo={preset}"]["ratios"]["train_after_over_before"] for t in tasks if t in HARD_TASKS]
    others = [results[f"{t} ppo={preset}"]["ratios"]["train_after_over_before"] for t in tasks if t not in HARD_TASKS]
    summary = {"hard_geomean": _geomean(hard), "hard_min": min(hard, default=float("nan"))}
    summary["others_min"] = min(others, default=float("nan"))
    report = {
        "schema": 1,
        "machine": machine_info(),
        "ref": ref,
        "head": subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=PROJECT_ROOT
        ).stdout.strip(),
        "settings": {
            "preset": preset,
            "tasks": tasks,
            "default_tasks": default_tasks,
            "train_steps": steps,
            "raw_steps": AGAINST_RAW_STEPS,
            "envpool_python": envpool_python,
        },
        "load_avg": {"start": list(load_start), "end": list(os.getloadavg())},
        "bench_wall_s": time.perf_counter() - t0,
        "results": results,
        "summary": summary,
    }
    path = out.with_name("against.json")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=2) + "\n")
    print(
        f"training after/before on {', '.join(t for t in tasks if t in HARD_TASKS)}: geometric mean "
        f"{summary['hard_geomean']:.2f}, lowest {summary['hard_min']:.2f}; the other tasks' lowest "
        f"{summary['others_min']:.2f}; wrote {path}"
    )
    return report


def _against_row(name: str, entry: dict[str, Any]) -> str:
    r, rate = (
        entry["ratios"],
        {k: v["steps_per_s"] for k, v in entry.items() if isinstance(v, dict) and "steps_per_s" in v},
    )
    return (
        f"{name:<32} train {rate['train_before']:>6,.0f} -> {rate['train_after']:>6,.0f}"
        f" ({r['train_after_over_before']:.2f}x; per CPU s {r['train_cpu_after_over_before']:.2f}x)"
        f"  raw {rate['raw_before']:>6,.0f} -> {rate['raw_after']:>6,.0f} ({r['raw_after_over_before']:.2f}x)"
        f"  SB3 {rate['sb3']:>6,.0f}  EnvPool {rate['envpool']:>6,.0f}  train/EnvPool "
        f"{r['train_before_over_envpool']:.2f} -> {r['train_after_over_envpool']:.2f}"
        f"  peak {r['peak_mib_before']:.0f} / {r['peak_mib_after']:.0f} MiB"
    )


# --------------------------------------------------------------------------- command line


def run_presets(presets: list[str], tasks: list[str], steps: int, rounds: int, out: Path) -> dict[str, Any]:
    """The `train` rate of each PPO preset on each task, measured side by side: `rounds` rounds, the
    presets' order reversed every other round, each measurement a fresh subprocess; every preset's
    rate as a ratio to the first preset's in the same round (paired), then their geometric mean."""
    import numpy as np

    rates: dict[str, dict[str, list[float]]] = {p: {t: [] for t in tasks} for p in presets}
    for i in range(rounds):
        for task in tasks:
            for preset in presets if i % 2 == 0 else presets[::-1]:
                r = measure("train", task, steps, seed=i, preset=preset)["steps_per_s"]
                rates[preset][task].append(r)
                print(f"round {i} {task} {preset}: {r:,.0f} env steps/s", flush=True)
    base = presets[0]
    rows = {}
    for preset in presets:
        for task in tasks:
            paired = np.array(rates[preset][task]) / np.array(rates[base][task])
            rows[f"{preset} {task}"] = {
                "preset": preset,
                "task": task,
                "rates": rates[preset][task],
                "ratio_to_first": float(np.exp(np.log(paired).mean())),
            }
            ratio = rows[f"{preset} {task}"]["ratio_to_first"]
            print(f"| {preset} | {task} | {np.mean(rates[preset][task]):,.0f} | {ratio:.2f} |")
    result = {
        "presets": presets,
        "tasks": tasks,
        "steps": steps,
        "rounds": rounds,
        "rows": rows,
        "machine": machine_info(),
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(f"wrote {out}")
    return result


def run_lean(task: str, steps: int, pairs: int, out: Path) -> dict[str, Any]:
    """LeanPPO against plain SB3 PPO, both on the fast env with no callbacks: `pairs` rounds, alternating
    which goes first, each in a fresh subprocess; the ratio of each round's rates and their geometric mean."""
    import numpy as np

    rounds = []
    for i in range(pairs):
        order = ("lean_fast", "sb3_fast") if i % 2 == 0 else ("sb3_fast", "lean_fast")
        got = {kind: measure(kind, task, steps, seed=i) for kind in order}
        ratio = got["lean_fast"]["steps_per_s"] / got["sb3_fast"]["steps_per_s"]
        rounds.append(
            {
                "lean_steps_per_s": got["lean_fast"]["steps_per_s"],
                "sb3_steps_per_s": got["sb3_fast"]["steps_per_s"],
                "ratio": ratio,
                "first": order[0],
            }
        )
        print(
            f"round {i}: LeanPPO {rounds[-1]['lean_steps_per_s']:,.0f}  SB3 {rounds[-1]['sb3_steps_per_s']:,.0f} "
            f"env steps/s  ratio {ratio:.3f}",
            flush=True,
        )
    ratios_ = np.array([r["ratio"] for r in rounds])
    result = {
        "task": task,
        "steps": steps,
        "rounds": rounds,
        "geomean_ratio": float(np.exp(np.log(ratios_).mean())),
        "min_ratio": float(ratios_.min()),
        "max_ratio": float(ratios_.max()),
        "machine": machine_info(),
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(
        f"LeanPPO / SB3 PPO on the fast env: geometric mean {result['geomean_ratio']:.3f} "
        f"(range {result['min_ratio']:.3f}-{result['max_ratio']:.3f}, {pairs} paired rounds); wrote {out}"
    )
    return result


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=list(DEFAULT_TASKS), help="Meta-World tasks to measure")
    parser.add_argument("--steps", type=int, help=f"env steps per training measurement (default {TRAIN_STEPS:,})")
    parser.add_argument("--raw-steps", type=int, help=f"env steps per raw-stepping measurement (default {RAW_STEPS:,})")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="JSON path (a timestamped copy goes beside it)")
    parser.add_argument("--quick", action="store_true", help=f"smoke test: {QUICK_STEPS:,} steps per measurement")
    parser.add_argument("--profile", metavar="TASK", help="profile a short train_run of TASK instead")
    parser.add_argument("--demo", nargs="*", metavar="OVERRIDE", help="time the demo from an empty store instead")
    parser.add_argument(
        "--lean", type=int, metavar="N", help="LeanPPO against SB3 PPO on the fast env, N paired rounds"
    )
    parser.add_argument("--presets", nargs="+", metavar="PPO", help="the train rate of these conf/ppo presets, paired")
    parser.add_argument("--rounds", type=int, default=2, help="rounds of --presets")
    parser.add_argument("--ppo", default="default", help="the conf/ppo preset of --profile and --against")
    parser.add_argument("--against", metavar="REF", help="side by side with commit REF (a git worktree), in one run")
    parser.add_argument("--envpool-python", default="/tmp/envpool-venv/bin/python", help="a python with envpool")
    parser.add_argument("--default-tasks", nargs="*", default=[], help="--against: these tasks on ppo=default too")
    parser.add_argument("--worker", nargs=3, metavar=("KIND", "TASK", "N"), help=argparse.SUPPRESS)
    parser.add_argument("--seed", type=int, default=0, help=argparse.SUPPRESS)
    parser.add_argument("--wait-go", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--store", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        kind, task, n = args.worker
        run_worker(kind, task, int(n), args.seed, args.wait_go, args.store, args.ppo)
        return
    if args.demo is not None:
        run_demo(args.out.resolve(), args.demo)
        return
    if args.against:
        steps = args.steps or AGAINST_TRAIN_STEPS
        run_against(args.against, args.tasks, args.ppo, args.default_tasks, args.envpool_python, args.out, steps)
        return
    if args.presets:
        out = args.out.resolve().with_name("presets.json")
        run_presets(args.presets, args.tasks, args.steps or TRAIN_STEPS, args.rounds, out)
        return
    if args.lean:
        run_lean(args.tasks[0], args.steps or TRAIN_STEPS, args.lean, args.out.resolve().with_name("lean.json"))
        return
    if args.profile:
        run_profile(args.profile, args.steps or (QUICK_STEPS if args.quick else PROFILE_STEPS), args.ppo)
        return
    steps = args.steps or (QUICK_STEPS if args.quick else TRAIN_STEPS)
    raw_steps = args.raw_steps or (QUICK_STEPS if args.quick else RAW_STEPS)
    run_bench(args.tasks, steps, raw_steps, args.out.resolve(), args.quick)


if __name__ == "__main__":
    main()
