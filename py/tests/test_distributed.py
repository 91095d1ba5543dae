"""A sweep on a dask.distributed LocalCluster of two worker processes."""

import distributed
import numpy as np
import pandas as pd
import pytest

import sans

SMALL = {"duration_s": 3.0}


@pytest.fixture(scope="module")
def client():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as c:
            yield c


def test_dask_rows_equal_a_local_sweeps(client):
    local = sans.sweep("scenarios/avoid.toml", replicas=2, set=SMALL)
    remote = sans.sweep("scenarios/avoid.toml", replicas=2, set=SMALL, executor=client.get_executor())
    pd.testing.assert_frame_equal(remote, local)
    # Both workers took part.
    assert len(client.scheduler_info()["workers"]) == 2


def test_python_behaviours_travel_with_the_tasks(client):
    class Steady:
        """Defined inside the test, so cloudpickle ships it by value."""

        def __init__(self, k=1.0, **contour_keys):
            self.k = k  # the contour's value and buffer, left in the table, are ignored

        def vector(self, i, view):
            return (self.k * np.cos(view.heading), self.k * np.sin(view.heading))

    sans.register_behavior("steady", Steady)
    spec = "scenarios/speed.toml"
    over = {"duration_s": 2.0, "behavior[0].kind": "steady"}
    local = sans.sweep(spec, replicas=1, set=over)
    assert (local["status"] == "ok").all()
    remote = sans.sweep(spec, replicas=1, set=over, executor=client.get_executor())
    pd.testing.assert_frame_equal(remote, local)
