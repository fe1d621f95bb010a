"""Scenarios, result files, figures, the CLI, and the paper's qualitative claims."""

import subprocess
import sys
import tomllib

import numpy as np
import pytest

import flexspace
from flexspace import control
from flexspace.io import plots
from flexspace.io import results
from flexspace.io import scenario
from flexspace.app.cli import main as cli
from flexspace.app.demo import friction_lag
from scenario_helpers import shortened


@pytest.mark.parametrize("name", scenario.packaged_scenarios())
def test_packaged_scenarios_run_and_round_trip(name, tmp_path):
    sc = shortened(name, 0.2, sample_dt=0.01)
    runs = scenario.run_scenario(sc)
    assert len(runs) == max(1, len(sc.spec.variants))
    for run in runs:
        assert run.result.ok, run.result.message
        ds = results.to_dataset(run)
        path = results.save(ds, tmp_path / f"{name}-{run.variant}.nc")
        back = flexspace.load_result(path)
        assert np.array_equal(back.q.values, ds.q.values)
        assert back.joint_angle.attrs["units"] == "rad" and back.time.attrs["units"] == "s"
        assert back.attrs["status"] == "ok" and back.attrs["flexspace_version"] == flexspace.__version__
        assert back.attrs["scenario_name"] == name and "bodies" in back.attrs["robot"]
        assert list(back.q_coord.values) == run.robot.q_labels
        assert not list(tmp_path.glob("*.part"))  # atomic: no temporary left behind
        csv = results.to_csv(back, tmp_path / "r.csv")
        header = csv.read_text().splitlines()[0]
        assert "joint_angle.joint1 [rad]" in header


def test_failed_run_is_saved_complete_with_status(tmp_path):
    """A blow-up ends the run; the file says so and keeps what was computed."""
    sc = scenario.load_scenario("paper-4.1-verification")
    data = tomllib.loads(sc.text)
    data["inputs"]["joint_torques"] = [1e4] * 6  # RK4 at 5e-4 s goes unstable at t ~ 0.16 s
    data["duration"] = 1.0
    sc = scenario.scenario_from_dict(data, "blow-up", sc.text)
    run = scenario.run_variant(sc)
    assert run.result.status == "failed" and "t = " in run.result.message
    path = results.save(results.to_dataset(run), tmp_path / "failed.nc")
    back = flexspace.load_result(path)
    assert back.attrs["status"] == "failed" and 0 < back.attrs["t_reached"] < 1.0
    assert back.time.values[-1] <= back.attrs["t_reached"] + 1e-12 and back.time.size > 1


@pytest.fixture(scope="module")
def short_runs():
    runs = {}
    for name in scenario.packaged_scenarios():
        for r in scenario.run_scenario(shortened(name, 0.2, sample_dt=0.01)):
            runs[(name, r.variant)] = (r, results.to_dataset(r))
    return runs


def test_every_figure_is_produced(short_runs, tmp_path):
    runs = short_runs
    ds41 = runs[("paper-4.1-verification", "paper-model")][1]
    dsf = runs[("paper-4.2-friction", "flexible-friction")][1]
    dsi = runs[("paper-4.2-friction", "ideal")][1]
    d43 = [(v, runs[("paper-4.3-tracking", v)][1]) for v in ("paper-controller", "realisable")]
    files = plots.fig08(ds41, tmp_path / "f8") + plots.fig09(dsf, dsi, tmp_path / "f9") + plots.fig10(dsf, tmp_path / "f10")
    files += plots.fig11(dsf, tmp_path / "f11") + plots.fig12(d43, tmp_path / "f12") + plots.fig13(d43, tmp_path / "f13")
    files += plots.fig14(d43, tmp_path / "f14") + plots.fig15(d43, tmp_path / "f15")
    files.append(plots.animate(runs[("paper-4.1-verification", "paper-model")][0].robot, ds41, tmp_path / "anim", frames=5))
    dsc = runs[("paper-4.2-friction", "flexible-friction-converged")][1]
    files += plots.compare([("paper", dsf, "-"), ("converged", dsc, "--")], "deflection", tmp_path / "cmp", "cmp")
    assert len(files) == 19
    for f in files:
        assert f.exists() and f.stat().st_size > 1000


def test_report_section_on_the_claims_is_written(short_runs, tmp_path):
    """The demo's table of the §4 claims, from short runs of both models: every claim, both verdicts."""
    from flexspace.app import claims, demo

    def ds(name, v):
        return short_runs[(name, v)][1]

    rep = demo._Report()
    rep.h("Qualitative claims of §4")
    m42 = {m: tuple(ds("paper-4.2-friction", v + s) for v in ("flexible-friction", "flexible-frictionless", "ideal"))
           for m, s in (("paper", ""), ("converged", "-converged"))}
    d41 = ds("paper-4.1-verification", "paper-model")
    ref = ("reference", d41.time.values, d41.joint_angle.values)
    res = demo.claims_section(rep, {"paper": d41, "converged": ds("paper-4.1-verification", "converged")}, ref, m42,
                              {"paper": ds("paper-4.3-tracking", "paper-controller"),
                               "converged": ds("paper-4.3-tracking", "paper-controller-converged")},
                              np.array([100, 100, 100, 1, 1, 0.1]), 1.0, 0.05)
    rep.write(tmp_path / "report.md")
    text = (tmp_path / "report.md").read_text()
    assert "## Qualitative claims of §4" in text and "hysteresis phenomenon obviously appears" in text
    rows = [line for line in text.splitlines() if line.startswith('| §4.')]
    assert len(rows) == len(claims.CLAIMS)
    assert all(row.count("**") >= 4 for row in rows)  # a verdict for each model
    assert res["paper"][0]["agree"].verdict == claims.YES  # the paper's model against itself


@pytest.mark.parametrize("content,expect", [
    ("name = 'x'\nduration = [", "TOML syntax error"),
    ("name = 'x'\nduration = 1.0\nbogus = 3\n", "bogus: Extra inputs are not permitted"),
    ("name = 'x'\nduration = 'long'\n", "duration: Input should be a valid number"),
    ("name = 'x'\nduration = 1.0\n[inputs]\ntype = 'sine'\n", "need 'joint_torques'"),
    ("name = 'x'\nduration = 1.0\n[initial.q]\n'joint9.motor_deg' = 3\n", "unknown coordinate 'joint9.motor'"),
    ("[[bodies]]\nname = 'b'\ntype = 'rigid'\nmass = -1.0\ninertia = [1, 1, 1]\n[[joints]]\nname = 'f'\n"
     "type = 'free'\nchild = 'b'\n", "bodies[0].mass: Input should be greater than 0"),
])
def test_cli_check_gives_one_line_errors(content, expect, tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text(content)
    assert cli(["check", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("flexspace: error: ") and expect in err and "\n" not in err


def test_cli_missing_file_and_unknown_scenario(tmp_path, capsys):
    assert cli(["check", str(tmp_path / "none.toml")]) == 2
    assert cli(["run", "no-such-scenario"]) == 2
    assert cli(["plot", str(tmp_path / "none.nc")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(e.startswith("flexspace: error: ") for e in err)


def test_cli_run_plot_info_end_to_end(tmp_path):
    sc = tmp_path / "s.toml"
    sc.write_text("name = 'short'\nrobot = 'paper'\nduration = 0.1\n[inputs]\ntype = 'constant'\n"
                  "joint_torques = [10, 10, 10, 1, 1, 0.1]\n[initial.q]\n'joint2.motor_deg' = 10\n"
                  "[integrator]\nfriction = 'implicit'\n")
    out = tmp_path / "o"
    p = subprocess.run([sys.executable, "-m", "flexspace.app.cli", "run", str(sc), "-o", str(out), "--csv"],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    nc = out / "short-main.nc"
    assert nc.exists() and (out / "short-main.csv").exists()
    ds = flexspace.load_result(nc)
    assert ds.joint_angle.values[0, 1] == pytest.approx(np.radians(10))
    assert cli(["plot", str(nc), "--animate"]) == 0
    assert (out / "short-main-anim.gif").exists()
    assert cli(["info", "paper"]) == 0


# ----------------------------------------------------------------- the paper's claims
@pytest.fixture(scope="module")
def runs_42():
    """The two variants the claims compare (the converged ones, three times the cost, are the demo's)."""
    sc = scenario.load_scenario("paper-4.2-friction")
    wanted = [v for v in sc.spec.variants if v.name in ("flexible-friction", "flexible-frictionless")]
    assert len(wanted) == 2
    return {v.name: results.to_dataset(scenario.run_variant(sc, v)) for v in wanted}


def test_42_friction_makes_joints_lag_most_at_joint_6(runs_42):
    lag, _ = friction_lag(runs_42["flexible-friction"].joint_angle.values,
                          runs_42["flexible-frictionless"].joint_angle.values)
    assert np.all(lag > np.radians(1.0))  # every joint falls behind
    assert np.argmax(lag) == 5, np.degrees(lag)  # most at joint 6


def test_42_deflections_of_joints_1_3_are_a_few_degrees(runs_42):
    defl = np.degrees(np.abs(runs_42["flexible-friction"].deflection.values).max(axis=0))
    assert np.all((defl[:3] > 1.0) & (defl[:3] < 10.0)), defl  # the paper reports up to 5.581 deg


def test_43_paper_controller_reaches_targets_without_overshoot():
    sc = scenario.load_scenario("paper-4.3-tracking")
    run = scenario.run_variant(sc, sc.spec.variants[0])
    assert run.result.ok
    m = control.tracking_metrics(run.robot, run.result, run.trajectory)
    assert np.all(m.final_error <= np.radians(0.01))
    assert np.all(m.overshoot[:5] <= np.radians(0.005))  # joints 1-5: none to speak of
    att = control.euler_xyz(run.result.q[:, 3:7])
    assert np.abs(att).max() <= np.radians(0.005)  # the base holds its attitude
