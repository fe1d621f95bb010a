"""Joint reaction wrenches (paper §2.5, eqs. 66-89), compiled.

The wrench joint ``i`` transmits is the sum, over the subtree it carries, of inertia
minus applied forces: the force and moment rows of the backward-pass sums ``F^_i``
(system.recursive_inverse_dynamics). This is the paper's body-by-body solution of
eqs. (77)-(88) done exactly: the rigid-body rows of each body's equations determine the
six wrench components, so no pseudo-inverse (eq. 77) is needed.

Output per tree joint, in the joint frame at ``P_i`` whose x axis is the joint axis
(Fig. 6, frame O_r-X_rY_rZ_r): ``[F_x, F_y, F_z, T_x, T_y, T_z]``, the wrench the
inboard side exerts on the outboard side. ``F_x`` is the axial force, ``(F_y, F_z)``
the radial force, ``T_x`` the torque about the axis (drive, spring or friction) and
``(T_y, T_z)`` the bending moment.
"""

from __future__ import annotations

from numba import njit

from flexspace.dynamics.jit import internal
from flexspace.dynamics.rotations import cross3, mm3_into, put3, sub3, tmatvec3, vec3


@njit(cache=True, inline="always")
def joint_frame(m, w, i, R):
    """Rotation (into ``R``) from the output frame of tree body ``i``'s inboard joint, whose
    x axis is the joint axis, to the absolute frame, after the kinematics."""
    mm3_into(w.AF[i], m.out_rot[i], R)


@njit(cache=True, inline="always")
def wrench_in_joint_frame(R, rhoP, F6, out):
    """The joint wrench (N, N m) in the frame ``R`` (from :func:`joint_frame`) of the
    subtree force ``F6`` (force, moment about the body origin: rows 0-5 of ``F^_i``), with
    ``rhoP`` the joint point's offset from the body origin; linear in ``F6``."""
    wrench_of_force_moment(R, rhoP, vec3(F6), vec3(F6, 3), out)


@njit(cache=True, inline="always")
def wrench_of_force_moment(R, rhoP, F, M0, out):
    """:func:`wrench_in_joint_frame` of the force ``F`` and moment ``M0`` about the body
    origin, given as 3-tuples."""
    M = sub3(M0, cross3(rhoP, F))  # moment about the joint point P_i
    put3(out, 0, tmatvec3(R, F))
    put3(out, 3, tmatvec3(R, M))


@internal(llvm_inline=True)
def joint_wrench(m, w, i, out):
    """Wrench (N, N m) the inboard joint of tree body ``i`` transmits, in its output frame."""
    joint_frame(m, w, i, w.R33[0])
    wrench_in_joint_frame(w.R33[0], w.rhoP[i], w.Fhat[i], out)


@njit(cache=True, _nrt=False)
def joint_wrenches(m, w, out):
    """Fill ``out`` (n_bodies x 6) with every inboard joint's wrench in its joint frame."""
    for i in range(m.parent.size):
        joint_wrench(m, w, i, out[i])
