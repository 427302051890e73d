"""One steppable closed loop of N simulations: setpoints → PID servo → torques → MuJoCo.

:class:`ClosedLoop` owns N simulations of one arm (one ``mjData`` each; each its own model copy
when a disturbance changes the model), the servo state, the measured-state feedforward, the
disturbance events and the sensor noise. It serves all three uses of the project:

- a scenario run is *plan → :meth:`ClosedLoop.run`*: K planned ticks in one compiled call per
  chunk (the fast path);
- the reach env is *online IK → :meth:`ClosedLoop.step`*: one or a few ticks per call, a setpoint
  per simulation;
- a gain sweep is *one plan → N gain sets in one batch* (``reset(..., gains=...)``; a tuning
  batch also gives each simulation its derivative filter and anti-windup mode).

Both paths run the same compiled tick (:mod:`ikservo.sim.loop._tick`), so a simulation gives the
same bits alone or in a batch, and a planned tick equals an online one with the same setpoint.
Simulation i draws its sensor noise from its own generator, seeded by ``seeds[i]``; the fast path
draws a whole run at once and a step draws its ticks, so with noise the two differ in their draws
(not in their statistics).
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from typing import Any

import mujoco
import numpy as np
import numpy.typing as npt

from ikservo.controllers._mujoco_c import FUNCTIONS
from ikservo.controllers.gains import PIDGains
from ikservo.controllers.nominal_track import NominalTrack, no_track
from ikservo.controllers.pid import AntiWindup, PIDServo, ServoTerms
from ikservo.ik._jit import use_threads
from ikservo.models.errors import ConfigError
from ikservo.sim.loop import _tick as tick
from ikservo.sim.loop import _tick_call as kernel
from ikservo.sim.loop import simulations as sims
from ikservo.sim.loop._tick import Call, Noise, Setpoints, Span, Trace
from ikservo.sim.loop.records import LoopSpec, LoopState, PlannedRun, PreparedStep, copy_setpoints

__all__ = ["ClosedLoop", "LoopSpec", "LoopState", "PlannedRun", "Setpoints"]

Array = npt.NDArray[np.float64]
Progress = Callable[[float], None]
_new_tuple = tuple.__new__
_CHUNK_STEPS = 50_000  # simulation-ticks per compiled call of the fast path (≈ 0.3 s of work)


def _floats(x: Array) -> Array:
    """X as C-contiguous float64 (no copy when it is already)."""
    return np.ascontiguousarray(x, dtype=np.float64)


class ClosedLoop:
    """N simulations of one arm under the PID servo (see the module docstring).

    Args:
        spec: the models, servo, disturbances and bounds.
        nsim: number of simulations N.

    Attributes:
        inputs: the setpoints :meth:`step` runs, (N, n) each; a caller may fill them in place
            and pass them.
        tick: servo ticks run since the reset.
    """

    def __init__(self, spec: LoopSpec, nsim: int = 1) -> None:
        """Allocate the simulations; call :meth:`reset` before running them."""
        if nsim < 1:
            raise ConfigError(f"a closed loop needs at least 1 simulation, got {nsim}")
        self.spec, self.nsim = spec, nsim
        shared = copy.deepcopy(spec.plant)  # run-time changes stay in this loop
        self.models = [copy.deepcopy(shared) for _ in range(nsim)] if spec.changes_model else []
        models = self.models or [shared] * nsim
        self._shared = shared
        self.datas = [mujoco.MjData(m) for m in models]
        self._scratch = [mujoco.MjData(m) for m in models] if spec.changes_model else []
        self._nominal = [mujoco.MjData(spec.nominal) for _ in range(nsim)] if spec.nominal else []
        self.servo = PIDServo(spec.gains, spec.servo, nsim)
        chain = spec.chain
        self.wiring = tick.Wiring(
            chain.qpos_adr.astype(np.int64), chain.dof_adr.astype(np.int64),
            np.asarray(spec.actuators, dtype=np.int64),
        )  # fmt: skip
        m, nominal, observer = spec.plant, int(spec.nominal is not None), int(spec.observer.on)
        bias = nominal * int(spec.measured_bias)
        self.dims = tick.Dims(m.nq, m.nv, m.nu, m.nbody, spec.substeps, nominal, bias, observer)
        nv = m.nv if observer else 0
        self.observer_params = tick.ObserverParams(
            np.zeros(nsim), np.zeros((nsim, chain.n)), spec.servo.dt, np.zeros(nsim),
            sims.dof_qpos(spec.nominal) if observer else np.zeros(0, np.int64),
        )  # fmt: skip
        self.observer = tick.ObserverState(
            np.zeros((nsim, nv)), np.zeros((nsim, nv)), np.zeros((nsim, nv)),
            np.zeros((nsim, nv)), np.zeros((nsim, nv)), np.zeros((nsim, nv)),
            np.zeros((nsim, nv)), np.zeros(nsim, np.int64), np.zeros((nsim, nv)),
            np.zeros((nsim, nv)),
        )  # fmt: skip
        self.status = tick.Status(
            diverged=np.full(nsim, -1, np.int64), code=np.zeros(nsim, np.int64),
            detail=np.zeros(nsim), cursor=np.zeros(nsim, np.int64),
            warnings=np.zeros(nsim, np.int64), alive=np.ones(nsim, np.uint8),
        )  # fmt: skip
        self.modes = tick.Modes(
            np.full(nsim, self.servo.anti_windup_code, np.int64),
            np.full(nsim, int(self.servo.on_error), np.int64),
        )
        self.plant = sims.plant_of(
            models, self.datas, self._scratch or self.datas, spec.nominal, self._nominal
        )
        self._rngs = [np.random.default_rng(i) for i in range(nsim)]
        self._threads = nsim > 1  # numba's threads, one per core (while use_threads() allows)
        n = chain.n
        self.inputs = Setpoints(np.zeros((nsim, n)), np.zeros((nsim, n)), np.zeros((nsim, n)))
        self._measured = tick.Measured(np.zeros((nsim, n)), np.zeros((nsim, n)))  # the tick's
        nominal_nv = spec.nominal.nv if spec.nominal is not None else 0
        self._no_track = no_track(nominal_nv, n)  # the kernel's track when a call has none
        self._steps: dict[int, PreparedStep] = {}
        self._alive = self.status.alive.view(np.bool_)
        self.tick = 0

    def reset(
        self,
        q0: npt.ArrayLike,
        seeds: npt.ArrayLike | None = None,
        gains: PIDGains | tuple[Array, Array, Array] | None = None,
        *,
        payload_kg: npt.ArrayLike | None = None,
        filter_tau: npt.ArrayLike | None = None,
        anti_windup: Sequence[AntiWindup | str] | None = None,
        observer_bandwidth: npt.ArrayLike | None = None,
        only: npt.ArrayLike | None = None,
    ) -> None:
        """Put every piece of state back to a defined start, per simulation.

        MuJoCo's data (at rest at q0, time 0, no applied wrench, warnings cleared), the model's
        payload, the servo (integrator, filter, slew limiter at q0), the event cursor, the
        divergence status and the noise generators.

        Args:
            q0: initial joint positions, shape (n,) or (R, n) [rad] (R: the simulations reset).
            seeds: the noise generators' seeds, shape (R,); default their indices.
            gains: per-simulation (kp, ki, kd), each (N, n), or one PIDGains; default the spec's.
            payload_kg: the plant's ``payload`` mass [kg] per simulation, (R,) (a solid sphere,
                :func:`ikservo.models.loader.payload_inertia`); needs ``own_models`` and a payload
                body.
            filter_tau: the derivative filter's time constant [s] per simulation, shape (N,) or
                a scalar; default the servo configuration's.
            anti_windup: the anti-windup mode per simulation, N names; default the servo
                configuration's.
            observer_bandwidth: the disturbance observer's bandwidth [Hz] per simulation, (N,)
                or a scalar (0: off for that simulation); default the spec's (ignored without an
                observer).
            only: reset just these simulations (indices (R,)), the others running on (a vector
                env's autoreset); gains, filter, modes and the tick count (events' clock) stay.
        """
        rows = (
            np.arange(self.nsim)
            if only is None
            else self._rows(only, gains, filter_tau, anti_windup, observer_bandwidth)
        )
        start = np.broadcast_to(np.asarray(q0, dtype=np.float64), (rows.size, self.spec.chain.n))
        if not np.all(np.isfinite(start)):
            raise ConfigError("reset: q0 must be finite")
        seed_list = rows if seeds is None else np.asarray(seeds, dtype=np.int64)
        if seed_list.shape != rows.shape:
            raise ConfigError(f"reset: give {rows.size} seeds, got shape {seed_list.shape}")
        for i, q in zip(rows, start, strict=True):
            mujoco.mj_resetData(self._model(i), self.datas[i])
            self.datas[i].qpos[self.wiring.qpos_adr] = q
            if self.models:
                self.models[i].body_mass[:] = self._shared.body_mass
                self.models[i].body_inertia[:] = self._shared.body_inertia
        if payload_kg is not None:
            masses = np.broadcast_to(np.asarray(payload_kg, np.float64), rows.shape)
            sims.set_payload(self.models, self._shared, rows, masses)
        for i in rows:
            if self.models:
                mujoco.mj_setConst(self.models[i], self._scratch[i])
            if self._nominal:
                mujoco.mj_resetData(self.spec.nominal, self._nominal[i])
        if only is None:
            self.servo.set_gains(self.spec.gains if gains is None else gains)
            self.servo.set_filter(self.spec.servo.filter_tau if filter_tau is None else filter_tau)
            sims.set_anti_windup(self.modes.anti_windup, self.servo.anti_windup_code, anti_windup)
            if self.spec.observer.on:
                sims.set_observer(self.observer_params, self.spec, observer_bandwidth)
            self.servo.reset(start)
            self.tick = 0
        else:
            self.servo.reset(start, rows)
        self.observer.ticks[rows] = 0
        self.observer.torque[rows] = 0.0
        status: tuple[npt.NDArray[Any], ...] = self.status
        for field_, value in zip(status, (-1, 0, 0, 0, 0, 1), strict=True):
            field_[rows] = value  # diverged, code, detail, cursor, warnings, alive
        for i, s in zip(rows, seed_list, strict=True):
            self._rngs[i] = np.random.default_rng(int(s))

    def _rows(self, only: npt.ArrayLike, *settings: object) -> tick.Index:
        """The simulations a partial reset names (it keeps gains, filters and modes)."""
        rows = np.asarray(only, dtype=np.int64).reshape(-1)
        if rows.size != np.unique(rows).size or np.any((rows < 0) | (rows >= self.nsim)):
            raise ConfigError(f"reset: only must name distinct simulations 0..{self.nsim - 1}")
        if any(x is not None for x in settings) or self.spec.events.tick.size:
            raise ConfigError(
                "reset: a partial reset (only) takes no gains, filter_tau, anti_windup, "
                "observer_bandwidth or events"
            )
        return rows

    def _model(self, i: int) -> mujoco.MjModel:
        return self.models[i] if self.models else self._shared

    def _noise(self, rows: int, out: Noise | None = None) -> Noise:
        """Draw the next ``rows`` ticks of sensor noise of every simulation, (N, rows, n) each."""
        n = self.spec.chain.n
        if not self.spec.noise:
            return Noise(np.zeros((self.nsim, 0, n)), np.zeros((self.nsim, 0, n)))
        if out is None:
            out = Noise(np.zeros((self.nsim, rows, n)), np.zeros((self.nsim, rows, n)))
        return sims.draw_noise(self._rngs, self.spec.noise, out)

    def _table(
        self,
        sp: Setpoints,
        noise: Noise,
        out: tuple[Trace, ServoTerms, Trace],
        span: Span,
        track: NominalTrack | None = None,
    ) -> kernel.Table:
        """The kernel's table for calls of the span's ticks, on these buffers."""
        spec = self.spec
        return kernel.pack(Call(
            FUNCTIONS, self.dims, span, self.plant, self.wiring, spec.events, self.servo.params,
            self.servo.state, self.modes, self.status, sp, noise, out[0], out[1],
            self.observer_params, self.observer, out[2], self._measured, track or self._no_track,
        ))  # fmt: skip

    def run(
        self,
        setpoints: Setpoints,
        progress: Progress | None = None,
        along: NominalTrack | None = None,
    ) -> PlannedRun:
        """The fast path: run the K planned ticks of ``setpoints`` (K, n) from the reset state.

        No physics step follows the last tick. The compiled kernel runs in chunks, so Ctrl-C
        and ``progress`` (called with the fraction done) get a turn about every 0.3 s.

        Args:
            setpoints: the ticks' setpoints, (K, n) each.
            progress: called with the fraction done.
            along: the nominal model linearised along these ticks (``Plan.nominal_track``): the
                disturbance observer reads it instead of running the nominal model at the
                measured state each tick (nearly the same estimate: see
                :mod:`ikservo.controllers.nominal_track`). None: the forward pass.

        Raises:
            ConfigError: a loop not reset, or a track of other ticks or another model.
        """
        if self.tick != 0:
            raise ConfigError("run() starts from a reset loop; call reset() first")
        K, n = setpoints.q.shape
        if along is not None and self.spec.observer.on:
            nv = self._no_track.drift.shape[1]
            if along.drift.shape != (K, nv) or along.q.shape != (K, n):
                raise ConfigError(
                    f"run: the nominal track has {along.drift.shape[0]} ticks of "
                    f"{along.drift.shape[1]} dofs, the run {K} ticks of {nv}"
                )
        else:
            along = None
        trace, terms = sims.outputs(self.nsim, K, n)
        none = Trace(np.zeros((0, 1, n)), np.zeros((0, 1, n)))
        sp = Setpoints(*(_floats(x) for x in setpoints))
        chunk = max(1, _CHUNK_STEPS // self.nsim)
        span = Span(chunk, K, K - 1, 0, 0.0, self.spec.max_joint_speed)
        table = self._table(sp, self._noise(K), (trace, terms, none), span, along)
        for k0 in range(0, K, chunk):
            kernel.run(table.rows, k0, self._threads and use_threads())
            if progress is not None:
                progress(min(k0 + chunk, K) / K)
        self.tick = K
        return PlannedRun(trace, terms)

    def step(self, setpoints: Setpoints, ticks: int = 1) -> LoopState:
        """Run ``ticks`` servo ticks with one setpoint per simulation; return the state after.

        Args:
            setpoints: q, q̇ (the D reference) and τ_ff per simulation, each (N, n), or (n,) for
                every simulation; over several ticks the position is held to first order,
                q_des = q + q̇·(t − t_0). They are copied into :attr:`inputs` (which a caller
                may also fill in place and pass). Fastest as C-ordered float64 arrays (N, n):
                the compiled call copies those itself; other forms are copied first, as
                ``np.copyto`` takes them.
            ticks: servo ticks to run (each followed by its physics substeps).

        Returns:
            The state after the ticks. Its arrays are this loop's buffers: copy them to keep
            them past the next call.

        Raises:
            ConfigError: setpoints of another shape, or ticks not an integer ≥ 1.
        """
        step = self._steps.get(ticks) or self._prepare(ticks)
        if step.noise is not None:
            self._noise(ticks, step.noise)
        threads, T = self._threads and use_threads(), step.table.rows
        if setpoints is self.inputs or not kernel.take(T, self.tick, setpoints, threads):
            if setpoints is not self.inputs:
                copy_setpoints(self.inputs, setpoints)
            kernel.run(T, self.tick, threads)
        self.tick += ticks
        # tuple.__new__ skips the NamedTuple's own __new__ in Python (a third of its cost)
        return _new_tuple(LoopState, (*step.state, self.tick))

    def _prepare(self, ticks: int) -> PreparedStep:
        """What a step of ``ticks`` ticks calls: its buffers and the kernel's table."""
        if not isinstance(ticks, int | np.integer) or ticks < 1:
            raise ConfigError(f"step: ticks must be an integer >= 1, got {ticks!r}")
        buf = sims.buffers(self.nsim, int(ticks), self.spec.chain.n, bool(self.spec.noise))
        spec = self.spec
        span = Span(int(ticks), sims.NEVER, sims.NEVER, 1, spec.servo.dt, spec.max_joint_speed)
        step = PreparedStep(
            self._table(self.inputs, buf.noise, buf.out, span),
            buf.noise if self.spec.noise else None,
            (buf.q, buf.qd, buf.terms, buf.trace, self._alive),
        )
        self._steps[ticks] = step
        return step

    def reason(self, i: int) -> str:
        """Why simulation i stopped, in words ("" while it runs)."""
        st = self.status
        k = int(st.diverged[i])
        if k < 0:
            return ""
        t = k * self.spec.servo.dt
        if st.code[i] == tick.MUJOCO_WARNING:
            name = mujoco.mjtWarning(int(st.detail[i])).name
            return f"MuJoCo warning {name} at t = {t:.3f} s: MuJoCo reset the simulation"
        bound = self.spec.max_joint_speed
        return f"diverged at t = {t:.3f} s: joint speed {st.detail[i]:.3g} rad/s (bound {bound:g})"
