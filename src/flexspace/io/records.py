"""Measured records for identification (analysis/identify.py): a flexspace result file, or a CSV of
times, joint angles and drive torques.

CSV: a header row, then one row per sample, comma separated, each row with as many fields as the
header. Columns (any order; columns the record does not use are not read, so they may hold text):
``t`` or ``time`` (s); per joint ``<joint>.angle`` or ``joint_angle.<joint>`` (rad) and
``<joint>.torque`` or ``drive_torque.<joint>`` (N m). A unit in brackets may follow a name
(``time [s]``, ``joint_angle.joint1 [rad]``: the CSV that ``flexspace run --csv`` writes is a
record); a unit other than s, rad or N m is refused, so degrees cannot pass as radians.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np

from flexspace.analysis.identify import Record
from flexspace.errors import ModelError

_UNITS = {"time": ("s",), "angle": ("rad",), "torque": ("N m", "Nm", "N*m")}
_HEAD = re.compile(r"^\s*(?P<name>[^\[\]]+?)\s*(\[(?P<unit>[^\]]*)\])?\s*$")


def _column(head: str, path: Path):
    """(kind, joint, unit) of a header entry: kind 'time', 'angle', 'torque' or None."""
    m = _HEAD.match(head)
    if not m:
        return None, None, None
    name, unit = m.group("name"), (m.group("unit") or "").strip()
    if name in ("t", "time"):
        return "time", None, unit
    for kind, pre in (("angle", "joint_angle."), ("torque", "drive_torque.")):
        if name.startswith(pre):
            return kind, name[len(pre):], unit
        if name.endswith("." + kind):
            return kind, name[: -len(kind) - 1], unit
    return None, None, None


def _toml_table(text: str) -> bool:
    """True when ``text`` reads as a TOML file with keys (a scenario or robot file, also with quoted keys such as
    ``"name" = "s"``): no CSV record does (its header ``t,hub.angle`` is no TOML)."""
    import tomllib

    try:
        return bool(tomllib.loads(text))
    except (tomllib.TOMLDecodeError, RecursionError, ValueError):
        return False


def load_record(path, joints: list) -> Record:
    """The record in ``path`` (a flexspace result ``.nc`` or a CSV, module docstring) for the robot
    joints ``joints`` (names, in the robot's order)."""
    if not isinstance(joints, (list, tuple)) or not all(isinstance(j, str) for j in joints):
        raise ModelError(f"load_record: joints must be a list of joint names, not {joints!r}")
    if not joints:  # a record of no joint: nothing to compare a simulation with
        raise ModelError("load_record: joints: an empty list; give the robot's joint names ([j.name for j in "
                         "robot.joints])")
    path = Path(path)
    if not path.exists():
        raise ModelError(f"{path}: file not found")
    if path.suffix.lower() == ".nc" or (path.is_file() and _netcdf(path)):  # (S.NC; a result named otherwise)
        from flexspace.io.results import load_result

        ds = load_result(path)
        names = [str(j) for j in ds["joint"].values]
        missing = [j for j in joints if j not in names]
        if missing:
            raise ModelError(f"{path}: the result has no joint(s) {missing} (it has {names})")
        idx = [names.index(j) for j in joints]
        if ds.attrs.get("status", "ok") != "ok":
            raise ModelError(f"{path}: the run in this result file ended '{ds.attrs.get('status')}' "
                             f"({ds.attrs.get('message', '')[:80]}); fit to a complete record")
        return Record(ds["time"].values, ds["joint_angle"].values[:, idx], ds["drive_torque"].values[:, idx],
                      list(joints), str(path))
    if path.is_dir() or (path.exists() and not path.is_file()):  # a pipe would block the read
        raise ModelError(f"{path}: a directory or a device, not a CSV record file")
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:  # (-sig: the byte-order mark Excel writes)
            text = f.read()
    except (OSError, UnicodeDecodeError) as err:
        raise ModelError(f"{path}: cannot be read as a CSV record ({err})") from None
    if text.lstrip().startswith(("[", "name", "<")) and "=" in text.split("\n", 1)[0] or text.lstrip().startswith("<") \
            or _toml_table(text):
        raise ModelError(f"{path}: a TOML or XML file, not a CSV record (t, <joint>.angle, <joint>.torque columns)")
    # '#' lines are comments (as in torque tables), before the header and between samples
    lines = text.splitlines()
    keep = [(n, line) for n, line in enumerate(lines, 1) if not line.lstrip().startswith("#")]
    rows = [r for r in csv.reader([line for _, line in keep])]
    numbers = [n for n, _ in keep]  # each row's line in the file
    if rows and len(rows[0]) == 1 and any(d in rows[0][0] for d in (";", "\t", "|")):
        sep = next(d for d in (";", "\t", "|") if d in rows[0][0])
        raise ModelError(f"{path}: line {numbers[0]}: the header is one field separated by {sep!r}; a CSV record is "
                         "comma separated (t,joint1.angle,...,joint1.torque,...)")
    if len(rows) < 2:
        raise ModelError(f"{path}: a CSV record needs a header row and samples")
    cols: dict = {}
    for c, head in enumerate(rows[0]):
        kind, joint, unit = _column(head, path)
        if kind is None:
            continue
        if unit and unit not in _UNITS[kind]:
            raise ModelError(f"{path}: column '{head}': unit [{unit}] is not {' or '.join(_UNITS[kind])} "
                             "(records are in SI units, angles in radians)")
        if (kind, joint) in cols:  # the later column would win without a word
            raise ModelError(f"{path}: column '{head}' (column {c + 1}) gives the {kind}{' of ' + joint if joint else ''} "
                             f"again, after '{rows[0][cols[(kind, joint)]]}' (column {cols[(kind, joint)] + 1}); keep one")
        cols[(kind, joint)] = c
    if ("time", None) not in cols:
        raise ModelError(f"{path}: no time column ('t' or 'time [s]')")
    need = [(k, j) for j in joints for k in ("angle", "torque") if (k, j) not in cols]
    if need:
        raise ModelError(f"{path}: missing column(s) " + ", ".join(f"{j}.{k}" for k, j in need))
    # only the columns the record uses are read (the others may hold text, a note say), but
    # every row has the header's fields: a field more or less shifts or drops values without a word
    used = [cols[("time", None)]] + [cols[(k, j)] for k in ("angle", "torque") for j in joints]
    data = []
    for line, r in zip(numbers[1:], rows[1:]):
        if not r:  # a blank line
            continue
        if len(r) != len(rows[0]):
            raise ModelError(f"{path}: line {line}: {len(r)} fields, the header has {len(rows[0])}")
        bad = next((c for c in used if not _number(r[c])), None)
        if bad is not None:
            raise ModelError(f"{path}: line {line}: column '{rows[0][bad]}': {r[bad][:40]!r} is not a finite number")
        data.append([float(r[c]) for c in used])
    data = np.array(data, float).reshape(-1, len(used))
    n = len(joints)
    return Record(data[:, 0], data[:, 1:1 + n], data[:, 1 + n:], list(joints), str(path))


def _netcdf(path: Path) -> bool:
    """Whether the file starts as a NetCDF file does (classic 'CDF', or HDF5 for NetCDF-4)."""
    try:
        with open(path, "rb") as f:
            head = f.read(8)
    except OSError:
        return False
    return head[:3] == b"CDF" or head == b"\x89HDF\r\n\x1a\n"


_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")  # float() would also read '1_0' as 10


def _number(text) -> bool:
    if not _NUMBER.match(text.strip()):
        return False
    return bool(np.isfinite(float(text)))
