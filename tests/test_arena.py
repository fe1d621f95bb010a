"""The flat arena the per-call entries take (model/compiled.py pack, dynamics/arena.py).

The physics behind the entries is checked elsewhere against Pinocchio (test_rigid_limit,
test_articulated, test_friction all call Robot.forward_dynamics / friction_dynamics, which go
through the arena); here: the generated views are the records, the arena path gives the same
numbers as the record path bit for bit, the batch equals the single calls, and bad numbers
are still named."""

from pathlib import Path

import numpy as np
import pytest

import flexspace
from flexspace import ModelError
from flexspace.dynamics import friction as fr
from flexspace.model.compiled import pack, unpack_source, workspace


def fixed_arm():
    """A fixed-base flexible arm without friction (the friction arrays are empty)."""
    return flexspace.robot_from_dict({
        "name": "arm", "gravity": [0.0, 0.0, -9.81],
        "bodies": [{"name": "arm", "type": "beam", "length": 1.2, "rhoA": 2.7, "EIy": 150.0, "EIz": 150.0,
                    "modes_y": 2, "modes_z": 1}],
        "joints": [{"name": "hub", "type": "revolute", "child": "arm", "at": [0.0, 0.0, 0.5],
                    "axis": [0.0, 0.0, 1.0]}]})


ROBOTS = {"paper": lambda: flexspace.preset("paper"), "arm": fixed_arm}


def test_generated_unpack_is_up_to_date():
    path = Path(flexspace.__file__).parent / "dynamics" / "_unpack.py"
    assert path.read_text() == unpack_source(), "run scripts/make_unpack.py"


@pytest.mark.parametrize("name", list(ROBOTS))
def test_views_are_the_records(name):
    robot = ROBOTS[name]()
    src = robot.description.arrays
    m, w, arena = pack(src, workspace(src), copies=2)
    for f, a, b in zip(src._fields, src, m):
        assert np.array_equal(np.asarray(a), np.asarray(b)), f
        if isinstance(b, np.ndarray) and b.size:
            assert np.shares_memory(b, arena.F if b.dtype == float else arena.I), f
    assert np.array_equal(arena.F[0], arena.F[1]) and np.array_equal(arena.I[0], arena.I[1])
    w.Z[0, 0] = 7.0  # a write through a view lands in the arena's row 0
    assert 7.0 in arena.F[0] and 7.0 not in arena.F[1]


def test_a_copied_robot_keeps_its_views_in_its_arena():
    import copy
    import pickle

    robot = fixed_arm()
    for twin in (copy.deepcopy(robot), pickle.loads(pickle.dumps(robot))):
        assert np.shares_memory(twin._w.Z, twin._arena.F) and np.shares_memory(twin.model.mass, twin._arena.F)
        q, v = twin.neutral(), np.ones(twin.nv)
        assert np.array_equal(twin.forward_dynamics(q, v), robot.forward_dynamics(q, v))


def _state(robot, rng):
    q = robot.neutral()
    q[7:] = rng.normal(size=robot.nq - 7) * 0.3
    return q, rng.normal(size=robot.nv) * 0.5, rng.normal(size=robot.nv) * 10


def test_arena_path_equals_record_path():
    """Robot.forward_dynamics / friction_dynamics (arena) against friction_solve called with the
    records: the same kernel on the same numbers, so equal to the last bit."""
    robot = flexspace.preset("paper")
    rng = np.random.default_rng(3)
    m, w = robot.description.arrays, workspace(robot.description.arrays)
    for _ in range(3):
        q, v, u = _state(robot, rng)
        for mode, code in (("off", fr.OFF), ("implicit", fr.IMPLICIT)):
            ref, info = np.empty(robot.nv), np.zeros(fr.N_INFO)
            w.fT[:] = 0.0
            fr.friction_solve(m, w, q, v, u, np.zeros(m.fr_body.size), fr.friction_options(code, 1e-12, 50), ref, info)
            got = robot.forward_dynamics(q, v, u) if mode == "off" else robot.friction_dynamics(q, v, u)["vdot"]
            assert np.array_equal(got, ref), mode


def test_batch_equals_single_calls():
    robot = flexspace.preset("paper")
    rng = np.random.default_rng(4)
    Q, V, U = map(np.array, zip(*[_state(robot, rng) for _ in range(7)]))
    for friction in ("off", "implicit"):
        B = robot.forward_dynamics_batch(Q, V, U, friction=friction)
        for r in range(len(Q)):
            one = robot.forward_dynamics(Q[r], V[r], U[r]) if friction == "off" else \
                robot.friction_dynamics(Q[r], V[r], U[r])["vdot"]
            if friction == "off":  # the same kernel on the same numbers
                assert np.array_equal(B[r], one), r
            else:  # the loop's path depends on the workspace's last evaluation: equal to its tolerance
                assert np.max(np.abs(B[r] - one)) <= 1e-9 * max(1.0, np.max(np.abs(one))), r


def test_friction_batch_equals_single_calls():
    """friction_dynamics_batch: friction_dynamics's every entry per state (each loop from zero torques, as
    a call without out=), to the loop's tolerance."""
    robot = flexspace.preset("paper")
    rng = np.random.default_rng(5)
    Q, V, U = map(np.array, zip(*[_state(robot, rng) for _ in range(7)]))
    B = robot.friction_dynamics_batch(Q, V, U)
    nf = robot.model.fr_body.size
    assert len(B) == 7 and B.vdot.shape == (7, robot.nv) and B.torque.shape == (7, nf)
    assert B.wrench.shape == (7, nf, 6) and B.converged.all() and (B.iterations >= 1).all()
    for r in range(len(Q)):
        one = robot.friction_dynamics(Q[r], V[r], U[r])
        for key in ("vdot", "torque", "N1", "N2", "N3", "load", "slip_rate", "wrench"):
            ref = np.asarray(one[key])
            assert np.max(np.abs(B[key][r] - ref)) <= 1e-9 * max(1.0, np.max(np.abs(ref))), (r, key)
        assert np.array_equal(B.state[r], one.state), r
    # (the threads' workspaces start from the robot's, which the single calls changed: equal to the tolerance)
    assert np.max(np.abs(B.vdot - robot.forward_dynamics_batch(Q, V, U, friction="implicit"))) <= \
        1e-9 * max(1.0, np.max(np.abs(B.vdot)))
    zero_u = robot.friction_dynamics_batch(Q[:2], V[:2])
    assert np.array_equal(zero_u.vdot, robot.friction_dynamics_batch(Q[:2], V[:2], np.zeros((2, robot.nv))).vdot)
    bad = Q.copy()
    bad[1, 8] = np.nan
    with pytest.raises(ModelError, match=r"q\[1\]"):
        robot.friction_dynamics_batch(bad, V, U)
    with pytest.raises(ModelError, match=r"v: .*shape"):
        robot.friction_dynamics_batch(Q, V[:, :3], U)
    plain = flexspace.robot_from_dict({  # no friction joint: its accelerations and empty per-joint arrays
        "name": "plain", "bodies": [{"name": "link", "type": "rigid", "mass": 1.0, "inertia": [0.1, 0.1, 0.1]}],
        "joints": [{"name": "j", "type": "revolute", "child": "link", "axis": [0, 0, 1]}]})
    b = plain.friction_dynamics_batch([[0.3], [0.4]], [[0.0], [1.0]], [[0.2], [0.5]])
    assert np.allclose(b.vdot, [[2.0], [5.0]], rtol=1e-14) and b.torque.shape == (2, 0)


def test_a_forked_child_runs_batches_on_threads_of_its_own():
    """The batches' thread pool is made once per process: a forked child (a figure drawn beside the run, a
    fork-started worker) has its objects but none of its threads, and a submit there would wait for ever."""
    import os
    import time

    import numba

    if numba.get_num_threads() < 2 or not hasattr(os, "fork"):
        pytest.skip("one thread: the batch runs on the calling thread only")
    robot = flexspace.preset("paper")
    rng = np.random.default_rng(7)
    Q, V, U = map(np.array, zip(*[_state(robot, rng) for _ in range(6)]))
    ref = robot.forward_dynamics_batch(Q, V, U)  # (the parent's pool made)
    pid = os.fork()
    if pid == 0:  # pragma: no cover (the child)
        code = 2
        try:
            code = 0 if np.array_equal(robot.forward_dynamics_batch(Q, V, U), ref) else 1
        finally:
            os._exit(code)
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        time.sleep(0.05)
    else:
        os.kill(pid, 9)
        os.waitpid(pid, 0)
        pytest.fail("the forked child's batch did not end in 20 s (a few ms in the parent)")
    assert os.waitstatus_to_exitcode(status) == 0


def test_momentum_batch_equals_single_calls_and_names_a_bad_row():
    """momentum_batch: momentum per state (the same kernels on the same numbers: equal); a NaN or a zero base
    quaternion named by its row."""
    robot = flexspace.preset("paper")
    rng = np.random.default_rng(6)
    Q, V, _ = map(np.array, zip(*[_state(robot, rng) for _ in range(5)]))
    B = robot.momentum_batch(Q, V)
    assert B.shape == (5, 6)
    for r in range(len(Q)):
        assert np.array_equal(B[r], np.concatenate(robot.momentum(Q[r], V[r]))), r
    bad = Q.copy()
    bad[2, 3:7] = 0.0
    with pytest.raises(ModelError, match=r"q\[2\]\[3:7\] \('base.qw'..'base.qz'\): the attitude quaternion of 'base' has norm 0"):
        robot.momentum_batch(bad, V)
    bad = V.copy()
    bad[4, 0] = np.inf
    with pytest.raises(ModelError, match=r"v\[4\]"):
        robot.momentum_batch(Q, bad)
    with pytest.raises(ModelError, match=r"v: must have shape \(5, 22\)"):
        robot.momentum_batch(Q, V[:3])


def test_out_argument_and_conversions():
    robot = fixed_arm()
    q, v = robot.neutral(), np.arange(robot.nv, dtype=float)
    ref = robot.forward_dynamics(q, v)
    out = np.empty(robot.nv)
    assert robot.forward_dynamics(q, v, out=out) is out and np.array_equal(out, ref)
    assert np.array_equal(robot.forward_dynamics(list(q), [int(x) for x in v]), ref)  # converted, not refused
    assert np.array_equal(robot.forward_dynamics(np.repeat(q, 2)[::2], v), ref)  # a strided view
    with pytest.raises(ModelError, match=r"out: must be a writeable contiguous float64 array of shape"):
        robot.forward_dynamics(q, v, out=np.empty(robot.nv + 1))


def test_bad_numbers_named_on_the_fast_path():
    robot = flexspace.preset("paper")
    q, v = robot.neutral(), np.zeros(robot.nv)
    bad_q = q.copy()
    bad_q[9] = np.nan
    with pytest.raises(ModelError, match=rf"q\[9\] \('{robot.q_labels[9]}'\): must be a finite number"):
        robot.forward_dynamics(bad_q, v)
    zero_quat = q.copy()
    zero_quat[3:7] = 0.0
    with pytest.raises(ModelError, match=r"q\[3:7\].*quaternion"):
        robot.friction_dynamics(zero_quat, v)
    Q = np.tile(q, (3, 1))
    V = np.zeros((3, robot.nv))
    V[2, 4] = np.inf
    with pytest.raises(ModelError, match=r"v\[2\]\[4\].*must be a finite number"):
        robot.forward_dynamics_batch(Q, V)
    with pytest.raises(ModelError, match=r"v: must have shape \(3, "):
        robot.forward_dynamics_batch(Q, V[:2])
    with pytest.raises(ModelError, match=r"friction: must be 'off' or 'implicit'"):
        robot.forward_dynamics_batch(Q, np.zeros_like(V), friction="lagged")


def test_friction_solution_filled_in_place():
    """friction_dynamics(out=sol) refills the same arrays with the numbers a fresh call gives (to the
    loop's tolerance: its loop starts from sol's torques, the last state's solution), and reads as the
    dict it replaces."""
    robot = flexspace.preset("paper")
    rng = np.random.default_rng(5)
    sol = robot.friction_solution()
    arrays = (sol.vdot, sol.outputs, sol.info)
    for _ in range(3):
        q, v, u = _state(robot, rng)
        fresh = robot.friction_dynamics(q, v, u)
        assert robot.friction_dynamics(q, v, u, out=sol) is sol
        assert all(a is b for a, b in zip(arrays, (sol.vdot, sol.outputs, sol.info)))
        for key in sol.keys():
            a, b = np.asarray(sol[key], float), np.asarray(fresh[key], float)
            if key not in ("iterations", "residual"):
                assert np.allclose(a, b, rtol=1e-10, atol=1e-10 * np.abs(b).max()), key
        # passed back at the same state, the loop starts at its solution: one residual evaluation
        assert robot.friction_dynamics(q, v, u, out=sol).iterations == 1 < fresh.iterations
        sol.outputs[:, 0] = np.nan  # a start that is not finite is a start from zero: the fresh call's numbers
        robot.friction_dynamics(q, v, u, out=sol)
        assert np.array_equal(sol.vdot, fresh.vdot) and sol.iterations == fresh.iterations
        assert sol["wrench"].shape == (robot.model.fr_body.size, 6) and np.any(sol.wrench != 0.0)
        assert sol.state.dtype.kind == "i" and isinstance(sol.converged, bool) and sol.converged
    # a fresh start by default: the lagged and warm-started forms do not leak into the next call
    warm = robot.friction_dynamics(q, v, u, initial_torque=np.full(robot.model.fr_body.size, 50.0))
    again = robot.friction_dynamics(q, v, u)
    assert np.max(np.abs(warm.vdot - again.vdot)) <= 1e-9 * np.max(np.abs(again.vdot))
    assert np.array_equal(again.vdot, fresh.vdot)
    with pytest.raises(KeyError, match="a friction solution holds vdot"):
        sol["nope"]
    with pytest.raises(ModelError, match=r"out: must be a FrictionSolution of this robot"):
        robot.friction_dynamics(q, v, u, out=fixed_arm().friction_solution())
    with pytest.raises(ModelError, match=r"out: must be a FrictionSolution"):
        robot.friction_dynamics(q, v, u, out={})


def test_numba_inliner_copies_each_callee_scope_once():
    """The compile-time fix of dynamics/jit.py is active on the pinned Numba (a Numba whose inliner
    changed is left alone: this test then says so), and a function inlined at two sites still
    gives its own answer at each."""
    from numba import njit

    from flexspace.dynamics import jit

    assert jit.INLINER_PATCHED, "numba.core.inline_closurecall changed: the one-copy patch is not applied"

    @njit(inline="always")
    def piecewise(x):
        if x > 1.0:
            y = x * x
        elif x < -1.0:
            y = -x
        else:
            y = 0.5 * x
        return y

    @njit
    def twice(a, b):
        return piecewise(a) + 10.0 * piecewise(b)

    assert twice(2.0, -3.0) == 4.0 + 30.0 and twice(0.5, 3.0) == 0.25 + 90.0
