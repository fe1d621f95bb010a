"""Flexible links (paper §2.1, §2.4) checked against independent references.

1. Clamped beam: the linearised model (M from ``mass_matrix``, K from ``bias_forces``)
   has the Euler-Bernoulli cantilever frequencies (textbook roots, hard-coded); with no
   modes the beam is a rigid rod (analytic and Pinocchio CRBA mass matrices).
2. Rigid-flexible coupling: a flexible link driven through a revolute joint on a
   free-floating base, against the same system built in Pinocchio as a chain of rigid
   segments with hinge springs EI/h (a finite-difference beam, no modal assumption),
   integrated with an RK4 written here.
3. Static deflection under gravity against the cantilever formula q L^4 / (8 EI).

These check the linear modal link of the paper (`geometric_stiffening = false`, cantilever basis);
the default stiffened link is checked in test_geometric_stiffening.py and test_stiffened_node_sum.py.

Every tolerance below is a ceiling; the measured value is stated next to it.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

import flexspace

pin = pytest.importorskip("pinocchio")

# Textbook roots of 1 + cos(bL) cosh(bL) = 0 (clamped-free beam), independent of flexspace.
BETA_L = np.array([1.8751040687, 4.6940911330, 7.8547574382, 10.9955407349])


def eb_omegas(n, L, rhoA, EI):
    """Euler-Bernoulli cantilever angular frequencies (rad/s) of the first n modes."""
    return BETA_L[:n] ** 2 * np.sqrt(EI / (rhoA * L**4))


def clamped_beam(L=2.0, rhoA=8.0, EIy=5000.0, EIz=8000.0, my=4, mz=3, gravity=(0.0, 0.0, 0.0)):
    d = {"gravity": list(gravity),
         "bodies": [{"name": "base", "type": "rigid", "mass": 10.0, "inertia": [1, 1, 1]},
                    {"name": "beam", "type": "beam", "length": L, "rhoA": rhoA, "EIy": EIy, "EIz": EIz,
                     "modes_y": my, "modes_z": mz, "damping_ratio": 0.0, "basis": "cantilever",
                     "geometric_stiffening": False}],
         "joints": [{"name": "ground", "type": "fixed", "child": "base"},
                    {"name": "clamp", "type": "fixed", "parent": "base", "child": "beam", "at": [0.5, 0, 0]}]}
    return flexspace.robot_from_dict(d)


def stiffness_from_bias(robot, q0, delta=1e-3):
    """K = -d(bias_forces)/dq at v = 0 by central differences (q = v coordinates here:
    every coordinate of a clamped beam is modal)."""
    assert robot.nq == robot.nv
    v0 = np.zeros(robot.nv)
    K = np.empty((robot.nv, robot.nv))
    for k in range(robot.nv):
        dq = np.zeros(robot.nq)
        dq[k] = delta
        K[:, k] = -(robot.bias_forces(q0 + dq, v0) - robot.bias_forces(q0 - dq, v0)) / (2 * delta)
    return K


def plane_indices(robot, plane):
    return [i for i, lab in enumerate(robot.v_labels) if lab.startswith(f"beam.mode_{plane}")]


# ---------------------------------------------------------------------------- 1. frequencies
def test_clamped_beam_frequencies_match_euler_bernoulli():
    L, rhoA, EIy, EIz = 2.0, 8.0, 5000.0, 8000.0
    robot = clamped_beam(L, rhoA, EIy, EIz, my=4, mz=3)
    q0 = robot.neutral()
    M = robot.mass_matrix(q0)
    K = stiffness_from_bias(robot, q0)
    scale_m, scale_k = np.abs(M).max(), np.abs(K).max()
    # symmetric (measured ~1e-15 relative; ceiling 1e-10)
    assert np.abs(M - M.T).max() <= 1e-10 * scale_m
    assert np.abs(K - K.T).max() <= 1e-10 * scale_k
    iy, iz = plane_indices(robot, "y"), plane_indices(robot, "z")
    assert len(iy) == 4 and len(iz) == 3
    # the two bending planes are uncoupled in M and K (measured 0; ceiling 1e-10 relative)
    assert np.abs(M[np.ix_(iy, iz)]).max() <= 1e-10 * scale_m
    assert np.abs(K[np.ix_(iy, iz)]).max() <= 1e-10 * scale_k

    # deflection along y bends about z: EIz; deflection along z: EIy
    for idx, EI in ((iy, EIz), (iz, EIy)):
        w = np.sqrt(sla.eigh(K[np.ix_(idx, idx)], M[np.ix_(idx, idx)], eigvals_only=True))
        ref = eb_omegas(len(idx), L, rhoA, EI)
        rel = np.abs(w - ref) / ref
        # measured 1.3e-11 (exact eigenfunctions; 10-digit roots); ceiling 0.1 %
        assert rel.max() <= 1e-3, (w, ref)

    # whole model: the sorted spectrum is the union of both planes' spectra
    w_all = np.sqrt(sla.eigh(K, M, eigvals_only=True))
    ref_all = np.sort(np.r_[eb_omegas(4, L, rhoA, EIz), eb_omegas(3, L, rhoA, EIy)])
    assert np.abs(w_all - ref_all).max() <= 1e-3 * ref_all.min()
    # tip-normalised modes: modal mass of each mode = rhoA L / 4 (analytic for cantilever
    # eigenfunctions scaled to phi(L) = 1); measured ~1e-15 relative, ceiling 1e-8
    assert np.allclose(np.diag(M), rhoA * L / 4, rtol=1e-8)


def _free_base_rod_robot(link: dict, base_com=(0.1, -0.05, 0.02), base_I=(8.0, 12.0, 10.0)):
    d = {"bodies": [{"name": "base", "type": "rigid", "mass": 50.0, "com": list(base_com), "inertia": list(base_I)},
                    link],
         "joints": [{"name": "fb", "type": "free", "child": "base"},
                    {"name": "j", "type": "revolute", "parent": "base", "child": link["name"], "at": [0.5, 0, 0],
                     "axis": [0, 0, 1]}]}
    return flexspace.robot_from_dict(d)


def test_beam_without_modes_is_a_rigid_rod():
    L, rhoA, rhoIy, rhoIz = 2.0, 8.0, 0.3, 0.2
    m = rhoA * L
    I_c = np.diag([(rhoIy + rhoIz) * L, rhoIy * L + m * L**2 / 12, rhoIz * L + m * L**2 / 12])
    beam = {"name": "link", "type": "beam", "length": L, "rhoA": rhoA, "EIy": 5000.0, "EIz": 8000.0,
            "rhoIy": rhoIy, "rhoIz": rhoIz, "modes_y": 0, "modes_z": 0}
    rigid = {"name": "link", "type": "rigid", "mass": m, "com": [L / 2, 0, 0], "inertia": np.diag(I_c).tolist()}

    # (a) fixed base, revolute about z: Z = m L^2 / 3 + rhoIz L at any angle (analytic)
    fixed = flexspace.robot_from_dict({
        "bodies": [{"name": "base", "type": "rigid", "mass": 10.0, "inertia": [1, 1, 1]}, beam],
        "joints": [{"name": "ground", "type": "fixed", "child": "base"},
                   {"name": "j", "type": "revolute", "parent": "base", "child": "link", "at": [0.5, 0, 0],
                    "axis": [0, 0, 1]}]})
    assert fixed.nv == 1
    for th in (0.0, 0.9):
        Z = fixed.mass_matrix(np.array([th]))
        # measured ~1e-15 relative (Gauss quadrature of a quadratic); ceiling 1e-10
        assert Z[0, 0] == pytest.approx(m * L**2 / 3 + rhoIz * L, rel=1e-10)
    assert fixed.total_mass == pytest.approx(10.0 + m, rel=1e-12)

    # (b) free base, generic configuration: same Z as a rigid body link and as Pinocchio's CRBA
    rb = _free_base_rod_robot(beam)
    rr = _free_base_rod_robot(rigid)
    assert rb.nv == rr.nv == 7
    rng = np.random.default_rng(3)
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    q = np.r_[0.3, -0.2, 0.1, quat, 0.7]  # qw, qx, qy, qz at q[3:7]
    Zb, Zr = rb.mass_matrix(q), rr.mass_matrix(q)
    assert np.abs(Zb - Zr).max() <= 1e-10 * np.abs(Zr).max()  # measured ~1e-15

    model = pin.Model()
    model.gravity = pin.Motion.Zero()
    jb = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    model.appendBodyToJoint(jb, pin.Inertia(50.0, np.array([0.1, -0.05, 0.02]), np.diag([8.0, 12.0, 10.0])),
                            pin.SE3.Identity())
    jj = model.addJoint(jb, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([0.5, 0, 0])), "j")
    model.appendBodyToJoint(jj, pin.Inertia(m, np.array([L / 2, 0, 0]), I_c), pin.SE3.Identity())
    data = model.createData()
    qp = np.r_[q[0:3], q[4:7], q[3], q[7]]  # Pinocchio: xyz, qx qy qz qw, theta
    Mp = pin.crba(model, data, qp)
    Mp = np.triu(Mp) + np.triu(Mp, 1).T
    pin.forwardKinematics(model, data, qp)
    R = data.oMi[jb].rotation
    _, A = rb.body_poses(q)
    assert np.abs(A[rb.body_index("base")] - R).max() <= 1e-12  # same quaternion convention
    # flexspace base speeds are absolute-frame, Pinocchio's body-frame: v_pin = T v_fs
    T = sla.block_diag(R.T, R.T, np.eye(1))
    Zp = T.T @ Mp @ T
    # measured ~1e-14 relative; ceiling 1e-10
    assert np.abs(Zb - Zp).max() <= 1e-10 * np.abs(Zp).max()


# ---------------------------------------------------------------------------- 2. coupling
L2, RHOA2, MB2 = 2.0, 8.0, 50.0
TAU0, OMEGA_U = 20.0, 2 * np.pi  # drive torque 20 sin(2 pi t) N m
SAMPLE = 1e-3
# the Pinocchio chain: 20 segments (20 / 40 differ from 80 by 0.10 / 0.018 % of the tip deflection; the
# figures below change by at most 0.04 % and 2e-7 rad from 40 segments to 20, at a quarter of the cost)
N_CHAIN, DT_CHAIN = 20, 5e-5


def pin_segment_chain(L, rhoA, EIy, EIz, n, base_mass, base_com, base_I, joint_at, joint_axis):
    """Pinocchio reference: free-flyer base, revolute drive joint, then the beam as rigid
    segments of length h = L/n joined by hinge pairs (RZ then RY) at x = (k - 1/2) h,
    k = 1..n, with rotational springs EIz/h (RZ, deflection along y) and EIy/h (RY).

    The drive joint's body carries the clamped stub [0, h/2]; n - 1 full segments follow
    and a half segment [L - h/2, L] ends at the tip. Each piece is a uniform thin rod
    (mass rhoA * length, centre at its middle, transverse inertia m length^2 / 12).
    Springs are returned as (v indices, q indices, stiffness)."""
    h = L / n
    model = pin.Model()
    model.gravity = pin.Motion.Zero()
    jb = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    model.appendBodyToJoint(jb, pin.Inertia(base_mass, np.asarray(base_com, float), np.diag(base_I)),
                            pin.SE3.Identity())
    axis = np.asarray(joint_axis, float)
    axis = axis / np.linalg.norm(axis)
    jm = pin.JointModelRZ() if np.allclose(axis, [0, 0, 1]) else pin.JointModelRevoluteUnaligned(axis)
    jd = model.addJoint(jb, jm, pin.SE3(np.eye(3), np.asarray(joint_at, float)), "drive")

    def rod(length):
        mass = rhoA * length
        It = mass * length**2 / 12.0
        return pin.Inertia(mass, np.array([length / 2, 0, 0]), np.diag([0.0, It, It]))

    model.appendBodyToJoint(jd, rod(h / 2), pin.SE3.Identity())
    prev, offset = jd, h / 2
    sv, sq, sk = [], [], []
    for k in range(1, n + 1):
        jz = model.addJoint(prev, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([offset, 0, 0])), f"hz{k}")
        jy = model.addJoint(jz, pin.JointModelRY(), pin.SE3.Identity(), f"hy{k}")
        model.appendBodyToJoint(jy, rod(h if k < n else h / 2), pin.SE3.Identity())
        for jid, EI in ((jz, EIz), (jy, EIy)):
            sv.append(model.joints[jid].idx_v)
            sq.append(model.joints[jid].idx_q)
            sk.append(EI / h)
        prev, offset = jy, h
    tip = model.addFrame(pin.Frame("tip", prev, 0, pin.SE3(np.eye(3), np.array([h / 2, 0, 0])),
                                   pin.FrameType.OP_FRAME))
    return model, dict(base=jb, drive=jd, tip=tip, sv=np.array(sv), sq=np.array(sq), sk=np.array(sk))


def run_pinocchio(model, info, t_end, dt):
    """Classical RK4 (tangent-space increments, pin.integrate) of the spring chain under the
    drive torque; samples every SAMPLE s: t, joint angle, tip in the drive-joint frame
    (3), base position (3), base rotation (9)."""
    data = model.createData()
    dv = model.joints[info["drive"]].idx_v
    dq = model.joints[info["drive"]].idx_q
    sv, sq, sk = info["sv"], info["sq"], info["sk"]
    tau = np.zeros(model.nv)

    def acc(t, q, v):
        tau[:] = 0.0
        tau[dv] = TAU0 * np.sin(OMEGA_U * t)
        tau[sv] = -sk * q[sq]
        return pin.aba(model, data, q, v, tau)

    out = []

    def record(t, q):
        pin.framesForwardKinematics(model, data, q)
        tip = data.oMi[info["drive"]].actInv(data.oMf[info["tip"]].translation)
        out.append(np.r_[t, q[dq], tip, q[0:3], data.oMi[info["base"]].rotation.ravel()])

    q, v = pin.neutral(model), np.zeros(model.nv)
    steps, every = int(round(t_end / dt)), int(round(SAMPLE / dt))
    record(0.0, q)
    for s in range(steps):
        t = s * dt
        a1 = acc(t, q, v)
        v2 = v + 0.5 * dt * a1
        a2 = acc(t + 0.5 * dt, pin.integrate(model, q, 0.5 * dt * v), v2)
        v3 = v + 0.5 * dt * a2
        a3 = acc(t + 0.5 * dt, pin.integrate(model, q, 0.5 * dt * v2), v3)
        v4 = v + dt * a3
        a4 = acc(t + dt, pin.integrate(model, q, dt * v3), v4)
        q = pin.integrate(model, q, dt / 6 * (v + 2 * v2 + 2 * v3 + v4))
        v = v + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        if (s + 1) % every == 0:
            record((s + 1) * dt, q)
    return np.array(out)


def run_flexspace(L, rhoA, EIy, EIz, modes, base_com, base_I, joint_at, joint_axis, t_end, dt):
    d = {"bodies": [{"name": "base", "type": "rigid", "mass": MB2, "com": list(base_com), "inertia": list(base_I)},
                    {"name": "beam", "type": "beam", "length": L, "rhoA": rhoA, "EIy": EIy, "EIz": EIz,
                     "modes_y": modes, "modes_z": modes, "damping_ratio": 0.0, "basis": "cantilever",
                     "geometric_stiffening": False}],  # the linear modal link (no foreshortening)
         "joints": [{"name": "fb", "type": "free", "child": "base"},
                    {"name": "j", "type": "revolute", "parent": "base", "child": "beam", "at": list(joint_at),
                     "axis": list(joint_axis)}]}
    robot = flexspace.robot_from_dict(d)
    amp = np.zeros(robot.nv)
    amp[robot.v_index("j")] = TAU0  # drive torque on the joint coordinate: internal, base <-> link
    res = flexspace.simulate(robot, t_end, inputs=flexspace.SineInput(np.zeros(robot.nv), amp, OMEGA_U),
                             method="rk4", dt=dt, sample_dt=SAMPLE)
    assert res.ok, res.message
    ib, i0 = robot.body_index("beam"), robot.body_index("base")
    out = []
    for t, q in zip(res.t, res.q):
        tip = robot.point("beam", "tip", q)[0]
        r, A = robot.body_poses(q)
        out.append(np.r_[t, q[robot.q_index("j")], A[ib].T @ (tip - r[ib]), r[i0], A[i0].ravel()])
    return np.array(out)


def compare(F, P, L):
    """Discrepancy figures between flexspace (F) and Pinocchio (P) sample arrays."""
    assert F.shape == P.shape and np.allclose(F[:, 0], P[:, 0])
    w_max = np.abs(P[:, 3:5]).max()  # largest transverse tip deflection of the reference
    rot_err = max(np.arccos(np.clip((np.trace(Rf.reshape(3, 3).T @ Rp.reshape(3, 3)) - 1) / 2, -1, 1))
                  for Rf, Rp in zip(F[:, 8:17], P[:, 8:17]))
    return dict(
        w_max=w_max,
        defl_y=np.abs(F[:, 3] - P[:, 3]).max() / w_max,
        defl_z=np.abs(F[:, 4] - P[:, 4]).max() / w_max,
        axial=np.abs(F[:, 2] - L).max(),
        angle=np.abs(F[:, 1] - P[:, 1]).max(),
        angle_range=np.abs(P[:, 1]).max(),
        base_pos=np.abs(F[:, 5:8] - P[:, 5:8]).max(),
        base_pos_range=np.abs(P[:, 5:8]).max(),
        base_rot=rot_err,
    )


def test_flexible_link_on_free_base_matches_segment_chain():
    """Planar drive (joint axis z) of a 2 m link, 3 + 3 modes, for 2 s.

    Measured (n = 20 chain, dt 5e-5; flexspace dt 2e-4): tip deflection difference 0.51 %
    of its 3.1 mm maximum, joint angle 9.0e-6 rad over a 1.36 rad swing (with the n = 40 chain
    at dt 2e-5, four times the cost: 0.51 %, 8.7e-6 rad). The difference is the modal truncation
    of flexspace: with 1/2/3/4/6/10 modes it is 6.7/1.0/0.51/0.25/0.16/0.15 % of the maximum,
    while the chain with n = 20/40 differs from n = 80 by 0.10/0.018 %. The ~0.15 % floor is consistent with the centrifugal
    stiffening (|Omega|^2 / omega_1^2 ~ 0.2 %) that the exact chain kinematics contain
    and the linear assumed-modes model leaves out.
    """
    EI = 8000.0
    common = dict(base_com=(0.0, 0.0, 0.0), base_I=(10.0, 10.0, 10.0), joint_at=(0.5, 0, 0), joint_axis=(0, 0, 1))
    model, info = pin_segment_chain(L2, RHOA2, EI, EI, N_CHAIN, MB2, common["base_com"], common["base_I"],
                                    common["joint_at"], common["joint_axis"])
    # RK4 stability: the stiffest chain mode is ~2.8e4 rad/s for n = 20 (~1.1e5 for n = 40), so
    # dt = 5e-5 s (omega dt = 1.4 < 2.8); flexspace's stiffest mode is ~490 rad/s.
    P = run_pinocchio(model, info, 2.0, DT_CHAIN)
    F = run_flexspace(L2, RHOA2, EI, EI, 3, t_end=2.0, dt=2e-4, **common)
    c = compare(F, P, L2)
    print("planar coupling:", {k: float(f"{v:.3g}") for k, v in c.items()})
    assert c["w_max"] > 2e-3  # the test exercises a real deflection (3.1 mm)
    assert c["angle_range"] > 1.0  # and a large rotation (1.36 rad)
    # tip bending deflection: measured 0.51 % of max; ceiling 1 % (1 mode gives 6.7 %, 2 give 1.0 %)
    assert c["defl_y"] <= 0.01
    # planar motion: no out-of-plane deflection in either model (flexspace exactly 0)
    assert c["defl_z"] <= 1e-6
    assert np.abs(F[:, 4]).max() <= 1e-12
    # linear modal kinematics: the tip stays at x = L in the link frame (no foreshortening)
    assert c["axial"] <= 1e-12
    # joint angle: measured 8.7e-6 rad (1 mode: 9e-5); ceiling 3e-5 rad
    assert c["angle"] <= 3e-5
    # free-floating base (reaction of the drive): position measured 2.5e-7 m over a 7.6 cm
    # travel, attitude 5.5e-7 rad (n = 40: 2.3e-7 m, 3.8e-7 rad); ceilings 1e-6 m and 2e-6 rad
    # (1 mode: 3.0e-6 m, 7.4e-6 rad)
    assert c["base_pos_range"] > 0.05
    assert c["base_pos"] <= 1e-6
    assert c["base_rot"] <= 2e-6


def test_flexible_link_3d_tilted_axis_matches_segment_chain():
    """3D case: joint axis tilted out of z, different EIy and EIz (so the tip path leaves the
    drive plane), base with offset CoM and unequal inertias; 1 s, 3 + 3 modes."""
    EIy, EIz = 5000.0, 8000.0
    common = dict(base_com=(0.1, -0.05, 0.02), base_I=(8.0, 12.0, 10.0), joint_at=(0.5, 0.1, -0.05),
                  joint_axis=(0.0, 0.5, np.sqrt(3) / 2))
    model, info = pin_segment_chain(L2, RHOA2, EIy, EIz, N_CHAIN, MB2, common["base_com"], common["base_I"],
                                    common["joint_at"], common["joint_axis"])
    P = run_pinocchio(model, info, 1.0, DT_CHAIN)
    F = run_flexspace(L2, RHOA2, EIy, EIz, 3, t_end=1.0, dt=2e-4, **common)
    c = compare(F, P, L2)
    print("3d coupling:", {k: float(f"{v:.3g}") for k, v in c.items()})
    # both bending planes are excited (reference max |w_y| 2.6 mm, |w_z| 2.8 mm)
    assert np.abs(P[:, 3]).max() > 2e-3 and np.abs(P[:, 4]).max() > 2e-3
    # measured 0.31 % (y) and 0.26 % (z) of the max deflection (n = 40: 0.29 %, 0.22 %); ceiling 1 %.
    # (1 mode: 7.4 / 5.2 %, 2 modes: 0.82 / 0.49 %; EIy and EIz swapped: 64 / 47 %)
    assert c["defl_y"] <= 0.01
    assert c["defl_z"] <= 0.01
    assert c["axial"] <= 1e-12
    # joint angle: measured 5.6e-6 rad over a 0.65 rad swing (n = 40: 5.4e-6; 1 mode 9.8e-5); ceiling 3e-5
    assert c["angle_range"] > 0.5
    assert c["angle"] <= 3e-5
    # base: measured 3.5e-7 m (2.7 cm travel) and 4.3e-7 rad; ceilings 1e-6 m, 2e-6 rad
    assert c["base_pos"] <= 1e-6
    assert c["base_rot"] <= 2e-6


# ---------------------------------------------------------------------------- 3. statics
def test_static_deflection_under_gravity_matches_cantilever_formula():
    """Clamped beam under gravity with components along y and z: K a = f_gravity.

    Exact Euler-Bernoulli deflection under a uniform load q = rhoA g:
    w(x) = q x^2 (6 L^2 - 4 L x + x^2) / (24 EI), tip q L^4 / (8 EI).
    Assumed-modes convergence of the tip deflection (measured, relative error):
    1/2/3/4/6/10 modes: 1.3e-2, 9.1e-4, 1.6e-4, 4.2e-5, 6.1e-6, 5.0e-7.
    """
    L, rhoA, EIy, EIz = 2.0, 8.0, 5000.0, 8000.0
    gy, gz = -9.81, 4.0

    def w_exact(x, g, EI):
        return rhoA * g * x**2 * (6 * L**2 - 4 * L * x + x**2) / (24 * EI)

    def solve(m):
        robot = clamped_beam(L, rhoA, EIy, EIz, my=m, mz=m, gravity=(0.0, gy, gz))
        q0 = robot.neutral()
        K = stiffness_from_bias(robot, q0)
        f = robot.bias_forces(q0, np.zeros(robot.nv))  # generalized gravity force at a = 0
        a = np.linalg.solve(K, f)
        # equilibrium: the bias forces vanish at the solution (measured ~5e-14 N)
        assert np.abs(robot.bias_forces(a, np.zeros(robot.nv))).max() <= 1e-9 * np.abs(f).max()
        return robot, a

    tip_errors = []
    for m in (1, 2, 3, 4):
        robot, a = solve(m)
        tip = robot.point("beam", "tip", a)[0] - np.array([0.5 + L, 0.0, 0.0])
        tip_errors.append(abs(tip[1] / w_exact(L, gy, EIz) - 1.0))
        # the two planes see the same relative error (same modes; measured equal to 1e-13)
        assert tip[2] / w_exact(L, gz, EIy) - 1.0 == pytest.approx(tip[1] / w_exact(L, gy, EIz) - 1.0, abs=1e-9)
        assert tip[0] == pytest.approx(0.0, abs=1e-12)
    # the Ritz approximation converges monotonically (1.3e-2 > 9.1e-4 > 1.6e-4 > 4.2e-5)
    assert all(e1 > e2 for e1, e2 in zip(tip_errors, tip_errors[1:]))
    assert tip_errors[0] > 5e-3  # a one-mode model is visibly off (1.3 %): the check can fail

    # 4 modes, along the span: measured max 4.2e-5 relative; ceiling 2e-4 (3 modes: 1.3e-3)
    robot, a = solve(4)
    for x in (0.5, 1.0, 1.5, 2.0):
        d = robot.point("beam", [x, 0.0, 0.0], a)[0] - np.array([0.5 + x, 0.0, 0.0])
        assert d[1] == pytest.approx(w_exact(x, gy, EIz), rel=2e-4)
        assert d[2] == pytest.approx(w_exact(x, gz, EIy), rel=2e-4)
