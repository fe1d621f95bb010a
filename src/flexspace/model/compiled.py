"""Flat arrays the compiled kernels work on (Pinocchio's Model / Data split).

``ModelArrays`` describes the kinematic tree and never changes during a run;
``Workspace`` holds every buffer an evaluation writes, allocated once. Both are plain
namedtuples of NumPy arrays so that Numba compiles the kernels once for all robots.

Tree bodies are numbered so that a parent precedes its children. Each tree body ``i``
has one inboard joint with ``nj[i]`` velocity coordinates (6 free, 1 revolute,
0 fixed) followed by its ``ns[i]`` modal coordinates: ``y_i = [q_i, a_i]`` as in the
paper (§2.3). Arrays are padded to ``S`` modes and ``D = 6 + S`` body velocity rows.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

FREE, REVOLUTE, FIXED = 0, 1, 2
GN_POINTS = 16  # Gauss points of the foreshortening's modal mass (invariants.GeometricStiffening.Gn)

ModelArrays = namedtuple(
    "ModelArrays",
    [
        # topology and coordinates
        "parent", "jtype", "axis", "nj", "ns", "vstart", "qstart", "nv", "nq",
        # joint frame on the parent (marker Q): position, orientation, mode shapes
        "q_pos", "q_rot", "q_phi", "q_psi",
        # its axial foreshortening -1/2 a^T q_G a along the inboard body's x (geometric stiffening; zero without)
        "q_G",
        # attachment on the child (marker P)
        "p_pos", "p_rot", "p_phi", "p_psi",
        # inertia invariants (see model/invariants.py)
        "mass", "S0", "S1", "I0", "P", "Q", "Sr0", "Sr1", "JPsi", "Me",
        # foreshortening invariants (geometric stiffening, invariants.GeometricStiffening; zero without):
        # Gm, Gx (s x s), the scaled slope grams Gn (GN_POINTS x s x s) and shapes Pn (GN_POINTS x 3 x s)
        # at Gauss points, a per-body flag geo (1: on)
        "Gm", "Gx", "Gn", "Pn", "geo",
        # elastic and damping terms: modal K_a, C_a; joint spring on the joint coordinate
        "Ka", "Ca", "jk", "jc",
        # environment and constant loads (absolute frame), each at a body marker
        "gravity", "load_body", "load_pos", "load_phi", "load_psi", "load_force", "load_torque",
        # joint output frame: rotation from the joint frame to the frame with x = axis
        "out_rot",
        # joint friction: tree body whose inboard joint carries it, its slip coordinate in v,
        # law code and parameters (columns FR_* below); per tree body its friction index or -1
        "fr_body", "fr_v", "fr_law", "fr_par", "fr_of_body",
    ],
)

LAW_CODES = {"coulomb": 0, "adams": 1, "tanh": 2, "stribeck": 3, "lugre": 4}
(FR_MUS, FR_MUD, FR_VS, FR_RN, FR_RP, FR_RB, FR_PRELOAD, FR_USE_PRE, FR_USE_FORCE, FR_USE_BEND,
 FR_VISC, FR_VSTR, FR_SIG0, FR_SIG1, FR_STICK, FR_VSTICK) = range(16)
N_FR_PAR = 16
# rows of Workspace.fvec: the friction loop's per-joint vectors
FV_T, FV_TN, FV_SDD0, FV_SGN, FV_COEF, FV_R, FV_DT, FV_B, FV_X, FV_TB = range(10)
N_FV = 10

Workspace = namedtuple(
    "Workspace",
    [
        # kinematics (kinematics.py): T_ij as d = r_i - r_j and the inboard modal columns TQ,
        # the top six rows of U_i, connection-point mode shapes in the absolute frame (columns
        # stored as rows: U[i, c] is column c)
        "r", "A", "AF", "rhoQ", "rhoP", "vel", "d", "TQ", "U", "beta", "EQ", "PhiQ", "EP", "PhiP",
        # body terms, composite recursion and system matrices (bodies.py, system.py)
        "gacc", "Mw", "bw", "fw", "Mhat", "Bhat", "acc", "Fhat", "Z", "z", "L", "rhs", "X",
        # 3x3 and 3 x S scratch of the kernels
        "R33", "R3S", "RS", "RSS",
        # friction loop (friction.py): per friction joint k (fD: Z^-1 e_k as row k); fresp[0] is 1
        # when fD, fG, fC hold the unit responses of the current articulated factors
        "fW0", "fW", "fC", "fD", "fG", "fT", "fWprev", "fstate", "fresp",
        # its scratch: joint-frame rotations, per-joint vectors (columns FV_*), trial loads and
        # load gradients, a small system, a held-joint index; per unit friction torque the body
        # accelerations and the articulated bias at the friction bodies
        # (articulated.articulated_unit_responses); the applied forces with the base friction
        # torques, and the change of y_ddot, v_dot_i and p^A_i from the base (matrix-free loop)
        "fR", "fvec", "fWt", "fgrad", "fA", "fidx", "fstate_k", "facc", "fpA", "fu", "fdy", "fdacc", "fdp",
        # articulated-body pass (articulated.py): I^A, p^A, the Cholesky factor L of D, and for
        # the forward passes K = H D^-1 per body (columns as rows) and x~ = D^-1 (u - H^T beta);
        # 6 x 6 scratch
        "IA", "pA", "LA", "GA", "xA", "SA",
    ],
)


def workspace(m: ModelArrays) -> Workspace:
    """Allocate the buffers for one evaluation of model ``m``."""
    nb = m.parent.size
    S = m.S1.shape[2]
    D = 6 + S
    nv = int(m.nv)
    nf = m.fr_body.size
    return Workspace(
        r=np.zeros((nb, 3)), A=np.zeros((nb, 3, 3)), AF=np.zeros((nb, 3, 3)),
        rhoQ=np.zeros((nb, 3)), rhoP=np.zeros((nb, 3)), vel=np.zeros((nb, D)),
        d=np.zeros((nb, 3)), TQ=np.zeros((nb, S, 6)), U=np.zeros((nb, D, 6)), beta=np.zeros((nb, D)),
        EQ=np.zeros((nb, S, 3)), PhiQ=np.zeros((nb, S, 3)), EP=np.zeros((nb, S, 3)), PhiP=np.zeros((nb, S, 3)),
        gacc=np.zeros((nb, D)), Mw=np.zeros((nb, D, D)), bw=np.zeros((nb, D)),
        fw=np.zeros((nb, D)), Mhat=np.zeros((nb, D, D)), Bhat=np.zeros((nb, D)),
        acc=np.zeros((nb, D)), Fhat=np.zeros((nb, D)), Z=np.zeros((nv, nv)),
        z=np.zeros(nv), L=np.zeros((nv, nv)), rhs=np.zeros(nv), X=np.zeros((D, D)),
        R33=np.zeros((4, 3, 3)), R3S=np.zeros((2, 3, S)), RS=np.zeros((2, S)), RSS=np.zeros((S, S)),
        fW0=np.zeros((nf, 6)), fW=np.zeros((nf, 6)), fC=np.zeros((nf, nf, 6)), fD=np.zeros((nf, nv)),
        fG=np.zeros((nf, nf)), fT=np.zeros(nf), fWprev=np.zeros((nf, 6)),
        fstate=np.zeros(nf, np.int64), fresp=np.zeros(1, np.int64),
        fR=np.zeros((nf, 3, 3)), fvec=np.zeros((N_FV, nf)), fWt=np.zeros((nf, 6)), fgrad=np.zeros((nf, 6)),
        fA=np.zeros((nf, nf + 1)), fidx=np.zeros(nf, np.int64), fstate_k=np.zeros(nf, np.int64),
        facc=np.zeros((nf, nb, D)), fpA=np.zeros((nf, nf, 6)), fu=np.zeros(nv), fdy=np.zeros(nv),
        fdacc=np.zeros((nb, D)), fdp=np.zeros((nb, D)),
        IA=np.zeros((nb, D, D)), pA=np.zeros((nb, D)), LA=np.zeros((nb, D, D)), GA=np.zeros((nb, D, D)),
        xA=np.zeros((nb, D)), SA=np.zeros((3, 6, 6)),
    )
