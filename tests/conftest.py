"""Suite-wide set-up.

The Ctrl-C tests (a run stopped with its samples, exit 130) need SIGINT delivered as a terminal
delivers it. A shell script that starts the suite in the background (`make test &`) starts it with
SIGINT ignored, and every process it spawns inherits that: those tests then fail for a reason that
is not the code's. Each test process restores Python's own handler (its subprocesses then start with
the default disposition)."""

import signal

if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
