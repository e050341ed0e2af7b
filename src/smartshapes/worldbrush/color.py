"""Colors, the interaction matrix, the palette and the pipette (thesis 3.3.1.2, 3.3.5.1).

A **color** is the set of descriptors of a homogeneous zone: for every element type of the zone
its intensity (elements per unit area) and its correlation functions -- PCFs against itself and
against every lower type, GCFs against each graph type, MCFs against each map -- plus the
**interaction matrix** saying which of them synthesis uses (3.3.5.1: which type depends on which,
and through which descriptor). The default matrix is every type on itself and on all lower types
by PCF; ``interactions="auto"`` keeps the descriptors whose :func:`significance` against the
constant-1 reference exceeds a threshold (the automatic selection 3.3.5.1 proposes).

The **pipette** learns a color from a user zone (:func:`pipette`); a **palette** stores named
colors (:class:`Palette`, saved as JSON by :mod:`smartshapes.worldbrush.io`). A color carries its
calibrated synthesis model once :meth:`Color.calibrated` has been called (the CLI's pipette does
it), so painting does not recalibrate.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from smartshapes.errors import BadInput
from smartshapes.worldbrush.descriptors import (
    GCF,
    MCF,
    PCF,
    descriptor_from_dict,
    factor_pcf,
    gcf_histogram,
    mcf_histogram,
    pcf_histogram,
    significance,
)
from smartshapes.worldbrush.zones import Zone

if TYPE_CHECKING:  # synthesis imports this module
    from smartshapes.worldbrush.synthesis import SynthesisModel

__all__ = [
    "Color",
    "Palette",
    "pipette",
    "require_model",
    "default_interactions",
    "parse_interactions",
    "PCF_BIN_FACTOR",
    "PCF_RANGE_FACTOR",
    "SIGNIFICANCE_THRESHOLD",
]

#: PCF bin width = PCF_BIN_FACTOR / sqrt(lambda_b); range = PCF_RANGE_FACTOR / sqrt(lambda_b)
PCF_BIN_FACTOR = 0.05
PCF_RANGE_FACTOR = 2.5
#: descriptors scoring at least this (noise units, see descriptors.significance) are significant
SIGNIFICANCE_THRESHOLD = 3.0
_ATTRIBUTE_SAMPLES = 512


def default_interactions(types: Sequence[str]) -> list[str]:
    """Every type on itself and on every lower type, by PCF (the default interaction matrix).

    The pipette's default also activates the GCFs of the zone's graphs that are significant
    (:func:`significance` >= the threshold): elements follow the roads and rivers they are
    measurably related to.
    """
    return [f"pcf:{a}:{b}" for i, a in enumerate(types) for b in types[: i + 1]]


def parse_interactions(text: str, types: Sequence[str]) -> list[str]:
    """``"tree:pcf:tree,tree:pcf:house,tree:gcf:river"`` -> descriptor keys (``A:KIND:B`` items).

    ``A`` depends on ``B`` through KIND (pcf: B a type not higher than A; gcf: B a graph type;
    mcf: B a map).
    """
    keys = []
    for item in str(text).replace(" ", "").split(","):
        if not item:
            continue
        parts = item.split(":")
        if len(parts) != 3 or parts[1] not in ("pcf", "gcf", "mcf"):
            raise BadInput(f"interaction {item!r}: write TYPE:pcf:TYPE, TYPE:gcf:GRAPHTYPE or TYPE:mcf:MAP")
        a, kind, b = parts
        if a not in types:
            raise BadInput(f"interaction {item!r}: unknown type {a!r}; the color has {', '.join(types)}")
        if kind == "pcf":
            if b not in types:
                raise BadInput(f"interaction {item!r}: unknown type {b!r}; the color has {', '.join(types)}")
            if types.index(b) > types.index(a):
                raise BadInput(
                    f"interaction {item!r}: {a} can only depend on itself or lower types, and {b} is higher (type order: {', '.join(types)})"
                )
        keys.append(f"{kind}:{a}:{b}")
    return keys


@dataclass
class Color:
    """A learned distribution 'color'.

    Attributes
    ----------
    name : str
    types : list of str
        The types it paints, low to high.
    intensity : dict type -> float
        Elements per unit area.
    descriptors : dict key -> PCF | GCF | MCF
        Every descriptor the pipette measured (``"pcf:tree:house"``, ``"gcf:tree:river"``, ...).
    active : list of str
        The interaction matrix: the descriptor keys synthesis uses.
    area : float
        Area of the zone it was learned from.
    attributes : dict type -> {"angle"|"radius"|"mark": list of float}
        Sampled attribute values new elements draw from.
    model : SynthesisModel or None
        The calibrated model (:meth:`calibrated`).
    source : dict
        Where it was learned (file, zone), for the record.
    graphs : dict
        The graph stencil: the pieces of road or river inside the learned zone, relative to its
        bounding box (:func:`smartshapes.worldbrush.graphs.graph_stencil`); pasting lays them.
    """

    name: str
    types: list[str]
    intensity: dict[str, float]
    descriptors: dict[str, PCF | GCF | MCF] = field(default_factory=dict)
    active: list[str] = field(default_factory=list)
    area: float = 0.0
    attributes: dict[str, dict] = field(default_factory=dict)
    model: SynthesisModel | None = None
    source: dict = field(default_factory=dict)
    graphs: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise BadInput("a color needs a non-empty name")
        missing = [k for k in self.active if k not in self.descriptors]
        if missing:
            raise BadInput(f"color {self.name!r}: active interactions {missing} have no descriptor; measure them with the pipette")

    def __repr__(self) -> str:
        dens = ", ".join(f"{t}={self.intensity[t]:.4g}" for t in self.types)
        return f"Color({self.name!r}, intensities {dens}; {len(self.active)} active descriptors{', calibrated' if self.model is not None else ''})"

    def active_descriptors(self, t: str) -> list:
        """The active descriptors of type ``t`` (its row of the interaction matrix)."""
        return [self.descriptors[k] for k in self.active if k.split(":")[1] == t]

    def significance(self) -> dict[str, float]:
        """Significance score of every descriptor (noise units against the constant-1 reference)."""
        return {k: significance(d) for k, d in self.descriptors.items()}

    def _copy(self, **changes: Any) -> Color:
        """A copy with fresh lists and dicts of its own (types, intensity, descriptors, active, source), fields in ``changes`` replaced."""
        fresh = dataclasses.replace(
            self,
            types=list(self.types),
            intensity=dict(self.intensity),
            descriptors=dict(self.descriptors),
            active=list(self.active),
            source=dict(self.source),
        )
        return dataclasses.replace(fresh, **changes) if changes else fresh

    def with_interactions(self, active: Iterable[str]) -> Color:
        """A copy with another interaction matrix (the calibrated model is dropped)."""
        return self._copy(active=list(active), model=None)

    def renamed(self, name: str) -> Color:
        return self._copy(name=name)

    def calibrated(self, *, rng: np.random.Generator, **kwargs) -> Color:
        """A copy with its synthesis model calibrated (:func:`smartshapes.worldbrush.synthesis.calibrate`)."""
        from smartshapes.worldbrush.synthesis import calibrate

        return self._copy(model=calibrate(self, rng=rng, **kwargs))

    def require_model(self):
        if self.model is None:
            raise BadInput(
                f"color {self.name!r} has no calibrated synthesis model; calibrate it first (Color.calibrated, or `smartshapes worldbrush pipette` which does it)"
            )
        return self.model

    # --- serialisation -------------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "types": list(self.types),
            "intensity": dict(self.intensity),
            "area": self.area,
            "active": list(self.active),
            "descriptors": {k: d.to_dict() for k, d in self.descriptors.items()},
            "attributes": self.attributes,
            "model": None if self.model is None else self.model.to_dict(),
            "source": self.source,
            "graphs": self.graphs,
        }

    @classmethod
    def from_dict(cls, d: dict, *, where: str = "color") -> Color:
        from smartshapes.worldbrush.synthesis import SynthesisModel

        try:
            model = d.get("model")
            return cls(
                str(d["name"]),
                [str(t) for t in d["types"]],
                {str(k): float(v) for k, v in d["intensity"].items()},
                {str(k): descriptor_from_dict(v) for k, v in d.get("descriptors", {}).items()},
                [str(k) for k in d.get("active", [])],
                float(d.get("area", 0.0)),
                {str(k): dict(v) for k, v in d.get("attributes", {}).items()},
                None if model is None else SynthesisModel.from_dict(model),
                dict(d.get("source", {})),
                _graph_stencil_from(d.get("graphs") or {}),
            )
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            raise BadInput(f"{where}: malformed color record ({type(e).__name__}: {e}); expected name, types, intensity, descriptors") from None


def require_model(color: Color):
    """The calibrated synthesis model of ``color``: BadInput if it is not a Color or has no model."""
    if not isinstance(color, Color):
        raise BadInput(f"expected a color, got {type(color).__name__}")
    return color.require_model()


def _graph_stencil_from(d: dict) -> dict:
    if not d:
        return {}
    size = [float(v) for v in d["size"]]
    return {"size": size, "graphs": [{"type": str(g["type"]), "points": [[float(a), float(b)] for a, b in g["points"]]} for g in d.get("graphs", [])]}


class Palette:
    """Named colors (the color container of the painting metaphor), in insertion order."""

    def __init__(self, colors: Iterable[Color] = ()):
        self.colors: dict[str, Color] = {}
        for c in colors:
            self.add(c)

    def __len__(self) -> int:
        return len(self.colors)

    def __contains__(self, name: str) -> bool:
        return name in self.colors

    def __iter__(self):
        return iter(self.colors.values())

    def names(self) -> list[str]:
        return list(self.colors)

    def add(self, color: Color, *, replace: bool = True) -> None:
        if not isinstance(color, Color):
            raise BadInput(f"a palette holds colors, got {type(color).__name__}")
        if not replace and color.name in self.colors:
            raise BadInput(f"the palette already has a color named {color.name!r}")
        self.colors[color.name] = color

    def get(self, name: str) -> Color:
        if name not in self.colors:
            known = ", ".join(self.colors) or "none yet (use the pipette)"
            raise BadInput(f"unknown color {name!r}; the palette has: {known}")
        return self.colors[name]

    def remove(self, name: str) -> None:
        self.get(name)
        del self.colors[name]

    def copy(self) -> Palette:
        return Palette(self.colors.values())

    def to_dict(self) -> dict:
        return {"format": "smartshapes.palette", "version": 1, "colors": [c.to_dict() for c in self.colors.values()]}

    @classmethod
    def from_dict(cls, d: dict, *, where: str = "palette") -> Palette:
        if not isinstance(d, dict) or d.get("format") != "smartshapes.palette":
            raise BadInput(f'{where}: not a smartshapes palette (expected "format": "smartshapes.palette")')
        cols = d.get("colors", [])
        if not isinstance(cols, list):
            raise BadInput(f"{where}: 'colors' must be a list of color records")
        return cls(Color.from_dict(c, where=f"{where}: color {i}") for i, c in enumerate(cols))


# =============================================================================================
# The pipette
# =============================================================================================


def _pcf_bins(lam_b: float, zone: Zone, bin_factor: float, range_factor: float) -> tuple[float, int]:
    w = bin_factor / math.sqrt(lam_b)
    B = int(math.ceil(range_factor / bin_factor))
    if zone.rect is not None:
        x0, y0, x1, y1 = zone.rect
        limit = 0.5 * min(x1 - x0, y1 - y0)
    else:
        limit = 0.5 * math.sqrt(zone.area)
    B = max(1, min(B, int(limit / w)))
    return w, B


def _inhomogeneous_pcfs(descriptors: dict, active: list[str], world, zone) -> None:
    """Divide, in place, the active PCFs of the types that follow a graph or a map by the PCF their factors alone produce.

    A type whose GCF (MCF) is active is painted with an intensity that follows the graph (map),
    which by itself makes its elements close to each other (rocks within 5 m of a river are all
    near the river). Its homogeneous PCF counts that as clustering too, so synthesis applied the
    concentration twice and gathered the elements in clumps along the graph (the demo's
    riverbank). The PCF the synthesis model needs is the excess over what the factors give:
    ``g(r) / c(r)`` with ``c(r) = E[v_a(x) v_b(y)]`` over pairs at distance r in the zone
    (:func:`descriptors.factor_pcf`), ``v`` the product of a type's active GCF/MCF likelihood ratios --
    the same factors painting multiplies in. For an inhomogeneous Poisson pattern this is 1.
    It is a model-consistent version of the inhomogeneous PCF of Baddeley, Møller and
    Waagepetersen (2000): weighting each pair by ``1 / (v_i v_j)`` instead misreads coarse GCF
    bins (houses 3-8 m off a road, GCF bins of 7 m: 0.2 at every distance). Calibration tunes
    the interactions to it in a square without graphs; significance stays the homogeneous one.
    """
    factors: dict[str, list[GCF | MCF]] = {}  # type a -> its GCF and MCF factors
    for k in active:
        d = descriptors.get(k)
        if k.startswith(("gcf:", "mcf:")) and d is not None:
            factors.setdefault(d.a, []).append(d)
    if not factors:
        return

    def intensity(t):
        fs = factors.get(t, [])

        def v(Q):
            out = np.ones(len(Q))
            for f in fs:
                out *= f.relative_intensity(Q, world.segments(f.graph)) if isinstance(f, GCF) else f.relative_intensity(Q, world.maps[f.map])
            return out

        return v

    for k in active:
        d = descriptors.get(k)
        if not isinstance(d, PCF) or not (factors.get(d.a) or factors.get(d.b)):
            continue
        c = factor_pcf(zone, d.bin_width, d.n_bins, intensity(d.a), intensity(d.b))
        values = np.where(np.asarray(d.values) > 0, np.asarray(d.values, dtype=np.float64) / np.maximum(c, 1e-6), 0.0)
        descriptors[k] = PCF(d.a, d.b, d.bin_width, values, d.counts, d.expected)


def pipette(
    world,
    zone: Zone,
    name: str,
    *,
    types: Sequence[str] | None = None,
    interactions: str | Sequence[str] | None = None,
    bin_factor: float = PCF_BIN_FACTOR,
    range_factor: float = PCF_RANGE_FACTOR,
    graph_bins: int | None = None,
    map_bins: int | None = None,
    threshold: float = SIGNIFICANCE_THRESHOLD,
    source: dict | None = None,
) -> Color:
    """Learn a color from the elements of ``world`` inside ``zone`` (the pipette tool).

    Parameters
    ----------
    world : World
    zone : Zone
        The user zone (rectangle or polygon); it must lie inside the world's extent.
    name : str
        The color's name in the palette.
    types : sequence of str, optional
        Types to learn (default: every type with an element in the zone), kept in world order.
    interactions : None, "default", "auto", "A:pcf:B,..." or list of keys
        The interaction matrix: default PCFs on self and lower types; ``"auto"`` the significant
        descriptors (:func:`significance` >= ``threshold``); or explicit keys.
    bin_factor, range_factor : float
        PCF bin width ``bin_factor / sqrt(lambda_b)`` and range ``range_factor / sqrt(lambda_b)``
        (distances normalised by the bin width; capped at half the zone).
    graph_bins, map_bins : int, optional
        Bins of the GCF and MCF histograms (default about sqrt(n)).

    Returns
    -------
    Color
        Without a synthesis model (call :meth:`Color.calibrated`).
    """
    from smartshapes.worldbrush.world import World

    if not isinstance(world, World):
        raise BadInput(f"the pipette needs a World, got {type(world).__name__}")
    if zone.is_empty:
        raise BadInput("the pipette zone is empty (zero area)")
    if not zone.within_extent(world.extent):
        raise BadInput(f"the pipette zone {list(zone.extent)} is not inside the world extent {list(world.extent)}; pick a zone inside the world")
    inside = zone.contains(world.xy)
    present = [t for t in world.types if np.any(inside & (world.kind == world.type_index(t)))]
    if types is None:
        types = present
    else:
        for t in types:
            world.type_index(t)
        types = [t for t in world.types if t in set(types)]
        empty = [t for t in types if t not in present]
        if empty:
            raise BadInput(f"the pipette zone holds no element of type {', '.join(empty)}; choose a zone where they are")
    if not types:
        raise BadInput(f"the pipette zone {list(zone.extent)} holds no elements; choose a zone with some")
    area = zone.area
    pts = {t: world.xy[inside & (world.kind == world.type_index(t))] for t in types}
    lam = {t: len(pts[t]) / area for t in types}
    descriptors: dict[str, PCF | GCF | MCF] = {}
    d: PCF | GCF | MCF
    for i, a in enumerate(types):
        for b in types[: i + 1]:
            if a == b and len(pts[a]) < 2:
                continue
            w, B = _pcf_bins(lam[b], zone, bin_factor, range_factor)
            d = pcf_histogram(pts[a], zone, w, B, points_b=None if a == b else pts[b], a=a, b=b)
            descriptors[d.key] = d
        for gt in world.graph_types():
            d = gcf_histogram(pts[a], world.segments(gt), zone, n_bins=graph_bins, a=a, graph=gt)
            descriptors[d.key] = d
        for mname, hm in world.maps.items():
            d = mcf_histogram(pts[a], hm, zone, n_bins=map_bins, a=a, map_name=mname)
            descriptors[d.key] = d
    z = {k: significance(d) for k, d in descriptors.items()}
    if interactions is None or interactions == "default":
        active = [k for k in default_interactions(types) if k in descriptors]
        # the graphs of the zone: a type follows a graph type where its GCF is significant
        active += [k for k in descriptors if k.startswith("gcf:") and z[k] >= threshold]
    elif interactions == "auto":
        active = [k for k in descriptors if z[k] >= threshold]
    elif isinstance(interactions, str):
        active = parse_interactions(interactions, types)
    else:
        active = list(interactions)
    missing = [k for k in active if k not in descriptors]
    if missing:
        raise BadInput(
            f"interactions {missing} cannot be measured in this zone (a type with one element has no PCF with itself; graphs and maps must exist)"
        )
    _inhomogeneous_pcfs(descriptors, active, world, zone)
    attributes = {}
    for t in types:
        m = inside & (world.kind == world.type_index(t))
        att = {}
        for key in ("angle", "radius", "mark"):
            v = getattr(world, key)[m]
            v = v[np.isfinite(v)]
            if len(v):
                att[key] = v[:_ATTRIBUTE_SAMPLES].tolist()
        attributes[t] = att
    src = {"zone": zone.to_dict(), **(source or {})}
    from smartshapes.worldbrush.graphs import graph_stencil

    stencil = graph_stencil(world, zone) if world.graphs else {}
    return Color(str(name), list(types), lam, descriptors, active, area, attributes, None, src, stencil if stencil.get("graphs") else {})
