"""The paper robot (§4.1 inputs) against a converged segmented-beam chain built in Pinocchio
(tests/data/paper41_segmented.npz: n = 48 segments per flexible link; n = 64 differs by at most
0.0012 deg over the 2 s, n = 96 by 1.5e-4 deg over the first 0.2 s). Beam damping off, friction
off, as in the reference.

Issue 16's targets at 3 shapes per plane, which no basis meets yet (the two tests are strict xfails
with the measured misses, NOT_MET below):
- with geometric stiffening and the interface basis at 1 normal mode per plane (3 shapes per
  plane), every joint angle within 0.05 deg of the chain at every sample of the 2 s (T_COMPARE
  below), at full torques;
- at 1/5 of the torques, within 3 % of the flexible effect (|flexible - rigid| of the chain).
Both are met from 5 normal modes per plane, and with more the model converges to the chain
(test_the_model_converges_to_the_chain). With the Craig-Bampton basis (fixed-interface modes
plus the same static shapes) both are met from 3 normal modes per plane (5 shapes):
test_craig_bampton_meets_both_floors_at_3_modes.
- The paper's own model (1 cantilever mode, no stiffening) is far off: it is kept as the
  preset to reproduce the paper, not because it is right.
"""

import copy
import tomllib
from pathlib import Path

import numpy as np
import pytest

import flexspace
from flexspace.model import preset_path

REF = np.load(Path(__file__).parent / "data" / "paper41_segmented.npz")
TORQUES = np.array([100.0, 100.0, 100.0, 1.0, 1.0, 0.1])
# The comparison window: the reference's 2 s (the converged model used to lose the positive
# definiteness of its mass matrix at 1.77 s, before the foreshortening's inertia was kept exactly).
T_COMPARE = 2.0
# Issue 16's targets, not met with 1 normal mode per plane (3 shapes): 0.15 deg at full torques
# (joints 2-4; 1.1 % of the flexible effect), and 12.6 % of the flexible effect at 1/5 of the torques.
# It is modal truncation: over the 2 s at full torques the worst joint is off by 0.151 / 0.123 / 0.073 /
# 0.039 / 0.0086 deg with 1 / 2 / 3 / 5 / 8 normal modes per plane (docs/flexible-links.md); both
# floors are met from 5 (test_the_model_converges_to_the_chain), and with Craig-Bampton from 3
# (test_craig_bampton_meets_both_floors_at_3_modes).
NOT_MET = pytest.mark.xfail(strict=True, reason="issue 16: with 3 shapes per plane (interface basis, 1 mode) the model "
                                                "misses the chain by 0.15 deg (full) and 12.6 % of the flexible "
                                                "effect (1/5); Craig-Bampton with 1 mode: 0.23 deg, 13.7 %")
K = int(round(T_COMPARE / 0.01)) + 1


def paper_variant(basis="interface", stiffening=True, modes=1):
    data = copy.deepcopy(tomllib.loads(preset_path("paper").read_text()))
    for b in data["bodies"]:
        if b["type"] == "beam":
            b.update(damping_ratio=0.0, basis=basis, geometric_stiffening=stiffening, modes_y=modes, modes_z=modes)
    return flexspace.robot_from_dict(data, f"paper ({basis}, stiffening {stiffening}, {modes} modes)")


def run(robot, scale, dt=1e-4, t_end=None):
    t_end = min(float(REF["t_end"]), T_COMPARE) if t_end is None else t_end
    u = robot.joint_actuation() @ (scale * TORQUES)
    res = flexspace.simulate(robot, t_end, inputs=u, dt=dt, sample_dt=0.01, friction="off")
    assert res.ok, res.message
    assert not res.warnings, res.warnings
    return robot.joint_angles(res.q)


def worst_error_deg(th, key="theta_full"):
    return float(np.degrees(np.abs(th - REF[key][:len(th)]).max()))


@pytest.fixture(scope="module")
def one_mode():
    """The interface basis with 1 normal mode per plane: 3 shapes per plane, the count of the floors."""
    return paper_variant()


@NOT_MET
def test_full_torques_within_005_deg_of_the_chain(one_mode):
    th = run(one_mode, 1.0)
    err = np.degrees(np.abs(th - REF["theta_full"][:K]).max(axis=0))
    assert err.max() <= 0.05, f"per joint {np.round(err, 4)} deg (flexible effect {REF['effect_deg_full']})"


@NOT_MET
def test_fifth_torques_within_3_percent_of_the_flexible_effect(one_mode):
    th = run(one_mode, 0.2)
    err = np.degrees(np.abs(th - REF["theta_fifth"][:K]).max(axis=0))
    effect = np.degrees(np.abs(REF["theta_fifth"][:K] - REF["theta_rigid_fifth"][:K]).max(axis=0))
    rel = err / effect
    assert rel.max() <= 0.03, f"per joint {np.round(100 * rel, 2)} % of the flexible effect"


def test_craig_bampton_meets_both_floors_at_3_modes():
    """basis = "craig-bampton", 3 fixed-interface modes + the tip's 2 static shapes per plane: worst
    joint 0.0168 deg at full torques (the interface basis: 0.073 deg) and 1.49 % of the flexible
    effect at 1/5 (interface: 3.4 %), measured. With 1 / 2 / 5 / 8 modes it is 0.231 / 0.087 / 0.012 /
    0.0050 deg: from 2 modes on it converges faster than the interface basis, whose clamped-free modes
    nearly repeat the static tip-force shape (docs/flexible-links.md)."""
    robot = paper_variant("craig-bampton", modes=3)
    err = np.degrees(np.abs(run(robot, 1.0) - REF["theta_full"][:K]).max(axis=0))
    assert err.max() <= 0.025, f"full torques: per joint {np.round(err, 4)} deg"
    err = np.degrees(np.abs(run(robot, 0.2) - REF["theta_fifth"][:K]).max(axis=0))
    effect = np.degrees(np.abs(REF["theta_fifth"][:K] - REF["theta_rigid_fifth"][:K]).max(axis=0))
    assert (err / effect).max() <= 0.02, f"1/5 torques: per joint {np.round(100 * err / effect, 2)} %"


def test_the_papers_model_is_not_converged():
    """The paper preset's formulation (1 cantilever mode, linear modal body) misses by much more:
    the reason new robot files default to the interface basis with stiffening."""
    th = run(paper_variant("cantilever", False), 1.0)
    err = np.degrees(np.abs(th - REF["theta_full"][:K]).max(axis=0))
    assert err.max() > 0.2


def test_the_error_falls_with_the_modes(one_mode):
    """The miss of the 1-mode model is truncation, not a modelling difference: with 3 normal modes per
    plane (5 shapes) the worst joint is off by 0.074 deg over the first 1.5 s, against 0.150 deg."""
    one = worst_error_deg(run(one_mode, 1.0, t_end=1.5))
    three = worst_error_deg(run(paper_variant(modes=3), 1.0, t_end=1.5))
    assert three <= 0.6 * one, (one, three)
    assert three <= 0.08, three


def test_the_model_converges_to_the_chain():
    """With 8 normal modes per plane every joint is within 0.0086 deg of the chain over the 2 s
    (12 modes: 0.0047, the chain's own size: n = 64 differs from n = 48 by 0.0012 deg). Before the
    section rotation and the curvature of the inextensible axis were kept (docs/theory.md §1) the
    error stopped at 0.062 deg (joint 2) from 5 modes on."""
    err = np.degrees(np.abs(run(paper_variant(modes=8), 1.0, dt=5e-5) - REF["theta_full"][:K]).max(axis=0))
    assert err.max() <= 0.01, f"per joint {np.round(err, 4)} deg"
