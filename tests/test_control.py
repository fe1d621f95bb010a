"""Trajectories and controllers (paper §3): boundary conditions, the computed-torque
continuous limit, friction compensation, zero-order hold, and a realisable controller."""

import copy
import tomllib

import numpy as np
import pytest

import flexspace
from flexspace import control
from flexspace import trajectory
from flexspace.model import preset_path
from flexspace.model.overrides import rigid_links

TARGETS = np.radians([5, 5, 5, 5, 10, 10])  # paper §4.3


@pytest.mark.parametrize("kind", ["quintic", "septic", "cubic", "trapezoidal"])
def test_trajectories_meet_boundary_conditions(kind):
    q0, qe, te = np.array([0.1, -0.2, 0.0]), np.array([1.0, 0.3, -2.0]), 7.0
    tr = trajectory.make(kind, q0, qe, te)
    p0, v0, a0, j0 = tr(0.0)
    pe, ve, ae, je = tr(te)
    assert np.array_equal(p0, q0) and np.allclose(pe, qe, rtol=0, atol=1e-15)
    assert np.all(v0 == 0) and np.allclose(ve, 0, atol=1e-15)
    if kind in ("quintic", "septic"):
        assert np.allclose(a0, 0, atol=1e-15) and np.allclose(ae, 0, atol=1e-15)
    if kind == "septic":
        assert np.allclose(j0, 0, atol=1e-15) and np.allclose(je, 0, atol=1e-15)
    # derivatives are consistent (central differences inside the interval)
    t = np.linspace(0.5, te - 0.5, 7)
    h = 1e-5
    for k in range(3):
        num = (tr(t + h)[k] - tr(t - h)[k]) / (2 * h)
        assert np.allclose(num, tr(t)[k + 1], rtol=1e-6, atol=1e-6)


def test_quintic_coefficients_are_eqs_98_102_not_the_papers_example():
    tr = trajectory.Quintic([0.0], [1.0], 10.0)
    a = tr.coefficients()[:, 0]
    assert np.allclose(a, [0, 0, 0, 0.01, -0.0015, 0.00006])
    paper = lambda t: 0.0003 * t**5 - 0.0075 * t**4 + 0.05 * t**3  # the paper's example
    assert paper(10.0) == pytest.approx(5.0)  # reaches 5 dtheta: the slip we document
    assert tr(10.0)[0][0] == pytest.approx(1.0)


def test_waypoints_pass_through_points_at_rest():
    w = trajectory.Waypoints([[0, 0], [1, 2], [0.5, 1]], [0, 2, 5])
    for t, p in [(0, [0, 0]), (2, [1, 2]), (5, [0.5, 1])]:
        pos, vel, acc, _ = w(float(t))
        assert np.allclose(pos, p) and np.allclose(vel, 0, atol=1e-15) and np.allclose(acc, 0, atol=1e-15)


def rigid_paper():
    d = rigid_links(tomllib.loads(preset_path("paper").read_text()))
    for j in d["joints"]:
        for ax in j.get("axes", [j] if j["type"] == "revolute" else []):
            ax.update(flexible=False, damping=0.0)
            ax.pop("stiffness", None)
            ax.pop("friction", None)
    return flexspace.robot_from_dict(d, "paper, rigid")


def test_paper_controller_continuous_limit_tracks_to_1e_6():
    robot = rigid_paper()
    tr = trajectory.Quintic(np.zeros(6), TARGETS, 10.0)
    dt = 1e-3
    ctl = control.PaperComputedTorque(robot, tr, control_dt=dt)
    res = flexspace.simulate(robot, 10.0, inputs=ctl, dt=dt, sample_dt=0.01, friction="off")
    assert res.ok
    err = np.abs(robot.joint_angles(res.q) - tr(res.t)[0]).max()
    assert err <= 1e-6, err


@pytest.fixture(scope="module")
def paper_robot():
    return flexspace.preset("paper")


def test_friction_compensation_lowers_tracking_error(paper_robot):
    """§4.3: Coulomb friction in all joints, control cycle 0.05 s, the paper's controller on all
    coordinates (with only base and joints controlled the links' modes are destabilised:
    docs/control.md)."""
    tr = trajectory.Quintic(np.zeros(6), TARGETS, 10.0)
    errs = {}
    for comp in (True, False):
        ctl = control.PaperComputedTorque(paper_robot, tr, controlled=("base", "joints", "modes"),
                                          friction_compensation=comp)
        res = flexspace.simulate(paper_robot, 10.0, inputs=ctl, dt=5e-4, sample_dt=0.01)
        assert res.ok
        errs[comp] = control.tracking_metrics(paper_robot, res, tr).max_error.max()
    assert errs[True] * 5 <= errs[False], errs


def test_controller_output_is_piecewise_constant_on_the_control_cycle(paper_robot):
    tr = trajectory.Quintic(np.zeros(6), TARGETS, 2.0)
    ctl = control.PaperComputedTorque(paper_robot, tr, control_dt=0.05, controlled=("base", "joints", "modes"))
    dt = 5e-4
    res = flexspace.simulate(paper_robot, 0.5, inputs=ctl, dt=dt, sample_dt=dt, friction="off")
    cycle = np.floor(res.t / 0.05 + 1e-9).astype(int)
    cycle[1:] = np.floor((res.t[1:] - 1e-9) / 0.05).astype(int)  # the sample that ends a cycle belongs to it
    for c in np.unique(cycle):
        block = res.u[cycle == c]
        assert np.all(block == block[0])
    assert len({tuple(np.round(u, 12)) for u in res.u}) >= 9  # it does change from cycle to cycle
    assert len(ctl.log) == 10


@pytest.mark.parametrize("make_ctl", [lambda r, tr: control.JointPD(r, tr, control_dt=0.005, kp=20.0, kd=2.0),
                                      lambda r, tr: control.PaperComputedTorque(r, tr, control_dt=0.05)])
def test_a_plain_function_is_a_trajectory(paper_robot, make_ctl):
    """Any f(t) -> (q, q_dot, q_ddot) for an array of times drives the controllers (as README says):
    the run equals the one with the trajectory object it evaluates, sample for sample."""
    tr = trajectory.Quintic(np.zeros(6), TARGETS, 1.0)

    def f(t):
        return tr(t)[:3]

    runs = [flexspace.simulate(paper_robot, 0.3, inputs=make_ctl(paper_robot, x), dt=1e-3, sample_dt=0.01,
                               friction="off") for x in (tr, f)]
    assert runs[0].ok and runs[1].ok, (runs[0].message, runs[1].message)
    assert np.array_equal(runs[0].q, runs[1].q) and np.array_equal(runs[0].u, runs[1].u)
    met = control.tracking_metrics(paper_robot, runs[1], f)
    assert np.allclose(met.rms_error, control.tracking_metrics(paper_robot, runs[0], tr).rms_error)
    assert np.all(np.isnan(met.overshoot))  # a function has no goal
    with pytest.raises(flexspace.ModelError, match=r"trajectory: f\(t\)'s q has shape \(1, 3\)"):
        make_ctl(paper_robot, lambda t: (np.zeros((t.size, 3)),) * 3)
    with pytest.raises(flexspace.ModelError, match="must return a tuple"):
        make_ctl(paper_robot, lambda t: np.zeros((t.size, 6)))
    with pytest.raises(flexspace.ModelError, match="not a finite number"):
        make_ctl(paper_robot, lambda t: (np.full((t.size, 6), np.nan),) * 3)


def test_realisable_controller_reaches_targets(paper_robot):
    tr = trajectory.Quintic(np.zeros(6), TARGETS, 10.0)
    ctl = control.RealisableComputedTorque(paper_robot, tr)
    res = flexspace.simulate(paper_robot, 12.0, inputs=ctl, dt=5e-4, sample_dt=0.01)
    assert res.ok
    B = np.zeros(paper_robot.nv)
    B[[j.motor_v for j in paper_robot.joints]] = 1
    assert np.all(res.u[:, B == 0] == 0)  # only the drive torques act; the base floats
    th = paper_robot.joint_angles(res.q[-1])
    assert np.abs(th - TARGETS).max() <= np.radians(0.1)
    defl = np.abs(res.q[-1, [paper_robot.q_index(f"joint{k}.deflection") for k in range(1, 7)]])
    assert defl.max() <= np.radians(0.02)  # decayed
    met = control.tracking_metrics(paper_robot, res, tr)
    assert 0 < met.base_attitude_drift < np.radians(10)  # the base rotates in reaction (reported)


def test_torque_saturation_per_actuator(paper_robot):
    tr = trajectory.Quintic(np.zeros(6), TARGETS, 1.0)
    limits = np.full(paper_robot.nv, np.inf)
    limits[[j.motor_v for j in paper_robot.joints]] = 0.05
    ctl = control.RealisableComputedTorque(paper_robot, tr, limits=limits)
    res = flexspace.simulate(paper_robot, 0.2, inputs=ctl, dt=5e-4, sample_dt=0.01, friction="off")
    drive = res.u[:, [j.motor_v for j in paper_robot.joints]]
    assert np.abs(drive).max() <= 0.05 and np.isclose(np.abs(drive).max(), 0.05)


def _python_sampled(cls):
    """The same controller with ``__call__`` overridden: simulate then samples it from Python
    every cycle instead of running its compiled law (feedback.py)."""
    class Sampled(cls):
        def __call__(self, *args):
            return super().__call__(*args)

    return Sampled


@pytest.fixture(scope="module")
def smooth_friction_robot():
    """The paper robot with the smooth adams law: Coulomb stick-slip would turn round-off
    differences between the two evaluation orders into different stick decisions."""
    d = copy.deepcopy(tomllib.loads(preset_path("paper").read_text()))
    for j in d["joints"]:
        for ax in j.get("axes", [j]):
            if "friction" in ax:
                ax["friction"].update(law="adams", mu_static=0.12, mu_dynamic=0.1)
    return flexspace.robot_from_dict(d, "paper, adams friction")


@pytest.mark.parametrize("case", ["paper", "realisable-wheel", "jointpd", "realisable-lagged"])
def test_compiled_control_loop_equals_python_sampled_controller(smooth_friction_robot, case):
    """The whole controlled loop runs compiled (law, friction compensation, RK4); it must give
    what calling the Python controller each cycle gives, friction compensation included."""
    paper_robot = smooth_friction_robot
    tr = trajectory.Quintic(np.zeros(6), TARGETS, 1.0)
    kw, fmode = {}, "implicit"
    if case == "paper":
        cls, kw = control.PaperComputedTorque, dict(control_dt=0.01, controlled=("base", "joints", "modes"))
    elif case == "jointpd":
        cls, kw = control.JointPD, dict(control_dt=0.002)
    else:
        cls, kw = control.RealisableComputedTorque, dict(reaction_wheel=True, limits=5.0)
        fmode = "lagged" if case.endswith("lagged") else "implicit"
    runs = []
    for c in (cls, _python_sampled(cls)):
        ctl = c(paper_robot, tr, **kw)
        assert (ctl.feedback_law(0.01, 3) is None) == (c is not cls)
        res = flexspace.simulate(paper_robot, 0.3, inputs=ctl, dt=5e-4, sample_dt=0.01, friction=fmode)
        assert res.ok
        runs.append((res, ctl.log))
    (a, log_a), (b, log_b) = runs
    assert len(log_a) == len(log_b) and np.allclose([t for t, _ in log_a], [t for t, _ in log_b], rtol=0, atol=1e-12)
    assert np.abs(a.u - b.u).max() <= 1e-9 * max(1.0, np.abs(b.u).max())
    assert np.abs(a.q - b.q).max() <= 1e-10 and np.abs(a.v - b.v).max() <= 1e-8


def test_the_paper_controller_controls_every_modal_coordinate_of_an_augmented_basis():
    """controlled = [..., "modes"] takes every shape of a beam's basis, the interface shapes (iface_*)
    too. It once took only the labels with '.mode' and left the Craig-Bampton and interface shapes
    uncontrolled: on the paper robot with 3 fixed-interface modes per plane joint 3 was 2.2 deg off
    after 3 s of the §4.3 manoeuvre (tens of degrees by 12 s). Now 0.012 deg (measured), as on the
    paper's own model."""
    from flexspace.io import results, scenario

    data = tomllib.loads(scenario.load_scenario("paper-4.3-tracking").text)
    data["duration"] = 3.0
    data["variants"] = [v for v in data["variants"] if v["name"] == "paper-controller-converged"]
    sc = scenario.scenario_from_dict(data, "paper-4.3 (3 s)", "")
    run = scenario.run_variant(sc, sc.spec.variants[0])
    robot = run.robot
    iface = [k for k, lab in enumerate(robot.v_labels) if ".iface_" in lab]
    assert len(iface) == 8 and set(iface) <= set(control.Groups.of(robot).modes)
    assert len(control.Groups.of(robot).modes) == 20  # 2 links x 2 planes x (3 modes + 2 interface shapes)
    ds = results.to_dataset(run)
    err = np.degrees(np.abs(ds.joint_angle.values - ds.joint_angle_desired.values)).max()
    assert run.result.ok and err <= 0.03, err
