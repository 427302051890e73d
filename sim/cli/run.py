"""``ikservo run`` and ``ikservo list``: headless scenario runs from the shell.

``run`` is argument parsing, :func:`ikservo.sim.runs.api.run_scenario` and printing. By default each
run gets a new folder, ``runs/<name>/<UTC time>-<short id>/``, and ``runs/<name>/latest`` points at
it; ``--out DIR`` writes DIR, replacing it only when it holds an earlier run
(:mod:`ikservo.sim.runs.output`). Everything is checked before the first step is simulated. Exit 0
on success, 1 when a simulation diverged, 2 for bad input (one line, nothing written).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ikservo.models.errors import ConfigError

if TYPE_CHECKING:
    from ikservo.sim.runs.api import RunResult

    _SubParsers = argparse._SubParsersAction[Any]
else:
    _SubParsers = argparse._SubParsersAction

EXIT_OK, EXIT_DIVERGED = 0, 1
RUNS_DIR = "runs"  # the default policy's root: runs/<name>/<UTC time>-<id>/
_IMPORTED = time.perf_counter()


def _command_start() -> float:
    """When this command started, on the ``time.perf_counter()`` clock.

    In an ``ikservo`` process (the console script, ``python -m ikservo.sim.cli.main``) that is the
    process's start, read from ``/proc`` (10 ms ticks), so that the total covers the interpreter's
    start-up and the imports; without ``/proc``, this module's import. When ``main()`` is called
    from Python (a test, a script), the command starts now.
    """
    now = time.perf_counter()
    spec = getattr(sys.modules.get("__main__"), "__spec__", None)
    if (
        Path(sys.argv[0]).name != "ikservo"
        and getattr(spec, "name", None) != "ikservo.sim.cli.main"
    ):
        return now
    try:
        fields = Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()
        ticks = int(fields[19])  # field 22, starttime: clock ticks after boot
        age = time.clock_gettime(time.CLOCK_BOOTTIME) - ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, AttributeError):
        return _IMPORTED
    return now - max(age, now - _IMPORTED)


class _Bar:
    """A progress bar on stderr when it is a terminal; silent when piped."""

    def __init__(self, label: str) -> None:
        self.label, self.on = label, sys.stderr.isatty()

    def __call__(self, fraction: float) -> None:
        if self.on:
            filled = int(30 * fraction)
            sys.stderr.write(
                f"\r{self.label} [{'#' * filled}{'.' * (30 - filled)}] {fraction:4.0%}"
            )
            if fraction >= 1.0:
                sys.stderr.write("\n")
            sys.stderr.flush()


def _cmd_run(args: argparse.Namespace) -> int:
    started = _command_start()
    if args.seeds < 1:
        raise ConfigError(f"--seeds must be >= 1, got {args.seeds}")
    from ikservo.sim.runs.background_recording import BackgroundRecorder, serves

    wanted = serves(not args.no_record, args.connect, args.spawn)
    background = BackgroundRecorder.start() if wanted else None  # imports Rerun meanwhile
    with background or contextlib.nullcontext():
        from ikservo.sim.runs.api import run_scenario

        result = run_scenario(
            args.scenario,
            args.set or [],
            unset=args.unset or [],
            gains=args.gains,
            seeds=args.seeds,
            out=args.out,
            runs_dir=RUNS_DIR if args.out is None else None,
            record=not args.no_record,
            connect=args.connect,
            spawn=args.spawn,
            progress=_Bar(Path(args.scenario).stem),
            started=started,
            background=background,
        )
    m = result.metrics
    if args.json:
        print(json.dumps(m))
    else:
        _print_summary(m)
        _print_written(result)
    for warning in m.get("warnings") or []:
        text = warning if isinstance(warning, str) else json.dumps(warning)
        print(f"ikservo: warning: {text}", file=sys.stderr)
    for d in result.diverged:
        print(f"ikservo: seed {d['seed']}: {d['divergence_reason']}", file=sys.stderr)
    return EXIT_DIVERGED if result.diverged else EXIT_OK


def _num(x: Any, scale: float = 1.0, spec: str = ".4f") -> str:
    return "n/a" if x is None else format(x * scale, spec)


def _figure(m: dict[str, Any], key: str, scale: float, spec: str) -> str:
    """A top-level figure, with ± its std across seeds when there are several."""
    stats = (m.get("across_seeds") or {}).get(key)
    value = m[key]
    if value is None:
        return "n/a"
    text = format(value * scale, spec)
    if isinstance(stats, dict) and stats.get("std") is not None:
        text += f" ± {stats['std'] * scale:{spec}}"
    return text


def _print_summary(m: dict[str, Any]) -> None:
    w, whole = m["window"], m["whole_run"]
    seeds = len(m["seeds"])
    over = f" (mean ± std over {seeds} seeds)" if seeds > 1 else ""
    print(
        f"EE position error, path window t = {w['start_s']:g}-{w['end_s']:g} s{over}: "
        f"RMS {_figure(m, 'ee_position_rms_m', 1e3, '.4f')} mm, "
        f"max {_figure(m, 'ee_position_max_m', 1e3, '.4f')} mm"
    )
    if m["ee_orientation_rms_rad"] is None:
        print(f"EE orientation: not a whole-pose target (task: {m['task']})")
    else:
        print(
            f"EE orientation error, path window: RMS "
            f"{_figure(m, 'ee_orientation_rms_rad', 1.0, '.2e')} rad"
        )
    mean = " (mean over seeds)" if seeds > 1 else ""
    rms, peak = (_num(whole[k], 1e3) for k in ("ee_position_rms_m", "ee_position_max_m"))
    print(f"whole run t = 0-{w['end_s']:g} s{mean}: EE position RMS {rms} mm, max {peak} mm")
    joints = m["joints"]
    print("joint error RMS [mrad], path window: " + ", ".join(
        f"{j} {_num(v, 1e3, '.3f')}" for j, v in zip(joints, m["joint_rms_rad"], strict=True)
    ))  # fmt: skip
    print("torque saturation, whole run: " + ", ".join(
        f"{j} {_num(v, 1.0, '.1%')}" for j, v in zip(joints, m["saturation_fraction"], strict=True)
    ))  # fmt: skip
    print(f"IK failures: {m['ik_failures']}")
    print(_timing_line(m))


def _timing_line(m: dict[str, Any]) -> str:
    """The summary's time line: simulated against the whole command, then each phase [s]."""
    n, each = m["simulations"], m["simulated_seconds"]
    simulated = f"{each:.2f} s" if n == 1 else f"{n} simulations x {each:.2f} s = {n * each:.2f} s"
    phases = ("plan", "loop", "metrics", "recording")
    rest = m["total_seconds"] - sum(m[f"{p}_seconds"] for p in phases)
    loop = f" ({_num(m['loop_realtime_factor'], spec='.0f')}x real time)"
    named = [f"{p} {m[f'{p}_seconds']:.2f} s" + (loop if p == "loop" else "") for p in phases]
    return (
        f"time: {simulated} simulated in {m['total_seconds']:.2f} s in all "
        f"({_num(m['realtime_factor'], spec='.2f')}x real time): {', '.join(named)}, "
        f"start-up, imports and the rest {rest:.2f} s"
    )


def _print_written(result: RunResult) -> None:
    folder = result.folder
    if folder is None:
        return
    names = ", ".join(sorted(result.paths))
    latest = folder.parent / "latest"
    pointed = latest.is_symlink() and os.readlink(latest) == folder.name
    print(f"wrote {folder}/ ({names})" + (f"; {latest} points at it" if pointed else ""))
    if "recording.rrd" in result.paths:
        rrd = result.paths["recording.rrd"]
        print(f"open it with: rerun {rrd}  (or: ikservo inspect {rrd})")


def _cmd_list(args: argparse.Namespace) -> int:
    if args.models:
        models = _models()
        print(json.dumps(models) if args.json else _model_table(models))
        return EXIT_OK
    from ikservo.sim.scenario.scenario import load_scenario, shipped

    rows = []
    for name, path in sorted(shipped().items()):
        s = load_scenario(str(path))
        rows.append({"name": name, "model": s.model.name, "description": s.description})
    if args.json:
        print(json.dumps(rows))
    else:
        width = max(len(r["name"]) for r in rows)
        for r in rows:
            print(f"{r['name']:<{width}}  {r['description']}")
        print(f"\nmodels (ikservo list --models):\n{_model_table(_models())}")
    return EXIT_OK


def _models() -> list[dict[str, Any]]:
    """The shipped models: joints, their kinds, the closed-form family and the default IK task."""
    from ikservo.ik.chain import Chain
    from ikservo.ik.closed_form.dispatch import FAMILY_NAMES, closed_form_family
    from ikservo.ik.tracking.trajectory import default_task
    from ikservo.models.loader import available, load

    rows = []
    for name in available():
        chain = Chain.from_model(load(name).model)
        family = closed_form_family(chain)
        rows.append({
            "name": name,
            "joints": list(chain.joint_names),
            "kinds": "".join("R" if r else "P" for r in chain.revolute),
            "closed_form": None if family is None else FAMILY_NAMES[type(family)],
            "task": default_task(chain),
        })  # fmt: skip
    return rows


def _model_table(models: list[dict[str, Any]]) -> str:
    width = max(len(m["name"]) for m in models)
    return "\n".join(
        f"{m['name']:<{width}}  {len(m['joints'])} joints ({m['kinds']}), closed form: "
        f"{m['closed_form'] or 'none'}, task: {m['task']}"
        for m in models
    )


def add_run(sub: _SubParsers) -> None:
    """Register ``ikservo run`` and ``ikservo list``."""
    p = sub.add_parser("run", help="run a scenario headless; write metrics, recording, scenario")
    p.add_argument("scenario", help="scenario file, or the name of a shipped one (ikservo list)")
    p.add_argument(
        "--out",
        metavar="DIR",
        help="write the run into DIR, replacing DIR only if it holds an earlier run "
        "(default: a new folder runs/NAME/<UTC time>-<id>/, and runs/NAME/latest pointing at it)",
    )
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a scenario key, e.g. trajectory.radius=0.05",
    )
    p.add_argument(
        "--unset",
        action="append",
        metavar="KEY",
        help="remove a scenario key or table, e.g. servo.design (then its default applies)",
    )
    p.add_argument(
        "--gains",
        metavar="FILE",
        help="take the servo from a gains FILE (as `ikservo gains design` and `ikservo tune` "
        "write): its [servo.gains] replace the scenario's [servo.gains] or [servo.design], its "
        "other [servo] keys the scenario's (--set wins); refused if it names another model",
    )
    p.add_argument(
        "--seeds", type=int, default=1, help="simulations in one batch, seeds seed..seed+N-1"
    )
    p.add_argument("--no-record", action="store_true", help="write no Rerun recording")
    p.add_argument("--json", action="store_true", help="print the metrics JSON to stdout")
    p.add_argument(
        "--connect", metavar="URL", help="also stream to a Rerun viewer at this gRPC URL"
    )
    p.add_argument("--spawn", action="store_true", help="also start a local Rerun viewer")
    p.set_defaults(func=_cmd_run)
    lst = sub.add_parser("list", help="list the shipped scenarios, then the models")
    lst.add_argument("--json", action="store_true", help="print a JSON list (of the scenarios)")
    lst.add_argument(
        "--models",
        action="store_true",
        help="list the models only: joints (R hinge, P slide), closed form, default IK task",
    )
    lst.set_defaults(func=_cmd_list)
