"""A long dense run keeps its memory flat: nothing the step or the metrics keep grows with
the run's length (model.md's collisions are contact onsets, counted from the previous
sample, not a set of every pair ever in contact)."""

import json
import subprocess
import sys
import textwrap

from conftest import ROOT

# 20,000 robots of radius 0.5 wandering on a torus at 0.4 per square metre: the density
# stays uniform (no flocking), so the neighbour lists keep their size, and robots touch
# all the time (thousands of contact onsets per step).
SCENARIO = textwrap.dedent(
    """
    name = "dense-wander"
    duration_s = {steps}.0
    dt_s = 1.0
    [field]
    path = "{field}"
    [world]
    wrap = true
    [swarm]
    count = 20000
    speed_mps = 0.5
    comm_range_m = 2.0
    avoid_range_m = 0.5
    avoid_gain = 0.0
    robot_radius_m = 0.5
    [robot]
    model = "point"
    [initial]
    kind = "random"
    [[behavior]]
    kind = "wander"
    """
)

# Peak memory of one child process, measured in a fresh Python of its own.
PEAK = textwrap.dedent(
    """
    import resource, subprocess, sys
    subprocess.run(sys.argv[1:], check=True, capture_output=True)
    print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
    """
)


def peak_kib(sans_bin, scenario):
    command = [sys.executable, "-c", PEAK, str(sans_bin), "run", str(scenario), "--out", str(scenario.with_suffix("")), "--force", "--record", "none", "--threads", "1"]
    return int(subprocess.run(command, check=True, capture_output=True, text=True, cwd=ROOT).stdout)


def test_memory_stays_flat_over_a_long_dense_run(sans_bin, tmp_path):
    side = (20000 / 0.4) ** 0.5
    field = tmp_path / "square.toml"
    field.write_text(f'domain = [0.0, {side}, 0.0, {side}]\n[[term]]\nkind = "plane"\ngradient = [0.0, 0.0]\n')
    peaks = {}
    for steps in (10, 200):
        scenario = tmp_path / f"dense_{steps}.toml"
        scenario.write_text(SCENARIO.format(steps=steps, field=field))
        peaks[steps] = peak_kib(sans_bin, scenario)
    # Twenty times the steps, and every step brings thousands of new contacts: the
    # peak grows by less than 10% (the allocator's slack), not with the contacts.
    assert peaks[200] < 1.10 * peaks[10], peaks
    # The run did count contacts.
    metrics = json.loads((tmp_path / "dense_200" / "metrics.json").read_text())["metrics"]
    assert metrics["collisions"] > 100_000, metrics["collisions"]
