"""Tests of smartshapes.core.io: atomic writes, validated mesh/heightmap loading, describe()."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from smartshapes.core import io
from smartshapes.core.heightmap import Heightmap
from smartshapes.errors import BadFile, BadInput, MissingFile, SmartShapesError, UnsupportedFormat
from shared_data import require_shared as shared_data


# ------------------------------------------------------------------------------------------
# shared data
# ------------------------------------------------------------------------------------------

# README of shared/data/terrain: (file, shape, nodata cells, min, max, cell size, origin (SW corner))
_ZION_TOP, _ASTER_TOP = 37.512916763165805, 4852085.0
TERRAIN = [
    ("hugo_site.asc", (55, 76), 2028, 1660.0, 1711.0, (10.0, 10.0), (0.0, 0.0)),
    (
        "SRTMGL3_40.09_-105.56_40.209999999999994_-105.44.asc",
        (144, 144),
        0,
        2186.0,
        3345.0,
        (0.000833333333, 0.000833333333),
        (-105.560416666684, 40.090416666671),
    ),
    ("srtm.tif", (457, 465), 0, 1024.0, 2892.0, (0.000833333333, 0.000833333333), (-113.239583, _ZION_TOP - 457 * 0.0008333333332777843)),
    ("AST_L1A_00303182012144228_Z.tif", (618, 539), 8908, 317.7, 3959.9, (30.0, 30.0), (627175.0, _ASTER_TOP - 618 * 30.0)),
]


def expect_error(exc_type, *phrases, func, **kwargs):
    """Call ``func`` and check that it raises ``exc_type`` (a SmartShapesError) mentioning each phrase."""
    with pytest.raises(exc_type) as ei:
        func(**kwargs)
    assert isinstance(ei.value, SmartShapesError)
    msg = str(ei.value)
    for ph in phrases:
        assert ph.lower() in msg.lower(), f"{ph!r} not in message {msg!r}"
    return ei.value


@pytest.fixture(scope="module")
def fluid_frame():
    """A real closed liquid surface (dam_break frame 5) and its recorded statistics."""
    with np.load(shared_data("fluids", "dam_break", "frame_0005.npz")) as z:
        V, F = z["vertices"], z["faces"]
    info = json.loads(shared_data("fluids", "dam_break", "sequence.json").read_text())["frames"][5]
    return V, F, info


@pytest.fixture()
def box():
    return trimesh.creation.box(extents=(1.0, 2.0, 3.0))


# ==========================================================================================
# atomic writes
# ==========================================================================================
def test_atomic_write_replaces_the_file_content(tmp_path):
    p = tmp_path / "a.bin"
    p.write_bytes(b"old")
    io.write_bytes_atomic(p, b"new content")
    assert p.read_bytes() == b"new content"
    assert sorted(os.listdir(tmp_path)) == ["a.bin"]


def test_atomic_write_leaves_the_original_intact_when_the_writer_raises(tmp_path):
    p = tmp_path / "world.json"
    p.write_text('{"keep": true}')
    with pytest.raises(RuntimeError, match="boom"):
        with io.atomic_write(p, "w") as f:
            f.write('{"half": ')
            f.flush()
            raise RuntimeError("boom")
    assert p.read_text() == '{"keep": true}'
    assert os.listdir(tmp_path) == ["world.json"]  # no temporary file left behind


def test_atomic_write_of_a_new_file_leaves_nothing_when_the_writer_raises(tmp_path):
    with pytest.raises(ValueError):
        with io.atomic_write(tmp_path / "new.npz") as f:
            f.write(b"xx")
            raise ValueError
    assert os.listdir(tmp_path) == []


def test_atomic_write_keeps_the_permissions_of_the_replaced_file(tmp_path):
    p = tmp_path / "a.txt"
    p.write_text("x")
    os.chmod(p, 0o640)
    io.write_text_atomic(p, "y")
    assert p.read_text() == "y"
    assert p.stat().st_mode & 0o777 == 0o640


def test_atomic_write_into_a_missing_folder_names_the_folder(tmp_path):
    expect_error(MissingFile, "nope", "does not exist", func=io.write_text_atomic, path=tmp_path / "nope" / "a.txt", text="x")


def test_atomic_write_onto_a_folder_is_refused(tmp_path):
    expect_error(BadFile, "is a folder", func=io.write_text_atomic, path=tmp_path, text="x")


def test_atomic_write_refuses_append_mode(tmp_path):
    with pytest.raises(BadInput, match="append"):
        with io.atomic_write(tmp_path / "a", "ab"):
            pass


def test_write_json_atomic_converts_numpy_values_and_non_finite_floats(tmp_path):
    p = tmp_path / "a.json"
    io.write_json_atomic(
        p, {"i": np.int64(3), "f": np.float32(0.5), "a": np.arange(3), "nan": float("nan"), "inf": np.float64(np.inf), "path": Path("x/y")}
    )
    assert json.loads(p.read_text()) == {"i": 3, "f": 0.5, "a": [0, 1, 2], "nan": None, "inf": None, "path": "x/y"}


def test_write_json_atomic_unserialisable_value_leaves_the_old_file(tmp_path):
    p = tmp_path / "a.json"
    p.write_text("[1]")
    expect_error(BadInput, "a.json", "not JSON serialisable", func=io.write_json_atomic, path=p, obj={"x": object()})
    assert p.read_text() == "[1]"


def test_save_npz_atomic_round_trips_and_refuses_object_arrays(tmp_path):
    p = tmp_path / "arrays.npz"
    io.save_npz_atomic(p, a=np.arange(5, dtype=np.int32), b=np.eye(2))
    with np.load(p) as z:
        assert z["a"].dtype == np.int32 and z["a"].tolist() == [0, 1, 2, 3, 4]
        assert np.array_equal(z["b"], np.eye(2))
    bad = np.array([{}, None], dtype=object)
    expect_error(BadInput, "o.npz", "objects", func=lambda: io.save_npz_atomic(tmp_path / "o.npz", x=bad))
    assert not (tmp_path / "o.npz").exists()


def test_load_json_reports_line_and_column_of_a_syntax_error(tmp_path):
    p = tmp_path / "w.json"
    p.write_text('{\n  "a": 1,\n  "b": }\n')
    expect_error(BadFile, "w.json", "line 3", func=io.load_json, path=p)
    p.write_text('{"a": [1, 2')
    expect_error(BadFile, "truncated", func=io.load_json, path=p)
    p.write_text("")
    expect_error(BadFile, "w.json", "empty", func=io.load_json, path=p)


# ==========================================================================================
# meshes
# ==========================================================================================
@pytest.mark.parametrize("ext", [".obj", ".ply"])
def test_real_mesh_round_trips_exactly_through_obj_and_ply(tmp_path, fluid_frame, ext):
    V, F, _ = fluid_frame
    p = io.save_mesh((V, F), tmp_path / f"frame{ext}")
    m = io.load_mesh(p)
    assert m.vertices.dtype == np.float64 and m.faces.dtype == np.int64
    assert np.array_equal(m.vertices, V.astype(np.float64))
    assert np.array_equal(m.faces, F)


def test_float64_coordinates_survive_ply_and_obj_without_rounding(tmp_path):
    V = np.array([[627175.123456789, 4852085.987654321, 1e-12], [1, 0, 0], [0, 1, 0]])
    F = np.array([[0, 1, 2]])
    for ext in (".ply", ".obj"):
        m = io.load_mesh(io.save_mesh((V, F), tmp_path / f"utm{ext}"))
        assert np.array_equal(m.vertices, V), ext


@pytest.mark.parametrize("ext", [".stl", ".off", ".glb"])
def test_mesh_round_trips_through_stl_off_glb_with_float32_precision(tmp_path, fluid_frame, ext):
    V, F, info = fluid_frame
    m = io.load_mesh(io.save_mesh((V, F), tmp_path / f"frame{ext}"))
    assert len(m.faces) == len(F) == info["faces"]
    assert len(m.vertices) == info["vertices"]  # STL corners are welded back into shared vertices
    assert m.is_watertight
    assert np.isclose(m.volume, info["volume"], rtol=1e-5)


def test_stl_corners_are_welded_so_a_box_is_one_closed_component(tmp_path, box):
    p = tmp_path / "box.stl"
    p.write_bytes(box.export(file_type="stl"))
    m = io.load_mesh(p)
    assert (len(m.vertices), len(m.faces)) == (8, 12)
    assert m.is_watertight and np.isclose(m.volume, 6.0)


def test_describe_mesh_matches_the_recorded_statistics_of_a_real_liquid_frame(tmp_path, fluid_frame):
    V, F, info = fluid_frame
    d = io.describe(io.save_mesh((V, F), tmp_path / "frame.ply"))
    assert d["kind"] == "mesh"
    assert (d["vertices"], d["faces"]) == (info["vertices"], info["faces"])
    assert d["closed"] is info["closed"] is True
    assert d["components"] == info["components"]
    assert np.isclose(d["area"], info["area"], rtol=1e-6)
    assert np.isclose(d["volume"], info["volume"], rtol=1e-6)
    assert np.allclose(d["bounds"], [V.min(axis=0), V.max(axis=0)])
    json.dumps(d)  # JSON-able


def test_describe_counts_components_and_omits_volume_for_open_meshes(tmp_path, box):
    two = trimesh.util.concatenate([box, box.copy().apply_translation([5, 0, 0])])
    d = io.describe(io.save_mesh(two, tmp_path / "two.ply"))
    assert d["components"] == 2 and d["closed"] is True and np.isclose(d["volume"], 12.0)
    opened = (np.asarray(box.vertices), np.asarray(box.faces)[:-1])
    d = io.describe(io.save_mesh(opened, tmp_path / "open.obj"))
    assert d["closed"] is False and "volume" not in d


def _two_node_scene():
    a = trimesh.creation.box()
    b = trimesh.creation.icosphere(subdivisions=1)
    sc = trimesh.Scene()
    sc.add_geometry(a, node_name="body", geom_name="body")
    sc.add_geometry(b, node_name="head", geom_name="head", transform=trimesh.transformations.translation_matrix([0, 0, 3]))
    return a, b, sc


def test_glb_nodes_are_concatenated_with_their_transforms(tmp_path):
    a, b, sc = _two_node_scene()
    p = tmp_path / "robot.glb"
    p.write_bytes(sc.export(file_type="glb"))
    m = io.load_mesh(p)
    assert len(m.vertices) == len(a.vertices) + len(b.vertices)
    assert len(m.faces) == len(a.faces) + len(b.faces)
    assert np.isclose(m.bounds[1, 2], 4.0)  # sphere of radius 1 moved to z = 3


def test_glb_parts_are_named_after_nodes_and_placed_in_world_coordinates(tmp_path):
    a, b, sc = _two_node_scene()
    p = tmp_path / "robot.glb"
    p.write_bytes(sc.export(file_type="glb"))
    parts = io.load_mesh_parts(p)
    assert set(parts) == {"body", "head"}
    assert len(parts["head"].faces) == len(b.faces)
    assert np.allclose(parts["head"].centroid, [0, 0, 3], atol=1e-6)
    assert np.allclose(parts["body"].bounds, a.bounds)


def test_obj_objects_and_groups_become_parts_holding_only_their_vertices(tmp_path):
    p = tmp_path / "chair.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nv 1 1 1\nv 2 2 2\nvt 0 0\no seat\nf 1/1 2/1 3/1\no leg\nf 1/1 3/1 4/1\nf 4 5 6\n")
    parts = io.load_mesh_parts(p)
    assert set(parts) == {"seat", "leg"}
    assert len(parts["seat"].faces) == 1 and len(parts["seat"].vertices) == 3
    assert len(parts["leg"].faces) == 2 and len(parts["leg"].vertices) == 5
    assert np.allclose(parts["leg"].vertices.max(axis=0), [2, 2, 2])
    whole = io.load_mesh(p)
    assert len(whole.vertices) == 6 and whole.faces.tolist() == [[0, 1, 2], [0, 2, 3], [3, 4, 5]]  # file order kept
    q = tmp_path / "groups.obj"
    q.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\ng a\nf 1 2 3\ng b\nf 1 3 4\n")
    assert {k: len(v.faces) for k, v in io.load_mesh_parts(q).items()} == {"a": 1, "b": 1}


@pytest.mark.parametrize("ext", [".obj", ".glb"])
def test_saved_parts_load_back_with_their_names(tmp_path, ext, box):
    parts = {"wall": box, "roof": box.copy().apply_translation([0, 0, 4])}
    back = io.load_mesh_parts(io.save_mesh_parts(parts, tmp_path / f"house{ext}"))
    assert set(back) == {"wall", "roof"}
    assert np.allclose(back["roof"].bounds, parts["roof"].bounds, atol=1e-6)


def test_gltf_with_external_buffers_loads_and_a_missing_buffer_is_named(tmp_path, box):
    files = box.export(file_type="gltf")
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
    m = io.load_mesh(tmp_path / "model.gltf")
    assert (len(m.vertices), len(m.faces)) == (8, 12) and m.is_watertight
    buffers = [n for n in files if n.endswith(".bin")]
    os.unlink(tmp_path / buffers[0])
    expect_error(BadFile, "model.gltf", "missing file", buffers[0], func=io.load_mesh, path=tmp_path / "model.gltf")


def test_single_mesh_formats_give_one_part_named_after_the_file(tmp_path, box):
    parts = io.load_mesh_parts(io.save_mesh(box, tmp_path / "brick.ply"))
    assert list(parts) == ["brick"]


def test_save_mesh_validates_its_input(tmp_path, box):
    expect_error(BadInput, "NaN", func=io.save_mesh, mesh=(np.array([[0, 0, np.nan], [1, 0, 0], [0, 1, 0]]), [[0, 1, 2]]), path=tmp_path / "a.ply")
    expect_error(BadInput, "vertex 5", func=io.save_mesh, mesh=(np.eye(3), [[0, 1, 5]]), path=tmp_path / "a.ply")
    expect_error(BadInput, "dtype", func=io.save_mesh, mesh=(np.eye(3), [[0.0, 1.0, 2.0]]), path=tmp_path / "a.ply")
    expect_error(UnsupportedFormat, "a.xyz", ".ply", func=io.save_mesh, mesh=box, path=tmp_path / "a.xyz")
    assert os.listdir(tmp_path) == []


# --- bad mesh input -----------------------------------------------------------------------
MESH_EXTS = [".obj", ".ply", ".stl", ".off", ".glb"]


@pytest.mark.parametrize("ext", MESH_EXTS)
def test_empty_mesh_file_is_reported_as_empty(tmp_path, ext):
    p = tmp_path / f"empty{ext}"
    p.write_bytes(b"")
    expect_error(BadFile, f"empty{ext}", "empty", func=io.load_mesh, path=p)


@pytest.mark.parametrize("ext", MESH_EXTS)
def test_real_mesh_cut_in_half_is_reported_as_truncated(tmp_path, fluid_frame, ext):
    V, F, _ = fluid_frame
    data = io.save_mesh((V, F), tmp_path / f"whole{ext}").read_bytes()
    p = tmp_path / f"half{ext}"
    p.write_bytes(data[: len(data) // 2])
    expect_error(BadFile, f"half{ext}", "truncated", func=io.load_mesh, path=p)


@pytest.mark.parametrize("ext", [".obj", ".ply", ".off", ".stl"])
def test_nan_vertex_in_a_mesh_file_is_reported(tmp_path, ext):
    V = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, np.nan, 0.0], [0.0, 0.0, 1.0]])
    F = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])
    p = tmp_path / f"nan{ext}"
    if ext == ".obj":
        p.write_text("v 0 0 0\nv 1 0 0\nv 0 nan 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n")
    elif ext == ".ply":
        p.write_bytes(io._ply_bytes(V, F))
    else:
        data = trimesh.Trimesh(V, F, process=False, validate=False).export(file_type=ext[1:])
        p.write_bytes(data.encode() if isinstance(data, str) else data)
    expect_error(BadFile, f"nan{ext}", "NaN", func=io.load_mesh, path=p)


@pytest.mark.parametrize(
    "name, text",
    [
        ("oor.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n"),
        (
            "oor.ply",
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
            "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n",
        ),
        ("oor.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n"),
    ],
)
def test_face_index_out_of_range_is_reported(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    phrase = {".obj": "out of range", ".ply": "only 3 vertices", ".off": "outside the range of its vertices"}[Path(name).suffix]
    expect_error(BadFile, name, phrase, func=io.load_mesh, path=p)


def test_mesh_without_faces_is_reported(tmp_path):
    p = tmp_path / "points.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    expect_error(BadFile, "points.obj", "no triangle faces", func=io.load_mesh, path=p)


@pytest.mark.parametrize("ext", MESH_EXTS)
def test_wrong_content_in_a_mesh_file_is_reported_with_the_format(tmp_path, ext):
    p = tmp_path / f"picture{ext}"
    buf = Image.new("RGB", (4, 4))
    buf.save(tmp_path / "pic.png")
    p.write_bytes((tmp_path / "pic.png").read_bytes() * 3)
    fmt = "GLTF" if ext == ".glb" else ext[1:].upper()
    expect_error(BadFile, f"picture{ext}", fmt, func=io.load_mesh, path=p)


def test_mesh_loader_rejects_wrong_extension_listing_supported_ones(tmp_path):
    p = tmp_path / "mesh.txt"
    p.write_text("v 0 0 0\n")
    expect_error(UnsupportedFormat, "mesh.txt", ".txt", ".obj", ".ply", ".glb", func=io.load_mesh, path=p)
    q = tmp_path / "terrain.asc"
    q.write_text("ncols 2\n")
    expect_error(UnsupportedFormat, "terrain.asc", "load_heightmap", func=io.load_mesh, path=q)


def test_mesh_loader_rejects_folders_and_missing_files_with_a_suggestion(tmp_path, box):
    d = tmp_path / "model.obj"
    d.mkdir()
    expect_error(MissingFile, "model.obj", "folder", func=io.load_mesh, path=d)
    io.save_mesh(box, tmp_path / "bunny.ply")
    expect_error(MissingFile, "bunyy.ply", "does not exist", "bunny.ply", func=io.load_mesh, path=tmp_path / "bunyy.ply")


def test_check_mesh_arrays_rejects_wrong_shapes_and_dtypes():
    expect_error(BadInput, "shape", func=io.check_mesh_arrays, vertices=np.zeros((3, 2)), faces=[[0, 1, 2]])
    expect_error(BadInput, "dtype", func=io.check_mesh_arrays, vertices=np.array([["a", "b", "c"]] * 3), faces=[[0, 1, 2]])
    expect_error(BadInput, "dtype", func=io.check_mesh_arrays, vertices=np.eye(3), faces=np.array([[0, 1, 2]], dtype=complex))
    expect_error(BadInput, "vertex -1", func=io.check_mesh_arrays, vertices=np.eye(3), faces=[[0, 1, -1]])
    err = expect_error(
        BadFile,
        "f.npz",
        "frame 3",
        "no faces",
        func=io.check_mesh_arrays,
        vertices=np.eye(3),
        faces=np.zeros((0, 3), int),
        path="f.npz",
        what="frame 3",
    )
    assert err.path == "f.npz"


# ==========================================================================================
# heightmaps
# ==========================================================================================
@pytest.mark.parametrize("name, shape, n_nodata, zmin, zmax, cell, origin", TERRAIN, ids=[t[0][:12] for t in TERRAIN])
def test_real_dem_matches_readme_and_its_npy_copy_cell_by_cell(name, shape, n_nodata, zmin, zmax, cell, origin):
    p = shared_data("terrain", name)
    hm = io.load_heightmap(p)
    ref = np.load(p.with_suffix(".npy"))
    assert hm.shape == shape == ref.shape
    nan = np.isnan(hm.z)
    assert int(nan.sum()) == n_nodata
    assert np.array_equal(nan, np.isnan(ref))
    assert np.max(np.abs(hm.z[~nan] - ref[~nan])) < 1e-3
    assert np.isclose(np.nanmin(hm.z), zmin, atol=0.05) and np.isclose(np.nanmax(hm.z), zmax, atol=0.05)
    assert np.allclose(hm.cell_size, cell, rtol=1e-9)
    assert np.allclose(hm.origin, origin, rtol=0, atol=1e-6 * max(1.0, abs(origin[1])))
    assert hm.source == str(p)


def test_real_geotiffs_report_their_crs_and_nodata():
    aster = io.load_heightmap(shared_data("terrain", "AST_L1A_00303182012144228_Z.tif"))
    assert aster.meta["crs"] == "EPSG:32718" and aster.meta["nodata"] == -9999
    zion = io.load_heightmap(shared_data("terrain", "srtm.tif"))
    assert zion.meta["crs"] == "EPSG:4326" and zion.meta["crs_kind"] == "geographic" and zion.meta["nodata"] == 65535


def test_real_npy_copies_load_with_their_nan_nodata_and_a_given_cell_size():
    p = shared_data("terrain", "hugo_site.npy")
    hm = io.load_heightmap(p, cell_size=10.0, origin=(5.0, 7.0))
    assert hm.shape == (55, 76) and int(np.isnan(hm.z).sum()) == 2028
    assert hm.cell_size == (10.0, 10.0) and hm.origin == (5.0, 7.0)
    assert io.load_heightmap(p).cell_size == (1.0, 1.0)


def test_hugo_outlet_is_the_lowest_cell_on_the_east_edge():
    hm = io.load_heightmap(shared_data("terrain", "hugo_site.asc"))
    east = hm.z[:, -1]
    assert int(np.nanargmin(east)) == 28  # README: outlet at row 28, column 75


def test_describe_heightmap_gives_the_heightmap_stats():
    p = shared_data("terrain", "hugo_site.asc")
    d = io.describe(p)
    stats = io.load_heightmap(p).stats()
    assert {k: d[k] for k in stats} == stats
    assert d["format"] == "asc" and d["nodata_cells"] == 2028
    json.dumps(d)


@pytest.fixture()
def small_hm():
    rng = np.random.default_rng(0)
    z = 1000.0 + rng.normal(0, 50, (13, 17))
    z[2, 3] = z[0, 0] = np.nan
    return Heightmap(z, cell_size=(2.5, 3.0), origin=(627175.0, 4833545.0), meta={"crs": "EPSG:32718", "crs_kind": "projected"})


@pytest.mark.parametrize("ext", [".npy", ".asc", ".tif"])
def test_heightmap_round_trips_without_loss(tmp_path, small_hm, ext):
    back = io.load_heightmap(io.save_heightmap(small_hm, tmp_path / f"t{ext}"))
    assert np.array_equal(back.z, small_hm.z, equal_nan=True)
    if ext != ".npy":
        assert back.cell_size == small_hm.cell_size and back.origin == small_hm.origin
    if ext == ".tif":
        assert back.meta["crs"] == "EPSG:32718"


def test_real_dem_round_trips_through_asc_and_tif(tmp_path):
    hm = io.load_heightmap(shared_data("terrain", "AST_L1A_00303182012144228_Z.tif"))
    for ext in (".asc", ".tif"):
        back = io.load_heightmap(io.save_heightmap(hm, tmp_path / f"aster{ext}"))
        assert np.array_equal(back.z, hm.z, equal_nan=True), ext
        assert back.origin == hm.origin and back.cell_size == hm.cell_size


def test_png_round_trip_recovers_metres_within_one_code(tmp_path, small_hm):
    p = io.save_heightmap(small_hm, tmp_path / "t.png")
    with Image.open(p) as im:
        assert im.mode.startswith("I;16")
    back = io.load_heightmap(p)
    finite = np.isfinite(small_hm.z)
    assert np.array_equal(np.isnan(back.z), ~finite)
    step = (np.nanmax(small_hm.z) - np.nanmin(small_hm.z)) / 65534
    assert np.max(np.abs(back.z[finite] - small_hm.z[finite])) <= step / 2 + 1e-9
    assert back.cell_size == small_hm.cell_size and back.origin == small_hm.origin


def test_png_without_metadata_reads_raw_codes_unless_a_scale_is_given(tmp_path):
    codes = np.array([[0, 1000, 65535], [200, 300, 400]], dtype=np.uint16)
    p = tmp_path / "raw16.png"
    Image.fromarray(codes).save(p)
    assert np.array_equal(io.load_heightmap(p).z, codes)
    assert np.allclose(io.load_heightmap(p, z_scale=0.1).z, codes * 0.1)
    zr = io.load_heightmap(p, z_range=(100.0, 200.0)).z
    assert zr[0, 0] == 100.0 and zr[0, 2] == 200.0
    assert np.isnan(io.load_heightmap(p, nodata=0).z[0, 0])
    q = tmp_path / "raw8.png"
    Image.fromarray(np.array([[0, 255], [10, 20]], dtype=np.uint8)).save(q)
    hm = io.load_heightmap(q, z_range=(0.0, 51.0))
    assert hm.meta["bits"] == 8 and hm.z[0, 1] == 51.0 and hm.z[1, 0] == 2.0


def test_png_alpha_zero_marks_nodata(tmp_path):
    la = np.zeros((3, 3, 2), dtype=np.uint8)
    la[..., 0] = 7
    la[..., 1] = 255
    la[1, 1, 1] = 0
    Image.fromarray(la, mode="LA").save(tmp_path / "la.png")
    z = io.load_heightmap(tmp_path / "la.png").z
    assert np.isnan(z[1, 1]) and int(np.isnan(z).sum()) == 1 and z[0, 0] == 7


def test_colour_png_is_rejected_with_a_fix(tmp_path):
    Image.new("RGB", (4, 4)).save(tmp_path / "photo.png")
    expect_error(BadFile, "photo.png", "RGB", "grayscale", func=io.load_heightmap, path=tmp_path / "photo.png")


def test_asc_header_is_case_insensitive_and_cell_centres_are_converted(tmp_path):
    p = tmp_path / "c.asc"
    p.write_text("NCOLS 3\nNROWS 2\nXLLCENTER 10\nYLLCENTER 20\nCELLSIZE 2\nNODATA_VALUE -1\n1 2 3\n4 -1 6\n")
    hm = io.load_heightmap(p)
    assert hm.origin == (9.0, 19.0) and hm.cell_size == (2.0, 2.0)
    assert np.array_equal(hm.z, [[1, 2, 3], [4, np.nan, 6]], equal_nan=True)
    q = tmp_path / "dxdy.asc"
    q.write_text("ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ndx 1.5\ndy 3\n1 2\n3 4\n")
    assert io.load_heightmap(q).cell_size == (1.5, 3.0)


def test_asc_rows_wrapped_over_several_lines_are_read_in_row_major_order(tmp_path):
    p = tmp_path / "wrap.asc"
    p.write_text("ncols 4\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n3 4\n5 6 7\n8\n")
    assert io.load_heightmap(p).z.tolist() == [[1, 2, 3, 4], [5, 6, 7, 8]]


def test_asc_short_line_is_reported_with_its_line_number(tmp_path):
    src = shared_data("terrain", "hugo_site.asc").read_text().splitlines()
    src[6] = src[6].rsplit(" ", 1)[0]  # line 7 = first data row loses its last value
    p = tmp_path / "x.asc"
    p.write_text("\n".join(src) + "\n")
    expect_error(BadFile, "x.asc: line 7 has 75 values, expected 76 (ncols)", func=io.load_heightmap, path=p)


def test_asc_cut_in_half_says_how_many_rows_were_found(tmp_path):
    data = shared_data("terrain", "hugo_site.asc").read_bytes()
    p = tmp_path / "half.asc"
    p.write_bytes(data[: len(data) // 2])
    err = expect_error(BadFile, "half.asc", "truncated", "expected 55 (nrows)", func=io.load_heightmap, path=p)
    full = int(str(err).split("truncated: ")[1].split(" ")[0])
    assert 20 < full < 35


def test_asc_extra_rows_and_bad_tokens_and_headers_are_reported(tmp_path):
    base = "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n"
    cases = [
        (base + "1 2\n3 4\n5 6\n", "3 rows of values, expected 2 (nrows)"),
        (base + "1 2\n3 x4\n", "line 7, value 2: expected a number"),
        ("ncols 2\nnrows 2\nxllcorner 0\ncellsize 1\n1 2\n3 4\n", "lacks yllcorner"),
        ("ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize -1\n1 2\n3 4\n", "cell size must be positive"),
        ("ncols 2.5\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n3 4\n", "must be a whole number in 1.."),
        ("ncols 2\nnrows 2\nfoo 0\n", "line 3: expected a header key"),
        ("1 2\n3 4\n", "no header"),
    ]
    for k, (text, phrase) in enumerate(cases):
        p = tmp_path / f"case{k}.asc"
        p.write_text(text)
        expect_error(BadFile, f"case{k}.asc", phrase, func=io.load_heightmap, path=p)


def test_binary_content_in_an_asc_file_is_reported(tmp_path):
    p = tmp_path / "bin.asc"
    p.write_bytes(shared_data("terrain", "srtm.tif").read_bytes()[:500])
    expect_error(BadFile, "bin.asc", "not a text file", func=io.load_heightmap, path=p)


def test_geotiff_pixel_is_point_tie_point_is_shifted_half_a_cell(tmp_path):
    import tifffile

    z = np.arange(12, dtype=np.float32).reshape(3, 4)
    tags = [
        (33550, "d", 3, (2.0, 5.0, 0.0), True),
        (33922, "d", 6, (0.0, 0.0, 0.0, 100.0, 200.0, 0.0), True),
        (34735, "H", 8, (1, 1, 0, 1, 1025, 0, 1, 2), True),  # RasterPixelIsPoint
    ]
    tifffile.imwrite(tmp_path / "pt.tif", z, extratags=tags)
    hm = io.load_heightmap(tmp_path / "pt.tif")
    assert hm.origin == (99.0, 200.0 + 2.5 - 3 * 5.0)
    assert np.array_equal(hm.z, z)


def test_geotiff_with_positive_y_transform_is_flipped_to_north_up(tmp_path):
    import tifffile

    z = np.arange(6, dtype=np.float32).reshape(2, 3)  # row 0 is the southern row in this file
    M = (10.0, 0, 0, 500.0, 0, 10.0, 0, 1000.0, 0, 0, 0, 0, 0, 0, 0, 1)
    tifffile.imwrite(tmp_path / "south_up.tif", z, extratags=[(34264, "d", 16, M, True)])
    hm = io.load_heightmap(tmp_path / "south_up.tif")
    assert hm.origin == (500.0, 1000.0)
    assert np.array_equal(hm.z, z[::-1])


@pytest.mark.parametrize(
    "array, phrase",
    [
        (np.array([["a", "b"], ["c", "d"]]), "dtype <U1"),
        (np.array([[1 + 2j, 0], [0, 0]]), "complex"),
        (np.array([[True, False], [False, True]]), "booleans"),
        (np.zeros((3, 3, 3), np.float32), "3D array"),
        (np.zeros(5), "1D array"),
        (np.zeros((1, 5)), "too small"),
        (np.full((3, 3), np.nan), "every cell"),
        (np.array([[1.0, np.inf], [0.0, 0.0]]), "infinite"),
    ],
    ids=["strings", "complex", "bool", "3d", "1d", "1xN", "all-nan", "inf"],
)
def test_npy_with_a_wrong_dtype_or_shape_is_rejected(tmp_path, array, phrase):
    p = tmp_path / "bad.npy"
    np.save(p, array)
    expect_error(BadFile, "bad.npy", phrase, func=io.load_heightmap, path=p)


def test_npy_of_python_objects_is_rejected_without_unpickling(tmp_path):
    p = tmp_path / "obj.npy"
    np.save(p, np.array([[{}, None], [1, 2]], dtype=object), allow_pickle=True)
    expect_error(BadFile, "obj.npy", "Python objects", func=io.load_heightmap, path=p)


@pytest.mark.parametrize("ext", [".tif", ".png"])
def test_image_heightmaps_with_complex_or_colour_pixels_are_rejected(tmp_path, ext):
    import tifffile

    p = tmp_path / f"bad{ext}"
    if ext == ".tif":
        tifffile.imwrite(p, np.zeros((4, 4), np.complex64))
        phrase = "complex"
    else:
        Image.new("P", (4, 4)).save(p)
        phrase = "grayscale"
    expect_error(BadFile, f"bad{ext}", phrase, func=io.load_heightmap, path=p)


def test_rgb_tiff_is_rejected(tmp_path):
    import tifffile

    tifffile.imwrite(tmp_path / "rgb.tif", np.zeros((4, 4, 3), np.uint8), photometric="rgb")
    expect_error(BadFile, "rgb.tif", "3 samples per pixel", func=io.load_heightmap, path=tmp_path / "rgb.tif")


# --- bad input shared by all heightmap loaders ---------------------------------------------
HM_REAL = {
    ".npy": ("terrain", "hugo_site.npy"),
    ".asc": ("terrain", "hugo_site.asc"),
    ".tif": ("terrain", "AST_L1A_00303182012144228_Z.tif"),
    ".png": None,  # made from a real DEM below
}


def _real_heightmap_bytes(tmp_path, ext) -> bytes:
    if HM_REAL[ext] is None:
        hm = io.load_heightmap(shared_data("terrain", "hugo_site.asc"))
        return io.save_heightmap(hm, tmp_path / f"src{ext}").read_bytes()
    return shared_data(*HM_REAL[ext]).read_bytes()


@pytest.mark.parametrize("ext", list(HM_REAL))
def test_empty_heightmap_file_is_reported_as_empty(tmp_path, ext):
    p = tmp_path / f"empty{ext}"
    p.write_bytes(b"")
    expect_error(BadFile, f"empty{ext}", "empty (0 bytes)", func=io.load_heightmap, path=p)


@pytest.mark.parametrize("ext", list(HM_REAL))
def test_real_heightmap_cut_in_half_is_reported(tmp_path, ext):
    data = _real_heightmap_bytes(tmp_path, ext)
    p = tmp_path / f"half{ext}"
    p.write_bytes(data[: len(data) // 2])
    expect_error(BadFile, f"half{ext}", "truncated", func=io.load_heightmap, path=p)


@pytest.mark.parametrize("ext", list(HM_REAL))
def test_all_nodata_heightmap_is_reported(tmp_path, ext):
    nan = Heightmap(np.array([[np.nan, np.nan], [np.nan, 1.0]]))
    p = tmp_path / f"nan{ext}"
    if ext == ".npy":
        np.save(p, np.full((4, 4), np.nan))
    elif ext == ".asc":
        p.write_text("ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\nNODATA_value -9999\n-9999 nan\n-9999 -9999\n")
    elif ext == ".tif":
        import tifffile

        tifffile.imwrite(p, np.full((3, 3), np.nan, np.float32))
    else:
        io.save_heightmap(nan, p)  # one valid cell, stored as code 1; declare that code nodata too
        expect_error(BadFile, f"nan{ext}", "every cell", func=io.load_heightmap, path=p, nodata=1)
        return
    expect_error(BadFile, f"nan{ext}", "every cell", "nodata", func=io.load_heightmap, path=p)


@pytest.mark.parametrize("ext", list(HM_REAL))
def test_nan_cells_in_a_heightmap_become_nodata_not_errors(tmp_path, ext):
    hm = Heightmap(np.array([[1.0, np.nan, 3.0], [4.0, 5.0, np.nan]]), cell_size=2.0)
    back = io.load_heightmap(io.save_heightmap(hm, tmp_path / f"holes{ext}"))
    assert np.array_equal(np.isnan(back.z), np.isnan(hm.z))


def test_heightmap_loader_rejects_wrong_extension_folders_and_missing_files(tmp_path):
    p = tmp_path / "terrain.dem"
    p.write_text("1 2\n3 4\n")
    expect_error(UnsupportedFormat, "terrain.dem", ".asc", ".tif", func=io.load_heightmap, path=p)
    q = tmp_path / "bunny.obj"
    q.write_text("v 0 0 0\n")
    expect_error(UnsupportedFormat, "bunny.obj", "load_mesh", func=io.load_heightmap, path=q)
    (tmp_path / "dem.tif").mkdir()
    expect_error(MissingFile, "dem.tif", "folder", func=io.load_heightmap, path=tmp_path / "dem.tif")
    expect_error(MissingFile, "missing.asc", "does not exist", func=io.load_heightmap, path=tmp_path / "missing.asc")


def test_z_scale_on_a_non_png_is_a_bad_input():
    with pytest.raises(BadInput, match="PNG"):
        io.load_heightmap(shared_data("terrain", "hugo_site.asc"), z_scale=2.0)


@settings(max_examples=20, deadline=None)
@given(
    st.integers(2, 6),
    st.integers(2, 6),
    st.integers(0, 2**32 - 1),
    st.sampled_from([".asc", ".tif", ".npy"]),
    st.floats(1e-3, 1e3),
)
def test_any_finite_grid_with_holes_round_trips_exactly(tmp_path_factory, rows, cols, seed, ext, scale):
    rng = np.random.default_rng(seed)
    z = rng.normal(0, scale, (rows, cols))
    z[rng.random((rows, cols)) < 0.2] = np.nan
    z[0, 0] = scale  # at least one valid cell
    hm = Heightmap(z, cell_size=(scale, 2 * scale), origin=(rng.normal() * 1e5, rng.normal() * 1e5))
    back = io.load_heightmap(io.save_heightmap(hm, tmp_path_factory.mktemp("h") / f"g{ext}"))
    assert np.array_equal(back.z, hm.z, equal_nan=True)
    if ext == ".asc":
        assert back.cell_size == hm.cell_size and back.origin == hm.origin
    if ext == ".tif":  # GeoTIFF stores the north-west corner: y0 comes back through y0 + rows*dy - rows*dy
        assert back.cell_size == hm.cell_size
        assert np.allclose(back.origin, hm.origin, rtol=1e-12, atol=1e-9 * scale)


# ==========================================================================================
# describe
# ==========================================================================================
def test_describe_json_lists_top_level_keys(tmp_path):
    p = io.write_json_atomic(tmp_path / "world.json", {"types": ["tree"], "points": {}, "extent": [0, 1]})
    d = io.describe(p)
    assert d["kind"] == "json" and d["keys"] == ["types", "points", "extent"]


def test_describe_other_arrays_lists_names_shapes_and_dtypes(tmp_path):
    io.save_npz_atomic(tmp_path / "misc.npz", labels=np.zeros(7, np.int16), grid=np.zeros((2, 3)))
    d = io.describe(tmp_path / "misc.npz")
    assert d["kind"] == "arrays" and d["arrays"]["labels"] == {"shape": [7], "dtype": "int16"}
    np.save(tmp_path / "cube.npy", np.zeros((2, 2, 2)))
    assert io.describe(tmp_path / "cube.npy")["kind"] == "arrays"


def test_describe_a_single_mesh_npz(tmp_path, fluid_frame):
    V, F, info = fluid_frame
    io.save_npz_atomic(tmp_path / "one.npz", vertices=V, faces=F)
    d = io.describe(tmp_path / "one.npz")
    assert d["kind"] == "mesh" and d["vertices"] == info["vertices"] and d["components"] == info["components"]


def test_describe_rejects_unknown_and_missing_paths(tmp_path):
    (tmp_path / "notes.docx").write_bytes(b"x")
    expect_error(UnsupportedFormat, "notes.docx", ".obj", ".asc", func=io.describe, path=tmp_path / "notes.docx")
    expect_error(MissingFile, "ghost.obj", func=io.describe, path=tmp_path / "ghost.obj")


def test_format_description_prints_one_aligned_line_per_value_and_indents_nested_dicts():
    text = io.format_description({"kind": "sequence", "frames": 60, "area": 4.942812589, "vertices": {"min": 3, "max": 9}, "closed": True})
    lines = text.splitlines()
    assert lines[0] == "kind     : sequence"
    assert "area     : 4.94281" in lines
    assert "closed   : true" in lines
    assert "vertices:" in lines and "  min : 3" in lines and "  max : 9" in lines


def test_complete_obj_without_final_newline_still_loads(tmp_path):
    p = tmp_path / "tri.obj"
    p.write_bytes(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3")
    m = io.load_mesh(p)
    assert len(m.faces) == 1 and len(m.vertices) == 3
