"""Bad input never gets through (issue 17), fourth probe: NumPy and Python values a float conversion
mishandles (integers beyond a float, masked entries, dates, structured records, one number for an
array), outputs through a symbolic-link loop, command-line numbers Python reads and a file would not
(``1_0``), a sweep's finished runs that the driver had not recorded when Ctrl-C came, a sweep file
without its parameters, and names too long to print. Each case asserts the one-line message names the
argument (or file) and the rule."""

from __future__ import annotations

import numpy as np
import pytest

import flexspace
from flexspace.analysis import identify, jacobian, linearize, modes
from flexspace.app import sweep
from flexspace.app.cli import main as cli
from flexspace.errors import ModelError, OutputError
from flexspace.io import atomic
from flexspace.simulation import control, inputs, trajectory
from flexspace.simulation.stepper import Stepper

from test_bad_input import small_robot, toml
from test_bad_input_runs2 import arm_scenario

HUGE = 10**400  # no float holds it: float(HUGE) raises OverflowError


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("probe4")
    (d / "arm.toml").write_text(toml(small_robot()))
    (d / "s.toml").write_text(toml(arm_scenario()))
    return d


def _record():
    t = np.arange(5) * 0.01
    return identify.Record(t, np.zeros((5, 1)), np.zeros((5, 1)), ["hub"])


HUGE_CASES = [
    ("forward_dynamics q", lambda r, f: r.forward_dynamics([HUGE] + [0] * (r.nq - 1), np.zeros(r.nv), np.zeros(r.nv)),
     "q[0]: a number of 401 digits is beyond 1e+15"),
    ("forward_dynamics_batch u", lambda r, f: r.forward_dynamics_batch(r.neutral()[None], np.zeros((1, r.nv)),
                                                                       [[HUGE] + [0] * (r.nv - 1)]),
     "u[0, 0]: a number of 401 digits is beyond 1e+15"),
    ("simulate t_end", lambda r, f: flexspace.simulate(r, HUGE, dt=1e-3, check_only=True),
     "t_end: a number of 401 digits is beyond 1e+15"),
    ("simulate dt", lambda r, f: flexspace.simulate(r, 0.02, dt=HUGE, check_only=True),
     "dt: a number of 401 digits is beyond 1e+15"),
    ("simulate friction_maxit", lambda r, f: flexspace.simulate(r, 0.02, dt=1e-3, friction_maxit=HUGE, check_only=True),
     "friction_maxit: must be an integer in [1, 1e+09], not 1000000000000000"),
    ("simulate kink_substeps", lambda r, f: flexspace.simulate(r, 0.02, dt=1e-3, kink_substeps=HUGE, check_only=True),
     "kink_substeps: must be an integer in [1, 1000], not 10000000000000000"),
    ("simulate newton_maxit", lambda r, f: flexspace.simulate(r, 0.02, method="implicit", dt=1e-3, newton_maxit=HUGE,
                                                              check_only=True),
     "newton_maxit: at most 10000 Newton iterations per attempt (a step that has not converged by then will not), "
     "not 10000000"),
    ("simulate a callable's output", lambda r, f: flexspace.simulate(r, 0.002, dt=1e-3,
                                                                     inputs=lambda t, q, v: [HUGE] + [0] * (r.nv - 1)),
     "the input callable's output at t = 0 s[0]: a number of 401 digits is beyond 1e+15"),
    ("Stepper dt", lambda r, f: Stepper(r, HUGE), "dt: a number of 401 digits is beyond 1e+15"),
    ("prescribed_dynamics", lambda r, f: r.prescribed_dynamics(r.neutral(), np.zeros(r.nv), np.zeros(r.nv),
                                                               {"hub.motor": HUGE}),
     "prescribed_dynamics: accelerations['hub.motor']: a number of 401 digits is beyond 1e+15"),
    ("linearize step", lambda r, f: linearize.linearize(r, friction="on", step=HUGE),
     "linearize: step must be a number in [1e-06, 0.1]"),
    ("linearize q", lambda r, f: linearize.linearize(r, [HUGE] + [0] * (r.nq - 1)), "q[0]: a number of 401 digits"),
    ("system_modes rigid_tol", lambda r, f: modes.system_modes(r, rigid_tol=HUGE),
     "system_modes: rigid_tol must be a number in (0, 1), got 1000000"),
    ("pose", lambda r, f: modes.pose(r, {"hub": HUGE}), "a number of 401 digits is beyond 1e+15"),
    ("generalized_jacobian at", lambda r, f: jacobian.generalized_jacobian(f, "arm", [HUGE, 0, 0], f.neutral()),
     "[0]: a number of 401 digits is beyond 1e+15"),
    ("fit bounds", lambda r, f: identify.fit(small_robot(), _record(), ["joints.hub.stiffness"], bounds=(0.1, HUGE)),
     "fit: bounds must be two numbers (lo, hi), got (0.1, 1000000"),
    ("Quintic times", lambda r, f: trajectory.Quintic([0.0], [1.0], 1.0)(HUGE),
     "t: a number of 401 digits is beyond 1e+15"),
    ("Quintic goal", lambda r, f: trajectory.Quintic([0.0], [HUGE], 1.0), "trajectory.qe[0]: a number of 401 digits"),
    ("table times", lambda r, f: inputs.table([0, HUGE], [[0.0], [1.0]]), "table: t[1]: a number of 401 digits"),
    ("SineInput", lambda r, f: flexspace.simulate(r, 0.02, dt=1e-3, inputs=flexspace.SineInput([HUGE] * r.nv, 1.0),
                                                  check_only=True),
     "inputs.u0[0]: a number of 401 digits is beyond 1e+15"),
    ("sampled duration", lambda r, f: inputs.sampled(lambda t: np.zeros((len(t), 1)), HUGE, 1e-3),
     "sampled: t_end: a number of 401 digits is beyond 1e+15"),
    ("controller limits", lambda r, f: control.JointPD(
        r, trajectory.Quintic([0.0], [0.1], 1.0), control_dt=1e-3, limits=[HUGE]),
     "limits[0]: a number of 401 digits is beyond 1e+15"),
]


@pytest.mark.parametrize("call, expected", [c[1:] for c in HUGE_CASES], ids=[c[0] for c in HUGE_CASES])
def test_integers_beyond_a_float_are_the_magnitude_rule_not_an_overflow(arm, free, call, expected):
    """10**400 crashed with OverflowError (or TypeError from np.isfinite) wherever an argument became a float."""
    with pytest.raises(ModelError) as e:
        call(arm, free)
    msg = str(e.value)
    assert expected in msg and "\n" not in msg and len(msg) < 400, msg


MASKED = np.ma.masked_array(np.zeros(9), mask=[True] + [False] * 8)
NOT_NUMBERS = [
    ("masked q", lambda r: r.forward_dynamics(MASKED, np.zeros(r.nv), np.zeros(r.nv)),
     "q: expected 9 real numbers, got a masked array with 1 masked entries (a float conversion would use the values "
     "under the mask)"),
    ("masked table", lambda r: inputs.table([0.0, 1.0], np.ma.masked_array([[1.0], [2.0]], mask=[[1], [0]])),
     "table: values: expected real numbers, one row per time, got a masked array with 1 masked entries"),
    ("masked trajectory", lambda r: trajectory.Quintic(np.ma.masked_array([0.0, 1.0], mask=[1, 0]), [1.0, 1.0], 1.0),
     "trajectory.q0: expected real numbers, got a masked array with 1 masked entries"),
    ("masked pose angles", lambda r: modes.mode_sweep(r, "hub", np.ma.masked_array([0.0, 0.1], mask=[0, 1])),
     "mode_sweep: angles: expected"),
    ("dates", lambda r: r.forward_dynamics(np.zeros(9, dtype="datetime64[s]"), np.zeros(r.nv), np.zeros(r.nv)),
     "q: expected 9 real numbers, got dates"),
    ("time spans", lambda r: r.mass_matrix(np.zeros(9, dtype="timedelta64[s]")),
     "q: expected 9 real numbers, got time spans"),
    ("structured", lambda r: r.forward_dynamics(r.neutral(), np.zeros(9, dtype=[("a", float)]), np.zeros(r.nv)),
     "v: expected 9 real numbers, got structured records"),
    ("one number for q", lambda r: r.mass_matrix(np.float64(1.0)), "q: must have shape (9,), got one number (np.float64(1.0), shape ())"),
    ("a 0-d array for u", lambda r: r.forward_dynamics(r.neutral(), np.zeros(r.nv), np.array(0.0)),
     "u: must have shape (9,), got one number (array(0.), shape ())"),
]


@pytest.mark.parametrize("call, expected", [c[1:] for c in NOT_NUMBERS], ids=[c[0] for c in NOT_NUMBERS])
def test_arrays_a_float_conversion_would_misread_are_named(arm, call, expected):
    """Masked entries, dates and structured records were silently converted; one number was 'shape (1,)'."""
    with pytest.raises(ModelError) as e:
        call(arm)
    assert expected in str(e.value), str(e.value)


def test_a_float16_trajectory_duration_is_its_decimal():
    assert trajectory.Quintic([0.0], [1.0], np.float16(0.02)).t_e == 0.02  # was 0.0200042724609375
    assert trajectory.Quintic([0.0], [1.0], np.float32(0.1)).t_e == 0.1


@pytest.fixture
def loop(tmp_path):
    (tmp_path / "l1").symlink_to("l2")
    (tmp_path / "l2").symlink_to("l1")
    return tmp_path / "l1"


def test_an_output_through_a_symbolic_link_loop_is_named(loop):
    rule = "l1' is a symbolic link in a loop"
    for call in (lambda: atomic.inside(loop, "x.nc", "name"), lambda: atomic.writable_dir(loop),
                 lambda: atomic.write_text(loop / "x.txt", "x")):
        with pytest.raises(OutputError, match=rule):
            call()


@pytest.mark.parametrize("argv", [["run", "{d}/s.toml", "-o", "{l}", "--no-plots"],
                                  ["export", "{d}/arm.toml", "-o", "{l}/x.urdf"],
                                  ["modes", "{d}/arm.toml", "-o", "{l}"]], ids=["run", "export", "modes"])
def test_cli_outputs_through_a_symbolic_link_loop_are_one_line_exit_2(files, loop, argv, capsys):
    """run crashed (RuntimeError: Symlink loop, exit 1), export said 'File exists', modes 'a link to l2, which
    does not exist'."""
    rc = cli([a.format(d=files, l=loop) for a in argv])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "is a symbolic link in a loop" in err, err


@pytest.mark.parametrize("argv, expected", [
    (["modes", "{d}/arm.toml", "--at", "hub=1_0"], "--at: 'hub=1_0' is not JOINT=DEGREES with a finite number"),
    (["modes", "{d}/arm.toml", "--sweep", "hub=0:1_0:5"], "--sweep: 'hub=0:1_0:5' is not JOINT=START:STOP:STEP"),
    (["check", "{d}/arm.toml", "--convergence", "--modes", "1_0,2"], "--modes: '1_0,2' is not a comma-separated list"),
    (["check", "{d}/arm.toml", "--convergence", "--torques", "1_0"], "--torques: '1_0' is not a comma-separated list"),
], ids=["at", "sweep", "modes", "torques"])
def test_cli_numbers_follow_the_files_number_rule(files, argv, expected, capsys):
    """Python's float('1_0') and int('1_0') are 10: the command line read what a file refuses."""
    rc = cli([a.format(d=files) for a in argv])
    err = capsys.readouterr().err
    assert rc == 2 and expected in err, err


@pytest.mark.parametrize("argv, option", [(["fit", "{d}/arm.toml", "r.nc", "--param", "joints.hub.stiffness", "--dt",
                                             "1_0"], "--dt"),
                                          (["modes", "{d}/arm.toml", "--count", "0x3"], "--count"),
                                          (["view", "r.nc", "--fps", "1_00"], "--fps")], ids=["dt", "count", "fps"])
def test_cli_typed_options_follow_the_files_number_rule(files, argv, option, capsys):
    with pytest.raises(SystemExit) as e:
        cli([a.format(d=files) for a in argv])
    err = capsys.readouterr().err
    assert e.value.code == 2 and f"argument {option}: " in err and "is not" in err and "as a file writes it" in err, err


def test_a_sweep_run_written_but_not_recorded_is_recovered_from_its_file(files, tmp_path):
    """Ctrl-C between a task writing runs/runNNNN.nc and the driver recording it left a finished run out of the
    index, to be run again by --resume (and the message said 'recorded in index.csv' of an index not there)."""
    sw_file = tmp_path / "sw.toml"
    sw_file.write_text(f'name = "sw"\nscenario = "{files / "s.toml"}"\nmetrics = ["max_deflection"]\n\n'
                       '[[parameters]]\nname = "k"\nkey = "joints.hub.stiffness"\nvalues = [300.0, 400.0]\n')
    sw, sw_path = sweep.load_sweep(sw_file)
    sc = sweep.sweep_scenario(sw, sw_path)
    (tmp_path / "out" / "runs").mkdir(parents=True)
    params = {"k": 300.0}
    row = sweep.run_one(sw.model_dump(), sc.text, sc.source, str(sc.base_dir or ""), params, "run0000",
                        str(tmp_path / "out"))
    path = tmp_path / "out" / "runs" / "run0000.nc"
    got = sweep._recovered_row(path, "run0000", params)
    assert got == {"id": "run0000", "param.k": 300.0, "status": "ok", "error": "", **row}
    assert sweep._recovered_row(path, "run0000", {"k": 400.0}) is None  # another run's values
    assert sweep._recovered_row(path, "run0001", params) is None
    assert sweep._recovered_row(tmp_path / "none.nc", "run0000", params) is None


def test_a_sweep_file_without_parameters_is_named_so(tmp_path, capsys):
    """check said 'this is a sweep file ... (it has [[parameters]])' of a file that has none."""
    f = tmp_path / "sw.toml"
    f.write_text('name = "sw"\nscenario = "s.toml"\nmetrics = ["max_deflection"]\n')
    assert cli(["check", str(f)]) == 2
    err = capsys.readouterr().err
    assert "this is a sweep file, not a scenario file (it has a scenario and metrics; its [[parameters]] are missing)" in err


def test_a_name_too_long_for_a_file_is_shortened_in_its_message():
    """A 5000-character name was printed whole, a 5 kB 'one line'."""
    with pytest.raises(OutputError) as e:
        atomic.safe_name("a" * 5000, "s.toml: name")
    msg = str(e.value)
    assert "... (5000 characters) cannot be part of a file name" in msg and len(msg) < 300, msg
