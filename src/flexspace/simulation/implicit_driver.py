"""The Python side of ``simulate(method="implicit" | "radau3")``: argument checks, the run in wall-time-bounded
chunks of the compiled implicit kernel (generalized-alpha or Radau IIA, simulation/implicit.py), and its result.

Kept out of the kernels' file on purpose: the compiled-kernel cache is keyed by a hash of every
source file that holds kernels (flexspace/__init__.py), so a change here recompiles nothing.
"""

from __future__ import annotations

import numpy as np

from flexspace.dynamics.friction import IMPLICIT, OFF, friction_options
from flexspace.errors import ModelError
from flexspace.robot import _short
from flexspace.model.compiled import FR_STICK, FREE, workspace
from flexspace.simulation.driver import (IMPLICIT_METHODS, _Chunks, _number, _result, check_memory, check_multiple, check_timing,
                                         held_input, report_progress)
from flexspace.simulation.integrate import Segment, SineInput, State, inputs_record, loop_options, sample_buffers, sine_table
from flexspace.simulation import implicit as K

# driver.IMPLICIT_METHODS' scheme each: "radau3" two-stage Radau IIA (order 3), the others generalized-alpha
SCHEMES = {n: K.RADAU_IIA if n == "radau3" else K.GENERALIZED_ALPHA for n in IMPLICIT_METHODS}
RHO_INF_DEFAULT = 0.8
# Newton contraction per iteration above which a kept iteration matrix is formed again: the structural
# matrix costs one evaluation, the differenced one nv (measured on the 12-mode paper robot at 1 ms:
# docs/integrators.md)
REFRESH_RATE = {"structural": 0.05, "differences": 0.25}
NEWTON_MATRICES = {"structural": K.MATRIX_STRUCTURAL, "differences": K.MATRIX_DIFFERENCES}


def newton_matrix_for(newton_matrix, friction_loop: bool, events: bool = False) -> str:
    """The iteration matrix a run uses: ``"auto"`` takes the structural one, except with a friction
    loop whose stick-slip events are not located: there the structural matrix, which knows neither
    the load-friction coupling nor the stuck joints, makes the Newton iteration need redos and
    impulses (measured on paper §4.2 without events, 10 fallbacks and 0.18 deg off the RK4
    reference against 0.09). With events each piece of a step has its friction modes locked, the
    dynamics is smooth and the structural matrix does as well for half the evaluations (§4.2,
    docs/integrators.md)."""
    if not isinstance(newton_matrix, str) or newton_matrix not in ("auto", *NEWTON_MATRICES):
        raise ModelError(f"newton_matrix: must be 'auto', 'structural' (mass matrix, modal and joint stiffness and "
                         f"damping; one evaluation) or 'differences' (nv evaluations), not {newton_matrix!r}")
    if newton_matrix == "auto":
        return "differences" if friction_loop and not events else "structural"
    return newton_matrix


def structural_stiffness_damping(m) -> tuple[np.ndarray, np.ndarray]:
    """``K`` and ``C`` (nv x nv, SI) of the structural iteration matrix (simulation/implicit.py): each
    flexible body's modal stiffness and damping ``K_a``, ``C_a`` on its modal coordinates and each
    Spong joint's spring and damper on its deflection coordinate (system.joint_spring_forces), the
    constant linear terms that make a flexible model stiff."""
    nv = int(m.nv)
    Kx, Cx = np.zeros((nv, nv)), np.zeros((nv, nv))
    for i in range(m.parent.size):
        vs = int(m.vstart[i])
        if m.jk[i] != 0.0 or m.jc[i] != 0.0:  # a Spong joint's spring (a welded body has no coordinate at vs)
            Kx[vs, vs] += m.jk[i]
            Cx[vs, vs] += m.jc[i]
        s = int(m.ns[i])
        if s:
            va = vs + (6 if m.jtype[i] == FREE else int(m.nj[i]))
            Kx[va:va + s, va:va + s] += m.Ka[i, :s, :s]
            Cx[va:va + s, va:va + s] += m.Ca[i, :s, :s]
    return Kx, Cx


NEWTON_MAXIT_MAX = 10_000  # Newton iterations per attempt: converging steps take 2-10; more would only stall a run
NEWTON_TOL_MIN = 1e-14  # relative: below it a converged iterate is round-off, and the test can fail at random


def locates_events(robot, fmode, stick_events) -> bool:
    """Whether the run locates stick-slip events (implicit.py ``_advance_events``): ``stick_events`` None
    or True, the friction loop solved (``friction = "implicit"``) and a friction joint whose law has
    stiction; ``False`` stops the joints at step starts instead (the first-order treatment of rk4)."""
    if stick_events is not None and not isinstance(stick_events, (bool, np.bool_)):
        raise ModelError(f"stick_events: True, False or None (the method's default), not {stick_events!r}")
    m = robot.model
    sticks = m.fr_body.size > 0 and bool(np.any(m.fr_par[:, FR_STICK] > 0))
    if stick_events is not None and not (fmode == IMPLICIT and sticks):  # True or False: either way no effect
        why = "the robot has no friction joints" if m.fr_body.size == 0 else \
            "no joint whose friction law sticks" if fmode == IMPLICIT else \
            f"friction = '{'off' if fmode == OFF else 'lagged'}' (events need the friction loop solved: 'implicit')"
        raise ModelError(f"stick_events = {bool(stick_events)}: the run has no stick-slip events to "
                         f"{'locate' if stick_events else 'leave unlocated'} ({why}); leave it out")
    return (stick_events is None or bool(stick_events)) and fmode == IMPLICIT and sticks


def check_implicit_arguments(rho_inf, newton_tol, newton_maxit) -> tuple[float, float, int]:
    """``rho_inf`` in [0, 1], ``newton_tol`` > 0 (below 1), ``newton_maxit`` an integer >= 2;
    ModelError naming the argument."""
    r = _number("rho_inf", rho_inf)
    if not 0.0 <= r <= 1.0:
        raise ModelError(f"rho_inf: the spectral radius at infinity must be in [0, 1] (1: no numerical damping, "
                         f"0: the most), got {r!r}")
    tol = _number("newton_tol", newton_tol, positive=True)
    if tol >= 1.0:
        raise ModelError(f"newton_tol: the Newton tolerance is relative to the accelerations and must be < 1, got {tol:g}")
    if tol < NEWTON_TOL_MIN:
        raise ModelError(f"newton_tol: {tol!r} is below the round-off of double precision (the tolerance is relative "
                         f"to the accelerations; at least {NEWTON_TOL_MIN:g}): Newton could not reach it")
    if isinstance(newton_maxit, bool) or not isinstance(newton_maxit, (int, np.integer)) or newton_maxit < 2:
        raise ModelError(f"newton_maxit: must be an integer >= 2, not {newton_maxit!r}")
    if newton_maxit > NEWTON_MAXIT_MAX:
        raise ModelError(f"newton_maxit: at most {NEWTON_MAXIT_MAX} Newton iterations per attempt (a step that has "
                         f"not converged by then will not), not {_short(newton_maxit)}")
    return r, tol, int(newton_maxit)


def simulate_implicit(robot, t_end, q0, v0, inputs, dt, sample_dt, max_speed, fmode, ftol, fmaxit, strict, progress,
                      table=None, rho_inf=RHO_INF_DEFAULT, newton_tol=1e-6, newton_maxit=25, error_tol=0.0,
                      newton_matrix="auto", stick_events=None, method="implicit", check_only=False):
    """Run the compiled implicit kernel, generalized-alpha or (``method="radau3"``) Radau IIA (arguments
    checked by driver.simulate but for the method's own). Returns the SimulationResult, as the RK4 run
    gives it, with stats of the method (iteration matrices formed, Newton iterations, friction redos);
    ``check_only``: None once every argument is checked, nothing integrated."""
    stages = SCHEMES[method]
    rho_inf, newton_tol, newton_maxit = check_implicit_arguments(rho_inf, newton_tol, newton_maxit)
    error_tol = _number("error_tol", error_tol, nonneg=True)
    if error_tol >= 1.0:  # (as SciPy's rtol and atol: an error of a whole radian or metre per step)
        raise ModelError(f"error_tol: {error_tol:g} (rad or m) is a local error as large as a whole radian or metre "
                         "per step: the error control would never redo a step; give a tolerance below 1 (e.g. 1e-6), "
                         "or 0 for none")
    if stages == K.RADAU_IIA and error_tol > 0:
        raise ModelError(f"error_tol: method = {method!r} has no error control here (a fixed step; its local error "
                         "is third order); use method = 'implicit' for error control, or a smaller dt")
    events = locates_events(robot, fmode, stick_events)
    newton_matrix = newton_matrix_for(newton_matrix, fmode != OFF and robot.model.fr_body.size > 0, events)
    sample_dt = dt if sample_dt is None else sample_dt
    nsteps, every = check_timing(t_end, dt, sample_dt)
    check_memory(robot, nsteps // every + 1)
    if getattr(inputs, "control_dt", None) is not None:
        check_multiple("control_dt", inputs.control_dt, "dt", dt)
    if check_only:
        return None
    m = robot.model
    nf = m.fr_body.size
    nout = nsteps // every + 1
    out = sample_buffers(nout, robot.nq, robot.nv, nf)
    acc = np.zeros(K.N_ACC_GA)
    am, af, beta, gamma = K.ga_parameters(rho_inf)
    opts = K.GAOptions(float(dt), int(every), float(max_speed), friction_options(fmode, ftol, int(fmaxit)),
                       am, af, beta, gamma, float(newton_tol), int(newton_maxit), float(REFRESH_RATE[newton_matrix]),
                       float(error_tol), NEWTON_MATRICES[newton_matrix], int(events), int(stages))
    w = workspace(m)
    buf = K.ga_buffers(robot.nq, robot.nv, nf, *structural_stiffness_damping(m), stages=stages)
    q, v = q0.copy(), v0.copy()
    x = State(q, v, np.zeros(nf))
    zero = np.zeros(robot.nv)
    sine = isinstance(inputs, SineInput)
    hold = max(1, int(round(getattr(inputs, "control_dt", dt) / dt))) if not sine else nsteps
    u_prev = np.zeros(robot.nv)

    def u_at(t):
        return held_input(robot, inputs, t, q, v, u_prev, w, fmode)

    base = inputs_record(sine_table(zero, zero, zero, zero), robot.nv, table, None)
    # always a FrictionOptions (mode OFF without friction): the generalized-alpha loop is large (about
    # 3 min of first compile), and one compiled form serves runs with and without friction
    fric = loop_options(opts, base, m.fr_body.size)[0] or friction_options(OFF)  # (no prescribed motion here)
    first = base._replace(sine=inputs.table(robot.nv) if sine else sine_table(u_at(0.0), zero, zero, zero))
    chunks = _Chunks()
    rows, step, code, idx = 0, 0, 0, -1
    input_error = ""
    k = 0
    with chunks:
        while k < nsteps and not code and not (chunks.stop and rows):  # (a first call: sample 0 is kept)
            n = min(chunks.size() if sine else hold, nsteps - k)
            try:
                inp = first if (k == 0 or sine) else base._replace(sine=sine_table(u_at(k * dt), zero, zero, zero))
            except ModelError as err:
                input_error = str(err)
                break
            if not sine:
                u_prev = inp.sine.u0
            chunks.start()
            seg = Segment(float(k * dt), int(k), int(n), int(rows))
            r, s_done, code, idx = K.ga_segment(m, w, x, seg, inp, opts, out, acc, buf, fric)
            chunks.done(n)
            rows += r
            step = k + s_done
            k += n
            input_error = report_progress(progress, step * dt, nsteps * dt)
            if input_error:
                break
    newton = code == K.NEWTON_FAILED
    res = _result(robot, nf, nout, every, dt, rows, step, 0 if newton else code, idx, acc, strict, out,
                  interrupted=chunks.stop, input_error=input_error)
    if newton:
        res.status, res.message = "failed", newton_message(robot, (step + 1) * dt, dt, idx, acc, opts)
    n_steps = max(int(step), 1)
    scheme = {} if stages == K.RADAU_IIA else dict(rho_inf=rho_inf, alpha_m=am, alpha_f=af, beta=beta, gamma=gamma)
    res.stats.update(method="radau3" if stages == K.RADAU_IIA else "implicit", **scheme,
                     newton_tol=newton_tol, newton_matrix=newton_matrix,
                     iteration_matrices=int(acc[K.ACC_JACOBIANS]), structural_matrices=int(acc[K.ACC_STRUCTURAL]),
                     matrix_fallbacks=int(acc[K.ACC_FALLBACKS]),
                     newton_iterations=int(acc[K.ACC_NEWTON_ITER]),
                     # per output step (its event pieces, locating steps and redos included), and the most
                     # in one Newton solve: two different units, named so
                     newton_iterations_per_step=float(acc[K.ACC_NEWTON_ITER] / n_steps),
                     newton_max_iterations_per_solve=int(acc[K.ACC_NEWTON_MAX]),
                     friction_redos=int(acc[K.ACC_FRICTION_REDOS]), history_restarts=int(acc[K.ACC_RESTARTS]),
                     subdivided_steps=int(acc[K.ACC_SUBDIVIDED]), max_substeps=max(1, int(acc[K.ACC_MAX_SUBSTEPS])),
                     error_redos=int(acc[K.ACC_ERROR_REDOS]), error_tol=error_tol, stick_events=events,
                     events_located=int(acc[K.ACC_EVENTS]), event_steps=int(acc[K.ACC_LOCATE_STEPS]))
    return res


def error_tol_warnings(stats: dict) -> list[str]:
    """A warning when error control asked for a tolerance some steps did not reach even in the most
    substeps (K.MAX_SUBSTEPS): those steps were kept as they were, which the caller must hear."""
    tol = stats.get("error_tol", 0.0)
    if tol > 0 and stats.get("error_redos", 0) > 0 and stats.get("max_substeps", 1) >= K.MAX_SUBSTEPS:
        return [f"error_tol = {tol:g}: steps redone for it reached the limit of {K.MAX_SUBSTEPS} substeps and were "
                "kept there; the tolerance may not be met in them (it may be below the round-off of the "
                "coordinates): raise error_tol or lower dt"]
    return []


def newton_message(robot, t, dt, idx, acc, opts) -> str:
    """The message of a step whose Newton iteration did not converge (ga_segment's NEWTON_FAILED)."""
    label = robot.v_labels[idx] if 0 <= idx < robot.nv else "?"
    corr = acc[K.ACC_FAIL_CORRECTION]
    its = int(acc[K.ACC_FAIL_ITER])
    head = (f"Newton did not converge in the implicit step to t = {t:.6g} s, even in {K.MAX_SUBSTEPS} substeps: "
            f"after {its} iterations with a new iteration matrix the correction was still {corr:.3g} of the "
            f"accelerations (largest on '{label}'; newton_tol = {opts.tol:g})")
    if acc[K.ACC_FAIL_CROSSING]:
        cause = ("; a friction joint's slip rate kept changing sign inside the step after it was stopped at the "
                 "step start: use a smaller dt")
    else:
        cause = ("; the state is degenerate or the model too nonlinear there for the step: use a smaller dt "
                 "(or raise newton_maxit)")
    return head + cause + "; every sample before is kept"
