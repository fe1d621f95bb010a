"""``flexspace warmup``: compile the kernels a run needs ahead of time, on all cores.

Numba compiles a kernel the first time it is called, one after the other, on one core: the first
``make demo`` on a fresh machine spends minutes there. The kernels fall into groups that share no
compiled code (each Numba library is compiled whole, callees included), so the groups compile in
separate processes side by side into the one kernel cache, which every later run loads in about a
second. Each job is a tiny run of the paper preset that calls the kernels of its group.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed


def _simulate():
    import numpy as np

    from flexspace.robot import preset
    from flexspace.simulation.driver import simulate

    r = preset("paper")
    u = r.joint_actuation() @ np.ones(6)
    simulate(r, 0.002, inputs=u, dt=1e-3, friction="off")  # the frictionless loop: no friction code (paper 4.1)
    simulate(r, 0.002, inputs=u, dt=1e-3, friction="implicit")


def _implicit():
    import numpy as np

    from flexspace.robot import preset
    from flexspace.simulation.driver import simulate

    r = preset("paper")
    simulate(r, 0.002, inputs=r.joint_actuation() @ np.ones(6), dt=1e-3, method="implicit", friction="implicit",
             _ahead=True)  # (the checks' kernels are the simulate job's: not compiled twice at once)


def _controller(kind):
    def job():
        import numpy as np

        from flexspace.robot import preset
        from flexspace.simulation import control, trajectory
        from flexspace.simulation.driver import simulate

        r = preset("paper")
        tr = trajectory.Quintic(np.zeros(6), np.full(6, 0.01), 0.01)
        law = {"paper": control.PaperComputedTorque, "pd": control.JointPD}[kind]
        # the laws share one compiled loop (the realisable computed torque runs in the paper controller's); the
        # PD job compiles its frictionless form (no friction compensation)
        simulate(r, 0.002, inputs=law(r, tr, control_dt=1e-3), dt=1e-3, friction="off" if kind == "pd" else "auto",
                 _ahead=True)

    return job


def _prescribed():
    from flexspace.robot import robot_from_dict
    from flexspace.simulation.driver import simulate
    from flexspace.simulation.trajectory import RampToRate

    # a hub driven at a prescribed rate, carrying a beam (the spin-up benchmark's kind of run)
    r = robot_from_dict({
        "name": "hub-beam",
        "bodies": [{"name": "hub", "type": "rigid", "mass": 1.0, "inertia": [1.0, 1.0, 1.0]},
                   {"name": "arm", "type": "beam", "length": 2.0, "rhoA": 8.0, "EIy": 8000.0, "EIz": 8000.0,
                    "modes_y": 1, "modes_z": 1}],
        "joints": [{"name": "ground", "type": "fixed", "child": "hub"},
                   {"name": "spin", "type": "revolute", "parent": "hub", "child": "arm", "axis": [0, 0, 1]}]})
    simulate(r, 0.002, motion={"spin": RampToRate(1.0, 0.01)}, dt=1e-3, _ahead=True)



def _robot_calls():
    import numpy as np

    from flexspace.robot import preset

    r = preset("paper")
    q, v = r.neutral(), np.zeros(r.nv)
    r.forward_dynamics(q, v)
    r.friction_dynamics(q, v)
    r.inverse_dynamics(q, v, np.zeros(r.nv))
    r.mass_matrix(q)
    r.momentum(q, v)
    r.energy(q, v)
    # the other calls of the object API the analyses and the tests make (each its own small kernel)
    r.point("link2", "tip", q)
    r.reaction_wrenches(q, v)
    r.friction_torques(q, v, np.zeros(r.nv))
    r.body_momenta(q, v)
    r.dissipation(q, v)


def _batch_calls():
    import numpy as np

    from flexspace.robot import preset

    r = preset("paper")
    Q, V = np.tile(r.neutral(), (2, 1)), np.zeros((2, r.nv))
    r.forward_dynamics_batch(Q, V)
    r.forward_dynamics_batch(Q, V, friction="implicit")


def _linear_columns():
    import numpy as np

    from flexspace.analysis.linearize import COMPLEX_STEP, _column_plan
    from flexspace.robot import preset

    # the complex-step columns of the linear models alone (linearize calls them with the same types): the
    # complex-valued dynamics share no compiled code with the real-valued dynamics of every other job
    r = preset("paper")
    first = _column_plan(r).first
    Q, V = np.empty((first.size, r.nq), complex), np.zeros((first.size, r.nv), complex)
    Q[:] = r.neutral()
    r._linear_columns(r.neutral(), np.zeros(r.nv), np.zeros(r.nv), Q, V, first, COMPLEX_STEP, np.zeros((1, r.nv)))


def _linearize():
    from flexspace.analysis.linearize import linearize
    from flexspace.robot import preset

    linearize(preset("paper"))


def warm_for(group: str) -> bool:
    """Whether the kernel cache holds the run loops of the jobs of ``group`` (:data:`GROUPS`): the loop
    with a controller inside and the open-loop one (each job compiles one of them, or both)."""
    from flexspace.simulation import ahead, integrate

    loops = [integrate.rk4_segment] + ([integrate.rk4_feedback] if any(
        j in ("paper-controller", "pd") for j in job_names([group])) else [])
    return all(ahead.cached(k) for k in loops)


def compile_runs(source: str) -> None:
    """The second process of :func:`compile_ahead`: every variant of the scenario file ``source`` run for
    two steps (two control cycles with a controller), the results dropped, so that their loops are in the
    cache when the real runs call them (the kernels of the checks and of the result, the body terms
    among them, are compiled by the first process meanwhile). A variant that cannot run so is left to
    its real run (it compiles what it needs, or reports the error)."""
    from flexspace.io import scenario
    from flexspace.simulation.driver import DEFAULT_DT, simulate

    sc = scenario.load_scenario(source)
    for v in sc.spec.variants or [None]:
        try:
            robot, _, q0, v0, inputs, _, _, friction = scenario.prepare(sc, v, check=False)
            kw = scenario._simulate_kwargs(sc, robot, friction)
            dt = kw.get("dt") or DEFAULT_DT
            kw["sample_dt"] = dt
            simulate(robot, min(sc.spec.duration, 2 * (getattr(inputs, "control_dt", None) or dt)), q0, v0,
                     inputs=inputs, _ahead=True, **kw)
        except Exception:  # noqa: BLE001 (the real run says what is wrong)
            continue


def compile_outputs(robot, figures: bool = True) -> None:
    """Compile (by calling them once) the kernels a run's result file and, with ``figures``, its figures
    and animation call (io/results.py: the momentum; io/plots.py: the body poses and points on the
    beams): what the first process of a cold `flexspace run` does while the second compiles the loops."""
    import numpy as np

    q = robot.neutral()
    beams = [t.name for t in robot.description.tree if t.body.kind == "beam"]
    try:  # only a head start: whatever fails here fails again where the run's outputs are made, and is said there
        robot.momentum(q, np.zeros(robot.nv))
        if figures and beams:
            robot.body_poses(q)
            robot.point(beams[0], [0.0, 0.0, 0.0], q)
    except Exception:  # noqa: BLE001
        pass


def compile_ahead(sc) -> bool:
    """Start compiling the run loops of the loaded scenario ``sc`` in a second process
    (:func:`compile_runs`, simulation/ahead.py) when the kernel cache does not hold its method's loop
    yet and there is a second core: the first run on a machine then compiles its checks here and its
    loop there at the same time. True if it started."""
    from flexspace.simulation import ahead, implicit, integrate
    from flexspace.simulation.driver import FIXED_STEP_METHODS

    method = sc.spec.integrator.method
    loops = [implicit.ga_segment]
    if method == "rk4":  # the loop with a controller inside, or the open-loop one, per variant
        loops = [integrate.rk4_feedback if sc.spec.inputs.type == "controller" or getattr(v, "controller", None)
                 else integrate.rk4_segment for v in sc.spec.variants or [None]]
    if method not in FIXED_STEP_METHODS or method == "auto" or (os.cpu_count() or 1) < 2 \
            or all(ahead.cached(k) for k in loops):  # ("auto" chooses its loop at the run)
        return False
    ahead.start(f"from flexspace.app.warmup import compile_runs; compile_runs({str(sc.source)!r})")
    return True


# name -> (what it compiles, the job)
JOBS = {
    "simulate": ("the RK4 loop without and with the friction loop (simulate)", _simulate),
    "implicit": ("the implicit loop, generalized-alpha and Radau IIA, with the friction loop (simulate method='implicit', "
                 "'radau3')", _implicit),
    "paper-controller": ("the RK4 loop with the paper's computed torque inside (paper 4.3)", _controller("paper")),
    "pd": ("the RK4 loop with the joint PD inside, without friction", _controller("pd")),
    "prescribed": ("the RK4 loop with a prescribed joint motion (the hybrid solve), without friction",
                   _prescribed),
    "robot": ("the Robot calls (forward, friction, inverse dynamics, Z, diagnostics)", _robot_calls),
    "batch": ("the batched forward and friction dynamics (forward_dynamics_batch; the analyses use it)",
              _batch_calls),
    "linear-columns": ("the complex-step inverse dynamics of the linear models (linearize's columns)",
                       _linear_columns),
    "linearize": ("the rest of the linear models (linearize)", _linearize),
}


# The jobs `flexspace demo` needs (its scenarios, the cross-check, the system modes: measured with an empty
# cache, the demo then compiles two small kernels of 1 s): `make demo` warms only these, 91 s on two cores
# against 223 s for all (a fresh clone, 2026-12-18)
GROUPS = {"demo": ("simulate", "paper-controller", "robot")}


def _run(name: str) -> tuple[str, float]:
    t0 = time.perf_counter()
    JOBS[name][1]()
    return name, time.perf_counter() - t0


# Each job's compile time in `flexspace warmup` (s, this 2-core machine, 2026-12-18, a fresh clone's .ci/run: the
# other worker busy, the jobs after the opening pair loading the real-valued dynamics the implicit job compiled):
# after OPENING the jobs start longest first, so that the processes end together (a long job started last keeps
# one core busy alone). (The realisable computed torque has no job: it runs in the paper controller's compiled
# loop, which a job of its own compiled a second time when the two ran at once: 43 s more in `make demo`.)
JOB_SECONDS = {"implicit": 151, "linear-columns": 84, "prescribed": 40, "paper-controller": 39, "simulate": 38,
               "robot": 27, "pd": 22, "linearize": 15, "batch": 15}


# The jobs that start first, in this order, when asked for: the longest, and the one that shares no compiled
# code with it. Every other job compiles the real-valued dynamics (the friction loop, the articulated solve,
# the body terms: about 45 s), and two processes that start together compile them twice at once; started
# beside the complex-valued columns, the implicit loop compiles them alone, and the jobs after load them.
OPENING = ("implicit", "linear-columns")


def job_names(jobs) -> list[str]:
    """``jobs`` (None: all) with each group of :data:`GROUPS` replaced by its jobs, each name once:
    :data:`OPENING` first, then longest first (:data:`JOB_SECONDS`)."""
    names = []
    for n in (list(JOBS) if not jobs else list(jobs)):
        for job in GROUPS.get(n, (n,)):
            if job not in names:
                names.append(job)
    return sorted(names, key=lambda n: (OPENING.index(n) if n in OPENING else len(OPENING), -JOB_SECONDS.get(n, 0)))


def warmup(jobs=None, workers: int | None = None, echo=print) -> dict[str, float]:
    """Run ``jobs`` (names of :data:`JOBS`, or of a group of them in :data:`GROUPS`; default all) in
    ``workers`` processes (default: one per core, at most one per job). Returns the wall time of each (s)."""
    from flexspace.errors import ModelError

    names = job_names(jobs)
    unknown = [n for n in names if n not in JOBS]
    if unknown:
        raise ModelError(f"warmup: unknown job {unknown[0]!r} (jobs: {', '.join(JOBS)}; groups: {', '.join(GROUPS)})")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ModelError(f"--workers: must be an integer >= 1, not {workers!r}")
    n = min(len(names), workers or os.cpu_count() or 1)
    echo(f"flexspace: compiling the kernels of {len(names)} jobs in {n} processes (first run only) ...")
    t0 = time.perf_counter()
    times = {}
    import multiprocessing

    quiet = os.environ.get("FLEXSPACE_QUIET")
    os.environ["FLEXSPACE_QUIET"] = "1"  # inherited by the workers (they import flexspace first): the parent reports
    try:
        with ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = [pool.submit(_run, name) for name in names]
            for fut in as_completed(futures):
                name, dt = fut.result()
                times[name] = dt
                echo(f"  {name}: {JOBS[name][0]}: {dt:.0f} s")
    finally:
        if quiet is None:
            del os.environ["FLEXSPACE_QUIET"]
        else:
            os.environ["FLEXSPACE_QUIET"] = quiet
    echo(f"flexspace: kernels ready in {time.perf_counter() - t0:.0f} s")
    return times
