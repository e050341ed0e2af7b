"""Tiled Worldbrush synthesis of a large zone, in-process or on any executor (thesis 3.3.2, Fig. 3.18-3.19).

One Metropolis-Hastings run over a continent-sized zone is one long sequential chain. The zone D
is cut into square tiles of side ``s``, and each tile is painted by a paste of its own
(:func:`~smartshapes.worldbrush.synthesis.synthesize`) whose influence zone holds the elements
already painted around it: the mechanism of the paste's influence margin and of the brush's
previous dabs (Fig. 3.19, 3.21).

A tile (i, j)
-------------
* ``h``, the *halo*: the color's interaction range (the largest radius of its pair tables); an
  element's acceptance ratio depends on the elements within ``h`` only.
* ``m``, the *overlap* (default ``h``): the tile's synthesis zone is the tile grown by ``m`` into
  the tiles not painted yet (minus the tiles already painted, within D); only the new elements
  inside the tile are kept. Without it, a tile painted before its neighbours has a free border
  along which its elements settled with nothing beyond (cells: 23 % fewer elements within 0.1 of a
  border, a seam its neighbours inherit); with it, the kept elements had neighbours on every side.
* the count: a fixed count ``lambda |Z|`` in a zone with a free border packs the inside too densely
  (regular colors) or too sparsely (clustered ones); pilot tiles measure that excess once per paste
  and each tile's count is compensated by its free border length (:func:`edge_excess`).
* the influence zone: the tile grown by ``m + h`` (within D and the paste's influence margin); its
  elements outside the synthesis zone are fixed neighbours.

Checkerboard order
------------------
Tiles are coloured by the parity of their column and row, ``phase = (i mod 2) + 2 (j mod 2)``,
and the four phases run one after the other; the tiles of a phase run at the same time. Two tiles
of one phase are at least one tile apart along x or y, and ``s >= 2 (m + h)``, so their influence
zones are disjoint: concurrently running tiles never share an influence zone, nor does one read
what another writes. The 8 neighbours of a tile all have other phases, so its overlap only covers
tiles painted later. Painted types inside D are removed before phase 0, as ``synthesize`` does.

Determinism
-----------
Each tile draws from its own generator ``default_rng(SeedSequence([root, i, j]))``, with ``root``
drawn once from the caller's generator; the new elements of a phase are appended in tile order,
whatever order the tiles finished in. The result therefore depends on the generator's state only,
not on the number of workers or on scheduling, and the in-process path (``executor=None``) gives
the same world bit for bit as any ``concurrent.futures.Executor`` (a process pool, a Dask cluster
through :func:`smartshapes.distributed.get_executor`; :mod:`smartshapes.core.executor`).

Measured (``bench/distributed_worldbrush.py``, cells color, 10^6 elements, 16 x 16 tiles)
------------------------------------------------------------------------------------------
Kernel-PCF MAE against the exemplar 0.098, as the single-process paste; along tile borders 0.116
against 0.098 along the tiles' mid-lines (cells target 0.25), the hard core kept across borders;
count 0.6 % above ``lambda |D|`` (2.5 % without the edge compensation). A clustered color
(redwood, whose tables are calibrated for a 60-sweep transient, :mod:`~smartshapes.worldbrush.synthesis`)
is less clustered along borders than inside: kernel g at r = 0.02-0.04 about 2.5 against 2.9,
MAE 0.27-0.36 against 0.13-0.18 (redwood target 0.5).
"""

from __future__ import annotations

import math
import time
from concurrent.futures import Executor
from typing import cast

import numpy as np

from smartshapes.errors import BadInput
from smartshapes.worldbrush.color import require_model
from smartshapes.worldbrush.world import World, check_world
from smartshapes.worldbrush.zones import Zone, clip_to_world, rect_zone

__all__ = [
    "TileGrid",
    "tile_grid",
    "interaction_range",
    "tiled_paste",
    "edge_excess",
    "band_pcf",
    "seam_pcfs",
    "parse_tile",
    "PHASES",
    "TILE_ELEMENTS",
]

PHASES = 4
#: default number of elements a tile holds (its side follows from the color's total intensity)
TILE_ELEMENTS = 4000


def interaction_range(model) -> float:
    """Largest radius at which the model's pair tables act (world units): the minimal halo."""
    from smartshapes.worldbrush.synthesis import model_tables

    return max([model_tables(tm, model.types)[3] for tm in model.per_type.values()] + [0.0])


class TileGrid:
    """Square tiles of side ``side`` covering ``extent`` (xmin, xmax, ymin, ymax) from its SW corner.

    Attributes
    ----------
    nx, ny : int, tiles per row and per column
    side, halo, overlap : float, world units (``reach = overlap + halo <= side / 2``)
    """

    def __init__(self, extent, side: float, halo: float, overlap: float = 0.0):
        self.x0, self.x1, self.y0, self.y1 = (float(v) for v in extent)
        self.side = float(side)
        self.halo = float(halo)
        self.overlap = float(overlap)
        self.nx = max(1, int(math.ceil((self.x1 - self.x0) / self.side - 1e-9)))
        self.ny = max(1, int(math.ceil((self.y1 - self.y0) / self.side - 1e-9)))

    @property
    def reach(self) -> float:
        """How far beyond its tile a tile's task reads: overlap + halo."""
        return self.overlap + self.halo

    def __len__(self) -> int:
        return self.nx * self.ny

    def __repr__(self) -> str:
        return f"TileGrid({self.nx}x{self.ny} tiles of side {self.side:.6g}, halo {self.halo:.6g}, overlap {self.overlap:.6g})"

    def rect(self, i: int, j: int) -> tuple[float, float, float, float]:
        """Tile (i, j) as (x0, y0, x1, y1), clipped to the extent on the last row and column."""
        x0 = self.x0 + i * self.side
        y0 = self.y0 + j * self.side
        return (
            x0,
            y0,
            min(x0 + self.side, self.x1) if i == self.nx - 1 else x0 + self.side,
            min(y0 + self.side, self.y1) if j == self.ny - 1 else y0 + self.side,
        )

    @staticmethod
    def phase(i: int, j: int) -> int:
        """Checkerboard colour of tile (i, j): tiles of one phase are >= one tile apart."""
        return (i % 2) + 2 * (j % 2)

    def tiles(self, phase: int) -> list[tuple[int, int]]:
        """Tiles of one phase, in tile-index order (row-major from the SW corner)."""
        return [(i, j) for j in range(self.ny) for i in range(self.nx) if self.phase(i, j) == phase]

    def painted_neighbours(self, i: int, j: int) -> list[tuple[int, int]]:
        """The 8-neighbours of tile (i, j) in the grid painted before it (lower phase)."""
        p = self.phase(i, j)
        return [
            (i + di, j + dj)
            for dj in (-1, 0, 1)
            for di in (-1, 0, 1)
            if (di or dj) and 0 <= i + di < self.nx and 0 <= j + dj < self.ny and self.phase(i + di, j + dj) < p
        ]

    def cells(self, xy: np.ndarray) -> np.ndarray:
        """(n,) int64: the padded cell id of each point (a ring of one cell around the grid for halos)."""
        ci = np.clip(np.floor((xy[:, 0] - self.x0) / self.side), -1, self.nx).astype(np.int64) + 1
        cj = np.clip(np.floor((xy[:, 1] - self.y0) / self.side), -1, self.ny).astype(np.int64) + 1
        return cj * (self.nx + 2) + ci

    def neighbourhood(self, i: int, j: int) -> list[int]:
        """Padded cell ids of tile (i, j) and its 8 neighbours (its reach lies in them since reach <= s / 2)."""
        return [(j + 1 + dj) * (self.nx + 2) + (i + 1 + di) for dj in (-1, 0, 1) for di in (-1, 0, 1)]


#: most tiles one tiled paste may cut a zone into
MAX_TILES = 100_000


def tile_grid(
    zone: Zone, model, *, tile: float | None = None, halo: float | None = None, overlap: float | None = None, tile_elements: int = TILE_ELEMENTS
) -> TileGrid:
    """The tiling of ``zone``'s bounding box for ``model``.

    ``halo`` defaults to the model's interaction range and may not be smaller; ``overlap``
    defaults to the halo; ``tile`` defaults to the side holding ``tile_elements`` elements at the
    model's intensity, and must be at least ``2 (overlap + halo)`` (the condition for the tiles of
    one phase to have disjoint influence zones).
    """
    needed = interaction_range(model)
    h = needed if halo is None else float(halo)
    if not (math.isfinite(h) and h >= 0):
        raise BadInput(f"halo must be a finite width >= 0, got {halo!r}")
    if h < needed * (1 - 1e-9):
        raise BadInput(
            f"halo {h:.6g} is narrower than the color's interaction range {needed:.6g}: tiles would miss neighbours "
            "across their borders (seams); leave the halo out or make it wider"
        )
    m = h if overlap is None else float(overlap)
    if not (math.isfinite(m) and m >= 0):
        raise BadInput(f"overlap must be a finite width >= 0, got {overlap!r}")
    lam = sum(float(tm.intensity) for tm in model.per_type.values())
    if tile is None:
        s = max(math.sqrt(max(int(tile_elements), 1) / max(lam, 1e-300)), 2 * (m + h))
    else:
        s = float(tile)
        if not (math.isfinite(s) and s > 0):
            raise BadInput(f"tile side must be a positive number, got {tile!r}")
        if s < 2 * (m + h) * (1 - 1e-9):
            raise BadInput(
                f"tile side {s:.6g} is less than twice overlap + halo ({m:.6g} + {h:.6g}): tiles of one checkerboard phase "
                f"would share influence zones; use a tile side >= {2 * (m + h):.6g}"
            )
    if not math.isfinite(s) or s <= 0:
        raise BadInput("the color has no pair interaction and no intensity: nothing to tile")
    x0, x1, y0, y1 = zone.extent
    tiles = math.ceil((x1 - x0) / s) * math.ceil((y1 - y0) / s)
    if tiles > MAX_TILES:
        raise BadInput(f"a tile side of {s:.6g} cuts the zone into {tiles} tiles, more than the {MAX_TILES} allowed; use a larger --tile")
    return TileGrid(zone.extent, s, h, m)


# --- the tasks (run on a worker, or here) ----------------------------------------------------------
def _paint_tile(static, model, attributes, tile: Zone, zone: Zone, region: Zone, arrays, seed, sweeps, scale: float = 1.0):
    """Task: synthesise ``model`` in ``zone`` (the tile and its overlap) among the fixed elements ``arrays``.

    ``scale`` multiplies the count of ``zone`` (the edge compensation, :func:`edge_excess`).
    Returns (xy, kind, angle, radius, mark) of the new elements inside ``tile``, and the report.
    """
    from smartshapes.worldbrush.synthesis import synthesize

    extent, types, graphs, maps = static
    xy, kind, angle, radius, mark = arrays
    sub = World(extent, types, xy, kind, angle, radius, mark, np.arange(len(xy), dtype=np.int64), graphs, maps)
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    res, rep = synthesize(sub, model, zone, influence=region, rng=rng, sweeps=sweeps, attributes=attributes, intensity_scale=scale)
    out = cast(World, res)
    ids, angle, radius, mark = (cast(np.ndarray, a) for a in (out.ids, out.angle, out.radius, out.mark))  # World fills them in
    new = np.asarray(ids >= cast(int, sub.next_id))
    new[new] = tile.contains(out.xy[new])  # the overlap's elements were scaffolding
    kept = out.kind[new]
    for t, v in rep["types"].items():
        v["synthesised"] = v["count"]
        v["count"] = int(np.count_nonzero(kept == types.index(t)))
    return (out.xy[new], kept, angle[new], radius[new], mark[new]), rep


def _pilot(model, attributes, side: float, overlap: float, seed, sweeps) -> tuple[int, float]:
    """Task: one free-standing tile (side + 2 overlap, nothing around); (elements kept in the tile, expected)."""
    from smartshapes.worldbrush.synthesis import synthesize

    L = side + 2 * overlap
    res, _ = synthesize(
        World((0.0, L, 0.0, L), list(model.types)),
        model,
        rect_zone(0.0, 0.0, L, L),
        rng=np.random.default_rng(np.random.SeedSequence(seed)),
        sweeps=sweeps,
        attributes=attributes,
    )
    P = cast(World, res).xy
    kept = int(np.count_nonzero((P[:, 0] >= overlap) & (P[:, 0] < overlap + side) & (P[:, 1] >= overlap) & (P[:, 1] < overlap + side)))
    return kept, sum(float(tm.intensity) for tm in model.per_type.values()) * side * side


def edge_excess(results) -> float:
    """``rho``: elements kept in a free-standing tile over the expected ``lambda s^2`` (pilot results pooled).

    With a fixed count ``lambda |Z|`` in a synthesis zone whose border is free (nothing painted
    beyond it), a color whose density dips along a free border (a regular one: cells, rho = 1.048
    for 4000-element tiles) packs the surplus inside, a color whose density rises there (a
    clustered one: redwood, 0.982) leaves the inside sparser. A tile then synthesises
    ``lambda |Z| / (1 + (rho - 1) (P_free / P_pilot) (|Z_pilot| / |Z|))`` elements (the excess is
    proportional to the free border length ``P_free`` over the zone's area; D's own border is not
    counted, as the single-process paste keeps D's count exact), and its kept part has the color's
    density; a tile whose neighbours are all painted (phase 4) keeps ``lambda |Z|``.
    """
    kept = sum(k for k, _ in results)
    expected = sum(e for _, e in results)
    return float(kept / expected) if expected > 0 else 1.0


def _free_length(zone: Zone, painted: Zone | None, D: Zone, side: float) -> float:
    """Length of ``zone``'s border inside D that does not run along already painted tiles.

    The border of D itself is left out: the single-process paste has its own free border there
    too and keeps the count of D exact, which the tiles then do as well.
    """
    eps = 1e-9 * side
    b = zone.geometry.boundary.difference(D.geometry.boundary.buffer(eps, join_style="mitre"))
    if painted is not None and not painted.is_empty:
        b = b.difference(painted.geometry.buffer(eps, join_style="mitre"))
    return float(b.length)


# --- the caller's side ----------------------------------------------------------------------------
def tiled_paste(
    world,
    color,
    zone: Zone,
    *,
    rng: np.random.Generator,
    influence: float = 0.0,
    tile: float | None = None,
    halo: float | None = None,
    overlap: float | None = None,
    tile_elements: int = TILE_ELEMENTS,
    sweeps: int | None = None,
    executor: Executor | None = None,
    show_progress: bool = False,
):
    """Paste ``color`` into ``zone`` tile by tile (module docstring), in-process or on an executor.

    Parameters
    ----------
    world : World
    color : Color (calibrated)
    zone : Zone, the synthesis zone D (clipped to the world's extent)
    rng : numpy.random.Generator
        One value is drawn from it; every tile's generator derives from that value and the tile's
        (column, row), so the result does not depend on ``executor`` or its number of workers.
    influence : float
        Influence margin around D (as :func:`smartshapes.worldbrush.tools.paste`).
    tile, halo, overlap, tile_elements
        Tile side, halo (default: the color's interaction range), overlap (default: the halo), and
        the elements per tile the default side aims at (:func:`tile_grid`).
    sweeps : int, optional
        Proposals per element (default the color's).
    executor : concurrent.futures.Executor, optional
        Run each phase's tiles as tasks on it (a process pool, ``smartshapes.distributed.get_executor()``
        for Dask); None runs them here, one after the other. The world is the same bit for bit.
    show_progress : bool

    Returns
    -------
    world : World
        A new world; the new elements get fresh ids, phase by phase in tile order.
    report : dict
        ``grid`` (nx, ny, side, halo, overlap), per-type counts, per-phase seconds, per-tile counts.
    """
    from smartshapes.core.executor import run_tasks, shared
    from smartshapes.core.progress import progress

    world = check_world(world)
    model = require_model(color)
    t_start = time.perf_counter()
    D = clip_to_world(zone, world, "paste zone")
    grid = tile_grid(D, model, tile=tile, halo=halo, overlap=overlap, tile_elements=tile_elements)
    infl = D.buffer(influence) if influence > 0 else None
    allowed = D if infl is None else D.union(infl)
    root = int(rng.integers(0, 2**63 - 1))
    world = world.with_types(model.types)
    painted = [world.type_index(t) for t in world.types if t in model.types]
    world = world.subset(~(np.isin(world.kind, painted) & D.contains(world.xy)))  # D's painted types are replaced
    static = (world.extent, list(world.types), world.graphs, world.maps)
    report: dict = {"grid": {"nx": grid.nx, "ny": grid.ny, "side": grid.side, "halo": grid.halo, "overlap": grid.overlap}, "phases": [], "tiles": {}}
    counts = {t: 0 for t in model.types}
    m, reach = grid.overlap, grid.reach
    full_len, full_area = 4 * (grid.side + 2 * m), (grid.side + 2 * m) ** 2
    # the world's graphs and maps and the model reach an executor's workers once when it can share them (Dask)
    with shared(executor, static) as shared_static, shared(executor, model) as shared_model:
        bar = iter(progress(range(len(grid)), desc="worldbrush: tiles", total=len(grid), enabled=show_progress, unit="tile"))
        try:
            rho = 1.0
            if m > 0:  # pilots: free-standing tiles measure the color's edge excess (seeds [root, 0, 0, k]: no tile uses 4 numbers)
                n_pilots = int(np.clip(len(grid) // 16, 1, 4))
                pilots = [(shared_model, color.attributes, grid.side, m, [root, 0, 0, k + 1], sweeps) for k in range(n_pilots)]
                got = dict(run_tasks(executor, _pilot, pilots, desc="worldbrush: pilot tiles", show_progress=False))
                rho = edge_excess([got[k] for k in range(n_pilots)])
            report["edge_excess"] = rho
            for phase in range(PHASES):
                tp = time.perf_counter()
                cells = grid.cells(world.xy)
                order = np.argsort(cells, kind="stable")
                starts = np.searchsorted(cells[order], np.arange((grid.nx + 2) * (grid.ny + 2) + 1))
                jobs = []
                for i, j in grid.tiles(phase):
                    x0, y0, x1, y1 = grid.rect(i, j)
                    tz = rect_zone(x0, y0, x1, y1).intersection(D)
                    if tz.is_empty or tz.area <= 1e-12 * grid.side**2:
                        next(bar, None)
                        continue
                    sz = rect_zone(x0 - m, y0 - m, x1 + m, y1 + m).intersection(D) if m > 0 else tz
                    done = grid.painted_neighbours(i, j)
                    union = None
                    if m > 0 and done:
                        union = rect_zone(*grid.rect(*done[0]))
                        for ij in done[1:]:
                            union = union.union(rect_zone(*grid.rect(*ij)))
                        sz = sz.difference(union)
                    scale = 1.0
                    if m > 0 and rho != 1.0:  # edge compensation (edge_excess)
                        excess = (rho - 1.0) * (_free_length(sz, union, D, grid.side) / full_len) * (full_area / max(sz.area, 1e-300))
                        scale = float(np.clip(1.0 / max(1.0 + excess, 1e-6), 0.5, 2.0))
                    region = rect_zone(x0 - reach, y0 - reach, x1 + reach, y1 + reach).intersection(allowed)
                    idx = np.sort(np.concatenate([order[starts[c] : starts[c + 1]] for c in grid.neighbourhood(i, j)]))
                    idx = idx[region.contains(world.xy[idx])]
                    arrays = (world.xy[idx], world.kind[idx], world.angle[idx], world.radius[idx], world.mark[idx])
                    jobs.append(((i, j), (shared_static, shared_model, color.attributes, tz, sz, region, arrays, [root, i, j], sweeps, scale)))
                results: dict = {}
                for k, res in run_tasks(
                    executor, _paint_tile, [a for _, a in jobs], desc=f"worldbrush: phase {phase + 1}/{PHASES}", show_progress=False
                ):
                    results[jobs[k][0]] = res
                    next(bar, None)
                parts = [results[ij] for ij, _ in jobs]  # tile order, whatever the completion order
                if parts:
                    cols = [np.concatenate([p[0][c] for p in parts]) for c in range(5)]
                    world = world.added(cols[0], cols[1], angle=cols[2], radius=cols[3], mark=cols[4])
                for (ij, _), (_, rep) in zip(jobs, parts):
                    report["tiles"][f"{ij[0]},{ij[1]}"] = {t: v["count"] for t, v in rep["types"].items()}
                    for t, v in rep["types"].items():
                        counts[t] += v["count"]
                report["phases"].append({"phase": phase, "tiles": len(jobs), "seconds": time.perf_counter() - tp})
        finally:
            for _ in bar:  # finish (and close) the bar
                pass
    report.update(
        tool="tiled paste",
        color=color.name,
        influence=float(influence),
        zone_area=D.area,
        types={t: {"count": c} for t, c in counts.items()},
        seconds=time.perf_counter() - t_start,
    )
    return world, report


# --- seams: the PCF at tile borders ---------------------------------------------------------------
def band_pcf(points, near, window, r, *, stoyan: float = 0.15) -> tuple[np.ndarray, int]:
    """Kernel PCF around the points of the rectangle ``near``, against every point of ``window``.

    The pairs ``(a, b)``, ``a`` in ``near`` (a thin band along a tile border), ``b != a`` in
    ``window`` (the band widened by ``max(r)`` and a kernel half-width), each weighted by the
    translation correction of the two rectangles ``1 / |N ∩ (W - d)|`` (the area where ``a`` can lie
    with ``a + d`` in ``W``), so that for a stationary pattern of intensity ``lambda`` the estimate
    has the expectation of :func:`~smartshapes.worldbrush.descriptors.pcf_kernel` (same
    Epanechnikov kernel of half-width ``stoyan / sqrt(lambda)``)::

        g(r) = sum k(r - |d|) / |N ∩ (W - d)| / (2 pi r lambda^2)

    A seam (pairs across a border closer or farther than the color allows) shows in it, since most
    pairs of a point near a border at distances beyond the band's half-width cross the border.
    (Counting only the pairs that cross would weight a pair by ``1 / |dx|``: an estimator of
    infinite variance.)

    Parameters
    ----------
    points : (n, 2) float array
    near, window : (x0, y0, x1, y1) rectangles, ``near`` inside ``window``
    r : (m,) radii (world units)

    Returns
    -------
    g : (m,) float array, and the number of pairs within ``max(r)``.
    """
    from scipy.spatial import cKDTree

    P = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    r = np.asarray(r, dtype=np.float64).reshape(-1)

    def inside(rect):
        x0, y0, x1, y1 = rect
        return np.flatnonzero((P[:, 0] >= x0) & (P[:, 0] < x1) & (P[:, 1] >= y0) & (P[:, 1] < y1))

    ia, ib = inside(near), inside(window)
    wx0, wy0, wx1, wy1 = window
    lam = len(ib) / ((wx1 - wx0) * (wy1 - wy0))
    if len(ia) == 0 or len(ib) < 2:
        return np.full(len(r), np.nan), 0
    hh = stoyan / math.sqrt(lam)
    A, B = P[ia], P[ib]
    m = cKDTree(A).sparse_distance_matrix(cKDTree(B), float(r.max()) + hh, output_type="ndarray")
    i, j = m["i"].astype(np.int64), m["j"].astype(np.int64)
    keep = ia[i] != ib[j]
    i, j = i[keep], j[keep]
    dx, dy = B[j, 0] - A[i, 0], B[j, 1] - A[i, 1]
    d = np.hypot(dx, dy)
    nx0, ny0, nx1, ny1 = near
    ox = np.minimum(nx1, wx1 - dx) - np.maximum(nx0, wx0 - dx)  # |N ∩ (W - d)|, rectangles
    oy = np.minimum(ny1, wy1 - dy) - np.maximum(ny0, wy0 - dy)
    ov = np.clip(ox, 0, None) * np.clip(oy, 0, None)
    w = np.where(ov > 0, 1.0 / np.where(ov > 0, ov, 1.0), 0.0)
    order = np.argsort(d)
    d, w = d[order], w[order]
    out = np.empty(len(r))
    for k, rr in enumerate(r):
        lo, hi = np.searchsorted(d, rr - hh, "right"), np.searchsorted(d, rr + hh, "left")
        u = (rr - d[lo:hi]) / hh
        out[k] = np.sum(w[lo:hi] * 0.75 * (1.0 - u * u)) / hh
    with np.errstate(divide="ignore", invalid="ignore"):
        return out / (2.0 * np.pi * r * lam * lam), int(np.sum(d <= r.max()))


def seam_pcfs(points, grid: TileGrid, r, *, extent=None, band: float | None = None) -> dict[str, np.ndarray]:
    """Mean :func:`band_pcf` along the tile borders of ``grid`` and along the tiles' mid-lines.

    The border lines are the interior tile edges (x = x0 + i s, y = y0 + j s); the control lines
    the mid-lines of whole tiles (x = x0 + (i + 1/2) s, ...), where no seam can be. Around each
    line, the points within ``band`` (default half the mean spacing of the pattern) are the
    centres, over ``extent`` (xmin, xmax, ymin, ymax; default the grid's) minus ``max(r)`` and a
    kernel half-width at its ends.

    Returns ``{"r", "border", "inside", "pairs_border", "pairs_inside"}``.
    """
    P = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    r = np.asarray(r, dtype=np.float64).reshape(-1)
    x0, x1, y0, y1 = (grid.x0, grid.x1, grid.y0, grid.y1) if extent is None else extent
    lam = len(P) / max((x1 - x0) * (y1 - y0), 1e-300)
    if lam <= 0:
        raise BadInput("seam_pcfs needs points")
    b = 0.5 / math.sqrt(lam) if band is None else float(band)
    R = float(r.max()) + 0.15 / math.sqrt(lam)
    s = grid.side
    lines = {
        "border": ([grid.x0 + i * s for i in range(1, grid.nx)], [grid.y0 + j * s for j in range(1, grid.ny)]),
        "inside": (
            [grid.x0 + (i + 0.5) * s for i in range(grid.nx) if grid.x0 + (i + 1) * s <= grid.x1 + 1e-9],
            [grid.y0 + (j + 0.5) * s for j in range(grid.ny) if grid.y0 + (j + 1) * s <= grid.y1 + 1e-9],
        ),
    }
    out: dict[str, np.ndarray] = {"r": r}
    for name, (xs, ys) in lines.items():
        gs, npairs = [], 0
        for xb in xs:
            if xb - b - R < x0 or xb + b + R > x1:
                continue
            g, n = band_pcf(P, (xb - b, y0 + R, xb + b, y1 - R), (xb - b - R, y0, xb + b + R, y1), r)
            gs.append(g)
            npairs += n
        for yb in ys:
            if yb - b - R < y0 or yb + b + R > y1:
                continue
            g, n = band_pcf(P, (x0 + R, yb - b, x1 - R, yb + b), (x0, yb - b - R, x1, yb + b + R), r)
            gs.append(g)
            npairs += n
        out[name] = np.nanmean(np.array(gs), axis=0) if gs else np.full(len(r), np.nan)
        out[f"pairs_{name}"] = np.array(npairs)
    return out


def parse_tile(text) -> float | None:
    """``--tile``: a side length, or ``auto`` / None (the default side, :data:`TILE_ELEMENTS` elements)."""
    if text is None or str(text).strip().lower() == "auto":
        return None
    try:
        v = float(text)
    except ValueError:
        raise BadInput(f"--tile: expected a tile side (a number) or 'auto', got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise BadInput(f"--tile: the tile side must be a positive number, got {text!r}")
    return v
