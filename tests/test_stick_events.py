"""Stick-slip events in the implicit method (simulation/implicit.py ``_advance_events``).

Reference: tests/data/stick_slip_ref.npz (scripts/stick_slip_reference.py): paper §4.2 on the paper
robot with 5 cantilever modes per plane, integrated as a hybrid system by SciPy's DOP853 at rtol
1e-11 with SciPy's own event location; its rtol 1e-9 twin differs by 1e-7 deg. Between events that
reference and flexspace share only the model's friction dynamics.
"""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import numpy as np
import pytest

import flexspace
from flexspace.errors import ModelError
from flexspace.model import preset_path

DATA = Path(__file__).parent / "data" / "stick_slip_ref.npz"
TORQUES = np.array([100.0, 100.0, 100.0, 1.0, 1.0, 0.1])


@pytest.fixture(scope="module")
def paper5():
    data = copy.deepcopy(tomllib.loads(preset_path("paper").read_text()))
    for b in data["bodies"]:
        if b["type"] == "beam":
            b.update(modes_y=5, modes_z=5)
    r = flexspace.robot_from_dict(data, "paper, 5 cantilever modes per plane")
    return r, flexspace.SineInput(np.zeros(r.nv), r.joint_actuation() @ TORQUES, 2 * np.pi)


@pytest.fixture(scope="module")
def ref():
    with np.load(DATA) as d:
        return {k: d[k] for k in d.files}


def run(paper5, dt, t_end=2.0, **kw):
    r, u = paper5
    kw.setdefault("sample_dt", 0.01)
    res = flexspace.simulate(r, t_end, inputs=u, dt=dt, friction="implicit", method="implicit", **kw)
    assert res.ok, res.message
    return res, r.joint_angles(res.q)


def error_deg(theta, ref, every=1):
    th = theta[::every]
    return np.degrees(np.abs(th - ref["theta"][:th.shape[0]])).max()


def test_reference_has_converged(ref):
    assert ref["spread_deg"] <= 1e-5  # measured: 1.1e-7 deg (rtol 1e-11 against 1e-9)
    assert int(ref["theta_events"]) == int(ref["theta_loose_events"]) > 100  # 195 events in 10 s


def test_events_at_1_ms_match_the_hybrid_reference(paper5, ref):
    res, th = run(paper5, 1e-3)
    err = error_deg(th, ref)
    assert err <= 0.005, err  # measured: 0.0019 deg (joint 6); without events 0.21 deg
    assert res.stats["events_located"] >= 30  # the reference has 36 in these 2 s
    assert res.stats["impulse_loss"] <= 1e-9  # the stops are at located events: ~1e-12 J (2.8e-5 J without)


def test_the_method_keeps_its_order(paper5, ref):
    """Second order through the stick-slip events: halving dt quarters the error."""
    e1 = error_deg(run(paper5, 1e-3)[1], ref)
    e2 = error_deg(run(paper5, 5e-4)[1], ref)
    assert e1 / e2 >= 3.0, (e1, e2)  # measured: 0.0019 / 0.00046 deg, ratio 4.2


def test_without_events_the_step_is_first_order(paper5, ref):
    """``stick_events=False``: joints stopped at step starts (as RK4 does); the error is that of a
    fixed step across the Coulomb jumps."""
    res, th = run(paper5, 1e-3, stick_events=np.False_)  # (NumPy's booleans as Python's)
    assert res.stats["events_located"] == 0 and res.stats["stick_events"] is False
    assert error_deg(th, ref) >= 0.05  # measured: 0.21 deg


def test_samples_do_not_change_the_run(paper5):
    """The output grid must not steer the stick decisions (before events, sampling every 5 ms instead of
    10 ms moved joint 6 by 0.5 deg: the decisions read the last evaluation's joint states)."""
    _, a = run(paper5, 1e-3, t_end=1.0)
    _, b = run(paper5, 1e-3, t_end=1.0, sample_dt=0.005)
    assert np.abs(a - b[::2]).max() <= 1e-9  # measured: 1e-12 rad


def test_structural_matrix_with_events(paper5, ref):
    """With the modes locked the structural iteration matrix converges with friction too (the same
    steps to newton_tol, fewer evaluations)."""
    res, th = run(paper5, 1e-3, newton_matrix="structural")
    assert error_deg(th, ref) <= 0.005  # measured: 0.0019 deg
    assert res.stats["iteration_matrices"] == 0


@pytest.mark.parametrize("kw, name", [(dict(stick_events="yes"), "stick_events"),
                                      (dict(stick_events=1), "stick_events"),
                                      (dict(stick_events=True, method="rk4"), "stick_events")])
def test_bad_stick_events(paper5, kw, name):
    r, _ = paper5
    args = dict(dt=1e-3, method="implicit") | kw
    with pytest.raises(ModelError) as err:
        flexspace.simulate(r, 0.01, **args)
    msg = str(err.value)
    assert msg.startswith(f"{name}:") and "\n" not in msg, msg


def test_scenario_key():
    from flexspace.io import scenario

    sc = scenario.load_scenario("paper-4.2-friction")
    data = tomllib.loads(sc.text)
    data.update(duration=0.2, variants=[])
    data["integrator"].update(method="implicit", dt=1e-3, sample_dt=0.01, stick_events=False)
    run_ = scenario.run_scenario(scenario.scenario_from_dict(data, "4.2 no events", sc.text))[0]
    assert run_.result.ok and run_.result.stats["stick_events"] is False
    data["integrator"].update(method="rk4")
    with pytest.raises(ModelError, match="integrator.stick_events: not used by method 'rk4'"):
        scenario.scenario_from_dict(data, "4.2 rk4", sc.text)
