"""Figures drawn in a forked process while the command goes on (app/background.py): the answers come
back in order, a child's error is raised as the child raised it, Ctrl-C leaves no temporary file, and
`flexspace run` of a scenario with two variants writes every figure and GIF of both."""

from __future__ import annotations

import os
import time

import pytest

from flexspace.app.background import Drawing, _forking
from flexspace.app.cli import main as cli
from flexspace.errors import OutputError
from flexspace.io.atomic import atomic_path

from test_bad_input import small_robot, toml
from test_bad_input_runs2 import arm_scenario

pytestmark = pytest.mark.skipif(not _forking(), reason="figures are drawn in place without fork and a second core")


def _answer(x):
    return (os.getpid(), x)


def _fails(path):
    time.sleep(0.3)
    raise OutputError(f"{path}: cannot write: No space left on device")


def _sleep_then_answer(x):
    time.sleep(0.5)
    return (os.getpid(), x)


def test_answers_in_submission_order_from_children():
    """A job while the child's place is taken is drawn here (the command never waits for a place)."""
    with Drawing(jobs=1) as d:
        for k in range(3):
            d.submit(_sleep_then_answer, k)
        answers = d.finish()
    assert [a[1] for a in answers] == [0, 1, 2]
    assert answers[0][0] != os.getpid() and answers[1][0] == os.getpid()


def test_the_last_job_is_drawn_here():
    """Nothing more to do meanwhile: the command draws it itself instead of waiting for a child."""
    with Drawing(jobs=1) as d:
        d.submit(_answer, 0, more=False)
        (pid, _), = d.finish()
    assert pid == os.getpid()


def test_a_childs_error_is_raised_as_it_was(tmp_path):
    """In a child or here: raised by finish, after the other jobs ended."""
    for first, second in ((_fails, _answer), (_answer, _fails)):
        with Drawing(jobs=1) as d:
            d.submit(first, tmp_path / "a.png")
            d.submit(second, tmp_path / "a.png")
            with pytest.raises(OutputError, match="a.png: cannot write: No space left on device"):
                d.finish()
            assert not d.running


def _write_slowly(path, started):
    with atomic_path(path) as tmp:
        tmp.write_text("half")
        started.write_text("")
        time.sleep(30)
    return path


def test_stop_interrupts_the_children_and_leaves_no_partial_file(tmp_path):
    target, started = tmp_path / "fig.png", tmp_path / "started"
    d = Drawing(jobs=1)
    d.submit(_write_slowly, target, started)
    t0 = time.monotonic()
    while not started.exists() and time.monotonic() - t0 < 20:
        time.sleep(0.01)
    assert started.exists()
    t0 = time.monotonic()
    d.stop()
    assert time.monotonic() - t0 < 5  # SIGINT: the child's atomic write ends at once
    assert sorted(p.name for p in tmp_path.iterdir()) == ["started"]  # no fig.png, no .fig.png.*.part.png


def test_an_exception_in_the_command_stops_the_children(tmp_path):
    target, started = tmp_path / "fig.png", tmp_path / "started"
    with pytest.raises(KeyboardInterrupt):
        with Drawing(jobs=1) as d:
            d.submit(_write_slowly, target, started)
            while not started.exists():
                time.sleep(0.01)
            raise KeyboardInterrupt
    assert sorted(p.name for p in tmp_path.iterdir()) == ["started"]


def test_run_of_two_variants_writes_both_variants_figures(tmp_path, capsys):
    (tmp_path / "arm.toml").write_text(toml(small_robot()))
    data = arm_scenario()
    data["animation"] = True
    data["variants"] = [{"name": "a"}, {"name": "b", "overrides": {"joints.hub.stiffness": 300.0}}]
    (tmp_path / "s.toml").write_text(toml(data))
    assert cli(["run", str(tmp_path / "s.toml"), "-o", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    names = sorted(p.name for p in (tmp_path / "o").iterdir() if not p.name.startswith(".flexspace"))
    for v in ("a", "b"):
        assert out.count(f"animation: {tmp_path / 'o' / f's-{v}-anim.gif'}") == 1
        for fig in ("joint-angles", "deflections", "torques"):
            assert f"s-{v}-{fig}.png" in names and f"s-{v}-{fig}.pdf" in names
        assert f"s-{v}-anim.gif" in names and f"s-{v}.nc" in names
    assert not [n for n in names if ".part" in n]
