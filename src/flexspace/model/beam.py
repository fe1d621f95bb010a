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


def _raw_shape(bl: float, s: np.ndarray, clamped_tip: bool = False):
    """phi, dphi/ds, d2phi/ds2 (per unit of s = x/L), unnormalised, for root bl = beta L
    of the clamped-free beam (or, with ``clamped_tip``, of the clamped-clamped beam)."""
    # phi = cosh(b s) - cos(b s) - sigma (sinh(b s) - sin(b s)), written with exponentials;
    # sigma = (cosh + cos) / (sinh + sin) clamped-free, (cosh - cos) / (sinh - sin) clamped-clamped
    e = np.exp(-bl)
    if clamped_tip:
        denom = 0.5 * (1.0 - e * e) - np.sin(bl) * e  # (sinh bl - sin bl) e^{-bl}
        one_m_sigma_scaled = (np.cos(bl) - np.sin(bl) - e) / denom  # (1 - sigma) e^{bl}
    else:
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


def clamped_clamped_roots(n: int) -> np.ndarray:
    """The first ``n`` roots ``beta_n L`` of ``cos(x) cosh(x) = 1``, ``x > 0`` (dimensionless)."""
    f = lambda x: np.cos(x) - 1.0 / np.cosh(x)  # same roots, no overflow
    return np.asarray([brentq(f, k * np.pi, (k + 1) * np.pi, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
                       for k in range(1, n + 1)])


def fixed_interface_modes(length: float, n: int, points, x: np.ndarray):
    """The ``n`` lowest normal modes of the beam clamped at its root and at every interface
    point (deflection and slope held; Craig-Bampton's fixed-interface modes). The points
    cut the beam into clamped-clamped spans; each mode lives on one span, zero elsewhere,
    and is scaled to ``max |phi| = 1``. Returns ``(beta_L, phi, dphi, d2phi)`` as
    :func:`mode_shapes` (``beta_L`` on the whole length: the same frequency formula)."""
    x = np.atleast_1d(np.asarray(x, dtype=float))
    ends = np.r_[0.0, np.asarray(points, dtype=float)]
    roots = clamped_clamped_roots(n)
    cand = sorted((roots[k] * length / (b - a), k, a, b) for a, b in zip(ends[:-1], ends[1:]) for k in range(n))[:n]
    phi = np.zeros((n, x.size))
    dphi = np.zeros_like(phi)
    d2phi = np.zeros_like(phi)
    smax = np.linspace(0.0, 1.0, 4097)
    for i, (_, k, a, b) in enumerate(cand):
        l = b - a
        inside = (x >= a) & (x <= b)
        p, dp, d2p = _raw_shape(roots[k], (x[inside] - a) / l, clamped_tip=True)
        top = np.abs(_raw_shape(roots[k], smax, clamped_tip=True)[0]).max()
        phi[i, inside] = p / top
        dphi[i, inside] = dp / top / l
        d2phi[i, inside] = d2p / top / l**2
    return np.array([c[0] for c in cand]), phi, dphi, d2phi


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


def _axis_nodes(x, w, rho_a, rho_iy, rho_iz):
    """Node masses (kg), positions on the x axis (m) and section rotary inertias (kg m^2) of a beam
    sampled at the quadrature points ``x`` with weights ``w``."""
    n = x.size
    pos = np.zeros((n, 3))
    pos[:, 0] = x
    J = np.zeros((n, 3, 3))
    J[:, 0, 0] = (rho_iy + rho_iz) * w
    J[:, 1, 1] = rho_iy * w
    J[:, 2, 2] = rho_iz * w
    return rho_a * w, pos, J


def _place(Phi, Psi, plane, cols, phi, dphi):
    """Shapes of one bending plane into the nodal arrays (n x 3 x s): in x-y the deflection is along y
    and the slope turns about z; in x-z along z, turning about -y."""
    if plane == "y":
        Phi[:, 1, cols] = phi.T
        Psi[:, 2, cols] = dphi.T
    else:
        Phi[:, 2, cols] = phi.T
        Psi[:, 1, cols] = -dphi.T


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
    mass, pos, J = _axis_nodes(x, w, rho_a, rho_iy, rho_iz)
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
        _place(Phi, Psi, plane, cols, phi, dphi)
        K[cols, cols] = ei * np.einsum("ak,bk,k->ab", d2phi, d2phi, w)
        labels += [f"mode_{plane}{k + 1}" for k in range(count)]
        roots += list(bl)
        col += count
    return mass, pos, J, Phi, Psi, K, labels, np.asarray(roots)


def axis_shapes(length, modes_y, modes_z, x):
    """Phi and Psi (n x 3 x s) of the beam's neutral axis at the positions ``x`` (m, n of them)."""
    x = np.atleast_1d(np.asarray(x, float))
    return _axis_arrays(plane_shapes(length, modes_y, modes_z, x), modes_y + modes_z, x.size)


def _axis_arrays(planes, s: int, n: int):
    """Phi and Psi (n x 3 x s) from :func:`plane_shapes`."""
    Phi = np.zeros((n, 3, s))
    Psi = np.zeros((n, 3, s))
    for plane, cols, phi, dphi, _ in planes:
        _place(Phi, Psi, plane, cols, phi, dphi)
    return Phi, Psi


def plane_shapes(length, modes_y, modes_z, x, basis=None):
    """Per bending plane that has shapes, ``(plane, columns, phi, dphi, d2phi)`` at the positions ``x``
    (m; each array (count, len(x))), in the column order of :func:`axis_shapes`: the clamped-free
    modes, or the final shapes of ``basis`` (an :class:`InterfaceBasis`)."""
    x = np.atleast_1d(np.asarray(x, float))
    out, col = [], 0
    for plane, count in (("y", modes_y), ("z", modes_z)):
        if basis is not None:
            b = basis.planes.get(plane)
            if b is None:
                continue
            p, dp, d2p = b.shapes(x)
        else:
            if count == 0:
                continue
            _, p, dp, d2p = mode_shapes(length, count, x)
        out.append((plane, slice(col, col + p.shape[0]), p, dp, d2p))
        col += p.shape[0]
    return out


def slope_shapes(planes, s: int, n: int):
    """The rotational shapes ``Psi`` and their derivatives ``Psi'`` along x (n x 3 x s) from
    :func:`plane_shapes` (x-y plane: ``psi_z = w_y'``; x-z plane: ``psi_y = -w_z'``)."""
    Psi, dPsi, unused = np.zeros((n, 3, s)), np.zeros((n, 3, s)), np.zeros((n, 3, s))
    for plane, cols, _, dp, d2p in planes:  # _place's rotational rows: Psi from phi', Psi' from phi''
        _place(unused, Psi, plane, cols, dp, dp)
        _place(unused, dPsi, plane, cols, dp, d2p)
    return Psi, dPsi


def beam_marker(length, modes_y, modes_z, x):
    """Position (m), Phi (3 x s) and Psi (3 x s) of the beam's neutral axis at ``x``."""
    Phi, Psi = axis_shapes(length, modes_y, modes_z, [x])
    return np.array([x, 0.0, 0.0]), Phi[0], Psi[0]


# ---------------------------------------------------------------------------- interface basis
BASES = ("interface", "craig-bampton", "cantilever")
# The normal modes an augmented basis starts from: the free-interface (clamped-free) modes
# for "interface", the fixed-interface modes (clamped at every interface point) for
# "craig-bampton". Both add the same static interface shapes.
NORMAL_MODES = {"interface": "free-interface", "craig-bampton": "fixed-interface"}
# A static shape is kept when its remainder, after M-orthogonalisation against the normal
# modes and the static shapes kept before it, has an M-norm of at least DROP_TOL times its
# own M-norm (sqrt(eps): below it the remainder would carry fewer than half the digits).
DROP_TOL = 1.5e-8
_SAME_POINT = 1e-9  # attachment points closer than this fraction of L are one point


def interface_points(length: float, xs) -> np.ndarray:
    """The interface points of a beam: its tip and every interior point ``0 < x < L`` in
    ``xs`` (m), sorted, duplicates (within 1e-9 L) merged. The root is no interface: every
    shape is clamped there."""
    pts = [length]
    for x in sorted(float(v) for v in xs):
        if _SAME_POINT * length < x < length * (1 - _SAME_POINT) and all(abs(x - p) > _SAME_POINT * length for p in pts):
            pts.append(x)
    return np.array(sorted(pts))


def static_shapes(length: float, a: float, x: np.ndarray):
    """Static deflection of the clamped-free beam under a unit transverse force and under a
    unit moment at ``a`` (m), each scaled to unit tip deflection (EI drops out).

    Returns ``(phi, dphi, d2phi)``, each (2, len(x)): row 0 the force shape (a cubic up to
    ``a``, linear beyond; phi'' continuous with a kink at ``a``), row 1 the moment shape (a
    parabola up to ``a``, linear beyond; phi'' jumps at ``a``). Units -, 1/m, 1/m^2.
    """
    x = np.atleast_1d(np.asarray(x, dtype=float))
    inb = x <= a
    dF = a * a * (3 * length - a)  # 6 EI w_F(L)
    dM = a * (2 * length - a)  # 2 EI w_M(L)
    phi = np.empty((2, x.size))
    dphi = np.empty_like(phi)
    d2phi = np.empty_like(phi)
    phi[0] = np.where(inb, x * x * (3 * a - x), a * a * (3 * x - a)) / dF
    dphi[0] = np.where(inb, 3 * x * (2 * a - x), 3 * a * a) / dF
    d2phi[0] = np.where(inb, 6 * (a - x), 0.0) / dF
    phi[1] = np.where(inb, x * x, a * (2 * x - a)) / dM
    dphi[1] = np.where(inb, 2 * x, 2 * a) / dM
    d2phi[1] = np.where(inb, 2.0, 0.0) / dM
    return phi, dphi, d2phi


def quadrature_breaks(length: float, points, segments: int = 16, order: int = 16):
    """Composite Gauss-Legendre points and weights on ``[0, length]`` whose segment ends
    include every point of ``points`` (m), so that piecewise polynomials with kinks there
    are integrated exactly. Starting from ``segments`` equal segments, the grid point
    nearest to each interior point moves onto it (segments stay within h/2 .. 3h/2); a
    point whose nearest grid point has already moved adds a breakpoint. Without interior
    points this is :func:`quadrature` (the same nodes, bit for bit)."""
    interior = [p for p in points if 0.0 < p < length]
    if not interior:
        return quadrature(length, segments, order)
    h = length / segments
    grid = list(np.arange(segments + 1) * h)
    moved = set()
    extra = []
    for p in interior:
        k = int(round(p / h))
        if 0 < k < segments and k not in moved:
            grid[k] = p
            moved.add(k)
        else:
            extra.append(p)
    br = np.unique(np.r_[grid, extra])
    g, w = np.polynomial.legendre.leggauss(order)
    a, b = br[:-1, None], br[1:, None]
    x = a + 0.5 * (g[None, :] + 1.0) * (b - a)
    return x.ravel(), (0.5 * (b - a) * w[None, :]).ravel()


def normal_modes(kind: str, length: float, n: int, points, x):
    """``(beta_L, phi, dphi, d2phi)`` of the ``n`` normal modes an augmented basis starts
    from: ``kind = "free-interface"`` the clamped-free modes (:func:`mode_shapes`),
    ``"fixed-interface"`` the modes clamped at the interface points (:func:`fixed_interface_modes`)."""
    if kind == "free-interface":
        return mode_shapes(length, n, x)
    if kind == "fixed-interface":
        return fixed_interface_modes(length, n, points, x)
    raise ValueError(f"normal modes: kind must be 'free-interface' or 'fixed-interface', got {kind!r}")


class PlaneBasis:
    """The augmented basis of one bending plane: final shapes as combinations of the
    normal modes (:func:`normal_modes` of ``kind``) and the static shapes of the
    interface points (:func:`static_shapes`): ``phi_final = coef^T [modes; statics]``."""

    def __init__(self, length, n_modes, points, kept, coef, labels, kind="free-interface"):
        self.length = length
        self.n_modes = n_modes
        self.kind = kind  # which normal modes: "free-interface" | "fixed-interface"
        self.points = points  # interface points (m)
        self.kept = kept  # indices of the kept static shapes: 2 k (force at points[k]) and 2 k + 1 (moment)
        self.coef = coef  # (n_modes + len(kept), n_final)
        self.post = np.eye(coef.shape[1])  # (n_final, n_final): refinement and scaling
        self.labels = labels

    @property
    def size(self) -> int:
        return self.coef.shape[1]

    def raw(self, x):
        """phi, dphi, d2phi of the underlying normal modes and kept static shapes at x."""
        _, p, dp, d2p = normal_modes(self.kind, self.length, self.n_modes, self.points, x)
        rows = [(p, dp, d2p)]
        for k in range(len(self.points)):
            rows.append(static_shapes(self.length, self.points[k], x))
        sp = np.concatenate([r[0] for r in rows[1:]])[self.kept]
        sdp = np.concatenate([r[1] for r in rows[1:]])[self.kept]
        sd2p = np.concatenate([r[2] for r in rows[1:]])[self.kept]
        return np.r_[p, sp], np.r_[dp, sdp], np.r_[d2p, sd2p]

    def shapes(self, x):
        """phi, dphi, d2phi of the final shapes at x: each (n_final, len(x))."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        p, dp, d2p = self.raw(x)
        P = self.post.T
        return P @ (self.coef.T @ p), P @ (self.coef.T @ dp), P @ (self.coef.T @ d2p)


def interface_plane(length, n_modes, points, rho_a, rho_i, ei, x, w, plane, tol=DROP_TOL, kind="free-interface"):
    """The augmented basis of one plane (see docs/theory.md, "Interface shapes").

    1. Basis functions: the ``n_modes`` normal modes of ``kind`` (clamped-free for
       ``"free-interface"``, clamped at the interface points too for ``"fixed-interface"``:
       Craig-Bampton's fixed-interface modes, with the static shapes its constraint modes),
       then per interface point
       the static force and moment shapes, sampled at the quadrature nodes ``x`` (weights
       ``w``) as vectors whose Euclidean product is the mass product
       ``int rho_a f g + rho_i f' g' dx``.
    2. Householder QR of those vectors (normal modes first): ``|R_jj|`` is the M-norm of
       what column j adds to the columns before it. A static shape whose ratio
       ``|R_jj| / ||column j||`` is below ``tol`` is dropped (numerically in the span of the
       rest). ``T = R^-1`` gives an M-orthonormal basis of the subspace.
    3. Reduced eigenproblem: ``K_r = T^T K T`` with ``K = ei int f'' g'' dx`` by the same
       quadrature; its eigenvectors give shapes that are M- and K-orthogonal (quasi-modes),
       sorted by frequency.
    4. Each shape is scaled to ``max |phi| = 1`` over the nodes and the interface points,
       signed so that this largest deflection is positive (for a clamped-free normal mode
       that is the tip: ``phi(L) = 1``, the cantilever convention).

    The first ``n_modes`` labels are ``mode_<plane>1..``, the rest ``iface_<plane>1..``.
    Returns a :class:`PlaneBasis`.
    """
    from scipy.linalg import eigh, solve_triangular

    _, p, dp, d2p = normal_modes(kind, length, n_modes, points, x)
    st = [static_shapes(length, a, x) for a in points]
    sp = np.concatenate([s[0] for s in st])
    sdp = np.concatenate([s[1] for s in st])
    sd2p = np.concatenate([s[2] for s in st])
    ma, mi = np.sqrt(rho_a * w), np.sqrt(rho_i * w)

    def vec(f, df):
        return np.concatenate([ma[:, None] * f.T, mi[:, None] * df.T])  # (2 nodes, cols)

    A_modes = vec(p, dp)
    A_stat = vec(sp, sdp)
    kept = []
    for j in range(A_stat.shape[1]):
        A = np.column_stack([A_modes, A_stat[:, kept + [j]]])
        R = np.linalg.qr(A, mode="r")
        if abs(R[-1, -1]) >= tol * np.linalg.norm(A_stat[:, j]):
            kept.append(j)
    A = np.column_stack([A_modes, A_stat[:, kept]])
    R = np.linalg.qr(A, mode="r")
    T = solve_triangular(R, np.eye(A.shape[1]))
    D2 = np.r_[d2p, sd2p[kept]]
    Kb = ei * np.einsum("ak,bk,k->ab", D2, D2, w)
    Kr = T.T @ Kb @ T
    lam, V = eigh(0.5 * (Kr + Kr.T))
    basis = PlaneBasis(length, n_modes, np.asarray(points, float), kept, T @ V, [], kind)
    # refinement: the shapes as evaluated (coefficients up to ~1e6 at 20 modes lose digits
    # to cancellation) re-diagonalised once more, with well-conditioned coefficients
    f, df, d2f = basis.shapes(x)
    Ks = ei * np.einsum("ak,bk,k->ab", d2f, d2f, w)
    Ms = rho_a * np.einsum("ak,bk,k->ab", f, f, w) + rho_i * np.einsum("ak,bk,k->ab", df, df, w)
    basis.post = eigh(0.5 * (Ks + Ks.T), 0.5 * (Ms + Ms.T))[1]
    phi = basis.shapes(np.r_[x, points])[0]
    k = np.argmax(np.abs(phi), axis=1)
    basis.post = basis.post / phi[np.arange(phi.shape[0]), k][None, :]
    basis.labels = [f"mode_{plane}{i + 1}" for i in range(n_modes)] + \
        [f"iface_{plane}{i + 1}" for i in range(basis.size - n_modes)]
    return basis


class InterfaceBasis:
    """Both planes of a beam's interface basis: y-plane shapes first, then z-plane."""

    def __init__(self, length, planes):
        self.length = length
        self.planes = planes  # {"y": PlaneBasis | None, "z": ...}

    @property
    def size(self) -> int:
        return sum(b.size for b in self.planes.values() if b is not None)

    def axis_shapes(self, x):
        """Phi and Psi (n x 3 x s) of the neutral axis at the positions ``x`` (m, n of them)."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        return _axis_arrays(plane_shapes(self.length, 0, 0, x, self), self.size, x.size)

    def marker(self, x):
        """Position (m), Phi (3 x s) and Psi (3 x s) of the neutral axis at ``x``."""
        Phi, Psi = self.axis_shapes([x])
        return np.array([x, 0.0, 0.0]), Phi[0], Psi[0]


def beam_nodes_interface(length, rho_a, ei_y, ei_z, rho_iy, rho_iz, modes_y, modes_z, attach=(),
                         basis="interface"):
    """:func:`beam_nodes` for an augmented basis (``basis = "interface"``: clamped-free modes;
    ``"craig-bampton"``: fixed-interface modes): the normal modes of each plane plus the
    static force and moment shapes of the tip and of the interior points ``attach`` (m),
    re-diagonalised (:func:`interface_plane`). A plane with no normal modes stays rigid.

    Returns ``(mass, pos, J, Phi, Psi, K, labels, roots, basis)``; ``roots`` holds the
    equivalent ``beta L = (omega^2 rhoA L^4 / EI)^(1/4)`` of each shape, ``basis`` the
    :class:`InterfaceBasis` (for markers).
    """
    points = interface_points(length, attach)
    x, w = quadrature_breaks(length, points)
    n = x.size
    planes = {}
    for plane, count, ei, rho_i in (("y", modes_y, ei_z, rho_iz), ("z", modes_z, ei_y, rho_iy)):
        planes[plane] = interface_plane(length, count, points, rho_a, rho_i, ei, x, w, plane,
                                        kind=NORMAL_MODES[basis]) if count else None
    basis = InterfaceBasis(length, planes)
    s = basis.size
    mass, pos, J = _axis_nodes(x, w, rho_a, rho_iy, rho_iz)
    Phi = np.zeros((n, 3, s))
    Psi = np.zeros((n, 3, s))
    K = np.zeros((s, s))
    labels, roots = [], []
    col = 0
    for plane, ei, rho_i in (("y", ei_z, rho_iz), ("z", ei_y, rho_iy)):
        b = planes[plane]
        if b is None:
            continue
        phi, dphi, d2phi = b.shapes(x)
        cols = slice(col, col + b.size)
        _place(Phi, Psi, plane, cols, phi, dphi)
        Kp = ei * np.einsum("ak,bk,k->ab", d2phi, d2phi, w)
        Mp = rho_a * np.einsum("ak,bk,k->ab", phi, phi, w) + rho_i * np.einsum("ak,bk,k->ab", dphi, dphi, w)
        K[cols, cols] = Kp
        labels += b.labels
        roots += list((np.diag(Kp) / np.diag(Mp) * rho_a * length**4 / ei) ** 0.25)
        col += b.size
    return mass, pos, J, Phi, Psi, K, labels, np.asarray(roots), basis
