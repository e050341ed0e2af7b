"""The painting tools: paste, brush, gradient, stretch and move (thesis 3.3.2.3, Fig. 3.18)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from smartshapes.errors import BadInput
from smartshapes.worldbrush import World, brush, gradient, move, paste, polygon_zone, rect_zone, stretch
from smartshapes.worldbrush.tools import find_seam, stroke_dabs


@pytest.fixture(scope="module")
def cells(exemplar_color):
    return exemplar_color("cells")


def min_gap(P):
    d, _ = cKDTree(P).query(P, 2)
    return d[:, 1].min()


def test_paste_fills_a_polygon_at_the_color_density_and_leaves_the_rest(cells):
    rng = np.random.default_rng(0)
    base = World((0, 3, 0, 3), ["point", "rock"], [[2.5, 2.5], [0.2, 0.2]], [1, 0])
    tri = polygon_zone([[0, 0], [2, 0], [0, 2]])
    out, rep = paste(base, cells, tri, rng=rng)
    new = out.xy[out.kind == out.type_index("point")]
    assert len(new) == pytest.approx(42 * 2, abs=1) and tri.contains(new).all()
    assert out.count("rock") == 1 and [0.2, 0.2] not in new.tolist()  # the old point was replaced
    assert base.count("point") == 1  # the input world is unchanged


def test_paste_with_an_influence_margin_has_no_seam(cells):
    core = 0.077  # cells' hard core (the first non-empty bin of its PCF)

    def crossing(world):
        P = world.xy
        pr = cKDTree(P).query_pairs(core, output_type="ndarray")
        return int(np.sum((P[pr[:, 0], 0] < 1.5) != (P[pr[:, 1], 0] < 1.5)))

    left, _ = paste(World((0, 3, 0, 4), ["point"]), cells, rect_zone(0, 0, 1.5, 4), rng=np.random.default_rng(1))
    joined = [paste(left, cells, rect_zone(1.5, 0, 3, 4), influence=0.3, rng=np.random.default_rng(s))[0] for s in range(3)]
    seams = [paste(left, cells, rect_zone(1.5, 0, 3, 4), rng=np.random.default_rng(s))[0] for s in range(3)]
    assert all(min_gap(j.xy) >= core for j in joined)
    assert sum(map(crossing, seams)) >= 2  # without influence the two sides ignore each other


def test_a_brush_stroke_paints_inside_the_dabs_and_nowhere_else(cells):
    rng = np.random.default_rng(2)
    stroke = np.array([[0.5, 0.5], [2.5, 1.5]])
    out, rep = brush(World((0, 3, 0, 2), ["point"]), cells, stroke, 0.3, rng=rng)
    centres = stroke_dabs(stroke, 0.3)
    assert len(rep["dabs"]) == len(centres) >= 7
    d = np.min(np.linalg.norm(out.xy[:, None, :] - centres[None, :, :], axis=2), axis=1)
    assert len(out) > 0 and d.max() <= 0.3 + 1e-9
    area = rep["zone"].area
    assert len(out) == pytest.approx(42 * area, rel=0.1)
    assert min_gap(out.xy) >= 0.077  # each dab sees the previous ones: no seams between dabs


def test_gradient_interpolates_the_density_slice_by_slice(exemplar_color):
    a, b = exemplar_color("cells"), exemplar_color("redwood")
    out, rep = gradient(World((0, 4, 0, 2), ["point"]), a, b, rect_zone(0, 0, 4, 2), 4, rng=np.random.default_rng(3))
    counts = [s["counts"]["point"] for s in rep["slices"]]
    expected = [2 * (42 + (i + 0.5) / 4 * 20) for i in range(4)]
    assert np.allclose(counts, expected, atol=1.5) and counts == sorted(counts)
    assert rep["axis"] == "x" and [s["t"] for s in rep["slices"]] == [0.125, 0.375, 0.625, 0.875]


def test_seam_carving_finds_the_cheapest_connected_path():
    E = np.ones((5, 6))
    E[:, 3] = 0.0
    E[2, 3], E[2, 4] = 5.0, 0.0
    assert find_seam(E).tolist() == [3, 3, 4, 3, 3]


def test_stretch_opens_a_gap_along_a_cut_and_fills_it_with_the_selection_color(cells):
    rng = np.random.default_rng(4)
    base, _ = paste(World((0, 2, 0, 2), ["point"]), cells, rect_zone(0, 0, 2, 2), rng=rng)
    out, rep = stretch(base, rect_zone(0, 0, 2, 2), "x", 0.5, rng=rng)
    assert out.extent == (0, 2.5, 0, 2)
    seam = np.array(rep["seam"])
    assert 0.25 <= seam[:, 0].min() and seam[:, 0].max() <= 1.75  # the cut stays inside the selection
    kept = np.isin(out.ids, base.ids)
    assert kept.sum() == len(base)  # every old element keeps its identity
    shift = out.xy[kept][np.argsort(out.ids[kept])] - base.xy[np.argsort(base.ids)]
    assert set(np.round(shift[:, 0], 12)) <= {0.0, 0.5} and np.all(shift[:, 1] == 0)
    assert np.isclose(shift[:, 0], 0.5).sum() == rep["moved"] > 0
    assert rep["added"] == pytest.approx(42 * rep["gap_area"], abs=1.5)
    assert min_gap(out.xy) >= 0.077 * 0.9


def test_stretch_along_y_grows_the_extent_upwards(cells):
    rng = np.random.default_rng(5)
    base, _ = paste(World((0, 1, 0, 1), ["point"]), cells, rect_zone(0, 0, 1, 1), rng=rng)
    out, rep = stretch(base, rect_zone(0, 0, 1, 1), "y", 0.25, rng=rng, color=cells)
    assert out.extent == (0, 1, 0, 1.25) and out.xy[:, 1].max() < 1.25


def test_move_keeps_identities_and_the_selection_color_at_its_new_place(cells):
    rng = np.random.default_rng(6)
    base, _ = paste(World((0, 3, 0, 1), ["point"]), cells, rect_zone(0, 0, 1, 1), rng=rng)
    out, rep = move(base, rect_zone(0, 0, 1, 1), (2.0, 0.0), rng=rng, color=cells)
    assert rep["selected"] == len(base) == rep["kept_identity"] + rep["discarded"]
    assert rep["kept_identity"] >= 0.9 * len(base)
    assert set(out.ids) <= set(base.ids) and (out.xy[:, 0] >= 2).all()
    moved = dict(zip(out.ids, out.xy))
    orig = dict(zip(base.ids, base.xy))
    disp = np.array([moved[i] - orig[i] for i in moved])
    assert np.abs(disp[:, 0] - 2.0).mean() < 0.05  # displacement, not resynthesis
    assert min_gap(out.xy) >= 0.077


def test_move_onto_occupied_ground_replaces_the_same_types_there(cells):
    rng = np.random.default_rng(7)
    base, _ = paste(World((0, 2, 0, 1), ["point"]), cells, rect_zone(0, 0, 2, 1), rng=rng)
    out, rep = move(base, rect_zone(0, 0, 1, 1), (1.0, 0.0), rng=rng, color=cells)
    assert rep["kept_identity"] > 0 and len(out) == rep["kept_identity"]  # the source is left empty


def test_tools_refuse_zones_outside_the_world_and_empty_selections(cells):
    w = World((0, 1, 0, 1), ["point"])
    rng = np.random.default_rng(0)
    with pytest.raises(BadInput, match="outside the world extent"):
        paste(w, cells, rect_zone(2, 2, 3, 3), rng=rng)
    with pytest.raises(BadInput, match="holds no elements"):
        move(w, rect_zone(0, 0, 0.5, 0.5), (0.1, 0), rng=rng)
    with pytest.raises(BadInput, match="never touches"):
        brush(w, cells, [[5, 5], [6, 6]], 0.2, rng=rng)
    with pytest.raises(BadInput, match="slices"):
        gradient(w, cells, cells, rect_zone(0, 0, 1, 1), 0, rng=rng)
    with pytest.raises(BadInput, match="positive"):
        stretch(w, rect_zone(0, 0, 1, 1), "x", -1, rng=rng)
