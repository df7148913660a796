"""Fixtures of the fuzz tests: the corpus (cut once per session from ../shared/data), and the count of
cases run, printed at the end of the session."""

from __future__ import annotations

import pytest

from tests.fuzz.corpus import CASES, SHARED_DATA, Corpus, build_corpus


@pytest.fixture(scope="session")
def corpus(tmp_path_factory) -> Corpus:
    if not (SHARED_DATA / "ndh" / "val_seen.json").is_file():
        pytest.skip(f"real data not found at {SHARED_DATA}")
    return build_corpus(tmp_path_factory.mktemp("corpus"))


@pytest.fixture(scope="session")
def scratch(tmp_path_factory):
    """A folder for the files of the cases."""
    return tmp_path_factory.mktemp("cases")


def pytest_terminal_summary(terminalreporter):
    if CASES:
        total = sum(CASES.values())
        terminalreporter.write_line(f"fuzz: {total} cases over {len(CASES)} readers and commands")
