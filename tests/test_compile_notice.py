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


def test_a_run_compiles_only_the_parts_it_uses():
    """A run without friction or prescribed motion gets the RK4 loop specialised on None for both
    (integrate.loop_options; Numba prunes those branches, so the friction loop and the hybrid
    solve are not compiled into it); a friction run passes its loop options."""
    import numpy as np

    import flexspace
    from numba import types
    from flexspace.simulation import integrate

    robot = flexspace.preset("paper")
    u = robot.joint_actuation() @ np.ones(6)
    assert flexspace.simulate(robot, 0.002, inputs=u, dt=1e-3, friction="off").ok
    assert flexspace.simulate(robot, 0.002, inputs=u, dt=1e-3, friction="implicit").ok
    kinds = {(isinstance(sig[-2], types.NoneType), isinstance(sig[-1], types.NoneType))
             for sig in integrate.rk4_segment.signatures}
    assert (True, True) in kinds and (False, True) in kinds
