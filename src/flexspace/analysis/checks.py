"""The argument checks the analysis functions share (docs/errors.md): an operating point on the
model's manifold (a unit quaternion), real numbers that are numbers (no text, booleans or complex),
angles within ten turns, points within 100 km, a mass matrix that is not singular, and the notes
on a pose outside small-deformation theory. Every failure is one ModelError naming the argument."""

from __future__ import annotations

import math

import numpy as np

from flexspace.errors import ModelError
from flexspace.model.schema import refuse_huge, refuse_masked_or_huge
from flexspace.robot import MAX_MAGNITUDE, check_vector, singular_direction, singular_message, tip_deflections
from flexspace.robot import _short as shown  # a value on one short line (10**400 is 401 digits)
from flexspace.simulation.assumptions import DEFLECTION_LIMIT

MAX_ANGLE = math.radians(3600.0)  # rad: ten turns, as the files, --at and --sweep (model/schema.py MAX_ANGLE_DEG)
MAX_POINT = 1e5  # m: a point beyond 100 km is a unit error, as in the robot files


def number(x, name: str) -> float:
    """``x`` as a float when it is a real number (int, float or a NumPy scalar, not a boolean), or
    ModelError. A NumPy float32 is read as the decimal it prints (``np.float32(1e-3)`` is 0.001)."""
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.integer, np.floating)):
        what = "the text" if isinstance(x, str) else type(x).__name__
        raise ModelError(f"{name}: must be a real number, not {what} {x!r}")
    refuse_huge(x, name)
    if isinstance(x, np.floating) and not isinstance(x, np.float64):
        return float(str(x))
    return float(x)


def operating_q(robot, q, name: str = "q") -> np.ndarray:
    """The configuration (None: the zero pose) as a checked copy: nq finite real numbers with
    unit attitude quaternions (to 1e-6, as simulate's q0): a linearisation about a quaternion of
    another length is about no pose of the robot."""
    if q is None:
        return robot.neutral()
    return check_vector(q, robot.nq, name, robot.q_labels, robot._quaternions, unit=True).copy()


def real_array(x, name: str, what: str) -> np.ndarray:
    """``x`` as a float array of real numbers: text, booleans, complex numbers, None and mappings
    are refused (a float conversion would read text, turn booleans into 0 and 1 and drop an
    imaginary part); NaN, inf and values beyond 1e15 too. A float32 array is read as the decimals
    it prints."""
    if x is None or isinstance(x, (str, bytes, dict, set)):
        raise ModelError(f"{name}: must be {what}, not {type(x).__name__} {str(x)[:60]!r}")
    try:
        raw = np.asarray(x)
    except (TypeError, ValueError):
        raise ModelError(f"{name}: must be {what} (an array of one shape), got {type(x).__name__}") from None
    refuse_masked_or_huge(x, what, name)
    kind = raw.dtype.kind
    if kind in "USb" or kind == "c" or kind == "O" or kind not in "fiu":
        label = {"U": "text", "S": "text", "b": "booleans", "c": "complex numbers", "M": "dates", "m": "time spans",
                 "V": "structured records"}.get(kind, "objects")
        if kind == "O":
            flat = list(np.ravel(raw))
            if any(isinstance(e, (str, bytes)) for e in flat):
                label = "text"
            elif any(isinstance(e, (bool, np.bool_)) for e in flat):
                label = "booleans"
            elif any(isinstance(e, complex) for e in flat):
                label = "complex numbers"
            else:
                label = "items that are no numbers (or rows of different lengths)"
        raise ModelError(f"{name}: must be {what}, got {label} ({' '.join(str(x)[:60].split())})")
    if kind == "f" and raw.dtype.itemsize < 8:
        a = np.array(raw.astype(str), dtype=float)
    else:
        a = np.array(raw, dtype=float)
    if not np.all(np.isfinite(a)):
        k = np.argwhere(~np.isfinite(a))[0]
        where = ", ".join(str(int(i)) for i in k)
        raise ModelError(f"{name}[{where}]: must be a finite number, got {a[tuple(k)]}")
    if a.size and np.abs(a).max() > MAX_MAGNITUDE:
        k = np.unravel_index(int(np.argmax(np.abs(a))), a.shape)
        where = ", ".join(str(int(i)) for i in k)
        raise ModelError(f"{name}[{where}]: {a[k]:g} is beyond {MAX_MAGNITUDE:g} in magnitude (SI units)")
    return a


def angles(x, name: str) -> np.ndarray:
    """A 1-D array (or one number) of real angles in rad, each within ten turns (3600 degrees)."""
    a = real_array(x, name, "a list of angles (rad)")
    if a.ndim > 1:
        raise ModelError(f"{name}: must be a flat list of angles (rad), got an array of shape {a.shape}")
    a = a.ravel()
    big = np.flatnonzero(np.abs(a) > MAX_ANGLE)
    if big.size:
        k = int(big[0])
        raise ModelError(f"{name}[{k}]: {a[k]:g} rad is more than 3600 degrees (ten turns): angles are in rad "
                         f"(np.radians converts degrees)")
    return a


def angle(x, name: str) -> float:
    """One real angle in rad within ten turns."""
    a = number(x, name)
    if not math.isfinite(a):
        raise ModelError(f"{name}: must be a finite number, got {a!r}")
    if abs(a) > MAX_ANGLE:
        raise ModelError(f"{name}: {a:g} rad is more than 3600 degrees (ten turns): angles are in rad "
                         f"(np.radians converts degrees)")
    return a


def point_in_range(at, name: str) -> None:
    """ModelError when a point given as numbers lies beyond 100 km (a unit error, as in the files)."""
    if isinstance(at, str):
        return
    try:
        a = np.asarray(at, dtype=float).ravel()
    except (TypeError, ValueError, OverflowError):
        return  # the point's own check names it
    if a.size and np.all(np.isfinite(a)) and np.abs(a).max() > MAX_POINT:
        k = int(np.argmax(np.abs(a)))
        raise ModelError(f"{name}[{k}]: point coordinate {a[k]:g} m is beyond {MAX_POINT:g} m (100 km): positions "
                         "are in m (a unit error, mm for m?)")


def refuse_singular(robot, Z: np.ndarray, keep, name: str, who: str, q=None) -> None:
    """ModelError when the (reduced) mass matrix ``Z`` over the coordinates ``keep`` is singular:
    those coordinates move no mass independently, so no dynamics (and no modes) exist there."""
    found = singular_direction(Z, [robot.v_labels[k] for k in keep])
    if not found:
        return
    bent = deflection_notes(robot, q) if q is not None else []
    if bent:  # the pose, not the robot: modal coordinates far beyond the model
        raise ModelError(f"{who}: {name}: the mass matrix Z is singular at this pose ({', '.join(found[2])}), where "
                         + bent[0].removeprefix("Note: ").split(", beyond")[0]
                         + ": the modal coordinates of q are far outside small-deformation theory; give a pose the "
                         "robot reaches")
    raise ModelError(f"{who}: {name}: {singular_message(*found)}")


def deflection_notes(robot, q: np.ndarray) -> list[str]:
    """A note per beam whose tip deflection at the pose ``q`` exceeds 10 % of its length: the pose is
    outside small-deformation theory (simulation/assumptions.py), and so is anything computed there."""
    out = []
    for body, d in tip_deflections(robot, np.asarray(q, float)[None, :]):
        if d[0] > DEFLECTION_LIMIT * body.length:
            out.append(f"Note: {body.name}: tip deflection {d[0]:.3g} m = {d[0] / body.length:.0%} of its length "
                       f"{body.length:g} m at this pose, beyond small-deformation theory ({DEFLECTION_LIMIT:.0%}): "
                       "the result is not reliable there")
    return out
