"""The tiled Worldbrush paste on a real Dask LocalCluster: the in-process world bit for bit, a killed worker survived."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from smartshapes.worldbrush import World, pipette, rect_zone
from smartshapes.worldbrush.tiling import tiled_paste
from shared_data import require_shared

pytestmark = pytest.mark.slow  # a Dask LocalCluster, end to end

N = 20000  # elements painted per test world
TILE = 1000  # elements per tile: 5 x 5 tiles, so there are borders of every kind


@pytest.fixture(scope="module")
def cells():
    """(calibrated cells color, empty world of N elements' area, its zone, the in-process tiled world)."""
    from smartshapes.worldbrush.io import load_world

    w = load_world(require_shared("points", "cells.csv"))
    x0, x1, y0, y1 = w.extent
    color = pipette(w, rect_zone(x0, y0, x1, y1), "cells").calibrated(rng=np.random.default_rng(0))
    side = math.sqrt(N / (len(w) / w.area))
    empty, D = World((0, side, 0, side), w.types), rect_zone(0, 0, side, side)
    here, _ = tiled_paste(empty, color, D, rng=np.random.default_rng(7), tile_elements=TILE)
    return color, empty, D, here


def test_tiled_paste_on_dask_equals_the_in_process_tiles_bit_for_bit(executor, cells):
    color, empty, D, here = cells
    dist, rep = tiled_paste(empty, color, D, rng=np.random.default_rng(7), tile_elements=TILE, executor=executor)
    assert dist.same_as(here) and np.array_equal(dist.ids, here.ids)
    other, _ = tiled_paste(empty, color, D, rng=np.random.default_rng(8), tile_elements=TILE, executor=executor)
    assert not other.same_as(here)  # the seed matters


def test_a_worker_killed_mid_paste_is_survived_with_the_same_world(executor, cells, marker):
    from chaos import KillOnceAttributes

    color, empty, D, here = cells
    doomed = dataclasses.replace(color, attributes=KillOnceAttributes(color.attributes, marker=marker, after=4))
    dist, _ = tiled_paste(empty, doomed, D, rng=np.random.default_rng(7), tile_elements=TILE, executor=executor)
    assert marker.exists()
    assert dist.same_as(here)


def test_cli_paste_on_dask_writes_the_in_process_tiled_world(client, tmp_path):
    from smartshapes.cli import main
    from smartshapes.worldbrush.io import save_world

    src = require_shared("points", "cells.csv")
    pal = tmp_path / "pal.json"
    assert main(["-q", "worldbrush", "pipette", str(src), "--zone", "0,0,1,1", "--name", "cells", "--palette", str(pal)]) == 0
    save_world(World((0, 12, 0, 12), ["point"]), tmp_path / "big.json")
    common = ["-q", "worldbrush", "paste", str(tmp_path / "big.json"), "--palette", str(pal), "--color", "cells", "--rect", "0,0,12,12"]
    assert main(common + ["--tile", "3", "-o", str(tmp_path / "here.json")]) == 0
    assert main(common + ["--tile", "3", "--scheduler", client.scheduler.address, "-o", str(tmp_path / "dask.json")]) == 0
    assert (tmp_path / "here.json").read_bytes() == (tmp_path / "dask.json").read_bytes()
    assert main(common + ["--tile", "0.5", "-o", str(tmp_path / "x.json")]) == 2  # below twice the reach: refused
