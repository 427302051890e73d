"""The arms the reach env runs on (``model=``), and what each one's IK lets the env ask of it.

Each shipped arm with a closed-form IK in 3-D is one :class:`Arm`: its default goal region and the
tasks it can do. The PUMA 560 and the Stanford arm have six joints and a spherical wrist: position
and pose goals, and ``ee_delta`` actions that rotate the tool. The 4-DOF arm (base yaw + three
pitch joints) sets its tool's position and approach angle only, so it takes position goals (the
tool keeps its approach angle) and no free rotation. The planar 2R arm moves its tool in a plane:
no 3-D goal region, refused (:data:`UNSUPPORTED`).

Each default region is a box around the arm's home tool point where the closed form reaches every
point (or almost) with the home orientation on the home branch, and every straight line from home
to it (``tests/sim/env/test_env_arms.py`` checks both, ``test_env.py`` for the PUMA).
"""

from __future__ import annotations

from dataclasses import dataclass

TASKS = ("position", "pose")


@dataclass(frozen=True)
class Arm:
    """What the reach env does with one arm.

    Attributes:
        goal_region: the default box of goals, [[x, y, z] low, [x, y, z] high] [m].
        tasks: the tasks of :data:`TASKS` its IK supports.
        rotates: ``ee_delta`` actions may rotate the tool (``orientation``; the pose task).
        why_not: why the other tasks are refused, in words.
    """

    goal_region: list[list[float]]
    tasks: tuple[str, ...] = TASKS
    rotates: bool = True
    why_not: str = ""


ARMS: dict[str, Arm] = {
    # In front of the arm, around the home tool point (0.65, -0.15, 0.66) m.
    "puma560": Arm([[0.45, -0.40, 0.35], [0.75, 0.10, 0.75]]),
    # Around the home tool point (0.89, -0.03, 0.41) m, inside the boom's range.
    "stanford": Arm([[0.70, -0.25, 0.25], [1.00, 0.15, 0.60]]),
    # Around the home tool point (0.17, 0.00, 0.17) m.
    "arm4dof": Arm(
        [[0.14, -0.10, 0.12], [0.26, 0.10, 0.24]],
        tasks=("position",),
        rotates=False,
        why_not="it has 4 joints and sets only its tool's position and approach angle",
    ),
}
UNSUPPORTED = {
    "planar_2r": "its tool moves in a plane (2 joints): the reach tasks need goals in 3-D",
}
MODELS = (*ARMS, *UNSUPPORTED)  # every shipped arm (tests check this against models/)


def refusal(model: str, task: str) -> tuple[str, str] | None:
    """Why ``model`` cannot do ``task``, as (the argument to name, the message); None: it can."""
    supported = ", ".join(ARMS)
    if model not in ARMS:
        why = UNSUPPORTED.get(model)
        if why is None:
            return "model", f"{model!r} is not a shipped arm; allowed: {supported}"
        return "model", f"{model!r}: {why}; allowed: {supported}"
    arm = ARMS[model]
    if task not in arm.tasks:
        able = ", ".join(m for m, a in ARMS.items() if task in a.tasks)
        return (
            "task",
            f"{task!r} on {model!r}: {arm.why_not}; allowed: task {', '.join(arm.tasks)} "
            f"(task {task!r}: model {able})",
        )
    return None
