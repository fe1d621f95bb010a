"""The stiffened beam's second-order geometry against the inextensible, torsionally rigid axis
(the elastica), defined here independently of flexspace's formulas:

1. The frame of a child joint on the beam is the section frame carried along the deformed axis by
   parallel transport (the rotation that keeps the section normal to the tangent and never twists
   it about the tangent), integrated here step by step from the axis' tangent. flexspace's
   ``exp(psi_p) Rx(tau)`` (docs/theory.md §1, "Section rotation") must agree to fourth order in the
   deflection (error of fourth order); the linear ``exp(Psi a)`` of the paper's model misses the twist
   (error of second order) and the asin of the slope (third).
2. The strain energy ``1/2 int EI theta'^2 dx`` with the section angle ``theta = asin(w')``: flexspace's
   ``K_a`` plus the curvature's quartic term must agree to sixth order (a relative error falling as
   the fourth power of the amplitude), the linear ``1/2 int EI w''^2`` only to fourth.
3. The modal elastic force is the gradient of that energy (bias forces against central differences
   of ``Robot.energy``).
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import flexspace
from flexspace.model.build import beam_slopes

L, RHOA, EIY, EIZ = 2.0, 6.0, 5000.0, 3000.0


def arm(stiffening=True, modes=2, at="tip"):
    """A fixed hub, a beam bending in both planes (unequal EI), a rigid body on a joint at ``at``."""
    d = {"bodies": [{"name": "hub", "type": "rigid", "mass": 1.0, "inertia": [1, 1, 1]},
                    {"name": "beam", "type": "beam", "length": L, "rhoA": RHOA, "EIy": EIY, "EIz": EIZ,
                     "modes_y": modes, "modes_z": modes, "geometric_stiffening": stiffening},
                    {"name": "tip", "type": "rigid", "mass": 2.0, "inertia": [0.1, 0.1, 0.1]}],
         "joints": [{"name": "ground", "type": "fixed", "child": "hub"},
                    {"name": "root", "type": "fixed", "parent": "hub", "child": "beam"},
                    {"name": "wrist", "type": "revolute", "parent": "beam", "child": "tip", "at": at,
                     "axis": [0, 1, 0]}]}
    return flexspace.robot_from_dict(d)


def beam_state(robot, a):
    q = robot.neutral()
    tree = robot.description.tree
    i = next(k for k, t in enumerate(tree) if t.name == "beam")
    q0 = int(robot.model.qstart[i] + robot.model.nj[i])
    q[q0:q0 + a.size] = a
    return q, tree[i].body


def transported_section(body, a, x_end=L, n=8000):
    """The section frame at ``x_end``: the root frame carried along the deformed axis by the minimal
    rotation between successive tangents (trapezoid-free: exact for the sampled tangents)."""
    x = np.linspace(0.0, x_end, n + 1)
    Psi, _ = beam_slopes(body, x)
    wy, wz = Psi[:, 2] @ a, -(Psi[:, 1] @ a)
    T = np.stack([np.sqrt(1.0 - wy**2 - wz**2), wy, wz], axis=1)
    ax = np.cross(T[:-1], T[1:])
    sn = np.linalg.norm(ax, axis=1)
    ang = np.arctan2(sn, np.einsum("ki,ki->k", T[:-1], T[1:]))
    R = np.eye(3)
    for v in (ax / np.where(sn > 0, sn, 1.0)[:, None] * ang[:, None]):
        R = Rotation.from_rotvec(v).as_matrix() @ R
    return R


def direction(robot, rng):
    s = next(t.body.n_modes for t in robot.description.tree if t.name == "beam")
    a = rng.standard_normal(s)
    q, body = beam_state(robot, a)
    psi = body.marker("tip", "test").psi @ a
    return a / np.linalg.norm(psi)  # unit tip slope


@pytest.mark.parametrize("stiffening,order,at", [(True, 4, "tip"), (False, 2, "tip"), (True, 4, [1.3, 0.0, 0.0])])
def test_child_frame_is_the_parallel_transported_section(stiffening, order, at):
    """At the tip and at an interior attachment (an interface point inside the span, where the
    interface shapes' curvature jumps)."""
    robot = arm(stiffening, at=at)
    x_end = L if at == "tip" else at[0]
    a1 = direction(robot, np.random.default_rng(3))
    errs = []
    for slope in (0.025, 0.05, 0.1):
        q, body = beam_state(robot, slope * a1)
        names = [t.name for t in robot.description.tree]
        A_tip = robot.body_poses(q)[1][names.index("tip")]  # (origins, direction cosine matrices)
        R = transported_section(body, slope * a1, x_end)
        errs.append(np.linalg.norm(Rotation.from_matrix(R.T @ A_tip).as_rotvec()))
    rates = np.log2(np.array(errs[1:]) / np.array(errs[:-1]))
    # the error falls as the slope to the power ``order`` (twist omitted: 2; twist and asin kept: 4)
    assert np.all(np.abs(rates - order) < 0.4), (errs, rates)
    if stiffening:
        assert errs[-1] < 1e-5, errs  # at a tip slope of 0.1 rad (the linear model: about 2e-3)


def strain_energy_elastica(body, a, segments=64):
    """1/2 int (EI_z kz^2 + EI_y ky^2) with the curvature of the inextensible axis whose slopes are
    w' (the section angle asin|w'|), planar direction by direction: for the test's planar cases exact.
    Composite 16-point Gauss-Legendre quadrature."""
    g, wg = np.polynomial.legendre.leggauss(16)
    h = L / segments
    x = ((np.arange(segments)[:, None] + 0.5 * (g + 1.0)) * h).ravel()
    wx = np.tile(0.5 * h * wg, segments)
    Psi, dPsi = beam_slopes(body, x)
    wy1, wy2 = Psi[:, 2] @ a, dPsi[:, 2] @ a
    wz1, wz2 = -(Psi[:, 1] @ a), -(dPsi[:, 1] @ a)
    ky = wy2 / np.sqrt(1.0 - wy1**2)
    kz = wz2 / np.sqrt(1.0 - wz1**2)
    return 0.5 * np.sum(wx * (EIZ * ky**2 + EIY * kz**2))


@pytest.mark.parametrize("plane", ["y", "z"])
def test_strain_energy_is_the_elastica_to_sixth_order(plane):
    stiff, lin = arm(True), arm(False)
    rng = np.random.default_rng(5)
    a1 = direction(stiff, rng)
    labels = [lab.split(".")[-1] for lab in stiff.q_labels if lab.startswith("beam.")]
    a1[[not lab.split("_")[1].startswith(plane) for lab in labels]] = 0.0  # one plane: the elastica is exact
    rel = {True: [], False: []}
    for slope in (0.1, 0.2, 0.4):
        for on, robot in ((True, stiff), (False, lin)):
            q, body = beam_state(robot, slope * a1)
            v = np.zeros(robot.nv)
            V = robot.energy(q, v)["modal_elastic"]
            rel[on].append(abs(V / strain_energy_elastica(body, slope * a1) - 1.0))
    for on, order in ((True, 4), (False, 2)):
        rates = np.log2(np.array(rel[on][1:]) / np.array(rel[on][:-1]))
        assert np.all(np.abs(rates - order) < 0.3), (on, rel[on], rates)
    assert rel[True][1] < 0.05 * rel[False][1]  # at a tip slope of 0.2 rad


def test_elastic_force_is_the_gradient_of_the_strain_energy():
    robot = arm(True, modes=3)
    rng = np.random.default_rng(7)
    a = 0.15 * direction(robot, rng)
    q, _ = beam_state(robot, a)
    v = np.zeros(robot.nv)
    idx = [k for k, lab in enumerate(robot.v_labels) if lab.startswith("beam.")]
    qidx = [robot.q_labels.index(robot.v_labels[k]) for k in idx]
    force = -robot.bias_forces(q, v)[idx]  # Z v_dot = bias + u: at rest without gravity bias = -dV/da
    h = 1e-6
    grad = np.empty(len(idx))
    for c, k in enumerate(qidx):
        dq = np.zeros(robot.nq)
        dq[k] = h
        grad[c] = (robot.energy(q + dq, v)["modal_elastic"] - robot.energy(q - dq, v)["modal_elastic"]) / (2 * h)
    assert np.allclose(force, grad, rtol=0, atol=1e-7 * np.abs(grad).max()), np.abs(force - grad).max()
    # and the quartic part is there: it differs from K_a a
    K = robot.model.Ka[next(k for k, t in enumerate(robot.description.tree) if t.name == "beam")]
    s = len(idx)
    assert np.abs(force - K[:s, :s] @ a).max() > 1e-4 * np.abs(grad).max()
