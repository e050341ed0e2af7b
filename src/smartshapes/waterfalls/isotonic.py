"""Least-change downhill profiles: weighted isotonic regression with minimum drops.

The thesis's minimum-slope correction (4.2.2.1, Fig. 4.4) only *lowers* the failing points, so a
river crossing a pit of the terrain is dug down to the pit's bottom and stays there. We instead
take the downhill profile that changes the heights least (our departure from 4.2.2; issue 13):

    minimise   sum_i w_i (z_i - t_i)^2
    subject to z_u - z_v >= g_uv      for every edge u -> v (downstream)

with ``t`` the target heights (the terrain under the points), ``w`` weights (the length of river
each point stands for) and ``g_uv = max(min_slope * d_uv, min_drop)`` the minimum drops. A pit is
then bridged at the level that changes least: the points before it are lowered *and* the pit is
raised.

* On a **chain** (one controller) the substitution ``u_i = z_i + C_i`` (``C_i`` the cumulated
  minimum drops) turns it into plain isotonic regression, ``u`` non-increasing, solved exactly
  by the pool-adjacent-violators algorithm (:func:`pava_nonincreasing`, Ayer et al. 1955; the
  weighted form of Best & Chakravarti 1990). :func:`least_change_chain` does this, optionally
  with the first and last heights pinned (then the solution is the free one clipped between
  them, which is exact for isotonic regression with bounds).
* On a **network** (junctions, splits, pools) :func:`least_change_dag` solves the same problem
  on the directed acyclic graph by Hildreth's dual coordinate ascent (1957): one Lagrange
  multiplier per edge, updated in closed form, sweeping the edges forwards then backwards until
  no constraint is violated by more than ``tol`` and the multipliers settle. A final
  topological pass lowers what is still below its minimum drop by rounding (never more than
  ``tol``), so the result is always feasible.
"""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["pava_nonincreasing", "least_change_chain", "least_change_spans", "least_change_dag"]


@nb.njit(cache=True)
def _pava(y, w):
    n = y.size
    val = np.empty(n)
    wt = np.empty(n)
    cnt = np.empty(n, dtype=np.int64)
    k = -1
    for i in range(n):
        k += 1
        val[k] = y[i]
        wt[k] = w[i]
        cnt[k] = 1
        # non-increasing: merge while the new block is above the previous one
        while k > 0 and val[k] > val[k - 1]:
            tw = wt[k] + wt[k - 1]
            val[k - 1] = (val[k] * wt[k] + val[k - 1] * wt[k - 1]) / tw
            wt[k - 1] = tw
            cnt[k - 1] += cnt[k]
            k -= 1
    out = np.empty(n)
    j = 0
    for b in range(k + 1):
        for _ in range(cnt[b]):
            out[j] = val[b]
            j += 1
    return out


def pava_nonincreasing(y: np.ndarray, w: np.ndarray | None = None) -> np.ndarray:
    """Weighted least-squares non-increasing fit of ``y`` (pool-adjacent-violators), (n,) float.

    >>> pava_nonincreasing(np.array([3.0, 1.0, 2.0, 0.0])).tolist()
    [3.0, 1.5, 1.5, 0.0]
    """
    y = np.ascontiguousarray(y, dtype=np.float64)
    w = np.ones_like(y) if w is None else np.ascontiguousarray(np.broadcast_to(w, y.shape), dtype=np.float64)
    if y.size == 0:
        return y.copy()
    return _pava(y, np.maximum(w, 1e-12))


def least_change_chain(
    t: np.ndarray, gaps: np.ndarray, w: np.ndarray | None = None, *, first: float | None = None, last: float | None = None
) -> np.ndarray:
    """The heights closest to ``t`` that drop by at least ``gaps`` from each point to the next.

    Parameters
    ----------
    t : (n,) float
        Target heights, upstream first.
    gaps : (n - 1,) float
        Minimum drop from point ``i`` to ``i + 1`` (metres, >= 0).
    w : (n,) float, optional
        Weights (default 1).
    first, last : float, optional
        Pin the first / last height. When the pinned drop is smaller than ``sum(gaps)`` the gaps
        are scaled down to fit (the pins win).

    Returns
    -------
    (n,) float
        ``z`` with ``z[i] - z[i+1] >= gaps[i]`` (scaled as above), minimising ``sum w (z - t)^2``.
    """
    t = np.asarray(t, dtype=np.float64)
    g = np.maximum(np.asarray(gaps, dtype=np.float64), 0.0)
    if t.size < 2:
        out = t.copy()
        if first is not None and out.size:
            out[0] = first
        return out
    if first is not None and last is not None:
        room = float(first) - float(last)
        need = float(g.sum())
        if need > room:
            g = g * (max(room, 0.0) / need) if need > 0 else g
    C = np.concatenate([[0.0], np.cumsum(g)])
    u = pava_nonincreasing(t + C, w)
    hi = float(first) + C[0] if first is not None else np.inf
    lo = float(last) + C[-1] if last is not None else -np.inf
    u = np.clip(u, lo, hi) if lo <= hi else np.full_like(u, 0.5 * (lo + hi))
    z = u - C
    if first is not None:
        z[0] = first
    if last is not None:
        z[-1] = last
    return z


@nb.njit(cache=True)
def _spans(target, step, ci, ctrl_z, min_slope):
    m = target.size
    z = np.empty(m)
    for k in range(ci.size - 1):
        i0 = ci[k]
        i1 = ci[k + 1]
        zA = ctrl_z[k]
        zB = ctrl_z[k + 1]
        n = i1 - i0 + 1
        Lp = 0.0
        for i in range(i0, i1):
            Lp += step[i]
        s_eff = 0.0
        if Lp > 0:
            s_eff = min(min_slope, 0.5 * (zA - zB) / Lp)
            if s_eff < 0:
                s_eff = 0.0
        g = np.empty(n - 1)
        need = 0.0
        for i in range(n - 1):
            g[i] = s_eff * step[i0 + i]
            need += g[i]
        room = zA - zB
        if need > room and need > 0:
            f = max(room, 0.0) / need
            for i in range(n - 1):
                g[i] *= f
        C = np.zeros(n)
        for i in range(1, n):
            C[i] = C[i - 1] + g[i - 1]
        y = np.empty(n)
        w = np.empty(n)
        for i in range(n):
            y[i] = target[i0 + i] + C[i]
            a = step[i0 + i - 1] if i > 0 else 0.0
            b = step[i0 + i] if i < n - 1 else 0.0
            w[i] = max(a + b, 1e-9)
        u = _pava(y, w)
        hi = zA + C[0]
        lo = zB + C[n - 1]
        for i in range(n):
            v = u[i]
            if lo <= hi:
                v = min(max(v, lo), hi)
            else:
                v = 0.5 * (lo + hi)
            z[i0 + i] = v - C[i]
        z[i0] = zA
        z[i1] = zB
    return z


def least_change_spans(target: np.ndarray, step: np.ndarray, ci: np.ndarray, ctrl_z: np.ndarray, min_slope: float) -> np.ndarray:
    """:func:`least_change_chain` on every span of a path between pinned control points, at once.

    ``target`` (m,) heights along the path, ``step`` (m - 1,) horizontal lengths of its segments,
    ``ci`` (n,) indices of the control points (first 0, last m - 1) and ``ctrl_z`` (n,) their
    heights. On each span the minimum drop per metre is ``s_eff = min(min_slope, drop / (2 L))``
    (``L`` the span's path length), the weights twice the length each sample stands for.
    Returns (m,) heights.
    """
    return _spans(
        np.ascontiguousarray(target, dtype=np.float64),
        np.ascontiguousarray(step, dtype=np.float64),
        np.ascontiguousarray(ci, dtype=np.int64),
        np.ascontiguousarray(ctrl_z, dtype=np.float64),
        float(min_slope),
    )


@nb.njit(cache=True)
def _hildreth(t, w, eu, ev, g, tol, max_sweeps):
    n = t.size
    m = eu.size
    z = t.copy()
    lam = np.zeros(m)
    inv = 1.0 / w
    for sweep in range(max_sweeps):
        worst = 0.0
        moved = 0.0
        for rep in range(2):
            for kk in range(m):
                k = kk if rep == 0 else m - 1 - kk
                a = eu[k]
                b = ev[k]
                viol = g[k] - (z[a] - z[b])
                q = inv[a] + inv[b]
                new = lam[k] + viol / q
                if new < 0.0:
                    new = 0.0
                dl = new - lam[k]
                if dl != 0.0:
                    lam[k] = new
                    z[a] += dl * inv[a]
                    z[b] -= dl * inv[b]
                    if abs(dl) * q > moved:
                        moved = abs(dl) * q
                if viol > worst:
                    worst = viol
        if worst <= tol and moved <= tol:
            return z, sweep + 1
    return z, max_sweeps


def least_change_dag(
    t: np.ndarray, w: np.ndarray, edges: np.ndarray, gaps: np.ndarray, order: np.ndarray, *, tol: float = 1e-7, max_sweeps: int = 20000
) -> tuple[np.ndarray, int]:
    """Least-change heights on a directed acyclic graph (see the module docstring).

    Parameters
    ----------
    t, w : (n,) float
        Target heights and weights of the nodes.
    edges : (m, 2) int
        ``(u, v)``: ``v`` is downstream of ``u``.
    gaps : (m,) float
        Minimum drop along each edge.
    order : (n,) int
        A topological order of the nodes (upstream first), for the final feasibility pass.

    Returns
    -------
    z : (n,) float
        Feasible heights (every ``z_u - z_v >= g_uv``).
    sweeps : int
        Dual sweeps used.
    """
    t = np.ascontiguousarray(t, dtype=np.float64)
    w = np.maximum(np.ascontiguousarray(w, dtype=np.float64), 1e-12)
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    g = np.maximum(np.ascontiguousarray(gaps, dtype=np.float64), 0.0)
    if edges.shape[0] == 0:
        return t.copy(), 0
    z, sweeps = _hildreth(t, w, np.ascontiguousarray(edges[:, 0]), np.ascontiguousarray(edges[:, 1]), g, float(tol), int(max_sweeps))
    # exact feasibility: lower what rounding left below its minimum drop (by at most ~tol)
    out_edges: dict[int, list[int]] = {}
    for k, (a, _) in enumerate(edges):
        out_edges.setdefault(int(a), []).append(k)
    for a in order:
        for k in out_edges.get(int(a), ()):
            b = int(edges[k, 1])
            need = z[a] - g[k]
            if z[b] > need:
                z[b] = need
    return z, int(sweeps)
