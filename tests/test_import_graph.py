"""The import graph of ``agents``, ``gameplay`` and ``scenarios`` has no cycles, ``scenarios`` imports
nothing of ours, and no module grows past :data:`MAX_LINES` lines.

Every import counts: module-level ones, those inside functions and those under ``if TYPE_CHECKING:``
(a cycle hidden in a function still ties the two modules together). ``from X import Y`` is an edge
to the module ``X.Y`` when there is one, else to ``X``; the imports of ``pkg/__init__.py`` are edges
of ``pkg``. Only our own modules are nodes.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Mapping
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("agents", "gameplay", "scenarios")
MAX_LINES = 650

#: Import cycles that are known and allowed for now, each as the set of its modules (a strongly
#: connected component of the graph); any other cycle fails.
ALLOWED_CYCLES: frozenset[frozenset[str]] = frozenset()
#: Modules still over :data:`MAX_LINES` lines (paths from the repository root), to be shrunk by their
#: owners; a module not listed here fails when it grows past the limit.
LONG_MODULES: frozenset[str] = frozenset()


# ----------------------------------------------------------------------------- the graph
def module_name(path: Path, root: Path = ROOT) -> str:
    """``agents/finetune/train.py`` -> ``agents.finetune.train``; ``pkg/__init__.py`` -> ``pkg``."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def source_files(root: Path = ROOT, packages: Iterable[str] = PACKAGES) -> dict[str, Path]:
    """Module name -> file, for every ``.py`` under ``packages``."""
    return {module_name(p, root): p for pkg in packages for p in sorted((root / pkg).rglob("*.py"))}


def imported_names(module: str, tree: ast.AST, is_package: bool = False) -> list[tuple[str, str | None]]:
    """Every import of ``tree`` (at any depth) as (module X, name Y of ``from X import Y`` or None);
    relative imports resolved against ``module``."""
    out: list[tuple[str, str | None]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.extend((a.name, None) for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                here = module.split(".") if is_package else module.split(".")[:-1]
                here = here[: len(here) - (node.level - 1)]
                base = ".".join([*here, base] if base else here)
            out.extend((base, a.name) for a in node.names)
    return out


def import_graph(sources: Mapping[str, str], packages: Iterable[str] = ()) -> dict[str, set[str]]:
    """Module -> the modules (among ``sources``) it imports. ``sources``: module name -> its code;
    ``packages``: the names among them that are packages (``pkg/__init__.py``)."""
    packages = set(packages)
    graph: dict[str, set[str]] = {m: set() for m in sources}
    for mod, code in sources.items():
        for base, name in imported_names(mod, ast.parse(code), mod in packages):
            target = f"{base}.{name}" if name and f"{base}.{name}" in sources else base
            if target in sources and target != mod:
                graph[mod].add(target)
    return graph


def cycles(graph: Mapping[str, Iterable[str]]) -> list[frozenset[str]]:
    """The import cycles of ``graph``: its strongly connected components of more than one module, and
    modules that import themselves (Tarjan's algorithm, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[frozenset[str]] = []
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.get(child, ())))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[node])
            if low[node] == index[node]:
                comp = set()
                while True:
                    m = stack.pop()
                    on_stack.discard(m)
                    comp.add(m)
                    if m == node:
                        break
                if len(comp) > 1 or node in graph.get(node, ()):
                    found.append(frozenset(comp))
    return found


def _repo_graph() -> dict[str, set[str]]:
    files = source_files()
    packages = {m for m, p in files.items() if p.name == "__init__.py"}
    return import_graph({m: p.read_text() for m, p in files.items()}, packages)


def _describe(graph: Mapping[str, set[str]], comp: frozenset[str]) -> str:
    edges = sorted(f"{a} -> {b}" for a in comp for b in graph[a] if b in comp)
    return f"{sorted(comp)}: " + ", ".join(edges)


# ----------------------------------------------------------------------------- the finder itself
def test_cycle_finder_on_a_hand_built_graph():
    graph = {
        "a": {"b"},
        "b": {"c"},
        "c": {"a", "d"},  # a -> b -> c -> a
        "d": {"e"},
        "e": {"d", "f"},  # d <-> e
        "f": set(),
        "g": {"g"},  # imports itself
        "h": {"a", "f"},  # reaches a cycle without being in one
    }
    assert sorted(sorted(c) for c in cycles(graph)) == [["a", "b", "c"], ["d", "e"], ["g"]]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []
    assert cycles({}) == []
    long_chain = {str(i): {str(i + 1)} for i in range(5000)} | {"5000": {"0"}}  # no recursion limit
    assert cycles(long_chain) == [frozenset(long_chain)]


def test_graph_resolves_from_imports_functions_type_checking_and_packages():
    sources = {
        "p": "from p.a import thing\n",  # pkg/__init__: an edge of p
        "p.a": "from p import b\nimport os\n",  # p.b is a module: an edge to p.b, not to p
        "p.b": "from p.c import helper\n",  # helper is a name in p.c
        "p.c": (
            "from typing import TYPE_CHECKING\n"
            "if TYPE_CHECKING:\n    from p.d import D\n"
            "def f():\n    from . import a\n    return a\n"
        ),
        "p.d": "from .c import f\n",
        "q": "from p import thing\n",  # not a module: an edge to the package
    }
    graph = import_graph(sources, packages={"p"})
    assert graph == {
        "p": {"p.a"},
        "p.a": {"p.b"},
        "p.b": {"p.c"},
        "p.c": {"p.d", "p.a"},
        "p.d": {"p.c"},
        "q": {"p"},
    }
    assert sorted(sorted(c) for c in cycles(graph)) == [["p.a", "p.b", "p.c", "p.d"]]


# ----------------------------------------------------------------------------- the rules
def test_no_import_cycles():
    graph = _repo_graph()
    assert len(graph) > 50  # the files were found
    assert "gameplay.aec" in graph["gameplay.navigator_env"]  # the bare env, from the third module
    assert "gameplay.env" not in graph["gameplay.navigator_env"]
    bad = [_describe(graph, c) for c in cycles(graph) if c not in ALLOWED_CYCLES]
    assert not bad, "import cycles:\n" + "\n".join(bad)


def test_scenarios_imports_nothing_from_gameplay_or_agents():
    files = source_files(packages=("scenarios",))
    bad = []
    for mod, path in files.items():
        for base, name in imported_names(mod, ast.parse(path.read_text()), path.name == "__init__.py"):
            if base.split(".")[0] in ("gameplay", "agents"):
                bad.append(f"{mod}: {base}" + (f" import {name}" if name else ""))
    assert not bad, bad


def test_no_module_is_too_long():
    long = {}
    for path in source_files().values():
        n = len(path.read_text().splitlines())
        if n > MAX_LINES:
            long[path.relative_to(ROOT).as_posix()] = n
    bad = {p: n for p, n in long.items() if p not in LONG_MODULES}
    assert not bad, f"modules over {MAX_LINES} lines (split them): {bad}"
