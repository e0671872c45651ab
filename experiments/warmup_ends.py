"""How far the value warm-up's bootstrap at episode ends moved before 868a8fd, on real skills.

Until then the warm-up took an episode's last observation from VecNormalize, normalised and
clipped under the base skill's frozen statistics, and unnormalised it again: a feature the base
task never varied (std ~1e-4) came back within about 1e-3 of the base's mean, whatever its value
on the target. This starts every off-diagonal transfer of a store's tasks (the clone, the
warm-up batch and the critic fit, as a transfer begins; nothing is trained or written) and, at
each truncated episode of the warm-up batch, compares the fitted critic's value of the raw last
observation (what the warm-up uses now) with its value of the clipped one (what it used):

    python experiments/warmup_ends.py [--store results/study_v2] [--seed 0] [--experiment study_v2]

Per edge: the episode ends, how many had a feature clipped, the mean |V(raw) - V(clipped)|, the
spread (std) of the critic's values over the batch, and their ratio. The critic is the one fitted
on the raw ends (the fit under the old inputs would have settled elsewhere): the numbers size the
error in the bootstrap's inputs, not the old fit's.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def _settings(store: Path, experiment: str) -> Any:
    from skill_builder.config import compose_config
    from skill_builder.learn.jobs import Settings

    return Settings.from_cfg(compose_config([f"experiment={experiment}", f"store={store}", "logger=disabled"]))


def edge_ends(settings: Any, base: str, target: str, seed: int) -> dict[str, float]:
    """Start the transfer base -> target, keeping the warm-up batch and the base's statistics."""
    from skill_builder.learn.jobs import base_skill_for, transfer_spec
    from skill_builder.rl import training, warmup

    seen: dict[str, Any] = {}
    collect = warmup.collect

    def keep(model: Any, venv: Any, n_steps: int) -> Any:
        rms = venv.obs_rms
        seen.update(mean=np.array(rms.mean), std=np.sqrt(np.array(rms.var) + venv.epsilon), clip=venv.clip_obs)
        seen["batch"] = collect(model, venv, n_steps)
        return seen["batch"]

    warmup.collect = keep
    try:
        with tempfile.TemporaryDirectory() as out:
            skill = base_skill_for(settings, base, seed)
            spec = transfer_spec(settings, base, target, seed, Path(out), skill, settings.library)
            model, venv, _, _ = training.clone_for_transfer(spec)
    finally:
        warmup.collect = collect
    batch = seen["batch"]
    raw = batch.final_obs[batch.dones]
    z = (raw - seen["mean"]) / seen["std"]
    clipped = seen["mean"] + np.clip(z, -seen["clip"], seen["clip"]) * seen["std"]
    with th.no_grad():
        value = model.policy.predict_values

        def v(obs: np.ndarray) -> np.ndarray:
            return value(th.as_tensor(venv.normalize_obs(obs), dtype=th.float32)).numpy().ravel()

        moved = np.abs(v(raw) - v(clipped))
        spread = float(np.std(v(batch.obs.reshape(-1, batch.obs.shape[-1]))))
    venv.close()
    return {
        "ends": len(raw),
        "clipped": int((np.abs(z) > seen["clip"]).any(axis=1).sum()),
        "moved": float(moved.mean()),
        "spread": spread,
        "share": float(moved.mean() / spread) if spread > 0 else float("nan"),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--store", type=Path, default=ROOT / "results" / "study_v2")
    parser.add_argument("--experiment", default="study_v2")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    settings = _settings(args.store.resolve(), args.experiment)
    print("| edge | episode ends | with a feature clipped | mean abs V(raw) - V(clipped) | std of V (batch) | ratio |")
    print("|---|---:|---:|---:|---:|---:|")
    shares = []
    for base in settings.tasks:
        for target in [t for t in settings.tasks if t != base]:
            e = edge_ends(settings, base, target, args.seed)
            shares.append(e["share"])
            row = f"{e['ends']} | {e['clipped']} | {e['moved']:.3f} | {e['spread']:.3f} | {e['share']:.2f}"
            print(f"| {base} -> {target} | {row} |")
    print(f"median ratio over {len(shares)} edges: {np.nanmedian(shares):.2f}")


if __name__ == "__main__":
    main()
