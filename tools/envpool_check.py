"""Is EnvPool's native Meta-World v3 the same task as Meta-World's? Measured per MT10 task.

EnvPool is not a project dependency; run this in a venv of its own:

    python -m venv /tmp/envpool && /tmp/envpool/bin/pip install envpool==1.2.5 metaworld==3.1.1 mujoco==3.3.0
    /tmp/envpool/bin/python tools/envpool_check.py [--episodes 10] [--resets 200] [--steps 4000]
    /tmp/envpool/bin/python tools/envpool_check.py --rate-only [--steps 4000]   # EnvPool alone, JSON lines

Per task, side by side on one machine: the observation's size and the goal's place in it (EnvPool
zeroes the goal unless `partially_observable=False`, which is set here); how many distinct goals
`--resets` resets give (Meta-World: the task's 50 variations, sampled as the project samples
them; EnvPool: its own draw); Meta-World's scripted expert policy run in both for `--episodes`
episodes (success as each env reports it, in `info["success"]`, and the mean return: the same
policy succeeding in both means the same observation layout and success test); and env steps per
second with random actions, 4 envs on one thread. Prints a markdown table.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

# the MT10 names from the package (skill_builder.env.tasks imports none of its dependencies)
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from skill_builder.env.tasks import MT10


def envpool_id(task: str) -> str:
    """reach-v3 -> MetaWorld/Reach-v3 (EnvPool's names)."""
    return "MetaWorld/" + "".join(p.capitalize() for p in task[: -len("-v3")].split("-")) + "-v3"


POLICY_NAMES = {"peg-insert-side-v3": "SawyerPegInsertionSideV3Policy"}  # the one name that does not follow


def expert(task: str):
    """Meta-World's scripted expert policy of `task`."""
    import metaworld.policies as policies

    name = "Sawyer" + "".join(p.capitalize() for p in task[: -len("-v3")].split("-")) + "V3Policy"
    return getattr(policies, POLICY_NAMES.get(task, name))()


class MetaWorldTask:
    """Stock Meta-World: the task's 50 goal variations (MT1), one drawn at each reset."""

    def __init__(self, task: str, seed: int = 0) -> None:
        import metaworld

        self.mt1 = metaworld.MT1(task, seed=seed)
        self.env = self.mt1.train_classes[task]()
        self.rng = np.random.default_rng(seed)
        self.seed = seed

    def reset(self) -> np.ndarray:
        self.env.set_task(self.mt1.train_tasks[self.rng.integers(len(self.mt1.train_tasks))])
        self.seed += 1
        return self.env.reset(seed=self.seed)[0]

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, dict]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, float(reward), bool(terminated or truncated), info


class EnvPoolTask:
    """EnvPool's native Meta-World v3, one env, the goal in the observation."""

    def __init__(self, task: str, seed: int = 0, num_envs: int = 1) -> None:
        import envpool

        self.env = envpool.make_gymnasium(
            envpool_id(task), num_envs=num_envs, seed=seed, num_threads=1, partially_observable=False
        )

    def reset(self) -> np.ndarray:
        return self.env.reset()[0][0]

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, dict]:
        obs, reward, terminated, truncated, info = self.env.step(action[None].astype(np.float32))
        return obs[0], float(reward[0]), bool(terminated[0] or truncated[0]), {"success": float(info["success"][0])}


def goals(env, resets: int) -> int:
    """Distinct goals (obs[36:39], rounded to 0.1 mm) over `resets` resets."""
    return len({tuple(np.round(env.reset()[36:39], 4)) for _ in range(resets)})


def expert_episodes(env, task: str, episodes: int, horizon: int = 500) -> tuple[float, float]:
    """(success rate, mean return) of the scripted expert: success if any step reports it."""
    policy, wins, returns = expert(task), 0, []
    for _ in range(episodes):
        obs, total, success = env.reset(), 0.0, False
        for _ in range(horizon):
            obs, reward, done, info = env.step(np.clip(policy.get_action(obs), -1, 1))
            total += reward
            success = success or info.get("success", 0.0) > 0
            if done:
                break
        wins += success
        returns.append(total)
    return wins / episodes, float(np.mean(returns))


def stepping_rate(task: str, steps: int, n_envs: int = 4) -> tuple[float, float]:
    """Env steps per second with random actions, `n_envs` envs on one thread: (Meta-World, EnvPool)."""
    rng = np.random.default_rng(0)
    stock = [MetaWorldTask(task, seed=k) for k in range(n_envs)]
    for env in stock:
        env.reset()
    start = time.perf_counter()
    for _ in range(steps // n_envs):
        for env in stock:
            if env.step(rng.uniform(-1, 1, 4))[2]:
                env.reset()
    mw = steps / (time.perf_counter() - start)
    pool = EnvPoolTask(task, num_envs=n_envs).env
    pool.reset()
    start = time.perf_counter()
    for _ in range(steps // n_envs):
        pool.step(rng.uniform(-1, 1, (n_envs, 4)).astype(np.float32))
    return mw, steps / (time.perf_counter() - start)


def envpool_rate(task: str, steps: int, n_envs: int = 4, seed: int = 0) -> float:
    """EnvPool's env steps per second with uniform random actions, `n_envs` envs on one thread (resets
    included: EnvPool resets a finished env inside its step), construction and the first reset excluded."""
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (steps // n_envs, n_envs, 4)).astype(np.float32)
    pool = EnvPoolTask(task, seed=seed, num_envs=n_envs).env
    pool.reset()
    start = time.perf_counter()
    for action in actions:
        pool.step(action)
    return actions.shape[0] * n_envs / (time.perf_counter() - start)


def print_rates(tasks: list[str], steps: int) -> None:
    """One JSON line per task: EnvPool's raw stepping rate (what tools/bench.py reads)."""
    import json

    import envpool

    for task in tasks:
        rate = envpool_rate(task, steps)
        line = {"task": task, "steps_per_s": rate, "n_envs": 4, "num_threads": 1, "envpool": envpool.__version__}
        print(json.dumps(line), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=MT10)
    parser.add_argument("--episodes", type=int, default=10, help="scripted-expert episodes per env")
    parser.add_argument("--resets", type=int, default=200, help="resets for counting distinct goals")
    parser.add_argument("--steps", type=int, default=4000, help="random-action env steps for the rate")
    parser.add_argument("--rate-only", action="store_true", help="EnvPool's rate alone, JSON lines")
    args = parser.parse_args()
    if args.rate_only:
        print_rates(args.tasks, args.steps)
        return
    print(
        "| task | obs size (MW / EP) | distinct goals in resets (MW / EP) | expert success (MW / EP) "
        "| expert return (MW / EP) | env steps/s (MW / EP) |"
    )
    print("|---|---:|---:|---:|---:|---:|")
    for task in args.tasks:
        mw, ep = MetaWorldTask(task), EnvPoolTask(task)
        sizes = (mw.reset().shape[0], ep.reset().shape[0])
        distinct = (goals(mw, args.resets), goals(ep, args.resets))
        (s_mw, r_mw), (s_ep, r_ep) = expert_episodes(mw, task, args.episodes), expert_episodes(ep, task, args.episodes)
        rate_mw, rate_ep = stepping_rate(task, args.steps)
        print(
            f"| {task} | {sizes[0]} / {sizes[1]} | {distinct[0]} / {distinct[1]} of {args.resets} "
            f"| {s_mw:.2f} / {s_ep:.2f} | {r_mw:,.0f} / {r_ep:,.0f} | {rate_mw:,.0f} / {rate_ep:,.0f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
