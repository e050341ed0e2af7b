"""Synthetic exemplars for stability tests: a dense, clustered and segregated multitype pattern.

The shared real patterns are small (at most ~900 points). The collapse issue 14 reports was seen
on a mapped forest of about 2,000 trees over 6 species, clustered within a species and segregated
between species. :func:`multitype_thomas` makes such an exemplar: each type is a Thomas cluster
process (Poisson parents, Gaussian offspring, Thomas 1949; spatstat ``rThomas``) whose parents
avoid the parents of the other types (segregation), optionally with one type's parents drawn
next to another's (association).
"""

from __future__ import annotations

import math

import numpy as np

from smartshapes.errors import BadInput

__all__ = ["multitype_thomas", "DEFAULT_THOMAS_TYPES"]

#: (name, expected count, offspring per cluster, cluster sd in units of the window side)
DEFAULT_THOMAS_TYPES = (
    ("oak", 560, 14, 0.018),
    ("beech", 420, 10, 0.025),
    ("birch", 360, 18, 0.012),
    ("pine", 300, 6, 0.035),
    ("hazel", 220, 11, 0.015),
    ("yew", 140, 7, 0.02),
)


def multitype_thomas(
    rng: np.random.Generator,
    *,
    extent=(0.0, 100.0, 0.0, 100.0),
    types=DEFAULT_THOMAS_TYPES,
    segregation: float = 0.06,
    associate: dict | None = None,
):
    """A multitype Thomas pattern with segregated types, as a :class:`World`.

    Parameters
    ----------
    rng : numpy.random.Generator
    extent : (xmin, xmax, ymin, ymax)
    types : sequence of (name, count, offspring, sigma)
        Per type: expected number of points, mean offspring per parent (Poisson), and the
        Gaussian cluster sd as a fraction of the window's smaller side.
    segregation : float
        A parent is rejected (up to 50 tries) when it lies closer than this fraction of the side
        to a parent of another type, so the types' clusters avoid each other.
    associate : dict name -> other name, optional
        Parents of ``name`` are drawn around the parents of ``other`` (sd 2 sigma of ``name``)
        instead of uniformly: cross-type attraction. Default ``{"hazel": "oak"}``.

    Returns
    -------
    World
        Points inside the extent (offspring falling outside are dropped; parents are drawn in the
        window grown by 4 sigma so the edges are not thinned).
    """
    from smartshapes.worldbrush.world import World, as_extent

    x0, x1, y0, y1 = as_extent(extent)
    side = min(x1 - x0, y1 - y0)
    associate = {"hazel": "oak"} if associate is None else dict(associate)
    names = [str(t[0]) for t in types]
    if len(set(names)) != len(names):
        raise BadInput("multitype_thomas: type names must be distinct")
    parents: dict[str, np.ndarray] = {}
    xy, kind = [], []
    for ti, (name, count, off, sig) in enumerate(types):
        if not (count > 0 and off > 0 and sig > 0):
            raise BadInput(f"multitype_thomas: type {name!r} needs a positive count, offspring and sigma")
        s = float(sig) * side
        m = 4.0 * s
        gx0, gx1, gy0, gy1 = x0 - m, x1 + m, y0 - m, y1 + m
        grown = (gx1 - gx0) * (gy1 - gy0)
        kappa = count / off / ((x1 - x0) * (y1 - y0))
        n_par = rng.poisson(kappa * grown)
        others = [p for k, p in parents.items() if k != name]
        other = np.vstack(others) if others else np.zeros((0, 2))
        host = associate.get(name)
        P = np.empty((n_par, 2))
        for i in range(n_par):
            for _ in range(50):
                if host is not None and host in parents and len(parents[host]):
                    c = parents[host][rng.integers(len(parents[host]))] + rng.normal(0.0, 2.0 * s, 2)
                else:
                    c = np.array([gx0 + rng.random() * (gx1 - gx0), gy0 + rng.random() * (gy1 - gy0)])
                if host is not None or len(other) == 0 or np.min(np.hypot(*(other - c).T)) >= segregation * side:
                    break
            P[i] = c
        parents[name] = P
        n_off = rng.poisson(off, n_par)
        C = np.repeat(P, n_off, axis=0) + rng.normal(0.0, s, (int(n_off.sum()), 2))
        C = C[(C[:, 0] >= x0) & (C[:, 0] < x1) & (C[:, 1] >= y0) & (C[:, 1] < y1)]
        xy.append(C)
        kind.append(np.full(len(C), ti, dtype=np.int32))
    if not math.isfinite(segregation) or segregation < 0:
        raise BadInput(f"multitype_thomas: segregation must be a finite fraction >= 0, got {segregation}")
    return World((x0, x1, y0, y1), names, np.vstack(xy), np.concatenate(kind))
