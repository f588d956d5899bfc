"""Several wheels: a coupled bogie against the superposition of its two wheels run alone.

A bogie (two wheels 1.85 m apart on the same rail, Table A1 vehicles) with the paper's 2 mm ×
100 mm scale on the leading wheel, impact mid-bay between sleepers 44 and 45 at t = 0.04 s; the
trailing wheel is round. The coupled run (one Newton on the union of both contact sets) is
compared with the sum of the pad forces of two single-wheel runs (the leading wheel alone, the
trailing wheel alone at its own position): per sleeper, the peak pad force over the run. Also
the cost per step of the two-wheel run against the one-wheel run.

    python benchmarks/bench_multiwheel.py [--speeds 30 120] [--duration 0.06] [--dt 5e-6]
"""

from __future__ import annotations

import argparse

import numpy as np

from simulator.params import AxleParams, Case, WheelParams, paper_case
from simulator.results import Result
from simulator.solver import Simulation, simulate

BOGIE_SPACING = 1.85


def bogie(case: Case, spacing: float = BOGIE_SPACING) -> Case:
    """``case`` with a round trailing wheel ``spacing`` behind the leading one."""
    return Case.model_validate({**case.model_dump(), "axles": [AxleParams(offset=spacing)]})


def trailing_alone(case: Case, spacing: float = BOGIE_SPACING) -> Case:
    """The trailing wheel of :func:`bogie` on its own: round, ``spacing`` further back."""
    data = {**case.model_dump(), "wheel_start": case.wheel_start - spacing}
    data["wheel"] = WheelParams().model_dump()
    return Case.model_validate(data)


def per_step_ms(result: Result) -> float:
    return 1e3 * result.metadata["wall_time_s"] / result.metadata["steps"]


def compare(speed_kmh: float, duration: float, dt: float) -> None:
    lead = paper_case(speed_kmh=speed_kmh, impact_time=0.04, duration=duration, dt=dt)
    coupled = simulate(bogie(lead))
    alone = simulate(lead)
    trail = simulate(trailing_alone(lead))
    pads_c = coupled.arrays["pad_force"]
    pads_s = alone.arrays["pad_force"] + trail.arrays["pad_force"]
    peak_c, peak_s = pads_c.max(axis=0), pads_s.max(axis=0)
    top = int(np.argmax(peak_c))
    loaded = peak_c > 0.1 * peak_c[top]
    rel = (peak_c - peak_s) / peak_s
    print(f"\n{speed_kmh:g} km/h, {duration} s, dt = {dt:g} s")
    print(
        f"  leading wheel peak F_N: coupled {coupled.peaks['normal_force'] / 1e3:.2f} kN, "
        f"alone {alone.peaks['normal_force'] / 1e3:.2f} kN "
        f"({100 * (coupled.peaks['normal_force'] / alone.peaks['normal_force'] - 1):+.3f} %)"
    )
    print(
        f"  trailing wheel peak F_N: coupled {coupled.peaks['normal_force_wheels'][1] / 1e3:.2f} "
        f"kN, alone {trail.peaks['normal_force'] / 1e3:.2f} kN"
    )
    print("  sleeper  coupled peak [kN]  superposed peak [kN]  difference")
    for k in np.flatnonzero(loaded):
        print(
            f"  {k + 1:7d}  {peak_c[k] / 1e3:17.2f}  {peak_s[k] / 1e3:20.2f}"
            f"  {100 * rel[k]:+9.3f} %"
        )
    print(
        f"  most loaded sleeper {top + 1}: {100 * rel[top]:+.3f} %; largest |difference| over "
        f"the sleepers above 10 % of it: {100 * np.abs(rel[loaded]).max():.3f} %"
    )
    print(
        f"  cost per step: 2 wheels {per_step_ms(coupled):.3f} ms, 1 wheel (scale) "
        f"{per_step_ms(alone):.3f} ms, 1 wheel (round) {per_step_ms(trail):.3f} ms"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--speeds", type=float, nargs="+", default=[30.0, 120.0])
    parser.add_argument("--duration", type=float, default=0.06, help="simulated time [s]")
    parser.add_argument("--dt", type=float, default=5e-6)
    args = parser.parse_args()
    # compile (or load from numba's cache) outside the timed runs
    Simulation.build(paper_case(impact_time=0.002, duration=0.001)).run()
    for speed in args.speeds:
        compare(speed, args.duration, args.dt)


if __name__ == "__main__":
    main()
