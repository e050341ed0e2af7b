"""A plausible waterfall controller network over any terrain (``smartshapes waterfalls example``).

Where water would go is read from the terrain itself, in physical units, so the same rules hold
for cells of 1 m to 100 m:

1. depressions are filled by priority flood with a tiny epsilon (Barnes, Lehman & Mulla 2014),
   nodata and the grid edge being outlets, so every cell drains;
2. D8 flow directions (steepest descent on the filled grid) and flow accumulation (upstream
   area, m^2);
3. channels are the cells draining at least ``threshold`` m^2; the threshold starts at 2 % of
   the largest upstream area (times a seeded factor in [0.85, 1.15], so seeds give variants)
   and rises until the channel tree has at most ``max_controllers`` reaches (one reach = from a
   channel head or junction to the next junction or outlet): the controllers are on the main
   channels;
4. each reach becomes contact controllers on the *filled* terrain (``offset = filled -
   terrain``), so the water lies on the drainage, with **sparse control points**, as a user
   would draw them (:func:`simplify_channel`): Douglas-Peucker on the D8 path, a cell kept
   where the path bends by more than ``tolerance`` cells (or a quarter of the channel's width),
   where the filled height or its offset leaves the interpolation between the kept ones by more
   than ``tolerance_height`` / ``tolerance_offset`` metres, and where the cardinal spline
   through the kept points would leave that tolerance, climb a bank or cross nodata; the ends
   (confluences, falls, pool rims) are always kept. The scene's ``start_spacing`` is 1: the
   fine path is the spline sampled every detail size, not displaced further (the example has
   already read the path from the drainage; on a coarse DEM the midpoint displacement of
   Eq. 4.3 would climb the banks). ``spacing=1`` gives the previous scene, a point on every
   cell;
5. along a reach, a **filled depression** (cells where the filled surface is more than
   ``pond_depth`` above the terrain) becomes a **pool** at its spill level when it is at most
   ``max_pool_depth`` deep and its contour is clean (up to ``max_pools`` of them, the largest
   first); deeper ones (a DEM "dam" across a canyon narrower than a cell, hummocks of a raw
   stereo DEM) are not water: the reach is cut there and starts again below the spill point;
6. a **free fall** where the channel is steeper than the contact archetypes allow: a span of 1
   to 3 cells steeper than the steepest contact archetype of Table 4.1 (50 degrees), or whose
   inclination and flow are nearest to a free-fall archetype (or, with ``fall_grade``, whose
   grade exceeds it), the steepest ``falls`` of them, each landing in a round plunge pool that
   extends downstream of the landing point when one fits (its plane at the highest terrain
   inside it, at most ``max_pool_depth`` above the lowest, below the lip), else on the terrain;
7. flows from the drainage: an arc leaving a source carries ``runoff`` (m^3/s per km^2) times
   the upstream area at its last cell before its end, confluences add them up (Eq. 4.2), and
   ``params.max_flow`` is set so that the largest arc is 80 % of it (Table 4.1's cataract);
8. never over nodata: a controller whose curve touches a nodata cell is cut around it.

The same seed gives the same scene.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from smartshapes.errors import BadInput

__all__ = ["fill_depressions", "d8_accumulation", "example_network"]

_DR = np.array([-1, -1, -1, 0, 0, 1, 1, 1])
_DC = np.array([-1, 0, 1, -1, 1, -1, 0, 1])


@nb.njit(cache=True)
def _heap_push(hv, hi, n, v, i):
    k = n
    hv[k] = v
    hi[k] = i
    while k > 0:
        p = (k - 1) // 2
        if hv[p] <= hv[k]:
            break
        hv[p], hv[k] = hv[k], hv[p]
        hi[p], hi[k] = hi[k], hi[p]
        k = p
    return n + 1


@nb.njit(cache=True)
def _heap_pop(hv, hi, n):
    v, i = hv[0], hi[0]
    n -= 1
    hv[0] = hv[n]
    hi[0] = hi[n]
    k = 0
    while True:
        a = 2 * k + 1
        if a >= n:
            break
        b = a + 1
        c = b if (b < n and hv[b] < hv[a]) else a
        if hv[k] <= hv[c]:
            break
        hv[k], hv[c] = hv[c], hv[k]
        hi[k], hi[c] = hi[c], hi[k]
        k = c
    return v, i, n


@nb.njit(cache=True)
def _priority_flood(z, eps):
    rows, cols = z.shape
    out = z.copy()
    order = np.empty(rows * cols, dtype=np.int64)  # cells as they leave the queue: downstream first
    m = 0
    done = np.zeros((rows, cols), dtype=np.uint8)
    N = rows * cols
    hv = np.empty(N + 1)
    hi = np.empty(N + 1, dtype=np.int64)
    n = 0
    for r in range(rows):
        for c in range(cols):
            if not np.isfinite(z[r, c]):
                done[r, c] = 1
                continue
            edge = r == 0 or c == 0 or r == rows - 1 or c == cols - 1
            if not edge:
                for k in range(8):
                    rr, cc = r + _DR[k], c + _DC[k]
                    if not np.isfinite(z[rr, cc]):
                        edge = True
                        break
            if edge:
                done[r, c] = 1
                n = _heap_push(hv, hi, n, z[r, c], r * cols + c)
    while n > 0:
        v, q, n = _heap_pop(hv, hi, n)
        order[m] = q
        m += 1
        r = q // cols
        c = q - r * cols
        for k in range(8):
            rr, cc = r + _DR[k], c + _DC[k]
            if rr < 0 or cc < 0 or rr >= rows or cc >= cols or done[rr, cc]:
                continue
            done[rr, cc] = 1
            h = max(z[rr, cc], v + eps)
            out[rr, cc] = h
            n = _heap_push(hv, hi, n, h, rr * cols + cc)
    return out, order[:m]


def fill_depressions(z: np.ndarray, *, eps: float = 1e-4) -> np.ndarray:
    """Priority-flood depression filling; every valid cell then drains to an outlet (NaN kept)."""
    return _priority_flood(np.asarray(z, dtype=np.float64), float(eps))[0]


@nb.njit(cache=True)
def _d8(f, dx, dy):
    rows, cols = f.shape
    down = np.full((rows, cols), -1, dtype=np.int64)
    for r in range(rows):
        for c in range(cols):
            if not np.isfinite(f[r, c]):
                continue
            best = 0.0
            for k in range(8):
                rr, cc = r + _DR[k], c + _DC[k]
                if rr < 0 or cc < 0 or rr >= rows or cc >= cols or not np.isfinite(f[rr, cc]):
                    continue
                d = np.sqrt((_DR[k] * dy) ** 2 + (_DC[k] * dx) ** 2)
                s = (f[r, c] - f[rr, cc]) / d
                if s > best:
                    best = s
                    down[r, c] = rr * cols + cc
    return down


@nb.njit(cache=True)
def _accumulate(order, down, n):
    """Upstream area (cells) by the reverse of the flood's order (every cell after its receiver)."""
    acc = np.ones(n)
    for k in range(order.size - 1, -1, -1):
        q = order[k]
        d = down[q]
        if d >= 0:
            acc[d] += acc[q]
    return acc


def d8_accumulation(z: np.ndarray, cell: tuple[float, float] = (1.0, 1.0)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Filled heights, D8 receivers (flat index, -1 at outlets) and accumulation (cells) of a grid.

    The accumulation visits the cells in the reverse of the priority flood's order: a cell
    leaves the flood's queue after the cell it drains to (its filled height is at least the
    receiver's plus epsilon), so no sort is needed.
    """
    f, order = _priority_flood(np.asarray(z, dtype=np.float64), 1e-4)
    down = _d8(f, float(cell[0]), float(cell[1]))
    return f, down, _accumulate(order, down.ravel(), f.size).reshape(f.shape)


def _reaches(down: np.ndarray, channel: np.ndarray) -> list[list[int]]:
    """Channel reaches as lists of flat cell indices, upstream first."""
    rows, cols = channel.shape
    flat_ch = channel.ravel()
    d = down.ravel()
    n_up = np.zeros(flat_ch.size, dtype=np.int64)
    ch_idx = np.flatnonzero(flat_ch)
    rec = d[ch_idx]
    ok = rec >= 0
    np.add.at(n_up, rec[ok][flat_ch[rec[ok]]], 1)
    starts = [int(q) for q in ch_idx if n_up[q] != 1]  # heads (0 upstream) and junctions (>= 2)
    reaches = []
    for s in starts:
        path = [s]
        q = s
        while True:
            nq = int(d[q])
            if nq < 0 or not flat_ch[nq]:
                break
            path.append(nq)
            if n_up[nq] != 1:
                break
            q = nq
        if len(path) >= 2:
            reaches.append(path)
    return reaches


def _fill_regions(z: np.ndarray, f: np.ndarray, depth: float) -> tuple[np.ndarray, int]:
    """Labels (8-connected) of the filled depressions deeper than ``depth`` somewhere: (labels, n)."""
    from scipy import ndimage

    wet = np.isfinite(z) & (f - z > 1e-3)
    lab, n = ndimage.label(wet, structure=np.ones((3, 3), bool))
    if n == 0:
        return lab, 0
    deepest = ndimage.maximum(np.where(wet, f - z, 0.0), lab, index=np.arange(1, n + 1))
    keep = np.concatenate([[False], np.asarray(deepest) > depth])
    lab = np.where(keep[lab], lab, 0)
    return lab, n


def _region_contour(mask: np.ndarray, hm, valid: np.ndarray, max_points: int = 160) -> np.ndarray | None:
    """A simple closed contour (k, 2) in world metres enclosing the cells of ``mask`` (None if none fits).

    The union of the cells grown by 0.25 cell and simplified within 0.15 cell: every cell centre
    of the mask stays at least 0.6 cell inside, and the neighbouring cells' centres at least
    0.1 cell outside.
    """
    import shapely
    from shapely.geometry import box

    rr, cc = np.nonzero(mask)
    xs, ys = hm.cell_centers()
    dx, dy = hm.cell_size
    c = min(dx, dy)
    cells = [box(xs[q] - dx / 2, ys[r] - dy / 2, xs[q] + dx / 2, ys[r] + dy / 2) for r, q in zip(rr, cc)]
    poly = shapely.union_all(cells).buffer(0.25 * c, join_style="mitre")
    if poly.is_empty or poly.geom_type != "Polygon":
        return None
    simp = shapely.Polygon(poly.exterior).simplify(0.15 * c)
    if simp.geom_type != "Polygon" or not simp.is_valid:
        return None
    # every vertex of the polygon, and points every <= 0.75 cell along its edges: the cardinal
    # spline through them stays within a few hundredths of a cell of it (through the corners
    # alone it would bulge out by a good part of a cell)
    V = np.asarray(simp.exterior.coords)[:-1]
    out = []
    for a, b in zip(V, np.roll(V, -1, axis=0)):
        k = max(1, int(np.ceil(np.linalg.norm(b - a) / (0.75 * c))))
        out.extend(a + (b - a) * (np.arange(k) / k)[:, None])
    pts = np.asarray(out)
    if not 3 <= pts.shape[0] <= max_points:
        return None  # too large or too intricate a depression for a pool controller
    if not shapely.LinearRing(pts).is_ccw:
        pts = pts[::-1]
    return pts


def _seg_dist(P: np.ndarray, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Distance (m,) of points P (m, 2) to the segment [A, B] (2,)."""
    ab = B - A
    L2 = float(ab @ ab)
    t = np.clip(((P - A) @ ab) / L2, 0.0, 1.0) if L2 > 0 else np.zeros(P.shape[0])
    return np.hypot(*(P - (A + t[:, None] * ab)).T)


def _poly_dist(P: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Distance (m,) of points P (m, 2) to the polyline Q (k, 2)."""
    A, B = Q[:-1], Q[1:]
    ab = B - A
    L2 = np.maximum((ab**2).sum(axis=1), 1e-300)
    t = np.clip(((P[:, None, :] - A[None]) * ab[None]).sum(axis=2) / L2[None], 0.0, 1.0)
    d = P[:, None, :] - (A[None] + t[..., None] * ab[None])
    return np.sqrt((d**2).sum(axis=2)).min(axis=1)


def simplify_channel(
    xy: np.ndarray,
    offset: np.ndarray,
    tol: np.ndarray,
    *,
    tol_offset: float = 0.5,
    height: np.ndarray | None = None,
    tol_height: float = 1.0,
    max_gap: float = np.inf,
    tension: float = 0.0,
    ok=None,
    ground=None,
    samples: int = 16,
) -> np.ndarray:
    """Indices of the cells of a channel path kept as control points, as a user would draw them.

    Douglas-Peucker (Ramer 1972; Douglas & Peucker 1973) on the path, then a check of the
    cardinal spline through the kept points:

    1. a span ``[i, j]`` keeps its farthest cell ``k`` when ``k`` is more than ``tol[k]`` (m)
       from the chord, or its ``offset`` (m above the terrain, the filled height) differs by
       more than ``tol_offset`` from the offsets interpolated along the span, or the span is
       longer than ``max_gap`` metres of path (then its middle cell);
    2. the spline through the kept points is sampled (``samples`` per span) and a span is
       split again at its farthest cell while one of its cells lies more than ``tol`` from the
       spline (a Catmull-Rom spline overshoots at a sharp bend) or, when ``ok`` is given, one
       of its samples fails ``ok`` (nodata, off the grid).

    Parameters
    ----------
    xy : (n, 2) float
        Cell centres along the channel (metres), upstream first; the ends are always kept
        (they are the confluences, falls and pool rims of the network).
    offset : (n,) float
        Height of the water above the terrain at each cell (m).
    tol : (n,) float
        Horizontal tolerance per cell (m): half a cell, or a quarter of the channel's width
        where it is wider.
    ok : callable, optional
        ``ok(points (m, 2)) -> (m,) bool``.

    Returns
    -------
    (k,) int, increasing, first 0 and last n - 1.
    """
    from smartshapes.waterfalls.controllers import cardinal_spline

    xy = np.asarray(xy, dtype=np.float64)
    n = xy.shape[0]
    if n <= 2:
        return np.arange(n)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    keep = np.zeros(n, bool)
    keep[[0, n - 1]] = True
    stack = [(0, n - 1)]
    while stack:  # 1. Douglas-Peucker with the offset and gap criteria
        i, j = stack.pop()
        if j - i < 2:
            continue
        mid = np.arange(i + 1, j)
        dh = _seg_dist(xy[mid], xy[i], xy[j]) / tol[mid]
        f = (s[mid] - s[i]) / max(s[j] - s[i], 1e-12)
        dv = np.abs(offset[mid] - (offset[i] + f * (offset[j] - offset[i]))) / tol_offset
        score = np.maximum(dh, dv)
        if height is not None:
            score = np.maximum(score, np.abs(height[mid] - (height[i] + f * (height[j] - height[i]))) / tol_height)
        k = int(np.argmax(score))
        if score[k] <= 1.0:
            if s[j] - s[i] <= max_gap:
                continue
            k = int(np.argmin(np.abs(s[mid] - 0.5 * (s[i] + s[j]))))
        k = int(mid[k])
        keep[k] = True
        stack += [(i, k), (k, j)]
    for _ in range(n):  # 2. the spline through them
        K = np.flatnonzero(keep)
        if K.size >= n:
            break
        dense, _ = cardinal_spline(xy[K], samples, tension=tension)
        good = ok(dense) if ok is not None else np.ones(dense.shape[0], bool)
        gz = ground(dense) if ground is not None else None
        added = False
        for a in range(K.size - 1):
            i, j = int(K[a]), int(K[a + 1])
            if j - i < 2:
                continue
            Q = dense[a * samples : (a + 1) * samples + 1]
            mid = np.arange(i + 1, j)
            d = _poly_dist(xy[mid], Q) / tol[mid]
            bad = not good[a * samples : (a + 1) * samples + 1].all()
            if ground is not None and not bad:
                # the terrain under the spline against the channel's own profile at the same
                # fraction of the span's path length (no climbing onto a bank)
                sq = s[i] + (s[j] - s[i]) * np.arange(samples + 1) / samples
                bad = bool(np.nanmax(np.abs(gz[a * samples : (a + 1) * samples + 1] - np.interp(sq, s, height))) > tol_height)
            if d.max() > 1.0 or bad:
                k = int(mid[np.argmax(d)]) if d.max() > 1.0 else (i + j) // 2
                keep[k] = True
                added = True
        if not added:
            break
    return np.flatnonzero(keep)


def example_network(
    terrain,
    *,
    seed: int = 0,
    max_controllers: int = 12,
    spacing: int | None = None,
    falls: int = 1,
    fall_grade: float | None = None,
    runoff: float = 0.02,
    pond_depth: float = 1.5,
    max_pool_depth: float = 12.0,
    max_pools: int = 4,
    tolerance: float = 0.5,
    tolerance_offset: float = 0.5,
    tolerance_height: float | None = 1.0,
    refine_spacing: float = 1.0,
    max_gap: float = np.inf,
):
    """A controller network following the terrain's main drainage (see the module docstring).

    Parameters
    ----------
    terrain : TerrainGrid
        Metric terrain (:func:`smartshapes.waterfalls.grid.metric_terrain`).
    seed : int
        Seeds the channel threshold's factor and the choice among equally steep falls.
    max_controllers : int
        Most channel reaches (each may be split at a fall, a pool or a cut).
    spacing : int, optional
        Cells between control points along a reach (1: every cell of the D8 path). By default
        the path is simplified instead (:func:`simplify_channel`), as a user would draw it.
    tolerance : float
        Cells: how far the spline through the kept control points may leave the D8 path (or a
        quarter of the channel's width where that is more).
    tolerance_offset : float
        Metres: how far the filled height of a dropped cell may leave the heights interpolated
        between the kept ones.
    max_gap : float
        Most cells of path between two control points.
    falls : int
        Most free falls with their plunge pools.
    fall_grade : float, optional
        A span steeper than this grade (drop / horizontal distance) is a fall candidate too;
        by default only the slope-flow classification decides (steeper than the contact types).
    runoff : float
        Flow per drainage area, m^3/s per km^2 (0.02: a bankfull-like 20 l/s/km^2).
    pond_depth : float
        Metres of fill above which a depression along a reach is a pool (or a cut); shallower
        pits are bridged by the contact (the water is that much deeper there).
    max_pool_depth : float
        Deepest depression (m) that becomes a pool; deeper ones cut the reach.
    max_pools : int
        Most pools in depressions (the largest first; the others cut their reach).

    Returns
    -------
    ControllerNetwork
    """
    from smartshapes.waterfalls.classification import classify
    from smartshapes.waterfalls.controllers import Controller, ControllerNetwork, cardinal_spline, polygon_contains

    if max_controllers < 1:
        raise BadInput(f"max_controllers must be >= 1, got {max_controllers}")
    rng = np.random.default_rng(seed)
    hm = terrain.hm
    rows, cols = hm.shape
    if min(rows, cols) < 8:
        raise BadInput(f"{hm.source}: the terrain is too small for an example network ({rows} x {cols} cells; need 8 x 8)")
    step = max(1, int(spacing)) if spacing else None
    dx, dy = (float(v) for v in hm.cell_size)
    cell = float(np.sqrt(dx * dy))
    f, down, acc = d8_accumulation(hm.z, hm.cell_size)
    area = acc * dx * dy  # m^2
    valid = terrain.valid
    amax = float(area[valid].max())
    thr = 0.02 * amax * float(rng.uniform(0.85, 1.15))
    thr = max(thr, 6.0 * dx * dy)
    for _ in range(80):
        reaches = _reaches(down, (area >= thr) & valid)
        if len(reaches) <= max_controllers:
            break
        thr *= 1.2
    reaches = [r for r in reaches if len(r) > 2]
    if not reaches:
        raise BadInput(f"{hm.source}: found no drainage channel to place water on (is the terrain flat?)")
    z = hm.z
    fill = np.where(valid, f - z, 0.0)
    lab, _ = _fill_regions(z, f, pond_depth)
    xs, ys = hm.cell_centers()
    XS, YS = np.meshgrid(xs, ys)
    net = ControllerNetwork()
    if step is None:
        net.params = net.params.with_(start_spacing=float(refine_spacing))
    params = net.params

    def rc(q: int) -> tuple[int, int]:
        return divmod(int(q), cols)

    def pid(q: int) -> str:
        r, c = rc(q)
        name = f"r{r}c{c}"
        if name not in net.points:
            # points stay a cell inside the border, so a channel along the edge (and the spline
            # through its points) stays on the terrain (TerrainGrid.inside: cell-centre rectangle)
            x = float(np.clip(xs[c], min(xs[1], xs[-2]), max(xs[1], xs[-2])))
            y = float(np.clip(ys[r], min(ys[1], ys[-2]), max(ys[1], ys[-2])))
            net.add_point(name, (x, y), offset=float(fill[r, c]))
        return name

    # --- depressions along the reaches: pools (the largest, shallow enough) or cuts -----------
    regions: dict[int, dict] = {}
    if lab.any():
        from scipy import ndimage

        nlab = int(lab.max())
        sizes_ = np.bincount(lab.ravel(), minlength=nlab + 1)
        depths_ = np.asarray(ndimage.maximum(fill, lab, index=np.arange(nlab + 1)))
        objs = ndimage.find_objects(lab)
    for ri, reach in enumerate(reaches):
        for i, q in enumerate(reach):
            L = int(lab.flat[q])
            if L:
                reg = regions.setdefault(L, {"depth": float(depths_[L]), "cells": int(sizes_[L]), "hits": []})
                reg["hits"].append((ri, i))
    pool_regions = sorted((L for L, g in regions.items() if g["depth"] <= max_pool_depth), key=lambda L: -regions[L]["cells"])[
        : max(0, int(max_pools))
    ]
    # --- falls: spans whose inclination is nearest a free-fall archetype -----------------------
    from smartshapes.waterfalls.classification import ARCHETYPES, CONTACT_TYPES, TYPES

    steepest_contact = float(max(ARCHETYPES[TYPES.index(t), 0] for t in CONTACT_TYPES))
    cand = []
    for ri, reach in enumerate(reaches):
        RC = np.array([rc(q) for q in reach])
        zr = z[RC[:, 0], RC[:, 1]]
        n = len(reach)
        flow_pct = 100.0 * 0.8 * float(area.flat[reach[-1]]) / amax
        for span in (1, 2, 3):
            if n < span + 4:
                continue
            i = np.arange(2, n - span - 2)
            j = i + span
            horiz = np.hypot((RC[j, 1] - RC[i, 1]) * dx, (RC[j, 0] - RC[i, 0]) * dy)
            g = (zr[i] - zr[j]) / np.maximum(horiz, 1e-9)
            ang = np.degrees(np.arctan(np.maximum(g, 0.0)))
            _, steep = classify(ang, np.full(ang.size, flow_pct), False)
            steep |= ang > steepest_contact  # no contact archetype is this steep
            if fall_grade is not None:
                steep |= g >= fall_grade
            for a_, b_, gg, st in zip(i, j, g, steep):
                if st and not (lab.flat[reach[a_]] or lab.flat[reach[b_]]):
                    cand.append((float(gg) + 1e-9 * rng.random(), ri, int(a_), int(b_)))
    cand.sort(reverse=True)
    fall_at: dict[int, tuple[int, int]] = {}
    for g, ri, a_, b_ in cand:
        if len(fall_at) >= falls:
            break
        if ri not in fall_at:
            fall_at[ri] = (a_, b_)
    # --- pieces: the reaches cut at deep depressions, split at pools and falls ------------------
    pieces: list[dict] = []  # {"cells": [...], "start": ("source"|"pool"|"fall"), ...}
    pools_made: dict[int, str] = {}
    n_pool = 0

    def make_pool(L: int) -> str | None:
        nonlocal n_pool
        if L in pools_made:
            return pools_made[L]
        sl = objs[L - 1]
        mask = np.zeros(lab.shape, bool)
        mask[sl] = lab[sl] == L
        contour = _region_contour(mask, hm, valid)
        if contour is None:
            pools_made[L] = None
            return None
        dense, _ = cardinal_spline(contour, params.samples_per_span, tension=params.tension, closed=True)
        if not (terrain.inside(dense).all() and np.isfinite(terrain.height(dense)).all()):
            pools_made[L] = None
            return None
        n_pool += 1
        name = f"pond{n_pool}"
        ids = []
        for k, p in enumerate(contour):
            pname = f"{name}_{k}"
            net.add_point(pname, p, offset=0.0)
            ids.append(pname)
        level = float(np.max(f[sl][mask[sl]]))
        pools_made[L] = (name, tuple(ids), level, contour)
        return pools_made[L]

    for ri, reach in enumerate(reaches):
        cur: list[int] = []
        start_kind = "source"
        i = 0
        fa = fall_at.get(ri)
        while i < len(reach):
            q = reach[i]
            L = int(lab.flat[q])
            if fa is not None and i == fa[0]:
                cur.append(q)
                pieces.append({"cells": cur, "start": start_kind, "end": "fall", "fall": (reach[fa[0]], reach[fa[1]])})
                cur = [reach[fa[1]]]
                start_kind = "fall"
                i = fa[1] + 1
                continue
            if L:
                j = i
                while j < len(reach) and int(lab.flat[reach[j]]) == L:
                    j += 1
                pool = make_pool(L) if L in pool_regions else None
                if pool:
                    cur.append(q)
                    pieces.append({"cells": cur, "start": start_kind, "end": "pool", "pool": pool})
                    cur = [reach[j - 1]]
                    start_kind = "pool"
                else:
                    pieces.append({"cells": cur, "start": start_kind, "end": "cut"})
                    cur = []
                    start_kind = "source"
                i = j
                continue
            cur.append(q)
            i += 1
        pieces.append({"cells": cur, "start": start_kind, "end": "outlet"})
    # --- controllers -----------------------------------------------------------------------------
    n_ctrl = 0
    n_fall = 0
    path_cells: dict[str, list[int]] = {}  # contact id -> the D8 cells it was drawn through
    pool_ctrl_done: set[str] = set()

    def on_data(pts: np.ndarray) -> np.ndarray:
        r_, c_ = terrain.cell_of(pts)
        return terrain.inside(pts) & valid[r_, c_] & np.isfinite(terrain.height(pts))

    def sample(cells: list[int]) -> list[int]:
        if step is not None:
            idx = list(range(0, len(cells), step))
            if idx[-1] != len(cells) - 1:
                idx.append(len(cells) - 1)
            return [cells[k] for k in idx]
        if len(cells) <= 2:
            return list(cells)
        RC = np.array([rc(q) for q in cells])
        P = np.column_stack([xs[RC[:, 1]], ys[RC[:, 0]]])
        width = params.width_coef * (runoff * area[RC[:, 0], RC[:, 1]] / 1e6) ** params.width_exp
        tol = np.maximum(tolerance * cell, 0.25 * width)
        K = simplify_channel(
            P,
            fill[RC[:, 0], RC[:, 1]],
            tol,
            tol_offset=tolerance_offset,
            height=f[RC[:, 0], RC[:, 1]] if tolerance_height else None,
            tol_height=tolerance_height or 1.0,
            max_gap=max_gap * cell,
            tension=params.tension,
            ok=on_data,
            ground=terrain.height if tolerance_height else None,
        )
        return [cells[k] for k in K]

    def on_ring(q: int) -> bool:
        r, c = rc(q)
        return r == 0 or c == 0 or r == rows - 1 or c == cols - 1

    for pc in pieces:
        cells = pc["cells"]
        # a channel leaving (or entering) the grid ends one cell inside it: a point on the outer
        # ring would be moved a cell in (see pid), sideways across the slope, and the water of
        # that last span would float above one cell and lie buried under its neighbour
        if pc["end"] == "outlet":
            while cells and on_ring(cells[-1]):
                cells = cells[:-1]
        if pc["start"] == "source":
            while cells and on_ring(cells[0]):
                cells = cells[1:]
        if len(cells) < 2 and not (pc["start"] in ("pool", "fall") and len(cells) >= 1 and pc["end"] != "outlet"):
            if pc["end"] == "fall" or pc["end"] == "pool":
                pass
            else:
                continue
        names = [pid(q) for q in sample(cells)] if cells else []
        if pc["end"] == "pool":
            name, ids, level, contour = pc["pool"]
            if name not in pool_ctrl_done:
                net.add_controller(Controller(name, "pool", ids, level=level))
                pool_ctrl_done.add(name)
        if len(names) >= 2:
            n_ctrl += 1
            net.add_controller(Controller(f"c{n_ctrl}", "contact", tuple(names)))
            path_cells[f"c{n_ctrl}"] = list(cells)
        if pc["end"] == "fall" and names:
            top, bot = pc["fall"]
            tname, bname = pid(top), pid(bot)
            B, A = net.points[bname], net.points[tname]
            u = B.xy - A.xy
            span = float(np.linalg.norm(u))
            u = u / max(span, 1e-9)
            radius = min(1.5 * cell, 0.9 * span / 0.45)  # the fall's top must stay outside its pool
            centre = B.xy + 0.55 * radius * u
            contour = np.array([centre + radius * np.array([np.cos(2 * np.pi * j / 8), np.sin(2 * np.pi * j / 8)]) for j in range(8)])
            dense, _ = cardinal_spline(contour, params.samples_per_span, tension=params.tension, closed=True)
            level = None
            if terrain.inside(dense).all() and np.isfinite(terrain.height(dense)).all() and not polygon_contains(contour, A.xy[None])[0]:
                # the plunge pool's plane: no cell inside it above the water (none is dug away),
                # below the lip, and not deeper than a depression pool may be
                inside = polygon_contains(contour, np.column_stack([XS.ravel(), YS.ravel()])).reshape(XS.shape) & valid
                if inside.any():
                    zin = z[inside]
                    lev = float(np.max(zin))
                    top_z = float(f.flat[top])
                    if lev - float(np.min(zin)) <= max_pool_depth and lev < top_z - params.min_drop:
                        level = lev
            n_fall += 1
            net.add_controller(Controller(f"fall{n_fall}", "free_fall", (tname, bname)))
            if level is not None:
                ids = []
                for j, p in enumerate(contour):
                    nm = f"fall{n_fall}_pool{j}"
                    net.add_point(nm, p, offset=0.0)
                    ids.append(nm)
                net.add_controller(Controller(f"pool{n_fall}", "pool", tuple(ids), level=level))
            # else: no clean plunge pool fits (the ground below is a slope): the fall lands on
            # the terrain and the channel goes on as a contact from its foot
    # --- never over nodata: cut contacts around spans that touch it ------------------------------
    for cid, c in list(net.controllers.items()):
        if c.type != "contact":
            continue
        P = np.array([net.points[p].xy for p in c.points])
        dense, span_of = cardinal_spline(P, params.samples_per_span, tension=params.tension)
        ok = terrain.inside(dense) & np.isfinite(terrain.height(dense))
        rr, cc_ = terrain.cell_of(dense)
        ok &= valid[rr, cc_]
        if ok.all():
            continue
        bad_spans = set(np.floor(span_of[~ok]).astype(int).clip(0, len(c.points) - 2).tolist())
        del net.controllers[cid]
        run: list[str] = [c.points[0]]
        k = 0
        for s_ in range(len(c.points) - 1):
            if s_ in bad_spans:
                if len(run) >= 2:
                    k += 1
                    net.add_controller(Controller(f"{cid}.{k}", "contact", tuple(run)))
                run = [c.points[s_ + 1]]
            else:
                run.append(c.points[s_ + 1])
        if len(run) >= 2:
            k += 1
            net.add_controller(Controller(f"{cid}.{k}", "contact", tuple(run)))
    if not any(c.type == "contact" for c in net.controllers.values()):
        raise BadInput(f"{hm.source}: found no drainage channel clear of depressions and nodata to place water on")
    # --- flows from the drainage area ----------------------------------------------------------------
    cell_of_point = {}
    for name in net.points:
        if name.startswith("r") and "c" in name[1:] and name[1:].replace("c", "", 1).isdigit():
            r_, c_ = name[1:].split("c")
            cell_of_point[name] = int(r_) * cols + int(c_)
    ends_in = {}
    for c in net.controllers.values():
        if c.is_arc:
            ends_in.setdefault(c.points[-1], []).append(c.id)
    used = set(net.used_points())
    for p in [p for p in net.points if p not in used]:
        del net.points[p]
    # write the corrected heights back as offsets, so the scene is coherent as written
    from smartshapes.waterfalls.slope import correct_slopes

    corrected = correct_slopes(net, terrain)
    net = corrected.network
    graph_in = {}
    for c in net.controllers.values():
        if c.is_arc:
            graph_in.setdefault(corrected.attach.get(c.points[-1], c.points[-1]), []).append(c.id)
    qmax = 0.0
    for c in net.controllers.values():
        if not c.is_arc:
            continue
        start = corrected.attach.get(c.points[0], c.points[0])
        if start in graph_in:
            continue  # fed from upstream: Eqs. 4.1-4.2 give its flow
        # the area just above its end (its end may be a junction, whose area counts the
        # other branches too)
        q = cell_of_point.get(c.points[0])
        path = path_cells.get(c.id.split(".")[0])
        end = cell_of_point.get(c.points[-1])
        if c.type == "contact" and path is not None and end in path:
            q = path[max(path.index(end) - 1, 0)]
        a_m2 = float(area.flat[q]) if q is not None else float(thr)
        c.flow = max(runoff * a_m2 / 1e6, 1e-6)
    from smartshapes.waterfalls.hydraulics import build_hydraulic_graph

    g = build_hydraulic_graph(correct_slopes(net, terrain))
    qmax = max((a.flow for a in g.arcs), default=1.0)
    net.params = net.params.with_(max_flow=float(qmax / 0.8), source_flow=float(max(runoff * thr / 1e6, 1e-6)))
    for pid_, p in corrected.xyz.items():
        h = float(terrain.height(p[None, :2])[0])
        net.points[pid_].offset = float(p[2] - h)
        net.points[pid_].z = None
    for cid, lev in corrected.levels.items():
        net.controllers[cid].level = float(lev)
    return net
