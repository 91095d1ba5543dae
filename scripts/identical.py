#!/usr/bin/env python3
"""Checks that the engine's outputs are bit-identical to the ones recorded in
tests/identical.sha256: every shipped scenario's samples.csv, metrics.json and
mission.csv (`sans run`), and the runs.csv and recorded runs of sweeps that turn every
real-world model on, a large swarm (the grid search, the parallel stages), velocity
commands and a wrapped world.

    python3 scripts/identical.py            # every case, against the manifest
    python3 scripts/identical.py --quick    # the cut-down set CI runs (scripts/test.sh)
    python3 scripts/identical.py --write    # record the manifest (after a deliberate change)

The binary is target/release/sans unless --sans names another. A change that moves a
bit of any output fails here, naming the file; a deliberate change of results rewrites
the manifest in the same commit, and CHANGELOG.md says why.
"""

from __future__ import annotations

import argparse
import hashlib
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MANIFEST = ROOT / "tests" / "identical.sha256"
SCENARIOS = ROOT / "scenarios"

# The shipped scenarios CI runs in --quick: one of each kind of step (the plain model,
# obstacles, a mission, cluster control, each new primitive, testbed defaults).
QUICK_RUNS = [
    "goto",
    "flock",
    "boids",
    "max_obstacles",
    "map_maxima",
    "cluster_max",
    "contour",
    "ridge",
    "front",
    "saddle",
    "testbed_min",
]

REAL_WORLD = """
[sweep.set]
"swarm.count" = 600
"duration_s" = 6.0
"comm.drop_probability" = 0.1
"comm.delay_steps" = 3
"comm.position_sd_m" = 0.2
"sensor.noise_sd" = 0.5
"sensor.delay_steps" = 2
"sensor.tau_s" = 0.3
"sensor.quantum" = 0.05
"sensor.gain_sd" = 0.05
"sensor.offset_sd" = 0.1
"actuation.bearing_sd_rad" = 0.05
"actuation.speed_sd" = 0.05
"failures.rate_per_s" = 0.02

[sweep.vary]
"failures.mode" = ["silent", "static", "stuck"]
"""

# Sweeps written beside a temporary folder, their bases by absolute path: name, base
# scenarios, the rest of the file.
SWEEPS = {
    "real_world_large": (["max_complex.toml", "contour_complex.toml"], REAL_WORLD),
    "real_world_small": (
        ["max_complex.toml"],
        REAL_WORLD.replace('"swarm.count" = 600', '"swarm.count" = 12').replace('"duration_s" = 6.0', '"duration_s" = 20.0'),
    ),
    "velocity_torus": (
        ["boids.toml", "flock.toml"],
        """
[sweep.set]
"duration_s" = 10.0

[sweep.vary]
"swarm.command" = ["bearing", "velocity"]
""",
    ),
    "large_plain": (
        ["max_complex.toml", "flock.toml"],
        """
[sweep.set]
"duration_s" = 5.0

[sweep.vary]
"swarm.count" = [300, 2000]
""",
    ),
}

# The shipped sweeps run with one replica (their real-world grids).
SHIPPED_SWEEPS = ["robust_comm", "robust_failures", "robust_sensor", "robust_lag", "robust_obstacles"]
QUICK_SWEEPS = ["real_world_large", "real_world_small", "velocity_torus", "robust_failures"]


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def run(cmd: list[str]) -> None:
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        sys.exit(f"identical.py: `{' '.join(cmd)}` failed ({done.returncode}):\n{done.stderr}")


def cases(quick: bool) -> tuple[list[str], list[str]]:
    shipped = sorted(
        p.stem for p in SCENARIOS.glob("*.toml") if "[sweep]" not in p.read_text(encoding="utf-8")
    )
    runs = [s for s in shipped if s in QUICK_RUNS] if quick else shipped
    sweeps = QUICK_SWEEPS if quick else [*SWEEPS, *SHIPPED_SWEEPS]
    return runs, sweeps


def outputs(sans: str, quick: bool, tmp: Path) -> dict[str, str]:
    """Every case's output files, by `case/file`, hashed."""
    runs, sweeps = cases(quick)
    found: dict[str, str] = {}
    for name in runs:
        out = tmp / name
        run([sans, "run", str(SCENARIOS / f"{name}.toml"), "--out", str(out), "--threads", "2"])
        # (run.mcap is compressed and names the scenario by absolute path: not compared.)
        for f in ["samples.csv", "metrics.json", "mission.csv"]:
            if (out / f).exists():
                found[f"run/{name}/{f}"] = digest(out / f)
    for name in sweeps:
        out = tmp / f"sweep-{name}"
        if name in SWEEPS:
            bases, rest = SWEEPS[name]
            listed = ", ".join(f'"{SCENARIOS / b}"' for b in bases)
            file = tmp / f"{name}.toml"
            file.write_text(
                f'name = "{name}"\n\n[sweep]\nbase = [{listed}]\nreplicas = 1\nseed = 7\nrecord = "all"\n{rest}',
                encoding="utf-8",
            )
            run([sans, "sweep", str(file), "--out", str(out), "--jobs", "2"])
        else:
            run([sans, "sweep", str(SCENARIOS / f"{name}.toml"), "--out", str(out), "--jobs", "2", "--replicas", "1"])
        found[f"sweep/{name}/runs.csv"] = digest(out / "runs.csv")
        for f in sorted((out / "runs").glob("*/samples.csv")) if (out / "runs").exists() else []:
            found[f"sweep/{name}/{f.parent.name}/samples.csv"] = digest(f)
    return found


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="the cut-down set CI runs")
    parser.add_argument("--write", action="store_true", help="record the manifest instead of checking it")
    parser.add_argument("--sans", default=str(ROOT / "target" / "release" / "sans"), help="the sans binary")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="sans-identical-") as tmp:
        found = outputs(args.sans, args.quick and not args.write, Path(tmp))
    if args.write:
        MANIFEST.write_text("".join(f"{h}  {k}\n" for k, h in sorted(found.items())), encoding="utf-8")
        print(f"identical.py: recorded {len(found)} outputs in {MANIFEST.relative_to(ROOT)}")
        return 0
    expected = dict(
        (line.split("  ", 1)[1], line.split("  ", 1)[0]) for line in MANIFEST.read_text(encoding="utf-8").splitlines()
    )
    wrong = [k for k, h in sorted(found.items()) if expected.get(k) != h]
    missing = [k for k in expected if k not in found and (not args.quick or k.split("/")[1] in sum(cases(True), []))]
    for k in wrong:
        print(f"identical.py: {k} differs from {MANIFEST.relative_to(ROOT)}" + ("" if k in expected else " (not recorded)"))
    for k in missing:
        print(f"identical.py: {k} was recorded but not written")
    if wrong or missing:
        return 1
    print(f"identical.py: {len(found)} outputs bit-identical to {MANIFEST.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
