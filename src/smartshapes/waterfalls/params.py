"""Scene parameters of the waterfall pipeline: the thesis's constants and the choices it leaves open.

Every number the thesis gives keeps its value (4.2.2.3): cost weights ``w_g = 1``, ``w_a = 0.1``,
``w_r = 0.2`` (Eq. 4.3), detail size ``l = flow / sigma`` with ``sigma = 0.5``, speed
``delta = k s`` with ``k = 10``, depth ``f_d = flow / 2``. The others are our readings, each
documented on its field.

Units: metres, seconds, flows in m^3/s. Grid-relative sizes are given in cells and converted
with the terrain's cell size (:meth:`WaterfallParams.metres`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from smartshapes.errors import BadInput

__all__ = ["WaterfallParams"]


@dataclass(frozen=True)
class WaterfallParams:
    """Parameters of a waterfall scene (all have defaults; ``params`` in SCENE.json overrides them).

    Attributes
    ----------
    min_slope : float
        Minimum grade (drop / horizontal distance) between a control point and each successor
        (4.2.2.1; the thesis gives no value). 0.001 (1 m per km, a lowland river): steeper
        rivers follow their terrain, and a long reach on a flat valley floor is not forced
        into a trench.
    min_drop : float
        Minimum drop in metres along any arc, for free falls whose ends are vertically aligned.
    source_flow : float
        Flow (m^3/s) of an arc leaving a source when its controller sets no ``flow``.
    max_flow : float
        The flow that is 100 % in the slope-flow diagram (Table 4.1 gives flows as a percentage
        of a maximal flow).
    sigma : float
        Detail size ``l = flow / sigma`` (metres per m^3/s), 0.5 in the thesis.
    min_detail_cells : float
        Lower bound of ``l`` in cells: the terrain cannot steer a path finer than its cells.
    start_spacing : float
        The subdivision starts from the cardinal spline sampled every ``start_spacing * l``, so the
        fine path stays within about that distance of the user's curve (the thesis starts from
        the control polygon; Fig. 4.6).
    w_g, w_a, w_r : float
        Weights of the gradient, angle and random costs (Eq. 4.3).
    candidates : int
        Offsets tried per midpoint, evenly spaced in ``[-tau, tau]`` (odd, so 0 is one).
    max_turn : float
        Largest turning angle (degrees) a subdivision may create (see :mod:`.refinement`).
    k_speed : float
        ``delta = k * s`` (s = drop / segment length).
    tension : float
        Cardinal spline tension ``c`` in ``[0, 1)``: tangents ``(1 - c)(P[i+1] - P[i-1]) / 2``
        (0 = Catmull-Rom).
    samples_per_span : int
        Samples per spline span for display and for pool contours.
    hydraulics : str
        ``"geometry"`` (default): width ``a Q^b`` and mean depth ``c Q^f`` (Leopold & Maddock
        1953, coefficients ``width_coef``, ``width_exp``, ``depth_coef``, ``depth_exp``), speed
        from Eq. 4.6; ``"eq46"``: the thesis's literal ``delta = k s``, ``f_d = flow / 2`` and
        Eq. 4.6 for the width, clamped to ``[min_width_cells, max_width_cells]`` (see
        :func:`~smartshapes.waterfalls.classification.segment_hydraulics`).
    width_coef, width_exp, depth_coef, depth_exp : float
        ``a, b, c, f`` of the hydraulic geometry (metres and m^3/s): 4.0, 0.5, 0.35, 0.4.
    max_depth : float
        Bound of the riverbed depth ``zeta`` in metres (``"geometry"``).
    min_width_cells, max_width_cells : float
        Clamp of the width (cells) with ``hydraulics = "eq46"`` only: Eq. 4.6 with
        ``f_d = flow/2`` gives ``width = 4 / delta``, which only a clamp keeps visible on coarse
        DEMs. The pools' own rim half width is ``min_width_cells / 2`` cells in both models.
    slope_window : int
        Slopes used for the type and width are averaged over this many neighbouring segments
        (odd), so one cell of terrain noise does not flip a segment's type.
    pool_depth_factor : float
        Pool depth = this times the deepest arc touching the pool.
    bank_slope : float
        Rise per metre of the riverbank constraint just outside the water (4.2.2.4).
    bank_cells : float
        Width in cells of the bank ring that carries that constraint.
    bank_transition : float
        Bound of the terrain change, in riverbed depths: a riverbed cell moves by at most
        ``zeta (1 + bank_transition)``, a bank or band cell by ``zeta_near * bank_transition``
        (``zeta_near`` the depth of the nearest water; see :mod:`.terrain`).
    influence_cells : float
        Terrain farther than this (cells) from any water is left unchanged. 8: the change is
        bounded by the riverbed depth (:mod:`.terrain`), so its transition needs a few cells
        only; on a 90 m DEM a wider band would spread a metre-high bank over kilometres.
    overhang : float or None
        ``lambda`` of the overhang displacement, metres (None: 1.5 cells).
    fluid_steps : int
        Stable-fluid steps (Stam 1999) for the speed inside each pool.
    filter_cells : float
        Gaussian sigma (cells) of the filtering of the parameter maps at type transitions.
    fall_samples : int
        Samples along each free-fall curve.
    seed : int
        Seed of the Perlin noise of the random cost.
    """

    min_slope: float = 0.001
    min_drop: float = 0.01
    source_flow: float = 1.0
    max_flow: float = 10.0
    sigma: float = 0.5
    min_detail_cells: float = 1.0
    start_spacing: float = 8.0
    w_g: float = 1.0
    w_a: float = 0.1
    w_r: float = 0.2
    candidates: int = 9
    max_turn: float = 75.0
    k_speed: float = 10.0
    tension: float = 0.0
    samples_per_span: int = 8
    hydraulics: str = "geometry"
    width_coef: float = 4.0
    width_exp: float = 0.5
    depth_coef: float = 0.35
    depth_exp: float = 0.4
    max_depth: float = 10.0
    min_width_cells: float = 3.0
    max_width_cells: float = 24.0
    slope_window: int = 5
    pool_depth_factor: float = 2.0
    bank_slope: float = 0.25
    bank_cells: float = 1.5
    bank_transition: float = 1.0
    influence_cells: float = 8.0
    overhang: float | None = None
    fluid_steps: int = 20
    filter_cells: float = 1.5
    fall_samples: int = 12
    seed: int = 0

    def __post_init__(self) -> None:
        def positive(name: str, allow_zero: bool = False) -> None:
            v = getattr(self, name)
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and (v >= 0 if allow_zero else v > 0)
            if not ok:
                raise BadInput(f"params.{name} must be a {'non-negative' if allow_zero else 'positive'} number, got {v!r}")

        for name in (
            "max_turn",
            "min_slope",
            "source_flow",
            "max_flow",
            "sigma",
            "min_detail_cells",
            "start_spacing",
            "k_speed",
            "min_width_cells",
            "max_width_cells",
            "pool_depth_factor",
            "bank_cells",
            "influence_cells",
            "width_coef",
            "width_exp",
            "depth_coef",
            "depth_exp",
            "max_depth",
        ):
            positive(name)
        for name in ("min_drop", "w_g", "w_a", "w_r", "bank_slope", "filter_cells", "bank_transition"):
            positive(name, allow_zero=True)
        for name in ("candidates", "samples_per_span", "slope_window", "fluid_steps", "fall_samples", "seed"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise BadInput(f"params.{name} must be a non-negative integer, got {v!r}")
        if self.hydraulics not in ("geometry", "eq46"):
            raise BadInput(f"params.hydraulics must be 'geometry' or 'eq46', got {self.hydraulics!r}")
        if self.candidates < 3 or self.candidates % 2 == 0:
            raise BadInput(f"params.candidates must be an odd integer >= 3, got {self.candidates}")
        if self.slope_window < 1 or self.slope_window % 2 == 0:
            raise BadInput(f"params.slope_window must be an odd integer >= 1, got {self.slope_window}")
        if self.samples_per_span < 1 or self.fall_samples < 2:
            raise BadInput("params.samples_per_span must be >= 1 and params.fall_samples >= 2")
        if not 0.0 <= self.tension < 1.0:
            raise BadInput(f"params.tension must be in [0, 1), got {self.tension}")
        if self.max_width_cells < self.min_width_cells:
            raise BadInput(f"params.max_width_cells ({self.max_width_cells}) is below min_width_cells ({self.min_width_cells})")
        if self.overhang is not None:
            positive("overhang", allow_zero=True)
        if self.influence_cells <= self.bank_cells:
            raise BadInput(f"params.influence_cells ({self.influence_cells}) must exceed bank_cells ({self.bank_cells})")

    # --- conversions ------------------------------------------------------------------------
    def metres(self, cell: float) -> dict[str, float]:
        """Grid-relative sizes in metres for a terrain of square-ish cells of ``cell`` metres."""
        return {
            "min_detail": self.min_detail_cells * cell,
            "min_width": self.min_width_cells * cell,
            "max_width": self.max_width_cells * cell,
            "bank_width": self.bank_cells * cell,
            "influence": self.influence_cells * cell,
            "overhang": 1.5 * cell if self.overhang is None else float(self.overhang),
        }

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (JSON-ready)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any] | None, *, where: str = "params") -> "WaterfallParams":
        """Validated parameters from a dict; unknown keys are an error naming the known ones."""
        if d is None:
            return cls()
        if not isinstance(d, dict):
            raise BadInput(f"{where} must be an object of parameter values, got {type(d).__name__}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise BadInput(f"{where}: unknown parameter(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
        clean = {}
        for k, v in d.items():
            default = getattr(cls, k)
            if isinstance(default, int) and not isinstance(default, bool) and isinstance(v, float) and v.is_integer():
                v = int(v)
            if isinstance(default, float) and isinstance(v, int) and not isinstance(v, bool):
                v = float(v)
            clean[k] = v
        return cls(**clean)

    def with_(self, **changes: Any) -> "WaterfallParams":
        """A copy with some fields changed (validated)."""
        return replace(self, **changes)
