"""Fixtures of the Dask tests: one real LocalCluster (2 worker processes, loopback) for the whole folder.

The tools see the cluster as an executor (``executor``: a DaskExecutor on ``client``); their tests
here check that it gives the in-process results bit for bit, and survives a killed worker.

Dask is an optional extra; without it these tests skip, except under ``CI=true`` where a missing
dask is a failure (the CI installs ``.[dask]``). ``chaos.py`` (the fault injectors) is put on the
path before the cluster starts, so the spawned workers import it too.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from shared_data import in_ci

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))  # `import chaos` here and in the workers (spawn copies sys.path)


def require_dask():
    """Skip (fail under CI) when dask.distributed is not installed."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        msg = 'dask.distributed is not installed (pip install "smartshapes[dask]")'
        if in_ci():
            pytest.fail(f"{msg}: under CI the Dask tests must run")
        pytest.skip(msg)


@pytest.fixture(scope="session")
def client():
    """A Client of a real LocalCluster: 2 worker processes, 1 thread each, 1.5 GiB each, 127.0.0.1 only."""
    require_dask()
    from smartshapes.distributed import dask_client

    with dask_client("local", 2, memory_limit="1.5GiB") as c:
        yield c


@pytest.fixture(scope="session")
def executor(client):
    """A :class:`smartshapes.distributed.DaskExecutor` on the session's cluster."""
    from smartshapes.distributed import DaskExecutor

    with DaskExecutor(client) as ex:
        yield ex


@pytest.fixture
def marker(tmp_path):
    """A fresh marker file path: a chaos injector kills a worker once, when the marker does not exist yet."""
    return tmp_path / "killed-once"
