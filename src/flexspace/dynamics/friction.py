"""Joint friction driven by the joints' reaction loads (paper §2.4-2.5, eqs. 60-91), compiled.

For friction joint ``k`` (a revolute sub-joint) with reaction wrench ``W_k`` in its joint
frame (loads.py):

    N1 = |F_x|,  N2 = |(F_y, F_z)|,  N3 = |(T_y, T_z)| / Rb                 (eqs. 62-64)
    L_k = T_preload + Rn N1 + Rp N2 + Rp N3          (N m; each term switchable)
    T_k = -mu(omega_k) L_k - c_v omega_k                                      (eqs. 60, 65)

with ``omega_k`` the slip rate of the sub-joint. ``T_k`` acts on its coordinate as a
generalized force (eqs. 90-91: an internal action-reaction pair).

The algebraic loop. Friction needs ``W``, ``W`` needs ``y_ddot``, ``y_ddot`` needs friction.
``y_ddot`` is affine in the friction torques ``T`` and ``W`` is affine in ``y_ddot``. All of
it comes from the articulated-body solve (articulated.py), without forming ``Z``: one solve at
the base torques ``Tb`` (the last evaluation's) gives ``y(Tb)`` and ``W(Tb)`` (the subtree
force of a joint is ``I^A v_dot + p^A``), and a change ``dT`` takes one more O(n) pass that
changes ``p^A`` only on the paths to the root (articulated_force_change). With no joint held
the loop is the fixed point ``T <- phi(W(T))`` on those passes. Held joints, Newton and stick
impulses need the linear maps: ``d_k = Z^-1 e_k``, the Delassus matrix ``G`` and the load
responses, ``W(T) = W0 + sum_k C_k T_k`` (friction_responses, one pass per joint).

Stick-slip (Karnopp). A joint whose law has stiction and whose slip rate is below
``stick_velocity`` is held (``omega_dot = 0``) by the torque that takes, found from the
Delassus matrix ``G_kl = e_k^T Z^-1 e_l``, as long as it stays within
``mu_static L``; beyond it the joint breaks away with ``mu_dynamic`` in the direction
of the holding torque. The integrator zeroes the slip rate of joints that stick or cross
zero with an internal impulse (momentum conserving; its energy loss is recorded). An integrator
that locates the stick-slip events (simulation/implicit.py) locks each joint's mode over a piece of
a step (``Workspace.fvec[FV_LOCK]``, LOCK_*): the law's direction instead of the sign of the slip
rate, or held whatever the holding torque, so that the dynamics it integrates between events is
smooth.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from flexspace.dynamics.articulated import (articulated_acceleration_change, articulated_force_change, articulated_subtree_force,
                          articulated_unit_responses)
from flexspace.dynamics.jit import internal
from flexspace.dynamics.loads import joint_frame, wrench_in_joint_frame
from flexspace.model.compiled import (FR_MUD, FR_MUS, FR_PRELOAD, FR_RB, FR_RN, FR_RP, FR_SIG0, FR_SIG1, FR_STICK,
                             FR_USE_BEND, FR_USE_FORCE, FR_USE_PRE, FR_VISC, FR_VS, FR_VSTICK, FR_VSTR)
from flexspace.model.compiled import FV_B, FV_COEF, FV_DT, FV_LOCK, FV_R, FV_SDD0, FV_SGN, FV_T, FV_TB, FV_TN, FV_X
from flexspace.dynamics.system import forward_dynamics

COULOMB, ADAMS, TANH, STRIBECK, LUGRE = 0, 1, 2, 3, 4
IMPLICIT, LAGGED, OFF = 0, 1, 2
SLIPPING, STUCK, BREAKAWAY = 0, 1, 2
# info vector of one evaluation (friction_solve): loop residual evaluations, residual, status, Newton iterations
INFO_ITER, INFO_RESIDUAL, INFO_STATUS, INFO_NEWTON = 0, 1, 2, 3
N_INFO = 4
OK, NOT_CONVERGED, NOT_SPD = 0, 1, 2
MATRIX_FREE_ITERATIONS = 6  # fixed-point steps on change passes before the loop forms G and C
# Locked modes of a stick-slip joint (Workspace.fvec[FV_LOCK], set by an integrator that locates stick-slip
# events): LOCK_NONE the law decides from the slip rate (the stick band); +1.0 / -1.0 slipping in that
# direction whatever the slip rate (the law's smooth continuation through zero); LOCK_HOLD held whatever
# the holding torque (its limit mu_s L is the integrator's event function)
LOCK_NONE, LOCK_HOLD = 0.0, 2.0

# How friction_solve treats the load-friction loop: ``mode`` IMPLICIT / LAGGED / OFF, ``tol`` the
# loop's tolerance relative to the friction torque scale, ``max_iter`` its iteration limit.
FrictionOptions = namedtuple("FrictionOptions", ["mode", "tol", "max_iter"])


def friction_options(mode: int, tol: float = 1e-12, max_iter: int = 50) -> FrictionOptions:
    """A :data:`FrictionOptions` with the field types fixed (int, float, int): one compiled
    specialisation of the kernels that take it, whatever Python numbers the caller passes."""
    return FrictionOptions(int(mode), float(tol), int(max_iter))


@njit(cache=True, inline="always")
def adams_step(x, x0, h0, x1, h1):
    """ADAMS STEP: cubic from ``(x0, h0)`` to ``(x1, h1)``, flat outside."""
    if x <= x0:
        return h0
    if x >= x1:
        return h1
    d = (x - x0) / (x1 - x0)
    return h0 + (h1 - h0) * d * d * (3.0 - 2.0 * d)


@njit(cache=True, inline="always")
def surface_speed(par, omega):
    """Slip velocity on the pin surface ``Rp omega`` (m/s); ``omega`` itself if Rp = 0."""
    return par[FR_RP] * omega if par[FR_RP] > 0.0 else omega


@njit(cache=True, inline="always")
def lugre_g(par, vs):
    """LuGre steady-state coefficient g(v) = mu_d + (mu_s - mu_d) exp(-(v/v_str)^2)."""
    return par[FR_MUD] + (par[FR_MUS] - par[FR_MUD]) * np.exp(-(vs / par[FR_VSTR]) ** 2)


@njit(cache=True, inline="always")
def lugre_rate(par, omega, zb):
    """Bristle state rate ``z_dot = v - sigma0 |v| z / g(v)`` (m/s, surface units)."""
    vs = surface_speed(par, omega)
    return vs - par[FR_SIG0] * abs(vs) * zb / lugre_g(par, vs)


@njit(cache=True, inline="always")
def slip_coefficient(law, par, omega, zb):
    """Signed friction coefficient mu(omega) of a slipping joint: ``T = -mu L - c_v omega``.

    coulomb: mu_d sign(omega) (eq. 60); tanh: mu_d tanh(v / v_s); stribeck:
    sign(v) [mu_d + (mu_s - mu_d) exp(-(v/v_str)^2)]; adams: the ADAMS STEP blend from
    mu_s at v_s to mu_d at 1.5 v_s, through zero as STEP(v, -v_s, -mu_s, v_s, mu_s);
    lugre: sigma0 z + sigma1 z_dot. ``v`` is the pin-surface slip velocity.
    """
    vs = surface_speed(par, omega)
    if law == COULOMB:
        return par[FR_MUD] * np.sign(omega)
    if law == TANH:
        return par[FR_MUD] * np.tanh(vs / par[FR_VS])
    if law == STRIBECK:
        return np.sign(vs) * lugre_g(par, vs)
    if law == ADAMS:
        a = abs(vs)
        v0 = par[FR_VS]
        if a < v0:
            return adams_step(vs, -v0, -par[FR_MUS], v0, par[FR_MUS])
        return np.sign(vs) * adams_step(a, v0, par[FR_MUS], 1.5 * v0, par[FR_MUD])
    return par[FR_SIG0] * zb + par[FR_SIG1] * lugre_rate(par, omega, zb)


@njit(cache=True, inline="always")
def normal_load(par, W, grad):
    """Load term ``L = T_preload + Rn N1 + Rp N2 + Rp N3`` (N m, eqs. 62-65) of a joint
    wrench ``W`` and its gradient ``dL/dW`` into ``grad`` (6)."""
    n1 = abs(W[0])
    n2 = np.sqrt(W[1] * W[1] + W[2] * W[2])
    mb = np.sqrt(W[4] * W[4] + W[5] * W[5])
    L = 0.0
    for c in range(6):
        grad[c] = 0.0
    if par[FR_USE_PRE] > 0:
        L += par[FR_PRELOAD]
    if par[FR_USE_FORCE] > 0:
        L += par[FR_RN] * n1 + par[FR_RP] * n2
        grad[0] = par[FR_RN] * np.sign(W[0])
        if n2 > 0.0:
            grad[1] = par[FR_RP] * W[1] / n2
            grad[2] = par[FR_RP] * W[2] / n2
    if par[FR_USE_BEND] > 0:
        arm = par[FR_RP] / par[FR_RB]
        L += arm * mb
        if mb > 0.0:
            grad[4] = arm * W[4] / mb
            grad[5] = arm * W[5] / mb
    return L


@internal
def _solve_small(M, n, x):
    """Solve the n x n system held as the augmented matrix ``M[:n, :n+1]`` (overwritten)
    by Gaussian elimination with partial pivoting. False if it is singular."""
    for c in range(n):
        p = c
        for i in range(c + 1, n):
            if abs(M[i, c]) > abs(M[p, c]):
                p = i
        if M[p, c] == 0.0:
            return False
        if p != c:
            for j in range(n + 1):
                M[c, j], M[p, j] = M[p, j], M[c, j]
        for i in range(c + 1, n):
            f = M[i, c] / M[c, c]
            for j in range(c, n + 1):
                M[i, j] -= f * M[c, j]
    for i in range(n - 1, -1, -1):
        t = M[i, n]
        for j in range(i + 1, n):
            t -= M[i, j] * x[j]
        x[i] = t / M[i, i]
    return True


@njit(cache=True, inline="always")
def _loads_at(w, nf, T, implicit, out):
    """W(T) = W0 + sum_l C_l T_l (implicit) or the previous loads (lagged)."""
    for k in range(nf):
        for c in range(6):
            if implicit:
                acc = w.fW0[k, c]
                for l in range(nf):
                    acc += w.fC[l, k, c] * T[l]
            else:
                acc = w.fWprev[k, c]
            out[k, c] = acc


@njit(cache=True, inline="always")
def _law_torque(m, v, zb, k, breakaway, lock, W, grad):
    """Friction torque ``phi_k = c L(W) - c_v omega`` (N m) that the law gives joint ``k``
    at loads ``W``, and ``c = dphi/dL``; dL/dW into ``grad``. ``breakaway``: 0 for a
    slipping joint, else the sign of the holding torque of a joint that breaks away
    (``c = breakaway mu_d``). ``lock`` (LOCK_*): a slip direction of +-1 replaces the sign of the
    slip rate in the laws with stiction (coulomb: ``c = -lock mu_d``; stribeck: ``-lock g(v)``)."""
    par = m.fr_par[k]
    L = normal_load(par, W, grad)
    omega = v[m.fr_v[k]]
    if breakaway != 0.0:
        c = breakaway * par[FR_MUD]
    elif (lock == 1.0 or lock == -1.0) and m.fr_law[k] == COULOMB:
        c = -lock * par[FR_MUD]
    elif (lock == 1.0 or lock == -1.0) and m.fr_law[k] == STRIBECK:
        c = -lock * lugre_g(par, surface_speed(par, omega))
    else:
        c = -slip_coefficient(m.fr_law[k], par, omega, zb[k])
    return c * L - par[FR_VISC] * omega, c


@internal(llvm_inline=True)
def _residual(m, w, v, zb, implicit):
    """Loop residual ``R = w.fvec[FV_R]`` (N m for slipping joints, rad/s^2 for held ones) at the
    torques ``w.fvec[FV_T]`` and joint states ``w.fstate_k`` (held rows from ``FV_SDD0`` and
    ``w.fG``, breakaway signs ``FV_SGN``) and, per joint, dphi/dL into ``w.fvec[FV_COEF]`` and
    dL/dW into ``w.fgrad`` (trial loads in ``w.fWt``)."""
    nf = m.fr_body.size
    fv = w.fvec
    T, sgn, sdd0, coef, R = fv[FV_T], fv[FV_SGN], fv[FV_SDD0], fv[FV_COEF], fv[FV_R]
    state, Wt, grad = w.fstate_k, w.fWt, w.fgrad
    _loads_at(w, nf, T, implicit, Wt)
    for k in range(nf):
        if state[k] == STUCK:
            acc = sdd0[k]
            for l in range(nf):
                acc += w.fG[l, k] * T[l]
            R[k] = acc
            coef[k] = 0.0
        else:
            phi, c = _law_torque(m, v, zb, k, sgn[k] if state[k] == BREAKAWAY else 0.0, fv[FV_LOCK, k], Wt[k],
                                 grad[k])
            coef[k] = c
            R[k] = T[k] - phi


@internal
def friction_responses(m, w):
    """The loop's linear maps on the current articulated factors (after ``friction_solve``'s
    forward dynamics): per friction joint ``k``, ``d_k = Z^-1 e_k`` into ``w.fD[k]``, the
    Delassus matrix ``G_kl = e_l^T d_k`` into ``w.fG`` and the load responses ``C_k`` (the
    change of every friction joint's wrench per unit torque ``T_k``, frames ``w.fR``) into
    ``w.fC[k]``: ``dF^_i = I^A_i dv_dot_i + dp^A_i`` (articulated.articulated_unit_responses).
    No Z, no Newton-Euler pass. Sets ``w.fresp[0] = 1``."""
    nf = m.fr_body.size
    articulated_unit_responses(m, w, m.fr_body, m.fr_v, w.fD, w.facc, m.fr_of_body, w.fpA, w.fdp)
    F = w.X[0]
    for k in range(nf):
        for l in range(nf):
            i = m.fr_body[l]
            for r in range(6):
                t = w.fpA[k, l, r]
                for c in range(6 + m.ns[i]):
                    t += w.IA[i, r, c] * w.facc[k, i, c]
                F[r] = t
            wrench_in_joint_frame(w.fR[l], w.rhoP[i], F, w.fC[k, l])
            w.fG[k, l] = w.fD[k, m.fr_v[l]]
    w.fresp[0] = 1


@internal
def _matrix_free_loop(m, w, v, zb, implicit, tol, nit, ydd, info):
    """The loop with no joint held, without G and C: the fixed point ``T <- phi(W(T))`` (``T``:
    ``w.fvec[FV_T]``), each
    ``W(T)`` from one change pass on the articulated factors (articulated_force_change with
    ``dtau = E (T - Tb)`` from the base torques ``Tb`` of the solve, then
    articulated_acceleration_change): O(n) per step. Lagged: ``T = Tb`` already. True when
    a ``T`` with a residual within ``tol`` is reached within ``nit`` steps (results written,
    ``y_ddot`` into ``ydd``); otherwise False, with ``T`` the last iterate, or ``Tb`` if the
    residual grew."""
    T, Tb, R = w.fvec[FV_T], w.fvec[FV_TB], w.fvec[FV_R]
    nf = T.size
    Wt, grad = w.fWt, w.fgrad
    dy, dacc, dp = w.fdy, w.fdacc, w.fdp
    F = w.X[0]
    last = 0
    for k in range(nf):
        last = max(last, m.fr_body[k])
        for c in range(6):
            Wt[k, c] = w.fW0[k, c]
    moved = False
    res0 = 0.0
    for it in range(nit + 1):
        info[INFO_ITER] += 1
        res = 0.0
        scale = 1e-300
        for k in range(nf):
            phi, _ = _law_torque(m, v, zb, k, 0.0, w.fvec[FV_LOCK, k], Wt[k] if implicit else w.fWprev[k], grad[k])
            R[k] = T[k] - phi
            res = max(res, abs(R[k]))
            scale = max(scale, abs(T[k]))
        if res <= tol * max(scale, 1e-12) + 1e-300 or not implicit:
            info[INFO_RESIDUAL] = res
            for k in range(nf):
                w.fT[k] = T[k]
                w.fstate[k] = SLIPPING
                for c in range(6):
                    w.fW[k, c] = Wt[k, c]
            if moved:
                for r in range(ydd.size):
                    ydd[r] += dy[r]
            return True
        if it == 0:
            res0 = res
        if it == nit:
            if not res < res0:  # moving away (or not finite): the loop with G and C starts from the base
                for k in range(nf):
                    T[k] = Tb[k]
            break
        for r in range(dy.size):
            dy[r] = 0.0
        for k in range(nf):
            T[k] -= R[k]
            dy[m.fr_v[k]] = T[k] - Tb[k]
        articulated_force_change(m, w, last, dy, dp)
        articulated_acceleration_change(m, w, dy, dacc)
        moved = True
        for k in range(nf):  # W(T) = W(Tb) + the wrench of dF^_i = I^A_i dv_dot_i + dp^A_i
            i = m.fr_body[k]
            articulated_subtree_force(w.IA, dp, dacc, i, 6 + m.ns[i], F)
            wrench_in_joint_frame(w.fR[k], w.rhoP[i], F, Wt[k])
            for c in range(6):
                Wt[k, c] += w.fW0[k, c]
    return False


@njit(cache=True, _nrt=False)
def friction_solve(m, w, q, v, u, zb, opts, ydd, info):
    """Forward dynamics with load-dependent joint friction (eq. 97 with ``f_f``).

    ``opts`` (:data:`FrictionOptions`): ``mode`` IMPLICIT (loop solved), LAGGED (loads of
    ``w.fWprev``) or OFF; ``tol``, relative to the friction torque scale; ``max_iter``. ``zb``:
    LuGre bristle states (one per friction joint). Fills ``ydd``; friction torques into
    ``w.fT``, loads into ``w.fW``, joint states into ``w.fstate``; ``info`` (N_INFO) gets the loop
    residual evaluations ``info[INFO_ITER]``, the residual ``info[INFO_RESIDUAL]``, a status
    ``info[INFO_STATUS]`` (OK, NOT_CONVERGED, NOT_SPD) and the Newton iteration count
    ``info[INFO_NEWTON]``.

    One articulated solve with the base torques ``Tb`` (the last evaluation's: a warm start;
    lagged: the law at the previous loads) gives ``y(Tb)``, ``W(Tb)`` and the factors. With
    no joint held, the fixed point then runs on change passes (:func:`_matrix_free_loop`);
    a held joint, or a fixed point slower than MATRIX_FREE_ITERATIONS steps, brings in
    ``G`` and ``C`` (:func:`friction_responses`): the fixed point on ``W0 + C T``, the hold
    torques from ``G``, and Newton.
    """
    mode, tol, maxit = opts.mode, opts.tol, opts.max_iter
    info[INFO_ITER] = 0.0
    info[INFO_RESIDUAL] = 0.0
    info[INFO_STATUS] = OK
    info[INFO_NEWTON] = 0.0
    nf = m.fr_body.size
    nv = ydd.size
    implicit = mode == IMPLICIT
    active = nf > 0 and mode != OFF
    fv = w.fvec
    T, Tn, sdd0, sgn, coef, R, dT, xs, Tb = (fv[FV_T], fv[FV_TN], fv[FV_SDD0], fv[FV_SGN], fv[FV_COEF], fv[FV_R],
                                             fv[FV_DT], fv[FV_X], fv[FV_TB])
    state = w.fstate_k
    Wt, grad, A, idx = w.fWt, w.fgrad, w.fA, w.fidx
    held = False
    for r in range(nv):
        w.fu[r] = u[r]
    for k in range(nf if active else 0):
        par = m.fr_par[k]
        state[k] = SLIPPING
        sgn[k] = 0.0
        lock = fv[FV_LOCK, k]
        if lock == LOCK_HOLD or (lock == LOCK_NONE and par[FR_STICK] > 0 and abs(v[m.fr_v[k]]) < par[FR_VSTICK]):
            state[k] = STUCK
            held = True
        if implicit or state[k] == STUCK:
            Tb[k] = w.fT[k]
        else:
            Tb[k], _ = _law_torque(m, v, zb, k, 0.0, lock, w.fWprev[k], grad[k])
        T[k] = Tb[k]
        if Tb[k] != 0.0:
            w.fu[m.fr_v[k]] += Tb[k]
    if not forward_dynamics(m, w, q, v, w.fu, ydd):  # y(Tb), and the factors the loop works on (inlined)
        info[INFO_STATUS] = NOT_SPD
        return
    if not active:
        for k in range(nf):
            w.fT[k] = 0.0
        return
    w.fresp[0] = 0
    # the loads at the base: the subtree forces F^_i = I^A_i v_dot_i + p^A_i (articulated.py)
    F = w.X[0]  # scratch: a subtree force
    for k in range(nf):
        i = m.fr_body[k]
        joint_frame(m, w, i, w.fR[k])
        articulated_subtree_force(w.IA, w.pA, w.acc, i, 6 + m.ns[i], F)
        wrench_in_joint_frame(w.fR[k], w.rhoP[i], F, w.fW0[k])
    if not held and _matrix_free_loop(m, w, v, zb, implicit, tol, min(maxit, MATRIX_FREE_ITERATIONS), ydd, info):
        return
    friction_responses(m, w)
    # the base moved to T = 0 (the form the loop below works in): W0 = W(Tb) - C Tb, y0 = y(Tb) - D Tb
    for l in range(nf):
        if Tb[l] != 0.0:
            for k in range(nf):
                for c in range(6):
                    w.fW0[k, c] -= w.fC[l, k, c] * Tb[l]
            for r in range(nv):
                ydd[r] -= w.fD[l, r] * Tb[l]
    for k in range(nf):
        sdd0[k] = ydd[m.fr_v[k]]
    iters = int(info[INFO_ITER])  # the matrix-free steps before
    newton = 0
    for _round in range(nf + 1):  # active set: held joints that exceed mu_s L break away
        converged = False
        # fixed point: T <- phi(W(T)) for slipping joints, hold torques from G for held ones
        for it in range(maxit):
            iters += 1
            _residual(m, w, v, zb, implicit)
            scale = 1e-300
            for k in range(nf):
                scale = max(scale, abs(T[k]))
                if state[k] != STUCK:
                    Tn[k] = T[k] - R[k]
            nst = np.int64(0)  # typed from the start: a literal 0 would compile _solve_small twice
            for k in range(nf):
                if state[k] == STUCK:
                    idx[nst] = k
                    nst += 1
            if nst > 0:  # G_SS T_S = -(sdd0_S + G_SN T_N)
                for a in range(nst):
                    ka = idx[a]
                    acc = -sdd0[ka]
                    for l in range(nf):
                        if state[l] != STUCK:
                            acc -= w.fG[l, ka] * Tn[l]
                    A[a, nst] = acc
                    for bb in range(nst):
                        A[a, bb] = w.fG[idx[bb], ka]
                _solve_small(A, nst, xs)
                for a in range(nst):
                    Tn[idx[a]] = xs[a]
            diff = 0.0
            for k in range(nf):
                diff = max(diff, abs(Tn[k] - T[k]))
                T[k] = Tn[k]
            if diff <= tol * max(scale, 1e-12) + 1e-300 or not implicit:
                converged = True
                break
        if not converged:  # Newton on the same equations: J = dR/dT
            for it in range(maxit):
                newton += 1
                _residual(m, w, v, zb, implicit)
                scale = 1e-12
                for k in range(nf):
                    scale = max(scale, abs(T[k]))
                for k in range(nf):
                    for l in range(nf):
                        if state[k] == STUCK:
                            A[k, l] = w.fG[l, k]
                        else:
                            acc = 1.0 if k == l else 0.0
                            for c in range(6):
                                acc -= coef[k] * grad[k, c] * w.fC[l, k, c]
                            A[k, l] = acc
                    A[k, nf] = -R[k]
                if not _solve_small(A, nf, dT):
                    break
                step = 0.0
                for k in range(nf):
                    T[k] += dT[k]
                    step = max(step, abs(dT[k]))
                if step <= tol * scale:
                    converged = True
                    break
        if not converged:
            info[INFO_STATUS] = NOT_CONVERGED
        # held joints within mu_s L stay held; the others break away
        held = False
        for k in range(nf):
            held = held or state[k] == STUCK
        if not held:
            break
        _loads_at(w, nf, T, implicit, Wt)
        changed = False
        for k in range(nf):
            if state[k] == STUCK and fv[FV_LOCK, k] != LOCK_HOLD:
                L = normal_load(m.fr_par[k], Wt[k], grad[k])
                if abs(T[k]) > m.fr_par[k, FR_MUS] * L * (1.0 + 1e-12) + 1e-300:
                    state[k] = BREAKAWAY
                    sgn[k] = np.sign(T[k])
                    changed = True
        if not changed:
            break
    # final residual (R in the loop's own units) and results
    _residual(m, w, v, zb, implicit)
    res = 0.0
    for k in range(nf):
        res = max(res, abs(R[k]))
    info[INFO_ITER] = iters + newton
    info[INFO_RESIDUAL] = res
    info[INFO_NEWTON] = newton
    for k in range(nf):
        w.fT[k] = T[k]
        w.fstate[k] = state[k]
        for c in range(6):  # the loads at the solution (the final residual's, if implicit)
            if implicit:
                w.fW[k, c] = Wt[k, c]
            else:
                acc = w.fW0[k, c]
                for l in range(nf):
                    acc += w.fC[l, k, c] * T[l]
                w.fW[k, c] = acc
        for r in range(nv):
            ydd[r] += w.fD[k, r] * T[k]


@internal  # no CPython entry: called from compiled code only
def friction_outputs(m, w, v, out):
    """Per friction joint after ``friction_solve``: rows ``[T_f, N1, N2, N3, L, omega,
    state]`` (N m, N, N, N, N m, rad/s, 0 slip / 1 stuck / 2 breakaway)."""
    for k in range(m.fr_body.size):
        grad = w.fgrad[k]  # the loop's scratch, free after the solve
        W = w.fW[k]
        par = m.fr_par[k]
        out[k, 0] = w.fT[k]
        out[k, 1] = abs(W[0])
        out[k, 2] = np.sqrt(W[1] ** 2 + W[2] ** 2)
        out[k, 3] = np.sqrt(W[4] ** 2 + W[5] ** 2) / par[FR_RB]
        out[k, 4] = normal_load(par, W, grad)
        out[k, 5] = v[m.fr_v[k]]
        out[k, 6] = w.fstate[k]


@internal
def stick_impulse(m, w, v, joints, n):
    """Zero the slip rates of friction joints ``joints[:n]`` with an internal impulse
    ``dv = sum_k d_k lambda_k`` (``G_SS lambda = -omega_S``), after ``friction_solve``
    at ``v``. Returns the kinetic energy it removes (J, >= 0)."""
    if n == 0:
        return 0.0
    if w.fresp[0] == 0:  # the matrix-free loop left them out
        friction_responses(m, w)
    A = w.fA
    lam = w.fvec[FV_X]
    b = w.fvec[FV_B]
    for a in range(n):
        ka = joints[a]
        b[a] = -v[m.fr_v[ka]]
        A[a, n] = b[a]
        for c in range(n):
            A[a, c] = w.fG[joints[c], ka]
    if not _solve_small(A, n, lam):
        return 0.0
    loss = 0.0
    for a in range(n):
        loss += 0.5 * lam[a] * b[a]  # 1/2 omega^T G^-1 omega
        ka = joints[a]
        for r in range(v.size):
            v[r] += w.fD[ka, r] * lam[a]
    return loss
