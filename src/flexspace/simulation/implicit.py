"""Compiled implicit integrators for stiff flexible models (issue 18 item 2): generalized-alpha, Radau IIA.

The method of Chung & Hulbert (1993) in the form of Arnold & Bruls (2007) for the second-order
ODE ``y_ddot = F(t, q, v)`` of the forward dynamics (``Z y_ddot = z + f_s + f_e`` with the
load-friction loop inside, friction.friction_solve), on the Lie group of the free base's attitude
(Bruls, Cardona & Arnold 2012). Per step ``h`` from ``(q_n, v_n, xdd_n, a_n)``:

    (1 - alpha_m) a_{n+1} + alpha_m a_n = (1 - alpha_f) xdd_{n+1} + alpha_f xdd_n
    Delta   = h v_n + h^2 (1/2 - beta) a_n + h^2 beta a_{n+1}       (in v coordinates)
    q_{n+1} = q_n (+) Delta                                       (exp map on the attitude)
    v_{n+1} = v_n + h (1 - gamma) a_n + h gamma a_{n+1}
    xdd_{n+1} = F(t_{n+1}, q_{n+1}, v_{n+1})

with ``a`` the algorithmic acceleration and ``xdd`` the true one. From the spectral radius at
infinity ``rho_inf`` in [0, 1] (Chung & Hulbert 1993, eq. 25):

    alpha_m = (2 rho_inf - 1) / (rho_inf + 1),  alpha_f = rho_inf / (rho_inf + 1),
    gamma = 1/2 + alpha_f - alpha_m,  beta = 1/4 (gamma + 1/2)^2

(second order for every rho_inf; rho_inf = 1: alpha_m = alpha_f = 1/2, a_n = xdd_n and the
scheme is the trapezoidal rule, no numerical damping).

Unknown: ``y = xdd_{n+1}``. Newton on ``r(y) = y - F(q_{n+1}(y), v_{n+1}(y))`` with the
iteration matrix ``S = dr/dy = I - beta' dF/dq - gamma' dF/dv``, ``beta' = h^2 beta (1 -
alpha_f)/(1 - alpha_m)``, ``gamma' = h gamma (1 - alpha_f)/(1 - alpha_m)``, formed by forward
differences of ``r`` itself: column ``j`` perturbs ``y_j`` by ``eps_j``, which moves ``q`` along
the tangent direction ``j`` through the same group map as the step and ``v_j`` by ``gamma'
eps_j`` (one evaluation per column). ``S`` is LU-factored (partial pivoting) and kept across
steps (modified Newton); it is formed again when the iteration contracts slower than
``opts.refresh`` or does not converge, at the current iterate.

That differenced ``S`` costs nv evaluations. With ``opts.matrix = MATRIX_STRUCTURAL`` (the default
of runs without friction, implicit_driver.newton_matrix_for) the matrix is instead the structural one
of flexible multibody codes: with ``F = Z^-1 (Q - K q - C
v)``, the terms that make the model stiff are the mass matrix ``Z`` (eq. 96), the modal stiffness and
damping of the flexible bodies and the Spong joints' springs and dampers (``K``, ``C``: constant,
``buf.Ks``, ``buf.Cs``), so ``S ~ Z^-1 (Z + beta' K + gamma' C)`` and the correction is ``dy = (Z +
beta' K + gamma' C)^-1 Z r``. What it leaves out (the dependence of ``Z`` and of the inertia forces on
``q``, the gyroscopic terms, geometric stiffening, friction) is of order ``beta' omega^2`` for the
robot's slow motions, so the iteration still converges, only not quadratically. Forming it costs one
evaluation (the composite-body ``Z`` at the iterate) and an LU factorisation. Newton's residual is
the same, so the converged step is the same as with the differenced matrix (to ``newton_tol``). When
a step does not converge with a new structural matrix, it is tried once more with the differenced
one, which is then kept while it contracts. Converged when ``max|dy|``, or the error left after it,
``theta / (1 - theta) max|dy|`` with ``theta`` the contraction of the step's last two corrections
(Hairer & Wanner, Solving ODEs II, IV.8), is at most ``tol max(max|y|, max|xdd_n|,
ACCELERATION_FLOOR / h^2)`` (the floor: at rest, with friction, the accelerations are round-off).

The first-order LuGre bristle states go with backward Euler in the same step: ``z_dot = v_s -
sigma0 |v_s| z / g(v_s)`` is affine in ``z``, so ``z_{n+1} = (z_n + h v_s) / (1 + h sigma0 |v_s| /
g(v_s))`` at ``v_s`` of ``v_{n+1}`` (L-stable; first order in ``z``).

Stick-slip events (``opts.events``, the default with the friction loop solved; _advance_events): the
Coulomb law's friction torque jumps where a slip rate passes zero and where a held joint breaks away,
so a fixed step across either is first order whatever the method. The step is therefore cut at each
event: over a piece of it every stick-slip joint's mode is locked (friction.LOCK_*: slipping in its
direction, or held), which makes the dynamics smooth, Newton converge and the event functions (the
locked slip rate ``d omega``, the margin ``mu_s L - |T|`` of a held joint) continuous; a piece over
which one changes sign is taken again to the earliest root (Illinois regula falsi, to LOCATE_TOL of
its change), where the joint stops (an internal impulse of the size of the location's error) and the
law decides at the event state whether it stays held or slips, and in which direction. The history
restarts there (``a_n = xdd_n``), as the accelerations jump. The step keeps the method's order.

Without events (``opts.events`` 0; lagged friction), as in rk4_segment: at each step start, friction joints that are held with a nonzero
slip rate, or whose slip rate changed sign over the last step, get it zeroed by an internal
impulse (friction.stick_impulse); after an impulse that changed a slip rate beyond the joint's
``stick_velocity`` the history restarts consistently (``a_n = xdd_n = F(q_n, v_n)``). A step
whose Newton iteration fails while a slipping joint's slip rate reaches the stick band or changes
sign inside it (Coulomb friction has no root there) is redone with those joints stopped at the step
start (impulse, restart).

Radau IIA (``opts.stages`` 2, ``simulate(method="radau3")``): the two-stage Radau IIA collocation method
(Hairer & Wanner, Solving ODEs II, IV.5; order 3, L-stable, stiffly accurate) in Nystrom form on the
same unknowns, one stage acceleration per stage: ``A_i = F(t_n + c_i h, Q_i, V_i)`` with ``V_i = v_n +
h sum_k a_ik A_k`` and ``Q_i = q_n (+) (c_i h v_n + h^2 sum_k (A^2)_ik A_k)`` (the attitude by
Runge-Kutta-Munthe-Kaas, _radau_stage); the end state is the last stage. Newton runs on the 2 nv stage
accelerations with the matrix ``I - h^2 A^2 (x) dF/dq - h A (x) dF/dv`` (differenced at the step's end)
or ``I (x) Z + h^2 A^2 (x) K + h A (x) C`` (structural). Its error is third order where the
generalized-alpha step's is second: the phase error of the slow, lightly damped modes that accumulates
over a long run (docs/integrators.md). The events, substeps and friction treatment are the same; it
carries no history (``a_n = xdd_n``), and has no error control here.

Substeps and error control (ga_segment): a step whose Newton iteration fails, or whose filtered
local error estimate (_local_error) is above ``opts.error_tol`` when that is > 0, is redone in 2, 4,
... MAX_SUBSTEPS substeps; a change of the step restarts the history as ``a_n = xdd_n``. The
Python side is simulation/implicit_driver.py; docs/integrators.md has the equations.

How it is compiled (dynamics/jit.py): the kernels called from several sites are compiled on their own
(``_dynamics``, ``_advance``, ``ga_segment``); the steps called from one site (the residual, the
iteration matrices, Newton, a sample, the mode locking, the event location) or small ones called from
two (the stick impulses at a step start) are inlined in Numba IR, because a kernel compiled on its own
re-optimises and re-generates the machine code of its whole call tree, the dynamics included: each such
layer cost 3-25 s of first compile.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from flexspace.dynamics.friction import (BREAKAWAY, INFO_STATUS, LAGGED, LOCK_HOLD, LOCK_NONE, LUGRE,
                                         NOT_SPD, OFF, STUCK, lugre_g, normal_load, stick_impulse, surface_speed)
from flexspace.dynamics.jit import internal
from flexspace.dynamics.system import body_terms, mass_matrix_and_bias
from flexspace.model.compiled import FR_MUS, FR_SIG0, FR_STICK, FR_VSTICK, FREE, FV_LOCK
from flexspace.simulation.integrate import (ACC_EVALUATIONS, ACC_IMPULSE_LOSS, N_ACC, State, _copy, _normalize_quaternions,
                                            _rhs, _track, store_sample)

NEWTON_FAILED = 5  # the failure code of a step whose Newton iteration did not converge (after rk4's 1-4)
FRICTION_RETRIES = 3  # redos of one step with joints stopped at its start (a slip rate through zero inside it)
MAX_SUBSTEPS = 256  # a step whose Newton iteration fails is redone in up to this many substeps
ACCELERATION_FLOOR = 1e-4  # rad or m: the Newton scale is at least the acceleration moving q by this in a step

# Run counters after integrate's ACC_* (run_counters): the implicit method's
ACC_JACOBIANS = N_ACC + 0  # iteration matrices formed
ACC_NEWTON_ITER = N_ACC + 1  # Newton iterations, summed over the steps
ACC_NEWTON_MAX = N_ACC + 2  # largest Newton iteration count of a step
ACC_FRICTION_REDOS = N_ACC + 3  # steps redone with joints stopped at their start
ACC_RESTARTS = N_ACC + 4  # consistent restarts of the history (a_n = xdd_n) after stick impulses
ACC_FAIL_CORRECTION = N_ACC + 5  # at a Newton failure: the last correction max|dy| / scale
ACC_FAIL_ITER = N_ACC + 6  # at a Newton failure: the iterations of the last attempt
ACC_FAIL_CROSSING = N_ACC + 7  # at a Newton failure: 1 if a friction joint's slip rate changed sign in the step
ACC_SUBDIVIDED = N_ACC + 8  # steps redone in substeps (each doubling counts)
ACC_MAX_SUBSTEPS = N_ACC + 9  # the most substeps a step took
ACC_ERROR_REDOS = N_ACC + 10  # steps redone in substeps because of their local error estimate
ACC_STRUCTURAL = N_ACC + 11  # structural iteration matrices formed (ACC_JACOBIANS counts the differenced ones)
ACC_FALLBACKS = N_ACC + 12  # steps tried again with the differenced matrix after the structural one did not do
ACC_EVENTS = N_ACC + 13  # stick-slip events located (a slip rate through zero, a held joint's torque at its limit)
ACC_LOCATE_STEPS = N_ACC + 14  # steps taken to locate them
N_ACC_GA = N_ACC + 15
ERROR_TOO_LARGE = 6  # _advance: the local error estimate above opts.error_tol (the step is not taken)
SLIP_EVENT, BREAK_EVENT = 1, 2  # GABuffers.evt: a joint's slip rate reached zero / its holding torque its limit
MAX_EVENTS = 16  # events located in one step; a step with more takes the rest at its end
MAX_LOCATE = 12  # Illinois steps to locate one event
LOCATE_TOL = 1e-7  # an event function is at its root within this fraction of its change over the step

# Options fixed for a run: the step dt (s), a sample every ``every`` steps, the blow-up speed limit
# max_speed, the friction loop's FrictionOptions, the method's alpha_m, alpha_f, beta, gamma, the
# Newton tolerance (relative to the accelerations), its iteration limit per attempt and ``refresh``:
# the contraction max|dy_k| / max|dy_{k-1}| above which a kept iteration matrix is formed again;
# ``error_tol`` (rad or m; 0: off) the local error a step may make (see _local_error), beyond which it
# is redone in substeps; ``matrix`` the iteration matrix, MATRIX_STRUCTURAL or MATRIX_DIFFERENCES; ``events``
# 1: stick-slip events are located (_advance_events; with the friction loop solved), 0: the joints are
# stopped at step starts (_stop_joints).
GAOptions = namedtuple("GAOptions", ["dt", "every", "max_speed", "friction", "alpha_m", "alpha_f", "beta", "gamma",
                                     "tol", "max_iter", "refresh", "error_tol", "matrix", "events", "stages"])
GENERALIZED_ALPHA, RADAU_IIA = 1, 2  # GAOptions.stages: the scheme (its stage count; Newton's unknown has stages * nv entries)
MATRIX_STRUCTURAL, MATRIX_DIFFERENCES = 0, 1

# Work arrays of ga_segment, allocated once per run (compiled without reference counting):
# the step start qn, vn, zn; the history xdd (true accelerations at t_n) and a (algorithmic ones);
# the iterate y, residual r, correction dy, the tangent increment delta; the trial state qt, vt, zt
# and its rate dq, dv, dz; the iteration matrix S (LU factors) with pivots piv; u, info, hit as in
# rk4; flags[FLAG_HISTORY] (xdd, a valid), flags[FLAG_MATRIX] (S valid), flags[FLAG_CHECK_ERROR] (the
# step's local error is checked), flags[FLAG_KIND] (S is MATRIX_STRUCTURAL or MATRIX_DIFFERENCES),
# flags[FLAG_FALLBACK] (the next S is differenced, whatever opts.matrix); the recorded sample's
# evaluation rq, rv, rz, ru, rinfo; the step in use h[0] (s) and the substeps of the next step nsub[0];
# the step start q_s, v_s, z_s, xdd_s, a_s, vn_s, to redo it in substeps; for the structural matrix
# Zm (Z where it was formed), Ks and Cs (the constant stiffness and damping, nv x nv) and Zr (scratch
# of _local_error); for stick-slip events (_advance_events), per friction joint: evt (SLIP_EVENT,
# BREAK_EVENT or 0: what the last piece ended on), brk (the slip direction after a break event), lock_prev
# (the locks of the last piece), g0, g1, glo (event functions at a piece's start, its end and the lower
# end of the bracket), gtol (their tolerances); the piece start e_q, e_v, e_z, e_xdd, e_a and e_hist
# (its FLAG_HISTORY), and evt_s, brk_s, lockp_s (those at the step start, to redo it in substeps); hm[0]
# the step at which the iteration matrix was formed. Radau IIA (opts.stages 2): y, r, dy, piv hold both
# stages (2 nv), S is 2 nv x 2 nv; its differenced matrix takes dF/dq and dF/dv (Fq, Fv) at the step's
# end with the scratch f0 (F there), qp, vp (perturbed state) and e_dir (a tangent direction).
GABuffers = namedtuple("GABuffers", [
    "qn", "vn", "zn", "xdd", "a", "y", "r", "dy", "delta", "qt", "vt", "zt", "dq", "dv", "dz",
    "S", "piv", "u", "info", "hit", "flags", "rq", "rv", "rz", "ru", "rinfo",
    "h", "nsub", "q_s", "v_s", "z_s", "xdd_s", "a_s", "vn_s", "Zm", "Ks", "Cs", "Zr",
    "evt", "brk", "lock_prev", "g0", "g1", "glo", "gtol", "e_q", "e_v", "e_z", "e_xdd", "e_a", "e_hist",
    "evt_s", "brk_s", "lockp_s", "hm", "f0", "qp", "vp", "e_dir", "Fq", "Fv"])
FLAG_HISTORY, FLAG_MATRIX, FLAG_CHECK_ERROR, FLAG_KIND, FLAG_FALLBACK = 0, 1, 2, 3, 4


def ga_parameters(rho_inf: float) -> tuple[float, float, float, float]:
    """``(alpha_m, alpha_f, beta, gamma)`` of Chung & Hulbert (1993) for the spectral radius at
    infinity ``rho_inf`` in [0, 1]."""
    r = float(rho_inf)
    am = (2.0 * r - 1.0) / (r + 1.0)
    af = r / (r + 1.0)
    gamma = 0.5 + af - am
    beta = 0.25 * (gamma + 0.5) ** 2
    return am, af, beta, gamma


def ga_buffers(nq: int, nv: int, nz: int, K=None, C=None, stages: int = GENERALIZED_ALPHA) -> GABuffers:
    """Work arrays of :func:`ga_segment`; ``K``, ``C``: the structural stiffness and damping (nv x
    nv, implicit_driver.structural_stiffness_damping; zero if not given); ``stages``: GAOptions.stages."""
    e = np.empty
    ny = stages * nv
    nd = nv if stages == RADAU_IIA else 1
    return GABuffers(qn=e(nq), vn=e(nv), zn=e(nz), xdd=np.zeros(nv), a=np.zeros(nv), y=np.zeros(ny), r=np.zeros(ny),
                     dy=np.zeros(ny), delta=np.zeros(nv), qt=e(nq), vt=e(nv), zt=e(nz), dq=e(nq), dv=e(nv),
                     dz=e(nz), S=np.zeros((ny, ny)), piv=np.zeros(ny, np.int64), u=e(nv), info=np.zeros(4),
                     hit=np.zeros(nz, np.int64), flags=np.zeros(5, np.int64), rq=e(nq), rv=e(nv), rz=e(nz),
                     ru=e(nv), rinfo=np.zeros(4), h=np.zeros(1), nsub=np.ones(1, np.int64), q_s=e(nq),
                     v_s=e(nv), z_s=e(nz), xdd_s=np.zeros(nv), a_s=np.zeros(nv), vn_s=np.zeros(nv),
                     Zm=np.zeros((nv, nv)), Ks=np.zeros((nv, nv)) if K is None else np.array(K, float),
                     Cs=np.zeros((nv, nv)) if C is None else np.array(C, float), Zr=np.zeros(nv),
                     evt=np.zeros(nz, np.int64), brk=np.zeros(nz), lock_prev=np.full(nz, np.nan), g0=np.zeros(nz),
                     g1=np.zeros(nz), glo=np.zeros(nz), gtol=np.zeros(nz), e_q=e(nq), e_v=e(nv), e_z=e(nz),
                     e_xdd=np.zeros(nv), e_a=np.zeros(nv), e_hist=np.zeros(1, np.int64),
                     evt_s=np.zeros(nz, np.int64), brk_s=np.zeros(nz), lockp_s=np.full(nz, np.nan), hm=np.zeros(1),
                     f0=np.zeros(nv), qp=e(nq), vp=np.zeros(nv), e_dir=np.zeros(nv), Fq=np.zeros((nd, nd)),
                     Fv=np.zeros((nd, nd)))


@internal
def _dynamics(m, w, x, inp, t, fric, motion, dx, u, info):
    """integrate._rhs compiled once (the one site where the dynamics is inlined): the state
    rate at ``x`` into ``dx``; False if Z is not positive definite (or a prescribed motion
    failed). ``fric``, ``motion``: as integrate.rk4_segment's (None: not compiled; the implicit
    method has no prescribed motion, so its callers pass None)."""
    return _rhs(m, w, x, inp, t, fric, motion, dx, u, info)


@internal
def group_add(m, q, delta, out):
    """``out = q (+) delta``: ``q`` moved by the tangent increment ``delta`` (v coordinates). The
    identity map on every coordinate but a free body's attitude, which turns by the rotation
    vector ``delta`` (absolute frame, as the angular velocity in v): ``out = exp(delta) (x) q``
    (Hamilton product, scalar first; kinematics.coordinate_rates: ``q_dot = 1/2 [0, w] (x) q``)."""
    for i in range(m.parent.size):
        qs = m.qstart[i]
        vs = m.vstart[i]
        if m.jtype[i] == FREE:
            for k in range(3):
                out[qs + k] = q[qs + k] + delta[vs + k]
            wx, wy, wz = delta[vs + 3], delta[vs + 4], delta[vs + 5]
            th = np.sqrt(wx * wx + wy * wy + wz * wz)
            c = np.cos(0.5 * th)
            s = np.sin(0.5 * th) / th if th > 1e-12 else 0.5 - th * th / 48.0
            px, py, pz = s * wx, s * wy, s * wz
            q0, q1, q2, q3 = q[qs + 3], q[qs + 4], q[qs + 5], q[qs + 6]
            out[qs + 3] = c * q0 - px * q1 - py * q2 - pz * q3
            out[qs + 4] = c * q1 + px * q0 + py * q3 - pz * q2
            out[qs + 5] = c * q2 + py * q0 + pz * q1 - px * q3
            out[qs + 6] = c * q3 + pz * q0 + px * q2 - py * q1
            nq_j = 7
        else:
            nq_j = m.nj[i]
            for k in range(nq_j):
                out[qs + k] = q[qs + k] + delta[vs + k]
        for c_ in range(m.ns[i]):
            out[qs + nq_j + c_] = q[qs + nq_j + c_] + delta[vs + m.nj[i] + c_]


@internal
def _bristles(m, buf, h):
    """The LuGre bristle states ``buf.zt`` after ``h`` (s) from ``buf.zn`` by backward Euler at the slip
    rates of ``buf.vt``: ``z_dot = v_s - sigma0 |v_s| z / g(v_s)`` is affine in ``z``, so ``z = (z_n + h
    v_s) / (1 + h sigma0 |v_s| / g(v_s))`` (L-stable, first order); the other laws' states are kept."""
    for k in range(buf.zt.size):
        if m.fr_law[k] == LUGRE:
            par = m.fr_par[k]
            vs = surface_speed(par, buf.vt[m.fr_v[k]])
            buf.zt[k] = (buf.zn[k] + h * vs) / (1.0 + h * par[FR_SIG0] * abs(vs) / lugre_g(par, vs))
        else:
            buf.zt[k] = buf.zn[k]


@internal
def _trial(m, opts, buf, y):
    """The state at ``t_{n+1}`` for the trial accelerations ``y`` (= xdd_{n+1}) from the step start
    ``buf.qn, vn, zn`` and the history ``buf.xdd, buf.a``: ``buf.qt, vt`` by the generalized-alpha
    formulas (module docstring), ``buf.zt`` by backward Euler on the LuGre states."""
    h, am, af, beta, gamma = buf.h[0], opts.alpha_m, opts.alpha_f, opts.beta, opts.gamma
    delta, a, xdd, vn, vt = buf.delta, buf.a, buf.xdd, buf.vn, buf.vt
    for r in range(vn.size):
        a1 = ((1.0 - af) * y[r] + af * xdd[r] - am * a[r]) / (1.0 - am)
        delta[r] = h * vn[r] + h * h * ((0.5 - beta) * a[r] + beta * a1)
        vt[r] = vn[r] + h * ((1.0 - gamma) * a[r] + gamma * a1)
    group_add(m, buf.qn, delta, buf.qt)
    _bristles(m, buf, h)


@internal
def _radau_coefficients(i):
    """Stage ``i`` of two-stage Radau IIA (0: ``t_n + h/3``, 1: ``t_n + h``): ``c_i``, the row ``a_i0,
    a_i1`` of its matrix A and the row of A^2 (the stage positions' weights of the stage
    accelerations, Nystrom form: Q_i = q_n + c_i h v_n + h^2 sum_k (A^2)_ik A_k). Hairer & Wanner,
    Solving ODEs II, Table IV.5.5: A = [[5/12, -1/12], [3/4, 1/4]], c = (1/3, 1)."""
    if i == 0:
        return 1.0 / 3.0, 5.0 / 12.0, -1.0 / 12.0, 1.0 / 9.0, -1.0 / 18.0
    return 1.0, 0.75, 0.25, 0.5, 0.0


@internal
def _radau_stage(m, buf, y, i):
    """The state of Radau stage ``i`` for the stage accelerations ``y`` (``y[:nv]`` at ``t_n + h/3``,
    ``y[nv:]`` at ``t_n + h``) from the step start ``buf.qn, vn, zn``, into ``buf.qt, vt, zt``:
    ``V_i = v_n + h sum_k a_ik A_k``, ``q_i = q_n (+) Delta_i`` with ``Delta_i = h sum_k a_ik V_k``
    (``= c_i h v_n + h^2 sum_k (A^2)_ik A_k``). On a free body's attitude the increment is the
    rotation vector of the Runge-Kutta-Munthe-Kaas method, whose stage rates are ``dexp^-1``
    of the angular velocity to the order the method needs: ``V_k - 1/2 Theta_k x V_k`` with
    ``Theta_k`` the stage's rotation vector (Munthe-Kaas 1998; without it the attitude would be
    second order). LuGre states: backward Euler over ``c_i h``, as the generalized-alpha step."""
    h = buf.h[0]
    nv = buf.vn.size
    vn, delta, vt = buf.vn, buf.delta, buf.vt
    ci, ai0, ai1, bi0, bi1 = _radau_coefficients(i)
    for r in range(nv):
        delta[r] = h * ci * vn[r] + h * h * (bi0 * y[r] + bi1 * y[nv + r])
        vt[r] = vn[r] + h * (ai0 * y[r] + ai1 * y[nv + r])
    for b in range(m.parent.size):
        if m.jtype[b] == FREE:
            o = m.vstart[b] + 3
            for k in range(2):
                ck, ak0, ak1, bk0, bk1 = _radau_coefficients(k)
                aik = ai0 if k == 0 else ai1
                V0 = vn[o] + h * (ak0 * y[o] + ak1 * y[nv + o])
                V1 = vn[o + 1] + h * (ak0 * y[o + 1] + ak1 * y[nv + o + 1])
                V2 = vn[o + 2] + h * (ak0 * y[o + 2] + ak1 * y[nv + o + 2])
                T0 = h * ck * vn[o] + h * h * (bk0 * y[o] + bk1 * y[nv + o])
                T1 = h * ck * vn[o + 1] + h * h * (bk0 * y[o + 1] + bk1 * y[nv + o + 1])
                T2 = h * ck * vn[o + 2] + h * h * (bk0 * y[o + 2] + bk1 * y[nv + o + 2])
                c = -0.5 * h * aik
                delta[o] += c * (T1 * V2 - T2 * V1)
                delta[o + 1] += c * (T2 * V0 - T0 * V2)
                delta[o + 2] += c * (T0 * V1 - T1 * V0)
    group_add(m, buf.qn, delta, buf.qt)
    _bristles(m, buf, h * ci)


@internal
def _end_state(m, opts, buf, y):
    """The trial state at ``t_{n+1}`` for the iterate ``y`` into ``buf.qt, vt, zt``: the
    generalized-alpha formulas, or Radau's last stage (stiffly accurate: the step's end)."""
    if opts.stages == RADAU_IIA:
        _radau_stage(m, buf, y, 1)
    else:
        _trial(m, opts, buf, y)


@njit(cache=True, inline="always")
def _residual(m, w, inp, t, opts, buf, y, r, fric):
    """``r = y - F(t, q_{n+1}(y), v_{n+1}(y))`` (generalized-alpha), or per Radau stage ``i``
    ``r_i = A_i - F(t_n + c_i h, Q_i, V_i)`` (``t`` is ``t_{n+1}``; stage 1, the step's end, last,
    so that ``buf.qt, vt, zt`` and ``buf.dv`` end at the end state); False if an evaluation failed
    (Z not positive definite; ``buf.info``)."""
    nv = buf.vn.size
    for i in range(opts.stages):
        if opts.stages == RADAU_IIA:
            _radau_stage(m, buf, y, i)
            ti = t - (1.0 - _radau_coefficients(i)[0]) * buf.h[0]
        else:
            _trial(m, opts, buf, y)
            ti = t
        ok = _dynamics(m, w, State(buf.qt, buf.vt, buf.zt), inp, ti, fric, None, State(buf.dq, buf.dv, buf.dz),
                       buf.u, buf.info)
        for k in range(nv):
            r[i * nv + k] = y[i * nv + k] - buf.dv[k]
        if not ok:
            return False
    return True


@internal
def lu_factor(A, piv):
    """LU factors of the square ``A`` in place, partial pivoting (row swaps in ``piv``); False if
    a pivot is exactly zero."""
    n = A.shape[0]
    for k in range(n):
        p = k
        big = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > big:
                big = abs(A[i, k])
                p = i
        piv[k] = p
        if big == 0.0:
            return False
        if p != k:
            for j in range(n):
                A[k, j], A[p, j] = A[p, j], A[k, j]
        inv = 1.0 / A[k, k]
        for i in range(k + 1, n):
            A[i, k] *= inv
            f = A[i, k]
            if f != 0.0:
                for j in range(k + 1, n):
                    A[i, j] -= f * A[k, j]
    return True


@internal
def lu_solve(A, piv, b):
    """Solve ``A x = b`` in place in ``b`` with :func:`lu_factor`'s factors."""
    n = b.size
    for k in range(n):
        p = piv[k]
        if p != k:
            b[k], b[p] = b[p], b[k]
    for i in range(n):
        s = b[i]
        for j in range(i):
            s -= A[i, j] * b[j]
        b[i] = s
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= A[i, j] * b[j]
        b[i] = s / A[i, i]


@njit(cache=True, inline="always")
def _iteration_matrix(m, w, inp, t, opts, buf, acc, fric):
    """``S = dr/dy`` at ``buf.y`` by forward differences of the residual (column ``j``: ``y_j +
    eps_j``, i.e. ``q`` moved by ``beta' eps_j`` along tangent direction ``j`` through the group
    map, ``v_j`` by ``gamma' eps_j``), LU-factored into ``buf.S``. ``buf.r`` must hold ``r(y)``
    on entry; it is restored. ``eps_j = sqrt(eps) max(|y_j|, max(1, |v_j|) / gamma')``. False if an
    evaluation failed or S is singular.

    Radau (``opts.stages`` 2): the simplified Newton matrix of Radau5, from the Jacobians of F at the
    step's end, ``Fq = dF/dq`` (tangent directions, through the group map) and ``Fv = dF/dv``, by
    forward differences (one evaluation per column each; ``dv_j = sqrt(eps) max(1, |v_j|)``, ``dq_j = h
    dv_j / 2``, the steps of the generalized-alpha matrix's combined column), then ``S = I - h^2 A^2
    (x) Fq - h A (x) Fv`` (:func:`_radau_fill`). Called right after :func:`_residual` at
    ``buf.y``, so ``buf.qt, vt, zt`` hold the end state and ``buf.dv`` F there. (In this function,
    not one of its own: a kernel that calls the dynamics costs a compile of its whole call tree.)"""
    y, S, dy, r = buf.y, buf.S, buf.dy, buf.r
    if opts.stages == RADAU_IIA:
        nv = buf.vn.size
        h = buf.h[0]
        _copy(buf.f0, buf.dv)
        _copy(buf.qp, buf.qt)
        _copy(buf.vp, buf.vt)
        for col in range(2 * nv):
            j = col % nv
            ev = 1.4901161193847656e-08 * max(1.0, abs(buf.vt[j]))
            if col < nv:  # q along tangent direction j
                eps = 0.5 * h * ev
                buf.e_dir[j] = eps
                group_add(m, buf.qt, buf.e_dir, buf.qp)
                buf.e_dir[j] = 0.0
            else:
                buf.vp[j] = buf.vt[j] + ev
                eps = buf.vp[j] - buf.vt[j]
            ok = _dynamics(m, w, State(buf.qp, buf.vp, buf.zt), inp, t, fric, None, State(buf.dq, buf.dv, buf.dz),
                           buf.u, buf.info)
            _copy(buf.qp, buf.qt)
            buf.vp[j] = buf.vt[j]
            if not ok:
                return False
            for i in range(nv):
                if col < nv:
                    buf.Fq[i, j] = (buf.dv[i] - buf.f0[i]) / eps
                else:
                    buf.Fv[i, j] = (buf.dv[i] - buf.f0[i]) / eps
        acc[ACC_EVALUATIONS] += 2.0 * nv
        acc[ACC_JACOBIANS] += 1.0
        _radau_fill(buf, buf.Fq, buf.Fv, -1.0, True)
        return lu_factor(S, buf.piv)
    h, am, af, gamma = buf.h[0], opts.alpha_m, opts.alpha_f, opts.gamma
    cv = h * gamma * (1.0 - af) / (1.0 - am)
    nv = y.size
    for j in range(nv):
        eps = 1.4901161193847656e-08 * max(abs(y[j]), max(1.0, abs(buf.vn[j])) / cv)
        yj = y[j]
        y[j] = yj + eps
        eps = y[j] - yj  # the step as represented
        ok = _residual(m, w, inp, t, opts, buf, y, dy, fric)
        acc[ACC_EVALUATIONS] += 1.0
        y[j] = yj
        if not ok:
            return False
        for i in range(nv):
            S[i, j] = (dy[i] - r[i]) / eps
    acc[ACC_JACOBIANS] += 1.0
    return lu_factor(S, buf.piv)


@njit(cache=True, inline="always")
def _structural_matrix(m, w, opts, buf, acc):
    """``T = Z + beta' K + gamma' C`` at the trial state of ``buf.y``, LU-factored into ``buf.S``,
    with ``Z`` kept in ``buf.Zm`` (module docstring: the correction is ``T^-1 Z r``); Radau's
    :func:`_radau_fill`. One evaluation of the body terms and the composite-body ``Z``.
    False if T is singular."""
    _end_state(m, opts, buf, buf.y)
    body_terms(m, w, buf.qt, buf.vt)
    mass_matrix_and_bias(m, w)
    nv = buf.vn.size
    for i in range(nv):
        for j in range(nv):
            buf.Zm[i, j] = w.Z[i, j]
    if opts.stages == RADAU_IIA:
        _radau_fill(buf, buf.Ks, buf.Cs, 1.0, False)
    else:
        h, am, af = buf.h[0], opts.alpha_m, opts.alpha_f
        bp = h * h * opts.beta * (1.0 - af) / (1.0 - am)
        cp = h * opts.gamma * (1.0 - af) / (1.0 - am)
        for i in range(nv):
            for j in range(nv):
                buf.S[i, j] = w.Z[i, j] + bp * buf.Ks[i, j] + cp * buf.Cs[i, j]
    acc[ACC_STRUCTURAL] += 1.0
    acc[ACC_EVALUATIONS] += 1.0
    return lu_factor(buf.S, buf.piv)


@internal
def _radau_fill(buf, Kx, Cx, sign, identity):
    """Radau's iteration matrix into ``buf.S`` (2 nv x 2 nv), block ``(i, k)`` = ``delta_ik D + sign (h^2
    (A^2)_ik Kx + h a_ik Cx)``. Structural (``identity`` False, ``sign`` +1, ``Kx, Cx = buf.Ks, buf.Cs``):
    with ``F = Z^-1 (Q - K q - C v)`` the stage residuals' Jacobian is ``I + Z^-1 (h^2 (A^2)_ik K + h a_ik
    C)`` per block, so ``T = I (x) Z + h^2 A^2 (x) K + h A (x) C`` with ``D = Z`` at the step's end
    (``buf.Zm``) and the correction ``T^-1 (I (x) Z) r``. Differenced (``identity`` True, ``sign`` -1,
    ``Kx, Cx = buf.Fq, buf.Fv``): ``S = I - h^2 A^2 (x) dF/dq - h A (x) dF/dv``."""
    h = buf.h[0]
    nv = buf.vn.size
    for i in range(2):
        ci, ai0, ai1, bi0, bi1 = _radau_coefficients(i)
        for k in range(2):
            a, b2 = (ai0, bi0) if k == 0 else (ai1, bi1)
            for p in range(nv):
                for q in range(nv):
                    d = 0.0
                    if i == k:
                        d = (1.0 if p == q else 0.0) if identity else buf.Zm[p, q]
                    buf.S[i * nv + p, k * nv + q] = d + sign * (h * h * b2 * Kx[p, q] + h * a * Cx[p, q])


@internal
def _solve_iteration_matrix(buf, b, x):
    """``x = S^-1 b`` with the matrix in ``buf.S``: the differenced ``S`` as it is, the structural one as
    ``T^-1 Z b`` (module docstring; Radau: ``Z`` on each stage's block). ``b`` is left as it was
    (unless it is ``x``); ``b``, ``x`` have the size of ``buf.y``."""
    ny = x.size
    nv = buf.vn.size
    if buf.flags[FLAG_KIND] == MATRIX_STRUCTURAL:
        for i in range(ny):
            o = (i // nv) * nv
            p = i - o
            acc = 0.0
            for k in range(nv):
                acc += buf.Zm[p, k] * b[o + k]
            x[i] = acc
    else:
        for k in range(ny):
            x[k] = b[k]
    lu_solve(buf.S, buf.piv, x)


@njit(cache=True, inline="always")
def _stop_joints(m, w, x, inp, t, fric, buf, acc, crossing):
    """Stick impulses at the step start ``x`` (friction.stick_impulse, after an evaluation there):
    with ``crossing`` the joints slipping at the start whose slip rate at the last trial state
    ``buf.vt`` is in the stick band or has the other sign, else the joints held with a nonzero slip rate or whose slip rate
    changed sign since the last step start (``buf.vn`` holds it). Returns 0: none, 1: impulses
    that stayed inside the stick band (history kept), 2: a slip rate beyond it was zeroed (the
    history must restart), -1: the evaluation failed."""
    v = x.v
    hit = buf.hit
    n = np.int64(0)
    big = False
    for k in range(hit.size):
        par = m.fr_par[k]
        if par[FR_STICK] > 0:
            sk = v[m.fr_v[k]]
            if crossing:  # slipping at the start, at or through zero at the trial state
                vk = buf.vt[m.fr_v[k]]
                sel = sk != 0.0 and (sk * vk < 0.0 or abs(vk) < par[FR_VSTICK])
            else:
                sel = (w.fstate[k] == STUCK and sk != 0.0) or sk * buf.vn[m.fr_v[k]] < 0.0
            if sel:
                hit[n] = k
                n += 1
                if abs(sk) >= par[FR_VSTICK]:
                    big = True
    if n == 0:
        return 0
    for k in range(buf.info.size):
        buf.info[k] = 0.0
    if not _dynamics(m, w, x, inp, t, fric, None, State(buf.dq, buf.dv, buf.dz), buf.u, buf.info):
        return -1
    acc[ACC_EVALUATIONS] += 1.0
    acc[ACC_IMPULSE_LOSS] += stick_impulse(m, w, v, hit, n)
    return 2 if big else 1


@njit(cache=True, inline="always")
def _sample(m, w, x, inp, t, fric, row, out, loss, buf):
    """Output row ``row`` of ``out`` (integrate.SampleBuffers) as integrate._record, through
    :func:`_dynamics`."""
    u, info = buf.ru, buf.rinfo
    for k in range(info.size):
        info[k] = 0.0
    _dynamics(m, w, x, inp, t, fric, None, State(buf.rq, buf.rv, buf.rz), u, info)
    store_sample(m, w, x, u, info, loss, row, out)


@njit(cache=True, inline="always")
def _newton(m, w, inp, t, opts, buf, acc, fric):
    """Newton iterations for ``buf.y`` (start: the predictor in it) at ``t = t_{n+1}``, forming
    the iteration matrix when it is not valid (``buf.flags[FLAG_MATRIX]``) or the contraction is
    slower than ``opts.refresh``. Returns (status, iterations): status 0 converged, 1 the evaluation
    failed (NOT_SPD / MOTION_NOT_MET in buf.info), 2 not converged in ``opts.max_iter`` with a
    matrix formed in this attempt, 3 not converged with an old matrix (the caller retries)."""
    y, r, dy = buf.y, buf.r, buf.dy
    flags = buf.flags
    ny = y.size
    tol, maxit = opts.tol, opts.max_iter
    h = buf.h[0]
    nv = buf.xdd.size
    floor = ACCELERATION_FLOOR / (h * h)  # at rest the accelerations are round-off: a floor
    fresh = False
    last = np.inf
    for it in range(maxit):
        for k in range(buf.info.size):
            buf.info[k] = 0.0
        ok = _residual(m, w, inp, t, opts, buf, y, r, fric)
        acc[ACC_EVALUATIONS] += opts.stages
        _track(buf.info, acc)
        if not ok:
            return 1, it + 1
        if flags[FLAG_MATRIX] == 0:
            if opts.matrix == MATRIX_STRUCTURAL and flags[FLAG_FALLBACK] == 0:
                flags[FLAG_KIND] = MATRIX_STRUCTURAL
                ok = _structural_matrix(m, w, opts, buf, acc)
            else:
                flags[FLAG_KIND] = MATRIX_DIFFERENCES
                ok = _iteration_matrix(m, w, inp, t, opts, buf, acc, fric)
            if not ok:
                return 1, it + 1
            flags[FLAG_MATRIX] = 1
            buf.hm[0] = h
            fresh = True
            last = np.inf
        _solve_iteration_matrix(buf, r, dy)
        nrm = 0.0  # max_k |dy_k| / s_k, each coordinate on the scale of its own acceleration
        for k in range(ny):
            y[k] -= dy[k]
            nrm = max(nrm, abs(dy[k]) / max(floor, abs(y[k]), abs(buf.xdd[k % nv])))
        if not np.isfinite(nrm):
            acc[ACC_FAIL_CORRECTION] = nrm
            return 2 if fresh else 3, it + 1
        # converged when the error left after this correction, theta / (1 - theta) |dy| with theta the
        # contraction measured over this step's last two corrections, is below the tolerance (Hairer &
        # Wanner, Solving ODEs II, IV.8), or |dy| itself is. (Not at a step's first correction with the
        # last step's theta, as Radau5 does: with the max-norm scaled by the largest acceleration, the
        # slow coordinates' velocities then drift, 0.1 deg in 2 s on the 12-mode paper robot.)
        theta = nrm / last if last < np.inf else 1.0
        if nrm <= tol or (theta < 1.0 and theta / (1.0 - theta) * nrm <= tol):
            return 0, it + 1
        acc[ACC_FAIL_CORRECTION] = nrm
        if nrm > opts.refresh * last:
            if fresh and nrm > last:  # diverging with a matrix formed in this attempt
                return 2, it + 1
            if not fresh:
                flags[FLAG_MATRIX] = 0  # formed again at this iterate
        last = nrm
    return 2 if fresh else 3, maxit


@internal
def _local_error(opts, buf):
    """Estimate of the step's local error in q (tangent coordinates, rad or m) relative to
    ``opts.error_tol``: ``S^-1 h^2 |beta - 1/6| (y - xdd_n)``, the third-order term of the
    Newmark family (``h^3 |beta - 1/6| q_dddot``, exact for the trapezoidal rule) with the third
    derivative from the accelerations, filtered by the iteration matrix as Radau5 filters its
    estimate (Hairer & Wanner, Solving ODEs II, §IV.8): components the step damps as stiff
    (``beta' omega^2 >> 1``) do not count. Uses ``buf.dy`` as scratch; returns max |e| / error_tol."""
    h = buf.h[0]
    c = h * h * abs(opts.beta - 1.0 / 6.0)
    e, d = buf.dy, buf.Zr
    for k in range(e.size):
        d[k] = c * (buf.y[k] - buf.xdd[k])
    _solve_iteration_matrix(buf, d, e)
    err = 0.0
    for k in range(e.size):
        err = max(err, abs(e[k]))
    return err / opts.error_tol


@internal
def _predict(buf):
    """Newton's start: the last accelerations (``buf.xdd``), for each stage."""
    nv = buf.xdd.size
    for k in range(buf.y.size):
        buf.y[k] = buf.xdd[k % nv]


@internal
def _advance(m, w, x, inp, t, opts, buf, acc, fric):
    """One step of ``buf.h[0]`` from ``x`` at ``t`` (advanced in place, with the history): stick
    impulses at its start (as rk4), a consistent restart of the history when it is not valid,
    Newton (once more with a new iteration matrix if an old one did not do), and a redo with the
    joints whose slip rate reaches zero inside the step stopped at its start. Returns ``(code,
    index)``: 0 done; 1 / 4 an evaluation failed (Z not positive definite / prescribed motion);
    NEWTON_FAILED with the coordinate of v of the largest last correction; ERROR_TOO_LARGE (the
    state not advanced) when ``buf.flags[FLAG_CHECK_ERROR]`` and the local error estimate is above
    ``opts.error_tol``. ``fric``: the friction loop's options, mode OFF without friction (off, or no
    friction joint)."""
    q, v, zb = x.q, x.v, x.z
    h = buf.h[0]
    nz = zb.size
    nv = v.size
    flags = buf.flags
    friction = fric.mode != OFF  # (always a FrictionOptions here: one compiled loop, with friction or without)
    if friction and opts.events == 0:  # held joints, joints whose slip rate changed sign: stopped (as rk4)
        s = _stop_joints(m, w, x, inp, t, fric, buf, acc, bool(False))  # bool(): one compiled form, not one per literal
        if s < 0:
            return 1, -1
        if s == 2:
            flags[FLAG_HISTORY] = 0
    if fric.mode == LAGGED:
        for k in range(nz):
            for c in range(6):
                w.fWprev[k, c] = w.fW[k, c]
    redo = 0
    while True:
        if flags[FLAG_HISTORY] == 0:  # consistent start: a_n = xdd_n = F(q_n, v_n)
            for k in range(buf.info.size):
                buf.info[k] = 0.0
            if not _dynamics(m, w, x, inp, t, fric, None, State(buf.dq, buf.dv, buf.dz), buf.u, buf.info):
                return (1 if buf.info[INFO_STATUS] == NOT_SPD else 4), -1
            acc[ACC_EVALUATIONS] += 1.0
            _copy(buf.xdd, buf.dv)
            _copy(buf.a, buf.dv)
            flags[FLAG_HISTORY] = 1
            acc[ACC_RESTARTS] += 1.0
        _copy(buf.qn, q)
        _copy(buf.vn, v)
        _copy(buf.zn, zb)
        _predict(buf)  # predictor: the last accelerations
        its = 0
        attempt = 0  # 0: the matrix in use; 1: a new one (an old one did not do); 2: the differenced one
        while True:  # (one call site: _newton is inlined here)
            status, n_it = _newton(m, w, inp, t + h, opts, buf, acc, fric)
            its += n_it
            if attempt == 2:
                flags[FLAG_FALLBACK] = 0  # (that matrix is kept while it contracts; the next one is structural)
                acc[ACC_FALLBACKS] += 1.0
            if status == 3 and attempt == 0:  # an old matrix: once more from the predictor with a new one
                flags[FLAG_MATRIX] = 0
                attempt = 1
            elif status == 2 and attempt < 2 and flags[FLAG_KIND] == MATRIX_STRUCTURAL:  # with the differenced matrix
                flags[FLAG_MATRIX] = 0
                flags[FLAG_FALLBACK] = 1
                attempt = 2
            else:
                break
            _predict(buf)
        acc[ACC_NEWTON_ITER] += its
        acc[ACC_NEWTON_MAX] = max(acc[ACC_NEWTON_MAX], float(its))
        if status == 0:
            break
        if not friction:
            if status == 1 and buf.info[INFO_STATUS] == NOT_SPD:
                return 1, -1
        crossing = False
        if friction and opts.events == 0 and redo < FRICTION_RETRIES:
            s = _stop_joints(m, w, x, inp, t, fric, buf, acc, bool(True))
            if s < 0:
                return 1, -1
            crossing = s > 0
        if crossing:  # a slip rate reaching zero inside the step: stopped at its start, the step redone
            redo += 1
            acc[ACC_FRICTION_REDOS] += 1.0
            flags[FLAG_HISTORY] = 0
            flags[FLAG_MATRIX] = 0
            continue
        acc[ACC_FAIL_ITER] = its
        acc[ACC_FAIL_CROSSING] = 1.0 if redo > 0 else 0.0
        if status == 1:
            return (1 if buf.info[INFO_STATUS] == NOT_SPD else 4), -1
        big = 0
        for k in range(buf.dy.size):
            if abs(buf.dy[k]) > abs(buf.dy[big]):
                big = k
        return NEWTON_FAILED, big % nv
    if flags[FLAG_CHECK_ERROR] == 1 and _local_error(opts, buf) > 1.0:
        return ERROR_TOO_LARGE, -1
    # accept: the state at y; the history moves on (Radau: the last stage's accelerations, F at the end)
    _end_state(m, opts, buf, buf.y)
    if opts.stages == RADAU_IIA:
        for r in range(nv):
            buf.xdd[r] = buf.y[nv + r]
            buf.a[r] = buf.xdd[r]
    else:
        am, af = opts.alpha_m, opts.alpha_f
        for r in range(nv):
            buf.a[r] = ((1.0 - af) * buf.y[r] + af * buf.xdd[r] - am * buf.a[r]) / (1.0 - am)
            buf.xdd[r] = buf.y[r]
    _copy(q, buf.qt)
    _copy(v, buf.vt)
    _copy(zb, buf.zt)
    _normalize_quaternions(m, q)
    return 0, -1


@internal
def _set_step(h, buf, keep):
    """Make ``h`` (s) the step in use: a change restarts the history as ``a_n = xdd_n`` (the
    algorithmic accelerations lag by a fraction of the step, so they do not carry over to another
    step; no evaluation needed) and forms the iteration matrix again, unless ``keep`` and ``h`` is
    within a factor 2 of the step it was formed at (the steps of event location: Newton's own
    contraction test forms it again when it does not do)."""
    if buf.h[0] != h:
        buf.h[0] = h
        if not (keep and 0.5 * buf.hm[0] <= h <= 2.0 * buf.hm[0]):
            buf.flags[FLAG_MATRIX] = 0
        _copy(buf.a, buf.xdd)


@internal
def _stick_joint(m, k):
    """True for a friction joint whose law has stiction (coulomb, stribeck): the joints with events."""
    return m.fr_par[k, FR_STICK] > 0


@internal
def _event_functions(m, w, v, g):
    """Per friction joint, ``g_k`` (positive while the locked mode of the piece holds, friction.LOCK_*):
    a joint locked slipping in direction ``d``, ``d omega_k`` (rad/s: zero when it stops); a held one,
    the margin ``mu_s L - |T_k|`` (N m) of the last evaluation (``w.fT``, ``w.fW``); +inf otherwise."""
    lock = w.fvec[FV_LOCK]
    for k in range(g.size):
        if lock[k] == 1.0 or lock[k] == -1.0:
            g[k] = lock[k] * v[m.fr_v[k]]
        elif lock[k] == LOCK_HOLD:
            par = m.fr_par[k]
            g[k] = par[FR_MUS] * normal_load(par, w.fW[k], w.fgrad[k]) - abs(w.fT[k])
        else:
            g[k] = np.inf


@njit(cache=True, inline="always")
def _lock_modes(m, w, x, inp, t, fric, buf, acc):
    """The friction modes of the piece that starts at ``x`` (time ``t``), locked for its steps
    (``w.fvec[FV_LOCK]``) so that its dynamics is smooth: a stick-slip joint that slips (``|omega| >=
    stick_velocity``) keeps its direction; one in the stick band, or that the last piece ended on an
    event, is held or breaks away as the law decides at ``x`` (friction_solve: held if its holding
    torque is within ``mu_s L``), after an internal impulse that zeroes its slip rate
    (friction.stick_impulse: the exact Coulomb event, ``omega = 0``, of which the located one is
    within LOCATE_TOL); after a break event it slips in the direction of its holding torque's
    reaction. Sets ``buf.g0`` and ``buf.lock_prev``. Returns -1 if an evaluation failed, 1 if a
    lock changed or an impulse left the stick band (the accelerations jump: the history restarts),
    else 0."""
    v = x.v
    lock = w.fvec[FV_LOCK]
    hit = buf.hit
    nf = lock.size
    need, slip_events = False, False
    for k in range(nf):
        lock[k] = LOCK_NONE
        if _stick_joint(m, k):
            if buf.evt[k] == SLIP_EVENT:
                slip_events = True
            if buf.evt[k] != 0 or abs(v[m.fr_v[k]]) < m.fr_par[k, FR_VSTICK]:
                need = True
    big = False
    if slip_events:  # stopped exactly first, so that the law decides in the stick band
        for k in range(buf.info.size):
            buf.info[k] = 0.0
        if not _dynamics(m, w, x, inp, t, fric, None, State(buf.dq, buf.dv, buf.dz), buf.u, buf.info):
            return -1
        acc[ACC_EVALUATIONS] += 1.0
        n = np.int64(0)
        for k in range(nf):
            if buf.evt[k] == SLIP_EVENT or (_stick_joint(m, k) and w.fstate[k] == STUCK and v[m.fr_v[k]] != 0.0):
                hit[n] = k
                n += 1
                big = big or abs(v[m.fr_v[k]]) >= m.fr_par[k, FR_VSTICK]
        acc[ACC_IMPULSE_LOSS] += stick_impulse(m, w, v, hit, n)
    if need:
        for k in range(buf.info.size):
            buf.info[k] = 0.0
        if not _dynamics(m, w, x, inp, t, fric, None, State(buf.dq, buf.dv, buf.dz), buf.u, buf.info):
            return -1
        acc[ACC_EVALUATIONS] += 1.0
    n = np.int64(0)
    for k in range(nf):
        if not _stick_joint(m, k):
            continue
        om = v[m.fr_v[k]]
        if buf.evt[k] == BREAK_EVENT:
            lock[k] = buf.brk[k]
        elif abs(om) >= m.fr_par[k, FR_VSTICK]:
            lock[k] = np.sign(om)
        elif w.fstate[k] == STUCK:
            lock[k] = LOCK_HOLD
            if om != 0.0:
                hit[n] = k
                n += 1
        elif w.fstate[k] == BREAKAWAY:
            lock[k] = -np.sign(w.fT[k])
        else:
            lock[k] = np.sign(om)
    if n > 0:  # held joints with a slip rate left in the band: zeroed (within it: no jump)
        acc[ACC_IMPULSE_LOSS] += stick_impulse(m, w, v, hit, n)
    changed = big
    for k in range(nf):
        buf.evt[k] = 0
        if lock[k] != buf.lock_prev[k]:
            changed = True
        buf.lock_prev[k] = lock[k]
    _event_functions(m, w, v, buf.g0)
    return 1 if changed else 0


@internal
def _save_piece(x, buf):
    _copy(buf.e_q, x.q)
    _copy(buf.e_v, x.v)
    _copy(buf.e_z, x.z)
    _copy(buf.e_xdd, buf.xdd)
    _copy(buf.e_a, buf.a)
    buf.e_hist[0] = buf.flags[FLAG_HISTORY]


@internal
def _restore_piece(x, buf):
    _copy(x.q, buf.e_q)
    _copy(x.v, buf.e_v)
    _copy(x.z, buf.e_z)
    _copy(buf.xdd, buf.e_xdd)
    _copy(buf.a, buf.e_a)
    buf.flags[FLAG_HISTORY] = buf.e_hist[0]


@internal
def _first_crossing(buf):
    """The joint whose event function went below its window ``-buf.gtol`` over the piece, the earliest by
    linear interpolation of ``buf.glo`` (at the bracket's lower end) to ``buf.g1``; -1 if none."""
    first, best = -1, np.inf
    for k in range(buf.g1.size):
        if buf.g1[k] < -buf.gtol[k] and buf.glo[k] > buf.g1[k]:
            f = buf.glo[k] / (buf.glo[k] - buf.g1[k])
            if f < best:
                best, first = f, k
    return first


@internal
def _mark_event(w, buf, j):
    """Joint ``j`` starts the next piece with its event: a slip event stops it, a break event releases
    it in the direction opposite to its holding torque (that of the last evaluation)."""
    if w.fvec[FV_LOCK, j] == LOCK_HOLD:
        buf.evt[j] = BREAK_EVENT
        buf.brk[j] = -np.sign(w.fT[j])
    else:
        buf.evt[j] = SLIP_EVENT


@internal
def _mark_events(w, buf, k):
    """:func:`_mark_event` for the joints whose event function ended within its window, and ``k`` if >= 0."""
    for j in range(buf.g1.size):
        if j == k or (np.isfinite(buf.g1[j]) and abs(buf.g1[j]) <= buf.gtol[j]):
            _mark_event(w, buf, j)


# (Inlined into ga_segment, its one caller, by Numba: a function of its own made LLVM optimise and emit
# the whole tree below it a second time, 25 s of the implicit loop's first compile.)
@njit(cache=True, inline="always")
def _advance_events(m, w, x, inp, t, H, opts, buf, acc, fric):
    """One step of ``H`` (s) from ``x`` at ``t``: with ``opts.events`` its stick-slip events located,
    else :func:`_advance` (the step set by the caller). Events: the friction modes
    are locked over a piece (:func:`_lock_modes`), so each Newton iteration sees smooth dynamics; a
    piece over which an event function (:func:`_event_functions`: a slip rate through zero, a held
    joint's torque beyond ``mu_s L``) changes sign is taken again to the earliest root, found by the
    Illinois variant of regula falsi (to LOCATE_TOL of the function's change), and the step goes on
    from there with the modes the law gives at the event. The error of a fixed step across a
    Coulomb discontinuity (first order) goes, the method keeps its order. Returns as :func:`_advance`."""
    tt = t
    tend = t + H
    for piece in range(MAX_EVENTS + 1):
        if opts.events == 1:
            h = H if piece == 0 else tend - tt  # (t + H) - t need not be H in floating point
            r = _lock_modes(m, w, x, inp, tt, fric, buf, acc)
            if r < 0:
                return 1, -1
            if r > 0:
                buf.flags[FLAG_HISTORY] = 0
            _save_piece(x, buf)
            _set_step(h, buf, True)
        code, idx = _advance(m, w, x, inp, tt, opts, buf, acc, fric)  # (one call site for both: each is a copy)
        if code != 0 or opts.events == 0:
            return code, idx
        h = buf.h[0]
        _event_functions(m, w, x.v, buf.g1)
        for k in range(buf.g1.size):
            floor = m.fr_par[k, FR_VSTICK] if w.fvec[FV_LOCK, k] != LOCK_HOLD else 1e-12
            span = abs(buf.g0[k] - buf.g1[k])
            buf.gtol[k] = max(floor, LOCATE_TOL * span) if np.isfinite(span) else floor
            buf.glo[k] = buf.g0[k]
        k = _first_crossing(buf) if piece < MAX_EVENTS else -1
        if k < 0:
            _mark_events(w, buf, -1)
            return 0, -1
        if buf.glo[k] <= buf.gtol[k]:  # at its root already at the piece start (from rest, loads and torque zero)
            _mark_event(w, buf, k)  # (a break's direction: the holding torque's sign over the piece)
            _restore_piece(x, buf)
            acc[ACC_EVENTS] += 1.0
            continue
        # Illinois on g_k over (lo, hi), from the piece start
        lo, hi = 0.0, h
        glo, ghi = buf.glo[k], buf.g1[k]
        side = 0
        s = h
        for it in range(MAX_LOCATE):
            s = lo + (hi - lo) * glo / (glo - ghi)
            s = min(max(s, lo + 1e-6 * (hi - lo)), hi - 1e-6 * (hi - lo))
            _restore_piece(x, buf)
            _set_step(s, buf, True)
            code, idx = _advance(m, w, x, inp, tt, opts, buf, acc, fric)
            acc[ACC_LOCATE_STEPS] += 1.0
            if code != 0:
                return code, idx
            _event_functions(m, w, x.v, buf.g1)
            j = _first_crossing(buf)
            if j >= 0:  # past an event (k's, or an earlier one of j)
                if j != k:
                    k = j
                    glo = buf.glo[k]
                    side = 0
                hi, ghi = s, buf.g1[k]
                if side == -1:
                    glo *= 0.5
                side = -1
            else:
                if abs(buf.g1[k]) <= buf.gtol[k]:
                    break
                lo, glo = s, buf.g1[k]
                for i in range(buf.g1.size):
                    buf.glo[i] = buf.g1[i]
                if side == 1:
                    ghi *= 0.5
                side = 1
        acc[ACC_EVENTS] += 1.0
        _mark_events(w, buf, k)
        tt += s
    return 0, -1


@njit(cache=True, _nrt=False)
def ga_segment(m, w, x, seg, inp, opts, out, acc, buf, fric):
    """Generalized-alpha steps (module docstring) over ``seg.nsteps`` steps from ``seg.t0``
    (:data:`integrate.Segment`), advancing ``x`` (:data:`integrate.State`) in place and writing a
    sample into ``out`` after every global step that is a multiple of ``opts.every`` (the run's
    first segment first records the initial state), as integrate.rk4_segment. ``opts``:
    :data:`GAOptions`; ``buf``: :data:`GABuffers`, which carries the history (xdd, a) and the
    iteration matrix from one segment to the next (and in ``buf.vn`` the slip rates at the last
    step start, for the zero-crossing test). ``acc``: N_ACC_GA run counters. ``fric``: the friction
    loop's FrictionOptions, mode OFF for a run without friction (unlike rk4_segment, never None: one
    compiled loop serves runs with and without friction, implicit_driver.py).

    A step whose Newton iteration fails, or (``opts.error_tol > 0``) whose local error estimate
    (:func:`_local_error`) is above ``opts.error_tol``, is redone from its start in 2, 4, ...
    MAX_SUBSTEPS substeps (the iteration's region of convergence shrinks with the step: an
    impulsive start of a stiff model, a stick-slip transition); the next step takes half as many,
    and so on back to one. At MAX_SUBSTEPS the error is not checked.

    Returns ``(rows_written, steps_done, code, index)``: code 0 ok, 1 Z not positive definite,
    2 non-finite coordinate ``index`` (q then v), 3 speed ``index`` above ``opts.max_speed``,
    NEWTON_FAILED: Newton did not converge at the step ending at ``(step0 + steps_done + 1) dt``
    in MAX_SUBSTEPS substeps (``index``: the coordinate of v with the largest last correction;
    acc[ACC_FAIL_*] say how).
    """
    q, v, zb = x.q, x.v, x.z
    t0, step0, nsteps, row0 = seg.t0, seg.step0, seg.nsteps, seg.row0
    dt, every, max_speed = opts.dt, opts.every, opts.max_speed
    nq, nv = q.size, v.size
    flags = buf.flags
    rows = 0
    if step0 == 0:
        _sample(m, w, x, inp, t0, fric, row0, out, 0.0, buf)
        rows = 1
        flags[FLAG_HISTORY] = 0
        flags[FLAG_MATRIX] = 0
        buf.nsub[0] = 1
        buf.h[0] = dt
        _copy(buf.vn, v)
    for step in range(nsteps):
        t = (step0 + step) * dt  # from the global step index: a run's arithmetic does not depend on its chunks
        nsub = buf.nsub[0]
        _copy(buf.q_s, q)
        _copy(buf.v_s, v)
        _copy(buf.z_s, zb)
        _copy(buf.xdd_s, buf.xdd)
        _copy(buf.a_s, buf.a)
        _copy(buf.vn_s, buf.vn)
        _copy(buf.evt_s, buf.evt)
        _copy(buf.brk_s, buf.brk)
        _copy(buf.lockp_s, buf.lock_prev)
        hist = flags[FLAG_HISTORY]
        loss = acc[ACC_IMPULSE_LOSS]
        while True:
            _set_step(dt / nsub, buf, opts.events == 1)
            flags[FLAG_CHECK_ERROR] = 1 if (opts.error_tol > 0.0 and nsub < MAX_SUBSTEPS) else 0
            code, idx = 0, -1
            for sub in range(nsub):
                code, idx = _advance_events(m, w, x, inp, t + sub * (dt / nsub), dt / nsub, opts, buf, acc, fric)
                if code != 0:
                    break
            if code == 0:
                break
            if (code != NEWTON_FAILED and code != ERROR_TOO_LARGE) or nsub >= MAX_SUBSTEPS:
                return rows, step, code, idx
            if code == ERROR_TOO_LARGE:
                acc[ACC_ERROR_REDOS] += 1.0
            _copy(q, buf.q_s)  # the step again from its start, in twice as many substeps
            _copy(v, buf.v_s)
            _copy(zb, buf.z_s)
            _copy(buf.xdd, buf.xdd_s)
            _copy(buf.a, buf.a_s)
            _copy(buf.vn, buf.vn_s)
            _copy(buf.evt, buf.evt_s)
            _copy(buf.brk, buf.brk_s)
            _copy(buf.lock_prev, buf.lockp_s)
            flags[FLAG_HISTORY] = hist
            acc[ACC_IMPULSE_LOSS] = loss
            nsub *= 2
            acc[ACC_SUBDIVIDED] += 1.0
            acc[ACC_MAX_SUBSTEPS] = max(acc[ACC_MAX_SUBSTEPS], float(nsub))
        buf.nsub[0] = max(1, nsub // 2)
        for k in range(nq):
            if not np.isfinite(q[k]):
                return rows, step + 1, 2, k
        for k in range(nv):
            if not np.isfinite(v[k]):
                return rows, step + 1, 2, nq + k
            if abs(v[k]) > max_speed:
                return rows, step + 1, 3, k
        if (step0 + step + 1) % every == 0:
            _sample(m, w, x, inp, (step0 + step + 1) * dt, fric, row0 + rows, out, acc[ACC_IMPULSE_LOSS],
                    buf)
            rows += 1
    return rows, nsteps, 0, -1
