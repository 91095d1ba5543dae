#!/usr/bin/env python3
"""Checks that the wheel's build and `cargo doc` resolve every crate's features as the tests do.

    python3 scripts/check_features.py

`cargo test --workspace` and `cargo clippy --all-targets` resolve features over every
package of the workspace, dev-dependencies included. Two builds resolve fewer packages,
and where a crate they need gets fewer features, cargo builds it a second time, and
everything above it with it:
- maturin builds the wheel with `-p sans-py` alone: py/Cargo.toml names the features
  the tests turn on, so the wheel's build reuses the test build's crates (the SANS
  crates among them);
- `cargo doc --workspace` leaves the dev-dependencies out: `sans-testbed`'s feature
  `doc-resolution` names the two crates whose features they widen, so the docs reuse
  the dependencies clippy checked (Zenoh's stack among them).
This script lists, from `cargo tree`, every crate whose features differ between the tests'
resolution and either of the two (for the target and for build scripts and procedural
macros alike) and exits 1 if there is one.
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


def differing(narrow: dict[str, set[str]], wide: dict[str, set[str]], how: str, skip: str = "") -> int:
    """Prints each package `narrow` builds with features `wide` does not, but `skip`; their count."""
    differ = sorted(
        p for p, sets in narrow.items() if not p.startswith(f"{skip} ") and not sets <= wide.get(p, set())
    )
    for package in differ:
        print(f"{package}: {how} has {sorted(narrow[package])}, the tests' {sorted(wide.get(package, set()))}")
    return len(differ)


def main() -> int:
    # The tests' selection, as `cargo test --workspace` makes it (dev-dependencies
    # included); the wheel's, as maturin makes it (py/pyproject.toml's features); the
    # docs', as scripts/test.sh's `cargo doc` makes it.
    workspace = features("--workspace", "-e", "dev")
    wheel = features("-p", "sans-py", "-F", "pyo3/extension-module")
    docs = features("--workspace", "-F", "sans-testbed/doc-resolution")
    bad = False
    if n := differing(wheel, workspace, "the wheel's build"):
        print(f"{n} crates would be built twice: name the tests' features for them in py/Cargo.toml", file=sys.stderr)
        bad = True
    # `sans-testbed` itself has the feature `doc-resolution` in the docs' resolution: a
    # crate the docs check anew anyway (a second or so).
    if n := differing(docs, workspace, "cargo doc", skip="sans-testbed"):
        print(
            f"{n} crates would be checked twice: name the tests' features for them in crates/sans-testbed/Cargo.toml "
            "(feature `doc-resolution`)",
            file=sys.stderr,
        )
        bad = True
    if bad:
        return 1
    print(f"the wheel's {len(wheel)} crates and the docs' {len(docs)} have the tests' features")
    return 0


if __name__ == "__main__":
    sys.exit(main())
