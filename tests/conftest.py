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


@pytest.fixture(scope="module")
def local_ray():
    """A local Ray instance (2 CPUs) for the module (skips without ray, or where one cannot start)."""
    ray = pytest.importorskip("ray")
    try:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    except Exception as exc:  # a sandbox without shared memory, ports...
        pytest.skip(f"cannot start a local Ray instance: {exc}")
    yield ray
    ray.shutdown()
