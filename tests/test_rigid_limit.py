"""Rigid limit against Pinocchio: forward dynamics (ABA) and joint reaction wrenches (RNEA).

The paper robot with its link modes switched off, and random trees, are built a second
time in Pinocchio from the same numbers (tests/pinocchio_ref.py). Flexible joints are
rotor bodies on two revolutes in both; the joint springs enter Pinocchio as torques.
"""

import tomllib

import numpy as np
import pinocchio as pin
import pytest

import flexspace
from flexspace.model import preset_path
from flexspace.model.overrides import rigid_links
from pinocchio_ref import Comparison, flexspace_dict, paper_rigid_nodes, pinocchio_model, random_tree

ACC_TOL = 1e-9  # relative to the largest acceleration of the sample
WRENCH_TOL = 1e-8  # relative to the largest wrench component of the sample


def paper_rigid_robot():
    data = tomllib.loads(preset_path("paper").read_text())
    data = rigid_links(data)
    return flexspace.robot_from_dict(data, "paper (rigid links)")


def paper_comparison():
    robot = paper_rigid_robot()
    model, names = pinocchio_model(paper_rigid_nodes())
    mapping = {f"j{k}{s}": f"joint{k}{s}" for k in range(1, 7) for s in (".motor", ".deflection")}
    return Comparison(robot, model, names, mapping), names


def _check_aba(cmp, rng, n):
    worst = 0.0
    for _ in range(n):
        q, v, u = cmp.random_state(rng)
        a = cmp.robot.forward_dynamics(q, v, u)
        qp, vp, tp = cmp.to_pin(q, v, u)
        ap = pin.aba(cmp.model, cmp.data, qp, vp, tp)
        ref = cmp.accel_from_pin(q, v, ap)
        err = np.abs(a - ref).max() / max(1.0, np.abs(ref).max())
        worst = max(worst, err)
    assert worst <= ACC_TOL, f"max relative acceleration error {worst:.3e}"
    return worst


def _check_wrenches(cmp, names, rng, n):
    """Every tree joint's wrench against Pinocchio's ``data.f`` after RNEA at the same
    (q, v, a); both are the wrench from the parent side, at the joint, in the joint frame."""
    robot = cmp.robot
    worst = 0.0
    fs_to_pin = {cmp.fs_name(name): jid for lst in names.values() for name, jid in lst}
    for _ in range(n):
        q, v, u = cmp.random_state(rng)
        a = robot.forward_dynamics(q, v, u)
        W = robot.reaction_wrenches(q, v, a)
        qp, vp, tp = cmp.to_pin(q, v, u)
        pin.rnea(cmp.model, cmp.data, qp, vp, cmp.accel_to_pin(q, v, a))
        scale = max(1.0, max(np.abs(f.vector).max() for f in cmp.data.f[1:]))
        compared = 0
        for i, tb in enumerate(robot.description.tree):
            if tb.jtype == 2:  # welded to its rotor: no joint of its own in Pinocchio
                continue
            f = cmp.data.f[fs_to_pin["base" if tb.jtype == 0 else tb.coord]]
            R = robot.model.out_rot[i]
            ref = np.concatenate([R.T @ f.linear, R.T @ f.angular])
            worst = max(worst, np.abs(W[i] - ref).max() / scale)
            compared += 1
        assert compared == cmp.model.njoints - 1
    assert worst <= WRENCH_TOL, f"max relative wrench error {worst:.3e}"
    return worst


def test_paper_robot_rigid_links_matches_aba():
    cmp, _ = paper_comparison()
    assert cmp.robot.nv == 18  # 6 base + 12 joint coordinates, no modes
    _check_aba(cmp, np.random.default_rng(1), 120)


def test_paper_robot_reaction_wrenches_match_rnea():
    cmp, names = paper_comparison()
    _check_wrenches(cmp, names, np.random.default_rng(2), 30)


@pytest.mark.parametrize("seed,n_bodies", [(10, 3), (11, 6), (12, 9), (13, 12), (14, 15), (15, 15)])
def test_random_trees_match_aba_and_rnea(seed, n_bodies):
    rng = np.random.default_rng(seed)
    nodes = random_tree(rng, n_bodies)
    robot = flexspace.robot_from_dict(flexspace_dict(nodes), f"random tree {seed}")
    model, names = pinocchio_model(nodes)
    cmp = Comparison(robot, model, names)
    assert robot.nv == model.nv
    _check_aba(cmp, rng, 25)
    _check_wrenches(cmp, names, rng, 5)


def test_random_tree_is_branched():
    """The random trees above do branch (a body with two children), so the tests cover trees, not chains."""
    nodes = random_tree(np.random.default_rng(14), 15)
    parents = [n.parent for n in nodes[1:]]
    assert max(parents.count(p) for p in set(parents)) >= 2
