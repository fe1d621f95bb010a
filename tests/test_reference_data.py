"""Self-consistency of the reference data in tests/data (written by
scripts/make_reference_data.py; see tests/data/README.md). Only the files themselves:
keys, shapes, finite values, and the convergence numbers stored with them below their
bounds. No flexspace comparison here."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).parent / "data"


def load(name):
    path = DATA / name
    if not path.exists():
        pytest.skip(f"{name} not generated (python scripts/make_reference_data.py)")
    assert path.stat().st_size < 1_000_000
    with np.load(path) as d:
        return {k: d[k] for k in d.files}


def finite(d):
    for k, v in d.items():
        if v.dtype.kind == "f":
            assert np.all(np.isfinite(v)), k


def test_spinup_beam():
    d = load("spinup_beam.npz")
    finite(d)
    t, om = d["t"], d["omega"]
    assert t[0] == 0.0 and np.isclose(t[-1], 30.0) and np.allclose(np.diff(t), 0.05)
    for k in ("theta", "tip_y", "tip_x", "tip_y_n40", "tip_x_n40"):
        assert d[k].shape == (len(om), len(t)), k
    for k in ("conv_n", "conv_n_x", "conv_rtol", "peak"):
        assert d[k].shape == (len(om),), k
    assert int(d["n"]) == 2 * int(d["n_coarse"])
    # hub angle: theta(T) = Omega T / 2, then Omega (t - T/2)
    T = float(d["T"])
    assert np.allclose(d["theta"][:, -1], om * (t[-1] - T / 2))
    # stored convergence below the stored bounds; they match the arrays
    assert np.all(d["conv_n"] <= d["conv_n_bound"])
    assert np.all(d["conv_rtol"] <= d["conv_rtol_bound"])
    assert np.allclose(d["conv_n"], np.abs(d["tip_y"] - d["tip_y_n40"]).max(axis=1))
    assert np.allclose(d["peak"], np.abs(d["tip_y"]).max(axis=1))
    # the beam lags (tip y < 0), foreshortens (tip x < L), and the peaks grow with Omega
    assert np.all(d["tip_y"].min(axis=1) < 0) and np.all(d["tip_x"] <= d["L"] + 1e-12)
    assert np.all(np.diff(d["peak"]) > 0)


def test_rotating_beam_frequencies():
    d = load("rotating_beam_frequencies.npz")
    finite(d)
    om = d["omega"]
    for k in ("flap", "chord", "flap_n80", "chord_n80"):
        assert d[k].shape == (len(om), 2), k
    assert om[0] == 0.0
    assert np.all(d["conv_rel"] <= d["conv_rel_bound"])
    assert np.allclose(d["conv_rel"], np.maximum(np.abs(d["flap_n80"] / d["flap"] - 1),
                                                np.abs(d["chord_n80"] / d["chord"] - 1)).max(axis=0))
    # non-rotating: both planes equal (EIy = EIz) and near Euler-Bernoulli
    assert np.allclose(d["flap"][0], d["chord"][0])
    assert abs(d["flap"][0, 0] / d["omega0_eb"] - 1) < 1e-3
    # stiffening: flapwise and chordwise rise with Omega, flapwise faster
    assert np.all(np.diff(d["flap"], axis=0) > 0) and np.all(np.diff(d["chord"], axis=0) > 0)
    assert np.all(d["flap"][1:, 0] > d["chord"][1:, 0])


def test_paper41_segmented():
    d = load("paper41_segmented.npz")
    finite(d)
    t = d["t"]
    assert t[0] == 0.0 and np.isclose(t[-1], d["t_end"]) and np.allclose(np.diff(t), 0.01)
    nt = len(t)
    for c in ("full", "fifth"):
        for k, shape in ((f"theta_{c}", (nt, 6)), (f"theta_rigid_{c}", (nt, 6)), (f"base_{c}", (nt, 7)),
                         (f"base_rigid_{c}", (nt, 7)), (f"tip_link1_{c}", (nt, 3)), (f"tip_link2_{c}", (nt, 3)),
                         (f"effect_deg_{c}", (6,))):
            assert d[k].shape == shape, k
        # zero initial state, unit base quaternion (flexspace order w, x, y, z)
        assert np.all(d[f"theta_{c}"][0] == 0.0) and np.all(d[f"theta_rigid_{c}"][0] == 0.0)
        for b in (f"base_{c}", f"base_rigid_{c}"):
            assert np.allclose(np.linalg.norm(d[b][:, 3:7], axis=1), 1.0, atol=1e-9)
        assert np.allclose(d[f"effect_deg_{c}"],
                           np.degrees(np.abs(d[f"theta_{c}"] - d[f"theta_rigid_{c}"]).max(axis=0)))
        assert d[f"conv_rigid_dt_deg_{c}"] <= 1e-6
    k = len(d["theta_full_n96"])
    assert np.isclose(t[k - 1], d["t_check"])
    assert np.isclose(d["conv_n_deg"], np.degrees(np.abs(d["theta_full"][:k] - d["theta_full_n96"]).max()))
    assert d["conv_n_deg"] <= d["conv_n_bound_deg"]
    assert d["conv_dt_deg"] <= d["conv_dt_bound_deg"]
    # over the whole 2 s: n = 64 against the stored n = 48 (test_paper_flexible_reference's 0.01 deg
    # bound needs the chain within a few thousandths of a degree of its limit)
    assert d["theta_full_n64"].shape == d["theta_full"].shape and d["n_check_2s"] == 64
    assert np.allclose(d["conv_n64_deg"], np.degrees(np.abs(d["theta_full"] - d["theta_full_n64"]).max(axis=0)))
    assert d["conv_n64_deg"].max() <= 0.002
