"""Prescribed motion: coordinates whose acceleration is imposed, and the generalized forces that
impose it (an ADAMS joint motion; Featherstone's hybrid dynamics), compiled.

The coordinates ``p`` (indices into v) follow a given ``y_ddot_p = a_p``. The forces
``lambda`` acting on them are the unknowns:

    Z y_ddot = z + f_s + u + E_p lambda + f_f,     E_p^T y_ddot = a_p

For a fixed friction torque the acceleration is affine in ``lambda`` with the sensitivity
``G = E_p^T Z^-1 E_p`` (two frictionless articulated solves per coordinate give its columns
exactly), so Newton's step ``lambda += G^-1 (a_p - E_p^T y_ddot)`` solves it in one step without
friction. With friction the loads, and so the friction torques, also depend on ``lambda``: the
same step is repeated on the full friction solve until the imposed accelerations hold to the
friction tolerance (a few steps: the friction is a small part of the force). The friction loop
of every step starts from the last one's torques.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from flexspace.dynamics.friction import INFO_ITER, INFO_STATUS, NOT_SPD, _solve_small, friction_solve
from flexspace.dynamics.jit import internal
from flexspace.dynamics.system import forward_solve

# index: v indices of the prescribed coordinates; acc: their accelerations (set by the caller);
# force: the forces lambda (warm start in, solution out); sens (n x n): G; scratch: aug (n x n+1),
# step (n), resp, base, du (nv)
Prescribed = namedtuple("Prescribed", ["index", "acc", "force", "sens", "aug", "step", "resp", "base", "du"])

MAX_NEWTON = 30
MOTION_NOT_MET = 3  # info status (after friction's OK, NOT_CONVERGED, NOT_SPD): Newton stalled above tolerance
STALL_TOL = 1e-9  # a stalled iteration is accepted when the imposed accelerations hold to this, relative


def prescribed(index, nv: int) -> Prescribed:
    """A :data:`Prescribed` record for the v indices ``index`` of a model with ``nv`` speeds."""
    index = np.asarray(index, np.int64).reshape(-1)
    n = index.size
    return Prescribed(index=index, acc=np.zeros(n), force=np.zeros(n), sens=np.zeros((n, n)),
                      aug=np.zeros((n, n + 1)), step=np.zeros(n), resp=np.zeros(nv), base=np.zeros(nv),
                      du=np.zeros(nv))


@internal
def _sensitivity(m, w, q, v, p):
    """``G = E_p^T Z^-1 E_p`` into ``p.sens`` by the difference of frictionless solves."""
    n = p.index.size
    for r in range(p.du.size):
        p.du[r] = 0.0
    if not forward_solve(m, w, q, v, p.du, p.base):
        return False
    for c in range(n):
        p.du[p.index[c]] = 1.0
        ok = forward_solve(m, w, q, v, p.du, p.resp)
        p.du[p.index[c]] = 0.0
        if not ok:
            return False
        for r in range(n):
            p.sens[r, c] = p.resp[p.index[r]] - p.base[p.index[r]]
    return True


@njit(cache=True, _nrt=False)
def prescribed_solve(m, w, q, v, u, zb, opts, p, ydd, info):
    """Forward dynamics with the coordinates ``p.index`` at the accelerations ``p.acc``: fills
    ``ydd`` (``ydd[p.index] = p.acc`` to 1e-13 of the largest of them and of ``|ydd|``, or to
    STALL_TOL of it where Newton stalls at the round-off of an ill-conditioned Z), the forces into ``p.force`` and adds
    them to ``u`` (so ``u`` holds every applied force); friction (``opts``: friction.FrictionOptions)
    as :func:`friction.friction_solve`, whose ``info`` it returns (the iteration count summed over
    the Newton steps). Returns False if a solve failed (Z not positive definite: status NOT_SPD) or
    Newton did not converge (status MOTION_NOT_MET)."""
    n = p.index.size
    lam = p.force
    for k in range(n):
        u[p.index[k]] += lam[k]
    iters = 0.0
    scale = 1.0
    for k in range(n):
        scale = max(scale, abs(p.acc[k]))
    have_sens = False
    last = np.inf
    for it in range(MAX_NEWTON):
        friction_solve(m, w, q, v, u, zb, opts, ydd, info)
        iters += info[INFO_ITER]
        if info[INFO_STATUS] == NOT_SPD:
            return False
        worst = 0.0
        big = scale  # the round-off of a solve is relative to its largest acceleration, not the imposed ones
        for k in range(ydd.size):
            big = max(big, abs(ydd[k]))
        for k in range(n):
            worst = max(worst, abs(p.acc[k] - ydd[p.index[k]]))
        # converged, or stalled at the round-off of an ill-conditioned Z (the floor is about
        # cond(Z) eps |ydd|: 1e-11 relative for a light hub carrying a long beam)
        if worst <= 1e-13 * big or (worst > 0.5 * last and worst <= STALL_TOL * big):
            info[INFO_ITER] = iters
            return True
        last = worst
        if not have_sens:  # overwrites the workspace: the next friction solve refills it
            if not _sensitivity(m, w, q, v, p):
                info[INFO_STATUS] = NOT_SPD
                return False
            have_sens = True
        for r in range(n):
            for c in range(n):
                p.aug[r, c] = p.sens[r, c]
            p.aug[r, n] = p.acc[r] - ydd[p.index[r]]
        if not _solve_small(p.aug, n, p.step):
            info[INFO_STATUS] = MOTION_NOT_MET
            return False
        for k in range(n):
            lam[k] += p.step[k]
            u[p.index[k]] += p.step[k]
    info[INFO_ITER] = iters
    info[INFO_STATUS] = MOTION_NOT_MET
    return False
