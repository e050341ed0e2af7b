"""Fluids feature extraction on a real Dask LocalCluster: the same features, bit for bit, as the local path."""

from __future__ import annotations

import json

import numpy as np
import pytest

from shared_data import require_shared

pytestmark = pytest.mark.slow  # a Dask LocalCluster, end to end


@pytest.fixture(scope="module")
def bumps(tmp_path_factory):
    """The analytic bump animation (3 bumps) written as a 24-frame folder, and its local features."""
    from smartshapes.examples.liquid import bump_animation
    from smartshapes.fluids import extract_features

    folder = bump_animation(frames=24).save(tmp_path_factory.mktemp("bumps"))
    return folder, extract_features(folder, workers=1, show_progress=False)


def same_features(a, b) -> bool:
    """Bit-for-bit equality of two FeatureSets: the FEATURES.json text, every vertex id, the bounds."""
    if json.dumps(a.to_dict()) != json.dumps(b.to_dict()) or not np.array_equal(a.bounds, b.bounds):
        return False
    for fa, fb in zip(a.frame_features, b.frame_features, strict=True):
        if len(fa) != len(fb):
            return False
        for x, y in zip(fa, fb):
            if not (
                np.array_equal(x.vertex_ids, y.vertex_ids)
                and np.array_equal(x.centroid, y.centroid)
                and x.area == y.area
                and (x.volume == y.volume or (np.isnan(x.volume) and np.isnan(y.volume)))
            ):
                return False
    return [f.nodes for f in a.features] == [f.nodes for f in b.features]


def test_dask_extraction_of_the_real_splash_equals_the_local_path_bit_for_bit(executor):
    from smartshapes.fluids import extract_features

    src = require_shared("fluids", "drop_splash")
    local = extract_features(src, workers=1, show_progress=False)
    dist = extract_features(src, executor=executor, frames="storage", show_progress=False)
    assert len(dist.features) == len(local.features) > 10
    assert same_features(dist, local)
    assert not dist.frame_features[20][0].vertex_ids.flags.writeable  # as segment() leaves them


def test_shipped_frames_of_an_edited_sequence_give_the_local_features(executor, bumps):
    from smartshapes.fluids import extract_features
    from smartshapes.fluids.extraction import _frames_mode
    from smartshapes.fluids.store import FrameStore

    folder, _ = bumps
    base = FrameStore(folder)
    fr = base[5]
    V = fr.vertices.copy()
    d2 = ((V[:, 0] - 0.0) ** 2 + (V[:, 2] + 0.1) ** 2) / 0.15**2
    V[:, 1] += np.where(d2 < 1, 0.08 * (1 - np.minimum(d2, 1)) ** 3, 0.0)  # a new bump only this client knows
    edited = base.with_frames({5: (V, fr.faces)})
    assert _frames_mode(executor, edited, "auto") == "ship" and _frames_mode(executor, base._seq, "auto") == "storage"
    local = extract_features(edited, workers=1, show_progress=False)
    dist = extract_features(edited, executor=executor, frames_per_task=5, show_progress=False)
    assert same_features(dist, local)
    assert len(local.frame_features[5]) > len(extract_features(folder, workers=1, show_progress=False).frame_features[5])


def test_a_worker_killed_mid_run_is_survived_with_the_same_features(executor, bumps, marker):
    from chaos import KillOnceSequence

    from smartshapes.fluids import extract_features

    folder, local = bumps
    seq = KillOnceSequence(folder, marker=marker, kill_at=12, cache_size=2)
    dist = extract_features(seq, executor=executor, show_progress=False)
    assert marker.exists()  # a worker did die loading frame 12
    assert same_features(dist, local)


def test_paint_strokes_reach_the_workers(executor, bumps):
    from smartshapes.fluids import extract_features

    folder, local = bumps
    ids = local.frame_features[3][0].vertex_ids
    paint = {3: (np.zeros(0, np.int64), ids)}  # erase a feature at frame 3
    a = extract_features(folder, workers=1, paint=paint, show_progress=False)
    b = extract_features(folder, executor=executor, paint=paint, show_progress=False)
    assert same_features(a, b) and len(a.frame_features[3]) == len(local.frame_features[3]) - 1


def test_a_bad_frame_fails_on_the_worker_as_a_smartshapes_error_naming_it(executor, tmp_path, bumps):
    from smartshapes.errors import BadFile, SmartShapesError
    from smartshapes.fluids import extract_features

    folder, _ = bumps
    bad = tmp_path / "bad"
    bad.mkdir()
    for k, f in enumerate(sorted(folder.glob("*.npz"))[:6]):
        d = dict(np.load(f))
        if k == 4:
            d["vertices"][7] = np.inf
        np.savez(bad / f.name, **d)
    with pytest.raises(SmartShapesError) as e:
        extract_features(bad, executor=executor, show_progress=False)
    assert isinstance(e.value, BadFile) and "0004" in str(e.value)


def test_dasks_own_client_executor_gives_the_same_features(client, bumps):
    from smartshapes.fluids import extract_features

    folder, local = bumps
    with client.get_executor(pure=False) as ex:  # neither share() nor run_on_workers(): the sequence travels with each task
        dist = extract_features(folder, executor=ex, show_progress=False)
    assert same_features(dist, local)


def test_cli_features_on_a_scheduler_address_writes_the_local_file(client, bumps, tmp_path):
    from smartshapes.cli import main

    folder, _ = bumps
    assert main(["-q", "fluids", "features", str(folder), "--workers", "1", "-o", str(tmp_path / "local.json")]) == 0
    assert main(["-q", "fluids", "features", str(folder), "--scheduler", client.scheduler.address, "-o", str(tmp_path / "dask.json")]) == 0
    assert (tmp_path / "local.json").read_bytes() == (tmp_path / "dask.json").read_bytes()
