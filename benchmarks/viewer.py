"""How fast the viewer page is built and opens (docs/viewer.md "Sizes and speed"). Never part of the
test suite. Run: ``.venv/bin/python benchmarks/viewer.py`` (needs /usr/bin/chromium and Playwright,
the test extra).

A 10 s run of the paper robot sampled at 100 Hz (paper-4.2-friction, ideal joints: 1001 frames):
the page's size, the time to build it (best of 3), and the time from navigation to the first
picture drawn in headless Chromium with software WebGL (window.flexspaceViewer.readyMs; the best of 3
loads in a running browser, and the first load of a fresh browser).
"""

from __future__ import annotations

import sys
import tempfile
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from flexspace.io import results, scenario, viewer  # noqa: E402
from test_viewer import ARGS, CHROMIUM  # noqa: E402  (the browser flags the test uses)


def main():
    sc = scenario.load_scenario("paper-4.2-friction")
    data = tomllib.loads(sc.text)
    data["duration"] = 10.0
    data["integrator"]["sample_dt"] = 0.01
    data["variants"] = [v for v in data["variants"] if v["name"] == "ideal"]
    sc = scenario.scenario_from_dict(data, "4.2 ideal joints, 10 s", sc.text)
    run = scenario.run_variant(sc, sc.spec.variants[0])
    ds = results.to_dataset(run)
    out = Path(tempfile.mkdtemp()) / "ten.html"
    builds = []
    for _ in range(3):
        t0 = time.perf_counter()
        viewer.write_page(run.robot, ds, out)
        builds.append(time.perf_counter() - t0)
    print(f"page: {out.stat().st_size / 1e6:.2f} MB for {ds.time.size} samples; built in {min(builds):.3f} s (best of 3)")

    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        ready = []
        for _ in range(4):
            pg = b.new_page(viewport={"width": 1100, "height": 650})
            pg.goto(out.as_uri())
            pg.wait_for_function("window.flexspaceViewer && window.flexspaceViewer.ready", timeout=30000)
            ready.append(pg.evaluate("window.flexspaceViewer.readyMs"))
            pg.close()
        b.close()
    print(f"opens (navigation to first picture drawn): {min(ready[1:]):.0f} ms (best of 3 in a running browser), "
          f"{ready[0]:.0f} ms (first load of a fresh browser)")


if __name__ == "__main__":
    main()
