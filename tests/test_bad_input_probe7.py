"""Bad input never gets through (issue 17), seventh probe (/tmp/probe7/ held the scripts: 548 cases of the batch
and stepping API, the implicit and automatic methods, contradictory scenario keys, sweeps racing, resumed after an
edit or with a hand-edited index, full and read-only file systems, closed and full standard outputs, Ctrl-C at
several moments). Each case asserts the one-line message (file or argument, key, rule) and that a valid neighbour
still computes."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import flexspace
from flexspace.errors import ModelError, OutputError

from test_bad_input import small_robot, toml
from test_bad_input_probe6 import _cli_error
from test_bad_input_probe5 import _one_line as one_line


def _one_line(call, exc=ModelError):
    return one_line(call, exc, limit=600)


# ---------------------------------------------------------------------------------------------- the Python API
def test_one_number_for_a_batch_is_named_as_one_number(arm):
    """v = 0.0 for a batch said 'must have shape (2, 9), got (1,)': one number was read as a row of one."""
    Q = np.tile(arm.neutral(), (2, 1))
    assert "v: must have shape (2, 9), got one number (0.0, shape ())" in _one_line(
        lambda: arm.forward_dynamics_batch(Q, 0.0))
    assert "q: must have shape (N, 9), got one number (1.0, shape ())" in _one_line(
        lambda: arm.friction_dynamics_batch(1.0, np.zeros((2, arm.nv))))
    assert arm.forward_dynamics_batch(Q, np.zeros((2, arm.nv))).shape == (2, arm.nv)


@pytest.mark.parametrize("tol", [1.0, 1e3, 1e20])
def test_an_error_tolerance_of_a_whole_radian_is_refused(arm, tol):
    """error_tol = 1e20 (or 1e3 in a scenario) was taken: the error control never redid a step, status ok."""
    assert f"error_tol: {tol:g} (rad or m) is a local error as large as a whole radian or metre per step" in _one_line(
        lambda: flexspace.simulate(arm, 0.01, method="implicit", dt=1e-3, error_tol=tol, check_only=True))
    assert flexspace.simulate(arm, 0.01, method="implicit", dt=1e-3, error_tol=0.5, check_only=True) is None


def test_an_error_tolerance_of_a_whole_radian_is_refused_in_a_scenario(tmp_path):
    (tmp_path / "arm.toml").write_text(toml(small_robot()))
    (tmp_path / "s.toml").write_text(toml({"name": "s", "robot": "arm.toml", "duration": 0.02,
                                           "integrator": {"method": "implicit", "dt": 1e-3, "error_tol": 1e3}}))
    msg = _one_line(lambda: flexspace.run_scenario(flexspace.load_scenario(tmp_path / "s.toml")))
    assert "s.toml: integrator.error_tol: 1000 (rad or m) is a local error as large as a whole radian" in msg, msg


def test_mode_convergence_given_a_path_says_it_takes_the_dict():
    """mode_convergence('arm.toml', ...) said '<dict>: a robot dict with 'bodies'': the path was never named."""
    from flexspace.analysis.convergence import mode_convergence

    assert ("<dict>: a robot dict with 'bodies' (as read from its TOML file) for data, not the text 'arm.toml' (a "
            "path: read the file first") in _one_line(lambda: mode_convergence("arm.toml", [1, 2], 0.01, dt=1e-3))
    assert "not a dict without a 'bodies' list" in _one_line(lambda: mode_convergence({"name": "x"}, [1, 2], 0.01))


def _quintic():
    from flexspace.simulation import trajectory

    return trajectory.Quintic([0.0], [0.1], 0.02)


def test_an_input_on_a_prescribed_coordinate_is_refused(arm):
    """A torque on the joint a motion prescribes changed nothing (its force is solved for: result.q and result.u were
    the same to round-off with and without it) and was accepted."""
    u = np.zeros(arm.nv)
    u[0] = 3.0
    assert ("inputs: 3 on 'hub.motor', which motion prescribes: the force there is solved for so that it follows its "
            "path (result.u holds it), so this input changes nothing; set it to 0 there") in _one_line(
        lambda: flexspace.simulate(arm, 0.05, dt=1e-3, friction="off", motion={"hub.motor": _quintic()}, inputs=u,
                                   check_only=True))
    from flexspace.simulation.inputs import table

    U = np.zeros((2, arm.nv))
    U[:, 0] = 2.0
    assert "inputs (the table): 2 on 'hub.motor', which motion prescribes" in _one_line(
        lambda: flexspace.simulate(arm, 0.05, dt=1e-3, friction="off", motion={"hub.motor": _quintic()},
                                   inputs=table(np.array([0.0, 0.05]), U, "linear"), check_only=True))
    u[0], u[1] = 0.0, 1.0  # on another coordinate: valid, and the motion is followed
    res = flexspace.simulate(arm, 0.05, dt=1e-3, friction="off", motion={"hub.motor": _quintic()}, inputs=u)
    assert res.ok and abs(res.q[-1, 0] - 0.1) < 1e-12


def test_an_input_on_a_prescribed_coordinate_is_refused_in_a_scenario(tmp_path):
    (tmp_path / "arm.toml").write_text(toml(small_robot()))
    s = {"name": "s", "robot": "arm.toml", "duration": 0.05,
         "inputs": {"type": "constant", "joint_torques": [1.0]},
         "integrator": {"dt": 1e-3, "friction": "off"},
         "motion": [{"coordinate": "hub.motor", "type": "quintic", "goal": 0.1, "duration": 0.02}]}
    (tmp_path / "s.toml").write_text(toml(s))
    assert "s.toml: inputs: 1 on 'hub.motor', which motion prescribes" in _one_line(
        lambda: flexspace.run_scenario(flexspace.load_scenario(tmp_path / "s.toml")))


def test_trajectory_targets_of_the_wrong_count_name_their_key(tmp_path):
    """'inputs.trajectory: 2 targets for 1 joints' named the table, not the key targets_deg."""
    (tmp_path / "arm.toml").write_text(toml(small_robot()))
    s = {"name": "s", "robot": "arm.toml", "duration": 0.05,
         "inputs": {"type": "controller", "trajectory": {"kind": "quintic", "duration": 0.04, "targets_deg": [5.0, 5.0]},
                    "controller": {"type": "pd", "kp": 10.0, "kd": 1.0}},
         "integrator": {"dt": 1e-3}}
    (tmp_path / "s.toml").write_text(toml(s))
    assert ("s.toml: inputs.trajectory.targets_deg: 2 values for 1 joints (hub); give one target per joint") in _one_line(
        lambda: flexspace.run_scenario(flexspace.load_scenario(tmp_path / "s.toml")))


# ---------------------------------------------------------------------------------------------- writes
def test_a_writer_that_fails_on_a_full_disk_is_the_write_error(tmp_path):
    """matplotlib's PDF writer on a full disk raised AttributeError ('Stream' object has no attribute 'pos') while it
    handled the OSError: `flexspace run` said 'internal error', exit 1."""
    from flexspace.io.atomic import atomic_path

    def writer(tmp):
        try:
            raise OSError(28, "No space left on device")
        except OSError:
            raise AttributeError("'Stream' object has no attribute 'pos'")

    with pytest.raises(OutputError) as e:
        with atomic_path(tmp_path / "f.pdf") as tmp:
            writer(tmp)
    assert str(e.value) == f"{tmp_path / 'f.pdf'}: cannot write: No space left on device (the earlier file, if any, is unchanged)"
    assert os.listdir(tmp_path) == []
    with pytest.raises(AttributeError):  # an error that no OSError caused stays what it is (a bug)
        with atomic_path(tmp_path / "f.pdf"):
            raise AttributeError("x")
    with pytest.raises(KeyboardInterrupt):  # and a Ctrl-C the interrupt
        with atomic_path(tmp_path / "f.pdf"):
            try:
                raise OSError(28, "No space left on device")
            except OSError:
                raise KeyboardInterrupt
    assert os.listdir(tmp_path) == []


# ---------------------------------------------------------------------------------------------- sweeps
def _sweep_files(tmp_path):
    (tmp_path / "arm.toml").write_text(toml(small_robot()))
    (tmp_path / "s.toml").write_text(toml({"name": "s", "robot": "arm.toml", "duration": 0.02,
                                           "inputs": {"type": "constant", "joint_torques": [1.0]},
                                           "integrator": {"dt": 1e-3}}))
    (tmp_path / "sw.toml").write_text(toml({"name": "sw", "scenario": "s.toml", "mode": "grid",
                                            "metrics": ["max_deflection"],
                                            "parameters": [{"name": "k", "key": "joints.hub.stiffness",
                                                            "values": [300.0, 400.0]}]}))
    return tmp_path / "sw.toml"


def test_a_second_sweep_into_a_directory_in_use_is_refused(tmp_path):
    """Two sweeps started at once into one directory both found it unclaimed (no sweep.json yet): each could remove
    the other's half-written runs, and the last sweep.json and index.csv written won, over the other's runs."""
    from flexspace.app import sweep

    path = _sweep_files(tmp_path)
    with sweep.directory_lock(tmp_path / "out"):  # as a sweep that runs holds it
        msg = _one_line(lambda: sweep.run_sweep(path, tmp_path / "out", n_workers=1), OutputError)
        assert msg == (f"{tmp_path / 'out'}: another flexspace sweep is writing into this directory now; wait for it "
                       "to end (then --resume continues it), or choose another -o")
    assert not (tmp_path / "out" / "sweep.json").exists()  # refused before anything was claimed
    with sweep.directory_lock(tmp_path / "out"):  # released: the next one takes it
        pass


def test_resume_after_the_robot_file_was_edited_is_a_different_definition(tmp_path):
    """The definition's hash held the sweep and the scenario text only: after an edit of the robot file, --resume
    made the remaining runs with another robot and reported one sweep."""
    from flexspace.app import sweep

    path = _sweep_files(tmp_path)
    sw, p = sweep.load_sweep(path)
    before = sweep._definition(sw, sweep.sweep_scenario(sw, p))
    (tmp_path / "arm.toml").write_text(toml(small_robot()).replace("0.5", "0.6", 1))
    after = sweep._definition(sw, sweep.sweep_scenario(sw, p))
    assert before["sweep"] == after["sweep"] and before["definition"] != after["definition"]
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "sweep.json").write_text(__import__("json").dumps(before))
    assert ("holds sweep 'sw' with a different definition (parameters, scenario or a file it reads: robot, "
            "tables)") in _one_line(
        lambda: sweep.claim_directory(tmp_path / "out", after, resume=True, overwrite=False), OutputError)


def test_a_packaged_sweep_on_a_preset_keeps_its_definition():
    """(a robot preset is no user file: the hash of such a sweep is the one earlier versions wrote)"""
    import hashlib
    import json

    from flexspace.app import sweep

    sw, p = sweep.load_sweep("friction-stiffness")
    sc = sweep.sweep_scenario(sw, p)
    text = json.dumps({"sweep": sw.model_dump(mode="json"), "scenario": sc.text}, sort_keys=True)
    assert sweep._definition(sw, sc)["definition"] == hashlib.sha256(text.encode()).hexdigest()


def test_a_hand_edited_index_with_a_run_twice_or_no_text_is_refused(tmp_path):
    from flexspace.app import sweep

    rows = {"run0000": sweep.index_row("run0000", {"k": 300.0}, metrics={"m": 1.0}),
            "run0001": sweep.index_row("run0001", {"k": 400.0}, metrics={"m": 2.0})}
    index = tmp_path / "index.csv"
    sweep.write_index(index, rows)
    assert set(sweep.read_index(index)) == {"run0000", "run0001"}
    lines = index.read_text().splitlines()
    index.write_text("\n".join(lines + [lines[-1].replace(",2.0", ",9.0")]) + "\n")  # the row copied, then changed
    assert (f"{index}: run 'run0001' has two rows (rows 3 and 4); the file was edited: remove one, or rerun with "
            "--overwrite") in _one_line(lambda: sweep.read_index(index), OutputError)
    index.write_bytes(b"id,st\xe3tus\n")
    assert (f"{index}: cannot read the sweep index (UnicodeDecodeError: not UTF-8 text, invalid continuation byte at "
            "byte 5); the file is damaged") in _one_line(lambda: sweep.read_index(index), OutputError)


# ---------------------------------------------------------------------------------------------- command line
@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("probe7")
    (d / "arm.toml").write_text(toml(small_robot()))
    t = np.arange(0.0, 0.0205, 0.002)
    rows = [f"{x:.3f},{0.01 * np.sin(50 * x):.9f},{1.0:.1f}" for x in t]
    (d / "rec.csv").write_text("t,hub.angle,hub.torque\n" + "\n".join(rows) + "\n")
    return d


@pytest.mark.parametrize("argv, expected", [
    (["linearize", "{d}/arm.toml", "--inputs", "nope", "-o", "{d}/L"], "--inputs: unknown v labels ['nope']"),
    (["linearize", "{d}/arm.toml", "--outputs", "nope", "-o", "{d}/L"],
     "--outputs: 'nope' is not 'joint_angles', 'base_attitude', 'point:BODY:AT' or a v label"),
    (["warmup", "--jobs", "simulate,,robot"], "--jobs: 'simulate,,robot' has an empty job name"),
    (["export", "{d}/arm.toml", "-o", "{d}/a.urdf", "-f", "mjcf"],
     "a.urdf: the suffix '.urdf' names URDF, but the format is MJCF (-f mjcf); use .xml or .mjcf"),
    (["fit", "{d}/arm.toml", "{d}/rec.csv", "--param", "nope.x", "-o", "{d}/F"],
     "arm.toml: --param 'nope.x': use 'bodies.<name>.<key>' or 'joints.<name>.<key>'"),
])
def test_the_command_line_names_its_options(files, capsys, argv, expected):
    """They said 'linearize: inputs', 'but the format is MJCF' (no -f) and 'overrides.'nope.x'' (the API's
    arguments, a scenario's key), not the option given; an empty name in --jobs was an unknown job ''."""
    msg = _cli_error([a.format(d=files) for a in argv], capsys)
    assert expected in msg, msg
    assert not (files / "a.urdf").exists() and not (files / "F").exists()


def _flexspace(args, **kw):
    env = dict(os.environ, PYTHONPATH=str(Path(flexspace.__file__).parents[1]))
    return subprocess.run([sys.executable, "-m", "flexspace.app.cli", *args], env=env, stderr=subprocess.PIPE,
                          text=True, timeout=120, **kw)


def test_a_standard_output_that_cannot_be_written_is_named(files):
    """`info > /dev/full` said '[Errno 28] No space left on device', and `info >&-` printed nothing with exit 0."""
    with open("/dev/full", "w") as full:
        p = _flexspace(["info", str(files / "arm.toml")], stdout=full)
    assert p.returncode == 2 and p.stderr.strip() == "flexspace: error: the standard output: No space left on device"
    p = _flexspace(["info", str(files / "arm.toml")], stdout=subprocess.DEVNULL)  # (a valid neighbour)
    assert p.returncode == 0 and p.stderr == ""
    code = ("import os, runpy, sys; os.close(1); sys.argv = ['flexspace', 'info', sys.argv[1]]; "
            "runpy.run_module('flexspace.app.cli', run_name='__main__')")
    env = dict(os.environ, PYTHONPATH=str(Path(flexspace.__file__).parents[1]))
    p = subprocess.run([sys.executable, "-c", code, str(files / "arm.toml")], env=env, capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 2 and "the standard output: " in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr


def test_a_joint_controller_on_prescribed_joints_only_is_refused(arm, tmp_path):
    """A PD controller of the one joint a motion prescribes changed nothing (the joint's force is solved for) and was
    accepted, in the API and in a scenario."""
    from flexspace.simulation import control

    ctl = control.JointPD(arm, _quintic(), control_dt=1e-3, kp=10.0, kd=1.0)
    assert ("inputs: the JointPD controller drives the joints' motor angles only (hub.motor), and motion prescribes every "
            "one of them") in _one_line(lambda: flexspace.simulate(arm, 0.05, dt=1e-3, friction="off",
                                                                   motion={"hub.motor": _quintic()}, inputs=ctl,
                                                                   check_only=True))
    assert flexspace.simulate(arm, 0.05, dt=1e-3, friction="off", inputs=ctl, check_only=True) is None  # without motion
    (tmp_path / "arm.toml").write_text(toml(small_robot()))
    s = {"name": "s", "robot": "arm.toml", "duration": 0.05,
         "inputs": {"type": "controller", "trajectory": {"kind": "quintic", "duration": 0.04, "targets_deg": [5.0]},
                    "controller": {"type": "pd", "kp": 10.0, "kd": 1.0, "control_dt": 1e-3}},
         "integrator": {"dt": 1e-3, "friction": "off"},
         "motion": [{"coordinate": "hub.motor", "type": "quintic", "goal": 0.1, "duration": 0.02}]}
    (tmp_path / "s.toml").write_text(toml(s))
    assert "s.toml: inputs: the JointPD controller drives the joints' motor angles only" in _one_line(
        lambda: flexspace.run_scenario(flexspace.load_scenario(tmp_path / "s.toml")))
