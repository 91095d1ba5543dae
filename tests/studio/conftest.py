"""The studio's browser tests: `sans studio` started per test, Debian's chromium driven
by Playwright for Python (nothing downloaded: the browser is the system's)."""

import os
import re
import shutil
import subprocess
import textwrap
from pathlib import Path

import pytest
from playwright.sync_api import sync_playwright

REPO = Path(__file__).resolve().parents[2]
SANS = os.environ.get("SANS_BIN", str(REPO / "target" / "release" / "sans"))
# Chromium's flags on a machine with no network and no GPU (a root user needs no-sandbox).
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


class Studio:
    """A running `sans studio`: its URL and its process."""

    def __init__(self, args, cwd):
        self.proc = subprocess.Popen(
            [SANS, "studio", *map(str, args), "--port", "0"],
            cwd=cwd,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        line = self.proc.stdout.readline()
        found = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
        if not found:
            self.proc.kill()
            raise AssertionError(f"sans studio printed {line!r}, stderr {self.proc.stderr.read()!r}")
        self.url = found.group(0)
        self.port = int(found.group(1))

    def stop(self):
        self.proc.terminate()
        try:
            self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.proc.kill()


@pytest.fixture
def studio():
    started = []

    def start(*args, cwd=REPO):
        s = Studio(args, cwd)
        started.append(s)
        return s

    yield start
    for s in started:
        s.stop()


@pytest.fixture(scope="session")
def browser():
    path = shutil.which("chromium") or shutil.which("chromium-browser")
    assert path, "Debian's chromium is not installed (scripts/test.sh installs it)"
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=path, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture
def page(browser):
    context = browser.new_context(viewport={"width": 1500, "height": 1000})
    p = context.new_page()
    errors = []
    p.on("pageerror", lambda e: errors.append(str(e)))
    yield p
    context.close()
    assert not errors, f"the page threw: {errors}"


def small_scenario(folder: Path, name="small", count=5, duration_s=2.0) -> Path:
    """A short five-robot find-max run on the shipped single source."""
    path = folder / f"{name}.toml"
    path.write_text(
        textwrap.dedent(
            f"""\
            # A short find-max run for the studio's tests.
            name = "{name}"
            duration_s = {duration_s}
            dt_s = 0.01

            [field]
            path = "{REPO / 'fields' / 'single_source.toml'}"

            [swarm]
            count = {count}   # N
            speed_mps = 45.0

            [[behavior]]
            kind = "find_max"
            gain = 8.0
            normalize = true

            [[behavior]]
            kind = "attract"
            """
        )
    )
    return path


def small_sweep(folder: Path) -> Path:
    """Two points of swarm.count, two replicas each, every run recorded."""
    small_scenario(folder, duration_s=1.0)
    path = folder / "sweep.toml"
    path.write_text(
        textwrap.dedent(
            """\
            name = "studio-sweep"
            [sweep]
            base = ["small.toml"]
            replicas = 2
            seed = 3
            record = "all"

            [sweep.vary]
            "swarm.count" = [3, 6]
            """
        )
    )
    return path
