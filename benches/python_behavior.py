"""How much slower a behaviour written in Python is than SANS's built-in one.

W1 (max_complex.toml: N = 5, 3,000 steps, find_max + attract) three ways, timed side by
side in one process: all built in; `attract` replaced by a Python class that loops over
the neighbours (bit-identical to the built-in, checked first); and by one that uses numpy
on the view's arrays. Also a 1,000-robot flock for 5 steps, where the stepper calls
Python from its parallel stage.

    pip install ./py && python benches/python_behavior.py
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import numpy as np

import sans

ROOT = Path(__file__).resolve().parents[1]


class LoopAttract:
    def vector(self, i, view):
        vx = vy = 0.0
        for ux, uy in view.neighbor_units:
            vx += ux
            vy += uy
        return (vx, vy)


class NumpyAttract:
    def vector(self, i, view):
        return view.neighbor_units.sum(axis=0)


def with_kind(scenario: sans.Scenario, kind: str) -> sans.Scenario:
    d = scenario.to_dict()
    for b in d["behavior"]:
        if b["kind"] == "attract":
            b["kind"] = kind
    return sans.Scenario.from_dict(d, base_dir=ROOT / "scenarios")


def best_of(scenario: sans.Scenario, repeats: int) -> tuple[float, float]:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        sans.run(scenario, every=1000)
        times.append(time.perf_counter() - t)
    return min(times), statistics.median(times)


def main() -> None:
    sans.register_behavior("loop_attract", LoopAttract)
    sans.register_behavior("numpy_attract", NumpyAttract)
    w1 = sans.Scenario.load(ROOT / "scenarios" / "max_complex.toml")
    flock = sans.Scenario.load(ROOT / "scenarios" / "flock.toml").replace(
        **{"swarm.count": 1000, "duration_s": 0.05}
    )
    # The loop version is the built-in law: same positions, bit for bit.
    assert np.array_equal(sans.run(with_kind(w1, "loop_attract")).positions, sans.run(w1).positions)
    for name, base, repeats in [("W1 (N = 5, 3,000 steps)", w1, 5), ("flock (N = 1,000, 5 steps)", flock, 2)]:
        builtin = best_of(base, repeats)
        print(f"{name}")
        print(f"  built-in attract        best {builtin[0] * 1e3:9.1f} ms  median {builtin[1] * 1e3:9.1f} ms")
        for kind in ("loop_attract", "numpy_attract"):
            t = best_of(with_kind(base, kind), repeats)
            print(
                f"  Python {kind:<16} best {t[0] * 1e3:9.1f} ms  median {t[1] * 1e3:9.1f} ms"
                f"  ({t[0] / builtin[0]:.0f}x the built-in)"
            )
        calls = base.count * (base.steps + 1)
        print(f"  ({calls} Python calls per run)")


if __name__ == "__main__":
    main()
