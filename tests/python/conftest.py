"""Shared fixtures: the `sans` binary built by cargo, and a fresh run folder."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def sans_bin() -> pathlib.Path:
    path = pathlib.Path(os.environ.get("SANS_BIN", ROOT / "target" / "release" / "sans"))
    assert path.exists(), f"build it first: cargo build --release ({path})"
    return path


@pytest.fixture
def run(sans_bin, tmp_path):
    """Runs `sans run SCENARIO --out DIR [args]` and returns DIR."""

    def go(scenario: str, *args: str) -> pathlib.Path:
        out = tmp_path / pathlib.Path(scenario).stem
        subprocess.run([str(sans_bin), "run", scenario, "--out", str(out), *args], cwd=ROOT, check=True, capture_output=True)
        return out

    return go
