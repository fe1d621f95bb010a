"""The qualitative claims of the paper's §4, each as a check with a stated criterion.

Every check takes plain arrays (times in s, angles in rad, torques in N m; one column per joint)
and returns a :class:`Check`: a verdict (``"yes"``, ``"partly"``, ``"no"``), the measured numbers
as text, and the numbers themselves. The demo (app/demo.py) applies them to the paper's model and
to the converged model and writes the table "Qualitative claims of §4" of ``report.md``; the tests
(tests/test_claims.py) apply them to synthetic signals whose answer is known.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

YES, PARTLY, NO = "yes", "partly", "no"


@dataclass
class Check:
    verdict: str
    measured: str
    values: dict = field(default_factory=dict)

    def cell(self) -> str:
        return f"**{self.verdict}**: {self.measured}"


def _deg(x):
    return np.degrees(np.asarray(x, float))


def _list(x, nd=2):
    return "[" + ", ".join(f"{v:.{nd}f}" for v in np.atleast_1d(x)) + "]"


def _g(x):
    """A number for the report, 3 significant digits."""
    return f"{x:.3g}"


def _graded(n_ok: int, n: int) -> str:
    return YES if n_ok == n else (PARTLY if n_ok > 0 else NO)


# ------------------------------------------------------------------ signal measures
def highpass(t, x, f_cut: float):
    """The part of each column of ``x`` above ``f_cut`` (Hz) and ``x`` less its linear trend: a
    4th-order Butterworth high-pass run forwards and backwards (no phase shift), the ends padded by
    odd extension (which continues the slope, so the ends add no spurious high frequencies)."""
    from scipy import signal

    t = np.asarray(t, float)
    x = np.asarray(x, float).reshape(len(t), -1)
    A = np.column_stack([np.ones_like(t), t - t.mean()])
    res = x - A @ np.linalg.lstsq(A, x, rcond=None)[0]
    fs = 1.0 / float(np.mean(np.diff(t)))
    sos = signal.butter(4, f_cut, "highpass", fs=fs, output="sos")
    pad = min(len(t) - 1, int(3 * fs / f_cut))
    return signal.sosfiltfilt(sos, res, axis=0, padtype="odd", padlen=pad), res


def high_frequency_fraction(t, x, f_cut: float) -> np.ndarray:
    """Per column: RMS of the components of ``x`` above ``f_cut`` (Hz, ``highpass``) over the RMS of
    ``x`` about its linear trend (0 for a constant or linear column): a drift is not high frequency."""
    hf, res = highpass(t, x, f_cut)
    tot = np.sqrt(np.mean(res**2, axis=0))
    ok = tot > 1e-15 * np.maximum(np.abs(np.asarray(x, float).reshape(len(hf), -1)).max(0), 1e-300)
    return np.where(ok, np.sqrt(np.mean(hf**2, axis=0)) / np.where(ok, tot, 1.0), 0.0)


def delay(t, x, x_ref, max_delay: float = 0.5) -> np.ndarray:
    """Per column: the time shift (s) by which ``x`` lags ``x_ref`` (positive: ``x`` later), the
    maximum of the cross-correlation of their rates (means removed) within +- ``max_delay``."""
    t = np.asarray(t, float)
    dt = float(np.mean(np.diff(t)))
    vx = np.gradient(np.asarray(x, float).reshape(len(t), -1), dt, axis=0)
    vr = np.gradient(np.asarray(x_ref, float).reshape(len(t), -1), dt, axis=0)
    vx, vr = vx - vx.mean(0), vr - vr.mean(0)
    m = min(int(round(max_delay / dt)), len(t) - 2)  # a short run: shifts within it
    shifts = np.arange(-m, m + 1)
    out = np.zeros(vx.shape[1])
    for k in range(vx.shape[1]):
        c = [np.dot(vx[max(s, 0):len(t) + min(s, 0), k], vr[max(-s, 0):len(t) - max(s, 0), k]) for s in shifts]
        out[k] = shifts[int(np.argmax(c))] * dt
    return out


def hysteresis_index(t, drive, friction, theta, period: float) -> np.ndarray:
    """Per joint: the area of the loop of the friction torque against the joint angle,
    |integral of T_f d theta| per cycle of the drive, over the box of the drive-torque against
    joint-angle loop, ptp(drive) * ptp(theta) per cycle, summed over the whole cycles of the run.
    For Coulomb friction T_f = +-F against a sine drive of amplitude A this is F / A: the width of the
    hysteresis loop (theta against the drive) relative to the drive's range; 0 without friction."""
    t = np.asarray(t, float)
    n = int(np.floor((t[-1] - t[0]) / period + 1e-9))
    drive, friction, theta = (np.asarray(a, float).reshape(len(t), -1) for a in (drive, friction, theta))
    area = np.zeros(theta.shape[1])
    box = np.zeros(theta.shape[1])
    for c in range(n):
        s = (t >= t[0] + c * period - 1e-12) & (t <= t[0] + (c + 1) * period + 1e-12)
        dth = np.diff(theta[s], axis=0)
        fm = 0.5 * (friction[s][1:] + friction[s][:-1])
        area += np.abs((fm * dth).sum(axis=0))
        box += np.ptp(drive[s], axis=0) * np.ptp(theta[s], axis=0)
    return np.where(box > 0, area / np.where(box > 0, box, 1.0), 0.0)


# ------------------------------------------------------------------ §4.1
AGREEMENT_TOL = 0.05


def agreement(theta, theta_ref) -> Check:
    """§4.1 "the two methods are in agreement": every joint angle within 5 % of its motion range
    (ptp of the reference) of an independent reference at every sample."""
    theta, theta_ref = np.asarray(theta, float), np.asarray(theta_ref, float)
    rel = np.abs(theta - theta_ref).max(0) / np.maximum(np.ptp(theta_ref, axis=0), 1e-12)
    ok = int((rel <= AGREEMENT_TOL).sum())
    return Check(_graded(ok, rel.size),
                 f"max difference per joint {_list(100 * rel, 1)} % of the joint's motion ({ok}/{rel.size} within 5 %)",
                 {"relative": rel})


# ------------------------------------------------------------------ §4.2
def lags_behind(t, theta_friction, theta_ideal) -> Check:
    """§4.2 "the motion ... considering friction lags behind the robot with ideal joints": the delay
    of each joint's motion behind the ideal joint's (cross-correlation of the rates) is positive
    (at least one sample)."""
    d = delay(t, theta_friction, theta_ideal)
    dt = float(np.mean(np.diff(t)))
    ok = int((d >= dt - 1e-12).sum())
    return Check(_graded(ok, d.size), f"delay per joint {_list(1e3 * d, 0)} ms ({ok}/{d.size} behind)", {"delay": d})


HYSTERESIS_MIN = 0.1


def hysteresis(t, drive, friction, theta, period: float, joints=(3, 4, 5)) -> Check:
    """§4.2 "hysteresis obviously appears in Joint 4-6": the hysteresis index (hysteresis_index:
    loop width relative to the drive range) is at least 0.1 in each of those joints (a loop a
    tenth of the figure wide), and larger than in any of the other joints."""
    h = hysteresis_index(t, drive, friction, theta, period)
    sel = np.zeros(h.size, bool)
    sel[list(joints)] = True
    ok = int((h[sel] >= HYSTERESIS_MIN).sum())
    v = _graded(ok, int(sel.sum()))
    if v == YES and (~sel).any() and h[sel].min() <= h[~sel].max():
        v = PARTLY
    return Check(v, f"hysteresis index per joint {_list(h, 3)} (>= {HYSTERESIS_MIN} in {ok}/{int(sel.sum())} of joints "
                 f"{', '.join(str(j + 1) for j in joints)})", {"index": h})


def friction_drive_ratio(drive, friction) -> np.ndarray:
    return np.abs(np.asarray(friction)).max(0) / np.maximum(np.abs(np.asarray(drive)).max(0), 1e-300)


def drive_dominates(drive, friction, strong=(0, 1, 2), weak=(3, 4, 5)) -> Check:
    """§4.2 "the driving torque is much larger than the frictional torque in the Joint 1-3 ... the
    difference ... of Joint 4-6 is small": max|T_f| / max|drive| <= 0.1 in joints 1-3 and >= 0.3 in
    joints 4-6."""
    r = friction_drive_ratio(drive, friction)
    a = bool((r[list(strong)] <= 0.1).all())
    b = bool((r[list(weak)] >= 0.3).all())
    return Check(YES if a and b else (PARTLY if a or b else NO),
                 f"max friction / max drive {_list(r, 3)}", {"ratio": r})


def less_affected_with_more_drive(amplitude, affected) -> Check:
    """§4.2 "the greater the driving torque ..., the less the variation of joint angle is affected by
    friction ... especially in Joint 6": grouping joints by drive amplitude, every joint of a group
    with a larger drive is less affected (friction lag / motion range) than every joint of a group with
    a smaller one (yes); only the group means are so ordered (partly)."""
    amp = np.asarray(amplitude, float)
    aff = np.asarray(affected, float)
    levels = np.unique(amp)[::-1]  # largest drive first
    groups = [aff[amp == a] for a in levels]
    strict = all(g1.max() < g2.min() for g1, g2 in zip(groups, groups[1:]))
    means = [g.mean() for g in groups]
    ordered = all(m1 < m2 for m1, m2 in zip(means, means[1:]))
    return Check(YES if strict else (PARTLY if ordered else NO),
                 f"lag / motion range per joint {_list(aff, 3)} for drives {_list(amp, 1)} N m", {"affected": aff})


PAPER_MAX_DEFLECTION_DEG = 5.581


def deflection_size(deflection, paper_deg: float = PAPER_MAX_DEFLECTION_DEG) -> Check:
    """§4.2 "the flexible joint deflections are as large as 5.581 deg": the largest deflection within
    a factor 2 of the paper's (yes), within a factor 3 (partly)."""
    m = float(_deg(np.abs(deflection)).max())
    f = max(m / paper_deg, paper_deg / max(m, 1e-300))
    return Check(YES if f <= 2 else (PARTLY if f <= 3 else NO),
                 f"largest deflection {m:.2f} deg (paper {paper_deg} deg)", {"max_deg": m})


BURR_CUT_HZ = 2.0


def stands_out(index, joint: int = 5, factor: float = 2.0, floor: float = 0.05):
    """Whether ``index[joint]`` is at least ``factor`` times every other joint's and at least ``floor``."""
    index = np.asarray(index, float)
    others = np.delete(index, joint)
    a = index[joint] >= factor * others.max()
    b = index[joint] >= floor
    return YES if a and b else (PARTLY if a or b else NO)


def joint6_burr(t, deflection, f_cut: float = BURR_CUT_HZ) -> Check:
    """§4.2 "compared to Joint 1-5, the result of Joint 6 presents a non-smooth high-frequency 'burr'
    response": the high-frequency fraction of the deflection (components above 2 Hz, twice the
    drive frequency) of joint 6 is at least twice every other joint's and at least 0.05."""
    h = high_frequency_fraction(t, deflection, f_cut)
    return Check(stands_out(h), f"high-frequency fraction (> {f_cut:g} Hz) of the deflection {_list(h, 3)}",
                 {"index": h})


# ------------------------------------------------------------------ §4.3
def no_overshoot(theta, goal, start, base_attitude, joints=(0, 1, 2, 3, 4), tol: float = 0.01) -> Check:
    """§4.3 "the Base and Joints 1-5 are well controlled ... without overshoot": the overshoot past the
    goal of joints 1-5 is at most 1 % of their travel, and the base attitude stays within 1 % of the
    smallest joint travel."""
    theta = np.asarray(theta, float)
    goal, start = np.asarray(goal, float), np.asarray(start, float)
    travel = np.abs(goal - start)
    d = np.sign(goal - start)
    over = np.maximum(0.0, ((theta - goal) * d).max(0))
    rel = over / np.maximum(travel, 1e-12)
    base = float(np.abs(np.asarray(base_attitude)).max())
    ok_j = bool((rel[list(joints)] <= tol).all())
    ok_b = base <= tol * travel[travel > 0].min()
    return Check(YES if ok_j and ok_b else (PARTLY if ok_j or ok_b else NO),
                 f"overshoot joints 1-5 {_list(100 * rel[list(joints)], 2)} % of travel; base attitude within "
                 f"{_deg(base):.4f} deg", {"overshoot": rel, "base_deg": float(_deg(base))})


def tracking_errors(theta, theta_desired):
    return np.abs(np.asarray(theta, float) - np.asarray(theta_desired, float)).max(0)


def joint6_deviates(theta, theta_desired, goal, start, factor: float = 3.0, floor: float = 0.01) -> Check:
    """§4.3 "only the response of Joint 6 exists obvious deviation to the trajectory": joint 6's largest
    tracking error is at least 1 % of its travel (visible in Fig. 13) and at least 3 times every other
    joint's."""
    e = tracking_errors(theta, theta_desired)
    travel = np.abs(np.asarray(goal, float) - np.asarray(start, float))
    rel = e / np.maximum(travel, 1e-12)
    v = stands_out(rel, 5, factor, floor)
    return Check(v, f"max tracking error per joint {_list(_deg(e), 4)} deg; joint 6: {100 * rel[5]:.3g} % of its "
                 f"travel, {e[5] / max(np.delete(e, 5).max(), 1e-300):.3g} x the largest other", {"error": e, "rel": rel})


def joint6_arrives(theta, goal, start, tol: float = 0.01) -> Check:
    """§4.3 "Joint 6 could arrive at the desired position finally": its final error is at most 1 % of
    its travel."""
    e = abs(float(np.asarray(theta, float)[-1, 5]) - float(goal[5]))
    rel = e / max(abs(float(goal[5]) - float(start[5])), 1e-12)
    return Check(YES if rel <= tol else NO, f"final error of joint 6 {_deg(e):.4f} deg ({100 * rel:.3g} % of travel)",
                 {"final": e})


def joint6_friction_near_control(drive, friction) -> Check:
    """§4.3 "the frictional torque is approach to the control torque" (joint 6, Fig. 15): max|T_f| /
    max|control torque| of joint 6 at least 0.5 (yes), at least 0.2 (partly)."""
    r = friction_drive_ratio(drive, friction)
    return Check(YES if r[5] >= 0.5 else (PARTLY if r[5] >= 0.2 else NO),
                 f"max friction / max control torque per joint {_list(r, 3)}", {"ratio": r})


VIBRATION_CUT_HZ = 1.0


def joint6_vibration_intense(t, deflection, f_cut: float = VIBRATION_CUT_HZ) -> Check:
    """§4.3 "the vibration of flexible joints is effectively suppressed ... except Joint 6, of which the
    vibration is intense": the high-frequency fraction of the deflection (above 1 Hz, ten times the
    trajectory's 0.1 Hz) of joint 6 at least twice every other joint's and at least 0.05."""
    h = high_frequency_fraction(t, deflection, f_cut)
    return Check(stands_out(h), f"vibration fraction (> {f_cut:g} Hz) of the deflection {_list(h, 3)}", {"index": h})


def vibration_suppressed_in_the_end(t, deflection, window: float = 1.0, f_cut: float = VIBRATION_CUT_HZ) -> Check:
    """§4.3 "the suppression of vibration can be achieved in the end": for every joint, the RMS of the
    deflection's vibration (above 1 Hz) over the last ``window`` s is at most 10 % of its largest
    RMS over any window of the run, or at most 0.1 % of the joint's largest deflection (no vibration
    to speak of)."""
    t = np.asarray(t, float)
    hf = highpass(t, deflection, f_cut)[0]
    n = min(len(t), max(1, int(round(window / np.mean(np.diff(t))))))
    rms = np.sqrt(np.array([np.mean(hf[i:i + n] ** 2, axis=0) for i in range(0, len(t) - n + 1, max(1, n // 4))]))
    last = np.sqrt(np.mean(hf[-n:] ** 2, axis=0))
    rel = last / np.maximum(rms.max(0), 1e-300)
    scale = np.abs(np.asarray(deflection, float).reshape(len(t), -1)).max(0)
    ok = int(((rel <= 0.1) | (last <= 1e-3 * scale)).sum())
    return Check(_graded(ok, rel.size), f"last-second vibration / largest, per joint {_list(rel, 3)}", {"rel": rel})


# ------------------------------------------------------------------ the claims of §4
# (id, section, the paper's words, the check's criterion in short)
CLAIMS = [
    ("agree", "§4.1", "The performance obtained by the two methods is in agreement",
     "every joint angle within 5 % of its motion of an independent reference (the segmented-beam chain "
     "in Pinocchio; the paper used ADAMS)"),
    ("lag", "§4.2", "the motion of the robot with flexible joints considering friction lags behind the robot "
     "with ideal joints", "delay (cross-correlation of the rates) behind the ideal joints > 0 in every joint"),
    ("hysteresis", "§4.2", "the hysteresis phenomenon obviously appears in the Joint 4–6",
     "loop area of friction torque against joint angle / (ptp drive x ptp angle) per cycle >= 0.1 in joints "
     "4-6 and above joints 1-3"),
    ("more-drive", "§4.2", "the greater the driving torque is applied, the less the variation of joint angle is "
     "affected by friction", "friction lag / motion range ordered by the drive amplitude (100, 1, 0.1 N m)"),
    ("ratio", "§4.2", "the driving torque is much larger than the frictional torque in the Joint 1–3 … the "
     "difference … of Joint 4–6 is small", "max friction / max drive <= 0.1 in joints 1-3, >= 0.3 in 4-6"),
    ("deflection", "§4.2", "the flexible joint deflections are as large as 5.581°",
     "largest deflection within a factor 2 of 5.581 deg (partly: 3)"),
    ("burr", "§4.2", "compared to Joint 1–5, the result of Joint 6 presents a non-smooth high-frequency 'burr' "
     "response", "fraction of the deflection above 2 Hz: joint 6 >= 2 x every other and >= 0.05"),
    ("overshoot", "§4.3", "The Base and Joints 1–5 are well controlled by our method without overshoot",
     "overshoot of joints 1-5 <= 1 % of travel, base attitude within 1 % of the smallest travel"),
    ("deviates", "§4.3", "Only the response of Joint 6 exists obvious deviation to the trajectory",
     "joint 6's max tracking error >= 1 % of its travel and >= 3 x every other joint's"),
    ("arrives", "§4.3", "Joint 6 could arrive at the desire position finally", "final error <= 1 % of travel"),
    ("friction-6", "§4.3", "the frictional torque is approach to the control torque (Joint 6)",
     "max friction / max control torque of joint 6 >= 0.5 (partly: 0.2)"),
    ("intense", "§4.3", "the vibration of flexible joints is effectively suppressed synchronously except Joint 6, "
     "of which the vibration is intense", "fraction of the deflection above 1 Hz: joint 6 >= 2 x every other "
     "and >= 0.05"),
    ("suppressed", "§4.3", "the suppression of vibration can be achieved in the end",
     "vibration (> 1 Hz) RMS over the last second <= 10 % of its largest 1 s RMS, every joint"),
]


def evaluate(ds41, ref41, ds42, ds43, amplitude, period: float, control_dt: float) -> tuple[dict, dict]:
    """Every claim's Check for one model, and the numbers the explanations use.

    ``ds41``: the §4.1 result; ``ref41``: ``(label, t, joint angles)`` of the independent reference or
    None; ``ds42``: the §4.2 results (with friction, without friction, ideal joints); ``ds43``: the §4.3
    result of the paper's controller; ``amplitude``: the §4.2 drive amplitudes per joint;
    ``period``: of the §4.2 drive (s); ``control_dt``: the §4.3 control cycle (s)."""
    from flexspace.app.demo import friction_lag

    out = {}
    def bad(*dss):
        for d in dss:
            if d.attrs.get("status", "ok") != "ok":
                return Check("not checked", f"the run `{d.attrs.get('variant')}` {d.attrs.get('status')}: "
                             f"{d.attrs.get('message', '')}")
        return None

    if ref41 is not None:
        _, t_ref, th_ref = ref41
        t = ds41.time.values
        out["agree"] = agreement(ds41.joint_angle.values,
                                 np.array([np.interp(t, t_ref, th_ref[:, k]) for k in range(th_ref.shape[1])]).T)
        if bad(ds41) is not None:  # compared up to the failure; the whole run is not shown to agree
            c = out["agree"]
            out["agree"] = Check(PARTLY if c.verdict == YES else c.verdict,
                                 f"up to t = {t[-1]:.2f} s only ({bad(ds41).measured}); {c.measured}", c.values)
    else:
        out["agree"] = Check("not checked", "the cross-check was not run (--no-crosscheck)")
    f, n, i = ds42
    t = f.time.values
    out["lag"] = lags_behind(t, f.joint_angle.values, i.joint_angle.values)
    out["hysteresis"] = hysteresis(t, f.drive_torque.values, f.friction_torque.values, f.joint_angle.values, period)
    _, rel = friction_lag(f.joint_angle.values, n.joint_angle.values)
    out["more-drive"] = less_affected_with_more_drive(amplitude, rel)
    out["ratio"] = drive_dominates(f.drive_torque.values, f.friction_torque.values)
    out["deflection"] = deflection_size(f.deflection.values)
    out["burr"] = joint6_burr(t, f.deflection.values)
    if bad(f, n, i) is not None:
        out.update({k: bad(f, n, i) for k in ("lag", "hysteresis", "more-drive", "ratio", "deflection", "burr")})
    d = ds43
    t3 = d.time.values
    th, des = d.joint_angle.values, d.joint_angle_desired.values
    goal, start = des[-1], des[0]
    out["overshoot"] = no_overshoot(th, goal, start, d.base_attitude.values)
    out["deviates"] = joint6_deviates(th, des, goal, start)
    out["arrives"] = joint6_arrives(th, goal, start)
    out["friction-6"] = joint6_friction_near_control(d.drive_torque.values, d.friction_torque.values)
    out["intense"] = joint6_vibration_intense(t3, d.deflection.values)
    out["suppressed"] = vibration_suppressed_in_the_end(t3, d.deflection.values)
    if bad(d) is not None:
        out.update({k: bad(d) for k in ("overshoot", "deviates", "arrives", "friction-6", "intense", "suppressed")})
    # numbers behind the explanations
    tf6 = d.friction_torque.values[:, 5]
    lag_n = max(1, int(round(control_dt / float(np.mean(np.diff(t3))))))
    extra = {
        "hf_friction_42": high_frequency_fraction(t, f.friction_torque.values, BURR_CUT_HZ),
        "hf_friction_43": high_frequency_fraction(t3, d.friction_torque.values, VIBRATION_CUT_HZ),
        # eq. 106: the error is driven only by F_f(t) - F_f(t - dt_control); its size relative to the torque
        "eq106_residual_6": float(np.abs(tf6[lag_n:] - tf6[:-lag_n]).max() / max(np.abs(d.drive_torque.values[:, 5]).max(),
                                                                                  1e-300)),
        "max_err_43_deg": float(np.degrees(tracking_errors(th, des).max())),
        "max_defl_43_deg": np.degrees(np.abs(d.deflection.values).max(0)),
        "max_defl_42_deg": np.degrees(np.abs(f.deflection.values).max(0)),
        "stuck_6_42": float(np.mean(f.stick_state.values[:, 5] > 0)),
        "excursion_42": np.ptp(f.joint_angle.values, axis=0) / np.maximum(np.ptp(i.joint_angle.values, axis=0), 1e-300),
        "lag_rel_42": rel,
        "ratio_42": friction_drive_ratio(f.drive_torque.values, f.friction_torque.values),
    }
    return out, extra
