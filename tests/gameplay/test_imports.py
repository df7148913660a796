"""The env's public names stay where they were, and ``import gameplay.env`` stays light (the import
graph itself, cycles included, is checked for every package in ``tests/test_import_graph.py``)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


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
