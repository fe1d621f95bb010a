"""Parameter studies: a base scenario, parameters to vary, metrics to collect, run on Dask.

A sweep file (TOML) names the scenario (and its variant), the parameters (any robot
override key as in scenarios, or ``scenario.<key>`` for a scenario key such as
``scenario.integrator.dt``) as a grid, a list, or random / Latin-hypercube samples with a
seed, and the metrics. Each finished run is written as it finishes (``runs/<id>.nc``) and the
index ``index.csv`` is rewritten atomically, so ``resume`` skips what is done. A run that
raises is retried once, then recorded as failed with its message; a lost worker's runs are
rescheduled by Dask, and since every run has a fixed id and is recorded once, nothing is lost
or duplicated. See docs/sweeps.md.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import itertools
import json
import os
import time
import tomllib
import unicodedata
import uuid
from pathlib import Path
from typing import Any, Literal

import numpy as np
from typing import Annotated

from pydantic import AfterValidator, Field, ValidationError, model_validator

from flexspace.errors import OutputError
from flexspace.io import atomic
from flexspace.model import ModelError, format_validation_error, read_toml, refuse_other_kind
from flexspace.model.overrides import is_friction_key
from flexspace.model.schema import PathText, Strict, _robot_name

METRICS = ("max_deflection", "friction_lag", "max_friction_torque", "tracking_rms", "final_error", "base_drift")


MAX_RUNS = 10_000  # checking a run's inputs takes ~40 ms: 10 000 runs are 7 min before the first starts


def _finite_values(value, where: str) -> None:
    """ValueError for a non-finite float or a number beyond MAX_MAGNITUDE anywhere in a sweep value
    (also inside lists and tables); booleans and text are the key's own schema's to check."""
    from flexspace.model.schema import MAX_MAGNITUDE

    if isinstance(value, float) and not np.isfinite(value):
        raise ValueError(f"{where}: values must be finite numbers (got {value})")
    if isinstance(value, (int, float)) and not isinstance(value, bool) and abs(value) > MAX_MAGNITUDE:
        raise ValueError(f"{where}: {value:g} is beyond the magnitude flexspace computes reliably "
                         f"({MAX_MAGNITUDE:g}, SI units)")
    for x in (value.values() if isinstance(value, dict) else value if isinstance(value, list) else ()):
        _finite_values(x, where)


class Parameter(Strict):
    name: Annotated[str, Field(min_length=1)] | None = None
    key: Annotated[str, Field(min_length=1)] | Annotated[list[Annotated[str, Field(min_length=1)]], Field(min_length=1)]
    # (Any, not list[Any]: the Strict check of lists of numbers would refuse true/false, which a boolean
    # key such as bodies.link1.geometric_stiffening takes; each value is checked by its key's schema)
    values: Any = None
    min: float | None = None
    max: float | None = None
    n: int | None = Field(None, ge=1, le=MAX_RUNS)

    @model_validator(mode="after")
    def _values(self):
        if self.name is not None:  # a column of index.csv and of the summaries: one visible line
            hidden = [c for c in self.name if unicodedata.category(c) in ("Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp")]
            if hidden or self.name != self.name.strip():
                raise ValueError(f"parameter name {self.name!r}: " + (
                    f"holds the invisible or control character U+{ord(hidden[0]):04X} (it would break the index's "
                    "header); remove it" if hidden else "begins or ends with white space; remove it"))
        if self.values is None and (self.min is None or self.max is None):
            raise ValueError(f"parameter '{self.label}' needs 'values', or 'min' and 'max'")
        if self.values is not None and (self.min is not None or self.max is not None or self.n is not None):
            raise ValueError(f"parameter '{self.label}': give 'values' or 'min'/'max' (and 'n'), not both")
        if self.min is not None and self.max is not None and self.min > self.max:
            raise ValueError(f"parameter '{self.label}': min ({self.min}) must not exceed max ({self.max})")
        if self.n == 1 and self.min is not None and self.max is not None and self.min < self.max:
            raise ValueError(f"parameter '{self.label}': n = 1 with min < max would run min ({self.min}) only and "
                             f"drop max ({self.max}); n must be at least 2 (or give values = [{self.min}])")
        if self.values is not None and (not isinstance(self.values, list) or not self.values):
            raise ValueError(f"parameter '{self.label}': 'values' must be a non-empty list of values, not "
                             f"{self.values!r}")
        _finite_values(self.values or [], f"parameter '{self.label}'")
        return self

    @property
    def label(self) -> str:
        return self.name or (self.key if isinstance(self.key, str) else self.key[0])

    @property
    def keys(self) -> list[str]:
        return [self.key] if isinstance(self.key, str) else list(self.key)

    def axis(self) -> list:
        """The parameter's values on a grid: ``values``, or ``n`` (default 5) points from min to max."""
        if self.values is not None:
            return self.values
        return [float(x) for x in np.linspace(self.min, self.max, self.n or 5)]  # (floats: they print as written)


def _same(value):
    """A sweep value as a key of equal runs: 400 and 400.0 are one value, true and 1 are not."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    return json.dumps(value, sort_keys=True, default=str)


def _repeat(values) -> int | None:
    """The index of the first value that repeats an earlier one, or None."""
    seen = set()
    for k, v in enumerate(values):
        if _same(v) in seen:
            return k
        seen.add(_same(v))
    return None


def _sweep_name(value: str) -> str:
    """A sweep's name (in its sweep.json, every run file and the summaries) follows the look-alike rules of robot,
    scenario and variant names (model/schema.py ``_robot_name``): '\u202esw' and ' sw' were accepted."""
    if not value.strip():
        raise ValueError(f"sweep name {value!r} is blank; give a name such as 'friction-stiffness'")
    try:
        return _robot_name(value)
    except ValueError as err:
        raise ValueError(str(err).replace("robot name", "sweep name", 1)) from None


class SweepFile(Strict):
    name: Annotated[str, Field(min_length=1), AfterValidator(_sweep_name)]
    scenario: PathText
    variant: str | None = None
    reference_variant: str | None = None
    duration: float | None = Field(None, gt=0)
    mode: Literal["grid", "list", "random", "lhs"] = "grid"
    samples: int = Field(10, ge=1, le=MAX_RUNS)
    seed: int = Field(0, ge=0)
    parameters: list[Parameter] = Field(min_length=1)
    metrics: Annotated[list[Literal[METRICS]], Field(min_length=1)] = ["max_deflection"]

    @model_validator(mode="after")
    def _needs(self):
        if "friction_lag" in self.metrics and not self.reference_variant:
            raise ValueError("metric 'friction_lag' needs 'reference_variant' (e.g. the frictionless run)")
        twice = next((m for k, m in enumerate(self.metrics) if m in self.metrics[:k]), None)
        if twice:
            raise ValueError(f"metrics: '{twice}' is given twice; give each metric once")
        if self.mode == "list":
            ranged = next((p for p in self.parameters if p.values is None), None)
            if ranged is not None:
                raise ValueError(f"parameter '{ranged.label}': mode 'list' takes 'values' (the runs' values, taken "
                                 "together), not 'min'/'max'; give values, or use mode 'grid', 'random' or 'lhs'")
            lens = {len(p.values or []) for p in self.parameters}
            if len(lens) != 1 or 0 in lens:
                raise ValueError("mode 'list' needs the same number of 'values' for every parameter")
            if max(lens) > MAX_RUNS:  # (as a grid's: checking each run first would take hours before the first)
                raise ValueError(f"mode 'list' has {max(lens):,} runs, more than {MAX_RUNS:,}")
            rows = [json.dumps([_same(v) for v in row]) for row in zip(*[p.values for p in self.parameters])]
            k = _repeat(rows)
            if k is not None:  # the same run twice: the index and the summaries would hold it twice
                run = ", ".join(f"{p.label} = {p.values[k]!r}" for p in self.parameters)
                raise ValueError(f"mode 'list': run {k + 1} ({run}) repeats run {rows.index(rows[k]) + 1}; "
                                 "give each run once")
        else:  # a grid runs every value (a repeat is a repeated run); random and lhs would draw it twice as often
            for p in self.parameters:
                if self.mode == "grid" and p.values is None and p.min == p.max and (p.n or 5) > 1:
                    raise ValueError(f"parameter '{p.label}': min = max = {p.min} gives n = {p.n or 5} equal "
                                     f"values (the same run {p.n or 5} times); give values = [{p.min}]")
                vals = p.axis() if self.mode == "grid" else p.values or []
                k = _repeat(vals)
                if k is not None:
                    raise ValueError(f"parameter '{p.label}': the value {vals[k]!r} is given twice (its runs would "
                                     "repeat); give each value once")
        if self.mode == "grid":
            n = int(np.prod([len(p.values) if p.values is not None else (p.n or 5) for p in self.parameters],
                            dtype=float))
            if n > MAX_RUNS:
                raise ValueError(f"the grid has {n:,} runs, more than {MAX_RUNS:,}")
        if len({p.label for p in self.parameters}) != len(self.parameters):
            raise ValueError("parameters: names (or first keys) must be distinct")
        seen = {}
        for p in self.parameters:
            for key in p.keys:
                parts = key.split(".")
                if not all(x.strip() for x in parts) or key == "scenario":
                    raise ValueError(f"parameter '{p.label}': key '{key}' has an empty part (e.g. "
                                     "'joints.<name>.<key>' or 'scenario.integrator.dt')")
                if key in seen and seen[key] == p.label:
                    raise ValueError(f"parameter '{p.label}': key '{key}' is given twice in its 'key' list; give each "
                                     "key once")
                if key in seen:
                    raise ValueError(f"parameter '{p.label}': key '{key}' is also set by parameter '{seen[key]}'; "
                                     "each key once (the later value would silently win)")
                seen[key] = p.label
        if self.duration is not None and "scenario.duration" in seen:
            raise ValueError(f"'duration' and parameter '{seen['scenario.duration']}' (scenario.duration) both set the "
                             "run's duration; give one")
        if self.mode != "grid":
            for p in self.parameters:
                if p.n is not None:
                    raise ValueError(f"parameter '{p.label}': 'n' (points of a grid) is not used by mode "
                                     f"'{self.mode}'; remove it")
        for p in self.parameters:  # a robot key takes a value: a table would be a table of overrides
            table = next((v for v in p.values or [] if isinstance(v, dict)), None)
            robot_key = next((k for k in p.keys if not k.startswith("scenario.")), None)
            if table is not None and robot_key is not None:
                inner = next(iter(table), "mu")
                raise ValueError(f"parameter '{p.label}': key '{robot_key}': the value {table!r} is a table; a robot "
                                 f"key takes one value: sweep the keys inside it one by one (e.g. '{robot_key}.{inner}')")
        keys = [(k, p.label) for p in self.parameters for k in p.keys]
        for a, (ka, la) in enumerate(keys):
            if ka == "scenario.overrides" or ka.startswith("scenario.overrides."):
                raise ValueError(f"parameter '{la}': key '{ka}': sweep a robot key itself (e.g. "
                                 "'joints.hub.stiffness'), not the scenario's overrides table")
            for kb, lb in keys[a + 1:]:
                pa, pb = ka.split("."), kb.split(".")
                if ka != kb and len(pa) == len(pb) and all(x == y or "*" in (x, y) for x, y in zip(pa, pb)):
                    raise ValueError(f"parameters '{la}' and '{lb}': keys '{ka}' and '{kb}' set the same value "
                                     "(a '*' matches the other); the later would silently win")
        if self.mode in ("grid", "list"):
            for key in ("samples", "seed"):  # (by value: a model_dump() of the sweep carries the defaults)
                if getattr(self, key) != type(self).model_fields[key].default:
                    raise ValueError(f"'{key}' is for modes 'random' and 'lhs', not '{self.mode}'; remove it")
        if self.reference_variant is not None and "friction_lag" not in self.metrics:
            raise ValueError("'reference_variant' is only used by the metric 'friction_lag'; remove it or add the metric")
        if self.reference_variant is not None and self.reference_variant == self.variant:
            raise ValueError(f"reference_variant: '{self.reference_variant}' is the variant itself; its friction lag "
                             "would be 0 in every run: give the variant to compare with (e.g. the frictionless one)")
        if self.mode in ("random", "lhs"):  # every run once, as in grid and list
            for p in self.parameters:
                if p.values is None and p.min == p.max:
                    raise ValueError(f"parameter '{p.label}': min = max = {p.min}: every one of the {self.samples} "
                                     f"samples would be the same value; give values = [{p.min}] in mode 'grid'")
            rows = [json.dumps([_same(v) for v in run.values()]) for run in samples(self)]
            k = _repeat(rows)
            if k is not None:
                j = rows.index(rows[k])
                raise ValueError(f"mode '{self.mode}': sample {k + 1} repeats sample {j + 1} ("
                                 + ", ".join(f"{n} = {v!r}" for n, v in samples(self)[k].items())
                                 + f"): drawing {self.samples} samples from the parameters' 'values' runs the same "
                                 "run twice; use mode 'grid' for a set of values, or 'min'/'max' to sample a range")
        return self


def load_sweep(path) -> tuple[SweepFile, Path]:
    p = Path(path)
    if not p.exists():
        from importlib import resources

        ref = resources.files("flexspace") / "sweeps" / f"{path}.toml"
        if not ref.is_file():
            raise ModelError(f"{path}: file not found")
        p = Path(str(ref))
    if p.suffix.lower() in (".csv", ".tsv", ".nc"):
        raise ModelError(f"{p}: a {p.suffix[1:].upper()} file, not a sweep file (TOML: name, scenario, [[parameters]])")
    data, _ = read_toml(p)
    try:
        return SweepFile.model_validate(data), p
    except ValidationError as err:
        refuse_other_kind(data, "sweep", str(p))
        raise ModelError(format_validation_error(str(p), err)) from None


def samples(sw: SweepFile) -> list[dict]:
    """The parameter sets of the sweep, in a fixed order (their index is the run id)."""
    ps = sw.parameters
    if sw.mode == "grid":
        axes = [p.axis() for p in ps]
        return [dict(zip([p.label for p in ps], combo)) for combo in itertools.product(*axes)]
    if sw.mode == "list":
        return [dict(zip([p.label for p in ps], combo)) for combo in zip(*[p.values for p in ps])]
    rng = np.random.default_rng(sw.seed)
    n = sw.samples
    if sw.mode == "random":
        u = rng.random((n, len(ps)))
    else:  # Latin hypercube: one sample in each of n strata per parameter
        u = (np.array([rng.permutation(n) for _ in ps]).T + rng.random((n, len(ps)))) / n
    out = []
    for row in u:
        d = {}
        for p, x in zip(ps, row):
            if p.values is not None:
                d[p.label] = p.values[min(int(x * len(p.values)), len(p.values) - 1)]
            else:
                d[p.label] = float(p.min + x * (p.max - p.min))
        out.append(d)
    return out


def _scenario_for(sw_dict: dict, scenario_text: str, scenario_source: str, base_dir, params: dict):
    from flexspace.io.scenario import scenario_from_dict

    sw = SweepFile.model_validate(sw_dict)
    data = tomllib.loads(scenario_text)
    overrides = dict(data.get("overrides", {}))
    for p in sw.parameters:
        for key in p.keys:
            if key.startswith("scenario."):
                target = data
                parts = key.split(".")[1:]
                if parts[:2] in (["initial", "q"], ["initial", "v"]) and len(parts) > 3:
                    parts = parts[:2] + [".".join(parts[2:])]  # a coordinate label has a dot: 'joint1.motor_deg'
                for k, part in enumerate(parts[:-1]):
                    target = target.setdefault(part, {})
                    if not isinstance(target, dict):
                        raise ModelError(f"{scenario_source}: parameter '{p.label}': '{key}': "
                                         f"'{'.'.join(parts[:k + 1])}' is a value in the scenario, not a table")
                target[parts[-1]] = params[p.label]
            else:
                overrides[key] = params[p.label]
    data["overrides"] = overrides
    if sw.duration is not None:
        data["duration"] = sw.duration
    return sw, scenario_from_dict(data, scenario_source, scenario_text, Path(base_dir) if base_dir else None)


def run_one(sw_dict, scenario_text, scenario_source, base_dir, params, run_id, out_dir):
    """One run of the sweep (a Dask task): runs the variant (and the reference), writes
    ``runs/<id>.nc`` atomically and returns its metrics. Raises on failure."""
    from flexspace.simulation import control
    from flexspace.io import results
    from flexspace.io import scenario

    sw, sc = _scenario_for(sw_dict, scenario_text, scenario_source, base_dir, params)
    byname = {v.name: v for v in sc.spec.variants}
    for name in (sw.variant, sw.reference_variant):
        if name is not None and name not in byname:
            raise ModelError(f"sweep '{sw.name}': scenario '{sc.spec.name}' has no variant '{name}'")
    variant = byname.get(sw.variant) if sw.variant else (sc.spec.variants[0] if sc.spec.variants else None)
    t0 = time.perf_counter()
    run = scenario.run_variant(sc, variant)
    if not run.result.ok:
        raise RuntimeError(f"run failed: {run.result.message}")
    ds = results.to_dataset(run)
    ds.attrs["sweep"] = sw.name
    ds.attrs["sweep_run"] = run_id
    ds.attrs["sweep_parameters"] = repr(params)
    row = {}
    joints = [j.name for j in run.robot.joints]
    if "max_deflection" in sw.metrics:
        for j, x in zip(joints, np.degrees(np.abs(ds.deflection.values).max(0))):
            row[f"max_deflection.{j} [deg]"] = float(x)
    if "max_friction_torque" in sw.metrics and "friction_torque" in ds:
        for j, x in zip(ds.friction_joint.values, np.abs(ds.friction_torque.values).max(0)):
            row[f"max_friction_torque.{j} [N m]"] = float(x)
    if "friction_lag" in sw.metrics:
        ref = scenario.run_variant(sc, byname[sw.reference_variant])
        lag = np.abs(run.robot.joint_angles(run.result.q) - ref.robot.joint_angles(ref.result.q)).max(0)
        for j, x in zip(joints, np.degrees(lag)):
            row[f"friction_lag.{j} [deg]"] = float(x)
    if run.trajectory is not None and ({"tracking_rms", "final_error"} & set(sw.metrics)):
        m = control.tracking_metrics(run.robot, run.result, run.trajectory)
        for j, a, b in zip(joints, np.degrees(m.rms_error), np.degrees(m.final_error)):
            if "tracking_rms" in sw.metrics:
                row[f"tracking_rms.{j} [deg]"] = float(a)
            if "final_error" in sw.metrics:
                row[f"final_error.{j} [deg]"] = float(b)
    if "base_drift" in sw.metrics and run.robot.has_free_base:
        q = run.result.q
        row["base_drift [deg]"] = float(np.degrees(max(np.linalg.norm(control.attitude_error(q[0, 3:7], x[3:7]))
                                                         for x in q)))
    row["wall_time [s]"] = time.perf_counter() - t0
    # the run's index row goes into its file too: a run whose file was written but whose result did not reach
    # the driver (Ctrl-C, a driver that died) is recorded from the file, not run again (_recovered_row)
    ds.attrs["sweep_row"] = json.dumps(row)
    import dask

    # xarray takes a distributed Lock (and a Client) for a write inside a Dask worker; the dataset is in
    # memory and only this task writes this file, so the local lock does. (Stopped mid-write by Ctrl-C,
    # the distributed lock's release printed tracebacks from every worker.)
    with dask.config.set(scheduler="synchronous"):
        results.save(ds, Path(out_dir) / "runs" / f"{run_id}.nc")
    return row


def _recovered_row(path: Path, run_id: str, params: dict) -> dict | None:
    """The index row of the run ``run_id`` with ``params`` from its result file (run_one writes it there),
    or None when the file is absent, damaged, of another run or from before rows were kept in files."""
    if not path.is_file():
        return None
    from flexspace.io.results import load_result

    try:
        ds = load_result(path)
        attrs = dict(ds.attrs)
        ds.close()
    except (ModelError, OSError, ValueError):
        return None
    if attrs.get("sweep_run") != run_id or attrs.get("sweep_parameters") != repr(params) or "sweep_row" not in attrs:
        return None
    try:
        metrics = json.loads(attrs["sweep_row"])
    except ValueError:
        return None
    if not isinstance(metrics, dict):
        return None
    return index_row(run_id, params, metrics=metrics)


def index_row(run_id: str, params: dict, error: str = "", metrics: dict | None = None) -> dict:
    """The row of ``index.csv`` of one run: its id, parameters, status (failed when ``error``) and metrics."""
    return {"id": run_id, **{f"param.{k}": v for k, v in params.items()}, "status": "failed" if error else "ok",
            "error": error, **(metrics or {})}


def read_index(path) -> dict[str, dict]:
    path = Path(path)
    if not path.exists():
        return {}
    if not path.is_file():  # a directory, or a pipe whose read would block the sweep for ever
        raise OutputError(f"{path}: the sweep index is not a regular file (a directory, a pipe or a device); move it "
                          "or choose another -o")
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except UnicodeDecodeError as err:  # (the codec's own message named a codec and a position, not the file's fault)
        raise OutputError(f"{path}: cannot read the sweep index (UnicodeDecodeError: not UTF-8 text, {err.reason} at "
                          f"byte {err.start}); the file is damaged: rerun with --overwrite to start the sweep afresh") from None
    except (OSError, csv.Error) as err:
        raise OutputError(f"{path}: cannot read the sweep index ({type(err).__name__}: {err}); "
                          "rerun with --overwrite to start the sweep afresh") from None
    bad = next((k for k, r in enumerate(rows) if not r.get("id") or r.get("status") not in ("ok", "failed")
                or None in r or None in r.values()), None)
    if bad is not None:
        raise OutputError(f"{path}: row {bad + 2} is not a sweep index row (columns id, status, error, the "
                          "parameters and metrics, as flexspace writes them); the file is damaged: rerun with "
                          "--overwrite to start the sweep afresh")
    seen = {}
    for k, r in enumerate(rows):  # a row copied in an editor: the later one was taken without a word
        if r["id"] in seen:
            raise OutputError(f"{path}: run '{r['id']}' has two rows (rows {seen[r['id']] + 2} and {k + 2}); the file "
                              "was edited: remove one, or rerun with --overwrite to start the sweep afresh")
        seen[r["id"]] = k
    return {r["id"]: r for r in rows}


def _number_cell(text) -> bool:
    try:
        return bool(np.isfinite(float(text)))
    except (TypeError, ValueError):
        return False


def _row_done(row: dict | None, params: dict) -> bool:
    """Whether an index row records this run as done: status ok, its parameter cells the run's values and
    every metric cell a number (an edited or damaged row is run again by --resume, not trusted)."""
    if not row or row.get("status") != "ok":
        return False
    if any(row.get(f"param.{k}") != str(v) for k, v in params.items()):
        return False
    return all(_number_cell(v) for c, v in row.items()
               if c not in ("id", "status", "error") and not c.startswith("param.") and v != "")


def write_index(path, rows: dict[str, dict]):
    path = Path(path)
    cols = ["id", "status", "error"]
    for r in rows.values():
        cols += [c for c in r if c not in cols]
    with atomic.atomic_write(path, "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=cols, restval="")
        wr.writeheader()
        for k in sorted(rows):
            wr.writerow(rows[k])


def sweep_scenario(sw: SweepFile, sw_path: Path):
    """The base scenario of the sweep (a packaged name or a file relative to the sweep file)."""
    from flexspace.io.scenario import load_scenario

    local = sw_path.parent / sw.scenario
    try:
        return load_scenario(local if local.exists() else sw.scenario)
    except ModelError as err:
        raise ModelError(f"{sw_path}: scenario: {err}") from None


def validate_sweep(sw: SweepFile, sw_path: Path, sc=None) -> int:
    """Check the whole sweep before any task starts: the scenario, the variants it names, and every
    run's overrides and scenario keys (its robot built, its initial state and inputs prepared).
    Returns the number of runs; ModelError naming the sweep file, the run and its parameters."""
    from flexspace.io import scenario

    sc = sc or sweep_scenario(sw, sw_path)
    names = [v.name for v in sc.spec.variants]
    for key in ("variant", "reference_variant"):
        name = getattr(sw, key)
        if name is not None and name not in names:
            raise ModelError(f"{sw_path}: {key}: scenario '{sc.spec.name}' has no variant '{name}' "
                             f"(variants: {', '.join(names) or 'none'})")
    _unread_parameters(sw, sw_path, sc)
    runs = samples(sw)
    first = None
    for k, params in enumerate(runs):
        try:
            _, run_sc = _scenario_for(sw.model_dump(), sc.text, sc.source, str(sc.base_dir or ""), params)
            byname = {v.name: v for v in run_sc.spec.variants}
            prep = None
            for name in [n for n in (sw.variant, sw.reference_variant) if n is not None]:
                got = scenario.prepare(run_sc, byname[name])
                prep = prep or got
            if sw.variant is None:
                prep = scenario.prepare(run_sc, run_sc.spec.variants[0] if run_sc.spec.variants else None)
            if k == 0:
                first = prep
        except ModelError as err:
            raise ModelError(f"{sw_path}: run{k:04d} {params}: {str(err).splitlines()[0]}") from None
    if first is not None:
        _check_metrics(sw, sw_path, first)
    return len(runs)


def _matches(a: str, b: str) -> bool:
    """Whether dotted keys ``a`` and ``b`` name the same value (a '*' part matches any part)."""
    pa, pb = a.split("."), b.split(".")
    return len(pa) == len(pb) and all(x == y or "*" in (x, y) for x, y in zip(pa, pb))


# scenario keys that change no run of a sweep (it writes runs/runNNNN.nc, no figures of its own, no GIF)
_NOT_RUN_KEYS = {"name": "the scenario's name", "description": "a text", "figures": "the figures the demo draws",
                 "animation": "the GIF flexspace run writes"}


def _unread_parameters(sw: SweepFile, sw_path: Path, sc) -> None:
    """ModelError for a parameter the swept variant does not read: a robot key its own overrides set
    (applied after the sweep's), a joint's stiffness, damping or flexibility with ``joints = 'rigid'``, a
    friction key with friction off, ``scenario.integrator.friction`` next to the variant's ``friction``,
    ``scenario.inputs.controller`` next to its ``controller``: every run would be the same run."""
    variants = sc.spec.variants
    v = next((x for x in variants if x.name == sw.variant), None) if sw.variant else (variants[0] if variants else None)
    friction = (v.friction if v is not None and v.friction else None) or sc.spec.integrator.friction
    where = f"scenario '{sc.spec.name}', variant '{v.name}'" if v is not None else f"scenario '{sc.spec.name}'"
    for p in sw.parameters:
        for key in p.keys:
            why = None
            if key.startswith("scenario."):
                sub = key.removeprefix("scenario.")
                top = sub.split(".")[0]
                if top == "variants":  # (each run's scenario kept the variant the sweep names: a KeyError)
                    raise ModelError(f"{sw_path}: parameter '{p.label}': key '{key}': a sweep runs the variant its "
                                     "'variant' key names; sweep that variant's keys (robot keys, or scenario keys such "
                                     "as scenario.integrator.dt), not the scenario's list of variants")
                if top in _NOT_RUN_KEYS:
                    why = f"'{top}' ({_NOT_RUN_KEYS[top]}) changes no run"
                elif v is not None and v.friction and _matches(sub, "integrator.friction"):
                    why = f"the variant sets friction = '{v.friction}' itself"
                elif v is not None and v.controller is not None and (sub == "inputs.controller"
                                                                     or sub.startswith("inputs.controller.")):
                    why = "the variant gives its own controller"
            else:
                own = next((k for k in (v.overrides if v is not None else {}) if _matches(key, k)), None)
                last = key.rsplit(".", 1)[-1]
                if own is not None:
                    why = f"the variant's overrides set '{own}' after the sweep's value"
                elif v is not None and v.joints == "rigid" and key.startswith("joints.") and \
                        last in ("stiffness", "damping", "flexible"):
                    why = "the variant makes every joint rigid (joints = 'rigid')"
                elif friction == "off" and is_friction_key(key):
                    why = "the run has friction = 'off'"
            if why:
                raise ModelError(f"{sw_path}: parameter '{p.label}': key '{key}' is not read by the run of {where}: "
                                 f"{why}; every run would be the same. Sweep another key or another variant")


def _check_metrics(sw: SweepFile, sw_path: Path, prep) -> None:
    """Every metric asked for can be computed for the variant run (else its column would be missing)."""
    robot, _, _, _, _, ctl, tr, friction = prep
    for m in sw.metrics:
        why = None
        if m in ("tracking_rms", "final_error") and tr is None:
            why = "the run has no trajectory (the scenario's inputs are not of type 'controller')"
        elif m == "base_drift" and not robot.has_free_base:
            why = "the robot has no free base"
        elif m == "max_friction_torque" and (not robot.friction_joint_names or friction == "off"):
            why = "the run has no joint friction"
        if why:
            raise ModelError(f"{sw_path}: metrics: '{m}' cannot be computed: {why}")


def _input_digests(sc) -> list:
    """(name, SHA-256) of each file the scenario reads besides its own text (its robot file, overlay, input and
    motion tables, and the modal data files the robot file names): a robot file edited between a sweep and its
    --resume made the rest of the runs with another robot, and --resume took the sweep for the same one."""
    from flexspace.io.scenario import input_files, robot_dict

    files = [p for p in input_files(sc)[1:] if p.is_file()]  # (a preset robot is no file here)
    try:
        data, path = robot_dict(sc)
    except ModelError:
        data, path = {}, None
    if path is not None and any(p.resolve() == Path(path).resolve() for p in files):
        bodies = data.get("bodies", []) if isinstance(data, dict) else []
        for b in bodies if isinstance(bodies, list) else []:
            if isinstance(b, dict) and isinstance(b.get("data"), str) and (Path(path).parent / b["data"]).is_file():
                files.append(Path(path).parent / b["data"])
    return [[p.name, hashlib.sha256(p.read_bytes()).hexdigest()] for p in files]


def _definition(sw: SweepFile, sc) -> dict:
    digests = _input_digests(sc)  # (none for a preset robot: the hash of such a sweep is as before)
    text = json.dumps({"sweep": sw.model_dump(mode="json"), "scenario": sc.text,
                       **({"inputs": digests} if digests else {})}, sort_keys=True)
    return {"sweep": sw.name, "definition": hashlib.sha256(text.encode()).hexdigest()}


def claim_directory(out: Path, manifest: dict, resume: bool, overwrite: bool) -> None:
    """Make ``out`` this sweep's directory (``sweep.json`` names the sweep and a hash of its
    definition). Refused (OutputError) if it holds another sweep or a different definition of this
    one, unless ``overwrite`` (which removes them); refused for this sweep's own results unless
    ``resume`` or ``overwrite``; always refused if it holds a file a sweep writes (sweep.json,
    index.csv, runs/*.nc, summary-METRIC.png/pdf) without a sweep.json that flexspace wrote."""
    out = Path(out)
    atomic.writable_dir(out)
    mpath = out / "sweep.json"
    old = None
    if mpath.exists():
        if not mpath.is_file():  # a pipe would block the read
            raise OutputError(f"{mpath}: not a regular file (a directory, a pipe or a device); a sweep writes its "
                              "definition there: move it or choose another -o")
        try:
            old = json.loads(mpath.read_text())
        except (OSError, ValueError):
            old = None
        if not (isinstance(old, dict) and set(old) == {"sweep", "definition"}):
            old = None  # not a manifest flexspace wrote: the user's own file, never replaced
    atomic.remove_partial(out / "runs")  # what writers of an earlier, killed sweep left half-written
    has_files = (out / "index.csv").exists() or any((out / "runs").glob("*.nc"))
    # every file a sweep writes here: without a sweep.json of ours, any of them may be the user's own
    ours = [out / "sweep.json", out / "index.csv", *sorted((out / "runs").glob("*.nc")),
            *(out / f"summary-{m}{ext}" for m in METRICS for ext in (".png", ".pdf"))]
    found = [str(f.relative_to(out)) for f in ours if f.exists()]
    if old is None and found:
        listed = ", ".join(found[:3]) + (f" and {len(found) - 3} more" if len(found) > 3 else "")
        problem = (f"holds {listed} (files a sweep writes) of unknown origin: no sweep.json of a flexspace "
                   "sweep says they are a sweep's")
    elif old is not None and old != manifest:
        problem = (f"holds sweep '{old.get('sweep')}'" if old.get("sweep") != manifest["sweep"]
                   else f"holds sweep '{manifest['sweep']}' with a different definition (parameters, scenario or a "
                        "file it reads: robot, tables)")
    elif old is not None and has_files and not resume:
        problem = f"already holds the results of sweep '{manifest['sweep']}' (--resume continues it)"
    else:
        problem = ""
    if problem and old is None:  # no sweep.json: the files may be the user's own, never replaced or deleted
        raise OutputError(f"{out}: {problem}; flexspace replaces or deletes only a sweep's own files (named in "
                          "its sweep.json), so not these even with --overwrite: use another output directory, or "
                          "remove them yourself")
    if problem and not overwrite:
        raise OutputError(f"{out}: {problem}; use another output directory, or --overwrite to replace it")
    if problem:  # overwrite: the old sweep's files go, so the directory stays consistent
        (out / "index.csv").unlink(missing_ok=True)
        for f in (out / "runs").glob("run[0-9][0-9][0-9][0-9].nc"):
            f.unlink()
        for f in out.glob("summary-*.p[nd][gf]"):  # only the summaries a sweep writes (one per metric)
            if f.stem.removeprefix("summary-") in METRICS:
                f.unlink()
    atomic.write_text(mpath, json.dumps(manifest, indent=1) + "\n")


def _complete(path: Path) -> bool:
    """Whether a run's result file is there and reads back as a flexspace result (one damaged or cut
    short on disk is run again by --resume)."""
    if not path.exists():
        return False
    from flexspace.io.results import load_result

    try:
        load_result(path)
    except ModelError:
        return False
    return True


def _ignore_ctrl_c() -> None:
    """In a local worker process (its event loop runs in its main thread): SIGINT ignored."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


class _WorkersDeafToCtrlC:
    """While active (a sweep's whole LocalCluster, so that a worker its nanny restarts after a crash is
    covered too), every process multiprocessing spawns starts with SIGINT blocked (the signal mask
    survives fork and exec): Ctrl-C at a terminal reaches the whole process group, and a local worker
    still importing Dask printed a KeyboardInterrupt traceback before :func:`_ignore_ctrl_c` could run
    in it. The driver's own thread is unaffected: SIGINT is blocked only in the spawning thread, only
    for the spawn, and a blocked signal waits (it is not lost)."""

    def __enter__(self):
        import signal
        from multiprocessing import util

        self._util, self._orig = util, util.spawnv_passfds
        orig = self._orig

        def spawnv_passfds(path, args, passfds):
            old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
            try:
                return orig(path, args, passfds)
            finally:
                signal.pthread_sigmask(signal.SIG_SETMASK, old)

        util.spawnv_passfds = spawnv_passfds
        return self

    def __exit__(self, *exc):
        self._util.spawnv_passfds = self._orig
        return False


MAX_WORKERS_PER_CORE = 8  # local worker processes per core --workers may ask for


def _refused_at_once(scheduler: str) -> None:
    """ConnectionRefusedError when nothing listens at a ``tcp://host:port`` scheduler address: Dask's client
    retries a refused connection until its timeout (10 s) before it says so; a typo in the port is known at once.
    Any other answer (a timeout, a host that does not resolve, another scheme) is left to the client."""
    import socket
    from urllib.parse import urlsplit

    try:
        parts = urlsplit(scheduler if "://" in scheduler else f"tcp://{scheduler}")
        host, port = parts.hostname, parts.port
    except ValueError:  # a port that is no number: the client names it
        return
    if parts.scheme != "tcp" or not host or port is None:
        return
    try:
        socket.create_connection((host, port), timeout=2.0).close()
    except ConnectionRefusedError:
        raise
    except OSError:
        return


def run_sweep(path, out_dir, client=None, scheduler: str | None = None, resume: bool = False,
              progress=None, n_workers: int | None = None, overwrite: bool = False) -> dict[str, dict]:
    """Run a sweep on Dask: ``client`` (a distributed.Client), else ``scheduler`` (address of
    an existing cluster), else a LocalCluster on all local cores. Returns the index rows.

    Everything is checked before a task starts (validate_sweep, claim_directory): a bad run or a
    directory of another sweep is a ModelError / OutputError, no run is made."""
    from distributed import Client, LocalCluster, as_completed

    if n_workers is not None and (isinstance(n_workers, bool) or not isinstance(n_workers, int) or n_workers < 1):
        raise ModelError(f"--workers: must be an integer >= 1, not {n_workers!r}")
    cores = os.cpu_count() or 1
    if n_workers is not None and n_workers > MAX_WORKERS_PER_CORE * cores:
        # each local worker is a process of its own: 100 000 of them would not start for hours
        raise ModelError(f"--workers: {n_workers} local worker processes on {cores} cores; at most "
                         f"{MAX_WORKERS_PER_CORE * cores} (the runs are CPU-bound: more workers than cores only wait)")
    if resume and overwrite:
        raise ModelError("--resume and --overwrite: give one (--resume keeps the runs done, --overwrite removes them)")
    if scheduler is not None and not str(scheduler).strip():  # --scheduler "$ADDR" with ADDR unset: not local silently
        raise ModelError("--scheduler: an empty address; give the scheduler's (e.g. tcp://host:8786), or leave "
                         "--scheduler out for a local cluster")
    if n_workers is not None and (scheduler is not None or client is not None):
        raise ModelError("--workers: the number of local workers; with --scheduler the cluster's own workers run the "
                         "sweep (give one of --workers and --scheduler)")
    sw, sw_path = load_sweep(path)
    sc = sweep_scenario(sw, sw_path)
    validate_sweep(sw, sw_path, sc)
    out = Path(out_dir)
    if (out / "runs").exists() and not (out / "runs").is_dir():  # (before sweep.json is written)
        raise OutputError(f"{out / 'runs'}: is a file; a sweep writes its runs in the directory runs/ there (move "
                          "the file or choose another -o)")
    with directory_lock(out):  # until the sweep ends: a second sweep started into out is refused, not interleaved
        return _run_claimed(sw, sw_path, sc, out, client, scheduler, resume, progress, n_workers, overwrite)


@contextlib.contextmanager
def directory_lock(out: Path):
    """Hold an exclusive lock on the directory ``out`` (flock on the directory itself: no file is added, and
    the lock goes with the process, also when it is killed). OutputError when another process holds it: two
    sweeps started at once into one directory both found it unclaimed, each removed the other's
    half-written runs and wrote its own index and sweep.json over the other's."""
    atomic.writable_dir(out)
    try:
        import fcntl
    except ImportError:  # (no flock on this system: unlocked, as before)
        yield
        return
    fd = os.open(out, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise OutputError(f"{out}: another flexspace sweep is writing into this directory now; wait for it to "
                              "end (then --resume continues it), or choose another -o") from None
        except OSError:  # a file system without locks (some network mounts): unlocked, as before
            pass
        yield
    finally:
        os.close(fd)


def _run_claimed(sw, sw_path, sc, out, client, scheduler, resume, progress, n_workers, overwrite):
    """run_sweep's part after its checks, with the directory locked."""
    from distributed import Client, LocalCluster, as_completed

    claim_directory(out, _definition(sw, sc), resume, overwrite)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    index_path = out / "index.csv"
    rows = read_index(index_path) if resume else {}
    ids = [f"run{k:04d}" for k in range(len(samples(sw)))]
    alien = next((rid for rid in rows if rid not in ids), None)
    if alien is not None:  # it would be summarized and counted with this sweep's runs
        raise OutputError(f"{index_path}: row '{alien}' is not a run of sweep '{sw.name}' (its runs are {ids[0]} to "
                          f"{ids[-1]}); the file was edited: remove the row, or rerun with --overwrite")
    todo, recovered = [], False
    for k, params in enumerate(samples(sw)):
        rid = f"run{k:04d}"
        if _row_done(rows.get(rid), params) and _complete(out / "runs" / f"{rid}.nc"):
            continue
        row = _recovered_row(out / "runs" / f"{rid}.nc", rid, params) if resume and rid not in rows else None
        if row is not None:  # finished, but stopped before the driver recorded it
            rows[rid], recovered = row, True
            continue
        todo.append((rid, params))
    if recovered:
        write_index(index_path, rows)
    families = {m for m in sw.metrics if m not in ("base_drift",)}  # (base_drift has no joints: no summary family)
    atomic.files_free([out / f"summary-{m}{e}" for m in sorted(families) for e in (".png", ".pdf")], "the sweep's summary")
    in_way = next((out / "runs" / f"{rid}.nc" for rid, _ in todo if (out / "runs" / f"{rid}.nc").exists()
                   and not (out / "runs" / f"{rid}.nc").is_file()), None)
    if in_way is not None:  # found before any task starts, not as the run's failure after it ran
        raise OutputError(f"{in_way}: is a directory (or not a regular file); the sweep writes this run's result "
                          "there: move it")
    own = None
    deaf = contextlib.ExitStack()
    if client is None:
        if scheduler:
            try:
                _refused_at_once(scheduler)
                client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError, ValueError, TypeError) as err:
                raise ModelError(f"--scheduler {scheduler}: cannot connect to a Dask scheduler there "
                                 f"({type(err).__name__}: {(str(err).splitlines() or [''])[0][:120]})") from None
        else:
            import logging

            # (silence_logs: the workers' warnings and errors, e.g. of the tasks Ctrl-C cancels or a heartbeat to
            # a scheduler that is closing, are not the user's one line; each task's outcome reaches the index
            # through its future)
            deaf.enter_context(_WorkersDeafToCtrlC())  # until the cluster closes: a worker the nanny restarts too
            try:
                own = LocalCluster(n_workers=n_workers or os.cpu_count(), threads_per_worker=1, processes=True,
                                   silence_logs=logging.CRITICAL)
                client = Client(own)
            except BaseException:
                deaf.close()
                raise
    try:
        if own is not None:  # Ctrl-C is the driver's (it records what finished and closes the cluster): a Ctrl-C
            client.run(_ignore_ctrl_c)  # at the terminal reaches every worker, and each printed a traceback
        futures = {}
        tag = uuid.uuid4().hex[:10]  # task keys unique to this call: Dask must not hand back another sweep's run
        for rid, params in todo:
            fut = client.submit(run_one, sw.model_dump(), sc.text, sc.source, str(sc.base_dir or ""), params, rid,
                                str(out), key=f"{sw.name}-{rid}-{tag}", retries=1, pure=False)
            futures[fut] = (rid, params)
        done = failed = 0
        recorded = set()
        try:
            for fut in as_completed(futures):
                rid, params = futures[fut]
                if fut.status == "finished":
                    rows[rid] = index_row(rid, params, metrics=fut.result())
                    done += 1
                else:
                    err = fut.exception()
                    rows[rid] = index_row(rid, params, error=f"{type(err).__name__}: {err}".splitlines()[0])
                    failed += 1
                recorded.add(fut)
                write_index(index_path, rows)
                if progress:
                    progress(done, failed, len(todo) - done - failed)
        except KeyboardInterrupt:
            # runs that finished while the driver waited (their files are in runs/) go into the index before
            # the cluster closes: a finished run is never left out of it, to be run again by --resume
            late = False
            for fut, (rid, params) in futures.items():
                if fut in recorded:
                    continue
                row = _recovered_row(out / "runs" / f"{rid}.nc", rid, params)  # its file is written: it finished
                if row is not None:
                    rows[rid], late = row, True
            if late:
                write_index(index_path, rows)
            raise
    finally:
        if own is not None:
            try:
                client.close()
                own.close()
            finally:
                deaf.close()
        atomic.remove_partial(out / "runs")  # what lost workers were writing when they died
    return rows


def summary_figures(out_dir) -> list[Path]:
    """Metric against the first parameter, one line per value of the second, per metric family."""
    from flexspace.io.plots import joint_panels

    out = Path(out_dir)
    rows = [r for r in read_index(out / "index.csv").values() if r["status"] == "ok"]
    if not rows:
        return []
    params = [c for c in rows[0] if c.startswith("param.")]
    p1 = params[0]
    p2 = params[1] if len(params) > 1 else None
    families = {}
    for c in rows[0]:
        if "." in c and not c.startswith("param.") and c.split(".")[0] in METRICS:
            families.setdefault(c.split(".")[0], []).append(c)
    def axis(col):
        """Numbers as they are; text values (a law's name, say) as categories in order of appearance."""
        vals = [r[col] for r in rows]
        try:
            return {v: float(v) for v in vals}, None
        except ValueError:
            cats = list(dict.fromkeys(vals))
            return {v: float(k) for k, v in enumerate(cats)}, (list(range(len(cats))), cats)

    x_of, ticks = axis(p1)
    g_of = axis(p2)[0] if p2 else None
    files = []
    for fam, cols in families.items():
        groups = sorted({r[p2] for r in rows}, key=g_of.get) if p2 else [None]
        series = []
        for g in groups:
            sel = sorted([r for r in rows if p2 is None or r[p2] == g], key=lambda r: x_of[r[p1]])
            x = np.array([x_of[r[p1]] for r in sel])
            for r in sel:
                bad = next((c for c in cols if r.get(c, "") != "" and not _number_cell(r[c])), None)
                if bad is not None:
                    raise OutputError(f"{out / 'index.csv'}: run {r['id']}: column '{bad}': {r[bad][:40]!r} is not a "
                                      "number (the file was edited?); rerun the sweep with --resume to run it again")
            y = np.array([[float(r[c]) if r.get(c, "") != "" else np.nan for c in cols] for r in sel])  # (a gap)
            series.append((f"{p2.removeprefix('param.')} = {g}" if p2 else fam, x, y, "o-"))
        unit = cols[0].split("[")[-1].rstrip("]") if "[" in cols[0] else ""
        names = [c.split(".", 1)[1].split(" [")[0] for c in cols]
        files += joint_panels(series, f"{fam} ({unit})", f"{fam} against {p1.removeprefix('param.')}",
                              out / f"summary-{fam}", n_panels=len(cols), panel_names=names,
                              xlabel=p1.removeprefix("param."), xticks=ticks)
    return files
