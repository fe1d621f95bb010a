"""Scenario files (TOML, validated like robots): a robot, changes to it, an initial state,
inputs (torques or a controller with its trajectory), the integrator, and variants.

See docs/scenarios.md. ``load_scenario(path)`` validates; ``run_scenario(sc)`` runs every
variant and returns their results.
"""

from __future__ import annotations

import time
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

import re

import numpy as np
from pydantic import Field, ValidationError, model_validator

from flexspace.io.atomic import safe_name
from flexspace.simulation import control
from flexspace.simulation import trajectory
from flexspace.simulation.driver import (FIXED_STEP_METHODS, METHOD_READS, MAX_KINK_SUBSTEPS, _prescribed_path, MIN_RTOL,
                                         check_memory, check_motion_coordinate, check_multiple, check_timing,
                                         integrated_coordinates, simulate)
from flexspace.simulation.integrate import _METHODS_ADAPTIVE, SineInput
from flexspace.model import ModelError, format_validation_error, preset_path, read_toml, refuse_other_kind
from flexspace.model.overrides import apply_overrides, is_friction_key, rigid_joints  # noqa: F401 (their home before 0.2)
from flexspace.model.compiled import FREE, REVOLUTE
from flexspace.model.schema import MAX_ANGLE_DEG, MAX_MAGNITUDE, AngleDeg, PathText, Strict
from flexspace.robot import Robot, check_vector, is_urdf, robot_from_dict


_Strict = Strict  # the one schema configuration (model/schema.py): no unknown keys, no NaN or inf anywhere
Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
_CONTROL_DT = {"paper": 0.05, "realisable": 0.001, "pd": 0.05}  # the controllers' defaults (control.py)


class Integrator(_Strict):
    method: Literal[FIXED_STEP_METHODS + _METHODS_ADAPTIVE] = "rk4"
    dt: float = Field(5e-4, gt=0, description="s")
    sample_dt: float = Field(0.01, gt=0, description="s")
    friction: Literal["auto", "implicit", "lagged", "off"] = "auto"
    rtol: float = Field(1e-9, gt=0)
    atol: float = Field(1e-11, gt=0)
    kink_substeps: int = Field(1, ge=1, le=MAX_KINK_SUBSTEPS, description="RK4: substeps for a step that crosses a kink of the friction "
                                                   "torque (adams STEP joins, load components through zero); 1 = off")
    rho_inf: float = Field(0.8, ge=0.0, le=1.0, description="implicit: spectral radius at infinity (1: no numerical "
                                                          "damping, the trapezoidal rule; 0: the most)")
    newton_tol: float = Field(1e-6, gt=0, lt=1, description="implicit: Newton tolerance relative to the accelerations")
    error_tol: float = Field(0.0, ge=0, description="implicit: local error (rad or m) above which a step is redone in "
                                                    "substeps; 0 = off")
    newton_matrix: Literal["auto", "structural", "differences"] = Field(
        "auto", description="implicit: the iteration matrix (docs/integrators.md)")
    stick_events: bool = Field(True, description="implicit: locate stick-slip events (a slip rate through zero, a "
                                                 "held joint at mu_s L) inside the step; false: stop joints at step "
                                                 "starts (first order)")


class TrajectorySpec(_Strict):
    kind: Literal["quintic", "septic", "cubic", "trapezoidal"] = "quintic"
    duration: float = Field(ge=trajectory.T_MIN, le=trajectory.T_MAX, description="t_e, s")
    targets: list[Annotated[float, Field(ge=-np.radians(MAX_ANGLE_DEG), le=np.radians(MAX_ANGLE_DEG))]] | None = \
        Field(None, description="joint targets, rad (at most ten turns)")
    targets_deg: list[AngleDeg] | None = None

    @model_validator(mode="after")
    def _one(self):
        if (self.targets is None) == (self.targets_deg is None):
            raise ValueError("give exactly one of 'targets' (rad) and 'targets_deg'")
        return self

    def goal(self) -> np.ndarray:
        return np.asarray(self.targets) if self.targets is not None else np.radians(self.targets_deg)


class ControllerSpec(_Strict):
    type: Literal["paper", "realisable", "pd"]
    control_dt: float | None = Field(None, gt=0, description="s; default per controller")
    controlled: Annotated[list[Literal["base", "joints", "modes"]], Field(min_length=1)] = ["base", "joints"]

    @model_validator(mode="after")
    def _once(self):
        twice = sorted({g for g in self.controlled if self.controlled.count(g) > 1})
        if twice:
            raise ValueError(f"controlled: group '{twice[0]}' is given twice; give each group once")
        return self
    gains: dict[str, Annotated[list[Annotated[float, Field(ge=0)]], Field(min_length=2, max_length=2)]] = {}
    friction_compensation: bool = True
    kp: Annotated[float, Field(ge=0)] | list[Annotated[float, Field(ge=0)]] | None = None
    kd: Annotated[float, Field(ge=0)] | list[Annotated[float, Field(ge=0)]] | None = None
    reaction_wheel: bool = False

    @model_validator(mode="after")
    def _used(self):
        reads = {"paper": {"gains", "controlled", "friction_compensation"},
                 "realisable": {"kp", "kd", "friction_compensation", "reaction_wheel"}, "pd": {"kp", "kd"}}[self.type]
        unused = sorted(self.model_fields_set - reads - {"type", "control_dt"})
        if unused:
            raise ValueError(f"'{unused[0]}' is not used by the '{self.type}' controller (it reads: "
                             f"{', '.join(sorted(reads | {'control_dt'}))}); remove it or change 'type'")
        return self


class Inputs(_Strict):
    type: Literal["none", "constant", "sine", "table", "controller"] = "none"
    joint_torques: list[float] | None = Field(None, description="N m per joint (drive torques)")
    base_force: Vec3 = [0.0, 0.0, 0.0]
    base_torque: Vec3 = [0.0, 0.0, 0.0]
    frequency_hz: float = Field(1.0, gt=0, description="Hz (a sine of 0 Hz is a constant: type 'constant')")
    phase_deg: AngleDeg = 0.0
    table: PathText | None = Field(None, description="CSV file: t, then one column per joint (N m)")
    interpolation: Literal["linear", "cubic", "hold"] = Field(
        "linear", description="of the table between its times; evaluated at every integrator stage")
    controller: ControllerSpec | None = None
    trajectory: TrajectorySpec | None = None

    @model_validator(mode="after")
    def _complete(self):
        uses = {"none": set(), "constant": {"joint_torques", "base_force", "base_torque"},
                "sine": {"joint_torques", "base_force", "base_torque", "frequency_hz", "phase_deg"},
                "table": {"table", "interpolation"}, "controller": {"controller", "trajectory"}}[self.type]
        unused = sorted(self.model_fields_set - uses - {"type"})
        if unused:
            raise ValueError(f"'{unused[0]}' is not used by inputs of type '{self.type}' (it reads: "
                             f"{', '.join(sorted(uses)) or 'nothing'}); remove it or change 'type'")
        if self.type in ("constant", "sine") and self.joint_torques is None:
            raise ValueError(f"inputs of type '{self.type}' need 'joint_torques'")
        if self.type == "table" and not self.table:
            raise ValueError("inputs of type 'table' need 'table' (a CSV file)")
        if self.type == "controller" and (self.controller is None or self.trajectory is None):
            raise ValueError("inputs of type 'controller' need [inputs.controller] and [inputs.trajectory]")
        return self


class MotionSpec(_Strict):
    """A coordinate that follows a path exactly (prescribed motion; docs/motion-and-inputs.md)."""

    coordinate: str = Field(min_length=1, description="a v label: a revolute joint, base.vx/vy/vz, a modal coordinate")
    type: Literal["ramp", "quintic", "table"]
    rate: float | None = Field(None, description="ramp: the final rate (rad/s or m/s)")
    t_ramp: float | None = Field(None, gt=0, description="ramp: the spin-up time (s)")
    start: float = Field(0.0, description="the value at t = 0 (rad or m)")
    goal: float | None = Field(None, description="quintic: the value at the end (rad or m)")
    duration: float | None = Field(None, gt=0, description="quintic: its length (s)")
    table: PathText | None = Field(None, description="table: CSV file of t (s), value (rad or m); C2 cubic spline")

    @model_validator(mode="after")
    def _complete(self):
        need = {"ramp": ("rate", "t_ramp", "start"), "quintic": ("goal", "duration", "start"),
                "table": ("table",)}[self.type]  # a table starts where its first row says
        unused = sorted(self.model_fields_set - set(need) - {"coordinate", "type"})
        if unused:
            raise ValueError(f"'{unused[0]}' is not used by a motion of type '{self.type}' (it reads: "
                             f"{', '.join(need)}); remove it or change 'type'")
        missing = [k for k in need if getattr(self, k) is None]
        if missing:
            raise ValueError(f"a motion of type '{self.type}' needs {', '.join(missing)}")
        return self


class Initial(_Strict):
    q: dict[str, float] = Field({}, description="by q label; a key ending in _deg is in degrees")
    v: dict[str, float] = Field({}, description="by v label; _deg: deg/s")


class Variant(_Strict):
    name: str
    description: str = ""
    overrides: dict[str, Any] = {}
    joints: Literal["as_is", "rigid"] = "as_is"
    friction: Literal["auto", "implicit", "lagged", "off"] | None = None
    controller: ControllerSpec | None = None


class ScenarioFile(_Strict):
    name: str
    description: str = ""
    robot: Annotated[PathText, Field(min_length=1)] = "paper"
    overlay: Annotated[PathText, Field(min_length=1)] | None = Field(None, description="the URDF robot's overlay file")
    overrides: dict[str, Any] = {}
    duration: float = Field(gt=0, description="s")
    initial: Initial = Initial()
    inputs: Inputs = Inputs()
    motion: list[MotionSpec] = Field([], description="prescribed coordinates, [[motion]] tables")
    integrator: Integrator = Integrator()
    variants: list[Variant] = []
    figures: list[Literal["fig08", "fig09", "fig10", "fig11", "fig12", "fig13", "fig14", "fig15"]] = Field(
        [], description="the paper's figures this scenario reproduces (the demo draws them)")
    animation: bool = Field(False, description="run: also write the GIF of the run (plot --animate)")


@dataclass
class Scenario:
    """A validated scenario: its content, its source text and where it came from."""

    spec: ScenarioFile
    source: str
    text: str
    base_dir: Path | None = None


@dataclass
class Run:
    """One variant of a scenario after it ran."""

    scenario: Scenario
    variant: str
    robot: Robot
    robot_dict: dict
    result: Any
    wall_time: float
    controller: Any = None
    trajectory: Any = None
    extra: dict = field(default_factory=dict)


def scenario_path(name: str) -> Path:
    """Path of the packaged scenario ``name`` (e.g. ``"paper-4.2-friction"``)."""
    ref = resources.files("flexspace") / "scenarios" / f"{name}.toml"
    if not ref.is_file():
        avail = sorted(p.name.removesuffix(".toml") for p in (resources.files("flexspace") / "scenarios").iterdir()
                       if p.name.endswith(".toml"))
        raise ModelError(f"unknown scenario '{name}' (packaged: {', '.join(avail)})")
    return Path(str(ref))


def packaged_scenarios() -> list[str]:
    return sorted(p.name.removesuffix(".toml") for p in (resources.files("flexspace") / "scenarios").iterdir()
                  if p.name.endswith(".toml"))


def input_files(sc: Scenario) -> list[Path]:
    """The files a scenario reads: the scenario itself, its input table and motion tables (the
    robot file too when it is a path), for the check that no output lands on one of them."""
    out = [Path(sc.source)]
    names = [sc.spec.inputs.table] + [m.table for m in sc.spec.motion] + [sc.spec.robot, sc.spec.overlay]
    for name in names:
        if not name:
            continue
        p = Path(name)
        if not p.is_absolute() and sc.base_dir is not None:
            p = sc.base_dir / p
        out.append(p)
    return out


_ARRAYS_OF_TABLES = ("motion", "variants")  # [[motion]], [[variants]]
_TABLES = ("initial", "inputs", "integrator")  # [initial], [inputs], [integrator]


def _precheck(data, source: str) -> None:
    """ModelError for the TOML shapes of plausible mistakes, in the user's words: ``[motion]`` for
    ``[[motion]]`` (and the reverse), unquoted dotted keys (``joints.hub.stiffness = 1`` in an
    ``overrides`` table is a nested table in TOML), and a text or a boolean as an initial value."""
    if not isinstance(data, dict):
        return
    for key in _ARRAYS_OF_TABLES:
        if isinstance(data.get(key), dict):
            raise ModelError(f"{source}: {key}: a single table ([{key}]); write [[{key}]] (an array of tables, one "
                             f"per entry) or {key} = [{{...}}]")
    for key in _TABLES:
        if isinstance(data.get(key), list):
            raise ModelError(f"{source}: {key}: an array of tables ([[{key}]]); write [{key}] (one table)")
    where = [("overrides", data.get("overrides"))]
    if isinstance(data.get("variants"), list):
        where += [(f"variants[{k}].overrides", v.get("overrides")) for k, v in enumerate(data["variants"])
                  if isinstance(v, dict)]
    for name, ovr in where:
        if isinstance(ovr, dict):
            for k, v in ovr.items():
                if isinstance(v, dict):
                    inner = next(iter(v), "")
                    raise ModelError(f"{source}: {name}.{k}: a table, not a value: TOML reads an unquoted dotted key "
                                     f"as nested tables; quote the whole key (\"{k}.{inner}...\" = value)")
    init = data.get("initial")
    if isinstance(init, dict):
        for what in ("q", "v"):
            vals = init.get(what)
            if not isinstance(vals, dict):
                continue
            for k, v in vals.items():
                if isinstance(v, dict):
                    inner = next(iter(v), "")
                    raise ModelError(f"{source}: initial.{what}.{k}: a table, not a number: TOML reads an unquoted "
                                     f"dotted label as nested tables; quote it (\"{k}.{inner}\" = value)")
                if isinstance(v, bool):
                    raise ModelError(f"{source}: initial.{what}: expected a number, got a boolean (at '{k}')")
                if isinstance(v, str):
                    raise ModelError(f"{source}: initial.{what}: Input should be a valid number, not the text {v!r} "
                                     f"(at '{k}')")


def scenario_from_dict(data: dict, source: str = "<dict>", text: str = "", base_dir: Path | None = None) -> Scenario:
    _precheck(data, source)
    try:
        spec = ScenarioFile.model_validate(data)
    except ValidationError as err:
        refuse_other_kind(data, "scenario", source)
        raise ModelError(format_validation_error(source, err)) from None
    names = [v.name for v in spec.variants]
    if len(set(names)) != len(names):
        raise ModelError(f"{source}: variants: names must be distinct")
    folded = [n.casefold() for n in names]
    if len(set(folded)) != len(folded):
        a = next(n for k, n in enumerate(names) if folded.index(n.casefold()) != k)
        raise ModelError(f"{source}: variants: '{a}' and '{names[folded.index(a.casefold())]}' differ only in case; "
                         "their files would be one on a case-insensitive file system: name them apart")
    check_scenario(spec, source)
    return Scenario(spec, source, text, base_dir)


def check_scenario(spec: ScenarioFile, source: str) -> None:
    """The rules across keys: names usable as file names, the timing rules of the integrator
    (driver.check_timing) and control cycles that are whole multiples of dt."""
    safe_name(spec.name, f"{source}: name")
    twice = sorted({f for f in spec.figures if spec.figures.count(f) > 1})
    if twice:
        raise ModelError(f"{source}: figures: '{twice[0]}' is given twice (a typo for another figure?); give each once")
    for k, v in enumerate(spec.variants):
        safe_name(v.name, f"{source}: variants[{k}].name")
    it = spec.integrator
    method_keys = {"kink_substeps", "rho_inf", "newton_tol", "error_tol", "newton_matrix", "stick_events", "rtol", "atol",
                   "dt"}
    own = set(METHOD_READS.get(it.method, ("rtol", "atol"))) & method_keys  # (simulate's rule, on the file's keys)
    for key in sorted(it.model_fields_set & (method_keys - own)):
        raise ModelError(f"{source}: integrator.{key}: not used by method '{it.method}' (it reads "
                         f"{', '.join(sorted(own))}); remove it or change integrator.method")
    if "stick_events" in it.model_fields_set:  # events (located or not) need the friction loop solved
        for key, fr in [("integrator.friction", it.friction)] + [(f"variants[{k}].friction", v.friction)
                                                                  for k, v in enumerate(spec.variants)]:
            if fr in ("lagged", "off"):
                raise ModelError(f"{source}: integrator.stick_events = {str(it.stick_events).lower()}: {key} = "
                                 f"'{fr}' has no stick-slip events to locate or skip (they need the friction loop "
                                 "solved, friction 'implicit' or 'auto'); leave stick_events out")
    seen = {}
    for k, v in enumerate(spec.variants):  # a variant that repeats another runs the same thing twice
        what = repr(_same_value(v.model_dump(exclude={"name", "description"})))  # (3 and 3.0 are one value)
        if what in seen:
            raise ModelError(f"{source}: variants[{k}] ('{v.name}') is the same run as variants[{seen[what]}] "
                             f"('{spec.variants[seen[what]].name}'): they differ only in name; remove one or change it")
        seen[what] = k
    if it.method not in FIXED_STEP_METHODS and it.rtol < MIN_RTOL:
        raise ModelError(f"{source}: integrator.rtol: {it.rtol:g} is below what SciPy's {it.method} can hold "
                         f"({MIN_RTOL:.3g}, 100 machine epsilons; it would raise it without a word)")
    if spec.motion and it.method != "rk4":
        raise ModelError(f"{source}: motion: prescribed motion runs with integrator.method = 'rk4', not "
                         f"'{it.method}'")
    if spec.inputs.type == "table" and it.method not in FIXED_STEP_METHODS:
        raise ModelError(f"{source}: inputs.table: input tables run with integrator.method = 'rk4', 'implicit' or 'radau3', "
                         f"not '{it.method}'")
    for k, v in enumerate(spec.variants):
        if v.controller is not None and spec.inputs.type != "controller":
            raise ModelError(f"{source}: variants[{k}].controller: the scenario's inputs are of type "
                             f"'{spec.inputs.type}'; a variant's controller replaces [inputs.controller] and needs "
                             "inputs of type 'controller' (with [inputs.trajectory])")
    try:
        if it.method in FIXED_STEP_METHODS:
            check_timing(spec.duration, it.dt, it.sample_dt, ("duration", "integrator.dt", "integrator.sample_dt"))
            ctrls = [("inputs.controller", spec.inputs.controller)]
            ctrls += [(f"variants[{k}].controller", v.controller) for k, v in enumerate(spec.variants)]
            if spec.inputs.type == "controller":
                for key, c in ctrls:
                    if c is not None:
                        cdt = c.control_dt if c.control_dt is not None else _CONTROL_DT[c.type]
                        what = f"{key}.control_dt" + ("" if c.control_dt is not None else f" (default {cdt} s)")
                        check_multiple(what, cdt, "integrator.dt", it.dt)
                        if cdt > spec.duration * (1 + 1e-9):
                            raise ModelError(f"{what}: {cdt:g} s is longer than the run (duration = "
                                             f"{spec.duration:g} s): the controller would act once")
            if spec.inputs.type == "sine" and spec.inputs.frequency_hz * it.dt >= 0.5:
                raise ModelError(f"inputs.frequency_hz: {spec.inputs.frequency_hz:g} Hz is at or above the step's "
                                 f"Nyquist frequency 1 / (2 integrator.dt) = {0.5 / it.dt:g} Hz: the run cannot "
                                 "follow it")
        else:
            if it.sample_dt > spec.duration * (1 + 1e-9):
                raise ModelError(f"integrator.sample_dt: {it.sample_dt:g} s is longer than the run (duration = "
                                 f"{spec.duration:g} s)")
            check_multiple("duration", spec.duration, "integrator.sample_dt", it.sample_dt)  # (the end is a sample)
            for key, fr in [("integrator.friction", it.friction)] + [(f"variants[{k}].friction", v.friction)
                                                                     for k, v in enumerate(spec.variants)]:
                if fr in ("implicit", "lagged"):
                    raise ModelError(f"{key}: '{fr}': the adaptive method '{it.method}' runs without friction; "
                                     "use integrator.method = 'rk4', 'implicit' or 'radau3', or friction = 'off'")
    except ModelError as err:
        raise ModelError(f"{source}: {err}") from None


def _same_value(x):
    """``x`` with every number a float (booleans kept) and tables in key order: equal runs compare equal
    (``modes_y = 3`` and ``3.0`` override to the same robot)."""
    if isinstance(x, dict):
        return {k: _same_value(x[k]) for k in sorted(x)}
    if isinstance(x, (list, tuple)):
        return [_same_value(e) for e in x]
    if isinstance(x, (int, float)) and not isinstance(x, bool):
        return float(x)
    return x


def load_scenario(path) -> Scenario:
    """Read and validate a scenario file (a path, or the name of a packaged scenario)."""
    if not isinstance(path, (str, Path)):
        raise ModelError(f"load_scenario: a scenario file's path or a packaged scenario's name, not "
                         f"{type(path).__name__}")
    p = Path(path)
    if not p.exists() and not str(path).endswith(".toml"):
        p = scenario_path(str(path))
    _regular(p, str(p))
    data, text = read_toml(p)
    return scenario_from_dict(data, str(p), text, p.parent)


def _regular(path: Path, where: str) -> None:
    """ModelError for a path that exists but is not a regular file or directory (a FIFO blocks a read,
    /dev/zero never ends)."""
    if path.exists() and not path.is_file() and not path.is_dir():
        raise ModelError(f"{where}: is not a regular file (a pipe or a device); give a TOML file")


# ---------------------------------------------------------------------------------- robot
def robot_dict(sc: Scenario) -> dict:
    """The scenario's robot file content (preset name or path relative to the scenario)."""
    name = sc.spec.robot
    path = Path(name)
    if not path.is_absolute() and sc.base_dir is not None and (sc.base_dir / path).exists():
        path = sc.base_dir / path
    if path.is_dir():
        raise ModelError(f"{sc.source}: robot: '{name}' is a directory, not a robot file")
    if path.exists() and not path.is_file():
        raise ModelError(f"{sc.source}: robot: '{name}' is not a regular file (a pipe or a device)")
    if is_urdf(path):  # a URDF robot, made flexible by its overlay (docs/urdf.md)
        from flexspace.model.urdf import urdf_robot_dict

        if not path.exists():
            raise ModelError(f"{sc.source}: robot: URDF file '{name}' not found")
        overlay = None
        if sc.spec.overlay is not None:
            overlay = Path(sc.spec.overlay)
            if not overlay.is_absolute() and sc.base_dir is not None:
                overlay = sc.base_dir / overlay
            if not overlay.is_file():
                raise ModelError(f"{sc.source}: overlay: overlay file '{sc.spec.overlay}' not found")
        try:
            return urdf_robot_dict(path, overlay)[0], path
        except ModelError as err:
            raise ModelError(f"{sc.source}: robot: {err}") from None
    if sc.spec.overlay is not None:
        raise ModelError(f"{sc.source}: overlay: an overlay is for a URDF robot (robot = 'arm.urdf'); robot "
                         f"'{name}' is a flexspace robot file, which says it all itself")
    if not path.exists():
        if name.endswith(".toml") or "/" in name or "\\" in name:
            where = f" (relative to {sc.base_dir})" if sc.base_dir is not None and not path.is_absolute() else ""
            raise ModelError(f"{sc.source}: robot: robot file '{name}' not found{where}")
        try:
            path = preset_path(name)
        except ModelError as err:
            raise ModelError(f"{sc.source}: robot: {err} (or give a robot file ending in .toml)") from None
    return read_toml(path)[0], path


def initial_state(robot: Robot, init: Initial, source: str):
    q, v = robot.neutral(), np.zeros(robot.nv)
    m = robot.model
    angles = {"q": set(), "v": set()}  # the coordinates that are angles (rad) or angular rates (rad/s)
    for i in range(m.parent.size):
        if m.jtype[i] == REVOLUTE:
            angles["q"].update(range(int(m.qstart[i]), int(m.qstart[i] + m.nj[i])))
            angles["v"].update(range(int(m.vstart[i]), int(m.vstart[i] + m.nj[i])))
        elif m.jtype[i] == FREE:
            angles["v"].update(range(int(m.vstart[i]) + 3, int(m.vstart[i]) + 6))
    for store, labels, values, what in ((q, robot.q_labels, init.q, "q"), (v, robot.v_labels, init.v, "v")):
        given = {}
        for key, val in values.items():
            lab, scale = (key[:-4], np.pi / 180) if key.endswith("_deg") else (key, 1.0)
            if lab not in labels:
                raise ModelError(f"{source}: initial.{what}.'{key}': unknown coordinate '{lab}' "
                                 f"(labels: {', '.join(labels)})")
            if scale != 1.0 and labels.index(lab) not in angles[what]:
                raise ModelError(f"{source}: initial.{what}.'{key}': '{lab}' is not an angle"
                                 f"{' or an angular rate' if what == 'v' else ''} (a length, a modal coordinate "
                                 "or a quaternion part): give it without _deg, in SI units")
            if what == "q" and labels.index(lab) in angles["q"] and not abs(val * scale) <= np.radians(MAX_ANGLE_DEG):
                raise ModelError(f"{source}: initial.q.'{key}': {val:g} {'degrees' if scale != 1.0 else 'rad'} is "
                                 f"more than {MAX_ANGLE_DEG:g} degrees (ten turns): a typo, not a pose")
            if lab in given:
                raise ModelError(f"{source}: initial.{what}.'{key}': coordinate '{lab}' is also given as "
                                 f"'{given[lab]}'; give it once")
            given[lab] = key
            store[labels.index(lab)] = val * scale
    try:
        check_vector(q, robot.nq, "q", robot.q_labels, robot._quaternions, unit=True)
    except ModelError as err:
        raise ModelError(f"{source}: initial.q: {str(err).split(': ', 1)[1]}") from None
    return q, v


def _inputs(robot: Robot, inp: Inputs, ctrl: ControllerSpec | None, q0, source: str, base_dir, duration=None):
    """The simulate() input and, for a controller, the controller and its trajectory."""
    nj = len(robot.joints)
    B = robot.joint_actuation()

    def base_part():
        u = np.zeros(robot.nv)
        if robot.has_free_base:
            u[0:3], u[3:6] = inp.base_force, inp.base_torque
        else:
            for key in ("base_force", "base_torque"):
                if any(getattr(inp, key)):
                    raise ModelError(f"{source}: inputs.{key}: the robot has no free base (its root joint is not "
                                     "'free'); a base thrust would act on nothing")
        return u

    if inp.type in ("constant", "sine"):
        if len(inp.joint_torques) != nj:
            raise ModelError(f"{source}: inputs.joint_torques: {len(inp.joint_torques)} values for {nj} joints")
        tau = B @ np.asarray(inp.joint_torques, float)
        if inp.type == "constant":
            return SineInput(tau + base_part()), None, None
        return SineInput(base_part(), tau, 2 * np.pi * inp.frequency_hz, np.radians(inp.phase_deg)), None, None
    if inp.type == "table":
        path = Path(inp.table)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        tab = read_table(path, nj, f"{source}: inputs.table", duration, names=[(j.name,) for j in robot.joints],
                         known=_column_names(robot))
        from flexspace.simulation import inputs as time_tables

        # evaluated at every stage (a held callable would be first order); ends held as before
        return time_tables.table(tab[:, 0], tab[:, 1:] @ B.T + base_part()[None, :], inp.interpolation), None, None
    if inp.type == "controller":
        c = ctrl or inp.controller
        goal = inp.trajectory.goal()
        if goal.size != nj:
            which = "targets_deg" if inp.trajectory.targets_deg is not None else "targets"
            raise ModelError(f"{source}: inputs.trajectory.{which}: {goal.size} values for {nj} joints "
                             f"({', '.join(j.name for j in robot.joints)}); give one target per joint")
        tr = trajectory.make(inp.trajectory.kind, robot.joint_angles(q0), goal, inp.trajectory.duration)
        key = "inputs.controller" if ctrl is None else "controller"  # prepare() names the variant
        if c.friction_compensation and "friction_compensation" in c.model_fields_set and not robot.model.fr_body.size:
            raise ModelError(f"{source}: {key}.friction_compensation = true: the robot has no friction joints, there "
                             "is no friction to compensate; leave it out")
        try:
            kw = {}
            if c.control_dt is not None:
                kw["control_dt"] = c.control_dt
            if c.type == "paper":
                ctl = control.PaperComputedTorque(robot, tr, gains={k: tuple(v) for k, v in c.gains.items()},
                                                  controlled=tuple(c.controlled),
                                                  friction_compensation=c.friction_compensation, **kw)
            elif c.type == "realisable":
                if c.kp is not None:
                    kw["kp"] = c.kp
                if c.kd is not None:
                    kw["kd"] = c.kd
                ctl = control.RealisableComputedTorque(robot, tr, friction_compensation=c.friction_compensation,
                                                       reaction_wheel=c.reaction_wheel, **kw)
            else:
                ctl = control.JointPD(robot, tr, kp=c.kp if c.kp is not None else 200.0,
                                      kd=c.kd if c.kd is not None else 100.0, **kw)
            if "controlled" in c.model_fields_set:  # asked for by name: a group with nothing to act on is a mistake
                for group in c.controlled:
                    parts = {"base": ("base_translation", "base_rotation"), "joints": ("motor",), "modes": ("modes",)}
                    if not any(getattr(ctl.groups, p) for p in parts[group]):
                        raise ModelError(f"controlled: {group!r}: this robot has no {group} coordinates "
                                         f"({'a fixed base' if group == 'base' else 'rigid links'}); leave it out")
        except ModelError as err:  # the controller names its argument; the file and key are ours
            raise ModelError(f"{source}: {key}.{err}") from None
        return ctl, ctl, tr
    return None, None, None


# a number as a CSV file writes it: Python's float() also reads '1_0' (10), which no spreadsheet writes
_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


def _float(text: str) -> float:
    """``text`` as a number (ValueError if it is none; 'nan' and 'inf' are read, for the finite check to name)."""
    t = text.strip()
    if not (_NUMBER.match(t) or t.lower().lstrip("+-") in ("nan", "inf", "infinity")):
        raise ValueError(f"not a number: {text!r}")
    return float(t)


def _is_number(text: str) -> bool:
    try:
        _float(text)
        return True
    except ValueError:
        return False


TORQUE_UNITS = ("N m", "Nm", "N*m", "N.m")


def _header_units(fields: list, where: str, path: Path, n: int, value_units, names=None, known=()) -> None:
    """A header's units in brackets ('t [s]', 'joint1 [N m]'): the time in s, the values in ``value_units``;
    another unit (ms, deg, kN m) would be read as SI without a word. Columns are read by position:
    ``names`` (what column c + 1 holds) against ``known`` (every joint name and coordinate label of the
    robot): a column headed with another of them would put its values on the wrong joint."""
    for c, f in enumerate(fields):
        head = re.sub(r"\[[^\]]*\]", "", f).strip()
        if c > 0 and names is not None and head in known and head not in names[c - 1]:
            raise ModelError(f"{where}: '{path}' line {n}, column {c + 1}: headed {head!r}, but it is read as "
                             f"{names[c - 1][0]} (columns are read by position: t, then "
                             f"{', '.join(nm[0] for nm in names)}); reorder the columns to match")
        if c > 0 and re.sub(r"\[[^\]]*\]", "", f).strip().lower() in ("t", "time"):  # read by position, not by name
            raise ModelError(f"{where}: '{path}' line {n}, column {c + 1}: {f.strip()!r}: the time is the first column "
                             f"of a table (t, then the values); the first column would be read as the times")
        m = re.search(r"\[([^\]]*)\]", f)
        if m is None:
            continue
        unit, allowed = m.group(1).strip(), (("s",) if c == 0 else value_units)
        if unit not in allowed:
            raise ModelError(f"{where}: '{path}' line {n}, column {c + 1}: {f.strip()!r}: unit [{unit}] is not "
                             f"{' or '.join(allowed)} (tables are in SI units: times in s"
                             + (", angles in rad" if "rad" in value_units else ", torques in N m") + ")")


def _column_names(robot) -> set:
    """Every name a table's header might use for one of the robot's channels: joints and coordinates."""
    return {j.name for j in robot.joints} | set(robot.v_labels) | set(robot.q_labels)


def read_table(path: Path, nj: int, where: str, duration: float | None = None,
               value_units=TORQUE_UNITS, names=None, known=()) -> np.ndarray:
    """A torque table: rows ``t, tau_1 .. tau_nj``; finite numbers, at least two rows, times strictly
    increasing and, with ``duration``, overlapping the run ``[0, duration]``; ModelError naming the
    file and the line otherwise. ``names``/``known``: the header's column names checked
    (:func:`_header_units`; each entry of ``names`` a tuple of the names that column may carry)."""
    if path.is_dir():
        raise ModelError(f"{where}: '{path}' is a directory, not a CSV file")
    if path.exists() and not path.is_file():  # a FIFO would block the read, a device never end
        raise ModelError(f"{where}: '{path}' is not a regular file (a pipe or a device); give a CSV file")
    if not path.is_file():
        raise ModelError(f"{where}: file '{path}' not found")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise ModelError(f"{where}: '{path}' is not a text (UTF-8) CSV file") from None
    except OSError as err:
        raise ModelError(f"{where}: '{path}' cannot be read ({err.strerror or err})") from None
    from flexspace.io.records import _toml_table

    if _toml_table(text):  # a scenario or robot file given as the table: its first line is no row of numbers
        raise ModelError(f"{where}: '{path}' is a TOML file (a scenario or robot file?), not a CSV table (t, then the "
                         "values, comma-separated)")
    want = (f"t, then {nj} joint torque{'s' if nj != 1 else ''}" if value_units == TORQUE_UNITS else
            f"t, then the path's value in {' or '.join(value_units)}")
    rows, lines = [], []  # the numbers, and each row's line in the file (1-based, as an editor shows)
    for n, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        fields = [f.strip() for f in line.split(",")]
        if len(fields) != nj + 1:
            raise ModelError(f"{where}: '{path}' line {n}: {len(fields)} comma-separated fields, expected {nj + 1} "
                             f"({want})")
        try:
            rows.append([_float(f) for f in fields])
        except ValueError:
            if not rows and not lines and not _is_number(fields[0]):  # a header line (t, joint names) first
                _header_units(fields, where, path, n, value_units, names, known)
                lines.append(None)
                continue
            col = next(k for k, f in enumerate(fields) if not _is_number(f))
            raise ModelError(f"{where}: '{path}' line {n}, column {col + 1}: {fields[col][:40]!r} is not a number") from None
        lines.append(n)
    lines = [n for n in lines if n is not None]
    if not rows:
        raise ModelError(f"{where}: '{path}' has no rows of numbers ({want} per row)")
    tab = np.array(rows)
    if tab.shape[0] < 2:
        raise ModelError(f"{where}: '{path}' needs at least two rows (times) to interpolate")
    bad = np.argwhere(~np.isfinite(tab))
    if bad.size:
        raise ModelError(f"{where}: '{path}' line {lines[bad[0][0]]}, column {bad[0][1] + 1}: not a finite number")
    big = np.argwhere(np.abs(tab) > MAX_MAGNITUDE)
    if big.size:
        r, c = big[0]
        raise ModelError(f"{where}: '{path}' line {lines[r]}, column {c + 1}: {tab[r, c]:g} is beyond the magnitude "
                         f"flexspace computes reliably ({MAX_MAGNITUDE:g}, SI units)")
    dec = np.flatnonzero(np.diff(tab[:, 0]) <= 0)
    if dec.size:
        raise ModelError(f"{where}: '{path}' line {lines[dec[0] + 1]}: times must increase strictly "
                         f"({tab[dec[0] + 1, 0]:g} after {tab[dec[0], 0]:g})")
    if duration is not None and (tab[0, 0] >= duration or tab[-1, 0] <= 0.0):  # it would act as one constant
        raise ModelError(f"{where}: '{path}' times {tab[0, 0]:g} to {tab[-1, 0]:g} s do not overlap the run "
                         f"(0 to {duration:g} s); times are in seconds")
    return tab


def _refuse_unused_friction_keys(overrides, off: bool, where: str) -> None:
    """A friction key overridden for runs that all have friction = 'off' changes nothing (a sweep refuses
    the same): ModelError naming it."""
    bad = [k for k in (overrides or {}) if is_friction_key(k)]
    if off and bad:
        raise ModelError(f"{where}: '{bad[0]}' is not used: the run has friction = 'off' (integrator.friction or the "
                         "variant's friction); remove it or turn friction on")


def prepare(sc: Scenario, variant: Variant | None = None, check: bool = True):
    """Robot, initial state, inputs and integrator settings of one variant; ``check``: also every
    argument of its run as simulate checks it (False for a caller that runs it at once, which checks)."""
    data, robot_path = robot_dict(sc)
    data = apply_overrides(data, sc.spec.overrides, sc.source)
    ctrl = None
    friction = sc.spec.integrator.friction
    if variant is not None:
        data = apply_overrides(data, variant.overrides, f"{sc.source}: variants '{variant.name}'")
        if variant.joints == "rigid":
            dropped = [k for k in variant.overrides if k.startswith("joints.")
                       and k.rsplit(".", 1)[-1] in ("stiffness", "damping", "flexible")]
            if dropped:  # rigid_joints would remove them without a word
                raise ModelError(f"{sc.source}: variants '{variant.name}'.overrides: '{dropped[0]}' is not used with "
                                 "joints = 'rigid' (every joint is made rigid); remove one or the other")
            axes = [ax for j in data.get("joints", []) for ax in (j.get("axes", []) if j.get("type") == "cardan" else
                                                                 [j] if j.get("type") == "revolute" else [])]
            if not any(ax.get("flexible") for ax in axes):
                raise ModelError(f"{sc.source}: variants '{variant.name}'.joints = 'rigid': the robot has no flexible "
                                 "joint to make rigid; leave it out")
            data = rigid_joints(data)
        friction = variant.friction or friction
        ctrl = variant.controller
        _refuse_unused_friction_keys(variant.overrides, friction == "off",
                                     f"{sc.source}: variants '{variant.name}'.overrides")
    _refuse_unused_friction_keys(sc.spec.overrides, all(
        ((v.friction if v is not None and v.friction else None) or sc.spec.integrator.friction) == "off"
        for v in (sc.spec.variants or [None])), f"{sc.source}: overrides")
    changed = bool(sc.spec.overrides or (variant is not None and (variant.overrides or variant.joints != "as_is")))
    by_variant = variant is not None and (variant.overrides or variant.joints != "as_is")
    how = (f" after the overrides of variant '{variant.name}'" if variant.overrides else
           f" with the rigid joints of variant '{variant.name}'") if by_variant else " after overrides"
    robot = robot_from_dict(data, f"{sc.source} (robot '{sc.spec.robot}'{how if changed else ''})",
                           base_dir=robot_path.parent)
    it = sc.spec.integrator
    if it.method not in FIXED_STEP_METHODS and friction == "auto" and robot.model.fr_body.size:
        names = list(getattr(robot, "friction_joint_names", []))
        raise ModelError(f"{sc.source}: integrator.method = '{it.method}': the SciPy methods run without friction, and "
                         f"the robot has friction joints{' (' + ', '.join(names) + ')' if names else ''}; set "
                         "integrator.friction = 'off' to run it without friction, or use method 'rk4', 'implicit' or 'radau3'")
    if it.method in FIXED_STEP_METHODS:
        n_samples = int(round(sc.spec.duration / it.sample_dt)) + 1
    else:
        n_samples = int(sc.spec.duration / it.sample_dt) + 2
    try:
        check_memory(robot, n_samples, "integrator.sample_dt")
    except ModelError as err:
        raise ModelError(f"{sc.source}: {err}") from None
    if friction in ("implicit", "lagged") and robot.model.fr_body.size == 0:
        key = f"variants '{variant.name}'.friction" if variant is not None and variant.friction else "integrator.friction"
        raise ModelError(f"{sc.source}: {key} = '{friction}': the robot has no friction joints (no joint has a "
                         "friction table); leave it out or use 'off'")
    try:
        q0, v0 = initial_state(robot, sc.spec.initial, sc.source)
        inputs, ctl, tr = _inputs(robot, sc.spec.inputs, ctrl, q0, sc.source, sc.base_dir, sc.spec.duration)
        if sc.spec.motion:  # checked before any run starts
            paths = motion_paths(robot, sc.spec.motion, sc.source, sc.base_dir, sc.spec.duration,
                                 sc.spec.integrator.dt, friction != "off")
            try:  # the paths on the step grid, as simulate samples them (finite, within 1e15)
                _prescribed_path(robot, paths, sc.spec.duration, sc.spec.integrator.dt, friction != "off")
            except ModelError as err:
                raise ModelError(f"{sc.source}: {err}") from None
            _no_initial_on_paths(robot, sc.spec.motion, sc.spec.initial, sc.source)
    except ModelError as err:
        if variant is None or not (variant.overrides or variant.joints != "as_is" or variant.controller):
            raise
        head, _, rest = str(err).partition(": ")  # the variant changed the robot: say so
        raise ModelError(f"{head} (variant '{variant.name}'): {rest}") from None
    # every argument of the run checked now, as simulate checks it, so that no variant fails after others ran
    if not check:
        return robot, data, q0, v0, inputs, ctl, tr, friction
    kw = _simulate_kwargs(sc, robot, friction)
    try:
        simulate(robot, sc.spec.duration, q0, v0, inputs=inputs, check_only=True, **kw)
    except ModelError as err:
        where = f"{sc.source}: variants '{variant.name}'" if variant is not None else sc.source
        raise ModelError(f"{where}: {_scenario_key(str(err), variant)}") from None
    return robot, data, q0, v0, inputs, ctl, tr, friction


# simulate's arguments by the scenario keys that set them (its messages start with the argument's name)
_SIMULATE_KEYS = {"t_end": "duration", "q0": "initial.q", "v0": "initial.v", "motion": "motion",
                  **{k: f"integrator.{k}" for k in Integrator.model_fields}}


def _scenario_key(message: str, variant: Variant | None) -> str:
    """simulate's ``message`` with the argument it starts with named by the scenario key that sets it."""
    name = re.match(r"[A-Za-z_0-9]+", message)
    if name is None or name.group() not in _SIMULATE_KEYS:
        return message
    key = _SIMULATE_KEYS[name.group()]
    if key == "integrator.friction" and variant is not None and variant.friction:
        key = "friction"  # the variant's own key
    return key + message[name.end():]


def _simulate_kwargs(sc: Scenario, robot: Robot, friction: str) -> dict:
    """simulate's keyword arguments for a run of ``sc`` (variant friction ``friction``): the options the
    method reads that the file sets (simulate refuses any other), the friction mode and the motion paths."""
    it = sc.spec.integrator
    kw = dict(method=it.method, dt=it.dt, sample_dt=it.sample_dt)
    if it.method in FIXED_STEP_METHODS:
        kw.update({k: getattr(it, k) for k in METHOD_READS[it.method] if k != "dt" and k in it.model_fields_set})
    else:
        kw.update(rtol=it.rtol, atol=it.atol)
        kw.pop("dt")  # (an adaptive method has no step; check_scenario refuses integrator.dt for it)
        if friction == "auto":
            friction = "off"
    kw["friction"] = friction
    if sc.spec.motion:
        kw["motion"] = motion_paths(robot, sc.spec.motion, sc.source, sc.base_dir, friction=friction != "off")
    return kw


def run_variant(sc: Scenario, variant: Variant | None = None, progress=None) -> Run:
    """Run one variant (None: the scenario as written)."""
    robot, data, q0, v0, inputs, ctl, tr, friction = prepare(sc, variant)
    t0 = time.perf_counter()
    # (progress too for an adaptive method: a long adaptive run shows its bar)
    res = simulate(robot, sc.spec.duration, q0, v0, inputs=inputs, progress=progress,
                   **_simulate_kwargs(sc, robot, friction))
    wall = time.perf_counter() - t0
    return Run(sc, variant.name if variant else "main", robot, data, res, wall, ctl, tr)


def _no_initial_on_paths(robot: Robot, specs: list[MotionSpec], init: Initial, source: str) -> None:
    """ModelError for an initial value of a prescribed coordinate: its path sets it (it would be
    replaced without a word)."""
    q_of_v = integrated_coordinates(robot)
    for k, m in enumerate(specs):
        j = robot.v_labels.index(m.coordinate)
        qlab = robot.q_labels[q_of_v[j]]
        for what, given, lab in (("q", init.q, qlab), ("v", init.v, m.coordinate)):
            for key in (lab, f"{lab}_deg"):
                if key in given:
                    raise ModelError(f"{source}: initial.{what}.'{key}': '{m.coordinate}' follows motion[{k}], "
                                     f"whose path gives its value and rate at t = 0; leave it out of initial")


def _motion_values(robot: Robot, m: MotionSpec, where: str, dt: float | None) -> None:
    """ModelError for a motion whose angles are beyond ten turns (a revolute coordinate's start and
    goal, as initial angles and trajectory targets) or whose time scale (t_ramp, a quintic's duration)
    is shorter than two steps, which the step grid cannot follow."""
    j = robot.v_labels.index(m.coordinate)
    m_ = robot.model
    angle = any(m_.jtype[i] == REVOLUTE and m_.vstart[i] <= j < m_.vstart[i] + m_.nj[i] for i in range(m_.parent.size))
    if angle:
        for key in ("start", "goal"):
            val = getattr(m, key)
            if val is not None and abs(val) > np.radians(MAX_ANGLE_DEG):
                raise ModelError(f"{where}.{key}: {val:g} rad is more than {MAX_ANGLE_DEG:g} degrees (ten turns) on "
                                 f"the joint angle '{m.coordinate}': a typo, not a pose (angles here are in rad)")
    if dt is not None:
        for key in ("t_ramp", "duration"):
            val = getattr(m, key)
            if val is not None and val < 2 * dt * (1 - 1e-9):
                raise ModelError(f"{where}.{key}: {val:g} s is shorter than two steps (2 integrator.dt = {2 * dt:g} "
                                 "s): the step grid cannot follow the path; lengthen it or lower integrator.dt")
    return angle


def motion_paths(robot: Robot, specs: list[MotionSpec], source: str, base_dir, duration=None, dt=None,
                 friction: bool = True) -> dict:
    """``{v label: path}`` for simulate(motion=...) from the scenario's [[motion]] tables; ``friction``: the
    run has friction (a friction joint's slip coordinate is then refused)."""
    out = {}
    for k, m in enumerate(specs):
        where = f"{source}: motion[{k}]"
        if m.coordinate in out:
            raise ModelError(f"{where}.coordinate: '{m.coordinate}' is prescribed twice")
        check_motion_coordinate(robot, m.coordinate, where=f"{where}.coordinate", friction=friction)
        angle = _motion_values(robot, m, where, dt)
        if m.type == "ramp":
            out[m.coordinate] = trajectory.RampToRate(m.rate, m.t_ramp, m.start)
        elif m.type == "quintic":
            out[m.coordinate] = trajectory.Quintic([m.start], [m.goal], m.duration)
        else:
            from scipy.interpolate import CubicSpline

            path = Path(m.table)
            if not path.is_absolute() and base_dir is not None:
                path = base_dir / path
            tab = read_table(path, 1, f"{where}.table", duration, value_units=("rad", "m"),
                             names=[(m.coordinate, m.coordinate.rsplit(".", 1)[0])], known=_column_names(robot))
            if duration is not None and (tab[0, 0] > 0.0 or tab[-1, 0] < duration * (1 - 1e-9)):
                raise ModelError(f"{where}.table: '{path}': times {tab[0, 0]:g} to {tab[-1, 0]:g} s do not cover the run "
                                 f"(0 to {duration:g} s): outside the table the motion would be held and its rate "
                                 "jump to zero, an impulse on the joint; extend the table")
            big = np.flatnonzero(np.abs(tab[:, 1]) > np.radians(MAX_ANGLE_DEG)) if angle else []
            if len(big):
                raise ModelError(f"{where}.table: '{path}': the value {tab[big[0], 1]:g} rad is more than "
                                 f"{MAX_ANGLE_DEG:g} degrees (ten turns) on the joint angle '{m.coordinate}': a "
                                 "typo, not a pose (values are in rad)")
            sp = CubicSpline(tab[:, 0], tab[:, 1], bc_type="natural")

            def f(t, sp=sp, t0=tab[0, 0], t1=tab[-1, 0]):
                tc = np.clip(t, t0, t1)  # held outside the table
                inside = (t >= t0) & (t <= t1)
                return sp(tc), np.where(inside, sp(tc, 1), 0.0), np.where(inside, sp(tc, 2), 0.0)

            out[m.coordinate] = f
    return out


def run_scenario(sc: Scenario, progress=None) -> list[Run]:
    """Run every variant of the scenario (or the scenario itself when it has none); ``sc`` from
    :func:`load_scenario`, or a scenario file's path or packaged name (loaded here)."""
    if isinstance(sc, (str, Path)):
        sc = load_scenario(sc)
    if not isinstance(sc, Scenario):
        raise ModelError(f"run_scenario: a Scenario (load_scenario(path)) or a path, not {type(sc).__name__}")
    variants = sc.spec.variants or [None]
    return [run_variant(sc, v, progress) for v in variants]
