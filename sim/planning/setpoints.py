"""From the scenario's trajectory to the servo's setpoints: the path, the IK along it, the approach.

The run has three phases (:mod:`ikservo.sim.planning.timeline`): an approach (a quintic joint-space
move from the initial configuration to the IK of the path's start pose), the path, and a hold at its
end pose. IK runs at the IK rate through :func:`ikservo.ik.tracking.trajectory.track`, one rule for
every mode: a tick whose setpoint misses the pose by more than the tolerance is a failure, and a
path with a failed tick, or one that asks for joint speeds or torques the arm cannot give, is
refused with where, when and why (:class:`PathError`, exit 1). Between IK ticks the servo's
setpoints are held to first order.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ikservo.ik.chain import Chain
from ikservo.ik.tracking.trajectory import Tracking, TrackOptions, track
from ikservo.models.errors import ConfigError, IkservoError
from ikservo.sim.loop._tick import Setpoints
from ikservo.sim.planning.timeline import Timeline
from ikservo.sim.planning.trajectory import Path, Samples, plane_axes, rpy_pose, time_scaling
from ikservo.sim.scenario.scenario import Scenario

Array = npt.NDArray[np.float64]
TORQUE_MARGIN = 2.0  # a path needing more than this many times a joint's torque limit is refused


class PathError(IkservoError):
    """The arm cannot follow the path: an IK failure, or speeds or torques past its bounds.

    The CLI exits with code 1 (the scenario is well formed; the arm cannot do it).
    """

    exit_code = 1


def _rotation(rpy_deg: list[float]) -> Array:
    r: Array = rpy_pose(0.0, 0.0, 0.0, *np.deg2rad(rpy_deg))[:3, :3]
    return r


def path_of(s: Scenario, R0: Array) -> Path:
    """The scenario's geometric path; R0 (3, 3) is the tool's orientation unless one is given."""
    tr = s.trajectory
    R = _rotation(tr.orientation_rpy) if tr.orientation_rpy else R0
    w = np.deg2rad(tr.rotate)
    if tr.type == "line":
        return Path("line", R, w, tr.duration, tr.timing, points=np.array([tr.start, tr.end]))
    if tr.type == "waypoints":
        rows = np.array(tr.points)
        rots = np.array([_rotation(list(r[3:])) for r in rows])
        return Path(
            "waypoints", rots[0], np.zeros(3), tr.duration, tr.timing, points=rows[:, :3],
            waypoint_rotations=rots,
        )  # fmt: skip
    u, v = plane_axes(tr.normal)
    return Path(
        tr.type, R, w, tr.duration, tr.timing, center=np.array(tr.center), u=u, v=v,
        radius=tr.radius, laps=tr.laps,
    )  # fmt: skip


def _failure(s: Scenario, t: float, p: Array, what: str, why: str) -> PathError:
    return PathError(
        f"{s.where('trajectory')}: {what} at t = {t:.3f} s (p = {p.round(4).tolist()} m): {why}; "
        "move the path into the workspace or slow it down"
    )


def desired_path(path: Path, timeline: Timeline) -> Samples:
    """The path sampled at the IK ticks (before the path starts: its start pose)."""
    return path.sample(timeline.t_ik - timeline.path.start_s)


def follow_path(
    s: Scenario, chain: Chain, samples: Samples, timeline: Timeline, q0: Array,
    options: TrackOptions,
) -> Tracking:  # fmt: skip
    """IK at every IK tick: the approach onto the path's start, then the path itself.

    Args:
        s: the scenario.
        chain: the arm.
        samples: the desired path at the IK ticks (:func:`desired_path`).
        timeline: the run's clock.
        q0: the initial configuration, shape (n,) [rad].
        options: the IK's gains and tolerances.

    Raises:
        ScenarioError: an IK mode the arm has no solver for.
        PathError: the start pose or a tick of the path cannot be reached.
    """
    tr, dt = s.trajectory, timeline.rates.ik_dt
    on = timeline.ik_mask(timeline.tracking)
    t_ik = timeline.t_ik
    first = int(np.argmax(on))
    start_mode = "dls" if s.ik_mode == "velocity" else s.ik_mode
    zero = np.zeros((1, 6))
    try:
        start = track(chain, start_mode, samples.T[first : first + 1], zero, zero, q0, dt, options)
    except ConfigError as exc:
        raise s.error("ik.mode", exc) from None
    if not start.success[0]:
        where = samples.T[first, :3, 3]
        raise _failure(s, tr.approach_time, where, "the start pose is out of reach", start.why(0))
    follow = track(chain, s.ik_mode, samples.T[on], samples.twist[on], samples.accel[on],
                   start.q[0], dt, options)  # fmt: skip
    if not follow.success.all():
        k = int(np.flatnonzero(~follow.success)[0])
        where = samples.T[on][k, :3, 3]
        miss = f"{follow.position_error[k]:.3g} m, {follow.rotation_error[k]:.3g} rad"
        why = f"{follow.why(k)} ({miss})"
        raise _failure(s, float(t_ik[on][k]), where, "the path leaves the workspace", why)
    return _with_approach(follow, q0, start.q[0], t_ik[~on], tr.approach_time)


def _with_approach(
    follow: Tracking, q0: Array, q_start: Array, t: Array, duration: float
) -> Tracking:
    """Prepend the approach: a quintic joint-space move from q0 to q_start over ``duration``."""
    s, sd, sdd = time_scaling("quintic", t, duration)
    dq = q_start - q0
    k = t.shape[0]
    zeros, none = np.zeros(k), np.zeros(k, dtype=np.int64)
    return Tracking(
        np.concatenate([q0 + np.outer(s, dq), follow.q]),
        np.concatenate([np.outer(sd, dq), follow.qd]),
        np.concatenate([np.outer(sdd, dq), follow.qdd]),
        np.concatenate([np.ones(k, dtype=bool), follow.success]),
        np.concatenate([none, follow.reason]),
        np.concatenate([none, follow.iterations]),
        np.concatenate([zeros, follow.position_error]),
        np.concatenate([zeros, follow.rotation_error]),
        np.concatenate([zeros, follow.damping]),
        np.concatenate([np.full(k, np.nan), follow.manipulability]),
    )


def check_feasible(
    s: Scenario, chain: Chain, timeline: Timeline, tracking: Tracking, samples: Samples,
    torque_needed: Array, torque_limit: Array,
) -> None:  # fmt: skip
    """Refuse setpoints faster than the joint speed bound, or needing far more torque than there is.

    Args:
        s: the scenario (its ``max_joint_speed`` is the speed bound [rad/s]).
        chain: the arm.
        timeline: the run's clock.
        tracking: the setpoints at the IK ticks.
        samples: the desired tool path at the IK ticks (for the message).
        torque_needed: inverse dynamics of the setpoints, shape (K_ik, n) [N·m].
        torque_limit: each joint's torque limit, shape (n,) [N·m].

    Raises:
        PathError: naming the joint, the peak, the bound and when.
    """
    speed = np.abs(tracking.qd)
    k, j = np.unravel_index(int(np.argmax(speed)), speed.shape)
    if not speed[k, j] <= s.max_joint_speed:
        raise _failure(
            s, float(timeline.t_ik[k]), samples.T[k, :3, 3], "the path is too fast",
            f"joint {chain.joint_names[j]} would turn at {speed[k, j]:.3g} rad/s, past the bound "
            f"of {s.max_joint_speed:g} rad/s (max_joint_speed)",
        )  # fmt: skip
    ratio = np.abs(torque_needed) / torque_limit
    k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    if not ratio[k, j] <= TORQUE_MARGIN:
        raise _failure(
            s, float(timeline.t_ik[k]), samples.T[k, :3, 3], "the path is too fast",
            f"joint {chain.joint_names[j]} would need {abs(torque_needed[k, j]):.3g} N·m, more "
            f"than {TORQUE_MARGIN:g} times its limit of {torque_limit[j]:.3g} N·m",
        )  # fmt: skip


def servo_setpoints(
    timeline: Timeline, tracking: Tracking, tau_ff: Array, velocity_reference: bool
) -> Setpoints:
    """The setpoints at every servo tick: IK held to first order, q_k + q̇_k (t − t_k)."""
    ik, t = timeline.ik_index, timeline.t_servo
    q = tracking.q[ik] + tracking.qd[ik] * (t - timeline.t_ik[ik])[:, None]
    qd = tracking.qd[ik] if velocity_reference else np.zeros_like(q)
    return Setpoints(q, np.ascontiguousarray(qd), np.ascontiguousarray(tau_ff[ik]))
