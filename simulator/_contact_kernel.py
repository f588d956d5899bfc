"""Compiled inner loop of the line contact (numba): see :mod:`simulator.contact` for the model.

One call evaluates, for the current iterate of the DOFs of the contact set S, the penetration at
every point of the contact line, the exact integral of the positive part of each element's
quadratic, the damped pressure, friction, the generalised forces on S and their tangent.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

GAUSS_S = np.array([0.5 - 0.5 * math.sqrt(0.6), 0.5, 0.5 + 0.5 * math.sqrt(0.6)])
GAUSS_W = np.array([5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0])
TWO_PI = 2.0 * math.pi


@njit(cache=True, fastmath=True)
def hermite(s: float, le: float, phi: float, out: np.ndarray) -> None:
    """Deflection shape functions of a beam element at s ∈ [0, 1] for (w1, θ1, w2, θ2).

    φ = 12EI/(κGA·l²): 0 gives the cubic Hermite functions of the Euler–Bernoulli element; φ > 0
    the interdependent functions of the Timoshenko element (Reddy 1997, Commun. Numer. Methods
    Eng. 13, 495–510).
    """
    s2 = s * s
    s3 = s2 * s
    inv = 1.0 / (1.0 + phi)
    out[0] = (2.0 * s3 - 3.0 * s2 - phi * s + 1.0 + phi) * inv
    out[1] = le * (s3 - (2.0 + 0.5 * phi) * s2 + (1.0 + 0.5 * phi) * s) * inv
    out[2] = (-2.0 * s3 + 3.0 * s2 + phi * s) * inv
    out[3] = le * (s3 - (1.0 - 0.5 * phi) * s2 - 0.5 * phi * s) * inv


@njit(cache=True, fastmath=True)
def profile_lookup(table: np.ndarray, pos: float) -> float:
    """Linear interpolation of a table over one revolution at table position ``pos``.

    ``pos`` = θ·n/(2π) for a table of n intervals over one revolution, wrapped into [0, n).
    """
    n = table.shape[0] - 1
    k = int(pos)
    if k >= n:
        k = n - 1
    return table[k] + (pos - k) * (table[k + 1] - table[k])


@njit(cache=True, fastmath=True)
def positive_parts(d0: float, dm: float, d1: float, edges: np.ndarray) -> int:
    """Sub-intervals of [0, 1] where the quadratic through (0, d0), (½, dm), (1, d1) is > 0.

    Writes up to three (lo, hi) pairs into ``edges`` and returns their number.
    """
    c0 = d0
    c1 = -3.0 * d0 + 4.0 * dm - d1
    c2 = 2.0 * d0 - 4.0 * dm + 2.0 * d1
    r1 = 1.0
    r2 = 1.0
    scale = abs(c0) + abs(c1) + abs(c2)
    if abs(c2) > 1e-14 * scale:
        disc = c1 * c1 - 4.0 * c2 * c0
        if disc > 0.0:
            sq = math.sqrt(disc)
            qq = -0.5 * (c1 + math.copysign(sq, c1))
            ra = qq / c2
            rb = c0 / qq if qq != 0.0 else 1.0
            r1 = min(max(min(ra, rb), 0.0), 1.0)
            r2 = min(max(max(ra, rb), 0.0), 1.0)
    elif c1 != 0.0:
        r1 = min(max(-c0 / c1, 0.0), 1.0)
    n = 0
    for i in range(3):
        lo = 0.0 if i == 0 else (r1 if i == 1 else r2)
        hi = r1 if i == 0 else (r2 if i == 1 else 1.0)
        if hi <= lo:
            continue
        mid = 0.5 * (lo + hi)
        if c0 + c1 * mid + c2 * mid * mid > 0.0:
            edges[n, 0] = lo
            edges[n, 1] = hi
            n += 1
    return n


@njit(cache=True, fastmath=True)
def friction(slip: float, mu_x0: float, mu_x: float, gamma_v: float, k_s: float, reg: int):
    """m(v_s) = [μ_X + (μ_X0 − μ_X)·exp(γ_v·|v_s|)]·sgn_reg(k_s·v_s) and dm/dv_s.

    ``reg`` 0: (2/π)·atan, 1: tanh.
    """
    decay = math.exp(gamma_v * abs(slip))
    mu = mu_x + (mu_x0 - mu_x) * decay
    sign = 1.0 if slip > 0 else (-1.0 if slip < 0 else 0.0)
    dmu = (mu_x0 - mu_x) * gamma_v * sign * decay
    x = k_s * slip
    if reg == 0:
        sg = (2.0 / math.pi) * math.atan(x)
        dsg = (2.0 / math.pi) * k_s / (1.0 + x * x)
    else:
        sg = math.tanh(x)
        dsg = k_s * (1.0 - sg * sg)
    return mu * sg, dmu * sg + mu * dsg


@njit(cache=True, fastmath=True)
def evaluate_contact_into(
    wheel_x: float,
    first_element: int,
    q_s: np.ndarray,
    qdot_s: np.ndarray,
    c_v: float,
    xi: np.ndarray,
    cos_alpha: np.ndarray,
    tan_alpha: np.ndarray,
    table_pos: np.ndarray,
    table: np.ndarray,
    slope_table: np.ndarray,
    curvature_table: np.ndarray,
    stiffness_table: np.ndarray,
    block_bounds: np.ndarray,
    block: int,
    merge: int,
    rail_table: np.ndarray,
    rail_step: float,
    rail_le: float,
    rail_phi: float,
    r_w: float,
    speed: float,
    k_l: float,
    roll: float,
    chi: float,
    v_max: float,
    element_length: float,
    mu_x0: float,
    mu_x: float,
    gamma_v: float,
    k_s: float,
    reg: int,
    q_out: np.ndarray,
    jac: np.ndarray,
    element_force: np.ndarray,
    totals: np.ndarray,
    work: np.ndarray,
    col: np.ndarray,
) -> int:
    """Contact forces on S and their tangent for the iterate (q_s, qdot_s).

    S = [z1, φ, rail DOFs of the nodes from ``first_element`` on]. ``merge`` > 1: where the
    wheel is round under the whole line and the rail smooth (no irregularity table), ``merge``
    consecutive elements are integrated as one quadratic element over their end and middle
    points (:func:`merged_range`); their forces are then shared out to the elements it covers
    (:func:`_share_out`, for the pressure record). Fills ``q_out`` (|S|),
    ``jac`` (|S|×|S|, ∂q/∂q_S + c_v·∂q/∂q̇_S), ``element_force`` and ``totals`` =
    (F_N, F_T, Σ F·v_s, Σ F·R). Returns 1 when the contact touches an end of the line, else 0.
    ``stiffness_table`` (like ``table``): the factor on k_l at the wheel's rotation, read only
    for an equivalent profile (``roll`` 0; the half-space's fitted factor,
    :mod:`simulator.contact_laws`).
    ``roll`` 1: the profile is the tread's, read at each point's material angle (the rolling
    terms of the penetration rate count); 0: an equivalent profile read at the wheel's rotation
    for every point (``table_pos`` all 0), whose rate is Ω·∂g/∂φ alone.
    ``work`` (≥ n_points × 14) and ``col`` (≥ n_points) are scratch space, so that a caller
    that evaluates many times allocates nothing.
    """
    n_pts = xi.shape[0]
    n_el = (n_pts - 1) // 2
    n_s = q_s.shape[0]
    z1 = q_s[0]
    phi = q_s[1]
    z1_dot = qdot_s[0]
    omega = qdot_s[1]
    n_tab = table.shape[0] - 1
    inv_le = 1.0 / rail_le
    for i in range(n_s):
        q_out[i] = 0.0
        for k in range(n_s):
            jac[i, k] = 0.0
    for i in range(4):
        totals[i] = 0.0
    for e in range(n_el):
        element_force[e] = 0.0

    # Points that can touch: δ ≤ z1 − w_lower + max Δr − ξ²/(2R_W). The Hermite cubic of an
    # element stays above min(w1, w2) − (4/27)·le·(|θ1| + |θ2|).
    w_low = 1e300
    theta_max = 0.0
    for c in range(2, n_s, 2):
        w_low = min(w_low, q_s[c])
        theta_max = max(theta_max, abs(q_s[c + 1]))
    w_low -= (8.0 / 27.0) * rail_le * theta_max
    # the rail surface's shallowest point under the line (a depression r > 0 lowers it)
    r_low = 0.0
    if rail_table.shape[0] > 1:
        r_low = 1e300
        k_first = max(0, int(math.floor((wheel_x + xi[0]) / rail_step)))
        k_last = min(rail_table.shape[0] - 1, int(math.ceil((wheel_x + xi[n_pts - 1]) / rail_step)))
        for k in range(k_first, k_last + 1):
            r_low = min(r_low, rail_table[k])
    w_low += r_low
    base = (phi % TWO_PI) * (n_tab / TWO_PI)
    k_eff = k_l
    if roll == 0.0:
        k_base = min(int(base), n_tab - 1)
        k_eff = k_l * (
            stiffness_table[k_base]
            + (base - k_base) * (stiffness_table[k_base + 1] - stiffness_table[k_base])
        )
    b_lo = int(math.floor((base + table_pos[0]) / block)) - 1
    b_hi = int(math.floor((base + table_pos[n_pts - 1]) / block)) + 1
    n_blocks = block_bounds.shape[0]
    dev_max = 0.0
    live = False  # whether the wheel's profile is anything but round under the line
    for b in range(b_lo, b_hi + 1):
        dev_max = max(dev_max, block_bounds[b % n_blocks, 0])
        live = live or block_bounds[b % n_blocks, 1] != 0.0
    reach = z1 - w_low + dev_max
    if reach <= 0.0:
        return 0
    xi_lim = math.sqrt(2.0 * r_w * reach) * 1.0001 + 1e-9
    step = xi[1] - xi[0]
    j_lo = max(0, int(math.floor((-xi_lim - xi[0]) / step)) - 2)
    j_hi = min(n_pts - 1, int(math.ceil((xi_lim - xi[0]) / step)) + 2)
    e_lo = j_lo // 2
    e_hi = min(n_el - 1, j_hi // 2)
    rough = rail_table.shape[0] > 1
    st = 1  # points from an element's first point to its middle one
    if merge > 1 and not live and not rough:
        st, e_lo, e_hi = merged_range(e_lo, e_hi, n_el, merge)
    p_lo = 2 * st * e_lo
    p_hi = 2 * st * e_hi + 2 * st

    delta = work[:, 0]
    ddot = work[:, 1]
    dgphi = work[:, 2]
    d2gphi = work[:, 3]
    dddot_dphi = work[:, 4]
    rho = work[:, 5]
    dev_pt = work[:, 6]
    mu_pt = work[:, 7]  # signed friction coefficient m(v_s) at each point, and dm/dv_s
    dmu_pt = work[:, 8]
    herm = work[:, 9:13]
    mu_done = work[:, 13]  # friction is evaluated only at the points of touching elements
    for j in range(p_lo, p_hi + 1, st):
        x = wheel_x + xi[j]
        e = int(math.floor(x * inv_le))
        # stay inside S even when rounding puts a point at the end of the line on a node
        e = min(max(e, first_element), first_element + (n_s - 2) // 2 - 2)
        hermite(x * inv_le - e, rail_le, rail_phi, herm[j])
        c = 2 + 2 * (e - first_element)
        col[j] = c
        w = 0.0
        wd = 0.0
        for k in range(4):
            w += herm[j, k] * q_s[c + k]
            wd += herm[j, k] * qdot_s[c + k]
        if rough:
            w += profile_lookup(rail_table, min(max(x / rail_step, 0.0), rail_table.shape[0] - 1.0))
        dev = 0.0
        slope = 0.0
        curv = 0.0
        if live:
            pos = base + table_pos[j]
            if pos < 0.0:
                pos += n_tab
            elif pos >= n_tab:
                pos -= n_tab
            k0 = min(int(pos), n_tab - 1)
            frac = pos - k0
            dev = table[k0] + frac * (table[k0 + 1] - table[k0])
            slope = slope_table[k0] + frac * (slope_table[k0 + 1] - slope_table[k0])
            curv = curvature_table[k0] + frac * (curvature_table[k0 + 1] - curvature_table[k0])
        dev_pt[j] = dev
        g = -xi[j] * xi[j] / (2.0 * r_w) + dev * cos_alpha[j]
        dgphi[j] = slope * cos_alpha[j]
        d2gphi[j] = curv * cos_alpha[j]
        if roll != 0.0:
            dgxi = -xi[j] / r_w + (slope - dev * tan_alpha[j]) / r_w
            # ∂δ̇/∂φ through the rolling terms of the penetration rate
            dddot_dphi[j] = -speed * (curv - slope * tan_alpha[j]) / r_w + omega * d2gphi[j]
        else:
            dgxi = -xi[j] / r_w
            dddot_dphi[j] = omega * d2gphi[j]
        delta[j] = z1 - w + g
        ddot[j] = z1_dot - wd - speed * dgxi + omega * dgphi[j]
        rho[j] = r_w - z1 + w
        mu_done[j] = 0.0

    edges = np.empty((3, 2))
    at_end = 0
    inv_vmax = chi / v_max
    length = element_length * st
    for e in range(e_lo, e_hi + 1):
        p0 = 2 * st * e
        pm = p0 + st
        p1 = pm + st
        d0 = delta[p0]
        dm = delta[pm]
        d1 = delta[p1]
        if d0 <= 0.0 and dm <= 0.0 and d1 <= 0.0:
            c1 = -3.0 * d0 + 4.0 * dm - d1
            c2 = 2.0 * d0 - 4.0 * dm + 2.0 * d1
            if c2 >= 0.0:
                continue
            sv = -c1 / (2.0 * c2)
            if sv <= 0.0 or sv >= 1.0 or d0 + c1 * sv + c2 * sv * sv <= 0.0:
                continue
        n_parts = positive_parts(d0, dm, d1, edges)
        if n_parts == 0:
            continue
        if e == 0 or st * (e + 1) >= n_el:
            at_end = 1
        for pa in (p0, pm, p1):
            if mu_done[pa] == 0.0:
                mu_pt[pa], dmu_pt[pa] = friction(
                    speed - omega * rho[pa], mu_x0, mu_x, gamma_v, k_s, reg
                )
                mu_done[pa] = 1.0
        # the element's nodal forces and its (symmetric) stiffness and damping matrices,
        # integrated over the parts where the penetration is positive (3-point Gauss)
        e0 = ddot[p0]
        em = ddot[pm]
        e1 = ddot[p1]
        f0 = f1 = f2 = 0.0
        k00 = k01 = k02 = k11 = k12 = k22 = 0.0
        l00 = l01 = l02 = l11 = l12 = l22 = 0.0
        for part in range(n_parts):
            lo = edges[part, 0]
            span = edges[part, 1] - lo
            for g_i in range(3):
                sq = lo + span * GAUSS_S[g_i]
                wq = span * GAUSS_W[g_i] * length
                n0 = (2.0 * sq - 1.0) * (sq - 1.0)
                n1 = 4.0 * sq * (1.0 - sq)
                n2 = sq * (2.0 * sq - 1.0)
                dq = n0 * d0 + n1 * dm + n2 * d1
                ddq = n0 * e0 + n1 * em + n2 * e1
                factor = 1.0 + ddq * inv_vmax
                damped = factor > 0.0
                if not damped:
                    factor = 0.0
                dpos = dq if dq > 0.0 else 0.0
                wp = wq * k_eff * dpos * factor
                kk = wq * k_eff * factor if dq > 0.0 else 0.0
                cc = wq * k_eff * dpos * inv_vmax if damped else 0.0
                kk += c_v * cc
                f0 += wp * n0
                f1 += wp * n1
                f2 += wp * n2
                k00 += kk * n0 * n0
                k01 += kk * n0 * n1
                k02 += kk * n0 * n2
                k11 += kk * n1 * n1
                k12 += kk * n1 * n2
                k22 += kk * n2 * n2
                l00 += cc * n0 * n0
                l01 += cc * n0 * n1
                l02 += cc * n0 * n2
                l11 += cc * n1 * n1
                l12 += cc * n1 * n2
                l22 += cc * n2 * n2
        k0_, k1_, k2_ = (k00, k01, k02), (k01, k11, k12), (k02, k12, k22)  # rows of K
        l0_, l1_, l2_ = (l00, l01, l02), (l01, l11, l12), (l02, l12, l22)  # rows of the damping
        if col[p0] == col[p1]:
            # the element lies on one rail element: every point has the same rail columns
            c = col[p0]
            _assemble_node(p0, f0, k0_, l0_, p0, st, c, herm, dgphi, d2gphi, dddot_dphi, rho,
                           mu_pt, dmu_pt, omega, c_v, q_out, jac)  # fmt: skip
            _assemble_node(pm, f1, k1_, l1_, p0, st, c, herm, dgphi, d2gphi, dddot_dphi, rho,
                           mu_pt, dmu_pt, omega, c_v, q_out, jac)  # fmt: skip
            _assemble_node(p1, f2, k2_, l2_, p0, st, c, herm, dgphi, d2gphi, dddot_dphi, rho,
                           mu_pt, dmu_pt, omega, c_v, q_out, jac)  # fmt: skip
        else:
            _assemble_straddling(p0, st, f0, f1, f2, k0_, k1_, k2_, l0_, l1_, l2_, col, herm,
                                 dgphi, d2gphi, dddot_dphi, rho, mu_pt, dmu_pt, omega, c_v,
                                 q_out, jac)  # fmt: skip
        for pa, fa in ((p0, f0), (pm, f1), (p1, f2)):
            totals[0] += fa
            totals[1] += mu_pt[pa] * fa
            totals[2] += fa * (speed - omega * rho[pa])
            totals[3] += fa * (r_w + dev_pt[pa])
        if st == 1:
            element_force[e] += f0 + f1 + f2
        else:
            _share_out(f0 + f1 + f2, d0, dm, d1, e0, em, e1, inv_vmax, st, element_force[st * e :])
    return at_end


@njit(cache=True, fastmath=True)
def merged_range(e_lo: int, e_hi: int, n_el: int, merge: int) -> tuple[int, int, int]:
    """(points from an element's first point to its middle one, first and last element) of the
    merged elements that cover elements ``e_lo`` … ``e_hi``; unmerged (1, e_lo, e_hi) when the
    merged elements would run past the line's end.

    On a round wheel and a smooth rail the penetration is Hertz's parabolic gap less the rail's
    Hermite cubic, which a quadratic over a few millimetres follows closely, and the positive
    part is still integrated exactly: merging costs no accuracy there (simulator.fast.fast_contact).
    """
    k_lo = e_lo // merge
    k_hi = e_hi // merge
    if (k_hi + 1) * merge > n_el:
        return 1, e_lo, e_hi
    return merge, k_lo, k_hi


@njit(cache=True, fastmath=True)
def _share_out(
    total: float,
    d0: float,
    dm: float,
    d1: float,
    e0: float,
    em: float,
    e1: float,
    inv_vmax: float,
    n: int,
    out: np.ndarray,
) -> None:
    """Share a merged element's force ``total`` out to the ``n`` elements it covers, by the
    damped pressure at each one's middle (for the pressure record: the forces on S and their
    tangent come from the merged element)."""
    weights = 0.0
    best = 0
    best_d = -1e300
    for i in range(n):
        s = (i + 0.5) / n
        d = (2.0 * s - 1.0) * (s - 1.0) * d0 + 4.0 * s * (1.0 - s) * dm + s * (2.0 * s - 1.0) * d1
        dd = (2.0 * s - 1.0) * (s - 1.0) * e0 + 4.0 * s * (1.0 - s) * em + s * (2.0 * s - 1.0) * e1
        out[i] = max(d, 0.0) * max(1.0 + dd * inv_vmax, 0.0)  # the weight, for now
        weights += out[i]
        if d > best_d:
            best_d = d
            best = i
    if weights <= 0.0:
        out[best] = total
        return
    for i in range(n):
        out[i] *= total / weights


@njit(cache=True, fastmath=True, inline="always")
def _assemble_node(
    pa: int,
    fa: float,
    k_row: tuple[float, float, float],
    l_row: tuple[float, float, float],
    p0: int,
    st: int,
    c: int,
    herm: np.ndarray,
    dgphi: np.ndarray,
    d2gphi: np.ndarray,
    dddot_dphi: np.ndarray,
    rho: np.ndarray,
    mu_pt: np.ndarray,
    dmu_pt: np.ndarray,
    omega: float,
    c_v: float,
    q_out: np.ndarray,
    jac: np.ndarray,
) -> None:
    """Node ``pa``'s generalised forces and tangent, for an element whose three points
    (p0, p0 + st, p0 + 2·st) all lie on the rail element of columns c … c + 3 (the common case);
    ``k_row``, ``l_row``: the node's rows of the element's stiffness and damping matrices.

    With B_b = [1, ∂g/∂φ, −H_b] the point's row of ∂δ/∂q_S, the node's force derivative is
    dF_a = Σ_b k_ab·B_b (+ l_ab·∂δ̇/∂φ in the φ column); Q = −Bᵀ F plus friction on φ, so
    J = −B_aᵀ dF_a + the friction row.
    """
    p1 = p0 + st
    p2 = p1 + st
    ka0, ka1, ka2 = k_row
    la0, la1, la2 = l_row
    # dF_a over the columns (z1, φ, rail c … c + 3)
    d0 = ka0 + ka1 + ka2
    d1 = (
        ka0 * dgphi[p0]
        + ka1 * dgphi[p1]
        + ka2 * dgphi[p2]
        + la0 * dddot_dphi[p0]
        + la1 * dddot_dphi[p1]
        + la2 * dddot_dphi[p2]
    )
    r0 = -(ka0 * herm[p0, 0] + ka1 * herm[p1, 0] + ka2 * herm[p2, 0])
    r1 = -(ka0 * herm[p0, 1] + ka1 * herm[p1, 1] + ka2 * herm[p2, 1])
    r2 = -(ka0 * herm[p0, 2] + ka1 * herm[p1, 2] + ka2 * herm[p2, 2])
    r3 = -(ka0 * herm[p0, 3] + ka1 * herm[p1, 3] + ka2 * herm[p2, 3])
    ga = dgphi[pa]
    ra = rho[pa]
    m = mu_pt[pa]
    dmdv = dmu_pt[pa]
    ft = m * fa
    # normal part: Q = −Bᵀ F
    q_out[0] -= fa
    q_out[1] += ft * ra - fa * ga
    # row z1: −dF_a; row φ: (m·ρ − ∂g/∂φ)·dF_a (normal and friction moment); rail rows: H·dF_a
    s1 = m * ra - ga
    jac[0, 0] -= d0
    jac[0, 1] -= d1
    jac[0, c] -= r0
    jac[0, c + 1] -= r1
    jac[0, c + 2] -= r2
    jac[0, c + 3] -= r3
    # ∂v_s/∂q = Ω·B(no φ), ∂ρ/∂q = −B(no φ), ∂v_s/∂Ω = −ρ
    bz = fa * ra * dmdv * omega - ft
    jac[1, 0] += s1 * d0 + bz
    jac[1, 1] += s1 * d1 - fa * d2gphi[pa] - c_v * fa * ra * ra * dmdv
    jac[1, c] += s1 * r0 - bz * herm[pa, 0]
    jac[1, c + 1] += s1 * r1 - bz * herm[pa, 1]
    jac[1, c + 2] += s1 * r2 - bz * herm[pa, 2]
    jac[1, c + 3] += s1 * r3 - bz * herm[pa, 3]
    for k in range(4):
        h = herm[pa, k]
        q_out[c + k] += fa * h
        jac[c + k, 0] += h * d0
        jac[c + k, 1] += h * d1
        jac[c + k, c] += h * r0
        jac[c + k, c + 1] += h * r1
        jac[c + k, c + 2] += h * r2
        jac[c + k, c + 3] += h * r3


@njit(cache=True, fastmath=True)
def _assemble_straddling(
    p0: int,
    st: int,
    f0: float,
    f1: float,
    f2: float,
    k0: tuple[float, float, float],
    k1: tuple[float, float, float],
    k2: tuple[float, float, float],
    l0: tuple[float, float, float],
    l1: tuple[float, float, float],
    l2: tuple[float, float, float],
    col: np.ndarray,
    herm: np.ndarray,
    dgphi: np.ndarray,
    d2gphi: np.ndarray,
    dddot_dphi: np.ndarray,
    rho: np.ndarray,
    mu_pt: np.ndarray,
    dmu_pt: np.ndarray,
    omega: float,
    c_v: float,
    q_out: np.ndarray,
    jac: np.ndarray,
) -> None:
    """As :func:`_assemble_node` for the three nodes (p0, p0 + st, p0 + 2·st) of an element
    that crosses a rail node (its points on two rail elements): the general form over the
    columns it touches."""
    kc = np.array([k0, k1, k2])
    cl = np.array([l0, l1, l2])
    fnod = (f0, f1, f2)
    c_lo = min(col[p0], col[p0 + 2 * st])
    c_hi = max(col[p0], col[p0 + 2 * st]) + 4
    dforce = np.zeros((3, q_out.shape[0]))
    for a in range(3):
        for b in range(3):
            pb = p0 + b * st
            kab = kc[a, b]
            dforce[a, 0] += kab
            dforce[a, 1] += kab * dgphi[pb] + cl[a, b] * dddot_dphi[pb]
            cb = col[pb]
            for k in range(4):
                dforce[a, cb + k] -= kab * herm[pb, k]
    for a in range(3):
        pa = p0 + a * st
        fa = fnod[a]
        ca = col[pa]
        q_out[0] -= fa
        q_out[1] -= fa * dgphi[pa]
        jac[1, 1] -= fa * d2gphi[pa]
        for k in range(4):
            q_out[ca + k] += fa * herm[pa, k]
        m, dmdv = mu_pt[pa], dmu_pt[pa]
        ft = m * fa
        q_out[1] += ft * rho[pa]
        coef = m * rho[pa]
        for idx in range(2 + c_hi - c_lo):
            i = idx if idx < 2 else c_lo + idx - 2
            da = dforce[a, i]
            jac[0, i] -= da
            jac[1, i] += (coef - dgphi[pa]) * da
            for k in range(4):
                jac[ca + k, i] += herm[pa, k] * da
        bz = fa * rho[pa] * dmdv * omega - ft
        jac[1, 0] += bz
        for k in range(4):
            jac[1, ca + k] -= bz * herm[pa, k]
        jac[1, 1] -= c_v * fa * rho[pa] * dmdv * rho[pa]
