"""Issue 17, robot-description inputs (session-21 probe): each bad input gives one line naming the file, the
key and the rule. Beams whose derived data would overflow, robots with nothing to move, empty paths, a robot
file given as an overlay, friction keys that can never act, stick velocities, loads on welded bodies, robot
names that look like another, ambiguous modal points, modal damping ratios on coupled modes, URDF angles."""

from __future__ import annotations

import copy
import warnings

import numpy as np
import pytest

import flexspace
from flexspace.errors import ModelError

from test_bad_input_models2 import ROBOT, modal_arrays, modal_robot, robot  # (the second probe's arm, its editor, its modal body)


def refused(d, source="arm.toml", base_dir=None) -> str:
    """The one-line message of the ModelError that building the robot dict ``d`` raises."""
    with pytest.raises(ModelError) as e:
        flexspace.robot_from_dict(d, source, base_dir)
    msg = str(e.value)
    assert "\n" not in msg, msg
    return msg


def cli(args, capsys):
    """(exit code, stderr) of the command line; stderr is one line without a traceback."""
    from flexspace.app.cli import main

    code = main([str(a) for a in args])
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) <= 1, err
    return code, err


def toml_of(d) -> str:
    from flexspace.model.urdf import to_toml

    return to_toml(d)


def test_the_robot_is_valid():
    assert flexspace.robot_from_dict(ROBOT, "arm.toml").nv == 10


# ---------------------------------------------------------------------------- robot names (finding 8)
@pytest.mark.parametrize("name, message", [
    ("arm ", "arm.toml: name: robot name 'arm ' begins or ends with white space (it would look like 'arm' and be "
             "another name); remove it"),
    (" arm", "arm.toml: name: robot name ' arm' begins or ends with white space"),
    ("\tarm", "arm.toml: name: robot name '\\tarm' begins or ends with white space"),
    ("a\u200brm", "arm.toml: name: robot name 'a\\u200brm' holds an invisible or control character (U+200B, ZERO "
                  "WIDTH SPACE); use visible characters only"),
    ("ar\u202em", "holds an invisible or control character (U+202E, RIGHT-TO-LEFT OVERRIDE)"),
    ("a\x07rm", "holds an invisible or control character (U+0007)"),
    ("a\u00a0rm", "holds an invisible or control character (U+00A0, NO-BREAK SPACE)"),
    ("caf\u0065\u0301", "is not in Unicode's composed form (NFC; it would look like 'café' and be another name)"),
    ("", "arm.toml: name: robot name '' is empty"),
])
def test_robot_names_that_look_like_another(name, message):
    assert message in refused(robot(name=name))


def test_robot_names_that_stay_valid():
    for name in ("Franka Panda", "arm-v2.1", "UR5e:left", "café", "机械臂"):
        assert flexspace.robot_from_dict(robot(name=name), "arm.toml").description.spec.name == name


def test_a_urdf_robot_name_and_an_overlay_name(tmp_path):
    p = tmp_path / "arm.urdf"
    p.write_text(URDF.replace('<robot name="arm3">', '<robot name="arm3 ">'))
    with pytest.raises(ModelError, match=r"arm.urdf: name: robot name 'arm3 ' begins or ends with white space"):
        flexspace.load_robot(p)
    assert flexspace.load_robot(p, overlay={"name": "arm3"}).description.spec.name == "arm3"
    with pytest.raises(ModelError, match=r"<overlay>: name: robot name ' x' begins or ends with white space"):
        flexspace.load_robot(p, overlay={"name": " x"})


URDF = """<?xml version="1.0"?>
<robot name="arm3">
  <link name="base"><inertial><mass value="5"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l1"><inertial><origin xyz="0.25 0 0"/><mass value="1"/><inertia ixx="0.001" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.2 0 0"/><mass value="0.8"/><inertia ixx="0.001" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="q1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/></joint>
  <joint name="q2" type="continuous"><parent link="l1"/><child link="l2"/><origin xyz="0.5 0 0"/><axis xyz="0 0 1"/></joint>
</robot>
"""


# ---------------------------------------------------------------------------- friction keys that never act (5, 6)
NO_DRY = "has no effect: the table gives no dry friction coefficient"
ONLY_VISCOUS = "(no 'mu', 'mu_static' or 'mu_dynamic', only 'viscous')"


@pytest.mark.parametrize("table, key, why", [
    ({"mu": 0.0, "preload": 5.0}, "preload", "(mu = 0)"),
    ({"viscous": 0.1, "friction_arm": 0.02}, "friction_arm", ONLY_VISCOUS),
    ({"mu_static": 0.0, "mu_dynamic": 0.0, "pin_radius": 0.02}, "pin_radius", "(mu_static = 0, mu_dynamic = 0)"),
    ({"mu": 0.0, "friction_arm": 0.01, "pin_radius": 0.01, "bending_arm": 0.03}, "friction_arm", "(mu = 0)"),
    ({"viscous": 0.1, "bending_arm": 0.03}, "bending_arm", ONLY_VISCOUS),
    ({"viscous": 0.1, "law": "stribeck"}, "law", ONLY_VISCOUS),
    ({"viscous": 0.1, "law": "lugre"}, "law", ONLY_VISCOUS),  # (its bristle rate would divide by g = 0)
    ({"viscous": 0.1, "stick_velocity": 1e-4}, "stick_velocity", ONLY_VISCOUS),
    ({"viscous": 0.1, "stiction": False}, "stiction", ONLY_VISCOUS),
    ({"mu": 0.0, "viscous": 0.1, "use_preload": False}, "use_preload", "(mu = 0)"),
])
def test_friction_keys_without_a_dry_coefficient(table, key, why):
    msg = refused(robot(**{"joints[1].friction": table}))
    assert msg.startswith(f"arm.toml: joints[1].friction.{key}: '{key}' {NO_DRY} {why}, and the friction load and "
                          "law act only through it (T_f = -mu L - viscous omega); give 'mu' > 0 (or "
                          f"'mu_static'/'mu_dynamic'), or remove '{key}'"), msg


def test_friction_tables_without_a_dry_coefficient_that_stay_valid():
    for table in ({"viscous": 0.1}, {"viscous": 0.1, "location": "link"}, {"mu": 0.0}, {"mu": 0.0, "viscous": 0.2}):
        r = flexspace.robot_from_dict(robot(**{"joints[1].friction": table}), "arm.toml")
        assert r.description.spec.joints[1].friction.static_dynamic() == (0.0, 0.0)


def test_lugre_needs_a_dynamic_coefficient():
    msg = refused(robot(**{"joints[1].friction": {"law": "lugre", "mu_static": 0.1, "mu_dynamic": 0.0,
                                                   "friction_arm": 0.01}}))
    assert msg == ("arm.toml: joints[1].friction: law 'lugre' needs mu_dynamic > 0 (got mu_static = 0.1, mu_dynamic "
                   "= 0): its bristle rate divides by the Stribeck curve g(v), which falls to mu_dynamic as the slip "
                   "grows; give mu_dynamic > 0, or law 'stribeck'")


@pytest.mark.parametrize("value", [1e14, 0.5, 1e-13])
def test_stick_velocity_range(value):
    msg = refused(robot(**{"joints[1].friction.stick_velocity": value}))
    assert msg.startswith(f"arm.toml: joints[1].friction.stick_velocity: stick_velocity = {value:g} rad/s is outside "
                          "[1e-12, 0.1] rad/s: it is the slip rate below which a joint is held (Karnopp's band"), msg


def test_stick_velocity_at_the_ends_of_its_range_loads():
    for value in (1e-12, 0.1):
        r = flexspace.robot_from_dict(robot(**{"joints[1].friction.stick_velocity": value}), "arm.toml")
        assert r.description.spec.joints[1].friction.stick_velocity == value


@pytest.mark.parametrize("key, law", [("stiction_velocity", "tanh"), ("stribeck_velocity", "stribeck")])
def test_law_velocities_beyond_any_slip(key, law):
    msg = refused(robot(**{"joints[1].friction.law": law, f"joints[1].friction.{key}": 1e14}))
    assert msg.startswith(f"arm.toml: joints[1].friction.{key}: {key} = 1e+14 m/s is beyond 10 m/s: it is the slip "
                          "velocity on the pin surface where the law's transition lies"), msg


def test_an_override_to_mu_0_takes_the_unread_keys_out_and_a_later_one_gives_them_back():
    """A sweep's mu = 0 point (or a frictionless variant) on a file whose friction has arms: the arms are unread
    there, not refused; a variant's override after the scenario's sets mu again and gets the arms back."""
    import tomllib

    from flexspace.model import preset_path
    from flexspace.model.overrides import apply_overrides

    d = tomllib.loads(preset_path("paper").read_text())
    zero = apply_overrides(d, {"joints.*.friction.mu": 0.0}, "s.toml")
    r = flexspace.robot_from_dict(zero, "s.toml")
    assert all(f.static_dynamic() == (0.0, 0.0) for f in (t.friction for t in r.description.tree) if f is not None)
    assert "friction_arm" not in zero["joints"][2]["friction"] and d["joints"][2]["friction"]["friction_arm"] == 0.02
    back = apply_overrides(zero, {"joints.joint3.friction.mu": 0.2}, "s.toml: variants 'v'")
    assert back["joints"][2]["friction"] == {**d["joints"][2]["friction"], "mu": 0.2}
    assert "friction_arm" not in back["joints"][3]["friction"]  # still mu = 0 there
    flexspace.robot_from_dict(back, "s.toml")
    # a robot file that writes mu = 0 with its arms is refused (nothing would ever read them)
    d["joints"][2]["friction"]["mu"] = 0.0
    assert "joints[2].friction.friction_arm: 'friction_arm' has no effect" in refused(d, "paper.toml")


def test_cli_check_refuses_a_preload_without_a_coefficient(tmp_path, capsys):
    f = tmp_path / "arm.toml"
    f.write_text(toml_of(robot(**{"joints[1].friction": {"mu": 0.0, "preload": 5.0}})))
    code, err = cli(["check", f], capsys)
    assert code == 2 and err.startswith(f"flexspace: error: {f}: joints[1].friction.preload: 'preload' {NO_DRY} "
                                        "(mu = 0)"), err


def test_cli_check_a_scenario_with_mu_0_and_a_variant_that_sets_it_again(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text('name = "s"\nrobot = "paper"\nduration = 0.01\noverrides = { "joints.*.friction.mu" = 0.0 }\n'
                 '[inputs]\ntype = "none"\n[integrator]\nmethod = "rk4"\ndt = 1e-3\nsample_dt = 1e-3\n'
                 'friction = "implicit"\n[[variants]]\nname = "zero"\n[[variants]]\nname = "some"\n'
                 'overrides = { "joints.joint3.friction.mu" = 0.2 }\n')
    code, err = cli(["check", f], capsys)
    assert code == 0 and err == "", err


# ---------------------------------------------------------------------------- beams whose data overflows (1)
@pytest.mark.parametrize("length", [1e-300, 1e-100, 1e-10, 9.9e-7])
def test_a_beam_shorter_than_a_micrometre(length):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy RuntimeWarning on the way
        msg = refused(robot(**{"bodies[1].length": length}))
    assert msg == (f"arm.toml: bodies[1].length: {length:g} m is below 1e-06 m (a micrometre): no flexible link is that "
                   "short, and its modal stiffness (EI/length^3) would overflow; lengths are in m")


@pytest.mark.parametrize("edits, key", [
    ({"bodies[1].length": 1e-6}, "EIz"),
    ({"bodies[1].rhoA": 1e-300}, "EIz"),
    ({"bodies[1].EIy": 1e15, "bodies[1].modes_y": 0}, "EIy"),
])
def test_a_bending_stiffness_no_section_of_any_material_has(edits, key):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        msg = refused(robot(**edits))
    assert msg.startswith(f"arm.toml: bodies[1].{key}: {key} = "), msg
    assert (f"is the section's radius of gyration times its material's bar speed sqrt(E/rho), below 30000 m/s for every "
            "material, so the section would be wider than the beam is long") in msg


def test_a_plane_without_modes_does_not_read_its_stiffness():
    r = flexspace.robot_from_dict(robot(**{"bodies[1].EIz": 1e15, "bodies[1].modes_y": 0}), "arm.toml")
    assert r.description.bodies["link1"].mode_labels == ["mode_z1", "iface_z1", "iface_z2"]


def test_a_beam_whose_modal_stiffness_is_beyond_the_magnitude_computed():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        msg = refused(robot(**{"bodies[1].length": 1e-3, "bodies[1].modes_y": 20, "bodies[1].modes_z": 20}))
    assert msg.startswith("arm.toml: bodies[1] ('link1'): length = 0.001 m, rhoA = 2 kg/m, EIy = 500 N m^2, EIz = 500 "
                          "N m^2, modes_y = 20, modes_z = 20 give a modal stiffness K of 2.1e+18 N/m, beyond the "
                          "magnitude flexspace computes reliably (1e+15, SI units; the limit of a modal data file's "
                          "arrays): a longer or less stiff beam, or fewer modes"), msg
    # a millimetre beam with one mode per plane still loads
    assert flexspace.robot_from_dict(robot(**{"bodies[1].length": 1e-3}), "arm.toml").nv == 10


@pytest.mark.parametrize("command", ["check", "info"])
def test_cli_a_tiny_beam_is_one_line_without_warnings(tmp_path, capsys, command):
    f = tmp_path / "arm.toml"
    f.write_text(toml_of(robot(**{"bodies[1].length": 1e-300})))
    code, err = cli([command, f], capsys)
    assert code == 2 and err == (f"flexspace: error: {f}: bodies[1].length: 1e-300 m is below 1e-06 m (a micrometre): "
                                 "no flexible link is that short, and its modal stiffness (EI/length^3) would overflow; "
                                 "lengths are in m")
    with pytest.raises(ModelError, match=r"bodies\[1\].length: 1e-300 m is below 1e-06 m"):
        flexspace.load_robot(f)


def _urdf(tmp_path):
    p = tmp_path / "arm.urdf"
    p.write_text(URDF)
    return p


@pytest.mark.parametrize("table, message", [
    ('type = "beam"\nEI = 100.0\nrhoA = 1.0\nlength = 1e-300\n', "links.l1.length: 1e-300 m is below 1e-06 m"),
    ('type = "beam"\nEI = 1e15\nrhoA = 1.0\n', "links.l1.EI: EI = 1e+15 N m^2 with rhoA = 1 kg/m on a beam of length "
                                                "0.5 m: sqrt(EIz/rhoA) = 3.16e+07 m^2/s"),
    ('type = "beam"\nEIy = 100.0\nEIz = 1e15\nrhoA = 1.0\n', "links.l1.EIz: EIz = 1e+15 N m^2"),
    ('type = "beam"\nEI = 1e8\nrhoA = 1.0\nmodes = 20\ninertia = "replace"\n',
     "links.l1: length = 0.5 m, rhoA = 1 kg/m, EIy = 1e+08 N m^2, EIz = 1e+08 N m^2, modes_y = 20, modes_z = 20 "
     "give a modal stiffness K of"),
])
def test_overlay_beams_are_named_by_the_overlay_key(tmp_path, table, message):
    ov = tmp_path / "flex.toml"
    ov.write_text('base = "fixed"\n[links.l1]\n' + table)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ModelError) as e:
            flexspace.load_robot(_urdf(tmp_path), overlay=ov)
    assert str(e.value).startswith(f"{ov}: {message}"), str(e.value)


# ---------------------------------------------------------------------------- nothing that moves (2, 7)
def welded(**edits):
    """ROBOT with the hub welded to the world (j0 fixed)."""
    return robot(**{"joints[0]": {"name": "j0", "type": "fixed", "child": "hub"}, **edits})


NO_COORDINATES = ("the robot has no coordinates: every body is fixed to the world (joints[0] 'j0' type 'fixed', and "
                  "no body has modes); nothing can move: give a joint that moves (revolute, cardan, free) or a "
                  "flexible body with modes")


def test_a_robot_without_coordinates():
    one = {"name": "w", "bodies": [{"name": "hub", "type": "rigid", "mass": 1.0, "inertia": [1.0, 1.0, 1.0]}],
           "joints": [{"name": "j0", "type": "fixed", "child": "hub"}]}
    assert refused(one, "w.toml") == f"w.toml: {NO_COORDINATES}"
    two = copy.deepcopy(one)
    two["bodies"].append({"name": "b", "type": "beam", "length": 1.0, "rhoA": 1.0, "EIy": 10.0, "EIz": 10.0,
                          "modes_y": 0, "modes_z": 0})
    two["joints"].append({"name": "w", "type": "fixed", "parent": "hub", "child": "b", "at": [0.1, 0.0, 0.0]})
    assert refused(two, "w.toml") == f"w.toml: {NO_COORDINATES}"
    two["bodies"][1]["modes_z"] = 1  # a clamped beam that vibrates: coordinates of its own
    assert flexspace.robot_from_dict(two, "w.toml").nv == 3


def test_cli_check_a_robot_without_coordinates(tmp_path, capsys):
    f = tmp_path / "w.toml"
    f.write_text('name = "w"\n[[bodies]]\nname = "hub"\ntype = "rigid"\nmass = 1.0\ninertia = [1.0, 1.0, 1.0]\n'
                 '[[joints]]\nname = "j0"\ntype = "fixed"\nchild = "hub"\n')
    code, err = cli(["check", f], capsys)
    assert code == 2 and err == f"flexspace: error: {f}: {NO_COORDINATES}"


def test_loads_that_act_on_nothing():
    assert refused(welded(**{"loads[0].body": "hub"})) == (
        "arm.toml: loads[0].body: body 'hub' is fixed to the world (welded to the absolute frame, with nothing that "
        "moves or deforms between them): the load acts on nothing; put it on a body that moves, or remove it")
    # welded to a welded body: the same
    d = welded()
    d["bodies"].append({"name": "plate", "type": "rigid", "mass": 0.1, "inertia": [1e-4, 1e-4, 1e-4]})
    d["joints"].append({"name": "jp", "type": "fixed", "parent": "hub", "child": "plate", "at": [0.0, 0.1, 0.0]})
    d["loads"] = [{"body": "plate", "torque": [0.0, 0.0, 1.0]}]
    assert refused(d).startswith("arm.toml: loads[0].body: body 'plate' is fixed to the world")
    # at the clamped root of a beam welded to the world
    d = welded(**{"joints[1]": {"name": "j1", "type": "fixed", "parent": "hub", "child": "link1", "at": [0.1, 0.0, 0.0]}})
    d["loads"] = [{"body": "link1", "at": "root", "force": [0.0, 1.0, 0.0]}]
    assert refused(d) == ("arm.toml: loads[0].at: point root of body 'link1' does not move (the body is fixed to the "
                          "world and its modes are clamped there): the load acts on nothing; put it where the body "
                          "deforms, or remove it")
    # at the tip of that beam, or on the body welded at its root's joint, it acts
    d["loads"] = [{"body": "link1", "at": "tip", "force": [0.0, 1.0, 0.0]}, {"body": "tool", "force": [0.0, -1.0, 0.0]}]
    flexspace.robot_from_dict(d, "arm.toml")
    # nothing to act with
    assert refused(robot(**{"loads[0].force": [0.0, 0.0, 0.0]})) == (
        "arm.toml: loads[0]: force and torque are both zero: the load acts on nothing; give a force (N) or torque "
        "(N m), or remove the entry")


def test_loads_on_bodies_that_move_stay_valid():
    for body in ("link1", "link2", "tool", "j1.rotor"):
        flexspace.robot_from_dict(welded(**{"loads[0].body": body}), "arm.toml")
    flexspace.robot_from_dict(robot(**{"loads[0].body": "hub", "loads[0].force": None,
                                       "loads[0].torque": [0.0, 0.0, 0.5]}), "arm.toml")


def test_cli_check_a_load_on_a_welded_body(tmp_path, capsys):
    f = tmp_path / "arm.toml"
    f.write_text(toml_of(welded(**{"loads[0].body": "hub"})))
    code, err = cli(["check", f], capsys)
    assert code == 2 and err.startswith(f"flexspace: error: {f}: loads[0].body: body 'hub' is fixed to the world"), err


# ---------------------------------------------------------------------------- empty paths, robots as overlays (3, 4)
@pytest.mark.parametrize("path", ["", "   "])
def test_load_robot_an_empty_path(path):
    with pytest.raises(ModelError) as e:
        flexspace.load_robot(path)
    assert str(e.value) == (f"robot: an empty path ({path!r}); give a robot file (.toml or .urdf), or "
                            "flexspace.preset(name) for a packaged robot")


def test_load_robot_an_empty_overlay_path(tmp_path):
    arm = tmp_path / "arm.toml"
    arm.write_text(toml_of(ROBOT))
    for robot_path in (_urdf(tmp_path), arm):
        with pytest.raises(ModelError) as e:
            flexspace.load_robot(robot_path, overlay="")
        assert str(e.value) == "overlay: an empty path (''); give the overlay's TOML file, a dict, or None for no overlay"


ROBOT_AS_OVERLAY = ("a robot file (it has [[bodies]] or [[joints]]), not an overlay: an overlay makes a URDF robot's "
                    "links flexible with tables by name ([links.NAME], [joints.NAME]; docs/urdf.md); load a robot file "
                    "alone (load_robot('arm.toml'), flexspace check arm.toml)")


def test_a_robot_file_given_as_an_overlay(tmp_path):
    arm = tmp_path / "arm.toml"
    arm.write_text(toml_of(ROBOT))
    with pytest.raises(ModelError) as e:
        flexspace.load_robot(_urdf(tmp_path), overlay=arm)
    assert str(e.value) == f"{arm}: {ROBOT_AS_OVERLAY}"
    with pytest.raises(ModelError) as e:
        flexspace.load_robot(_urdf(tmp_path), overlay=ROBOT)
    assert str(e.value) == f"<overlay>: {ROBOT_AS_OVERLAY}"
    joints_only = tmp_path / "j.toml"  # [[joints]] alone (a robot file's half) is a robot file's too
    joints_only.write_text('[[joints]]\nname = "q1"\ntype = "revolute"\nchild = "l1"\naxis = [0.0, 0.0, 1.0]\n')
    with pytest.raises(ModelError, match=r"j.toml: a robot file \(it has \[\[bodies\]\] or \[\[joints\]\]\), not an "):
        flexspace.load_robot(_urdf(tmp_path), overlay=joints_only)
    sc = tmp_path / "s.toml"
    sc.write_text('name = "s"\nrobot = "paper"\nduration = 1.0\n')
    with pytest.raises(ModelError, match=r"s.toml: a scenario file, not an overlay \(docs/urdf.md"):
        flexspace.load_robot(_urdf(tmp_path), overlay=sc)


@pytest.mark.parametrize("command", [["check", "{urdf}", "--overlay", "{arm}"], ["info", "{urdf}", "--overlay", "{arm}"],
                                     ["import-urdf", "{urdf}", "--overlay", "{arm}", "-o", "{out}"]])
def test_cli_a_robot_file_given_as_an_overlay(tmp_path, capsys, command):
    arm = tmp_path / "arm.toml"
    arm.write_text(toml_of(ROBOT))
    names = dict(urdf=_urdf(tmp_path), arm=arm, out=tmp_path / "out.toml")
    code, err = cli([c.format(**names) for c in command], capsys)
    assert code == 2 and err == f"flexspace: error: {arm}: {ROBOT_AS_OVERLAY}"
    assert not (tmp_path / "out.toml").exists()


# ---------------------------------------------------------------------------- modal bodies (9, 10)
def diagonal_arrays():
    """Shapes whose modal mass is diagonal: each mode moves its own node (n1: mode1, n2: mode2)."""
    a = modal_arrays()
    Phi = np.zeros((4, 3, 2))
    Phi[1, 1, 0] = Phi[2, 1, 1] = 1.0
    return {**a, "Phi": Phi, "Psi": np.zeros((4, 3, 2))}


def test_a_point_on_two_coincident_nodes_with_different_shapes(tmp_path):
    a = modal_arrays(n=5)
    a["positions"][4] = a["positions"][3]  # a second node at the tip, its own shapes (two sides of a hinge)
    a["Phi"][4] *= 0.5
    a["node_names"] = np.array(["n0", "n1", "n2", "tipA", "tipB"])
    np.savez(tmp_path / "tool.npz", **a)
    d = modal_robot("tool.npz")
    d["loads"][0]["at"] = [0.45, 0.0, 0.0]
    assert refused(d, base_dir=tmp_path) == (
        "arm.toml: loads[0].at: point [0.45, 0.0, 0.0] matches nodes 3 ('tipA') and 4 ('tipB') of modal body 'tool', "
        "at the same position with different mode shapes; name the node instead (at = 'tipA')")
    d["loads"][0]["at"] = "tipB"  # named, it is one node
    flexspace.robot_from_dict(d, "arm.toml", tmp_path)
    # coincident nodes with the same shapes are one point: either is the same
    a["Phi"][4], a["Psi"][4] = a["Phi"][3], a["Psi"][3]
    np.savez(tmp_path / "tool.npz", **a)
    d["loads"][0]["at"] = [0.45, 0.0, 0.0]
    flexspace.robot_from_dict(d, "arm.toml", tmp_path)


def test_the_frame_origin_on_two_coincident_nodes(tmp_path):
    a = modal_arrays(n=5)
    a["positions"][4] = 0.0
    a["Phi"][4, 1, 0] = 0.1  # a node at the origin that moves, beside the clamped n0
    np.savez(tmp_path / "tool.npz", **a)
    msg = refused(modal_robot("tool.npz"), base_dir=tmp_path)
    assert msg == ("arm.toml: joints[3] ('j3'): point [0.0, 0.0, 0.0] matches nodes 0 ('n0') and 4 ('n4') of modal body "
                   "'tool', at the same position with different mode shapes; the body's inboard joint attaches at its "
                   "frame origin, so keep one node there")


def _damping_ratios(K, M, C):
    """The damping ratios -Re(lambda) / |lambda| of M x'' + C x' + K x = 0, from its first-order form."""
    n = K.shape[0]
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    lam = np.linalg.eigvals(A)
    lam = lam[lam.imag > 0]
    return -lam.real / np.abs(lam)


def test_a_damping_ratio_on_a_full_stiffness_or_mass_damps_every_mode_by_it(tmp_path):
    """damping_ratio = zeta gave C = diag(2 zeta sqrt(K_nn M_nn)) for any K and M: with a full K (or a mass
    that couples the shapes) that is not modal damping, and the modes' ratios came out other than zeta. Now
    C = M V diag(2 zeta omega) V^T M in the eigenbasis of (K, M): every mode has the ratio zeta (to 1e-12),
    checked on the damped eigenvalues of the body's own equations; diagonal data keep the diagonal C."""
    a = diagonal_arrays()
    np.savez(tmp_path / "ok.npz", **a)
    r = flexspace.robot_from_dict(modal_robot("ok.npz", damping_ratio=0.05), "arm.toml", tmp_path)
    C = r.description.bodies["tool"].C
    assert np.count_nonzero(C - np.diag(np.diag(C))) == 0 and np.all(np.diag(C) > 0)
    np.savez(tmp_path / "k.npz", **{**a, "K": np.array([[100.0, 30.0], [30.0, 400.0]])})
    for name, base in (("k.npz", tmp_path), ("tool.npz", _save(tmp_path, modal_arrays()))):
        b = flexspace.robot_from_dict(modal_robot(name, damping_ratio=0.05), "arm.toml", base).description.bodies["tool"]
        zeta = _damping_ratios(b.K, b.inv.Me, b.C)
        assert zeta.size == b.K.shape[0] and np.abs(zeta - 0.05).max() < 1e-12, zeta
        naive = np.diag(2 * 0.05 * np.sqrt(np.diag(b.K) * np.diag(b.inv.Me)))  # the formula before
        assert np.abs(_damping_ratios(b.K, b.inv.Me, naive) - 0.05).max() > 1e-3  # (it was wrong here)


def _save(tmp_path, arrays, name="tool.npz"):
    np.savez(tmp_path / name, **arrays)
    return tmp_path


def test_a_damping_ratio_on_a_mode_without_stiffness(tmp_path):
    a = diagonal_arrays()
    msg = refused(modal_robot("tool.npz", damping_ratio=0.1), base_dir=_save(tmp_path, {**a, "K": np.diag([0.0, 400.0])}))
    assert msg == ("arm.toml: bodies[3] ('tool').damping_ratio: damping_ratio = 0.1 gives the shape mode1 no damping: it "
                   "has no stiffness (K[0, 0] = 0), so no frequency, and C = 2 zeta omega m = 0 there; give a damping "
                   "matrix 'C' in the data file instead (docs/flexible-links.md)")
    flexspace.robot_from_dict(modal_robot("tool.npz"), "arm.toml", tmp_path)  # undamped, it is a rigid mode


def test_a_damping_ratio_on_cantilever_modes_with_rotary_inertia():
    """Rotary inertia couples the cantilever modes' masses (1e-3 here): damping_ratio damps the modes of
    (K, M) by zeta exactly, as the interface basis (diagonal) does."""
    d = robot(**{"bodies[1].basis": "cantilever", "bodies[1].rhoIz": 1e-3, "bodies[1].modes_y": 2})
    b = flexspace.robot_from_dict(d, "arm.toml").description.bodies["link1"]
    zeta = _damping_ratios(b.K, b.inv.Me, b.C)
    assert np.abs(zeta - 0.01).max() < 1e-12, zeta


def test_overlay_modal_damping_ratio_is_named_by_the_overlay_key(tmp_path):
    a = modal_arrays()
    K = np.diag(np.r_[0.0, np.diag(a["K"])[1:]])  # a shape without stiffness: damping_ratio cannot damp it
    _save(tmp_path, {**a, "K": K, "node_names": np.array(["a", "b", "c", "d"])}, "l1.npz")
    ov = tmp_path / "flex.toml"
    ov.write_text('[links.l1]\ntype = "modal"\ndata = "l1.npz"\ndamping_ratio = 0.02\n')
    with pytest.raises(ModelError) as e:
        flexspace.load_robot(_urdf(tmp_path), overlay=ov)
    assert str(e.value).startswith(f"{ov}: links.l1.damping_ratio: damping_ratio = 0.02 gives the shape mode1 no "
                                   "damping"), str(e.value)


# ---------------------------------------------------------------------------- URDF angles (11)
@pytest.mark.parametrize("rpy, where, big", [
    ("1e10 0 0", "joint 'q2' <origin rpy='1e10 0 0'>", "1e+10"),
    ("70 0 0", "joint 'q2' <origin rpy='70 0 0'>", "70"),
    ("0 0 -63", "joint 'q2' <origin rpy='0 0 -63'>", "-63"),
])
def test_urdf_rpy_beyond_ten_turns(tmp_path, rpy, where, big):
    p = tmp_path / "arm.urdf"
    p.write_text(URDF.replace('<origin xyz="0.5 0 0"/>', f'<origin xyz="0.5 0 0" rpy="{rpy}"/>'))
    with pytest.raises(ModelError) as e:
        flexspace.load_robot(p)
    assert str(e.value) == (f"{p}: {where}: {big} rad is beyond ten turns (62.83 rad = 3600 deg, the limit of angles in "
                            "robot files): URDF angles are in radians (a typo, or degrees?)")


def test_urdf_rpy_in_an_inertial_and_within_ten_turns(tmp_path):
    p = tmp_path / "arm.urdf"
    p.write_text(URDF.replace('<origin xyz="0.25 0 0"/>', '<origin xyz="0.25 0 0" rpy="0 1e3 0"/>'))
    with pytest.raises(ModelError, match=r"link 'l1' <inertial> <origin rpy='0 1e3 0'>: 1000 rad is beyond ten turns"):
        flexspace.load_robot(p)
    p.write_text(URDF.replace('<origin xyz="0.5 0 0"/>', '<origin xyz="0.5 0 0" rpy="62.8 -3.14159 1.5708"/>'))
    assert flexspace.load_robot(p, overlay={"base": "fixed"}).nv == 2


def test_cli_import_urdf_refuses_rpy_beyond_ten_turns(tmp_path, capsys):
    p = tmp_path / "arm.urdf"
    p.write_text(URDF.replace('<origin xyz="0.5 0 0"/>', '<origin xyz="0.5 0 0" rpy="1e10 0 0"/>'))
    out = tmp_path / "robot.toml"
    code, err = cli(["import-urdf", p, "-o", out], capsys)
    assert code == 2 and err.startswith(f"flexspace: error: {p}: joint 'q2' <origin rpy='1e10 0 0'>: 1e+10 rad is "
                                        "beyond ten turns") and not out.exists(), err
