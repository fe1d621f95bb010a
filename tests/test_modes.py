"""System modes (analysis/modes.py) against references nobody here wrote: Euler-Bernoulli beam
frequencies (clamped-free and free-free), and the paper robot built as a chain of rigid segments with
hinge springs in Pinocchio (app/crosscheck.py), whose frequencies converge as 1/n^2 in the segment
count n: Richardson's extrapolation of n = 24 and 48 agrees with that of 48 and 96 to 1e-5 relative
in the first ten modes (measured; 96 segments take too long for the suite)."""

import copy
import subprocess
import sys
import tomllib

import numpy as np
import pytest
from scipy import linalg

import flexspace
from flexspace.analysis.convergence import with_modes
from flexspace.analysis.modes import mode_sweep, pose, stiffness_damping, system_modes
from flexspace.model import preset_path
from flexspace.robot import robot_from_dict

L, RHOA, EI = 2.0, 8.0, 8000.0
W0 = np.sqrt(EI / (RHOA * L**4))
CLAMPED_FREE = np.array([1.87510407, 4.69409113, 7.85475744, 10.99554073]) ** 2  # (beta_n L)^2
FREE_FREE = np.array([4.73004074, 7.85320462, 10.99560784]) ** 2


def beam(free: bool, n: int, basis: str, zeta: float = 0.0):
    body = dict(name="beam", type="beam", length=L, rhoA=RHOA, EIy=9 * EI, EIz=EI, modes_y=n, modes_z=n,
                basis=basis, damping_ratio=zeta)
    joint = dict(name="root", type="free", child="beam") if free else \
        dict(name="root", type="fixed", child="beam", at=[0.0, 0.0, 0.0])
    return robot_from_dict(dict(name="beam", bodies=[body], joints=[joint]))


def in_plane_y(sm):
    """Frequencies of the flexible modes that bend in x-y (deflection along y, bending stiffness EIz;
    the x-z plane, EIy = 9 EIz, is 3 x stiffer in frequency)."""
    y = [i for i, lab in enumerate(sm.labels) if "_y" in lab]
    z = [i for i, lab in enumerate(sm.labels) if "_z" in lab]
    ks = [k for k in sm.flexible if np.abs(sm.shapes[y, k]).max() > np.abs(sm.shapes[z, k]).max()]
    return sm.omega[ks]


@pytest.mark.parametrize("basis", ["cantilever", "interface"])
def test_clamped_beam_is_euler_bernoulli(basis):
    sm = system_modes(beam(False, 4, basis, zeta=0.02))
    assert not sm.rigid.any()
    wy = np.sort(in_plane_y(sm))[:4]
    np.testing.assert_allclose(wy / W0, CLAMPED_FREE, rtol=1e-7)
    w = np.sort(sm.omega[sm.flexible])  # both planes: the x-z frequencies are 3 x those of x-y
    np.testing.assert_allclose(w[:4], np.sort(np.concatenate([wy, 3 * wy]))[:4], rtol=1e-7)
    # modal damping: every mode of a uniformly damped beam keeps the ratio it was given
    np.testing.assert_allclose(sm.damping_ratio[sm.flexible], 0.02, rtol=1e-6)


def test_free_free_limit():
    """A free-floating beam: exactly six rigid-body modes, then the free-free Euler-Bernoulli
    frequencies (Ritz from above with the clamped shapes and the rigid motions of the frame)."""
    sm = system_modes(beam(True, 8, "interface"))
    assert sm.rigid.sum() == 6
    w = np.sort(in_plane_y(sm))[:3] / W0
    assert np.all(w >= FREE_FREE * (1 - 1e-9))
    np.testing.assert_allclose(w, FREE_FREE, rtol=5e-4)  # measured 1.7e-5, 1.0e-4, 2.9e-4
    assert any("nearly singular" in n for n in sm.notes)  # a beam line has no inertia about its axis


def _paper(n: int, basis: str):
    data = with_modes(tomllib.loads(preset_path("paper").read_text()), n)
    for b in data["bodies"]:
        if b.get("type") == "beam":
            b["basis"] = basis
    return robot_from_dict(data, f"paper ({n} {basis} modes per plane)")


def _chain_frequencies(robot, q, n_segments):
    from flexspace.app.crosscheck import build_reference

    ref = build_reference(robot, n_segments)
    K, M = ref.stiffness_mass(ref.to_pin(q)[0])
    pin_v = dict(zip(ref.rev[:, 1].tolist(), ref.rev[:, 3].tolist()))
    held = {pin_v[j.motor_v] for j in robot.joints}
    keep = [k for k in range(M.shape[0]) if k not in held]
    w2 = np.sort(linalg.eigh(K[np.ix_(keep, keep)], M[np.ix_(keep, keep)], eigvals_only=True))
    return np.sqrt(w2[6:]) / (2 * np.pi)  # the free base's six rigid-body modes first


def test_paper_robot_against_segmented_chain():
    """At a bent pose, drives locked: the first ten flexible frequencies of the paper robot with 3
    normal modes per plane (interface and Craig-Bampton bases) against the converged segmented chain:
    within 1e-4 (measured 6.9e-6 and 2.8e-5). The paper's own basis (1 cantilever mode) is off by up to
    20 % in link 2's mode."""
    pytest.importorskip("pinocchio")
    angles = {"joint2": np.radians(40.0), "joint3": np.radians(-60.0), "joint5": np.radians(30.0)}
    f24, f48 = (_chain_frequencies(_paper(1, "cantilever"), pose(_paper(1, "cantilever"), angles), n)[:10]
                for n in (24, 48))
    converged = (4 * f48 - f24) / 3
    for basis in ("interface", "craig-bampton"):
        r3 = _paper(3, basis)
        sm = system_modes(r3, pose(r3, angles))
        assert sm.rigid.sum() == 6
        np.testing.assert_allclose(sm.frequency_hz[sm.flexible][:10], converged, rtol=1e-4, err_msg=basis)
    paper = system_modes(_paper(1, "cantilever"), pose(_paper(1, "cantilever"), angles))
    err = np.abs(paper.frequency_hz[paper.flexible][:10] / converged - 1)
    assert err.max() > 0.05  # the paper's one cantilever mode per plane: the 1/N convergence of issue 16


def test_stiffness_is_exact_and_damping_is_what_the_file_says():
    r = flexspace.preset("paper")
    q = pose(r, {"joint2": 0.7, "joint4": -0.4})
    K, C, exact = stiffness_damping(r, q)
    assert exact
    np.testing.assert_allclose(K, K.T, atol=1e-9 * np.abs(K).max())
    for j in r.joints:  # the joint springs and dampers sit on the deflection coordinates, nowhere else
        d = j.deflection_v
        assert K[d, d] == pytest.approx(j.stiffness, rel=1e-12)
        assert C[d, d] == pytest.approx(j.damping, rel=1e-12)
        assert np.count_nonzero(np.abs(K[d]) > 1e-9 * np.abs(K).max()) == 1
    # the base coordinates carry no stiffness (free-floating, no gravity) and the step does not matter
    assert np.abs(K[:6]).max() == 0 and np.abs(K[:, :6]).max() < 1e-9 * np.abs(K).max()


def test_free_drives_add_a_zero_mode_per_joint():
    r = flexspace.preset("paper")
    sm = system_modes(r, joints="free")
    assert sm.rigid.sum() == 6 + len(r.joints) and not sm.notes
    locked = system_modes(r)
    assert locked.rigid.sum() == 6 and len(locked.held) == len(r.joints)
    # holding m = 6 drives is m constraints: Cauchy's interlacing, w_k(free) <= w_k(locked) <= w_(k+m)(free)
    wl, wf = np.sort(locked.omega), np.sort(sm.omega)
    m = len(r.joints)
    assert wl.size == wf.size - m
    assert np.all(wl >= wf[:wl.size] * (1 - 1e-9)) and np.all(wl <= wf[m:] * (1 + 1e-9))


def test_gravity_is_noted():
    data = tomllib.loads(preset_path("paper").read_text())
    data["gravity"] = [0.0, 0.0, -9.81]
    sm = system_modes(robot_from_dict(data))
    assert any("gravity" in n for n in sm.notes)


def test_sweep_and_bad_arguments():
    r = flexspace.preset("paper")
    ms = mode_sweep(r, "joint2", np.radians([-30.0, 0.0, 30.0]), count=4)
    assert ms.frequency_hz.shape == (3, 4) and np.all(np.diff(ms.frequency_hz, axis=1) >= 0)
    np.testing.assert_allclose(ms.frequency_hz[1], system_modes(r).frequency_hz[6:10], rtol=1e-12)
    with pytest.raises(flexspace.ModelError, match="unknown joint 'nope'"):
        mode_sweep(r, "nope", [0.0])
    with pytest.raises(flexspace.ModelError, match="finite"):
        mode_sweep(r, "joint2", [np.nan])
    with pytest.raises(flexspace.ModelError, match="joints must be"):
        system_modes(r, joints="clamped")


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "flexspace.app.cli", *args], capture_output=True, text=True)


def test_cli_modes(tmp_path):
    p = _cli("modes", "paper", "--at", "joint3=-45", "--sweep", "joint2=-30:30:30", "--count", "4",
             "-o", str(tmp_path))
    assert p.returncode == 0, p.stderr
    for name in ("modes.md", "modes.csv", "modes-joint2.csv", "modes-joint2.png"):
        assert (tmp_path / name).stat().st_size > 0
    rows = (tmp_path / "modes-joint2.csv").read_text().splitlines()
    assert len(rows) == 4 and rows[0].startswith("joint2_deg,f1_hz")
    for bad, msg in ((["--sweep", "joint2=0:10"], "JOINT=START:STOP:STEP"), (["--at", "joint2=abc"], "--at"),
                     (["--at", "nope=3"], "unknown joint 'nope'")):
        p = _cli("modes", "paper", *bad, "-o", str(tmp_path / "x"))
        assert p.returncode == 2 and msg in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr


def test_demo_report_section(tmp_path):
    """The demo's "System modes" section (app/demo.py): both models' first eight flexible modes, and
    the sweep's figure and CSV written."""
    from flexspace.app.demo import _Report, _modes_section
    from flexspace.io import scenario

    sc = scenario.load_scenario("paper-4.1-verification")
    paper, converged = (scenario.prepare(sc, v)[0] for v in sc.spec.variants)
    rep = _Report()
    files = _modes_section(rep, tmp_path, lambda *a: None, paper, converged)
    assert {f.name for f in files} == {"modes-joint2.png", "modes-joint2.pdf", "modes-joint2.csv"}
    rows = [line for line in rep.lines if line.startswith("| ") and line[2].isdigit()]
    assert len(rows) == 8
    csv = (tmp_path / "modes-joint2.csv").read_text().splitlines()
    assert len(csv) == 1 + 13 and csv[0].startswith("joint2_deg,f1_hz")
