"""Conservation laws on the free-floating paper robot (flexible links, flexible joints).

Joint torques, joint springs/dampers and modal forces are internal: linear momentum and
angular momentum about the system mass centre stay constant. Energy changes only by
the motor work minus the damping dissipation.
"""

import numpy as np
import pytest
from scipy.integrate import simpson

import flexspace

T_END = 10.0
DT = 1e-4
MOMENTUM_TOL = 1e-9  # of the momentum scale (sum of the bodies' momentum magnitudes)
ENERGY_DRIFT_TOL = 1e-7  # relative, no damping and no torque
ENERGY_BALANCE_TOL = 1e-8  # relative to the kinetic energy scale, with torque and damping


def undamped_paper(**beam):
    """The paper robot with no joint or modal damping (beams updated with ``beam``)."""
    import copy
    import tomllib

    from flexspace.model import preset_path

    data = copy.deepcopy(tomllib.loads(preset_path("paper").read_text()))
    for b in data["bodies"]:
        if b["type"] == "beam":
            b.update(damping_ratio=0.0, **beam)
    for j in data["joints"]:
        for ax in j.get("axes", [j]):
            if "damping" in ax:
                ax["damping"] = 0.0
    return flexspace.robot_from_dict(data, "paper, undamped")


@pytest.fixture(scope="module")
def robot():
    return flexspace.preset("paper")


def _initial_state(robot, rng):
    """A moving start: base drifting and tumbling, joints and modes moving."""
    q = robot.neutral()
    q[robot.q_index("joint2.motor")] = 0.3
    q[robot.q_index("joint3.motor")] = -0.5
    q[robot.q_index("link1.mode_y1")] = 0.02
    v = rng.normal(size=robot.nv) * 0.2
    v[:3] = [0.05, -0.02, 0.01]
    v[3:6] = [0.01, 0.02, -0.015]
    return q, v


def _momentum_scale(robot, res):
    """Sum over bodies of |p_i| and |h_i about the CoM| at the largest sample."""
    sp = sh = 0.0
    for q, v in zip(res.q[::500], res.v[::500]):
        p_i, h_i = robot.body_momenta(q, v)
        sp = max(sp, np.linalg.norm(p_i, axis=1).sum())
        sh = max(sh, np.linalg.norm(h_i, axis=1).sum())
    return sp, sh


@pytest.fixture(scope="module")
def driven_run(robot):
    q0, v0 = _initial_state(robot, np.random.default_rng(3))
    B = robot.joint_actuation()
    amp = B @ np.array([100.0, 100.0, 100.0, 1.0, 1.0, 0.1])
    res = flexspace.simulate(robot, T_END, q0, v0, inputs=flexspace.SineInput(np.zeros(robot.nv), amp, 2 * np.pi),
                             dt=DT, sample_dt=10 * DT, friction="off")
    assert res.ok, res.message
    return res


def test_momentum_conserved_under_internal_forces(robot, driven_run):
    res = driven_run
    P = np.array([np.concatenate(robot.momentum(q, v)) for q, v in zip(res.q, res.v)])
    sp, sh = _momentum_scale(robot, res)
    assert sp > 10 and sh > 10  # the test is not about a robot at rest
    dp = np.abs(P[:, :3] - P[0, :3]).max() / sp
    dh = np.abs(P[:, 3:] - P[0, 3:]).max() / sh
    assert dp <= MOMENTUM_TOL, f"linear momentum drift {dp:.2e} of scale {sp:.3g}"
    assert dh <= MOMENTUM_TOL, f"angular momentum drift {dh:.2e} of scale {sh:.3g}"


def test_energy_balance_with_torque_and_damping(robot, driven_run):
    res = driven_run
    E = np.array([robot.energy(q, v)["total"] for q, v in zip(res.q, res.v)])
    power_in = np.einsum("ij,ij->i", res.u, res.v)
    loss = np.array([robot.dissipation(q, v) for q, v in zip(res.q, res.v)])
    work = simpson(power_in, x=res.t)
    dissipated = simpson(loss, x=res.t)
    scale = max(np.abs(E).max(), abs(work))
    assert dissipated > 1.0  # dampers do work in this run
    err = abs((E[-1] - E[0]) - (work - dissipated)) / scale
    assert err <= ENERGY_BALANCE_TOL, f"energy balance error {err:.2e} (dE={E[-1] - E[0]:.6g}, W={work:.6g}, D={dissipated:.6g})"


def test_energy_conserved_without_damping_or_torque(robot):
    free = undamped_paper()
    q0, v0 = _initial_state(free, np.random.default_rng(4))
    res = flexspace.simulate(free, T_END, q0, v0, dt=DT, sample_dt=100 * DT, friction="off")
    assert res.ok, res.message
    E = np.array([free.energy(q, v)["total"] for q, v in zip(res.q, res.v)])
    assert free.dissipation(q0, v0) == 0.0
    drift = np.abs(E - E[0]).max() / abs(E[0])
    assert drift <= ENERGY_DRIFT_TOL, f"energy drift {drift:.2e}"


def test_mass_matrix_spd_and_inverse_of_forward(robot):
    rng = np.random.default_rng(5)
    for _ in range(50):
        q = robot.neutral()
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
        q[:3] = rng.normal(size=3)
        q[7:] = rng.uniform(-np.pi, np.pi, robot.nq - 7)
        for lab in robot.q_labels:
            if "mode" in lab:
                q[robot.q_index(lab)] = rng.normal() * 0.1
        v = rng.normal(size=robot.nv)
        u = rng.normal(size=robot.nv) * 50
        Z = robot.mass_matrix(q)
        assert np.abs(Z - Z.T).max() <= 1e-12 * np.abs(Z).max()
        assert np.linalg.eigvalsh(Z).min() > 0
        a = robot.forward_dynamics(q, v, u)
        u2 = robot.inverse_dynamics(q, v, a)
        assert np.abs(u2 - u).max() <= 1e-10 * max(1.0, np.abs(u).max())
        # Z y_ddot = z + f_s + u
        assert np.allclose(Z @ a, robot.bias_forces(q, v) + u, rtol=0, atol=1e-9 * np.abs(Z @ a).max())


def test_nodal_rotary_inertia_conserves_energy_and_momentum():
    """Beams with section rotary inertia: the nodes' gyroscopic terms keep both invariants."""
    robot = undamped_paper(rhoIy=0.05, rhoIz=0.08)
    q0, v0 = _initial_state(robot, np.random.default_rng(9))
    res = flexspace.simulate(robot, 2.0, q0, v0, dt=DT, sample_dt=100 * DT, friction="off")
    assert res.ok, res.message
    E = np.array([robot.energy(q, v)["total"] for q, v in zip(res.q, res.v)])
    assert np.abs(E - E[0]).max() / abs(E[0]) <= ENERGY_DRIFT_TOL
    P = np.array([np.concatenate(robot.momentum(q, v)) for q, v in zip(res.q, res.v)])
    sp, sh = _momentum_scale(robot, res)
    assert np.abs(P[:, :3] - P[0, :3]).max() <= MOMENTUM_TOL * sp
    assert np.abs(P[:, 3:] - P[0, 3:]).max() <= MOMENTUM_TOL * sh


def stiffened_paper(damped: bool):
    """The paper robot with geometric stiffening on its beams (the default of new robot files)."""
    import copy
    import tomllib

    from flexspace.model import preset_path

    data = copy.deepcopy(tomllib.loads(preset_path("paper").read_text()))
    for b in data["bodies"]:
        if b["type"] == "beam":
            b["geometric_stiffening"] = True
            if not damped:
                b["damping_ratio"] = 0.0
    if not damped:
        for j in data["joints"]:
            for ax in j.get("axes", [j]):
                if "damping" in ax:
                    ax["damping"] = 0.0
    return flexspace.robot_from_dict(data, "paper, stiffened")


def test_geometric_stiffening_keeps_momentum_and_energy_balance():
    """Stiffening on: the driven, damped run keeps momentum and the energy balance, and the free run
    its energy, to the tolerances of the linear model above."""
    robot = stiffened_paper(damped=True)
    q0, v0 = _initial_state(robot, np.random.default_rng(3))
    q0[robot.q_index("link2.mode_z1")] = 0.05
    amp = robot.joint_actuation() @ np.array([100.0, 100.0, 100.0, 1.0, 1.0, 0.1])
    # sampled at every step: the Simpson rule on the input power at 10 steps was the error here
    # (1.04e-8 of the balance; every step 3.3e-11, at dt / 2 3.0e-12: RK4's convergence)
    res = flexspace.simulate(robot, 4.0, q0, v0, inputs=flexspace.SineInput(np.zeros(robot.nv), amp, 2 * np.pi),
                             dt=DT, sample_dt=DT, friction="off")
    assert res.ok, res.message
    P = np.array([np.concatenate(robot.momentum(q, v)) for q, v in zip(res.q, res.v)])
    sp, sh = _momentum_scale(robot, res)
    assert np.abs(P[:, :3] - P[0, :3]).max() <= MOMENTUM_TOL * sp
    assert np.abs(P[:, 3:] - P[0, 3:]).max() <= MOMENTUM_TOL * sh
    E = np.array([robot.energy(q, v)["total"] for q, v in zip(res.q, res.v)])
    work = simpson(np.einsum("ij,ij->i", res.u, res.v), x=res.t)
    dissipated = simpson(np.array([robot.dissipation(q, v) for q, v in zip(res.q, res.v)]), x=res.t)
    err = abs((E[-1] - E[0]) - (work - dissipated)) / max(np.abs(E).max(), abs(work))
    assert err <= ENERGY_BALANCE_TOL, f"energy balance error {err:.2e}"

    free = stiffened_paper(damped=False)
    res = flexspace.simulate(free, 4.0, q0, v0, dt=DT, sample_dt=100 * DT, friction="off")
    assert res.ok, res.message
    E = np.array([free.energy(q, v)["total"] for q, v in zip(res.q, res.v)])
    assert np.abs(E - E[0]).max() / abs(E[0]) <= ENERGY_DRIFT_TOL


def test_adaptive_solvers_agree_with_rk4_and_report_blow_ups(robot):
    u = robot.joint_actuation() @ np.array([100.0, 100.0, 100.0, 1.0, 1.0, 0.1])
    rk = flexspace.simulate(robot, 0.3, inputs=u, dt=2.5e-4, sample_dt=0.05, friction="off")
    for method in ("DOP853", "Radau", "LSODA"):
        ad = flexspace.simulate(robot, 0.3, inputs=u, method=method, sample_dt=0.05, rtol=1e-10, atol=1e-12,
                                friction="off")
        assert ad.ok and ad.t.size == rk.t.size
        assert np.abs(robot.joint_angles(ad.q) - robot.joint_angles(rk.q)).max() <= 1e-6, method
    with pytest.raises(ValueError, match="adaptive methods run without friction"):
        flexspace.simulate(robot, 0.1, method="DOP853", friction="implicit")
    bad = flexspace.simulate(robot, 1.0, inputs=u * 1e3, method="DOP853", sample_dt=0.01, max_speed=50.0,
                             friction="off")
    assert bad.status == "failed" and "exceeded the blow-up limit at t = " in bad.message
    assert 0 < bad.t_reached < 1.0 and bad.t.size >= 1


def test_bent_sections_keep_energy_and_momentum():
    """The interface basis with two normal modes per plane, stiffened: the child joints' frames twist
    and turn by asin of the slope, and the strain energy has the curvature's quartic term (theory.md §1),
    all exercised by a free run from a bent, moving state (tip deflections of several per cent). The
    section-frame terms in beta must be the exact derivatives of the frame for the energy to stay."""
    robot = undamped_paper(basis="interface", modes_y=2, modes_z=2, geometric_stiffening=True)
    rng = np.random.default_rng(11)
    q0, v0 = _initial_state(robot, rng)
    for lab in robot.q_labels:
        if lab.startswith(("link1.", "link2.")):
            q0[robot.q_index(lab)] = rng.normal() * (0.05 if "mode_" in lab else 0.005)
    # the interface quasi-modes are stiff: over 0.5 s RK4's own energy drift is 4.2e-7 at dt = 2.5e-5 and
    # 1.3e-8 at 1.25e-5, its momentum drift 2.9e-8 / 1.8e-9 / 1.1e-10 at 2.5e-5 / 1.25e-5 / 6.25e-6 (4th
    # and 5th order: the integrator's, not the model's)
    res = flexspace.simulate(robot, 0.3, q0, v0, dt=6.25e-6, sample_dt=0.01, friction="off")
    assert res.ok, res.message
    E = np.array([robot.energy(q, v)["total"] for q, v in zip(res.q, res.v)])
    assert np.abs(E - E[0]).max() / abs(E[0]) <= ENERGY_DRIFT_TOL, np.abs(E - E[0]).max() / abs(E[0])
    P = np.array([np.concatenate(robot.momentum(q, v)) for q, v in zip(res.q, res.v)])
    sp, sh = _momentum_scale(robot, res)
    assert np.abs(P[:, :3] - P[0, :3]).max() <= MOMENTUM_TOL * sp
    assert np.abs(P[:, 3:] - P[0, 3:]).max() <= MOMENTUM_TOL * sh
