import json
import threading
import time

import numpy as np
import pandas as pd
import pytest

import sans
from conftest import SCENARIOS


@pytest.mark.parametrize("name", SCENARIOS)
def test_python_and_cli_give_identical_samples(name, cli, tmp_path):
    out = tmp_path / "cli"
    cli("run", f"scenarios/{name}", "--out", str(out), "--record", "every=1")
    from_cli = pd.read_csv(out / "samples.csv")
    run = sans.run(f"scenarios/{name}")
    s, n = run.values.shape
    assert s == run.scenario.steps + 1 and n == run.scenario.count
    from_py = run.to_pandas()
    assert list(from_py.columns) == list(from_cli.columns)
    for c in from_cli.columns:
        assert np.array_equal(from_py[c].to_numpy(), from_cli[c].to_numpy()), c
    metrics = json.loads((out / "metrics.json").read_text())["metrics"]
    assert run.metrics == metrics


def test_arrays_have_the_documented_shapes():
    run = sans.run("scenarios/max_complex.toml")
    k, n = run.scenario.steps, run.scenario.count
    assert run.t.shape == (k + 1,)
    assert run.positions.shape == (k + 1, n, 2)
    for a in (run.heading, run.values, run.bearing, run.readings):
        assert a.shape == (k + 1, n) and a.dtype == np.float64
    assert run.working.shape == (k + 1, n) and run.working.dtype == np.bool_ and run.working.all()
    # No sensor model: the readings the behaviours used are the true values.
    assert np.array_equal(run.readings, run.values)
    assert run.t[1] == pytest.approx(run.scenario.dt_s)
    thinned = sans.run(run.scenario, every=10)
    assert np.array_equal(thinned.positions, run.positions[::10])
    assert thinned.metrics == run.metrics


def test_runs_repeat_bit_for_bit():
    a = sans.run("scenarios/flock.toml")
    b = sans.run("scenarios/flock.toml")
    assert np.array_equal(a.positions, b.positions) and a.metrics == b.metrics


def test_write_mcap_is_readable(tmp_path):
    from mcap.reader import make_reader

    run = sans.run("scenarios/goto.toml", every=10)
    path = run.write_mcap(tmp_path / "goto.mcap")
    with open(path, "rb") as f:
        reader = make_reader(f)
        topics = {ch.topic for ch in reader.get_summary().channels.values()}
        robots = sum(1 for _ in reader.iter_messages(topics=["/robots"]))
    assert {"/robots", "/field", "/metrics", "/scenario"} <= topics
    assert robots == len(run.t)


def test_plot_draws_the_three_pictures(tmp_path):
    run = sans.run("scenarios/contour.toml", every=20)
    figures = run.plot(tmp_path)
    assert set(figures) == {"trajectories", "values", "animation"}
    for name in ("trajectories.png", "values.png", "run.gif"):
        assert (tmp_path / name).stat().st_size > 1000, name
    # The GIF's frames: the field drawn once, the robots and the title's time drawn again
    # on each (plotting.save_gif); both move between the first frame and the last.
    from PIL import Image

    from sans.plotting import MAX_FRAMES

    with Image.open(tmp_path / "run.gif") as gif:
        assert gif.n_frames == min(MAX_FRAMES, len(run.t))
        first = np.asarray(gif.convert("RGB"))
        gif.seek(gif.n_frames - 1)
        last = np.asarray(gif.convert("RGB"))
    # The title lies above the axes, in the top sixth of the picture (6 x 5.5 inches).
    title, field = slice(0, first.shape[0] // 6), slice(first.shape[0] // 6, None)
    assert (first[title] != last[title]).any(), "the title's time is drawn on every frame"
    assert (first[field] != last[field]).any(), "the robots are drawn on every frame"


def test_a_long_run_releases_the_gil():
    # 300,000 steps: long enough (about half a second here) that the main thread's
    # ticks measure something; a 30,000-step run took under 0.05 s.
    scenario = sans.Scenario.load("scenarios/max_complex.toml").replace(duration_s=3000.0)
    ticks = 0
    done = threading.Event()

    def work():
        sans.run(scenario, every=1000)
        done.set()

    t = threading.Thread(target=work)
    start = time.perf_counter()
    t.start()
    while not done.is_set():
        ticks += 1
        time.sleep(0.001)
    t.join()
    elapsed = time.perf_counter() - start
    # The main thread kept running Python the whole time the run took.
    assert elapsed > 0.05 and ticks > elapsed / 0.01, (ticks, elapsed)


def test_a_non_finite_state_raises_run_error():
    s = sans.Scenario.load("scenarios/goto.toml").replace(**{"swarm.speed_mps": 1e308, "duration_s": 1.0})
    with pytest.raises(sans.RunError, match="non-finite"):
        sans.run(s)


def test_the_real_world_reaches_python(cli, tmp_path):
    # Keys the base leaves out are added by replace, as a sweep adds them.
    s = sans.Scenario.load("scenarios/max_complex.toml").replace(
        **{
            "duration_s": 3.0,
            "sensor.noise_sd": 1.0,
            "failures.scheduled": [{"robot": 2, "at_s": 1.0, "mode": "static"}],
        }
    )
    run = sans.run(s)
    assert run.readings.shape == run.values.shape
    assert not np.array_equal(run.readings, run.values), "the readings are noisy"
    assert abs(float(np.std(run.readings[:, [0, 1, 3, 4]] - run.values[:, [0, 1, 3, 4]])) - 1.0) < 0.1
    k = int(round(1.0 / s.dt_s))
    assert run.working[:k].all() and not run.working[k:, 2].any() and run.working[k:, [0, 1, 3, 4]].all()
    assert (run.readings[k:, 2] == run.readings[k - 1, 2]).all(), "a failed robot's reading is held"
    assert run.metrics["failed"] == 1
    # The same run from the CLI gives the same samples.
    (tmp_path / "rw.toml").write_text(s.to_toml())
    out = tmp_path / "out"
    cli("run", str(tmp_path / "rw.toml"), "--out", str(out))
    csv = pd.read_csv(out / "samples.csv")
    assert np.array_equal(csv["reading"].to_numpy().reshape(run.readings.shape), run.readings)
    assert np.array_equal(csv["working"].to_numpy().reshape(run.working.shape), run.working.astype(int))
    with pytest.raises(sans.ConfigError, match="no key `sensor.nosie_sd`; did you mean `noise_sd`"):
        s.replace(**{"sensor.nosie_sd": 1.0})


def test_a_mission_gives_its_phases_changes_and_marks_as_the_cli_writes_them(cli, tmp_path):
    out = tmp_path / "cli"
    cli("run", "scenarios/map_maxima.toml", "--out", str(out), "--record", "every=10")
    run = sans.run("scenarios/map_maxima.toml", every=10)
    assert run.scenario.phases == ["climb", "leave"]
    from_cli = pd.read_csv(out / "samples.csv")
    assert list(from_cli.columns)[-1] == "phase"
    from_py = run.to_pandas()
    assert list(from_py.columns) == list(from_cli.columns)
    assert np.array_equal(from_py["phase"].to_numpy(), from_cli["phase"].to_numpy())
    mission = pd.read_csv(out / "mission.csv")
    assert len(mission) == len(run.changes) + 1
    assert list(mission["to"][1:]) == [c["to"] for c in run.changes]
    assert np.allclose(mission[["mark_x_m", "mark_y_m"]].dropna().to_numpy(), run.marks)
    # The shipped mission marks both maxima of complex.toml.
    assert len(run.marks) == 2
    maxima = np.array([[215.716, 128.104], [-9.386, 154.330]])
    assert all(np.linalg.norm(run.marks - m, axis=1).min() <= 20.0 for m in maxima)
    # Outside a mission: no phase column, no changes.
    plain = sans.run("scenarios/goto.toml", every=100)
    assert plain.phase is None and plain.changes == [] and plain.marks.shape == (0, 2)
    assert "phase" not in plain.to_pandas().columns


def test_python_plots_mark_starts_and_ends_as_sans_plot_does():
    # `sans plot` draws a start as a cross and an end as a circle; run.plot had them the
    # other way round.
    import matplotlib

    matplotlib.use("Agg")
    from sans import plotting

    run = sans.run("scenarios/goto.toml", every=100)
    fig = plotting.trajectories(run)
    markers = [(line.get_marker(), tuple(line.get_xydata()[0])) for line in fig.axes[0].lines if line.get_marker() != "None"]
    p = run.positions
    for i in range(p.shape[1]):
        assert ("X", (p[0, i, 0], p[0, i, 1])) in markers, i
        assert ("o", (p[-1, i, 0], p[-1, i, 1])) in markers, i


def test_a_player_steps_the_run_that_sans_run_gives_and_resets_to_its_start() -> None:
    whole = sans.run("scenarios/find_max_source.toml", every=1)
    p = sans.Player("scenarios/find_max_source.toml")
    assert p.k is None and not p.done
    assert "decide" in p.stages and p.stages[-1] == "actuate"
    assert p.step()
    np.testing.assert_array_equal(p.positions, whole.positions[0])
    p.run_until(500)
    assert p.k == 500 and p.t == whole.t[500]
    np.testing.assert_array_equal(p.positions, whole.positions[500])
    np.testing.assert_array_equal(p.bearing, whole.bearing[500])
    np.testing.assert_array_equal(p.readings, whole.readings[500])
    assert p.step(n=10**9)
    assert p.done and not p.step()
    assert p.metrics() == whole.metrics
    p.reset()
    assert p.k is None
    p.step()
    np.testing.assert_array_equal(p.positions, whole.positions[0])
