"""A stored skill as a model: load it, or clone its actor into a fresh model for a transfer."""

from __future__ import annotations

from typing import Any

import numpy as np

from skill_builder.errors import UserError
from skill_builder.store.skills import Skill, SkillLibrary, policy_shape

# Parameter-name prefixes of the actor and the critic in SB3's ActorCriticPolicy.
ACTOR_PREFIXES = ("mlp_extractor.policy_net.", "action_net.", "log_std")
CRITIC_PREFIXES = ("mlp_extractor.value_net.", "value_net.")


def load_skill(library: SkillLibrary, skill: Skill | str, env: Any = None) -> tuple[Any, dict[str, np.ndarray]]:
    """The skill's PPO model (as saved) and its observation statistics, files checked."""
    from skill_builder.rl.checkpoint import kept_rng
    from skill_builder.rl.ppo import LeanPPO  # SB3's PPO, loaded without the torch._dynamo import

    skill = library.get(skill) if isinstance(skill, str) else library.get(skill.id)
    with kept_rng():  # a transfer's noise comes from its own seed, not from the base skill's
        model = LeanPPO.load(skill.path / "model.zip", env=env, device="cpu")
    with np.load(skill.path / "obs_rms.npz") as stats:
        obs_rms = {k: stats[k] for k in ("mean", "var", "count")}
    return model, obs_rms


def clone_into(library: SkillLibrary, skill: Skill, model: Any, obs_rms: Any, keep_critic: bool = False) -> None:
    """Copy the skill's actor (and optionally critic) weights and its observation statistics
    into a freshly built `model` and its normaliser's `obs_rms`.

    The fresh model keeps its own optimiser, step counter and (by default) value net, which is
    what a transfer needs. Raises UserError if the network shapes differ.
    """
    source, stats = load_skill(library, skill)
    if policy_shape(source) != policy_shape(model):
        raise UserError(
            f"skill {skill.id} has network {policy_shape(source)['net_arch']}, "
            f"this run uses {policy_shape(model)['net_arch']}; use the same ppo preset"
        )
    prefixes = ACTOR_PREFIXES + (CRITIC_PREFIXES if keep_critic else ())
    state = {k: v for k, v in source.policy.state_dict().items() if k.startswith(prefixes)}
    missing = model.policy.load_state_dict(state, strict=False)
    if missing.unexpected_keys:
        raise UserError(f"skill {skill.id} has unexpected parameters {missing.unexpected_keys}")
    obs_rms.mean = stats["mean"].astype(np.float64)
    obs_rms.var = stats["var"].astype(np.float64)
    obs_rms.count = float(stats["count"])
