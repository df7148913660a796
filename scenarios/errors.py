"""Errors raised for bad input: each names the file, record, field or viewpoint at fault."""

from __future__ import annotations

__all__ = ["ScenarioError", "DataFileError", "UnknownViewpointError", "one_line", "printable"]


class ScenarioError(ValueError):
    """Bad scenario input (a file, a record, a spec). The message says where.

    ``str(err)`` is always one line: characters that are not printable (a newline inside an id that
    came from a file, a terminal escape) are shown escaped (``\\n``, ``\\x1b``)."""

    def __str__(self) -> str:
        return printable(super().__str__())


class DataFileError(ScenarioError):
    """A data file is missing or malformed.

    ``str(err)`` reads ``<path>: <what is wrong>`` so the user can open the file at fault.
    """

    def __init__(self, path: object, message: str):
        self.path = str(path)
        self.detail = message
        super().__init__(f"{self.path}: {message}")


class UnknownViewpointError(ScenarioError, KeyError):
    """A viewpoint id that is not in the scan's navigation graph."""

    def __init__(self, scan: str, viewpoint: str):
        self.scan = scan
        self.viewpoint = viewpoint
        ValueError.__init__(self, f"viewpoint {viewpoint!r} is not in scan {scan!r}")

    def __str__(self) -> str:  # KeyError would otherwise repr() the message
        return printable(self.args[0])


def one_line(exc: BaseException) -> str:
    """A parser's error on one line: a YAML error's problem and where (PyYAML's own message spans
    several lines and quotes the text), anything else with its whitespace collapsed."""
    problem, mark = getattr(exc, "problem", None), getattr(exc, "problem_mark", None)
    if problem and mark is not None:
        return f"{problem} at line {mark.line + 1}, column {mark.column + 1}"
    return " ".join(str(exc).split()) or type(exc).__name__


def printable(text: str) -> str:
    """``text`` with every non-printable character (newlines, escapes, line separators) escaped."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)
