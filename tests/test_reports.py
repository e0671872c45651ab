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
