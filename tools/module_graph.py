"""Print the package's import graph between modules and sub-packages, its cycles and the imports
that go up the pipeline's layers; exit 1 if there is either.

    python tools/module_graph.py            # the sub-package graph and any problem
    python tools/module_graph.py --modules  # every module-to-module import
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "skill_builder"
# Each layer may import only from the layers before it (and itself).
LAYERS = [
    "skill_builder",  # the package's __init__: its version, nothing else
    "errors",
    "config",
    "env",
    "store",
    "tracking",
    "rl",
    "plan",
    "learn",
    "analysis",
    "validate",
    "app",
    "__main__",
]


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path) -> set[str]:
    """The skill_builder modules `path` imports (at module level or inside functions)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("skill_builder"):
            for alias in node.names:
                sub = f"{node.module}.{alias.name}"
                out.add(sub if (PACKAGE.parent / sub.replace(".", "/")).with_suffix(".py").exists() else node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("skill_builder"))
    return out


def graph() -> dict[str, set[str]]:
    return {module_name(p): imports(p) - {module_name(p)} for p in sorted(PACKAGE.rglob("*.py"))}


def layer(module: str) -> str:
    return module.split(".")[1] if "." in module else module


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Every elementary cycle among modules (networkx's simple_cycles)."""
    import networkx as nx

    g = nx.DiGraph([(a, b) for a, bs in edges.items() for b in bs if b in edges])
    return [sorted(c) for c in nx.simple_cycles(g)]


def upward(edges: dict[str, set[str]]) -> list[tuple[str, str]]:
    rank = {name: i for i, name in enumerate(LAYERS)}
    return sorted((a, b) for a, bs in edges.items() for b in bs if layer(b) in rank and rank[layer(b)] > rank[layer(a)])


def main(argv: list[str]) -> int:
    edges = graph()
    if "--modules" in argv:
        for a, bs in edges.items():
            print(f"{a} -> {', '.join(sorted(bs)) or '-'}")
    else:
        layered: dict[str, set[str]] = {}
        for a, bs in edges.items():
            layered.setdefault(layer(a), set()).update(layer(b) for b in bs if layer(b) != layer(a))
        for name in LAYERS:
            print(f"{name:13s} -> {', '.join(sorted(layered.get(name, set()), key=LAYERS.index)) or '-'}")
    found_cycles, found_up = cycles(edges), upward(edges)
    for c in found_cycles:
        print("cycle:", " <-> ".join(c))
    for a, b in found_up:
        print(f"upward import: {a} -> {b}")
    print(
        f"{len(edges)} modules, {sum(map(len, edges.values()))} imports, {len(found_cycles)} cycles, "
        f"{len(found_up)} upward imports"
    )
    return 1 if found_cycles or found_up else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
