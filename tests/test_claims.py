"""The checks of the paper's §4 claims (app/claims.py) on synthetic signals whose answer is known,
and the report section on short runs."""

import numpy as np
import pytest

from flexspace.app import claims

T = np.arange(0.0, 10.0, 0.005)
W = 2 * np.pi  # 1 Hz


def six(*cols):
    return np.column_stack(cols)


def test_high_frequency_fraction_separates_a_burr():
    smooth = np.sin(W * T)
    burr = np.sin(W * T) + 0.3 * np.sin(2 * np.pi * 20 * T)
    drift = 0.5 * T  # a trend is not high frequency
    h = claims.high_frequency_fraction(T, six(smooth, burr, drift + smooth), 5.0)
    assert h[0] < 1e-3 and h[2] < 1e-3
    assert h[1] == pytest.approx(0.3 / np.sqrt(1 + 0.09), rel=0.01)
    x = six(*[smooth] * 5, burr)
    assert claims.joint6_burr(T, x).verdict == claims.YES
    assert claims.joint6_burr(T, six(*[burr] * 6)).verdict == claims.PARTLY  # big, but not more than the others
    assert claims.joint6_burr(T, six(*[smooth] * 6)).verdict == claims.NO


def test_delay_and_lag_behind():
    ideal = np.sin(W * T)
    late = 0.8 * np.sin(W * (T - 0.05))
    d = claims.delay(T, six(late, ideal), six(ideal, ideal))
    assert d[0] == pytest.approx(0.05, abs=0.006) and abs(d[1]) < 1e-12
    assert claims.lags_behind(T, six(*[late] * 6), six(*[ideal] * 6)).verdict == claims.YES
    early = np.sin(W * (T + 0.05))
    assert claims.lags_behind(T, six(*[late] * 3, *[early] * 3), six(*[ideal] * 6)).verdict == claims.PARTLY
    assert claims.lags_behind(T, six(*[ideal] * 6), six(*[ideal] * 6)).verdict == claims.NO


def test_hysteresis_index_is_coulomb_over_drive():
    """theta sliding back and forth against Coulomb friction F under a drive of amplitude A: F / A."""
    A, F = 2.0, 0.5
    drive = A * np.sin(W * T)
    theta = -np.cos(W * T)
    fric = F * np.sign(np.sin(W * T))  # opposes... either sign: the area is taken in absolute value
    h = claims.hysteresis_index(T, six(*[drive] * 6), six(*[fric] * 3, *[0 * fric] * 3), six(*[theta] * 6), 1.0)
    assert h[:3] == pytest.approx(F / A, rel=0.02) and np.all(h[3:] == 0)
    weak = six(*[0.01 * fric] * 3, *[fric] * 3)
    c = claims.hysteresis(T, six(*[drive] * 6), weak, six(*[theta] * 6), 1.0)
    assert c.verdict == claims.YES, c.measured
    c = claims.hysteresis(T, six(*[drive] * 6), six(*[fric] * 6), six(*[theta] * 6), 1.0)
    assert c.verdict == claims.PARTLY  # obvious in 4-6 but not more than in 1-3
    c = claims.hysteresis(T, six(*[drive] * 6), 0.01 * six(*[fric] * 6), six(*[theta] * 6), 1.0)
    assert c.verdict == claims.NO


def test_torque_ratio_ordering_and_deflection_size():
    drive = six(*[100 * np.sin(W * T)] * 3, *[np.sin(W * T)] * 3)
    fric = six(*[np.sign(np.sin(W * T))] * 3, *[0.5 * np.sign(np.sin(W * T))] * 3)
    assert claims.drive_dominates(drive, fric).verdict == claims.YES
    assert claims.drive_dominates(drive, 50 * fric).verdict == claims.PARTLY
    amp = [100, 100, 100, 1, 1, 0.1]
    assert claims.less_affected_with_more_drive(amp, [0.01, 0.02, 0.01, 0.1, 0.2, 0.5]).verdict == claims.YES
    assert claims.less_affected_with_more_drive(amp, [0.01, 0.3, 0.01, 0.1, 0.2, 0.5]).verdict == claims.PARTLY
    assert claims.less_affected_with_more_drive(amp, [0.5, 0.3, 0.4, 0.1, 0.2, 0.05]).verdict == claims.NO
    assert claims.deflection_size(np.radians([[4.0, -6.0]])).verdict == claims.YES
    assert claims.deflection_size(np.radians([[0.5, 0.1]])).verdict == claims.NO


def test_tracking_claims():
    t = np.linspace(0, 12, 1201)
    goal = np.radians([5, 5, 5, 5, 10, 10])
    s = np.clip(t / 10, 0, 1)
    des = np.outer(10 * s**3 - 15 * s**4 + 6 * s**5, goal)
    bump = np.radians(0.5) * np.exp(-((t - 5) / 0.5) ** 2)  # joint 6 falls 0.5 deg behind mid-way
    th = des.copy()
    th[:, 5] -= bump
    zero = np.zeros(6)
    c = claims.joint6_deviates(th, des, goal, zero)
    assert c.verdict == claims.YES, c.measured
    assert claims.joint6_deviates(des, des + 1e-9, goal, zero).verdict in (claims.PARTLY, claims.NO)
    assert claims.joint6_arrives(th, goal, zero).verdict == claims.YES
    late = th.copy()
    late[-1, 5] -= np.radians(1.0)
    assert claims.joint6_arrives(late, goal, zero).verdict == claims.NO
    base = np.zeros((t.size, 3))
    assert claims.no_overshoot(th, goal, zero, base).verdict == claims.YES
    over = th.copy()
    over[:, 0] += np.radians(1.0) * np.exp(-((t - 10.5) / 0.3) ** 2)
    assert claims.no_overshoot(over, goal, zero, base).verdict == claims.PARTLY
    drive = six(*[np.ones_like(t)] * 6)
    fric = six(*[0.01 * np.ones_like(t)] * 5, 0.8 * np.ones_like(t))
    assert claims.joint6_friction_near_control(drive, fric).verdict == claims.YES
    assert claims.joint6_friction_near_control(drive, 0.01 * drive).verdict == claims.NO


def test_vibration_claims():
    t = np.linspace(0, 12, 1201)
    slow = 0.01 * np.sin(2 * np.pi * 0.05 * t)
    ring = 0.01 * np.sin(2 * np.pi * 8 * t) * np.exp(-t / 1.5)
    x = six(*[slow] * 5, slow + ring)
    assert claims.joint6_vibration_intense(t, x).verdict == claims.YES
    assert claims.joint6_vibration_intense(t, six(*[slow] * 6)).verdict == claims.NO
    assert claims.vibration_suppressed_in_the_end(t, x).verdict == claims.YES
    lasting = 0.01 * np.sin(2 * np.pi * 8 * t)
    assert claims.vibration_suppressed_in_the_end(t, six(*[slow] * 5, lasting)).verdict == claims.PARTLY


def test_agreement():
    ref = np.column_stack([np.linspace(0, 1, 50)] * 6)
    assert claims.agreement(ref + 0.01, ref).verdict == claims.YES
    off = ref.copy()
    off[:, 5] *= 1.2
    assert claims.agreement(off, ref).verdict == claims.PARTLY
