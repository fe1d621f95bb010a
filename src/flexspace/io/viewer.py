"""The 3-D viewer page of a result file (``flexspace view RESULT.nc``): one self-contained HTML file
that plays the run in a browser, offline (three.js and the data inlined; no server, no network).

Python computes everything physical, per frame, from the robot description embedded in the file
(rebuilt with ``robot_from_dict``) and the recorded coordinates ``q``:

- every tree body's pose (``Robot.body_poses``: origin in m, attitude as a unit quaternion), once
  with the recorded ``q`` and once with the link modal coordinates set to zero ("undeformed": the
  same joint angles and joint deflections, straight links), so the page can draw
  ``undeformed + scale x (deformed - undeformed)`` for any deformation scale;
- the deflected centre line of every beam at ``stations`` points along it (and the nodes of modal
  bodies): ``r_i + A_i (x + Phi(x) a + foreshortening)``, the same point kinematics as
  ``Robot.point`` (eqs. 10-12), vectorised over the frames;
- the joint angles (deg) for the curves beside the 3-D view.

The page draws the bodies as simple solids sized from the description (docs/viewer.md): rigid
bodies as the uniform box with the same mass and principal inertia about the mass centre, beams as
solid aluminium tubes of the beam's mass per length, rotors as steel cylinders of their mass along the
joint axis; the joint frames as small axes. Frames are downsampled to at most ``max_fps`` per
second of simulated time. Written atomically (io/atomic.py).
"""

from __future__ import annotations

import base64
import html
import json
import math
import re
from importlib import resources
from pathlib import Path

import numpy as np

from flexspace.analysis.checks import number
from flexspace.errors import ModelError
from flexspace.io.atomic import atomic_write

MAX_FPS = 100.0  # frames per second of simulated time, at most
MAX_FPS_LIMIT = 1000.0  # the largest --fps taken
MAX_SCALE = 1e6  # the largest deformation scale taken, here and by plot --scale
STATIONS = 16  # points along each beam's centre line
MAX_NODES = 32  # nodes drawn per modal body, at most
RHO_BEAM = 2700.0  # kg/m^3: a beam is drawn as a solid aluminium rod of its mass per length rhoA
RHO_ROTOR = 7850.0  # kg/m^3: a rotor is drawn as a steel cylinder of its mass, length = diameter


def _asset(name: str) -> str:
    return resources.files("flexspace.io").joinpath("viewer_assets", name).read_text(encoding="utf-8")


def robot_of(ds, source: str = "result"):
    """The Robot a result file was computed with, rebuilt from its embedded description."""
    from flexspace.robot import robot_from_dict

    text = ds.attrs.get("robot")
    if not text:
        raise ModelError(f"{source}: the result has no embedded robot description (attribute 'robot')")
    try:
        data = json.loads(text)
    except ValueError as err:
        raise ModelError(f"{source}: attribute 'robot' is not valid JSON ({err})") from None
    robot = robot_from_dict(data, f"{source}: embedded robot")
    labels = [str(x) for x in ds.q_coord.values] if "q_coord" in ds.coords else None
    if labels is not None and labels != list(robot.q_labels):
        k = next((i for i, (a, b) in enumerate(zip(labels, robot.q_labels)) if a != b), min(len(labels), robot.nq))
        got = repr(labels[k]) if k < len(labels) else "nothing"
        want = repr(robot.q_labels[k]) if k < robot.nq else "nothing"
        raise ModelError(f"{source}: q_coord does not match the embedded robot's coordinates ({len(labels)} labels, "
                         f"the robot has {robot.nq}; q_coord[{k}] is {got}, the robot's is {want}): an edited or "
                         "foreign file")
    return robot


def frame_indices(t: np.ndarray, max_fps: float = MAX_FPS) -> np.ndarray:
    """Indices of the samples shown: every ``stride``-th, so that frames are at least ``1/max_fps``
    s of simulated time apart (the sample spacing is the median of the time steps)."""
    if isinstance(max_fps, (bool, np.bool_)) or not isinstance(max_fps, (int, float, np.integer, np.floating)) \
            or not 0 < max_fps < math.inf:
        raise ModelError(f"max_fps: must be a real number > 0 (frames per second of simulated time), not {max_fps!r:.60}")
    n = len(t)
    if n < 2:
        return np.arange(n)
    dt = float(np.median(np.diff(t)))
    stride = max(1, math.ceil((1.0 / max_fps) / dt - 1e-9)) if dt > 0 else 1
    return np.arange(0, n, stride)


def _quat(A: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w: three.js order) of direction cosine matrices (..., 3, 3)
    that map body to absolute coordinates."""
    from scipy.spatial.transform import Rotation

    sh = A.shape[:-2]
    return Rotation.from_matrix(A.reshape(-1, 3, 3)).as_quat().reshape(*sh, 4)


def _modal_q_index(robot, i: int) -> list[int]:
    tb = robot.description.tree[i]
    return [robot.q_labels.index(f"{tb.name}.{lab}") for lab in tb.body.mode_labels]


def _points_of(robot, i: int, stations: int):
    """Body-frame points drawn for flexible body ``i``: (x along the beam (m) or None, pos (k x 3),
    Phi (k x 3 x s), G (k x s x s) or None)."""
    body = robot.description.tree[i].body
    if body.kind == "beam":
        xs = np.linspace(0.0, body.length, stations)
        mk = [body.marker([float(x), 0.0, 0.0], f"viewer: beam '{body.name}'") for x in xs]
        G = None if any(m.G is None for m in mk) else np.array([m.G for m in mk])
        return xs, np.array([m.pos for m in mk]), np.array([m.phi for m in mk]), G
    nd = body.nodes  # modal body: its nodes (at most MAX_NODES of them, evenly picked)
    k = np.unique(np.linspace(0, len(nd["positions"]) - 1, min(MAX_NODES, len(nd["positions"]))).astype(int))
    return None, np.asarray(nd["positions"])[k], np.asarray(nd["Phi"])[k], None


def _box(body) -> dict:
    """The uniform box with ``body``'s mass and principal inertia about its mass centre."""
    inv = body.inv
    m = float(inv.mass)
    c = np.asarray(inv.S0, float) / m
    Ic = np.asarray(inv.I0, float) - m * (c @ c * np.eye(3) - np.outer(c, c))
    w, R = np.linalg.eigh(0.5 * (Ic + Ic.T))
    if np.linalg.det(R) < 0:
        R[:, 0] *= -1
    s = w.sum()
    size = np.sqrt(np.maximum(6.0 * (s - 2.0 * w) / m, 0.0))  # a^2 = 6 (I_b + I_c - I_a) / m
    return {"type": "box", "size": size.tolist(), "center": c.tolist(), "quat": _quat(R).tolist()}


def scene(robot, ds, source: str = "result", max_fps: float = MAX_FPS, stations: int = STATIONS) -> dict:
    """Everything the page draws, per frame, as a JSON-ready dict (float arrays base64 Float32)."""
    t_all = np.asarray(ds.time.values, float)
    q_all = np.asarray(ds.q.values, float)
    if q_all.ndim != 2 or q_all.shape[1] != robot.nq or q_all.shape[0] != t_all.size:
        raise ModelError(f"{source}: q has shape {q_all.shape}, expected ({t_all.size}, {robot.nq})")
    notes = []
    good = np.isfinite(q_all).all(axis=1) & np.isfinite(t_all)
    keep = np.arange(t_all.size)
    if not good.all():  # play what there is, up to the first sample that is not finite
        first = int(np.argmin(good))
        notes.append(f"{t_all.size - first} sample(s) from t = {t_all[first]:.6g} s on are not shown "
                     "(non-finite values)")
        keep = keep[:first]
        t_all, q_all = t_all[keep], q_all[keep]
    if t_all.size == 0:
        raise ModelError(f"{source}: the result has no sample with finite values to show")
    idx = frame_indices(t_all, max_fps)
    t, q = t_all[idx], q_all[idx]
    F, tree = len(t), robot.description.tree
    nb = len(tree)

    modal = [k for i, tb in enumerate(tree) if tb.body.kind in ("beam", "modal") for k in _modal_q_index(robot, i)]
    q0 = q.copy()  # undeformed: the links' modal coordinates zero, the joints as they are
    q0[:, modal] = 0.0
    pos, A = robot.body_poses_batch(q)
    pos0, A0 = robot.body_poses_batch(q0)

    bodies, flex, pts, local = [], [], [], []
    extent = []
    for i, tb in enumerate(tree):
        b = tb.body
        entry = {"name": tb.name, "kind": b.kind, "parent": int(tb.parent), "shape": None}
        if b.kind in ("beam", "modal"):
            _, P, Phi, G = _points_of(robot, i, stations)
            a = q[:, _modal_q_index(robot, i)]  # F x s
            loc = P[None] + np.einsum("kcs,fs->fkc", Phi, a)  # body frame, F x k x 3
            if G is not None:  # foreshortening -1/2 a^T G a along body x (geometric stiffening)
                loc[:, :, 0] -= 0.5 * np.einsum("fs,kse,fe->fk", a, G, a)
            world = pos[:, i, None, :] + np.einsum("fcd,fkd->fkc", A[:, i], loc)
            entry["shape"] = {"type": "tube" if b.kind == "beam" else "nodes", "first": len(local),
                              "count": len(P)}
            if b.kind == "beam":
                entry["shape"]["radius"] = max(math.sqrt(b.beam.rhoA / (math.pi * RHO_BEAM)), b.length / 200)
                entry["shape"]["length"] = float(b.length)
            flex.append(i)
            pts.append(world)
            local.extend(P.tolist())
        elif b.kind == "rotor" and b.inv.mass > 0:
            r = (float(b.inv.mass) / (2 * math.pi * RHO_ROTOR)) ** (1 / 3)
            entry["shape"] = {"type": "cylinder", "radius": r, "length": 2 * r, "axis": np.asarray(tb.axis, float).tolist()}
        elif b.kind == "rigid" and b.inv.mass > 0:
            entry["shape"] = _box(b)
        bodies.append(entry)
    pts = np.concatenate(pts, axis=1) if pts else np.zeros((F, 0, 3))
    allp = np.concatenate([pos.reshape(-1, 3), pts.reshape(-1, 3)])
    lo, hi = allp.min(0), allp.max(0)
    for e in bodies:  # the solids' size counts too (the base box is often the largest thing)
        s = e["shape"]
        if s and s["type"] == "box":
            extent.append(float(np.linalg.norm(s["size"])) + 2 * float(np.linalg.norm(s["center"])))
    reach = 0.5 * max(extent, default=0.0)  # a box reaches this far from its body origin, at most
    floor = float(lo[2] - reach)  # the grid goes below everything drawn
    size = float(max(np.linalg.norm(hi - lo), 2 * reach, 1e-3))

    joints = [{"name": j.name, "body": int(j.link), "axis": np.asarray(tree[j.motor].axis, float).tolist()}
              for j in robot.joints]
    theta = np.degrees(robot.joint_angles(q))
    curves = {"angle": _b64(theta), "names": [j.name for j in robot.joints]}
    if "joint_angle_desired" in ds.variables:
        des = np.asarray(ds.joint_angle_desired.values, float)[keep][idx]
        if des.shape == theta.shape:
            curves["desired"] = _b64(np.degrees(des))
    tip = flex[-1] if flex else None  # the tip reported by the page: the last flexible body's last point
    status = str(ds.attrs.get("status", "ok"))
    if status != "ok":
        msg = str(ds.attrs.get("message", "")).strip()
        notes.insert(0, f"This run {status} at t = {float(ds.attrs.get('t_reached', t_all[-1])):.6g} s"
                        + (f": {msg}" if msg else "") + f". The page plays the {t_all.size} sample(s) computed "
                        f"before it (up to t = {t_all[-1]:.6g} s).")
    return {
        "title": str(ds.attrs.get("title", f"flexspace run {source}")),
        "scenario": str(ds.attrs.get("scenario_name", "")), "variant": str(ds.attrs.get("variant", "")),
        "status": status, "notes": notes, "version": str(ds.attrs.get("flexspace_version", "")),
        "nFrames": F, "nBodies": nb, "nPoints": int(pts.shape[1]),
        "time": _b64(t), "pos": _b64(pos), "quat": _b64(_quat(A)), "pos0": _b64(pos0), "quat0": _b64(_quat(A0)),
        "points": _b64(pts), "local": _b64(np.array(local).reshape(-1, 3)),
        "bodies": bodies, "joints": joints, "curves": curves,
        "tipBody": tip, "bbox": [lo.tolist(), hi.tolist()], "size": size, "floor": floor,
        "sampleStride": int(idx[1] - idx[0]) if F > 1 else 1,
    }


def _b64(a) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype="<f4").tobytes()).decode("ascii")


def page(data: dict, scale: float = 1.0) -> str:
    """The HTML text of the page for ``data`` (from :func:`scene`), the deformation scale ``scale``
    preselected."""
    blob = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    parts = {"TITLE": html.escape(data["title"]), "SCALE": f"{float(scale):g}",
             "THREE": _asset("three.viewer.min.js").replace("</script", "<\\/script"),
             "VIEWER_JS": _asset("viewer.js"), "DATA": blob}
    return re.sub(r"%%([A-Z_]+)%%", lambda m: parts[m.group(1)], _asset("viewer.html"))


def check_fps(max_fps, t, name: str = "max_fps") -> float:
    """``max_fps`` (frames per second of simulated time, at most) if the page it gives plays the run: a
    finite number at most MAX_FPS_LIMIT (beyond, frames past any screen's rate) whose frame spacing
    ``1 / max_fps`` is not longer than the run of sample times ``t`` (else the page shows its first frame
    only); ModelError naming ``name`` otherwise."""
    fps = number(max_fps, name)
    if not (math.isfinite(fps) and 0 < fps <= MAX_FPS_LIMIT):
        raise ModelError(f"{name}: the frame rate must be a finite number in (0, {MAX_FPS_LIMIT:g}] per second "
                         f"of simulated time, not {fps:g}")
    t = np.asarray(t, float)
    span = float(t[-1] - t[0]) if t.size > 1 else 0.0
    if span > 0 and 1.0 / fps > span * (1 + 1e-9):
        raise ModelError(f"{name}: {fps:g} frames per second puts frames {1.0 / fps:g} s apart, longer than the run "
                         f"({span:g} s): the page would show its first frame only; give at least {1.0 / span:.3g} "
                         f"(at most {MAX_FPS_LIMIT:g})")
    return fps


def write_page(robot, ds, path, source: str = "result", scale: float = 1.0, max_fps: float = MAX_FPS,
               names=("scale", "max_fps")) -> Path:
    """Write the viewer page of result ``ds`` (run with ``robot``) to ``path``, atomically. ``names``: how
    the caller calls the scale and the frame rate in its messages."""
    # bounded as plot --scale: beyond, the links are drawn past any view, and frames past any screen's rate
    scale = number(scale, names[0])
    if not (math.isfinite(scale) and 0 <= scale <= MAX_SCALE):
        raise ModelError(f"{names[0]}: the deformation scale must be a finite number in [0, {MAX_SCALE:g}], not "
                         f"{scale:g}")
    max_fps = check_fps(max_fps, np.asarray(ds.time.values, float), names[1])
    text = page(scene(robot, ds, source, max_fps), scale)
    path = Path(path)
    with atomic_write(path, "w", encoding="utf-8") as f:
        f.write(text)
    return path


def view(result, out=None, scale: float = 1.0, max_fps: float = MAX_FPS, names=("scale", "max_fps")) -> Path:
    """``flexspace view``: the page of result file ``result`` at ``out`` (default: beside it,
    ``.html``). ModelError (one line) for a missing file, a file that is not a flexspace result,
    or one without a usable robot description."""
    from flexspace.io.atomic import files_free, not_an_input
    from flexspace.io.results import load_result

    result = Path(result)
    out = result.with_suffix(".html") if out is None else Path(out)
    if out.suffix.lower() not in (".html", ".htm") and not out.is_dir():  # a directory: write_page says so
        raise ModelError(f"{out}: the viewer writes an HTML page; give a file ending in .html")
    not_an_input(out, [result], "view -o")
    if not out.is_dir():
        files_free([out], "view")
    ds = load_result(result)
    robot = robot_of(ds, str(result))
    return write_page(robot, ds, out, str(result), scale, max_fps, names)
