"""Bad input never gets through (issue 17), sixth probe (probe6/ holds the scripts: 2512 inputs on three robots
designed apart from the suite's): body and joint names that look like another (Unicode NFD, a leading combining
mark), a beam damping ratio that damps nothing, friction arms in millimetres, URDF files that are no URDF (another
root element, xacro left unexpanded, an element given twice), robots of more than a thousand bodies, arrays whose
``__array__`` raises or that are ragged, sweep parameters that change nothing or runs without limit, a result
whose coordinates are not its robot's, ``fit``'s options named as the API names them, URLs as files. Each case
asserts that the one-line message names the file (or argument), the key and the rule, and a few valid
near-boundary inputs still compute."""

from __future__ import annotations

import numpy as np
import pytest

import flexspace
from flexspace.errors import ModelError

from test_bad_input import small_robot, toml


def _one_line(call, exc=ModelError):
    with pytest.raises(exc) as e:
        call()
    msg = str(e.value)
    assert "\n" not in msg and len(msg) < 600, msg
    return msg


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


def test_a_damping_ratio_on_a_beam_without_modes_is_refused():
    """modes_y = modes_z = 0 makes the beam rigid: its damping_ratio was accepted and damped nothing."""
    d = _edit(branched(), lambda d: d["bodies"][1].update(modes_y=0, modes_z=0))
    assert ("r.toml: bodies[1].damping_ratio: damping_ratio = 0.02 damps nothing: the beam has no modes "
            "(modes_y = modes_z = 0: it is rigid)") in _one_line(lambda: flexspace.robot_from_dict(d, "r.toml"))
    d["bodies"][1].pop("damping_ratio")
    assert flexspace.robot_from_dict(d).nv == 11  # a rigid beam stays valid
    d["bodies"][1].update(modes_y=1, damping_ratio=0.02)
    assert flexspace.robot_from_dict(d).nv > 11  # one plane with modes reads it


@pytest.mark.parametrize("key, value", [("friction_arm", 1e6), ("pin_radius", 1e7), ("bending_arm", 1e8)])
def test_friction_arms_beyond_100_km_are_a_unit_error(key, value):
    """friction_arm = 1e6 (mm for m) was taken as a thousand kilometres: friction torques a million times too large."""
    d = small_robot()
    d["joints"][0]["friction"][key] = value
    assert (f"r.toml: joints[0].friction.{key}: {value:g} m is beyond 100000 m (100 km): lengths and positions are "
            "in m") in _one_line(lambda: flexspace.robot_from_dict(d, "r.toml"))
    d["joints"][0]["friction"][key] = 1e5  # at the limit: valid
    assert flexspace.robot_from_dict(d).nv == 9
