"""The import graph of :mod:`gameplay`: no module imports another that imports it back (function-level
imports included), the public names stay where they were, and ``import gameplay.env`` stays light."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _modules() -> dict[str, Path]:
    out = {}
    for path in (ROOT / "gameplay").rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The gameplay modules that ``name`` imports anywhere in its body (``from a import b`` counts as
    an import of ``a.b`` when that is a module)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            found.add(module)
            found.update(f"{module}.{a.name}" for a in node.names)
    return {m for m in found if m in known and m != name}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_gameplay_has_no_import_cycles():
    mods = _modules()
    graph = {name: _imports(name, path, set(mods)) for name, path in mods.items()}
    assert "gameplay.aec" in graph["gameplay.navigator_env"]  # the bare env, from the third module
    assert "gameplay.env" not in graph["gameplay.navigator_env"]
    assert _cycles(graph) == []


def test_public_names_stay_importable_where_they_were():
    from gameplay import aec, env, navigator_env

    for name in (
        "env",
        "raw_env",
        "navigator_env",
        "IllegalActionError",
        "TerminateIllegal",
        "DEFAULT_GAMES",
    ):
        assert hasattr(env, name), name
    assert env.raw_env is aec.raw_env and env.CHARSET is aec.CHARSET
    assert env.NavigatorEnv is navigator_env.NavigatorEnv
    assert env.NavigatorVectorEnv is navigator_env.NavigatorVectorEnv
    assert isinstance(env.navigator_env(games="procedural:2"), navigator_env.NavigatorEnv)


def test_importing_the_env_stays_light():
    code = (
        "import sys, gameplay, gameplay.env\n"
        "gameplay.env.env(games='procedural:2').reset(seed=0)\n"
        "bad = [m for m in ('torch', 'agents', 'gameplay.navigator_env') if m in sys.modules]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
