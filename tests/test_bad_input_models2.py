"""Issue 17, robot-description inputs (a second, independently designed robot): each bad input gives one
line naming the file, the key and the rule. A fixed-base planar arm (hub, a beam, a rigid link, a tool),
a modal tool from FE-like data, a three-link URDF arm with overlays."""

from __future__ import annotations

import copy

import numpy as np
import pytest

import flexspace
from flexspace.errors import ModelError

ROBOT = {
    "name": "planar3", "gravity": [0.0, -9.81, 0.0],
    "bodies": [
        {"name": "hub", "type": "rigid", "mass": 2.0, "inertia": [0.01, 0.01, 0.01]},
        {"name": "link1", "type": "beam", "length": 1.0, "rhoA": 2.0, "EIy": 500.0, "EIz": 500.0, "damping_ratio": 0.01},
        {"name": "link2", "type": "rigid", "mass": 1.0, "com": [0.25, 0.0, 0.0], "inertia": [0.001, 0.02, 0.02]},
        {"name": "tool", "type": "rigid", "mass": 0.2, "com": [0.05, 0.0, 0.0], "inertia": [1e-4, 1e-4, 1e-4]},
    ],
    "joints": [
        {"name": "j0", "type": "revolute", "child": "hub", "axis": [0.0, 0.0, 1.0]},
        {"name": "j1", "type": "revolute", "parent": "hub", "child": "link1", "at": [0.1, 0.0, 0.0],
         "axis": [0.0, 0.0, 1.0], "flexible": True, "stiffness": 800.0, "damping": 1.0,
         "rotor": {"mass": 0.5, "axial_inertia": 0.02, "transverse_inertia": 0.001},
         "friction": {"mu": 0.1, "friction_arm": 0.01, "pin_radius": 0.01, "bending_arm": 0.03}},
        {"name": "j2", "type": "revolute", "parent": "link1", "child": "link2", "at": "tip", "axis": [0.0, 0.0, 1.0]},
        {"name": "j3", "type": "fixed", "parent": "link2", "child": "tool", "at": [0.5, 0.0, 0.0]},
    ],
    "loads": [{"body": "tool", "force": [0.0, -1.0, 0.0]}],
}


def robot(**edits):
    """ROBOT with edits {"bodies[1].rhoIz": value, "name": value, ...}; a value None deletes the key."""
    d = copy.deepcopy(ROBOT)
    for path, value in edits.items():
        node, parts = d, path.replace("]", "").replace("[", ".").split(".")
        for p in parts[:-1]:
            node = node[int(p)] if p.isdigit() else node[p]
        last = int(parts[-1]) if parts[-1].isdigit() else parts[-1]
        if value is None:
            node.pop(last)
        else:
            node[last] = value
    return d


def test_the_robot_is_valid():
    r = flexspace.robot_from_dict(ROBOT, "arm.toml")
    assert r.nv == 10


BAD = [
    # the robot's name names it in info, exports and results
    ({"name": ""}, "arm.toml: name: robot name '' is empty"),
    ({"name": "   "}, "arm.toml: name: robot name '   ' is empty"),
    # gravity in other units
    ({"gravity": [0.0, 0.0, -9810.0]}, "arm.toml: gravity: |gravity| = 9810 m/s^2 is beyond 1000 m/s^2"),
    # positions and lengths beyond 100 km: a unit error, named (not a singular mass matrix)
    ({"bodies[2].com": [1e6, 0.0, 0.0]}, "arm.toml: bodies[2].com: mass centre coordinate 1e+06 m is beyond 100000 m"),
    ({"bodies[1].length": 1e7}, "arm.toml: bodies[1].length: 1e+07 m is beyond 100000 m"),
    ({"joints[3].at": [2e5, 0.0, 0.0]}, "arm.toml: joints[3].at: point coordinate 200000 m is beyond 100000 m"),
    ({"loads[0].at": [0.0, -3e5, 0.0]}, "arm.toml: loads[0].at: point coordinate -300000 m is beyond 100000 m"),
    # a beam section wider than the beam is long (rhoI is rho*I of the section)
    ({"bodies[1].rhoIz": 1e3}, "arm.toml: bodies[1].rhoIz: rhoIz = 1000 kg m gives a section radius of gyration"),
    ({"bodies[1].rhoIy": 2.5}, "arm.toml: bodies[1].rhoIy: rhoIy = 2.5 kg m gives a section radius of gyration"),
    # friction coefficients that are no friction coefficient; a mu that would lose silently
    ({"joints[1].friction.mu": 1e6}, "arm.toml: joints[1].friction.mu: mu = 1e+06 is no friction coefficient"),
    ({"joints[1].friction.mu_static": 50.0}, "arm.toml: joints[1].friction.mu_static: mu_static = 50 is no friction"),
    ({"joints[1].friction.mu_static": 0.05},
     "arm.toml: joints[1].friction: mu = 0.1 is the dynamic coefficient here (mu_dynamic is not given) and must not "
     "exceed mu_static (0.05)"),
    ({"joints[1].friction.mu_dynamic": 0.2},
     "arm.toml: joints[1].friction: mu = 0.1 is the static coefficient here (mu_static is not given) and must not be "
     "below mu_dynamic (0.2)"),
    # NumPy booleans are not numbers; huge integers are named, not an OverflowError
    ({"bodies[2].mass": np.True_}, "arm.toml: bodies[2].mass: expected a number, got a boolean"),
    ({"bodies[2].mass": 10 ** 400}, "arm.toml: bodies[2].mass: a number of 401 digits is beyond the magnitude"),
    ({"gravity": [0.0, np.float64(2e15), 0.0]}, "arm.toml: gravity: 2e+15 is beyond the magnitude"),
]


@pytest.mark.parametrize("edits, message", BAD, ids=[m.split(": ")[1] + f"-{k}" for k, (_, m) in enumerate(BAD)])
def test_bad_robot_values(edits, message):
    with pytest.raises(ModelError) as e:
        flexspace.robot_from_dict(robot(**edits), "arm.toml")
    assert message in str(e.value)
    assert "\n" not in str(e.value)


def test_mu_below_mu_static_and_mu_with_both_still_load():
    """The valid uses stay as they were: mu with a larger mu_static is the dynamic coefficient; mu with both
    given is the default an override replaces (the paper preset with mu_static/mu_dynamic overrides)."""
    r = flexspace.robot_from_dict(robot(**{"joints[1].friction.mu_static": 0.12}), "arm.toml")
    f = r.description.spec.joints[1].friction
    assert f.static_dynamic() == (0.12, 0.1)
    r = flexspace.robot_from_dict(robot(**{"joints[1].friction.mu_static": 0.3, "joints[1].friction.mu_dynamic": 0.2}))
    assert r.description.spec.joints[1].friction.static_dynamic() == (0.3, 0.2)
    r = flexspace.robot_from_dict(robot(**{"joints[1].friction.mu": 10.0}))  # the bound itself
    assert r.description.spec.joints[1].friction.mu == 10.0


def test_a_key_that_is_not_text():
    d = robot()
    d[1] = 2
    with pytest.raises(ModelError, match=r"^arm.toml: \(top level\): key 1 \(int\) is not text"):
        flexspace.robot_from_dict(d, "arm.toml")


def test_an_overlay_given_as_a_robot(tmp_path):
    p = tmp_path / "flex.toml"
    p.write_text('base = "fixed"\n[links.l1]\ntype = "beam"\nEI = 100.0\nrhoA = 1.0\n')
    with pytest.raises(ModelError, match=r"flex.toml: \(top level\): a URDF overlay .*not a robot file"):
        flexspace.load_robot(p)
    # a robot file with a stray overlay key is a robot file with an unknown key
    with pytest.raises(ModelError, match=r"arm.toml: base: Extra inputs are not permitted"):
        flexspace.robot_from_dict({**ROBOT, "base": "fixed"}, "arm.toml")


# ---------------------------------------------------------------------------- modal bodies
def modal_arrays(n=4, s=2):
    pos = np.zeros((n, 3))
    pos[:, 0] = np.linspace(0, 0.6, n)
    Phi, Psi = np.zeros((n, 3, s)), np.zeros((n, 3, s))
    for k in range(s):
        Phi[:, 1, k] = (pos[:, 0] / 0.6) ** (k + 2)
        Psi[:, 2, k] = (k + 2) * (pos[:, 0] / 0.6) ** (k + 1) / 0.6
    return dict(positions=pos, masses=np.full(n, 0.3), Phi=Phi, Psi=Psi, K=np.diag([100.0, 400.0]),
                node_names=np.array([f"n{k}" for k in range(n)]))


def modal_robot(npz, **body):
    return robot(**{"bodies[3]": {"name": "tool", "type": "modal", "data": npz, **body}, "loads[0].at": "n3"})


def test_the_modal_robot_is_valid(tmp_path):
    np.savez(tmp_path / "tool.npz", **modal_arrays())
    assert flexspace.robot_from_dict(modal_robot("tool.npz"), "arm.toml", tmp_path).nv == 12


MODAL_BAD = [
    (dict(positions=modal_arrays()["positions"] * 1e6),
     "array 'positions' has a node 600000 m from the body's origin, beyond 100000 m"),
    (dict(node_names=np.array(["a b", "c", "d", "n3"])), "'node_names' has 'a b': ' ' cannot be in a node name"),
    (dict(node_names=np.array(["a:b", "c", "d", "n3"])), "'node_names' has 'a:b': ':' cannot be in a node name"),
    (dict(node_names=np.array(["1,2", "c", "d", "n3"])), "'node_names' has '1,2': ',' cannot be in a node name"),
    (dict(node_names=np.array(["a", 1, None, "n3"], dtype=object)),
     "array 'node_names' of '{path}' is an array of Python objects (pickled)"),
]


@pytest.mark.parametrize("change, message", MODAL_BAD)
def test_bad_modal_data(tmp_path, change, message):
    path = tmp_path / "tool.npz"
    np.savez(path, **{**modal_arrays(), **change})
    with pytest.raises(ModelError) as e:
        flexspace.robot_from_dict(modal_robot("tool.npz"), "arm.toml", tmp_path)
    assert str(e.value).startswith("arm.toml: bodies[3] ('tool').data: ")
    assert message.format(path=path) in str(e.value)


# ---------------------------------------------------------------------------- URDF and overlays
URDF = """<?xml version="1.0"?>
<robot name="arm3">
  <link name="base"><inertial><mass value="5"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l1"><inertial><origin xyz="0.25 0 0"/><mass value="1"/><inertia ixx="0.001" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.2 0 0"/><mass value="0.8"/><inertia ixx="0.001" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="q1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/></joint>
  <joint name="q2" type="continuous"><parent link="l1"/><child link="l2"/><origin xyz="0.5 0 0"/><axis xyz="0 0 1"/></joint>
</robot>
"""


@pytest.fixture
def urdf(tmp_path):
    p = tmp_path / "arm.urdf"
    p.write_text(URDF)
    return p


def test_the_urdf_is_valid(urdf):
    assert flexspace.load_robot(urdf, overlay={"base": "fixed"}).nv == 2


@pytest.mark.parametrize("attr", ["ixx", "iyy", "izz"])
def test_urdf_missing_principal_moment(tmp_path, attr):
    """yourdfpy reads a missing moment as 1 kg m^2; with iyy = izz = 0.8 that passes every inertia check."""
    p = tmp_path / "arm.urdf"
    text = URDF.replace('ixx="0.001" iyy="0.02" izz="0.02"', 'ixx="0.8" iyy="0.8" izz="0.8"')
    p.write_text(text.replace(f'{attr}="0.8" ', "", 1))
    with pytest.raises(ModelError, match=rf"arm.urdf: link 'l1' <inertial> <inertia>: the attribute '{attr}' is "
                                         r"missing \(URDF requires ixx, iyy, izz"):
        flexspace.load_robot(p)


def test_overlay_of_a_wrong_type(urdf):
    for bad in (5, ["base"]):
        with pytest.raises(ModelError, match=r"^overlay: an overlay file path \(str or Path\), a dict or None, not"):
            flexspace.load_robot(urdf, overlay=bad)


def test_overlay_empty_name(urdf):
    with pytest.raises(ModelError, match=r"<overlay>: name: robot name '' is empty"):
        flexspace.load_robot(urdf, overlay={"name": ""})


def test_overlay_modal_data_is_named_by_the_overlay_key(urdf, tmp_path):
    (tmp_path / "l1.npz").write_text("not an npz")
    ov = tmp_path / "flex.toml"
    ov.write_text('[links.l1]\ntype = "modal"\ndata = "l1.npz"\n')
    with pytest.raises(ModelError) as e:
        flexspace.load_robot(urdf, overlay=ov)
    assert str(e.value).startswith(f"{ov}: links.l1.data: '{tmp_path / 'l1.npz'}' is not an .npz file")
    arrays = modal_arrays()
    arrays["node_names"] = np.array(["a:b", "c", "d", "e"])
    np.savez(tmp_path / "l1b.npz", **arrays)
    ov.write_text('[links.l1]\ntype = "modal"\ndata = "l1b.npz"\n')
    with pytest.raises(ModelError, match=rf"^{ov}: links.l1.data: 'node_names' has 'a:b'"):
        flexspace.load_robot(urdf, overlay=ov)


def test_overlay_beam_section(urdf, tmp_path):
    ov = tmp_path / "flex.toml"
    ov.write_text('[links.l1]\ntype = "beam"\nEI = 100.0\nmass = 0.5\ninertia = "replace"\nrhoIy = 1e3\n')
    with pytest.raises(ModelError, match=rf"{ov}: links.l1.*rhoIy = 1000 kg m gives a section radius of gyration"):
        flexspace.load_robot(urdf, overlay=ov)


# ---------------------------------------------------------------------------- check --convergence
def test_convergence_needs_a_beam_with_modes():
    from flexspace.analysis.convergence import mode_convergence

    d = robot(**{"bodies[1]": {"name": "link1", "type": "rigid", "mass": 1.0, "com": [0.5, 0.0, 0.0],
                               "inertia": [0.001, 0.1, 0.1]}, "joints[2].at": [1.0, 0.0, 0.0]})
    with pytest.raises(ModelError, match=r"^arm.toml: the mode convergence study varies the mode counts of beams, "
                                         r"and the robot has no beam with modes"):
        mode_convergence(d, (1, 2), t_end=0.01, source="arm.toml", dt=1e-3)


def test_convergence_reads_modal_data_beside_the_robot_file(tmp_path):
    """A modal body's data file is relative to the robot file, in the study as when the file loads."""
    from flexspace.analysis.convergence import mode_convergence

    np.savez(tmp_path / "tool.npz", **modal_arrays())
    p = tmp_path / "arm.toml"
    p.write_text("")  # the study takes the dict; the source names the file
    study = mode_convergence(modal_robot("tool.npz"), (1, 2), t_end=0.002, source=str(p), dt=1e-4,
                             friction="off")
    assert study.counts == [1, 2] and not study.failed


def test_a_load_on_a_merged_rotor_names_the_body_it_is_merged_into():
    # j2 is a rigid revolute at the tip of a rigid link: its rotor is merged into link2 (no body of its own)
    d = robot(**{"joints[3].at": [0.5, 0.0, 0.0], "loads[0].body": "j3.rotor"})
    d["joints"][2]["parent"], d["joints"][2]["at"] = "hub", [0.2, 0.0, 0.0]
    d["joints"][2]["rotor"] = {"mass": 0.1, "axial_inertia": 0.001, "transverse_inertia": 0.0005}
    d["loads"][0]["body"] = "j2.rotor"
    with pytest.raises(ModelError) as err:
        flexspace.robot_from_dict(d, "arm.toml")
    assert str(err.value) == ("arm.toml: loads[0].body: the rotor of joint 'j2' is merged into the body 'link2' it "
                              "drives (a rigid revolute with a rotor, no joint flexibility between them); put the "
                              "load on 'link2'")
    d["loads"][0]["body"] = "nope"
    with pytest.raises(ModelError, match=r"arm.toml: loads\[0\].body: unknown body 'nope' \(bodies: hub, "):
        flexspace.robot_from_dict(d, "arm.toml")


@pytest.mark.parametrize("text, message", [
    ('\ufeffname = "x"\n', None),  # a byte-order mark (Windows editors) is read past
    ("a = " + "[" * 3000 + "]" * 3000 + "\n", "arrays or tables nested too deeply to read"),
])
def test_read_toml_byte_order_mark_and_deep_nesting(tmp_path, text, message):
    from flexspace.model import read_toml

    p = tmp_path / "r.toml"
    p.write_text(text, encoding="utf-8")
    if message is None:
        assert read_toml(p)[0] == {"name": "x"}
    else:
        with pytest.raises(ModelError, match=f"r.toml: {message}"):
            read_toml(p)


def test_a_load_on_the_rotor_of_a_joint_without_one_is_an_unknown_body():
    with pytest.raises(ModelError, match=r"arm.toml: loads\[0\].body: unknown body 'j2.rotor' \(bodies: "):
        flexspace.robot_from_dict(robot(**{"loads[0].body": "j2.rotor"}), "arm.toml")


ARM_URDF = """<robot name="arm">
  <link name="base"><inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l1"><inertial><origin xyz="0.5 0 0"/><mass value="1"/><inertia ixx="0.01" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/></joint>
</robot>
"""


def _cli(args, capsys):
    from flexspace.app.cli import main

    code = main([str(a) for a in args])
    err = capsys.readouterr().err.strip()
    return code, err


def test_cli_check_urdf_refuses_convergence_and_a_urdf_as_overlay(tmp_path, capsys):
    arm = tmp_path / "arm.urdf"
    arm.write_text(ARM_URDF)
    code, err = _cli(["check", arm, "--convergence"], capsys)
    assert code == 2 and err == (f"flexspace: error: {arm}: --convergence is for flexspace robot files; write this URDF "
                                 f"robot's file first (flexspace import-urdf {arm} -o robot.toml) and check that")
    code, err = _cli(["check", arm, "--overlay", arm], capsys)
    assert code == 2 and err.startswith(f"flexspace: error: {arm}: a URDF file, not an overlay") and "\n" not in err


def test_cli_check_robot_file_with_a_stray_overlay_key_names_the_key(tmp_path, capsys):
    import tomllib

    from flexspace.model import preset_path

    text = preset_path("paper").read_text()
    for key, line in (("base", 'base = "fixed"\n'), ("lock", 'lock = ["joint1"]\n')):
        f = tmp_path / f"{key}.toml"
        f.write_text(line + text)
        assert key in tomllib.loads(f.read_text())
        code, err = _cli(["check", f], capsys)
        assert code == 2 and err == f"flexspace: error: {f}: {key}: Extra inputs are not permitted", err


def test_a_missing_table_kind_names_the_type_key():
    d = robot()
    del d["bodies"][1]["type"]
    with pytest.raises(ModelError) as err:
        flexspace.robot_from_dict(d, "arm.toml")
    assert str(err.value) == ("arm.toml: bodies[1].type: missing: every table here says its kind ('rigid', "
                              "'massless', 'beam' or 'modal')")
    d = robot(**{"joints[1].type": "prismatic"})
    with pytest.raises(ModelError) as err:
        flexspace.robot_from_dict(d, "arm.toml")
    assert str(err.value) == ("arm.toml: joints[1].type: must be one of 'free', 'fixed', 'revolute', 'cardan', "
                              "not 'prismatic'")


def test_read_toml_refuses_pipes_and_names_result_files(tmp_path):
    import os

    from flexspace.model import read_toml

    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    with pytest.raises(ModelError, match=r"pipe.toml: not a regular file \(a pipe, socket or device\)"):
        read_toml(fifo)  # (it used to block, waiting for a writer)
    nc = tmp_path / "run.nc"
    nc.write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(range(128, 256)))
    with pytest.raises(ModelError, match=r"run.nc: a NetCDF file \(a flexspace result\?\), not a TOML file"):
        read_toml(nc)


def test_cli_export_keeps_a_file_it_did_not_write_unless_overwrite(tmp_path, capsys):
    target = tmp_path / "mine.urdf"
    target.write_text(ARM_URDF)
    code, err = _cli(["export", "paper", "-o", target], capsys)
    assert code == 2 and "\n" not in err and target.read_text() == ARM_URDF
    code, err = _cli(["export", "paper", "-o", target, "--overwrite"], capsys)
    assert code == 0 and target.read_text() != ARM_URDF and "<robot" in target.read_text()


@pytest.mark.parametrize("name, message", [
    ("a\0b.csv", "cannot write there: a path cannot hold a NUL character"),
    ("x" * 300 + ".csv", "cannot write: File name too long"),
    ("y" * 300 + "/r.csv", "cannot write: File name too long"),
])
def test_atomic_writes_refuse_impossible_names_with_an_output_error(tmp_path, name, message):
    from flexspace.errors import OutputError
    from flexspace.io.atomic import atomic_write

    with pytest.raises(OutputError, match=message):
        with atomic_write(str(tmp_path) + "/" + name) as f:
            f.write("x")


def test_read_toml_names_a_csv_given_where_a_toml_file_goes(tmp_path):
    from flexspace.model import read_toml

    f = tmp_path / "torques.csv"
    f.write_text("t,joint1\n0,1\n")
    with pytest.raises(ModelError, match=r"torques.csv: a CSV file \(a table or a record\), not a TOML file"):
        read_toml(f)
