"""Linearisation (analysis/linearize.py) against central differences of the nonlinear model, the
system modes, the nonlinear simulation of a small perturbation, and python-control."""

import numpy as np
import pytest

import flexspace
from flexspace.analysis.linearize import linearize
from flexspace.analysis.modes import retract, system_modes, tangent_map


@pytest.fixture(scope="module")
def paper():
    return flexspace.preset("paper")


def moving_state(robot, seed=1):
    """A generic state: bent joints and links, a tilted spinning base, arbitrary speeds and drives."""
    rng = np.random.default_rng(seed)
    q = robot.neutral()
    q[7:] = rng.normal(0.0, 0.3, robot.nq - 7)
    q[3:7] = np.array([0.9, 0.1, -0.2, 0.3]) / np.linalg.norm([0.9, 0.1, -0.2, 0.3])
    v = rng.normal(0.0, 0.5, robot.nv)
    u = robot.joint_actuation() @ rng.normal(0.0, 20.0, len(robot.joints))
    return q, v, u


def central_difference_blocks(robot, q, v, u, h=1e-5):
    """F_q, F_v, F_u by plain central differences of forward_dynamics (the reference)."""
    n = robot.nv
    tm = tangent_map(robot)
    fd = robot.forward_dynamics
    Fq = np.column_stack([(fd(retract(q, tm[k], h), v, u) - fd(retract(q, tm[k], -h), v, u)) / (2 * h)
                          for k in range(n)])
    E = np.eye(n) * h
    Fv = np.column_stack([(fd(q, v + E[k], u) - fd(q, v - E[k], u)) / (2 * h) for k in range(n)])
    Bu = robot.joint_actuation()
    Fu = np.column_stack([(fd(q, v, u + 100 * h * b) - fd(q, v, u - 100 * h * b)) / (200 * h) for b in Bu.T])
    return Fq, Fv, Fu


def rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def test_against_central_differences_at_a_moving_state(paper):
    q, v, u = moving_state(paper)
    lm = linearize(paper, q, v, u)
    n = paper.nv
    Fq, Fv, Fu = central_difference_blocks(paper, q, v, u)
    # the target is 1e-6; measured 2e-9, which is the reference's own error (h = 1e-5)
    assert rel(lm.A[n:, :n], Fq) < 1e-7
    assert rel(lm.A[n:, n:], Fv) < 1e-7
    assert rel(lm.B[n:], Fu) < 1e-7
    np.testing.assert_array_equal(lm.A[:n, n:], np.eye(n))
    # complex step: one complex inverse dynamics per column (the base position's and linear velocity's
    # 3 + 3 are zero, its attitude's 3 and the six rotors' 6 come from symmetries), the operating point and Z
    assert lm.exact and lm.error_estimate == 0.0 and lm.evaluations == 2 * (n - 3) - 3 - 6 + 2


def test_the_complex_step_is_exact_to_round_off(paper):
    """No truncation error: steps of 1e-30 and 1e-8 (O(h^2) = 1e-16 relative) give the same blocks to
    round-off, and at rest F_q is -Z^-1 K with K from exact differences of the (there linear) bias
    forces (analysis/modes.py)."""
    from flexspace.analysis import linearize as lin
    from flexspace.analysis.modes import stiffness_damping

    q, v, u = moving_state(paper, seed=5)
    Bu = paper.joint_actuation()
    Fq, Fv, _, _ = lin._complex_step_blocks(paper, q, v, u, Bu)
    old = lin.COMPLEX_STEP
    try:
        lin.COMPLEX_STEP = 1e-8
        Fq8, Fv8, _, _ = lin._complex_step_blocks(paper, q, v, u, Bu)
    finally:
        lin.COMPLEX_STEP = old
    assert rel(Fq8, Fq) < 1e-13 and rel(Fv8, Fv) < 1e-13
    # the base attitude's columns from the rotation symmetry and the rotors' from their axisymmetry (the six
    # Spong joints' theta-), against their own complex step
    assert [c[:2] for c in lin._coaxial_rotors(paper)] == [(6, 7), (8, 9), (12, 13), (16, 17), (18, 19), (20, 21)]
    Fq_cs, Fv_cs, _, _ = lin._complex_step_blocks(paper, q, v, u, Bu, symmetry=False)
    assert rel(Fq, Fq_cs) < 1e-13 and rel(Fv, Fv_cs) < 1e-13
    n = paper.nv
    q0 = paper.neutral()
    K, C, exact = stiffness_damping(paper, q0)
    Z = paper.mass_matrix(q0)
    lm = linearize(paper)
    assert exact
    assert rel(lm.A[n:, :n], -np.linalg.solve(Z, K)) < 1e-12
    assert rel(lm.A[n:, n:], -np.linalg.solve(Z, C)) < 1e-12


def test_gravity_and_loads_against_central_differences():
    """With gravity and a constant load the dynamics still do not depend on the base position and linear
    velocity (their columns are left out as zero): the whole of F_q and F_v against central differences."""
    import tomllib

    from flexspace.model import preset_path

    data = tomllib.loads(preset_path("paper").read_text())
    data["gravity"] = [0.3, -0.2, -9.81]
    tip = data["bodies"][-1]["name"]
    data["loads"] = [{"body": tip, "at": [0.1, 0.02, 0.0], "force": [1.0, -2.0, 3.0], "torque": [0.5, 0.0, -0.4]}]
    r = flexspace.robot_from_dict(data)
    q, v, u = moving_state(r, seed=7)
    lm = linearize(r, q, v, u)
    n = r.nv
    Fq, Fv, Fu = central_difference_blocks(r, q, v, u)
    assert rel(lm.A[n:, :n], Fq) < 1e-7 and rel(lm.A[n:, n:], Fv) < 1e-7 and rel(lm.B[n:], Fu) < 1e-7
    # the reference agrees: neither position nor linear velocity of the base matters
    assert np.abs(Fq[:, :3]).max() < 1e-7 * np.abs(Fq).max() and np.abs(Fv[:, :3]).max() < 1e-7 * np.abs(Fv).max()


def test_speeds_enter_quadratically(paper):
    """The right side of eq. 97 is a quadratic in v (what the at-rest modes, analysis/modes.py, rely on):
    central differences with steps 1 and 1e-3 agree to round-off."""
    q, v, u = moving_state(paper, seed=3)
    fd = paper.forward_dynamics
    for k in (0, 4, 7, 11, 21):
        e = np.zeros(paper.nv)
        e[k] = 1.0
        big = (fd(q, v + e, u) - fd(q, v - e, u)) / 2
        small = (fd(q, v + 1e-3 * e, u) - fd(q, v - 1e-3 * e, u)) / 2e-3
        assert np.abs(big - small).max() <= 1e-8 * max(np.abs(big).max(), 1.0)


def test_at_rest_it_is_exact_and_its_eigenvalues_are_the_system_modes(paper):
    lm = linearize(paper)
    assert lm.exact and lm.error_estimate == 0.0
    n = paper.nv
    Fq, Fv, Fu = central_difference_blocks(paper, paper.neutral(), np.zeros(n), np.zeros(n))
    assert rel(lm.A[n:, :n], Fq) < 1e-8 and rel(lm.A[n:, n:], Fv) < 1e-8 and rel(lm.B[n:], Fu) < 1e-8
    lam = np.linalg.eigvals(lm.A)
    sm = system_modes(paper, joints="free")  # the linear model leaves the drives free
    flex = np.sort(np.abs(lam[lam.imag > 1e-6]))
    np.testing.assert_allclose(flex, np.sort(sm.damped_omega[sm.flexible]), rtol=1e-8)


def test_a_spinning_body_perturbed_evolves_as_the_linear_model_says():
    """A free rigid body with isotropic inertia spinning at omega0 is a steady state with a constant
    A (zero-g, Z the same in every attitude), so a small perturbation must follow expm(A t) dx:
    checks the kinematic block d(dtheta)/dt = domega + omega0 x dtheta against the nonlinear run."""
    from scipy.linalg import expm
    from scipy.spatial.transform import Rotation

    from flexspace.robot import robot_from_dict

    body = dict(name="sat", type="rigid", mass=10.0, com=[0.0, 0.0, 0.0], inertia=[2.0, 2.0, 2.0])
    robot = robot_from_dict(dict(name="sat", bodies=[body], joints=[dict(name="free", type="free", child="sat")]))
    q = robot.neutral()
    q[3:7] = np.array([0.8, 0.2, -0.3, 0.4]) / np.linalg.norm([0.8, 0.2, -0.3, 0.4])
    v = np.array([0.1, -0.2, 0.05, 0.7, -0.4, 1.1])
    lm = linearize(robot, q, v, outputs=("base_attitude",), inputs=["sat.wx"])
    tm = tangent_map(robot)
    dx = np.array([1e-5, -2e-5, 1e-5, 3e-6, -1e-6, 2e-6, 2e-6, 1e-6, -3e-6, 1e-6, 2e-6, -2e-6])
    q1 = q.copy()
    for k in range(6):
        q1 = retract(q1, tm[k], dx[k])
    T = 2.0
    kw = dict(dt=1e-3, sample_dt=T, friction="off")
    a = flexspace.simulate(robot, T, q0=q, v0=v, **kw)
    b = flexspace.simulate(robot, T, q0=q1, v0=v + dx[6:], **kw)
    qa, qb = a.q[-1], b.q[-1]
    Ra = Rotation.from_quat(np.r_[qa[4:7], qa[3]])
    Rb = Rotation.from_quat(np.r_[qb[4:7], qb[3]])
    d = np.r_[qb[:3] - qa[:3], (Rb * Ra.inv()).as_rotvec(), b.v[-1] - a.v[-1]]
    pred = expm(lm.A * T) @ dx
    assert np.abs(pred[3:6] - dx[3:6] - dx[9:12] * T).max() > 1e-6  # omega0 x dtheta matters here
    np.testing.assert_allclose(d, pred, rtol=0, atol=1e-4 * np.abs(pred).max())  # O(dx^2): measured 3e-6


def test_outputs(paper):
    q, v, u = moving_state(paper, seed=7)
    lm = linearize(paper, q, v, u, outputs=("joint_angles", "base_attitude", "point:link2:tip", "joint4.deflection"))
    n = paper.nv
    assert lm.C.shape == (6 + 3 + 3 + 1, 2 * n) and not lm.D.any()
    assert lm.output_labels[:2] == ["joint1.angle", "joint2.angle"] and lm.output_labels[-1] == "joint4.deflection"
    # the tip's position Jacobian against central differences of its position
    tm = tangent_map(paper)
    h = 1e-6
    J = np.column_stack([(paper.point("link2", "tip", retract(q, tm[k], h))[0]
                          - paper.point("link2", "tip", retract(q, tm[k], -h))[0]) / (2 * h) for k in range(n)])
    assert rel(lm.C[9:12, :n], J) < 1e-8
    # joint angle = motor + deflection coordinate
    j = paper.joints[2]
    assert lm.C[2, j.motor_v] == 1.0 and lm.C[2, j.deflection_v] == 1.0 and lm.C[2].sum() == 2.0


def test_friction_slipping_and_stuck(paper):
    q, v, u = moving_state(paper, seed=9)
    lm = linearize(paper, q, v, u, friction="on")
    assert not lm.locked
    n = paper.nv
    h = 1e-5
    tm = tangent_map(paper)

    def fd(qq, vv, uu):
        return paper.friction_dynamics(qq, vv, uu)["vdot"]

    Fq = np.column_stack([(fd(retract(q, tm[k], h), v, u) - fd(retract(q, tm[k], -h), v, u)) / (2 * h)
                          for k in range(n)])
    assert rel(lm.A[n:, :n], Fq) < 1e-6
    # the friction changes the model: the linearisation differs from the frictionless one
    assert rel(lm.A[n:, n:], linearize(paper, q, v, u).A[n:, n:]) > 1e-3
    # at rest under a small torque every joint sticks: all are locked, their slip coordinates leave
    at_rest = linearize(paper, paper.neutral(), np.zeros(n), paper.joint_actuation() @ np.full(6, 0.01),
                        friction="on")
    assert sorted(at_rest.locked) == sorted(paper.friction_joint_names)
    assert at_rest.A.shape == (2 * (n - len(paper.friction_joint_names)),) * 2
    assert any("locked" in s for s in at_rest.notes)


def test_python_control_and_frequency_response(paper):
    control = pytest.importorskip("control")
    lm = linearize(paper, outputs=("joint_angles",))
    sys = lm.to_control()
    assert sys.nstates == 2 * paper.nv and sys.ninputs == 6 and sys.noutputs == 6
    w = np.array([0.5, 3.0, 20.0])
    G = lm.frequency_response(w)
    for k, wk in enumerate(w):
        np.testing.assert_allclose(G[k], sys(1j * wk), rtol=1e-9)


def test_bad_arguments(paper):
    with pytest.raises(flexspace.ModelError, match="friction must be"):
        linearize(paper, friction="yes")
    with pytest.raises(flexspace.ModelError, match="unknown v labels"):
        linearize(paper, inputs=["nope"])
    with pytest.raises(flexspace.ModelError, match="is not 'joint_angles'"):
        linearize(paper, outputs=("tip",))
    with pytest.raises(flexspace.ModelError, match="step"):
        linearize(paper, step=float("nan"))
    with pytest.raises(flexspace.ModelError, match="v"):
        linearize(paper, v=np.full(paper.nv, np.inf))


def test_swept_sine_through_the_nonlinear_model_is_the_linear_response(paper):
    """A small Hann-windowed chirp (0.1 -> 8 Hz over 8 s, 1e-3 N m on the drives of joints 2 and 4)
    through the nonlinear simulation against the linear model's response (scipy.signal.lsim, the
    same piecewise-linear input): the joint angles and deflections agree to 1e-4 of their peaks
    (measured 4e-8 to 1e-5, the nonlinear terms at this amplitude)."""
    from scipy import signal

    from flexspace.simulation.inputs import table

    lm = linearize(paper, outputs=("joint_angles", "joint4.deflection", "joint2.deflection"))
    T, h = 8.0, 1e-3
    t = np.arange(0.0, T + h / 2, h)
    phase = 2 * np.pi * (0.1 * t + (8.0 - 0.1) * t**2 / (2 * T))
    window = np.sin(np.pi * t / T) ** 2
    drives = np.zeros((t.size, 6))
    drives[:, 3] = 1e-3 * window * np.sin(phase)
    drives[:, 1] = 1e-3 * window * np.cos(phase)
    res = flexspace.simulate(paper, T, inputs=table(t, drives @ paper.joint_actuation().T, "linear"), dt=5e-4,
                             sample_dt=h, friction="off")
    assert res.ok and res.t.size == t.size
    y = np.column_stack([paper.joint_angles(res.q), res.q[:, paper.q_index("joint4.deflection")],
                         res.q[:, paper.q_index("joint2.deflection")]])
    _, y_lin, _ = signal.lsim(signal.StateSpace(lm.A, lm.B, lm.C, lm.D), drives, t)
    for c, name in enumerate(lm.output_labels):
        peak = np.abs(y_lin[:, c]).max()
        if peak > 1e-7:  # joints 1 and 5 are not excited by these drives at this pose
            assert np.abs(y[:, c] - y_lin[:, c]).max() <= 1e-4 * peak, name


def test_cli_linearize(tmp_path):
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-m", "flexspace.app.cli", "linearize", "paper", "--at", "joint3=-45",
                        "--bode", "joint4.drive:joint4.angle", "--fmax", "30", "-o", str(tmp_path)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    z = np.load(tmp_path / "linear_model.npz")
    assert z["A"].shape == (44, 44) and list(z["input_labels"])[3] == "joint4.drive"
    assert (tmp_path / "bode.png").stat().st_size > 0 and "pole pair" in (tmp_path / "linear_model.md").read_text()
    bad = subprocess.run([sys.executable, "-m", "flexspace.app.cli", "linearize", "paper", "--bode", "x:y",
                          "-o", str(tmp_path / "b")], capture_output=True, text=True)
    assert bad.returncode == 2 and "--bode" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1


def test_rotating_cantilever_from_the_linear_model_follows_southwell():
    """About a *moving* state: a cantilever (Kane-Ryan-Banerjee's beam, 1 shape per plane, geometric
    stiffening on) spinning at Omega about z on a hub of 1e9 kg m^2 (so the spin rate is held). The
    eigenvalues of A give the rotating-frame frequencies; Southwell's omega^2 = omega_0^2 + K Omega^2
    with the first mode's Rayleigh coefficient K = 1.19334 flapwise and K - 1 chordwise (what
    tests/test_geometric_stiffening.py measures with the spin held exactly), at Omega <= omega_0 / 2."""
    from flexspace.robot import robot_from_dict

    L, rhoA, EI = 10.0, 1.2, 14000.0
    robot = robot_from_dict({
        "bodies": [{"name": "ground", "type": "rigid", "mass": 1.0, "inertia": [1.0, 1.0, 1.0]},
                   {"name": "hub", "type": "rigid", "mass": 1.0, "inertia": [5e8, 5e8, 1e9]},
                   {"name": "beam", "type": "beam", "length": L, "rhoA": rhoA, "EIy": EI, "EIz": EI,
                    "modes_y": 1, "modes_z": 1, "basis": "cantilever", "geometric_stiffening": True}],
        "joints": [{"name": "fix", "type": "fixed", "child": "ground"},
                   {"name": "spin", "type": "revolute", "parent": "ground", "child": "hub", "axis": [0, 0, 1]},
                   {"name": "weld", "type": "fixed", "parent": "hub", "child": "beam"}]})
    w0 = 1.8751040687 ** 2 * np.sqrt(EI / (rhoA * L**4))
    for Omega in (0.25 * w0, 0.5 * w0):
        v = np.zeros(robot.nv)
        v[robot.v_labels.index("spin")] = Omega
        lm = linearize(robot, v=v)
        assert lm.exact and lm.evaluations == 3 + 3 + 2  # complex step, no free base
        lam = np.linalg.eigvals(lm.A)
        w = np.sort(lam.imag[lam.imag > 1e-6])
        # the chordwise (in the spin plane) mode is the lower one: K - 1 < K
        k_chord, k_flap = (w**2 - w0**2) / Omega**2
        assert k_flap == pytest.approx(1.19334, abs=2e-4), k_flap
        assert k_chord == pytest.approx(0.19334, abs=2e-4), k_chord
