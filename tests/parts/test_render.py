"""PNG pictures of assemblies: not blank, highlights and frames change them."""

from __future__ import annotations

import io

import numpy as np
from PIL import Image

from smartshapes.examples.assemblies import castle
from smartshapes.parts.render import BACKGROUND, render_assembly, render_gallery


def _img(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.float64)


def test_pictures_show_the_assembly_and_highlights_change_them():
    a = castle(0)
    plain = _img(render_assembly(a, size=200))
    assert plain.shape == (200, 200, 3)
    covered = np.abs(plain - np.array(BACKGROUND)).sum(axis=2) > 10
    assert 0.1 < covered.mean() < 0.95
    towers = [i for i, t in zip(a.graph.ids, a.graph.types) if t == "Tower"]
    lit = _img(render_assembly(a, size=200, highlight=towers, frames=[np.eye(4)]))
    assert np.abs(lit - plain).mean() > 1.0
    grid = _img(render_gallery([(a, "one"), (a, "two"), (a, "three")], columns=2, cell=120))
    assert grid.shape[1] == 240 and grid.shape[0] > 240
