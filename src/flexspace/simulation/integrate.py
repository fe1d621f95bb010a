"""Time integration of ``Z y_ddot = z + f_s + f_e``: the compiled fixed-step RK4 loop, its records
and counters. :func:`simulate` and its argument checks, the Python driver around this loop and
the adaptive solvers of SciPy (DOP853, RK45, Radau, BDF, LSODA) are in simulation/driver.py.

Inputs ``f_e(t)`` are either a :class:`SineInput` (``u0 + amplitude sin(omega t +
phase)``, constant when the amplitude is zero), which the compiled loop evaluates with no
Python per step, or any callable ``u(t, q, v)``.

A blow-up (non-finite state, speeds beyond ``max_speed``, Z losing positive
definiteness) stops the run; the result keeps every sample computed before it, with
``status = "failed"`` and a message naming the time and the offending coordinate.
"""

from __future__ import annotations

from collections import namedtuple
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from flexspace.dynamics.jit import internal
from flexspace.errors import ModelError
from flexspace.dynamics.kinematics import coordinate_rates
from flexspace.dynamics.friction import (ADAMS, INFO_ITER, INFO_RESIDUAL, INFO_STATUS, LAGGED, LUGRE, N_INFO,
                                         NOT_CONVERGED, NOT_SPD, OFF, STUCK, FrictionOptions, friction_options,
                                         friction_outputs, friction_solve, lugre_rate, stick_impulse, surface_speed)
from flexspace.dynamics.prescribed import MOTION_NOT_MET, prescribed, prescribed_solve
from flexspace.dynamics.system import forward_solve
from flexspace.simulation.feedback import feedback_force
from flexspace.simulation.inputs import TimeTable, empty_table, table_eval
from flexspace.model.compiled import FR_STICK, FR_VS, FREE
from flexspace.model.schema import refuse_non_real

_METHODS_ADAPTIVE = ("DOP853", "RK45", "RK23", "Radau", "BDF", "LSODA")


@dataclass
class SineInput:
    """Generalized force ``u(t) = u0 + amplitude * sin(omega t + phase)`` (per entry of v;
    N or N m; omega in rad/s, phase in rad)."""

    u0: np.ndarray
    amplitude: np.ndarray | None = None
    omega: float | np.ndarray = 0.0
    phase: float | np.ndarray = 0.0

    def arrays(self, nv: int):
        """``u0, amplitude, omega, phase`` as arrays of ``nv`` (a number stands for all); ModelError
        naming the field that is neither one number nor ``nv`` real numbers."""
        out = []
        for name in ("u0", "amplitude", "omega", "phase"):
            x = getattr(self, name)
            if x is None and name == "amplitude":
                out.append(np.zeros(nv))
                continue
            refuse_non_real(x, f"one number or {nv} real numbers", f"SineInput.{name}")
            try:
                a = np.asarray(x, float)
                out.append(np.broadcast_to(a, (nv,)).copy())
            except (TypeError, ValueError):
                shape = np.shape(x) if not isinstance(x, (str, bytes)) else "text"
                raise ModelError(f"SineInput.{name}: expected one number or {nv} real numbers (one per entry of "
                                 f"v), got shape {shape}") from None
        return tuple(out)

    def table(self, nv: int) -> "SineTable":
        """The input as the compiled loop evaluates it (:data:`SineTable`)."""
        return sine_table(*self.arrays(nv))

    def __call__(self, t, q=None, v=None):
        u0, amp, om, ph = self.arrays(np.size(self.u0))
        return u0 + amp * np.sin(om * t + ph)


@dataclass
class SimulationResult:
    """Samples of a run: ``t`` (s), ``q`` (n x nq), ``v`` (n x nv), ``u`` (n x nv, the applied
    generalized forces), labels, and ``status`` ("ok" | "failed" | "interrupted": Ctrl-C, RK4) with ``message`` and
    the time reached ``t_reached`` (s). ``stats`` holds step and evaluation counts; ``warnings`` says where the
    model left its assumptions (step above the stability limit, large deflections, a coarse control period)."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    u: np.ndarray
    q_labels: list[str]
    v_labels: list[str]
    status: str = "ok"
    message: str = ""
    t_reached: float = 0.0
    stats: dict = field(default_factory=dict)
    friction: np.ndarray | None = None  # n x n_friction x 7: T_f, N1, N2, N3, L, omega, state
    friction_info: np.ndarray | None = None  # n x 4: loop iterations, residual, status, newton iterations
    bristle: np.ndarray | None = None  # n x n_friction: LuGre states (m)
    impulse_loss: np.ndarray | None = None  # n: cumulative energy removed by stick impulses (J)
    friction_joints: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)  # the model outside its assumptions (simulation/assumptions.py)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def channel(self, label: str) -> np.ndarray:
        """Time history of one coordinate (q label first, else v label); ModelError for an unknown label."""
        if isinstance(label, str) and label in self.q_labels:
            return self.q[:, self.q_labels.index(label)]
        if isinstance(label, str) and label in self.v_labels:
            return self.v[:, self.v_labels.index(label)]
        raise ModelError(f"channel: unknown coordinate {label!r} (q labels: {', '.join(self.q_labels)}; v labels: "
                         f"{', '.join(self.v_labels)})")


@njit(cache=True, inline="always")
def _normalize_quaternions(m, q):
    for i in range(m.parent.size):
        if m.jtype[i] == FREE:
            s = m.qstart[i] + 3
            n = np.sqrt(q[s] ** 2 + q[s + 1] ** 2 + q[s + 2] ** 2 + q[s + 3] ** 2)
            for k in range(4):
                q[s + k] /= n


N_OUT_FRICTION = 7  # columns of friction.friction_outputs

# Records of the compiled loop (namedtuples of arrays and numbers, like ModelArrays and Workspace):
# each is built once per run, or per segment for the scalar ones, by the caller.

# The compiled input u(t) = u0 + amplitude sin(omega t + phase) (N, N m; rad/s, rad), per
# coordinate of v: a SineInput's table (sine_table); a constant input has amplitude zero.
SineTable = namedtuple("SineTable", ["u0", "amplitude", "omega", "phase"])

# Everything the loop evaluates in time: the SineTable ``sine``; a TimeTable ``table`` of nv
# channels added to it (simulation/inputs.py; no pieces: none); the prescribed coordinates
# ``motion`` (dynamics/prescribed.py: v indices, their accelerations, the forces), their path
# ``path`` (a TimeTable, one channel each) and q indices ``qidx``; scratch u_table (nv), p_value.
Inputs = namedtuple("Inputs", ["sine", "table", "motion", "path", "qidx", "u_table", "p_value"])

# The integrated state (q: nq coordinates, v: nv speeds, z: the LuGre bristle states, one per
# friction joint, m), advanced in place; the same record holds a state's rate (q_dot, v_dot, z_dot).
State = namedtuple("State", ["q", "v", "z"])

# Options fixed for a run: the step dt (s), a sample every ``every`` steps, the blow-up speed
# limit max_speed, kink_substeps (1 = off; rk4_segment) and the friction loop's FrictionOptions.
StepOptions = namedtuple("StepOptions", ["dt", "every", "max_speed", "kink_substeps", "friction"])

# One call of rk4_segment: ``nsteps`` steps from time t0 = step0 * dt (s; global step index
# step0), samples written from output row row0 on.
Segment = namedtuple("Segment", ["t0", "step0", "nsteps", "row0"])

# One call of rk4_feedback: control cycles c0 .. c1-1 of ``hold`` steps each, of a run of
# ``nsteps`` steps, samples written from output row row0 on.
Cycles = namedtuple("Cycles", ["c0", "c1", "hold", "nsteps", "row0"])

# The recorded samples, one row each: q (n x nq), v (n x nv), u (n x nv, applied forces),
# friction (n x n_friction x N_OUT_FRICTION, friction.friction_outputs), info (n x N_INFO,
# columns INFO_*), bristle (n x n_friction, LuGre states), impulse_loss (n, J, cumulative).
SampleBuffers = namedtuple("SampleBuffers", ["q", "v", "u", "friction", "info", "bristle", "impulse_loss"])

# Run counters: a float array of N_ACC entries (run_counters), updated in place by the loop:
ACC_IMPULSE_LOSS = 0  # energy removed by stick impulses (J)
ACC_NONCONVERGED = 1  # evaluations whose friction loop did not converge
ACC_MAX_ITER = 2  # largest loop iteration count of an evaluation
ACC_MAX_RESIDUAL = 3  # largest loop residual of an evaluation
ACC_EVALUATIONS = 4  # dynamics evaluations
ACC_REFINED_STEPS = 5  # steps redone in kink substeps
ACC_ITER_SUM = 6  # the loop's residual evaluations, summed over the evaluations
N_ACC = 7


def run_counters() -> np.ndarray:
    """Zeroed run counters (ACC_* entries)."""
    return np.zeros(N_ACC)


def sine_table(u0, amplitude, omega, phase) -> SineTable:
    """A :data:`SineTable` of contiguous float arrays (one compiled specialisation)."""
    return SineTable(*(np.ascontiguousarray(x, dtype=np.float64) for x in (u0, amplitude, omega, phase)))


def inputs_record(sine: SineTable, nv: int, table: TimeTable | None = None, motion=None) -> Inputs:
    """The :data:`Inputs` of a run: ``table`` (nv channels) added to ``sine``; ``motion``: None or
    ``(v_indices, q_indices, path)`` with ``path`` a TimeTable of one channel per coordinate."""
    table = empty_table(nv) if table is None else TimeTable(np.ascontiguousarray(table.breaks, np.float64),
                                                            np.ascontiguousarray(table.coef, np.float64))
    if motion is None:
        vidx, qidx, path = np.zeros(0, np.int64), np.zeros(0, np.int64), empty_table(0)
    else:
        vidx, qidx, path = motion
    path = TimeTable(np.ascontiguousarray(path.breaks, np.float64), np.ascontiguousarray(path.coef, np.float64))
    return Inputs(sine, table, prescribed(vidx, nv), path, np.asarray(qidx, np.int64), np.zeros(nv),
                  np.zeros(len(qidx)))


def step_options(dt, every, max_speed, kink_substeps, friction: FrictionOptions) -> StepOptions:
    """A :data:`StepOptions` with the field types fixed (float, int, float, int, FrictionOptions)."""
    return StepOptions(float(dt), int(every), float(max_speed), int(kink_substeps),
                       friction_options(friction.mode, friction.tol, friction.max_iter))


def loop_options(opts: StepOptions, inp: Inputs, n_friction: int):
    """The friction loop and the prescribed coordinates as :func:`rk4_segment` takes them: None
    where there is none (friction off or no friction joint; no prescribed coordinate), so that
    its code is not compiled into the run's loop."""
    fric = opts.friction if opts.friction.mode != OFF and n_friction > 0 else None
    return fric, (inp.motion if inp.motion.index.size > 0 else None)


def sample_buffers(nout: int, nq: int, nv: int, nf: int) -> SampleBuffers:
    """Output arrays for ``nout`` samples."""
    return SampleBuffers(q=np.empty((nout, nq)), v=np.empty((nout, nv)), u=np.empty((nout, nv)),
                         friction=np.zeros((nout, nf, N_OUT_FRICTION)), info=np.zeros((nout, N_INFO)),
                         bristle=np.zeros((nout, nf)), impulse_loss=np.zeros(nout))


# The RK4 loop's work arrays, allocated once per run by the caller: the loop is compiled without
# Numba's reference counting (_nrt=False), which forbids allocation inside it (docs/performance.md).
StepBuffers = namedtuple("StepBuffers", [
    "prev", "acc",  # carried from one segment to the next: slip rates at the last step start; the run counters (ACC_*)
    "qa", "va", "za", "kq", "kv", "kz", "u", "info", "hit", "crossed",  # stages
    "q_s", "v_s", "z_s", "prev_s", "crossed_s", "kinked", "W_start",  # the step start, to redo it in substeps
    "rq", "rv", "rz", "ru", "rinfo"])  # a recorded sample's evaluation


def step_buffers(nq: int, nv: int, nz: int) -> StepBuffers:
    """Work arrays of :func:`rk4_segment` for ``nq``/``nv`` coordinates and ``nz`` friction joints."""
    return StepBuffers(prev=np.zeros(nz), acc=run_counters(), qa=np.empty(nq), va=np.empty(nv), za=np.empty(nz), kq=np.empty((4, nq)), kv=np.empty((4, nv)),
                       kz=np.empty((4, nz)), u=np.empty(nv), info=np.zeros(N_INFO), hit=np.empty(nz, np.int64),
                       crossed=np.zeros(nz, np.bool_), q_s=np.empty(nq), v_s=np.empty(nv), z_s=np.empty(nz),
                       prev_s=np.empty(nz), crossed_s=np.zeros(nz, np.bool_), kinked=np.zeros(1, np.bool_),
                       W_start=np.zeros((nz, 6)), rq=np.empty(nq), rv=np.empty(nv), rz=np.empty(nz),
                       ru=np.empty(nv), rinfo=np.zeros(N_INFO))


@njit(cache=True, inline="always")
def _rhs(m, w, x, inp, t, fric, motion, dx, u, info):
    """State derivative at ``t`` of the state ``x`` (:data:`State`) under the inputs ``inp``
    (:data:`Inputs`; the applied force into ``u``) into ``dx``: q_dot, v_dot (with the friction
    loop ``fric``: :data:`FrictionOptions`, its ``info``), LuGre z_dot. ``motion``: the prescribed
    coordinates (``inp.motion``), set in ``x`` to their path at ``t``, their accelerations
    imposed, and the forces that impose them added to ``u``. ``fric`` or ``motion`` None: that
    part is not compiled at all (Numba prunes the branch on a None argument), so a run without
    friction or prescribed motion compiles only the articulated solve. False if the evaluation
    failed (Z not positive definite, or the prescribed motion not met)."""
    sine = inp.sine
    u0, amp, om, ph = sine.u0, sine.amplitude, sine.omega, sine.phase
    for k in range(u.size):
        u[k] = u0[k] + amp[k] * np.sin(om[k] * t + ph[k]) if amp[k] != 0.0 else u0[k]
    if inp.table.coef.shape[0] > 0:
        table_eval(inp.table, t, 0, inp.u_table)
        for k in range(u.size):
            u[k] += inp.u_table[k]
    if motion is not None and motion.index.size > 0:
        table_eval(inp.path, t, 0, inp.p_value)
        for k in range(motion.index.size):
            x.q[inp.qidx[k]] = inp.p_value[k]
        table_eval(inp.path, t, 1, inp.p_value)
        for k in range(motion.index.size):
            x.v[motion.index[k]] = inp.p_value[k]
        table_eval(inp.path, t, 2, motion.acc)
        coordinate_rates(m, x.q, x.v, dx.q)
        if fric is not None:  # status NOT_SPD or MOTION_NOT_MET if not
            prescribed_solve(m, w, x.q, x.v, u, x.z, fric, motion, dx.v, info)
        else:
            prescribed_solve(m, w, x.q, x.v, u, x.z, FrictionOptions(OFF, 1e-12, 1), motion, dx.v, info)
    else:
        coordinate_rates(m, x.q, x.v, dx.q)
        if fric is not None:
            friction_solve(m, w, x.q, x.v, u, x.z, fric, dx.v, info)
        elif not forward_solve(m, w, x.q, x.v, u, dx.v):
            info[INFO_STATUS] = NOT_SPD
    zb, zd, v = x.z, dx.z, x.v
    for k in range(zb.size):
        zd[k] = lugre_rate(m.fr_par[k], v[m.fr_v[k]], zb[k]) if m.fr_law[k] == LUGRE else 0.0
    return info[INFO_STATUS] != NOT_SPD and info[INFO_STATUS] != MOTION_NOT_MET


@njit(cache=True, inline="always")
def _record(m, w, x, inp, t, fric, motion, row, out, buf):
    """Output row ``row`` of ``out`` (:data:`SampleBuffers`): the state ``x``, the input, the
    friction outputs of an evaluation at it and the impulse loss (J) so far (``buf.acc``)."""
    u, info = buf.ru, buf.rinfo
    for k in range(info.size):
        info[k] = 0.0
    _rhs(m, w, x, inp, t, fric, motion, State(buf.rq, buf.rv, buf.rz), u, info)
    store_sample(m, w, x, u, info, buf.acc[ACC_IMPULSE_LOSS], row, out)


@njit(cache=True, inline="always")
def store_sample(m, w, x, u, info, loss, row, out):
    """Write output row ``row`` of ``out``: the state ``x``, the input ``u`` and loop ``info`` of the
    evaluation just made at it, the friction outputs and the impulse loss ``loss`` (J) so far
    (shared by the RK4 and the generalized-alpha loops)."""
    _copy(out.q[row], x.q)
    _copy(out.v[row], x.v)
    _copy(out.u[row], u)
    _copy(out.bristle[row], x.z)
    _copy(out.info[row], info)
    out.impulse_loss[row] = loss
    if x.z.size > 0:
        friction_outputs(m, w, x.v, out.friction[row])


@njit(cache=True, _nrt=False)
def rk4_segment(m, w, x, seg, inp, opts, out, buf, fric, motion):
    """Classical RK4 over ``seg.nsteps`` steps from ``seg.t0`` (global step index ``seg.step0``;
    :data:`Segment`), advancing the state ``x`` (:data:`State`) in place, writing a sample into
    ``out`` (:data:`SampleBuffers`) after every global step that is a multiple of ``opts.every``,
    from output row ``seg.row0`` on; the run's first segment (``seg.step0 == 0``) first records the
    initial state. ``inp``: the inputs (:data:`Inputs`); ``opts``:
    :data:`StepOptions`.

    Friction (``fric``: :data:`FrictionOptions`, mode friction.IMPLICIT or LAGGED) is solved at
    every stage; ``motion``: the prescribed coordinates (``inp.motion``). Either None (no friction
    joints or friction off; no prescribed coordinates): that part is not compiled (:func:`_rhs`;
    :func:`loop_options` gives both). At each step start, joints that are held, or whose slip rate
    changed sign during the last step, get their slip rate zeroed by an internal impulse
    (friction.stick_impulse). The run counters ``acc = buf.acc`` (run_counters) gain:
    ``acc[ACC_IMPULSE_LOSS]`` the impulses' energy loss (J),
    ``acc[ACC_NONCONVERGED]`` the evaluations whose friction loop did not converge,
    ``acc[ACC_MAX_ITER]``/``acc[ACC_MAX_RESIDUAL]`` the largest iteration count and residual,
    ``acc[ACC_EVALUATIONS]`` the evaluations, ``acc[ACC_REFINED_STEPS]`` the steps redone in
    substeps and ``acc[ACC_ITER_SUM]`` the loop's residual evaluations.

    ``opts.kink_substeps`` > 1: a step in which the friction torque passes a kink is redone in
    that many substeps (RK4 loses its order across one): the slip speed of an adams-law joint
    crossing ``v_s`` or ``1.5 v_s`` (where its STEP blends join, C1) or a component of a
    friction joint's load changing sign (``|F_x|`` and the norms in the load, C0); see
    :func:`_kinks`.
    Returns ``(rows_written, steps_done, code, index)``: code 0 ok, 1 Z
    not positive definite, 2 non-finite coordinate ``index`` (q then v), 3 speed
    ``index`` above ``opts.max_speed``, 4 the prescribed motion not met (prescribed.MOTION_NOT_MET). ``buf.prev`` carries the friction joints' slip rates at the
    last step start (for the zero-crossing test) from one segment to the next. ``buf``: the
    work arrays (:func:`step_buffers`); compiled without reference counting, nothing allocated.
    """
    q, v, zb = x.q, x.v, x.z
    prev, acc = buf.prev, buf.acc
    t0, step0, nsteps, row0 = seg.t0, seg.step0, seg.nsteps, seg.row0
    dt, every, max_speed, kink_substeps = opts.dt, opts.every, opts.max_speed, opts.kink_substeps
    nq = q.size
    nv = v.size
    nz = zb.size
    qa, va, za, kq, kv, kz, u, info, hit = buf.qa, buf.va, buf.za, buf.kq, buf.kv, buf.kz, buf.u, buf.info, buf.hit
    xa = State(qa, va, za)  # a stage's state
    crossed = buf.crossed  # slip rate changed sign at a stage of the last step
    q_s, v_s, z_s, prev_s, crossed_s, kinked = buf.q_s, buf.v_s, buf.z_s, buf.prev_s, buf.crossed_s, buf.kinked
    W_start = buf.W_start  # friction joint loads at the step start
    for k in range(nz):
        crossed[k] = False
    for k in range(info.size):
        info[k] = 0.0
    rows = 0
    if step0 == 0:  # the run's first segment records its initial state as sample 0
        _record(m, w, x, inp, t0, fric, motion, row0, out, buf)
        rows = 1
    for step in range(nsteps):
        t = (step0 + step) * dt  # from the global step index: a run's arithmetic does not depend on its chunks
        if kink_substeps > 1:  # the step start, to redo the step in substeps
            _copy(q_s, q)
            _copy(v_s, v)
            _copy(z_s, zb)
            _copy(prev_s, prev)
            _copy(crossed_s, crossed)
        nsub = 1
        sub = 0
        while sub < nsub:
            hs = dt / nsub
            ts = t + sub * hs
            kinked[0] = False
            s = 0
            impulse = False
            # one evaluation site for the four stages (the dynamics is inlined here once)
            while s < 4:
                h = 0.0 if s == 0 else (hs if s == 3 else 0.5 * hs)
                if s == 0:
                    _copy(qa, q)
                    _copy(va, v)
                    _copy(za, zb)
                else:
                    _axpy(qa, q, h, kq[s - 1])
                    _axpy(va, v, h, kv[s - 1])
                    _axpy(za, zb, h, kz[s - 1])
                if not _rhs(m, w, xa, inp, ts + h, fric, motion, State(kq[s], kv[s], kz[s]), u, info):
                    return rows, step, 1 if info[INFO_STATUS] == NOT_SPD else 4, -1
                acc[ACC_EVALUATIONS] += 1.0
                if fric is not None and s == 0:
                    if not impulse:  # held joints and joints that crossed zero: slip rate zeroed, stage redone
                        n = np.int64(0)  # typed from the start: a literal 0 would compile stick_impulse twice
                        for k in range(nz):
                            if m.fr_par[k, FR_STICK] > 0:
                                sk = v[m.fr_v[k]]
                                if (w.fstate[k] == STUCK and sk != 0.0) or sk * prev[k] < 0.0 or crossed[k]:
                                    hit[n] = k
                                    n += 1
                        if n > 0:
                            acc[ACC_IMPULSE_LOSS] += stick_impulse(m, w, v, hit, n)
                            impulse = True
                            continue
                    if fric.mode == LAGGED:
                        for k in range(nz):
                            for c in range(6):
                                w.fWprev[k, c] = w.fW[k, c]
                _track(info, acc)
                if s == 0:
                    for k in range(nz):
                        crossed[k] = False
                        _copy(W_start[k], w.fW[k])
                else:
                    _crossings(m, v, va, crossed)
                    if nsub == 1 and kink_substeps > 1:
                        _kinks(m, v, va, W_start, w.fW, kinked)
                s += 1
            for k in range(nz):
                prev[k] = v[m.fr_v[k]]
            _rk4_update(q, hs, kq)
            _rk4_update(v, hs, kv)
            _rk4_update(zb, hs, kz)
            _normalize_quaternions(m, q)
            if nsub == 1 and kink_substeps > 1:
                _kinks(m, v_s, v, W_start, w.fW, kinked)
                if kinked[0] and not impulse:  # a friction law kink inside the step: redo it in substeps
                    _copy(q, q_s)
                    _copy(v, v_s)
                    _copy(zb, z_s)
                    _copy(prev, prev_s)
                    _copy(crossed, crossed_s)
                    nsub = kink_substeps
                    acc[ACC_REFINED_STEPS] += 1.0
                    continue
            sub += 1
        for k in range(nq):
            if not np.isfinite(q[k]):
                return rows, step + 1, 2, k
        for k in range(nv):
            if not np.isfinite(v[k]):
                return rows, step + 1, 2, nq + k
            if abs(v[k]) > max_speed:
                return rows, step + 1, 3, k
        if (step0 + step + 1) % every == 0:
            _record(m, w, x, inp, (step0 + step + 1) * dt, fric, motion, row0 + rows, out, buf)
            rows += 1
    return rows, nsteps, 0, -1


@njit(cache=True)
def rk4_feedback(m, w, x, ctl, cycles, opts, out, buf, fric, motion):
    """Control cycles ``cycles.c0 .. cycles.c1-1`` (:data:`Cycles`) of the sampled feedback law
    ``ctl.law`` (feedback.py; ``ctl``: :data:`feedback.ControlLoop`) held over ``cycles.hold``
    RK4 steps each, all compiled: at each cycle the law's output ``ctl.u`` at the current state
    (logged in ``ctl.u_log[c]``), then :func:`rk4_segment` (``x``, ``opts``, ``out``, ``buf``,
    ``fric``, ``motion`` as there; the segment of cycle 0 also records sample 0). ``ctl.u_prev``
    carries the last cycle's output; ``ctl.scratch``: (5, nv). Returns ``(rows_written, steps_done, code, index)``
    as rk4_segment, counting from cycle ``c0``."""
    q, v = x.q, x.v
    u, u_prev, u_log = ctl.u, ctl.u_prev, ctl.u_log
    hold, nsteps, row0 = cycles.hold, cycles.nsteps, cycles.row0
    dt = opts.dt
    nv = v.size
    zero = ctl.scratch[4]
    base = ctl.inputs
    inp = Inputs(SineTable(u, zero, zero, zero), base.table, base.motion, base.path, base.qidx, base.u_table,
                 base.p_value)  # the held output with the run's tables and prescribed motion
    rows = 0
    done = 0
    for c in range(cycles.c0, cycles.c1):
        k = c * hold
        if k >= nsteps:
            break
        if not feedback_force(m, w, ctl, c, q, v, fric):
            return rows, done, 1, -1
        for r in range(nv):
            u_log[c, r] = u[r]
            u_prev[r] = u[r]
            zero[r] = 0.0
        n = min(hold, nsteps - k)
        r, s_done, code, idx = rk4_segment(m, w, x, Segment(k * dt, k, n, row0 + rows), inp, opts, out, buf, fric,
                                           motion)
        rows += r
        done += s_done
        if code:
            return rows, done, code, idx
    return rows, done, 0, -1


@njit(cache=True, inline="always")
def _copy(out, x):
    """``out[:] = x`` element by element (a slice assignment needs reference counting)."""
    for r in range(x.size):
        out[r] = x[r]


@njit(cache=True, inline="always")
def _axpy(out, x, h, k):
    """``out = x + h k`` without temporaries."""
    for r in range(out.size):
        out[r] = x[r] + h * k[r]


@njit(cache=True, inline="always")
def _rk4_update(x, dt, k):
    """``x += dt/6 (k1 + 2 k2 + 2 k3 + k4)`` (``k``: the four stage rates as rows) without temporaries."""
    for r in range(x.size):
        x[r] += (dt / 6.0) * (k[0, r] + 2.0 * k[1, r] + 2.0 * k[2, r] + k[3, r])


@njit(cache=True, inline="always")
def _crossings(m, v, va, crossed):
    """Mark friction joints whose stage slip rate has the opposite sign of the step start's:
    Coulomb friction reverses inside the step, so the joint passed through zero."""
    for k in range(crossed.size):
        if va[m.fr_v[k]] * v[m.fr_v[k]] < 0.0:
            crossed[k] = True


@internal
def _kinks(m, v, va, W_start, W, kinked):
    """Set ``kinked[0]`` if, between the slip rates in ``v`` and ``va``, an adams-law friction
    joint's pin-surface slip speed crosses ``v_s`` or ``1.5 v_s`` (friction.slip_coefficient),
    or if a load component ``F_x, F_y, F_z, T_y, T_z`` of a friction joint in ``W`` (the loads
    of the last evaluation) has the other sign than in ``W_start``: the friction torque is
    only C1 (STEP) or C0 (``|F_x|``, the norms of the radial force and bending moment) there."""
    for k in range(m.fr_v.size):
        par = m.fr_par[k]
        if m.fr_law[k] == ADAMS:
            a = abs(surface_speed(par, v[m.fr_v[k]]))
            b = abs(surface_speed(par, va[m.fr_v[k]]))
            for x in (par[FR_VS], 1.5 * par[FR_VS]):
                if (a - x) * (b - x) < 0.0:
                    kinked[0] = True
        for c in (0, 1, 2, 4, 5):
            if W_start[k, c] * W[k, c] < 0.0:
                kinked[0] = True


@njit(cache=True, inline="always")
def _track(info, acc):
    """An evaluation's friction loop ``info`` (INFO_*) into the run counters ``acc`` (ACC_*)."""
    if info[INFO_STATUS] == NOT_CONVERGED:
        acc[ACC_NONCONVERGED] += 1.0
    acc[ACC_MAX_ITER] = max(acc[ACC_MAX_ITER], info[INFO_ITER])
    acc[ACC_ITER_SUM] += info[INFO_ITER]
    acc[ACC_MAX_RESIDUAL] = max(acc[ACC_MAX_RESIDUAL], info[INFO_RESIDUAL])
