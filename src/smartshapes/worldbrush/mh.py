"""The Metropolis-Hastings kernel of Algorithm 2 (thesis 3.3.2.1), compiled with numba.

One call runs ``T`` proposals for the elements of one type ``t`` inside a synthesis zone D, with
every other element of the region (lower types, elements in the influence zone) as fixed
neighbours. The acceptance ratio is the product of Eq. 3.4 over the neighbours::

    R_b(u) = prod_{y near u, t(y) <= t} h^{t, t(y)}(d(u, y))            # Eq. 3.4

computed as a sum of ``log h`` looked up by ``floor(d / w)`` (the distance normalised by the bin
width, Öztireli & Gross 2012), plus a per-position log factor (graph and map correlation
functions, bilinear in a raster). ``log h = -inf`` is a hard core.

Neighbour search: one dense :class:`smartshapes.core.spatial.UniformGrid` in **3D** whose third
axis is the element type -- type s lives in the layer ``z = (s + 1/2) c`` (:func:`layered_grid`),
so a ratio visits, for each interacting type s, only that type's cells within its own radius
``r_s = B_s w_s``. A sparse type (houses) can then have a long cross-type range without every
step also visiting the dense type's (trees) elements that far away: a step costs
``O(sum_s lambda_s pi r_s^2)``, the neighbours that matter, never O(|X|). Inserts, removals and
moves go through the grid's ``grid_insert`` / ``grid_remove`` / ``grid_move`` kernels; the
radius query is fused with the table lookup (:func:`_log_ratio`), reading the grid's cell
layout, because ``grid_query_radius`` cannot restrict a query to one layer and would compute
every distance twice.

Proposal modes (``mode``):

0. *birth-death pair, Geyer-Møller* (the default): a uniform element u of D dies and a uniform
   position v of D is born, accepted together with probability
   ``min(1, R_b^GM(v) R_d^GM(u)) = min(1, prod h(v) / prod h(u))`` -- the |D|/(n+1) and
   n/|D| factors of Geyer & Møller's birth and death ratios cancel, so the count stays at
   ``lambda |D|`` (conditional simulation, spatstat ``rmh(p=1)``).
1. *free birth / death, Geyer-Møller*: birth with probability 1/2, accepted with
   ``min(1, beta |D| / (n+1) prod h(v))``; else a death, ``min(1, n / (beta |D| prod h(u)))``.
2. *free birth / death, balanced ratios* (the thesis): birth accepted with ``min(1, prod h(v))``
   (Eq. 3.1), death with ``max(0, 1 - prod h(u))`` (Eq. 3.2), no normalisation.
3. *birth-death pair, balanced*: the pair is accepted with ``R_d(u) R_b(v)`` (Eqs. 3.1-3.2).
4. *displacement* (the move tool, Fig. 3.24): element u moves to ``u + offset``, accepted with
   ``min(1, prod h(u + offset) / prod h(u))``; proposals leaving the rectangle ``box`` are refused.

Modes 0, 1 and 4 evaluate the *saturated* density of :func:`mh_run` (Geyer saturation of each
element's attraction; ``sat = inf`` is the plain product above): a move changes the terms of the
element and of its same-type neighbours, whose attractions ``A`` the kernel keeps up to date
(two neighbour passes per proposal, :func:`_scan`). :func:`neighbour_hist` counts the pairs the
convergence test of :mod:`.synthesis` turns into PCFs.

Random numbers are drawn beforehand by the caller from a ``numpy.random.Generator``
(``pick``, ``accept`` uniforms and ``prop`` positions or offsets), so runs are reproducible.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from smartshapes.core.spatial import UniformGrid, grid_insert, grid_move, grid_remove

__all__ = [
    "MODE_PAIR_GM",
    "MODE_FREE_GM",
    "MODE_FREE_BALANCED",
    "MODE_PAIR_BALANCED",
    "MODE_DISPLACE",
    "mh_run",
    "log_ratio_at",
    "layered_grid",
    "layered_points",
    "grid_cell_size",
    "field_values",
    "init_valid",
    "attraction_init",
    "saturation_work",
    "neighbour_hist",
]

MODE_PAIR_GM = 0
MODE_FREE_GM = 1
MODE_FREE_BALANCED = 2
MODE_PAIR_BALANCED = 3
MODE_DISPLACE = 4

#: the largest interaction radius is at most this many cells (bounds the cells a query visits)
MAX_RADIUS_CELLS = 4.0


def grid_cell_size(radii, extent, *, max_cells: int = 4_000_000) -> float:
    """Cell size for interaction radii ``radii`` (> 0): the smallest one, but at least a quarter of the largest.

    Also large enough that the region holds at most ``max_cells`` cells per layer.
    """
    r = [float(v) for v in radii if v > 0]
    x0, x1, y0, y1 = extent
    floor = math.sqrt(max((x1 - x0) * (y1 - y0), 1e-300) / max_cells)
    if not r:
        return max(x1 - x0, y1 - y0, floor)
    return max(min(r), max(r) / MAX_RADIUS_CELLS, floor, 1e-12)


def layered_grid(extent, n_layers: int, cell: float, capacity: int) -> UniformGrid:
    """A dense 3D :class:`UniformGrid` over ``extent`` with one cell layer per element type."""
    x0, x1, y0, y1 = extent
    grid = UniformGrid(cell, 3, bounds=((x0, y0, 0.0), (x1, y1, n_layers * cell)), capacity=max(16, int(capacity)))
    grid.reserve(int(capacity))
    return grid


def layered_points(P: np.ndarray, layers, cell: float) -> np.ndarray:
    """(n, 3) grid coordinates of 2D points: z = (layer + 1/2) cell."""
    P = np.asarray(P, dtype=np.float64).reshape(-1, 2)
    z = (np.broadcast_to(np.asarray(layers, dtype=np.float64), (len(P),)) + 0.5) * cell
    return np.ascontiguousarray(np.column_stack([P, z]))


@numba.njit(cache=True)
def _field_at(F, fgeo, x, y):
    """Bilinear value of raster F (rows south to north) at (x, y); fgeo = [x0, y0, dx, dy]."""
    ny, nx = F.shape
    if ny == 1 and nx == 1:
        return F[0, 0]
    fx = (x - fgeo[0]) / fgeo[2]
    fy = (y - fgeo[1]) / fgeo[3]
    if fx < 0.0:
        fx = 0.0
    if fy < 0.0:
        fy = 0.0
    if fx > nx - 1.0:
        fx = nx - 1.0
    if fy > ny - 1.0:
        fy = ny - 1.0
    ix = min(int(fx), nx - 2)
    iy = min(int(fy), ny - 2)
    ax = fx - ix
    ay = fy - iy
    v00 = F[iy, ix]
    v01 = F[iy, ix + 1]
    v10 = F[iy + 1, ix]
    v11 = F[iy + 1, ix + 1]
    if v00 == -np.inf or v01 == -np.inf or v10 == -np.inf or v11 == -np.inf:
        # nearest node inside a forbidden area, so the hard limit is not blurred
        vx = v00 if ax < 0.5 else v01
        if ay >= 0.5:
            vx = v10 if ax < 0.5 else v11
        return vx
    return (v00 * (1 - ax) + v01 * ax) * (1 - ay) + (v10 * (1 - ax) + v11 * ax) * ay


@numba.njit(cache=True)
def field_values(F, fgeo, P):
    """The per-position log factor raster at each of the (n, 2) points P (bilinear)."""
    out = np.empty(P.shape[0])
    for i in range(P.shape[0]):
        out[i] = _field_at(F, fgeo, P[i, 0], P[i, 1])
    return out


@numba.njit(cache=True)
def _clamp_cell(x, o, ih, lo, hi):
    c = math.floor((x - o) * ih)
    if c < lo:
        return lo
    if c > hi:
        return hi
    return np.int64(c)


@numba.njit(cache=True)
def _log_ratio(g, logH, invw, nb, F, fgeo, qx, qy, skip):
    """log prod_{s} prod_{y of type s within r_s of q, y != skip} h^{t,s}(d) + log-factor(q)   (Eq. 3.4).

    ``g`` is a layered grid (:func:`layered_grid`): type s's elements are in cell layer s, and
    points outside the bounds live in the edge cells (the grid's convention), so clamping the
    cell range never misses one.
    """
    lp = _field_at(F, fgeo, qx, qy)
    if lp == -np.inf:
        return lp
    ih = g.geom[1]
    o0 = g.origin[0]
    o1 = g.origin[1]
    lo0 = g.lim[0, 0]
    lo1 = g.lim[0, 1]
    lo2 = g.lim[0, 2]
    hi0 = g.lim[1, 0]
    hi1 = g.lim[1, 1]
    hi2 = g.lim[1, 2]
    s0 = g.lim[2, 0]
    s1 = g.lim[2, 1]
    s2 = g.lim[2, 2]
    pos = g.pos
    head = g.head
    nxt = g.nxt
    for s in range(nb.shape[0]):
        nbt = nb[s]
        if nbt == 0 or s > hi2:
            continue
        iw = invw[s]
        r = nbt / iw
        r2 = r * r
        eps = 1e-12 * (abs(qx) + abs(qy) + abs(o0) + abs(o1) + r)
        a0 = _clamp_cell(qx - r - eps, o0, ih, lo0, hi0)
        b0 = _clamp_cell(qx + r + eps, o0, ih, lo0, hi0)
        a1 = _clamp_cell(qy - r - eps, o1, ih, lo1, hi1)
        b1 = _clamp_cell(qy + r + eps, o1, ih, lo1, hi1)
        layer = (s - lo2) * s2
        for c0 in range(a0, b0 + 1):
            base = (c0 - lo0) * s0 + layer
            for c1 in range(a1, b1 + 1):
                j = head[base + (c1 - lo1) * s1]
                while j >= 0:
                    if j != skip:
                        dx = pos[j, 0] - qx
                        dy = pos[j, 1] - qy
                        d2 = dx * dx + dy * dy
                        if d2 < r2:
                            k = int(math.sqrt(d2) * iw)
                            if k < nbt:
                                lp += logH[s, k]
                                if lp == -np.inf:
                                    return lp
                    j = nxt[j]
    return lp


@numba.njit(cache=True)
def log_ratio_at(g, logH, invw, nb, F, fgeo, Q, skip):
    """log R_b (Eq. 3.4) at each query point Q (n, 2), ignoring grid id ``skip[i]`` for query i."""
    out = np.empty(Q.shape[0])
    for i in range(Q.shape[0]):
        out[i] = _log_ratio(g, logH, invw, nb, F, fgeo, Q[i, 0], Q[i, 1], skip[i])
    return out


@numba.njit(cache=True)
def init_valid(g, t, logH, invw, nb, F, fgeo, cand, n, out):
    """Algorithm 2's start: insert ``n`` elements of type t with f(X_0) > 0, one after the other.

    Each candidate position (uniform in D, in order) is kept if it violates no hard core with the
    elements already there (``log R_b > -inf``); when the candidates run out (a jammed zone), the
    remaining elements are inserted at the next candidates anyway and Metropolis-Hastings moves
    them out (leaving a forbidden position is always accepted). Writes the grid ids into ``out``
    and returns how many were placed validly.
    """
    pv = np.empty(3)
    pv[2] = (t + 0.5) / g.geom[1]
    k = 0
    c = 0
    valid = 0
    while k < n and c < cand.shape[0]:
        x = cand[c, 0]
        y = cand[c, 1]
        c += 1
        if _log_ratio(g, logH, invw, nb, F, fgeo, x, y, -1) == -np.inf:
            if cand.shape[0] - c > n - k:
                continue
        else:
            valid += 1
        pv[0] = x
        pv[1] = y
        out[k] = grid_insert(g, pv)
        k += 1
    return valid


@numba.njit(cache=True)
def _scan(g, t, logH, invw, nb, qx, qy, skip, sgn, dA, mark, stamp, touched, cnt):
    """One pass over the neighbours of q (all interacting types): ``(rep, att)``.

    ``rep`` is the sum of the negative ``log h`` (pairwise repulsion, ``-inf`` on a hard core:
    the pass then stops early), ``att`` the element's own attraction ``A`` at q: half the positive
    ``log h`` of its same-type neighbours plus the positive ``log h`` of the other types'
    (see :func:`mh_run`, Geyer saturation). With ``sgn`` = +1 / -1 each same-type neighbour j's
    attraction change ``+- log h^+ / 2`` (q arriving / leaving) is added to ``dA[j]`` and j is
    recorded once in ``touched[:cnt[0]]`` (``mark[j] == stamp``).
    """
    ih = g.geom[1]
    o0 = g.origin[0]
    o1 = g.origin[1]
    lo0 = g.lim[0, 0]
    lo1 = g.lim[0, 1]
    lo2 = g.lim[0, 2]
    hi0 = g.lim[1, 0]
    hi1 = g.lim[1, 1]
    hi2 = g.lim[1, 2]
    s0 = g.lim[2, 0]
    s1 = g.lim[2, 1]
    s2 = g.lim[2, 2]
    pos = g.pos
    head = g.head
    nxt = g.nxt
    rep = 0.0
    att = 0.0
    for s in range(nb.shape[0]):
        nbt = nb[s]
        if nbt == 0 or s > hi2:
            continue
        same = s == t
        iw = invw[s]
        r = nbt / iw
        r2 = r * r
        eps = 1e-12 * (abs(qx) + abs(qy) + abs(o0) + abs(o1) + r)
        a0 = _clamp_cell(qx - r - eps, o0, ih, lo0, hi0)
        b0 = _clamp_cell(qx + r + eps, o0, ih, lo0, hi0)
        a1 = _clamp_cell(qy - r - eps, o1, ih, lo1, hi1)
        b1 = _clamp_cell(qy + r + eps, o1, ih, lo1, hi1)
        layer = (s - lo2) * s2
        for c0 in range(a0, b0 + 1):
            base = (c0 - lo0) * s0 + layer
            for c1 in range(a1, b1 + 1):
                j = head[base + (c1 - lo1) * s1]
                while j >= 0:
                    if j != skip:
                        dx = pos[j, 0] - qx
                        dy = pos[j, 1] - qy
                        d2 = dx * dx + dy * dy
                        if d2 < r2:
                            k = int(math.sqrt(d2) * iw)
                            if k < nbt:
                                v = logH[s, k]
                                if v < 0.0:
                                    rep += v
                                    if rep == -np.inf:
                                        return rep, att
                                elif v > 0.0:
                                    if same:
                                        att += 0.5 * v
                                        if sgn != 0:
                                            if mark[j] != stamp:
                                                mark[j] = stamp
                                                touched[cnt[0]] = j
                                                cnt[0] += 1
                                            dA[j] += 0.5 * sgn * v
                                    else:
                                        att += v
                    j = nxt[j]
    return rep, att


@numba.njit(cache=True)
def _neighbour_terms(A, sat, dA, touched, n):
    """Change of the neighbours' saturated attraction: sum_j min(sat, A_j + dA_j) - min(sat, A_j)."""
    acc = 0.0
    for i in range(n):
        j = touched[i]
        a = A[j]
        acc += min(sat, a + dA[j]) - min(sat, a)
    return acc


@numba.njit(cache=True)
def _settle(A, dA, touched, n, apply):
    """Apply (accepted) or drop (refused) the neighbours' attraction changes; clear the scratch."""
    for i in range(n):
        j = touched[i]
        if apply:
            A[j] += dA[j]
        dA[j] = 0.0


@numba.njit(cache=True)
def attraction_init(g, t, logH, invw, nb, ids, A):
    """A[i] for every grid id i in ``ids`` (the elements of type t): see :func:`mh_run`."""
    dummy_f = np.zeros(1)
    dummy_i = np.zeros(1, dtype=np.int64)
    cnt = np.zeros(1, dtype=np.int64)
    for k in range(ids.shape[0]):
        i = ids[k]
        rep, att = _scan(g, t, logH, invw, nb, g.pos[i, 0], g.pos[i, 1], i, 0, dummy_f, dummy_i, -1, dummy_i, cnt)
        A[i] = att


def saturation_work(capacity: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Scratch arrays of :func:`mh_run` for a grid of ``capacity`` ids: (A, dA, mark, touched, counters)."""
    cap = int(capacity)
    return np.zeros(cap), np.zeros(cap), np.full(cap, -1, dtype=np.int64), np.zeros(cap, dtype=np.int64), np.zeros(2, dtype=np.int64)


@numba.njit(cache=True, nogil=True)  # nogil: the independent chains of a small type run in threads
def mh_run(g, t, logH, invw, nb, F, fgeo, mut, state, mode, log_beta_area, pick, accept, prop, box, sat, A, dA, mark, touched, ctr):
    """Run ``len(pick)`` Metropolis-Hastings proposals for type ``t`` (see the module docstring).

    Parameters
    ----------
    g : GridArrays
        A layered grid (:func:`layered_grid`) holding every element of the region (fixed and
        mutable); capacity reserved for births.
    t : int
        The type synthesised (its layer).
    logH : (n_types, B) float64
        ``log h^{t, s}`` per neighbour type s and bin; ``nb[s] = 0`` means no interaction.
    invw : (n_types,) float64
        1 / bin width per neighbour type.
    nb : (n_types,) int64
        Number of bins per neighbour type (radius ``nb[s] / invw[s]``).
    F, fgeo : raster of per-position log factors and its [x0, y0, dx, dy]
    mut : (cap,) int64
        Grid ids of the mutable elements in ``mut[:state[0]]``; births append, deaths swap-remove.
    state : (4,) int64
        [mutable count, births, deaths, moves] (updated).
    mode : int
        Proposal mode 0-4.
    log_beta_area : float
        ``log(beta |D|)`` for mode 1.
    pick, accept : (T,) float64 uniforms in [0, 1)
    prop : (T, 2) float64
        Positions uniform in D (modes 0-3) or displacement offsets (mode 4).
    box : (4,) float64
        [x0, x1, y0, y1] the displacement mode must stay in.
    sat : float
        Geyer saturation of the attraction (``inf``: the plain pairwise model).
    A, dA, mark, touched, ctr : arrays of :func:`saturation_work`
        ``A[i]`` is the attraction of the type-t element with grid id i (:func:`attraction_init`
        before the first call; kept up to date here).

    Notes
    -----
    Modes 0, 1 and 4 sample the saturated density (Geyer 1999's saturation process, read for
    lookup tables)::

        log f(X) = sum_{pairs} min(log h, 0) + sum_x min(sat, A(x)) + sum_x log-factor(x)
        A(x) = 1/2 sum_{y same type} max(log h(d), 0) + sum_{y lower type} max(log h(d), 0)

    which is the pairwise model of Eq. 3.3 while no element's attraction exceeds ``sat``
    (``sum_x A(x)`` counts each same-type pair once), and bounded by ``n sat``: a cluster cannot
    keep attracting (Ruelle-stable for any finite ``sat``). A move of u to v changes the terms
    of u and of the same-type neighbours of u and v: two passes of :func:`_scan` (Eq. 3.4's
    O(neighbours) cost). Modes 2 and 3 (the thesis's balanced ratios, no density) use the
    unsaturated product of Eq. 3.4.
    """
    pv = np.empty(3)
    pv[2] = (t + 0.5) / g.geom[1]  # the layer of type t
    cap = mut.shape[0]
    cnt = ctr[0:1]
    for step in range(pick.shape[0]):
        m = state[0]
        if mode == 3:
            if m == 0:
                continue
            k = min(int(pick[step] * m), m - 1)
            u = mut[k]
            vx = prop[step, 0]
            vy = prop[step, 1]
            lnew = _log_ratio(g, logH, invw, nb, F, fgeo, vx, vy, u)
            lold = _log_ratio(g, logH, invw, nb, F, fgeo, g.pos[u, 0], g.pos[u, 1], u)
            # balanced pair: R_d(u) * R_b(v) = max(0, 1 - e^lold) * min(1, e^lnew)   Eqs. 3.1-3.2
            rd = 1.0 - math.exp(lold) if lold < 0.0 else 0.0
            rb = math.exp(lnew) if lnew < 0.0 else 1.0
            if accept[step] < rd * rb:
                pv[0] = vx
                pv[1] = vy
                grid_move(g, u, pv)
                state[3] += 1
        elif mode == 0 or mode == 4:
            if m == 0:
                continue
            k = min(int(pick[step] * m), m - 1)
            u = mut[k]
            ux = g.pos[u, 0]
            uy = g.pos[u, 1]
            if mode == 4:
                vx = ux + prop[step, 0]
                vy = uy + prop[step, 1]
                if vx < box[0] or vx >= box[1] or vy < box[2] or vy >= box[3]:
                    continue
            else:
                vx = prop[step, 0]
                vy = prop[step, 1]
            fv = _field_at(F, fgeo, vx, vy)
            if fv == -np.inf:
                continue
            ctr[1] += 1
            stamp = ctr[1]
            cnt[0] = 0
            rv, av = _scan(g, t, logH, invw, nb, vx, vy, u, 1, dA, mark, stamp, touched, cnt)
            ok = False
            if rv != -np.inf:
                fu = _field_at(F, fgeo, ux, uy)
                ru, au = _scan(g, t, logH, invw, nb, ux, uy, u, -1, dA, mark, stamp, touched, cnt)
                if ru == -np.inf or fu == -np.inf:
                    ok = True  # leaving a forbidden position is always accepted
                else:
                    lr = fv + rv + min(sat, av) - fu - ru - min(sat, au) + _neighbour_terms(A, sat, dA, touched, cnt[0])
                    ok = lr >= 0.0 or accept[step] < math.exp(lr)
            _settle(A, dA, touched, cnt[0], ok)
            if ok:
                pv[0] = vx
                pv[1] = vy
                grid_move(g, u, pv)
                A[u] = av
                state[3] += 1
        else:
            if pick[step] < 0.5:  # birth
                if m >= cap:
                    continue
                vx = prop[step, 0]
                vy = prop[step, 1]
                if mode == 1:
                    fv = _field_at(F, fgeo, vx, vy)
                    if fv == -np.inf:
                        continue
                    ctr[1] += 1
                    stamp = ctr[1]
                    cnt[0] = 0
                    rv, av = _scan(g, t, logH, invw, nb, vx, vy, -1, 1, dA, mark, stamp, touched, cnt)
                    ok = False
                    if rv != -np.inf:
                        lr = fv + rv + min(sat, av) + _neighbour_terms(A, sat, dA, touched, cnt[0]) + log_beta_area - math.log(m + 1.0)
                        ok = lr >= 0.0 or accept[step] < math.exp(lr)
                    i = -1
                    if ok:
                        pv[0] = vx
                        pv[1] = vy
                        i = grid_insert(g, pv)
                    _settle(A, dA, touched, cnt[0], i >= 0)
                    if i < 0:
                        continue
                    A[i] = av
                else:
                    lnew = _log_ratio(g, logH, invw, nb, F, fgeo, vx, vy, -1)
                    if lnew == -np.inf:
                        continue
                    if not (lnew >= 0.0 or accept[step] < math.exp(lnew)):  # Eq. 3.1
                        continue
                    pv[0] = vx
                    pv[1] = vy
                    i = grid_insert(g, pv)
                    if i < 0:
                        continue
                mut[m] = i
                state[0] = m + 1
                state[1] += 1
            else:  # death
                if m == 0:
                    continue
                k = min(int((pick[step] - 0.5) * 2.0 * m), m - 1)
                u = mut[k]
                if mode == 1:
                    ctr[1] += 1
                    stamp = ctr[1]
                    cnt[0] = 0
                    fu = _field_at(F, fgeo, g.pos[u, 0], g.pos[u, 1])
                    ru, au = _scan(g, t, logH, invw, nb, g.pos[u, 0], g.pos[u, 1], u, -1, dA, mark, stamp, touched, cnt)
                    if ru == -np.inf or fu == -np.inf:
                        ok = True
                    else:
                        lr = math.log(m) - log_beta_area - (fu + ru + min(sat, au)) + _neighbour_terms(A, sat, dA, touched, cnt[0])
                        ok = lr >= 0.0 or accept[step] < math.exp(lr)
                    _settle(A, dA, touched, cnt[0], ok)
                else:
                    lold = _log_ratio(g, logH, invw, nb, F, fgeo, g.pos[u, 0], g.pos[u, 1], u)
                    ok = accept[step] < (1.0 - math.exp(lold) if lold < 0.0 else 0.0)  # Eq. 3.2
                if ok:
                    grid_remove(g, u)
                    mut[k] = mut[m - 1]
                    mut[m - 1] = u
                    state[0] = m - 1
                    state[2] += 1
    return state


@numba.njit(cache=True)
def neighbour_hist(g, Q, skip, invw, nb, inside, out):
    """out[s, k] += number of type-s elements with ``inside[id]`` at distance bin k of each query point Q[i] (id ``skip[i]`` ignored).

    The pair counts the convergence test of :func:`synthesis._run_type` turns into PCFs (Q = the
    synthesised elements, ``inside`` = the grid ids inside the synthesis zone).
    """
    ih = g.geom[1]
    o0 = g.origin[0]
    o1 = g.origin[1]
    lo0 = g.lim[0, 0]
    lo1 = g.lim[0, 1]
    lo2 = g.lim[0, 2]
    hi0 = g.lim[1, 0]
    hi1 = g.lim[1, 1]
    hi2 = g.lim[1, 2]
    s0 = g.lim[2, 0]
    s1 = g.lim[2, 1]
    s2 = g.lim[2, 2]
    pos = g.pos
    head = g.head
    nxt = g.nxt
    for i in range(Q.shape[0]):
        qx = Q[i, 0]
        qy = Q[i, 1]
        sk = skip[i]
        for s in range(nb.shape[0]):
            nbt = nb[s]
            if nbt == 0 or s > hi2:
                continue
            iw = invw[s]
            r = nbt / iw
            r2 = r * r
            eps = 1e-12 * (abs(qx) + abs(qy) + abs(o0) + abs(o1) + r)
            a0 = _clamp_cell(qx - r - eps, o0, ih, lo0, hi0)
            b0 = _clamp_cell(qx + r + eps, o0, ih, lo0, hi0)
            a1 = _clamp_cell(qy - r - eps, o1, ih, lo1, hi1)
            b1 = _clamp_cell(qy + r + eps, o1, ih, lo1, hi1)
            layer = (s - lo2) * s2
            for c0 in range(a0, b0 + 1):
                base = (c0 - lo0) * s0 + layer
                for c1 in range(a1, b1 + 1):
                    j = head[base + (c1 - lo1) * s1]
                    while j >= 0:
                        if j != sk and inside[j]:
                            dx = pos[j, 0] - qx
                            dy = pos[j, 1] - qy
                            d2 = dx * dx + dy * dy
                            if d2 < r2:
                                k = int(math.sqrt(d2) * iw)
                                if k < nbt:
                                    out[s, k] += 1.0
                        j = nxt[j]
    return out


@numba.njit(cache=True)
def _pair_delta(g, t, invw, nb, inside, rows, q, skip, sgn, delta, scratch):
    """delta[r, k] += sgn * (type-``rows[r]`` elements inside the zone in distance bin k of q (1, 2), id ``skip[0]`` ignored).

    A same-type pair counts twice (from both its ends), as in :func:`neighbour_hist`'s counts.
    """
    scratch[:, :] = 0.0
    neighbour_hist(g, q, skip, invw, nb, inside, scratch)
    B = delta.shape[1]
    for r in range(rows.shape[0]):
        s = rows[r]
        f = 2.0 * sgn if s == t else 1.0 * sgn
        for k in range(B):
            delta[r, k] += f * scratch[s, k]


@numba.njit(cache=True)
def _rows_error(cur, tgu, nuse):
    """Mean over the rows of the mean |smoothed PCF - target| over each row's used bins."""
    tot = 0.0
    for r in range(cur.shape[0]):
        acc = 0.0
        for i in range(nuse[r]):
            acc += abs(cur[r, i] - tgu[r, i])
        tot += acc / nuse[r]
    return tot / cur.shape[0]


@numba.njit(cache=True)
def _in_rings(edges, x, y):
    """Even-odd test of (x, y) against the ring edges (E, 4) [x0, y0, x1, y1] of a (multi)polygon with holes."""
    c = False
    for e in range(edges.shape[0]):
        ax = edges[e, 0]
        ay = edges[e, 1]
        bx = edges[e, 2]
        by = edges[e, 3]
        if (ay > y) != (by > y):
            if x < ax + (y - ay) * (bx - ax) / (by - ay):
                c = not c
    return c


@numba.njit(cache=True, nogil=True)
def descriptor_polish(g, t, logH, invw, nb, F, fgeo, ids, inside, rows, Mu, tgu, nuse, cur, noise, pick, prop, edges):
    """Greedy descent on the distance to the target PCFs: move an element to a uniform position when it brings them closer.

    The last stage of a small synthesis (:func:`synthesis._chain`). ``cur[r]`` (R, U) holds the
    smoothed PCF estimate of row r (neighbour type ``rows[r]``) at its ``nuse[r]`` used bins,
    ``Mu[r]`` (R, U, B) the linear map from pair counts per bin to it (estimator normalisation and
    smoothing, :class:`synthesis._DescriptorError`), ``tgu`` the smoothed targets. Each proposal
    moves element u (``pick[:, 0]`` uniform) either to a uniform position of the zone
    (``prop[:, :2]``) or, when ``pick[:, 1] < 1/2``, by the small offset ``prop[:, 2:4]`` (kept
    only if it stays inside the zone's ring ``edges`` (E, 4)): the uniform moves fill or empty
    whole neighbourhoods, the small ones adjust distances one bin at a time (a packed pattern
    takes almost none of the uniform ones). The moved element's pair counts change by the
    neighbours of v minus those of u (:func:`_pair_delta`); the move is kept if it lowers the
    distance and is allowed by the model (no hard core, no forbidden cell). The descent stops
    once the distance is down to ``noise``, what the estimator's own noise leaves in a pattern
    with the target PCFs (fitting below it would copy the exemplar's sampling noise). ``cur`` is
    updated in place; returns (moves, final distance).
    """
    R = cur.shape[0]
    B = Mu.shape[2]
    delta = np.zeros((R, B))
    scratch = np.zeros(logH.shape)
    q = np.empty((1, 2))
    sk = np.empty(1, dtype=np.int64)
    trial = np.empty_like(cur)
    pv = np.empty(3)
    pv[2] = (t + 0.5) / g.geom[1]
    e_cur = _rows_error(cur, tgu, nuse)
    moves = 0
    m = ids.shape[0]
    for step in range(pick.shape[0]):
        if m == 0 or e_cur <= noise:
            break
        u = ids[min(int(pick[step, 0] * m), m - 1)]
        if pick[step, 1] < 0.5:
            vx = g.pos[u, 0] + prop[step, 2]
            vy = g.pos[u, 1] + prop[step, 3]
            if not _in_rings(edges, vx, vy):
                continue
        else:
            vx = prop[step, 0]
            vy = prop[step, 1]
        if _log_ratio(g, logH, invw, nb, F, fgeo, vx, vy, u) == -np.inf:
            continue
        delta[:, :] = 0.0
        sk[0] = u
        q[0, 0] = g.pos[u, 0]
        q[0, 1] = g.pos[u, 1]
        _pair_delta(g, t, invw, nb, inside, rows, q, sk, -1.0, delta, scratch)
        q[0, 0] = vx
        q[0, 1] = vy
        _pair_delta(g, t, invw, nb, inside, rows, q, sk, 1.0, delta, scratch)
        trial[:, :] = cur
        for r in range(R):
            for k in range(B):
                dk = delta[r, k]
                if dk != 0.0:
                    for i in range(nuse[r]):
                        trial[r, i] += Mu[r, i, k] * dk
        e_new = _rows_error(trial, tgu, nuse)
        if e_new < e_cur:
            pv[0] = vx
            pv[1] = vy
            grid_move(g, u, pv)
            cur[:, :] = trial
            e_cur = e_new
            moves += 1
    return moves, e_cur
