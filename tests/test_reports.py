"""Every committed study report is what today's code builds from the committed records."""

from __future__ import annotations

import importlib.util

import pytest

from .conftest import ROOT, cli_in_process

_spec = importlib.util.spec_from_file_location("reports", ROOT / "tools" / "reports.py")
reports = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(reports)


def _build_in_process(store: str, out) -> None:
    """reports.build (the study's `mode=report` command), run in this process: no interpreter start."""
    done = cli_in_process(*reports.report_args(store, out), cwd=reports.PROJECT_ROOT)
    assert done.returncode == 0, done.stderr


@pytest.mark.parametrize("store", list(reports.REPORTS))
def test_a_committed_report_rebuilds_identically(store: str, monkeypatch) -> None:
    monkeypatch.setattr(reports, "build", _build_in_process)
    assert reports.differences(store) == [], f"rebuild it: python tools/reports.py {store}"


def _tool(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_probe_ranks_bases_by_what_their_transfer_costs(tmp_path) -> None:
    """tools/probe_rank.py on a hand-made store: a probe that orders the bases as their costs do
    correlates 1 and picks the cheapest; one that orders them the other way correlates -1, and
    picking its best costs the ratio of the two costs over the cheapest."""
    import pandas as pd

    from skill_builder.store.layout import run_dir
    from skill_builder.store.records import RunRecord, write_record

    def record(base: str, task: str, cost: int, success: float) -> RunRecord:
        jumpstart = {"episodes": 8, "success_rate": success, "mean_return": 100 * success}
        return RunRecord(task, base, 0, "success", cost, cost, 0.9, jumpstart=jumpstart if base != "scratch" else None)

    runs = [record("scratch", t, 100_000, 0.0) for t in ("a-v3", "b-v3", "c-v3", "d-v3")]
    runs += [
        record("a-v3", "c-v3", 10_000, 0.9),
        record("b-v3", "c-v3", 40_000, 0.5),
        record("d-v3", "c-v3", 80_000, 0.1),
    ]
    runs += [record("a-v3", "d-v3", 10_000, 0.1), record("b-v3", "d-v3", 30_000, 0.9)]
    for r in runs:
        write_record(run_dir(tmp_path, r.base, r.task, r.seed), r, pd.DataFrame({"env_steps": [r.env_steps]}))
    rows = {r["target"]: r for r in _tool("probe_rank").target_rows(str(tmp_path))}
    assert set(rows) == {"c-v3", "d-v3"}
    assert rows["c-v3"]["spearman"] == pytest.approx(1.0) and rows["c-v3"]["top_is_cheapest"]
    assert rows["d-v3"]["spearman"] == pytest.approx(-1.0) and not rows["d-v3"]["top_is_cheapest"]
    assert rows["d-v3"]["regret"] == pytest.approx(2.0) and rows["d-v3"]["top_vs_scratch"] == pytest.approx(0.3)
