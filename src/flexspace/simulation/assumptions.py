"""Is the model inside its assumptions? Checks that turn into warnings of a run, with the numbers.

- **Step against the highest mode** (before an RK4 run, and for ``method="auto"``, which runs RK4 only
  where its step is stable and the implicit method elsewhere): classical RK4 is stable for
  ``dt omega_max <= 2.78`` on an undamped mode (the warning names that dt and the implicit
  method, which is stable at any dt); ``omega_max`` is the highest frequency of the
  model linearised at the initial state (mass matrix and the stiffness ``-d(z + f_s)/dq`` by central
  differences; spin stiffening and softening at the initial speeds included).
- **Small deformation** (after a run): a beam's tip deflection beyond ``DEFLECTION_LIMIT`` of its
  length is outside small-deformation theory (the modal kinematics keep bending to first order in
  the slope, the foreshortening of geometric stiffening to second).
- **Control period against the gains** (a sampled controller): a PD law ``kp e + kd e_dot`` per unit
  inertia, held over ``T``, acts like a continuous one only when ``T sqrt(kp) <= 0.2`` and
  ``T kd <= 0.5``; beyond the zero-order hold adds phase lag, and at ``T kd >= 2`` or so the
  sampled loop goes unstable (Franklin, Powell & Workman, *Digital Control*, ch. 7).
"""

from __future__ import annotations

import numpy as np

from flexspace.robot import tip_deflections

RK4_STABILITY = 2.78  # |lambda dt| on the imaginary axis where classical RK4 becomes unstable
STEP_MARGIN = 0.9  # the step suggested: this fraction of the limit
DEFLECTION_LIMIT = 0.10  # tip deflection / length
CONTROL_OMEGA_T = 0.2  # T sqrt(kp)
CONTROL_DAMP_T = 0.5  # T kd


def _tangent_q(robot, q, k: int, h: float) -> np.ndarray:
    """``q`` moved by ``h`` along speed ``k``: the identity except on a free base's rotation, which
    is left alone (the potential energy does not depend on the base attitude without gravity)."""
    m = robot.model
    out = q.copy()
    for i in range(m.parent.size):
        vs, qs = int(m.vstart[i]), int(m.qstart[i])
        n = int(m.nj[i]) + int(m.ns[i])
        if vs <= k < vs + n:
            r = k - vs
            if m.jtype[i] == 0:  # FREE: 3 positions, 3 rotations (skipped), then modes after the quaternion
                if r < 3:
                    out[qs + r] += h
                elif r >= 6:
                    out[qs + 7 + r - 6] += h
                return out
            out[qs + r] += h
            return out
    return out


def highest_frequency(robot, q0=None, v0=None) -> float:
    """Highest undamped natural frequency (rad/s) of the model linearised at ``(q0, v0)``; NaN when
    its mass matrix is not positive definite there."""
    import scipy.linalg as sla

    q0 = robot.neutral() if q0 is None else np.asarray(q0, float)
    v0 = np.zeros(robot.nv) if v0 is None else np.asarray(v0, float)
    M = robot.mass_matrix(q0)
    K = np.zeros((robot.nv, robot.nv))
    h = 1e-6
    for k in range(robot.nv):
        qp, qm = _tangent_q(robot, q0, k, h), _tangent_q(robot, q0, k, -h)
        if np.array_equal(qp, q0):
            continue
        K[:, k] = -(robot.bias_forces(qp, v0) - robot.bias_forces(qm, v0)) / (2 * h)
    try:
        lam = sla.eigh(0.5 * (K + K.T), M, eigvals_only=True)
    except np.linalg.LinAlgError:  # M not positive definite here: no frequencies (the run reports it)
        return float("nan")
    return float(np.sqrt(max(lam.max(), 0.0)))


def step_warning(robot, dt: float, q0=None, v0=None) -> str | None:
    """A warning if the RK4 step ``dt`` (s) is above the stability limit of the highest mode."""
    w = highest_frequency(robot, q0, v0)
    if not w > 0 or dt * w <= RK4_STABILITY:
        return None
    good = STEP_MARGIN * RK4_STABILITY / w
    return (f"dt = {dt:.3g} s is above RK4's stability limit {RK4_STABILITY / w:.3g} s for the highest mode "
            f"({w / (2 * np.pi):.4g} Hz, omega = {w:.4g} rad/s, at the initial state): the run will blow up; "
            f"RK4 is stable for dt <= {RK4_STABILITY / w:.3g} s, use dt <= {good:.3g} s, or method='implicit' "
            f"(generalized-alpha, stable at any dt; it damps the modes the step cannot resolve, rho_inf)")


def choose_method(robot, dt: float, q0=None, v0=None, prescribed: bool = False) -> tuple[str, str]:
    """``(method, why)`` for ``simulate(method="auto")``: ``"rk4"`` when ``dt omega_max`` is within
    STEP_MARGIN of RK4's stability limit on the model's highest mode at ``(q0, v0)``, else
    ``"implicit"``; ``"rk4"`` for a run with prescribed motion (which only RK4 imposes)."""
    if prescribed:
        return "rk4", "prescribed motion: RK4 (the only method that imposes it)"
    w = highest_frequency(robot, q0, v0)
    limit = STEP_MARGIN * RK4_STABILITY
    if not w > 0:  # (NaN: Z not positive definite at the initial state, which the run then reports)
        return "rk4", "RK4: no elastic mode at the initial state"
    if dt * w <= limit:
        return "rk4", (f"RK4: dt omega_max = {dt * w:.3g} <= {limit:.3g} (highest mode {w / (2 * np.pi):.4g} Hz at the "
                       "initial state)")
    return "implicit", (f"implicit (generalized-alpha): dt omega_max = {dt * w:.3g} > {limit:.3g} (highest mode "
                        f"{w / (2 * np.pi):.4g} Hz at the initial state); RK4 would need dt <= {limit / w:.3g} s")


def deflection_warnings(robot, q: np.ndarray, t: np.ndarray) -> list[str]:
    """A warning per beam whose tip deflection exceeded DEFLECTION_LIMIT of its length in the samples."""
    out = []
    if q.shape[0] == 0:
        return out
    for body, d in tip_deflections(robot, q):
        k = int(np.argmax(d))
        if d[k] > DEFLECTION_LIMIT * body.length:
            out.append(f"{body.name}: tip deflection {d[k]:.3g} m = {d[k] / body.length:.0%} of its length "
                       f"{body.length:g} m at t = {t[k]:.4g} s, beyond small-deformation theory "
                       f"({DEFLECTION_LIMIT:.0%}); the result is not reliable there")
    return out


def control_warnings(controller) -> list[str]:
    """A warning if a sampled PD-type law's period is coarse for its gains (per unit inertia)."""
    T = getattr(controller, "control_dt", None)
    gains = getattr(controller, "gains_per_unit_inertia", None)
    if T is None or gains is None:
        return []
    gains = gains()
    out = []
    for kp_, kd_ in gains:
        wt, dt_ = T * np.sqrt(max(kp_, 0.0)), T * kd_
        if wt > CONTROL_OMEGA_T or dt_ > CONTROL_DAMP_T:
            good = min(CONTROL_OMEGA_T / np.sqrt(max(kp_, 1e-300)), CONTROL_DAMP_T / max(kd_, 1e-300))
            out.append(f"control period {T:.3g} s is coarse for the gains (kp = {kp_:.3g} 1/s^2, kd = {kd_:.3g} 1/s "
                       f"per unit inertia: T sqrt(kp) = {wt:.2f}, T kd = {dt_:.2f}; a sampled law behaves like "
                       f"the continuous one for T sqrt(kp) <= {CONTROL_OMEGA_T}, T kd <= {CONTROL_DAMP_T}): "
                       f"use control_dt <= {good:.3g} s")
    return out
