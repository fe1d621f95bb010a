"""Identification: fit robot parameters to measured time histories by least squares over simulations.

A record holds the times ``t``, the measured joint angles theta (rad) and the drive torques (N m) that
produced them. Each chosen parameter is a dotted key of the robot file (as in scenario overrides:
``joints.*.friction.mu``, ``joints.joint3.stiffness``, ``bodies.link1.EIy``), fitted as a **factor**
on the value the file gives (a ``*`` scales every joint or body that has the key by the same factor,
so values that differ per joint keep their ratios; several keys joined by ``+`` share one factor, e.g.
``bodies.*.EIy+bodies.*.EIz``). For a factor vector ``f`` the robot is rebuilt, simulated from the
record's first angles at rest under the recorded torques (a piecewise-linear table, evaluated at every
integrator stage), and compared at the record's samples:

    r(f) = [(theta_sim(t_k; f) - theta_meas(t_k)) / s_j]_(k, j),     min_f  |r(f)|^2 / 2

``s_j``: joint j's RMS motion about its start, so every joint counts alike. SciPy's trust-region
least squares works on ``log f`` (factors stay positive; steps are relative), with the Jacobian by
forward differences of the simulations (relative step ``diff_step`` = 1e-3: larger than round-off
needs, because a run with stick-slip friction is not a smooth function of the parameters at small
scales: a joint that barely sticks may slip after a change of 1e-9). Uncertainty: the Gauss-Newton covariance ``s^2 (J^T J)^-1`` with
``s^2 = |r|^2 / (m - n)`` the residual variance (valid when the model is right and the noise white):
the standard errors are relative (of log f) and the correlations say which parameters the record
cannot tell apart.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import get_args

import numpy as np
from pydantic import BaseModel

from flexspace.errors import ModelError, NumericalError
from flexspace.model import schema
from flexspace.model.overrides import scale_values
from flexspace.robot import robot_from_dict
from flexspace.simulation.inputs import table
from flexspace.simulation.driver import simulate, stop_if_interrupted


@dataclass
class Record:
    """Measured time histories: ``t`` (n,) s, uniformly sampled; ``joint_angles`` and
    ``drive_torques`` (n x n_joints), rad and N m, columns in the order of ``joints``."""

    t: np.ndarray
    joint_angles: np.ndarray
    drive_torques: np.ndarray
    joints: list
    source: str = "<record>"

    def __post_init__(self):
        from flexspace.analysis import checks

        src = self.source if isinstance(self.source, str) else str(self.source)
        self.source = src
        joints = self.joints
        if isinstance(joints, str) or not isinstance(joints, (list, tuple)) or \
                not all(isinstance(j, str) and j.strip() for j in joints):
            raise ModelError(f"{src}: joints: a list of joint names (text), one per column, not {joints!r}")
        twice = [j for j in dict.fromkeys(joints) if list(joints).count(j) > 1]
        if twice:
            raise ModelError(f"{src}: joints: '{twice[0]}' is given twice; each column is one joint")
        self.joints = list(joints)
        self.t = checks.real_array(self.t, f"{src}: t", "the sample times (s), real numbers")
        self.joint_angles = checks.real_array(self.joint_angles, f"{src}: joint angles",
                                              "an (n, n_joints) array of real numbers (rad)")
        self.drive_torques = checks.real_array(self.drive_torques, f"{src}: drive torques",
                                               "an (n, n_joints) array of real numbers (N m)")
        if self.t.ndim != 1:
            raise ModelError(f"{src}: t: must be a flat list of sample times (s), got an array of shape {self.t.shape}")
        n = self.t.size
        if n < 3:
            raise ModelError(f"{src}: a record needs at least 3 samples in time")
        for name, a in (("joint angles", self.joint_angles), ("drive torques", self.drive_torques)):
            if a.shape != (n, len(self.joints)):
                raise ModelError(f"{src}: {name}: expected shape ({n}, {len(self.joints)}), got {a.shape}")
        big = np.argwhere(np.abs(self.joint_angles) > checks.MAX_ANGLE)
        if big.size:
            k, j = big[0]
            raise ModelError(f"{src}: joint angles: {self.joint_angles[k, j]:g} rad at sample {k} of "
                             f"'{self.joints[j]}' is more than 3600 degrees (ten turns): the angles are in rad")
        h = np.diff(self.t)
        if np.any(h <= 0):
            k = int(np.argmax(h <= 0))
            raise ModelError(f"{src}: t: the samples must be uniformly spaced and increasing; t[{k + 1}] = {self.t[k + 1]:g} s follows "
                             f"t[{k}] = {self.t[k]:g} s")
        if np.abs(h - h.mean()).max() > 1e-6 * h.mean():
            raise ModelError(f"{src}: t: the samples must be uniformly spaced and increasing")

    @property
    def sample_dt(self) -> float:
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))


@dataclass
class FitResult:
    """``factors`` (n_p) on the file's values of ``parameters``, their relative standard errors
    ``std`` (of log f) and ``correlation``; ``rms`` (rad): residual RMS of the joint angles at the fit
    and at the nominal model (``rms_nominal``); ``fitted`` and ``nominal`` (n x n_joints) the
    simulated angles; ``evaluations``: simulations run."""

    parameters: list
    factors: np.ndarray
    std: np.ndarray
    correlation: np.ndarray
    rms: float
    rms_nominal: float
    record: Record
    fitted: np.ndarray
    nominal: np.ndarray
    evaluations: int
    message: str = ""
    notes: list = field(default_factory=list)

    def table(self) -> str:
        rows = ["| parameter | factor on the file's value | standard error (%) |", "|---|---|---|"]
        for p, f, s in zip(self.parameters, self.factors, self.std):
            rows.append(f"| `{p}` | {f:.5g} | {100 * s:.3g} |")
        rows += ["", f"Joint-angle residual RMS: {np.degrees(self.rms):.4g} deg at the fit, "
                 f"{np.degrees(self.rms_nominal):.4g} deg with the file's values; {self.evaluations} simulations."]
        if len(self.parameters) > 1:
            rows += ["", "Correlations: " + "; ".join(
                f"{self.parameters[i]} / {self.parameters[j]} {self.correlation[i, j]:+.2f}"
                for i in range(len(self.parameters)) for j in range(i + 1, len(self.parameters)))]
        return "\n".join(rows + self.notes)


def _keys(parameter: str) -> list:
    keys = [k.strip() for k in parameter.split("+")]
    if not parameter or any(not k for k in keys):
        raise ModelError(f"fit: parameter {parameter!r}: dotted robot-file keys joined by '+'")
    return keys


@functools.cache
def _integer_keys() -> frozenset:
    """The robot file's integer keys (mode counts): a count times a factor is no count."""
    return frozenset(name for m in vars(schema).values() if isinstance(m, type) and issubclass(m, BaseModel)
                     for name, f in m.model_fields.items() if int in (f.annotation, *get_args(f.annotation)))


def check_parameters(parameters, friction: str | None = None) -> None:
    """Each parameter's keys well formed, none an integer key, and none named twice or covered by a
    '*' of another (the number would be scaled by two factors, or a + group would keep one key); with
    ``friction = "off"`` none a friction key (it would act in no simulation)."""
    if isinstance(parameters, str) or not isinstance(parameters, (list, tuple)) or \
            not all(isinstance(p, str) for p in parameters):
        raise ModelError(f"fit: parameters must be a list of robot-file keys (e.g. ['joints.*.stiffness']), not "
                         f"{parameters!r}")
    keys = [(k, i, p) for i, p in enumerate(parameters) for k in _keys(p)]
    if friction == "off":
        for k, _, p in keys:
            if "friction" in k.split("."):
                raise ModelError(f"fit: parameter {p!r} scales joint friction, which friction = 'off' leaves out of "
                                 "every simulation; fit it with friction on, or leave it out")
    for a, (ka, ia, pa) in enumerate(keys):
        if ka.split(".")[-1] in _integer_keys():
            raise ModelError(f"fit: parameter {pa!r}{'' if ka == pa else f': {ka!r}'} is an integer key (a count), "
                             "which cannot be fitted as a factor")
        for kb, ib, pb in keys[a + 1:]:
            xa, xb = ka.split("."), kb.split(".")
            if len(xa) != len(xb) or not all(x == y or "*" in (x, y) for x, y in zip(xa, xb)):
                continue
            where = f"parameter {pa!r}" if ia == ib else f"parameters {pa!r} and {pb!r}"
            if ka != kb:
                wild, named = (ka, kb) if "*" in xa else (kb, ka)
                raise ModelError(f"fit: {where}: '{wild}' already covers '{named}' (its number would be scaled "
                                 "twice); give each key once")
            if ia == ib:
                raise ModelError(f"fit: {where}: the key '{ka}' is joined to itself; give each key once")
            raise ModelError(f"fit: parameter {pa!r} is given twice" if pa == pb else
                             f"fit: {where}: both scale '{ka}'; give each key once")


def check_keys(data: dict, parameters, source: str) -> None:
    """ModelError naming the parameter (not a scenario's ``overrides``, which the lookup is shared with) when one of
    its keys names no number of the robot file ``data``."""
    try:
        scale_values(data, {k: 1.0 for p in parameters for k in _keys(p)}, source)
    except ModelError as err:
        raise ModelError(str(err).replace(": overrides.'", ": parameter '", 1)) from None


MAX_SIMULATIONS = 10_000  # a fit's budget, at most: the search keeps every residual (a few thousand numbers each)


def check_budget(max_simulations, n_parameters: int, name: str = "max_simulations") -> int:
    """``max_simulations`` when it is an integer from ``n_parameters + 2`` (the nominal run, one step and
    the covariance's Jacobian) to MAX_SIMULATIONS; ModelError naming ``name`` otherwise."""
    if isinstance(max_simulations, (bool, np.bool_)) or not isinstance(max_simulations, (int, np.integer)) \
            or max_simulations < 2:
        raise ModelError(f"{name} must be an integer >= 2, got {max_simulations!r}")
    n = n_parameters
    if max_simulations < n + 2:
        raise ModelError(f"{name} = {max_simulations} is too few for {n} parameter(s): at least "
                         f"{n + 2} (the nominal run, one step and the {n} runs of the covariance's Jacobian)")
    if max_simulations > MAX_SIMULATIONS:
        raise ModelError(f"{name} = {max_simulations}: at most {MAX_SIMULATIONS:,} simulations (the search keeps "
                         "every residual it computed, and a fit that needs more does not converge: fit fewer parameters "
                         "or give a better start)")
    return int(max_simulations)


def check_bounds(bounds) -> tuple[float, float]:
    """``(lo, hi)`` of a fit's factors: two numbers with 0 < lo < 1 < hi; ModelError otherwise."""
    from flexspace.analysis import checks

    try:
        lo, hi = (checks.number(b, "fit: bounds") for b in bounds)
    except (TypeError, ValueError):
        raise ModelError(f"fit: bounds must be two numbers (lo, hi), got {checks.shown(bounds)}") from None
    if not (0 < lo < 1 < hi and np.isfinite(hi)):
        raise ModelError(f"fit: bounds must be (lo, hi) with 0 < lo < 1 < hi, got {checks.shown(bounds)}")
    return lo, hi


def check_step(record, dt: float) -> int:
    """The steps per sample of ``record`` at the RK4 step ``dt``: its sampling must be a whole multiple of it."""
    k = int(round(record.sample_dt / dt))
    if k < 1 or abs(k * dt - record.sample_dt) > 1e-9 * record.sample_dt:
        raise ModelError(f"fit: the record's sampling {record.sample_dt:g} s must be a multiple of dt = {dt:g} s")
    return k


def check_friction(robot, friction, name: str = "friction") -> None:
    """ModelError when ``friction`` asks for joint friction ('implicit', 'lagged') of a robot that has no
    friction joints (it would act in no simulation), as a scenario's integrator.friction."""
    if friction in ("implicit", "lagged") and robot.model.fr_body.size == 0:
        raise ModelError(f"{name} = '{friction}': the robot has no friction joints (no joint has a friction table); "
                         "leave it out or use 'off'")


def simulate_record(data: dict, record: Record, factors: dict | None = None, friction: str | None = None,
                    dt: float = 5e-4, source: str = "<robot>", base_dir=None):
    """The robot ``data`` (factors applied: {parameter: factor}) run under the record's torques from its
    first angles at rest; returns (robot, result)."""
    if factors is not None and not isinstance(factors, dict):
        raise ModelError(f"simulate_record: factors must be a dict {{parameter: factor}}, not {type(factors).__name__}")
    if not isinstance(record, Record):
        raise ModelError(f"record: a flexspace Record (analysis.identify.Record or io.records.load_record), not "
                         f"{type(record).__name__}")
    for p, f in (factors or {}).items():
        if isinstance(f, (bool, np.bool_)) or not isinstance(f, (int, float, np.integer, np.floating)) or \
                not (np.isfinite(f) and f > 0):
            raise ModelError(f"factors: {p!r}: a factor must be a positive finite number, not {f!r}")
    check_parameters(list(factors or {}))  # (a key twice would be dropped from this dict)
    scaled = {k: f for p, f in (factors or {}).items() for k in _keys(p)}
    check_keys(data, list(factors or {}), source)
    robot = robot_from_dict(scale_values(data, scaled, source), source, base_dir)
    names = [j.name for j in robot.joints]
    if names != list(record.joints):
        raise ModelError(f"{record.source}: the record's joints {list(record.joints)} are not the robot's {names}")
    q0 = robot.neutral()
    for j, th in zip(robot.joints, record.joint_angles[0]):
        q0[int(robot.model.qstart[j.motor])] = th
    U = record.drive_torques @ robot.joint_actuation().T
    kw = {} if friction is None else {"friction": friction}
    res = simulate(robot, float(record.t[-1] - record.t[0]), q0=q0, inputs=table(record.t - record.t[0], U, "linear"),
                   dt=dt, sample_dt=record.sample_dt, **kw)
    return robot, res


def fit(data: dict, record: Record, parameters, friction: str | None = None, dt: float = 5e-4,
        source: str = "<robot>", bounds=(0.1, 10.0), max_simulations: int = 50, diff_step: float = 1e-3,
        base_dir=None, method: str = "least-squares") -> FitResult:
    """Least-squares factors on ``parameters`` of the robot dict ``data`` that reproduce ``record``
    (module docstring). ``bounds``: the range of every factor; ``friction`` as in simulate."""
    from scipy.optimize import least_squares

    if method not in ("least-squares", "nelder-mead"):
        raise ModelError(f"fit: method must be 'least-squares' or 'nelder-mead', got {method!r}")
    if not isinstance(parameters, (list, tuple)) or not all(isinstance(p, str) for p in parameters):
        raise ModelError(f"fit: parameters must be a list of robot-file keys (e.g. ['joints.*.stiffness']), not "
                         f"{parameters!r}")
    parameters = list(parameters)
    if not parameters:
        raise ModelError("fit: give at least one parameter")
    check_parameters(parameters, friction)
    from flexspace.analysis import checks

    if not isinstance(data, dict):
        raise ModelError(f"fit: data must be the robot dict (as read from its TOML file), not {type(data).__name__}")
    if not isinstance(record, Record):
        raise ModelError(f"fit: record must be a flexspace Record (analysis.identify.Record or "
                         f"io.records.load_record), not {type(record).__name__}")
    lo, hi = check_bounds(bounds)
    for name, x in (("dt", dt), ("diff_step", diff_step)):
        try:
            v = checks.number(x, f"fit: {name}")
        except ModelError:
            v = float("nan")
        if not (np.isfinite(v) and v > 0):
            raise ModelError(f"fit: {name} must be a positive number, got {x!r}")
    dt, diff_step = checks.number(dt, "dt"), checks.number(diff_step, "diff_step")
    if not 1e-8 <= diff_step <= 0.1:
        raise ModelError(f"fit: diff_step = {diff_step:g}: the relative step of the factors' differences must be in "
                         "[1e-8, 0.1] (default 1e-3): a smaller one is lost in the simulations' round-off, a larger "
                         "one is no derivative")
    robot = robot_from_dict(data, source, base_dir)  # the robot's own problems named by its keys, before any scaling
    check_keys(data, parameters, source)
    check_friction(robot, friction, "fit: friction")
    check_budget(max_simulations, len(parameters), "fit: max_simulations")
    check_step(record, dt)  # (a record's sampling a whole multiple of dt)
    theta0 = record.joint_angles[0]
    scale = np.sqrt(np.mean((record.joint_angles - theta0) ** 2, axis=0))
    if np.any(scale == 0):
        raise ModelError(f"{record.source}: joint(s) {[j for j, s in zip(record.joints, scale) if s == 0]} do not move: "
                         "nothing to fit them to")
    n = len(parameters)
    count = [0]
    limit = [max_simulations - n]  # the search's share; the covariance's Jacobian takes the last n

    class _Budget(Exception):
        pass

    def angles(logf):
        if count[0] >= limit[0]:
            raise _Budget
        count[0] += 1
        robot, res = simulate_record(data, record, dict(zip(parameters, np.exp(logf))), friction, dt, source, base_dir)
        stop_if_interrupted(res, f"fit: simulation {count[0]}")
        if not res.ok:
            raise NumericalError(f"fit: the simulation with factors {np.round(np.exp(logf), 4).tolist()} failed: "
                                 f"{res.message}")
        return robot.joint_angles(res.q)

    def residual(logf):
        th = angles(logf)
        if th.shape != record.joint_angles.shape:
            raise NumericalError("fit: the simulation did not reach the end of the record")
        return ((th - record.joint_angles) / scale).ravel()

    memo = {}  # every point the search evaluated (a few thousand residuals each): none is simulated twice
    best = [None, np.inf]

    def fun(logf):
        key = tuple(np.round(logf, 15))
        if key not in memo:
            memo[key] = residual(logf)
            cost = float(np.sum(memo[key] ** 2))
            if cost < best[1]:
                best[:] = [np.array(logf, float), cost]
        return memo[key]

    def jac(logf):
        r0 = fun(logf)
        J = np.empty((r0.size, logf.size))
        for c in range(logf.size):  # forward differences of the simulations, a relative step of diff_step
            x = logf.copy()
            x[c] += diff_step if x[c] + diff_step <= np.log(hi) else -diff_step
            J[:, c] = (residual(x) - r0) / (x[c] - logf[c])
        return J

    def angles_of(r):
        return r.reshape(record.joint_angles.shape) * scale + record.joint_angles

    nominal = angles_of(fun(np.zeros(n)))
    stopped = False
    try:
        if method == "least-squares":
            sol = least_squares(fun, np.zeros(n), jac=jac, method="trf", bounds=(np.log(lo), np.log(hi)),
                                x_scale=1.0, max_nfev=max_simulations, ftol=1e-12, xtol=1e-6, gtol=1e-12)
            x, message = sol.x, sol.message
        else:  # derivative-free, for costs that jump (stick-slip): the simplex on |r|^2 / 2
            from scipy.optimize import minimize

            nm = minimize(lambda z: 0.5 * float(np.sum(fun(z) ** 2)), np.zeros(n), method="Nelder-Mead",
                          bounds=[(np.log(lo), np.log(hi))] * n,
                          options=dict(maxfev=max_simulations, xatol=1e-4, fatol=1e-10, initial_simplex=np.vstack(
                              [np.zeros(n), 0.1 * np.eye(n)])))
            x, message = nm.x, nm.message
    except _Budget:  # a hard cap: the best point simulated so far is the answer
        x, stopped = best[0], True
        message = f"stopped at the budget of {max_simulations} simulations (max_simulations)"
    limit[0] = max_simulations
    if tuple(np.round(x, 15)) not in memo:  # (a search's answer is one of its points; else the best one)
        x = best[0]
    r = fun(x)
    m = r.size
    J = jac(x)  # the covariance's Jacobian (a jump inside its step makes it a poor local model: notes)
    s2 = float(np.sum(r ** 2)) / max(m - n, 1)
    notes = []
    if _has_stiction(data):
        notes.append("Note: the robot's friction sticks and slips (Karnopp stiction): a run is then a discontinuous "
                     "function of the friction parameters (a joint that just sticks slips after a change of 1e-5), "
                     "so gradients and these standard errors are unreliable; fit with law = 'tanh' (regularised) "
                     "or method = 'nelder-mead'")
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        cov = np.full((n, n), np.inf)
        notes.append("Note: the record does not determine the parameters (singular J^T J): no uncertainty")
    std = np.sqrt(np.abs(np.diag(cov)))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(std, std)
    f = np.exp(x)
    at_bound = [p for p, x in zip(parameters, f) if x <= lo * 1.0001 or x >= hi * 0.9999]
    if stopped:
        notes.append(f"Note: the fit {message}, before it converged: raise --max-simulations")
    if at_bound:
        notes.append(f"Note: at a bound of {bounds}: {', '.join(at_bound)}")
    fitted = angles_of(r)

    def rms(th):
        return float(np.sqrt(np.mean((th - record.joint_angles) ** 2)))

    return FitResult(parameters, f, std, corr, rms(fitted), rms(nominal), record, fitted, nominal, count[0],
                     str(message), notes)


def _has_stiction(data: dict) -> bool:
    """Whether any friction table of the robot dict sticks (coulomb and stribeck stick by default)."""
    for j in data.get("joints", []):
        for ax in j.get("axes", [j]) if j.get("type") == "cardan" else [j]:
            fr = ax.get("friction")
            if isinstance(fr, dict) and fr.get("stiction", fr.get("law", "coulomb") in ("coulomb", "stribeck")):
                return True
    return False
