"""The package's import graph follows the pipeline: no cycle (between sub-packages or inside
one), no import up the layers."""

from __future__ import annotations

import importlib.util

from .conftest import ROOT

_spec = importlib.util.spec_from_file_location("module_graph", ROOT / "tools" / "module_graph.py")
graph = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(graph)


def test_no_import_cycle_and_no_upward_import(capsys) -> None:
    assert graph.main([]) == 0, capsys.readouterr().out
    assert graph.LAYERS[-1] == "__main__" and set(graph.graph()) >= {"skill_builder.learn.progress"}


def test_no_cycle_between_the_modules_of_a_sub_package(capsys) -> None:
    inside = graph.within(graph.graph())
    assert {"store", "rl", "plan", "learn", "analysis"} <= set(inside)
    assert sum(len(bs) for modules in inside.values() for bs in modules.values()) > 0  # inner imports are seen
    assert {name: graph.cycles(modules) for name, modules in inside.items() if graph.cycles(modules)} == {}
    graph.main([])
    assert "learn: no cycle" in capsys.readouterr().out


def test_a_cycle_inside_a_sub_package_fails_the_check(tmp_path, capsys) -> None:
    """Two modules of one sub-package importing each other (one import relative, one absolute)."""
    package = tmp_path / "skill_builder"
    (package / "learn").mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "learn" / "__init__.py").write_text("")
    (package / "learn" / "race.py").write_text("from . import jobs\n")
    (package / "learn" / "jobs.py").write_text("def f():\n    from skill_builder.learn.race import g\n")
    edges = graph.graph(package)
    assert edges["skill_builder.learn.race"] == {"skill_builder.learn.jobs"}
    assert graph.cycles(graph.within(edges)["learn"]) == [["skill_builder.learn.jobs", "skill_builder.learn.race"]]
    assert graph.main([], package) == 1
    assert "learn: cycles: learn.jobs <-> learn.race" in capsys.readouterr().out
