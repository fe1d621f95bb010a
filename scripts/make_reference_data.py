"""Reference data for the flexible-link benchmarks (issue 16, item 6): segmented-beam
chains built in Pinocchio, saved as small compressed .npz files in tests/data/.

Every beam is a chain of rigid uniform segments joined by revolute springs EI/h (a
finite-difference beam: nonlinear multibody, so geometric / centrifugal stiffening comes
out by itself). Discretisation (the one of flexspace.app.crosscheck): h = L/n, a clamped
stub [0, h/2] on the root body, hinges at x = (k - 1/2) h, k = 1..n, n - 1 full segments
of length h and a half segment [L - h/2, L] at the tip; each piece a thin uniform rod
(mass rhoA * length, inertia m l^2/12 about the transverse axes, none about its own
axis), hinge stiffness EI/h, no hinge damping. This lumping is 2nd order in h.

Cases (``--only NAME`` runs one; default all):

- ``spinup``: Kane, Ryan & Banerjee (1987) spin-up beam, L = 10 m, rhoA = 1.2 kg/m,
  EI = 14000 N m^2, hub radius 0, prescribed hub angle about z, Omega = 0.5 1 2 4 6 10
  rad/s, 0..30 s, in-plane chain (hinges about z). The hub's acceleration is imposed:
  M_ff a_f = -K q_f - rnea_f(q, v, [theta_dd, 0]) (CRBA + RNEA), only the free hinges are
  integrated. scipy Radau (rtol 1e-9, atol 1e-11) with the exact Jacobian from
  Pinocchio's RNEA derivatives; samples every 0.05 s from the Radau dense output. n = 80
  stored; n = 40 (same tolerances) for the discretisation number, n = 80 at rtol 1e-8 for
  the integrator's. Measured max_t |tip y (n 40) - tip y (n 80)| = 1.0e-5 2.1e-5 5.0e-5
  1.5e-4 3.4e-4 1.02e-3 m (Omega 0.5 .. 10; the last at t = 30 s, a phase drift of the
  free oscillation, peak values differ by 4.8e-4 m), rtol 1e-8 vs 1e-9: <= 5.5e-9 m.
  Peak |tip y| 0.0524 0.1044 0.2067 0.4001 0.5737 0.8577 m. -> tests/data/spinup_beam.npz
- ``frequencies``: the same beam spinning at constant Omega: first two chordwise (about
  z) and flapwise (about y) frequencies of the chain linearised in the rotating frame
  about its straight, centrifugally loaded state (two hinges per joint, RZ then RY;
  tangent stiffness from the RNEA derivatives at the hub rate; the gyroscopic matrix
  vanishes there, so symmetric eigenproblems (K_t, M) per plane, checked decoupled).
  n = 160 stored, n = 80 for the convergence number (max relative difference 3.8e-4,
  mode 1, chordwise at Omega = 10); compared with Southwell omega^2 = omega0^2 + K Omega^2.
  -> tests/data/rotating_beam_frequencies.npz
- ``paper41``: the paper robot (preset "paper", §4.1): constant drive torques [100, 100,
  100, 1, 1, 0.1] N m (``robot.joint_actuation() @ torques``), zero initial state,
  friction off, beam damping_ratio = 0, at full and 1/5 torques, samples every 0.01 s.
  Model and integrator: ``flexspace.app.crosscheck.segmented_reference`` (each flexible
  link n = 48 segments, hinges about z and y; classical RK4 at omega_max dt = 2, i.e.
  dt = 1.6e-5 s, below RK4's stability limit 2.83), the paper's 2 s. Convergence: n = 48
  vs 64 over the 2 s (max 0.0012 deg) and n = 48 vs 96 and omega_max dt = 2 vs 1 over the first
  0.2 s, full torques. Rigid links:
  ``crosscheck.rigid_reference`` (RK4, dt 5e-4 s, checked against dt 1e-3 s). (A Radau
  integration with the exact ABA Jacobian was tried and dropped: the step torques excite
  the chain's stiff hinge modes and the error control then resolves them: slower than
  RK4.) -> tests/data/paper41_segmented.npz

Run time on the shared 2-core machine (load ~7 from other jobs): spinup 893 s, frequencies
9 s, paper41 about 15 min (three worker processes; the n = 64 run over 2 s is the longest, 6 min alone);
the measured convergence is printed and stored in each file (see tests/data/README.md).

    PYTHONPATH=src .venv/bin/python scripts/make_reference_data.py [--only NAME]
"""

from __future__ import annotations

import argparse
import copy
import os
import time
import tomllib
from pathlib import Path

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):  # small matrices, shared cores
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
import scipy.linalg as sla  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

DATA = Path(__file__).resolve().parents[1] / "tests" / "data"
EYE = np.eye(3)


def sym(M):
    """Full symmetric matrix from Pinocchio's upper triangle."""
    return np.triu(M) + np.triu(M, 1).T


def rod(mass, length):
    """Thin uniform rod along x from its frame origin (inertia about the centre of mass)."""
    It = mass * length**2 / 12.0
    return pin.Inertia(mass, np.array([length / 2.0, 0.0, 0.0]), np.diag([0.0, It, It]))


# ============================================================================ beam chains
def hub_chain(n, L, rhoA, EI, planes=("y",)):
    """Pinocchio model: hub revolute about z at the origin (massless, radius 0), then the
    beam along x as the segmented chain described at the top. ``planes``: "y" = hinge
    about z (deflection along y, chordwise / in-plane), "z" = hinge about y (flapwise).
    Returns (model, tip placement in the last joint, per-free-coordinate plane labels)."""
    model = pin.Model()
    model.gravity = pin.Motion.Zero()  # (Pinocchio's default is -9.81 along z)
    hub = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "hub")
    h = L / n
    model.appendBodyToJoint(hub, rod(rhoA * h / 2, h / 2), pin.SE3.Identity())
    prev, place, labels = hub, pin.SE3(EYE, np.array([h / 2, 0.0, 0.0])), []
    for k in range(1, n + 1):
        for plane in planes:
            jm = pin.JointModelRZ() if plane == "y" else pin.JointModelRY()
            prev = model.addJoint(prev, jm, place, f"h{plane}{k}")
            place = pin.SE3.Identity()
            labels.append(plane)
        length = h if k < n else h / 2
        model.appendBodyToJoint(prev, rod(rhoA * length, length), pin.SE3.Identity())
        place = pin.SE3(EYE, np.array([h, 0.0, 0.0]))
    assert model.nq == model.nv == 1 + n * len(planes)
    return model, pin.SE3(EYE, np.array([h / 2, 0.0, 0.0])), np.array(labels), EI / h


class PrescribedHub:
    """Free-coordinate dynamics of a hub_chain with the hub angle prescribed:
    M_ff a_f = -k q_f - rnea_f(q, v, [theta_dd, 0]), state x = [q_f, v_f]."""

    def __init__(self, model, k, hub, data=None):
        self.model, self.k, self.hub = model, k, hub
        self.data = model.createData() if data is None else data  # (slow for large models)
        self.nf = model.nv - 1
        self._e0 = np.zeros(model.nv)
        self._e0[0] = 1.0
        self._q, self._v, self._zero = np.zeros(model.nq), np.zeros(model.nv), np.zeros(model.nv)
        self.nfev = self.njev = 0

    def _full(self, t, x):
        th, thd, thdd = self.hub(t)
        nf = self.nf
        q, v = self._q, self._v
        q[0], v[0] = th, thd
        q[1:], v[1:] = x[:nf], x[nf:]
        return q, v, thdd

    def accel(self, t, x):
        """Two O(n) ABA passes instead of CRBA + Cholesky: a = aba(q, v, tau) is affine in
        the hub torque tau_h, a = a_0 + Minv e_0 tau_h; tau_h is set so that a[0] = theta_dd
        (Minv e_0 = aba(q, 0, e_0): no gravity)."""
        q, v, thdd = self._full(t, x)
        tau = np.zeros(self.model.nv)
        tau[1:] = -self.k * q[1:]
        a0 = pin.aba(self.model, self.data, q, v, tau).copy()
        m0 = pin.aba(self.model, self.data, q, self._zero, self._e0)
        return (a0 + m0 * ((thdd - a0[0]) / m0[0]))[1:]

    def rhs(self, t, x):
        self.nfev += 1
        return np.concatenate((x[self.nf:], self.accel(t, x)))

    def jac(self, t, x):
        """Exact: d/dq_f of rnea_f(q, v, [thdd, a_f]) = -k q_f with a_f(q, v)."""
        self.njev += 1
        nf = self.nf
        q, v, thdd = self._full(t, x)
        af = self.accel(t, x)
        q, v, _ = self._full(t, x)
        a = np.concatenate(([thdd], af))
        dq, dv, _ = pin.computeRNEADerivatives(self.model, self.data, q, v, a)
        M = sym(pin.crba(self.model, self.data, q))[1:, 1:]
        c = sla.cho_factor(M)
        J = np.zeros((2 * nf, 2 * nf))
        J[:nf, nf:] = np.eye(nf)
        J[nf:, :nf] = -sla.cho_solve(c, dq[1:, 1:] + self.k * np.eye(nf))
        J[nf:, nf:] = -sla.cho_solve(c, dv[1:, 1:])
        return J


# ============================================================================ 1. spin-up
KANE = dict(L=10.0, rhoA=1.2, EI=14000.0, T=15.0)


def kane_hub(Omega, T=KANE["T"]):
    """theta(t) = (Omega/T)(t^2/2 + (T/2pi)^2 (cos(2 pi t/T) - 1)) for t <= T, then
    Omega (t - T/2); returns (theta, theta_dot, theta_ddot)."""
    w = 2 * np.pi / T

    def hub(t):
        if t <= T:
            return (Omega / T * (t * t / 2 + (np.cos(w * t) - 1) / w**2),
                    Omega / T * (t - np.sin(w * t) / w),
                    Omega / T * (1 - np.cos(w * t)))
        return Omega * (t - T / 2), Omega, 0.0
    return hub


def run_spinup(Omega, n, t_end, sample_dt, rtol, atol):
    model, tip, _, k = hub_chain(n, KANE["L"], KANE["rhoA"], KANE["EI"], ("y",))
    sysd = PrescribedHub(model, k, kane_hub(Omega))
    ts = np.round(np.arange(0.0, t_end + 1e-9, sample_dt), 12)
    t0 = time.perf_counter()
    # the hub's jerk jumps at T: integrate the two pieces apart
    T = KANE["T"]
    pieces = [(0.0, min(T, t_end))] + ([(T, t_end)] if t_end > T else [])
    x = np.zeros(2 * n)
    X = []
    for a, b in pieces:
        te = ts[(ts >= a - 1e-12) & (ts <= b + 1e-12)]
        if X:
            te = te[te > a + 1e-12]
        sol = solve_ivp(sysd.rhs, (a, b), x, method="Radau", t_eval=te, jac=sysd.jac, rtol=rtol, atol=atol)
        assert sol.success, sol.message
        X.append(sol.y.T)
        x = sol.y[:, -1] if np.isclose(sol.t[-1], b) else None
        if x is None:  # b not a sample time (not the case here)
            raise RuntimeError("piece end must be a sample time")
    X = np.concatenate(X)
    assert len(X) == len(ts)
    data = model.createData()
    th = np.array([kane_hub(Omega)(t)[0] for t in ts])
    tipxy = np.empty((len(ts), 2))
    for i, (t, xx) in enumerate(zip(ts, X)):
        q = np.r_[th[i], xx[:n]]
        pin.forwardKinematics(model, data, q)
        p = data.oMi[1].actInv(data.oMi[model.njoints - 1] * tip).translation
        tipxy[i] = p[0], p[1]
    return dict(t=ts, theta=th, tip_x=tipxy[:, 0], tip_y=tipxy[:, 1], runtime=time.perf_counter() - t0,
                nfev=sysd.nfev, njev=sysd.njev)


def case_spinup(args):
    omegas = [0.5, 1.0, 2.0, 4.0, 6.0, 10.0]
    t_end, S = 30.0, 0.05
    n, nc = 80, 40
    rtol, atol = 1e-9, 1e-11  # stored run; the tolerance check re-runs at 10x looser
    out = {k: [] for k in ("theta", "tip_y", "tip_x", "tip_y_n40", "tip_x_n40", "conv_n", "conv_n_x", "conv_rtol", "peak")}
    t_all = time.perf_counter()
    for Om in omegas:
        f = run_spinup(Om, n, t_end, S, rtol, atol)
        c = run_spinup(Om, nc, t_end, S, rtol, atol)
        dn = np.abs(f["tip_y"] - c["tip_y"]).max()
        dnx = np.abs(f["tip_x"] - c["tip_x"]).max()
        r = f
        f = run_spinup(Om, n, t_end, S, rtol * 10, atol * 10)
        dr = np.abs(f["tip_y"] - r["tip_y"]).max()
        peak = np.abs(r["tip_y"]).max()
        print(f"spin-up Omega {Om:4.1f}: peak |tip y| {peak:.4f} m (min {r['tip_y'].min():+.4f}, "
              f"max {r['tip_y'].max():+.4f}); n 40 vs 80: {dn:.2e} m (tip x {dnx:.2e});"
              f" rtol 1e-8 vs 1e-9: {dr:.2e} m; runtimes n 40 {c['runtime']:.1f}, n 80 "
              f"{r['runtime']:.1f} s ({r['nfev']} f, {r['njev']} J), n 80 loose {f['runtime']:.1f} s", flush=True)
        out["theta"].append(r["theta"])
        out["tip_y"].append(r["tip_y"])
        out["tip_x"].append(r["tip_x"])
        out["tip_y_n40"].append(c["tip_y"])
        out["tip_x_n40"].append(c["tip_x"])
        out["conv_n"].append(dn)
        out["conv_n_x"].append(dnx)
        out["conv_rtol"].append(dr)
        out["peak"].append(peak)
    DATA.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        DATA / "spinup_beam.npz", t=f["t"], omega=np.array(omegas), **{k: np.array(v) for k, v in out.items()},
        n=n, n_coarse=nc, rtol=rtol, L=KANE["L"], rhoA=KANE["rhoA"], EI=KANE["EI"], T=KANE["T"],
        conv_n_bound=np.where(np.array(omegas) < 10.0, 1e-3, 1.1e-3), conv_rtol_bound=1e-5)
    print(f"spinup: wrote {DATA / 'spinup_beam.npz'} in {time.perf_counter() - t_all:.0f} s", flush=True)


# ============================================================================ 2. frequencies
BETA1 = 1.8751040687


def rotating_frequencies(chain, Omega, n_modes=2):
    """First frequencies (rad/s) per plane of the chain (hinges RZ + RY) linearised in the
    rotating frame at hub rate Omega about the straight state. Linearisation: the RNEA
    derivatives at q_f = 0, v = [Omega, 0], a = 0 give the tangent stiffness K + dtau/dq
    (elastic + centrifugal) and the gyroscopic matrix dtau/dv; the latter vanishes here
    (checked: an inextensible chain has no Coriolis coupling about a straight state), so
    the frequencies are those of the symmetric pencil (K_t, M) per plane. Returns (chord,
    flap, steady-state residual, plane coupling, gyroscopic norm, K_t asymmetry)."""
    model, _, labels, k, data = chain
    sysd = PrescribedHub(model, k, lambda t: (0.0, Omega, 0.0), data)
    nf = sysd.nf
    resid = np.abs(sysd.accel(0.0, np.zeros(2 * nf))).max()  # the straight beam is a steady state
    q = np.zeros(model.nq)
    v = np.zeros(model.nv)
    v[0] = Omega
    dq, dv, _ = pin.computeRNEADerivatives(model, sysd.data, q, v, np.zeros(model.nv))
    Kt = dq[1:, 1:] + k * np.eye(nf)
    M = sym(pin.crba(model, sysd.data, q))[1:, 1:]
    gyro = np.abs(dv[1:, 1:]).max()
    asym = np.abs(Kt - Kt.T).max() / np.abs(Kt).max()
    iy, iz = np.nonzero(labels == "y")[0], np.nonzero(labels == "z")[0]
    coupling = max(np.abs(Kt[np.ix_(iy, iz)]).max(), np.abs(M[np.ix_(iy, iz)]).max()) / np.abs(Kt).max()
    res = []
    for idx in (iy, iz):
        K2 = 0.5 * (Kt + Kt.T)[np.ix_(idx, idx)]
        w2 = sla.eigh(K2, M[np.ix_(idx, idx)], eigvals_only=True, subset_by_index=[0, n_modes - 1])
        res.append(np.sqrt(w2))
    return res[0], res[1], resid, coupling, gyro, asym


def case_frequencies(args):
    omegas = np.array([0.0, 0.5, 1.0, 2.0, 4.0, 6.0, 10.0])
    L, rhoA, EI = KANE["L"], KANE["rhoA"], KANE["EI"]
    n, n2 = 80, 160
    t0 = time.perf_counter()
    w0 = BETA1**2 * np.sqrt(EI / (rhoA * L**4))
    chains = {}
    for m in (n, n2):
        model, tip, labels, k = hub_chain(m, L, rhoA, EI, ("y", "z"))
        chains[m] = (model, tip, labels, k, model.createData())
    chord, flap, chord2, flap2, chk = [], [], [], [], []
    for Om in omegas:
        c, f, *_ = rotating_frequencies(chains[n], Om)
        c2, f2, *ck = rotating_frequencies(chains[n2], Om)
        chord.append(c), flap.append(f), chord2.append(c2), flap2.append(f2), chk.append(ck)
    chord, flap, chord2, flap2 = map(np.array, (chord, flap, chord2, flap2))
    resid, coup, gyro, asym = np.array(chk).max(axis=0)
    conv = np.maximum(np.abs(chord - chord2) / chord2, np.abs(flap - flap2) / flap2).max(axis=0)
    print(f"frequencies: n = {n} vs {n2}: max relative difference per mode {conv}; steady-state residual "
          f"{resid:.1e} rad/s^2, chord/flap coupling {coup:.1e}, gyroscopic {gyro:.1e}, K_t asymmetry {asym:.1e}")
    print(f"Euler-Bernoulli omega0 = {w0:.5f} rad/s; chain (n = {n2}) chord {chord2[0, 0]:.5f}, flap {flap2[0, 0]:.5f}")
    print(" Omega   flap1   Southwell   K_flap  |  chord1  Southwell  K-1 chord | flap2  chord2")
    for i, Om in enumerate(omegas):
        fs = np.sqrt(w0**2 + 1.193 * Om**2)
        cs = np.sqrt(w0**2 + 0.193 * Om**2)
        kf = (flap2[i, 0] ** 2 - flap2[0, 0] ** 2) / Om**2 if Om else np.nan
        kc = (chord2[i, 0] ** 2 - chord2[0, 0] ** 2) / Om**2 if Om else np.nan
        print(f"{Om:5.1f} {flap2[i, 0]:8.4f} {fs:8.4f} {kf:9.4f}   | {chord2[i, 0]:8.4f} {cs:8.4f} {kc:9.4f}"
              f"   | {flap2[i, 1]:7.3f} {chord2[i, 1]:7.3f}")
    DATA.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(DATA / "rotating_beam_frequencies.npz", omega=omegas, flap=flap2, chord=chord2,
                        flap_n80=flap, chord_n80=chord, n=n2, n_coarse=n, conv_rel=conv, conv_rel_bound=1e-3,
                        omega0_eb=w0, L=L, rhoA=rhoA, EI=EI)
    print(f"frequencies: wrote {DATA / 'rotating_beam_frequencies.npz'} in {time.perf_counter() - t0:.0f} s",
          flush=True)

# ============================================================================ 3. paper §4.1
TORQUES_41 = np.array([100.0, 100.0, 100.0, 1.0, 1.0, 0.1])  # N m on the six motor coordinates


def paper_robot(modes=None):
    """The "paper" preset with beam damping_ratio = 0 (and modes_y = modes_z = ``modes``)."""
    import flexspace
    from flexspace.model import preset_path

    from flexspace.model.overrides import with_beam_modes

    d = copy.deepcopy(tomllib.loads(preset_path("paper").read_text()))
    for b in d["bodies"]:
        if b["type"] == "beam":
            b["damping_ratio"] = 0.0
    return flexspace.robot_from_dict(d if modes is None else with_beam_modes(d, modes))


def _paper_job(job):
    """One segmented run (a worker process): crosscheck.segmented_reference, RK4 at
    courant / omega_max of the chain."""
    from flexspace.app import crosscheck as cc

    n, scale, t_end, courant = job
    robot = paper_robot()
    u = robot.joint_actuation() @ (scale * TORQUES_41)
    t0 = time.perf_counter()
    P = cc.segmented_reference(robot, n, None, None, u, t_end, None, PAPER_SAMPLE, courant=courant)
    return dict(theta=P["joint_angles"], base=P["q"][:, :7], t=P["t"], tips=P["tip_deflection"],
                dt=P["stats"]["dt"], wall=time.perf_counter() - t0)


PAPER_SAMPLE = 0.01
PAPER_T, PAPER_T_CHECK = 2.0, 0.2  # s: the 2 s of §4.1 (~1 h of CPU per run on a loaded 2-core machine)


def case_paper41(args):
    from multiprocessing import Pool

    from flexspace.app import crosscheck as cc

    n, n2, n3, courant = 48, 96, 64, 2.0
    t0 = time.perf_counter()
    jobs = {"full": (n, 1.0, PAPER_T, courant), "fifth": (n, 0.2, PAPER_T, courant),
            "full_n96": (n2, 1.0, PAPER_T_CHECK, courant), "full_c1": (n, 1.0, PAPER_T_CHECK, 1.0),
            "full_n64": (n3, 1.0, PAPER_T, courant)}
    with Pool(3) as pool:
        res = dict(zip(jobs, pool.map(_paper_job, list(jobs.values()))))
    k = len(res["full_n96"]["t"])
    full = res["full"]
    conv_n = np.degrees(np.abs(full["theta"][:k] - res["full_n96"]["theta"]).max())
    conv_dt = np.degrees(np.abs(full["theta"][:k] - res["full_c1"]["theta"]).max())
    conv_n64 = np.degrees(np.abs(full["theta"] - res["full_n64"]["theta"]).max(axis=0))
    print(f"paper41: n = {n} vs {n3} over {PAPER_T} s, per joint (deg): {conv_n64.round(5)}")
    print(f"paper41: n = {n} vs {n2} over {PAPER_T_CHECK} s: max joint-angle difference {conv_n:.2e} deg; "
          f"omega_max dt = {courant} vs 1.0: {conv_dt:.2e} deg; per joint n: "
          f"{np.degrees(np.abs(full['theta'][:k] - res['full_n96']['theta']).max(axis=0)).round(5)}")
    for name, r in res.items():
        print(f"  {name}: dt {r['dt']:.3e} s, {r['wall']:.0f} s wall")
    # rigid links: crosscheck.rigid_reference (RK4), step checked by halving
    rig = {}
    for name, scale in (("full", 1.0), ("fifth", 0.2)):
        robot = paper_robot(modes=0)
        u = robot.joint_actuation() @ (scale * TORQUES_41)
        R1 = cc.rigid_reference(robot, None, None, u, PAPER_T, 5e-4, PAPER_SAMPLE)
        R2 = cc.rigid_reference(robot, None, None, u, PAPER_T, 1e-3, PAPER_SAMPLE)
        rig[name] = (R1, np.degrees(np.abs(R1["joint_angles"] - R2["joint_angles"]).max()))
    out = dict(t=full["t"], t_end=PAPER_T, n=n, n_check=n2, t_check=PAPER_T_CHECK, courant=courant, dt=full["dt"],
               torques=TORQUES_41, conv_n_deg=conv_n, conv_dt_deg=conv_dt, conv_n_bound_deg=0.05,
               conv_dt_bound_deg=0.01, theta_full_n96=res["full_n96"]["theta"],
               n_check_2s=n3, theta_full_n64=res["full_n64"]["theta"], conv_n64_deg=conv_n64)
    for name in ("full", "fifth"):
        r, (R1, drig) = res[name], rig[name]
        assert np.allclose(R1["t"], r["t"])
        out[f"theta_{name}"] = r["theta"]
        out[f"base_{name}"] = r["base"]
        out[f"tip_link1_{name}"] = r["tips"]["link1"]
        out[f"tip_link2_{name}"] = r["tips"]["link2"]
        out[f"theta_rigid_{name}"] = R1["joint_angles"]
        out[f"base_rigid_{name}"] = R1["q"][:, :7]
        out[f"conv_rigid_dt_deg_{name}"] = drig
        eff = np.degrees(np.abs(r["theta"] - R1["joint_angles"]).max(axis=0))
        out[f"effect_deg_{name}"] = eff
        print(f"paper41 {name}: max |flexible - rigid| per joint (deg) {eff.round(4)}; rigid dt 5e-4 vs 1e-3: "
              f"{drig:.1e} deg; max |theta| {np.degrees(np.abs(r['theta']).max(axis=0)).round(3)} deg")
    DATA.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(DATA / "paper41_segmented.npz", **out)
    print(f"paper41: wrote {DATA / 'paper41_segmented.npz'} in {time.perf_counter() - t0:.0f} s", flush=True)

CASES = {"spinup": case_spinup, "frequencies": case_frequencies, "paper41": case_paper41}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", choices=sorted(CASES), action="append")
    args = p.parse_args()
    t0 = time.perf_counter()
    for name in args.only or list(CASES):
        CASES[name](args)
    print(f"total {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
