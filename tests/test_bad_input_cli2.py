"""Issue 17, CLI probe 2: sweeps whose runs would all be the same, repeated random samples, boolean
sweep values, sweep options and directories, torque/motion tables and records (number syntax, units,
comments, delimiters), figures of a dotted scenario name, and the less-used options of plot,
linearize, modes, fit, warmup, info and check. Each case asserts the exact fragment of the one line."""

import numpy as np
import pytest

from flexspace.app import sweep
from flexspace.app.cli import main as cli
from flexspace.errors import ModelError, OutputError

BASE = '''name = "t"
scenario = "paper-4.2-friction"
duration = 0.02
'''
K = '[[parameters]]\nname = "k"\nkey = "joints.joint1.stiffness"\nvalues = [600.0, 1200.0]\n'


def one_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


SWEEPS = [
    # parameters the swept variant does not read: every run the same run
    ('variant = "flexible-friction-converged"\n[[parameters]]\nkey = "bodies.link1.modes_y"\nvalues = [1, 2]\n',
     "key 'bodies.link1.modes_y' is not read by the run of scenario 'paper-4.2-friction', variant "
     "'flexible-friction-converged': the variant's overrides set 'bodies.link1.modes_y' after the sweep's value"),
    ('variant = "ideal"\n' + K, "the variant makes every joint rigid (joints = 'rigid'); every run would be the same"),
    ('variant = "flexible-frictionless"\n[[parameters]]\nkey = "joints.*.friction.mu"\nvalues = [0.1, 0.2]\n',
     "key 'joints.*.friction.mu' is not read by the run of scenario 'paper-4.2-friction', variant "
     "'flexible-frictionless': the run has friction = 'off'"),
    ('variant = "flexible-frictionless"\n[[parameters]]\nkey = "scenario.integrator.friction"\n'
     'values = ["implicit", "lagged"]\n', "the variant sets friction = 'off' itself"),
    ('variant = "flexible-friction"\nreference_variant = "flexible-friction"\nmetrics = ["friction_lag"]\n' + K,
     "reference_variant: 'flexible-friction' is the variant itself; its friction lag would be 0 in every run"),
    # random / lhs samples that repeat a run
    ('mode = "random"\nsamples = 3\n[[parameters]]\nkey = "joints.joint1.stiffness"\nmin = 600.0\nmax = 600.0\n',
     "min = max = 600.0: every one of the 3 samples would be the same value"),
    ('mode = "lhs"\nsamples = 3\n[[parameters]]\nkey = "joints.joint1.stiffness"\nmin = 600.0\nmax = 600.0\n',
     "min = max = 600.0: every one of the 3 samples would be the same value"),
    ('mode = "random"\nsamples = 5\n[[parameters]]\nkey = "joints.joint1.stiffness"\nvalues = [600.0, 700.0]\n',
     "mode 'random': sample 3 repeats sample 2 (joints.joint1.stiffness = 600.0)"),
    ('mode = "lhs"\nsamples = 3\n[[parameters]]\nkey = "joints.joint1.stiffness"\nvalues = [600.0]\n',
     "mode 'lhs': sample 2 repeats sample 1"),
    # the sweep file itself
    ('metrics = ["max_deflection", "max_deflection"]\n' + K, "metrics: 'max_deflection' is given twice"),
    (K.replace('name = "k"', 'name = ""'), "parameters[0].name: String should have at least 1 character"),
    ('[[parameters]]\nkey = "joints.joint1.stiffness"\nvalues = 600.0\n',
     "'values' must be a non-empty list of values, not 600.0"),
    ('[[parameters]]\nkey = "joints.joint1.stiffness"\nvalues = [[1.0, 2e20], [1.0, 2.0]]\n',
     "2e+20 is beyond the magnitude flexspace computes reliably"),
    ('[[parameters]]\nname = "k"\nkey = ["joints.joint1.stiffness", "joints.joint1.stiffness"]\nvalues = [1.0, 2.0]\n',
     "parameter 'k': key 'joints.joint1.stiffness' is given twice in its 'key' list"),
    ('[[parameters]]\nkey = "joints.joint1.friction"\nvalues = [{mu = 0.1}, {mu = 0.2}]\n',
     "the value {'mu': 0.1} is a table; a robot key takes one value: sweep the keys inside it one by one "
     "(e.g. 'joints.joint1.friction.mu')"),
    ('mode = "list"\n[[parameters]]\nkey = "joints.joint1.stiffness"\nmin = 1.0\nmax = 2.0\n',
     "mode 'list' takes 'values' (the runs' values, taken together), not 'min'/'max'"),
    ('[[parameters]]\nkey = "scenario.initial.q.joint1.motor_deg"\nvalues = [1.0, 1e5]\n',
     "initial.q.'joint1.motor_deg': 100000 degrees is more than 3600 degrees"),  # a dotted label, as one label
    ('[[parameters]]\nkey = "bodies.link1.geometric_stiffening"\nvalues = [true, 1]\n',
     "bodies[1].geometric_stiffening: Input should be true or false, not the number 1"),
]


@pytest.mark.parametrize("body, msg", SWEEPS)
def test_sweep_definitions_refused_before_any_run(tmp_path, capsys, body, msg):
    f = tmp_path / "s.toml"
    f.write_text(BASE + body)
    assert cli(["check", str(f)]) == 2
    line = one_line(capsys)
    assert line.startswith(f"flexspace: error: {f}") and msg in line, line


@pytest.mark.parametrize("body", [
    '[[parameters]]\nkey = "bodies.link1.geometric_stiffening"\nvalues = [true, false]\n',  # a boolean key
    'variant = "flexible-friction"\n[[parameters]]\nkey = "scenario.integrator.friction"\nvalues = ["off", "implicit"]\n',
    'mode = "random"\nsamples = 3\n[[parameters]]\nkey = "joints.joint1.stiffness"\nmin = 600.0\nmax = 700.0\n',
    'variant = "flexible-frictionless"\n' + K,  # a stiffness is read without friction
    '[[parameters]]\nkey = "scenario.initial.q.joint1.motor_deg"\nvalues = [1.0, 2.0]\n',  # a label with a dot
])
def test_sweeps_that_vary_their_runs_pass(tmp_path, capsys, body):
    f = tmp_path / "s.toml"
    f.write_text(BASE + body)
    assert cli(["check", str(f)]) == 0, capsys.readouterr().err


def test_check_takes_a_packaged_sweep_name(capsys):
    assert cli(["check", "friction-stiffness"]) == 0
    assert "ok (sweep 'friction-stiffness', 12 run(s))" in capsys.readouterr().out


@pytest.mark.parametrize("kw, msg", [
    (dict(scheduler=""), "--scheduler: an empty address"),
    (dict(scheduler="  "), "--scheduler: an empty address"),
    (dict(scheduler="tcp://127.0.0.1:1", n_workers=2), "--workers: the number of local workers; with --scheduler"),
])
def test_sweep_options_refused_before_anything(tmp_path, kw, msg):
    f = tmp_path / "s.toml"
    f.write_text(BASE + K)
    with pytest.raises(ModelError, match=msg):
        sweep.run_sweep(f, tmp_path / "out", **kw)
    assert not (tmp_path / "out").exists()


def test_a_runs_file_in_the_way_is_refused_before_sweep_json(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(BASE + K)
    out = tmp_path / "out"
    out.mkdir()
    (out / "runs").write_text("mine")
    with pytest.raises(OutputError, match="runs: is a file"):
        sweep.run_sweep(f, out, scheduler="tcp://127.0.0.1:1")
    assert sorted(p.name for p in out.iterdir()) == ["runs"]


def test_resume_reruns_an_edited_index_row():
    row = {"id": "run0000", "status": "ok", "error": "", "param.k": "600.0", "max_deflection.joint1 [deg]": "1.5"}
    assert sweep._row_done(row, {"k": 600.0})
    assert not sweep._row_done({**row, "param.k": "700.0"}, {"k": 600.0})  # its parameter edited
    assert not sweep._row_done({**row, "max_deflection.joint1 [deg]": "abc"}, {"k": 600.0})
    assert not sweep._row_done({**row, "status": "failed"}, {"k": 600.0})


def test_summary_names_an_edited_metric_cell(tmp_path):
    (tmp_path / "index.csv").write_text("id,status,error,param.k,max_deflection.joint1 [deg]\n"
                                        "run0000,ok,,600.0,1.5\nrun0001,ok,,700.0,abc\n")
    with pytest.raises(OutputError, match=r"index.csv: run run0001: column 'max_deflection.joint1 \[deg\]': 'abc' "
                                          "is not a number"):
        sweep.summary_figures(tmp_path)


def test_figures_of_a_dotted_name_are_each_their_own_file(tmp_path):
    from flexspace.io import atomic, plots

    plt = plots._plt()
    made = []
    for stem in ("paper-4.2-friction-a-joint-angles", "paper-4.2-friction-a-torques"):
        made += plots._save(plt.figure(), tmp_path / stem)
    written = [p.name for p in tmp_path.iterdir() if p.name != atomic.WRITTEN]  # and the record of what flexspace wrote
    assert sorted(written) == sorted(p.name for p in made) == [
        "paper-4.2-friction-a-joint-angles.pdf", "paper-4.2-friction-a-joint-angles.png",
        "paper-4.2-friction-a-torques.pdf", "paper-4.2-friction-a-torques.png"]
    assert plots._save(plt.figure(), tmp_path / "x.png")[0].name == "x.png"  # a suffix given is not doubled


TABLE = '''name = "tt"
robot = "paper"
duration = 0.02
[inputs]
type = "table"
table = "tab.csv"
[integrator]
method = "rk4"
dt = 5e-4
sample_dt = 0.005
friction = "off"
'''
ROWS = ["0,1,1,1,1,1,1", "0.01,1,1,1,1,1,1", "0.02,1,1,1,1,1,1"]


@pytest.mark.parametrize("lines, msg", [
    (["t,a,b,c,d,e,f", "0,1,1,1,1,1,1", "0.01,1_0,1,1,1,1,1", ROWS[2]], "line 3, column 2: '1_0' is not a number"),
    (["0,1_0,1,1,1,1,1"] + ROWS[1:], "line 1, column 2: '1_0' is not a number"),  # not taken for a header
    (["t [ms],a,b,c,d,e,f"] + ROWS, "line 1, column 1: 't [ms]': unit [ms] is not s"),
    (["a,b,c,d,e,f,t [s]"] + ROWS, "line 1, column 7: 't [s]': the time is the first column of a table"),
    (["t [s],joint1 [deg],b,c,d,e,f"] + ROWS, "line 1, column 2: 'joint1 [deg]': unit [deg] is not N m"),
])
def test_torque_table_numbers_and_units(tmp_path, capsys, lines, msg):
    (tmp_path / "tab.csv").write_text("\n".join(lines) + "\n")
    (tmp_path / "s.toml").write_text(TABLE)
    assert cli(["check", str(tmp_path / "s.toml")]) == 2
    assert msg in one_line(capsys)


def test_torque_table_with_si_units_in_its_header_passes(tmp_path, capsys):
    (tmp_path / "tab.csv").write_text("\n".join(["t [s],a [N m],b [Nm],c,d,e,f"] + ROWS) + "\n")
    (tmp_path / "s.toml").write_text(TABLE)
    assert cli(["check", str(tmp_path / "s.toml")]) == 0, capsys.readouterr().err


JOINTS = [f"joint{k}" for k in range(1, 7)]


def record_text(sep=",", comment=False, cell=None):
    head = ["t"] + [f"{j}.angle" for j in JOINTS] + [f"{j}.torque" for j in JOINTS]
    rows = [sep.join(head)]
    for k in range(6):
        vals = [f"{0.005 * k:g}"] + [f"{0.01 * k * (i + 1):g}" for i in range(6)] + ["0"] * 6
        if cell is not None and k == 3:
            vals[1] = cell
        rows.append(sep.join(vals))
        if comment and k == 2:
            rows.append("# a pause in the measurement")
    return ("# measured on the bench\n" if comment else "") + "\n".join(rows) + "\n"


@pytest.mark.parametrize("text, msg", [
    (record_text(";"), "line 1: the header is one field separated by ';'; a CSV record is comma separated"),
    (record_text("\t"), "line 1: the header is one field separated by '\\t'"),
    (record_text(cell="1_0"), "line 5: column 'joint1.angle': '1_0' is not a finite number"),
    (record_text(comment=True, cell="x"), "line 7: column 'joint1.angle': 'x' is not a finite number"),  # file lines
    ('name = "t"\nscenario = "x"\n', "a TOML or XML file, not a CSV record"),
])
def test_record_csv(tmp_path, text, msg):
    from flexspace.io.records import load_record

    f = tmp_path / "rec.csv"
    f.write_text(text)
    with pytest.raises(ModelError) as e:
        load_record(f, JOINTS)
    assert str(e.value).startswith(str(f)) and msg in str(e.value), str(e.value)


def test_record_comment_lines_are_skipped(tmp_path):
    from flexspace.io.records import load_record

    f = tmp_path / "rec.csv"
    f.write_text(record_text(comment=True))
    rec = load_record(f, JOINTS)
    assert rec.t.size == 6 and rec.joint_angles[5, 0] == pytest.approx(0.05)
    with pytest.raises(ModelError, match="a directory or a device, not a CSV record file"):
        load_record(tmp_path, JOINTS)


@pytest.mark.parametrize("argv, msg", [
    (["plot", "R", "--scale", "5"], "--scale: the deflection scale of the animation; add --animate"),
    (["linearize", "paper", "--bode", "--fmin", "5"], "--fmin: the frequency range of the Bode figures, and none is drawn"),
    (["linearize", "paper", "--inputs", "joint1.motor", "--fmax", "5"], "--fmax: the frequency range of the Bode"),
    (["modes", "paper", "--at", "nope=10"], "--at: unknown joint 'nope'"),
    (["modes", "paper", "--sweep", "nope=0:10:5"], "--sweep: unknown joint 'nope'"),
    (["linearize", "paper", "--at", "nope=10"], "--at: unknown joint 'nope'"),
    (["warmup", "--jobs", ""], "--jobs: an empty list"),
    (["check", "REC"], "rec.csv: a CSV file (a torque or motion table, a record), not a robot, scenario or sweep file"),
    (["sweep", "REC"], "rec.csv: a CSV file, not a sweep file"),
    (["check", "paper", "--convergence", "--duration", "0.001", "--dt", "0.01", "--modes", "1,2"],
     "--dt: 0.01 s is longer than --duration (0.001 s)"),
    (["linearize", "paper", "--bode", "joint1.drive:joint1.angle", "joint1.drive:joint1.angle"],
     "--bode: 'joint1.drive:joint1.angle' is given twice"),
    (["info", "paper-4.2-friction"], "paper-4.2-friction: a packaged scenario, not a robot"),
    (["modes", "paper-4.2-friction"], "paper-4.2-friction: a packaged scenario, not a robot"),
    (["fit", "paper-4.2-friction", "REC", "--param", "joints.joint1.stiffness"], "a packaged scenario, not a robot"),
    (["info", "friction-stiffness"], "friction-stiffness: a packaged sweep, not a robot"),
])
def test_cli_options_that_would_be_ignored_or_misnamed(tmp_path, capsys, argv, msg):
    argv = [str(tmp_path / "r.nc") if a == "R" else str(tmp_path / "rec.csv") if a == "REC" else a for a in argv]
    (tmp_path / "rec.csv").write_text(record_text())
    if argv[0] in ("modes", "linearize", "plot", "fit"):
        argv += ["-o", str(tmp_path / "out")]
    assert cli(argv) == 2
    line = one_line(capsys)
    assert line.startswith("flexspace: error: ") and msg in line, line
    assert not (tmp_path / "out").exists()


def test_a_directory_where_a_run_goes_is_refused_before_any_task(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(BASE + K)
    sw, p = sweep.load_sweep(f)
    sc = sweep.sweep_scenario(sw, p)
    sweep.claim_directory(tmp_path / "out", sweep._definition(sw, sc), False, False)  # a sweep's own directory
    (tmp_path / "out" / "runs" / "run0001.nc").mkdir(parents=True)
    with pytest.raises(OutputError, match=r"runs/run0001.nc: is a directory \(or not a regular file\); the sweep "
                                          "writes this run's result there"):
        sweep.run_sweep(f, tmp_path / "out", scheduler="tcp://127.0.0.1:1", resume=True)


def test_ctrl_c_in_a_sweep_says_what_is_kept_and_how_to_go_on(tmp_path, capsys, monkeypatch):
    f = tmp_path / "s.toml"
    f.write_text(BASE + K)
    out = tmp_path / "out"

    def interrupted(path, out_dir, **kw):
        out.mkdir()
        (out / "sweep.json").write_text("{}")
        sweep.write_index(out / "index.csv", {"run0000": {"id": "run0000", "status": "ok", "error": "", "param.k": 600.0}})
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep, "run_sweep", interrupted)
    assert cli(["sweep", str(f), "-o", str(out)]) == 130
    assert capsys.readouterr().err.strip() == (f"flexspace: sweep interrupted (Ctrl-C): 1 run(s) done, recorded in "
                                               f"{out / 'index.csv'}; 'flexspace sweep {f} -o {out} --resume' runs the rest")


def claimed_sweep(tmp_path):
    """The sweep BASE + K and its output directory, claimed as a sweep run would claim it."""
    f = tmp_path / "s.toml"
    f.write_text(BASE + K)
    out = tmp_path / "out"
    sw, p = sweep.load_sweep(f)
    sweep.claim_directory(out, sweep._definition(sw, sweep.sweep_scenario(sw, p)), False, False)
    return f, out


def test_resume_refuses_an_index_row_of_no_run_of_the_sweep(tmp_path):
    f, out = claimed_sweep(tmp_path)
    sweep.write_index(out / "index.csv", {"run0099": {"id": "run0099", "status": "ok", "error": "", "param.k": 5000.0}})
    with pytest.raises(OutputError, match=r"index.csv: row 'run0099' is not a run of sweep 't' \(its runs are run0000 "
                                          r"to run0001\); the file was edited"):
        sweep.run_sweep(f, out, scheduler="tcp://127.0.0.1:1", resume=True)


@pytest.mark.parametrize("argv, taken", [
    (["fit", "paper", "REC", "--param", "joints.joint1.stiffness"], "fit.csv"),
    (["modes", "paper"], "modes.csv"),
    (["linearize", "paper"], "linear_model.npz"),
])
def test_an_output_file_that_is_a_directory_is_found_before_the_work(tmp_path, capsys, argv, taken):
    (tmp_path / "rec.csv").write_text(record_text())
    (tmp_path / "out" / taken).mkdir(parents=True)
    argv = [str(tmp_path / "rec.csv") if a == "REC" else a for a in argv] + ["-o", str(tmp_path / "out")]
    assert cli(argv) == 2
    assert one_line(capsys) == (f"flexspace: error: {tmp_path / 'out' / taken}: {argv[0]} writes this file, and it is "
                                "a directory; move it or choose another -o")
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [taken]  # nothing else written


def test_a_sweep_summary_name_taken_by_a_directory_is_found_before_any_task(tmp_path):
    f, out = claimed_sweep(tmp_path)
    (out / "summary-max_deflection.png").mkdir()
    with pytest.raises(OutputError, match="summary-max_deflection.png: the sweep's summary writes this file, and it is "
                                          "a directory"):
        sweep.run_sweep(f, out, scheduler="tcp://127.0.0.1:1", resume=True)


@pytest.mark.parametrize("option", [["--modes", "x"], ["--torques", "1,2"], ["--duration", "-1"], ["--dt", "5"]])
def test_check_convergence_checks_its_options_before_saying_ok(option, capsys):
    from flexspace.app.cli import main

    assert main(["check", "paper", "--convergence", *option]) == 2
    out, err = capsys.readouterr()
    assert ": ok (" not in out and err.startswith(f"flexspace: error: {option[0]}: "), (out, err)
