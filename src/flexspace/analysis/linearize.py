"""Linearisation of the robot's equations of motion about any state and input.

The state is ``x = [dy, dv]``: ``dy`` on the tangent space of the configuration (one entry per speed
coordinate: a free body's attitude by a rotation vector about the absolute axes, its position and all
joint and modal coordinates as they are; analysis/modes.py ``tangent_map``), ``dv`` the speeds. About
``(q0, v0, u0)``

    dy_dot = dv + [omega0 x] dy_rot                                   (exact: kinematics)
    dv_dot = dydd/dq dy + dydd/dv dv + dydd/du du                     (eq. 97 differentiated)

so ``A = [[W, I], [F_q, F_v]]``, ``B = [[0], [F_u]]``, where ``W`` holds ``[omega0 x]`` on each free
body's rotation entries (with left perturbations ``R = exp([dtheta]) R0`` and absolute angular speeds,
``dtheta_dot = domega + omega0 x dtheta``).

How each block is computed, without friction: from the inverse dynamics ``tau(q, v, a) = Z a - z - f_s``
(system.inverse_dynamics, the recursive Newton-Euler pass of eq. 96) at the operating acceleration
``a0 = ydd(q0, v0, u0)``: ``tau(q, v, ydd(q, v, u)) = u`` for all states, so

    F_q = -Z^-1 dtau/dq,   F_v = -Z^-1 dtau/dv,   F_u = Z^-1 B_u

- ``dtau/dq`` and ``dtau/dv`` column by column by the **complex step** (dynamics/derivatives.py):
  ``Im tau(q0 + i h e_k, v0, a0) / h`` with ``h = COMPLEX_STEP = 1e-30``, no difference taken, so
  exact to round-off (a free body's attitude is turned by ``exp(i h e_k)`` about an absolute axis);
  one complex inverse dynamics per column, which costs about one forward-dynamics evaluation
  (docs/performance.md). The columns of a free body's position are zero and not computed: nothing in
  the model depends on where the system is (gravity is uniform, the loads are constant absolute-frame
  wrenches at body markers, and the kinematics use positions only as differences); likewise for its
  linear velocity (Galilean invariance: no force depends on absolute velocity; the inertia and
  ``beta`` terms hold angular and joint rates only). When one free body carries the whole tree and
  nothing is fixed in space (no gravity, no loads), its attitude's columns come from the rotation
  symmetry ``ydd(R q, v) = R ydd(q, R^T v)``: ``W_e a0 - F_v W_e v0`` (:func:`_turned`); a Spong rotor's
  angle column is its link's less the spring (:func:`_coaxial_rotors`). A column of
  body ``b`` recomputes the kinematics and body terms of ``b`` and the bodies after it only.
- ``Z`` (eq. 96) once, factored in the kernel, and a Cholesky solve for every column and ``B_u``.

With friction (``friction = "on"``): the load-dependent friction of every *slipping* joint is
linearised with the rest (its torque ``-mu L(W) sign(omega) - c_v omega``: the dependence of the load
``L`` on the reaction wrench ``W``, which depends on the accelerations, is kept), by central
differences with Richardson on all blocks (the quadratic structure no longer holds; ``step``: the absolute
q step, rad, m or modal units, in STEP_RANGE; the error estimate counts the truncation and the noise of the
differences, :func:`linearize`'s ``derivative``); a joint that is
*stuck* at the state (the law's stick state, or a slip rate below STUCK_RATE = 1e-6 rad/s, where the
friction torque is not differentiable) is treated as **locked**: its slip
coordinate leaves the state and is held by the constraint force, computed as a prescribed zero
acceleration (robot.prescribed_dynamics). :attr:`LinearModel.locked` names them. The LuGre law's
bristle states are not linearised (refused).

Outputs ``y = C x + D u`` (``outputs=``): ``"joint_angles"`` (theta = theta- + theta+, eq. 33; exact),
``"base_attitude"`` (the base rotation vector, absolute axes; exact), ``"point:BODY:AT"`` (the
absolute position of a point, m: its Jacobian from the point's velocity, exact), or any v label
(that coordinate). Inputs (``inputs=``): ``"drives"`` (one drive torque per joint, N m, on its
motor-side coordinate) or a list of v labels (a generalized force on each).
"""

from __future__ import annotations

import functools
import math
import weakref
from dataclasses import dataclass, field

import numpy as np

from flexspace.analysis import checks
from flexspace.analysis.modes import quaternion_product, retract, tangent_map
from flexspace.errors import ModelError, NumericalError
from flexspace.model.compiled import FREE, LAW_CODES, REVOLUTE
from flexspace.robot import Robot

RICHARDSON_STEP = 1e-3  # h of the q differences with friction (rad, m, modal units); error ~ h^4
# the steps linearize takes (absolute, as RICHARDSON_STEP): below 1e-6 the friction loop's tolerance (1e-12 of
# its torques) and round-off over the step exceed 1e-6 of the derivative, and a step below a coordinate's
# resolution is no step at all (q0 + 1e-300 == q0: a zero column); above 0.1 the difference is no derivative
STEP_RANGE = (1e-6, 0.1)
ERROR_NOTE = 1e-4  # an error estimate above this is said in the model's notes (the estimate is conservative)
COMPLEX_STEP = 1e-30  # h of the complex step without friction: no difference is taken, any tiny h is exact
STUCK_RATE = 1e-6  # rad/s: a friction joint slipping slower than this is stuck (its law is not smooth there)
MAX_FREQUENCIES = 100_000  # frequency_response: one complex solve each (a million would take minutes)


@dataclass
class LinearModel:
    """``x_dot = A x + B du``, ``y = C x + D du`` about ``(q0, v0, u0)`` (module docstring).

    ``state_labels`` (2 n: the tangent coordinates, then the speeds), ``input_labels``,
    ``output_labels``; ``exact``: True where every block is exact to round-off (no friction);
    ``error_estimate``: a conservative estimate of the differenced blocks' error relative to their largest
    entry, truncation and noise (round-off, the friction loop's tolerance), said in ``notes`` above
    ERROR_NOTE;
    ``locked``: joints stuck at the state, held fixed (their coordinates left out)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    state_labels: list
    input_labels: list
    output_labels: list
    q0: np.ndarray
    v0: np.ndarray
    u0: np.ndarray
    friction: str = "off"
    exact: bool = True
    error_estimate: float = 0.0
    locked: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    evaluations: int = 0

    def frequency_response(self, omega) -> np.ndarray:
        """``G(j omega) = C (j omega I - A)^-1 B + D`` for every ``omega`` (rad/s): an array
        (len(omega), n_outputs, n_inputs) of complex gains in output units per input unit."""
        if omega is None or isinstance(omega, (str, bytes, dict, set)):
            raise ModelError("frequency_response: omega must be a non-empty array of finite numbers (rad/s), "
                             f"not {type(omega).__name__}")
        try:
            raw = np.asarray(omega)
            omega = raw.astype(float) if raw.dtype.kind in "fiu" else None
        except (TypeError, ValueError):
            omega = None
        if omega is None or omega.size == 0 or not np.all(np.isfinite(omega)):
            raise ModelError("frequency_response: omega must be a non-empty array of finite numbers (rad/s)")
        if omega.ndim > 1:
            raise ModelError(f"frequency_response: omega must be a flat list of frequencies (rad/s), got an array "
                             f"of shape {omega.shape}")
        omega = omega.ravel()
        if np.any(omega < 0):
            raise ModelError(f"frequency_response: omega[{int(np.argmax(omega < 0))}] = {omega[omega < 0][0]:g} rad/s: "
                             "frequencies are >= 0 (G(-j omega) is the conjugate of G(j omega)); for a log range "
                             "use np.logspace(lo, hi, n), which takes the exponents")
        if omega.size > MAX_FREQUENCIES:
            raise ModelError(f"frequency_response: {omega.size} frequencies, at most {MAX_FREQUENCIES} (one complex "
                             "solve each); a Bode plot needs a few hundred")
        n = self.A.shape[0]
        eye = np.eye(n)
        out = np.empty((omega.size, self.C.shape[0], self.B.shape[1]), complex)
        for k, w in enumerate(omega):
            try:
                out[k] = self.C @ np.linalg.solve(1j * w * eye - self.A, self.B) + self.D
            except np.linalg.LinAlgError:
                raise ModelError(f"frequency_response: omega[{k}] = {w:g} rad/s is a pole of the model (j omega I - A "
                                 "is singular: " + ("the rigid-body motions and free drives are poles at 0; "
                                                    "start the range above 0)" if w == 0 else "a mode at exactly "
                                                    "that frequency)")) from None
        return out

    def to_control(self):
        """The python-control ``StateSpace`` (optional dependency: ``pip install control``), with the
        state, input and output names ('.' written '_', which python-control requires)."""
        try:
            import control
        except ImportError:
            raise ModelError("to_control: python-control is not installed (pip install 'control>=0.10,<0.11'); "
                             "the plain arrays are A, B, C, D") from None
        def names(labels):  # python-control reserves '.' for subsystem paths
            return [lab.replace(".", "_") for lab in labels]

        return control.ss(self.A, self.B, self.C, self.D, states=names(self.state_labels),
                          inputs=names(self.input_labels), outputs=names(self.output_labels))


def _state_labels(robot: Robot, keep: tuple) -> list:
    """The tangent coordinates, then the speeds, of the kept coordinates (cached per robot)."""
    cache = _PLANS.setdefault(robot, {})
    if ("labels", keep) not in cache:
        tl = _tangent_labels(robot)
        cache[("labels", keep)] = [tl[k] for k in keep] + [f"d({robot.v_labels[k]})" for k in keep]
    return list(cache[("labels", keep)])


def _tangent_labels(robot: Robot) -> list:
    m = robot.model
    labels = list(robot.v_labels)
    for i, name in enumerate(robot.bodies):
        if m.jtype[i] == FREE:
            vs = int(m.vstart[i])
            labels[vs:vs + 6] = [f"{name}.{c}" for c in ("x", "y", "z", "rx", "ry", "rz")]
    return labels


def _input_output(robot: Robot, inputs, outputs, q0):
    """``B_u``, input labels, ``C`` over the tangent, output labels; cached per robot for inputs and outputs
    that do not depend on the pose (all but 'point:' outputs), as a loop of linearisations asks them."""
    key = None
    if isinstance(inputs, (str, tuple)) and isinstance(outputs, (str, tuple)):
        specs = (outputs,) if isinstance(outputs, str) else outputs
        if all(isinstance(x, str) and not x.startswith("point:") for x in specs) and \
                all(isinstance(x, str) for x in ((inputs,) if isinstance(inputs, str) else inputs)):
            key = ("io", inputs, outputs)
    cache = _PLANS.setdefault(robot, {})
    if key is not None and key in cache:
        Bu, il, Cq, ol = cache[key]
        return Bu, list(il), Cq, list(ol)
    Bu, il = _input_matrix(robot, inputs)
    Cq, ol = _output_matrix(robot, outputs, q0)
    if key is not None:
        Bu.setflags(write=False)
        Cq.setflags(write=False)
        cache[key] = (Bu, list(il), Cq, list(ol))
    return Bu, il, Cq, ol


def _input_matrix(robot: Robot, inputs):
    if not isinstance(inputs, (str, list, tuple)):
        raise ModelError(f"linearize: inputs must be 'drives' or a list of v labels, got {inputs!r}")
    if isinstance(inputs, str):
        if inputs != "drives":
            raise ModelError(f"linearize: inputs must be 'drives' or a list of v labels, got {inputs!r}")
        return robot.joint_actuation(), [f"{j.name}.drive" for j in robot.joints]
    inputs = list(inputs)
    if not inputs:
        raise ModelError("linearize: inputs: an empty list; give 'drives' or a list of v labels "
                         f"({', '.join(robot.v_labels)})")
    twice = [k for k in dict.fromkeys(inputs) if inputs.count(k) > 1]
    if twice:
        raise ModelError(f"linearize: inputs: {twice[0]!r} is given twice (two identical columns of B); give it once")
    bad = [k for k in inputs if k not in robot.v_labels]
    if bad or not inputs:
        raise ModelError(f"linearize: inputs: unknown v labels {bad} (v labels: {', '.join(robot.v_labels)})")
    Bu = np.zeros((robot.nv, len(inputs)))
    for c, k in enumerate(inputs):
        Bu[robot.v_labels.index(k), c] = 1.0
    return Bu, inputs


def _output_matrix(robot: Robot, outputs, q0):
    """C over the configuration tangent (n x nv) and labels; exact (positions' Jacobians)."""
    rows, labels = [], []
    m = robot.model
    if not isinstance(outputs, (str, list, tuple)) or not outputs:
        raise ModelError(f"linearize: outputs must be a name or a non-empty list of names (joint_angles, "
                         f"base_attitude, point:BODY:AT or v labels), got {outputs!r}")
    specs = [outputs] if isinstance(outputs, str) else list(outputs)
    twice = [k for k in dict.fromkeys(map(str, specs)) if list(map(str, specs)).count(k) > 1]
    if twice:
        raise ModelError(f"linearize: outputs: {twice[0]!r} is given twice (identical rows of C); give it once")
    owners = []  # per spec: (first row, row count, the point it resolves to or None)
    for spec in specs:
        first, point_key = len(rows), None
        if spec == "joint_angles":
            for j in robot.joints:
                r = np.zeros(robot.nv)
                r[j.motor_v] = 1.0
                if j.flexible:
                    r[j.deflection_v] = 1.0
                rows.append(r)
                labels.append(f"{j.name}.angle")
        elif spec == "base_attitude":
            free = [i for i in range(len(robot.bodies)) if m.jtype[i] == FREE]
            if not free:
                raise ModelError("linearize: outputs 'base_attitude': the robot has no free base")
            vs = int(m.vstart[free[0]])
            for a, c in enumerate("xyz"):
                r = np.zeros(robot.nv)
                r[vs + 3 + a] = 1.0
                rows.append(r)
                labels.append(f"{robot.bodies[free[0]]}.r{c}")
        elif isinstance(spec, str) and spec.startswith("point:"):
            parts = spec.split(":")
            if len(parts) != 3:
                raise ModelError(f"linearize: outputs {spec!r}: write 'point:BODY:AT' (AT: tip, a node name, or x,y,z)")
            _, body, at = parts
            if "," in at:
                try:
                    at = [float(x) for x in at.split(",")]
                except ValueError:
                    raise ModelError(f"linearize: outputs {spec!r}: AT must be x,y,z numbers") from None
                checks.point_in_range(at, f"linearize: outputs {spec!r}: AT")
            try:  # the point it names (a node name, 'tip' and x,y,z may name one point twice)
                i = robot.body_index(name=body)
                pos = robot.description.tree[i].body.marker(at, f"point({body!r}, {at!r})").pos
                point_key = (i, tuple(np.round(np.asarray(pos, float), 12)))
            except (ModelError, ValueError, TypeError):
                point_key = None  # (robot.point below names the problem)
            J = np.empty((3, robot.nv))
            for k in range(robot.nv):  # velocity is linear in v: column k of the point's Jacobian
                e = np.zeros(robot.nv)
                e[k] = 1.0
                try:
                    J[:, k] = robot.point(body, at, q0, e)[1]
                except ModelError as err:
                    raise ModelError(f"linearize: outputs {spec!r}: {err}") from None
            rows += list(J)
            labels += [f"{body}.{parts[2]}.{c}" for c in "xyz"]
        elif isinstance(spec, str) and spec in robot.v_labels:
            r = np.zeros(robot.nv)
            r[robot.v_labels.index(spec)] = 1.0
            rows.append(r)
            labels.append(spec)
        else:
            raise ModelError(f"linearize: outputs: {spec!r} is not 'joint_angles', 'base_attitude', "
                             "'point:BODY:AT' or a v label")
        owners.append((spec, first, len(rows) - first, point_key))
    C = np.array(rows).reshape(len(rows), robot.nv)
    _refuse_aliases(owners, C, labels)
    return C, labels


def _refuse_aliases(owners, C, labels) -> None:
    """ModelError when two outputs, by different names, are the same output (identical rows of C, a model
    with a redundant output): a point named twice ('tip' and its x,y,z; a node and its position), a rigid
    joint's angle and its v label, the base attitude and its rotation speeds' labels. Two points are the
    same when they resolve to the same body point (two other points may share C's rows at a pose: they
    differ by a constant); any other pair when a non-zero row of C repeats."""
    for a, (sa, fa, na, pa) in enumerate(owners):
        for sb, fb, nb, pb in owners[a + 1:]:
            if pa is not None and pb is not None:
                if pa == pb:
                    raise ModelError(f"linearize: outputs: {sb!r} is the point {sa!r} names (the same point of the "
                                     "body: identical rows of C); give it once")
                continue
            for ra in range(fa, fa + na):
                if not C[ra].any():
                    continue
                for rb in range(fb, fb + nb):
                    if np.array_equal(C[ra], C[rb]):
                        raise ModelError(f"linearize: outputs: {sb!r} gives the output {sa!r} gives ({labels[rb]} is "
                                         f"{labels[ra]}: identical rows of C); give it once")


def linearize(robot: Robot, q=None, v=None, u=None, friction: str = "off", inputs="drives",
              outputs=("joint_angles",), step: float | None = None) -> LinearModel:
    """The linear model about ``(q, v, u)`` (defaults: zero pose, at rest, no input); ``u``
    (nv, generalized forces) is the operating input the perturbations ``du`` add to. ``friction``:
    ``"off"`` or ``"on"`` (the robot's joint friction: slipping joints linearised, stuck ones locked).
    Module docstring for what is exact and what is differenced. ``step`` (default RICHARDSON_STEP):
    the absolute difference step of the q columns with friction (rad, m, modal units), in STEP_RANGE;
    without friction nothing is differenced, and a step is refused."""
    if not isinstance(friction, str) or friction not in ("off", "on"):
        raise ModelError(f"linearize: friction must be 'off' or 'on', got {friction!r}")
    if step is not None:
        try:
            s = checks.number(step, "linearize: step")
        except ModelError:
            s = float("nan")
        lo, hi = STEP_RANGE
        if not (math.isfinite(s) and lo <= s <= hi):
            raise ModelError(f"linearize: step must be a number in [{lo:g}, {hi:g}] (the absolute step of the q "
                             f"differences with friction, rad, m or modal units; default {RICHARDSON_STEP:g}): below, "
                             "the friction loop's tolerance and round-off swamp the difference; above, it is no "
                             f"derivative; got {checks.shown(step)}")
        step = s
    nv = robot.nv
    q0 = checks.operating_q(robot, q)
    v0 = np.zeros(nv) if v is None else robot._v(v).copy()
    u0 = np.zeros(nv) if u is None else robot._v(u, "u").copy()
    Bu, in_labels, Cq, out_labels = _input_output(robot, inputs, outputs, q0)
    notes: list = []
    locked: list = []
    has_friction = friction == "on" and robot.model.fr_body.size > 0
    if friction == "on" and not has_friction:  # it would linearise without friction under a '(friction on)' title
        raise ModelError("linearize: friction = 'on': the robot has no friction joints (no joint has a friction "
                         "table); leave it out or use 'off'")
    if step is not None and not has_friction:
        raise ModelError(f"linearize: step = {step:g} is the difference step of friction = 'on'; "
                         + ("the robot has no friction joints, so" if friction == "on" else "with friction = 'off'")
                         + " every block is exact (complex step) and no step is read: leave step out")
    step = RICHARDSON_STEP if step is None else step
    notes += checks.deflection_notes(robot, q0)
    if has_friction and np.any(robot.model.fr_law == LAW_CODES["lugre"]):
        raise ModelError("linearize: the LuGre law's bristle states are not linearised; use friction='off' "
                         "or another law")

    keep = np.arange(nv)
    if not has_friction:
        try:
            Fq, Fv, Fu, rows = _complex_step_blocks(robot, q0, v0, u0, Bu)
        except NumericalError:
            _refuse_singular(robot, q0)
            raise
        return _finite(_assemble(robot, keep, Fq, Fv, Fu, Cq, v0, q0, u0, in_labels, out_labels, friction, True, 0.0,
                         [], notes, rows + 2))
    tmap = tangent_map(robot)
    try:
        sol = robot.friction_dynamics(q0, v0, u0)
    except NumericalError:
        _refuse_singular(robot, q0)
        raise
    if not sol["converged"]:
        raise ModelError("linearize: the friction loop does not converge at this state")
    stuck = [k for k, (s, w) in enumerate(zip(sol["state"], sol["slip_rate"])) if s == 1 or abs(w) < STUCK_RATE]
    locked = [robot.friction_joint_names[k] for k in stuck]
    held = [int(robot.model.fr_v[k]) for k in stuck]
    keep = np.array([k for k in range(nv) if k not in held], dtype=int)
    slips = np.abs(sol["slip_rate"][[k for k in range(len(sol["state"])) if k not in stuck]])
    step_v = min(1.0, 0.25 * slips.min()) if slips.size else 1.0
    held_labels = {robot.v_labels[k]: 0.0 for k in held}

    def f(Q, V, U):
        try:
            if not held:
                return robot.forward_dynamics_batch(Q, V, U, friction="implicit")
            return np.array([robot.prescribed_dynamics(a, b, c, held_labels, friction="implicit")["vdot"]
                             for a, b, c in zip(Q, V, U)])
        except NumericalError as err:
            what = f"holding the stuck joints {', '.join(locked)} fixed" if held else "the friction dynamics"
            raise NumericalError(f"linearize: {what} failed at a state step = {step:g} from the operating point "
                                 f"(speeds up to {np.abs(v0).max():.3g}): {err}; try a smaller step or a state "
                                 "the robot reaches") from None

    # every perturbed state in one batch, blocks of rows [+h, -h] per step: q, v and u columns at
    # +-step and +-step/2
    n = keep.size
    hs = (step, step / 2)
    v_steps = (step_v, step_v / 2)
    s_u0 = 1e-3 * max(1.0, np.abs(u0).max())  # N m: a thousandth of the operating input
    u_steps = (s_u0, s_u0 / 2)
    rows = n * (2 * len(hs) + 2 * len(v_steps)) + Bu.shape[1] * 4 + 1  # the last: the operating point itself
    Q, V, U = np.tile(q0, (rows, 1)), np.tile(v0, (rows, 1)), np.tile(u0, (rows, 1))
    blocks = []  # (kind, step, first row): n (or n_inputs) rows at +step, then as many at -step
    r = 0
    plain = np.array([tmap[k][0] == "q" for k in keep])
    qcol = np.array([tmap[k][1] if tmap[k][0] == "q" else 0 for k in keep])
    for h in hs:
        for sgn in (1, -1):
            Q[r + np.flatnonzero(plain), qcol[plain]] += sgn * h
            for c in np.flatnonzero(~plain):  # a free body's attitude: turned about an absolute axis
                Q[r + c] = retract(q0, tmap[keep[c]], sgn * h)
            r += n
        blocks.append(("q", h, r - 2 * n))
    for s_v in v_steps:
        for sgn in (1, -1):
            V[r + np.arange(n), keep] += sgn * s_v
            r += n
        blocks.append(("v", s_v, r - 2 * n))
    nu = Bu.shape[1]
    for s_u in u_steps:
        for sgn in (1, -1):
            U[r:r + nu] += sgn * s_u * Bu.T
            r += nu
        blocks.append(("u", s_u, r - 2 * nu))
    Y = f(Q, V, U)
    Y0 = Y[-1]

    def derivative(kind):
        """The block's columns (rows: the kept coordinates); Richardson's extrapolation of two steps, and
        two error estimates: truncation, |extrapolated - finer| (the finer difference's error, larger than the
        extrapolation's); and noise, the friction loop's tolerance and round-off over the step, which the
        two differences share and the first estimate misses (it is small however wrong a too small step
        makes the columns). The noise comes from the second differences at the two steps, whose combination
        s(h) - 4 s(h/2) cancels the smooth part to O(h^4) and leaves the evaluations' noise: for noise of
        size sigma in each evaluation it is about 8 sigma, and the extrapolated column's noise about
        1.9 sigma / h, so |s(h) - 4 s(h/2)| / h bounds it with a margin."""
        d, second, steps = [], [], []
        for k, h, r0 in blocks:
            if k == kind:
                m = nu if kind == "u" else n
                plus, minus = Y[r0:r0 + m], Y[r0 + m:r0 + 2 * m]
                d.append(((plus - minus) / (2 * h))[:, keep].T)
                second.append((plus + minus - 2 * Y0)[:, keep].T)
                steps.append(h)
        rich = (4 * d[1] - d[0]) / 3
        truncation = float(np.abs(rich - d[1]).max())
        noise = float(np.abs(second[0] - 4 * second[1]).max()) / steps[0]
        return rich, truncation, noise

    Fq, tq, nq_ = derivative("q")
    Fv, tv, nv_ = derivative("v")
    Fu, tu, nu_ = derivative("u")
    truncation, noise = max(tq, tv, tu), max(nq_, nv_, nu_)
    scale = max(np.abs(Fq).max(), np.abs(Fv).max(), 1e-300)
    err = max(truncation, noise) / scale
    if err > ERROR_NOTE:  # said, never only a number in a field
        notes.append(f"Note: the differenced blocks' estimated error is {err:.1e} of their largest entry (above "
                     f"{ERROR_NOTE:g}; step = {step:g}, speed step {step_v:.3g}): the friction dynamics are not smooth "
                     "on the steps' scale (a joint near sticking, a stiff mode), or a step so small that round-off and "
                     f"the friction loop's tolerance show; the default step {RICHARDSON_STEP:g} balances the two")

    return _finite(_assemble(robot, keep, Fq, Fv, Fu, Cq, v0, q0, u0, in_labels, out_labels, friction, False,
                             err, locked, notes, rows))


def _refuse_singular(robot: Robot, q0) -> None:
    """A ModelError naming the coordinates when Z is singular at the pose (the cause of a failed
    factorisation); otherwise nothing (the failure is numerical: a blown-up state)."""
    nv = robot.nv
    checks.refuse_singular(robot, robot.mass_matrix(q0), list(range(nv)), "q", "linearize", q0)


def _finite(lm: LinearModel) -> LinearModel:
    """NumericalError when a block is not finite at the state (speeds or inputs so large that the
    dynamics overflow): a matrix of NaN would otherwise pass as a model."""
    for name in ("A", "B"):
        M = getattr(lm, name)
        if not np.all(np.isfinite(M)):
            r, c = np.argwhere(~np.isfinite(M))[0]
            raise NumericalError(f"linearize: {name}[{r}, {c}] ({lm.state_labels[r]}) is not finite at this state: the "
                                 "dynamics overflow at these speeds or inputs (a blown-up state); linearise about "
                                 "a state the robot reaches")
    return lm


@dataclass(frozen=True)
class _ColumnPlan:
    """The complex-step columns of a robot (:func:`_complex_step_blocks`), in the order the kernel takes
    them (the body's last first, derivatives.py): ``first`` the body of each; rows ``q_rows`` perturb
    ``q[q_index]``, rows ``rot_rows`` turn a free body's attitude (``rot_dirs``: (first quaternion entry,
    axis)), rows ``v_rows`` perturb ``v[v_index]`` (so they are F_v's columns ``v_index``); rows
    ``fq_rows`` are F_q's columns ``fq_cols``."""

    first: np.ndarray
    q_rows: np.ndarray
    q_index: np.ndarray
    rot_rows: list
    rot_dirs: list
    v_rows: np.ndarray
    v_index: np.ndarray
    fq_rows: np.ndarray
    fq_cols: np.ndarray
    attitude: int  # the base attitude's first speed index when its columns come from symmetry, else -1
    coaxial: list  # [(rotor's speed index, link's, spring difference jk_link, jk_rotor)] (_coaxial_rotors)
    spring_units: np.ndarray  # nv x 2 per coaxial rotor: e_link, e_rotor (their Z^-1 e columns)

    @functools.cached_property
    def coaxial_arrays(self):
        """The coaxial rotors' speed indices, the links', k_link and k_rotor, as arrays."""
        return tuple(np.array(c) for c in zip(*self.coaxial))


_UNIT_QUATERNIONS = np.eye(4)[1:]  # (0, e_axis) for axis x, y, z


# robot -> {symmetry: its column plan, ("labels", kept coordinates): the state labels}
_PLANS: "weakref.WeakKeyDictionary[Robot, dict]" = weakref.WeakKeyDictionary()


def _column_plan(robot: Robot, symmetry: bool = True) -> _ColumnPlan:
    plans = _PLANS.setdefault(robot, {})
    if symmetry in plans:
        return plans[symmetry]
    nv, m, tmap = robot.nv, robot.model, tangent_map(robot)
    body = np.empty(nv, dtype=np.int64)  # the body whose coordinate each speed is
    translation = set()
    for i in range(len(robot.bodies)):
        vs, ny = int(m.vstart[i]), int(m.nj[i]) + int(m.ns[i])
        body[vs:vs + ny] = i
        if m.jtype[i] == FREE:
            translation.update(range(vs, vs + 3))
    # a free body's position and linear velocity are left out (zero columns, module docstring); so are its
    # attitude's when the free body carries the whole tree and nothing is fixed in space (symmetry)
    free = [i for i in range(len(robot.bodies)) if m.jtype[i] == FREE]
    rotation = set()
    if (symmetry and len(free) == 1 and free[0] == 0 and all(m.parent[i] >= 0 for i in range(1, len(robot.bodies)))
            and not np.any(m.gravity) and m.load_body.size == 0):
        rotation = set(range(int(m.vstart[0]) + 3, int(m.vstart[0]) + 6))
    coaxial = _coaxial_rotors(robot) if symmetry else []
    rotors = {c[0] for c in coaxial}
    cols = [(kind, k) for kind in ("q", "v") for k in range(nv)
            if k not in translation and not (kind == "q" and (k in rotation or k in rotors))]
    cols.sort(key=lambda c: -body[c[1]])
    qr = [(r, tmap[k][1]) for r, (kind, k) in enumerate(cols) if kind == "q" and tmap[k][0] == "q"]
    rot = [(r, tmap[k]) for r, (kind, k) in enumerate(cols) if kind == "q" and tmap[k][0] != "q"]
    vr = [(r, k) for r, (kind, k) in enumerate(cols) if kind == "v"]
    fq = [(r, k) for r, (kind, k) in enumerate(cols) if kind == "q"]

    def ix(pairs, c):
        return np.array([p[c] for p in pairs], dtype=np.int64)

    plan = _ColumnPlan(np.array([body[k] for _, k in cols], dtype=np.int64), ix(qr, 0), ix(qr, 1),
                       [p[0] for p in rot], [p[1][1] for p in rot], ix(vr, 0), ix(vr, 1), ix(fq, 0), ix(fq, 1),
                       min(rotation) if rotation else -1, coaxial, _spring_units(nv, coaxial))
    plans[symmetry] = plan
    return plan


def _spring_units(nv: int, coaxial: list) -> np.ndarray:
    E = np.zeros((nv, 2 * len(coaxial)))
    for j, (kr, kl, _, _) in enumerate(coaxial):
        E[kl, 2 * j], E[kr, 2 * j + 1] = 1.0, 1.0
    return E


def _coaxial_rotors(robot: Robot) -> list:
    """The rotors whose angle acts as the link's: a revolute body R (a Spong joint's rotor, theta-) with no
    modes, no load and one child L, its mass centre on its axis and its inertia axisymmetric about it, its
    frame the joint's (P marker at the origin, unturned), and L on R's origin about the same axis. Turning
    R by d with L's angle held moves every body as turning L by d does, except R about its own axis, which
    changes none of its terms: the columns of ``tau`` differ by the joint springs only,
    ``dtau/dq_R = dtau/dq_L - k_L e_L + k_R e_R``. Returns [(R's speed index, L's, k_L, k_R)]."""
    m, out = robot.model, []
    children = {}
    for i in range(1, m.parent.size):
        children.setdefault(int(m.parent[i]), []).append(i)
    loaded = set(int(b) for b in m.load_body)
    for r, kids in children.items():
        if len(kids) != 1 or r < 0 or m.jtype[r] != REVOLUTE or m.ns[r] or r in loaded:
            continue
        link = kids[0]
        n = m.axis[r]
        I0 = m.I0[r]
        axial = float(n @ I0 @ n)
        trans = I0 - axial * np.outer(n, n)  # t (1 - n n^T) for an axisymmetric inertia
        t = float(np.trace(trans)) / 2.0
        eye = np.eye(3)
        if not (m.jtype[link] == REVOLUTE and np.allclose(m.axis[link], n, rtol=0.0, atol=1e-15)
                and not np.any(m.S0[r]) and not np.any(m.p_pos[r]) and np.array_equal(m.p_rot[r], eye)
                and not np.any(m.q_pos[link]) and np.array_equal(m.q_rot[link], eye)
                and np.allclose(trans, t * (eye - np.outer(n, n)), rtol=0.0, atol=1e-14 * max(abs(axial), abs(t), 1e-300))):
            continue
        out.append((int(m.vstart[r]), int(m.vstart[link]), float(m.jk[link]), float(m.jk[r])))
    return out


def _complex_step_blocks(robot: Robot, q0, v0, u0, Bu, symmetry: bool = True):
    """``F_q``, ``F_v``, ``F_u`` without friction (module docstring): the complex-step columns of the
    inverse dynamics at ``a0``, solved with ``Z`` together with ``B_u`` (``symmetry``: the base attitude's
    columns from the rotation symmetry where it holds). Also returns the number of complex columns."""
    nv, plan = robot.nv, _column_plan(robot, symmetry)
    a0 = robot.forward_dynamics(q0, v0, u0)
    h = COMPLEX_STEP
    n_cols = plan.first.size
    Q = np.empty((n_cols, q0.size), complex)
    Q[:] = q0
    V = np.empty((n_cols, nv), complex)
    V[:] = v0
    Q[plan.q_rows, plan.q_index] += 1j * h
    for r, (i0, axis) in zip(plan.rot_rows, plan.rot_dirs):
        # turned by exp(i h e_axis) about an absolute axis: to first order in h (all the complex step
        # reads) the quaternion gains i h/2 (e_axis, 0) * q0
        Q[r, i0:i0 + 4] += 0.5j * h * quaternion_product(_UNIT_QUATERNIONS[axis], q0[i0:i0 + 4])
    V[plan.v_rows, plan.v_index] += 1j * h
    nu = Bu.shape[1]
    # the inputs as rows, then the springs' unit columns of the coaxial rotors (their Z^-1 e)
    inputs = np.concatenate((Bu.T, plan.spring_units.T)) if plan.coaxial else np.ascontiguousarray(Bu.T)
    # the blocks transposed (a row per column: the kernel's layout), so every copy reads whole rows
    D = robot._linear_columns(q0, v0, a0, Q, V, plan.first, h, inputs)  # row r: d ydd / d(column r); then Z^-1 B_u
    FqT, FvT = np.zeros((nv, nv)), np.zeros((nv, nv))
    FqT[plan.fq_cols] = D[plan.fq_rows]
    FvT[plan.v_index] = D[plan.v_rows]
    if plan.coaxial:  # F = -Z^-1 dtau/dq (_coaxial_rotors)
        kr, kl, k_link, k_rotor = plan.coaxial_arrays
        units = D[n_cols + nu:]
        FqT[kr] = FqT[kl] + k_link[:, None] * units[0::2] - k_rotor[:, None] * units[1::2]
    if plan.attitude >= 0:
        # the whole robot turned about an absolute axis e with the speeds held: as the dynamics commute with
        # a rigid rotation R of everything (ydd(R q, v) = R ydd(q, R^T v) on the base's absolute vectors),
        # the column is W_e a0 - F_v W_e v0, with W_e = [e x] on the base's linear and angular parts
        k0 = plan.attitude
        vs = k0 - 3  # the free body's first speed (its linear velocity, then the attitude's rates)
        FqT[k0:k0 + 3] = _turned(a0, vs).T - _turned(v0[vs:vs + 6], 0).T @ FvT[vs:vs + 6]  # W_e: base rows only
    return FqT.T, FvT.T, D[n_cols:n_cols + nu].T, n_cols


def _turned(x, vs: int) -> np.ndarray:
    """``[W_x x, W_y x, W_z x]`` (nv x 3): ``e x`` applied to the free body's linear and angular parts of
    ``x`` (at ``vs``) for the three absolute axes, zero elsewhere (joint and modal entries are relative:
    a rigid rotation leaves them). ``e_a x p`` is column ``a`` of ``-[p x]``."""
    out = np.zeros((x.size, 3))
    for s in (vs, vs + 3):
        p0, p1, p2 = x[s], x[s + 1], x[s + 2]
        out[s:s + 3] = ((0.0, p2, -p1), (-p2, 0.0, p0), (p1, -p0, 0.0))
    return out


def _assemble(robot, keep, Fq, Fv, Fu, Cq, v0, q0, u0, in_labels, out_labels, friction, exact, err, locked,
              notes, evaluations) -> LinearModel:
    """A, B, C, D from the blocks (module docstring) on the kept coordinates."""
    n, nv = keep.size, robot.nv
    m = robot.model
    A = np.zeros((2 * n, 2 * n))
    A[n:, :n], A[n:, n:] = Fq, Fv
    A[np.arange(n), n + np.arange(n)] = 1.0
    full = n == nv  # nothing locked: the tangent coordinates are v's
    pos = np.arange(nv) if full else np.full(nv, -1)
    if not full:
        pos[keep] = np.arange(n)
    for i in range(m.parent.size):  # d(dtheta)/dt = domega + omega0 x dtheta on each free body
        if m.jtype[i] == FREE:
            r0 = int(m.vstart[i]) + 3
            w = v0[r0:r0 + 3]
            x, y, z = pos[r0:r0 + 3]
            A[x, y], A[x, z], A[y, x], A[y, z], A[z, x], A[z, y] = -w[2], w[1], w[2], -w[0], -w[1], w[0]
    B = np.zeros((2 * n, Fu.shape[1]))
    B[n:] = Fu
    C = np.zeros((Cq.shape[0], 2 * n))
    C[:, :n] = Cq if full else Cq[:, keep]
    D = np.zeros((Cq.shape[0], Fu.shape[1]))
    state_labels = _state_labels(robot, tuple(keep.tolist()))
    if locked:
        notes.append(f"stuck at this state, treated as locked: {', '.join(locked)}")
        dropped = [k for k in range(nv) if k not in set(keep.tolist())]
        if np.any(np.abs(Cq[:, dropped]) > 0):
            notes.append("outputs that read a locked coordinate see it held at its value")
    return LinearModel(A, B, C, D, state_labels, in_labels, out_labels, q0, v0, u0, friction=friction,
                       exact=exact, error_estimate=err, locked=locked, notes=notes, evaluations=evaluations)
