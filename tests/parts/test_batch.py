"""Parts variations over many pairs, one task each (here or on an executor), deduplicated across pairs.

The same on a Dask cluster, and the CLI's ``--scheduler``: tests/distributed/test_batch.py.
"""

from __future__ import annotations

import multiprocessing as mp
import threading
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from smartshapes.errors import BadFile, BadInput
from shared_data import require_shared

OPTS = {"count": 4, "max_cuts_per_pair": 40}


@pytest.fixture(scope="module")
def tracks(ball_tracks):
    return ball_tracks


@pytest.fixture(scope="module")
def tractors():
    return (
        str(require_shared("ldraw", "models", "tractor.mpd")),
        str(require_shared("ldraw", "models", "4096 - Micro Wheels - EB Tractor and Trailer.mpd")),
    )


@pytest.fixture(scope="module")
def pairs(tracks, tractors):
    t0, t1, t2 = tracks
    return [(t0, t1), (t1, t2), (t0, t1), tractors]  # pair 2 repeats pair 0 with another seed: duplicates across pairs


@pytest.fixture(scope="module")
def here(pairs):
    from smartshapes.parts.batch import vary_many

    return vary_many(pairs, mode="cross", seed=4, **OPTS)


def _fingerprint(rep):
    return [(k, v.assembly.name, tuple(v.assembly.graph.ids), tuple(v.assembly.graph.types), v.distortion) for k, v in rep.variations]


def test_variations_over_pairs_are_distinct_valid_and_each_pair_is_plain_vary(pairs, here):
    from smartshapes.parts.batch import pair_seed
    from smartshapes.parts import check, load_assembly, vary
    from smartshapes.parts.variation import IsomorphismIndex

    rep = here
    # (plausibility on by default: no swap of more than half a track, so fewer variations per pair than before)
    assert rep.counts["duplicates_across_pairs"] > 0 and len(rep.variations) >= 6
    idx = IsomorphismIndex()
    for a, b in pairs:
        idx.add(load_assembly(a).graph), idx.add(load_assembly(b).graph)
    for k, v in rep.variations:
        assert idx.add(v.assembly.graph), f"pair {k}: {v.assembly.name} duplicates an input or an earlier variation"
        assert check(v.assembly.graph, rep.pairs[k].report.rules) == []
    made = [len(r.report.variations) for r in rep.pairs]
    kept = [sum(1 for k, _ in rep.variations if k == i) for i in range(len(pairs))]
    assert sum(made) == sum(kept) + rep.counts["duplicates_across_pairs"] and kept[2] < made[2]  # pair 2 repeats pair 0
    a, b = (load_assembly(p) for p in pairs[3])
    plain = vary(a, b, mode="cross", seed=pair_seed(4, 3), **OPTS)
    assert [tuple(v.assembly.graph.ids) for v in plain.variations] == [tuple(v.assembly.graph.ids) for v in rep.pairs[3].report.variations]


def test_vary_many_refuses_missing_partners_and_a_bad_pairs_file(tmp_path, tracks):
    from smartshapes.parts.batch import read_pairs, vary_many

    with pytest.raises(BadInput, match="pair 1 has one"):
        vary_many([(tracks[0], tracks[1]), (tracks[2], None)], mode="cross")
    f = tmp_path / "pairs.txt"
    f.write_text(f"{tracks[0]} {tracks[1]}\nmissing.glb\n")
    with pytest.raises(BadFile, match="line 2: path 1 of the pair does not exist"):
        read_pairs(f)


def test_vary_many_on_a_process_pool_gives_the_in_process_variations(pairs, here):
    from smartshapes.parts.batch import vary_many

    fork = "fork" in mp.get_all_start_methods() and threading.active_count() == 1  # the workers inherit the loaded modules
    with ProcessPoolExecutor(2, mp_context=mp.get_context("fork" if fork else "spawn")) as pool:
        pooled = vary_many(pairs, mode="cross", seed=4, executor=pool, **OPTS)
    assert _fingerprint(pooled) == _fingerprint(here) and pooled.counts == here.counts
    for (_, x), (_, y) in zip(pooled.variations, here.variations):
        assert all(np.array_equal(u, w) for u, w in zip(x.assembly.vertices, y.assembly.vertices))
