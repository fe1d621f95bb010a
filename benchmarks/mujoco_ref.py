"""MuJoCo peer for the forward-dynamics benchmark (benchmarks/run.py).

Why a peer: Pinocchio's ABA (``us_pinocchio`` in pinocchio_peer.py) is the reference cost of rigid
multibody forward dynamics. MuJoCo is the other widely used rigid-body engine and gets there
by another algorithm (composite-rigid-body mass matrix, sparse LDL factorisation of M, RNE
bias forces), so it gives a second, independent yardstick. The robot is the paper robot with
rigid links (``paper_rigid_nodes()`` in tests/pinocchio_ref.py), written here as MJCF from the
same ``Node`` list by its own route, mirroring ``pinocchio_model``:

* free joint on the base, one hinge per revolute;
* rigid joint with a rotor: the rotor is a jointless (welded) child body of the link;
* flexible (Spong) joint: the rotor body sits on its own hinge ``j{k}.motor`` and carries the
  link on the deflection hinge ``j{k}.deflection``, whose ``stiffness``/``damping`` is the
  torsional spring/damper;
* zero gravity, no geoms, no armature, no friction loss; the contact and constraint stages
  are switched off, which changes nothing since the model has neither.

What is timed: ``us_mujoco`` runs n calls of ``mujoco.mj_forward(model, data)`` from Python
at a fixed random state, best of 5 repetitions, like ``us_pinocchio`` does for ``pin.aba``.
One call is the whole forward pass: kinematics, mass matrix and its factorisation, bias
forces, spring/damper forces, qacc. Each call includes the Python binding overhead. MuJoCo
has no C-side loop over mj_forward (``mujoco.rollout`` loops mj_step, which also integrates,
and its internal timers need a Python ``mjcb_time`` callback inside the timed region), so
there is no cleaner measurement from Python; this is the same footing as the pin.aba loop.

What MJCF cannot hold: MuJoCo's compiler only accepts physically realisable rigid bodies,
and a moving body needs positive mass and principal moments. The paper data are idealised:
slender beams have zero axial inertia, the Spong intermediate links lv1/lv2 are massless,
and the rotor inertias (e.g. 2.0 axial against 0.005 transverse, a reflected gear-motor
inertia) violate the triangle inequality. The XML therefore writes every inertia exactly, in
principal form (``quat`` + ``diaginertia``; ``fullinertia`` rejects zero moments), with
compiler options (``boundmass``, ``boundinertia``, ``balanceinertia``) that regularise only the
offending values, and ``model_from_nodes`` writes the exact masses and principal moments back
into the compiled model (the runtime has no such checks; the compiler's frame flags depend on
CoM and axes only, which it keeps as written). The XML alone is thus a regularised model; the
compiled one is Pinocchio's, which ``check_against_pinocchio`` verifies to round-off.

Run: ``python benchmarks/mujoco_ref.py`` prints both timings next to pin.aba's, and the check.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from pinocchio_ref import (
    Node,
    paper_rigid_nodes,
    pinocchio_model,
    random_tree,
    rotor_inertia,
)
from timing import best_of


def _v(values) -> str:
    return " ".join(repr(float(x)) for x in values)


def _principal(inertia) -> tuple[np.ndarray, np.ndarray]:
    """Principal moments and the (w, x, y, z) quaternion of the principal axes."""
    moments, axes = np.linalg.eigh(np.asarray(inertia, float))
    if np.linalg.det(axes) < 0:
        axes[:, 0] *= -1
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, axes.flatten())
    return moments, quat


def _inertials(nodes: list[Node]) -> list[tuple[str, float, np.ndarray, np.ndarray]]:
    """(MJCF body name, mass, CoM in the body frame, inertia about the CoM) of every body."""
    out = []
    for nd in nodes:
        out.append((nd.name, nd.mass, np.asarray(nd.com, float), np.asarray(nd.inertia, float)))
        if nd.parent >= 0 and nd.rotor is not None:
            axis = np.asarray(nd.axis, float) / np.linalg.norm(nd.axis)
            out.append((f"{nd.name}.rotor", nd.rotor[0], np.zeros(3), rotor_inertia(axis, nd.rotor[1], nd.rotor[2])))
    return out


def mjcf_from_nodes(nodes: list[Node]) -> str:
    """MJCF of the multibody system ``pinocchio_model(nodes)`` builds (see the module docstring
    for the inertias MJCF cannot hold). Joint names are Pinocchio's: ``base``, ``j{k}``, and
    ``j{k}.motor``/``j{k}.deflection`` for flexible joints; rotor bodies are ``{name}.rotor``."""
    children = {k: [] for k in range(len(nodes))}
    for k, nd in enumerate(nodes):
        if nd.parent >= 0:
            children[nd.parent].append(k)
    inertial = {}
    for name, mass, com, inertia in _inertials(nodes):
        moments, quat = _principal(inertia)
        inertial[name] = (f'<inertial pos="{_v(com)}" quat="{_v(quat)}" mass="{float(mass)!r}" '
                          f'diaginertia="{_v(moments)}"/>')

    def body(k: int) -> list[str]:
        nd = nodes[k]
        inner = [inertial[nd.name]] + [line for c in children[k] for line in body(c)]
        if nd.parent < 0:
            return [f'<body name="{nd.name}">', '<freejoint name="base"/>', *inner, "</body>"]
        axis = np.asarray(nd.axis, float) / np.linalg.norm(nd.axis)
        at = f'pos="{_v(nd.at)}"'

        def hinge(name: str, extra: str = "") -> str:
            return f'<joint name="{name}" type="hinge" axis="{_v(axis)}"{extra}/>'

        if nd.rotor is None:
            return [f'<body name="{nd.name}" {at}>', hinge(f"j{k}"), *inner, "</body>"]
        rotor = inertial[f"{nd.name}.rotor"]
        if nd.stiffness > 0:
            spring = f' stiffness="{float(nd.stiffness)!r}" damping="{float(nd.damping)!r}"'
            return [f'<body name="{nd.name}.rotor" {at}>', hinge(f"j{k}.motor"), rotor,
                    f'<body name="{nd.name}">', hinge(f"j{k}.deflection", spring), *inner, "</body>", "</body>"]
        return [f'<body name="{nd.name}" {at}>', hinge(f"j{k}"), *inner,
                f'<body name="{nd.name}.rotor">', rotor, "</body>", "</body>"]

    lines = [
        '<mujoco model="flexspace">',
        '<compiler angle="radian" inertiafromgeom="false" boundmass="1e-9" boundinertia="1e-9" balanceinertia="true"/>',
        '<option gravity="0 0 0" integrator="Euler">',
        '<flag contact="disable" constraint="disable"/>',
        "</option>",
        "<worldbody>",
        *body(0),
        "</worldbody>",
        "</mujoco>",
    ]
    return "\n".join(lines)


def model_from_nodes(nodes: list[Node]) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """Compile ``mjcf_from_nodes(nodes)`` and write the exact masses and principal moments."""
    model = mujoco.MjModel.from_xml_string(mjcf_from_nodes(nodes))
    for name, mass, _, inertia in _inertials(nodes):
        b = model.body(name).id
        model.body_mass[b] = mass
        model.body_inertia[b] = _principal(inertia)[0]
    data = mujoco.MjData(model)
    mujoco.mj_setConst(model, data)  # subtree masses and the other derived constants
    return model, data


def _paper_nodes(flexible_joints: bool) -> list[Node]:
    nodes = paper_rigid_nodes()
    if not flexible_joints:
        nodes = [dataclasses.replace(nd, stiffness=0.0, damping=0.0) for nd in nodes]
    return nodes


def mujoco_model(flexible_joints: bool) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The paper robot with rigid links, built as ``us_pinocchio`` builds it: rigid joints
    (rotor welded to the link) or flexible Spong joints (rotor on its own hinge)."""
    return model_from_nodes(_paper_nodes(flexible_joints))


def _random_state(model, data, rng, base_velocity=True):
    """Random pose (normalised quaternion, joint angles in [-pi, pi]), velocities and
    generalised forces, in MuJoCo's coordinates."""
    data.qpos[0:3] = rng.normal(size=3)
    quat = rng.normal(size=4)
    data.qpos[3:7] = quat / np.linalg.norm(quat)
    data.qpos[7:] = rng.uniform(-np.pi, np.pi, model.nq - 7)
    data.qvel[:] = rng.normal(size=model.nv)
    if not base_velocity:
        data.qvel[0:6] = 0.0
    data.qfrc_applied[:] = rng.normal(size=model.nv) * 10


def us_mujoco(flexible_joints: bool, n=20000) -> tuple[float, int]:
    """Microseconds per ``mujoco.mj_forward`` call (Python loop, best of 5) and nv."""
    model, data = mujoco_model(flexible_joints)
    _random_state(model, data, np.random.default_rng(0))
    mujoco.mj_forward(model, data)

    def f():
        for _ in range(n):
            mujoco.mj_forward(model, data)
        return n

    return best_of(f) * 1e6, model.nv


def _compare(nodes: list[Node], rng, n_states: int) -> float:
    """Max over random states of |qacc_mujoco - aba| / |aba| (infinity norms, MuJoCo coordinates)."""
    model, data = model_from_nodes(nodes)
    pmodel, joint_ids = pinocchio_model(nodes)
    pdata = pmodel.createData()
    springs = {f"j{k}.deflection": (nd.stiffness, nd.damping)
               for k, nd in enumerate(nodes) if nd.rotor is not None and nd.stiffness > 0}
    hinges = []  # (MuJoCo qpos index, dof index, Pinocchio q index, v index, stiffness, damping)
    for lst in joint_ids.values():
        for name, jid in lst:
            if name != "base":
                j = model.joint(name)
                hinges.append((j.qposadr[0], j.dofadr[0], pmodel.joints[jid].idx_q, pmodel.joints[jid].idx_v,
                               *springs.get(name, (0.0, 0.0))))
    worst = 0.0
    for s in range(2 * n_states):
        _random_state(model, data, rng, base_velocity=bool(s % 2))
        mujoco.mj_forward(model, data)
        qm, vm, fm = data.qpos, data.qvel, data.qfrc_applied
        w, x, y, z = qm[3:7]
        R = pin.Quaternion(w, x, y, z).matrix()
        q, v, tau = pin.neutral(pmodel), np.zeros(pmodel.nv), np.zeros(pmodel.nv)
        q[0:3], q[3:7] = qm[0:3], [x, y, z, w]
        v[0:3], v[3:6] = R.T @ vm[0:3], vm[3:6]
        tau[0:3], tau[3:6] = R.T @ fm[0:3], fm[3:6]
        for iq, iv, pq, pv, k, c in hinges:
            q[pq], v[pv] = qm[iq], vm[iv]
            tau[pv] = fm[iv] - k * qm[iq] - c * vm[iv]
        a = pin.aba(pmodel, pdata, q, v, tau)
        ref = np.zeros(model.nv)
        ref[0:3] = R @ (a[0:3] + np.cross(v[3:6], v[0:3]))  # world second derivative of the origin
        ref[3:6] = a[3:6]
        for _, iv, _, pv, _, _ in hinges:
            ref[iv] = a[pv]
        worst = max(worst, np.max(np.abs(data.qacc - ref)) / np.max(np.abs(ref)))
    return worst


def check_against_pinocchio(n_states=5, seed=1) -> float:
    """Max relative difference between MuJoCo's qacc and Pinocchio's ABA over random states
    (half with a resting base, half with a moving one), for the paper robot with rigid and
    flexible joints and for random branched trees (``random_tree``: rigid and flexible joints,
    with and without rotors)."""
    rng = np.random.default_rng(seed)
    systems = [_paper_nodes(False), _paper_nodes(True)] + [random_tree(rng, 8) for _ in range(3)]
    return max(_compare(nodes, rng, n_states) for nodes in systems)


if __name__ == "__main__":
    from pinocchio_peer import us_pinocchio

    print(f"MuJoCo {mujoco.__version__}, time per forward-dynamics call from Python (best of 5)")
    for flexible in (False, True):
        us, nv = us_mujoco(flexible)
        us_pin, _ = us_pinocchio(flexible)
        label = "flexible joints" if flexible else "rigid joints"
        print(f"  {label:16s} nv={nv:2d}: mj_forward {us:6.2f} us   pin.aba {us_pin:6.2f} us")
    print(f"qacc vs pin.aba, max relative difference: {check_against_pinocchio():.2e}")
