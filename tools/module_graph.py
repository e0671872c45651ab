"""Print the package's import graph between sub-packages, the imports between the modules inside
each sub-package, any cycle and any import that goes up the pipeline's layers; exit 1 if there
is a cycle (between sub-packages or inside one) or an upward import.

    python tools/module_graph.py            # the sub-package graph, each sub-package inside, any problem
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


def module_name(path: Path, package: Path = PACKAGE) -> str:
    parts = path.relative_to(package.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imported_from(node: ast.ImportFrom, path: Path, package: Path) -> str:
    """The absolute module of `from X import ...` in `path` (a relative X resolved)."""
    if not node.level:
        return node.module or ""
    parts = module_name(path, package).split(".")
    if path.name != "__init__.py":
        parts = parts[:-1]  # a module's relative imports start from its package
    parts = parts[: len(parts) - node.level + 1]
    return ".".join([*parts, node.module] if node.module else parts)


def imports(path: Path, package: Path = PACKAGE) -> set[str]:
    """The package's modules `path` imports (at module level or inside functions; relative
    imports included)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            module = _imported_from(node, path, package)
            if module.split(".")[0] != package.name:
                continue
            for alias in node.names:
                sub = f"{module}.{alias.name}"
                out.add(sub if (package.parent / sub.replace(".", "/")).with_suffix(".py").exists() else module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.split(".")[0] == package.name)
    return out


def graph(package: Path = PACKAGE) -> dict[str, set[str]]:
    """Every module of `package` -> the package's modules it imports."""
    names = {p: module_name(p, package) for p in sorted(package.rglob("*.py"))}
    return {name: imports(p, package) - {name} for p, name in names.items()}


def layer(module: str) -> str:
    return module.split(".")[1] if "." in module else module


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Every elementary cycle among modules (networkx's simple_cycles)."""
    import networkx as nx

    g = nx.DiGraph([(a, b) for a, bs in edges.items() for b in bs if b in edges])
    return [sorted(c) for c in nx.simple_cycles(g)]


def within(edges: dict[str, set[str]]) -> dict[str, dict[str, set[str]]]:
    """Per sub-package (a layer of more than one module), the imports between its own modules."""
    members: dict[str, list[str]] = {}
    for module in edges:
        members.setdefault(layer(module), []).append(module)
    return {
        name: {a: {b for b in edges[a] if layer(b) == name} for a in modules}
        for name, modules in members.items()
        if len(modules) > 1
    }


def upward(edges: dict[str, set[str]]) -> list[tuple[str, str]]:
    rank = {name: i for i, name in enumerate(LAYERS)}
    return sorted((a, b) for a, bs in edges.items() for b in bs if layer(b) in rank and rank[layer(b)] > rank[layer(a)])


def _short(module: str) -> str:
    """learn.race for skill_builder.learn.race; the sub-package's __init__ is its name."""
    return module.split(".", 1)[1] if "." in module else module


def print_within(inside: dict[str, dict[str, set[str]]]) -> None:
    """Each sub-package's inner imports, and whether they hold a cycle."""
    print("\ninside each sub-package (module -> the modules of the same sub-package it imports):")
    for name in sorted(inside, key=lambda n: LAYERS.index(n) if n in LAYERS else len(LAYERS)):
        found = cycles(inside[name])
        verdict = "no cycle" if not found else "cycles: " + "; ".join(" <-> ".join(map(_short, c)) for c in found)
        print(f"{name}: {verdict}")
        for a, bs in sorted(inside[name].items()):
            if bs:
                print(f"  {_short(a)} -> {', '.join(sorted(map(_short, bs)))}")


def main(argv: list[str], package: Path = PACKAGE) -> int:
    edges = graph(package)
    if "--modules" in argv:
        for a, bs in edges.items():
            print(f"{a} -> {', '.join(sorted(bs)) or '-'}")
    else:
        layered: dict[str, set[str]] = {}
        for a, bs in edges.items():
            layered.setdefault(layer(a), set()).update(layer(b) for b in bs if layer(b) != layer(a))
        for name in LAYERS:
            print(f"{name:13s} -> {', '.join(sorted(layered.get(name, set()), key=LAYERS.index)) or '-'}")
        print_within(within(edges))
    found_cycles, found_up = cycles(edges), upward(edges)
    for c in found_cycles:
        print("cycle:", " <-> ".join(c))
    for a, b in found_up:
        print(f"upward import: {a} -> {b}")
    inner = sum(len(bs) for modules in within(edges).values() for bs in modules.values())
    print(
        f"{len(edges)} modules, {sum(map(len, edges.values()))} imports ({inner} inside a sub-package), "
        f"{len(found_cycles)} cycles, {len(found_up)} upward imports"
    )
    return 1 if found_cycles or found_up else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
