"""Bad input never gets through (issue 17), sixth probe (probe6/ holds the scripts: 2512 inputs on three robots
designed apart from the suite's): body and joint names that look like another (Unicode NFD, a leading combining
mark), a beam's damping ratio, basis or stiffening on a beam without modes, friction arms in millimetres, URDF files that are no URDF (another root element, xacro left unexpanded, an
element given twice), robots of more than a thousand bodies, arrays whose ``__array__`` raises or that are ragged,
sweep parameters that change nothing or runs without limit, a result whose coordinates are not its robot's,
``fit``'s options named as the API names them, URLs as files, and Ctrl-C pressed twice, swallowed by a callback or
met while the command line is parsed. Each case asserts that the one-line message names the file (or argument),
the key and the rule, and a few valid near-boundary inputs still compute."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import flexspace
from flexspace.errors import ModelError

from test_bad_input import small_robot, toml
from test_bad_input_probe5 import _one_line as one_line


def _one_line(call, exc=ModelError):
    return one_line(call, exc, limit=600)  # (a few of these messages quote a long cycle or path)


def branched() -> dict:
    """A free base with two branches: a Spong joint to a beam with a camera at its tip, a Cardan shoulder to a
    rigid link with a revolute wrist (probe6/robots.py)."""
    return {
        "name": "twin",
        "bodies": [
            {"name": "bus", "type": "rigid", "mass": 250.0, "inertia": [40.0, 45.0, 50.0]},
            {"name": "boom", "type": "beam", "length": 3.0, "rhoA": 1.5, "EIy": 900.0, "EIz": 1100.0,
             "damping_ratio": 0.02},
            {"name": "camera", "type": "rigid", "mass": 2.0, "com": [0.0, 0.0, 0.05], "inertia": [0.01, 0.01, 0.015]},
            {"name": "upper", "type": "rigid", "mass": 8.0, "com": [0.4, 0.0, 0.0], "inertia": [0.02, 0.5, 0.5]},
            {"name": "hand", "type": "rigid", "mass": 1.0, "com": [0.1, 0.0, 0.0], "inertia": [0.002, 0.003, 0.003]},
        ],
        "joints": [
            {"name": "float", "type": "free", "child": "bus"},
            {"name": "deploy", "type": "revolute", "parent": "bus", "child": "boom", "at": [1.0, 0.0, 0.0],
             "axis": [0.0, 0.0, 1.0], "flexible": True, "stiffness": 500.0, "damping": 1.0,
             "rotor": {"mass": 1.0, "axial_inertia": 0.4, "transverse_inertia": 0.002},
             "friction": {"mu": 0.05, "friction_arm": 0.01, "pin_radius": 0.015}},
            {"name": "mount", "type": "fixed", "parent": "boom", "child": "camera", "at": "tip"},
            {"name": "shoulder", "type": "cardan", "parent": "bus", "child": "upper", "at": [-1.0, 0.0, 0.0],
             "axes": [{"name": "yaw", "axis": [0.0, 0.0, 1.0]}, {"name": "pitch", "axis": [0.0, 1.0, 0.0]}]},
            {"name": "wrist", "type": "revolute", "parent": "upper", "child": "hand", "at": [0.8, 0.0, 0.0],
             "axis": [1.0, 0.0, 0.0]},
        ],
    }


def _edit(d, *changes):
    for f in changes:
        f(d)
    return d


# ---------------------------------------------------------------------------------------------- robot files
NAMES = [  # each was accepted: the label 'wri\u0301st.motor' looks like 'wríst' and `--at wríst=30` named no joint
    ("joint NFD", lambda d: d["joints"][4].update(name="wri\u0301st"),
     "r.toml: joints[4].name: name 'wri\u0301st' is not in Unicode's composed form (NFC"),
    ("Cardan axis NFD", lambda d: d["joints"][3]["axes"][0].update(name="cafe\u0301"),
     "r.toml: joints[3].axes[0].name: name 'cafe\u0301' is not in Unicode's composed form (NFC"),
    ("body NFD", lambda d: (d["bodies"][4].update(name="cafe\u0301"), d["joints"][4].update(child="cafe\u0301")),
     "r.toml: bodies[4].name: name 'cafe\u0301' is not in Unicode's composed form"),
    ("body a combining mark", lambda d: (d["bodies"][4].update(name="\u0301"), d["joints"][4].update(child="\u0301")),
     "r.toml: bodies[4].name: name '\u0301' begins with the combining mark U+0301 (COMBINING ACUTE ACCENT)"),
]


@pytest.mark.parametrize("edit, expected", [c[1:] for c in NAMES], ids=[c[0] for c in NAMES])
def test_names_that_look_like_another_are_refused(edit, expected):
    assert expected in _one_line(lambda: flexspace.robot_from_dict(_edit(branched(), edit), "r.toml"))


def test_composed_and_non_latin_names_stay_valid():
    d = _edit(branched(), lambda d: d["joints"][4].update(name="wr\u00edst"),
              lambda d: (d["bodies"][4].update(name="\u0440\u0443\u043a\u0430"), d["joints"][4].update(child="\u0440\u0443\u043a\u0430")))
    r = flexspace.robot_from_dict(d)
    assert "wr\u00edst" in r.v_labels


@pytest.mark.parametrize("key, value", [("damping_ratio", 0.02), ("basis", "craig-bampton"),
                                        ("geometric_stiffening", False)])
def test_a_modal_key_on_a_beam_without_modes_is_refused(key, value):
    """modes_y = modes_z = 0 makes the beam a rigid link: its damping_ratio was accepted and damped nothing (the
    basis and the stiffening act on modes too)."""
    d = _edit(branched(), lambda d: d["bodies"][1].pop("damping_ratio"),
              lambda d: d["bodies"][1].update({"modes_y": 0, "modes_z": 0, key: value}))
    assert (f"r.toml: bodies[1].{key}: {key} = {value!r} acts on the beam's modes and it has none (modes_y = modes_z = 0:"
            " a rigid link); remove it, or give the beam modes") in _one_line(lambda: flexspace.robot_from_dict(d, "r.toml"))
    d["bodies"][1].update(modes_y=1)
    assert flexspace.robot_from_dict(d).nv > 11  # one plane with modes reads it
    d["bodies"][1].update(modes_y=0)
    d["bodies"][1].pop(key)
    assert flexspace.robot_from_dict(d).nv == 11  # a rigid beam stays valid


def test_the_rigid_link_variant_of_a_robot_drops_the_modal_keys():
    """with_beam_modes(d, 0) (rigid_links) is how the demo's cross-check, the benchmarks and the tests make the links
    rigid: the paper preset writes a damping ratio, a basis and the stiffening on each beam."""
    import copy
    import tomllib

    from flexspace.model import preset_path
    from flexspace.model.overrides import rigid_links, with_beam_modes

    paper = tomllib.loads(preset_path("paper").read_text())
    by_hand = copy.deepcopy(paper)  # only the counts set to 0: every key the beam writes named in one line
    by_hand["bodies"][1].update(modes_y=0, modes_z=0)
    assert ("p.toml: bodies[1].damping_ratio: damping_ratio = 0.005, basis = 'cantilever', geometric_stiffening = False "
            "act on the beam's modes and it has none (modes_y = modes_z = 0: a rigid link); remove them, or give the beam "
            "modes") in _one_line(lambda: flexspace.robot_from_dict(by_hand, "p.toml"))
    rigid = flexspace.robot_from_dict(rigid_links(paper))
    assert not rigid.modal_v and rigid.nv == flexspace.preset("paper").nv - 4  # (2 beams, 1 + 1 modes each)
    two = with_beam_modes(paper, 2)
    assert [b["damping_ratio"] for b in two["bodies"] if b["type"] == "beam"] == [0.005, 0.005]
    assert flexspace.robot_from_dict(two).nv == flexspace.preset("paper").nv + 4
    assert paper["bodies"][1]["modes_y"] == 1  # (a copy)


def test_a_urdf_beam_without_modes_refuses_the_modal_keys_by_the_overlay(tmp_path):
    urdf = _urdf(tmp_path)
    beam = '[links.l1]\ntype = "beam"\nEI = 10.0\nrhoA = 0.1\naxis = [1.0, 0.0, 0.0]\nlength = 0.5\nmodes = 0\n'
    (tmp_path / "o.toml").write_text(beam + "damping_ratio = 0.01\n")
    assert ("o.toml: links.l1.damping_ratio: damping_ratio = 0.01 acts on the beam's modes and it has none (modes_y = modes_z = 0: a "
            "rigid link)") in _one_line(lambda: flexspace.load_robot(urdf, overlay=tmp_path / "o.toml"))
    (tmp_path / "r.toml").write_text(beam)
    assert flexspace.load_robot(urdf, overlay=tmp_path / "r.toml").nv == 6 + 1  # rigid (a free base), the defaults unwritten


@pytest.mark.parametrize("key, value", [("friction_arm", 1e6), ("pin_radius", 1e7), ("bending_arm", 1e8)])
def test_friction_arms_beyond_100_km_are_a_unit_error(key, value):
    """friction_arm = 1e6 (mm for m) was taken as a thousand kilometres: friction torques a million times too large."""
    d = small_robot()
    d["joints"][0]["friction"][key] = value
    assert (f"r.toml: joints[0].friction.{key}: {value:g} m is beyond 100000 m (100 km): lengths and positions are "
            "in m") in _one_line(lambda: flexspace.robot_from_dict(d, "r.toml"))
    d["joints"][0]["friction"][key] = 1e5  # at the limit: valid
    assert flexspace.robot_from_dict(d).nv == 9


def chain(n: int) -> dict:
    """A fixed-base chain of n rigid links (a segmented beam's size)."""
    bodies = [{"name": f"c{k}", "type": "rigid", "mass": 0.2, "com": [0.05, 0.0, 0.0], "inertia": [1e-4, 3e-4, 3e-4]}
              for k in range(n)]
    joints = [{"name": f"q{k}", "type": "revolute", "child": f"c{k}", "axis": [0.0, 0.0, 1.0],
               **({"parent": f"c{k - 1}", "at": [0.1, 0.0, 0.0]} if k else {})} for k in range(n)]
    return {"name": "chain", "bodies": bodies, "joints": joints}


def test_a_chain_of_more_than_a_thousand_bodies_builds():
    """expand_tree visited the tree recursively: a chain of 1200 bodies was a RecursionError (exit 1)."""
    r = flexspace.robot_from_dict(chain(1200))
    assert r.nv == 1200 and r.v_labels[:2] == ["q0", "q1"]
    d = chain(1200)
    d["joints"][0]["parent"] = "c1199"  # and a cycle through all of them is still named
    d["joints"][0]["at"] = [0.1, 0.0, 0.0]
    assert ("r.toml: joints form a cycle: c0 -> c1199 -> c1198 -> c1197 -> c1196 -> ... (1193 more) -> c2 -> c1 -> c0"
            in _one_line(lambda: flexspace.robot_from_dict(d, "r.toml")))


def test_the_tree_order_is_unchanged_by_the_iterative_walk():
    r = flexspace.robot_from_dict(branched())
    assert [t.name for t in r.description.tree] == ["bus", "deploy.rotor", "boom", "camera", "shoulder.cross", "upper",
                                                    "hand"]


# ---------------------------------------------------------------------------------------------- URDF
_LINK = ('<link name="{n}"><inertial><origin xyz="0.1 0 0"/><mass value="1"/>'
         '<inertia ixx="0.01" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial></link>')


def _urdf(tmp_path, body="", root="robot", head="", name="a.urdf", links=("b", "l1")):
    text = (f'<?xml version="1.0"?>\n{head}<{root} name="arm">' + "".join(_LINK.format(n=n) for n in links)
            + '<joint name="j1" type="revolute"><parent link="b"/><child link="l1"/><origin xyz="0.5 0 0"/>'
            f'<axis xyz="0 0 1"/></joint>{body}</{root.split()[0]}>')
    p = tmp_path / name
    p.write_text(text)
    return p


XACRO = 'xmlns:xacro="http://www.ros.org/wiki/xacro"'
URDFS = [  # each loaded as a robot: the xacro parts, a second <mass>, another root element were dropped
    ("a xacro macro call", dict(body='<xacro:arm prefix="l_"/>', root=f"robot {XACRO}"),
     "a.urdf: <xacro:arm>: a xacro element: this is a xacro source, not a URDF"),
    ("a xacro include", dict(body='<xacro:include filename="arm.xacro"/>', root=f"robot {XACRO}"),
     "a.urdf: <xacro:include>: a xacro element: this is a xacro source, not a URDF"),
    ("a xacro expression", dict(body='<joint name="j2" type="fixed"><parent link="l1"/><child link="l2"/>'
                                     '<origin xyz="${l} 0 0"/></joint>', links=("b", "l1", "l2")),
     "a.urdf: joint 'j2' <origin xyz='${l} 0 0'>: a xacro expression"),
    ("two masses", dict(links=("b",), body=_LINK.format(n="l1").replace('<mass value="1"/>', '<mass value="1"/><mass value="5"/>')),
     "a.urdf: link 'l1' <inertial>: <mass> is given 2 times; URDF has one"),
    ("two inertials", dict(links=("b",), body=_LINK.format(n="l1").replace("</inertial>", "</inertial><inertial><mass value='3'/></inertial>")),
     "a.urdf: link 'l1': <inertial> is given 2 times"),
    ("two origins of a joint", dict(body="", links=("b", "l1")), None),
    ("another root element", dict(root="model"), "a.urdf: the root element is <model>, not <robot>: not a URDF file"),
    ("nested thousands deep", dict(body='<link name="x">' + "<visual>" * 300 + "</visual>" * 300 + "</link>"),
     "a.urdf: "),
]


@pytest.mark.parametrize("kw, expected", [c[1:] for c in URDFS if c[2]], ids=[c[0] for c in URDFS if c[2]])
def test_urdf_files_that_are_no_urdf_are_named(tmp_path, kw, expected):
    assert expected in _one_line(lambda: flexspace.load_robot(_urdf(tmp_path, **kw)))


def test_a_joint_origin_given_twice(tmp_path):
    p = _urdf(tmp_path)
    p.write_text(p.read_text().replace('<origin xyz="0.5 0 0"/>', '<origin xyz="0.5 0 0"/><origin xyz="0.7 0 0"/>'))
    assert "a.urdf: joint 'j1': <origin> is given 2 times; URDF has one" in _one_line(lambda: flexspace.load_robot(p))


def test_urdf_files_near_the_new_rules_stay_valid(tmp_path):
    """A xacro namespace declared but unused, a default namespace, visuals given twice, a 1200-link chain."""
    assert flexspace.load_robot(_urdf(tmp_path, root=f"robot {XACRO}")).nv == 7
    p = _urdf(tmp_path, links=("b",), body=_LINK.format(n="l1").replace(
        "</link>", '<visual><geometry><box size="1 1 1"/></geometry></visual>' * 2 + "</link>"))
    assert flexspace.load_robot(p).nv == 7
    links = "".join(_LINK.format(n=f"l{k}") for k in range(1200))
    joints = "".join(f'<joint name="q{k}" type="revolute"><parent link="l{k - 1}"/><child link="l{k}"/>'
                     '<origin xyz="0.1 0 0"/><axis xyz="0 0 1"/></joint>' for k in range(1, 1200))
    (tmp_path / "c.urdf").write_text(f'<robot name="c">{links}{joints}</robot>')
    assert flexspace.load_robot(tmp_path / "c.urdf").nv == 1199 + 6  # was a RecursionError


def test_overlay_rules_name_the_overlay(tmp_path):
    """|gravity| and a robot welded still by the overlay's base and lock named the URDF file (and joints[0])."""
    urdf = _urdf(tmp_path)
    (tmp_path / "g.toml").write_text('gravity = [0.0, 0.0, -1e4]\n')
    assert "g.toml: gravity: |gravity| = 10000 m/s^2 is beyond 1000 m/s^2" in _one_line(
        lambda: flexspace.load_robot(urdf, overlay=tmp_path / "g.toml"))
    (tmp_path / "w.toml").write_text('base = "fixed"\nlock = ["j1"]\n')
    assert ("w.toml: base = 'fixed' with lock = ['j1']: every joint of a.urdf is welded (fixed or locked) and no link "
            "has modes") in _one_line(lambda: flexspace.load_robot(urdf, overlay=tmp_path / "w.toml"))
    (tmp_path / "m.toml").write_text('base = "fixed"\nlock = ["j1"]\n[links.l1]\ntype = "beam"\nEI = 10.0\nrhoA = 0.1\n'
                                     'inertia = "replace"\naxis = [1.0, 0.0, 0.0]\nlength = 0.5\n')
    assert flexspace.load_robot(urdf, overlay=tmp_path / "m.toml").nv > 0  # a flexible link still moves


# ---------------------------------------------------------------------------------------------- the Python API
class _OnDevice:
    """A tensor on a GPU: its __array__ raises."""

    def __array__(self, dtype=None, copy=None):
        raise RuntimeError("can't convert cuda:0 device type tensor to numpy; use Tensor.cpu()")


RAGGED = [[0.0]] * 8 + [[0.0, 0.0]]
ARRAYS = [  # the object's own RuntimeError named no argument; a ragged list said "got None among them", or NumPy's
    ("forward_dynamics u on device", lambda r: r.forward_dynamics(r.neutral(), np.zeros(r.nv), _OnDevice()),
     "u: expected 9 real numbers; converting the _OnDevice to an array raised RuntimeError: can't convert cuda:0"),
    ("simulate q0 on device", lambda r: flexspace.simulate(r, 0.01, q0=_OnDevice(), dt=1e-3, check_only=True),
     "q0: expected 9 real numbers; converting the _OnDevice to an array raised RuntimeError"),
    ("callable output on device", lambda r: flexspace.simulate(r, 0.01, inputs=lambda t, q, v: _OnDevice(), dt=1e-3),
     "inputs: the input callable's output at t = 0 s: expected 9 real numbers; converting the _OnDevice"),
    ("ragged v", lambda r: r.forward_dynamics(r.neutral(), RAGGED),
     "v: expected 9 real numbers, got a ragged list (rows of different lengths"),
    ("ragged q of joint_angles", lambda r: r.joint_angles(RAGGED),
     "joint_angles: q: expected 9 real numbers per configuration, got a ragged list"),
    ("ragged constant inputs", lambda r: flexspace.simulate(r, 0.01, inputs=RAGGED, dt=1e-3, check_only=True),
     "inputs: expected 9 real numbers, got a ragged list (rows of different lengths"),
    ("text as constant inputs", lambda r: flexspace.simulate(r, 0.01, inputs="0,0,0,0,0,0,0,0,0", dt=1e-3, check_only=True),
     "inputs: a constant input is an array of 9 generalized forces (one per v label), not the text '0,0,0"),
]


@pytest.mark.parametrize("call, expected", [c[1:] for c in ARRAYS], ids=[c[0] for c in ARRAYS])
def test_arrays_numpy_cannot_read_are_named(arm, call, expected):
    assert expected in _one_line(lambda: call(arm))


def test_array_likes_as_constant_inputs_run(arm):
    """A memoryview, a pandas Series, a range: refused as 'not the number <memory ...>' or by type, while
    forward_dynamics took them."""
    pd = pytest.importorskip("pandas")
    for u in (memoryview(np.zeros(arm.nv)), pd.Series(np.zeros(arm.nv)), range(arm.nv)):
        assert flexspace.simulate(arm, 0.002, inputs=u, dt=1e-3).ok
    assert "not the number 1.0" in _one_line(lambda: flexspace.simulate(arm, 0.002, inputs=1.0, dt=1e-3))


# ---------------------------------------------------------------------------------------------- scenarios
def _scenario(tmp_path, **changes):
    from flexspace.io import scenario

    (tmp_path / "arm.toml").write_text(toml(small_robot()))
    d = {"name": "s", "robot": "arm.toml", "duration": 0.02, "integrator": {"dt": 1e-3, "sample_dt": 2e-3}, **changes}
    sc = scenario.scenario_from_dict(d, "s.toml", "", tmp_path)
    for v in sc.spec.variants or [None]:
        scenario.prepare(sc, v)
    return sc


def test_two_variants_equal_but_for_3_and_3_point_0_are_one_run(tmp_path):
    """The same-run check compared the variants' repr: modes_y = 3 and 3.0 were two runs of one robot."""
    vs = [{"name": "a", "overrides": {"bodies.arm.modes_y": 3}}, {"name": "b", "overrides": {"bodies.arm.modes_y": 3.0}}]
    assert "s.toml: variants[1] ('b') is the same run as variants[0] ('a'): they differ only in name" in _one_line(
        lambda: _scenario(tmp_path, variants=vs))
    vs[1]["overrides"]["bodies.arm.modes_y"] = 2
    assert len(_scenario(tmp_path, variants=vs).spec.variants) == 2


def test_a_motion_table_of_the_wrong_width_says_what_its_columns_hold(tmp_path):
    """'expected 2 (t, then 1 joint torque)': a motion table holds the path's value, not a torque."""
    (tmp_path / "m.csv").write_text("0,0.1,0\n0.02,0.2,0\n")
    motion = [{"coordinate": "hub.motor", "type": "table", "table": "m.csv"}]
    msg = _one_line(lambda: _scenario(tmp_path, motion=motion, integrator={"dt": 1e-3, "sample_dt": 2e-3,
                                                                           "friction": "off"}))
    assert "s.toml: motion[0].table: " in msg and "line 1: 3 comma-separated fields, expected 2 (t, then the path's value in rad or m)" in msg


# ---------------------------------------------------------------------------------------------- sweeps
def _sweep(tmp_path, **changes):
    from flexspace.app import sweep

    (tmp_path / "arm.toml").write_text(toml(small_robot()))
    (tmp_path / "s.toml").write_text(toml({"name": "s", "robot": "arm.toml", "duration": 0.02,
                                           "integrator": {"dt": 1e-3, "sample_dt": 2e-3}}))
    d = {"name": "sw", "scenario": "s.toml", "metrics": ["max_deflection"],
         "parameters": [{"key": "joints.hub.stiffness", "values": [300.0, 400.0]}], **changes}
    (tmp_path / "sw.toml").write_text(toml(d))
    sw, p = sweep.load_sweep(tmp_path / "sw.toml")
    return sweep.validate_sweep(sw, p)


def test_a_list_sweep_has_at_most_ten_thousand_runs(tmp_path):
    """Mode 'list' had no limit: 20 000 runs were each checked (~40 ms) for a quarter of an hour before the first."""
    many = [{"key": "joints.hub.stiffness", "values": ["x"] + [300.0 + k for k in range(10_000)]}]  # (run 0 fails fast)
    assert "sw.toml: (top level): mode 'list' has 10,001 runs, more than 10,000" in _one_line(
        lambda: _sweep(tmp_path, mode="list", parameters=many))
    assert _sweep(tmp_path, mode="list") == 2


@pytest.mark.parametrize("key, values, expected", [
    ("scenario.name", ["a", "b"], "key 'scenario.name' is not read by the run of scenario 's': 'name' (the scenario's "
                                  "name) changes no run; every run would be the same"),
    ("scenario.description", ["a", "b"], "'description' (a text) changes no run"),
    ("scenario.figures", [[], ["fig08"]], "'figures' (the figures the demo draws) changes no run"),
    ("scenario.animation", [True, False], "'animation' (the GIF flexspace run writes) changes no run"),
    ("scenario.variants", [[], [{"name": "x"}]], "key 'scenario.variants': a sweep runs the variant its 'variant' key "
                                                 "names"),  # was KeyError: 'fr'
])
def test_sweep_parameters_that_change_no_run_are_refused(tmp_path, key, values, expected):
    msg = _one_line(lambda: _sweep(tmp_path, parameters=[{"key": key, "values": values}]))
    assert msg.startswith(str(tmp_path / "sw.toml")) and expected in msg, msg


def test_scenario_keys_a_run_reads_stay_sweepable(tmp_path):
    assert _sweep(tmp_path, parameters=[{"key": "scenario.initial.q.hub.motor_deg", "values": [1.0, 2.0]}]) == 2


# ---------------------------------------------------------------------------------------------- command line
@pytest.fixture(scope="module")
def files(tmp_path_factory):
    from flexspace.app.cli import main as cli

    d = tmp_path_factory.mktemp("probe6")
    (d / "arm.toml").write_text(toml(small_robot()))
    (d / "s.toml").write_text(toml({"name": "s", "robot": "arm.toml", "duration": 0.02,
                                    "inputs": {"type": "sine", "joint_torques": [0.5], "frequency_hz": 1.0},
                                    "integrator": {"dt": 1e-3, "sample_dt": 2e-3}}))
    assert cli(["run", str(d / "s.toml"), "--no-plots", "-o", str(d / "res")]) == 0
    return d


def _cli_error(argv, capsys) -> str:
    from flexspace.app.cli import main as cli

    capsys.readouterr()
    assert cli([str(a) for a in argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("flexspace: error: "), err
    return err[0].removeprefix("flexspace: error: ")


@pytest.mark.parametrize("options, expected", [
    (["--dt", "3e-4"], "--dt: the record's sampling 0.002 s must be a multiple of --dt = 0.0003 s"),
    (["--bounds", "10", "0.1"], "--bounds: must be (lo, hi) with 0 < lo < 1 < hi, got (10.0, 0.1)"),
    (["--param", "joints.hub.stiffness"], "--param 'joints.hub.stiffness' is given twice"),
])
def test_fit_names_its_options_as_the_command_line_spells_them(files, capsys, options, expected):
    """'fit: bounds must be ...', '... a multiple of dt = ...': the API's argument names."""
    argv = ["fit", files / "arm.toml", files / "res" / "s-main.nc", "--param", "joints.hub.stiffness", *options,
            "-o", files / "fit"]
    assert expected in _cli_error(argv, capsys)
    assert not (files / "fit").exists()


def test_a_url_where_a_file_goes_is_named(files, capsys):
    """It was read as the local path 'https:/example.com/r.nc' (one slash): 'file not found'."""
    assert _cli_error(["plot", "https://example.com/r.nc"], capsys) == (
        "RESULT: 'https://example.com/r.nc' is a URL; flexspace reads and writes local files (download it first, or "
        "give its path)")
    assert _cli_error(["run", files / "s.toml", "-o", "s3://bucket/out"], capsys).startswith("-o: 's3://bucket/out' is a URL")


def test_a_mode_sweep_of_one_pose_is_refused(files, capsys):
    """'hub=0:0:1' wrote a table and a figure of how the modes move, of one point."""
    assert "--sweep: 'hub=0:0:1' gives one pose (0 deg); a sweep needs two or more" in _cli_error(
        ["modes", files / "arm.toml", "--sweep", "hub=0:0:1", "-o", files / "m"], capsys)
    assert "gives one pose" in _cli_error(["modes", files / "arm.toml", "--sweep", "hub=0:5:10", "-o", files / "m"], capsys)


def test_version(capsys):
    from flexspace.app.cli import main as cli

    with pytest.raises(SystemExit) as e:
        cli(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.startswith("flexspace ")  # was "arguments are required: cmd"


def test_animating_a_result_whose_coordinates_are_not_its_robots(files, capsys):
    """q with 5 of the robot's 9 coordinates: plot --animate stopped with an internal IndexError (exit 1)."""
    pytest.importorskip("xarray")
    ds = flexspace.load_result(files / "res" / "s-main.nc")
    ds.isel(q_coord=slice(0, 5)).to_netcdf(files / "fewer.nc")
    msg = _cli_error(["plot", files / "fewer.nc", "--animate", "-o", files / "anim"], capsys)
    assert "fewer.nc: q_coord does not match the embedded robot's coordinates (5 labels, the robot has 9" in msg
    assert not (files / "anim").exists()  # nothing written before


def test_an_override_that_makes_a_beam_rigid_takes_its_modal_keys_out(tmp_path):
    """As an override to mu = 0 takes the friction keys out: a variant (or a sweep's point) with modes_y = modes_z = 0
    is not refused for the file's damping_ratio, and the next variant with modes has it back."""
    from flexspace.io import scenario

    vs = [{"name": "rigid", "overrides": {"bodies.arm.modes_y": 0, "bodies.arm.modes_z": 0}},
          {"name": "flexible", "overrides": {"bodies.arm.modes_y": 1}}]
    sc = _scenario(tmp_path, variants=vs)
    rigid, flexible = (scenario.prepare(sc, v)[0] for v in sc.spec.variants)
    assert not rigid.modal_v and flexible.description.spec.bodies[0].damping_ratio == 0.01
    vs[0]["overrides"]["bodies.arm.damping_ratio"] = 0.05  # a grid sweep's point (modes 0 x a ratio): taken out too
    sc = _scenario(tmp_path, variants=vs)
    assert not scenario.prepare(sc, sc.spec.variants[0])[0].modal_v


# ---------------------------------------------------------------------------------------------- Ctrl-C
def test_ctrl_c_pressed_twice_in_a_hurry_is_one_request(arm):
    """The second key cut the save of the samples short (exit 130, no file): within a second of the first it is the
    same request, and the run ends interrupted with its samples."""
    import os
    import signal
    import time

    calls = []

    def progress(t, t_end):
        calls.append(t)
        if len(calls) == 3:  # two keys 0.1 s apart, both inside the run (the handler runs at once, in this thread)
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.1)
            os.kill(os.getpid(), signal.SIGINT)

    res = flexspace.simulate(arm, 1e4, dt=1e-3, sample_dt=1.0, progress=progress)  # raised KeyboardInterrupt
    assert res.status == "interrupted" and res.t.size >= 1 and np.all(np.isfinite(res.q))


def test_the_momenta_of_a_run_and_their_budget_after_ctrl_c(tmp_path, arm):
    """After a Ctrl-C the momenta of 80 000 samples took 5 s before the file was written (63 us a row through the
    Robot call): now a third faster, and left out (said in an attribute) when they would exceed the budget."""
    from flexspace.io import results, scenario

    res = flexspace.simulate(arm, 0.2, dt=1e-3, inputs=np.r_[0.5, np.zeros(arm.nv - 1)])
    direct = results.momenta(arm, res.q, res.v)
    assert np.array_equal(direct, np.array([np.concatenate(arm.momentum(q, v)) for q, v in zip(res.q, res.v)]))
    assert results.momenta(arm, res.q, res.v, budget=1e-9) is None
    sc = _scenario(tmp_path, integrator={"dt": 1e-3, "sample_dt": 1e-3}, duration=0.2)
    run = scenario.run_variant(sc)
    ds = results.to_dataset(run, momentum_budget=1e-9)
    assert "linear_momentum" not in ds and "not computed after the Ctrl-C (201 samples" in ds.attrs["omitted"]
    assert "linear_momentum" in results.to_dataset(run) and "omitted" not in results.to_dataset(run).attrs


def test_a_degenerate_robot_names_its_coordinates_at_forward_dynamics():
    """'Z is not positive definite at this state (degenerate model or blown-up state)' named nothing: the two
    coaxial revolutes through a massless body are the cause."""
    from flexspace.errors import NumericalError

    d = _edit(branched(), lambda d: d["bodies"].extend([{"name": "frame", "type": "massless"},
                                                        {"name": "t2", "type": "rigid", "mass": 0.1,
                                                         "inertia": [1e-4, 1e-4, 1e-4]}]),
              lambda d: d["joints"].extend([{"name": "jf", "type": "revolute", "parent": "hand", "child": "frame",
                                             "axis": [0, 0, 1]},
                                            {"name": "jg", "type": "revolute", "parent": "frame", "child": "t2",
                                             "axis": [0, 0, 1]}]))
    r = flexspace.robot_from_dict(d)
    msg = _one_line(lambda: r.forward_dynamics(r.neutral(), np.zeros(r.nv)), NumericalError)
    assert "Z is not positive definite at this state" in msg and "the coordinates jf, jg do not move mass" in msg


def test_a_ctrl_c_a_callback_swallowed_still_stops_the_command(tmp_path):
    """A KeyboardInterrupt raised in a weakref callback or __del__ (matplotlib's transforms while the demo drew) was
    printed as "Exception ignored in ..." and the command ran on to its end, exit 0; now the key is sent again where
    it propagates: one line, exit 130, within a moment. (A process of its own: pytest routes unraisable exceptions
    to its own hook.)"""
    import subprocess
    import sys

    script = tmp_path / "swallow.py"
    script.write_text("""
import gc, signal, sys, time
from flexspace.app import cli

signal.signal(signal.SIGINT, signal.default_int_handler)  # as at a terminal (a test runner's worker may ignore it)

class Freed:
    def __del__(self):
        raise KeyboardInterrupt  # as SIGINT arriving while the garbage collector runs a finalizer

def work(args):
    Freed()
    gc.collect()
    for _ in range(500):  # the rest of the command (drawing the next figures): cut short by the key sent again
        time.sleep(0.01)
    return 0

cli.cmd_info = work
t0 = time.perf_counter()
code = cli.main(["info", "paper"])
print(code, round(time.perf_counter() - t0, 2))
""")
    env = dict(__import__("os").environ, PYTHONPATH=str(Path(flexspace.__file__).parents[1]))
    p = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, timeout=60)
    code, seconds = p.stdout.split()
    assert code == "130" and float(seconds) < 2, (p.stdout, p.stderr)
    assert p.stderr.strip() == "flexspace: interrupted" and "Exception ignored" not in p.stderr


def test_a_ctrl_c_while_the_command_line_is_parsed_is_one_line(monkeypatch, capsys):
    """The parser imports flexspace.app.warmup for its help: a key then was a traceback (exit by SIGINT)."""
    import flexspace_cli
    from flexspace.app import cli

    def parse(*a, **k):
        raise KeyboardInterrupt

    import signal

    monkeypatch.setattr(cli._Parser, "parse_args", parse)
    monkeypatch.setattr("sys.argv", ["flexspace", "info", "paper"])
    handler = signal.getsignal(signal.SIGINT)
    try:
        assert flexspace_cli.main() == 130
    finally:
        signal.signal(signal.SIGINT, handler)  # (the entry point ignores Ctrl-C once it has answered)
    assert capsys.readouterr().err == "flexspace: interrupted\n"
