"""The second model's passes as the project's recordings: its station's sensor model, its
``Pass`` and MCAP writer, and a truth JSON with the fields of ``scalewatch synth --truth-json``.

The sensor effects are the project's own function, :func:`simulator.station.apply_sensors`
(recorded = (1 + g)·F + o + r·t + noise per channel, docs/station.md "Sensors"). It takes a
``Scenario`` but reads only its ``station`` (sleepers, spacing, sensor spec), so it is called on
this model's loads with a scenario that carries just the station; nothing of the simulator's
physics runs. This is the only place where this package imports ``simulator``.
"""

from __future__ import annotations

import json
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from detector.passes import Pass
from detector.recording import GroundTruth, PassMetadata, Sensor, Vehicle, WheelTruth, write_pass

from .station import RAILS, PassSpec, Synthesis, synthesise

START = datetime(2025, 6, 1, 12, 0, tzinfo=UTC)


def add_sensor_effects(
    synthesis: Synthesis,
) -> tuple[list[tuple[int, str]], np.ndarray, list[dict[str, Any]]]:
    """Channels (sleeper, rail), recorded loads (channels, samples) [N] and the sensor truth."""
    from simulator.scenario import parse_scenario
    from simulator.station import apply_sensors

    spec = synthesis.spec
    scenario = parse_scenario(
        {
            "name": spec.name,
            "seed": spec.seed,
            "station": {
                "sleepers": spec.sleepers,
                "sleeper_spacing_m": spec.sleeper_spacing_m,
                "sample_rate_hz": spec.sample_rate_hz,
                "sensors": {
                    "noise_kn": spec.noise_kn,
                    "gain_error": spec.gain_error,
                    "offset_kn": spec.offset_kn,
                    "drift_kn_per_s": spec.drift_kn_per_s,
                },
            },
            "train": {"vehicles": [{"type": "freight"}]},
        },
        spec.name,
    )
    rng = np.random.default_rng(np.random.SeedSequence(spec.seed).spawn(3)[1])
    t = np.arange(synthesis.n_samples) / spec.sample_rate_hz
    channels, loads, _true, sensor_truth = apply_sensors(scenario, synthesis.pads, t, rng)
    return [(c.sleeper, c.rail) for c in channels], loads, sensor_truth


def to_pass(synthesis: Synthesis) -> tuple[Pass, dict[str, Any]]:
    """The recorded pass (kN, gain 1, offset 0, as the virtual station writes) and the truth."""
    spec = synthesis.spec
    channels, loads, sensor_truth = add_sensor_effects(synthesis)
    consist = tuple(
        Vehicle(
            vehicle_id=c["vehicle_id"],
            vehicle_type=c["vehicle_type"],
            orientation=c["orientation"],
            axles=c["axles"],
        )
        for c in synthesis.consist
    )
    meta = PassMetadata(
        station_id="REF-SECOND-MODEL",
        direction="increasing",
        start_time=START,
        train_id=spec.name,
        consist=consist,
    )
    sensors = [
        Sensor(sleeper=s, rail=r, unit="kN", position_m=(s - 1) * spec.sleeper_spacing_m)
        for s, r in channels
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
        for w in synthesis.wheels
    )
    truth = GroundTruth(wheels=wheels, speed_kmh=spec.speed_kmh)
    p = Pass.from_loads(
        loads, sensors, spec.sample_rate_hz, meta, spec.sleeper_spacing_m, truth=truth
    )
    full = {
        "scenario": spec.name,
        "model": "second-model (benchmarks/reference_model)",
        "seed": spec.seed,
        "speed_kmh": spec.speed_kmh,
        "sample_rate_hz": spec.sample_rate_hz,
        "direction": "increasing",
        "track_factor": spec.track_factor,
        "consist": synthesis.consist,
        "wheels": synthesis.wheels,
        "sensors": sensor_truth,
        "stats": synthesis.stats,
    }
    return p, full


def write(spec: PassSpec, out: Path) -> Path:
    """Synthesise ``spec`` and write ``out/<name>.mcap`` with ``<name>.json`` beside it."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{spec.name}.mcap"
    p, truth = to_pass(synthesise(spec))
    path.with_suffix(".json").write_text(json.dumps(truth))
    write_pass(p, path)
    return path


__all__ = ["RAILS", "add_sensor_effects", "to_pass", "write"]
