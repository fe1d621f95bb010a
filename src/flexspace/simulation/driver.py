"""The Python side of :func:`simulate`: the argument checks (before any compiled code runs), the
RK4 driver around the compiled loop of simulation/integrate.py (chunks, Ctrl-C, progress, the
result), and the adaptive SciPy methods. The implicit method's driver is implicit_driver.py.

This module holds no compiled kernels, so changing a check here keeps the kernel cache
(flexspace/__init__.py keys it by the kernels' sources only).
"""

from __future__ import annotations

import time

import numpy as np

from flexspace.dynamics.friction import IMPLICIT, LAGGED, N_INFO, OFF, STUCK, friction_options
from flexspace.dynamics.prescribed import STALL_TOL
from flexspace.errors import ModelError, NumericalError
from flexspace.model.compiled import FREE, workspace
from flexspace.model.schema import MAX_MAGNITUDE, huge_integer, refuse_huge
from flexspace.simulation import ahead
from flexspace.simulation.assumptions import choose_method, control_warnings, deflection_warnings, step_warning
from flexspace.simulation.feedback import ControlLoop
from flexspace.simulation.inputs import TimeTable
from flexspace.robot import (MAX_ITERATIONS, ChunkTimer, Robot, _refuse_non_real, _short, friction_tolerance,
                             refuse_friction_without_joints, refuse_initial_speed, speed_limit)
from flexspace.simulation.integrate import (ACC_EVALUATIONS, ACC_IMPULSE_LOSS, ACC_ITER_SUM, ACC_MAX_ITER,
                                            ACC_MAX_RESIDUAL, ACC_NONCONVERGED, ACC_REFINED_STEPS, N_OUT_FRICTION,
                                            Cycles, Segment, SimulationResult, SineInput, State,
                                            _METHODS_ADAPTIVE, _normalize_quaternions, inputs_record, loop_options,
                                            rk4_feedback, rk4_segment, sample_buffers, sine_table, step_buffers,
                                            step_options)


def _failure_message(robot, t, code, index, v0=None, dt=None, u0=None):
    """The message of a failed run; ``v0``, ``dt``, ``u0``: the run's initial speeds, step and input at t =
    0 (simulate checked Z at q0 before the run, check_arguments, so a Z failing in the first step is the
    state blowing up, driven by the speeds or the inputs)."""
    if code == 1 and t == 0.0:
        if v0 is not None:  # Z depends on q only, and it was positive definite at q0
            causes = []
            for what, x, unit in (("initial speed", v0, ""), ("input at t = 0", u0, " N or N m")):
                if x is not None and np.any(x != 0):
                    k = int(np.argmax(np.abs(x)))
                    causes.append(f"the largest {what} is {x[k]:g}{unit} for '{robot.v_labels[k]}'")
            cause = " and ".join(causes) if causes else "the initial speeds and the inputs are zero"
            return (f"the state blew up within the first step (dt = {dt:g} s; Z lost positive definiteness although "
                    f"it is positive definite at q0): {cause}; give smaller initial speeds or inputs, or a smaller dt")
        return ("Z is not positive definite at the initial state (t = 0): check q0 / the initial coordinates "
                "and the robot's masses and inertias")
    if code == 1:
        return f"Z lost positive definiteness at t = {t:.6g} s (state degenerate or blown up)"
    if code == 2:
        lab = robot.q_labels[index] if index < robot.nq else robot.v_labels[index - robot.nq]
        return f"non-finite value of '{lab}' at t = {t:.6g} s"
    if code == 4:
        return (f"the prescribed motion could not be imposed at t = {t:.6g} s (Newton on the forces that "
                f"impose it stalled above {STALL_TOL:g} of the accelerations)")
    return f"speed '{robot.v_labels[index]}' exceeded the blow-up limit at t = {t:.6g} s"


DEFAULT_DT = 1e-3  # s: the fixed-step methods' step when none is given


class _Default:
    """simulate's own default of a method's option: a value the caller gave, even an equal one, is not one,
    so an option the method does not read is refused whenever it is given (``rho_inf=0.8`` with RK4)."""


class _DefaultFloat(float, _Default):
    pass


class _DefaultInt(int, _Default):
    pass


class _DefaultStr(str, _Default):
    pass


def simulate(robot, t_end: float, q0=None, v0=None, inputs=None, method: str = "rk4", dt: float | None = None,
             sample_dt: float | None = None, rtol: float = _DefaultFloat(1e-9), atol: float = _DefaultFloat(1e-11),
             max_speed: float = 1e4, friction: str = "auto", friction_tol: float = _DefaultFloat(1e-12),
             friction_maxit: int = _DefaultInt(50), strict_friction: bool = False, progress=None,
             kink_substeps: int = _DefaultInt(1), motion: dict | None = None, rho_inf: float = _DefaultFloat(0.8),
             newton_tol: float = _DefaultFloat(1e-6), newton_maxit: int = _DefaultInt(25),
             error_tol: float = _DefaultFloat(0.0), newton_matrix: str = _DefaultStr("auto"),
             stick_events: bool | None = None, check_only: bool = False,
             _ahead: bool = False) -> SimulationResult | None:
    """Integrate the robot from ``(q0, v0)`` (default: neutral, at rest) for ``t_end`` s.

    ``inputs``: None (no applied force), an array (constant ``f_e``, length nv), a
    :class:`SineInput`, a ``TimeTable`` of nv channels (simulation/inputs.py: tables with hold,
    linear or cubic interpolation, sampled functions; evaluated at every stage), or a callable
    ``u(t, q, v)`` (sampled at each step start and held over the step).

    ``motion`` (RK4): ``{v label: path}`` makes those coordinates (revolute joints, the base's
    position, modal coordinates) follow ``path`` exactly: a ``TimeTable`` of one channel, or a
    function ``f(t) -> (q, q_dot, q_ddot, ...)`` for an array of times (the protocol of
    ``trajectory.*``), resampled at the step as a C2 quintic (exact at every step). Their
    acceleration is imposed and the force that does it is solved for at every stage;
    ``result.u`` holds every applied force, so its column of a prescribed coordinate is the
    force (N) or torque (N m) of the motion (plus any input on it). The path sets their initial
    values; ``q0``/``v0`` there are ignored. ``method``: ``"rk4"`` (fixed step ``dt``, default 1e-3 s, compiled),
    ``"implicit"`` (alias ``"generalized-alpha"``: fixed step ``dt``, compiled; for stiff models,
    whose highest mode makes RK4 need a tiny step; simulation/implicit.py, docs/integrators.md),
    ``"radau3"`` (two-stage Radau IIA: the same, third order and L-stable, for long runs; it reads the
    implicit method's options but ``rho_inf`` and ``error_tol``), ``"auto"`` (RK4 where its step ``dt`` is
    stable on the model's highest mode at the initial state, else ``"implicit"``; its choice and why in
    ``result.stats["method"]``, ``["method_choice"]``; it reads ``dt`` of the methods' own options) or a SciPy method name (adaptive; ``rtol``/``atol``; no friction). Samples every ``sample_dt`` s
    (default: ``dt`` for the fixed-step methods, 0.01 s adaptive). The implicit method's
    ``rho_inf`` in [0, 1] is its spectral radius at infinity (1: no numerical damping, the
    trapezoidal rule; lower damps the modes above the step's resolution more), ``newton_tol`` the
    tolerance of its Newton correction relative to the accelerations, ``newton_maxit`` the
    iterations allowed per attempt, ``error_tol`` (rad or m; 0 = off) the local error a step may
    make before it is redone in substeps (error control inside the fixed output step),
    ``newton_matrix`` its iteration matrix: ``"structural"`` (the mass matrix with the modal and joint
    stiffness and damping, one evaluation to form), ``"differences"`` (differenced, nv evaluations,
    the friction loop inside) or ``"auto"`` (default: structural without friction, differenced with
    it); the converged steps agree to ``newton_tol``; ``stick_events`` (None: on with the friction loop
    solved) cuts each step at its stick-slip events (a slip rate through zero, a held joint's torque at
    mu_s L), so Coulomb friction keeps the method's second order (False: joints stopped at step starts,
    first order; docs/integrators.md); it runs
    inputs, tables, callables and controllers (sampled and held as with RK4) and friction, not
    prescribed ``motion`` nor ``kink_substeps``.

    ``friction``: ``"auto"`` (``"implicit"`` when the robot has friction joints),
    ``"implicit"`` (the load-friction loop solved at every evaluation to
    ``friction_tol``), ``"lagged"`` (loads of the previous step) or ``"off"``. Friction
    outputs per sample are in ``result.friction`` (friction.friction_outputs); with
    ``strict_friction`` a loop that does not converge stops the run. ``progress``: a callable
    ``progress(t_reached, t_end)`` called as the run advances (RK4). ``kink_substeps`` (RK4):
    a step in which the friction torque passes a kink (an adams joint's slip speed crossing
    ``v_s`` or ``1.5 v_s``, a load component changing sign) is redone in that many substeps
    (rk4_segment); 1 = off. ``check_only``: check every argument as the run would, then return None
    without integrating (a scenario checks each of its variants so before the first runs).

    (``_ahead``, private: the run of a second process that compiles the loop ahead of the real run,
    simulation/ahead.py; it leaves out the two checks that need other kernels, Z at ``q0`` and the
    step against the highest mode, which the real run makes.)
    """
    given = dict(locals())  # (method="auto" runs simulate again with the method it chose)
    check_robot(robot)
    if not isinstance(check_only, (bool, np.bool_)):
        raise ModelError(f"check_only: True or False, not {check_only!r}")
    _refuse_unused_options(method, dict(dt=dt, kink_substeps=kink_substeps, rho_inf=rho_inf, newton_tol=newton_tol,
                                        newton_maxit=newton_maxit, error_tol=error_tol, newton_matrix=newton_matrix,
                                        stick_events=stick_events, rtol=rtol, atol=atol))
    dt = _number("dt", DEFAULT_DT if dt is None else dt, positive=True)
    t_end = _number("t_end", t_end, positive=True)
    if isinstance(method, str) and method == "auto":
        return _simulate_auto(given, dt)
    if not isinstance(strict_friction, (bool, np.bool_)):
        raise ModelError(f"strict_friction: True or False, not {strict_friction!r}")
    if progress is not None and not callable(progress):
        raise ModelError(f"progress: a callable progress(t_reached, t_end) or None, not {type(progress).__name__}")
    if motion is not None and not isinstance(motion, dict):
        raise ModelError(f"motion: a dict {{v label: path}} (a TimeTable of one channel or f(t) -> (q, q_dot, "
                         f"q_ddot)), not {type(motion).__name__}")
    table = None
    if isinstance(inputs, TimeTable):  # evaluated at every stage, added to a zero SineInput
        if inputs.coef.ndim != 3 or inputs.coef.shape[1] != robot.nv:
            raise ModelError(f"inputs: a TimeTable needs {robot.nv} channels (one per coordinate of v), "
                             f"not {inputs.coef.shape[1] if inputs.coef.ndim == 3 else inputs.coef.shape}")
        check_table(inputs, "inputs")
        b = np.asarray(inputs.breaks, float)
        if b.size > 1 and isinstance(t_end, (int, float, np.integer, np.floating)) and np.isfinite(t_end) and \
                (b[0] >= t_end or b[-1] <= 0.0):  # held at one end over the whole run: a constant, not the table
            raise ModelError(f"inputs: the table's times {b[0]:g} to {b[-1]:g} s do not overlap the run (0 to "
                             f"{float(t_end):g} s); times are in seconds")
        table, inputs = inputs, None
    q0, v0, inputs = check_arguments(robot, q0, v0, inputs, z_check=not _ahead)
    _number("max_speed", max_speed, positive=True)
    speed_limit("max_speed", max_speed)
    refuse_initial_speed(v0, float(max_speed), robot.v_labels)
    _number("friction_tol", friction_tol, positive=True)
    friction_tolerance("friction_tol", friction_tol)
    nf = robot.model.fr_body.size
    modes = {"implicit": IMPLICIT, "lagged": LAGGED, "off": OFF, "auto": IMPLICIT if nf else OFF}
    if not isinstance(friction, str) or friction not in modes:
        raise ModelError(f"friction: must be one of {', '.join(modes)}, not {friction!r}")
    fmode = modes[friction]
    refuse_friction_without_joints(robot, friction)
    if fmode == OFF or not nf:  # options of the friction loop, given for a run without one
        why = "friction = 'off'" if nf else "the robot has no friction joints"
        for key, value in (("friction_tol", friction_tol), ("friction_maxit", friction_maxit)):
            if not isinstance(value, _Default):
                raise ModelError(f"{key}: not used: the run has no friction loop ({why}); leave it out")
        if strict_friction:
            raise ModelError(f"strict_friction: not used: the run has no friction loop ({why}); leave it out")
    if (isinstance(friction_maxit, bool) or not isinstance(friction_maxit, (int, float, np.integer, np.floating))
            or huge_integer(friction_maxit) or not np.isfinite(friction_maxit) or int(friction_maxit) != friction_maxit
            or not 1 <= friction_maxit <= MAX_ITERATIONS):
        raise ModelError(f"friction_maxit: must be an integer in [1, {MAX_ITERATIONS:.0e}], not {_short(friction_maxit)} "
                         "(the friction loop's iterations per evaluation; 50 is the default)")
    cdt = getattr(inputs, "control_dt", None)
    if (isinstance(method, str) and method in METHOD_READS and cdt is not None and not isinstance(cdt, bool)
            and isinstance(cdt, (int, float, np.integer, np.floating)) and cdt > t_end * (1 + 1e-9)):
        raise ModelError(f"control_dt: {float(cdt):g} s is longer than the run (t_end = {t_end:g} s): the controller "
                         "would act once")
    if isinstance(method, str) and method in FIXED_STEP_METHODS and isinstance(inputs, SineInput):
        check_sine_nyquist(inputs, dt)
    if isinstance(method, str) and method in IMPLICIT_METHODS:
        from flexspace.simulation.implicit_driver import simulate_implicit

        if motion:
            raise ModelError(f"motion: prescribed motion runs with method='rk4' (method {method!r} does not "
                             "impose it)")
        if not check_only:
            ahead.wait()  # the loop compiled by a second process: read from the cache, not compiled again
        res = simulate_implicit(robot, t_end, q0, v0, inputs, dt, sample_dt, max_speed, fmode, friction_tol,
                                friction_maxit, strict_friction, progress, table, rho_inf, newton_tol, newton_maxit,
                                error_tol, newton_matrix, stick_events, method, check_only)
        if check_only:
            return None
        from flexspace.simulation.implicit_driver import error_tol_warnings

        res.warnings = control_warnings(inputs) + deflection_warnings(robot, res.q, res.t) + error_tol_warnings(res.stats)
        return res
    if method == "rk4":
        sample_dt = dt if sample_dt is None else sample_dt
        nsteps, every = check_timing(t_end, dt, sample_dt)
        check_memory(robot, nsteps // every + 1)
        if getattr(inputs, "control_dt", None) is not None:
            check_multiple("control_dt", inputs.control_dt, "dt", dt)
        if (isinstance(kink_substeps, bool) or not isinstance(kink_substeps, (int, float, np.integer, np.floating))
                or huge_integer(kink_substeps) or not np.isfinite(kink_substeps) or int(kink_substeps) != kink_substeps
                or not 1 <= kink_substeps <= MAX_KINK_SUBSTEPS):
            raise ModelError(f"kink_substeps: must be an integer in [1, {MAX_KINK_SUBSTEPS}], not {_short(kink_substeps)} "
                             "(each step across a kink is redone in that many RK4 substeps; more would not return "
                             "for hours)")
        if kink_substeps > 1 and (fmode == OFF or not nf):
            raise ModelError(f"kink_substeps = {kink_substeps:g}: the run has no friction kinks to refine ("
                             + ("friction = 'off'" if nf else "the robot has no friction joints") + "); leave it out")
        path = _prescribed_path(robot, motion, nsteps * dt, dt, fmode != OFF) if motion else None
        if path is not None:
            refuse_inputs_on_prescribed(robot, inputs, table, path[0])
        if check_only:
            return None
        before = [w for w in [None if _ahead else step_warning(robot, dt, q0, v0)] if w] + control_warnings(inputs)
        ahead.wait()  # the loop compiled by a second process: read from the cache, not compiled again
        res = _simulate_rk4(robot, q0, v0, inputs, dt, nsteps, every, max_speed, fmode, friction_tol,
                            int(friction_maxit), strict_friction, progress, int(kink_substeps), table, path)
        res.warnings = before + deflection_warnings(robot, res.q, res.t)
        return res
    if motion or table is not None:
        raise ModelError("motion, inputs: prescribed motion and input tables run with method='rk4' (the compiled loop; "
                         "tables also with method='implicit')")
    if not isinstance(method, str) or method not in _METHODS_ADAPTIVE:
        raise ModelError(f"method: unknown method {method!r} (rk4, implicit (alias generalized-alpha), radau3, auto or one of "
                         f"{', '.join(_METHODS_ADAPTIVE)})")
    if fmode != OFF:
        raise ModelError("friction: adaptive methods run without friction here (stick-slip needs the fixed-step "
                         "integrator's event handling); use method='rk4' or friction='off'")
    _number("t_end", t_end, positive=True)
    sample_dt = min(0.01, t_end) if sample_dt is None else sample_dt
    _number("sample_dt", sample_dt, positive=True)
    if sample_dt > t_end * (1 + 1e-9):
        raise ModelError(f"sample_dt: {sample_dt:g} s is longer than the run (t_end = {t_end:g} s)")
    rtol = _number("rtol", rtol, positive=True)
    if rtol < MIN_RTOL:
        raise ModelError(f"rtol: {rtol:g} is below what SciPy's {method} can hold ({MIN_RTOL:.3g}, 100 machine "
                         "epsilons; it would raise it without a word here)")
    if rtol >= 1.0:
        raise ModelError(f"rtol: {rtol:g} allows an error as large as the solution itself; it must be below 1 "
                         "(1e-6 to 1e-10 is usual)")
    atol = _number("atol", atol, positive=True)
    if atol >= 1.0:
        raise ModelError(f"atol: {atol:g} m or rad allows an error of a whole metre or radian; it must be below 1 "
                         "(1e-8 to 1e-12 is usual)")
    check_memory(robot, int(t_end / sample_dt) + 2)
    if check_only:
        return None
    ahead.wait()
    res = _simulate_adaptive(robot, q0, v0, inputs, t_end, method, sample_dt, rtol, atol, max_speed, progress)
    res.warnings = control_warnings(inputs) + deflection_warnings(robot, res.q, res.t)
    return res


def _simulate_auto(given: dict, dt: float) -> SimulationResult | None:
    """``simulate(method="auto")`` (``given``: its arguments): RK4 when its step ``dt`` is stable on the
    model's highest mode at the initial state (``dt omega_max`` within STEP_MARGIN of RK4's limit),
    else the implicit method (generalized-alpha, stable at any step; it damps the modes the step
    cannot resolve); prescribed motion always RK4 (the implicit method does not impose it). The choice
    and its numbers are in ``result.stats["method"]`` and ``["method_choice"]``. A check
    (``check_only``) checks the arguments for each method it may choose."""
    robot = given["robot"]
    if given["check_only"]:
        for method in ("rk4",) if given["motion"] else ("rk4", "implicit"):
            simulate(**{**given, "method": method})
        return None
    q0, v0, _ = check_arguments(robot, given["q0"], given["v0"], None)
    method, why = choose_method(robot, dt, q0, v0, prescribed=bool(given["motion"]))
    res = simulate(**{**given, "method": method})
    res.stats.update(method=method, method_choice=why)
    return res


def integrated_coordinates(robot) -> dict:
    """{v index: q index} of the coordinates whose q is the integral of v (all but a free base's attitude)."""
    m = robot.model
    q_of_v = {}
    for i in range(m.parent.size):
        vs, qs, nj, ns = int(m.vstart[i]), int(m.qstart[i]), int(m.nj[i]), int(m.ns[i])
        if m.jtype[i] == FREE:
            for k in range(3):  # the position; the attitude is a quaternion, not the integral of omega
                q_of_v[vs + k] = qs + k
            qa = qs + 7
        else:
            for k in range(nj):
                q_of_v[vs + k] = qs + k
            qa = qs + nj
        for k in range(ns):
            q_of_v[vs + nj + k] = qa + k
    return q_of_v


def check_motion_coordinate(robot, label, q_of_v=None, where: str = "motion", friction: bool = True) -> None:
    """ModelError unless ``label`` is a coordinate a prescribed motion can drive: a v label whose q is
    its integral (not a base angular velocity), and, in a run with friction (``friction``), not the slip
    coordinate of a friction joint."""
    if label not in robot.v_labels:
        raise ModelError(f"{where}: '{label}' is not a coordinate of v (one of {', '.join(robot.v_labels)})")
    j = robot.v_labels.index(label)
    if j not in (integrated_coordinates(robot) if q_of_v is None else q_of_v):
        raise ModelError(f"{where}: '{label}' is a base angular velocity; the attitude cannot be prescribed "
                         "coordinate by coordinate (fix the base with a fixed joint instead)")
    if friction and j in set(int(x) for x in robot.model.fr_v):
        raise ModelError(f"{where}: '{label}' is the slip coordinate of a friction joint; its torque under a "
                         "prescribed motion includes the friction: prescribe the drive without friction there "
                         "(or run with friction = 'off')")


def _path_samples(path, t, where: str) -> list:
    """Value, rate and acceleration of the path ``f(t) -> (q, q_dot, q_ddot, ...)`` at the times ``t``:
    each an array of t.size real, finite numbers within 1e15; ModelError naming ``where`` otherwise
    (a path that raises, returns scalars, two columns, text or complex numbers)."""
    names = ("value", "rate", "acceleration")
    try:
        out = path(t)
    except (KeyboardInterrupt, ModelError):
        raise
    except Exception as err:
        raise ModelError(f"{where}: the path f(t) raised for the {t.size} step times: {type(err).__name__}: "
                         f"{(str(err).splitlines() or [''])[0]}") from None
    if not isinstance(out, tuple) or len(out) < 3:
        raise ModelError(f"{where}: f(t) must return (q, q_dot, q_ddot, ...) for an array of times")
    samples = []
    for k, x in enumerate(out[:3]):
        a = np.asarray(x)
        if a.dtype.kind not in "iuf":
            kind = {"b": "booleans", "c": "complex numbers", "U": "text", "S": "text"}.get(a.dtype.kind, a.dtype.name)
            raise ModelError(f"{where}: the path's {names[k]} must be real numbers, got {kind}")
        if a.shape not in ((t.size,), (t.size, 1)):
            raise ModelError(f"{where}: the path's {names[k]} has shape {a.shape} for {t.size} times; expected "
                             f"({t.size},), one value per time (one coordinate per path)")
        a = a.astype(float).reshape(t.size)
        if not np.all(np.isfinite(a)):
            i = int(np.flatnonzero(~np.isfinite(a))[0])
            raise ModelError(f"{where}: the path's {names[k]} is not finite at t = {t[i]:.6g} s")
        if np.max(np.abs(a), initial=0.0) > 1e15:
            i = int(np.argmax(np.abs(a)))
            raise ModelError(f"{where}: the path's {names[k]} {a[i]:g} at t = {t[i]:.6g} s is beyond 1e+15 in "
                             "magnitude (SI units)")
        samples.append(a)
    return samples


def _path_time_scale(path):
    """(name, seconds) of the shortest time over which a flexspace trajectory object changes (a
    profile's t_e, a ramp's t_ramp, a waypoint segment), or None for another callable."""
    from flexspace.simulation import trajectory as tr

    if isinstance(path, tr.RampToRate):
        return "t_ramp", float(path.t_ramp)
    if isinstance(path, tr.Waypoints):
        return "shortest segment", float(np.min(np.diff(path.times)))
    if isinstance(path, tr.Trajectory):
        return "duration t_e", float(path.t_e)
    return None


def refuse_inputs_on_prescribed(robot, inputs, table, prescribed) -> None:
    """ModelError when a constant, sine or table input acts on a coordinate a motion prescribes: that coordinate's
    force is solved for so that it follows its path (result.u holds the sum), so the input changed nothing in the
    run, not even result.u, and was accepted without a word (issue 17, probe 7). Callables and controllers are not
    looked into (their output at a coordinate is the same sum)."""
    from flexspace.simulation.control import JointPD, RealisableComputedTorque

    wrapped = inputs._fn if isinstance(inputs, CheckedInput) else inputs  # (the checked wrapper of a callable)
    if isinstance(wrapped, (JointPD, RealisableComputedTorque)):  # they drive the joints' motor angles only
        drives = [j.motor_v for j in robot.joints]
        if drives and set(drives) <= set(int(k) for k in prescribed):
            raise ModelError(f"inputs: the {type(wrapped).__name__} controller drives the joints' motor angles only ("
                             + ", ".join(robot.v_labels[k] for k in drives) + "), and motion prescribes every one of "
                             "them: their forces are solved for, so the controller changes nothing; leave it out or "
                             "prescribe fewer joints")
    cols = []
    if isinstance(inputs, SineInput):
        u0, amp, _, _ = inputs.arrays(robot.nv)
        cols = [(k, "inputs", max(abs(u0[k]), abs(amp[k]))) for k in prescribed]
    if table is not None:
        values = np.abs(np.asarray(table.coef, float)).max(axis=(0, 2)) if np.size(table.coef) else np.zeros(robot.nv)
        cols += [(k, "inputs (the table)", values[k]) for k in prescribed]
    for k, what, size in cols:
        if size > 0.0:
            raise ModelError(f"{what}: {size:g} on "
                             f"'{robot.v_labels[k]}', which motion prescribes: the force there is solved for so that it "
                             "follows its path (result.u holds it), so this input changes nothing; set it to 0 there")


def _prescribed_path(robot, motion: dict, t_end: float, dt: float, friction: bool = True):
    """``(v indices, q indices, TimeTable)`` of the prescribed coordinates of ``motion``, sampled on
    the step grid as a C2 quintic through each path's value, rate and acceleration; ``friction``: the
    run has friction (check_motion_coordinate)."""
    from flexspace.simulation.inputs import evaluate, quintic_hermite

    q_of_v = integrated_coordinates(robot)
    t = np.arange(int(round(t_end / dt)) + 1) * dt
    vidx, qidx, Q, QD, QDD = [], [], [], [], []
    for label, path in motion.items():
        check_motion_coordinate(robot, label, q_of_v, friction=friction)
        j = robot.v_labels.index(label)
        if isinstance(path, TimeTable):
            if path.coef.shape[1] != 1:
                raise ModelError(f"motion['{label}']: a TimeTable of one channel, not {path.coef.shape[1]}")
            check_table(path, f"motion['{label}']")
            samples = [evaluate(path, t, k)[:, 0] for k in range(3)]
        elif callable(path):
            samples = _path_samples(path, t, f"motion['{label}']")
            span = _path_time_scale(path)
            if span is not None and span[1] < 2 * dt * (1 - 1e-9):
                raise ModelError(f"motion['{label}']: its {span[0]} is {span[1]:g} s, shorter than two steps (2 dt = "
                                 f"{2 * dt:g} s): the step grid cannot follow the path; lengthen it or lower dt")
        else:
            raise ModelError(f"motion['{label}']: a TimeTable or a function f(t) -> (q, q_dot, q_ddot), "
                             f"not {type(path).__name__}")
        for k, s in enumerate(samples):
            what = ('value', 'rate', 'acceleration')[k]
            if not np.all(np.isfinite(s)):
                raise ModelError(f"motion['{label}']: the path's {what} is not finite")
            if np.max(np.abs(s), initial=0.0) > MAX_MAGNITUDE:  # (a table's rates between close knots)
                i = int(np.argmax(np.abs(s)))
                raise ModelError(f"motion['{label}']: the path's {what} {s[i]:g} at t = {t[i]:.6g} s is beyond "
                                 f"{MAX_MAGNITUDE:g} in magnitude (SI units)")
        vidx.append(j)
        qidx.append(q_of_v[j])
        Q.append(samples[0])
        QD.append(samples[1])
        QDD.append(samples[2])
    return (np.array(vidx, np.int64), np.array(qidx, np.int64),
            quintic_hermite(t, np.column_stack(Q), np.column_stack(QD), np.column_stack(QDD)))


# ------------------------------------------------------------------------------------------------
# Argument checks of simulate() (Python side, before any compiled code runs). Errors are ModelError
# naming the argument; scenarios call check_timing / check_memory with their own key names.

def _number(name, x, positive=False, nonneg=False):
    """``x`` as a finite float (> 0 with ``positive``, >= 0 with ``nonneg``), or ModelError naming it."""
    if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
        text = " ".join(repr(x).split())  # one line (an array's repr spans several)
        raise ModelError(f"{name}: must be a number, got {type(x).__name__} {text[:60] + ('...' if len(text) > 60 else '')}")
    refuse_huge(x, name)
    # a float32 (or float16) is taken as the decimal it prints: float(np.float32(0.1)) is 0.100000001,
    # which no step divides evenly
    x = float(str(x)) if isinstance(x, np.floating) and x.dtype.itemsize < 8 else float(x)
    if not np.isfinite(x):
        raise ModelError(f"{name}: must be a finite number, got {x}")
    if positive and x <= 0.0:
        raise ModelError(f"{name}: must be > 0, got {x:g}")
    if nonneg and x < 0.0:
        raise ModelError(f"{name}: must be >= 0, got {x:g}")
    return x


# A fixed-step run of more steps than this is refused: at 1e4 steps a second (the paper robot, RK4,
# this machine) 1e8 steps are about 3 h; more is a mistyped dt or t_end (dt = 1e-12 s over 2 s is
# 2e12 steps), not a simulation. A longer study runs as several shorter runs.
MAX_STEPS = 10**8
# kink_substeps beyond this would make one step take longer than a whole run (and a compiled step
# cannot be interrupted): 1e9 substeps is a typo
MAX_KINK_SUBSTEPS = 1000
# SciPy's adaptive methods raise an rtol below 100 machine epsilons to that value with a warning:
# refused instead, so the tolerance run is the one asked for
MIN_RTOL = 100 * np.finfo(float).eps


def check_step_count(steps: float, what: str, fix: str) -> None:
    """ModelError when a fixed-step run would take more than MAX_STEPS steps."""
    if steps > MAX_STEPS:
        raise ModelError(f"{what} is {steps:.3g} steps, more than the {MAX_STEPS:.0e} a fixed-step run may take "
                         f"(hours: about 1e4 steps a second); raise {fix} or split the run")


# The options only some methods read: another method given a value other than simulate's default is
# refused (it would be ignored without a word)
METHOD_READS = {"rk4": ("dt", "kink_substeps"),
          "implicit": ("dt", "rho_inf", "newton_tol", "newton_maxit", "error_tol", "newton_matrix", "stick_events")}
METHOD_READS["generalized-alpha"] = METHOD_READS["implicit"]
METHOD_READS["radau3"] = tuple(k for k in METHOD_READS["implicit"] if k not in ("rho_inf", "error_tol"))
METHOD_READS["auto"] = ("dt",)  # (rk4 or implicit, chosen at the run: only the options both read)
IMPLICIT_METHODS = ("implicit", "generalized-alpha", "radau3")  # the compiled implicit kernel (implicit_driver.py)
FIXED_STEP_METHODS = ("rk4",) + IMPLICIT_METHODS + ("auto",)


def _refuse_unused_options(method, given: dict) -> None:
    """ModelError naming an option that ``method`` does not read but was given (``simulate(method="rk4",
    rho_inf=0.8)``, ``method="DOP853", dt=0.5``): any value but simulate's own default (:class:`_Default`;
    None for ``dt`` and ``stick_events``)."""
    if not isinstance(method, str) or (method not in METHOD_READS and method not in _METHODS_ADAPTIVE):
        return  # an unknown method: simulate's own check names it
    reads = METHOD_READS.get(method, ("rtol", "atol"))
    for key, value in given.items():
        if key not in reads and not (value is None or isinstance(value, _Default)):
            raise ModelError(f"{key}: not used by method {method!r} (it reads {', '.join(reads)}); leave it out or "
                             "change method")


def stop_if_interrupted(res, what: str) -> None:
    """A loop of runs (a fit, a convergence study) stops at Ctrl-C: ``simulate`` ends an interrupted
    run with ``status = "interrupted"`` (its samples kept), which the loop must not take for a result
    and go on; KeyboardInterrupt naming ``what`` and the time reached."""
    if res.status == "interrupted":
        raise KeyboardInterrupt(f"{what} interrupted (Ctrl-C) at t = {res.t_reached:.6g} s")


def check_robot(robot, name="robot"):
    """ModelError unless ``robot`` is a :class:`flexspace.Robot`."""
    if not isinstance(robot, Robot):
        raise ModelError(f"{name}: expected a flexspace Robot (flexspace.load_robot, preset or robot_from_dict), "
                         f"got {type(robot).__name__}")


def check_multiple(name, x, of_name, of, rel=1e-9) -> int:
    """``x / of`` as an integer >= 1 when ``x`` is a whole multiple of ``of`` (to ``rel`` of ``x``),
    else ModelError naming both."""
    x, of = _number(name, x, positive=True), _number(of_name, of, positive=True)
    n = int(round(x / of))
    if n < 1:
        raise ModelError(f"{name}: {x:g} s is shorter than {of_name} = {of:g} s")
    if abs(n * of - x) > rel * x:
        raise ModelError(f"{name}: {x:g} s is not a whole multiple of {of_name} = {of:g} s ({x / of:.6g} steps); "
                         f"use e.g. {n * of:g} or {(n + 1) * of:g}")
    return n


def check_sine_nyquist(inputs, dt) -> None:
    """ModelError when a SineInput's frequency is at or above the fixed step's Nyquist frequency: the
    stages sample it at (or near) its zeros, and the run follows something else (at 1 kHz and dt = 1 ms
    it is zero at every stage: the unforced run, status ok). The scenario's inputs.frequency_hz has the
    same rule (io/scenario.py)."""
    if inputs.omega is None or inputs.amplitude is None or not isinstance(dt, (int, float, np.floating)):
        return
    live = np.flatnonzero(np.asarray(inputs.amplitude) != 0)
    if not live.size or not (np.isfinite(dt) and dt > 0):
        return
    k = live[np.argmax(np.abs(np.asarray(inputs.omega)[live]))]
    f = abs(float(inputs.omega[k])) / (2 * np.pi)
    if f * dt >= 0.5:
        raise ModelError(f"inputs.omega[{k}]: {f:g} Hz is at or above the step's Nyquist frequency 1 / (2 dt) = "
                         f"{0.5 / dt:g} Hz: the run cannot follow it (use a smaller dt)")


def check_timing(t_end, dt, sample_dt, names=("t_end", "dt", "sample_dt")) -> tuple[int, int]:
    """The fixed-step timing rules: ``dt <= t_end``, ``t_end`` a multiple of ``dt`` and
    ``dt <= sample_dt <= t_end`` a multiple of ``dt`` (each to 1e-9 relative). Returns (steps,
    steps per sample); ModelError naming the argument (``names``: how the caller calls them)."""
    n_t, n_dt, n_s = names
    t_end = _number(n_t, t_end, positive=True)
    dt = _number(n_dt, dt, positive=True)
    if dt > t_end * (1 + 1e-9):
        raise ModelError(f"{n_dt}: {dt:g} s is longer than the run ({n_t} = {t_end:g} s): no step would be taken")
    check_step_count(t_end / dt, f"{n_dt}: {dt:g} s over {n_t} = {t_end:g} s", n_dt)
    nsteps = check_multiple(n_t, t_end, n_dt, dt)
    sample_dt = _number(n_s, sample_dt, positive=True)
    if sample_dt > t_end * (1 + 1e-9):
        raise ModelError(f"{n_s}: {sample_dt:g} s is longer than the run ({n_t} = {t_end:g} s)")
    every = check_multiple(n_s, sample_dt, n_dt, dt)
    if nsteps % every:  # the samples would stop short of the end, and the final state be dropped
        k = nsteps // every
        raise ModelError(f"{n_t}: {t_end:g} s is not a whole multiple of {n_s} = {sample_dt:g} s ({nsteps / every:.6g} "
                         f"samples): the final state would not be recorded; use e.g. {n_t} = {k * every * dt:g} or "
                         f"{(k + 1) * every * dt:g}")
    return nsteps, every


def _available_memory() -> int:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        import os

        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return 1 << 62


def check_memory(robot, n_samples: int, what: str = "sample_dt") -> int:
    """Bytes the recorded samples take (the output arrays and the result's copy); ModelError when
    that exceeds the memory available now."""
    nf = robot.model.fr_body.size
    per_sample = robot.nq + 2 * robot.nv + nf * (N_OUT_FRICTION + 1) + N_INFO + 2
    need = 2 * 8 * per_sample * int(n_samples)
    avail = _available_memory()
    if need > avail:
        raise ModelError(f"{what}: the run would record {n_samples:,} samples ({need / 1e9:.3g} GB with the result's "
                         f"copy), more than the {avail / 1e9:.3g} GB of memory available; raise {what} or shorten the run")
    return need


class CheckedInput:
    """A callable input whose every output is checked (shape (nv,), finite) before it reaches
    the compiled loop; other attributes are the wrapped object's (control_dt, feedback_law...)."""

    def __init__(self, fn, robot):
        self._fn, self._nv, self._labels = fn, robot.nv, robot.v_labels

    def __getattr__(self, name):
        return getattr(self._fn, name)

    def __call__(self, t, *args):
        # the state arrays are the integrator's own: the callable gets read-only views of them (writing
        # into q or v changed the run's state, with status ok)
        views = []
        for a in args:
            if isinstance(a, np.ndarray):
                a = a.view()
                a.flags.writeable = False
            views.append(a)
        try:
            out = self._fn(t, *views)
        except (ModelError, NumericalError, KeyboardInterrupt):
            raise
        except ValueError as err:
            if "read-only" not in str(err):
                raise ModelError(f"inputs: the input callable raised at t = {t:.6g} s: ValueError: "
                                 f"{str(err).splitlines()[0] if str(err) else ''}") from err
            raise ModelError(f"inputs: the input callable wrote into its q, v or friction argument at t = {t:.6g} "
                             "s: they are the simulation's state (read-only); copy them (q.copy()) to change "
                             "them") from err
        except Exception as err:
            raise ModelError(f"inputs: the input callable raised at t = {t:.6g} s: {type(err).__name__}: "
                             f"{str(err).splitlines()[0] if str(err) else ''}") from err
        _refuse_non_real(out, f"{self._nv} real numbers", f"inputs: the input callable's output at t = {t:.6g} s")
        try:
            u = np.asarray(out, dtype=float)
        except (TypeError, ValueError):
            raise ModelError(f"inputs: the input callable returned {type(out).__name__} at t = {t:.6g} s, "
                             f"not {self._nv} numbers") from None
        if u.shape != (self._nv,):
            raise ModelError(f"inputs: the input callable returned shape {u.shape} at t = {t:.6g} s; "
                             f"expected ({self._nv},), one generalized force per entry of v")
        bad = np.flatnonzero(~(np.abs(u) <= MAX_MAGNITUDE))  # NaN, inf, or beyond what a file may hold
        if bad.size:
            raise ModelError(f"inputs: the input callable returned {u[bad[0]]:g} for '{self._labels[bad[0]]}' at "
                             f"t = {t:.6g} s (inputs must be finite, at most {MAX_MAGNITUDE:g} in magnitude)")
        return u


def check_table(tab, name: str) -> None:
    """ModelError naming ``name`` for a TimeTable the compiled loop cannot evaluate meaningfully: breaks
    not finite or not increasing, or coefficients (values, rates) not finite or beyond MAX_MAGNITUDE (a
    table built by hand, or from values of 1e300)."""
    b, c = np.asarray(tab.breaks), np.asarray(tab.coef)
    if b.dtype.kind not in "iuf" or c.dtype.kind not in "iuf":
        raise ModelError(f"{name}: a TimeTable of numbers (simulation.inputs.table), got {b.dtype.name}/{c.dtype.name}")
    if b.ndim != 1 or c.ndim != 3 or c.shape[0] != max(b.size - 1, 0) or c.shape[2] != 6:
        raise ModelError(f"{name}: not a TimeTable as simulation.inputs.table builds it (breaks {b.shape}, "
                         f"coefficients {c.shape})")
    if not (np.all(np.isfinite(b)) and np.all(np.diff(b) > 0)):
        raise ModelError(f"{name}: the table's times must be finite and increase strictly")
    bad = np.argwhere(~(np.abs(c) <= MAX_MAGNITUDE))
    if bad.size:
        i, ch = int(bad[0][0]), int(bad[0][1])
        raise ModelError(f"{name}: the table's piece from t = {b[i]:g} s, channel {ch}: values must be finite, at most "
                         f"{MAX_MAGNITUDE:g} in magnitude")




def report_progress(progress, t: float, t_end: float) -> str:
    """Call the user's ``progress(t, t_end)``; "" or, when it raised, the one-line reason the run stops
    there (its samples are kept, as for an input callable that raises)."""
    if progress is None:
        return ""
    try:
        progress(t, t_end)
    except (KeyboardInterrupt, ModelError):
        raise
    except Exception as err:
        return (f"progress: the progress callable raised at t = {t:.6g} s: {type(err).__name__}: "
                f"{str(err).splitlines()[0] if str(err) else ''}")
    return ""


def check_arguments(robot, q0, v0, inputs, z_check: bool = True):
    """``q0``, ``v0`` (default neutral, at rest; finite, unit quaternions) and ``inputs`` as a
    checked SineInput or CheckedInput; ModelError naming the argument (``z_check``: also that Z is
    positive definite at ``q0``)."""
    from flexspace.robot import check_vector

    q0 = robot.neutral() if q0 is None else check_vector(q0, robot.nq, "q0", robot.q_labels, robot._quaternions,
                                                          unit=True).copy()
    v0 = np.zeros(robot.nv) if v0 is None else check_vector(v0, robot.nv, "v0", robot.v_labels).copy()
    if z_check:
        robot._refuse_singular(q0)  # a degenerate model: said before the run, naming its coordinates
    if inputs is None:
        return q0, v0, SineInput(np.zeros(robot.nv))
    if isinstance(inputs, (str, bytes)):  # (NumPy counts text as a scalar: it was "not the number '0,0'")
        raise ModelError(f"inputs: a constant input is an array of {robot.nv} generalized forces (one per v label), "
                         f"not the text {str(inputs)[:60]!r}")
    if isinstance(inputs, (list, tuple, memoryview, range)) or (hasattr(inputs, "__array__") and not callable(inputs)
                                                                and not isinstance(inputs, (np.ndarray, np.generic))):
        # checked as every array argument is (a ragged list named as one; a pandas Series, an xarray DataArray or a
        # CPU tensor is the array it holds, as forward_dynamics' u takes them)
        return q0, v0, SineInput(check_vector(inputs, robot.nv, "inputs", robot.v_labels))
    if isinstance(inputs, np.ndarray) or np.isscalar(inputs):
        if np.isscalar(inputs) or np.ndim(inputs) == 0:
            raise ModelError(f"inputs: a constant input is an array of {robot.nv} generalized forces (one per v "
                             f"label), not the number {inputs!r}")
        return q0, v0, SineInput(check_vector(inputs, robot.nv, "inputs", robot.v_labels))
    if isinstance(inputs, SineInput):
        parts = {}
        for key in ("u0", "amplitude", "omega", "phase"):
            x = getattr(inputs, key)
            if x is None:
                if key == "u0":
                    raise ModelError(f"inputs.u0: a SineInput needs its constant part u0 ({robot.nv} generalized "
                                     "forces, or 0), not None")
                parts[key] = None
                continue
            if np.ndim(x) == 0:
                x = np.full(robot.nv, _number(f"inputs.{key}", x) if not isinstance(x, np.ndarray) else float(x))
            parts[key] = check_vector(x, robot.nv, f"inputs.{key}", robot.v_labels)
        if parts["amplitude"] is not None:
            # amplitude * sin(0 t + 0) is 0: an amplitude without a frequency or phase would be dropped silently
            idle = np.flatnonzero((parts["amplitude"] != 0) & (parts["omega"] == 0) & (parts["phase"] == 0))
            if idle.size:
                raise ModelError(f"inputs.amplitude[{idle[0]}] ('{robot.v_labels[idle[0]]}'): an amplitude with omega = 0 "
                                 "and phase = 0 gives no force (sin 0 = 0); give omega (rad/s) or put the force in u0")
        return q0, v0, SineInput(**parts)
    if not callable(inputs):
        raise ModelError(f"inputs: expected None, an array of {robot.nv} forces, a SineInput or a callable "
                         f"u(t, q, v); got {type(inputs).__name__}")
    other = getattr(inputs, "robot", None)
    if other is not None and other is not robot and hasattr(other, "v_labels") and (
            other.nq, other.nv, list(other.v_labels)) != (robot.nq, robot.nv, list(robot.v_labels)):
        # its arrays (gains, groups, the compiled law) are sized and indexed for that robot's coordinates
        raise ModelError(f"inputs: the controller was made for another robot ('{other.description.spec.name}', nv = "
                         f"{other.nv}), not this one ('{robot.description.spec.name}', nv = {robot.nv}); build it with "
                         "this robot")
    if hasattr(inputs, "feedback_law"):  # the compiled controllers: their gains were checked when built
        return q0, v0, inputs
    return q0, v0, CheckedInput(inputs, robot)


def _simulate_rk4(robot, q0, v0, inputs, dt, nsteps, every, max_speed, fmode, ftol, fmaxit, strict, progress=None,
                  kink_substeps=1, table=None, path=None):
    """One compiled RK4 segment for a SineInput; for a callable, one segment per hold period
    (the control cycle of a controller, else the step) with its output held constant."""
    m = robot.model
    nf = m.fr_body.size
    nout = nsteps // every + 1
    out = sample_buffers(nout, robot.nq, robot.nv, nf)
    opts = step_options(dt, every, max_speed, kink_substeps, friction_options(fmode, ftol, fmaxit))
    w = workspace(m)
    buf = step_buffers(robot.nq, robot.nv, nf)
    acc = buf.acc
    q, v, zb = q0.copy(), v0.copy(), np.zeros(nf)
    x = State(q, v, zb)
    buf.prev[:] = v[m.fr_v]
    zero = np.zeros(robot.nv)
    sine = isinstance(inputs, SineInput)
    # a controller (``control_dt``) is sampled every control cycle and held (ZOH); a plain
    # callable every step; a SineInput in wall-time-bounded chunks (_Chunks)
    hold = max(1, int(round(getattr(inputs, "control_dt", dt) / dt))) if not sine else nsteps
    chunks = _Chunks()
    u_prev = np.zeros(robot.nv)

    def u_at(t):
        return held_input(robot, inputs, t, q, v, u_prev, w, fmode)

    # the tables and the prescribed motion, built once (the motion's forces warm-start every evaluation)
    base = inputs_record(sine_table(zero, zero, zero, zero), robot.nv, table, path)
    fric, motion = loop_options(opts, base, nf)
    law = inputs.feedback_law(hold * dt, -(-nsteps // hold)) if hasattr(inputs, "feedback_law") else None
    if law is not None:  # the whole loop compiled: the law at every cycle, then its RK4 steps
        wc = workspace(m)
        ncyc = law.traj.shape[0]
        u_log = np.zeros((ncyc, robot.nv))
        ctl = ControlLoop(law=law, wc=wc, q_start=q.copy(), u=np.zeros(robot.nv), u_prev=np.zeros(robot.nv),
                          inputs=base,
                          scratch=np.zeros((5, robot.nv)), u_log=u_log)
        rows = step = 0
        code, idx = 0, -1
        c0 = 0
        progress_error = ""
        with chunks:
            while c0 < ncyc and not code and not (chunks.stop and rows):  # (a first call: sample 0 is kept)
                c1 = min(ncyc, c0 + chunks.size())
                cycles = Cycles(int(c0), int(c1), int(hold), int(nsteps), int(rows))
                chunks.start()
                r, s_done, code, idx = rk4_feedback(m, w, x, ctl, cycles, opts, out, buf, fric, motion)
                chunks.done(c1 - c0)
                rows += r
                step += s_done
                c0 = c1
                progress_error = report_progress(progress, step * dt, nsteps * dt)
                if progress_error:
                    break
        ran = -(-step // hold) if step else 0
        inputs.record_log(np.arange(ncyc)[:max(ran, 1)] * hold * dt, u_log[:max(ran, 1)], ctl.q_start)
        return _result(robot, nf, nout, every, dt, rows, step, code, idx, acc, strict, out,
                       interrupted=chunks.stop, input_error=progress_error)

    def record(sine_tab):
        return base._replace(sine=sine_tab)

    first = record(inputs.table(robot.nv) if sine else sine_table(u_at(0.0), zero, zero, zero))
    rows, step, code, idx = 0, 0, 0, -1  # the first segment records sample 0
    input_error = ""
    k = 0
    with chunks:
        while k < nsteps and not code and not (chunks.stop and rows):  # (a first call: sample 0 is kept)
            n = min(chunks.size() if sine else hold, nsteps - k)
            try:
                inp = first if (k == 0 or sine) else record(sine_table(u_at(k * dt), zero, zero, zero))
            except ModelError as err:  # the input failed mid-run: the run stops, its samples are kept
                input_error = str(err)
                break
            if not sine:
                u_prev = inp.sine.u0
            chunks.start()
            r, s_done, code, idx = rk4_segment(m, w, x, Segment(float(k * dt), int(k), int(n), int(rows)), inp,
                                               opts, out, buf, fric, motion)
            chunks.done(n)
            rows += r
            step = k + s_done
            k += n
            input_error = report_progress(progress, step * dt, nsteps * dt)
            if input_error:
                break
    return _result(robot, nf, nout, every, dt, rows, step, code, idx, acc, strict, out,
                   interrupted=chunks.stop, input_error=input_error)


def held_input(robot, inputs, t, q, v, u_prev, w, fmode):
    """What a Python input (a callable or controller) gives at ``t`` (s) and state ``(q, v)``, held
    over its cycle. One that asks for it (``needs_friction``) also gets the friction of the last
    cycle: the torques at this state under the held input ``u_prev``, with the workspace ``w``'s last
    loads for the lagged mode; a stuck joint's torque is a reaction to the drive, not a disturbance,
    so it is not passed on."""
    if not getattr(inputs, "needs_friction", False):
        return np.asarray(inputs(t, q, v), float)
    ff = None
    if robot.model.fr_body.size and fmode != OFF:
        d = (robot.friction_dynamics(q, v, u_prev, mode="implicit") if fmode == IMPLICIT else
             robot.friction_dynamics(q, v, u_prev, mode="lagged", previous_loads=w.fWprev.copy()))
        ff = robot.friction_actuation() @ np.where(d["state"] == STUCK, 0.0, d["torque"])
    return np.asarray(inputs(t, q, v, ff), float)


class CtrlC:
    """Ctrl-C as a flag: inside the block SIGINT only sets ``requested`` (when Python's default handler
    is installed, in the main thread), so that a compiled call, a sample being stored or a file being
    written is never cut in two; the code reads the flag at its safe points. A second Ctrl-C raises
    KeyboardInterrupt at once, unless it comes within DOUBLE_PRESS s of the first: a key pressed twice in a
    hurry is one request (the second cut the save of the samples short, and they were lost). Nested inside
    another CtrlC (the command line's, around a run and its save) it reads the outer flag and installs nothing."""

    DOUBLE_PRESS = 1.0  # s

    def __init__(self):
        self.requested, self._old, self._outer, self._first = False, None, None, 0.0

    @property
    def stop(self) -> bool:
        return self.requested or (self._outer is not None and self._outer.stop)

    def _on_sigint(self, signum, frame):
        now = time.monotonic()
        if self.requested:
            if now - self._first < self.DOUBLE_PRESS:
                return  # the same request, pressed twice
            raise KeyboardInterrupt
        self.requested, self._first = True, now

    def __enter__(self):
        import signal
        import threading

        handler = signal.getsignal(signal.SIGINT)
        if isinstance(getattr(handler, "__self__", None), CtrlC):
            self._outer = handler.__self__
        elif threading.current_thread() is threading.main_thread() and handler is signal.default_int_handler:
            self._old = signal.signal(signal.SIGINT, self._on_sigint)
        return self

    def __exit__(self, *exc):
        import signal

        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
            self._old = None
        return False


class _Chunks(CtrlC, ChunkTimer):
    """How many steps (or control cycles) the next compiled call may run (:class:`ChunkTimer`) and
    Ctrl-C as a flag read between calls (:class:`CtrlC`): a run stopped by it ends ``interrupted``
    with the samples written so far, also when the flag came after its last call (the user asked to
    stop)."""

    def __init__(self, target: float = 0.2, first: int = 8):
        CtrlC.__init__(self)
        ChunkTimer.__init__(self, target, first)


def _result(robot, nf, nout, every, dt, rows, step, code, idx, acc, strict, out, interrupted=False,
            input_error=""):
    """The SimulationResult of an RK4 run from its output arrays ``out`` (:data:`SampleBuffers`;
    ``rows`` written), ``step`` steps done, failure ``code``/``idx`` as rk4_segment's and the
    run counters ``acc`` (ACC_*); ``interrupted``: stopped by Ctrl-C; ``input_error``: the message of
    a callable input that failed after the start (the run stopped there)."""
    t = np.arange(nout) * every * dt
    n_eval = acc[ACC_EVALUATIONS]
    stats = {"steps": int(step), "evaluations": int(n_eval), "refined_steps": int(acc[ACC_REFINED_STEPS]), "dt": dt,
             "impulse_loss": float(acc[ACC_IMPULSE_LOSS]),
             "friction_nonconverged": int(acc[ACC_NONCONVERGED]), "friction_max_iterations": int(acc[ACC_MAX_ITER]),
             "friction_max_residual": float(acc[ACC_MAX_RESIDUAL]),
             "friction_mean_iterations": float(acc[ACC_ITER_SUM] / n_eval) if n_eval else 0.0}
    status, message = "ok", ""
    if code:
        v0, u0 = (out.v[0], out.u[0]) if rows else (None, None)  # sample 0 is the initial state
        status, message = "failed", _failure_message(robot, step * dt, code, idx, v0, dt, u0)
    elif input_error:
        status, message = "failed", f"{input_error}; the run stopped at t = {step * dt:.6g} s, every sample before is kept"
    elif interrupted:
        status, message = "interrupted", f"interrupted (Ctrl-C) at t = {step * dt:.6g} s; every sample computed is kept"
    elif strict and acc[ACC_NONCONVERGED] > 0:
        status, message = "failed", (f"friction loop did not converge in {int(acc[ACC_NONCONVERGED])} evaluations "
                                     f"(largest residual {acc[ACC_MAX_RESIDUAL]:.3g}); rerun with friction='lagged' "
                                     "or a smaller dt")
    res = SimulationResult(t[:rows].copy(), out.q[:rows].copy(), out.v[:rows].copy(), out.u[:rows].copy(),
                           robot.q_labels, robot.v_labels, status, message, step * dt, stats)
    res.friction = out.friction[:rows].copy()
    res.friction_info = out.info[:rows].copy()
    res.bristle = out.bristle[:rows].copy()
    res.impulse_loss = out.impulse_loss[:rows].copy()
    res.friction_joints = [robot.friction_joint_names[k] for k in range(nf)]
    return res


def _check_state(robot, q, v, max_speed):
    x = np.concatenate([q, v])
    bad = np.flatnonzero(~np.isfinite(x))
    if bad.size:
        return 2, int(bad[0])
    fast = np.flatnonzero(np.abs(v) > max_speed)
    if fast.size:
        return 3, int(fast[0])
    return None


def _simulate_adaptive(robot, q0, v0, inputs, t_end, method, sample_dt, rtol, atol, max_speed, progress=None):
    from scipy import integrate


    nq, nv = robot.nq, robot.nv

    def fun(t, x):
        q, v = x[:nq], x[nq:]
        bad = np.flatnonzero(~np.isfinite(x))
        if bad.size:  # a blown-up trial state: a numerical failure, not a bad argument
            raise NumericalError(_failure_message(robot, t, 2, int(bad[0])))
        big = np.flatnonzero(~(np.abs(x) <= MAX_MAGNITUDE))
        if big.size:  # (forward_dynamics would refuse it as an argument beyond 1e15)
            lab = robot.q_labels[big[0]] if big[0] < nq else robot.v_labels[big[0] - nq]
            raise NumericalError(f"the state blew up: '{lab}' reached {x[big[0]]:.3g} at t = {t:.6g} s (a trial step "
                                 f"of {method}; rtol = {rtol:g}, atol = {atol:g})")
        u = np.asarray(inputs(t, q, v), float)
        return np.concatenate([robot.qdot(q, v), robot.forward_dynamics(q, v, u)])

    with np.errstate(over="ignore", invalid="ignore"):  # (its first-step estimate at a tiny atol overflows)
        solver = getattr(integrate, method)(fun, 0.0, np.concatenate([q0, v0]), t_end, rtol=rtol, atol=atol)
    t_s = np.arange(0.0, t_end + 0.5 * sample_dt, sample_dt)
    t_s[-1] = min(t_s[-1], t_end)
    X = np.empty((t_s.size, nq + nv))
    X[0] = np.concatenate([q0, v0])
    k = 1
    status, message = "ok", ""
    with CtrlC() as ctrl_c:  # a step or a sample is never cut in two; a second Ctrl-C stops at once
        while solver.status == "running":
            try:
                with np.errstate(over="ignore", invalid="ignore"):  # a blowing-up trial step: reported below
                    msg = solver.step()
            except KeyboardInterrupt:  # the second Ctrl-C
                status = "interrupted"
                break
            except NumericalError as err:
                status, message = "failed", (str(err) if "non-finite" in str(err) or "blew up" in str(err)
                                             else _failure_message(robot, solver.t, 1, -1))
                break
            if solver.status == "failed":
                why = (f" (the step it needs is below the spacing of doubles: rtol = {rtol:g}, atol = {atol:g} ask "
                       "for more than double precision holds here, or the state is blowing up)"
                       if "spacing between numbers" in str(msg) else "")
                status, message = "failed", f"{method} failed at t = {solver.t:.6g} s: {msg}{why}"
                break
            if k < t_s.size and t_s[k] <= solver.t:
                dense = solver.dense_output()
                while k < t_s.size and t_s[k] <= solver.t:
                    X[k] = dense(t_s[k])
                    _normalize_quaternions(robot.model, X[k, :nq])
                    k += 1
            bad = _check_state(robot, solver.y[:nq], solver.y[nq:], max_speed)
            if bad is not None:
                status, message = "failed", _failure_message(robot, solver.t, *bad)
                break
            why = report_progress(progress, float(solver.t), t_end)  # (the CLI's bar: a long run shows it moves)
            if why:
                status, message = "failed", f"{why}; the run stopped at t = {solver.t:.6g} s, every sample before is kept"
                break
            if ctrl_c.stop:
                status = "interrupted"
                break
    if status == "ok" and ctrl_c.stop:  # (also a Ctrl-C after the last step: the user asked to stop)
        status = "interrupted"
    if status == "interrupted":
        message = f"interrupted (Ctrl-C) at t = {solver.t:.6g} s; every sample computed is kept"
    U = np.array([np.asarray(inputs(t, X[i, :nq], X[i, nq:]), float) for i, t in enumerate(t_s[:k])]).reshape(k, nv)
    stats = {"steps": None, "evaluations": int(solver.nfev), "method": method}
    return SimulationResult(t_s[:k].copy(), X[:k, :nq].copy(), X[:k, nq:].copy(), U, robot.q_labels, robot.v_labels,
                            status, message, float(solver.t), stats)
