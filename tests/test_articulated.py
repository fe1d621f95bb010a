"""The O(n) articulated-body forward dynamics (articulated.py) against the composite
form ``Z y_ddot = z + f_s + u`` (system.py: robot.mass_matrix, robot.bias_forces) solved densely.

Two algorithms for the same equations: the composite one forms ``Z`` and ``z`` (eq. 96),
the articulated one never does. They must agree to rounding on trees where the rigid-body
references (Pinocchio, test_rigid_limit.py) cannot reach: flexible links carrying
joints at their tips (a flexible inboard body), modes on a free base, welded beams,
massless crosses and branches.
"""

import numpy as np
import pytest

import flexspace

REL_TOL = 1e-11  # relative to the largest acceleration of the sample


def branched_flexible_tree(basis="cantilever", geometric_stiffening=False):
    """A free flexible base carrying a welded beam, a revolute beam on that beam's tip, a
    cardan wrist (massless cross) and a second branch with a flexible joint. The beams are
    linear cantilever-mode bodies unless told (the random states below bend them far beyond
    small deformation: 0.4 m on 1.5-2 m beams)."""
    beam = {"type": "beam", "length": 1.5, "rhoA": 4.0, "EIy": 900.0, "EIz": 1400.0, "modes_y": 2, "modes_z": 1,
            "basis": basis, "geometric_stiffening": geometric_stiffening}
    bodies = [
        {"name": "base", "type": "beam", "length": 2.0, "rhoA": 200.0, "EIy": 5e4, "EIz": 6e4, "modes_y": 1,
         "modes_z": 1, "basis": basis, "geometric_stiffening": geometric_stiffening},
        {"name": "weld", **beam},
        {"name": "arm", **beam, "modes_y": 1},
        {"name": "hand", "type": "rigid", "mass": 2.0, "com": [0.1, 0.02, 0.0], "inertia": [0.01, 0.02, 0.03]},
        {"name": "side", "type": "rigid", "mass": 4.0, "com": [0.3, 0.0, 0.05], "inertia": [0.05, 0.2, 0.2]},
    ]
    joints = [
        {"name": "free", "type": "free", "child": "base"},
        {"name": "w", "type": "fixed", "parent": "base", "child": "weld", "at": "tip", "rotation_deg": [0, 20, 10]},
        {"name": "elbow", "type": "revolute", "parent": "weld", "child": "arm", "at": "tip", "axis": [0, 0.6, 0.8]},
        {"name": "wrist", "type": "cardan", "parent": "arm", "child": "hand", "at": "tip",
         "axes": [{"name": "w1", "axis": [0, 0, 1]}, {"name": "w2", "axis": [0, 1, 0]}]},
        {"name": "hip", "type": "revolute", "parent": "base", "child": "side", "at": [0.7, 0.0, 0.0],
         "axis": [1, 0, 0], "flexible": True, "stiffness": 300.0, "damping": 2.0,
         "rotor": {"mass": 1.0, "axial_inertia": 0.1, "transverse_inertia": 0.01}},
    ]
    return flexspace.robot_from_dict({"name": "branched", "bodies": bodies, "joints": joints,
                                      "gravity": [0.0, 0.0, -1.62]})


@pytest.mark.parametrize("make, modal_scale", [
    (lambda: flexspace.preset("paper"), 0.4), (branched_flexible_tree, 0.4),
    # geometric stiffening: its kinetic energy is kept to second order in the deflection, so the
    # states are within small-deformation theory (tip deflections of a few % of the length)
    (lambda: branched_flexible_tree("cantilever", True), 0.05)], ids=["paper", "branched", "branched-stiffened"])
def test_articulated_forward_dynamics_matches_composite_solve(make, modal_scale):
    robot = make()
    rng = np.random.default_rng(7)
    worst = 0.0
    modal = [k for k, lab in enumerate(robot.q_labels) if ".mode_" in lab or ".iface_" in lab]
    for _ in range(20):
        q = robot.neutral()
        q[3:7] = rng.normal(size=4)
        q[3:7] /= np.linalg.norm(q[3:7])
        q[7:] = rng.normal(size=robot.nq - 7) * 0.4
        q[modal] *= modal_scale / 0.4
        v = rng.normal(size=robot.nv)
        u = rng.normal(size=robot.nv) * 5.0
        a_art = robot.forward_dynamics(q, v, u)
        # the same equations by another algorithm: Z and z + f_s formed by the composite recursion
        # (robot.mass_matrix, robot.bias_forces) and solved densely (LAPACK)
        Z, rhs = robot.mass_matrix(q), robot.bias_forces(q, v) + u
        a_crb = np.linalg.solve(Z, rhs)
        residual = Z @ a_art - rhs
        scale = np.abs(a_crb).max()
        worst = max(worst, np.abs(a_art - a_crb).max() / scale)
        assert np.abs(residual).max() <= 1e-9 * np.abs(Z).max() * scale
    assert worst <= REL_TOL, worst


def test_articulated_failure_is_reported():
    """A blown-up state (NaN, as a diverging run reaches the kernel) fails the D_i factor's positivity
    test instead of returning NaN; through the API a NaN coordinate is refused before the kernel."""
    from flexspace.dynamics import friction as fr

    robot = flexspace.preset("paper")
    q = robot.neutral()
    q[9] = np.nan
    out, info = np.empty(robot.nv), np.zeros(fr.N_INFO)
    fr.friction_solve(robot.model, robot._w, q, np.zeros(robot.nv), np.zeros(robot.nv),
                      np.zeros(robot.model.fr_body.size), fr.friction_options(fr.OFF, 0.0, 0), out, info)
    assert info[fr.INFO_STATUS] == fr.NOT_SPD
    with pytest.raises(flexspace.ModelError, match=r"q\[9\].*must be a finite number"):
        robot.forward_dynamics(q, np.zeros(robot.nv))
