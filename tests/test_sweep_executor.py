"""Execution back-ends give the same answer as the in-process run: process pool, Dask."""

import numpy as np
import pytest

from apsam.cli import main
from apsam.io import read_response
from sweep import run_sweep, toy_rig
from sweep.plan import explicit_plan

RIG = toy_rig()
PLAN = explicit_plan("-120,7,33,140,260", 50)
KW = dict(mirror=True, multitone=False, adaptive_step=True)


@pytest.fixture(scope="module")
def serial():
    return run_sweep(RIG, PLAN, workers=1, **KW)


def test_process_pool_equals_serial(serial):
    r = run_sweep(RIG, PLAN, workers=2, **KW)
    # the same deterministic runs in other processes: identical numbers
    np.testing.assert_array_equal(r.matrix, serial.matrix)


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    # loopback only, one worker process, no dashboard
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None, host="127.0.0.1") as c:
        yield c


def test_dask_local_cluster_equals_serial(serial, cluster):
    r = run_sweep(RIG, PLAN, executor="dask", scheduler=cluster.scheduler_address, **KW)
    np.testing.assert_array_equal(r.matrix, serial.matrix)


def test_cli_dask_executor(serial, cluster, tmp_path):
    out = tmp_path / "y.npz"
    # a spec starting with "-" must be glued to its option (argparse)
    rc = main(["sweep", "--scenario", "toy", "--freqs=-120,7,33,140,260",
               "--no-multitone", "--executor", "dask", "--scheduler",
               cluster.scheduler_address, "--quiet", "--out", str(out)])
    assert rc == 0
    np.testing.assert_array_equal(read_response(out).matrix, serial.matrix)


def test_dask_unreachable_scheduler_is_input_error(tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr("sweep.executor.CONNECT_TIMEOUT_S", 1)
    rc = main(["sweep", "--scenario", "toy", "--freqs", "7", "--executor", "dask",
               "--scheduler", "tcp://127.0.0.1:9", "--quiet", "--out", str(tmp_path / "y.csv")])
    assert rc == 2 and "cannot connect" in capsys.readouterr().err
