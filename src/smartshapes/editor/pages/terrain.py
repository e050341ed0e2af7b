"""Terrain page: a heightmap shown as a mesh coloured by height, opened from .npy/.png/.tif/.asc.

Starts on the example terrain (:func:`smartshapes.examples.terrain.fbm_terrain`, seed 0). Files
load through :func:`smartshapes.core.io.load_heightmap` and save through
:func:`~smartshapes.core.io.save_heightmap` (format from the extension, atomic). A bad file
shows its error in the status line and the current terrain stays. Grids larger than
:data:`MAX_SIDE` x :data:`MAX_SIDE` samples are drawn with a stride (the document keeps every
cell), so the browser's software renderer stays responsive.

Lat/long grids (degree cells, metre heights: SRTM, ASTER) are **drawn in metres**, converted by
:func:`smartshapes.waterfalls.metric_terrain` -- the same function the Waterfalls page and
``smartshapes waterfalls`` use -- so the view has the right proportions (no needle). The
document keeps the grid as loaded, so Save writes it back with its own georeference.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np

from smartshapes.core.heightmap import Heightmap
from smartshapes.editor.adapter import escape_markdown
from smartshapes.editor.document import ChangeEvent, Document
from smartshapes.editor.pages import Page, register_page, temporary_download

__all__ = ["TerrainPage", "MAX_SIDE", "display_stride", "terrain_display_mesh", "metric_view"]

#: most samples per side drawn in the 3D view
MAX_SIDE = 129


def display_stride(shape: tuple[int, int], max_side: int = MAX_SIDE) -> int:
    """Smallest grid stride that draws at most ``max_side`` samples along each side."""
    return max(1, math.ceil((max(shape) - 1) / (max_side - 1)))


def metric_view(hm: Heightmap) -> tuple[Heightmap, str]:
    """The heightmap the editor draws: ``hm`` itself for metric grids; for degree-cell grids its
    metric view (:func:`smartshapes.waterfalls.metric_terrain`), with the conversion note."""
    from smartshapes.waterfalls import metric_terrain

    if not np.isfinite(hm.z).any():
        return hm, ""
    t = metric_terrain(hm)
    return (t.hm, t.note) if t.geographic else (hm, "")


def terrain_display_mesh(hm: Heightmap, *, max_side: int = MAX_SIDE) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Decimated mesh of a heightmap with per-vertex colours by height (hillshaded).

    Returns vertices (V, 3) in world units (z up), faces (F, 3) and colours (V, 3) uint8, with
    ``V <= max_side**2``. NaN cells are left out of the faces. The grid is drawn as it is: pass
    :func:`metric_view` of a degree-cell grid (a metric grid made from one still says
    ``crs_kind: geographic`` in its meta, so it must not be converted twice).
    """
    from smartshapes.examples.terrain import terrain_colors

    stride = display_stride(hm.shape, max_side)
    V, F = hm.to_mesh(stride=stride)
    colors = terrain_colors(hm)[::stride, ::stride].reshape(-1, 3)
    return V, F, colors


def _save(hm: Heightmap, path: Path) -> None:
    from smartshapes.core.io import save_heightmap

    save_heightmap(hm, path)


class TerrainPage(Page):
    """Show a heightmap in 3D; open and save it in every heightmap format we read."""

    name = "terrain"
    title = "Terrain"
    file_types = (".npy", ".png", ".tif", ".tiff", ".asc")
    download_name = "terrain.asc"

    def build(self) -> None:
        from smartshapes.examples.terrain import fbm_terrain

        self._bounds: tuple[np.ndarray, np.ndarray] | None = None
        self.document = Document(
            fbm_terrain(seed=0),
            save=_save,
            encode=lambda hm: temporary_download(_save, hm, self.download_name),
            copy=copy.deepcopy,
            name="terrain",
        )
        self.document.on_change(self._changed)
        self.info = self.ui.markdown("")
        self.ui.markdown("Open a heightmap (.npy, .png, .tif, .asc) with **File > Open**: type its path on the server or upload it.")
        self.redraw()

    def redraw(self) -> None:
        """Send the current heightmap's decimated mesh and show its numbers."""
        assert self.document is not None  # by construction: build() makes the document before its first redraw
        with self.document.lock:
            hm = self.document.state
        shown, note = metric_view(hm)
        V, F, colors = terrain_display_mesh(shown)
        stats = hm.stats()
        stride = display_stride(hm.shape)
        finite = np.isfinite(V).all(axis=1)
        self._bounds = (V[finite].min(axis=0), V[finite].max(axis=0))
        self.ui.add_mesh(f"{self.root}/mesh", V, F, vertex_colors=colors)
        rows, cols = stats["shape"]
        drawn = f", drawn every {stride} cells" if stride > 1 else ""
        self.note = note
        self.info.content = (
            f"**{escape_markdown(hm.source)}**  \n{rows} x {cols} cells of {stats['cell_size'][0]:g} x {stats['cell_size'][1]:g}{drawn}; "
            f"height {stats['min']:.1f} to {stats['max']:.1f}"
            + (f"; {stats['nodata_cells']} nodata cells" if stats["nodata_cells"] else "")
            + (f"  \nDrawn in metres: {escape_markdown(note)}" if note else "")
        )

    def camera(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        if self._bounds is None:
            return super().camera()
        lo, hi = self._bounds
        centre = (lo + hi) / 2
        width = float(max(hi[0] - lo[0], hi[1] - lo[1]))
        position = centre + np.array([0.0, -0.8 * width, 0.6 * width + (hi[2] - lo[2])])
        return tuple(position.tolist()), tuple(centre.tolist())  # type: ignore[return-value]

    def load(self, path: Path) -> Heightmap:
        from smartshapes.core.io import load_heightmap

        return load_heightmap(path)

    def _changed(self, event: ChangeEvent) -> None:
        if event.reason != "save":
            self.redraw()


register_page("terrain", TerrainPage.title, TerrainPage, order=20)
