"""Time functions the compiled loop evaluates at every integrator stage: input tables and
prescribed motions.

A :class:`TimeTable` is a piecewise quintic polynomial in each of its channels on breaks
``b_0 < ... < b_m``: on ``[b_i, b_i+1]`` with ``tau = (t - b_i) / h_i`` the value is
``sum_k coef[i, c, k] tau^k``. Before ``b_0`` and after ``b_m`` it holds the end value with zero
rates (at ``b_0`` and ``b_m`` themselves the table's own rates hold). Every shape of input fits this one record:

- a table of times and values with ``"hold"``, ``"linear"`` or ``"cubic"`` (C2 spline) interpolation,
- a trajectory or any function ``f(t) -> (q, q_dot, q_ddot[, ...])`` (the protocol of
  ``trajectory.*``), sampled on a grid and joined by quintic Hermite pieces: exact at the grid
  points in value, rate and acceleration, C2 between them, exact for polynomials of degree <= 5
  (the quintic of eqs. 98-102 is reproduced to round-off).

``PrescribedMotion`` makes coordinates of ``v`` follow such a table exactly: their acceleration is
imposed and the generalized force that does it is solved for (an ADAMS joint motion;
``dynamics/prescribed.py``).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from flexspace.errors import ModelError
from flexspace.model.schema import refuse_non_real

TimeTable = namedtuple("TimeTable", ["breaks", "coef"])  # breaks (m+1,), coef (m, channels, 6)


def empty_table(channels: int = 0) -> TimeTable:
    """A table with no pieces: every channel is zero at all times."""
    return TimeTable(np.zeros(1), np.zeros((0, channels, 6)))


def _check_times(t, where: str) -> np.ndarray:
    refuse_non_real(t, "times in s, real numbers", f"{where}: t")
    try:
        t = np.asarray(t, float)
    except (TypeError, ValueError):
        raise ModelError(f"{where}: t: times must be numbers, got {type(t).__name__}") from None
    if t.ndim != 1 or t.size < 2:
        raise ModelError(f"{where}: needs at least two times")
    if not np.all(np.isfinite(t)):
        raise ModelError(f"{where}: times must be finite")
    if np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0))
        raise ModelError(f"{where}: times must increase (t[{k + 1}] = {t[k + 1]:g} s after t[{k}] = {t[k]:g} s)")
    return t


def quintic_hermite(t, q, qd, qdd) -> TimeTable:
    """The C2 piecewise quintic through values, rates and accelerations at the times ``t`` (n) for
    ``q, qd, qdd`` of shape (n, channels)."""
    t = _check_times(t, "quintic_hermite")
    for name, x in (("values", q), ("rates", qd), ("accelerations", qdd)):
        refuse_non_real(x, "real numbers", f"quintic_hermite: {name}")
    q, qd, qdd = (np.asarray(x, float).reshape(t.size, -1) for x in (q, qd, qdd))
    for name, x in (("values", q), ("rates", qd), ("accelerations", qdd)):
        if not np.all(np.isfinite(x)):
            raise ModelError(f"quintic_hermite: {name} must be finite")
    h = np.diff(t)[:, None]
    p0, p1 = q[:-1], q[1:]
    v0, v1 = qd[:-1] * h, qd[1:] * h  # per unit tau
    a0, a1 = qdd[:-1] * h**2, qdd[1:] * h**2
    c = np.zeros((t.size - 1, q.shape[1], 6))
    c[..., 0], c[..., 1], c[..., 2] = p0, v0, 0.5 * a0
    d = p1 - p0 - v0 - 0.5 * a0
    e = v1 - v0 - a0
    f = a1 - a0
    c[..., 3] = 10 * d - 4 * e + 0.5 * f
    c[..., 4] = -15 * d + 7 * e - f
    c[..., 5] = 6 * d - 3 * e + 0.5 * f
    return TimeTable(t, c)


def table(t, values, interpolation: str = "linear") -> TimeTable:
    """A table of ``values`` (n x channels) at the times ``t`` (s), joined by ``"hold"`` (the value
    until the next time), ``"linear"`` or ``"cubic"`` (natural C2 spline) pieces."""
    t = _check_times(t, "table")
    refuse_non_real(values, "real numbers, one row per time", "table: values")
    try:
        y = np.asarray(values, float)
    except (TypeError, ValueError):
        raise ModelError(f"table: values must be numbers, one row per time, got {type(values).__name__}") from None
    if y.ndim not in (1, 2) or y.shape[0] != t.size:
        raise ModelError(f"table: values must have one row per time ({t.size} rows), got shape {y.shape}")
    y = y.reshape(t.size, -1)
    if not np.all(np.isfinite(y)):
        raise ModelError("table: values must be finite")
    c = np.zeros((t.size - 1, y.shape[1], 6))
    if interpolation == "hold":
        c[..., 0] = y[:-1]
    elif interpolation == "linear":
        c[..., 0], c[..., 1] = y[:-1], y[1:] - y[:-1]
    elif interpolation == "cubic":
        from scipy.interpolate import CubicSpline

        sp = CubicSpline(t, y, axis=0, bc_type="natural")
        h = np.diff(t)[:, None]
        # scipy's PPoly: sum_k c[k] (t - b)^(3-k); in tau = (t - b)/h: c[k] h^(3-k)
        for k in range(4):
            c[..., 3 - k] = sp.c[k] * h ** (3 - k)
    else:
        raise ModelError(f"table: interpolation '{interpolation}' is not one of hold, linear, cubic")
    return TimeTable(t, c)


def sampled(f, t_end: float, dt: float, channels: int | None = None) -> TimeTable:
    """Quintic Hermite table of a function ``f(t) -> (q, q_dot, q_ddot, ...)`` on ``[0, t_end]``
    sampled every ``dt`` (s) at most: the protocol of ``trajectory.*``."""
    n = max(2, int(np.ceil(t_end / dt - 1e-9)) + 1)
    t = np.linspace(0.0, t_end, n)
    out = f(t)
    if not isinstance(out, tuple) or len(out) < 3:
        raise ModelError("a prescribed motion or trajectory f(t) must return (q, q_dot, q_ddot, ...) "
                         "for an array of times t")
    q, qd, qdd = (np.asarray(x, float).reshape(n, -1) for x in out[:3])
    if channels is not None and q.shape[1] != channels:
        raise ModelError(f"f(t) gives {q.shape[1]} channels, expected {channels}")
    return quintic_hermite(t, q, qd, qdd)


@njit(cache=True)
def table_eval(tab, t, k, out):
    """Derivative ``k`` (0, 1, 2) of every channel at ``t`` (s) into ``out`` (channels)."""
    m = tab.coef.shape[0]
    nc = out.size
    if m == 0:
        for c in range(nc):
            out[c] = 0.0
        return
    b = tab.breaks
    if t < b[0] or t > b[m]:
        i = 0 if t < b[0] else m - 1
        tau = 0.0 if t < b[0] else 1.0
        if k > 0:  # held outside the table
            for c in range(nc):
                out[c] = 0.0
            return
    else:  # the ends belong to the table: its rates hold there
        i = min(np.searchsorted(b, t, side="right") - 1, m - 1)
        tau = (t - b[i]) / (b[i + 1] - b[i])
    h = b[i + 1] - b[i]
    for c in range(nc):
        co = tab.coef[i, c]
        if k == 0:
            out[c] = co[0] + tau * (co[1] + tau * (co[2] + tau * (co[3] + tau * (co[4] + tau * co[5]))))
        elif k == 1:
            out[c] = (co[1] + tau * (2 * co[2] + tau * (3 * co[3] + tau * (4 * co[4] + tau * 5 * co[5])))) / h
        else:
            out[c] = (2 * co[2] + tau * (6 * co[3] + tau * (12 * co[4] + tau * 20 * co[5]))) / (h * h)


def evaluate(tab: TimeTable, t, k: int = 0) -> np.ndarray:
    """The table at the times ``t`` from Python: (len(t), channels)."""
    t = np.atleast_1d(np.asarray(t, float))
    out = np.empty((t.size, tab.coef.shape[1]))
    for r, tr in enumerate(t):
        table_eval(tab, float(tr), k, out[r])
    return out
