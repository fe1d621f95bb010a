"""URDF and MJCF export of a robot's rigid equivalent (docs/export.md), so that the same robot can
be run in Pinocchio, MuJoCo or any other rigid-body engine.

What is written is :func:`flexspace.io.rigid.rigid_equivalent`: rigid links (flexible bodies with
their undeformed inertia), welded bodies merged into the link that moves them, flexible (Spong)
joints either with the rotor on its own revolute and the spring k, c on the deflection revolute
(``rotors="separate"``, default) or rigid with the rotor merged into the link (``"merged"``).

Conventions (units SI, angles in radians, as flexspace):

- link frame = the moving joint frame (the body frame of a free body); a joint's origin is the
  joint frame on the parent link, with the marker rotation (``rotation_deg``): URDF
  ``<origin xyz rpy>`` (fixed-axis roll, pitch, yaw: R = Rz(yaw) Ry(pitch) Rx(roll)), MJCF body
  ``pos`` and ``quat`` (w, x, y, z);
- revolute -> URDF ``continuous`` (no limits), MJCF ``hinge``; joint names are flexspace's
  coordinate labels (``joint3``, ``joint3.motor``, ``joint3.deflection``);
- free-floating base -> URDF: the root link, with no joint (URDF has no floating joint; Pinocchio:
  ``buildModelFromUrdf(path, pin.JointModelFreeFlyer())``); MJCF: ``<freejoint/>``;
  fixed base -> a joint to the link ``world`` (URDF), a body under ``<worldbody>`` (MJCF);
- joint spring k, damper c: MJCF hinge ``stiffness``/``damping``; URDF ``<dynamics damping>`` and
  k in a comment (URDF has no joint spring); gravity: MJCF ``<option gravity>``, URDF a comment;
- MuJoCo's compiler refuses moving bodies with zero mass or a zero principal moment and inertias
  that break the triangle inequality (the paper's massless Cardan crosses, slender beams,
  reduced rotor inertias). The file then writes the exact values anyway, asks the compiler to
  regularise only the offending ones (``boundmass``, ``boundinertia``, ``balanceinertia``) and keeps
  the exact mass and principal moments of those bodies in ``<custom><numeric>`` entries;
  :func:`exact_inertia` writes them back into a compiled ``mujoco.MjModel``.

Joint friction, constant loads and body modes are not exportable: each is one comment in the file
and one :class:`ExportWarning`.
"""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from flexspace.errors import ModelError, OutputError
from flexspace.io.atomic import write_text
from flexspace.io.rigid import ROTORS, rigid_equivalent

__all__ = ["ExportWarning", "FORMATS", "export", "urdf_string", "mjcf_string", "exact_inertia", "rpy_of",
           "quat_of", "EXACT_PREFIX"]

FORMATS = ("urdf", "mjcf")
_SUFFIX = {".urdf": "urdf", ".xml": "mjcf", ".mjcf": "mjcf"}
EXACT_PREFIX = "flexspace.exact_inertia:"  # MJCF <numeric name=...>: exact mass and principal moments
_BOUND = 1e-12  # kg, kg m^2: MuJoCo's compiler bounds below this (its own limit is mjMINVAL = 1e-15)


class ExportWarning(UserWarning):
    """Something of the robot that the exported file cannot carry (friction, loads, modes)."""


# ---------------------------------------------------------------------------- numbers and rotations
def _f(x) -> str:
    return repr(float(x) + 0.0)  # + 0.0: no "-0.0"


def _v(values) -> str:
    return " ".join(_f(x) for x in values)


def _rotation(R, who: str) -> np.ndarray:
    """``R`` as a 3 x 3 rotation matrix (real, finite, orthonormal with det +1 to 1e-6), or ModelError."""
    try:
        raw = np.asarray(R)
        ok = raw.dtype.kind in "fiu"
        a = raw.astype(float) if ok else None
    except (TypeError, ValueError):
        a = None
    if a is None or a.shape != (3, 3):
        shape = getattr(a, "shape", None) if a is not None else None
        raise ModelError(f"{who}: R must be a 3 x 3 rotation matrix of real numbers, got "
                         f"{'shape ' + str(shape) if shape is not None else type(R).__name__}")
    if not np.all(np.isfinite(a)):
        raise ModelError(f"{who}: R holds a non-finite number (NaN or inf)")
    err = np.abs(a @ a.T - np.eye(3)).max()
    if err > 1e-6 or np.linalg.det(a) < 0:
        raise ModelError(f"{who}: R is not a rotation matrix (|R R^T - I| = {err:.3g}, det {np.linalg.det(a):.3g}; "
                         "a rotation is orthonormal with det +1)")
    return a


def rpy_of(R) -> np.ndarray:
    """URDF roll, pitch, yaw (rad) of the rotation matrix R = Rz(yaw) Ry(pitch) Rx(roll).

    Yaw first zeroes R'[1,0] of R' = Rz(-yaw) R exactly, so pitch and roll follow from R' without
    loss of precision at any pitch (also at +-90 degrees, where yaw alone is undetermined)."""
    R = _rotation(R, "rpy_of")
    yaw = np.arctan2(R[1, 0], R[0, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    Rp = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) @ R
    pitch = np.arctan2(-Rp[2, 0], Rp[0, 0])
    roll = np.arctan2(-Rp[1, 2], Rp[1, 1])
    return np.array([roll, pitch, yaw])


def quat_of(R) -> np.ndarray:
    """Unit quaternion (w, x, y, z), w >= 0, of the rotation matrix R (Shepperd's method)."""
    R = _rotation(R, "quat_of")
    tr = np.trace(R)
    k = int(np.argmax([tr, R[0, 0], R[1, 1], R[2, 2]]))
    if k == 0:
        s = 2.0 * np.sqrt(1.0 + tr)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif k == 1:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif k == 2:
        s = 2.0 * np.sqrt(1.0 - R[0, 0] + R[1, 1] - R[2, 2])
        q = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 - R[0, 0] - R[1, 1] + R[2, 2])
        q = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
    q = np.array(q) / np.linalg.norm(q)
    return -q if q[0] < 0 else q


def _principal(I) -> tuple[np.ndarray, np.ndarray]:
    """Principal moments (kg m^2, >= 0) and the (w, x, y, z) quaternion of the principal axes."""
    moments, axes = np.linalg.eigh(np.asarray(I, float))
    if np.linalg.det(axes) < 0:
        axes[:, 0] *= -1
    return np.maximum(moments, 0.0), quat_of(axes)


def _comment(text: str) -> ET.Element:
    return ET.Comment(" " + text.replace("--", "- -").replace("\n", " ") + " ")


# ---------------------------------------------------------------------------- common checks
def _bool(x, who: str, name: str = "warn") -> None:
    if not isinstance(x, (bool, np.bool_)):
        raise ModelError(f"{who}: {name} must be True or False, not {x!r}")


def _model(robot, rotors, fmt):
    if rotors not in ROTORS:
        raise ModelError(f"rotors: must be one of {', '.join(map(repr, ROTORS))}, got {rotors!r}")
    rm = rigid_equivalent(robot, rotors)
    names = [lk.name for lk in rm.links]
    if "world" in names:
        raise ModelError(f"{fmt} export: body name 'world' is reserved for the absolute frame; rename the body")
    jn = [lk.joint_name for lk in rm.links]
    dup = sorted({n for n in jn if jn.count(n) > 1})
    if dup:  # pragma: no cover - flexspace's labels are unique
        raise ModelError(f"{fmt} export: joint names {dup} are used twice")
    return rm


def _header(rm, fmt) -> list[str]:
    lines = [f"flexspace {rm.name!r}: rigid equivalent exported to {fmt.upper()} (docs/export.md); rotors {rm.rotors}; "
             "SI units, radians"]
    return lines + [f"not exported: {x}" for x in rm.lost]


def _warn(rm, fmt, stacklevel=3):
    for x in rm.lost:
        warnings.warn(f"{fmt} export of '{rm.name}' drops {x}", ExportWarning, stacklevel=stacklevel)
    odd = [lk.name for lk in rm.links if _idealised(lk)] if fmt == "urdf" else []  # (MJCF: its own bound note)
    if odd:
        warnings.warn(f"urdf export of '{rm.name}': link(s) {', '.join(odd)} have idealised or equivalent inertias "
                      "(a zero principal moment, or moments that break the triangle inequality: slender beams, "
                      "reduced rotors); Pinocchio reads them, readers that check for a physical body (flexspace's "
                      "URDF import among them) refuse them", ExportWarning, stacklevel=stacklevel)


# ---------------------------------------------------------------------------- URDF
def urdf_string(robot, rotors: str = "separate", warn: bool = True) -> str:
    """The URDF (text) of ``robot``'s rigid equivalent (module docstring). A free-floating robot
    must have exactly one free root, the URDF root link; a fixed-base robot hangs from ``world``.
    ``warn``: an :class:`ExportWarning` per thing the file cannot carry."""
    _bool(warn, "urdf_string")
    rm = _model(robot, rotors, "urdf")
    text = _urdf(rm)
    if warn:
        _warn(rm, "urdf")
    return text


def _idealised(lk) -> bool:
    """Whether a link's inertia is not a physical rigid body's (mass > 0 and a zero principal moment,
    or a moment above the sum of the other two): exact in flexspace, refused by physical checks."""
    if lk.mass <= 0:
        return False
    a, b, c = np.sort(np.linalg.eigvalsh(0.5 * (lk.inertia + lk.inertia.T)))
    return a <= 1e-12 * max(c, 1e-300) or c > (a + b) * (1 + 1e-12)


def _urdf(rm) -> str:
    links = rm.links
    roots = [lk for lk in links if lk.parent < 0]
    free = [lk for lk in roots if lk.joint == "free"]
    if free and len(roots) > 1:
        raise ModelError(f"urdf export of '{rm.name}': a URDF has one root link; this robot has "
                         f"{len(roots)} roots ({', '.join(lk.name for lk in roots)}) and a free one: use MJCF")
    root = ET.Element("robot", name=rm.name)
    for line in _header(rm, "urdf"):
        root.append(_comment(line))
    g = rm.gravity
    root.append(_comment(f"gravity [{_v(g)}] m/s^2, absolute frame: URDF has no gravity, set it in the engine "
                         "(Pinocchio: model.gravity; its default is -9.81 z)"))
    if free:
        root.append(_comment(f"free-floating base '{free[0].name}': URDF has no floating joint; add one at the root "
                             "link (Pinocchio: buildModelFromUrdf(path, pin.JointModelFreeFlyer()))"))
    else:
        ET.SubElement(root, "link", name="world")
    for lk in links:
        el = ET.SubElement(root, "link", name=lk.name)
        if lk.flexible:
            el.append(_comment("flexible, exported rigid (undeformed inertia, modes dropped): " + ", ".join(lk.flexible)))
        if len(lk.bodies) > 1:
            el.append(_comment("merged bodies: " + ", ".join(lk.bodies)))
        if _idealised(lk):
            el.append(_comment("idealised or equivalent inertia, exact: not a physical rigid body (a zero principal "
                               "moment, or the triangle inequality broken)"))
        inertial = ET.SubElement(el, "inertial")
        ET.SubElement(inertial, "origin", xyz=_v(lk.com), rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=_f(lk.mass))
        I = lk.inertia
        ET.SubElement(inertial, "inertia", ixx=_f(I[0, 0]), ixy=_f(I[0, 1]), ixz=_f(I[0, 2]), iyy=_f(I[1, 1]),
                      iyz=_f(I[1, 2]), izz=_f(I[2, 2]))
        if lk.joint == "free":
            continue
        parent = "world" if lk.parent < 0 else links[lk.parent].name
        jt = ET.SubElement(root, "joint", name=lk.joint_name, type="continuous" if lk.joint == "revolute" else "fixed")
        ET.SubElement(jt, "parent", link=parent)
        ET.SubElement(jt, "child", link=lk.name)
        R, p = lk.origin
        ET.SubElement(jt, "origin", xyz=_v(p), rpy=_v(rpy_of(R)))
        if lk.joint == "revolute":
            ET.SubElement(jt, "axis", xyz=_v(lk.axis))
            if lk.stiffness or lk.damping:
                jt.append(_comment(f"flexible (Spong) joint: spring stiffness k = {_f(lk.stiffness)} N m/rad "
                                   "(URDF has no joint spring: apply -k q in the engine); damping c below, N m s/rad"))
                ET.SubElement(jt, "dynamics", damping=_f(lk.damping))
            if lk.friction:
                jt.append(_comment(f"joint friction of '{lk.friction}' not exported"))
    ET.indent(root)
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


# ---------------------------------------------------------------------------- MJCF
def _needs_bound(m, moments) -> bool:
    """Would MuJoCo's compiler refuse or change this inertia (zero mass or moment, or not a
    physical body: a principal moment larger than the sum of the other two)?"""
    a, b, c = np.sort(moments)
    return m < _BOUND or a < _BOUND or a + b < c * (1.0 + 1e-9)


def mjcf_string(robot, rotors: str = "separate", warn: bool = True) -> str:
    """The MJCF (text) of ``robot``'s rigid equivalent (module docstring). ``warn``: an
    :class:`ExportWarning` per thing the file cannot carry."""
    _bool(warn, "mjcf_string")
    rm = _model(robot, rotors, "mjcf")
    text = _mjcf(rm)
    if warn:
        _warn(rm, "mjcf")
    return text


def _mjcf(rm) -> str:
    links = rm.links
    root = ET.Element("mujoco", model=rm.name)
    for line in _header(rm, "mjcf"):
        root.append(_comment(line))
    compiler = ET.SubElement(root, "compiler", angle="radian", inertiafromgeom="false")
    ET.SubElement(root, "option", gravity=_v(rm.gravity))
    principal = [_principal(lk.inertia) for lk in links]
    bounded = [k for k, lk in enumerate(links) if _needs_bound(lk.mass, principal[k][0])]
    if bounded:
        compiler.set("boundmass", _f(_BOUND))
        compiler.set("boundinertia", _f(_BOUND))
        compiler.set("balanceinertia", "true")
        root.append(_comment("bodies " + ", ".join(links[k].name for k in bounded) + " have zero mass or inertia or "
                             "an inertia no physical body has (idealised data): MuJoCo's compiler regularises them "
                             "(boundmass, boundinertia, balanceinertia); the exact mass and principal moments are "
                             f"the numeric entries '{EXACT_PREFIX}<body>' (flexspace.io.export.exact_inertia "
                             "writes them into the compiled model)"))
        custom = ET.SubElement(root, "custom")
        for k in bounded:
            ET.SubElement(custom, "numeric", name=EXACT_PREFIX + links[k].name,
                          data=_v([links[k].mass, *principal[k][0]]))
    world = ET.SubElement(root, "worldbody")
    elements = {}
    for k, lk in enumerate(links):
        parent = world if lk.parent < 0 else elements[lk.parent]
        body = ET.SubElement(parent, "body", name=lk.name)
        elements[k] = body
        if lk.joint != "free":
            R, p = lk.origin
            body.set("pos", _v(p))
            body.set("quat", _v(quat_of(R)))
        if lk.flexible:
            body.append(_comment("flexible, exported rigid (undeformed inertia, modes dropped): " + ", ".join(lk.flexible)))
        if len(lk.bodies) > 1:
            body.append(_comment("merged bodies: " + ", ".join(lk.bodies)))
        if lk.joint == "free":
            ET.SubElement(body, "freejoint", name=lk.joint_name)
        elif lk.joint == "revolute":
            jt = ET.SubElement(body, "joint", name=lk.joint_name, type="hinge", pos="0 0 0", axis=_v(lk.axis))
            if lk.stiffness or lk.damping:
                jt.set("stiffness", _f(lk.stiffness))
                jt.set("damping", _f(lk.damping))
            if lk.friction:
                body.append(_comment(f"joint friction of '{lk.friction}' not exported"))
        moments, quat = principal[k]
        ET.SubElement(body, "inertial", pos=_v(lk.com), quat=_v(quat), mass=_f(lk.mass), diaginertia=_v(moments))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def exact_inertia(model, data=None):
    """Write the exact masses and principal moments that an exported MJCF keeps in its
    ``<numeric name="flexspace.exact_inertia:<body>">`` entries into the compiled ``mujoco.MjModel``
    ``model`` (in place; the runtime has none of the compiler's checks), then recompute its derived
    constants (``mj_setConst``; ``data``: an MjData of the model, made if None). Returns ``model``."""
    import mujoco

    if not isinstance(model, mujoco.MjModel):
        raise ModelError(f"exact_inertia: model must be a compiled mujoco.MjModel (mujoco.MjModel.from_xml_path), "
                         f"not {type(model).__name__}")
    if data is not None and not isinstance(data, mujoco.MjData):
        raise ModelError(f"exact_inertia: data must be a mujoco.MjData of the model or None, not {type(data).__name__}")
    for k in range(model.nnumeric):
        name = model.numeric(k).name
        if not name.startswith(EXACT_PREFIX):
            continue
        values = np.asarray(model.numeric(k).data, float)
        b = model.body(name[len(EXACT_PREFIX):]).id
        model.body_mass[b] = values[0]
        model.body_inertia[b] = values[1:4]
    mujoco.mj_setConst(model, mujoco.MjData(model) if data is None else data)
    return model


# ---------------------------------------------------------------------------- files
EXPORT_MARK = "rigid equivalent exported to"  # in the first comment of every file export writes


def _ours(path: Path) -> bool:
    """Whether the existing file ``path`` was written by flexspace's export (its header comment) and is
    unchanged since (the directory's record of what flexspace wrote, io/atomic.py): an exported file the
    user edited (limits, meshes added by hand) is theirs now, and kept as any other."""
    from flexspace.io.atomic import written_by_flexspace

    if not written_by_flexspace(path):
        return False
    try:
        with open(path, "rb") as f:
            head = f.read(4096).decode("utf-8", "replace")
    except OSError:
        return False
    return "<!-- flexspace " in head and EXPORT_MARK in head


def export(robot, path, format: str | None = None, rotors: str = "separate", overwrite: bool = False) -> Path:
    """Write ``robot``'s rigid equivalent to ``path`` (atomically) as URDF or MJCF.

    ``format``: "urdf" or "mjcf"; None takes it from the suffix (.urdf; .xml or .mjcf).
    ``rotors``: "separate" (default: rotor on the motor revolute, the link on the deflection
    revolute with the joint spring; flexspace's dynamics with rigid links) or "merged" (rigid
    joints, rotors merged into the links). What the file cannot carry (friction, loads, modes)
    is a comment in it and an :class:`ExportWarning`. An existing file that an earlier export wrote,
    unchanged since, is replaced; any other existing file (the URDF the robot was imported from, a hand-written
    MJCF) only with ``overwrite=True``. A leading ``~`` is the home directory. Returns the path."""
    if isinstance(path, Path) or hasattr(path, "__fspath__"):
        path = str(Path(path))
    if not isinstance(path, str) or not path.strip():
        raise ModelError(f"export: path must be the file to write (.urdf, .xml or .mjcf), got {path!r}")
    _bool(overwrite, "export", "overwrite")
    if "\0" in path:
        raise ModelError(f"export: path {path!r} holds a NUL character, which no file name can")
    path = Path(path).expanduser()
    long = [part for part in path.parts if len(part.encode("utf-8", "surrogateescape")) > 255]
    if long:
        raise ModelError(f"{path}: the name '{long[0][:40]}...' is {len(long[0].encode('utf-8', 'surrogateescape'))} "
                         "bytes; file systems allow at most 255 per name")
    if format is not None and format not in FORMATS:
        raise ModelError(f"format: must be 'urdf' or 'mjcf', got {format!r}")
    if path.is_dir():  # before the suffix: a directory has none, and 'give format=' would not help
        example = path / ("robot.xml" if format == "mjcf" else "robot.urdf")
        raise ModelError(f"{path}: is a directory; give the file to write (e.g. {example})")
    if format is None:
        format = _SUFFIX.get(path.suffix.lower())
        if format is None:
            raise ModelError(f"{path}: cannot tell the export format from the suffix '{path.suffix}' "
                             "(.urdf for URDF, .xml or .mjcf for MJCF); give format='urdf' or 'mjcf'")
    named = _SUFFIX.get(path.suffix.lower())
    if named is None:  # robot.toml, a result .nc: a file of another kind, maybe the user's own
        raise ModelError(f"{path}: the suffix '{path.suffix}' is not a {format.upper()} file's; use "
                         f"{'.urdf' if format == 'urdf' else '.xml or .mjcf'}")
    if named != format:  # an MJCF file called .urdf (or the reverse) misleads every reader
        raise ModelError(f"{path}: the suffix '{path.suffix}' names {named.upper()}, but the format is "
                         f"{format.upper()}; use {'.urdf' if format == 'urdf' else '.xml or .mjcf'}")
    rm = _model(robot, rotors, format)
    text = (_urdf if format == "urdf" else _mjcf)(rm)
    if path.exists() and not overwrite and not _ours(path):
        raise OutputError(f"{path}: exists and was not written by flexspace's export, or was changed since (it may be "
                          "your own file, e.g. the URDF the robot was imported from): give another path, or "
                          "overwrite=True to replace it")
    try:
        write_text(path, text)
    except OSError as err:  # (write_text names most of these itself, as OutputError)
        raise OutputError(f"{path}: cannot write: {err.strerror or err}") from None
    _warn(rm, format)
    return path
