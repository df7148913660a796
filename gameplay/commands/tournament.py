"""``gameplay tournament``: placeholder while being written."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    sub.add_parser("tournament", help="run tournaments (being written)")
