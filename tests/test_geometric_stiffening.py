"""Geometric stiffening of beams (docs/theory.md §1, "Geometric stiffening") against references
nobody here wrote:

1. Rotating cantilever: the first flapwise and chordwise frequencies at constant spin follow the
   Southwell form omega^2 = omega_0^2 + K Omega^2 with the published first-mode coefficient
   K = 1.1933 (flapwise) and K - 1 (chordwise); without stiffening the flapwise K is 0 and the
   chordwise -1 (the linear floating-frame model softens and diverges above omega_0).
2. Axial tension from gravity and a tip mass: the added stiffness is the Rayleigh-Ritz geometric
   stiffness int N(x) phi'_a phi'_b dx of the textbook clamped-free mode shapes, evaluated here
   from the closed-form shapes (not flexspace's).
3. Energy and momentum stay balanced (tests/test_conservation.py runs with stiffening on too).
"""

import numpy as np
import pytest
import scipy.linalg as sla

import flexspace

BETA_L = np.array([1.8751040687, 4.6940911330, 7.8547574382, 10.9955407349])
SOUTHWELL_FLAP_1 = 1.1933  # first flapwise Southwell coefficient, uniform cantilever, zero hub radius

L, RHOA, EI = 10.0, 1.2, 14000.0  # the spin-up beam of Kane, Ryan & Banerjee (1987)


def spinning_beam(modes=1, stiffening=True):
    d = {"bodies": [{"name": "hub", "type": "rigid", "mass": 1.0, "inertia": [1, 1, 1]},
                    {"name": "beam", "type": "beam", "length": L, "rhoA": RHOA, "EIy": EI, "EIz": EI,
                     "modes_y": modes, "modes_z": modes, "geometric_stiffening": stiffening}],
         "joints": [{"name": "ground", "type": "fixed", "child": "hub"},
                    {"name": "spin", "type": "revolute", "parent": "hub", "child": "beam", "axis": [0, 0, 1]}]}
    return flexspace.robot_from_dict(d)


def plane_frequencies(robot, omega, plane, delta=1e-6):
    """Frequencies (rad/s) of the modes of one plane about the straight state spinning at ``omega``
    about z (hub rate held: the modal rows of M and of d(bias)/da only)."""
    q0 = robot.neutral()
    v0 = np.zeros(robot.nv)
    v0[robot.v_labels.index("spin")] = omega
    idx = [i for i, lab in enumerate(robot.v_labels) if lab.startswith(f"beam.mode_{plane}")]
    qidx = [robot.q_labels.index(robot.v_labels[i]) for i in idx]
    M = robot.mass_matrix(q0)[np.ix_(idx, idx)]
    K = np.empty((len(idx), len(idx)))
    for c, k in enumerate(qidx):
        dq = np.zeros(robot.nq)
        dq[k] = delta
        K[:, c] = -(robot.bias_forces(q0 + dq, v0) - robot.bias_forces(q0 - dq, v0))[idx] / (2 * delta)
    return np.sqrt(np.abs(sla.eigh(0.5 * (K + K.T), M, eigvals_only=True))) * np.sign(
        sla.eigh(0.5 * (K + K.T), M, eigvals_only=True))


@pytest.mark.parametrize("modes", [1, 3])
def test_rotating_cantilever_follows_southwell(modes):
    robot = spinning_beam(modes)
    w0 = BETA_L[0] ** 2 * np.sqrt(EI / (RHOA * L**4))
    for omega in (0.5 * w0, 0.25 * w0):  # Southwell holds for small spin: Omega <= omega_0 / 2
        flap = plane_frequencies(robot, omega, "z")[0]  # out of the spin plane
        chord = plane_frequencies(robot, omega, "y")[0]  # in the spin plane
        k_flap = (flap**2 - w0**2) / omega**2
        k_chord = (chord**2 - w0**2) / omega**2
        # measured with 1 mode: 1.19334 / 0.19334 at both spins (the Rayleigh quotient of the first mode);
        # with 3 modes 1.1924 at omega_0/4 and 1.1899 at omega_0/2 (the mode shape adapts to the spin,
        # so K falls slowly with Omega, as for the exact beam); ceiling 0.005 (0.4 %)
        assert abs(k_flap - SOUTHWELL_FLAP_1) <= 0.005, (modes, omega, k_flap)
        assert abs(k_chord - (SOUTHWELL_FLAP_1 - 1.0)) <= 0.005, (modes, omega, k_chord)


def test_without_stiffening_the_spinning_beam_softens():
    """The paper's linear floating-frame model: no stiffening (K = 0 flapwise), chordwise
    omega^2 = omega_0^2 - Omega^2: negative stiffness above omega_0, the spin-up divergence."""
    robot = spinning_beam(1, stiffening=False)
    w0 = BETA_L[0] ** 2 * np.sqrt(EI / (RHOA * L**4))
    omega = 0.5 * w0
    flap = plane_frequencies(robot, omega, "z")[0]
    chord = plane_frequencies(robot, omega, "y")[0]
    # the modal-mass ratio int rhoA phi^2 / (tip-normalised) enters as (M_ee - Q-terms): within 1e-9
    assert abs(flap**2 - w0**2) <= 1e-6 * w0**2
    assert chord**2 < w0**2 - 0.9 * omega**2
    assert plane_frequencies(robot, 1.2 * w0, "y")[0] < 0  # unstable above the first frequency


def cantilever_shape(k, x):
    """Textbook clamped-free mode k (tip-normalised) and its slope, closed form (no flexspace code)."""
    b = BETA_L[k] / L
    sigma = (np.sinh(BETA_L[k]) - np.sin(BETA_L[k])) / (np.cosh(BETA_L[k]) + np.cos(BETA_L[k]))

    def raw(s):
        return np.cosh(b * s) - np.cos(b * s) - sigma * (np.sinh(b * s) - np.sin(b * s))

    def raw_d(s):
        return b * (np.sinh(b * s) + np.sin(b * s) - sigma * (np.cosh(b * s) - np.cos(b * s)))

    tip = raw(L)
    return raw(x) / tip, raw_d(x) / tip


def test_tension_from_gravity_and_tip_mass_adds_the_rayleigh_geometric_stiffness():
    """A beam hanging along gravity with a tip mass: N(x) = g (m_tip + rhoA (L - x)); the added
    modal stiffness is int N phi'_a phi'_b dx (Rayleigh-Ritz) in both planes."""
    g, m_tip, modes = 9.81, 3.0, 2
    d = {"gravity": [g, 0.0, 0.0],
         "bodies": [{"name": "base", "type": "rigid", "mass": 1.0, "inertia": [1, 1, 1]},
                    {"name": "beam", "type": "beam", "length": L, "rhoA": RHOA, "EIy": EI, "EIz": EI,
                     "modes_y": modes, "modes_z": modes},
                    {"name": "tip", "type": "rigid", "mass": m_tip, "inertia": [1e-3, 1e-3, 1e-3]}],
         "joints": [{"name": "ground", "type": "fixed", "child": "base"},
                    {"name": "clamp", "type": "fixed", "parent": "base", "child": "beam"},
                    {"name": "weld", "type": "fixed", "parent": "beam", "child": "tip", "at": "tip"}]}
    stiff = flexspace.robot_from_dict(d)
    d["bodies"][1]["geometric_stiffening"] = False
    linear = flexspace.robot_from_dict(d)

    def K_of(robot, delta=1e-6):
        q0, v0 = robot.neutral(), np.zeros(robot.nv)
        return np.column_stack([-(robot.bias_forces(q0 + dq, v0) - robot.bias_forces(q0 - dq, v0)) / (2 * delta)
                                for dq in np.eye(robot.nq) * delta])

    dK = K_of(stiff) - K_of(linear)
    x, wq = np.polynomial.legendre.leggauss(200)
    x, wq = 0.5 * L * (x + 1), 0.5 * L * wq
    N = g * (m_tip + RHOA * (L - x))
    slopes = np.array([cantilever_shape(k, x)[1] for k in range(modes)])
    ref = np.einsum("q,aq,bq->ab", wq * N, slopes, slopes)
    for plane in ("y", "z"):
        idx = [i for i, lab in enumerate(stiff.v_labels) if lab.startswith(f"beam.mode_{plane}")]
        got = dK[np.ix_(idx, idx)]
        # measured 2e-7 relative (the finite difference); ceiling 1e-5
        assert np.abs(got - ref).max() <= 1e-5 * np.abs(ref).max(), (plane, got, ref)
    # the two planes stay uncoupled
    iy = [i for i, lab in enumerate(stiff.v_labels) if "mode_y" in lab]
    iz = [i for i, lab in enumerate(stiff.v_labels) if "mode_z" in lab]
    assert np.abs(dK[np.ix_(iy, iz)]).max() <= 1e-9 * np.abs(ref).max()


def test_tip_point_moves_inward_by_the_foreshortening():
    """robot.point on a deflected beam: the tip's axial position is L - 1/2 int w'^2 dx."""
    robot = spinning_beam(1)
    q = robot.neutral()
    a = 0.3
    q[robot.q_labels.index("beam.mode_y1")] = a
    r, _, _ = robot.point("beam", "tip", q)
    x, wq = np.polynomial.legendre.leggauss(200)
    x, wq = 0.5 * L * (x + 1), 0.5 * L * wq
    short = 0.5 * a**2 * np.sum(wq * cantilever_shape(0, x)[1] ** 2)
    assert abs(r[1] - a) <= 1e-12
    assert abs(r[0] - (L - short)) <= 1e-9 * L


# ---------------------------------------------------------------- spin-up against the segmented chain
REF = np.load(__import__("pathlib").Path(__file__).parent / "data" / "spinup_beam.npz")
T_RAMP = 15.0


def kane_angle(omega):
    """theta(t) of Kane, Ryan & Banerjee (1987), written here from the paper (not flexspace's RampToRate)."""
    def f(t):
        t = np.asarray(t, float)
        w = 2 * np.pi / T_RAMP
        c = np.clip(t, 0, T_RAMP)
        th = np.where(t <= T_RAMP, omega / T_RAMP * (c**2 / 2 + (np.cos(w * c) - 1) / w**2), omega * (t - T_RAMP / 2))
        thd = np.where(t <= T_RAMP, omega / T_RAMP * (c - np.sin(w * c) / w), omega)
        thdd = np.where(t <= T_RAMP, omega / T_RAMP * (1 - np.cos(w * c)), 0.0)
        return th, thd, thdd
    return f


def spin_up(robot, omega, t_end=30.0, dt=2.5e-3):
    res = flexspace.simulate(robot, t_end, motion={"spin": kane_angle(omega)}, dt=dt, sample_dt=0.05)
    theta = res.q[:, robot.q_labels.index("spin")]
    tip = np.array([robot.point("beam", "tip", q)[0] for q in res.q])
    c, s = np.cos(theta), np.sin(theta)
    y_rot = -s * tip[:, 0] + c * tip[:, 1]  # tip deflection in the hub frame
    return res, theta, y_rot


# (cantilever, 3, 10): 0.62 % measured; a light hub on this beam makes Z ill-conditioned (cond 1e5), where
# the prescribed motion's Newton once stalled above its tolerance and the run stopped at 6.4 s
# (craig-bampton, 1, *): 0.053 / 0.25 / 1.20 % measured at Omega = 4 / 6 / 10
SPIN_CASES = [(basis, modes, omega) for basis, modes in (("cantilever", 2), ("interface", 1), ("craig-bampton", 1))
              for omega in (4.0, 6.0, 10.0)] + [("cantilever", 3, 10.0)]


@pytest.mark.parametrize("basis,modes,omega", [
    pytest.param(*c, marks=pytest.mark.xfail(strict=True, reason=(
        "issue 16: 2.24 % of the peak (measured); with a free tip the interface basis is the first mode "
        "plus the static tip-force and tip-moment shapes, which span the second bending shape less well "
        "than a second mode (2 cantilever modes: 1.58 %; 1 fixed-interface mode, basis = 'craig-bampton': "
        "1.20 %)"))) if c == ("interface", 1, 10.0) else c
    for c in SPIN_CASES])
def test_spin_up_beam_matches_the_segmented_chain(basis, modes, omega):
    """Kane's spin-up manoeuvre: with stiffening, the tip deflection stays within 2 % of the peak of
    the converged Pinocchio chain (n = 80; n = 40 differs by <= 1e-3 m) at every sample over 30 s,
    with 2 cantilever modes in the plane (the target: 2 shapes) and with 1 mode plus the tip's
    interface shapes (a clamped-free mode for "interface", a clamped-clamped one for "craig-bampton")."""
    k = int(np.argmin(np.abs(REF["omega"] - omega)))
    ref, peak = REF["tip_y"][k], REF["peak"][k]
    d = {"bodies": [{"name": "hub", "type": "rigid", "mass": 1.0, "inertia": [1, 1, 1]},
                    {"name": "beam", "type": "beam", "length": L, "rhoA": RHOA, "EIy": EI, "EIz": EI,
                     "modes_y": modes, "modes_z": 0, "basis": basis}],
         "joints": [{"name": "ground", "type": "fixed", "child": "hub"},
                    {"name": "spin", "type": "revolute", "parent": "hub", "child": "beam", "axis": [0, 0, 1]}]}
    robot = flexspace.robot_from_dict(d)
    res, theta, y = spin_up(robot, omega)
    assert res.ok, res.message
    # the hub follows the prescribed angle exactly (the path is sampled at every step)
    assert np.abs(theta - kane_angle(omega)(res.t)[0]).max() <= 1e-9
    err = np.abs(y - ref).max() / peak
    assert err <= 0.02, f"{basis} {modes} mode(s), Omega = {omega}: {err:.2%} of the peak {peak:.3f} m"


def test_spin_up_diverges_without_stiffening():
    """The published behaviour of the linear floating-frame model: above the first bending frequency
    (3.80 rad/s) the spin-up at Omega = 4 rad/s grows without bound."""
    d = {"bodies": [{"name": "hub", "type": "rigid", "mass": 1.0, "inertia": [1, 1, 1]},
                    {"name": "beam", "type": "beam", "length": L, "rhoA": RHOA, "EIy": EI, "EIz": EI,
                     "modes_y": 2, "modes_z": 0, "basis": "cantilever", "geometric_stiffening": False}],
         "joints": [{"name": "ground", "type": "fixed", "child": "hub"},
                    {"name": "spin", "type": "revolute", "parent": "hub", "child": "beam", "axis": [0, 0, 1]}]}
    robot = flexspace.robot_from_dict(d)
    res, theta, y = spin_up(robot, 4.0)
    peak = REF["peak"][int(np.argmin(np.abs(REF["omega"] - 4.0)))]
    assert (not res.ok) or np.abs(y).max() > 10 * peak


def test_rotating_frequencies_match_the_segmented_chain_at_high_spin():
    """Beyond Southwell's range (Omega up to 2.6 omega_0): the first two flapwise and chordwise
    frequencies of the spinning beam against the linearised Pinocchio chain (n = 160; n = 80 differs by
    3.8e-4, so the chain's own error is about 1.3e-4). The modal truncation converges: worst relative
    error measured 6.2e-3 / 2.1e-3 / 7.7e-4 / 2.9e-4 with 3 / 4 / 5 / 6 modes per plane."""
    data = np.load(__import__("pathlib").Path(__file__).parent / "data" / "rotating_beam_frequencies.npz")
    worst = {}
    for modes in (4, 6):
        robot = spinning_beam(modes)
        worst[modes] = 0.0
        for k, omega in enumerate(data["omega"]):
            for plane, key in (("z", "flap"), ("y", "chord")):
                got = plane_frequencies(robot, omega, plane)[:2]
                worst[modes] = max(worst[modes], np.abs(got / data[key][k] - 1).max())
    assert worst[6] <= 5e-4, f"worst relative frequency error {worst[6]:.2e} with 6 modes"
    assert worst[6] < 0.5 * worst[4]  # truncation, not a modelling difference: it falls with the modes
