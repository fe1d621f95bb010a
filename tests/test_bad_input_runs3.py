"""Bad input never gets through (issue 17), the runs family, third probe: scenario options that only
simulate used to refuse (after other variants had run), SciPy runs that blew up or asked for more than
double precision, options of a friction loop the run does not have, and friction modes asked of a robot
without friction joints. Each case asserts the one-line message names the file (or argument), the key
and the rule."""

from __future__ import annotations


import numpy as np
import pytest

import flexspace
from flexspace.app.cli import main as cli
from flexspace.errors import ModelError
from flexspace.io import scenario
from flexspace.simulation import control, trajectory
from flexspace.simulation.stepper import Stepper

from test_bad_input import free_robot, small_robot, toml
from test_bad_input_runs2 import arm_scenario, with_


def frictionless_robot() -> dict:
    d = small_robot()
    d["joints"][0].pop("friction")
    return d


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("runs3")
    (d / "arm.toml").write_text(toml(small_robot()))
    (d / "plain.toml").write_text(toml(frictionless_robot()))
    (d / "free.toml").write_text(toml(free_robot()))
    return d


@pytest.fixture(scope="module")
def plain():
    return flexspace.robot_from_dict(frictionless_robot())


def prepared(data, d):
    sc = scenario.scenario_from_dict(data, "s.toml", "", d)
    for v in sc.spec.variants or [None]:
        scenario.prepare(sc, v)
    return sc


TWO_FRICTIONS = [{"name": "a", "friction": "implicit"}, {"name": "b", "friction": "off"}]

SCENARIO_CASES = [
    # simulate refused these only when the variant's turn came, after the other variants had run and written
    (with_(with_(arm_scenario(), ("integrator", "kink_substeps"), 4), ("variants",), TWO_FRICTIONS),
     "s.toml: variants 'b': integrator.kink_substeps = 4: the run has no friction kinks to refine (friction = 'off')"),
    (with_(with_(arm_scenario(), ("robot",), "plain.toml"), ("integrator",),
           {"method": "implicit", "dt": 1e-3, "sample_dt": 2e-3, "stick_events": True}),
     "s.toml: integrator.stick_events = True: the run has no stick-slip events to locate (the robot has no friction joints)"),
    (with_(arm_scenario(), ("integrator",), {"method": "implicit", "dt": 1e-3, "sample_dt": 2e-3, "newton_tol": 1e-15}),
     "s.toml: integrator.newton_tol: 1e-15 is below the round-off"),
    # stick_events = false with the loop off: nothing to leave unlocated
    (with_(arm_scenario(), ("integrator",), {"method": "implicit", "dt": 1e-3, "sample_dt": 2e-3,
                                             "friction": "off", "stick_events": False}),
     "s.toml: integrator.stick_events = false: integrator.friction = 'off' has no stick-slip events"),
    # the trajectory's duration named by its key, in the schema's range
    (with_(arm_scenario(), ("inputs",), {"type": "controller", "controller": {"type": "pd"},
                                         "trajectory": {"kind": "trapezoidal", "duration": 1e-12, "targets": [0.1]}}),
     "s.toml: inputs.trajectory.duration: Input should be greater than or equal to 0.000000001"),
    (with_(arm_scenario(), ("inputs", "phase_deg"), 1e12),
     "s.toml: inputs.phase_deg: Input should be less than or equal to 3600"),
    # two variants that differ only in name run the same thing twice
    (with_(arm_scenario(), ("variants",), [{"name": "a", "friction": "off"}, {"name": "b", "friction": "off"}]),
     "s.toml: variants[1] ('b') is the same run as variants[0] ('a')"),
    # joints = 'rigid' on a robot without flexible joints changes nothing
    (with_(with_(arm_scenario(), ("robot",), "free.toml"), ("variants",), [{"name": "r", "joints": "rigid"}]),
     "s.toml: variants 'r'.joints = 'rigid': the robot has no flexible joint to make rigid"),
    # friction compensation asked on a robot with no friction to compensate
    (with_(with_(arm_scenario(), ("robot",), "plain.toml"), ("inputs",),
           {"type": "controller", "controller": {"type": "realisable", "friction_compensation": True},
            "trajectory": {"duration": 0.01, "targets": [0.1]}}),
     "s.toml: inputs.controller.friction_compensation = true: the robot has no friction joints"),
]


@pytest.mark.parametrize("data,rule", SCENARIO_CASES)
def test_scenario_rules(data, rule, files):
    with pytest.raises(ModelError) as e:
        prepared(data, files)
    assert rule in str(e.value) and "\n" not in str(e.value), str(e.value)


def test_no_variant_runs_before_a_later_one_is_refused(files, tmp_path, capsys):
    """`run` checks every variant's run first: variant 'b' (friction off with kink_substeps) used to fail
    after 'a' had run and written its result file."""
    data = with_(with_(arm_scenario(), ("integrator", "kink_substeps"), 4), ("variants",), TWO_FRICTIONS)
    (files / "k.toml").write_text(toml(data))
    out = tmp_path / "o"
    assert cli(["run", str(files / "k.toml"), "-o", str(out), "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert "variants 'b': integrator.kink_substeps = 4" in err and "Traceback" not in err, err
    assert not out.exists() or not list(out.iterdir())
    assert cli(["check", str(files / "k.toml")]) == 2  # and check says so too (it said ok)


def test_a_scenario_that_is_fine_still_checks_and_runs(files):
    sc = prepared(with_(arm_scenario(), ("variants",), TWO_FRICTIONS), files)
    runs = scenario.run_scenario(sc)
    assert [r.result.status for r in runs] == ["ok", "ok"]


# ---- the SciPy methods


def test_scipy_blow_up_is_a_failed_result_with_the_cause(plain):
    """rtol = 0.5 (accepted, below 1) lets DOP853's trial steps blow the state past 1e15: that was reported
    as a bad argument (exit 2, no result); now it is a failed run that keeps its samples."""
    u = np.zeros(plain.nv)
    u[0] = 5.0
    res = flexspace.simulate(plain, 0.5, inputs=u, method="DOP853", rtol=0.5, atol=0.5, friction="off")
    assert not res.ok, res.message  # (measured: it blows up)
    assert "blew up" in res.message or "non-finite" in res.message or "exceeded" in res.message, res.message
    assert res.t.size >= 1


@pytest.mark.parametrize("kw,rule", [
    (dict(rtol=10.0), "rtol: 10 allows an error as large as the solution itself; it must be below 1"),
    (dict(atol=10.0), "atol: 10 m or rad allows an error of a whole metre or radian; it must be below 1"),
    (dict(atol=np.inf), "atol: must be a finite number"),
])
def test_scipy_tolerances_out_of_range(kw, rule, plain):
    with pytest.raises(ModelError, match=rule.replace("(", r"\(").replace(")", r"\)")):
        flexspace.simulate(plain, 0.01, method="DOP853", friction="off", **kw)


def test_scipy_too_tight_says_why(plain):
    res = flexspace.simulate(plain, 0.01, method="DOP853", friction="off", atol=1e-300, rtol=MIN_RTOL_X10)
    assert not res.ok, res.message  # (measured: SciPy cannot meet it)
    assert "double precision" in res.message or "spacing" in res.message, res.message


MIN_RTOL_X10 = 10 * 100 * np.finfo(float).eps


# ---- options of a friction loop the run does not have, friction modes without friction joints


@pytest.mark.parametrize("kw,rule", [
    (dict(friction="off", friction_tol=1e-3), "friction_tol: not used: the run has no friction loop (friction = 'off')"),
    (dict(friction="off", friction_maxit=3), "friction_maxit: not used: the run has no friction loop"),
    (dict(friction="off", strict_friction=True), "strict_friction: not used: the run has no friction loop"),
    (dict(friction_maxit=10**12), "friction_maxit: must be an integer in [1, 1e+09]"),
    (dict(friction_maxit=2.5), "friction_maxit: must be an integer in [1, 1e+09]"),
    (dict(method="implicit", friction_maxit=10**12), "friction_maxit: must be an integer in [1, 1e+09]"),
])
def test_simulate_friction_loop_options(kw, rule, arm):
    with pytest.raises(ModelError) as e:
        flexspace.simulate(arm, 0.002, dt=1e-3, **kw)
    assert rule in str(e.value), str(e.value)


def test_friction_loop_options_on_a_frictionless_robot(plain):
    with pytest.raises(ModelError, match="friction_tol: not used: the run has no friction loop \\(the robot has no"):
        flexspace.simulate(plain, 0.002, dt=1e-3, friction_tol=1e-6)


@pytest.mark.parametrize("call", [
    lambda r: flexspace.simulate(r, 0.002, dt=1e-3, friction="implicit"),
    lambda r: flexspace.simulate(r, 0.002, dt=1e-3, friction="lagged"),
    lambda r: Stepper(r, 1e-3, friction="implicit"),
    lambda r: r.prescribed_dynamics(r.neutral(), np.zeros(r.nv), None, {r.v_labels[0]: 1.0}, friction="implicit"),
    lambda r: r.forward_dynamics_batch(np.tile(r.neutral(), (2, 1)), np.zeros((2, r.nv)), friction="implicit"),
])
def test_friction_modes_need_friction_joints(call, plain):
    with pytest.raises(ModelError, match="'(implicit|lagged)': the robot has no friction joints"):
        call(plain)


def test_batch_loop_options_with_friction_off(arm):
    Q, V = np.tile(arm.neutral(), (2, 1)), np.zeros((2, arm.nv))
    with pytest.raises(ModelError, match="tol: not used with friction = 'off'"):
        arm.forward_dynamics_batch(Q, V, tol=1e-3)
    with pytest.raises(ModelError, match="maxit: not used with friction = 'off'"):
        arm.forward_dynamics_batch(Q, V, maxit=7)
    assert np.isfinite(arm.forward_dynamics_batch(Q, V, friction="implicit", tol=1e-10)).all()


def test_bristle_states_need_a_lugre_joint(arm):
    q, v = arm.neutral(), np.zeros(arm.nv)
    with pytest.raises(ModelError, match="bristle: no friction joint of this robot has the LuGre law"):
        arm.friction_torques(q, v, np.zeros(arm.nv), bristle=np.ones(1))


def test_a_group_controlled_twice(arm):
    tr = trajectory.Quintic(np.zeros(1), np.full(1, 0.01), 0.01)
    with pytest.raises(ModelError, match="controlled: 'joints' is controlled twice"):
        control.PaperComputedTorque(arm, tr, controlled=("joints", "joints"))


def test_check_only_runs_nothing(arm):
    assert flexspace.simulate(arm, 0.002, dt=1e-3, check_only=True) is None
    with pytest.raises(ModelError, match="check_only: True or False"):
        flexspace.simulate(arm, 0.002, dt=1e-3, check_only="yes")


@pytest.mark.parametrize("name,rule", [
    ("k\nx", "parameter name 'k\\nx': holds the invisible or control character U+000A"),
    ("k\u200b", "holds the invisible or control character U+200B"),
    (" k", "parameter name ' k': begins or ends with white space"),
])
def test_a_sweep_parameter_name_is_one_visible_line(name, rule):
    """A parameter name is a column of index.csv: 'k\\nx' split its header over two lines."""
    from flexspace.app import sweep

    with pytest.raises(ValueError) as e:
        sweep.SweepFile.model_validate({"name": "w", "scenario": "s", "parameters": [
            {"name": name, "key": "joints.hub.stiffness", "values": [1.0]}]})
    assert rule in str(e.value), str(e.value)


def test_run_no_plots_says_the_animation_is_not_written(files, tmp_path, capsys):
    """A scenario with animation = true run with --no-plots wrote no GIF and said nothing."""
    (files / "a.toml").write_text(toml(with_(arm_scenario(), ("animation",), True)))
    assert cli(["run", str(files / "a.toml"), "-o", str(tmp_path / "o"), "--no-plots"]) == 0
    assert "note: --no-plots: the scenario's animation (animation = true) is not written either" in capsys.readouterr().out
    assert not list((tmp_path / "o").glob("*.gif"))
