"""sans.Controller: a lab's loop gets the simulation's commands from measured state."""

import json

import numpy as np
import pytest

import sans


@pytest.mark.parametrize("name", ["goto.toml", "max_complex.toml"])
def test_fed_a_runs_states_the_controller_gives_its_commands(name):
    run = sans.run(f"scenarios/{name}")
    c = sans.Controller(run.scenario)
    speed = run.scenario.to_dict()["swarm"]["speed_mps"]
    for k in range(0, run.values.shape[0]):
        poses = np.column_stack([run.positions[k], run.heading[k]])
        cmd = c.command(float(run.t[k]), poses, run.values[k])
        assert np.array_equal(cmd.bearing_rad, run.bearing[k]), k
        assert cmd.valid.all()
        assert cmd.velocity.shape == (run.scenario.count, 2) and cmd.body_velocity.shape == (run.scenario.count, 3)
        assert np.allclose(np.hypot(cmd.velocity[:, 0], cmd.velocity[:, 1]), speed)
        assert np.allclose(np.hypot(cmd.body_velocity[:, 0], cmd.body_velocity[:, 1]), speed)


def test_stale_robots_get_no_command_and_bad_shapes_are_refused():
    c = sans.Controller("scenarios/goto.toml")
    poses = np.array([[-3.0, -3.0, 0.0], [-3.5, 2.0, 0.0], [np.nan, -3.5, 0.0]])
    cmd = c.command(0.0, poses, np.zeros(3))
    assert cmd.valid.tolist() == [True, True, False]
    assert (cmd.velocity[2] == 0).all() and (cmd.body_velocity[2] == 0).all()
    with pytest.raises(ValueError, match="expected 3 poses"):
        c.command(0.1, poses[:2], np.zeros(2))
    with pytest.raises(ValueError, match="finite time after"):
        c.command(0.0, poses, np.zeros(3))
    with pytest.raises(ValueError, match="shape"):
        c.command(0.2, np.zeros((3, 2)), np.zeros(3))


def test_a_controller_with_out_writes_the_run_folder_sans_drive_writes(tmp_path):
    run = sans.run("scenarios/goto.toml", every=1)
    out = tmp_path / "drive"
    c = sans.Controller(run.scenario, out=out)
    steps = 50
    for k in range(steps):
        poses = np.column_stack([run.positions[k], run.heading[k]])
        c.command(float(run.t[k]), poses, run.values[k])
    assert not (out / "metrics.json").exists(), "written on close()"
    done = c.close()
    assert done is not None and c.close() is None, "closed once"
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "run.mcap", "samples.csv", "scenario.toml"]
    assert sorted(str(p) for p in out.iterdir()) == sorted(done["files"])
    rows = (out / "samples.csv").read_text().splitlines()
    assert rows[0] == "t_s,robot,x_m,y_m,heading_rad,value,bearing_rad,reading,working" and len(rows) == 1 + 3 * steps
    # The samples are the states given: robot 1's position at step 7.
    t, robot, x, y = rows[1 + 3 * 7 + 1].split(",")[:4]
    assert (int(robot), float(x), float(y)) == (1, run.positions[7][1][0], run.positions[7][1][1])
    file = json.loads((out / "metrics.json").read_text())
    assert file["metrics"] == done["metrics"] and file["scenario"] == run.scenario.name
    # A folder that holds something is refused: nothing of a run is overwritten.
    with pytest.raises(ValueError, match="exists and is not empty"):
        sans.Controller(run.scenario, out=out)
