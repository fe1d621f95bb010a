"""Prescribed motion (dynamics/prescribed.py) and the inputs evaluated at every stage
(simulation/inputs.py).

References: the composite mass matrix Z (another algorithm than the articulated solve the
prescribed solve uses) partitioned by hand; the friction loop at the forces found; closed-form
trajectories; SineInput for tables of a sine. The spin-up benchmark in test_geometric_stiffening.py
checks a prescribed hub against a Pinocchio chain.
"""

import numpy as np
import pytest

import flexspace
from flexspace.simulation import inputs as fin
from flexspace.simulation.trajectory import Quintic, RampToRate


@pytest.fixture(scope="module")
def robot():
    return flexspace.preset("paper")


def random_state(robot, rng):
    q = robot.neutral()
    q[7:] = rng.uniform(-0.5, 0.5, robot.nq - 7)
    quat = rng.normal(size=4)
    q[3:7] = quat / np.linalg.norm(quat)
    v = rng.normal(size=robot.nv) * 0.3
    return q, v


def test_prescribed_accelerations_against_the_partitioned_mass_matrix(robot):
    rng = np.random.default_rng(1)
    labels = ["joint2.motor", "joint5.motor", "base.vx"]
    for _ in range(5):
        q, v = random_state(robot, rng)
        u = rng.normal(size=robot.nv) * 20
        acc = dict(zip(labels, rng.normal(size=3)))
        sol = robot.prescribed_dynamics(q, v, u, acc)
        p = [robot.v_labels.index(k) for k in labels]
        f = [k for k in range(robot.nv) if k not in p]
        Z = robot.mass_matrix(q)
        rhs = robot.bias_forces(q, v) + u
        a_p = np.array([acc[k] for k in labels])
        y_f = np.linalg.solve(Z[np.ix_(f, f)], rhs[f] - Z[np.ix_(f, p)] @ a_p)
        lam = Z[np.ix_(p, f)] @ y_f + Z[np.ix_(p, p)] @ a_p - rhs[p]
        scale = np.abs(Z @ sol["vdot"]).max()
        # measured ~1e-13 relative; ceiling 1e-10. The imposed accelerations hold to the round-off of
        # the solve, relative to its largest acceleration (modal ones of ~2e3 here: 4e-13 absolute)
        assert np.abs(sol["vdot"][p] - a_p).max() <= 1e-12 * max(1.0, np.abs(sol["vdot"]).max())
        assert np.abs(sol["vdot"][f] - y_f).max() <= 1e-10 * max(1.0, np.abs(y_f).max())
        assert np.abs(np.array([sol["force"][k] for k in labels]) - lam).max() <= 1e-10 * scale


def test_prescribed_with_friction_is_the_friction_solution_at_those_forces(robot):
    rng = np.random.default_rng(2)
    q, v = random_state(robot, rng)
    u = robot.joint_actuation() @ np.array([100.0, 100.0, 100.0, 1.0, 1.0, 0.1])
    acc = {"base.vy": 0.3, "base.vz": -0.2}
    sol = robot.prescribed_dynamics(q, v, u, acc, friction="implicit")
    u_all = u.copy()
    for k, lam in sol["force"].items():
        u_all[robot.v_labels.index(k)] += lam
    fr = robot.friction_dynamics(q, v, u_all)
    assert fr["converged"]
    assert np.abs(fr["vdot"] - sol["vdot"]).max() <= 1e-9 * np.abs(sol["vdot"]).max()
    for k, a in acc.items():
        assert abs(sol["vdot"][robot.v_labels.index(k)] - a) <= 1e-12


def test_simulated_joint_follows_a_quintic_and_records_its_torque():
    d = {"bodies": [{"name": "base", "type": "rigid", "mass": 1.0, "inertia": [1, 1, 1]},
                    {"name": "arm", "type": "beam", "length": 2.0, "rhoA": 8.0, "EIy": 8000.0, "EIz": 8000.0,
                     "modes_y": 1, "modes_z": 1}],
         "joints": [{"name": "ground", "type": "fixed", "child": "base"},
                    {"name": "hub", "type": "revolute", "parent": "base", "child": "arm", "axis": [0, 0, 1]}]}
    robot = flexspace.robot_from_dict(d)
    tr = Quintic([0.0], [1.0], 2.0)
    res = flexspace.simulate(robot, 3.0, motion={"hub": tr}, dt=1e-3, sample_dt=0.01)
    assert res.ok, res.message
    j = robot.q_labels.index("hub")
    q_ref, qd_ref, qdd_ref, _ = tr(res.t)
    # the quintic is reproduced to round-off by the quintic pieces (measured 1e-15)
    assert np.abs(res.q[:, j] - q_ref[:, 0]).max() <= 1e-12
    assert np.abs(res.v[:, j] - qd_ref[:, 0]).max() <= 1e-12
    # the recorded torque is the one that gives that acceleration at the recorded state
    for r in range(0, res.t.size, 37):
        vdot = robot.forward_dynamics(res.q[r], res.v[r], res.u[r])
        assert abs(vdot[j] - qdd_ref[r, 0]) <= 1e-10 * max(1.0, abs(qdd_ref[r, 0]))
    assert np.abs(res.u[:, j]).max() > 1.0  # it took a torque


def test_ramp_to_rate_is_kanes_profile():
    om, T = 6.0, 15.0
    tr = RampToRate(om, T)
    t = np.linspace(-1, 30, 2000)
    q, qd, qdd, _ = tr(t)
    w = 2 * np.pi / T
    c = np.clip(t, 0, T)
    ref = np.where(t < 0, 0, np.where(t <= T, om / T * (c**2 / 2 + (np.cos(w * c) - 1) / w**2), om * (t - T / 2)))
    assert np.abs(q[:, 0] - ref).max() <= 1e-12 * om * 30
    # rate and acceleration are the derivatives (central differences, measured 1e-7)
    h = 1e-5
    for k, (a, b) in enumerate(((q, qd), (qd, qdd))):
        num = (tr(t + h)[k] - tr(t - h)[k]) / (2 * h)
        inside = (np.abs(t) > 2 * h) & (np.abs(t - T) > 2 * h)
        assert np.abs(num[inside] - b[inside]).max() <= 1e-5 * om


def test_table_inputs_are_evaluated_at_every_stage(robot):
    """A cubic table of a sine torque gives the run of the SineInput itself (RK4 sees the same
    stage values up to the spline's error), where a held input would be first order."""
    B = robot.joint_actuation()
    amp = B @ np.array([50.0, 50.0, 50.0, 1.0, 1.0, 0.1])
    om = 2 * np.pi
    sine = flexspace.simulate(robot, 1.0, inputs=flexspace.SineInput(np.zeros(robot.nv), amp, om), dt=1e-3,
                              sample_dt=0.01, friction="off")
    tt = np.linspace(0, 1.0, 401)
    tab = fin.table(tt, np.sin(om * tt)[:, None] * amp[None, :], "cubic")
    res = flexspace.simulate(robot, 1.0, inputs=tab, dt=1e-3, sample_dt=0.01, friction="off")
    assert res.ok and sine.ok
    err = np.abs(robot.joint_angles(res.q) - robot.joint_angles(sine.q)).max()
    assert err <= 1e-6, err  # measured ~1e-8 rad (spline error of a 2.5 ms table)
    held = fin.table(tt, np.sin(om * tt)[:, None] * amp[None, :], "hold")
    res_h = flexspace.simulate(robot, 1.0, inputs=held, dt=1e-3, sample_dt=0.01, friction="off")
    assert np.abs(robot.joint_angles(res_h.q) - robot.joint_angles(sine.q)).max() > 10 * err


def test_quintic_hermite_is_exact_for_quintics():
    tr = Quintic([0.0, 1.0], [2.0, -1.0], 3.0)
    t = np.linspace(0, 3, 7)
    q, qd, qdd, _ = tr(t)
    tab = fin.quintic_hermite(t, q, qd, qdd)
    tt = np.linspace(0, 3, 301)
    for k in range(3):
        assert np.abs(fin.evaluate(tab, tt, k) - tr(tt)[k]).max() <= 1e-12


def test_motion_errors_name_the_coordinate(robot):
    with pytest.raises(ValueError, match="'nope' is not a coordinate"):
        flexspace.simulate(robot, 0.01, motion={"nope": RampToRate(1.0, 1.0)}, dt=1e-3)
    with pytest.raises(ValueError, match="base angular velocity"):
        flexspace.simulate(robot, 0.01, motion={"base.wz": RampToRate(1.0, 1.0)}, dt=1e-3)
    with pytest.raises(ValueError, match="slip coordinate of a friction joint"):
        slip = robot.v_labels[int(robot.model.fr_v[0])]
        flexspace.simulate(robot, 0.01, motion={slip: RampToRate(1.0, 1.0)}, dt=1e-3)
    # without friction the same coordinate is an ordinary joint: it follows the path
    path = RampToRate(1.0, 0.05)
    res = flexspace.simulate(robot, 0.1, motion={slip: path}, dt=1e-3, sample_dt=0.01, friction="off")
    assert res.ok, res.message
    assert np.abs(res.v[:, robot.v_labels.index(slip)] - path(res.t)[1][:, 0]).max() <= 1e-9
    with pytest.raises(ValueError, match="method='rk4'"):
        flexspace.simulate(robot, 0.01, motion={"joint2.deflection": RampToRate(1.0, 1.0)}, method="DOP853",
                           friction="off")
    with pytest.raises(ValueError, match="times must increase"):
        fin.table([0.0, 1.0, 0.5], np.zeros((3, robot.nv)))


def test_scenario_motion_table_spins_a_hub(tmp_path):
    """[[motion]] in a scenario file: the hub follows Kane's ramp, the result records its torque."""
    robot = tmp_path / "hub.toml"
    robot.write_text('''name = "hub"
[[bodies]]
name = "hub"
type = "rigid"
mass = 1.0
inertia = [1.0, 1.0, 1.0]
[[bodies]]
name = "beam"
type = "beam"
length = 2.0
rhoA = 8.0
EIy = 8000.0
EIz = 8000.0
modes_z = 0
[[joints]]
name = "ground"
type = "fixed"
child = "hub"
[[joints]]
name = "spin"
type = "revolute"
parent = "hub"
child = "beam"
axis = [0.0, 0.0, 1.0]
''')
    sc = tmp_path / "spin.toml"
    sc.write_text('''name = "spin"
robot = "hub.toml"
duration = 1.0
[[motion]]
coordinate = "spin"
type = "ramp"
rate = 2.0
t_ramp = 0.5
[integrator]
dt = 1e-3
sample_dt = 0.01
''')
    run = flexspace.run_scenario(flexspace.load_scenario(sc))[0]
    res = run.result
    assert res.ok, res.message
    j = run.robot.q_labels.index("spin")
    ref = RampToRate(2.0, 0.5)(res.t)[0][:, 0]
    assert np.abs(res.q[:, j] - ref).max() <= 1e-9
    assert np.abs(res.u[:, run.robot.v_labels.index("spin")]).max() > 0.1
    bad = tmp_path / "bad.toml"
    bad.write_text(sc.read_text().replace('coordinate = "spin"', 'coordinate = "spun"'))
    with pytest.raises(flexspace.ModelError, match=r"motion\[0\]\.coordinate: 'spun'"):
        flexspace.run_scenario(flexspace.load_scenario(bad))


def test_table_rates_hold_at_its_ends():
    """At the first and last break the table's own rates hold (a run's first and last stages sit there)."""
    t = np.linspace(0.0, 2.0, 5)
    tab = fin.quintic_hermite(t, 3.0 * t, np.full(5, 3.0), np.zeros(5))
    assert fin.evaluate(tab, [0.0, 2.0], 1)[:, 0] == pytest.approx([3.0, 3.0], abs=1e-12)
    assert fin.evaluate(tab, [-0.1, 2.1], 1)[:, 0] == pytest.approx([0.0, 0.0], abs=0)
    assert fin.evaluate(tab, [2.1], 0)[0, 0] == pytest.approx(6.0, abs=1e-12)
