"""MuJoCo peer for the forward-dynamics benchmark (benchmarks/run.py).

Why a peer: Pinocchio's ABA (``us_pinocchio`` in pinocchio_peer.py) is the reference cost of rigid
multibody forward dynamics. MuJoCo is the other widely used rigid-body engine and gets there
by another algorithm (composite-rigid-body mass matrix, sparse LDL factorisation of M, RNE
bias forces), so it gives a second, independent yardstick. The robot is the paper robot with
rigid links, written as MJCF by flexspace's own exporter (``flexspace.io.export.mjcf_string``,
docs/export.md) from the ``paper`` preset with its link modes off:

* free joint on the base, one hinge per revolute;
* rigid joints (``rotors="merged"``): each rotor merged into its link;
* flexible (Spong) joints (``rotors="separate"``): the rotor body sits on its own hinge
  ``joint{k}.motor`` and carries the link on the deflection hinge ``joint{k}.deflection``, whose
  ``stiffness``/``damping`` is the torsional spring/damper;
* zero gravity, no geoms, no armature, no friction loss.

``check_against_pinocchio`` compares that model with the one ``pinocchio_model`` builds by its own
route from the issue's table (``paper_rigid_nodes()`` in tests/pinocchio_ref.py, not the preset),
and random branched trees exported through ``flexspace_dict`` against their ``pinocchio_model``.

What is timed: ``us_mujoco`` runs n calls of ``mujoco.mj_forward(model, data)`` from Python
at a fixed random state, best of 5 repetitions, like ``us_pinocchio`` does for ``pin.aba``.
One call is the whole forward pass: kinematics, mass matrix and its factorisation, bias
forces, spring/damper forces, qacc. Each call includes the Python binding overhead. MuJoCo
has no C-side loop over mj_forward (``mujoco.rollout`` loops mj_step, which also integrates,
and its internal timers need a Python ``mjcb_time`` callback inside the timed region), so
there is no cleaner measurement from Python; this is the same footing as the pin.aba loop.

What MJCF cannot hold: MuJoCo's compiler only accepts physically realisable rigid bodies,
and a moving body needs positive mass and principal moments. The paper data are idealised
(massless Cardan crosses, slender beams with zero axial inertia, rotor inertias that violate
the triangle inequality), so the exported file asks the compiler to regularise only those
bodies and keeps their exact values in ``<custom>`` entries, which
``flexspace.io.export.exact_inertia`` writes back into the compiled model (the runtime has no
such checks; docs/export.md).

Run: ``python benchmarks/mujoco_ref.py`` prints both timings next to pin.aba's, and the check.
"""

from __future__ import annotations

import dataclasses
import sys
import tomllib
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

import flexspace
from flexspace.io.export import exact_inertia, mjcf_string
from flexspace.model import preset_path
from flexspace.model.overrides import rigid_links

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from pinocchio_ref import (
    flexspace_dict,
    paper_rigid_nodes,
    pinocchio_model,
    random_tree,
)
from timing import best_of


def model_from_robot(robot, rotors: str = "separate") -> tuple[mujoco.MjModel, mujoco.MjData]:
    """Compile the exporter's MJCF of ``robot`` and write the exact masses and principal moments."""
    model = mujoco.MjModel.from_xml_string(mjcf_string(robot, rotors, warn=False))
    data = mujoco.MjData(model)
    exact_inertia(model, data)
    return model, data


def paper_rigid_links():
    """The ``paper`` preset with its link modes off (rigid links)."""
    d = rigid_links(tomllib.loads(preset_path("paper").read_text()))
    return flexspace.robot_from_dict(d, "paper (rigid links)")


def mujoco_model(flexible_joints: bool) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The paper robot with rigid links, built as ``us_pinocchio`` builds it: rigid joints
    (rotor merged into the link) or flexible Spong joints (rotor on its own hinge)."""
    return model_from_robot(paper_rigid_links(), "separate" if flexible_joints else "merged")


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


def _compare(mj, nodes, rng, n_states: int, names=None) -> float:
    """Max over random states of |qacc_mujoco - aba| / |aba| (infinity norms, MuJoCo coordinates):
    ``mj`` = (MjModel, MjData), ``pinocchio_model(nodes)`` the reference; ``names`` maps its joint
    names to the MJCF's (default: the same)."""
    model, data = mj
    names = names or {}
    pmodel, joint_ids = pinocchio_model(nodes)
    pdata = pmodel.createData()
    springs = {f"j{k}.deflection": (nd.stiffness, nd.damping)
               for k, nd in enumerate(nodes) if nd.rotor is not None and nd.stiffness > 0}
    hinges = []  # (MuJoCo qpos index, dof index, Pinocchio q index, v index, stiffness, damping)
    for lst in joint_ids.values():
        for name, jid in lst:
            if name != "base":
                j = model.joint(names.get(name, name))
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
    paper = {f"j{k}{s}": f"joint{k}{s}" for k in range(1, 7) for s in ("", ".motor", ".deflection")}
    rigid_nodes = [dataclasses.replace(nd, stiffness=0.0, damping=0.0) for nd in paper_rigid_nodes()]
    worst = max(_compare(mujoco_model(False), rigid_nodes, rng, n_states, paper),
                _compare(mujoco_model(True), paper_rigid_nodes(), rng, n_states, paper))
    for _ in range(3):
        nodes = random_tree(rng, 8)
        robot = flexspace.robot_from_dict(flexspace_dict(nodes), "random tree")
        worst = max(worst, _compare(model_from_robot(robot), nodes, rng, n_states))
    return worst


if __name__ == "__main__":
    from pinocchio_peer import us_pinocchio

    print(f"MuJoCo {mujoco.__version__}, time per forward-dynamics call from Python (best of 5)")
    for flexible in (False, True):
        us, nv = us_mujoco(flexible)
        us_pin, _ = us_pinocchio(flexible)
        label = "flexible joints" if flexible else "rigid joints"
        print(f"  {label:16s} nv={nv:2d}: mj_forward {us:6.2f} us   pin.aba {us_pin:6.2f} us")
    print(f"qacc vs pin.aba, max relative difference: {check_against_pinocchio():.2e}")
