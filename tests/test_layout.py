"""The dependency rules of the layout: ``scenarios`` imports nothing of ours; ``gameplay`` never
imports torch or ``agents`` (they are reached by names resolved at run time)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _imports(package: str) -> set[str]:
    names = set()
    for path in (ROOT / package).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names.update(a.name.split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names.add(node.module.split(".")[0])
    return names


def test_scenarios_imports_nothing_of_ours():
    assert not _imports("scenarios") & {"gameplay", "agents", "bench"}


def test_gameplay_never_imports_agents_or_torch_statically():
    assert not _imports("gameplay") & {"agents", "torch", "transformers"}


def test_importing_gameplay_and_building_the_cli_stays_light():
    code = (
        "import sys, gameplay, gameplay.env, gameplay.play, gameplay.metrics, gameplay.tournament, gameplay.cli\n"
        "gameplay.cli.build_parser()\n"
        "bad = [m for m in ('torch', 'transformers', 'agents', 'ray') if m in sys.modules]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def test_the_game_is_built_and_stepped_only_inside_the_env():
    """One stepping path: ``GameState`` is constructed and ``apply``-ed only by ``raw_env``
    (gameplay/aec.py); every loop plays through ``play_episode``, ``BatchRunner`` or ``navigator_env``."""
    allowed = {"gameplay/aec.py", "gameplay/state.py"}
    bad = []
    for package in ("gameplay", "agents", "scenarios"):
        for path in sorted((ROOT / package).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            if rel in allowed:
                continue
            for node in ast.walk(ast.parse(path.read_text())):
                if not isinstance(node, ast.Call):
                    continue
                f = node.func
                if isinstance(f, ast.Name) and f.id == "GameState":
                    bad.append(f"{rel}:{node.lineno}: GameState(...)")
                elif isinstance(f, ast.Attribute) and f.attr in ("apply", "_end"):
                    bad.append(f"{rel}:{node.lineno}: .{f.attr}(...)")
    assert not bad, bad


def test_no_function_is_too_long():
    """Functions stay under about 80 lines (the issue's bound; split a longer one into named steps)."""
    long = []
    for package in ("gameplay", "agents", "scenarios"):
        for path in sorted((ROOT / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    n = node.end_lineno - node.lineno + 1
                    if n > 80:
                        long.append(f"{path.relative_to(ROOT).as_posix()}:{node.name} ({n} lines)")
    assert not long, long
