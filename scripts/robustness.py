#!/usr/bin/env python3
"""Writes the tables of docs/robustness.md from the robustness sweeps' outputs.

Usage: python3 scripts/robustness.py OUT_DIR > tables.md
where OUT_DIR holds `sans sweep scenarios/<name>.toml --out OUT_DIR/<name>` for
robust_failures, robust_sensor, robust_lag, robust_comm and robust_obstacles (standard
library only). Success rates carry a 95% Wilson interval; the metrics, the sweep's
Student-t 95% intervals from summary.csv.
"""

import csv
import math
import sys
from pathlib import Path

from reproduction import cell as ci_cell

SWEEPS = [
    ("robust_failures", ["failures.count", "failures.mode"], "Robot failures 5 s in (10 robots)"),
    ("robust_sensor", ["sensor.noise_sd"], "Sensor noise (10 robots)"),
    ("robust_lag", ["sensor.delay_steps", "sensor.tau_s"], "Sensor delay (steps of 0.01 s) and lag (10 robots)"),
    ("robust_comm", ["comm.drop_probability", "comm.delay_steps"], "Lost and late messages (10 robots)"),
    ("robust_obstacles", ["swarm.count"], "An obstacle field on the way to the maximum"),
]

EXTREMUM = [("rise_time_s", "rise time (s)"), ("steady_state_error", "steady-state error")]
CONTOUR = [("time_to_contour_s", "time to contour (s)"), ("percent_time_in_buffer", "% in buffer")]


def wilson(successes, n, z=1.96):
    if n == 0:
        return None
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return p, max(0.0, centre - half), min(1.0, centre + half)


def cell(row, metric):
    n = row.get(f"{metric}_n", "0")
    return ci_cell(row, metric) + (f" (n {n})" if n and n != "0" else "")


def rate(row):
    runs = int(row["runs"])
    if not row["success_rate"]:
        return "-"
    p = float(row["success_rate"])
    w = wilson(round(p * runs), runs)
    return f"{w[0]:.2f} [{w[1]:.2f}, {w[2]:.2f}]"


def table(out, sweep, keys, title):
    path = Path(out) / sweep / "summary.csv"
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    print(f"\n### {title}\n")
    for base in dict.fromkeys(r["base"] for r in rows):
        metrics = CONTOUR if base.startswith("contour") else EXTREMUM
        extra = [("obstacle_contacts", "obstacle stops")] if sweep == "robust_obstacles" else []
        head = " | ".join(keys + [label for _, label in metrics + extra] + ["success rate [95% CI]", "failed runs"])
        print(f"**{base}**\n")
        print(f"| {head} |")
        print("|" + "---|" * (len(keys) + len(metrics) + len(extra) + 2))
        for r in (r for r in rows if r["base"] == base):
            cells = [r[k] for k in keys] + [cell(r, m) for m, _ in metrics + extra] + [rate(r), r["failed"]]
            print("| " + " | ".join(cells) + " |")
        print()


def main():
    out = sys.argv[1]
    for sweep, keys, title in SWEEPS:
        table(out, sweep, keys, title)


if __name__ == "__main__":
    main()
