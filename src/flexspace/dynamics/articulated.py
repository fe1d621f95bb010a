"""Articulated-body forward dynamics on the paper's recursive relations (eqs. 43-57, 97), O(n).

The system equations ``Z y_ddot = z + f_s + u`` (eq. 97) are solved without forming ``Z``:
Featherstone's articulated-body algorithm written in the paper's ``T_ij``, ``U_i``,
``beta_i``, for bodies whose velocity ``v_i = [r_dot, omega, a_dot]`` carries modes and
whose inboard body may be flexible. With ``F^_i`` the inertia minus applied force of the
subtree of body ``i`` (system.py) in the articulated form ``F^_i = I^A_i v_dot_i + p^A_i``:

  backward (leaves to root), from ``I^A_i = M_i``, ``p^A_i = f^w_i - f_i``:
      H_i = I^A_i U_i,   D_i = U_i^T H_i = L_i L_i^T      (joint and modal coordinates y_i)
      u_i = tau_i - U_i^T p^A_i
      I^a_i = I^A_i - H_i D_i^-1 H_i^T
      p^a_i = p^A_i + I^a_i beta_i + H_i D_i^-1 u_i
      I^A_j += T_ij^T I^a_i T_ij,   p^A_j += T_ij^T p^a_i     (j = L(i))
  forward (root to leaves):
      y_ddot_i = D_i^-1 (u_i - H_i^T (T_ij v_dot_j + beta_i))
      v_dot_i  = T_ij v_dot_j + U_i y_ddot_i + beta_i         (eq. 50)

``T_ij``'s modal rows are zero, so only the rigid 6 x 6 block of ``I^a_i`` and the top six
rows of ``p^a_i`` reach the parent, and ``T_ij v_dot_j`` has no modal rows. In the backward
pass ``G_i = H_i[:6] L_i^-T`` and ``x_i = L_i^-1 (u_i - H_i^T beta_i)`` give
``p^a_i[:6] = p^A_i[:6] + (I^A_i beta_i)[:6] + G_i x_i`` and ``I^a_i = I^A_i - G_i G_i^T``.
What is kept per body for the forward passes: ``LA`` (``L_i``), ``GA`` (``K_i = H_i[:6]
D_i^-1``, column ``c`` as row ``c``) and ``xA`` (``x~_i = D_i^-1 (u_i - H_i^T beta_i)``), so
that ``y_ddot_i = x~_i - K_i^T (T_ij v_dot_j)[:6]``: a product, no triangular solve and no
division on the forward chain, whose operations depend on each other from body to body.

``tau`` holds ``f_s + u`` (joint springs and applied forces); the velocity, gravity, load
and modal elastic terms are in ``p^A``. ``D_i`` is positive definite for a physical tree;
a factor that fails is reported (the cases in which ``Z`` is not positive definite).

The kernels take the model and workspace records (model.compiled: ``m.parent``, ``m.nj``,
``m.ns``, ``m.vstart``; ``w.d``, ``w.TQ``, ``w.U``, ``w.beta`` of the kinematics and the
articulated arrays ``w.IA``, ``w.pA``, ``w.LA``, ``w.GA``, ``w.xA``, ``w.SA``), read their
arrays once per body and index them element by element: no array views in the body loops, so
they cost no reference counts even inside a caller compiled with them (the hot callers are
compiled with ``_nrt=False``: docs/performance.md). All of them are inlined into their callers
(Numba IR), so passing the records costs no call.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from flexspace.dynamics.jit import internal
from flexspace.model.compiled import FREE


@njit(cache=True, inline="always")
def _u_transpose_row(U, i, c, nj, X, b):
    """``(U_i^T X[i, b])[c]``: row ``b`` of body ``i``'s block ``X[i]`` (force-like) through
    column ``c`` of ``U_i`` (rigid rows ``U[i, c]``, modal rows the identity after ``nj``)."""
    acc = 0.0
    for k in range(6):
        acc += U[i, c, k] * X[i, b, k]
    if c >= nj:
        acc += X[i, b, 6 + c - nj]
    return acc


@njit(cache=True, inline="always")
def _articulated_body(m, w, i, j, free, nj, ns, nsj, tau):
    """Body ``i`` of the backward pass (``j`` its inboard body or -1, ``free`` its joint
    type, ``nj``/``ns``/``nsj`` the joint coordinates, modes and inboard modes; its first
    coordinate ``m.vstart[i]``). Inlined with literal sizes for the common body (one joint
    coordinate, no modes), so that its loops compile to straight-line code. False if ``D_i`` is
    not positive definite."""
    vs = m.vstart[i]
    d, TQ, U, beta = w.d, w.TQ, w.U, w.beta
    IA, pA, LA, GA, xA, SA = w.IA, w.pA, w.LA, w.GA, w.xA, w.SA
    n = 6 + ns
    ny = nj + ns
    # H = I^A U (column c as row c), x = u - H^T beta, D = U^T H (lower triangle into LA)
    for c in range(ny):
        if free:  # U = 1: H = I^A, D = I^A
            for r in range(n):
                GA[i, c, r] = IA[i, r, c]
            acc = tau[vs + c] - pA[i, c]
        else:
            for r in range(n):  # I^A is symmetric: (I^A U)[r, c] = (U^T row r)[c]
                GA[i, c, r] = _u_transpose_row(U, i, c, nj, IA, r)
            acc = tau[vs + c]
            for k in range(6):
                acc -= U[i, c, k] * pA[i, k]
            if c >= nj:
                acc -= pA[i, 6 + c - nj]
        for r in range(n):
            acc -= GA[i, c, r] * beta[i, r]
        xA[i, c] = acc
        for b in range(c + 1):
            if free:
                acc = GA[i, b, c]
            else:
                acc = _u_transpose_row(U, i, c, nj, GA, b)
            LA[i, c, b] = acc
    # D = L L^T in place
    for c in range(ny):
        s = LA[i, c, c]
        for k in range(c):
            s -= LA[i, c, k] * LA[i, c, k]
        if not s > 0.0:
            return False
        LA[i, c, c] = np.sqrt(s)
        for r in range(c + 1, ny):
            t = LA[i, r, c]
            for k in range(c):
                t -= LA[i, r, k] * LA[i, c, k]
            LA[i, r, c] = t / LA[i, c, c]
    # x <- L^-1 x and G = H[:6] L^-T (forward substitution on the rows of H^T)
    for c in range(ny):
        inv = 1.0 / LA[i, c, c]
        t = xA[i, c]
        for k in range(c):
            t -= LA[i, c, k] * xA[i, k]
        xA[i, c] = t * inv
        for r in range(6):
            t = GA[i, c, r]
            for k in range(c):
                t -= LA[i, c, k] * GA[i, k, r]
            GA[i, c, r] = t * inv
    if j >= 0:
        # rigid block of I^a = I^A - G G^T (SA[0]) and p^a[:6] = p^A + I^A beta + G x (SA[2, 0])
        for r in range(6):
            acc = pA[i, r]
            for k in range(n):
                acc += IA[i, r, k] * beta[i, k]
            for c in range(ny):
                acc += GA[i, c, r] * xA[i, c]
            SA[2, 0, r] = acc
            for k in range(r + 1):
                t = IA[i, r, k]
                for c in range(ny):
                    t -= GA[i, c, r] * GA[i, c, k]
                SA[0, r, k] = t
                SA[0, k, r] = t
        articulated_to_parent(i, j, d, TQ, nsj, SA, IA, pA)
    # for the forward passes: K = G L^-1 = H D^-1 and x~ = L^-T x = D^-1 (u - H^T beta)
    for c in range(ny - 1, -1, -1):
        inv = 1.0 / LA[i, c, c]
        t = xA[i, c]
        for k in range(c + 1, ny):
            t -= LA[i, k, c] * xA[i, k]
        xA[i, c] = t * inv
        for r in range(6):
            t = GA[i, c, r]
            for k in range(c + 1, ny):
                t -= LA[i, k, c] * GA[i, k, r]
            GA[i, c, r] = t * inv
    return True


@internal(llvm_inline=True)
def articulated_inertias(m, w, tau):
    """Backward pass (module docstring): ``I^A`` into ``w.IA``, ``p^A`` into ``w.pA`` and the
    factors ``w.LA``, ``w.GA``, ``w.xA`` of every body, after system.body_terms (``w.d``,
    ``w.TQ``, ``w.U``, ``w.beta`` of the kinematics; ``w.Mw``, ``w.bw``, ``w.fw``: the body
    terms). ``tau``: joint spring and applied generalized forces (N, N m); ``w.SA``: 3 x 6 x 6
    scratch. After it ``w.GA`` holds ``K`` and ``w.xA`` holds ``x~`` (module docstring).
    Returns False if a ``D_i`` is not positive definite."""
    parent, jtype, nj_, ns_ = m.parent, m.jtype, m.nj, m.ns
    Mw, bw, fw, IA, pA = w.Mw, w.bw, w.fw, w.IA, w.pA
    nb = parent.size
    for i in range(nb):
        n = 6 + ns_[i]
        for r in range(n):
            pA[i, r] = bw[i, r] - fw[i, r]
            for k in range(n):
                IA[i, r, k] = Mw[i, r, k]
    for i in range(nb - 1, -1, -1):
        j = parent[i]
        nsj = ns_[j] if j >= 0 else 0
        if jtype[i] != FREE and nj_[i] == 1 and ns_[i] == 0 and nsj == 0:
            ok = _articulated_body(m, w, i, j, False, 1, 0, 0, tau)
        else:
            ok = _articulated_body(m, w, i, j, jtype[i] == FREE, nj_[i], ns_[i], nsj, tau)
        if not ok:
            return False
    return True


@njit(cache=True, inline="always")
def articulated_to_parent(i, j, d, TQ, sp, SA, IA, pA):
    """``I^A_j += T_ij^T I^a T_ij`` and ``p^A_j += T_ij^T p^a`` for the rigid block
    ``I^a = SA[0]`` (a general symmetric 6 x 6, so not the parallel-axis shift of
    system.composite_to_parent) and ``p^a = SA[2, 0]``; ``SA[1]`` is scratch.
    ``T_ij[:6] = [P | TQ^T]`` with ``P = [[1, -skew(d)], [0, 1]]`` and ``TQ`` the inboard
    body's ``sp`` modal columns."""
    d0, d1, d2 = d[i, 0], d[i, 1], d[i, 2]
    # p^A_j += T^T p^a: the moment moves to the inboard origin; modal rows TQ . p^a
    f0, f1, f2 = SA[2, 0, 0], SA[2, 0, 1], SA[2, 0, 2]
    pA[j, 0] += f0
    pA[j, 1] += f1
    pA[j, 2] += f2
    pA[j, 3] += SA[2, 0, 3] + d1 * f2 - d2 * f1
    pA[j, 4] += SA[2, 0, 4] + d2 * f0 - d0 * f2
    pA[j, 5] += SA[2, 0, 5] + d0 * f1 - d1 * f0
    for c in range(sp):
        acc = 0.0
        for r in range(6):
            acc += TQ[i, c, r] * SA[2, 0, r]
        pA[j, 6 + c] += acc
    # Y = I^a P (SA[1]): columns 0-2 unchanged, column 3 + k gains I^a[:, :3] (e_k x d)
    for r in range(6):
        a0, a1, a2 = SA[0, r, 0], SA[0, r, 1], SA[0, r, 2]
        SA[1, r, 0] = a0
        SA[1, r, 1] = a1
        SA[1, r, 2] = a2
        SA[1, r, 3] = SA[0, r, 3] - d2 * a1 + d1 * a2
        SA[1, r, 4] = SA[0, r, 4] + d2 * a0 - d0 * a2
        SA[1, r, 5] = SA[0, r, 5] - d1 * a0 + d0 * a1
    # I^A_j[:6, :6] += P^T Y: rows 3-5 gain d x (rows 0-2)
    for c in range(6):
        y0, y1, y2 = SA[1, 0, c], SA[1, 1, c], SA[1, 2, c]
        IA[j, 0, c] += y0
        IA[j, 1, c] += y1
        IA[j, 2, c] += y2
        IA[j, 3, c] += SA[1, 3, c] + d1 * y2 - d2 * y1
        IA[j, 4, c] += SA[1, 4, c] + d2 * y0 - d0 * y2
        IA[j, 5, c] += SA[1, 5, c] + d0 * y1 - d1 * y0
    # the inboard modal rows and columns: with col = I^a TQ_b (SA[1, 0], free again),
    # I^A_j[6+a, 6+b] += TQ_a . col and I^A_j[:6, 6+b] += P^T col
    for b in range(sp):
        for r in range(6):
            acc = 0.0
            for k in range(6):
                acc += SA[0, r, k] * TQ[i, b, k]
            SA[1, 0, r] = acc
        for a in range(b, sp):
            acc = 0.0
            for k in range(6):
                acc += TQ[i, a, k] * SA[1, 0, k]
            IA[j, 6 + a, 6 + b] += acc
            if a != b:
                IA[j, 6 + b, 6 + a] += acc
        c0, c1, c2 = SA[1, 0, 0], SA[1, 0, 1], SA[1, 0, 2]
        t0 = SA[1, 0, 3] + d1 * c2 - d2 * c1
        t1 = SA[1, 0, 4] + d2 * c0 - d0 * c2
        t2 = SA[1, 0, 5] + d0 * c1 - d1 * c0
        IA[j, 0, 6 + b] += c0
        IA[j, 1, 6 + b] += c1
        IA[j, 2, 6 + b] += c2
        IA[j, 3, 6 + b] += t0
        IA[j, 4, 6 + b] += t1
        IA[j, 5, 6 + b] += t2
        IA[j, 6 + b, 0] += c0
        IA[j, 6 + b, 1] += c1
        IA[j, 6 + b, 2] += c2
        IA[j, 6 + b, 3] += t0
        IA[j, 6 + b, 4] += t1
        IA[j, 6 + b, 5] += t2


@njit(cache=True, inline="always")
def _forward_step(m, w, i, j, nj, ns, nsj, y, acc):
    """One body of a forward pass: ``a = (T_ij v_dot_j)[:6]``, ``y_i <- y_i - K_i^T a`` (``y_i``
    holds ``x~_i`` on entry; ``K = w.GA``), ``v_dot_i = a + U_i y_i`` into ``acc[i]`` (without
    ``beta``). The sums are split in pairs: the pass is a chain of dependent operations, body to
    body."""
    vs = m.vstart[i]
    d, TQ, U, K = w.d, w.TQ, w.U, w.GA
    if j >= 0:
        d0, d1, d2 = d[i, 0], d[i, 1], d[i, 2]
        w0, w1, w2 = acc[j, 3], acc[j, 4], acc[j, 5]
        a0 = acc[j, 0] + (w1 * d2 - w2 * d1)
        a1 = acc[j, 1] + (w2 * d0 - w0 * d2)
        a2 = acc[j, 2] + (w0 * d1 - w1 * d0)
        for c in range(nsj):
            x = acc[j, 6 + c]
            a0 += TQ[i, c, 0] * x
            a1 += TQ[i, c, 1] * x
            a2 += TQ[i, c, 2] * x
            w0 += TQ[i, c, 3] * x
            w1 += TQ[i, c, 4] * x
            w2 += TQ[i, c, 5] * x
    else:
        a0 = a1 = a2 = w0 = w1 = w2 = 0.0
    ny = nj + ns
    for c in range(ny):
        y[vs + c] -= ((K[i, c, 0] * a0 + K[i, c, 1] * a1) + (K[i, c, 2] * a2 + K[i, c, 3] * w0)
                      + (K[i, c, 4] * w1 + K[i, c, 5] * w2))
    for c in range(ny):
        x = y[vs + c]
        a0 += U[i, c, 0] * x
        a1 += U[i, c, 1] * x
        a2 += U[i, c, 2] * x
        w0 += U[i, c, 3] * x
        w1 += U[i, c, 4] * x
        w2 += U[i, c, 5] * x
    acc[i, 0], acc[i, 1], acc[i, 2], acc[i, 3], acc[i, 4], acc[i, 5] = a0, a1, a2, w0, w1, w2
    for c in range(ns):
        acc[i, 6 + c] = y[vs + nj + c]


@njit(cache=True, inline="always")
def _forward_step_sized(m, w, i, y, acc):
    """:func:`_forward_step` of body ``i`` (inboard ``m.parent[i]``) with literal sizes for the
    common body (see _articulated_body)."""
    j = m.parent[i]
    nj_, ns_ = m.nj, m.ns
    nsj = ns_[j] if j >= 0 else 0
    if nj_[i] == 1 and ns_[i] == 0 and nsj == 0:
        _forward_step(m, w, i, j, 1, 0, 0, y, acc)
    else:
        _forward_step(m, w, i, j, nj_[i], ns_[i], nsj, y, acc)


@internal(llvm_inline=True)
def articulated_accelerations(m, w, ydd):
    """Forward pass after :func:`articulated_inertias`: ``y_ddot_i = x~_i - K_i^T (T_ij
    v_dot_j)`` into ``ydd`` and the body accelerations ``v_dot_i`` (eq. 50) into ``w.acc``;
    ``w.GA`` holds ``K``, ``w.xA`` holds ``x~``."""
    parent, nj_, ns_, vstart = m.parent, m.nj, m.ns, m.vstart
    beta, xA, acc = w.beta, w.xA, w.acc
    for i in range(parent.size):
        vs = vstart[i]
        for c in range(nj_[i] + ns_[i]):
            ydd[vs + c] = xA[i, c]
        _forward_step_sized(m, w, i, ydd, acc)
        for r in range(6 + ns_[i]):
            acc[i, r] += beta[i, r]


@njit(cache=True, inline="always")
def _force_change_body(m, w, i, j, nj, ns, nsj, y, dp):
    """Body ``i`` of :func:`articulated_force_change` (sizes as in :func:`_articulated_body`)."""
    vs = m.vstart[i]
    d, TQ, U, LA, GA = w.d, w.TQ, w.U, w.LA, w.GA
    p0, p1, p2, p3, p4, p5 = dp[i, 0], dp[i, 1], dp[i, 2], dp[i, 3], dp[i, 4], dp[i, 5]
    ny = nj + ns
    for c in range(ny):  # r = dtau - U^T dp^A
        t = y[vs + c] - ((U[i, c, 0] * p0 + U[i, c, 1] * p1) + (U[i, c, 2] * p2 + U[i, c, 3] * p3)
                         + (U[i, c, 4] * p4 + U[i, c, 5] * p5))
        if c >= nj:
            t -= dp[i, 6 + c - nj]
        y[vs + c] = t
    if j >= 0:  # dp^a[:6] = dp^A + K r, moved to the inboard body: dp^A_j += T_ij^T dp^a
        for c in range(ny):
            x = y[vs + c]
            p0 += GA[i, c, 0] * x
            p1 += GA[i, c, 1] * x
            p2 += GA[i, c, 2] * x
            p3 += GA[i, c, 3] * x
            p4 += GA[i, c, 4] * x
            p5 += GA[i, c, 5] * x
        for c in range(nsj):  # the modal rows read the moment about body i's origin
            dp[j, 6 + c] += ((TQ[i, c, 0] * p0 + TQ[i, c, 1] * p1) + (TQ[i, c, 2] * p2 + TQ[i, c, 3] * p3)
                             + (TQ[i, c, 4] * p4 + TQ[i, c, 5] * p5))
        d0, d1, d2 = d[i, 0], d[i, 1], d[i, 2]
        dp[j, 0] += p0
        dp[j, 1] += p1
        dp[j, 2] += p2
        dp[j, 3] += p3 + (d1 * p2 - d2 * p1)
        dp[j, 4] += p4 + (d2 * p0 - d0 * p2)
        dp[j, 5] += p5 + (d0 * p1 - d1 * p0)
    # dx~ = D^-1 r = L^-T L^-1 r: off the chain from body to body (only the forward pass reads it)
    for c in range(ny):
        t = y[vs + c]
        for k in range(c):
            t -= LA[i, c, k] * y[vs + k]
        y[vs + c] = t / LA[i, c, c]
    for c in range(ny - 1, -1, -1):
        t = y[vs + c]
        for k in range(c + 1, ny):
            t -= LA[i, k, c] * y[vs + k]
        y[vs + c] = t / LA[i, c, c]


@internal(llvm_inline=True)
def articulated_force_change(m, w, last, y, dp):
    """Backward part of a change ``dtau`` of the applied generalized forces on the factors of
    :func:`articulated_inertias` (which do not depend on ``tau``).

    ``dtau`` changes only ``u_i``, hence ``x~_i`` and ``p^A``: ``r_i = dtau_i - U_i^T dp^A_i``,
    ``dx~_i = D_i^-1 r_i``, ``dp^A_j += T_ij^T (dp^A_i + K_i r_i)``. ``y`` holds ``dtau`` on entry,
    zero on the coordinates of the bodies after ``last`` (their subtrees carry none, as a
    subtree's bodies follow its root), and ``dx~`` on exit; ``dp`` gets ``dp^A`` (rows 0-5 and
    the modal rows) of bodies ``0 ... last``. The forward pass is then
    :func:`articulated_acceleration_change`."""
    parent, nj_, ns_ = m.parent, m.nj, m.ns
    for i in range(last + 1):
        for r in range(6 + ns_[i]):
            dp[i, r] = 0.0
    for i in range(last, -1, -1):
        j = parent[i]
        nsj = ns_[j] if j >= 0 else 0
        if nj_[i] == 1 and ns_[i] == 0 and nsj == 0:
            _force_change_body(m, w, i, j, 1, 0, 0, y, dp)
        else:
            _force_change_body(m, w, i, j, nj_[i], ns_[i], nsj, y, dp)


@internal(llvm_inline=True)
def articulated_acceleration_change(m, w, y, dacc):
    """Forward part of :func:`articulated_force_change`: the forward pass of
    :func:`articulated_accelerations` with ``beta = 0``, from ``y = dx~`` to ``y = dy_ddot``
    (in place), with the body accelerations' change ``dv_dot_i`` into ``dacc``."""
    for i in range(m.parent.size):
        _forward_step_sized(m, w, i, y, dacc)


@internal
def articulated_unit_responses(m, w, bodies, coords, Y, dacc, track, dpA, dp):
    """Accelerations ``Y[k] = Z^-1 e_k`` for unit generalized forces on coordinates
    ``coords[k]`` of bodies ``bodies[k]``, on the factors of :func:`articulated_inertias`,
    without forming ``Z``: :func:`articulated_force_change` for each (it walks only from the
    body to the root), then the forward passes of all of them body by body (independent
    chains side by side: each one alone waits on its own latency). Also gives the body
    accelerations ``dv_dot_i`` (``dacc[k, i]``) and, for the bodies ``i`` with
    ``track[i] = t >= 0``, rows 0-5 of ``dp^A_i`` in ``dpA[k, t]`` (zero off the path), so
    that the change of their subtree force is ``dF^_i = I^A_i dv_dot_i + dp^A_i``.
    ``dp``: scratch (bodies x rows)."""
    parent = m.parent
    for k in range(bodies.size):
        b = bodies[k]
        for r in range(Y.shape[1]):
            Y[k, r] = 0.0
        Y[k, coords[k]] = 1.0
        articulated_force_change(m, w, b, Y[k], dp)
        for i in range(parent.size):
            t = track[i]
            if t >= 0:
                for r in range(6):
                    dpA[k, t, r] = dp[i, r] if i < b else 0.0
    for i in range(parent.size):
        for k in range(bodies.size):
            _forward_step_sized(m, w, i, Y[k], dacc[k])


@njit(cache=True, inline="always")
def articulated_subtree_force(IA, pA, acc, i, n, out):
    """Rows 0-5 of ``F^_i = I^A_i v_dot_i + p^A_i`` (N, N m): the inertia minus applied
    force of the subtree of body ``i`` (``n = 6 + s`` rows), after the forward pass."""
    for r in range(6):
        t = pA[i, r]
        for c in range(n):
            t += IA[i, r, c] * acc[i, c]
        out[r] = t
