"""The ``gameplay`` command line. Each sub-command lives in its own module, which defines
``register(subparsers)``; modules that need torch import it inside their command function only."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

#: Modules that each add one or more sub-commands (``register(subparsers)``).
COMMAND_MODULES = [
    "gameplay.commands.info",
    "gameplay.commands.play",
    "gameplay.score",
    "gameplay.commands.train",
    "gameplay.commands.tournament",
    "gameplay.commands.compare_asking",
    "gameplay.commands.view",
]


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (argparse prints its usage first, over several):
    ``gameplay play: error: argument --max-steps: invalid int value: 'x' (see gameplay play --help)``,
    exit status 2. Sub-command parsers are of this class too."""

    def error(self, message: str):  # type: ignore[override]
        from scenarios.errors import printable

        self.exit(2, f"{self.prog}: error: {printable(message)} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="gameplay",
        description="Cooperative vision-and-dialog navigation: play, score, train and run tournaments.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: parse ``argv`` and run the chosen command; returns the exit status.

    Bad input (a missing file, a malformed spec) is reported on stderr with exit status 2.
    """
    from scenarios.errors import ScenarioError

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ScenarioError as exc:
        print(f"gameplay {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"gameplay {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
