"""The notice while kernels compile (dynamics/compile_notice.py): printed for flexspace's own
kernels when Numba really compiles, silent for a cached or foreign function."""

import io

from numba import njit
from numba.core import event

from flexspace.dynamics.compile_notice import CompileNotice


def _kernel(module):
    def f(x):
        return x + 1.0

    f.__module__ = module
    return njit(f)


def test_notice_on_a_real_compile_of_our_kernel_only():
    out = io.StringIO()
    notice = CompileNotice(out)
    with event.install_listener("numba:compile", notice):
        ours = _kernel("flexspace.dynamics.example")
        assert ours(1.0) == 2.0
        assert ours(2.0) == 3.0  # compiled already: no second notice
        foreign = _kernel("someone_else")
        assert foreign(1.0) == 2.0
    text = out.getvalue()
    assert text.count("compiling kernels (first run only") == 1
    assert "1 kernel compiled in" in text
