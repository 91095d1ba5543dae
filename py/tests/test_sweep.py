import concurrent.futures as cf
import pathlib

import pandas as pd
import pytest

import sans

SMALL = {"duration_s": 3.0}


@pytest.fixture(scope="module")
def local():
    return sans.sweep("scenarios/avoid.toml", replicas=2, set=SMALL)


def test_a_local_sweep_is_the_clis_runs_csv(local, cli, tmp_path):
    out = tmp_path / "cli"
    cli("sweep", "scenarios/avoid.toml", "--out", str(out), "--replicas", "2", "--set", "duration_s=3.0")
    from_cli = sans._api._frame((out / "runs.csv").read_text())
    pd.testing.assert_frame_equal(local, from_cli)
    assert len(local) == sans.Sweep.load("scenarios/avoid.toml", replicas=2).runs == 30 and (local["status"] == "ok").all()
    assert list(local.columns) == sans.Sweep.load("scenarios/avoid.toml").columns


def test_one_thread_and_many_give_the_same_rows(local):
    pd.testing.assert_frame_equal(sans.sweep("scenarios/avoid.toml", replicas=2, set=SMALL, jobs=1), local)


@pytest.mark.parametrize("pool", [cf.ThreadPoolExecutor, cf.ProcessPoolExecutor])
def test_any_executor_gives_the_local_rows(local, pool, tmp_path):
    with pool(max_workers=2) as ex:
        rows = sans.sweep("scenarios/avoid.toml", replicas=2, set=SMALL, executor=ex, out=tmp_path)
    pd.testing.assert_frame_equal(rows, local)
    assert (tmp_path / "runs.csv").exists() and (tmp_path / "summary.csv").exists()


def test_bad_sweeps_raise_before_running(tmp_path):
    with pytest.raises(sans.ConfigError, match="no key `swarm.cuont`"):
        sans.sweep("scenarios/avoid.toml", set={"swarm.cuont": 3})
    with pytest.raises(sans.ConfigError, match="replicas"):
        sans.Sweep.load("scenarios/avoid.toml", replicas=0)
    with pytest.raises(sans.ConfigError, match="missing table \\[sweep\\]"):
        sans.sweep("scenarios/goto.toml")


def test_a_failing_run_keeps_the_other_rows():
    rows = sans.sweep("scenarios/speed.toml", replicas=1, set={"duration_s": 2.0})
    assert (rows["status"] == "ok").all()
    spec = sans.Sweep.load("scenarios/speed.toml", replicas=1, set={"duration_s": 2.0})
    tasks = spec.tasks()
    results = [sans._sans.run_task(p, t) for _, p, t, _ in tasks]
    results[0] = sans._sans.run_task(tasks[0][1], tasks[0][2].replace("speed_mps", "speed_mps_typo", 1))
    joined = sans._api._frame(spec.finish(results))
    assert joined["status"].tolist().count("failed") == 1
    assert (joined["status"] == "ok").sum() == len(tasks) - 1
    assert "speed_mps_typo" in joined.loc[joined["status"] == "failed", "error"].iloc[0]


def test_a_bad_grid_point_is_failed_rows_locally_and_on_an_executor(tmp_path):
    (tmp_path / "base.toml").write_text(
        'duration_s = 1.0\n[field]\npath = "{}"\n[swarm]\ncount = 3\nspeed_mps = 1.0\n[[behavior]]\nkind = "attract"\n'.format(
            pathlib.Path("fields/complex.toml").resolve().as_posix()
        )
    )
    (tmp_path / "sweep.toml").write_text(
        'name = "bad-point"\n[sweep]\nbase = ["base.toml"]\nreplicas = 2\nseed = 1\n[sweep.vary]\n"swarm.count" = [0, 3]\n'
    )
    local = sans.sweep(tmp_path / "sweep.toml")
    assert local["status"].tolist() == ["failed", "failed", "ok", "ok"]
    assert local["error"].iloc[0].count("key `swarm.count`") == 1
    tasks = sans.Sweep.load(str(tmp_path / "sweep.toml")).tasks()
    assert [t[2] is None for t in tasks] == [True, True, False, False]
    with cf.ThreadPoolExecutor(max_workers=2) as ex:
        remote = sans.sweep(tmp_path / "sweep.toml", executor=ex)
    pd.testing.assert_frame_equal(remote, local)
    # With no valid run, nothing runs.
    (tmp_path / "sweep.toml").write_text(
        'name = "all-bad"\n[sweep]\nbase = ["base.toml"]\nreplicas = 1\nseed = 1\n[sweep.vary]\n"swarm.count" = [0, -1]\n'
    )
    for attempt in (lambda: sans.sweep(tmp_path / "sweep.toml"), lambda: sans.Sweep.load(str(tmp_path / "sweep.toml")).tasks()):
        with pytest.raises(sans.ConfigError, match="swarm.count") as e:
            attempt()
        # The base scenario's own error is kept: where it is, under the sweep's message.
        assert pathlib.Path(e.value.path).name == "base.toml"
        assert e.value.key == "swarm.count" and e.value.line == 5
        assert "base of run base-p0000-r000" in str(e.value)
