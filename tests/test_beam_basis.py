"""Beam bases (``basis = "interface" | "craig-bampton" | "cantilever"``, docs/flexible-links.md) against
references independent of flexspace:

1. statics: cantilever formulas for a tip force and moment, and for a point load at an
   interior attachment point (w = F a^2 (3x - a) / 6EI beyond it);
2. Rayleigh-Ritz: interface frequencies bound the Euler-Bernoulli cantilever frequencies
   (textbook roots of 1 + cos cosh = 0) from above;
3. a cantilever with a tip mass and rotary inertia: the transcendental frequency equation
   (derived below, checked by its limits), interface vs cantilever basis at 1 mode;
4. modal damping on the re-diagonalised shapes: every damped eigenvalue has ratio zeta;
5. ``basis = "cantilever"`` is the previous behaviour, bit for bit;
6. a Craig-Bampton reduction of an FE beam (scripts/craig_bampton_beam.py) loaded as a
   modal body, with a tip mass, against the same frequency equation;
7. ``basis = "craig-bampton"``: its fixed-interface modes against the textbook clamped-clamped
   roots of cos cosh = 1, its statics, Ritz bounds and the tip-mass equation.

Every tolerance is a ceiling; the measured value is stated next to it.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import brentq

import flexspace
from flexspace.model import beam as beam_modes
from flexspace.model import description_from_dict

# Textbook roots of 1 + cos(bL) cosh(bL) = 0 (clamped-free), independent of flexspace.
BETA_L = np.array([1.8751040687, 4.6940911330, 7.8547574382, 10.9955407349, 14.1371683910, 17.2787595320,
                   20.4203522456, 23.5619449020])
L, RHOA, EIY, EIZ = 2.0, 8.0, 5000.0, 8000.0


def clamped(basis="interface", my=1, mz=1, tip=None, interior=None, loads=(), rhoI=0.0, zeta=0.0):
    """A beam clamped to the ground (through a fixed base), optionally with a rigid body
    welded at its tip (``tip = (m_t, J_t)``) and a small body welded at an interior point."""
    bodies = [{"name": "base", "type": "rigid", "mass": 10.0, "inertia": [1, 1, 1]},
              {"name": "beam", "type": "beam", "length": L, "rhoA": RHOA, "EIy": EIY, "EIz": EIZ,
               "rhoIy": rhoI, "rhoIz": rhoI, "modes_y": my, "modes_z": mz, "damping_ratio": zeta,
               "basis": basis, "geometric_stiffening": False}]  # the bases compared in linear theory
    joints = [{"name": "ground", "type": "fixed", "child": "base"},
              {"name": "clamp", "type": "fixed", "parent": "base", "child": "beam"}]
    if tip is not None:
        m_t, J_t = tip
        bodies.append({"name": "payload", "type": "rigid", "mass": m_t, "inertia": [J_t, J_t, J_t]})
        joints.append({"name": "grip", "type": "fixed", "parent": "beam", "child": "payload", "at": "tip"})
    if interior is not None:
        bodies.append({"name": "clip", "type": "rigid", "mass": 1e-3, "inertia": [1e-6, 1e-6, 1e-6]})
        joints.append({"name": "clipj", "type": "fixed", "parent": "beam", "child": "clip", "at": [interior, 0, 0]})
    return flexspace.robot_from_dict({"bodies": bodies, "joints": joints, "loads": list(loads)})


def stiffness_from_bias(robot, delta=1e-3):
    """K = -d(bias_forces)/dq at the neutral pose and rest (every coordinate is modal)."""
    q0, v0 = robot.neutral(), np.zeros(robot.nv)
    K = np.empty((robot.nv, robot.nv))
    for k in range(robot.nv):
        dq = np.zeros(robot.nq)
        dq[k] = delta
        K[:, k] = -(robot.bias_forces(q0 + dq, v0) - robot.bias_forces(q0 - dq, v0)) / (2 * delta)
    return K


def damping_from_bias(robot, delta=1e-3):
    q0, v0 = robot.neutral(), np.zeros(robot.nv)
    C = np.empty((robot.nv, robot.nv))
    for k in range(robot.nv):
        dv = np.zeros(robot.nv)
        dv[k] = delta
        C[:, k] = -(robot.bias_forces(q0, v0 + dv) - robot.bias_forces(q0, v0 - dv)) / (2 * delta)
    return C


def plane(robot, p):
    return [i for i, lab in enumerate(robot.v_labels) if lab.startswith(f"beam.mode_{p}") or
            lab.startswith(f"beam.iface_{p}")]


def omegas(robot, idx):
    M = robot.mass_matrix(robot.neutral())
    K = stiffness_from_bias(robot)
    return np.sqrt(sla.eigh(K[np.ix_(idx, idx)], M[np.ix_(idx, idx)], eigvals_only=True))


# ---------------------------------------------------------------------------- 1. statics
def static_solution(robot):
    K = stiffness_from_bias(robot)
    f = robot.bias_forces(robot.neutral(), np.zeros(robot.nv))  # the loads' generalized forces at a = 0
    a = np.linalg.solve(K, f)
    # equilibrium: the bias forces vanish there (measured ~1e-13 of the load)
    assert np.abs(robot.bias_forces(a, np.zeros(robot.nv))).max() <= 1e-9 * np.abs(f).max()
    return a


def test_interface_basis_reproduces_tip_force_and_moment_statics():
    """w(L) = F L^3/3EI + M L^2/2EI and w'(L) = F L^2/2EI + M L/EI, both planes, 1 mode each.

    Measured relative error ~2e-16 (cantilever basis, pure tip moment: slope 39 % off with
    1 mode, 5.1 % with 8, 2.0 % with 20 -- the 1/N convergence; pure tip force: w(L) 2.9 %,
    8e-5, 5e-6)."""
    Fy, Fz, Mz, My = 30.0, -20.0, 15.0, 25.0  # N, N m (moment about +z bends toward +y)
    loads = [{"body": "beam", "at": "tip", "force": [0.0, Fy, Fz], "torque": [0.0, My, Mz]}]
    # x-y plane (EIz): w = Fy L^3/3EIz + Mz L^2/2EIz; x-z plane (EIy): the moment about +y
    # bends toward -z, so w_z = Fz L^3/3EIy - My L^2/2EIy and the rotation about y is -w_z'
    wy = Fy * L**3 / (3 * EIZ) + Mz * L**2 / (2 * EIZ)
    sy = Fy * L**2 / (2 * EIZ) + Mz * L / EIZ
    wz = Fz * L**3 / (3 * EIY) - My * L**2 / (2 * EIY)
    sz = Fz * L**2 / (2 * EIY) - My * L / EIY
    errs = {}
    for basis, n in (("interface", 1), ("craig-bampton", 1), ("cantilever", 1), ("cantilever", 8)):
        robot = clamped(basis, n, n, loads=loads)
        a = static_solution(robot)
        mk = robot.description.bodies["beam"].marker("tip", "test")
        d, rot = mk.phi @ a, mk.psi @ a
        assert d[0] == 0.0
        errs[basis, n] = np.abs([d[1] / wy - 1, d[2] / wz - 1, rot[2] / sy - 1, -rot[1] / sz - 1])
        # the kinematics agree with the marker: robot.point moves the tip by Phi a
        tip = robot.point("beam", "tip", a)[0]
        assert np.allclose(tip - [L, 0, 0], d, rtol=0, atol=1e-14)
    print("tip statics rel. errors:", {k: v.max() for k, v in errs.items()})
    assert errs["interface", 1].max() <= 1e-10  # measured ~1e-15
    assert errs["craig-bampton", 1].max() <= 1e-10  # the same static shapes: measured ~1e-15
    assert errs["cantilever", 1].max() > 1e-2  # the cantilever basis is visibly off (26 % here)


def test_interface_basis_reproduces_interior_point_load():
    """Point load F at an interior attachment x = a (a welded clip there): exact piecewise cubic
    w = F x^2 (3a - x)/6EI (x <= a), F a^2 (3x - a)/6EI (x >= a), checked along the span.
    Measured max 1.8e-15 relative to w(L); the basis has 1 mode + 4 interface shapes per plane."""
    a_pt, F = 0.7, 40.0
    loads = [{"body": "beam", "at": [a_pt, 0, 0], "force": [0.0, F, -F]}]

    def w(x, EI):
        return F * (x * x * (3 * a_pt - x) if x <= a_pt else a_pt**2 * (3 * x - a_pt)) / (6 * EI)

    for basis in ("interface", "craig-bampton"):
        robot = clamped(basis, 1, 1, interior=a_pt, loads=loads)
        assert len(plane(robot, "y")) == 1 + 4 and len(plane(robot, "z")) == 1 + 4
        a = static_solution(robot)
        worst = 0.0
        for x in (0.2, 0.5, a_pt, 1.1, 1.6, L):
            d = robot.point("beam", [x, 0, 0], a)[0] - [x, 0, 0]
            worst = max(worst, abs(d[1] - w(x, EIZ)) / w(L, EIZ), abs(d[2] + w(x, EIY)) / w(L, EIY))
        print(basis, "interior load: max error / w(L) =", worst)
        assert worst <= 1e-10
    # without the attachment the load point is no interface. The tip deflection is still exact
    # (Maxwell-Betti: it is the work of the load on the tip-force shape, which is in the basis),
    # but the deflection under the load is not (measured 9.4 % low with 1 mode)
    robot2 = clamped("interface", 1, 1, loads=loads)
    a2 = static_solution(robot2)
    d_tip = robot2.point("beam", "tip", a2)[0] - [L, 0, 0]
    d_pt = robot2.point("beam", [a_pt, 0, 0], a2)[0] - [a_pt, 0, 0]
    assert abs(d_tip[1] / w(L, EIZ) - 1) <= 1e-10
    assert abs(d_pt[1] / w(a_pt, EIZ) - 1) > 1e-2


# ---------------------------------------------------------------------------- 2. Ritz bounds
@pytest.mark.parametrize("n", [1, 2, 4])
def test_interface_frequencies_bound_euler_bernoulli_from_above(n):
    """n normal modes + 2 tip shapes per plane: n + 2 Ritz frequencies, each >= the exact one
    of the same rank (Rayleigh-Ritz). The first n are the normal modes (measured 1e-11 off
    the roots); the two interface frequencies lie above (measured for n = 1: +0.77 % and
    +14 % over omega_2, omega_3)."""
    robot = clamped("interface", n, n)
    for p, EI in (("y", EIZ), ("z", EIY)):
        idx = plane(robot, p)
        assert len(idx) == n + 2
        w = omegas(robot, idx)
        ref = BETA_L[: n + 2] ** 2 * np.sqrt(EI / (RHOA * L**4))
        rel = w / ref - 1
        print(f"n={n} plane {p}: rel. excess", rel)
        assert np.all(rel >= -1e-9)  # upper bounds (quadrature round-off 1e-11)
        assert np.abs(rel[:n]).max() <= 1e-8  # the normal modes are in the subspace: exact
        # the first frequency is within 1e-8 (measured 1.3e-11)
        assert abs(rel[0]) <= 1e-8
    # the built-in frequencies (robot.description) are the same quasi-mode frequencies
    fb = robot.description.bodies["beam"].frequencies
    assert np.allclose(np.sort(fb[: n + 2]), omegas(robot, plane(robot, "y")), rtol=1e-8)


# ---------------------------------------------------------------------------- 3. tip mass
def tip_mass_equation(lam, mu, eta):
    """Cantilever with a tip mass m_t and rotary inertia J_t at x = L; lam = beta L,
    mu = m_t/(rhoA L), eta = J_t/(rhoA L^3). From W = A(cosh - cos) + B(sinh - sin) and the
    natural boundary conditions of the Lagrangian with (1/2) m_t w_t(L)^2 + (1/2) J_t w_t'(L)^2:
    EI W''(L) = omega^2 J_t W'(L), EI W'''(L) = -omega^2 m_t W(L); the 2 x 2 determinant / (2 lam^5):

        1 + cos cosh + lam mu (cos sinh - sin cosh) - lam^3 eta (sin cosh + cos sinh)
          + lam^4 mu eta (1 - cos cosh) = 0

    (the tip-mass form is Blevins' "Formulas for natural frequency and mode shape", cantilever
    with end mass; limits: mu, eta -> 0 clamped-free, eta -> inf clamped-sliding
    tan + tanh = 0, mu -> inf clamped-pinned tan = tanh, both clamped-clamped)."""
    c, s, ch, sh = np.cos(lam), np.sin(lam), np.cosh(lam), np.sinh(lam)
    return 1 + c * ch + lam * mu * (c * sh - s * ch) - lam**3 * eta * (s * ch + c * sh) + lam**4 * mu * eta * (1 - c * ch)


def first_root(mu, eta):
    grid = np.linspace(0.05, 5.0, 2000)
    f = tip_mass_equation(grid, mu, eta)
    k = np.nonzero(np.sign(f[:-1]) != np.sign(f[1:]))[0][0]
    return brentq(tip_mass_equation, grid[k], grid[k + 1], args=(mu, eta), xtol=1e-14)


def test_tip_mass_equation_limits():
    assert first_root(0.0, 0.0) == pytest.approx(BETA_L[0], abs=1e-9)
    assert first_root(0.0, 1e8) == pytest.approx(2.3650203724, abs=1e-6)  # clamped-sliding
    assert first_root(1e8, 0.0) == pytest.approx(3.9266023120, abs=1e-6)  # clamped-pinned
    assert first_root(1e8, 1e8) == pytest.approx(4.7300407449, abs=1e-6)  # clamped-clamped


@pytest.mark.parametrize("m_t, J_t", [(16.0, 1e-6), (16.0, 3.2), (4.0, 0.5)])
def test_tip_mass_first_frequency(m_t, J_t):
    """First frequency of a cantilever carrying a rigid body at its tip, 1 normal mode per
    plane, against the frequency equation. Measured relative excess for (m_t, J_t) =
    (16, ~0), (16, 3.2), (4, 0.5) kg, kg m^2 (mu = 1, 1, 0.25; eta = 0, 0.05, 0.0078):
    interface 1 mode 1.4e-8, 1.8e-8, 4.7e-8 (ceiling 1e-6); cantilever 1 mode 9.7e-3,
    1.7e-2, 5.7e-3, and with 8 modes still 2.6e-5, 3.9e-4, 8.1e-5."""
    out = {}
    for basis, n in (("interface", 1), ("cantilever", 1), ("cantilever", 8)):
        robot = clamped(basis, n, n, tip=(m_t, J_t))
        for p, EI in (("y", EIZ), ("z", EIY)):
            w1 = omegas(robot, plane(robot, p))[0]
            lam = first_root(m_t / (RHOA * L), J_t / (RHOA * L**3))
            ref = lam**2 * np.sqrt(EI / (RHOA * L**4))
            out[basis, n, p] = w1 / ref - 1
    print(f"tip mass {m_t} kg, {J_t} kg m^2:", {k: float(f"{v:.2e}") for k, v in out.items()})
    for p in "yz":
        assert -1e-9 <= out["interface", 1, p] <= 1e-6
        assert out["cantilever", 1, p] >= 0.0
        assert out["cantilever", 1, p] > 100 * out["interface", 1, p]


# ---------------------------------------------------------------------------- 4. damping
def test_modal_damping_holds_on_interface_shapes():
    """K and M diagonal after re-diagonalisation (measured off-diagonal <= 1e-15 of the
    diagonal, K by finite differences of the bias forces 1e-12), so C = diag(2 zeta omega m)
    gives every damped eigenvalue of the linearised system the ratio zeta (measured |error|
    1e-13); also with rotary inertia (rhoI > 0, where the first shapes are no longer the
    Euler-Bernoulli modes) and an interior attachment."""
    zeta = 0.02
    for robot in (clamped("interface", 3, 2, zeta=zeta), clamped("interface", 2, 2, zeta=zeta, rhoI=0.05),
                  clamped("interface", 2, 2, zeta=zeta, rhoI=0.05, interior=1.3),
                  clamped("craig-bampton", 3, 2, zeta=zeta, rhoI=0.05),
                  clamped("craig-bampton", 2, 2, zeta=zeta, interior=1.3)):
        body = robot.description.bodies["beam"]
        K, Me, C = body.K, body.inv.Me, body.C
        for A in (K, Me, C):
            d = np.sqrt(np.abs(np.outer(np.diag(A), np.diag(A))))
            assert (np.abs(A - np.diag(np.diag(A))) / d).max() <= 1e-12
        if len(robot.description.bodies) > 2:
            continue  # the clip's mass couples the shapes in the system: diagonality checked above
        idx = plane(robot, "y") + plane(robot, "z")
        M = robot.mass_matrix(robot.neutral())[np.ix_(idx, idx)]
        Kf = stiffness_from_bias(robot)[np.ix_(idx, idx)]
        Cf = damping_from_bias(robot)[np.ix_(idx, idx)]
        n = len(idx)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M, Kf), -np.linalg.solve(M, Cf)]])
        s = np.linalg.eigvals(A)
        ratios = -s.real / np.abs(s)
        print("damping ratios:", np.unique(ratios.round(12)))
        assert np.abs(ratios - zeta).max() <= 1e-8


# ---------------------------------------------------------------------------- 5. cantilever
def test_cantilever_basis_is_the_previous_behaviour():
    robot = clamped("cantilever", 3, 2, tip=(2.0, 0.1))
    body = robot.description.bodies["beam"]
    m, pos, J, Phi, Psi, K, labels, roots = beam_modes.beam_nodes(L, RHOA, EIY, EIZ, 0.0, 0.0, 3, 2)
    assert np.array_equal(body.K, K) and body.mode_labels == labels and np.array_equal(body.mode_roots, roots)
    assert body.shapes is None
    mk = body.marker("tip", "test")
    _, Phi_t, Psi_t = beam_modes.beam_marker(L, 3, 2, L)
    assert np.array_equal(mk.phi, Phi_t) and np.array_equal(mk.psi, Psi_t)
    assert [lab for lab in robot.v_labels if lab.startswith("beam.")] == [
        "beam.mode_y1", "beam.mode_y2", "beam.mode_y3", "beam.mode_z1", "beam.mode_z2"]
    # the default is the interface basis: the same normal-mode labels plus the interface shapes
    d = clamped("interface", 3, 2)
    assert [lab for lab in d.v_labels if lab.startswith("beam.")] == [
        "beam.mode_y1", "beam.mode_y2", "beam.mode_y3", "beam.iface_y1", "beam.iface_y2",
        "beam.mode_z1", "beam.mode_z2", "beam.iface_z1", "beam.iface_z2"]
    spec = flexspace.robot_from_dict({"bodies": [{"name": "b", "type": "beam", "length": 1.0, "rhoA": 1.0,
                                                  "EIy": 1.0, "EIz": 1.0}],
                                      "joints": [{"name": "g", "type": "fixed", "child": "b"}]}).description.spec
    assert spec.bodies[0].basis == "interface"
    # the paper preset keeps the paper's cantilever modes, explicitly
    paper = flexspace.preset("paper")
    assert [b.basis for b in paper.description.spec.bodies if b.type == "beam"] == ["cantilever", "cantilever"]
    assert paper.nv == 22


def test_no_modes_is_rigid_in_either_basis():
    """modes_y = modes_z = 0 keeps a beam rigid (no interface shapes either), as the rigid
    references (crosscheck, rigid-limit tests) rely on."""
    body = {"name": "beam", "type": "beam", "length": L, "rhoA": RHOA, "EIy": EIY, "EIz": EIZ, "modes_y": 0,
            "modes_z": 0}
    d = {"bodies": [body, {"name": "tipb", "type": "rigid", "mass": 1.0, "inertia": [0.1, 0.1, 0.1]}],
         "joints": [{"name": "hub", "type": "revolute", "child": "beam", "axis": [0, 0, 1]},
                    {"name": "grip", "type": "fixed", "parent": "beam", "child": "tipb", "at": "tip"}]}
    assert description_from_dict(d).v_labels == ["hub"]
    body["modes_z"] = 1
    assert description_from_dict(d).v_labels == ["hub", "beam.mode_z1", "beam.iface_z1", "beam.iface_z2"]


def test_interface_shapes_normalisation_and_duplicates():
    """Shapes are scaled to max |phi| = 1, positive there; the normal-mode quasi-modes keep
    phi(L) = 1. A joint at the tip and one at 'root' add no shapes; two children at one
    interior point add one pair."""
    basis = beam_modes.beam_nodes_interface(L, RHOA, EIY, EIZ, 0.0, 0.0, 3, 1, attach=(L, 0.0, 0.9, 0.9))[-1]
    b = basis.planes["y"]
    assert list(b.points) == [0.9, L] and b.size == 3 + 4
    xs = np.linspace(0, L, 2001)
    phi = b.shapes(np.r_[xs, 0.9])[0]
    assert np.allclose(np.abs(phi).max(axis=1), 1.0, atol=1e-12)
    assert np.allclose(b.shapes(np.array([L]))[0][:3, 0], 1.0, atol=1e-9)


# ---------------------------------------------------------------------------- 6. Craig-Bampton
def _load_script():
    path = Path(__file__).resolve().parents[1] / "scripts" / "craig_bampton_beam.py"
    spec = importlib.util.spec_from_file_location("craig_bampton_beam", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_craig_bampton_modal_body_with_tip_mass(tmp_path):
    """A 20-element Hermite FE cantilever reduced by Craig-Bampton (tip = boundary node:
    2 fixed-interface modes + 2 constraint modes per plane), loaded as a modal body with a
    rigid payload welded at its 'tip' node: the first frequency against the tip-mass
    equation (measured 2.3e-6 and 1.9e-6 for (m_t, J_t) = (16, ~0), (16, 3.2); the FE
    discretisation error; ceiling 1e-4)."""
    cb = _load_script()
    cb.write_npz(tmp_path / "cb_beam.npz", L, RHOA, EIY, EIZ, elements=20, fixed_modes=2)
    for m_t, J_t in ((16.0, 0.0), (16.0, 3.2)):
        d = {"bodies": [{"name": "base", "type": "rigid", "mass": 10.0, "inertia": [1, 1, 1]},
                        {"name": "beam", "type": "modal", "data": "cb_beam.npz"},
                        {"name": "payload", "type": "rigid", "mass": m_t, "inertia": [J_t + 1e-3] * 3}],
             "joints": [{"name": "ground", "type": "fixed", "child": "base"},
                        {"name": "clamp", "type": "fixed", "parent": "base", "child": "beam"},
                        {"name": "grip", "type": "fixed", "parent": "beam", "child": "payload", "at": "tip"}]}
        robot = flexspace.robot_from_dict(d, "cb.toml", base_dir=tmp_path)
        assert robot.nv == 8
        M = robot.mass_matrix(robot.neutral())
        K = stiffness_from_bias(robot)
        w = np.sqrt(sla.eigh(K, M, eigvals_only=True))
        errs = []
        for EI in (EIZ, EIY):
            lam = first_root(m_t / (RHOA * L), (J_t + 1e-3) / (RHOA * L**3))
            ref = lam**2 * np.sqrt(EI / (RHOA * L**4))
            errs.append(np.abs(w / ref - 1).min())
        print(f"Craig-Bampton, tip {m_t} kg {J_t} kg m^2: rel. errors", errs)
        assert max(errs) <= 1e-4


# ---------------------------------------------------------------------------- 7. craig-bampton
# Textbook roots of cos(bL) cosh(bL) = 1 (clamped-clamped), independent of flexspace.
BETA_CC = np.array([4.7300407449, 7.8532046241, 10.9956078380, 14.1371654913, 17.2787596574])


def test_fixed_interface_modes_are_the_clamped_clamped_modes():
    """Craig-Bampton's fixed-interface modes: the beam clamped at its root and at every
    interface point. With the tip only, the clamped-clamped modes: roots against the textbook
    values (measured 4e-11), phi = phi' = 0 at both ends, and the Rayleigh quotient
    EI int phi''^2 / rhoA int phi^2 (Gauss, 64 x 16 points) against (beta L)^4 EI / (rhoA L^4)
    (measured 3e-14 up to mode 5). With an interior point at 0.7 m the spans 0.7 m and 1.3 m
    are separate clamped-clamped beams: each mode lives on one span, and the modes come in the
    order of their frequencies (beta_cc / span)^2."""
    assert np.abs(beam_modes.clamped_clamped_roots(5) / BETA_CC - 1).max() <= 1e-9
    x, w = beam_modes.quadrature(L, 64, 16)
    roots, phi, dphi, d2phi = beam_modes.fixed_interface_modes(L, 5, [L], x)
    assert np.allclose(roots, BETA_CC, rtol=1e-9)
    ends = beam_modes.fixed_interface_modes(L, 5, [L], np.array([0.0, L]))
    assert np.abs(ends[1]).max() <= 1e-12 and np.abs(ends[2]).max() * L <= 1e-11
    rq = d2phi**2 @ w / (phi**2 @ w)
    assert np.abs(rq / (BETA_CC**4 / L**4) - 1).max() <= 1e-10
    top = beam_modes.fixed_interface_modes(L, 5, [L], np.linspace(0.0, L, 4097))[1]
    assert np.allclose(np.abs(top).max(axis=1), 1.0, rtol=0, atol=1e-12)  # scaled to max |phi| = 1
    a_pt = 0.7
    xs = np.linspace(0, L, 4001)
    roots, phi, _, _ = beam_modes.fixed_interface_modes(L, 4, [a_pt, L], xs)
    spans = [(0.0, a_pt), (a_pt, L)]
    expect = sorted((BETA_CC[k] / (b - a)) ** 2 for a, b in spans for k in range(4))[:4]
    assert np.allclose((roots / L) ** 2, expect, rtol=1e-9)
    for row in phi:
        on = np.flatnonzero(np.abs(row) > 1e-12)
        assert xs[on].min() >= 0.0 and (xs[on].max() <= a_pt or xs[on].min() >= a_pt)


@pytest.mark.parametrize("n", [1, 2, 4])
def test_craig_bampton_frequencies_bound_euler_bernoulli_from_above(n):
    """Craig-Bampton on the free cantilever: n + 2 Ritz frequencies per plane, each an upper bound
    of the exact one of its rank; unlike the interface basis the clamped-free modes are not in
    the subspace, so the first is not exact: measured +3.5e-4 / +5.8e-5 / +5.4e-6 for n = 1 / 2 / 4
    (ceilings 5e-4 / 1e-4 / 1e-5: the fixed-interface modes converge to the free one)."""
    robot = clamped("craig-bampton", n, n)
    for p, EI in (("y", EIZ), ("z", EIY)):
        idx = plane(robot, p)
        assert len(idx) == n + 2
        rel = omegas(robot, idx) / (BETA_L[: n + 2] ** 2 * np.sqrt(EI / (RHOA * L**4))) - 1
        print(f"n={n} plane {p}: rel. excess", rel)
        assert np.all(rel >= -1e-9)
        assert rel[0] <= {1: 5e-4, 2: 1e-4, 4: 1e-5}[n]


@pytest.mark.parametrize("m_t, J_t", [(16.0, 1e-6), (16.0, 3.2), (4.0, 0.5)])
def test_craig_bampton_tip_mass_first_frequency(m_t, J_t):
    """A tip body on the Craig-Bampton beam, 1 fixed-interface mode per plane, against the
    frequency equation: measured +1.3e-5, +1.1e-5, +8.0e-5 (ceiling 2e-4), about 1000 x the
    interface basis's error (its clamped-free mode lies close to this first mode) and 70-1500 x
    smaller than the cantilever basis's."""
    robot = clamped("craig-bampton", 1, 1, tip=(m_t, J_t))
    lam = first_root(m_t / (RHOA * L), J_t / (RHOA * L**3))
    for p, EI in (("y", EIZ), ("z", EIY)):
        rel = omegas(robot, plane(robot, p))[0] / (lam**2 * np.sqrt(EI / (RHOA * L**4))) - 1
        assert -1e-9 <= rel <= 2e-4, (p, rel)
