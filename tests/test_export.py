"""URDF / MJCF export (flexspace.io.export, docs/export.md): the exported rigid equivalent, read
back by engines nobody here wrote, gives flexspace's own accelerations.

- URDF -> ``pin.buildModelFromUrdf`` (+ ``JointModelFreeFlyer`` for a free base) -> ``pin.aba``;
- MJCF -> ``mujoco.MjModel.from_xml_string`` -> ``mj_forward`` ``qacc``;

both against ``robot.forward_dynamics`` of the same robot with rigid links, at random states,
velocities and generalized forces, to 1e-9 relative (infinity norms; measured ~1e-13). The spring
of a flexible joint comes from the file: MuJoCo's hinge stiffness/damping, Pinocchio's
``model.damping`` and the stiffness written in the URDF comment. Robots: the paper preset
(free-floating, Cardan crosses, six Spong joints with rotors; rotors separate and merged), a
fixed-base robot under gravity with a rotated fixed joint and a full inertia tensor, a free
robot with rotated fixed joints (one at pitch 90 degrees), and random branched trees.
"""

from __future__ import annotations

import re
import sys
import tomllib
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import flexspace
from flexspace.errors import ModelError, OutputError
from flexspace.io import export as ex
from flexspace.model import preset_path
from flexspace.model.overrides import with_beam_modes

pin = pytest.importorskip("pinocchio")
mujoco = pytest.importorskip("mujoco")
sys.path.insert(0, str(Path(__file__).resolve().parent))
from pinocchio_ref import flexspace_dict, random_tree  # noqa: E402

TOL = 1e-9  # relative, infinity norm; measured 1e-14 .. 4e-13


# ---------------------------------------------------------------------------- robots
def paper_dict(modes: int | None = 0, flexible: bool = True) -> dict:
    d = tomllib.loads(preset_path("paper").read_text())
    d = d if modes is None else with_beam_modes(d, modes)
    if not flexible:  # the k -> infinity limit of every Spong joint (rotor rides on the link)
        for j in d["joints"]:
            for ax in j.get("axes", [j]):
                if ax.get("flexible"):
                    ax["flexible"] = False
                    ax.pop("stiffness", None)
                    ax.pop("damping", None)
    return d


def _rot_inertia(rng, moments):
    q = rng.normal(size=4)
    R = pin.Quaternion(*(q / np.linalg.norm(q))).matrix()
    return (R @ np.diag(moments) @ R.T).tolist()


def fixed_base_dict() -> dict:
    """A hub on a flexible revolute fixed in the absolute frame, under gravity; an arm with a full
    inertia tensor; a rigid wrist with a rotor on a payload welded at rotation_deg; a tool joint on it."""
    rng = np.random.default_rng(3)
    return {
        "name": "fixed-arm", "gravity": [0.3, -1.2, -9.81],
        "bodies": [
            {"name": "arm", "type": "rigid", "mass": 4.0, "com": [0.4, 0.05, -0.02],
             "inertia": _rot_inertia(rng, [0.05, 0.30, 0.32])},
            {"name": "plate", "type": "rigid", "mass": 1.5, "com": [0.05, 0.1, 0.0],
             "inertia": [0.010, 0.020, 0.025, 0.001, -0.002, 0.0015]},
            {"name": "tool", "type": "rigid", "mass": 0.8, "com": [0.1, 0.0, 0.03], "inertia": [0.004, 0.006, 0.007]},
        ],
        "joints": [
            {"name": "hub", "type": "revolute", "child": "arm", "at": [0.1, -0.2, 0.5], "axis": [0.0, 0.3, 1.0],
             "flexible": True, "stiffness": 400.0, "damping": 0.8,
             "rotor": {"mass": 0.8, "axial_inertia": 0.02, "transverse_inertia": 0.015}},
            {"name": "weld", "type": "fixed", "parent": "arm", "child": "plate", "at": [0.8, 0.0, 0.1],
             "rotation_deg": [20.0, -35.0, 60.0]},
            {"name": "wrist", "type": "revolute", "parent": "plate", "child": "tool", "at": [0.1, 0.2, 0.0],
             "axis": [1.0, 0.0, 0.0],
             "rotor": {"mass": 0.3, "axial_inertia": 0.002, "transverse_inertia": 0.0015}},
        ],
    }


def pedestal_dict() -> dict:
    """A pedestal welded to the absolute frame at a rotation, carrying two revolutes, under gravity."""
    return {
        "name": "pedestal", "gravity": [0.0, 0.0, -9.81],
        "bodies": [
            {"name": "pedestal", "type": "rigid", "mass": 10.0, "com": [0.0, 0.0, 0.3], "inertia": [1.0, 1.0, 0.5]},
            {"name": "upper", "type": "rigid", "mass": 2.0, "com": [0.3, 0.0, 0.0], "inertia": [0.01, 0.06, 0.06]},
            {"name": "fore", "type": "rigid", "mass": 1.0, "com": [0.25, 0.02, 0.0], "inertia": [0.005, 0.02, 0.02]},
        ],
        "joints": [
            {"name": "mount", "type": "fixed", "child": "pedestal", "at": [1.0, 2.0, 0.5],
             "rotation_deg": [15.0, 30.0, -45.0]},
            {"name": "shoulder", "type": "revolute", "parent": "pedestal", "child": "upper", "at": [0.0, 0.0, 0.6],
             "axis": [0.0, 1.0, 0.0]},
            {"name": "elbow", "type": "revolute", "parent": "upper", "child": "fore", "at": [0.6, 0.0, 0.0],
             "axis": [0.0, 0.0, 1.0], "flexible": True, "stiffness": 80.0, "damping": 0.2,
             "rotor": {"mass": 0.4, "axial_inertia": 0.004, "transverse_inertia": 0.003}},
        ],
    }


def rotated_dict() -> dict:
    """Free base; a boom welded at rotation_deg [0, 90, 0] (URDF rpy at gimbal lock) and another at a
    general rotation, each carrying a revolute whose axis is given in the rotated frame."""
    return {
        "name": "rotated",
        "bodies": [
            {"name": "hull", "type": "rigid", "mass": 50.0, "com": [0.0, 0.1, 0.0], "inertia": [8.0, 9.0, 10.0]},
            {"name": "boom", "type": "rigid", "mass": 2.0, "com": [0.3, 0.0, 0.0], "inertia": [0.01, 0.08, 0.08]},
            {"name": "mast", "type": "rigid", "mass": 3.0, "com": [0.0, 0.0, 0.4], "inertia": [0.2, 0.2, 0.02]},
            {"name": "arm1", "type": "rigid", "mass": 1.0, "com": [0.2, 0.0, 0.0], "inertia": [0.002, 0.02, 0.02]},
            {"name": "arm2", "type": "rigid", "mass": 1.2, "com": [0.0, 0.25, 0.05], "inertia": [0.03, 0.004, 0.03]},
        ],
        "joints": [
            {"name": "float", "type": "free", "child": "hull"},
            {"name": "w1", "type": "fixed", "parent": "hull", "child": "boom", "at": [0.5, 0.0, 0.2],
             "rotation_deg": [0.0, 90.0, 0.0]},
            {"name": "w2", "type": "fixed", "parent": "hull", "child": "mast", "at": [-0.3, 0.4, 0.1],
             "rotation_deg": [-70.0, 25.0, 140.0]},
            {"name": "j1", "type": "revolute", "parent": "boom", "child": "arm1", "at": [0.6, 0.0, 0.0],
             "axis": [0.0, 1.0, 0.0]},
            {"name": "j2", "type": "revolute", "parent": "mast", "child": "arm2", "at": [0.0, 0.0, 0.8],
             "axis": [0.0, 0.0, 1.0], "flexible": True, "stiffness": 150.0, "damping": 0.3,
             "rotor": {"mass": 0.2, "axial_inertia": 0.003, "transverse_inertia": 0.002}},
        ],
    }


def random_state(robot, rng):
    q = robot.neutral()
    v = rng.normal(size=robot.nv)
    u = rng.normal(size=robot.nv) * 10.0
    for k, lab in enumerate(robot.q_labels):
        if lab.endswith(".x") and k + 7 <= robot.nq and robot.q_labels[k + 3].endswith(".qw"):
            q[k:k + 3] = rng.normal(size=3)
            quat = rng.normal(size=4)
            q[k + 3:k + 7] = quat / np.linalg.norm(quat)
    rev = [k for k, lab in enumerate(robot.q_labels) if lab in robot.v_labels and not re.search(r"\.(v|w)[xyz]$", lab)]
    q[rev] = rng.uniform(-np.pi, np.pi, len(rev))
    return q, v, u


def _R(wxyz):
    w, x, y, z = np.asarray(wxyz) / np.linalg.norm(wxyz)
    return pin.Quaternion(w, x, y, z).matrix()


def _free_bases(robot):
    """(body name, q start, v start) of every free body."""
    return [(t.name, robot.q_index(f"{t.name}.x"), robot.v_index(f"{t.name}.vx"))
            for t in robot.description.tree if t.jtype == 0 and f"{t.name}.x" in robot.q_labels]


def _revolutes(robot):
    return [lab for lab in robot.v_labels if lab in robot.q_labels]


# ---------------------------------------------------------------------------- engines
def urdf_stiffness(text: str) -> dict:
    """Joint name -> k from the exported URDF's comments (URDF has no joint spring)."""
    out = {}
    for m in re.finditer(r'<joint name="([^"]+)"[^>]*>(.*?)</joint>', text, re.S):
        k = re.search(r"spring stiffness k = ([0-9.eE+-]+) N m/rad", m.group(2))
        if k:
            out[m.group(1)] = float(k.group(1))
    return out


def pinocchio_accel(robot, path: Path, q, v, u):
    """flexspace vdot of (q, v, u) computed by Pinocchio from the URDF alone."""
    frees = _free_bases(robot)
    model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer()) if frees else pin.buildModelFromUrdf(str(path))
    model.gravity = pin.Motion(np.r_[robot.description.spec.gravity, 0.0, 0.0, 0.0])
    data = model.createData()
    k_of = urdf_stiffness(path.read_text())
    qp, vp, tp = pin.neutral(model), np.zeros(model.nv), np.zeros(model.nv)
    if frees:
        (_, fq, fv), = frees
        R = _R(q[fq + 3:fq + 7])
        j = model.joints[model.getJointId("root_joint")]  # the free-flyer pinocchio adds
        qp[j.idx_q:j.idx_q + 3] = q[fq:fq + 3]
        w, x, y, z = q[fq + 3:fq + 7] / np.linalg.norm(q[fq + 3:fq + 7])
        qp[j.idx_q + 3:j.idx_q + 7] = [x, y, z, w]
        vp[j.idx_v:j.idx_v + 3] = R.T @ v[fv:fv + 3]
        vp[j.idx_v + 3:j.idx_v + 6] = R.T @ v[fv + 3:fv + 6]
        tp[j.idx_v:j.idx_v + 3] = R.T @ u[fv:fv + 3]
        tp[j.idx_v + 3:j.idx_v + 6] = R.T @ u[fv + 3:fv + 6]
    labels = _revolutes(robot)
    assert sorted(labels) == sorted(n for n in model.names[1:] if n != "root_joint")
    for lab in labels:
        jr = model.joints[model.getJointId(lab)]
        th, om = q[robot.q_index(lab)], v[robot.v_index(lab)]
        if jr.nq == 2:  # URDF continuous: unbounded revolute (cos, sin)
            qp[jr.idx_q:jr.idx_q + 2] = [np.cos(th), np.sin(th)]
        else:
            qp[jr.idx_q] = th
        vp[jr.idx_v] = om
        tp[jr.idx_v] = u[robot.v_index(lab)] - k_of.get(lab, 0.0) * th - model.damping[jr.idx_v] * om
    a = pin.aba(model, data, qp, vp, tp)
    out = np.zeros(robot.nv)
    if frees:
        j0 = j.idx_v
        vl, wl = vp[j0:j0 + 3], vp[j0 + 3:j0 + 6]
        out[fv:fv + 3] = R @ (a[j0:j0 + 3] + np.cross(wl, vl))
        out[fv + 3:fv + 6] = R @ a[j0 + 3:j0 + 6]
    for lab in labels:
        out[robot.v_index(lab)] = a[model.joints[model.getJointId(lab)].idx_v]
    return out


def mujoco_model(text: str, exact: bool):
    model = mujoco.MjModel.from_xml_string(text)
    if exact:
        ex.exact_inertia(model)
    else:  # the file alone: nothing for the compiler to regularise
        assert model.nnumeric == 0
    return model


def mujoco_accel(robot, model, q, v, u):
    """flexspace vdot of (q, v, u) computed by MuJoCo's mj_forward from the MJCF."""
    data = mujoco.MjData(model)
    frees = _free_bases(robot)
    for name, fq, fv in frees:
        jt = model.joint(name)
        a, d = jt.qposadr[0], jt.dofadr[0]
        R = _R(q[fq + 3:fq + 7])
        data.qpos[a:a + 3] = q[fq:fq + 3]
        data.qpos[a + 3:a + 7] = q[fq + 3:fq + 7] / np.linalg.norm(q[fq + 3:fq + 7])  # w, x, y, z
        data.qvel[d:d + 3] = v[fv:fv + 3]  # world frame
        data.qvel[d + 3:d + 6] = R.T @ v[fv + 3:fv + 6]  # body frame
        data.qfrc_applied[d:d + 3] = u[fv:fv + 3]
        data.qfrc_applied[d + 3:d + 6] = R.T @ u[fv + 3:fv + 6]
    labels = _revolutes(robot)
    assert model.njnt == len(labels) + len(frees)
    for lab in labels:
        jt = model.joint(lab)
        data.qpos[jt.qposadr[0]] = q[robot.q_index(lab)]
        data.qvel[jt.dofadr[0]] = v[robot.v_index(lab)]
        data.qfrc_applied[jt.dofadr[0]] = u[robot.v_index(lab)]
    mujoco.mj_forward(model, data)
    out = np.zeros(robot.nv)
    for name, fq, fv in frees:
        d = model.joint(name).dofadr[0]
        out[fv:fv + 3] = data.qacc[d:d + 3]
        out[fv + 3:fv + 6] = _R(q[fq + 3:fq + 7]) @ data.qacc[d + 3:d + 6]
    for lab in labels:
        out[robot.v_index(lab)] = data.qacc[model.joint(lab).dofadr[0]]
    return out


def rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def roundtrip(tmp_path, exported, reference, rotors="separate", exact=True, n=4, seed=0):
    """Max relative difference of Pinocchio (URDF) and MuJoCo (MJCF) against
    ``reference.forward_dynamics`` over n random states; the files are written from ``exported``."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ex.ExportWarning)
        urdf = flexspace.export(exported, tmp_path / "r.urdf", rotors=rotors)
        mjcf = flexspace.export(exported, tmp_path / "r.xml", rotors=rotors)
    model = mujoco_model(mjcf.read_text(), exact)
    rng = np.random.default_rng(seed)
    worst = [0.0, 0.0]
    for _ in range(n):
        q, v, u = random_state(reference, rng)
        ref = reference.forward_dynamics(q, v, u)
        worst[0] = max(worst[0], rel(pinocchio_accel(reference, urdf, q, v, u), ref))
        worst[1] = max(worst[1], rel(mujoco_accel(reference, model, q, v, u), ref))
    return worst


# ---------------------------------------------------------------------------- round trips
def test_paper_rotors_separate(tmp_path):
    """The paper preset with its flexible links (exported rigid) against flexspace with the link
    modes off: free base, Cardan crosses (massless), six Spong joints with the springs from the files."""
    flexible = flexspace.preset("paper")
    rigid = flexspace.robot_from_dict(paper_dict(modes=0))
    e_pin, e_mj = roundtrip(tmp_path, flexible, rigid)
    assert e_pin <= TOL and e_mj <= TOL, (e_pin, e_mj)  # measured ~1e-14 / ~1e-13


def test_paper_rotors_merged(tmp_path):
    """rotors="merged" is flexspace's rigid joint with a rotor (the k -> infinity limit)."""
    flexible = flexspace.robot_from_dict(paper_dict(modes=0))
    rigid_joints = flexspace.robot_from_dict(paper_dict(modes=0, flexible=False))
    assert rigid_joints.nv == 6 + 6
    e_pin, e_mj = roundtrip(tmp_path, flexible, rigid_joints, rotors="merged")
    assert e_pin <= TOL and e_mj <= TOL, (e_pin, e_mj)


def test_fixed_base_under_gravity_with_a_rotated_weld(tmp_path):
    """Fixed base (revolute to the absolute frame), gravity, full inertia tensors, a fixed joint
    with rotation_deg; every inertia is physical, so the MJCF compiles as it is (no regularisation)."""
    robot = flexspace.robot_from_dict(fixed_base_dict())
    e_pin, e_mj = roundtrip(tmp_path, robot, robot, exact=False)
    assert e_pin <= TOL and e_mj <= TOL, (e_pin, e_mj)
    # at rest in the zero pose only gravity drives the robot: the files carry it
    q, z = robot.neutral(), np.zeros(robot.nv)
    ref = robot.forward_dynamics(q, z, z)
    assert np.abs(ref).max() > 1.0
    model = mujoco_model((tmp_path / "r.xml").read_text(), exact=False)
    assert rel(pinocchio_accel(robot, tmp_path / "r.urdf", q, z, z), ref) <= TOL
    assert rel(mujoco_accel(robot, model, q, z, z), ref) <= TOL
    # and the MJCF carries it
    assert ET.parse(tmp_path / "r.xml").getroot().find("option").get("gravity") == "0.3 -1.2 -9.81"


def test_base_welded_to_the_absolute_frame(tmp_path):
    """A fixed joint to the absolute frame with rotation_deg (URDF: a fixed joint from world;
    MJCF: a jointless body under worldbody), gravity."""
    robot = flexspace.robot_from_dict(pedestal_dict())
    e_pin, e_mj = roundtrip(tmp_path, robot, robot, exact=False)
    assert e_pin <= TOL and e_mj <= TOL, (e_pin, e_mj)
    root = ET.parse(tmp_path / "r.urdf").getroot()
    assert [(j.get("name"), j.get("type")) for j in root.iter("joint")][0] == ("mount", "fixed")
    q, z = robot.neutral(), np.zeros(robot.nv)
    ref = robot.forward_dynamics(q, z, z)
    assert np.abs(ref).max() > 1.0  # gravity on a tilted arm
    model = mujoco_model((tmp_path / "r.xml").read_text(), exact=False)
    assert rel(pinocchio_accel(robot, tmp_path / "r.urdf", q, z, z), ref) <= TOL
    assert rel(mujoco_accel(robot, model, q, z, z), ref) <= TOL


def test_rotated_fixed_joints_on_a_free_base(tmp_path):
    robot = flexspace.robot_from_dict(rotated_dict())
    e_pin, e_mj = roundtrip(tmp_path, robot, robot, exact=False)
    assert e_pin <= TOL and e_mj <= TOL, (e_pin, e_mj)
    # the rotations are in the files: without them the result is different
    d = rotated_dict()
    for j in d["joints"]:
        j.pop("rotation_deg", None)
    plain = flexspace.robot_from_dict(d)
    q, v, u = random_state(robot, np.random.default_rng(1))
    assert rel(plain.forward_dynamics(q, v, u), robot.forward_dynamics(q, v, u)) > 1e-3


def test_rotated_revolute_frames(tmp_path):
    """Revolute joint frames rotated on the parent (the marker rotation, q_marker.rot, that
    ``rotation_deg`` gives a revolute): set here on the built tree, as the file key will, and the
    arrays recompiled from it; the exporter writes the marker rotation for every joint type."""
    from dataclasses import replace

    from flexspace.model import Description, description_from_dict
    from flexspace.model.build import _rpy, compile_arrays

    d = description_from_dict(rotated_dict(), "rotated revolutes")
    tree = list(d.tree)
    turned = {"arm1": [10.0, -60.0, 35.0], "j2.rotor": [80.0, 15.0, -120.0]}  # rigid j1; Spong j2 (motor side)
    for i, t in enumerate(tree):
        if t.name in turned:
            tree[i] = replace(t, q_marker=replace(t.q_marker, rot=_rpy(turned[t.name])))
    arrays, ql, vl = compile_arrays(tree, d.spec.gravity, [])
    robot = flexspace.Robot(Description(d.spec, d.source, d.bodies, tree, arrays, ql, vl))
    e_pin, e_mj = roundtrip(tmp_path, robot, robot, exact=False)
    assert e_pin <= TOL and e_mj <= TOL, (e_pin, e_mj)
    plain = flexspace.robot_from_dict(rotated_dict())
    q, v, u = random_state(robot, np.random.default_rng(2))
    base_j1 = slice(0, 7)  # the base and j1 (the Spong j2's spring dominates its own accelerations)
    assert rel(plain.forward_dynamics(q, v, u)[base_j1], robot.forward_dynamics(q, v, u)[base_j1]) > 1e-2


@pytest.mark.parametrize("seed", [11, 12])
def test_random_branched_trees(tmp_path, seed):
    """Random trees (tests/pinocchio_ref.random_tree): random axes and offsets, branching, rigid
    joints with and without rotors, Spong joints; the rotor inertias need exact_inertia in MuJoCo."""
    robot = flexspace.robot_from_dict(flexspace_dict(random_tree(np.random.default_rng(seed), 7)))
    e_pin, e_mj = roundtrip(tmp_path, robot, robot, n=3, seed=seed)
    assert e_pin <= TOL and e_mj <= TOL, (e_pin, e_mj)


def test_rpy_and_quaternion_round_trip():
    rng = np.random.default_rng(0)
    mats = [pin.Quaternion(*(q / np.linalg.norm(q))).matrix() for q in rng.normal(size=(50, 4))]
    for pitch in (np.pi / 2, -np.pi / 2, np.pi / 2 - 1e-9):
        for yaw in (0.0, 0.7):
            mats.append(pin.rpy.rpyToMatrix(0.3, pitch, yaw))
    for R in mats:
        assert np.abs(pin.rpy.rpyToMatrix(*ex.rpy_of(R)) - R).max() <= 1e-15 * 8
        w, x, y, z = ex.quat_of(R)
        assert np.abs(pin.Quaternion(w, x, y, z).matrix() - R).max() <= 1e-15 * 8


# ---------------------------------------------------------------------------- what the files say
def test_files_state_what_they_drop_and_warn(tmp_path):
    d = paper_dict(modes=None)  # the preset: flexible links, friction
    d["loads"] = [{"body": "link4", "force": [0.0, 0.0, 1.0]}]
    robot = flexspace.robot_from_dict(d)
    for fmt in ("urdf", "mjcf"):
        with pytest.warns(ex.ExportWarning) as rec:
            path = flexspace.export(robot, tmp_path / f"p.{fmt}", format=fmt)
        msgs = [str(w.message) for w in rec]
        assert len(msgs) == (4 if fmt == "urdf" else 3)
        if fmt == "urdf":  # the paper's reduced rotors and slender beams: flexspace's URDF import refuses them
            assert any("joint1.rotor, joint2.rotor, link1" in m and "idealised or equivalent inertias" in m
                       for m in msgs)
            assert "idealised or equivalent inertia, exact" in path.read_text()
        assert any("joint friction: joint1, joint2, joint3, joint4, joint5, joint6" in m for m in msgs)
        assert any("constant loads: 1 load(s) on link4" in m for m in msgs)
        assert any("link1 (beam, 2 modes), link2 (beam, 2 modes)" in m for m in msgs)
        text = path.read_text()
        assert "not exported: joint friction" in text and "not exported: constant loads" in text
        assert "flexible, exported rigid" in text
        ET.fromstring(text)  # well-formed
    text = (tmp_path / "p.urdf").read_text()
    assert urdf_stiffness(text) == {f"joint{i}.deflection": k for i, k in
                                    zip(range(1, 7), [1200.0, 1200.0, 1200.0, 200.0, 200.0, 50.0])}
    with pytest.warns(ex.ExportWarning) as rec:
        flexspace.export(robot, tmp_path / "m.urdf", rotors="merged")
    assert len(rec) == 5 and re.search(r"drops joint springs .*joint6 \(k = 50 N m/rad", str(rec[3].message))
    assert "spring stiffness" not in (tmp_path / "m.urdf").read_text()


def test_a_robot_with_nothing_to_drop_exports_without_warnings(tmp_path):
    robot = flexspace.robot_from_dict(fixed_base_dict())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        flexspace.export(robot, tmp_path / "a.urdf")
        flexspace.export(robot, tmp_path / "a.mjcf")
    root = ET.parse(tmp_path / "a.urdf").getroot()
    # fixed base: hangs from world; the weld is merged into the arm's link
    assert [j.get("type") for j in root.iter("joint")] == ["continuous", "continuous", "continuous"]
    assert root.find("joint/parent").get("link") == "world"
    assert [lk.get("name") for lk in root.iter("link")] == ["world", "hub.rotor", "arm", "tool"]


def test_names_are_escaped(tmp_path):
    d = rotated_dict()
    d["name"] = 'a <robot> & "friends"'
    ren = {"arm1": "arm<1>&'x'", "j1": 'j"1"--<'}
    for b in d["bodies"]:
        b["name"] = ren.get(b["name"], b["name"])
    for j in d["joints"]:
        j["name"] = ren.get(j["name"], j["name"])
        for k in ("parent", "child"):
            if k in j:
                j[k] = ren.get(j[k], j[k])
    robot = flexspace.robot_from_dict(d)
    flexspace.export(robot, tmp_path / "n.urdf")
    flexspace.export(robot, tmp_path / "n.xml")
    u, m = ET.parse(tmp_path / "n.urdf").getroot(), ET.parse(tmp_path / "n.xml").getroot()
    assert u.get("name") == m.get("model") == d["name"]
    assert "arm<1>&'x'" in [lk.get("name") for lk in u.iter("link")]
    assert 'j"1"--<' in [j.get("name") for j in m.iter("joint")]
    model = mujoco.MjModel.from_xml_string((tmp_path / "n.xml").read_text())
    assert model.joint('j"1"--<').id >= 0
    pm = pin.buildModelFromUrdf(str(tmp_path / "n.urdf"), pin.JointModelFreeFlyer())
    assert 'j"1"--<' in list(pm.names)


# ---------------------------------------------------------------------------- errors
def test_bad_arguments(tmp_path):
    robot = flexspace.robot_from_dict(rotated_dict())
    with pytest.raises(ModelError, match="rotors: must be one of 'separate', 'merged', got 'both'"):
        flexspace.export(robot, tmp_path / "a.urdf", rotors="both")
    with pytest.raises(ModelError, match=r"a.txt: cannot tell the export format from the suffix '.txt'"):
        flexspace.export(robot, tmp_path / "a.txt")
    with pytest.raises(ModelError, match="format: must be 'urdf' or 'mjcf', got 'sdf'"):
        flexspace.export(robot, tmp_path / "a.urdf", format="sdf")
    with pytest.raises(ModelError, match="expected a flexspace Robot or Description, got dict"):
        flexspace.export(rotated_dict(), tmp_path / "a.urdf")
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="file"):
        flexspace.export(robot, tmp_path / "file" / "a.urdf")
    assert not list(tmp_path.glob("a.*"))


def test_urdf_refuses_what_it_cannot_hold(tmp_path):
    d = rotated_dict()
    d["bodies"].append({"name": "probe", "type": "rigid", "mass": 1.0, "inertia": [1.0, 1.0, 1.0]})
    d["joints"].append({"name": "probe", "type": "free", "child": "probe"})
    robot = flexspace.robot_from_dict(d)
    with pytest.raises(ModelError, match="a URDF has one root link; this robot has 2 roots .hull, probe.*use MJCF"):
        flexspace.export(robot, tmp_path / "two.urdf")
    flexspace.export(robot, tmp_path / "two.xml")  # MJCF holds two free bodies
    assert mujoco.MjModel.from_xml_string((tmp_path / "two.xml").read_text()).nq == robot.nq == 17
    d = rotated_dict()
    d["bodies"][3]["name"] = "world"  # arm1, on its own revolute (a welded body merges: no clash)
    d["joints"][3]["child"] = "world"
    with pytest.raises(ModelError, match="body name 'world' is reserved"):
        flexspace.export(flexspace.robot_from_dict(d), tmp_path / "w.xml")


def test_earlier_file_kept_on_failure(tmp_path, monkeypatch):
    robot = flexspace.robot_from_dict(rotated_dict())
    target = tmp_path / "a.urdf"
    target.write_text("earlier")

    def boom(*a, **k):
        raise RuntimeError("writer failed")

    monkeypatch.setattr(ex, "_urdf", boom)
    with pytest.raises(RuntimeError):
        flexspace.export(robot, target)
    assert target.read_text() == "earlier"


# ---------------------------------------------------------------------------- CLI
def _cli(*args, cwd, capsys, monkeypatch):
    from flexspace.app.cli import main

    monkeypatch.chdir(cwd)
    try:
        code = main(list(args))
    except SystemExit as e:  # argparse errors
        code = e.code
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_export(tmp_path, capsys, monkeypatch):
    kw = dict(cwd=tmp_path, capsys=capsys, monkeypatch=monkeypatch)
    code, out, err = _cli("export", "paper", "-f", "mjcf", "-o", "p.mjcf", "--rotors", "merged", **kw)
    assert code == 0, err
    assert "wrote p.mjcf" in out
    assert err.count("flexspace: note: mjcf export of 'paper' drops") == 3
    model = ex.exact_inertia(mujoco.MjModel.from_xml_string((tmp_path / "p.mjcf").read_text()))
    assert model.njnt == 1 + 6
    code, out, err = _cli("export", "paper", "-o", "p.urdf", **kw)
    assert code == 0 and (tmp_path / "p.urdf").exists()
    for bad in (["export", "paper", "-o", "p.sdf"], ["export", "nosuch", "-o", "p.urdf"],
                ["export", "paper", "-f", "sdf", "-o", "p.urdf"], ["export", "paper"],
                ["export", "paper", "-o", "p.urdf", "--rotors", "both"]):
        code, out, err = _cli(*bad, **kw)
        assert code == 2, (bad, err)
        assert len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "p.sdf").exists()
