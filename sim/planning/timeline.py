"""The run's clock, built once in the plan: the three rates, the tick times and the phase windows.

Physics, servo and IK run at periods that nest (dm_control's ``control_timestep`` rule): the servo
period is a whole number of physics steps, the IK period a whole number of servo periods. A run has
three phases: the approach (a joint-space move onto the path's start), the path, and a hold at its
end pose. Everything downstream (loop, metrics, report, recording) reads the times and windows
from here; nobody re-derives a dt by differencing times.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ikservo.sim.scenario.schema import FieldError

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Rates:
    """Physics, servo and IK periods [s] and how they nest.

    Attributes:
        physics_dt: the MuJoCo timestep [s].
        servo_dt: the servo period [s], ``substeps`` physics steps.
        ik_dt: the IK period [s], ``servo_per_ik`` servo periods.
        substeps: physics steps per servo update.
        servo_per_ik: servo updates per IK tick.
    """

    physics_dt: float
    servo_dt: float
    ik_dt: float
    substeps: int
    servo_per_ik: int


def whole_multiple(slow: float, fast: float) -> int | None:
    """How many periods ``fast`` [s] make ``slow`` [s]; None unless a whole number >= 1.

    The one test of "divides evenly" (within 1e-9 relative, for periods written in decimal).
    """
    ratio = slow / fast
    if not (
        math.isfinite(ratio) and abs(ratio - round(ratio)) <= 1e-9 * ratio and round(ratio) >= 1
    ):
        return None
    return round(ratio)


def _multiple(slow: float, fast: float, what: str) -> int:
    n = whole_multiple(slow, fast)
    if n is None:
        raise FieldError(f"rates.{what}", f"{slow:g} s is not a whole multiple of {fast:g} s")
    return n


def nest_rates(physics_dt: float, servo_dt: float, ik_dt: float) -> Rates:
    """Check that the periods [s] nest and return them.

    Raises:
        FieldError: ``rates.servo_dt`` or ``rates.ik_dt``, not a whole multiple of the faster
            period (the caller says where the rates came from).
    """
    return Rates(
        physics_dt, servo_dt, ik_dt, _multiple(servo_dt, physics_dt, "servo_dt"),
        _multiple(ik_dt, servo_dt, "ik_dt"),
    )  # fmt: skip


@dataclass(frozen=True)
class Window:
    """A span of the run, [start_s, end_s) (the last window includes its end).

    Attributes:
        name: ``"approach"``, ``"path"``, ``"hold"``, ``"tracking"`` (path and hold: what the
            path-window metrics cover) or ``"whole_run"``.
        start_s: first instant [s].
        end_s: end [s].
    """

    name: str
    start_s: float
    end_s: float

    def mask(self, t: Array, end: float) -> npt.NDArray[np.bool_]:
        """Which of the times t (K,) [s] fall in the window; ``end`` is the run's last instant."""
        inside: npt.NDArray[np.bool_] = t >= self.start_s
        if self.end_s < end:
            inside &= t < self.end_s
        return inside


@dataclass(frozen=True)
class Timeline:
    """Tick times, rates and phase windows of one run.

    Attributes:
        rates: the periods.
        t_servo: servo tick times [s], shape (K,).
        t_ik: IK tick times [s], shape (K_ik,).
        ik_index: the IK tick each servo tick follows, shape (K,).
        approach: from t = 0 to the path's start.
        path: the path itself.
        hold: from the path's end to the end of the run.
        tracking: the path and the hold: the window of the tracking metrics.
        whole_run: every tick.
    """

    rates: Rates
    t_servo: Array
    t_ik: Array
    ik_index: npt.NDArray[np.int64]
    approach: Window
    path: Window
    hold: Window
    tracking: Window
    whole_run: Window

    @property
    def end_s(self) -> float:
        """The last instant of the run [s]."""
        return float(self.t_servo[-1])

    def servo_mask(self, window: Window) -> npt.NDArray[np.bool_]:
        """Which servo ticks fall in ``window``, shape (K,)."""
        return window.mask(self.t_servo, self.end_s)

    def ik_mask(self, window: Window) -> npt.NDArray[np.bool_]:
        """Which IK ticks fall in ``window``, shape (K_ik,)."""
        return window.mask(self.t_ik, self.end_s)


def build_timeline(rates: Rates, total_s: float, approach_s: float, path_s: float) -> Timeline:
    """Return the timeline of a run of ``total_s`` [s]: approach, path of ``path_s`` [s], hold.

    Args:
        rates: the nested periods.
        total_s: simulated time [s].
        approach_s: duration of the approach [s].
        path_s: duration of the path [s].
    """
    t_ik: Array = np.arange(round(total_s / rates.ik_dt) + 1, dtype=np.float64) * rates.ik_dt
    ticks = round(t_ik[-1] / rates.servo_dt) + 1
    t_servo: Array = np.arange(ticks) * rates.servo_dt
    ik_index = np.minimum(np.arange(ticks) // rates.servo_per_ik, t_ik.size - 1).astype(np.int64)
    end = float(t_servo[-1])
    path_end = approach_s + path_s
    return Timeline(
        rates=rates,
        t_servo=t_servo,
        t_ik=t_ik,
        ik_index=ik_index,
        approach=Window("approach", 0.0, approach_s),
        path=Window("path", approach_s, path_end),
        hold=Window("hold", path_end, max(end, path_end)),
        tracking=Window("tracking", approach_s, end),
        whole_run=Window("whole_run", 0.0, end),
    )
