"""Errors raised for bad input: each names the file, record, field or viewpoint at fault."""

from __future__ import annotations


class ScenarioError(ValueError):
    """Bad scenario input (a file, a record, a spec). The message says where."""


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
        return self.args[0]
