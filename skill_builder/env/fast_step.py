"""Exact fast paths of Meta-World's step and reward helpers: the same float operations, less Python.

A profile of pick-place-v3 under `ppo=mt10` (`python tools/bench.py --profile pick-place-v3 --ppo mt10`)
puts two thirds of a training run in env stepping and less than a third of that in MuJoCo. The rest is
Python around the numbers: name lookups (`data.body("hand")`, `data.site(...)`, `data.geom(...)`: a
string search and a new accessor object each), `np.clip` and `np.linalg.norm` through their dispatch
wrappers, `reward_utils.tolerance` computing on 0-d arrays with `np.where` and `np.logical_and`, and the
step's checks and decorators. Here:

- `step`: SawyerXYZEnv.step with the action's clip, mocap write, control write and the observation's
  clip through the same ufuncs (`clip`) called directly, the observation bounds and mocap quaternion
  made once;
- `tcp_center` and `get_body_com`: the same arrays from MuJoCo's `site_xpos` and `xpos` by id (ids
  looked up once per env; `get_body_com` still returns a view, as Meta-World relies on);
- `tolerance`: reward_utils.tolerance for a Python or numpy float `x` with the bounded sigmoids the
  rewards use, branching in Python instead of `np.where`, with every arithmetic step on the same types
  (numpy float64 where the original computes on numpy, so `**` and `np.exp` run the same code); any
  other input goes to the original.

`fast_env.enable()` installs them with its other fast paths; `tests/test_fast_env.py` and
`tests/test_batched_env.py` check that observations, rewards and infos keep their bits on every task.
"""

from __future__ import annotations

import functools
from typing import Any

import mujoco
import numpy as np

try:  # the ufunc np.clip dispatches to for float arrays with both bounds (numpy's _methods._clip)
    from numpy._core.umath import clip
except ImportError:  # pragma: no cover - numpy < 2
    from numpy.core.umath import clip

_MOCAP_QUAT = np.array([1, 0, 1, 0])  # what set_xyz_action writes (ints, cast on assignment)
_SIGMOID_SCALES = ("long_tail", "gaussian")


def _ids(env: Any) -> dict[str, int]:
    """The env's body, site and geom ids by name (its model never changes its names), made once."""
    ids = env.__dict__.get("_fast_ids")
    if ids is None or ids["model"] is not env.model:
        model = env.model
        ids = {"model": model}
        for kind, count in (("body", model.nbody), ("site", model.nsite), ("geom", model.ngeom)):
            lookup = getattr(model, kind)
            ids.update({f"{kind}:{lookup(i).name}": i for i in range(count)})
        env.__dict__["_fast_ids"] = ids
    return ids


def set_pos_site(self: Any, name: str, pos: np.ndarray) -> None:
    """SawyerXYZEnv._set_pos_site: the site's position written by id."""
    assert isinstance(pos, np.ndarray)
    assert pos.ndim == 1
    site = _ids(self).get("site:" + name)
    if site is None:
        self.data.site(name).xpos = pos[:3]  # MuJoCo's own error for an unknown name
    else:
        self.data.site_xpos[site] = pos[:3]


def combined_obs_no_goal(self: Any) -> np.ndarray:
    """SawyerXYZEnv._get_curr_obs_combined_no_goal: positions by id, slices for its split / hstack."""
    ids, xpos = _ids(self), self.data.xpos
    pos_hand = xpos[ids["body:hand"]]
    diff = xpos[ids["body:rightclaw"]] - xpos[ids["body:leftclaw"]]
    gap = np.sqrt(diff.dot(diff)) / 0.1  # np.linalg.norm's branch for a 1-D float64 array
    gripper_distance_apart = clip(gap, 0.0, 1.0)
    obj_pos = self._get_pos_objects()
    obj_quat = self._get_quat_objects()
    n_objects = len(obj_pos) // 3
    assert len(obj_pos) % 3 == 0 and len(obj_quat) % 4 == 0 and len(obj_quat) // 4 == n_objects
    obs = np.zeros(4 + self._obs_obj_max_len)
    obs[:3] = pos_hand
    obs[3] = gripper_distance_apart
    for k in range(n_objects):
        obs[4 + 7 * k : 7 + 7 * k] = obj_pos[3 * k : 3 * k + 3]
        obs[7 + 7 * k : 11 + 7 * k] = obj_quat[4 * k : 4 * k + 4]
    return obs


def get_obs(self: Any) -> np.ndarray:
    """SawyerXYZEnv._get_obs: the current frame, the previous one and the goal in one concatenate."""
    pos_goal = self._get_pos_goal()
    if self._partially_observable:
        pos_goal = np.zeros_like(pos_goal)
    curr_obs = self._get_curr_obs_combined_no_goal()
    obs = np.concatenate((curr_obs, self._prev_obs, pos_goal))
    self._prev_obs = curr_obs
    return obs


def touching_object(self: Any, object_geom_id: int) -> bool:
    """SawyerXYZEnv.touching_object: the pads' contact forces with the object, summed in contact
    order from 0 as there (the same float additions), over the contacts' ids as lists."""
    data = self.data
    if data.ncon == 0:
        return False  # both sums are 0
    ids = _ids(self)
    left_pad, right_pad = ids["geom:leftpad_geom"], ids["geom:rightpad_geom"]
    contacts = data.contact
    forces = data.efc_force
    left = right = 0
    rows = zip(contacts.geom1.tolist(), contacts.geom2.tolist(), contacts.efc_address.tolist(), strict=True)
    for g1, g2, address in rows:
        if g1 == object_geom_id or g2 == object_geom_id:
            if g1 == left_pad or g2 == left_pad:
                left = left + forces[address]
            if g1 == right_pad or g2 == right_pad:
                right = right + forces[address]
    return left > 0 and right > 0


def get_body_com(self: Any, body_name: str) -> np.ndarray:
    """MujocoEnv.get_body_com: the body's `xpos`, a view into MuJoCo's data as there."""
    body = _ids(self).get("body:" + body_name)
    if body is None:
        return self.data.body(body_name).xpos  # MuJoCo's own error for an unknown name
    return self.data.xpos[body]


def tcp_center(self: Any) -> np.ndarray:
    """SawyerXYZEnv.tcp_center: the mean of the two end-effector sites."""
    ids = _ids(self)
    xpos = self.data.site_xpos
    return (xpos[ids["site:rightEndEffector"]] + xpos[ids["site:leftEndEffector"]]) / 2.0


def _bounds(self: Any) -> tuple[np.ndarray, np.ndarray]:
    """The observation space's (low, high), read once per observation space (it is cached by
    Meta-World and only rebuilt when a task changes the observability)."""
    space = self.sawyer_observation_space
    cached = self.__dict__.get("_fast_bounds")
    if cached is None or cached[0] is not space:
        cached = (space, space.low, space.high)
        self.__dict__["_fast_bounds"] = cached
    return cached[1], cached[2]


def set_xyz_action(self: Any, action: np.ndarray) -> None:
    """SawyerXYZEnv.set_xyz_action through the clip ufunc itself."""
    action = clip(action, -1, 1)
    move_mocap(self, action * self.action_scale)


def move_mocap(self: Any, pos_delta: np.ndarray) -> None:
    """The rest of set_xyz_action: the mocap moved by `pos_delta`, within its bounds."""
    data = self.data
    new_mocap_pos = data.mocap_pos + pos_delta[None]
    new_mocap_pos[0, :] = clip(new_mocap_pos[0, :], self.mocap_low, self.mocap_high)
    data.mocap_pos = new_mocap_pos
    data.mocap_quat = _MOCAP_QUAT


def simulate(self: Any, gripper: Any) -> None:
    """MujocoEnv.do_simulation([gripper, -gripper], frame_skip) for a Sawyer env (two actuators)."""
    model, data = self.model, self.data
    if model.nu != 2:
        raise ValueError(f"Action dimension mismatch. Expected {(model.nu,)}, found (2,)")
    data.ctrl[:] = [gripper, -gripper]
    mujoco.mj_step(model, data, nstep=self.frame_skip)
    mujoco.mj_rnePostConstraint(model, data)


def physics(self: Any, action: np.ndarray, pos_delta: np.ndarray | None = None) -> None:
    """The first half of SawyerXYZEnv.step: the action into the mocap and controls, the simulation,
    the target sites back in place. `pos_delta`: set_xyz_action's mocap delta, if computed already."""
    if not self._set_task_called:
        raise RuntimeError("You must call env.set_task before using env." + "step")
    assert len(action) == 4, f"Actions should be size 4, got {len(action)}"
    if pos_delta is None:
        self.set_xyz_action(action[:3])
    else:
        move_mocap(self, pos_delta)
    if self.curr_path_length >= self.max_path_length:
        raise ValueError("You must reset the env manually once truncate==True")
    simulate(self, action[-1])
    self.curr_path_length += 1
    for site in self._target_site_config:
        self._set_pos_site(*site)


def finish(self: Any, action: np.ndarray) -> tuple[np.ndarray, Any, bool, bool, dict[str, Any]]:
    """The second half of SawyerXYZEnv.step: observation, reward and info after `physics`."""
    if self._did_see_sim_exception:
        assert self._last_stable_obs is not None
        return self._last_stable_obs, 0.0, False, False, _unstable_info()
    mujoco.mj_forward(self.model, self.data)
    low, high = _bounds(self)
    obs = clip(self._get_obs(), low, high, dtype=np.float64)
    self._last_stable_obs = obs
    reward, info = self.evaluate_state(obs, action)
    truncate = self.curr_path_length == self.max_path_length
    return np.array(obs, dtype=np.float64), reward, False, truncate, info


def step(self: Any, action: np.ndarray) -> tuple[np.ndarray, Any, bool, bool, dict[str, Any]]:
    """SawyerXYZEnv.step: the same operations without its decorator, checks and lookups."""
    physics(self, action)
    return finish(self, action)


def _unstable_info() -> dict[str, Any]:
    return {
        "success": False,
        "near_object": 0.0,
        "grasp_success": False,
        "grasp_reward": 0.0,
        "in_place_reward": 0.0,
        "obj_to_target": 0.0,
        "unscaled_reward": 0.0,
    }


def make_norm(original: Any) -> Any:
    """np.linalg.norm with a fast path for the 2-norm of a contiguous 1-D float64 array: numpy's own
    `sqrt(x.dot(x))` (the branch norm takes for it), without its dispatch and checks."""

    def norm(x: Any, ord: Any = None, axis: Any = None, keepdims: bool = False) -> Any:
        if (
            type(x) is np.ndarray
            and x.ndim == 1
            and x.dtype.type is np.float64
            and x.flags.c_contiguous
            and (ord is None or ord == 2)
            and axis is None
            and not keepdims
        ):
            return np.sqrt(x.dot(x))
        return original(x, ord, axis, keepdims)

    norm.__wrapped__ = original  # type: ignore[attr-defined]
    return norm


def numpy_with_fast_norm(norm: Any) -> Any:
    """A stand-in for the `np` module of Meta-World's env modules: numpy's namespace (its own objects,
    copied once), with a `linalg` whose `norm` is `norm`."""
    import types

    linalg = types.ModuleType("numpy.linalg")
    linalg.__dict__.update(np.linalg.__dict__)
    linalg.norm = norm
    stand_in = types.ModuleType("numpy")
    stand_in.__dict__.update(np.__dict__)
    stand_in.linalg = linalg
    return stand_in


@functools.cache
def _scale(sigmoid: str, value_at_1: float) -> np.float64:
    """The sigmoid's scale, computed by reward_utils' own expression (so with its bits)."""
    if sigmoid == "long_tail":
        return np.sqrt(1 / value_at_1 - 1)
    return np.sqrt(-2 * np.log(value_at_1))


def make_tolerance(original: Any) -> Any:
    """reward_utils.tolerance with a fast path for float `x` and the long-tail and gaussian sigmoids."""

    def tolerance(
        x: Any,
        bounds: tuple[float, float] = (0.0, 0.0),
        margin: Any = 0.0,
        sigmoid: str = "gaussian",
        value_at_margin: float = 0.1,
    ) -> Any:
        if (
            type(x) not in (float, np.float64)
            or type(margin) not in (float, np.float64, int)
            or sigmoid not in _SIGMOID_SCALES
            or not 0 < value_at_margin < 1
        ):
            return original(x, bounds, margin, sigmoid, value_at_margin)
        lower, upper = bounds
        if type(lower) not in (float, int) or type(upper) not in (float, int) or lower > upper or margin < 0:
            return original(x, bounds, margin, sigmoid, value_at_margin)
        if lower <= x <= upper:
            return 1.0
        if margin == 0:
            return 0.0
        # np.where(...) makes a float64 0-d array of the difference; dividing it gives a numpy float64
        d = np.float64(lower - x if x < lower else x - upper) / margin
        scaled = d * _scale(sigmoid, value_at_margin)
        if sigmoid == "long_tail":
            return float(1 / (scaled**2 + 1))
        return float(np.exp(-0.5 * scaled**2))

    tolerance.__wrapped__ = original  # type: ignore[attr-defined]
    return tolerance
