"""Scale-out: chunked runs equal one batch, and a real Dask LocalCluster gives the local
results bit for bit."""

from __future__ import annotations

import math

import distributed
import numpy as np
import pytest

from gyrover import Params
from gyrover._rng import seed_for
from gyrover.control import get_controller
from gyrover.control.balance import steady_turn_gamma_dot
from gyrover.distributed import SUMMARY_FIELDS, chunk_ranges, run_batch
from gyrover.sim import simulate_batch
from gyrover.studies.sweep import sweep

P = Params()


def balance_inputs(n: int):
    rng = np.random.default_rng(7)
    s0 = np.zeros((n, 8))
    s0[:, 3] = math.pi / 2 + rng.uniform(-0.4, 0.4, n)
    s0[:, 5] = rng.choice([-1, 1], n) * rng.uniform(0.3, 1.2, n)
    s0[:, 6] = rng.uniform(-0.3, 0.3, n)
    s0[:, 7] = steady_turn_gamma_dot(P, s0[:, 3], s0[:, 5])
    c = get_controller("balance", "paper")
    g = np.repeat(c.gain_vector()[None], n, 0)
    g[:, 1] = rng.uniform(0.5, 2.0, n)  # per-run k2
    return c, s0, dict(plant_params=P.as_array(), gains=g, duration=2.0)


def assert_same(a, b):
    for f in SUMMARY_FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def test_chunk_ranges():
    assert chunk_ranges(10, 4) == [(0, 4), (4, 8), (8, 10)]
    assert chunk_ranges(0, 3) == []
    with pytest.raises(ValueError):
        chunk_ranges(5, 0)


def test_chunking_does_not_change_results():
    c, s0, kw = balance_inputs(23)
    whole = simulate_batch(c, s0, engine="numba", seeds=seed_for(0, np.arange(23)), **kw)
    for cs in (1, 5, 23, 1000):
        assert_same(run_batch(c, s0, chunk_size=cs, **kw), whole)


def test_chunked_trajectories():
    c, s0, kw = balance_inputs(6)
    whole = simulate_batch(c, s0, engine="numba", record_period=0.5,
                           seeds=seed_for(0, np.arange(6)), **kw)
    r = run_batch(c, s0, chunk_size=4, record_period=0.5, **kw)
    np.testing.assert_array_equal(r.trajectory, whole.trajectory)
    np.testing.assert_array_equal(r.t, whole.t)


def test_dask_local_cluster_equals_local_bit_for_bit():
    c, s0, kw = balance_inputs(40)
    local = run_batch(c, s0, **kw)  # also fills the on-disk JIT cache the workers load
    sweep_kw = dict(runs_per_point=5, duration=2.0)
    sweep_local = sweep("balance", "paper", {"k2": [0.5, 2.0]}, **sweep_kw)
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  host="127.0.0.1", dashboard_address=None,
                                  protocol="tcp") as cluster, \
            distributed.Client(cluster) as client:
        workers = set(client.scheduler_info()["workers"])
        assert len(workers) == 2
        with distributed.get_task_stream(client) as ts:
            remote = run_batch(c, s0, dask=client, chunk_size=6, **kw)
        # the chunks ran on the cluster's workers: 40 runs in chunks of 6, at least 7 tasks
        ran = [t["worker"] for t in ts.data]
        assert len(ran) >= 7 and set(ran) <= workers
        # the same sweep through an address string (a client of its own)
        sweep_remote = sweep("balance", "paper", {"k2": [0.5, 2.0]},
                             dask=cluster.scheduler_address, chunk_size=3, **sweep_kw)
        ran_on = client.run(lambda: __import__("os").getpid())
    assert_same(remote, local)
    for k in ("success_rate", "fell_rate", "max_lean_mean"):
        np.testing.assert_array_equal(sweep_remote[k], sweep_local[k])
    assert len(set(ran_on.values())) == 2
