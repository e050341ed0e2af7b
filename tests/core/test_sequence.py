"""Tests of smartshapes.core.sequence: lazily loaded, validated mesh sequences."""

from __future__ import annotations

import json
import multiprocessing
import os
import pickle
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import trimesh

from smartshapes.core import io
from smartshapes.core.sequence import Frame, MeshSequence, save_sequence
from smartshapes.errors import BadFile, BadInput, MissingFile, SmartShapesError
from shared_data import require_shared as shared_data


def expect_error(exc_type, *phrases, func, **kwargs):
    with pytest.raises(exc_type) as ei:
        func(**kwargs)
    assert isinstance(ei.value, SmartShapesError)
    for ph in phrases:
        assert ph.lower() in str(ei.value).lower(), f"{ph!r} not in {str(ei.value)!r}"
    return ei.value


@pytest.fixture(scope="module")
def dam_break():
    return shared_data("fluids", "dam_break")


@pytest.fixture(scope="module")
def dam_info(dam_break):
    return json.loads((dam_break / "sequence.json").read_text())


def real_frames(folder: Path, numbers) -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    for n in numbers:
        with np.load(folder / f"frame_{n:04d}.npz") as z:
            out.append((z["vertices"], z["faces"]))
    return out


def tetra(shift=0.0):
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float64) + shift
    F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return V, F


# ==========================================================================================
# real sequences
# ==========================================================================================
def test_real_sequences_list_every_frame_in_order_without_gaps():
    drop = MeshSequence(shared_data("fluids", "drop_splash"))
    dam = MeshSequence(shared_data("fluids", "dam_break"))
    assert len(drop) == 60 and drop.frame_numbers == list(range(60)) and drop.gaps == []
    assert len(dam) == 91 and dam.frame_numbers == list(range(91))
    assert drop.format == ".npz" and Path(drop.paths[7]).name == "frame_0007.npz"


def test_frame_counts_match_the_recorded_per_frame_table(dam_break, dam_info):
    seq = MeshSequence(dam_break)
    nv, nf = seq.counts()
    assert nv.tolist() == [f["vertices"] for f in dam_info["frames"]]
    assert nf.tolist() == [f["faces"] for f in dam_info["frames"]]
    assert (nv.min(), nv.max()) == (8214, 25378)  # README table


def test_describe_real_sequence_gives_frame_count_and_vertex_range():
    d = io.describe(shared_data("fluids", "drop_splash"))
    assert d["kind"] == "sequence" and d["frames"] == 60
    assert (d["first_frame"], d["last_frame"]) == (0, 59)
    assert (d["vertices"]["min"], d["vertices"]["max"]) == (29867, 35637)  # README table
    assert (d["faces"]["min"], d["faces"]["max"]) == (59590, 71530)
    json.dumps(d)
    assert "frames      : 60" in io.format_description(d)


def test_a_loaded_frame_holds_the_file_arrays_as_read_only_float64_and_int64(dam_break):
    seq = MeshSequence(dam_break)
    fr = seq[12]
    ((V, F),) = real_frames(dam_break, [12])
    assert isinstance(fr, Frame) and fr.index == 12 and fr.number == 12
    assert fr.path == str(dam_break / "frame_0012.npz")
    assert fr.vertices.dtype == np.float64 and fr.faces.dtype == np.int64
    assert np.array_equal(fr.vertices, V) and np.array_equal(fr.faces, F)
    with pytest.raises(ValueError):
        fr.vertices[0, 0] = 1.0  # cached frames are shared: they must not be mutable
    m = fr.to_trimesh()
    assert m.is_watertight and np.isclose(m.volume, 0.8304661102601282, rtol=0.1)


def test_bounds_and_stats_agree_with_numpy_over_the_frames(dam_break, dam_info):
    seq = MeshSequence(dam_break)[30:36]
    frames = real_frames(dam_break, range(30, 36))
    lo = np.min([V.min(axis=0) for V, _ in frames], axis=0)
    hi = np.max([V.max(axis=0) for V, _ in frames], axis=0)
    assert np.array_equal(seq.bounds(), np.stack([lo, hi]))
    s = seq.stats()
    assert s["frames"] == 6 and s["first_frame"] == 30 and s["last_frame"] == 35
    assert s["vertices"]["max"] == max(f["vertices"] for f in dam_info["frames"][30:36])
    assert s["bounds"] == [lo.tolist(), hi.tolist()]


def test_summary_is_computed_once_and_does_not_evict_cached_frames(dam_break, monkeypatch):
    seq = MeshSequence(dam_break, cache_size=2)[:4]
    kept = seq[0]
    loads = []
    real = MeshSequence._load
    monkeypatch.setattr(MeshSequence, "_load", lambda self, j: loads.append(j) or real(self, j))
    seq.bounds()
    seq.stats()
    seq.counts()
    assert sorted(loads) == [1, 2, 3]  # frame 0 came from the cache, and nothing was read twice
    assert seq[0] is kept


# ==========================================================================================
# cache, slicing, pickling
# ==========================================================================================
def test_lru_cache_keeps_the_most_recent_frames_only(dam_break):
    seq = MeshSequence(dam_break, cache_size=2)
    a = seq[0]
    assert seq[0] is a
    b = seq[1]
    seq[0]  # 0 is now the most recent, 1 the least
    seq[2]  # evicts 1
    assert seq[0] is a
    assert seq[1] is not b and np.array_equal(seq[1].vertices, b.vertices)


def test_cache_size_zero_reloads_every_time(dam_break):
    seq = MeshSequence(dam_break, cache_size=0)
    assert seq[3] is not seq[3]
    expect_error(BadInput, "cache_size", func=MeshSequence, source=dam_break, cache_size=-1)


def test_indexing_supports_negative_positions_slices_and_frame_numbers(dam_break):
    seq = MeshSequence(dam_break)
    assert seq[-1].number == 90
    with pytest.raises(IndexError):
        seq[91]
    sub = seq[10:20:3]
    assert isinstance(sub, MeshSequence) and sub.frame_numbers == [10, 13, 16, 19]
    assert sub[1].number == 13 and sub[1].index == 1
    assert seq.frame(42).number == 42
    expect_error(BadInput, "no frame numbered 500", func=seq.frame, number=500)
    assert [f.number for f in seq[:3]] == [0, 1, 2]


def test_sequence_pickles_as_paths_and_options_only(dam_break):
    seq = MeshSequence(dam_break, cache_size=3)
    for j in range(3):
        seq[j]
    blob = pickle.dumps(seq)
    assert len(blob) < 20_000  # three cached frames hold ~1.5 MB: none of it is pickled
    back = pickle.loads(blob)
    assert back.frame_numbers == seq.frame_numbers and back.cache_size == 3
    assert np.array_equal(back[2].vertices, seq[2].vertices)


def _frame_volume(args):
    seq, j = args
    return float(seq[j].to_trimesh().volume)


def test_a_process_pool_can_load_frames_in_workers(dam_break, dam_info):
    seq = MeshSequence(dam_break)
    ctx = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(max_workers=1, mp_context=ctx) as pool:
        vols = list(pool.map(_frame_volume, [(seq, 0), (seq, 5)]))
    assert np.allclose(vols, [dam_info["frames"][0]["volume"], dam_info["frames"][5]["volume"]], rtol=1e-6)


# ==========================================================================================
# folders of numbered files
# ==========================================================================================
def test_numbers_are_parsed_from_any_prefix_and_sorted_numerically(tmp_path):
    for n in (10, 2, 1):
        io.save_mesh(tetra(n), tmp_path / f"splash{n}.obj")
    (tmp_path / "notes.txt").write_text("x")
    (tmp_path / "splash.obj.mtl").write_text("x")
    seq = MeshSequence(tmp_path)
    assert seq.frame_numbers == [1, 2, 10] and seq.format == ".obj"
    assert np.allclose(seq[2].vertices.min(axis=0), 10)
    assert seq.gaps == list(range(3, 10))


def test_gaps_are_reported_and_can_be_made_an_error(tmp_path):
    save_sequence([tetra(k) for k in range(4)], tmp_path, ext=".ply")
    os.unlink(tmp_path / "frame_0002.ply")
    seq = MeshSequence(tmp_path)
    assert seq.frame_numbers == [0, 1, 3] and seq.gaps == [2]
    assert io.describe(tmp_path)["gaps"] == [2]
    expect_error(BadFile, str(tmp_path), "1 gaps", "missing: 2", func=MeshSequence, source=tmp_path, require_contiguous=True)


def test_mixed_frame_formats_are_rejected(tmp_path):
    save_sequence([tetra(), tetra()], tmp_path)
    io.save_mesh(tetra(), tmp_path / "frame_0002.obj")
    expect_error(BadFile, "mixes frame formats", ".npz: 2 files", ".obj: 1 files", func=MeshSequence, source=tmp_path)


def test_several_series_need_a_prefix(tmp_path):
    save_sequence([tetra(), tetra()], tmp_path, prefix="water_")
    save_sequence([tetra(), tetra(), tetra()], tmp_path, prefix="foam_")
    expect_error(BadFile, "several numbered series", "prefix=", func=MeshSequence, source=tmp_path)
    assert len(MeshSequence(tmp_path, prefix="foam_")) == 3


def test_two_files_for_one_frame_number_are_rejected(tmp_path):
    io.save_mesh(tetra(), tmp_path / "f_1.obj")
    io.save_mesh(tetra(), tmp_path / "f_01.obj")
    expect_error(BadFile, "several files for frame 1", "f_1.obj", "f_01.obj", func=MeshSequence, source=tmp_path)


def test_folders_without_frames_and_missing_paths_are_reported(tmp_path):
    (tmp_path / "readme.txt").write_text("x")
    expect_error(BadFile, str(tmp_path), "no numbered frame files", func=MeshSequence, source=tmp_path)
    expect_error(MissingFile, "nowhere", "does not exist", func=MeshSequence, source=tmp_path / "nowhere")
    io.save_mesh(tetra(), tmp_path / "one.obj")
    expect_error(BadFile, "one.obj", "folder of numbered frames", func=MeshSequence, source=tmp_path / "one.obj")


def test_hidden_temporary_files_are_ignored(tmp_path):
    save_sequence([tetra(), tetra()], tmp_path)
    (tmp_path / ".frame_0005.npz.1234.tmp").write_bytes(b"partial")
    (tmp_path / ".frame_0009.npz").write_bytes(b"partial")
    assert MeshSequence(tmp_path).frame_numbers == [0, 1]


# --- bad frame content --------------------------------------------------------------------
def _bad_frame_folder(tmp_path, **arrays) -> Path:
    save_sequence([tetra() for _ in range(3)], tmp_path)
    np.savez(tmp_path / "frame_0001.npz", **arrays)
    return tmp_path


@pytest.mark.parametrize(
    "arrays, phrase",
    [
        ({"vertices": np.array([[0, 0, np.nan], [1, 0, 0], [0, 1, 0]]), "faces": np.array([[0, 1, 2]])}, "NaN"),
        ({"vertices": np.eye(3), "faces": np.array([[0, 1, 3]])}, "refers to vertex 3"),
        ({"vertices": np.eye(3), "faces": np.array([[0.0, 1.0, 2.0]])}, "faces have dtype float64"),
        ({"vertices": np.array([["a", "b", "c"]] * 3), "faces": np.array([[0, 1, 2]])}, "vertices have dtype <U1"),
        ({"vertices": np.zeros((3, 2)), "faces": np.array([[0, 1, 2]])}, "shape (3, 2)"),
        ({"vertices": np.eye(3), "faces": np.zeros((0, 3), np.int32)}, "no faces"),
        ({"points": np.eye(3)}, "no array named 'vertices', 'faces'"),
    ],
    ids=["nan", "index", "float-faces", "string-vertices", "shape", "empty", "keys"],
)
def test_a_bad_frame_raises_bad_file_naming_that_frame(tmp_path, arrays, phrase):
    seq = MeshSequence(_bad_frame_folder(tmp_path, **arrays))
    assert seq[0].number == 0  # other frames are fine
    expect_error(BadFile, "frame_0001.npz", phrase, func=seq.__getitem__, i=1)
    with pytest.raises(BadFile):
        seq.bounds()


def test_pickled_object_frame_is_refused(tmp_path):
    save_sequence([tetra(), tetra()], tmp_path)
    np.savez(tmp_path / "frame_0001.npz", vertices=np.array([{}, None], dtype=object), faces=np.zeros((1, 3), int))
    expect_error(BadFile, "frame_0001.npz", "Python objects", func=MeshSequence(tmp_path).__getitem__, i=1)


def test_truncated_and_empty_real_frames_are_reported(tmp_path, dam_break):
    data = (dam_break / "frame_0003.npz").read_bytes()
    (tmp_path / "frame_0000.npz").write_bytes((dam_break / "frame_0000.npz").read_bytes())
    (tmp_path / "frame_0001.npz").write_bytes(data[: len(data) // 2])
    (tmp_path / "frame_0002.npz").write_bytes(b"")
    seq = MeshSequence(tmp_path)
    assert len(seq[0].faces) == 16424
    expect_error(BadFile, "frame_0001.npz", "truncated", func=seq.__getitem__, i=1)
    expect_error(BadFile, "frame_0002.npz", "empty", func=seq.__getitem__, i=2)


def test_bad_mesh_frames_in_an_obj_folder_name_the_file(tmp_path):
    save_sequence([tetra(), tetra()], tmp_path, ext=".obj")
    (tmp_path / "frame_0001.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 inf 0\nf 1 2 3\n")
    expect_error(BadFile, "frame_0001.obj", "NaN or infinite", func=MeshSequence(tmp_path).__getitem__, i=1)


# ==========================================================================================
# one-file sequences
# ==========================================================================================
def test_real_frames_round_trip_through_one_npz_lazily(tmp_path, dam_break):
    frames = real_frames(dam_break, [0, 1, 2])
    (p,) = save_sequence(frames, tmp_path / "dam.npz", start=7)
    with np.load(p) as z:
        assert sorted(z.files) == ["faces_0007", "faces_0008", "faces_0009", "frame_count", "vertices_0007", "vertices_0008", "vertices_0009"]
        assert z["vertices_0008"].dtype == np.float32 and z["faces_0008"].dtype == np.int32
    seq = MeshSequence(p)
    assert seq.frame_numbers == [7, 8, 9] and seq.paths == [str(p)] * 3
    assert seq[1].path == f"{p}[vertices_0008]"
    for fr, (V, F) in zip(seq, frames):
        assert np.array_equal(fr.vertices, V) and np.array_equal(fr.faces, F)
    assert io.describe(p)["frames"] == 3 and io.describe(p)["vertices"]["min"] == 8214


def test_fixed_topology_npz_with_a_time_axis_is_read(tmp_path):
    V, F = tetra()
    Vt = np.stack([V + t for t in range(5)])
    io.save_npz_atomic(tmp_path / "anim.npz", vertices=Vt, faces=F)
    seq = MeshSequence(tmp_path / "anim.npz")
    assert len(seq) == 5 and np.array_equal(seq[3].vertices, V + 3) and np.array_equal(seq[3].faces, F)
    assert np.array_equal(seq.bounds(), [[0, 0, 0], [5, 5, 5]])


def test_inconsistent_one_file_sequences_are_reported(tmp_path):
    V, F = tetra()
    io.save_npz_atomic(tmp_path / "a.npz", vertices_0000=V, faces_0000=F, vertices_0001=V)
    expect_error(BadFile, "a.npz", "frames 1 have vertices but no faces", func=MeshSequence, source=tmp_path / "a.npz")
    io.save_npz_atomic(tmp_path / "b.npz", vertices_0000=V, faces_0000=F, frame_count=np.int64(4))
    expect_error(BadFile, "b.npz", "frame_count says 4", "incomplete", func=MeshSequence, source=tmp_path / "b.npz")
    io.save_npz_atomic(tmp_path / "c.npz", vertices=V, faces=F)
    expect_error(BadFile, "c.npz", "(T, V, 3)", func=MeshSequence, source=tmp_path / "c.npz")
    io.save_npz_atomic(tmp_path / "d.npz", grid=np.eye(3))
    expect_error(BadFile, "d.npz", "holds no frames", func=MeshSequence, source=tmp_path / "d.npz")
    (tmp_path / "e.npz").write_bytes(b"PK\x03\x04 not really")
    expect_error(BadFile, "e.npz", "not a valid NPZ", func=MeshSequence, source=tmp_path / "e.npz")


def test_bad_frame_inside_one_npz_names_the_key(tmp_path):
    V, F = tetra()
    io.save_npz_atomic(tmp_path / "s.npz", vertices_0000=V, faces_0000=F, vertices_0001=V, faces_0001=F + 2)
    expect_error(BadFile, "s.npz[vertices_0001]", "frame 1", "refers to vertex", func=MeshSequence(tmp_path / "s.npz").__getitem__, i=1)


# ==========================================================================================
# save_sequence
# ==========================================================================================
@pytest.mark.parametrize("ext", [".npz", ".ply", ".obj"])
def test_saved_real_frames_read_back_identically(tmp_path, dam_break, ext):
    frames = real_frames(dam_break, [40, 41])
    out = save_sequence(frames, tmp_path / "copy", ext=ext)
    assert [p.name for p in out] == [f"frame_0000{ext}", f"frame_0001{ext}"]
    seq = MeshSequence(tmp_path / "copy")
    for fr, (V, F) in zip(seq, frames):
        assert np.array_equal(fr.vertices, V) and np.array_equal(fr.faces, F)


def test_save_sequence_accepts_frames_trimeshes_and_a_whole_sequence(tmp_path, dam_break):
    src = MeshSequence(dam_break)[:2]
    save_sequence(src, tmp_path / "a")
    save_sequence([trimesh.Trimesh(*tetra(), process=False)], tmp_path / "b", digits=6)
    assert MeshSequence(tmp_path / "a").frame_numbers == [0, 1]
    assert (tmp_path / "b" / "frame_000000.npz").exists()


def test_save_sequence_refuses_to_mix_with_existing_frames_unless_overwriting(tmp_path):
    save_sequence([tetra(k) for k in range(5)], tmp_path)
    expect_error(BadFile, str(tmp_path), "already holds 5 frames", "overwrite=True", func=save_sequence, frames=[tetra()], target=tmp_path)
    save_sequence([tetra(9), tetra(8)], tmp_path, overwrite=True)
    seq = MeshSequence(tmp_path)
    assert seq.frame_numbers == [0, 1]  # stale frames 2..4 were removed
    assert np.allclose(seq[0].vertices.min(axis=0), 9)


def test_a_failing_frame_source_leaves_the_previous_sequence_whole(tmp_path):
    def frames():
        yield tetra(0)
        yield tetra(1)
        raise RuntimeError("simulation crashed")

    save_sequence([tetra(7)] * 3, tmp_path)
    before = {n: (tmp_path / n).read_bytes() for n in os.listdir(tmp_path)}
    with pytest.raises(RuntimeError):
        save_sequence(frames(), tmp_path, overwrite=True)  # issue 17: a sequence is saved whole or not at all
    assert {n: (tmp_path / n).read_bytes() for n in os.listdir(tmp_path)} == before
    assert len(MeshSequence(tmp_path)) == 3
    with pytest.raises(RuntimeError):
        save_sequence(frames(), tmp_path / "all.npz")
    assert not (tmp_path / "all.npz").exists()  # the one-file layout is atomic as a whole
    assert not any(n.startswith(".") for n in os.listdir(tmp_path))


def test_save_sequence_validates_each_frame_and_names_it(tmp_path):
    V, F = tetra()
    expect_error(BadInput, "frame 1", "NaN", func=save_sequence, frames=[(V, F), (V * np.nan, F)], target=tmp_path / "x")
    expect_error(BadInput, "frame 0", "expected a Frame", func=save_sequence, frames=["nope"], target=tmp_path / "y")
    expect_error(BadInput, "no frames", func=save_sequence, frames=[], target=tmp_path / "z")
    expect_error(BadInput, ".xyz", func=save_sequence, frames=[(V, F)], target=tmp_path / "w", ext=".xyz")
    expect_error(MissingFile, "does not exist", func=save_sequence, frames=[(V, F)], target=tmp_path / "no" / "such")
