"""The README's env section holds the tables ``python -m ikservo.sim.env.summary`` prints."""

from __future__ import annotations

from ikservo.sim.env.summary import arms_table, ids_table
from tests import REPO


def test_the_readme_shows_the_ids_thresholds_and_goal_regions_as_declared() -> None:
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    section = readme[readme.index("## The reach environment") :]
    for table in (ids_table(), arms_table()):
        assert table in section, f"README is out of date; paste:\n{table}"
