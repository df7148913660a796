"""Shared fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest

#: The repository root, and the real public data every checkout has beside it at ``../shared/data``.
REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO_ROOT.parent / "shared" / "data"


@pytest.fixture(scope="session")
def data_dir() -> Path:
    """The real data directory; tests that need it are skipped where it is absent."""
    if not (SHARED_DATA / "matterport" / "connectivity").is_dir():
        pytest.skip(f"real data not found at {SHARED_DATA}")
    return SHARED_DATA
