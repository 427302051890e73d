"""Summaries and pictures of a recording, read back from the file alone (no viewer needed).

:func:`summary` gives what ``ikservo inspect`` prints, JSON-safe (None where a figure does not
exist); :func:`write_pngs` draws the PNGs of ``ikservo report`` with matplotlib: the end-effector
error, the joint errors, the torques against their limits, the worst joint's torque split into
its P, I, D and feedforward terms, and the desired against the actual tool path.

Windows come from the recording's ``meta/timeline`` (the plan's timeline): the figures of the
metrics cover the path window (the path and the hold, as in ``metrics.json``), saturation the
whole run; the plots over time show the whole run with the approach shaded, and the path plot the
path window. Every figure's title names the scenario, the seed and the window. Errors are drawn
in the unit their size calls for (µm or mm, µrad or mrad), so a 2 µm error is not a flat line.
"""

from __future__ import annotations

import tomllib
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ikservo.sim.metrics.schema import strict_json
from ikservo.sim.planning.timeline import Window
from ikservo.sim.recording import LIMITS_SHOWN_FROM, Recorded

Array = npt.NDArray[np.float64]
_PREFIXES = ((1.0, ""), (1e-3, "m"), (1e-6, "µ"), (1e-9, "n"))
_TERMS = ("torque", "P", "I", "D", "feedforward", "observer")  # columns of joints/<j>/torque


@dataclass(frozen=True)
class _Run:
    """What every figure and summary of one recording needs: its name, seed and windows."""

    name: str
    seed: Any
    t: Array
    tracking: Window
    whole_run: Window
    approach: Window | None

    @staticmethod
    def of(rec: Recorded) -> _Run:
        end = float(rec.t[-1])
        windows = rec.timeline.get("windows", {})  # none in files older than meta/timeline
        stored = {k: Window(k, w["start_s"], w["end_s"]) for k, w in windows.items()}
        whole = stored.get("whole_run", Window("whole_run", 0.0, end))
        name = tomllib.loads(rec.scenario).get("name", "?") if rec.scenario else "?"
        return _Run(
            name, rec.metrics.get("seed", "?"), rec.t, stored.get("tracking", whole), whole,
            stored.get("approach"),
        )  # fmt: skip

    def mask(self, window: Window) -> npt.NDArray[np.bool_]:
        """Which servo ticks fall in ``window``."""
        return window.mask(self.t, self.whole_run.end_s)

    def title(self, what: str, window: Window) -> str:
        """The title of a figure of ``what`` over ``window``: scenario, seed and window."""
        label = {"tracking": "path window", "whole_run": "whole run"}.get(window.name, window.name)
        span = f"{label} {window.start_s:.2f} to {window.end_s:.2f} s"
        if window is self.whole_run and self.approach is not None and self.approach.end_s > 0:
            span += f" (approach to {self.approach.end_s:.2f} s shaded)"
        return f"{self.name}, seed {self.seed}: {what}\n{span}"


def _joints(rec: Recorded) -> list[str]:
    return sorted({p.split("/")[2] for p in rec.series if p.startswith("/joints/")})


def _stat(kind: str, x: Array) -> float:
    """RMS, max or max |x| over the finite values of x; NaN where there are none."""
    x = x[np.isfinite(x)]
    if x.size == 0:
        return float("nan")
    if kind == "rms":
        return float(np.sqrt(np.mean(np.square(x))))
    return float(np.max(np.abs(x)) if kind == "max_abs" else np.max(x))


def _step_mean(t: Array, sparse: Array) -> float:
    """Mean over the ticks of a piecewise-constant series sent only where it changes."""
    known = np.isfinite(sparse)
    if not known.any():
        return float("nan")
    index = np.searchsorted(t[known], t, side="right") - 1  # the last value sent at or before t
    return float(np.mean(sparse[known][np.clip(index, 0, None)]))


def _last(rec: Recorded, path: str) -> float:
    values = rec.series.get(path, np.full((1, 1), np.nan))[:, 0]
    known = values[np.isfinite(values)]
    return float(known[-1]) if known.size else float("nan")


def _figures(rec: Recorded, run: _Run, window: Window) -> dict[str, Any]:
    """End-effector and joint error figures over one window."""
    on = run.mask(window)
    position = rec.series["/ee/position_error"][on, 0]
    return {
        "window": {"start_s": window.start_s, "end_s": window.end_s},
        "ee_position_rms_m": _stat("rms", position),
        "ee_position_max_m": _stat("max", position),
        "joints": [
            {
                "joint": j,
                "error_rms_rad": _stat("rms", rec.series[f"/joints/{j}/error"][on, 0]),
                "error_max_rad": _stat("max_abs", rec.series[f"/joints/{j}/error"][on, 0]),
            }
            for j in _joints(rec)
        ],
    }


def summary(rec: Recorded) -> dict[str, Any]:
    """What ``ikservo inspect`` shows, computed from the file's series; JSON-safe.

    The error figures cover the path window (``window``), as in ``metrics.json``, and again the
    whole run (``whole_run``); saturation fractions cover the whole run; gains are the last
    ones in force. NaN and infinities become None.
    """
    run = _Run.of(rec)
    out = _figures(rec, run, run.tracking)
    for row in out["joints"]:
        j = row["joint"]
        saturated = rec.series[f"/joints/{j}/saturated"][:, 0]
        row["saturation_fraction"] = _step_mean(rec.t, saturated)
        row |= {g: _last(rec, f"/joints/{j}/gains/{g}") for g in ("kp", "ki", "kd")}
    s = {"recording_id": rec.recording_id, "scenario": run.name, "seed": run.seed, **out}
    s |= {"whole_run": _figures(rec, run, run.whole_run), "metrics": rec.metrics}
    s["versions"] = rec.versions.splitlines()
    safe: dict[str, Any] = strict_json(s)
    return safe


def _num(x: float | None, scale: float, spec: str) -> str:
    return "n/a" if x is None else format(x * scale, spec)


def format_summary(s: dict[str, Any]) -> str:
    """The table ``ikservo inspect`` prints."""
    m, w = s["metrics"], s["window"]
    lines = [
        f"recording {s['recording_id']}  ({', '.join(s['versions'][:2])})",
        f"{s['scenario']}, seed {s['seed']}; errors over the path window "
        f"{w['start_s']:.2f} to {w['end_s']:.2f} s, saturation over the whole run",
        f"EE position error from the file: RMS {_num(s['ee_position_rms_m'], 1e3, '.4f')} mm, "
        f"max {_num(s['ee_position_max_m'], 1e3, '.4f')} mm "
        f"(whole run: max {_num(s['whole_run']['ee_position_max_m'], 1e3, '.4f')} mm)",
        f"recorded metrics: realtime factor {_num(m.get('realtime_factor'), 1, '.1f')}, "
        f"IK failures {m.get('ik_failures')}, diverged {m.get('diverged')}",
        f"{'joint':<6} {'err RMS mrad':>12} {'err max mrad':>12} {'saturated':>9} "
        f"{'kp':>10} {'ki':>11} {'kd':>9}",
    ]
    for r in s["joints"]:
        sat = "n/a" if r["saturation_fraction"] is None else f"{r['saturation_fraction']:.1%}"
        lines.append(
            f"{r['joint']:<6} {_num(r['error_rms_rad'], 1e3, '12.4f')} "
            f"{_num(r['error_max_rad'], 1e3, '12.4f')} {sat:>9} {_num(r['kp'], 1, '10.2f')} "
            f"{_num(r['ki'], 1, '11.2f')} {_num(r['kd'], 1, '9.3f')}"
        )
    return "\n".join(lines)


def scaled(values: Array, unit: str) -> tuple[float, str]:
    """The factor and unit (µm, mm, m; µrad, mrad, rad) that put the largest |value| in [1, 1000).

    Args:
        values: what will be drawn, in ``unit``; NaN ignored.
        unit: the SI unit of ``values`` ("m", "rad").
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all NaN
        peak = float(np.nanmax(np.abs(values))) if np.size(values) else float("nan")
    for size, prefix in _PREFIXES:
        if peak >= size:
            return 1.0 / size, prefix + unit
    return (1e9, "n" + unit) if peak > 0 else (1.0, unit)


def worst_joint(rec: Recorded) -> str:
    """The joint with the largest RMS error over the path window (the first if none has one)."""
    run = _Run.of(rec)
    rows = _figures(rec, run, run.tracking)["joints"]
    rms = [np.nan_to_num(r["error_rms_rad"], nan=-1.0) for r in rows]
    return str(rows[int(np.argmax(rms))]["joint"])


def figures(rec: Recorded) -> dict[str, Any]:
    """The report's matplotlib figures by file stem (close them when done)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run = _Run.of(rec)
    draw = {"ee_error": _ee_error, "joint_error": _joint_error, "torques": _torques,
            "torque_terms": _torque_terms, "path": _path}  # fmt: skip
    out = {name: f(plt, rec, run) for name, f in draw.items()}
    for fig in out.values():
        fig.tight_layout()
    return out


def write_pngs(rec: Recorded, folder: Path) -> list[Path]:
    """Draw the report's PNGs into ``folder``; return their paths."""
    drawn = figures(rec)
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for name, fig in drawn.items():
        fig.savefig(folder / f"{name}.png", dpi=110)
        plt.close(fig)
        out.append(folder / f"{name}.png")
    return out


def _note(ax: Any, text: str, color: str = "0.2") -> None:
    """A small note where it hides the least of the data (a legend entry without a line)."""
    from matplotlib.lines import Line2D

    ax.legend([Line2D([], [], ls="none")], [text], loc="best", handlelength=0, handletextpad=0,
              fontsize=7, labelcolor=color, framealpha=0.8)  # fmt: skip


def _over_time(run: _Run, axes: Any) -> None:
    """Shade the approach and label the time axis of stacked plots over the whole run."""
    for ax in np.atleast_1d(axes):
        if run.approach is not None and run.approach.end_s > 0:
            ax.axvspan(run.approach.start_s, run.approach.end_s, color="0.9", lw=0)
        ax.set_xlim(run.whole_run.start_s, run.whole_run.end_s)
    np.atleast_1d(axes)[-1].set_xlabel("time [s]")


def _ee_error(plt: Any, rec: Recorded, run: _Run) -> Any:
    position_only = rec.metrics.get("ee_orientation_rms_rad", 0.0) is None
    fig, axes = plt.subplots(1 if position_only else 2, 1, figsize=(8, 5), sharex=True)
    for ax, (entity, unit, what) in zip(
        np.atleast_1d(axes),
        (("position_error", "m", "position"), ("orientation_error", "rad", "orientation")),
        strict=False,
    ):
        values = rec.series[f"/ee/{entity}"][:, 0]
        factor, label = scaled(values, unit)
        ax.plot(run.t, values * factor)
        ax.set_ylabel(f"{what} error [{label}]")
        on = values[run.mask(run.tracking)] * factor
        _note(ax, f"path window: RMS {_stat('rms', on):.3g}, max {_stat('max', on):.3g} {label}")
    np.atleast_1d(axes)[0].set_title(run.title("end-effector error", run.whole_run))
    _over_time(run, axes)
    return fig


def _per_joint(plt: Any, joints: list[str]) -> tuple[Any, list[Any]]:
    """A figure of one plot per joint, stacked over a shared time axis."""
    fig, axes = plt.subplots(len(joints), 1, figsize=(8, 1.5 * len(joints) + 1), sharex=True)
    return fig, list(np.atleast_1d(axes))


def _joint_error(plt: Any, rec: Recorded, run: _Run) -> Any:
    joints = _joints(rec)
    fig, axes = _per_joint(plt, joints)
    for ax, j in zip(axes, joints, strict=True):
        error = rec.series[f"/joints/{j}/error"][:, 0]
        factor, label = scaled(error, "rad")  # each joint in the unit its error calls for
        ax.plot(run.t, error * factor, lw=0.8)
        ax.set_ylabel(f"{j} [{label}]")
    axes[0].set_title(run.title("joint error q - q_des", run.whole_run))
    _over_time(run, axes)
    return fig


def _torques(plt: Any, rec: Recorded, run: _Run) -> Any:
    """Each joint's torque on its own scale, its limits dashed when the torque comes near them."""
    joints = _joints(rec)
    fig, axes = _per_joint(plt, joints)
    for ax, j in zip(axes, joints, strict=True):
        tau = rec.series[f"/joints/{j}/torque"][:, 0]
        limit = _last(rec, f"/joints/{j}/torque_limits")
        peak = _stat("max_abs", tau)
        reach = max(peak, limit) if peak >= LIMITS_SHOWN_FROM * limit else peak
        factor, unit = scaled(np.array([reach]), "N·m")
        ax.plot(run.t, tau * factor, lw=0.9)
        ax.set_ylim(-1.15 * reach * factor or -1.0, 1.15 * reach * factor or 1.0)
        for sign in (1, -1):
            ax.axhline(sign * limit * factor, color="C3", ls="--", lw=0.9)
        if reach < limit:
            _note(ax, f"limits ±{limit:.4g} N·m off scale", color="C3")
        ax.set_ylabel(f"{j} [{unit}]")
    axes[0].set_title(run.title("joint torques and their limits (dashed)", run.whole_run))
    _over_time(run, axes)
    return fig


def _torque_terms(plt: Any, rec: Recorded, run: _Run) -> Any:
    """The worst joint's torque: total, feedforward and the observer's τ̂ above; P, I, D below."""
    j = worst_joint(rec)
    terms = rec.series[f"/joints/{j}/torque"]  # a sixth column: the observer's, when it ran
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for ax, columns in ((top, [0, 4, 5][: terms.shape[1] - 3]), (bottom, [1, 2, 3])):
        factor, unit = scaled(terms[:, columns], "N·m")
        for c in columns:
            ax.plot(run.t, terms[:, c] * factor, lw=1.2 if c == 0 else 0.9, label=_TERMS[c])
        ax.set_ylabel(f"[{unit}]")
        ax.legend(loc="best", ncol=len(columns), fontsize=8)
    kinds = "P, I, D, feedforward and observer" if terms.shape[1] > 5 else "P, I, D and feedforward"
    what = f"{j} torque and its {kinds} terms\n({j}: the largest RMS error over the"
    top.set_title(run.title(f"{what} path window)", run.whole_run))
    _over_time(run, (top, bottom))
    return fig


def _path(plt: Any, rec: Recorded, run: _Run) -> Any:
    """The tool paths over the path window, three projections, about the desired path's centre."""
    on = run.mask(run.tracking)
    desired = rec.paths["desired_path"][on[: len(rec.paths["desired_path"])]]
    actual = rec.paths["actual_path"][on[: len(rec.paths["actual_path"])]]
    centre = (desired.max(0) + desired.min(0)) / 2 if len(desired) else np.zeros(3)
    factor, unit = scaled(np.r_[desired - centre, actual - centre], "m")
    still = len(desired) > 0 and np.ptp(desired, axis=0).max() < 1e-9  # a pose held
    style = {"ls": "none", "marker": "x", "ms": 8} if still else {"lw": 2, "alpha": 0.6}
    fig, axes = plt.subplots(1, 3, figsize=(12, 4.4))
    for ax, (i, k) in zip(axes, ((0, 1), (0, 2), (1, 2)), strict=True):
        ax.plot(*((desired[:, [i, k]] - centre[[i, k]]) * factor).T, label="desired", **style)
        ax.plot(*((actual[:, [i, k]] - centre[[i, k]]) * factor).T, "--", lw=1, label="actual")
        for axis, c, setter in ((ax.xaxis, i, ax.set_xlabel), (ax.yaxis, k, ax.set_ylabel)):
            axis.set_major_locator(plt.MaxNLocator(5))
            sign = "-" if centre[c] >= 0 else "+"
            setter(f"{'xyz'[c]} {sign} {abs(centre[c]):.3f} m [{unit}]")
        ax.set_aspect("equal", adjustable="datalim")
    axes[0].legend()
    fig.suptitle(run.title("desired and actual tool path", run.tracking))
    return fig
