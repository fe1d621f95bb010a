"""Joint friction driven by reaction loads: dissipation, balances, the algebraic loop,
analytic single-joint cases and the paper's §4.2 observation."""

import copy
import tomllib

import numpy as np
import pytest
from scipy.integrate import simpson
from scipy.optimize import root

import flexspace
from flexspace.model import preset_path

LAWS = ["coulomb", "adams", "tanh", "stribeck", "lugre"]
DRIVE = np.array([100.0, 100.0, 100.0, 1.0, 1.0, 0.1])  # N m, paper §4.2 amplitudes


def paper_dict():
    return copy.deepcopy(tomllib.loads(preset_path("paper").read_text()))


def paper_with(**friction):
    d = paper_dict()
    for j in d["joints"]:
        for ax in j.get("axes", [j]):
            if "friction" in ax:
                ax["friction"].update(friction)
    return flexspace.robot_from_dict(d, f"paper {friction}")


def sine_drive(robot):
    return flexspace.SineInput(np.zeros(robot.nv), robot.joint_actuation() @ DRIVE, 2 * np.pi)


def random_state(robot, rng):
    """A random configuration, speeds that keep every joint slipping, and drive torques within the
    §4.2 amplitudes."""
    q = robot.neutral()
    q[7:] = rng.normal(size=robot.nq - 7) * 0.3
    v = rng.normal(size=robot.nv)
    u = robot.joint_actuation() @ (DRIVE * rng.uniform(-1, 1, 6))
    return q, v, u


def run(robot, t_end=1.0, dt=5e-4, **kw):
    res = flexspace.simulate(robot, t_end, inputs=sine_drive(robot), dt=dt, sample_dt=kw.pop("sample_dt", dt), **kw)
    assert res.ok, res.message
    return res


@pytest.fixture(scope="module", params=LAWS)
def law_run(request):
    law = request.param
    extra = {"mu_static": 0.12, "mu_dynamic": 0.1} if law != "tanh" else {}
    robot = paper_with(law=law, **extra)
    return law, robot, run(robot, 1.0, 5e-4)


def test_friction_power_dissipates(law_run):
    law, robot, res = law_run
    T = res.friction[:, :, 0]
    omega = res.friction[:, :, 5]
    power = (T * omega).sum(axis=1)
    scale = np.abs(T).max() * np.abs(omega).max()
    if law == "lugre":
        # LuGre bristles store energy, so the instantaneous power may be positive; what
        # dissipates is the friction work over the run, beyond what the bristles hold.
        work = simpson(power, x=res.t)
        assert work < 0
    else:
        assert power.max() <= 1e-12 * scale, f"{law}: friction power {power.max():.3g} W > 0"
    assert np.abs(T).max() > 0.1  # friction acts


def test_momentum_conserved_with_friction(law_run):
    law, robot, res = law_run
    P = np.array([np.concatenate(robot.momentum(q, v)) for q, v in zip(res.q[::20], res.v[::20])])
    p_i, h_i = robot.body_momenta(res.q[len(res.t) // 2], res.v[len(res.t) // 2])
    sp, sh = np.linalg.norm(p_i, axis=1).sum(), np.linalg.norm(h_i, axis=1).sum()
    assert np.abs(P[:, :3] - P[0, :3]).max() <= 1e-9 * sp
    assert np.abs(P[:, 3:] - P[0, 3:]).max() <= 1e-9 * sh


def test_energy_balance_with_friction(law_run):
    """dE = W_motor - W_damping - W_friction - (stick impulse losses), to integrator accuracy."""
    law, robot, res = law_run
    E = np.array([robot.energy(q, v)["total"] for q, v in zip(res.q, res.v)])
    w_motor = simpson(np.einsum("ij,ij->i", res.u, res.v), x=res.t)
    w_damp = simpson(np.array([robot.dissipation(q, v) for q, v in zip(res.q, res.v)]), x=res.t)
    w_fric = simpson((res.friction[:, :, 0] * res.friction[:, :, 5]).sum(axis=1), x=res.t)
    balance = (E[-1] - E[0]) - (w_motor - w_damp + w_fric - res.impulse_loss[-1])
    scale = max(abs(w_motor), np.abs(E).max())
    # smooth laws: RK4 + Simpson accuracy; coulomb/stribeck switch inside steps (first order there)
    tol = {"adams": 1e-6, "tanh": 1e-6, "lugre": 1e-5, "coulomb": 1e-4, "stribeck": 1e-4}[law]
    assert abs(w_fric) > 1e-3 * scale
    assert abs(balance) <= tol * scale, f"{law}: energy balance {balance:.3g} J of scale {scale:.3g}"


def test_loop_converged_and_recorded(law_run):
    law, robot, res = law_run
    assert res.stats["friction_nonconverged"] == 0
    assert res.friction_info[:, 0].min() >= 1
    assert res.stats["friction_max_residual"] <= 1e-10
    assert res.friction.shape[1:] == (6, 7)
    assert res.friction_joints == [f"joint{k}" for k in range(1, 7)]


def test_zero_mu_reproduces_frictionless_to_rounding():
    """The loop with mu = 0 against friction off: the loop starts from the same
    articulated-body solve and adds its torques, which are exactly zero, so the runs agree bit
    for bit (a loop that perturbed the solution by as little as one rounding would fail). mu = 0 set as a
    sweep or scenario override does (a robot file may not write mu = 0 next to the load arms it leaves unread)."""
    from flexspace.model.overrides import apply_overrides

    robot = flexspace.robot_from_dict(apply_overrides(paper_dict(), {"joints.*.friction.mu": 0.0}, "mu = 0"), "paper")
    a = run(robot, 0.5, 5e-4, friction="implicit")
    b = run(robot, 0.5, 5e-4, friction="off")
    assert np.array_equal(a.q, b.q) and np.array_equal(a.v, b.v)
    assert np.all(a.friction[:, :, 0] == 0.0)


@pytest.mark.parametrize("law", ["coulomb", "adams", "stribeck"])
def test_solved_loop_satisfies_equations_and_matches_brute_force_root(law):
    robot = paper_with(law=law, mu_static=0.12, mu_dynamic=0.1)
    rng = np.random.default_rng(7)
    for _ in range(5):
        q, v, u = random_state(robot, rng)
        sol = robot.friction_dynamics(q, v, u)
        assert sol["converged"]
        T_again = robot.friction_torques(q, v, sol["vdot"])
        assert np.abs(T_again - sol["torque"]).max() <= 1e-10
        Z = robot.mass_matrix(q)
        rhs = robot.bias_forces(q, v) + u
        B = robot.friction_actuation()
        resid = Z @ sol["vdot"] - rhs - B @ sol["torque"]
        assert np.abs(resid).max() <= 1e-10 * np.abs(rhs).max()
        y0 = np.linalg.solve(Z, rhs)
        def loop(y):
            return Z @ y - rhs - B @ robot.friction_torques(q, v, y)

        brute = root(loop, y0, method="hybr", tol=1e-13)
        assert np.abs(loop(brute.x)).max() <= 1e-9 * np.abs(rhs).max()  # a root, whatever hybr's verdict on progress
        assert np.abs(brute.x - sol["vdot"]).max() <= 1e-8 * max(1.0, np.abs(sol["vdot"]).max())


@pytest.mark.parametrize("location", ["motor", "link"])
def test_loop_loads_equal_newton_euler_wrenches(location):
    """The loop forms its loads from the articulated quantities (I^A v_dot + p^A and the unit
    responses, articulated.py), not by a Newton-Euler pass: at the solution they must equal
    the recursive inverse dynamics' joint wrenches (robot.reaction_wrenches), component by
    component, flexible links included."""
    robot = paper_with(law="adams", mu_static=0.12, mu_dynamic=0.1, location=location,
                       preload=0.3, use_bending_moment=True)
    rng = np.random.default_rng(11)
    for _ in range(4):
        q, v, u = random_state(robot, rng)
        sol = robot.friction_dynamics(q, v, u)
        W = robot.reaction_wrenches(q, v, sol["vdot"])[robot.model.fr_body]
        assert np.abs(sol["wrench"] - W).max() <= 1e-11 * np.abs(W).max()


def test_matrix_free_loop_agrees_with_the_loop_on_delassus_and_load_responses():
    """With no joint held the loop iterates on change passes of the articulated solve and forms
    neither G nor C (friction.friction_solve); started far from the solution it runs out of those
    steps and goes on with G and C. Both paths (checked through w.fresp) must give one solution,
    to the loop tolerance (1e-12 of the torques) and the rounding of a base 1e6 N m away (measured
    4e-12). And the lagged loop fed the implicit solution's loads is at that solution already."""
    robot = paper_with(law="adams", mu_static=0.12, mu_dynamic=0.1)
    rng = np.random.default_rng(3)
    for _ in range(4):
        q, v, u = random_state(robot, rng)
        ref = robot.friction_dynamics(q, v, u)
        warm = robot.friction_dynamics(q, v, u, initial_torque=ref["torque"])
        assert robot._w.fresp[0] == 0 and warm["iterations"] == 1
        far = robot.friction_dynamics(q, v, u, initial_torque=np.full(6, 1e6))
        assert robot._w.fresp[0] == 1 and far["converged"]
        lag = robot.friction_dynamics(q, v, u, mode="lagged", previous_loads=warm["wrench"])
        for sol, tol in ((far, 2e-11), (lag, 1e-11)):
            for key in ("vdot", "torque", "wrench"):
                assert np.abs(sol[key] - warm[key]).max() <= tol * np.abs(warm[key]).max(), key
    with pytest.raises(ValueError, match="initial_torque: expected 6"):
        robot.friction_dynamics(q, v, u, initial_torque=np.zeros(5))


def test_a_slowly_contracting_loop_falls_back_to_g_and_c_and_newton():
    """Large pins (Rp = Rn = 0.2 m, mu 0.5-0.6) couple friction and loads strongly: the fixed
    point contracts by only about 0.8 per step, so the change-pass steps run out and the loop goes
    on with G and C, finished by Newton. It must still solve the full equations, as a brute-force
    root does (scipy hybr on Z y_ddot = rhs + B T(y_ddot))."""
    robot = paper_with(law="adams", mu_static=0.6, mu_dynamic=0.5, pin_radius=0.2, friction_arm=0.2)
    rng = np.random.default_rng(3)
    q, v, u = random_state(robot, rng)
    sol = robot.friction_dynamics(q, v, u)
    assert sol["converged"] and robot._w.fresp[0] == 1 and sol["iterations"] > 7
    Z = robot.mass_matrix(q)
    rhs = robot.bias_forces(q, v) + u
    B = robot.friction_actuation()

    def loop(y):
        return Z @ y - rhs - B @ robot.friction_torques(q, v, y)

    assert np.abs(loop(sol["vdot"])).max() <= 1e-12 * np.abs(rhs).max()
    brute = root(loop, np.linalg.solve(Z, rhs), method="hybr", tol=1e-13)
    assert np.abs(brute.x - sol["vdot"]).max() <= 1e-11 * np.abs(sol["vdot"]).max()  # measured 2e-14


def test_lagged_approaches_implicit_for_small_steps():
    robot = paper_with(law="adams", mu_static=0.12, mu_dynamic=0.1)
    imp = run(robot, 0.5, 2.5e-4, friction="implicit", sample_dt=0.01)
    lag = run(robot, 0.5, 2.5e-4, friction="lagged", sample_dt=0.01)
    lag2 = run(robot, 0.5, 1.25e-4, friction="lagged", sample_dt=0.01)
    th_i = robot.joint_angles(imp.q)
    e1 = np.abs(robot.joint_angles(lag.q) - th_i).max()
    e2 = np.abs(robot.joint_angles(lag2.q) - th_i).max()
    assert e1 > 0 and e2 < 0.75 * e1  # lagging error falls with the step


# ----------------------------------------------------------------- single joint, analytic
J_AXIS = 0.8  # kg m^2


def single_rotor(friction, gravity=(0.0, 0.0, 0.0), mass=2.0):
    return flexspace.robot_from_dict({
        "name": "rotor", "gravity": list(gravity),
        "bodies": [{"name": "ground", "type": "rigid", "mass": 10.0, "inertia": [1, 1, 1]},
                   {"name": "wheel", "type": "rigid", "mass": mass, "inertia": [J_AXIS, 0.5, 0.5]}],
        "joints": [{"name": "fix", "type": "fixed", "child": "ground"},
                   {"name": "spin", "type": "revolute", "parent": "ground", "child": "wheel", "axis": [1, 0, 0],
                    "friction": friction}],
    })


@pytest.mark.parametrize("case", ["preload", "gravity"])
def test_rotor_spins_down_linearly_then_stays_stopped(case):
    mu, omega0, dt = 0.2, 3.0, 1e-3
    if case == "preload":
        robot = single_rotor({"mu": mu, "preload": 0.5, "pin_radius": 0.02})
        decel = mu * 0.5 / J_AXIS
    else:  # the joint carries the wheel's weight: radial reaction m g, pin radius Rp
        robot = single_rotor({"mu": mu, "pin_radius": 0.05, "friction_arm": 0.03}, gravity=(0, 0, -9.81))
        decel = mu * 0.05 * 2.0 * 9.81 / J_AXIS
    t_stop = omega0 / decel
    v0 = np.array([omega0])
    res = flexspace.simulate(robot, round(1.5 * t_stop / dt) * dt, v0=v0, dt=dt)  # a whole number of steps
    assert res.ok
    w = res.v[:, 0]
    moving = res.t < t_stop - 2 * dt
    assert np.abs(w[moving] - (omega0 - decel * res.t[moving])).max() <= 1e-9
    stopped = res.t > t_stop + 2 * dt
    assert np.all(w[stopped] == 0.0)
    theta_stop = omega0**2 / (2 * decel)
    assert np.abs(res.q[stopped, 0] - theta_stop).max() <= omega0 * dt  # within one step of the exact stop
    assert np.ptp(res.q[stopped, 0]) == 0.0  # no drift once stopped
    assert np.all(res.friction[stopped, 0, 6] == 1)  # recorded as stuck


def test_joint_driven_below_breakaway_stays_stuck_above_slips():
    robot = single_rotor({"mu_static": 0.3, "mu_dynamic": 0.2, "preload": 1.0})
    below = flexspace.simulate(robot, 1.0, inputs=np.array([0.29]), dt=1e-3)
    assert below.ok and np.all(below.q[:, 0] == 0.0) and np.all(below.friction[:, 0, 6] == 1)
    assert np.allclose(below.friction[:, 0, 0], -0.29, rtol=0, atol=1e-12)  # friction holds the drive
    above = flexspace.simulate(robot, 1.0, inputs=np.array([0.31]), dt=1e-3)
    acc = (0.31 - 0.2) / J_AXIS
    assert above.ok
    assert np.abs(above.v[:, 0] - acc * above.t).max() <= 1e-9
    assert np.all(above.friction[1:, 0, 6] == 0)  # slipping after the breakaway


# ----------------------------------------------------------------- the paper's observation
def test_paper_42_friction_small_at_joints_1_3_comparable_at_joint_6():
    robot = flexspace.preset("paper")
    res = run(robot, 2.0, 5e-4, sample_dt=0.005)
    T = np.abs(res.friction[:, :, 0]).max(axis=0)
    ratio = T / DRIVE
    assert ratio[:3].max() <= 0.1, ratio  # "the driving torque is much larger than the frictional torque"
    assert ratio[5] >= 0.5, ratio  # "the difference ... is small ... especially in Joint 6"
    assert ratio[5] > 5 * ratio[:3].max()


def test_a_loop_that_does_not_converge_is_flagged_or_stops_the_run():
    robot = paper_with(law="adams", mu_static=0.12, mu_dynamic=0.1)
    kw = dict(inputs=sine_drive(robot), dt=5e-4, sample_dt=0.01, friction_maxit=1, friction_tol=1e-300)
    flagged = flexspace.simulate(robot, 0.05, **kw)
    assert flagged.ok and flagged.stats["friction_nonconverged"] > 0
    assert np.any(flagged.friction_info[:, 2] == 1)  # per-sample status: not converged
    strict = flexspace.simulate(robot, 0.05, strict_friction=True, **kw)
    assert strict.status == "failed" and "friction loop did not converge" in strict.message


def test_friction_on_the_link_side_uses_that_sub_joint():
    # smooth law: the deflection rate passes through zero many times, and Coulomb switching
    # inside RK4 steps lowers the integrator's accuracy (momentum then drifts ~4e-9 of scale)
    robot = paper_with(location="link", law="adams", mu_static=0.12, mu_dynamic=0.1)
    motor = flexspace.preset("paper")
    assert list(robot.model.fr_v) == [j.deflection_v for j in robot.joints]
    assert list(robot.model.fr_body) == [j.link for j in robot.joints]
    assert list(motor.model.fr_v) == [j.motor_v for j in motor.joints]
    res = run(robot, 0.3, 5e-4, sample_dt=0.01)
    W = robot.reaction_wrenches(res.q[-1], res.v[-1], robot.friction_dynamics(res.q[-1], res.v[-1], res.u[-1])["vdot"])
    d = robot.friction_dynamics(res.q[-1], res.v[-1], res.u[-1])
    assert np.allclose(d["N2"], np.hypot(W[[j.link for j in robot.joints], 1], W[[j.link for j in robot.joints], 2]))
    P = np.array([np.concatenate(robot.momentum(q, v)) for q, v in zip(res.q, res.v)])
    p_i, h_i = robot.body_momenta(res.q[-1], res.v[-1])
    assert np.abs(P[:, 3:] - P[0, 3:]).max() <= 1e-9 * np.linalg.norm(h_i, axis=1).sum()


def test_load_switches_select_the_terms():
    robot = single_rotor({"mu": 0.2, "pin_radius": 0.05, "friction_arm": 0.03, "use_preload": False},
                         gravity=(0, 0, -9.81))
    d = robot.friction_dynamics(robot.neutral(), np.array([1.0]))
    assert d["load"][0] == pytest.approx(0.05 * 2.0 * 9.81, rel=1e-12)  # Rp N2 only: preload switched off
    # a value its switch leaves unread is refused, like a key the law does not read
    for extra, switch in (({"preload": 0.5}, "use_preload = false"),
                          ({"bending_arm": 0.1, "use_bending_moment": False}, "use_bending_moment = false")):
        with pytest.raises(flexspace.ModelError, match=switch):
            single_rotor({"mu": 0.2, "pin_radius": 0.05, "friction_arm": 0.03, "use_preload": False, **extra})
    with pytest.raises(flexspace.ModelError, match="bending_arm = 1e-300 m: N3"):
        single_rotor({"mu": 0.2, "pin_radius": 0.05, "bending_arm": 1e-300})
    robot = single_rotor({"mu": 0.2, "preload": 0.5, "pin_radius": 0.05, "use_reaction_force": False},
                         gravity=(0, 0, -9.81))
    d = robot.friction_dynamics(robot.neutral(), np.array([1.0]))
    assert d["load"][0] == pytest.approx(0.5, rel=1e-12)
    assert d["torque"][0] == pytest.approx(-0.2 * 0.5, rel=1e-12)


def _paper42_adams(dt, kink_substeps, duration=0.5):
    sc = flexspace.load_scenario("paper-4.2-friction")
    data = tomllib.loads(sc.text)
    data["duration"] = duration
    data["overrides"] = {"joints.*.friction.law": "adams", "joints.*.friction.mu_static": 0.12,
                         "joints.*.friction.mu_dynamic": 0.1}
    data["integrator"].update(dt=dt, kink_substeps=kink_substeps)
    s2 = flexspace.io.scenario.scenario_from_dict(data, "test", sc.text)
    run = flexspace.io.scenario.run_variant(s2, s2.spec.variants[0])
    return run.robot.joint_angles(run.result.q), run.result.stats


def test_substeps_at_friction_kinks_restore_accuracy():
    # adams law (STEP joins at v_s, 1.5 v_s; |F_x| and load norms): RK4 at 2.5 ms against RK4 at
    # 0.125 ms, 0.5 s of paper-4.2. Measured: plain 1.6e-6 rad, with 4 substeps at kinks 9.0e-8.
    ref, _ = _paper42_adams(1.25e-4, 1)
    plain, st_plain = _paper42_adams(2.5e-3, 1)
    kink, st = _paper42_adams(2.5e-3, 4)
    e_plain, e_kink = np.abs(plain - ref).max(), np.abs(kink - ref).max()
    assert e_kink <= 3e-7
    assert e_plain >= 5 * e_kink
    # every refined step costs its first try and 4 substeps of 4 evaluations
    assert st_plain["refined_steps"] == 0 and st_plain["evaluations"] == 4 * st_plain["steps"]
    assert st["refined_steps"] > 0
    assert st["evaluations"] == 4 * st["steps"] + 16 * st["refined_steps"]


def test_kink_substeps_must_be_a_positive_integer():
    r = flexspace.preset("paper")
    with pytest.raises(ValueError, match="kink_substeps"):
        flexspace.simulate(r, 0.01, kink_substeps=0)
    sc = flexspace.load_scenario("paper-4.2-friction")
    data = tomllib.loads(sc.text)
    data["integrator"]["kink_substeps"] = 0
    with pytest.raises(ValueError, match="bad.toml: integrator.kink_substeps"):
        flexspace.io.scenario.scenario_from_dict(data, "bad.toml", sc.text)
