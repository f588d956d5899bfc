"""Simulator speed: wall time, steps per second and peak memory of the paper case.

The paper case: 40 km/h, 1.7 s, Δt = 5·10⁻⁶ s (340 000 steps), 60 sleepers, the full line-contact
model (Simulator I). ``--duration`` shortens the run for a quick figure.

    python benchmarks/bench_simulator.py [--duration 1.7] [--sleepers 60]
"""

from __future__ import annotations

import argparse
import resource
import time

from simulator.params import paper_case
from simulator.solver import Simulation


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=1.7, help="simulated time [s]")
    parser.add_argument("--sleepers", type=int, default=60)
    parser.add_argument("--dt", type=float, default=5e-6)
    args = parser.parse_args()

    # compile (or load from numba's cache) outside the timed run
    warm = Simulation.build(paper_case(impact_time=0.002, duration=0.001))
    warm.run()

    case = paper_case(
        duration=args.duration,
        impact_time=min(1.637, args.duration - 0.01),
        n_sleepers=args.sleepers,
        dt=args.dt,
    )
    started = time.perf_counter()
    sim = Simulation.build(case)
    built = time.perf_counter()
    result = sim.run()
    done = time.perf_counter()
    steps = result.metadata["steps"]
    rss_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print("path: full line-contact model (Simulator I), one core")
    print(
        f"case: paper case, {args.duration} s at 40 km/h, dt = {args.dt:g} s, "
        f"{args.sleepers} sleepers"
    )
    print(f"DOFs: {sim.model.n_dofs}, contact elements: {sim.contact.n_elements}")
    print(f"build time: {built - started:.2f} s")
    print(f"wall time: {done - built:.1f} s for {steps} steps")
    print(f"steps per second: {steps / (done - built):.0f}")
    print(f"peak memory (max RSS): {rss_mib:.0f} MiB")
    print(f"peak contact force: {result.peaks['normal_force'] / 1e3:.1f} kN")


if __name__ == "__main__":
    main()
