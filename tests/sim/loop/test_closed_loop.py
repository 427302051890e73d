"""The steppable closed loop: online steps equal the planned fast path; resets restore all."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from ikservo.controllers.feedforward import Feedforward, FeedforwardConfig
from ikservo.models.errors import ConfigError
from ikservo.models.loader import load
from ikservo.sim.loop._tick import Setpoints
from ikservo.sim.loop.closed_loop import ClosedLoop
from ikservo.sim.loop.planned import loop_spec
from ikservo.sim.planning.plan import Plan, make_plan
from ikservo.sim.scenario.scenario import load_scenario


def _plan(name: str, overrides: list[str] = []) -> Plan:  # noqa: B006
    return make_plan(load_scenario(name, ["duration=1.2", *overrides]))


def _rows(plan: Plan, k: int, nsim: int) -> Setpoints:
    return Setpoints(*(np.broadcast_to(x[k], (nsim, plan.chain.n)).copy() for x in plan.setpoints))


@pytest.mark.parametrize(
    ("name", "overrides"),
    [
        ("circle", []),
        ("circle", ['disturbance=[{type="wrench", time=0.4, duration=0.1, force=[0, 0, 80.0]}]']),
        ("payload_step", ["duration=1.6"]),  # the model changes mid-run
        ("circle", ['servo.feedforward.bias="measured"']),  # the nominal model per tick
        ("payload_step", ["duration=1.6", 'servo.observer.type="momentum"']),  # and the observer
    ],
)
def test_stepping_tick_by_tick_equals_the_planned_fast_path(
    name: str, overrides: list[str]
) -> None:
    """Bit for bit, with disturbances; sensor noise is drawn per call online, so it is left out."""
    plan = _plan(name, overrides)
    nsim, K = 2, plan.setpoints.q.shape[0]
    loop = ClosedLoop(loop_spec(plan), nsim)
    seeds = np.array([3, 4])
    loop.reset(plan.q0, seeds)
    planned = loop.run(plan.setpoints)
    loop.reset(plan.q0, seeds)
    for k in range(K):
        state = loop.step(_rows(plan, k, nsim))
        for name_, x in zip(("q", "qd"), state.measured, strict=True):
            assert np.array_equal(x[:, 0], getattr(planned.trace, name_)[:, k]), (name_, k)
        for got, want in zip(state.servo, planned.servo, strict=True):
            assert np.array_equal(got[:, 0], want[:, k])
    assert state.alive.all() and state.tick == K


def test_a_reset_restores_every_piece_of_state() -> None:
    plan = _plan("payload_step", ["duration=1.7"])  # payload added at 1.5 s, integral working
    loop = ClosedLoop(loop_spec(plan), 1)
    loop.reset(plan.q0, [0])
    first = loop.run(plan.setpoints)
    first_q = first.trace.q.copy()
    assert loop.models[0].body_mass.sum() > loop._shared.body_mass.sum()  # the payload is on
    loop.reset(plan.q0, [0])
    again = loop.run(plan.setpoints)
    assert np.array_equal(first_q, again.trace.q)


def test_each_simulation_gets_its_own_gains_and_seed() -> None:
    plan = _plan("disturbance_pulse", ["duration=1.6"])
    g = plan.gains
    scale = np.array([1.0, 2.0, 1.0])[:, None]
    loop = ClosedLoop(loop_spec(plan), 3)
    loop.reset(plan.q0, [0, 0, 5], (g.kp * scale, g.ki * scale, g.kd * scale))
    run = loop.run(plan.setpoints)
    assert not np.array_equal(run.trace.q[0], run.trace.q[1])  # the gains differ
    assert not np.array_equal(run.trace.q[0], run.trace.q[2])  # the noise differs
    alone = ClosedLoop(loop_spec(plan), 1)
    alone.reset(plan.q0, [5])
    assert np.array_equal(alone.run(plan.setpoints).trace.q[0], run.trace.q[2])


def test_several_ticks_per_step_hold_the_setpoint_to_first_order() -> None:
    plan = _plan("circle")
    loop = ClosedLoop(loop_spec(plan), 1)
    loop.reset(plan.q0)
    k = 1100  # on the path, moving
    row = _rows(plan, k, 1)
    loop.step(row)  # prime the slew limiter's memory of the previous setpoint
    ticks = 5
    state = loop.step(row, ticks)
    p = state.servo.p[0]  # P term = kp (q_des − q): q_des advances by q̇·dt each tick
    q_des = (p / plan.gains.kp) + state.measured.q[0]
    dt = plan.timeline.rates.servo_dt
    expected = row.q[0] + np.arange(ticks)[:, None] * dt * row.qd[0]
    np.testing.assert_allclose(q_des, expected, atol=1e-12)


def test_the_loop_applies_the_online_feedforward_with_the_measured_bias() -> None:
    plan = _plan("circle", ['servo.feedforward.bias="measured"'])
    loop = ClosedLoop(loop_spec(plan), 1)
    loop.reset(plan.q0)
    run = loop.run(plan.setpoints)
    ff = Feedforward(plan.nominal, plan.chain.qpos_adr, plan.chain.dof_adr,
                     FeedforwardConfig("measured", True))  # fmt: skip
    ik = plan.timeline.ik_index
    tr = plan.tracking
    for k in (0, 700, 1100):
        q, qd = run.trace.q[0, k], run.trace.qd[0, k]
        online = ff.compute(q, qd, tr.q[ik[k]], tr.qd[ik[k]], tr.qdd[ik[k]])[0]
        np.testing.assert_allclose(run.servo.ff[0, k], online, rtol=1e-12, atol=1e-9)


def test_a_diverged_simulation_stops_and_the_others_go_on() -> None:
    plan = _plan("circle")
    loop = ClosedLoop(loop_spec(plan), 3)
    loop.reset(plan.q0)
    loop.datas[1].qvel[2] = 100.0  # past the 50 rad/s bound
    loop.datas[2].qvel[:] = 1e12  # MuJoCo resets it and only warns
    state = loop.step(_rows(plan, 0, 3))
    assert state.alive.tolist() == [True, False, False]
    assert "joint speed" in loop.reason(1) and "MuJoCo warning mjWARN_BADQVEL" in loop.reason(2)
    for _ in range(3):
        state = loop.step(_rows(plan, 1, 3))
    assert state.tick == 4 and loop.status.diverged.tolist() == [-1, 1, 1]
    assert np.all(np.isfinite(state.q[0]))


def test_mujoco_from_compiled_code_is_bit_identical_to_the_bindings() -> None:
    plan = _plan("circle")
    loop = ClosedLoop(loop_spec(plan), 1)
    loop.reset(plan.q0)
    row = _rows(plan, 0, 1)
    row.tau_ff[:] = 0.0
    state = loop.step(row, 50)
    model = loop._shared
    data = mujoco.MjData(model)
    data.qpos[plan.chain.qpos_adr] = plan.q0
    for k in range(50):
        data.ctrl[plan.actuators] = state.servo.tau[0, k]
        mujoco.mj_step(model, data)
    assert np.array_equal(data.qpos[plan.chain.qpos_adr], state.q[0])


def test_payload_and_derivative_filter_per_simulation() -> None:
    plan = _plan("circle")
    loaded = load("puma560", payload_kg=1e-9)  # a payload body to set per simulation
    spec = replace(loop_spec(plan), plant=loaded.model, own_models=True)
    loop = ClosedLoop(spec, 3)
    loop.reset(plan.q0, payload_kg=[1e-9, 5.0, 1e-9], filter_tau=[0.0, 0.0, 0.01])
    run = loop.run(plan.setpoints)
    assert not np.array_equal(run.trace.q[0], run.trace.q[1])  # 5 kg sags
    assert not np.array_equal(run.servo.d[0], run.servo.d[2])  # the filter smooths D
    body = mujoco.mj_name2id(loop.models[1], mujoco.mjtObj.mjOBJ_BODY, "payload")
    assert loop.models[1].body_mass[body] == 5.0
    loop.reset(plan.q0)  # back to the model's own payload and the configured filter
    assert loop.models[1].body_mass[body] == loaded.model.body_mass[body]
    again = loop.run(plan.setpoints)
    assert np.array_equal(again.trace.q[0], again.trace.q[1])
    with pytest.raises(ConfigError, match="own_models"):
        ClosedLoop(loop_spec(plan), 1).reset(plan.q0, payload_kg=[2.0])


class _Subclass(np.ndarray):
    pass


def _kinds_of_setpoints(row: Setpoints) -> dict[str, object]:
    """The same setpoints in every form a step takes."""
    q, qd, ff = row
    strided = [np.repeat(x, 2, axis=1)[:, ::2] for x in row]  # not C-ordered (unless N = 1)
    read_only = [x.copy() for x in row]
    for x in read_only:
        x.flags.writeable = False
    return {
        "Setpoints": row,
        "tuple": tuple(x.copy() for x in row),
        "list": [q, qd, ff],
        "read-only": Setpoints(*read_only),
        "broadcast": Setpoints(*(x[0] for x in row)),  # one (n,) setpoint for every simulation
        "strided": Setpoints(*strided),
        "other layouts": Setpoints(np.asfortranarray(q), qd.astype(">f8"), ff.tolist()),
        "long double, a subclass": Setpoints(q, qd.astype(np.longdouble), ff.view(_Subclass)),
        "a Setpoints subclass": type("Mine", (Setpoints,), {})(q, qd, ff),
    }


@pytest.mark.parametrize("nsim", [1, 3])
def test_setpoints_in_every_form_give_the_same_bits(nsim: int) -> None:
    plan = _plan("circle")
    loop = ClosedLoop(loop_spec(plan), nsim)
    results = {}
    for how in (*_kinds_of_setpoints(_rows(plan, 0, nsim)), "in place"):
        loop.reset(plan.q0)
        for k in range(20):
            row = _rows(plan, k, nsim)
            if how == "in place":
                for inputs, x in zip(loop.inputs, row, strict=True):
                    inputs[:] = x
                state = loop.step(loop.inputs)
            else:
                state = loop.step(_kinds_of_setpoints(row)[how])  # type: ignore[arg-type]
        results[how] = state.q.copy()
    for how, q in results.items():
        assert np.array_equal(q, results["in place"]), how


@pytest.mark.parametrize("nsim", [1, 3])
def test_the_compiled_step_takes_c_ordered_float64_arrays_and_copy_setpoints_the_rest(
    nsim: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    from ikservo.sim.loop.records import copy_setpoints

    copied: list[object] = []

    def counted(into: Setpoints, given: Setpoints) -> None:
        copied.append(given)
        copy_setpoints(into, given)

    monkeypatch.setattr("ikservo.sim.loop.closed_loop.copy_setpoints", counted)
    plan = _plan("circle")
    loop = ClosedLoop(loop_spec(plan), nsim)
    loop.reset(plan.q0)
    taken = {"Setpoints", "tuple", "list", "read-only", "a Setpoints subclass"}
    for how, given in _kinds_of_setpoints(_rows(plan, 0, nsim)).items():
        copied.clear()
        loop.step(given)  # type: ignore[arg-type]
        assert (not copied) == (how in taken), how
    copied.clear()
    loop.step(loop.inputs)
    assert not copied


@pytest.mark.parametrize(
    ("setpoints", "ticks", "message"),
    [
        (lambda n: (np.zeros((2, n)),) * 3, 1, r"each \(3, 6\) or \(6,\)"),  # too few rows
        (lambda n: (np.zeros((3, n + 1)),) * 3, 1, r"got shapes"),
        (lambda n: (np.zeros((3, n)),) * 2, 1, r"\(q, qd, tau_ff\)"),
        (lambda n: (np.zeros((3, n), complex),) * 3, 1, "real"),
        (lambda n: (np.zeros((3, n)),) * 3, 0, "ticks must be an integer >= 1"),
        (lambda n: (np.zeros((3, n)),) * 3, 2.0, "ticks must be an integer >= 1"),
    ],
)
def test_a_step_refuses_setpoints_of_another_shape(
    setpoints: object, ticks: object, message: str
) -> None:
    plan = _plan("circle")
    loop = ClosedLoop(loop_spec(plan), 3)
    loop.reset(plan.q0)
    with pytest.raises(ConfigError, match=message):
        loop.step(setpoints(plan.chain.n), ticks)  # type: ignore[operator, arg-type]
    assert loop.tick == 0


@pytest.mark.parametrize(
    "given",
    [5, None, "abc", ("a", "b", "c"), (None,) * 3, [np.zeros((1, 6))] * 2, (np.zeros((2, 6)),) * 3,
     (np.zeros((1, 6)), np.zeros((1, 6)), np.zeros((1, 6), complex)), (np.zeros(7),) * 3],
)  # fmt: skip
def test_one_simulation_refuses_what_is_not_its_setpoints(given: object) -> None:
    """What neither the compiled step nor copy_setpoints takes: refused, and nothing run."""
    plan = _plan("circle")
    loop = ClosedLoop(loop_spec(plan), 1)
    loop.reset(plan.q0)
    with pytest.raises(ConfigError, match=r"step: setpoints are \(q, qd, tau_ff\), each \(1, 6\)"):
        loop.step(given)  # type: ignore[arg-type]
    assert loop.tick == 0 and np.array_equal(loop.step(loop.inputs).q, _fresh_step(plan))


def _fresh_step(plan: Plan) -> np.ndarray:
    loop = ClosedLoop(loop_spec(plan), 1)
    loop.reset(plan.q0)
    return loop.step(loop.inputs).q.copy()
