"""The package's import graph follows the pipeline: no cycle, no import up the layers."""

from __future__ import annotations

import importlib.util

from .conftest import ROOT


def test_no_import_cycle_and_no_upward_import(capsys) -> None:
    spec = importlib.util.spec_from_file_location("module_graph", ROOT / "tools" / "module_graph.py")
    graph = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(graph)
    assert graph.main([]) == 0, capsys.readouterr().out
    assert graph.LAYERS[-1] == "__main__" and set(graph.graph()) >= {"skill_builder.learn.progress"}
