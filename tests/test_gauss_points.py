"""The foreshortening's Gauss-point sums on as few points as are accurate (model/invariants.py
gauss_point_count): the count each beam gets, and that it changes the dynamics by round-off only."""

import copy
import tomllib

import numpy as np
import pytest

import flexspace
import flexspace.model.beam as bm
import flexspace.model.invariants as inv
from flexspace.model import preset_path


def paper(modes, candidates=None, monkeypatch=None):
    if candidates is not None:
        monkeypatch.setattr(inv, "GN_CANDIDATES", candidates)
    d = copy.deepcopy(tomllib.loads(preset_path("paper").read_text()))
    for b in d["bodies"]:
        if b["type"] == "beam":
            b.update(basis="interface", geometric_stiffening=True, modes_y=modes, modes_z=modes)
    return flexspace.robot_from_dict(d)


@pytest.mark.parametrize("modes", [1, 3])
def test_the_chosen_rule_meets_the_tolerance(modes):
    """The moments of the chosen rule are within GN_TOL of a 32-point rule, and no smaller candidate
    is (the rule is the fewest that passes)."""
    basis = bm.beam_nodes_interface(2.0, 8.0, 8000.0, 8000.0, 0.0, 0.0, modes, modes, ())[-1]
    Gn, Pn = inv.gauss_point_count(8.0, 2.0, basis.axis_shapes)
    ref = inv._second_moments(*inv._gauss_sums(8.0, 2.0, basis.axis_shapes, 32))

    def rel(n):
        return np.linalg.norm(inv._second_moments(*inv._gauss_sums(8.0, 2.0, basis.axis_shapes, n)) - ref) / np.linalg.norm(ref)

    n = Gn.shape[0]
    assert n in inv.GN_CANDIDATES
    assert rel(n) <= inv.GN_TOL
    assert all(rel(c) > inv.GN_TOL for c in inv.GN_CANDIDATES if c < n)
    assert np.array_equal(Gn, inv._gauss_sums(8.0, 2.0, basis.axis_shapes, n)[0])


def test_the_vectorised_slope_grams_equal_the_pointwise_ones():
    basis = bm.beam_nodes_interface(2.0, 6.0, 5000.0, 5000.0, 0.0, 0.0, 2, 1, ())[-1]
    Gn, _ = inv._gauss_sums(6.0, 2.0, basis.axis_shapes, 12)
    x, w = np.polynomial.legendre.leggauss(12)
    ref = np.stack([np.sqrt(6.0 * wq) * inv.slope_gram_at(lambda xi: basis.axis_shapes(xi)[1], xq)
                    for xq, wq in zip(x + 1.0, w)])
    assert np.abs(Gn - ref).max() <= 1e-14 * np.abs(ref).max()


def test_the_model_records_the_count_and_pads_with_zeros():
    r = paper(1)
    beams = np.flatnonzero(r.model.geo)
    assert beams.size == 2
    assert all(r.model.geo[i] == 10 for i in beams)  # 1 mode + the tip's shapes: 10 of 16 points
    for i in beams:
        assert not r.model.Gn[i, r.model.geo[i]:].any() and not r.model.Pn[i, r.model.geo[i]:].any()
    assert all(paper(3).model.geo[i] == 16 for i in beams)


def test_fewer_points_change_the_dynamics_negligibly(monkeypatch):
    """The chosen 10 points against all 16: at a state with modal coordinates of 5 cm (2.5 % of the link
    length) and fast rates the accelerations agree to 1e-7 relative (measured 1.7e-8: these sums are
    of third and fourth order in the deflection); over 0.5 s of paper 4.1 the joint angles to 1e-9 deg
    (measured over the full 2 s: 5.8e-12 deg)."""
    few = paper(1)
    full = paper(1, (16,), monkeypatch)
    assert full.model.geo.max() == 16
    rng = np.random.default_rng(3)
    q = few.neutral()
    q[7:] = rng.normal(size=few.nq - 7) * 0.05
    v = rng.normal(size=few.nv) * 2.0
    u = rng.normal(size=few.nv)
    a, b = few.forward_dynamics(q, v, u), full.forward_dynamics(q, v, u)
    assert 0.0 < np.abs(a - b).max() <= 1e-7 * np.abs(b).max()  # > 0: the rules differ, the check can fail
    torques = np.array([100.0, 100.0, 100.0, 1.0, 1.0, 0.1])
    th = [r.joint_angles(flexspace.simulate(r, 0.5, inputs=r.joint_actuation() @ torques, dt=2e-4,
                                            sample_dt=0.01, friction="off").q) for r in (few, full)]
    assert np.degrees(np.abs(th[0] - th[1]).max()) <= 1e-9
