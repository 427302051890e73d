"""The disturbance observer's figures: its compensation τ̂ against the torque the model misses.

The simulation knows what the controller's nominal model does not: the payload the plant carries
from its event on, and the wrench while it pushes. :func:`true_compensation` is the torque that
cancels them at each tick's true state, the plant's inverse dynamics minus the nominal model's
(q̈ from the true velocities' forward difference) plus −Jᵀ F of a wrench at its body's centre of
mass, as MuJoCo applies ``xfrc_applied``. :func:`observer_figures` compares τ̂ with it.
"""

from __future__ import annotations

import copy
from typing import Any

import mujoco
import numpy as np
import numpy.typing as npt

from ikservo.sim.loop import _tick as tick
from ikservo.sim.loop.planned import RunData, events_of

Array = npt.NDArray[np.float64]


def _inverse(model: mujoco.MjModel, data: mujoco.MjData) -> Array:
    mujoco.mj_inverse(model, data)
    out: Array = data.qfrc_inverse.copy()
    return out


def true_compensation(run: RunData, i: int = 0) -> Array:
    """The torque that cancels what the nominal model misses, per tick of simulation i, (K, n).

    Args:
        run: a planned run's data.
        i: the simulation.

    Returns:
        (K, n) [N·m]; the last tick (no q̈ after it) repeats the one before; NaN after a divergence.
    """
    plan = run.plan
    chain, dt = plan.chain, plan.timeline.rates.servo_dt
    plant, nominal = copy.deepcopy(plan.loaded.model), plan.nominal
    datas, scratch = (mujoco.MjData(plant), mujoco.MjData(nominal)), mujoco.MjData(plant)
    events = events_of(plan)
    q, qd = run.q[i], run.qd[i]
    K, n = q.shape
    qdd = np.zeros_like(qd)
    qdd[:-1] = np.diff(qd, axis=0) / dt
    out = np.full((K, n), np.nan)
    wrench, body, cursor = np.zeros(6), 0, 0
    for k in range(K - 1):
        while cursor < events.tick.size and events.tick[cursor] <= k:
            e, body = cursor, int(events.body[cursor])
            if events.kind[e] == tick.PAYLOAD:
                plant.body_mass[body] = events.value[e, 0]
                plant.body_inertia[body] = events.value[e, 1]
                mujoco.mj_setConst(plant, scratch)  # it overwrites the data it is given
            else:
                wrench = events.value[e].copy()
            cursor += 1
        if not np.all(np.isfinite(qdd[k])):
            break
        needed = []
        for model, d in zip((plant, nominal), datas, strict=True):
            d.qpos[chain.qpos_adr], d.qvel[chain.dof_adr] = q[k], qd[k]
            d.qacc[chain.dof_adr] = qdd[k]
            needed.append(_inverse(model, d))
        push = np.zeros(plant.nv)
        if np.any(wrench):
            d = datas[0]
            mujoco.mj_applyFT(plant, d, wrench[:3], wrench[3:], d.xipos[body], body, push)
        out[k] = (needed[0] - needed[1] - push)[chain.dof_adr]
    out[K - 1] = out[K - 2]
    return out


def _rms(x: Array) -> list[float]:
    return np.sqrt(np.nanmean(x**2, axis=0)).tolist()  # type: ignore[no-any-return]


def observer_figures(run: RunData, i: int) -> dict[str, Any] | None:
    """The ``observer`` record of simulation i's metrics (None: the servo runs no observer)."""
    config = run.plan.observer
    if not config.on:
        return None
    estimate = run.servo.observer[i]
    true = true_compensation(run, i)
    return {
        "type": config.kind,
        "bandwidth_hz": config.bandwidth,
        "rms_nm": _rms(estimate),
        "peak_nm": np.nanmax(np.abs(estimate), axis=0).tolist(),
        "true_rms_nm": _rms(true),
        "error_rms_nm": _rms(estimate - true),
    }
