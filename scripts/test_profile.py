#!/usr/bin/env python3
"""Writes the test build's profile: the crates whose speed no check depends on, unoptimised.

    python3 scripts/test_profile.py > target/test-profile.toml
    cargo test --workspace --release --locked --config target/test-profile.toml

`cargo test --release` builds everything at the release profile's opt-levels, as
`cargo install` does. Two kinds of crate are built there for speed that no check needs:
- the crates only testbed mode uses (Zenoh's stack and what only it needs, and
  `sans-testbed` itself): the checks drive a few robots at 10 Hz, where their speed is
  the installed command's concern (`cargo bench --bench testbed`), not the tests';
- `TEST_ONLY` below: dev-dependencies the test build compiles but barely runs.
At opt-level 0 they compile in a fraction of the time (BENCHMARKS.md, speed round 3:
the test build's profile). Opt-levels
change no result in Rust (no fast-math, no contraction), so the outputs are the same
bits. The testbed-only crates are found from `cargo tree`: those under `sans-testbed`
that neither the command without testbed mode (`--no-default-features`) nor the wheel
needs, so the wheel's build still reuses the test build's crates.
"""

import sys

from check_features import features

#: Dev-dependencies built by `cargo test` but never run there (criterion: the benches),
#: or run once for a few values (pxfm: the modified Bessel function in the plume's test).
TEST_ONLY = ["criterion", "pxfm"]


def packages(*selection: str) -> set[str]:
    """The names of the packages in a `cargo tree` resolution (`check_features.features`)."""
    return {package.split()[0] for package in features(*selection)}


def main() -> int:
    testbed = packages("-p", "sans-testbed")
    # The wheel's resolution as maturin makes it (py/pyproject.toml's features).
    wheel = packages("-p", "sans-py", "-F", "pyo3/extension-module")
    others = packages("-p", "sans", "--no-default-features") | wheel
    unoptimised = sorted((testbed - others) | set(TEST_ONLY))
    if "zenoh" not in unoptimised:
        print("zenoh is not among testbed mode's own crates: has the workspace changed?", file=sys.stderr)
        return 1
    print("# The test build's profile (scripts/test_profile.py): not optimised, as no check needs their speed.")
    for name in unoptimised:
        print(f'[profile.release.package."{name}"]\nopt-level = 0')
    return 0


if __name__ == "__main__":
    sys.exit(main())
