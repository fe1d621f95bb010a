"""URDF import (issue 20): flexspace.load_robot("arm.urdf", overlay=...) and `flexspace import-urdf`.

1. A real public arm, the Franka Panda of example-robot-data (tests/data/panda/, Apache-2.0), and a
   hand-written URDF with what the Panda lacks (continuous joints, oblique axes, rotated inertials,
   a massless link inside the tree), against Pinocchio's own URDF parser (pin.buildModelFromUrdf):
   forward dynamics and mass matrices at random states, fixed and free-floating base.
2. The TOML that import-urdf writes loads as the same robot.
3. The overlay: the flexible Panda simulates; the inertia rule (a beam with inertia = "split" keeps the
   URDF link's total inertia exactly); every error names the file and the element or key.
"""

from __future__ import annotations

import dataclasses
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest

import flexspace
from flexspace.app.cli import main as cli
from flexspace.model.urdf import to_toml, urdf_robot_dict

pin = pytest.importorskip("pinocchio")

DATA = Path(__file__).parent / "data"
PANDA = DATA / "panda" / "panda.urdf"
EXAMPLE = Path(__file__).parents[1] / "examples" / "panda-flexible.toml"
FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]
TOL = 1e-10  # relative to the largest acceleration / mass-matrix entry of the sample


def load(path, overlay=None):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # the dropped tool frame
        return flexspace.load_robot(path, overlay)


def pinocchio_model(path, floating, lock=(), gravity=(0.0, 0.0, 0.0)):
    model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer()) if floating else pin.buildModelFromUrdf(str(path))
    if lock:
        model = pin.buildReducedModel(model, [model.getJointId(n) for n in lock], pin.neutral(model))
    model.gravity = pin.Motion(np.r_[gravity, 0.0, 0.0, 0.0])
    return model


def _quat(qwxyz):
    w, x, y, z = np.asarray(qwxyz) / np.linalg.norm(qwxyz)
    return pin.Quaternion(w, x, y, z).matrix()


def compare(robot, model, rng, n=40):
    """Worst relative error of forward dynamics and mass matrix over n random states. Pinocchio's
    free-flyer: q = [x, y, z, qx, qy, qz, qw], v in the base frame; flexspace: [x, y, z, qw, qx, qy, qz],
    v in the absolute frame (docs/conventions.md). Revolute joints map by name."""
    data = model.createData()
    free = robot.has_free_base
    names = [m for m in model.names[1:] if m != "root_joint"]
    assert sorted(names) == sorted(j.name for j in robot.joints)
    worst_a = worst_M = 0.0
    for _ in range(n):
        q = robot.neutral()
        v, u = rng.normal(size=robot.nv), rng.normal(size=robot.nv) * 10.0
        qp, T = pin.neutral(model), np.zeros((model.nv, robot.nv))  # v_pin = T v
        if free:
            q[:3] = rng.normal(size=3)
            quat = rng.normal(size=4)
            q[3:7] = quat / np.linalg.norm(quat)
            R = _quat(q[3:7])
            qp[:3], qp[3:7] = q[:3], [q[4], q[5], q[6], q[3]]
            T[:3, :3] = T[3:6, 3:6] = R.T
        for name in names:
            jm = model.joints[model.getJointId(name)]
            if jm.nq == 2:  # continuous joint: (cos, sin)
                th = rng.uniform(-np.pi, np.pi)
                qp[jm.idx_q:jm.idx_q + 2] = np.cos(th), np.sin(th)
            else:
                th = qp[jm.idx_q] = rng.uniform(-np.pi, np.pi)
            q[robot.q_index(name)] = th
            T[jm.idx_v, robot.v_index(name)] = 1.0
        vp, tau = T @ v, np.linalg.pinv(T).T @ u  # the generalized force does the same power
        ap = pin.aba(model, data, qp, vp, tau)
        ref = np.linalg.pinv(T) @ ap
        if free:  # the absolute acceleration of the base origin from the spatial one
            ref[:3] = R @ (ap[:3] + np.cross(vp[3:6], vp[:3]))
        a = robot.forward_dynamics(q, v, u)
        worst_a = max(worst_a, np.abs(a - ref).max() / np.abs(ref).max())
        Mp = pin.crba(model, data, qp)
        Mref = T.T @ (np.triu(Mp) + np.triu(Mp, 1).T) @ T
        worst_M = max(worst_M, np.abs(robot.mass_matrix(q) - Mref).max() / np.abs(Mref).max())
    return worst_a, worst_M


# ---------------------------------------------------------------------------- 1. against Pinocchio
@pytest.mark.parametrize("base", ["fixed", "floating"])
def test_panda_matches_pinocchio(base):
    robot = load(PANDA, {"lock": FINGERS, "base": base})
    assert [j.name for j in robot.joints] == [f"panda_joint{k}" for k in range(1, 8)]
    assert robot.nv == (13 if base == "floating" else 7)
    assert robot.description.spec.joints[0].type == ("free" if base == "floating" else "fixed")
    model = pinocchio_model(PANDA, base == "floating", FINGERS)
    ea, eM = compare(robot, model, np.random.default_rng(1))
    assert ea <= TOL and eM <= TOL  # measured 1.6e-15 / 7.6e-16 (fixed), 4.4e-14 / 1.4e-15 (floating)


def test_panda_fixed_base_with_gravity_matches_pinocchio():
    g = [0.0, 0.0, -9.81]
    robot = load(PANDA, {"lock": FINGERS, "base": "fixed", "gravity": g})
    ea, _ = compare(robot, pinocchio_model(PANDA, False, FINGERS, g), np.random.default_rng(2), 20)
    assert ea <= TOL


ARM = """<?xml version="1.0"?>
<robot name="arm">
  <link name="base_link">
    <inertial><origin xyz="0 0 0.05" rpy="0.1 0.2 0.3"/><mass value="5"/>
      <inertia ixx="0.05" iyy="0.06" izz="0.07" ixy="0.001" ixz="0.002" iyz="-0.003"/></inertial>
  </link>
  <link name="l1">
    <inertial><origin xyz="0.1 0.02 0.3" rpy="0.5 -0.4 1.2"/><mass value="2"/>
      <inertia ixx="0.02" iyy="0.03" izz="0.015" ixy="0.001" ixz="0" iyz="0.002"/></inertial>
  </link>
  <link name="gimbal"/>
  <link name="l2">
    <inertial><origin xyz="0.2 0 0" rpy="0 1.5707963267948966 0"/><mass value="1.5"/>
      <inertia ixx="0.004" iyy="0.02" izz="0.021" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="plate">
    <inertial><origin xyz="0 0.05 0"/><mass value="0.3"/><inertia ixx="0.001" iyy="0.002" izz="0.0015" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="l3">
    <inertial><origin xyz="0.05 0.05 0.05" rpy="3 -1 2"/><mass value="0.8"/>
      <inertia ixx="0.003" iyy="0.004" izz="0.005" ixy="-0.0002" ixz="0.0001" iyz="0.0003"/></inertial>
  </link>
  <link name="tool0"/>
  <joint name="j1" type="continuous">
    <parent link="base_link"/><child link="l1"/>
    <origin xyz="0 0 0.1" rpy="0.3 -0.2 0.1"/><axis xyz="0 0.6 0.8"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="l1"/><child link="gimbal"/>
    <origin xyz="0.05 0.1 0.4" rpy="0 1.57079632679 0"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="10" velocity="2"/>
  </joint>
  <joint name="j3" type="revolute">
    <parent link="gimbal"/><child link="l2"/>
    <origin rpy="-1.5707963267948966 0 0.7"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="2"/><dynamics damping="0.1" friction="0.2"/>
  </joint>
  <joint name="weld" type="fixed">
    <parent link="l2"/><child link="plate"/><origin xyz="0.4 0 0" rpy="0 0 1.5707963267948966"/>
  </joint>
  <joint name="j4" type="revolute">
    <parent link="plate"/><child link="l3"/><origin xyz="0 0.1 0.02" rpy="0.2 0.3 -0.4"/><axis xyz="-1 2 0.5"/>
    <limit lower="-1" upper="1" effort="10" velocity="2"/>
  </joint>
  <joint name="j5" type="revolute">
    <parent link="base_link"/><child link="tool0"/><origin xyz="0 0 0.3"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="2"/>
  </joint>
</robot>
"""


@pytest.fixture
def arm(tmp_path):
    p = tmp_path / "arm.urdf"
    p.write_text(ARM)
    return p


@pytest.mark.parametrize("base", ["fixed", "floating"])
def test_hand_written_urdf_matches_pinocchio(arm, base):
    """Continuous and revolute joints on oblique axes in rotated frames (one at pitch ~90 deg), inertials
    with rotated origins, a massless link between two revolutes (a gimbal), a fixed joint with a turn and
    a massless leaf on a revolute (dropped: Pinocchio keeps the joint, which moves nothing, so it is
    locked in the Pinocchio model)."""
    with pytest.warns(UserWarning, match="link 'tool0' dropped.*revolute joint moves no mass"):
        robot = flexspace.load_robot(arm, {"base": base})
    assert [j.name for j in robot.joints] == ["j1", "j2", "j3", "j4"]
    model = pinocchio_model(arm, base == "floating", ["j5"])
    ea, eM = compare(robot, model, np.random.default_rng(5))
    assert ea <= TOL and eM <= TOL  # measured ~1e-15
    notes = "\n".join(robot.description.notes)
    assert "joint limits (<limit>) of 3 joints" in notes and "<dynamics> damping/friction of j3" in notes


def test_the_default_base_is_floating(arm):
    robot = load(arm)
    assert robot.has_free_base and robot.description.spec.joints[0].name == "root_joint"
    assert robot.description.spec.gravity == [0.0, 0.0, 0.0]


# ---------------------------------------------------------------------------- 2. the written TOML
def _same_robot(a, b):
    """The same tree, labels and compiled arrays, bit for bit."""
    assert a.q_labels == b.q_labels and a.v_labels == b.v_labels and a.bodies == b.bodies
    for name in a.description.arrays._fields:
        x, y = getattr(a.description.arrays, name), getattr(b.description.arrays, name)
        assert np.array_equal(np.asarray(x), np.asarray(y)), name


@pytest.mark.parametrize("overlay", [None, EXAMPLE])
def test_import_urdf_writes_the_same_robot(tmp_path, capsys, overlay):
    out = tmp_path / "robot.toml"
    ov = overlay or tmp_path / "lock.toml"
    if overlay is None:
        ov.write_text('lock = ["panda_finger_joint1", "panda_finger_joint2"]\n')
    assert cli(["import-urdf", str(PANDA), "--overlay", str(ov), "-o", str(out)]) == 0
    io = capsys.readouterr()
    assert "note: link 'panda_hand_tcp' dropped" in io.err and f"{out}: robot 'panda'" in io.out
    text = out.read_text()
    assert text.startswith("# flexspace robot file, written by 'flexspace import-urdf'")
    assert "# - link 'panda_hand_tcp' dropped" in text
    _same_robot(flexspace.load_robot(out), load(PANDA, ov))
    assert tomllib.loads(text) == urdf_robot_dict(PANDA, ov)[0]


def test_to_toml_round_trips_every_value():
    d = {"name": "a \"quoted\" name\\", "gravity": [0.0, -0.0, 1e-300], "bodies": [
        {"name": "x", "type": "beam", "length": 1e16, "rhoA": 0.1, "geometric_stiffening": False, "modes_y": 3}],
        "joints": [{"name": "j", "rotor": {"mass": 1.5, "axial_inertia": 2.0}, "at": "tip"}]}
    assert tomllib.loads(to_toml(d, ["header"])) == d


# ---------------------------------------------------------------------------- 3. the overlay
def test_flexible_panda_simulates():
    """The shipped example (examples/panda-flexible.toml): two beam links, a Spong shoulder with a rotor
    and friction; 0.2 s under gravity."""
    robot = load(PANDA, EXAMPLE)
    kinds = {t.name: t.body.kind for t in robot.description.tree}
    assert kinds["panda_link2.beam"] == kinds["panda_link4.beam"] == "beam"
    assert kinds["panda_link2"] == "massless" and kinds["panda_link4"] == "rigid"  # replace / split
    assert robot.joints[1].name == "panda_joint2" and robot.joints[1].flexible
    assert robot.friction_joint_names == ["panda_joint2"]
    res = flexspace.simulate(robot, 0.2, dt=1e-4, sample_dt=0.01)
    assert res.ok and np.all(np.isfinite(res.q)) and np.all(np.isfinite(res.v))
    assert np.abs(robot.joint_angles(res.q)[-1]).max() > 0.05  # it falls under gravity


def test_imported_panda_runs_a_scenario_and_is_viewed(tmp_path, capsys):
    """The chain of examples/README.md: import-urdf with the example overlay, the example scenario
    (shortened to 0.2 s; implicit integration), the result's 3-D page: the page carries every body of
    the imported tree and its joint-angle curves, and the run is the one in the result file."""
    import json
    import re

    robot_file = tmp_path / "panda-flexible-robot.toml"
    assert cli(["import-urdf", str(PANDA), "--overlay", str(EXAMPLE), "-o", str(robot_file)]) == 0
    sc = tomllib.loads((EXAMPLE.parent / "panda-wave.toml").read_text())
    sc["duration"] = 0.2
    scenario_file = tmp_path / "panda-wave.toml"
    scenario_file.write_text("\n".join(
        [f'{k} = {json.dumps(v)}' for k, v in sc.items() if not isinstance(v, dict)] +
        [f"[{k}]\n" + "\n".join(f"{a} = {json.dumps(b)}" for a, b in v.items()) for k, v in sc.items()
         if isinstance(v, dict)]) + "\n")
    assert cli(["run", str(scenario_file), "-o", str(tmp_path / "out"), "--no-plots"]) == 0
    nc = tmp_path / "out" / "panda-wave-main.nc"
    ds = flexspace.load_result(nc)
    assert ds.attrs["status"] == "ok" and ds["time"].values[-1] == pytest.approx(0.2)
    page = tmp_path / "out" / "panda.html"
    assert cli(["view", str(nc), "-o", str(page)]) == 0
    html = page.read_text()
    robot = flexspace.load_robot(robot_file)
    assert all(name in html for name in robot.bodies) and "panda_joint7" in html
    assert page.stat().st_size < 2e6 and re.search(r"three", html, re.I)


def test_split_beam_keeps_the_urdf_inertia_exactly():
    """inertia = "split": the beam carries rhoA L, the rest stays rigid at the link frame, so with the beam
    rigid (no modes) the robot is the URDF's (to round-off), whatever the beam's axis and start."""
    rigid = load(PANDA, {"lock": FINGERS})
    links = {"panda_link4": {"type": "beam", "EI": 1e3, "rhoA": 0.5, "modes": 0},
             "panda_link3": {"type": "beam", "EI": 1e3, "mass": 0.1, "modes": 0, "start": [0.02, 0.0, 0.0],
                             "y_axis": [0.0, 0.0, 1.0]},
             "panda_link6": {"type": "beam", "EI": 1e3, "rhoA": 0.3, "rhoIy": 1e-5, "rhoIz": 2e-5, "modes": 0}}
    flex = load(PANDA, {"lock": FINGERS, "links": links})
    assert flex.nv == rigid.nv
    rng = np.random.default_rng(8)
    for _ in range(10):
        q = rigid.neutral()
        q[:3], q[3:7] = rng.normal(size=3), [1.0, 0.0, 0.0, 0.0]
        q[7:] = rng.uniform(-3, 3, size=7)
        v, u = rng.normal(size=rigid.nv), rng.normal(size=rigid.nv)
        a, b = flex.forward_dynamics(q, v, u), rigid.forward_dynamics(q, v, u)
        assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max()
    assert flex.total_mass == pytest.approx(rigid.total_mass, rel=1e-14)


def test_overlay_joint_friction_and_rigid_rotor():
    ov = {"lock": FINGERS, "joints": {
        "panda_joint1": {"rotor": {"mass": 1.0, "axial_inertia": 0.2, "transverse_inertia": 0.01},
                         "friction": {"law": "tanh", "mu": 0.1, "friction_arm": 0.02, "stiction_velocity": 0.01}},
        "panda_joint3": {"stiffness": 1e4, "damping": 3.0,
                         "rotor": {"mass": 1.0, "axial_inertia": 0.2, "transverse_inertia": 0.01}}}}
    robot = load(PANDA, ov)
    j = {x.name: x for x in robot.joints}
    assert not j["panda_joint1"].flexible and j["panda_joint3"].flexible
    assert j["panda_joint3"].stiffness == 1e4 and j["panda_joint3"].damping == 3.0
    assert robot.friction_joint_names == ["panda_joint1"]


# ---------------------------------------------------------------------------- errors
def urdf_with(tmp_path, joints_xml, links=("a", "b", "c"), name="bad.urdf"):
    inertial = '<inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01"/></inertial>'
    text = "<robot name='r'>" + "".join(f"<link name='{n}'>{inertial}</link>" for n in links) + joints_xml + "</robot>"
    p = tmp_path / name
    p.write_text(text)
    return p


def J(name, type_, parent, child, extra=""):
    return f"<joint name='{name}' type='{type_}'><parent link='{parent}'/><child link='{child}'/>{extra}</joint>"


OK_J = J("ok", "revolute", "a", "b", "<axis xyz='0 0 1'/>")


@pytest.mark.parametrize("joint,msg", [
    (J("slide", "prismatic", "b", "c", "<axis xyz='1 0 0'/>"),
     "bad.urdf: joint 'slide' (prismatic): prismatic joints are not supported"),
    (J("flat", "planar", "b", "c"), "bad.urdf: joint 'flat' (planar): planar joints are not supported"),
    (J("float", "floating", "b", "c"), "bad.urdf: joint 'float' (floating): floating joints are not supported"),
    (J("m", "revolute", "b", "c", "<axis xyz='0 0 1'/><mimic joint='ok'/>"),
     "bad.urdf: joint 'm' <mimic joint='ok'>: mimic joints are not supported"),
    (J("odd", "ball", "b", "c"), "bad.urdf: joint 'odd': unknown joint type 'ball'"),
    (J("loop", "revolute", "a", "c", "<axis xyz='0 0 1'/>") + J("loop2", "revolute", "b", "c", "<axis xyz='0 0 1'/>"),
     "bad.urdf: joint 'loop2': link 'c' already has the parent joint 'loop'; several parents (a closed loop)"),
    (J("nan", "revolute", "b", "c", "<origin xyz='0 nan 0'/><axis xyz='0 0 1'/>"),
     "bad.urdf: joint 'nan' <origin>: non-finite number (nan)"),
    (J("inf", "revolute", "b", "c", "<origin rpy='0 0 inf'/><axis xyz='0 0 1'/>"),
     "bad.urdf: joint 'inf' <origin>: non-finite number"),
    (J("ax", "revolute", "b", "c", "<axis xyz='0 0 nan'/>"), "bad.urdf: joint 'ax' <axis>: non-finite number (nan)"),
    (J("ax0", "revolute", "b", "c", "<axis xyz='0 0 0'/>"), "bad.urdf: joint 'ax0' <axis>: the axis has zero length"),
    (J("ghost", "revolute", "b", "nowhere", "<axis xyz='0 0 1'/>"),
     "bad.urdf: joint 'ghost' <child link='nowhere'>: no link of that name"),
    ("", "bad.urdf: several root links: a, c; a URDF robot is one tree"),
])
def test_unsupported_urdf_features_name_the_element(tmp_path, joint, msg):
    p = urdf_with(tmp_path, OK_J + joint)
    with pytest.raises(flexspace.ModelError) as err:
        flexspace.load_robot(p)
    assert str(err.value).startswith(str(p.parent / msg)) and "\n" not in str(err.value)


def test_closed_loop_without_a_root(tmp_path):
    p = urdf_with(tmp_path, J("x", "revolute", "a", "b", "<axis xyz='0 0 1'/>") +
                  J("y", "revolute", "b", "a", "<axis xyz='0 0 1'/>"), links=("a", "b"))
    with pytest.raises(flexspace.ModelError, match=r"bad.urdf: no root link \(the joints form a closed loop\)"):
        flexspace.load_robot(p)


@pytest.mark.parametrize("inertial,msg", [
    ('<mass value="nan"/><inertia ixx="1" iyy="1" izz="1"/>', "link 'b' <inertial> <mass>: non-finite number (nan)"),
    ('<mass value="1"/><inertia ixx="1" iyy="inf" izz="1"/>', "link 'b' <inertial> <inertia>: non-finite number (inf)"),
    ('<origin xyz="nan 0 0"/><mass value="1"/><inertia ixx="1" iyy="1" izz="1"/>', "link 'b' <inertial> <origin>: non-finite"),
    ('<mass value="-1"/><inertia ixx="1" iyy="1" izz="1"/>', "link 'b' <inertial> <mass>: mass -1.0 is negative"),
    ('<mass value="1"/><inertia ixx="0" iyy="0" izz="0"/>', "link 'b' <inertial> <inertia>: inertia must be positive definite"),
    ('<mass value="1"/><inertia ixx="1" iyy="1" izz="3"/>', "link 'b' <inertial> <inertia>: principal moments"),
])
def test_bad_inertials_name_the_link(tmp_path, inertial, msg):
    p = tmp_path / "bad.urdf"
    p.write_text(f"<robot name='r'><link name='a'><inertial><mass value='1'/><inertia ixx='1' iyy='1' izz='1'/>"
                 f"</inertial></link><link name='b'><inertial>{inertial}</inertial></link>{J('j', 'revolute', 'a', 'b')}</robot>")
    with pytest.raises(flexspace.ModelError) as err:
        flexspace.load_robot(p)
    assert str(err.value).startswith(f"{p}: {msg}")


@pytest.mark.parametrize("text,msg", [
    ("<robot name='r'><link name='a'>", "not valid XML"),
    ("<robot name='r'><link/></robot>", "a <link> without its 'name' attribute (URDF requires one on every link and joint)"),
    ("<robot><link name='a'/></robot>", "<robot>: the attribute 'name' is missing (URDF requires <robot name='...'>)"),
    ("<robot name='r'></robot>", "the URDF has no <link>"),
])
def test_unreadable_urdf(tmp_path, text, msg):
    p = tmp_path / "bad.urdf"
    p.write_text(text)
    with pytest.raises(flexspace.ModelError, match=f"^{p}: " + msg.replace("(", r"\(").replace(")", r"\)")):
        flexspace.load_robot(p)


def test_missing_urdf_file(tmp_path):
    with pytest.raises(flexspace.ModelError, match="nope.urdf: file not found"):
        flexspace.load_robot(tmp_path / "nope.urdf")


def test_lock_welds_a_prismatic_joint(tmp_path):
    p = urdf_with(tmp_path, OK_J + J("slide", "prismatic", "b", "c", "<origin xyz='0.1 0 0'/><axis xyz='1 0 0'/>"))
    robot = flexspace.load_robot(p, {"lock": ["slide"]})
    assert [j.name for j in robot.joints] == ["ok"] and "c" in robot.bodies


@pytest.mark.parametrize("overlay,msg", [
    ({"bse": "fixed"}, "<overlay>: bse: Extra inputs are not permitted"),
    ({"base": "orbit"}, "<overlay>: base: Input should be 'floating' or 'fixed'"),
    ({"gravity": [0.0, float("nan"), 0.0]}, "<overlay>: gravity[1]: Input should be a finite number"),
    ({"lock": ["nope"]}, "<overlay>: lock: panda.urdf has no joint 'nope'"),
    ({"links": {"nope": {"type": "beam", "EI": 1.0, "rhoA": 1.0}}}, "<overlay>: links.nope: panda.urdf has no link 'nope'"),
    ({"joints": {"nope": {"stiffness": 1.0}}}, "<overlay>: joints.nope: panda.urdf has no joint 'nope'"),
    ({"links": {"panda_link4": {"type": "beam", "rhoA": 1.0}}}, "<overlay>: links.panda_link4: a beam needs its bending stiffness"),
    ({"links": {"panda_link4": {"type": "beam", "EI": 1.0}}}, "<overlay>: links.panda_link4: a beam needs its mass distribution"),
    ({"links": {"panda_link4": {"type": "beam", "EI": 1.0, "rhoA": 1.0, "EIy": 2.0}}}, "give 'EI' (both planes) or 'EIy' and 'EIz'"),
    ({"links": {"panda_link4": {"type": "beam", "EI": -1.0, "rhoA": 1.0}}}, "links.panda_link4.EI: Input should be greater than 0"),
    ({"links": {"panda_link4": {"type": "beam", "EI": 1.0, "rhoA": 1.0, "modes": 99}}}, "modes_y = 99: a beam gives at most"),
    ({"links": {"panda_link4": {"type": "beam", "EI": 1.0, "rhoA": 1.0, "damping_ratio": 1.5}}}, "damping_ratio must be < 1"),
    ({"links": {"panda_link4": {"type": "rod", "EI": 1.0}}},
     "<overlay>: links.panda_link4.type: must be one of 'beam', 'modal', not 'rod'"),
    ({"links": {"panda_link4": {"EI": 1.0}}},
     "<overlay>: links.panda_link4.type: missing: every table here says its kind ('beam' or 'modal')"),
    ({"joints": {"panda_joint2": {}}}, "<overlay>: joints.panda_joint2: an overlay joint table without stiffness, "
                                       "rotor or friction changes nothing"),
    ({"links": {"panda_link4": {"type": "beam", "EI": 1.0, "rhoA": 50.0}}},
     "<overlay>: links.panda_link4.rhoA: the beam's mass 19.6381 kg exceeds the URDF link's 3.5879 kg"),
    ({"links": {"panda_link2": {"type": "beam", "EI": 1.0, "rhoA": 1.0}}},
     "<overlay>: links.panda_link2: the URDF link's inertia less the beam's is not a rigid body"),
    ({"links": {"panda_link4": {"type": "beam", "EI": 1.0, "rhoA": 1.0, "axis": [1.0, 0.0, 0.0], "length": 0.3}}},
     "<overlay>: links.panda_link4: the child joint 'panda_joint5' is at [-0.0825, 0.384, 0.0] in the link frame, not on the beam"),
    ({"links": {"panda_link5": {"type": "beam", "EI": 1.0, "rhoA": 1.0}}},
     "<overlay>: links.panda_link5: the child joint 'panda_joint6' is at the beam's start: give the beam's 'axis' and 'length'"),
    ({"joints": {"panda_joint2": {"stiffness": 100.0}}}, "<overlay>: joints.panda_joint2: flexible joint 'panda_joint2' needs a rotor"),
    ({"joints": {"panda_joint2": {"damping": 1.0}}}, "<overlay>: joints.panda_joint2: joint 'panda_joint2' has a stiffness or damping but"),
    ({"joints": {"panda_joint2": {"stiffness": float("inf")}}}, "<overlay>: joints.panda_joint2.stiffness: Input should be a finite number"),
    ({"joints": {"panda_joint2": {"friction": {"mu": 0.1}}}}, "joints.panda_joint2.friction: mu = 0.1 but the friction load is always 0"),
    ({"joints": {"panda_joint8": {"stiffness": 1.0}}}, "<overlay>: joints.panda_joint8: joint 'panda_joint8' is fixed"),
    ({"joints": {"panda_hand_tcp_joint": {"friction": {"viscous": 1.0}}}}, "<overlay>: joints.panda_hand_tcp_joint: joint 'panda_hand_tcp_joint' is fixed"),
])
def test_bad_overlays_name_the_key(overlay, msg):
    overlay = {"lock": FINGERS, **overlay} if "lock" not in overlay else overlay
    with pytest.raises(flexspace.ModelError) as err:
        load(PANDA, overlay)
    assert msg.replace(": panda.urdf has", f": {PANDA} has") in str(err.value), str(err.value)


def test_overlay_file_errors_name_the_file(tmp_path):
    ov = tmp_path / "flex.toml"
    ov.write_text('lock = ["panda_finger_joint1", "panda_finger_joint2"]\n[links.panda_link4]\ntype = "beam"\nEI = nan\nrhoA = 1.0\n')
    with pytest.raises(flexspace.ModelError, match=f"^{ov}: links.panda_link4.EI: Input should be a finite number"):
        load(PANDA, ov)
    with pytest.raises(flexspace.ModelError, match="missing.toml: file not found"):
        load(PANDA, tmp_path / "missing.toml")


def test_overlay_with_a_toml_robot_is_an_error():
    from flexspace.model import preset_path

    with pytest.raises(flexspace.ModelError, match="an overlay is for URDF files"):
        flexspace.load_robot(preset_path("paper"), {"base": "fixed"})


def test_the_toml_path_is_unchanged():
    from flexspace.model import preset_path

    assert flexspace.load_robot(preset_path("paper")).nv == flexspace.preset("paper").nv


def test_cli_info_and_check_read_urdf(capsys):
    assert cli(["info", str(PANDA), "--overlay", str(EXAMPLE)]) == 0
    out = capsys.readouterr().out
    assert "panda_link2.beam" in out and "joint panda_joint2 flexible k = 4000" in out
    assert cli(["check", str(PANDA), "--overlay", str(EXAMPLE)]) == 0
    io = capsys.readouterr()
    assert "ok (URDF robot 'panda', 15 bodies, nv = 20)" in io.out and "note: link 'panda_hand_tcp' dropped" in io.err


def test_cli_import_urdf_errors_in_one_line(tmp_path, capsys):
    assert cli(["import-urdf", str(PANDA), "-o", str(tmp_path / "x.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("flexspace: error: ") and "joint 'panda_finger_joint1' (prismatic)" in err[-1]
    assert not (tmp_path / "x.toml").exists()


def test_modal_link_from_fe_data(arm, tmp_path, capsys):
    """[links.NAME] type = "modal": FE data in the link frame, nodes at the child joints' origins, the path
    relative to the overlay; import-urdf writes it relative to the robot file."""
    x = np.linspace(0.0, 0.4, 9)
    n = x.size
    pos = np.column_stack([x, np.zeros(n), np.zeros(n)])
    shape = (x / 0.4) ** 2  # one bending shape along y, rotation about z
    Phi, Psi = np.zeros((n, 3, 1)), np.zeros((n, 3, 1))
    Phi[:, 1, 0], Psi[:, 2, 0] = shape, 2 * x / 0.4**2
    (tmp_path / "fe").mkdir()
    np.savez(tmp_path / "fe" / "l2.npz", positions=pos, masses=np.full(n, 1.5 / n), Phi=Phi, Psi=Psi,
             K=np.array([[800.0]]))
    ov = tmp_path / "flex.toml"
    ov.write_text('base = "fixed"\n[links.l2]\ntype = "modal"\ndata = "fe/l2.npz"\ndamping_ratio = 0.01\n')
    robot = load(arm, ov)
    kinds = {t.name: (t.body.kind, t.body.n_modes) for t in robot.description.tree}
    assert kinds["l2"] == ("modal", 1) and "l2.mode1" in robot.v_labels
    assert any("the modal body from 'fe/l2.npz' replaces the URDF inertial (1.5 kg)" in m for m in robot.description.notes)
    out = tmp_path / "out" / "robot.toml"
    assert cli(["import-urdf", str(arm), "--overlay", str(ov), "-o", str(out)]) == 0
    capsys.readouterr()
    assert 'data = "../fe/l2.npz"' in out.read_text()
    _same_robot(flexspace.load_robot(out), robot)


# ---------------------------------------------------------------------------- property-based
def test_malformed_overlays_are_rejected_clearly_or_build_a_finite_model():
    """Issue 17's property on the overlay (Hypothesis, the profile of tests/test_bad_input.py): every
    value or table of the shipped Panda overlay replaced by a hostile one (NaN, inf, 1e309, negatives,
    wrong types, empty tables) or deleted gives a one-line ModelError naming the overlay or the URDF and
    the rule, or a robot with a finite model whose forward dynamics are finite."""
    from hypothesis import given, settings
    from hypothesis import strategies as st
    from test_bad_input import DELETE, HOSTILE, PROFILE, leaves, model_is_finite, mutate

    from flexspace.errors import ModelError, NumericalError

    base = tomllib.loads(EXAMPLE.read_text())

    @settings(**{**PROFILE, "max_examples": 40})
    @given(data=st.data())
    def check(data):
        path = data.draw(st.sampled_from(leaves(base)), label="key")
        value = data.draw(st.sampled_from(HOSTILE + [DELETE]), label="value")
        bad = mutate(base, path, value)
        try:
            robot = load(PANDA, bad)
        except ModelError as err:
            line = str(err).splitlines()[0]
            assert line.startswith(("<overlay>", str(PANDA))), line
            assert len(line) > 20 and "Traceback" not in str(err)
            return
        model_is_finite(robot)
        try:
            vdot = robot.forward_dynamics(robot.neutral(), np.zeros(robot.nv))
        except NumericalError:
            return
        assert np.all(np.isfinite(vdot))

    check()
