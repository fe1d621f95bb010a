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
from flexspace.model.schema import MAX_MAGNITUDE, refuse_huge, refuse_non_real

TimeTable = namedtuple("TimeTable", ["breaks", "coef"])  # breaks (m+1,), coef (m, channels, 6)
DERIVATIVES = (0, 1, 2)  # what table_eval computes: the value, the rate, the acceleration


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
    big = np.flatnonzero(np.abs(t) > MAX_MAGNITUDE)
    if big.size:  # as every number of a torque table (and a time of 1e16 s has no resolution below a second)
        k = int(big[0])
        raise ModelError(f"{where}: t[{k}] = {t[k]:g} s is beyond {MAX_MAGNITUDE:g} in magnitude (SI units)")
    if np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0))
        raise ModelError(f"{where}: times must increase (t[{k + 1}] = {t[k + 1]:g} s after t[{k}] = {t[k]:g} s)")
    return t


def _rows(x, n: int, name: str, where: str, t=None) -> np.ndarray:
    """``x`` as an (n, channels) array of finite real numbers within MAX_MAGNITUDE: one row per time (a
    flat list of n is one channel); ModelError naming ``where: name`` and the rule otherwise (and the
    time of the row, given the times ``t``)."""
    refuse_non_real(x, "real numbers, one row per time", f"{where}: {name}")
    try:
        a = np.asarray(x, float)
    except (TypeError, ValueError):
        raise ModelError(f"{where}: {name}: must be numbers, one row per time, got {type(x).__name__}") from None
    if a.ndim not in (1, 2) or a.shape[0] != n:
        raise ModelError(f"{where}: {name}: must have one row per time ({n} rows: shape ({n},) or ({n}, channels)), "
                         f"got shape {a.shape}")
    a = a.reshape(n, -1)

    def at(r, c):
        return f"row {r}{f', t = {t[r]:g} s' if t is not None else ''}, channel {c}"

    bad = np.argwhere(~np.isfinite(a))
    if bad.size:
        raise ModelError(f"{where}: {name} must be finite ({at(*(int(i) for i in bad[0]))}: {a[tuple(bad[0])]})")
    big = np.argwhere(np.abs(a) > MAX_MAGNITUDE)
    if big.size:
        r, c = (int(i) for i in big[0])
        raise ModelError(f"{where}: {name}: {a[r, c]:g} ({at(r, c)}) is beyond {MAX_MAGNITUDE:g} in magnitude (SI "
                         "units)")
    return a


def quintic_hermite(t, q, qd, qdd) -> TimeTable:
    """The C2 piecewise quintic through values, rates and accelerations at the times ``t`` (n) for
    ``q, qd, qdd`` of shape (n, channels) (or (n,): one channel), each the same shape."""
    t = _check_times(t, "quintic_hermite")
    q, qd, qdd = (_rows(x, t.size, name, "quintic_hermite", t)
                  for name, x in (("values", q), ("rates", qd), ("accelerations", qdd)))
    if not q.shape == qd.shape == qdd.shape:
        raise ModelError(f"quintic_hermite: values, rates and accelerations must have the same channels, got "
                         f"{q.shape[1]}, {qd.shape[1]} and {qdd.shape[1]}")
    return _hermite(t, q, qd, qdd)


def _hermite(t, q, qd, qdd) -> TimeTable:
    """quintic_hermite's table of checked arrays."""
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
    y = _rows(values, t.size, "values", "table", t)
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


def _positive_time(x, name: str) -> float:
    """``x`` as a float when it is a real number of seconds in (0, MAX_MAGNITUDE], else ModelError naming
    ``sampled: name``."""
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.integer, np.floating)):
        what = "the text" if isinstance(x, str) else type(x).__name__
        raise ModelError(f"sampled: {name}: must be a real number of seconds, not {what} {x!r}")
    refuse_huge(x, f"sampled: {name}")  # (10**400: the magnitude rule, not an OverflowError)
    v = float(str(x)) if isinstance(x, np.floating) and not isinstance(x, np.float64) else float(x)
    if not (np.isfinite(v) and 0 < v <= MAX_MAGNITUDE):
        raise ModelError(f"sampled: {name}: must be a finite time > 0 s (at most {MAX_MAGNITUDE:g}), got {v:g}")
    return v


def _refuse_beyond_memory(n: float, channels: int, what: str) -> None:
    """ModelError (naming ``what``) when a sampled table of ``n`` times and ``channels`` channels would not
    fit in the memory available now (the times, f's values, rates and accelerations and the table's six
    coefficients per piece, and the copies made on the way): the rule simulate applies to a run's samples."""
    from flexspace.simulation.driver import _available_memory

    need = 8.0 * n * (1 + 2 * 9 * max(int(channels), 1))
    avail = _available_memory()
    if need > avail:
        shown = f"{int(n):,}" if n < 1e18 else f"{n:.3g}"
        raise ModelError(f"{what}: the table would hold {shown} samples ({need / 1e9:.3g} GB with f's values and the "
                         f"table's coefficients), more than the {avail / 1e9:.3g} GB of memory available; raise dt or "
                         "shorten t_end")


def sampled(f, t_end: float, dt: float, channels: int | None = None) -> TimeTable:
    """Quintic Hermite table of a function ``f(t) -> (q, q_dot, q_ddot, ...)`` on ``[0, t_end]``
    sampled every ``dt`` (s) at most (``dt <= t_end``): the protocol of ``trajectory.*``; ``f`` gets the
    array of times and returns arrays of one row per time (shape (n,) or (n, channels), finite, within
    1e15), ``channels`` of them when given."""
    if not callable(f):
        raise ModelError(f"sampled: f: must be a function f(t) -> (q, q_dot, q_ddot, ...), not {type(f).__name__}")
    t_end, dt = _positive_time(t_end, "t_end"), _positive_time(dt, "dt")
    if dt > t_end * (1 + 1e-9):
        raise ModelError(f"sampled: dt: {dt:g} s is longer than t_end = {t_end:g} s: there would be no sample inside "
                         "the table; give dt <= t_end")
    if channels is not None and (isinstance(channels, (bool, np.bool_)) or not isinstance(channels, (int, np.integer))
                                 or channels < 1):
        raise ModelError(f"sampled: channels: must be an integer >= 1 (or None), not {channels!r}")
    ratio = t_end / dt  # (up to 1e15 / 5e-324: inf)
    _refuse_beyond_memory(ratio + 1, channels or 1, "sampled: dt")  # before np.linspace allocates the times
    n = max(2, int(np.ceil(ratio - 1e-9)) + 1)
    t = np.linspace(0.0, t_end, n)
    out = f(t)
    if not isinstance(out, tuple) or len(out) < 3:
        raise ModelError("sampled: f(t) must return a tuple (q, q_dot, q_ddot, ...) for an array of times t, "
                         f"got {type(out).__name__}" + (f" of {len(out)}" if isinstance(out, tuple) else ""))
    q, qd, qdd = (_rows(x, n, f"f(t)'s {name}", "sampled", t)
                  for name, x in (("q", out[0]), ("q_dot", out[1]), ("q_ddot", out[2])))
    if not q.shape == qd.shape == qdd.shape:
        raise ModelError(f"sampled: f(t)'s q, q_dot and q_ddot must have the same channels, got {q.shape[1]}, "
                         f"{qd.shape[1]} and {qdd.shape[1]}")
    if channels is not None and q.shape[1] != channels:
        raise ModelError(f"sampled: f(t) gives {q.shape[1]} channels, expected {channels}")
    _refuse_beyond_memory(n, q.shape[1], "sampled: dt")
    return _hermite(t, q, qd, qdd)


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
    """Derivative ``k`` (0 the value, 1 the rate, 2 the acceleration) of the table at the times ``t`` (s;
    one number or a flat list of finite real numbers) from Python: (len(t), channels)."""
    if not isinstance(tab, TimeTable):
        raise ModelError(f"evaluate: tab: must be a TimeTable (simulation.inputs.table, sampled), not "
                         f"{type(tab).__name__}")
    if isinstance(k, (bool, np.bool_)) or not isinstance(k, (int, np.integer)) or int(k) not in DERIVATIVES:
        raise ModelError(f"evaluate: k: the derivative, an integer 0 (value), 1 (rate) or 2 (acceleration), not "
                         f"{k!r}")
    refuse_non_real(t, "times in s, real numbers", "evaluate: t")
    try:
        t = np.asarray(t, float)
    except (TypeError, ValueError):
        raise ModelError(f"evaluate: t: times must be numbers, got {type(t).__name__}") from None
    if t.ndim > 1:
        raise ModelError(f"evaluate: t: a flat list of times (s), got an array of shape {t.shape}")
    t = np.atleast_1d(t)
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise ModelError(f"evaluate: t[{int(bad[0])}]: must be a finite time, got {t[bad[0]]}")
    k = int(k)
    out = np.empty((t.size, tab.coef.shape[1]))
    for r, tr in enumerate(t):
        table_eval(tab, float(tr), k, out[r])
    return out
