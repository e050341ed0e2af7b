"""Connecting to Dask: the optional extra, the local cluster, a scheduler address, errors that say what to do."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from smartshapes.errors import BadInput, SmartShapesError

SRC = Path(__file__).resolve().parents[2] / "src"

# a child interpreter where dask cannot be imported, as on a machine without the extra
NO_DASK = textwrap.dedent("""
    import sys
    for name in ("dask", "distributed"):
        sys.modules[name] = None  # import dask -> ImportError
    import smartshapes, smartshapes.distributed, smartshapes.distributed.executor, smartshapes.core.executor
    import smartshapes.worldbrush.tiling, smartshapes.parts.batch, smartshapes.fluids.extraction
    from smartshapes.distributed import dask_available
    from smartshapes.cli import main
    assert "dask" not in sys.modules or sys.modules["dask"] is None
    sys.exit(main(sys.argv[1:]))
""")


def _no_dask(*argv, cwd):
    env = dict(os.environ, PYTHONPATH=str(SRC), SMARTSHAPES_NO_PROGRESS="1")
    return subprocess.run([sys.executable, "-c", NO_DASK, *map(str, argv)], capture_output=True, text=True, cwd=cwd, env=env, timeout=120)


def test_without_dask_the_local_paths_work_and_workers_says_how_to_install_the_extra(tmp_path):
    from smartshapes.examples.liquid import bump_animation
    from smartshapes.worldbrush import World
    from smartshapes.worldbrush.io import save_world
    from shared_data import require_shared

    seq = bump_animation(frames=6).save(tmp_path / "seq")
    r = _no_dask("-q", "fluids", "features", seq, "--workers", "2", "-o", tmp_path / "f.json", cwd=tmp_path)
    assert r.returncode == 0 and (tmp_path / "f.json").exists(), r.stderr  # fluids' --workers is its process pool
    r = _no_dask("-q", "fluids", "features", seq, "--scheduler", "local", "-o", tmp_path / "g.json", cwd=tmp_path)
    assert r.returncode == 2 and 'pip install "smartshapes[dask]"' in r.stderr and "--scheduler" in r.stderr
    pal = tmp_path / "pal.json"
    r = _no_dask(
        "-q",
        "worldbrush",
        "pipette",
        require_shared("points", "cells.csv"),
        "--zone",
        "0,0,1,1",
        "--name",
        "c",
        "--palette",
        pal,
        "--sweeps",
        "10",
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    save_world(World((0, 4, 0, 4), ["point"]), tmp_path / "w.json")
    paste = ["-q", "worldbrush", "paste", tmp_path / "w.json", "--palette", pal, "--color", "c", "--rect", "0,0,4,4"]
    assert _no_dask(*paste, "-o", tmp_path / "a.json", cwd=tmp_path).returncode == 0
    assert _no_dask(*paste, "--tile", "2", "-o", tmp_path / "b.json", cwd=tmp_path).returncode == 0  # in-process tiles
    r = _no_dask(*paste, "--workers", "2", "-o", tmp_path / "c.json", cwd=tmp_path)
    assert r.returncode == 2 and "--workers runs on Dask, which is not installed" in r.stderr and "smartshapes[dask]" in r.stderr
    assert not (tmp_path / "c.json").exists()


def test_dask_client_argument_errors_name_the_option():
    pytest.importorskip("distributed")  # these need the import to get past the install check
    from smartshapes.distributed import dask_client

    with pytest.raises(BadInput, match="--scheduler tcp://HOST:PORT .* or --workers N"):
        with dask_client():
            pass
    with pytest.raises(BadInput, match="--workers must be a whole number"):
        with dask_client(workers=0):
            pass
    with pytest.raises(BadInput, match="cluster's own workers"):
        with dask_client("tcp://127.0.0.1:8786", 2):
            pass
    with pytest.raises(BadInput, match="expected tcp://HOST:PORT"):
        with dask_client("somewhere"):
            pass


def test_an_unreachable_scheduler_is_a_dask_error_naming_the_address():
    pytest.importorskip("distributed") if os.environ.get("CI") != "true" else __import__("distributed")
    from smartshapes.distributed import DaskError, dask_client

    with pytest.raises(DaskError, match=r"cannot reach the Dask scheduler at tcp://127.0.0.1:9: .*dask scheduler"):
        with dask_client("tcp://127.0.0.1:9", timeout=1.0):
            pass


def test_a_running_cluster_is_reached_by_address_and_scheduler_file(client, tmp_path):
    import json

    import smartshapes
    from smartshapes.distributed import dask_client
    from smartshapes.distributed.cluster import check_workers

    infos = check_workers(client)
    assert len(infos) == 2 and {i["smartshapes"] for i in infos.values()} == {smartshapes.__version__}
    assert all(w.startswith("tcp://127.0.0.1:") for w in infos)  # loopback only
    with dask_client(client.scheduler.address) as c:
        assert c.submit(sum, [1, 2, 3]).result() == 6
    f = tmp_path / "scheduler.json"
    f.write_text(json.dumps({"type": "Scheduler", "address": client.scheduler.address, "id": "x", "services": {}, "workers": {}}))
    with dask_client(f) as c:
        assert len(c.scheduler_info(n_workers=-1)["workers"]) == 2


def _fails_on_three(x):
    if x == 3:
        raise BadInput(f"item {x} is bad")
    return x * x


def test_run_tasks_yields_every_result_once_and_reraises_the_first_smartshapes_error(client):
    from smartshapes.distributed import run_tasks

    got = dict(run_tasks(client, _fails_on_three, [(x,) for x in (0, 1, 2, 4, 5)], show_progress=False))
    assert got == {0: 0, 1: 1, 2: 4, 3: 16, 4: 25}
    lazy = dict(run_tasks(client, _fails_on_three, ((x,) for x in range(10) if x != 3), total=9, max_pending=2, show_progress=False))
    assert sorted(lazy.values()) == sorted(x * x for x in range(10) if x != 3)
    with pytest.raises(SmartShapesError, match="item 3 is bad"):
        dict(run_tasks(client, _fails_on_three, [(x,) for x in range(6)], show_progress=False))
