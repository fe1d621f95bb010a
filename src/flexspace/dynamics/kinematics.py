"""Recursive kinematics of the tree (paper §2.3, eqs. 36-59), compiled.

For a body ``B_i`` with inboard body ``B_j = L(i)`` the configuration velocity
``v_i = [r_dot_i, omega_i, a_dot_i]`` (absolute frame, body-frame origin) obeys

    v_i = T_ij v_j + U_i y_dot_i                 (eq. 43)
    v_dot_i = T_ij v_dot_j + U_i y_ddot_i + beta_i   (eq. 50)

with ``y_i = [q_i, a_i]``. The joint sits at marker ``Q_i`` of ``B_j`` and marker
``P_i`` of ``B_i`` (Fig. 5). Unlike the paper's eqs. (44)-(45), the inboard body may be
flexible too (its tip modes move the joint: the third block column of ``T_ij``), and the
body-frame origin need not be the mass centre. The rotation of a connection frame due
to deformation is ``exp(skew(Psi a))`` with angular velocity ``J_l(Psi a) Psi a_dot``
(rotations.py), so eq. (41)'s ``Psi^P`` becomes ``E^P = J_l Psi^P`` here. On a beam with geometric
stiffening a child's frame is the bent section instead, ``exp(skew(psi_p)) Rx(tau)`` (asin of the slope,
no twist; docs/theory.md §1, "Section rotation at a joint").
"""

from __future__ import annotations

import numpy as np
from numba import njit

from flexspace.dynamics.jit import internal
from flexspace.model.compiled import FREE, REVOLUTE
from flexspace.dynamics.rotations import (add3, axis_angle_into, copy3x3, cross3, dot3, expmap_into, left_jacobian_into, left_jacobian_rate3,
                        matvec3, mm3_into, mmt3_into, modal3, modal3_rows, put3, quat_rate_into, quat_to_matrix_into, scale3, sub3,
                        vec3)


@internal(llvm_inline=True)
def forward_kinematics(m, w, q, v, first):
    """Positions, orientations, velocities and the recursive matrices of bodies ``first`` onwards
    (0: every body; a body's coordinates move only it and the bodies after it, which the complex-step
    derivatives use, dynamics/derivatives.py).

    Fills, per tree body ``i``: ``w.r`` origin (m), ``w.A`` direction cosine matrix,
    ``w.AF`` joint (moving) frame at ``P_i``, ``w.rhoQ``/``w.rhoP`` joint-point
    offsets (absolute frame, m), ``w.vel`` = ``v_i``, ``T_ij`` (eq. 44) as ``w.d``/``w.TQ``,
    the top six rows of ``U_i`` (eq. 45) as ``w.U`` and ``w.beta`` = ``beta_i`` (eqs. 47, 49).
    ``q`` and ``v`` are the generalized coordinates and speeds (see docs/conventions.md).

    ``T_ij`` is stored by its structure: ``[[1, -skew(d), TQ_t], [0, 1, TQ_r], [0, 0, 0]]``
    with ``d = r_i - r_j`` and ``TQ`` the inboard body's modal columns; the modal rows of
    ``U_i`` are the identity on ``a_dot_i``. Columns are stored as rows (``w.U[i, c]`` is
    column ``c``, likewise ``TQ``, ``EQ``, ``PhiQ``, ``EP``, ``PhiP``) so that every
    product reads contiguous memory. Nothing is allocated.
    """
    R = w.R33
    for i in range(first, m.parent.size):
        j = m.parent[i]
        nji = m.nj[i]
        ns = m.ns[i]
        vs = m.vstart[i]
        qs = m.qstart[i]
        qa = qs + (7 if m.jtype[i] == FREE else nji)  # first modal coordinate in q
        va = vs + nji
        U = w.U[i]
        if m.jtype[i] == FREE:
            put3(w.r[i], 0, vec3(q, qs))
            quat_to_matrix_into(q, qs + 3, w.A[i])
            # element loops, not slice assignments: those cost ~50 ns each in this kernel
            for r in range(3):
                for c in range(3):
                    w.AF[i, r, c] = w.A[i, r, c]
                w.rhoQ[i, r] = 0.0
                w.rhoP[i, r] = 0.0
                w.d[i, r] = 0.0
            for c in range(U.shape[0]):
                for r in range(6):
                    U[c, r] = 1.0 if c == r else 0.0
            for k in range(6 + ns):
                w.vel[i, k] = v[vs + k]
            for k in range(w.beta.shape[1]):
                w.beta[i, k] = 0.0
            continue

        # --- joint frame on the inboard body (marker Q_i), eqs. 36-41 ---
        if j >= 0:
            sp = m.ns[j]
            aj = q[m.qstart[j] + (7 if m.jtype[j] == FREE else m.nj[j]):]
            adj = w.vel[j, 6:]
            wj = vec3(w.vel[j], 3)
            rj = vec3(w.r[j])
        else:
            sp = 0
            aj = q[:0]
            adj = q[:0]
            wj = (0.0, 0.0, 0.0)
            rj = (0.0, 0.0, 0.0)
        EQ = w.EQ[i]
        PhiQ = w.PhiQ[i]
        fsdd = 0.0  # foreshortening acceleration -a_dot^T G^Q a_dot along the inboard x (geometric stiffening)
        if sp > 0:  # rigid connection points (no modes there) skip the deformation terms
            rhoQb = add3(vec3(m.q_pos[i]), modal3(m.q_phi[i], aj, sp))
            fs = 0.0
            for c in range(sp):
                ga = 0.0
                gd = 0.0
                for e in range(sp):
                    ga += m.q_G[i, c, e] * aj[e]
                    gd += m.q_G[i, c, e] * adj[e]
                fs -= 0.5 * aj[c] * ga
                fsdd -= adj[c] * gd
                # Phi^Q(a) = Phi^Q - e_x (G^Q a)^T: the Jacobian of the foreshortened point, A_j Phi^Q(a)
                put3(PhiQ[c], 0, matvec3(w.A[j], (m.q_phi[i, 0, c] - ga, m.q_phi[i, 1, c], m.q_phi[i, 2, c])))
            rhoQb = (rhoQb[0] + fs, rhoQb[1], rhoQb[2])
            psiQ = modal3(m.q_psi[i], aj, sp)
            if m.geo[j]:
                # the section of an inextensible, torsionally rigid axis (geometric stiffening):
                # C^Q = exp(psi_p) Rx(tau) with psi_p = psi_l (1 + |psi_l|^2 / 6) (it turns by asin of the
                # slope psi_l = Psi^Q a) and the twist tau = 1/2 a^T H a (zero twist strain): the parallel-
                # transported frame to fourth order. Relative angular velocity (frame j)
                # J_l(psi_p) psi_p_dot + tau_dot c_x, c_x = exp(psi_p) e_x.
                pl = psiQ
                pld = modal3(m.q_psi[i], adj, sp)
                f3 = 1.0 + dot3(pl, pl) / 6.0
                pp = dot3(pl, pld)
                psiQ = scale3(f3, pl)
                psid = add3(scale3(f3, pld), scale3(pp / 3.0, pl))
                # psi_p_dd less its a_dd part
                psinl = add3(scale3(2.0 * pp / 3.0, pld), scale3(dot3(pld, pld) / 3.0, pl))
                expmap_into(psiQ, R[0])
                cx = (R[0, 0, 0], R[0, 1, 0], R[0, 2, 0])
                left_jacobian_into(psiQ, R[2])
                tw, twd, twdd = 0.0, 0.0, 0.0
                for c in range(sp):
                    ha = 0.0
                    hd = 0.0
                    for e in range(sp):
                        ha += m.q_H[i, c, e] * aj[e]
                        hd += m.q_H[i, c, e] * adj[e]
                    tw += 0.5 * aj[c] * ha
                    twd += adj[c] * ha
                    twdd += adj[c] * hd
                    col = vec3(m.q_psi[i][:, c])
                    dcol = add3(scale3(f3, col), scale3(dot3(pl, col) / 3.0, pl))  # d psi_p / d a_c
                    put3(EQ[c], 0, add3(matvec3(R[2], dcol), scale3(ha, cx)))  # E^Q, frame j
                wp = matvec3(R[2], psid)
                qbias = add3(add3(left_jacobian_rate3(psiQ, psid), matvec3(R[2], psinl)),
                             add3(scale3(twd, cross3(wp, cx)), scale3(twdd, cx)))
                ct, st = np.cos(tw), np.sin(tw)
                for r in range(3):  # R[3] = exp(psi_p) Rx(tau)
                    R[3, r, 0] = R[0, r, 0]
                    R[3, r, 1] = ct * R[0, r, 1] + st * R[0, r, 2]
                    R[3, r, 2] = -st * R[0, r, 1] + ct * R[0, r, 2]
                mm3_into(R[3], m.q_rot[i], R[1])
                for c in range(sp):
                    put3(EQ[c], 0, matvec3(w.A[j], vec3(EQ[c])))  # A_j E^Q
            else:
                expmap_into(psiQ, R[0])
                mm3_into(R[0], m.q_rot[i], R[1])
                left_jacobian_into(psiQ, R[0])
                qbias = left_jacobian_rate3(psiQ, modal3(m.q_psi[i], adj, sp))  # (d/dt J_l) psi_dot, frame j
                mm3_into(w.A[j], R[0], R[2])  # A_j J_l(psi^Q)
                for c in range(sp):
                    put3(EQ[c], 0, matvec3(R[2], m.q_psi[i][:, c]))  # A_j E^Q
            CQ = R[1]
        else:
            rhoQb = vec3(m.q_pos[i])
            psiQ = (0.0, 0.0, 0.0)
            qbias = (0.0, 0.0, 0.0)
            CQ = m.q_rot[i]
        if j >= 0:
            mm3_into(w.A[j], CQ, R[3])
            rhoQ = matvec3(w.A[j], rhoQb)
        else:
            copy3x3(CQ, R[3])
            rhoQ = rhoQb
        AF = R[3]

        # --- the joint itself ---
        n = matvec3(AF, m.axis[i])  # axis, absolute frame
        AM = w.AF[i]
        if m.jtype[i] == REVOLUTE:
            axis_angle_into(m.axis[i], q[qs], R[0])
            mm3_into(AF, R[0], AM)
        else:
            copy3x3(AF, AM)

        # --- attachment on the outboard body (marker P_i) ---
        ai = q[qa:qa + ns]
        adi = v[va:va + ns]
        Ai = w.A[i]
        EP = w.EP[i]
        PhiP = w.PhiP[i]
        if ns > 0:
            psiP = modal3(m.p_psi[i], ai, ns)
            expmap_into(psiP, R[0])
            mm3_into(R[0], m.p_rot[i], R[1])
            mmt3_into(AM, R[1], Ai)
            rhoP = matvec3(Ai, add3(vec3(m.p_pos[i]), modal3(m.p_phi[i], ai, ns)))
            left_jacobian_into(psiP, R[0])
            mm3_into(Ai, R[0], R[2])
            for c in range(ns):
                put3(EP[c], 0, matvec3(R[2], m.p_psi[i][:, c]))  # A_i E^P
                put3(PhiP[c], 0, matvec3(Ai, m.p_phi[i][:, c]))  # A_i Phi^P
        else:
            mmt3_into(AM, m.p_rot[i], Ai)
            rhoP = matvec3(Ai, m.p_pos[i])
        put3(w.rhoQ[i], 0, rhoQ)
        put3(w.rhoP[i], 0, rhoP)
        d = sub3(rhoQ, rhoP)
        put3(w.d[i], 0, d)
        put3(w.r[i], 0, add3(rj, d))

        # --- T_ij modal columns (eq. 44, with a flexible inboard body) ---
        TQ = w.TQ[i]
        for c in range(sp):
            e = vec3(EQ[c])
            put3(TQ[c], 0, add3(vec3(PhiQ[c]), cross3(rhoP, e)))
            put3(TQ[c], 3, e)

        # --- U_i (eq. 45), top six rows ---
        col = 0
        if m.jtype[i] == REVOLUTE:
            put3(U[0], 0, cross3(rhoP, n))
            put3(U[0], 3, n)
            col = 1
        for c in range(ns):
            e = vec3(EP[c])
            put3(U[col + c], 0, scale3(-1.0, add3(vec3(PhiP[c]), cross3(rhoP, e))))
            put3(U[col + c], 3, scale3(-1.0, e))

        # --- v_i = T_ij v_j + U_i y_dot_i (eq. 43) ---
        if j >= 0:
            vt = add3(vec3(w.vel[j]), cross3(wj, d))
        else:
            vt = (0.0, 0.0, 0.0)
        vr = wj
        for c in range(sp):
            vt = add3(vt, scale3(adj[c], vec3(TQ[c])))
            vr = add3(vr, scale3(adj[c], vec3(TQ[c], 3)))
        for c in range(nji + ns):
            vt = add3(vt, scale3(v[vs + c], vec3(U[c])))
            vr = add3(vr, scale3(v[vs + c], vec3(U[c], 3)))
        put3(w.vel[i], 0, vt)
        put3(w.vel[i], 3, vr)
        for c in range(ns):
            w.vel[i, 6 + c] = adi[c]

        # --- beta_i (eqs. 47, 49): acceleration terms without v_dot_j and y_ddot_i ---
        wi = vr
        if m.jtype[i] == REVOLUTE:
            b2 = scale3(v[vs], cross3(wj, n))
        else:
            b2 = (0.0, 0.0, 0.0)
        b1 = sub3(cross3(wj, cross3(wj, rhoQ)), cross3(wi, cross3(wi, rhoP)))
        if sp > 0:
            EQad = modal3_rows(EQ, adj, sp)
            b2 = add3(b2, add3(cross3(wj, EQad), matvec3(w.A[j], qbias)))
            if m.jtype[i] == REVOLUTE:
                b2 = add3(b2, scale3(v[vs], cross3(EQad, n)))  # omega_F = omega_j + A_j E^Q a_dot_j
            b1 = add3(b1, scale3(2.0, cross3(wj, modal3_rows(PhiQ, adj, sp))))
            b1 = add3(b1, (w.A[j, 0, 0] * fsdd, w.A[j, 1, 0] * fsdd, w.A[j, 2, 0] * fsdd))
        if ns > 0:
            b2 = sub3(b2, cross3(wi, modal3_rows(EP, adi, ns)))
            b2 = sub3(b2, matvec3(Ai, left_jacobian_rate3(psiP, modal3(m.p_psi[i], adi, ns))))
            b1 = sub3(b1, scale3(2.0, cross3(wi, modal3_rows(PhiP, adi, ns))))
        b1 = add3(b1, cross3(rhoP, b2))
        put3(w.beta[i], 0, b1)
        put3(w.beta[i], 3, b2)


@njit(cache=True, _nrt=False)
def coordinate_rates(m, q, v, qdot):
    """``q_dot`` from ``v``: quaternion rate for a free body, identity elsewhere."""
    for i in range(m.parent.size):
        qs = m.qstart[i]
        vs = m.vstart[i]
        if m.jtype[i] == FREE:
            for k in range(3):
                qdot[qs + k] = v[vs + k]
            quat_rate_into(q[qs + 3:qs + 7], v[vs + 3:vs + 6], qdot[qs + 3:qs + 7])
            nq_j = 7
        else:
            nq_j = m.nj[i]
            for k in range(nq_j):
                qdot[qs + k] = v[vs + k]
        for c in range(m.ns[i]):
            qdot[qs + nq_j + c] = v[vs + m.nj[i] + c]


@njit(cache=True)
def point_kinematics(w, i, pos, phi, psi, G, a, ad, acc_i):
    """Position, velocity and acceleration of a point of body ``i`` (eqs. 10-12).

    ``pos`` (m) is the undeformed position in the body frame, ``phi``/``psi`` (3 x s)
    its mode shapes, ``G`` (s x s) its slope gram (axial foreshortening ``-1/2 a^T G a`` along
    body x; zeros without geometric stiffening), ``a``/``ad`` the body's modal coordinates and
    rates and ``acc_i`` the body's ``v_dot_i``. Returns (r, r_dot, r_ddot) in the absolute frame.
    """
    s = a.size
    A = w.A[i]
    ph = phi.copy()  # Phi(a) = Phi - e_x (G a)^T
    fs = 0.0
    fsdd = 0.0
    for c in range(s):
        ga = 0.0
        gd = 0.0
        for e in range(s):
            ga += G[c, e] * a[e]
            gd += G[c, e] * ad[e]
        ph[0, c] -= ga
        fs -= 0.5 * a[c] * ga
        fsdd -= ad[c] * gd
    rho = matvec3(A, add3(add3(vec3(pos), modal3(phi, a, s)), (fs, 0.0, 0.0)))
    wi = vec3(w.vel[i], 3)
    dw = vec3(acc_i, 3)
    ud = matvec3(A, modal3(ph, ad, s))
    udd = matvec3(A, add3(modal3(ph, acc_i[6:], s), (fsdd, 0.0, 0.0)))
    r = add3(vec3(w.r[i]), rho)
    rd = add3(add3(vec3(w.vel[i]), cross3(wi, rho)), ud)
    rdd = add3(add3(add3(vec3(acc_i), cross3(dw, rho)), cross3(wi, cross3(wi, rho))),
               add3(scale3(2.0, cross3(wi, ud)), udd))
    return np.array(r), np.array(rd), np.array(rdd)
