"""Wheel or track: whose is a place on the rail that several wheels strike.

A wheel's own defect (scale, flat) strikes once per revolution: its strikes repeat at its
rolling circumference 2πR. A defect of the track (dipped weld, joint, rail-surface damage) is
struck at one place, once per wheel, by every wheel whatever the phase of its tread, with a
force that depends on the wheel's load and speed, not on the wheel. :func:`attribute_clusters`
takes the candidate strikes of all wheels of a rail that fall within a tolerance of each other
(a *cluster*) and decides, by those two facts, whether they are a track defect:

1. **Revolution.** A member wheel with another strike of its own one circumference (the range
   of radii of its type, worn to new, and the tolerance) from its strike here *owns* it: the
   place is its defect's, not the track's. Only the other members can make a track defect, and
   there must still be ``min_wheels`` and ``min_share`` of the rail's wheels of them.
2. **Every wheel.** A track defect that strikes hard strikes every wheel of like load: a wheel
   of the rail at least ``load_ratio`` as heavy as the lightest member that passed the place
   without a candidate there (and without a stronger strike of its own within half a
   circumference, which hides a weaker one) while the members' typical strike is at least twice
   the candidate threshold makes the cluster *ambiguous*.
3. **Force.** The members' strikes are consistent: a strike above the median of the others'
   by more than max(``excess_n``, ``spread`` × that median) may hold the wheel's own strike
   on top of the track's (*excess*). Unless most members (and at least two) agree, the
   cluster is ambiguous.

An ambiguous cluster is not taken for a track defect: its strikes stay the wheels' own and are
judged like any other (a real track defect then costs an unneeded inspection, never a missed
wheel defect). In a track defect, a consistent member's strike is the track's: any own strike
hidden in it adds less than the excess bound (below the analysis's own threshold for a wheel's
impact, 8 kN, the bound the station has on any wheel). An excess member is judged from its
other revolution where the station saw the place of its tread that struck here again (one
circumference on or back, observable throughout): no strike there, no defect there, the excess
is the track's; else its strike *cannot be separated* from the track's and the wheel is
``unknown`` with that reason. A wheel that owns its strike at a track defect (rule 1) is judged
by its other strikes where one is observable (the one at the track defect holds both).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from detector.impacts import RawImpact

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TrackRules:
    """The settings of :func:`attribute_clusters` (AnalysisConfig holds them)."""

    tolerance_m: float
    min_wheels: int
    min_share: float
    spread: float
    excess_n: float
    load_ratio: float
    candidate_min_n: float


@dataclass
class Cluster:
    """One cluster of candidate strikes on one rail and what it was found to be.

    ``kind``: ``track`` (a track defect), ``wheel`` (its strikes repeat at the members'
    circumference: their own), ``ambiguous`` (neither shown; the wheels' own). Indices are
    into the list of raw impacts.
    """

    rail: str
    kind: str
    q_m: float
    members: dict[int, list[int]]  # wheel -> its strikes in the cluster
    periodic: set[int] = field(default_factory=set)
    track_wheels: list[int] = field(default_factory=list)  # strikes the track's
    excess: dict[int, float] = field(default_factory=dict)  # wheel -> its excess [N]
    unseparated: dict[int, str] = field(default_factory=dict)  # wheel -> reason
    reference_n: float = 0.0  # median dynamic pad force of the members
    why: str = ""


@dataclass
class Attribution:
    clusters: list[Cluster]
    at_track: set[int]  # raw impacts that are a track defect's strike, not the wheel's
    unseparated: dict[int, str]  # wheel -> reason it cannot be judged

    @property
    def track(self) -> list[Cluster]:
        return [c for c in self.clusters if c.kind == "track"]


def _strongest(raw: list[RawImpact], idx: list[int]) -> float:
    return max(raw[i].dynamic_pad_n for i in idx)


def _all_observable(grid: FloatArray, mask: NDArray[np.bool_], lo: float, hi: float) -> bool:
    """Whether every position of [lo, hi] (travel coordinate) is observable."""
    inside = (grid >= lo) & (grid <= hi)
    if hi < grid[0] or lo > grid[-1] or not inside.any():
        return False
    if lo < grid[0] - 1e-9 or hi > grid[-1] + 1e-9:
        return False
    return bool(mask[inside].all())


def attribute_clusters(
    raw: list[RawImpact],
    n_axles: int,
    circumference_range_m: FloatArray,
    wheel_loads_n: FloatArray,
    observable: dict[str, tuple[FloatArray, NDArray[np.bool_]]],
    rules: TrackRules,
) -> Attribution:
    """Clusters of candidate strikes and whose they are (see the module docstring).

    ``circumference_range_m``: (axles, 2) the smallest and largest circumference each axle's
    wheels may have; ``wheel_loads_n``: (axles, 2) static loads by rail (left, right);
    ``observable``: per rail, the grid of travel coordinates and where strikes are seen well.
    """
    tol = rules.tolerance_m
    need = max(float(rules.min_wheels), rules.min_share * n_axles)
    by_wheel: dict[int, list[int]] = {}
    for i, r in enumerate(raw):
        by_wheel.setdefault(r.wheel, []).append(i)
    clusters: list[Cluster] = []
    at_track: set[int] = set()
    unseparated: dict[int, str] = {}
    for ri, rail in enumerate(("left", "right")):
        idx = sorted((i for i, r in enumerate(raw) if r.rail == rail), key=lambda i: raw[i].q_m)
        chains: list[list[int]] = []
        for i in idx:
            if chains and raw[i].q_m - raw[chains[-1][-1]].q_m <= tol:
                chains[-1].append(i)
            else:
                chains.append([i])
        if not idx:
            continue
        grid, mask = observable[rail]
        for chain in chains:
            members: dict[int, list[int]] = {}
            for i in chain:
                members.setdefault(raw[i].wheel, []).append(i)
            if len(members) < need:
                continue
            q_here = float(np.median([raw[i].q_m for i in chain]))
            cl = Cluster(rail=rail, kind="track", q_m=q_here, members=members)
            clusters.append(cl)
            # 1. the wheel's revolution: another strike of its own one circumference away
            for w, here in members.items():
                c_lo, c_hi = circumference_range_m[w // 2]
                for j in by_wheel.get(w, []):
                    if j in here or not raw[j].attributed:
                        continue
                    if any(c_lo - tol <= abs(raw[j].q_m - raw[i].q_m) <= c_hi + tol for i in here):
                        cl.periodic.add(w)
                        break
            rest = [w for w in members if w not in cl.periodic]
            if len(rest) < need:
                cl.kind = "wheel"
                cl.why = (
                    f"{len(cl.periodic)} of the {len(members)} wheels striking there strike "
                    "again one wheel circumference away: their own defects, not the track's"
                )
                continue
            force = {w: _strongest(raw, members[w]) for w in rest}
            cl.reference_n = float(np.median(list(force.values())))
            # 3. force: a strike well above the others' may hold the wheel's own on top
            for w in rest:
                others = [force[x] for x in rest if x != w]
                ref = float(np.median(others))
                excess = force[w] - ref
                if excess > max(rules.excess_n, rules.spread * ref):
                    cl.excess[w] = excess
            consistent = [w for w in rest if w not in cl.excess]
            # 2. every wheel: a hard-striking track defect strikes every wheel of like load
            missing = []
            if cl.reference_n >= 2.0 * rules.candidate_min_n:
                lightest = min(float(wheel_loads_n[w // 2, ri]) for w in consistent or rest)
                for k in range(n_axles):
                    w = 2 * k + ri
                    if w in members or wheel_loads_n[k, ri] < rules.load_ratio * lightest:
                        continue
                    c_lo, c_hi = circumference_range_m[k]
                    shadow = any(
                        abs(raw[j].q_m - q_here) < 0.5 * c_hi
                        and raw[j].dynamic_pad_n >= cl.reference_n
                        for j in by_wheel.get(w, [])
                    )
                    if not shadow:
                        missing.append(w)
            agree = len(consistent) >= 2 and 2 * len(consistent) > len(rest)
            if not agree or missing:
                cl.kind = "ambiguous"
                parts = []
                if not agree:
                    parts.append(
                        f"only {len(consistent)} of the {len(rest)} strikes there agree in "
                        "force (a track defect strikes every wheel alike)"
                    )
                if missing:
                    parts.append(
                        f"{len(missing)} wheel(s) of like load passed it without striking "
                        f"although the others struck with {cl.reference_n / 1e3:.0f} kN"
                    )
                cl.why = "; ".join(parts) + ": judged as the wheels' own strikes"
                continue
            cl.track_wheels = sorted(rest)
            for w in rest:
                for i in members[w]:
                    at_track.add(i)
            for w in list(cl.excess):
                c_lo, c_hi = circumference_range_m[w // 2]
                seen_again = _all_observable(
                    grid, mask, q_here + c_lo - tol, q_here + c_hi + tol
                ) or _all_observable(grid, mask, q_here - c_hi - tol, q_here - c_lo + tol)
                if seen_again:
                    continue  # its tread there was seen again, one revolution on: no strike
                reason = (
                    f"its strike at the track defect ({q_here:.2f} m of travel, "
                    f"{force[w] / 1e3:.0f} kN dynamic pad force against "
                    f"{(force[w] - cl.excess[w]) / 1e3:.0f} kN from the other wheels there) may "
                    "hold a defect of its own, and the station did not see that place of its "
                    "tread again one revolution on: its defect cannot be separated from the "
                    "track's"
                )
                cl.unseparated[w] = reason
                unseparated[w] = reason
            # a wheel that owns its strike here is judged by its other strikes where one is seen
            for w in cl.periodic:
                elsewhere = [j for j in by_wheel.get(w, []) if j not in members[w]]
                if any(raw[j].observable and raw[j].attributed for j in elsewhere):
                    at_track.update(members[w])
    return Attribution(clusters, at_track, unseparated)
