"""``scalewatch synth``: a virtual wayside station's recorded pass, with its ground truth.

``synth SCENARIO --out FILE.mcap [--truth-json FILE] [--seed N] [--workers N]`` runs the
scenario (a shipped name or a YAML/JSON path) through :mod:`simulator.station` and writes the
pass with :func:`detector.recording.write_pass`; ``synth --list`` lists the shipped scenarios.
It prints where the defects are. A bad scenario is one line naming the field, exit code 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from detector.passes import ns_from_datetime
from detector.recording import (
    GroundTruth,
    Pass,
    PassMetadata,
    Sensor,
    Vehicle,
    WheelTruth,
    write_pass,
)
from simulator.scenario import ScenarioError, load_scenario, shipped
from simulator.station import StationResult, synthesise

EXIT_USAGE = 2


def to_pass(result: StationResult) -> Pass:
    """The station's loads and truth as a recorded pass (kN, gain 1, offset 0)."""
    station = result.scenario.station
    train = result.scenario.expanded_train()
    consist = tuple(
        Vehicle(
            vehicle_id=v["vehicle_id"],
            vehicle_type=v["vehicle_type"],
            orientation=v["orientation"],
            axles=v["axles"],
        )
        for v in result.consist
    )
    metadata = PassMetadata(
        station_id=station.station_id,
        direction=station.direction,
        start_time=station.start_time,
        train_id=train.train_id,
        consist=consist,
    )
    sensors = [
        Sensor(sleeper=c.sleeper, rail=c.rail, unit="kN", position_m=c.position_m)
        for c in result.channels
    ]
    wheels = tuple(
        WheelTruth(
            vehicle=w["vehicle"],
            axle=w["axle"],
            side=w["side"],
            defect_type=w["defect_type"],
            height_mm=w["height_mm"],
            length_mm=w["length_mm"],
            angular_position_deg=w["angular_position_deg"],
        )
        for w in result.wheels
    )
    truth = GroundTruth(wheels=wheels, speed_kmh=result.speed_kmh)
    return Pass.from_loads(
        result.loads_n,
        sensors,
        result.sample_rate_hz,
        metadata,
        station.sleeper_spacing_m,
        start_time_ns=ns_from_datetime(station.start_time),
        truth=truth,
    )


def add_synth(sub: Any) -> None:
    """Register ``synth`` on the ``scalewatch`` subcommand parser."""
    p = sub.add_parser(
        "synth",
        help="a virtual station's recorded pass of a whole train, with its ground truth",
        description="Run a scenario (train and station) through the virtual wayside station and "
        "write the recorded pass (MCAP, scalewatch-pass profile) with its ground truth.",
    )
    p.add_argument("scenario", nargs="?", help="a shipped scenario name or a YAML/JSON file")
    p.add_argument("--out", type=Path, help="the recorded pass to write (.mcap)")
    p.add_argument("--truth-json", type=Path, help="write the full ground truth as JSON")
    p.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    p.add_argument("--workers", type=int, default=None, help="processes (default: CPU count)")
    p.add_argument("--list", action="store_true", help="list the shipped scenarios")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(handler=run_synth)


def _fail(message: str) -> int:
    print(f"scalewatch synth: error: {message}", file=sys.stderr)
    return EXIT_USAGE


def run_synth(args: argparse.Namespace) -> int:
    if args.list:
        for name, description in shipped().items():
            print(f"{name:24s} {description}")
        return 0
    if args.scenario is None:
        return _fail("give a SCENARIO (a shipped name or a file) or --list")
    if args.out is None:
        return _fail("--out FILE.mcap is required")
    if args.workers is not None and args.workers < 1:
        return _fail("--workers must be at least 1")
    try:
        scenario = load_scenario(args.scenario, seed=args.seed)
    except ScenarioError as exc:
        return _fail(str(exc))

    def progress(done: int, total: int) -> None:
        if not args.quiet:
            print(f"\rbogie runs {done}/{total}", end="", file=sys.stderr, flush=True)

    try:
        result = synthesise(scenario, workers=args.workers, progress=progress)
    except ValueError as exc:
        return _fail(str(exc).splitlines()[0])
    if not args.quiet:
        print(file=sys.stderr)
    p = to_pass(result)
    write_pass(p, args.out)
    if args.truth_json is not None:
        args.truth_json.write_text(json.dumps(result.truth(), indent=2) + "\n")
    _report(result, args)
    return 0


def _report(result: StationResult, args: argparse.Namespace) -> None:
    s = result.stats
    print(
        f"pass:      {args.out} ({len(result.channels)} channels, {result.n_samples} samples, "
        f"{result.n_samples / result.sample_rate_hz:.2f} s)"
    )
    if args.truth_json is not None:
        print(f"truth:     {args.truth_json}")
    print(
        f"train:     {len(result.consist)} vehicles, {s['wheels']} wheels; "
        f"{s['bogie_runs']} runs in {s['wall_time_s']:.1f} s"
    )
    defective = [w for w in result.wheels if w["defect_type"] != "healthy"]
    if not defective:
        print("defects:   none (every wheel healthy)")
    for w in defective:
        print(
            f"defect:    vehicle {w['vehicle']} axle {w['axle']} {w['side']} (rail {w['rail']}): "
            f"{w['defect_type']} {w['height_mm']:.2f} mm x {w['length_mm']:.0f} mm, "
            f"{w['angular_position_deg']:.1f} deg"
        )
        for hit in w["impacts"]:
            if not hit["in_zone"]:
                continue
            force = hit["contact_force_kn"]
            f = "" if force is None else f", F_N {force:.0f} kN"
            print(
                f"  impact at t = {hit['time_s']:.4f} s, bay {hit['bay']} "
                f"(+{hit['bay_fraction']:.2f}){f}"
            )
