"""Feature extraction over sequences: the analytic bumps, the real splash, FEATURES.json, bad input."""

from __future__ import annotations

import json
import multiprocessing as mp
import threading
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest

from smartshapes.core.sequence import MeshSequence
from smartshapes.errors import BadFile, BadInput, SmartShapesError
from smartshapes.fluids import DetectionParams, extract_features, load_features


def test_every_bump_is_exactly_one_feature_over_its_true_frames(bumps, bumps_features):
    _, ex = bumps
    fs = bumps_features
    truth = ex.truth["bumps"]
    assert len(fs.features) == len(truth)
    for b in truth:
        r = b["radius"]
        # the feature holding the bump's first frame
        first = min(fs.frame_features[b["first"]], key=lambda f: np.hypot(*(f.centroid[[0, 2]] - b["centres"][0][[0, 2]])))
        feat = fs.feature(fs.feature_of(b["first"], first.index))
        assert (feat.first_frame, feat.last_frame) == (b["first"], b["last"])
        for k, (t, idx) in enumerate(feat.nodes):  # no identity switch: every frame is this bump
            c = fs.frame_feature(t, idx).centroid
            assert np.hypot(*(c[[0, 2]] - b["centres"][k][[0, 2]])) < 0.05 * r


def test_parallel_extraction_equals_the_serial_one(bumps, bumps_features):
    fs2 = extract_features(bumps[0], workers=2, show_progress=False)
    assert [f.nodes for f in fs2.features] == [f.nodes for f in bumps_features.features]
    for a, b in zip(fs2.frame_features, bumps_features.frame_features):
        assert [x.vertex_ids.tolist() for x in a] == [x.vertex_ids.tolist() for x in b]


def _same_sets(a, b) -> bool:
    """Bit-for-bit equality of two FeatureSets: FEATURES.json, every frame feature's vertex ids and centroid."""
    if json.dumps(a.to_dict()) != json.dumps(b.to_dict()) or not np.array_equal(a.bounds, b.bounds):
        return False
    pairs = [(x, y) for fa, fb in zip(a.frame_features, b.frame_features, strict=True) for x, y in zip(fa, fb, strict=True)]
    return all(np.array_equal(x.vertex_ids, y.vertex_ids) and np.array_equal(x.centroid, y.centroid) for x, y in pairs)


def test_extraction_on_a_process_pool_or_threads_equals_the_serial_one_bit_for_bit(bumps, bumps_features):
    fork = "fork" in mp.get_all_start_methods() and threading.active_count() == 1  # the workers inherit numba's kernels
    with ProcessPoolExecutor(2, mp_context=mp.get_context("fork" if fork else "spawn")) as pool:
        stored = extract_features(bumps[0], executor=pool, show_progress=False)  # each task reads its frames
        shipped = extract_features(bumps[0], executor=pool, frames="ship", frames_per_task=7, show_progress=False)
    with ThreadPoolExecutor(2) as threads:
        threaded = extract_features(bumps[0], executor=threads, frames_per_task=3, show_progress=False)
    for fs in (stored, shipped, threaded):
        assert _same_sets(fs, bumps_features)
        assert not fs.frame_features[10][0].vertex_ids.flags.writeable  # as segment() leaves them, pickled or not
    with pytest.raises(BadInput, match="not both"):
        extract_features(bumps[0], executor=threads, workers=2, show_progress=False)
    with pytest.raises(BadInput, match="frames must be one of"):
        extract_features(bumps[0], frames="cloud", show_progress=False)


def test_the_crown_is_one_space_time_feature_over_its_frames(splash_features, crown_of):
    fs = splash_features
    crown = {t: crown_of(fs, t) for t in range(11, 23)}
    assert all(c is not None for c in crown.values())
    ids = {fs.feature_of(t, c.index) for t, c in crown.items()}
    assert len(ids) == 1
    feat = fs.feature(ids.pop())
    assert feat.first_frame <= 11 and feat.last_frame >= 22
    # as in Fig. 4.29, the crown's feature begins with the falling drop (a closed frame feature)
    assert fs.frame_feature(*feat.nodes[0]).closed and feat.first_frame == 0


def test_without_closed_open_links_the_drop_and_the_crown_are_two_features(splash_features, crown_of):
    fs = splash_features.reaggregate(link_closed_open=False)
    drop_ids = {fs.feature_of(t, next(f for f in fs.frame_features[t] if f.closed and f.centroid[1] > 0.15).index) for t in range(9)}
    assert len(drop_ids) == 1
    drop = fs.feature(drop_ids.pop())
    assert (drop.first_frame, drop.last_frame) == (0, 8)  # before contact only
    crown_ids = {fs.feature_of(t, crown_of(fs, t).index) for t in range(11, 23)}
    assert len(crown_ids) == 1 and crown_ids.pop() != drop.id


def test_picking_on_the_crown_selects_the_crown_feature(splash_features, splash_path, crown_of):
    fs = splash_features
    seq = MeshSequence(splash_path)
    t = 16
    c = crown_of(fs, t)
    V = seq[t].vertices
    p = V[c.vertex_ids[len(c.vertex_ids) // 2]] + [0.001, 0.0, 0.0]
    fid = fs.select(p, t, V)
    assert fid == fs.feature_of(t, c.index) and len(fs.feature(fid)) > 10
    from scipy.spatial import cKDTree

    lab = fs.frame_labels(t, len(V))
    d, _ = cKDTree(V[lab >= 0]).query(V[lab < 0])
    lonely = V[lab < 0][np.argmax(d)]  # the water vertex farthest from every feature
    with pytest.raises(BadInput, match="no space-time feature"):
        fs.select(lonely, t, V)


def test_features_json_has_the_issue_schema_and_reloads(bumps, bumps_features, tmp_path):
    out = bumps_features.save(tmp_path / "features.json")
    d = json.loads(out.read_text())
    f0 = d["features"][0]
    assert {"id", "first_frame", "last_frame", "frames"} <= set(f0)
    assert {"centroid", "area", "volume", "closed", "n_vertices"} <= set(f0["frames"][0])
    assert f0["frames"][0]["volume"] is None and f0["frames"][0]["closed"] is False
    fs = load_features(out, workers=1)
    assert [f.nodes for f in fs.features] == [f.nodes for f in bumps_features.features]
    d["features"] = d["features"][:1]
    (tmp_path / "edited.json").write_text(json.dumps(d))
    with pytest.raises(BadFile, match="do not match"):
        load_features(tmp_path / "edited.json", workers=1)
    d["version"] = 99
    (tmp_path / "v99.json").write_text(json.dumps(d))
    with pytest.raises(BadFile, match="version"):
        load_features(tmp_path / "v99.json")


def _write_frames(folder, frames):
    folder.mkdir()
    for k, (V, F) in enumerate(frames):
        np.savez(folder / f"frame_{k:04d}.npz", vertices=V, faces=F)


def test_bad_sequences_raise_errors_naming_the_frame(tmp_path, bumps):
    _, ex = bumps
    frames = ex.frames[:4]
    _write_frames(tmp_path / "gap", frames)
    (tmp_path / "gap" / "frame_0002.npz").unlink()
    with pytest.raises(BadFile, match="missing.*2"):
        extract_features(tmp_path / "gap", workers=1, show_progress=False)
    bad = [(V.copy(), F) for V, F in frames]
    bad[2][0][5, 1] = np.nan
    _write_frames(tmp_path / "nan", bad)
    with pytest.raises(BadFile, match="frame_0002.*NaN"):
        extract_features(tmp_path / "nan", workers=1, show_progress=False)
    quads = [(V, np.concatenate([F[:, :3], F[:, :1]], axis=1)) for V, F in frames]
    _write_frames(tmp_path / "quads", quads)
    with pytest.raises(BadFile, match="frame_0000.*faces have shape"):
        extract_features(tmp_path / "quads", workers=1, show_progress=False)
    mixed = tmp_path / "mixed"
    _write_frames(mixed, frames[:2])
    (mixed / "frame_0002.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(BadFile, match="mixes frame formats"):
        extract_features(mixed, workers=1, show_progress=False)
    obj = tmp_path / "obj"
    obj.mkdir()
    (obj / "f_0.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n")
    (obj / "f_1.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\n")
    with pytest.raises(BadFile, match="f_0.obj.*not triangles"):
        extract_features(obj, workers=1, show_progress=False)


def test_a_failure_in_a_worker_process_reaches_the_caller_as_a_smartshapes_error(tmp_path, bumps):
    _, ex = bumps
    bad = [(V.copy(), F) for V, F in ex.frames[:6]]
    bad[5][0][0, 0] = np.inf
    _write_frames(tmp_path / "inf", bad)
    with pytest.raises(SmartShapesError, match="frame_0005"):
        extract_features(tmp_path / "inf", DetectionParams(), workers=2, show_progress=False)
