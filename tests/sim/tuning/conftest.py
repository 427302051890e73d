"""The tuning tests' PostgreSQL: one throwaway server for the session (benchmarks/_postgres.py)."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest

from benchmarks._postgres import installed, throwaway_server


@pytest.fixture(scope="session")
def postgres() -> Iterator[str]:
    """A throwaway PostgreSQL server on a loopback port; its URL (database ``postgres``)."""
    if not installed():
        if os.environ.get("CI"):
            pytest.fail("PostgreSQL is missing: .ci/run installs it")
        pytest.skip("PostgreSQL is not installed (apt-get install postgresql)")
    with throwaway_server() as url:
        yield url


@pytest.fixture(scope="session", autouse=True)
def baselines_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """Every tuning test (and its worker processes) caches baselines in one session folder."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("XDG_CACHE_HOME", str(tmp_path_factory.mktemp("cache")))
        yield
