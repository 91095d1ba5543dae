#!/usr/bin/env python3
"""The README's pictures of the studio, one a view: docs/images/studio-*.png.

    python3 scripts/studio_screenshots.py [--sans target/release/sans]

Needs Playwright for Python (`pip install -r tests/studio/requirements.txt`) and
Debian's chromium. Plays scenarios/contour_complex.toml in the studio (set up and
watch), opens the 3D view, replays the run folder `sans run` writes of it, and runs a
small sweep of scenarios/find_max_source.toml (swarm.count 3, 5, 7; 3 replicas).
"""

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

from playwright.sync_api import expect, sync_playwright

REPO = Path(__file__).resolve().parents[1]
IMAGES = REPO / "docs" / "images"
# Software WebGL (SwiftShader) for the 3D view on a machine without a GPU.
ARGS = ["--no-sandbox", "--disable-quic", "--no-first-run", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


def studio(sans, target, cwd):
    proc = subprocess.Popen([sans, "studio", str(target), "--port", "0"], cwd=cwd, stdout=subprocess.PIPE, text=True)
    return proc, re.search(r"http://\S+/", proc.stdout.readline()).group(0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sans", default=str(REPO / "target" / "release" / "sans"))
    a = ap.parse_args()
    IMAGES.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as pw:
        tmp = Path(tmp)
        browser = pw.chromium.launch(executable_path=shutil.which("chromium"), args=ARGS)
        page = browser.new_page(viewport={"width": 1500, "height": 1050})

        proc, url = studio(a.sans, "scenarios/contour_complex.toml", REPO)
        page.goto(url)
        expect(page.get_by_test_id("step-count")).to_have_text("0")
        page.select_option("#speed", "10")
        page.get_by_test_id("play").click()
        page.wait_for_function("Number(document.querySelector('[data-testid=step-count]').textContent) >= 2500",
                               timeout=120_000)
        page.get_by_test_id("pause").click()
        page.wait_for_timeout(500)
        page.screenshot(path=str(IMAGES / "studio-watch.png"))
        page.click("#view3d-panel summary")
        page.wait_for_timeout(1500)
        page.mouse.move(10, 10)
        page.locator("#view3d").screenshot(path=str(IMAGES / "studio-3d.png"))
        proc.terminate()

        subprocess.run([a.sans, "run", str(REPO / "scenarios" / "max_complex.toml"), "--out", str(tmp / "run"),
                        "--record", "every=5"], check=True, capture_output=True)
        proc, url = studio(a.sans, "run", tmp)
        page.goto(url)
        expect(page.get_by_test_id("scrubber")).to_be_visible()
        page.get_by_test_id("scrubber").fill("250")
        expect(page.get_by_test_id("step-count")).to_have_text("250")
        page.wait_for_timeout(500)
        page.screenshot(path=str(IMAGES / "studio-replay.png"))
        proc.terminate()

        (tmp / "sweep.toml").write_text(textwrap.dedent(f"""\
            name = "studio-sweep"
            [sweep]
            base = ["{REPO / 'scenarios' / 'find_max_source.toml'}"]
            replicas = 3
            seed = 1
            record = "first-replica"
            [sweep.vary]
            "swarm.count" = [3, 5, 7]
            "initial.center" = {{ uniform = [[-20.0, 20.0], [-20.0, 20.0]] }}
            """))
        proc, url = studio(a.sans, "sweep.toml", tmp)
        page.goto(url)
        expect(page.get_by_test_id("sweep-progress")).to_have_attribute("data-state", "finished", timeout=120_000)
        page.wait_for_timeout(500)
        page.locator("#sweep").screenshot(path=str(IMAGES / "studio-sweep.png"))
        proc.terminate()
        browser.close()
    for name in ["watch", "3d", "replay", "sweep"]:
        print(IMAGES / f"studio-{name}.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
