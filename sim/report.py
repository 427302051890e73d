"""Summaries and pictures of a recording, read back from the file alone (no viewer needed).

:func:`summary` gives the per-joint table of ``ikservo inspect``; :func:`write_pngs` draws the
PNGs of ``ikservo report`` with matplotlib: EE error over time, per-joint error, torques with
their limits, and the desired against the actual tool path in three projections.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from sim.recording import Recorded

Array = npt.NDArray[np.float64]


def _joints(rec: Recorded) -> list[str]:
    return sorted({p.split("/")[2] for p in rec.series if p.startswith("/joints/")})


def _tracking(rec: Recorded) -> npt.NDArray[np.bool_]:
    """Ticks of the path and hold (after the approach), as the metrics count them."""
    approach = tomllib.loads(rec.scenario).get("trajectory", {}).get("approach_time", 0.0)
    mask: npt.NDArray[np.bool_] = rec.t >= approach
    return mask


def _step_mean(t: Array, sparse: Array) -> float:
    """Mean over the ticks of a piecewise-constant series sent only where it changes."""
    known = np.isfinite(sparse)
    index = np.searchsorted(t[known], t, side="right") - 1  # the last value sent at or before t
    return float(np.mean(sparse[known][np.clip(index, 0, None)]))


def summary(rec: Recorded) -> dict[str, Any]:
    """Per-joint error RMS and max [rad], saturation fraction and last gains, from the series."""
    on = _tracking(rec)
    rows = []
    for j in _joints(rec):
        error = rec.series[f"/joints/{j}/error"][on, 0]
        gains = rec.series[f"/joints/{j}/gains"]
        last = gains[np.flatnonzero(np.isfinite(gains[:, 0]))[-1]]
        rows.append(
            {
                "joint": j,
                "error_rms_rad": float(np.sqrt(np.nanmean(error**2))),
                "error_max_rad": float(np.nanmax(np.abs(error))),
                "saturation_fraction": _step_mean(
                    rec.t, rec.series[f"/joints/{j}/saturated"][:, 0]
                ),
                "kp": float(last[0]),
                "ki": float(last[1]),
                "kd": float(last[2]),
            }
        )
    position = rec.series["/ee/position_error"][on, 0]
    return {
        "recording_id": rec.recording_id,
        "ee_position_rms_m": float(np.sqrt(np.nanmean(position**2))),
        "ee_position_max_m": float(np.nanmax(position)),
        "joints": rows,
        "metrics": rec.metrics,
        "versions": rec.versions.splitlines(),
    }


def format_summary(s: dict[str, Any]) -> str:
    """The table ``ikservo inspect`` prints."""
    m = s["metrics"]
    lines = [
        f"recording {s['recording_id']}  ({', '.join(s['versions'][:2])})",
        f"EE position error from the file: RMS {s['ee_position_rms_m'] * 1e3:.4f} mm, "
        f"max {s['ee_position_max_m'] * 1e3:.4f} mm",
        f"recorded metrics: realtime factor {m.get('realtime_factor') or 0:.1f}, "
        f"IK failures {m.get('ik_failures')}, diverged {m.get('diverged')}",
        f"{'joint':<6} {'err RMS mrad':>12} {'err max mrad':>12} {'saturated':>9} "
        f"{'kp':>10} {'ki':>11} {'kd':>9}",
    ]
    for r in s["joints"]:
        lines.append(
            f"{r['joint']:<6} {r['error_rms_rad'] * 1e3:12.4f} {r['error_max_rad'] * 1e3:12.4f} "
            f"{r['saturation_fraction']:9.1%} {r['kp']:10.2f} {r['ki']:11.2f} {r['kd']:9.3f}"
        )
    return "\n".join(lines)


def write_pngs(rec: Recorded, folder: Path) -> list[Path]:
    """Draw the report's PNGs into ``folder``; return their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    t, joints, out = rec.t, _joints(rec), []

    def save(fig: Any, name: str) -> None:
        fig.tight_layout()
        fig.savefig(folder / name, dpi=110)
        plt.close(fig)
        out.append(folder / name)

    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    a.plot(t, rec.series["/ee/position_error"][:, 0] * 1e3)
    a.set_ylabel("position error [mm]")
    b.plot(t, rec.series["/ee/orientation_error"][:, 0] * 1e3)
    b.set_ylabel("orientation error [mrad]")
    b.set_xlabel("time [s]")
    save(fig, "ee_error.png")

    fig, ax = plt.subplots(figsize=(8, 4))
    for j in joints:
        ax.plot(t, rec.series[f"/joints/{j}/error"][:, 0] * 1e3, label=j)
    ax.set_ylabel("joint error q - q_des [mrad]")
    ax.set_xlabel("time [s]")
    ax.legend(ncol=len(joints))
    save(fig, "joint_error.png")

    fig, axes = plt.subplots(len(joints), 1, figsize=(8, 1.6 * len(joints)), sharex=True)
    for ax, j in zip(np.atleast_1d(axes), joints, strict=True):
        ax.plot(t, rec.series[f"/joints/{j}/torque"][:, 0], label="torque")
        limit = rec.series[f"/joints/{j}/torque_limits"]
        for column in (0, 1):
            line = np.interp(
                t, t[np.isfinite(limit[:, column])], limit[np.isfinite(limit[:, column]), column]
            )
            ax.plot(t, line, "r--", lw=0.8, label="limits" if column == 0 else None)
        ax.set_ylabel(f"{j} [N.m]")
    np.atleast_1d(axes)[0].legend(loc="upper right")
    np.atleast_1d(axes)[-1].set_xlabel("time [s]")
    save(fig, "torques.png")

    fig, axes = plt.subplots(1, 3, figsize=(12, 4))
    desired, actual = rec.paths["desired_path"], rec.paths["actual_path"]
    for ax, (i, k), label in zip(axes, ((0, 1), (0, 2), (1, 2)), ("xy", "xz", "yz"), strict=True):
        ax.plot(desired[:, i], desired[:, k], lw=2, alpha=0.6, label="desired")
        ax.plot(actual[:, i], actual[:, k], "--", lw=1, label="actual")
        ax.set_xlabel(f"{label[0]} [m]")
        ax.set_ylabel(f"{label[1]} [m]")
        ax.set_aspect("equal", adjustable="datalim")
    axes[0].legend()
    save(fig, "path.png")
    return out
