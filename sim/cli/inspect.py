"""``ikservo inspect RUN.rrd`` and ``ikservo report RUN_DIR``: runs read back from their files."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ikservo.models.errors import ConfigError, checked_path, shown_path
from ikservo.sim.metrics.schema import strict_json
from ikservo.sim.runs.files import output_folder

if TYPE_CHECKING:
    _SubParsers = argparse._SubParsersAction[Any]
else:
    _SubParsers = argparse._SubParsersAction


def _cmd_inspect(args: argparse.Namespace) -> int:
    from ikservo.sim import recording, report

    s = report.summary(recording.read(checked_path(args.recording)))
    print(json.dumps(strict_json(s)) if args.json else report.format_summary(s))
    return 0


def report_folder(rrd: Path) -> Path:
    """Where ``ikservo report`` puts a recording's PNGs by default.

    ``RUN_DIR/report`` for a run's first recording (``recording.rrd``); for any other file
    (``recording_seed3.rrd``), ``RUN_DIR/report/<file stem>``, so the seeds' PNGs never overwrite
    each other.
    """
    folder = rrd.parent / "report"
    return folder if rrd.name == "recording.rrd" else folder / rrd.stem


def _cmd_report(args: argparse.Namespace) -> int:
    from ikservo.sim import recording, report
    from ikservo.sim.runs import manifest

    run_dir = checked_path(args.run_dir)
    rrd = run_dir / "recording.rrd" if run_dir.is_dir() else run_dir
    if not rrd.is_file():
        raise ConfigError(
            f"{shown_path(args.run_dir)}: no recording.rrd there (run `ikservo run` first)"
        )
    out = output_folder(args.out if args.out else report_folder(rrd), "--out")
    pngs = report.write_pngs(recording.read(rrd), out)
    manifest.adopt(rrd.parent, pngs)  # the run's manifest lists them: --out may replace the run
    for png in pngs:
        print(f"wrote {png}")
    return 0


def add_inspect(sub: _SubParsers) -> None:
    """Register ``ikservo inspect`` and ``ikservo report``."""
    p = sub.add_parser("inspect", help="print a recording's metrics and per-joint summary")
    p.add_argument("recording", help="a .rrd file written by ikservo run")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_inspect)
    r = sub.add_parser("report", help="write PNG plots of a run (no viewer needed)")
    r.add_argument("run_dir", help="a run folder (with recording.rrd) or a .rrd file")
    r.add_argument(
        "--out",
        help="folder for the PNGs (default RUN_DIR/report, or RUN_DIR/report/STEM for a "
        "recording other than recording.rrd, e.g. recording_seed1)",
    )
    r.set_defaults(func=_cmd_report)
