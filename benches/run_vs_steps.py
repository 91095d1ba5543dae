#!/usr/bin/env python3
"""A whole `sans run` against its own steps, within one process (issue 22).

    python3 benches/run_vs_steps.py [--sans BIN]... [--repeats 3] [SCENARIO...]

For each scenario (default: benches/scenarios/w2_10000.toml and w2_1000000.toml) runs
`BIN run SCENARIO --record none --threads 1 --profile` `--repeats` times, the binaries
given by `--sans` taken in turn (so two builds are compared on the same clock), and
prints each process's wall time, the total of its own stage timers (the steps) and the
ratio of the two: what the run pays beyond its steps (reading the scenario and the
field, drawing the start, the metrics file, the process itself).
"""

import argparse
import pathlib
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
DEFAULT = [ROOT / "benches" / "scenarios" / "w2_10000.toml", ROOT / "benches" / "scenarios" / "w2_1000000.toml"]


def stage_total(stdout: str) -> float:
    """The `total` line of `--profile`'s stage times, seconds."""
    for line in stdout.splitlines():
        fields = line.split()
        if len(fields) >= 3 and fields[0] == "total" and fields[2] == "s":
            return float(fields[1])
    raise SystemExit(f"no stage total in the output:\n{stdout}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sans", action="append", type=pathlib.Path, help="a sans binary (repeat to alternate several)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("scenarios", nargs="*", type=pathlib.Path)
    args = parser.parse_args()
    binaries = args.sans or [ROOT / "target" / "release" / "sans"]
    scenarios = args.scenarios or DEFAULT
    print(f"{'scenario':<20} {'binary':<28} {'wall s':>8} {'steps s':>8} {'ratio':>6}")
    with tempfile.TemporaryDirectory() as out:
        for scenario in scenarios:
            for _ in range(args.repeats):
                for sans in binaries:
                    command = [str(sans), "run", str(scenario), "--record", "none", "--threads", "1", "--profile",
                               "--force", "--out", out]
                    start = time.perf_counter()
                    done = subprocess.run(command, capture_output=True, text=True)
                    wall = time.perf_counter() - start
                    if done.returncode != 0:
                        print(done.stderr, file=sys.stderr)
                        return done.returncode
                    steps = stage_total(done.stdout)
                    print(f"{scenario.name:<20} {str(sans)[-28:]:<28} {wall:8.3f} {steps:8.3f} {wall / steps:6.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
