"""The swarm against the cluster-space baseline, with the numbers of
docs/swarm-vs-cluster.md: success, time to the feature and smoothness, with and
without a failed robot.

Both controllers run on the composite field from the same twelve starts as
scenarios/swarm_vs_cluster.toml. The swarms are max_complex.toml and
contour_complex.toml; the clusters are cluster_max.toml and cluster_contour.toml.
Smoothness is the robots' mean turning rate: how fast the direction of each working,
moving robot's step changes, in rad/s, over the whole run and on the way to the
feature (until the rise time or the time to the contour).

    pip install ./py
    python examples/swarm_vs_cluster.py            # the table, in markdown
    python examples/swarm_vs_cluster.py --quick    # two starts only
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import sans

ROOT = Path(__file__).resolve().parents[1]

CENTRES = [[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0]]
TURNS = [0.0, 0.7, 1.4]
FAILURES = {
    "none": [],
    "robot 1 silent at 5 s": [{"robot": 1, "at_s": 5.0, "mode": "silent"}],
    "robot 1 static at 5 s": [{"robot": 1, "at_s": 5.0, "mode": "static"}],
}
TASKS = {
    "maximum": ("rise_time_s", ["max_complex.toml", "cluster_max.toml"]),
    "contour -15": ("time_to_contour_s", ["contour_complex.toml", "cluster_contour.toml"]),
}


def turning_rate(run: sans.Run, until_s: float | None = None) -> float:
    """The mean |change of step direction| per second over working, moving robots
    (before ``until_s`` when given)."""
    keep = len(run.t) if until_s is None else max(3, int(np.searchsorted(run.t, until_s)) + 1)
    positions, working = run.positions[:keep], run.working[:keep]
    step = np.diff(positions, axis=0)  # [S-1, N, 2]
    angle = np.arctan2(step[..., 1], step[..., 0])
    moving = (np.hypot(step[..., 0], step[..., 1]) > 1e-6) & working[1:]
    turn = np.abs((np.diff(angle, axis=0) + np.pi) % (2 * np.pi) - np.pi)
    both = moving[1:] & moving[:-1]
    dt = run.t[1] - run.t[0]
    return float(turn[both].mean() / dt) if both.any() else float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="two starts instead of twelve")
    args = parser.parse_args()
    starts = [(c, t) for c in CENTRES for t in TURNS]
    if args.quick:
        starts = starts[:2]
    print("| task | controller | failure | success | time to feature (s) | turning, whole run (rad/s) | turning, on the way (rad/s) |")
    print("|---|---|---|---|---|---|---|")
    for task, (time_key, files) in TASKS.items():
        for file in files:
            base = sans.Scenario.load(ROOT / "scenarios" / file)
            for failure, scheduled in FAILURES.items():
                ok, times, turns, approach = 0, [], [], []
                for centre, turn in starts:
                    changes = {"initial.center": centre, "initial.rotation_rad": turn}
                    if scheduled:
                        changes["failures.scheduled"] = scheduled
                    run = sans.run(base.replace(**changes))
                    ok += run.metrics["success"] is True
                    if run.metrics[time_key] is not None:
                        times.append(run.metrics[time_key])
                    turns.append(turning_rate(run))
                    approach.append(turning_rate(run, run.metrics[time_key]))
                t = f"{np.mean(times):.2f} ({len(times)} of {len(starts)})" if times else "-"
                name = f"{'cluster' if file.startswith('cluster') else 'swarm'} ({base.count} robots)"
                print(f"| {task} | {name} | {failure} | {ok} of {len(starts)} | {t} | {np.nanmean(turns):.2f} | {np.nanmean(approach):.2f} |")


if __name__ == "__main__":
    main()
