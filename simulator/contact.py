"""Wheel–rail line contact: distributed Hertz law, hysteretic damping, friction and slip.

The contact line runs along the rail under the wheel, divided into quadratic elements of three
points each (the points move with the wheel centre). At each point the penetration is

    δ_j = z_1 − w(x_j) + g_j,   g_j = −ξ_j²/(2R_W) + Δr(θ_j)·cos α_j,

where z_1 is the displacement of the mass in contact (down positive), w(x) the rail deflection
(Hermite interpolation of the rail finite elements) plus the depression of the rail surface
(dipped welds, irregularity; :mod:`simulator.rail`), ξ_j the offset ahead of the wheel centre,
α_j = asin(ξ_j/R_W), θ_j = α_j + φ the material angle and Δr the wheel's radius deviation. The
smooth part is Hertz's parabolic gap (Johnson 1985, §4.1).

Normal law: the pressure per unit length is p = k_l·δ⁺·D, with k_l = 3·C_H/(4·√(2R_W)). On the
parabolic gap of a smooth wheel it integrates exactly to F = C_H·δ₀^(3/2) (the elastic-bedding
form of Hertz line contact; Kik & Piotrowski 1996; Piotrowski & Kik 2008, Vehicle Syst. Dyn. 46,
27–48, doi:10.1080/00423110701586444). Each element integrates the positive part of its
quadratic exactly (split at its roots, 3-point Gauss on each part), so the law holds whatever
the element count. D is the hysteretic damping factor 1 + χ·δ̇/δ̇_max:

* Flores et al. (2011), Nonlinear Dyn. 65, 1–19, doi:10.1007/s11071-010-9884-x: χ = 8(1−e)/(5e);
* Lankarani & Nikravesh (1990), J. Mech. Des. 112, 369–376, doi:10.1115/1.2912617:
  χ = 3(1−e²)/4.

Friction: f_T = μ(v_s)·sgn_reg(k_s·v_s)·F_N at each point with μ = μ_X + (μ_X0 − μ_X)·exp(γ_v|v_s|),
sgn_reg = (2/π)·atan or tanh (Pennestrì et al. 2016, Nonlinear Dyn. 83, 1785–1801,
doi:10.1007/s11071-015-2485-3). The slip speed v_s = V − Ω·ρ uses the distance ρ = R_W − z_1 + w
from the wheel centre to the rail surface, so that a smooth wheel rolling at Ω = V/ρ does not
slip anywhere in the contact.

Moment on the wheel (rolling sense positive): Σ f_T·ρ − Σ F·∂δ/∂φ. The second term is the
moment of the normal forces that is consistent with the contact's potential energy (it vanishes
for a round wheel, whose normal forces all pass through the centre).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from simulator import _contact_kernel as kernel
from simulator.params import ContactParams, FlatDefect, ScaleDefect, WheelParams
from simulator.wheel import WheelProfile

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


class ContactWindowError(RuntimeError):
    """The contact reached the end of the contact line: the line is too short for this case."""


def damping_coefficient(law: str, restitution: float) -> float:
    """χ of the hysteretic damping factor 1 + χ·δ̇/δ̇_max for the chosen law."""
    if law == "flores":
        return 8.0 * (1.0 - restitution) / (5.0 * restitution)
    if law == "lankarani_nikravesh":
        return 3.0 * (1.0 - restitution**2) / 4.0
    return 0.0


def line_stiffness(c_h: float, r_w: float) -> float:
    """Bedding stiffness k_l [N/m²] for which ∫k_l·δ dx on a parabolic gap is C_H·δ₀^1.5."""
    return 3.0 * c_h / (4.0 * np.sqrt(2.0 * r_w))


def friction_coefficient(slip: float, params: ContactParams) -> tuple[float, float]:
    """Signed friction coefficient m(v_s) = μ(v_s)·sgn_reg(k_s·v_s) and dm/dv_s."""
    reg = 0 if params.friction_regularisation == "atan" else 1
    m, dm = kernel.friction(float(slip), params.mu_x0, params.mu_x, params.gamma_v, params.k_s, reg)
    return float(m), float(dm)


def contact_half_length(contact: ContactParams, wheel: WheelParams) -> float:
    """Half-length of the contact line: the given one, lengthened for high scales and long flats.

    A scale of height h first touches the rail about √(2·R_W·h) ahead of its apex; a flat
    touches near its ends.
    """
    half = contact.contact_length / 2
    for defect in wheel.defects:
        if isinstance(defect, ScaleDefect):
            half = max(half, 1.15 * np.sqrt(2 * wheel.r_w * defect.height) + 0.002)
        elif isinstance(defect, FlatDefect):
            half = max(half, 0.6 * defect.length + 0.005)
    return float(half)


@dataclass(frozen=True)
class StepGeometry:
    """Where the contact line is on the rail during one time step."""

    wheel_x: float
    first_element: int  # first rail element under the contact line
    dofs: IntArray  # global DOFs of S: [z1, φ, (w, θ) of the rail nodes spanned]


@dataclass
class ContactState:
    """The contact's forces on S and their effective tangent, with the recorded quantities."""

    forces: FloatArray  # generalised contact forces on S (down positive; φ in the rolling sense)
    jacobian: FloatArray  # ∂q/∂q_S + c_v·∂q/∂q̇_S
    normal_force: float
    friction_force: float
    slip_speed: float
    radius: float
    element_force: FloatArray  # force of every contact element [N]


class LineContact:
    """The contact line of one wheel: geometry per step, forces and tangent per iteration."""

    def __init__(
        self,
        params: ContactParams,
        wheel: WheelParams,
        profile: WheelProfile,
        c_h: float,
        rail_element_length: float,
        rail_dofs: IntArray,
        z1_dof: int,
        phi_dof: int,
        speed: float,
        rail_surface: tuple[FloatArray, float] | None = None,
        rail_phi: float = 0.0,
    ) -> None:
        self.params = params
        self.profile = profile
        self.r_w = wheel.r_w
        self.c_h = c_h
        self.k_l = line_stiffness(c_h, wheel.r_w)
        self.chi = damping_coefficient(params.damping_law, params.restitution)
        self.speed = speed
        half = contact_half_length(params, wheel)
        n_el = max(params.n_elements_min, int(np.ceil(2 * half / params.element_length_max)))
        self.n_elements = n_el
        self.half_length = half
        self.element_length = 2 * half / n_el
        self.xi = np.linspace(-half, half, 2 * n_el + 1)
        self.xi_elements = 0.5 * (self.xi[0:-1:2] + self.xi[2::2])
        self.alpha = np.arcsin(self.xi / self.r_w)
        self.cos_alpha = np.cos(self.alpha)
        self.tan_alpha = np.tan(self.alpha)
        self.rail_element_length = rail_element_length
        self.rail_phi = rail_phi  # shear parameter of the rail elements (0: Euler–Bernoulli)
        self.rail_dofs = rail_dofs  # (n_nodes, 2): global DOFs (w, θ) of each rail node
        self.z1_dof = z1_dof
        self.phi_dof = phi_dof
        # where each point reads the profile, relative to φ: its material angle α_j, or, for an
        # equivalent profile (simulator.contact_laws), the wheel's rotation itself
        self._read_angle = self.alpha
        self.roll = 1.0
        if profile.pointwise:
            self._read_angle = np.zeros_like(self.alpha)
            self.cos_alpha = np.ones_like(self.alpha)
            self.tan_alpha = np.zeros_like(self.alpha)
            self.roll = 0.0
        n_tab = len(profile.table) - 1
        self._table_pos = self._read_angle * (n_tab / (2 * np.pi))
        # depression of the rail top along the track (welds, roughness); one zero: a smooth rail
        self.rail_table, self.rail_step = rail_surface or (np.zeros(1), 1.0)
        self._reg = 0 if params.friction_regularisation == "atan" else 1
        self._element_force = np.zeros(n_el)
        self._work = np.empty((len(self.xi), 14))  # the kernel's scratch space
        self._work_col = np.empty(len(self.xi), dtype=np.int64)
        self._totals = np.zeros(4)

    def geometry(self, wheel_x: float) -> StepGeometry:
        """The rail elements under the contact line and the DOF set S for the wheel at x."""
        inv_le = 1.0 / self.rail_element_length
        first = int(np.floor((wheel_x + self.xi[0]) * inv_le))
        last = int(np.floor((wheel_x + self.xi[-1]) * inv_le)) + 1
        if first < 0 or last >= len(self.rail_dofs):
            raise ContactWindowError("the contact line left the modelled rail")
        rail = self.rail_dofs[first : last + 1].reshape(-1)
        dofs = np.concatenate([[self.z1_dof, self.phi_dof], rail]).astype(np.int64)
        return StepGeometry(wheel_x=wheel_x, first_element=first, dofs=dofs)

    def evaluate(
        self,
        geom: StepGeometry,
        q_s: FloatArray,
        qdot_s: FloatArray,
        c_v: float,
        *,
        check_window: bool = True,
    ) -> ContactState:
        """Contact forces on S for displacements ``q_s`` and velocities ``qdot_s`` of S.

        ``c_v`` is ∂q̇/∂q of the integrator (γ/(βΔt) for Newmark; 0 for a static solve).
        """
        p = self.params
        n_s = len(geom.dofs)
        q_out = np.empty(n_s)
        jac = np.empty((n_s, n_s))
        totals = self._totals
        at_end = kernel.evaluate_contact_into(
            geom.wheel_x,
            geom.first_element,
            np.ascontiguousarray(q_s, dtype=np.float64),
            np.ascontiguousarray(qdot_s, dtype=np.float64),
            float(c_v),
            self.xi,
            self.cos_alpha,
            self.tan_alpha,
            self._table_pos,
            self.profile.table,
            self.profile.slope_table,
            self.profile.curvature_table,
            self.profile.stiffness_table,
            self.profile.block_bounds,
            self.profile.block,
            p.round_tread_merge,
            self.rail_table,
            self.rail_step,
            self.rail_element_length,
            self.rail_phi,
            self.r_w,
            self.speed,
            self.k_l,
            self.roll,
            self.chi,
            p.penetration_velocity_max,
            self.element_length,
            p.mu_x0,
            p.mu_x,
            p.gamma_v,
            p.k_s,
            self._reg,
            q_out,
            jac,
            self._element_force,
            totals,
            self._work,
            self._work_col,
        )
        if check_window and at_end:
            raise ContactWindowError(
                f"the contact reached the end of the {2 * self.half_length * 1e3:.1f} mm contact "
                "line: lengthen contact.contact_length"
            )
        total = float(totals[0])
        if total > 0:
            radius = float(totals[3]) / total
            slip = float(totals[2]) / total
        else:
            radius = self.r_w + float(self.profile.deviation(np.array([q_s[1]]))[0][0])
            slip = 0.0
        return ContactState(
            forces=q_out,
            jacobian=jac,
            normal_force=total,
            friction_force=float(totals[1]),
            slip_speed=slip,
            radius=radius,
            element_force=self._element_force.copy(),
        )

    def largest_gap(self, phi: float, wheel_x: float | None = None) -> float:
        """Largest g over the contact line at wheel rotation φ: how far the wheel's lowest point
        reaches below (+) or stays above (−) a round wheel's [m]. With ``wheel_x`` and a rail
        surface that is not smooth, the largest g − r(x) over the line (the rail's depression r
        there counts as the wheel's being higher)."""
        dev, _ = self.profile.deviation(self._read_angle + phi)
        gap = -(self.xi**2) / (2 * self.r_w) + dev * self.cos_alpha
        if wheel_x is not None and len(self.rail_table) > 1:
            x = np.arange(len(self.rail_table)) * self.rail_step
            gap = gap - np.interp(wheel_x + self.xi, x, self.rail_table)
        return float(np.max(gap))

    def rail_point_load(self, x: float, load: float) -> tuple[IntArray, FloatArray]:
        """DOFs and consistent nodal forces of a vertical point load at track position x."""
        le = self.rail_element_length
        e = int(np.floor(x / le))
        h = np.empty(4)
        kernel.hermite(x / le - e, le, self.rail_phi, h)
        return self.rail_dofs[e : e + 2].reshape(-1), load * h
