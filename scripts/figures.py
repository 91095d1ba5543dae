#!/usr/bin/env python3
"""Regenerates every measured table and sample output in README.md and docs/ from the
shipped commands that produce them, and rewrites them in place.

    python3 scripts/figures.py                 # run every command, rewrite the docs
    python3 scripts/figures.py --check         # run every command, fail where a doc differs
    python3 scripts/figures.py --quick         # CI: the cheap figures in full and checked,
                                               # the sweeps cut down to 2 replicas, rendered
    python3 scripts/figures.py --only NAME ... # some figures only

Each figure sits in its doc between `<!-- figure: NAME -->` and `<!-- /figure: NAME -->`
lines, and the doc names the command above it. The commands are `sans` (``--sans``, by
default target/release/sans) and, for the swarm against the cluster, the example
``examples/swarm_vs_cluster.py`` on the installed wheel (this interpreter's). Outputs go
to ``--out`` (default target/figures). Standard library only, besides that example.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import difflib
import io
import math
import json
import re
import statistics
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

import reproduction  # noqa: E402
import robustness  # noqa: E402


@dataclass
class Figure:
    """One generated block: where it goes, what makes it and how it reads."""

    name: str
    doc: str
    #: The commands, each a list of words; `sans` is the binary, `{out}` this figure's
    #: output folder, `{python}` this interpreter.
    commands: list[list[str]]
    render: Callable[[Path], str]
    #: Cheap and exact: run in full and checked even with --quick.
    cheap: bool = False
    #: Run in the figure's own folder (with links to scenarios/ and fields/), not the
    #: repository's root.
    here: bool = False


class Runner:
    def __init__(self, sans: Path, out: Path, quick: bool):
        self.sans, self.out, self.quick = sans, out, quick

    def run(self, figure: Figure) -> Path:
        folder = self.out / figure.name
        folder.mkdir(parents=True, exist_ok=True)
        cwd = ROOT
        if figure.here:
            cwd = folder
            for sub in ("scenarios", "fields"):
                link = folder / sub
                if not link.exists():
                    link.symlink_to(ROOT / sub)
        for words in figure.commands:
            args = [w.replace("{out}", str(folder)).replace("{python}", sys.executable) for w in words]
            if args[0] == "sans":
                args[0] = str(self.sans)
                if args[1] == "sweep" and self.quick and not figure.cheap:
                    args += ["--replicas", "2"]
                if args[1] in ("sweep", "run") and "--out" in args:
                    args.append("--force")
            done = subprocess.run(args, cwd=cwd, capture_output=True, text=True)
            if done.returncode != 0:
                raise SystemExit(f"{' '.join(words)} failed (exit {done.returncode}):\n{done.stderr}")
            (folder / "stdout.txt").write_text(done.stdout)
        return folder


# --- reading outputs ----------------------------------------------------------------


def rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def number(v: str) -> float | None:
    return None if v in ("", None) else float(v)


def mean_n(runs: list[dict[str, str]], metric: str) -> tuple[float | None, int]:
    xs = [number(r[metric]) for r in runs if r["status"] == "ok" and r[metric] != ""]
    return (statistics.fmean(xs) if xs else None, len(xs))


def successes(runs: list[dict[str, str]]) -> int:
    return sum(r["success"] == "true" for r in runs)


def by(runs: list[dict[str, str]], *keys: str) -> dict[tuple[str, ...], list[dict[str, str]]]:
    out: dict[tuple[str, ...], list[dict[str, str]]] = {}
    for r in runs:
        out.setdefault(tuple(r[k] for k in keys), []).append(r)
    return out


def f(x: float | None, places: int) -> str:
    return "-" if x is None else f"{x:.{places}f}"


def with_n(x: float | None, n: int, of: int, places: int) -> str:
    """A mean, with the runs that define it where that is not every run."""
    if x is None:
        return "- (0)"
    return f"{x:.{places}f}" + ("" if n == of else f" ({n} of {of})")


def table(head: list[str], body: list[list[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in body]
    return "\n".join(lines)


def printed(fn: Callable[[], None]) -> str:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        fn()
    return buf.getvalue().strip()


# --- the figures --------------------------------------------------------------------


def stdout_of(folder: Path) -> str:
    return "```text\n" + (folder / "stdout.txt").read_text().rstrip() + "\n```"


def primitives_laws(folder: Path) -> str:
    runs = rows(folder / "runs.csv")
    labels = {"ridge_complex": "ridge_complex.toml (R1)", "trench_complex": "trench_complex.toml (T)"}
    body = []
    for (base, law), rs in by(runs, "base", "behavior[0].law").items():
        t, tn = mean_n(rs, "time_to_feature_s")
        body.append([labels.get(base, f"{base}.toml"), law, f"{successes(rs)}/{len(rs)}", with_n(t, tn, len(rs), 1),
                     f(mean_n(rs, "mean_distance_to_feature_m")[0], 2), f(mean_n(rs, "percent_time_on_feature")[0], 1),
                     f(mean_n(rs, "distance_along_feature")[0], 0)])
    return table(["base", "law", "success", "time to feature (s)", "mean distance (m)", "% on feature", "along (m)"], body)


def primitives_points(folder: Path) -> str:
    runs = rows(folder / "runs.csv")
    body = []
    for (base,), rs in by(runs, "base").items():
        t, tn = mean_n(rs, "time_to_feature_s")
        point = base.startswith("saddle")
        d = f(mean_n(rs, "mean_distance_to_feature_m")[0], 2) + (" (centroid)" if point else "")
        along = "-" if point else f(mean_n(rs, "distance_along_feature")[0], 0)
        body.append([f"{base}.toml", f"{successes(rs)}/{len(rs)}", with_n(t, tn, len(rs), 1), d,
                     f(mean_n(rs, "percent_time_on_feature")[0], 1), along])
    return table(["base", "success", "time to feature (s)", "mean distance (m)", "% on feature", "along (m)"], body)


def front_sigma(folder: Path) -> str:
    runs = rows(folder / "runs.csv")
    groups = by(runs, "behavior[0].fit_sigma_m")
    sigma = [("0 (unweighted)" if float(s) == 0 else f"{float(s):g}") for (s,) in groups]
    return table(
        ["`fit_sigma_m` (m)", *sigma],
        [
            ["success", *[f"{successes(rs)}/{len(rs)}" for rs in groups.values()]],
            ["mean distance to the front (m)", *[f(mean_n(rs, "mean_distance_to_feature_m")[0], 1) for rs in groups.values()]],
            ["contact onsets per run", *[f(mean_n(rs, "collisions")[0], 2) for rs in groups.values()]],
        ],
    )


def chase_speed(folder: Path) -> str:
    """Each swarm size and source speed against each swarm speed: the runs that held
    the source at the end, then the tracking error's mean with its 95% interval
    (summary.csv's)."""
    summary = rows(folder / "summary.csv")
    velocity = "field.set.term[0].velocity_mps"
    speeds = list(dict.fromkeys(r["swarm.speed_mps"] for r in summary))
    body = []
    for count, v in dict.fromkeys((r["swarm.count"], r[velocity]) for r in summary):
        source = math.hypot(*(float(x) for x in v.strip("[]").split(",")))
        cells = []
        for s in speeds:
            r = next(x for x in summary if (x["swarm.count"], x[velocity], x["swarm.speed_mps"]) == (count, v, s))
            n, runs = int(r["tracking_error_m_n"]), int(r["runs"])
            mean, lo, hi = (number(r[f"tracking_error_m_{k}"]) for k in ("mean", "ci95_low", "ci95_high"))
            held = round(float(r["success_mean"]) * int(r["success_n"]))
            error = "-" if mean is None else f"{mean:.1f} [{max(lo, 0.0):.1f}, {hi:.1f}]"
            cells.append(f"{held}/{runs}, " + error + ("" if n == runs else f" ({n} of {runs})"))
        body.append([count, f"{source:g}", *cells])
    head = ["robots", "source (m/s)", *[f"swarm {float(s):g} m/s" for s in speeds]]
    return table(head, body)


def adaptive_avoid(folder: Path) -> str:
    runs = rows(folder / "runs.csv")
    body = []
    for noise in dict.fromkeys(r["sensor.noise_sd"] for r in runs):
        at = [r for r in runs if r["sensor.noise_sd"] == noise]
        rows_here = [(f"fixed {float(ra):g} m", rs) for (b, ra), rs in by(at, "base", "swarm.avoid_range_m").items()
                     if b == "find_max_source"]
        # R_a does not enter the adaptive law: its row pools the runs of every R_a.
        rows_here.append(("adaptive (D = 1, 5-40 m)", [r for r in at if r["base"] == "source_adaptive"]))
        for label, rs in rows_here:
            rise, n = mean_n(rs, "rise_time_s")
            body.append([f"{float(noise):g}", label, f"{100 * successes(rs) / len(rs):.0f}%",
                         f(mean_n(rs, "steady_state_error")[0], 2), with_n(rise, n, len(rs), 1),
                         f(mean_n(rs, "collisions")[0], 2)])
    return table(["noise", "law", "success", "steady-state error", "rise (s)", "collisions per run"], body)


def adaptive_buffer(folder: Path) -> str:
    runs = rows(folder / "runs.csv")
    body = []
    for (noise, b), rs in by(runs, "sensor.noise_sd", "behavior[0].buffer").items():
        fixed = [r for r in rs if r["base"] == "contour_complex"]
        adaptive = [r for r in rs if r["base"] == "contour_adaptive"]
        cells = []
        for group in (fixed, adaptive):
            cells += [f(mean_n(group, "percent_time_in_buffer")[0], 1) + "%", f(mean_n(group, "distance_along_contour")[0], 2)]
        body.append([f"{float(noise):g}", f"{float(b):g}", *cells])
    return table(["noise", "b", "fixed: in band", "fixed: laps", "adaptive (w = 2.5 m): in band", "adaptive: laps"], body)


def swarm_vs_cluster_sweep(folder: Path) -> str:
    runs = rows(folder / "runs.csv")
    names = {"max_complex": "swarm, maximum", "cluster_max": "cluster, maximum",
             "contour_complex": "swarm, contour", "cluster_contour": "cluster, contour"}
    failure = lambda s: "none" if s == "[]" else ("silent" if "silent" in s else "static")
    body = []
    for (base, fail), rs in by(runs, "base", "failures.scheduled").items():
        contour = "contour" in base
        sse = "-" if contour else f(mean_n(rs, "steady_state_error")[0], 2)
        band = f(mean_n(rs, "percent_time_in_buffer")[0], 1) if contour else "-"
        laps = f(mean_n(rs, "distance_along_contour")[0], 2) if contour else "-"
        body.append([names[base], failure(fail), f"{successes(rs)} of {len(rs)}", sse, band, laps,
                     f(mean_n(rs, "path_length_m")[0], 0), f(mean_n(rs, "collisions")[0], 2)])
    return table(["base", "failure", "success", "steady-state error", "% in buffer", "laps", "path per run (m)",
                  "collisions"], body)


def maxima(field: str) -> list[tuple[float, float]]:
    """The field's maxima, from `sans field info`."""
    text = subprocess.run([str(RUNNER.sans), "field", "info", field], cwd=ROOT, capture_output=True, text=True,
                          check=True).stdout
    return [(float(x), float(y)) for x, y in re.findall(r"^  maximum .* at \(([-\d.]+), ([-\d.]+)\)", text, re.M)]


def marks(mission_csv: Path) -> list[tuple[float, float, float]]:
    """(t_s, x, y) of each mark a run made."""
    return [(float(r["t_s"]), float(r["mark_x_m"]), float(r["mark_y_m"]))
            for r in rows(mission_csv) if r.get("mark_x_m")]


def map_maxima(folder: Path) -> str:
    found = maxima("fields/complex.toml")
    scenario = tomllib.loads((ROOT / "scenarios/map_maxima.toml").read_text())
    # The success radius: its own, else model.md's default of 2 R_a.
    radius = scenario.get("metrics", {}).get("success_radius_m", 2 * scenario["swarm"]["avoid_range_m"])
    counts = {"both": 0, "M1": 0, "M2": 0, "none": 0}
    runs = sorted((folder / "runs").iterdir())
    for run in runs:
        ms = marks(run / "mission.csv")
        on = [any((x - q[0]) ** 2 + (y - q[1]) ** 2 <= radius**2 for _, x, y in ms) for q in found[:2]]
        counts["both" if all(on) else "M1" if on[0] else "M2" if on[1] else "none"] += 1
    return table(["", "both maxima mapped", "M1 only", "M2 only", "neither"],
                 [[f"{len(runs)} starts", *(str(counts[k]) for k in ("both", "M1", "M2", "none"))]])


def map_maxima_thesis_start(folder: Path) -> str:
    ms = marks(folder / "run" / "mission.csv")
    found = maxima("fields/complex.toml")
    name = lambda x, y: min(("M1", "M2"), key=lambda m: (x - found[int(m[1]) - 1][0]) ** 2 + (y - found[int(m[1]) - 1][1]) ** 2)
    said = ", ".join(f"{name(x, y)} at {t:.1f} s" for t, x, y in ms)
    return f"The thesis start (5, 5) marks {said} (`sans run scenarios/map_maxima.toml`, its mission.csv)."


def contour_to_goal(folder: Path) -> str:
    changes = [r for r in rows(folder / "run" / "mission.csv")][1:]
    m = json.loads((folder / "run" / "metrics.json").read_text())["metrics"]
    ends = ", ".join(f"`{r['from']}` ends at {float(r['t_s']):.1f} s" for r in changes)
    return (f"`sans run scenarios/contour_to_goal.toml`: {ends}. `percent_time_in_buffer` is "
            f"{m['percent_time_in_buffer']:.1f} over the whole run, and the run "
            f"{'counts as a success' if m['success'] else 'does not count as a success'}.")


def sweeps_of(*names: str) -> list[list[str]]:
    return [["sans", "sweep", f"scenarios/{n}.toml", "--out", f"{{out}}/{n}"] for n in names]


REPRODUCTION = ["avoid", "robots", "initial", "initial_manual", "initial_random", "buffer", "speed", "contour_values"]
ROBUSTNESS = [s for s, _, _ in robustness.SWEEPS]

FIGURES = [
    Figure("field-info", "README.md", [["sans", "field", "info", "fields/complex.toml"]], stdout_of, cheap=True),
    # The README's own command, run where it writes nothing of the user's: in this
    # figure's folder, beside links to scenarios/ and fields/.
    Figure("run-max-complex", "README.md", [["sans", "run", "scenarios/max_complex.toml", "--out", "out/max"]],
           stdout_of, cheap=True, here=True),
    Figure("primitives-laws", "docs/primitives.md", sweeps_of("primitives"),
           lambda d: primitives_laws(d / "primitives")),
    Figure("primitives-points", "docs/primitives.md", sweeps_of("primitives_points"),
           lambda d: primitives_points(d / "primitives_points")),
    Figure("front-sigma", "docs/primitives.md", sweeps_of("front_sigma"), lambda d: front_sigma(d / "front_sigma")),
    Figure("chase-speed", "docs/fields-in-time.md", sweeps_of("chase_speed"),
           lambda d: chase_speed(d / "chase_speed"), cheap=True),
    Figure("adaptive-avoid", "docs/primitives.md", sweeps_of("adaptive_avoid"),
           lambda d: adaptive_avoid(d / "adaptive_avoid")),
    Figure("adaptive-buffer", "docs/primitives.md", sweeps_of("adaptive_buffer"),
           lambda d: adaptive_buffer(d / "adaptive_buffer")),
    Figure("swarm-vs-cluster-sweep", "docs/swarm-vs-cluster.md", sweeps_of("swarm_vs_cluster"),
           lambda d: swarm_vs_cluster_sweep(d / "swarm_vs_cluster"), cheap=True),
    Figure("swarm-vs-cluster", "docs/swarm-vs-cluster.md", [["{python}", "examples/swarm_vs_cluster.py"]],
           lambda d: (d / "stdout.txt").read_text().strip(), cheap=True),
    Figure("map-maxima", "docs/missions.md", sweeps_of("map_maxima_starts"),
           lambda d: map_maxima(d / "map_maxima_starts"), cheap=True),
    Figure("map-maxima-start", "docs/missions.md", [["sans", "run", "scenarios/map_maxima.toml", "--out", "{out}/run",
                                                     "--record", "none"]], map_maxima_thesis_start, cheap=True),
    Figure("contour-to-goal", "docs/missions.md", [["sans", "run", "scenarios/contour_to_goal.toml", "--out",
                                                    "{out}/run", "--record", "none"]], contour_to_goal, cheap=True),
    Figure("reproduction", "docs/reproduction.md", sweeps_of(*REPRODUCTION),
           lambda d: printed(lambda: reproduction.tables(d))),
    Figure("robustness", "docs/robustness.md", sweeps_of(*ROBUSTNESS),
           lambda d: printed(lambda: [robustness.table(d, *s) for s in robustness.SWEEPS])),
]

RUNNER: Runner


def block(text: str, name: str) -> tuple[int, int]:
    """Where figure `name`'s generated lines sit in `text`: (start, end) offsets."""
    begin, end = f"<!-- figure: {name} -->\n", f"\n<!-- /figure: {name} -->"
    i, j = text.find(begin), text.find(end)
    if i < 0 or j < i:
        raise SystemExit(f"no block `{begin.strip()}` ... `{end.strip()}`")
    return i + len(begin), j


def main(argv: list[str] | None = None) -> int:
    global RUNNER
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="fail where a doc differs; change nothing")
    parser.add_argument("--quick", action="store_true",
                        help="the cheap figures in full and checked; the sweeps cut down to 2 replicas, rendered only")
    parser.add_argument("--only", nargs="+", metavar="NAME", help="these figures only")
    parser.add_argument("--sans", type=Path, default=ROOT / "target" / "release" / "sans")
    parser.add_argument("--out", type=Path, default=ROOT / "target" / "figures")
    args = parser.parse_args(argv)
    RUNNER = Runner(args.sans.resolve(), args.out.resolve() / ("quick" if args.quick else "full"), args.quick)
    known = {fig.name for fig in FIGURES}
    for name in args.only or []:
        if name not in known:
            raise SystemExit(f"no figure `{name}`: the figures are {', '.join(sorted(known))}")
    differ = []
    for fig in FIGURES:
        if args.only and fig.name not in args.only:
            continue
        rendered = fig.render(RUNNER.run(fig)).strip()
        doc = ROOT / fig.doc
        text = doc.read_text()
        i, j = block(text, fig.name)
        exact = fig.cheap or not args.quick
        print(f"{fig.name}: {'checked' if exact and args.check else 'written' if exact else 'rendered'} ({fig.doc})")
        if not exact or text[i:j] == rendered:
            continue
        if args.check or args.quick:
            diff = difflib.unified_diff(text[i:j].splitlines(), rendered.splitlines(), f"{fig.doc} ({fig.name})",
                                        "regenerated", lineterm="")
            differ.append("\n".join(diff))
        else:
            doc.write_text(text[:i] + rendered + text[j:])
    if differ:
        print("\n\n".join(differ), file=sys.stderr)
        print(f"\n{len(differ)} figure(s) differ from what their commands give: run python3 scripts/figures.py",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
