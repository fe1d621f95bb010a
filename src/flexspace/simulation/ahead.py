"""Kernels compiled ahead in a second process, while this one checks the run (issue 18: the first run).

Numba compiles in the process that calls a kernel, on one core, one kernel after the other. The
first ``flexspace run`` on a fresh machine compiles two kinds of kernels in turn: the checks before
the run (``Z`` at the initial state, the step against the highest mode: the body terms and the mass
matrix) and the run's own loop (the RK4 or implicit segment), each tens of seconds. They share no
compiled code (each Numba library is compiled whole, callees included), so a second process can
compile the loop into the kernel cache while this one compiles the checks; the run then loads the
loop from the cache instead of compiling it. :func:`start` spawns that process (the app layer says
what it compiles); :func:`wait` is called by ``simulate`` just before the run's first kernel call, so
that the loop is read from the cache, not compiled a second time.

A second process that fails, or compiles something other than what the run needs, costs time but
never a wrong result: a kernel not in the cache is compiled by the run as before. Numba writes its
cache files atomically, so two processes compiling one kernel at once is safe too.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

_pending: list[subprocess.Popen] = []


def cached(kernel) -> bool:
    """Whether Numba's cache holds any compiled version of the dispatcher ``kernel`` (its index
    file exists): False on a fresh machine and after a kernel's source changed (the cache
    directory is keyed by the kernels' sources, flexspace/__init__.py)."""
    try:
        return os.path.exists(kernel._cache._cache_file._index_path)
    except AttributeError:  # not a cached dispatcher (NUMBA_DISABLE_JIT): nothing to compile
        return True


def start(code: str) -> None:
    """Run the Python source ``code`` in a second interpreter, quiet (no compile notice), in the
    background; :func:`wait` waits for it."""
    env = dict(os.environ, FLEXSPACE_QUIET="1")
    _pending.append(subprocess.Popen([sys.executable, "-c", code], env=env, stdin=subprocess.DEVNULL,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                     start_new_session=True))  # Ctrl-C goes to this process, not to it


def running() -> bool:
    return any(p.poll() is None for p in _pending)


def wait(poll: float = 0.05) -> None:
    """Wait for the processes :func:`start` spawned. Ctrl-C here (also one the caller takes as a
    flag, driver.CtrlC) stops them and raises KeyboardInterrupt: nothing of the run is computed yet."""
    if not _pending:  # (the common case: nothing is touched, not even the Ctrl-C handler)
        return
    from flexspace.simulation.driver import CtrlC

    try:
        with CtrlC() as ctrl_c:
            while running():
                if ctrl_c.stop:
                    raise KeyboardInterrupt
                time.sleep(poll)
    finally:
        stop()


def stop() -> None:
    """Stop the processes :func:`start` spawned (the command ended before the run)."""
    for p in _pending:
        if p.poll() is None:
            p.kill()
            p.wait()
    _pending.clear()
