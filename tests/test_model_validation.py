"""Bad robot descriptions give one clear error naming the file, the key and the rule."""

import copy

import numpy as np
import pytest

import flexspace
from flexspace import ModelError


def base_robot():
    return {
        "name": "t",
        "bodies": [
            {"name": "base", "type": "rigid", "mass": 100.0, "inertia": [10.0, 10.0, 10.0]},
            {"name": "arm", "type": "rigid", "mass": 2.0, "com": [0.5, 0, 0], "inertia": [0.01, 0.2, 0.2]},
            {"name": "beam", "type": "beam", "length": 1.0, "rhoA": 2.0, "EIy": 100.0, "EIz": 100.0,
             "basis": "cantilever"},
        ],
        "joints": [
            {"name": "base", "type": "free", "child": "base"},
            {"name": "j1", "type": "revolute", "parent": "base", "child": "arm", "at": [1, 0, 0], "axis": [0, 0, 1],
             "flexible": True, "stiffness": 100.0, "damping": 1.0,
             "rotor": {"mass": 1.0, "axial_inertia": 0.5, "transverse_inertia": 0.01}},
            {"name": "j2", "type": "revolute", "parent": "arm", "child": "beam", "at": [1, 0, 0], "axis": [0, 1, 0]},
        ],
    }


def test_base_robot_is_valid():
    r = flexspace.robot_from_dict(base_robot())
    assert r.nv == 6 + 2 + 1 + 2


def _error(mutate, source="robot.toml"):
    d = copy.deepcopy(base_robot())
    mutate(d)
    with pytest.raises(ModelError) as e:
        flexspace.robot_from_dict(d, source)
    return str(e.value)


@pytest.mark.parametrize("mutate,key,rule", [
    (lambda d: d["bodies"][1].update(mass=-1.0), "bodies[1].mass", "greater than 0"),
    (lambda d: d["bodies"][1].update(mass=0.0), "bodies[1].mass", "greater than 0"),
    (lambda d: d["bodies"][1].update(inertia=[1.0, -1.0, 1.0]), "bodies[1].inertia", "positive definite"),
    (lambda d: d["bodies"][1].update(inertia=[1.0, 0.1, 0.1]), "bodies[1].inertia", "triangle inequality"),
    (lambda d: d["bodies"][1].update(inertia=[[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]), "bodies[1].inertia", "symmetric"),
    (lambda d: d["bodies"][2].update(rhoA=0.0), "bodies[2].rhoA", "greater than 0"),
    (lambda d: d["bodies"][2].update(modes_y=50), "bodies[2]", "at most 20"),
    (lambda d: d["bodies"][2].update(damping_ratio=1.5), "bodies[2]", "damping_ratio"),
    (lambda d: d["bodies"][2].update(EIy=-5.0), "bodies[2].EIy", "greater than 0"),
    (lambda d: d["joints"][1].update(axis=[0, 0, 0]), "joints[1].axis", "zero length"),
    (lambda d: d["joints"][1].update(stiffness=0.0), "joints[1]", "stiffness k > 0"),
    (lambda d: d["joints"][1].update(stiffness=-3.0), "joints[1]", "stiffness k > 0"),
    (lambda d: d["joints"][1].pop("rotor"), "joints[1]", "needs a rotor"),
    (lambda d: d["joints"][2].update(parent="nobody"), "joints[2] ('j2').parent", "unknown body 'nobody'"),
    (lambda d: d["joints"][2].update(child="ghost"), "joints[2] ('j2').child", "unknown body 'ghost'"),
    (lambda d: d["joints"][1].update(typo=1), "joints[1].typo", "Extra inputs are not permitted"),
    (lambda d: d["bodies"][0].update(mass="heavy"), "bodies[0].mass", "valid number"),
    (lambda d: d["bodies"].append(dict(d["bodies"][1])), "bodies[3].name", "used twice"),
    (lambda d: d["joints"].pop(2), "body 'beam'", "no inboard joint"),
    (lambda d: d["joints"][0].update(parent="arm"), "joints[0] ('base').parent", "free joint"),
])
def test_bad_input_names_file_key_and_rule(mutate, key, rule):
    msg = _error(mutate)
    assert msg.startswith("robot.toml: "), msg
    assert key in msg, msg
    assert rule in msg, msg
    assert "\n" not in msg.strip() or msg.count("robot.toml") == msg.count("\n") + 1


def test_point_not_on_beam():
    d = base_robot()
    d["bodies"].append({"name": "tipmass", "type": "rigid", "mass": 1.0, "inertia": [0.1, 0.1, 0.1]})
    d["joints"].append({"name": "j3", "type": "fixed", "parent": "beam", "child": "tipmass", "at": [0.5, 0.1, 0.0]})
    with pytest.raises(ModelError, match=r"joints\[3\] \('j3'\)\.at: point .* is not on the neutral axis of beam 'beam'"):
        flexspace.robot_from_dict(d, "robot.toml")


def test_cycle_is_reported():
    d = base_robot()
    d["joints"][0] = {"name": "j0", "type": "revolute", "parent": "beam", "child": "base", "axis": [0, 0, 1]}
    with pytest.raises(ModelError, match="cycle: .*->"):
        flexspace.robot_from_dict(d, "robot.toml")


def test_two_inboard_joints_is_not_a_tree():
    d = base_robot()
    d["joints"].append({"name": "j9", "type": "revolute", "parent": "base", "child": "beam", "axis": [0, 0, 1]})
    with pytest.raises(ModelError, match=r"joints\[3\] \('j9'\)\.child: body 'beam' already has an inboard joint"):
        flexspace.robot_from_dict(d, "robot.toml")


def test_cardan_axes_must_be_perpendicular():
    d = base_robot()
    d["joints"][2] = {"name": "u", "type": "cardan", "parent": "arm", "child": "beam", "at": [1, 0, 0],
                      "axes": [{"name": "ua", "axis": [0, 0, 1]}, {"name": "ub", "axis": [0, 0.1, 1]}]}
    with pytest.raises(ModelError, match="perpendicular"):
        flexspace.robot_from_dict(d, "robot.toml")


def test_file_errors(tmp_path):
    with pytest.raises(ModelError, match="missing.toml: file not found"):
        flexspace.load_robot(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[[bodies]\nname = 1\n")
    with pytest.raises(ModelError, match="bad.toml: TOML syntax error"):
        flexspace.load_robot(bad)
    neg = tmp_path / "neg.toml"
    neg.write_text('[[bodies]]\nname = "b"\ntype = "rigid"\nmass = -2.0\ninertia = [1, 1, 1]\n'
                   '[[joints]]\nname = "f"\ntype = "free"\nchild = "b"\n')
    with pytest.raises(ModelError, match=r"neg.toml: bodies\[0\]\.mass: Input should be greater than 0"):
        flexspace.load_robot(neg)


def test_unknown_preset():
    with pytest.raises(ModelError, match="unknown preset 'nope' .*paper"):
        flexspace.preset("nope")


def test_modal_body_from_nodal_data(tmp_path):
    """A flexible body from FE-style nodal data gives the same model as the built-in beam."""
    from flexspace.model.beam import beam_nodes

    m, pos, J, Phi, Psi, K, labels, _ = beam_nodes(1.0, 2.0, 100.0, 100.0, 0.0, 0.0, 1, 1)
    np.savez(tmp_path / "beam.npz", positions=pos, masses=m, inertias=J, Phi=Phi, Psi=Psi, K=K)
    d = base_robot()
    d["bodies"][2] = {"name": "beam", "type": "modal", "data": "beam.npz", "damping_ratio": 0.0}
    (tmp_path / "r.toml").write_text("")  # base_dir for the relative path
    r_modal = flexspace.robot_from_dict(d, "robot.toml", base_dir=tmp_path)
    linear = base_robot()
    linear["bodies"][2]["geometric_stiffening"] = False  # a modal body from nodal data has no stiffening
    r_beam = flexspace.robot_from_dict(linear, "robot.toml")
    rng = np.random.default_rng(0)
    q = r_beam.neutral()
    q[7:] = rng.normal(size=r_beam.nq - 7) * 0.1
    v = rng.normal(size=r_beam.nv)
    assert np.allclose(r_modal.forward_dynamics(q, v), r_beam.forward_dynamics(q, v), rtol=1e-12, atol=1e-12)
    d["bodies"][2]["data"] = "nothere.npz"
    with pytest.raises(ModelError, match=r"bodies\[2\] \('beam'\)\.data: file .*nothere.npz' not found"):
        flexspace.robot_from_dict(d, "robot.toml", base_dir=tmp_path)


def test_more_rules():
    d = base_robot()
    d["joints"][2] = {"name": "u", "type": "cardan", "parent": "arm", "child": "beam", "at": [1, 0, 0],
                      "axes": [{"name": "j1", "axis": [0, 0, 1]}, {"name": "ub", "axis": [0, 1, 0]}]}
    with pytest.raises(ModelError, match=r"joints\[2\]\.axes\[0\]\.name: joint name 'j1' is used twice"):
        flexspace.robot_from_dict(d, "robot.toml")
    d = base_robot()
    d["joints"][2]["damping"] = 2.0
    with pytest.raises(ModelError, match=r"joints\[2\].*damping but flexible = false"):
        flexspace.robot_from_dict(d, "robot.toml")
    d = base_robot()
    d["joints"][0]["at"] = [1.0, 0, 0]
    with pytest.raises(ModelError, match=r"joints\[0\].*free joint has no 'at'"):
        flexspace.robot_from_dict(d, "robot.toml")
    d = base_robot()
    d["bodies"].append({"name": "ghost", "type": "massless"})
    d["joints"].append({"name": "jg", "type": "revolute", "parent": "beam", "child": "ghost", "at": "tip",
                        "axis": [0, 0, 1]})
    with pytest.raises(ModelError, match="'ghost' is massless and carries nothing"):
        flexspace.robot_from_dict(d, "robot.toml")


def test_load_on_a_rotor():
    d = base_robot()
    d["loads"] = [{"body": "j1.rotor", "torque": [0, 0, 1.0]}]
    r = flexspace.robot_from_dict(d, "robot.toml")
    d["loads"] = [{"body": "nobody"}]
    with pytest.raises(ModelError, match=r"loads\[0\]\.body: unknown body 'nobody'"):
        flexspace.robot_from_dict(d, "robot.toml")
    assert r.nv == 11
