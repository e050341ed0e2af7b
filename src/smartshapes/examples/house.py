"""Procedural houses and villages for the house and village grammars (thesis 3.4.4.3, 3.4.4.4; Figs. 3.36, 3.38).

:func:`house` is a random coherent house (footprint, floors, windows, roof) built by
:func:`smartshapes.grammars.library.house.build_house`; :func:`village` scatters houses on a
jittered hexagonal lattice (so footprints never overlap) inside an outline, with the village's
spacing learned from the result and its total floor area recorded (the quantity the village
grammar keeps when houses merge and split).
"""

from __future__ import annotations

import numbers

import numpy as np

from smartshapes.core.element import Element
from smartshapes.errors import BadInput

__all__ = ["house", "village"]


def house(*, seed: int = 0, floors: int | None = None, origin=(0.0, 0.0, 0.0), footprint: str = "rect", id: str = "house") -> Element:
    """A random coherent house (deterministic in ``seed``); ``floors`` defaults to 1-3 at random.

    ``footprint``: "rect", "L", "T" or "U" (orthogonal polygons, :func:`smartshapes.grammars.library.house.footprint_polygon`).

    >>> h = house(seed=2, floors=3)
    >>> [c.type for c in h.children]
    ['floor', 'floor', 'floor', 'roof']
    """
    from smartshapes.grammars.library.house import build_house

    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise BadInput(f"seed must be an integer >= 0, got {seed!r}")
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 4)) if floors is None else floors
    return build_house(
        origin=origin,
        yaw=float(rng.uniform(-0.3, 0.3)),
        width=float(rng.uniform(7.0, 11.0)),
        depth=float(rng.uniform(5.5, 8.0)),
        floors=n,
        floor_height=float(rng.uniform(2.7, 3.3)),
        roof_height=float(rng.uniform(2.0, 3.2)),
        windows_per_wall=int(rng.integers(1, 3)),
        footprint=footprint,
        id=id,
    )


def village(n: int = 24, *, seed: int = 0, spacing: float = 16.0, center=(0.0, 0.0), id_prefix: str = "village") -> Element:
    """About ``n`` houses ``spacing`` m apart inside an outline centred on ``center`` (deterministic in ``seed``)."""
    from smartshapes.examples.forest import hex_points
    from smartshapes.grammars.library.distribution import learn_spacing
    from smartshapes.grammars.library.house import build_house, floor_area

    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or not 3 <= n <= 100_000:
        raise BadInput(f"village size must be an integer from 3 to 100000, got {n!r}")
    if not (np.isfinite(spacing) and spacing >= 12.0):
        raise BadInput(f"house spacing must be at least 12 m (houses are up to 11 m wide), got {spacing!r}")
    rng = np.random.default_rng(seed)
    P, outline = hex_points(n, spacing, rng=rng, jitter=0.1)
    c = np.asarray(center, dtype=np.float64).reshape(2)
    P, outline = P + c, outline + c
    root = Element("village", {"boundary": outline, "ground": 0.0, "seed": int(seed), "next_house": len(P)}, id=id_prefix)
    for k, (x, y) in enumerate(P):
        s = spacing / 16.0
        root.add_child(
            build_house(
                origin=(float(x), float(y), 0.0),
                yaw=float(rng.uniform(-0.25, 0.25)),
                width=float(rng.uniform(7.0, 10.0) * s),
                depth=float(rng.uniform(5.5, 7.5) * s),
                floors=int(rng.integers(1, 4)),
                floor_height=float(rng.uniform(2.7, 3.3)),
                roof_height=float(rng.uniform(2.0, 3.0)),
                windows_per_wall=int(rng.integers(1, 3)),
                id=f"{id_prefix}.h{k}",
            )
        )
    d_detail, r_max = learn_spacing(P, outline)
    root.params.update(d_detail=d_detail, r_max=r_max, total_floor_area=float(sum(floor_area(h) for h in root.children)))
    return root
