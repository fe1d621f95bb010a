"""Bad input never gets through (issue 17), the runs family, second probe: scenario files, the
simulate API and its callables, result files read back, sweeps and the command line. Each case
asserts the one-line message names the file (or argument), the key and the rule."""

from __future__ import annotations

import sys
import copy
import os

import numpy as np
import pytest
import xarray as xr

import flexspace
from flexspace import trajectory
from flexspace.app import sweep
from flexspace.app.cli import main as cli
from flexspace.errors import ModelError
from flexspace.io import results, scenario
from flexspace.simulation import control

from test_bad_input import free_robot, small_robot, toml


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("runs2")
    (d / "arm.toml").write_text(toml(small_robot()))
    (d / "free.toml").write_text(toml(free_robot()))
    return d


def arm_scenario() -> dict:
    return {"name": "s", "robot": "arm.toml", "duration": 0.02, "initial": {"q": {"hub.motor_deg": 2.0}},
            "inputs": {"type": "sine", "joint_torques": [0.5], "frequency_hz": 1.0},
            "integrator": {"method": "rk4", "dt": 1e-3, "sample_dt": 2e-3}}


def free_motion(**m) -> dict:
    return {"name": "f", "robot": "free.toml", "duration": 0.02, "integrator": {"dt": 1e-3, "sample_dt": 2e-3},
            "motion": [{"coordinate": "j1", **m}]}


def prepared(data, d):
    sc = scenario.scenario_from_dict(data, "s.toml", "", d)
    for v in sc.spec.variants or [None]:
        scenario.prepare(sc, v)
    return sc


def with_(base, path, value):
    d = copy.deepcopy(base)
    t = d
    for k in path[:-1]:
        t = t.setdefault(k, {})
    t[path[-1]] = value
    return d


SCENARIO_CASES = [
    # an adaptive method with friction "auto" dropped the robot's friction without a word
    (with_(arm_scenario(), ("integrator",), {"method": "DOP853", "sample_dt": 2e-3}),
     "s.toml: integrator.method = 'DOP853': the SciPy methods run without friction, and the robot has friction joints"),
    # SciPy raised an rtol below 100 eps with a warning and ran another tolerance
    (with_(arm_scenario(), ("integrator",), {"method": "RK45", "sample_dt": 2e-3, "friction": "off", "rtol": 1e-30}),
     "s.toml: integrator.rtol: 1e-30 is below what SciPy's RK45 can hold"),
    # 1e9 kink substeps: a step that never returns (a hang)
    (with_(arm_scenario(), ("integrator", "kink_substeps"), 10**9),
     "s.toml: integrator.kink_substeps: Input should be less than or equal to 1000"),
    # TOML shapes of plausible mistakes
    (with_(arm_scenario(), ("overrides",), {"joints": {"hub": {"stiffness": 300.0}}}),
     "s.toml: overrides.joints: a table, not a value: TOML reads an unquoted dotted key as nested tables"),
    (with_(arm_scenario(), ("variants",), [{"name": "a", "overrides": {"joints": {"hub": {"damping": 0.1}}}}]),
     "s.toml: variants[0].overrides.joints: a table, not a value"),
    (with_(arm_scenario(), ("initial", "q"), {"hub": {"motor_deg": 2.0}}),
     "s.toml: initial.q.hub: a table, not a number: TOML reads an unquoted dotted label as nested tables"),
    (with_(arm_scenario(), ("initial", "q"), {"hub.motor_deg": "2.0"}),
     "s.toml: initial.q: Input should be a valid number, not the text '2.0' (at 'hub.motor_deg')"),
    (with_(arm_scenario(), ("initial", "q"), {"hub.motor_deg": True}),
     "s.toml: initial.q: expected a number, got a boolean (at 'hub.motor_deg')"),
    (with_(arm_scenario(), ("variants",), {"name": "a"}), "s.toml: variants: a single table ([variants]); write [[variants]]"),
    (with_(free_motion(type="ramp", rate=1.0, t_ramp=0.01), ("motion",), {"coordinate": "j1", "type": "ramp"}),
     "s.toml: motion: a single table ([motion]); write [[motion]]"),
    (with_(arm_scenario(), ("integrator",), [{"dt": 1e-3}]), "s.toml: integrator: an array of tables ([[integrator]])"),
    # names given twice
    (with_(arm_scenario(), ("figures",), ["fig08", "fig08"]), "s.toml: figures: 'fig08' is given twice"),
    # prescribed motion: angles beyond ten turns, time scales the step grid cannot follow, paths beyond 1e15
    (free_motion(type="ramp", rate=1.0, t_ramp=0.01, start=1e12),
     "s.toml: motion[0].start: 1e+12 rad is more than 3600 degrees (ten turns) on the joint angle 'j1'"),
    (free_motion(type="quintic", goal=1e10, duration=0.01), "s.toml: motion[0].goal: 1e+10 rad is more than 3600 degrees"),
    (free_motion(type="ramp", rate=1.0, t_ramp=1e-12),
     "s.toml: motion[0].t_ramp: 1e-12 s is shorter than two steps (2 integrator.dt = 0.002 s)"),
    (free_motion(type="quintic", goal=1.0, duration=1e-9), "s.toml: motion[0].duration: 1e-09 s is shorter than two steps"),
    (free_motion(type="ramp", rate=1e14, t_ramp=0.01), "s.toml: motion['j1']: the path's acceleration"),
]


@pytest.mark.parametrize("data,rule", SCENARIO_CASES)
def test_scenario_inputs_that_were_silent_or_unclear(data, rule, files):
    with pytest.raises(ModelError) as e:
        prepared(data, files)
    assert rule in str(e.value).splitlines()[0], str(e.value)


def test_controller_groups_given_twice_are_refused(files):
    data = {"name": "c", "robot": "arm.toml", "duration": 0.1, "integrator": {"dt": 1e-3, "sample_dt": 0.01},
            "inputs": {"type": "controller", "controller": {"type": "paper", "control_dt": 0.01,
                                                          "controlled": ["joints", "joints"]},
                       "trajectory": {"duration": 0.05, "targets_deg": [5.0]}}}
    with pytest.raises(ModelError, match=r"s.toml: inputs.controller: controlled: group 'joints' is given twice"):
        prepared(data, files)


@pytest.mark.parametrize("what", ["table", "motion"])
def test_a_pipe_or_device_as_a_table_is_named_not_read(what, files, tmp_path):
    (tmp_path / "arm.toml").write_text((files / "arm.toml").read_text())
    (tmp_path / "free.toml").write_text((files / "free.toml").read_text())
    os.mkfifo(tmp_path / "f.csv")  # reading it would block for ever
    if what == "table":
        data = with_(arm_scenario(), ("inputs",), {"type": "table", "table": "f.csv"})
        key = "inputs.table"
    else:
        data = free_motion(type="table", table="f.csv")
        key = r"motion\[0\]\.table"
    with pytest.raises(ModelError, match=rf"s.toml: {key}: '.*f.csv' is not a regular file \(a pipe or a device\)"):
        prepared(data, tmp_path)
    with pytest.raises(ModelError, match="is not a regular file"):
        scenario.load_scenario(tmp_path / "f.csv")


# ---------------------------------------------------------------------------------- the API
@pytest.fixture(scope="module")
def arm():
    return flexspace.robot_from_dict(small_robot(), "arm")


@pytest.fixture(scope="module")
def free():
    return flexspace.robot_from_dict(free_robot(), "free")


def _tr(n=1, te=0.05):
    return trajectory.Quintic(np.zeros(n), np.ones(n), te)


API_CASES = [
    # a motion path's outputs: were raw NumPy errors, a first column taken silently, complex parts dropped
    (lambda f, a: {"motion": {"j1": lambda t: (0.0, 0.0, 0.0)}}, "motion['j1']: the path's value has shape ()"),
    (lambda f, a: {"motion": {"j1": lambda t: (np.zeros((t.size, 2)),) * 3}}, "motion['j1']: the path's value has shape (11, 2)"),
    (lambda f, a: {"motion": {"j1": lambda t: (t + 1j, t, t)}}, "motion['j1']: the path's value must be real numbers, got complex"),
    (lambda f, a: {"motion": {"j1": lambda t: (np.array(["a"] * t.size),) * 3}}, "the path's value must be real numbers, got text"),
    (lambda f, a: {"motion": {"j1": lambda t: 1 / 0}}, "motion['j1']: the path f(t) raised for the 11 step times: ZeroDivisionError"),
    (lambda f, a: {"motion": {"j1": lambda t: (t * 1e20, t * 0, t * 0)}}, "motion['j1']: the path's value 1e+18 at t = 0.01 s is beyond 1e+15"),
    (lambda f, a: {"motion": {"j1": trajectory.Quintic([0.0], [1.0], 1e-9)}},
     "motion['j1']: its duration t_e is 1e-09 s, shorter than two steps (2 dt = 0.002 s)"),
    (lambda f, a: {"motion": {"j1": trajectory.RampToRate(1.0, 1e-9)}}, "motion['j1']: its t_ramp is 1e-09 s, shorter than two steps"),
    # a controller made for another robot ran 'ok' on this one
    (lambda f, a: {"inputs": control.JointPD(a, _tr(), control_dt=0.005)},
     "inputs: the controller was made for another robot ('arm', nv = 9), not this one ('free', nv = 7)"),
    # a control period longer than the run: the scenario refused it, the API acted once
    (lambda f, a: {"inputs": control.JointPD(f, _tr(), control_dt=0.05)},
     "control_dt: 0.05 s is longer than the run (t_end = 0.01 s): the controller would act once"),
    (lambda f, a: {"method": "DOP853", "rtol": 1e-30, "dt": None}, "rtol: 1e-30 is below what SciPy's DOP853 can hold"),
    (lambda f, a: {"kink_substeps": 10**9}, "kink_substeps: must be an integer in [1, 1000], not 1000000000"),
]


@pytest.mark.parametrize("make,rule", API_CASES)
def test_simulate_arguments_that_were_silent_or_unclear(make, rule, free, arm):
    kw = dict(dt=1e-3)
    kw.update(make(free, arm))
    if kw.get("dt") is None:
        kw.pop("dt")
    with pytest.raises(ModelError) as e:
        flexspace.simulate(free, 0.01, **kw)
    assert rule in str(e.value).splitlines()[0], str(e.value)


@pytest.mark.parametrize("call,rule", [
    (lambda r: trajectory.Quintic("0", "1", 1.0), "trajectory.q0: must be real numbers, got text"),
    (lambda r: trajectory.Quintic([True], [1.0], 1.0), "trajectory.q0: must be real numbers, got booleans"),
    (lambda r: trajectory.Trapezoidal([0.0], [1.0], 1.0, blend=0.7), "trajectory.blend: must be in (0, 0.5]"),
    (lambda r: trajectory.RampToRate(1.0, -1.0), "RampToRate.t_ramp: must be a finite time > 0 s, got -1"),
    (lambda r: trajectory.Waypoints([[0.0], [1.0], [2.0]], [0.0, 2.0, 1.0]), "Waypoints.times: must increase strictly (1 s after 2 s)"),
    (lambda r: trajectory.Waypoints([[0.0], [1.0]], [0.0, 1.0], kind="linear"), "Waypoints.kind: unknown profile 'linear'"),
    (lambda r: control.JointPD(r, _tr(), limits=np.ones(3)), "limits: one value or 9 (one per entry of v"),
    (lambda r: control.JointPD(r, _tr(), limits=["1"] * 9), "limits: the saturation limits must be real numbers"),
])
def test_trajectory_and_controller_arguments_are_named(call, rule, arm):
    with pytest.raises(ModelError) as e:
        call(arm)
    assert rule in str(e.value), str(e.value)


def test_unmet_error_tol_is_said_and_adaptive_runs_report_progress(arm, free):
    res = flexspace.simulate(arm, 0.02, method="implicit", dt=1e-3, error_tol=1e-300)
    assert res.ok and any("error_tol = 1e-300: steps redone for it reached the limit of 256 substeps" in w
                          for w in res.warnings)
    seen = []
    res = flexspace.simulate(free, 0.05, method="DOP853", sample_dt=0.01, progress=lambda t, te: seen.append((t, te)))
    assert res.ok and seen and seen[-1][1] == 0.05


# ---------------------------------------------------------------------------------- result files
@pytest.fixture(scope="module")
def result_file(files, tmp_path_factory):
    d = tmp_path_factory.mktemp("res")
    (d / "arm.toml").write_text((files / "arm.toml").read_text())
    (d / "s.toml").write_text(toml(arm_scenario()))
    assert cli(["run", str(d / "s.toml"), "-o", str(d / "out"), "--no-plots"]) == 0
    return d / "out" / "s-main.nc"


def _drop(ds, k):
    ds.attrs.pop(k)
    return ds


@pytest.mark.parametrize("edit,rule", [
    (lambda ds: ds.isel(time=slice(0, 0)), "time: the result has no samples"),
    (lambda ds: ds.assign_coords(time=ds.time.values[::-1]), "time[1]: the sample times must increase strictly"),
    (lambda ds: _drop(ds, "status"), "attribute 'status' is None, not 'ok', 'failed' or 'interrupted'"),
    (lambda ds: ds.assign_attrs(robot="{not json"), "attribute 'robot': not the JSON of a robot"),
    (lambda ds: ds.assign(q=ds.q.astype("S4")), "q: holds bytes32 values, not numbers"),
])
def test_edited_result_files_are_refused_naming_the_file(edit, rule, result_file, tmp_path, capsys):
    ds = edit(xr.load_dataset(result_file, engine="scipy"))
    p = tmp_path / "e.nc"
    ds.to_netcdf(p, engine="scipy")
    with pytest.raises(ModelError) as e:
        results.load_result(p)
    assert str(e.value).startswith(f"{p}: ") and rule in str(e.value), str(e.value)
    assert cli(["plot", str(p), "--animate", "-o", str(tmp_path / "pl")]) == 2  # was a JSON error naming no file
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(p) in err


def test_run_does_not_replace_another_scenario_files_result(result_file, capsys):
    d = result_file.parent.parent
    other = with_(arm_scenario(), ("duration",), 0.04)
    (d / "other.toml").write_text(toml(other))  # the same name 's': the same result file name
    before = result_file.read_bytes()
    assert cli(["run", str(d / "other.toml"), "-o", str(d / "out"), "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert "holds the result of another scenario file" in err and str(d / "s.toml") in err
    assert result_file.read_bytes() == before
    assert cli(["run", str(d / "s.toml"), "-o", str(d / "out"), "--no-plots"]) == 0  # its own: replaced


# ---------------------------------------------------------------------------------- command line, sweeps
@pytest.mark.parametrize("argv,rule", [
    (["run", "x.toml", "-o", ""], "-o: an empty path"),
    (["sweep", "x.toml", "-o", ""], "-o: an empty path"),
    (["view", "x.nc", "-o", ""], "-o: an empty path"),
])
def test_cli_empty_output_path_is_refused(argv, rule, capsys):
    assert cli(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and rule in err


def test_output_paths_through_a_dangling_link_or_under_a_file(tmp_path):
    from flexspace.io import atomic

    (tmp_path / "lnk").symlink_to(tmp_path / "nowhere" / "zz")
    with pytest.raises(atomic.OutputError, match=r"'.*lnk' is a symbolic link to '.*zz', which does not exist"):
        atomic.writable_dir(tmp_path / "lnk")
    (tmp_path / "f").write_text("x")
    with pytest.raises(atomic.OutputError, match=r"x.html: cannot write there: '.*f' is a file, not a directory"):
        with atomic.atomic_path(tmp_path / "f" / "x.html"):
            pass


def test_sweep_options_that_would_hang_or_contradict(tmp_path):
    with pytest.raises(ModelError, match=r"--workers: 100000 local worker processes on \d+ cores; at most"):
        sweep.run_sweep("friction-stiffness", tmp_path, n_workers=100000)
    with pytest.raises(ModelError, match="--resume and --overwrite: give one"):
        sweep.run_sweep("friction-stiffness", tmp_path, resume=True, overwrite=True)


def test_sweep_run_too_large_for_memory_is_refused_before_any_task(files, tmp_path):
    (tmp_path / "arm.toml").write_text((files / "arm.toml").read_text())
    data = with_(arm_scenario(), ("integrator", "sample_dt"), 1e-3)
    data["duration"] = 99000.0  # 1e8 steps at most, but 1e8 samples do not fit
    (tmp_path / "s.toml").write_text(toml(data))
    with pytest.raises(ModelError, match=r"s.toml: integrator.sample_dt: the run would record"):
        scenario.prepare(scenario.load_scenario(tmp_path / "s.toml"))


@pytest.mark.parametrize("delay", [0.25, 0.5])
def test_ctrl_c_while_the_package_imports_exits_130_with_one_line(tmp_path, delay):
    """The command's entry point (src/flexspace_cli.py) is outside the package: Ctrl-C during the import of
    flexspace (Numba, the kernel cache: about a second) is one line and exit 130, not a traceback."""
    import signal
    import subprocess
    import time

    p = subprocess.Popen([sys.executable, "-m", "flexspace_cli", "run", "paper-4.1-verification", "--no-plots",
                          "-o", str(tmp_path / "o")], stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    time.sleep(delay)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err


# ------------------------------------------------------- Ctrl-C at any moment (simulation/driver.py CtrlC)
@pytest.fixture
def python_sigint(monkeypatch):
    """SIGINT handled by Python's default handler (as in a terminal), whatever the test runner set."""
    import signal

    monkeypatch.setattr(signal, "_flexspace_test_old", signal.signal(signal.SIGINT, signal.default_int_handler),
                        raising=False)
    yield
    signal.signal(signal.SIGINT, signal._flexspace_test_old)


def _sigint():
    import signal

    os.kill(os.getpid(), signal.SIGINT)


@pytest.mark.parametrize("method", ["rk4", "implicit", "DOP853"])
def test_ctrl_c_after_the_last_step_ends_the_run_interrupted_with_every_sample(arm, python_sigint, method):
    sent = []

    def progress(t, t_end):  # the last report: the loop has nothing left to run
        if t >= t_end and not sent:
            sent.append(t)
            _sigint()

    kw = {} if method == "DOP853" else {"dt": 1e-3}
    res = flexspace.simulate(arm, 0.02, inputs=np.zeros(arm.nv), progress=progress, method=method,
                             friction="off", **kw)
    assert sent and res.status == "interrupted", (res.status, res.message)  # not an ok that swallowed the key
    assert res.t[-1] == pytest.approx(0.02) and np.isfinite(res.q).all()


def test_cli_ctrl_c_before_the_first_step_keeps_the_initial_sample(files, tmp_path, python_sigint, monkeypatch, capsys):
    from flexspace.simulation import driver

    check = driver.step_warning

    def check_then_key(*a):  # the key comes in the run's set-up (after the checks), before its first compiled call
        _sigint()
        return check(*a)

    monkeypatch.setattr(driver, "step_warning", check_then_key)
    (files / "s.toml").write_text(toml(arm_scenario()))
    assert cli(["run", str(files / "s.toml"), "-o", str(tmp_path / "o"), "--no-plots"]) == 130
    assert "interrupted at t = " in capsys.readouterr().err
    ds = flexspace.load_result(tmp_path / "o" / "s-main.nc")  # the initial state at least: a readable file
    assert ds.attrs["status"] == "interrupted" and ds.sizes["time"] >= 1


def test_cli_ctrl_c_while_a_finished_run_is_saved_keeps_it_and_exits_130(files, tmp_path, python_sigint, monkeypatch,
                                                                         capsys):
    save = results.save_or_rescue

    def save_then_key(ds, dest):  # the key comes while the file is written: the file is still whole
        _sigint()
        return save(ds, dest)

    monkeypatch.setattr(results, "save_or_rescue", save_then_key)
    (files / "s.toml").write_text(toml(arm_scenario()))
    assert cli(["run", str(files / "s.toml"), "-o", str(tmp_path / "o"), "--no-plots"]) == 130
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("flexspace: interrupted (Ctrl-C) after s / main ended; its result is in ")
    ds = flexspace.load_result(tmp_path / "o" / "s-main.nc")
    assert ds.attrs["status"] == "ok" and ds.sizes["time"] == 11


def test_cli_ctrl_c_as_a_compiled_function_returns_is_an_interruption(monkeypatch, capsys):
    """CPython turns a KeyboardInterrupt pending when a compiled (Numba) function returns into
    SystemError("... returned a result with an exception set") chained to it: still Ctrl-C, exit 130."""
    from flexspace.app import cli as cli_module

    def compiled_call_interrupted(args):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as key:
            raise SystemError("CPUDispatcher(<function f>) returned a result with an exception set") from key

    monkeypatch.setattr(cli_module, "cmd_check", compiled_call_interrupted)
    parser_default = cli(["check", "paper"])
    assert parser_default == 130
    assert capsys.readouterr().err.strip() == "flexspace: interrupted"


def test_ctrl_c_stops_a_long_stepper_step_and_stepping_goes_on(arm, python_sigint):
    """Stepper.step over a long duration runs in compiled chunks of about CHUNK_SECONDS: Ctrl-C stops it
    within about that (as one call, 1e4 s at 1e-4 s would take minutes), the state is where the last
    whole chunk ended, and stepping goes on from there."""
    import threading
    import time

    s = flexspace.Stepper(arm, 1e-4, friction="off")
    s.step(duration=1e-3)
    timer = threading.Timer(0.5, _sigint)
    t0 = time.perf_counter()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        s.step(duration=1e4)
    waited = time.perf_counter() - t0
    timer.join()
    assert waited < 0.5 + 10 * flexspace.simulation.stepper.CHUNK_SECONDS, waited
    t = s.t
    assert 1e-3 < t < 1e4 and abs(t / 1e-4 - round(t / 1e-4)) < 1e-6
    assert np.isfinite(s.q).all() and np.isfinite(s.v).all()
    q, _ = s.step()
    assert s.t == pytest.approx(t + 1e-4) and np.isfinite(q).all()


def test_a_stepper_in_chunks_equals_one_segment(arm):
    """The chunks change nothing: 3000 steps in one step() (chunks of 1000 at first) equal 3000 single
    steps to the last bit."""
    a = flexspace.Stepper(arm, 1e-3, friction="off")
    b = flexspace.Stepper(arm, 1e-3, friction="off")
    u = np.full(arm.nv, 0.3)
    qa, va = a.step(u, duration=3.0)
    for _ in range(3000):
        qb, vb = b.step(u)
    assert np.array_equal(qa, qb) and np.array_equal(va, vb)


@pytest.mark.parametrize("delay", [1.5, 3.0])
def test_ctrl_c_at_the_terminal_while_a_sweep_starts_is_one_line(tmp_path, delay):
    """Ctrl-C at a terminal reaches the whole process group: the driver and the local workers it is
    spawning (about 1-2 s after the start) or running. Each case printed tracebacks (a worker's
    KeyboardInterrupt while importing Dask; Dask's clean-up of the cluster and the workers' file lock at
    exit); now one line and exit 130."""
    import signal
    import subprocess
    import time

    p = subprocess.Popen([sys.executable, "-m", "flexspace_cli", "sweep", "friction-stiffness", "-o",
                          str(tmp_path / "s")], stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True,
                         start_new_session=True)
    time.sleep(delay)
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    lines = [ln for ln in err.strip().splitlines() if not ln.startswith("sweep [") and ln.strip()]
    assert "Traceback" not in err and len(lines) == 1 and "interrupted" in lines[0], err


def test_ctrl_c_stops_the_demo_after_saving_the_run_it_cut(tmp_path):
    """The demo took an interrupted run as a result and went on to every other scenario (exit 0, half a
    minute later); now the run is saved and the demo stops: one line naming it, exit 130."""
    import signal
    import subprocess
    import time

    out = tmp_path / "demo"
    p = subprocess.Popen([sys.executable, "-m", "flexspace_cli", "demo", "-o", str(out)], stderr=subprocess.PIPE,
                         stdout=subprocess.PIPE, text=True, start_new_session=True)
    time.sleep(1.5)
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    lines = [ln for ln in err.strip().splitlines() if ln.strip() and "[" not in ln[:40]]
    assert "Traceback" not in err and len(lines) == 1 and lines[0].startswith("flexspace: "), err
    for f in out.glob("*.nc"):  # what was saved is whole
        assert results.load_result(f).attrs["status"] in ("ok", "interrupted")
    assert not (out / "report.md").exists()


def test_ctrl_c_stops_a_large_batch(arm, python_sigint):
    """forward_dynamics_batch runs in compiled chunks of about BATCH_CHUNK_SECONDS: Ctrl-C stops a batch
    of 2 million states (7 s as one call here, measured) within about that. In chunks it equals the rows
    one by one."""
    import threading
    import time

    from flexspace.robot import BATCH_CHUNK_SECONDS

    rng = np.random.default_rng(0)
    n = 2_000_000
    q = np.repeat(arm.neutral()[None, :], n, axis=0)
    v = rng.normal(size=(n, arm.nv))
    # in chunks it equals the rows one by one (and the kernel is loaded before the timed call). The zero u
    # of u=None is allocated lazily: np.zeros_like filled its 2e6 rows in one C call that Ctrl-C could not
    # stop (2.5-5 s here, 2.8 s on CI, before the first chunk started)
    some = arm.forward_dynamics_batch(q[:5000], v[:5000])
    assert np.array_equal(some[[0, 1234, 4999]], np.array([arm.forward_dynamics(q[k], v[k]) for k in (0, 1234, 4999)]))
    timer = threading.Timer(0.5, _sigint)
    t0 = time.perf_counter()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        arm.forward_dynamics_batch(q, v)
    waited = time.perf_counter() - t0
    timer.join()
    assert waited < 0.5 + 10 * BATCH_CHUNK_SECONDS, waited


# ------------------------------------------------------- session 19's probe: silent changes of the run
def test_an_input_callable_cannot_change_the_state(arm):
    """q and v reached a Python input as the integrator's own arrays: `v *= 0` stopped the arm (q 3e-48
    instead of 0.00998), status ok. They are read-only views now, and writing into them is named."""
    v0 = np.zeros(arm.nv)
    v0[0] = 1.0

    def brake(t, q, v):
        v *= 0.0
        return np.zeros(arm.nv)

    for method, kw in (("rk4", {"dt": 1e-3}), ("implicit", {"dt": 1e-3}), ("DOP853", {})):
        with pytest.raises(ModelError, match=r"inputs: the input callable wrote into its q, v or friction argument at "
                                             r"t = 0 s: they are the simulation's state \(read-only\)"):
            flexspace.simulate(arm, 0.01, v0=v0, inputs=brake, method=method, friction="off", sample_dt=1e-3, **kw)
    res = flexspace.simulate(arm, 0.01, v0=v0, inputs=lambda t, q, v: np.zeros(arm.nv) * q[0], dt=1e-3, sample_dt=1e-3)
    assert res.ok and res.q[-1, 0] == pytest.approx(0.01, rel=0.01)  # reading them still works


def test_a_run_whose_samples_stop_short_of_its_end_is_refused(arm, files):
    """t_end 0.02 s with samples every 3 ms ended ok with the last sample at 0.018 s: the final state
    dropped."""
    for method in ("rk4", "implicit"):
        with pytest.raises(ModelError, match=r"t_end: 0.02 s is not a whole multiple of sample_dt = 0.003 s \(6.66667 "
                                             r"samples\): the final state would not be recorded; use e.g. t_end = "
                                             r"0.018 or 0.021"):
            flexspace.simulate(arm, 0.02, dt=1e-3, sample_dt=3e-3, method=method)
    with pytest.raises(ModelError, match=r"s.toml: duration: 0.02 s is not a whole multiple of integrator.sample_dt"):
        prepared(with_(arm_scenario(), ("integrator", "sample_dt"), 3e-3), files)


def test_a_sine_input_above_the_steps_nyquist_frequency_is_refused(arm):
    """The scenario refused it; simulate ran it: at 1 kHz and dt = 1 ms the sine is zero at every stage,
    the unforced run with status ok."""
    u = np.zeros(arm.nv)
    u[0] = 5.0
    for method in ("rk4", "implicit"):
        with pytest.raises(ModelError, match=r"inputs.omega\[0\]: 1000 Hz is at or above the step's Nyquist frequency"):
            flexspace.simulate(arm, 0.02, inputs=flexspace.SineInput(0.0, u, omega=2 * np.pi * 1000), dt=1e-3,
                               sample_dt=2e-3, method=method)
    assert flexspace.simulate(arm, 0.02, inputs=flexspace.SineInput(0.0, u, omega=2 * np.pi * 100), dt=1e-3,
                              sample_dt=2e-3).ok


def test_a_table_column_headed_with_another_joint_is_refused(tmp_path):
    """Columns are read by position: a header 't,joint2,joint1,...' put joint 2's torques on joint 1
    without a word. A header naming the right channels (with units) or generic names still loads."""
    (tmp_path / "tq.csv").write_text("t,joint2,joint1,joint3,joint4,joint5,joint6\n0,1,100,0,0,0,0\n1,1,100,0,0,0,0\n")
    (tmp_path / "ok.csv").write_text("t [s],joint1 [N m],joint2,joint3,joint4,joint5,joint6\n0,1,0,0,0,0,0\n1,1,0,0,0,0,0\n")
    (tmp_path / "gen.csv").write_text("time,tau1,tau2,tau3,tau4,tau5,tau6\n0,1,0,0,0,0,0\n1,1,0,0,0,0,0\n")
    base = {"name": "s", "robot": "paper", "duration": 0.02, "integrator": {"dt": 1e-3, "sample_dt": 2e-3}}
    with pytest.raises(ModelError, match=r"s.toml: inputs.table: '.*tq.csv' line 1, column 2: headed 'joint2', but it "
                                         r"is read as joint1 \(columns are read by position: t, then joint1, joint2"):
        prepared({**base, "inputs": {"type": "table", "table": "tq.csv"}}, tmp_path)
    for ok in ("ok.csv", "gen.csv"):
        prepared({**base, "inputs": {"type": "table", "table": ok}}, tmp_path)


def test_a_motion_table_must_fit_its_coordinate_and_cover_the_run(files, tmp_path):
    """A motion table headed with another coordinate was read as this one's; one that ended (or began)
    inside the run held the angle outside it, so the rate jumped to zero: an impulse, status ok."""
    (tmp_path / "free.toml").write_text((files / "free.toml").read_text())
    (tmp_path / "other.csv").write_text("t,base.wz\n0,0\n0.01,0.1\n0.02,0.2\n")
    (tmp_path / "short.csv").write_text("t,j1\n0,0\n0.005,0.05\n0.01,0.1\n")
    (tmp_path / "late.csv").write_text("t,j1\n0.005,0\n0.01,0.05\n0.03,0.1\n")
    (tmp_path / "ok.csv").write_text("t [s],j1 [rad]\n0,0\n0.01,0.05\n0.02,0.1\n")
    with pytest.raises(ModelError, match=r"motion\[0\].table: '.*other.csv' line 1, column 2: headed 'base.wz', but "
                                         r"it is read as j1"):
        prepared(free_motion(type="table", table="other.csv"), tmp_path)
    for f in ("short.csv", "late.csv"):
        with pytest.raises(ModelError, match=rf"motion\[0\].table: '.*{f}': times .* do not cover the run \(0 to "
                                             r"0.02 s\): outside the table the motion would be held"):
            prepared(free_motion(type="table", table=f), tmp_path)
    prepared(free_motion(type="table", table="ok.csv"), tmp_path)


def test_commands_do_not_replace_a_users_own_file(tmp_path, capsys):
    """view, modes, linearize and plot replaced any file of the names they write (a user's notes.html,
    modes.csv, ...), exit 0. Each directory now records what flexspace wrote into it (atomic.WRITTEN):
    a command replaces only those, unchanged since; a rerun replaces its own files."""
    res = tmp_path / "r"
    assert cli(["run", "paper-4.1-verification", "--no-plots", "-o", str(res)]) == 0
    nc = sorted(res.glob("*.nc"))[0]
    (tmp_path / "mine.html").write_text("notes")
    (tmp_path / "u").mkdir()
    (tmp_path / "u" / "modes.csv").write_text("mine")
    (tmp_path / "p").mkdir()
    capsys.readouterr()
    for argv, victim, what in ((["view", str(nc), "-o", str(tmp_path / "mine.html")], tmp_path / "mine.html", "view"),
                               (["modes", "paper", "-o", str(tmp_path / "u")], tmp_path / "u" / "modes.csv", "modes")):
        assert cli(argv) == 2
        err = capsys.readouterr().err
        assert f"{victim}: exists and was not written by flexspace (or was changed since); {what} does not replace" in err
        assert victim.read_text() in ("notes", "mine")
    assert cli(["plot", str(nc), "-o", str(tmp_path / "p")]) == 0
    assert cli(["plot", str(nc), "-o", str(tmp_path / "p")]) == 0  # its own files: replaced
    png = next((tmp_path / "p").glob("*-torques.png"))
    png.write_bytes(b"edited by hand")
    capsys.readouterr()
    assert cli(["plot", str(nc), "-o", str(tmp_path / "p")]) == 2
    assert f"{png}: exists and was not written by flexspace (or was changed since); plot does not replace it" in \
        capsys.readouterr().err
    assert png.read_bytes() == b"edited by hand"


@pytest.mark.parametrize("argv,opt", [
    (["modes", "paper", "--at", "joint2=10", "--at", "joint2=20"], "--at"),
    (["linearize", "paper", "--inputs", "joint1.motor", "--inputs", "joint2.motor"], "--inputs"),
    (["run", "paper-4.1-verification", "-o", "a", "--output=b"], "-o/--output"),
])
def test_an_option_given_twice_is_refused(argv, opt, capsys, tmp_path, monkeypatch):
    """A one-value option given twice kept the last without a word (the modes at 20 deg, the linear
    model with the second input only); options that collect (--param) still repeat."""
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as e:
        cli(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{opt} given 2 times; it takes one value" in err, err
    assert not any(tmp_path.iterdir())


def test_a_friction_override_for_runs_without_friction_is_refused(files):
    """A scenario's or a variant's friction override with friction = 'off' changed nothing, exit 0 (a sweep
    refused the same)."""
    off = with_(arm_scenario(), ("integrator", "friction"), "off")
    with pytest.raises(ModelError, match=r"s.toml: overrides: 'joints.hub.friction.mu' is not used: the run has "
                                         r"friction = 'off'"):
        prepared({**off, "overrides": {"joints.hub.friction.mu": 0.05}}, files)
    var = {**arm_scenario(), "variants": [{"name": "r", "friction": "off", "overrides": {"joints.hub.friction.mu": 0.05}}]}
    with pytest.raises(ModelError, match=r"s.toml: variants 'r'.overrides: 'joints.hub.friction.mu' is not used"):
        prepared(var, files)
    # a shared override that another variant (with friction) uses is fine
    prepared({**arm_scenario(), "overrides": {"joints.hub.friction.mu": 0.05},
              "variants": [{"name": "a"}, {"name": "b", "friction": "off"}]}, files)


def test_integrator_options_the_run_does_not_use_or_cannot_meet_are_refused(arm):
    """kink_substeps with friction off and stick_events = True without the friction loop changed nothing;
    newton_tol = 1e-300 was accepted, then the run failed (or not) by chance."""
    with pytest.raises(ModelError, match=r"kink_substeps = 50: the run has no friction kinks to refine \(friction = "
                                         r"'off'\)"):
        flexspace.simulate(arm, 0.02, dt=1e-3, sample_dt=2e-3, kink_substeps=50, friction="off")
    with pytest.raises(ModelError, match=r"stick_events = True: the run has no stick-slip events to locate \(friction "
                                         r"= 'off'"):
        flexspace.simulate(arm, 0.02, dt=1e-3, sample_dt=2e-3, method="implicit", friction="off", stick_events=True)
    with pytest.raises(ModelError, match=r"newton_tol: 1e-300 is below the round-off of double precision"):
        flexspace.simulate(arm, 0.02, dt=1e-3, sample_dt=2e-3, method="implicit", newton_tol=1e-300)
    assert flexspace.simulate(arm, 0.02, dt=1e-3, sample_dt=2e-3, method="implicit", friction="off").ok


def test_two_overrides_of_one_value_are_refused(files):
    """'joints.hub.friction.mu' = 0.2 with 'joints.*.friction.mu' = 0.3 ran with 0.3 (the later key), without
    a word; equal values, or keys on different values, stay fine."""
    with pytest.raises(ModelError, match=r"s.toml: overrides 'joints.hub.friction.mu' = 0.2 and 'joints.\*.friction.mu' "
                                         r"= 0.3 both set the same value \('mu'\); give it once"):
        prepared({**arm_scenario(), "overrides": {"joints.hub.friction.mu": 0.2, "joints.*.friction.mu": 0.3}}, files)
    prepared({**arm_scenario(), "overrides": {"joints.hub.friction.mu": 0.2, "joints.*.friction.mu": 0.2}}, files)
    prepared({**arm_scenario(), "overrides": {"joints.hub.friction.mu": 0.2, "joints.hub.stiffness": 50.0}}, files)
