"""References of tests/test_implicit.py: tests/data/implicit_refs.npz.

- ``stiff_*``: the paper robot with 12 cantilever modes per plane (the preset otherwise: modal
  damping 0.5 %, no stiffening), §4.1 torques, 2 s, RK4 at dt = 5e-5 s (its highest mode ~1.6 kHz
  needs dt <= 2.7e-4 s); joint angles every 0.01 s. ``stiff_theta_half``: the same at 1e-4 s, to show
  the reference has converged (their difference is stored as ``stiff_ref_spread_deg``).
- ``friction_*``: the paper preset (1 mode per plane, load-dependent Coulomb friction with
  stiction), the §4.2 inputs (torques x sin(2 pi t)), 2 s, RK4 at dt = 5e-5 s and at 1e-4 s
  (``friction_ref_spread_deg``) and at the scenario's 5e-4 s (``friction_rk4_5e-4_deg``: how far
  RK4 itself is at the step the implicit run takes).

Run: PYTHONPATH=src python scripts/implicit_references.py  (about 20 min on a slow machine).
"""

from __future__ import annotations

import copy
import time
import tomllib
from pathlib import Path

import numpy as np

import flexspace
from flexspace.model import preset_path
from flexspace.simulation.assumptions import highest_frequency

TORQUES = np.array([100.0, 100.0, 100.0, 1.0, 1.0, 0.1])
OUT = Path(__file__).resolve().parents[1] / "tests" / "data" / "implicit_refs.npz"


def paper(modes):
    data = copy.deepcopy(tomllib.loads(preset_path("paper").read_text()))
    for b in data["bodies"]:
        if b["type"] == "beam":
            b.update(modes_y=modes, modes_z=modes)
    return flexspace.robot_from_dict(data, f"paper, {modes} cantilever modes per plane")


def angles(r, res):
    assert res.ok, res.message
    return r.joint_angles(res.q)


def main():
    out = {}
    r = paper(12)
    u = r.joint_actuation() @ TORQUES
    out["stiff_highest_hz"] = highest_frequency(r) / (2 * np.pi)
    for dt, key in ((5e-5, "stiff_theta"), (1e-4, "stiff_theta_half")):
        t0 = time.perf_counter()
        out[key] = angles(r, flexspace.simulate(r, 2.0, inputs=u, dt=dt, sample_dt=0.01, friction="off"))
        print(f"stiff RK4 dt={dt:g}: {time.perf_counter() - t0:.1f} s", flush=True)
    out["stiff_ref_spread_deg"] = np.degrees(np.abs(out["stiff_theta"] - out["stiff_theta_half"]).max())

    r = paper(1)
    amp = r.joint_actuation() @ TORQUES
    sine = flexspace.SineInput(np.zeros(r.nv), amp, 2 * np.pi)
    th = {}
    for dt in (5e-5, 1e-4, 5e-4):
        t0 = time.perf_counter()
        th[dt] = angles(r, flexspace.simulate(r, 2.0, inputs=sine, dt=dt, sample_dt=0.01, friction="implicit"))
        print(f"friction RK4 dt={dt:g}: {time.perf_counter() - t0:.1f} s", flush=True)
    out["friction_theta"] = th[5e-5]
    out["friction_ref_spread_deg"] = np.degrees(np.abs(th[5e-5] - th[1e-4]).max())
    out["friction_rk4_5e-4_deg"] = np.degrees(np.abs(th[5e-5] - th[5e-4]).max())
    out["t"] = np.arange(201) * 0.01
    np.savez_compressed(OUT, **out)
    for k, v in out.items():
        if np.ndim(v) == 0:
            print(k, float(v))


if __name__ == "__main__":
    main()
