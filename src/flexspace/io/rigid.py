"""The rigid equivalent of a robot: its description tree as rigid links on revolute, free and fixed
joints, the form a rigid-body engine (URDF, MJCF, Pinocchio) takes.

Built from ``description.tree`` alone (no kernel), the way the Pinocchio cross-check
(app/crosscheck.py) builds its reference, with the same per-body pieces:

- :func:`joint_frame`: the joint frame Q of a tree body on its parent (marker position ``at`` and
  the marker rotation ``q_marker.rot``, e.g. ``rotation_deg``), in the parent body's frame;
- :func:`body_in_joint`: the body frame in the moving joint frame (``p_marker``);
- :func:`rigid_inertia`: mass (kg), mass centre (m) and inertia about it (kg m^2) of a body's
  undeformed invariants, in its body frame.

:func:`rigid_equivalent` merges every tree body that is welded (a fixed joint; a rotor welded to
its link) into the link of the joint that moves it, as Pinocchio merges bodies on fixed joints.
Flexible bodies become rigid with their undeformed inertia (their modes are dropped). Flexible
(Spong) joints either keep the rotor on the motor revolute and the link on the deflection revolute
with the spring k and damper c (``rotors="separate"``, the same dynamics as flexspace with rigid
links), or become one rigid revolute with the rotor merged into the link (``rotors="merged"``, the
k -> infinity limit: the spring and the deflection coordinate are dropped, as flexspace models a
rigid joint with a rotor).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from flexspace.errors import ModelError
from flexspace.model.compiled import FIXED, FREE, REVOLUTE

__all__ = ["RigidLink", "RigidModel", "joint_frame", "body_in_joint", "rigid_inertia", "rigid_equivalent"]

ROTORS = ("separate", "merged")


def joint_frame(t) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) of the joint frame Q of tree body ``t`` in its parent's body frame (in the absolute
    frame for a root): position ``q_marker.pos`` (m), axes rotated by ``q_marker.rot``."""
    return np.asarray(t.q_marker.rot, float), np.asarray(t.q_marker.pos, float)


def body_in_joint(t) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) of the body frame of ``t`` in its moving joint frame: the inverse of the child
    marker P (the joint point on the body, ``p_marker``), R = P_rot^T, p = -P_rot^T P_pos (m)."""
    Pr = np.asarray(t.p_marker.rot, float)
    return Pr.T, -Pr.T @ np.asarray(t.p_marker.pos, float)


def rigid_inertia(inv) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass in kg, mass centre c in m, inertia about c in kg m^2) of the undeformed body with
    invariants ``inv`` (body frame): c = S0 / m, I_c = I0 - m (|c|^2 1 - c c^T) (symmetrised).
    A body of zero mass has c = 0 and I_c = I0."""
    m = float(inv.mass)
    I0 = np.asarray(inv.I0, float)
    if m <= 0.0:
        return 0.0, np.zeros(3), 0.5 * (I0 + I0.T)
    c = np.asarray(inv.S0, float) / m
    Ic = I0 - m * (c @ c * np.eye(3) - np.outer(c, c))
    return m, c, 0.5 * (Ic + Ic.T)


def _compose(a, b):
    """(R, p) of frame b given in frame a, expressed in a's parent: a * b."""
    return a[0] @ b[0], a[0] @ b[1] + a[1]


@dataclass
class RigidLink:
    """One rigid link: the bodies moved by one joint, in the link frame (the moving joint frame;
    the body frame for a free body).

    ``parent``: index of the parent link, -1 for the absolute frame (world). ``joint``: "free",
    "revolute" or "fixed" (a link welded to the world). ``joint_name``: the flexspace coordinate
    label of a revolute (``joint3``, ``joint3.motor``, ``joint3.deflection``), the body name for a
    free joint, the file's joint name for a fixed one. ``origin``: (R, p) of the joint frame in the
    parent link frame (m). ``axis``: unit joint axis in that frame. ``stiffness`` (N m/rad),
    ``damping`` (N m s/rad): the Spong spring and damper on a deflection revolute.
    ``mass`` (kg), ``com`` (m), ``inertia`` (about the com, kg m^2): the merged rigid inertia in
    the link frame. ``bodies``: the tree bodies merged into it; ``flexible``: those with modes
    (exported rigid); ``friction``: the file joint whose friction rides on this revolute.
    """

    name: str
    parent: int
    joint: str
    joint_name: str
    origin: tuple
    axis: np.ndarray
    stiffness: float = 0.0
    damping: float = 0.0
    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    bodies: list = field(default_factory=list)
    flexible: list = field(default_factory=list)
    friction: str = ""
    # accumulators: mass, first moment (kg m) and inertia about the link origin (kg m^2)
    _h: np.ndarray = field(default_factory=lambda: np.zeros(3), repr=False)
    _Io: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)), repr=False)

    def add(self, name, m, c, Ic, placement):
        """Merge a body (mass m, com c, inertia Ic about c, all in its own frame) whose frame is
        ``placement`` = (R, p) in the link frame."""
        R, p = placement
        cl = R @ c + p
        self.mass += m
        self._h += m * cl
        self._Io += R @ Ic @ R.T + m * (cl @ cl * np.eye(3) - np.outer(cl, cl))
        if self.mass > 0.0:
            self.com = self._h / self.mass
            Ic_l = self._Io - self.mass * (self.com @ self.com * np.eye(3) - np.outer(self.com, self.com))
        else:
            self.com, Ic_l = np.zeros(3), self._Io.copy()
        self.inertia = 0.5 * (Ic_l + Ic_l.T)
        self.bodies.append(name)


@dataclass
class RigidModel:
    """The rigid equivalent of a robot: ``links`` (parents first), gravity (m/s^2, absolute frame)
    and what the rigid form cannot carry, one line each in ``lost`` (joint friction, constant
    loads, body modes, the springs of merged flexible joints)."""

    name: str
    links: list
    gravity: np.ndarray
    rotors: str
    lost: list


def _description(robot):
    d = getattr(robot, "description", robot)
    if not hasattr(d, "tree") or not hasattr(d, "spec"):
        raise ModelError(f"robot: expected a flexspace Robot or Description, got {type(robot).__name__}")
    return d


def rigid_equivalent(robot, rotors: str = "separate") -> RigidModel:
    """The rigid links of ``robot`` (a Robot or its Description); see the module docstring.
    ``rotors``: "separate" (rotor on the motor revolute, link on the deflection revolute with
    the spring) or "merged" (one rigid revolute, rotor merged into the link, spring dropped)."""
    if rotors not in ROTORS:
        raise ModelError(f"rotors: must be one of {', '.join(map(repr, ROTORS))}, got {rotors!r}")
    d = _description(robot)
    tree = d.tree
    if rotors == "merged" and not any(t.role == "motor" for t in tree):
        # (a rigid joint's rotor is welded to its link either way: nothing would be merged)
        raise ModelError(f"rotors = 'merged': robot '{d.spec.name}' has no flexible (Spong) joints, so no rotor on a "
                         "spring to merge; both values give the same model: leave rotors out")
    links: list[RigidLink] = []
    where: dict[int, tuple[int, tuple]] = {}  # tree body -> (link, body frame in the link frame)
    lost = []
    merged_springs = []
    eye = (np.eye(3), np.zeros(3))
    for i, t in enumerate(tree):
        Q = joint_frame(t)
        Mb = body_in_joint(t)
        if t.parent >= 0:
            pl, Mp = where[t.parent]
            origin = _compose(Mp, Q)
        else:
            pl, origin = -1, Q
        weld = t.jtype == FIXED or (t.jtype == REVOLUTE and rotors == "merged" and t.role == "link")
        if t.jtype == FREE:
            links.append(RigidLink(t.name, -1, "free", t.name, eye, np.zeros(3)))
            where[i] = (len(links) - 1, eye)
        elif not weld:
            label = t.joint if rotors == "merged" and t.role == "motor" else t.coord
            name = t.name
            if rotors == "merged" and t.role == "motor":  # the link takes the outboard body's name
                name = next(o.name for o in tree[i + 1:] if o.parent == i and o.role == "link")
            links.append(RigidLink(name, pl, "revolute", label, origin, np.asarray(t.axis, float)
                                   / np.linalg.norm(t.axis), float(t.stiffness), float(t.damping),
                                   friction=t.joint if t.friction is not None else ""))
            where[i] = (len(links) - 1, Mb)
        elif pl < 0:  # welded to the absolute frame
            links.append(RigidLink(t.name, -1, "fixed", t.joint, origin, np.zeros(3)))
            where[i] = (len(links) - 1, Mb)
        else:
            if t.jtype == REVOLUTE and (t.stiffness or t.damping):
                merged_springs.append(f"{t.joint} (k = {t.stiffness:g} N m/rad, c = {t.damping:g} N m s/rad)")
            where[i] = (pl, _compose(origin, Mb))
        k, place = where[i]
        m, c, Ic = rigid_inertia(t.body.inv)
        links[k].add(t.name, m, c, Ic, place)
        if t.body.n_modes:
            links[k].flexible.append(f"{t.name} ({t.body.kind}, {t.body.n_modes} modes)")
    flex = [f for lk in links for f in lk.flexible]
    if flex:
        lost.append("body modes (and modal damping): the flexible bodies are exported rigid with their undeformed "
                    "inertia: " + ", ".join(flex))
    fr = [lk.friction for lk in links if lk.friction]
    if fr:
        lost.append("joint friction: " + ", ".join(fr))
    if getattr(d.spec, "loads", None):
        lost.append(f"constant loads: {len(d.spec.loads)} load(s) on "
                    + ", ".join(sorted({ld.body for ld in d.spec.loads})))
    if merged_springs:
        lost.append("joint springs (rotors merged: the joints are rigid, k -> infinity): " + ", ".join(merged_springs))
    return RigidModel(d.spec.name, links, np.asarray(d.spec.gravity, float), rotors, lost)
