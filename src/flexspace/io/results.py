"""Self-describing result files: one xarray Dataset per run, written as NetCDF.

Named coordinates (``time``, ``q_coord``, ``v_coord``, ``joint``, ``friction_joint``), units
and descriptions as attributes, and the scenario, the robot and the flexspace version embedded
as attributes. Written atomically (io/atomic.py: a temporary file fsynced and renamed into place): a failed
write leaves the earlier file and no partial one; an interrupted run is saved with ``status =
"interrupted"`` and every sample it computed; a failed run leaves a complete one with ``status = "failed"``, the message and
the time it reached. NetCDF-3 through SciPy's writer, so no HDF5 library is needed.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from flexspace.dynamics.friction import INFO_ITER, INFO_RESIDUAL
from flexspace.errors import ModelError, OutputError
from flexspace.io.atomic import atomic_path, atomic_write, rescue_dir
from flexspace.model.schema import MAX_MAGNITUDE
from flexspace.simulation.control import euler_xyz


def _xr():
    import xarray as xr

    return xr


def preload() -> None:
    """Import xarray and SciPy's NetCDF writer now: a run's result is then saved without the ~0.6 s of their
    first import after its last step (or after a Ctrl-C, whose line and file came a second late)."""
    _xr()
    import scipy.io  # noqa: F401  (xarray's NetCDF-3 engine)


def momenta(robot, q: np.ndarray, v: np.ndarray, budget: float | None = None):
    """Linear and angular momentum (samples x 6, :meth:`Robot.momentum_batch`) of the rows of ``q`` and
    ``v``; None when ``budget`` (s) is given and the rows would take longer (measured on the first rows): a
    run stopped by Ctrl-C is saved within about a second, without them."""
    q, v = np.ascontiguousarray(q, float), np.ascontiguousarray(v, float)
    if not (np.isfinite(q).all() and np.isfinite(v).all()):  # (never so for a run: the Robot call names it)
        return robot.momentum_batch(q, v)
    return robot._momenta(q, v, budget)


def to_dataset(run, momentum_budget: float | None = None):
    """The Dataset of one scenario run (scenario.Run). ``momentum_budget`` (s): leave the momenta out (an
    attribute says so) when computing them would take longer, as after a Ctrl-C (flexspace run)."""
    xr = _xr()
    from flexspace.version import __version__

    robot, res = run.robot, run.result
    joints = [j.name for j in robot.joints]
    theta = robot.joint_angles(res.q)
    defl = np.column_stack([res.q[:, robot.model.qstart[j.link]] if j.flexible else np.zeros(len(res.t))
                            for j in robot.joints])
    drive = res.u[:, [j.motor_v for j in robot.joints]]
    data = {
        "q": (("time", "q_coord"), res.q, "generalized coordinates (labels in q_coord)", "SI (m, rad, -)"),
        "v": (("time", "v_coord"), res.v, "generalized speeds (labels in v_coord)", "SI (m/s, rad/s)"),
        "u": (("time", "v_coord"), res.u, "applied generalized forces f_e", "N, N m"),
        "joint_angle": (("time", "joint"), theta, "joint angle theta = theta- + theta+ (eq. 33)", "rad"),
        "deflection": (("time", "joint"), defl, "elastic deflection theta+ of flexible joints", "rad"),
        "drive_torque": (("time", "joint"), drive, "drive torque on the motor-side coordinate", "N m"),
    }
    if robot.has_free_base:
        data["base_attitude"] = (("time", "axis"), euler_xyz(res.q[:, 3:7]),
                                 "base attitude, rotations about fixed X, Y, Z", "rad")
    if res.friction is not None and res.friction.shape[1] > 0:
        names = ["friction_torque", "N1", "N2", "N3", "friction_load", "slip_rate", "stick_state"]
        units = ["N m", "N", "N", "N", "N m", "rad/s", "0 slip, 1 stuck, 2 breakaway"]
        desc = ["joint friction torque T_f (eqs. 60-65)", "axial reaction force |F_x|", "radial reaction force",
                "bending moment / bending arm", "friction load T_preload + Rn N1 + Rp N2 + Rp N3",
                "slip rate of the friction sub-joint", "stick-slip state"]
        for k, (n, un, de) in enumerate(zip(names, units, desc)):
            data[n] = (("time", "friction_joint"), res.friction[:, :, k], de, un)
        data["loop_iterations"] = (("time",), res.friction_info[:, INFO_ITER], "friction loop iterations", "-")
        data["loop_residual"] = (("time",), res.friction_info[:, INFO_RESIDUAL], "friction loop residual", "N m")
        data["impulse_loss"] = (("time",), res.impulse_loss, "energy removed by stick impulses (cumulative)", "J")
    mom = momenta(robot, res.q, res.v, momentum_budget)
    omitted = ""
    if mom is not None:
        data["linear_momentum"] = (("time", "axis"), mom[:, :3], "linear momentum (absolute frame)", "kg m/s")
        data["angular_momentum"] = (("time", "axis"), mom[:, 3:], "angular momentum about the system CoM", "kg m^2/s")
    else:
        omitted = (f"linear_momentum, angular_momentum: not computed after the Ctrl-C ({len(res.t)} samples would "
                   f"have taken more than {momentum_budget:g} s; flexspace.io.results.momenta(robot, ds.q, ds.v) "
                   "computes them)")
    if run.trajectory is not None:
        data["joint_angle_desired"] = (("time", "joint"), run.trajectory(res.t)[0], "desired joint angle", "rad")
    ds = xr.Dataset(
        {k: (dims, val, {"description": d, "units": un}) for k, (dims, val, d, un) in data.items()},
        coords={"time": ("time", res.t, {"units": "s"}), "q_coord": res.q_labels, "v_coord": res.v_labels,
                "joint": joints, "axis": ["x", "y", "z"],
                "friction_joint": list(res.friction_joints) if res.friction_joints else []},
    )
    ds.attrs.update({
        "title": f"flexspace run: {run.scenario.spec.name} / {run.variant}",
        "scenario_file": _source_file(run.scenario.source),  # (a rerun replaces only its own file's result)
        "scenario_name": run.scenario.spec.name, "variant": run.variant, "status": res.status,
        "message": res.message, "t_reached": float(res.t_reached), "flexspace_version": __version__,
        "scenario": run.scenario.text or json.dumps(run.scenario.spec.model_dump()),
        "robot": json.dumps(run.robot_dict), "wall_time_s": float(run.wall_time),
        "stats": json.dumps(res.stats),
        "warnings": json.dumps(list(getattr(res, "warnings", []))),  # the model outside its assumptions
    })
    if omitted:
        ds.attrs["omitted"] = omitted
    return ds


def _source_file(source) -> str:
    """The scenario's file as an absolute path ("" for a scenario made from a dict)."""
    p = Path(str(source))
    return str(p.resolve()) if p.is_file() else ""


def result_source(path) -> str:
    """The scenario file an existing result was written from ("" when it does not say: an older
    result, a scenario made in Python)."""
    if not Path(path).is_file():  # (a pipe in its place would block the read)
        return ""
    try:
        with _xr().open_dataset(path, engine="scipy") as ds:
            return str(ds.attrs.get("scenario_file", "") or "")
    except Exception:
        return ""


def _path_arg(path, what: str) -> Path:
    """``path`` as a Path: a str or os.PathLike (bytes, numbers, None are refused, naming ``what``)."""
    if isinstance(path, Path):
        return path
    if isinstance(path, str) or (hasattr(path, "__fspath__") and isinstance(os.fspath(path), str)):
        if str(path) == "":
            raise ModelError(f"{what}: the path is empty")
        return Path(path)
    raise ModelError(f"{what}: path must be a file path (str or Path), got {type(path).__name__}")


def _dataset_arg(ds, what: str) -> None:
    if not isinstance(ds, _xr().Dataset):
        hint = (" (a SimulationResult from simulate(): flexspace run writes results; from Python, build the Dataset "
                "with results.to_dataset(run) for a scenario run)") if hasattr(ds, "q_labels") else ""
        raise ModelError(f"{what}: expects an xarray Dataset of a run, got {type(ds).__name__}{hint}")


def save(ds, path) -> Path:
    """Write ``ds`` to ``path`` (NetCDF) atomically (atomic.atomic_path): a failure leaves the
    earlier file and no partial one."""
    _dataset_arg(ds, "save")
    path = _path_arg(path, "save")
    with atomic_path(path) as tmp:
        ds.to_netcdf(tmp, engine="scipy")
    return path


def save_or_rescue(ds, path) -> tuple[Path, str]:
    """Save ``ds`` to ``path``; if that fails, keep it in the rescue directory instead. Returns
    (where it is, "" or the one-line reason it is not at ``path``)."""
    try:
        return save(ds, path), ""
    except (OutputError, OSError) as err:
        spare = rescue_dir() / f"{Path(path).stem}-{os.getpid()}-{int(time.time())}.nc"
        save(ds, spare)
        return spare, str(err).splitlines()[0]


REQUIRED = ("q", "v", "u", "joint_angle", "deflection", "drive_torque")


def load_result(path):
    """Read a result file back as an xarray Dataset (all values loaded); ModelError naming the
    file if it is missing, not NetCDF, or not a flexspace result."""
    xr = _xr()
    path = _path_arg(path, "load_result")
    if not path.exists():
        raise ModelError(f"{path}: file not found")
    if path.is_dir():
        raise ModelError(f"{path}: is a directory, not a result file")
    if not path.is_file():  # a pipe would block the read for ever (plot, view and fit hung on one)
        raise ModelError(f"{path}: not a regular file (a pipe, socket or device); give a result file (.nc)")
    try:
        ds = xr.load_dataset(path, engine="scipy")
    except Exception as err:  # xarray / SciPy raise many kinds for a file that is not NetCDF-3
        raise ModelError(f"{path}: not a readable NetCDF-3 result file ({type(err).__name__}: "
                         f"{(str(err).splitlines() or [''])[0][:120]})") from None
    missing = [k for k in REQUIRED if k not in ds.variables] + [c for c in ("time",) if c not in ds.coords]
    if missing or "flexspace_version" not in ds.attrs:
        raise ModelError(f"{path}: not a flexspace result file (missing {', '.join(missing) or 'flexspace_version'})")
    _check_layout(ds, path)
    for k in ("time",) + REQUIRED:  # flexspace writes finite samples only (a failed run stops before)
        a = np.asarray(ds[k].values, float)
        bad = np.argwhere(~np.isfinite(a))
        if bad.size:
            raise ModelError(f"{path}: {k}{[int(i) for i in bad[0]]}: not a finite number (a result file is an input too)")
        # and within the magnitude every input is held to (plot, view, fit and the embedded robot compute with
        # them; a run's speeds stop at max_speed, far below): an edited or foreign file
        big = np.argwhere(np.abs(a) > MAX_MAGNITUDE)
        if big.size:
            where = [int(i) for i in big[0]]
            raise ModelError(f"{path}: {k}{where}: {a[tuple(big[0])]:g} is beyond {MAX_MAGNITUDE:g} in magnitude (SI "
                             "units; a result file is an input too, held to the rule of every input)")
    return ds


_DIMS = {"q": ("time", "q_coord"), "v": ("time", "v_coord"), "u": ("time", "v_coord"),
         "joint_angle": ("time", "joint"), "deflection": ("time", "joint"), "drive_torque": ("time", "joint")}


def _check_layout(ds, path) -> None:
    """ModelError naming the file for a result that is not laid out as flexspace writes it (an edited
    or foreign file): its status, its samples (at least one, times strictly increasing), the numbers
    being numbers, the variables' dimensions and an embedded robot that is JSON."""
    status = ds.attrs.get("status")
    if status not in ("ok", "failed", "interrupted"):
        raise ModelError(f"{path}: attribute 'status' is {status!r}, not 'ok', 'failed' or 'interrupted' (an edited "
                         "or foreign file)")
    t = ds["time"]
    if t.ndim != 1 or t.size == 0:
        raise ModelError(f"{path}: time: the result has no samples")
    for k in ("time",) + REQUIRED:
        if ds[k].dtype.kind not in "iuf":
            raise ModelError(f"{path}: {k}: holds {ds[k].dtype.name} values, not numbers (an edited or foreign file)")
    dt = np.diff(np.asarray(t.values, float))
    if dt.size and not np.all(dt > 0):
        k = int(np.flatnonzero(~(dt > 0))[0])
        raise ModelError(f"{path}: time[{k + 1}]: the sample times must increase strictly ({float(t[k + 1]):g} s "
                         f"after {float(t[k]):g} s)")
    for k, dims in _DIMS.items():
        if ds[k].dims != dims:
            raise ModelError(f"{path}: {k}: dimensions {ds[k].dims}, not {dims} as flexspace writes them")
    robot = ds.attrs.get("robot")
    if robot is not None:
        try:
            ok = isinstance(json.loads(robot), dict)
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ModelError(f"{path}: attribute 'robot': not the JSON of a robot (an edited or damaged file)")


def is_result_file(path) -> bool:
    """Whether the existing file ``path`` is a flexspace result (a rerun may replace it; anything
    else at that path is the user's and is not replaced)."""
    if not Path(path).is_file():  # a pipe, a device: not a result, and a read would block
        return False
    try:
        with _xr().open_dataset(path, engine="scipy") as ds:
            return "flexspace_version" in ds.attrs
    except Exception:  # not NetCDF-3 at all
        return False


def is_result_csv(path) -> bool:
    """Whether the existing file ``path`` starts as :func:`to_csv` writes (its first column)."""
    if not Path(path).is_file():  # a pipe, a device: not a result CSV, and a read would block
        return False
    try:
        with open(path, encoding="utf-8") as f:
            return f.readline().startswith("time [s],")
    except (OSError, UnicodeDecodeError):
        return False


def to_csv(ds, path) -> Path:
    """Time series of ``ds`` as CSV: one column per variable and coordinate label, with units
    in the header."""
    _dataset_arg(ds, "to_csv")
    path = _path_arg(path, "to_csv")
    cols = {"time [s]": ds["time"].values}
    for name, da in ds.data_vars.items():
        un = da.attrs.get("units", "")
        if da.dims == ("time",):
            cols[f"{name} [{un}]"] = da.values
        elif len(da.dims) == 2 and da.dims[0] == "time":
            for k, lab in enumerate(ds[da.dims[1]].values):
                cols[f"{name}.{lab} [{un}]"] = da.values[:, k]
    path = Path(path)
    import csv

    with atomic_write(path, "w", newline="") as f:
        wr = csv.writer(f)
        wr.writerow(cols)
        wr.writerows(np.column_stack(list(cols.values())))
    return path
