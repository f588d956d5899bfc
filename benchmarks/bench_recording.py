"""Recording format speed: file size, write time, read + validate time of a 60-axle pass.

The pass: 15 four-axle wagons at 60 km/h over 10 instrumented sleepers × 2 rails, 10 kHz,
stored as float32 kN. The loads are synthetic (no simulator run): each wheel of 100 kN spreads
over the sleepers with the Zimmermann influence line of a beam on an elastic foundation
(characteristic length 0.8 m, 40 % of the wheel load on the sleeper under it), plus a few
impacts and sensor noise. Goals of issue 5: read and validate ≤ 0.5 s, write ≤ 1 s.

    python benchmarks/bench_recording.py [--repeat 5] [--compression zstd]
"""

from __future__ import annotations

import argparse
import io
import statistics
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from detector.recording import (
    Pass,
    PassMetadata,
    Sensor,
    Vehicle,
    pass_from_json,
    pass_to_json,
    read_pass,
    write_pass,
)

RATE_HZ = 10_000.0
SPEED_KMH = 60.0
WAGONS = 15
WAGON_LENGTH_M = 13.9
AXLES_IN_WAGON_M = (1.55, 3.35, 10.55, 12.35)
SLEEPERS = 10
SPACING_M = 0.6
WHEEL_LOAD_N = 100e3
BEAM_LENGTH_M = 0.8
MARGIN_M = 3.0


def synthetic_pass(seed: int = 0) -> Pass:
    """A 60-axle pass: 15 wagons, 60 km/h, 10 kHz, 10 sleepers × 2 rails."""
    rng = np.random.default_rng(seed)
    speed = SPEED_KMH / 3.6
    axles = np.array([w * WAGON_LENGTH_M + a for w in range(WAGONS) for a in AXLES_IN_WAGON_M])
    sleeper_x = np.arange(SLEEPERS) * SPACING_M
    length = MARGIN_M + WAGONS * WAGON_LENGTH_M + sleeper_x[-1] + MARGIN_M
    n = int(length / speed * RATE_HZ)
    t = np.arange(n) / RATE_HZ
    sensors = [
        Sensor(sleeper=k + 1, rail=rail, position_m=float(x))
        for k, x in enumerate(sleeper_x)
        for rail in ("left", "right")
    ]
    loads = np.zeros((len(sensors), n))
    window = int(4 * BEAM_LENGTH_M / speed * RATE_HZ)
    for a, offset in enumerate(axles):
        wheel = WHEEL_LOAD_N * rng.uniform(0.9, 1.1, 2)
        for row, sensor in enumerate(sensors):
            # the axle is over this sleeper at t_k; it enters the zone MARGIN_M before sleeper 1
            t_k = (MARGIN_M + offset + sensor.position_m) / speed
            centre = int(t_k * RATE_HZ)
            span = slice(max(centre - window, 0), min(centre + window, n))
            d = np.abs(speed * (t[span] - t_k)) / BEAM_LENGTH_M
            eta = np.exp(-d) * (np.cos(d) + np.sin(d))
            loads[row, span] += 0.4 * wheel[row % 2] * eta
        if a % 17 == 5:  # a scaled wheel: a short impact on the left rail
            hit = int((MARGIN_M + offset + 2.2) / speed * RATE_HZ)
            loads[0::2, hit : hit + 30] += 60e3 * np.hanning(30)
    loads += rng.normal(0.0, 150.0, loads.shape)
    metadata = PassMetadata(
        station_id="LT-VLN-017",
        direction="increasing",
        start_time=datetime(2025, 3, 1, 12, 0, 0, tzinfo=UTC),
        train_id="FR 4711",
        consist=tuple(Vehicle(vehicle_type="freight", axles=4) for _ in range(WAGONS)),
    )
    return Pass.from_loads(loads, sensors, RATE_HZ, metadata, SPACING_M)


def best_and_median(times: list[float]) -> str:
    return f"median {statistics.median(times):.3f} s, best {min(times):.3f} s"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--compression", default="zstd", choices=["zstd", "lz4", "none"])
    args = parser.parse_args()

    p = synthetic_pass()
    print(
        f"pass: {WAGONS * len(AXLES_IN_WAGON_M)} axles ({WAGONS} wagons) at {SPEED_KMH:g} km/h, "
        f"{p.n_sensors} channels × {p.n_samples} samples at {RATE_HZ:g} Hz = "
        f"{p.duration_s:.2f} s, {p.samples.nbytes / 2**20:.1f} MiB of float32"
    )
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "pass.mcap"
        write_pass(p, path, compression=args.compression)  # warm-up (imports, caches)
        read_pass(path)
        writes, reads, streams = [], [], []
        for _ in range(args.repeat):
            started = time.perf_counter()
            write_pass(p, path, compression=args.compression)
            writes.append(time.perf_counter() - started)
        size = path.stat().st_size
        data = path.read_bytes()
        for _ in range(args.repeat):
            started = time.perf_counter()
            read = read_pass(path)
            reads.append(time.perf_counter() - started)
            started = time.perf_counter()
            read_pass(io.BufferedReader(io.BytesIO(data)))
            streams.append(time.perf_counter() - started)
    assert read.samples.tobytes() == p.samples.tobytes()
    print(
        f"MCAP ({args.compression}): {size / 2**20:.2f} MiB "
        f"({size / p.samples.nbytes:.0%} of the float32 samples)"
    )
    print(f"write (validate + write a file): {best_and_median(writes)}   goal ≤ 1 s")
    print(f"read + validate (file path):    {best_and_median(reads)}   goal ≤ 0.5 s")
    print(f"read + validate (stream):       {best_and_median(streams)}")

    started = time.perf_counter()
    text = pass_to_json(p)
    to_json = time.perf_counter() - started
    started = time.perf_counter()
    pass_from_json(text)
    from_json = time.perf_counter() - started
    print(
        f"JSON form: {len(text) / 2**20:.2f} MiB, to JSON {to_json:.3f} s, "
        f"from JSON + validate {from_json:.3f} s"
    )


if __name__ == "__main__":
    main()
