#!/usr/bin/env python3
"""Frames per second the studio's page draws at 10^2, 10^3 and 10^4 robots.

    python3 benches/studio_fps.py [--sans target/release/sans] [--seconds 5]

Starts `sans studio benches/scenarios/studio_swarm.toml`, opens it in Debian's
chromium (headless, software rendering) driven by Playwright for Python, sets
`swarm.count` with the page's own control, plays as fast as it goes drawing every
step, and counts the frames the page drew (each one a frame the server stepped,
sent and the page drew). Prints a Markdown table (BENCHMARKS.md, The studio).
"""

import argparse
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

from playwright.sync_api import sync_playwright

REPO = Path(__file__).resolve().parents[1]
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
        "--disable-component-update", "--disable-sync"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sans", default=str(REPO / "target" / "release" / "sans"))
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--counts", default="100,1000,10000")
    a = ap.parse_args()
    proc = subprocess.Popen([a.sans, "studio", "benches/scenarios/studio_swarm.toml", "--port", "0"], cwd=REPO,
                            stdout=subprocess.PIPE, text=True)
    url = re.search(r"http://\S+/", proc.stdout.readline()).group(0)
    rows = []
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=shutil.which("chromium"), args=ARGS)
            page = browser.new_page(viewport={"width": 1500, "height": 1000})
            page.goto(url)
            page.wait_for_function("window.sansStudio.connected")
            page.select_option("#speed", "0")
            for n in map(int, a.counts.split(",")):
                control = page.locator('[data-key="swarm.count"]')
                control.fill(str(n))
                control.press("Enter")
                page.wait_for_function(f"document.querySelector('[data-testid=robot-count]').textContent === '{n}'",
                                       timeout=60_000)
                page.get_by_test_id("play").click()
                page.wait_for_timeout(1000)
                f0, k0, t0 = page.evaluate("window.sansStudio.framesDrawn"), page.evaluate("window.sansStudio.lastK"), time.monotonic()
                page.wait_for_timeout(a.seconds * 1000)
                f1, k1, t1 = page.evaluate("window.sansStudio.framesDrawn"), page.evaluate("window.sansStudio.lastK"), time.monotonic()
                page.get_by_test_id("pause").click()
                page.wait_for_timeout(300)
                rows.append((n, (f1 - f0) / (t1 - t0), (k1 - k0) / (t1 - t0)))
                print(f"{n} robots: the last frame took {page.evaluate('window.sansStudio.drawMs'):.1f} ms to draw", file=sys.stderr)
            browser.close()
    finally:
        proc.terminate()
    print("| robots | frames drawn per second | steps per second |")
    print("|---:|---:|---:|")
    for n, fps, steps in rows:
        print(f"| {n:,} | {fps:.0f} | {steps:.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
