"""The reach envs' ids, thresholds and goal regions as Markdown, from their one declaration each.

``python -m ikservo.sim.env.summary`` prints the tables the README's env section shows (ids and
their thresholds from :data:`ikservo.sim.env.REGISTERED` over the configuration's defaults, arms
and their goal regions from :data:`ikservo.sim.env.arms.ARMS`); ``tests/sim/env/test_env_doc.py``
checks that the README holds them verbatim, so no number there is typed by hand.
"""

from __future__ import annotations

from ikservo.sim.env import REGISTERED
from ikservo.sim.env.arms import ARMS, UNSUPPORTED
from ikservo.sim.env.config import ReachConfig
from ikservo.sim.scenario.schema import default_of

USE = {  # what each id is for, in the README's words
    "ikservo/PumaReach-v0": "the first release's setting: scripts written for it reproduce",
    "ikservo/PumaReach-v1": "comparisons with FetchReach (its 5 cm threshold)",
    "ikservo/PumaPoseReach-v0": "reaching poses: the reward and success use both parts",
}


def _setting(env_id: str, name: str) -> object:
    return REGISTERED[env_id].get(name, default_of(ReachConfig, name))


def ids_table() -> str:
    """One row per registered id: its task, success thresholds and use."""
    rows = [
        "| id | goals | success: distance_threshold [m] | angle_threshold [rad] | use it for |",
        "|---|---|---|---|---|",
    ]
    for env_id in REGISTERED:
        pose = _setting(env_id, "task") == "pose"
        turn = f"{_setting(env_id, 'goal_rotation'):g}"
        goals = (
            f"position + orientation (the start's turned by <= {turn} rad)"
            if pose
            else "position (the start's orientation)"
        )
        angle = f"{_setting(env_id, 'angle_threshold'):g}" if pose else "-"
        rows.append(
            f"| `{env_id}` | {goals} | {_setting(env_id, 'distance_threshold'):g} | {angle} | "
            f"{USE[env_id]} |"
        )
    return "\n".join(rows)


def arms_table() -> str:
    """One row per arm (``model=``): its default goal region and tasks; then the refused ones."""
    rows = [
        "| `model=` | default goal region, low .. high [m] | tasks | ee_delta rotates the tool |",
        "|---|---|---|---|",
    ]
    for name, arm in ARMS.items():
        low, high = ([f"{x:g}" for x in corner] for corner in arm.goal_region)
        rows.append(
            f"| `{name}` | ({', '.join(low)}) .. ({', '.join(high)}) | {', '.join(arm.tasks)} | "
            f"{'yes' if arm.rotates else 'no'} |"
        )
    for name, why in UNSUPPORTED.items():
        rows.append(f"| `{name}` | refused: {why} | - | - |")
    return "\n".join(rows)


def main() -> None:
    """Print both tables."""
    print(ids_table(), arms_table(), sep="\n\n")


if __name__ == "__main__":
    main()
