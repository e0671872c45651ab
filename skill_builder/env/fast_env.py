"""Exact fast paths for Meta-World's observation and SB3's DummyVecEnv: the same numbers, less Python.

Profiling a training run (`python tools/bench.py --profile reach-v3`) shows two thirds of
the time in env stepping, and a third of that outside MuJoCo, in Python that recomputes or
copies what is already at hand:

- `Rotation.from_matrix(xmat).as_quat()` (scipy >= 1.15) checks every matrix through its
  array-API layer with `np.linalg.det` and `np.isclose` before converting it: about 70 us per
  step in the 22 tasks that report an object's orientation that way. MuJoCo's `xmat` is
  orthogonal to within 1e-15, so the check decides nothing; here it is done on plain floats
  with a margin, and only a matrix it cannot clear goes through scipy's full path. The
  conversion itself is scipy's own (`_rotation_cy.from_matrix(..., assume_valid=True)`, what the
  full path runs after its check), so the quaternion has the same bits.
- `SawyerXYZEnv._get_curr_obs_combined_no_goal` interleaves positions and quaternions with
  `np.split` / `np.hstack` (copies only); here by slicing into one array.
- `SawyerXYZEnv.touching_object` (the grasp check of 15 tasks' rewards) walks every MuJoCo
  contact in Python, twice; here the contacts' geom ids come out as arrays and only the matching
  forces are summed, in the same order.
- `MujocoEnv._initialize_simulation` compiles the task's XML on every env built (about 0.15 s,
  most of an env's construction); here each XML file is compiled once per process and every env
  gets its own copy of the compiled model (`mj_copyModel`: the same model, field for field, and
  changes an env makes to its copy stay in that copy).
- `DummyVecEnv.step_wait` deep-copies the info dicts and the observation buffer on every step;
  the info dicts are fresh objects each step (the env builds them), so a copy of each dict holds
  the same values, and the observation buffer is one array, copied with `np.copy`.

`enable()` switches the first four on for every Meta-World env, with the step, observation and reward
helpers of `fast_step` (the action's clip and mocap write, ids instead of names, the norm and
`reward_utils.tolerance` on floats); they are module and class attributes, and `disable()` restores the
originals (`tools/bench.py` measures plain SB3 on the stock code that way). `ShallowInfoDummyVecEnv` is
the fifth, and `batched.BatchedMetaWorldVecEnv` (its subclass) steps all envs in one call.
`tests/test_fast_env.py` and `tests/test_batched_env.py` check that observations, rewards, infos and
whole training runs are bit-identical with and without them.
"""

from __future__ import annotations

import copy
import functools
import os
import sys
from typing import Any

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation
from stable_baselines3.common.vec_env import DummyVecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn
from stable_baselines3.common.vec_env.util import dict_to_obs

# scipy's own conversion of a valid rotation matrix (private module; the fast path is off if absent)
try:
    from scipy.spatial.transform import _rotation_cy
except ImportError:  # pragma: no cover - another scipy layout
    _rotation_cy = None

# scipy accepts a matrix as orthogonal when every entry of M M^T is within 1e-12 (absolute) of the
# identity's; the fast path takes only matrices within half of that, so no rounding difference in
# computing M M^T can make the two decisions differ.
_ORTHOGONAL_MARGIN = 0.5e-12

# "wanted": whether envs built from now on get the fast paths (`disable()` turns it off)
_state: dict[str, Any] = {"enabled": False, "wanted": True, "originals": {}}


@functools.cache
def scipy_conversion_usable() -> bool:
    """Whether scipy's private conversion is there, takes `assume_valid` and gives the bits of
    `Rotation.from_matrix(m).as_quat()` (checked once, on random rotations): another scipy
    layout leaves the quaternion on scipy's public path."""
    if _rotation_cy is None:
        return False
    try:
        samples = Rotation.random(64, random_state=0).as_matrix()
        return all(
            np.array_equal(
                _rotation_cy.from_matrix(np.ascontiguousarray(m), assume_valid=True), Rotation.from_matrix(m).as_quat()
            )
            for m in samples
        )
    except Exception:  # any failure means: do not use it
        return False


def quat_from_matrix(matrix: np.ndarray) -> np.ndarray:
    """`Rotation.from_matrix(matrix).as_quat()` for one 3x3 matrix, bit for bit."""
    if scipy_conversion_usable() and _clearly_a_rotation(matrix):
        return _rotation_cy.from_matrix(np.ascontiguousarray(matrix, dtype=np.float64), assume_valid=True)
    return _SCIPY_ROTATION.from_matrix(matrix).as_quat()


def _clearly_a_rotation(matrix: np.ndarray) -> bool:
    """Whether M is orthogonal with determinant +1 by a margin no rounding can cross."""
    if matrix.shape != (3, 3):
        return False
    rows = matrix.tolist()
    for r in range(3):
        for s in range(r, 3):
            dot = rows[r][0] * rows[s][0] + rows[r][1] * rows[s][1] + rows[r][2] * rows[s][2]
            if not abs(dot - (1.0 if r == s else 0.0)) <= _ORTHOGONAL_MARGIN:
                return False  # NaN fails here too
    (a, b, c), (d, e, f), (g, h, i) = rows
    # orthogonal, so the determinant is +1 or -1 to within 1e-11: its sign is certain
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) > 0.5


class _Quaternion:
    """What `Rotation.from_matrix(m)` returns in a Meta-World env module: `as_quat()` is the fast
    path; anything else a future Meta-World asks of it goes to a real scipy Rotation."""

    __slots__ = ("_matrix",)

    def __init__(self, matrix: np.ndarray) -> None:
        self._matrix = np.asarray(matrix)

    def as_quat(self, canonical: bool = False, *, scalar_first: bool = False) -> np.ndarray:
        if canonical or scalar_first:
            return _SCIPY_ROTATION.from_matrix(self._matrix).as_quat(canonical, scalar_first=scalar_first)
        return quat_from_matrix(self._matrix)

    def __getattr__(self, name: str) -> Any:
        return getattr(_SCIPY_ROTATION.from_matrix(self._matrix), name)


class FastRotation(Rotation):
    """scipy's Rotation, except that `from_matrix` of one 3x3 matrix defers to the fast path."""

    @staticmethod
    def from_matrix(matrix: Any, *, assume_valid: bool = False) -> Any:  # type: ignore[override]
        array = np.asarray(matrix)
        if array.shape != (3, 3) or assume_valid:
            return _SCIPY_ROTATION.from_matrix(matrix, assume_valid=assume_valid)
        return _Quaternion(array)


_SCIPY_ROTATION = Rotation


@functools.cache
def _compiled(path: str, mtime_ns: int) -> mujoco.MjModel:
    """The model compiled from the XML file at `path` (as it was at `mtime_ns`); never handed out."""
    return mujoco.MjModel.from_xml_path(path)


def _initialize_simulation(self: Any) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """gymnasium's MujocoEnv._initialize_simulation with a copy of the once-compiled model of the XML file."""
    model = copy.copy(_compiled(self.fullpath, os.stat(self.fullpath).st_mtime_ns))
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, self.height)
    return model, mujoco.MjData(model)


@functools.cache
def _env_modules() -> tuple[Any, ...]:
    """Meta-World's env modules that import scipy's Rotation (looked up once: a walk of sys.modules)."""
    import metaworld.envs  # noqa: F401  (loads every env module)

    return tuple(
        module
        for name, module in list(sys.modules.items())
        if name.startswith("metaworld.") and getattr(module, "Rotation", None) in (_SCIPY_ROTATION, FastRotation)
    )


@functools.cache
def _numpy_users() -> tuple[Any, ...]:
    """Meta-World's env, base env and reward modules, which call numpy as `np` (their norms)."""
    import metaworld.envs  # noqa: F401  (loads every env module)

    names = ("metaworld.envs.", "metaworld.sawyer_xyz_env", "metaworld.utils.reward_utils")
    return tuple(
        module
        for name, module in list(sys.modules.items())
        if name.startswith(names) and getattr(module, "np", None) is not None
    )


def install() -> None:
    """Switch the fast paths on unless `disable()` asked for the stock code (every env calls it)."""
    if _state["wanted"]:
        enable()


def _patches() -> dict[str, Any]:
    """SawyerXYZEnv's attributes the fast paths replace, and what replaces them."""
    from skill_builder.env import fast_step

    return {
        "_get_curr_obs_combined_no_goal": fast_step.combined_obs_no_goal,
        "_get_obs": fast_step.get_obs,
        "touching_object": fast_step.touching_object,
        "step": fast_step.step,
        "set_xyz_action": fast_step.set_xyz_action,
        "_set_pos_site": fast_step.set_pos_site,
        "tcp_center": property(fast_step.tcp_center),
        "get_body_com": fast_step.get_body_com,  # inherited from gymnasium's MujocoEnv
        "_initialize_simulation": _initialize_simulation,  # inherited too: it only compiles the XML
    }


def enable() -> None:
    """Switch Meta-World's observation, step and reward helpers onto the exact fast paths (idempotent)."""
    _state["wanted"] = True
    if _state["enabled"]:
        return
    from metaworld.sawyer_xyz_env import SawyerXYZEnv
    from metaworld.utils import reward_utils

    from skill_builder.env import fast_step

    originals = _state["originals"]
    originals["class"] = {}
    for name, value in _patches().items():
        original = SawyerXYZEnv.__dict__.get(name)
        if name in ("get_body_com", "_initialize_simulation") and original is not None:
            continue  # Meta-World defines its own: leave it
        originals["class"][name] = original
        setattr(SawyerXYZEnv, name, value)
    originals["touching"] = originals["class"]["touching_object"]
    originals["tolerance"] = reward_utils.tolerance
    reward_utils.tolerance = fast_step.make_tolerance(reward_utils.tolerance)
    originals["modules"] = _env_modules()
    if scipy_conversion_usable():
        for module in originals["modules"]:
            module.Rotation = FastRotation
    stand_in = fast_step.numpy_with_fast_norm(fast_step.make_norm(np.linalg.norm))
    for module in _numpy_users():
        module.np = stand_in
    _state["enabled"] = True


def disable() -> None:
    """Restore Meta-World's own code, also for envs built later."""
    _state["wanted"] = False
    if not _state["enabled"]:
        return
    from metaworld.sawyer_xyz_env import SawyerXYZEnv
    from metaworld.utils import reward_utils

    originals = _state["originals"]
    for name, original in originals["class"].items():
        if original is None:
            delattr(SawyerXYZEnv, name)
        else:
            setattr(SawyerXYZEnv, name, original)
    reward_utils.tolerance = originals["tolerance"]
    for module in originals["modules"]:
        module.Rotation = _SCIPY_ROTATION
    for module in _numpy_users():
        module.np = np
    _state["enabled"] = False


def enabled() -> bool:
    """Whether the fast paths are on (or will be, for the next env built)."""
    return bool(_state["wanted"])


class ShallowInfoDummyVecEnv(DummyVecEnv):
    """DummyVecEnv whose step returns a copy of each info dict and of the observation array
    instead of deep copies: the same values (each step's info dicts are new objects)."""

    def step_wait(self) -> VecEnvStepReturn:
        for env_idx in range(self.num_envs):
            obs, self.buf_rews[env_idx], terminated, truncated, info = self.envs[env_idx].step(self.actions[env_idx])
            self.buf_infos[env_idx] = info
            self.buf_dones[env_idx] = terminated or truncated
            info["TimeLimit.truncated"] = truncated and not terminated
            if self.buf_dones[env_idx]:
                info["terminal_observation"] = obs
                obs, self.reset_infos[env_idx] = self.envs[env_idx].reset()
            self._save_obs(env_idx, obs)
        infos = [dict(info) for info in self.buf_infos]
        return self._obs_from_buf(), np.copy(self.buf_rews), np.copy(self.buf_dones), infos

    def _obs_from_buf(self) -> Any:
        if self.keys == [None]:
            return np.copy(self.buf_obs[None])
        return dict_to_obs(self.observation_space, {k: np.copy(v) for k, v in self.buf_obs.items()})
