"""The object API: a ``Robot`` over the compiled model arrays and kernels.

Every method takes NumPy arrays in the order of ``robot.q_labels`` / ``robot.v_labels``
(see docs/conventions.md) and returns new arrays; the work buffers are reused.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flexspace.dynamics import arena as _arena
from flexspace.dynamics import derivatives as _derivatives
from flexspace.dynamics import diagnostics as _diag
from flexspace.dynamics import friction as _fr
from flexspace.dynamics import loads as _loads
from flexspace.dynamics import system as _sys
from flexspace.errors import ModelError, NumericalError
from flexspace.model import Description, description_from_dict, load_description, preset_path
from flexspace.model.compiled import FR_VISC, FREE, REVOLUTE, pack, workspace
from flexspace.model.schema import MAX_MAGNITUDE
from flexspace.model.schema import huge_integer, refuse_huge
from flexspace.model.schema import refuse_non_real as _refuse_non_real


_F8 = np.dtype(np.float64)
_S8 = (8,)  # the strides of a contiguous 1-d float64 array
_ND = np.ndarray
_arena_solve = _arena.solve
assert _arena.SOLVED == 0  # _solve tests the return code for truth
_FRICTION_MODES = {"implicit": _fr.IMPLICIT, "lagged": _fr.LAGGED, "off": _fr.OFF}


def tip_deflections(robot, q: np.ndarray):
    """``(body, d)`` per beam with modes (not a rotor): ``d`` its tip deflection (m), ``|Phi_tip a|``, in each
    row of ``q`` (samples x nq). The small-deformation warning, ``check`` and the convergence study read it."""
    m = robot.model
    for i, tb in enumerate(robot.description.tree):
        body = tb.body
        if body.kind != "beam" or body.n_modes == 0 or tb.role == "rotor":
            continue
        qa = int(m.qstart[i]) + (7 if m.jtype[i] == 0 else int(m.nj[i]))
        yield body, np.linalg.norm(q[:, qa:qa + body.n_modes] @ body.tip.phi.T, axis=1)


def refuse_friction_without_joints(robot, mode, key: str = "friction") -> None:
    """ModelError when friction ``mode`` ("implicit" or "lagged": a friction loop) is asked of a robot
    without friction joints: it would run without friction and say nothing (scenario files refuse the same)."""
    if isinstance(mode, str) and mode in ("implicit", "lagged") and robot.model.fr_body.size == 0:
        raise ModelError(f"{key} = '{mode}': the robot has no friction joints (no joint has a friction table); "
                         "leave it out or use 'off'")
BATCH_CHUNK_SECONDS = 0.2  # a batch runs as compiled calls of about this wall time: Ctrl-C is seen between them


class ChunkTimer:
    """How many units (steps, control cycles, batch rows) the next compiled call may run so that it
    returns within about ``target`` s of wall time (Python sees Ctrl-C only between compiled calls): from
    the measured cost of the last call, growing at most 4x a call, so that a first call that compiled or
    a change of pace cannot overshoot much."""

    def __init__(self, target: float = 0.2, first: int = 8):
        self.target, self.n, self._t0 = target, first, 0.0

    def size(self) -> int:
        return self.n

    def start(self):
        self._t0 = time.perf_counter()

    def done(self, n_run: int):
        per = max(time.perf_counter() - self._t0, 1e-7) / max(n_run, 1)
        self.n = int(max(1, min(4 * max(n_run, 1), self.target / per)))


def _aliases(a, b, c, owner) -> bool:
    """Whether ``a``, ``b`` or ``c`` is ``owner`` (an array a FrictionSolution allocated, so owning its
    memory) or a view of it: NumPy gives every view the owner as its ``base``. Identity tests only
    (``np.may_share_memory`` costs about 0.2 us a call on the per-call path)."""
    return (a is owner or b is owner or c is owner or (a.__class__ is _ND and a.base is owner)
            or (b.__class__ is _ND and b.base is owner) or (c.__class__ is _ND and c.base is owner))


class FrictionSolution:
    """What :meth:`Robot.friction_dynamics` returns, held in arrays it allocates once:
    ``vdot`` (y_ddot, eq. 97 with ``f_f``), per friction joint ``torque`` (N m), ``N1``, ``N2``,
    ``N3`` (N), ``load`` (N m), ``slip_rate`` (rad/s), ``state`` (0 slip, 1 stuck, 2 breakaway),
    ``wrench`` (n_friction x 6: the joint's reaction wrench), and the loop's ``iterations``,
    ``residual`` and ``converged``. The per-joint entries are views of one outputs array (its
    columns, friction.friction_outputs), read on access, so passing the solution back as ``out=``
    makes a call allocate nothing. Also read by name (``sol["vdot"]``, ``sol.keys()``), as the
    dict it replaces."""

    __slots__ = ("vdot", "outputs", "info")
    KEYS = ("vdot", "torque", "N1", "N2", "N3", "load", "slip_rate", "state", "wrench", "iterations", "residual",
            "converged")

    def __init__(self, nv: int, nf: int):
        self.vdot = np.zeros(nv)
        self.outputs = np.zeros((nf, _arena.N_SOLVE_OUTPUTS))  # friction_outputs' columns, then the wrench
        self.info = np.zeros(_fr.N_INFO)

    # (the last axis is the column: the same properties serve FrictionBatch, whose arrays have a row axis first)
    torque = property(lambda self: self.outputs[..., 0], doc="friction torque per friction joint (N m)")
    N1 = property(lambda self: self.outputs[..., 1], doc="axial force |F_x| on the bearing (N)")
    N2 = property(lambda self: self.outputs[..., 2], doc="radial force on the bearing (N)")
    N3 = property(lambda self: self.outputs[..., 3], doc="bending moment over the bearing radius (N)")
    load = property(lambda self: self.outputs[..., 4], doc="the law's load measure (N m)")
    slip_rate = property(lambda self: self.outputs[..., 5], doc="slip rate (rad/s)")
    state = property(lambda self: self.outputs[..., 6].astype(int), doc="0 slip, 1 stuck, 2 breakaway")
    wrench = property(lambda self: self.outputs[..., _arena.WRENCH_COLUMN:],
                      doc="the joint's reaction wrench [F_axial, F_y, F_z, T_axis, T_y, T_z] (N, N m)")
    iterations = property(lambda self: int(self.info[_fr.INFO_ITER]), doc="residual evaluations of the loop")
    residual = property(lambda self: float(self.info[_fr.INFO_RESIDUAL]), doc="the loop's last residual (N m)")
    converged = property(lambda self: bool(self.info[_fr.INFO_STATUS] == _fr.OK), doc="the loop met its tolerance")

    def __getitem__(self, key: str):
        if key not in self.KEYS:
            raise KeyError(f"{key!r} (a friction solution holds {', '.join(self.KEYS)})")
        return getattr(self, key)

    def keys(self):
        return self.KEYS

    def __repr__(self):
        return (f"FrictionSolution(n_friction={self.outputs.shape[0]}, iterations={self.iterations}, "
                f"converged={self.converged})")


class FrictionBatch(FrictionSolution):
    """What :meth:`Robot.friction_dynamics_batch` returns: :class:`FrictionSolution`'s entries with a
    leading axis of states: ``vdot`` (N x nv), ``torque``, ``N1`` ... ``state`` (N x n_friction),
    ``wrench`` (N x n_friction x 6), ``iterations``, ``residual`` and ``converged`` (N)."""

    __slots__ = ()

    def __init__(self, vdot, outputs, info):
        self.vdot, self.outputs, self.info = vdot, outputs, info

    iterations = property(lambda self: self.info[:, _fr.INFO_ITER].astype(int), doc="residual evaluations per state")
    residual = property(lambda self: self.info[:, _fr.INFO_RESIDUAL].copy(), doc="the loop's last residual per state (N m)")
    converged = property(lambda self: self.info[:, _fr.INFO_STATUS] == _fr.OK, doc="the loop met its tolerance, per state")

    def __len__(self):
        return self.vdot.shape[0]

    def __repr__(self):
        return f"FrictionBatch(states={len(self)}, n_friction={self.outputs.shape[1]}, converged={bool(self.converged.all())})"


def _number_arg(name, x) -> float:
    """``x`` as a positive finite float, or ModelError naming ``name``."""
    if isinstance(x, bool) or not isinstance(x, (int, float, np.number)) or huge_integer(x) or not math.isfinite(x) or x <= 0:
        raise ModelError(f"{name}: must be a positive finite number, not {_short(x)}")
    return float(x)


def friction_tolerance(name, x) -> float:
    """The friction loop's tolerance ``x``, relative to the largest friction torque (docs/friction.md), as
    a float in (0, 1), or ModelError naming ``name``: at 1 or above the loop stops at its first iterate
    whatever the residual (``tol = 0.5`` ran with friction torques off by half, status ok)."""
    tol = _number_arg(name, x)
    if tol >= 1.0:
        raise ModelError(f"{name}: the friction loop's tolerance is relative to the largest friction torque and must "
                         f"be < 1, got {tol:g} (the default is 1e-12)")
    return tol


def speed_limit(name, x) -> float:
    """``max_speed`` as a float in (0, MAX_MAGNITUDE]: above it a run's speeds would leave the magnitude
    every input is held to before the run stopped them."""
    s = _number_arg(name, x)
    if s > MAX_MAGNITUDE:
        raise ModelError(f"{name}: {s:g} is beyond {MAX_MAGNITUDE:g} in magnitude (SI units): a run's speeds "
                         "would leave the range the dynamics compute reliably before it stopped them")
    return s


def refuse_initial_speed(v0: np.ndarray, max_speed: float, labels, name: str = "v0") -> None:
    """ModelError when an initial speed is above ``max_speed``: the run would stop after its first step as
    blown up ("exceeded the blow-up limit"), with ``check`` saying ok before it."""
    fast = np.flatnonzero(np.abs(v0) > max_speed)
    if fast.size:
        k = int(fast[0])
        raise ModelError(f"{name}[{k}] ('{labels[k]}'): {v0[k]:g} is above max_speed = {max_speed:g}, the speed at "
                         "which a run stops as blown up: it would fail at its first step; give a smaller initial "
                         "speed (or raise max_speed)")


MAX_MARKERS = 4096  # points whose shapes Robot.point keeps (an animation asks for the same ones every frame)
MAX_ITERATIONS = 10**9  # an iteration count the compiled loops take (int64); more is a typo, and would not end


def _count_arg(name, x) -> int:
    """``x`` as an integer in [1, MAX_ITERATIONS], or ModelError naming ``name``."""
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)) or x < 1:
        raise ModelError(f"{name}: must be an integer >= 1, not {_short(x)}")
    if x > MAX_ITERATIONS:
        raise ModelError(f"{name}: {_short(x)} is more than the {MAX_ITERATIONS:.0e} iterations a loop may take")
    return int(x)


def _short(x, n: int = 60) -> str:
    """``repr(x)`` on one line, at most ``n`` characters (an array's repr spans lines)."""
    text = " ".join(repr(x).split())
    return text if len(text) <= n else text[:n - 3] + "..."


def check_vector(x, n: int, name: str, labels=None, quaternions=(), unit: bool = False) -> np.ndarray:
    """``x`` as a contiguous float array of shape ``(n,)``, or ModelError naming the argument ``name``
    (and the coordinate) for a wrong shape, a non-number, NaN or inf, or a zero quaternion (with
    ``unit``: one that is not of unit length to 1e-6). The one check of every array argument."""
    if isinstance(x, (str, bytes)):
        raise ModelError(f"{name}: expected {n} numbers, got the text {str(x)[:60]!r}")
    if x is None:
        raise ModelError(f"{name}: expected {n} numbers, got None")
    _refuse_non_real(x, f"{n} real numbers", name)
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"{name}: expected {n} numbers, got {type(x).__name__} {str(x)[:60]!r}") from None
    if a.shape != (n,):  # (the shape given: ascontiguousarray would make one number shape (1,))
        got = f"one number ({_short(x)}, shape ())" if a.ndim == 0 else a.shape
        raise ModelError(f"{name}: must have shape ({n},), got {got}")
    a = np.ascontiguousarray(a)
    if not np.isfinite(a).all():
        bad = np.flatnonzero(~np.isfinite(a))
        lab = f" ('{labels[bad[0]]}')" if labels is not None else ""
        raise ModelError(f"{name}[{bad[0]}]{lab}: must be a finite number, got {a[bad[0]]}")
    if a.size and np.abs(a).max() > MAX_MAGNITUDE:  # as in the files: beyond it the dynamics lose precision
        k = int(np.argmax(np.abs(a)))
        lab = f" ('{labels[k]}')" if labels is not None else ""
        raise ModelError(f"{name}[{k}]{lab}: {a[k]:g} is beyond {MAX_MAGNITUDE:g} in magnitude (SI units)")
    for s, body in quaternions:
        norm = math.sqrt(a[s] * a[s] + a[s + 1] * a[s + 1] + a[s + 2] * a[s + 2] + a[s + 3] * a[s + 3])
        if norm < 1e-9 or (unit and abs(norm - 1.0) > 1e-6):
            raise ModelError(f"{name}[{s}:{s + 4}] ('{body}.qw'..'{body}.qz'): the attitude quaternion of '{body}' "
                             f"has norm {norm:.6g}; give a unit quaternion (qw = 1 for no rotation)")
    return a


@dataclass(frozen=True)
class JointInfo:
    """One revolute (sub-)joint of the file as it appears in the tree.

    ``motor``/``link``: tree-body indices of the motor-side and link-side revolutes
    (equal for a rigid joint); ``motor_v``/``deflection_v``: their coordinates in v
    (``deflection_v`` is -1 for a rigid joint).
    """

    name: str
    flexible: bool
    motor: int
    link: int
    motor_v: int
    deflection_v: int
    stiffness: float
    damping: float


SINGULAR_Z = 1e-13  # Z's smallest eigenvalue below this fraction of its largest: singular in double precision


def singular_direction(Z: np.ndarray, labels) -> tuple | None:
    """None, or ``(smallest, largest eigenvalue, the labels that move in the null direction)`` when the
    (symmetric) mass matrix ``Z`` over the coordinates ``labels`` is singular (SINGULAR_Z)."""
    if Z.size == 0:
        return None
    lam, vec = np.linalg.eigh(0.5 * (Z + Z.T))
    if lam[0] > SINGULAR_Z * max(lam[-1], 1e-300):
        return None
    v0 = vec[:, 0]
    return lam[0], lam[-1], [labels[k] for k in np.flatnonzero(np.abs(v0) > 0.3 * np.abs(v0).max())]


def singular_message(smallest: float, largest: float, labels) -> str:
    """What a singular Z (:func:`singular_direction`) means, in one line."""
    return (f"the mass matrix Z is singular here (smallest eigenvalue {smallest:.3g} against {largest:.3g}): the "
            f"coordinates {', '.join(labels)} do not move mass independently (e.g. two joints about the same axis "
            "through a massless body, or a joint with nothing of mass or inertia outboard); change the robot")


_THREADS: list = []  # [the pool of worker threads of the batched calls, its size, its process id], made at the
# first batch (a forked child has the pool's objects but not its threads: it makes its own)


def _rows_on_threads(F, I, L, Q, V, U, opts, out, info, fout) -> None:
    """arena.solve_rows on ``F.shape[0]`` threads (this one among them), thread ``t`` on arena row ``t``
    and the ``t``-th share of the rows; the kernel releases the GIL, so the threads run side by side."""
    nt, n = F.shape[0], Q.shape[0]
    cut = [t * n // nt for t in range(nt + 1)]

    def share(t):
        s = slice(cut[t], cut[t + 1])
        _arena.solve_rows(F[t], I[t], L, Q[s], V[s], U[s], opts, out[s], info[s], fout[s])  # (fout: no rows, or N)

    if nt == 1:
        return share(0)
    if not _THREADS or _THREADS[1] < nt - 1 or _THREADS[2] != os.getpid():
        from concurrent.futures import ThreadPoolExecutor

        if _THREADS and _THREADS[2] == os.getpid():
            _THREADS[0].shutdown(wait=False)
        _THREADS[:] = [ThreadPoolExecutor(nt - 1, thread_name_prefix="flexspace-batch"), nt - 1, os.getpid()]
    others = [_THREADS[0].submit(share, t) for t in range(1, nt)]
    try:
        share(0)
    finally:  # (after a Ctrl-C too: the others end their share, rows of arrays this call owns)
        for f in others:
            f.result()


class Robot:
    """A free-floating (or fixed-base) tree of rigid and flexible bodies.

    Build with :func:`load_robot` or :func:`preset`. Attributes: ``nq``, ``nv``,
    ``q_labels``, ``v_labels``, ``joints`` (revolute sub-joints in file order),
    ``bodies`` (tree body names), ``description`` (the validated file).
    """

    def __init__(self, description: Description):
        self.description = description
        # the records as views into one flat arena, which the per-call entries take (dynamics/arena.py)
        self.model, self._w, self._arena = pack(description.arrays, workspace(description.arrays))
        self._row = (self._arena.F[0], self._arena.I[0], self._arena.L)
        self.nq = int(self.model.nq)
        self.nv = int(self.model.nv)
        self.q_labels = list(description.q_labels)
        self.v_labels = list(description.v_labels)
        self.bodies = [t.name for t in description.tree]
        joints: dict[str, dict] = {}
        for i, t in enumerate(description.tree):
            if t.jtype != REVOLUTE:
                continue
            d = joints.setdefault(t.joint, {})
            if t.role == "link":
                d.update(link=i, deflection_v=int(self.model.vstart[i]), stiffness=t.stiffness, damping=t.damping)
            else:
                d.update(motor=i, motor_v=int(self.model.vstart[i]))
                d.setdefault("link", i)
        self.joints = [JointInfo(name=k, flexible="deflection_v" in d, motor=d["motor"], link=d["link"],
                                 motor_v=d["motor_v"], deflection_v=d.get("deflection_v", -1),
                                 stiffness=d.get("stiffness", 0.0), damping=d.get("damping", 0.0))
                       for k, d in joints.items()]
        for info in self.joints:  # a rigid joint with a rotor: the link is welded to the rotor
            if not info.flexible:
                for i, t in enumerate(description.tree):
                    if t.role == "weld" and t.joint == info.name:
                        object.__setattr__(info, "link", i)
        self.has_free_base = bool(np.any(self.model.jtype == FREE))
        self._quaternions = [(int(self.model.qstart[i]) + 3, self.bodies[i]) for i in range(len(self.bodies))
                             if self.model.jtype[i] == FREE]
        self.friction_joint_names = [description.tree[b].joint for b in self.model.fr_body]
        nf = self.model.fr_body.size
        self._u0 = np.zeros(self.nv)  # u=None (the kernel only reads it; writeable: one compiled type)
        self._info = np.zeros(_fr.N_INFO)
        self._no_outputs = np.zeros((0, _arena.N_SOLVE_OUTPUTS))
        # [mode, tol, maxit, fresh]: fresh = 1 starts the loop from zero torques, bristles and lagged loads
        self._opts = {mode: np.array([code, 1e-12, 50.0, _arena.START_ZERO]) for mode, code in _FRICTION_MODES.items()}
        self._opts_out = {mode: np.array([code, 1e-12, 50.0, _arena.START_FROM_OUT])
                          for mode, code in _FRICTION_MODES.items()}
        self._opts_off = self._opts["off"].copy()
        self._opts_off[_arena.OPT_FRESH] = 0.0  # no loop: the workspace's friction state is left as it is
        self._nf = nf
        self._complex_row = None  # a complex copy of the arena row, for the complex step (linearize)
        self._markers = {}  # point(): {(body, point): Marker}, at most MAX_MARKERS

    def __reduce__(self):
        """Pickle and deepcopy rebuild the Robot from its description: its records are views into
        one arena, which a field-by-field copy would split into separate arrays."""
        return (Robot, (self.description,))

    # ------------------------------------------------------------------ helpers
    def __repr__(self) -> str:
        return f"Robot('{self.description.spec.name}', nq={self.nq}, nv={self.nv}, bodies={len(self.bodies)})"

    def _q(self, q, name="q"):
        return check_vector(q, self.nq, name, self.q_labels, self._quaternions)

    def _v(self, v, name="v"):
        return check_vector(v, self.nv, name, self.v_labels)

    def _u(self, u):
        return np.zeros(self.nv) if u is None else self._v(u, "u")

    def _solve(self, q, v, u, opts, ydd, fout, info=None):
        """One call of the arena entry (dynamics/arena.py solve). An argument that is already a
        contiguous float64 array of the right length goes in as it is (the kernel checks its
        numbers); anything else goes through check_vector first; a bad number or quaternion the
        kernel finds is then named by check_vector. (Written out, not in helpers: this is the
        per-call path from Python, a few microseconds.)"""
        nq, nv = self.nq, self.nv
        if not (q.__class__ is _ND and q.dtype is _F8 and q.strides == _S8 and q.size == nq):
            q = self._q(q)
        if not (v.__class__ is _ND and v.dtype is _F8 and v.strides == _S8 and v.size == nv):
            v = self._v(v)
        if u is None:
            u = self._u0
        elif not (u.__class__ is _ND and u.dtype is _F8 and u.strides == _S8 and u.size == nv):
            u = self._v(u, "u")
        if info is None:
            info = self._info
        F, I, L = self._row
        code = _arena_solve(F, I, L, q, v, u, opts, ydd, info, fout)
        if code:
            if code == _arena.NOT_POSITIVE_DEFINITE:
                raise self._not_positive_definite(q)
            self._q(q), self._v(v), self._v(u, "u")
            raise ModelError("q, v, u: not finite, or a zero base quaternion")  # the checks above name it
        return info

    def _not_positive_definite(self, q) -> NumericalError:
        """The NumericalError of a Z that is not positive definite at ``q``, naming the coordinates that move no mass
        independently when Z is singular there (a degenerate model: it named no coordinate)."""
        found = None
        try:
            found = singular_direction(self.mass_matrix(q), self.v_labels)
        except (ModelError, NumericalError, np.linalg.LinAlgError):
            pass
        return NumericalError("Z is not positive definite at this state (degenerate model or blown-up state)"
                              + (f": {singular_message(*found)}" if found else ""))

    def _out(self, out, n, name="out"):
        if out is None:
            return np.empty(n)
        if not (type(out) is np.ndarray and out.dtype is _F8 and out.shape == (n,) and out.flags.c_contiguous
                and out.flags.writeable):
            raise ModelError(f"{name}: must be a writeable contiguous float64 array of shape ({n},)")
        return out

    def neutral(self) -> np.ndarray:
        """The zero configuration ``q`` (unit quaternion, all angles and modes zero)."""
        q = np.zeros(self.nq)
        for i in range(len(self.bodies)):
            if self.model.jtype[i] == FREE:
                q[self.model.qstart[i] + 3] = 1.0
        return q

    def q_index(self, label: str) -> int:
        """Index of ``label`` in q."""
        if label not in self.q_labels:
            raise ModelError(f"q_index: unknown coordinate {label!r} (q labels: {', '.join(self.q_labels)})")
        return self.q_labels.index(label)

    def v_index(self, label: str) -> int:
        """Index of ``label`` in v."""
        if label not in self.v_labels:
            raise ModelError(f"v_index: unknown coordinate {label!r} (v labels: {', '.join(self.v_labels)})")
        return self.v_labels.index(label)

    @property
    def modal_q(self) -> list[int]:
        """Indices in q of every flexible body's modal coordinates: all shapes of its basis (normal
        modes and, for an augmented beam basis, the interface shapes ``iface_*``), body by body."""
        return [self.q_labels.index(f"{tb.name}.{lab}") for tb in self.description.tree for lab in tb.body.mode_labels]

    @property
    def modal_v(self) -> list[int]:
        """Indices in v of the modal coordinates (:attr:`modal_q`'s, in the same order)."""
        return [self.v_labels.index(f"{tb.name}.{lab}") for tb in self.description.tree for lab in tb.body.mode_labels]

    def body_index(self, name: str) -> int:
        try:
            return self.bodies.index(name)
        except ValueError:
            raise ModelError(f"unknown body '{name}' (bodies: {', '.join(self.bodies)})") from None

    def joint_angles(self, q) -> np.ndarray:
        """Joint angles ``theta_i = theta_i^- + theta_i^+`` (eq. 33), rad, one per joint."""
        _refuse_non_real(q, f"{self.nq} real numbers per configuration", "joint_angles: q")
        try:
            q = np.asarray(q, dtype=float)
        except (TypeError, ValueError):
            raise ModelError(f"joint_angles: q must be numbers, got {type(q).__name__}") from None
        if q.ndim == 0 or q.shape[-1] != self.nq:
            raise ModelError(f"joint_angles: q must have shape ({self.nq},) or (N, {self.nq}), got {q.shape}")
        if not (np.abs(q) <= MAX_MAGNITUDE).all():
            bad = np.argwhere(~(np.abs(q) <= MAX_MAGNITUDE))[0]
            x = q[tuple(bad)]
            raise ModelError(f"joint_angles: q[{', '.join(map(str, bad))}] ({self.q_labels[bad[-1]]}) is "
                             f"{x}, " + ("not a finite number" if not np.isfinite(x) else
                                         f"beyond {MAX_MAGNITUDE:g} in magnitude (SI units)"))
        out = []
        for j in self.joints:
            th = q[..., self.model.qstart[j.motor]]
            if j.flexible:
                th = th + q[..., self.model.qstart[j.link]]
            out.append(th)
        return np.stack(out, axis=-1)

    def joint_actuation(self) -> np.ndarray:
        """``B`` (nv x n_joints): generalized force of a unit drive torque on each joint's
        motor-side coordinate (N m per N m)."""
        B = np.zeros((self.nv, len(self.joints)))
        for k, j in enumerate(self.joints):
            B[j.motor_v, k] = 1.0
        return B

    # ------------------------------------------------------------------ dynamics
    def forward_dynamics(self, q, v, u=None, out=None) -> np.ndarray:
        """Generalized accelerations ``y_ddot`` (eq. 97) for applied generalized forces ``u``
        (``f_e``: N on translations, N m on rotations, per entry of v; default zero), without
        friction. ``out``: an array of nv floats to write into (else a new one)."""
        out = np.empty(self.nv) if out is None else self._out(out, self.nv)
        self._solve(q, v, u, self._opts_off, out, self._no_outputs)
        return out

    def forward_dynamics_batch(self, q, v, u=None, friction: str = "off", tol: float = 1e-12,
                               maxit: int = 50) -> np.ndarray:
        """:meth:`forward_dynamics` (``friction="off"``) or the accelerations of
        :meth:`friction_dynamics` (``"implicit"``, each loop from zero torques and zero bristle
        states) for every row of ``q`` (N x nq), ``v`` and ``u`` (N x nv; u default zero),
        compiled, the rows split between ``numba.get_num_threads()`` threads (``numba.set_num_threads``
        sets it; each runs the compiled loop without the GIL). Returns
        N x nv accelerations; a row whose loop did not converge or whose Z is not positive definite
        raises NumericalError naming the first such row."""
        refuse_friction_without_joints(self, friction)
        return self._solve_batch(q, v, u, friction, tol, maxit, False)[0]

    def friction_dynamics_batch(self, q, v, u=None, tol: float = 1e-12, maxit: int = 50) -> FrictionBatch:
        """:meth:`friction_dynamics` for every row of ``q`` (N x nq), ``v`` and ``u`` (N x nv; u
        default zero), compiled, the rows split between threads as there, each loop from zero torques
        and zero bristle states: a :class:`FrictionBatch` (the accelerations, and per state and
        friction joint the friction torque, the bearing loads, the slip rate and state, the joint's
        wrench). A row whose loop did not converge or whose Z is not positive definite raises
        NumericalError naming the first such row, as :meth:`forward_dynamics_batch`. A robot without
        friction joints gets its accelerations and empty per-joint arrays, as from friction_dynamics."""
        out, fout, info = self._solve_batch(q, v, u, "implicit", tol, maxit, True)
        return FrictionBatch(out, fout, info)

    def _solve_batch(self, q, v, u, friction, tol, maxit, outputs):
        """(accelerations N x nv, per-joint outputs N x n_friction x N_SOLVE_OUTPUTS or an empty array,
        info N x N_INFO) of the batch kernel, the rows' failures raised."""
        Q = self._batch(q, self.nq, "q")
        V = self._batch(v, self.nv, "v", Q.shape[0])
        U = np.zeros(V.shape) if u is None else self._batch(u, self.nv, "u", Q.shape[0])
        if not isinstance(friction, str) or friction not in ("off", "implicit"):
            raise ModelError(f"friction: must be 'off' or 'implicit', not {friction!r}")
        tol, maxit = friction_tolerance("tol", tol), _count_arg("maxit", maxit)
        if friction == "off" and (tol != 1e-12 or maxit != 50):
            raise ModelError(f"{'tol' if tol != 1e-12 else 'maxit'}: not used with friction = 'off' (the friction "
                             "loop's tolerance and iterations); leave it out")
        opts = np.array([_FRICTION_MODES[friction], tol, maxit, 1.0])
        import numba

        nt = max(1, min(numba.get_num_threads(), Q.shape[0]))
        F = np.empty((nt, self._arena.F.shape[1]))
        I = np.empty((nt, self._arena.I.shape[1]), np.int64)
        F[:] = self._arena.F[0]
        I[:] = self._arena.I[0]
        out = np.empty_like(V)
        info = np.zeros((Q.shape[0], _fr.N_INFO))
        nf = self.model.fr_body.size
        try:
            fout = np.zeros((Q.shape[0] if outputs else 0, nf, _arena.N_SOLVE_OUTPUTS))
        except MemoryError:
            raise ModelError(f"q: {Q.shape[0]:,} states with {nf} friction joints ({Q.shape[0] * nf * 13 * 8 / 1e9:.3g} GB "
                             "of per-joint outputs) do not fit in memory; split the batch") from None
        # in chunks of about BATCH_CHUNK_SECONDS of wall time, so that Ctrl-C (seen by Python only between
        # compiled calls) stops a batch of millions of states within about that
        a, chunk = 0, ChunkTimer(BATCH_CHUNK_SECONDS, 256 * nt)
        while a < Q.shape[0]:
            b = min(Q.shape[0], a + max(chunk.size(), nt))
            chunk.start()
            _rows_on_threads(F, I, self._arena.L, Q[a:b], V[a:b], U[a:b], opts, out[a:b], info[a:b], fout[a:b])
            chunk.done(b - a)
            a = b
        status = info[:, _fr.INFO_STATUS]
        for code, what in ((-1.0, "not finite, or a zero base quaternion"),
                           (_fr.NOT_SPD, "Z is not positive definite"),
                           (_fr.NOT_CONVERGED, f"the friction loop did not converge to tol = {tol:g}")):
            bad = np.flatnonzero(status == code)
            if bad.size:
                if code == -1.0:
                    r = bad[0]
                    self._q(Q[r], f"q[{r}]"), self._v(V[r], f"v[{r}]"), self._v(U[r], f"u[{r}]")
                    raise ModelError(f"q[{r}], v[{r}], u[{r}]: {what}")
                raise NumericalError(f"row {bad[0]} ({bad.size} rows in all): {what}")
        return out, fout, info

    def _batch(self, x, n, name, rows=None):
        """``x`` as a C-contiguous float64 array of shape (rows, n), or ModelError naming ``name``."""
        _refuse_non_real(x, f"an array of shape (N, {n}) of real numbers", name)
        try:
            a = np.asarray(x, dtype=float)
            if a.ndim == 0:  # (ascontiguousarray would make one number shape (1,), and the message say "got (1,)")
                raise ModelError(f"{name}: must have shape ({rows if rows is not None else 'N'}, {n}), got one number "
                                 f"({_short(x)}, shape ())")
            a = np.ascontiguousarray(a)
        except (TypeError, ValueError) as err:
            if isinstance(err, ModelError):
                raise
            raise ModelError(f"{name}: expected an array of shape (N, {n}), got {type(x).__name__}") from None
        except MemoryError:  # (a broadcast view of many rows is cheap until it is made contiguous)
            raise ModelError(f"{name}: {np.shape(x)[0]:,} rows of {n} numbers ({8 * np.prod(np.shape(x)) / 1e9:.3g} GB "
                             "as float64, with as much again for the results) do not fit in memory; split the "
                             "batch") from None
        if a.ndim != 2 or a.shape[1] != n or (rows is not None and a.shape[0] != rows):
            want = f"({rows if rows is not None else 'N'}, {n})"
            raise ModelError(f"{name}: must have shape {want}, got {a.shape}")
        if a.shape[0] < 1:
            raise ModelError(f"{name}: no rows (shape {a.shape}); give at least one state")
        return a

    def inverse_dynamics(self, q, v, vdot) -> np.ndarray:
        """Applied generalized forces ``u`` (= f_e) that give accelerations ``vdot``."""
        q, v, vdot = self._q(q), self._v(v), self._v(vdot, "vdot")
        out = np.empty(self.nv)
        _sys.inverse_dynamics(self.model, self._w, q, v, vdot, out)
        return out

    def _linear_columns(self, q0, v0, vdot, Q, V, first, h, inputs) -> np.ndarray:
        """Complex-step columns of the accelerations (dynamics/derivatives.py inverse_dynamics_columns) at
        the complex rows ``Q``, ``V`` (each differing from ``(q0, v0)`` only in coordinates of body
        ``first[k]``, non-increasing), then ``Z^-1 inputs[j]`` (``inputs``: rows of nv forces): an array
        (rows + inputs, nv), for analysis/linearize.py. No checks: the caller builds the rows from
        checked states."""
        if self._complex_row is None:
            self._complex_row = (self._arena.F[0].astype(complex), self._arena.I[0].copy(), self._arena.L)
        F, I, L = self._complex_row
        out = np.empty((Q.shape[0] + inputs.shape[0], self.nv))
        inputs = np.require(inputs, float, ["C", "W"])  # one compiled form (a read-only or F-order array is another)
        point = _derivatives.OperatingPoint(q0.astype(complex), v0.astype(complex), vdot.astype(complex))
        if not _derivatives.inverse_dynamics_columns(F, I, L, point, _derivatives.Columns(Q, V, first, inputs), h, out):
            raise NumericalError("Z is not positive definite at this state (degenerate model or blown-up state)")
        return out

    def mass_matrix(self, q) -> np.ndarray:
        """``Z = G^T M G`` (eq. 96), nv x nv."""
        q = self._q(q)
        _sys.body_terms(self.model, self._w, q, np.zeros(self.nv))
        _sys.mass_matrix_and_bias(self.model, self._w)
        return self._w.Z.copy()

    def _refuse_singular(self, q, name: str = "q0") -> None:
        """ModelError when ``Z`` (eq. 96) is singular at ``q``: some coordinates move no mass
        independently (two joints about one axis through a massless body, a joint whose outboard
        bodies have no mass or inertia about its axis), so no dynamics can be computed; names them."""
        found = singular_direction(self.mass_matrix(q), self.v_labels)
        if found:
            modal = self.modal_q
            q = np.asarray(q, float)
            if modal and np.any(q[modal]):
                undeformed = q.copy()
                undeformed[modal] = 0.0
                if singular_direction(self.mass_matrix(undeformed), self.v_labels) is None:
                    # the model is regular: the deformation is the cause (a modal amplitude of 1e10 named the
                    # joints as moving no mass independently)
                    k = modal[int(np.argmax(np.abs(q[modal])))]
                    tips = sorted(((float(d[0]) / b.length, b.name, float(d[0])) for b, d in tip_deflections(self, q[None])),
                                  reverse=True)
                    tip = (f"; beam '{tips[0][1]}' is deflected {tips[0][2]:.3g} m at its tip, {tips[0][0]:.3g} "
                           f"times its length" if tips else "")
                    raise ModelError(f"{name}: the mass matrix Z is singular at this deformation and regular with the "
                                     f"modal coordinates at 0: the deformation is beyond what the modes represent "
                                     f"(largest: '{self.q_labels[k]}' = {q[k]:g}{tip}); give a smaller initial "
                                     "deformation")
            raise ModelError(f"{name}: {singular_message(*found)}")

    def joint_spring_forces(self, q, v) -> np.ndarray:
        """``f_s``: spring/damper forces of the flexible joints on their deflection coordinates
        (eq. 34), N m."""
        fs = np.empty(self.nv)
        _sys.joint_spring_forces(self.model, self._q(q), self._v(v), fs)
        return fs

    def bias_forces(self, q, v) -> np.ndarray:
        """``z + f_s``: velocity, gravity, load, modal and joint elastic forces (eq. 97)."""
        q, v = self._q(q), self._v(v)
        _sys.body_terms(self.model, self._w, q, v)
        _sys.mass_matrix_and_bias(self.model, self._w)
        return self._w.z + self.joint_spring_forces(q, v)

    def reaction_wrenches(self, q, v, vdot=None, u=None) -> np.ndarray:
        """Wrench each tree joint transmits, in its joint frame (x = joint axis):
        rows follow ``robot.bodies`` (the joint inboard of that body), columns
        ``[F_axial, F_y, F_z, T_axis, T_y, T_z]`` in N and N m (loads.py).

        ``vdot`` defaults to the forward dynamics under ``u``.
        """
        q, v = self._q(q), self._v(v)
        if vdot is not None and u is not None:  # u only sets the accelerations when they are not given
            raise ModelError("reaction_wrenches: give vdot or u, not both (u is used only to compute vdot)")
        if vdot is None:
            vdot = self.forward_dynamics(q, v, u)
        vdot = self._v(vdot, "vdot")
        tau = np.empty(self.nv)
        _sys.body_terms(self.model, self._w, q, v)
        _sys.recursive_inverse_dynamics(self.model, self._w, vdot, tau)
        out = np.empty((len(self.bodies), 6))
        _loads.joint_wrenches(self.model, self._w, out)
        return out

    def body_velocities(self, q, v) -> np.ndarray:
        """Configuration velocities ``v_i = [r_dot, omega, a_dot]`` of every body (eq. 43)."""
        q, v = self._q(q), self._v(v)
        _sys.body_terms(self.model, self._w, q, v)
        return self._w.vel.copy()

    def body_poses(self, q):
        """Origins (n_bodies x 3, m) and direction cosine matrices (n_bodies x 3 x 3)."""
        q = self._q(q)
        _sys.body_terms(self.model, self._w, q, np.zeros(self.nv))
        return self._w.r.copy(), self._w.A.copy()

    def body_poses_batch(self, q):
        """``body_poses`` of N configurations (an N x nq array) at once: origins (N x n_bodies x 3,
        m) and direction cosine matrices (N x n_bodies x 3 x 3). The arguments are checked once for
        the whole array (finite numbers, non-zero quaternions), not per row."""
        q = self._batch(q, self.nq, "q")
        bad = ~(np.abs(q) <= MAX_MAGNITUDE).all(axis=1)  # NaN, inf, or beyond what check_vector takes
        for s, _ in self._quaternions:
            bad |= np.linalg.norm(q[:, s:s + 4], axis=1) < 1e-9
        if bad.any():
            self._q(q[np.argmax(bad)], f"q[{int(np.argmax(bad))}]")  # raises, naming the row and coordinate
        n = len(self.bodies)
        r, A = np.empty((len(q), n, 3)), np.empty((len(q), n, 3, 3))
        zero = np.zeros(self.nv)
        for k in range(len(q)):
            _sys.body_terms(self.model, self._w, q[k], zero)
            r[k], A[k] = self._w.r, self._w.A
        return r, A

    def point(self, body: str, at, q, v=None, vdot=None):
        """Position, velocity and acceleration (absolute frame; m, m/s, m/s^2) of a point of
        ``body`` given as in the robot file (``[x, y, z]``, ``"tip"``, a node name)."""
        from flexspace.dynamics.kinematics import point_kinematics

        i = self.body_index(name=body)
        q = self._q(q)
        v = np.zeros(self.nv) if v is None else self._v(v)
        vdot = np.zeros(self.nv) if vdot is None else self._v(vdot, "vdot")
        if not isinstance(at, str):
            at = check_vector(at, 3, f"point({body!r}, at)").tolist()
        key = (i, at if isinstance(at, str) else tuple(at))
        marker = self._markers.get(key)
        if marker is None:  # its shapes at that point: a root search or an eigenproblem of the beam, once
            marker = self.description.tree[i].body.marker(at, f"point({body!r}, {at!r})")
            if len(self._markers) < MAX_MARKERS:
                self._markers[key] = marker
        tau = np.empty(self.nv)
        _sys.body_terms(self.model, self._w, q, v)
        _sys.recursive_inverse_dynamics(self.model, self._w, vdot, tau)
        s = int(self.model.ns[i])
        a = _sys.modal_slice_q(self.model, q, i).copy()
        va = int(self.model.vstart[i] + self.model.nj[i])
        G = np.zeros((s, s)) if marker.G is None else np.ascontiguousarray(marker.G, float)
        return point_kinematics(self._w, i, marker.pos, np.ascontiguousarray(marker.phi),
                                np.ascontiguousarray(marker.psi), G, a, v[va:va + s].copy(),
                                self._w.acc[i].copy())

    # ------------------------------------------------------------------ friction
    def friction_dynamics(self, q, v, u=None, mode: str = "implicit", bristle=None, previous_loads=None,
                          tol: float = 1e-12, maxit: int = 50, initial_torque=None,
                          out: FrictionSolution | None = None) -> FrictionSolution:
        """Forward dynamics with load-dependent joint friction (eq. 97 with ``f_f``).

        ``mode``: ``"implicit"`` (loop solved) or ``"lagged"`` (friction from
        ``previous_loads``, n_friction x 6 joint wrenches). ``initial_torque``: friction
        torques (N m) the loop starts from (default zero; a simulation starts each
        evaluation from the last one's); ``bristle``: LuGre states (default zero).
        Returns a :class:`FrictionSolution` (``vdot``, per friction joint ``torque``, ``N1``,
        ``N2``, ``N3``, ``load``, ``slip_rate``, ``state``, ``wrench``, and ``iterations``,
        ``residual``, ``converged``; also read by name, ``sol["vdot"]``). ``out``: a solution
        from :meth:`friction_solution` (or an earlier call) to fill instead of a new one, so a loop
        of calls allocates nothing; the loop then starts from ``out``'s torques (unless
        ``initial_torque`` is given): passed back over nearby states, as a simulation does, it
        converges in fewer iterations (one, at the same state), to the same solution within ``tol``.
        """
        try:
            opts = self._opts[mode] if out is None else self._opts_out[mode]
        except (KeyError, TypeError):
            raise ModelError(f"mode: must be one of {', '.join(_FRICTION_MODES)}, not {mode!r}") from None
        if out is None:
            out = FrictionSolution(self.nv, self._nf)
        elif not (type(out) is FrictionSolution and out.vdot.size == self.nv and out.outputs.shape[0] == self._nf):
            raise ModelError(f"out: must be a FrictionSolution of this robot (Robot.friction_solution()), not "
                             f"{type(out).__name__} {_short(out)}")
        elif ((vd := out.vdot) is v or vd is u or vd is q or (v.__class__ is _ND and v.base is vd)
              or (u.__class__ is _ND and u.base is vd) or (q.__class__ is _ND and q.base is vd)):  # (as _aliases)
            # the kernel writes vdot while it still reads q, v and u: the result would be wrong without a word
            which = "v" if _aliases(v, None, None, out.vdot) else "u" if _aliases(u, None, None, out.vdot) else "q"
            raise ModelError(f"{which}: shares memory with out.vdot, which the call overwrites; pass a copy "
                             f"({which}.copy()) or another FrictionSolution as out")
        if tol != 1e-12 or maxit != 50:  # (the defaults of the cached options; Python numbers compare fastest)
            opts = np.array([_FRICTION_MODES[mode], friction_tolerance("tol", tol), _count_arg("maxit", maxit),
                             opts[_arena.OPT_FRESH]])
        if bristle is not None or previous_loads is not None or initial_torque is not None:
            opts = self._start(opts, bristle, previous_loads, initial_torque)
        self._solve(q, v, u, opts, out.vdot, out.outputs, out.info)
        return out

    @staticmethod
    def _mode_name(code: int) -> str:
        return next(k for k, c in _FRICTION_MODES.items() if c == code)

    def friction_solution(self) -> FrictionSolution:
        """An empty :class:`FrictionSolution` of this robot, to pass as ``out=`` to
        :meth:`friction_dynamics` in a loop."""
        return FrictionSolution(self.nv, self._nf)

    def _start(self, opts, bristle, previous_loads, initial_torque):
        """Set the loop's start in the workspace (bristle states, the lagged loads, the torques;
        zero where not given) and return ``opts`` with the fresh-start flag cleared."""
        nf, fl, w = self._nf, self.friction_joint_names, self._w
        mode = int(opts[0])
        # an argument the mode does not read would be ignored without a word: refused, naming the mode
        unread = [(name, why) for name, x, why in (
            ("bristle", bristle, "the LuGre bristle states are read only with friction on"),
            ("previous_loads", previous_loads, "the lagged loads are read only with mode='lagged'"),
            ("initial_torque", initial_torque, "the loop's start is read only with friction on"))
            if x is not None and (mode == _fr.OFF or (name == "previous_loads" and mode != _fr.LAGGED))]
        if unread:
            raise ModelError(f"{unread[0][0]}: {unread[0][1]}, not with mode={self._mode_name(mode)!r}; leave it out")
        if bristle is not None and not np.any(self.model.fr_law == _fr.LUGRE):
            raise ModelError("bristle: no friction joint of this robot has the LuGre law (the only one with bristle "
                             "states); leave it out")
        w.fzb[:] = 0.0 if bristle is None else check_vector(bristle, nf, "bristle", fl)
        if previous_loads is None:
            w.fWprev[:] = 0.0
        else:
            _refuse_non_real(previous_loads, f"{nf} x 6 real numbers", "previous_loads")
            if np.shape(previous_loads) == (nf, 6):
                previous_loads = np.asarray(previous_loads, float).ravel()
            w.fWprev[:] = check_vector(previous_loads, 6 * nf, "previous_loads (n_friction x 6)").reshape(nf, 6)
        w.fT[:] = 0.0
        if initial_torque is not None:
            if np.ndim(initial_torque) != 1 or np.size(initial_torque) != nf:
                raise ModelError(f"initial_torque: expected {nf} friction torques (one per friction joint), got shape "
                                 f"{np.shape(initial_torque)}")
            w.fT[:] = check_vector(initial_torque, nf, "initial_torque (one friction torque per friction joint)", fl)
        opts = opts.copy()
        opts[_arena.OPT_FRESH] = 0.0
        return opts

    def prescribed_dynamics(self, q, v, u=None, accelerations: dict | None = None, friction: str = "off",
                            tol: float = 1e-12) -> dict:
        """Forward dynamics with the coordinates of ``accelerations`` (``{v label: y_ddot}``, rad/s^2
        or m/s^2) imposed: the hybrid problem of a joint motion (dynamics/prescribed.py). Returns a
        dict: ``vdot`` (the imposed entries hold to 1e-13 of their scale) and ``force``, ``{label:
        generalized force (N m or N) that imposes it}``, besides ``u``. ``friction``: ``"off"`` or
        ``"implicit"`` (the load-friction loop inside every Newton step)."""
        from flexspace.dynamics.prescribed import prescribed, prescribed_solve

        q, v, u = self._q(q), self._v(v), self._u(u).copy()
        tol = friction_tolerance("prescribed_dynamics: tol", tol)
        accelerations = {} if accelerations is None else accelerations
        if not isinstance(accelerations, dict):
            raise ModelError(f"prescribed_dynamics: accelerations must be a dict {{v label: rad/s^2 or m/s^2}}, "
                             f"not {type(accelerations).__name__}")
        for k, a in accelerations.items():
            if isinstance(a, (bool, str)) or not isinstance(a, (int, float, np.integer, np.floating)):
                raise ModelError(f"prescribed_dynamics: accelerations['{k}'] must be a real number, not {a!r}")
            refuse_huge(a, f"prescribed_dynamics: accelerations['{k}']")
            if not math.isfinite(a) or abs(a) > MAX_MAGNITUDE:
                raise ModelError(f"prescribed_dynamics: accelerations['{k}'] must be a finite number within "
                                 f"{MAX_MAGNITUDE:g}, not {a!r}")
        bad = [k for k in accelerations if k not in self.v_labels]
        if bad:
            raise ModelError(f"prescribed_dynamics: unknown coordinate(s) {bad} (v labels: {', '.join(self.v_labels)})")
        modes = {"implicit": _fr.IMPLICIT, "off": _fr.OFF}
        if not isinstance(friction, str) or friction not in modes:
            raise ModelError(f"prescribed_dynamics: friction must be 'off' or 'implicit', not {friction!r}")
        refuse_friction_without_joints(self, friction, "prescribed_dynamics: friction")
        labels = list(accelerations)
        p = prescribed([self.v_labels.index(k) for k in labels], self.nv)
        p.acc[:] = [float(accelerations[k]) for k in labels]
        if not np.all(np.isfinite(p.acc)):
            raise ModelError("prescribed_dynamics: accelerations must be finite")
        nf = self.model.fr_body.size
        w = self._w
        w.fT[:] = 0.0
        vdot = np.empty(self.nv)
        info = np.zeros(_fr.N_INFO)
        ok = prescribed_solve(self.model, w, q, v, u, np.zeros(nf), _fr.friction_options(modes[friction], tol, 50),
                              p, vdot, info)
        if not ok:
            why = ("Z is not positive definite" if info[_fr.INFO_STATUS] == _fr.NOT_SPD else
                   "Newton on the imposing forces stalled above the tolerance")
            raise NumericalError(f"prescribed motion could not be imposed at this state ({why})")
        return {"vdot": vdot, "force": dict(zip(labels, p.force.copy()))}

    def friction_torques(self, q, v, vdot, bristle=None) -> np.ndarray:
        """Friction torques (N m) the laws give for the reaction loads at accelerations
        ``vdot`` (slipping joints; one evaluation of the loop's right-hand side)."""
        W = self.reaction_wrenches(q, v, vdot)
        v = self._v(v)
        nf = self.model.fr_body.size
        if bristle is not None and not np.any(self.model.fr_law == _fr.LUGRE):
            raise ModelError("bristle: no friction joint of this robot has the LuGre law (the only one with bristle "
                             "states); leave it out")
        zb = np.zeros(nf) if bristle is None else check_vector(bristle, nf, "bristle", self.friction_joint_names)
        out = np.empty(nf)
        g = np.empty(6)
        for k in range(nf):
            par = self.model.fr_par[k]
            om = v[self.model.fr_v[k]]
            L = _fr.normal_load(par, W[self.model.fr_body[k]], g)
            out[k] = -_fr.slip_coefficient(self.model.fr_law[k], par, om, zb[k]) * L - par[FR_VISC] * om
        return out

    def friction_actuation(self) -> np.ndarray:
        """``B_f`` (nv x n_friction): where each friction torque acts in v."""
        B = np.zeros((self.nv, self.model.fr_body.size))
        for k, iv in enumerate(self.model.fr_v):
            B[iv, k] = 1.0
        return B

    # ------------------------------------------------------------------ diagnostics
    def momentum(self, q, v):
        """``(p, h_c)``: linear momentum (kg m/s) and angular momentum about the system
        mass centre (kg m^2/s), absolute frame."""
        q, v = self._q(q), self._v(v)
        _sys.body_terms(self.model, self._w, q, v)
        p, h, _, _ = _diag.momentum_com(self.model, self._w, q)
        return p, h

    def momentum_batch(self, q, v) -> np.ndarray:
        """:meth:`momentum` for every row of ``q`` (N x nq) and ``v`` (N x nv): N x 6, the linear momentum
        (kg m/s) then the angular momentum about the system mass centre (kg m^2/s), absolute frame. A
        non-finite row or a zero quaternion is named by its row (``q[3][7:11] ...``)."""
        Q = self._batch(q, self.nq, "q")
        V = self._batch(v, self.nv, "v", Q.shape[0])
        bad = ~(np.isfinite(Q).all(axis=1) & np.isfinite(V).all(axis=1))
        for s, _ in self._quaternions:
            bad |= np.einsum("ij,ij->i", Q[:, s:s + 4], Q[:, s:s + 4]) < 1e-18
        for r in np.flatnonzero(bad)[:1]:
            self._q(Q[r], f"q[{r}]"), self._v(V[r], f"v[{r}]")
        return self._momenta(Q, V)

    def _momenta(self, Q, V, budget: float | None = None):
        """The rows of :meth:`momentum_batch` (checked: finite, no zero quaternion); None when ``budget``
        (s) is given and they would take longer (measured on the first 100 rows)."""
        m, w = self.model, self._w
        out = np.empty((len(Q), 6))
        t0 = time.perf_counter()
        for k in range(len(Q)):
            _sys.body_terms(m, w, Q[k], V[k])
            p, h, _, _ = _diag.momentum_com(m, w, Q[k])
            out[k, :3], out[k, 3:] = p, h
            if budget is not None and k == 99 and (time.perf_counter() - t0) / 100 * len(Q) > budget:
                return None
        return out

    def body_momenta(self, q, v):
        """Per tree body: linear momentum (n_bodies x 3, kg m/s) and angular momentum about
        the system mass centre (n_bodies x 3, kg m^2/s); they sum to :meth:`momentum`."""
        q, v = self._q(q), self._v(v)
        _sys.body_terms(self.model, self._w, q, v)
        rc = _diag.momentum_com(self.model, self._w, q)[2]
        nb = len(self.bodies)
        p, h = np.empty((nb, 3)), np.empty((nb, 3))
        _diag.body_momenta(self.model, self._w, rc, p, h)
        return p, h

    def center_of_mass(self, q) -> np.ndarray:
        """System mass centre (m, absolute frame)."""
        q = self._q(q)
        _sys.body_terms(self.model, self._w, q, np.zeros(self.nv))
        return _diag.momentum_com(self.model, self._w, q)[2]

    @property
    def total_mass(self) -> float:
        """Total mass (kg)."""
        return float(self.model.mass.sum())

    def energy(self, q, v) -> dict:
        """Energies (J): ``kinetic``, ``joint_elastic``, ``modal_elastic``, ``gravity`` and ``total``."""
        q, v = self._q(q), self._v(v)
        _sys.body_terms(self.model, self._w, q, v)
        ke, ej, em, eg = _diag.energies(self.model, self._w, q, v)
        return {"kinetic": ke, "joint_elastic": ej, "modal_elastic": em, "gravity": eg,
                "total": ke + ej + em + eg}

    def dissipation(self, q, v) -> float:
        """Power (W) dissipated by joint and modal damping at this state."""
        return float(_diag.dissipation_rate(self.model, self._q(q), self._v(v)))

    def qdot(self, q, v) -> np.ndarray:
        """Coordinate rates ``q_dot`` from speeds ``v`` (quaternion rate for a free body)."""
        from flexspace.dynamics.kinematics import coordinate_rates

        out = np.empty(self.nq)
        coordinate_rates(self.model, self._q(q), self._v(v), out)
        return out


def is_urdf(path) -> bool:
    """Whether ``path`` names a URDF file: a ``.urdf`` suffix, or an XML file (``.xml``, or one that starts
    with ``<``) rather than TOML."""
    p = Path(path)
    if p.suffix.lower() in (".urdf", ".xml"):
        return True
    if p.suffix.lower() == ".toml" or not p.is_file():
        return False
    try:
        with open(p, "rb") as f:
            head = f.read(256).lstrip(b"\xef\xbb\xbf \t\r\n")
    except OSError:
        return False
    return head.startswith(b"<")


def load_robot(path, overlay=None) -> Robot:
    """Load and validate a robot file: a flexspace TOML file, or a URDF file (``.urdf``) with an optional
    ``overlay`` (a TOML file or a dict: flexible links and joints, the base; docs/urdf.md). The notes of a
    URDF import (dropped frames, what is not modelled) are in ``robot.description.notes``; dropped links
    are also reported as a ``UserWarning``."""
    if not isinstance(path, (str, Path)) and not hasattr(path, "__fspath__"):
        raise ModelError(f"load_robot: path must be a file path (str or Path), got {type(path).__name__}")
    for what, p in (("robot", path), ("overlay", overlay)):  # Path('') would be '.', the current directory
        if isinstance(p, str) and not p.strip():
            raise ModelError(f"{what}: an empty path ({p!r}); give " + (
                "a robot file (.toml or .urdf), or flexspace.preset(name) for a packaged robot" if what == "robot"
                else "the overlay's TOML file, a dict, or None for no overlay"))
    if is_urdf(path):
        from flexspace.model.urdf import load_urdf_description

        desc = load_urdf_description(path, overlay)
        dropped = [n for n in desc.notes if " dropped: " in n]
        if dropped:
            import warnings

            warnings.warn(f"{path}: " + "; ".join(dropped), UserWarning, stacklevel=2)
        return Robot(desc)
    if overlay is not None:
        raise ModelError(f"{path}: an overlay is for URDF files (flexible links and joints on a URDF robot); "
                         "a flexspace TOML file says it all itself")
    if not Path(path).exists() and _is_preset_name(str(path)):
        raise ModelError(f"{path}: file not found; '{path}' is a packaged robot: flexspace.preset('{path}')")
    return Robot(load_description(path))


def _is_preset_name(name: str) -> bool:
    try:
        preset_path(name)
    except ModelError:
        return False
    return True


def preset(name: str = "paper") -> Robot:
    """A packaged robot: ``"paper"`` is the paper's FLFJ space robot (issue #2 values)."""
    if not isinstance(name, str):
        raise ModelError(f"preset: name must be a preset name (str), got {type(name).__name__}")
    return Robot(load_description(preset_path(name)))


def robot_from_dict(data: dict, source: str = "<dict>", base_dir: str | Path | None = None) -> Robot:
    if not isinstance(data, dict):
        raise ModelError(f"robot_from_dict: data must be a dict (a robot file as read from its TOML), not "
                         f"{type(data).__name__}")
    if base_dir is not None and not isinstance(base_dir, (str, Path)):
        raise ModelError(f"robot_from_dict: base_dir must be a directory path or None, not {type(base_dir).__name__}")
    """Build a robot from the parsed content of a robot file."""
    return Robot(description_from_dict(data, source, Path(base_dir) if base_dir else None))
