"""Kernels called from Python with the robot as one flat arena (model/compiled.py ``Arena``).

Numba unboxes a namedtuple argument field by field at every call from Python (~0.8 us an array
here): the model and workspace records, ~110 arrays, cost 60-80 us a call, ten times the
forward dynamics they carry. These entries take the arena's three buffers instead and rebuild
the records inside (:func:`flexspace.dynamics._unpack.unpack`, generated from the field specs by
:func:`flexspace.model.compiled.unpack_source`: views built in place by
:func:`flexspace.dynamics.jit.c_view`, no copies, no reference counts, and none at all for the
fields a kernel does not read), so a call from Python costs the dispatch of ten arrays.

- :func:`solve`: forward dynamics with or without the friction loop (friction.friction_solve),
  the input checks (finite numbers, non-zero base quaternions) and the per-joint friction
  outputs, in one call.
- :func:`solve_rows`: the same over a leading axis of states, without the GIL: Robot._solve_batch
  splits the states between threads, each on its own copy of the arena (rows of ``F`` and ``I``),
  with the per-joint outputs of each row when asked (Robot.friction_dynamics_batch).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from flexspace.dynamics._unpack import unpack
from flexspace.dynamics.friction import INFO_STATUS, NOT_SPD, FrictionOptions, friction_outputs, friction_solve
from flexspace.model.compiled import FREE

# solve's return codes
SOLVED, BAD_INPUT, NOT_POSITIVE_DEFINITE = 0, 1, 2
# rows of the options array: friction mode, loop tolerance, loop iteration cap, fresh start (1: the
# loop starts from zero torques, zero bristle states and zero lagged loads; 0: from the workspace's)
OPT_MODE, OPT_TOL, OPT_MAXIT, OPT_FRESH = 0, 1, 2, 3
# opts[OPT_FRESH]: 0 the loop starts from the workspace's state as it is; START_ZERO from zero torques,
# bristle states and lagged loads; START_FROM_OUT the same but the torques from fout's first column (the
# solution a caller passes back, Robot.friction_dynamics(out=...): a loop over nearby states)
START_ZERO, START_FROM_OUT = 1.0, 2.0
N_OPT = 4
# columns of solve's outputs per friction joint: friction.friction_outputs' 7, then the joint's wrench (6)
WRENCH_COLUMN = 7
N_SOLVE_OUTPUTS = WRENCH_COLUMN + 6


MAX_INPUT = 1e15  # model/schema.py MAX_MAGNITUDE: beyond it (or NaN, inf) an input is refused


@njit(cache=True, inline="always")
def _finite(x):
    for r in range(x.size):
        if not abs(x[r]) <= MAX_INPUT:  # also False for NaN
            return False
    return True


@njit(cache=True, inline="always")
def _inputs_finite(m, q, v, u):
    """False when q, v or u holds a NaN, inf or a number beyond MAX_INPUT, or a base quaternion is
    (nearly) zero."""
    if not (_finite(q) and _finite(v) and _finite(u)):
        return False
    for i in range(m.parent.size):
        if m.jtype[i] == FREE:
            s = m.qstart[i] + 3
            if q[s] * q[s] + q[s + 1] * q[s + 1] + q[s + 2] * q[s + 2] + q[s + 3] * q[s + 3] < 1e-18:
                return False
    return True


@njit(cache=True, _nrt=False)
def solve(F, I, L, q, v, u, opts, ydd, info, fout):
    """Forward dynamics ``y_ddot`` (eq. 97, with the friction loop unless ``opts[OPT_MODE]`` is
    OFF) at ``(q, v)`` for applied forces ``u``, on the arena row ``(F, I)``; the bristle states
    are the workspace's ``fzb`` (zeroed first, with the loop's start, when ``opts[OPT_FRESH]``; the
    loop's torques then start from zero, or with START_FROM_OUT from ``fout``'s torque column where it is
    finite).
    Fills ``ydd``, ``info`` (friction.N_INFO) and, when it has rows, ``fout`` (n_friction x
    N_SOLVE_OUTPUTS: friction_outputs, then from WRENCH_COLUMN the joint's wrench). Returns
    SOLVED, BAD_INPUT (nothing computed) for a non-finite input or a zero base quaternion, or
    NOT_POSITIVE_DEFINITE (Z, also ``info[INFO_STATUS]``)."""
    m, w = unpack(F, I, L)
    if not _inputs_finite(m, q, v, u):
        return BAD_INPUT
    if opts[OPT_FRESH] != 0.0:
        from_out = opts[OPT_FRESH] == START_FROM_OUT and fout.shape[0] == w.fT.size
        for k in range(w.fT.size):
            w.fT[k] = fout[k, 0] if from_out and np.isfinite(fout[k, 0]) else 0.0
            w.fzb[k] = 0.0
            for c in range(6):
                w.fWprev[k, c] = 0.0
    fopt = FrictionOptions(int(opts[OPT_MODE]), opts[OPT_TOL], int(opts[OPT_MAXIT]))
    friction_solve(m, w, q, v, u, w.fzb, fopt, ydd, info)
    if info[INFO_STATUS] == NOT_SPD:
        return NOT_POSITIVE_DEFINITE
    if fout.shape[0] > 0:
        _joint_outputs(m, w, v, fout)
    return SOLVED


@njit(cache=True, inline="always")
def _joint_outputs(m, w, v, fout):
    """``fout`` (n_friction x N_SOLVE_OUTPUTS): friction.friction_outputs, then the joint's wrench."""
    friction_outputs(m, w, v, fout)
    for k in range(fout.shape[0]):
        for c in range(6):
            fout[k, WRENCH_COLUMN + c] = w.fW[k, c]


# (Not a prange loop: Numba compiled the parfor's body as a second function with the whole friction loop
# linked in, 50 s of first compile; threads of Python, each calling this with the GIL released, run as
# fast.)
@njit(cache=True, nogil=True)
def solve_rows(F, I, L, Q, V, U, opts, Ydd, info, fout):
    """:func:`solve` for every row of ``Q``, ``V``, ``U`` into the rows of ``Ydd``, ``info`` and, when
    it has rows, ``fout`` (N x n_friction x N_SOLVE_OUTPUTS, as :func:`solve`'s), on the arena row
    ``F``, ``I`` (a thread's own copy: Robot._solve_batch runs one call per thread on its share of the
    rows, the GIL released). Each friction loop starts from zero torques and zero bristle states (the
    rows are independent states). ``info[r, INFO_STATUS]`` is -1 for a row with non-finite input."""
    m, w = unpack(F, I, L)
    fopt = FrictionOptions(int(opts[OPT_MODE]), opts[OPT_TOL], int(opts[OPT_MAXIT]))
    for r in range(Q.shape[0]):
        if not _inputs_finite(m, Q[r], V[r], U[r]):
            info[r, INFO_STATUS] = -1.0
            continue
        for k in range(w.fT.size):
            w.fT[k] = 0.0
            w.fzb[k] = 0.0
        friction_solve(m, w, Q[r], V[r], U[r], w.fzb, fopt, Ydd[r], info[r])
        if fout.shape[0] > 0 and info[r, INFO_STATUS] != NOT_SPD:
            _joint_outputs(m, w, V[r], fout[r])
