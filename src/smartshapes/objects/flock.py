"""Procedural flocks of birds for the flock grammar (thesis 3.4.4.4, Fig. 3.39).

A flock is ``Element("flock", {"bird_radius": r, ...})`` whose children are ``"bird"`` elements
(``position`` (3,), unit ``heading`` (3,), ``size`` (a scale: the bird's contact radius is
``bird_radius * size``), ``colour``). Positions are a jittered cubic lattice inside an ellipsoid
(spacing ``a``, jitter ``0.15 a``), so no two birds touch when ``bird_radius < 0.35 a``; headings
share the flock's direction up to a small random turn.
"""

from __future__ import annotations

import numbers

import numpy as np

from smartshapes.core.element import Element
from smartshapes.errors import BadInput
from smartshapes.objects.colours import BIRD_COLOUR

__all__ = ["flock", "BIRD_COLOUR"]


def flock(n: int = 300, *, seed: int = 0, spacing: float = 1.5, altitude: float = 25.0, center=(0.0, 0.0), id_prefix: str = "flock") -> Element:
    """About ``n`` birds in an ellipsoidal cloud at ``altitude`` m (deterministic in ``seed``).

    >>> f = flock(100, seed=1)
    >>> f.type, f.children[0].type
    ('flock', 'bird')
    """
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or not 2 <= n <= 2_000_000:
        raise BadInput(f"flock size must be an integer from 2 to 2000000, got {n!r}")
    if not (np.isfinite(spacing) and spacing > 0):
        raise BadInput(f"bird spacing must be > 0 m, got {spacing!r}")
    rng = np.random.default_rng(seed)
    axes = np.array([2.0, 1.2, 0.6])  # ellipsoid proportions
    vol_per = spacing**3
    scale = (n * vol_per / (4.0 / 3.0 * np.pi * np.prod(axes))) ** (1.0 / 3.0)
    R = axes * scale
    k = np.ceil(R / spacing).astype(int) + 1
    g = np.stack(np.meshgrid(*[np.arange(-m, m + 1) for m in k], indexing="ij"), axis=-1).reshape(-1, 3) * spacing
    g = g[np.sum((g / R) ** 2, axis=1) <= 1.0]
    g = g + rng.uniform(-0.15, 0.15, g.shape) * spacing
    order = np.argsort(np.sum((g / R) ** 2, axis=1), kind="stable")[:n]
    P = g[order] + np.array([center[0], center[1], altitude])
    base = np.array([1.0, 0.3, 0.0])
    H = base + rng.normal(0, 0.15, P.shape)
    H /= np.linalg.norm(H, axis=1, keepdims=True)
    root = Element("flock", {"bird_radius": 0.3 * spacing, "seed": int(seed)}, id=id_prefix)
    for i in range(len(P)):
        root.add_child(Element("bird", {"position": P[i], "heading": H[i], "size": 1.0, "colour": BIRD_COLOUR.copy()}, id=f"{id_prefix}.b{i}"))
    return root
