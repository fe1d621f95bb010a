"""Derivatives of the inverse dynamics by the complex step (compiled).

For a function real-analytic in ``x``, ``f(x + i h d) = f(x) - h^2/2 f''(d, d) + i h f'(x) d + O(h^3)``,
so ``Im f(x + i h d) / h = f'(x) d`` to ``O(h^2)`` with no difference taken: with ``h = 1e-30`` the
derivative is exact to round-off (Squire & Trapp 1998, SIAM Rev. 40(1); Martins, Sturdza & Alonso
2003, ACM TOMS 29(3)). The kernels run on a complex copy of the robot's arena (model numbers and
workspace); their branches on computed values (the small-angle series) compare real parts.

A coordinate of body ``b`` (its joint, its modes, its speeds) moves only ``b`` and the bodies after it
(the tree is stored parents first), so a column recomputes the kinematics and body terms from ``b``
on; the bodies before keep the values of the unperturbed pass (the tangent's sparsity, which
Pinocchio's derivative algorithms exploit the same way). Taken in decreasing ``b``, each column
leaves the bodies before the next column's ``b`` untouched.
"""

from __future__ import annotations

from numba import njit

from flexspace.dynamics._unpack import unpack
from flexspace.dynamics.system import _body_terms, joint_spring_forces, mass_matrix_and_bias, recursive_inverse_dynamics


@njit(cache=True)
def inverse_dynamics_columns(F, I, L, q0, v0, vdot, Q, V, first, tau, Z):
    """``tau[k]`` = the inverse dynamics ``u = Z vdot - z - f_s`` (system.inverse_dynamics) at
    ``(Q[k], V[k], vdot)``, where row ``k`` differs from ``(q0, v0)`` only in coordinates of body
    ``first[k]`` (non-increasing in ``k``); ``Z`` (real): the mass matrix at ``q0``. ``F``: a complex
    copy of the arena row (model numbers and workspace), ``I``, ``L``: the robot's integers and layout.
    (One thread: split between two, the launch cost about what the second thread saved, measured.)"""
    m, w = unpack(F, I, L)
    _body_terms(m, w, q0, v0, 0)
    mass_matrix_and_bias(m, w)
    for r in range(Z.shape[0]):
        for c in range(Z.shape[1]):
            Z[r, c] = w.Z[r, c].real
    for k in range(Q.shape[0]):
        _body_terms(m, w, Q[k], V[k], first[k])
        recursive_inverse_dynamics(m, w, vdot, tau[k])
        joint_spring_forces(m, Q[k], V[k], w.rhs)
        for c in range(tau.shape[1]):
            tau[k, c] -= w.rhs[c]
