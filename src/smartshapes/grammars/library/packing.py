"""Packing spheres apart within a bounded reach of where a deformation put them (flock squeeze, 3.4.4.4).

"The user can freely deform this bird flock while maintaining some properties: All bird instances
are similar, and non inter-penetrating" (Fig. 3.39). A squeeze brings birds closer than they can
be; merging every pair in contact (what the flock did first) cascades, because each merged bird is
bigger and touches more. The flock therefore first *packs*: each bird may leave the position the
deformation gave it (its target ``T_i``) by at most ``reach_i``, and overlapping spheres are pushed
apart (position-based projection, Gauss-Seidel over the candidate pairs, each pair's correction
shared in inverse proportion to the spheres' volumes, fixed spheres do not move). Only the pairs
still overlapping once the packing has converged (or run out of iterations) are merged (see
:func:`smartshapes.grammars.library.flock.resolve_contacts`).

Our reading: the thesis merges "when they come close" and does not say how close; the bounded
reach is what makes a squeeze *pack the flock more densely* rather than spread it back to its old
spacing (with an unbounded reach the flock would not shrink at all).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["pack_spheres", "sphere_overlaps"]


@numba.njit(cache=True)
def _pack(P, T, R, w, reach, pairs, iters, tol, margin):  # pragma: no cover - compiled
    n_pairs = pairs.shape[0]
    worst = 0.0
    before = np.inf
    for it in range(iters):
        worst = 0.0
        for k in range(n_pairs):
            i = pairs[k, 0]
            j = pairs[k, 1]
            wi = w[i]
            wj = w[j]
            if wi + wj <= 0.0:
                continue
            dx = P[j, 0] - P[i, 0]
            dy = P[j, 1] - P[i, 1]
            dz = P[j, 2] - P[i, 2]
            dist = np.sqrt(dx * dx + dy * dy + dz * dz)
            gap = R[i] + R[j] - dist
            if gap <= 0.0:
                continue
            if gap > worst:
                worst = gap
            if dist < 1e-12 * (R[i] + R[j]):
                # coincident: separate along the targets' offset, else along a direction from the ids
                dx = T[j, 0] - T[i, 0]
                dy = T[j, 1] - T[i, 1]
                dz = T[j, 2] - T[i, 2]
                dist = np.sqrt(dx * dx + dy * dy + dz * dz)
                if dist < 1e-12 * (R[i] + R[j]):
                    a = 2.399963 * (i * 7919 + j)
                    dx = np.cos(a)
                    dy = np.sin(a)
                    dz = 0.3
                    dist = np.sqrt(dx * dx + dy * dy + dz * dz)
            ux = dx / dist
            uy = dy / dist
            uz = dz / dist
            push = (gap + margin * (R[i] + R[j])) / (wi + wj)
            P[i, 0] -= ux * push * wi
            P[i, 1] -= uy * push * wi
            P[i, 2] -= uz * push * wi
            P[j, 0] += ux * push * wj
            P[j, 1] += uy * push * wj
            P[j, 2] += uz * push * wj
            for m in (i, j):
                if w[m] > 0.0:
                    ox = P[m, 0] - T[m, 0]
                    oy = P[m, 1] - T[m, 1]
                    oz = P[m, 2] - T[m, 2]
                    o = np.sqrt(ox * ox + oy * oy + oz * oz)
                    if o > reach[m]:
                        s = reach[m] / o
                        P[m, 0] = T[m, 0] + ox * s
                        P[m, 1] = T[m, 1] + oy * s
                        P[m, 2] = T[m, 2] + oz * s
        if worst <= tol:
            break
        if it % 16 == 15:  # stalled: what is left cannot be packed within the reach
            if worst > 0.9 * before:
                break
            before = worst
    return worst


@numba.njit(cache=True)
def _depths(P, R, pairs):  # pragma: no cover - compiled
    out = np.empty(pairs.shape[0])
    for k in range(pairs.shape[0]):
        i = pairs[k, 0]
        j = pairs[k, 1]
        dx = P[j, 0] - P[i, 0]
        dy = P[j, 1] - P[i, 1]
        dz = P[j, 2] - P[i, 2]
        out[k] = R[i] + R[j] - np.sqrt(dx * dx + dy * dy + dz * dz)
    return out


def sphere_overlaps(P: np.ndarray, R: np.ndarray, pairs: np.ndarray, *, tol: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The candidate ``pairs`` (k, 2) whose spheres overlap by more than ``tol`` m, and the depths (m)."""
    if len(pairs) == 0:
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0)
    depth = _depths(np.ascontiguousarray(P, dtype=np.float64), np.ascontiguousarray(R, dtype=np.float64), np.ascontiguousarray(pairs, dtype=np.int64))
    hit = depth > tol
    return pairs[hit], depth[hit]


def pack_spheres(
    P: np.ndarray,
    T: np.ndarray,
    R: np.ndarray,
    movable: np.ndarray,
    reach: np.ndarray,
    pairs: np.ndarray,
    *,
    iters: int = 400,
    tol: float = 1e-9,
    margin: float = 1e-4,
) -> float:
    """Push overlapping spheres apart in place; returns the deepest overlap left (m).

    P : (n, 3) current centres (m), updated in place; T : (n, 3) targets (where the deformation put
    each sphere); R : (n,) radii (m); movable : (n,) bool (fixed spheres never move); reach : (n,)
    the most a sphere may end from its target (m); pairs : (k, 2) int candidate pairs (a superset of
    every pair that can meet within the reach). Each overlapping pair is pushed to
    ``|p_i - p_j| = (R_i + R_j)(1 + margin)``, the push shared by inverse volume; a sphere pushed out
    of its reach is put back on its boundary. Runs until every overlap is <= ``tol`` or ``iters``
    sweeps, or
    until 16 sweeps have not lowered the deepest overlap by 10 % (what is left cannot be packed).
    """
    if len(pairs) == 0:
        return 0.0
    w = np.where(movable, 1.0 / np.maximum(R, 1e-12) ** 3, 0.0)
    w = w / max(float(w.max()), 1e-300)
    return float(
        _pack(
            P,
            np.ascontiguousarray(T, dtype=np.float64),
            R.astype(np.float64),
            w,
            reach.astype(np.float64),
            np.ascontiguousarray(pairs, dtype=np.int64),
            int(iters),
            float(tol),
            float(margin),
        )
    )
