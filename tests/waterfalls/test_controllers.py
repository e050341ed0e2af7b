"""The controller network U: splines, scene files, validation, junctions, cut / merge, projection."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from waterfalls.waterfall_scenes import net_from, plane_terrain
from smartshapes.errors import BadFile, BadInput
from smartshapes.waterfalls.controllers import Controller, ControllerNetwork, cardinal_spline, load_scene, polygon_contains, save_scene


@settings(max_examples=30, deadline=None)
@given(n=st.integers(2, 8), k=st.integers(1, 12), tension=st.floats(0.0, 0.9), seed=st.integers(0, 999), closed=st.booleans())
def test_cardinal_spline_passes_through_every_control_point(n, k, tension, seed, closed):
    P = np.random.default_rng(seed).normal(size=(max(n, 3) if closed else n, 2))
    pts, span = cardinal_spline(P, k, tension=tension, closed=closed)
    at = np.flatnonzero(np.isclose(span, np.round(span)))
    np.testing.assert_allclose(pts[at], P[np.round(span[at]).astype(int) % P.shape[0]], atol=1e-12)


def test_catmull_rom_reproduces_straight_lines():
    P = np.column_stack([np.linspace(0, 9, 4), np.linspace(1, 4, 4)])
    pts, _ = cardinal_spline(P, 10)
    d = pts - P[0]
    assert np.abs(d[:, 0] * 3 - d[:, 1] * 9).max() < 1e-9  # collinear


def test_scene_json_round_trip_keeps_everything(tmp_path):
    net = net_from({"a": (1, 2, 30.0), "b": (5, 6), "c": (9, 9)}, [("r", "contact", ["a", "b", "c"], {"flow": 2.5, "strength": 0.5})])
    net.points["b"].offset = 0.7
    p = save_scene(net, tmp_path / "s.json")
    back = load_scene(p)
    assert back.to_dict() == net.to_dict()
    assert back.controllers["r"].flow == 2.5 and back.points["b"].offset == 0.7


@pytest.mark.parametrize(
    "content, match",
    [
        ("{not json", "not valid JSON"),
        (json.dumps({"points": {}, "controllers": [{"id": "c", "type": "contact", "points": ["x", "y"]}]}), "unknown point 'x'"),
        (json.dumps({"points": {"a": {"xy": [0, 0]}}, "controllers": [{"id": "p", "type": "pool"}]}), "pool without a contour"),
        (
            json.dumps({"points": {"a": {"xy": [0, 0]}, "b": {"xy": [1, 1]}}, "controllers": [{"id": "p", "type": "pool", "points": ["a", "b"]}]}),
            "at least 3",
        ),
        (
            json.dumps(
                {"points": {"a": {"xy": [0, 0]}, "b": {"xy": [1, 1]}}, "controllers": [{"id": "f", "type": "waterfall", "points": ["a", "b"]}]}
            ),
            r"controllers\[0\]\.type: expected one of 'contact'",
        ),
        (json.dumps({"points": {"a": {"xy": [0, 0], "z": 1, "offset": 2}}, "controllers": []}), "both 'z' and 'offset'"),
        (json.dumps({"points": {"a": {"xy": [0, "x"]}}, "controllers": []}), r"points\[key #0\]\.xy\[1\]: expected a finite number"),
        (json.dumps({"format": "other", "points": {}, "controllers": []}), "not a smartshapes waterfalls scene file"),
        (json.dumps({"points": {}, "controllers": [], "colour": 1}), "unknown key"),
        (
            json.dumps(
                {"points": {"a": {"xy": [0, 0]}, "b": {"xy": [1, 1]}}, "controllers": [{"id": "f", "type": "free_fall", "points": ["a", "b", "a"]}]}
            ),
            "exactly 2",
        ),
        (json.dumps({"params": {"min_slop": 1}, "points": {}, "controllers": []}), "unknown parameter"),
    ],
)
def test_bad_scene_files_name_the_file_and_the_problem(tmp_path, content, match):
    p = tmp_path / "bad.json"
    p.write_text(content)
    before = p.read_bytes()
    with pytest.raises(BadFile, match=match) as e:
        load_scene(p)
    assert str(p) in str(e.value)
    assert p.read_bytes() == before


def test_controllers_off_the_terrain_or_over_nodata_are_refused():
    T = plane_terrain((32, 32))
    off = net_from({"a": (5, 5), "b": (50, 5)}, [("c", "contact", ["a", "b"])])
    with pytest.raises(BadInput, match="off the terrain"):
        off.validate_on(T)
    T.hm.z[10:14, :] = np.nan
    T._grad = None
    over = net_from({"a": (5, 25), "b": (5, 2)}, [("c", "contact", ["a", "b"])])
    with pytest.raises(BadInput, match="nodata"):
        over.validate_on(T)
    with pytest.raises(BadInput, match="no controller"):
        ControllerNetwork().validate_on(T)


def test_interior_junction_points_are_cut_into_extremity_junctions():
    net = net_from({k: (i, 0) for i, k in enumerate("abcde")}, [("main", "contact", ["a", "b", "c", "d"]), ("trib", "contact", ["e", "c"])])
    norm, notes = net.normalized()
    assert list(norm.controllers["main"].points) == ["a", "b", "c"]
    assert list(norm.controllers["main.2"].points) == ["c", "d"]
    assert notes and "cut" in notes[0]


def test_cut_and_merge_are_inverse():
    net = net_from({k: (i, 0) for i, k in enumerate("abcd")}, [("r", "contact", ["a", "b", "c", "d"])])
    a, b = net.cut("r", "c")
    assert net.controllers[a].points == ("a", "b", "c") and net.controllers[b].points == ("c", "d")
    net.merge(a, b)
    assert net.controllers["r"].points == ("a", "b", "c", "d") and len(net.controllers) == 1
    with pytest.raises(BadInput, match="interior"):
        net.cut("r", "a")


def test_project_to_terrain_sets_points_on_it_and_pool_levels_to_the_contour_mean():
    T = plane_terrain((40, 40), slope=(0.05, 0.2))
    pts = {"a": (5, 30, 999.0), "b": (20, 20, 999.0)}
    for k in range(5):
        pts[f"q{k}"] = (25 + 4 * np.cos(k), 10 + 4 * np.sin(k), 500.0)
    net = net_from(pts, [("c", "contact", ["a", "b"]), ("p", "pool", [f"q{k}" for k in range(5)])])
    net.points["b"].z = None
    net.points["b"].offset = 1.5
    proj = net.project_to_terrain(T)
    xyz = proj.resolve(T)
    assert xyz["a"][2] == pytest.approx(T.height(xyz["a"][None, :2])[0])
    assert xyz["b"][2] == pytest.approx(T.height(xyz["b"][None, :2])[0] + 1.5)
    q = np.array([xyz[f"q{k}"] for k in range(5)])
    assert proj.controllers["p"].level == pytest.approx(q[:, 2].mean())


def test_arc_ends_inside_a_pool_contour_are_attached_to_it():
    pts = {"a": (0, 10), "b": (5, 5), "c": (20, 20)}
    for k in range(6):
        pts[f"q{k}"] = (5 + 3 * np.cos(k), 5 + 3 * np.sin(k))
    net = net_from(pts, [("f", "free_fall", ["a", "b"]), ("out", "contact", ["q2", "c"]), ("p", "pool", [f"q{k}" for k in range(6)])])
    xyz = {k: np.array([*v, 0.0]) for k, v in pts.items()}
    att = net.attachments(xyz)
    assert att == {"b": "p", "q2": "p"}


def test_polygon_contains_with_tolerance():
    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    assert polygon_contains(sq, np.array([[0.5, 0.5], [1.5, 0.5], [1.0 + 1e-9, 0.5]]), tol=1e-6).tolist() == [True, False, True]


def test_controller_checks_reject_degenerate_arcs():
    net = net_from({"a": (0, 0), "b": (1, 1)}, [])
    for c, match in (
        (Controller("x", "contact", ("a",)), "at least 2"),
        (Controller("x", "contact", ("a", "a")), "repeats"),
        (Controller("x", "contact", ("a", "b", "a")), "closed"),
        (Controller("x", "contact", ("a", "b"), flow=-1), "positive"),
    ):
        with pytest.raises(BadInput, match=match):
            net.add_controller(c)
