"""A one-line notice while Numba compiles flexspace's kernels (the first run on a machine, or after
the kernels' source changed), instead of a silent wait of minutes.

Numba raises a ``numba:compile`` event only for a real compilation (a kernel loaded from the
cache raises none), so nothing is printed once the cache is warm. On a terminal the line counts
up (kernels done, seconds); otherwise it is printed once at the start and once at the end.
``FLEXSPACE_QUIET=1`` silences it.
"""

from __future__ import annotations

import os
import sys
import time

from numba.core import event


class CompileNotice(event.Listener):
    """Prints the notice for compilations of flexspace's own kernels (to stderr)."""

    def __init__(self, stream=None):
        self.stream = stream
        self.depth = 0  # nested compilations: a kernel compiles its callees inside its own compile
        self.t0 = 0.0
        self.done = 0

    def _ours(self, ev) -> bool:
        disp = (ev.data or {}).get("dispatcher")
        mod = getattr(getattr(disp, "py_func", None), "__module__", "") or ""
        return mod.startswith("flexspace")

    def _out(self):
        return self.stream if self.stream is not None else sys.stderr

    def on_start(self, ev):
        if not self._ours(ev):
            return
        if self.depth == 0:
            self.t0, self.done = time.perf_counter(), 0
            out = self._out()
            out.write("flexspace: compiling kernels (first run only; cached for the next runs) ...")
            out.write("" if out.isatty() else "\n")
            out.flush()
        self.depth += 1

    def on_end(self, ev):
        if not self._ours(ev) or self.depth == 0:
            return
        self.depth -= 1
        self.done += 1
        out = self._out()
        dt = time.perf_counter() - self.t0
        if out.isatty():
            out.write(f"\rflexspace: compiling kernels (first run only; cached for the next runs) ... "
                      f"{self.done} done, {dt:.0f} s")
            if self.depth == 0:
                out.write("\n")
        elif self.depth == 0:
            out.write(f"flexspace: {self.done} kernel{'s' if self.done != 1 else ''} compiled in {dt:.0f} s\n")
        out.flush()


_INSTALLED: list[CompileNotice] = []


def install() -> None:
    """Register the notice once per process (flexspace/__init__.py), unless FLEXSPACE_QUIET is set."""
    if _INSTALLED or os.environ.get("FLEXSPACE_QUIET", "") not in ("", "0"):
        return
    notice = CompileNotice()
    event.register("numba:compile", notice)
    _INSTALLED.append(notice)
