"""The main job: every paper scenario, its figures, the independent cross-checks and a report.

``run_demo(out_dir)`` writes into ``out_dir``: one result file per run (NetCDF), Figs. 8-15
(PNG and PDF), an animation of §4.1, and ``report.md`` with the figures the paper discusses
(maximum deflections, the lag friction causes, tracking errors), momentum drift, the
cross-check differences and the run times.
"""

from __future__ import annotations

import copy
import time
from pathlib import Path

import numpy as np

from flexspace.simulation import control
from flexspace.io import atomic
from flexspace.io import plots
from flexspace.io import results
from flexspace.io import scenario


def friction_lag(theta_friction, theta_reference):
    """Per joint: the largest angle by which the run with friction falls behind (or apart
    from) the reference run (rad), and that as a fraction of the reference's motion range."""
    d = np.abs(theta_friction - theta_reference).max(axis=0)
    return d, d / np.maximum(np.ptp(theta_reference, axis=0), 1e-12)


def momentum_drift(ds):
    """Largest change of linear and angular momentum over the run (kg m/s, kg m^2/s)."""
    p = ds.linear_momentum.values
    h = ds.angular_momentum.values
    return float(np.abs(p - p[0]).max()), float(np.abs(h - h[0]).max())


class _Report:
    def __init__(self):
        self.lines = ["# flexspace demo: the paper's scenarios", ""]

    def h(self, text):
        self.lines += ["", f"## {text}", ""]

    def p(self, text=""):
        self.lines.append(text)

    def table(self, header, rows):
        self.lines.append("| " + " | ".join(header) + " |")
        self.lines.append("|" + "---|" * len(header))
        for r in rows:
            self.lines.append("| " + " | ".join(str(x) for x in r) + " |")
        self.lines.append("")

    def write(self, path):
        atomic.write_text(path, "\n".join(self.lines) + "\n")


def _fmt(x, nd=3):
    return f"{x:.{nd}f}"


def run_demo(out_dir="out", progress=None, crosscheck: bool = True, segments: int = 10, log=print) -> Path:
    """Run every packaged paper scenario; write results, figures and ``report.md``."""
    out = atomic.writable_dir(Path(out_dir))  # before hours of runs, not at the first save
    rep = _Report()
    rep.p("Robot: the `paper` preset (issue #2's reconstruction of the paper's Tables 1-2). Angles in degrees.")
    timing = []
    datasets = {}

    def run(name):
        sc = scenario.load_scenario(name)
        runs = scenario.run_scenario(sc, progress=progress(name) if progress else None)
        for r in runs:
            ds = results.to_dataset(r)
            path = results.save(ds, out / f"{name}-{r.variant}.nc")
            datasets[(name, r.variant)] = (r, ds)
            timing.append((f"{name} / {r.variant}", sc.spec.duration, r.wall_time, r.result.stats.get("steps")))
            log(f"{name} / {r.variant}: {r.result.status} in {r.wall_time:.1f} s -> {path}")
            if not r.result.ok:
                log(f"  {r.result.message}")
        return runs

    # ---------------------------------------------------------------- §4.1
    run("paper-4.1-verification")
    r41, ds41 = datasets[("paper-4.1-verification", "main")]
    rep.h("§4.1 model verification (Fig. 8)")
    refs = []
    if crosscheck:
        try:
            refs = _crosschecks(r41, ds41, segments, rep, timing, log)
        except ImportError as err:
            rep.p(f"Cross-check skipped: {err}")
    files = plots.fig08(ds41, out / "fig08-joint-angles", reference=refs)
    files.append(plots.animate(r41.robot, ds41, out / "anim-paper-4.1", scale=20.0))
    pd, hd = momentum_drift(ds41)
    rep.p(f"Momentum drift over the run: linear {pd:.2e} kg m/s, angular {hd:.2e} kg m^2/s "
          "(a free-floating robot under internal torques keeps both).")
    rep.p("Maximum elastic deflection per joint (deg): "
          + ", ".join(_fmt(x) for x in np.degrees(np.abs(ds41.deflection.values).max(0))))

    # ---------------------------------------------------------------- §4.2
    run("paper-4.2-friction")
    rf, dsf = datasets[("paper-4.2-friction", "flexible-friction")]
    rn, dsn = datasets[("paper-4.2-friction", "flexible-frictionless")]
    ri, dsi = datasets[("paper-4.2-friction", "ideal")]
    files += plots.fig09(dsf, dsi, out / "fig09-friction-vs-ideal")
    files += plots.fig10(dsf, out / "fig10-deflections")
    files += plots.fig11(dsf, out / "fig11-drive-vs-friction")
    lag, rel = friction_lag(dsf.joint_angle.values, dsn.joint_angle.values)
    vs_ideal, _ = friction_lag(dsf.joint_angle.values, dsi.joint_angle.values)
    defl = np.degrees(np.abs(dsf.deflection.values).max(0))
    ratio = np.abs(dsf.friction_torque.values).max(0) / np.abs(dsf.drive_torque.values).max(0)
    rep.h("§4.2 joint friction and flexibility (Figs. 9-11)")
    rep.p("Friction lag: the largest angle by which the joint with friction falls behind the same flexible joint "
          "without friction (the effect of friction alone); the last column compares with ideal (rigid, "
          "frictionless) joints as the paper's Fig. 9 does (friction and flexibility together).")
    rep.p()
    rep.table(["joint", "max deflection (deg)", "friction lag (deg)", "lag / motion range",
               "max friction / max drive torque", "max abs(theta - theta_ideal) (deg)"],
              [[k + 1, _fmt(defl[k]), _fmt(np.degrees(lag[k]), 2), _fmt(rel[k]), _fmt(ratio[k]),
                _fmt(np.degrees(vs_ideal[k]), 2)] for k in range(6)])
    pd, hd = momentum_drift(dsf)
    rep.p(f"Momentum drift with friction: linear {pd:.2e}, angular {hd:.2e}. Friction loop: at most "
          f"{int(dsf.loop_iterations.max())} iterations, residual <= {float(dsf.loop_residual.max()):.1e} N m.")

    # ---------------------------------------------------------------- §4.3
    run("paper-4.3-tracking")
    sets = [(v, datasets[("paper-4.3-tracking", v)]) for v in ("paper-controller", "realisable")]
    dlist = [(v, ds) for v, (_, ds) in sets]
    files += plots.fig12(dlist, out / "fig12-base-attitude")
    files += plots.fig13(dlist, out / "fig13-tracking")
    files += plots.fig14(dlist, out / "fig14-deflections")
    files += plots.fig15(dlist, out / "fig15-control-vs-friction")
    rep.h("§4.3 trajectory tracking (Figs. 12-15)")
    for v, (r, ds) in sets:
        m = control.tracking_metrics(r.robot, r.result, r.trajectory)
        rep.p(f"**{v}** — {r.scenario.spec.variants[[x.name for x in r.scenario.spec.variants].index(v)].description}")
        rep.p()
        rep.table(["joint", "max error (deg)", "RMS error (deg)", "final error (deg)", "overshoot (deg)",
                   "settling time (s)", "residual deflection (deg)", "RMS drive torque (N m)"],
                  [[k + 1, _fmt(np.degrees(m.max_error[k]), 4), _fmt(np.degrees(m.rms_error[k]), 4),
                    _fmt(np.degrees(m.final_error[k]), 4), _fmt(np.degrees(m.overshoot[k]), 4),
                    _fmt(m.settling_time[k], 2), _fmt(np.degrees(m.residual_deflection[k]), 4),
                    _fmt(m.control_effort[k], 3)] for k in range(6)])
        rep.p(f"Base attitude drift {np.degrees(m.base_attitude_drift):.4f} deg; residual modal amplitude "
              f"{m.residual_modal * 1e3:.3f} mm.")
        rep.p()
    rep.h("Run times")
    rep.table(["run", "simulated (s)", "wall (s)", "RK4 steps"],
              [[n, _fmt(s, 1), _fmt(w, 2), st if st is not None else "-"] for n, s, w, st in timing])
    rep.h("Files")
    rep.p(", ".join(f"`{f.name}`" for f in files))
    rep.write(out / "report.md")
    return out / "report.md"


def _crosschecks(r41, ds41, segments, rep, timing, log):
    """§4.1 again by independent engines: rigid links in flexspace and Pinocchio, and the
    flexible links against a segmented-beam Pinocchio model."""
    from flexspace.app import crosscheck
    from flexspace.simulation.integrate import simulate

    sc = r41.scenario
    data = copy.deepcopy(r41.robot_dict)
    for b in data["bodies"]:
        if b.get("type") == "beam":
            b["modes_y"] = b["modes_z"] = 0
    rigid = scenario.robot_from_dict(data, "paper, rigid links")
    u = rigid.joint_actuation() @ np.asarray(sc.spec.inputs.joint_torques, float)
    it = sc.spec.integrator
    t0 = time.perf_counter()
    fs_rigid = simulate(rigid, sc.spec.duration, inputs=u, dt=it.dt, sample_dt=it.sample_dt, friction="off")
    t1 = time.perf_counter()
    ref = crosscheck.rigid_reference(rigid, rigid.neutral(), np.zeros(rigid.nv), lambda t: u, sc.spec.duration,
                                     it.dt, it.sample_dt)
    t2 = time.perf_counter()
    th_fs = rigid.joint_angles(fs_rigid.q)
    d_rigid = np.abs(th_fs - ref["joint_angles"]).max()
    timing.append(("cross-check: flexspace, rigid links", sc.spec.duration, t1 - t0, fs_rigid.stats["steps"]))
    timing.append(("cross-check: Pinocchio ABA, rigid links", sc.spec.duration, t2 - t1, None))
    log(f"cross-check rigid links: max |flexspace - Pinocchio| = {np.degrees(d_rigid):.3e} deg")
    out = [("rigid links, flexspace", fs_rigid.t, th_fs), ("rigid links, Pinocchio ABA", ref["t"], ref["joint_angles"])]
    rep.p(f"Cross-check 1 (independent engine): the robot with rigid links (modes off) integrated by flexspace and "
          f"by Pinocchio's ABA with the same RK4 step: max joint-angle difference {np.degrees(d_rigid):.2e} deg "
          "over the run.")
    flex = r41.robot
    u_f = flex.joint_actuation() @ np.asarray(sc.spec.inputs.joint_torques, float)
    t3 = time.perf_counter()
    seg = crosscheck.segmented_reference(flex, segments, flex.neutral(), np.zeros(flex.nv), lambda t: u_f,
                                         sc.spec.duration, None, it.sample_dt)
    t4 = time.perf_counter()
    th = ds41.joint_angle.values
    th_seg = np.array([np.interp(ds41.time.values, seg["t"], seg["joint_angles"][:, k]) for k in range(6)]).T
    d_seg = np.abs(th - th_seg).max(0)
    span = np.abs(th).max(0)
    timing.append((f"cross-check: Pinocchio, {segments}-segment beams", sc.spec.duration, t4 - t3, None))
    log("cross-check segmented beams: max difference per joint (deg) " + ", ".join(_fmt(x) for x in np.degrees(d_seg)))
    rep.p(f"Cross-check 2 (flexible links): the links as chains of {segments} rigid segments with rotational springs "
          "EI/h in Pinocchio, same torques. Max joint-angle difference per joint (deg): "
          + ", ".join(_fmt(x) for x in np.degrees(d_seg)) + f" (of a motion up to {np.degrees(span.max()):.1f} deg). "
          "The chain is converged in its segments (8 and 16 differ by 0.13 % of each joint's motion); the "
          "difference is the preset's one clamped-free mode per plane (the paper's choice): each link carries the "
          "rest of the arm's rotary inertia at its tip, which clamped-free shapes represent slowly (with one mode "
          "the lowest flexible frequency is 19 % high; with 4 modes per plane the joint angles agree within 1.5 % "
          "of their motion, tests/test_crosscheck.py).")
    out.append((f"{segments}-segment beams, Pinocchio", seg["t"], seg["joint_angles"]))
    return out
