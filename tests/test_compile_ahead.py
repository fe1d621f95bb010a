"""The first run's loop compiled in a second process while the run is checked (simulation/ahead.py,
app/warmup.compile_ahead; issue 18). The compile itself is timed in `make bench` (the cold first
run), not here: these tests check the pieces on the warm cache, each in well under a second."""

import os
import time
import types

import numpy as np
import pytest

import flexspace
from flexspace.app import warmup
from flexspace.io import scenario
from flexspace.simulation import ahead, integrate
from flexspace.simulation.driver import CtrlC


def _dispatcher_with_index(path):
    return types.SimpleNamespace(_cache=types.SimpleNamespace(_cache_file=types.SimpleNamespace(_index_path=str(path))))


def test_cached_reads_the_kernel_cache_index(tmp_path):
    index = tmp_path / "integrate.rk4_segment-1.py311.nbi"
    assert not ahead.cached(_dispatcher_with_index(index))
    index.write_bytes(b"")
    assert ahead.cached(_dispatcher_with_index(index))
    assert ahead.cached(integrate.rk4_segment)  # the suite runs on the warm cache (make test warms it first)
    assert ahead.cached(lambda: None)  # not a cached kernel: nothing to compile ahead


def test_wait_returns_when_the_second_process_ends():
    ahead.start("import time; time.sleep(0.6)")
    assert ahead.running()
    t0 = time.perf_counter()
    ahead.wait()
    assert time.perf_counter() - t0 > 0.3
    assert not ahead.running()
    ahead.wait()  # nothing pending: returns at once


def test_ctrl_c_while_waiting_stops_the_second_process():
    ahead.start("import time; time.sleep(60)")
    proc = ahead._pending[0]
    t0 = time.perf_counter()
    with CtrlC() as ctrl_c:
        ctrl_c.requested = True  # as the command line's handler sets it on Ctrl-C
        with pytest.raises(KeyboardInterrupt):
            ahead.wait()
    assert time.perf_counter() - t0 < 5
    assert proc.poll() is not None and not ahead.running()


def test_simulate_waits_for_the_loop_before_running_it(monkeypatch):
    calls = []
    monkeypatch.setattr(ahead, "wait", lambda: calls.append("wait"))
    r = flexspace.preset("paper")
    res = flexspace.simulate(r, 0.002, inputs=r.joint_actuation() @ np.ones(6), dt=1e-3, friction="off")
    assert res.ok and calls == ["wait"]
    flexspace.simulate(r, 0.002, dt=1e-3, friction="off", check_only=True)
    assert calls == ["wait"]  # a check runs no kernel of the loop


def test_compile_runs_runs_every_variant_for_two_steps(monkeypatch, tmp_path):
    import flexspace.simulation.driver as driver

    seen = []
    real = driver.simulate

    def spy(robot, t_end, *a, **kw):
        seen.append((robot.description.spec.name, t_end, kw.get("_ahead"), kw.get("sample_dt")))
        return real(robot, t_end, *a, **kw)

    monkeypatch.setattr(driver, "simulate", spy)
    monkeypatch.chdir(tmp_path)
    sc = scenario.load_scenario("paper-4.1-verification")
    warmup.compile_runs(str(sc.source))
    assert len(seen) == len(sc.spec.variants) == 2
    dt = sc.spec.integrator.dt
    assert all(t == pytest.approx(2 * dt) and flag is True and s == dt for _, t, flag, s in seen)
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_compile_ahead_starts_only_on_a_cold_cache(monkeypatch):
    started = []
    monkeypatch.setattr(ahead, "start", started.append)
    sc = scenario.load_scenario("paper-4.1-verification")
    assert not warmup.compile_ahead(sc) and started == []  # warm: no second process
    monkeypatch.setattr(ahead, "cached", lambda k: False)
    if (os.cpu_count() or 1) < 2:
        assert not warmup.compile_ahead(sc)
        return
    assert warmup.compile_ahead(sc)
    assert started == [f"from flexspace.app.warmup import compile_runs; compile_runs({str(sc.source)!r})"]
    scipy = types.SimpleNamespace(source="s.toml", spec=sc.spec.model_copy(
        update={"integrator": sc.spec.integrator.model_copy(update={"method": "RK45"})}))
    assert not warmup.compile_ahead(scipy)  # SciPy's methods: no compiled loop to compile ahead


def test_compile_ahead_looks_for_the_loop_the_scenario_runs(monkeypatch):
    asked = []
    monkeypatch.setattr(ahead, "start", lambda code: None)
    monkeypatch.setattr(ahead, "cached", lambda k: asked.append(k) or True)
    warmup.compile_ahead(scenario.load_scenario("paper-4.1-verification"))
    assert set(asked) == {integrate.rk4_segment}
    asked.clear()
    warmup.compile_ahead(scenario.load_scenario("paper-4.3-tracking"))  # controllers: the loop with the law inside
    assert set(asked) == {integrate.rk4_feedback}


def test_demo_warms_the_cache_on_every_core_only_when_it_is_cold(monkeypatch, tmp_path):
    import flexspace.app.demo as demo
    from flexspace.app import cli

    calls = []
    monkeypatch.setattr(warmup, "warmup", lambda jobs: calls.append(("warmup", tuple(jobs))))
    monkeypatch.setattr(demo, "run_demo", lambda out, **kw: calls.append(("demo", out)) or tmp_path / "report.md")
    args = types.SimpleNamespace(output=tmp_path, no_crosscheck=True)
    assert warmup.warm_for("demo")
    cli.cmd_demo(args)
    assert calls == [("demo", tmp_path)]
    calls.clear()
    monkeypatch.setattr(ahead, "cached", lambda k: False)
    assert not warmup.warm_for("demo")
    cli.cmd_demo(args)
    assert calls == [("warmup", ("demo",)), ("demo", tmp_path)]


def test_compile_outputs_calls_the_kernels_of_the_result_and_the_figures(monkeypatch):
    r = flexspace.preset("paper")
    called = []
    for name in ("momentum", "body_poses", "point"):
        real = getattr(r, name)
        monkeypatch.setattr(r, name, lambda *a, _n=name, _f=real, **k: called.append(_n) or _f(*a, **k))
    warmup.compile_outputs(r, figures=False)
    assert called == ["momentum"]
    warmup.compile_outputs(r)
    assert called == ["momentum", "momentum", "body_poses", "point"]
