"""Two-stage Radau IIA (simulate(method="radau3"); simulation/implicit.py) against references from
outside this code.

1. The single-mode oscillator of test_implicit.py (``x_ddot = -omega^2 x`` exactly): its samples are
   ``R(hJ)^n x_0`` with ``R(z) = (1 + z/3) / (1 - 2z/3 + z^2/6)``, the stability function of the
   method (the (1, 2) Pade approximant of e^z; Hairer & Wanner, Solving ODEs II, IV.3 and Table
   IV.5.5), written out here, to 1e-12 of the amplitude at omega h = 0.1, 2 and 1e4; L-stable: at
   omega h = 1e4 one step leaves 2 / (omega h) of the amplitude.
2. Third order in dt on the paper robot (frictionless, §4.1 torques, 0.4 s; every coordinate, the
   free base's quaternion included) against RK4 at 1e-4 s, and on a free tumbling body (torque-free,
   three distinct inertias: the attitude by Runge-Kutta-Munthe-Kaas) against RK4 at 1e-4 s, whose
   angular momentum in the absolute frame is constant (conservation law).
3. Issue 18's stiff targets at dt = 1 ms with the default options: paper §4.1 with 12 cantilever
   modes per plane (tests/data/implicit_refs.npz, RK4 at 5e-5 s) and paper §4.2 with friction and
   5 modes per plane over the scenario's 10 s (tests/data/stick_slip_ref.npz, SciPy's DOP853 as a
   hybrid system with its own event location), each within 0.01 deg.
4. The options it does not have (rho_inf, error_tol) are refused, by simulate and in a scenario file.

Every tolerance is a ceiling; the measured value is stated next to it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import flexspace
from flexspace.errors import ModelError
from test_implicit import TORQUES, orders_on_the_paper_robot, oscillator, paper, scenario_against_rk4

DATA = Path(__file__).parent / "data"


def radau_stability(z):
    return (1 + z / 3) / (1 - 2 * z / 3 + z * z / 6)


@pytest.mark.parametrize("Omega", [0.1, 2.0, 1e4])
def test_oscillator_follows_the_stability_function(Omega):
    r, om = oscillator()
    h, x0, n = Omega / om, 1e-3, 20
    res = flexspace.simulate(r, n * h, q0=np.array([x0]), v0=np.zeros(1), dt=h, method="radau3", newton_tol=1e-12)
    assert res.ok, res.message
    J = np.array([[0.0, 1.0], [-om ** 2, 0.0]])
    I = np.eye(2)
    step = np.linalg.solve(I - 2 * h * J / 3 + (h * J) @ (h * J) / 6, I + h * J / 3)  # R(hJ)
    x = [np.array([x0, 0.0])]
    for _ in range(n):
        x.append(step @ x[-1])
    x = np.array(x)
    assert np.abs(res.q[:, 0] - x[:, 0]).max() <= 1e-12 * x0  # measured: 2.6e-14 / 5e-16 / 2e-16
    assert np.abs(res.v[:, 0] - x[:, 1]).max() <= 1e-12 * x0 * om
    # the map's eigenvalues are R(+-i omega h): the scalar stability function, on the oscillator's modes
    assert np.allclose(np.sort_complex(np.linalg.eigvals(step)),
                       np.sort_complex(radau_stability(np.array([1j, -1j]) * Omega)), rtol=1e-9, atol=1e-12)
    if Omega == 1e4:  # L-stability: |R(i y)| ~ 2 / y, the unresolved mode gone in one step
        assert abs(res.q[1, 0]) <= 2.5 / Omega * x0


def _order(errors):
    return np.log2(np.array(errors[:-1]) / np.array(errors[1:]))


def test_third_order_on_the_paper_robot():
    err, order = orders_on_the_paper_robot(paper(1), method="radau3", newton_tol=1e-10)
    # measured: errors 5.9e-5, 8.5e-6, 1.1e-6 (rad or m), orders 2.80, 2.91 (generalized-alpha: 1.90, 1.95)
    assert np.all((order > 2.7) & (order < 3.5)), (err, order)


def tumbling_body():
    d = {"gravity": [0.0, 0.0, 0.0],
         "bodies": [{"name": "box", "type": "rigid", "mass": 2.0, "inertia": [1.0, 2.0, 3.0]}],
         "joints": [{"name": "float", "type": "free", "child": "box"}]}
    return flexspace.robot_from_dict(d)


def test_third_order_attitude_of_a_tumbling_body():
    """Torque-free rotation near the unstable middle axis: the attitude is what the Munthe-Kaas
    correction of the stage rotation vectors makes third order (without it: second)."""
    from flexspace.analysis.jacobian import momentum_matrix

    r = tumbling_body()
    q0 = r.neutral()
    v0 = np.r_[np.zeros(3), 0.3, 2.0, 0.2]  # angular velocity (absolute frame), rad/s
    T, sdt = 2.0, 0.1
    ref = flexspace.simulate(r, T, q0=q0, v0=v0, dt=1e-4, sample_dt=sdt)
    assert ref.ok, ref.message
    err = []
    for dt in (0.02, 0.01, 0.005):
        res = flexspace.simulate(r, T, q0=q0, v0=v0, dt=dt, sample_dt=sdt, method="radau3", newton_tol=1e-12)
        assert res.ok, res.message
        err.append(max(np.abs(res.q - ref.q).max(), np.abs(res.v - ref.v).max()))
        L = np.array([momentum_matrix(r, q) @ v for q, v in zip(res.q, res.v)])  # (linear, angular), absolute
    order = _order(err)
    # measured: errors 3.5e-6, 4.4e-7, 5.5e-8, orders 3.000, 3.000 (generalized-alpha: 2.00, 2.00)
    assert np.all((order > 2.7) & (order < 3.5)), (err, order)
    assert np.abs(L - L[0]).max() <= 3e-8  # measured: 1.4e-8 kg m^2/s at dt = 5 ms (8.9e-7 at 20 ms)


def test_stiff_model_at_1_ms():
    ref = np.load(DATA / "implicit_refs.npz")
    r = paper(12)
    u = r.joint_actuation() @ TORQUES
    res = flexspace.simulate(r, 2.0, inputs=u, dt=1e-3, sample_dt=0.01, friction="off", method="radau3")
    assert res.ok, res.message
    err = np.degrees(np.abs(r.joint_angles(res.q) - ref["stiff_theta"]))
    assert err.max() <= 0.01, err.max()  # measured: 0.0074 deg (at the start's transient; 3.1e-4 after 0.2 s)
    assert err[20:].max() <= 0.001, err[20:].max()


def test_stick_slip_over_10_s_at_1_ms():
    """Paper §4.2 (sine torques, load-dependent Coulomb friction with stiction) over the scenario's
    10 s. The generalized-alpha step at 1 ms is 0.052 deg off by then (docs/integrators.md)."""
    import copy
    import tomllib

    from flexspace.model import preset_path

    ref = np.load(DATA / "stick_slip_ref.npz")["theta"]
    data = copy.deepcopy(tomllib.loads(preset_path("paper").read_text()))
    for b in data["bodies"]:
        if b["type"] == "beam":
            b.update(modes_y=5, modes_z=5)
    r = flexspace.robot_from_dict(data, "paper, 5 cantilever modes per plane")
    u = flexspace.SineInput(np.zeros(r.nv), r.joint_actuation() @ TORQUES, 2 * np.pi)
    res = flexspace.simulate(r, 10.0, inputs=u, dt=1e-3, sample_dt=0.01, friction="implicit", method="radau3")
    assert res.ok, res.message
    assert res.stats["events_located"] > 150 and res.stats["newton_matrix"] == "structural"
    err = np.degrees(np.abs(r.joint_angles(res.q) - ref))
    assert err[:201].max() <= 0.001, err[:201].max()  # measured: 3.9e-4 deg over the first 2 s
    assert err.max() <= 0.01, err.max()  # measured: 0.0017 deg (0.0093 before a round-off-level change: docs/integrators.md)


@pytest.mark.parametrize("kw, name", [(dict(rho_inf=0.5), "rho_inf"), (dict(error_tol=1e-6), "error_tol"),
                                      (dict(kink_substeps=2), "kink_substeps")])
def test_options_it_does_not_have_are_refused(kw, name):
    r, _ = oscillator()
    with pytest.raises(ModelError) as err:
        flexspace.simulate(r, 0.01, dt=1e-3, method="radau3", **kw)
    msg = str(err.value)
    assert msg.startswith(f"{name}:") and "\n" not in msg and "radau3" in msg, msg


def test_scenario_runs_radau():
    run, err, text, data, scenario = scenario_against_rk4(method="radau3", dt=1e-3)
    assert run.result.ok and run.result.stats["method"] == "radau3"
    assert err <= 0.001, err  # measured: 4.9e-5 deg (the generalized-alpha run of test_implicit.py: 4.4e-4)
    data["integrator"].update(rho_inf=0.9)
    with pytest.raises(ModelError, match="integrator.rho_inf: not used by method 'radau3'"):
        scenario.scenario_from_dict(data, "4.1 (bad)", text)
