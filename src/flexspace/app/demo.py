"""The main job: every paper scenario, its figures, the independent cross-checks and a report.

``run_demo(out_dir)`` writes into ``out_dir``: one result file per run (NetCDF), Figs. 8-15
(PNG and PDF), an animation of §4.1, and ``report.md`` with the figures the paper discusses
(maximum deflections, the lag friction causes, tracking errors), momentum drift, the
cross-check differences, the system modes of both models, the run times, and the table
"Qualitative claims of §4": each claim of
the paper's §4 checked (app/claims.py) on the paper's model and on the converged model of the
same robot (Craig-Bampton basis with 3 modes per plane, geometric stiffening; the scenarios'
``*converged`` variants).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from flexspace.app import claims as cl
from flexspace.app.background import Drawing
from flexspace.simulation import control
from flexspace.io import atomic
from flexspace.io import plots
from flexspace.io import results
from flexspace.io import scenario
from flexspace.io import viewer
from flexspace.model.overrides import rigid_links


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


SCENARIOS = ("paper-4.1-verification", "paper-4.2-friction", "paper-4.3-tracking")
FIGURES = ("fig08-joint-angles", "fig09-friction-vs-ideal", "fig10-deflections", "fig11-drive-vs-friction",
           "fig09-models", "fig10-models", "fig11-models", "fig12-base-attitude", "fig13-tracking", "fig14-deflections",
           "fig15-control-vs-friction", "modes-joint2")
OTHER_FILES = ("anim-paper-4.1.gif", "view-paper-4.1.html", "view-paper-4.3.html", "modes-joint2.csv", "report.md")


def demo_files(out: Path) -> list[Path]:
    """Every file the demo writes into ``out``: the results of each scenario's variants, the figures (PNG
    and PDF), the animation, the viewer pages, the modes table and the report."""
    names = [f"{n}-{v.name if v else 'main'}.nc" for n in SCENARIOS
             for v in scenario.load_scenario(n).spec.variants or [None]]
    names += [f"{f}{e}" for f in FIGURES for e in (".png", ".pdf")] + list(OTHER_FILES)
    return [Path(out) / n for n in names]


def run_demo(out_dir="out", progress=None, crosscheck: bool = True, segments: int = 10, log=print) -> Path:
    """Run every packaged paper scenario; write results, figures and ``report.md``. A file of those names
    in ``out_dir`` that flexspace did not write (a report.md of the user's own) is refused before any run."""
    with Drawing() as drawing:
        return _run_demo(out_dir, progress, crosscheck, segments, log, drawing)


def _run_demo(out_dir, progress, crosscheck, segments, log, drawing) -> Path:
    out = atomic.writable_dir(Path(out_dir))  # before hours of runs, not at the first save
    atomic.files_free(demo_files(out), "demo")
    t_start = time.perf_counter()
    rep = _Report()
    rep.p("Robot: the `paper` preset (issue #2's reconstruction of the paper's Tables 1-2). Angles in degrees. "
          "Two models of it: **the paper's model** (the preset as is: one cantilever mode per plane, linear modal "
          "body, as the paper's §2.1 and §4) and **the converged model** (Craig-Bampton basis: 3 fixed-interface "
          "modes plus the static tip force and moment shapes per plane, with geometric stiffening; within 0.02 deg "
          "of a 48-segment Pinocchio chain on §4.1; docs/flexible-links.md), the scenarios' `*converged` variants.")
    timing = []
    datasets = {}

    def run(name):
        from flexspace.simulation.driver import CtrlC

        sc = scenario.load_scenario(name)
        bar = progress(name) if progress else None
        runs = []
        for v in sc.spec.variants or [None]:
            # Ctrl-C from a run's start to its saved file is a flag (as in `flexspace run`): the run stops at
            # its next safe point and is saved; then the demo stops, instead of going on to the next run
            with CtrlC() as ctrl_c:
                r = scenario.run_variant(sc, v, bar)
                ds = results.to_dataset(r)
                path = results.save(ds, out / f"{name}-{r.variant}.nc")
            datasets[(name, r.variant)] = (r, ds)
            timing.append((f"{name} / {r.variant}", sc.spec.duration, r.wall_time, r.result.stats.get("steps")))
            log(f"{name} / {r.variant}: {r.result.status} in {r.wall_time:.1f} s -> {path}")
            if not r.result.ok:
                log(f"  {r.result.message}")
            if ctrl_c.stop or r.result.status == "interrupted":
                raise KeyboardInterrupt(f"demo interrupted (Ctrl-C) in {name} / {r.variant} at t = "
                                        f"{r.result.t_reached:.6g} s; that run's samples and the runs before are "
                                        f"in {out}")
            runs.append(r)
        return runs

    # ---------------------------------------------------------------- §4.1
    run("paper-4.1-verification")
    r41, ds41 = datasets[("paper-4.1-verification", "paper-model")]
    rc41, dsc41 = datasets[("paper-4.1-verification", "converged")]
    rep.h("§4.1 model verification (Fig. 8)")
    refs = []
    if crosscheck:
        try:
            refs = _crosschecks(r41, ds41, segments, rep, timing, log)
        except ImportError as err:
            rep.p(f"Cross-check skipped: {err}")
    seg = next((r for r in refs if "segment" in r[0]), None)
    # each section's figures drawn in a second process while the demo goes on (app/background.py: forked, so
    # the closures need no pickling)
    drawing.submit(lambda: plots.fig08(ds41, out / "fig08-joint-angles", reference=refs + [
        ("converged model (Craig-Bampton, stiffening)", dsc41.time.values, dsc41.joint_angle.values)])
        + [plots.animate(r41.robot, ds41, out / "anim-paper-4.1", scale=20.0)])
    files = []
    pages = [viewer.write_page(r41.robot, ds41, out / "view-paper-4.1.html", "paper-4.1-verification / paper-model",
                               scale=20.0)]
    pd, hd = momentum_drift(ds41)
    rep.p(f"Momentum drift over the run: linear {pd:.2e} kg m/s, angular {hd:.2e} kg m^2/s "
          "(a free-floating robot under internal torques keeps both).")
    rep.p("Maximum elastic deflection per joint (deg): "
          + ", ".join(_fmt(x) for x in np.degrees(np.abs(ds41.deflection.values).max(0))))
    if dsc41.attrs["status"] != "ok":
        rep.p(f"**The converged model's §4.1 run {dsc41.attrs['status']}**: {dsc41.attrs['message']} (the same time "
              "at dt = 1e-4 s, so not a step-size instability; by then joint 3 is near 150 deg, the arm folded back "
              "over link 1; the cause is not investigated here). Its figures and checks use the samples before.")
    if seg is not None:
        def vs_seg(ds):
            th = np.array([np.interp(ds.time.values, seg[1], seg[2][:, k]) for k in range(6)]).T
            return np.degrees(np.abs(ds.joint_angle.values - th).max(0))
        rep.p("Against the segmented-beam chain, max joint-angle difference per joint (deg): the paper's model "
              + ", ".join(_fmt(x) for x in vs_seg(ds41)) + "; the converged model "
              + ", ".join(_fmt(x) for x in vs_seg(dsc41)) + ".")

    # ---------------------------------------------------------------- §4.2
    run("paper-4.2-friction")
    m42 = {}
    for model, sfx in (("paper", ""), ("converged", "-converged")):
        m42[model] = tuple(datasets[("paper-4.2-friction", v + sfx)][1]
                           for v in ("flexible-friction", "flexible-frictionless", "ideal"))
    dsf, dsn, dsi = m42["paper"]
    cf, cn, ci = m42["converged"]
    drawing.submit(lambda: plots.fig09(dsf, dsi, out / "fig09-friction-vs-ideal")
                   + plots.fig10(dsf, out / "fig10-deflections") + plots.fig11(dsf, out / "fig11-drive-vs-friction")
                   + plots.compare([("with friction, paper's model", dsf, "-"), ("ideal joints, paper's model", dsi, "-"),
                                    ("with friction, converged model", cf, "--"),
                                    ("ideal joints, converged model", ci, "--")], "joint_angle", out / "fig09-models",
                                   "Fig. 9, the paper's model (solid) and the converged one (dashed)")
                   + plots.compare([("paper's model", dsf, "-"), ("converged model", cf, "--")], "deflection",
                                   out / "fig10-models", "Fig. 10, the paper's model and the converged one")
                   + plots.compare([("paper's model", dsf, "-"), ("converged model", cf, "--")], "friction_torque",
                                   out / "fig11-models", "Fig. 11 friction torque, the paper's model and the "
                                   "converged one"))
    rep.h("§4.2 joint friction and flexibility (Figs. 9-11)")
    rep.p("Friction lag: the largest angle by which the joint with friction falls behind the same flexible joint "
          "without friction (the effect of friction alone); the last column compares with ideal (rigid, "
          "frictionless) joints as the paper's Fig. 9 does (friction and flexibility together).")
    for model, (dsf_, dsn_, dsi_) in m42.items():
        lag, rel = friction_lag(dsf_.joint_angle.values, dsn_.joint_angle.values)
        vs_ideal, _ = friction_lag(dsf_.joint_angle.values, dsi_.joint_angle.values)
        defl = np.degrees(np.abs(dsf_.deflection.values).max(0))
        ratio = np.abs(dsf_.friction_torque.values).max(0) / np.abs(dsf_.drive_torque.values).max(0)
        rep.p()
        rep.p(f"**{model} model**")
        rep.p()
        rep.table(["joint", "max deflection (deg)", "friction lag (deg)", "lag / motion range",
                   "max friction / max drive torque", "max abs(theta - theta_ideal) (deg)"],
                  [[k + 1, _fmt(defl[k]), _fmt(np.degrees(lag[k]), 2), _fmt(rel[k]), _fmt(ratio[k]),
                    _fmt(np.degrees(vs_ideal[k]), 2)] for k in range(6)])
        pd, hd = momentum_drift(dsf_)
        rep.p(f"Momentum drift with friction: linear {pd:.2e}, angular {hd:.2e}. Friction loop: at most "
              f"{int(dsf_.loop_iterations.max())} iterations, residual <= {float(dsf_.loop_residual.max()):.1e} N m.")

    # ---------------------------------------------------------------- §4.3
    run("paper-4.3-tracking")
    sets = [(v, datasets[("paper-4.3-tracking", v)]) for v in ("paper-controller", "realisable",
                                                               "paper-controller-converged")]
    dlist = [(v, ds) for v, (_, ds) in sets]
    drawing.submit(lambda: plots.fig12(dlist, out / "fig12-base-attitude") + plots.fig13(dlist, out / "fig13-tracking")
                   + plots.fig14(dlist, out / "fig14-deflections")
                   + plots.fig15(dlist, out / "fig15-control-vs-friction"))
    r43, ds43 = datasets[("paper-4.3-tracking", "paper-controller")]
    pages.append(viewer.write_page(r43.robot, ds43, out / "view-paper-4.3.html",
                                   "paper-4.3-tracking / paper-controller", scale=20.0))
    files += pages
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
    sc42 = scenario.load_scenario("paper-4.2-friction").spec
    rep.h("3-D viewer pages")
    rep.p("One self-contained HTML file per run, open in any browser, offline (docs/viewer.md): "
          f"[§4.1, the paper's model]({pages[0].name}), [§4.3, the paper's controller]({pages[1].name}) "
          "(link deflection drawn x 20; the page changes it).")
    files += _modes_section(rep, out, log, r41.robot, rc41.robot)
    rep.h("Qualitative claims of §4")
    claims_section(rep, {"paper": ds41, "converged": dsc41}, seg, m42,
                   {"paper": datasets[("paper-4.3-tracking", "paper-controller")][1],
                    "converged": datasets[("paper-4.3-tracking", "paper-controller-converged")][1]},
                   np.asarray(sc42.inputs.joint_torques, float), 1.0 / sc42.inputs.frequency_hz,
                   scenario.load_scenario("paper-4.3-tracking").spec.inputs.controller.control_dt)
    files = [f for group in drawing.finish() for f in group] + files
    rep.h("Run times")
    rep.table(["run", "simulated (s)", "wall (s)", "RK4 steps"],
              [[n, _fmt(s, 1), _fmt(w, 2), st if st is not None else "-"] for n, s, w, st in timing])
    rep.p(f"The whole demo: {time.perf_counter() - t_start:.0f} s wall (runs, cross-checks, figures, the animation; "
          "up to this line).")
    rep.h("Files")
    rep.p(", ".join(f"`{f.name}`" for f in files))
    rep.write(out / "report.md")
    return out / "report.md"


def _modes_section(rep, out, log, paper, converged) -> list:
    """System modes of the paper's and the converged model (the robots of paper-4.1's two variants)
    at the zero pose and, for the converged one, as joint 2 moves (analysis/modes.py;
    docs/modes.md): a table in the report, a figure and a CSV."""
    from flexspace.analysis.modes import mode_sweep, system_modes

    mp, mc = system_modes(paper), system_modes(converged)
    n = 8
    rep.h("System modes (drives locked, zero pose)")
    rep.p("The whole free-floating robot linearised at rest (docs/modes.md): six rigid-body modes, then these. "
          "The converged model (3 fixed-interface modes + the interface shapes per plane) is within 1e-4 of a "
          "converged segmented Pinocchio chain in the first ten (measured 2.8e-5 at a bent pose, tests/test_modes.py; "
          "1 mode + the interface shapes: 0.2 %, docs/modes.md); "
          "the paper's single cantilever mode per plane puts the link-bending modes 21-74 % too high.")
    rep.p()
    rep.table(["mode", "paper's model f (Hz)", "converged model f (Hz)", "damping ratio (converged)",
               "largest strain energy (converged)"],
              [[k + 1, _fmt(mp.frequency_hz[a], 5), _fmt(mc.frequency_hz[b], 5), _fmt(mc.damping_ratio[b], 3),
                mc.dominant(b)] for k, (a, b) in enumerate(zip(mp.flexible[:n], mc.flexible[:n]))])
    sweep = mode_sweep(converged, "joint2", np.radians(np.arange(-90.0, 91.0, 15.0)), count=n)
    figs = plots.mode_sweep_figure(sweep, out / "modes-joint2")
    csv = atomic.write_text(out / "modes-joint2.csv", "\n".join(
        ["joint2_deg," + ",".join(f"f{k + 1}_hz" for k in range(n))] +
        [f"{np.degrees(a):.6g}," + ",".join(f"{x:.10g}" for x in f) for a, f in zip(sweep.angles, sweep.frequency_hz)])
        + "\n")
    rep.p(f"How they move as joint 2 turns from -90 to 90 deg (converged model): `{figs[0].name}`, `{csv.name}`.")
    log("system modes: done")
    return [*figs, csv]


def claims_section(rep, ds41, ref41, ds42, ds43, amplitude, period, control_dt):
    """The table "Qualitative claims of §4": each claim checked (app/claims.py) on both models."""
    res = {m: cl.evaluate(ds41[m], ref41, ds42[m], ds43[m], amplitude, period, control_dt) for m in ("paper", "converged")}
    rep.p("Each claim of the paper's §4 as a check with a stated criterion (app/claims.py), computed from the runs "
          "above: the paper's model (the `paper` preset as is) and the converged model (Craig-Bampton basis, "
          "geometric stiffening, 3 fixed-interface modes per plane). **yes / partly / no**: whether the run shows what the "
          "paper says, by the criterion; the numbers after it are the measured ones. §4.3 uses the paper's "
          "controller (`paper-controller`, `paper-controller-converged`).")
    rep.p()
    rows = []
    for cid, sec, quote, crit in cl.CLAIMS:
        cp, cc = res["paper"][0][cid], res["converged"][0][cid]
        rows.append([f"{sec} \"{quote}\"", crit, cp.cell(), cc.cell(),
                     why(cid, cp, cc, res["paper"][1], res["converged"][1])])
    rep.table(["claim (paper)", "criterion", "paper's model", "converged model", "why"], rows)
    return res


def why(cid, cp, cc, ep, ec) -> str:
    """The reason for the verdicts, with the numbers that support it. The text is chosen by the
    verdicts (and says which model it concerns); the numbers are those of the runs."""
    both = cp.verdict == cc.verdict
    if cid == "agree":
        head = ""
    elif cp.verdict == cl.YES and cc.verdict == cl.YES:
        head = "Reproduced by both models."
    elif both:
        head = f"Same verdict ({cp.verdict}) for both models: the link model does not decide it."
    else:
        head = f"The link model decides it (paper's model: {cp.verdict}, converged: {cc.verdict})."
    r = _WHY.get(cid)  # the reasons below explain a claim that is not (fully) reproduced
    text = head if r is None or (cp.verdict == cl.YES and cc.verdict == cl.YES and cid != "agree") else \
        head + " " + r(cp, cc, ep, ec)
    if cid in _TRACKING and ec["max_err_43_deg"] > 1.0:
        text += (f" **The converged model's verdict says little here:** the paper's controller does not track it "
                 f"(largest joint error {ec['max_err_43_deg']:.3g} deg, against {ep['max_err_43_deg']:.3g} deg with "
                 "the paper's model).")
    return text


_TRACKING = ("overshoot", "deviates", "arrives", "friction-6", "intense", "suppressed")


def _why_agree(cp, cc, ep, ec):
    note = ("The converged run stops early (its failure is in §4.1 above), so it is compared only "
            "up to there. " if "only" in cc.measured else "")
    if cp.verdict == cl.YES:
        return "The reference is a segmented-beam chain, not ADAMS." + note
    return note + ("The paper's model is not converged: one clamped-free mode per plane represents the outboard arm's "
            "inertia at the link tip poorly (its lowest flexible frequency is 19 % high, tests/test_crosscheck.py) "
            "and the linear modal body has no geometric stiffening; the converged basis with stiffening agrees. "
            "The paper's agreement with ADAMS cannot be checked on our data (its Tables 1-2 are reconstructed, "
            "docs/theory.md §8 (h)).")


def _why_lag(cp, cc, ep, ec):
    return (f"With friction the joints move differently from the ideal ones (largest difference "
            f"{cl._list(ep['lag_rel_42'], 2)} of the motion, paper's model) and their excursion is "
            f"{cl._list(ep['excursion_42'], 2)} of the ideal one, but the motion is not delayed in time: Coulomb "
            f"friction here changes how far the joints go, not when. Whether the paper's 'lags behind' means a delay "
            f"or a smaller motion its text does not say.")


def _ratio_why(e):
    r = e["ratio_42"]
    low = [k + 1 for k in (3, 4, 5) if r[k] < 0.3]
    return (f"max friction / max drive is {cl._list(r, 3)}: " +
            (f"joint(s) {', '.join(map(str, low))} carry little friction for their drive — the friction load follows "
             "the reaction loads on each axis and the friction arms, pin radii and bending arms of the reconstructed "
             "Table 2 (docs/theory.md §8 (h))." if low else "as the paper says."))


def _why_hyst(cp, cc, ep, ec):
    return ("The index is about max friction / drive amplitude (the loop's width): " + _ratio_why(ep)
            + f" Joint 6's friction exceeds its drive, yet it is stuck in {100 * ep['stuck_6_42']:.0f} % of the "
            f"samples (converged {100 * ec['stuck_6_42']:.0f} %): the wrist's motion drags it.")


def _why_ratio(cp, cc, ep, ec):
    return _ratio_why(ep)


def _why_more(cp, cc, ep, ec):
    r = ep["lag_rel_42"]
    return (f"Friction lag / motion (paper's model) {cl._list(r, 2)}: the 100 N m joints are less affected than the "
            f"1 N m ones on average, but joint 1 ({r[0]:.2f}) overlaps them, and joint 6 (0.1 N m, {r[5]:.2f}) is less "
            f"affected than joints 4-5: its friction is {ep['ratio_42'][5]:.2g} x its own drive, so it moves with the "
            f"wrist's reaction loads rather than with its drive, and 'especially in Joint 6' does not follow.")


def _why_burr(cp, cc, ep, ec):
    return (f"Above 2 Hz, the deflections of joints 4-6 all ring alike (fractions {cl._list(cp.values['index'][3:], 2)}, "
            f"joints 1-3 {cl._list(cp.values['index'][:3], 2)}): the burr is there, but in the whole wrist, not in "
            f"joint 6 alone; joints 4-5 (200 N m/rad) are as soft for their light rotors as joint 6. " + f"The paper blames the friction torque's high-frequency fluctuation: its fraction above 2 Hz at joint 6 "
            f"is {ep['hf_friction_42'][5]:.3g} (paper's model) and {ec['hf_friction_42'][5]:.3g} (converged). "
            f"Joint 6 (stiffness 50 N m/rad, rotor 0.2 kg m^2 of the reconstructed Table 2) carries only link 4 "
            f"(about 0.33 kg m^2 about the joint): it rings at 2-3 Hz, and how much depends on those "
            f"reconstructed values (docs/theory.md §8 (h)).")


def _why_deviates(cp, cc, ep, ec):
    return (f"The error equation (106) is driven only by F_f(t) - F_f(t - dt) (dt = the 0.05 s control cycle): "
            f"at joint 6 this is at most {ep['eq106_residual_6']:.3g} of its largest control torque (paper's model; "
            f"converged {ec['eq106_residual_6']:.3g}), since Coulomb friction keeps its sign along the monotonic "
            f"quintic and its load changes slowly, and the controller's model is the plant's own (exact). So the "
            f"compensation removes the friction and joint 6 tracks as well as the others. The paper's deviation needs "
            f"a friction torque fluctuating at high frequency (its Fig. 15) from an intensely vibrating joint 6 (its "
            f"Fig. 14): here the fraction of joint 6's friction torque above 1 Hz is {ep['hf_friction_43'][5]:.3g} "
            f"(converged {ec['hf_friction_43'][5]:.3g}) and its largest deflection "
            f"{ep['max_defl_43_deg'][5]:.3g} deg. Whether joint 6 vibrates that much depends on its stiffness, "
            f"damping and friction arms, which are reconstructed (docs/theory.md §8 (h)); the link model "
            f"(converged or not) does not change joint 6.")


def _why_f6(cp, cc, ep, ec):
    return ("The ratio is set by joint 6's friction parameters (mu, friction arm, pin radius of the reconstructed "
            "Table 2) against the torque the slow quintic needs (link 4 is light); docs/theory.md §8 (h).")


def _why_intense(cp, cc, ep, ec):
    return (f"The paper's controller also feeds back the joint deflections and link modes (Kp = 10, Kd = 1 on "
            f"them), which damps them all; joint 6's largest deflection is {ep['max_defl_43_deg'][5]:.3g} deg "
            f"(paper's model) against {ep['max_defl_43_deg'][:5].max():.3g} deg at most in joints 1-5. Its "
            f"vibration needs a fluctuating friction torque (above 1 Hz fraction {ep['hf_friction_43'][5]:.3g}), "
            f"which the reconstructed joint data do not produce.")


_WHY = {"agree": _why_agree, "lag": _why_lag, "ratio": _why_ratio, "more-drive": _why_more, "hysteresis": _why_hyst, "burr": _why_burr, "deviates": _why_deviates,
        "friction-6": _why_f6, "intense": _why_intense}


def _crosschecks(r41, ds41, segments, rep, timing, log):
    """§4.1 again by independent engines: rigid links in flexspace and Pinocchio, and the
    flexible links against a segmented-beam Pinocchio model."""
    from flexspace.app import crosscheck
    from flexspace.simulation.driver import simulate, stop_if_interrupted

    sc = r41.scenario
    data = rigid_links(r41.robot_dict)
    rigid = scenario.robot_from_dict(data, "paper, rigid links")
    u = rigid.joint_actuation() @ np.asarray(sc.spec.inputs.joint_torques, float)
    it = sc.spec.integrator
    t0 = time.perf_counter()
    fs_rigid = simulate(rigid, sc.spec.duration, inputs=u, dt=it.dt, sample_dt=it.sample_dt, friction="off")
    stop_if_interrupted(fs_rigid, "the rigid cross-check run")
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
