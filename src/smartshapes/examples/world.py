"""A procedural example world for Worldbrush (thesis 3.3): a village, a forest and rocks along a river.

:func:`village_world` builds a :class:`smartshapes.worldbrush.World` with distributions of
different kinds, so that each descriptor has something to learn:

* **houses**: a regular pattern (sequential inhibition, 9 m apart) in a disc around the village
  centre, each with a 3 m footprint radius and an orientation facing the centre;
* **trees**: a clustered forest (a Thomas process: clumps of ~8 trees, 5 m spread) east of the
  village, plus sparse garden trees kept 5 m away from houses (a cross-type interaction);
* **rocks**: along the river, denser near the water (a graph correlation);
* a **river** polyline meandering west to east (Perlin noise) and a **road** from the village to
  the south edge; an **elevation** map (fBm) sloping down towards the river.

Types are ordered low to high as in 3.3.1.1: house, tree, rock. Deterministic in ``seed``.
"""

from __future__ import annotations

import math

import numpy as np

from smartshapes.core.heightmap import Heightmap
from smartshapes.errors import BadInput
from smartshapes.core.noise import fbm2, perlin1

__all__ = ["village_world", "river_polyline", "WORLD_TYPES"]

WORLD_TYPES = ["house", "tree", "rock"]


def river_polyline(extent, seed: int, *, amplitude: float = 0.15, step: float = 4.0) -> np.ndarray:
    """(m, 2) vertices of a river crossing ``extent`` west to east, meandering by Perlin noise."""
    x0, x1, y0, y1 = extent
    xs = np.arange(x0, x1 + step, step)
    xs[-1] = x1
    h = y1 - y0
    ys = y0 + 0.45 * h + amplitude * h * np.asarray(perlin1(xs / (0.35 * (x1 - x0)) + 0.37, seed=seed))
    return np.column_stack([xs, np.clip(ys, y0 + 0.1 * h, y1 - 0.1 * h)])


def _inhibition(rng, centre, radius, n, gap, tries=3000):
    """Sequential inhibition: up to n points in a disc, each at least ``gap`` from the previous ones."""
    a = rng.random(tries) * 2 * math.pi
    r = radius * np.sqrt(rng.random(tries))
    cand = np.column_stack([centre[0] + r * np.cos(a), centre[1] + r * np.sin(a)])
    pts = np.empty((n, 2))
    k = 0
    g2 = gap * gap
    for q in cand:
        if k >= n:
            break
        if k == 0 or np.min(((pts[:k] - q) ** 2).sum(axis=1)) >= g2:
            pts[k] = q
            k += 1
    return pts[:k].copy()


def village_world(seed: int = 0, *, size: tuple[float, float] = (240.0, 160.0)):
    """The example world (extent ``[0, size[0]] x [0, size[1]]`` metres); see the module docstring.

    Returns
    -------
    World
        Types ``house, tree, rock``; graphs ``river`` and ``road``; map ``elevation``.
    """
    from smartshapes.worldbrush.descriptors import segment_distances
    from smartshapes.worldbrush.world import Graph, World

    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise BadInput(f"seed must be a non-negative integer, got {seed!r}")
    W, H = float(size[0]), float(size[1])
    if not (W > 40 and H > 40):
        raise BadInput(f"the example world needs at least 40 x 40 m, got {size}")
    rng = np.random.default_rng(seed)
    extent = (0.0, W, 0.0, H)
    river = river_polyline(extent, seed)
    segs = Graph("river", river).segments()
    centre = np.array([0.25 * W, 0.78 * H])
    road = np.array([centre, [centre[0] + 0.05 * W, 0.5 * H], [centre[0] + 0.02 * W, 0.0]])
    # houses: regular, around the centre
    houses = _inhibition(rng, centre, 0.17 * min(W, H) + 8, 40, 9.0)
    houses = houses[(segment_distances(houses, segs) > 8) & (houses[:, 1] < H - 3) & (houses[:, 0] > 3)]
    h_angle = np.arctan2(centre[1] - houses[:, 1], centre[0] - houses[:, 0])
    # forest: clumps east of the village
    n_par = int(0.006 * W * H / 8)
    par = np.column_stack([0.45 * W + rng.random(n_par) * 0.55 * W, rng.random(n_par) * H])
    kids = np.repeat(par, rng.poisson(8, n_par) + 1, axis=0)
    forest = kids + rng.normal(0, 5.0, kids.shape)
    garden = _inhibition(rng, centre, 0.17 * min(W, H) + 10, 25, 4.0)
    trees = np.vstack([forest, garden])
    ok = (trees[:, 0] > 0) & (trees[:, 0] < W) & (trees[:, 1] > 0) & (trees[:, 1] < H)
    ok &= segment_distances(trees, segs) > 5
    if len(houses):
        ok &= np.min(np.linalg.norm(trees[:, None, :] - houses[None, :, :], axis=2), axis=1) > 5
    trees = trees[ok]
    t_radius = 1.5 + 1.5 * rng.random(len(trees))
    # rocks: near the river
    cand = rng.random((4000, 2)) * [W, H]
    d = segment_distances(cand, segs)
    keep = (rng.random(len(cand)) < np.exp(-d / 5.0)) & (d > 1.0)
    rocks = cand[keep][:110]
    xy = np.vstack([houses, trees, rocks])
    kind = np.r_[np.zeros(len(houses), int), np.ones(len(trees), int), np.full(len(rocks), 2)]
    angle = np.r_[h_angle, np.full(len(trees) + len(rocks), np.nan)]
    radius = np.r_[np.full(len(houses), 3.0), t_radius, np.full(len(rocks), np.nan)]
    # elevation: fBm plus a valley along the river
    rows, cols = 40, 60
    X, Y = np.meshgrid((np.arange(cols) + 0.5) * W / cols, H - (np.arange(rows) + 0.5) * H / rows)
    dist = segment_distances(np.column_stack([X.ravel(), Y.ravel()]), segs).reshape(rows, cols)
    z = 30.0 * np.asarray(fbm2(X / 90.0, Y / 90.0, octaves=4, seed=seed)) + 0.15 * dist
    elev = Heightmap(z, (W / cols, H / rows), (0.0, 0.0), source=f"village_world(seed={seed}) elevation")
    return World(
        extent, list(WORLD_TYPES), xy, kind, angle=angle, radius=radius, graphs=[Graph("river", river), Graph("road", road)], maps={"elevation": elev}
    )
