"""flexspace warmup (app/warmup.py): the jobs run in worker processes and leave their kernels in
the cache; bad job names and worker counts are refused in one line."""

import pytest

from flexspace.app.cli import main as cli


def test_warmup_robot_job(capsys):
    assert cli(["warmup", "--jobs", "robot", "--workers", "1"]) == 0
    out = capsys.readouterr().out
    assert "robot: the Robot calls" in out and "kernels ready in" in out


@pytest.mark.parametrize("argv, msg", [(["warmup", "--jobs", "simulate,fly"], "warmup: unknown job 'fly'"),
                                       (["warmup", "--workers", "0"], "--workers: must be an integer >= 1")])
def test_warmup_refuses(argv, msg, capsys):
    assert cli(argv) == 2
    assert msg in capsys.readouterr().err



def test_demo_group_names_jobs():
    """``--jobs demo`` (make demo) expands to jobs that exist, each once, whatever else is listed."""
    from flexspace.app import warmup as wu

    assert set(wu.GROUPS["demo"]) <= set(wu.JOBS)
    demo = sorted({"robot", "simulate", "paper-controller"}, key=lambda n: -wu.JOB_SECONDS[n])  # each once, longest first
    assert wu.job_names(["robot", "demo", "simulate"]) == demo
    assert sorted(wu.job_names(None)) == sorted(wu.JOBS) and set(wu.JOB_SECONDS) == set(wu.JOBS)
    assert wu.job_names(None)[:2] == ["implicit", "linear-columns"]  # the longest, beside the one sharing no kernel


def test_the_columns_job_compiles_the_form_linearize_calls():
    """The linear-columns job exists to compile linearize's complex-step kernel ahead: a call with other types
    (a read-only or Fortran-ordered array, another integer width) would be a second compiled form."""
    from flexspace.analysis.linearize import linearize
    from flexspace.app import warmup as wu
    from flexspace.dynamics import derivatives
    from flexspace.robot import preset

    wu.JOBS["linear-columns"][1]()
    forms = set(derivatives.inverse_dynamics_columns.signatures)
    linearize(preset("paper"))
    assert set(derivatives.inverse_dynamics_columns.signatures) == forms
