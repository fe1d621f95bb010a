"""The robot's GIF (io/plots.animate, drawn by blitting: the axes once, the robot and the title per frame)
and Robot.point's kept markers, which the animation asks for at the same points every frame."""

import copy
import tomllib

import numpy as np
from PIL import Image, ImageChops

import flexspace
from flexspace.io import plots, results
from flexspace.io.scenario import Run, load_scenario
from flexspace.model import preset_path
from flexspace.simulation.driver import simulate


def _converged_paper():
    d = copy.deepcopy(tomllib.loads(preset_path("paper").read_text()))
    for b in d["bodies"]:
        if b["type"] == "beam":
            b.update(basis="craig-bampton", geometric_stiffening=True, modes_y=2, modes_z=2)
    return flexspace.robot_from_dict(d, "paper, craig-bampton")


def test_point_keeps_markers_that_do_not_depend_on_the_state():
    robot, fresh = _converged_paper(), _converged_paper()
    rng = np.random.default_rng(1)
    q = robot.neutral()
    for _ in range(3):
        q[7:] = rng.normal(size=robot.nq - 7) * 0.1
        v = rng.normal(size=robot.nv)
        for body, at in (("link2", [0.4, 0, 0]), ("link2", "tip"), ("link3", [0.4, 0, 0])):
            got = robot.point(body, at, q, v)
            fresh._markers.clear()  # nothing kept: the marker computed for this call
            want = fresh.point(body, at, q, v)
            for a, b in zip(got, want):
                assert np.array_equal(a, b)
    assert len(robot._markers) == 3


def test_the_gif_has_every_frame_with_the_robot_moving_over_fixed_axes(tmp_path):
    r = flexspace.preset("paper")
    res = simulate(r, 0.3, inputs=r.joint_actuation() @ np.array([100, 100, 100, 1, 1, 0.1]), dt=1e-3,
                   sample_dt=0.01, friction="off")
    ds = results.to_dataset(Run(load_scenario("paper-4.1-verification"), "v", r, {}, res, 0.0, None, None))
    path = plots.animate(r, ds, tmp_path / "a", frames=8, fps=10)
    im = Image.open(path)
    assert path.name == "a.gif" and im.n_frames == 8 and im.info["duration"] == 100
    frames = []
    for k in range(im.n_frames):
        im.seek(k)
        frames.append(im.convert("RGB"))
    w, h = frames[0].size
    ticks = (0, int(0.85 * h), w, h)  # the x-axis labels: drawn once, the same in every frame
    # (each GIF frame has its own palette: the same pixels may differ by a few levels)
    for f in frames[1:]:
        diff = np.asarray(ImageChops.difference(f.crop(ticks), frames[0].crop(ticks)))
        assert diff.max() <= 16, diff.max()
    moved = np.asarray(ImageChops.difference(frames[-1], frames[0]))
    assert (moved.max(axis=2) > 64).sum() > 50  # the robot moved
