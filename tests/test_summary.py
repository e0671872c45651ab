"""The typed continual summary: every committed summary.json loads, and reading and writing it loses nothing."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from skill_builder.errors import UserError
from skill_builder.store.files import read_json, write_json
from skill_builder.store.summary import ContinualSummary, Phase, read_summary, write_summary

from .conftest import ROOT

COMMITTED = sorted(p for p in (ROOT / "results").rglob("summary.json") if "continual" in p.parts)


def kept(old: Any, new: Any, where: str = "") -> list[str]:
    """Where `new` drops or changes something of `old` (keys `new` adds are allowed)."""
    if isinstance(old, dict):
        if not isinstance(new, dict):
            return [f"{where}: a dict became {new!r}"]
        return [p for k, v in old.items() for p in (kept(v, new[k], f"{where}/{k}") if k in new else [f"{where}/{k}"])]
    if isinstance(old, list):
        if not isinstance(new, list) or len(new) != len(old):
            return [f"{where}: {old!r} became {new!r}"]
        return [p for i, (a, b) in enumerate(zip(old, new, strict=True)) for p in kept(a, b, f"{where}[{i}]")]
    return [] if type(old) is type(new) and old == new else [f"{where}: {old!r} became {new!r}"]


def test_the_committed_summaries_are_found() -> None:
    # every version of the file: with and without phases, cost_model, planner and the library
    assert len(COMMITTED) >= 77
    versions = {frozenset(read_json(p)) for p in COMMITTED}
    assert len(versions) >= 3 and any("phases" not in v for v in versions)


@pytest.mark.parametrize("path", COMMITTED, ids=lambda p: str(p.relative_to(ROOT / "results").parent))
def test_a_committed_summary_round_trips(path: Path, tmp_path: Path) -> None:
    d = read_json(path)
    summary = ContinualSummary.from_dict(d)
    assert kept(d, summary.to_dict()) == []
    assert ContinualSummary.from_dict(summary.to_dict()) == summary
    first = read_summary(path)
    assert first == summary and first.folder == path.parent
    again = read_summary(write_summary(tmp_path, first))
    assert again == first and again.to_dict() == first.to_dict()
    assert read_json(tmp_path / "summary.json") == first.to_dict()


def test_an_old_summary_gets_its_one_phase_and_the_paper_cost_model() -> None:
    old = next(p for p in COMMITTED if "phases" not in read_json(p))
    d, summary = read_json(old), read_summary(old)
    assert "cost_model" not in d and summary.cost_model == "paper" and summary.planner == "edmonds"
    (phase,) = summary.phases
    t = d["totals"]
    assert phase == Phase(
        phase=1,
        task_set=d["tasks"],
        tasks=d["order"],
        env_steps=t["env_steps"],
        attempts=t["attempts"],
        rejections=t["rejections"],
        predicted=t["predicted"],
        scratch=t["scratch"],
        curriculum=d["curriculum"],
        replans=d["replans"],
        wall_time=t["wall_time"],
        config=d["config"],
    )
    assert summary.totals.phases == 1 and summary.totals.library_tasks == 0


def test_unknown_keys_are_kept_at_every_level() -> None:
    attempt = {"base": "scratch", "outcome": "success", "env_steps": 10, "later": [1]}
    d = {
        "rule": "optimal",
        "seed": 0,
        "threshold": 0.9,
        "from_the_future": {"x": 1},
        "per_task": {"reach-v3": {"base": "scratch", "attempts": [attempt], "note": "kept"}},
        "totals": {"env_steps": 10, "energy": 3.5},
        "phases": [{"phase": 1, "tasks": ["reach-v3"], "gpu": "none"}],
    }
    out = ContinualSummary.from_dict(d).to_dict()
    assert kept(d, out) == []
    assert out["per_task"]["reach-v3"]["attempts"][0]["later"] == [1] and out["totals"]["energy"] == 3.5


@pytest.mark.parametrize(
    "content, says",
    [
        ("{not json", "corrupted file"),
        (json.dumps({"seed": 0, "threshold": 0.9}), "rule"),  # a required key missing
        (json.dumps({"rule": "optimal", "seed": 0, "threshold": 0.9, "per_task": []}), "corrupted file"),
        (json.dumps({"kind": "initial_library", "rule": "optimal", "seed": 0}), "not a continual run's summary"),
    ],
)
def test_a_bad_summary_is_a_one_line_error_naming_the_file(tmp_path: Path, content: str, says: str) -> None:
    path = tmp_path / "summary.json"
    path.write_text(content)
    with pytest.raises(UserError) as ex:
        read_summary(tmp_path)
    assert str(path) in str(ex.value) and says in str(ex.value) and "\n" not in str(ex.value)


def test_a_checksum_mismatch_is_an_error(tmp_path: Path) -> None:
    write_json(tmp_path / "summary.json", {"rule": "optimal", "seed": 0, "threshold": 0.9})
    body = json.loads((tmp_path / "summary.json").read_text())
    body["seed"] = 1
    (tmp_path / "summary.json").write_text(json.dumps(body))
    with pytest.raises(UserError, match="checksum mismatch"):
        read_summary(tmp_path / "summary.json")
