"""Home page: what the editor is, and the example tree standing on the example terrain."""

from __future__ import annotations

import numpy as np

from smartshapes.editor.pages import Page, register_page

__all__ = ["HomePage", "TREE_SCALE"]

#: the example tree is a few metres tall and the terrain over a kilometre wide: the overview
#: draws the tree this many times larger so both are visible
TREE_SCALE = 20.0

_INTRO = """\
Every tool here edits a **complex object** (thesis 3.1): typed elements whose coherency the tool
keeps while you edit. Choose a tool above.

- **Tree (complex object)**: click a branch to inspect it, regenerate from a seed, undo.
- **Terrain**: open a heightmap (.npy, .png, .tif, .asc) and look at it in 3D.

The example tree (drawn x20) stands on the example terrain below.
"""


class HomePage(Page):
    """Landing page; has no document (Undo and Save say so)."""

    name = "home"
    title = "Home"

    def build(self) -> None:
        from smartshapes.editor.pages.terrain import terrain_display_mesh
        from smartshapes.examples.terrain import fbm_terrain
        from smartshapes.objects.tree import lsystem_tree, tree_mesh

        self.ui.markdown(_INTRO)
        hm = fbm_terrain(seed=0)
        V, F, colors = terrain_display_mesh(hm, max_side=65)
        self.ui.add_mesh(f"{self.root}/terrain", V, F, vertex_colors=colors)
        xmin, xmax, ymin, ymax = hm.extent
        centre = np.array([(xmin + xmax) / 2, (ymin + ymax) / 2])
        ground = float(hm.sample(centre[:1], centre[1:])[0])
        tree = tree_mesh(lsystem_tree(seed=0))
        foot = np.array([centre[0], centre[1], ground])
        self.ui.add_mesh(f"{self.root}/tree", tree.vertices * TREE_SCALE + foot, tree.faces, color=(120, 86, 56))
        width = max(xmax - xmin, ymax - ymin)
        self._camera = (
            tuple((foot + np.array([0.0, -0.9 * width, 0.55 * width])).tolist()),
            tuple((foot + np.array([0.0, 0.0, 60.0])).tolist()),
        )

    def camera(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        return self._camera  # type: ignore[return-value]


register_page("home", HomePage.title, HomePage, order=0)
