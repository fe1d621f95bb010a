"""Bad input never gets through (issue 17), fifth probe: a boolean among the numbers of a list (NumPy reads
``[True, 0, 0]`` as floats), the friction loop's relative tolerance and max_speed beyond their meaning, initial
speeds a run stops at, a deformation the modes cannot represent blamed on the joints, quaternion helpers fed a
zero quaternion, control characters in command-line values and in the file names of scenario and sweep files,
options that did nothing (``linearize --friction on`` without friction joints), a pipe in place of a result file
(plot, view, fit and run hung on it), and sweep names that look like another. Each case asserts that the one-line
message names the argument (or file, or key) and the rule."""

from __future__ import annotations

import os
import threading
import time

import numpy as np
import pytest

import flexspace
from flexspace.analysis import jacobian, linearize
from flexspace.app.cli import main as cli
from flexspace.errors import ModelError, OutputError
from flexspace.io import results, viewer
from flexspace.simulation import control, inputs, trajectory
from flexspace.simulation.stepper import Stepper

from test_bad_input import free_robot, small_robot, toml
from test_bad_input_runs2 import arm_scenario


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("probe5")
    (d / "arm.toml").write_text(toml(small_robot()))
    (d / "free.toml").write_text(toml(free_robot()))
    (d / "s.toml").write_text(toml(arm_scenario()))
    return d


@pytest.fixture(scope="module")
def result(files):
    assert cli(["run", str(files / "s.toml"), "--no-plots", "-o", str(files / "res")]) == 0
    return files / "res" / "s-main.nc"


def _one_line(call, exc=ModelError, limit=500):
    """The message of ``exc`` raised by ``call``, asserted one line and under ``limit`` characters."""
    with pytest.raises(exc) as e:
        call()
    msg = str(e.value)
    assert "\n" not in msg and len(msg) < limit, msg
    return msg


def _b(n):
    return [True] + [0.0] * (n - 1)


MIXED = [  # each was accepted, the boolean read as 1.0
    ("simulate q0", lambda r, f: flexspace.simulate(r, 0.01, dt=1e-3, q0=[True] + [0] * (r.nq - 1), check_only=True),
     "q0: expected 9 real numbers, got booleans among the numbers"),
    ("simulate v0 np.True_", lambda r, f: flexspace.simulate(r, 0.01, dt=1e-3, v0=[0.0] * (r.nv - 1) + [np.True_],
                                                             check_only=True), "v0: expected 9 real numbers, got booleans"),
    ("constant inputs", lambda r, f: flexspace.simulate(r, 0.01, dt=1e-3, inputs=_b(r.nv), check_only=True),
     "inputs: expected 9 real numbers, got booleans among the numbers"),
    ("callable output", lambda r, f: flexspace.simulate(r, 0.002, dt=1e-3, inputs=lambda t, q, v: _b(r.nv)),
     "the input callable's output at t = 0 s: expected 9 real numbers, got booleans among the numbers"),
    ("forward_dynamics u", lambda r, f: r.forward_dynamics(r.neutral(), np.zeros(r.nv), [False] * (r.nv - 1) + [1.0]),
     "u: expected 9 real numbers, got booleans among the numbers"),
    ("point at", lambda r, f: r.point("arm", (0.5, False, 0), r.neutral()),
     "point('arm', at): expected 3 real numbers, got booleans among the numbers"),
    ("Stepper.step u", lambda r, f: Stepper(r, 1e-3).step(_b(r.nv)), "u: expected 9 real numbers, got booleans"),
    ("Quintic q0", lambda r, f: trajectory.Quintic([True, 0.0], [1.0, 1.0], 1.0),
     "trajectory.q0: expected real numbers, got booleans among the numbers"),
    ("table values", lambda r, f: inputs.table([0.0, 1.0], [[True], [0.5]]),
     "table: values: expected real numbers, one row per time, got booleans among the numbers"),
    ("linearize v", lambda r, f: linearize.linearize(r, v=_b(r.nv)), "v: expected 9 real numbers, got booleans"),
    ("point_jacobian at", lambda r, f: jacobian.point_jacobian(f, "arm", [True, 0, 0], f.neutral()),
     "point('arm', at): expected 3 real numbers, got booleans among the numbers"),
    ("None in q", lambda r, f: r.forward_dynamics([None] + [0.0] * (r.nq - 1), np.zeros(r.nv)),
     "q: expected 9 real numbers, got None among them"),  # was "q[0] ('hub.motor'): must be a finite number, got nan"
]


@pytest.mark.parametrize("call, expected", [c[1:] for c in MIXED], ids=[c[0] for c in MIXED])
def test_a_boolean_among_numbers_is_refused(arm, free, call, expected):
    assert expected in _one_line(lambda: call(arm, free))


def test_lists_of_numbers_and_of_booleans_keep_their_behaviour(arm):
    assert arm.forward_dynamics([0.0] * arm.nq, [0] * arm.nv, (0.0,) * arm.nv).shape == (arm.nv,)
    assert "got booleans" in _one_line(lambda: trajectory.Quintic([True], [1.0], 1.0))


TOLERANCES = [  # a relative tolerance of 1 or more stopped the friction loop at its first iterate, status ok
    ("simulate friction_tol", lambda r: flexspace.simulate(r, 0.01, dt=1e-3, friction_tol=0.5 * 2, check_only=True),
     "friction_tol: the friction loop's tolerance is relative to the largest friction torque and must be < 1, got 1"),
    ("simulate friction_tol 1e10", lambda r: flexspace.simulate(r, 0.01, dt=1e-3, friction_tol=1e10, check_only=True),
     "friction_tol: the friction loop's tolerance is relative"),
    ("Stepper friction_tol", lambda r: Stepper(r, 1e-3, friction_tol=2.0), "friction_tol: the friction loop's tolerance"),
    ("batch tol", lambda r: r.forward_dynamics_batch(r.neutral()[None], np.zeros((1, r.nv)), friction="implicit", tol=1.0),
     "tol: the friction loop's tolerance is relative"),
    ("friction_dynamics tol", lambda r: r.friction_dynamics(r.neutral(), np.zeros(r.nv), tol=5.0),
     "tol: the friction loop's tolerance is relative"),
    ("prescribed_dynamics tol", lambda r: r.prescribed_dynamics(r.neutral(), np.zeros(r.nv), None, {}, tol=1.0),
     "prescribed_dynamics: tol: the friction loop's tolerance"),
    ("simulate max_speed", lambda r: flexspace.simulate(r, 0.01, dt=1e-3, max_speed=1e16, check_only=True),
     "max_speed: 1e+16 is beyond 1e+15 in magnitude"),
    ("Stepper max_speed", lambda r: Stepper(r, 1e-3, max_speed=1e300), "max_speed: 1e+300 is beyond 1e+15"),
]


@pytest.mark.parametrize("call, expected", [c[1:] for c in TOLERANCES], ids=[c[0] for c in TOLERANCES])
def test_tolerances_and_limits_beyond_their_meaning_are_refused(arm, call, expected):
    assert expected in _one_line(lambda: call(arm))


def test_tolerances_and_limits_in_range_still_run(arm):
    assert flexspace.simulate(arm, 0.01, dt=1e-3, friction_tol=1e-6, max_speed=1e15, check_only=True) is None


def test_initial_speeds_above_max_speed_are_refused_before_the_run(arm, files, capsys):
    """The run failed at its first step ('exceeded the blow-up limit'), after check said ok."""
    v0 = [2e4] + [0.0] * (arm.nv - 1)
    rule = "v0[0] ('hub.motor'): 20000 is above max_speed = 10000, the speed at which a run stops as blown up"
    assert rule in _one_line(lambda: flexspace.simulate(arm, 0.01, dt=1e-3, v0=v0, check_only=True))
    assert rule in _one_line(lambda: Stepper(arm, 1e-3, v0=v0))
    assert flexspace.simulate(arm, 0.01, dt=1e-3, v0=v0, max_speed=1e5, check_only=True) is None
    sc = arm_scenario()
    sc["initial"] = {"v": {"hub.motor": 2e4}}
    (files / "fast.toml").write_text(toml(sc))
    assert cli(["check", str(files / "fast.toml")]) == 2
    assert "fast.toml: initial.v[0] ('hub.motor'): 20000 is above max_speed" in capsys.readouterr().err


def test_a_deformation_the_modes_cannot_represent_is_named_not_the_joints(arm):
    """The message said the coordinates hub.motor, hub.deflection, arm.iface_y1 do not move mass independently."""
    q = arm.neutral()
    q[arm.q_index("arm.mode_y1")] = 1e10
    msg = _one_line(lambda: flexspace.simulate(arm, 0.01, dt=1e-3, q0=q, check_only=True))
    assert "q0: the mass matrix Z is singular at this deformation and regular with the modal coordinates at 0" in msg
    assert "'arm.mode_y1' = 1e+10" in msg and "beam 'arm' is deflected" in msg, msg


QUATERNIONS = [  # a zero quaternion gave zeros or NaN; a wrong length a ValueError of unpacking
    (lambda: control.attitude_error([0, 0, 0, 0], [1, 0, 0, 0]), "attitude_error: q_desired: a quaternion of norm 0"),
    (lambda: control.attitude_error([1, 0, 0, 0], [np.nan, 0, 0, 0]), "attitude_error: q: a quaternion must be finite"),
    (lambda: control.attitude_error([1, 0, 0], [1, 0, 0, 0]), "expected a quaternion of 4 numbers (w, x, y, z), got shape (3,)"),
    (lambda: control.euler_xyz([0, 0, 0, 0]), "euler_xyz: q: a quaternion of norm 0 is no attitude"),
    (lambda: control.euler_xyz([1, 0]), "euler_xyz: q: expected a quaternion of 4 numbers"),
    (lambda: control.quat_multiply([1, 0, 0], [1, 0, 0, 0]), "quat_multiply: a: expected a quaternion of 4 numbers"),
    (lambda: control.quat_multiply([True, 0, 0, 0], [1, 0, 0, 0]), "quat_multiply: a: expected quaternions"),
]


@pytest.mark.parametrize("call, expected", QUATERNIONS)
def test_quaternion_helpers_name_a_bad_quaternion(call, expected):
    assert expected in _one_line(call)


def test_quaternion_helpers_still_compute():
    assert np.allclose(control.quat_multiply([1, 0, 0, 0], [0, 1, 0, 0]), [0, 1, 0, 0])
    assert np.allclose(control.attitude_error([1, 0, 0, 0], [np.cos(0.1), 0, 0, np.sin(0.1)]), [0, 0, -0.2])
    assert control.euler_xyz(np.array([[1, 0, 0, 0.0], [0, 1, 0, 0]])).shape == (2, 3)


def test_trajectory_and_controller_arguments_found_by_the_fifth_probe(arm):
    g = lambda t: (np.zeros((np.size(t), 1)),) * 3  # noqa: E731
    for n in (True, 1.0, 1.9):  # True and 1.9 were taken as 1
        assert "trajectory: n, the number of coordinates of the path, must be an integer >= 1" in _one_line(
            lambda: trajectory.JointPath(g, n))
    assert trajectory.JointPath(g, 1).n == 1
    assert "Waypoints.points: must be real numbers in rows of one length" in _one_line(  # a ValueError of NumPy
        lambda: trajectory.Waypoints([[0.0], [1.0, 2.0]], [0.0, 1.0]))
    assert "limits: every saturation limit is 0: the controller would apply nothing" in _one_line(
        lambda: control.JointPD(arm, trajectory.Quintic([0.0], [0.1], 1.0), limits=[0.0]))
    control.JointPD(arm, trajectory.Quintic([0.0], [0.1], 1.0), limits=[1.0] + [0.0] * (arm.nv - 1))
    for fps in (0.0, np.nan):  # ZeroDivisionError, ValueError
        assert "max_fps: must be a real number > 0" in _one_line(lambda: viewer.frame_indices(np.array([0.0, 1.0]), fps))


def test_linearize_friction_on_needs_friction_joints(free, files, capsys):
    """It linearised without friction and titled the model '(friction on)'."""
    assert "linearize: friction = 'on': the robot has no friction joints" in _one_line(
        lambda: linearize.linearize(free, friction="on"))
    assert cli(["linearize", str(files / "free.toml"), "--friction", "on"]) == 2
    err = capsys.readouterr().err
    assert "--friction on: " in err and "has no friction joints" in err and err.count("\n") == 1, err


@pytest.mark.parametrize("argv, expected", [
    (["info", "a\nb.toml"], "ROBOT: 'a\\nb.toml' holds the control character '\\n'"),  # was 'error: a (and 1 more ...'
    (["export", "{d}/arm.toml", "-o", "{d}/a\nb.urdf"], "-o: '{d}/a\\nb.urdf' holds the control character"),  # written
    (["modes", "{d}/arm.toml", "--at", "hub=10\r"], "--at: 'hub=10\\r' holds the control character '\\r'"),
    (["export", "{d}/arm.toml", "-o", "{d}"], "{d}: is a directory; give the file to write (e.g. {d}/robot.urdf)"),
    (["export", "{d}/arm.toml", "-o", "{d}/x"], "give -f urdf or -f mjcf"),  # it said format='urdf'
], ids=["newline in a file argument", "newline in -o", "CR in --at", "export -o DIR", "export without suffix"])
def test_cli_values_are_one_line_and_named_as_given(files, argv, expected, capsys):
    assert cli([a.format(d=files) for a in argv]) == 2
    err = capsys.readouterr().err
    assert expected.format(d=files) in err and err.count("\n") == 1, err
    assert not (files / "a\nb.urdf").exists()


def test_a_toml_file_with_quoted_keys_given_as_a_record_or_table_is_named(files, capsys):
    """'"name" = "s"' was read as a CSV: 'no time column', '1 comma-separated fields, expected 2'."""
    assert cli(["fit", str(files / "arm.toml"), str(files / "s.toml"), "--param", "joints.hub.stiffness"]) == 2
    assert "s.toml: a TOML or XML file, not a CSV record" in capsys.readouterr().err
    sc = arm_scenario()
    sc["inputs"] = {"type": "table", "table": "arm.toml"}
    (files / "tab.toml").write_text(toml(sc))
    assert cli(["check", str(files / "tab.toml")]) == 2
    assert "inputs.table: " in (err := capsys.readouterr().err) and "arm.toml' is a TOML file" in err, err


@pytest.mark.parametrize("key, value", [("robot", "arm.toml\n"), ("robot", "arm\0.toml")], ids=["newline", "NUL"])
def test_file_names_in_a_scenario_refuse_control_characters(files, key, value, capsys):
    """'arm.toml\\n' split the message in two ('unknown preset 'arm.toml (and 1 more problems)'); a NUL was invisible."""
    sc = arm_scenario()
    sc[key] = value
    (files / "cc.toml").write_text(toml(sc))
    assert cli(["check", str(files / "cc.toml")]) == 2
    err = capsys.readouterr().err
    assert f"cc.toml: {key}: {value!r} holds the control character" in err and err.count("\n") == 1, err


def _unblock(path, stop):
    """Open the pipe ``path`` for writing whenever a reader waits on it (then close it): a read of it that the
    code under test should not have made ends instead of hanging the test."""
    while not stop.is_set():
        try:
            os.close(os.open(path, os.O_WRONLY | os.O_NONBLOCK))
        except OSError:
            pass
        time.sleep(0.05)


@pytest.fixture
def pipe(tmp_path):
    made = []

    def make(path):
        os.mkfifo(path)
        stop = threading.Event()
        threading.Thread(target=_unblock, args=(path, stop), daemon=True).start()
        made.append(stop)
        return path

    yield make
    for stop in made:
        stop.set()


def test_a_pipe_in_place_of_a_result_file_is_named(files, result, tmp_path, pipe, capsys):
    """plot, view and fit of a pipe, and run with a pipe where its result (or CSV) goes, hung until killed."""
    r = pipe(tmp_path / "r.nc")
    assert "r.nc: not a regular file (a pipe, socket or device); give a result file (.nc)" in _one_line(
        lambda: results.load_result(r))
    assert results.is_result_file(r) is False and results.is_result_csv(r) is False
    for argv in (["plot", str(r)], ["view", str(r), "-o", str(tmp_path / "v.html")],
                 ["fit", str(files / "arm.toml"), str(r), "--param", "joints.hub.stiffness"]):
        assert cli(argv) == 2
        assert "not a regular file (a pipe, socket or device)" in capsys.readouterr().err
    (tmp_path / "out").mkdir()
    pipe(tmp_path / "out" / "s-main.nc")
    assert cli(["run", str(files / "s.toml"), "--no-plots", "-o", str(tmp_path / "out")]) == 2
    assert "s-main.nc: exists and is not a flexspace result" in capsys.readouterr().err
    (tmp_path / "out2").mkdir()
    pipe(tmp_path / "out2" / ".flexspace-written")  # no record, and no write into it
    assert cli(["run", str(files / "s.toml"), "--no-plots", "-o", str(tmp_path / "out2")]) == 0
    assert (tmp_path / "out2" / "s-main.nc").is_file()
    capsys.readouterr()


def test_a_pipe_as_a_sweeps_definition_is_refused(files, tmp_path, pipe):
    from flexspace.app import sweep

    out = tmp_path / "sw"
    out.mkdir()
    pipe(out / "sweep.json")
    with pytest.raises(OutputError, match="sweep.json: not a regular file"):
        sweep.claim_directory(out, {"sweep": "sw", "definition": "x"}, resume=False, overwrite=False)


def test_view_names_the_label_an_edited_result_changed(result, tmp_path):
    ds = results.load_result(result)
    ds = ds.assign_coords(q_coord=[f"x{i}" for i in range(ds.q_coord.size)])
    bad = results.save(ds, tmp_path / "edited.nc")
    msg = _one_line(lambda: viewer.view(bad, tmp_path / "e.html"))
    assert "q_coord[0] is 'x0', the robot's is 'hub.motor'" in msg, msg  # it said '9 labels, the robot has 9'


@pytest.mark.parametrize("name", ["\u202esw", " sw", "sw\u200b"])
def test_a_sweep_name_that_looks_like_another_is_refused(files, name, capsys):
    (files / "sw.toml").write_text(f'name = "{name}"\nscenario = "s.toml"\nmetrics = ["max_deflection"]\n\n'
                                   '[[parameters]]\nname = "k"\nkey = "joints.hub.stiffness"\nvalues = [300.0, 400.0]\n')
    assert cli(["check", str(files / "sw.toml")]) == 2
    assert "sw.toml: name: sweep name " in capsys.readouterr().err


def test_warmup_help_lists_only_jobs_there_are(capsys):
    with pytest.raises(SystemExit):
        cli(["warmup", "--help"])
    out = capsys.readouterr().out
    assert "paper-controller" in out and "realisable" not in out, out


@pytest.mark.parametrize("n, basis, expected", [
    (True, None, "with_modes: n must be an integer mode count in [1, 20] per plane, not True"),
    (2.5, None, "not 2.5"), (0, None, "not 0"), (100, None, "not 100"),
    (2, "bogus", "with_modes: basis must be one of interface, craig-bampton, cantilever or None, not 'bogus'"),
])
def test_with_modes_checks_its_count_and_basis(n, basis, expected):
    """They were written into the dict as they came (modes_y = True, 2.5, 100, basis 'bogus')."""
    from flexspace.analysis import convergence

    assert expected in _one_line(lambda: convergence.with_modes(small_robot(), n, basis))
    assert "data must be a robot dict" in _one_line(lambda: convergence.with_modes([1], 2))  # a TypeError
    assert convergence.with_modes(small_robot(), 3)["bodies"][0]["modes_y"] == 3


def test_a_link_in_the_output_directory_to_the_scenario_is_named(files, tmp_path, capsys):
    """A symbolic link in -o named as the run's result and pointing at the scenario file: the file was kept,
    but the message blamed the scenario's name/variants. It names the link now, and the scenario is intact."""
    scenario = tmp_path / "s.toml"
    scenario.write_text((files / "s.toml").read_text().replace('robot = "arm.toml"', f'robot = "{files / "arm.toml"}"'))
    before = scenario.read_bytes()
    out = tmp_path / "o"
    out.mkdir()
    (out / "s-main.nc").symlink_to(scenario)
    assert cli(["run", str(scenario), "-o", str(out), "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert f"{out / 's-main.nc'}: is a symbolic link to {scenario.resolve()}, outside the output directory" in err, err
    assert err.count("\n") == 1 and scenario.read_bytes() == before
