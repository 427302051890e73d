"""Goals the arm can reach: points of a box where the closed-form IK has a solution.

A goal is a tool position; the tool keeps the start's orientation. A candidate drawn uniformly
from the box is kept when the PUMA's closed form reaches it within the joint limits on the start's
branch (shoulder, elbow, wrist), so the online IK, which stays on the branch nearest its previous
setpoint, can get there without a flip. Candidates are drawn a few at a time from the episode's
generator, so a goal depends on the seed alone.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ikservo.ik.chain import Chain
from ikservo.ik.closed_form.puma import PumaIK
from ikservo.ik.kinematics import fk
from ikservo.models.errors import ConfigError

Array = npt.NDArray[np.float64]
CANDIDATES = 8  # drawn per try
TRIES = 64  # at most CANDIDATES · TRIES candidates per goal
MIN_REACHABLE = 0.05  # a region with a smaller reachable share is refused


class GoalSampler:
    """Draws reachable goals from a box.

    Args:
        chain: the arm's chain (a PUMA-type wrist: the closed form is used).
        low: the box's low corner, shape (3,) [m].
        high: the box's high corner, shape (3,) [m].
        q_home: the configuration whose branch and tool orientation goals are checked with,
            shape (n,) [rad].

    Raises:
        ConfigError: the box holds (almost) no reachable point.
    """

    def __init__(self, chain: Chain, low: Array, high: Array, q_home: Array) -> None:
        """Check that the region is mostly reachable from home (a fixed sample of it)."""
        self.ik = PumaIK.from_chain(chain)
        self.chain = chain
        self.low, self.high = np.asarray(low, np.float64), np.asarray(high, np.float64)
        probe = np.random.default_rng(0).uniform(self.low, self.high, (256, 3))
        share = self.reachable(probe, q_home).mean()
        if not share >= MIN_REACHABLE:
            raise ConfigError(
                f"goal_region: only {share:.0%} of the box {self.low.tolist()} .. "
                f"{self.high.tolist()} m is reachable by the arm with the start's tool "
                f"orientation; choose a box inside the workspace (default: in front of the arm)"
            )

    def reachable(self, points: Array, q_start: Array) -> npt.NDArray[np.bool_]:
        """Which tool positions (k, 3) [m] the IK reaches from q_start (n,) on its branch."""
        T = fk(self.chain, q_start)
        branch = self.ik.label(q_start)
        ok = np.zeros(len(points), dtype=bool)
        for k, p in enumerate(points):
            T[:3, 3] = p
            s = self.ik.nearest(T, q_start)
            ok[k] = s is not None and s.branch == branch
        return ok

    def sample(self, rng: np.random.Generator, q_start: Array) -> Array:
        """Draw one goal (3,) [m] reachable from q_start (n,) [rad].

        Raises:
            ConfigError: no reachable candidate in CANDIDATES · TRIES draws (a start far off the
                region's branch).
        """
        for _ in range(TRIES):
            for goal in rng.uniform(self.low, self.high, (CANDIDATES, 3)):
                if self.reachable(goal[None], q_start)[0]:
                    found: Array = goal
                    return found
        raise ConfigError(f"goal_region: no reachable goal in {CANDIDATES * TRIES} draws")
