"""How a kernel is compiled (Numba).

- ``@njit(cache=True)``: a kernel called from Python (robot.py, the integrators' drivers). Numba
  gives it a CPython entry that unboxes the model and workspace records.
- ``@internal``: a kernel called only from compiled code. It is compiled without the CPython and C
  entry points: for functions taking the model records (~50 and ~60 arrays) each entry costs about
  5 s of first compile (measured: 5.6 s against 0.45 s for a function that reads one field), and
  a dozen such functions made most of the first compile.
- ``@njit(cache=True, inline="always")``: small helpers (3-vectors, one joint), inlined in Numba IR.
  A large body inlined at several call sites multiplies the IR that Numba's passes walk, which grow
  faster than linearly with it: the big passes are called, not inlined.
"""

from __future__ import annotations

from numba import njit

_NO_ENTRY = dict(no_cpython_wrapper=True, no_cfunc_wrapper=True)


def internal(fn=None, *, nrt: bool = True):
    """``njit(cache=True)`` without the CPython and C entry points (module docstring); ``nrt=False``
    compiles it without reference counting (it must then allocate nothing)."""
    deco = njit(cache=True, _nrt=nrt, **_NO_ENTRY)
    return deco(fn) if fn is not None else deco
