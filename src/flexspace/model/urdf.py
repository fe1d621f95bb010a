"""URDF import: a URDF robot, optionally made flexible by an overlay file, as a flexspace robot.

``urdf_robot_dict(urdf, overlay)`` parses the URDF with yourdfpy (no XML is read here) and returns
the content of the equivalent flexspace robot file (the dict ``robot_from_dict`` takes) and the notes
on what was not imported; ``to_toml`` writes that dict as a robot TOML file and
``load_urdf_description`` builds it. docs/urdf.md describes the mapping and the overlay.

Mapping (URDF -> flexspace, names kept):
- a link with an ``<inertial>`` of mass > 0 is a rigid body: ``com`` = inertial origin xyz, the
  inertia turned into the link frame by the inertial origin rpy; a link without one (or of mass 0)
  is massless; massless leaf links (tool frames) are dropped, with a note;
- a revolute or continuous joint is a revolute joint: origin xyz -> ``at`` on the parent, origin
  rpy -> ``rotation_deg``, ``axis`` as it is (in the turned joint frame: URDF's own convention);
  a fixed joint is a fixed joint; joint limits and ``<dynamics>`` are not modelled (notes);
- the root link is free-floating (overlay ``base = "floating"``, the default) or welded to the
  absolute frame (``base = "fixed"``);
- prismatic, planar and floating joints, mimic joints, closed loops and links with several parents
  are rejected (a prismatic or mimic joint can be welded at zero with the overlay's ``lock``).

The overlay makes links flexible (beams or modal bodies) and joints Spong flexible joints with
rotors and friction; see ``Overlay``.
"""

from __future__ import annotations

import json
import logging
import math
import re
from pathlib import Path
from typing import Annotated, Literal, Union

import numpy as np
from pydantic import Field, ValidationError, field_validator, model_validator

from flexspace.errors import ModelError

from . import beam as beam_modes
from . import invariants as inv
from .build import _rpy, physical_body
from .schema import (MAX_ANGLE_DEG, MAX_MAGNITUDE, Axis, ModalBody, RobotName, check_beam_section, BeamBody, MODE_ONLY_KEYS, Friction, NonNegFloat, PositiveFloat, Rotor, Strict, Vec3,
                     check_gravity, check_inertia)

SUPPORTED_JOINTS = ("revolute", "continuous", "fixed")
_TOL = 1e-9  # relative: a child joint on a beam's axis, a beam mass equal to the link's


# ---------------------------------------------------------------------------- the overlay file
class BeamLink(Strict):
    """A URDF link made an Euler-Bernoulli beam (docs/urdf.md). The beam runs from ``start`` (link
    frame) along ``axis`` for ``length``; both default to the link's one child joint: the beam ends
    at it. ``EI`` sets ``EIy`` and ``EIz``, ``mass`` sets ``rhoA = mass / length``, ``modes`` sets
    ``modes_y`` and ``modes_z``. ``inertia``: ``"split"`` keeps the URDF link's total inertia (the
    beam carries its own mass, the rest stays a rigid body at the link frame), ``"replace"`` drops
    the URDF inertial (the beam is the whole link)."""

    type: Literal["beam"]
    start: Vec3 = [0.0, 0.0, 0.0]
    axis: Vec3 | None = None
    length: PositiveFloat | None = None
    y_axis: Vec3 | None = Field(None, description="the beam's y (deflection) direction in the link frame")
    EI: PositiveFloat | None = None
    EIy: PositiveFloat | None = None
    EIz: PositiveFloat | None = None
    rhoA: PositiveFloat | None = None
    mass: PositiveFloat | None = None
    rhoIy: NonNegFloat = 0.0
    rhoIz: NonNegFloat = 0.0
    modes: Annotated[int, Field(ge=0)] | None = None
    modes_y: Annotated[int, Field(ge=0)] | None = None
    modes_z: Annotated[int, Field(ge=0)] | None = None
    damping_ratio: NonNegFloat = 0.0
    basis: Literal["interface", "craig-bampton", "cantilever"] = "interface"
    geometric_stiffening: bool = True
    inertia: Literal["split", "replace"] = "split"

    @model_validator(mode="after")
    def _keys(self):
        if self.EI is not None and (self.EIy is not None or self.EIz is not None):
            raise ValueError("give 'EI' (both planes) or 'EIy' and 'EIz', not both")
        if self.EI is None and (self.EIy is None or self.EIz is None):
            raise ValueError("a beam needs its bending stiffness: 'EI' (N m^2, both planes) or 'EIy' and 'EIz'")
        if (self.rhoA is None) == (self.mass is None):
            raise ValueError("a beam needs its mass distribution: 'rhoA' (kg/m) or 'mass' (kg), one of them")
        if self.modes is not None and (self.modes_y is not None or self.modes_z is not None):
            raise ValueError("give 'modes' (both planes) or 'modes_y'/'modes_z', not both")
        if self.axis is not None and np.linalg.norm(self.axis) < 1e-12:
            raise ValueError("[axis] the beam axis has zero length")
        my, mz = self.plane_modes()
        try:  # the beam schema's own rules (mode counts, damping ratio), with a placeholder length
            BeamBody(name="beam", type="beam", length=self.length or 1.0, rhoA=1.0, EIy=1.0, EIz=1.0,
                     modes_y=my, modes_z=mz, **self.mode_keys())
        except ValidationError as err:
            raise ValueError(err.errors()[0]["msg"].removeprefix("Value error, ")) from None
        return self

    def mode_keys(self) -> dict:
        """The keys of schema.MODE_ONLY_KEYS the overlay gives (a beam without modes refuses them)."""
        return {k: getattr(self, k) for k in MODE_ONLY_KEYS if k in self.model_fields_set}

    def plane_modes(self) -> tuple[int, int]:
        if self.modes is not None:
            return self.modes, self.modes
        return (1 if self.modes_y is None else self.modes_y), (1 if self.modes_z is None else self.modes_z)


class ModalLink(Strict):
    """A URDF link made a modal body from FE data (``data``: an .npz relative to the overlay, in the
    link frame, with nodes at the child joints' origins). It replaces the URDF inertial."""

    type: Literal["modal"]
    data: str
    damping_ratio: Annotated[float, Field(ge=0.0, lt=1.0)] | None = None


LinkOverlay = Annotated[Union[BeamLink, ModalLink], Field(discriminator="type")]


class JointOverlay(Strict):
    """A URDF revolute joint made a Spong flexible joint (``stiffness``, ``damping`` and a ``rotor``),
    or given a rotor or friction (the robot file's tables)."""

    stiffness: PositiveFloat | None = Field(None, description="k, N m/rad: the joint becomes flexible (Spong)")
    damping: NonNegFloat = 0.0
    rotor: Rotor | None = None
    friction: Friction | None = None

    @model_validator(mode="after")
    def _says_something(self):
        if self.stiffness is None and self.damping == 0.0 and self.rotor is None and self.friction is None:
            raise ValueError("an overlay joint table without stiffness, rotor or friction changes nothing; "
                             "give one of them or leave the table out")
        return self


class Overlay(Strict):
    """Top level of an overlay file (TOML)."""

    name: RobotName | None = None
    description: str | None = None
    base: Literal["floating", "fixed"] = "floating"
    gravity: Vec3 = [0.0, 0.0, 0.0]
    lock: list[str] = Field([], description="joints welded at their zero position (e.g. prismatic fingers)")
    links: dict[str, LinkOverlay] = {}
    joints: dict[str, JointOverlay] = {}

    @field_validator("gravity")
    @classmethod
    def _gravity(cls, g):  # the robot file's rule, named by the overlay's key (it named the URDF file's)
        return check_gravity(g)


def read_overlay(overlay) -> tuple[Overlay, str, Path | None]:
    """(validated overlay, its name for messages, its directory) from a path, a dict or None."""
    from . import format_validation_error, read_toml

    if overlay is None:
        return Overlay(), "<no overlay>", None
    if isinstance(overlay, dict):
        data, source, base = overlay, "<overlay>", None
    elif not isinstance(overlay, (str, Path)) and not hasattr(overlay, "__fspath__"):
        raise ModelError(f"overlay: an overlay file path (str or Path), a dict or None, not {type(overlay).__name__}")
    else:
        if isinstance(overlay, str) and not overlay.strip():  # Path('') would be '.', the current directory
            raise ModelError(f"overlay: an empty path ({overlay!r}); give the overlay's TOML file, a dict, or None for "
                             "no overlay")
        path = Path(overlay)
        if path.suffix.lower() in (".urdf", ".xml") or (path.is_file() and path.read_bytes()[:64].lstrip().startswith(b"<")):
            raise ModelError(f"{path}: a URDF file, not an overlay: the overlay is the TOML file that makes a URDF "
                             f"robot's links flexible (docs/urdf.md); give the URDF as the robot")
        data, _ = read_toml(path)
        source, base = str(path), path.parent
    _refuse_other_file(data, source)
    try:
        return Overlay.model_validate(data), source, base
    except ValidationError as err:  # links.NAME.beam.EI -> links.NAME.EI (the tag of the union tried)
        text = re.sub(r"^(.*?: links\.[^:]+?)\.(?:beam|modal)(?=[.:])", r"\1", format_validation_error(source, err),
                      flags=re.M)
        raise ModelError(text) from None


def _refuse_other_file(data, source: str) -> None:
    """ModelError when an overlay's content is a file of another kind: a robot file ([[bodies]], [[joints]]:
    lists of tables, where an overlay has tables by name), a scenario or a sweep."""
    from . import file_kind

    kind = file_kind(data)
    if kind is None and isinstance(data, dict) and isinstance(data.get("joints"), list):
        kind = "robot"
    if kind == "robot":
        raise ModelError(f"{source}: a robot file (it has [[bodies]] or [[joints]]), not an overlay: an overlay makes a "
                         "URDF robot's links flexible with tables by name ([links.NAME], [joints.NAME]; docs/urdf.md); "
                         "load a robot file alone (load_robot('arm.toml'), flexspace check arm.toml)")
    if kind is not None:
        raise ModelError(f"{source}: a {kind} file, not an overlay (docs/urdf.md: [links.NAME], [joints.NAME], base, "
                         "lock)")


# ---------------------------------------------------------------------------- reading the URDF
def read_urdf(path):
    """The yourdfpy model of the URDF file (meshes are not loaded); ModelError naming the file."""
    path = Path(path)
    if not path.exists():
        raise ModelError(f"{path}: file not found")
    if path.is_dir():
        raise ModelError(f"{path}: is a directory, not a URDF file")
    try:
        import yourdfpy
    except ImportError as err:  # pragma: no cover - a dependency
        raise ModelError(f"{path}: reading URDF needs yourdfpy (pip install yourdfpy)") from err

    class _Errors(logging.Handler):
        def __init__(self):
            super().__init__(logging.ERROR)
            self.messages = []

        def emit(self, record):
            self.messages.append(record.getMessage())

    log = logging.getLogger("yourdfpy.urdf")
    catch, propagate = _Errors(), log.propagate
    log.addHandler(catch)
    log.propagate = False  # yourdfpy logs a syntax error and then parses in recovery mode: we refuse instead
    located = _urdf_problem(path)  # before yourdfpy, which drops extra numbers and fills missing ones
    if located:
        raise ModelError(f"{path}: {located}")
    try:
        with np.errstate(invalid="ignore", over="ignore"):  # a nan or inf in an origin: rejected below, by name
            model = yourdfpy.URDF.load(str(path), build_scene_graph=False, build_collision_scene_graph=False,
                                       load_meshes=False, load_collision_meshes=False)
    except Exception as err:  # a missing attribute (KeyError), a bad number (ValueError), a missing tag
        if catch.messages:
            raise ModelError(f"{path}: not valid XML: {catch.messages[0]}") from None
        what = f"missing attribute {err}" if isinstance(err, KeyError) else str(err).splitlines()[0] if str(err) else ""
        raise ModelError(f"{path}: not a readable URDF file ({type(err).__name__}: {what})") from None
    finally:
        log.removeHandler(catch)
        log.propagate = propagate
    if catch.messages:
        raise ModelError(f"{path}: not valid XML: {catch.messages[0]}")
    if model.robot is None or not model.robot.links:
        raise ModelError(f"{path}: the URDF has no <link>")
    return model


# URDF's numeric attributes and how many numbers each holds (the URDF XML specification)
_NUMBERS = {("origin", "xyz"): 3, ("origin", "rpy"): 3, ("axis", "xyz"): 3, ("mass", "value"): 1,
            **{("inertia", k): 1 for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")},
            **{("limit", k): 1 for k in ("lower", "upper", "effort", "velocity")},
            ("dynamics", "damping"): 1, ("dynamics", "friction"): 1, ("box", "size"): 3,
            ("cylinder", "radius"): 1, ("cylinder", "length"): 1, ("sphere", "radius"): 1, ("mesh", "scale"): 3,
            ("mimic", "multiplier"): 1, ("mimic", "offset"): 1, ("calibration", "rising"): 1,
            ("calibration", "falling"): 1, ("color", "rgba"): 4,
            **{("safety_controller", k): 1 for k in ("soft_lower_limit", "soft_upper_limit", "k_position",
                                                     "k_velocity")}}


_NUMBERS_OF: dict = {}  # tag -> [(attribute, count)]
for (_tag, _attr), _count in _NUMBERS.items():
    _NUMBERS_OF.setdefault(_tag, []).append((_attr, _count))


# the elements URDF allows once in their parent (yourdfpy reads one of two without a word)
_ONCE = {"link": ("inertial",), "inertial": ("origin", "mass", "inertia"),
         "joint": ("origin", "axis", "parent", "child", "limit", "dynamics", "mimic", "calibration", "safety_controller")}
_XACRO = ("http://www.ros.org/wiki/xacro", "http://ros.org/wiki/xacro", "http://wiki.ros.org/xacro")


def _tag(el) -> str:
    """An element's tag without its namespace ('{ns}robot' -> 'robot')."""
    return el.tag.rsplit("}", 1)[-1] if isinstance(el.tag, str) else ""


def _urdf_problem(path) -> str:
    """Where the URDF holds an attribute that is not the numbers it must be ("link 'l1' <inertial>
    <mass value='abc'>: ..."), a <mass> without its value or a joint without its parent or child link,
    an element given twice that URDF has once, an unexpanded xacro element or expression, or a root element
    other than <robot>; or '' (then yourdfpy's own message, which names no element)."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError):
        return ""

    def check(el, where):
        tag = _tag(el)
        if isinstance(el.tag, str) and el.tag.startswith("{") and el.tag[1:].split("}")[0] in _XACRO:
            return (f"{' '.join(where + [f'<xacro:{tag}>'])}: a xacro element: this is a xacro source, not a URDF "
                    f"(its macros, includes and properties are not expanded here); expand it first (xacro "
                    f"{Path(path).name} > robot.urdf)")
        expr = next(((a, v) for a, v in el.attrib.items() if "${" in v or "$(" in v), None)
        if expr is not None:
            return (f"{' '.join(where + [f'<{tag} {expr[0]}={expr[1]!r}>'])}: a xacro expression: this is a xacro "
                    f"source, not a URDF; expand it first (xacro {Path(path).name} > robot.urdf)")
        for once in _ONCE.get(tag, ()):
            n = sum(1 for c in el if _tag(c) == once)
            if n > 1:
                return (f"{' '.join(where)}: <{once}> is "
                        f"given {n} times; URDF has one (one of them would be read, the others dropped without a word)")
        if tag == "mass" and el.get("value") is None:
            return f"{' '.join(where + ['<mass>'])}: the attribute 'value' is missing (the link's mass, kg)"
        if tag == "inertia":  # yourdfpy reads a missing moment as 1 kg m^2: a value nobody wrote
            missing = [a for a in ("ixx", "iyy", "izz") if el.get(a) is None]
            if missing:
                return (f"{' '.join(where + ['<inertia>'])}: the attribute '{missing[0]}' is missing (URDF requires "
                        "ixx, iyy, izz, ixy, ixz and iyz, kg m^2)")

        for attr, count in _NUMBERS_OF.get(tag, ()):
            text = el.get(attr)
            if text is None:
                continue
            parts = text.split()
            try:
                values = [float(x) for x in parts]
            except ValueError:
                return f"{' '.join(where + [f'<{tag} {attr}={text!r}>'])}: not a number"
            bad = [x for x in values if not math.isfinite(x)]
            if bad:  # also in elements flexspace does not model
                return f"{' '.join(where + [f'<{tag}>'])}: non-finite number ({bad[0]}) in {attr}={text!r}"
            if len(parts) != count and not (tag == "mesh" and len(parts) == 1):
                return f"{' '.join(where + [f'<{tag} {attr}={text!r}>'])}: needs {count} numbers, got {len(parts)}"
            if (tag, attr) == ("origin", "rpy"):  # the robot file's limit on angles: ten turns
                big = next((x for x in values if abs(x) > math.radians(MAX_ANGLE_DEG)), None)
                if big is not None:
                    return (f"{' '.join(where + [f'<{tag} {attr}={text!r}>'])}: {big:g} rad is beyond ten turns "
                            f"({math.radians(MAX_ANGLE_DEG):.4g} rad = {MAX_ANGLE_DEG:g} deg, the limit of angles in "
                            "robot files): URDF angles are in radians (a typo, or degrees?)")
        return ""

    if _tag(root) != "robot":
        return (f"the root element is <{_tag(root)}>, not <robot>: not a URDF file"
                + (" (an SDF file? flexspace reads URDF)" if _tag(root) in ("sdf", "model", "world") else ""))
    if not (root.get("name") or "").strip():
        return "<robot>: the attribute 'name' is missing (URDF requires <robot name='...'>)"
    for el in root:
        if _tag(el) in ("link", "joint") and el.get("name") is None:
            return f"a <{_tag(el)}> without its 'name' attribute (URDF requires one on every link and joint)"
    for j in root.findall("joint"):  # the tree's joints (not a <transmission>'s, which name one)
        for need in ("parent", "child"):
            sub = j.find(need)
            if sub is None or sub.get("link") is None:
                return f"joint '{j.get('name')}': <{need} link='...'/> is missing"
    stack = [(root, [])]  # in document order, without recursion: elements nested thousands deep went beyond
    while stack:           # Python's recursion limit (RecursionError, exit 1)
        el, where = stack.pop()
        if _tag(el) in ("link", "joint") and el.get("name") is not None:
            where = [f"{_tag(el)} '{el.get('name')}'"]
        found = check(el, where)
        if found:
            return found
        stack.extend((c, where + ([f"<{_tag(c)}>"] if _tag(c) not in ("link", "joint") and len(c) else []))
                     for c in reversed(list(el)))
    return ""


def _finite(values, where: str):
    a = np.asarray(values, float)
    if not np.all(np.isfinite(a)):
        raise ModelError(f"{where}: non-finite number ({a[~np.isfinite(a)][0]}); every value must be finite")
    if np.any(np.abs(a) > MAX_MAGNITUDE):
        raise ModelError(f"{where}: {np.abs(a).max():g} is beyond the magnitude flexspace computes reliably "
                         f"({MAX_MAGNITUDE:g}, SI units)")
    return a


def rpy_deg(R) -> list[float]:
    """[roll, pitch, yaw] in degrees of R = Rz(yaw) Ry(pitch) Rx(roll) (the inverse of build._rpy).
    Roll is taken from Rz(yaw)^T Ry(pitch)^T R, so that the three reproduce R to round-off also at and
    near pitch = +-90 deg, where roll and yaw alone are not defined."""
    R = np.asarray(R, float)
    cp = math.hypot(R[0, 0], R[1, 0])
    pitch = math.atan2(-R[2, 0], cp)
    yaw = math.atan2(R[1, 0], R[0, 0])  # near pitch +-90 deg noisy, but roll below makes up for it
    M = _rpy([0.0, math.degrees(pitch), math.degrees(yaw)]).T @ R  # = Rx(roll)
    roll = math.atan2(M[2, 1] - M[1, 2], M[1, 1] + M[2, 2])
    return [math.degrees(roll), math.degrees(pitch), math.degrees(yaw)]


def _origin(T, where):
    """(R, xyz) of a URDF origin (4x4, None = identity)."""
    if T is None:
        return np.eye(3), np.zeros(3)
    T = _finite(T, f"{where} <origin>")
    return T[:3, :3].copy(), T[:3, 3].copy()


def _vec(x) -> list[float]:
    return [float(v) + 0.0 for v in x]  # + 0.0: no -0.0 in the file


def _is_zero(x) -> bool:
    return not np.any(np.asarray(x, float))


# ---------------------------------------------------------------------------- the conversion
def _mass_properties(link, src, notes):
    """(mass, com, inertia about the com in the link frame) of a URDF link, or None if massless."""
    where = f"{src}: link '{link.name}' <inertial>"
    it = link.inertial
    if it is None or it.mass is None:
        return None
    m = float(_finite(it.mass, f"{where} <mass>"))
    R, c = _origin(it.origin, where)
    I = np.zeros((3, 3)) if it.inertia is None else _finite(it.inertia, f"{where} <inertia>")
    if m < 0.0:
        raise ModelError(f"{where} <mass>: mass {m} is negative")
    if m == 0.0:
        if np.any(I):
            notes.append(f"link '{link.name}': mass 0 with a non-zero inertia: taken as massless")
        return None
    Il = R @ I @ R.T
    Il = 0.5 * (Il + Il.T)
    try:
        check_inertia(Il)
    except ValueError as err:
        raise ModelError(f"{where} <inertia>: {err}") from None
    return m, c, Il


def _beam_frame(axis, y_hint, where):
    x = np.asarray(axis, float) / np.linalg.norm(axis)
    if y_hint is None:
        e = np.eye(3)[int(np.argmin(np.abs(x)))]  # the link axis most perpendicular to the beam: the beam's z
        z = e - (e @ x) * x
        z /= np.linalg.norm(z)
        y = np.cross(z, x)
    else:
        y = np.asarray(y_hint, float)
        y = y - (y @ x) * x
        if np.linalg.norm(y) < 1e-9 * max(1.0, np.linalg.norm(y_hint)):
            raise ModelError(f"{where}.y_axis: {list(y_hint)} is parallel to the beam axis {_vec(x)}")
        y /= np.linalg.norm(y)
        z = np.cross(x, y)
    return np.column_stack([x, y, z])


def _split_inertia(name, props, beam, R_b, start, ov_where, notes):
    """The URDF link's inertial less the undeformed beam's: (mass, com, inertia about com) in the
    link frame, or None when the beam carries all the mass."""
    L, rhoA = beam["length"], beam["rhoA"]
    m_n, pos, J, Phi, Psi, *_ = beam_modes.beam_nodes(L, rhoA, 1.0, 1.0, beam["rhoIy"], beam["rhoIz"], 0, 0)
    b = inv.from_nodes(m_n, pos, J, Phi, Psi)  # the beam as flexspace integrates it, rigid part
    mb = b.mass
    cb_b = b.S0 / mb
    Icb = R_b @ (b.I0 - mb * (cb_b @ cb_b * np.eye(3) - np.outer(cb_b, cb_b))) @ R_b.T
    cb = start + R_b @ cb_b
    m, c, I = props if props is not None else (0.0, np.zeros(3), np.zeros((3, 3)))
    mr = m - mb
    if abs(mr) <= _TOL * max(m, mb):
        notes.append(f"link '{name}': the beam carries all of the URDF link's {m:.6g} kg")
        return None
    if mr < 0.0:
        raise ModelError(f"{ov_where}.{'rhoA' if 'rhoA' in beam['_given'] else 'mass'}: the beam's mass "
                         f"{mb:.6g} kg exceeds the URDF link's {m:.6g} kg (inertia = 'split' keeps the link's total): "
                         "give a lighter beam, or inertia = 'replace' to drop the URDF inertial")
    cr = (m * c - mb * cb) / mr

    def shifted(mass, com, Ic):  # inertia about cr
        d = com - cr
        return Ic + mass * (d @ d * np.eye(3) - np.outer(d, d))

    Ir = shifted(m, c, I) - shifted(mb, cb, Icb)
    Ir = 0.5 * (Ir + Ir.T)
    try:
        check_inertia(Ir)
    except ValueError as err:
        raise ModelError(f"{ov_where}: the URDF link's inertia less the beam's is not a rigid body ({err}): "
                         "change the beam's rhoA/rhoIy/rhoIz, or inertia = 'replace' to drop the URDF inertial") from None
    notes.append(f"link '{name}': the beam carries {mb:.6g} kg of the URDF link's {m:.6g} kg; the remaining "
                 f"{mr:.6g} kg stay a rigid body at the link frame")
    return mr, cr, Ir


def _rigid(name, props) -> dict:
    m, c, I = props
    return {"name": name, "type": "rigid", "mass": float(m), "com": _vec(c),
            "inertia": _vec([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])}


def urdf_robot_dict(urdf, overlay=None) -> tuple[dict, list[str]]:
    """The flexspace robot file content (a dict) of the URDF file ``urdf`` with the ``overlay`` (a
    path, a dict or None), and the notes on what was changed or not imported."""
    src = str(urdf)
    ov, osrc, odir = read_overlay(overlay)
    model = read_urdf(urdf)
    robot = model.robot
    notes: list[str] = []

    links = {}
    for link in robot.links:
        if link.name in links:
            raise ModelError(f"{src}: link '{link.name}' is defined twice")
        links[link.name] = link
    joints = {}
    parent_joint = {}
    for j in robot.joints:
        if j.name in joints:
            raise ModelError(f"{src}: joint '{j.name}' is defined twice")
        joints[j.name] = j
        for role, ln in (("parent", j.parent), ("child", j.child)):
            if ln not in links:
                raise ModelError(f"{src}: joint '{j.name}' <{role} link='{ln}'>: no link of that name")
        if j.child in parent_joint:
            raise ModelError(f"{src}: joint '{j.name}': link '{j.child}' already has the parent joint "
                             f"'{parent_joint[j.child]}'; several parents (a closed loop) are not supported: "
                             "flexspace models trees")
        parent_joint[j.child] = j.name

    twice = sorted({n for n in ov.lock if ov.lock.count(n) > 1})
    if twice:
        raise ModelError(f"{osrc}: lock: joint '{twice[0]}' is listed twice; list each joint once")
    for key, names, table in (("lock", ov.lock, joints), ("joints", ov.joints, joints), ("links", ov.links, links)):
        for n in names:
            if n not in table:
                what = "link" if key == "links" else "joint"
                raise ModelError(f"{osrc}: {key}{'' if key == 'lock' else '.' + n}: {src} has no {what} '{n}'")

    # joint types, numbers
    for j in robot.joints:
        where = f"{src}: joint '{j.name}'"
        locked = j.name in ov.lock
        if not locked:
            if j.type in ("prismatic", "planar", "floating"):
                raise ModelError(f"{where} ({j.type}): {j.type} joints are not supported (flexspace has revolute "
                                 "joints; weld it at zero with lock = ['" + j.name + "'] in an overlay)")
            if j.type not in SUPPORTED_JOINTS:
                raise ModelError(f"{where}: unknown joint type {j.type!r} (URDF has revolute, continuous, prismatic, "
                                 "fixed, floating, planar)")
            if j.mimic is not None:
                raise ModelError(f"{where} <mimic joint='{j.mimic.joint}'>: mimic joints are not supported (a "
                                 "coordinate tied to another); weld it with lock in an overlay")
        _origin(j.origin, where)
        if j.type in ("revolute", "continuous") and not locked:
            ax = _finite(j.axis, f"{where} <axis>")
            if np.linalg.norm(ax) < 1e-12:
                raise ModelError(f"{where} <axis>: the axis has zero length")
        if j.name in ov.joints and (locked or j.type == "fixed"):
            raise ModelError(f"{osrc}: joints.{j.name}: joint '{j.name}' is {'locked' if locked else 'fixed'}: "
                             "only revolute joints take a stiffness, rotor or friction")
    if ov.lock:
        notes.append(f"joints welded at zero (lock): {', '.join(ov.lock)}")

    roots = [n for n in links if n not in parent_joint]
    if len(roots) != 1:
        raise ModelError(f"{src}: {'no root link (the joints form a closed loop)' if not roots else 'several root links: ' + ', '.join(roots)}"
                         "; a URDF robot is one tree")
    root = roots[0]
    children: dict[str, list] = {n: [] for n in links}
    for j in robot.joints:
        children[j.parent].append(j)
    seen, stack = set(), [root]
    while stack:
        n = stack.pop()
        if n not in seen:
            seen.add(n)
            stack += [j.child for j in children[n]]
    if len(seen) != len(links):
        loose = [n for n in links if n not in seen]
        raise ModelError(f"{src}: links {', '.join(loose)} are not connected to the root '{root}' (a closed loop)")

    props = {n: _mass_properties(links[n], src, notes) for n in links}

    # massless leaf links (tool frames) carry nothing: dropped, outermost first
    kept = {n: [j for j in children[n]] for n in links}
    dropped = []
    changed = True
    while changed:
        changed = False
        for n in list(kept):
            if n != root and props[n] is None and not kept[n] and n not in ov.links:
                j = joints[parent_joint[n]]
                kept[j.parent] = [c for c in kept[j.parent] if c.name != j.name]
                del kept[n]
                dropped.append((n, j))
                changed = True
    for n, j in dropped:
        R, t = _origin(j.origin, "")
        moving = "" if j.type == "fixed" or j.name in ov.lock else f", and its {j.type} joint moves no mass"
        notes.append(f"link '{n}' dropped: massless with nothing outboard (a frame; joint '{j.name}' at {_vec(t)}, "
                     f"rpy {_vec(np.radians(rpy_deg(R)))} rad on '{j.parent}'{moving})")
        if j.name in ov.joints:
            raise ModelError(f"{osrc}: joints.{j.name}: joint '{j.name}' only moves the massless link '{n}', "
                             "which is dropped")
    if not any(props[n] is not None or n in ov.links for n in kept):
        raise ModelError(f"{src}: no link has mass (an <inertial> with mass > 0)")

    limits = [j.name for j in robot.joints if j.child in kept and j.type != "fixed" and j.name not in ov.lock
              and j.limit is not None]
    if limits:
        notes.append(f"joint limits (<limit>) of {len(limits)} joints not modelled: flexspace has no joint stops "
                     "or effort/velocity limits")
    dyn = [j.name for j in robot.joints if j.child in kept and j.name not in ov.lock and j.dynamics is not None
           and any(v for v in (j.dynamics.damping, j.dynamics.friction) if v)]
    if dyn:
        notes.append(f"<dynamics> damping/friction of {', '.join(dyn)} not imported: give friction tables "
                     "(viscous, mu) in an overlay [joints.NAME.friction]")

    # ---- bodies and joints, parents first (depth first, the URDF's joint order)
    bodies, jout = [], []
    frames = {}  # link -> (flexspace body that carries the link's children, R_b, start, beam length or None)
    used_joint_names = set(joints)

    def body_of(name):
        link_ov = ov.links.get(name)
        where = f"{osrc}: links.{name}"
        if link_ov is None:
            bodies.append({"name": name, "type": "massless"} if props[name] is None else _rigid(name, props[name]))
            frames[name] = (name, np.eye(3), np.zeros(3), None)
            return
        if isinstance(link_ov, ModalLink):
            path = Path(link_ov.data)
            if not path.is_absolute() and odir is not None:
                path = odir / path
            if not path.is_file():  # named here, by the overlay's key, not by the generated robot's bodies[k]
                raise ModelError(f"{where}.data: file '{path}' not found" + (" (it is a directory)" if path.is_dir() else ""))
            b = {"name": name, "type": "modal", "data": str(path.resolve())}
            if link_ov.damping_ratio is not None:
                b["damping_ratio"] = link_ov.damping_ratio
            try:  # the data file's problems named by the overlay's key, not by the generated robot's bodies[k]
                physical_body(ModalBody(**b), "\0", 0, None)
            except ModelError as err:
                raise ModelError(str(err).replace(f"\0: bodies[0] ('{name}')", where)) from None
            bodies.append(b)
            frames[name] = (name, np.eye(3), np.zeros(3), None)
            m = props[name][0] if props[name] is not None else 0.0
            notes.append(f"link '{name}': the modal body from '{link_ov.data}' replaces the URDF inertial ({m:.6g} kg)")
            return
        # a beam
        start = np.asarray(link_ov.start, float)
        kids = kept[name]
        axis, length = link_ov.axis, link_ov.length
        if axis is None or length is None:
            if len(kids) != 1:
                raise ModelError(f"{where}: link '{name}' has {len(kids)} child joints: give the beam's 'axis' and "
                                 "'length' (they default to the one child joint's origin)")
            end = _origin(kids[0].origin, "")[1] - start
            if axis is None:
                if np.linalg.norm(end) < 1e-9:
                    raise ModelError(f"{where}: the child joint '{kids[0].name}' is at the beam's start: give the "
                                     "beam's 'axis' and 'length'")
                axis = end
            if length is None:
                length = float(end @ (np.asarray(axis, float) / np.linalg.norm(axis)))
                if length <= 1e-9:
                    raise ModelError(f"{where}: the child joint '{kids[0].name}' is not ahead of the beam's start "
                                     f"along axis {_vec(axis)}: give the beam's 'length'")
        R_b = _beam_frame(axis, link_ov.y_axis, where)
        for j in kids:
            on_beam(j, R_b, start, float(length))
        my, mz = link_ov.plane_modes()
        EIy = link_ov.EI if link_ov.EI is not None else link_ov.EIy
        EIz = link_ov.EI if link_ov.EI is not None else link_ov.EIz
        rhoA = link_ov.rhoA if link_ov.rhoA is not None else link_ov.mass / length
        try:  # the rules of the beam body that need the length, named by the overlay's key
            check_beam_section(float(length), float(rhoA), link_ov.rhoIy, link_ov.rhoIz, float(EIy), float(EIz), my, mz,
                               ei_key="EI" if link_ov.EI is not None else None)
        except ValueError as err:
            key, _, rule = str(err).removeprefix("[").partition("] ")
            raise ModelError(f"{where}.{key}: {rule}") from None
        beam = {"name": f"{name}.beam", "type": "beam", "length": float(length), "rhoA": float(rhoA),
                "EIy": float(EIy), "EIz": float(EIz), "rhoIy": link_ov.rhoIy, "rhoIz": link_ov.rhoIz,
                "modes_y": my, "modes_z": mz, **link_ov.mode_keys()}
        if link_ov.inertia == "split":
            rest = _split_inertia(name, props[name], dict(beam, _given=link_ov.model_fields_set), R_b, start,
                                  where, notes)
        else:
            rest = None
            if props[name] is not None:
                notes.append(f"link '{name}': the beam ({rhoA * length:.6g} kg) replaces the URDF inertial "
                             f"({props[name][0]:.6g} kg; inertia = 'replace')")
        bodies.append({"name": name, "type": "massless"} if rest is None else _rigid(name, rest))
        bodies.append(beam)
        weld = f"{name}.beam_root"
        used_joint_names.add(weld)
        jw = {"name": weld, "type": "fixed", "parent": name, "child": beam["name"]}
        if not _is_zero(start):
            jw["at"] = _vec(start)
        if not np.allclose(R_b, np.eye(3), rtol=0.0, atol=1e-15):
            jw["rotation_deg"] = _vec(rpy_deg(R_b))
        jout.append(jw)
        frames[name] = (beam["name"], R_b, start, float(length))

    def on_beam(j, R_b, start, length) -> float:
        """x (m) on the beam of link ``j.parent`` of child joint ``j``; ModelError if it is off the axis."""
        t = _origin(j.origin, "")[1]
        x = R_b.T @ (t - start)
        tol = _TOL * max(1.0, length)
        if abs(x[1]) > tol or abs(x[2]) > tol or x[0] < -tol or x[0] > length + tol:
            raise ModelError(f"{osrc}: links.{j.parent}: the child joint '{j.name}' is at {_vec(t)} in the link "
                             f"frame, not on the beam (start {_vec(start)}, axis {_vec(R_b[:, 0])}, length "
                             f"{length:g}): flexspace attaches children on a beam's axis; set 'axis'/'length'")
        return min(max(float(x[0]), 0.0), length)

    def joint_of(j):
        where = f"{src}: joint '{j.name}'"
        R, t = _origin(j.origin, where)
        body, R_b, start, length = frames[j.parent]
        d = {"name": j.name, "type": "fixed" if (j.type == "fixed" or j.name in ov.lock) else "revolute",
             "parent": body, "child": j.child}
        if length is not None:  # on a beam: a point of its axis, the frame re-expressed in the beam's
            x = on_beam(j, R_b, start, length)
            R = R_b.T @ R
            d["at"] = "tip" if abs(x - length) <= _TOL * max(1.0, length) else [x, 0.0, 0.0]
        elif not _is_zero(t):
            d["at"] = _vec(t)
        if not np.allclose(R, np.eye(3), rtol=0.0, atol=1e-15):
            d["rotation_deg"] = _vec(rpy_deg(R))
        if d["type"] == "revolute":
            d["axis"] = _vec(np.asarray(j.axis, float))
            jo = ov.joints.get(j.name)
            if jo is not None:
                if jo.stiffness is not None:
                    d.update(flexible=True, stiffness=jo.stiffness)
                if "damping" in jo.model_fields_set:
                    d["damping"] = jo.damping
                if jo.rotor is not None:
                    d["rotor"] = jo.rotor.model_dump()
                if jo.friction is not None:
                    d["friction"] = jo.friction.model_dump(exclude_unset=True)
                try:  # the joint rules of the robot schema (a flexible joint needs a rotor, ...)
                    Axis.model_validate({k: v for k, v in d.items() if k in Axis.model_fields})
                except ValidationError as err:
                    msg = err.errors()[0]["msg"].removeprefix("Value error, ")
                    raise ModelError(f"{osrc}: joints.{j.name}: {msg}") from None
        return d

    root_joint = "root_joint"
    while root_joint in used_joint_names:
        root_joint += "_"
    used_joint_names.add(root_joint)

    jout.append({"name": root_joint, "type": "free" if ov.base == "floating" else "fixed", "child": root})
    stack = [(None, root)]  # depth first, the URDF's joint order, without recursion (a chain of a thousand links
    while stack:            # went beyond Python's recursion limit)
        j, name = stack.pop()
        if j is not None:
            jout.append(joint_of(j))
        body_of(name)
        stack.extend((c, c.child) for c in kept[name][::-1])
    # the beams' welds sit right after their link's joint (parents first): visit appended them in order
    moving = [j for j in jout if j["type"] != "fixed"]
    modes = [b for b in bodies if b["type"] == "modal" or (b["type"] == "beam" and b["modes_y"] + b["modes_z"] > 0)]
    if not moving and not modes:  # named by the overlay keys that weld it all, not by the generated robot's joints
        why = ["base = 'fixed'"] + ([f"lock = {list(ov.lock)}"] if ov.lock else [])
        raise ModelError(f"{osrc}: {' with '.join(why)}: every joint of {Path(src).name} is welded (fixed"
                         f"{' or locked' if ov.lock else ''}) and no link has modes: the robot could not move; lock "
                         "fewer joints, give base = 'floating', or make a link flexible")
    name = ov.name or robot.name or Path(src).stem
    desc = ov.description if ov.description is not None else (
        f"imported from {Path(src).name}" + (f" with the overlay {Path(osrc).name}" if overlay is not None else ""))
    d = {"name": name, "description": desc, "gravity": _vec(ov.gravity), "bodies": bodies, "joints": jout}
    return d, notes


def load_urdf_description(urdf, overlay=None):
    """Read, validate and build the URDF robot (with the overlay): a model.Description with ``notes``."""
    from . import description_from_dict

    d, notes = urdf_robot_dict(urdf, overlay)
    try:
        desc = description_from_dict(d, str(urdf), None)
    except ModelError as err:  # a beam of the overlay whose modal data overflows: named by the overlay's key
        beams = {b["name"]: b["name"].removesuffix(".beam") for b in d["bodies"] if b["type"] == "beam"}
        m = re.match(rf"^{re.escape(str(urdf))}: bodies\[\d+\] \('(.*?)'\)(\.\w+)?: (.*)$", str(err), re.S)
        if m is None or m.group(1) not in beams:
            raise
        raise ModelError(f"{read_overlay(overlay)[1]}: links.{beams[m.group(1)]}{m.group(2) or ''}: {m.group(3)}") from None
    desc.notes = notes
    return desc


# ---------------------------------------------------------------------------- TOML output
_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE.match(k) else json.dumps(k, ensure_ascii=False)


def _value(v) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        x = float(v)
        if not math.isfinite(x):
            raise ValueError(f"{x} has no TOML form here")
        return repr(x)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"no TOML form for {type(v).__name__}")


def to_toml(d: dict, header=()) -> str:
    """A robot file's content (dict) as TOML text: the scalars, then ``[[bodies]]`` and ``[[joints]]``
    (sub-tables inline). ``header``: comment lines at the top."""
    lines = [f"# {h}".rstrip() for h in header]
    tables = {k: v for k, v in d.items() if isinstance(v, list) and v and all(isinstance(x, dict) for x in v)}
    for k, v in d.items():
        if k not in tables:
            lines.append(f"{_key(k)} = {_value(v)}")
    for k, items in tables.items():
        for item in items:
            lines += ["", f"[[{_key(k)}]]"]
            lines += [f"{_key(kk)} = {_value(vv)}" for kk, vv in item.items()]
    return "\n".join(lines) + "\n"


__all__ = ["Overlay", "BeamLink", "ModalLink", "JointOverlay", "read_overlay", "read_urdf", "urdf_robot_dict",
           "load_urdf_description", "to_toml", "rpy_deg"]
