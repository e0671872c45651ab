"""The skill library: trained policies with their observation statistics, never overwritten.

A skill is a folder ``<library>/<skill id>/`` holding

- ``model.zip``: the SB3 PPO model (``PPO.load`` reads it as is),
- ``obs_rms.npz``: the observation normaliser's mean, var and count,
- ``meta.json``: task, base, seed, env steps, success rate, network shape, config hash, time,
  and checksums of the two files above.

Writes go to a temporary folder that is renamed into place, so a crash never leaves a
half-written skill that loads.
"""

from __future__ import annotations

import contextlib
import shutil
import tempfile
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from skill_builder.errors import UserError
from skill_builder.store.files import file_sha256, publish_dir, read_json, write_json


@dataclass(frozen=True)
class Skill:
    """A stored skill: its folder and its metadata."""

    path: Path
    meta: dict[str, Any]

    @property
    def id(self) -> str:
        return self.path.name

    @property
    def task(self) -> str:
        return self.meta["task"]


class SkillLibrary:
    """A folder of skills with save, get, list and find (loading a skill's model is
    `skill_builder.rl.skill_models`)."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    def save(self, model: Any, obs_rms: Any, meta: dict[str, Any]) -> Skill:
        """Store `model` (an SB3 PPO) and its observation statistics as a new skill."""
        self.root.mkdir(parents=True, exist_ok=True)
        stamp = time.strftime("%Y%m%d-%H%M%S")
        skill_id = f"{meta['task']}__from-{meta['base']}__s{meta['seed']}__{stamp}-{uuid.uuid4().hex[:6]}"
        tmp = Path(tempfile.mkdtemp(dir=self.root, prefix=f".{skill_id}."))
        try:
            model.save(tmp / "model.zip")
            np.savez(
                tmp / "obs_rms.npz",
                mean=np.asarray(obs_rms.mean),
                var=np.asarray(obs_rms.var),
                count=np.asarray(obs_rms.count),
            )
            full = {
                **meta,
                "id": skill_id,
                "created": time.time(),
                "policy_kwargs": policy_shape(model),
                "files": {f: file_sha256(tmp / f) for f in ("model.zip", "obs_rms.npz")},
                "kind": "skill",
            }
            write_json(tmp / "meta.json", full)
            publish_dir(tmp, self.root / skill_id)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return Skill(self.root / skill_id, read_json(self.root / skill_id / "meta.json"))

    def get(self, skill_id: str) -> Skill:
        """The skill with this id, its files checked against their checksums."""
        path = self.root / skill_id
        if not (path / "meta.json").exists():
            raise UserError(f"no skill '{skill_id}' in {self.root}")
        meta = read_json(path / "meta.json")
        problem = checksum_problem(path, meta)
        if problem is not None:
            raise UserError(f"corrupted skill {path}: {problem}")
        return Skill(path, meta)

    def copy_in(self, folder: Path, skill_id: str, meta: dict[str, Any] | None = None) -> Skill:
        """The skill in `folder` copied into this library under `skill_id` (an existing copy is
        kept), its meta.json replaced by `meta` when given; written aside, then renamed in."""
        target = self.root / skill_id
        if not target.exists():
            self.root.mkdir(parents=True, exist_ok=True)
            tmp = Path(tempfile.mkdtemp(dir=self.root, prefix=f".{skill_id}."))
            try:
                shutil.copytree(folder, tmp, dirs_exist_ok=True)
                if meta is not None:
                    write_json(tmp / "meta.json", meta)
                with contextlib.suppress(FileExistsError):  # another job copied it in first: the same files
                    publish_dir(tmp, target)
            finally:
                shutil.rmtree(tmp, ignore_errors=True)  # gone already once published
        return self.get(skill_id)

    def list(self) -> list[Skill]:
        """All complete skills, oldest first (unreadable ones are skipped)."""
        skills = []
        for meta_path in sorted(self.root.glob("*/meta.json")):
            if meta_path.parent.name.startswith("."):
                continue  # a skill being written (or one a killed process left half-written)
            try:
                skills.append(Skill(meta_path.parent, read_json(meta_path)))
            except UserError:
                continue
        return sorted(skills, key=lambda s: s.meta.get("created", 0.0))

    def find(self, task: str, base: str | None = None, seed: int | None = None) -> Skill | None:
        """The newest skill for `task` (optionally from `base`, with `seed`), preferring
        skills that reached the threshold."""
        matches = [
            s
            for s in self.list()
            if s.task == task
            and (base is None or s.meta.get("base") == base)
            and (seed is None or s.meta.get("seed") == seed)
        ]
        if not matches:
            return None
        matches.sort(key=lambda s: (s.meta.get("outcome") == "success", s.meta.get("created", 0)))
        return self.get(matches[-1].id)


def checksum_problem(folder: Path, meta: dict[str, Any]) -> str | None:
    """Which of a skill's files is missing or fails its checksum (None: all match)."""
    for name, digest in meta.get("files", {}).items():
        if not (folder / name).exists():
            return f"{name} is missing"
        if file_sha256(folder / name) != digest:
            return f"{name} does not match its checksum"
    return None


def policy_shape(model: Any) -> dict[str, Any]:
    """The network shape of an SB3 model, as a skill's meta.json records it."""
    kwargs = model.policy_kwargs
    arch = kwargs.get("net_arch")
    act = kwargs.get("activation_fn")
    return {
        "net_arch": {k: list(v) for k, v in arch.items()} if isinstance(arch, dict) else arch,
        "activation": getattr(act, "__name__", str(act)),
        "obs_dim": int(model.observation_space.shape[0]),
        "act_dim": int(model.action_space.shape[0]),
    }
