"""Parts variations over many pairs as Dask tasks: loaded on the workers, deduplicated on the client."""

from __future__ import annotations

import numpy as np
import pytest

from shared_data import require_shared

pytestmark = pytest.mark.slow  # a Dask LocalCluster, end to end

OPTS = {"count": 4, "max_cuts_per_pair": 40}


@pytest.fixture(scope="module")
def tracks(ball_tracks):
    return ball_tracks


@pytest.fixture(scope="module")
def pairs(tracks):
    t0, t1, t2 = tracks
    ldraw = (
        str(require_shared("ldraw", "models", "tractor.mpd")),
        str(require_shared("ldraw", "models", "4096 - Micro Wheels - EB Tractor and Trailer.mpd")),
    )
    return [(t0, t1), (t1, t2), (t0, t1), ldraw]  # pair 2 repeats pair 0 with another seed: duplicates across pairs


@pytest.fixture(scope="module")
def here(pairs):
    from smartshapes.parts.batch import vary_many

    return vary_many(pairs, mode="cross", seed=4, **OPTS)


def _fingerprint(rep):
    return [(k, v.assembly.name, tuple(v.assembly.graph.ids), tuple(v.assembly.graph.types), v.distortion) for k, v in rep.variations]


def test_vary_many_on_dask_gives_the_in_process_variations(executor, pairs, here):
    from smartshapes.parts.batch import vary_many

    dist = vary_many(pairs, mode="cross", seed=4, executor=executor, **OPTS)
    assert _fingerprint(dist) == _fingerprint(here)
    for (_, x), (_, y) in zip(dist.variations, here.variations):
        assert all(np.array_equal(u, w) for u, w in zip(x.assembly.vertices, y.assembly.vertices))


def test_cli_vary_with_pairs_on_a_scheduler_writes_the_in_process_results(client, tracks, tmp_path):
    import json

    from smartshapes.cli import main

    f = tmp_path / "pairs.txt"
    f.write_text("# A B\n" + "\n".join(f"{a} {b}" for a, b in [(tracks[0], tracks[1]), (tracks[1], tracks[2])]) + "\n")
    common = ["-q", "parts", "vary", "--pairs", str(f), "--mode", "cross", "--count", "3", "--seed", "1"]
    assert main(common + ["-o", str(tmp_path / "here")]) == 0
    assert main(common + ["--scheduler", client.scheduler.address, "-o", str(tmp_path / "dask")]) == 0
    a, b = (json.loads((tmp_path / d / "vary.json").read_text()) for d in ("here", "dask"))
    strip = lambda d: [{k: v for k, v in x.items() if k != "seconds"} for x in d["variations"]]  # noqa: E731
    assert a["count"] == b["count"] >= 3 and strip(a) == strip(b)
    names = sorted(p.name for p in (tmp_path / "dask").glob("*.glb"))
    assert names == sorted(p.name for p in (tmp_path / "here").glob("*.glb")) and len(names) == a["count"]
