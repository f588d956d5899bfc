"""``scalewatch assess``: the per-train report of a recorded pass.

``assess FILE.mcap [--json] [--csv FILE] [--plot DIR] [--vehicle-type T] [--signatures]
[--library PATH] [--policy FILE]`` reads the pass (:func:`detector.recording.read_pass`),
assesses every wheel (:func:`detector.assessment.assess_pass`) and prints a table (vehicle, axle,
side, defect, height with its 90 % interval, level, restriction) with the channel faults the
detector found under it (``sleeper 4 left: dead — …``), or with ``--json`` one object
per wheel with the fields of docs/detector.md ("Assessment"); ``--signatures`` adds each flagged
wheel's measured signature and best-matching library curve. ``--csv`` writes the table's fields
to a file, ``--plot`` a figure per flagged wheel. A bad file, library or policy is one line and
exit code 2.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import Any

from service.cli.errors import EXIT_USAGE

VEHICLE_TYPES = ("passenger", "freight", "locomotive", "unknown")
CSV_FIELDS = (
    "vehicle",
    "vehicle_id",
    "axle",
    "side",
    "defect",
    "height_mm",
    "height_low_mm",
    "height_high_mm",
    "p_exceeds_0.5",
    "p_exceeds_1.0",
    "level",
    "speed_limit_kmh",
    "rule",
    "policy_version",
    "library_version",
    "residual",
    "static_load_kn",
    "speed_kmh",
    "peak_pad_force_kn",
    "impact_force_kn",
    "dynamic_ratio",
    "reason",
)


def add_assess(sub: Any) -> None:
    """Register ``assess`` on the ``scalewatch`` subcommand parser."""
    p = sub.add_parser(
        "assess",
        help="the per-train report of a recorded pass: every wheel's height, level, restriction",
        description="Assess every wheel of a recorded pass (MCAP, scalewatch-pass profile): "
        "defect type, scale height with its 90 %% interval, level and speed restriction.",
    )
    p.add_argument("file", type=Path, help="the recorded pass (.mcap, or its .json form)")
    p.add_argument("--json", action="store_true", help="one JSON object per wheel, as a list")
    p.add_argument("--csv", type=Path, default=None, help="write the per-wheel table as CSV")
    p.add_argument("--plot", type=Path, default=None, help="write a figure per flagged wheel")
    p.add_argument(
        "--vehicle-type",
        choices=VEHICLE_TYPES,
        default=None,
        help="type of the vehicles whose type the pass metadata does not give",
    )
    p.add_argument(
        "--signatures",
        action="store_true",
        help="with --json: each flagged wheel's measured signature and best-matching curve",
    )
    p.add_argument(
        "--library",
        type=Path,
        default=None,
        help="the signature library directory (default: $SCALEWATCH_LIBRARY, else the shipped one)",
    )
    p.add_argument("--policy", type=Path, default=None, help="the policy file (default: shipped)")
    p.set_defaults(handler=run_assess)


def _fail(message: str) -> int:
    line = " ".join(str(message).split())
    print(f"scalewatch assess: error: {line}", file=sys.stderr)
    return EXIT_USAGE


def _read(path: Path) -> Any:
    from detector.recording import read_pass

    if path.suffix == ".json":
        from detector.pass_json import pass_from_json

        return pass_from_json(path.read_text())
    return read_pass(path)


def run_assess(args: argparse.Namespace) -> int:
    from detector.assessment import assess_analysis, estimator
    from detector.errors import RecordingError
    from detector.rules import PolicyError, load_policy
    from simulator.library import LibraryError

    if not args.file.is_file():
        return _fail(f"{args.file}: no such file")
    try:
        p = _read(args.file)
    except RecordingError as exc:
        return _fail(f"{args.file}: {exc}")
    except (OSError, ValueError) as exc:
        return _fail(f"{args.file}: not a recorded pass: {exc}")
    try:
        est = estimator(args.library)
    except LibraryError as exc:
        return _fail(f"library: {exc}")
    try:
        policy = load_policy(args.policy)
    except PolicyError as exc:
        return _fail(str(exc))
    from detector import analyse

    try:
        analysis = analyse(p)
    except ValueError as exc:
        return _fail(f"{args.file}: cannot be analysed: {exc}")
    from service.pipeline.assessor import note_faulty_channels

    full = assess_analysis(analysis, vehicle_type=args.vehicle_type, library=est, policy=policy)
    full = note_faulty_channels(full, analysis)  # as the service stores them (and POST /assess)
    rows = full if args.signatures else [{**r, "signature": None, "best_match": None} for r in full]
    if args.csv is not None:
        write_csv(rows, args.csv)
    if args.plot is not None:
        from service.plots.assessment import plot_wheels

        plot_wheels(full, args.plot)
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        print(report(rows, analysis))
    return 0


def write_csv(rows: list[dict[str, Any]], path: Path) -> None:
    """The per-wheel table (no arrays) as CSV, every cell neutralised against formula
    injection (:func:`service.api.csv_cells.safe_cell`)."""
    from service.api.csv_cells import safe_cell

    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(CSV_FIELDS))
        writer.writeheader()
        for r in rows:
            interval = r["height_interval_mm"] or [None, None]
            p = r["p_exceeds"] or {}
            out = {k: r.get(k) for k in CSV_FIELDS if k in r}
            out.update(
                {
                    "height_low_mm": interval[0],
                    "height_high_mm": interval[1],
                    "p_exceeds_0.5": p.get("0.5"),
                    "p_exceeds_1.0": p.get("1.0"),
                }
            )
            writer.writerow(
                {k: "" if out.get(k) is None else safe_cell(str(out[k])) for k in CSV_FIELDS}
            )


def _fmt(x: float | None, spec: str = ".2f") -> str:
    return "-" if x is None else format(x, spec)


def report(rows: list[dict[str, Any]], analysis: Any) -> str:
    """The per-train report as text: a header, one line per wheel, the reasons below."""
    lines = [
        f"station {analysis.station_id}, train {analysis.train_id or '-'}, "
        f"{analysis.direction}, {len(analysis.vehicles)} vehicles, {analysis.n_axles} axles",
    ]
    if rows:
        lines.append(f"policy {rows[0]['policy_version']}, library {rows[0]['library_version']}")
    lines.append(
        f"{'veh':>3} {'vehicle id':<12} {'axle':>4} {'side':<5} {'defect':<12} "
        f"{'height mm':>9} {'90 % interval':>13} {'level':<8} restriction"
    )
    notes = []
    for r in rows:
        interval = r["height_interval_mm"]
        iv = "-" if interval is None else f"{interval[0]:.2f}–{interval[1]:.2f}"
        limit = r["speed_limit_kmh"]
        if r["level"] == "exceeds":
            said = "stop" if limit == 0 else f"≤ {limit:g} km/h ({r['rule']})"
        elif r["level"] == "unknown":
            said = "inspect"
        else:
            said = "-"
        lines.append(
            f"{r['vehicle']:>3} {r['vehicle_id'] or '-':<12} {r['axle']:>4} {r['side']:<5} "
            f"{r['defect']:<12} {_fmt(r['height_mm']):>9} {iv:>13} {r['level']:<8} {said}"
        )
        if r["level"] != "ok" and r["reason"]:
            notes.append(f"vehicle {r['vehicle']} axle {r['axle']} {r['side']}: {r['reason']}")
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["level"]] = counts.get(r["level"], 0) + 1
    lines.append(
        "levels: "
        + ", ".join(f"{k} {counts.get(k, 0)}" for k in ("exceeds", "unknown", "watch", "ok"))
    )
    return "\n".join(lines + station_health(analysis) + notes)


def station_health(analysis: Any) -> list[str]:
    """The station's own health in the pass, under the table: every channel the detector
    flagged (``sleeper 4 left: dead — …``) and the pass's quality flags."""
    health = getattr(analysis, "health", None)
    channels = list(getattr(health, "channels", ()) or ())
    flagged = [c for c in channels if c.flags]
    lines = []
    if flagged:
        lines.append(f"channel faults ({len(flagged)} of {len(channels)} channels):")
        lines += [
            f"  sleeper {c.sleeper} {c.rail}: {' and '.join(c.flags)} — {c.message}"
            for c in flagged
        ]
    elif channels:
        lines.append(f"channels: all {len(channels)} ok")
    flags = list(getattr(analysis, "flags", ()) or ())
    if flags:
        lines.append("pass flags: " + ", ".join(flags))
    return lines
