"""IK along a trajectory, tick by tick: setpoints, rates and accelerations, planned or online.

At each tick the desired pose T_k goes to the chosen IK, warm-started from the previous setpoint
(the closed form keeps the branch nearest to it); the setpoint rates come from inverse velocity
kinematics, q̇ = J†(q)·V_k, and the accelerations from q̈ = J†(A_k − J̇q̇), J̇q̇ taken as a
directional difference of J along q̇. In ``velocity`` mode the setpoints are integrated instead:
q_(k+1) = q_k + dt·J†(V_k + K e_k), the pose error e_k keeping them on the path. Twists are the
tool point's world-frame (ω, ṗ), as in :mod:`ikservo.ik.velocity`.

The task (:data:`TASKS`, :attr:`TrackOptions.task`) is what of each target pose is tracked:
- ``"pose"``: position and orientation (the 6-D twist; the default for six joints or more);
- ``"position"``: the tool point only (the ṗ rows; the default for the planar arm and any arm
  with no better task);
- ``"position+approach"``: the tool point and the approach angle φ of the tool's z axis, the
  4-DOF arm's task (:mod:`ikservo.ik.closed_form.arm4dof`; its default): the ṗ rows and the approach
  row nᵀω (:mod:`ikservo.ik.tracking._task_kernel`). φ is held at :attr:`TrackOptions.approach` when
  that is   given, else it is each target pose's own (the angle of its tool z axis below the plane
  normal to   axis 1, seen from the tool point's side of it), so a trajectory's orientation sets it.
  The closed   form is :meth:`ikservo.ik.closed_form.arm4dof.Arm4DofIK.nearest` at (p, φ); ``nr``
  and ``dls``   iterate   Jt†e on the 4-D task error from the previous setpoint (Newton-Raphson;
  damped near   singularities   and kept inside the joint limits for dls, with none of the DLS
  solver's restarts);   rotation errors   and tolerances are then the approach angle's [rad].

One rule for every mode: a tick whose setpoint misses the target by more than the tolerance
(:class:`TrackOptions`; only the task's part of the pose) is an IK failure, with its reason;
a failed tick holds the previous setpoint (never NaN).

:func:`track` follows one target sequence (K ticks, each warm-started from the tick before: a
planned run); :class:`ikservo.ik.tracking.online.OnlineIK` solves N independent targets per call
(one per simulation, each from its own previous setpoint: the reach env). Both run the same per-tick
code (:mod:`ikservo.ik.tracking._tick_ik`), so the same poses give the same setpoints.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ikservo.ik.chain import Chain
from ikservo.ik.tracking.online import TickIK
from ikservo.ik.tracking.options import MODES as MODES
from ikservo.ik.tracking.options import REASONS as REASONS
from ikservo.ik.tracking.options import TASKS as TASKS
from ikservo.ik.tracking.options import TaskKind as TaskKind
from ikservo.ik.tracking.options import Tracking as Tracking
from ikservo.ik.tracking.options import TrackOptions as TrackOptions
from ikservo.ik.tracking.options import check_mode as check_mode
from ikservo.ik.tracking.options import default_task as default_task

Array = npt.NDArray[np.float64]


def track(
    chain: Chain,
    mode: str,
    T: Array,
    V: Array,
    A: Array,
    q0: npt.ArrayLike,
    dt: float,
    options: TrackOptions | None = None,
) -> Tracking:
    """Track K sampled poses, each tick warm-started from the one before.

    Args:
        chain: the kinematic chain.
        mode: ``"analytic"``, ``"nr"``, ``"dls"`` or ``"velocity"``.
        T: desired poses, shape (K, 4, 4).
        V: desired twists (ω, ṗ) in the world frame, shape (K, 6) [rad/s, m/s].
        A: desired accelerations (ω̇, p̈), shape (K, 6) [rad/s², m/s²].
        q0: the configuration before the first tick (warm start), shape (n,) [rad].
        dt: time between ticks [s].
        options: gains, tolerances and solver settings.

    Raises:
        ConfigError: an unknown mode, ``analytic`` for a chain with no closed form, or non-finite
            targets.
    """
    solver = TickIK(chain, mode, options or TrackOptions(), dt)
    return solver.solve(T, V, A, np.asarray(q0, dtype=np.float64)[None], sequential=True)
