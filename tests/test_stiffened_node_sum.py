"""The stiffened beam's mass matrix and inertia forces are the node sums of Kane's equations
(docs/theory.md §1, "Geometric stiffening"), at deflections far beyond small-deformation theory.

Reference, written here from the kinematics alone and nothing of the kernel: each of the beam's
quadrature nodes ``k`` (mass ``m_k``, section rotary inertia ``J_k``) sits at
``r_k = x_k e_x + Phi_k a + u_k e_x`` with the exact foreshortening ``u_k = -1/2 a^T G(x_k) a``;
its velocity is ``J_k [v_O, w, a_dot]`` with ``J_k = [1, -skew(r_k), Phi_k - e_x (G_k a)^T]`` and
its acceleration ``J_k v_dot + gamma_k`` with
``gamma_k = w x (w x r_k) + 2 w x (B_k a_dot) - e_x a_dot^T G_k a_dot``. Then
``M = sum m_k J_k^T J_k`` (plus the rotary inertias) and ``f^w = sum m_k J_k^T gamma_k`` (plus
``w x J_k (w + Psi_k a_dot)``): a sum of squares, positive definite at any deflection.

The kernel keeps the linear terms as the exact node sums and the foreshortening's on 16 Gauss
points (exact for these shapes): measured agreement 3e-14 (5 % tip deflection) and 6e-13 (40 %)
relative; before the third- and fourth-order inertia terms were kept, 1.3e-3 and 1.7 (indefinite).
"""

import numpy as np
import pytest

import flexspace
from flexspace.model import beam as beam_modes
from flexspace.model.invariants import slope_gram_at

L, RHOA, EI, RHOI = 2.0, 8.0, 800.0, 1e-3


def free_beam(modes=2):
    d = {"bodies": [{"name": "arm", "type": "beam", "length": L, "rhoA": RHOA, "EIy": EI, "EIz": 1.5 * EI,
                     "rhoIy": RHOI, "rhoIz": RHOI, "modes_y": modes, "modes_z": modes}],
         "joints": [{"name": "float", "type": "free", "child": "arm"}]}
    return flexspace.robot_from_dict(d)


def skew(r):
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


def node_sums(modes, a, w, ad):
    """M and f^w of the free beam (body frame = world frame) from its nodes, as the docstring."""
    m, pos, J, Phi, Psi, _, _, _, basis = beam_modes.beam_nodes_interface(
        L, RHOA, EI, 1.5 * EI, RHOI, RHOI, modes, modes, ())  # EIy, EIz as free_beam
    s = a.size
    M = np.zeros((6 + s, 6 + s))
    f = np.zeros(6 + s)
    ex = np.array([1.0, 0.0, 0.0])
    for k in range(m.size):
        G = slope_gram_at(lambda xi: basis.axis_shapes(xi)[1], pos[k, 0])
        r = pos[k] + Phi[k] @ a + (-0.5 * a @ G @ a) * ex
        B = Phi[k] - np.outer(ex, G @ a)
        Jk = np.hstack([np.eye(3), -skew(r), B])
        gam = np.cross(w, np.cross(w, r)) + 2 * np.cross(w, B @ ad) - ex * (ad @ G @ ad)
        M += m[k] * Jk.T @ Jk
        f += m[k] * Jk.T @ gam
        # section rotary inertia: angular velocity w + Psi a_dot
        R = np.hstack([np.zeros((3, 3)), np.eye(3), Psi[k]])
        M += R.T @ J[k] @ R
        f[3:6] += np.cross(w, J[k] @ (w + Psi[k] @ ad))
    return M, f


@pytest.mark.parametrize("scale", [0.05, 0.4])
def test_mass_matrix_and_inertia_forces_are_the_node_sums(scale):
    robot = free_beam(2)
    s = robot.nv - 6
    rng = np.random.default_rng(7)
    q = robot.neutral()
    tip = robot.description.tree[0].body.marker("tip", "test").phi
    a = rng.normal(size=s)
    a *= scale * L / np.linalg.norm(tip @ a)  # tip deflection = scale * L
    q[7:] = a
    v = np.r_[rng.normal(size=3), rng.normal(size=3), 5.0 * rng.normal(size=s)]
    M_ref, f_ref = node_sums(2, a, v[3:6], v[6:])
    M = robot.mass_matrix(q)
    f = -(robot.bias_forces(q, v) - robot.bias_forces(q, np.zeros(robot.nv)))
    assert np.abs(M - M_ref).max() <= 1e-11 * np.abs(M_ref).max(), np.abs(M - M_ref).max() / np.abs(M_ref).max()
    assert np.abs(f - f_ref).max() <= 1e-11 * np.abs(f_ref).max(), np.abs(f - f_ref).max() / np.abs(f_ref).max()
    assert np.linalg.eigvalsh(M).min() > 0


def test_mass_matrix_stays_positive_definite_at_any_deflection():
    robot = free_beam(3)
    rng = np.random.default_rng(3)
    for _ in range(100):
        q = robot.neutral()
        q[7:] = rng.uniform(-2.0, 2.0, robot.nq - 7)  # tip deflections up to several lengths
        e = np.linalg.eigvalsh(robot.mass_matrix(q))
        assert e.min() > 1e-9 * e.max()
