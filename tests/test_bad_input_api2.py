"""Issue 17, the Python API object by object: Robot's methods, Stepper, controllers, trajectories,
inputs and result files from Python. Every bad argument is a one-line ModelError naming it and the rule;
nothing is ignored, aliased or computed meaningless without a word."""

import numpy as np
import pytest

import flexspace
from flexspace import Stepper, SineInput, control as ct, trajectory as tj
from flexspace.errors import ModelError
from flexspace.simulation import inputs as inp


@pytest.fixture(scope="module")
def robot():
    return flexspace.preset("paper")


@pytest.fixture(scope="module")
def state(robot):
    rng = np.random.default_rng(0)
    q = robot.neutral()
    q[7:] = rng.normal(0, 0.1, robot.nq - 7)
    return q, rng.normal(0, 0.1, robot.nv), rng.normal(0, 10, robot.nv)


def _traj(robot):
    n = len(robot.joints)
    return tj.Quintic(np.zeros(n), np.radians(np.full(n, 5.0)), 1.0)


NF = 6  # friction joints of the paper robot
NJ = 6

CASES = [
    # Robot.friction_dynamics: arguments its mode does not read, text in arrays
    ("frd previous_loads implicit", lambda r, s: r.friction_dynamics(*s, previous_loads=np.zeros((NF, 6))),
     "previous_loads: the lagged loads are read only with mode='lagged', not with mode='implicit'"),
    ("frd initial_torque off", lambda r, s: r.friction_dynamics(*s, mode="off", initial_torque=np.zeros(NF)),
     "initial_torque: the loop's start is read only with friction on, not with mode='off'"),
    ("frd bristle no LuGre", lambda r, s: r.friction_dynamics(*s, bristle=np.zeros(NF)),
     "bristle: no friction joint of this robot has the LuGre law"),
    ("frd initial_torque text", lambda r, s: r.friction_dynamics(*s, initial_torque=["1"] * NF),
     "initial_torque (one friction torque per friction joint): expected 6 real numbers, got text"),
    ("frd initial_torque bad text", lambda r, s: r.friction_dynamics(*s, initial_torque=["a"] * NF),
     "initial_torque (one friction torque per friction joint): expected 6 real numbers, got text"),
    ("frd initial_torque bool", lambda r, s: r.friction_dynamics(*s, initial_torque=[True] * NF),
     "expected 6 real numbers, got booleans"),
    ("frd initial_torque complex", lambda r, s: r.friction_dynamics(*s, initial_torque=[1j] * NF),
     "got complex numbers"),
    ("frd previous_loads text", lambda r, s: r.friction_dynamics(*s, mode="lagged", previous_loads=[["a"] * 6] * NF),
     "previous_loads: expected 6 x 6 real numbers, got text"),
    ("frd maxit huge", lambda r, s: r.friction_dynamics(*s, maxit=2**70),
     "maxit: 1180591620717411303424 is more than the 1e+09 iterations a loop may take"),
    ("batch maxit huge", lambda r, s: r.forward_dynamics_batch(s[0][None], s[1][None], friction="implicit",
                                                               maxit=2**70), "maxit: 1180591620717411303424 is more"),
    ("frd out array one line", lambda r, s: r.friction_dynamics(*s, out=np.zeros(r.nv)),
     "out: must be a FrictionSolution of this robot (Robot.friction_solution()), not ndarray array([0., 0."),
    # magnitudes
    ("joint_angles 1e16", lambda r, s: r.joint_angles(np.r_[s[0][:-1], 1e16]),
     "joint_angles: q[22] (joint6.deflection) is 1e+16, beyond 1e+15 in magnitude"),
    ("body_poses_batch 1e16", lambda r, s: r.body_poses_batch(np.r_[1e16, s[0][1:]][None]),
     "q[0][0] ('base.x'): 1e+16 is beyond 1e+15"),
    ("prescribed 1e300", lambda r, s: r.prescribed_dynamics(*s, {"joint1.motor": 1e300}),
     "prescribed_dynamics: accelerations['joint1.motor'] must be a finite number within 1e+15"),
    ("prescribed nan names key", lambda r, s: r.prescribed_dynamics(*s, {"joint1.motor": np.nan}),
     "accelerations['joint1.motor'] must be a finite number"),
    ("prescribed friction list", lambda r, s: r.prescribed_dynamics(*s, {}, friction=["off"]),
     "prescribed_dynamics: friction must be 'off' or 'implicit', not ['off']"),
    # Stepper
    ("stepper friction_maxit None", lambda r, s: Stepper(r, 1e-3, friction_maxit=None),
     "friction_maxit: must be an integer >= 1, not None"),
    ("stepper friction_maxit nan", lambda r, s: Stepper(r, 1e-3, friction_maxit=np.nan),
     "friction_maxit: must be an integer >= 1, not nan"),
    ("stepper friction_maxit huge", lambda r, s: Stepper(r, 1e-3, friction_maxit=2**70),
     "friction_maxit: 1180591620717411303424 is more than the 1e+09"),
    ("stepper dt array one line", lambda r, s: Stepper(r, r.neutral()),
     "dt: must be a number, got ndarray array([0., 0., 0., 1.,"),
    ("stepper set dt", lambda r, s: setattr(Stepper(r, 1e-3), "dt", 0.5), "Stepper.dt: cannot be set"),
    ("stepper set robot", lambda r, s: setattr(Stepper(r, 1e-3), "robot", r), "Stepper.robot: cannot be set"),
    ("stepper set q", lambda r, s: setattr(Stepper(r, 1e-3), "q", r.neutral()),
     "Stepper.q: cannot be set (the state advances only by step())"),
    # controllers
    ("control_dt array", lambda r, s: ct.PaperComputedTorque(r, _traj(r), control_dt=np.array([0.05, 0.05])),
     "control_dt: must be one number, got shape (2,)"),
    ("friction_compensation text", lambda r, s: ct.PaperComputedTorque(r, _traj(r), friction_compensation="no"),
     "friction_compensation: must be True or False, not 'no'"),
    ("gains not a dict", lambda r, s: ct.PaperComputedTorque(r, _traj(r), gains=[("motor", (1, 1))]),
     "gains: must be a dict {group: (kp, kd)}"),
    ("gains text", lambda r, s: ct.PaperComputedTorque(r, _traj(r), gains={"motor": ("1", "1")}),
     "gains.motor: must be real numbers, got text"),
    ("controlled None", lambda r, s: ct.PaperComputedTorque(r, _traj(r), controlled=None),
     "controlled: must be a group name or a list of them"),
    ("controlled nested", lambda r, s: ct.PaperComputedTorque(r, _traj(r), controlled=[["base"]]),
     "controlled: unknown group ['base']"),
    ("robot None", lambda r, s: ct.PaperComputedTorque(None, _traj(r)), "robot: expected a flexspace Robot"),
    ("kp and kp_per_inertia", lambda r, s: ct.RealisableComputedTorque(r, _traj(r), kp=10.0, kp_per_inertia=5.0),
     "kp_per_inertia: give kp (N m/rad per joint) or kp_per_inertia (times each rotor's inertia), not both"),
    ("wheel gains negative", lambda r, s: ct.RealisableComputedTorque(r, _traj(r), reaction_wheel=True,
                                                                      wheel_gains=(-1, -1)),
     "wheel_gains: must be finite and >= 0"),
    ("wheel gains text", lambda r, s: ct.RealisableComputedTorque(r, _traj(r), reaction_wheel=True, wheel_gains="ab"),
     "wheel_gains: must be a number, got 'ab'"),
    ("wheel gains three", lambda r, s: ct.RealisableComputedTorque(r, _traj(r), reaction_wheel=True,
                                                                   wheel_gains=(1, 2, 3)),
     "wheel_gains: must be (kp, kd) of the wheel's attitude PD"),
    ("wheel limit nan", lambda r, s: ct.RealisableComputedTorque(r, _traj(r), reaction_wheel=True, wheel_limit=np.nan),
     "wheel_limit: must be finite and > 0"),
    ("wheel gains without wheel", lambda r, s: ct.RealisableComputedTorque(r, _traj(r), wheel_gains=(1, 2)),
     "wheel_gains: read only with reaction_wheel=True"),
    ("reaction_wheel text", lambda r, s: ct.RealisableComputedTorque(r, _traj(r), reaction_wheel="yes"),
     "reaction_wheel: must be True or False, not 'yes'"),
    ("RCT kp 2-D", lambda r, s: ct.RealisableComputedTorque(r, _traj(r), kp=np.ones((1, NJ))),
     "kp: must have at most 1 dimension(s), got shape (1, 6)"),
    ("JointPD kp 2-D", lambda r, s: ct.JointPD(r, _traj(r), kp=np.ones((1, NJ))),
     "kp: must have at most 1 dimension(s), got shape (1, 6)"),
    ("controller call bad q", lambda r, s: ct.JointPD(r, _traj(r))(0.0, s[0][:5], s[1]),
     "q: must have shape (23,), got (5,)"),
    ("tracking_metrics trajectory", lambda r, s: ct.tracking_metrics(
        r, flexspace.simulate(r, 0.002, dt=1e-3), tj.Quintic([0], [1], 1.0)),
     "trajectory: must be a joint trajectory of 6 coordinates (one per joint)"),
    ("tracking_metrics settle_band", lambda r, s: ct.tracking_metrics(
        r, flexspace.simulate(r, 0.002, dt=1e-3), _traj(r), settle_band=np.nan), "settle_band: must be finite and > 0"),
    ("tracking_metrics result", lambda r, s: ct.tracking_metrics(r, None, _traj(r)),
     "result: must be a SimulationResult of this robot"),
    # trajectories
    ("Quintic 2-D", lambda r, s: tj.Quintic(np.zeros((2, 3)), np.ones((2, 3)), 1.0),
     "trajectory.q0: must be one value per coordinate (a flat list of at least one), got shape (2, 3)"),
    ("Quintic empty", lambda r, s: tj.Quintic([], [], 1.0), "trajectory.q0: must be one value per coordinate"),
    ("Quintic 1e300", lambda r, s: tj.Quintic(np.full(2, 1e300), np.zeros(2), 1.0),
     "trajectory.q0: must be finite numbers within 1e+15"),
    ("Quintic t_e tiny", lambda r, s: tj.Quintic([0.0], [1.0], 1e-300),
     "trajectory.t_e: must be a finite time in [1e-09, 1e+12] s, got 1e-300"),
    ("Quintic t_e huge", lambda r, s: tj.Quintic([0.0], [1.0], 1e300), "trajectory.t_e: must be a finite time in"),
    ("trajectory at nan", lambda r, s: _traj(r)(np.nan), "t: the times of a trajectory must be finite (s), got nan"),
    ("trajectory at text", lambda r, s: _traj(r)("0.5"), "t: the times of a trajectory must be real numbers (s), got text"),
    ("trajectory at None", lambda r, s: _traj(r)(None), "t: the times of a trajectory must be real numbers"),
    ("trajectory at complex", lambda r, s: _traj(r)(0.5 + 1j), "got complex numbers"),
    ("RampToRate at nan", lambda r, s: tj.RampToRate([1.0], 1.0)(np.nan), "t: the times of a trajectory must be finite"),
    ("RampToRate 2-D", lambda r, s: tj.RampToRate(np.ones((2, 3)), 1.0), "RampToRate.rate: must be one value per"),
    ("RampToRate empty", lambda r, s: tj.RampToRate([], 1.0), "RampToRate.rate: must be one value per coordinate"),
    ("make kind list", lambda r, s: tj.make(["quintic"], [0.0], [1.0], 1.0), "unknown trajectory '['quintic']'"),
    ("make blend on quintic", lambda r, s: tj.make("quintic", [0.0], [1.0], 1.0, blend=0.3),
     "make: 'blend' is not an option of a quintic trajectory (blend is the trapezoidal profile's)"),
    ("Waypoints kind list", lambda r, s: tj.Waypoints(np.zeros((2, 3)), [0, 1], kind=["quintic"]),
     "Waypoints.kind: unknown profile ['quintic']"),
    ("Waypoints 3-D", lambda r, s: tj.Waypoints(np.zeros((2, 2, 3)), [0, 1]),
     "Waypoints.points: must be k x n (one row per waypoint, one column per coordinate), got shape (2, 2, 3)"),
    ("Waypoints at nan", lambda r, s: tj.Waypoints(np.zeros((2, 3)), [0, 1])(np.nan), "t: the times of a trajectory"),
    # inputs
    ("SineInput amplitude only", lambda r, s: flexspace.simulate(r, 0.002, dt=1e-3,
                                                                inputs=SineInput(np.zeros(r.nv), np.ones(r.nv))),
     "inputs.amplitude[0] ('base.vx'): an amplitude with omega = 0 and phase = 0 gives no force"),
    ("SineInput u0 None", lambda r, s: flexspace.simulate(r, 0.002, dt=1e-3, inputs=SineInput(None)),
     "inputs.u0: a SineInput needs its constant part u0"),
    ("table 1e300", lambda r, s: flexspace.simulate(r, 0.002, dt=1e-3,
                                                    inputs=inp.table([0, 1], np.full((2, r.nv), 1e300))),
     "table: values: 1e+300 (row 0, t = 0 s, channel 0) is beyond 1e+15 in magnitude"),  # (refused by table itself)
    # results
    ("channel unknown", lambda r, s: flexspace.simulate(r, 0.002, dt=1e-3).channel("nope"),
     "channel: unknown coordinate 'nope' (q labels: base.x"),
    ("load_result int", lambda r, s: flexspace.load_result(123), "load_result: path must be a file path (str or Path), got int"),
    ("load_result None", lambda r, s: flexspace.load_result(None), "load_result: path must be a file path"),
    ("load_result bytes", lambda r, s: flexspace.load_result(b"x.nc"), "load_result: path must be a file path (str or Path), got bytes"),
    ("load_result result", lambda r, s: flexspace.load_result(flexspace.simulate(r, 0.002, dt=1e-3)),
     "got SimulationResult"),
    ("save a SimulationResult", lambda r, s: __import__("flexspace.io.results", fromlist=["save"]).save(
        flexspace.simulate(r, 0.002, dt=1e-3), "/tmp/x.nc"), "save: expects an xarray Dataset of a run, got SimulationResult"),
    ("to_csv a SimulationResult", lambda r, s: __import__("flexspace.io.results", fromlist=["to_csv"]).to_csv(
        flexspace.simulate(r, 0.002, dt=1e-3), "/tmp/x.csv"), "to_csv: expects an xarray Dataset of a run"),
]


@pytest.mark.parametrize("name, call, fragment", CASES, ids=[c[0] for c in CASES])
def test_bad_api_argument_is_named(robot, state, name, call, fragment):
    with pytest.raises(ModelError) as err:
        call(robot, state)
    msg = str(err.value)
    assert fragment in msg
    assert "\n" not in msg.strip()


def test_out_sharing_memory_with_an_argument_is_refused(robot, state):
    """friction_dynamics writes out.vdot while it reads v and u: passing a view of it gave a wrong result."""
    q, v, u = state
    sol = robot.friction_solution()
    sol.vdot[:] = v
    with pytest.raises(ModelError, match=r"v: shares memory with out.vdot"):
        robot.friction_dynamics(q, sol.vdot, u, out=sol)
    sol.vdot[:] = u
    with pytest.raises(ModelError, match=r"u: shares memory with out.vdot"):
        robot.friction_dynamics(q, v, sol.vdot[:], out=sol)
    # a separate solution still gives the same answer as a fresh call
    ref = robot.friction_dynamics(q, v, u).vdot
    assert np.array_equal(robot.friction_dynamics(q, v, u, out=robot.friction_solution()).vdot, ref)


def test_stepper_duration_float32_is_its_decimal(robot):
    s = Stepper(robot, 1e-3)
    s.step(None, np.float32(0.002))
    assert s.stats["steps"] == 2


def test_controller_gains_are_copied(robot):
    k = np.full(NJ, 200.0)
    c = ct.JointPD(robot, _traj(robot), kp=k)
    k[:] = -1.0
    assert np.all(c.kp_j == 200.0)


def test_controller_called_from_the_start_again_forgets_the_last_episode(robot):
    """A controller driven from Python in a loop of episodes: a call before the last one's time is a new run,
    so the base pose it holds and its log are the new run's (they were the first run's)."""
    tr = _traj(robot)
    q0, v0 = robot.neutral(), np.zeros(robot.nv)
    q1 = q0.copy()
    q1[0] = 1.0
    c = ct.PaperComputedTorque(robot, tr)
    c(0.0, q0, v0)
    c(0.1, q0, v0)
    u_again = c(0.0, q1, v0)
    u_fresh = ct.PaperComputedTorque(robot, tr)(0.0, q1, v0)
    assert np.array_equal(u_again, u_fresh)
    assert len(c.log) == 1


def test_driver_friction_of_python_controllers_unchanged(robot):
    """The Python-sampled controller path still gets the implicit friction (previous_loads now only when lagged)."""
    tr = _traj(robot)

    class Sub(ct.RealisableComputedTorque):  # a changed __call__: sampled from Python
        def __call__(self, t, q, v, friction_force=None):
            return super().__call__(t, q, v, friction_force)

    res = flexspace.simulate(robot, 0.01, inputs=Sub(robot, tr, control_dt=1e-3), dt=1e-3)
    assert res.ok and np.all(np.isfinite(res.u))


@pytest.mark.parametrize("make, message", [
    (lambda: inputs_table(["0", "1"], [[1.0, 2.0], [3.0, 4.0]]), "table: t: expected times in s, real numbers, got text"),
    (lambda: inputs_table([0.0, 1.0], [["1", "2"], ["3", "4"]]), "table: values: expected real numbers, one row per time, got text"),
    (lambda: inputs_table([0.0, 1.0], [[True, False], [False, True]]), "table: values: expected real numbers, one row per time, got booleans"),
    (lambda: inputs_table([0.0, 1.0], [[1j, 0.0], [0.0, 1.0]]), "table: values: expected real numbers, one row per time, got complex"),
    (lambda: flexspace.SineInput(np.zeros(3), np.ones(2), 1.0)(0.0),
     "SineInput.amplitude: expected one number or 3 real numbers (one per entry of v), got shape (2,)"),
    (lambda: flexspace.SineInput(np.zeros(3), ["a", "b", "c"]).arrays(3), "SineInput.amplitude: expected one number or 3 real numbers, got text"),
    (lambda: flexspace.SineInput(np.zeros(3), omega=[1.0, 2.0]).arrays(3), "SineInput.omega: expected one number or 3 real numbers"),
])
def test_input_tables_and_sines_refuse_non_numbers_and_wrong_lengths(make, message):
    with pytest.raises(flexspace.ModelError) as err:
        make()
    assert str(err.value).startswith(message), str(err.value)


def inputs_table(t, values):
    from flexspace.simulation.inputs import table

    return table(t, values)


def test_a_batch_too_large_for_memory_is_named_not_a_memory_error():
    r = flexspace.preset("paper")
    rows = 10**13  # a broadcast view costs nothing; made contiguous it exceeds any address space
    with pytest.raises(flexspace.ModelError, match=r"q: 10,000,000,000,000 rows of 23 numbers \(.* GB as float64"):
        r.forward_dynamics_batch(np.broadcast_to(r.neutral(), (rows, r.nq)), np.broadcast_to(np.zeros(r.nv), (rows, r.nv)))
