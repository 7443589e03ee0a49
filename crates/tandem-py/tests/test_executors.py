"""sweep and monte_carlo over executors: the same results for any executor and shard count."""

import concurrent.futures as cf
import multiprocessing

import pytest

import tandem
from conftest import strip_timing

# Fork after rayon has started its threads deadlocks the child: spawn fresh interpreters.
SPAWN = multiprocessing.get_context("spawn")

MC = dict(uncertainty="k=10%,h=20%,T=20%", seed=7, sets={"simulation.duration": 12})


def overshoot_of(kp, ki):
    """Module level, so process pools can pickle it."""
    d = tandem.analyse("seed-right", kp, ki)
    return d.step["overshoot_pct"]


GRID = {"kp": [0.1, 0.2, 0.3], "ki": [2.0, 4.0]}


def test_sweep_grid_order_and_values():
    r = tandem.sweep(overshoot_of, GRID)
    assert [p for p, _ in r] == [{"kp": kp, "ki": ki} for kp in GRID["kp"] for ki in GRID["ki"]]
    assert r.results == [overshoot_of(**p) for p in r.points]
    assert len(set(r.results)) > 1


@pytest.mark.parametrize("shards", [1, 2, 5])
def test_sweep_same_for_any_executor_and_shards(shards):
    serial = tandem.sweep(overshoot_of, GRID)
    with cf.ThreadPoolExecutor(2) as ex:
        assert tandem.sweep(overshoot_of, GRID, executor=ex, shards=shards) == serial
    with cf.ProcessPoolExecutor(2, mp_context=SPAWN) as ex:
        assert tandem.sweep(overshoot_of, GRID, executor=ex, shards=shards) == serial


def test_monte_carlo_same_for_any_shard_count():
    whole = strip_timing(tandem.monte_carlo(None, 9, **MC).to_dict())
    with cf.ProcessPoolExecutor(2, mp_context=SPAWN) as ex:
        for shards in (1, 2, 4, 9):
            r = tandem.monte_carlo(None, 9, executor=ex, shards=shards, **MC)
            assert strip_timing(r.to_dict()) == whole, shards
    # A different seed is a different study (the comparison can fail).
    other = tandem.monte_carlo(None, 9, **{**MC, "seed": 8})
    assert strip_timing(other.to_dict()) != whole


def test_dask_local_cluster_two_worker_processes():
    distributed = pytest.importorskip("distributed")
    whole = strip_timing(tandem.monte_carlo(None, 6, **MC).to_dict())
    serial = tandem.sweep(overshoot_of, GRID)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        r = tandem.monte_carlo(None, 6, executor=client, shards=3, **MC)
        assert strip_timing(r.to_dict()) == whole
        assert tandem.sweep(overshoot_of, GRID, executor=client) == serial
