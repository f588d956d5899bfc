"""Compiled time loop of the fast path (numba): see :mod:`simulator.fast` for the method.

One call advances the state from ``step0`` to ``step1``. Everything that lives across steps is in
the arrays passed in (vehicle state, modal coordinates, the contact set S and its history), so
the loop can run in chunks (for a progress bar) with results that do not depend on the chunking.

Layout of the contact set S (union over the wheels, as :func:`simulator.solver.contact_union`):
for each wheel, its contact mass z1 and rotation φ, then the (w, θ) of those rail nodes under its
contact line that no earlier wheel already put in S. ``s_dof`` holds each entry's DOF: a vehicle
DOF (< n_v) or n_v + a track DOF.

The helpers it calls (contact-line nodes, modal sums, the Newton solve) are in
:mod:`simulator._fast_kernel_parts`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from simulator._contact_kernel import evaluate_contact_into
from simulator._fast_kernel_parts import (
    _accumulate,
    _dot_split,
    _flex_modal,
    _is_rail_rotation,
    _line_nodes,
    _modal_value,
    _solve_in_place,
)

OK, WINDOW_END, NO_CONVERGENCE = 0, 1, 2


@njit(cache=True, fastmath=True)
def march(
    step0: int,
    step1: int,
    h: float,
    nm: np.ndarray,
    tol: float,
    max_iter: int,
    m_v: np.ndarray,
    c_v: np.ndarray,
    a_inv: np.ndarray,
    f_v: np.ndarray,
    q_v: np.ndarray,
    v_v: np.ndarray,
    a_v: np.ndarray,
    w_int: np.ndarray,
    w_flt: np.ndarray,
    xi_all: np.ndarray,
    cos_all: np.ndarray,
    tan_all: np.ndarray,
    tpos_all: np.ndarray,
    tab_all: np.ndarray,
    slope_all: np.ndarray,
    curv_all: np.ndarray,
    stiff_all: np.ndarray,
    bounds_all: np.ndarray,
    elf_all: np.ndarray,
    contact_flt: np.ndarray,
    reg: int,
    rail_table: np.ndarray,
    rail_step: float,
    rail_le: float,
    rail_phi: float,
    rail_nodes: np.ndarray,
    weight_z: np.ndarray,
    lam: np.ndarray,
    decay: np.ndarray,
    hold_old: np.ndarray,
    hold_new: np.ndarray,
    phi: np.ndarray,
    residual: np.ndarray,
    z: np.ndarray,
    g_now: np.ndarray,
    s_int: np.ndarray,
    s_dof: np.ndarray,
    s_idx: np.ndarray,
    s_nw: np.ndarray,
    s_flex: np.ndarray,
    s_scale: np.ndarray,
    s_force: np.ndarray,
    s_force_prev: np.ndarray,
    s_force_prev2: np.ndarray,
    s_q: np.ndarray,
    s_v: np.ndarray,
    s_a: np.ndarray,
    every: int,
    pressure_every: int,
    pad_z: np.ndarray,
    pad_g: np.ndarray,
    pad_rk: np.ndarray,
    pad_rc: np.ndarray,
    sleeper_x: np.ndarray,
    pad_reach: float,
    rec_wheel: np.ndarray,
    rec_q: np.ndarray,
    rec_v: np.ndarray,
    rec_a: np.ndarray,
    rec_pad: np.ndarray,
    rec_n: np.ndarray,
    pressure: np.ndarray,
    pressure_n: np.ndarray,
    peaks: np.ndarray,
    pressure_at_peak: np.ndarray,
    totals: np.ndarray,
    stats: np.ndarray,
) -> int:
    """Advance steps step0+1 … step1; returns OK, WINDOW_END or NO_CONVERGENCE.

    ``w_int`` per wheel: z1 DOF, φ DOF, offsets of its contact-line points (lo, hi) in the
    ``*_all`` point arrays, of its profile tables, of its block maxima, the block size, of its
    element forces (lo, hi), and its round-tread merge. ``w_flt`` per wheel: x at t = 0, R_W,
    k_l, contact element length, 1 for the tread's profile or 0 for a contact law's equivalent
    profile (the kernel's ``roll``); ``stiff_all``: the profiles' stiffness factors (like
    ``tab_all``). ``contact_flt``: V, χ, δ̇_max, μ_X0, μ_X, γ_v, k_s. ``s_int``:
    [|S|, has previous forces, then per wheel its first element and last node]. ``peaks``: per
    wheel F_N max and its time, then F_T, v_s, |ä| of the leading wheel's four masses.
    ``stats``: Newton iterations and contact-set changes so far. Pads farther than ``pad_reach``
    from every wheel are recorded as 0 (the static influence of a wheel has died out there).
    """
    a0, a1, a2, a3, a4, a5 = nm[0], nm[1], nm[2], nm[3], nm[4], nm[5]
    n_v = q_v.shape[0]
    n_w = w_int.shape[0]
    n_m = lam.shape[0]
    n_sl = pad_z.shape[0]
    speed = contact_flt[0]
    chi = contact_flt[1]
    v_max = contact_flt[2]
    mu_x0, mu_x, gamma_v, k_s = contact_flt[3], contact_flt[4], contact_flt[5], contact_flt[6]
    max_s = s_dof.shape[0]
    rhs = np.empty(n_v)
    tmp = np.empty(n_v)
    qs_v = np.empty(n_v)
    g_new = np.empty(n_m, dtype=np.complex128)
    # real and imaginary parts of the modal state and of the constants, for loops that vectorise
    zr, zi = z.real.copy(), z.imag.copy()
    gr, gi = g_now.real.copy(), g_now.imag.copy()
    pr, pim = np.empty(n_m), np.empty(n_m)  # z predicted
    cr, ci = np.empty(n_m), np.empty(n_m)  # a coefficient vector
    nr, ni = np.empty(n_m), np.empty(n_m)  # g of the new forces
    dr, di_ = decay.real.copy(), decay.imag.copy()
    hor, hoi = hold_old.real.copy(), hold_old.imag.copy()
    hnr, hni = hold_new.real.copy(), hold_new.imag.copy()
    lr, li = lam.real.copy(), lam.imag.copy()
    pad_gs = np.zeros((pad_z.shape[0], max_s))  # pads' modal answer to a unit force on S
    phr = np.zeros((max_s, n_m))  # φ rows of the track DOFs of S
    phim = np.zeros((max_s, n_m))
    pzr, pzi = pad_z.real.copy(), pad_z.imag.copy()
    pgr, pgi = pad_g.real.copy(), pad_g.imag.copy()
    for i in range(s_int[0]):
        if s_dof[i] >= n_v:
            for m in range(n_m):
                phr[i, m] = phi[s_dof[i] - n_v, m].real
                phim[i, m] = phi[s_dof[i] - n_v, m].imag
            for p in range(n_sl):
                pad_gs[p, i] = _dot_split(pgr[p], pgi[p], phr[i], phim[i])
    q_star = np.empty(max_s)
    q_s = np.empty(max_s)
    qd_s = np.empty(max_s)
    f_s = np.empty(max_s)
    jac_s = np.empty((max_s, max_s))
    tangent = np.empty((max_s, max_s))
    jac_w = np.zeros((n_w, s_idx.shape[1], s_idx.shape[1]))
    res = np.empty(max_s)
    new_dof = np.empty(max_s, dtype=np.int64)
    new_idx = np.empty_like(s_idx)
    new_nw = np.empty_like(s_nw)
    buf_q = np.empty(s_idx.shape[1])
    buf_qd = np.empty(s_idx.shape[1])
    buf_f = np.empty(s_idx.shape[1])
    buf_j = np.empty((s_idx.shape[1], s_idx.shape[1]))
    prev_dof = np.empty(max_s, dtype=np.int64)
    prev_force = np.empty(max_s)
    tmp_s = np.empty(max_s)
    prev_n = 0
    firsts = np.empty(n_w, dtype=np.int64)
    max_pts = 0
    for w in range(n_w):
        max_pts = max(max_pts, w_int[w, 3] - w_int[w, 2])
    work = np.empty((max_pts, 14))
    work_col = np.empty(max_pts, dtype=np.int64)
    lasts = np.empty(n_w, dtype=np.int64)
    # scratch for a change of S: the old index of each new DOF, and the rebuilt G and φ rows
    old_of = np.empty(max_s, dtype=np.int64)
    flex_new = np.empty((max_s, max_s))
    phr_new = np.empty((max_s, n_m))
    phim_new = np.empty((max_s, n_m))
    pad_gs_new = np.empty((n_sl, max_s))
    flex_valid = False  # s_flex is rebuilt whole at the first change of S in a call
    for step in range(step0 + 1, step1 + 1):
        t = step * h
        # vehicle predictor q*_v = A_v⁻¹·b_v (the step without contact forces)
        for i in range(n_v):
            rhs[i] = a0 * q_v[i] + a2 * v_v[i] + a3 * a_v[i]
            tmp[i] = a1 * q_v[i] + a4 * v_v[i] + a5 * a_v[i]
        for i in range(n_v):
            acc = f_v[i]
            for k in range(n_v):
                acc += m_v[i, k] * rhs[k] + c_v[i, k] * tmp[k]
            qs_v[i] = acc
        for i in range(n_v):
            acc = 0.0
            for k in range(n_v):
                acc += a_inv[i, k] * qs_v[k]
            rhs[i] = acc
        for i in range(n_v):
            qs_v[i] = rhs[i]
        # modal predictor: the modes' free step and the old force's share of the hold
        for m in range(n_m):
            a_r = dr[m] * zr[m] - di_[m] * zi[m] + hor[m] * gr[m] - hoi[m] * gi[m]
            a_i = dr[m] * zi[m] + di_[m] * zr[m] + hor[m] * gi[m] + hoi[m] * gr[m]
            pr[m] = a_r
            pim[m] = a_i
            cr[m] = weight_z[m] * a_r
            ci[m] = weight_z[m] * a_i
        # the contact set S for this step
        changed = False
        for w in range(n_w):
            first, last = _line_nodes(
                w_flt[w, 0] + speed * t, xi_all[w_int[w, 2]], xi_all[w_int[w, 3] - 1], rail_le
            )
            if first < 0 or last >= rail_nodes.shape[0]:
                return WINDOW_END
            firsts[w] = first
            lasts[w] = last
            if s_int[0] == 0 or first != s_int[2 + 2 * w] or last != s_int[3 + 2 * w]:
                changed = True
        n_s = s_int[0]
        if changed:
            # the union of the wheels' DOF sets, in order of first appearance
            n_new = 0
            for w in range(n_w):
                base_dofs = (w_int[w, 0], w_int[w, 1])
                cnt = 0
                for d in base_dofs:
                    new_idx[w, cnt] = n_new
                    new_dof[n_new] = d
                    n_new += 1
                    cnt += 1
                for node in range(firsts[w], lasts[w] + 1):
                    for c in range(2):
                        d = n_v + rail_nodes[node, c]
                        where = -1
                        for k in range(n_new):
                            if new_dof[k] == d:
                                where = k
                                break
                        if where < 0:
                            where = n_new
                            new_dof[n_new] = d
                            n_new += 1
                        new_idx[w, cnt] = where
                        cnt += 1
                new_nw[w] = cnt
            # carry forces and history over to the DOFs both sets share; reconstruct the rest
            for k in range(n_new):
                d = new_dof[k]
                where = -1
                for j in range(n_s):
                    if s_dof[j] == d:
                        where = j
                        break
                old_of[k] = where
                if where >= 0:
                    prev_force[k] = s_force_prev[where]
                    tmp_s[k] = s_force_prev2[where]
                    res[k] = s_force[where]
                    jac_s[0, k] = s_q[where]
                    jac_s[1, k] = s_v[where]
                    jac_s[2, k] = s_a[where]
                elif d < n_v:
                    prev_force[k] = 0.0
                    tmp_s[k] = 0.0
                    res[k] = 0.0
                    jac_s[0, k] = q_v[d]
                    jac_s[1, k] = v_v[d]
                    jac_s[2, k] = a_v[d]
                else:
                    # a rail DOF entering S (at the far ends of the contact line): its state
                    # from the modes and the residual flexibility under the old set's forces
                    row = d - n_v
                    for m in range(n_m):
                        z[m] = complex(zr[m], zi[m])
                        g_now[m] = complex(gr[m], gi[m])
                    for m in range(n_m):
                        g_new[m] = weight_z[m] * z[m]
                    qq = _modal_value(phi[row], g_new)
                    for m in range(n_m):
                        g_new[m] = weight_z[m] * (lam[m] * z[m] + g_now[m])
                    vv = _modal_value(phi[row], g_new)
                    for m in range(n_m):
                        g_new[m] = weight_z[m] * lam[m] * (lam[m] * z[m] + g_now[m])
                    aa = _modal_value(phi[row], g_new)
                    for j in range(n_s):
                        if s_dof[j] >= n_v:
                            r = residual[row, s_dof[j] - n_v]
                            qq += r * s_force[j]
                            vv += r * (s_force[j] - s_force_prev[j]) / h
                    prev_force[k] = 0.0
                    tmp_s[k] = 0.0
                    res[k] = 0.0
                    jac_s[0, k] = qq
                    jac_s[1, k] = vv
                    jac_s[2, k] = aa
            for k in range(n_new):
                s_dof[k] = new_dof[k]
                s_force_prev[k] = prev_force[k]
                s_force_prev2[k] = tmp_s[k]
                s_force[k] = res[k]
                s_q[k] = jac_s[0, k]
                s_v[k] = jac_s[1, k]
                s_a[k] = jac_s[2, k]
            for w in range(n_w):
                s_nw[w] = new_nw[w]
                for c in range(new_nw[w]):
                    s_idx[w, c] = new_idx[w, c]
                s_int[2 + 2 * w] = firsts[w]
                s_int[3 + 2 * w] = lasts[w]
            n_s = n_new
            s_int[0] = n_s
            # the φ rows of S and the pads' answer through the modes to a unit force on each
            # DOF: kept for the DOFs both sets share, computed for those entering
            for i in range(n_s):
                if s_dof[i] < n_v:
                    continue
                o = old_of[i]
                if o >= 0:
                    for m in range(n_m):
                        phr_new[i, m] = phr[o, m]
                        phim_new[i, m] = phim[o, m]
                    for p in range(n_sl):
                        pad_gs_new[p, i] = pad_gs[p, o]
                else:
                    for m in range(n_m):
                        phr_new[i, m] = phi[s_dof[i] - n_v, m].real
                        phim_new[i, m] = phi[s_dof[i] - n_v, m].imag
                    for p in range(n_sl):
                        pad_gs_new[p, i] = _dot_split(pgr[p], pgi[p], phr_new[i], phim_new[i])
            for i in range(n_s):
                if s_dof[i] >= n_v:
                    for m in range(n_m):
                        phr[i, m] = phr_new[i, m]
                        phim[i, m] = phim_new[i, m]
                    for p in range(n_sl):
                        pad_gs[p, i] = pad_gs_new[p, i]
            stats[1] += 1
            # G: the vehicle's Newmark flexibility and the modes' (plus the residual) on S;
            # entries between DOFs both sets share are kept (G depends on the DOFs only)
            for i in range(n_s):
                di = s_dof[i]
                for j in range(i, n_s):
                    dj = s_dof[j]
                    if flex_valid and old_of[i] >= 0 and old_of[j] >= 0:
                        flex_new[i, j] = s_flex[old_of[i], old_of[j]]
                        flex_new[j, i] = s_flex[old_of[j], old_of[i]]
                    elif di < n_v and dj < n_v:
                        flex_new[i, j] = a_inv[di, dj]
                        flex_new[j, i] = a_inv[dj, di]
                    elif di >= n_v and dj >= n_v:
                        modal = _flex_modal(phr[i], phim[i], phr[j], phim[j], hnr, hni, weight_z)
                        flex_new[i, j] = residual[di - n_v, dj - n_v] + modal
                        flex_new[j, i] = residual[dj - n_v, di - n_v] + modal
                    else:
                        flex_new[i, j] = 0.0
                        flex_new[j, i] = 0.0
            for i in range(n_s):
                for j in range(n_s):
                    s_flex[i, j] = flex_new[i, j]
            flex_valid = True
            for i in range(n_s):
                di = s_dof[i]
                # residual weights: rotations in metres (R_W, rail element length)
                s_scale[i] = 1.0
                if di >= n_v:
                    if _is_rail_rotation(di - n_v, rail_nodes):
                        s_scale[i] = rail_le
                else:
                    for w in range(n_w):
                        if di == w_int[w, 1]:
                            s_scale[i] = w_flt[w, 1]
        # predictor on S, and the Newton start from the forces extrapolated from two steps
        for i in range(n_s):
            d = s_dof[i]
            if d < n_v:
                q_star[i] = qs_v[d]
            else:
                q_star[i] = _dot_split(phr[i], phim[i], cr, ci)
        for i in range(n_s):
            # forces extrapolated from the last steps (quadratic once three are known)
            if s_int[1] >= 2:
                res[i] = 3.0 * (s_force[i] - s_force_prev[i]) + s_force_prev2[i]
            elif s_int[1] == 1:
                res[i] = 2.0 * s_force[i] - s_force_prev[i]
            else:
                res[i] = s_force[i]
        for i in range(n_s):
            acc = q_star[i]
            for j in range(n_s):
                acc += s_flex[i, j] * res[j]
            q_s[i] = acc
        converged = False
        for _ in range(max_iter):
            stats[0] += 1
            for i in range(n_s):
                qd_s[i] = a1 * (q_s[i] - s_q[i]) - a4 * s_v[i] - a5 * s_a[i]
                f_s[i] = 0.0
                for j in range(n_s):
                    jac_s[i, j] = 0.0
            for w in range(n_w):
                nw = s_nw[w]
                for c in range(nw):
                    buf_q[c] = q_s[s_idx[w, c]]
                    buf_qd[c] = qd_s[s_idx[w, c]]
                lo, hi = w_int[w, 2], w_int[w, 3]
                tl, th = w_int[w, 4], w_int[w, 5]
                bl, bh = w_int[w, 6], w_int[w, 7]
                el, eh = w_int[w, 9], w_int[w, 10]
                at_end = evaluate_contact_into(
                    w_flt[w, 0] + speed * t,
                    firsts[w],
                    buf_q[:nw],
                    buf_qd[:nw],
                    a1,
                    xi_all[lo:hi],
                    cos_all[lo:hi],
                    tan_all[lo:hi],
                    tpos_all[lo:hi],
                    tab_all[tl:th],
                    slope_all[tl:th],
                    curv_all[tl:th],
                    stiff_all[tl:th],
                    bounds_all[bl:bh],
                    w_int[w, 8],
                    w_int[w, 11],
                    rail_table,
                    rail_step,
                    rail_le,
                    rail_phi,
                    w_flt[w, 1],
                    speed,
                    w_flt[w, 2],
                    w_flt[w, 4],
                    chi,
                    v_max,
                    w_flt[w, 3],
                    mu_x0,
                    mu_x,
                    gamma_v,
                    k_s,
                    reg,
                    buf_f[:nw],
                    buf_j[:nw, :nw],
                    elf_all[el:eh],
                    totals[w],
                    work,
                    work_col,
                )
                if at_end:
                    return WINDOW_END
                for c in range(nw):
                    ic = s_idx[w, c]
                    f_s[ic] += buf_f[c]
                    for e in range(nw):
                        jac_s[ic, s_idx[w, e]] += buf_j[c, e]
                        jac_w[w, c, e] = buf_j[c, e]
            for i in range(n_s):
                acc = q_s[i] - q_star[i]
                for j in range(n_s):
                    acc -= s_flex[i, j] * f_s[j]
                res[i] = acc
            # Newton step: (I − G·J)·Δ = r, with J the sum of the wheels' blocks (G·J costs
            # |S|·Σ|S_w|² instead of |S|³)
            for i in range(n_s):
                for j in range(n_s):
                    tangent[i, j] = 1.0 if i == j else 0.0
            for w in range(n_w):
                nw = s_nw[w]
                for c in range(nw):
                    kc = s_idx[w, c]
                    for e in range(nw):
                        val = jac_w[w, c, e]
                        if val != 0.0:
                            je = s_idx[w, e]
                            for i in range(n_s):
                                tangent[i, je] -= s_flex[i, kc] * val
            _solve_in_place(tangent, res, n_s)
            worst = 0.0
            for i in range(n_s):
                q_s[i] -= res[i]
                worst = max(worst, abs(res[i]) * s_scale[i])
            if worst < tol:
                # converged: the forces at the corrected iterate, to first order in Δ (the
                # error is O(Δ²), far below the tolerance's share of the contact force)
                for i in range(n_s):
                    acc = f_s[i]
                    for j in range(n_s):
                        acc -= jac_s[i, j] * res[j]
                    f_s[i] = acc
                converged = True
                break
        if not converged:
            return NO_CONVERGENCE
        # the forces' share of the hold, the vehicle's response, the history on S
        for m in range(n_m):
            nr[m] = 0.0
            ni[m] = 0.0
        for i in range(n_s):
            if s_dof[i] >= n_v:
                _accumulate(nr, ni, phr[i], phim[i], f_s[i])
        for m in range(n_m):
            zr[m] = pr[m] + hnr[m] * nr[m] - hni[m] * ni[m]
            zi[m] = pim[m] + hnr[m] * ni[m] + hni[m] * nr[m]
        for i in range(n_v):
            acc = qs_v[i]
            for j in range(n_s):
                d = s_dof[j]
                if d < n_v:
                    acc += a_inv[i, d] * f_s[j]
            v_new = a1 * (acc - q_v[i]) - a4 * v_v[i] - a5 * a_v[i]
            a_new = a0 * (acc - q_v[i]) - a2 * v_v[i] - a3 * a_v[i]
            q_v[i] = acc
            v_v[i] = v_new
            a_v[i] = a_new
        prev_n = 0
        for m in range(n_m):
            cr[m] = weight_z[m] * (lr[m] * zr[m] - li[m] * zi[m] + nr[m])
            ci[m] = weight_z[m] * (lr[m] * zi[m] + li[m] * zr[m] + ni[m])
        for i in range(n_s):
            d = s_dof[i]
            dq_i = q_s[i] - s_q[i]
            if d >= n_v:
                prev_dof[prev_n] = d - n_v
                prev_force[prev_n] = s_force[i]
                prev_n += 1
                # the rail's velocity from the modes and the residual (a Newmark velocity of
                # the modally stepped rail would ring at the Nyquist frequency)
                v_i = _dot_split(phr[i], phim[i], cr, ci)
                for j in range(n_s):
                    dj = s_dof[j]
                    if dj >= n_v:
                        v_i += residual[d - n_v, dj - n_v] * (f_s[j] - s_force[j]) / h
            else:
                v_i = a1 * dq_i - a4 * s_v[i] - a5 * s_a[i]
            s_a[i] = a0 * dq_i - a2 * s_v[i] - a3 * s_a[i]
            s_v[i] = v_i
            s_q[i] = q_s[i]
            s_force_prev2[i] = s_force_prev[i]
            s_force_prev[i] = s_force[i]
            s_force[i] = f_s[i]
        s_int[1] = min(s_int[1] + 1, 2)
        for m in range(n_m):
            gr[m] = nr[m]
            gi[m] = ni[m]
        # peaks at every step
        for w in range(n_w):
            if totals[w, 0] > peaks[2 * w]:
                peaks[2 * w] = totals[w, 0]
                peaks[2 * w + 1] = t
                if w == 0:
                    for e in range(w_int[0, 10] - w_int[0, 9]):
                        pressure_at_peak[e] = elf_all[w_int[0, 9] + e] / w_flt[0, 3]
        base = 2 * n_w
        peaks[base] = max(peaks[base], abs(totals[0, 1]))
        total0 = totals[0, 0]
        slip0 = totals[0, 2] / total0 if total0 > 0 else 0.0
        peaks[base + 1] = max(peaks[base + 1], abs(slip0))
        for k in range(4):
            peaks[base + 2 + k] = max(peaks[base + 2 + k], abs(a_v[k]))
        # samples at the output rate
        if step % every == 0:
            r = rec_n[0]
            for w in range(n_w):
                total = totals[w, 0]
                rec_wheel[r, w, 0] = total
                rec_wheel[r, w, 1] = totals[w, 1]
                rec_wheel[r, w, 2] = totals[w, 2] / total if total > 0 else 0.0
                rec_wheel[r, w, 3] = totals[w, 3] / total if total > 0 else -1.0
            for i in range(n_v):
                rec_q[r, i] = q_v[i]
                rec_v[r, i] = v_v[i]
                rec_a[r, i] = a_v[i]
            for p in range(n_sl):
                near = False
                for w in range(n_w):
                    if abs(sleeper_x[p] - (w_flt[w, 0] + speed * t)) <= pad_reach:
                        near = True
                if not near:
                    rec_pad[r, p] = 0.0
                    continue
                acc = _dot_split(pzr[p], pzi[p], zr, zi)
                for i in range(n_s):
                    d = s_dof[i]
                    if d >= n_v:
                        acc += (pad_gs[p, i] + pad_rk[p, d - n_v] + pad_rc[p, d - n_v] / h) * f_s[i]
                for j in range(prev_n):
                    acc -= pad_rc[p, prev_dof[j]] / h * prev_force[j]
                rec_pad[r, p] = acc
            rec_n[0] = r + 1
        if step % pressure_every == 0:
            r = pressure_n[0]
            for e in range(w_int[0, 10] - w_int[0, 9]):
                pressure[r, e] = elf_all[w_int[0, 9] + e] / w_flt[0, 3]
            pressure_n[0] = r + 1
    for m in range(n_m):
        z[m] = complex(zr[m], zi[m])
        g_now[m] = complex(gr[m], gi[m])
    return OK
