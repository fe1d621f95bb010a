"""The kernels marked ``internal(llvm_inline=True)`` (dynamics/jit.py) are inlined by LLVM where they
are called: called instead, the passes that take the model and workspace records made the rigid
robot's forward dynamics 36 % slower (docs/performance.md)."""

import numpy as np
from numba import njit

from flexspace.dynamics import jit, kinematics, rotations


def test_the_marks_name_the_compiled_functions():
    """Each mark is a prefix of the mangled name Numba gives the function (a mark that matched
    nothing would silently leave the call)."""
    a = np.arange(3.0)
    for fn in (rotations.cross3, rotations.mm3_into, kinematics.forward_kinematics):
        prefix = jit._mangled_prefix(fn.py_func)
        assert prefix in jit._LLVM_INLINE, fn
    f = _caller()
    f(a, a + 1.0)
    names = [cr.fndesc.mangled_name for cr in rotations.cross3.overloads.values()]
    assert names and all(n.startswith(jit._mangled_prefix(rotations.cross3.py_func)) for n in names)


def _caller():
    @njit(_nrt=False)  # not cached, so its LLVM can be inspected
    def f(a, b):
        return rotations.cross3(rotations.vec3(a), rotations.vec3(b))
    return f


def test_a_marked_helper_leaves_no_call():
    assert jit.LLVM_INLINE_HOOK
    f = _caller()
    a = np.arange(3.0)
    assert f(a, a + 1.0) == (1.0 * 3.0 - 2.0 * 2.0, 2.0 * 1.0 - 0.0 * 3.0, 0.0 * 2.0 - 1.0 * 1.0)
    llvm = f.inspect_llvm(f.signatures[0])
    prefix = jit._mangled_prefix(rotations.cross3.py_func)
    calls = [ln for ln in llvm.splitlines() if " call " in ln and prefix in ln]
    assert not calls, calls
