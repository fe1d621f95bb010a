"""Bad input never gets through (issue 17): property-based tests (Hypothesis) that generate malformed
robot, scenario and sweep files and API arguments, and a corpus of hand-written hostile cases.

Every case must end in a clear error (ModelError naming the file or argument, the key and the rule;
on the command line one line and exit 2) or a correct result (finite, status ok, the timing asked
for) — never a traceback, NaN with status ok, or a changed earlier file. The profile is fixed and
database-free (derandomized, few examples, no deadline) so CI is reproducible and the file stays
within its time budget once the kernels are compiled.
"""

from __future__ import annotations

import copy
import json
import math
import os
import re
import signal
import stat
import tomllib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import flexspace
from flexspace.app import sweep
from flexspace.app.cli import main as cli
from flexspace.errors import ModelError, NumericalError, OutputError
from flexspace.io import atomic, results, scenario

PROFILE = dict(derandomize=True, database=None, deadline=None, max_examples=25,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

NAN, INF = float("nan"), float("inf")
HOSTILE = [NAN, INF, -INF, float("1e309"), -1.0, 0.0, -1e-300, 1e300, "x", "", [], [1.0], [NAN, 0.0, 0.0],
           [INF, 1.0, 1.0], {}, {"a": 1}, True, 10 ** 30, -(10 ** 30)]


def small_robot() -> dict:
    """A fixed-base flexible arm with a Spong joint with friction, a payload and a load (nv = 5)."""
    return {
        "name": "arm", "gravity": [0.0, 0.0, -9.81],
        "bodies": [
            {"name": "arm", "type": "beam", "length": 1.2, "rhoA": 2.7, "EIy": 150.0, "EIz": 150.0,
             "modes_y": 2, "modes_z": 1, "damping_ratio": 0.01},
            {"name": "payload", "type": "rigid", "mass": 0.5, "com": [0.05, 0.0, 0.0], "inertia": [2e-4, 3e-4, 3e-4]},
        ],
        "joints": [
            {"name": "hub", "type": "revolute", "child": "arm", "at": [0.0, 0.0, 0.5], "axis": [0.0, 0.0, 1.0],
             "flexible": True, "stiffness": 400.0, "damping": 0.8,
             "rotor": {"mass": 0.8, "axial_inertia": 0.05, "transverse_inertia": 0.001},
             "friction": {"law": "coulomb", "mu": 0.1, "friction_arm": 0.01, "pin_radius": 0.01}},
            {"name": "gripper", "type": "fixed", "parent": "arm", "child": "payload", "at": "tip",
             "rotation_deg": [0.0, 0.0, 0.0]},
        ],
        "loads": [{"body": "payload", "at": [0.1, 0.0, 0.0], "force": [0.0, 0.0, -2.0], "torque": [0.0, 0.0, 0.0]}],
    }


def free_robot() -> dict:
    """A free-floating base with one rigid arm (a quaternion in q)."""
    return {
        "name": "free",
        "bodies": [{"name": "base", "type": "rigid", "mass": 100.0, "inertia": [10.0, 10.0, 10.0]},
                   {"name": "arm", "type": "rigid", "mass": 2.0, "com": [0.5, 0, 0], "inertia": [0.01, 0.2, 0.2]}],
        "joints": [{"name": "base", "type": "free", "child": "base"},
                   {"name": "j1", "type": "revolute", "parent": "base", "child": "arm", "at": [1.0, 0, 0],
                    "axis": [0, 0, 1]}],
    }


def toml(d: dict, prefix: str = "") -> str:
    """A minimal TOML writer for the dicts of these tests (tables, arrays of tables, scalars, lists)."""
    def val(x):
        if isinstance(x, bool):
            return "true" if x else "false"
        if isinstance(x, float):
            return "nan" if math.isnan(x) else ("inf" if x == INF else "-inf" if x == -INF else repr(x))
        if isinstance(x, (int, str)):
            return json.dumps(x) if isinstance(x, str) else str(x)
        if isinstance(x, list):
            return "[" + ", ".join(val(y) for y in x) + "]"
        if isinstance(x, dict):
            return "{" + ", ".join(f"{json.dumps(k)} = {val(v)}" for k, v in x.items()) + "}"
        raise TypeError(type(x))

    lines = [f"{json.dumps(k)} = {val(v)}" for k, v in d.items()
             if not (isinstance(v, list) and v and all(isinstance(y, dict) for y in v))]
    for k, v in d.items():
        if isinstance(v, list) and v and all(isinstance(y, dict) for y in v):
            for item in v:
                lines += ["", f"[[{prefix}{k}]]", toml(item, f"{prefix}{k}.")]
    return "\n".join(lines)


def leaves(d, path=()):
    """Paths of every value in a nested dict/list (scalars and lists of scalars)."""
    out = []
    items = d.items() if isinstance(d, dict) else enumerate(d)
    for k, v in items:
        if isinstance(v, dict) or (isinstance(v, list) and v and all(isinstance(y, dict) for y in v)):
            out.append(path + (k,))
            out += leaves(v, path + (k,))
        else:
            out.append(path + (k,))
    return out


def mutate(d, path, value):
    d = copy.deepcopy(d)
    target = d
    for k in path[:-1]:
        target = target[k]
    if value is DELETE:
        if isinstance(target, dict):
            target.pop(path[-1])
        else:
            target.pop(path[-1])
    else:
        target[path[-1]] = value
    return d


DELETE = object()


def clear(err: Exception, where: str):
    """A clear error: a ModelError whose first line names ``where`` (file or argument) and a rule."""
    assert isinstance(err, ModelError), f"{type(err).__name__}: {err}"
    line = str(err).splitlines()[0]
    assert line.startswith(where), line
    assert len(line) > len(where) + 8 and "Traceback" not in str(err)
    return line


def model_is_finite(robot):
    for name, a in robot.model._asdict().items():
        if isinstance(a, np.ndarray) and a.dtype.kind == "f":
            assert np.all(np.isfinite(a)), f"model array {name} has non-finite values"


# ---------------------------------------------------------------------------------- robot files
ROBOTS = {"small": small_robot(), "free": free_robot()}


@settings(**PROFILE)
@given(which=st.sampled_from(sorted(ROBOTS)), data=st.data())
def test_malformed_robot_is_rejected_clearly_or_builds_a_finite_model(which, data):
    base = ROBOTS[which]
    path = data.draw(st.sampled_from(leaves(base)), label="key")
    value = data.draw(st.sampled_from(HOSTILE + [DELETE]), label="value")
    bad = mutate(base, path, value)
    try:
        robot = flexspace.robot_from_dict(bad, "bad.toml")
    except ModelError as err:
        clear(err, "bad.toml: ")
        return
    model_is_finite(robot)
    q, v = robot.neutral(), np.zeros(robot.nv)
    try:
        vdot = robot.forward_dynamics(q, v)
    except NumericalError:
        return  # degenerate but valid input: a clear numerical error
    assert np.all(np.isfinite(vdot))


@settings(**PROFILE)
@given(data=st.data())
def test_malformed_modal_data_is_rejected_clearly(data, tmp_path_factory):
    d = tmp_path_factory.mktemp("modal")
    n, s = 3, 2
    rng = np.random.default_rng(0)
    arrays = {"positions": np.array([[0.0, 0, 0], [0.5, 0, 0], [1.0, 0, 0]]), "masses": np.ones(n),
              "inertias": np.tile(np.eye(3) * 1e-3, (n, 1, 1)), "Phi": rng.normal(size=(n, 3, s)) * 0.1,
              "Psi": rng.normal(size=(n, 3, s)) * 0.1, "K": np.diag([100.0, 400.0]), "C": np.diag([0.1, 0.2])}
    arrays["Phi"][0] = 0.0
    arrays["Psi"][0] = 0.0
    key = data.draw(st.sampled_from(sorted(arrays)), label="array")
    how = data.draw(st.sampled_from(["nan", "inf", "negative", "shape", "text", "drop"]), label="how")
    a = arrays[key].copy()
    if how == "nan":
        a.flat[-1] = NAN
    elif how == "inf":
        a.flat[0] = INF
    elif how == "negative":
        a = -np.abs(a) - 1.0
    elif how == "shape":
        a = a.ravel()[:-1]
    elif how == "text":
        a = np.array(["a"] * a.size)
    arrays[key] = a
    if how == "drop":
        arrays.pop(key)
    np.savez(d / "panel.npz", **arrays)
    robot = {"name": "m", "bodies": [{"name": "hub", "type": "rigid", "mass": 10.0, "inertia": [1, 1, 1]},
                                     {"name": "panel", "type": "modal", "data": "panel.npz"}],
             "joints": [{"name": "fix", "type": "fixed", "child": "hub"},
                        {"name": "j", "type": "revolute", "parent": "hub", "child": "panel", "axis": [0, 0, 1]}]}
    try:
        r = flexspace.robot_from_dict(robot, "m.toml", base_dir=d)
    except ModelError as err:
        clear(err, "m.toml: ")
        return
    # accepted only if the change leaves a physical body (e.g. negative K is not PSD -> rejected)
    model_is_finite(r)
    assert np.all(np.isfinite(r.forward_dynamics(r.neutral(), np.zeros(r.nv))))


# ---------------------------------------------------------------------------------- scenarios
@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("files")
    (d / "arm.toml").write_text(toml(small_robot()))
    (d / "table.csv").write_text("t,hub\n0,0.0\n0.05,0.5\n0.1,0.0\n")
    (d / "free.toml").write_text(toml(free_robot()))
    return d


def small_scenario() -> dict:
    return {"name": "s", "robot": "arm.toml", "duration": 0.02,
            "overrides": {"joints.hub.damping": 0.5},
            "initial": {"q": {"hub.motor_deg": 2.0}, "v": {"hub.motor": 0.1}},
            "inputs": {"type": "sine", "joint_torques": [0.5], "frequency_hz": 1.0, "phase_deg": 0.0},
            "integrator": {"method": "rk4", "dt": 1e-3, "sample_dt": 2e-3, "friction": "auto",
                           "kink_substeps": 1},
            "variants": [{"name": "a"}, {"name": "b", "joints": "rigid", "overrides": {"joints.hub.friction.mu": 0.2}}]}


TIMES = [0.0, -1e-3, 1e-3, 3e-4, 7e-4, 2e-3, 0.021, 0.02, 1.0, 1e300, NAN, INF, "1"]


def check_scenario_outcome(data, d, run=True):
    try:
        sc = scenario.scenario_from_dict(data, "s.toml", toml(data) if False else "", d)
        preps = [scenario.prepare(sc, v) for v in sc.spec.variants or [None]]
    except ModelError as err:
        clear(err, "s.toml")
        return None
    it = sc.spec.integrator
    if it.method == "rk4":  # the timing asked for is the timing run: nothing silently changed
        n = sc.spec.duration / it.dt
        assert abs(round(n) * it.dt - sc.spec.duration) <= 1e-9 * sc.spec.duration
        m = it.sample_dt / it.dt
        assert round(m) >= 1 and abs(round(m) * it.dt - it.sample_dt) <= 1e-9 * it.sample_dt
        assert it.sample_dt <= sc.spec.duration * (1 + 1e-9)
    for robot, _, q0, v0, inputs, *_ in preps:
        assert np.all(np.isfinite(q0)) and np.all(np.isfinite(v0))
    if run and it.method == "rk4" and sc.spec.duration / it.dt <= 200:
        for v in sc.spec.variants or [None]:
            r = scenario.run_variant(sc, v).result
            if r.ok:
                assert np.all(np.isfinite(r.q)) and np.all(np.isfinite(r.v)) and np.all(np.isfinite(r.u))
                assert r.t[-1] == pytest.approx(sc.spec.duration, rel=1e-9)
            else:
                assert r.status == "failed" and " t = " in r.message
    return sc


@settings(**PROFILE)
@given(data=st.data())
def test_malformed_scenario_is_rejected_clearly_or_runs_as_written(data, files):
    base = small_scenario()
    path = data.draw(st.sampled_from(leaves(base)), label="key")
    if path[-1] in ("duration", "dt", "sample_dt"):
        value = data.draw(st.sampled_from(TIMES), label="time")
    else:
        value = data.draw(st.sampled_from(HOSTILE + [DELETE, "../../x", "link"]), label="value")
    check_scenario_outcome(mutate(base, path, value), files)


@settings(**PROFILE)
@given(duration=st.sampled_from(TIMES[:10]), dt=st.sampled_from(TIMES[:10]), sample_dt=st.sampled_from(TIMES[:10]))
def test_timing_is_run_as_asked_or_refused_naming_the_key(duration, dt, sample_dt, files):
    base = small_scenario()
    base.update(duration=duration)
    base["integrator"].update(dt=dt, sample_dt=sample_dt)
    base["variants"] = []
    check_scenario_outcome(base, files)


@pytest.mark.parametrize("table,rule", [
    ("t,hub\n0,0\n0.1,1\n0.05,2\n", "times must increase strictly"),
    ("t,hub\n0,nan\n0.1,1\n", "not a finite number"),
    ("t,hub\n0,0\n", "at least two rows"),
    ("t,hub,x\n0,0,0\n1,1,1\n", r"line 1: 3 comma-separated fields, expected 2 \(t, then 1 joint torque\)"),
    ("t,hub\n0,abc\n1,1\n", "line 2, column 2: 'abc' is not a number"),
    ("t,hub\n0,0\n1,1,2\n", "line 3: 3 comma-separated fields, expected 2"),  # a ragged row
    ("t;hub\n0;0\n1;1\n", "line 1: 1 comma-separated fields, expected 2"),  # another separator
    ("t,hub\n0,\n1,1\n", "line 2, column 2: '' is not a number"),  # an empty field
    ("# torques\nt,hub\n\n0,0\n0.1,1\n0.1,2\n", "line 6: times must increase strictly"),  # lines as an editor counts
    ("", "has no rows of numbers"),  # was numpy's "input contained no data" warning and a misleading column count
    ("t,hub\n", "has no rows of numbers"),
    ("t,hub\n0,1e20\n1,1\n", "beyond the magnitude"),
])
def test_bad_torque_tables_are_rejected_naming_the_row(table, rule, files, tmp_path):
    (tmp_path / "arm.toml").write_text((files / "arm.toml").read_text())
    (tmp_path / "t.csv").write_text(table)
    data = small_scenario()
    data["inputs"] = {"type": "table", "table": "t.csv"}
    with pytest.raises(ModelError, match=rule) as e:
        sc = scenario.scenario_from_dict(data, "s.toml", "", tmp_path)
        scenario.prepare(sc, sc.spec.variants[0])
    clear(e.value, "s.toml: inputs.table")


# ---------------------------------------------------------------------------------- sweeps
def small_sweep() -> dict:
    return {"name": "sw", "scenario": "s.toml", "variant": "a", "mode": "grid", "metrics": ["max_deflection"],
            "parameters": [{"name": "mu", "key": "joints.hub.friction.mu", "values": [0.0, 0.1]},
                           {"name": "k", "key": ["joints.hub.stiffness"], "values": [300.0, 400.0]}]}


@settings(**PROFILE)
@given(data=st.data())
def test_malformed_sweep_is_rejected_before_any_task(data, files):
    (files / "s.toml").write_text(toml(small_scenario()))
    base = small_sweep()
    path = data.draw(st.sampled_from(leaves(base)), label="key")
    value = data.draw(st.sampled_from(HOSTILE + [DELETE, -5.0, "joints.nope.stiffness", "diagonal"]), label="value")
    bad = mutate(base, path, value)
    f = files / "bad-sweep.toml"
    f.write_text(toml(bad))
    try:
        sw, p = sweep.load_sweep(f)
        n = sweep.validate_sweep(sw, p)
    except ModelError as err:
        clear(err, str(f))
        return
    assert n == len(sweep.samples(sw)) >= 1


def test_sweep_refuses_another_sweeps_directory(tmp_path):
    out = tmp_path / "o"
    a, b = {"sweep": "a", "definition": "1"}, {"sweep": "b", "definition": "2"}
    sweep.claim_directory(out, a, resume=False, overwrite=False)
    (out / "index.csv").write_text("id,status,error\nrun0000,ok,\n")
    before = (out / "index.csv").read_bytes()
    for m, resume in ((b, False), (b, True), ({"sweep": "a", "definition": "changed"}, True), (a, False)):
        with pytest.raises(OutputError, match="another output directory, or --overwrite"):
            sweep.claim_directory(out, m, resume=resume, overwrite=False)
        assert (out / "index.csv").read_bytes() == before
    sweep.claim_directory(out, a, resume=True, overwrite=False)  # the same sweep resumes
    sweep.claim_directory(out, b, resume=False, overwrite=True)  # asked: replaced, old index gone
    assert not (out / "index.csv").exists() and json.loads((out / "sweep.json").read_text()) == b
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "index.csv").write_text("x\n")
    with pytest.raises(OutputError, match="unknown origin"):
        sweep.claim_directory(tmp_path / "foreign", a, resume=True, overwrite=False)
    # --overwrite deleted a directory's index.csv and summary-*.pdf though no sweep.json said they were a
    # sweep's (found by probing): now refused, the files kept; in a sweep's own directory only its own go
    (tmp_path / "foreign" / "summary-notes.pdf").write_text("mine")
    with pytest.raises(OutputError, match="deletes only a sweep's own files"):
        sweep.claim_directory(tmp_path / "foreign", a, resume=False, overwrite=True)
    assert (tmp_path / "foreign" / "index.csv").read_text() == "x\n"
    assert (tmp_path / "foreign" / "summary-notes.pdf").exists()
    (out / "summary-notes.pdf").write_text("mine")
    (out / "summary-max_deflection.png").write_text("the sweep's")
    (out / "index.csv").write_text("id,status,error\nrun0000,ok,\n")
    sweep.claim_directory(out, a, resume=False, overwrite=True)
    assert (out / "summary-notes.pdf").exists() and not (out / "summary-max_deflection.png").exists()


def test_cli_sweep_errors_are_one_line_exit_2(files, tmp_path, capsys):
    (files / "s.toml").write_text(toml(small_scenario()))
    bad = small_sweep()
    bad["parameters"][1]["values"] = [300.0, -5.0]  # run0001 has a negative stiffness
    f = files / "neg.toml"
    f.write_text(toml(bad))
    assert cli(["sweep", str(f), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "run0001" in err and "stiffness" in err
    assert not (tmp_path / "o" / "index.csv").exists()
    good = files / "good.toml"
    good.write_text(toml(small_sweep()))
    # nothing listens there: the refusal is said at once (Dask's client retried it for its 10 s timeout)
    assert cli(["sweep", str(good), "-o", str(tmp_path / "o2"), "--scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "cannot connect" in err and "ConnectionRefusedError" in err, err


# ---------------------------------------------------------------------------------- API arguments
@pytest.fixture(scope="module")
def arm():
    return flexspace.robot_from_dict(small_robot(), "arm")


@pytest.fixture(scope="module")
def free():
    return flexspace.robot_from_dict(free_robot(), "free")


def vectors(n):
    good = st.just(None)
    bad = st.sampled_from([[NAN] * n, [INF] + [0.0] * (n - 1), [0.0] * (n + 1), [0.0] * max(n - 1, 0), "abc",
                           [[0.0] * n], 3.0, [None] * n])
    return st.one_of(good, bad, st.lists(st.floats(-1.0, 1.0), min_size=n, max_size=n))


@settings(**PROFILE)
@given(data=st.data())
def test_simulate_arguments_are_checked_or_the_run_is_correct(data, arm):
    nq, nv = arm.nq, arm.nv
    kw = dict(q0=data.draw(vectors(nq), label="q0"), v0=data.draw(vectors(nv), label="v0"),
              inputs=data.draw(st.one_of(st.just(None), vectors(nv)), label="inputs"),
              dt=data.draw(st.sampled_from([1e-3, 5e-4, 3e-4, 0.0, -1e-3, NAN, INF, 0.05, "x"]), label="dt"),
              sample_dt=data.draw(st.sampled_from([None, 1e-3, 2e-3, 1.5e-3, 1e-4, 1.0, NAN]), label="sample_dt"),
              friction=data.draw(st.sampled_from(["auto", "off", "implicit", "sometimes", 3]), label="friction"))
    t_end = data.draw(st.sampled_from([0.01, 0.0, -1.0, NAN, INF, 0.0105, 1e300]), label="t_end")
    try:
        res = flexspace.simulate(arm, t_end, **kw)
    except ModelError as err:
        line = str(err).splitlines()[0]
        assert line.split(":")[0].split("[")[0].split(".")[0] in ("q0", "v0", "inputs", "dt", "sample_dt", "t_end",
                                                                  "friction"), line
        return
    if res.ok:
        assert np.all(np.isfinite(res.q)) and np.all(np.isfinite(res.u))
        assert res.t[-1] == pytest.approx(t_end, rel=1e-9)
    else:
        assert res.status == "failed" and "t = " in res.message


@settings(**PROFILE)
@given(shape=st.sampled_from([(3,), (40,), (5,), (5, 1), (), (0,)]), poison=st.sampled_from([None, NAN, INF]),
       when=st.sampled_from([0.0, 0.005]))
def test_callable_inputs_are_checked_before_the_compiled_loop(shape, poison, when, arm):
    def u(t, q, v):
        out = np.full(shape, 0.1)
        if poison is not None and t >= when and out.size:
            out.flat[0] = poison
        return out

    try:
        res = flexspace.simulate(arm, 0.01, inputs=u, dt=1e-3)
    except ModelError as err:  # at the first call: nothing computed yet
        assert str(err).startswith("inputs: the input callable returned")
        assert shape != (arm.nv,) or (poison is not None and when == 0.0)
        return
    if shape == (arm.nv,) and poison is not None:  # bad from t = 5 ms on: the run stops, its samples stay
        assert res.status == "failed" and res.message.startswith("inputs: the input callable returned")
        assert "t = 0.005 s" in res.message and "every sample before is kept" in res.message
        assert res.t[-1] == pytest.approx(0.005) and np.all(np.isfinite(res.q)) and np.all(res.u == 0.1)
        return
    assert shape == (arm.nv,) and poison is None and res.ok
    assert np.all(res.u == 0.1)


@pytest.mark.parametrize("call,where", [
    (lambda r: r.forward_dynamics(np.r_[0, 0, 0, 0, 0, 0, 0, 0.0], np.zeros(7)), "q[3:7]"),  # zero quaternion
    (lambda r: r.forward_dynamics(r.neutral(), np.r_[np.zeros(6), NAN]), "v[6]"),
    (lambda r: r.forward_dynamics(r.neutral(), np.zeros(7), np.full(7, INF)), "u[0]"),
    (lambda r: r.mass_matrix(np.zeros(3)), "q: must have shape (8,)"),
    (lambda r: r.q_index("nope"), "q_index: unknown coordinate 'nope'"),
    (lambda r: r.v_index("nope"), "v_index: unknown coordinate 'nope'"),
    (lambda r: r.friction_dynamics(r.neutral(), np.zeros(7), mode="fast"), "mode: must be one of"),
    (lambda r: r.point("arm", [NAN, 0, 0], r.neutral()), "point('arm'"),
    (lambda r: flexspace.simulate(r, 0.01, q0=np.r_[0, 0, 0, 0.5, 0, 0, 0, 0.0], dt=1e-3), "q0[3:7]"),
    (lambda r: flexspace.simulate(r, 0.01, inputs=flexspace.SineInput(np.zeros(3)), dt=1e-3), "inputs.u0"),
    (lambda r: flexspace.simulate(r, 0.01, inputs=flexspace.SineInput(np.zeros(7), omega=NAN), dt=1e-3), "inputs.omega"),
    (lambda r: flexspace.simulate(r, 0.01, method="DOP854"), "method: unknown"),
    (lambda r: flexspace.simulate(r, 0.01, dt=1e-3, kink_substeps=0), "kink_substeps"),
    (lambda r: flexspace.simulate(r, 0.01, dt=1e-3, max_speed=NAN), "max_speed"),
    (lambda r: flexspace.simulate(r, 1e5, dt=1e-3, sample_dt=1e-3), "sample_dt: the run would record"),
])
def test_api_errors_name_the_argument(call, where, free):
    with pytest.raises(ModelError) as e:
        call(free)
    assert str(e.value).startswith(where) or where in str(e.value), str(e.value)


# ---------------------------------------------------------------------------------- writes
def _fail_midway(monkeypatch, target, attr):
    real = getattr(target, attr)

    def broken(self_or_path, *a, **k):
        path = next((x for x in (self_or_path,) + a if isinstance(x, (str, os.PathLike))), None) or k.get("path")
        if path is not None:
            with open(path, "wb") as f:
                f.write(b"partial")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(target, attr, broken)
    return real


def _ds(arm):
    res = flexspace.simulate(arm, 0.01, dt=1e-3)
    sc = scenario.scenario_from_dict({"name": "w", "duration": 0.01}, "w.toml")
    return results.to_dataset(scenario.Run(sc, "main", arm, small_robot(), res, 0.0))


@pytest.mark.parametrize("writer", ["netcdf", "csv", "figure", "index", "report"])
def test_a_failed_write_keeps_the_earlier_file_and_leaves_no_partial_one(writer, arm, tmp_path, monkeypatch):
    import matplotlib.figure
    import xarray as xr

    from flexspace.io import plots

    ds = _ds(arm)
    out = tmp_path / "o"
    make = {"netcdf": lambda: results.save(ds, out / "r.nc"),
            "csv": lambda: results.to_csv(ds, out / "r.csv"),
            "figure": lambda: plots.joint_panels([("q", ds.time.values, ds.q.values, "-")], "q", "q", out / "f",
                                                 n_panels=1),
            "index": lambda: (out.mkdir(exist_ok=True), sweep.write_index(out / "index.csv", {"run0000": {"id": "run0000", "status": "ok", "error": ""}})),
            "report": lambda: atomic.write_text(out / "report.md", "# report\n")}[writer]
    old_umask = os.umask(0o022)
    try:
        make()
    finally:
        os.umask(old_umask)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    for p in out.iterdir():
        assert stat.S_IMODE(p.stat().st_mode) == 0o644, p
    if writer == "netcdf":
        _fail_midway(monkeypatch, xr.Dataset, "to_netcdf")
    elif writer == "figure":
        _fail_midway(monkeypatch, matplotlib.figure.Figure, "savefig")
    else:
        import csv as csvmod

        class Broken:
            def __init__(self, f, *a, **k):
                self.f = f

            def __getattr__(self, name):
                def w(*a, **k):
                    self.f.write("partial")
                    raise OSError(28, "No space left on device")
                return w

        monkeypatch.setattr(csvmod, "writer", Broken)
        monkeypatch.setattr(csvmod, "DictWriter", Broken)
        if writer == "report":
            monkeypatch.setattr(atomic.os, "fsync", lambda fd: (_ for _ in ()).throw(OSError(28, "No space left")))
    with pytest.raises((OutputError, OSError)):
        make()
    after = {p.name: p.read_bytes() for p in out.iterdir()}
    assert after == before  # the earlier files, unchanged, and nothing else


def test_a_writer_killed_mid_write_leaves_the_old_file_and_a_partial_that_is_cleaned(tmp_path):
    """SIGKILL inside atomic_path (no exception handler runs): the target keeps its old bytes, the
    half-written temporary file is not a result (a hidden .part file) and remove_partial clears it."""
    import subprocess
    import sys
    import textwrap

    target = tmp_path / "run0000.nc"
    target.write_bytes(b"old")
    code = textwrap.dedent(f"""
        import os, signal
        from flexspace.io import atomic
        with atomic.atomic_path({str(target)!r}) as tmp:
            open(tmp, "wb").write(b"half")
            os.kill(os.getpid(), signal.SIGKILL)
    """)
    assert subprocess.run([sys.executable, "-c", code]).returncode == -9
    assert target.read_bytes() == b"old"
    partial = [p for p in tmp_path.iterdir() if p != target]
    assert len(partial) == 1 and partial[0].name.startswith(".run0000.nc.") and ".part" in partial[0].name
    assert atomic.remove_partial(tmp_path) == 1
    assert sorted(tmp_path.iterdir()) == [target]


def test_outputs_cannot_escape_or_land_on_a_file(files, tmp_path, capsys):
    data = small_scenario()
    data["variants"] = [{"name": "../../x"}]
    f = files / "escape.toml"
    f.write_text(toml(data))
    assert cli(["run", str(f), "-o", str(tmp_path / "o")]) == 2
    assert "cannot be part of a file name" in capsys.readouterr().err
    ok = files / "ok.toml"
    ok.write_text(toml(small_scenario()))
    (tmp_path / "file").write_text("x")
    for o in (tmp_path / "file", tmp_path / "file" / "sub"):
        assert cli(["run", str(ok), "-o", str(o), "--no-plots"]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and "is a file" in err
    assert (tmp_path / "file").read_text() == "x"


# ---------------------------------------------------------------------------------- command line
@settings(**PROFILE)
@given(data=st.data())
def test_cli_check_of_malformed_files_is_one_line_exit_2(data, files, capsys):
    kind = data.draw(st.sampled_from(["robot", "scenario", "sweep", "empty", "binary"]), label="kind")
    if kind in ("robot", "scenario", "sweep"):
        base = {"robot": small_robot(), "scenario": small_scenario(), "sweep": small_sweep()}[kind]
        path = data.draw(st.sampled_from(leaves(base)), label="key")
        value = data.draw(st.sampled_from([NAN, INF, -1.0, "x", [], DELETE]), label="value")
        text = toml(mutate(base, path, value))
    else:
        text = "" if kind == "empty" else "\udcff"
    f = files / f"cli-{kind}.toml"
    f.write_bytes(text.encode("utf-8", "surrogateescape"))
    (files / "s.toml").write_text(toml(small_scenario()))
    code = cli(["check", str(f)])
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    if code == 0:
        assert ": ok (" in out
    else:
        assert code == 2 and err.count("\n") == 1 and err.startswith("flexspace: error: "), err


# ---------------------------------------------------------------------------------- the corpus
def robot_case(path, value):
    return lambda: flexspace.robot_from_dict(mutate(small_robot(), path, value), "r.toml")


def friction_case(**f):
    def make():
        d = small_robot()
        d["joints"][0]["friction"] = f
        return flexspace.robot_from_dict(d, "r.toml")
    return make


def rigid_link_friction():
    d = small_robot()
    j = d["joints"][0]
    j.update(flexible=False)
    j.pop("stiffness")
    j.pop("damping")
    j["friction"]["location"] = "link"
    return flexspace.robot_from_dict(d, "r.toml")


CORPUS = [
    (robot_case(("bodies", 1, "mass"), INF), "r.toml: bodies[1].mass: Input should be a finite number"),
    (robot_case(("bodies", 0, "length"), INF), "bodies[0].length: Input should be a finite number"),
    (robot_case(("bodies", 0, "EIz"), INF), "bodies[0].EIz"),
    (robot_case(("bodies", 0, "rhoA"), float("1e309")), "bodies[0].rhoA"),
    (robot_case(("joints", 0, "stiffness"), NAN), "joints[0].stiffness"),
    (robot_case(("bodies", 1, "com"), [NAN, 0.0, 0.0]), "bodies[1].com[0]"),
    (robot_case(("joints", 0, "axis"), [0.0, NAN, 1.0]), "joints[0].axis[1]"),
    (robot_case(("joints", 0, "at"), [0.0, 0.0, INF]), "joints[0].at"),
    (robot_case(("gravity",), [0.0, 0.0, NAN]), "gravity[2]"),
    (robot_case(("loads", 0, "force"), [NAN, 0.0, 0.0]), "loads[0].force[0]"),
    (robot_case(("joints", 1, "rotation_deg"), [NAN, 0.0, 0.0]), "joints[1].rotation_deg[0]"),
    (robot_case(("bodies", 1, "inertia"), [NAN, 1.0, 1.0]), "bodies[1].inertia: inertia values must be finite"),
    (robot_case(("joints", 0, "friction", "mu"), INF), "joints[0].friction.mu"),
    (robot_case(("joints", 0, "rotor", "mass"), NAN), "joints[0].rotor.mass"),
    (robot_case(("bodies", 0, "damping_ratio"), NAN), "bodies[0].damping_ratio"),
    (friction_case(), "a friction table needs a coefficient"),
    (friction_case(friction_arm=0.01), "a friction table needs a coefficient"),
    (friction_case(mu=0.1), "the friction load is always 0"),
    (friction_case(mu=0.1, friction_arm=0.01, stribeck_velocity=0.1), "'stribeck_velocity' is not used by law 'coulomb'"),
    (friction_case(law="tanh", mu=0.1, friction_arm=0.01, lugre_sigma0=5.0), "'lugre_sigma0' is not used"),
    (friction_case(law="tanh", mu=0.1, friction_arm=0.01, stick_velocity=1e-5), "'stick_velocity' is not used"),
    (rigid_link_friction, "friction.location = 'link' needs a flexible joint"),
    (lambda: flexspace.robot_from_dict({**free_robot(), "joints": [{**free_robot()["joints"][0], "at": [1, 0, 0]},
                                                                     free_robot()["joints"][1]]}, "r.toml"),
     "r.toml: joints[0].at: a free joint has no 'at'"),
    (lambda: flexspace.load_robot("missing/robot.toml"), "missing/robot.toml: file not found"),
    # text or numbers where numbers or booleans go: once coerced silently ("0.5" -> 0.5, 1 -> true, "yes" -> true)
    (robot_case(("bodies", 1, "mass"), "0.5"), "r.toml: bodies[1].mass: Input should be a valid number, not the text '0.5'"),
    (robot_case(("bodies", 1, "com"), ["0", "0", "0"]), "r.toml: bodies[1].com: Input should be a valid number"),
    (robot_case(("bodies", 0, "modes_y"), "2"), "r.toml: bodies[0].modes_y: Input should be a valid number"),
    (robot_case(("joints", 0, "flexible"), 1), "r.toml: joints[0].flexible: Input should be true or false, not the number 1"),
    (robot_case(("bodies", 0, "geometric_stiffening"), "yes"), "bodies[0].geometric_stiffening: Input should be true or false"),
    (robot_case(("joints", 0, "friction", "use_preload"), "false"), "joints[0].friction.use_preload: Input should be true or false"),
    # empty names (coordinate labels '.mode_y1', a cross named '')
    (robot_case(("joints", 0, "name"), ""), "r.toml: joints[0].name: String should have at least 1 character"),
    (lambda: flexspace.robot_from_dict(mutate(mutate(mutate(small_robot(), ("bodies", 1, "name"), ""),
                                                     ("joints", 1, "child"), ""), ("loads", 0, "body"), ""), "r.toml"),
     "r.toml: bodies[1].name: String should have at least 1 character"),
    # two coordinates with one label: a rigid joint named like the flexible joint's motor coordinate
    (lambda: flexspace.robot_from_dict(mutate(mutate(mutate(small_robot(), ("joints", 1, "type"), "revolute"),
                                                     ("joints", 1, "axis"), [0.0, 0.0, 1.0]),
                                              ("joints", 1, "name"), "hub.motor"), "r.toml"),
     "r.toml: coordinate label 'hub.motor' of joint 'hub.motor' is also a coordinate of joint 'hub'"),
    (lambda: flexspace.robot_from_dict(mutate(free_robot(), ("joints", 1, "name"), "base.x"), "r.toml"),
     "r.toml: coordinate label 'base.x'"),
    (lambda: flexspace.robot_from_dict(mutate(small_robot(), ("joints", 0, "name"), "hub\nx"), "r.toml"),
     "r.toml: joints[0].name: name 'hub\\nx': '\\n' cannot be in a name"),
    (lambda: flexspace.robot_from_dict(mutate(small_robot(), ("bodies", 1, "name"), "*"), "r.toml"),
     "r.toml: bodies[1].name: name '*': '*' cannot be in a name"),
    (lambda: flexspace.robot_from_dict(mutate(small_robot(), ("bodies", 1, "inertia"), [2e-4, "3e-4", 3e-4]), "r.toml"),
     "r.toml: bodies[1].inertia: inertia values must be numbers, not text"),
    (lambda: flexspace.preset("nope.toml"), "nope.toml: robot file not found"),
]


@pytest.mark.parametrize("k", range(len(CORPUS)))
def test_corpus_of_hostile_inputs_is_rejected_clearly(k):
    make, expect = CORPUS[k]
    with pytest.raises(ModelError) as e:
        make()
    assert expect in str(e.value).splitlines()[0], str(e.value)


# ---------------------------------------------------------------------------------- long runs
def test_long_run_reports_progress_often_and_stops_on_ctrl_c_keeping_samples(arm):
    """The compiled loop runs in wall-time-bounded chunks: progress at least every ~0.2 s, and a
    SIGINT between chunks ends the run with status 'interrupted' and every sample so far."""
    import signal
    import threading
    import time

    calls = []

    def progress(t, t_end):
        calls.append(time.perf_counter())
        if len(calls) == 6:  # Ctrl-C from another thread, as a terminal would send it
            threading.Timer(0.0, lambda: os.kill(os.getpid(), signal.SIGINT)).start()

    t0 = time.perf_counter()
    res = flexspace.simulate(arm, 1e4, dt=1e-3, sample_dt=1.0, progress=progress)
    wall = time.perf_counter() - t0
    assert res.status == "interrupted" and "interrupted" in res.message
    assert 0 < res.t_reached < 1e4 and res.t[-1] <= res.t_reached and res.t.size >= 1
    assert np.all(np.isfinite(res.q))
    gaps = np.diff(calls)
    assert gaps.max() < 1.5, gaps  # ~0.2 s chunks; generous for a loaded machine
    assert wall < 30


def test_cli_ctrl_c_saves_an_interrupted_result_and_exits_130(files, tmp_path, arm):
    import signal
    import subprocess
    import sys
    import time

    data = small_scenario()
    data.update(duration=1e4, variants=[])
    data["integrator"].update(dt=1e-3, sample_dt=1.0)
    f = files / "long.toml"
    f.write_text(toml(data))
    (tmp_path / "o").mkdir()
    earlier = results.save(_ds(arm), tmp_path / "o" / "s-main.nc").read_bytes()  # a rerun must not replace it
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (str(flexspace.__path__[0].rsplit("/", 1)[0]),
                                                                    os.environ.get("PYTHONPATH", "")) if p))
    p = subprocess.Popen([sys.executable, "-m", "flexspace.app.cli", "run", str(f), "-o", str(tmp_path / "o"),
                          "--no-plots"], stderr=subprocess.PIPE, text=True, env=env)
    import threading

    got = []
    reader = threading.Thread(target=lambda: got.extend(iter(lambda: p.stderr.read(1), "")), daemon=True)
    reader.start()
    deadline = time.time() + 180
    while time.time() < deadline and p.poll() is None and "%" not in "".join(got):
        time.sleep(0.2)  # wait for the progress bar: the run is under way
    assert "%" in "".join(got), "".join(got)
    t_sig = time.time()
    p.send_signal(signal.SIGINT)
    p.wait(timeout=60)
    reader.join(timeout=10)
    err = "".join(got)
    assert p.returncode == 130, err
    assert time.time() - t_sig < 10
    last = err.strip().splitlines()[-1]
    assert last.startswith("flexspace: ") and "interrupted at t = " in last and "Traceback" not in err
    ds = flexspace.load_result(tmp_path / "o" / "s-main-interrupted.nc")
    assert ds.attrs["status"] == "interrupted" and ds.time.size >= 1
    assert (tmp_path / "o" / "s-main.nc").read_bytes() == earlier
    assert "s-main-interrupted.nc, and the earlier s-main.nc stays" in err


# ---------------------------------------------------------------------------------- issue 17: the next round
def _modal_arrays():
    n, s = 3, 2
    rng = np.random.default_rng(0)
    a = {"positions": np.array([[0.0, 0, 0], [0.5, 0, 0], [1.0, 0, 0]]), "masses": np.ones(n),
         "Phi": rng.normal(size=(n, 3, s)) * 0.1, "Psi": rng.normal(size=(n, 3, s)) * 0.1, "K": np.diag([100.0, 400.0])}
    a["Phi"][0] = 0.0
    a["Psi"][0] = 0.0
    return a


@pytest.mark.parametrize("change,body,rule", [
    (dict(inertia=np.tile(np.eye(3) * 1e-3, (3, 1, 1))), {}, "unknown array(s) 'inertia'"),  # typo of 'inertias'
    (dict(K=np.diag([100.0, 400.0]) + 1j), {}, "array 'K' is not real numbers (dtype complex128)"),
    (dict(K=np.eye(2, dtype=bool)), {}, "array 'K' is not real numbers (dtype bool)"),
    (dict(K=np.diag([1e20, 400.0])), {}, "array 'K' has 1e+20, beyond the magnitude"),
    (dict(node_names=np.array([["a"], ["b"], ["c"]])), {}, "'node_names' has shape (3, 1), expected (3,)"),
    (dict(node_names=np.array(["", "b", "c"])), {}, "'node_names' has an empty name"),
    (dict(C=np.eye(2) * 0.1), {"damping_ratio": 0.02}, "damping_ratio: the data file gives 'C' as well"),
    # a skew part (a circulatory force) np.allclose's default tolerances let through (session-16 probe)
    (dict(K=np.array([[100.0, 5.0], [5.00004, 120.0]])), {}, "K must be symmetric positive semi-definite"),
    (dict(K=np.array([[1e-8, 4e-9], [-4e-9, 1e-8]])), {}, "K must be symmetric positive semi-definite"),
    (dict(C=np.array([[0.1, 0.01], [0.0, 0.1]])), {}, "C must be symmetric positive semi-definite"),
    (dict(node_names=np.array([b"a", b"b", b"c"])), {}, "'node_names' must be an array of text"),  # was "b'a'"
    (dict(node_names=np.array([0.5, 1.5, 2.5])), {}, "'node_names' must be an array of text"),
])
def test_modal_data_that_would_be_misread_is_rejected(change, body, rule, tmp_path):
    np.savez(tmp_path / "panel.npz", **{**_modal_arrays(), **change})
    robot = {"name": "m", "bodies": [{"name": "hub", "type": "rigid", "mass": 10.0, "inertia": [1, 1, 1]},
                                     {"name": "panel", "type": "modal", "data": "panel.npz", **body}],
             "joints": [{"name": "fix", "type": "fixed", "child": "hub"},
                        {"name": "j", "type": "revolute", "parent": "hub", "child": "panel", "axis": [0, 0, 1]}]}
    with pytest.raises(ModelError) as e:
        flexspace.robot_from_dict(robot, "m.toml", base_dir=tmp_path)
    line = clear(e.value, "m.toml: bodies[1] ('panel')")
    assert rule in line, line


@pytest.mark.parametrize("content,rule", [
    (None, "is not an .npz file (a single NumPy array (.npy))"),  # np.save'd: was "does not support the context manager"
    (b"name = 'x'\n", "is not an .npz file (not a zip archive)"),  # text: was "This file contains pickled (object) data"
    ("dir", "is a directory, not an .npz file"),
])
def test_modal_data_file_that_is_not_an_npz_is_named_so(content, rule, tmp_path):
    f = tmp_path / "panel.npz"
    if content is None:
        with open(f, "wb") as fh:
            np.save(fh, np.ones(3))
    elif content == "dir":
        f.mkdir()
    else:
        f.write_bytes(content)
    robot = {"name": "m", "bodies": [{"name": "p", "type": "modal", "data": "panel.npz"}],
             "joints": [{"name": "f", "type": "fixed", "child": "p"}]}
    with pytest.raises(ModelError) as e:
        flexspace.robot_from_dict(robot, "m.toml", base_dir=tmp_path)
    assert rule in clear(e.value, "m.toml: bodies[0] ('p').data: ")


def _scenario_error(data, d):
    with pytest.raises(ModelError) as e:
        sc = scenario.scenario_from_dict(data, "s.toml", "", d)
        for v in sc.spec.variants or [None]:
            scenario.prepare(sc, v)
    return clear(e.value, "s.toml")


def _sc(**top):
    d = small_scenario()
    d["variants"] = [{"name": "a"}]
    d.update(top)
    return d


RAMP = {"coordinate": "hub.motor", "type": "ramp", "rate": 1.0, "t_ramp": 0.01}


@pytest.mark.parametrize("make,rule", [
    # keys that were silently not read
    (lambda: _sc(inputs={"type": "none", "joint_torques": [1.0]}), "inputs: 'joint_torques' is not used by inputs of type 'none'"),
    (lambda: _sc(inputs={"type": "constant", "joint_torques": [1.0], "frequency_hz": 2.0}),
     "inputs: 'frequency_hz' is not used by inputs of type 'constant'"),
    (lambda: _sc(inputs={"type": "constant", "joint_torques": [1.0], "base_force": [1.0, 0.0, 0.0]}),
     "inputs.base_force: the robot has no free base"),
    (lambda: _sc(integrator={"method": "rk4", "dt": 1e-3, "sample_dt": 2e-3, "rho_inf": 0.5}),
     "integrator.rho_inf: not used by method 'rk4'"),
    (lambda: _sc(integrator={"method": "implicit", "dt": 1e-3, "sample_dt": 2e-3, "kink_substeps": 2}),
     "integrator.kink_substeps: not used by method 'implicit'"),
    (lambda: _sc(integrator={"method": "DOP853", "sample_dt": 2e-3, "kink_substeps": 2}),
     "integrator.kink_substeps: not used by method 'DOP853'"),
    (lambda: _sc(integrator={"method": "DOP853", "sample_dt": 2e-3, "dt": 5e-4}),
     "integrator.dt: not used by method 'DOP853'"),
    (lambda: _sc(variants=[{"name": "a", "controller": {"type": "pd"}}]), "variants[0].controller: the scenario's inputs"),
    (lambda: _sc(motion=[{**RAMP, "goal": 3.0}]), "motion[0]: 'goal' is not used by a motion of type 'ramp'"),
    (lambda: _sc(inputs={"type": "controller", "controller": {"type": "paper", "kp": 1.0},
                         "trajectory": {"duration": 0.01, "targets": [0.1]}}),
     "inputs.controller: 'kp' is not used by the 'paper' controller"),
    (lambda: _sc(overrides="x"), "s.toml: overrides: Input should be a table, not the text 'x'"),
    # found by `check` and before any run, no longer only when the run starts
    (lambda: _sc(motion=[{**RAMP, "coordinate": "nope"}]), "motion[0].coordinate: 'nope' is not a coordinate"),
    (lambda: _sc(motion=[{**RAMP, "coordinate": "hub.deflection"}] * 2),
     "motion[1].coordinate: 'hub.deflection' is prescribed twice"),
    (lambda: _sc(motion=[RAMP]), "motion[0].coordinate: 'hub.motor' is the slip coordinate of a friction joint"),
    # names that look like another (session-19 probe): trailing space, decomposed accents, bidi controls, case
    (lambda: _sc(variants=[{"name": "a "}]), "variants[0].name: 'a ' begins or ends with white space"),
    (lambda: _sc(variants=[{"name": "cafe\u0301"}]), "is not in Unicode's composed form (NFC"),
    (lambda: _sc(variants=[{"name": "a\u202eb"}]), "invisible or control character (U+202E, RIGHT-TO-LEFT OVERRIDE)"),
    (lambda: _sc(variants=[{"name": "a\u200bb"}]), "invisible or control character (U+200B"),
    (lambda: _sc(name="s\u00a0"), r"name: 's\xa0' begins or ends with white space"),
    (lambda: _sc(variants=[{"name": "Fast"}, {"name": "fast"}]), "variants: 'fast' and 'Fast' differ only in case"),
    # names that do not travel (session-20 probe)
    (lambda: _sc(name="a:b"), "name: 'a:b' holds ':', which file names cannot hold on every system"),
    (lambda: _sc(variants=[{"name": "x*"}]), "variants[0].name: 'x*' holds '*'"),
    (lambda: _sc(variants=[{"name": "ends."}]), "'ends.' ends with '.'"),
    (lambda: _sc(variants=[{"name": "-rf"}]), "'-rf' begins with '-'"),
    (lambda: _sc(variants=[{"name": "nul"}]), "'nul' is a device name on Windows (NUL)"),
    # stick_events that a file's friction cannot have: refused when the file loads (check passed it)
    (lambda: _sc(integrator={"method": "radau3", "dt": 1e-3, "sample_dt": 2e-3, "friction": "lagged",
                             "stick_events": True}),
     "integrator.stick_events = true: integrator.friction = 'lagged' has no stick-slip events to locate"),
    (lambda: _sc(integrator={"method": "implicit", "dt": 1e-3, "sample_dt": 2e-3, "stick_events": True},
                 variants=[{"name": "a", "friction": "off"}]),
     "integrator.stick_events = true: variants[0].friction = 'off' has no stick-slip events"),
    # what run refused after check said ok: the coordinate rules are checked when the scenario loads
    (lambda: {**_sc(robot="free.toml", motion=[{**RAMP, "coordinate": "base.wx"}], overrides={}, initial={}),
              "inputs": {"type": "none"}}, "motion[0].coordinate: 'base.wx' is a base angular velocity"),
    (lambda: _sc(motion=[RAMP], integrator={"method": "implicit", "dt": 1e-3, "sample_dt": 2e-3}),
     "motion: prescribed motion runs with integrator.method = 'rk4'"),
    # one coordinate given twice (the last silently won)
    (lambda: _sc(initial={"q": {"hub.motor_deg": 2.0, "hub.motor": 0.1}}), "coordinate 'hub.motor' is also given as"),
    # text for a number
    (lambda: _sc(duration="0.02"), "s.toml: duration: Input should be a valid number, not the text '0.02'"),
    (lambda: _sc(initial={"q": {"hub.motor": "1"}}), "s.toml: initial.q: Input should be a valid number"),
    # the variant that made the robot what it is is named
    (lambda: _sc(variants=[{"name": "b", "joints": "rigid"}]), "s.toml (variant 'b'): initial.q.'hub.motor_deg'"),
    (lambda: _sc(variants=[{"name": "b", "overrides": {"joints.hub.stiffness": -1.0}}]),
     "after the overrides of variant 'b'"),
    (lambda: _sc(robot="."), "s.toml: robot: '.' is a directory, not a robot file"),
    (lambda: _sc(overrides={"bodies.nope.mass": 1.0}), "overrides.'bodies.nope.mass': no body named 'nope'"),
    (lambda: _sc(overrides={"": 1.0}), "overrides.'': an empty part in the dotted key"),
    (lambda: _sc(overrides={"bodies..mass": 1.0}), "an empty part in the dotted key"),
    (lambda: _sc(duration=2.0, integrator={"method": "rk4", "dt": 1e-12, "sample_dt": 1e-3}),
     "s.toml: integrator.dt: 1e-12 s over duration = 2 s is 2e+12 steps, more than the 1e+08"),  # was a hang
    # found by the session-15 probe: accepted, and meaningless
    (lambda: _sc(inputs={"type": "sine", "joint_torques": [0.5], "frequency_hz": 1e5}),
     "inputs.frequency_hz: 100000 Hz is at or above the step's Nyquist frequency"),
    (lambda: _sc(inputs={"type": "sine", "joint_torques": [0.5], "frequency_hz": 0.0}),
     "inputs.frequency_hz: Input should be greater than 0"),
    (lambda: _sc(integrator={"method": "DOP853", "sample_dt": 0.003}),
     "duration: 0.02 s is not a whole multiple of integrator.sample_dt = 0.003 s"),
    (lambda: _sc(integrator={"method": "DOP853", "sample_dt": 2e-3}, variants=[{"name": "a", "friction": "implicit"}]),
     "variants[0].friction: 'implicit': the adaptive method 'DOP853' runs without friction"),
    (lambda: _sc(figures=["fig99"]), "figures[0]: Input should be 'fig08'"),
    (lambda: _sc(inputs={"type": "controller", "controller": {"type": "pd", "control_dt": 0.5},
                         "trajectory": {"duration": 0.01, "targets": [0.1]}}),
     "inputs.controller.control_dt: 0.5 s is longer than the run"),
    (lambda: _sc(inputs={"type": "controller", "controller": {"type": "paper", "controlled": []},
                         "trajectory": {"duration": 0.01, "targets": [0.1]}}),
     "inputs.controller.controlled: List should have at least 1 item"),
    (lambda: _sc(inputs={"type": "controller", "controller": {"type": "paper", "controlled": ["base", "joints"], "control_dt": 0.01},
                         "trajectory": {"duration": 0.01, "targets": [0.1]}}),
     "inputs.controller.controlled: 'base': this robot has no base coordinates (a fixed base)"),
    (lambda: _sc(inputs={"type": "controller", "controller": {"type": "paper", "gains": {"base_rotation": [1.0, 1.0]}, "control_dt": 0.01},
                         "trajectory": {"duration": 0.01, "targets": [0.1]}}),
     "inputs.controller.gains.base_rotation: the group has no coordinate on this robot"),
    (lambda: _sc(inputs={"type": "controller", "controller": {"type": "realisable", "reaction_wheel": True, "control_dt": 0.01},
                         "trajectory": {"duration": 0.01, "targets": [0.1]}}),
     "inputs.controller.reaction_wheel: the robot has no free base"),
])
def test_scenario_keys_that_would_be_ignored_or_misnamed_are_rejected(make, rule, files):
    line = _scenario_error(make(), files)
    assert rule in line, line


@pytest.mark.parametrize("change,rule", [
    (lambda d: d["parameters"].append({"name": "mu2", "key": "joints.hub.friction.mu", "values": [0.3]}),
     "key 'joints.hub.friction.mu' is also set by parameter 'mu'"),
    (lambda d: d.update(samples=5), "'samples' is for modes 'random' and 'lhs', not 'grid'"),
    (lambda d: d.update(reference_variant="a"), "'reference_variant' is only used by the metric 'friction_lag'"),
    (lambda d: (d.update(duration=0.01), d["parameters"].append({"name": "T", "key": "scenario.duration", "values": [0.02]})),
     "'duration' and parameter 'T' (scenario.duration) both set"),
    (lambda d: d["parameters"].append({"name": "x", "key": "scenario.", "values": [1.0]}), "has an empty part"),
    (lambda d: d["parameters"].append({"name": "x", "key": "scenario.duration.x", "values": [1.0]}),
     "'duration' is a value in the scenario, not a table"),  # was an internal error (TypeError), exit 1
    (lambda d: d.update(metrics=["base_drift"]), "metrics: 'base_drift' cannot be computed: the robot has no free base"),
    (lambda d: d.update(metrics=["tracking_rms"]), "metrics: 'tracking_rms' cannot be computed"),
    (lambda d: d["parameters"][0].update(values=["0.1", "0.2"]), "friction.mu: Input should be a valid number, not the text '0.1'"),
    (lambda d: (d.update(mode="random"), d["parameters"].__setitem__(
        0, {"name": "mu", "key": "joints.hub.friction.mu", "min": 0.0, "max": 0.1, "n": 7})),
     "parameter 'mu': 'n' (points of a grid) is not used by mode 'random'"),
    (lambda d: d["parameters"].append({"name": "all_k", "key": "joints.*.stiffness", "values": [350.0]}),
     "keys 'joints.hub.stiffness' and 'joints.*.stiffness' set the same value"),
    (lambda d: d["parameters"].append({"name": "ov", "key": "scenario.overrides", "values": [{"joints.hub.stiffness": 50.0}]}),
     "sweep a robot key itself"),
])
def test_sweep_definitions_that_would_lose_a_value_are_rejected(change, rule, files):
    (files / "s.toml").write_text(toml(small_scenario()))
    d = small_sweep()
    change(d)
    f = files / "bad-sweep2.toml"
    f.write_text(toml(d))
    with pytest.raises(ModelError) as e:
        sw, p = sweep.load_sweep(f)
        sweep.validate_sweep(sw, p)
    line = clear(e.value, str(f))
    assert rule in line, line


def test_cli_run_checks_every_variant_before_the_first_runs(files, tmp_path, capsys):
    data = small_scenario()
    data["variants"] = [{"name": "a"}, {"name": "b", "overrides": {"joints.hub.stiffness": -1.0}}]
    f = files / "second-bad.toml"
    f.write_text(toml(data))
    assert cli(["run", str(f), "-o", str(tmp_path / "o"), "--no-plots"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "variant 'b'" in err and "stiffness" in err, err
    assert not list((tmp_path / "o").glob("*.nc"))  # variant a was not run: nothing written


@pytest.mark.parametrize("argv,rule", [
    (["--convergence", "--modes", "a,b"], "--modes: 'a,b' is not a comma-separated list of at least two different mode counts"),
    (["--convergence", "--modes", "0,1"], "--modes: '0,1' is not a comma-separated list of at least two different mode counts"),
    (["--convergence", "--modes", "2,2"], "--modes: '2,2' is not a comma-separated list of at least two different"),
    (["--convergence", "--torques", "nan"], "--torques: 'nan' is not a comma-separated list of finite numbers"),
    (["--convergence", "--dt", "nan"], "--dt: must be a finite time > 0 s, got nan"),
    (["--convergence", "--torques", "x"], "--torques: 'x' is not a comma-separated list of finite numbers"),
    (["--convergence", "--basis", "cb"], "--basis: one of interface, craig-bampton, cantilever, not 'cb'"),
    (["--modes", "1,3"], "--modes: an option of --convergence; add --convergence or leave it out"),  # was ignored
    (["--dt", "1e-3"], "--dt: an option of --convergence"),
])
def test_cli_check_convergence_options_are_one_line_exit_2(argv, rule, files, capsys):
    assert cli(["check", str(files / "arm.toml"), *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and rule in err, err


def test_cli_convergence_on_a_scenario_and_debug_keep_exit_2(files, capsys):
    (files / "s2.toml").write_text(toml(small_scenario()))
    assert cli(["check", str(files / "s2.toml"), "--convergence"]) == 2
    assert "--convergence is for robot files" in capsys.readouterr().err
    assert cli(["--debug", "check", str(files / "nope.toml")]) == 2  # the traceback, and the same exit code
    err = capsys.readouterr().err
    assert "Traceback" in err and err.strip().splitlines()[-1] == f"flexspace: error: {files / 'nope.toml'}: file not found"


@pytest.mark.parametrize("call,where", [
    (lambda r: r.forward_dynamics([str(x) for x in r.neutral()], np.zeros(7)), "q: expected 8 real numbers, got text"),
    (lambda r: r.forward_dynamics(r.neutral() + 0j, np.zeros(7)), "q: expected 8 real numbers, got complex numbers"),
    (lambda r: r.forward_dynamics(r.neutral(), np.zeros(7, bool)), "v: expected 7 real numbers, got booleans"),
    (lambda r: flexspace.simulate(r, 0.01, dt=1e-3, q0=["0"] * 8), "q0: expected 8 real numbers"),
    (lambda r: r.joint_angles(np.zeros((3, 2))), "joint_angles: q must have shape (8,) or (N, 8)"),
    (lambda r: flexspace.trajectory.Quintic([0.0], [NAN], 1.0), "trajectory.qe: must be finite"),
    (lambda r: flexspace.trajectory.Quintic([0.0], [1.0], NAN), "trajectory.t_e: must be a finite time > 0 s"),
    (lambda r: flexspace.control.JointPD(r, flexspace.trajectory.Quintic([0.0], [1.0], 1.0), kp=NAN), "kp: must be finite"),
    (lambda r: flexspace.control.JointPD(r, flexspace.trajectory.Quintic([0.0], [1.0], 1.0), kp=-1.0), "kp: must be finite"),
    (lambda r: flexspace.control.JointPD(r, flexspace.trajectory.Quintic([0.0], [1.0], 1.0), control_dt=0.0),
     "control_dt: must be finite and > 0"),
    (lambda r: flexspace.control.JointPD(r, 3.0), "trajectory: expected a trajectory"),
    (lambda r: flexspace.control.PaperComputedTorque(r, flexspace.trajectory.Quintic([0.0], [1.0], 1.0),
                                                     gains={"nope": (1.0, 1.0)}), "gains: unknown group 'nope'"),
    (lambda r: flexspace.control.PaperComputedTorque(r, flexspace.trajectory.Quintic([0.0], [1.0], 1.0),
                                                     controlled=("legs",)), "controlled: unknown group 'legs'"),
    (lambda r: flexspace.load_robot(None), "load_robot: path must be a file path"),
    (lambda r: flexspace.preset(None), "preset: name must be a preset name"),
    (lambda r: flexspace.simulate(None, 1.0), "robot: expected a flexspace Robot"),
    (lambda r: flexspace.export(r, None), "export: path must be the file to write"),
    (lambda r: __import__("flexspace.analysis.modes", fromlist=["x"]).system_modes(r).table("x"),
     "table: count must be an integer >= 1"),
    (lambda r: __import__("flexspace.analysis.modes", fromlist=["x"]).system_modes(r).table(-5),
     "table: count must be an integer >= 1"),  # silently dropped the last 5 modes
    (lambda r: __import__("flexspace.analysis.linearize", fromlist=["x"]).linearize(r, outputs=None),
     "linearize: outputs must be a name or a non-empty list"),
    (lambda r: __import__("flexspace.analysis.linearize", fromlist=["x"]).linearize(r, inputs=None),
     "linearize: inputs must be 'drives' or a list of v labels"),
    (lambda r: __import__("flexspace.analysis.linearize", fromlist=["x"]).linearize(r).frequency_response("abc"),
     "frequency_response: omega must be a non-empty array of finite numbers"),
    (lambda r: __import__("flexspace.analysis.convergence", fromlist=["x"]).mode_convergence({"bodies": []}, [1.7, 2.2]),
     "counts: a list of integer mode counts"),
    (lambda r: __import__("flexspace.analysis.convergence", fromlist=["x"]).mode_convergence({"bodies": []}, [2, 2]),
     "counts: at least two different mode counts"),
    (lambda r: __import__("flexspace.analysis.convergence", fromlist=["x"]).mode_convergence({}, [1, 2]),
     "<dict>: a robot dict with 'bodies'"),
    (lambda r: flexspace.simulate("paper", 1.0), "robot: expected a flexspace Robot"),
    (lambda r: flexspace.Stepper(None, 1e-3), "robot: expected a flexspace Robot"),
    (lambda r: flexspace.simulate(r, 1.0, motion=["hub"]), "motion: a dict {v label: path}"),
    # a mistyped step would run for years: refused with the step count, by either fixed-step method
    (lambda r: flexspace.simulate(r, 2.0, dt=1e-12), "dt: 1e-12 s over t_end = 2 s is 2e+12 steps"),
    (lambda r: flexspace.simulate(r, 2.0, dt=1e-12, method="implicit"), "dt: 1e-12 s over t_end = 2 s is 2e+12 steps"),
])
def test_api_arguments_of_the_wrong_kind_are_named(call, where, free):
    with pytest.raises(ModelError) as e:
        call(free)
    assert str(e.value).startswith(where), str(e.value)


def test_urdf_overlay_modal_data_is_named_by_the_overlay_key(tmp_path):
    from pathlib import Path

    urdf = Path(__file__).parent / "data" / "panda" / "panda.urdf"
    ov = tmp_path / "flex.toml"
    ov.write_text('base = "fixed"\nlock = ["panda_finger_joint1", "panda_finger_joint2"]\n'
                  '[links.panda_link5]\ntype = "modal"\ndata = "nope.npz"\n')
    with pytest.raises(ModelError) as e:
        flexspace.load_robot(urdf, overlay=ov)
    assert f"links.panda_link5.data: file '{tmp_path / 'nope.npz'}' not found" in clear(e.value, f"{ov}: ")


def test_cli_check_takes_packaged_names_as_run_and_info_do(capsys):
    assert cli(["check", "paper-4.1-verification"]) == 0  # was "paper-4.1-verification: file not found", exit 2
    assert ": ok (scenario 'paper-4.1-verification'" in capsys.readouterr().out
    assert cli(["check", "paper"]) == 0
    assert ": ok (robot 'paper'" in capsys.readouterr().out


def test_cli_check_of_an_overlay_says_what_it_is(capsys):
    """An overlay checked as if it were a robot file was "bodies: Field required (and 4 more problems)"."""
    overlay = os.path.join(os.path.dirname(__file__), "..", "examples", "panda-flexible.toml")
    assert cli(["check", overlay]) == 2
    err = capsys.readouterr().err.strip()
    assert "a URDF overlay" in err and "--overlay" in err and len(err.splitlines()) == 1, err


@pytest.mark.parametrize("fmt,name,expected", [("mjcf", "x.urdf", "the suffix '.urdf' names URDF, but the format is MJCF"),
                                               ("urdf", "x.xml", "the suffix '.xml' names MJCF, but the format is URDF"),
                                               ("urdf", "", "is a directory; give the file to write")])
def test_cli_export_refuses_a_misleading_name(tmp_path, capsys, fmt, name, expected):
    """`export -f mjcf -o x.urdf` wrote MJCF under a .urdf name; `-o DIR` complained about the suffix."""
    out = tmp_path / name if name else tmp_path
    assert cli(["export", "paper", "-f", fmt, "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert expected in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "x.urdf").exists() and not (tmp_path / "x.xml").exists()


def test_cli_plot_of_a_one_joint_robot_and_a_bad_scale(arm, tmp_path, capsys):
    """The figures assumed six joints (an IndexError, exit 1, for any other robot); --scale nan was
    reported as a NaN modal coordinate."""
    f = tmp_path / "r.nc"
    results.save(_ds(arm), f)
    assert cli(["plot", str(f), "-o", str(tmp_path / "p")]) == 0
    assert (tmp_path / "p" / "w-main-torques.png").exists()
    capsys.readouterr()
    for scale in ("nan", "1e300"):  # 1e300: matplotlib's "Axis limits cannot be NaN or Inf" (found by probing)
        assert cli(["plot", str(f), "--animate", "--scale", scale, "-o", str(tmp_path / "p")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--scale: the deflection scale must be a number in [0, 1e6]" in err, err


# ------------------------------------------------------------------ outputs that would destroy an input
def _unchanged(path, before):
    assert path.read_bytes() == before, f"{path} was overwritten"


def test_no_command_writes_over_its_own_input(files, tmp_path, capsys):
    """view, export, import-urdf, fit and run --csv wrote over the file they read (found by probing):
    each is refused in one line, exit 2, and the input is left as it was."""
    arm = files / "arm.toml"
    before = arm.read_bytes()
    cases = [
        (["export", str(arm), "-f", "urdf", "-o", str(arm)], "is the input file"),
        (["export", str(arm), "-f", "urdf", "-o", str(files / "other.toml")], "the suffix '.toml' is not a URDF file's"),
        (["view", str(arm), "-o", str(arm)], "the viewer writes an HTML page"),
        (["import-urdf", "x.urdf", "--overlay", str(arm), "-o", str(arm)], "the input file"),
    ]
    for argv, rule in cases:
        assert cli(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert rule in err and len(err.splitlines()) == 1, (argv, err)
        _unchanged(arm, before)
    # an exported URDF exported again onto itself
    urdf = tmp_path / "arm.urdf"
    assert cli(["export", str(arm), "-o", str(urdf)]) == 0
    capsys.readouterr()
    u_before = urdf.read_bytes()
    assert cli(["export", str(urdf), "-o", str(urdf)]) == 2
    assert "is the input file" in capsys.readouterr().err
    _unchanged(urdf, u_before)
    # a measured record that sits in fit's output directory under the name fit.csv
    out = tmp_path / "fit"
    out.mkdir()
    rec = out / "fit.csv"
    rec.write_text("t,hub.angle,hub.torque\n0,0,0.1\n0.01,0.001,0.1\n0.02,0.002,0.1\n")
    r_before = rec.read_bytes()
    assert cli(["fit", str(arm), str(rec), "--param", "joints.hub.stiffness", "--friction", "off", "-o", str(out)]) == 2
    assert "is the input file" in capsys.readouterr().err
    _unchanged(rec, r_before)
    # run --csv: the scenario's input table has the name of the CSV the run writes
    sc = small_scenario()
    sc.update(name="tq", variants=[])
    sc["inputs"] = {"type": "table", "table": "tq-main.csv"}
    d = tmp_path / "run"
    d.mkdir()
    (d / "arm.toml").write_bytes(before)
    (d / "tq-main.csv").write_text("t,hub\n0,0.0\n0.05,0.5\n0.1,0.0\n")
    t_before = (d / "tq-main.csv").read_bytes()
    (d / "tq.toml").write_text(toml(sc))
    assert cli(["run", str(d / "tq.toml"), "-o", str(d), "--csv", "--no-plots"]) == 2
    assert "is the input file" in capsys.readouterr().err
    _unchanged(d / "tq-main.csv", t_before)


def test_runs_and_studies_that_would_take_hours_are_refused(free, arm):
    """A mistyped time or count ran for hours (probing: a 20 000 s run at 5e-4 s, Stepper.step over
    1e5 s, a 1e5-pose mode sweep): refused at once, naming the argument."""
    from flexspace.analysis.modes import mode_sweep

    with pytest.raises(ModelError, match=r"^dt: 0.0005 s over t_end = 1e\+06 s is 2e\+09 steps"):
        flexspace.simulate(free, 1e6, dt=5e-4, sample_dt=1.0)
    s = flexspace.Stepper(free, 5e-4)
    with pytest.raises(ModelError, match=r"^duration: 1e\+06 s at dt = 0.0005 s is 2e\+09 steps"):
        s.step(None, 1e6)
    with pytest.raises(ModelError, match="mode_sweep: 100000 poses, at most 2000"):
        mode_sweep(arm, arm.joints[0].name, np.linspace(0, 1, 100_000))
    with pytest.raises(ModelError, match="mode_sweep: count = 1000, but the robot has"):
        mode_sweep(arm, arm.joints[0].name, [0.0, 0.1], count=1000)


@pytest.mark.parametrize("make", [lambda Q: Q + 1j, lambda Q: Q.astype(str), lambda Q: Q > 0.5])
def test_batch_calls_refuse_what_a_float_conversion_would_change(make, free):
    """forward_dynamics_batch and body_poses_batch converted complex (imaginary part dropped), text and
    boolean arrays to numbers (found by probing); the single-state calls already refused them."""
    Q = np.tile(free.neutral(), (3, 1))
    for call in (lambda: free.forward_dynamics_batch(make(Q), np.zeros((3, free.nv))),
                 lambda: free.body_poses_batch(make(Q))):
        with pytest.raises(ModelError, match=r"^q: expected an array of shape \(N, 8\) of real numbers, got") as e:
            call()
        assert "\n" not in str(e.value)


def test_cli_angles_given_twice_are_refused(capsys):
    """`--at joint2=10,joint2=20` took the last value silently (found by probing)."""
    for cmd in (["modes", "paper", "--at", "joint2=10,joint2=20"], ["linearize", "paper", "--at", "joint2=10,joint2=20"]):
        assert cli(cmd + ["-o", "/tmp/never-written"]) == 2, cmd
        err = capsys.readouterr().err.strip()
        assert "--at: joint 'joint2' is given twice" in err and len(err.splitlines()) == 1, err


def test_joint_angles_refuse_non_finite_and_non_real(free):
    """joint_angles returned NaN for a NaN configuration (found by probing)."""
    q = free.neutral()
    q[-1] = NAN
    for bad, rule in ((q, "is nan, not a finite number"), (np.stack([free.neutral(), q]), "is nan, not a finite"),
                      (free.neutral() + 0j, "got complex numbers"), ("abc", "got text")):
        with pytest.raises(ModelError, match=rule) as e:
            free.joint_angles(bad)
        assert str(e.value).startswith("joint_angles: q") and "\n" not in str(e.value)


def test_sweep_summary_with_a_text_parameter_and_a_damaged_index(tmp_path):
    """A text parameter (a friction law) broke the summary figures (float('adams')); a damaged
    index.csv gave a KeyError on --resume. Text values are categories on the abscissa now; a damaged
    index is one line naming the file and the row."""
    d = tmp_path / "sw"
    d.mkdir()
    head = "id,status,error,param.law,param.mu,max_deflection.joint1 [deg]\n"
    rows = "".join(f"run{k:04d},ok,,{law},{mu},{0.1 * k}\n" for k, (law, mu) in
                   enumerate([("adams", 0.1), ("coulomb", 0.1), ("adams", 0.2), ("coulomb", 0.2)]))
    (d / "index.csv").write_text(head + rows)
    files = sweep.summary_figures(d)
    assert {f.suffix for f in files} == {".png", ".pdf"} and all(f.stat().st_size > 0 for f in files)
    (d / "index.csv").write_text(head + rows + "run0004,ok\n")
    with pytest.raises(OutputError, match=r"index.csv: row 6 is not a sweep index row .* --overwrite"):
        sweep.read_index(d / "index.csv")
    (d / "index.csv").write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(OutputError, match=r"index.csv: cannot read the sweep index \(UnicodeDecodeError"):
        sweep.read_index(d / "index.csv")


def test_controller_errors_name_the_scenario_file_and_key(tmp_path, capsys):
    """A controller's bad gain was reported as 'kp: one value or 6 ...' without the file or key."""
    sc = {"name": "c", "robot": "paper", "duration": 0.1,
          "inputs": {"type": "controller", "trajectory": {"kind": "quintic", "duration": 0.1,
                                                          "targets_deg": [5.0] * 6},
                     "controller": {"type": "paper", "control_dt": 0.05, "gains": {"nope": [1.0, 2.0]}}},
          "integrator": {"dt": 5e-4}}
    p = tmp_path / "c.toml"
    p.write_text(toml(sc))
    assert cli(["check", str(p)]) == 2
    err = capsys.readouterr().err.strip()
    assert f"{p}: inputs.controller.gains: unknown group 'nope'" in err and len(err.splitlines()) == 1, err
    sc["inputs"]["controller"] = {"type": "paper", "control_dt": 0.05}
    sc["variants"] = [{"name": "v", "controller": {"type": "pd", "kp": [1.0, 2.0]}}]
    p.write_text(toml(sc))
    assert cli(["check", str(p)]) == 2
    err = capsys.readouterr().err.strip()
    assert f"{p} (variant 'v'): controller.kp: one value or 6" in err and len(err.splitlines()) == 1, err


URDF_ARM = """<robot name="arm">
  <link name="base"><inertial><mass value="10"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l1"><inertial><origin xyz="0.5 0 0"/><mass value="1"/>
    <inertia ixx="0.1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
</robot>"""


@pytest.mark.parametrize("old,new,message", [
    ('<mass value="1"/>', '<mass value="abc"/>', "link 'l1' <inertial> <mass value='abc'>: not a number"),
    ('<axis xyz="0 0 1"/>', '<axis xyz="0 0 x"/>', "joint 'j1' <axis xyz='0 0 x'>: not a number"),
    ('<origin xyz="0.5 0 0"/>', '<origin xyz="0.5 0"/>', "link 'l1' <inertial> <origin xyz='0.5 0'>: needs 3 numbers, got 2"),
])
def test_urdf_text_where_numbers_belong_is_named_by_element(tmp_path, old, new, message):
    """yourdfpy's 'could not convert string to float' named no element (found by probing)."""
    p = tmp_path / "arm.urdf"
    p.write_text(URDF_ARM.replace(old, new))
    with pytest.raises(ModelError) as e:
        flexspace.load_robot(p)
    assert str(e.value) == f"{p}: {message}"


def test_a_scenario_runs_a_urdf_robot_with_its_overlay(tmp_path):
    """`robot = "arm.urdf"` was read as TOML ("TOML syntax error at line 1"). It now loads the URDF with
    the scenario's `overlay`, and runs the same robot as load_robot does."""
    (tmp_path / "arm.urdf").write_text(URDF_ARM)
    (tmp_path / "ov.toml").write_text('[joints.j1]\nstiffness = 400.0\ndamping = 0.5\n'
                                      'rotor = { mass = 0.5, axial_inertia = 0.05, transverse_inertia = 0.03 }\n')
    sc = {"name": "u", "robot": "arm.urdf", "overlay": "ov.toml", "duration": 0.05,
          "inputs": {"type": "constant", "joint_torques": [1.0]}, "integrator": {"dt": 5e-4, "sample_dt": 0.05}}
    (tmp_path / "u.toml").write_text(toml(sc))
    run = scenario.run_variant(flexspace.load_scenario(tmp_path / "u.toml"))
    direct = flexspace.load_robot(tmp_path / "arm.urdf", overlay=tmp_path / "ov.toml")
    assert run.robot.v_labels == direct.v_labels and "j1.deflection" in direct.v_labels
    ref = flexspace.simulate(direct, 0.05, inputs=direct.joint_actuation() @ [1.0], dt=5e-4, sample_dt=0.05)
    assert run.result.status == "ok" and np.array_equal(run.result.q, ref.q)
    for change, message in ((dict(overlay="nope.toml"), "overlay: overlay file 'nope.toml' not found"),
                            (dict(robot="paper"), "overlay: an overlay is for a URDF robot"),
                            (dict(robot="gone.urdf"), "robot: URDF file 'gone.urdf' not found")):
        (tmp_path / "u.toml").write_text(toml({**sc, **change}))
        with pytest.raises(ModelError, match=message):
            scenario.prepare(flexspace.load_scenario(tmp_path / "u.toml"))


def test_pose_angles_beyond_ten_turns_and_duplicate_locks_are_refused(tmp_path, capsys):
    """`--at joint2=1e300` ran at a meaningless angle (sin and cos of 1.7e298 rad); an overlay's
    `lock = ["j1", "j1"]` was accepted (found by probing)."""
    for cmd in (["modes", "paper", "--at", "joint2=1e300"], ["linearize", "paper", "--at", "joint2=-4000"],
                ["modes", "paper", "--sweep", "joint2=-1e300:1e300:1e300"]):
        assert cli(cmd + ["-o", str(tmp_path / "never")]) == 2, cmd
        err = capsys.readouterr().err.strip()
        assert "(ten turns)" in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "never").exists()
    (tmp_path / "arm.urdf").write_text(URDF_ARM)
    (tmp_path / "ov.toml").write_text('lock = ["j1", "j1"]\n')
    with pytest.raises(ModelError, match=r"ov.toml: lock: joint 'j1' is listed twice"):
        flexspace.load_robot(tmp_path / "arm.urdf", overlay=tmp_path / "ov.toml")


def _interrupt_after(seconds):
    """SIGINT to this process after ``seconds``, as Ctrl-C at a terminal."""
    import threading

    t = threading.Timer(seconds, lambda: os.kill(os.getpid(), signal.SIGINT))
    t.start()
    return t


def test_ctrl_c_stops_a_fit_and_a_convergence_study(monkeypatch):
    """Ctrl-C in the middle of `fit` or `check --convergence` ended the run in progress as
    'interrupted', which the loop took for a result (or a failure) and went on: the fit ran 14 s more and
    exited 0 (found by probing). Now the loop stops at once with KeyboardInterrupt (exit 130)."""
    import time

    from flexspace.analysis.convergence import mode_convergence
    from flexspace.analysis.identify import Record, fit

    data = small_robot()
    data["joints"][0]["friction"] = None
    data["joints"][0] = {k: v for k, v in data["joints"][0].items() if v is not None}
    robot = flexspace.robot_from_dict(data, "arm")
    t = np.arange(0, 2.0001, 0.01)
    theta = 0.1 * np.sin(2 * np.pi * t)[:, None]
    rec = Record(t, theta, np.tile([0.5], (t.size, 1)), [robot.joints[0].name], "rec.csv")
    from flexspace.simulation.inputs import table

    for inputs in (None, table(t, np.zeros((t.size, robot.nv)), "linear")):  # compiled before the clock runs
        flexspace.simulate(robot, 0.01, inputs=inputs, dt=1e-5, friction="off")
    import flexspace.simulation.driver as driver

    real = driver._simulate_rk4
    timers = []

    def run_then_interrupt(*a, **k):  # Ctrl-C 0.5 s into the study's first run (on a loaded machine the
        if not timers:                # set-up before it can take longer than any fixed delay)
            timers.append(_interrupt_after(0.5))
            timers.append(time.time() + 0.5)
        return real(*a, **k)

    monkeypatch.setattr(driver, "_simulate_rk4", run_then_interrupt)
    for call in (lambda: fit(data, rec, ["joints.*.stiffness"], dt=1e-5, friction="off", max_simulations=20),
                 lambda: mode_convergence(data, (1, 2, 3), t_end=2.0, dt=1e-5, friction="off")):
        timers.clear()
        try:
            with pytest.raises(KeyboardInterrupt, match="interrupted"):
                call()
        finally:
            timers[0].cancel()
        assert time.time() - timers[1] < 5  # one chunk of the run in progress, not the rest of the study


@pytest.mark.parametrize("kw,rule", [
    (dict(method="rk4", rho_inf=0.3), "rho_inf: not used by method 'rk4'"),
    (dict(method="rk4", newton_tol=5.0), "newton_tol: not used by method 'rk4'"),
    (dict(method="DOP853", dt=0.5), "dt: not used by method 'DOP853'"),
    (dict(method="DOP853", kink_substeps=7), "kink_substeps: not used by method 'DOP853'"),
    (dict(method="implicit", kink_substeps=2), "kink_substeps: not used by method 'implicit'"),
    (dict(method="implicit", rtol=1e-3), "rtol: not used by method 'implicit'"),
    (dict(strict_friction="yes"), "strict_friction: True or False"),
    (dict(progress="yes"), "progress: a callable"),
])
def test_simulate_refuses_options_its_method_does_not_read(kw, rule, arm):
    """`simulate(method="rk4", rho_inf=0.3)`, `method="DOP853", dt=0.5` ran and ignored the option
    (found by probing); the scenario file already refused them."""
    with pytest.raises(ModelError, match="^" + re.escape(rule)):
        flexspace.simulate(arm, 0.01, friction="off", **kw)


def test_a_file_of_another_kind_is_named_as_such(capsys):
    """`run robot.toml`, `info scenario.toml`, `sweep scenario.toml` said "duration: Field required
    (and 4 more problems)" or "bodies: Field required" (found by probing)."""
    from importlib import resources

    root = resources.files("flexspace")
    robot, sc = root / "model" / "presets" / "paper.toml", root / "scenarios" / "paper-4.1-verification.toml"
    sw = root / "sweeps" / "friction-stiffness.toml"
    for cmd, rule in ((["run", str(robot)], "this is a robot file, not a scenario file"),
                      (["run", str(sw)], "this is a sweep file, not a scenario file"),
                      (["info", str(sc)], "this is a scenario file, not a robot file"),
                      (["sweep", str(sc), "-o", "/tmp/never-written"], "this is a scenario file, not a sweep file")):
        assert cli(cmd) == 2, cmd
        err = capsys.readouterr().err.strip()
        assert rule in err and len(err.splitlines()) == 1, err


def test_messages_carry_no_schema_internals():
    """`kd = -1` was reported as 'inputs.controller.kd.constrained-float: ...' (pydantic's name)."""
    d = {"name": "t", "robot": "paper", "duration": 0.1,
         "inputs": {"type": "controller", "trajectory": {"kind": "quintic", "duration": 0.1, "targets_deg": [5.0] * 6},
                    "controller": {"type": "realisable", "kd": -1}}}
    with pytest.raises(ModelError) as e:
        scenario.scenario_from_dict(d, "s.toml")
    assert "constrained" not in str(e.value)
    assert str(e.value).startswith("s.toml: inputs.controller.kd: Input should be greater than or equal to 0")


@pytest.mark.parametrize("make,what", [(lambda n: np.ones(n) + 1j, "complex numbers"), (lambda n: ["1"] * n, "text"),
                                       (lambda n: np.ones(n) > 0, "booleans")])
def test_a_callable_input_returning_complex_text_or_booleans_is_refused(make, what, arm):
    """The imaginary part was dropped, text and booleans turned into numbers (found by probing)."""
    with pytest.raises(ModelError, match=rf"^inputs: the input callable's output at t = 0 s: expected {arm.nv} real "
                                         rf"numbers, got {what}"):
        flexspace.simulate(arm, 0.01, inputs=lambda t, q, v: make(arm.nv), dt=1e-3, friction="off")


def test_api_arguments_of_the_wrong_kind_found_by_probing(arm, free, tmp_path):
    """Duplicates that gave identical rows or columns, strings where lists belong (split into
    characters), wrong types that raised TypeError or AttributeError, an empty batch whose message
    contradicted itself, and a mode sweep whose default count exceeded the robot's modes."""
    from flexspace.analysis.identify import fit
    from flexspace.analysis.linearize import linearize
    from flexspace.analysis.modes import mode_sweep
    from flexspace.io.records import load_record

    cases = [
        (lambda: linearize(free, inputs=[free.v_labels[6]] * 2), "linearize: inputs: '.*' is given twice"),
        (lambda: linearize(free, outputs=["joint_angles", "joint_angles"]), "linearize: outputs: 'joint_angles' is given twice"),
        (lambda: free.forward_dynamics_batch(np.zeros((0, free.nq)), np.zeros((0, free.nv))), r"q: no rows \(shape \(0, 8\)\)"),
        (lambda: flexspace.run_scenario(5), "run_scenario: a Scenario"),
        (lambda: flexspace.load_scenario(5), "load_scenario: a scenario file's path"),
        (lambda: flexspace.robot_from_dict(small_robot(), base_dir=5), "robot_from_dict: base_dir must be"),
        (lambda: fit(small_robot(), None, "joints.*.stiffness"), "fit: parameters must be a list"),
        (lambda: load_record(tmp_path / "r.csv", "hub"), "load_record: joints must be a list"),
    ]
    for call, rule in cases:
        with pytest.raises(ModelError, match=rule) as e:
            call()
        assert "\n" not in str(e.value)
    from flexspace.analysis.modes import system_modes

    d = small_robot()
    d["bodies"][0].update(modes_y=1, modes_z=1)
    few = flexspace.robot_from_dict(d, "arm")
    n = system_modes(few, few.neutral()).flexible.size
    assert n < 8 and mode_sweep(few, "hub", [0.0, 0.1]).frequency_hz.shape == (2, n)  # (count 8 was refused)


def test_modes_cli_without_flexible_modes_and_at_on_the_swept_joint(files, capsys):
    rigid = small_robot()
    rigid["bodies"][0].update(modes_y=0, modes_z=0)
    rigid["bodies"][0].pop("damping_ratio", None)
    rigid["joints"][0] = {k: v for k, v in rigid["joints"][0].items() if k not in ("stiffness", "damping", "rotor",
                                                                                    "flexible")}
    (files / "rigid.toml").write_text(toml(rigid))
    for cmd, rule in ((["modes", str(files / "rigid.toml")], "no coordinate of the robot is left to move"),
                      (["modes", str(files / "rigid.toml"), "--joints", "free"], "the robot has no flexible modes"),
                      (["modes", "paper", "--at", "joint2=30", "--sweep", "joint2=0:10:5"], "that joint is the one --sweep moves")):
        assert cli(cmd + ["-o", str(files / "never")]) == 2, cmd
        err = capsys.readouterr().err.strip()
        assert rule in err and len(err.splitlines()) == 1, err


@pytest.mark.parametrize("what,key", [("q", "base.x_deg"), ("q", "base.qx_deg"), ("v", "base.vx_deg")])
def test_deg_on_a_length_or_a_quaternion_is_refused(what, key, files):
    """`initial.q."base.x_deg" = 10` started the base at x = 0.1745 m (found by probing): _deg is for
    angles (and, in initial.v, angular rates)."""
    sc = small_scenario()
    sc["robot"] = "free.toml"
    sc["inputs"] = {"type": "none"}
    sc["variants"] = []
    sc["overrides"] = {}
    sc["initial"] = {what: {key: 10.0}}
    f = files / "deg.toml"
    f.write_text(toml(sc))
    with pytest.raises(ModelError, match=rf"initial.{what}.'{re.escape(key)}': '.*' is not an angle"):
        scenario.prepare(flexspace.load_scenario(f))
    sc["initial"] = {"v": {"base.wz_deg": 10.0}}  # an angular rate: fine
    f.write_text(toml(sc))
    _, _, _, v0, *_ = scenario.prepare(flexspace.load_scenario(f))
    assert v0[5] == pytest.approx(np.radians(10.0))


@pytest.mark.parametrize("old,new,message", [
    ('<origin xyz="0 0 0.1"/>', '<origin xyz="0 0 0.1 7"/>', "joint 'j1' <origin xyz='0 0 0.1 7'>: needs 3 numbers, got 4"),
    ('<axis xyz="0 0 1"/>', '<axis xyz="0 1"/>', "joint 'j1' <axis xyz='0 1'>: needs 3 numbers, got 2"),
    ('<mass value="1"/>', '<mass/>', "link 'l1' <inertial> <mass>: the attribute 'value' is missing (the link's mass, kg)"),
    ('<parent link="base"/>', '', "joint 'j1': <parent link='...'/> is missing"),
])
def test_urdf_elements_yourdfpy_reads_leniently_are_refused(tmp_path, old, new, message):
    """yourdfpy dropped a fourth number of an origin, took a missing <mass value> as 0 and raised
    AttributeError for a joint without <parent>; a two-number axis was blamed on the overlay (found by
    probing)."""
    p = tmp_path / "arm.urdf"
    assert old in URDF_ARM
    p.write_text(URDF_ARM.replace(old, new))
    with pytest.raises(ModelError) as e:
        flexspace.load_robot(p)
    assert str(e.value) == f"{p}: {message}"


def test_records_with_a_column_twice_a_bom_or_from_a_failed_run(tmp_path, arm):
    """Two hub.angle columns (the later won), both t and time, a UTF-8 byte-order mark (Excel) and a
    result file of a failed run (fitted as if complete) (found by probing)."""
    from flexspace.io.records import load_record

    rows = ["0,0,0.1", "0.01,0.001,0.1", "0.02,0.002,0.1"]
    for head, rule in (("t,hub.angle,hub.angle", "column 'hub.angle' (column 3) gives the angle of hub again"),
                       ("t,time,hub.angle", "column 'time' (column 2) gives the time again")):
        f = tmp_path / "r.csv"
        f.write_text(head + ",hub.torque\n" + "".join(r + ",0.1\n" for r in rows))
        with pytest.raises(ModelError, match=re.escape(rule)):
            load_record(f, ["hub"])
    f = tmp_path / "bom.csv"
    f.write_bytes(("\ufefft,hub.angle,hub.torque\n" + "".join(r + "\n" for r in rows)).encode("utf-8"))
    assert load_record(f, ["hub"]).t.size == 3
    res = flexspace.simulate(arm, 1.0, inputs=arm.joint_actuation() @ [1e6], dt=1e-3, sample_dt=0.01, max_speed=1.0)
    assert res.status == "failed"
    sc = scenario.scenario_from_dict({"name": "f", "duration": 1.0}, "f.toml")
    nc = tmp_path / "failed.nc"
    results.save(results.to_dataset(scenario.Run(sc, "main", arm, small_robot(), res, 0.0)), nc)
    with pytest.raises(ModelError, match="the run in this result file ended 'failed'"):
        load_record(nc, ["hub"])


def test_reaction_wrenches_refuse_u_beside_vdot_and_controllers_negative_limits(arm):
    """reaction_wrenches(q, v, vdot, u=...) neither checked nor used u; a negative saturation limit was
    accepted (found by probing)."""
    from flexspace import control, trajectory

    q, v = arm.neutral(), np.zeros(arm.nv)
    with pytest.raises(ModelError, match="reaction_wrenches: give vdot or u, not both"):
        arm.reaction_wrenches(q, v, np.zeros(arm.nv), u=np.zeros(2))
    tr = trajectory.Quintic(np.zeros(1), np.ones(1) * 0.1, 1.0)
    with pytest.raises(ModelError, match="limits: the saturation limits must be >= 0"):
        control.RealisableComputedTorque(arm, tr, limits=-1.0)


# ------------------------------------------------------------------- the session-16 probe (issue 17)
def test_cli_os_errors_are_one_line_exit_2(tmp_path, capsys):
    """A raw OSError reaching the CLI (a file name too long for the file system) crashed the error
    handler (NameError, traceback, exit 1)."""
    long = tmp_path / ("x" * 300 + ".urdf")
    assert cli(["export", "paper", "-o", str(long)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("flexspace: error: ") and "too long" in err, err


def test_names_are_limited_in_bytes_so_result_files_fit(files):
    """A name of 100 CJK characters is 300 bytes: the result file's name would pass 255 bytes."""
    data = small_scenario()
    data["name"] = "名" * 100
    with pytest.raises(ModelError, match="at most 100 bytes in UTF-8"):
        scenario.scenario_from_dict(data, "s.toml", "", files)


def test_run_does_not_replace_a_file_that_is_not_its_result(files, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    sc = tmp_path / "s.toml"
    data = small_scenario()
    data["variants"] = [{"name": "a"}]
    data["robot"] = str(files / "arm.toml")
    sc.write_text(toml(data))
    mine = out / "s-a.nc"
    mine.write_text("user data")
    assert cli(["run", str(sc), "-o", str(out), "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert "exists and is not a flexspace result" in err and err.count("\n") == 1, err
    assert mine.read_text() == "user data"
    mine.unlink()  # a flexspace result at that path is replaced by a rerun, as before
    assert cli(["run", str(sc), "-o", str(out), "--no-plots"]) == 0
    assert cli(["run", str(sc), "-o", str(out), "--no-plots"]) == 0
    (out / "s-a.csv").write_text("my,own\n1,2\n")
    assert cli(["run", str(sc), "-o", str(out), "--no-plots", "--csv"]) == 2
    assert "not a flexspace result CSV" in capsys.readouterr().err
    assert (out / "s-a.csv").read_text() == "my,own\n1,2\n"


def test_a_result_file_with_non_finite_samples_is_refused(arm, tmp_path):
    ds = _ds(arm)
    q = ds["q"].values.copy()
    q[1, 0] = NAN
    ds["q"] = (ds["q"].dims, q, ds["q"].attrs)
    path = results.save(ds, tmp_path / "nan.nc")
    with pytest.raises(ModelError, match=r"nan.nc: q\[1, 0\]: not a finite number"):
        results.load_result(path)


@pytest.mark.parametrize("friction,rule", [
    ({"mu": 0.1, "pin_radius": 0.01, "bending_arm": 1e-300}, "bending_arm = 1e-300 m: N3"),
    ({"mu": 0.1, "friction_arm": 0.01, "preload": 2.0, "use_preload": False}, "'preload' is not used with use_preload"),
    ({"mu": 0.1, "friction_arm": 0.01, "pin_radius": 0.01, "bending_arm": 0.5, "use_bending_moment": False},
     "'bending_arm' is not used with use_bending_moment = false"),
    ({"mu": 0.1, "preload": 1.0, "friction_arm": 0.01, "use_reaction_force": False},
     "'friction_arm' is not used with use_reaction_force = false"),
])
def test_friction_tables_with_absurd_or_unread_arms_are_refused(friction, rule):
    with pytest.raises(ModelError, match=rule) as e:
        friction_case(**friction)()
    clear(e.value, "r.toml")


# two coaxial joints through a massless body: Z is singular at every pose (also tests/test_bad_input_analysis.py)
COAXIAL = {"name": "coaxial",
           "bodies": [{"name": "a", "type": "rigid", "mass": 10.0, "inertia": [1.0, 1.0, 1.0]},
                      {"name": "m1", "type": "massless"},
                      {"name": "c", "type": "rigid", "mass": 1.0, "com": [0.5, 0, 0], "inertia": [0.01, 0.1, 0.1]}],
           "joints": [{"name": "base", "type": "free", "child": "a"},
                      {"name": "j1", "type": "revolute", "parent": "a", "child": "m1", "axis": [0, 0, 1]},
                      {"name": "j2", "type": "revolute", "parent": "m1", "child": "c", "axis": [0, 0, 1]}]}


def test_a_singular_model_is_named_before_any_run(capsys, tmp_path):
    """Two coaxial joints through a massless body: Z is singular everywhere; check said ok and every
    run failed blaming q0."""
    d = COAXIAL
    r = flexspace.robot_from_dict(d, "coaxial")
    with pytest.raises(ModelError, match=r"q0: the mass matrix Z is singular here .* j1, j2 do not move mass"):
        flexspace.simulate(r, 0.01)
    path = tmp_path / "coaxial.toml"
    path.write_text(toml(d))
    assert cli(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "at the neutral pose: the mass matrix Z is singular" in err and err.count("\n") == 1, err


@pytest.mark.parametrize("make,rule", [
    (lambda: _sc(initial={"q": {"hub.motor_deg": 4e10}}), r"initial.q.'hub.motor_deg': 4e\+10 degrees is more than 3600"),
    (lambda: _sc(initial={"q": {"hub.motor": 1e14}}), "initial.q.'hub.motor': 1e\\+14 rad is more than 3600"),
    (lambda: _sc(inputs={"type": "table", "table": "late.csv"}), "times 5 to 6 s do not overlap the run"),
    (lambda: _sc(variants=[{"name": "r", "joints": "rigid", "overrides": {"joints.hub.stiffness": 5000.0}}]),
     "'joints.hub.stiffness' is not used with joints = 'rigid'"),
    (lambda: _sc(robot="free.toml", overrides={}, initial={}, inputs={"type": "none"},
                 variants=[{"name": "f", "friction": "implicit"}]),
     "variants 'f'.friction = 'implicit': the robot has no friction joints"),
])
def test_scenario_values_that_would_be_dropped_or_replaced_are_refused(make, rule, files):
    (files / "late.csv").write_text("t,hub\n5,1\n6,2\n")
    assert re.search(rule, _scenario_error(make(), files)), rule


def test_a_prescribed_coordinate_takes_no_initial_value_and_a_table_no_start(files, tmp_path):
    d = small_robot()
    d["joints"][0].pop("friction")
    (tmp_path / "arm.toml").write_text(toml(d))
    (tmp_path / "path.csv").write_text("t,q\n0,0\n0.02,0.1\n")
    ramp = {"coordinate": "hub.motor", "type": "ramp", "rate": 1.0, "t_ramp": 0.01}
    line = _scenario_error(_sc(motion=[ramp], overrides={}), tmp_path)
    assert "initial.q.'hub.motor_deg': 'hub.motor' follows motion[0]" in line, line
    line = _scenario_error(_sc(motion=[ramp], overrides={}, initial={"v": {"hub.motor": 3.0}}), tmp_path)
    assert "initial.v.'hub.motor': 'hub.motor' follows motion[0]" in line, line
    table = {"coordinate": "hub.motor", "type": "table", "table": "path.csv", "start": 5.0}
    line = _scenario_error(_sc(motion=[table], overrides={}, initial={}), tmp_path)
    assert "'start' is not used by a motion of type 'table'" in line, line


def test_paper_controller_gains_of_an_uncontrolled_group_are_refused():
    from flexspace.simulation import control, trajectory

    r = flexspace.preset("paper")
    tr = trajectory.Quintic(np.zeros(6), np.ones(6), 1.0)
    with pytest.raises(ModelError, match=r"gains.modes: the group is not controlled"):
        control.PaperComputedTorque(r, tr, gains={"modes": (100.0, 20.0)})
    control.PaperComputedTorque(r, tr, gains={"modes": (100.0, 20.0)}, controlled=("base", "joints", "modes"))


@pytest.mark.parametrize("call,rule", [
    (lambda r: r.forward_dynamics(None, np.zeros(r.nv)), "q: expected 8 numbers, got None"),
    (lambda r: r.forward_dynamics(r.neutral(), np.zeros(r.nv), np.full(r.nv, 1e300)),
     r"u\[0\] \('base.vx'\): 1e\+300 is beyond 1e\+15"),
    (lambda r: r.forward_dynamics_batch(np.tile(r.neutral(), (2, 1)), np.full((2, r.nv), 1e16)), r"v\[0\]\[0\]"),
    (lambda r: flexspace.simulate(r, 0.01, method="DOP853", dt=1e-3), "dt: not used by method 'DOP853'"),
    (lambda r: flexspace.simulate(r, 0.01, inputs=lambda t, q, v: np.full(r.nv, 1e300)),
     r"inputs: the input callable returned 1e\+300 for 'base.vx' at t = 0 s"),
    (lambda r: flexspace.simulation.inputs.table([0.0, 0.2, 0.1], np.zeros((3, 1))), "table: times must increase"),
    (lambda r: flexspace.simulation.inputs.table([0.0, 0.1], np.zeros((3, 1))), "one row per time"),
])
def test_api_values_beyond_the_files_rules_are_refused(call, rule, free):
    with pytest.raises(ModelError, match=rule):
        call(free)


def test_float32_times_are_taken_as_written(free):
    res = flexspace.simulate(free, np.float32(0.1), dt=np.float32(1e-3))
    assert res.ok and res.stats["steps"] == 100 and res.t[-1] == pytest.approx(0.1, rel=1e-12)


def test_a_progress_callable_that_raises_ends_the_run_keeping_its_samples(free):
    calls = []

    def progress(t, t_end):
        calls.append(t)
        if len(calls) > 1:
            raise ZeroDivisionError("boom")

    res = flexspace.simulate(free, 200.0, dt=1e-3, progress=progress)
    assert res.status == "failed" and "progress: the progress callable raised at t = " in res.message
    assert "ZeroDivisionError: boom" in res.message and res.t.size > 1 and np.all(np.isfinite(res.q))


def test_a_blow_up_in_the_first_step_is_not_blamed_on_q0(arm):
    """Z depends on q only: a Z that fails within the first step from a good q0 is the initial speed
    (or dt), which the message said was q0."""
    v0 = np.zeros(arm.nv)
    v0[arm.v_labels.index("hub.motor")] = 1e14
    res = flexspace.simulate(arm, 0.01, v0=v0, max_speed=1e15)  # (above max_speed, v0 is refused: probe 5)
    assert res.status == "failed" and res.message.startswith("the state blew up within the first step (dt = 0.001 s")
    assert "1e+14 for 'hub.motor'" in res.message, res.message
    # from rest, driven by a huge input: the input is named, not the initial speeds (session-19 probe)
    u = np.full(arm.nv, 1e12)
    res = flexspace.simulate(arm, 0.01, inputs=u, friction="off")
    assert res.status == "failed" and "the largest input at t = 0 is 1e+12 N or N m" in res.message, res.message
    assert "largest initial speed" not in res.message
    with pytest.raises(flexspace.NumericalError, match="the largest input at t = 0 is 1e.12 N or N m"):
        flexspace.Stepper(arm, 1e-3, friction="off").step(u, 0.01)


@pytest.mark.parametrize("argv,rule", [  # view's --fps and --scale: tests/test_viewer.py
    (["linearize", "paper", "--fmin", "1e-300"], "--fmin: must be a frequency from 1e-6 to 1e9 Hz"),
    (["linearize", "paper", "--fmax", "1e300"], "--fmax: must be a frequency from 1e-6 to 1e9 Hz"),
])
def test_cli_numbers_outside_what_can_be_drawn_are_refused(argv, rule, tmp_path, capsys):
    assert cli(argv + ["-o", str(tmp_path / "lin")]) == 2
    err = capsys.readouterr().err
    assert rule in err and err.count("\n") == 1, err


def test_model_messages_name_what_they_mean(tmp_path):
    d = small_robot()
    d["bodies"][0]["modes_y"] = True
    with pytest.raises(ModelError, match="modes_y: expected an integer, got a boolean"):
        flexspace.robot_from_dict(d, "r.toml")
    d = small_robot()
    d["bodies"][0]["basis"] = "cantilever"
    d["joints"][1] = {"name": "arm.mode_y1", "type": "revolute", "parent": "arm", "child": "payload", "at": "tip",
                      "axis": [0, 0, 1]}
    with pytest.raises(ModelError, match=r"'arm.mode_y1' of joint 'arm.mode_y1' is also a coordinate of body 'arm' "
                                         r"\(a modal coordinate\)"):
        flexspace.robot_from_dict(d, "r.toml")


def test_urdf_attributes_flexspace_does_not_model_must_still_be_finite(tmp_path):
    urdf = tmp_path / "a.urdf"
    urdf.write_text("""<robot name="a">
  <link name="base"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="l1"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="nan" velocity="1"/></joint>
</robot>""")
    with pytest.raises(ModelError, match=r"joint 'j1' <limit>: non-finite number \(nan\) in effort='nan'"):
        flexspace.load_robot(urdf)


def test_modes_sweep_reports_progress_per_pose():
    """A sweep of up to 2000 eigenproblems showed nothing until it ended (the CLI draws its bar)."""
    from flexspace.analysis.modes import mode_sweep

    seen = []
    mode_sweep(flexspace.preset("paper"), "joint2", np.radians([0.0, 5.0, 10.0]), count=2,
               progress=lambda done, total: seen.append((done, total)))
    assert seen == [(1, 3), (2, 3), (3, 3)]
    with pytest.raises(ModelError, match="mode_sweep: progress must be a callable"):
        mode_sweep(flexspace.preset("paper"), "joint2", [0.0], progress=3)


def test_session_20_probe_api(arm, files, tmp_path, capsys):
    """What the session-20 probe found through the API and the CLI, refused in one line."""
    from flexspace import control
    from flexspace.simulation import inputs as I

    u = np.zeros(arm.nv)
    late = I.table([0.5, 0.6], np.vstack([u, u]), "linear")  # held at its first row over the whole run
    for method in ("rk4", "radau3"):
        with pytest.raises(ModelError, match=r"^inputs: the table's times 0.5 to 0.6 s do not overlap the run"):
            flexspace.simulate(arm, 0.01, inputs=late, method=method, dt=1e-3)
    # an option the method does not read is refused even at simulate's default value (it was taken silently)
    for method, kw in (("radau3", dict(rho_inf=0.8)), ("radau3", dict(error_tol=0.0)), ("rk4", dict(newton_tol=1e-6)),
                       ("implicit", dict(kink_substeps=1)), ("DOP853", dict(newton_matrix="auto"))):
        with pytest.raises(ModelError, match=f"^{next(iter(kw))}: not used by method '{method}'"):
            flexspace.simulate(arm, 0.01, method=method, friction="off", **kw)
    with pytest.raises(ModelError, match=r"^newton_maxit: at most 10000"):
        flexspace.simulate(arm, 0.01, method="radau3", dt=1e-3, newton_maxit=10**12)
    # a joint path beyond ten turns; a function carrying a q0 attribute is still checked
    n = len(arm.joints)
    with pytest.raises(ModelError, match=r"^trajectory: f\(t\)'s q at t = 0 s is 100000 rad for joint 1"):
        control.JointPD(arm, lambda t: (np.full((np.size(t), n), 1e5),) + (np.zeros((np.size(t), n)),) * 2)

    def g(t):
        return (np.zeros(np.size(t)),) * 3  # k values instead of k x n
    g.q0 = np.zeros(n)
    ctl = control.JointPD(arm, g)
    assert isinstance(ctl.trajectory, flexspace.trajectory.JointPath)
    # run's figures never over the user's own files (plot, view and export refused this before)
    d = small_scenario()
    d["variants"] = [{"name": "a"}]
    f = files / "fig.toml"
    f.write_text(toml(d))
    out = tmp_path / "o"
    out.mkdir()
    mine = out / "s-a-torques.png"
    mine.write_text("MINE")
    assert cli(["run", str(f), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "s-a-torques.png: exists and was not written by flexspace" in err and "\n" not in err, err
    assert mine.read_text() == "MINE" and not (out / "s-a.nc").exists()
