"""Goals the arm can reach: points (and orientations) where the arm's closed-form IK has a solution.

A position goal is a tool position; the tool keeps the start's orientation (on the 4-DOF arm, its
approach angle). A pose goal adds an orientation: the start's, turned by a rotation of at most
``max_rotation`` [rad] about a uniformly drawn axis (world frame). A candidate drawn uniformly from
the box is kept when the arm's closed form reaches it within the joint limits on the start's
branch (shoulder, elbow, wrist), so the online IK, which stays on the branch nearest its previous
setpoint, can get there without a flip. Candidates are drawn a few at a time from the episode's
generator, so a goal depends on the seed alone.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ikservo.ik.chain import Chain
from ikservo.ik.closed_form.arm4dof import Arm4DofIK
from ikservo.ik.closed_form.dispatch import closed_form_family
from ikservo.ik.closed_form.puma import PumaIK
from ikservo.ik.closed_form.stanford import StanfordIK
from ikservo.ik.kinematics import fk
from ikservo.ik.lie import exp_so3
from ikservo.models.errors import ConfigError
from ikservo.sim.env.pose import quaternions, rotations

Array = npt.NDArray[np.float64]
CANDIDATES = 8  # drawn per try
TRIES = 64  # at most CANDIDATES · TRIES candidates per goal
MIN_REACHABLE = 0.05  # a region with a smaller reachable share is refused


class GoalSampler:
    """Draws reachable goals from a box: positions (3,), or poses (7,) = position + quaternion.

    Args:
        chain: the arm's chain (one with a closed form: PUMA-type, Stanford-type, 4-DOF).
        low: the box's low corner, shape (3,) [m].
        high: the box's high corner, shape (3,) [m].
        q_home: the configuration whose branch and tool orientation goals are checked with,
            shape (n,) [rad].
        max_rotation: pose goals: the largest rotation of the goal orientation from the start's
            [rad]; None: position goals.

    Raises:
        ConfigError: the chain has no closed form the sampler knows, or the box holds (almost)
            no reachable point.
    """

    def __init__(
        self, chain: Chain, low: Array, high: Array, q_home: Array,
        max_rotation: float | None = None,
    ) -> None:  # fmt: skip
        """Check that the region is mostly reachable from home (a fixed sample of it)."""
        family = closed_form_family(chain)
        if not isinstance(family, PumaIK | StanfordIK | Arm4DofIK):
            raise ConfigError("goal_region: goals need an arm with a closed-form IK in 3-D")
        self.ik, self.chain, self.max_rotation = family, chain, max_rotation
        self.size = 3 if max_rotation is None else 7
        self.low, self.high = np.asarray(low, np.float64), np.asarray(high, np.float64)
        probe = np.random.default_rng(0).uniform(self.low, self.high, (256, 3))
        share = self.reachable(probe, q_home).mean()
        if not share >= MIN_REACHABLE:
            raise ConfigError(
                f"goal_region: only {share:.0%} of the box {self.low.tolist()} .. "
                f"{self.high.tolist()} m is reachable by the arm with the start's tool "
                f"orientation; choose a box inside the workspace (default: in front of the arm)"
            )

    def branch(self, q: Array) -> str:
        """The branch label of q (n,) [rad] in the arm's closed form."""
        if isinstance(self.ik, PumaIK):
            return self.ik.label(q)
        return self.ik.branch_label(q)

    def reachable(self, goals: Array, q_start: Array) -> npt.NDArray[np.bool_]:
        """Which goals (k, 3) or (k, 7) [m, quaternion] the IK reaches from q_start (n,).

        A goal of 3 keeps the start's orientation; one of 7 sets it (w, x, y, z).
        """
        T = fk(self.chain, q_start)
        branch = self.branch(q_start)
        ok = np.zeros(len(goals), dtype=bool)
        R = rotations(goals[:, 3:]) if goals.shape[1] == 7 else None
        approach = self.ik.approach(q_start) if isinstance(self.ik, Arm4DofIK) else 0.0
        for k, goal in enumerate(goals):
            T[:3, 3] = goal[:3]
            if R is not None:
                T[:3, :3] = R[k]
            if isinstance(self.ik, Arm4DofIK):
                s = self.ik.nearest(goal[:3], approach, q_start)
            else:
                s = self.ik.nearest(T, q_start)
            ok[k] = s is not None and s.branch == branch
        return ok

    def sample(self, rng: np.random.Generator, q_start: Array) -> Array:
        """Draw one goal (3,) or (7,) [m, quaternion] reachable from q_start (n,) [rad].

        Raises:
            ConfigError: no reachable candidate in CANDIDATES · TRIES draws (a start far off the
                region's branch).
        """
        R_start = fk(self.chain, q_start)[:3, :3]
        for _ in range(TRIES):
            candidates = rng.uniform(self.low, self.high, (CANDIDATES, 3))
            if self.max_rotation is not None:
                axes = rng.normal(size=(CANDIDATES, 3))
                angles = rng.uniform(0.0, self.max_rotation, CANDIDATES)
                w = axes / np.linalg.norm(axes, axis=1, keepdims=True) * angles[:, None]
                turned = np.array([exp_so3(w[k]) @ R_start for k in range(CANDIDATES)])
                candidates = np.concatenate([candidates, quaternions(turned)], axis=1)
            for goal in candidates:
                if self.reachable(goal[None], q_start)[0]:
                    found: Array = goal
                    return found
        raise ConfigError(f"goal_region: no reachable goal in {CANDIDATES * TRIES} draws")
