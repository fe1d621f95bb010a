"""Command line: ``flexspace run | demo | plot | view | sweep | info | check | modes | linearize | fit | export | import-urdf | warmup``.

User errors print one line and exit with status 2; a run that fails numerically exits 3; Ctrl-C
exits 130 after saving what was computed; ``--debug`` shows the traceback. docs/errors.md.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
import traceback
from pathlib import Path

import numpy as np

from flexspace.errors import ModelError
from flexspace.model.schema import MAX_ANGLE_DEG as MAX_POSE_DEG  # ten turns
from flexspace.model.schema import control_character


class Progress:
    """A text progress bar on stderr for runs longer than a second."""

    def __init__(self, name, stream=sys.stderr, counting: str | None = None):
        """``counting``: what the bar counts (e.g. "poses"), instead of simulated seconds."""
        self.name, self.stream, self.t0, self.shown = name, stream, time.perf_counter(), False
        self.last = 0.0
        self.counting = counting

    def __call__(self, t, t_end):
        now = time.perf_counter()
        if t < t_end and (now - self.t0 < 1.0 or now - self.last < 0.25):
            return  # only runs longer than a second, at most 4 updates a second
        self.last = now
        frac = min(1.0, t / t_end)
        bar = "#" * int(30 * frac)
        where = f"{int(t)} of {int(t_end)} {self.counting}" if self.counting else f"t = {t:6.2f} s"
        self.stream.write(f"\r{self.name:<28} [{bar:<30}] {100 * frac:5.1f}%  {where}")
        self.shown = True
        if frac >= 1.0:
            self.stream.write("\n")
            self.shown = False
        self.stream.flush()

    def finish(self):
        """End the bar's line when the run stopped before the end (failed, interrupted)."""
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()
            self.shown = False


def _robot(name: str, overlay=None):
    from flexspace.robot import preset

    p = Path(name)
    if overlay is not None or p.suffix.lower() in (".toml", ".urdf") or p.exists() or "/" in name:
        return _quiet_load(p, overlay)
    _not_a_robot_name(name)
    return preset(name)


def _not_a_robot_name(name: str) -> None:
    """ModelError when ``name`` (given where a robot goes) is a packaged scenario or sweep, not a preset."""
    from importlib import resources

    from flexspace.io.scenario import packaged_scenarios

    if name in packaged_scenarios():
        raise ModelError(f"{name}: a packaged scenario, not a robot (the robot of a scenario is its 'robot' key; "
                         "for this command give a preset robot name, e.g. paper, or a robot file)")
    if (resources.files("flexspace") / "sweeps" / f"{name}.toml").is_file():
        raise ModelError(f"{name}: a packaged sweep, not a robot (run it with flexspace sweep {name})")


def _quiet_load(p, overlay=None):
    """load_robot with a URDF import's notes on stderr (one line each) instead of its UserWarning."""
    import warnings

    from flexspace.robot import load_robot

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        robot = load_robot(p, overlay)
    for n in robot.description.notes:
        print(f"note: {n}", file=sys.stderr)
    return robot


def cmd_run(args) -> int:
    from flexspace.io import atomic, plots, results, scenario

    sc = scenario.load_scenario(args.scenario)
    out = Path(args.output)
    variants = sc.spec.variants or [None]
    targets = {}
    for v in variants:  # every output path checked before any run starts
        stem = f"{sc.spec.name}-{v.name if v else 'main'}"
        atomic.safe_name(stem, f"{sc.source}: name/variants")
        targets[v.name if v else "main"] = atomic.inside(out, f"{stem}.nc", f"{sc.source}: name/variants")
    atomic.writable_dir(out)
    inputs = scenario.input_files(sc)
    for p in targets.values():
        if p.is_dir():
            raise atomic.OutputError(f"{p}: cannot write the result there: it is a directory")
        for q in [p] + ([p.with_suffix(".csv")] if args.csv else []):  # never over what the scenario reads
            atomic.not_an_input(q, inputs, f"{sc.source}: the output")
        if p.exists() and not results.is_result_file(p):  # a rerun replaces its own result, nothing else
            raise atomic.OutputError(f"{p}: exists and is not a flexspace result; it is not replaced (move it "
                                     "or choose another -o)")
        other = results.result_source(p) if p.exists() else None
        if other and Path(other) != Path(sc.source).resolve():  # the same name, another scenario file
            raise atomic.OutputError(f"{p}: holds the result of another scenario file ({other}) with the same "
                                     f"name; it is not replaced (choose another -o, or move it)")
        csv = p.with_suffix(".csv")
        if args.csv and csv.exists() and not results.is_result_csv(csv):
            raise atomic.OutputError(f"{csv}: exists and is not a flexspace result CSV; it is not replaced (move "
                                     "it or choose another -o)")
    if not args.no_plots:  # the figures (and the GIF) never over a user's own file, found before any run
        figures = []
        for v in variants:
            stem = f"{sc.spec.name}-{v.name if v else 'main'}"
            figures += plots.figure_files(stem, out) + ([out / f"{stem}-anim.gif"] if sc.spec.animation else [])
        atomic.files_free(figures, "run")
    from flexspace.app.warmup import compile_ahead, compile_outputs
    from flexspace.simulation import ahead

    compile_ahead(sc)  # a cold kernel cache: the run loops compile in a second process during the checks
    try:
        for v in variants:  # every variant's robot, initial state and inputs checked before any run starts
            robot = scenario.prepare(sc, v)[0]
        if ahead.running():  # still compiling the loops there: the result's and the figures' kernels here
            compile_outputs(robot, figures=not args.no_plots)
    except BaseException:
        ahead.stop()
        raise
    if args.no_plots and sc.spec.animation:  # the file asks for the GIF: say it is not made
        print("note: --no-plots: the scenario's animation (animation = true) is not written either")
    from flexspace.app.background import Drawing

    with Drawing() as drawing:  # a variant's figures drawn in a second process while the next one runs
        code = _run_variants(sc, variants, targets, out, args, drawing)
        for gif in drawing.finish():
            if gif:
                print(f"  animation: {gif}")
    return code


def _draw_result(ds, out, robot, gif):
    """The figures of one result, and its GIF if ``robot`` is given (then its path)."""
    from flexspace.io import plots

    plots.plot_result(ds, out)
    return plots.animate(robot, ds, gif) if robot is not None else None


def _run_variants(sc, variants, targets, out, args, drawing) -> int:
    from flexspace.io import results, scenario
    from flexspace.simulation.driver import CtrlC

    code = 0
    results.preload()  # (their first import after a Ctrl-C delayed its line and file by ~0.6 s)
    for k, v in enumerate(variants):
        name = f"{sc.spec.name} / {v.name if v else 'main'}"
        bar = Progress(name)
        # Ctrl-C from the run's start to its saved file is a flag: the run stops at its next safe point and
        # what it computed is saved, whenever the key comes (also after the run's last step, in its
        # post-processing or while it is written); the plots below stop at once
        with CtrlC() as ctrl_c:
            try:
                run = scenario.run_variant(sc, v, bar)
            finally:
                bar.finish()
            # after a Ctrl-C the file comes within about a second: the momenta are left out if they would take longer
            ds = results.to_dataset(run, momentum_budget=0.3 if run.result.status == "interrupted" else None)
            dest = targets[run.variant]
            if run.result.status != "ok" and dest.exists():  # a rerun cut short does not replace a result
                dest = dest.with_name(f"{dest.stem}-{run.result.status}.nc")
                print(f"flexspace: the run ended {run.result.status}: its samples go to {dest.name}, and the "
                      f"earlier {targets[run.variant].name} stays", file=sys.stderr)
            path, why = results.save_or_rescue(ds, dest)
        if ctrl_c.requested and run.result.status != "interrupted" and not why:
            print(f"{name}: {run.result.status} in {run.wall_time:.2f} s wall -> {path}")
            raise Interrupted(f"interrupted (Ctrl-C) after {name} ended; its result is in {path}")
        if why:
            print(f"flexspace: error: {why}; the result is kept in {path}", file=sys.stderr)
            return 2
        print(f"{name}: {run.result.status} in {run.wall_time:.2f} s wall -> {path}")
        for w in run.result.warnings:  # the model outside its assumptions: said, never a silent ok
            print(f"  warning: {w}", file=sys.stderr)
        if run.result.status == "interrupted":
            raise Interrupted(f"{name} interrupted at t = {run.result.t_reached:.6g} s; the samples computed so "
                              f"far are in {path}")
        if args.csv:
            print(f"  csv: {results.to_csv(ds, path.with_suffix('.csv'))}")
        if not args.no_plots:  # (with the GIF when the scenario asks for it: plot --animate)
            drawing.submit(_draw_result, ds, out, run.robot if sc.spec.animation else None,
                           path.with_name(f"{path.stem}-anim"), more=k + 1 < len(variants))
        if not run.result.ok:
            print(f"  {run.result.message}", file=sys.stderr)
            code = 3
    return code


class Interrupted(KeyboardInterrupt):
    """Ctrl-C after a partial result was saved: the message says where."""


def cmd_demo(args) -> int:
    from flexspace.app.demo import run_demo
    from flexspace.app.warmup import warmup, warm_for

    t0 = time.perf_counter()
    if not warm_for("demo"):  # a cold kernel cache (`make demo` warms it first): its kernels on every core first
        warmup(["demo"])
    report = run_demo(args.output, progress=Progress, crosscheck=not args.no_crosscheck)
    print(f"demo done in {time.perf_counter() - t0:.1f} s: {report}")
    return 0


def cmd_plot(args) -> int:
    from flexspace.io import atomic, plots, results
    from flexspace.io.viewer import MAX_SCALE

    if args.scale is not None and not args.animate:  # it scales the animation's deflections only
        raise ModelError("--scale: the deflection scale of the animation; add --animate, or leave --scale out")
    args.scale = 20.0 if args.scale is None else args.scale
    if not (np.isfinite(args.scale) and 0 <= args.scale <= MAX_SCALE):
        raise ValueError(f"--scale: the deflection scale must be a number in [0, 1e6], not {args.scale:g} (a "
                         "larger one draws the links beyond any axis)")
    ds = results.load_result(args.result)
    robot = None
    if args.animate:  # the embedded robot, and its coordinates against the file's, before anything is written
        from flexspace.io.viewer import robot_of

        robot = robot_of(ds, args.result)
    out = atomic.writable_dir(Path(args.output or Path(args.result).parent))
    atomic.files_free(plots.result_figure_files(ds, out) + ([out / f"{Path(args.result).stem}-anim.gif"]
                                                            if args.animate else []), "plot")
    from flexspace.app.background import Drawing

    with Drawing() as drawing:  # the figures in a second process while this one draws the GIF
        drawing.submit(plots.plot_result, ds, out, more=args.animate)
        gif = [plots.animate(robot, ds, out / f"{Path(args.result).stem}-anim", scale=args.scale)] \
            if args.animate else []
        files = drawing.finish()[0] + gif
    for f in files:
        print(f"wrote {f}")
    return 0


def cmd_view(args) -> int:
    from flexspace.io import viewer

    path = viewer.view(args.result, args.output, scale=args.scale, max_fps=args.fps, names=("--scale", "--fps"))
    print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB; open it in a browser, it works offline)")
    return 0


def _quiet_unraisable(unraisable) -> None:
    """sys.unraisablehook after a sweep's Ctrl-C: the cluster's shutdown complaints are not printed."""


def cmd_sweep(args) -> int:
    from flexspace.app import sweep

    t0 = time.perf_counter()

    def progress(done, failed, left):
        total = done + failed + left
        bar = "#" * int(30 * (done + failed) / max(total, 1))
        sys.stderr.write(f"\rsweep [{bar:<30}] done {done}  failed {failed}  left {left}  "
                         f"({time.perf_counter() - t0:.0f} s)")
        if left == 0:
            sys.stderr.write("\n")
        sys.stderr.flush()

    try:
        rows = sweep.run_sweep(args.sweep, args.output, scheduler=args.scheduler, resume=args.resume,
                               progress=progress, n_workers=args.workers, overwrite=args.overwrite)
    except KeyboardInterrupt:
        # Dask's clean-up of a cluster stopped mid-way (an atexit hook, Client.__del__ after its loop closed)
        # reports "Exception ignored ..." with tracebacks at exit; the index is already written, so the
        # user's line below is the whole story
        sys.unraisablehook = _quiet_unraisable
        import logging

        for name in ("asyncio", "distributed", "tornado"):  # "Task exception was never retrieved: Nanny failed ..."
            logging.getLogger(name).setLevel(logging.CRITICAL + 1)
        sys.stderr.write("\n")
        index = Path(args.output) / "index.csv"
        try:
            done = sum(r["status"] == "ok" for r in sweep.read_index(index).values())
        except ModelError:
            done = 0
        if not (Path(args.output) / "sweep.json").exists():  # before the directory was claimed: nothing ran
            raise Interrupted("sweep interrupted (Ctrl-C) before any run started") from None
        where = f"recorded in {index}" if index.exists() else "no run had finished"
        raise Interrupted(f"sweep interrupted (Ctrl-C): {done} run(s) done, {where}; "
                          f"'flexspace sweep {args.sweep} -o {args.output} --resume' runs the rest") from None
    figs = sweep.summary_figures(args.output)
    ok = sum(r["status"] == "ok" for r in rows.values())
    print(f"sweep: {ok} ok, {len(rows) - ok} failed -> {Path(args.output) / 'index.csv'}; "
          f"{len(figs) // 2} summary figures")
    return 0 if ok == len(rows) else 3


def cmd_info(args) -> int:
    robot = _robot(args.robot, args.overlay)
    d = robot.description
    print(f"{d.spec.name}: {len(robot.bodies)} bodies, nq = {robot.nq}, nv = {robot.nv}, mass {robot.total_mass:.4g} kg")
    for t in d.tree:
        extra = ""
        if t.body.frequencies is not None and t.body.frequencies.size:
            extra = "  clamped modes (Hz): " + ", ".join(f"{f / 2 / np.pi:.3f}" for f in t.body.frequencies)
        print(f"  {t.name:<16} {t.body.kind:<9} m = {t.body.inv.mass:<8.4g}{extra}")
    for j in robot.joints:
        if j.flexible:
            Ir = d.tree[j.motor].motor_inertia
            print(f"  joint {j.name:<8} flexible k = {j.stiffness:g} N m/rad, c = {j.damping:g} N m s/rad, "
                  f"rotor-on-spring {np.sqrt(j.stiffness / Ir) / 2 / np.pi:.2f} Hz")
        else:
            print(f"  joint {j.name:<8} rigid")
    print(f"  friction joints: {', '.join(robot.friction_joint_names) or 'none'}")
    return 0


CONVERGENCE_OPTIONS = {"modes": "1,2,3,4,6", "duration": 1.0, "dt": 1e-4, "torques": None, "basis": None}


def _check_singular(robot, p) -> None:
    """A mass matrix singular at the neutral pose and at a generic one is a model that cannot move
    (ModelError naming the coordinates); singular at the neutral pose only, a singular pose (a wrist
    with collinear axes through massless bodies): a warning, since a run may start elsewhere."""
    try:
        robot._refuse_singular(robot.neutral(), f"{p}: at the neutral pose")
    except ModelError as err:
        q = robot.neutral()
        rng = np.random.default_rng(0)
        for info in robot.joints:  # a generic pose: every joint turned a little
            q[robot.q_labels.index(robot.v_labels[info.motor_v])] = rng.uniform(0.2, 0.5)
        try:
            robot._refuse_singular(q, f"{p}: at a generic pose")
        except ModelError:
            raise err from None
        print(f"  warning: {err} (only there: a singular pose; a run cannot start from it)", file=sys.stderr)


def cmd_check(args) -> int:
    from flexspace.robot import load_robot
    from flexspace.model import read_toml
    from flexspace.io.scenario import load_scenario

    from flexspace.robot import is_urdf
    from flexspace.errors import ModelError
    from flexspace.model.beam import BASES

    p = Path(args.file)
    if not p.exists() and "/" not in args.file and p.suffix.lower() not in (".toml", ".urdf"):
        from flexspace.io.scenario import packaged_scenarios, scenario_path  # a packaged name, as run/info take
        from flexspace.model import preset_path

        from importlib import resources

        packaged_sweep = resources.files("flexspace") / "sweeps" / f"{args.file}.toml"
        try:
            p = (scenario_path(args.file) if args.file in packaged_scenarios() else Path(str(packaged_sweep))
                 if packaged_sweep.is_file() else preset_path(args.file))
        except ModelError:
            raise ModelError(f"{args.file}: file not found (nor a packaged scenario: "
                             f"{', '.join(packaged_scenarios())}; or a preset robot: paper)") from None
    if is_urdf(p) or args.overlay is not None:
        if args.convergence or any(getattr(args, k) is not None for k in CONVERGENCE_OPTIONS):
            raise ModelError(f"{p}: --convergence is for flexspace robot files; write this URDF robot's file first "
                             f"(flexspace import-urdf {p}{' --overlay ' + str(args.overlay) if args.overlay else ''} "
                             f"-o robot.toml) and check that")
        r = _quiet_load(p, args.overlay)
        _check_singular(r, p)
        print(f"{p}: ok (URDF robot '{r.description.spec.name}', {len(r.bodies)} bodies, nv = {r.nv})")
        return 0
    given = [f"--{k}" for k in CONVERGENCE_OPTIONS if getattr(args, k) is not None]
    if given and not args.convergence:
        raise ModelError(f"{given[0]}: an option of --convergence; add --convergence or leave it out")
    if args.basis is not None and args.basis not in BASES:
        raise ModelError(f"--basis: one of {', '.join(BASES)}, not {args.basis!r}")
    if p.suffix.lower() in (".csv", ".tsv", ".txt"):
        raise ModelError(f"{p}: a CSV file (a torque or motion table, a record), not a robot, scenario or sweep file; "
                         "check the scenario that reads it (flexspace check SCENARIO.toml)")
    data, _ = read_toml(p)
    if args.convergence and not ("bodies" in data or "joints" in data):
        raise ModelError(f"{p}: --convergence is for robot files (it runs the robot at increasing mode counts)")
    if "parameters" in data and "scenario" in data:  # a sweep file
        from flexspace.app import sweep

        sw, _ = sweep.load_sweep(p)
        n = sweep.validate_sweep(sw, p)
        print(f"{p}: ok (sweep '{sw.name}', {n} run(s))")
        return 0
    if "bodies" not in data and ("links" in data or "lock" in data or isinstance(data.get("joints"), dict)
                                 or isinstance(data.get("base"), str)):  # (a robot file's stray key: its own error)
        raise ModelError(f"{p}: a URDF overlay (its links and joints are tables by name), not a robot file; check it "
                         f"with its URDF: flexspace check ROBOT.urdf --overlay {p}")
    if "bodies" in data or "joints" in data:
        r = load_robot(p)
        _check_singular(r, p)
        ok = f"{p}: ok (robot '{r.description.spec.name}', {len(r.bodies)} bodies, nv = {r.nv})"
        if args.convergence:  # its options are checked first: no "ok" line above an error
            return _convergence(p, data, args, r, ok)
        print(ok)
    else:
        sc = load_scenario(p)
        from flexspace.io.scenario import prepare

        for v in sc.spec.variants or [None]:
            prepare(sc, v)
        print(f"{p}: ok (scenario '{sc.spec.name}', {len(sc.spec.variants) or 1} run(s))")
    return 0


def _convergence(path: Path, data: dict, args, robot=None, ok: str = "") -> int:
    """``check ROBOT --convergence``: the robot's run at increasing mode counts (analysis/convergence.py)."""
    import numpy as np

    from flexspace.analysis.convergence import mode_convergence, robot_inputs
    from flexspace.errors import ModelError

    def numbers(text, what, kind=float):
        try:
            out = [_number(x, kind) for x in text.split(",")]
        except ValueError:
            out = [float("nan")]
        if not all(np.isfinite(out)) or (kind is int and (len(out) < 2 or min(out) < 1 or len(set(out)) < len(out))):
            raise ModelError(f"{what}: {text!r} is not a comma-separated list of " + (
                "at least two different mode counts, each an integer >= 1" if kind is int else "finite numbers")) from None
        return out

    for k, default in CONVERGENCE_OPTIONS.items():
        if getattr(args, k) is None:
            setattr(args, k, default)
    for name, x in (("--duration", args.duration), ("--dt", args.dt)):
        if not (np.isfinite(x) and x > 0):
            raise ModelError(f"{name}: must be a finite time > 0 s, got {x}")
    if args.dt > args.duration:
        raise ModelError(f"--dt: {args.dt:g} s is longer than --duration ({args.duration:g} s): no step would be taken")
    from flexspace.simulation.driver import check_timing

    check_timing(args.duration, args.dt, args.dt, names=("--duration", "--dt", "--dt"))  # named as the options
    torques = np.array(numbers(args.torques, "--torques")) if args.torques is not None else None

    @robot_inputs
    def inputs(robot):
        tau = np.ones(len(robot.joints)) if torques is None else torques
        if tau.size != len(robot.joints):
            raise ModelError(f"--torques: {tau.size} values for {len(robot.joints)} joints")
        return robot.joint_actuation() @ tau

    counts = numbers(args.modes, "--modes", int)
    from flexspace.model.beam import MAX_MODES_PER_PLANE

    if max(counts) > MAX_MODES_PER_PLANE:  # the robot file's own limit, named by the option that gave it
        raise ModelError(f"--modes: {max(counts)} modes per plane is more than a beam gives ({MAX_MODES_PER_PLANE}: "
                         "Euler-Bernoulli theory is not valid that high); give counts from 1 to "
                         f"{MAX_MODES_PER_PLANE}")
    if robot is not None and torques is not None and torques.size != len(robot.joints):
        raise ModelError(f"--torques: {torques.size} values for {len(robot.joints)} joints")
    if ok:
        print(ok)
    n = max(1, round(args.duration / args.dt))  # about 200 samples, every a whole number of steps dividing the run
    every = max(d for d in range(1, max(1, n // 200) + 1) if n % d == 0)
    study = mode_convergence(data, counts, t_end=args.duration, source=str(path), inputs=inputs, dt=args.dt,
                             sample_dt=every * args.dt, friction="off", basis=args.basis)
    print(f"mode convergence of {path}: constant joint torques {[float(x) for x in torques] if torques is not None else 'of 1 N m'} "
          f"for {args.duration:g} s, friction off; changes against {counts[-1]} modes per plane"
          + (f"; every beam's basis {args.basis}" if args.basis else ""))
    print(study.table())
    for m in study.messages:
        print(f"  warning: {m}", file=sys.stderr)
    if study.failed:  # a failed run's changes say nothing about convergence
        print(f"flexspace: error: the runs with {', '.join(map(str, study.failed))} modes per plane failed; the "
              "table compares only the samples before", file=sys.stderr)
        return 3
    return 0




_INTEGER = re.compile(r"^[+-]?[0-9]+$")


def _number(text: str, kind=float):
    """``text`` as a number written as a CSV or TOML file writes it (the one rule of numbers on the command
    line: digits, '.', an exponent; 'nan'/'inf' are read for the finite checks to name). ValueError for
    anything else: Python's float() and int() read '1_0' as 10, which a file's number rule refuses."""
    from flexspace.io.scenario import _float

    t = text.strip()
    if kind is int:
        if not _INTEGER.match(t):
            raise ValueError(f"not an integer: {text!r}")
        return int(t)
    return _float(t)


def _number_arg(kind):
    def parse(text):
        try:
            return _number(text, kind)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not {'an integer' if kind is int else 'a number'} as a file writes it (digits"
                f"{'' if kind is int else ', a point, an exponent: 0.5, 1e-3'}; '1_0' and '0x10' are not read)") from None
    parse.__name__ = kind.__name__
    return parse


_float_arg, _int_arg = _number_arg(float), _number_arg(int)


def _degrees_list(text: str, what: str) -> dict:
    """``name=deg,name=deg`` -> {name: rad}; one-line ModelError naming ``what``."""
    from flexspace.errors import ModelError

    out = {}
    items = [t.strip() for t in (text or "").split(",") if t.strip()]
    if text is not None and not items:  # --at "," (or "$POSE" unset): not the zero pose without a word
        raise ModelError(f"{what}: {text!r} names no joint; give JOINT=DEGREES,..., or leave {what} out for the "
                         "zero pose")
    for item in items:
        name, eq, value = item.partition("=")
        try:
            x = _number(value)
        except ValueError:
            x = float("nan")
        if not eq or not name or not np.isfinite(x):
            raise ModelError(f"{what}: {item!r} is not JOINT=DEGREES with a finite number")
        if name.strip() in out:  # the last would win silently
            raise ModelError(f"{what}: joint '{name.strip()}' is given twice")
        if abs(x) > MAX_POSE_DEG:
            raise ModelError(f"{what}: {item!r}: {x:g} degrees is more than {MAX_POSE_DEG:g} (ten turns); "
                             "give the pose angle within +-3600")
        out[name.strip()] = np.radians(x)
    return out


def _sweep_range(text: str):
    """``joint=start:stop:step`` (degrees, stop included) -> (joint, angles in rad)."""
    from flexspace.errors import ModelError

    name, eq, rng = text.partition("=")
    parts = rng.split(":")
    try:
        a, b, h = (_number(x) for x in parts)
    except ValueError:
        a = b = h = float("nan")
    if not eq or not name or len(parts) != 3 or not np.all(np.isfinite([a, b, h])) or h <= 0 or b < a:
        raise ModelError(f"--sweep: {text!r} is not JOINT=START:STOP:STEP in degrees (finite, STEP > 0, STOP >= START)")
    if max(abs(a), abs(b)) > MAX_POSE_DEG:
        raise ModelError(f"--sweep: {text!r}: the range goes beyond {MAX_POSE_DEG:g} degrees (ten turns)")
    n = int(np.floor((b - a) / h + 1e-9)) + 1
    if n > 2000:
        raise ModelError(f"--sweep: {n} poses; at most 2000")
    if n < 2:  # one pose is --at: its 'how the modes move' table and figure would hold one point
        raise ModelError(f"--sweep: {text!r} gives one pose ({a:g} deg); a sweep needs two or more (STOP above START, "
                         "STEP at most STOP - START), or give the pose with --at")
    return name.strip(), np.radians(a + h * np.arange(n))


def _pose(pose, robot, at: dict, option: str, q=None):
    """analysis.modes.pose, its errors (an unknown joint) named by the option that gave the angles."""
    try:
        return pose(robot, at) if q is None else pose(robot, at, q)
    except ModelError as err:
        raise ModelError(f"{option}: {err}") from None


def cmd_modes(args) -> int:
    from flexspace.analysis.modes import mode_sweep, pose, system_modes
    from flexspace.errors import ModelError
    from flexspace.io import atomic, plots

    robot = _robot(args.robot)
    args.count_given = args.count is not None
    args.count = 10 if args.count is None else args.count
    if args.count < 1:
        raise ValueError(f"--count: must be at least 1, got {args.count}")
    at = _degrees_list(args.at, "--at")
    sweep = _sweep_range(args.sweep_range) if args.sweep_range is not None else None
    if sweep and sweep[0] in at:  # the sweep sets that joint at every pose: the --at value would be dropped
        raise ModelError(f"--at {sweep[0]}=...: that joint is the one --sweep moves; give it in one place")
    q = _pose(pose, robot, at, "--at")  # (a bad joint before -o is made)
    if sweep:  # the sweep's joint checked before any file is written
        _pose(pose, robot, {sweep[0]: sweep[1][0]}, "--sweep", q)
    out = atomic.writable_dir(args.output)  # checked before anything is computed
    names = ["modes.md", "modes.csv"] + ([f"modes-{sweep[0]}{e}" for e in (".md", ".csv", ".png", ".pdf")] if sweep else [])
    atomic.files_free([out / n for n in names], "modes")
    sm = system_modes(robot, q, joints=args.joints)
    if sm.flexible.size == 0:
        raise ModelError(f"{args.robot}: the robot has no flexible modes (drives {args.joints}): only the rigid-body "
                         "modes, which are not tabulated; give it flexible joints or links")
    if args.count > sm.flexible.size:
        if args.count_given:
            raise ValueError(f"--count: {args.count} modes asked, the robot has {sm.flexible.size} flexible modes "
                             f"(drives {args.joints})")
        args.count = int(sm.flexible.size)  # the default: as many as there are, up to 10
    where = ", ".join(f"{k} = {np.degrees(v):g} deg" for k, v in at.items()) or "zero configuration"
    text = f"# System modes of {robot.description.spec.name} at {where} (drives {args.joints})\n\n{sm.table(args.count)}\n"
    print(text)
    atomic.write_text(out / "modes.md", text)
    rows = ["mode,frequency_hz,damped_frequency_hz,damping_ratio,largest_strain_energy"]
    for n, k in enumerate(sm.flexible[:args.count], 1):
        rows.append(f"{n},{sm.frequency_hz[k]:.10g},{sm.damped_omega[k] / 2 / np.pi:.10g},"
                    f"{sm.damping_ratio[k]:.6g},{sm.dominant(k)}")
    atomic.write_text(out / "modes.csv", "\n".join(rows) + "\n")
    written = [out / "modes.md", out / "modes.csv"]
    if sweep:
        joint, angles = sweep
        bar = Progress(f"modes --sweep {joint}", counting="poses")
        try:
            ms = mode_sweep(robot, joint, angles, count=args.count, q=q, joints=args.joints, progress=bar)
        finally:
            bar.finish()
        name = atomic.safe_name(f"modes-{joint}", "--sweep")
        atomic.write_text(out / f"{name}.md", f"# Modes as {joint} moves\n\n{ms.table()}\n")
        head = f"{joint}_deg," + ",".join(f"f{k + 1}_hz" for k in range(args.count))
        lines = [head] + [f"{np.degrees(a):.6g}," + ",".join(f"{x:.10g}" for x in f)
                          for a, f in zip(ms.angles, ms.frequency_hz)]
        atomic.write_text(out / f"{name}.csv", "\n".join(lines) + "\n")
        written += [out / f"{name}.md", out / f"{name}.csv", *plots.mode_sweep_figure(ms, out / name)]
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def cmd_linearize(args) -> int:
    """``flexspace linearize ROBOT``: A, B, C, D about a pose at rest (or a given state), the
    poles, and Bode figures (docs/linearization.md)."""
    from flexspace.analysis.linearize import linearize
    from flexspace.analysis.modes import pose
    from flexspace.io import atomic, plots

    robot = _robot(args.robot)
    if args.friction == "on" and robot.model.fr_body.size == 0:  # named as given, before any work
        raise ModelError(f"--friction on: {args.robot} has no friction joints (no joint has a friction table); "
                         "leave --friction out")
    at = _degrees_list(args.at, "--at")
    inputs = "drives" if args.inputs == ["drives"] else args.inputs
    given = [f"--{k}" for k in ("fmin", "fmax") if getattr(args, k) is not None]
    args.fmin = 0.01 if args.fmin is None else args.fmin
    args.fmax = 100.0 if args.fmax is None else args.fmax
    for name, x in (("--fmin", args.fmin), ("--fmax", args.fmax)):
        if not (np.isfinite(x) and 1e-6 <= x <= 1e9):  # beyond, the figure's axes overflow
            raise ValueError(f"{name}: must be a frequency from 1e-6 to 1e9 Hz, got {x:g}")
    if args.fmax <= args.fmin:
        raise ValueError(f"--fmax ({args.fmax} Hz) must be above --fmin ({args.fmin} Hz)")
    twice = next((b for k, b in enumerate(args.bode or []) if b in args.bode[:k]), None)
    if twice is not None:  # the same figure panel twice
        raise ModelError(f"--bode: {twice!r} is given twice; give each pair once")
    drawn = bool(args.bode) if args.bode is not None else (inputs == "drives" and "joint_angles" in args.outputs)
    if given and not drawn:  # the range of Bode figures that are not drawn (checked before anything is computed)
        raise ModelError(f"{given[0]}: the frequency range of the Bode figures, and none is drawn ("
                         + ("--bode without pairs" if args.bode is not None else "no drive-to-angle pair: give --bode "
                            "INPUT:OUTPUT") + "); leave it out or give --bode pairs")
    q0 = _pose(pose, robot, at, "--at")
    out = atomic.writable_dir(args.output)
    atomic.files_free([out / n for n in ("linear_model.npz", "linear_model.md", "bode.png", "bode.pdf")], "linearize")
    try:
        lm = linearize(robot, q0, friction=args.friction, inputs=inputs, outputs=args.outputs)
    except ModelError as err:  # the API's arguments named as the command line spells them (issue 17, probe 7)
        raise ModelError(re.sub(r"^linearize: (inputs|outputs)( must be|:)", r"--\1\2", str(err), count=1)) from None
    pairs = []
    for item in args.bode or []:
        a, colon, b = item.partition(":")
        if not colon or a not in lm.input_labels or b not in lm.output_labels:
            raise ValueError(f"--bode: {item!r} is not INPUT:OUTPUT with an input of {lm.input_labels} and an "
                             f"output of {lm.output_labels}")
        pairs.append((f"{a} -> {b}", lm.output_labels.index(b), lm.input_labels.index(a)))
    if not pairs and args.bode is None and inputs == "drives" and "joint_angles" in args.outputs:
        pairs = [(f"{j.name} drive -> angle", lm.output_labels.index(f"{j.name}.angle"), k)
                 for k, j in enumerate(robot.joints)]
    with atomic.atomic_write(out / "linear_model.npz", "wb") as f:
        np.savez(f, A=lm.A, B=lm.B, C=lm.C, D=lm.D, state_labels=np.array(lm.state_labels),
                 input_labels=np.array(lm.input_labels), output_labels=np.array(lm.output_labels),
                 q0=lm.q0, v0=lm.v0, u0=lm.u0)
    lam = np.linalg.eigvals(lm.A)
    osc = sorted((abs(x), -x.real / abs(x)) for x in lam if x.imag > 1e-9 * max(1.0, abs(x)))
    where = ", ".join(f"{k} = {np.degrees(v):g} deg" for k, v in at.items()) or "zero configuration"
    rows = [f"# Linear model of {robot.description.spec.name} at {where} (friction {args.friction})", "",
            f"{lm.A.shape[0]} states, {lm.B.shape[1]} inputs, {lm.C.shape[0]} outputs; "
            f"{'exact to round-off' if lm.exact else f'differenced blocks, estimated error {lm.error_estimate:.1e} of their largest entry'}; "
            f"{lm.evaluations} evaluations of the dynamics.", "",
            "| pole pair | f (Hz) | damping ratio |", "|---|---|---|"]
    rows += [f"| {k} | {w / 2 / np.pi:.6g} | {z:.4g} |" for k, (w, z) in enumerate(osc, 1)]
    n_zero = int(np.sum(np.abs(lam) <= 1e-9 * np.abs(lam).max()))
    rows += ["", f"{n_zero} eigenvalues at zero: {n_zero // 2} rigid-body motions (the free base, and the drives, "
             "which the linear model leaves free), each a double zero."] + lm.notes
    text = "\n".join(rows) + "\n"
    print(text)
    atomic.write_text(out / "linear_model.md", text)
    written = [out / "linear_model.npz", out / "linear_model.md"]
    if pairs:
        omega = 2 * np.pi * np.logspace(np.log10(args.fmin), np.log10(args.fmax), 600)
        written += plots.bode_figure(omega, lm.frequency_response(omega), pairs, out / "bode",
                                     title=f"Frequency response of {robot.description.spec.name} at {where}")
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def cmd_fit(args) -> int:
    """``flexspace fit ROBOT RECORD --param KEY ...``: identification by least squares over
    simulations (docs/identification.md)."""
    from flexspace.analysis.identify import (check_bounds, check_budget, check_friction, check_keys,
                                             check_parameters, check_step, fit)
    from flexspace.io import atomic, plots
    from flexspace.io.records import load_record
    from flexspace.model import preset_path, read_toml

    p = Path(args.robot)
    from flexspace.robot import is_urdf

    if p.suffix.lower() == ".urdf" or (p.is_file() and is_urdf(p)):
        raise ValueError(f"fit: {args.robot}: give a TOML robot file (`flexspace import-urdf` writes one from a URDF)")
    named = p.suffix.lower() == ".toml" or p.exists() or "/" in args.robot
    if not named:
        _not_a_robot_name(args.robot)
    path = p if named else preset_path(args.robot)
    for name in ("fit.md", "fit.csv", "fit.png", "fit.pdf"):  # the record may sit in the output directory
        atomic.not_an_input(Path(args.output) / name, [args.record, path], "fit -o")
    data = read_toml(path)[0]
    robot = _robot(args.robot)
    if not args.param:
        raise ValueError("fit: give at least one --param KEY (e.g. --param joints.*.friction.mu)")
    try:  # the API's argument names in its messages, named as the command line spells them
        check_parameters(args.param, args.friction)  # before -o is made: a refused --param leaves nothing behind
        check_keys(data, args.param, str(path))
        check_friction(robot, args.friction, "--friction")
        check_budget(args.max_simulations, len(args.param), "--max-simulations")
        record = load_record(args.record, [j.name for j in robot.joints])
        check_bounds(tuple(args.bounds))  # (fit checks them too: here before -o is made)
        if np.isfinite(args.dt) and args.dt > 0:
            check_step(record, args.dt)
        out = atomic.writable_dir(args.output)
        atomic.files_free([out / n for n in ("fit.md", "fit.csv", "fit.png", "fit.pdf")], "fit")
        res = fit(data, record, args.param, friction=args.friction, dt=args.dt, source=str(path),
                  bounds=(args.bounds[0], args.bounds[1]), max_simulations=args.max_simulations, base_dir=path.parent,
                  method=args.method)
    except ModelError as err:
        raise type(err)(_fit_options(str(err))) from None
    text = f"# Fit of {robot.description.spec.name} to {args.record}\n\n{res.table()}\n"
    print(text)
    atomic.write_text(out / "fit.md", text)
    rows = ["parameter,factor,relative_standard_error"] + [f"{p},{f:.10g},{s:.6g}" for p, f, s in
                                                           zip(res.parameters, res.factors, res.std)]
    atomic.write_text(out / "fit.csv", "\n".join(rows) + "\n")
    t = record.t
    series = [("measured", t, np.degrees(record.joint_angles), "k."), ("file's values", t, np.degrees(res.nominal), "C1--"),
              ("fitted", t, np.degrees(res.fitted), "C0-")]
    figs = plots.joint_panels(series, "joint angle (deg)", f"Fit of {robot.description.spec.name}", out / "fit",
                              n_panels=len(robot.joints), panel_names=list(record.joints))
    print("wrote " + ", ".join(str(x) for x in [out / "fit.md", out / "fit.csv", *figs]))
    loose = [p for p, sd in zip(res.parameters, res.std) if not np.isfinite(sd)]
    if loose:  # written (nothing lost), but not an identification: say so and exit 3
        print(f"flexspace: error: the record does not determine {', '.join(loose)} (no finite standard error); "
              "give a record that excites it, or fit fewer parameters", file=sys.stderr)
        return 3
    return 0


# fit()'s messages name its arguments; the command line's options are named so (issue 17, probe 6)
_FIT_OPTIONS = [(r"^fit: bounds:? (must be )?", "--bounds: must be "), (r"^fit: the record's sampling (.*) dt = ",
                r"--dt: the record's sampling \1 --dt = "), (r"^fit: dt must be", "--dt: must be"),
                (r"^fit: parameters? ", "--param "), (r"^([^:]+): parameter '", r"\1: --param '"),
                (r"^fit: max_simulations", "--max-simulations"),
                (r"^fit: friction", "--friction")]


def _fit_options(msg: str) -> str:
    for pattern, repl in _FIT_OPTIONS:
        new = re.sub(pattern, repl, msg, count=1)
        if new != msg:
            return new
    return msg


def cmd_export(args) -> int:
    """``flexspace export ROBOT -f urdf|mjcf -o FILE [--rotors merged|separate]`` (docs/export.md)."""
    import warnings

    from flexspace.errors import OutputError
    from flexspace.io.atomic import not_an_input
    from flexspace.io.export import ExportWarning, export

    not_an_input(args.output, [args.robot], "export -o")  # before anything is read
    robot = _robot(args.robot)
    if args.rotors is not None and not any(j.flexible for j in robot.joints):
        # it chooses how flexible (Spong) joints are written; without any, both values write the same file
        raise ModelError(f"--rotors {args.rotors}: {args.robot} has no flexible joints, so there are no rotors on "
                         "springs to keep separate or merge (both write the same file); leave --rotors out")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ExportWarning)
        try:
            path = export(robot, args.output, args.format, args.rotors or "separate", overwrite=args.overwrite)
        except OutputError as err:  # the API's opt-in, named as the command line spells it
            raise OutputError(str(err).replace("overwrite=True to replace it", "--overwrite to replace it")) from None
        except ModelError as err:  # the API's format argument is the command line's -f
            msg = str(err).replace("give format='urdf' or 'mjcf'", "give -f urdf or -f mjcf")
            raise ModelError(re.sub(r", but the format is (URDF|MJCF);", lambda m: f", but the format is {m[1]} (-f "
                                    f"{m[1].lower()});", msg, count=1)) from None
    for w in caught:
        if issubclass(w.category, ExportWarning):
            print(f"flexspace: note: {w.message}", file=sys.stderr)
        else:  # pragma: no cover - nothing else warns here
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    print(f"wrote {path}")
    return 0


def cmd_import_urdf(args) -> int:
    """``import-urdf ARM.urdf [--overlay flex.toml] -o robot.toml``: the equivalent flexspace robot file."""
    import os
    import tomllib

    from flexspace.io.atomic import write_text
    from flexspace.model import description_from_dict
    from flexspace.model.urdf import to_toml, urdf_robot_dict

    from flexspace.io.atomic import files_free, not_an_input, refuse_link_loop

    out = Path(args.output)
    if out.suffix.lower() != ".toml":
        raise ValueError(f"import-urdf -o: {out}: a robot file is TOML; give a file ending in .toml")
    refuse_link_loop(out, "cannot write there")  # (before out.resolve() below, which raises RuntimeError)
    not_an_input(out, [args.urdf, args.overlay], "import-urdf -o")  # (even with --overwrite)
    if out.exists() and not out.is_file() or not args.overwrite:  # a robot file of the user's own is kept
        files_free([out], "import-urdf", opt_in="--overwrite")
    d, notes = urdf_robot_dict(args.urdf, args.overlay)
    for b in d["bodies"]:  # modal data: relative to the written file
        if b["type"] == "modal":
            b["data"] = os.path.relpath(b["data"], out.resolve().parent)
    header = [f"flexspace robot file, written by 'flexspace import-urdf' from {args.urdf}"
              + (f" with the overlay {args.overlay}" if args.overlay else "") + ".",
              "Edit it freely: it is an ordinary robot file (docs/model-format.md); docs/urdf.md has the mapping."]
    header += ["", "Import notes:"] + [f"- {n}" for n in notes] if notes else []
    text = to_toml(d, header)
    out.resolve().parent.mkdir(parents=True, exist_ok=True)  # (a modal data path may go through it: ../data.npz)
    desc = description_from_dict(tomllib.loads(text), str(out), out.resolve().parent)  # it loads as written
    write_text(out, text)
    for n in notes:
        print(f"note: {n}", file=sys.stderr)
    print(f"{out}: robot '{d['name']}', {len(desc.tree)} tree bodies, nq = {desc.arrays.nq}, nv = {desc.arrays.nv}")
    return 0


def cmd_warmup(args) -> int:
    from flexspace.app.warmup import warmup

    if args.jobs is not None and not args.jobs.strip():  # --jobs "$JOBS" with JOBS unset: not every job silently
        raise ModelError("--jobs: an empty list; give job names (e.g. simulate,robot or demo), or leave --jobs out "
                         "for all")
    jobs = [j.strip() for j in args.jobs.split(",")] if args.jobs else None
    if jobs is not None and not all(jobs):  # "simulate,,robot": an empty name between commas
        raise ModelError(f"--jobs: {args.jobs!r} has an empty job name; give names separated by single commas "
                         "(e.g. simulate,robot)")
    warmup(jobs, args.workers)
    return 0


class _Parser(argparse.ArgumentParser):
    """Usage errors in one line, exit 2."""

    def error(self, message):
        print(f"{self.prog}: error: {message} (see '{self.prog} --help')", file=sys.stderr)
        raise SystemExit(2)


def _refuse_repeated_options(parser, argv) -> None:
    """An option that takes one value, given twice (``--at hub=10 --at hub=20``, ``-o a -o b``), kept only
    the last without a word: a usage error instead (options that collect, such as --param, may repeat)."""
    for action in parser._actions:
        if not action.option_strings or isinstance(action, (argparse._AppendAction, argparse._CountAction,
                                                            argparse._HelpAction)):
            continue
        given = [a for a in argv for o in action.option_strings
                 if a == o or (o.startswith("--") and a.startswith(o + "="))]
        if len(given) > 1:
            parser.error(f"{'/'.join(action.option_strings)} given {len(given)} times; it takes one value (the "
                         "last would win without a word): give it once")


# what -o names, per command: a file for these, a directory for the others
OUTPUT_FILES = {"export": "the URDF or MJCF file to write (e.g. robot.urdf)",
                "import-urdf": "the robot TOML file to write (e.g. robot.toml)",
                "view": "the HTML page to write (or leave -o out: the result's name with .html)"}
# the file or name arguments a command takes: an empty one ("$FILE" with FILE unset) is named as such, not
# read as the current directory '.'
NAMED_ARGUMENTS = {"scenario": ("SCENARIO", "a packaged scenario name or a scenario TOML file"),
                   "result": ("RESULT", "a result file (.nc)"), "sweep": ("SWEEP", "a sweep TOML file or packaged name"),
                   "robot": ("ROBOT", "a preset name or a robot file"), "file": ("FILE", "a robot, scenario or sweep file"),
                   "record": ("RECORD", "a record file (a result .nc or a CSV)"), "urdf": ("URDF", "a URDF file"),
                   "overlay": ("--overlay", "an overlay TOML file, or leave --overlay out"),
                   "torques": ("--torques", "comma-separated joint torques (N m), or leave --torques out for 1 N m"),
                   "sweep_range": ("--sweep", "JOINT=START:STOP:STEP, or leave --sweep out"),
                   "at": ("--at", "JOINT=DEGREES,..., or leave --at out for the zero pose")}


_URL = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*://")


def _refuse_empty(args) -> None:
    """ModelError for an empty -o, file argument or option value: a shell variable left unset
    ("$DIR") is not the current directory, the default or nothing, silently; and for a URL where a file
    goes (it was read as the local path 'https:/host/...' and said "file not found")."""
    for dest in list(NAMED_ARGUMENTS) + ["output"]:
        value = getattr(args, dest, None)
        if isinstance(value, str) and _URL.match(value):
            label = "-o" if dest == "output" else NAMED_ARGUMENTS[dest][0]
            raise ModelError(f"{label}: {value!r} is a URL; flexspace reads and writes local files (download it "
                             "first, or give its path)")
    if getattr(args, "output", None) == "":
        what = OUTPUT_FILES.get(args.cmd)
        raise ModelError("-o: an empty path; give " + (what if what else "a directory (or leave -o out for the default)"))
    for dest, (label, what) in NAMED_ARGUMENTS.items():
        value = getattr(args, dest, None)
        if isinstance(value, str) and not value.strip():
            raise ModelError(f"{label}: {'an empty' if not value else 'a blank'} "
                             f"{'value' if label.startswith('-') else 'argument'} ({value!r}); give {what}")
    for dest, value in vars(args).items():
        # a newline (or another control character) in a path or value: a name pasted with its line end, which
        # one-line messages would split (and a file of that name cannot be typed again)
        for item in value if isinstance(value, list) else [value]:
            bad = control_character(item) if isinstance(item, str) else None
            if bad is not None:
                label = "-o" if dest == "output" else NAMED_ARGUMENTS.get(dest, (f"--{dest.replace('_', '-')}",))[0]
                raise ModelError(f"{label}: {item!r} holds the control character {bad!r}; no file name or value "
                                 "flexspace reads has one (a line end pasted with the name?)")


def main(argv=None) -> int:
    from flexspace.errors import ModelError, NumericalError

    ap = _Parser(prog="flexspace", description="Flexible-link flexible-joint space robots with joint friction")
    sub = ap.add_subparsers(dest="cmd", required=True, parser_class=_Parser)
    p = sub.add_parser("run", help="run a scenario (packaged name or TOML file)")
    p.add_argument("scenario")
    p.add_argument("-o", "--output", default="out")
    p.add_argument("--csv", action="store_true", help="also write each result as CSV")
    p.add_argument("--no-plots", action="store_true")
    p.set_defaults(func=cmd_run)
    p = sub.add_parser("demo", help="run all paper scenarios: results, figures, report in ./out")
    p.add_argument("-o", "--output", default="out")
    p.add_argument("--no-crosscheck", action="store_true", help="skip the Pinocchio cross-checks")
    p.set_defaults(func=cmd_demo)
    p = sub.add_parser("plot", help="figures (and --animate) of a result file")
    p.add_argument("result")
    p.add_argument("-o", "--output", default=None)
    p.add_argument("--animate", action="store_true")
    p.add_argument("--scale", type=_float_arg, default=None, help="deflection scale of the animation (default 20)")
    p.set_defaults(func=cmd_plot)
    p = sub.add_parser("view", help="a self-contained 3-D viewer page (HTML) of a result file")
    p.add_argument("result")
    p.add_argument("-o", "--output", default=None, help="the page (default: the result's name with .html)")
    p.add_argument("--scale", type=_float_arg, default=1.0, help="initial deformation scale of the links (the page can change it)")
    p.add_argument("--fps", type=_float_arg, default=100.0, help="frames per second of simulated time, at most")
    p.set_defaults(func=cmd_view)
    p = sub.add_parser("sweep", help="parameter study on Dask (local cluster or --scheduler)")
    p.add_argument("sweep", help="sweep TOML file or packaged name (friction-stiffness)")
    p.add_argument("-o", "--output", default="out/sweep")
    p.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler")
    p.add_argument("--resume", action="store_true", help="skip runs already done")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the results of another sweep (or another definition) in the output directory")
    p.add_argument("--workers", type=_int_arg, default=None, help="local workers (default: all cores)")
    p.set_defaults(func=cmd_sweep)
    p = sub.add_parser("info", help="describe a robot (preset name, TOML or URDF file)")
    p.add_argument("robot")
    p.add_argument("--overlay", default=None, help="URDF robots: the overlay file (docs/urdf.md)")
    p.set_defaults(func=cmd_info)
    p = sub.add_parser("check", help="validate a robot (TOML or URDF) or scenario file")
    p.add_argument("file")
    p.add_argument("--overlay", default=None, help="URDF robots: the overlay file (docs/urdf.md)")
    p.add_argument("--convergence", action="store_true",
                   help="robot files: run it at increasing mode counts and report how the results change")
    p.add_argument("--modes", default=None, help="mode counts per plane for --convergence (default 1,2,3,4,6)")
    p.add_argument("--duration", type=_float_arg, default=None, help="run length for --convergence (s, default 1)")
    p.add_argument("--dt", type=_float_arg, default=None, help="RK4 step for --convergence (s, default 1e-4)")
    p.add_argument("--torques", default=None, help="constant joint torques for --convergence, comma separated (N m)")
    p.add_argument("--basis", default=None, help="every beam's basis for --convergence: interface, craig-bampton or "
                   "cantilever (default: each beam's own)")
    p.set_defaults(func=cmd_check)
    p = sub.add_parser("modes", help="system modes of a robot at a pose, and how they move with a joint")
    p.add_argument("robot", help="preset name or robot TOML file")
    p.add_argument("--at", default=None, help="pose: motor-side joint angles, e.g. joint2=30,joint3=-45 (degrees; "
                   "default: the zero pose)")
    p.add_argument("--sweep", dest="sweep_range", default=None,
                   help="JOINT=START:STOP:STEP in degrees, e.g. joint2=-90:90:5")
    p.add_argument("--count", type=_int_arg, default=None, help="flexible modes reported (default 10, or all if fewer)")
    p.add_argument("--joints", choices=("locked", "free"), default="locked",
                   help="drives hold the motor-side coordinates (locked) or nothing (free)")
    p.add_argument("-o", "--output", default="out/modes")
    p.set_defaults(func=cmd_modes)
    p = sub.add_parser("linearize", help="linear model (A, B, C, D), its poles and Bode figures about a pose")
    p.add_argument("robot", help="preset name or robot TOML file")
    p.add_argument("--at", default=None, help="pose: motor-side joint angles, e.g. joint2=30,joint3=-45 (degrees; "
                   "default: the zero pose)")
    p.add_argument("--friction", choices=("off", "on"), default="off")
    p.add_argument("--inputs", nargs="+", default=["drives"], help="'drives' (default) or v labels")
    p.add_argument("--outputs", nargs="+", default=["joint_angles"],
                   help="joint_angles, base_attitude, point:BODY:AT, or v labels")
    p.add_argument("--bode", nargs="*", default=None, help="INPUT:OUTPUT pairs (default: each drive to its angle)")
    p.add_argument("--fmin", type=_float_arg, default=None, help="Bode range start (Hz, default 0.01)")
    p.add_argument("--fmax", type=_float_arg, default=None, help="Bode range end (Hz, default 100)")
    p.add_argument("-o", "--output", default="out/linearize")
    p.set_defaults(func=cmd_linearize)
    p = sub.add_parser("fit", help="identify robot parameters from a measured record (least squares over simulations)")
    p.add_argument("robot", help="preset name or robot TOML file (the model whose parameters are fitted)")
    p.add_argument("record", help="a flexspace result .nc, or a CSV of t, <joint>.angle (rad), <joint>.torque (N m)")
    p.add_argument("--param", action="append", default=[],
                   help="a dotted robot-file key fitted as a factor on its value (repeatable; '+' joins keys "
                        "that share one factor), e.g. joints.*.friction.mu")
    p.add_argument("--friction", choices=("implicit", "lagged", "off"), default=None)
    p.add_argument("--dt", type=_float_arg, default=5e-4, help="RK4 step (s); the record's sampling must be a multiple")
    p.add_argument("--bounds", type=_float_arg, nargs=2, default=(0.1, 10.0), help="range of every factor")
    p.add_argument("--max-simulations", type=_int_arg, default=50,
                   help="at most this many simulations in all (the search stops at its best point)")
    p.add_argument("--method", choices=("least-squares", "nelder-mead"), default="least-squares",
                   help="nelder-mead (derivative-free) for stick-slip friction, whose runs jump with the parameters")
    p.add_argument("-o", "--output", default="out/fit")
    p.set_defaults(func=cmd_fit)
    p = sub.add_parser("export", help="write a robot's rigid equivalent as URDF or MJCF (docs/export.md)")
    p.add_argument("robot", help="preset name or robot TOML file")
    p.add_argument("-f", "--format", choices=["urdf", "mjcf"], default=None,
                   help="default: from the suffix of -o (.urdf; .xml, .mjcf)")
    p.add_argument("-o", "--output", required=True, help="file to write")
    p.add_argument("--rotors", choices=["separate", "merged"], default=None,
                   help="flexible joints: rotor on its own revolute with the spring (separate, the default), or rigid "
                        "with the rotor merged into the link (merged); refused for a robot without flexible joints")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing file that flexspace's export did not write (kept by default)")
    p.set_defaults(func=cmd_export)
    p = sub.add_parser("import-urdf", help="write the flexspace robot file of a URDF robot (with an overlay)")
    p.add_argument("urdf", help="the URDF file")
    p.add_argument("--overlay", default=None, help="TOML overlay: flexible links and joints, the base (docs/urdf.md)")
    p.add_argument("-o", "--output", required=True, help="the robot TOML file to write")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing file that flexspace did not write, or that was edited since (kept by "
                        "default)")
    p.set_defaults(func=cmd_import_urdf)
    p = sub.add_parser("warmup", help="compile the kernels ahead of time, on all cores (first run only)")
    from flexspace.app.warmup import JOBS as _WARMUP_JOBS  # the help lists the jobs there are ('realisable' went)

    p.add_argument("--jobs", default=None, help=f"comma-separated jobs (default all: {', '.join(_WARMUP_JOBS)}), "
                                                "or 'demo': the ones flexspace demo needs")
    p.add_argument("--workers", type=_int_arg, default=None, help="processes (default: one per core)")
    p.set_defaults(func=cmd_warmup)
    ap.add_argument("--debug", action="store_true", help="show the Python traceback of an error")
    from flexspace.version import __version__

    ap.add_argument("--version", action="version", version=f"flexspace {__version__}")
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv  # accepted anywhere on the line
    args = ap.parse_args([a for a in argv if a != "--debug"])
    args.debug = debug
    _refuse_repeated_options(sub.choices[args.cmd], argv)
    swallowed = _SwallowedCtrlC()
    if not isinstance(sys.stdout, _NamedStdout):
        sys.stdout = _NamedStdout(sys.stdout)
    try:
        _refuse_empty(args)
        with swallowed:
            return args.func(args)
    except KeyboardInterrupt as err:
        msg = str(err) or "interrupted"  # Interrupted, or a loop of runs that names what it stopped
        if args.debug:
            traceback.print_exc()
        print(f"flexspace: {msg}", file=sys.stderr)
        return 130
    except NumericalError as err:
        if args.debug:  # the traceback, then the same line and exit code as without --debug
            traceback.print_exc()
        print(f"flexspace: numerical failure: {_one_line(err)}", file=sys.stderr)
        return 3
    except (ModelError, ValueError, KeyError, OSError) as err:
        # ModelError / OutputError are the checked user errors; ValueError, KeyError and OSError from
        # elsewhere are still user errors (a bad value, a file that cannot be read), in one line
        if args.debug:
            traceback.print_exc()
        print(f"flexspace: error: {_one_line(err)}", file=sys.stderr)
        return 2
    except Exception as err:  # a bug: one line, exit 1; --debug shows where
        if args.debug:
            traceback.print_exc()
        if (isinstance(err, SystemError) and isinstance(err.__cause__ or err.__context__, KeyboardInterrupt)) or \
                swallowed.seen:
            # Ctrl-C as a compiled function returned (CPython: "returned a result with an exception set"), or an
            # error after a key that a callback swallowed: the key decides, not the exception
            print("flexspace: interrupted", file=sys.stderr)
            return 130
        print(f"flexspace: internal error: {type(err).__name__}: {_one_line(err)} (rerun with --debug for "
              "the traceback and please report it)", file=sys.stderr)
        return 1


class _SwallowedCtrlC:
    """Ctrl-C whose KeyboardInterrupt Python swallowed: raised in a weakref callback or a ``__del__`` (matplotlib's
    transforms, a figure being freed), it is only printed ("Exception ignored in ...", a traceback) and the command
    went on to its end (the demo ran two more minutes, exit 0). Within the block sys.unraisablehook sees it, prints
    nothing and sends SIGINT again a moment later, at a point where it propagates; ``seen`` says a key came."""

    def __init__(self):
        self.seen, self._old = False, None

    def __enter__(self):
        self._old = sys.unraisablehook
        sys.unraisablehook = self._hook
        return self

    def __exit__(self, *exc):
        if sys.unraisablehook == self._hook:  # (a sweep's Ctrl-C path installs its own)
            sys.unraisablehook = self._old
        return False

    def _hook(self, unraisable):
        if isinstance(unraisable.exc_value, KeyboardInterrupt):
            import signal
            import threading

            self.seen = True  # the key again, outside the callback, to the main thread (a sleep or a wait there wakes)
            threading.Timer(0.05, signal.pthread_kill, (threading.main_thread().ident, signal.SIGINT)).start()
            return
        self._old(unraisable)


class _NamedStdout:
    """sys.stdout whose write errors name it: a full device (`flexspace info r.toml > /dev/full`) was
    "flexspace: error: [Errno 28] No space left on device", and a closed one (`>&-`, sys.stdout None) printed
    nothing and exited 0. A broken pipe (`| head -1`) stays BrokenPipeError (the entry point ends quietly)."""

    def __init__(self, stream):
        self._stream = stream

    def _named(self, call, *a):
        if self._stream is None:
            raise OSError(9, "it is closed (nothing can be printed)", "the standard output")
        try:
            return call(*a)
        except BrokenPipeError:
            raise
        except OSError as err:
            raise OSError(err.errno, err.strerror, "the standard output") from None

    def write(self, text):
        return self._named(lambda t: self._stream.write(t), text)

    def flush(self):
        return None if self._stream is None else self._named(self._stream.flush)

    def __getattr__(self, name):
        if self._stream is None:
            raise OSError(9, "it is closed (nothing can be printed)", "the standard output")
        return getattr(self._stream, name)


def _one_line(err) -> str:
    if isinstance(err, OSError) and not isinstance(err, ModelError) and err.filename:
        return f"{err.filename}: {err.strerror or err}"
    msg = str(err).strip().splitlines()
    more = f" (and {len(msg) - 1} more problems)" if len(msg) > 1 else ""
    return f"{msg[0] if msg else type(err).__name__}{more}"

if __name__ == "__main__":  # (python -m flexspace.app.cli: a key outside the command's own handling is one line too)
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        print("flexspace: interrupted", file=sys.stderr)
        sys.exit(130)
