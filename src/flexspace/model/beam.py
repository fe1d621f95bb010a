"""Clamped-free Euler-Bernoulli beam modes (paper §2.1, §4: "modal functions of cantilever beams").

A beam of length ``L`` lies along the body-frame x axis with its root clamped at the
body-frame origin. Bending in the x-y plane (deflection along y, rotation about z) uses
``EIz``; bending in the x-z plane (deflection along z, rotation about -y) uses ``EIy``.

Mode shapes are normalised to unit tip deflection, ``phi_n(L) = 1``, so a modal
coordinate is the tip deflection in metres that the mode contributes. They are
evaluated in a form that stays accurate for high mode numbers (no cosh - cos
cancellation).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

MAX_MODES_PER_PLANE = 20


def clamped_free_roots(n: int) -> np.ndarray:
    """The first ``n`` roots ``beta_n L`` of ``1 + cos(x) cosh(x) = 0`` (dimensionless)."""
    if n < 0:
        raise ValueError("number of modes must be >= 0")
    f = lambda x: np.cos(x) + 1.0 / np.cosh(x)  # same roots, no overflow
    roots = []
    for k in range(1, n + 1):
        lo, hi = (k - 0.5) * np.pi - 0.5 * np.pi, (k - 0.5) * np.pi + 0.5 * np.pi
        lo = max(lo, 1e-6)
        roots.append(brentq(f, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200))
    return np.asarray(roots)


def _raw_shape(bl: float, s: np.ndarray):
    """phi, dphi/ds, d2phi/ds2 (per unit of s = x/L), unnormalised, for root bl = beta L."""
    # phi = cosh(b s) - cos(b s) - sigma (sinh(b s) - sin(b s)), written with exponentials
    e = np.exp(-bl)
    denom = 0.5 * (1.0 - e * e) + np.sin(bl) * e  # (sinh bl + sin bl) e^{-bl}
    one_m_sigma_scaled = (np.sin(bl) - np.cos(bl) - e) / denom  # (1 - sigma) e^{bl}
    sigma = 1.0 - one_m_sigma_scaled * e
    grow = 0.5 * one_m_sigma_scaled * np.exp(bl * (s - 1.0))  # (1-sigma)/2 e^{b s}
    decay = 0.5 * (1.0 + sigma) * np.exp(-bl * s)
    c, sn = np.cos(bl * s), np.sin(bl * s)
    phi = grow + decay - c + sigma * sn
    dphi = bl * (grow - decay + sn + sigma * c)
    d2phi = bl * bl * (grow + decay + c - sigma * sn)
    return phi, dphi, d2phi


def mode_shapes(length: float, n: int, x: np.ndarray):
    """Tip-normalised clamped-free modes at positions ``x`` (m).

    Returns ``(beta_L, phi, dphi, d2phi)`` with shapes ``(n,)`` and ``(n, len(x))``:
    deflection (-), slope (1/m) and curvature (1/m^2) of each mode.
    """
    x = np.atleast_1d(np.asarray(x, dtype=float))
    roots = clamped_free_roots(n)
    phi = np.empty((n, x.size))
    dphi = np.empty_like(phi)
    d2phi = np.empty_like(phi)
    for k, bl in enumerate(roots):
        p, dp, d2p = _raw_shape(bl, x / length)
        tip = _raw_shape(bl, np.array([1.0]))[0][0]
        phi[k] = p / tip
        dphi[k] = dp / tip / length
        d2phi[k] = d2p / tip / length**2
    return roots, phi, dphi, d2phi


def quadrature(length: float, segments: int = 16, order: int = 16):
    """Composite Gauss-Legendre points and weights on ``[0, length]`` (m, m)."""
    g, w = np.polynomial.legendre.leggauss(order)
    h = length / segments
    x = (np.arange(segments)[:, None] + 0.5 * (g[None, :] + 1.0)) * h
    return x.ravel(), np.tile(0.5 * h * w, segments)


def beam_nodes(length, rho_a, ei_y, ei_z, rho_iy, rho_iz, modes_y, modes_z):
    """Quadrature nodes of a beam as nodal modal data (the same data an FE program gives).

    Returns ``(mass, pos, J, Phi, Psi, K, labels, roots)``: node masses (kg),
    positions (m, body frame), rotary inertias (kg m^2, 3x3), translational and
    rotational mode shapes Phi', Psi' (n x 3 x s, per node), the modal stiffness
    ``K_a = integral EI phi''^2 dx`` (N/m, s x s) and the mode labels.
    """
    x, w = quadrature(length)
    n = x.size
    s = modes_y + modes_z
    mass = rho_a * w
    pos = np.zeros((n, 3))
    pos[:, 0] = x
    J = np.zeros((n, 3, 3))
    J[:, 0, 0] = (rho_iy + rho_iz) * w
    J[:, 1, 1] = rho_iy * w
    J[:, 2, 2] = rho_iz * w
    Phi = np.zeros((n, 3, s))
    Psi = np.zeros((n, 3, s))
    K = np.zeros((s, s))
    labels, roots = [], []
    col = 0
    for plane, count, ei in (("y", modes_y, ei_z), ("z", modes_z, ei_y)):
        if count == 0:
            continue
        bl, phi, dphi, d2phi = mode_shapes(length, count, x)
        cols = slice(col, col + count)
        if plane == "y":
            Phi[:, 1, cols] = phi.T
            Psi[:, 2, cols] = dphi.T
        else:
            Phi[:, 2, cols] = phi.T
            Psi[:, 1, cols] = -dphi.T
        K[cols, cols] = ei * np.einsum("ak,bk,k->ab", d2phi, d2phi, w)
        labels += [f"mode_{plane}{k + 1}" for k in range(count)]
        roots += list(bl)
        col += count
    return mass, pos, J, Phi, Psi, K, labels, np.asarray(roots)


def axis_shapes(length, modes_y, modes_z, x):
    """Phi and Psi (n x 3 x s) of the beam's neutral axis at the positions ``x`` (m, n of them)."""
    x = np.atleast_1d(np.asarray(x, float))
    s = modes_y + modes_z
    Phi = np.zeros((x.size, 3, s))
    Psi = np.zeros((x.size, 3, s))
    col = 0
    for plane, count in (("y", modes_y), ("z", modes_z)):
        if count == 0:
            continue
        _, phi, dphi, _ = mode_shapes(length, count, x)
        cols = slice(col, col + count)
        if plane == "y":
            Phi[:, 1, cols] = phi.T
            Psi[:, 2, cols] = dphi.T
        else:
            Phi[:, 2, cols] = phi.T
            Psi[:, 1, cols] = -dphi.T
        col += count
    return Phi, Psi


def beam_marker(length, modes_y, modes_z, x):
    """Position (m), Phi (3 x s) and Psi (3 x s) of the beam's neutral axis at ``x``."""
    Phi, Psi = axis_shapes(length, modes_y, modes_z, [x])
    return np.array([x, 0.0, 0.0]), Phi[0], Psi[0]
