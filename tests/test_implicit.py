"""The compiled generalized-alpha integrator (simulate(method="implicit"); simulation/implicit.py)
against references from outside this code.

1. A single-mode oscillator: a clamped beam with one cantilever mode on a fixed base, linear modal
   body, no damping: ``x_ddot = -omega^2 x`` exactly. (a) Its samples equal the recurrence of
   Chung & Hulbert (1993) in their own form (the alpha-weighted equation of motion on Newmark's
   formulas, eqs. 2-4, with ``a_0`` from the equation of motion), written out here, to 1e-9 of the
   amplitude (1e-14 (1 + (omega h)^2): round-off grows with the h^2 a terms), at omega h = 0.1, 2 and
   1e4 and rho_inf = 0, 0.5, 0.8, 1; (b) at omega h = 1e4 the amplitude factor per step (the largest
   root of the 3-term recurrence the samples obey) is rho_inf (their design law: the spectral
   radius at infinity), to 2.5e-3, and rho_inf = 0 annihilates the mode within 3 steps; (c) at rho_inf = 1 (the trapezoidal
   rule) ``1/2 v^2 + 1/2 omega^2 x^2`` is conserved to 1e-12 and the phase advances by exactly
   ``2 arctan(omega h / 2)`` per step (the trapezoidal rule's phase; Hughes, The Finite Element
   Method, 2000, §9.3), to 1e-12.
2. Second order in dt on the paper robot (frictionless, §4.1 torques, 0.4 s) against RK4 at 1e-4 s.
3. The stiff case: the paper robot with 12 cantilever modes per plane (highest mode 3.2 kHz, a
   joint deflection against the links' roots): RK4 blows up at dt = 2.5e-4 s; the implicit method at
   dt = 1 ms over the 2 s of §4.1, with error control (error_tol = 1e-6), stays within 0.01 deg of
   RK4 at dt = 5e-5 s (tests/data/implicit_refs.npz, scripts/implicit_references.py; RK4 at 1e-4 s
   differs from it by 2.7e-4 deg); without, within 0.05 deg (the start's transient).
4. Friction on: the paper §4.2 run (sine torques, load-dependent Coulomb friction, 2 s) against RK4
   at dt = 5e-5 s (the same file), to 0.15 deg at dt = 5e-4 s (RK4 itself at 5e-4 s: 0.086 deg);
   a smooth law (tanh) keeps the second order, LuGre (bristles by backward Euler) is first order.
6. The scenario file's [integrator] method = "implicit" with rho_inf, against the RK4 scenario run.
5. Bad input: one-line ModelError naming the argument.

Every tolerance is a ceiling; the measured value is stated next to it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import flexspace
from flexspace.errors import ModelError

DATA = Path(__file__).parent / "data" / "implicit_refs.npz"
TORQUES = np.array([100.0, 100.0, 100.0, 1.0, 1.0, 0.1])


def oscillator():
    d = {"gravity": [0.0, 0.0, 0.0],
         "bodies": [{"name": "base", "type": "rigid", "mass": 10.0, "inertia": [1, 1, 1]},
                    {"name": "beam", "type": "beam", "length": 2.0, "rhoA": 8.0, "EIy": 5000.0, "EIz": 8000.0,
                     "modes_y": 1, "modes_z": 0, "damping_ratio": 0.0, "basis": "cantilever",
                     "geometric_stiffening": False}],
         "joints": [{"name": "ground", "type": "fixed", "child": "base"},
                    {"name": "clamp", "type": "fixed", "parent": "base", "child": "beam", "at": [0.5, 0, 0]}]}
    r = flexspace.robot_from_dict(d)
    M = r.mass_matrix(np.zeros(1))[0, 0]
    k = -(r.bias_forces(np.array([1e-3]), np.zeros(1)) - r.bias_forces(np.array([-1e-3]), np.zeros(1)))[0] / 2e-3
    return r, float(np.sqrt(k / M))


@pytest.fixture(scope="module")
def osc():
    return oscillator()


def chung_hulbert_matrix(rho, Omega):
    """The one-step map of Chung & Hulbert (1993) on ``(x, h v, h^2 a)`` for x_ddot = -omega^2 x,
    ``Omega = omega h``: (1 - a_m) a_{n+1} + a_m a_n = -omega^2 ((1 - a_f) x_{n+1} + a_f x_n) with
    Newmark's x_{n+1} = x_n + h v_n + h^2 ((1/2 - beta) a_n + beta a_{n+1}), v_{n+1} = v_n + h ((1 -
    gamma) a_n + gamma a_{n+1}); eq. 25 for a_m, a_f and their gamma, beta."""
    am, af = (2 * rho - 1) / (rho + 1), rho / (rho + 1)
    g = 0.5 - am + af
    b = 0.25 * (1 - am + af) ** 2
    A = np.zeros((3, 3))
    for j in range(3):
        x, hv, h2a = np.eye(3)[j]
        pred = x + hv + (0.5 - b) * h2a
        a1 = -(am * h2a + Omega ** 2 * ((1 - af) * pred + af * x)) / ((1 - am) + (1 - af) * Omega ** 2 * b)
        A[:, j] = [pred + b * a1, hv + (1 - g) * h2a + g * a1, a1]
    return A


def chung_hulbert(omega, h, rho, x0, n):
    """x_n, v_n of the map above from rest at x0, a_0 = -omega^2 x_0 (from the equation of motion)."""
    A = chung_hulbert_matrix(rho, omega * h)
    s = np.array([x0, 0.0, -(omega * h) ** 2 * x0])
    out = [s]
    for _ in range(n):
        s = A @ s
        out.append(s)
    out = np.array(out)
    return out[:, 0], out[:, 1] / h


def run_osc(r, omega, Omega, rho, n, x0=0.01):
    h = Omega / omega
    res = flexspace.simulate(r, n * h, q0=np.array([x0]), dt=h, friction="off", method="implicit", rho_inf=rho,
                             newton_tol=1e-14, max_speed=1e15)
    assert res.ok, res.message
    return res.q[:, 0], res.v[:, 0]


@pytest.mark.parametrize("rho", [0.0, 0.5, 0.8, 1.0])
@pytest.mark.parametrize("Omega", [0.1, 2.0, 1e4])
def test_oscillator_is_chung_hulbert(osc, rho, Omega):
    r, omega = osc
    x, v = run_osc(r, omega, Omega, rho, 40)
    X, V = chung_hulbert(omega, Omega / omega, rho, 0.01, 40)
    # round-off: the h^2 a terms carry Omega^2 x, so the bound grows with Omega^2
    tol = 1e-14 * (1 + Omega ** 2) * 0.01
    assert np.abs(x - X).max() <= tol, np.abs(x - X).max()  # measured: <= 3e-17 m (Omega <= 2), 4e-10 m (1e4)
    assert np.abs(v - V).max() <= tol * omega, np.abs(v - V).max()


@pytest.mark.parametrize("rho", [0.5, 0.8])
def test_high_frequency_amplitude_factor_is_rho_inf(osc, rho):
    """At omega h = 1e4 the sequence obeys a 3-term recurrence whose largest root has |.| = rho_inf."""
    r, omega = osc
    x, v = run_osc(r, omega, 1e4, rho, 24)
    A = np.column_stack([x[2:-1], x[1:-2], x[:-3]])
    c = np.linalg.lstsq(A, x[3:], rcond=None)[0]
    radius = np.abs(np.roots([1.0, -c[0], -c[1], -c[2]])).max()
    # the law rho(Omega -> inf) = rho_inf, less the finite-Omega bias (CH's own radius at 1e4 is
    # 0.50168 / 0.80167, falling as Omega^(-2/3))
    assert abs(radius - rho) <= 2.5e-3, radius  # measured: 1.7e-3
    ch = np.abs(np.linalg.eigvals(chung_hulbert_matrix(rho, 1e4))).max()
    assert abs(radius - ch) <= 2e-4, (radius, ch)  # measured: 8e-6 (0.5), 6e-5 (0.8)


def test_rho_zero_annihilates_the_mode(osc):
    r, omega = osc
    x, v = run_osc(r, omega, 1e4, 0.0, 6)
    assert np.abs(x[3:]).max() <= 1e-6 * 0.01, x  # measured: 2e-8 of x0 (x_2 = -x0/2)


@pytest.mark.parametrize("Omega", [0.05, 0.5, 3.0, 100.0])
def test_trapezoidal_conserves_energy_and_has_its_phase(osc, Omega):
    r, omega = osc
    n = 1000
    x, v = run_osc(r, omega, Omega, 1.0, n)
    E = 0.5 * v ** 2 + 0.5 * (omega * x) ** 2
    assert np.abs(E / E[0] - 1).max() <= 1e-12, np.abs(E / E[0] - 1).max()  # measured: <= 3.4e-13 (Omega 100)
    z = omega * x - 1j * v  # turns by -phase per step: x = A cos(n phase)
    step = np.angle(z[1:] / z[:-1])
    # measured: <= 2e-13 rad (Omega 100), 1e-15 below
    assert np.abs(step - 2 * np.arctan(Omega / 2)).max() <= 1e-12, np.abs(step - 2 * np.arctan(Omega / 2)).max()


# ------------------------------------------------------------------------------------------------
# The paper robot

def paper(modes=1):
    import copy
    import tomllib

    from flexspace.model import preset_path

    data = copy.deepcopy(tomllib.loads(preset_path("paper").read_text()))
    for b in data["bodies"]:
        if b["type"] == "beam":
            b.update(modes_y=modes, modes_z=modes)
    return flexspace.robot_from_dict(data, f"paper, {modes} cantilever modes per plane")


@pytest.fixture(scope="module")
def paper1():
    return paper(1)


def orders_on_the_paper_robot(r, **kw):
    """Errors of every coordinate (the base quaternion included) at dt = 4, 2, 1 ms against RK4 at 0.1 ms
    (frictionless, §4.1 torques, 0.4 s) and the orders between them."""
    u = r.joint_actuation() @ TORQUES
    T, sdt = 0.4, 0.02
    ref = flexspace.simulate(r, T, inputs=u, dt=1e-4, sample_dt=sdt, friction="off")
    assert ref.ok, ref.message
    err = []
    for dt in (4e-3, 2e-3, 1e-3):
        res = flexspace.simulate(r, T, inputs=u, dt=dt, sample_dt=sdt, friction="off", **kw)
        assert res.ok, res.message
        err.append(np.abs(res.q - ref.q).max())
    return err, np.log2(np.array(err[:-1]) / np.array(err[1:]))


def test_second_order_on_the_paper_robot(paper1):
    err, order = orders_on_the_paper_robot(paper1, method="implicit")
    # measured: errors 9.1e-4, 2.4e-4, 6.3e-5 (rad or m), orders 1.90, 1.95
    assert np.all((order > 1.8) & (order < 2.3)), (err, order)


def test_stiff_model_at_1_ms():
    ref = np.load(DATA)
    r = paper(12)
    u = r.joint_actuation() @ TORQUES
    bad = flexspace.simulate(r, 0.2, inputs=u, dt=2.5e-4, sample_dt=0.01, friction="off")
    assert not bad.ok and any("method='implicit'" in w for w in bad.warnings), (bad.status, bad.warnings)
    # the output step of 1 ms throughout; with error control, steps in the first 0.05 s (the torque
    # step from rest drives the joint deflections through their fast transient) are taken in substeps
    res = flexspace.simulate(r, 2.0, inputs=u, dt=1e-3, sample_dt=0.01, friction="off", method="implicit",
                             error_tol=1e-6)
    assert res.ok, res.message
    err = np.degrees(np.abs(r.joint_angles(res.q) - ref["stiff_theta"]).max())
    assert err <= 0.01, err  # measured: 0.0037 deg (error_tol 1e-5: 0.0089 deg)
    # without error control every step is 1 ms but the few that Newton needs in substeps at the start
    plain = flexspace.simulate(r, 2.0, inputs=u, dt=1e-3, sample_dt=0.01, friction="off", method="implicit")
    assert plain.ok, plain.message
    err = np.degrees(np.abs(r.joint_angles(plain.q) - ref["stiff_theta"]))
    assert err.max() <= 0.05, err.max()  # measured: 0.039 deg, at t = 0.05 s (joint 3)
    assert err[20:].max() <= 0.025, err[20:].max()  # after 0.2 s; measured: 0.018 deg


def test_friction_against_rk4(paper1):
    ref = np.load(DATA)
    r = paper1
    amp = r.joint_actuation() @ TORQUES
    u = flexspace.SineInput(np.zeros(r.nv), amp, 2 * np.pi)
    res = flexspace.simulate(r, 2.0, inputs=u, dt=5e-4, sample_dt=0.01, friction="implicit", method="implicit")
    assert res.ok, res.message
    th = r.joint_angles(res.q)
    err = np.degrees(np.abs(th - ref["friction_theta"]).max())
    # stick-slip makes both methods first order: RK4 at the same 5e-4 s is itself 0.086 deg off
    # (ref["friction_rk4_5e-4_deg"]), RK4 at 1e-4 s 0.024 deg
    assert err <= 0.15, err  # measured: 0.094 deg (joint 5; joints 1-4 <= 0.0055 deg)
    assert res.stats["impulse_loss"] > 0.0  # joints did stick


@pytest.mark.parametrize("law, lo, hi", [("tanh", 1.8, 2.3), ("lugre", 0.8, 1.3)])
def test_smooth_friction_laws_converge_at_their_order(law, lo, hi):
    """Friction through zero without a kink (tanh) keeps the second order; LuGre's bristle states go
    with backward Euler, first order. Paper preset with the law at every joint, §4.2 sine drive, 1 s,
    against RK4 at 1e-4 s."""
    import copy
    import tomllib

    from flexspace.model import preset_path

    d = copy.deepcopy(tomllib.loads(preset_path("paper").read_text()))
    extra = {"mu_static": 0.12, "mu_dynamic": 0.1} if law == "lugre" else {}
    for j in d["joints"]:
        for ax in j.get("axes", [j]):
            if "friction" in ax:
                ax["friction"].update(law=law, **extra)
    r = flexspace.robot_from_dict(d, f"paper, {law} friction")
    u = flexspace.SineInput(np.zeros(r.nv), r.joint_actuation() @ TORQUES, 2 * np.pi)
    ref = flexspace.simulate(r, 1.0, inputs=u, dt=1e-4, sample_dt=0.01)
    assert ref.ok, ref.message
    err = []
    for dt in (1e-3, 5e-4, 2.5e-4):
        res = flexspace.simulate(r, 1.0, inputs=u, dt=dt, sample_dt=0.01, method="implicit")
        assert res.ok, res.message
        err.append(np.abs(r.joint_angles(res.q) - r.joint_angles(ref.q)).max())
    order = np.log2(np.array(err[:-1]) / np.array(err[1:]))
    # measured: tanh 1.2e-3, 3.0e-4, 7.5e-5 deg (order 2.0); lugre 0.0136, 0.0067, 0.0033 deg (1.0)
    assert np.all((order > lo) & (order < hi)), (np.degrees(err), order)


def test_at_rest_with_friction_nothing_moves(paper1):
    """Held joints leave accelerations of round-off size: Newton's scale has a floor (it failed here)."""
    res = flexspace.simulate(paper1, 0.05, dt=5e-4, friction="implicit", method="implicit")
    assert res.ok, res.message
    assert np.abs(res.q - res.q[0]).max() <= 1e-12 and np.abs(res.v).max() <= 1e-10  # measured: 0 / 0


def test_tracking_controller_with_friction_against_rk4():
    """Paper §4.3: the computed-torque controller (called from Python every 0.05 s, held) with
    friction, 0.5 s, against the RK4 run of the same scenario (its compiled controller loop)."""
    import tomllib

    from flexspace.io import scenario

    sc = scenario.load_scenario("paper-4.3-tracking")
    data = tomllib.loads(sc.text)
    data.update(duration=0.5, variants=[])
    data["inputs"]["trajectory"]["duration"] = 0.5
    data["integrator"].update(sample_dt=0.01)
    rk4 = scenario.run_scenario(scenario.scenario_from_dict(data, "4.3 (rk4)", sc.text))[0]
    data["integrator"].update(method="implicit")
    run = scenario.run_scenario(scenario.scenario_from_dict(data, "4.3 (implicit)", sc.text))[0]
    assert rk4.result.ok and run.result.ok, run.result.message
    err = np.degrees(np.abs(run.robot.joint_angles(run.result.q) - rk4.robot.joint_angles(rk4.result.q)).max())
    # both at the scenario's 5e-4 s, where stick-slip makes either first order
    assert err <= 0.03, err  # measured: 0.013 deg


# ------------------------------------------------------------------------------------------------
# Bad input

@pytest.mark.parametrize("kw, name", [
    (dict(rho_inf=1.5), "rho_inf"), (dict(rho_inf=-0.1), "rho_inf"), (dict(rho_inf=float("nan")), "rho_inf"),
    (dict(rho_inf=float("inf")), "rho_inf"), (dict(rho_inf="0.8"), "rho_inf"), (dict(newton_tol=0.0), "newton_tol"),
    (dict(newton_tol=float("nan")), "newton_tol"), (dict(newton_maxit=1), "newton_maxit"),
    (dict(method="implicitt"), "method"), (dict(method="Implicit"), "method"),
    (dict(kink_substeps=4), "kink_substeps")])
def test_bad_arguments(osc, kw, name):
    r, _ = osc
    args = dict(dt=1e-3, friction="off", method="implicit") | kw
    with pytest.raises(ModelError) as err:
        flexspace.simulate(r, 0.01, **args)
    msg = str(err.value)
    assert msg.startswith(f"{name}:") and "\n" not in msg, msg


def test_prescribed_motion_is_refused(paper1):
    with pytest.raises(ModelError, match="^motion:"):
        flexspace.simulate(paper1, 0.01, dt=1e-3, method="implicit",
                           motion={"joint1.motor": lambda t: (0 * t, 0 * t, 0 * t)})


def scenario_against_rk4(**integrator):
    """Paper §4.1's scenario file, shortened to 0.2 s, run with RK4 as written and with ``integrator``
    keys: ``(run, worst joint-angle difference in deg, scenario text, its data, scenario module)``."""
    import tomllib

    from flexspace.io import scenario

    sc = scenario.load_scenario("paper-4.1-verification")
    data = tomllib.loads(sc.text)
    data.update(duration=0.2, variants=data["variants"][:1])
    data["integrator"].update(sample_dt=0.01)
    rk4 = scenario.run_scenario(scenario.scenario_from_dict(data, "4.1 (rk4)", sc.text))[0]
    data["integrator"].update(**integrator)
    run = scenario.run_scenario(scenario.scenario_from_dict(data, "4.1 (other)", sc.text))[0]
    err = np.degrees(np.abs(run.robot.joint_angles(run.result.q) - rk4.robot.joint_angles(rk4.result.q)).max())
    return run, err, sc.text, data, scenario


def test_scenario_runs_the_implicit_method():
    from flexspace.io import results

    run, err, text, data, scenario = scenario_against_rk4(method="implicit", rho_inf=0.9)
    assert run.result.ok and run.result.stats["method"] == "implicit" and run.result.stats["rho_inf"] == 0.9
    assert err <= 0.01, err  # measured: 4.4e-4 deg
    assert results.to_dataset(run).attrs["status"] == "ok"
    data["integrator"].update(rho_inf=1.5)
    with pytest.raises(ModelError, match="rho_inf"):
        scenario.scenario_from_dict(data, "4.1 (bad)", text)


def test_structural_iteration_matrix():
    """The structural iteration matrix (mass matrix with the modal and joint stiffness and damping;
    simulation/implicit.py) changes how Newton gets there, not where: against the differenced matrix,
    the same steps to the Newton tolerance (the cost: docs/integrators.md's measurements). Its K and C are the
    robot's stiffness and damping at rest, which analysis/modes.py gets by differencing the inverse
    dynamics."""
    from flexspace.analysis.modes import stiffness_damping
    from flexspace.simulation.implicit_driver import structural_stiffness_damping

    r = paper(3)
    K, C = structural_stiffness_damping(r.model)
    K_fd, C_fd, exact = stiffness_damping(r, r.neutral())
    assert exact
    np.testing.assert_allclose(K, K_fd, rtol=0, atol=1e-10 * np.abs(K).max())  # measured: 5e-13 of max|K|
    np.testing.assert_allclose(C, C_fd, rtol=0, atol=1e-12 * np.abs(C).max())  # measured: 0
    u = r.joint_actuation() @ (0.1 * TORQUES)  # gentle: no step needs substeps, so both take the same steps
    run = {mat: flexspace.simulate(r, 0.3, inputs=u, dt=1e-3, sample_dt=0.01, friction="off", method="implicit",
                                   newton_tol=1e-10, newton_matrix=mat) for mat in ("structural", "differences")}
    for res in run.values():
        assert res.ok and res.stats["subdivided_steps"] == 0, res.stats
    np.testing.assert_allclose(run["structural"].q, run["differences"].q, rtol=0, atol=1e-9)
    s = run["structural"].stats
    assert s["iteration_matrices"] == 0 and s["matrix_fallbacks"] == 0 and s["structural_matrices"] >= 1
    with pytest.raises(ModelError, match="^newton_matrix: must be 'auto', 'structural'"):
        flexspace.simulate(r, 0.01, dt=1e-3, method="implicit", newton_matrix="exact")
