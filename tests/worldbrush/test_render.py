"""Top-down renders: size, background, type colours, highlight."""

from __future__ import annotations

import numpy as np
import pytest

from smartshapes.core.heightmap import Heightmap
from smartshapes.errors import BadInput
from smartshapes.worldbrush import Graph, World, rect_zone
from smartshapes.worldbrush.render import TYPE_COLORS, render_png, render_world


def test_elements_are_drawn_in_their_type_colour_where_they_are():
    w = World((0, 10, 0, 5), ["house", "tree"], [[2, 4], [8, 1]], [0, 1])
    img = render_world(w, width=200, dot=3)
    assert img.shape == (100, 200, 3) and img.dtype == np.uint8
    assert tuple(img[100 - 80, 40]) == TYPE_COLORS[0]  # (2, 4): north is up
    assert tuple(img[100 - 20, 160]) == TYPE_COLORS[1]
    assert tuple(img[50, 100]) == (244, 244, 244)


def test_maps_graphs_and_highlights_change_the_picture(tmp_path):
    hm = Heightmap(np.tile(np.linspace(0, 1, 20), (10, 1)), (0.5, 0.5), (0, 0))
    w = World((0, 10, 0, 5), ["a"], graphs=[Graph("river", [[0, 2.5], [10, 2.5]])], maps={"elevation": hm})
    img = render_world(w, width=100, highlight=rect_zone(1, 1, 4, 4))
    assert img[:, 0].mean() != img[:, -1].mean()  # the map shades west to east
    assert (img[25] == (52, 116, 200)).all(axis=1).sum() > 50  # the river row
    assert ((img == (0, 190, 210)).all(axis=2)).sum() > 20  # the highlighted zone's outline
    p = render_png(w, tmp_path / "w.png", width=100)
    assert p.stat().st_size > 0
    with pytest.raises(BadInput, match="PNG"):
        render_png(w, tmp_path / "w.jpg")
