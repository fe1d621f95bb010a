"""Generalized mass and forces of one body (paper §2.1, eqs. 26-32), compiled.

For body ``B_i`` with ``v_i = [r_dot, omega, a_dot]`` the Jourdain equation (eq. 28) is

    M_i v_dot_i + f_i^w = f_i^o - f_i^u

``M_i`` (eq. 29) and the velocity-dependent inertia force ``f_i^w`` (eq. 30) are
evaluated from the modal invariants (model/invariants.py) in the body frame and
rotated to the absolute frame. The nodes' rotary inertia ``J_k`` (fixed in the floating
frame, node angular velocity ``omega + Psi a_dot``, eq. 21) adds the gyroscopic term
``omega x J_k (omega + Psi a_dot)`` to the rotation rows, which the paper's eq. (30)
leaves implicit; the modal rows get none (Lagrange's equations of that kinetic energy),
so both momentum and energy are conserved.
"""

from __future__ import annotations

from numba import njit

from flexspace.dynamics.jit import internal
from flexspace.dynamics.rotations import add3, cross3, dot3, matvec3, mm3_into, modal3, put3, scale3, sub3, tmatvec3, vec3


@njit(cache=True, inline="always")
def _set_rigid_block(i, Mw, mass, S, AI, A):
    """Rows/columns 0-5 of ``M_i = Mw[i]`` in the absolute frame: ``[[m 1, -skew(S)], [skew(S), AI A_i^T]]``
    (``A``: all bodies' direction cosine matrices; indexed, not sliced: see below)."""
    for r in range(3):
        for c in range(3):
            Mw[i, 3 + r, 3 + c] = AI[r, 0] * A[i, c, 0] + AI[r, 1] * A[i, c, 1] + AI[r, 2] * A[i, c, 2]
            Mw[i, r, c] = mass if r == c else 0.0
            Mw[i, 3 + r, c] = 0.0
            Mw[i, r, 3 + c] = 0.0
    Mw[i, 0, 4], Mw[i, 0, 5], Mw[i, 1, 3], Mw[i, 1, 5], Mw[i, 2, 3], Mw[i, 2, 4] = S[2], -S[1], -S[2], S[0], S[1], -S[0]
    Mw[i, 4, 0], Mw[i, 5, 0], Mw[i, 3, 1], Mw[i, 5, 1], Mw[i, 3, 2], Mw[i, 4, 2] = S[2], -S[1], -S[2], S[0], S[1], -S[0]


# The rigid-body kernel indexes the model and workspace arrays element by element: where it is
# compiled with reference counting (the controller's kernel, feedback.py), an array view per body
# (w.Mw[i] ...) costs a reference-count pair that Numba keeps in a kernel this size (measured:
# 0.8 us against 0.27 us for the seven bodies of the paper's rigid robot).
@njit(cache=True, inline="always")
def rigid_body_terms(m, w, i, AI):
    """``M_i``, inertia bias and gravity force of rigid body ``i`` straight in the absolute frame
    (the s = 0 case of eqs. 29-31), into ``w.Mw[i]``, ``w.bw[i]``, ``w.fw[i]``: with ``S = A S0``
    and ``I = A I0 A^T``, ``M = [[m 1, -skew(S)], [skew(S), I]]``, ``b = [w x (w x S), w x I w]``,
    ``f = [m g, S x g]`` (``m.mass``, ``m.S0``, ``m.I0``, ``m.gravity``: the model's; ``w.A``,
    ``w.vel``: the kinematics'; ``AI`` 3x3 scratch). Units kg, kg m, kg m^2; N, N m."""
    mass, S0, I0, gravity = m.mass, m.S0, m.I0, m.gravity
    A, vel, Mw, bw, fw = w.A, w.vel, w.Mw, w.bw, w.fw
    mi = mass[i]
    for r in range(6):
        bw[i, r] = 0.0
        fw[i, r] = 0.0
    if mi == 0.0:
        for r in range(6):
            for c in range(6):
                Mw[i, r, c] = 0.0
        return
    s0, s1, s2 = S0[i, 0], S0[i, 1], S0[i, 2]
    S = (A[i, 0, 0] * s0 + A[i, 0, 1] * s1 + A[i, 0, 2] * s2, A[i, 1, 0] * s0 + A[i, 1, 1] * s1 + A[i, 1, 2] * s2,
         A[i, 2, 0] * s0 + A[i, 2, 1] * s1 + A[i, 2, 2] * s2)
    for r in range(3):
        for c in range(3):
            AI[r, c] = A[i, r, 0] * I0[i, 0, c] + A[i, r, 1] * I0[i, 1, c] + A[i, r, 2] * I0[i, 2, c]
    _set_rigid_block(i, Mw, mi, S, AI, A)
    om = (vel[i, 3], vel[i, 4], vel[i, 5])
    t = cross3(om, cross3(om, S))
    bw[i, 0], bw[i, 1], bw[i, 2] = t[0], t[1], t[2]
    Iw = (Mw[i, 3, 3] * om[0] + Mw[i, 3, 4] * om[1] + Mw[i, 3, 5] * om[2],
          Mw[i, 4, 3] * om[0] + Mw[i, 4, 4] * om[1] + Mw[i, 4, 5] * om[2],
          Mw[i, 5, 3] * om[0] + Mw[i, 5, 4] * om[1] + Mw[i, 5, 5] * om[2])
    t = cross3(om, Iw)
    bw[i, 3], bw[i, 4], bw[i, 5] = t[0], t[1], t[2]
    g = (gravity[0], gravity[1], gravity[2])
    t = cross3(S, g)
    fw[i, 0], fw[i, 1], fw[i, 2] = mi * g[0], mi * g[1], mi * g[2]
    fw[i, 3], fw[i, 4], fw[i, 5] = t[0], t[1], t[2]


# Compiled once and called (not inlined): its geometric-stiffening terms made it the largest body of
# IR that every kernel inlining the body terms copied, which dominated the first compile.
@internal(llvm_inline=True)
def flexible_body_terms(m, w, i, a, ad):
    """``M_i`` (eq. 29), inertia bias ``f_i^w`` (eq. 30) and applied force (eq. 32: gravity,
    modal elastic and damping forces ``-(K_a a + C_a a_dot)``, with stiffening the curvature's quartic
    term ``-dV_4/da``) of a flexible body, from the
    modal invariants, into ``w.Mw[i]``, ``w.bw[i]``, ``w.fw[i]`` (absolute frame).

    ``a``/``ad``: modal coordinates and rates (m, m/s). In the body frame, with
    ``S = S0 + S1 a``, ``I = I0 + (2 tr Y + tr U) 1 - Y - Y^T - U`` (``Y = sum a_b P_b``,
    ``U = sum a_b a_c Q_bc``), ``Sr = Sr0 + sum a_b Sr1_b`` and ``V_b = P_b + sum_c a_c Q_bc``:
    ``M = [[m 1, -skew(S), S1], [skew(S), I, Sr], [S1^T, Sr^T, Me]]``, rotated by
    ``diag(A, A, 1)``. Units kg, kg m, kg m^2; N, N m.

    Geometric stiffening (``Gm``, ``Gx`` of the model, zero without; docs/theory.md §1): the axial
    foreshortening ``e_x s(a)`` of the beam adds, with ``s = -1/2 a^T Gm a`` and ``k = -1/2 a^T Gx a``,
    ``S += e_x s``, ``S1 += -e_x (Gm a)^T``, ``I += 2 k (1 - e_x e_x^T)`` and the velocity terms
    ``-e_x a_dot^T Gm a_dot`` (translation), ``-2 (a^T Gx a_dot) (1 - e_x e_x^T) w`` (rotation) and
    ``|w_perp|^2 Gx a`` (modal rows: the centrifugal stiffening); with ``S1(a)`` in the mass matrix the
    axial acceleration of the frame adds ``-(a_O)_x Gm a``. The terms of higher order, on the body's
    ``m.geo[i]`` Gauss points (the axial motion's modal mass ``sum_q (Gn_q a)(Gn_q a)^T``, the shortening's moments in
    ``Sr`` and its third- and fourth-order terms in ``I``) with their velocity terms make ``M_i`` the
    node sum of the exact kinematics: a sum of squares, positive definite at any deflection
    (tests/test_stiffened_node_sum.py)."""
    s = a.size
    A = w.A[i]
    Mw, bw, fw = w.Mw[i], w.bw[i], w.fw[i]
    mass = m.mass[i]
    I, W, V, AI = w.R33[0], w.R33[1], w.R33[2], w.R33[3]
    Sr = w.R3S[0]
    ob = tmatvec3(A, vec3(w.vel[i], 3))  # body-frame angular velocity
    S1a = w.R3S[1]  # S1(a): the foreshortening moves the x row
    sf = 0.0  # s(a) = -1/2 a^T Gm a
    kf = 0.0  # k(a) = -1/2 a^T Gx a
    kd = 0.0  # dk/dt
    ggd = 0.0  # a_dot^T Gm a_dot
    for c in range(s):
        ga = 0.0
        gx = 0.0
        gd = 0.0
        xd = 0.0
        for e in range(s):
            ga += m.Gm[i, c, e] * a[e]
            gx += m.Gx[i, c, e] * a[e]
            gd += m.Gm[i, c, e] * ad[e]
            xd += m.Gx[i, c, e] * ad[e]
        sf -= 0.5 * a[c] * ga
        kf -= 0.5 * a[c] * gx
        kd -= a[c] * xd
        ggd += ad[c] * gd
        S1a[0, c] = m.S1[i, 0, c] - ga
        S1a[1, c] = m.S1[i, 1, c]
        S1a[2, c] = m.S1[i, 2, c]
        bw[6 + c] = (ob[1] * ob[1] + ob[2] * ob[2]) * gx  # centrifugal stiffening |w_perp|^2 Gx a
    Sb = add3(vec3(m.S0[i]), modal3(m.S1[i], a, s))
    Sb = (Sb[0] + sf, Sb[1], Sb[2])
    S1ad = modal3(S1a, ad, s)
    for r in range(3):
        for c in range(3):
            I[r, c] = m.I0[i, r, c]
    W[:, :] = 0.0
    ww = dot3(ob, ob)
    for b in range(s):
        # V_b and the modal rows of the bias: w.V_b w - |w|^2 tr V_b + 2 sum_c ad_c w.Sr1_c[:, b]
        for r in range(3):
            for c in range(3):
                acc = m.P[i, b, r, c]
                for e in range(s):
                    acc += a[e] * m.Q[i, b, e, r, c]
                V[r, c] = acc
                W[r, c] += ad[b] * acc
        acc = dot3(ob, matvec3(V, ob)) - ww * (V[0, 0] + V[1, 1] + V[2, 2])
        for c in range(s):
            acc += 2.0 * ad[c] * (ob[0] * m.Sr1[i, c, 0, b] + ob[1] * m.Sr1[i, c, 1, b] + ob[2] * m.Sr1[i, c, 2, b])
        bw[6 + b] += acc
        # I(a): the a_b P_b and a_b a_c Q_bc terms, a_b (P_b + P_b^T + sum_c a_c Q_bc) = a_b (P_b^T + V_b)
        # (V_b holds the sum over c already: no second loop over c)
        P = m.P[i, b]
        ab = a[b]
        tr = P[0, 0] + P[1, 1] + P[2, 2] + V[0, 0] + V[1, 1] + V[2, 2]
        for r in range(3):
            for c in range(3):
                I[r, c] -= ab * (P[c, r] + V[r, c])
            I[r, r] += ab * tr
        # Sr(a) column b
        for r in range(3):
            acc = m.Sr0[i, r, b]
            for c in range(s):
                acc += a[c] * m.Sr1[i, c, r, b]
            Sr[r, b] = acc
    I[1, 1] += 2.0 * kf
    I[2, 2] += 2.0 * kf
    dMe = w.RSS
    brx = (0.0, 0.0, 0.0)  # rotational velocity terms of the Gauss-point sums below
    dsr = (0.0, 0.0, 0.0)  # their Sr increment times a_dot
    for b in range(s):
        for c in range(s):
            dMe[b, c] = 0.0
    if m.geo[i]:
        # the foreshortening's terms of second order in the mass matrix, summed on Gauss points q with
        # Gn_q = sqrt(m_q) G(x_q), Pn_q = sqrt(m_q) Phi(x_q): the axial motion's modal mass
        # sum (Gn a)(Gn a)^T, and in Sr the moments of the shortening and of the axial motion,
        # -1/2 (a^T Gn a)(e_x x Pn) - ((Pn a) x e_x)(Gn a)^T, and their velocity terms
        ga, gd = w.RS[0], w.RS[1]
        for qp in range(m.geo[i]):  # the body's Gauss points (invariants.gauss_point_count)
            Gq = m.Gn[i, qp]
            Pq = m.Pn[i, qp]
            add = 0.0  # a_dot^T Gn a_dot
            sa = 0.0  # a^T Gn a
            sad = 0.0  # a_dot^T Gn a
            for b in range(s):
                x = 0.0
                y = 0.0
                for c in range(s):
                    x += Gq[b, c] * a[c]
                    y += Gq[b, c] * ad[c]
                ga[b] = x
                gd[b] = y
                add += ad[b] * y
                sa += a[b] * x
                sad += ad[b] * x
            pa = modal3(Pq, a, s)
            pd = modal3(Pq, ad, s)
            pax = (0.0, pa[2], -pa[1])  # (Pn a) x e_x
            exd = (0.0, -pd[2], pd[1])  # e_x x (Pn a_dot)
            # the inertia's terms of third and fourth order, dI = U (2 p_x 1 - e_x p^T - p e_x^T)
            # + U^2 (1 - e_x e_x^T) with U = sqrt(m) u = -sa/2, p = Pn a: with them I(a) is the point sum
            # of m (|r|^2 1 - r r^T) at r = x e_x + Phi a + u e_x, and the mass matrix is a sum of squares
            U = -0.5 * sa
            Ud = -sad
            po = dot3(pa, ob)
            pdo = dot3(pd, ob)
            for r in range(3):
                I[r, r] += 2.0 * U * pa[0] + (U * U if r > 0 else 0.0)
                I[0, r] -= U * pa[r]
                I[r, 0] -= U * pa[r]
            # dI/dt w (rotation rows)
            dIw = add3(scale3(Ud, (2.0 * pa[0] * ob[0] - po - pa[0] * ob[0], 2.0 * pa[0] * ob[1] - pa[1] * ob[0],
                                   2.0 * pa[0] * ob[2] - pa[2] * ob[0])),
                       scale3(U, (2.0 * pd[0] * ob[0] - pdo - pd[0] * ob[0], 2.0 * pd[0] * ob[1] - pd[1] * ob[0],
                                  2.0 * pd[0] * ob[2] - pd[2] * ob[0])))
            brx = add3(brx, add3(dIw, (0.0, 2.0 * U * Ud * ob[1], 2.0 * U * Ud * ob[2])))
            wperp = ob[1] * ob[1] + ob[2] * ob[2]
            for b in range(s):
                exb = (0.0, -Pq[2, b], Pq[1, b])  # e_x x Pn[:, b]
                # row 0 of e_x x Pn and of (Pn a) x e_x is zero (and indexed literally: with the
                # complex step, derivatives.py, the tuples mix a real zero and complex parts)
                Sr[1, b] += -0.5 * sa * exb[1] - pax[1] * ga[b]
                Sr[2, b] += -0.5 * sa * exb[2] - pax[2] * ga[b]
                bw[6 + b] += add * ga[b] + 2.0 * (ga[b] * dot3(ob, exd) - sad * dot3(ob, exb))
                # -1/2 w^T (d dI / d a_b) w (modal rows)
                pbo = Pq[0, b] * ob[0] + Pq[1, b] * ob[1] + Pq[2, b] * ob[2]
                bw[6 + b] -= 0.5 * (-ga[b] * (2.0 * pa[0] * ww - 2.0 * ob[0] * po)
                                    + U * (2.0 * Pq[0, b] * ww - 2.0 * ob[0] * pbo) - 2.0 * U * ga[b] * wperp)
                for c in range(s):
                    dMe[b, c] += ga[b] * ga[c]
            brx = add3(brx, scale3(-add, pax))
            dsr = add3(dsr, add3(scale3(-0.5 * sa, exd), scale3(-sad, pax)))
    S = matvec3(A, Sb)
    mm3_into(A, I, AI)
    _set_rigid_block(i, w.Mw, mass, S, AI, w.A)
    for c in range(s):
        put3(Mw[:, 6 + c], 0, matvec3(A, S1a[:, c]))
        put3(Mw[:, 6 + c], 3, matvec3(A, Sr[:, c]))
        for r in range(6):
            Mw[6 + c, r] = Mw[r, 6 + c]
        for b in range(s):
            Mw[6 + b, 6 + c] = m.Me[i, b, c]
    for b in range(s):  # the axial motion's modal mass (zero without stiffening)
        for c in range(s):
            Mw[6 + b, 6 + c] += dMe[b, c]
    # velocity terms (body frame), then rotated
    bt = add3(scale3(2.0, cross3(ob, S1ad)), cross3(ob, cross3(ob, Sb)))
    bt = (bt[0] - ggd, bt[1], bt[2])
    trW = W[0, 0] + W[1, 1] + W[2, 2]
    br = add3(cross3(ob, matvec3(I, ob)), scale3(2.0, sub3(scale3(trW, ob), matvec3(W, ob))))
    br = (br[0], br[1] + 2.0 * kd * ob[1], br[2] + 2.0 * kd * ob[2])
    br = add3(br, add3(brx, cross3(ob, dsr)))
    if s > 0:
        br = add3(br, cross3(ob, modal3(m.JPsi[i], ad, s)))
    put3(bw, 0, matvec3(A, bt))
    put3(bw, 3, matvec3(A, br))
    # applied: gravity and the modal elastic/damping forces
    gb = tmatvec3(A, m.gravity)
    put3(fw, 0, scale3(mass, m.gravity))
    put3(fw, 3, cross3(S, m.gravity))
    for b in range(s):
        acc = S1a[0, b] * gb[0] + S1a[1, b] * gb[1] + S1a[2, b] * gb[2]
        for c in range(s):
            acc -= m.Ka[i, b, c] * a[c] + m.Ca[i, b, c] * ad[c]
        fw[6 + b] = acc
    # the curvature's quartic energy V_4 = 1/2 sum_r (a^T Ec_r a)^2: force -2 sum_r (a^T Ec_r a) Ec_r a
    Ea = w.RS[0]
    for r in range(m.nEc[i]):
        E = m.Ec[i, r]
        ce = 0.0
        for b in range(s):
            x = 0.0
            for c in range(s):
                x += E[b, c] * a[c]
            Ea[b] = x
            ce += a[b] * x
        for b in range(s):
            fw[6 + b] -= 2.0 * ce * Ea[b]


@internal
def add_loads(m, w, q, first):
    """Add the constant external loads (absolute-frame force and torque at a body
    marker) to ``w.fw`` as generalized forces (eq. 31), on bodies ``first`` onwards."""
    for k in range(m.load_body.size):
        i = m.load_body[k]
        if i < first:
            continue
        s = m.ns[i]
        qa = m.qstart[i] + (7 if m.jtype[i] == 0 else m.nj[i])
        a = q[qa:qa + s]
        A = w.A[i]
        rho = matvec3(A, add3(vec3(m.load_pos[k]), modal3(m.load_phi[k], a, s)))
        F = vec3(m.load_force[k])
        T = vec3(m.load_torque[k])
        mom = add3(T, cross3(rho, F))
        for r in range(3):
            w.fw[i, r] += F[r]
            w.fw[i, 3 + r] += mom[r]
        Fb = tmatvec3(A, F)
        Tb = tmatvec3(A, T)
        for c in range(s):
            w.fw[i, 6 + c] += dot3(m.load_phi[k, :, c], Fb) + dot3(m.load_psi[k, :, c], Tb)


@njit(cache=True, inline="always")
def first_moment(m, i, a):
    """``S(a) = S0 + S1 a + e_x s(a)`` of body ``i`` (body frame, kg m): the mass centre times the mass,
    with the axial foreshortening ``s = -1/2 a^T Gm a`` of geometric stiffening."""
    s = a.size
    S = add3(vec3(m.S0[i]), modal3(m.S1[i], a, s))
    sf = 0.0
    for b in range(s):
        for c in range(s):
            sf -= 0.5 * a[b] * m.Gm[i, b, c] * a[c]
    return (S[0] + sf, S[1], S[2])
