"""Simulator speed: wall time, steps per second and peak memory of the paper case.

The paper case: 40 km/h, 1.7 s, Δt = 5·10⁻⁶ s (340 000 steps), 60 sleepers, on the full
line-contact model (Simulator I), then on the fast path (:mod:`simulator.fast`) at the same step
and at its operating step (2·10⁻⁵ s), then without merging its contact elements on round tread
(docs/model.md §8), then a 4-axle wagon on both. ``--duration``
shortens the runs for a quick figure.

    python benchmarks/bench_simulator.py [--duration 1.7] [--sleepers 60] [--fast-only]

``--effects`` instead runs one impact window of the paper case (``paper_case(impact_time=0.04,
duration=0.065)``) once per track effect of Simulator III and prints, for each, the peak F_N, the
peak pad force, the wall time and the steps per second (docs/validation.md, "How each effect
moves the paper case"):

    python benchmarks/bench_simulator.py --effects [--dt 5e-6]
"""

from __future__ import annotations

import argparse
import os
import resource
import time

# one core: BLAS threads spinning after the set-up's matrix work would take the other
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

from simulator.fast import ROUND_TREAD_MERGE, FastSimulation, fast_contact
from simulator.fast_validation import FAST_DT
from simulator.params import (
    AxleParams,
    BogieFrame,
    Case,
    DippedWeld,
    RailBending,
    Roughness,
    SupportChange,
    SupportGap,
    paper_case,
)
from simulator.solver import Simulation

HANGING = 45  # the sleeper after the impact bay 44–45


def effect_cases(dt: float) -> dict[str, Case]:
    """The paper's impact window with each track effect on its own."""
    base = paper_case(impact_time=0.04, duration=0.065, dt=dt)
    impact_x = base.track.sleeper_position(44) + 0.5 * base.track.l_sl

    def track(**update: object) -> Case:
        return base.model_copy(update={"track": base.track.model_copy(update=update)})

    return {
        "none (default track)": base,
        "Timoshenko rail": track(rail_beam="timoshenko"),
        "rail 40 K above neutral": track(rail_temperature_rise=40.0),
        f"hanging sleeper {HANGING}, 0.5 mm gap under it": track(
            gaps=(SupportGap(sleeper=HANGING, where="sleeper_ballast", gap=0.5e-3),)
        ),
        f"loose rail over sleeper {HANGING}, 0.5 mm gap": track(
            gaps=(SupportGap(sleeper=HANGING, where="rail_sleeper", gap=0.5e-3),)
        ),
        "initial bending, 0.1 mm sag per bay": track(rail_bending=RailBending(depth=0.1e-3)),
        f"voided sleeper {HANGING} (ballast factor 0.01)": track(
            support_changes=(SupportChange(sleeper=HANGING, ballast_factor=0.01),)
        ),
        "dipped weld 0.5 mm × 0.4 m at the impact (mid-bay 44–45)": track(
            dipped_welds=(DippedWeld(position=impact_x),)
        ),
        "rough rail (German low spectrum, seed 0)": track(roughness=Roughness()),
    }


def effects(dt: float) -> None:
    """Peak F_N, peak pad force and cost of each track effect in one impact window."""
    print("effect | peak F_N kN | peak pad kN (sleeper) | wall s | steps/s")
    for name, case in effect_cases(dt).items():
        started = time.perf_counter()
        sim = Simulation.build(case)
        result = sim.run()
        wall = time.perf_counter() - started
        p = result.peaks
        steps = result.metadata["steps"]
        print(
            f"{name} | {p['normal_force'] / 1e3:.1f} | {p['pad_force'] / 1e3:.1f} "
            f"({p['pad_force_sleeper']}) | {wall:.1f} | {steps / wall:.0f}",
            flush=True,
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=1.7, help="simulated time [s]")
    parser.add_argument("--sleepers", type=int, default=60)
    parser.add_argument("--dt", type=float, default=5e-6)
    parser.add_argument(
        "--effects", action="store_true", help="cost and effect of each track effect instead"
    )
    parser.add_argument(
        "--fast-only",
        action="store_true",
        help="skip the full model (about 7 min here): the fast path's figures only, its "
        "differences against the full model left out",
    )
    args = parser.parse_args()

    # compile (or load from numba's cache) outside the timed runs, both paths
    warm_case = paper_case(impact_time=0.002, duration=0.001)
    Simulation.build(warm_case).run()
    FastSimulation.build_fast(warm_case).run()
    if args.effects:
        effects(args.dt)
        return

    case = paper_case(
        duration=args.duration,
        impact_time=min(1.637, args.duration - 0.01),
        n_sleepers=args.sleepers,
        dt=args.dt,
    )
    full_peaks = None if args.fast_only else full_model(case, args)
    for dt in (args.dt, FAST_DT):
        fast_path(
            case.model_copy(update={"solver": case.solver.model_copy(update={"dt": dt})}),
            full_peaks,
        )
    # the same path without merging the contact elements on round tread (docs/model.md §8)
    fast_path(case, full_peaks, merge=1)
    wagon(FAST_DT, fast_path=True)


def full_model(case: Case, args: argparse.Namespace) -> tuple[float, float]:
    """The paper case on the full model, then the wagon on it; its peak F_N and pad force."""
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
    print(f"peak pad force: {result.peaks['pad_force'] / 1e3:.1f} kN")
    wagon(args.dt)
    return result.peaks["normal_force"], result.peaks["pad_force"]


def fast_path(
    case: Case, full_peaks: tuple[float, float] | None, merge: int = ROUND_TREAD_MERGE
) -> None:
    """The paper case on the fast path: build (modal decomposition, cached) and run.
    ``merge``: contact elements integrated as one on round tread (1: the unmerged path)."""
    started = time.perf_counter()
    sim = FastSimulation.build_fast(fast_contact(case, merge=merge), contact_element_length=None)
    built = time.perf_counter()
    cpu = time.process_time()
    result = sim.run()
    done = time.perf_counter()
    cpu = time.process_time() - cpu
    steps = result.metadata["steps"]
    rss_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    f_n, pad = result.peaks["normal_force"], result.peaks["pad_force"]
    rate = case.solver.output_rate
    recorded = "every step" if rate is None else f"at {rate / 1e3:g} kHz"
    print(
        f"path: fast (compiled loop, modal track {sim.modal.n_modes} modes below "
        f"{sim.cutoff_hz:g} Hz, {sim.contact.n_elements} contact elements, "
        f"{_merged(merge)}), one core, dt = {case.solver.dt:g} s, recorded {recorded}"
    )
    print(f"  build time: {built - started:.2f} s (the modal decomposition comes from the cache)")
    print(f"  wall time: {done - built:.2f} s for {steps} steps")
    print(f"  steps per second: {steps / (done - built):.0f} (per CPU second: {steps / cpu:.0f})")
    print(f"  Newton iterations per step: {result.metadata['newton_iterations_per_step']:.2f}")
    print(f"  peak memory so far (max RSS): {rss_mib:.0f} MiB")
    if full_peaks is None:
        print(f"  peak contact force: {f_n / 1e3:.1f} kN, peak pad force: {pad / 1e3:.1f} kN")
        return
    print(
        f"  peak contact force: {f_n / 1e3:.1f} kN ({100 * (f_n / full_peaks[0] - 1):+.3f} % "
        f"vs full), peak pad force: {pad / 1e3:.1f} kN "
        f"({100 * (pad / full_peaks[1] - 1):+.3f} %)"
    )


def _merged(merge: int) -> str:
    return "unmerged" if merge == 1 else f"{merge} merged on round tread"


def wagon(dt: float, duration: float = 0.2, fast_path: bool = False) -> None:
    """A 4-axle freight wagon on 18-100 bogies (axles 1.85 m apart, bogie centres 8.65 m) on
    one rail, the scale on its leading wheel: cost per step of the full model with 4 wheels."""
    base = paper_case(impact_time=0.1, duration=duration, dt=dt, impact_bay=50)
    offsets = (1.85, 8.65, 10.5)
    case = base.model_copy(
        update={
            "axles": tuple(AxleParams(offset=x) for x in offsets),
            "bogies": (BogieFrame(wheels=(0, 1)), BogieFrame(wheels=(2, 3))),
        }
    )
    case = Case.model_validate(case.model_dump())
    if fast_path:
        FastSimulation.build_fast(case)  # the modal decomposition, cached, outside the timing
    started = time.perf_counter()
    sim = FastSimulation.build_fast(case) if fast_path else Simulation.build(case)
    result = sim.run()
    wall = time.perf_counter() - started
    steps = result.metadata["steps"]
    print(
        f"{'fast path' if fast_path else 'full model'}, dt = {dt:g} s: "
        f"4-axle wagon (4 wheels, 2 bogie frames), {duration} s: {wall:.1f} s for {steps} steps, "
        f"{steps / wall:.0f} steps/s, {1e6 * wall / steps:.0f} µs per step"
    )


if __name__ == "__main__":
    main()
