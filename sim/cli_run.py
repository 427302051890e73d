"""``ikservo run`` and ``ikservo list``: headless scenario runs from the shell.

``run`` validates everything before it writes anything, then writes ``DIR/metrics.json``,
``DIR/recording.rrd`` and ``DIR/scenario.toml`` into a temporary folder that replaces DIR only
when complete, so a failed run never leaves half-written output. Exit 0 on success, 1 when a
simulation diverged, 2 for bad input.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from models.errors import ConfigError

if TYPE_CHECKING:
    _SubParsers = argparse._SubParsersAction[Any]
else:
    _SubParsers = argparse._SubParsersAction

EXIT_OK, EXIT_DIVERGED = 0, 1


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


_OURS = {"metrics.json", "scenario.toml", "report"}


def _check_replaceable(out: Path) -> None:
    """Refuse to replace a folder that is not an earlier run (it would be deleted)."""
    if not out.exists():
        return
    if not out.is_dir():
        raise ConfigError(f"--out {out}: exists and is not a folder")
    names = {p.name for p in out.iterdir()}
    foreign = {
        n
        for n in names
        if n not in _OURS and not (n.startswith("recording") and n.endswith(".rrd"))
    }
    if foreign:
        listed = ", ".join(sorted(foreign)[:3])
        raise ConfigError(
            f"--out {out}: holds files that are not an ikservo run ({listed}); "
            "give an empty or a new folder"
        )


def _finite(x: Any) -> Any:
    """Replace NaN and infinities (not JSON) with None, recursively."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_finite(v) for v in x]
    return x


def _cmd_run(args: argparse.Namespace) -> int:
    from sim import metrics as metrics_mod
    from sim import recording
    from sim.loop import run
    from sim.plan import make_plan
    from sim.scenario import load_scenario, to_tables
    from sim.schema import dump_toml

    if args.seeds < 1:
        raise ConfigError(f"--seeds must be >= 1, got {args.seeds}")
    if args.connect is not None and (why := recording.url_error(args.connect)):
        raise ConfigError(f"--connect {args.connect}: {why}")
    scenario = load_scenario(args.scenario, args.set or [])
    started = time.perf_counter()
    plan = make_plan(scenario)
    plan_seconds = time.perf_counter() - started
    out = Path(args.out or Path("runs") / scenario.name)
    _check_replaceable(out)
    data = run(plan, args.seeds, _Bar(f"{scenario.name}"))
    seeds = [scenario.seed + i for i in range(args.seeds)]
    ids = [recording.new_recording_id() for _ in seeds]
    names = ["recording.rrd"] + [f"recording_seed{s}.rrd" for s in seeds[1:]]
    toml = dump_toml(to_tables(scenario))
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    tmp.chmod(0o755)
    try:
        record_start = time.perf_counter()
        paths: list[Path | None] = [tmp / n for n in names]
        live = {"connect": args.connect, "spawn": args.spawn}
        with recording.Recorder(data, toml, paths, ids, **live) as recorder:
            record_seconds = time.perf_counter() - record_start
            ee = metrics_mod.ee_track(data)  # Rerun encodes meanwhile
            per_sim = metrics_mod.compute(data, ee, plan_seconds)
            for m, rid, name in zip(per_sim, ids, names, strict=True):
                m["recording_id"], m["recording"] = rid, name
            record_start = time.perf_counter()
            recorder.finish(ee, per_sim)
        summary = _finite(metrics_mod.aggregate(per_sim))
        summary["recording_seconds"] = record_seconds + time.perf_counter() - record_start
        (tmp / "metrics.json").write_text(json.dumps(summary, indent=2) + "\n")
        (tmp / "scenario.toml").write_text(toml)
        if out.exists():
            shutil.rmtree(out)
        tmp.rename(out)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    if args.json:
        print(json.dumps(summary))
    else:
        _print_summary(summary, out)
    diverged = [m for m in per_sim if m["diverged"]]
    for m in diverged:
        print(f"ikservo: seed {m['seed']}: {m['divergence_reason']}", file=sys.stderr)
    return EXIT_DIVERGED if diverged else EXIT_OK


def _num(x: Any, scale: float = 1.0, spec: str = ".4f") -> str:
    return "n/a" if x is None else format(x * scale, spec)


def _print_summary(m: dict[str, Any], out: Path) -> None:
    print(
        f"EE position error: RMS {_num(m['ee_position_rms_m'], 1e3)} mm, "
        f"max {_num(m['ee_position_max_m'], 1e3)} mm; "
        f"orientation RMS {_num(m['ee_orientation_rms_rad'], spec='.2e')} rad"
    )
    print("joint error RMS [mrad]: " + ", ".join(_num(v, 1e3, ".3f") for v in m["joint_rms_rad"]))
    print(
        "torque saturation:      "
        + ", ".join(_num(v, 1.0, ".1%") for v in m["saturation_fraction"])
    )
    print(
        f"IK failures: {m['ik_failures']}; {m['simulated_seconds']:.2f} s simulated in "
        f"{m['wall_seconds']:.2f} s ({_num(m['realtime_factor'], spec='.1f')}x real time)"
    )
    print(f"wrote {out}/metrics.json, {out}/scenario.toml and {out}/recording.rrd")
    print(f"open it with: rerun {out}/recording.rrd  (or: ikservo inspect {out}/recording.rrd)")


def _cmd_list(args: argparse.Namespace) -> int:
    from sim.scenario import load_scenario, shipped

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
    return EXIT_OK


def add_run(sub: _SubParsers) -> None:
    """Register ``ikservo run`` and ``ikservo list``."""
    p = sub.add_parser("run", help="run a scenario headless; write metrics, recording, scenario")
    p.add_argument("scenario", help="scenario file, or the name of a shipped one (ikservo list)")
    p.add_argument("--out", help="output folder (default runs/NAME)")
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a scenario key, e.g. trajectory.radius=0.05",
    )
    p.add_argument(
        "--seeds", type=int, default=1, help="simulations in one batch, seeds seed..seed+N-1"
    )
    p.add_argument("--json", action="store_true", help="print the metrics JSON to stdout")
    p.add_argument(
        "--connect", metavar="URL", help="also stream to a Rerun viewer at this gRPC URL"
    )
    p.add_argument("--spawn", action="store_true", help="also start a local Rerun viewer")
    p.set_defaults(func=_cmd_run)
    lst = sub.add_parser("list", help="list the shipped scenarios")
    lst.add_argument("--json", action="store_true", help="print a JSON list")
    lst.set_defaults(func=_cmd_list)
