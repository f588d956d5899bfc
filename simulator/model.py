"""The assembled vehicle–track system: DOFs, M, C, K and the gravity load of eq. (14).

DOFs (displacements down positive): 0 car body m_bg4, 1 bogie m_bg3, 2 wheelset m_bg2,
3 mass in contact m_bg1, 4 wheel rotation φ (rolling sense positive) of the leading wheel; the
same five for every further wheel (wheel i at 5i … 5i + 4, :func:`wheel_dofs`), then the track
(:mod:`simulator.track`). The vehicles and the track are coupled only through the nonlinear
contacts, so [M], [C] and [K] hold no vehicle–track terms, and the wheels are coupled only
through the track.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from simulator.gaps import GapLinks
from simulator.hertz import hertz_constant
from simulator.params import GRAVITY, Case, VehicleParams, WheelParams
from simulator.track import (
    TrackLayout,
    _Assembler,
    assemble_track,
    support_factors,
    track_layout,
)

FloatArray = NDArray[np.float64]

CAR_BODY, BOGIE, WHEELSET, CONTACT_MASS, ROTATION = range(5)
VEHICLE_DOFS = 5
MASS_NAMES = ("car_body", "bogie", "wheelset", "contact_mass")


def vehicle_matrices(vehicle: VehicleParams) -> tuple[FloatArray, FloatArray, FloatArray]:
    """M, C, K (5×5) of the four-mass chain and the wheel's rotation (Fig. 4, Table A1)."""
    asm_m, asm_c, asm_k = _Assembler(), _Assembler(), _Assembler()
    for dof, mass in enumerate(vehicle.masses):
        asm_m.diagonal(np.array([dof]), mass)
    asm_m.diagonal(np.array([ROTATION]), vehicle.i_wy)
    springs = (vehicle.k_bg34, vehicle.k_bg23, vehicle.k_bg12)
    dampers = vehicle.link_dampers()
    for upper, (kk, cc) in enumerate(zip(springs, dampers, strict=True)):
        asm_k.link(np.array([upper]), np.array([upper + 1]), kk)
        asm_c.link(np.array([upper]), np.array([upper + 1]), cc)
    n = VEHICLE_DOFS
    return (
        asm_m.matrix(n).toarray(),
        asm_c.matrix(n).toarray(),
        asm_k.matrix(n).toarray(),
    )


def share_bogie_frames(
    case: Case, mass: sp.csr_matrix, damping: sp.csr_matrix, stiffness: sp.csr_matrix
) -> tuple[sp.csr_matrix, sp.csr_matrix, sp.csr_matrix]:
    """Turn the bogie masses of paired wheels into rigid frames with bounce and pitch.

    The frame's coordinates are its displacements u_a, u_b above the two axles (the wheels'
    bogie DOFs), so its mass matrix is (m/4)·[[1, 1], [1, 1]] + (I/(4a²))·[[1, −1], [−1, 1]]
    (bounce of the centre (u_a + u_b)/2, pitch (u_a − u_b)/(2a)); with I = m·a² (its mass at the
    axles) this is the two point masses again. Each wheel's secondary spring and damper then
    join its car-body share to the frame's centre instead of the point above its axle.
    """
    m, c, k = mass.tolil(), damping.tolil(), stiffness.tolil()
    wheels = case.wheels
    for bogie in case.bogies:
        ia, ib = bogie.wheels
        da, db = wheel_dofs(ia), wheel_dofs(ib)
        ba, bb = int(da[BOGIE]), int(db[BOGIE])
        frame = wheels[ia].vehicle.m_bg3 + wheels[ib].vehicle.m_bg3
        half_base = abs(wheels[ia].offset - wheels[ib].offset) / 2
        inertia = bogie.pitch_inertia or frame * half_base**2
        bounce = frame / 4 * np.array([[1.0, 1.0], [1.0, 1.0]])
        pitch = inertia / (4 * half_base**2) * np.array([[1.0, -1.0], [-1.0, 1.0]])
        block = np.ix_([ba, bb], [ba, bb])
        m[block] = (
            np.asarray(m[block].toarray())
            - np.diag([wheels[ia].vehicle.m_bg3, wheels[ib].vehicle.m_bg3])
            + bounce
            + pitch
        )
        for dofs, spec in ((da, wheels[ia]), (db, wheels[ib])):
            car, own = int(dofs[CAR_BODY]), int(dofs[BOGIE])
            for matrix, value in (
                (k, spec.vehicle.k_bg34),
                (c, spec.vehicle.link_dampers()[0]),
            ):
                old = np.zeros(matrix.shape[0])
                old[car], old[own] = 1.0, -1.0
                new = np.zeros(matrix.shape[0])
                new[car], new[ba], new[bb] = 1.0, -0.5, -0.5
                rows = sorted({car, ba, bb})  # own is ba or bb
                sub = np.ix_(rows, rows)
                change = value * (np.outer(new, new) - np.outer(old, old))[sub]
                matrix[sub] = np.asarray(matrix[sub].toarray()) + change
    return m.tocsr(), c.tocsr(), k.tocsr()


def wheel_dofs(wheel: int) -> NDArray[np.int64]:
    """Global DOFs (car body, bogie, wheelset, contact mass, rotation) of wheel ``wheel``."""
    return VEHICLE_DOFS * wheel + np.arange(VEHICLE_DOFS, dtype=np.int64)


def wheel_hertz_constant(case: Case, wheel: WheelParams) -> float:
    """C_H of one wheel on the rail: ``contact.c_h`` or exact Hertz theory for its radius."""
    contact = case.contact
    return contact.c_h or hertz_constant(
        wheel_radius=wheel.r_w,
        rail_crown_radius=case.track.rail_crown_radius,
        e_wheel=contact.e_w,
        nu_wheel=contact.nu_w,
        e_rail=case.track.e_r,
        nu_rail=case.track.nu_r,
        wheel_transverse_radius=contact.wheel_transverse_radius,
    )


def vehicle_static_deflections(vehicle: VehicleParams) -> FloatArray:
    """Static compressions of the three links (m4–m3, m3–m2, m2–m1) under gravity [m].

    Each link carries the weight of the masses above it: W4/k_bg34, (W4+W3)/k_bg23,
    (W4+W3+W2)/k_bg12.
    """
    weights = np.array(vehicle.masses[:3]) * GRAVITY
    carried = np.cumsum(weights)
    return carried / np.array([vehicle.k_bg34, vehicle.k_bg23, vehicle.k_bg12])


@dataclass
class SystemModel:
    """Linear part of eq. (14) for one case and the data the contact needs."""

    case: Case
    layout: TrackLayout
    mass: sp.csr_matrix
    damping: sp.csr_matrix
    stiffness: sp.csr_matrix
    gravity: FloatArray
    c_h: float  # the leading wheel's
    pad_stiffness: FloatArray  # per sleeper [N/m]
    pad_damping: FloatArray  # per sleeper [N·s/m]
    c_h_wheels: tuple[float, ...] = ()  # C_H of every wheel, leading first
    gaps: GapLinks | None = None  # the unilateral (gapped) support links, if any

    @property
    def n_wheels(self) -> int:
        return self.case.n_wheels

    @property
    def n_dofs(self) -> int:
        return self.mass.shape[0]

    @classmethod
    def build(cls, case: Case) -> SystemModel:
        n_vehicle = VEHICLE_DOFS * case.n_wheels
        layout = track_layout(case.track, n_vehicle)
        n = n_vehicle + layout.n_dofs
        m_t, c_t, k_t = assemble_track(case.track, layout, n)
        blocks = [vehicle_matrices(spec.vehicle) for spec in case.wheels]
        no_track = sp.csr_matrix((n - n_vehicle, n - n_vehicle))

        def full(which: int, track_part: sp.csr_matrix) -> sp.csr_matrix:
            vehicles = [sp.csr_matrix(block[which]) for block in blocks]
            return (sp.block_diag([*vehicles, no_track]) + track_part).tocsr()

        gravity = np.zeros(n)
        for i, spec in enumerate(case.wheels):
            dofs = wheel_dofs(i)
            gravity[dofs[:4]] = np.array(spec.vehicle.masses) * GRAVITY
            gravity[dofs[ROTATION]] = spec.vehicle.drive_torque
        mass, damping, stiffness = full(0, m_t), full(1, c_t), full(2, k_t)
        if case.bogies:
            mass, damping, stiffness = share_bogie_frames(case, mass, damping, stiffness)
        c_h_wheels = tuple(wheel_hertz_constant(case, spec.wheel) for spec in case.wheels)
        pad_factor = support_factors(case.track)[0]
        return cls(
            case=case,
            layout=layout,
            pad_stiffness=case.track.k_pad * pad_factor,
            pad_damping=case.track.c_pad * pad_factor,
            mass=mass,
            damping=damping,
            stiffness=stiffness,
            gravity=gravity,
            c_h=c_h_wheels[0],
            c_h_wheels=c_h_wheels,
            gaps=GapLinks.build(case.track, layout),
        )

    def pad_forces(self, q: FloatArray, v: FloatArray) -> FloatArray:
        """Force in every rail pad, compression positive [N] (rows: time if q is 2-D)."""
        rail_w = self.layout.rail[self.layout.sleeper_node, 0]
        sl = self.layout.sleeper
        pads = self.pad_stiffness * (q[..., rail_w] - q[..., sl]) + self.pad_damping * (
            v[..., rail_w] - v[..., sl]
        )
        gaps = self.gaps
        if gaps is not None and gaps.rail_sleeper.any():
            # a gapped pad carries its nonlinear force
            pads[..., gaps.sleepers[gaps.rail_sleeper] - 1] = gaps.link_forces(q, v)[
                ..., gaps.rail_sleeper
            ]
        return pads
