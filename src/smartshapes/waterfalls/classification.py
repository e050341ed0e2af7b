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
``gamma = delta * epsilon * zeta / 2`` (Eq. 4.6), speed ``delta = k s`` (``k = 10``) and depth
``zeta = f_d = gamma / 2``, so ``epsilon = 2 gamma / (delta zeta)``. The slope ``s`` here is the
drop per unit length of the segment (the sine of its inclination), which keeps ``delta`` finite
for vertical falls and equals the grade for gentle ones.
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
    d = (((q[:, None, :] - ARCHETYPES[None] / _SCALE) ** 2).sum(axis=-1))
    nearest_all = d.argmin(axis=1)
    k_ff = _FF[d[:, _FF].argmin(axis=1)]
    k_ct = _CT[d[:, _CT].argmin(axis=1)]
    kappa = np.where(ff, k_ff, k_ct)
    implausible = (nearest_all < 4) != ff
    return kappa.astype(np.int64), implausible


def segment_hydraulics(slope: np.ndarray, flow: np.ndarray, *, k: float = 10.0, width_range: tuple[float, float] = (0.0, np.inf)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Speed, width and depth of segments from slope and flow (Eq. 4.6).

    Parameters
    ----------
    slope : (n,) float
        Drop per unit length, > 0.
    flow : (n,) float
        m^3/s, > 0.
    k : float
        ``delta = k s``.
    width_range : (min, max)
        Clamp of the width (metres).

    Returns
    -------
    speed (m/s), width (m), depth (m): (n,) arrays, with ``flow = speed * width_eq6 * depth / 2``
    before the clamp.
    """
    s = np.maximum(np.asarray(slope, dtype=np.float64), 1e-6)
    g = np.asarray(flow, dtype=np.float64)
    speed = k * s
    depth = g / 2.0  # f_d(epsilon, gamma) = gamma / 2
    with np.errstate(divide="ignore", invalid="ignore"):
        width = np.where(depth > 0, 2.0 * g / (speed * depth), width_range[0])  # Eq. 4.6 solved for epsilon
    width = np.clip(width, width_range[0], width_range[1])
    return speed, width, depth
