"""Small-rotation and quaternion helpers used by the compiled kernels.

Conventions (see docs/conventions.md): quaternions are scalar-first ``(qw, qx, qy, qz)``
and map body-frame coordinates to the absolute frame, ``x_abs = A(q) x_body``. Skew
matrices follow the paper's eq. (13): ``skew(w) @ x == cross(w, x)``.

The deformation rotation at a connection point of a flexible body is the exponential
map ``exp(skew(psi))`` of the modal rotation vector ``psi = Psi^P a`` (eqs. 1, 40). Its
angular velocity is ``J_l(psi) psi_dot`` exactly (``J_l``: left Jacobian of SO(3)); using
``J_l`` instead of the identity keeps the recursive kinematics exactly consistent with
the configuration, so momentum and energy are conserved to round-off instead of to
O(a^2) (see docs/theory.md, "Departures").
"""

from __future__ import annotations

import numpy as np
from numba import njit

from flexspace.dynamics.jit import internal

_SERIES = 0.3  # below this angle the Jacobian coefficients use their Taylor series


@njit(cache=True)
def cross(a, b):
    """Vector product ``a x b``."""
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


@internal(llvm_inline=True)
def quat_rate_into(q, w, out):
    """Quaternion derivative for an angular velocity ``w`` in the absolute frame, into ``out`` (4).

    ``q_dot = 1/2 [0, w] (x) q`` (Hamilton product), valid for the scalar-first
    convention with ``A(q)`` mapping body to absolute coordinates.
    """
    out[0] = 0.5 * (-w[0] * q[1] - w[1] * q[2] - w[2] * q[3])
    out[1] = 0.5 * (w[0] * q[0] + w[1] * q[3] - w[2] * q[2])
    out[2] = 0.5 * (-w[0] * q[3] + w[1] * q[0] + w[2] * q[1])
    out[3] = 0.5 * (w[0] * q[2] - w[1] * q[1] + w[2] * q[0])


@internal(llvm_inline=True)
def _coefficients(t2):
    """c1 = (1-cos t)/t^2, c2 = (t-sin t)/t^3 and their derivatives divided by t."""
    if t2.real < _SERIES * _SERIES:  # .real: also compiled for the complex step (derivatives.py)
        c1 = 0.5 - t2 / 24.0 + t2 * t2 / 720.0 - t2**3 / 40320.0 + t2**4 / 3628800.0
        c2 = 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0 - t2**3 / 362880.0 + t2**4 / 39916800.0
        d1 = -1.0 / 12.0 + t2 / 180.0 - t2 * t2 / 6720.0 + t2**3 / 453600.0
        d2 = -1.0 / 60.0 + t2 / 1260.0 - t2 * t2 / 60480.0 + t2**3 / 4989600.0
        return c1, c2, d1, d2
    t = np.sqrt(t2)
    omc = 2.0 * np.sin(0.5 * t) ** 2
    tms = t - np.sin(t)
    c1 = omc / t2
    c2 = tms / (t2 * t)
    d1 = (t * np.sin(t) - 2.0 * omc) / (t2 * t2)
    d2 = omc / (t2 * t2) - 3.0 * tms / (t2 * t2 * t)
    return c1, c2, d1, d2


@internal(nrt=True)  # allocates
def mv(A, x):
    """``A @ x`` for a small matrix."""
    n, k = A.shape
    out = np.zeros(n)
    for i in range(n):
        acc = 0.0
        for l in range(k):
            acc += A[i, l] * x[l]
        out[i] = acc
    return out


@internal(llvm_inline=True)
def dot3(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


# Allocation-free forms for the hot path. A 3-vector is a tuple ``(x, y, z)`` (kept in
# registers by Numba; a NumPy temporary costs a heap allocation, ~20 ns); 3x3 results go
# into caller-owned buffers.
@internal(llvm_inline=True)
def vec3(a, k=0):
    """``a[k:k+3]`` as a tuple."""
    return (a[k], a[k + 1], a[k + 2])


@internal(llvm_inline=True)
def put3(out, k, x):
    """``out[k:k+3] = x``."""
    out[k] = x[0]
    out[k + 1] = x[1]
    out[k + 2] = x[2]


@internal(llvm_inline=True)
def add3(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@internal(llvm_inline=True)
def sub3(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@internal(llvm_inline=True)
def scale3(s, a):
    return (s * a[0], s * a[1], s * a[2])


@internal(llvm_inline=True)
def cross3(a, b):
    """``a x b`` of two tuples (or arrays) as a tuple."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@internal(llvm_inline=True)
def matvec3(A, x):
    """``A @ x`` for a 3x3 array ``A`` as a tuple."""
    return (A[0, 0] * x[0] + A[0, 1] * x[1] + A[0, 2] * x[2],
            A[1, 0] * x[0] + A[1, 1] * x[1] + A[1, 2] * x[2],
            A[2, 0] * x[0] + A[2, 1] * x[1] + A[2, 2] * x[2])


@internal(llvm_inline=True)
def tmatvec3(A, x):
    """``A.T @ x`` for a 3x3 array ``A`` as a tuple."""
    return (A[0, 0] * x[0] + A[1, 0] * x[1] + A[2, 0] * x[2],
            A[0, 1] * x[0] + A[1, 1] * x[1] + A[2, 1] * x[2],
            A[0, 2] * x[0] + A[1, 2] * x[1] + A[2, 2] * x[2])


@internal(llvm_inline=True)
def modal3(Phi, a, n):
    """``Phi[:, :n] @ a[:n]`` for a 3 x S mode-shape matrix, as a tuple."""
    x = y = z = 0.0
    for c in range(n):
        x += Phi[0, c] * a[c]
        y += Phi[1, c] * a[c]
        z += Phi[2, c] * a[c]
    return (x, y, z)


@internal(llvm_inline=True)
def modal3_rows(Phi_t, a, n):
    """``Phi_t[:n].T @ a[:n]`` for mode shapes stored as rows (S x 3), as a tuple."""
    x = y = z = 0.0
    for c in range(n):
        x += Phi_t[c, 0] * a[c]
        y += Phi_t[c, 1] * a[c]
        z += Phi_t[c, 2] * a[c]
    return (x, y, z)


@internal(llvm_inline=True)
def copy3x3(A, out):
    """``out[:, :] = A`` by elements (a slice copy may allocate a temporary)."""
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, j]


@internal(llvm_inline=True)
def mm3_into(A, B, out):
    """``out = A @ B`` for 3x3 arrays (``out`` distinct from both)."""
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@internal(llvm_inline=True)
def mmt3_into(A, B, out):
    """``out = A @ B.T`` for 3x3 arrays (``out`` distinct from both)."""
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[j, 0] + A[i, 1] * B[j, 1] + A[i, 2] * B[j, 2]


@internal(llvm_inline=True)
def quat_to_matrix_into(q, k, out):
    """Direction cosine matrix of the quaternion ``q[k:k+4]`` (normalised first) into ``out``."""
    n = np.sqrt(q[k] * q[k] + q[k + 1] * q[k + 1] + q[k + 2] * q[k + 2] + q[k + 3] * q[k + 3])
    w, x, y, z = q[k] / n, q[k + 1] / n, q[k + 2] / n, q[k + 3] / n
    out[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    out[0, 1] = 2.0 * (x * y - w * z)
    out[0, 2] = 2.0 * (x * z + w * y)
    out[1, 0] = 2.0 * (x * y + w * z)
    out[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    out[1, 2] = 2.0 * (y * z - w * x)
    out[2, 0] = 2.0 * (x * z - w * y)
    out[2, 1] = 2.0 * (y * z + w * x)
    out[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@internal(llvm_inline=True)
def axis_angle_into(n, theta, out):
    """Rotation by ``theta`` (rad) about the unit axis ``n`` into ``out`` (Rodrigues:
    ``1 + sin(theta) skew(n) + (1 - cos(theta)) skew(n)^2``)."""
    _eye_skew_sq(n, np.sin(theta), 1.0 - np.cos(theta), out)


@internal(llvm_inline=True)
def _eye_skew_sq(psi, ca, cb, out):
    """``out = 1 + ca skew(psi) + cb skew(psi)^2`` with ``skew^2 = psi psi^T - |psi|^2 1``."""
    t2 = psi[0] * psi[0] + psi[1] * psi[1] + psi[2] * psi[2]
    for i in range(3):
        for j in range(3):
            out[i, j] = cb * psi[i] * psi[j]
        out[i, i] += 1.0 - cb * t2
    out[0, 1] -= ca * psi[2]
    out[0, 2] += ca * psi[1]
    out[1, 0] += ca * psi[2]
    out[1, 2] -= ca * psi[0]
    out[2, 0] -= ca * psi[1]
    out[2, 1] += ca * psi[0]


@internal(llvm_inline=True)
def expmap_into(psi, out):
    """``exp(skew(psi))`` of a rotation vector ``psi`` (rad, tuple) into ``out``."""
    t2 = psi[0] * psi[0] + psi[1] * psi[1] + psi[2] * psi[2]
    c1, c2, _, _ = _coefficients(t2)
    _eye_skew_sq(psi, 1.0 - t2 * c2, c1, out)  # sin(t)/t = 1 - t^2 c2


@internal(llvm_inline=True)
def left_jacobian_into(psi, out):
    """Left Jacobian ``J_l(psi)`` of SO(3) into ``out``."""
    c1, c2, _, _ = _coefficients(psi[0] * psi[0] + psi[1] * psi[1] + psi[2] * psi[2])
    _eye_skew_sq(psi, c1, c2, out)


@internal(llvm_inline=True)
def left_jacobian_rate3(psi, psid):
    """``(d/dt J_l(psi)) psi_dot`` for a rotation vector ``psi`` moving at ``psid`` (tuples), as a tuple."""
    c1, c2, d1, d2 = _coefficients(psi[0] ** 2 + psi[1] ** 2 + psi[2] ** 2)
    dot = psi[0] * psid[0] + psi[1] * psid[1] + psi[2] * psid[2]
    pxd = cross3(psi, psid)
    return add3(add3(scale3(d1 * dot, pxd), scale3(d2 * dot, cross3(psi, pxd))), scale3(c2, cross3(psid, pxd)))
