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
