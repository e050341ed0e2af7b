"""Terrain adaptation by constrained Poisson diffusion of height differences (thesis 4.2.2.4, Figs. 4.13-4.16).

The terrain is a heightfield ``z``; we compute a deformation ``d`` and return ``z + d``. ``d`` is
the solution of a Laplace problem (:mod:`~smartshapes.waterfalls.poisson`) whose Dirichlet cells
are (the thesis's three constraint types, after Hnaidi et al. 2010, but diffusing *differences*
so that the terrain's small details survive):

* **riverbeds** -- every water cell (the footprint of M, the "dense sampling" of 4.2.2.4):
  the cell's mean height ``surface - bed + (1 - coverage) max(z - surface, 0)``: its wet part
  on the riverbed, its dry part (a cell that a sub-cell stream crosses) on its own terrain.
  ``bed`` is the triangular section of Fig. 4.7 integrated over the cell (the ``bed`` map:
  ``zeta`` times the mesh's ``section``, 1 on the centre line and 0 on the banks); in pools it
  is the profile ``b * min(1, dist / halfwidth)`` of the distance to the shore (distance to
  the nearest dry cell centre minus half a cell, at least a quarter cell), ``b`` the pool's
  ``pool_bed`` (a pool over a natural depression keeps its deeper floor);
* **riverbanks** -- dry cells within ``params.bank_cells`` of the water:
  ``z + d = max(z, surface(nearest water cell) + min(bank_slope * distance, zeta_near))``
  (``distance`` from the water cell's edge): the terrain just outside the water is higher than
  its border (the outward gradient constraint). We read it as an inequality: a bank already
  above the water stays as it is (the thesis also pins it to the border height, which on a
  coarse DEM pulls whole valley sides down to the water);

**Carving bounded by the riverbed** (our addition, issue 13): a riverbed is never raised above
the terrain (a pit under the water stays: the water is deeper there, like a pool), never cut
more than ``zeta * (1 + bank_transition)`` below it, and banks and the band move by at most
``zeta_near * bank_transition`` (``zeta_near`` the depth of the nearest water), so the change at
a cell never exceeds the local bed depth plus the bank transition, whatever the water's
height; dry cells are raised by at most ``bank_transition`` times the deepest river depth (a
pool's depth is that of its depression, and a levee that high would be a dam). The thesis's constraints are exact; on a real DEM a water surface a few metres off
the terrain then carves a trench as deep as the offset, wider than the river.
* the **far field** -- dry cells farther than ``params.influence_cells`` from any water:
  ``d = 0``, so the terrain there is unchanged (exactly: those cells are not unknowns).

The remaining dry cells (the band between the banks and the influence distance) are free:
``d`` is harmonic there. Nodata (NaN) cells are outside the domain: never constrained, never
crossed, kept NaN.

**Overhangs** (Figs. 4.15-4.16): a horizontal displacement map ``u`` solved the same way in a
window around each free fall, ``+lambda u_f`` on the bank cells around the top of the fall and
``-lambda u_f`` on the bank cells of the receiving pool behind the landing point (``u_f`` the
fall's top-view direction), 0 beyond the influence distance from those cells. Displacing the
terrain mesh's vertices by it (``x + u``, Gamito & Musgrave 2001) gives the flipped S of
Fig. 4.16; the heightfield itself cannot hold an overhang, so it is returned as a map.

Windows: :func:`adapt_terrain` can recompute a window only (the interactive editor): the
constraints are rebuilt from the maps of a region ``influence`` cells larger than the window,
the cells on the window's frame are fixed to the previous solution, and the previous solution is
the warm start.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from smartshapes.waterfalls.band import solve_band
from smartshapes.waterfalls.distance import border_cells, edt, nearest_within_sparse
from smartshapes.waterfalls.mesh import PART_KINDS
from smartshapes.waterfalls.poisson import PoissonHierarchy, PoissonInfo

__all__ = ["TerrainAdaptation", "adapt_terrain", "overhang_displacement"]


@dataclass
class TerrainAdaptation:
    """Result of :func:`adapt_terrain`.

    Attributes
    ----------
    carved : (rows, cols) float
        ``z + d`` (NaN on nodata).
    deformation : (rows, cols) float
        ``d`` (0 beyond the influence distance, NaN on nodata).
    displacement : (2, rows, cols) float
        Overhang displacement ``(u_x, u_y)`` in metres (x east, y north).
    bed, bank, free : (rows, cols) bool
        Riverbed-constrained, bank-constrained and free (diffused) cells.
    info : PoissonInfo
        Of the last height solve.
    bounded : (rows, cols) bool
        Cells whose change the riverbed bound limited (a bed cut at ``zeta (1 + t)``, a bank
        raised to its cap, a band cell clipped after the solve).
    timings : dict
        Seconds per sub-step.
    """

    carved: np.ndarray
    deformation: np.ndarray
    displacement: np.ndarray
    bed: np.ndarray
    bank: np.ndarray
    free: np.ndarray
    info: PoissonInfo | None
    timings: dict = field(default_factory=dict)
    fall_displacements: dict = field(default_factory=dict)
    bounded: np.ndarray | None = None


def _constraints(z, valid, water, surface, halfwidth, depth, cell, params, sizes, *, bed=None, coverage=None, kind=None, max_raise=None):
    """Dirichlet values, constrained cells and change bounds on one region.

    Sparse: beyond a pass over the water mask, every step visits the water, bank and band cells
    only (two brushfires). Arrays are the region's shape and C-contiguous. Returns ``(value, lo,
    hi, wi, bi, fi)``: float32 maps (lazily zeroed, 0 off the band) of the values and of the
    bounds ``lo <= d <= hi`` on the change of every cell (module docstring), and the flat
    indices of the riverbed (water), bank and free (band) cells.
    """
    c = float(np.sqrt(cell[0] * cell[1]))
    t = float(params.bank_transition)
    N = z.size
    zf, sf, df = z.reshape(-1), surface.reshape(-1), depth.reshape(-1)
    water = water & valid
    wi = np.flatnonzero(water)
    # distance to the nearest water cell, within the influence distance only (a brushfire: its
    # cost is the band's, not the grid's)
    cells, d_c, near_c = nearest_within_sparse(wi, valid, cell, sizes["influence"] + c)
    dry = ~water.reshape(-1)[cells]
    cells, d_c, near_c = cells[dry], d_c[dry], near_c[dry]
    is_bank = d_c <= sizes["bank_width"]
    is_free = ~is_bank & (d_c <= sizes["influence"])
    value = np.zeros(N, dtype=np.float32)
    lo = np.zeros(N, dtype=np.float32)
    hi = np.zeros(N, dtype=np.float32)
    if wi.size:
        zw = zf[wi]
        sw = sf[wi]
        zeta = np.maximum(np.nan_to_num(df[wi], nan=0.0), 0.0)
        cov = np.ones(wi.size) if coverage is None else np.clip(coverage.reshape(-1)[wi], 0.0, 1.0)
        bedd = np.zeros(wi.size) if bed is None else np.nan_to_num(bed.reshape(-1)[wi], nan=0.0).astype(np.float64)
        pool = (
            np.ones(wi.size, bool)
            if bed is None
            else (kind.reshape(-1)[wi] == PART_KINDS.index("pool") if kind is not None else np.zeros(wi.size, bool))
        )
        if pool.any():
            # pools (and every water cell when no bed map is given): the triangular profile of
            # the distance to the shore, zeta * min(1, dist / halfwidth)
            border = border_cells(water, wi)
            reach = float(np.nanmax(halfwidth.reshape(-1)[wi])) + 2 * c
            allowed = water.copy().reshape(-1)
            allowed[border] = True
            b_cells, b_d, _ = nearest_within_sparse(border, allowed.reshape(water.shape), cell, reach)
            d_in = np.full(wi.size, np.inf)
            at = np.searchsorted(wi, b_cells)
            hit = (at < wi.size) & (wi[np.minimum(at, wi.size - 1)] == b_cells)
            d_in[at[hit]] = b_d[hit]
            dist = d_in[pool]
            dist = np.maximum(np.where(np.isfinite(dist), dist, reach) - 0.5 * c, 0.25 * c)
            hw = np.maximum(np.nan_to_num(halfwidth.reshape(-1)[wi[pool]], nan=c), c)
            amp = np.where(bedd[pool] > 0, np.minimum(bedd[pool], zeta[pool]), zeta[pool])  # the pool's carved profile depth
            bedd[pool] = amp * np.minimum(1.0, dist / hw) * cov[pool]
        # the cell's mean height: its wet part on the riverbed, its dry part on its own terrain
        # (at least the water level); never above the terrain (a pit under the water stays, a
        # deeper pool), never deeper than zeta (1 + bank_transition) below it
        target = sw - bedd + (1.0 - cov) * np.maximum(zw - sw, 0.0)
        target = np.minimum(target, zw)
        low = -zeta * (1.0 + t)
        lo[wi] = low
        value[wi] = np.maximum(target - zw, low)
    bi, near_b, d_b = cells[is_bank], near_c[is_bank], d_c[is_bank]
    if bi.size:
        # banks (4.2.2.4): at least the nearest water's surface, rising outwards by
        # bank_slope per metre from the water's edge (up to zeta_near): a one-sided constraint,
        # "the terrain just outside the water is higher than its border"; never lowered
        zeta_n = np.nan_to_num(df[near_b], nan=0.0)
        bound = t * zeta_n
        up = bound if max_raise is None else np.minimum(bound, max_raise)
        hi[bi] = up
        rise = np.minimum(params.bank_slope * np.maximum(d_b - 0.5 * c, 0.0), zeta_n)
        value[bi] = np.clip(sf[near_b] + rise - zf[bi], 0.0, up)
    fi, near_f, d_f = cells[is_free], near_c[is_free], d_c[is_free]
    if fi.size:
        # the band: harmonic between the banks and the far field; bounded like the banks; warm
        # start the water's offset from the terrain fading to 0 at the influence distance
        bound = t * np.nan_to_num(df[near_f], nan=0.0)
        up = bound if max_raise is None else np.minimum(bound, max_raise)
        lo[fi] = -bound
        hi[fi] = up
        fade = (sizes["influence"] - d_f) / max(sizes["influence"] - sizes["bank_width"], 1e-9)
        value[fi] = np.clip((sf[near_f] - zf[fi]) * np.clip(fade, 0.0, 1.0), -bound, up)
    shape = z.shape
    return value.reshape(shape), lo.reshape(shape), hi.reshape(shape), wi, bi, fi


def _max_raise(W, params) -> float | None:
    """Most a dry cell may be raised: ``bank_transition`` times the deepest *river* (segment) depth.

    Banks rise to hold the water in (4.2.2.4); next to a pool the nearest depth is the pool's,
    which can be the depth of a whole depression, and a levee that high would be a dam."""
    d = [float(np.max(a.depth)) for a in W.arcs.values() if a.kind == "contact" and a.depth.size]
    return float(params.bank_transition) * max(d) if d else None


def adapt_terrain(
    terrain, maps, W, params, *, window: tuple[int, int, int, int] | None = None, previous: TerrainAdaptation | None = None, tol: float = 1e-4
) -> TerrainAdaptation:
    """Carve the terrain under the water of ``maps`` (see the module docstring).

    Parameters
    ----------
    terrain : TerrainGrid
    maps : ParameterMaps
        Full-grid maps (``water``, ``surface``, ``halfwidth``, ``depth``, ``part``, ``kind``).
    W : WaterfallNetwork
        For the free falls of the overhangs.
    params : WaterfallParams
    window : (r0, r1, c0, c1), optional
        Recompute this window only (needs ``previous``).
    previous : TerrainAdaptation, optional
        Result to update in place of a full solve.
    tol : float
        Relative residual of the Poisson solves.

    Returns
    -------
    TerrainAdaptation
    """
    t0 = time.perf_counter()
    z_full = terrain.z
    rows, cols = z_full.shape
    cell = terrain.hm.cell_size
    sizes = params.metres(terrain.cell)
    infl_cells = int(np.ceil(sizes["influence"] / min(cell))) + 2
    timings: dict[str, float] = {}
    if window is None or previous is None:
        window = (0, rows, 0, cols)
        previous = None
    r0, r1, c0, c1 = window
    # region for the constraints: the window grown by the influence distance
    g0, g1 = max(r0 - infl_cells, 0), min(r1 + infl_cells, rows)
    h0, h1 = max(c0 - infl_cells, 0), min(c1 + infl_cells, cols)
    reg = (slice(g0, g1), slice(h0, h1))
    valid_r = terrain.valid[reg]
    value, lo, hi, wi, bi, fi = _constraints(
        z_full[reg],
        valid_r,
        maps.water[reg],
        maps.surface[reg],
        maps.halfwidth[reg],
        maps.depth[reg],
        cell,
        params,
        sizes,
        bed=maps.bed[reg],
        coverage=maps.coverage[reg],
        kind=maps.kind[reg],
        max_raise=_max_raise(W, params),
    )
    rshape = value.shape

    def mask(idx: np.ndarray) -> np.ndarray:
        m = np.zeros(rshape[0] * rshape[1], dtype=bool)  # lazily zeroed
        m[idx] = True
        return m.reshape(rshape)

    water, bank, free = mask(wi), mask(bi), mask(fi)
    timings["constraints"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    if previous is None:
        # the whole grid: everything by flat indices (the region is the grid)
        x = value
        valid_w = valid_r
        solve_idx, fixed_idx = fi, np.concatenate([wi, bi])
    else:
        # crop to the window; its frame is fixed to the previous solution
        wr = (slice(r0 - g0, r1 - g0), slice(c0 - h0, c1 - h0))
        x = np.ascontiguousarray(value[wr])
        free_w, valid_w = free[wr], valid_r[wr]
        prev_d = np.nan_to_num(previous.deformation[r0:r1, c0:c1]).astype(np.float32)
        frame = np.zeros(free_w.shape, bool)
        if r0 > 0:
            frame[0] = True
        if r1 < rows:
            frame[-1] = True
        if c0 > 0:
            frame[:, 0] = True
        if c1 < cols:
            frame[:, -1] = True
        frame &= free_w
        x[free_w] = prev_d[free_w]  # warm start, and the frame's Dirichlet values
        solve_idx = np.flatnonzero(free_w & ~frame)
        fixed_idx = np.flatnonzero((water[wr] | bank[wr] | frame) & valid_w)
        lo, hi = np.ascontiguousarray(lo[wr]), np.ascontiguousarray(hi[wr])
    # the band is narrow (the influence distance on each side of the water): conjugate
    # gradients on its cells alone; a wide free region falls back on the multigrid
    info = solve_band(valid_w, solve_idx, x, tol=tol)
    if not info.converged:
        fixed = np.ones(valid_w.shape, bool)
        fixed.reshape(-1)[solve_idx] = False
        info = PoissonHierarchy(valid_w, valid_w & fixed).solve(x, tol=tol)
    xf, lof, hif = x.reshape(-1), lo.reshape(-1), hi.reshape(-1)
    bnd = np.zeros(xf.size, dtype=bool)
    xs, ls, hs = xf[solve_idx], lof[solve_idx], hif[solve_idx]
    bnd[solve_idx] = (xs < ls) | (xs > hs)
    xf[solve_idx] = np.clip(xs, ls, hs)  # the band stays within its bound too
    xs, ls, hs = xf[fixed_idx], lof[fixed_idx], hif[fixed_idx]
    bnd[fixed_idx] = ((xs <= ls + 1e-6) & (ls < 0)) | ((xs >= hs - 1e-6) & (hs > 0))
    bounded_w = bnd.reshape(x.shape)
    timings["solve"] = time.perf_counter() - t1
    all_valid = terrain.all_valid
    if previous is not None:
        d = previous.deformation.copy()
        bed_m, bank_m, free_m = previous.bed.copy(), previous.bank.copy(), previous.free.copy()
        bnd_m = previous.bounded.copy()  # type: ignore[union-attr]  # unchecked: a previous adaptation without `bounded` would fail here
        bnd_m[r0:r1, c0:c1] = bounded_w
        d[r0:r1, c0:c1] = np.where(valid_w, x, np.nan)
        bed_m[r0:r1, c0:c1] = water[wr]
        bank_m[r0:r1, c0:c1] = bank[wr]
        free_m[r0:r1, c0:c1] = free_w
    else:
        d = x.astype(np.float64)
        if not all_valid:
            d[~valid_w] = np.nan
        bed_m, bank_m, free_m = water, bank, free
        bnd_m = bounded_w
    carved = z_full + d
    t2 = time.perf_counter()
    disp, per_fall = overhang_displacement(terrain, maps, W, params, previous=previous)
    timings["overhang"] = time.perf_counter() - t2
    timings["total"] = time.perf_counter() - t0
    return TerrainAdaptation(carved, d, disp, bed_m, bank_m, free_m, info, timings, per_fall, bnd_m)


def _fall_key(a) -> tuple:
    return (a.controller, np.round(a.xyz[[0, -1]], 6).tobytes(), round(float(a.width[0]), 9))


def overhang_displacement(terrain, maps, W, params, *, previous: TerrainAdaptation | None = None, tol: float = 1e-4) -> tuple[np.ndarray, dict]:
    """Horizontal displacement ``(2, rows, cols)`` making overhangs at every free fall.

    Each fall is solved in its own window; results are cached per fall geometry (``previous``)
    and summed. Returns the map and the per-fall cache ``{key: (window, (2, h, w) array)}``.
    """
    rows, cols = terrain.shape
    cell = terrain.hm.cell_size
    c = terrain.cell
    sizes = params.metres(c)
    lam = sizes["overhang"]
    infl = sizes["influence"]
    disp = np.zeros((2, rows, cols))
    cache_in = previous.fall_displacements if previous is not None else {}
    cache_out: dict = {}
    if lam <= 0:
        return disp, cache_out
    xs, ys = terrain.hm.cell_centers()
    for a in W.arcs.values():
        if a.kind != "free_fall":
            continue
        key = _fall_key(a)
        if key in cache_in:
            (wr0, wr1, wc0, wc1), block = cache_in[key]
            disp[:, wr0:wr1, wc0:wc1] += block
            cache_out[key] = cache_in[key]
            continue
        top, bot = a.xyz[0], a.xyz[-1]
        u = bot[:2] - top[:2]
        n = np.linalg.norm(u)
        if n < 1e-9:
            continue
        u = u / n
        R = max(float(a.width[0]), 2.0 * c)
        pad = infl + n + 2 * R
        rr, cc = terrain.cell_of(
            np.array([[top[0] - pad, top[1] + pad], [top[0] + pad, top[1] - pad], [bot[0] - pad, bot[1] + pad], [bot[0] + pad, bot[1] - pad]])
        )
        wr0, wr1 = int(rr.min()), int(rr.max()) + 1
        wc0, wc1 = int(cc.min()), int(cc.max()) + 1
        if wr1 - wr0 < 3 or wc1 - wc0 < 3:
            continue
        X, Y = np.meshgrid(xs[wc0:wc1], ys[wr0:wr1])
        z = terrain.z[wr0:wr1, wc0:wc1]
        valid = np.isfinite(z)
        water = maps.water[wr0:wr1, wc0:wc1] & valid
        d_out, nr, nc = edt(water, cell)
        bank = valid & ~water & (d_out <= max(sizes["bank_width"], 1.01 * c))
        part = maps.part[wr0:wr1, wc0:wc1]
        kind = maps.kind[wr0:wr1, wc0:wc1]
        near_kind = np.where(nr >= 0, kind[np.clip(nr, 0, None), np.clip(nc, 0, None)], -1)
        near_part = np.where(nr >= 0, part[np.clip(nr, 0, None), np.clip(nc, 0, None)], -1)
        top_cells = bank & (np.hypot(X - top[0], Y - top[1]) <= R) & (near_kind != 2)
        pool_part = int(
            part[
                np.clip(terrain.cell_of(bot[None, :2])[0][0] - wr0, 0, wr1 - wr0 - 1),
                np.clip(terrain.cell_of(bot[None, :2])[1][0] - wc0, 0, wc1 - wc0 - 1),
            ]
        )
        behind = (X - bot[0]) * u[0] + (Y - bot[1]) * u[1] < 0
        foot = bank & (near_kind == 2) & behind & (np.hypot(X - bot[0], Y - bot[1]) <= n + 2 * R)
        if pool_part >= 0:
            foot &= near_part == pool_part
        if not top_cells.any() and not foot.any():
            continue
        cons = top_cells | foot
        dc, _, _ = edt(cons, cell)
        fixed = valid & (cons | (dc > infl))
        block = np.zeros((2, wr1 - wr0, wc1 - wc0))
        H = PoissonHierarchy(valid, fixed)  # one hierarchy for both components
        for k in range(2):
            x = np.zeros(z.shape, dtype=np.float32)
            x[top_cells] = lam * u[k]
            x[foot] = -lam * u[k]
            H.solve(x, tol=tol)
            block[k] = np.where(valid, x, 0.0)
        disp[:, wr0:wr1, wc0:wc1] += block
        cache_out[key] = ((wr0, wr1, wc0, wc1), block)
    return disp, cache_out
