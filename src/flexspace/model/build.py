"""Build the kinematic tree and its flat arrays from a validated robot description.

Joints of the file expand into tree bodies the way the paper models them (§2.2, Fig. 4):
- a Cardan joint is two revolutes with a massless cross between them;
- a flexible revolute (Spong) is a rotor body on the motor-side revolute (theta-) and
  the outboard body on a second revolute about the same axis (theta+, the elastic
  deflection) carrying the spring k and damper c (eq. 34);
- a rigid revolute with a rotor keeps the rotor on the joint coordinate and welds the
  outboard body to it (the k -> infinity limit of the Spong joint). Where the outboard
  body's frame origin (the joint point) has no deformation, as on any rigid body or a beam
  root, the rotor is merged into it: one tree body instead of two (as Pinocchio merges
  bodies on fixed joints), the same mechanics at about half the cost.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path

import numpy as np
import scipy.linalg

from flexspace.errors import ModelError

from . import beam as beam_modes
from . import invariants as inv
from .compiled import FIXED, FREE, GN_POINTS, LAW_CODES, N_FR_PAR, REVOLUTE, ModelArrays
from .compiled import (FR_MUD, FR_MUS, FR_PRELOAD, FR_RB, FR_RN, FR_RP, FR_SIG0, FR_SIG1, FR_STICK, FR_USE_BEND,
                       FR_USE_FORCE, FR_USE_PRE, FR_VISC, FR_VS, FR_VSTICK, FR_VSTR)
from .schema import MAX_LENGTH, MAX_MAGNITUDE, BeamBody, CardanJoint, FixedJoint, FreeJoint, MasslessBody, ModalBody, RigidBody


@dataclass
class Marker:
    """A point of a body: undeformed position (m) and mode shapes there (3 x s)."""

    pos: np.ndarray
    phi: np.ndarray
    psi: np.ndarray
    rot: np.ndarray = field(default_factory=lambda: np.eye(3))
    G: np.ndarray | None = None  # slope gram G(x) (s x s, 1/m): axial foreshortening -1/2 a^T G a; None: none
    H: np.ndarray | None = None  # twist form (s x s, 1/m^2): the section's twist 1/2 a^T H a; None: none


@dataclass
class PhysicalBody:
    """A body of the description with its invariants and how to find points on it."""

    name: str
    kind: str  # rigid | massless | beam | modal | rotor
    inv: inv.Invariants
    K: np.ndarray
    C: np.ndarray
    mode_labels: list[str]
    length: float = 0.0  # beams
    beam: BeamBody | None = None
    nodes: dict | None = None  # modal: positions, Phi, Psi, names
    frequencies: np.ndarray | None = None  # rad/s, undamped, clamped at the frame
    mode_roots: np.ndarray | None = None  # beams: beta_n L
    shapes: beam_modes.InterfaceBasis | None = None  # beams with an augmented basis ("interface", "craig-bampton")
    geo: inv.GeometricStiffening | None = None  # beams with geometric_stiffening

    @property
    def n_modes(self) -> int:
        return self.K.shape[0]

    @cached_property
    def tip(self) -> "Marker":
        """A beam's tip marker, computed once (its shapes take a root search of the beam's modes: about
        0.2 ms, which the checks of every linearisation and run would otherwise pay)."""
        return self.marker("tip", f"beam '{self.name}'")

    def marker(self, at, where: str) -> Marker:
        s = self.n_modes
        zero = np.zeros((3, s))
        if self.kind == "beam":
            if isinstance(at, str):
                if at not in ("tip", "root"):
                    raise ModelError(f"{where}: '{at}' is not a point of beam '{self.name}' (use 'tip', 'root' or [x, 0, 0])")
                x = self.length if at == "tip" else 0.0
            else:
                x, y, z = at
                if abs(y) > 1e-12 or abs(z) > 1e-12 or x < -1e-12 or x > self.length * (1 + 1e-12):
                    raise ModelError(f"{where}: point {list(at)} is not on the neutral axis of beam "
                                     f"'{self.name}' (0 <= x <= {self.length}, y = z = 0)")
            x = min(max(x, 0.0), self.length)
            b = self.beam
            if self.shapes is not None:
                pos, phi, psi = self.shapes.marker(x)
                axis = self.shapes.axis_shapes
            else:
                pos, phi, psi = beam_modes.beam_marker(self.length, b.modes_y, b.modes_z, x)

                def axis(xi):
                    return beam_modes.axis_shapes(self.length, b.modes_y, b.modes_z, xi)
            if self.geo is None:
                return Marker(pos, phi, psi)
            G = inv.slope_gram_at(lambda xi: axis(xi)[1], x)
            kinks = [] if self.shapes is None else [pt for pb in self.shapes.planes.values() if pb is not None
                                                    for pt in pb.points]
            H = inv.twist_form(lambda xi: beam_slopes(self, xi), x, s, breaks=kinks)
            return Marker(pos, phi, psi, G=G, H=H)
        if self.kind == "modal":
            nd = self.nodes
            if isinstance(at, str):
                name = at.removeprefix("node:")
                if name not in nd["names"]:
                    raise ModelError(f"{where}: body '{self.name}' has no node '{name}'")
                k = nd["names"].index(name)
            else:
                d = np.linalg.norm(nd["positions"] - np.asarray(at, float), axis=1)
                k = int(np.argmin(d))
                if d[k] > NODE_TOL:
                    if np.linalg.norm(at) < 1e-12:  # frame origin with no node: modes clamped there
                        return Marker(np.zeros(3), zero, zero.copy())
                    raise ModelError(f"{where}: point {list(at)} is not a node of modal body '{self.name}'")
                same = np.flatnonzero(d <= NODE_TOL)  # coincident nodes (two sides of an FE interface, a hinge)
                other = next((j for j in same if not (np.array_equal(nd["Phi"][j], nd["Phi"][k])
                                                      and np.array_equal(nd["Psi"][j], nd["Psi"][k]))), None)
                if other is not None:
                    a, b = sorted((k, int(other)))
                    fix = (f"name the node instead (at = '{nd['names'][a]}')" if np.linalg.norm(at) >= 1e-12 else
                           "the body's inboard joint attaches at its frame origin, so keep one node there")
                    raise ModelError(f"{where}: point {list(at)} matches nodes {a} ('{nd['names'][a]}') and {b} "
                                     f"('{nd['names'][b]}') of modal body '{self.name}', at the same position with "
                                     f"different mode shapes; {fix}")
            return Marker(nd["positions"][k].copy(), nd["Phi"][k].copy(), nd["Psi"][k].copy())
        if isinstance(at, str):
            raise ModelError(f"{where}: '{at}' names no point of {self.kind} body '{self.name}'; give [x, y, z]")
        return Marker(np.asarray(at, float), zero, zero.copy())



NODE_TOL = 1e-9  # m: a point [x, y, z] within it of a modal body's node is that node
SYMMETRY_TOL = 1e-9  # relative: a modal K or C exported in double precision is symmetric far below this


def _symmetric(A) -> bool:
    return bool(np.abs(A - A.T).max(initial=0.0) <= SYMMETRY_TOL * np.abs(A).max(initial=0.0))

def beam_slopes(body: PhysicalBody, x):
    """``Psi`` and ``Psi'`` (n x 3 x s) of a beam body's axis at the positions ``x`` (m)."""
    b = body.beam
    x = np.atleast_1d(np.asarray(x, float))
    planes = beam_modes.plane_shapes(body.length, b.modes_y, b.modes_z, x, body.shapes)
    return beam_modes.slope_shapes(planes, body.n_modes, x.size)


def _rpy(deg) -> np.ndarray:
    r, p, y = np.radians(deg)
    cx, sx, cy, sy, cz, sz = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _modal_damping(K, M, zeta):
    """C_a that gives every mode of ``(K, M)`` the damping ratio ``zeta`` (N s/m): ``C = diag(2 zeta omega_n
    m_n)`` when K and M are diagonal (modal coordinates, to DIAGONAL_TOL), else ``C = M V diag(2 zeta omega)
    V^T M`` with ``K V = M V Omega^2``, ``V^T M V = 1`` (the same modal damping for shapes that are not modes:
    modal data with a full K, cantilever modes with rotary inertia, whose mass matrix couples them)."""
    if not zeta or K.shape[0] == 0 or max(_coupling(K)[0], _coupling(M)[0]) <= DIAGONAL_TOL:
        return np.diag(2.0 * zeta * np.sqrt(np.clip(np.diag(K) * np.diag(M), 0.0, None)))
    w2, V = scipy.linalg.eigh(K, M)
    MV = M @ V
    C = (MV * (2.0 * zeta * np.sqrt(np.clip(w2, 0.0, None)))) @ MV.T
    return 0.5 * (C + C.T)


DIAGONAL_TOL = 1e-6  # coupling |A_ij| / sqrt(A_ii A_jj) of a K or M that damping_ratio may take as diagonal


def _coupling(A) -> tuple[float, int, int]:
    """The largest coupling |A_ij| / sqrt(A_ii A_jj) (i != j) of a symmetric positive semi-definite A and its
    (i, j); rows with A_ii = 0 are skipped (their entries vanish with A_ii)."""
    d = np.sqrt(np.clip(np.diag(A), 0.0, None))
    ok = d > 0.0
    D = np.zeros_like(A)
    D[np.ix_(ok, ok)] = np.abs(A[np.ix_(ok, ok)]) / np.outer(d[ok], d[ok])
    np.fill_diagonal(D, 0.0)
    if D.size == 0:
        return 0.0, 0, 0
    i, j = np.unravel_index(int(np.argmax(D)), D.shape)
    return float(D[i, j]), int(min(i, j)), int(max(i, j))


def check_ratio_damping(K, M, zeta: float, labels, where: str, fix: str) -> None:
    """ModelError when ``damping_ratio = zeta`` (> 0) would leave a mode of ``(K, M)`` undamped without a word:
    a mode without stiffness has no frequency, and ``2 zeta omega m`` is 0 there. ``fix``: what to do
    instead."""
    if not zeta or K.shape[0] == 0:
        return
    kd = np.diag(K)
    soft = np.flatnonzero(kd <= 1e-12 * np.abs(K).max(initial=0.0))
    if soft.size:
        n = int(soft[0])
        raise ModelError(f"{where}.damping_ratio: damping_ratio = {zeta:g} gives the shape {labels[n]} no damping: it has "
                         f"no stiffness (K[{n}, {n}] = {kd[n]:g}), so no frequency, and C = 2 zeta omega m = 0 there; "
                         f"{fix}")
    w2 = scipy.linalg.eigh(K, M, eigvals_only=True)
    if w2.min() <= 1e-12 * w2.max():
        raise ModelError(f"{where}.damping_ratio: damping_ratio = {zeta:g} gives a mode of (K, M) no damping: its "
                         f"frequency is 0 (K is singular: {int(np.sum(w2 <= 1e-12 * w2.max()))} of {w2.size} modes "
                         f"have no stiffness), and C = 2 zeta omega m = 0 there; {fix}")


def beam_attachments(spec, name: str, length: float) -> list[float]:
    """x (m) of every point of beam ``name`` where a joint of the file ``spec`` attaches a
    child. Points that are not on the beam's axis are skipped here (the tree build rejects
    them with its own message)."""
    xs = []
    for j in spec.joints:
        if j.parent != name:
            continue
        if isinstance(j.at, str):
            if j.at in ("tip", "root"):
                xs.append(length if j.at == "tip" else 0.0)
        elif abs(j.at[1]) <= 1e-12 and abs(j.at[2]) <= 1e-12 and 0.0 <= j.at[0] <= length:
            xs.append(float(j.at[0]))
    return xs


def physical_body(spec, source: str, index: int, base_dir: Path | None, attach=()) -> PhysicalBody:
    """Invariants, stiffness and damping of one body of the file. ``attach``: x (m) of the
    child joints on a beam (its interface points, with the tip)."""
    where = f"{source}: bodies[{index}] ('{spec.name}')"
    if isinstance(spec, RigidBody):
        I = spec.inertia_matrix()
        return PhysicalBody(spec.name, "rigid", inv.rigid(spec.mass, spec.com, I), np.zeros((0, 0)),
                            np.zeros((0, 0)), [])
    if isinstance(spec, MasslessBody):
        return PhysicalBody(spec.name, "massless", inv.rigid(0.0, np.zeros(3), np.zeros((3, 3))),
                            np.zeros((0, 0)), np.zeros((0, 0)), [])
    if isinstance(spec, BeamBody):
        try:
            with np.errstate(all="ignore"):  # what overflows is named by _check_beam_data, by the beam's keys
                body = _beam_body(spec, attach)
        except (ArithmeticError, ValueError, np.linalg.LinAlgError) as err:  # (an infinity reached a solver)
            raise ModelError(f"{where}: {_beam_keys(spec)} give a beam whose modal data cannot be computed "
                             f"({type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}): no beam "
                             "flexspace can compute (a unit error?)") from None
        _check_beam_data(body, spec, where)
        return body
    if isinstance(spec, ModalBody):
        path = Path(spec.data)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        if not spec.data.strip():
            raise ModelError(f"{where}.data: the path is empty; give the .npz file of the modal data")
        if not path.exists():
            raise ModelError(f"{where}.data: file '{path}' not found")
        if path.is_dir():
            raise ModelError(f"{where}.data: '{path}' is a directory, not an .npz file")
        try:
            with open(path, "rb") as f:
                magic = f.read(6)
        except OSError as err:
            raise ModelError(f"{where}.data: '{path}' cannot be read ({err.strerror or err})") from None
        if magic[:2] != b"PK":  # an .npz is a zip archive; np.load would take a .npy or call text "pickled"
            what = "a single NumPy array (.npy)" if magic == b"\x93NUMPY" else "not a zip archive"
            raise ModelError(f"{where}.data: '{path}' is not an .npz file ({what}); write it with "
                             "numpy.savez(path, positions=..., masses=..., Phi=..., Psi=..., K=...)")
        try:
            with np.load(path, allow_pickle=False) as d:
                data = {}
                for k in d.files:
                    try:
                        data[k] = d[k]
                    except ValueError as err:
                        if "allow_pickle" not in str(err):
                            raise
                        raise ModelError(f"{where}.data: array '{k}' of '{path}' is an array of Python objects "
                                         "(pickled), which flexspace does not load; save numbers as float arrays "
                                         "and node names with np.array([...], dtype=str)") from None
        except ModelError:
            raise
        except Exception as err:  # truncated, pickled objects
            raise ModelError(f"{where}.data: '{path}' is not a readable .npz file ({type(err).__name__}: "
                             f"{str(err).splitlines()[0] if str(err) else ''})") from None
        for key in ("positions", "masses", "Phi", "Psi", "K"):
            if key not in data:
                raise ModelError(f"{where}.data: '{path}' has no array '{key}'")
        known = ("positions", "masses", "inertias", "Phi", "Psi", "K", "C", "node_names")
        unknown = sorted(set(data) - set(known))
        if unknown:  # a typo ('inertia', 'k') would otherwise be ignored and its default used
            raise ModelError(f"{where}.data: '{path}' has unknown array(s) {', '.join(repr(k) for k in unknown)} "
                             f"(known: {', '.join(known)})")
        if spec.damping_ratio is not None and "C" in data:
            raise ModelError(f"{where}.damping_ratio: the data file gives 'C' as well; give one of the two "
                             "(damping_ratio replaces C)")
        for key in ("positions", "masses", "Phi", "Psi", "K", "inertias", "C"):
            if key in data:
                if data[key].dtype.kind not in "fiu":  # complex would lose its imaginary part, bool is no number
                    raise ModelError(f"{where}.data: array '{key}' is not real numbers (dtype {data[key].dtype})")
                data[key] = np.asarray(data[key], float)
                if not np.all(np.isfinite(data[key])):
                    raise ModelError(f"{where}.data: array '{key}' has non-finite values (NaN or inf)")
                big = np.abs(data[key]).max(initial=0.0)
                if big > MAX_MAGNITUDE:
                    raise ModelError(f"{where}.data: array '{key}' has {big:g}, beyond the magnitude flexspace "
                                     f"computes reliably ({MAX_MAGNITUDE:g}, SI units)")
        pos = data["positions"]
        far = np.abs(pos).max(initial=0.0)
        if far > MAX_LENGTH:
            raise ModelError(f"{where}.data: array 'positions' has a node {far:g} m from the body's origin, beyond "
                             f"{MAX_LENGTH:g} m (100 km): positions are in m (a unit error, mm for m?)")
        if pos.ndim != 2:
            raise ModelError(f"{where}.data: array 'positions' has shape {pos.shape}, expected (n, 3)")
        n = pos.shape[0]
        masses = data["masses"]
        Phi, Psi, K = (data[k] for k in ("Phi", "Psi", "K"))
        if K.ndim != 2:
            raise ModelError(f"{where}.data: array 'K' has shape {K.shape}, expected (s, s)")
        s = K.shape[0]
        J = data.get("inertias", np.zeros((n, 3, 3)))
        shapes = {"positions": (n, 3), "masses": (n,), "inertias": (n, 3, 3), "Phi": (n, 3, s),
                  "Psi": (n, 3, s), "K": (s, s)}
        for key, arr in (("positions", pos), ("masses", masses), ("inertias", J), ("Phi", Phi),
                         ("Psi", Psi), ("K", K)):
            if arr.shape != shapes[key]:
                raise ModelError(f"{where}.data: array '{key}' has shape {arr.shape}, expected {shapes[key]}")
        if np.any(masses < 0) or masses.sum() <= 0:
            raise ModelError(f"{where}.data: node masses must be >= 0 with a positive total")
        if not _symmetric(K) or (s and np.linalg.eigvalsh(K).min() < -1e-12 * max(1.0, np.abs(K).max())):
            raise ModelError(f"{where}.data: K must be symmetric positive semi-definite (|K - K^T| <= "
                             f"{SYMMETRY_TOL:g} max|K|; a skew part is a circulatory force)")
        for k in range(n):
            Jk = J[k]
            if not np.allclose(Jk, Jk.T, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(Jk).max())) or \
                    np.linalg.eigvalsh(Jk).min() < -1e-12 * max(1.0, np.abs(Jk).max()):
                raise ModelError(f"{where}.data: array 'inertias': node {k} has an inertia that is not symmetric "
                                 f"positive semi-definite (principal moments {np.linalg.eigvalsh((Jk + Jk.T) / 2).tolist()})")
        I = inv.from_nodes(masses, pos, J, Phi, Psi)
        if s and np.linalg.eigvalsh(I.Me).min() <= 0.0:
            raise ModelError(f"{where}.data: the modal mass matrix (from masses, inertias, Phi, Psi) is not positive "
                             "definite: a mode moves no mass")
        if spec.damping_ratio is not None:
            check_ratio_damping(K, I.Me, spec.damping_ratio, [f"mode{k + 1}" for k in range(s)], where,
                                "give a damping matrix 'C' in the data file instead (docs/flexible-links.md)")
            C = _modal_damping(K, I.Me, spec.damping_ratio)
        else:
            C = np.asarray(data.get("C", np.zeros((s, s))), float)
            if C.shape != (s, s):
                raise ModelError(f"{where}.data: array 'C' has shape {C.shape}, expected {(s, s)}")
            if s and (not _symmetric(C) or np.linalg.eigvalsh(C).min() < -1e-12 * max(1.0, np.abs(C).max())):
                raise ModelError(f"{where}.data: C must be symmetric positive semi-definite (damping dissipates; "
                                 f"|C - C^T| <= {SYMMETRY_TOL:g} max|C|)")
        nn = data.get("node_names", np.arange(n))
        if nn.ndim != 1:
            raise ModelError(f"{where}.data: 'node_names' has shape {nn.shape}, expected ({n},)")
        if nn.dtype.kind not in "Uiu":  # str() of bytes or floats gives names nobody wrote ("b'tip'", "0.5")
            raise ModelError(f"{where}.data: 'node_names' must be an array of text (or integers), got dtype "
                             f"{nn.dtype} (write it with np.array([...], dtype=str))")
        names = [str(x) for x in nn]
        if any(not x.strip() for x in names):
            raise ModelError(f"{where}.data: 'node_names' has an empty name")
        for x in names:  # names are addressed as at = "NAME" and as linearize's output point:BODY:NAME
            bad = sorted({c for c in x if c in ":,=*" or c.isspace() or not c.isprintable()})
            if bad:
                raise ModelError(f"{where}.data: 'node_names' has {x!r}: {' '.join(repr(c) for c in bad)} cannot be "
                                 "in a node name (nodes are named in at = 'NAME' and in outputs point:BODY:NAME); "
                                 "use letters, digits, '_', '-' or '.'")
        if len(names) != n or len(set(names)) != n:
            raise ModelError(f"{where}.data: 'node_names' must give {n} distinct names, one per node")
        freq = np.sqrt(np.abs(np.linalg.eigvals(np.linalg.solve(I.Me, K)).real))
        return PhysicalBody(spec.name, "modal", I, K, C, [f"mode{k + 1}" for k in range(s)],
                            nodes={"positions": pos, "Phi": Phi, "Psi": Psi, "names": names},
                            frequencies=np.sort(freq))
    raise ModelError(f"{where}: unknown body type")  # pragma: no cover - schema prevents it


def _beam_body(spec: BeamBody, attach) -> PhysicalBody:
    """A beam's nodes, invariants, stiffness, damping and foreshortening data."""
    shapes = None
    if spec.basis == "cantilever":
        m, pos, J, Phi, Psi, K, labels, roots = beam_modes.beam_nodes(
            spec.length, spec.rhoA, spec.EIy, spec.EIz, spec.rhoIy, spec.rhoIz, spec.modes_y, spec.modes_z)
    else:
        m, pos, J, Phi, Psi, K, labels, roots, shapes = beam_modes.beam_nodes_interface(
            spec.length, spec.rhoA, spec.EIy, spec.EIz, spec.rhoIy, spec.rhoIz, spec.modes_y, spec.modes_z,
            attach, spec.basis)
    I = inv.from_nodes(m, pos, J, Phi, Psi)
    C = _modal_damping(K, I.Me, spec.damping_ratio)
    freq = np.sqrt(np.diag(K) / np.diag(I.Me)) if labels else np.zeros(0)
    geo = None
    if spec.geometric_stiffening and labels:
        if shapes is not None:
            axis = shapes.axis_shapes
        else:
            def axis(xi):
                return beam_modes.axis_shapes(spec.length, spec.modes_y, spec.modes_z, xi)
        # the curvature's quartic energy on the beam's own quadrature (node masses rhoA w at x)
        xq, wq = pos[:, 0], m / spec.rhoA
        planes = beam_modes.plane_shapes(spec.length, spec.modes_y, spec.modes_z, xq, shapes)
        Ec = inv.curvature_quartic(planes, {"y": spec.EIz, "z": spec.EIy}, wq, len(labels))
        geo = inv.beam_geometric_stiffening(m, pos, Psi, spec.length, axis, GN_POINTS, Ec=Ec)
    return PhysicalBody(spec.name, "beam", I, K, C, labels, length=spec.length, beam=spec,
                        frequencies=freq, mode_roots=roots, shapes=shapes, geo=geo)


def _beam_keys(spec: BeamBody) -> str:
    return (f"length = {spec.length:g} m, rhoA = {spec.rhoA:g} kg/m, EIy = {spec.EIy:g} N m^2, EIz = {spec.EIz:g} "
            f"N m^2, modes_y = {spec.modes_y}, modes_z = {spec.modes_z}")


def _check_beam_data(body: PhysicalBody, spec: BeamBody, where: str) -> None:
    """ModelError, naming the beam's keys, when its modal data is not finite or its stiffness or mass matrix
    beyond MAX_MAGNITUDE (the limit of a modal data file's arrays): schema.check_beam_section keeps each key
    in a physical range, this is what they give together (a short, stiff beam with many modes)."""
    keys = _beam_keys(spec)
    I, geo = body.inv, body.geo
    arrays = {"modal stiffness K": body.K, "modal mass matrix": I.Me, "modal damping C": body.C,
              "frequencies": body.frequencies, "mass": np.asarray(I.mass), "first moment": I.S0, "inertia": I.I0,
              "modal invariants": np.concatenate([np.ravel(a) for a in (I.S1, I.P, I.Q, I.Sr0, I.Sr1, I.JPsi)])}
    if geo is not None:
        arrays["geometric stiffening terms"] = np.concatenate([np.ravel(a) for a in (geo.Gm, geo.Gx, geo.Gn, geo.Pn,
                                                                                     geo.Ec)])
    for what, a in arrays.items():
        if not np.all(np.isfinite(np.asarray(a, float))):
            raise ModelError(f"{where}: {keys} give a beam whose {what} is not finite (it overflows): no beam "
                             "flexspace can compute (a unit error?)")
    check_ratio_damping(body.K, I.Me, spec.damping_ratio, body.mode_labels, where, "set damping_ratio = 0")
    for what, unit in (("modal stiffness K", "N/m"), ("modal mass matrix", "kg")):
        big = np.abs(arrays[what]).max(initial=0.0)
        if big > MAX_MAGNITUDE:
            raise ModelError(f"{where}: {keys} give a {what} of {big:.3g} {unit}, beyond the magnitude flexspace "
                             f"computes reliably ({MAX_MAGNITUDE:g}, SI units; the limit of a modal data file's "
                             "arrays): a longer or less stiff beam, or fewer modes")


def rotor_body(name: str, rotor, axis: np.ndarray) -> PhysicalBody:
    """A rotor as a rigid body at the joint point, inertia from its axial/transverse values.

    The values are equivalent ones after the reduction (the paper after Spong), so they need
    not satisfy a real body's triangle inequality.
    """
    n = axis / np.linalg.norm(axis)
    I = rotor.transverse_inertia * np.eye(3) + (rotor.axial_inertia - rotor.transverse_inertia) * np.outer(n, n)
    return PhysicalBody(name, "rotor", inv.rigid(rotor.mass, np.zeros(3), I), np.zeros((0, 0)),
                        np.zeros((0, 0)), [])


@dataclass
class TreeBody:
    """One node of the kinematic tree: a body and its single inboard joint."""

    name: str
    body: PhysicalBody
    parent: int
    jtype: int
    axis: np.ndarray
    q_marker: Marker
    p_marker: Marker
    coord: str | None  # label of the joint coordinate (revolute)
    stiffness: float = 0.0
    damping: float = 0.0
    joint: str = ""  # name of the file's joint (sub-joint name for Cardan axes)
    role: str = ""  # "motor" | "link" | "rigid" | "weld" | "free" | "fixed"
    friction: object = None  # schema.Friction of the revolute axis, on its motor/rigid tree body
    rotor_axial_inertia: float | None = None  # kg m^2, when a rotor rides on this body's coordinate

    @property
    def motor_inertia(self) -> float:
        """Inertia on the joint coordinate's own body about the axis (kg m^2): the rotor's
        where there is one (also when merged into the link), else the body's."""
        if self.rotor_axial_inertia is not None:
            return self.rotor_axial_inertia
        return float(self.body.inv.I0 @ self.axis @ self.axis)


def _perpendicular_frame(n: np.ndarray) -> np.ndarray:
    """Rotation whose first column is ``n`` (joint output frame: x along the axis)."""
    n = n / np.linalg.norm(n)
    t = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    y = np.cross(t, n)
    y /= np.linalg.norm(y)
    return np.column_stack([n, y, np.cross(n, y)])


def expand_tree(spec, bodies: dict[str, PhysicalBody], source: str) -> list[TreeBody]:
    """Tree bodies in parent-before-child order; raises ModelError on topology errors."""
    child_of: dict[str, int] = {}
    for k, j in enumerate(spec.joints):
        where = f"{source}: joints[{k}] ('{j.name}')"
        if j.child not in bodies:
            raise ModelError(f"{where}.child: unknown body '{j.child}'")
        if j.parent is not None and j.parent not in bodies:
            raise ModelError(f"{where}.parent: unknown body '{j.parent}'")
        if j.parent == j.child:
            raise ModelError(f"{where}: a body cannot be joined to itself")
        if j.child in child_of:
            raise ModelError(f"{where}.child: body '{j.child}' already has an inboard joint "
                             f"(joints[{child_of[j.child]}]); a tree gives each body one")
        if isinstance(j, FreeJoint) and j.parent is not None:
            raise ModelError(f"{where}.parent: a free joint connects a body to the absolute frame; omit 'parent'")
        child_of[j.child] = k
    for name in bodies:
        if name not in child_of:
            raise ModelError(f"{source}: body '{name}' has no inboard joint (add a joint with child = '{name}')")
    # cycle detection: walk to the root from every body (a body known to reach a root ends the walk: a chain of
    # thousands of bodies is walked once, not once per body)
    rooted: set[str] = set()
    for name in bodies:
        seen, on_path = [name], {name}
        cur = spec.joints[child_of[name]].parent
        while cur is not None and cur not in rooted:
            if cur in on_path:
                loop = seen + [cur]
                shown = loop if len(loop) <= 10 else loop[:5] + [f"... ({len(loop) - 8} more)"] + loop[-3:]
                raise ModelError(f"{source}: joints form a cycle: {' -> '.join(shown)}")
            seen.append(cur)
            on_path.add(cur)
            cur = spec.joints[child_of[cur]].parent
        rooted.update(seen)

    tree: list[TreeBody] = []
    index: dict[str, int] = {}
    cross_names = set()

    def add(tb: TreeBody) -> int:
        if tb.name in index:
            raise ModelError(f"{source}: name '{tb.name}' is used twice (bodies, rotors and crosses share one namespace)")
        index[tb.name] = len(tree)
        tree.append(tb)
        return index[tb.name]

    def revolute_chain(parent: int, q_marker: Marker, ax, child_body: PhysicalBody, where: str) -> int:
        n = np.asarray(ax.axis, float)
        n = n / np.linalg.norm(n)
        if ax.rotor is None:
            return add(TreeBody(child_body.name, child_body, parent, REVOLUTE, n, q_marker,
                                child_body.marker([0.0, 0.0, 0.0], where), ax.name, joint=ax.name, role="rigid",
                                friction=ax.friction))
        rname = f"{ax.name}.rotor"
        rb = rotor_body(rname, ax.rotor, n)
        if ax.flexible:
            r = add(TreeBody(rname, rb, parent, REVOLUTE, n, q_marker, Marker(np.zeros(3), np.zeros((3, 0)),
                             np.zeros((3, 0))), f"{ax.name}.motor", joint=ax.name, role="motor",
                             friction=ax.friction, rotor_axial_inertia=float(rb.inv.I0 @ n @ n)))
            rq = Marker(np.zeros(3), np.zeros((3, 0)), np.zeros((3, 0)))
            return add(TreeBody(child_body.name, child_body, r, REVOLUTE, n, rq, child_body.marker([0.0, 0.0, 0.0], where),
                                f"{ax.name}.deflection", ax.stiffness, ax.damping, joint=ax.name, role="link"))
        p_marker = child_body.marker([0.0, 0.0, 0.0], where)
        if not (p_marker.phi.any() or p_marker.psi.any()):  # merge the rotor into the link
            merged = replace(child_body, inv=inv.with_rigid_point_body(child_body.inv, rb.inv.mass, rb.inv.I0),
                             kind="rotor" if child_body.kind == "massless" else child_body.kind)
            return add(TreeBody(child_body.name, merged, parent, REVOLUTE, n, q_marker, p_marker, ax.name,
                                joint=ax.name, role="rigid", friction=ax.friction,
                                rotor_axial_inertia=float(rb.inv.I0 @ n @ n)))
        r = add(TreeBody(rname, rb, parent, REVOLUTE, n, q_marker, Marker(np.zeros(3), np.zeros((3, 0)),
                         np.zeros((3, 0))), ax.name, joint=ax.name, role="rigid", friction=ax.friction,
                         rotor_axial_inertia=float(rb.inv.I0 @ n @ n)))
        rq = Marker(np.zeros(3), np.zeros((3, 0)), np.zeros((3, 0)))
        return add(TreeBody(child_body.name, child_body, r, FIXED, np.zeros(3), rq,
                            child_body.marker([0.0, 0.0, 0.0], where), None, joint=ax.name, role="weld"))

    def visit(name: str):
        k = child_of[name]
        j = spec.joints[k]
        where = f"{source}: joints[{k}] ('{j.name}')"
        body = bodies[name]
        if j.parent is None:
            parent = -1
            if isinstance(j.at, str):
                raise ModelError(f"{where}.at: a joint to the absolute frame needs a point [x, y, z]")
            qm = Marker(np.asarray(j.at, float), np.zeros((3, 0)), np.zeros((3, 0)))
        else:
            parent = index[j.parent]
            qm = tree[parent].body.marker(j.at, f"{where}.at")
        if not isinstance(j, FreeJoint):  # fixed, revolute, cardan: the joint frame on the parent, turned
            qm.rot = _rpy(j.rotation_deg)  # by rotation_deg (URDF's origin rpy); a revolute axis is given in it
        if isinstance(j, FreeJoint):  # the free body's modes are relative to its floating frame
            add(TreeBody(name, body, -1, FREE, np.zeros(3), qm,
                         Marker(np.zeros(3), np.zeros((3, body.n_modes)), np.zeros((3, body.n_modes))),
                         None, joint=j.name, role="free"))
        elif isinstance(j, FixedJoint):
            add(TreeBody(name, body, parent, FIXED, np.zeros(3), qm, body.marker([0.0, 0.0, 0.0], where),
                         None, joint=j.name, role="fixed"))
        elif isinstance(j, CardanJoint):
            cname = j.cross or f"{j.name}.cross"
            if cname in bodies or cname in cross_names:
                raise ModelError(f"{where}.cross: name '{cname}' is already used")
            cross_names.add(cname)
            a, b = j.axes
            if abs(np.dot(a.axis, b.axis)) > 1e-9 * np.linalg.norm(a.axis) * np.linalg.norm(b.axis):
                raise ModelError(f"{where}.axes: the two axes of a Cardan joint must be perpendicular")
            cross = PhysicalBody(cname, "massless", inv.rigid(0.0, np.zeros(3), np.zeros((3, 3))),
                                 np.zeros((0, 0)), np.zeros((0, 0)), [])
            c = revolute_chain(parent, qm, a, cross, where)
            cq = Marker(np.zeros(3), np.zeros((3, 0)), np.zeros((3, 0)))
            revolute_chain(c, cq, b, body, where)
        else:  # revolute
            revolute_chain(parent, qm, j, body, where)

    for name, b in bodies.items():
        if b.kind == "massless" and not any(jj.parent == name for jj in spec.joints):
            raise ModelError(f"{source}: body '{name}' is massless and carries nothing: "
                             "its joint would have no inertia (give it mass or an outboard body)")
    roots = [n for n in bodies if spec.joints[child_of[n]].parent is None]
    children: dict[str, list[str]] = {n: [] for n in bodies}
    for other in bodies:  # (in the order of [[bodies]]: siblings follow it)
        if spec.joints[child_of[other]].parent is not None:
            children[spec.joints[child_of[other]].parent].append(other)
    stack = roots[::-1]  # depth first, parents before children, without recursion: a chain of thousands of bodies
    while stack:        # (a segmented beam) went beyond Python's recursion limit (RecursionError, exit 1)
        name = stack.pop()
        visit(name)
        stack.extend(children[name][::-1])
    _unique_labels(tree, source)
    if all(t.jtype == FIXED and t.body.n_modes == 0 for t in tree):
        raise ModelError(f"{source}: the robot has no coordinates: every body is fixed to the world ("
                         + ", ".join(f"joints[{child_of[n]}] '{spec.joints[child_of[n]].name}'" for n in roots)
                         + " type 'fixed', and no body has modes); nothing can move: give a joint that moves "
                         "(revolute, cardan, free) or a flexible body with modes")
    _refuse_idle_loads(spec, tree, source)
    return tree


def _moves(tree: list[TreeBody], i: int, marker: Marker) -> bool:
    """Whether any coordinate moves the point ``marker`` of tree body ``i``: the body's own modes there, the
    body's joint, or (through a weld) the point of the parent it is welded at, on the way to the world."""
    while True:
        if marker.phi.any() or marker.psi.any() or tree[i].jtype != FIXED:
            return True
        if tree[i].parent < 0:
            return False
        marker, i = tree[i].q_marker, tree[i].parent


def _refuse_idle_loads(spec, tree: list[TreeBody], source: str) -> None:
    """ModelError for a [[loads]] entry that acts on nothing: a zero force and torque, or a point that no
    coordinate moves (a body welded to the world, or to a point of a welded body that does not deform).
    Loads on unknown bodies or points are left to description_from_dict's messages."""
    index = {t.name: n for n, t in enumerate(tree)}
    for k, ld in enumerate(spec.loads):
        if ld.body not in index:
            continue
        if not any(ld.force) and not any(ld.torque):
            raise ModelError(f"{source}: loads[{k}]: force and torque are both zero: the load acts on nothing; give "
                             "a force (N) or torque (N m), or remove the entry")
        try:
            marker = tree[index[ld.body]].body.marker(ld.at, f"{source}: loads[{k}].at")
        except ModelError:
            continue
        if not _moves(tree, index[ld.body], marker):
            if tree[index[ld.body]].body.n_modes:  # a flexible body, at a point its modes do not move
                raise ModelError(f"{source}: loads[{k}].at: point {ld.at if isinstance(ld.at, str) else list(ld.at)} of "
                                 f"body '{ld.body}' does not move (the body is fixed to the world and its modes are "
                                 "clamped there): the load acts on nothing; put it where the body deforms, or remove it")
            raise ModelError(f"{source}: loads[{k}].body: body '{ld.body}' is fixed to the world (welded to the "
                             "absolute frame, with nothing that moves or deforms between them): the load acts on "
                             "nothing; put it on a body that moves, or remove it")


def coordinate_labels(t: TreeBody) -> tuple[list[str], list[str]]:
    """The q and v labels of one tree body: its inboard joint's coordinates, then its modes."""
    if t.jtype == FREE:
        ql = [f"{t.name}.{c}" for c in ("x", "y", "z", "qw", "qx", "qy", "qz")]
        vl = [f"{t.name}.{c}" for c in ("vx", "vy", "vz", "wx", "wy", "wz")]
    elif t.jtype == REVOLUTE:
        ql, vl = [t.coord], [t.coord]
    else:
        ql, vl = [], []
    modes = [f"{t.name}.{lab}" for lab in t.body.mode_labels]
    return ql + modes, vl + modes


def _unique_labels(tree: list[TreeBody], source: str) -> None:
    """Every coordinate label (q and v) once: a joint named like another coordinate ('base.x' next to a
    free joint 'base', 'hub.motor' next to a flexible joint 'hub') would make the labels ambiguous."""
    seen: dict[str, str] = {}
    for t in tree:
        ql, vl = coordinate_labels(t)
        joint = f"joint '{t.joint}'" if t.jtype in (FREE, REVOLUTE) else None
        modal = {f"{t.name}.{lab}" for lab in t.body.mode_labels}
        for lab in dict.fromkeys(ql + vl):
            owner = f"body '{t.name}' (a modal coordinate)" if lab in modal else joint or f"body '{t.name}'"
            if lab in seen:
                raise ModelError(f"{source}: coordinate label '{lab}' of {owner} is also a coordinate of "
                                 f"{seen[lab]}; rename one (labels must be unique)")
            seen[lab] = owner


def compile_arrays(tree: list[TreeBody], gravity, loads) -> tuple[ModelArrays, list[str], list[str]]:
    """Flat, padded arrays for the kernels plus q and v labels."""
    nb = len(tree)
    S = max([1] + [t.body.n_modes for t in tree])
    parent = np.array([t.parent for t in tree], np.int64)
    jtype = np.array([t.jtype for t in tree], np.int64)
    nj = np.array([{FREE: 6, REVOLUTE: 1, FIXED: 0}[t.jtype] for t in tree], np.int64)
    ns = np.array([t.body.n_modes for t in tree], np.int64)
    vstart = np.zeros(nb, np.int64)
    qstart = np.zeros(nb, np.int64)
    qlab, vlab = [], []
    nv = nq = 0
    for i, t in enumerate(tree):
        vstart[i], qstart[i] = nv, nq
        ql, vl = coordinate_labels(t)
        qlab += ql
        vlab += vl
        nq += len(ql)
        nv += len(vl)

    def pad(shape):
        return np.zeros((nb,) + shape)

    a = {k: pad(s) for k, s in dict(
        axis=(3,), q_pos=(3,), q_rot=(3, 3), q_phi=(3, S), q_psi=(3, S), p_pos=(3,), p_rot=(3, 3),
        p_phi=(3, S), p_psi=(3, S), S0=(3,), S1=(3, S), I0=(3, 3), P=(S, 3, 3), Q=(S, S, 3, 3),
        Sr0=(3, S), Sr1=(S, 3, S), JPsi=(3, S), Me=(S, S), Gm=(S, S), Gx=(S, S), Gn=(GN_POINTS, S, S), Pn=(GN_POINTS, 3, S), q_G=(S, S), q_H=(S, S),
        Ka=(S, S),
        Ca=(S, S), out_rot=(3, 3)).items()}
    # the curvature's quartic factors, padded to the largest count R of any body
    n_ec = np.array([t.body.geo.Ec.shape[0] if t.body.geo is not None else 0 for t in tree], np.int64)
    Ec = np.zeros((nb, int(n_ec.max(initial=0)), S, S))
    mass = np.zeros(nb)
    geo = np.zeros(nb, np.int64)
    jk = np.zeros(nb)
    jc = np.zeros(nb)
    for i, t in enumerate(tree):
        s = t.body.n_modes
        sp = tree[t.parent].body.n_modes if t.parent >= 0 else 0
        a["axis"][i] = t.axis
        a["q_pos"][i] = t.q_marker.pos
        a["q_rot"][i] = t.q_marker.rot
        a["q_phi"][i, :, :sp] = t.q_marker.phi
        a["q_psi"][i, :, :sp] = t.q_marker.psi
        if t.q_marker.G is not None:
            a["q_G"][i, :sp, :sp] = t.q_marker.G
        if t.q_marker.H is not None:
            a["q_H"][i, :sp, :sp] = t.q_marker.H
        a["p_pos"][i] = t.p_marker.pos
        a["p_rot"][i] = t.p_marker.rot
        a["p_phi"][i, :, :s] = t.p_marker.phi
        a["p_psi"][i, :, :s] = t.p_marker.psi
        I = t.body.inv
        mass[i] = I.mass
        a["S0"][i] = I.S0
        a["I0"][i] = I.I0
        a["S1"][i, :, :s] = I.S1
        a["P"][i, :s] = I.P
        a["Q"][i, :s, :s] = I.Q
        a["Sr0"][i, :, :s] = I.Sr0
        a["Sr1"][i, :s, :, :s] = I.Sr1
        a["JPsi"][i, :, :s] = I.JPsi
        a["Me"][i, :s, :s] = I.Me
        if t.body.geo is not None:
            a["Gm"][i, :s, :s] = t.body.geo.Gm
            a["Gx"][i, :s, :s] = t.body.geo.Gx
            n_gauss = t.body.geo.Gn.shape[0]
            a["Gn"][i, :n_gauss, :s, :s] = t.body.geo.Gn
            a["Pn"][i, :n_gauss, :, :s] = t.body.geo.Pn
            Ec[i, :n_ec[i], :s, :s] = t.body.geo.Ec
            geo[i] = n_gauss
        a["Ka"][i, :s, :s] = t.body.K
        a["Ca"][i, :s, :s] = t.body.C
        jk[i], jc[i] = t.stiffness, t.damping
        a["out_rot"][i] = _perpendicular_frame(t.axis) if t.jtype == REVOLUTE else np.eye(3)

    nl = len(loads)
    lb = np.zeros(nl, np.int64)
    lpos, lphi, lpsi = np.zeros((nl, 3)), np.zeros((nl, 3, S)), np.zeros((nl, 3, S))
    lf, lt = np.zeros((nl, 3)), np.zeros((nl, 3))
    for k, (bi, marker, force, torque) in enumerate(loads):
        lb[k] = bi
        lpos[k] = marker.pos
        s = marker.phi.shape[1]
        lphi[k, :, :s] = marker.phi
        lpsi[k, :, :s] = marker.psi
        lf[k], lt[k] = force, torque

    fr = [(i, t) for i, t in enumerate(tree) if t.friction is not None]
    nf = len(fr)
    fr_body = np.zeros(nf, np.int64)
    fr_v = np.zeros(nf, np.int64)
    fr_law = np.zeros(nf, np.int64)
    fr_par = np.zeros((nf, N_FR_PAR))
    for k, (i, t) in enumerate(fr):
        f = t.friction
        body = i
        if f.location == "link" and t.role == "motor":
            body = next(c for c, tc in enumerate(tree) if tc.joint == t.joint and tc.role == "link")
        fr_body[k] = body
        fr_v[k] = vstart[body]
        fr_law[k] = LAW_CODES[f.law]
        ms, md = f.static_dynamic()
        p = fr_par[k]
        p[FR_MUS], p[FR_MUD], p[FR_VS] = ms, md, f.stiction_velocity
        p[FR_RN], p[FR_RP], p[FR_RB], p[FR_PRELOAD] = f.friction_arm, f.pin_radius, f.bending_arm, f.preload
        p[FR_USE_PRE], p[FR_USE_FORCE], p[FR_USE_BEND] = f.use_preload, f.use_reaction_force, f.use_bending_moment
        p[FR_VISC], p[FR_VSTR], p[FR_SIG0], p[FR_SIG1] = f.viscous, f.stribeck_velocity, f.lugre_sigma0, f.lugre_sigma1
        p[FR_STICK], p[FR_VSTICK] = f.uses_stiction() and ms > 0.0, f.stick_velocity  # nothing sticks at mu_s = 0

    fr_of_body = np.full(nb, -1, np.int64)
    fr_of_body[fr_body] = np.arange(nf)
    arrays = ModelArrays(
        fr_body=fr_body, fr_v=fr_v, fr_law=fr_law, fr_par=fr_par, fr_of_body=fr_of_body,
        parent=parent, jtype=jtype, nj=nj, ns=ns, vstart=vstart, qstart=qstart, nv=nv, nq=nq,
        mass=mass, geo=geo, Ec=Ec, nEc=n_ec, jk=jk, jc=jc, gravity=np.asarray(gravity, float), load_body=lb, load_pos=lpos,
        load_phi=lphi, load_psi=lpsi, load_force=lf, load_torque=lt, **a)
    return arrays, qlab, vlab
