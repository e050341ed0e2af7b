"""World and palette files: JSON worlds, point CSVs, palettes; atomic saves and clear errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from smartshapes.core.heightmap import Heightmap
from smartshapes.core.io import describe
from smartshapes.errors import BadFile, BadInput, MissingFile, UnsupportedFormat
from smartshapes.worldbrush import Graph, Palette, World, load_palette, load_world, save_palette, save_world
from smartshapes.worldbrush.io import load_segments_csv, world_from_dict
from shared_data import require_shared


def rich_world():
    hm = Heightmap(np.arange(12, dtype=float).reshape(3, 4), (2.5, 2.0), (0.0, 0.0))
    return World(
        (0, 10, 0, 6),
        ["house", "tree"],
        [[1, 1], [2, 2.5]],
        [0, 1],
        angle=[0.3, np.nan],
        radius=[np.nan, 1.5],
        mark=[np.nan, 12.0],
        graphs=[Graph("road", [[0, 0], [5, 5], [10, 5]])],
        maps={"elevation": hm},
    )


def test_a_json_world_round_trips_exactly(tmp_path):
    w = rich_world()
    p = save_world(w, tmp_path / "w.json")
    back = load_world(p)
    assert back.same_as(w)
    obj = json.loads(p.read_text())
    assert obj["format"] == "smartshapes.world" and obj["elements"][0] == {"type": "house", "x": 1.0, "y": 1.0, "angle": 0.3, "id": 0}


def test_the_real_point_csvs_load_with_their_window_types_and_marks():
    cells = load_world(require_shared("points", "cells.csv"))
    assert cells.extent == (0, 1, 0, 1) and cells.types == ["point"] and len(cells) == 42
    red = load_world(require_shared("points", "redwood.csv"))
    assert red.extent == (0, 1, -1, 0)
    ama = load_world(require_shared("points", "amacrine.csv"))
    assert ama.counts() == {"on": 152, "off": 142} and ama.extent[1] == 1060 / 662
    leaf = load_world(require_shared("points", "longleaf.csv"))
    assert np.isfinite(leaf.mark).all() and len(leaf) == 584
    segs = load_segments_csv(require_shared("points", "copper_lines.csv"))
    assert len(segs) == 146 and segs[0].points.shape == (2, 2)


def test_csv_comments_default_type_and_missing_window(tmp_path):
    p = tmp_path / "pts.csv"
    p.write_text("# a comment\n# window: 0,4,0,2  (xmin,xmax,ymin,ymax)\nx,y,mark\n1,1,3.5\n2,1,\n")
    w = load_world(p)
    assert w.extent == (0, 4, 0, 2) and w.types == ["point"] and w.mark[0] == 3.5 and np.isnan(w.mark[1])
    q = tmp_path / "nowin.csv"
    q.write_text("x,y,type\n1,1,a\n3,2,b\n")
    w = load_world(q)
    assert w.extent == (1, 3, 1, 2) and w.types == ["a", "b"]


@pytest.mark.parametrize(
    "text,match",
    [
        ("x,y\n1,abc\n", "line 2: x, y"),
        ("a,b\n1,2\n", "no 'x' and 'y'"),
        ("x,y,type\n1\n", "line 2 has 1 values"),
        ("# window: 0,1,1,0\nx,y\n", "line 1"),
        ("# only comments\n", "no header"),
    ],
)
def test_malformed_csvs_raise_a_file_error_naming_the_line(tmp_path, text, match):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(BadFile, match=match) as e:
        load_world(p)
    assert str(p) in str(e.value)


def test_bad_json_worlds_name_the_element_or_field(tmp_path):
    cases = [
        ({"format": "smartshapes.world", "types": ["a"]}, "missing 'extent'"),
        ({"extent": [0, 1, 0, 1], "types": ["a"], "elements": [{"type": "b", "x": 0, "y": 0}]}, "element 0 has type 'b'"),
        ({"extent": [0, 1, 0, 1], "elements": [{"type": "a", "x": 0}]}, r"elements\[0\]: missing 'y'"),
        ({"extent": [0, 1, 0, 1], "elements": [{"type": "a", "x": "left", "y": 0}]}, r"elements\[0\]\.x: expected a finite number"),
        ({"extent": [0, 1, 0, 1], "graphs": [{"type": "r", "points": [[0, 0]]}]}, r"graphs\[0\]"),
    ]
    for obj, match in cases:
        p = tmp_path / "w.json"
        p.write_text(json.dumps(obj))
        with pytest.raises(BadFile, match=match):
            load_world(p)
    (tmp_path / "t.json").write_text('{"extent": [0, 1,')
    with pytest.raises(BadFile, match="not valid JSON"):
        load_world(tmp_path / "t.json")
    with pytest.raises(MissingFile):
        load_world(tmp_path / "nope.json")
    (tmp_path / "w.txt").write_text("x")
    with pytest.raises(UnsupportedFormat):
        load_world(tmp_path / "w.txt")


def test_a_failed_save_leaves_the_previous_file(tmp_path, monkeypatch):
    p = save_world(rich_world(), tmp_path / "w.json")
    before = p.read_bytes()
    import smartshapes.worldbrush.io as wio

    monkeypatch.setattr(wio, "world_to_dict", lambda w: {"bad": object()})
    with pytest.raises(BadInput):
        save_world(rich_world(), p)
    assert p.read_bytes() == before and list(tmp_path.iterdir()) == [p]


def test_palettes_round_trip_with_their_calibrated_models(tmp_path, exemplar_color):
    pal = Palette([exemplar_color("cells"), exemplar_color("redwood").renamed("red")])
    p = save_palette(pal, tmp_path / "pal.json")
    back = load_palette(p)
    assert back.names() == ["cells", "red"]
    a, b = pal.get("cells"), back.get("cells")
    dump = lambda c: json.dumps(c.to_dict(), default=lambda o: o.tolist() if hasattr(o, "tolist") else o, sort_keys=True)  # noqa: E731
    assert dump(a) == dump(b)
    with pytest.raises(BadInput, match="unknown color 'blue'"):
        back.get("blue")
    (tmp_path / "notpal.json").write_text('{"format": "smartshapes.world"}')
    with pytest.raises(BadFile, match="not a smartshapes palette"):
        load_palette(tmp_path / "notpal.json")


def test_smartshapes_info_describes_worlds_and_palettes(tmp_path, exemplar_color):
    d = describe(save_world(rich_world(), tmp_path / "w.json"))
    assert d["kind"] == "world" and d["types"] == {"house": 1, "tree": 1} and d["graphs"] == {"road": 1} and d["maps"] == {"elevation": [3, 4]}
    d = describe(save_palette(Palette([exemplar_color("cells")]), tmp_path / "p.json"))
    assert d["kind"] == "palette" and d["colors"]["cells"]["calibrated"] is True


def test_maps_can_come_from_a_heightmap_file(tmp_path):
    from smartshapes.core.io import save_heightmap

    save_heightmap(Heightmap(np.ones((4, 4)), (1.0, 1.0), (0, 0)), tmp_path / "dem.npy")
    w = world_from_dict({"extent": [0, 4, 0, 4], "maps": [{"name": "elevation", "file": "dem.npy"}]}, base=tmp_path)
    assert w.maps["elevation"].shape == (4, 4)
