"""System modes of the whole robot at a pose: natural frequencies, damping ratios, mode shapes.

About a pose ``q`` at rest (``v = 0``, no inputs) the equations of motion (eq. 97),
``Z(q) y_ddot = z(q, v) + f_s(q, v) + f_e``, linearise to

    Z(q) dy_ddot + C dy_dot + K dy = 0,   K = -d(z + f_s)/dq |_(v=0),   C = -d(z + f_s)/dv |_(v=0)

on the tangent space of q (the speeds' coordinates: a free base's orientation enters by its rotation
vector, not its quaternion). ``Z`` is the system mass matrix (the robot's own, eq. 96). K holds the
links' modal stiffness and the Spong joints' springs (plus the load stiffness of gravity and constant
loads when the robot has them); C holds modal and joint damping. Both are taken from the robot's own
bias forces: at ``v = 0`` without gravity and loads those are linear in q (``K_a a`` and ``k theta+``)
or, on stiffened beams, cubic in their modal coordinates (the curvature's quartic energy), and
quadratic in v everywhere, so the differences used here are exact to round-off (the step is large;
the rest is cancelled; a cubic coordinate takes a Richardson pair of central differences). With
gravity or loads K is a central difference with a small step
(about 1e-8 relative), and the pose is in general not an equilibrium: the modes are then those of the
frozen linearisation, and :attr:`SystemModes.notes` says so.

The joints (``joints=``):

- ``"locked"`` (default): every drive holds its motor-side coordinate (a servo much stiffer than the
  structure: the rotor of a Spong joint is fixed, its spring stays; a rigid joint is welded). A
  free-floating robot then has exactly six rigid-body modes.
- ``"free"``: no drive holds anything; each joint adds one zero-frequency mode (the rotor and its
  link turning together).

Rigid-body modes are those with ``omega^2`` below ``rigid_tol`` times the largest; they are reported
with frequency 0 and checked against the count expected (6 per free body, plus one per joint when
free). Damped natural frequencies and damping ratios come from the first-order eigenproblem of the
same (K, C, Z), matched to the undamped modes by their shapes.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from flexspace.errors import ModelError, NumericalError
from flexspace.model.compiled import FREE
from flexspace.robot import Robot


@dataclass
class SystemModes:
    """Modes of the linearised robot at one pose (``q``); arrays over the modes, lowest first.

    ``omega`` (rad/s) and ``frequency_hz`` are the undamped natural frequencies (0 for rigid-body
    modes); ``damped_omega`` (rad/s, natural frequency |lambda| of the damped mode) and
    ``damping_ratio`` come from the damped eigenproblem (NaN where a mode is overdamped or rigid).
    ``shapes`` (nv x n_modes): mass-normalised (``phi^T Z phi = 1``) in the speeds' coordinates
    (``robot.v_labels``); held coordinates are 0. ``rigid``: True for the rigid-body modes.
    ``strain_share`` (n_modes x len(``springs``)): the fraction of each flexible mode's strain energy
    in each spring (a joint spring or a link's modal stiffness), which names what deforms.
    """

    q: np.ndarray
    omega: np.ndarray
    frequency_hz: np.ndarray
    damped_omega: np.ndarray
    damping_ratio: np.ndarray
    shapes: np.ndarray
    rigid: np.ndarray
    labels: list
    springs: list
    strain_share: np.ndarray
    K: np.ndarray = field(repr=False)
    C: np.ndarray = field(repr=False)
    Z: np.ndarray = field(repr=False)
    held: list = field(default_factory=list)
    notes: list = field(default_factory=list)

    @property
    def flexible(self) -> np.ndarray:
        """Indices of the flexible (non-rigid) modes, lowest first."""
        return np.flatnonzero(~self.rigid)

    def dominant(self, k: int) -> str:
        """What deforms most in mode ``k``: the spring with the largest strain-energy share."""
        n = self.rigid.size
        if isinstance(k, (bool, np.bool_)) or not isinstance(k, (int, np.integer)) or not 0 <= k < n:
            raise ModelError(f"dominant: k must be a mode index, an integer in 0..{n - 1} (modes lowest first), "
                             f"got {k!r}")
        if self.rigid[k] or not self.springs:
            return "rigid-body"
        s = self.strain_share[k]
        j = int(np.argmax(s))
        return f"{self.springs[j]} {100 * s[j]:.0f} %"

    def table(self, count: int | None = None) -> str:
        """Markdown table of the flexible modes (at most ``count``)."""
        if count is not None and (isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1):
            raise ModelError(f"table: count must be an integer >= 1 (or None for all), got {count!r}")
        rows = ["| mode | f (Hz) | damped f (Hz) | damping ratio | largest strain energy |", "|---|---|---|---|---|"]
        idx = self.flexible[:count] if count else self.flexible
        for n, k in enumerate(idx, 1):
            rows.append(f"| {n} | {self.frequency_hz[k]:.6g} | {self.damped_omega[k] / 2 / np.pi:.6g} | "
                        f"{self.damping_ratio[k]:.4g} | {self.dominant(k)} |")
        n_rigid = int(self.rigid.sum())
        rows.append("")
        rows.append(f"{n_rigid} rigid-body mode{'s' if n_rigid != 1 else ''} (frequency 0); "
                    f"held coordinates: {', '.join(self.held) or 'none'}.")
        return "\n".join(rows + self.notes)


def tangent_map(robot: Robot):
    """Per speed coordinate k of v: how a step along it changes q. Returns (kind, index) pairs:
    ``("q", i)`` adds the step to q[i]; ``("pos", i)`` likewise (a free body's position, absolute
    frame); ``("rot", (i, axis))`` turns the free body's quaternion at q[i:i+4] by the step about the
    absolute ``axis`` (flexspace's angular speeds are absolute-frame)."""
    m = robot.model
    out = [None] * robot.nv
    for i in range(len(robot.bodies)):
        qs, vs = int(m.qstart[i]), int(m.vstart[i])
        if m.jtype[i] == FREE:
            for a in range(3):
                out[vs + a] = ("q", qs + a)
                out[vs + 3 + a] = ("rot", (qs + 3, a))
            n_rest, q0, v0 = int(m.ns[i]), qs + 7, vs + 6
        else:
            n_rest, q0, v0 = int(m.nj[i]) + int(m.ns[i]), qs, vs
        for c in range(n_rest):
            out[v0 + c] = ("q", q0 + c)
    return out


def quaternion_product(a, b):
    """``a * b`` (scalar first)."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def retract(q, kind, h: float) -> np.ndarray:
    """``q`` moved by ``h`` along one tangent direction of :func:`tangent_map`."""
    q = np.array(q, float)
    what, i = kind
    if what == "q":
        q[i] += h
    else:
        i0, a = i
        e = np.zeros(3)
        e[a] = np.sin(h / 2)
        q[i0:i0 + 4] = quaternion_product(np.array([np.cos(h / 2), *e]), q[i0:i0 + 4])
    return q


def stiffness_damping(robot: Robot, q) -> tuple[np.ndarray, np.ndarray, bool]:
    """``K = -d(z + f_s)/dq`` and ``C = -d(z + f_s)/dv`` at ``(q, v = 0)`` (nv x nv, SI), and whether K
    is exact (no gravity, no constant loads: the bias forces are then linear in q at rest)."""
    m = robot.model
    exact = not (np.any(m.gravity) or m.load_body.size)
    nv = robot.nv
    v0 = np.zeros(nv)
    K = np.empty((nv, nv))
    C = np.empty((nv, nv))
    h_q = 0.1 if exact else 1e-5  # linear: any step; else balance truncation and round-off

    def bias(qq, vv):  # z + f_s: minus the inverse dynamics at zero acceleration (O(n), no Z formed)
        return -robot.inverse_dynamics(qq, vv, v0)

    b0 = bias(q, v0) if exact else None
    cubic = np.zeros(nv, bool)  # modal speeds of beams with the curvature's quartic energy
    for i in range(len(robot.bodies)):
        if m.nEc[i]:
            a0 = int(m.vstart[i] + m.nj[i])
            cubic[a0:a0 + int(m.ns[i])] = True

    def central(kind, h):
        return (bias(retract(q, kind, -h), v0) - bias(retract(q, kind, h), v0)) / (2 * h)

    for k, kind in enumerate(tangent_map(robot)):
        if exact and cubic[k]:  # a cubic polynomial along the line: D(h) = K + c h^2, Richardson is exact
            K[:, k] = (4.0 * central(kind, h_q) - central(kind, 2 * h_q)) / 3.0
        elif exact:  # linear in q: the one-sided difference is exact too
            K[:, k] = (b0 - bias(retract(q, kind, h_q), v0)) / h_q
        else:
            K[:, k] = central(kind, h_q)
        e = np.zeros(nv)
        e[k] = 1.0  # quadratic in v: the central difference is exact for any step
        C[:, k] = (bias(q, -e) - bias(q, e)) / 2.0
    return K, C, exact


def _springs(robot: Robot):
    """(name, v indices) of every spring the strain energy can sit in: each Spong joint's spring
    and each flexible body's modal stiffness."""
    m = robot.model
    out = [(f"{j.name} spring", [j.deflection_v]) for j in robot.joints if j.flexible]
    for i, name in enumerate(robot.bodies):
        s = int(m.ns[i])
        if s:
            v0 = int(m.vstart[i]) + (6 if m.jtype[i] == FREE else int(m.nj[i]))
            out.append((f"{name} bending", list(range(v0, v0 + s))))
    return out


def system_modes(robot: Robot, q=None, joints: str = "locked", rigid_tol: float = 1e-9) -> SystemModes:
    """The modes of ``robot`` at pose ``q`` (default the zero configuration), with the drives
    ``joints = "locked" | "free"`` (module docstring). Frequencies in rad/s and Hz."""
    from scipy import linalg

    from flexspace.analysis import checks

    if not isinstance(joints, str) or joints not in ("locked", "free"):
        raise ModelError(f"system_modes: joints must be 'locked' or 'free', got {joints!r}")
    try:
        tol = checks.number(rigid_tol, "system_modes: rigid_tol")
    except ModelError:
        tol = float("nan")
    if not (np.isfinite(tol) and 0 < tol < 1):
        raise ModelError(f"system_modes: rigid_tol must be a number in (0, 1), got {checks.shown(rigid_tol)}")
    rigid_tol = tol
    q = checks.operating_q(robot, q)
    nv = robot.nv
    Z = robot.mass_matrix(q)
    K, C, exact = stiffness_damping(robot, q)
    notes = checks.deflection_notes(robot, q)
    if not exact:
        notes.append("Note: the robot has gravity or constant loads; K includes their load stiffness by central "
                     "differences, and the pose need not be an equilibrium (frozen linearisation).")
    held_v = [j.motor_v for j in robot.joints] if joints == "locked" else []
    keep = np.array([k for k in range(nv) if k not in held_v], dtype=int)
    if keep.size == 0:
        raise ModelError(f"system_modes: with the drives {joints}, no coordinate of the robot is left to move "
                         "(every one is a locked drive); use joints='free'")
    Zr, Kr, Cr = Z[np.ix_(keep, keep)], K[np.ix_(keep, keep)], C[np.ix_(keep, keep)]
    if not (np.all(np.isfinite(Kr)) and np.all(np.isfinite(Cr))):
        raise NumericalError("system_modes: the stiffness or damping matrix is not finite at this pose (the modal "
                             "coordinates or angles of q are so large that the forces overflow)")
    try:
        if np.abs(Kr - Kr.T).max() <= 1e-9 * max(np.abs(Kr).max(), 1e-300):
            Kr = 0.5 * (Kr + Kr.T)
            w2, X = linalg.eigh(Kr, Zr)
        else:  # load stiffness of non-conservative loads: not symmetric
            w2, X = linalg.eig(Kr, Zr)
            w2, X = w2.real, X.real
            o = np.argsort(w2)
            w2, X = w2[o], X[:, o]
            X = X / np.sqrt(np.einsum("ik,ij,jk->k", X, Zr, X))[None, :]
    except (np.linalg.LinAlgError, linalg.LinAlgError):  # Z not positive definite: say which coordinates
        checks.refuse_singular(robot, Zr, keep, "q", f"system_modes (drives {joints})", q)
        raise NumericalError(f"system_modes: the eigenproblem failed at this pose (drives {joints}): the mass "
                             "matrix is not positive definite here") from None
    scale = max(np.abs(w2).max(), 1e-300)
    rigid = np.abs(w2) <= rigid_tol * scale
    n_free_bodies = int(np.sum(robot.model.jtype == FREE))
    expected = 6 * n_free_bodies + (len(robot.joints) if joints == "free" else 0)
    if int(rigid.sum()) != expected:
        notes.append(f"Note: {int(rigid.sum())} modes below rigid_tol x the largest omega^2, where {expected} "
                     "rigid-body modes were expected (a mechanism, or a very soft spring).")
    if np.any(w2[~rigid] < 0):
        notes.append(f"Note: {int(np.sum(w2[~rigid] < 0))} modes have negative stiffness (unstable pose); "
                     "their frequency is reported as -sqrt(|omega^2|).")
    omega = np.where(rigid, 0.0, np.sign(w2) * np.sqrt(np.abs(w2)))
    shapes = np.zeros((nv, keep.size))
    shapes[keep] = X

    # damped: first-order form, modes matched to the undamped ones by their shapes (Z-weighted MAC)
    n = keep.size
    cond = np.linalg.cond(Zr)
    if cond > 1e12:
        notes.append(f"Note: the mass matrix is nearly singular (condition number {cond:.1e}): a body has "
                     "(almost) no inertia about some axis, e.g. a beam line about its own axis.")
    with warnings.catch_warnings():  # the condition number is reported above
        warnings.simplefilter("ignore", linalg.LinAlgWarning)
        try:
            Zi_K, Zi_C = linalg.solve(Zr, Kr, assume_a="pos"), linalg.solve(Zr, Cr, assume_a="pos")
        except (np.linalg.LinAlgError, linalg.LinAlgError):  # Z not positive definite: say which coordinates
            checks.refuse_singular(robot, Zr, keep, "q", f"system_modes (drives {joints})", q)
            raise NumericalError(f"system_modes: the mass matrix is not positive definite at this pose (drives "
                                 f"{joints})") from None
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Zi_K, -Zi_C]])
    lam, Y = linalg.eig(A)
    Yd = Y[:n]
    d_omega = np.full(n, np.nan)
    zeta = np.full(n, np.nan)
    cand = np.flatnonzero(lam.imag > 0)
    used = set()
    for k in np.flatnonzero(~rigid):
        best, best_mac = -1, 0.0
        phi = X[:, k]
        for j in cand:
            if j in used:
                continue
            y = Yd[:, j]
            mac = abs(phi @ Zr @ y) ** 2 / ((phi @ Zr @ phi) * np.real(np.conj(y) @ Zr @ y))
            if mac > best_mac:
                best, best_mac = j, mac
        if best >= 0 and best_mac > 0.5:
            used.add(best)
            d_omega[k] = abs(lam[best])
            zeta[k] = -lam[best].real / abs(lam[best])

    springs = _springs(robot)
    share = np.zeros((n, len(springs)))
    for k in np.flatnonzero(~rigid):
        phi = shapes[:, k]
        e = np.array([phi[idx] @ K[np.ix_(idx, idx)] @ phi[idx] for _, idx in springs])
        tot = e.sum()
        share[k] = e / tot if tot > 0 else 0.0
    return SystemModes(q=q, omega=omega, frequency_hz=omega / (2 * np.pi), damped_omega=d_omega,
                       damping_ratio=zeta, shapes=shapes, rigid=rigid, labels=list(robot.v_labels),
                       springs=[s for s, _ in springs], strain_share=share, K=K, C=C, Z=Z,
                       held=[robot.v_labels[k] for k in held_v], notes=notes)


def pose(robot: Robot, angles: dict | None = None, q=None) -> np.ndarray:
    """The configuration with the named joints' motor-side angles set (rad; deflections 0)."""
    from flexspace.analysis import checks

    q = checks.operating_q(robot, q)
    names = {j.name: j for j in robot.joints}
    if angles is not None and not isinstance(angles, dict):
        raise ModelError(f"pose: angles must be a dict {{joint name: angle in rad}}, not {type(angles).__name__}")
    for name, value in (angles or {}).items():
        if name not in names:
            raise ModelError(f"unknown joint '{name}' (joints: {', '.join(names)})")
        value = checks.angle(value, f"joint '{name}': angle")
        q[int(robot.model.qstart[names[name].motor])] = value
    return q


@dataclass
class ModeSweep:
    """Flexible-mode frequencies (Hz) of the robot as one joint moves: ``frequency_hz`` (n_angles x
    count), at the joint angles ``angles`` (rad) of joint ``joint``; NaN where fewer modes exist."""

    joint: str
    angles: np.ndarray
    frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    dominant: list  # per angle, per mode: what deforms most
    joints: str = "locked"  # the drives: "locked" or "free"

    def table(self) -> str:
        n = self.frequency_hz.shape[1]
        rows = [f"| {self.joint} (deg) | " + " | ".join(f"f{k + 1} (Hz)" for k in range(n)) + " |",
                "|---" * (n + 1) + "|"]
        for a, f in zip(self.angles, self.frequency_hz):
            rows.append(f"| {np.degrees(a):.4g} | " + " | ".join(f"{x:.5g}" for x in f) + " |")
        return "\n".join(rows)


MAX_SWEEP_POSES = 2000  # as the CLI's --sweep


def mode_sweep(robot: Robot, joint: str, angles, count: int | None = None, q=None, joints: str = "locked",
               progress=None) -> ModeSweep:
    """The first ``count`` flexible modes (default: 8, or all the robot has if fewer) at every angle
    (rad) of ``joint``'s motor-side coordinate, the other coordinates as in ``q`` (default zero).
    ``progress``: a callable ``progress(poses_done, poses)`` called after each pose."""
    from flexspace.analysis import checks

    if progress is not None and not callable(progress):
        raise ModelError(f"mode_sweep: progress must be a callable progress(done, total) or None, not "
                         f"{type(progress).__name__}")
    if progress is not None:
        import inspect

        try:
            inspect.signature(progress).bind(1, 1)
        except TypeError:
            raise ModelError("mode_sweep: progress must take two arguments, progress(poses_done, poses)") from None
        except ValueError:  # a builtin without a signature: called as it is
            pass
    names = [j.name for j in robot.joints]
    if not isinstance(joint, str) or joint not in names:
        raise ModelError(f"mode_sweep: joint: unknown joint {joint!r} (joints: {', '.join(names)})")
    if angles is None:
        raise ModelError("mode_sweep: angles must be a non-empty list of finite numbers (rad)")
    angles = checks.angles(angles, "mode_sweep: angles")
    if angles.size == 0:
        raise ModelError("mode_sweep: angles must be a non-empty list of finite numbers (rad)")
    if count is not None and not (isinstance(count, (int, np.integer)) and not isinstance(count, bool) and count >= 1):
        raise ModelError(f"mode_sweep: count must be a positive integer, got {count!r}")
    if angles.size > MAX_SWEEP_POSES:
        raise ModelError(f"mode_sweep: {angles.size} poses, at most {MAX_SWEEP_POSES} (each is an eigenproblem)")
    first = system_modes(robot, pose(robot, {joint: angles[0]}, q), joints=joints)
    n_flex = int((~first.rigid).sum())
    if n_flex == 0:
        raise ModelError(f"mode_sweep: the robot has no flexible modes (drives {joints}): nothing to follow")
    count = min(8, n_flex) if count is None else count
    if count > n_flex:
        raise ModelError(f"mode_sweep: count = {count}, but the robot has {n_flex} flexible modes "
                         f"(drives {joints}); ask for at most {n_flex}")
    F = np.full((angles.size, count), np.nan)
    D = np.full((angles.size, count), np.nan)
    dom = []
    for a, ang in enumerate(angles):
        sm = first if a == 0 else system_modes(robot, pose(robot, {joint: ang}, q), joints=joints)
        idx = sm.flexible[:count]
        F[a, :idx.size] = sm.frequency_hz[idx]
        D[a, :idx.size] = sm.damping_ratio[idx]
        dom.append([sm.dominant(k) for k in idx])
        if progress is not None:
            progress(a + 1, angles.size)
    return ModeSweep(joint, angles, F, D, dom, joints)
