"""A plausible waterfall controller network over any terrain (``smartshapes waterfalls example``).

Where water would go is read from the terrain itself:

1. depressions are filled by priority flood with a tiny epsilon (Barnes, Lehman & Mulla 2014),
   nodata and the grid edge being outlets, so every cell drains;
2. D8 flow directions (steepest descent) and flow accumulation (upstream area, in cells);
3. channels are the cells draining at least ``threshold`` cells; the threshold starts at 2 % of
   the largest accumulation and rises until the channel tree has at most ``max_controllers``
   reaches (one reach = from a channel head or junction to the next junction or outlet);
4. each reach becomes a contact controller through its cells every ``spacing`` cells (junction
   cells are shared points, so junctions and flow splits follow automatically);
5. the ``falls`` steepest short drops along the reaches (1 to 3 cells, grade above
   ``fall_grade``) become free falls, each landing in a round pool that extends downstream of
   the landing point (the fall's top stays outside it); the reach continues from the landing
   point.

Points are placed on the terrain (``offset`` 0), so the scene adapts when the terrain changes.
Control points are jittered by at most a quarter cell with the seeded generator, which also
breaks ties between equally steep fall candidates: the same seed gives the same scene.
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
    return out


def fill_depressions(z: np.ndarray, *, eps: float = 1e-4) -> np.ndarray:
    """Priority-flood depression filling; every valid cell then drains to an outlet (NaN kept)."""
    return _priority_flood(np.asarray(z, dtype=np.float64), float(eps))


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
def _accumulate(f, down):
    rows, cols = f.shape
    acc = np.ones(rows * cols)
    flat = f.ravel()
    order = np.argsort(-np.where(np.isfinite(flat), flat, -np.inf))
    for q in order:
        if not np.isfinite(flat[q]):
            continue
        d = down.ravel()[q]
        if d >= 0:
            acc[d] += acc[q]
    return acc.reshape(rows, cols)


def d8_accumulation(z: np.ndarray, cell: tuple[float, float] = (1.0, 1.0)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Filled heights, D8 receivers (flat index, -1 at outlets) and accumulation (cells) of a grid."""
    f = fill_depressions(z)
    down = _d8(f, float(cell[0]), float(cell[1]))
    return f, down, _accumulate(f, down)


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


def example_network(terrain, *, seed: int = 0, max_controllers: int = 12, spacing: int | None = None, falls: int = 1, fall_grade: float = 0.35):
    """A controller network following the terrain's main drainage (see the module docstring).

    Parameters
    ----------
    terrain : TerrainGrid
        Metric terrain (:func:`smartshapes.waterfalls.grid.metric_terrain`).
    seed : int
        Seeds the control-point jitter and the choice among equally steep falls.
    max_controllers : int
        Most contact reaches (each free fall adds a fall and a pool).
    spacing : int, optional
        Cells between control points (default: grid size / 40, at least 3).
    falls : int
        How many free falls with their pools to place (if steep spans exist).
    fall_grade : float
        Minimum grade (drop / horizontal distance) of a span to become a free fall.

    Returns
    -------
    ControllerNetwork
    """
    from smartshapes.waterfalls.controllers import Controller, ControllerNetwork, polygon_contains

    if max_controllers < 1:
        raise BadInput(f"max_controllers must be >= 1, got {max_controllers}")
    rng = np.random.default_rng(seed)
    hm = terrain.hm
    rows, cols = hm.shape
    if min(rows, cols) < 8:
        raise BadInput(f"{hm.source}: the terrain is too small for an example network ({rows} x {cols} cells; need 8 x 8)")
    spacing = int(spacing) if spacing else max(3, int(max(rows, cols) / 40))
    f, down, acc = d8_accumulation(hm.z, hm.cell_size)
    valid = np.isfinite(hm.z)
    amax = float(acc[valid].max())
    thr = max(0.02 * amax, 4.0 * spacing)
    for _ in range(60):
        reaches = _reaches(down, (acc >= thr) & valid)
        if len(reaches) <= max_controllers:
            break
        thr *= 1.25
    reaches = [r for r in reaches if len(r) > 2]
    if not reaches:
        raise BadInput(f"{hm.source}: found no drainage channel to place water on (is the terrain flat?)")
    xs, ys = hm.cell_centers()
    net = ControllerNetwork()
    jitter = 0.25 * np.array(hm.cell_size)

    def pid(q: int, shared: bool) -> str:
        r, c = divmod(int(q), cols)
        name = f"r{r}c{c}"
        if name not in net.points:
            j = np.zeros(2) if shared else rng.uniform(-1, 1, 2) * jitter
            # points stay a cell inside the border, so a channel along the edge (and the spline
            # through its points) stays on the terrain (TerrainGrid.inside: cell-centre rectangle)
            x = float(np.clip(xs[c] + j[0], min(xs[1], xs[-2]), max(xs[1], xs[-2])))
            y = float(np.clip(ys[r] + j[1], min(ys[1], ys[-2]), max(ys[1], ys[-2])))
            net.add_point(name, (x, y), offset=0.0)
        return name

    ends = {q for r in reaches for q in (r[0], r[-1])}
    ctrl_paths = []
    ctrl_pos = []
    for reach in reaches:
        idx = list(range(0, len(reach), spacing))
        if idx[-1] != len(reach) - 1:
            if len(reach) - 1 - idx[-1] < spacing // 2 and len(idx) > 1:
                idx[-1] = len(reach) - 1
            else:
                idx.append(len(reach) - 1)
        ctrl_pos.append(idx)
        ctrl_paths.append([pid(reach[i], reach[i] in ends) for i in idx])
    # free falls: the steepest short drops (1 to 3 cells) along the reaches
    z = hm.z
    dxy = np.array(hm.cell_size)
    cand = []
    for ri, reach in enumerate(reaches):
        rc = np.array([divmod(int(q), cols) for q in reach])
        zr = z[rc[:, 0], rc[:, 1]]
        n = len(reach)
        for span in (1, 2, 3):
            if n < span + 2 * spacing:
                continue
            i = np.arange(spacing, n - span - spacing)
            j = i + span
            horiz = np.hypot((rc[j, 1] - rc[i, 1]) * dxy[0], (rc[j, 0] - rc[i, 0]) * dxy[1])
            g = (zr[i] - zr[j]) / np.maximum(horiz, 1e-9)
            for a, b, gg in zip(i, j, g):
                if gg >= fall_grade:
                    cand.append((float(gg) + 1e-9 * rng.random(), ri, int(a), int(b)))
    cand.sort(reverse=True)
    fall_at: dict[int, tuple[int, int]] = {}
    for g, ri, a, b in cand:
        if len(fall_at) >= falls:
            break
        if ri not in fall_at:
            fall_at[ri] = (a, b)
    n_ctrl = 0
    for ri, (reach, pts) in enumerate(zip(reaches, ctrl_paths)):
        if ri not in fall_at:
            net.add_controller(Controller(f"c{n_ctrl + 1}", "contact", tuple(pts)))
            n_ctrl += 1
            continue
        a, b = fall_at[ri]
        top, bot = pid(reach[a], True), pid(reach[b], True)
        pos = ctrl_pos[ri]
        ids_before = [p for p, i in zip(pts, pos) if i < a] + [top]
        ids_after = [bot] + [p for p, i in zip(pts, pos) if i > b]
        B, A = net.points[bot], net.points[top]
        u = B.xy - A.xy
        span = float(np.linalg.norm(u))
        u = u / max(span, 1e-9)
        radius = 0.75 * max(hm.cell_size) * max(3.0, net.params.min_width_cells)
        radius = min(radius, 0.9 * span / 0.45)  # the fall's top must stay outside its pool
        centre = B.xy + 0.55 * radius * u  # the pool extends downstream of the landing point
        contour = []
        for j in range(8):
            ang = 2 * np.pi * j / 8
            name = f"{bot}_pool{j}"
            net.add_point(name, centre + radius * np.array([np.cos(ang), np.sin(ang)]), offset=0.0)
            contour.append(name)
        cx = np.array([net.points[p].xy for p in contour])
        ok = bool(terrain.inside(cx).all() and np.isfinite(terrain.height(cx)).all())
        while len(ids_after) > 2 and polygon_contains(cx, net.points[ids_after[1]].xy[None])[0]:
            ids_after = [ids_after[0]] + ids_after[2:]
        if not ok or len(ids_after) < 2 or len(ids_before) < 2:
            for p in contour:
                del net.points[p]
            net.add_controller(Controller(f"c{n_ctrl + 1}", "contact", tuple(pts)))
            n_ctrl += 1
            continue
        net.add_controller(Controller(f"c{n_ctrl + 1}", "contact", tuple(ids_before)))
        nf = sum(c.type == "free_fall" for c in net.controllers.values()) + 1
        net.add_controller(Controller(f"fall{nf}", "free_fall", (top, bot)))
        net.add_controller(Controller(f"pool{nf}", "pool", tuple(contour)))
        net.add_controller(Controller(f"c{n_ctrl + 2}", "contact", tuple(ids_after)))
        n_ctrl += 2
    # drop points nobody uses
    used = set(net.used_points())
    for p in [p for p in net.points if p not in used]:
        del net.points[p]
    # write the minimum-slope heights back as offsets, so the scene is coherent as written
    from smartshapes.waterfalls.slope import correct_slopes

    corrected = correct_slopes(net, terrain)
    net = corrected.network
    for pid_, p in corrected.xyz.items():
        h = float(terrain.height(p[None, :2])[0])
        net.points[pid_].offset = float(p[2] - h)
        net.points[pid_].z = None
    for cid, lev in corrected.levels.items():
        net.controllers[cid].level = float(lev)
    return net

