"""The peers timed natively, without their Python bindings (issue 18 item 4): Pinocchio's ABA compiled
here in C++ and MuJoCo's ``mj_forward`` in a C loop, on the same models and states as the Python peers
(pinocchio_peer.us_pinocchio, mujoco_ref.us_mujoco).

- ABA: benchmarks/native/aba.cpp, compiled header-only with ``g++ -O3 -march=native`` against the
  headers of the ``pin`` wheel (cmeel prefix) and the ``cmeel-eigen`` package (the ``bench`` extra),
  with Pinocchio's own compile definitions (its CMake targets: the Boost MPL list sizes of its joint
  variant). Without PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION, so ABA is compiled in this unit for
  this CPU, as a C++ user of Pinocchio compiles it. The model is the one tests/pinocchio_ref.py
  builds in Python, written out joint by joint (parent, free flyer or revolute axis, placement,
  inertia) and rebuilt with the same ``addJoint``/``appendBodyToJoint`` calls.
- mj_forward: benchmarks/native/mj_forward.c against the wheel's libmujoco, on the compiled model
  saved as MJB after ``exact_inertia`` (so the paper's exact inertias, as the Python peer).

Each run checks its accelerations against the Python call at the same state (1e-9 relative): a
timing of a different model or state is refused. The binaries are built once into
benchmarks/.native-build/ (ignored by git; rebuilt when a source changes). Without a compiler or the
headers the functions return None and the reason, and the page says so.
"""

from __future__ import annotations

import hashlib
import shutil
import subprocess
import sysconfig
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
BUILD = HERE / ".native-build"
SITE = Path(sysconfig.get_paths()["purelib"])
CMEEL = SITE / "cmeel.prefix"
# Pinocchio's INTERFACE_COMPILE_DEFINITIONS (cmeel.prefix/lib/cmake/pinocchio/pinocchioTargets.cmake)
PINOCCHIO_DEFINES = ["BOOST_MPL_LIMIT_LIST_SIZE=30", "BOOST_MPL_LIMIT_VECTOR_SIZE=30",
                     "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "BOOST_FUSION_INVOKE_MAX_ARITY=12"]
N_CALLS = 200000


def _build(source: Path, command: list[str]) -> tuple[Path | None, str]:
    """The binary of ``source`` built by ``command`` (OUT stands for the output path), or None and why."""
    key = hashlib.sha1(source.read_bytes() + " ".join(command).encode()).hexdigest()[:12]
    out = BUILD / f"{source.stem}-{key}"
    if out.exists():
        return out, ""
    if shutil.which(command[0]) is None:
        return None, f"no {command[0]} on this machine"
    BUILD.mkdir(exist_ok=True)
    tmp = out.with_suffix(".part")
    proc = subprocess.run([tmp.as_posix() if c == "OUT" else c for c in command], capture_output=True, text=True)
    if proc.returncode != 0:
        return None, f"{source.name} did not compile: {(proc.stderr.strip().splitlines() or ['?'])[0][:200]}"
    tmp.replace(out)
    return out, ""


def _run(binary: Path, *args) -> tuple[float, np.ndarray]:
    out = subprocess.run([str(binary), *map(str, args)], capture_output=True, text=True, check=True).stdout.split("\n")
    us = float(out[0].split()[1])
    return us, np.array([float(x) for x in out[1].split()[1:]])


def us_pinocchio_cpp(flexible_joints: bool) -> tuple[float | None, str]:
    """µs per ``pinocchio::aba`` call compiled in C++, on the model and state of
    pinocchio_peer.us_pinocchio; (None, why) when it cannot be built."""
    import dataclasses

    import pinocchio as pin
    from pinocchio_ref import paper_rigid_nodes, pinocchio_model

    eigen = CMEEL / "include" / "eigen3"
    if not (CMEEL / "include" / "pinocchio").is_dir() or not eigen.is_dir():
        return None, "Pinocchio's or Eigen's headers are missing (pip install -e '.[bench]': pin, cmeel-eigen)"
    binary, why = _build(HERE / "native" / "aba.cpp",
                         ["g++", "-O3", "-march=native", "-DNDEBUG", "-std=c++17",
                          *[f"-D{d}" for d in PINOCCHIO_DEFINES], f"-I{CMEEL / 'include'}", f"-I{eigen}",
                          str(HERE / "native" / "aba.cpp"), "-o", "OUT"])
    if binary is None:
        return None, why
    nodes = paper_rigid_nodes()
    if not flexible_joints:
        nodes = [dataclasses.replace(nd, stiffness=0.0, damping=0.0) for nd in nodes]
    model, _ = pinocchio_model(nodes)
    rng = np.random.default_rng(0)  # the state of us_pinocchio
    q = pin.neutral(model)
    q[7:] = rng.uniform(-np.pi, np.pi, size=model.nq - 7)
    v = rng.normal(size=model.nv)
    tau = rng.normal(size=model.nv)
    lines = [str(model.njoints - 1), " ".join(repr(float(x)) for x in model.gravity.linear)]
    if np.any(model.gravity.angular != 0.0):
        return None, "a gravity with an angular part is not written by native.py"
    for j in range(1, model.njoints):
        jm = model.joints[j].extract()
        kind, axis = (0, np.zeros(3)) if type(jm).__name__ == "JointModelFreeFlyer" else (1, np.asarray(jm.axis))
        if type(jm).__name__ not in ("JointModelFreeFlyer", "JointModelRevoluteUnaligned"):
            return None, f"joint {j}: {type(jm).__name__} is not written by native.py"
        M, I = model.jointPlacements[j], model.inertias[j]
        lines.append(f"{model.parents[j]} {kind} " + " ".join(repr(float(x)) for x in [
            *axis, *M.rotation.ravel(), *M.translation, I.mass, *I.lever, *I.inertia.ravel()]))
    lines += [" ".join(repr(float(x)) for x in a) for a in (q, v, tau)]
    BUILD.mkdir(exist_ok=True)
    spec = BUILD / f"aba-{'b' if flexible_joints else 'a'}.txt"
    spec.write_text("\n".join(lines) + "\n")
    us, ddq = _run(binary, spec, N_CALLS)
    ref = pin.aba(model, model.createData(), q, v, tau)
    err = np.abs(ddq - ref).max() / np.abs(ref).max()
    if not err <= 1e-9:
        raise RuntimeError(f"C++ ABA differs from pinocchio.aba by {err:.1e} (relative): not the same model")
    return us, ""


def us_mujoco_c(flexible_joints: bool) -> tuple[float | None, str]:
    """µs per ``mj_forward`` call in a C loop, on the model and state of mujoco_ref.us_mujoco."""
    import mujoco
    from mujoco_ref import _random_state, mujoco_model

    include = SITE / "mujoco" / "include"
    libs = sorted((SITE / "mujoco").glob("libmujoco.so*"))
    if not include.is_dir() or not libs:
        return None, "MuJoCo's headers or library are not in its wheel"
    binary, why = _build(HERE / "native" / "mj_forward.c",
                         ["gcc", "-O2", f"-I{include}", str(HERE / "native" / "mj_forward.c"), "-o", "OUT",
                          str(libs[-1]), f"-Wl,-rpath,{libs[-1].parent}"])
    if binary is None:
        return None, why
    model, data = mujoco_model(flexible_joints)
    _random_state(model, data, np.random.default_rng(0))
    BUILD.mkdir(exist_ok=True)
    tag = "b" if flexible_joints else "a"
    mjb, state = BUILD / f"mj-{tag}.mjb", BUILD / f"mj-{tag}.txt"
    mujoco.mj_saveModel(model, str(mjb), None)
    state.write_text(" ".join(repr(float(x)) for x in [*data.qpos, *data.qvel, *data.qfrc_applied]) + "\n")
    us, qacc = _run(binary, mjb, state, N_CALLS // 4)
    mujoco.mj_forward(model, data)
    err = np.abs(qacc - data.qacc).max() / np.abs(data.qacc).max()
    if not err <= 1e-9:
        raise RuntimeError(f"C mj_forward differs from mujoco.mj_forward by {err:.1e} (relative)")
    return us, ""


if __name__ == "__main__":  # python benchmarks/native.py: both peers, both models
    import sys

    sys.path.insert(0, str(HERE.parent / "tests"))
    for fj in (False, True):
        print("(b)" if fj else "(a)", "C++ ABA", us_pinocchio_cpp(fj), "C mj_forward", us_mujoco_c(fj))
