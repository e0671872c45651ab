"""A continual run resumed in a clone of the repository, which holds its records but not its skills."""

from __future__ import annotations

import shutil

from skill_builder.records import read_record

from .conftest import cli_in_process
from .test_continual import PAIR, _matrix, scratch_store  # noqa: F401  (a fixture)


def test_an_attempt_whose_skill_is_missing_runs_again(scratch_store, tmp_path) -> None:  # noqa: F811
    matrix = _matrix(
        tmp_path / "costs.csv",
        {
            "scratch": {"reach-v3": 1000, "drawer-close-v3": 2000},
            "reach-v3": {"drawer-close-v3": None},
            "drawer-close-v3": {"reach-v3": None},
        },
    )
    args = ("curriculum=scratch", *PAIR, f"matrix={matrix}", f"store={scratch_store}")
    assert cli_in_process(*args).returncode == 0
    root = scratch_store / "continual" / "scratch" / "seed0"
    first = read_record(root / "attempts" / "01_scratch__reach-v3")
    # a clone: the records are there, the skills (ignored by git) and the summary are not
    (root / "summary.json").unlink()
    shutil.rmtree(root / "skills")
    result = cli_in_process(*args)
    assert result.returncode == 0, result.stderr
    assert "is missing; running it again" in result.stdout + result.stderr
    aside = [p.name for p in (root / "attempts").iterdir() if ".replaced-" in p.name]
    assert len(aside) == 2 and all(name.startswith(("01_", "02_")) for name in aside)
    again = read_record(root / "attempts" / "01_scratch__reach-v3")
    assert again.env_steps == first.env_steps and (root / "skills" / again.skill / "meta.json").exists()
    assert (root / "summary.json").exists()
