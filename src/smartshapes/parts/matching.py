"""Matching cuts: Algorithm 1 (thesis 3.2.2.2), its dummy edges, and the replaceable subgraphs they enclose.

Two circuits ``dS1*`` in G1* and ``dS2*`` in G2* *match* when they have the same length and
their dual node types appear in the same order. Algorithm 1 grows two paths in parallel, one
in each dual graph, from every start pair ``(v1, v2)`` with ``t(v1) = t(v2)``: it extends both
only by type-matching neighbours and backtracks at the first mismatch (the *early mismatch
rejection*), and reports the pair when both paths close into cycles.

The thesis's pseudo-code returns at the first success; we need **all** matching cuts (the issue's
target: exactly the set a brute-force enumeration of typed cycles finds), so
:func:`matching_cycles` keeps going after each success and enumerates every pair once:

* C1 starts at its smallest dual node and is read in the direction whose second node is smaller
  than its last (each undirected cycle of G1* once); C2 is read in step with C1, so every
  alignment of C2 against C1 (rotation and reflection) is its own pair;
* a dual node may be entered through a dummy edge (distance two in G*); each use is one
  violation of that graph's ordering; the pair is kept when each cycle uses at most ``q``
  ("searching graphs with up to q violations", 3.2.2.2; ``q = 0, 1, 2``: exhaustive for every
  count up to ``q``; each pair records the counts of both cycles);
* a branch is cut when the remaining length cannot bring the path back to its start
  (graph distances in G* with its dummy edges: a valid lower bound).

The DFS runs in numba over CSR arrays (one :class:`_SearchGraph` per dual graph). :func:`brute_force_matching_cycles` is the reference:
networkx's ``simple_cycles(length_bound=L)`` on both dual graphs (with dummy edges), then every
pair of equal-length cycles compared under all alignments; the tests check that both give the
same set, and ``bench/parts_matching.py`` times both.

A matching pair of cycles is a *matching cut* (:class:`MatchingCut`) when, in each primal graph,
its edges separate a connected set S (every cut edge has exactly one end in S; S is a
connected component of G minus the cut edges), and the two sets face each other the same way:
the part inside S1 and the part inside S2 of each corresponding cut edge have the same type (so
re-connecting S2 where S1 was keeps every connection's type pair, and R holds). Substituting S1
and S2 (:mod:`.substitute`) must also not join two cut edges into one connection.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from collections.abc import Sequence
from typing import Any, Iterable, NamedTuple

import numba
import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, shortest_path

from smartshapes.errors import BadInput
from smartshapes.parts.dual_graph import DualGraph, dual_graph
from smartshapes.parts.shape_graph import ShapeGraph

__all__ = [
    "MatchingCut",
    "CutSearch",
    "matching_cycles",
    "brute_force_matching_cycles",
    "brute_force_matching_cuts",
    "cut_sides",
    "cut_cycles",
    "matching_cuts",
    "DEFAULT_MAX_LENGTH",
]

DEFAULT_MAX_LENGTH = 8
_DIST_LIMIT = 6000  # dual graphs larger than this skip the distance pruning (memory)


# --- the depth-first search (Algorithm 1, all solutions) ------------------------------------------
@numba.njit(cache=True, nogil=True)
def _edge_flag(indptr, indices, flags, a, b):  # pragma: no cover - compiled
    """Flag (0 real, 1 dummy) of edge a-b, -1 when absent (binary search in a's sorted row)."""
    lo, hi = indptr[a], indptr[a + 1]
    while lo < hi:
        mid = (lo + hi) // 2
        v = indices[mid]
        if v == b:
            return flags[mid]
        if v < b:
            lo = mid + 1
        else:
            hi = mid
    return -1


@numba.njit(cache=True, nogil=True)
def _start_dist_layers(ip, ix, fl, s, n, q):  # pragma: no cover - compiled
    """``d[k, x]``: fewest dual edges from x back to s using at most k dummy edges, through nodes > s.

    BFS over (node, dummies used) states; the DFS prunes a path whose remaining length cannot
    bring it home within its remaining dummy budget.
    """
    INF = 32000
    lay = np.full((q + 1, n), INF, dtype=np.int64)
    queue = np.empty((q + 1) * n, dtype=np.int64)
    lay[0, s] = 0
    queue[0] = s
    head, tail = 0, 1
    while head < tail:
        st = queue[head]
        head += 1
        k = st // n
        v = st - k * n
        for p in range(ip[v], ip[v + 1]):
            w = ix[p]
            k2 = k + fl[p]
            if k2 > q or w <= s:
                continue
            if lay[k2, w] == INF:
                lay[k2, w] = lay[k, v] + 1
                queue[tail] = k2 * n + w
                tail += 1
    d = np.empty((q + 1, n), dtype=np.int64)
    for x in range(n):
        best = INF
        for k in range(q + 1):
            if lay[k, x] < best:
                best = lay[k, x]
            d[k, x] = best
    return d


@numba.njit(cache=True, nogil=True)
def _colour_edge(e, branch, edges, col, pip, pix, pie, on, newly, pending):  # pragma: no cover - compiled
    """Add primal edge e to a cut's 2-colouring; returns (ok, pending', n_new) with newly filled.

    Every cut edge joins the two sides (its ends get different colours); a connection between
    differently coloured parts that is not yet in the cut is *pending*: it must join it later.
    """
    u = edges[e, 0]
    v = edges[e, 1]
    cu = col[u]
    cv = col[v]
    nn = 0
    if cu >= 0 and cv >= 0:
        if cu == cv:
            return False, pending, 0
        return True, pending - 1, 0
    if cu < 0 and cv < 0:
        col[u] = branch
        col[v] = 1 - branch
        newly[0] = u
        newly[1] = v
        nn = 2
    elif cu < 0:
        col[u] = 1 - cv
        newly[0] = u
        nn = 1
    else:
        col[v] = 1 - cu
        newly[0] = v
        nn = 1
    for k in range(nn):
        a = newly[k]
        for p in range(pip[a], pip[a + 1]):
            w = pix[p]
            f = pie[p]
            if f == e or on[f]:
                continue
            if col[w] >= 0 and col[w] != col[a]:
                if nn == 2 and w == newly[1 - k]:
                    continue  # the other new end: counted once, below
                pending += 1
    if nn == 2:
        # a connection u-v other than e cannot exist (simple graph); nothing to add
        pass
    return True, pending, nn


class _SearchGraph(NamedTuple):
    """One dual graph G* packed for the numba search kernels (CSR arrays, int64).

    ``indptr (n+1,), indices (2m,), flags (2m,)``: the dual adjacency with its dummy edges (flag 0
    real, 1 dummy, rows sorted); ``types (n,)``: the dual node type codes (type pairs of the cut
    connection, the same vocabulary in both graphs). The primal side, for the cut-aware pruning:
    ``edges (n, 2)`` the two parts of each dual node (a connection of G), ``part_indptr (p+1,),
    part_indices, part_edges``: the primal adjacency (neighbour part, connection = dual node) and
    ``part_types (p,)`` the part type codes.
    """

    indptr: np.ndarray
    indices: np.ndarray
    flags: np.ndarray
    types: np.ndarray
    edges: np.ndarray
    part_indptr: np.ndarray
    part_indices: np.ndarray
    part_edges: np.ndarray
    part_types: np.ndarray


# The small helpers of the lockstep search take the arrays themselves, not a packed graph, and are
# inlined (numba IR): helpers taking the _SearchGraph (or a tuple of the walk's arrays) made _dfs
# 2-3x slower (every tuple field read in the loops is a reference count), and LLVM's own
# inlining of plain njit helpers about 1.3x slower. _colour_edge stays a call (as before).
@numba.njit(cache=True, nogil=True, inline="always")
def _uncolour(col, new, nnew, k):  # pragma: no cover - compiled
    """Undo the colouring made when depth k was pushed."""
    for j in range(nnew[k]):
        col[new[k, j]] = -1


@numba.njit(cache=True, nogil=True, inline="always")
def _side_type(E, col, pt, e):  # pragma: no cover - compiled
    """Type code of the colour-0 part of dual node e (the part on side S of that cut edge)."""
    a0 = E[e, 0] if col[E[e, 0]] == 0 else E[e, 1]
    return pt[a0]


@numba.njit(cache=True, nogil=True, inline="always")
def _has_coloured_end(E, col, e):  # pragma: no cover - compiled
    """A part of dual node e is coloured already (then its second colouring branch changes nothing)."""
    return col[E[e, 0]] >= 0 or col[E[e, 1]] >= 0


@numba.njit(cache=True, nogil=True, inline="always")
def _closing_violations(ip, ix, fl, viol, x, s, L, q):  # pragma: no cover - compiled
    """Dummy edges of the cycle of length L closed by the edge x - s (its start); -1 when absent or over q."""
    c = _edge_flag(ip, ix, fl, x, s)
    if c < 0 or viol[L] + c > q:
        return -1
    return viol[L] + c


@numba.njit(cache=True, nogil=True, inline="always")
def _same_path(p1, p2, L):  # pragma: no cover - compiled
    for k in range(L):
        if p1[k] != p2[k]:
            return False
    return True


@numba.njit(cache=True, nogil=True)
def _grow(res1, res2, lens, viols, count, cap):  # pragma: no cover - compiled
    """The result arrays with room for ``cap`` rows, the first ``count`` kept."""
    maxlen = res1.shape[1]
    nr1 = np.empty((cap, maxlen), dtype=np.int64)
    nr2 = np.empty((cap, maxlen), dtype=np.int64)
    nl = np.empty(cap, dtype=np.int64)
    nv = np.empty((cap, 2), dtype=np.int64)
    nr1[:count] = res1[:count]
    nr2[:count] = res2[:count]
    nl[:count] = lens[:count]
    nv[:count] = viols[:count]
    return nr1, nr2, nl, nv


@numba.njit(cache=True)
def _dfs(G1, G2, dist2, use_dist, maxlen, q, same, max_results, prune):  # pragma: no cover - compiled
    """Algorithm 1 (3.2.2.2), every solution: two paths grown in lockstep in G1* and G2* (:class:`_SearchGraph`).

    ``dist2 (n2, n2)`` int16: distances in G2* (used when ``use_dist``); see :func:`matching_cycles`
    for the other parameters. Per path and depth: ``path, pos`` (the dual node and the next CSR
    slot to try), ``viol`` (dummy edges used), ``pend`` (connections between the two sides still
    missing from the cut), ``new, nnew`` (the parts coloured at that depth, undone on pop); ``col``
    the 2-colouring of the parts, ``on`` the dual nodes on the path. Returns ``(c1 (K, maxlen),
    c2 (K, maxlen), lengths (K,), violations (K, 2), truncated)``; rows valid up to their length.
    """
    ip1, ix1, fl1, t1, E1, pip1, pix1, pie1, pt1 = G1
    ip2, ix2, fl2, t2, E2, pip2, pix2, pie2, pt2 = G2
    n1 = ip1.shape[0] - 1
    n2 = ip2.shape[0] - 1
    np1 = pip1.shape[0] - 1
    np2 = pip2.shape[0] - 1
    cap = 1024
    res1 = np.empty((cap, maxlen), dtype=np.int64)
    res2 = np.empty((cap, maxlen), dtype=np.int64)
    lens = np.empty(cap, dtype=np.int64)
    viols = np.empty((cap, 2), dtype=np.int64)
    count = 0
    truncated = False
    path1 = np.empty(maxlen, dtype=np.int64)
    path2 = np.empty(maxlen, dtype=np.int64)
    pos1 = np.empty(maxlen, dtype=np.int64)
    pos2 = np.empty(maxlen, dtype=np.int64)
    brs = np.zeros(maxlen, dtype=np.int64)  # per depth: the next colouring branch of the pair
    viol = np.zeros(maxlen + 1, dtype=np.int64)  # dummy edges used in G1*
    vio2 = np.zeros(maxlen + 1, dtype=np.int64)  # ... and in G2*
    pend1 = np.zeros(maxlen + 1, dtype=np.int64)
    pend2 = np.zeros(maxlen + 1, dtype=np.int64)
    new1 = np.full((maxlen + 1, 2), -1, dtype=np.int64)
    new2 = np.full((maxlen + 1, 2), -1, dtype=np.int64)
    nnew1 = np.zeros(maxlen + 1, dtype=np.int64)
    nnew2 = np.zeros(maxlen + 1, dtype=np.int64)
    col1 = np.full(max(np1, 1), -1, dtype=np.int64)
    col2 = np.full(max(np2, 1), -1, dtype=np.int64)
    on1 = np.zeros(n1, dtype=np.bool_)
    on2 = np.zeros(n2, dtype=np.bool_)
    tmp = np.empty(2, dtype=np.int64)
    for s1 in range(n1):
        if truncated:
            break
        dist1 = _start_dist_layers(ip1, ix1, fl1, s1, n1, q)
        for s2 in range(n2):
            if truncated:
                break
            if t2[s2] != t1[s1]:
                continue
            for b2 in range(2 if prune else 1):
                if truncated:
                    break
                # the first cut edge: colour G1's with branch 0 (a global flip changes nothing),
                # G2's both ways; its colour-0 ends must have the same type (orientation)
                if prune:
                    ok, pa, na = _colour_edge(s1, 0, E1, col1, pip1, pix1, pie1, on1, tmp, 0)
                    new1[1, 0] = tmp[0]
                    new1[1, 1] = tmp[1]
                    nnew1[1] = na
                    ok2, pb, nb = _colour_edge(s2, b2, E2, col2, pip2, pix2, pie2, on2, tmp, 0)
                    new2[1, 0] = tmp[0]
                    new2[1, 1] = tmp[1]
                    nnew2[1] = nb
                    if _side_type(E1, col1, pt1, s1) != _side_type(E2, col2, pt2, s2) or pa > maxlen - 1 or pb > maxlen - 1:
                        _uncolour(col1, new1, nnew1, 1)
                        _uncolour(col2, new2, nnew2, 1)
                        continue
                    pend1[1] = pa
                    pend2[1] = pb
                path1[0] = s1
                path2[0] = s2
                on1[s1] = True
                on2[s2] = True
                viol[1] = 0
                vio2[1] = 0
                pos1[0] = ip1[s1]
                pos2[0] = ip2[s2]
                brs[0] = 0
                L = 1
                while L > 0:
                    a = path1[L - 1]
                    b = path2[L - 1]
                    advanced = False
                    while pos1[L - 1] < ip1[a + 1]:
                        p = pos1[L - 1]
                        x = ix1[p]
                        dx = fl1[p]
                        if x <= s1 or on1[x] or viol[L] + dx > q or dist1[q - viol[L] - dx, x] > maxlen - L:
                            pos1[L - 1] += 1
                            pos2[L - 1] = ip2[b]
                            brs[L - 1] = 0
                            continue
                        tx = t1[x]
                        while pos2[L - 1] < ip2[b + 1]:
                            r = pos2[L - 1]
                            y = ix2[r]
                            dy = fl2[r]
                            if on2[y] or t2[y] != tx or vio2[L] + dy > q or (use_dist and dist2[y, s2] > maxlen - L):
                                pos2[L - 1] += 1
                                brs[L - 1] = 0
                                continue
                            while brs[L - 1] < (4 if prune else 1):
                                br = brs[L - 1]
                                brs[L - 1] += 1
                                bx = br & 1
                                by = br >> 1
                                if prune:
                                    # a branch only matters when both ends are still uncoloured
                                    if (bx == 1 and _has_coloured_end(E1, col1, x)) or (by == 1 and _has_coloured_end(E2, col2, y)):
                                        continue
                                    ok, pa, na = _colour_edge(x, bx, E1, col1, pip1, pix1, pie1, on1, tmp, pend1[L])
                                    new1[L + 1, 0] = tmp[0]
                                    new1[L + 1, 1] = tmp[1]
                                    nnew1[L + 1] = na  # 0 when not ok
                                    if not ok:
                                        continue
                                    ok, pb, nb = _colour_edge(y, by, E2, col2, pip2, pix2, pie2, on2, tmp, pend2[L])
                                    new2[L + 1, 0] = tmp[0]
                                    new2[L + 1, 1] = tmp[1]
                                    nnew2[L + 1] = nb
                                    # the colour-0 sides must have the same type, and the pending
                                    # connections must fit in the remaining length
                                    if not (
                                        ok
                                        and _side_type(E1, col1, pt1, x) == _side_type(E2, col2, pt2, y)
                                        and pa <= maxlen - L - 1
                                        and pb <= maxlen - L - 1
                                    ):
                                        _uncolour(col1, new1, nnew1, L + 1)
                                        _uncolour(col2, new2, nnew2, L + 1)
                                        continue
                                    pend1[L + 1] = pa
                                    pend2[L + 1] = pb
                                path1[L] = x
                                path2[L] = y
                                on1[x] = True
                                on2[y] = True
                                viol[L + 1] = viol[L] + dx
                                vio2[L + 1] = vio2[L] + dy
                                L += 1
                                if L >= 3 and path1[1] < path1[L - 1] and (not prune or (pend1[L] == 0 and pend2[L] == 0)):
                                    v1 = _closing_violations(ip1, ix1, fl1, viol, x, s1, L, q)
                                    v2 = _closing_violations(ip2, ix2, fl2, vio2, y, s2, L, q) if v1 >= 0 else -1
                                    if v2 >= 0 and not (same and _same_path(path1, path2, L)):
                                        if count == cap:
                                            cap *= 2
                                            res1, res2, lens, viols = _grow(res1, res2, lens, viols, count, cap)
                                        res1[count, :L] = path1[:L]
                                        res2[count, :L] = path2[:L]
                                        lens[count] = L
                                        viols[count, 0] = v1
                                        viols[count, 1] = v2
                                        count += 1
                                        if count >= max_results:
                                            truncated = True
                                if L < maxlen and not truncated:
                                    pos1[L - 1] = ip1[x]
                                    pos2[L - 1] = ip2[y]
                                    brs[L - 1] = 0
                                    advanced = True
                                    break
                                # undo the push
                                L -= 1
                                on1[x] = False
                                on2[y] = False
                                if prune:
                                    _uncolour(col1, new1, nnew1, L + 1)
                                    _uncolour(col2, new2, nnew2, L + 1)
                                if truncated:
                                    break
                            if advanced or truncated:
                                break
                            pos2[L - 1] += 1
                            brs[L - 1] = 0
                        if advanced or truncated:
                            break
                        pos1[L - 1] += 1
                        pos2[L - 1] = ip2[b]
                        brs[L - 1] = 0
                    if truncated:  # pop the whole path
                        while L > 0:
                            L -= 1
                            on1[path1[L]] = False
                            on2[path2[L]] = False
                            if prune:
                                _uncolour(col1, new1, nnew1, L + 1)
                                _uncolour(col2, new2, nnew2, L + 1)
                        break
                    if not advanced:  # pop the last node
                        L -= 1
                        on1[path1[L]] = False
                        on2[path2[L]] = False
                        if prune:
                            _uncolour(col1, new1, nnew1, L + 1)
                            _uncolour(col2, new2, nnew2, L + 1)
    return res1[:count], res2[:count], lens[:count], viols[:count], truncated


@numba.njit(cache=True, nogil=True)
def _separates(E, n, on, path, L, parent):  # pragma: no cover - compiled
    """True when the path's primal edges separate a side S (see :func:`cut_sides`): union-find on the rest."""
    m = E.shape[0]
    for v in range(n):
        parent[v] = v
    for e in range(m):
        if not on[e]:
            a = E[e, 0]
            while parent[a] != a:
                parent[a] = parent[parent[a]]
                a = parent[a]
            b = E[e, 1]
            while parent[b] != b:
                parent[b] = parent[parent[b]]
                b = parent[b]
            if a != b:
                parent[a] = b
    c0 = -1
    c1 = -1
    ok0 = True
    ok1 = True
    for i in range(L):
        e = path[i]
        a = E[e, 0]
        while parent[a] != a:
            a = parent[a]
        b = E[e, 1]
        while parent[b] != b:
            b = parent[b]
        if a == b:
            return False
        if i == 0:
            c0 = a
            c1 = b
        else:
            if c0 != a and c0 != b:
                ok0 = False
            if c1 != a and c1 != b:
                ok1 = False
            if not ok0 and not ok1:
                return False
    return ok0 or ok1


@numba.njit(cache=True, nogil=True)
def _cut_cycles(ip, ix, fl, maxlen, q, E, pip, pix, pie, s_first, s_step, only_cuts):  # pragma: no cover - compiled
    """Every cut-like cycle of one dual graph (length <= maxlen, <= q dummy edges), once per colouring.

    The single-graph half of the join search: the DFS of :func:`_dfs` with its colouring test,
    on one graph. Cycles start at their smallest node, second node < last. With ``only_cuts``
    a closed cycle is kept only if its edges separate a side (union-find at closure).
    Returns ``(cycles (K, maxlen), lengths (K,), violations (K,))``.
    """
    n = ip.shape[0] - 1
    npr = pip.shape[0] - 1
    cap = 1024
    res = np.empty((cap, maxlen), dtype=np.int64)
    lens = np.empty(cap, dtype=np.int64)
    viols = np.empty(cap, dtype=np.int64)
    count = 0
    path = np.empty(maxlen, dtype=np.int64)
    pos = np.empty(maxlen, dtype=np.int64)
    brs = np.zeros(maxlen, dtype=np.int64)
    viol = np.zeros(maxlen + 1, dtype=np.int64)
    pend = np.zeros(maxlen + 1, dtype=np.int64)
    newv = np.full((maxlen + 1, 2), -1, dtype=np.int64)
    nnew = np.zeros(maxlen + 1, dtype=np.int64)
    col = np.full(max(npr, 1), -1, dtype=np.int64)
    on = np.zeros(n, dtype=np.bool_)
    tmp = np.empty(2, dtype=np.int64)
    parent = np.empty(max(npr, 1), dtype=np.int64)
    for s in range(s_first, n, s_step):
        dist = _start_dist_layers(ip, ix, fl, s, n, q)
        ok, pa, na = _colour_edge(s, 0, E, col, pip, pix, pie, on, tmp, 0)
        newv[1, 0] = tmp[0]
        newv[1, 1] = tmp[1]
        nnew[1] = na
        pend[1] = pa
        path[0] = s
        on[s] = True
        pos[0] = ip[s]
        brs[0] = 0
        viol[1] = 0
        L = 1
        while L > 0:
            a = path[L - 1]
            advanced = False
            while pos[L - 1] < ip[a + 1]:
                p = pos[L - 1]
                x = ix[p]
                dx = fl[p]
                if x <= s or on[x] or viol[L] + dx > q or dist[q - viol[L] - dx, x] > maxlen - L:
                    pos[L - 1] += 1
                    brs[L - 1] = 0
                    continue
                while brs[L - 1] < 2:
                    bx = brs[L - 1]
                    brs[L - 1] += 1
                    if bx == 1 and (col[E[x, 0]] >= 0 or col[E[x, 1]] >= 0):
                        continue
                    ok, pa, na = _colour_edge(x, bx, E, col, pip, pix, pie, on, tmp, pend[L])
                    newv[L + 1, 0] = tmp[0]
                    newv[L + 1, 1] = tmp[1]
                    nnew[L + 1] = na if ok else 0
                    if not ok or pa > maxlen - L - 1:
                        for k in range(nnew[L + 1]):
                            col[newv[L + 1, k]] = -1
                        continue
                    pend[L + 1] = pa
                    path[L] = x
                    on[x] = True
                    viol[L + 1] = viol[L] + dx
                    L += 1
                    if L >= 3 and path[1] < path[L - 1] and pend[L] == 0:
                        c = _edge_flag(ip, ix, fl, x, s)
                        if c >= 0 and viol[L] + c <= q and (not only_cuts or _separates(E, npr, on, path, L, parent)):
                            if count == cap:
                                cap *= 2
                                nr = np.empty((cap, maxlen), dtype=np.int64)
                                nl = np.empty(cap, dtype=np.int64)
                                nv = np.empty(cap, dtype=np.int64)
                                nr[:count] = res[:count]
                                nl[:count] = lens[:count]
                                nv[:count] = viols[:count]
                                res, lens, viols = nr, nl, nv
                            res[count, :L] = path[:L]
                            res[count, L:] = -1
                            lens[count] = L
                            viols[count] = viol[L] + c
                            count += 1
                    if L < maxlen:
                        pos[L - 1] = ip[x]
                        brs[L - 1] = 0
                        advanced = True
                        break
                    L -= 1
                    on[x] = False
                    for k in range(nnew[L + 1]):
                        col[newv[L + 1, k]] = -1
                if advanced:
                    break
                pos[L - 1] += 1
                brs[L - 1] = 0
            if not advanced:
                L -= 1
                on[path[L]] = False
                for k in range(nnew[L + 1]):
                    col[newv[L + 1, k]] = -1
    return res[:count], lens[:count], viols[:count]


def _primal_csr(edges: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Primal adjacency ``(indptr, neighbour, edge index)``."""
    m = len(edges)
    r = np.concatenate([edges[:, 0], edges[:, 1]])
    c = np.concatenate([edges[:, 1], edges[:, 0]])
    e = np.concatenate([np.arange(m), np.arange(m)])
    order = np.lexsort((c, r))
    ip = np.zeros(n + 1, dtype=np.int64)
    np.add.at(ip, r + 1, 1)
    return np.cumsum(ip), c[order].astype(np.int64), e[order].astype(np.int64)


def _type_codes(*duals: DualGraph) -> list[np.ndarray]:
    vocab: dict[tuple[str, str], int] = {}
    out = []
    for D in duals:
        out.append(np.array([vocab.setdefault(t, len(vocab)) for t in D.type_pairs], dtype=np.int64))
    return out


def _distances(D: DualGraph, with_dummy: bool) -> np.ndarray:
    m = D.n
    ip, ix, fl = D.csr(with_dummy=with_dummy)
    A = sp.csr_matrix((np.ones(len(ix)), ix, ip), shape=(m, m))
    dist = shortest_path(A, method="D", unweighted=True, directed=False)
    dist[~np.isfinite(dist)] = 32000
    return dist.astype(np.int16)


@dataclass
class _Prepared:
    D: DualGraph
    csr: tuple[np.ndarray, np.ndarray, np.ndarray]
    dist: np.ndarray | None


def _prepare(D: DualGraph, q: int) -> _Prepared:
    ip, ix, fl = D.csr(with_dummy=q > 0)
    dist = _distances(D, q > 0) if 0 < D.n <= _DIST_LIMIT else None
    return _Prepared(D, (ip, ix, fl.astype(np.int64)), dist)


def matching_cycles(
    D1: DualGraph,
    D2: DualGraph,
    *,
    max_length: int = DEFAULT_MAX_LENGTH,
    q: int = 0,
    same: bool = False,
    prune: bool = True,
    max_results: int = 2_000_000,
    _prepared: tuple[_Prepared, _Prepared] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]:
    """All aligned pairs of type-matching cycles of G1* and G2* (Algorithm 1, every solution).

    Parameters
    ----------
    D1, D2 : DualGraph
    max_length : int
        Longest cycle (number of dual nodes = cut edges), at least 3.
    q : int
        Most dummy edges (ordering violations) each cycle may use.
    same : bool
        D1 and D2 are the same graph (in-object search): the pair of a cycle with itself under
        the identity alignment is left out.
    prune : bool
        Cut-aware pruning (default): besides the type test of Algorithm 1, the DFS 2-colours the
        primal parts along each path (a cut edge joins the two sides; two consecutive cut edges
        share a part) and rejects a path as soon as (a) a cut edge would join two parts already
        on the same side, (b) more connections between the two sides are still missing from the
        path than the remaining length allows (every such connection must be cut), or (c) the
        parts on one side in G1 and in G2 differ in type (S2 could not be re-connected where S1
        was). A path closes only when no such connection is missing. All three are necessary
        conditions of a matching cut, so no cut is lost; ``prune=False`` gives every typed cycle
        pair (Algorithm 1 alone), which :func:`brute_force_matching_cycles` reproduces.
    max_results : int
        Stop after this many pairs (the flag says so).

    Returns
    -------
    c1, c2 : (K, max_length) int arrays
        Dual node sequences (row k valid up to ``lengths[k]``); ``c2[k, i]`` corresponds to ``c1[k, i]``.
    lengths : (K,) int array
    violations : (K, 2) int array
        Dummy edges used by C1 and by C2.
    truncated : bool
    """
    if not isinstance(max_length, (int, np.integer)) or max_length < 3:
        raise BadInput(f"max_length must be an integer >= 3 (a cut has at least 3 edges), got {max_length!r}")
    if not isinstance(q, (int, np.integer)) or q < 0:
        raise BadInput(f"q (allowed ordering violations) must be an integer >= 0, got {q!r}")
    if D1.n == 0 or D2.n == 0:
        z = np.zeros((0, max_length), np.int64)
        return z, z.copy(), np.zeros(0, np.int64), np.zeros((0, 2), np.int64), False
    P1, P2 = _prepared if _prepared is not None else (_prepare(D1, q), _prepare(D2, q) if not same else None)
    if P2 is None:
        P2 = P1
    t1, t2 = _type_codes(D1, D2)
    vocab: dict[str, int] = {}
    pt1 = np.array([vocab.setdefault(t, len(vocab)) for t in D1.node_types], dtype=np.int64)
    pt2 = np.array([vocab.setdefault(t, len(vocab)) for t in D2.node_types], dtype=np.int64)
    use_dist = P2.dist is not None
    d2 = P2.dist if use_dist else np.zeros((1, 1), np.int16)
    E1 = np.ascontiguousarray(D1.primal, dtype=np.int64)
    E2 = np.ascontiguousarray(D2.primal, dtype=np.int64)
    G1 = _SearchGraph(*P1.csr, t1, E1, *_primal_csr(E1, len(pt1)), pt1)
    G2 = _SearchGraph(*P2.csr, t2, E2, *_primal_csr(E2, len(pt2)), pt2)
    c1, c2, lens, viols, truncated = _dfs(G1, G2, d2, use_dist, int(max_length), int(q), bool(same), int(max_results), bool(prune))
    if prune and len(lens):
        # two colourings of the same pair of cycles may both succeed: keep each pair once
        key = np.concatenate(
            [c1 * (np.arange(c1.shape[1])[None, :] < lens[:, None]), c2 * (np.arange(c2.shape[1])[None, :] < lens[:, None]), lens[:, None]], axis=1
        )
        _, first = np.unique(key, axis=0, return_index=True)
        first = np.sort(first)
        c1, c2, lens, viols = c1[first], c2[first], lens[first], viols[first]
    return c1, c2, lens, viols, truncated


def _canonical(cycle: list[int]) -> tuple[int, int]:
    """``(rotation, direction)`` putting a cycle at its minimum, second node < last."""
    L = len(cycle)
    k = int(np.argmin(cycle))
    fwd = cycle[(k + 1) % L] < cycle[(k - 1) % L]
    return k, 1 if fwd else -1


def brute_force_matching_cycles(
    D1: DualGraph, D2: DualGraph, *, max_length: int = DEFAULT_MAX_LENGTH, q: int = 0, same: bool = False, deadline: float | None = None
) -> set[tuple[tuple[int, ...], tuple[int, ...], int, int]]:
    """Reference enumeration: every typed cycle of each dual graph (networkx), then matched.

    Returns the set of ``(C1, C2, v1, v2)`` (dummy edges of each) in the canonical form
    :func:`matching_cycles` uses (C1 from its minimum, second node < last; C2 aligned). ``deadline``
    (``time.perf_counter()`` value) raises ``TimeoutError`` when passed.
    """
    import networkx as nx

    def cycles(D: DualGraph) -> list[tuple[list[int], int]]:
        G = D.to_networkx(with_dummy=q > 0)
        out = []
        for c in nx.simple_cycles(G, length_bound=max_length):
            if deadline is not None and time.perf_counter() > deadline:
                raise TimeoutError("brute force ran out of time")
            if len(c) < 3:
                continue
            v = sum(G.edges[c[i], c[(i + 1) % len(c)]]["dummy"] for i in range(len(c)))
            if v <= q:
                out.append((c, v))
        return out

    T1 = D1.type_pairs
    T2 = D2.type_pairs
    cyc1 = cycles(D1)
    cyc2 = cyc1 if same else cycles(D2)
    # every alignment of every C2, keyed by its type sequence
    table: dict[tuple, list[tuple[tuple[int, ...], int]]] = {}
    for c, v in cyc2:
        L = len(c)
        for k in range(L):
            for s in (1, -1):
                seq = tuple(c[(k + s * i) % L] for i in range(L))
                table.setdefault(tuple(T2[x] for x in seq), []).append((seq, v))
    out = set()
    for c, v in cyc1:
        if deadline is not None and time.perf_counter() > deadline:
            raise TimeoutError("brute force ran out of time")
        L = len(c)
        k, s = _canonical(c)
        seq1 = tuple(c[(k + s * i) % L] for i in range(L))
        for seq2, v2 in table.get(tuple(T1[x] for x in seq1), []):
            if not (same and seq1 == seq2):
                out.add((seq1, seq2, v, v2))
    return out


def brute_force_matching_cuts(
    g1: ShapeGraph, g2: ShapeGraph | None = None, *, q: int = 0, max_length: int = DEFAULT_MAX_LENGTH, deadline: float | None = None
) -> set[tuple]:
    """Reference cut set: brute-force typed cycles, then the cut rules of :func:`matching_cuts` in plain networkx.

    Independent of the numba search (sides by ``networkx.connected_components``). Returns the
    set of :meth:`MatchingCut.key` tuples. ``deadline`` (``time.perf_counter()`` value) raises
    ``TimeoutError``. Exponential: for tests and benchmarks on small graphs.
    """
    import networkx as nx

    same = g2 is None
    g2 = g1 if g2 is None else g2
    D1 = dual_graph(g1)
    D2 = D1 if same else dual_graph(g2)
    pairs = brute_force_matching_cycles(D1, D2, max_length=max_length, q=q, same=same, deadline=deadline)
    cache: dict[tuple[int, frozenset], list[frozenset]] = {}

    def sides(g: ShapeGraph, cut: tuple[int, ...]) -> list[frozenset]:
        key = (id(g), frozenset(cut))
        if key not in cache:
            G = g.to_networkx()
            G.remove_edges_from([tuple(g.edges[k]) for k in cut])
            cache[key] = [frozenset(c) for c in nx.connected_components(G) if all((g.edges[k][0] in c) != (g.edges[k][1] in c) for k in cut)]
        return cache[key]

    def orient(g: ShapeGraph, cut: tuple[int, ...], S: frozenset) -> tuple[list[int], list[int]]:
        ins = [int(a) if a in S else int(b) for a, b in (g.edges[k] for k in cut)]
        outs = [int(b) if a in S else int(a) for a, b in (g.edges[k] for k in cut)]
        return ins, outs

    keys = set()
    for c1, c2, _, _ in pairs:
        if deadline is not None and time.perf_counter() > deadline:
            raise TimeoutError("brute force ran out of time")
        combos = []
        for S1 in sides(g1, c1):
            i1, o1 = orient(g1, c1, S1)
            for S2 in sides(g2, c2):
                i2, o2 = orient(g2, c2, S2)
                if [g1.types[x] for x in i1] != [g2.types[x] for x in i2]:
                    continue
                if same and S1 == S2:
                    continue
                if len(set(zip(o1, i2))) < len(c1) or len(set(zip(o2, i1))) < len(c1):
                    continue
                combos.append((S1, S2))
        for S1, S2 in combos:
            if not same:
                C1, C2 = frozenset(range(g1.n)) - S1, frozenset(range(g2.n)) - S2
                if (C1, C2) in combos and (len(C1), min(C1)) < (len(S1), min(S1)):
                    continue
            keys.add((tuple(sorted(S1)), tuple(sorted(S2)), tuple(sorted(zip(c1, c2)))))
    return keys


# --- from cycles to cuts --------------------------------------------------------------------------
@numba.njit(cache=True)
def _find(parent, x):  # pragma: no cover - compiled
    while parent[x] != x:
        parent[x] = parent[parent[x]]
        x = parent[x]
    return x


@numba.njit(cache=True)
def _cut_test(edges, n, cycles, lens):  # pragma: no cover - compiled
    """Per set of primal edges: the sides S it separates (0, 1 or 2), their roots, labels and sizes.

    Union-find over the edges not in the set; a side is a component holding exactly one end of
    every cut edge (see :func:`cut_sides`). ``labels[k, v]`` is v's component root.
    """
    K = cycles.shape[0]
    m = edges.shape[0]
    nsides = np.zeros(K, dtype=np.int64)
    roots = np.full((K, 2), -1, dtype=np.int64)
    sizes = np.zeros((K, 2), dtype=np.int64)
    mins = np.full((K, 2), n, dtype=np.int64)
    labels = np.empty((K, n), dtype=np.int32)
    parent = np.empty(n, dtype=np.int64)
    incut = np.zeros(m, dtype=np.bool_)
    for k in range(K):
        L = lens[k]
        for i in range(L):
            incut[cycles[k, i]] = True
        for v in range(n):
            parent[v] = v
        for e in range(m):
            if not incut[e]:
                a = _find(parent, edges[e, 0])
                b = _find(parent, edges[e, 1])
                if a != b:
                    parent[a] = b
        for v in range(n):
            labels[k, v] = _find(parent, v)
        c0 = labels[k, edges[cycles[k, 0], 0]]
        c1 = labels[k, edges[cycles[k, 0], 1]]
        ok0 = c0 != c1
        ok1 = ok0
        for i in range(1, L):
            e = cycles[k, i]
            x = labels[k, edges[e, 0]]
            y = labels[k, edges[e, 1]]
            if x == y:
                ok0 = False
                ok1 = False
                break
            if c0 != x and c0 != y:
                ok0 = False
            if c1 != x and c1 != y:
                ok1 = False
            if not ok0 and not ok1:
                break
        for i in range(L):
            incut[cycles[k, i]] = False
        c = 0
        for ok, r in ((ok0, c0), (ok1, c1)):
            if ok:
                roots[k, c] = r
                cnt = 0
                for v in range(n):
                    if labels[k, v] == r:
                        if cnt == 0:
                            mins[k, c] = v
                        cnt += 1
                sizes[k, c] = cnt
                c += 1
        nsides[k] = c
    return nsides, roots, labels, sizes, mins


@numba.njit(cache=True, nogil=True)
def _pair_cuts(
    r1, r2, rot, dr, seq1, seq2, lens1, u1, u2, ns1, roots1, lab1, size1, min1, ns2, roots2, lab2, size2, E1, E2, pt1, pt2, n1, n2, m2, same, W
):  # pragma: no cover - compiled
    """Check every cycle pair against each choice of sides; return the valid (pair, j1, j2) and keys.

    A valid choice: inside parts of corresponding cut edges have the same type (orientation),
    re-connecting S2 where S1 was joins no two cut edges into one connection (both ways), it is
    not the trivial in-object S1 = S2, and (cross-object) not the complement of a valid choice with
    a smaller S1. The key identifies the cut (sides and edge correspondence) for deduplication.
    """
    NP = r1.shape[0]
    cap = 256
    out = np.empty((cap, 3), dtype=np.int64)
    keys = np.empty((cap, 5 + W), dtype=np.int64)
    count = 0
    in1 = np.empty(W, dtype=np.int64)
    o1 = np.empty(W, dtype=np.int64)
    in2 = np.empty(W, dtype=np.int64)
    o2 = np.empty(W, dtype=np.int64)
    e2s = np.empty(W, dtype=np.int64)
    corr = np.empty(W, dtype=np.int64)
    for p in range(NP):
        a = r1[p]
        b = r2[p]
        L = lens1[a]
        ua = u1[a]
        ub = u2[b]
        for i in range(L):
            e2s[i] = seq2[b, (rot[p] + dr[p] * i + 2 * L) % L]
        for j1 in range(ns1[ua]):
            R1 = roots1[ua, j1]
            for i in range(L):
                e = seq1[a, i]
                if lab1[ua, E1[e, 0]] == R1:
                    in1[i] = E1[e, 0]
                    o1[i] = E1[e, 1]
                else:
                    in1[i] = E1[e, 1]
                    o1[i] = E1[e, 0]
            for j2 in range(ns2[ub]):
                if same and ua == ub and j1 == j2:
                    continue  # S1 = S2: trivial in-object swap
                R2 = roots2[ub, j2]
                good = True
                for i in range(L):
                    e = e2s[i]
                    if lab2[ub, E2[e, 0]] == R2:
                        in2[i] = E2[e, 0]
                        o2[i] = E2[e, 1]
                    else:
                        in2[i] = E2[e, 1]
                        o2[i] = E2[e, 0]
                    if pt1[in1[i]] != pt2[in2[i]]:
                        good = False
                        break
                if not good:
                    continue
                for i in range(L):
                    for k in range(i + 1, L):
                        if (o1[i] == o1[k] and in2[i] == in2[k]) or (o2[i] == o2[k] and in1[i] == in1[k]):
                            good = False
                            break
                    if not good:
                        break
                if not good:
                    continue
                if not same and ns1[ua] == 2 and ns2[ub] == 2 and size1[ua, 0] + size1[ua, 1] == n1 and size2[ub, 0] + size2[ub, 1] == n2:
                    # (S1, S2) and its complement give the same pair of results: keep the smaller S1
                    # (on a tie, the one holding the smaller node index)
                    s_me = size1[ua, j1]
                    s_other = size1[ua, 1 - j1]
                    if s_other < s_me or (s_other == s_me and min1[ua, 1 - j1] < min1[ua, j1]):
                        continue
                if count == cap:
                    cap *= 2
                    no = np.empty((cap, 3), dtype=np.int64)
                    nk = np.empty((cap, 5 + W), dtype=np.int64)
                    no[:count] = out[:count]
                    nk[:count] = keys[:count]
                    out, keys = no, nk
                out[count, 0] = p
                out[count, 1] = j1
                out[count, 2] = j2
                for i in range(L):
                    corr[i] = seq1[a, i] * m2 + e2s[i]
                srt = np.sort(corr[:L])
                keys[count, 0] = ua
                keys[count, 1] = j1
                keys[count, 2] = ub
                keys[count, 3] = j2
                keys[count, 4] = L
                keys[count, 5 : 5 + L] = srt
                keys[count, 5 + L :] = -1
                count += 1
    return out[:count], keys[:count]


_HASH = np.array(
    [
        0x9E3779B97F4A7C15,
        0xC2B2AE3D27D4EB4F,
        0x165667B19E3779F9,
        0xD6E8FEB86659FD93,
        0xFF51AFD7ED558CCD,
        0xC4CEB9FE1A85EC53,
        0x2545F4914F6CDD1D,
        0x94D049BB133111EB,
        0xBF58476D1CE4E5B9,
        0x632BE59BD9B4E019,
        0x85EBCA77C2B2AE63,
        0x27D4EB2F165667C5,
        0xE7037ED1A0B428DB,
        0x8EBC6AF09C88C6E3,
        0x589965CC75374CC3,
        0x1D8E4E27C47D124F,
    ],
    dtype=np.uint64,
)


def _row_hash(M: np.ndarray) -> np.ndarray:
    """A 64-bit hash of each row of an int array (wrapping multiply-add; deterministic)."""
    M = np.ascontiguousarray(M, dtype=np.int64)
    w = M.shape[1]
    C = np.resize(_HASH, w) if w > len(_HASH) else _HASH[:w]
    with np.errstate(over="ignore"):
        h = (M.view(np.uint64) * C[None, :]).sum(axis=1, dtype=np.uint64)
        h ^= h >> np.uint64(31)
        h *= np.uint64(0x7FB5D329728EA185)
    return h


def _group_rows(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact grouping of equal rows: ``(group id per row, index of each group's first row)``.

    Rows are bucketed by a 64-bit hash (one 1-D sort instead of ``np.unique(axis=0)``'s row
    sort); a bucket whose rows are not all equal (a hash collision) is split exactly.
    """
    N = len(M)
    if N == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    h = _row_hash(M)
    order = np.argsort(h, kind="stable")
    hs = h[order]
    start = np.flatnonzero(np.r_[True, hs[1:] != hs[:-1]])
    bucket = np.repeat(np.arange(len(start)), np.diff(np.r_[start, N]))
    rep = order[start][bucket]  # first row (smallest index) of each row's bucket
    same = np.all(M[order] == M[rep], axis=1)
    gid_sorted = bucket.astype(np.int64)
    if not same.all():  # hash collision: split the affected buckets exactly
        nxt = len(start)
        for bkt in np.unique(bucket[~same]).tolist():
            rows = order[bucket == bkt]
            _, inv = np.unique(M[rows], axis=0, return_inverse=True)
            inv = inv.reshape(-1)
            ids = np.where(inv == inv[0], bkt, nxt + inv)
            gid_sorted[bucket == bkt] = ids
            nxt += int(inv.max()) + 1
    gid = np.empty(N, dtype=np.int64)
    gid[order] = gid_sorted
    G = int(gid.max()) + 1
    first = np.full(G, N, dtype=np.int64)
    np.minimum.at(first, gid, np.arange(N))
    keep = first < N
    remap = np.cumsum(keep) - 1
    return remap[gid], first[keep]


def _unique_rows(seq: np.ndarray, lens: np.ndarray, viols: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Drop repeated cycle records (the same cycle found under two colourings)."""
    if len(lens) == 0:
        return seq, lens, viols
    W = seq.shape[1]
    masked = np.where(np.arange(W)[None, :] < lens[:, None], seq, -1)
    _, first = _group_rows(np.concatenate([masked, lens[:, None]], axis=1))
    first = np.sort(first)
    return masked[first], lens[first], viols[first]


def _edge_sets(seq: np.ndarray, lens: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sorted edge set of each record, deduplicated: ``(inverse (K,), sets (U, W), set lengths (U,))``."""
    W = seq.shape[1]
    big = np.iinfo(np.int64).max
    if len(lens) == 0:
        return np.zeros(0, np.int64), np.zeros((0, W), np.int64), np.zeros(0, np.int64)
    sets = np.sort(np.where(np.arange(W)[None, :] < lens[:, None], seq, big), axis=1)
    inv, first = _group_rows(sets)
    uniq = sets[first]
    ulens = (uniq != big).sum(axis=1)
    return inv, np.where(uniq == big, 0, uniq), ulens


def _join(codes1: list[np.ndarray], idx1: np.ndarray, seq2: np.ndarray, idx2: np.ndarray, t2: np.ndarray, L: int) -> tuple[np.ndarray, ...]:
    """Pairs (record1, record2, rotation, direction) whose type sequences agree under that alignment."""
    c1 = codes1
    K2 = len(idx2)
    ii = np.arange(L)
    perms = np.concatenate([(r + ii) % L for r in range(L)] + [(r - ii) % L for r in range(L)]).reshape(2 * L, L)
    aligned = seq2[idx2][:, :L][:, perms]  # (K2, 2L, L)
    c2 = t2[aligned].reshape(K2 * 2 * L, L)
    allc = np.concatenate([c1, c2])
    gid, _ = _group_rows(allc)
    g1, g2 = gid[: len(c1)], gid[len(c1) :]
    order2 = np.argsort(g2, kind="stable")
    g2s = g2[order2]
    lo = np.searchsorted(g2s, g1, side="left")
    hi = np.searchsorted(g2s, g1, side="right")
    cnt = hi - lo
    total = int(cnt.sum())
    if total == 0:
        z = np.zeros(0, np.int64)
        return z, z, z, z
    rep1 = np.repeat(np.arange(len(c1)), cnt)
    offs = np.repeat(lo - np.concatenate([[0], np.cumsum(cnt)[:-1]]), cnt) + np.arange(total)
    j2 = order2[offs]
    rec2, al = np.divmod(j2, 2 * L)
    rot = al % L
    dr = np.where(al < L, 1, -1)
    return idx1[rep1], idx2[rec2], rot, dr


def cut_sides(g: ShapeGraph, cut_edges: Iterable[int]) -> list[np.ndarray]:
    """The connected sets S separated by a set of primal edges (empty list: not a cut).

    S is a connected component of G minus the cut edges such that every cut edge has exactly
    one end in S. There are two when both sides are connected, one when the other side falls
    apart (a node's star in a tree), none when the edges do not form a cut.
    """
    cut = np.asarray(list(cut_edges), dtype=np.int64)
    keep = np.ones(len(g.edges), dtype=bool)
    keep[cut] = False
    e = g.edges[keep]
    A = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(g.n, g.n))
    _, lab = connected_components(A, directed=False)
    ce = g.edges[cut]
    la, lb = lab[ce[:, 0]], lab[ce[:, 1]]
    if np.any(la == lb):
        return []
    cand = {int(la[0]), int(lb[0])}
    for x, y in zip(la[1:].tolist(), lb[1:].tolist()):
        cand &= {x, y}
        if not cand:
            return []
    return [np.flatnonzero(lab == c) for c in sorted(cand)]


@dataclass
class MatchingCut:
    """A pair of matching cuts and the replaceable subgraphs S1, S2 they enclose.

    Attributes
    ----------
    cut1, cut2 : (L,) int arrays
        Primal edge indices of the cuts in G1 and G2 (the dual cycles); ``cut1[i]`` corresponds
        to ``cut2[i]``.
    inside1, outside1 : (L,) int arrays
        End of each cut edge of G1 inside / outside S1 (node indices); same for G2.
    s1, s2 : int arrays
        Node indices of S1 in G1 and S2 in G2 (sorted).
    violations : int
        The q this cut needs: the most dummy edges either cycle uses.
    violations_each : (int, int)
        Dummy edges used by the cycle in G1* and by the one in G2*.
    """

    cut1: np.ndarray
    cut2: np.ndarray
    inside1: np.ndarray
    outside1: np.ndarray
    inside2: np.ndarray
    outside2: np.ndarray
    s1: np.ndarray
    s2: np.ndarray
    violations: int = 0
    violations_each: tuple[int, int] = (0, 0)

    @property
    def length(self) -> int:
        return len(self.cut1)

    def key(self) -> tuple:
        """Identity of the cut: both sides and the connection correspondence."""
        return (tuple(self.s1.tolist()), tuple(self.s2.tolist()), tuple(sorted(zip(self.cut1.tolist(), self.cut2.tolist()))))

    def to_dict(self, g1: ShapeGraph, g2: ShapeGraph) -> dict[str, Any]:
        """JSON-able description with part ids (what ``parts cuts`` writes)."""
        return {
            "length": self.length,
            "violations": int(self.violations),
            "violations_each": [int(v) for v in self.violations_each],
            "cut1": [[g1.ids[a], g1.ids[b]] for a, b in zip(self.outside1.tolist(), self.inside1.tolist())],
            "cut2": [[g2.ids[a], g2.ids[b]] for a, b in zip(self.outside2.tolist(), self.inside2.tolist())],
            "s1": [g1.ids[i] for i in self.s1.tolist()],
            "s2": [g2.ids[i] for i in self.s2.tolist()],
            "s1_types": _type_histogram(g1, self.s1),
            "s2_types": _type_histogram(g2, self.s2),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any], g1: ShapeGraph, g2: ShapeGraph, *, where: str = "cuts") -> "MatchingCut":
        """Rebuild a cut from :meth:`to_dict` output against the same two graphs."""
        try:
            out1 = np.array([g1.index(a) for a, _ in d["cut1"]])
            in1 = np.array([g1.index(b) for _, b in d["cut1"]])
            out2 = np.array([g2.index(a) for a, _ in d["cut2"]])
            in2 = np.array([g2.index(b) for _, b in d["cut2"]])
            s1 = np.sort(np.array([g1.index(x) for x in d["s1"]]))
            s2 = np.sort(np.array([g2.index(x) for x in d["s2"]]))
        except (KeyError, TypeError, ValueError) as exc:
            raise BadInput(f"{where}: a cut needs cut1, cut2, s1, s2 as written by 'parts cuts' ({exc})") from None
        if not (len(out1) == len(out2) >= 1):
            raise BadInput(f"{where}: cut1 and cut2 must have the same number of connections")
        e1 = {tuple(sorted(e)): k for k, e in enumerate(g1.edges.tolist())}
        e2 = {tuple(sorted(e)): k for k, e in enumerate(g2.edges.tolist())}
        try:
            c1 = np.array([e1[tuple(sorted((int(a), int(b))))] for a, b in zip(out1, in1)])
            c2 = np.array([e2[tuple(sorted((int(a), int(b))))] for a, b in zip(out2, in2)])
        except KeyError as exc:
            raise BadInput(f"{where}: the cut names connection {exc}, which is not in the graphs") from None
        ve = d.get("violations_each", [0, 0])
        return cls(c1, c2, in1, out1, in2, out2, s1, s2, int(d.get("violations", 0)), (int(ve[0]), int(ve[1])))


def _type_histogram(g: ShapeGraph, nodes: np.ndarray) -> dict[str, int]:
    out: dict[str, int] = {}
    for i in nodes.tolist():
        out[g.types[i]] = out.get(g.types[i], 0) + 1
    return dict(sorted(out.items()))


@dataclass
class CutSearch:
    """What :func:`matching_cuts` found, with its counts and timing."""

    cuts: Sequence[MatchingCut]
    cycle_pairs: int
    truncated: bool
    seconds: float
    q: int
    max_length: int
    same: bool
    method: str = "join"
    stats: dict[str, Any] = field(default_factory=dict)

    def to_dict(self, g1: ShapeGraph, g2: ShapeGraph) -> dict[str, Any]:
        return {
            "format": "smartshapes.parts.cuts",
            "version": 1,
            "a": g1.name,
            "b": g2.name,
            "q": self.q,
            "max_length": self.max_length,
            "in_object": self.same,
            "method": self.method,
            "cycle_pairs": self.cycle_pairs,
            "truncated": self.truncated,
            "seconds": round(self.seconds, 6),
            "cuts": [dict(index=k, **c.to_dict(g1, g2)) for k, c in enumerate(self.cuts)],
        }


@dataclass
class _Side:
    seq: np.ndarray
    lens: np.ndarray
    viols: np.ndarray
    uinv: np.ndarray
    nsides: np.ndarray
    roots: np.ndarray
    labels: np.ndarray
    sizes: np.ndarray
    mins: np.ndarray


def _side(g: ShapeGraph, seq: np.ndarray, lens: np.ndarray, viols: np.ndarray) -> _Side:
    inv, sets, ulens = _edge_sets(seq, lens)
    if len(ulens):
        ns, roots, labels, sizes, mins = _cut_test(g.edges, g.n, sets, ulens)
    else:
        ns, roots, labels, sizes, mins = (
            np.zeros(0, np.int64),
            np.zeros((0, 2), np.int64),
            np.zeros((0, g.n), np.int32),
            np.zeros((0, 2), np.int64),
            np.zeros((0, 2), np.int64),
        )
    return _Side(seq, lens, viols, inv, ns, roots, labels, sizes, mins)


def cut_cycles(
    D: DualGraph, *, max_length: int = DEFAULT_MAX_LENGTH, q: int = 0, only_cuts: bool = True, _prepared: _Prepared | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every cycle of one dual graph whose edges cut the shape graph: ``(cycles (K, max_length) padded -1, lengths, violations)``.

    The DFS's colouring test prunes (see ``prune`` in :func:`matching_cycles`); with
    ``only_cuts`` each closed cycle must also separate a connected side (else every
    colouring-consistent cycle is returned).
    """
    return _cut_cycles_of([(D, _prepared or _prepare(D, q))], max_length=max_length, q=q, only_cuts=only_cuts)[0]


def _cut_cycles_of(
    jobs: list[tuple[DualGraph, _Prepared]], *, max_length: int, q: int, only_cuts: bool = True
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """:func:`cut_cycles` of several dual graphs at once, on one pool of threads.

    The start nodes of every graph are dealt into interleaved strides (a few per thread, so
    a costly stride does not leave the other threads idle) and all strides of all graphs share
    the pool (numba releases the GIL). Records are put back in the single-thread order (by
    start node, DFS order within a start), so the result does not depend on the threads.
    """
    T = max(_threads(D.n) for D, _ in jobs)
    tasks = []  # (job, first start node, stride)
    calls = []
    for j, (D, P) in enumerate(jobs):
        E = np.ascontiguousarray(D.primal, dtype=np.int64)
        calls.append((*P.csr, int(max_length), int(q), E, *_primal_csr(E, len(D.node_types))))
        k = 1 if T == 1 else min(4 * T, max(D.n, 1))
        tasks += [(j, f, k) for f in range(k)]
    if T == 1:
        parts = [_cut_cycles(*calls[j], f, k, bool(only_cuts)) for j, f, k in tasks]
    else:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(max_workers=T) as ex:
            parts = list(ex.map(lambda t: _cut_cycles(*calls[t[0]], t[1], t[2], bool(only_cuts)), tasks))  # type: ignore[call-arg]
    out = []
    for j in range(len(jobs)):
        mine = [p for t, p in zip(tasks, parts) if t[0] == j]
        seq = np.concatenate([p[0] for p in mine])
        lens = np.concatenate([p[1] for p in mine])
        viols = np.concatenate([p[2] for p in mine])
        if len(mine) > 1:
            order = np.lexsort((np.arange(len(lens)), seq[:, 0]))  # the single-thread order: by start node
            seq, lens, viols = seq[order], lens[order], viols[order]
        out.append(_unique_rows(seq, lens, viols))
    return out


def _threads(n: int) -> int:
    """Threads for a dual graph of n nodes: up to the CPUs (``SMARTSHAPES_THREADS`` caps it), 1 for small ones."""
    import os

    cap = int(os.environ.get("SMARTSHAPES_THREADS", "0") or 0) or (os.cpu_count() or 1)
    return max(1, min(cap, 4, n // 40 or 1))


def matching_cuts(
    g1: ShapeGraph,
    g2: ShapeGraph | None = None,
    *,
    q: int = 0,
    max_length: int = DEFAULT_MAX_LENGTH,
    method: str = "join",
    max_results: int = 5_000_000,
    max_cuts: int | None = None,
) -> CutSearch:
    """All matching cuts between two shape graphs (``g2=None``: in-object, G1 against itself).

    Parameters
    ----------
    q : int
        Allowed ordering violations (dummy edges) in each dual graph: 0, 1, 2, ...
    max_length : int
        Longest cut (number of connections crossed).
    method : "join" or "dfs"
        ``"dfs"`` runs Algorithm 1 in lockstep on both dual graphs (:func:`matching_cycles`, with
        its cut-aware pruning): its work grows with the number of *pairs* of partial paths.
        ``"join"`` (default) runs the same depth-first search with the same tests on each dual
        graph alone (:func:`cut_cycles`), then joins the closed cycles of G1 and every rotation and
        reflection of those of G2 on their type sequence (a sort): the work of one graph plus the
        output. Both give the same cuts (tested).
    max_cuts : int, optional
        Keep at most this many cuts (after sorting).

    Returns
    -------
    CutSearch
        ``cuts`` sorted by violations, then length, then |S1| + |S2|. A cut is kept when, in each
        graph, its connections separate a connected S (every cut connection with exactly one end
        in S), the parts inside S1 and S2 at corresponding connections have the same type,
        substituting would not merge two connections into one, and it is not the trivial
        in-object S1 = S2. Of a cross-object cut and its complement (same pair of results) only
        the one with the smaller S1 is kept (on a tie, the S1 holding the smaller node index).
    """
    if method not in ("join", "dfs"):
        raise BadInput(f"method must be 'join' or 'dfs', got {method!r}")
    if not isinstance(max_length, (int, np.integer)) or max_length < 3:
        raise BadInput(f"max_length must be an integer >= 3 (a cut crosses at least 3 connections), got {max_length!r}")
    if not isinstance(q, (int, np.integer)) or q < 0:
        raise BadInput(f"q (allowed ordering violations) must be an integer >= 0, got {q!r}")
    t0 = time.perf_counter()
    same = g2 is None
    g2 = g1 if g2 is None else g2
    D1 = dual_graph(g1)
    D2 = D1 if same else dual_graph(g2)
    P1 = _prepare(D1, q)
    P2 = P1 if same else _prepare(D2, q)
    t1c, t2c = _type_codes(D1, D2)
    vocab: dict[str, int] = {}
    pt1 = np.array([vocab.setdefault(t, len(vocab)) for t in g1.types], dtype=np.int64)
    pt2 = np.array([vocab.setdefault(t, len(vocab)) for t in g2.types], dtype=np.int64)
    W = int(max_length)
    truncated = False
    if method == "dfs":
        c1, c2, lens, viols, truncated = matching_cycles(
            D1, D2, max_length=W, q=q, same=same, prune=True, max_results=max_results, _prepared=(P1, P2)
        )
        n_pairs = len(lens)
        seq1, seq2 = c1, c2
        lens1, lens2 = lens, lens
        v1, v2 = viols[:, 0], viols[:, 1]
        r1 = r2 = np.arange(n_pairs)
        rot = np.zeros(n_pairs, np.int64)
        dr = np.ones(n_pairs, np.int64)
        S1 = _side(g1, np.where(np.arange(W)[None, :] < lens[:, None], seq1, -1), lens1, v1)
        S2 = _side(g2, np.where(np.arange(W)[None, :] < lens[:, None], seq2, -1), lens2, v2)
    else:
        if same:
            ((seq1, lens1, v1),) = _cut_cycles_of([(D1, P1)], max_length=W, q=q)
            seq2, lens2, v2 = seq1, lens1, v1
        else:
            (seq1, lens1, v1), (seq2, lens2, v2) = _cut_cycles_of([(D1, P1), (D2, P2)], max_length=W, q=q)
        S1 = _side(g1, seq1, lens1, v1)
        S2 = S1 if same else _side(g2, seq2, lens2, v2)
        parts = []
        # only cycles that separate a side in their own graph can take part in a cut
        ok1 = S1.nsides[S1.uinv] > 0 if len(lens1) else np.zeros(0, bool)
        ok2 = S2.nsides[S2.uinv] > 0 if len(lens2) else np.zeros(0, bool)
        for L in sorted(set(lens1[ok1].tolist()) & set(lens2[ok2].tolist())):
            idx1 = np.flatnonzero(ok1 & (lens1 == L))
            idx2 = np.flatnonzero(ok2 & (lens2 == L))
            parts.append(_join(t1c[seq1[idx1, :L]], idx1, seq2, idx2, t2c, L))
        if parts:
            r1, r2, rot, dr = (np.concatenate(x) for x in zip(*parts))
        else:
            r1 = r2 = rot = dr = np.zeros(0, np.int64)
        n_pairs = len(r1)
    t_search = time.perf_counter() - t0
    if n_pairs:
        rest = (
            seq1,
            seq2,
            lens1,
            S1.uinv,
            S2.uinv,
            S1.nsides,
            S1.roots,
            S1.labels,
            S1.sizes,
            S1.mins,
            S2.nsides,
            S2.roots,
            S2.labels,
            S2.sizes,
            np.ascontiguousarray(g1.edges),
            np.ascontiguousarray(g2.edges),
            pt1,
            pt2,
            g1.n,
            g2.n,
            max(len(g2.edges), 1),
            same,
            W,
        )
        T = _threads(max(D1.n, D2.n)) if n_pairs >= 20_000 else 1
        if T == 1:
            out, keys = _pair_cuts(r1, r2, rot, dr, *rest)
        else:  # contiguous chunks of pairs, concatenated in order: the single-thread result
            from concurrent.futures import ThreadPoolExecutor

            cuts = np.linspace(0, n_pairs, T + 1).astype(np.int64)
            with ThreadPoolExecutor(max_workers=T) as ex:
                parts = list(
                    ex.map(
                        lambda k: _pair_cuts(
                            r1[cuts[k] : cuts[k + 1]], r2[cuts[k] : cuts[k + 1]], rot[cuts[k] : cuts[k + 1]], dr[cuts[k] : cuts[k + 1]], *rest
                        ),
                        range(T),
                    )
                )
            for k, (o, _) in enumerate(parts):
                o[:, 0] += cuts[k]
            out = np.concatenate([o for o, _ in parts])
            keys = np.concatenate([kk for _, kk in parts])
    else:
        out, keys = np.zeros((0, 3), np.int64), np.zeros((0, 5 + W), np.int64)
    # one cut per (sides, correspondence); among equal ones, the fewest violations
    va = v1[r1[out[:, 0]]] if len(out) else np.zeros(0, np.int64)
    vb = v2[r2[out[:, 0]]] if len(out) else np.zeros(0, np.int64)
    viol_of = np.maximum(va, vb)
    order = np.lexsort((np.arange(len(out)), va + vb, viol_of))
    if len(out):
        _, first = _group_rows(keys[order])
        chosen = order[np.sort(first)]
    else:
        chosen = np.zeros(0, np.int64)
    # sort: fewest violations, shortest cut, smallest substructures; ties by the cut's identity
    if len(chosen):
        P_ = out[chosen, 0]
        A_, B_ = r1[P_], r2[P_]
        U1, U2 = S1.uinv[A_], S2.uinv[B_]
        J1, J2 = out[chosen, 1], out[chosen, 2]
        sizes = S1.sizes[U1, J1] + S2.sizes[U2, J2]
        kk = keys[chosen]
        # ties: by the cut's identity (its key's hash, then the key itself)
        hk = _row_hash(kk)
        order2 = np.lexsort((kk[:, 4], kk[:, 3], kk[:, 2], kk[:, 1], kk[:, 0], hk, sizes, lens1[A_], va[chosen] + vb[chosen], viol_of[chosen]))
        chosen = chosen[order2]
    if max_cuts is not None:
        chosen = chosen[: int(max_cuts)]
    lazy = _LazyCuts(g1, g2, chosen, out, r1, r2, rot, dr, seq1, seq2, lens1, S1, S2, va, vb, viol_of)
    dt = time.perf_counter() - t0
    return CutSearch(
        lazy,
        int(n_pairs),
        bool(truncated),
        dt,
        int(q),
        W,
        same,
        method,
        {
            "dual_nodes": [D1.n, D2.n],
            "dual_links": [len(D1.links), len(D2.links)],
            "dummy_edges": [len(D1.dummy), len(D2.dummy)],
            "cycles": [int(len(lens1)), int(len(lens2))] if method == "join" else None,
            "search_seconds": t_search,
        },
    )


class _LazyCuts(Sequence):
    """The cuts of a search, built as :class:`MatchingCut` objects only when looked at."""

    def __init__(self, g1, g2, chosen, out, r1, r2, rot, dr, seq1, seq2, lens1, S1, S2, va, vb, viol_of):
        self._g = (g1, g2)
        self._chosen = chosen
        self._a = (out, r1, r2, rot, dr, seq1, seq2, lens1, S1, S2, va, vb, viol_of)
        self._cache: dict[int, MatchingCut] = {}

    def __len__(self) -> int:
        return len(self._chosen)

    def sizes(self) -> np.ndarray:
        """``(len, 2)`` array of |S1| and |S2| for every cut, without building the cuts."""
        out, r1, r2, rot, dr, seq1, seq2, lens1, S1, S2, va, vb, viol_of = self._a
        if not len(self._chosen):
            return np.zeros((0, 2), dtype=np.int64)
        P_ = out[self._chosen, 0]
        a = S1.sizes[S1.uinv[r1[P_]], out[self._chosen, 1]]
        b = S2.sizes[S2.uinv[r2[P_]], out[self._chosen, 2]]
        return np.stack([a, b], axis=1)

    def _make(self, i: int) -> MatchingCut:
        out, r1, r2, rot, dr, seq1, seq2, lens1, S1, S2, va, vb, viol_of = self._a
        g1, g2 = self._g
        k = int(self._chosen[i])
        p, j1, j2 = out[k].tolist()
        a, b = int(r1[p]), int(r2[p])
        L = int(lens1[a])
        d1 = seq1[a, :L].copy()
        d2 = seq2[b, (int(rot[p]) + int(dr[p]) * np.arange(L)) % L].copy()
        ua, ub = int(S1.uinv[a]), int(S2.uinv[b])
        s1 = np.flatnonzero(S1.labels[ua] == S1.roots[ua, j1])
        s2 = np.flatnonzero(S2.labels[ub] == S2.roots[ub, j2])
        in1, o1 = _orient(g1, d1, s1)
        in2, o2 = _orient(g2, d2, s2)
        return MatchingCut(d1, d2, in1, o1, in2, o2, s1, s2, int(viol_of[k]), (int(va[k]), int(vb[k])))

    def __getitem__(self, i):  # type: ignore[override]
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        if i < 0:
            i += len(self)
        if not 0 <= i < len(self):
            raise IndexError(i)
        c = self._cache.get(i)
        if c is None:
            c = self._cache[i] = self._make(i)
        return c


def _orient(g: ShapeGraph, cut: np.ndarray, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    inS = np.zeros(g.n, dtype=bool)
    inS[S] = True
    e = g.edges[cut]
    a_in = inS[e[:, 0]]
    inside = np.where(a_in, e[:, 0], e[:, 1])
    outside = np.where(a_in, e[:, 1], e[:, 0])
    return inside, outside
