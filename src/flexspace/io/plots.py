"""Figures in the paper's layout (panels "Joint 1" ... "Joint 6", degrees and N m), drawn
from result Datasets (results.py), and an animation of the robot.

Fig. 8 joint angles (§4.1), Fig. 9 joint angles with and without friction and flexibility,
Fig. 10 elastic deflections, Fig. 11 drive and friction torque (§4.2), Fig. 12 base attitude,
Fig. 13 joint angles against the desired ones, Fig. 14 deflections, Fig. 15 control and
friction torque (§4.3). Each is written as PNG and PDF.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from flexspace.io.atomic import atomic_path, safe_name


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path) -> list[Path]:
    plt = _plt()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    out = []
    try:
        # the name as given, plus the extension: with_suffix would cut a stem with a dot ('paper-4.2-friction-x'
        # -> 'paper-4.png'), and every figure of such a scenario would overwrite the one before
        base = path.with_suffix("") if path.suffix.lower() in (".png", ".pdf") else path
        for ext in (".png", ".pdf"):
            p = base.with_name(base.name + ext)
            with atomic_path(p) as tmp:
                fig.savefig(tmp, dpi=110, format=ext[1:])
            out.append(p)
    finally:
        plt.close(fig)
    return out


def joint_panels(series, ylabel, title, path, n_panels=None, panel_names=None, xlabel="time (s)",
                 xticks=None) -> list[Path]:
    """Generic 2 x 3 panel figure: ``series`` is a list of ``(label, t, values (n x panels),
    style)``; ``n_panels`` defaults to the columns of the first series (one per joint);
    ``xticks``: ``(positions, labels)`` for a categorical abscissa."""
    plt = _plt()
    if n_panels is None:
        n_panels = max(1, np.shape(series[0][2])[1] if np.ndim(series[0][2]) == 2 else 1)
    rows = int(np.ceil(n_panels / 3))
    fig, axes = plt.subplots(rows, 3, figsize=(12, 3.1 * rows), sharex=True, squeeze=False)
    axes = axes.ravel()
    fig.suptitle(title)
    for k in range(n_panels):
        ax = axes[k]
        for label, t, y, style in series:
            if k < np.shape(y)[1]:  # a robot with fewer joints than panels, a series on fewer columns
                ax.plot(t, y[:, k], style, lw=1.2, label=label)
        ax.set_title(panel_names[k] if panel_names else f"Joint {k + 1}")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    for ax in axes[n_panels:]:
        ax.set_visible(False)
    for ax in axes[max(0, n_panels - 3):n_panels]:
        ax.set_xlabel(xlabel)
        if xticks is not None:
            ax.set_xticks(*xticks)
    if len(series) > 1:
        axes[0].legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def _t(ds):
    return ds["time"].values


def _deg(da):
    return np.degrees(da.values)


def fig08(ds, path, reference=None) -> list[Path]:
    """Joint angles of §4.1; ``reference``: list of ``(label, t, angles rad)`` to overlay."""
    series = [("flexspace (flexible links, Spong joints)", _t(ds), _deg(ds.joint_angle), "-")]
    for label, t, th in reference or []:
        series.append((label, t, np.degrees(th), "--"))
    return joint_panels(series, "joint angle (deg)", "Fig. 8: joint angles under constant drive torques (§4.1)", path)


def fig09(ds_flex, ds_ideal, path) -> list[Path]:
    return joint_panels([("flexible joints with friction", _t(ds_flex), _deg(ds_flex.joint_angle), "-"),
                         ("ideal joints", _t(ds_ideal), _deg(ds_ideal.joint_angle), "--")],
                        "joint angle (deg)", "Fig. 9: joint angles with and without joint friction and flexibility",
                        path)


def fig10(ds, path, number=10, title="Fig. 10: elastic deflection of the flexible joints") -> list[Path]:
    return joint_panels([("deflection", _t(ds), _deg(ds.deflection), "-")], "deflection (deg)", title, path)


def fig11(ds, path, number=11, title="Fig. 11: driving and frictional torque") -> list[Path]:
    series = [("drive torque", _t(ds), ds.drive_torque.values, "-")]
    if "friction_torque" in ds:
        series.append(("friction torque", _t(ds), _per_joint(ds, ds.friction_torque.values), "-"))
    return joint_panels(series, "torque (N m)", title, path)


def _per_joint(ds, values):
    """Friction-joint columns placed in the columns of their joints (NaN where a joint has no friction)."""
    if "friction_joint" not in ds.coords or "joint" not in ds.coords:
        return values
    joints = [str(j) for j in ds.joint.values]
    out = np.full((values.shape[0], len(joints)), np.nan)
    for c, name in enumerate(str(f) for f in ds.friction_joint.values):
        if name in joints:
            out[:, joints.index(name)] = values[:, c]
    return out


def fig12(datasets, path) -> list[Path]:
    """Base attitude X/Y/Z (deg); ``datasets``: list of (label, ds)."""
    series = [(label, _t(ds), _deg(ds.base_attitude), "-" if k == 0 else "--") for k, (label, ds) in
              enumerate(datasets)]
    return joint_panels(series, "angle (deg)", "Fig. 12: angular displacement of the base", path, 3,
                        ["Axis X", "Axis Y", "Axis Z"])


def fig13(datasets, path) -> list[Path]:
    label0, ds0 = datasets[0]
    series = [("desired", _t(ds0), _deg(ds0.joint_angle_desired), "k:")]
    series += [(label, _t(ds), _deg(ds.joint_angle), "-" if k == 0 else "--") for k, (label, ds) in enumerate(datasets)]
    return joint_panels(series, "joint angle (deg)", "Fig. 13: joint angles against the desired trajectory", path)


def fig14(datasets, path) -> list[Path]:
    series = [(label, _t(ds), _deg(ds.deflection), "-" if k == 0 else "--") for k, (label, ds) in enumerate(datasets)]
    return joint_panels(series, "deflection (deg)", "Fig. 14: elastic deflection of the flexible joints (tracking)",
                        path)


def fig15(datasets, path) -> list[Path]:
    series = []
    for label, ds in datasets:
        series.append((f"control torque ({label})", _t(ds), ds.drive_torque.values, "-"))
        if "friction_torque" in ds:
            series.append((f"friction torque ({label})", _t(ds), ds.friction_torque.values, "--"))
    return joint_panels(series, "torque (N m)", "Fig. 15: control and frictional torque", path)


def compare(series, var, path, title, ylabel=None) -> list[Path]:
    """One variable of several runs overlaid (e.g. the paper's model against the converged one):
    ``series`` is a list of ``(label, ds, style)``; angles (rad) are drawn in degrees."""
    rad = series[0][1][var].attrs.get("units") == "rad"
    rows = [(label, _t(ds), _deg(ds[var]) if rad else ds[var].values, style) for label, ds, style in series]
    unit = "deg" if rad else series[0][1][var].attrs.get("units", "")
    return joint_panels(rows, ylabel or f"{var.replace('_', ' ')} ({unit})", title, path)


RESULT_FIGURES = ("joint-angles", "deflections", "torques", "base-attitude", "tracking")


def result_figure_files(ds, out_dir) -> list[Path]:
    """Every file :func:`plot_result` may write for ``ds`` in ``out_dir`` (checked before it writes)."""
    return figure_files(f"{ds.attrs.get('scenario_name', 'run')}-{ds.attrs.get('variant', 'main')}", out_dir)


def figure_files(stem: str, out_dir) -> list[Path]:
    """The figures of the result ``stem`` (``<scenario>-<variant>``) in ``out_dir``."""
    return [Path(out_dir) / f"{stem}-{k}{e}" for k in RESULT_FIGURES for e in (".png", ".pdf")]


def plot_result(ds, out_dir) -> list[Path]:
    """The figures that make sense for one result file (the names of :func:`result_figure_files`)."""
    out_dir = Path(out_dir)
    stem = f"{ds.attrs.get('scenario_name', 'run')}-{ds.attrs.get('variant', 'main')}"
    safe_name(stem, "the result's scenario_name/variant")  # a file from elsewhere must not write outside out_dir
    files = joint_panels([("joint angle", _t(ds), _deg(ds.joint_angle), "-")], "joint angle (deg)",
                         f"{stem}: joint angles", out_dir / f"{stem}-joint-angles")
    files += fig10(ds, out_dir / f"{stem}-deflections", title=f"{stem}: elastic deflections")
    files += fig11(ds, out_dir / f"{stem}-torques", title=f"{stem}: drive and friction torque")
    if "base_attitude" in ds:
        files += fig12([(stem, ds)], out_dir / f"{stem}-base-attitude")
    if "joint_angle_desired" in ds:
        files += fig13([(stem, ds)], out_dir / f"{stem}-tracking")
    return files


def animate(robot, ds, path, scale: float = 20.0, frames: int = 60, fps: int = 12) -> Path:
    """GIF of the robot (side view x-z and top view x-y) with the links' elastic deflection
    (modal coordinates) multiplied by ``scale``, stated in the title."""
    plt = _plt()
    from PIL import Image

    q_all = ds.q.values
    t = _t(ds)
    idx = np.linspace(0, len(t) - 1, min(frames, len(t))).astype(int)
    modal = robot.modal_q
    beams = [(i, tb.body.length) for i, tb in enumerate(robot.description.tree) if tb.body.kind == "beam"]

    def shape(q):
        """Segments between joint points, and each beam's deformed neutral axis."""
        qs = q.copy()
        qs[modal] *= scale
        r, _ = robot.body_poses(qs)
        lines = [np.array([r[tb.parent], r[i]]) for i, tb in enumerate(robot.description.tree) if tb.parent >= 0]
        for i, L in beams:
            lines.append(np.array([robot.point(robot.bodies[i], [x, 0.0, 0.0], qs)[0]
                                   for x in np.linspace(0, L, 15)]))
        return lines, r

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.5))
    lines0, _ = shape(q_all[0])
    allpts = np.vstack([np.vstack(shape(q_all[k])[0]) for k in idx[:: max(1, len(idx) // 8)]])
    lo, hi = allpts.min(0) - 0.5, allpts.max(0) + 0.5
    views = [(0, 2, "side view (x-z)"), (0, 1, "top view (x-y)")]
    arts = []
    for ax, (a, b, name) in zip(axes, views):
        ax.set_xlim(lo[a], hi[a])
        ax.set_ylim(lo[b], hi[b])
        ax.set_aspect("equal")
        ax.set_title(name)
        ax.grid(alpha=0.3)
        ax.set_xlabel("xyz"[a] + " (m)")
        ax.set_ylabel("xyz"[b] + " (m)")
        arts.append([ax.plot([], [], "-", lw=2)[0] for _ in lines0] + [ax.plot([], [], "ks", ms=10)[0]])
    title = fig.suptitle("")

    def draw(k):
        lines, r = shape(q_all[k])
        for (a, b, _), art in zip(views, arts):
            for ln, seg in zip(art[:-1], lines):
                ln.set_data(seg[:, a], seg[:, b])
            art[-1].set_data([r[0, a]], [r[0, b]])
        title.set_text(f"{ds.attrs.get('scenario_name', '')} {ds.attrs.get('variant', '')}: t = {t[k]:.2f} s "
                       f"(link deflection x {scale:g})")

    # The axes, ticks and labels are the same in every frame: drawn once, then each frame redraws only
    # the robot and the title over them (blitting; a full redraw per frame took 0.1-0.2 s, mostly text)
    path = Path(path)
    path = path if path.suffix.lower() == ".gif" else path.parent / f"{path.name}.gif"
    try:
        for x in [x for art in arts for x in art] + [title]:
            x.set_animated(True)
        canvas = fig.canvas
        canvas.draw()
        background = canvas.copy_from_bbox(fig.bbox)
        images = []
        for k in idx:
            draw(k)
            canvas.restore_region(background)
            for ax, art in zip(axes, arts):
                for x in art:
                    ax.draw_artist(x)
            fig.draw_artist(title)
            images.append(Image.fromarray(np.asarray(canvas.buffer_rgba()).copy(), "RGBA"))
        with atomic_path(path) as tmp:  # as matplotlib's PillowWriter writes it
            images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps),
                           loop=0)
    finally:
        plt.close(fig)
    return path


def mode_sweep_figure(sweep, path) -> list[Path]:
    """Flexible-mode frequencies (Hz) against one joint's angle (deg): analysis.modes.ModeSweep."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    deg = np.degrees(sweep.angles)
    for k in range(sweep.frequency_hz.shape[1]):
        ax.plot(deg, sweep.frequency_hz[:, k], ".-", lw=1.2, ms=3, label=f"mode {k + 1}")
    ax.set_xlabel(f"{sweep.joint} angle (deg)")
    ax.set_ylabel("natural frequency (Hz)")
    ax.set_yscale("log")
    ax.set_title(f"System modes as {sweep.joint} moves (drives {sweep.joints})")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return _save(fig, path)


def bode_figure(omega, G, pairs, path, title="Frequency response") -> list[Path]:
    """Magnitude (dB) and phase (deg) against frequency (Hz) of the gains ``G`` (len(omega) x
    n_outputs x n_inputs, analysis.linearize.LinearModel.frequency_response) for each
    ``(label, output index, input index)`` of ``pairs``."""
    plt = _plt()
    fig, (ax_m, ax_p) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    f = np.asarray(omega) / (2 * np.pi)
    for label, i, j in pairs:
        g = G[:, i, j]
        ax_m.semilogx(f, 20 * np.log10(np.maximum(np.abs(g), 1e-300)), lw=1.2, label=label)
        ax_p.semilogx(f, np.degrees(np.unwrap(np.angle(g))), lw=1.2)
    ax_m.set_ylabel("magnitude (dB)")
    ax_p.set_ylabel("phase (deg)")
    ax_p.set_xlabel("frequency (Hz)")
    ax_m.set_title(title)
    for ax in (ax_m, ax_p):
        ax.grid(alpha=0.3, which="both")
    ax_m.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)
