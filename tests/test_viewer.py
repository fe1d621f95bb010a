"""The 3-D viewer page (``flexspace view``), tested in a real browser: Debian's Chromium driven
headless by Playwright, WebGL by SwiftShader (software). The page must load offline with no console
error, render with WebGL, move the robot when the slider moves -- to the poses flexspace computes
(``Robot.point``, ``Robot.body_poses``) at that frame -- and draw it where it moved.

Positions travel to the page as float32: 6e-8 relative, under 1e-6 m on this 5 m robot; the
tolerance below is 5e-6 m (x the deformation scale where the page exaggerates the deflection).
"""

import json
from pathlib import Path

import numpy as np
import pytest

import flexspace
from flexspace.app.cli import main as cli
from flexspace.io import results, scenario, viewer
from scenario_helpers import shortened_data

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic",
        # WebGL without a GPU: ANGLE on SwiftShader (software Vulkan)
        "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
TOL = 5e-6  # m, float32 positions on a robot of a few metres


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    """§4.1 (paper's model) for 0.6 s, sampled at 200 Hz: the page keeps every second sample."""
    sc, data = shortened_data("paper-4.1-verification", 0.6)
    sc = scenario.scenario_from_dict(data, "4.1 shortened", sc.text)
    run = scenario.run_variant(sc, sc.spec.variants[0])
    assert run.result.ok
    d = tmp_path_factory.mktemp("view")
    path = results.save(results.to_dataset(run), d / "short.nc")
    return path, run.robot


@pytest.fixture(scope="module")
def browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.fail("Playwright for Python is missing: pip install -e '.[test]' (or pip install playwright)")
    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} is missing: the viewer test needs Debian's Chromium: apt-get install -y chromium "
                    "(.ci/run installs it; do not run 'playwright install')")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


def open_page(browser, path, width=1100, height=650):
    """The page at ``path`` with its console errors, page errors and network requests recorded
    (every request other than the file itself is refused: the page must need none)."""
    pg = browser.new_page(viewport={"width": width, "height": height})
    log = {"errors": [], "requests": []}
    pg.on("console", lambda m: m.type == "error" and log["errors"].append(m.text))
    pg.on("pageerror", lambda e: log["errors"].append(str(e)))

    def route(r):
        if r.request.url == Path(path).resolve().as_uri():
            r.continue_()
        else:
            log["requests"].append(r.request.url)
            r.abort()

    pg.route("**/*", route)
    pg.goto(Path(path).resolve().as_uri())
    pg.wait_for_function("window.flexspaceViewer && window.flexspaceViewer.ready", timeout=20000)
    return pg, log


def state(pg):
    return pg.evaluate("(() => { const s = window.flexspaceViewer; return {frame: s.frame, time: s.time, "
                       "scale: s.scale, tip: s.tip, bodies: s.bodies, webgl: s.webgl, error: s.error, "
                       "renders: s.renders, nFrames: s.nFrames, cursorX: s.cursorX, readyMs: s.readyMs}; })()")


def shot(pg):
    from io import BytesIO

    from PIL import Image

    return np.asarray(Image.open(BytesIO(pg.locator("#view canvas").screenshot())).convert("RGB"), float)


def test_page_plays_the_run_in_webgl_at_the_poses_of_flexspace(short, browser, tmp_path):
    path, robot = short
    page = viewer.view(path, tmp_path / "short.html")
    ds = flexspace.load_result(path)
    t_all, q_all = ds.time.values, ds.q.values
    idx = viewer.frame_indices(t_all)
    assert np.all(np.diff(t_all[idx]) >= 0.01 - 1e-9) and idx[1] == 2  # 200 Hz samples -> 100 frames/s

    pg, log = open_page(browser, page)
    s = state(pg)
    assert s["webgl"] and s["error"] is None and s["renders"] > 0
    assert pg.evaluate("(() => { const c = document.querySelector('#view canvas'); "
                       "return !!(c.getContext('webgl2') || c.getContext('webgl')); })()")
    assert s["nFrames"] == len(idx) and s["frame"] == 0

    def check(k, scale):
        """The page's tip (last point of link2) and body origins against flexspace at frame k."""
        s = state(pg)
        q = q_all[idx[k]]
        assert s["frame"] == k and s["time"] == pytest.approx(t_all[idx[k]], abs=1e-6)
        tip = robot.point("link2", "tip", q)[0]
        q0 = q.copy()
        q0[[i for i, lab in enumerate(robot.q_labels) if ".mode" in lab]] = 0.0
        tip0 = robot.point("link2", "tip", q0)[0]
        np.testing.assert_allclose(s["tip"], tip0 + scale * (tip - tip0), rtol=0, atol=TOL * max(1.0, scale))
        if scale == 1.0:
            r, _ = robot.body_poses(q)
            for i, name in enumerate(robot.bodies):
                np.testing.assert_allclose(s["bodies"][name], r[i], rtol=0, atol=TOL)
        return s

    check(0, 1.0)
    img0 = shot(pg)
    k = len(idx) - 1
    pg.locator("#slider").fill(str(k))  # the user moves the slider to the end
    s1 = check(k, 1.0)
    assert s1["cursorX"] > s["cursorX"] + 100  # the cursor on the joint-angle curves moved with it
    img1 = shot(pg)
    moved = np.abs(img1 - img0).max(axis=2) > 30
    assert 200 < moved.sum() < 0.5 * moved.size  # the robot moved, the picture did not go blank
    # ... and it is drawn where flexspace says it was and is: pixels changed around the middle and the tip
    # of the flexible link2 (the tube alone is there), at both frames; link3's box (blue, 0x5b7fa6: the only
    # blue solid; background and grid are grey) covers its mass centre in both pictures
    project = "p => window.flexspaceViewer.project(p)"
    for kk, img in ((0, img0), (k, img1)):
        for at in ([1.0, 0.0, 0.0], "tip"):
            x, y = np.round(pg.evaluate(project, robot.point("link2", at, q_all[idx[kk]])[0].tolist())).astype(int)
            assert moved[max(0, y - 3):y + 4, max(0, x - 3):x + 4].any(), (kk, at, x, y)
        x, y = np.round(pg.evaluate(project, robot.point("link3", [0.25, 0, 0], q_all[idx[kk]])[0].tolist())).astype(int)
        r, _, b = img[y, x]
        assert b - r > 30, (kk, img[y, x])
    far = moved.copy()  # and nothing changed far from the robot (the top corners are empty space)
    assert not far[:40, :40].any() and not far[:40, -40:].any()

    mid = len(idx) // 2
    pg.locator("#slider").fill(str(mid))
    pg.locator("#scale").fill("25")
    pg.locator("#scale").dispatch_event("change")
    assert state(pg)["scale"] == 25
    check(mid, 25.0)  # undeformed + 25 x (deformed - undeformed)
    pg.locator("#scale").fill("0")
    pg.locator("#scale").dispatch_event("change")
    check(mid, 0.0)  # the undeformed links

    pg.locator("#slider").fill("0")
    pg.locator("#play").click()  # plays: the frame advances by itself
    pg.wait_for_function("window.flexspaceViewer.frame > 3", timeout=10000)
    pg.locator("#play").click()
    assert not pg.evaluate("window.flexspaceViewer.playing")
    assert log["errors"] == [] and log["requests"] == []
    pg.close()


def test_ten_seconds_at_100_hz_fit_the_size_budget(browser, tmp_path):
    """A 10 s run sampled at 100 Hz (1001 frames): the page is at most 5 MB and plays. (How fast it
    is built and opens is measured by benchmarks/viewer.py, not here: docs/viewer.md.)"""
    sc, data = shortened_data("paper-4.2-friction", 10.0, sample_dt=0.01)
    data["variants"] = [v for v in data["variants"] if v["name"] == "ideal"]
    sc = scenario.scenario_from_dict(data, "4.2 ideal joints", sc.text)
    run = scenario.run_variant(sc, sc.spec.variants[0])
    assert run.result.ok and len(run.result.t) == 1001
    page = viewer.write_page(run.robot, results.to_dataset(run), tmp_path / "ten.html")
    assert page.stat().st_size <= 5e6, page.stat().st_size
    pg, log = open_page(browser, page)
    s = state(pg)
    assert s["nFrames"] == 1001 and s["webgl"]
    pg.locator("#slider").fill("1000")
    assert state(pg)["time"] == pytest.approx(10.0, abs=1e-6)
    assert log["errors"] == [] and log["requests"] == []
    pg.close()


def test_failed_run_plays_what_there_is_and_says_so(browser, tmp_path):
    sc, data = shortened_data("paper-4.1-verification", 1.0)
    data["inputs"]["joint_torques"] = [1e4] * 6  # RK4 at 5e-4 s goes unstable at t ~ 0.16 s
    data["variants"] = data["variants"][:1]
    sc = scenario.scenario_from_dict(data, "blow-up", sc.text)
    run = scenario.run_variant(sc, sc.spec.variants[0])
    assert run.result.status == "failed"
    path = results.save(results.to_dataset(run), tmp_path / "failed.nc")
    assert cli(["view", str(path)]) == 0
    pg, log = open_page(browser, path.with_suffix(".html"))
    s = state(pg)
    ds = flexspace.load_result(path)
    assert s["nFrames"] == len(viewer.frame_indices(ds.time.values)) and s["webgl"]
    note = pg.locator("#notes li").first.inner_text()
    assert "failed at t = " in note and "computed before it" in note
    pg.locator("#slider").fill(str(s["nFrames"] - 1))
    assert state(pg)["time"] == pytest.approx(ds.time.values[-1], abs=1e-6)
    assert log["errors"] == []
    pg.close()


def test_bad_input_one_line_exit_2(short, tmp_path, capsys):
    import xarray as xr

    path, _ = short
    other = tmp_path / "other.nc"
    xr.Dataset({"x": ("t", np.arange(3.0))}).to_netcdf(other, engine="scipy")
    ds = flexspace.load_result(path)
    norobot = tmp_path / "norobot.nc"
    ds2 = ds.copy()
    del ds2.attrs["robot"]
    ds2.to_netcdf(norobot, engine="scipy")
    text = tmp_path / "text.nc"
    text.write_text("not netcdf")
    cases = [([str(tmp_path / "missing.nc")], "missing.nc: file not found"),
             ([str(other)], "other.nc: not a flexspace result file"),
             ([str(text)], "text.nc: not a readable NetCDF-3 result file"),
             ([str(norobot)], "norobot.nc: the result has no embedded robot description"),
             ([str(path), "-o", str(tmp_path)], "cannot write a file there: it is a directory"),
             ([str(path), "--scale", "nan"], "deformation scale must be a finite number"),
             ([str(path), "--fps", "0"], "frame rate must be a finite number in (0, 1000] per second"),
             ([str(path), "--fps", "1e300"], "frame rate must be a finite number in (0, 1000] per second"),
             ([str(path), "--scale", "1e300"], "deformation scale must be a finite number in [0, 1e+06]")]
    for argv, msg in cases:
        assert cli(["view", *argv]) == 2, argv
        err = capsys.readouterr().err
        assert msg in err and err.count("\n") == 1, (argv, err)
    assert not list(tmp_path.glob(".*part*"))  # nothing half-written


def test_page_is_self_contained(short, tmp_path):
    """One file: three.js, the script and the data inlined, nothing fetched; the vendored three.js
    is shipped with its license as package data."""
    path, _ = short
    out = viewer.view(path, tmp_path / "p.html")
    text = out.read_text()
    assert "<script src" not in text and "<link" not in text
    own = text.split("</style>")[0] + text.split('id="flexspace-data"')[1]  # all but the three.js bundle
    assert "http://" not in own and "https://" not in own
    data = json.loads(text.split('type="application/json">')[1].split("</script>")[0])
    assert data["status"] == "ok" and data["notes"] == []
    from importlib import resources

    assets = resources.files("flexspace.io").joinpath("viewer_assets")
    assert "MIT License" in assets.joinpath("three-LICENSE").read_text()
    assert 'revision:"187"' in assets.joinpath("three.viewer.min.js").read_text()  # three.js r187


def _f32(s, *shape):
    import base64

    return np.frombuffer(base64.b64decode(s), "<f4").astype(float).reshape(*shape)


@pytest.mark.parametrize("variant", ["paper-model", "converged"])
def test_centre_lines_and_solids_follow_the_description(variant):
    """Every station of every beam equals Robot.point there (the converged variant's beams have the
    foreshortening of geometric stiffening); the boxes have the body's mass and inertia."""
    sc, data = shortened_data("paper-4.1-verification", 0.3, sample_dt=0.01)
    sc = scenario.scenario_from_dict(data, "4.1 shortened", sc.text)
    run = scenario.run_variant(sc, next(v for v in sc.spec.variants if v.name == variant))
    robot, ds = run.robot, results.to_dataset(run)
    d = viewer.scene(robot, ds)
    F, n = d["nFrames"], d["nPoints"]
    pts = _f32(d["points"], F, n, 3)
    pos = _f32(d["pos"], F, d["nBodies"], 3)
    assert n == 2 * viewer.STATIONS and F == 31
    worst = 0.0
    for b in d["bodies"]:
        sh = b["shape"]
        if sh and sh["type"] == "tube":
            xs = np.linspace(0, sh["length"], sh["count"])
            for f in (0, F // 2, F - 1):
                ref = np.array([robot.point(b["name"], [x, 0.0, 0.0], ds.q.values[f])[0] for x in xs])
                worst = max(worst, np.abs(pts[f, sh["first"]:sh["first"] + sh["count"]] - ref).max())
    assert worst < TOL, worst
    for f in (0, F - 1):
        np.testing.assert_allclose(pos[f], robot.body_poses(ds.q.values[f])[0], rtol=0, atol=TOL)
    link3 = next(b for b in d["bodies"] if b["name"] == "link3")["shape"]
    a, bb, c = link3["size"]  # uniform box: I = m/12 (b^2 + c^2), ... = the file's [0.02, 0.11, 0.11] kg m^2
    np.testing.assert_allclose(sorted([(bb**2 + c**2) * 5 / 12, (a**2 + c**2) * 5 / 12, (a**2 + bb**2) * 5 / 12]),
                               [0.02, 0.11, 0.11], rtol=1e-12)
    np.testing.assert_allclose(link3["center"], [0.25, 0, 0], atol=1e-12)


def test_non_finite_samples_end_the_page_and_it_says_so(short):
    path, robot = short
    ds = flexspace.load_result(path).copy(deep=True)
    q = ds.q.values
    q[40:, 5] = np.nan  # from sample 40 (t = 0.2 s) on
    d = viewer.scene(robot, ds)
    t = _f32(d["time"], d["nFrames"])
    assert d["nFrames"] == 20 and t[-1] == pytest.approx(0.19, abs=1e-6)
    assert "from t = 0.2 s on are not shown" in d["notes"][0]
    with pytest.raises(flexspace.ModelError, match=r"q\[3\]\[5\] \('base.qy'\): must be a finite number"):
        robot.body_poses_batch(q[[0, 1, 2, 45]])
    r, A = robot.body_poses_batch(q[:7])
    for k in range(7):
        r1, A1 = robot.body_poses(q[k])
        assert np.array_equal(r[k], r1) and np.array_equal(A[k], A1)


def test_modal_body_nodes(browser, tmp_path):
    """A modal body (a Craig-Bampton beam from scripts/craig_bampton_beam.py) is drawn at its nodes,
    which equal Robot.point at each node; the page draws it without an error."""
    import importlib.util

    import xarray as xr

    spec = importlib.util.spec_from_file_location("cb", Path(__file__).resolve().parents[1] / "scripts"
                                                  / "craig_bampton_beam.py")
    cb = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cb)
    cb.write_npz(tmp_path / "cb_beam.npz", 2.0, 8.0, 8000.0, 8000.0, elements=20, fixed_modes=2)
    d = {"bodies": [{"name": "base", "type": "rigid", "mass": 10.0, "inertia": [1, 1, 1]},
                    {"name": "beam", "type": "modal", "data": "cb_beam.npz"},
                    {"name": "payload", "type": "rigid", "mass": 2.0, "inertia": [0.1] * 3}],
         "joints": [{"name": "ground", "type": "free", "child": "base"},
                    {"name": "clamp", "type": "revolute", "parent": "base", "child": "beam", "axis": [0, 0, 1],
                     "at": [0.5, 0, 0]},
                    {"name": "grip", "type": "fixed", "parent": "beam", "child": "payload", "at": "tip"}]}
    robot = flexspace.robot_from_dict(d, "cb.toml", base_dir=tmp_path)
    rng = np.random.default_rng(0)
    n = 11
    q = np.tile(robot.neutral(), (n, 1))
    q[:, :3] = rng.normal(size=(n, 3))
    q[:, 7:] = rng.normal(scale=0.05, size=(n, robot.nq - 7))  # the hinge angle and 8 modal coordinates
    ds = xr.Dataset({"q": (("time", "q_coord"), q)}, coords={"time": np.arange(n) * 0.01, "q_coord": robot.q_labels},
                    attrs={"status": "ok", "title": "modal body"})
    data = viewer.scene(robot, ds)
    beam = next(b for b in data["bodies"] if b["name"] == "beam")["shape"]
    assert beam["type"] == "nodes" and beam["count"] == viewer.MAX_NODES
    pts = _f32(data["points"], n, data["nPoints"], 3)
    names = robot.description.tree[robot.bodies.index("beam")].body.nodes["names"]
    shown = np.unique(np.linspace(0, len(names) - 1, viewer.MAX_NODES).astype(int))
    for f in (0, n - 1):
        ref = np.array([robot.point("beam", f"node:{names[k]}", q[f])[0] for k in shown])
        np.testing.assert_allclose(pts[f, beam["first"]:beam["first"] + beam["count"]], ref, rtol=0, atol=TOL)
    page = viewer.write_page(robot, ds, tmp_path / "modal.html")
    pg, log = open_page(browser, page)
    pg.locator("#slider").fill(str(n - 1))
    s = state(pg)
    assert s["webgl"] and s["frame"] == n - 1
    np.testing.assert_allclose(s["tip"], robot.point("beam", f"node:{names[shown[-1]]}", q[-1])[0], rtol=0, atol=TOL)
    assert log["errors"] == [] and log["requests"] == []
    pg.close()
