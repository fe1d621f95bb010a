"""The ``flexspace`` command's entry point, outside the package so that it runs before the package
imports: Ctrl-C during that import (Numba and the kernel cache, about a second) exits 130 with one
line, as it does at any later moment (flexspace.app.cli.main; docs/errors.md)."""

import os
import signal
import sys


def main() -> int:
    try:
        from flexspace.app.cli import main as cli
    except KeyboardInterrupt:
        # nothing was computed yet; exit at once: a half-imported package must not run its shutdown code,
        # and a second Ctrl-C must not turn the exit into a traceback
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        print("flexspace: interrupted", file=sys.stderr, flush=True)
        os._exit(130)
    code = cli()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the work is done and saved: Ctrl-C cannot cut the exit short
    return code


if __name__ == "__main__":
    sys.exit(main())
