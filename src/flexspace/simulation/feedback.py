"""Sampled feedback laws evaluated inside the compiled integration loop (no Python per
control cycle).

Every controller of control.py is one law of this family, described by plain arrays
(``FeedbackLaw``, built by the controller's ``feedback_law``) and evaluated here at each
control sample ``t_c`` from the state ``(q, v)`` there; its output is held over the cycle
(zero-order hold, integrate.py):

    a = y_ddot_d + K_D (y_dot_d - v) + K_P e                       (eqs. 103-105)
    u_C = [(Z^-1)_CC]^-1 (a_C - [Z^-1 (z + f_s - x f_s + f_f)]_C)   (computed torque on C)
    u[motor] += k_p (theta_d - theta-) + k_d (theta_dot_d - theta_dot-)
    u[base rotation] = reaction-wheel PD on the attitude (optional), |u| <= limit
    u = clip(u, -limits, limits)

with ``e`` the position error (joints on their motor coordinate, deflections and modes
to 0, base to its initial pose), ``x`` = 1 to leave the joint springs out (not cancelled)
and ``f_f`` the friction of the previous cycle's input at this state (held torques of
stuck joints are reactions, not compensated). The joint trajectory is given at the
control samples (``traj[k]`` = position, rate, acceleration of every joint).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from flexspace.dynamics.friction import INFO_STATUS, N_INFO, NOT_SPD, STUCK, friction_solve
from flexspace.dynamics.jit import internal
from flexspace.dynamics.system import body_terms, cholesky_factor, joint_spring_forces, mass_matrix_and_bias

FeedbackLaw = namedtuple("FeedbackLaw", [
    "traj",  # (n_samples, 3, n_joints): desired angle (rad), rate (rad/s), acceleration (rad/s^2)
    "motor_v", "motor_q",  # per joint: motor-side coordinate in v and in q
    "defl_v", "defl_q",  # per flexible joint: deflection coordinate in v and q
    "mode_v", "mode_q",  # modal coordinates in v and q
    "base_v",  # first base coordinate in v (translation, then rotation), -1: no free base
    "ct",  # (nv) 1.0 on the coordinates C under computed torque
    "kp", "kd",  # (nv) 1/s^2, 1/s: gains of the desired acceleration a
    "exclude_springs",  # 1: the joint springs are not cancelled
    "pd_kp", "pd_kd",  # per joint: motor-side PD (N m/rad, N m s/rad)
    "wheel",  # (4) on/off, K_P (N m/rad), K_D (N m s/rad), torque limit (N m)
    "friction_comp",  # 1: compensate friction of the previous cycle
    "limits",  # (nv) |u| bounds
])

# A law in the compiled loop (integrate.rk4_feedback) and its arrays, allocated once per run.
ControlLoop = namedtuple("ControlLoop", [
    "law",  # the FeedbackLaw
    "wc",  # the controller's own Workspace
    "q_start",  # (nq) the state at t = 0 (the base pose to hold)
    "u",  # (nv) the law's output at the current cycle
    "u_prev",  # (nv) the previous cycle's output (its friction is compensated)
    "scratch",  # (5, nv) work rows: 0-3 feedback_force's, 4 the zero rows of the held input
    "u_log",  # (n_cycles, nv) the output of every cycle
    "inputs",  # integrate.Inputs: the run's input tables and prescribed motion, under the held output
])


@njit(cache=True)
def attitude_error(qd, qd0, q, q0):
    """Rotation vector (rad, absolute frame) taking the attitude ``q[q0:q0+4]`` to
    ``qd[qd0:qd0+4]`` (scalar-first quaternions), as a tuple."""
    n = np.sqrt(q[q0] ** 2 + q[q0 + 1] ** 2 + q[q0 + 2] ** 2 + q[q0 + 3] ** 2)
    cw, cx, cy, cz = q[q0] / n, -q[q0 + 1] / n, -q[q0 + 2] / n, -q[q0 + 3] / n
    w1, x1, y1, z1 = qd[qd0], qd[qd0 + 1], qd[qd0 + 2], qd[qd0 + 3]
    dw = w1 * cw - x1 * cx - y1 * cy - z1 * cz
    dx = w1 * cx + x1 * cw + y1 * cz - z1 * cy
    dy = w1 * cy - x1 * cz + y1 * cw + z1 * cx
    dz = w1 * cz + x1 * cy - y1 * cx + z1 * cw
    if dw < 0:
        dw, dx, dy, dz = -dw, -dx, -dy, -dz
    s = np.sqrt(dx * dx + dy * dy + dz * dz)
    f = 2.0 if s < 1e-12 else 2.0 * np.arctan2(s, dw) / s
    return (f * dx, f * dy, f * dz)


@internal(nrt=True)  # allocates
def feedback_force(m, w, ctl, k, q, v, fopt):
    """The law ``ctl.law``'s generalized forces (N, N m) at control sample ``k`` and state
    ``(q, v)`` into ``ctl.u`` (``ctl``: :data:`ControlLoop`).

    ``w``: the plant's workspace (its previous loads serve the lagged friction mode);
    ``ctl.wc``: the controller's own workspace; ``ctl.q_start``: the state at t = 0 (base pose
    to hold); ``ctl.u_prev``: the previous cycle's output, whose friction (loop options
    ``fopt``: friction.FrictionOptions, or None for none) is compensated; ``ctl.scratch[:4]``: work rows.
    Returns False if Z was not positive definite.
    """
    law, wc, q_start, u_prev, scratch, u = ctl.law, ctl.wc, ctl.q_start, ctl.u_prev, ctl.scratch, ctl.u
    nv = v.size
    th = law.traj[k, 0]
    thd = law.traj[k, 1]
    thdd = law.traj[k, 2]
    ff = scratch[0]
    ff[:] = 0.0
    nf = m.fr_body.size
    # fopt None: the run has no friction loop (off, or no friction joint); the compensation is not compiled
    if fopt is not None and law.friction_comp > 0:
        for c in range(nf):
            wc.fWprev[c] = w.fWprev[c]
            wc.fT[c] = 0.0
        zb = scratch[1, :nf]
        zb[:] = 0.0
        info = scratch[2, :N_INFO]
        friction_solve(m, wc, q, v, u_prev, zb, fopt, scratch[3], info)
        if info[INFO_STATUS] == NOT_SPD:
            return False
        for c in range(nf):
            if wc.fstate[c] != STUCK:
                ff[m.fr_v[c]] += wc.fT[c]
    u[:] = 0.0
    nc = 0
    for r in range(nv):
        if law.ct[r] > 0:
            nc += 1
    if nc > 0:
        body_terms(m, wc, q, v)
        mass_matrix_and_bias(m, wc)
        if not cholesky_factor(wc.Z, wc.L):
            return False
        h = scratch[1]
        joint_spring_forces(m, q, v, h)
        for r in range(nv):
            h[r] = wc.z[r] + (0.0 if law.exclude_springs > 0 else h[r]) + ff[r]
        # desired acceleration a = acc_d + K_D (vel_d - v) + K_P e
        e = scratch[2]
        vd = scratch[3]
        a = scratch[0]
        e[:] = 0.0
        vd[:] = 0.0
        a[:] = 0.0
        for j in range(law.motor_v.size):
            e[law.motor_v[j]] = th[j] - q[law.motor_q[j]]
            vd[law.motor_v[j]] = thd[j]
            a[law.motor_v[j]] = thdd[j]
        for j in range(law.defl_v.size):
            e[law.defl_v[j]] = -q[law.defl_q[j]]
        for j in range(law.mode_v.size):
            e[law.mode_v[j]] = -q[law.mode_q[j]]
        b = law.base_v
        if b >= 0:
            for r in range(3):
                e[b + r] = q_start[r] - q[r]
            er = attitude_error(q_start, 3, q, 3)
            for r in range(3):
                e[b + 3 + r] = er[r]
        for r in range(nv):
            a[r] += law.kd[r] * (vd[r] - v[r]) + law.kp[r] * e[r]
        Zi = np.linalg.inv(wc.Z)
        free = Zi @ h
        C = np.empty(nc, np.int64)
        c = 0
        for r in range(nv):
            if law.ct[r] > 0:
                C[c] = r
                c += 1
        A = np.empty((nc, nc))
        rhs = np.empty(nc)
        for i in range(nc):
            rhs[i] = a[C[i]] - free[C[i]]
            for l in range(nc):
                A[i, l] = Zi[C[i], C[l]]
        uc = np.linalg.solve(A, rhs)
        for i in range(nc):
            u[C[i]] = uc[i]
    for j in range(law.motor_v.size):
        iv = law.motor_v[j]
        u[iv] += law.pd_kp[j] * (th[j] - q[law.motor_q[j]]) + law.pd_kd[j] * (thd[j] - v[iv])
    if law.wheel[0] > 0 and law.base_v >= 0:
        b = law.base_v + 3
        er = attitude_error(q_start, 3, q, 3)
        tw = np.empty(3)
        for r in range(3):
            tw[r] = law.wheel[1] * er[r] - law.wheel[2] * v[b + r]
        n = np.sqrt(tw[0] ** 2 + tw[1] ** 2 + tw[2] ** 2)
        if n > law.wheel[3]:
            tw *= law.wheel[3] / n
        for r in range(3):
            u[b + r] = tw[r]
    for r in range(nv):
        u[r] = min(max(u[r], -law.limits[r]), law.limits[r])
    return True
