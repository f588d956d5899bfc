"""Families of fast runs that share their common prefix: the fork step and its check.

Cases that differ only in their wheels' defects run the same numbers until a defect first comes
under its contact line: :func:`simulate_family` marches a group's first case to the fork step
(:func:`fork_step`, planned at t = 0 from the profile blocks the contact kernel reads), checks
it against the rotation the prefix really had (:func:`fork_holds`) and goes on from a copy of
that state for every member (:class:`FamilyRun`: what it did for each case). Part of
:mod:`simulator.fast`, which re-exports these names.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from simulator.fast_march import FloatArray, MarchState
from simulator.fast_simulation import (
    CONTACT_ELEMENT_LENGTH,
    DEFAULT_CUTOFF_HZ,
    FastPathUnsupported,
    FastSimulation,
    fast_contact,
    refusal,
)
from simulator.params import Case
from simulator.results import Result
from simulator.wheel import WheelProfile

FORK_MARGIN_BLOCKS = 2
"""Profile blocks kept clear beyond those the contact kernel reads (it reads the blocks under
the contact line and one more each side) when the fork step is planned from nominal rolling."""

CHECK_MARGIN_BLOCKS = 1
"""… and when the fork is checked against the rotation the prefix really had."""


def _live_blocks(profile: WheelProfile) -> NDArray[np.int64]:
    """The blocks of ``profile``'s table the contact kernel would see as not round."""
    bounds = profile.block_bounds
    return np.flatnonzero((bounds[:, 1] != 0.0) | (bounds[:, 0] > 0.0))


def _read_blocks(u: FloatArray, tp_lo: float, tp_hi: float, block: int, margin: int) -> Any:
    """Blocks (unwrapped: not reduced modulo the revolution) the contact kernel reads at table
    positions ``u`` of the rotation (φ·n/2π), widened by ``margin`` blocks each side."""
    lo = np.floor((u + tp_lo) / block).astype(np.int64) - 1 - margin
    hi = np.floor((u + tp_hi) / block).astype(np.int64) + 1 + margin
    return lo, hi


def _hits(live: NDArray[np.int64], lo: int, hi: int, n_blocks: int) -> bool:
    """Whether any live block (mod ``n_blocks``) lies in the unwrapped range lo … hi."""
    if hi - lo + 1 >= n_blocks:
        return live.size > 0
    wrapped = np.arange(lo, hi + 1) % n_blocks
    return bool(np.isin(wrapped, live).any())


def _wheel_lines(sim: FastSimulation) -> list[tuple[int, float, float, int, int]]:
    """Per wheel: its rotation DOF, the table positions of the contact line's ends, the
    profile's block size and table length."""
    out = []
    for w in sim.wheels:
        tp = w.contact._table_pos
        n_tab = len(w.profile.table) - 1
        out.append((w.rotation, float(tp[0]), float(tp[-1]), w.profile.block, n_tab))
    return out


def fork_step(state: MarchState, lead: FastSimulation, members: Sequence[FastSimulation]) -> int:
    """The last step up to which every member's run is the lead's, planned at t = 0.

    The contact kernel reads a wheel's profile only on the table blocks under its contact line
    (and one more each side); until a defect's first non-round block comes there, a wheel with
    the defect and the lead (on the same contact line) compute the same numbers. Under nominal
    rolling from the state at t = 0 (rotation φ₀, rate Ω₀) the blocks read at step s start
    at ⌊(φ(s)·n/2π + a_hi)/B⌋ + 1 ahead (a_hi the table position of the line's leading end);
    the fork is the last step before that reaches, with :data:`FORK_MARGIN_BLOCKS` more, the
    first non-round block of any member. So it keeps the contact line's half-length, the
    defect's whole extent (a scale's first touch √(2·R·h) ahead of its apex, a flat's ends,
    the profile's slope and curvature spilling a table point beyond), the block rounding and a
    margin clear. 0 when a defect is under the line at t = 0 or the wheel does not roll
    forward. :func:`fork_holds` checks it against the rotation the prefix really had.
    """
    if state.step != 0:
        raise ValueError("the fork is planned from the state at t = 0")
    q_v, v_v = state.args["q_v"], state.args["v_v"]
    h = float(state.args["h"])
    last = state.n_steps
    for index, (rot, tp_lo, tp_hi, block, n_tab) in enumerate(_wheel_lines(lead)):
        rate = float(v_v[rot]) * n_tab / (2 * math.pi) * h  # table positions per step
        u0 = float(q_v[rot]) * n_tab / (2 * math.pi)
        n_blocks = n_tab // block
        lo0, hi0 = _read_blocks(np.array([u0]), tp_lo, tp_hi, block, FORK_MARGIN_BLOCKS)
        for member in members:
            live = _live_blocks(member.wheels[index].profile)
            if live.size == 0:
                continue
            if rate <= 0 or _hits(live, int(lo0[0]), int(hi0[0]), n_blocks):
                return 0
            # the first live block ahead of the range read at t = 0
            ahead = live + n_blocks * np.ceil((int(hi0[0]) + 1 - live) / n_blocks)
            b_next = float(ahead.min())
            # the range reaches b_next once u + tp_hi ≥ (b_next − 1 − margin)·B
            s_touch = ((b_next - 1 - FORK_MARGIN_BLOCKS) * block - tp_hi - u0) / rate
            last = min(last, max(0, math.ceil(s_touch) - 1))
    return int(last)


def fork_holds(state: MarchState, lead: FastSimulation, member: FastSimulation) -> bool:
    """Whether the lead's march, now at its fork step, never read a block of ``member``'s
    profiles that is not round: the blocks read at the rotation of every recorded sample up to
    the fork and at the fork itself, with :data:`CHECK_MARGIN_BLOCKS` more each side, the
    rotation between two samples moving by at most one block (checked)."""
    args = state.args
    every = int(args["every"])
    n_rec = state.step // every + 1
    for index, (rot, tp_lo, tp_hi, block, n_tab) in enumerate(_wheel_lines(lead)):
        live = _live_blocks(member.wheels[index].profile)
        if live.size == 0:
            continue
        rotation = np.append(args["rec_q"][:n_rec, rot], args["q_v"][rot])
        u = rotation * n_tab / (2 * math.pi)
        if np.any(np.abs(np.diff(u)) > block):
            return False
        lo, hi = _read_blocks(u, tp_lo, tp_hi, block, CHECK_MARGIN_BLOCKS)
        if _hits(live, int(lo.min()), int(hi.max()), n_tab // block):
            return False
    return True


@dataclass
class FamilyRun:
    """What :func:`simulate_family` did for one case."""

    result: Result
    forked_at: int  # the step its march continued from a shared state (0: its own run)
    sharing: int  # cases that shared that prefix (1: none)
    compute_s: float  # its own time, with its share of the prefix


def simulate_family(
    cases: Sequence[Case],
    *,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    cache_dir: Path | None = None,
    contact_element_length: float | None = CONTACT_ELEMENT_LENGTH,
    record_sleepers: Sequence[int] | None = None,
    force_fork_step: int | None = None,
) -> list[FamilyRun]:
    """Run cases that differ only in their wheels' defects, sharing the common prefix.

    The cases of one speed, load, radius and track (a cell of a library grid) start from the
    same state and run the same window; until a defect first comes under its contact line the
    runs are the same numbers. The cases are grouped by contact line (a high scale or a long
    flat lengthens it: :func:`simulator.contact.contact_half_length`); each group's first case
    marches to the group's fork step (:func:`fork_step`), and every case of the group goes on
    from a copy of that state with its own profile, after :func:`fork_holds` has confirmed the
    fork against the prefix's rotation (a case for which it does not hold runs alone). Each
    result equals ``simulate(case, …)``'s, bit for bit. ``force_fork_step``: fork there
    instead (tests: a fork past a defect's first touch must be refused). Results in the order
    of ``cases``.
    """
    if not cases:
        return []
    started = time.perf_counter()
    first = cases[0]
    reason = refusal(first)
    if reason is not None:
        raise FastPathUnsupported(reason)
    lead = FastSimulation.build_fast(first, cutoff_hz, cache_dir, contact_element_length)
    sims = [lead]
    for case in cases[1:]:
        try:
            sims.append(lead.sibling(fast_contact(case, contact_element_length)))
        except ValueError as exc:
            raise ValueError(f"simulate_family: {exc} (case {len(sims)})") from exc
    groups: dict[tuple[tuple[float, int], ...], list[int]] = {}
    for i, sim in enumerate(sims):
        line = tuple((w.contact.half_length, w.contact.n_elements) for w in sim.wheels)
        groups.setdefault(line, []).append(i)
    setup_s = time.perf_counter() - started
    runs: dict[int, FamilyRun] = {}
    for members in groups.values():
        group_started = time.perf_counter()
        head = sims[members[0]]
        state = head.start(record_sleepers)
        fork = fork_step(state, head, [sims[i] for i in members])
        if force_fork_step is not None:
            fork = min(force_fork_step, state.n_steps)
        alone = list(members) if len(members) == 1 or fork == 0 else []
        shared: list[int] = []
        if not alone:
            state.advance(0, fork)
            # the prefix is every member's only if neither the lead's profile nor the
            # member's was read anywhere but on round tread
            if fork_holds(state, head, head):
                for i in members:
                    (shared if fork_holds(state, head, sims[i]) else alone).append(i)
            else:
                alone = list(members)
        prefix_s = time.perf_counter() - group_started
        for i in shared:
            t0 = time.perf_counter()
            branch = state.fork().with_profiles(sims[i])
            branch.advance(fork, branch.n_steps)
            share = time.perf_counter() - t0 + (prefix_s + setup_s) / len(shared)
            runs[i] = FamilyRun(sims[i].finish(branch, share), fork, len(shared), share)
        for i in alone:
            t0 = time.perf_counter()
            result = sims[i].run(record_sleepers=record_sleepers)
            own = time.perf_counter() - t0 + setup_s / len(sims)
            runs[i] = FamilyRun(result, 0, 1, own)
    return [runs[i] for i in range(len(sims))]
