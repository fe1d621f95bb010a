"""The generalized Jacobian of a free-floating flexible robot (Umetani and Yoshida, 1989), and the
reaction null space (Nenchev, Yoshida and Umetani).

With no external force the system momentum ``[p; h_c] = H(q) v`` (linear, and angular about the mass
centre; absolute frame) is conserved. Split the speeds into the free base's twist ``v_b`` (its origin
velocity and angular velocity, absolute frame) and everything else ``v_m`` (motor-side joint rates
theta_dot-, the Spong joints' deflection rates theta_dot+, the links' modal rates a_dot):

    H_b v_b + H_m v_m = [p0; h0]  ->  v_b = H_b^-1 ([p0; h0] - H_m v_m)

and a point's velocity ``x_dot = J_b v_b + J_m v_m`` becomes

    x_dot = J* v_m + J_b H_b^-1 [p0; h0],   J* = J_m - J_b H_b^-1 H_m        (the generalized Jacobian)

(at zero momentum, the usual case, the second term vanishes; ``momentum_map`` = J_b H_b^-1 keeps it).

J* has one column per coordinate of ``v_m``: the joint columns (what a joint rate does with the
flexible rates at zero) and the flexible columns (what link vibration and joint deflection do to the
end effector, the "flexible coordinates' contribution"). ``H`` and ``J`` are linear in v, so their
columns are the robot's own momentum and point velocity for unit speeds: exact, no differences.

The reaction null space: the base's angular velocity is ``omega_b = G v_m`` (rows 3-5 of
``-H_b^-1 H_m``); joint rates ``theta_dot`` (motor rates, flexible rates zero) in the null space of
``G[:, joints]`` leave the base attitude unchanged. :func:`reaction_null_space` gives an orthonormal
basis of it (SVD), and for the flexible rates ``G[:, flexible]``, what vibration does to the base.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexspace.analysis import checks
from flexspace.errors import ModelError
from flexspace.model.compiled import FREE
from flexspace.robot import Robot


@dataclass
class GeneralizedJacobian:
    """``J`` (6 x n_m: point linear velocity (m/s), then the body's angular velocity (rad/s), absolute
    frame, per unit rate of each coordinate of ``labels``) at zero system momentum; ``base_map``
    (6 x n_m): the base twist ``v_b = base_map v_m`` it implies; ``joint_columns`` and
    ``flexible_columns``: indices into ``labels`` of the motor-side joint rates and of the
    flexible rates (deflections and modes); ``momentum_matrix``: H (6 x nv)."""

    J: np.ndarray
    base_map: np.ndarray
    labels: list
    joint_columns: np.ndarray
    flexible_columns: np.ndarray
    momentum_matrix: np.ndarray
    point_jacobian: np.ndarray  # the ordinary Jacobian over all of v (6 x nv)
    momentum_map: np.ndarray  # J_b H_b^-1 (6 x 6): the point's velocity per unit system momentum [p; h_c]

    @property
    def joints(self) -> np.ndarray:
        """J* on the joint rates (6 x n_joints), flexible rates zero."""
        return self.J[:, self.joint_columns]

    @property
    def flexible(self) -> np.ndarray:
        """J* on the flexible rates (6 x n_flexible): the end effector's motion from vibration."""
        return self.J[:, self.flexible_columns]


def _configuration(robot: Robot, q) -> np.ndarray:
    """``q`` checked (nq finite real numbers, unit quaternions: a Jacobian is of a pose); None is an
    error here, as ``q`` is a required argument."""
    if q is None:
        raise ModelError(f"q: expected {robot.nq} numbers (the configuration), got None; robot.neutral() is the "
                         "zero pose")
    return checks.operating_q(robot, q)


def _free_base(robot: Robot) -> int:
    roots = [i for i in range(len(robot.bodies)) if robot.model.jtype[i] == FREE and robot.model.parent[i] < 0]
    if not roots:
        raise ModelError("generalized Jacobian: the robot has no free-floating base (root joint type 'free'); "
                         "with a fixed base the ordinary Jacobian is the map")
    return roots[0]


def momentum_matrix(robot: Robot, q) -> np.ndarray:
    """``H`` (6 x nv): ``[p; h_c] = H v`` (kg m/s, kg m^2/s per unit speed; absolute frame, angular
    about the mass centre)."""
    q = _configuration(robot, q)
    H = np.empty((6, robot.nv))
    e = np.zeros(robot.nv)
    for k in range(robot.nv):
        e[k] = 1.0
        p, h = robot.momentum(q, e)
        H[:3, k], H[3:, k] = p, h
        e[k] = 0.0
    return H


def point_jacobian(robot: Robot, body: str, at, q) -> np.ndarray:
    """6 x nv: the linear velocity of point ``at`` of ``body`` and the angular velocity of the body's
    frame (its floating frame for a flexible body), per unit speed, absolute frame."""
    q = _configuration(robot, q)
    checks.point_in_range(at, f"point({body!r}, at)")
    i = robot.body_index(body)
    J = np.empty((6, robot.nv))
    e = np.zeros(robot.nv)
    for k in range(robot.nv):
        e[k] = 1.0
        J[:3, k] = robot.point(body, at, q, e)[1]
        J[3:, k] = robot.body_velocities(q, e)[i, 3:6]
        e[k] = 0.0
    return J


def generalized_jacobian(robot: Robot, body: str, at, q) -> GeneralizedJacobian:
    """J* of point ``at`` (``[x, y, z]`` in the body frame, m, or ``"tip"`` / a node name) of
    ``body`` at configuration ``q``, at zero momentum (module docstring)."""
    q = _configuration(robot, q)
    b = _free_base(robot)
    vb = int(robot.model.vstart[b])
    base = np.arange(vb, vb + 6)
    rest = np.array([k for k in range(robot.nv) if not vb <= k < vb + 6], dtype=int)
    H = momentum_matrix(robot, q)
    Jp = point_jacobian(robot, body, at, q)
    base_map = -np.linalg.solve(H[:, base], H[:, rest])
    J = Jp[:, rest] + Jp[:, base] @ base_map
    momentum_map = np.linalg.solve(H[:, base].T, Jp[:, base].T).T
    labels = [robot.v_labels[k] for k in rest]
    pos = {int(k): c for c, k in enumerate(rest)}
    joint_cols = np.array([pos[j.motor_v] for j in robot.joints], dtype=int)
    flex_cols = np.array([c for c in range(rest.size) if c not in set(joint_cols.tolist())], dtype=int)
    return GeneralizedJacobian(J, base_map, labels, joint_cols, flex_cols, H, Jp, momentum_map)


def reaction_null_space(robot: Robot, q, tol: float = 1e-10):
    """``(N, G_j, G_f)``: an orthonormal basis ``N`` (n_joints x k) of the joint rates (motor-side,
    flexible rates zero) that leave the base's angular velocity zero at zero momentum; ``G_j``
    (3 x n_joints) and ``G_f`` (3 x n_flexible): the base angular velocity per unit joint rate and
    per unit flexible rate. Singular values below ``tol`` times the largest count as zero."""
    if isinstance(tol, bool) or not isinstance(tol, (int, float, np.floating)) or not 0.0 < float(tol) < 1.0:
        raise ModelError(f"reaction_null_space: tol must be a number in (0, 1) (relative to the largest singular "
                         f"value), not {tol!r}")
    gj = generalized_jacobian(robot, robot.bodies[_free_base(robot)], [0.0, 0.0, 0.0], q)
    G = gj.base_map[3:6]
    Gj, Gf = G[:, gj.joint_columns], G[:, gj.flexible_columns]
    _, s, Vt = np.linalg.svd(Gj)
    rank = int(np.sum(s > tol * max(s.max(), 1e-300)))
    return Vt[rank:].T, Gj, Gf
