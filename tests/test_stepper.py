"""Stepper (simulation/stepper.py): a run advanced one control cycle at a time from Python equals
simulate() with the same held inputs; bad arguments are named; a failure says when."""

import numpy as np
import pytest

import flexspace
from flexspace import ModelError, NumericalError
from flexspace.simulation.stepper import Stepper

DT = 5e-4
HOLD = 4  # steps per control cycle


class HeldTorques:
    """A Python 'controller': drive torques that change every control cycle, held in between."""

    def __init__(self, robot):
        self.control_dt = HOLD * DT
        self.B = robot.joint_actuation()

    def u(self, k):
        return self.B @ (np.array([40.0, -30.0, 20.0, 1.0, 0.5, 0.1]) * np.cos(0.7 * k))

    def __call__(self, t, q, v):
        return self.u(int(round(t / self.control_dt)))


@pytest.mark.parametrize("friction", ["off", "implicit"])
def test_cycles_equal_one_simulate_call(friction):
    robot = flexspace.preset("paper")
    ctl = HeldTorques(robot)
    cycles = 25
    ref = flexspace.simulate(robot, cycles * HOLD * DT, inputs=ctl, dt=DT, sample_dt=HOLD * DT, friction=friction)
    s = Stepper(robot, DT, friction=friction)
    for k in range(cycles):
        q, v = s.step(ctl.u(k), HOLD * DT)
    assert s.t == pytest.approx(cycles * HOLD * DT)
    # the same operations in the same order (the samples too: a sample's evaluation is the next
    # friction loop's warm start), so the same bits
    assert np.array_equal(q, ref.q[-1]) and np.array_equal(v, ref.v[-1])
    assert np.array_equal(s.friction, ref.friction[-1])
    assert np.linalg.norm(v) > 1e-2  # it moved


def test_bad_arguments_and_failure():
    robot = flexspace.preset("paper")
    with pytest.raises(ModelError, match=r"dt: must be"):
        Stepper(robot, -1.0)
    with pytest.raises(ModelError, match=r"friction: must be one of"):
        Stepper(robot, DT, friction="none")
    s = Stepper(robot, DT)
    with pytest.raises(ModelError, match=r"duration: 0.0007 s must be a whole multiple of dt"):
        s.step(None, 7e-4)
    with pytest.raises(ModelError, match=r"u\[3\].*must be a finite number"):
        s.step(np.r_[0, 0, 0, np.nan, np.zeros(robot.nv - 4)])
    big = np.zeros(robot.nv)
    big[6] = 1e12  # a torque that blows the state up within a step
    with pytest.raises(NumericalError, match=r"t = "):
        s.step(big, 10 * DT)
    with pytest.raises(NumericalError, match="failed earlier"):
        s.step()
