"""The mode-convergence study (analysis/convergence.py, `flexspace check ROBOT --convergence`)."""

import numpy as np

from flexspace.analysis.convergence import mode_convergence, robot_inputs, with_modes
from flexspace.app.cli import main as cli

ARM = {"name": "arm",
       "bodies": [{"name": "base", "type": "rigid", "mass": 50.0, "inertia": [5, 5, 5]},
                  {"name": "link", "type": "beam", "length": 2.0, "rhoA": 8.0, "EIy": 8000.0, "EIz": 8000.0,
                   "modes_y": 1, "modes_z": 1, "basis": "cantilever"},
                  {"name": "tip", "type": "rigid", "mass": 5.0, "com": [0.1, 0, 0], "inertia": [0.02, 0.05, 0.05]}],
       "joints": [{"name": "base", "type": "free", "child": "base"},
                  {"name": "shoulder", "type": "revolute", "parent": "base", "child": "link", "at": [0.5, 0, 0],
                   "axis": [0, 0, 1]},
                  {"name": "elbow", "type": "revolute", "parent": "link", "child": "tip", "at": "tip",
                   "axis": [0, 0, 1]}]}


@robot_inputs
def torques(robot):
    return robot.joint_actuation() @ np.array([20.0, 2.0])


def test_changes_shrink_towards_the_reference_and_the_reference_row_is_zero():
    study = mode_convergence(ARM, (1, 2, 4), t_end=0.5, inputs=torques, dt=1e-4, sample_dt=0.01, friction="off")
    assert study.counts == [1, 2, 4] and study.joints == ["shoulder", "elbow"] and study.beams == ["link"]
    assert np.all(study.angle_change[-1] == 0) and np.all(study.tip_change[-1] == 0)
    # cantilever modes under a tip body: 1 mode is clearly off, 2 modes closer
    assert study.angle_change[0].max() > study.angle_change[1].max() > 0
    assert "| 4 (reference) |" in study.table()


def test_with_modes_keeps_rigid_planes_rigid():
    d = with_modes({**ARM, "bodies": [dict(b) for b in ARM["bodies"]]}, 3)
    d["bodies"][1]["modes_z"] = 0
    d2 = with_modes(d, 5)
    assert d2["bodies"][1]["modes_y"] == 5 and d2["bodies"][1]["modes_z"] == 0


def test_cli_check_convergence(tmp_path, capsys):
    import tomllib  # noqa: F401  (the robot file is written as TOML by hand below)

    f = tmp_path / "arm.toml"
    f.write_text('''name = "arm"
[[bodies]]
name = "base"
type = "rigid"
mass = 50.0
inertia = [5.0, 5.0, 5.0]
[[bodies]]
name = "link"
type = "beam"
length = 2.0
rhoA = 8.0
EIy = 8000.0
EIz = 8000.0
[[joints]]
name = "base"
type = "free"
child = "base"
[[joints]]
name = "shoulder"
type = "revolute"
parent = "base"
child = "link"
axis = [0.0, 0.0, 1.0]
''')
    code = cli(["check", str(f), "--convergence", "--modes", "1,2", "--duration", "0.05", "--torques", "5"])
    out = capsys.readouterr().out
    assert code == 0
    assert "mode convergence" in out and "| 2 (reference) |" in out


def test_the_basis_can_be_chosen_for_the_study():
    """basis = "craig-bampton" for every beam: the study's robots take it (the reference is then the
    Craig-Bampton model at the largest count), and the 1 -> 4 mode change is smaller than with the
    cantilever modes of the file, whose tip body makes them converge slowly (measured 0.082 against
    0.373 deg, each against its own 4-mode model)."""
    assert with_modes(ARM, 2, "craig-bampton")["bodies"][1]["basis"] == "craig-bampton"
    assert with_modes(ARM, 2)["bodies"][1]["basis"] == "cantilever"  # the file's own
    kw = dict(t_end=0.5, inputs=torques, dt=1e-4, sample_dt=0.01, friction="off")
    cb = mode_convergence(ARM, (1, 4), basis="craig-bampton", **kw)
    cant = mode_convergence(ARM, (1, 4), **kw)
    print("1 vs 4 modes, deg: craig-bampton", np.degrees(cb.angle_change[0].max()), "cantilever",
          np.degrees(cant.angle_change[0].max()))
    assert cb.angle_change[0].max() < 0.5 * cant.angle_change[0].max()


def test_cli_convergence_with_failed_runs_exits_3(tmp_path, capsys):
    """Runs that fail (here: 1e9 N m on a 2 m arm) were reported as converged, with zero changes and exit 0."""
    from flexspace.model.urdf import to_toml  # flexspace's robot-file writer

    f = tmp_path / "arm.toml"
    f.write_text(to_toml(ARM, []))
    code = cli(["check", str(f), "--convergence", "--modes", "1,2", "--duration", "0.05", "--torques", "1e9,1e9"])
    out, err = capsys.readouterr()
    assert code == 3 and "(run failed)" in out and "modes per plane failed" in err, (out, err)
