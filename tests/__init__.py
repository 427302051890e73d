"""The test suite, laid out as the packages are (``tests/sim/loop/`` tests ``sim/loop/``)."""

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]  # the repository's root
