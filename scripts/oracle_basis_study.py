"""Is any 3-shape basis per bending plane good enough for issue 16's paper-robot floors?

An oracle test (docs/flexible-links.md, "Why 3 shapes per plane is not enough here"): run the
paper robot (§4.1 torques, 2 s, no beam damping, no friction) with 8 normal modes + the tip's two
static shapes per plane (10 shapes, 0.0086 deg from the 48-segment chain), take per link and plane
the proper orthogonal decomposition (POD) of that converged run's own deformation in the mass metric,
and build a model whose 3 shapes per plane are the 3 leading POD shapes: the fixed 3-dimensional
subspace that best holds the deformation the robot actually goes through. Then compare that model
with the chain (tests/data/paper41_segmented.npz), as tests/test_paper_flexible_reference.py does.

    .venv/bin/python scripts/oracle_basis_study.py [--modes 8] [--keep 3] [--data q|v|qv]

``--data``: POD of the modal coordinates (q), of their rates (v), or of both, each scaled to unit
norm (qv). Takes about 3 minutes a data kind. Measured (2026-12-18, worst joint over the 2 s, full
torques / at 1/5 of the torques in % of that joint's flexible effect): q 0.234 deg / 15.1 %, v 0.546
deg / 18.1 %, qv 0.397 deg / 15.6 %; the interface basis with 1 normal mode: 0.151 deg / 12.6 %; the floors: 0.05 deg / 3 %.
"""

import argparse
import contextlib
import sys
from pathlib import Path

import numpy as np
from scipy.linalg import eigh

import flexspace
import flexspace.model.beam as beam

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_paper_flexible_reference import K, REF, TORQUES, paper_variant, run  # noqa: E402


def pod_directions(robot, res, keep: int, data: str):
    """Per (link, plane) block of modal coordinates, in the model's order: the ``keep`` leading POD
    directions (columns, in the block's shape coordinates) of the run ``res``, mass-weighted."""
    vi = [robot.v_labels.index(robot.q_labels[i]) for i in robot.modal_q]
    M = robot.mass_matrix(res.q[0])
    q = res.q[:, robot.modal_q]
    blocks = []
    for body in ("link1", "link2"):
        for plane in ("y", "z"):
            cols = [k for k, i in enumerate(robot.modal_q)
                    if robot.q_labels[i].startswith(f"{body}.") and robot.q_labels[i].split("_")[-1][0] == plane]
            m = np.sqrt(np.diag(M[np.ix_([vi[k] for k in cols], [vi[k] for k in cols])]))
            X = q[:, cols] * m
            V = res.v[:, [vi[k] for k in cols]] * m
            X = {"q": X, "v": V, "qv": np.vstack([X / np.linalg.norm(X), V / np.linalg.norm(V)])}[data]
            blocks.append(np.linalg.svd(X, full_matrices=False)[2][:keep].T / m[:, None])
    return blocks


@contextlib.contextmanager
def reduced_planes(blocks):
    """Beams built inside get, plane by plane in build order, the span of the given directions of
    their augmented basis, re-diagonalised and scaled as beam.interface_plane does."""
    original, calls = beam.interface_plane, []

    def reduced(length, n_modes, points, rho_a, rho_i, ei, x, w, plane, *args, **kwargs):
        b = original(length, n_modes, points, rho_a, rho_i, ei, x, w, plane, *args, **kwargs)
        b.coef, b.post = b.coef @ b.post @ blocks[len(calls) % len(blocks)], np.eye(blocks[0].shape[1])
        calls.append(plane)
        f, df, d2f = b.shapes(x)
        Ks = ei * np.einsum("ak,bk,k->ab", d2f, d2f, w)
        Ms = rho_a * np.einsum("ak,bk,k->ab", f, f, w) + rho_i * np.einsum("ak,bk,k->ab", df, df, w)
        b.post = eigh(0.5 * (Ks + Ks.T), 0.5 * (Ms + Ms.T))[1]
        phi = b.shapes(np.r_[x, points])[0]
        b.post = b.post / phi[np.arange(phi.shape[0]), np.argmax(np.abs(phi), axis=1)][None, :]
        b.labels = [f"mode_{plane}1"] + [f"iface_{plane}{i + 1}" for i in range(b.size - 1)]
        return b

    beam.interface_plane = reduced
    try:
        yield
    finally:
        beam.interface_plane = original


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modes", type=int, default=8)
    ap.add_argument("--keep", type=int, default=3)
    ap.add_argument("--data", choices=("q", "v", "qv"), default="q")
    a = ap.parse_args()
    for scale, key in ((1.0, "full"), (0.2, "fifth")):
        big = paper_variant(modes=a.modes)
        res = flexspace.simulate(big, 2.0, inputs=big.joint_actuation() @ (scale * TORQUES), dt=5e-5,
                                 sample_dt=0.002, friction="off")
        assert res.ok, res.message
        with reduced_planes(pod_directions(big, res, a.keep, a.data)):
            small = paper_variant(modes=a.modes)
        err = np.degrees(np.abs(run(small, scale) - REF[f"theta_{key}"][:K]).max(axis=0))
        effect = np.degrees(np.abs(REF[f"theta_{key}"][:K] - REF[f"theta_rigid_{key}"][:K]).max(axis=0))
        print(f"{key} torques, POD of {a.data}, {a.keep} shapes per plane (nv {small.nv}): worst joint "
              f"{err.max():.4f} deg, per joint {np.round(err, 4)} deg, {np.round(100 * err / effect, 2)} % "
              "of the flexible effect")


if __name__ == "__main__":
    main()
