"""The ``flexspace`` command's entry point, outside the package so that it runs before the package
imports: Ctrl-C during that import (Numba and the kernel cache, about a second) exits 130 with one
line, as it does at any later moment (flexspace.app.cli.main; docs/errors.md)."""

import os
import signal
import sys


def main() -> int:
    pressed = []

    def on_sigint(signum, frame):
        pressed.append(True)
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGINT, on_sigint)
    try:
        from flexspace.app.cli import main as cli
    except BaseException:
        # a C extension being imported can turn the KeyboardInterrupt into another error (NumPy's
        # "PyCapsule_Import could not import module 'datetime'"): the key decides, not the exception
        if not pressed:
            raise
    if pressed:  # nothing was computed yet: exit at once, also when an importer swallowed the key
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        print("flexspace: interrupted", file=sys.stderr, flush=True)
        os._exit(130)
    signal.signal(signal.SIGINT, old)
    try:
        code = cli()
    except KeyboardInterrupt:  # outside the command's own handling (its parser's imports, say): still one line
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        print("flexspace: interrupted", file=sys.stderr, flush=True)
        return 130
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the work is done and saved: Ctrl-C cannot cut the exit short
    return _exit(code)


def _exit(code: int):
    """Exit with ``code`` after the exit handlers and the flush of the output, without the interpreter's
    teardown: freeing the modules and objects of Numba, LLVM, SciPy and matplotlib took 1.3-1.5 s after
    every command's last line here, and a command has nothing left to clean up (its files are written
    and closed, its child processes joined)."""
    import atexit

    code = 0 if code is None else int(code)
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (`flexspace info x | head`): nothing more to say there
            code = code or 1
    os._exit(code)


if __name__ == "__main__":
    sys.exit(main())
