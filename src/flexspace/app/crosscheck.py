"""An independent cross-check of a flexspace robot in Pinocchio (the paper checked its
model against ADAMS; here the reference is Pinocchio's articulated-body algorithm).

The Pinocchio model is built from the robot's description (``robot.description.tree``),
not from flexspace's kinematics or dynamics kernels: every tree body becomes a Pinocchio
joint (free-flyer or unaligned revolute) with its rigid-body inertia, bodies welded by a
fixed joint are merged into their parent's joint, and the joint springs and dampers of
the Spong (flexible) joints enter as torques ``-(k theta + c theta_dot)``. Two references:

- :func:`rigid_reference`: the robot as it is, every body rigid (switch beam modes off:
  ``modes_y = modes_z = 0``); it integrates the same equations as flexspace, so with the
  same RK4 step both agree to round-off and truncation (~1e-10 rad).
- :func:`segmented_reference`: every beam replaced by ``n`` rigid segments joined by
  hinge springs ``EI/h`` (a finite-difference beam, no modal assumption), as in
  tests/test_flexible_links.py. It checks flexspace's assumed-modes links, including
  their coupling with the joints and the free-floating base.

The integrator is a classical RK4 written here around ``pin.aba``. Configurations are
advanced with ``pin.integrate`` in every stage; the stage increments are taken in the
exponential chart of the step-start configuration (free-flyer rates mapped by the
inverse right Jacobian of exp6), which keeps the scheme 4th order on the base pose.
(Summing the tangent increments without that map, as tests/test_flexible_links.py
does, is 2nd order on the base pose when the base rotates: 1.8e-7 m against flexspace
after 0.5 s at dt 5e-4 for the paper robot with a random initial velocity, 2e-13 m
with it. The joint angles do not notice: without gravity they do not depend on the
base pose.)

Not modelled in the reference: joint friction (compare with ``friction="off"``), the
beams' modal damping (``damping_ratio``: the segment hinges are undamped), constant
loads (rejected), modal bodies from data files (rejected). Pinocchio is optional:
``pip install pin``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from flexspace.io.rigid import body_in_joint as body_in_joint_of
from flexspace.io.rigid import joint_frame, rigid_inertia
from flexspace.model.compiled import FIXED, FREE, REVOLUTE

__all__ = ["PinocchioReference", "build_reference", "max_frequency", "stable_dt", "rigid_reference",
           "segmented_reference"]


def _pin():
    try:
        import pinocchio as pin
    except ImportError as err:  # pragma: no cover - depends on the environment
        raise ImportError("the cross-check needs Pinocchio: pip install pin") from err
    return pin


def _quat_xyzw_matrix(x, y, z, w):
    """Rotation matrix of the (normalised) quaternion x, y, z, w."""
    n = 1.0 / np.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x * n, y * n, z * n, w * n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _modal_range(m, i):
    """First modal coordinate of tree body ``i`` in q and in v, and its number of modes."""
    return int(m.qstart[i] + (7 if m.jtype[i] == FREE else m.nj[i])), int(m.vstart[i] + m.nj[i]), int(m.ns[i])


def _ad(d):
    """Motion cross-product matrix of the twist d = [v, w] (Pinocchio order): ad_d x = d x x."""
    v0, v1, v2, w0, w1, w2 = d
    return np.array([
        [0.0, -w2, w1, 0.0, -v2, v1],
        [w2, 0.0, -w0, v2, 0.0, -v0],
        [-w1, w0, 0.0, -v1, v0, 0.0],
        [0.0, 0.0, 0.0, 0.0, -w2, w1],
        [0.0, 0.0, 0.0, w2, 0.0, -w0],
        [0.0, 0.0, 0.0, -w1, w0, 0.0]])


def _inertia(pin, inv):
    """pin.Inertia of flexspace Invariants (body frame): io.rigid.rigid_inertia (com = S0/m,
    I_c = I0 - m(|c|^2 1 - c c^T)), the inertia the URDF/MJCF export writes too."""
    if inv.mass <= 0.0:
        return pin.Inertia.Zero()
    m, c, Ic = rigid_inertia(inv)
    return pin.Inertia(m, c, Ic)


def _rod(pin, beam, x0, length):
    """A uniform segment [x0, x0 + length] of a beam, in a frame at x0 (thin rod plus the
    beam's rotary inertia per length rhoIy, rhoIz)."""
    mass = beam.rhoA * length
    It = mass * length**2 / 12.0
    I = np.diag([(beam.rhoIy + beam.rhoIz) * length, beam.rhoIy * length + It, beam.rhoIz * length + It])
    return pin.Inertia(mass, np.array([length / 2.0, 0.0, 0.0]), I)


@dataclass
class BeamChain:
    """A beam of the robot as a chain of rigid segments in the Pinocchio model.

    ``starts``: x (m, beam frame) where each piece begins (stub at 0, then the hinges);
    ``joints``/``frames``: Pinocchio joint of each piece and the piece's frame (at
    ``starts``, beam orientation at zero deflection) in that joint; ``hinges``: per hinge
    the (joint id, plane) pairs, plane "y" for RZ (deflection along y), "z" for RY.
    """

    name: str
    tree_index: int
    length: float
    n: int
    starts: np.ndarray
    joints: list
    frames: list
    hinges: list
    planes: tuple
    tip: object  # SE3 of the tip in the last piece's frame
    psi: np.ndarray  # (pieces, 3, s): rotational mode shapes at the pieces' middles (stub: 0)
    fit: np.ndarray  # (s, 2 n + 2): least-squares map from hinge/tip deflections (y, z) to modes


@dataclass
class PinocchioReference:
    """A Pinocchio model of a flexspace robot and the maps between the two states.

    Pinocchio free-flyer: ``q = [x, y, z, qx, qy, qz, qw]``, ``v = [R^T v_world, R^T
    w_world]``; flexspace: ``q = [x, y, z, qw, qx, qy, qz]``, ``v = [v_world, w_world]``
    (velocity of the base frame origin). Revolute coordinates map one to one by label.
    """

    robot: object
    model: object
    data: object
    n_segments: int
    free: list  # (fs q start, fs v start, pin q start, pin v start)
    rev: np.ndarray  # rows (fs q, fs v, pin q, pin v) of the robot's revolute coordinates
    spring_q: np.ndarray
    spring_v: np.ndarray
    spring_k: np.ndarray
    spring_c: np.ndarray
    joint_q: list  # per robot joint: pin q indices summed into theta_i
    beams: list  # BeamChain
    modal_v: np.ndarray  # flexspace v indices of body modes (no counterpart: must carry no force)

    # ------------------------------------------------------------------ states
    def to_pin(self, q, v=None):
        """Pinocchio (q, v) of a flexspace state. Beam modal coordinates are mapped to the
        hinge angles (segment rotation at each piece's middle, differenced)."""
        r = self.robot
        q = np.asarray(q, float)
        v = np.zeros(r.nv) if v is None else np.asarray(v, float)
        pin = _pin()
        qp = pin.neutral(self.model)
        vp = np.zeros(self.model.nv)
        for fq, fv, pq, pv in self.free:
            w, x, y, z = q[fq + 3:fq + 7]
            R = _quat_xyzw_matrix(x, y, z, w)
            qp[pq:pq + 3] = q[fq:fq + 3]
            qp[pq + 3:pq + 7] = np.array([x, y, z, w]) / np.linalg.norm([x, y, z, w])
            vp[pv:pv + 3] = R.T @ v[fv:fv + 3]
            vp[pv + 3:pv + 6] = R.T @ v[fv + 3:fv + 6]
        if self.rev.size:
            qp[self.rev[:, 2]] = q[self.rev[:, 0]]
            vp[self.rev[:, 3]] = v[self.rev[:, 1]]
        m = r.model
        for ch in self.beams:
            qa, va, s = _modal_range(m, ch.tree_index)
            if s == 0:
                continue
            a, ad = q[qa:qa + s], v[va:va + s]
            rot, rotd = ch.psi @ a, ch.psi @ ad  # rotation vector of each piece (pieces, 3)
            for k, pairs in enumerate(ch.hinges):
                for jid, plane in pairs:
                    comp = 2 if plane == "y" else 1  # RZ: rotation about z; RY: about y
                    jm = self.model.joints[jid]
                    qp[jm.idx_q] = rot[k + 1, comp] - rot[k, comp]
                    vp[jm.idx_v] = rotd[k + 1, comp] - rotd[k, comp]
        return qp, vp

    def from_pin(self, qp, vp=None):
        """flexspace (q, v) of a Pinocchio state. Beam modal coordinates (segmented model):
        least-squares fit of the mode shapes to the chain's deflection at the hinges and
        the tip (beam root frame); their rates are NaN (not fitted)."""
        r = self.robot
        pin = _pin()
        q = r.neutral()
        v = np.zeros(r.nv)
        for fq, fv, pq, pv in self.free:
            x, y, z, w = qp[pq + 3:pq + 7]
            R = _quat_xyzw_matrix(x, y, z, w)
            q[fq:fq + 3] = qp[pq:pq + 3]
            q[fq + 3:fq + 7] = np.array([w, x, y, z]) / np.linalg.norm([w, x, y, z])
            if vp is not None:
                v[fv:fv + 3] = R @ vp[pv:pv + 3]
                v[fv + 3:fv + 6] = R @ vp[pv + 3:pv + 6]
        if self.rev.size:
            q[self.rev[:, 0]] = qp[self.rev[:, 2]]
            if vp is not None:
                v[self.rev[:, 1]] = vp[self.rev[:, 3]]
        m = r.model
        if any(int(m.ns[ch.tree_index]) for ch in self.beams):
            pin.forwardKinematics(self.model, self.data, qp)
            for ch in self.beams:
                qa, va, s = _modal_range(m, ch.tree_index)
                if s == 0:
                    continue
                q[qa:qa + s] = ch.fit @ self._deflections(ch).ravel()
                v[va:va + s] = np.nan
        return q, v

    def _deflections(self, ch):
        """Transverse deflections (y, z) in the beam root frame of the hinges and the tip
        (points ``ch.points``), after forwardKinematics."""
        d = self.data
        root = d.oMi[ch.joints[0]] * ch.frames[0]
        w = [root.actInv(d.oMi[ch.joints[k]] * ch.frames[k]).translation[1:3] for k in range(1, len(ch.joints))]
        w.append(root.actInv(d.oMi[ch.joints[-1]] * ch.frames[-1] * ch.tip).translation[1:3])
        return np.array(w)

    def tip_deflection(self, qp) -> dict:
        """Per beam: tip position in the beam root frame minus [L, 0, 0] (m)."""
        pin = _pin()
        pin.forwardKinematics(self.model, self.data, qp)
        out = {}
        for ch in self.beams:
            root = self.data.oMi[ch.joints[0]] * ch.frames[0]
            tip = self.data.oMi[ch.joints[-1]] * ch.frames[-1] * ch.tip
            out[ch.name] = root.actInv(tip).translation - np.array([ch.length, 0.0, 0.0])
        return out

    def joint_angles(self, qp) -> np.ndarray:
        """theta_i = theta_i^- + theta_i^+ per joint of ``robot.joints`` (rad)."""
        return np.array([qp[idx].sum() for idx in self.joint_q])

    # ------------------------------------------------------------------ linear analysis
    def stiffness_mass(self, qp=None):
        """(K, M) of the linearised model at ``qp`` (default neutral): joint and hinge
        springs on the diagonal of K, M from CRBA."""
        pin = _pin()
        qp = pin.neutral(self.model) if qp is None else qp
        M = pin.crba(self.model, self.data, qp)
        M = np.triu(M) + np.triu(M, 1).T
        K = np.zeros((self.model.nv, self.model.nv))
        K[self.spring_v, self.spring_v] = self.spring_k
        return K, M


def build_reference(robot, n_segments: int = 0) -> PinocchioReference:
    """The Pinocchio model of ``robot``. With ``n_segments > 0`` every beam with modes
    becomes a chain of rigid segments (hinges only in the planes that have modes);
    with 0 every body must be rigid (beams without modes are rigid rods)."""
    pin = _pin()
    desc = robot.description
    tree = desc.tree
    m = robot.model
    if m.load_body.size:
        raise NotImplementedError("the cross-check does not model constant loads ([[loads]] in the robot file)")
    model = pin.Model()
    model.gravity = pin.Motion(np.r_[np.asarray(m.gravity, float), 0.0, 0.0, 0.0])
    # per tree body: a function (x in body frame) -> (pin joint, SE3 of that point in the joint frame)
    attach = {}
    free, rev, joint_of_label = [], [], {}
    sq, sv, sk, sc = [], [], [], []
    beams = []
    modal_v = []
    eye = np.eye(3)

    def rigid_attach(jid, M):
        return lambda pos: (jid, M * pin.SE3(eye, np.asarray(pos, float)))

    for i, t in enumerate(tree):
        s = t.body.n_modes
        if s:
            modal_v += list(range(int(m.vstart[i] + m.nj[i]), int(m.vstart[i] + m.nj[i]) + s))
        segmented = s > 0 and n_segments > 0 and t.body.kind == "beam"
        if s > 0 and not segmented:
            if t.body.kind == "beam":
                raise ValueError(f"body '{t.name}' has {s} modes: the rigid reference needs rigid links "
                                 "(set modes_y = modes_z = 0) or use segmented_reference")
            raise NotImplementedError(f"body '{t.name}' is a {t.body.kind} body with modes: no Pinocchio "
                                      "counterpart here (only beams are segmented)")
        # body frame relative to the joint's moving frame, and the joint frame's rotation on the
        # parent (io.rigid: the same frames the URDF/MJCF export writes)
        Pr = np.asarray(t.p_marker.rot, float)
        body_in_joint = pin.SE3(*body_in_joint_of(t))
        Q = pin.SE3(joint_frame(t)[0], np.zeros(3))
        if t.jtype == FREE:
            jid = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), t.name)
            j = model.joints[jid]
            free.append((int(m.qstart[i]), int(m.vstart[i]), j.idx_q, j.idx_v))
            Mb = pin.SE3.Identity()
        elif t.jtype == REVOLUTE:
            if t.parent >= 0:
                pj, Mq = attach[t.parent](t.q_marker.pos)
            else:
                pj, Mq = 0, pin.SE3(eye, np.asarray(t.q_marker.pos, float))
            axis = np.asarray(t.axis, float)
            jid = model.addJoint(pj, pin.JointModelRevoluteUnaligned(axis / np.linalg.norm(axis)), Mq * Q, t.coord)
            j = model.joints[jid]
            rev.append((int(m.qstart[i]), int(m.vstart[i]), j.idx_q, j.idx_v))
            joint_of_label[t.coord] = j.idx_q
            if t.stiffness != 0.0 or t.damping != 0.0:
                sq.append(j.idx_q)
                sv.append(j.idx_v)
                sk.append(t.stiffness)
                sc.append(t.damping)
            Mb = body_in_joint
        elif t.jtype == FIXED:
            if t.parent >= 0:
                jid, Mq = attach[t.parent](t.q_marker.pos)
            else:
                jid, Mq = 0, pin.SE3(eye, np.asarray(t.q_marker.pos, float))
            Mb = Mq * Q * body_in_joint
        else:  # pragma: no cover - the schema has no other joint types
            raise NotImplementedError(f"joint type {t.jtype} of body '{t.name}'")

        if not segmented:
            model.appendBodyToJoint(jid, _inertia(pin, t.body.inv), Mb)
            attach[i] = rigid_attach(jid, Mb)
            continue

        # ---- a beam as n rigid segments: stub [0, h/2] on the joint's body, hinges at
        # x = (k - 1/2) h (RZ then RY), n - 1 full segments and a tip half segment
        if np.linalg.norm(Pr - eye) > 1e-12 or np.linalg.norm(t.p_marker.pos) > 1e-12:
            raise NotImplementedError(f"beam '{t.name}' is attached away from its root")
        b = t.body.beam
        L = float(t.body.length)
        n = int(n_segments)
        h = L / n
        planes = tuple(p for p, cnt in (("y", b.modes_y), ("z", b.modes_z)) if cnt > 0)
        model.appendBodyToJoint(jid, _rod(pin, b, 0.0, h / 2), Mb)
        starts, joints, frames, hinges = [0.0], [jid], [Mb], []
        prev, place = jid, Mb * pin.SE3(eye, np.array([h / 2, 0.0, 0.0]))
        for k in range(1, n + 1):
            pairs = []
            for plane in planes:
                jm = pin.JointModelRZ() if plane == "y" else pin.JointModelRY()
                prev = model.addJoint(prev, jm, place, f"{t.name}.h{plane}{k}")
                place = pin.SE3.Identity()
                jj = model.joints[prev]
                sq.append(jj.idx_q)
                sv.append(jj.idx_v)
                sk.append((b.EIz if plane == "y" else b.EIy) / h)
                sc.append(0.0)
                pairs.append((prev, plane))
            x0 = (k - 0.5) * h
            model.appendBodyToJoint(prev, _rod(pin, b, x0, h if k < n else h / 2), pin.SE3.Identity())
            starts.append(x0)
            joints.append(prev)
            frames.append(pin.SE3.Identity())
            hinges.append(pairs)
            place = pin.SE3(eye, np.array([h, 0.0, 0.0]))
        starts = np.array(starts)
        centres = np.r_[h / 4, np.arange(1, n) * h, L - h / 4]
        psi = np.array([t.body.marker([x, 0.0, 0.0], "crosscheck").psi for x in centres])
        psi[0] = 0.0  # the stub is clamped
        points = np.r_[starts[1:], L]
        Phi = np.concatenate([t.body.marker([x, 0.0, 0.0], "crosscheck").phi[1:3] for x in points])
        ch = BeamChain(t.name, i, L, n, starts, joints, frames, hinges, planes,
                       pin.SE3(eye, np.array([L - starts[-1], 0.0, 0.0])), psi, np.linalg.pinv(Phi))
        beams.append(ch)

        def beam_attach(pos, ch=ch):
            x = float(pos[0])
            k = int(np.searchsorted(ch.starts, x + 1e-12 * ch.length, side="right") - 1)
            k = min(max(k, 0), len(ch.starts) - 1)
            off = np.asarray(pos, float) - np.array([ch.starts[k], 0.0, 0.0])
            return ch.joints[k], ch.frames[k] * pin.SE3(eye, off)

        attach[i] = beam_attach

    data = model.createData()
    joint_q = []
    for jn in robot.joints:
        idx = [joint_of_label[tree[jn.motor].coord]]
        if jn.flexible:
            idx.append(joint_of_label[tree[jn.link].coord])
        joint_q.append(np.array(idx))
    return PinocchioReference(
        robot=robot, model=model, data=data, n_segments=int(n_segments), free=free,
        rev=np.array(rev, dtype=np.int64).reshape(-1, 4), spring_q=np.array(sq, dtype=np.int64),
        spring_v=np.array(sv, dtype=np.int64), spring_k=np.array(sk, float), spring_c=np.array(sc, float),
        joint_q=joint_q, beams=beams, modal_v=np.array(modal_v, dtype=np.int64))


# ---------------------------------------------------------------------------- step size
def max_frequency(robot, n_segments: int = 0, q0=None) -> float:
    """Largest undamped natural frequency (rad/s) of the linearised Pinocchio model
    (joint and hinge springs, CRBA mass matrix at ``q0``, default neutral). For a
    segmented beam this is the chain's zig-zag mode, ~n^2 sqrt(EI / rhoA) / L^2 times
    a constant ~3 (1.1e5 rad/s for 40 segments of L = 2 m, rhoA = 8, EI = 8000)."""
    import scipy.linalg as sla

    ref = build_reference(robot, n_segments)
    qp = None if q0 is None else ref.to_pin(q0)[0]
    K, M = ref.stiffness_mass(qp)
    if not np.any(K):
        return 0.0
    return float(np.sqrt(max(sla.eigh(K, M, eigvals_only=True).max(), 0.0)))


def stable_dt(robot, n_segments: int = 0, courant: float = 0.5, q0=None, dt_max: float = 1e-3,
              sample_dt: float | None = None) -> float:
    """RK4 step ``courant / omega_max`` (s) for the Pinocchio reference, at most ``dt_max``
    (and a whole fraction of ``sample_dt`` when given).

    Classical RK4 is stable for ``omega dt < 2.83`` on an undamped mode. The step torques
    of the paper's runs excite the chain's stiff local modes a little and they show in the
    joint angles, so the default keeps them accurate too: for the paper robot with 8
    segments, 0.3 s of the §4.1 torques, the joint angles move by 3.5e-4 / 7.8e-5 /
    5.4e-6 rad at omega_max dt = 1.8 / 0.89 / 0.44 against omega_max dt = 0.24 (4th
    order), below the 8-segment discretisation error (~5e-4 rad) from ~1 on.
    """
    w = max_frequency(robot, n_segments, q0)
    return _round_dt(dt_max if w == 0.0 else min(dt_max, courant / w), sample_dt)


def _round_dt(dt, sample_dt):
    if sample_dt:
        return sample_dt / np.ceil(sample_dt / dt - 1e-9)
    return dt


# ---------------------------------------------------------------------------- integration
_CHART_CORRECTION = True  # False: plain summed tangent increments (2nd order on a rotating base)


def _input_fn(u_of_t, nv):
    """(callable t -> u or None, constant u or None)."""
    if u_of_t is None:
        return None, np.zeros(nv)
    if callable(u_of_t):
        return u_of_t, None
    u = np.asarray(u_of_t, float)
    if u.shape != (nv,):
        raise ValueError(f"u must have shape ({nv},), got {u.shape}")
    return None, u


def _run(ref: PinocchioReference, q0, v0, u_of_t, t_end, dt, sample_dt, zoh=False):
    pin = _pin()
    robot, model, data = ref.robot, ref.model, ref.data
    nv_fs = robot.nv
    q0 = robot.neutral() if q0 is None else np.asarray(q0, float)
    v0 = np.zeros(nv_fs) if v0 is None else np.asarray(v0, float)
    if q0.shape != (robot.nq,) or v0.shape != (nv_fs,):
        raise ValueError(f"q0 and v0 must have shapes ({robot.nq},) and ({nv_fs},)")
    if dt <= 0 or t_end <= 0:
        raise ValueError("dt and t_end must be > 0")
    fn, u_const = _input_fn(u_of_t, nv_fs)
    steps = int(round(t_end / dt))
    every = max(1, int(round((sample_dt or dt) / dt)))

    rev_v_fs, rev_v_pin = ref.rev[:, 1], ref.rev[:, 3]
    sq, sv, sk, sc = ref.spring_q, ref.spring_v, ref.spring_k, ref.spring_c
    free = ref.free
    npv = model.nv
    modal_v = ref.modal_v

    def map_u(u):
        """Pinocchio joint torques (config independent part) and the world-frame base wrenches."""
        u = np.asarray(u, float)
        if u.shape != (nv_fs,):
            raise ValueError(f"u_of_t must return shape ({nv_fs},), got {u.shape}")
        if modal_v.size and np.any(u[modal_v] != 0.0):
            raise ValueError("generalized forces on modal coordinates have no counterpart in the reference")
        tau = np.zeros(npv)
        tau[rev_v_pin] = u[rev_v_fs]
        wrenches = [(pq, pv, u[fv:fv + 3], u[fv + 3:fv + 6]) for _, fv, pq, pv in free
                    if np.any(u[fv:fv + 6] != 0.0)]
        return tau, wrenches

    def torque(mapped, qp, vp):
        tau, wrenches = mapped
        tau = tau.copy()
        for pq, pv, F, Mw in wrenches:  # base wrench (world) -> local frame of the free-flyer
            R = _quat_xyzw_matrix(*qp[pq + 3:pq + 7])
            tau[pv:pv + 3] += R.T @ F
            tau[pv + 3:pv + 6] += R.T @ Mw
        if sv.size:
            tau[sv] -= sk * qp[sq] + sc * vp[sv]
        return tau

    ff = [(pq, pv) for _, _, pq, pv in free]

    def chart_rate(delta, vp):
        """d(delta)/dt for q = integrate(q_n, delta): the inverse right Jacobian of exp6 on
        each free-flyer, J_r^-1(d) v = v + ad_d v / 2 + ad_d^2 v / 12 - ad_d^4 v / 720 (the
        series; Pinocchio's Jexp6/Jlog6 carry ~5e-9 relative errors for |d| ~ 1e-4..1e-3,
        their Taylor switch, which would cap the agreement)."""
        if not ff or not _CHART_CORRECTION:
            return vp
        out = vp.copy()
        for _, pv in ff:
            d6 = delta[pv:pv + 6]
            if d6[3] * d6[3] + d6[4] * d6[4] + d6[5] * d6[5] > 0.04:  # > 0.2 rad per stage
                out[pv:pv + 6] = np.linalg.solve(pin.Jexp6(d6), vp[pv:pv + 6])
                continue
            X = _ad(d6)
            y = X @ vp[pv:pv + 6]
            y2 = X @ y
            if d6[3] * d6[3] + d6[4] * d6[4] + d6[5] * d6[5] > 1e-6:  # else the ad^4 term is < 1e-15 relative
                out[pv:pv + 6] += 0.5 * y + y2 / 12.0 - (X @ (X @ y2)) / 720.0
            else:
                out[pv:pv + 6] += 0.5 * y + y2 / 12.0
        return out

    qp, vp = ref.to_pin(q0, v0)
    aba, integrate = pin.aba, pin.integrate
    cache = {}

    def mapped_at(t):
        if fn is None:
            if "c" not in cache:
                cache["c"] = map_u(u_const)
            return cache["c"]
        key = round(t / dt * 2)  # half steps
        if key not in cache:
            if len(cache) > 4:
                cache.clear()
            cache[key] = map_u(fn(t))
        return cache[key]

    ts, qs, vs = [0.0], [qp.copy()], [vp.copy()]
    h2 = 0.5 * dt
    t0 = time.perf_counter()
    for s in range(steps):
        t = s * dt
        if zoh:
            u1 = u2 = u4 = mapped_at(t)
        else:
            u1, u2, u4 = mapped_at(t), mapped_at(t + h2), mapped_at(t + dt)
        k1v = aba(model, data, qp, vp, torque(u1, qp, vp))
        k1q = vp
        d2 = h2 * k1q
        q2 = integrate(model, qp, d2)
        v2 = vp + h2 * k1v
        k2q = chart_rate(d2, v2)
        k2v = aba(model, data, q2, v2, torque(u2, q2, v2))
        d3 = h2 * k2q
        q3 = integrate(model, qp, d3)
        v3 = vp + h2 * k2v
        k3q = chart_rate(d3, v3)
        k3v = aba(model, data, q3, v3, torque(u2, q3, v3))
        d4 = dt * k3q
        q4 = integrate(model, qp, d4)
        v4 = vp + dt * k3v
        k4q = chart_rate(d4, v4)
        k4v = aba(model, data, q4, v4, torque(u4, q4, v4))
        qp = integrate(model, qp, (dt / 6.0) * (k1q + 2.0 * k2q + 2.0 * k3q + k4q))
        vp = vp + (dt / 6.0) * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
        if (s + 1) % every == 0:
            if not (np.all(np.isfinite(qp)) and np.all(np.isfinite(vp))):
                raise FloatingPointError(f"the reference blew up at t = {(s + 1) * dt:.6g} s (dt too large "
                                         f"for the stiffest mode? see stable_dt)")
            ts.append((s + 1) * dt)
            qs.append(qp.copy())
            vs.append(vp.copy())
    runtime = time.perf_counter() - t0
    Qp, Vp = np.array(qs), np.array(vs)
    out_q, out_v = zip(*(ref.from_pin(a, b) for a, b in zip(Qp, Vp)))
    out = dict(t=np.array(ts), joint_angles=np.array([ref.joint_angles(a) for a in Qp]),
               q=np.array(out_q), v=np.array(out_v), q_pin=Qp, v_pin=Vp,
               stats=dict(steps=steps, dt=dt, runtime=runtime, nv_pin=npv, n_segments=ref.n_segments))
    if ref.beams:
        tips = [ref.tip_deflection(a) for a in Qp]
        out["tip_deflection"] = {ch.name: np.array([tp[ch.name] for tp in tips]) for ch in ref.beams}
    return out


def rigid_reference(robot, q0=None, v0=None, u_of_t=None, t_end: float = 1.0, dt: float = 1e-3,
                    sample_dt: float | None = None, zoh: bool = False) -> dict:
    """Integrate the rigid-body robot in Pinocchio (RK4 at ``dt``, samples every ``sample_dt``).

    ``robot``: a flexspace Robot whose bodies are all rigid (beams with
    ``modes_y = modes_z = 0``). ``q0``, ``v0``: flexspace state (default neutral, rest).
    ``u_of_t``: None, a constant generalized-force vector (length ``robot.nv``, order
    ``robot.v_labels``) or a callable ``t -> u``, evaluated at the RK4 stage times (with
    ``zoh=True`` at each step start and held, as ``flexspace.simulate`` does with a
    callable). Joint friction is not modelled.

    Returns a dict: ``t`` (s), ``joint_angles`` (n x n_joints, theta^- + theta^+ in the
    order of ``robot.joints``), ``q``/``v`` (flexspace order), ``q_pin``/``v_pin`` and
    ``stats`` (steps, dt, runtime in s).
    """
    ref = build_reference(robot, 0)
    return _run(ref, q0, v0, u_of_t, t_end, dt, sample_dt, zoh)


def segmented_reference(robot_flexible, n_segments: int, q0=None, v0=None, u_of_t=None, t_end: float = 1.0,
                        dt: float | None = None, sample_dt: float | None = None, zoh: bool = False,
                        courant: float = 0.5) -> dict:
    """Integrate the robot with every beam (that has modes) replaced by ``n_segments`` rigid
    segments joined by hinge springs ``EIz/h`` (RZ, deflection along y) and ``EIy/h``
    (RY, deflection along z) at ``x = (k - 1/2) h``, ``h = L / n``; a clamped stub
    ``[0, h/2]`` stays on the joint's body and a half segment ends at the tip. Children
    on a beam attach to the segment holding their joint point. Hinges only in the planes
    that have modes in flexspace; no hinge damping (the beams' ``damping_ratio`` is
    ignored: compare with ``damping_ratio = 0``).

    ``dt`` defaults to :func:`stable_dt` (``courant / omega_max`` of the chain). Beam modal coordinates of ``q0``/``v0`` become
    hinge angles (small deflection). Returns the dict of :func:`rigid_reference` plus
    ``tip_deflection`` (per beam name: n x 3, tip in the beam root frame minus [L, 0, 0]);
    the modal entries of ``q`` are a least-squares fit of the mode shapes to the chain,
    those of ``v`` NaN.
    """
    if n_segments < 1:
        raise ValueError("n_segments must be >= 1")
    ref = build_reference(robot_flexible, n_segments)
    if dt is None:
        dt = stable_dt(robot_flexible, n_segments, courant, q0, sample_dt=sample_dt)
    return _run(ref, q0, v0, u_of_t, t_end, dt, sample_dt, zoh)
