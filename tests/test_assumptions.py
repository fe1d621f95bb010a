"""A model outside its assumptions says so, with the number (simulation/assumptions.py)."""

import numpy as np
import scipy.linalg as sla

import flexspace
from flexspace.simulation import assumptions


def beam_on_hub(modes=3, EI=8000.0):
    d = {"bodies": [{"name": "base", "type": "rigid", "mass": 1.0, "inertia": [1, 1, 1]},
                    {"name": "arm", "type": "beam", "length": 2.0, "rhoA": 8.0, "EIy": EI, "EIz": EI,
                     "modes_y": modes, "modes_z": modes, "basis": "cantilever"}],
         "joints": [{"name": "ground", "type": "fixed", "child": "base"},
                    {"name": "clamp", "type": "fixed", "parent": "base", "child": "arm"}]}
    return flexspace.robot_from_dict(d)


def test_highest_frequency_is_the_euler_bernoulli_one():
    robot = beam_on_hub(3)
    w = assumptions.highest_frequency(robot)
    ref = 7.8547574382**2 * np.sqrt(8000.0 / (8.0 * 2.0**4))  # third clamped-free root
    assert abs(w / ref - 1) <= 1e-6


def test_a_step_above_the_rk4_limit_is_named_with_a_stable_step():
    robot = beam_on_hub(3)
    w = assumptions.highest_frequency(robot)
    dt = 3.5 / w
    q0 = robot.neutral()
    q0[robot.q_labels.index("arm.mode_y1")] = 0.01
    res = flexspace.simulate(robot, 200 * dt, q0, dt=dt)
    assert any("stability limit" in m for m in res.warnings), res.warnings
    good = assumptions.STEP_MARGIN * assumptions.RK4_STABILITY / w
    assert f"dt <= {good:.3g} s" in " ".join(res.warnings)
    ok = flexspace.simulate(robot, 280 * good, q0, dt=good)
    assert ok.ok and not any("stability limit" in m for m in ok.warnings)
    assert not res.ok or np.abs(res.q).max() > 1e3 * np.abs(ok.q).max()  # the warned run did blow up


def test_large_deflection_is_reported():
    robot = beam_on_hub(1, EI=8000.0)
    q0 = robot.neutral()
    q0[robot.q_labels.index("arm.mode_y1")] = 0.3  # 15 % of the 2 m length
    res = flexspace.simulate(robot, 0.05, q0, dt=1e-3)
    assert res.ok
    assert any("arm: tip deflection" in m and "small-deformation" in m for m in res.warnings), res.warnings
    q0[robot.q_labels.index("arm.mode_y1")] = 0.05
    assert not flexspace.simulate(robot, 0.05, q0, dt=1e-3).warnings


def test_coarse_control_period_is_reported():
    from flexspace import control, trajectory

    robot = flexspace.preset("paper")
    tr = trajectory.Quintic(np.zeros(6), np.radians([5, 5, 5, 5, 10, 10]), 1.0)
    coarse = control.RealisableComputedTorque(robot, tr, control_dt=0.05)
    msgs = assumptions.control_warnings(coarse)
    assert msgs and "use control_dt <=" in msgs[0]
    fine = control.RealisableComputedTorque(robot, tr, control_dt=0.001)
    assert not assumptions.control_warnings(fine)
