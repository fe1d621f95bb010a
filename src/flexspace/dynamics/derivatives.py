"""Derivatives of the inverse dynamics by the complex step (compiled).

For a function real-analytic in ``x``, ``f(x + i h d) = f(x) - h^2/2 f''(d, d) + i h f'(x) d + O(h^3)``,
so ``Im f(x + i h d) / h = f'(x) d`` to ``O(h^2)`` with no difference taken: with ``h = 1e-30`` the
derivative is exact to round-off (Squire & Trapp 1998, SIAM Rev. 40(1); Martins, Sturdza & Alonso
2003, ACM TOMS 29(3)). The kernels run on a complex copy of the robot's arena (model numbers and
workspace); their branches on computed values (the small-angle series) compare real parts.

A coordinate of body ``b`` (its joint, its modes, its speeds) moves only ``b`` and the bodies after it
(the tree is stored parents first), so a column recomputes the kinematics, the body terms and the
Newton-Euler forward pass from ``b`` on; the bodies before keep the values of the unperturbed pass
(their accelerations, and their own forces saved before the backward pass gathers them: the tangent's
sparsity, which
Pinocchio's derivative algorithms exploit the same way). Taken in decreasing ``b``, each column
leaves the bodies before the next column's ``b`` untouched.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from flexspace.dynamics._unpack import unpack
from flexspace.dynamics.system import (_body_terms, body_acceleration_and_force, cholesky_factor, cholesky_solve,
                                       joint_spring_forces, mass_matrix_and_bias, subtree_forces_to_joints)


# the operating point (complex: zero imaginary parts), the perturbed rows and the input columns B_u^T
# (real, one row per input) of inverse_dynamics_columns
OperatingPoint = namedtuple("OperatingPoint", ["q", "v", "vdot"])
Columns = namedtuple("Columns", ["Q", "V", "first", "inputs"])


@njit(cache=True)
def inverse_dynamics_columns(F, I, L, point, columns, h, out):
    """``out[k] = -Z^-1 Im tau_k / h`` with ``tau_k`` the inverse dynamics ``u = Z vdot - z - f_s``
    (system.inverse_dynamics) at ``(columns.Q[k], columns.V[k], point.vdot)``: the derivative of the
    accelerations along column ``k``. Row ``k`` differs from ``(point.q, point.v)`` only in coordinates
    of body ``columns.first[k]`` (non-increasing in ``k``). Then ``out[K + j] = Z^-1 inputs[j]``.
    ``Z`` is the mass matrix at ``point.q`` (eq. 96), factored once. ``F``: a complex copy of the arena
    row (model numbers and workspace), ``I``, ``L``: the robot's integers and layout. Returns False if
    ``Z`` is not positive definite. (One thread: split between two, the launch cost about what the
    second thread saved, measured.)"""
    m, w = unpack(F, I, L)
    _body_terms(m, w, point.q, point.v, 0)
    nb = m.parent.size
    for i in range(nb):  # the unperturbed pass: the bodies before a column's keep these (acc and own force)
        body_acceleration_and_force(m, w, point.vdot, i, True)
    own = w.Fhat.copy()
    mass_matrix_and_bias(m, w)
    n = out.shape[1]
    Z = np.empty((n, n))
    for r in range(n):
        for c in range(n):
            Z[r, c] = w.Z[r, c].real
    Lz = np.empty((n, n))
    if not cholesky_factor(Z, Lz):
        return False
    Q, V, first = columns.Q, columns.V, columns.first
    tau = np.empty(n, dtype=F.dtype)
    b = np.empty(n)
    for k in range(Q.shape[0]):
        b0 = first[k]
        _body_terms(m, w, Q[k], V[k], b0)
        for i in range(nb):  # the Newton-Euler pass from b0 on (the accelerations before it are unchanged)
            if i < b0:
                for r in range(own.shape[1]):
                    w.Fhat[i, r] = own[i, r]
            else:
                body_acceleration_and_force(m, w, point.vdot, i, True)
        subtree_forces_to_joints(m, w, tau)
        joint_spring_forces(m, Q[k], V[k], w.rhs)
        for c in range(n):
            b[c] = -(tau[c] - w.rhs[c]).imag / h
        cholesky_solve(Lz, b, out[k])
    for j in range(columns.inputs.shape[0]):
        cholesky_solve(Lz, columns.inputs[j], out[Q.shape[0] + j])
    return True
