"""Parameter sweeps on a 2-worker Dask LocalCluster: agreement with one-by-one runs, resume,
a lost worker, a failing run, and a malformed file."""

import os
import signal

import numpy as np
import pytest

import flexspace
from flexspace.app import sweep
from flexspace.app.cli import main as cli
from flexspace.io.scenario import load_scenario

SWEEP = """
name = "tiny"
scenario = "paper-4.2-friction"
variant = "flexible-friction"
reference_variant = "flexible-frictionless"
duration = {duration}
metrics = ["friction_lag", "max_deflection"]
[[parameters]]
name = "mu"
key = "joints.*.friction.mu"
values = {mu}
[[parameters]]
name = "k"
key = ["joints.joint1.stiffness", "joints.joint2.stiffness"]
values = [600.0, 1200.0]
"""


@pytest.fixture(scope="module")
def client():
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


def write(tmp_path, duration=0.1, mu="[0.0, 0.2]"):
    f = tmp_path / "sweep.toml"
    f.write_text(SWEEP.format(duration=duration, mu=mu))
    return f


def test_sweep_matches_runs_done_one_by_one(client, tmp_path):
    f = write(tmp_path)
    rows = sweep.run_sweep(f, tmp_path / "out", client=client)
    assert len(rows) == 4 and all(r["status"] == "ok" for r in rows.values())
    sw, _ = sweep.load_sweep(f)
    sc = load_scenario("paper-4.2-friction")
    for k, params in enumerate(sweep.samples(sw)):
        alone = sweep.run_one(sw.model_dump(), sc.text, sc.source, "", params, f"x{k}", str(tmp_path / "alone"))
        row = rows[f"run{k:04d}"]
        for key, val in alone.items():
            if not key.startswith("wall"):
                assert float(row[key]) == pytest.approx(val, rel=1e-12, abs=1e-12), key
    assert (tmp_path / "out" / "runs" / "run0003.nc").exists()
    assert sweep.summary_figures(tmp_path / "out")


def test_interrupted_sweep_resumes_with_every_run_once(client, tmp_path):
    f = write(tmp_path, mu="[0.0, 0.1, 0.2]")

    def stop_after_two(done, failed, left):
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sweep.run_sweep(f, tmp_path / "out", client=client, progress=stop_after_two)
    first = sweep.read_index(tmp_path / "out" / "index.csv")
    # the two the driver had, and any whose task wrote its file while the key was handled (docs/errors.md: every
    # run whose file is in runs/ is recorded): how many of those there are is the cluster's timing
    assert 2 <= len(first) < 6, sorted(first)
    # one finished run's file cut short on disk (found by probing: resume skipped it as ok)
    damaged = sorted(first)[0]
    path = tmp_path / "out" / "runs" / f"{damaged}.nc"
    path.write_bytes(path.read_bytes()[:200])
    stamps = {rid: (tmp_path / "out" / "runs" / f"{rid}.nc").stat().st_mtime_ns for rid in first if rid != damaged}
    seen = []
    rows = sweep.run_sweep(f, tmp_path / "out", client=client, resume=True, progress=lambda d, fl, l: seen.append(d))
    assert sorted(rows) == [f"run{k:04d}" for k in range(6)] and all(r["status"] == "ok" for r in rows.values())
    # the damaged one was run again, and the four missing from the index too, unless their tasks wrote their
    # files after the interruption (this cluster's tasks go on): those are recorded from the files, not rerun
    assert 1 <= max(seen) <= 5
    for rid, st in stamps.items():  # the intact finished one was not redone
        assert (tmp_path / "out" / "runs" / f"{rid}.nc").stat().st_mtime_ns == st
    flexspace.load_result(path)  # whole again


def test_lost_worker_loses_nothing(client, tmp_path):
    f = write(tmp_path, duration=0.4, mu="[0.0, 0.1, 0.2]")
    killed = []

    def kill_one(done, failed, left):
        if not killed and left > 1:
            workers = list(client.scheduler_info()["workers"])
            pid = client.run(os.getpid, workers=[workers[0]])[workers[0]]
            os.kill(pid, signal.SIGKILL)  # the worker dies with its task; its nanny starts a new one
            killed.append(pid)

    rows = sweep.run_sweep(f, tmp_path / "out", client=client, progress=kill_one)
    assert killed
    assert sorted(rows) == [f"run{k:04d}" for k in range(6)]
    assert all(r["status"] == "ok" for r in rows.values())
    assert len(list((tmp_path / "out" / "runs").glob("*.nc"))) == 6
    client.wait_for_workers(2, timeout=60)


def test_bad_run_is_refused_before_any_task(client, tmp_path):
    f = tmp_path / "sweep.toml"
    f.write_text(SWEEP.format(duration=0.1, mu="[0.1]").replace("values = [600.0, 1200.0]", "values = [-5.0, 1200.0]"))
    with pytest.raises(sweep.ModelError, match=r"run0000 .*stiffness k > 0"):
        sweep.run_sweep(f, tmp_path / "out", client=client)
    assert not (tmp_path / "out" / "index.csv").exists()


def test_failing_run_is_recorded_and_the_sweep_goes_on(client, tmp_path):
    f = tmp_path / "sweep.toml"  # a valid run that blows up: RK4 at 5e-4 s is unstable for k = 1e9
    f.write_text(SWEEP.format(duration=0.1, mu="[0.1]").replace("values = [600.0, 1200.0]", "values = [1e9, 1200.0]"))
    rows = sweep.run_sweep(f, tmp_path / "out", client=client)
    assert rows["run0000"]["status"] == "failed"
    assert "t = " in rows["run0000"]["error"]
    assert rows["run0001"]["status"] == "ok"


def test_malformed_sweep_file_gives_one_line(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text('name = "x"\nscenario = "paper-4.2-friction"\nmode = "diagonal"\n[[parameters]]\nkey = "gravity"\n')
    assert cli(["sweep", str(f), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("flexspace: error: ") and "\n" not in err and "mode" in err


def test_latin_hypercube_covers_every_stratum():
    sw = sweep.SweepFile.model_validate({"name": "l", "scenario": "s", "mode": "lhs", "samples": 8, "seed": 3,
                                         "parameters": [{"key": "a", "min": 0.0, "max": 1.0},
                                                        {"key": "b", "min": 10.0, "max": 20.0}]})
    s = sweep.samples(sw)
    assert len(s) == 8
    for key, lo in (("a", 0.0), ("b", 10.0)):
        x = np.array([d[key] for d in s])
        strata = np.floor((x - lo) / ((1.0 if key == "a" else 10.0) / 8)).astype(int)
        assert sorted(strata) == list(range(8))


def test_a_directory_with_files_a_sweep_writes_but_no_sweep_json_is_refused(tmp_path, capsys):
    """The user's own summary-max_deflection.png/pdf in -o (no sweep.json, index.csv or runs) were
    overwritten by the sweep's summaries (found by probing); a sweep.json flexspace did not write was
    taken for another sweep's and replaced with --overwrite. Now refused, nothing written."""
    f = write(tmp_path, mu="[0.1]")
    out = tmp_path / "out"
    out.mkdir()
    for name in ("summary-max_deflection.png", "summary-max_deflection.pdf"):
        (out / name).write_text("mine")
    for extra in ([], ["--overwrite"]):
        assert cli(["sweep", str(f), "-o", str(out), "--workers", "1", *extra]) == 2
        err = capsys.readouterr().err.strip()
        assert err == (f"flexspace: error: {out}: holds summary-max_deflection.png, summary-max_deflection.pdf "
                       "(files a sweep writes) of unknown origin: no sweep.json of a flexspace sweep says they are "
                       "a sweep's; flexspace replaces or deletes only a sweep's own files (named in its sweep.json), "
                       "so not these even with --overwrite: use another output directory, or remove them yourself")
        mine = ["summary-max_deflection.pdf", "summary-max_deflection.png"]
        assert sorted(p.name for p in out.iterdir()) == mine and all((out / p).read_text() == "mine" for p in mine)
    other = tmp_path / "other"
    other.mkdir()
    (other / "sweep.json").write_text('{"my": "settings"}\n')
    manifest = {"sweep": "tiny", "definition": "1"}
    with pytest.raises(sweep.OutputError, match=r"holds sweep\.json \(files a sweep writes\) of unknown origin"):
        sweep.claim_directory(other, manifest, resume=False, overwrite=True)
    assert (other / "sweep.json").read_text() == '{"my": "settings"}\n'
    (other / "sweep.json").unlink()  # an empty directory, or a user's file the sweep never writes: fine
    (other / "notes.txt").write_text("mine")
    sweep.claim_directory(other, manifest, resume=False, overwrite=False)
    assert (other / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("param,mode,message", [
    ({"min": 100.0, "max": 1000.0, "n": 1}, "grid",
     "parameters[0]: parameter 'k': n = 1 with min < max would run min (100.0) only and drop max (1000.0); n must "
     "be at least 2 (or give values = [100.0])"),
    ({"values": [400.0, 400.0]}, "grid",
     "(top level): parameter 'k': the value 400.0 is given twice (its runs would repeat); give each value once"),
    ({"values": [400, 500.0, 400.0]}, "random",
     "(top level): parameter 'k': the value 400.0 is given twice (its runs would repeat); give each value once"),
    ({"min": 100.0, "max": 100.0, "n": 3}, "grid",
     "(top level): parameter 'k': min = max = 100.0 gives n = 3 equal values (the same run 3 times); give "
     "values = [100.0]"),
    ({"min": 100.0, "max": 100.0}, "grid",
     "(top level): parameter 'k': min = max = 100.0 gives n = 5 equal values (the same run 5 times); give "
     "values = [100.0]"),
])
def test_a_parameter_that_would_drop_a_value_or_repeat_a_run_is_refused(tmp_path, param, mode, message):
    """n = 1 kept min and dropped max; values = [400, 400] and min = max with n = 3 ran identical runs
    (found by probing)."""
    f = tmp_path / "s.toml"
    body = "".join(f"{k} = {v!r}\n" for k, v in param.items())
    f.write_text(f'name = "w"\nscenario = "paper-4.2-friction"\nmode = "{mode}"\n[[parameters]]\nname = "k"\n'
                 f'key = "joints.joint1.stiffness"\n{body}')
    with pytest.raises(sweep.ModelError) as e:
        sweep.load_sweep(f)
    assert str(e.value) == f"{f}: {message}"


def test_list_mode_refuses_a_repeated_run_not_a_repeated_value():
    base = {"name": "l", "scenario": "s", "mode": "list"}
    ok = sweep.SweepFile.model_validate({**base, "parameters": [{"key": "a", "values": [1.0, 1.0, 2.0]},
                                                                {"key": "b", "values": [10.0, 20.0, 10.0]}]})
    assert len(sweep.samples(ok)) == 3  # a value twice in one parameter, every run different
    with pytest.raises(ValueError, match=r"mode 'list': run 3 \(a = 1, b = 10.0\) repeats run 1; give each run once"):
        sweep.SweepFile.model_validate({**base, "parameters": [{"key": "a", "values": [1.0, 2.0, 1]},
                                                               {"key": "b", "values": [10.0, 10.0, 10.0]}]})
