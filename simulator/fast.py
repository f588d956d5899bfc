"""The fast path: a compiled time loop on the reduced (complex-modal) track.

The same model as :mod:`simulator.solver` (vehicle chains, line contacts, Newmark on the vehicle,
Newton–Raphson on the contact set S), with the track replaced by its complex modes up to a
cut-off (default 3 kHz) plus the static residual of the others (:mod:`simulator.reduced_track`).
Each mode is stepped exactly for a force that varies linearly over the step (first-order hold),
so the rail under the contacts answers q_S = q*_S + G·F_S with G = Re(φ_S·diag(w·P₁/h)·φ_Sᵀ) +
R_SS: the full model's Schur complement, on a few hundred modes instead of the whole track. The
whole time loop — vehicle predictor, modal predictor, contact set, Newton, update, recording —
runs in one numba function (:mod:`simulator._fast_kernel`); the track's state is never
reconstructed except where it is recorded (the pads, at the output rate).

What the fast path supports and what it refuses (``refusal``):

* supported: one wheel or many, shared bogie frames, scales and flats (any profile), rail
  roughness, dipped welds, initial rail bending, sleeper-to-sleeper support stiffness (voided
  sleepers), Timoshenko rail, rail axial force (all of these live in the track's matrices or the
  rail surface, which the modes and the contact see as the full model does);
* refused: unilateral support gaps (``track.gaps``): a gap makes the track itself nonlinear, so
  it has no modes; such cases run on the full model (:func:`simulator.solver.simulate`).

Differences from the full model, by design: the peak pad force is taken from the pad forces at
the output rate (refined by a parabola through the highest sample and its neighbours) rather than
from every step; the velocity and acceleration of a rail DOF entering S at the far end of a
contact line come from the modes (no force acts there). ``benchmarks/bench_simulator.py`` and
``tests/test_fast_path.py`` measure the agreement with the full model.

The parts: the simulation, its contact line and what it refuses (simulator.fast_simulation), the
compiled loop's arguments and state between calls (simulator.fast_march) and the families of
runs that share a prefix (simulator.fast_family); the compiled loop itself is
simulator._fast_kernel. This module runs one case (:func:`simulate`) and re-exports their names.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from simulator.fast_family import (
    CHECK_MARGIN_BLOCKS,
    FORK_MARGIN_BLOCKS,
    FamilyRun,
    fork_holds,
    fork_step,
    simulate_family,
)
from simulator.fast_march import (
    LINE_ARGS,
    MARCH_STATE,
    PROFILE_ARGS,
    FloatArray,
    MarchState,
)
from simulator.fast_simulation import (
    CONTACT_ELEMENT_LENGTH,
    CONTACT_ELEMENTS_MIN,
    DEFAULT_CUTOFF_HZ,
    PAD_REACH_BAYS,
    PROGRESS_CHUNKS,
    ROUND_TREAD_MERGE,
    FastPathUnsupported,
    FastSimulation,
    fast_contact,
    refusal,
)
from simulator.params import Case
from simulator.results import Result

__all__ = [
    "CHECK_MARGIN_BLOCKS",
    "CONTACT_ELEMENTS_MIN",
    "CONTACT_ELEMENT_LENGTH",
    "DEFAULT_CUTOFF_HZ",
    "FORK_MARGIN_BLOCKS",
    "LINE_ARGS",
    "MARCH_STATE",
    "PAD_REACH_BAYS",
    "PROFILE_ARGS",
    "PROGRESS_CHUNKS",
    "ROUND_TREAD_MERGE",
    "FamilyRun",
    "FastPathUnsupported",
    "FastSimulation",
    "FloatArray",
    "MarchState",
    "fast_contact",
    "fork_holds",
    "fork_step",
    "refusal",
    "simulate",
    "simulate_family",
]


def simulate(
    case: Case,
    progress: Callable[[float], None] | None = None,
    *,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    cache_dir: Path | None = None,
    contact_element_length: float | None = CONTACT_ELEMENT_LENGTH,
    record_sleepers: Sequence[int] | None = None,
) -> Result:
    """Run ``case`` on the fast path; :class:`FastPathUnsupported` if it cannot (see
    :func:`refusal`). The result's case is the one that ran (its contact line included).
    ``record_sleepers``: as :meth:`FastSimulation.run`."""
    sim = FastSimulation.build_fast(case, cutoff_hz, cache_dir, contact_element_length)
    return sim.run(progress, record_sleepers)
