"""The bad inputs issue 17 lists by name: each one is a one-line BadFile, through the API and the CLI.

Tracebacks: ASC headers with nan/inf/1e400, world JSON with ``"types": 5`` or an id of 1e30, an
object with ``"version": "abc"``, FEATURES.json with ``"features": [{}]``, a bad ``smartshapes``
PNG text chunk. Wrong successes: NaN origins from ASC and TIFF, palettes with negative, NaN or
10^12 intensities, an ``.stf`` with ``fps -24``, an OBJ face ``f 0 1 2``.
"""

from __future__ import annotations

import json
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

from rel import SECRET, assert_clean, bounded_cli, classify

from smartshapes.errors import BadFile


def _expect_badfile(fn, path, *phrases):
    with pytest.raises(BadFile) as e:
        fn(path)
    msg = str(e.value)
    assert "\n" not in msg and str(path) in msg, msg
    for ph in phrases:
        assert ph.lower() in msg.lower(), f"{ph!r} not in {msg!r}"
    return msg


def _info_is_one_line_error(path):
    r = bounded_cli("info", path, timeout=120)
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr and str(Path(path).name) in lines[0], r.stderr
    return lines[0]


# ------------------------------------------------------------------------------------------
# ESRI ASCII
# ------------------------------------------------------------------------------------------

_ASC = "ncols {nc}\nnrows {nr}\nxllcorner {x}\nyllcorner {y}\ncellsize {cs}\nNODATA_value -9999\n1 2\n3 4\n"


@pytest.mark.parametrize(
    "field, value",
    [
        ("nc", "nan"),
        ("nc", "inf"),
        ("nc", "1e400"),
        ("nc", "-inf"),
        ("nr", "nan"),
        ("nr", "1e400"),
        ("nc", "1e30"),
        ("nc", "0"),
        ("x", "nan"),
        ("y", "nan"),
        ("x", "inf"),
        ("x", "1e400"),
        ("cs", "nan"),
        ("cs", "1e-400"),
        ("cs", "inf"),
        ("cs", "-1"),
        ("x", SECRET),
        ("nc", SECRET),
    ],
)
def test_asc_headers_with_non_numbers_are_refused(tmp_path, field, value):
    from smartshapes.core.io import load_heightmap

    vals = {"nc": "2", "nr": "2", "x": "0", "y": "0", "cs": "1"}
    vals[field] = value
    p = tmp_path / "bad.asc"
    p.write_text(_ASC.format(**vals))
    msg = _expect_badfile(load_heightmap, p)
    assert SECRET not in msg


def test_asc_through_the_cli(tmp_path):
    p = tmp_path / "nan_origin.asc"
    p.write_text(_ASC.format(nc=2, nr=2, x="nan", y=0, cs=1))
    assert "xllcorner" in _info_is_one_line_error(p)


def test_tiff_with_a_nan_origin_is_refused(tmp_path):
    import tifffile

    from smartshapes.core.io import load_heightmap

    z = np.arange(16, dtype=np.float32).reshape(4, 4)
    for tie, scale in [
        ((0, 0, 0, float("nan"), 100.0, 0), (1.0, 1.0, 0.0)),
        ((0, 0, 0, 5.0, float("inf"), 0), (1.0, 1.0, 0.0)),
        ((0, 0, 0, 5.0, 5.0, 0), (float("nan"), 1.0, 0.0)),
        ((0, 0, 0, 1e300, 5.0, 0), (1.0, 1.0, 0.0)),
    ]:
        p = tmp_path / "nan.tif"
        tifffile.imwrite(p, z, extratags=[(33550, "d", 3, scale, True), (33922, "d", 6, tie, True)])
        _expect_badfile(load_heightmap, p)


# ------------------------------------------------------------------------------------------
# JSON formats
# ------------------------------------------------------------------------------------------


def _mutated(samples, key, tmp_path, change):
    d = json.loads(Path(samples[key]).read_text())
    change(d)
    p = tmp_path / Path(samples[key]).name
    p.write_text(json.dumps(d))
    return p


def test_world_with_types_5_or_an_id_of_1e30_is_refused(samples, tmp_path):
    from smartshapes.worldbrush.io import load_world

    for change, phrase in [
        (lambda d: d.__setitem__("types", 5), "$.types"),
        (lambda d: d["elements"][0].__setitem__("id", 1e30), "$.elements[0].id"),
        (lambda d: d["elements"][1].__setitem__("id", 2.5), "$.elements[1].id"),
        (lambda d: d["elements"][2].__setitem__("x", SECRET), "$.elements[2].x"),
        (lambda d: d.__setitem__("extent", [0, float("nan"), 0, 1]), "no NaN"),
        (lambda d: d.__setitem__("elements", [{}]), "missing 'x'"),
    ]:
        p = _mutated(samples, "world", tmp_path, change)
        msg = _expect_badfile(load_world, p, phrase)
        assert SECRET not in msg
    _info_is_one_line_error(p)


def test_object_with_version_abc_is_refused(samples, tmp_path):
    from smartshapes.grammars import load_object

    for change, phrase in [
        (lambda d: d.__setitem__("version", "abc"), "$.version"),
        (lambda d: d.__setitem__("version", 1e300), "$.version"),
        (lambda d: d["root"].__setitem__("children", 5), "$.root.children"),
        (lambda d: d["root"]["params"].__setitem__("bad", {"__ndarray__": [1], "dtype": "O"}), "dtype"),
        (lambda d: d["root"]["params"].__setitem__("bad", {"__ndarray__": [1], "dtype": "<U1000000000", "shape": [1]}), "dtype"),
        (lambda d: d["root"].__setitem__("id", "e" + "9" * 5000), "$.root.id"),
    ]:
        p = _mutated(samples, "object", tmp_path, change)
        _expect_badfile(load_object, p, phrase)
    _info_is_one_line_error(p)


def test_features_with_an_empty_feature_is_refused(samples, tmp_path):
    from smartshapes.fluids.extraction import load_features

    for change, phrase in [
        (lambda d: d.__setitem__("features", [{}]), "$.features[0]"),
        (lambda d: d["features"][0].__setitem__("last_frame", -1), "last_frame"),
        (lambda d: d["detection"].__setitem__("beta", 10**9), "$.detection.beta"),
        (lambda d: d["aggregation"].__setitem__("weights", [1, SECRET, 2]), "weights"),
    ]:
        p = _mutated(samples, "features", tmp_path, change)
        msg = _expect_badfile(lambda q: load_features(q, workers=1), p, phrase)
        assert SECRET not in msg
        _info_is_one_line_error(p)


@pytest.mark.parametrize("intensity", [-1.0, float("nan"), 1e12, 0.0, SECRET])
def test_palettes_with_negative_nan_or_huge_intensities_are_refused(samples, tmp_path, intensity):
    from smartshapes.worldbrush.io import load_palette

    d = json.loads(Path(samples["palette"]).read_text())
    d["colors"][0]["intensity"]["house"] = intensity
    p = tmp_path / "palette.json"
    p.write_text(json.dumps(d))  # json.dumps writes NaN as the (invalid) literal NaN
    msg = _expect_badfile(load_palette, p)
    assert SECRET not in msg


def test_a_palette_whose_density_over_its_area_is_absurd_is_refused(samples, tmp_path):
    from smartshapes.worldbrush.io import load_palette

    d = json.loads(Path(samples["palette"]).read_text())
    d["colors"][0]["intensity"]["house"] = 1e6  # in range, but 1e6 per unit^2 over the colour's zone
    p = tmp_path / "palette.json"
    p.write_text(json.dumps(d))
    _expect_badfile(load_palette, p, "count")


# ------------------------------------------------------------------------------------------
# PNG text chunk
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "chunk",
    [
        "not json " + SECRET,
        "[" * 100_000,
        '{"z_min": NaN, "z_max": 1, "code_min": 0, "code_max": 65535}',
        '{"z_min": 0, "z_max": 1e400, "code_min": 0, "code_max": 65535}',
        '{"z_min": 0, "z_max": 1, "code_min": "a", "code_max": 65535}',
        '{"z_min": 5, "z_max": 1, "code_min": 0, "code_max": 65535}',
        '{"z_min": 0, "z_max": 1, "code_min": 10, "code_max": 10}',
        '{"z_min": 0, "z_max": 1, "code_min": 0, "code_max": 65535, "origin": [NaN, 0]}',
        '{"z_min": 0, "z_max": 1, "code_min": 0, "code_max": 65535, "cell_size": [0, 1]}',
        '{"z_min": 0, "z_max": 1}',
        "5",
    ],
)
def test_a_bad_smartshapes_png_chunk_is_a_clean_error(tmp_path, chunk):
    from PIL import Image, PngImagePlugin

    from smartshapes.core.io import load_heightmap

    info = PngImagePlugin.PngInfo()
    info.add_text("smartshapes", chunk)
    p = tmp_path / "h.png"
    Image.fromarray(np.arange(64, dtype=np.uint16).reshape(8, 8) * 100).save(p, pnginfo=info)
    msg = _expect_badfile(load_heightmap, p, "smartshapes")
    assert SECRET not in msg


# ------------------------------------------------------------------------------------------
# .stf and OBJ
# ------------------------------------------------------------------------------------------


def rewrite_stf_header(data: bytes, change) -> bytes:
    """A copy of ``.stf`` bytes whose header JSON went through ``change(dict)`` (checksum updated)."""
    hlen = struct.unpack("<I", data[12:16])[0]
    h = json.loads(data[16 : 16 + hlen])
    change(h)
    hb = json.dumps(h).encode()
    return data[:12] + struct.pack("<I", len(hb)) + hb + struct.pack("<I", zlib.crc32(hb)) + data[16 + hlen + 4 :]


@pytest.mark.parametrize("fps", [-24, float("inf"), 1e9, SECRET])
def test_stf_with_negative_fps_is_refused(samples, tmp_path, fps):
    from smartshapes.fluids.fileformat import load_feature

    p = tmp_path / "bad.stf"
    p.write_bytes(rewrite_stf_header(Path(samples["stf"]).read_bytes(), lambda h: h.__setitem__("fps", fps)))
    msg = _expect_badfile(load_feature, p)
    assert SECRET not in msg
    _info_is_one_line_error(p)


def test_stf_with_a_valid_header_still_loads(samples, tmp_path):
    from smartshapes.fluids.fileformat import load_feature

    p = tmp_path / "same.stf"
    p.write_bytes(rewrite_stf_header(Path(samples["stf"]).read_bytes(), lambda h: None))
    assert len(load_feature(p)) >= 1


@pytest.mark.parametrize(
    "text",
    [
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 3 2 0\n",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/0 2/1 3/1\n",
    ],
)
def test_obj_faces_with_index_0_are_refused(tmp_path, text):
    from smartshapes.core.io import load_mesh

    p = tmp_path / "zero.obj"
    p.write_text(text)
    _expect_badfile(load_mesh, p, "vertex 0")
    _info_is_one_line_error(p)


def test_obj_faces_with_valid_and_negative_indices_still_load(tmp_path):
    from smartshapes.core.io import load_mesh

    p = tmp_path / "ok.obj"
    p.write_text("# 0 in a comment\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 10\nf 1 2 3\nf -1 -2 -3\nf 4 2 1\n")
    assert len(load_mesh(p).faces) == 3


def test_every_case_above_never_quotes_the_secret(samples, tmp_path):
    """A CSV and an ASC made of a password line: the classic 'got admin,hunter2' echo."""
    from smartshapes.core.io import load_heightmap
    from smartshapes.worldbrush.io import load_world

    for name, fn in (("secret.csv", load_world), ("secret.asc", load_heightmap)):
        p = tmp_path / name
        p.write_text(f"admin,{SECRET}\n")
        assert_clean(classify(fn, p), what=name)
        assert classify(fn, p)[0] == "error"
