"""Issue 17, I/O and analysis probe 3: the writers that replaced a user's file (import-urdf), options named
by their internal names (--modes, --duration/--dt), empty and no-op options, the differencing step of
linearize and its error estimate, outputs named twice by aliases, size-dependent keywords of the mode
convergence study, records and result files (an empty joint list, suffix case, magnitudes) and the input
tables' functions. Each case asserts the fragment of the one line that names the argument and the rule;
the command line's also exit 2 without a traceback."""


import numpy as np
import pytest

import flexspace
from flexspace.app.cli import main as cli
from flexspace.errors import ModelError, OutputError
from flexspace.model import read_toml
from flexspace.model.overrides import rigid_links

from test_bad_input import small_robot, toml
from test_bad_input_models2 import ARM_URDF


def rigid_arm() -> dict:
    """small_robot without flexible joints, friction or link modes (nothing for --rotors or --friction)."""
    d = rigid_links(small_robot())
    hub = d["joints"][0]
    for k in ("stiffness", "damping", "rotor", "friction"):
        hub.pop(k)
    hub["flexible"] = False
    return d


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("io3")
    (d / "arm.toml").write_text(toml(small_robot()))
    (d / "arm_rigid.toml").write_text(toml(rigid_arm()))
    (d / "u.urdf").write_text(ARM_URDF)
    t = np.arange(21) * 0.01
    (d / "rec.csv").write_text("t,hub.angle,hub.torque\n" + "".join(f"{x:g},{0.5 * x * x:.6g},0.1\n" for x in t))
    return d


def run_cli(argv, capsys):
    """(exit code, stdout, the one line of stderr); the line checked to be one, without a traceback."""
    code = cli([str(a) for a in argv])
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert "Traceback" not in err and len(lines) == 1, err
    return code, out, lines[0]


def refused(argv, capsys, fragment):
    code, out, line = run_cli(argv, capsys)
    assert code == 2 and line.startswith("flexspace: error: ") and fragment in line, line
    return out, line


def no_runs(module, monkeypatch):
    """``module.simulate`` replaced by a failure (its signature kept: callers check keywords against it)."""
    import functools

    @functools.wraps(module.simulate)
    def fail(*a, **k):
        pytest.fail("a run started")

    monkeypatch.setattr(module, "simulate", fail)


@pytest.fixture(scope="module")
def result(files):
    """A short run of the arm (0.02 s): its result file."""
    sc = {"name": "s", "robot": str(files / "arm.toml"), "duration": 0.02,
          "inputs": {"type": "constant", "joint_torques": [0.5]},
          "integrator": {"method": "rk4", "dt": 1e-3, "sample_dt": 2e-3}}
    (files / "s.toml").write_text(toml(sc))
    assert cli(["run", str(files / "s.toml"), "--no-plots", "-o", str(files / "res")]) == 0
    return files / "res" / "s-main.nc"


# ---------------------------------------------------------------------------- 1. writers keep a user's file
def test_import_urdf_keeps_a_file_it_did_not_write_unless_overwrite(files, tmp_path, capsys):
    mine = tmp_path / "mine.toml"
    mine.write_text("user robot\n")
    refused(["import-urdf", files / "u.urdf", "-o", mine], capsys,
            f"{mine}: exists and was not written by flexspace (or was changed since); import-urdf does not replace "
            "it: move it or choose another -o, or give --overwrite to replace it")
    assert mine.read_text() == "user robot\n"
    assert cli(["import-urdf", str(files / "u.urdf"), "-o", str(mine), "--overwrite"]) == 0
    assert "written by 'flexspace import-urdf'" in mine.read_text()
    assert cli(["import-urdf", str(files / "u.urdf"), "-o", str(mine)]) == 0  # its own file, unchanged: replaced
    capsys.readouterr()
    with open(mine, "a") as f:  # edited ("Edit it freely"): the user's now
        f.write("# my note\n")
    refused(["import-urdf", files / "u.urdf", "-o", mine], capsys, "exists and was not written by flexspace (or was "
                                                                    "changed since); import-urdf does not replace it")
    assert mine.read_text().endswith("# my note\n")
    assert not list(tmp_path.glob(".*.part*"))  # written through a temporary file, renamed (atomic)


def test_import_urdf_refuses_a_directory_even_with_overwrite(files, tmp_path, capsys):
    (tmp_path / "d.toml").mkdir()
    refused(["import-urdf", files / "u.urdf", "-o", tmp_path / "d.toml", "--overwrite"], capsys,
            "d.toml: import-urdf writes this file, and it is a directory")


def test_export_keeps_an_exported_file_the_user_edited(tmp_path, capsys):
    paper = flexspace.preset("paper")
    path = tmp_path / "p.urdf"
    with pytest.warns(flexspace.io.export.ExportWarning):
        flexspace.export(paper, path)
        flexspace.export(paper, path)  # its own, unchanged: replaced
    path.write_text(path.read_text().replace("</robot>", "<!-- my limits --></robot>"))
    with pytest.raises(OutputError, match="exists and was not written by flexspace's export, or was changed since"):
        flexspace.export(paper, path)
    assert "my limits" in path.read_text()
    refused(["export", "paper", "-o", path], capsys, "or was changed since (it may be your own file, e.g. the URDF the "
                                                     "robot was imported from): give another path, or --overwrite to "
                                                     "replace it")
    assert "my limits" in path.read_text()


def test_demo_keeps_a_users_file_in_its_directory_before_any_run(tmp_path, monkeypatch):
    from flexspace.app import demo

    monkeypatch.setattr(demo.scenario, "run_variant", lambda *a, **k: pytest.fail("a run started"))
    (tmp_path / "report.md").write_text("my report")
    with pytest.raises(OutputError, match=r"report.md: exists and was not written by flexspace \(or was changed "
                                          r"since\); demo does not replace it"):
        demo.run_demo(tmp_path)
    assert (tmp_path / "report.md").read_text() == "my report"
    names = {p.name for p in demo.demo_files(tmp_path)}  # what it writes: results, figures, pages, report
    assert {"paper-4.2-friction-ideal.nc", "fig08-joint-angles.pdf", "view-paper-4.3.html", "report.md"} <= names


# ---------------------------------------------------------------------------- 2. options named as the user gave them
@pytest.mark.parametrize("argv, fragment", [
    (["--modes", "1,100"], "--modes: 100 modes per plane is more than a beam gives (20: Euler-Bernoulli theory is not "
                           "valid that high); give counts from 1 to 20"),
    (["--duration", "0.01005", "--dt", "1e-4"], "--duration: 0.01005 s is not a whole multiple of --dt = 0.0001 s "
                                                "(100.5 steps); use e.g. 0.01 or 0.0101"),
    (["--duration", "1e9", "--dt", "1e-9"], "--dt: 1e-09 s over --duration = 1e+09 s is 1e+18 steps"),
])
def test_check_convergence_names_its_options_before_ok(files, capsys, argv, fragment):
    out, _ = refused(["check", files / "arm.toml", "--convergence", *argv], capsys, fragment)
    assert "ok" not in out  # found before the "ok" line and any run


def test_mode_convergence_refuses_a_count_beyond_the_schema_before_any_run(files, monkeypatch):
    from flexspace.analysis import convergence

    no_runs(convergence, monkeypatch)
    with pytest.raises(ModelError, match=r"counts: 100 modes per plane is more than a beam gives \(20"):
        convergence.mode_convergence(read_toml(files / "arm.toml")[0], (1, 100), 0.01, dt=1e-4)


# ---------------------------------------------------------------------------- 3. empty paths and values
@pytest.mark.parametrize("argv, fragment", [
    (["export", "{arm}", "-o", ""], "-o: an empty path; give the URDF or MJCF file to write (e.g. robot.urdf)"),
    (["import-urdf", "{urdf}", "-o", ""], "-o: an empty path; give the robot TOML file to write (e.g. robot.toml)"),
    (["view", "x.nc", "-o", ""], "-o: an empty path; give the HTML page to write (or leave -o out"),
    (["modes", "paper", "-o", ""], "-o: an empty path; give a directory (or leave -o out for the default)"),
    (["info", ""], "ROBOT: an empty argument (''); give a preset name or a robot file"),
    (["check", ""], "FILE: an empty argument (''); give a robot, scenario or sweep file"),
    (["run", ""], "SCENARIO: an empty argument"),
    (["plot", ""], "RESULT: an empty argument (''); give a result file (.nc)"),
    (["fit", "paper", "", "--param", "joints.*.damping"], "RECORD: an empty argument"),
    (["import-urdf", "", "-o", "x.toml"], "URDF: an empty argument"),
    (["info", "{urdf}", "--overlay", " "], "--overlay: a blank value (' '); give an overlay TOML file, or leave "
                                           "--overlay out"),
    (["check", "{arm}", "--convergence", "--torques", ""], "--torques: an empty value (''); give comma-separated "
                                                           "joint torques (N m), or leave --torques out for 1 N m"),
    (["modes", "paper", "--sweep", ""], "--sweep: an empty value (''); give JOINT=START:STOP:STEP, or leave --sweep out"),
    # (4) an empty --at was the zero pose without a word
    (["modes", "paper", "--at", ""], "--at: an empty value (''); give JOINT=DEGREES,..., or leave --at out for the "
                                     "zero pose"),
    (["linearize", "paper", "--at", ""], "--at: an empty value"),
    (["modes", "paper", "--at", ","], "--at: ',' names no joint; give JOINT=DEGREES,..., or leave --at out"),
])
def test_empty_paths_and_values_are_named(files, tmp_path, monkeypatch, capsys, argv, fragment):
    monkeypatch.chdir(tmp_path)
    argv = [a.format(arm=files / "arm.toml", urdf=files / "u.urdf") for a in argv]
    refused(argv, capsys, fragment)
    assert not [p for p in tmp_path.iterdir()]  # nothing written


# ---------------------------------------------------------------------------- 4. options that would do nothing
@pytest.mark.parametrize("argv, fragment", [
    (["fit", "{rigid}", "{rec}", "--param", "bodies.payload.mass", "--friction", "implicit"],
     "--friction = 'implicit': the robot has no friction joints (no joint has a friction table); leave it out or use "
     "'off'"),
    (["fit", "{rigid}", "{rec}", "--param", "bodies.payload.mass", "--friction", "lagged"], "--friction = 'lagged'"),
    (["fit", "{rigid}", "{rec}", "--param", "bodies.payload.mass", "--max-simulations", "1000000000000"],
     "--max-simulations = 1000000000000: at most 10,000 simulations"),
    (["fit", "{rigid}", "{rec}", "--param", "bodies.payload.mass", "--max-simulations", "2"],
     "--max-simulations = 2 is too few for 1 parameter(s): at least 3"),
    (["export", "{rigid}", "--rotors", "merged", "-o", "r.urdf"],
     "--rotors merged: {rigid} has no flexible joints, so there are no rotors on springs to keep separate or merge "
     "(both write the same file); leave --rotors out"),
    (["export", "{rigid}", "--rotors", "separate", "-o", "r.urdf"], "--rotors separate: {rigid} has no flexible joints"),
])
def test_options_that_would_do_nothing_are_refused_before_any_work(files, tmp_path, monkeypatch, capsys, argv, fragment):
    from flexspace.analysis import identify

    monkeypatch.chdir(tmp_path)
    no_runs(identify, monkeypatch)
    f = dict(rigid=files / "arm_rigid.toml", rec=files / "rec.csv")
    refused([a.format(**f) for a in argv], capsys, fragment.format(**f))
    assert not [p for p in tmp_path.iterdir()]  # nothing written, no -o directory made


def test_fit_api_refuses_friction_without_friction_joints_and_a_huge_budget(files, monkeypatch):
    from flexspace.analysis import identify
    from flexspace.io.records import load_record

    no_runs(identify, monkeypatch)
    data, rec = read_toml(files / "arm_rigid.toml")[0], load_record(files / "rec.csv", ["hub"])
    with pytest.raises(ModelError, match="fit: friction = 'implicit': the robot has no friction joints"):
        identify.fit(data, rec, ["bodies.payload.mass"], friction="implicit")
    with pytest.raises(ModelError, match="fit: max_simulations = 1000000000000: at most 10,000 simulations"):
        identify.fit(data, rec, ["bodies.payload.mass"], max_simulations=10**12)


def test_export_api_refuses_rotors_merged_without_flexible_joints(files, tmp_path):
    rigid = flexspace.load_robot(files / "arm_rigid.toml")
    with pytest.raises(ModelError, match="rotors = 'merged': robot 'arm' has no flexible \\(Spong\\) joints, so no "
                                         "rotor on a spring to merge"):
        flexspace.export(rigid, tmp_path / "r.urdf", rotors="merged")
    assert not (tmp_path / "r.urdf").exists()


def test_export_rotors_merged_still_merges_flexible_joints(files, tmp_path, capsys):
    code, out, err = cli(["export", str(files / "arm.toml"), "--rotors", "merged", "-o", str(tmp_path / "m.urdf")]), \
        *capsys.readouterr()
    assert code == 0 and "rotors merged" in (tmp_path / "m.urdf").read_text(), err


@pytest.mark.parametrize("fps, fragment", [
    ("1e-9", "--fps: 1e-09 frames per second puts frames 1e+09 s apart, longer than the run (0.02 s): the page would "
             "show its first frame only; give at least 50 (at most 1000)"),
    ("2000", "--fps: the frame rate must be a finite number in (0, 1000] per second of simulated time, not 2000"),
    ("nan", "--fps: the frame rate must be a finite number"),
])
def test_view_fps_range(result, tmp_path, capsys, fps, fragment):
    refused(["view", result, "-o", tmp_path / "v.html", "--fps", fps], capsys, fragment)
    assert not (tmp_path / "v.html").exists()
    assert cli(["view", str(result), "-o", str(tmp_path / "v.html"), "--fps", "50"]) == 0  # two frames: the ends


def test_viewer_api_names_its_own_arguments(result, tmp_path):
    from flexspace.io import viewer

    with pytest.raises(ModelError, match="max_fps: 1e-09 frames per second puts frames"):
        viewer.view(result, tmp_path / "v.html", max_fps=1e-9)
    with pytest.raises(ModelError, match="scale: must be a real number, not the text '2'"):
        viewer.view(result, tmp_path / "v.html", scale="2")


# ---------------------------------------------------------------------------- 6. an output named twice by aliases
@pytest.fixture(scope="module")
def paper():
    return flexspace.preset("paper")


@pytest.mark.parametrize("outputs, fragment", [
    (["point:link2:tip", "point:link2:2,0,0"], "outputs: 'point:link2:2,0,0' is the point 'point:link2:tip' names "
                                               "(the same point of the body: identical rows of C); give it once"),
    (["base_attitude", "base.wx"], "outputs: 'base.wx' gives the output 'base_attitude' gives (base.wx is base.rx: "
                                   "identical rows of C); give it once"),
    (["point:base:0,0,0", "base.vx"], "'base.vx' gives the output 'point:base:0,0,0' gives"),
])
def test_linearize_refuses_an_output_named_twice_by_aliases(paper, outputs, fragment):
    from flexspace.analysis.linearize import linearize

    with pytest.raises(ModelError) as err:
        linearize(paper, outputs=outputs)
    assert fragment in str(err.value) and "\n" not in str(err.value), str(err.value)


def test_linearize_alias_of_a_rigid_joints_angle_and_distinct_points_pass(files, paper):
    from flexspace.analysis.linearize import linearize

    rigid = flexspace.load_robot(files / "arm_rigid.toml")
    with pytest.raises(ModelError, match=r"'hub' gives the output 'joint_angles' gives \(hub is hub.angle"):
        linearize(rigid, outputs=["joint_angles", "hub"])
    lm = linearize(paper, outputs=["point:link2:tip", "point:link2:1,0,0", "joint_angles", "joint4.deflection"])
    assert lm.C.shape[0] == 3 + 3 + 6 + 1


# ---------------------------------------------------------------------------- 5. linearize's differencing step
@pytest.mark.parametrize("step", [1e-300, 1e-8, 9.9e-7, 0.2])
def test_linearize_step_is_bounded_where_the_difference_means_something(paper, step):
    from flexspace.analysis.linearize import linearize

    with pytest.raises(ModelError) as err:
        linearize(paper, friction="on", step=step)
    assert ("linearize: step must be a number in [1e-06, 0.1] (the absolute step of the q differences with "
            "friction, rad, m or modal units; default 0.001)") in str(err.value), str(err.value)


def moving(robot, seed):
    rng = np.random.default_rng(seed)
    q = robot.neutral()
    q[7:] = rng.normal(0.0, 0.3, robot.nq - 7)
    q[3:7] = np.array([0.9, 0.1, -0.2, 0.3]) / np.linalg.norm([0.9, 0.1, -0.2, 0.3])
    return q, rng.normal(0.0, 0.5, robot.nv), robot.joint_actuation() @ rng.normal(0.0, 20.0, len(robot.joints))


def test_linearize_error_estimate_covers_the_noise_of_a_small_step(paper):
    """The Richardson estimate |extrapolated - finer| missed the differences' noise (round-off, the friction
    loop's tolerance), which both steps share: at small steps it was several times below the error. The
    noise term from the second differences covers it."""
    from flexspace.analysis.linearize import linearize

    q, v, u = moving(paper, 9)
    ref = linearize(paper, q, v, u, friction="on", step=3e-4)
    for step in (1e-6, 1e-5, 1e-3):
        lm = linearize(paper, q, v, u, friction="on", step=step)
        actual = np.abs(lm.A - ref.A).max() / np.abs(ref.A).max()
        assert lm.error_estimate >= actual, (step, lm.error_estimate, actual)
    assert not any("estimated error" in n for n in lm.notes)
    coarse = linearize(paper, q, v, u, friction="on", step=0.1)  # a large estimate is said, not only a number
    assert coarse.error_estimate > 1e-4
    assert any(n.startswith("Note: the differenced blocks' estimated error is") and "step = 0.1" in n
               for n in coarse.notes), coarse.notes


# ---------------------------------------------------------------------------- 7. the study's size-dependent keywords
def _sized_cases(rb):
    from flexspace.simulation.inputs import table

    return [
        (dict(q0=rb.neutral()), "mode_convergence: q0: has nq entries, and nq changes with the mode count (8 at 1 mode "
                                "per plane, 10 at 2); give it as a function of the robot marked with "
                                "analysis.convergence.robot_inputs"),
        (dict(v0=np.zeros(rb.nv)), "mode_convergence: v0: has nv entries, and nv changes with the mode count"),
        (dict(inputs=np.zeros(rb.nv)), "mode_convergence: inputs: a constant input of nv numbers, and nv changes"),
        (dict(inputs=table([0.0, 1.0], np.zeros((2, rb.nv)))), "inputs: a table of nv channels, and nv changes"),
        (dict(inputs=flexspace.SineInput(np.zeros(rb.nv))), "inputs: a SineInput of nv entries"),
    ]


def test_mode_convergence_refuses_keywords_sized_for_one_model_before_any_run(files, monkeypatch):
    from flexspace.analysis import convergence

    rb = flexspace.load_robot(files / "arm.toml")
    data = read_toml(files / "arm.toml")[0]
    no_runs(convergence, monkeypatch)
    for kw, fragment in _sized_cases(rb):
        with pytest.raises(ModelError) as err:
            convergence.mode_convergence(data, (1, 2), 0.01, dt=1e-4, **kw)
        assert fragment in str(err.value) and "\n" not in str(err.value), str(err.value)


def test_mode_convergence_builds_marked_keywords_per_model(files):
    from flexspace.analysis.convergence import mode_convergence, robot_inputs

    data = read_toml(files / "arm.toml")[0]
    study = mode_convergence(data, (1, 2), 0.01, dt=1e-4, q0=robot_inputs(lambda r: r.neutral()),
                             inputs=robot_inputs(lambda r: r.joint_actuation() @ [0.5]),
                             sample_dt=1e-3)
    assert study.counts == [1, 2] and not study.failed and study.angle_peak[0] > 0


# ---------------------------------------------------------------------------- 8. records and result files
def test_load_record_refuses_an_empty_joint_list(result):
    from flexspace.io.records import load_record

    with pytest.raises(ModelError, match=r"load_record: joints: an empty list; give the robot's joint names"):
        load_record(result, [])


@pytest.mark.parametrize("name", ["S.NC", "s.Nc", "record.csv"])  # by suffix in any case, or by content
def test_a_result_file_is_read_as_a_result_whatever_its_suffix(result, tmp_path, name):
    from flexspace.io.records import load_record

    p = tmp_path / name
    p.write_bytes(result.read_bytes())
    rec = load_record(p, ["hub"])
    assert rec.joints == ["hub"] and rec.t.size == 11


def test_plot_and_view_take_upper_case_suffixes(result, tmp_path, capsys):
    p = tmp_path / "S.NC"
    p.write_bytes(result.read_bytes())
    assert cli(["view", str(p), "-o", str(tmp_path / "V.HTML")]) == 0 and (tmp_path / "V.HTML").exists()
    assert cli(["plot", str(p), "-o", str(tmp_path / "p")]) == 0
    capsys.readouterr()


def test_load_result_holds_a_result_file_to_the_magnitude_rule_of_inputs(result, tmp_path):
    from flexspace.io import results

    ds = results.load_result(result)
    q = ds["q"].values.copy()
    q[3, 1] = 1e20
    ds["q"].values[:] = q
    bad = results.save(ds, tmp_path / "big.nc")
    with pytest.raises(ModelError, match=r"big.nc: q\[3, 1\]: 1e\+20 is beyond 1e\+15 in magnitude \(SI units; a "
                                         r"result file is an input too"):
        results.load_result(bad)


def test_cli_names_upper_case_robot_suffixes(files, tmp_path, capsys):
    up = tmp_path / "ARM.TOML"
    up.write_text((files / "arm.toml").read_text())
    assert cli(["info", str(up)]) == 0
    refused(["fit", tmp_path / "NOPE.URDF", files / "rec.csv", "--param", "x"], capsys,
            "NOPE.URDF: give a TOML robot file (`flexspace import-urdf` writes one from a URDF)")
    refused(["check", "NOPE.TOML"], capsys, "NOPE.TOML: file not found")  # not looked up as a preset name
    refused(["info", "NOPE.TOML"], capsys, "NOPE.TOML: file not found")


# ---------------------------------------------------------------------------- 9. input tables and sampled functions
def _tab():
    from flexspace.simulation import inputs

    return inputs.table([0.0, 0.5, 1.0], [[0.0], [1.0], [0.0]], "cubic")


@pytest.mark.parametrize("t, k, fragment", [
    ([0.25], 3, "evaluate: k: the derivative, an integer 0 (value), 1 (rate) or 2 (acceleration), not 3"),
    ([0.25], -1, "evaluate: k: the derivative, an integer 0 (value), 1 (rate) or 2 (acceleration), not -1"),
    ([0.25], 2.5, "not 2.5"),
    ([0.25], True, "not True"),
    ([0.25], np.True_, "not np.True_"),
    (["0.1"], 0, "evaluate: t: expected times in s, real numbers, got text"),
    ([True], 0, "evaluate: t: expected times in s, real numbers, got booleans"),
    ([np.nan], 0, "evaluate: t[0]: must be a finite time, got nan"),
    ([0.0, np.inf], 0, "evaluate: t[1]: must be a finite time, got inf"),
    ([[0.1, 0.2]], 0, "evaluate: t: a flat list of times (s), got an array of shape (1, 2)"),
])
def test_evaluate_takes_a_derivative_in_range_and_finite_real_times(t, k, fragment):
    from flexspace.simulation import inputs

    with pytest.raises(ModelError) as err:
        inputs.evaluate(_tab(), t, k)
    assert fragment in str(err.value) and "\n" not in str(err.value), str(err.value)


def test_evaluate_still_gives_each_derivative():
    from flexspace.simulation import inputs

    tab = inputs.table([0.0, 1.0], [[0.0], [2.0]], "linear")
    assert inputs.evaluate(tab, 0.25)[0, 0] == 0.5 and inputs.evaluate(tab, [0.25], np.int64(1))[0, 0] == 2.0
    assert inputs.evaluate(tab, [0.25, 2.0], 2).tolist() == [[0.0], [0.0]]
    with pytest.raises(ModelError, match="evaluate: tab: must be a TimeTable"):
        inputs.evaluate({"breaks": [0, 1]}, [0.1])


def _f(t):
    return np.sin(t), np.cos(t), -np.sin(t)


@pytest.mark.parametrize("call, fragment", [
    (lambda i: i.sampled(_f, 0.1, 1.0), "sampled: dt: 1 s is longer than t_end = 0.1 s: there would be no sample "
                                        "inside the table; give dt <= t_end"),
    (lambda i: i.sampled(_f, -0.1, 0.01), "sampled: t_end: must be a finite time > 0 s (at most 1e+15), got -0.1"),
    (lambda i: i.sampled(_f, np.nan, 0.01), "sampled: t_end: must be a finite time > 0 s"),
    (lambda i: i.sampled(_f, "1", 0.01), "sampled: t_end: must be a real number of seconds, not the text '1'"),
    (lambda i: i.sampled(_f, 1.0, True), "sampled: dt: must be a real number of seconds, not bool True"),
    (lambda i: i.sampled(_f, 1e16, 1.0), "sampled: t_end: must be a finite time > 0 s (at most 1e+15), got 1e+16"),
    (lambda i: i.sampled(lambda t: (0.0, 0.0, 0.0), 0.1, 0.01),
     "sampled: f(t)'s q: must have one row per time (11 rows: shape (11,) or (11, channels)), got shape ()"),
    (lambda i: i.sampled(lambda t: (t, t, t[:-1]), 0.1, 0.01), "sampled: f(t)'s q_ddot: must have one row per time"),
    (lambda i: i.sampled(lambda t: (t * np.nan, t, t), 0.1, 0.01),
     "sampled: f(t)'s q must be finite (row 0, t = 0 s, channel 0: nan)"),
    (lambda i: i.sampled(lambda t: (t + 1e16, t, t), 0.1, 0.01), "sampled: f(t)'s q: 1e+16 (row 0, t = 0 s, channel 0) "
                                                                "is beyond 1e+15 in magnitude"),
    (lambda i: i.sampled(lambda t: (t, t), 0.1, 0.01), "sampled: f(t) must return a tuple (q, q_dot, q_ddot, ...) for "
                                                       "an array of times t, got tuple of 2"),
    (lambda i: i.sampled(lambda t: (t, t, t), 0.1, 0.01, channels=2), "sampled: f(t) gives 1 channels, expected 2"),
    (lambda i: i.sampled(lambda t: (t, t, t), 0.1, 0.01, channels=0), "sampled: channels: must be an integer >= 1"),
    (lambda i: i.sampled(3.0, 0.1, 0.01), "sampled: f: must be a function f(t) -> (q, q_dot, q_ddot, ...), not float"),
    (lambda i: i.quintic_hermite([0, 1], [0, 1], [0], [0, 0]),
     "quintic_hermite: rates: must have one row per time (2 rows: shape (2,) or (2, channels)), got shape (1,)"),
    (lambda i: i.quintic_hermite([0, 1], [0, 1], [[0, 0], [0, 0]], [0, 0]),
     "quintic_hermite: values, rates and accelerations must have the same channels, got 1, 2 and 1"),
    (lambda i: i.table([0, 1e16], [0.0, 1.0]), "table: t[1] = 1e+16 s is beyond 1e+15 in magnitude (SI units)"),
    (lambda i: i.table([0, 1], [0.0, 1e16]), "table: values: 1e+16 (row 1, t = 1 s, channel 0) is beyond 1e+15"),
    (lambda i: i.table([0, 1], [0.0, np.nan]), "table: values must be finite (row 1, t = 1 s, channel 0: nan)"),
])
def test_tables_and_sampled_functions_name_their_own_arguments(call, fragment):
    from flexspace.simulation import inputs

    with pytest.raises(ModelError) as err:
        call(inputs)
    assert fragment in str(err.value) and "\n" not in str(err.value), str(err.value)


def test_sampled_refuses_a_table_beyond_memory_before_allocating_it(monkeypatch):
    from flexspace.simulation import driver, inputs

    calls = []
    with pytest.raises(ModelError, match=r"sampled: dt: the table would hold 1,000,000,000,001 samples \(1\.52e\+05 "
                                         r"GB with f's values and the table's coefficients\), more than the"):
        inputs.sampled(lambda t: calls.append(t) or _f(t), 1e6, 1e-6)
    assert not calls  # f never called: nothing allocated
    monkeypatch.setattr(driver, "_available_memory", lambda: 10_000)  # f's channels counted once known
    with pytest.raises(ModelError, match="sampled: dt: the table would hold 11 samples"):
        inputs.sampled(lambda t: (np.zeros((t.size, 100)),) * 3, 0.1, 0.01)


def test_sampled_still_reproduces_a_quintic():
    from flexspace import trajectory
    from flexspace.simulation import inputs

    tr = trajectory.Quintic(np.zeros(2), np.array([1.0, -2.0]), 1.0)
    tab = inputs.sampled(tr, 1.0, 0.1, channels=2)
    t = np.linspace(0, 1, 37)
    for k in range(3):
        assert np.allclose(inputs.evaluate(tab, t, k), tr(t)[k], rtol=0, atol=1e-9)
    assert inputs.sampled(_f, 0.1, 0.1).breaks.tolist() == [0.0, 0.1]  # dt = t_end: the two ends
