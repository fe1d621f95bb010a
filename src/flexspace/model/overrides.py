"""Changes to a robot description given as data: dotted keys set (scenario ``overrides``, sweeps) or
scaled (identification) in a robot dict, and the rigid-joint and rigid-link variants of a robot."""

from __future__ import annotations

import copy
import math

from flexspace.errors import ModelError
from flexspace.model.schema import DRY_COEFFICIENTS, DRY_ONLY_KEYS, MODE_ONLY_KEYS


def _targets(data: dict, key: str, source: str, create: bool = True):
    """(table, last key) pairs that the dotted ``key`` names in ``data`` (modified in place):
    ``gravity``, ``bodies.<body>.<key>``, ``joints.<joint or axis>.<key>[.<subkey>]``; ``*`` for every
    body or joint axis. ``create``: make missing sub-tables (to set a key), else skip such items."""
    parts = key.split(".")
    if not all(p.strip() for p in parts):
        raise ModelError(f"{source}: overrides.'{key}': an empty part in the dotted key (use 'gravity', "
                         "'bodies.<name>.<key>' or 'joints.<name>.<key>')")
    if len(parts) == 1:
        return [(data, parts[0])]
    if parts[0] not in ("bodies", "joints") or len(parts) < 3:
        raise ModelError(f"{source}: overrides.'{key}': use 'bodies.<name>.<key>' or 'joints.<name>.<key>'")
    if parts[0] == "bodies":
        items = data.get("bodies", [])
    else:
        items = []
        for j in data.get("joints", []):
            items += [j] + list(j.get("axes", [])) if j.get("type") == "cardan" else [j]
    hits = [it for it in items if isinstance(it, dict) and parts[1] in ("*", it.get("name"))]
    if parts[1] == "*" and parts[0] == "joints":
        hits = [it for it in hits if it.get("type", "revolute") == "revolute" or "axis" in it]
    if not hits:
        raise ModelError(f"{source}: overrides.'{key}': no {'body' if parts[0] == 'bodies' else 'joint'} named '{parts[1]}'")
    out = []
    for it in hits:
        target = it
        for p in parts[2:-1]:
            if not create and p not in target:
                target = None
                break
            target = target.setdefault(p, {})
            if not isinstance(target, dict):
                raise ModelError(f"{source}: overrides.'{key}': '{p}' is a value, not a table")
        if target is not None:
            out.append((target, parts[-1]))
    return out


def is_friction_key(key: str) -> bool:
    """Whether an override key sets something in a joint's friction table (acts only with friction on)."""
    return key.startswith("joints.") and ".friction." in f".{key}."


class Overridden(dict):
    """A robot dict with overrides applied. ``idle``: the keys of friction tables whose dry coefficients an
    override set to 0 (path of the table -> {key: value}), taken out of the table because nothing reads them
    then (schema.Friction refuses them in a file), and given back when a later override (a variant's after
    the scenario's) sets a coefficient again; the same for the mode-only keys of a beam whose mode counts an
    override set to 0; ``zeroed``: the paths of the tables whose coefficient (or mode count) an override set."""

    idle: dict
    zeroed: set


def _friction_tables(data: dict):
    """(path, table) of every friction table of the robot dict: path ('joints', k) or ('joints', k, 'axes', a)."""
    for k, j in enumerate(data.get("joints", []) if isinstance(data.get("joints"), list) else []):
        if not isinstance(j, dict):
            continue
        if isinstance(j.get("friction"), dict):
            yield ("joints", k), j["friction"]
        for a, ax in enumerate(j.get("axes", []) if isinstance(j.get("axes"), list) else []):
            if isinstance(ax, dict) and isinstance(ax.get("friction"), dict):
                yield ("joints", k, "axes", a), ax["friction"]


def _beam_tables(data: dict):
    """(path, table) of every beam body of the robot dict: path ('bodies', k)."""
    for k, b in enumerate(data.get("bodies", []) if isinstance(data.get("bodies"), list) else []):
        if isinstance(b, dict) and b.get("type") == "beam":
            yield ("bodies", k), b


def _no_modes(table: dict) -> bool:
    """Whether a beam's mode counts are both 0 (a rigid link: its MODE_ONLY_KEYS act on nothing). Anything but
    the integer 0 is not (the schema's to refuse)."""
    return all(type(table.get(k, 1)) is int and table.get(k, 1) == 0 for k in ("modes_y", "modes_z"))


def _no_dry_friction(table: dict) -> bool:
    """Whether a friction table's dry coefficients are all 0 or not given (numbers: anything else is the
    schema's to refuse)."""
    values = [table.get(c, 0.0) for c in DRY_COEFFICIENTS]
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) and v == 0 for v in values)


def apply_overrides(data: dict, overrides: dict, source: str) -> dict:
    """A copy of the robot dict with each dotted key of ``overrides`` set to its value.

    An override that sets a friction table's dry coefficients to 0 (a sweep's ``mu = 0`` point, a
    frictionless variant) leaves the table's load keys and law unread (T_f = -mu L - viscous omega): they are
    taken out of that table (a robot file that wrote them with mu = 0 is refused), and given back if a later
    override sets a coefficient again (:class:`Overridden`). So are a beam's damping ratio, basis and stiffening
    (schema.MODE_ONLY_KEYS) when an override sets its ``modes_y`` and ``modes_z`` to 0 (a rigid link: no mode
    for them to act on)."""
    idle = {p: dict(keys) for p, keys in getattr(data, "idle", {}).items()}
    zeroed = set(getattr(data, "zeroed", ()))
    data = copy.deepcopy(dict(data))
    tables = dict(_friction_tables(data)) | dict(_beam_tables(data))
    for path, keys in idle.items():  # what an earlier call took out, back for this call's overrides
        if path in tables:
            for k, v in keys.items():
                tables[path].setdefault(k, v)
    by = {}  # (table, name) -> the key that set it: two keys on one value (a '*' covering a named key) with
    set_coefficient = set()
    for key, value in overrides.items():  # different values kept the later without a word
        for table, name in _targets(data, key, source):
            first = by.setdefault((id(table), name), (key, value))
            if first[0] != key and first[1] != value:
                raise ModelError(f"{source}: overrides '{first[0]}' = {first[1]!r} and '{key}' = {value!r} both set "
                                 f"the same value ('{name}'); give it once (a '*' key covers the named one)")
            table[name] = value
            if name in DRY_COEFFICIENTS or (name in ("modes_y", "modes_z") and table.get("type") == "beam"):
                set_coefficient.add(id(table))
    out = Overridden(data)
    out.idle, out.zeroed = {}, set()
    # (the tables an override created are new) friction tables without a dry coefficient, beams without modes
    for tables, unread, keys in ((_friction_tables, _no_dry_friction, DRY_ONLY_KEYS),
                                 (_beam_tables, _no_modes, MODE_ONLY_KEYS)):
        for path, table in tables(out):
            if id(table) in set_coefficient or path in zeroed:
                out.zeroed.add(path)
                if unread(table):
                    taken = {k: table.pop(k) for k in keys if k in table}
                    if taken:
                        out.idle[path] = taken
    return out


def scale_values(data: dict, factors: dict, source: str) -> dict:
    """A copy of the robot dict with the number at each dotted key of ``factors`` multiplied by its
    factor (every match of a ``*``: values that differ per joint keep their ratios). A key that
    names no number in the file is an error (its default would be scaled silently otherwise)."""
    data = copy.deepcopy(data)
    for key, factor in factors.items():
        targets = _targets(data, key, source, create=False)
        if "*" in key.split("."):  # every body or axis that has the key; those without it are not meant
            targets = [(t, n) for t, n in targets if n in t] or targets[:1]
        if not targets:
            raise ModelError(f"{source}: '{key}': no number at this key in the robot file")
        for table, name in targets:
            value = table.get(name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ModelError(f"{source}: '{key}': {name!r} is not a number given in the robot file "
                                 f"(found {value!r}); a scaled parameter must be written in the file")
            table[name] = value * factor
    return data


def rigid_joints(data: dict) -> dict:
    """Every revolute axis rigid (rotors kept, welded to the link: the k -> infinity limit)."""
    data = copy.deepcopy(data)
    for j in data.get("joints", []):
        for ax in j["axes"] if j.get("type") == "cardan" else ([j] if j.get("type") == "revolute" else []):
            ax["flexible"] = False
            ax.pop("stiffness", None)
            ax["damping"] = 0.0
    return data


def with_beam_modes(data: dict, modes: int) -> dict:
    """A copy of the robot dict with ``modes`` modes per plane on every beam; with 0 every beam is a rigid
    link (its undeformed inertia) and loses the keys that act only on modes (damping ratio, basis,
    stiffening: schema.MODE_ONLY_KEYS, refused on a beam without modes)."""
    data = copy.deepcopy(data)
    for _, b in _beam_tables(data):
        b["modes_y"] = b["modes_z"] = modes
        if modes == 0:
            for k in MODE_ONLY_KEYS:
                b.pop(k, None)
    return data


def rigid_links(data: dict) -> dict:
    """Every beam rigid (``modes_y = modes_z = 0``): :func:`with_beam_modes` with 0."""
    return with_beam_modes(data, 0)
