"""Identification (analysis/identify.py, io/records.py): known parameters recovered from a noisy
simulated record of paper §4.2, records read from CSV and result files, and the errors."""

import subprocess
import sys
import tomllib

import numpy as np
import pytest

import flexspace
from flexspace.analysis.identify import Record, fit, simulate_record
from flexspace.io.records import load_record
from flexspace.model import preset_path
from flexspace.model.overrides import apply_overrides

JOINTS = ["joint1", "joint2", "joint3", "joint4", "joint5", "joint6"]
PARAMS = ["joints.*.friction.mu", "joints.*.stiffness", "bodies.*.EIy+bodies.*.EIz"]


def paper_tanh():
    """The paper robot with its friction regularised (tanh, v_s = 0.01 m/s): a run is then a smooth
    function of mu, which least squares needs (with Karnopp stiction it jumps: docs/identification.md)."""
    data = tomllib.loads(preset_path("paper").read_text())
    return apply_overrides(data, {"joints.*.friction.law": "tanh", "joints.*.friction.stiction_velocity": 0.01},
                           "paper (tanh friction)")


def section_42_record(data, factors, T=2.0, noise=0.01, seed=0):
    """Paper §4.2's drive torques [100, 100, 100, 1, 1, 0.1] N m x sin(2 pi t), sampled at 5 ms, run with
    ``factors`` on the file's values; Gaussian noise of ``noise`` x each joint's RMS motion on the angles
    (the first sample is the rest pose, known before the manoeuvre)."""
    t = np.arange(0.0, T + 0.0025, 0.005)
    tau = np.outer(np.sin(2 * np.pi * t), [100.0, 100.0, 100.0, 1.0, 1.0, 0.1])
    robot, res = simulate_record(data, Record(t, np.zeros((t.size, 6)), tau, JOINTS), factors)
    assert res.ok
    th = robot.joint_angles(res.q)
    rng = np.random.default_rng(seed)
    noisy = th + noise * np.sqrt(np.mean((th - th[0]) ** 2, axis=0)) * rng.normal(size=th.shape)
    noisy[0] = th[0]
    return Record(t, noisy, tau, JOINTS, "synthetic §4.2 record"), th


def test_recovers_mu_k_and_EI_from_a_noisy_section_42_record():
    """The issue's target: mu, k and EI to 2 % from 1 % noise (measured 0.23 %, 0.02 %, 0.04 %), and
    the estimate within 4 of its own standard errors of the truth (measured 2.2, 0.5, 0.5)."""
    data = paper_tanh()
    truth = np.array([1.2, 0.85, 1.15])
    record, clean = section_42_record(data, dict(zip(PARAMS, truth)))
    res = fit(data, record, PARAMS, max_simulations=60)
    np.testing.assert_allclose(res.factors, truth, rtol=0.02)
    assert np.all(np.abs(np.log(res.factors / truth)) <= 4 * res.std)
    assert res.rms < 0.5 * res.rms_nominal
    noise_rms = np.sqrt(np.mean((record.joint_angles - clean) ** 2))
    assert res.rms == pytest.approx(noise_rms, rel=0.05)  # what is left is the noise
    assert not res.notes and res.evaluations <= 60


def test_stick_slip_friction_is_noted():
    data = tomllib.loads(preset_path("paper").read_text())
    record, _ = section_42_record(data, {}, T=0.2, noise=0.0)
    res = fit(data, record, ["joints.*.stiffness"], max_simulations=3)
    assert any("stiction" in n for n in res.notes)


def test_records_from_csv_and_result_files(tmp_path):
    data = paper_tanh()
    record, _ = section_42_record(data, {}, T=0.1, noise=0.0)
    cols = ["t"] + [f"{j}.angle" for j in JOINTS] + [f"{j}.torque" for j in JOINTS]
    rows = np.column_stack([record.t, record.joint_angles, record.drive_torques])
    p = tmp_path / "rec.csv"
    p.write_text(",".join(cols) + "\n" + "\n".join(",".join(repr(float(x)) for x in r) for r in rows) + "\n")
    back = load_record(p, JOINTS)
    np.testing.assert_array_equal(back.joint_angles, record.joint_angles)
    np.testing.assert_array_equal(back.drive_torques, record.drive_torques)
    # the CSV `flexspace run --csv` writes, columns in another order and extra ones
    cols2 = ["time [s]"] + [f"drive_torque.{j} [N m]" for j in JOINTS] + ["other [x]"] + \
        [f"joint_angle.{j} [rad]" for j in JOINTS]
    rows2 = np.column_stack([record.t, record.drive_torques, np.zeros(record.t.size), record.joint_angles])
    p2 = tmp_path / "run.csv"
    p2.write_text(",".join(cols2) + "\n" + "\n".join(",".join(repr(float(x)) for x in r) for r in rows2) + "\n")
    np.testing.assert_array_equal(load_record(p2, JOINTS).joint_angles, record.joint_angles)
    bad = {
        "deg.csv": (p2.read_text().replace("joint_angle.joint1 [rad]", "joint_angle.joint1 [deg]"), "unit \\[deg\\]"),
        "missing.csv": (p.read_text().replace("joint3.torque", "joint3.force"), "missing column.*joint3.torque"),
        "nan.csv": (p.read_text().replace(repr(float(rows[3, 2])), "nan", 1), "line 5: column 'joint2.angle': 'nan' "
                    "is not a finite number"),
        "text.csv": (p.read_text().replace(repr(float(rows[2, 0])), "abc", 1), "line 4"),
        "time.csv": (p.read_text().replace(repr(float(rows[2, 0])), repr(float(rows[1, 0])), 1), "uniformly spaced"),
    }
    for name, (text, msg) in bad.items():
        (tmp_path / name).write_text(text)
        with pytest.raises(flexspace.ModelError, match=msg):
            load_record(tmp_path / name, JOINTS)
    with pytest.raises(flexspace.ModelError, match="not found"):
        load_record(tmp_path / "none.csv", JOINTS)


def test_fit_arguments():
    data = paper_tanh()
    record, _ = section_42_record(data, {}, T=0.1, noise=0.0)
    with pytest.raises(flexspace.ModelError, match="method"):
        fit(data, record, PARAMS[:1], method="newton")
    with pytest.raises(flexspace.ModelError, match="not a number"):
        fit(data, record, ["joints.*.friction.law"])
    with pytest.raises(flexspace.ModelError, match="multiple of dt"):
        fit(data, record, PARAMS[:1], dt=3e-3)
    with pytest.raises(flexspace.ModelError, match="bounds"):
        fit(data, record, PARAMS[:1], bounds=(2.0, 3.0))
    for kw, msg in ((dict(dt=float("nan")), "dt must be"), (dict(diff_step=-1.0), "diff_step must be"),
                    (dict(max_simulations=0), "max_simulations"), (dict(bounds="x"), "bounds")):
        with pytest.raises(flexspace.ModelError, match=msg):
            fit(data, record, PARAMS[:1], **kw)
    other = Record(record.t, record.joint_angles, record.drive_torques, ["a", "b", "c", "d", "e", "f"])
    with pytest.raises(flexspace.ModelError, match="not the robot's"):
        fit(data, other, PARAMS[:1])


def test_cli_fit(tmp_path):
    data = tomllib.loads(preset_path("paper").read_text())
    record, _ = section_42_record(data, {"joints.*.stiffness": 0.9}, T=0.3, noise=0.0)
    cols = ["t"] + [f"{j}.angle" for j in JOINTS] + [f"{j}.torque" for j in JOINTS]
    rows = np.column_stack([record.t, record.joint_angles, record.drive_torques])
    p = tmp_path / "rec.csv"
    p.write_text(",".join(cols) + "\n" + "\n".join(",".join(repr(float(x)) for x in r) for r in rows) + "\n")
    run = subprocess.run([sys.executable, "-m", "flexspace.app.cli", "fit", "paper", str(p), "--param",
                          "joints.*.stiffness", "--max-simulations", "8", "-o", str(tmp_path / "out")],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    rows = (tmp_path / "out" / "fit.csv").read_text().splitlines()
    assert rows[1].startswith("joints.*.stiffness,")
    assert (tmp_path / "out" / "fit.png").stat().st_size > 0
    bad = subprocess.run([sys.executable, "-m", "flexspace.app.cli", "fit", "paper", str(p), "-o",
                          str(tmp_path / "b")], capture_output=True, text=True)
    assert bad.returncode == 2 and "--param" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
    # a friction parameter with friction off acts in no simulation: refused before anything runs
    off = subprocess.run([sys.executable, "-m", "flexspace.app.cli", "fit", "paper", str(p), "--param",
                          "joints.*.friction.mu", "--friction", "off", "-o", str(tmp_path / "f")],
                         capture_output=True, text=True)
    assert off.returncode == 2 and len(off.stderr.strip().splitlines()) == 1, off.stderr
    assert "'joints.*.friction.mu' scales joint friction" in off.stderr and not (tmp_path / "f").exists()
    # a parameter the record cannot determine (a damping written as 0: a factor on it acts nowhere) was
    # written as inf, exit 0; now exit 3, and the table is written all the same
    zero = tmp_path / "zero.toml"
    zero.write_text(preset_path("paper").read_text().replace("damping = 0.5", "damping = 0.0", 1))
    loose = subprocess.run([sys.executable, "-m", "flexspace.app.cli", "fit", str(zero), str(p), "--param",
                            "joints.joint4.damping", "--friction", "off", "--max-simulations", "8", "-o",
                            str(tmp_path / "l")], capture_output=True, text=True)
    assert loose.returncode == 3, loose.stderr
    assert "the record does not determine joints.joint4.damping" in loose.stderr
    assert (tmp_path / "l" / "fit.csv").exists()  # nothing computed is lost


def test_malformed_csv_records_are_rejected_clearly(tmp_path):
    """Issue 17's property on records (Hypothesis): one cell or header of a good CSV record replaced
    by a hostile text gives a one-line ModelError naming the file, or a record of finite numbers."""
    from hypothesis import given, settings
    from hypothesis import strategies as st
    from test_bad_input import PROFILE

    t = np.arange(0.0, 0.05, 0.005)
    cols = ["t"] + [f"{j}.angle" for j in JOINTS] + [f"{j}.torque" for j in JOINTS]
    rows = [[repr(float(x)) for x in r] for r in np.column_stack([t, np.zeros((t.size, 6)), np.ones((t.size, 6))])]
    hostile = ["nan", "inf", "-inf", "1e309", "", "x", "0x10", "1,2", " ", "\x00", "[rad]", "joint1.angle [deg]",
               "t", "time [min]", "1e-400"]

    @settings(**PROFILE)
    @given(r=st.integers(0, len(rows)), c=st.integers(0, len(cols) - 1), text=st.sampled_from(hostile))
    def check(r, c, text):
        table = [list(cols)] + [list(x) for x in rows]
        table[r][c] = text
        p = tmp_path / "rec.csv"
        p.write_text("\n".join(",".join(x) for x in table) + "\n")
        try:
            rec = load_record(p, JOINTS)
        except flexspace.ModelError as err:
            line = str(err).splitlines()[0]
            assert line.startswith(str(p)) and len(line) > len(str(p)) + 8, line
            return
        assert np.all(np.isfinite(rec.joint_angles)) and np.all(np.isfinite(rec.drive_torques))

    check()


@pytest.mark.parametrize("method", ["least-squares", "nelder-mead"])
def test_max_simulations_is_a_hard_cap(method):
    """--max-simulations capped the optimiser's function calls, not the simulations (its Jacobians,
    the nominal and the final runs came on top). Now no more simulations run than asked, and a fit
    stopped by the budget says so in a note."""
    data = paper_tanh()
    record, _ = section_42_record(data, {PARAMS[1]: 0.85}, T=0.1, noise=0.0)
    for budget in (3, 6):  # 3: the nominal run, one step (its Jacobian), the covariance's: stopped for sure
        res = fit(data, record, PARAMS[:1], max_simulations=budget, method=method)
        assert res.evaluations <= budget and np.all(np.isfinite(res.factors))
        stopped = "budget of" in res.message
        assert stopped == any("budget of" in n for n in res.notes) and (stopped or budget > 3)
    with pytest.raises(flexspace.ModelError, match=r"max_simulations = 3 is too few for 2 parameter\(s\): at least 4"):
        fit(data, record, PARAMS[:2], max_simulations=3, method=method)


def test_csv_rows_must_match_the_header_and_unused_columns_are_not_read(tmp_path):
    """Rows with a fourth field under a three-column header were read with the extra field dropped,
    and a text column 'note' (not used) was refused as 'not 4 numbers' though extra columns are
    documented as ignored (found by probing)."""
    rows = ["0.0,0.0,1.0", "0.01,0.001,1.0", "0.02,0.004,1.0"]
    p = tmp_path / "r.csv"
    for head, body, line, fields in (("t,hub.angle,hub.torque", [r + ",999" for r in rows], 2, 4),
                                     ("t,hub.angle,hub.torque", rows[:2] + ["0.02,0.004"], 4, 2)):
        p.write_text(head + "\n" + "\n".join(body) + "\n")
        with pytest.raises(flexspace.ModelError) as e:
            load_record(p, ["hub"])
        assert str(e.value) == f"{p}: line {line}: {fields} fields, the header has 3"
    p.write_text("t,hub.angle,hub.torque,note\n" + "\n".join(r + f",take {k}" for k, r in enumerate(rows)) + "\n")
    rec = load_record(p, ["hub"])
    np.testing.assert_array_equal(rec.joint_angles[:, 0], [0.0, 0.001, 0.004])
    np.testing.assert_array_equal(rec.drive_torques[:, 0], [1.0, 1.0, 1.0])
    p.write_text("note,t,hub.angle,hub.torque\n" + "\n".join(f"x,{r}" for r in rows).replace("0.004", "4 mrad") + "\n")
    with pytest.raises(flexspace.ModelError) as e:  # a column it uses: still numbers only
        load_record(p, ["hub"])
    assert str(e.value) == f"{p}: line 4: column 'hub.angle': '4 mrad' is not a finite number"


@pytest.mark.parametrize("parameters,message", [
    (["joints.joint1.stiffness", "joints.joint1.stiffness"], "fit: parameter 'joints.joint1.stiffness' is given twice"),
    (["joints.*.stiffness", "joints.joint1.stiffness"],
     "fit: parameters 'joints.*.stiffness' and 'joints.joint1.stiffness': 'joints.*.stiffness' already covers "
     "'joints.joint1.stiffness' (its number would be scaled twice); give each key once"),
    (["joints.joint1.stiffness+joints.joint1.stiffness"],
     "fit: parameter 'joints.joint1.stiffness+joints.joint1.stiffness': the key 'joints.joint1.stiffness' is joined "
     "to itself; give each key once"),
    (["bodies.*.EIy+bodies.link1.EIy"],
     "fit: parameter 'bodies.*.EIy+bodies.link1.EIy': 'bodies.*.EIy' already covers 'bodies.link1.EIy' (its number "
     "would be scaled twice); give each key once"),
    (["bodies.*.EIy", "bodies.*.EIz+bodies.*.EIy"],
     "fit: parameters 'bodies.*.EIy' and 'bodies.*.EIz+bodies.*.EIy': both scale 'bodies.*.EIy'; give each key once"),
    (["bodies.link1.modes_y"], "fit: parameter 'bodies.link1.modes_y' is an integer key (a count), which cannot be "
                               "fitted as a factor"),
    (["bodies.*.EIy+bodies.*.modes_z"], "fit: parameter 'bodies.*.EIy+bodies.*.modes_z': 'bodies.*.modes_z' is an "
                                        "integer key (a count), which cannot be fitted as a factor"),
])
def test_a_key_twice_or_an_integer_key_is_refused_before_any_simulation(monkeypatch, parameters, message):
    """A key given twice (or covered by a '*' of another) ran every simulation and then failed with
    exit 3 (no standard error), or in a + group was silently used once; an integer key (a mode count)
    failed in the schema, blaming the robot file (found by probing)."""
    import flexspace.analysis.identify as identify

    data = tomllib.loads(preset_path("paper").read_text())
    t = np.arange(0.0, 0.02, 0.005)
    record = Record(t, np.outer(t, np.ones(6)), np.ones((t.size, 6)), JOINTS)
    monkeypatch.setattr(identify, "simulate", lambda *a, **k: pytest.fail("a simulation ran"))
    with pytest.raises(flexspace.ModelError) as e:
        fit(data, record, parameters)
    assert str(e.value) == message
    if len(set(parameters)) == len(parameters):  # simulate_record's factors, the same rule (a dict holds a key once)
        with pytest.raises(flexspace.ModelError) as e:
            simulate_record(data, record, dict.fromkeys(parameters, 1.0))
        assert str(e.value) == message
