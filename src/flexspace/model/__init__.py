"""Model description layer: robot files (TOML), validation, beam modes, invariants.

``load_description(path)`` parses and validates a robot file and builds its kinematic
tree and flat arrays; ``preset_path(name)`` finds a packaged preset.
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from .build import (Marker, ModelError, PhysicalBody, TreeBody, beam_attachments, compile_arrays, expand_tree,
                    physical_body)
from .compiled import ModelArrays
from .schema import RobotFile

_UNION_MEMBER = re.compile(r"^(list|dict|tuple|set|literal|function-\w+|nullable|union|tagged-union)\[.*\]$|"
                           r"^(str|float|int|bool|none|list|dict)$|^constrained-\w+$")
_TAGS = {"rigid", "massless", "beam", "modal", "free", "fixed", "revolute", "cardan"}


@dataclass
class Description:
    """A validated robot: the file's content, its tree and the compiled arrays."""

    spec: RobotFile
    source: str
    bodies: dict[str, PhysicalBody]
    tree: list[TreeBody]
    arrays: ModelArrays
    q_labels: list[str]
    v_labels: list[str]
    notes: list[str] = field(default_factory=list)  # what an import (URDF) changed or left out


# the kinds of the tagged tables, by the key that holds them (schema.Body, schema.Joint, urdf.LinkOverlay)
_TABLE_KINDS = {"bodies": "'rigid', 'massless', 'beam' or 'modal'", "joints": "'free', 'fixed', 'revolute' or 'cardan'",
                "links": "'beam' or 'modal'"}


def format_validation_error(source: str, err: ValidationError) -> str:
    """One line per problem: ``file: key.path: rule``."""
    found = {}
    for e in err.errors():
        parts = []
        loc = list(e["loc"])
        for k, item in enumerate(loc):
            if isinstance(item, int):
                parts[-1] = f"{parts[-1]}[{item}]" if parts else f"[{item}]"
            elif item in _TAGS and k > 0 and isinstance(loc[k - 1], int):
                continue
            elif isinstance(item, str) and _UNION_MEMBER.match(item):
                continue  # the alternative of a union that was tried, not a key of the file
            else:
                parts.append(str(item))
        msg = e["msg"].removeprefix("Value error, ")
        if e["type"] in ("union_tag_not_found", "union_tag_invalid"):  # a tagged table: name its tag key
            tags = (e.get("ctx") or {}).get("expected_tags", "")
            parts.append(str((e.get("ctx") or {}).get("discriminator", "type")).strip("'"))
            kinds = _TABLE_KINDS.get(str(loc[0]) if loc else "", "")
            msg = (f"missing: every table here says its kind{' (' + kinds + ')' if kinds else ''}"
                   if e["type"] == "union_tag_not_found" else f"must be one of {tags}, not {(e.get('ctx') or {}).get('tag')!r}")
        sub = re.match(r"^\[(\w+)\] (.*)$", msg, re.S)  # a rule of schema.Strict about one key of this table
        if sub:
            parts.append(sub.group(1))
            msg = sub.group(2)
        key = ".".join(parts) or "(top level)"
        # a value that matched no alternative of a union: keep the alternatives' messages, the most
        # specific first (a rule broken beats "should be a valid <type>")
        found.setdefault(key, []).append((e["type"].endswith("_type") or e["type"] == "literal_error", msg))
    lines = []
    for key, msgs in found.items():
        seen = []
        for _, msg in sorted(msgs, key=lambda m: m[0]):
            if msg not in seen:
                seen.append(msg)
                lines.append(f"{source}: {key}: {msg}")
    return "\n".join(lines)


def preset_path(name: str) -> Path:
    """Path of the packaged preset ``name`` (e.g. ``"paper"``)."""
    if name.endswith(".toml") or "/" in name or "\\" in name:
        raise ModelError(f"{name}: robot file not found")
    ref = resources.files(__package__) / "presets" / f"{name}.toml"
    if not ref.is_file():
        avail = sorted(p.name.removesuffix(".toml") for p in (resources.files(__package__) / "presets").iterdir()
                       if p.name.endswith(".toml"))
        raise ModelError(f"unknown preset '{name}' (available: {', '.join(avail)})")
    return Path(str(ref))


def file_kind(data) -> str | None:
    """What a parsed TOML file is by its top-level keys: "robot" ([[bodies]]), "sweep" ([[parameters]]
    with a scenario), "scenario" (a duration, inputs or variants), or None. For the message when a file of
    one kind is given where another is expected."""
    if not isinstance(data, dict):
        return None
    if "bodies" in data:
        return "robot"
    if "parameters" in data or ("scenario" in data and "metrics" in data):
        return "sweep"
    if {"duration", "inputs", "variants", "integrator"} & set(data):
        return "scenario"
    return None


def refuse_other_kind(data, expected: str, source: str) -> None:
    """ModelError when ``data`` is plainly a file of another kind than ``expected``."""
    kind = file_kind(data)
    if kind is not None and kind != expected:
        why = {"robot": " (it has [[bodies]])", "scenario": " (it has a duration, inputs or variants)",
               "sweep": " (it has [[parameters]])" if "parameters" in data else
               " (it has a scenario and metrics; its [[parameters]] are missing)"}[kind]
        raise ModelError(f"{source}: this is a {kind} file, not a {expected} file{why}")


def _unknown_load_body(spec, name: str, index: dict) -> str:
    """Why a load's body is not in the tree: a rotor merged into its link, or no such name."""
    joint = name.removesuffix(".rotor")
    for j in spec.joints:
        child = getattr(j, "child", None)
        with_rotor = [a.name for a in [j, *getattr(j, "axes", [])] if getattr(a, "rotor", None) is not None]
        if name.endswith(".rotor") and joint in with_rotor and child in index:
            return (f"the rotor of joint '{joint}' is merged into the body '{child}' it drives (a rigid revolute "
                    f"with a rotor, no joint flexibility between them); put the load on '{child}'")
    return f"unknown body '{name}' (bodies: {', '.join(index)})"


def description_from_dict(data: dict, source: str = "<dict>", base_dir: Path | None = None) -> Description:
    """Validate a robot given as a dict (the parsed TOML) and build it."""
    try:
        spec = RobotFile.model_validate(data)
    except ValidationError as err:
        refuse_other_kind(data, "robot", source)
        raise ModelError(format_validation_error(source, err)) from None
    bodies: dict[str, PhysicalBody] = {}
    for k, b in enumerate(spec.bodies):
        if b.name in bodies:
            raise ModelError(f"{source}: bodies[{k}].name: body name '{b.name}' is used twice")
        attach = beam_attachments(spec, b.name, b.length) if b.type == "beam" else ()
        bodies[b.name] = physical_body(b, source, k, base_dir, attach)
    names = set()
    for k, j in enumerate(spec.joints):
        subs = [(f"joints[{k}].name", j.name)]
        subs += [(f"joints[{k}].axes[{a}].name", ax.name) for a, ax in enumerate(getattr(j, "axes", []))]
        for key, name in subs:
            if name in names:
                raise ModelError(f"{source}: {key}: joint name '{name}' is used twice")
            names.add(name)
    tree = expand_tree(spec, bodies, source)
    index = {t.name: n for n, t in enumerate(tree)}
    loads = []
    for k, ld in enumerate(spec.loads):
        if ld.body not in index:
            raise ModelError(f"{source}: loads[{k}].body: {_unknown_load_body(spec, ld.body, index)}")
        marker: Marker = tree[index[ld.body]].body.marker(ld.at, f"{source}: loads[{k}].at")
        loads.append((index[ld.body], marker, np.asarray(ld.force, float), np.asarray(ld.torque, float)))
    arrays, ql, vl = compile_arrays(tree, spec.gravity, loads)
    return Description(spec, source, bodies, tree, arrays, ql, vl)


def read_toml(path) -> tuple[dict, str]:
    """Parsed content and text of a TOML file; ModelError naming the file if it is missing
    or not valid TOML."""
    path = Path(path)
    if not path.exists():
        raise ModelError(f"{path}: file not found")
    if path.is_dir():
        raise ModelError(f"{path}: is a directory, not a TOML file")
    if path.suffix.lower() in (".csv", ".tsv"):
        raise ModelError(f"{path}: a {path.suffix[1:].upper()} file (a table or a record), not a TOML file")
    if not path.is_file():  # a pipe or a device: reading it could block or never end
        raise ModelError(f"{path}: not a regular file (a pipe, socket or device); give a TOML file")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as err:
        with open(path, "rb") as f:
            head = f.read(8)
        if head.startswith((b"\x89HDF", b"CDF\x01", b"CDF\x02")):
            raise ModelError(f"{path}: a NetCDF file (a flexspace result?), not a TOML file; read results with "
                             f"flexspace plot / view or flexspace.load_result") from None
        raise ModelError(f"{path}: not a text file (UTF-8 expected: {err.reason} at byte {err.start})") from None
    except OSError as err:
        raise ModelError(f"{path}: cannot be read ({err.strerror or err})") from None
    text = text.removeprefix("\ufeff")  # a UTF-8 byte-order mark (Windows editors write one): not TOML, harmless
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ModelError(f"{path}: TOML syntax error: {err}") from None
    except RecursionError:
        raise ModelError(f"{path}: arrays or tables nested too deeply to read (hundreds of levels)") from None
    if not data:
        raise ModelError(f"{path}: the file is empty (no TOML keys)")
    return data, text


def load_description(path) -> Description:
    """Read, validate and build the robot file at ``path``."""
    path = Path(path)
    return description_from_dict(read_toml(path)[0], str(path), path.parent)


__all__ = ["Description", "ModelError", "load_description", "description_from_dict", "preset_path", "read_toml"]
