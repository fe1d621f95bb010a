"""Suite-wide set-up: Python's SIGINT handler, and the robots the bad-input tests share.

The Ctrl-C tests (a run stopped with its samples, exit 130) need SIGINT delivered as a terminal
delivers it. A shell script that starts the suite in the background (`make test &`) starts it with
SIGINT ignored, and every process it spawns inherits that: those tests then fail for a reason that
is not the code's. Each test process restores Python's own handler (its subprocesses then start with
the default disposition)."""

import signal

import pytest

import flexspace
from test_bad_input import free_robot, small_robot

if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture(scope="module")
def arm():
    """The fixed-base flexible arm with a friction joint of the bad-input tests (test_bad_input.small_robot)."""
    return flexspace.robot_from_dict(small_robot())


@pytest.fixture(scope="module")
def free():
    """The free-floating robot of the bad-input tests (test_bad_input.free_robot)."""
    return flexspace.robot_from_dict(free_robot())
