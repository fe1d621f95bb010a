"""Robot description schema (TOML), validated at load. Documented key by key in
docs/model-format.md. Units are SI; angles in radians unless a key ends in ``_deg``."""

from __future__ import annotations

import math
import types
import unicodedata
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator, model_validator

from flexspace.errors import ModelError

Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
PositiveFloat = Annotated[float, Field(gt=0.0)]
NonNegFloat = Annotated[float, Field(ge=0.0)]
_NOT_IN_NAMES = set("*=,:")


def _name(value: str) -> str:
    """Body, joint, axis and cross names become coordinate labels (``joint2.motor``), override keys
    (``joints.joint2.stiffness``, ``bodies.*.EIy``), CLI items (``--at joint2=30``) and output names
    (``point:BODY:AT``): no ``*`` ``=`` ``,`` ``:``, spaces or control characters. (A ``.`` is allowed:
    the URDF import names a link's beam ``LINK.beam``; labels that collide are refused by name when the
    tree is built.)"""
    bad = sorted({c for c in value if c in _NOT_IN_NAMES or c.isspace() or not c.isprintable()})
    if bad:
        raise ValueError(f"name {value!r}: {' '.join(repr(c) for c in bad)} cannot be in a name (names become "
                         "labels such as joint2.motor, keys such as bodies.*.EIy and items such as --at joint2=30); "
                         "use letters, digits, '_', '-' or '.'")
    refuse_look_alike(value, "name")
    return value


def refuse_look_alike(value: str, what: str) -> None:
    """ValueError for a name that looks like another (issue 17, probe 6): not in Unicode's composed form NFC
    ('cafe' + U+0301 looks like 'café' and is another name: `--at café=30` typed on a keyboard names no joint),
    or beginning with a combining mark (which shows on the character before it, or on nothing)."""
    if value and unicodedata.category(value[0]).startswith("M"):
        raise ValueError(f"{what} {value!r} begins with the combining mark U+{ord(value[0]):04X} "
                         f"({unicodedata.name(value[0], 'unnamed')}), which is drawn on nothing; begin with a letter "
                         "or digit")
    composed = unicodedata.normalize("NFC", value)
    if composed != value:
        raise ValueError(f"{what} {value!r} is not in Unicode's composed form (NFC; it would look like {composed!r} "
                         "and be another name); write it composed")


Name = Annotated[str, Field(min_length=1), AfterValidator(_name)]  # they become coordinate labels


def control_character(text: str) -> str | None:
    """The first control character (newline, tab, CR, NUL, ...) in ``text``, or None: no name or value
    flexspace reads has one (a line end pasted with a name would split a one-line message in two)."""
    return next((c for c in text if unicodedata.category(c) == "Cc"), None)


def _path_text(value: str) -> str:
    """A file name in a file (``robot``, ``overlay``, a ``table``, a sweep's ``scenario``) has no control character:
    ``"arm.toml\n"`` split its one-line message in two, and a NUL was printed as nothing."""
    bad = control_character(value)
    if bad is not None:
        raise ValueError(f"{value!r} holds the control character {bad!r}; no file name flexspace reads has one")
    return value


PathText = Annotated[str, AfterValidator(_path_text)]  # a file name written in a file


MAX_LENGTH = 1e5  # m (100 km): a robot's positions and lengths beyond it are a unit error (mm for m), not a robot
MAX_GRAVITY = 1e3  # m/s^2 (100 g): beyond it gravity is in other units (mm/s^2, or g's in cm/s^2), not a robot's
MAX_FRICTION_COEFFICIENT = 10.0  # dry friction coefficients are below about 2 (clean metals in vacuum); 10 is a typo
MAX_ANGLE_DEG = 3600.0  # ten turns: a larger angle in a file is a typo (and loses sin/cos precision), not a pose
MAX_MAGNITUDE = 1e15  # SI: beyond it products and squares of the dynamics leave double precision's safe range


def huge_integer(x) -> str | None:
    """``'a number of N digits'`` when ``x`` is an integer (Python or NumPy, not a boolean) beyond what a
    float holds (``10**400``: a float conversion raises OverflowError), else None."""
    if isinstance(x, (int, np.integer)) and not isinstance(x, (bool, np.bool_)):
        try:
            float(x)
        except OverflowError:
            return f"a number of {len(str(abs(int(x))))} digits"
    return None


def _shown(x) -> str:
    return " ".join(str(x)[:60].split())


def as_raw_array(x, expected: str, name: str, ragged: bool = True):
    """``np.asarray(x)``, or None when NumPy cannot make an array of it (TypeError, ValueError: the caller's
    float conversion names it); ModelError naming ``name`` for a ragged list (rows of different lengths, which
    NumPy reports as an "inhomogeneous shape"; with ``ragged``) and for an object whose own conversion raises (an ``__array__``
    that raises, as a tensor on a GPU does: its error, not the argument, was all the message said)."""
    try:
        return np.asarray(x)
    except (TypeError, ValueError, OverflowError) as err:
        if ragged and isinstance(x, (list, tuple)) and ("inhomogeneous" in str(err) or "sequence" in str(err)):
            raise ModelError(f"{name}: expected {expected}, got a ragged list (rows of different lengths: "
                             f"{_shown(x)})") from None
        return None
    except Exception as err:  # noqa: BLE001 - the argument's own conversion: named, with what it said
        raise ModelError(f"{name}: expected {expected}; converting the {type(x).__name__} to an array raised "
                         f"{type(err).__name__}: {' '.join(str(err).split())[:120]} (give a NumPy array or a list "
                         "of numbers)") from None


def refuse_huge(x, name: str) -> None:
    """ModelError naming ``name`` (and the index) when ``x``, or an item of a list or object array ``x``,
    is an integer beyond what a float holds: the one check before every float conversion of an
    argument, so ``10**400`` is the magnitude rule's one line, never an OverflowError."""
    items = [((), x)]
    if isinstance(x, (list, tuple, np.ndarray)):
        raw = as_raw_array(x, "numbers", name, ragged=False)  # (a ragged list: the caller's words name it)
        if raw is None:
            return
        if raw.dtype.kind != "O":  # (an integer beyond int64 makes the array one of objects)
            return
        items = ((k, raw[k]) for k in np.ndindex(raw.shape))
    for k, e in items:
        shown = huge_integer(e)
        if shown is not None:
            where = f"[{', '.join(str(i) for i in k)}]" if k else ""
            raise ModelError(f"{name}{where}: {shown} is beyond {MAX_MAGNITUDE:g} in magnitude (SI units)")


def refuse_masked(x, expected: str, name: str) -> None:
    """ModelError when ``x`` is a NumPy masked array with masked entries: a float conversion would use the
    values under the mask."""
    if isinstance(x, np.ma.MaskedArray) and np.ma.count_masked(x):
        raise ModelError(f"{name}: expected {expected}, got a masked array with {np.ma.count_masked(x)} masked "
                         "entries (a float conversion would use the values under the mask); fill them "
                         "(x.filled(value)) or give a plain array")


def _mixed_booleans(x) -> bool:
    """True when ``x`` is a list or tuple (nested, or of arrays) holding a boolean among numbers: NumPy
    makes ``[True, 0.5]`` the floats ``[1.0, 0.5]``, so a check of the array's kind alone never sees it."""
    if not isinstance(x, (list, tuple)):
        return False
    stack, booleans, others = [x], False, False  # (all booleans: the checks' own words, "got booleans")
    while stack:
        for e in stack.pop():
            if isinstance(e, (bool, np.bool_)) or (isinstance(e, np.ndarray) and e.dtype.kind == "b"):
                booleans = True
            elif isinstance(e, (list, tuple)):
                stack.append(e)
            else:
                others = True
            if booleans and others:
                return True
    return False


def refuse_mixed_booleans(x, expected: str, name: str) -> None:
    """ModelError when a list or tuple ``x`` holds a boolean (Python's or NumPy's) among its numbers
    (``[True, 0, 0]``: a float conversion reads it as 1.0, as it would not read TOML's ``true``)."""
    if _mixed_booleans(x):
        raise ModelError(f"{name}: expected {expected}, got booleans among the numbers "
                         f"({' '.join(str(x)[:60].split())}); a boolean is no number")


def refuse_masked_or_huge(x, expected: str, name: str) -> None:
    """:func:`refuse_masked` and :func:`refuse_huge`, for the checks that name text, booleans and the
    other non-numbers in words of their own; and :func:`refuse_mixed_booleans` (a list that holds a
    boolean among numbers is an array of numbers to NumPy)."""
    refuse_masked(x, expected, name)
    refuse_mixed_booleans(x, expected, name)
    refuse_huge(x, name)


_NOT_NUMBERS = {"U": "text", "S": "text", "b": "booleans", "c": "complex numbers", "M": "dates",
                "m": "time spans", "V": "structured records"}


def refuse_non_real(x, expected: str, name: str) -> None:
    """ModelError when ``x`` holds text, booleans or complex numbers (which a float conversion would
    turn into numbers, or drop the imaginary part of), dates, time spans or structured records (which
    it would turn into counts or a field), masked entries (whose hidden values it would use) or integers
    beyond what a float holds."""
    refuse_masked(x, expected, name)
    if not isinstance(x, np.ndarray) or x.dtype.kind not in "fiu":
        refuse_mixed_booleans(x, expected, name)
        raw = as_raw_array(x, expected, name)
        if raw is None:  # not an array at all (a generator, a dict): the caller's conversion names it
            return
        kind = raw.dtype.kind
        if kind in _NOT_NUMBERS or (kind == "O" and any(isinstance(e, (str, bytes, bool, complex))
                                                        for e in np.ravel(raw))):
            what = _NOT_NUMBERS.get(kind, "text or booleans")
            raise ModelError(f"{name}: expected {expected}, got {what} ({_shown(x)})")
        if kind == "O" and any(e is None for e in np.ravel(raw)):  # a float conversion makes None a NaN
            raise ModelError(f"{name}: expected {expected}, got None among them ({_shown(x)})")
        if kind == "O" or isinstance(x, (int, np.integer)):
            refuse_huge(raw if kind == "O" else x, name)


AngleDeg = Annotated[float, Field(ge=-MAX_ANGLE_DEG, le=MAX_ANGLE_DEG, description="degrees, at most ten turns")]
AnglesDeg3 = Annotated[list[AngleDeg], Field(min_length=3, max_length=3)]


def _plain_numbers(value, where_bool_ok: bool):
    """ValueError for a bool where a number is meant (TOML ``true`` is not 1.0) or a number beyond
    MAX_MAGNITUDE, also inside lists and dicts."""
    if isinstance(value, (bool, np.bool_)):  # NumPy's booleans too (np.True_ is no more 1.0 than true is)
        if not where_bool_ok:
            raise ValueError("expected a number, got a boolean")
    elif isinstance(value, (int, float, np.integer, np.floating)):
        if abs(value) > MAX_MAGNITUDE and abs(value) != float("inf"):  # inf/nan: allow_inf_nan's message
            shown = f"{value:g}" if abs(value) < 1e300 else f"a number of {len(str(abs(int(value))))} digits"
            raise ValueError(f"{shown} is beyond the magnitude flexspace computes reliably ({MAX_MAGNITUDE:g}, SI units)")
    elif isinstance(value, (list, tuple)):  # numbers and lists of numbers (tables are their own models)
        for x in value:
            if not isinstance(x, dict):
                _plain_numbers(x, False)


def _kinds(ann) -> set[str]:
    """What a field annotation admits, as kinds: 'number', 'bool', 'text', 'none', 'table', 'any', and
    for lists 'list' with their elements' kinds prefixed by '[' (e.g. '[number')."""
    origin, args = get_origin(ann), get_args(ann)
    if ann is Any or ann is list or ann is dict:
        return {"any", "list"} if ann is list else {"any"}
    if origin is Annotated:
        return _kinds(args[0])
    if origin is Union or origin is types.UnionType:
        return set().union(*(_kinds(a) for a in args))
    if origin is Literal:
        return {"text"} if any(isinstance(a, str) for a in args) else {"any"}
    if origin is list:
        return {"list"} | {"[" + k for k in (_kinds(args[0]) if args else {"any"})}
    if origin is dict:
        return {"table"}
    if ann is bool:
        return {"bool"}
    if ann in (float, int):
        return {"number"}
    if ann is str:
        return {"text"}
    if ann is type(None):
        return {"none"}
    return {"any"}  # models and anything else: their own validation


def _plain_types(value, kinds: set[str]):
    """ValueError for text where only numbers or booleans are meant (TOML ``"5"`` is not 5) and for a
    number or text where only true/false is meant (``1`` or ``"yes"`` is not ``true``)."""
    if kinds & {"any"}:
        return
    if isinstance(value, str):
        if "text" not in kinds:
            want = ("a valid number" if "number" in kinds else "true or false" if "bool" in kinds
                    else "a table" if "table" in kinds else "a list")
            raise ValueError(f"Input should be {want}, not the text {value[:40]!r}")
    elif isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_)):
        if "bool" in kinds and "number" not in kinds:
            raise ValueError(f"Input should be true or false, not the number {value!r}")
    elif isinstance(value, (list, tuple)):
        inner = {k[1:] for k in kinds if k.startswith("[")}
        if inner:
            for x in value:
                if not isinstance(x, dict):
                    _plain_types(x, inner)


class Strict(BaseModel):
    """The one configuration of every input file's schema (robot, scenario, sweep): unknown keys
    are errors, no float anywhere (also inside lists and dicts) may be NaN or infinite, no number
    may exceed MAX_MAGNITUDE, and a boolean is never taken for a number."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _numbers(cls, data):
        if not isinstance(data, dict):
            return data
        for key in data:  # a dict from the API: a key that is not text is no key of any file
            if not isinstance(key, str):
                raise ValueError(f"key {key!r} ({type(key).__name__}) is not text: every key of a robot, scenario "
                                 "or sweep table is a name")
        for key, value in data.items():
            field = cls.model_fields.get(key)
            if field is None or isinstance(value, BaseModel):
                continue
            ann = repr(field.annotation)
            try:
                kinds = _kinds(field.annotation)
                if isinstance(value, dict):
                    if kinds == {"table"} and ann.startswith("dict[str, float"):
                        for x in value.values():
                            _plain_types(x, {"number"})
                else:
                    _plain_types(value, kinds)
                if isinstance(value, str):
                    continue
                if isinstance(value, dict):
                    if ann.startswith("dict[str, float"):  # e.g. initial.q: numbers by label
                        for x in value.values():
                            _plain_numbers(x, False)
                elif "float" in ann or "list" in ann:  # a number or numbers: checked as such
                    _plain_numbers(value, "bool" in ann and not isinstance(value, list))
                elif isinstance(value, bool) and "bool" not in ann and "Any" not in ann:
                    want = ("a number or text" if "str" in ann or "Literal" in ann else
                            "an integer" if "int" in ann and "float" not in ann else "a number")
                    raise ValueError(f"expected {want}, got a boolean")
            except ValueError as err:
                raise ValueError(f"[{key}] {err}") from None  # format_validation_error puts the key in the path
        return data


_Strict = Strict


def check_length(values, what: str = "position"):
    """ValueError when a position (or length) in m is beyond MAX_LENGTH: a unit error, not a robot."""
    for x in np.atleast_1d(np.asarray(values, float)).ravel():
        if abs(x) > MAX_LENGTH:
            raise ValueError(f"{what} {x:g} m is beyond {MAX_LENGTH:g} m (100 km): lengths and positions are in "
                             "m (a unit error, mm for m?)")
    return values


def _robot_name(value: str) -> str:
    """The rules of scenario and variant names (io.atomic.safe_name) about names that look like another: not
    blank, no white space at either end, no invisible, control or bidi characters, Unicode NFC. (Its file-name
    rules, '/', ':' and the like, do not apply: a robot name is no file name.)"""
    if not value.strip():
        raise ValueError(f"robot name {value!r} is empty (it names the robot in `flexspace info`, exported URDF/MJCF "
                         "files and results); give a name such as 'arm'")
    if value != value.strip():
        raise ValueError(f"robot name {value!r} begins or ends with white space (it would look like "
                         f"{value.strip()!r} and be another name); remove it")
    hidden = [c for c in value if not c.isprintable() and c != " "]  # Unicode's other and separator categories
    if hidden:
        c = hidden[0]
        raise ValueError(f"robot name {value!r} holds an invisible or control character (U+{ord(c):04X}"
                         f"{', ' + unicodedata.name(c) if unicodedata.name(c, '') else ''}); use visible characters only")
    refuse_look_alike(value, "robot name")
    return value


RobotName = Annotated[str, AfterValidator(_robot_name)]


def _inertia_matrix(value) -> np.ndarray:
    if any(isinstance(x, (str, bytes)) for x in np.ravel(np.asarray(value, dtype=object))):
        raise ValueError("inertia values must be numbers, not text")
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        a = np.zeros(0)
    if not np.all(np.isfinite(a)):
        raise ValueError("inertia values must be finite numbers")
    if a.shape == (3,):
        return np.diag(a)
    if a.shape == (6,):  # Ixx, Iyy, Izz, Ixy, Ixz, Iyz
        xx, yy, zz, xy, xz, yz = a
        return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    if a.shape == (3, 3):
        return a
    raise ValueError("inertia must be 3 values (diagonal), 6 values (Ixx Iyy Izz Ixy Ixz Iyz) or a 3x3 matrix")


def check_inertia(I: np.ndarray, triangle: bool = True) -> None:
    """Raise ValueError unless ``I`` (kg m^2) is symmetric, positive definite and, when
    ``triangle``, satisfies the triangle inequality of a physical rigid body."""
    if not np.allclose(I, I.T, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(I).max())):
        raise ValueError("inertia matrix must be symmetric")
    ev = np.linalg.eigvalsh(I)
    if ev.min() <= 0.0:
        raise ValueError(f"inertia must be positive definite (principal moments {ev.tolist()})")
    if triangle and (ev[2] > ev[0] + ev[1] * (1 + 1e-12)):
        raise ValueError(
            f"principal moments {ev.tolist()} violate the triangle inequality I3 <= I1 + I2")


class RigidBody(_Strict):
    """A rigid body: mass (kg), CoM (m, body frame), inertia about the CoM (kg m^2)."""

    name: Name
    type: Literal["rigid"]
    mass: PositiveFloat
    com: Vec3 = [0.0, 0.0, 0.0]
    inertia: list = Field(description="3 (diag), 6 (xx yy zz xy xz yz) or 3x3, kg m^2")

    @field_validator("inertia")
    @classmethod
    def _inertia(cls, v):
        check_inertia(_inertia_matrix(v))
        return v

    @field_validator("com")
    @classmethod
    def _com(cls, v):
        return check_length(v, "mass centre coordinate")

    def inertia_matrix(self) -> np.ndarray:
        return _inertia_matrix(self.inertia)


class MasslessBody(_Strict):
    """A massless connector (e.g. the cross of a Cardan joint)."""

    name: Name
    type: Literal["massless"]


# the keys of a beam that act only on its modes: a beam with modes_y = modes_z = 0 (a rigid link) refuses them
MODE_ONLY_KEYS = ("damping_ratio", "basis", "geometric_stiffening")


class BeamBody(_Strict):
    """A flexible Euler-Bernoulli beam along body x, root clamped at the body origin."""

    name: Name
    type: Literal["beam"]
    length: PositiveFloat
    rhoA: PositiveFloat = Field(description="mass per length, kg/m")
    EIy: PositiveFloat = Field(description="bending stiffness about y (deflection in z), N m^2")
    EIz: PositiveFloat = Field(description="bending stiffness about z (deflection in y), N m^2")
    rhoIy: NonNegFloat = 0.0
    rhoIz: NonNegFloat = 0.0
    modes_y: Annotated[int, Field(ge=0)] = 1
    modes_z: Annotated[int, Field(ge=0)] = 1
    damping_ratio: NonNegFloat = 0.0
    basis: Literal["interface", "craig-bampton", "cantilever"] = Field(
        "interface", description="cantilever modes plus tip/attachment static shapes; fixed-interface modes "
        "(clamped at the tip and attachment points) plus the same static shapes (Craig-Bampton); or "
        "cantilever modes only")
    geometric_stiffening: bool = Field(
        True, description="keep the axial foreshortening of bending to second order: the bending stiffness "
        "that the axial inertia and joint loads add (centrifugal stiffening); false is the linear "
        "floating-frame model of the paper")

    @model_validator(mode="after")
    def _modes(self):
        from .beam import MAX_MODES_PER_PLANE

        for key in ("modes_y", "modes_z"):
            if getattr(self, key) > MAX_MODES_PER_PLANE:
                raise ValueError(
                    f"{key} = {getattr(self, key)}: a beam gives at most {MAX_MODES_PER_PLANE} "
                    "clamped-free modes per plane here (Euler-Bernoulli theory is not valid that high)")
        if self.damping_ratio >= 1.0:
            raise ValueError("damping_ratio must be < 1 (modal damping ratio, not a damping coefficient)")
        written = [k for k in MODE_ONLY_KEYS if k in self.model_fields_set]
        if written and self.modes_y == 0 and self.modes_z == 0:  # (issue 17, probe 6: a key nothing reads)
            given = ", ".join(f"{k} = {getattr(self, k)!r}" for k in written)
            raise ValueError(f"[{written[0]}] {given} act{'s' if len(written) == 1 else ''} on the beam's modes and it "
                             f"has none (modes_y = modes_z = 0: a rigid link); remove {'it' if len(written) == 1 else 'them'}"
                             ", or give the beam modes")
        check_beam_section(self.length, self.rhoA, self.rhoIy, self.rhoIz, self.EIy, self.EIz, self.modes_y,
                           self.modes_z)
        return self


MIN_BEAM_LENGTH = 1e-6  # m: a flexible link shorter than a micrometre is a typo (and its modal data overflows)
# m/s: the bar speed sqrt(E/rho) of any material is below it (diamond 1.8e4 m/s, beryllium 1.3e4, steel 5.1e3);
# sqrt(EI/rhoA) = sqrt(E/rho) r (r the section's radius of gyration), so sqrt(EI/rhoA) <= MAX_BAR_SPEED L says
# the section is not wider than the beam is long
MAX_BAR_SPEED = 3e4


def check_beam_section(length: float, rhoA: float, rhoIy: float, rhoIz: float, EIy: float | None = None,
                       EIz: float | None = None, modes_y: int = 1, modes_z: int = 1, ei_key=None) -> None:
    """ValueError for a beam longer than MAX_LENGTH or shorter than MIN_BEAM_LENGTH, whose section's radius
    of gyration sqrt(rhoI / rhoA) exceeds its length (a section wider than the beam is long is no
    Euler-Bernoulli beam: rhoI is rho times the area moment, kg m, usually a tiny fraction of rhoA L^2), or
    whose bending stiffness would need such a section of any material: sqrt(EI/rhoA) = sqrt(E/rho) r above
    MAX_BAR_SPEED L (checked for the planes that bend, modes_y > 0 for EIz, modes_z > 0 for EIy). ``ei_key``:
    the name of a stiffness key in the message (an overlay's 'EI' for both)."""
    if length > MAX_LENGTH:
        raise ValueError(f"[length] {length:g} m is beyond {MAX_LENGTH:g} m (100 km): lengths are in m "
                         "(a unit error, mm for m?)")
    if length < MIN_BEAM_LENGTH:
        raise ValueError(f"[length] {length:g} m is below {MIN_BEAM_LENGTH:g} m (a micrometre): no flexible link is "
                         "that short, and its modal stiffness (EI/length^3) would overflow; lengths are in m")
    for key, EI, bends in (("EIz", EIz, modes_y > 0), ("EIy", EIy, modes_z > 0)):
        if EI is None or not bends:
            continue
        wave = math.sqrt(EI) / math.sqrt(rhoA)  # (each root first: EI/rhoA itself may overflow)
        if wave > MAX_BAR_SPEED * length:
            name = ei_key or key
            raise ValueError(f"[{name}] {name} = {EI:g} N m^2 with rhoA = {rhoA:g} kg/m on a beam of length {length:g} m: "
                             f"sqrt({key}/rhoA) = {wave:.3g} m^2/s is the section's radius of gyration times its "
                             f"material's bar speed sqrt(E/rho), below {MAX_BAR_SPEED:g} m/s for every material, so the "
                             f"section would be wider than the beam is long ({wave / MAX_BAR_SPEED:.3g} m > {length:g} m): "
                             "EI is in N m^2, rhoA in kg/m (a unit error?)")
    for key, rhoI in (("rhoIy", rhoIy), ("rhoIz", rhoIz)):
        if rhoI > rhoA * length ** 2:
            raise ValueError(f"[{key}] {key} = {rhoI:g} kg m gives a section radius of gyration sqrt({key}/rhoA) = "
                             f"{np.sqrt(rhoI / rhoA):.3g} m, more than the beam's length {length:g} m: {key} is the "
                             "rotary inertia per length rho*I of the section (kg m), not of the beam")


class ModalBody(_Strict):
    """A flexible body from nodal modal data (e.g. exported from an FE program).

    ``data`` names an ``.npz`` file (relative to the robot file) with arrays
    ``positions`` (n x 3, m), ``masses`` (n, kg), optional ``inertias`` (n x 3 x 3,
    kg m^2), ``Phi`` and ``Psi`` (n x 3 x s) in the body frame, ``K`` (s x s, stiffness)
    and optional ``C`` (s x s, damping) and ``node_names`` (n strings).
    """

    name: Name
    type: Literal["modal"]
    data: str
    damping_ratio: Annotated[float, Field(ge=0.0, lt=1.0)] | None = None


Body = Annotated[Union[RigidBody, MasslessBody, BeamBody, ModalBody], Field(discriminator="type")]


class Rotor(_Strict):
    """Spong rotor: mass (kg) and equivalent inertia after the reduction (kg m^2)."""

    mass: PositiveFloat
    axial_inertia: PositiveFloat
    transverse_inertia: PositiveFloat


# keys only some friction laws read (friction.slip_coefficient): key -> laws that use it
_LAW_KEYS = {"stiction_velocity": ("tanh", "adams"), "stribeck_velocity": ("stribeck", "lugre"),
             "lugre_sigma0": ("lugre",), "lugre_sigma1": ("lugre",), "mu_static": ("coulomb", "adams", "stribeck", "lugre")}


MIN_BENDING_ARM = 1e-6  # m: a bearing spacing below a micrometre is a typo (N3 = |M| / bending_arm)
# stick_velocity (rad/s): a joint slipping slower is held (Karnopp). Joints of a robot move at degrees per second
# and more; a band above 0.1 rad/s (5.7 deg/s) would hold moving joints, one below 1e-12 rad/s is under the
# round-off of a slip rate (the default is 1e-6)
STICK_VELOCITY_RANGE = (1e-12, 0.1)
# stiction_velocity, stribeck_velocity (m/s on the pin surface, rad/s without one): a pin surface slips at mm/s
# to cm/s; above 10 m/s the law's transition would lie beyond any slip (a unit error, mm/s for m/s?)
MAX_LAW_VELOCITY = 10.0
# keys that act only through a dry friction coefficient (T_f = -mu L - viscous omega): the load L, its switches
# and the law mu(omega) with its stiction (named in this order)
DRY_COEFFICIENTS = ("mu", "mu_static", "mu_dynamic")
DRY_ONLY_KEYS = ("preload", "friction_arm", "pin_radius", "bending_arm", "use_preload", "use_reaction_force",
             "use_bending_moment", "stiction_velocity", "stribeck_velocity", "lugre_sigma0", "lugre_sigma1",
             "stiction", "stick_velocity", "law")


class Friction(_Strict):
    """Joint friction of one revolute axis (docs/friction.md; ADAMS names in brackets).

    Friction torque ``T_f = -mu(v) [T_preload + Rn N1 + Rp N2 + Rp N3]`` with the
    reaction loads of the sub-joint: ``N1 = |F_axial|``, ``N2 = |F_radial|``,
    ``N3 = |M_bending| / Rb`` (eqs. 61-65).
    """

    law: Literal["coulomb", "adams", "tanh", "stribeck", "lugre"] = "coulomb"
    mu: NonNegFloat = Field(0.0, description="coefficient for mu_static and mu_dynamic when they are not given")
    mu_static: NonNegFloat | None = None  # [MU_STATIC]
    mu_dynamic: NonNegFloat | None = None  # [MU_DYNAMIC]
    stiction_velocity: PositiveFloat = Field(1e-3, description="m/s on the pin surface [STICTION_TRANSITION_VELOCITY]")
    friction_arm: NonNegFloat = 0.0  # Rn, m [FRICTION_ARM]
    pin_radius: NonNegFloat = 0.0  # Rp, m [PIN_RADIUS]
    bending_arm: PositiveFloat = 1.0  # Rb, m [BENDING_REACTION_ARM]
    preload: NonNegFloat = 0.0  # N m [FRICTION_TORQUE_PRELOAD]
    use_preload: bool = True  # [INPUTS = PRELOAD]
    use_reaction_force: bool = True  # [INPUTS = REACTION_FORCE]
    use_bending_moment: bool = True  # [INPUTS = BENDING_MOMENT]
    location: Literal["motor", "link"] = "motor"
    viscous: NonNegFloat = Field(0.0, description="load-independent viscous term, N m s/rad")
    stribeck_velocity: PositiveFloat = Field(1e-2, description="m/s on the pin surface")
    lugre_sigma0: PositiveFloat = Field(1e3, description="bristle stiffness per unit load, 1/m")
    lugre_sigma1: NonNegFloat = Field(1.0, description="bristle damping per unit load, s/m")
    stiction: bool | None = Field(None, description="stick-slip treatment; default on for coulomb and stribeck")
    stick_velocity: PositiveFloat = Field(1e-6, description="rad/s: below it a joint may stick")

    @field_validator("friction_arm", "pin_radius", "bending_arm")
    @classmethod
    def _arm_length(cls, x, info):
        """The arms are lengths (m): beyond 100 km a unit error (mm for m), as every length of the file
        (issue 17, probe 6: friction_arm = 1e6 was taken as a million metres)."""
        try:
            return check_length(x, info.field_name)
        except ValueError as err:
            raise ValueError(str(err).replace(f"{info.field_name} {x:g} m", f"{x:g} m", 1)) from None

    @model_validator(mode="after")
    def _laws(self):
        if self.stiction and self.law in ("tanh", "adams", "lugre"):
            raise ValueError(f"stiction = true is for the coulomb and stribeck laws; '{self.law}' is smooth through zero")
        given = self.model_fields_set
        for k in ("mu", "mu_static", "mu_dynamic"):
            x = getattr(self, k)
            if x is not None and x > MAX_FRICTION_COEFFICIENT:
                raise ValueError(f"[{k}] {k} = {x:g} is no friction coefficient (dry friction is below about 2; "
                                 f"at most {MAX_FRICTION_COEFFICIENT:g} here): a torque goes in 'preload' (N m), a "
                                 "damping coefficient in 'viscous' (N m s/rad)")
        if "mu" in given and self.mu_static is not None and self.mu_dynamic is None and self.mu > self.mu_static:
            raise ValueError(f"mu = {self.mu} is the dynamic coefficient here (mu_dynamic is not given) and must not "
                             f"exceed mu_static ({self.mu_static}); give mu_dynamic, or a smaller mu")
        if "mu" in given and self.mu_dynamic is not None and self.mu_static is None and self.mu < self.mu_dynamic:
            raise ValueError(f"mu = {self.mu} is the static coefficient here (mu_static is not given) and must not be "
                             f"below mu_dynamic ({self.mu_dynamic}); give mu_static, or a larger mu")
        ms, md = self.static_dynamic()
        if md > ms:
            raise ValueError(f"mu_dynamic ({md}) must not exceed mu_static ({ms})")
        if not given & {"mu", "mu_static", "mu_dynamic", "viscous"}:
            raise ValueError("a friction table needs a coefficient: give 'mu' (or 'mu_static'/'mu_dynamic') or "
                             "'viscous'; without one it gives no friction torque")
        lo, hi = STICK_VELOCITY_RANGE
        if not lo <= self.stick_velocity <= hi:
            raise ValueError(f"[stick_velocity] stick_velocity = {self.stick_velocity:g} rad/s is outside [{lo:g}, "
                             f"{hi:g}] rad/s: it is the slip rate below which a joint is held (Karnopp's band, "
                             f"docs/friction.md §4), a small rate (default 1e-6 rad/s); above {hi:g} rad/s it would "
                             "hold joints that are moving")
        for k in ("stiction_velocity", "stribeck_velocity"):
            if getattr(self, k) > MAX_LAW_VELOCITY:
                raise ValueError(f"[{k}] {k} = {getattr(self, k):g} m/s is beyond {MAX_LAW_VELOCITY:g} m/s: it is the "
                                 "slip velocity on the pin surface where the law's transition lies (pin surfaces slip "
                                 "at mm/s to cm/s; a unit error, mm/s for m/s?)")
        if max(ms, md) == 0.0:  # no dry friction: only viscous acts, and nothing that acts through mu
            idle = [k for k in DRY_ONLY_KEYS if k in given]
            if idle:
                k = idle[0]
                none = [f"{c} = 0" for c in DRY_COEFFICIENTS if c in given]
                why = ", ".join(none) if none else "no 'mu', 'mu_static' or 'mu_dynamic', only 'viscous'"
                raise ValueError(f"[{k}] '{k}' has no effect: the table gives no dry friction coefficient ({why}), and "
                                 "the friction load and law act only through it (T_f = -mu L - viscous omega); give "
                                 f"'mu' > 0 (or 'mu_static'/'mu_dynamic'), or remove '{k}'")
        if self.law == "lugre" and md == 0.0:
            raise ValueError(f"law 'lugre' needs mu_dynamic > 0 (got mu_static = {ms:g}, mu_dynamic = 0): its bristle "
                             "rate divides by the Stribeck curve g(v), which falls to mu_dynamic as the slip grows; give "
                             "mu_dynamic > 0, or law 'stribeck'")
        unused = sorted(k for k in given & set(_LAW_KEYS) if self.law not in _LAW_KEYS[k])
        if self.stick_velocity_set_without_stiction():
            unused.append("stick_velocity")
        for k, on, switch in (("preload", self.use_preload, "use_preload = false"),
                              ("bending_arm", self.use_bending_moment, "use_bending_moment = false"),
                              ("friction_arm", self.use_reaction_force, "use_reaction_force = false"),
                              ("pin_radius", self.use_reaction_force or self.use_bending_moment,
                               "use_reaction_force = use_bending_moment = false")):
            if k in given and not on:
                raise ValueError(f"'{k}' is not used with {switch}; remove it or switch its load on")
        if self.use_bending_moment and self.pin_radius > 0.0 and self.bending_arm < MIN_BENDING_ARM:
            raise ValueError(f"bending_arm = {self.bending_arm:g} m: N3 = |M|/bending_arm would be over a million "
                             f"times the bending moment (N per N m); give the bearing spacing (at least "
                             f"{MIN_BENDING_ARM:g} m)")
        if unused:
            k = unused[0]
            users = _LAW_KEYS.get(k, ("coulomb and stribeck with stiction",))
            raise ValueError(f"'{k}' is not used by law '{self.law}'" + (" without stiction" if k == "stick_velocity"
                             else f" (it is used by: {', '.join(users)})") + "; remove it or change 'law'")
        loaded = ((self.use_preload and self.preload > 0.0)
                  or (self.use_reaction_force and (self.friction_arm > 0.0 or self.pin_radius > 0.0))
                  or (self.use_bending_moment and self.pin_radius > 0.0))
        if max(ms, md) > 0.0 and not loaded:
            raise ValueError(f"mu = {max(ms, md)} but the friction load is always 0 (no 'friction_arm', "
                             "'pin_radius' or 'preload' in use): give the arms, or mu = 0 for no friction")
        return self

    def stick_velocity_set_without_stiction(self) -> bool:
        return "stick_velocity" in self.model_fields_set and not self.uses_stiction()

    def static_dynamic(self) -> tuple[float, float]:
        """(mu_static, mu_dynamic) with ``mu`` filling what is not given."""
        ms = self.mu if self.mu_static is None else self.mu_static
        md = self.mu if self.mu_dynamic is None else self.mu_dynamic
        if self.mu_static is not None and self.mu_dynamic is None:
            md = min(ms, self.mu) if self.mu > 0 else ms
        if self.mu_dynamic is not None and self.mu_static is None:
            ms = max(md, self.mu)
        return ms, md

    def uses_stiction(self) -> bool:
        return self.law in ("coulomb", "stribeck") if self.stiction is None else self.stiction


class Axis(_Strict):
    """One revolute axis: direction in the parent frame at zero pose, flexibility, rotor."""

    name: Name
    axis: Vec3
    flexible: bool = False
    stiffness: float | None = Field(None, description="k, N m/rad")
    damping: NonNegFloat = Field(0.0, description="c, N m s/rad")
    rotor: Rotor | None = None
    friction: Friction | None = None

    @field_validator("axis")
    @classmethod
    def _axis(cls, v):
        if np.linalg.norm(v) < 1e-12:
            raise ValueError("joint axis has zero length")
        return v

    @model_validator(mode="after")
    def _flex(self):
        if self.flexible:
            if self.stiffness is None or self.stiffness <= 0.0:
                raise ValueError(f"flexible joint '{self.name}' needs stiffness k > 0 (got {self.stiffness})")
            if self.rotor is None:
                raise ValueError(f"flexible joint '{self.name}' needs a rotor (Spong model)")
        elif self.stiffness is not None or self.damping != 0.0:
            raise ValueError(f"joint '{self.name}' has a stiffness or damping but flexible = false")
        if self.friction is not None and self.friction.location == "link" and not self.flexible:
            raise ValueError(f"joint '{self.name}': friction.location = 'link' needs a flexible joint (a rigid "
                             "joint has one coordinate: use 'motor')")
        return self


Point = Union[Vec3, Literal["tip", "root"], str]


def _point_length(at):
    return at if isinstance(at, str) else check_length(at, "point coordinate")


class _Connection(_Strict):
    parent: str | None = None
    child: str
    at: Point = [0.0, 0.0, 0.0]

    @field_validator("at", mode="after")
    @classmethod
    def _at_length(cls, at):
        return _point_length(at)


class FreeJoint(_Connection):
    """Six-DOF joint of a free-floating body to the absolute frame (its coordinates are the
    body frame's absolute position and attitude, so it takes no ``at``)."""

    type: Literal["free"]
    name: Name

    @field_validator("at")
    @classmethod
    def _no_point(cls, at):
        if isinstance(at, str) or list(at) != [0.0, 0.0, 0.0]:
            raise ValueError("a free joint has no 'at': its coordinates are the body's absolute position")
        return at


ROTATION_DEG = Field([0.0, 0.0, 0.0], description="[roll, pitch, yaw] of the joint frame on the parent, degrees: "
                     "R = Rz(yaw) Ry(pitch) Rx(roll) (URDF's rpy)")


class FixedJoint(_Connection):
    """Weld: the child frame is the joint frame on the parent (optionally rotated)."""

    type: Literal["fixed"]
    name: Name
    rotation_deg: AnglesDeg3 = ROTATION_DEG


class RevoluteJoint(_Connection, Axis):
    """A revolute joint (rigid, or flexible with a rotor). ``rotation_deg`` turns the joint frame on
    the parent; ``axis`` is given in that turned frame (URDF's ``origin rpy`` and ``axis``)."""

    type: Literal["revolute"]
    rotation_deg: AnglesDeg3 = ROTATION_DEG


class CardanJoint(_Connection):
    """Cardan (universal) joint: two revolutes with a massless cross between them. ``rotation_deg``
    turns the joint frame on the parent; both axes are given in that turned frame."""

    type: Literal["cardan"]
    name: Name
    cross: Name | None = None
    rotation_deg: AnglesDeg3 = ROTATION_DEG
    axes: Annotated[list[Axis], Field(min_length=2, max_length=2)]


Joint = Annotated[Union[FreeJoint, FixedJoint, RevoluteJoint, CardanJoint], Field(discriminator="type")]


class Load(_Strict):
    """Constant external force (N) and torque (N m), absolute frame, at a body point."""

    body: str
    at: Point = [0.0, 0.0, 0.0]
    force: Vec3 = [0.0, 0.0, 0.0]
    torque: Vec3 = [0.0, 0.0, 0.0]

    @field_validator("at", mode="after")
    @classmethod
    def _at_length(cls, at):
        return _point_length(at)


class RobotFile(_Strict):
    """Top level of a robot TOML file."""

    name: RobotName = "robot"
    description: str = ""
    gravity: Vec3 = [0.0, 0.0, 0.0]
    bodies: Annotated[list[Body], Field(min_length=1)]
    joints: Annotated[list[Joint], Field(min_length=1)]
    loads: list[Load] = []

    @model_validator(mode="before")
    @classmethod
    def _overlay(cls, data):
        if isinstance(data, dict) and "bodies" not in data and (
                "links" in data or "lock" in data or isinstance(data.get("joints"), dict)
                or isinstance(data.get("base"), str)):
            raise ValueError("a URDF overlay (links and joints are tables by name), not a robot file: load it with "
                             "its URDF (load_robot('arm.urdf', overlay=...), flexspace ... ARM.urdf --overlay FILE)")
        return data

    @field_validator("gravity")
    @classmethod
    def _gravity(cls, g):
        return check_gravity(g)


def check_gravity(g):
    """ValueError for a gravity beyond MAX_GRAVITY (m/s^2): other units, not a robot's."""
    norm = float(np.linalg.norm(np.asarray(g, float)))
    if norm > MAX_GRAVITY:
        raise ValueError(f"|gravity| = {norm:g} m/s^2 is beyond {MAX_GRAVITY:g} m/s^2 (100 g): gravity is in m/s^2 "
                         "(Earth: [0, 0, -9.81]; a unit error, mm/s^2?)")
    return g
