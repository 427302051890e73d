"""The closed loop's simulations seen from the compiled tick: addresses, buffers, threads, noise.

Helpers of :class:`sim.closed_loop.ClosedLoop` that know MuJoCo's structs and the kernel's records
(:mod:`sim._tick`): the address table of N simulations, the per-step output buffers, the threads
that run blocks of simulations, per-simulation payload masses, and sensor noise draws.
"""

from __future__ import annotations

import itertools
import os
import threading
from collections.abc import Callable, Sequence
from typing import NamedTuple

import mujoco
import numpy as np
import numpy.typing as npt

from controllers._mujoco_c import address, warning_address
from controllers.pid import ServoTerms
from models.errors import ConfigError
from models.loader import payload_inertia
from sim import _tick as tick
from sim._tick import Noise, Trace

Array = npt.NDArray[np.float64]
Index = npt.NDArray[np.int64]
NEVER = 2**62  # a tick that never comes: online ticks always step the physics


def plant_of(
    models: Sequence[mujoco.MjModel], datas: Sequence[mujoco.MjData],
    scratch: Sequence[mujoco.MjData], nominal: mujoco.MjModel | None,
    nominal_datas: Sequence[mujoco.MjData],
) -> tick.Plant:  # fmt: skip
    """The kernel's address table of N simulations (the objects must outlive its use)."""

    def column(values: Sequence[int]) -> Index:
        return np.array(values, dtype=np.int64)

    none = [0] * len(datas)
    nom = nominal_datas
    return tick.Plant(
        model=column([m._address for m in models]),
        data=column([x._address for x in datas]),
        qpos=column([address(x.qpos) for x in datas]),
        qvel=column([address(x.qvel) for x in datas]),
        ctrl=column([address(x.ctrl) for x in datas]),
        xfrc=column([address(x.xfrc_applied) for x in datas]),
        warning=column([warning_address(x) for x in datas]),
        body_mass=column([address(m.body_mass) for m in models]),
        body_inertia=column([address(m.body_inertia) for m in models]),
        scratch=column([x._address for x in scratch]),
        nominal_model=column([nominal._address] * len(datas) if nominal else none),
        nominal_data=column([x._address for x in nom] if nom else none),
        nominal_qpos=column([address(x.qpos) for x in nom] if nom else none),
        nominal_qvel=column([address(x.qvel) for x in nom] if nom else none),
        nominal_bias=column([address(x.qfrc_bias) for x in nom] if nom else none),
    )


class Buffers(NamedTuple):
    """What a step of ``ticks`` ticks writes, reused from step to step.

    Attributes:
        trace: the true state each tick began with, (N, ticks, n) each.
        terms: the servo's torque and terms per tick, (N, ticks, n) each.
        now: the state after the step, (N, 1, n) each.
        noise: the step's sensor noise, (N, ticks, n) each (ticks 0 without noise).
        q: the state after the step, views of ``now``, (N, n).
        qd: likewise the velocities.
        out: (trace, terms, now): what the kernel writes.
    """

    trace: Trace
    terms: ServoTerms
    now: Trace
    noise: Noise
    q: Array
    qd: Array
    out: tuple[Trace, ServoTerms, Trace]


def outputs(nsim: int, rows: int, n: int) -> tuple[Trace, ServoTerms]:
    """A trace and servo terms of ``rows`` ticks for every simulation, (N, rows, n) each."""
    q, qd, tau, p, i, d, ff, sat = (np.empty((nsim, rows, n)) for _ in range(8))
    return Trace(q, qd), ServoTerms(tau, p, i, d, ff, sat)


def buffers(nsim: int, ticks: int, n: int, noisy: bool) -> Buffers:
    """Fresh :class:`Buffers` for steps of ``ticks`` ticks."""
    trace, terms = outputs(nsim, ticks, n)
    now = Trace(np.empty((nsim, 1, n)), np.empty((nsim, 1, n)))
    rows = ticks if noisy else 0
    noise = Noise(np.zeros((nsim, rows, n)), np.zeros((nsim, rows, n)))
    return Buffers(trace, terms, now, noise, now.q[:, 0], now.qd[:, 0], (trace, terms, now))


def blocks(nsim: int) -> list[tuple[int, int]]:
    """Disjoint blocks of simulations, one per core (at most one per simulation)."""
    threads = min(nsim, os.cpu_count() or 1)
    edges = np.linspace(0, nsim, threads + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in itertools.pairwise(edges)]


class _Worker:
    """A thread that runs one job when told, handed over with two locks.

    Cheaper than a pool's queue and future: a one-tick step of 64 simulations waits for it
    every tick.
    """

    def __init__(self) -> None:
        self._go, self._done = threading.Lock(), threading.Lock()
        self._go.acquire()
        self._done.acquire()
        self._job: tuple[Callable[..., object], tuple[object, ...]] | None = None
        self._error: BaseException | None = None
        threading.Thread(target=self._serve, name="ikservo-loop", daemon=True).start()

    def _serve(self) -> None:
        while True:
            self._go.acquire()
            assert self._job is not None
            fn, args = self._job
            try:
                fn(*args)
            except BaseException as error:  # handed to the caller in join()
                self._error = error
            self._done.release()

    def start(self, fn: Callable[..., object], *args: object) -> None:
        self._job = fn, args
        self._go.release()

    def join(self) -> None:
        """Wait for the job (even through Ctrl-C: the arrays it writes must stay put)."""
        try:
            self._done.acquire()
        except BaseException:
            self._done.acquire()
            raise
        error, self._error = self._error, None
        if error is not None:
            raise error


_WORKERS: list[_Worker] = []
_WORKERS_BUSY = threading.Lock()  # one caller at a time uses the workers


def _after_fork() -> None:
    """A forked child has none of the parent's threads: it starts its own workers."""
    global _WORKERS_BUSY
    _WORKERS.clear()
    _WORKERS_BUSY = threading.Lock()


os.register_at_fork(after_in_child=_after_fork)


def run_blocks(
    entry: Callable[..., object], rows: Index, ints: Sequence[Index], reals: Array
) -> None:
    """``entry(rows, ints[i], reals)`` for every block i.

    Block 0 runs in this thread, each other one in a worker thread of its own (started on first
    use; :func:`blocks` makes one block per core).
    """
    with _WORKERS_BUSY:
        while len(_WORKERS) < len(ints) - 1:
            _WORKERS.append(_Worker())
        workers = _WORKERS[: len(ints) - 1]
        for worker, block in zip(workers, ints[1:], strict=True):
            worker.start(entry, rows, block, reals)
        try:
            entry(rows, ints[0], reals)
        finally:
            errors = []
            for worker in workers:  # every one, so that none is left running into the next call
                try:
                    worker.join()
                except BaseException as error:
                    errors.append(error)
            if errors:
                raise errors[0]


def set_payload(
    models: Sequence[mujoco.MjModel], shared: mujoco.MjModel, rows: Index, masses: Array
) -> None:
    """Give these simulations' ``payload`` body its mass [kg] (call mj_setConst after).

    Raises:
        ConfigError: no per-simulation models, no payload body, or a mass not finite and > 0.
    """
    if not models:
        raise ConfigError("reset: payload_kg per simulation needs LoopSpec(own_models=True)")
    body = mujoco.mj_name2id(shared, mujoco.mjtObj.mjOBJ_BODY, "payload")
    if body < 0:
        raise ConfigError("reset: payload_kg needs a model loaded with a payload body")
    if not (np.all(np.isfinite(masses)) and np.all(masses > 0)):
        raise ConfigError(f"reset: payload_kg must be finite and > 0, got {masses.tolist()}")
    for i, mass in zip(rows, masses, strict=True):
        models[i].body_mass[body] = mass
        models[i].body_inertia[body] = payload_inertia(float(mass))


def draw_noise(
    rngs: Sequence[np.random.Generator], sources: Sequence[tuple[float, float]], out: Noise
) -> Noise:
    """Fill ``out`` (N, rows, n each) with the next ticks of every simulation's sensor noise.

    Simulation i draws from ``rngs[i]``: per source, the positions [rad], then the velocities
    [rad/s], ``rows`` ticks each.
    """
    q, qd = out
    q[:], qd[:] = 0.0, 0.0
    rows, n = q.shape[1], q.shape[2]
    for i, rng in enumerate(rngs):
        for position_std, velocity_std in sources:
            q[i] += rng.normal(0.0, position_std, (rows, n))
            qd[i] += rng.normal(0.0, velocity_std, (rows, n))
    return out
