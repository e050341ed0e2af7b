"""A procedural outdoor scene for the scene grammar (thesis 3.4.4.6, Fig. 3.41).

``Element("scene")`` with three children: a forest (:func:`smartshapes.examples.forest.forest`),
a village (:func:`smartshapes.examples.house.village`) standing in a clearing of the forest, and
a flock (:func:`smartshapes.examples.flock.flock`) flying above both. Trees are removed from the
village's clearing (footprints grown by the scene's ``margin``), so the scene starts coherent.
"""

from __future__ import annotations

import numbers

import numpy as np

from smartshapes.core.element import Element
from smartshapes.errors import BadInput

__all__ = ["scene"]


def scene(*, seed: int = 0, trees: int = 800, houses: int = 6, birds: int = 200, margin: float = 1.5, id_prefix: str = "scene") -> Element:
    """A forest with a village in its clearing and a flock above (deterministic in ``seed``).

    >>> s = scene(seed=1, trees=150, houses=4, birds=30)
    >>> [c.type for c in s.children]
    ['forest', 'village', 'flock']
    """
    from smartshapes.examples.flock import flock
    from smartshapes.examples.forest import forest
    from smartshapes.examples.house import village
    from smartshapes.grammars.library.distribution import learn_spacing, obstacle_distance
    from smartshapes.grammars.library.houses import footprints
    from smartshapes.grammars.library.scene import grow_rectangles

    for name, v, lo in (("trees", trees, 10), ("houses", houses, 3), ("birds", birds, 2)):
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < lo:
            raise BadInput(f"scene {name} must be an integer >= {lo}, got {v!r}")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise BadInput(f"seed must be an integer >= 0, got {seed!r}")
    f = forest(trees, seed=seed, id_prefix=f"{id_prefix}.forest")
    side = float(np.ptp(np.asarray(f.params["boundary"])[:, 0]))
    # the village stands in a clearing in the east of the forest
    v = village(houses, seed=seed + 1, spacing=13.0, center=(0.22 * side, 0.0), id_prefix=f"{id_prefix}.village")
    obstacles = grow_rectangles(footprints(v), margin)
    origins = np.array([t.params["origin"][:2] for t in f.children])
    clear = obstacle_distance(origins, obstacles, within=0.0) >= 0
    keep = [t for t, ok in zip(f.children, clear) if ok]
    for t in list(f.children):
        t.detach()
    for t in keep:
        f.add_child(t)
    f.params["obstacles"] = obstacles
    P = np.array([t.params["origin"][:2] for t in keep])
    f.params["d_detail"], f.params["r_max"] = learn_spacing(P, np.asarray(f.params["boundary"]), obstacles)
    top = max(float(t.params["height"]) for t in keep) if keep else 5.0
    fl = flock(birds, seed=seed + 2, altitude=top + 18.0, id_prefix=f"{id_prefix}.flock")
    return Element("scene", {"margin": float(margin)}, [f, v, fl], id=id_prefix)
