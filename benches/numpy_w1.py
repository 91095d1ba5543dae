#!/usr/bin/env python3
"""W1 in NumPy, written as a researcher would, timed beside SANS in one run.

The thesis run of Table 7's R_a = 10 row (scenarios/max_complex.toml): the complex
field, N = 5 omnibots (tau = 1 s), dt 0.01, 30 s, comm range 150 m, speed 45 m/s,
find_max (gain 8, normalised) + attract (gain 1, normalised) + avoid (gain 100), with
N x N arrays per step and the same formulas as spec/model.md, vectorised across robots;
the mean reading is kept per sample for rise time and steady-state error, as SANS's
metrics do.

Usage: python3 benches/numpy_w1.py [path/to/sans]   (needs numpy; see BENCHMARKS.md)
It checks that the NumPy run follows SANS's samples for the first second, then prints
the time per run of each and their ratio.
"""

import csv
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def field(x, y):
    def mound(h, cx, cy):
        return h / (1e-4 * ((x - cx) ** 2 + (y - cy) ** 2) + 1.0)

    r1 = 40.0 / (((0.005 * (y + 75.0)) ** 4 + 1.0) * (4e-5 * (-3.0 * (x - 150.0) + (y + 75.0)) ** 2 + 1.0))
    d1 = np.sqrt((x + 50.0) ** 2 + (y + 75.0) ** 2)
    d2 = np.sqrt((x + 200.0) ** 2 + (y - 250.0) ** 2)
    r2 = 25.0 / (((0.007 * d1) ** 4 + 1.0) * (0.001 * (d2 - 200.0) ** 2 + 1.0))
    dl = np.abs(300.0 * x - 175.0 * y + 3750.0) / np.sqrt(175.0**2 + 300.0**2)
    t = -15.0 / (((0.01 * x) ** 4 + 1.0) * ((0.03 * dl) ** 2 + 1.0))
    return mound(50.0, 215.0, 150.0) + mound(20.0, 0.0, 150.0) + mound(-25.0, -100.0, -150.0) + r1 + r2 + t


def normalized(v):
    n = np.sqrt((v**2).sum(axis=1, keepdims=True))
    return np.where(n < 1e-12, 0.0, v / np.where(n < 1e-12, 1.0, n))


def run(n=5, duration=30.0, dt=0.01, rs=150.0, ra=10.0, speed=45.0, keep=False):
    steps = int(round(duration / dt))
    a = 2 * np.pi * np.arange(n) / n
    p = np.stack([5.0 + 5.0 * np.cos(a), 5.0 + 5.0 * np.sin(a)], axis=1)
    theta = np.zeros(n)
    phi = theta.copy()
    wheels = np.zeros((n, 3))
    mount = 2 * np.pi * np.arange(3) / 3
    r, l = 0.03, 0.1
    jinv = np.stack([-np.sin(mount) / r, np.cos(mount) / r, np.full(3, l / r)], axis=1)
    j = np.linalg.inv(jinv)
    decay = np.exp(-dt / 1.0)
    eye = np.eye(n, dtype=bool)
    means = np.empty(steps + 1)
    trace = []
    for k in range(steps + 1):
        s = field(p[:, 0], p[:, 1])  # 1. sense
        diff = p[None, :, :] - p[:, None, :]  # 2. neighbours: diff[i, j] = p_j - p_i
        d = np.sqrt(diff[..., 0] ** 2 + diff[..., 1] ** 2)
        near = (d < rs) & ~eye
        dsafe = np.where(eye, 1.0, d)
        u = diff / dsafe[..., None]
        q2 = (ra / dsafe) ** 2  # 3. behaviours
        avoid = -(np.where(near & (d < ra), q2 * q2, 0.0)[..., None] * u).sum(axis=1)
        find = (np.where(near, s[None, :] - s[:, None], 0.0)[..., None] * u).sum(axis=1)
        attract = (near[..., None] * u).sum(axis=1)
        v = 100.0 * avoid + 8.0 * normalized(find) + 1.0 * normalized(attract)  # 4. conversion
        big = np.sqrt((v**2).sum(axis=1)) > 1e-12
        phi = np.where(big, np.arctan2(v[:, 1], v[:, 0]), phi)
        means[k] = s.mean()
        if keep:
            trace.append(p.copy())
        if k == steps:
            break
        vs = speed * np.stack([np.cos(phi), np.sin(phi)], axis=1)  # 5. robot
        c, sn = np.cos(theta), np.sin(theta)
        b = np.stack([c * vs[:, 0] + sn * vs[:, 1], -sn * vs[:, 0] + c * vs[:, 1], np.zeros(n)], axis=1)
        cmd = b @ jinv.T
        wheels = cmd + (wheels - cmd) * decay
        body = wheels @ j.T
        vw = np.stack([c * body[:, 0] - sn * body[:, 1], sn * body[:, 0] + c * body[:, 1]], axis=1)
        p = p + dt * vw  # 6. integrate
        theta = theta + dt * body[:, 2]
    s_star = 69.21324797  # the global maximum (sans field info fields/complex.toml)
    m0 = means[0]
    risen = np.nonzero(means >= m0 + 0.9 * (s_star - m0))[0]
    rise = risen[0] * dt if len(risen) else None
    tail = int(np.ceil(0.1 * (steps + 1)))
    sse = abs(s_star - means[-tail:].mean())
    return (rise, sse, trace) if keep else (rise, sse)


def best_of(f, repeats):
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t)
    return best


def main():
    sans = sys.argv[1] if len(sys.argv) > 1 else str(ROOT / "target" / "release" / "sans")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        subprocess.run([sans, "run", "scenarios/max_complex.toml", "--out", str(out)], cwd=ROOT, check=True, capture_output=True)
        with open(out / "samples.csv", newline="") as f:
            rows = [(float(r["x_m"]), float(r["y_m"])) for r in csv.DictReader(f)]
        _, _, trace = run(duration=1.0, keep=True)
        worst = max(abs(trace[k][i][c] - rows[k * 5 + i][c]) for k in range(len(trace)) for i in range(5) for c in range(2))
        print(f"NumPy vs SANS positions over the first second: max difference {worst:.2e} m")
        assert worst < 1e-6, "the NumPy run is not the SANS run"
        numpy_s = best_of(run, 3)
        cli = lambda: subprocess.run([sans, "run", "scenarios/max_complex.toml", "--record", "none", "--out", str(Path(tmp) / "t"), "--force"], cwd=ROOT, check=True, capture_output=True)
        sans_s = best_of(cli, 10)
    print(f"NumPy: {numpy_s * 1e3:.1f} ms per run (best of 3)")
    print(f"SANS CLI, whole process (load, extrema search, run, metrics.json): {sans_s * 1e3:.1f} ms (best of 10)")
    print(f"ratio NumPy / SANS CLI: {numpy_s / sans_s:.0f}x")
    print("(criterion's w1_thesis_run/one_run_1_thread gives SANS's run alone; see BENCHMARKS.md)")


if __name__ == "__main__":
    os.chdir(ROOT)
    main()
