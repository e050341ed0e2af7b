"""The slope-flow waterfall classification (thesis 4.2.3, Table 4.1, Fig. 4.18) and segment hydraulics.

Each fine segment has a slope and a flow; its type ``kappa`` is the **nearest archetype** of
Table 4.1 in the slope-flow diagram, whose regions are the Voronoi cells of the archetypes.
The diagram's axes are normalised to comparable ranges: slope / 90 degrees and flow as a
fraction of ``max_flow`` (the table gives flows as percentages of a maximal flow), so one
degree weighs like 1/90 of the full flow range.

The coarse category is the user's choice of controller: a contact segment takes the nearest
*contact* archetype and a free-fall segment the nearest *free-fall* archetype. When the nearest
archetype over all ten belongs to the other category the segment is **implausible** (drawn in
red, 4.2.2.3): a free fall over flat ground, a contact down a cliff.

Hydraulics (4.2.2.3, Fig. 4.7): a segment is a closed pipe of triangular section with
``gamma = delta * epsilon * zeta / 2`` (Eq. 4.6). The thesis sets ``delta = k s`` (``k = 10``)
and ``zeta = f_d = gamma / 2``, so ``epsilon = 2 gamma / (delta zeta) = 4 / (k s)``: a width
that ignores the flow, against its own Fig. 4.8. By default width and depth come from Leopold
and Maddock's hydraulic geometry instead and the speed from Eq. 4.6 (see
:func:`segment_hydraulics`; the literal reading is ``params.hydraulics = "eq46"``). The slope
``s`` here is the drop per unit length of the segment (the sine of its inclination), which
keeps ``delta`` finite for vertical falls and equals the grade for gentle ones.
"""

from __future__ import annotations

import numpy as np

from smartshapes.errors import BadInput

__all__ = [
    "TYPES",
    "CONTACT_TYPES",
    "FREE_FALL_TYPES",
    "POOL_TYPE",
    "ARCHETYPES",
    "APPEARANCE",
    "classify",
    "segment_hydraulics",
    "type_index",
]

#: the ten fine-scale types of Table 4.1 (free falls first, as in the table)
TYPES: tuple[str, ...] = ("ribbon", "plunge", "ledge", "cataract", "stream", "river", "rapid", "horsetail", "cascade", "block")
FREE_FALL_TYPES = TYPES[:4]
CONTACT_TYPES = TYPES[4:]
#: type index used for pool parts of the mesh and maps
POOL_TYPE = len(TYPES)

#: Table 4.1 inputs: (slope in degrees, flow in % of the maximal flow)
ARCHETYPES = np.array(
    [
        [90.0, 10.0],  # ribbon
        [90.0, 20.0],  # plunge
        [90.0, 50.0],  # ledge
        [90.0, 80.0],  # cataract
        [10.0, 20.0],  # stream
        [5.0, 50.0],  # river
        [10.0, 50.0],  # rapid
        [50.0, 20.0],  # horsetail
        [30.0, 30.0],  # cascade
        [50.0, 60.0],  # block
    ]
)
#: Table 4.1 outputs, columns foam, rocks, waves (disturbance), particles; a last row for pools
APPEARANCE = np.array(
    [
        [0.0, 0.3, 0.0, 0.0],  # ribbon
        [1.0, 0.4, 0.0, 0.2],  # plunge
        [0.0, 0.5, 0.0, 0.5],  # ledge
        [1.0, 1.0, 1.0, 1.0],  # cataract
        [0.0, 0.2, 0.0, 0.0],  # stream
        [0.0, 0.2, 0.1, 0.0],  # river
        [0.2, 0.5, 0.5, 0.0],  # rapid
        [1.0, 0.0, 0.0, 0.0],  # horsetail
        [0.5, 1.0, 1.0, 0.0],  # cascade
        [1.0, 0.0, 0.2, 0.0],  # block
        [0.0, 0.0, 0.1, 0.0],  # pool (not in Table 4.1: calm water, a little disturbance)
    ]
)
APPEARANCE_NAMES = ("foam", "rocks", "waves", "particles")

_SCALE = np.array([90.0, 100.0])  # diagram axis ranges (degrees, percent)
_FF = np.arange(4)
_CT = np.arange(4, 10)


def type_index(name: str) -> int:
    """Index of a type name in :data:`TYPES` (``"pool"`` gives :data:`POOL_TYPE`)."""
    if name == "pool":
        return POOL_TYPE
    try:
        return TYPES.index(name)
    except ValueError:
        raise BadInput(f"unknown waterfall type {name!r}; types are {', '.join(TYPES)} and pool") from None


def classify(slope_deg: np.ndarray, flow_pct: np.ndarray, free_fall: np.ndarray | bool) -> tuple[np.ndarray, np.ndarray]:
    """Nearest archetype in the slope-flow diagram within each segment's category.

    Parameters
    ----------
    slope_deg : (n,) float
        Inclination in degrees (0 flat, 90 vertical).
    flow_pct : (n,) float
        Flow in percent of the maximal flow (clipped to [0, 100]).
    free_fall : (n,) bool or bool
        Category imposed by the controller type.

    Returns
    -------
    kappa : (n,) int
        Index into :data:`TYPES`.
    implausible : (n,) bool
        The nearest archetype of all ten is of the other category.

    Examples
    --------
    >>> k, bad = classify(np.array([5.0, 88.0, 80.0]), np.array([45.0, 75.0, 15.0]), np.array([False, True, False]))
    >>> [TYPES[i] for i in k], bad.tolist()
    (['river', 'cataract', 'horsetail'], [False, False, True])
    """
    s = np.atleast_1d(np.asarray(slope_deg, dtype=np.float64))
    f = np.clip(np.atleast_1d(np.asarray(flow_pct, dtype=np.float64)), 0.0, 100.0)
    ff = np.broadcast_to(np.asarray(free_fall, dtype=bool), s.shape)
    q = np.stack([s, f], axis=-1) / _SCALE
    d = ((q[:, None, :] - ARCHETYPES[None] / _SCALE) ** 2).sum(axis=-1)
    nearest_all = d.argmin(axis=1)
    k_ff = _FF[d[:, _FF].argmin(axis=1)]
    k_ct = _CT[d[:, _CT].argmin(axis=1)]
    kappa = np.where(ff, k_ff, k_ct)
    implausible = (nearest_all < 4) != ff
    return kappa.astype(np.int64), implausible


def segment_hydraulics(
    slope: np.ndarray,
    flow: np.ndarray,
    *,
    k: float = 10.0,
    width_range: tuple[float, float] = (0.0, np.inf),
    model: str = "geometry",
    geometry: tuple[float, float, float, float] = (4.0, 0.5, 0.35, 0.4),
    max_depth: float = 10.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Speed, width and depth of segments from slope and flow (Fig. 4.7, Eq. 4.6).

    Parameters
    ----------
    slope : (n,) float
        Drop per unit length, > 0.
    flow : (n,) float
        m^3/s, > 0.
    model : {"geometry", "eq46"}
        ``"geometry"`` (default, our reading; issue 13): Leopold & Maddock's hydraulic geometry
        (1953), width ``epsilon = a Q^b`` and *mean* depth ``Y = c Q^f`` (``geometry = (a, b,
        c, f)``, default ``(4.0, 0.5, 0.35, 0.4)``: a 1 m^3/s stream 4 m wide and 0.35 m deep, a
        100 m^3/s river 40 m wide and 2.2 m deep); the triangular section of Fig. 4.7 has its
        deepest point at twice its mean depth, ``zeta = min(2 Y, max_depth)``; the speed then
        follows from Eq. 4.6 exactly, ``delta = 2 gamma / (epsilon zeta)`` (``Q^0.1 / (a c)``, a
        velocity exponent ``m = 1 - b - f = 0.1`` as in Leopold & Maddock). Width grows with flow
        as ``Q^0.5`` whatever the grid; no clamp (water narrower than a cell is rasterised with
        fractional coverage, :mod:`~smartshapes.waterfalls.maps`).
        ``"eq46"``: the thesis literally, ``delta = k s``, ``zeta = f_d = gamma / 2`` and
        ``epsilon = 2 gamma / (delta zeta) = 4 / (k s)`` from Eq. 4.6, clamped to
        ``width_range``; the width then does not depend on the flow at all, which contradicts
        the thesis's own Fig. 4.8 ("a bigger flow implies a larger fall").
    k : float
        ``delta = k s`` (``"eq46"`` only).
    width_range : (min, max)
        Clamp of the width in metres (``"eq46"`` only).
    max_depth : float
        Upper bound of ``zeta`` (metres, ``"geometry"``).

    Returns
    -------
    speed (m/s), width (m), depth (m): (n,) arrays; ``flow = speed * width * depth / 2``
    (Eq. 4.6) holds exactly for ``"geometry"``, and before the clamp for ``"eq46"``.

    Examples
    --------
    >>> _, w, d = segment_hydraulics(np.array([0.01, 0.01]), np.array([1.0, 100.0]))
    >>> w.round(2).tolist(), d.round(2).tolist()
    ([4.0, 40.0], [0.7, 4.42])
    """
    s = np.maximum(np.asarray(slope, dtype=np.float64), 1e-6)
    g = np.maximum(np.asarray(flow, dtype=np.float64), 0.0)
    if model == "eq46":
        speed = k * s
        depth = g / 2.0  # f_d(epsilon, gamma) = gamma / 2
        with np.errstate(divide="ignore", invalid="ignore"):
            width = np.where(depth > 0, 2.0 * g / (speed * depth), width_range[0])  # Eq. 4.6 solved for epsilon
        width = np.clip(width, width_range[0], width_range[1])
        return speed, width, depth
    if model != "geometry":
        raise BadInput(f"hydraulics model must be 'geometry' or 'eq46', got {model!r}")
    a, b, c, f = (float(v) for v in geometry)
    width = a * g**b  # Leopold & Maddock: w = a Q^b
    depth = np.minimum(2.0 * c * g**f, max_depth)  # triangular section: deepest = 2 x mean depth c Q^f
    with np.errstate(divide="ignore", invalid="ignore"):
        speed = np.where(width * depth > 0, 2.0 * g / (width * depth), 0.0)  # Eq. 4.6 solved for delta
    return speed, width, depth
