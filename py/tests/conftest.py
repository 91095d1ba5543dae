"""Fixtures for the tests of the installed `sans` wheel (not the source tree)."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]

SCENARIOS = sorted(
    p.name for p in (ROOT / "scenarios").glob("*.toml") if "[sweep]" not in p.read_text()
)
SWEEPS = sorted(p.name for p in (ROOT / "scenarios").glob("*.toml") if "[sweep]" in p.read_text())


@pytest.fixture(autouse=True)
def at_root(monkeypatch):
    """Every test runs from the repository root, where the shipped files are."""
    monkeypatch.chdir(ROOT)


@pytest.fixture(scope="session")
def sans_bin() -> pathlib.Path:
    path = pathlib.Path(os.environ.get("SANS_BIN", ROOT / "target" / "release" / "sans"))
    assert path.exists(), f"build it first: cargo build --release ({path})"
    return path


@pytest.fixture
def cli(sans_bin):
    """Runs the `sans` command from the repository root; returns the CompletedProcess."""

    def go(*args: str, check: bool = True) -> subprocess.CompletedProcess:
        return subprocess.run([str(sans_bin), *args], cwd=ROOT, check=check, capture_output=True, text=True)

    return go


def test_the_wheel_is_installed_not_the_source():
    import sans

    where = pathlib.Path(sans.__file__).resolve()
    assert "site-packages" in where.parts, where


# The tests that wait longest in real time (the emulated testbed's drives, 12-31 s each,
# and the type checks and interrupts) come first in the collection. Under
# `--dist worksteal` (scripts/test.sh) the first worker starts them at once, and the
# others, done with their own share, take its remaining tests from the end of its queue:
# 61.6 s here against 66.3 s in the plain order (BENCHMARKS.md, "2026-12-25, morning").
FIRST = ("test_testbed.py", "test_types.py", "test_interrupt.py")


def pytest_collection_modifyitems(items):
    items.sort(key=lambda item: item.path.name not in FIRST)
