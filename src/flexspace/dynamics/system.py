"""System equations (paper §2.6, eqs. 92-97): ``Z y_ddot = z + f_e + f_s (+ f_f)``.

``Z = G^T M G`` and ``z = G^T (f - M g)`` (eq. 96) are formed with the recursion
``G_ik = T_ij G_jk`` (eq. 56) instead of the dense ``G``: one backward pass gathers the
composite mass ``M^_i = M_i + sum_c T_ci^T M^_c T_ci`` and bias force of every subtree,
then ``Z_lk = U_l^T (T...)^T M^_k U_k`` walks from each body to the root (a
composite-rigid-body algorithm written in the paper's T, U, beta). ``Z`` is factorised
by Cholesky (it is symmetric positive definite).

The same backward pass with the actual accelerations is the recursive inverse dynamics;
its per-joint sums are the joint reaction wrenches (loads.py).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from flexspace.dynamics.articulated import articulated_accelerations, articulated_inertias
from flexspace.dynamics.bodies import add_loads, flexible_body_terms, rigid_body_terms
from flexspace.dynamics.jit import internal
from flexspace.dynamics.kinematics import forward_kinematics
from flexspace.model.compiled import FREE


@njit(cache=True, inline="always")
def modal_slice_q(m, q, i):
    qa = m.qstart[i] + (7 if m.jtype[i] == FREE else m.nj[i])
    return q[qa:qa + m.ns[i]]


@njit(cache=True, inline="always")
def _body_terms(m, w, q, v, first):
    """:func:`body_terms` of bodies ``first`` onwards (0: all), inlined into :func:`forward_dynamics`
    (the hot path)."""
    forward_kinematics(m, w, q, v, first)
    AI = w.R33[0]
    for i in range(first, m.parent.size):
        if m.ns[i] == 0:  # rigid or massless
            rigid_body_terms(m, w, i, AI)
        else:
            flexible_body_terms(m, w, i, modal_slice_q(m, q, i), w.vel[i, 6:6 + m.ns[i]])
    add_loads(m, w, q, first)


@njit(cache=True, _nrt=False)
def body_terms(m, w, q, v):
    """Kinematics, then ``M_i``, inertia bias and applied force of every body (absolute frame).

    A compiled function of its own, called (not inlined) everywhere except in the hot path
    (friction.friction_solve, through :func:`forward_dynamics`): it is the largest kernel to
    compile, and a call passes the model and workspace by value (0.2-0.3 us on the paper
    robot, docs/performance.md)."""
    _body_terms(m, w, q, v, 0)


# Products with T_ij and U_i by their structure (kinematics.py): T_ij = [[1, -skew(d), TQ_t],
# [0, 1, TQ_r], [0, 0, 0]] and U_i = [U6; 0 | 1_s]. A dense product would cost (6+s)^2 per body.
@njit(cache=True, inline="always")
def motion_from_parent(d, TQ, sp, xj, out):
    """``out[:6] = (T_ij xj)[:6]`` for a motion-like ``xj`` of the inboard body (6 + sp rows);
    ``d``, ``TQ``: body ``i``'s ``w.d[i]``, ``w.TQ[i]``."""
    for r in range(3):
        out[r] = xj[r]
        out[3 + r] = xj[3 + r]
    out[0] += xj[4] * d[2] - xj[5] * d[1]  # omega_j x d
    out[1] += xj[5] * d[0] - xj[3] * d[2]
    out[2] += xj[3] * d[1] - xj[4] * d[0]
    for c in range(sp):
        x = xj[6 + c]
        for r in range(6):
            out[r] += TQ[c, r] * x


@njit(cache=True, inline="always")
def force_to_parent(d, TQ, sp, f, out):
    """``out[:6 + sp] += T_ij^T f`` for a force-like ``f`` of body ``i`` (its rows 0-5 count)."""
    for r in range(3):
        out[r] += f[r]
    out[3] += f[3] + d[1] * f[2] - d[2] * f[1]  # moment of f_t about the inboard origin
    out[4] += f[4] + d[2] * f[0] - d[0] * f[2]
    out[5] += f[5] + d[0] * f[1] - d[1] * f[0]
    for c in range(sp):
        acc = 0.0
        for r in range(6):
            acc += TQ[c, r] * f[r]
        out[6 + c] += acc


@njit(cache=True, inline="always")
def force_to_parent_inplace(d, TQ, sp, f):
    """``f[:6 + sp] = T_ij^T f``: a force-like vector of body ``i`` moved to its inboard body."""
    for c in range(sp):  # first: the modal rows read the rigid rows before they change
        acc = 0.0
        for r in range(6):
            acc += TQ[c, r] * f[r]
        f[6 + c] = acc
    f[3] += d[1] * f[2] - d[2] * f[1]
    f[4] += d[2] * f[0] - d[0] * f[2]
    f[5] += d[0] * f[1] - d[1] * f[0]


@njit(cache=True, inline="always")
def u_apply(U, nj, ns, y, out):
    """``out[:6 + ns] += U_i y`` (``U = w.U[i]``; ``y``: the body's joint and modal rates or
    accelerations; ``nj`` joint coordinates, ``ns`` modes)."""
    for c in range(nj + ns):
        x = y[c]
        for r in range(6):
            out[r] += U[c, r] * x
    for c in range(ns):
        out[6 + c] += y[nj + c]


@njit(cache=True, inline="always")
def u_transpose(U, nj, f, c):
    """``(U_i^T f)[c]`` for a force-like ``f`` of body ``i`` (``U = w.U[i]``, ``nj`` joint coordinates)."""
    acc = 0.0
    for r in range(6):
        acc += U[c, r] * f[r]
    if c >= nj:
        acc += f[6 + c - nj]
    return acc


@njit(cache=True, inline="always")
def composite_to_parent(d, TQ, sp, Mi, Mj, col):
    """``M^_j += T_ij^T M^_i T_ij`` (``col``: a scratch row of length >= 6).

    Only the rigid 6x6 block of ``M^_i`` meets the nonzero rows of ``T_ij``. That block is
    a spatial inertia about the body origin, ``[[m 1, -skew(c)], [skew(c), C]]`` (true of
    every ``M_i`` in the absolute frame and kept by the shift), so its rigid part moves by
    the parallel-axis theorem: ``m`` stays, ``c += m d``,
    ``C += -(c d^T + d c^T) + 2 (d.c) 1 - m (d d^T - |d|^2 1)``. The inboard modal
    rows and columns (``TQ``) are dense: ``(T^T M^_i TQ_b)``.
    """
    mass = Mi[0, 0]
    c = (Mi[1, 5], Mi[2, 3], Mi[0, 4])  # -skew(c) is the (t, r) block
    dc = d[0] * c[0] + d[1] * c[1] + d[2] * c[2]
    dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
    cn = (c[0] + mass * d[0], c[1] + mass * d[1], c[2] + mass * d[2])
    for r in range(3):
        Mj[r, r] += mass
        for k in range(3):
            Mj[3 + r, 3 + k] += Mi[3 + r, 3 + k] - (c[r] * d[k] + d[r] * c[k]) - mass * d[r] * d[k]
        Mj[3 + r, 3 + r] += 2.0 * dc + mass * dd
    # (t, r) block -skew(c + m d) and its transpose
    for r, k, x in ((0, 1, cn[2]), (0, 2, -cn[1]), (1, 0, -cn[2]), (1, 2, cn[0]), (2, 0, cn[1]), (2, 1, -cn[0])):
        Mj[r, 3 + k] += x
        Mj[3 + k, r] += x
    for b in range(sp):
        for r in range(6):  # col = M^_i[:6, :6] TQ_b
            acc = 0.0
            for k in range(6):
                acc += Mi[r, k] * TQ[b, k]
            col[r] = acc
        for a in range(b, sp):
            acc = 0.0
            for k in range(6):
                acc += TQ[a, k] * col[k]
            Mj[6 + a, 6 + b] += acc
            if a != b:
                Mj[6 + b, 6 + a] += acc
        t = (col[3] + d[1] * col[2] - d[2] * col[1], col[4] + d[2] * col[0] - d[0] * col[2],
             col[5] + d[0] * col[1] - d[1] * col[0])
        for r in range(3):
            Mj[r, 6 + b] += col[r]
            Mj[6 + b, r] += col[r]
            Mj[3 + r, 6 + b] += t[r]
            Mj[6 + b, 3 + r] += t[r]


@njit(cache=True, _nrt=False)
def mass_matrix_and_bias(m, w):
    """``Z`` (eq. 96) into ``w.Z`` and ``z`` into ``w.z`` after ``body_terms``.

    ``z`` holds the velocity, gravity, load and modal elastic terms; joint springs
    ``f_s`` and inputs are added by the caller. Also fills ``w.gacc`` (bias accelerations),
    ``w.Mhat``/``w.Bhat`` (composite mass and bias force of each subtree).
    """
    nb = m.parent.size
    # bias accelerations g_i = T_ij g_j + beta_i (eq. 57)
    for i in range(nb):
        j = m.parent[i]
        if j >= 0:
            motion_from_parent(w.d[i], w.TQ[i], m.ns[j], w.gacc[j], w.gacc[i])
        else:
            w.gacc[i, :6] = 0.0
        for r in range(6):
            w.gacc[i, r] += w.beta[i, r]
        for r in range(6, 6 + m.ns[i]):
            w.gacc[i, r] = w.beta[i, r]
    # composite mass and bias force of every subtree (leaves to root)
    for i in range(nb):
        n = 6 + m.ns[i]
        for r in range(n):
            acc = w.bw[i, r] - w.fw[i, r]
            for k in range(n):
                w.Mhat[i, r, k] = w.Mw[i, r, k]
                acc += w.Mw[i, r, k] * w.gacc[i, k]
            w.Bhat[i, r] = acc
    X = w.X
    for i in range(nb - 1, -1, -1):
        j = m.parent[i]
        if j < 0:
            continue
        sp = m.ns[j]
        composite_to_parent(w.d[i], w.TQ[i], sp, w.Mhat[i], w.Mhat[j], X[0])
        force_to_parent(w.d[i], w.TQ[i], sp, w.Bhat[i], w.Bhat[j])
    # z = -U^T B^ ; Z_lk = U_l^T (T ... T)^T M^_k U_k, walking from k to the root.
    # X[c] holds column c of M^_k U_k (then of its transport to each ancestor).
    for k in range(nb):
        ny = m.nj[k] + m.ns[k]
        if ny == 0:
            continue
        n = 6 + m.ns[k]
        vk = m.vstart[k]
        nj = m.nj[k]
        U = w.U[k]
        for c in range(ny):
            w.z[vk + c] = -u_transpose(U, nj, w.Bhat[k], c)
            for r in range(n):
                acc = 0.0
                for l in range(6):
                    acc += w.Mhat[k, r, l] * U[c, l]
                if c >= nj:
                    acc += w.Mhat[k, r, 6 + c - nj]
                X[c, r] = acc
        for r in range(ny):
            for c in range(ny):
                w.Z[vk + r, vk + c] = u_transpose(U, nj, X[c], r)
        l = k
        while m.parent[l] >= 0:
            p = m.parent[l]
            sp = m.ns[p]
            for c in range(ny):
                force_to_parent_inplace(w.d[l], w.TQ[l], sp, X[c])
            l = p
            vl = m.vstart[l]
            for r in range(m.nj[l] + m.ns[l]):
                for c in range(ny):
                    acc = u_transpose(w.U[l], m.nj[l], X[c], r)
                    w.Z[vl + r, vk + c] = acc
                    w.Z[vk + c, vl + r] = acc


@njit(cache=True, _nrt=False)
def joint_spring_forces(m, q, v, out):
    """Generalized spring/damper forces of flexible joints, ``-(k theta+ + c theta_dot+)``
    on every deflection coordinate (eq. 34, sign: acting on the system)."""
    out[:] = 0.0
    for i in range(m.parent.size):
        if m.jk[i] != 0.0 or m.jc[i] != 0.0:
            out[m.vstart[i]] = -(m.jk[i] * q[m.qstart[i]] + m.jc[i] * v[m.vstart[i]])


@internal
def cholesky_factor(Z, L):
    """Lower Cholesky factor of the SPD matrix ``Z`` into ``L``. Returns False if ``Z``
    is not positive definite (a degenerate model or a blown-up state)."""
    n = Z.shape[0]
    for j in range(n):
        s = Z[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        L[j, j] = np.sqrt(s)
        for i in range(j + 1, n):
            t = Z[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / L[j, j]
    return True


@njit(cache=True, inline="always")
def cholesky_solve(L, b, x):
    """Solve ``L L^T x = b`` with the factor from :func:`cholesky_factor`."""
    n = L.shape[0]
    for i in range(n):
        t = b[i]
        for k in range(i):
            t -= L[i, k] * x[k]
        x[i] = t / L[i, i]
    for i in range(n - 1, -1, -1):
        t = x[i]
        for k in range(i + 1, n):
            t -= L[k, i] * x[k]
        x[i] = t / L[i, i]


@njit(cache=True, inline="always", _nrt=False)
def forward_dynamics(m, w, q, v, u, vdot):
    """``y_ddot`` from ``Z y_ddot = z + f_s + u`` (eq. 97 without friction), in O(n) by the
    articulated-body recursion (articulated.py), without forming ``Z``.

    ``u``: applied generalized forces ``f_e`` (N, N m, per coordinate of v). Also fills
    ``w.acc`` (``v_dot_i``). Returns False when the system is not positive definite.
    """
    _body_terms(m, w, q, v, 0)
    joint_spring_forces(m, q, v, w.rhs)
    for k in range(u.size):
        w.rhs[k] += u[k]
    if not articulated_inertias(m, w, w.rhs):
        return False
    articulated_accelerations(m, w, vdot)
    return True


@internal
def forward_solve(m, w, q, v, u, vdot):
    """:func:`forward_dynamics` compiled once as a function of its own, for callers that solve
    at several sites (the frictionless RK4 stage and its samples, the prescribed-motion
    sensitivities): inlining it at each would compile the body terms once per site."""
    return forward_dynamics(m, w, q, v, u, vdot)


@njit(cache=True, inline="always")
def body_acceleration_and_force(m, w, vdot, i, bias):
    """Body ``i``'s ``v_dot_i = T_ij v_dot_j + U_i y_ddot_i (+ beta_i)`` (eq. 50) into ``w.acc[i]``
    and its own ``M_i v_dot_i (+ f^w_i - f_i)`` into ``w.Fhat[i]`` (the forward pass of
    :func:`recursive_inverse_dynamics`)."""
    j = m.parent[i]
    n = 6 + m.ns[i]
    vs = m.vstart[i]
    if j >= 0:
        motion_from_parent(w.d[i], w.TQ[i], m.ns[j], w.acc[j], w.acc[i])
    else:
        w.acc[i, :6] = 0.0
    for r in range(6, n):
        w.acc[i, r] = 0.0
    if bias:
        for r in range(n):
            w.acc[i, r] += w.beta[i, r]
    u_apply(w.U[i], m.nj[i], m.ns[i], vdot[vs:], w.acc[i])
    for r in range(n):
        acc = w.bw[i, r] - w.fw[i, r] if bias else 0.0
        for k in range(n):
            acc += w.Mw[i, r, k] * w.acc[i, k]
        w.Fhat[i, r] = acc


@njit(cache=True, inline="always")
def subtree_forces_to_joints(m, w, tau):
    """The backward pass: each body's ``w.Fhat`` gathers its subtree (leaves to root), then ``tau``
    is its projection on the joint and modal coordinates."""
    nb = m.parent.size
    for i in range(nb - 1, -1, -1):
        j = m.parent[i]
        if j >= 0:
            force_to_parent(w.d[i], w.TQ[i], m.ns[j], w.Fhat[i], w.Fhat[j])
    for i in range(nb):
        vs = m.vstart[i]
        for c in range(m.nj[i] + m.ns[i]):
            tau[vs + c] = u_transpose(w.U[i], m.nj[i], w.Fhat[i], c)


@njit(cache=True, _nrt=False)
def recursive_inverse_dynamics(m, w, vdot, tau, bias=True):
    """After ``body_terms``: body accelerations ``v_dot_i`` (eq. 50), subtree wrenches
    ``w.Fhat`` and generalized forces ``tau = Z y_ddot - z`` (Newton-Euler backward pass).

    With ``bias=False`` the velocity, applied and ``beta`` terms are left out: the pass is
    then the linear map ``y_ddot -> (Fhat, Z y_ddot)`` (used for the friction loop, whose
    reaction loads are affine in ``y_ddot``)."""
    for i in range(m.parent.size):
        body_acceleration_and_force(m, w, vdot, i, bias)
    subtree_forces_to_joints(m, w, tau)


@njit(cache=True, _nrt=False)
def inverse_dynamics(m, w, q, v, vdot, u):
    """Applied generalized forces ``u`` (= f_e) that produce ``vdot``: ``u = Z vdot - z - f_s``."""
    body_terms(m, w, q, v)
    recursive_inverse_dynamics(m, w, vdot, u)
    joint_spring_forces(m, q, v, w.rhs)
    for k in range(u.size):
        u[k] -= w.rhs[k]
