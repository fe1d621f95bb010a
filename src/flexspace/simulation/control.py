"""Trajectory-tracking controllers (paper §3.2, eqs. 103-106) and tracking metrics.

Controllers are sampled every control cycle ``control_dt`` (default 0.05 s, the paper's) and
their output is held between samples (zero-order hold) while the plant integrates with its
own step (driver.simulate). Each returns generalized forces ``u`` (length nv), saturated
per entry by ``limits``.

All computed-torque laws here are one formula: choose the accelerations ``a_C`` of a set of
coordinates ``C`` and apply forces on ``C`` only,

    u_C = [(Z^-1)_CC]^-1 (a_C - [Z^-1 (z + f_s + f_f)]_C)

which gives ``y_ddot_C = a_C`` exactly (collocated partial feedback linearisation). With
``C`` = every coordinate it is the paper's eq. 104, ``u = Z a - z - f_f``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from flexspace.errors import ModelError
from flexspace.model.compiled import FREE
from flexspace.model.schema import MAX_MAGNITUDE, refuse_masked_or_huge, refuse_non_real
from flexspace.simulation.trajectory import as_trajectory


def _quaternions(x, name: str, nonzero: bool = True) -> np.ndarray:
    """``x`` as float quaternions (scalar first, last axis of 4): real, finite numbers (not text or
    booleans), and none of norm 0 with ``nonzero`` (it is no attitude: its rotation would be NaN or
    the identity without a word). ModelError naming ``name``."""
    refuse_non_real(x, "quaternions of 4 real numbers (w, x, y, z)", name)
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"{name}: expected a quaternion of 4 numbers (w, x, y, z), got {type(x).__name__}") from None
    if a.ndim == 0 or a.shape[-1] != 4:
        raise ModelError(f"{name}: expected a quaternion of 4 numbers (w, x, y, z), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ModelError(f"{name}: a quaternion must be finite, got {a[~np.isfinite(a)].ravel()[0]}")
    if nonzero and np.any(np.linalg.norm(a, axis=-1) < 1e-12):
        raise ModelError(f"{name}: a quaternion of norm 0 is no attitude; give a unit quaternion (w = 1 for no rotation)")
    return a


def quat_multiply(a, b):
    """Hamilton product of scalar-first quaternions."""
    a, b = _quaternions(a, "quat_multiply: a", nonzero=False), _quaternions(b, "quat_multiply: b", nonzero=False)
    if a.shape != (4,) or b.shape != (4,):
        raise ModelError(f"quat_multiply: one quaternion each (shape (4,)), got shapes {a.shape} and {b.shape}")
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def attitude_error(q_desired, q):
    """Rotation vector (rad, absolute frame) taking attitude ``q`` to ``q_desired``."""
    q_desired, q = _quaternions(q_desired, "attitude_error: q_desired"), _quaternions(q, "attitude_error: q")
    if q.shape != (4,) or q_desired.shape != (4,):
        raise ModelError(f"attitude_error: one quaternion each (shape (4,)), got shapes {q_desired.shape} and {q.shape}")
    qc = np.array([q[0], -q[1], -q[2], -q[3]]) / np.linalg.norm(q)
    d = quat_multiply(q_desired, qc)
    if d[0] < 0:
        d = -d
    s = np.linalg.norm(d[1:])
    if s < 1e-12:
        return 2.0 * d[1:]
    return 2.0 * np.arctan2(s, d[0]) * d[1:] / s


def euler_xyz(q):
    """Roll-pitch-yaw angles (rad) of attitude ``q`` (rotations about fixed X, Y, Z)."""
    q = _quaternions(q, "euler_xyz: q")
    w, x, y, z = q.T / np.linalg.norm(q, axis=-1).T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1, 1))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


@dataclass
class Groups:
    """Coordinate groups of a robot: indices in v."""

    base_translation: list
    base_rotation: list
    motor: list  # motor-side coordinate of every joint (theta-, or theta of a rigid joint)
    deflection: list  # theta+ of flexible joints
    modes: list  # every modal coordinate (Robot.modal_v)

    @classmethod
    def of(cls, robot):
        m = robot.model
        bt, br = [], []
        for i in range(len(robot.bodies)):
            if m.jtype[i] == FREE:
                s = int(m.vstart[i])
                bt += [s, s + 1, s + 2]
                br += [s + 3, s + 4, s + 5]
        motor = [j.motor_v for j in robot.joints]
        defl = [j.deflection_v for j in robot.joints if j.flexible]
        return cls(bt, br, motor, defl, robot.modal_v)  # every shape of a basis, interface shapes too


# gains per group as (K_P in 1/s^2, K_D in 1/s); the paper's lists have 19-20 entries for 22
# coordinates, so we take them per group (docs/control.md)
PAPER_GAINS = {"base_translation": (0.1, 0.01), "base_rotation": (0.1, 1.0), "motor": (15.0, 1.0),
               "deflection": (10.0, 1.0), "modes": (10.0, 1.0)}


def _finite(name, x, positive=False, scalar=False, ndim=1):
    """``x`` as a float array (a float with ``scalar``; at most ``ndim`` dimensions) of finite numbers >= 0
    (> 0 with ``positive``) within MAX_MAGNITUDE, or ModelError naming ``name``. Text, booleans and
    complex numbers are refused, not converted."""
    if isinstance(x, (str, bytes, bool)):
        raise ModelError(f"{name}: must be a number, got {x!r}")
    refuse_masked_or_huge(x, "real numbers", name)
    raw = np.asarray(x) if not isinstance(x, np.ndarray) else x
    if raw.dtype.kind not in "iuf":
        what = {"b": "booleans", "c": "complex numbers", "U": "text", "S": "text"}.get(raw.dtype.kind, type(x).__name__)
        raise ModelError(f"{name}: must be real numbers, got {what} {' '.join(repr(x).split())[:60]}")
    a = raw.astype(float)  # a copy: the caller's array may change later
    if scalar and a.ndim != 0:
        raise ModelError(f"{name}: must be one number, got shape {a.shape}")
    if a.ndim > ndim:
        raise ModelError(f"{name}: must have at most {ndim} dimension(s), got shape {a.shape}")
    if not np.all(np.isfinite(a)) or np.any(a <= 0 if positive else a < 0) or np.any(a > MAX_MAGNITUDE):
        raise ModelError(f"{name}: must be finite and {'> 0' if positive else '>= 0'} (at most {MAX_MAGNITUDE:g}), got "
                         f"{' '.join(repr(x).split())[:60]}")
    return float(a) if scalar else a


def _flag(name, x) -> bool:
    """``x`` as a bool; ModelError for anything else (``"no"`` is true to Python, not to a user)."""
    if not isinstance(x, (bool, np.bool_)):
        raise ModelError(f"{name}: must be True or False, not {x!r}")
    return bool(x)


class _Base:
    """Shared parts: desired state, gains, saturation, the collocated computed torque."""

    needs_friction = True

    def __init__(self, robot, trajectory, control_dt=0.05, limits=None, friction_compensation=True):
        from flexspace.simulation.driver import check_robot

        check_robot(robot)
        self.robot = robot
        if not callable(trajectory):
            raise ModelError(f"trajectory: expected a trajectory (flexspace.trajectory.Quintic, make(...), ...) or a "
                             f"function f(t) -> (q, q_dot, q_ddot), got {type(trajectory).__name__}")
        self.trajectory = trajectory = as_trajectory(trajectory, len(robot.joints))
        self.control_dt = _finite("control_dt", control_dt, positive=True, scalar=True)
        self.groups = Groups.of(robot)
        if limits is None:
            self.limits = np.full(robot.nv, np.inf)
        else:
            refuse_masked_or_huge(limits, "real numbers", "limits")
            lim = np.asarray(limits)
            if lim.dtype.kind not in "iuf":
                raise ModelError(f"limits: the saturation limits must be real numbers (N, N m; inf for none), got "
                                 f"{lim.dtype.name} {limits!r:.60}")
            if lim.ndim > 1 or lim.size not in (1, robot.nv):
                raise ModelError(f"limits: one value or {robot.nv} (one per entry of v: {', '.join(robot.v_labels[:3])}"
                                 f", ...), got shape {lim.shape}")
            self.limits = np.broadcast_to(lim.astype(float), (robot.nv,)).copy()
        if np.any(np.isnan(self.limits)) or np.any(self.limits < 0):
            raise ModelError(f"limits: the saturation limits must be >= 0 (N, N m; inf for none), got "
                             f"{self.limits[np.isnan(self.limits) | (self.limits < 0)][0]}")
        if not np.any(self.limits > 0):
            raise ModelError("limits: every saturation limit is 0: the controller would apply nothing (give the "
                             "largest force or torque of each entry of v, N or N m; inf for none)")
        self.friction_compensation = _flag("friction_compensation", friction_compensation)
        if np.ndim(trajectory.q0) != 1 or len(trajectory.q0) != len(robot.joints):
            raise ModelError(f"the trajectory has {len(trajectory.q0)} coordinates; the robot has "
                             f"{len(robot.joints)} joints")
        self.log = []  # (t, u) at every control sample
        self._t_last = -np.inf  # the last sample's time: a sample before it starts a new run (episode)

    def gains_per_unit_inertia(self) -> list[tuple[float, float]]:
        """The feedback law's largest ``(kp, kd)`` per unit inertia (1/s^2, 1/s): what sets how
        coarse its sampling period may be (assumptions.control_warnings). None here."""
        return []

    def _joint_pd_per_unit_inertia(self) -> list[tuple[float, float]]:
        """A motor-side PD ``kp_j, kd_j`` (N m/rad, N m s/rad) over the rotor's axial inertia: the
        inertia the collocated loop sees at high frequency, where the joint spring decouples the link."""
        J = self._rotor_inertias()
        if J.size == 0 or np.any(J <= 0):
            return []
        return [(float(np.max(self.kp_j / J)), float(np.max(self.kd_j / J)))]

    def _rotor_inertias(self) -> np.ndarray:
        """Each joint's rotor axial inertia (kg m^2), in joint order."""
        return np.array([self.robot.description.tree[j.motor].motor_inertia for j in self.robot.joints])

    def _gain_vectors(self, gains):
        kp = np.zeros(self.robot.nv)
        kd = np.zeros(self.robot.nv)
        for name, (p, d) in gains.items():
            idx = getattr(self.groups, name)
            kp[idx], kd[idx] = p, d
        return kp, kd

    def desired(self, t, q0_base):
        """Desired position error ``e``, rate error ``e_dot`` reference and feed-forward
        acceleration over v, for joint-angle trajectory and base held at its start."""
        th, thd, thdd, _ = self.trajectory(t)
        n = self.robot.nv
        pos, vel, acc = np.zeros(n), np.zeros(n), np.zeros(n)
        g = self.groups
        pos[g.motor], vel[g.motor], acc[g.motor] = th, thd, thdd
        return pos, vel, acc

    def _computed_torque(self, q, v, C, a_C, friction_force, exclude=None):
        """Forces on C giving y_ddot_C = a_C; ``exclude``: forces left out of the model's
        right-hand side (not cancelled)."""
        r = self.robot
        Z = r.mass_matrix(q)
        h = r.bias_forces(q, v)
        if exclude is not None:
            h = h - exclude
        if self.friction_compensation and friction_force is not None:
            h = h + friction_force
        Zi = np.linalg.inv(Z)
        free = Zi @ h
        u = np.zeros(r.nv)
        u[C] = np.linalg.solve(Zi[np.ix_(C, C)], a_C - free[C])
        return u

    def _start(self, t, q, v):
        """Check a call from Python (``q``, ``v`` of this robot) and, when ``t`` is before the last
        sample's time (a new run, episode, from the start), forget the last run: its log and the base
        pose held (which would otherwise be the first run's)."""
        r = self.robot
        q, v = r._q(q), r._v(v)
        t = float(t)
        if not np.isfinite(t):
            raise ModelError(f"t: must be a finite time (s), got {t}")
        if t < self._t_last:
            self.log = []
            self._base0 = None
        self._t_last = t
        return t, q, v

    def _finish(self, t, u):
        u = np.clip(u, -self.limits, self.limits)
        self.log.append((t, u.copy()))
        return u

    def feedback_law(self, cycle_dt: float, n_cycles: int):
        """This controller as arrays for the compiled loop (feedback.FeedbackLaw), sampled at
        ``k cycle_dt`` (s) for ``k < n_cycles``; None when a subclass changed ``__call__``
        without giving its law (the loop then calls it from Python every cycle)."""
        mro = type(self).__mro__
        if next(c for c in mro if "__call__" in c.__dict__) is not next(c for c in mro if "_law" in c.__dict__):
            return None
        r, g = self.robot, self.groups
        th, thd, thdd, _ = self.trajectory(np.arange(n_cycles) * cycle_dt)
        nv, nj = r.nv, len(r.joints)
        qs = r.model.qstart
        law = dict(ct=np.zeros(nv), kp=np.zeros(nv), kd=np.zeros(nv), exclude_springs=0, pd_kp=np.zeros(nj),
                   pd_kd=np.zeros(nj), wheel=np.zeros(4), friction_comp=0)
        law.update(self._law())
        law["ct"] = np.asarray(law["ct"], float)
        ints = lambda x: np.asarray(x, np.int64)  # noqa: E731
        from flexspace.simulation.feedback import FeedbackLaw

        FLAGS = ("exclude_springs", "friction_comp")

        return FeedbackLaw(
            traj=np.ascontiguousarray(np.stack([th, thd, thdd], axis=1)),
            motor_v=ints([j.motor_v for j in r.joints]), motor_q=ints([qs[j.motor] for j in r.joints]),
            defl_v=ints([j.deflection_v for j in r.joints if j.flexible]),
            defl_q=ints([qs[j.link] for j in r.joints if j.flexible]),
            mode_v=ints(g.modes), mode_q=ints([r.q_index(r.v_labels[iv]) for iv in g.modes]),
            base_v=g.base_translation[0] if g.base_translation else -1,
            limits=np.ascontiguousarray(self.limits, float),
            # contiguous, writable float arrays and int flags: one compiled signature for every controller
            **{k: (np.array(x, float, order="C") if np.ndim(x) else int(x) if k in FLAGS else x)
               for k, x in law.items()})

    def record_log(self, times, u, q_start):
        """After a compiled run: the (t, u) of every control sample, as calling it would log."""
        self.log = [(float(t), x.copy()) for t, x in zip(times, u)]
        self._base0 = np.asarray(q_start, float).copy()
        self._t_last = float(times[-1]) if len(times) else -np.inf  # a call from Python at t = 0 starts anew


class PaperComputedTorque(_Base):
    """The paper's computed-torque controller with friction compensation (eqs. 103-106):

        u = Z (y_ddot_d + K_D e_dot + K_P e) - z - f_s - f_f(t - dt_c)

    IDEALISED: it applies generalized forces to coordinates that have no actuator (the base
    and the joint deflections, and the modes if asked) as the paper does. ``controlled`` picks
    the coordinate groups (default as the paper: base and joints, i.e. base, motor and
    deflection coordinates); on a subset it is the collocated form of the module docstring.
    Desired values: joints follow the trajectory on their motor coordinate, deflections and
    modes 0, the base holds its initial position and attitude.
    """

    def __init__(self, robot, trajectory, control_dt=0.05, gains=None, controlled=("base", "joints"),
                 limits=None, friction_compensation=True):
        super().__init__(robot, trajectory, control_dt, limits, friction_compensation)
        g = dict(PAPER_GAINS)
        if gains is not None and not isinstance(gains, dict):
            raise ModelError(f"gains: must be a dict {{group: (kp, kd)}} (groups: {', '.join(PAPER_GAINS)}), not "
                             f"{type(gains).__name__}")
        gains = {} if gains is None else dict(gains)
        for name, kv in gains.items():
            if name not in PAPER_GAINS:
                raise ModelError(f"gains: unknown group {name!r} (groups: {', '.join(PAPER_GAINS)})")
            kv = _finite(f"gains.{name}", kv)
            if kv.shape != (2,):
                raise ModelError(f"gains.{name}: must be (kp, kd), got {kv.tolist()}")
            gains[name] = (float(kv[0]), float(kv[1]))
        g.update(gains)
        self.kp, self.kd = self._gain_vectors(g)
        expand = {"base": ["base_translation", "base_rotation"], "joints": ["motor", "deflection"],
                  "modes": ["modes"]}
        if isinstance(controlled, str):
            controlled = (controlled,)
        if not isinstance(controlled, (list, tuple)):
            raise ModelError(f"controlled: must be a group name or a list of them (base, joints, modes or one of "
                             f"{', '.join(PAPER_GAINS)}), not {type(controlled).__name__}")
        for c in controlled:
            if not isinstance(c, str) or (c not in expand and c not in PAPER_GAINS):
                raise ModelError(f"controlled: unknown group {c!r} (base, joints, modes or one of "
                                 f"{', '.join(PAPER_GAINS)})")
        if not controlled:
            raise ModelError("controlled: no group: the controller would apply nothing (give base, joints, modes)")
        names = [x for c in controlled for x in expand.get(c, [c])]
        for k, c in enumerate(controlled):  # ("joints", "joints"), or a group and one of its parts: a gain twice
            earlier = next((e for e in controlled[:k] if set(expand.get(e, [e])) & set(expand.get(c, [c]))), None)
            if earlier is not None:
                raise ModelError(f"controlled: {c!r} is controlled twice (it repeats {earlier!r} in "
                                 f"{list(controlled)}); give each group once")
        idle = [n for n in (gains or {}) if not getattr(self.groups, n)]
        if idle:  # a gain for the base of a fixed-base robot, for the modes of rigid links: it acts on nothing
            raise ModelError(f"gains.{idle[0]}: the group has no coordinate on this robot (a fixed base has no base "
                             "groups, rigid links no modes, rigid joints no deflections); leave it out")
        unread = [n for n in (gains or {}) if n not in names]
        if unread:  # the law acts only on the controlled groups: a gain elsewhere is never used
            raise ModelError(f"gains.{unread[0]}: the group is not controlled (controlled = {list(controlled)}); "
                             f"add it to controlled or leave the gain out")
        self.C = sorted(set(i for n in names for i in getattr(self.groups, n)))
        self._base0 = None

    def gains_per_unit_inertia(self) -> list[tuple[float, float]]:
        """Computed torque's gains act on the accelerations: already per unit inertia."""
        if not self.C:
            return []
        return [(float(np.max(self.kp[self.C])), float(np.max(self.kd[self.C])))]

    def __call__(self, t, q, v, friction_force=None):
        r = self.robot
        t, q, v = self._start(t, q, v)
        if self._base0 is None:
            self._base0 = q.copy()
        pos, vel, acc = self.desired(t, self._base0)
        e = np.zeros(r.nv)
        for k, j in enumerate(r.joints):
            e[j.motor_v] = pos[j.motor_v] - q[r.model.qstart[j.motor]]
            if j.flexible:
                e[j.deflection_v] = -q[r.model.qstart[j.link]]
        g = self.groups
        if g.base_translation:
            e[g.base_translation] = self._base0[0:3] - q[0:3]
            e[g.base_rotation] = attitude_error(self._base0[3:7], q[3:7])
        for iv in g.modes:
            e[iv] = -q[r.q_index(r.v_labels[iv])]
        edot = vel - v
        a = acc + self.kd * edot + self.kp * e
        C = self.C
        return self._finish(t, self._computed_torque(q, v, C, a[C], friction_force))

    def _law(self):
        ct = np.zeros(self.robot.nv)
        ct[self.C] = 1.0
        return dict(ct=ct, kp=self.kp, kd=self.kd, friction_comp=int(self.friction_compensation))


class RealisableComputedTorque(_Base):
    """Computed torque that real actuators can apply: only the joint drive torques act (on
    the motor-side coordinates); base, deflections and modes are internal dynamics.

    ``tau = tau_ff + K_P (theta_d - theta-) + K_D (theta_dot_d - theta_dot-) - f_f(t - dt_c)``:

    - ``tau_ff``: model feed-forward, the collocated computed torque (module docstring) that
      gives the motor coordinates the desired acceleration ``theta_ddot_d`` with the full
      flexible model, leaving the joint springs to carry the load (their force is not
      cancelled, so the rotors keep their physical inertia and the feedback stays passive);
    - motor-side PD (collocated, passive): it damps the links through the joint springs;
      per-joint gains default to ``kp_per_inertia``, ``kd_per_inertia`` times the rotor's axial
      inertia;
    - friction compensation from the previous control cycle (held torques of stuck joints
      are reactions, not disturbances, and are not compensated).

    Optional base attitude actuator (a reaction wheel, torque limited to ``wheel_limit`` N m)
    with PD gains ``wheel_gains`` on the base attitude. Collocated PD on a light rotor
    sampled at ``T`` needs ``K_D T / J_rotor < 2``: hence the servo-rate default cycle (1 ms;
    at the paper's 0.05 s these light rotors on k = 1200 N m/rad springs, 24 rad/s, cannot
    be damped by any sampled collocated law).
    """

    def __init__(self, robot, trajectory, control_dt=0.001, kp_per_inertia=None, kd_per_inertia=None,
                 kp=None, kd=None, limits=None, friction_compensation=True, reaction_wheel=False,
                 wheel_gains=None, wheel_limit=None):
        super().__init__(robot, trajectory, control_dt, limits, friction_compensation)
        J = self._rotor_inertias()
        for absolute, per in (("kp", "kp_per_inertia"), ("kd", "kd_per_inertia")):
            if locals()[absolute] is not None and locals()[per] is not None:  # the per-inertia gain would be unread
                raise ModelError(f"{per}: give {absolute} (N m/rad per joint) or {per} (times each rotor's inertia), "
                                 "not both")
        kp_per_inertia = 1000.0 if kp_per_inertia is None else kp_per_inertia
        kd_per_inertia = 200.0 if kd_per_inertia is None else kd_per_inertia
        for name, x in (("kp", kp), ("kd", kd), ("kp_per_inertia", kp_per_inertia), ("kd_per_inertia", kd_per_inertia)):
            if x is not None and _finite(name, x).size not in (1, len(J)):
                raise ModelError(f"{name}: one value or {len(J)} (one per joint), got {np.size(x)}")
        self.kp_j = _finite("kp", kp) * np.ones(len(J)) if kp is not None else _finite("kp_per_inertia", kp_per_inertia) * J
        self.kd_j = _finite("kd", kd) * np.ones(len(J)) if kd is not None else _finite("kd_per_inertia", kd_per_inertia) * J
        reaction_wheel = _flag("reaction_wheel", reaction_wheel)
        if reaction_wheel and not self.groups.base_rotation:
            raise ModelError("reaction_wheel: the robot has no free base, so no attitude for a wheel to hold")
        if not reaction_wheel:
            for name, x in (("wheel_gains", wheel_gains), ("wheel_limit", wheel_limit)):
                if x is not None:  # read only by the wheel
                    raise ModelError(f"{name}: read only with reaction_wheel=True; leave it out or add the wheel")
        wheel_gains = (400.0, 800.0) if wheel_gains is None else wheel_gains
        g = _finite("wheel_gains", wheel_gains)
        if g.shape != (2,):
            raise ModelError(f"wheel_gains: must be (kp, kd) of the wheel's attitude PD (N m/rad, N m s/rad), got "
                             f"{g.tolist()}")
        self.reaction_wheel = reaction_wheel
        self.wheel_gains = (float(g[0]), float(g[1]))
        self.wheel_limit = _finite("wheel_limit", 20.0 if wheel_limit is None else wheel_limit, positive=True,
                                   scalar=True)
        self._base0 = None

    def __call__(self, t, q, v, friction_force=None):
        r = self.robot
        t, q, v = self._start(t, q, v)
        if self._base0 is None:
            self._base0 = q.copy()
        th, thd, thdd, _ = self.trajectory(t)
        C = self.groups.motor
        u = self._computed_torque(q, v, C, thdd, friction_force, exclude=r.joint_spring_forces(q, v))
        for k, j in enumerate(r.joints):
            u[j.motor_v] += self.kp_j[k] * (th[k] - q[r.model.qstart[j.motor]]) + self.kd_j[k] * (thd[k] - v[j.motor_v])
        if self.reaction_wheel and self.groups.base_rotation:
            kp, kd = self.wheel_gains
            br = self.groups.base_rotation
            tw = kp * attitude_error(self._base0[3:7], q[3:7]) - kd * v[br]
            n = np.linalg.norm(tw)
            if n > self.wheel_limit:
                tw *= self.wheel_limit / n
            u[br] = tw
        return self._finish(t, u)

    def gains_per_unit_inertia(self) -> list[tuple[float, float]]:
        return self._joint_pd_per_unit_inertia()

    def _law(self):
        ct = np.zeros(self.robot.nv)
        ct[self.groups.motor] = 1.0
        wheel = [float(bool(self.reaction_wheel and self.groups.base_rotation)), *self.wheel_gains, self.wheel_limit]
        return dict(ct=ct, exclude_springs=1, pd_kp=self.kp_j, pd_kd=self.kd_j, wheel=wheel,
                    friction_comp=int(self.friction_compensation))


class JointPD(_Base):
    """Baseline: independent PD on each joint's motor-side angle with trajectory feed-forward
    of velocity, ``u = K_P (theta_d - theta-) + K_D (theta_dot_d - theta_dot-)`` (N m)."""

    needs_friction = False

    def __init__(self, robot, trajectory, control_dt=0.05, kp=200.0, kd=100.0, limits=None):
        super().__init__(robot, trajectory, control_dt, limits, False)
        for name, x in (("kp", kp), ("kd", kd)):
            if _finite(name, x).size not in (1, len(robot.joints)):
                raise ModelError(f"{name}: one value or {len(robot.joints)} (one per joint), got {np.size(x)}")
        self.kp_j = _finite("kp", kp) * np.ones(len(robot.joints))  # copies: the caller's arrays may change later
        self.kd_j = _finite("kd", kd) * np.ones(len(robot.joints))

    def __call__(self, t, q, v, friction_force=None):
        r = self.robot
        t, q, v = self._start(t, q, v)
        th, thd, _, _ = self.trajectory(t)
        u = np.zeros(r.nv)
        for k, j in enumerate(r.joints):
            u[j.motor_v] = self.kp_j[k] * (th[k] - q[r.model.qstart[j.motor]]) + self.kd_j[k] * (thd[k] - v[j.motor_v])
        return self._finish(t, u)

    def gains_per_unit_inertia(self) -> list[tuple[float, float]]:
        return self._joint_pd_per_unit_inertia()

    def _law(self):
        return dict(pd_kp=self.kp_j, pd_kd=self.kd_j)


# ------------------------------------------------------------------------------ metrics
@dataclass
class TrackingMetrics:
    """Per joint (rad, s, N m) plus base and vibration figures; ``as_dict()`` for reports."""

    rms_error: np.ndarray
    max_error: np.ndarray
    final_error: np.ndarray
    overshoot: np.ndarray
    settling_time: np.ndarray
    residual_deflection: np.ndarray
    residual_modal: float
    control_effort: np.ndarray
    base_attitude_drift: float
    extra: dict = field(default_factory=dict)

    def as_dict(self):
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self.__dict__.items()}


def _attitude_drift(robot, result) -> float:
    """The base's largest rotation from its start over the run (rad)."""
    return max(np.linalg.norm(attitude_error(result.q[0, 3:7], qq[3:7])) for qq in result.q)


def tracking_metrics(robot, result, trajectory, settle_band: float = np.radians(0.1)) -> TrackingMetrics:
    """Tracking figures of a controlled run against the joint trajectory: errors of the joint
    angles (eq. 33), overshoot past the goal (in the direction of travel, rad), settling time
    into ``settle_band`` of the goal (s, NaN if never), residual vibration after ``t_e``
    (max |deflection| per joint, max |modal coordinate|), control effort (RMS drive torque
    per joint, N m) and the base attitude drift (max rotation from the start, rad)."""
    from flexspace.simulation.driver import check_robot

    check_robot(robot)
    if not hasattr(result, "q_labels") or list(result.q_labels) != list(robot.q_labels):
        raise ModelError("result: must be a SimulationResult of this robot (flexspace.simulate(robot, ...)), got "
                         f"{type(result).__name__}" + (" of another robot" if hasattr(result, "q_labels") else ""))
    if callable(trajectory):
        trajectory = as_trajectory(trajectory, len(robot.joints))
    if not callable(trajectory) or np.ndim(getattr(trajectory, "q0", None)) != 1 or \
            len(trajectory.q0) != len(robot.joints):
        raise ModelError(f"trajectory: must be a joint trajectory of {len(robot.joints)} coordinates (one per joint), "
                         f"got {type(trajectory).__name__} of shape {np.shape(getattr(trajectory, 'q0', None))}")
    settle_band = _finite("settle_band", settle_band, positive=True, scalar=True)
    t = result.t
    th = robot.joint_angles(result.q)
    thd = trajectory(t)[0]
    err = thd - th
    if not hasattr(trajectory, "qe"):  # a JointPath: no goal, so no overshoot, settling or residual vibration
        nan = np.full(th.shape[1], np.nan)
        effort = np.sqrt(np.mean(result.u[:, [j.motor_v for j in robot.joints]] ** 2, axis=0))
        drift = _attitude_drift(robot, result) if robot.has_free_base else 0.0
        return TrackingMetrics(np.sqrt(np.mean(err**2, axis=0)), np.abs(err).max(axis=0), np.abs(err[-1]), nan, nan,
                               nan, float("nan"), effort, float(drift))
    goal = trajectory.qe
    d = np.sign(goal - trajectory.q0)
    over = np.maximum(0.0, ((th - goal) * d).max(axis=0))
    out = np.abs(th - goal) > settle_band
    settle = np.full(th.shape[1], np.nan)
    for k in range(th.shape[1]):
        idx = np.flatnonzero(out[:, k])
        if idx.size == 0:
            settle[k] = 0.0
        elif idx[-1] < t.size - 1:
            settle[k] = t[idx[-1] + 1]
    after = t >= trajectory.t_e
    defl = np.zeros(th.shape[1])
    for k, j in enumerate(robot.joints):
        if j.flexible and after.any():
            defl[k] = np.abs(result.q[after, robot.model.qstart[j.link]]).max()
    modes = robot.modal_q
    modal = float(np.abs(result.q[np.ix_(after, modes)]).max()) if modes and after.any() else 0.0
    effort = np.sqrt(np.mean(result.u[:, [j.motor_v for j in robot.joints]] ** 2, axis=0))
    drift = _attitude_drift(robot, result) if robot.has_free_base else 0.0
    return TrackingMetrics(np.sqrt(np.mean(err**2, axis=0)), np.abs(err).max(axis=0), np.abs(err[-1]), over, settle,
                           defl, modal, effort, float(drift))
