"""Is a flexible model converged in its shapes? The same run at increasing mode counts.

Every beam of the robot gets ``modes_y = modes_z = n`` (planes that are rigid stay rigid) for each
``n`` of ``counts``; the run is repeated and its joint angles and beam tip deflections are compared
with those of the largest count. A model is converged when one more step of ``n`` changes the
results by less than what the user needs; the table says how much it changes.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from flexspace.errors import ModelError
from flexspace.model.beam import BASES, MAX_MODES_PER_PLANE
from flexspace.robot import Robot, robot_from_dict, tip_deflections
from flexspace.simulation.driver import simulate, stop_if_interrupted


@dataclass
class ConvergenceStudy:
    """Results of :func:`mode_convergence`: per mode count, the largest change (against the largest
    count) of each joint angle (rad) and of each beam's tip deflection (m) over the run."""

    counts: list[int]
    joints: list[str]
    beams: list[str]
    angle_change: np.ndarray  # (len(counts), n_joints), rad
    tip_change: np.ndarray  # (len(counts), n_beams), m
    tip_peak: np.ndarray  # (n_beams,), m: the largest tip deflection of the finest model
    angle_peak: np.ndarray  # (n_joints,), rad: the largest joint motion of the finest model
    t: np.ndarray = field(repr=False, default=None)
    angles: list = field(repr=False, default_factory=list)  # per count, (n, n_joints) rad
    tips: list = field(repr=False, default_factory=list)  # per count, (n, n_beams) m
    messages: list = field(default_factory=list)
    failed: list = field(default_factory=list)  # the counts whose run did not finish (compared up to where it stopped)

    def table(self) -> str:
        """A Markdown table: per count the worst joint-angle change (deg) and tip change (% of peak)."""
        head = "| modes per plane | max joint-angle change (deg) | worst joint | max tip change (% of its peak) |"
        rows = [head, "|---|---|---|---|"]
        for k, n in enumerate(self.counts):
            j = int(np.argmax(self.angle_change[k])) if self.joints else 0
            tip = (self.tip_change[k] / np.maximum(self.tip_peak, 1e-300)).max() if self.beams else 0.0
            ref = " (reference)" if k == len(self.counts) - 1 else ""
            ref += " (run failed)" if n in self.failed else ""
            rows.append(f"| {n}{ref} | {np.degrees(self.angle_change[k].max()) if self.joints else 0:.4g} | "
                        f"{self.joints[j] if self.joints else '-'} | {100 * tip:.3g} |")
        return "\n".join(rows)


def _short_text(x) -> str:
    text = repr(str(x))
    return text if len(text) <= 60 else text[:57] + "..."


def with_modes(data: dict, n: int, basis: str | None = None) -> dict:
    """A copy of the robot dict with ``n`` normal modes per flexible plane of every beam (and, when
    given, every beam's ``basis``: "interface", "craig-bampton" or "cantilever")."""
    if not isinstance(data, dict) or not isinstance(data.get("bodies"), list):
        raise ModelError(f"with_modes: data must be a robot dict (with a 'bodies' list), not {type(data).__name__}")
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or not 1 <= n <= MAX_MODES_PER_PLANE:
        raise ModelError(f"with_modes: n must be an integer mode count in [1, {MAX_MODES_PER_PLANE}] per plane, not {n!r}")
    if basis is not None and basis not in BASES:
        raise ModelError(f"with_modes: basis must be one of {', '.join(BASES)} or None, not {basis!r}")
    d = copy.deepcopy(data)
    for b in d["bodies"]:
        if isinstance(b, dict) and b.get("type") == "beam":
            for key in ("modes_y", "modes_z"):
                v = b.get(key, 1)  # a value that is no count is left for the robot's validation to name
                if isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0:
                    b[key] = n
            if basis is not None:
                b["basis"] = basis
    return d


def _tip_deflections(robot: Robot, q: np.ndarray):
    """Beam names and their tip deflections (m), a column each (flexspace.robot.tip_deflections)."""
    found = list(tip_deflections(robot, q))
    return [b.name for b, _ in found], (np.column_stack([d for _, d in found]) if found else np.zeros((q.shape[0], 0)))


def mode_convergence(data: dict, counts=(1, 2, 3, 4, 6), t_end: float = 2.0, source: str = "<dict>",
                     basis: str | None = None, base_dir=None, **simulate_kw) -> ConvergenceStudy:
    """Simulate the robot ``data`` (a robot dict, as read from its TOML) for ``t_end`` s at each mode
    count of ``counts`` (increasing; the last is the reference) with ``simulate_kw`` (inputs, dt,
    sample_dt, friction, ...; ``inputs`` may be a function of the robot), and compare. ``basis``: every
    beam's basis for the study (default: each beam's own). ``base_dir``: the directory relative paths
    of the robot (modal ``data`` files) are read from; default: the directory of ``source`` when it
    names a file, as the robot file's own loading does. The robot needs a beam with modes (the counts
    vary only beams; a modal body keeps its FE modes)."""
    raw = list(counts) if isinstance(counts, (list, tuple, np.ndarray)) else None
    if raw is None or not all(isinstance(c, (int, np.integer)) and not isinstance(c, bool) for c in raw):
        raise ModelError(f"counts: a list of integer mode counts, not {counts!r}")
    counts = sorted(int(c) for c in raw)
    if len(counts) < 2 or counts[0] < 1 or len(set(counts)) != len(counts):
        raise ModelError(f"counts: at least two different mode counts, each >= 1, not {raw}")
    if counts[-1] > MAX_MODES_PER_PLANE:  # the robot file's limit, named by the argument that gave the count
        raise ModelError(f"counts: {counts[-1]} modes per plane is more than a beam gives ({MAX_MODES_PER_PLANE}: "
                         f"Euler-Bernoulli theory is not valid that high); give counts from 1 to {MAX_MODES_PER_PLANE}")
    if not isinstance(data, dict) or not isinstance(data.get("bodies"), list):
        got = (f"the text {_short_text(data)}" if isinstance(data, (str, Path))
               else "a dict without a 'bodies' list" if isinstance(data, dict) else type(data).__name__)
        hint = " (a path: read the file first, tomllib.load, and pass the dict with source=PATH)" \
            if isinstance(data, (str, Path)) else ""
        raise ModelError(f"{source}: a robot dict with 'bodies' (as read from its TOML file) for data, not {got}{hint}")
    import inspect

    known = set(inspect.signature(simulate).parameters) - {"robot", "t_end"}
    unknown = [k for k in simulate_kw if k not in known]
    if unknown:
        raise ModelError(f"mode_convergence: {unknown[0]!r} is not an option of simulate (the study passes the rest "
                         f"of its keywords to it: {', '.join(sorted(known))})")
    if basis is not None and basis not in BASES:
        raise ModelError(f"basis: one of {', '.join(BASES)}, not {basis!r}")
    if base_dir is None and isinstance(source, str) and Path(source).is_file():
        base_dir = Path(source).parent
    varied = [b.get("name", "?") for b in data["bodies"] if isinstance(b, dict) and b.get("type") == "beam"
              and any(not isinstance(b.get(k, 1), int) or isinstance(b.get(k, 1), bool) or b.get(k, 1) > 0
                      for k in ("modes_y", "modes_z"))]
    if not varied:
        raise ModelError(f"{source}: the mode convergence study varies the mode counts of beams, and the robot has "
                         "no beam with modes (rigid and modal bodies keep theirs): there is nothing to converge")
    # every model built before any run: a count the robot file cannot take is found before hours of runs
    robots = [robot_from_dict(with_modes(data, n, basis), f"{source} ({n} modes per plane)", base_dir) for n in counts]
    _refuse_sized_keywords(simulate_kw, robots, counts)
    runs = []
    for n, robot in zip(counts, robots):
        kw = {k: (x(robot) if _is_factory(x) else x) for k, x in simulate_kw.items()}
        res = simulate(robot, t_end, **kw)
        stop_if_interrupted(res, f"the convergence study's run at {n} modes per plane")
        runs.append((robot, res))
    t = runs[-1][1].t
    joints = [j.name for j in runs[-1][0].joints]
    angles, tips, msgs, failed = [], [], [], []
    beams = []
    for (robot, res), n in zip(runs, counts):
        k = min(res.t.size, t.size)
        if not res.ok:
            msgs.append(f"{n} modes per plane: {res.message}")
            failed.append(n)
        angles.append(robot.joint_angles(res.q[:k]))
        beams, tip = _tip_deflections(robot, res.q[:k])
        tips.append(tip)
        msgs += [f"{n} modes per plane: {w}" for w in res.warnings]
    k = min(a.shape[0] for a in angles)
    ref_a, ref_t = angles[-1][:k], tips[-1][:k]
    dA = np.array([np.abs(a[:k] - ref_a).max(axis=0) for a in angles])
    dT = np.array([np.abs(x[:k] - ref_t).max(axis=0) if x.size else np.zeros(0) for x in tips])
    return ConvergenceStudy(counts, joints, beams, dA, dT.reshape(len(counts), -1),
                            np.abs(ref_t).max(axis=0) if ref_t.size else np.zeros(0),
                            np.abs(ref_a - ref_a[0]).max(axis=0), t[:k], angles, tips, msgs, failed)


def robot_inputs(factory):
    """Mark ``factory(robot) -> value`` so that :func:`mode_convergence` builds that keyword's value for
    each model: ``inputs=robot_inputs(lambda r: r.joint_actuation() @ tau)``, and the same for ``q0``,
    ``v0`` or ``motion`` (their sizes nq and nv change with the mode count)."""
    factory.__robot_factory__ = True
    return factory


def _per_plane(n: int) -> str:
    return f"{n} mode{'' if n == 1 else 's'} per plane"


def _is_factory(x) -> bool:
    return callable(x) and getattr(x, "__robot_factory__", False) is True


def _refuse_sized_keywords(kw: dict, robots: list, counts: list) -> None:
    """ModelError for a simulate keyword whose size is one model's: ``q0`` (nq entries), ``v0`` (nv), an
    ``inputs`` array, table (nv channels), SineInput of nv entries or controller built for one robot,
    and a ``motion`` label that some of the models lack (a modal coordinate). Given as a function of the
    robot (:func:`robot_inputs`) each is built per model instead."""
    first, last = robots[0], robots[-1]
    sizes = {"q0": ("nq", first.nq, last.nq), "v0": ("nv", first.nv, last.nv)}
    hint = "give it as a function of the robot marked with analysis.convergence.robot_inputs, built for each model"

    def changes(what, a, b):
        return (f"{what} changes with the mode count ({a} at {_per_plane(counts[0])}, {b} at {counts[-1]})"
                if a != b else f"it is built for one model (the study builds one per mode count)")

    for key in ("q0", "v0"):
        x = kw.get(key)
        if x is not None and not _is_factory(x):
            name, a, b = sizes[key]
            raise ModelError(f"mode_convergence: {key}: has {name} entries, and {changes(name, a, b)}; {hint}, or "
                             "leave it out (the neutral pose at rest)")
    x = kw.get("inputs")
    if x is not None and not _is_factory(x):
        from flexspace.simulation.inputs import TimeTable
        from flexspace.simulation.integrate import SineInput

        sized = None
        if isinstance(x, TimeTable):
            sized = "a table of nv channels"
        elif isinstance(x, SineInput):
            if any(np.size(getattr(x, f)) > 1 for f in ("u0", "amplitude", "omega", "phase") if getattr(x, f) is not None):
                sized = "a SineInput of nv entries"
        elif isinstance(getattr(x, "robot", None), Robot):
            sized = f"a {type(x).__name__} built for one robot"
        elif not callable(x):
            sized = "a constant input of nv numbers"
        if sized:
            raise ModelError(f"mode_convergence: inputs: {sized}, and {changes('nv', first.nv, last.nv)}; {hint}")
    motion = kw.get("motion")
    if isinstance(motion, dict):
        for label in motion:
            lacking = [n for n, r in zip(counts, robots) if label not in r.v_labels]
            if lacking and len(lacking) < len(counts):  # (a label of no model: simulate names it)
                raise ModelError(f"mode_convergence: motion: {label!r} is a coordinate of some models only (not at "
                                 f"{', '.join(map(str, lacking))} modes per plane); prescribe joint or base coordinates")
