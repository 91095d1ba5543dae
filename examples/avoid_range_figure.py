"""Thesis Figures 45 and 46 from Python: maximum finding on the complex field with the
obstacle avoidance range at its two extremes, R_a = 20 m and R_a = 2 m.

Each column shows the five robots' paths over the field (top) and their sensor readings
against the global maximum (bottom). With R_a = 20 m the swarm cannot close in on the
maximum, and the readings settle further below it (thesis section 4.1.2).

    pip install "./py[plot]"
    python examples/avoid_range_figure.py            # writes out/figure45_46.png
    python examples/avoid_range_figure.py --out docs/images/figure45_46.png   # the README's
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import sans  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    # Not the tracked docs/images/figure45_46.png unless asked: a run with no arguments
    # must not change the repository.
    parser.add_argument("--out", type=Path, default=Path("out") / "figure45_46.png")
    args = parser.parse_args()

    base = sans.Scenario.load(ROOT / "scenarios" / "max_complex.toml")
    field = base.field
    X, Y, Z = field.grid(300, 300)
    gx, gy, gmax = field.global_max

    fig, axes = plt.subplots(2, 2, figsize=(12, 10), gridspec_kw={"height_ratios": [3, 2]})
    for col, ra in enumerate([20.0, 2.0]):
        run = sans.run(base.replace(**{"swarm.avoid_range_m": ra}))
        ax = axes[0, col]
        ax.contourf(X, Y, Z, levels=30, cmap="viridis")
        ax.contour(X, Y, Z, levels=15, colors="k", linewidths=0.3, alpha=0.5)
        for i in range(run.positions.shape[1]):
            p = run.positions[:, i, :]
            (line,) = ax.plot(p[:, 0], p[:, 1], linewidth=1.3, label=f"robot {i + 1}")
            ax.plot(p[0, 0], p[0, 1], "o", color=line.get_color(), markeredgecolor="k")
            ax.plot(p[-1, 0], p[-1, 1], "X", color=line.get_color(), markeredgecolor="k", markersize=9)
        ax.plot([gx], [gy], "*", color="white", markeredgecolor="k", markersize=16, label="global maximum")
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(f"R_a = {ra:g} m: rise {run.metrics['rise_time_s']:.2f} s, SSE {run.metrics['steady_state_error']:.2f}")
        ax.legend(loc="lower left", fontsize=8)

        ax = axes[1, col]
        for i in range(run.values.shape[1]):
            ax.plot(run.t, run.values[:, i], linewidth=1.0)
        ax.axhline(gmax, color="k", linestyle="--", linewidth=1.0, label=f"global maximum {gmax:.2f}")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("sensor value")
        ax.set_ylim(min(0.0, float(run.values.min())), gmax * 1.08)
        ax.legend(loc="lower right", fontsize=8)
    fig.suptitle("Maximum finding on the complex field, N = 5 (thesis Figures 45 and 46), from sans.run")
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=90)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
