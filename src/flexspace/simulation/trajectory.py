"""Joint-space trajectories (paper §3.1, eqs. 98-102) and smoother or simpler relatives.

Every trajectory maps a start vector ``q0`` to a goal ``qe`` (any number of coordinates)
over ``[0, t_e]`` and returns position, velocity, acceleration and jerk at any times
(units of the coordinates per s^k). Before 0 it holds ``q0``; after ``t_e``, ``qe``.

The paper's numeric example ``alpha = dtheta (0.0003 t^5 - 0.0075 t^4 + 0.05 t^3)`` is not
the quintic of eqs. 98-102 for ``t_e = 10`` s: it reaches ``5 dtheta`` at 10 s. The exact
coefficients are ``10/t_e^3, -15/t_e^4, 6/t_e^5`` = ``0.01, -0.0015, 0.00006`` for 10 s; the
paper's example is that polynomial multiplied by 5. We implement eqs. 98-102 as written.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from flexspace.errors import ModelError
from flexspace.model.schema import MAX_ANGLE_DEG, MAX_MAGNITUDE, refuse_masked_or_huge

# a profile's duration: shorter, its rates (up to 1/t_e^3 of the jerk) overflow; longer, it is no motion
T_MIN, T_MAX = 1e-9, 1e12


_KINDS = {"b": "booleans", "c": "complex numbers", "U": "text", "S": "text", "O": "objects", "M": "dates", "m": "time spans"}


def _reals(name: str, x, scalar: bool = False):
    """``x`` as float (an array, or a float with ``scalar``); ModelError naming ``name`` for text,
    booleans, complex numbers or objects, which a float conversion would change or take silently
    (``Quintic("0", "1", 1.0)``)."""
    refuse_masked_or_huge(x, "real numbers", name)
    try:
        a = np.asarray(x)
    except (TypeError, ValueError):  # rows of different lengths
        raise ModelError(f"{name}: must be real numbers in rows of one length, got {' '.join(repr(x).split())[:60]}") from None
    if a.dtype.kind not in "iuf":
        raise ModelError(f"{name}: must be real numbers, got {_KINDS.get(a.dtype.kind, a.dtype.name)} {x!r:.60}")
    if scalar:
        if a.ndim != 0:
            raise ModelError(f"{name}: must be one number, got shape {a.shape}")
        # a float32 (or float16) is the decimal it prints, as every time of simulate (np.float16(0.02) is 0.02)
        return float(str(a[()])) if a.dtype.kind == "f" and a.dtype.itemsize < 8 else float(a)
    return np.atleast_1d(a.astype(float))


def _as_times(t):
    """The times ``t`` (s) as a float array: real, finite numbers (text, None, NaN, complex refused)."""
    refuse_masked_or_huge(t, "the times of a trajectory, real numbers (s)", "t")
    if not isinstance(t, (float, int)) or isinstance(t, bool):
        try:
            a = np.asarray(t)
        except (TypeError, ValueError):  # rows of different lengths
            raise ModelError(f"t: the times of a trajectory must be real numbers (s) in rows of one length, got "
                             f"{' '.join(repr(t).split())[:60]}") from None
        if a.dtype.kind not in "iuf":
            raise ModelError(f"t: the times of a trajectory must be real numbers (s), got "
                             f"{_KINDS.get(a.dtype.kind, a.dtype.name)} {' '.join(repr(t).split())[:60]}")
    t = np.asarray(t, float)
    if not np.all(np.isfinite(t)):
        raise ModelError(f"t: the times of a trajectory must be finite (s), got {t[~np.isfinite(t)].ravel()[0]}")
    return t, t.ndim == 0


def _coordinates(name: str, a: np.ndarray) -> np.ndarray:
    """``a`` (already real) as one value per coordinate: 1-D, not empty, finite, within MAX_MAGNITUDE."""
    if a.ndim != 1 or a.size == 0:
        raise ModelError(f"{name}: must be one value per coordinate (a flat list of at least one), got shape {a.shape}")
    if not np.all(np.abs(a) <= MAX_MAGNITUDE):
        raise ModelError(f"{name}: must be finite numbers within {MAX_MAGNITUDE:g}, got {a.tolist()}")
    return a


def _duration(name: str, x: float) -> float:
    if not (np.isfinite(x) and T_MIN <= x <= T_MAX):
        raise ModelError(f"{name}: must be a finite time in [{T_MIN:g}, {T_MAX:g}] s, got {x:g}")
    return x


@dataclass
class Trajectory:
    """Base: rest-to-rest from ``q0`` to ``qe`` in ``t_e`` seconds with a normalised profile
    ``s(tau)``, ``tau = t / t_e`` in [0, 1], ``s(0) = 0``, ``s(1) = 1``."""

    q0: np.ndarray
    qe: np.ndarray
    t_e: float

    def __post_init__(self):
        self.q0 = _reals("trajectory.q0", self.q0)
        self.qe = _reals("trajectory.qe", self.qe)
        self.t_e = _reals("trajectory.t_e", self.t_e, scalar=True)
        if self.q0.shape != self.qe.shape:
            raise ModelError(f"trajectory: start and goal must have the same shape ({self.q0.shape} and {self.qe.shape})")
        for name, a in (("q0", self.q0), ("qe", self.qe)):
            if not np.all(np.isfinite(a)):
                raise ModelError(f"trajectory.{name}: must be finite numbers, got {a.tolist()}")
            _coordinates(f"trajectory.{name}", a)
        if not (np.isfinite(self.t_e) and self.t_e > 0):
            raise ModelError(f"trajectory.t_e: must be a finite time > 0 s, got {self.t_e}")
        _duration("trajectory.t_e", self.t_e)

    def profile(self, tau):  # pragma: no cover - abstract
        raise NotImplementedError

    def __call__(self, t):
        """``(q, qd, qdd, qddd)`` at ``t`` (s): arrays (..., n)."""
        t, scalar = _as_times(t)
        tau = np.clip(t / self.t_e, 0.0, 1.0)
        s, sd, sdd, sddd = self.profile(tau)
        inside = (t >= 0) & (t <= self.t_e)
        sd, sdd, sddd = (np.where(inside, x, 0.0) for x in (sd, sdd, sddd))
        d = self.qe - self.q0
        te = self.t_e
        out = tuple(np.multiply.outer(x, d) for x in (s, sd / te, sdd / te**2, sddd / te**3))
        return (out[0] + self.q0, out[1], out[2], out[3])


class Quintic(Trajectory):
    """Eqs. 98-102: ``theta = theta0 + dtheta (10 tau^3 - 15 tau^4 + 6 tau^5)``: zero
    velocity and acceleration at both ends."""

    def coefficients(self):
        """``a_0 ... a_5`` of eq. 98 per coordinate (units per s^k)."""
        d, te = self.qe - self.q0, self.t_e
        z = np.zeros_like(d)
        return np.array([self.q0, z, z, 10 * d / te**3, -15 * d / te**4, 6 * d / te**5])

    def profile(self, tau):
        s = tau**3 * (10 - 15 * tau + 6 * tau**2)
        sd = 30 * tau**2 * (1 - tau) ** 2
        sdd = 60 * tau * (1 - tau) * (1 - 2 * tau)
        sddd = 60 * (1 - 6 * tau + 6 * tau**2)
        return s, sd, sdd, sddd


class Septic(Trajectory):
    """7th order: zero velocity, acceleration and jerk at both ends (continuous jerk, which
    excites flexible modes less)."""

    def profile(self, tau):
        s = tau**4 * (35 - 84 * tau + 70 * tau**2 - 20 * tau**3)
        sd = 140 * tau**3 * (1 - tau) ** 3
        sdd = 420 * tau**2 * (1 - tau) ** 2 * (1 - 2 * tau)
        sddd = 840 * tau * (1 - tau) * (1 - 5 * tau + 5 * tau**2)
        return s, sd, sdd, sddd


class Cubic(Trajectory):
    """3rd order: zero velocity at both ends (acceleration jumps at the ends)."""

    def profile(self, tau):
        s = tau**2 * (3 - 2 * tau)
        sd = 6 * tau * (1 - tau)
        sdd = 6 - 12 * tau
        sddd = np.full_like(np.asarray(tau, float), -12.0)
        return s, sd, sdd, sddd


@dataclass
class Trapezoidal(Trajectory):
    """Trapezoidal velocity: constant acceleration for ``blend`` of ``t_e`` at each end
    (0 < blend <= 1/2), cruise in between."""

    blend: float = 0.25

    def __post_init__(self):
        super().__post_init__()
        self.blend = _reals("trajectory.blend", self.blend, scalar=True)
        if not 0 < self.blend <= 0.5:
            raise ModelError(f"trajectory.blend: must be in (0, 0.5] (the fraction of t_e at each end), got {self.blend:g}")

    def profile(self, tau):
        b = self.blend
        tau = np.asarray(tau, float)
        vmax = 1.0 / (1.0 - b)
        a = vmax / b
        s = np.where(tau < b, 0.5 * a * tau**2,
                     np.where(tau <= 1 - b, 0.5 * a * b**2 + vmax * (tau - b), 1 - 0.5 * a * (1 - tau) ** 2))
        sd = np.where(tau < b, a * tau, np.where(tau <= 1 - b, vmax, a * (1 - tau)))
        sdd = np.where(tau < b, a, np.where(tau <= 1 - b, 0.0, -a))
        return s, sd, sdd, np.zeros_like(tau)


@dataclass
class RampToRate:
    """Spin-up to a constant rate: from rest at ``q0`` the rate rises to ``rate`` over ``t_ramp`` s
    with the acceleration ``(rate / t_ramp)(1 - cos(2 pi t / t_ramp))`` (zero at both ends: the
    profile of Kane, Ryan and Banerjee 1987), then stays. ``q(t) = q0 + (rate / t_ramp)(t^2 / 2 +
    (t_ramp / 2 pi)^2 (cos(2 pi t / t_ramp) - 1))`` for ``t <= t_ramp``, ``q0 + rate (t - t_ramp / 2)``
    after; rest at ``q0`` before 0. ``rate`` (per s) and ``q0`` may be vectors (one per coordinate)."""

    rate: np.ndarray
    t_ramp: float
    q0: np.ndarray = 0.0

    def __post_init__(self):
        self.rate = _reals("RampToRate.rate", self.rate)
        self.t_ramp = _reals("RampToRate.t_ramp", self.t_ramp, scalar=True)
        q0 = _reals("RampToRate.q0", self.q0)
        if q0.size not in (1, self.rate.size):
            raise ModelError(f"RampToRate.q0: {q0.size} values for {self.rate.size} rates")
        self.q0 = np.broadcast_to(q0, self.rate.shape).copy()
        if not (np.isfinite(self.t_ramp) and self.t_ramp > 0):
            raise ModelError(f"RampToRate.t_ramp: must be a finite time > 0 s, got {self.t_ramp:g}")
        if not np.all(np.isfinite(self.rate)):
            raise ModelError("RampToRate.rate: must be finite")
        if not np.all(np.isfinite(self.q0)):
            raise ModelError("RampToRate.q0: must be finite")
        _coordinates("RampToRate.rate", self.rate)
        _coordinates("RampToRate.q0", self.q0)
        _duration("RampToRate.t_ramp", self.t_ramp)

    def __call__(self, t):
        """``(q, qd, qdd, qddd)`` at ``t`` (s): arrays (..., n)."""
        t, scalar = _as_times(t)
        T = self.t_ramp
        w = 2 * np.pi / T
        tc = np.clip(t, 0.0, T)
        s = (tc**2 / 2 + (cos := np.cos(w * tc)) / w**2 - 1 / w**2) / T
        s = np.where(t > T, t - T / 2, s)
        sd = np.where(t > T, 1.0, (tc - np.sin(w * tc) / w) / T)
        sdd = np.where(t > T, 0.0, (1 - cos) / T)
        sddd = np.where(t > T, 0.0, w * np.sin(w * tc) / T)
        before = t < 0
        s, sd, sdd, sddd = (np.where(before, 0.0, x) for x in (s, sd, sdd, sddd))
        out = tuple(np.multiply.outer(x, self.rate) for x in (s, sd, sdd, sddd))
        return (out[0] + self.q0, out[1], out[2], out[3])


class JointPath:
    """A user's joint path ``f(t) -> (q, q_dot, q_ddot[, jerk])`` as a trajectory: ``f`` takes an array of
    k times (s) and returns arrays of k x n (n coordinates; k values for n = 1); the jerk is 0 when not
    given. Each call checks what ``f`` returns (a tuple of 3 or 4 real, finite arrays of that shape)
    and names the rule it broke. ``q0`` is ``f(0)``'s position. It has no goal (``qe``, ``t_e``), so
    :func:`control.tracking_metrics` gives the errors and the effort but no overshoot or settling."""

    def __init__(self, f, n: int):
        if not callable(f):
            raise ModelError(f"trajectory: expected a trajectory object or a function f(t) -> (q, q_dot, q_ddot), got "
                             f"{type(f).__name__}")
        if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or not 1 <= n <= 10**6:
            raise ModelError(f"trajectory: n, the number of coordinates of the path, must be an integer >= 1, not "
                             f"{' '.join(repr(n).split())[:60]}")
        self.f, self.n = f, int(n)
        self.q0 = self(np.zeros(1))[0][0]

    def __call__(self, t):
        t, scalar = _as_times(t)
        tt = np.atleast_1d(t).ravel()
        try:
            out = self.f(tt)
        except (KeyboardInterrupt, ModelError):
            raise
        except Exception as err:
            raise ModelError(f"trajectory: f(t) raised for {tt.size} times: {type(err).__name__}: "
                             f"{(str(err).splitlines() or [''])[0]}") from None
        if not isinstance(out, tuple) or len(out) not in (3, 4):
            raise ModelError("trajectory: f(t) must return a tuple (q, q_dot, q_ddot) or (q, q_dot, q_ddot, jerk), "
                             f"got {type(out).__name__}" + (f" of {len(out)}" if isinstance(out, tuple) else ""))
        vals = []
        for name, x in zip(("q", "q_dot", "q_ddot", "jerk"), out):
            a = _reals(f"trajectory: f(t)'s {name}", x)
            if a.shape == (tt.size,) and self.n == 1:
                a = a.reshape(tt.size, 1)
            if a.shape != (tt.size, self.n):
                raise ModelError(f"trajectory: f(t)'s {name} has shape {a.shape} for {tt.size} times; expected "
                                 f"({tt.size}, {self.n}): one row per time, one column per joint")
            if not np.all(np.abs(a) <= MAX_MAGNITUDE):
                i = int(np.flatnonzero(~(np.abs(a) <= MAX_MAGNITUDE).all(axis=1))[0])
                raise ModelError(f"trajectory: f(t)'s {name} at t = {tt[i]:.6g} s is not a finite number within "
                                 f"{MAX_MAGNITUDE:g}")
            if name == "q" and np.any(np.abs(a) > MAX_ANGLE):  # as a file's joint angles: within ten turns
                i, j = np.argwhere(np.abs(a) > MAX_ANGLE)[0]
                raise ModelError(f"trajectory: f(t)'s q at t = {tt[i]:.6g} s is {a[i, j]:g} rad for joint {j + 1}, beyond "
                                 f"{np.degrees(MAX_ANGLE):g} deg (joint angles are in radians)")
            vals.append(a)
        if len(vals) == 3:
            vals.append(np.zeros_like(vals[0]))
        return tuple(v[0] for v in vals) if scalar else tuple(v.reshape(t.shape + (self.n,)) for v in vals)


def as_trajectory(trajectory, n: int):
    """``trajectory`` itself when it is one of this module's, else a :class:`JointPath` of the function
    ``f(t)`` for ``n`` coordinates (a function carrying a ``q0`` attribute is still checked as one)."""
    return trajectory if isinstance(trajectory, TRAJECTORY_TYPES) else JointPath(trajectory, n)


PROFILES = {"quintic": Quintic, "septic": Septic, "cubic": Cubic, "trapezoidal": Trapezoidal}
MAX_ANGLE = float(np.radians(MAX_ANGLE_DEG))  # rad: a joint path's largest angle, as a robot file's


@dataclass
class Waypoints:
    """A path through waypoints ``points`` (k x n) at times ``times`` (k, s, increasing):
    one rest-to-rest segment of ``kind`` between consecutive waypoints (the robot comes to
    rest at each)."""

    points: np.ndarray
    times: np.ndarray
    kind: str = "quintic"
    segments: list = field(init=False)

    def __post_init__(self):
        self.points = np.atleast_2d(_reals("Waypoints.points", self.points))
        if self.points.ndim != 2:
            raise ModelError(f"Waypoints.points: must be k x n (one row per waypoint, one column per coordinate), "
                             f"got shape {self.points.shape}")
        self.times = _reals("Waypoints.times", self.times)
        if self.times.ndim != 1 or self.points.shape[0] != self.times.size or self.times.size < 2:
            raise ModelError(f"Waypoints: need one time per waypoint and at least two waypoints (points of shape "
                             f"{self.points.shape}, times of shape {self.times.shape})")
        if not (np.all(np.isfinite(self.points)) and np.all(np.isfinite(self.times))):
            raise ModelError("Waypoints: points and times must be finite numbers")
        if np.any(np.diff(self.times) <= 0):
            k = int(np.flatnonzero(np.diff(self.times) <= 0)[0])
            raise ModelError(f"Waypoints.times: must increase strictly ({self.times[k + 1]:g} s after "
                             f"{self.times[k]:g} s)")
        if not isinstance(self.kind, str) or self.kind not in PROFILES:
            raise ModelError(f"Waypoints.kind: unknown profile {self.kind!r} (one of {', '.join(PROFILES)})")
        if not np.all(np.abs(self.points) <= MAX_MAGNITUDE):
            raise ModelError(f"Waypoints.points: must be finite numbers within {MAX_MAGNITUDE:g}")
        cls = PROFILES[self.kind]
        self.segments = [cls(self.points[k], self.points[k + 1], self.times[k + 1] - self.times[k])
                         for k in range(self.times.size - 1)]
        self.q0, self.qe, self.t_e = self.points[0], self.points[-1], float(self.times[-1])

    def __call__(self, t):
        t, scalar = _as_times(t)
        tt = np.atleast_1d(t)
        n = self.points.shape[1]
        out = [np.empty((tt.size, n)) for _ in range(4)]
        k = np.clip(np.searchsorted(self.times, tt, side="right") - 1, 0, len(self.segments) - 1)
        for s, seg in enumerate(self.segments):
            sel = k == s
            if np.any(sel):
                vals = seg(tt[sel] - self.times[s])
                for o, val in zip(out, vals):
                    o[sel] = val
        return tuple(o[0] for o in out) if scalar else tuple(o.reshape(t.shape + (n,)) for o in out)


def make(kind: str, q0, qe, t_e: float, **kw) -> Trajectory:
    """Trajectory by name: ``quintic`` (eqs. 98-102), ``septic``, ``cubic``, ``trapezoidal``."""
    if not isinstance(kind, str) or kind not in PROFILES:
        raise ModelError(f"unknown trajectory '{kind}' (one of {', '.join(PROFILES)})")
    extra = [k for k in kw if k != "blend" or kind != "trapezoidal"]
    if extra:  # (the dataclass would raise "__init__() got an unexpected keyword argument")
        raise ModelError(f"make: {extra[0]!r} is not an option of a {kind} trajectory"
                         + (" (blend is the trapezoidal profile's)" if extra[0] == "blend" else
                            " (only the trapezoidal profile has one: blend)"))
    return PROFILES[kind](q0, qe, t_e, **kw)


TRAJECTORY_TYPES = (Trajectory, RampToRate, Waypoints, JointPath)  # what a controller takes as it is
