"""flexspace.crosscheck: the built-in Pinocchio cross-check of the demo.

1. rigid_reference: the paper robot with its link modes off, integrated in Pinocchio
   (ABA + RK4 written in crosscheck.py) against flexspace.simulate with the same step:
   the same equations and the same 4th-order scheme, so they agree to round-off.
2. segmented_reference: the paper robot with flexible links against its beams as chains
   of rigid segments with hinge springs EI/h: converged in n, and the assumed-modes
   model of flexspace approaches it as modes are added.
3. Linearised frequencies of both models (explains the slow modal convergence).

Every tolerance is a ceiling; the measured value is stated next to it.
"""

from __future__ import annotations

import sys
import tomllib

import numpy as np
import pytest
import scipy.linalg as sla

import flexspace
from flexspace.model import preset_path
from flexspace.model.overrides import with_beam_modes

pytest.importorskip("pinocchio")
from flexspace.app import crosscheck as cc  # noqa: E402

TORQUES_41 = np.array([100.0, 100.0, 100.0, 1.0, 1.0, 0.1])  # §4.1, N m on the motor coordinates


def paper(modes: int | None = None, damping_ratio: float | None = None):
    d = tomllib.loads(preset_path("paper").read_text())
    for b in d["bodies"]:
        if b["type"] == "beam" and damping_ratio is not None:
            b["damping_ratio"] = damping_ratio
    d = d if modes is None else with_beam_modes(d, modes)
    return flexspace.robot_from_dict(d)


# ---------------------------------------------------------------------------- 1. rigid
def test_rigid_reference_matches_flexspace_on_the_paper_robot():
    robot = paper(modes=0)
    u = robot.joint_actuation() @ TORQUES_41
    T, dt = 0.5, 5e-4
    ref = cc.rigid_reference(robot, None, None, lambda t: u, T, dt, 0.01)
    res = flexspace.simulate(robot, T, inputs=u, dt=dt, sample_dt=0.01, friction="off")
    assert res.ok
    assert np.allclose(ref["t"], res.t, atol=1e-12)
    th = robot.joint_angles(res.q)
    assert np.abs(th).max() > 0.5  # real motion (joint 4: 1.0 rad in 0.5 s)
    # measured 1.1e-15 rad (2 s: 5.8e-15 rad; 1.8e-13 at dt 1e-3); ceiling 1e-8
    assert np.abs(ref["joint_angles"] - th).max() <= 1e-8
    # whole state in flexspace order, base pose included: measured 1.4e-15 / 1.7e-14
    assert np.abs(ref["q"] - res.q).max() <= 1e-8
    assert np.abs(ref["v"] - res.v).max() <= 1e-7


def test_rigid_reference_random_state_and_base_wrench():
    """Spinning, translating base, random joint angles and speeds, random generalized
    forces on every coordinate (base force and moment in the absolute frame included)."""
    robot = paper(modes=0)
    rng = np.random.default_rng(7)
    q0 = robot.neutral()
    q0[:3] = rng.normal(size=3)
    quat = rng.normal(size=4)
    q0[3:7] = quat / np.linalg.norm(quat)
    q0[7:] = rng.uniform(-1, 1, size=robot.nq - 7)
    v0 = rng.normal(size=robot.nv) * 0.5
    u = rng.normal(size=robot.nv) * 20.0
    errs = {}
    for dt in (1e-3, 5e-4):
        ref = cc.rigid_reference(robot, q0, v0, u, 0.5, dt, 0.01)
        res = flexspace.simulate(robot, 0.5, q0=q0, v0=v0, inputs=u, dt=dt, sample_dt=0.01, friction="off")
        errs[dt] = (np.abs(ref["joint_angles"] - robot.joint_angles(res.q)).max(), np.abs(ref["q"] - res.q).max())
    # measured 2.7e-12 / 1.7e-13 rad (dt 1e-3 / 5e-4: the 4th-order ratio 16 between two
    # 4th-order schemes on different base coordinates); ceiling 1e-8
    assert errs[5e-4][0] <= 1e-8 and errs[5e-4][1] <= 1e-8
    assert errs[1e-3][0] <= 1e-8
    assert errs[5e-4][1] < errs[1e-3][1] / 4  # converging together at >= 2nd order (measured 16x)


def test_rigid_reference_fixed_base_welds_gravity():
    """A fixed base rotated by rotation_deg, gravity, a welded plate (fixed joint with a
    rotation), a rigid joint with a rotor (rotor + weld), a flexible joint on an oblique
    axis and a rigid rod (beam without modes) carrying a body at its tip."""
    d = {"gravity": [0.0, -9.81, 3.0],
         "bodies": [{"name": "base", "type": "rigid", "mass": 10.0, "inertia": [1, 1, 1]},
                    {"name": "a", "type": "rigid", "mass": 3.0, "com": [0.3, 0.05, 0.0], "inertia": [0.05, 0.2, 0.22]},
                    {"name": "plate", "type": "rigid", "mass": 1.0, "com": [0.0, 0.1, 0.0],
                     "inertia": [0.01, 0.02, 0.015]},
                    {"name": "rod", "type": "beam", "length": 1.0, "rhoA": 2.0, "EIy": 100.0, "EIz": 100.0,
                     "rhoIy": 0.01, "rhoIz": 0.02, "modes_y": 0, "modes_z": 0},
                    {"name": "tipm", "type": "rigid", "mass": 0.5, "inertia": [0.001, 0.001, 0.001]}],
         "joints": [{"name": "ground", "type": "fixed", "child": "base", "at": [0.1, 0.2, 0.3],
                     "rotation_deg": [10, 20, 30]},
                    {"name": "j1", "type": "revolute", "parent": "base", "child": "a", "at": [0.2, 0, 0.1],
                     "axis": [0, 0.6, 0.8], "flexible": True, "stiffness": 300.0, "damping": 1.0,
                     "rotor": {"mass": 1.0, "axial_inertia": 0.3, "transverse_inertia": 0.01}},
                    {"name": "weld", "type": "fixed", "parent": "a", "child": "plate", "at": [0.6, 0, 0],
                     "rotation_deg": [0, 0, 90]},
                    {"name": "j2", "type": "revolute", "parent": "plate", "child": "rod", "at": [0.0, 0.2, 0],
                     "axis": [1, 0, 0], "rotor": {"mass": 0.5, "axial_inertia": 0.1, "transverse_inertia": 0.01}},
                    {"name": "j3", "type": "revolute", "parent": "rod", "child": "tipm", "at": "tip",
                     "axis": [0, 0, 1]}]}
    robot = flexspace.robot_from_dict(d)
    rng = np.random.default_rng(0)
    q0 = rng.normal(size=robot.nq) * 0.5
    v0 = rng.normal(size=robot.nv)
    u = rng.normal(size=robot.nv)
    ref = cc.rigid_reference(robot, q0, v0, u, 1.0, 1e-3, 0.01)
    res = flexspace.simulate(robot, 1.0, q0=q0, v0=v0, inputs=u, dt=1e-3, sample_dt=0.01, friction="off")
    assert np.abs(res.q - q0).max() > 1.0
    # measured 1.1e-14 rad; ceiling 1e-9
    assert np.abs(ref["q"] - res.q).max() <= 1e-9
    assert np.abs(ref["joint_angles"] - robot.joint_angles(res.q)).max() <= 1e-9


def rotated_joints_robot(base: str = "free") -> dict:
    """Revolute, Spong and Cardan joints whose joint frames are turned by rotation_deg (URDF's origin
    rpy; the axes are given in the turned frames), one of them at pitch 90 deg (gimbal lock of rpy)."""
    root = {"name": "root", "type": base, "child": "base"}
    if base == "fixed":
        root.update(at=[0.1, -0.2, 0.3], rotation_deg=[5, 10, -15])
    return {"gravity": [0.0, 1.0, -9.81] if base == "fixed" else [0.0, 0.0, 0.0],
            "bodies": [{"name": "base", "type": "rigid", "mass": 10.0, "inertia": [1, 1.2, 1.5]},
                       {"name": "a", "type": "rigid", "mass": 3.0, "com": [0.3, 0.05, 0.0], "inertia": [0.05, 0.2, 0.22]},
                       {"name": "b", "type": "rigid", "mass": 2.0, "com": [0.0, 0.1, 0.2], "inertia": [0.03, 0.02, 0.04]},
                       {"name": "c", "type": "rigid", "mass": 1.0, "com": [0.1, 0.0, 0.0], "inertia": [0.01, 0.02, 0.015]},
                       {"name": "d", "type": "rigid", "mass": 0.7, "com": [0.0, 0.0, 0.1], "inertia": [0.01, 0.01, 0.015]}],
            "joints": [root,
                       {"name": "j1", "type": "revolute", "parent": "base", "child": "a", "at": [0.2, 0, 0.1],
                        "rotation_deg": [30, -40, 75], "axis": [0, 0, 1]},
                       {"name": "j2", "type": "revolute", "parent": "a", "child": "b", "at": [0.6, 0.1, 0],
                        "rotation_deg": [-90, 0, 0], "axis": [0, 0.6, 0.8], "flexible": True, "stiffness": 300.0,
                        "damping": 1.0, "rotor": {"mass": 1.0, "axial_inertia": 0.3, "transverse_inertia": 0.01}},
                       {"name": "j3", "type": "revolute", "parent": "b", "child": "c", "at": [0.0, 0.2, 0.3],
                        "rotation_deg": [10, 20, 30], "axis": [1, 0, 0],
                        "rotor": {"mass": 0.5, "axial_inertia": 0.1, "transverse_inertia": 0.01}},
                       {"name": "u", "type": "cardan", "parent": "c", "child": "d", "at": [0.3, 0, 0],
                        "rotation_deg": [0, 90, 45], "axes": [{"name": "u1", "axis": [0, 1, 0]},
                                                              {"name": "u2", "axis": [0, 0, 1]}]}]}


def pinocchio_accelerations(ref, q, v, u):
    """flexspace accelerations from pin.aba on the reference model (joint springs as torques, base
    wrench and velocities mapped to the free-flyer's local frame)."""
    import pinocchio as pin

    robot, model = ref.robot, ref.model
    qp, vp = ref.to_pin(q, v)
    tau = np.zeros(model.nv)
    tau[ref.rev[:, 3]] = u[ref.rev[:, 1]]
    for _, fv, pq, pv in ref.free:
        R = cc._quat_xyzw_matrix(*qp[pq + 3:pq + 7])
        tau[pv:pv + 3] += R.T @ u[fv:fv + 3]
        tau[pv + 3:pv + 6] += R.T @ u[fv + 3:fv + 6]
    tau[ref.spring_v] -= ref.spring_k * qp[ref.spring_q] + ref.spring_c * vp[ref.spring_v]
    ap = pin.aba(model, ref.data, qp, vp, tau)
    a = np.zeros(robot.nv)
    a[ref.rev[:, 1]] = ap[ref.rev[:, 3]]
    for _, fv, pq, pv in ref.free:
        R = cc._quat_xyzw_matrix(*qp[pq + 3:pq + 7])
        a[fv:fv + 3] = R @ (ap[pv:pv + 3] + np.cross(vp[pv + 3:pv + 6], vp[pv:pv + 3]))
        a[fv + 3:fv + 6] = R @ ap[pv + 3:pv + 6]
    return a


@pytest.mark.parametrize("base", ["free", "fixed"])
def test_rotated_joint_frames_match_the_reference(base):
    """rotation_deg on revolute, Spong and Cardan joints (issue 20): the joint frame on the parent is
    turned and the axis is given in it, as URDF's origin rpy and axis. The reference's joint placements
    take the rotation from the description; that the rotation is URDF's rpy is checked against
    Pinocchio's own rpyToMatrix, and the accelerations against pin.aba at random states."""
    import pinocchio as pin

    robot = flexspace.robot_from_dict(rotated_joints_robot(base))
    rpy = {(j.axes[0].name if j.type == "cardan" else j.name): j.rotation_deg
           for j in robot.description.spec.joints if j.type != "free"}
    turned = [t for t in robot.description.tree if t.joint in rpy and t.role in ("rigid", "motor", "fixed")]
    assert len(turned) == len(rpy)  # the joint frame on the parent of every joint (a Spong joint's: its rotor's)
    for t in turned:
        assert np.abs(t.q_marker.rot - pin.rpy.rpyToMatrix(*np.radians(rpy[t.joint]))).max() <= 1e-15
    ref = cc.build_reference(robot)
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(30):
        q = rng.normal(size=robot.nq)
        if base == "free":
            q[3:7] /= np.linalg.norm(q[3:7])
        v, u = rng.normal(size=robot.nv), rng.normal(size=robot.nv) * 10.0
        a, b = robot.forward_dynamics(q, v, u), pinocchio_accelerations(ref, q, v, u)
        worst = max(worst, np.abs(a - b).max() / np.abs(b).max())
    assert worst <= 1e-12  # measured 2.2e-15 (free), 1.3e-15 (fixed)
    # the rotations matter: without them the accelerations differ at O(1)
    d = rotated_joints_robot(base)
    for j in d["joints"][1:]:
        j.pop("rotation_deg")
    plain = flexspace.robot_from_dict(d)
    assert np.abs(plain.forward_dynamics(q, v, u) - a).max() > 0.1 * np.abs(a).max()


def test_rotated_joint_frames_rigid_reference_run():
    """The same robot with a fixed base and gravity, 0.5 s integrated by both (RK4, same step)."""
    robot = flexspace.robot_from_dict(rotated_joints_robot("fixed"))
    rng = np.random.default_rng(4)
    q0, v0, u = rng.normal(size=robot.nq) * 0.5, rng.normal(size=robot.nv), rng.normal(size=robot.nv)
    ref = cc.rigid_reference(robot, q0, v0, u, 0.5, 1e-3, 0.01)
    res = flexspace.simulate(robot, 0.5, q0=q0, v0=v0, inputs=u, dt=1e-3, sample_dt=0.01, friction="off")
    assert res.ok and np.abs(res.q - q0).max() > 0.5
    assert np.abs(ref["q"] - res.q).max() <= 1e-9


def test_rigid_reference_rejects_flexible_links():
    with pytest.raises(ValueError, match="modes"):
        cc.rigid_reference(paper(modes=1), t_end=0.01, dt=1e-3)


def test_missing_pinocchio_gives_a_clear_import_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "pinocchio", None)
    with pytest.raises(ImportError, match="pip install pin"):
        cc.rigid_reference(paper(modes=0), t_end=0.01, dt=1e-3)


# ---------------------------------------------------------------------------- 2. segmented
def test_segmented_reference_against_flexible_paper_robot():
    """0.3 s of the §4.1 torques. No modal damping on either side (the chain's hinges
    are undamped). Reference: 8 segments per link (dt from stable_dt: 1.25e-4 s)."""
    T, S = 0.3, 1e-3
    ref_robot = paper(damping_ratio=0.0)  # the preset: 1 + 1 modes per link
    u = ref_robot.joint_actuation() @ TORQUES_41
    P8 = cc.segmented_reference(ref_robot, 8, None, None, u, T, None, S)
    P16 = cc.segmented_reference(ref_robot, 16, None, None, u, T, None, S)
    th8, th16 = P8["joint_angles"], P16["joint_angles"]
    motion = np.abs(th16).max(axis=0)  # per joint: 0.04 0.081 0.31 0.45 0.038 0.11 rad
    assert P8["stats"]["dt"] * cc.max_frequency(ref_robot, 8) <= 0.5 + 1e-9
    # the chain has converged in n: 8 vs 16 segments, measured <= 0.64 % of each joint's
    # motion (joint 2; 0.09-0.18 % for the others); ceiling 1 %
    chain_err = np.abs(th8 - th16).max(axis=0) / motion
    print("chain 8 vs 16 (fraction of motion):", chain_err.round(4))
    assert chain_err.max() <= 0.01
    # both links bend by centimetres (tip along z measured 4.6 / 5.3 cm)
    for b in ("link1", "link2"):
        assert np.abs(P16["tip_deflection"][b][:, 2]).max() > 0.03

    def fs_err(modes):
        r = paper(modes, 0.0)
        res = flexspace.simulate(r, T, inputs=r.joint_actuation() @ TORQUES_41, dt=2e-4, sample_dt=S,
                                 friction="off")
        assert res.ok
        return np.abs(r.joint_angles(res.q) - th16).max(axis=0) / motion, r, res

    e0, _, _ = fs_err(0)
    e1, r1, res1 = fs_err(1)
    e3, _, _ = fs_err(3)
    print("rigid links:", e0.round(3), "\n1 mode:", e1.round(3), "\n3 modes:", e3.round(3))
    # flexspace's 1 + 1 modes (the preset), fraction of each joint's motion. Measured
    # 0.34 0.075 0.057 0.028 0.80 0.063: the pitch joints 2, 3, 4, 6 within 8 % (ceiling
    # 10 %); joints 1 and 5 (about z, driven through the out-of-plane bending of both
    # links, which carry the whole outer arm at their tips) 34 % and 80 % of their small
    # motions (0.04 rad): the clamped-free modes converge slowly under a tip moment
    # (test_linearised_frequencies below). Ceilings 45 % and 100 %.
    assert np.all(e1[[1, 2, 3, 5]] <= 0.10)
    assert e1[0] <= 0.45 and e1[4] <= 1.0
    # flexible links matter: rigid links are off by 78 25 15 6 143 12 %, every joint
    # farther than with one mode (measured ratio 1 mode / rigid <= 0.56; ceiling 0.7)
    assert np.all(e1 <= 0.7 * e0)
    # more modes approach the chain: 3 modes measured 9.4 1.4 1.5 0.55 23 1.6 %, every
    # joint at least 2.5x closer than with one mode (measured >= 3.7x)
    assert np.all(e3 <= e1 / 2.5)
    assert np.all(e3[[1, 2, 3, 5]] <= 0.03)

    # tip deflections: flexspace 1 mode vs chain, in the link root frame (the chain also
    # foreshortens, the linear modes do not: axial left out). Largest transverse error
    # over the largest transverse deflection: measured 31 % (link1) and 53 % (link2, the
    # y deflection carrying the outer arm's tip moment); ceilings 50 % and 70 %
    for b, ceil in (("link1", 0.5), ("link2", 0.7)):
        i = r1.body_index(b)
        tip = []
        for q in res1.q:
            rr, A = r1.body_poses(q)
            tip.append(A[i].T @ (r1.point(b, "tip", q)[0] - rr[i]) - [2.0, 0.0, 0.0])
        tip = np.array(tip)
        ref_tip = P16["tip_deflection"][b]
        rel = np.abs(tip - ref_tip)[:, 1:].max() / np.abs(ref_tip[:, 1:]).max()
        print(b, "tip deflection error / max:", round(rel, 3))
        assert rel <= ceil


def test_segmented_state_maps_modes_to_hinges():
    """A deflected flexspace state (2 + 2 modes per link) mapped to the chain and back:
    O(h^2) in n, and the chain's tip equals flexspace's modal tip."""
    robot = paper(modes=2, damping_ratio=0.0)
    rng = np.random.default_rng(3)
    q0 = robot.neutral()
    for k, lab in enumerate(robot.q_labels):
        if ".mode_" in lab:
            q0[k] = rng.normal() * 0.02
        elif lab.startswith("joint"):
            q0[k] = rng.uniform(-0.5, 0.5)
    errs = []
    for n in (8, 16):
        ref = cc.build_reference(robot, n)
        qp, vp = ref.to_pin(q0, np.zeros(robot.nv))
        q1, _ = ref.from_pin(qp, vp)
        errs.append(np.abs(q1 - q0).max())
        tips = ref.tip_deflection(qp)
        for b in ("link1", "link2"):
            i = robot.body_index(b)
            rr, A = robot.body_poses(q0)
            tip = A[i].T @ (robot.point(b, "tip", q0)[0] - rr[i]) - [2.0, 0.0, 0.0]
            # transverse tip: measured 5e-5 m (n = 16) on 1.3-4.5 cm; ceiling 1e-3 m
            assert np.abs(tips[b][1:] - tip[1:]).max() <= 1e-3
    # modal round trip: measured 4.7e-4 (n = 8), 1.2e-4 (n = 16) on amplitudes ~1e-2
    assert errs[1] <= 3e-4
    assert errs[1] < errs[0] / 3  # second order in h (measured 4.1x)


# ---------------------------------------------------------------------------- 3. frequencies
def _flexspace_frequencies(robot):
    """Natural frequencies (rad/s) of flexspace's model linearised at the neutral pose
    (K by central differences of bias_forces; the free base has no stiffness)."""
    q0, v0, nv = robot.neutral(), np.zeros(robot.nv), robot.nv
    K = np.zeros((nv, nv))
    for k in range(6, nv):  # q = [base (7), then one q per v]
        dq = np.zeros(robot.nq)
        dq[k + 1] = 1e-6
        K[:, k] = -(robot.bias_forces(q0 + dq, v0) - robot.bias_forces(q0 - dq, v0)) / 2e-6
    w2 = sla.eigh(0.5 * (K + K.T), robot.mass_matrix(q0), eigvals_only=True)
    return np.sqrt(np.clip(np.sort(w2), 0.0, None))


def test_linearised_frequencies_converge_to_the_chain():
    """Ritz: flexspace's assumed-modes frequencies lie above the chain's and approach
    them as modes are added, slowly for the lowest flexible mode (out-of-plane bending of
    both links with joints 1 and 5): clamped-free shapes have no curvature at the tip, so
    they carry the outer arm's rotary inertia (a tip moment) only in the limit."""
    ref = cc.build_reference(paper(1, 0.0), 16)
    K, M = ref.stiffness_mass()
    chain = np.sqrt(np.clip(np.sort(sla.eigh(K, M, eigvals_only=True)), 0.0, None))
    assert np.all(chain[:12] < 1e-3) and chain[12] > 10  # 6 base + 6 motor rigid-body modes
    w = chain[12:22]  # measured 15.69 18.62 23.41 24.26 24.37 27.72 33.68 67.82 86.33 115.0
    prev = None
    for modes in (1, 4, 10):
        f = _flexspace_frequencies(paper(modes, 0.0))[12:22]
        rel = f / w - 1.0
        print(modes, "modes: relative frequency excess", rel.round(4))
        assert rel.min() >= -1e-3  # upper bounds (up to the chain's own O(h^2) error)
        if prev is not None:
            assert np.all(rel <= prev + 1e-6)
        prev = rel
    # lowest flexible mode: measured +19 % (1 mode), +3.8 % (4), +1.5 % (10); ceiling 2 %
    # at 10 modes, all ten within 1 % of the chain but that one (measured <= 0.8 %)
    assert prev[0] <= 0.02
    assert np.all(prev[1:] <= 0.01)
