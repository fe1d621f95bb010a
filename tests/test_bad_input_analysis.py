"""Issue 17, the analysis layer and the interop APIs called from Python: every bad argument is one
ModelError naming the argument and the rule (docs/errors.md); valid calls compute as before."""

import numpy as np
import pytest

import flexspace
from flexspace.analysis.identify import Record, fit, simulate_record
from flexspace.analysis.jacobian import generalized_jacobian
from flexspace.analysis.linearize import linearize
from flexspace.analysis.modes import mode_sweep, pose, system_modes
from flexspace.errors import ModelError, OutputError
from flexspace.io import export as ex

from test_bad_input import COAXIAL  # Z singular at every pose


@pytest.fixture(scope="module")
def paper():
    return flexspace.preset("paper")


@pytest.fixture(scope="module")
def lm(paper):
    return linearize(paper)


def _q(paper, **at):
    q = paper.neutral()
    for k, v in at.items():
        q[k if isinstance(k, int) else paper.q_labels.index(k)] = v
    return q


def _unit_quaternion_off(paper):
    q = paper.neutral()
    q[3] = 2.0
    return q


CASES = [
    # linearize
    (lambda r, lm: linearize(r, q=_unit_quaternion_off(r)), "q[3:7] ('base.qw'..'base.qz'): the attitude quaternion of 'base' has norm 2"),
    (lambda r, lm: linearize(r, step=1e-2), "step = 0.01 is the difference step of friction = 'on'; with friction = 'off'"),
    (lambda r, lm: linearize(r, friction="on", step=np.float32(0.5)), "step must be a number in [1e-06, 0.1]"),
    (lambda r, lm: linearize(r, inputs=[]), "linearize: inputs: an empty list; give 'drives' or a list of v labels"),
    (lambda r, lm: linearize(r, outputs=["point:link4:1e9,0,0"]), "AT[0]: point coordinate 1e+09 m is beyond 100000 m"),
    (lambda r, lm: linearize(flexspace.robot_from_dict(COAXIAL)), "linearize: q: the mass matrix Z is singular here"),
    # LinearModel.frequency_response
    (lambda r, lm: lm.frequency_response([-1.0, 1.0]), "omega[0] = -1 rad/s: frequencies are >= 0"),
    (lambda r, lm: lm.frequency_response([0.0, 1.0]), "omega[0] = 0 rad/s is a pole of the model"),
    (lambda r, lm: lm.frequency_response([[1.0, 2.0], [3.0, 4.0]]), "omega must be a flat list of frequencies"),
    (lambda r, lm: lm.frequency_response(np.ones(100_001)), "100001 frequencies, at most 100000"),
    # system modes, poses, sweeps
    (lambda r, lm: system_modes(r, _unit_quaternion_off(r)), "the attitude quaternion of 'base' has norm 2"),
    (lambda r, lm: system_modes(flexspace.robot_from_dict(COAXIAL), joints="free"),
     "system_modes (drives free): q: the mass matrix Z is singular here"),
    (lambda r, lm: system_modes(r).dominant(999), "dominant: k must be a mode index, an integer in 0..15"),
    (lambda r, lm: system_modes(r).dominant(1.0), "dominant: k must be a mode index"),
    (lambda r, lm: pose(r, {"joint1": "0.1"}), "joint 'joint1': angle: must be a real number, not the text '0.1'"),
    (lambda r, lm: pose(r, {"joint1": None}), "joint 'joint1': angle: must be a real number"),
    (lambda r, lm: pose(r, {"joint1": True}), "joint 'joint1': angle: must be a real number, not bool"),
    (lambda r, lm: pose(r, {"joint1": 1e10}), "1e+10 rad is more than 3600 degrees (ten turns)"),
    (lambda r, lm: pose(r, [("joint1", 0.1)]), "pose: angles must be a dict {joint name: angle in rad}, not list"),
    (lambda r, lm: mode_sweep(r, None, [0, 1]), "mode_sweep: joint: unknown joint None"),
    (lambda r, lm: mode_sweep(r, "joint2", "0:1"), "mode_sweep: angles: must be a list of angles (rad), not str"),
    (lambda r, lm: mode_sweep(r, "joint2", ["0", "1"]), "mode_sweep: angles: must be a list of angles (rad), got text"),
    (lambda r, lm: mode_sweep(r, "joint2", [0j, 1j]), "got complex numbers"),
    (lambda r, lm: mode_sweep(r, "joint2", [True, False]), "got booleans"),
    (lambda r, lm: mode_sweep(r, "joint2", {0: 1}), "mode_sweep: angles: must be a list of angles (rad), not dict"),
    (lambda r, lm: mode_sweep(r, "joint2", [[0, 1], [0.2, 0.3]]), "must be a flat list of angles (rad), got an array of shape (2, 2)"),
    (lambda r, lm: mode_sweep(r, "joint2", [0, 45, 90]), "angles[2]: 90 rad is more than 3600 degrees"),
    (lambda r, lm: mode_sweep(r, "joint2", [0, 1], progress=lambda done: None),
     "progress must take two arguments, progress(poses_done, poses)"),
    # generalized Jacobian
    (lambda r, lm: generalized_jacobian(r, "link4", [1e9, 0, 0], r.neutral()), "point coordinate 1e+09 m is beyond 100000 m"),
    (lambda r, lm: generalized_jacobian(r, "link4", [0, 0, 0], _unit_quaternion_off(r)), "quaternion of 'base' has norm 2"),
    (lambda r, lm: generalized_jacobian(r, "link4", [0, 0, 0], None), "q: expected 23 numbers (the configuration), got None"),
    # export helpers
    (lambda r, lm: ex.rpy_of([1, 2, 3]), "rpy_of: R must be a 3 x 3 rotation matrix of real numbers, got shape (3,)"),
    (lambda r, lm: ex.rpy_of(np.full((3, 3), np.nan)), "rpy_of: R holds a non-finite number"),
    (lambda r, lm: ex.quat_of(np.ones((3, 3))), "quat_of: R is not a rotation matrix"),
    (lambda r, lm: ex.urdf_string(r, warn="no"), "urdf_string: warn must be True or False, not 'no'"),
    (lambda r, lm: ex.exact_inertia("model"), "exact_inertia: model must be a compiled mujoco.MjModel"),
]


@pytest.mark.parametrize("call,message", CASES, ids=[m[:50] for _, m in CASES])
def test_bad_arguments_are_one_line_model_errors(paper, lm, call, message):
    with pytest.raises(ModelError) as err:
        call(paper, lm)
    assert message in str(err.value) and "\n" not in str(err.value), str(err.value)


def test_valid_calls_still_compute(paper, lm):
    """NumPy scalars are numbers; a scalar omega is one frequency; step with friction on is read."""
    assert system_modes(paper, rigid_tol=np.float32(1e-9)).omega.size == 16
    assert lm.frequency_response(1.0).shape == (1, 6, 6)
    assert mode_sweep(paper, "joint2", 0.5, count=2).frequency_hz.shape == (1, 2)
    v = np.zeros(paper.nv)
    v[paper.v_labels.index("joint1.motor")] = 0.5
    assert linearize(paper, v=v, friction="on", step=np.float64(1e-3)).A.shape[0] > 0


# ---------------------------------------------------------------------------- records and fits
T = np.arange(0.0, 0.2 + 1e-9, 0.005)
TH = np.column_stack([np.sin(T), 0.5 * np.sin(2 * T)])
TAU = np.column_stack([np.cos(T), np.cos(2 * T)])
J = ["j1", "j2"]


@pytest.mark.parametrize("kw,message", [
    (dict(t="abc"), "<record>: t: must be the sample times (s), real numbers, not str 'abc'"),
    (dict(t=[str(x) for x in T]), "<record>: t: must be the sample times (s), real numbers, got text"),
    (dict(t=T + 0j), "<record>: t: must be the sample times (s), real numbers, got complex numbers"),
    (dict(t=T[None, :]), "<record>: t: must be a flat list of sample times (s)"),
    (dict(t=T * 1e20), "<record>: t[40]: 2e+19 is beyond 1e+15 in magnitude"),
    (dict(t=np.r_[T[:-1], T[-2]]), "t: the samples must be uniformly spaced and increasing; t[40] = 0.195 s follows"),
    (dict(joint_angles="x"), "<record>: joint angles: must be an (n, n_joints) array of real numbers (rad), not str"),
    (dict(joint_angles=TH * 1e3), "joint angles: 64.9542 rad at sample 13 of 'j1' is more than 3600 degrees"),
    (dict(drive_torques=TAU > 0), "<record>: drive torques: must be an (n, n_joints) array of real numbers (N m), got booleans"),
    (dict(joints=["j1", "j1"]), "<record>: joints: 'j1' is given twice"),
    (dict(joints=None), "<record>: joints: a list of joint names (text), one per column, not None"),
    (dict(joints="j1,j2"), "<record>: joints: a list of joint names (text), one per column, not 'j1,j2'"),
])
def test_bad_records(kw, message):
    args = dict(t=T, joint_angles=TH, drive_torques=TAU, joints=J) | kw
    with pytest.raises(ModelError) as err:
        Record(**args)
    assert message in str(err.value), str(err.value)


def test_a_float32_record_time_is_the_decimal_it_prints():
    assert Record(T.astype(np.float32), TH, TAU, J).sample_dt == pytest.approx(0.005, rel=1e-12)


ARM = {"name": "arm", "bodies": [{"name": "hub", "type": "rigid", "mass": 2.0, "inertia": [0.1, 0.1, 0.1]}],
       "joints": [{"name": "j1", "type": "revolute", "child": "hub", "axis": [0, 0, 1]}]}


@pytest.mark.parametrize("call,message", [
    (lambda rec: fit("arm.toml", rec, ["joints.*.damping"]), "fit: data must be the robot dict (as read from its TOML file), not str"),
    (lambda rec: fit(ARM, {"t": T}, ["joints.*.damping"]), "fit: record must be a flexspace Record"),
    (lambda rec: fit(ARM, rec, ["joints.*.damping"], bounds=("0.1", "10")), "fit: bounds must be two numbers (lo, hi)"),
    (lambda rec: fit(ARM, rec, ["joints.*.damping"], diff_step=5), "fit: diff_step = 5: the relative step of the factors' differences must be in [1e-8, 0.1]"),
    (lambda rec: fit(ARM, rec, ["joints.*.damping"], diff_step=1e-300), "must be in [1e-8, 0.1]"),
    (lambda rec: simulate_record(ARM, rec, {"joints.*.damping": "2"}), "factors: 'joints.*.damping': a factor must be a positive finite number"),
    (lambda rec: simulate_record(ARM, rec, [("joints.*.damping", 2.0)]), "simulate_record: factors must be a dict"),
    (lambda rec: __import__("flexspace.analysis.identify", fromlist=["x"]).check_parameters("joints.*.damping"),
     "fit: parameters must be a list of robot-file keys"),
    (lambda rec: __import__("flexspace.analysis.convergence", fromlist=["x"]).mode_convergence(
        {"name": "a", "bodies": []}, [1, 2], bogus=1), "mode_convergence: 'bogus' is not an option of simulate"),
])
def test_bad_fit_arguments(call, message):
    rec = Record(T, TH[:, :1], TAU[:, :1], ["j1"])
    with pytest.raises(ModelError) as err:
        call(rec)
    assert message in str(err.value), str(err.value)


# ---------------------------------------------------------------------------- export paths
def test_export_keeps_a_file_it_did_not_write(paper, tmp_path):
    mine = tmp_path / "mine.urdf"
    mine.write_text("<robot name='mine'/>")
    with pytest.raises(OutputError, match="exists and was not written by flexspace's export"):
        flexspace.export(paper, mine)
    assert mine.read_text() == "<robot name='mine'/>"
    with pytest.warns(ex.ExportWarning):
        flexspace.export(paper, mine, overwrite=True)
        flexspace.export(paper, mine)  # its own earlier export: replaced
    assert "rigid equivalent exported to URDF" in mine.read_text()


@pytest.mark.parametrize("path,message", [
    ("a\0.urdf", "holds a NUL character"),
    ("x" * 300 + ".urdf", "bytes; file systems allow at most 255 per name"),
])
def test_export_paths_no_file_can_have(paper, tmp_path, path, message):
    with pytest.raises(ModelError, match=message):
        flexspace.export(paper, str(tmp_path / path))


def test_export_expands_the_home_directory(paper, tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path))
    with pytest.warns(ex.ExportWarning):
        out = flexspace.export(paper, "~/p.urdf")
    assert out == tmp_path / "p.urdf" and out.is_file()


def test_a_pose_beyond_small_deformations_is_noted_by_linearize_and_system_modes():
    """A beam tip deflected by more than 10 % of the link at the operating point: the analyses say so
    (analysis/checks.deflection_notes, the same rule as a run's warnings in simulation/assumptions.py)."""
    from flexspace.analysis.linearize import linearize
    from flexspace.analysis.modes import system_modes

    r = flexspace.preset("paper")
    q = r.neutral()
    q[r.q_labels.index("link1.mode_y1")] = 0.5  # the 2 m link's first mode: a tip deflection of about 1 m
    for notes in (linearize(r, q).notes, system_modes(r, q).notes):
        assert any(n.startswith("Note: link1: tip deflection") and "beyond small-deformation theory (10%)" in n
                   for n in notes), notes
    assert not any("tip deflection" in n for n in linearize(r, r.neutral()).notes)
