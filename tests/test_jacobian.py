"""Generalized Jacobian and reaction null space (analysis/jacobian.py) against Pinocchio's centroidal
momentum map and joint Jacobians (rigid limit), and against a zero-momentum simulation of the
flexible robot."""

import tomllib

import numpy as np
import pytest

import flexspace
from flexspace.analysis.jacobian import generalized_jacobian, momentum_matrix, reaction_null_space
from flexspace.model import preset_path
from flexspace.model.overrides import rigid_links
from flexspace.robot import robot_from_dict

END = ("link4", [0.4, 0.0, 0.0])  # a point of the last link (m, link frame)


def rigid_paper():
    d = rigid_links(tomllib.loads(preset_path("paper").read_text()))
    return robot_from_dict(d, "paper, links rigid")


def bent_pose(robot, seed=4):
    rng = np.random.default_rng(seed)
    q = robot.neutral()
    q[7:] = rng.normal(0.0, 0.4, robot.nq - 7)
    q[3:7] = np.array([0.7, -0.2, 0.4, 0.1]) / np.linalg.norm([0.7, -0.2, 0.4, 0.1])
    q[:3] = [0.3, -0.1, 0.2]
    return q


def pinocchio_generalized_jacobian(robot, q, point_world):
    """J* from Pinocchio alone: centroidal momentum map Ag and the LOCAL_WORLD_ALIGNED Jacobian of
    the joint that carries the end link, shifted to the point. J_b Ag_b^-1 does not depend on how
    the base twist is parametrised, so Pinocchio's local free-flyer speeds give the same J*."""
    pin = pytest.importorskip("pinocchio")
    from flexspace.app.crosscheck import build_reference

    ref = build_reference(robot)
    qp, _ = ref.to_pin(q)
    model, data = ref.model, ref.data
    Ag = pin.computeCentroidalMap(model, data, qp)
    pin.forwardKinematics(model, data, qp)
    pin.computeJointJacobians(model, data, qp)
    jid = model.getJointId("joint6.deflection")
    Jo = pin.getJointJacobian(model, data, jid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    r = point_world - data.oMi[jid].translation
    Jp = np.vstack([Jo[:3] - np.cross(r, Jo[3:].T).T, Jo[3:]])
    Jstar = Jp[:, 6:] - Jp[:, :6] @ np.linalg.solve(Ag[:, :6], Ag[:, 6:])
    return Jstar, Ag, ref


def test_against_pinocchio_in_the_rigid_limit():
    robot = rigid_paper()
    q = bent_pose(robot)
    gj = generalized_jacobian(robot, *END, q)
    p = robot.point(*END, q)[0]
    Jstar, _, ref = pinocchio_generalized_jacobian(robot, q, p)
    # Pinocchio's columns follow its v; the revolute coordinates map one to one (ref.rev)
    cols = [gj.labels.index(robot.v_labels[fv]) for fv in ref.rev[:, 1]]
    np.testing.assert_allclose(gj.J[:, cols], Jstar[:, ref.rev[:, 3] - 6], rtol=0, atol=1e-11 * np.abs(Jstar).max())
    assert gj.joints.shape == (6, 6)


def test_reaction_null_space_leaves_the_base_still():
    """Pinocchio's centroidal map: a zero-momentum state built from a null-space joint rate has a
    base with zero angular velocity; a joint rate outside it turns the base."""
    robot = rigid_paper()
    q = bent_pose(robot, seed=6)
    N, Gj, Gf = reaction_null_space(robot, q)
    assert N.shape == (6, 3) and Gj.shape == (3, 6)
    np.testing.assert_allclose(N.T @ N, np.eye(3), atol=1e-12)
    gj = generalized_jacobian(robot, *END, q)
    p = robot.point(*END, q)[0]
    _, Ag, ref = pinocchio_generalized_jacobian(robot, q, p)
    for rates, still in ((N @ np.array([0.3, -0.2, 0.5]), True), (Gj[0] / np.linalg.norm(Gj[0]), False)):
        v_m = np.zeros(len(gj.labels))
        v_m[gj.joint_columns] = rates
        v = np.zeros(robot.nv)
        v[6:] = v_m
        v[:6] = gj.base_map @ v_m
        _, vp = ref.to_pin(q, v)
        assert np.abs(Ag @ vp).max() < 1e-10  # zero momentum, by Pinocchio
        w_base = np.abs(vp[3:6]).max()
        assert (w_base < 1e-12) if still else (w_base > 1e-3)


def test_zero_momentum_simulation_of_the_flexible_robot():
    """The flexible paper robot from a zero-momentum state (random joint, deflection and modal rates,
    the base twist that cancels their momentum), driven 0.5 s: at every sample the end point's
    velocity equals J*(q) v_m plus the (tiny) term of the momentum the integrator's truncation left,
    to round-off; and the five-point difference of its sampled positions converges to J* v_m as dt^4."""
    robot = flexspace.preset("paper")
    rng = np.random.default_rng(3)
    q0 = bent_pose(robot, seed=8)
    gj0 = generalized_jacobian(robot, *END, q0)
    v_m = rng.normal(0.0, 0.1, len(gj0.labels))
    v0 = np.zeros(robot.nv)
    v0[6:] = v_m
    v0[:6] = gj0.base_map @ v_m
    p, h = robot.momentum(q0, v0)
    assert np.abs(np.r_[p, h]).max() < 1e-12
    u = robot.joint_actuation() @ rng.normal(0.0, 5.0, 6)
    fd_error = []
    for dt in (2.5e-4, 1.25e-4):
        res = flexspace.simulate(robot, 0.5, q0=q0, v0=v0, inputs=u, dt=dt, sample_dt=dt, friction="off")
        assert res.ok
        pos = np.array([robot.point(*END, qk)[0] for qk in res.q])
        worst = 0.0
        for k in np.linspace(2, res.t.size - 3, 6).astype(int):
            gj = generalized_jacobian(robot, *END, res.q[k])
            xdot = robot.point(*END, res.q[k], res.v[k])[1]
            ph = np.r_[robot.momentum(res.q[k], res.v[k])]
            pb, hb = robot.body_momenta(res.q[k], res.v[k])
            # conserved to RK4's truncation (it falls as dt^4: about 1e-7 of the scale here)
            assert np.abs(ph).max() < 1e-5 * (np.abs(pb).sum() + np.abs(hb).sum())
            pred = gj.J[:3] @ res.v[k][6:]
            np.testing.assert_allclose(xdot, pred + gj.momentum_map[:3] @ ph, rtol=0, atol=1e-12 * np.abs(pred).max())
            fd = (-pos[k + 2] + 8 * pos[k + 1] - 8 * pos[k - 1] + pos[k - 2]) / (12 * dt)
            worst = max(worst, np.abs(fd - pred).max() / np.abs(pred).max())
        fd_error.append(worst)
    # the five-point difference of the sampled positions converges to J* v_m at 4th order (measured
    # 3.0e-6, then 1.9e-7: a factor 15.7 for half the step)
    assert fd_error[1] < fd_error[0] / 8 and fd_error[1] < 2e-6, fd_error
    # the flexible rates move the end point too: their columns are not zero
    assert np.abs(gj0.flexible[:3]).max() > 1e-2


def test_momentum_matrix_and_errors():
    robot = flexspace.preset("paper")
    q = bent_pose(robot)
    H = momentum_matrix(robot, q)
    v = np.random.default_rng(1).normal(size=robot.nv)
    np.testing.assert_allclose(H @ v, np.r_[robot.momentum(q, v)], rtol=1e-12, atol=1e-12)
    body = dict(name="arm", type="rigid", mass=2.0, com=[0.5, 0.0, 0.0], inertia=[0.01, 0.1, 0.1])
    fixed = robot_from_dict(dict(name="fixed", bodies=[body], joints=[
        dict(name="j", type="revolute", child="arm", at=[0.0, 0.0, 0.0], axis=[0.0, 0.0, 1.0])]))
    with pytest.raises(flexspace.ModelError, match="no free-floating base"):
        generalized_jacobian(fixed, "arm", [1.0, 0.0, 0.0], fixed.neutral())
