"""Modal inertia invariants of a body (the shape integrals behind eqs. 29-30).

The generalized mass ``M_i`` (eq. 29) and inertia force ``f_i^w`` (eq. 30) are sums over
the nodes of a body. Written with ``rho_k = p_k + Phi'_k a`` (eq. 4) they are
polynomials in the modal coordinates ``a`` whose coefficients are node sums that never
change. Those sums are computed here once, at load time; the compiled kernels use only
them, so the cost of an evaluation does not depend on the number of nodes.

All quantities are in the body (floating) frame, about the body-frame origin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Invariants:
    """Node-sum invariants of one body (body frame, SI units). ``s`` = number of modes.

    mass: total mass m (kg)
    S0: first moment sum m_k p_k (kg m, 3)
    S1: sum m_k Phi_k (kg, 3 x s)
    I0: sum m_k (|p|^2 1 - p p^T) + J_k, inertia about the origin (kg m^2, 3 x 3)
    P: P_b = sum m_k phi_kb p_k^T (kg m, s x 3 x 3)
    Q: Q_bc = sum m_k phi_kb phi_kc^T (kg, s x s x 3 x 3)
    Sr0: sum m_k p_k x Phi_k + J_k Psi_k (kg m, 3 x s)
    Sr1: Sr1_b = sum m_k phi_kb x Phi_k (kg, s x 3 x s)
    JPsi: sum J_k Psi_k (kg m^2, 3 x s)
    Me: modal mass sum m Phi^T Phi + Psi^T J Psi (kg, s x s)
    """

    mass: float
    S0: np.ndarray
    S1: np.ndarray
    I0: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    Sr0: np.ndarray
    Sr1: np.ndarray
    JPsi: np.ndarray
    Me: np.ndarray

    @property
    def n_modes(self) -> int:
        return self.S1.shape[1]


def from_nodes(mass, pos, J, Phi, Psi) -> Invariants:
    """Invariants from nodal data: masses (n), positions (n x 3), rotary inertias
    (n x 3 x 3), translational and rotational mode shapes (n x 3 x s), body frame."""
    m = np.asarray(mass, float)
    p = np.asarray(pos, float)
    J = np.asarray(J, float)
    Phi = np.asarray(Phi, float)
    Psi = np.asarray(Psi, float)
    pp = np.einsum("ki,ki->k", p, p)
    I0 = np.einsum("k,k->", m, pp) * np.eye(3) - np.einsum("k,ki,kj->ij", m, p, p) + J.sum(0)
    cross_p_phi = np.cross(p[:, :, None], Phi, axisa=1, axisb=1, axisc=1)  # (n,3,s)
    # phi_kb x phi_kc for all b, c -> (n, s, 3, s)
    cross_phi = np.cross(Phi.transpose(0, 2, 1)[:, :, None, :], Phi.transpose(0, 2, 1)[:, None, :, :])
    return Invariants(
        mass=float(m.sum()),
        S0=np.einsum("k,ki->i", m, p),
        S1=np.einsum("k,kib->ib", m, Phi),
        I0=I0,
        P=np.einsum("k,kib,kj->bij", m, Phi, p),
        Q=np.einsum("k,kib,kjc->bcij", m, Phi, Phi),
        Sr0=np.einsum("k,kib->ib", m, cross_p_phi) + np.einsum("kij,kjb->ib", J, Psi),
        Sr1=np.einsum("k,kbci->bic", m, cross_phi),
        JPsi=np.einsum("kij,kjb->ib", J, Psi),
        Me=np.einsum("k,kib,kic->bc", m, Phi, Phi) + np.einsum("kib,kij,kjc->bc", Psi, J, Psi),
    )


def rigid(mass: float, com, inertia_com) -> Invariants:
    """Invariants of a rigid body: mass (kg), CoM (m) and inertia about the CoM (kg m^2)."""
    c = np.asarray(com, float)
    I0 = np.asarray(inertia_com, float) + mass * (c @ c * np.eye(3) - np.outer(c, c))
    z3s = np.zeros((3, 0))
    return Invariants(
        mass=float(mass), S0=mass * c, S1=z3s, I0=I0, P=np.zeros((0, 3, 3)),
        Q=np.zeros((0, 0, 3, 3)), Sr0=z3s, Sr1=np.zeros((0, 3, 0)), JPsi=z3s,
        Me=np.zeros((0, 0)),
    )


def with_rigid_point_body(I: Invariants, mass: float, inertia) -> Invariants:
    """``I`` plus a rigid body of ``mass`` (kg) centred at the frame origin with ``inertia``
    (kg m^2, about the origin), where the mode shapes vanish (a clamped root): only the mass
    and the inertia about the origin change; every modal invariant is a sum weighted by the
    mode shapes there, i.e. zero."""
    return Invariants(mass=I.mass + float(mass), S0=I.S0.copy(), S1=I.S1, I0=I.I0 + np.asarray(inertia, float),
                      P=I.P, Q=I.Q, Sr0=I.Sr0, Sr1=I.Sr1, JPsi=I.JPsi, Me=I.Me)


@dataclass(frozen=True)
class GeometricStiffening:
    """The foreshortening data of a beam along its body x axis (docs/theory.md §1, "Geometric stiffening").

    A point at ``x`` of the neutral axis moves axially by ``u(x) = -1/2 a^T G(x) a``, with the slope
    gram ``G(x) = int_0^x (Psi_y^T Psi_y + Psi_z^T Psi_z) dxi`` (the transverse slopes of the shapes).
    Kept in the kinetic energy to second order in the modal coordinates, it gives

    Gm: sum_k m_k G(x_k) = int_0^L G'(xi) n_1(xi) dxi, with n_1 the mass outboard of xi (kg, s x s)
    Gx: sum_k m_k x_k G(x_k) = int_0^L G'(xi) n_2(xi) dxi, with n_2 its first moment (kg m, s x s)

    whose products with the axial acceleration of the frame and the spin are the geometric stiffness
    of the inertia loads (Kane, Ryan and Banerjee 1987; Banerjee and Dickens 1990), and

    Gn: sqrt(rho A w_q) G(x_q) at n Gauss points x_q (sqrt(kg)/m, n x s x s; n from
        :func:`gauss_point_count`)
    Pn: sqrt(rho A w_q) Phi(x_q) there (sqrt(kg), n x 3 x s)

    whose sum ``sum_q (Gn_q a)(Gn_q a)^T`` is the modal mass of the axial motion ``-e_x (G a)^T a_dot``:
    with it the translational-modal block of the mass matrix is the exact node sum, positive
    semi-definite at any deflection, and

    Ec: the factors of the curvature's quartic strain energy (:func:`curvature_quartic`, sqrt(J) / m^2,
        R x s x s): ``V_4 = 1/2 sum_r (a^T Ec_r a)^2``.
    """

    Gm: np.ndarray
    Gx: np.ndarray
    Gn: np.ndarray
    Pn: np.ndarray
    Ec: np.ndarray


def slope_gram(Psi) -> np.ndarray:
    """``Psi_y^T Psi_y + Psi_z^T Psi_z`` per point (n x s x s) from rotational shapes (n x 3 x s): for a
    beam along x the transverse slopes are ``w_y' = Psi_z a`` and ``w_z' = -Psi_y a``."""
    Psi = np.asarray(Psi, float)
    return np.einsum("kib,kic->kbc", Psi[:, 1:, :], Psi[:, 1:, :])


def curvature_quartic(planes, ei: dict, w, s: int, rtol: float = 1e-9) -> np.ndarray:
    """The quartic strain energy of the inextensible axis' curvature, as factors ``E_r`` (R x s x s).

    An axis point at arc length ``x`` turns by ``theta = asin(w')``, so the curvature is
    ``theta' = w'' / sqrt(1 - w'^2) = w'' (1 + w'^2 / 2 + ...)`` and the strain energy
    ``1/2 int EI theta'^2 = 1/2 int EI w''^2 + V_4`` with, in both planes,
    ``V_4 = 1/2 int (sqrt(EI_z) w_y' w_y'' + sqrt(EI_y) w_z' w_z'')^2 dx`` (exact to fourth order in a
    for bending in one plane and for EI_y = EI_z; otherwise the coupling of the planes is approximate, to
    the order of the section's twist, which a torsionally rigid axis does not resolve; docs/theory.md §1).
    ``planes``: :func:`beam.plane_shapes` at the quadrature points (weights ``w``, m); ``ei``: the bending
    stiffness of each plane, ``{"y": EI_z, "z": EI_y}`` (N m^2). With ``D_q = sum_p sqrt(EI_p)
    sym(phi_p' phi_p''^T)`` at point q, ``V_4 = 1/2 sum_q w_q (a^T D_q a)^2``, whose Gram matrix over the
    points is factored by an SVD: ``V_4 = 1/2 sum_r (a^T E_r a)^2``, singular values below ``rtol`` times
    the largest dropped."""
    w = np.asarray(w, float)
    n = w.size
    D = np.zeros((n, s, s))
    for plane, cols, _, dp, d2p in planes:
        blk = np.sqrt(ei[plane]) * np.einsum("aq,bq->qab", dp, d2p)
        D[:, cols, cols] += 0.5 * (blk + blk.transpose(0, 2, 1))
    V = np.sqrt(w)[:, None] * D.reshape(n, s * s)
    if s == 0 or not np.any(V):
        return np.zeros((0, s, s))
    _, sv, Wt = np.linalg.svd(V, full_matrices=False)
    keep = sv > rtol * sv[0]
    E = (sv[keep, None] * Wt[keep]).reshape(-1, s, s)
    return 0.5 * (E + E.transpose(0, 2, 1))


def twist_form(slopes_at, x: float, s: int, breaks=(), segments: int = 16, order: int = 16) -> np.ndarray:
    """``H`` (s x s, 1/m^2): the twist of the section at ``x`` of a torsionally rigid axis,
    ``psi_x = 1/2 a^T H a`` (rad).

    A section frame ``exp(skew(psi))`` whose rotation vector follows the slopes (``psi_y = -w_z'``,
    ``psi_z = w_y'``) has the twist rate ``kappa_x = psi_x' - 1/2 (psi_y psi_z' - psi_z psi_y') + O(a^3)``;
    zero twist strain needs ``psi_x = 1/2 int_0^x (psi_y psi_z' - psi_z psi_y') dxi``: the holonomy of
    bending in two planes (zero when both planes bend in one shape). ``slopes_at(xi)``: ``Psi`` and
    ``Psi'`` (n x 3 x s) at the positions xi (:func:`beam.slope_shapes`); composite Gauss-Legendre
    quadrature whose segment ends include ``breaks`` (m: where the shapes' curvature jumps, the interior
    interface points), so piecewise polynomial shapes are integrated exactly."""
    if x <= 0.0:
        return np.zeros((s, s))
    g, wq = np.polynomial.legendre.leggauss(order)
    ends = np.unique(np.r_[np.linspace(0.0, x, segments + 1), [b for b in breaks if 0.0 < b < x]])
    a, b = ends[:-1, None], ends[1:, None]
    pts = (a + 0.5 * (g[None, :] + 1.0) * (b - a)).ravel()
    wts = (0.5 * (b - a) * wq[None, :]).ravel()
    Psi, dPsi = slopes_at(pts)
    N = np.einsum("k,kb,kc->bc", wts, Psi[:, 1], dPsi[:, 2]) - np.einsum("k,kb,kc->bc", wts, Psi[:, 2], dPsi[:, 1])
    return 0.5 * (N + N.T)


# The Gauss-point sums of the foreshortening (Gn, Pn; the kernel's cost grows with their count, about
# 0.1 us per point and beam at 3 shapes per plane) use the fewest Gauss-Legendre points of
# GN_CANDIDATES whose second moments are within GN_TOL of a rule with twice the largest count.
GN_CANDIDATES = (6, 8, 10, 12, 16)
GN_TOL = 1e-8


def _gauss_sums(rho_a, length, shapes_at, points):
    """``Gn`` and ``Pn`` (see :class:`GeometricStiffening`) on ``points`` Gauss-Legendre points of ``[0, L]``."""
    xg, wg = np.polynomial.legendre.leggauss(points)
    xg, wg = 0.5 * length * (xg + 1.0), 0.5 * length * wg
    # G(x_q) for every q at once: slope_gram_at's composite rule on [0, x_q], all nodes in one evaluation
    g, wq = np.polynomial.legendre.leggauss(16)
    unit = (np.arange(16)[:, None] + 0.5 * (g[None, :] + 1.0)).ravel() / 16  # nodes on [0, 1]
    Psi = shapes_at((xg[:, None] * unit[None, :]).ravel())[1]
    S = slope_gram(Psi).reshape(points, unit.size, Psi.shape[2], Psi.shape[2])
    G = np.einsum("qk,qkbc->qbc", (xg / 16)[:, None] * np.tile(0.5 * wq, 16)[None, :], S)
    Gn = np.sqrt(rho_a * wg)[:, None, None] * G
    Pn = np.sqrt(rho_a * wg)[:, None, None] * shapes_at(xg)[0]
    return Gn, Pn


def _second_moments(Gn, Pn):
    """``sum_q F_q F_q^T`` with ``F_q`` the entries of ``Gn_q`` and ``Pn_q``: every Gauss-point sum the
    body terms form (dynamics/bodies.py: the axial modal mass, the shortening's moments in ``Sr`` and
    ``I``) is a contraction of it with the modal coordinates and rates."""
    F = np.concatenate([Gn.reshape(Gn.shape[0], -1), Pn.reshape(Pn.shape[0], -1)], axis=1)
    return F.T @ F


def gauss_point_count(rho_a, length, shapes_at, candidates=GN_CANDIDATES, tol=GN_TOL):
    """The Gauss-point sums of a beam on the fewest points that are accurate: returns ``(Gn, Pn)`` on
    the first count of ``candidates`` whose second moments (:func:`_second_moments`) differ from those
    of a rule with twice the largest count by at most ``tol`` relative (Frobenius norm), else on the
    largest. The paper's beams with 1 normal mode and the tip's interface shapes take 10 points
    (against 16 for all before: 5.8e-12 deg of joint angle over paper 4.1 at full torques, 1.4 us less
    per evaluation; measured), with 3 modes 16."""
    Gr, Pr = _gauss_sums(rho_a, length, shapes_at, 2 * max(candidates))
    ref = _second_moments(Gr, Pr)
    scale = max(np.linalg.norm(ref), np.finfo(float).tiny)
    for n in sorted(candidates):  # the largest when none passes
        Gn, Pn = _gauss_sums(rho_a, length, shapes_at, n)
        if np.linalg.norm(_second_moments(Gn, Pn) - ref) <= tol * scale:
            break
    return Gn, Pn


def beam_geometric_stiffening(mass, pos, Psi, length: float, shapes_at, max_points: int = 16,
                              Ec=None) -> GeometricStiffening:
    """``Gm``, ``Gx`` and ``Gn`` of a uniform beam from its quadrature nodes (masses ``rho A w_k`` at
    ``x_k``, the node rotational shapes ``Psi``; ``psi_at(x)``: the rotational shapes at positions x):
    the outboard mass and moment are exact for a uniform beam, ``n_1 = rho A (L - x)``,
    ``n_2 = rho A (L^2 - x^2) / 2``, so the node masses carry ``rho A w_k``; ``Gn`` and ``Pn`` on the
    Gauss-Legendre points of ``[0, L]`` that :func:`gauss_point_count` chooses, at most ``max_points``."""
    m = np.asarray(mass, float)
    x = np.asarray(pos, float)[:, 0]
    g = slope_gram(Psi)
    rho_a = m.sum() / length
    Gn, Pn = gauss_point_count(rho_a, length, shapes_at, tuple(n for n in GN_CANDIDATES if n <= max_points))
    s = g.shape[1]
    return GeometricStiffening(Gm=np.einsum("k,kbc->bc", m * (length - x), g),
                               Gx=np.einsum("k,kbc->bc", m * 0.5 * (length**2 - x**2), g), Gn=Gn, Pn=Pn,
                               Ec=np.zeros((0, s, s)) if Ec is None else np.asarray(Ec, float))


def slope_gram_at(psi_at, x: float, segments: int = 16, order: int = 16) -> np.ndarray:
    """``G(x) = int_0^x slope_gram`` (1/m, s x s) by composite Gauss-Legendre quadrature, ``psi_at(xi)``
    giving the rotational shapes (n x 3 x s) at the positions ``xi`` (n)."""
    if x <= 0.0:
        return np.zeros((psi_at(np.zeros(1)).shape[2],) * 2)
    g, wq = np.polynomial.legendre.leggauss(order)
    h = x / segments
    pts = ((np.arange(segments)[:, None] + 0.5 * (g[None, :] + 1.0)) * h).ravel()
    wts = np.tile(0.5 * h * wq, segments)
    Psi = psi_at(pts)
    return np.einsum("k,kbc->bc", wts, slope_gram(Psi))
