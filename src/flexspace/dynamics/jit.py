"""How a kernel is compiled (Numba).

- ``@njit(cache=True)``: a kernel called from Python (robot.py, the integrators' drivers). Numba
  gives it a CPython entry that unboxes the model and workspace records.
- ``@internal``: a kernel called only from compiled code. It is compiled without the CPython and C
  entry points: for functions taking the model records (~50 and ~60 arrays) each entry costs about
  5 s of first compile (measured: 5.6 s against 0.45 s for a function that reads one field), and
  a dozen such functions made most of the first compile. It is also compiled without reference
  counting (the kernels allocate nothing; the two that do say so): with it every read of a record's
  array paid an atomic count pair, and the kinematics of the paper robot took 15.7 us instead of 6.7,
  the frictionless forward dynamics 76 us instead of 46 (compiled loops, this machine).
- ``@njit(cache=True, inline="always")``: thin wrappers around large call trees (the integrator's
  stage evaluation, the body terms' loop, the frictionless forward dynamics). Every function compiled
  on its own is a library into which Numba links, re-optimises and generates machine code for its
  whole call tree once more, so a thin layer costs as much as the tree beneath it (measured: 25-30 s
  each for the stage evaluation and the sample record); inlined in Numba IR it costs its few lines.
- Large bodies (the kinematics, a flexible body's terms, the articulated passes, the friction loop)
  and the 3-vector helpers are compiled by Numba once each (inlined in Numba IR at every call site
  the helpers made the kinematics' first compile 42 s, called 14 s). The ones on the hot path are
  ``internal(llvm_inline=True)``: their LLVM definition is marked ``alwaysinline``, so LLVM inlines
  them where a caller links them in, which costs little compile time. Called instead, a kernel taking
  the model and workspace records receives some 500 flattened array fields by value: (a) took
  2.49 us instead of 1.83 and (c) 6.2 instead of 5.1 (benchmarks/run.py loops; LLVM's own
  heuristic left those calls, and calls to mm3_into and expmap_into, in place).
- Numba's IR inliner copies a callee block by block, each block with a deep copy of the function's
  whole variable scope: quadratic in the callee's size, and a third of the first compile of the
  friction loop went there. :func:`_copy_blocks_once` makes it copy the scope once per callee.
"""

from __future__ import annotations

import copy
import inspect

from numba import njit, types
from numba.core import cgutils, ir
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array

_NO_ENTRY = dict(no_cpython_wrapper=True, no_cfunc_wrapper=True)


class _BlockCopier:
    """Stands for the ``copy`` module inside ``numba.core.inline_closurecall``, whose one use is
    ``copy.deepcopy(block)`` for each block of a callee's IR in turn (InlineWorker.inline_ir's
    copy_ir). A deep copy of a block copies its Scope, and with it every variable of the
    function, so a callee of B blocks and V variables cost B x V copies. Here the blocks of one
    IR share one memo, so the scope is copied once and the copy has the original's structure
    (one scope for all blocks). A new IR (another scope), or a block seen before (the same IR
    copied again), starts a new memo."""

    def __init__(self):
        self._scope, self._seen, self._memo = None, set(), {}

    def deepcopy(self, x, memo=None):
        if memo is not None or not isinstance(x, ir.Block):
            return copy.deepcopy(x, memo)
        if x.scope is not self._scope or id(x) in self._seen:
            self._scope, self._seen, self._memo = x.scope, set(), {}
        self._seen.add(id(x))
        return copy.deepcopy(x, self._memo)

    def __getattr__(self, name):  # anything else: the copy module's
        return getattr(copy, name)


def _copy_blocks_once() -> bool:
    """Install :class:`_BlockCopier` in Numba's inliner when its copy step is the one described
    there (checked on the source; another Numba version is left as it is). Returns whether it did."""
    from numba.core import inline_closurecall as icc

    try:
        src = inspect.getsource(icc.InlineWorker.inline_ir)
    except (OSError, TypeError, AttributeError):
        return False
    if "copy.deepcopy(the_ir.blocks[block_label])" not in src or getattr(icc, "copy", None) is not copy:
        return isinstance(getattr(icc, "copy", None), _BlockCopier)
    icc.copy = _BlockCopier()
    return True


INLINER_PATCHED = _copy_blocks_once()


# Mangled-name prefixes of the kernels LLVM inlines at every call site (``internal(llvm_inline=True)``).
_LLVM_INLINE: set[str] = set()


def _mangled_prefix(fn) -> str:
    """The start of Numba's (Itanium) mangled name of ``fn``: ``_ZN`` and each dotted part length-prefixed."""
    return "_ZN" + "".join(f"{len(p)}{p}" for p in (fn.__module__ + "." + fn.__qualname__).split("."))


def _install_llvm_inline() -> bool:
    """Make Numba mark the definitions of the kernels in ``_LLVM_INLINE`` ``alwaysinline`` when it adds
    their LLVM module to a library (so the mark travels in the bitcode that callers link in, cached or
    not). Returns whether the hook is installed."""
    from numba.core import codegen

    lib = getattr(codegen, "CPUCodeLibrary", None)
    orig = getattr(lib, "add_llvm_module", None)
    if orig is None:  # another Numba's code library: the kernels are called, not inlined (slower, as correct)
        return False
    if getattr(orig, "_flexspace_inline", False):
        return True

    def add_llvm_module(self, ll_module):
        if _LLVM_INLINE:
            prefixes = tuple(_LLVM_INLINE)
            for f in ll_module.functions:
                if not f.is_declaration and f.name.startswith(prefixes):
                    f.add_function_attribute("alwaysinline")
        return orig(self, ll_module)

    add_llvm_module._flexspace_inline = True
    lib.add_llvm_module = add_llvm_module
    return True


LLVM_INLINE_HOOK = _install_llvm_inline()


def internal(fn=None, *, nrt: bool = False, llvm_inline: bool = False):
    """``njit(cache=True)`` without the CPython and C entry points (module docstring), and without
    reference counting unless ``nrt`` (a kernel that allocates needs it). ``llvm_inline``: LLVM inlines
    it at every call site (a small helper: a call would cost more than its body), while Numba compiles
    it once."""
    deco = njit(cache=True, _nrt=nrt, **_NO_ENTRY)

    def wrap(f):
        if llvm_inline:
            _LLVM_INLINE.add(_mangled_prefix(f))
        return deco(f)

    return wrap(fn) if fn is not None else wrap


@intrinsic
def c_view(typingctx, buf, offset, shape):
    """``buf[offset:offset + prod(shape)].reshape(shape)`` as a C-contiguous array, built in place:
    Numba's reshape calls a C helper per array (~40 ns; the arena's ~110 views cost 5 us a call),
    this is a few stores that LLVM drops for the views a kernel never reads. No reference count
    (the arena owns the memory; the kernels taking it are compiled without NRT)."""
    nd = len(shape)
    ret = types.Array(buf.dtype, nd, "C")
    sig = ret(buf, offset, shape)

    def codegen(context, builder, sig, args):
        src = make_array(sig.args[0])(context, builder, value=args[0])
        dims = cgutils.unpack_tuple(builder, args[2], nd)
        itemsize = context.get_constant(types.intp, context.get_abi_sizeof(context.get_data_type(buf.dtype)))
        strides, step = [None] * nd, itemsize
        for d in range(nd - 1, -1, -1):  # C order: the last index is contiguous
            strides[d] = step
            step = builder.mul(step, dims[d])
        out = make_array(ret)(context, builder)
        populate_array(out, data=builder.gep(src.data, [args[1]]), shape=dims, strides=strides,
                       itemsize=itemsize, meminfo=None)
        return out._getvalue()

    return sig, codegen
