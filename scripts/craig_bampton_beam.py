"""A Craig-Bampton modal body from a small FE beam, written as a flexspace ``.npz`` (modal
body data, docs/model-format.md "Craig-Bampton data").

The FE model is a clamped-free Euler-Bernoulli beam of ``elements`` Hermite cubic elements
per bending plane (consistent mass), assembled here in NumPy. The tip node is the boundary
(interface) node. Its two DOFs per plane (deflection w and slope w') are kept as physical
coordinates (the **constraint modes**: static shapes of a unit tip deflection and a unit
tip slope, the other DOFs free), and ``fixed_modes`` **fixed-interface modes** per plane
(tip clamped) are added. The reduced coordinates per plane are
``[eta_1 .. eta_k, w_tip, w'_tip]``, y plane first, then z plane.

The shapes are exported at 4 Gauss points per element (Hermite interpolation), with node
masses rhoA * weight, so the modal mass that flexspace forms from the nodes,
``sum m Phi^T Phi``, is the FE consistent mass ``T^T M T`` exactly (Gauss with 4 points is
exact for the degree-6 products). Two massless nodes, ``root`` (x = 0) and ``tip``
(x = L), are the attachment points. ``K`` is ``T^T K_FE T`` (block diagonal in the
Craig-Bampton sense: fixed-interface modes and constraint modes are K-orthogonal); the mass
is not diagonal, so give the body no ``damping_ratio`` (it assumes modal K and M) or bring a
``C`` of your own.

    .venv/bin/python scripts/craig_bampton_beam.py [out.npz]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import scipy.linalg as sla


def fe_beam(length, rho_a, ei, elements):
    """Clamped-free FE beam: K, M over the free DOFs [w_1, w'_1, ..., w_n, w'_n] (root removed)."""
    h = length / elements
    ke = ei / h**3 * np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                               [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]])
    me = rho_a * h / 420 * np.array([[156, 22 * h, 54, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                                     [54, 13 * h, 156, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]])
    n = 2 * (elements + 1)
    K, M = np.zeros((n, n)), np.zeros((n, n))
    for e in range(elements):
        s = slice(2 * e, 2 * e + 4)
        K[s, s] += ke
        M[s, s] += me
    return K[2:, 2:], M[2:, 2:]


def craig_bampton(K, M, fixed_modes):
    """T (free DOFs x (k + 2)): fixed-interface modes (tip clamped, mass-normalised) and the
    two constraint modes of the last two DOFs (the tip)."""
    n = K.shape[0]
    i, b = slice(0, n - 2), slice(n - 2, n)
    lam, V = sla.eigh(K[i, i], M[i, i])
    T = np.zeros((n, fixed_modes + 2))
    T[i, :fixed_modes] = V[:, :fixed_modes]
    T[i, fixed_modes:] = -np.linalg.solve(K[i, i], K[i, b])
    T[b, fixed_modes:] = np.eye(2)
    return T


def sample(length, elements, T, order=4):
    """x of the Gauss points, their weights, and w, w' of the reduced shapes there."""
    h = length / elements
    g, wg = np.polynomial.legendre.leggauss(order)
    xi = 0.5 * (g + 1.0)
    # Hermite cubics on [0, 1] and their derivatives (per unit of x)
    N = np.array([1 - 3 * xi**2 + 2 * xi**3, h * (xi - 2 * xi**2 + xi**3), 3 * xi**2 - 2 * xi**3, h * (-xi**2 + xi**3)])
    dN = np.array([-6 * xi + 6 * xi**2, h * (1 - 4 * xi + 3 * xi**2), 6 * xi - 6 * xi**2, h * (-2 * xi + 3 * xi**2)]) / h
    full = np.vstack([np.zeros((2, T.shape[1])), T])  # root DOFs are clamped
    xs, ws, w, dw = [], [], [], []
    for e in range(elements):
        d = full[2 * e:2 * e + 4]
        xs.append(e * h + xi * h)
        ws.append(0.5 * h * wg)
        w.append(N.T @ d)
        dw.append(dN.T @ d)
    return np.concatenate(xs), np.concatenate(ws), np.vstack(w), np.vstack(dw)


def modal_data(length, rho_a, ei_y, ei_z, elements=20, fixed_modes=2):
    """Arrays of a flexspace modal body (see docs/model-format.md): both planes."""
    planes = []
    for ei in (ei_z, ei_y):  # y plane bends with EIz, z plane with EIy
        K, M = fe_beam(length, rho_a, ei, elements)
        T = craig_bampton(K, M, fixed_modes)
        planes.append((T, T.T @ K @ T))
    s1 = fixed_modes + 2
    x, w, _, _ = sample(length, elements, planes[0][0])
    n = x.size + 2  # + root and tip
    pos = np.zeros((n, 3))
    pos[1:-1, 0] = x
    pos[-1, 0] = length
    masses = np.r_[0.0, rho_a * w, 0.0]
    Phi = np.zeros((n, 3, 2 * s1))
    Psi = np.zeros((n, 3, 2 * s1))
    Kr = np.zeros((2 * s1, 2 * s1))
    for k, (T, KT) in enumerate(planes):
        _, _, wv, dwv = sample(length, elements, T)
        cols = slice(k * s1, (k + 1) * s1)
        tip_w, tip_dw = T[-2], T[-1]
        wv, dwv = np.vstack([np.zeros(s1), wv, tip_w]), np.vstack([np.zeros(s1), dwv, tip_dw])
        if k == 0:  # x-y plane: deflection along y, rotation about +z = w'
            Phi[:, 1, cols], Psi[:, 2, cols] = wv, dwv
        else:  # x-z plane: deflection along z, rotation about y = -w'
            Phi[:, 2, cols], Psi[:, 1, cols] = wv, -dwv
        Kr[cols, cols] = 0.5 * (KT + KT.T)
    names = np.array(["root"] + [f"g{k}" for k in range(x.size)] + ["tip"])
    return dict(positions=pos, masses=masses, inertias=np.zeros((n, 3, 3)), Phi=Phi, Psi=Psi, K=Kr,
                node_names=names)


def write_npz(path, length, rho_a, ei_y, ei_z, elements=20, fixed_modes=2):
    data = modal_data(length, rho_a, ei_y, ei_z, elements, fixed_modes)
    np.savez(path, **data)
    return data


EXAMPLE_TOML = """\
# a Craig-Bampton beam (this script's .npz) clamped to the ground with a payload at its tip
[[bodies]]
name = "base"
type = "rigid"
mass = 10.0
inertia = [1.0, 1.0, 1.0]

[[bodies]]
name = "beam"
type = "modal"
data = "cb_beam.npz"

[[bodies]]
name = "payload"
type = "rigid"
mass = 16.0
inertia = [3.2, 3.2, 3.2]

[[joints]]
name = "ground"
type = "fixed"
child = "base"

[[joints]]
name = "clamp"
type = "fixed"
parent = "base"
child = "beam"

[[joints]]
name = "grip"
type = "fixed"
parent = "beam"
child = "payload"
at = "tip"          # the boundary node of the reduction
"""


if __name__ == "__main__":
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/cb_beam.npz")
    out.parent.mkdir(parents=True, exist_ok=True)
    data = write_npz(out, 2.0, 8.0, 5000.0, 8000.0)
    (out.parent / "cb_beam.toml").write_text(EXAMPLE_TOML.replace("cb_beam.npz", out.name))
    print(f"wrote {out} ({data['masses'].size} nodes, {data['K'].shape[0]} coordinates) and {out.parent / 'cb_beam.toml'}")
