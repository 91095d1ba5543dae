#!/usr/bin/env python3
"""Checks that the wheel's build resolves every crate's features as the workspace's does.

    python3 scripts/check_features.py

`cargo test --workspace` resolves features over every package of the workspace; maturin
builds the wheel with `-p sans-py` alone. Where a crate the wheel needs gets fewer
features in the wheel's resolution, cargo builds it a second time, and everything above
it (the SANS crates included) with it. py/Cargo.toml names those features so the two
resolutions agree, and the wheel's build reuses the test build's crates. This script
lists, from `cargo tree`, every crate whose features differ between the two (for the
target and for build scripts and procedural macros alike) and exits 1 if there is one.
"""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def features(*selection: str) -> dict[str, set[str]]:
    """Each package of a `cargo tree` resolution, with the feature sets it is built with."""
    out = subprocess.run(
        ["cargo", "tree", "--locked", *selection, "-e", "normal,build", "-f", "{p}|{f}", "--prefix", "none"],
        cwd=ROOT,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    sets: dict[str, set[str]] = {}
    for line in out.splitlines():
        package, _, found = line.removesuffix(" (*)").partition("|")
        if package:
            sets.setdefault(package, set()).add(found)
    return sets


def main() -> int:
    # The workspace's own selection, as `cargo test --workspace` makes it (dev-dependencies
    # included), and the wheel's, as maturin makes it (py/pyproject.toml's features).
    workspace = features("--workspace", "-e", "dev")
    wheel = features("-p", "sans-py", "-F", "pyo3/extension-module")
    differ = sorted(p for p, sets in wheel.items() if not sets <= workspace.get(p, set()))
    for package in differ:
        print(f"{package}: the wheel's build has {sorted(wheel[package])}, the workspace's {sorted(workspace.get(package, set()))}")
    if differ:
        print(
            f"{len(differ)} crates would be built twice: name the workspace's features for them in py/Cargo.toml",
            file=sys.stderr,
        )
        return 1
    print(f"the wheel's {len(wheel)} crates have the workspace's features")
    return 0


if __name__ == "__main__":
    sys.exit(main())
