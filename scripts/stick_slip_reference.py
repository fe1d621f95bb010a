"""Reference of tests/test_stick_events.py: tests/data/stick_slip_ref.npz.

Paper §4.2 (drive torques [100, 100, 100, 1, 1, 0.1] N m x sin(2 pi t), load-dependent Coulomb
friction with stiction, the preset's flexible joints) on the paper robot with 5 cantilever modes per
plane, 10 s (the scenario's duration), integrated by SciPy's DOP853 (rtol 1e-11) as a hybrid system whose stick-slip events SciPy
locates itself (solve_ivp ``events``: a slipping joint's slip rate through zero, a held joint's
torque reaching mu_s L): between events each joint's mode is locked (Workspace.fvec[FV_LOCK]), so
the right-hand side, flexspace's friction dynamics, is smooth; at an event the slip rate is set to
zero and the law decides (friction_solve at the event state: held, or slipping in the direction of
the holding torque's reaction). Neither the integrator nor its event location is flexspace's.
``theta`` holds the joint angles every 0.01 s; ``theta_loose`` the same at rtol 1e-9, to show
the reference has converged (``spread_deg``).

Run: PYTHONPATH=src python scripts/stick_slip_reference.py  (a few minutes).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from flexspace.dynamics.friction import BREAKAWAY, LOCK_HOLD, LOCK_NONE, STUCK
from flexspace.model.compiled import FR_MUS, FR_STICK, FR_VSTICK, FREE, FV_LOCK
from implicit_references import TORQUES, paper  # (scripts/ is on the path of a script run from it)

OUT = Path(__file__).resolve().parents[1] / "tests" / "data" / "stick_slip_ref.npz"
DURATION, SAMPLE = 10.0, 0.01


def hybrid_run(r, rtol):
    m = r.model
    nq, nv, nf = r.nq, r.nv, m.fr_body.size
    lock = r._w.fvec[FV_LOCK]  # the robot's own workspace, which friction_dynamics uses
    stick = m.fr_par[:, FR_STICK] > 0
    amp = r.joint_actuation() @ TORQUES
    sol = r.friction_solution()
    fv = np.asarray(m.fr_v)

    def dyn(t, x):
        r.friction_dynamics(x[:nq], x[nq:], amp * np.sin(2 * np.pi * t), out=sol)
        return sol

    def rhs(t, x):
        return np.concatenate([r.qdot(x[:nq], x[nq:]), dyn(t, x).vdot])

    def decide(t, x, joints, broke):
        """Modes of ``joints`` at an event state (the law's, as flexspace decides them in the stick band);
        the other joints keep theirs."""
        kept = lock.copy()
        lock[:] = LOCK_NONE
        s = dyn(t, x)
        lock[:] = kept
        for k in joints:
            om = x[nq + fv[k]]
            if k in broke:
                lock[k] = broke[k]
            elif abs(om) >= m.fr_par[k, FR_VSTICK]:
                lock[k] = np.sign(om)
            elif s.state[k] == STUCK:
                lock[k] = LOCK_HOLD
            elif s.state[k] == BREAKAWAY:
                lock[k] = -np.sign(s.torque[k])

    def event(k):
        def g(t, x):
            if lock[k] == LOCK_HOLD:
                s = dyn(t, x)
                return m.fr_par[k, FR_MUS] * s.load[k] - abs(s.torque[k])
            return lock[k] * x[nq + fv[k]]
        g.terminal, g.direction = True, -1
        return g

    x = np.concatenate([r.neutral(), np.zeros(nv)])
    grid = np.arange(0.0, DURATION + 0.5 * SAMPLE, SAMPLE)
    X = np.empty((grid.size, nq + nv))
    t, broke, n_events = 0.0, {}, 0
    decide(1e-9, x, np.flatnonzero(stick), broke)  # (at rest at t = 0 torques and loads are zero: just after)
    done = 0
    while t < DURATION:
        evs = [event(k) for k in np.flatnonzero(stick)]
        te = grid[done:]  # the samples not written yet (all at or after t)
        res = solve_ivp(rhs, (t, DURATION), x, method="DOP853", rtol=rtol, atol=1e-13, events=evs, t_eval=te)
        ts = np.asarray(res.t)
        if ts.size:
            X[done:done + ts.size] = np.asarray(res.y).T
            done += ts.size
        if res.status != 1:
            assert res.status == 0, res.message
            break
        hit = [j for j, te_ in enumerate(res.t_events) if te_.size]
        t = float(min(res.t_events[j][0] for j in hit))
        x = res.y_events[hit[0]][0].copy()
        broke, joints = {}, []
        for j in hit:
            k = int(np.flatnonzero(stick)[j])
            joints.append(k)
            if lock[k] == LOCK_HOLD:  # (from rest at t = 0 the torque and its limit are both zero: just after)
                hold = dyn(t, x).torque[k]
                broke[k] = -np.sign(hold if hold != 0.0 else dyn(t + 1e-9, x).torque[k])
            else:
                x[nq + fv[k]] = 0.0  # the slip rate at its root (SciPy's location: ~1e-13 rad/s)
        q = x[:nq]
        for i in range(m.parent.size):  # the base quaternion, normalised at each restart
            if m.jtype[i] == FREE:
                s = int(m.qstart[i]) + 3
                q[s:s + 4] /= np.linalg.norm(q[s:s + 4])
        decide(t, x, joints, broke)
        n_events += 1
    assert done == grid.size, (done, grid.size)
    lock[:] = LOCK_NONE
    return r.joint_angles(X[:, :nq]), n_events


def main():
    r = paper(5)
    out = {}
    for key, rtol in (("theta", 1e-11), ("theta_loose", 1e-9)):
        t0 = time.perf_counter()
        out[key], n = hybrid_run(r, rtol)
        print(f"{key}: rtol {rtol:g}, {n} events, {time.perf_counter() - t0:.0f} s", flush=True)
        out[key + "_events"] = n
    out["spread_deg"] = np.degrees(np.abs(out["theta"] - out["theta_loose"]).max())
    out["t"] = np.arange(out["theta"].shape[0]) * SAMPLE
    np.savez_compressed(OUT, **out)
    print("spread_deg", float(out["spread_deg"]))


if __name__ == "__main__":
    main()
