#!/usr/bin/env python3
"""SANS beside krABMaga on krABMaga's own Flockers model, timed alternately in one run.

    python3 benches/peers/run.py [--repeats 5] [--sizes 1000:200,128000:20] [--before SANS]

Builds both sides in release (`sans` at the repository root, `krabmaga_flockers` in
benches/peers, both with their lock files), then for each size runs, in turn and
`--repeats` times over: krABMaga's model for STEPS steps and for 1 step, SANS's
(scenarios/boids.toml scaled to the size: the same density of 0.1 birds per square
metre on a torus of side sqrt(AGENTS / 0.1)) for STEPS steps and for 1 step, on one
thread each. Each side's rate is AGENTS * (STEPS - 1) over the median whole-process time
of the long run minus that of the 1-step run, so start-up, placement and set-up cancel.
Prints each rate in agent-steps per second and SANS's rate over krABMaga's. With
`--before`, an earlier build of `sans` is timed alternately with the two as well (a
change's effect measured in the same run).
"""

import argparse
import json
import math
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[2]
PEERS = ROOT / "benches" / "peers"
DENSITY = 0.1


def build():
    for where in (ROOT, PEERS):
        subprocess.run(["cargo", "build", "--release", "--locked", "--quiet"], cwd=where, check=True)
    return ROOT / "target" / "release" / "sans", PEERS / "target" / "release" / "krabmaga_flockers"


def scale_boids(tmp: pathlib.Path, agents: int, steps: int) -> pathlib.Path:
    """scenarios/boids.toml with `agents` birds for `steps` steps on a flat torus of the
    same density, as files in `tmp`."""
    side = math.sqrt(agents / DENSITY)
    field = tmp / f"flat_{agents}.toml"
    field.write_text(
        f'name = "flat"\ndomain = [0.0, {side!r}, 0.0, {side!r}]\n[[term]]\nkind = "plane"\ngradient = [0.0, 0.0]\n'
    )
    text = (ROOT / "scenarios" / "boids.toml").read_text()
    swaps = {
        "count = 1000": f"count = {agents}",
        "duration_s = 200.0": f"duration_s = {float(steps)!r}",
        'path = "../fields/flat.toml"': f"path = {json.dumps(str(field))}",
    }
    for old, new in swaps.items():
        if old not in text:
            sys.exit(f"scenarios/boids.toml no longer has `{old}`: update benches/peers/run.py")
        text = text.replace(old, new)
    scenario = tmp / f"boids_{agents}_{steps}.toml"
    scenario.write_text(text)
    return scenario


def seconds(command) -> float:
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--sizes", default="1000:200,128000:20", help="AGENTS:STEPS,... (STEPS at least 2)")
    ap.add_argument("--before", help="an earlier `sans` binary, timed alternately beside the two")
    args = ap.parse_args()
    sizes = [tuple(int(x) for x in s.split(":")) for s in args.sizes.split(",")]
    sans, krabmaga = build()
    print(f"machine: {os.cpu_count()} cores; both sides on one thread; median of {args.repeats} runs each")
    sides = {"sans": sans} | ({"before": args.before} if args.before else {})
    head = f"{'agents':>8} {'steps':>6} {'krABMaga agent-steps/s':>24} {'SANS agent-steps/s':>20} {'SANS / krABMaga':>16}"
    print(head + (f" {'before agent-steps/s':>22} {'before / krABMaga':>18}" if args.before else ""))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        for agents, steps in sizes:
            long_run, one_step = scale_boids(tmp, agents, steps), scale_boids(tmp, agents, 1)
            out = tmp / "out"
            sans_cmd = lambda b, s: [b, "run", s, "--out", out, "--force", "--record", "none", "--threads", "1"]
            commands = {
                ("krabmaga", steps): [krabmaga, str(agents), str(steps)],
                ("krabmaga", 1): [krabmaga, str(agents), "1"],
            }
            for side, binary in sides.items():
                commands[(side, steps)] = sans_cmd(binary, long_run)
                commands[(side, 1)] = sans_cmd(binary, one_step)
            times = {key: [] for key in commands}
            for rep in range(args.repeats):
                # Alternate which side goes first, so neither always runs on a warmer machine.
                order = list(commands) if rep % 2 == 0 else list(commands)[2:] + list(commands)[:2]
                for key in order:
                    times[key].append(seconds(commands[key]))
            rate = {}
            for side in ("krabmaga", *sides):
                work = statistics.median(times[(side, steps)]) - statistics.median(times[(side, 1)])
                rate[side] = agents * (steps - 1) / work
            line = f"{agents:>8} {steps:>6} {rate['krabmaga']:>24.3e} {rate['sans']:>20.3e} {rate['sans'] / rate['krabmaga']:>15.2f}x"
            if args.before:
                line += f" {rate['before']:>22.3e} {rate['before'] / rate['krabmaga']:>17.2f}x"
            print(line, flush=True)


if __name__ == "__main__":
    main()
