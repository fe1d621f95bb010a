"""Stepping a simulation from Python one control cycle at a time (a controller written in Python).

:class:`Stepper` builds the compiled RK4 loop's records once (workspace, step buffers, options)
and then runs :func:`integrate.rk4_segment` for one hold period per :meth:`Stepper.step`, with the
given applied forces held constant over it (zero-order hold, as a digital controller applies
them). The state, the friction loop's warm start and the stick-slip bookkeeping carry over from
one call to the next, and each call ends with a sample (the friction outputs at the cycle's end),
so a run in cycles is the same computation as one ``simulate`` call whose callable input is held
over the cycle and sampled at its end (tests/test_stepper.py checks it to the last bit).
"""

from __future__ import annotations

import math

import numpy as np

from flexspace.dynamics.friction import IMPLICIT, LAGGED, OFF, friction_options
from flexspace.errors import ModelError, NumericalError
from flexspace.robot import (ChunkTimer, _count_arg, friction_tolerance, refuse_friction_without_joints,
                             refuse_initial_speed, speed_limit)
from flexspace.model.compiled import workspace
from flexspace.simulation.assumptions import step_warning
from flexspace.simulation.driver import _failure_message, _number, check_arguments, check_robot, check_step_count
from flexspace.simulation.integrate import (ACC_EVALUATIONS, ACC_IMPULSE_LOSS, Segment, State, inputs_record,
                                            loop_options, rk4_segment, sample_buffers, sine_table, step_buffers,
                                            step_options)

# A long step() runs as compiled calls of about this much wall time (s) each, so Ctrl-C stops it
# within about that: Python sees the key only between calls.
CHUNK_SECONDS = 0.2
MIN_CHUNK = 1000  # steps: a call for one control cycle (a step or a few) is never split


class Stepper:
    """An RK4 simulation advanced from Python: ``s = Stepper(robot, dt, q0, v0)``, then
    ``q, v = s.step(u, duration)`` as often as wanted.

    ``dt``: the RK4 step (s); ``friction``: ``"auto"``, ``"implicit"``, ``"lagged"``, ``"off"`` as in
    :func:`flexspace.simulate`; ``max_speed``: the blow-up limit. Attributes ``t`` (s), ``q``, ``v``
    (the state now; copies), ``friction`` (per friction joint at the last cycle's end: the rows of
    ``result.friction``), ``warnings`` (the step against the highest mode at the start) and
    ``stats`` (evaluations, stick impulses' energy loss)."""

    def __init__(self, robot, dt: float, q0=None, v0=None, friction: str = "auto", max_speed: float = 1e4,
                 friction_tol: float = 1e-12, friction_maxit: int = 50):
        check_robot(robot)
        _number("dt", dt, positive=True)
        _number("max_speed", max_speed, positive=True)
        speed_limit("max_speed", max_speed)
        _number("friction_tol", friction_tol, positive=True)
        friction_tolerance("friction_tol", friction_tol)
        if isinstance(friction_maxit, (float, np.floating)) and float(friction_maxit).is_integer():
            friction_maxit = int(friction_maxit)  # 5.0: an integer written as a float
        friction_maxit = _count_arg("friction_maxit", friction_maxit)
        q0, v0, _ = check_arguments(robot, q0, v0, None)
        refuse_initial_speed(v0, float(max_speed), robot.v_labels)
        m = robot.model
        nf = m.fr_body.size
        modes = {"implicit": IMPLICIT, "lagged": LAGGED, "off": OFF, "auto": IMPLICIT if nf else OFF}
        if not isinstance(friction, str) or friction not in modes:
            raise ModelError(f"friction: must be one of {', '.join(modes)}, not {friction!r}")
        refuse_friction_without_joints(robot, friction)
        self._robot, self._dt = robot, _number("dt", dt, positive=True)
        self._fopt = friction_options(modes[friction], friction_tol, int(friction_maxit))
        self._nf = nf
        self._max_speed = float(max_speed)
        self._opts = {}  # per cycle length in steps: a sample at every cycle's end
        self._chunk = ChunkTimer(CHUNK_SECONDS, MIN_CHUNK)  # steps per compiled call of a long step()
        self._m, self._w = m, workspace(m)
        self._buf = step_buffers(robot.nq, robot.nv, nf)
        self._out = sample_buffers(2, robot.nq, robot.nv, nf)  # the first call also records the start
        self._acc = self._buf.acc
        self._x = State(q0.copy(), v0.copy(), np.zeros(nf))
        self._buf.prev[:] = self._x.v[m.fr_v]
        zero = np.zeros(robot.nv)
        self._zero = zero
        self._base = inputs_record(sine_table(zero, zero, zero, zero), robot.nv)
        self._u = np.zeros(robot.nv)
        self._step = 0
        self._failed = ""
        self._last = 0
        self.warnings = [w for w in [step_warning(robot, dt, q0, v0)] if w]

    @property
    def robot(self):
        """The robot (fixed when the stepper is made: its records are built for it)."""
        return self._robot

    @property
    def dt(self) -> float:
        """The RK4 step (s), fixed when the stepper is made (the step options are built for it)."""
        return self._dt

    def __setattr__(self, name, value):
        if name in ("robot", "dt", "t", "q", "v", "friction", "stats"):
            raise ModelError(f"Stepper.{name}: cannot be set ({'the records are built for the robot and dt given' if name in ('robot', 'dt') else 'the state advances only by step()'}); "
                             "make a new Stepper(robot, dt, q0, v0) to start from another state or with another step")
        object.__setattr__(self, name, value)

    @property
    def t(self) -> float:
        return self._step * self.dt

    @property
    def q(self) -> np.ndarray:
        return self._x.q.copy()

    @property
    def v(self) -> np.ndarray:
        return self._x.v.copy()

    @property
    def friction(self) -> np.ndarray:
        return self._out.friction[self._last].copy()

    @property
    def stats(self) -> dict:
        return {"steps": self._step, "evaluations": int(self._acc[ACC_EVALUATIONS]),
                "impulse_loss": float(self._acc[ACC_IMPULSE_LOSS])}

    def step(self, u=None, duration: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Advance by ``duration`` s (default one step ``dt``; a whole multiple of it) with the applied
        generalized forces ``u`` (nv: N, N m; default zero) held. Returns copies of ``(q, v)`` at the
        end. A numerical failure raises NumericalError with the time and the cause; the state stays
        where the failing step left it and further calls refuse. Ctrl-C raises KeyboardInterrupt within
        about CHUNK_SECONDS; the state is then where the last whole chunk ended (``t``), and stepping
        can go on from there."""
        if self._failed:
            raise NumericalError(f"the simulation failed earlier: {self._failed}")
        n = 1
        if duration is not None:
            duration = _number("duration", duration, positive=True)  # (a float32 as the decimal it prints)
            check_step_count(duration / self.dt, f"duration: {duration:g} s at dt = {self.dt:g} s", "dt")
            n = int(round(duration / self.dt))
            if n < 1 or not math.isclose(n * self.dt, duration, rel_tol=1e-9, abs_tol=1e-15):
                raise ModelError(f"duration: {duration:g} s must be a whole multiple of dt = {self.dt:g} s")
        if u is None:
            self._u[:] = 0.0
        else:
            self._u[:] = self.robot._v(u, "u")
        inp = self._base._replace(sine=sine_table(self._u, self._zero, self._zero, self._zero))
        left = n
        while left:  # in chunks of about CHUNK_SECONDS of wall time: Ctrl-C is seen between them
            k = min(left, max(self._chunk.size(), MIN_CHUNK))  # a control cycle of up to MIN_CHUNK steps: one call
            opts = self._opts.get(k)
            if opts is None:
                opts = self._opts[k] = step_options(self.dt, k, self._max_speed, 1, self._fopt)
            # step0: 0 on the first call (the start is recorded too), else any multiple of k (a sample at the end)
            seg = Segment(float(self._step * self.dt), 0 if self._step == 0 else int(k), int(k), 0)
            self._chunk.start()
            v_start = self._x.v.copy() if self._step == 0 else None  # (for the message of a first step's blow-up)
            rows, done, code, idx = rk4_segment(self._m, self._w, self._x, seg, inp, opts, self._out, self._buf,
                                                *loop_options(opts, inp, self._nf))
            self._chunk.done(done)
            self._last = max(rows - 1, 0)
            self._step += done
            if code:
                self._failed = _failure_message(self.robot, self._step * self.dt, code, idx, v_start, self.dt,
                                                self._u)
                raise NumericalError(self._failed)
            left -= k
        return self._x.q.copy(), self._x.v.copy()
