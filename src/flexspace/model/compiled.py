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
GN_POINTS = 16  # at most this many Gauss points for the foreshortening's sums (invariants.GeometricStiffening.Gn)

ModelArrays = namedtuple(
    "ModelArrays",
    [
        # topology and coordinates
        "parent", "jtype", "axis", "nj", "ns", "vstart", "qstart", "nv", "nq",
        # joint frame on the parent (marker Q): position, orientation, mode shapes
        "q_pos", "q_rot", "q_phi", "q_psi",
        # its axial foreshortening -1/2 a^T q_G a along the inboard body's x and the section's twist
        # 1/2 a^T q_H a about it (geometric stiffening; zero without)
        "q_G", "q_H",
        # attachment on the child (marker P)
        "p_pos", "p_rot", "p_phi", "p_psi",
        # inertia invariants (see model/invariants.py)
        "mass", "S0", "S1", "I0", "P", "Q", "Sr0", "Sr1", "JPsi", "Me",
        # foreshortening invariants (geometric stiffening, invariants.GeometricStiffening; zero without):
        # Gm, Gx (s x s), the scaled slope grams Gn (GN_POINTS x s x s) and shapes Pn (GN_POINTS x 3 x s)
        # at Gauss points, per body geo: how many of those points it uses (0: no stiffening; invariants.
        # gauss_point_count); the curvature's quartic strain energy
        # 1/2 sum_r (a^T Ec_r a)^2 over the body's nEc factors
        "Gm", "Gx", "Gn", "Pn", "geo", "Ec", "nEc",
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
# rows of Workspace.fvec: the friction loop's per-joint vectors; FV_LOCK is the integrator's (friction.LOCK_*:
# a stick-slip joint's mode held over a step for event location), the loop only reads it
FV_T, FV_TN, FV_SDD0, FV_SGN, FV_COEF, FV_R, FV_DT, FV_B, FV_X, FV_TB, FV_LOCK = range(11)
N_FV = 11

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
        # the LuGre bristle states a call from Python gives (dynamics/arena.py; a run carries its own)
        "fzb",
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
        fstate=np.zeros(nf, np.int64), fresp=np.zeros(1, np.int64), fzb=np.zeros(nf),
        fR=np.zeros((nf, 3, 3)), fvec=np.zeros((N_FV, nf)), fWt=np.zeros((nf, 6)), fgrad=np.zeros((nf, 6)),
        fA=np.zeros((nf, nf + 1)), fidx=np.zeros(nf, np.int64), fstate_k=np.zeros(nf, np.int64),
        facc=np.zeros((nf, nb, D)), fpA=np.zeros((nf, nf, 6)), fu=np.zeros(nv), fdy=np.zeros(nv),
        fdacc=np.zeros((nb, D)), fdp=np.zeros((nb, D)),
        IA=np.zeros((nb, D, D)), pA=np.zeros((nb, D)), LA=np.zeros((nb, D, D)), GA=np.zeros((nb, D, D)),
        xA=np.zeros((nb, D)), SA=np.zeros((3, 6, 6)),
    )


# The kind and rank of every record field ("f2": float64, 2-d; "i0": an int64 scalar), for the
# flat arena below. pack() checks each array against it.
MODEL_SPEC = dict(
    parent="i1", jtype="i1", axis="f2", nj="i1", ns="i1", vstart="i1", qstart="i1", nv="i0", nq="i0",
    q_pos="f2", q_rot="f3", q_phi="f3", q_psi="f3", q_G="f3", q_H="f3", p_pos="f2", p_rot="f3", p_phi="f3", p_psi="f3",
    mass="f1", S0="f2", S1="f3", I0="f3", P="f4", Q="f5", Sr0="f3", Sr1="f4", JPsi="f3", Me="f3",
    Gm="f3", Gx="f3", Gn="f4", Pn="f4", geo="i1", Ec="f4", nEc="i1", Ka="f3", Ca="f3", jk="f1", jc="f1",
    gravity="f1", load_body="i1", load_pos="f2", load_phi="f3", load_psi="f3", load_force="f2", load_torque="f2",
    out_rot="f3", fr_body="i1", fr_v="i1", fr_law="i1", fr_par="f2", fr_of_body="i1",
)
WORKSPACE_SPEC = dict(
    r="f2", A="f3", AF="f3", rhoQ="f2", rhoP="f2", vel="f2", d="f2", TQ="f3", U="f3", beta="f2", EQ="f3",
    PhiQ="f3", EP="f3", PhiP="f3", gacc="f2", Mw="f3", bw="f2", fw="f2", Mhat="f3", Bhat="f2", acc="f2",
    Fhat="f2", Z="f2", z="f1", L="f2", rhs="f1", X="f2", R33="f3", R3S="f3", RS="f2", RSS="f2",
    fW0="f2", fW="f2", fC="f3", fD="f2", fG="f2", fT="f1", fWprev="f2", fstate="i1", fresp="i1", fzb="f1",
    fR="f3", fvec="f2", fWt="f2", fgrad="f2", fA="f2", fidx="i1", fstate_k="i1", facc="f3", fpA="f3",
    fu="f1", fdy="f1", fdacc="f2", fdp="f2", IA="f3", pA="f2", LA="f3", GA="f3", xA="f2", SA="f3",
)
MAX_RANK = 5
N_LAYOUT = 2 + MAX_RANK  # a layout row: offset, size, then the shape padded with 1
_ALIGN = 8  # every array starts on a 64-byte line

Arena = namedtuple("Arena", ["F", "I", "L"])
Arena.__doc__ = """The model and workspace of one robot as two flat buffers (Pinocchio's Model and
Data as one block each): ``F`` (T x nF float64) and ``I`` (T x nI int64) hold every field, row 0
the robot's own (its ``ModelArrays`` and ``Workspace`` are views into it), rows 1.. copies for
the threads of a batch; ``L`` (fields x N_LAYOUT) the offset, size and shape of each field, in
the order of ModelArrays then Workspace. A compiled entry takes three arrays instead of ~110,
which Numba unboxes one by one at every call from Python (dynamics/arena.py)."""


def pack(m: ModelArrays, w: Workspace, copies: int = 1) -> tuple[ModelArrays, Workspace, Arena]:
    """The arena of ``(m, w)`` and the records as views into its row 0."""
    layout, nf, ni = [], 0, 0
    items = [*zip(MODEL_SPEC.items(), m), *zip(WORKSPACE_SPEC.items(), w)]
    if len(items) != len(m) + len(w) or list(MODEL_SPEC) != list(m._fields) or list(WORKSPACE_SPEC) != list(w._fields):
        raise AssertionError("model/compiled.py: MODEL_SPEC / WORKSPACE_SPEC out of step with the record fields")
    for (name, kind), a in items:
        rank = int(kind[1])
        if rank == 0:
            layout.append([int(a), 0] + [1] * MAX_RANK)
            continue
        a = np.asarray(a)
        if a.ndim != rank or a.dtype != (np.float64 if kind[0] == "f" else np.int64):
            raise AssertionError(f"model/compiled.py: field {name} is {a.dtype} {a.ndim}-d, the spec says {kind}")
        off = nf if kind[0] == "f" else ni
        off = -(-off // _ALIGN) * _ALIGN
        layout.append([off, a.size] + list(a.shape) + [1] * (MAX_RANK - rank))
        if kind[0] == "f":
            nf = off + a.size
        else:
            ni = off + a.size
    F = np.zeros((copies, max(nf, 1)))
    I = np.zeros((copies, max(ni, 1)), np.int64)
    views = []
    for ((name, kind), a), row in zip(items, layout):
        rank = int(kind[1])
        if rank == 0:
            views.append(a)
            continue
        buf = F if kind[0] == "f" else I
        v = buf[0, row[0]:row[0] + row[1]].reshape(row[2:2 + rank])
        v[...] = a
        views.append(v)
    F[1:] = F[0]
    I[1:] = I[0]
    nm = len(m)
    return ModelArrays(*views[:nm]), Workspace(*views[nm:]), Arena(F, I, np.array(layout, np.int64))


def unpack_source() -> str:
    """Source of dynamics/_unpack.py: one view of ``F`` or ``I`` per record field
    (jit.c_view),
    in the order of the specs (tests/test_arena.py checks the file is this text;
    write it with ``scripts/make_unpack.py``)."""
    lines = ['"""Generated by flexspace.model.compiled.unpack_source() from model/compiled.py\'s field',
             'specs; do not edit (tests/test_arena.py checks it is up to date)."""', "",
             "from numba import njit", "", "from flexspace.dynamics.jit import c_view",
             "from flexspace.model.compiled import ModelArrays, Workspace", "", "",
             '@njit(cache=True, inline="always")', "def unpack(F, I, L):",
             '    """The model and workspace records as views into one row of an arena (``F``, ``I``: 1-d)."""']
    k = 0
    for rec, spec in (("ModelArrays", MODEL_SPEC), ("Workspace", WORKSPACE_SPEC)):
        lines.append(f"    {'m' if rec == 'ModelArrays' else 'w'} = {rec}(")
        for name, kind in spec.items():
            rank = int(kind[1])
            buf = "F" if kind[0] == "f" else "I"
            if rank == 0:
                expr = f"L[{k}, 0]"
            else:
                shape = ", ".join(f"L[{k}, {2 + d}]" for d in range(rank))
                expr = f"c_view({buf}, L[{k}, 0], ({shape},))"
            lines.append(f"        {name}={expr},")
            k += 1
        lines.append("    )")
    lines += ["    return m, w", ""]
    return "\n".join(lines)


def write_unpack() -> None:
    """Write dynamics/_unpack.py from the specs (scripts/make_unpack.py)."""
    from pathlib import Path

    (Path(__file__).parents[1] / "dynamics" / "_unpack.py").write_text(unpack_source())
