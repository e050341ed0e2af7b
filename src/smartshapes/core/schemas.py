"""The schema of every JSON format smartshapes reads, in one place (see :mod:`smartshapes.core.validate`).

Each schema mirrors what the format's writer produces (``to_dict`` of the class named) and bounds
every number: coordinates and lengths to ``|x| <= 1e9`` (:data:`~smartshapes.core.validate.COORD`),
counts to what the algorithms can hold, probabilities to ``[0, 1]``. Readers call
:func:`smartshapes.core.io.load_json` with the format name (or rely on the file's ``"format"``
field); ``smartshapes info`` validates with the same schemas before describing a file.

============================  ==========================================================
format                        writer
============================  ==========================================================
``smartshapes.world``          :func:`smartshapes.worldbrush.io.world_to_dict`
``smartshapes.palette``        :meth:`smartshapes.worldbrush.color.Palette.to_dict`
``smartshapes.element``        :meth:`smartshapes.core.element.Element.to_json`
``smartshapes.waterfalls.scene``  :meth:`smartshapes.waterfalls.controllers.ControllerNetwork.to_dict`
``smartshapes.fluids.features``   :meth:`smartshapes.fluids.extraction.FeatureSet.save`
``smartshapes.parts.graph``    :func:`smartshapes.parts.shape_graph.graph_to_dict`
``smartshapes.parts.rules``    :meth:`smartshapes.parts.shape_graph.RuleTable.to_dict`
``smartshapes.parts.cuts``     :meth:`smartshapes.parts.matching.CutSearch.to_dict`
``smartshapes.parts.labels``   the labels sidecar of :func:`smartshapes.parts.assembly.load_assembly`
``smartshapes.heightmap.png``  the ``smartshapes`` text chunk of :func:`smartshapes.core.io.save_heightmap`
============================  ==========================================================
"""

from __future__ import annotations

import math
import re
from typing import Any

from smartshapes.core.validate import (
    BIG,
    COORD,
    Any_,
    Arr,
    Bool,
    Int,
    Limits,
    Map,
    Num,
    Nullable,
    Obj,
    OneOf,
    Schema,
    SchemaError,
    Str,
    Tup,
    describe_kind,
    register_schema,
)

__all__ = [
    "NAME",
    "ID",
    "coord",
    "length",
    "WORLD",
    "PALETTE",
    "ELEMENT",
    "SCENE",
    "FEATURES",
    "PARTS_GRAPH",
    "PARTS_RULES",
    "PARTS_CUTS",
    "PARTS_LABELS",
    "PNG_META",
    "MAX_ELEMENTS",
]

#: most elements / nodes / items of one list we accept in any format
MAX_ELEMENTS = 5_000_000

NAME = Str(max_len=1000, nonempty=True)
ID = OneOf(Str(max_len=1000), Int(), expected="a string or integer id")


def coord(*, nullable: bool = False) -> Num:
    """A coordinate: finite, ``|x| <= 1e9``."""
    return Num(-COORD, COORD, nullable=nullable)


def length(*, positive: bool = True, nullable: bool = False) -> Num:
    """A length: ``0 < x <= 1e9`` (``positive=False``: ``0 <= x``)."""
    return Num(0.0, COORD, lo_open=positive, nullable=nullable)


def xy() -> Tup:
    return Tup(coord(), coord())


def xyz() -> Tup:
    return Tup(coord(), coord(), coord())


def extent() -> Tup:
    return Tup(coord(), coord(), coord(), coord())


class Checked(Schema):
    """``inner`` plus a semantic check ``post(value, path)`` that raises :class:`SchemaError`."""

    def __init__(self, inner: Schema, post):
        self.inner, self.post = inner, post
        self.expected = inner.expected

    def validate(self, v: Any, path: str) -> Any:
        self.inner.validate(v, path)
        self.post(v, path)
        return v


def _require(ok: bool, path: str, expected: str, found: str) -> None:
    if not ok:
        raise SchemaError(path, expected, found)


class Lazy(Schema):
    """A schema defined later (recursive formats: element trees)."""

    def __init__(self, get):
        self.get = get
        self.expected = "a value"

    def validate(self, v: Any, path: str) -> Any:
        return self.get().validate(v, path)


# ==========================================================================================
# worldbrush: worlds and palettes
# ==========================================================================================

_W_ELEMENT = Obj(
    {
        "type": NAME,
        "x": coord(),
        "y": coord(),
        "angle": Num(-1e6, 1e6, nullable=True),
        "radius": length(positive=False, nullable=True),
        "mark": Num(nullable=True),
        "id": Int(-(2**62), 2**62),
    },
    required=("x", "y"),
    expected="an element {type, x, y}",
)
_W_GRAPH = Obj({"type": NAME, "points": Arr(xy(), min_len=2, max_len=MAX_ELEMENTS), "closed": Bool()}, required=("points",))
_W_MAP = Obj(
    {"name": Str(max_len=1000), "extent": extent(), "values": Arr(Arr(Num(nullable=True), min_len=1), min_len=1), "file": Str(max_len=4096)},
    required=("name",),
)
WORLD = Obj(
    {
        "format": Str(choices=("smartshapes.world",)),
        "version": Int(1, 10**6),
        "extent": extent(),
        "types": Arr(NAME, max_len=100_000),
        "elements": Arr(_W_ELEMENT, max_len=MAX_ELEMENTS),
        "graphs": Nullable(Arr(_W_GRAPH, max_len=100_000)),
        "maps": Nullable(Arr(_W_MAP, max_len=1000)),
        "next_id": Int(0, 2**62),
    },
    required=("extent",),
    expected="a world object",
)

_HIST = Arr(Num(nullable=True), max_len=1_000_000)
_DESCRIPTOR = Obj(
    {
        "kind": Str(choices=("pcf", "gcf", "mcf")),
        "a": NAME,
        "b": NAME,
        "graph": NAME,
        "map": NAME,
        "bin_width": length(),
        "edges": Arr(coord(), max_len=1_000_001),
        "values": _HIST,
        "counts": _HIST,
        "expected": _HIST,
        "dispersion": Num(1.0, 1e9),
    },
    required=("kind", "a"),
    expected="a descriptor {kind, a, bin_width, values}",
)

#: densities are elements per unit^2: (0, 1e9]; a colour learned on ``area`` with density
#: ``lambda`` held ``lambda * area`` elements, which must stay a count a world can hold
MAX_INTENSITY = 1e9
_INTENSITY = Num(0.0, MAX_INTENSITY, lo_open=True)
_TYPE_MODEL = Obj(
    {
        "type": NAME,
        "intensity": _INTENSITY,
        "pairs": Map(Obj({"bin_width": length(), "h": Arr(Num(0.0, BIG, nullable=True), max_len=1_000_000)}, required=("bin_width", "h"))),
        "factors": Arr(_DESCRIPTOR, max_len=10_000),
        "log_beta": Nullable(Num(-1e6, 1e6)),
    },
    required=("type", "intensity"),
)
_MODEL = Obj(
    {
        "types": Arr(NAME, min_len=1, max_len=10_000),
        "per_type": Map(_TYPE_MODEL),
        "ratio": Str(choices=("geyer-moller", "balanced")),
        "count": Str(choices=("fixed", "free")),
        "sweeps": Int(1, 100_000),
        "report": Any_(),
    },
    required=("types", "per_type"),
)


def _color_counts(c: dict, path: str) -> None:
    area = c.get("area", 0.0)
    if isinstance(area, (int, float)) and area > 0:
        for i, (t, lam) in enumerate(c["intensity"].items()):
            if lam * area > MAX_ELEMENTS:
                raise SchemaError(
                    f"{path}.intensity",
                    f"densities whose count over the colour's area ({area:g}) is at most {MAX_ELEMENTS}",
                    "a density that many elements cannot follow",
                )


_COLOR = Checked(
    Obj(
        {
            "name": NAME,
            "types": Arr(NAME, min_len=1, max_len=10_000),
            "intensity": Map(_INTENSITY),
            "area": Num(0.0, 1e18),
            "active": Arr(Str(max_len=3000), max_len=100_000),
            "descriptors": Map(_DESCRIPTOR),
            "attributes": Map(Map(Arr(Num(nullable=True), max_len=MAX_ELEMENTS))),
            "model": Nullable(_MODEL),
            "source": Any_(),
        },
        required=("name", "types", "intensity"),
        expected="a colour {name, types, intensity, descriptors}",
    ),
    _color_counts,
)
PALETTE = Obj(
    {"format": Str(choices=("smartshapes.palette",)), "version": Int(1, 10**6), "colors": Arr(_COLOR, max_len=100_000)},
    required=("format",),
    expected="a palette object",
)

# ==========================================================================================
# core: element objects (grammars)
# ==========================================================================================

#: dtypes an encoded parameter array may have: booleans, integers, floats (no objects, strings, voids)
_DTYPE = re.compile(r"[<>|=]?(?:\?|b1|bool|[iuf][1248]|u?int(?:8|16|32|64)|float(?:16|32|64)|f)")
_MAX_PARAM_ARRAY = 50_000_000


class EncodedValue(Schema):
    """An element parameter as :func:`~smartshapes.core.element.encode_value` writes it.

    Plain JSON values (finite numbers), lists and objects, and ``{"__ndarray__", "dtype",
    "shape"}`` arrays whose dtype is numeric or boolean and whose shape matches their data.
    """

    expected = "a parameter value"

    def validate(self, v: Any, path: str) -> Any:
        stack = [(v, path)]
        num = _ANY_FINITE
        while stack:
            x, p = stack.pop()
            if isinstance(x, dict):
                if "__ndarray__" in x:
                    self._array(x, p)
                    continue
                for i, (k, y) in enumerate(x.items()):
                    stack.append((y, f"{p}.{k}" if re.fullmatch(r"[A-Za-z0-9_.:\-]{1,40}", str(k)) else f"{p}[<key #{i}>]"))
            elif isinstance(x, list):
                if x and all(type(y) in (int, float) for y in x):
                    num.validate_many(x, p)
                else:
                    stack.extend((y, f"{p}[{i}]") for i, y in enumerate(x))
            elif isinstance(x, (int, float)) and not isinstance(x, bool):
                num.validate(x, p)
            elif x is not None and not isinstance(x, (str, bool)):
                raise SchemaError(p, self.expected, describe_kind(x))
        return v

    def _array(self, d: dict, p: str) -> None:
        dt = d.get("dtype", "float64")
        if not (isinstance(dt, str) and _DTYPE.fullmatch(dt)):
            raise SchemaError(f"{p}.dtype", "a numeric or boolean dtype (e.g. '<f8', '<i8', '|b1')", "another value")
        shape = d.get("shape")
        if shape is not None:
            _SHAPE.validate(shape, f"{p}.shape")
            if math.prod(shape) > _MAX_PARAM_ARRAY:
                raise SchemaError(f"{p}.shape", f"at most {_MAX_PARAM_ARRAY} values", "a larger shape")
        count, stack = 0, [d["__ndarray__"]]
        while stack:
            x = stack.pop()
            if type(x) is list:
                if x and type(x[0]) is not list:
                    _NUMS.validate(x, f"{p}.__ndarray__")
                    count += len(x)
                else:
                    stack.extend(x)
            elif type(x) in (bool, int, float):
                _NUMS.validate([x], f"{p}.__ndarray__")
                count += 1
            else:
                raise SchemaError(f"{p}.__ndarray__", "nested arrays of finite numbers", describe_kind(x))
        if shape is not None and count != math.prod(shape):
            raise SchemaError(f"{p}.shape", f"a shape holding its {count} values", "a shape of another size")


_SHAPE = Arr(Int(0, _MAX_PARAM_ARRAY), max_len=32)
#: parameters are the grammar's own data: any finite float64 is a valid value
_ANY_FINITE = Num(-math.inf, math.inf)
_NUMS = Arr(OneOf(Bool(), _ANY_FINITE, expected="a finite number or boolean"))


_NODE: Schema = Obj(
    {
        "id": ID,
        "type": Str(max_len=1000, nonempty=True),
        "params": Map(EncodedValue()),
        "persistent": Bool(),
        "children": Arr(Lazy(lambda: _NODE), max_len=MAX_ELEMENTS),
    },
    required=("type",),
    expected="an element {type, params, children}",
)
_ELEMENT_FILE = Obj(
    {"format": Str(choices=("smartshapes.element",)), "version": Int(1, 10**6), "root": _NODE},
    required=("root",),
    expected="an element object file {format, version, root}",
)


class _ElementDoc(Schema):
    expected = "an element object"

    def validate(self, v: Any, path: str) -> Any:
        if isinstance(v, dict) and "root" in v:
            return _ELEMENT_FILE.validate(v, path)
        return _NODE.validate(v, path)


ELEMENT = _ElementDoc()
#: element trees nest two JSON levels per element level (children list + object) plus params
ELEMENT_LIMITS = Limits(max_depth=400)

# ==========================================================================================
# waterfalls: SCENE.json
# ==========================================================================================


def _pos(hi: float = 1e6) -> Num:
    return Num(0.0, hi, lo_open=True)


def _nonneg(hi: float = 1e6) -> Num:
    return Num(0.0, hi)


_WF_PARAMS = Obj(
    {
        "min_slope": _pos(1e3),
        "min_drop": _nonneg(1e4),
        "source_flow": Num(1e-9, 1e7),
        "max_flow": Num(1e-9, 1e7),
        "sigma": Num(1e-6, 1e6),
        "min_detail_cells": Num(0.05, 1e4),
        "start_spacing": Num(0.01, 1e4),
        "w_g": _nonneg(),
        "w_a": _nonneg(),
        "w_r": _nonneg(),
        "candidates": Int(3, 101),
        "max_turn": Num(0.0, 180.0, lo_open=True),
        "k_speed": _pos(),
        "tension": Num(0.0, 1.0),
        "samples_per_span": Int(1, 1000),
        "hydraulics": Str(max_len=100),
        "width_coef": _pos(1e6),
        "width_exp": _nonneg(10.0),
        "depth_coef": _pos(1e6),
        "depth_exp": _nonneg(10.0),
        "max_depth": _pos(1e5),
        "bank_transition": _nonneg(1e3),
        "min_width_cells": Num(0.01, 1e4),
        "max_width_cells": Num(0.01, 1e4),
        "slope_window": Int(1, 1001),
        "pool_depth_factor": _pos(1e3),
        "bank_slope": _nonneg(1e3),
        "bank_cells": Num(0.01, 1e4),
        "influence_cells": Num(0.01, 1e4),
        "overhang": Nullable(Num(0.0, COORD)),
        "fluid_steps": Int(0, 10_000),
        "filter_cells": _nonneg(1e3),
        "fall_samples": Int(2, 10_000),
        "seed": Int(0, 2**63 - 1),
    },
    # parameters added later are bounded scalars here; WaterfallParams.from_dict knows their names
    extra=OneOf(Nullable(Num(-COORD, COORD)), Bool(), Str(max_len=1000), expected="a number, a boolean or a short string"),
)
_WF_POINT = OneOf(
    Obj({"xy": xy(), "z": coord(nullable=True), "offset": coord(nullable=True)}, required=("xy",), extra="forbid"),
    Arr(coord(), min_len=2, max_len=3),
    expected="a point {xy: [x, y], z or offset} or [x, y(, z)]",
)
_WF_IDS = Arr(Str(max_len=1000), max_len=1_000_000)
_WF_CONTROLLER = Obj(
    {
        "id": ID,
        "type": Str(choices=("contact", "free_fall", "pool")),
        "points": _WF_IDS,
        "contour": _WF_IDS,
        "flow": Nullable(Num(0.0, 1e7, lo_open=True)),
        "strength": Nullable(Num(0.0, 1e6)),
        "level": coord(nullable=True),
    },
    required=("type",),
    extra="forbid",
    expected="a controller {id, type, points}",
)
SCENE = Obj(
    {
        "format": Str(choices=("smartshapes.waterfalls.scene",)),
        "version": Int(1, 10**6),
        "params": Nullable(_WF_PARAMS),
        "points": Map(_WF_POINT, max_len=1_000_000),
        "controllers": Arr(_WF_CONTROLLER, max_len=100_000),
        "meta": Any_(),
    },
    required=("points", "controllers"),
    extra="forbid",
    expected="a scene {points, controllers}",
)

# ==========================================================================================
# fluids: FEATURES.json
# ==========================================================================================

_FRAME = Int(0, 10**9)
_FEATURE = Checked(
    Obj(
        {
            "id": Int(0, 10**9),
            "first_frame": _FRAME,
            "last_frame": _FRAME,
            "frames": Arr(
                Obj(
                    {
                        "frame": _FRAME,
                        "index": Int(0, 10**9),
                        "centroid": Arr(coord(nullable=True), length=3),
                        "area": Num(0.0, 1e18, nullable=True),
                        "volume": Nullable(Num(-1e27, 1e27)),
                        "closed": Bool(),
                        "n_vertices": Int(0, 10**9),
                    }
                ),
                max_len=10**6,
            ),
        },
        required=("id", "first_frame", "last_frame"),
        expected="a feature {id, first_frame, last_frame, frames}",
    ),
    lambda f, p: _require(f["last_frame"] >= f["first_frame"], f"{p}.last_frame", "a frame number >= first_frame", "a smaller one"),
)
_DETECTION = Obj(
    {
        "beta": Int(0, 1000),
        "gamma": Num(-1e9, 1e9),
        "lam": Num(0.0, 1.0, lo_open=True),
        "morphology": Arr(Tup(Str(choices=("erode", "dilate", "open", "close")), Int(0, 1000)), max_len=100),
        "curvature": Str(choices=("convex", "thesis", "magnitude")),
        "min_vertices": Int(1, 10**9),
    },
    extra="forbid",
)
FEATURES = Obj(
    {
        "format": Str(choices=("smartshapes.fluids.features",)),
        "version": Int(1, 10**6),
        "sequence": Obj(
            {
                "source": Nullable(Str(max_len=4096)),
                "frames": Int(1, 10**7),
                "frame_numbers": Arr(Int(0, 10**9), max_len=10**7),
                "characteristic_length": Num(0.0, COORD, nullable=True),
                "bounds": Any_(),
            },
            required=("frames",),
        ),
        "detection": _DETECTION,
        "aggregation": Obj(
            {"epsilon": Num(0.0, 1e9), "weights": Arr(Num(0.0, 1e9), length=3), "link_closed_open": Bool()},
            required=("epsilon", "weights"),
        ),
        "paint": Map(
            Obj({"add": Arr(Int(0, 2**31 - 1), max_len=10**8), "remove": Arr(Int(0, 2**31 - 1), max_len=10**8)}, required=("add", "remove")),
            key=Str(max_len=12),
        ),
        "features": Arr(_FEATURE, max_len=10**6),
    },
    required=("format", "version", "sequence", "detection", "aggregation", "features"),
    expected="a features file {format, sequence, detection, aggregation, features}",
)

# ==========================================================================================
# parts: graphs, rules, cuts, labels sidecars
# ==========================================================================================

_PART_ID = ID
PARTS_GRAPH = Obj(
    {
        "format": Str(choices=("smartshapes.parts.graph",)),
        "version": Int(1, 1),
        "name": Str(max_len=10_000),
        "source": Str(max_len=10_000),
        "units": Str(max_len=1000),
        "mesh": Nullable(Str(max_len=4096)),
        "nodes": Arr(
            Obj(
                {
                    "id": _PART_ID,
                    "type": ID,
                    "bbox": Tup(xyz(), xyz()),
                    "rigid": Bool(),
                    "color": Tup(Num(0, 255), Num(0, 255), Num(0, 255)),
                    "name": ID,
                    "pose": Nullable(Arr(Arr(Num(-COORD, COORD), length=4), length=4)),
                },
                required=("id", "type"),
                expected="a node {id, type, bbox}",
            ),
            min_len=1,
            max_len=1_000_000,
        ),
        # [a, b] (contact) or [a, b, connector kind] (LDraw connections: stud, pin, axle, ...)
        "edges": Arr(
            OneOf(Tup(_PART_ID, _PART_ID), Tup(_PART_ID, _PART_ID, Str(max_len=100)), expected="an edge [part, part] or [part, part, kind]"),
            max_len=10_000_000,
        ),
        "substructures": Arr(Any_(), max_len=1_000_000),
    },
    required=("format", "version", "nodes"),
    expected="a shape graph {format, version, nodes, edges}",
)
PARTS_RULES = Obj(
    {
        "format": Str(choices=("smartshapes.parts.rules",)),
        "version": Int(1, 1),
        "sources": Arr(Str(max_len=10_000), max_len=1_000_000),
        "types": Any_(),
        "pairs": Arr(Tup(Str(max_len=1000), Str(max_len=1000)), max_len=10_000_000),
        "signatures": Map(Arr(Map(Int(1, 10**6)), max_len=1_000_000)),
    },
    required=("format", "version"),
    expected="a rule table {format, version, pairs, signatures}",
)
_CUT = Obj(
    {
        "index": Int(0, 10**9),
        "length": Int(0, 10**6),
        "violations": Int(0, 10**6),
        "violations_each": Tup(Int(0, 10**6), Int(0, 10**6)),
        "cut1": Arr(Tup(_PART_ID, _PART_ID), min_len=1, max_len=1_000_000),
        "cut2": Arr(Tup(_PART_ID, _PART_ID), min_len=1, max_len=1_000_000),
        "s1": Arr(_PART_ID, max_len=1_000_000),
        "s2": Arr(_PART_ID, max_len=1_000_000),
        "s1_types": Map(Int(0, 10**9)),
        "s2_types": Map(Int(0, 10**9)),
    },
    required=("cut1", "cut2", "s1", "s2"),
    expected="a cut {cut1, cut2, s1, s2}",
)
PARTS_CUTS = Obj(
    {
        "format": Str(choices=("smartshapes.parts.cuts",)),
        "version": Int(1, 10**6),
        "a": Str(max_len=10_000),
        "b": Str(max_len=10_000),
        "q": Int(0, 100),
        "max_length": Int(0, 10**6),
        "in_object": Bool(),
        "method": Str(max_len=100),
        "cycle_pairs": Int(0, 10**12),
        "truncated": Bool(),
        "seconds": Num(0.0, 1e9),
        "cuts": Arr(_CUT, max_len=10_000_000),
    },
    required=("cuts",),
    expected="a cuts file {format, cuts}",
)
PARTS_LABELS = Obj(
    {
        "labels": OneOf(Map(ID), Arr(ID, max_len=1_000_000), expected="an object mapping part names to types, or an array of types"),
        "connections": Arr(Tup(ID, ID), max_len=10_000_000),
        "rigid": Arr(Str(max_len=1000), max_len=1_000_000),
        "contact_tol": Num(0.0, 1.0),
        "name": Str(max_len=10_000),
    },
    extra="forbid",
    expected="a labels sidecar {labels, connections, rigid}",
)

# ==========================================================================================
# core: the PNG heightmap text chunk
# ==========================================================================================

_CODE = Int(0, 2**32 - 1)
PNG_META = Checked(
    Obj(
        {
            "version": Int(1, 10**6),
            "z_min": coord(),
            "z_max": coord(),
            "code_min": _CODE,
            "code_max": _CODE,
            "nodata_code": Nullable(_CODE),
            "cell_size": Tup(length(), length()),
            "origin": xy(),
        },
        required=("z_min", "z_max", "code_min", "code_max"),
        expected="a heightmap range {z_min, z_max, code_min, code_max}",
    ),
    lambda d, p: _require(
        d["code_max"] > d["code_min"] and d["z_max"] >= d["z_min"], p, "code_max > code_min and z_max >= z_min", "an empty or inverted range"
    ),
)

_FIX = {
    "smartshapes.world": "fix the world JSON (see smartshapes.worldbrush.io)",
    "smartshapes.palette": "give a palette written by the pipette",
    "smartshapes.element": "write it with 'smartshapes grammars new' or Element.to_json",
    "smartshapes.waterfalls.scene": "see the SCENE.json schema in smartshapes.waterfalls.controllers",
    "smartshapes.fluids.features": "write it again with 'smartshapes fluids features'",
    "smartshapes.parts.graph": "write it with 'smartshapes parts graph'",
    "smartshapes.parts.rules": "write it with 'smartshapes parts rules'",
    "smartshapes.parts.cuts": "write it with 'smartshapes parts cuts'",
    "smartshapes.parts.labels": "a labels sidecar holds labels, connections, rigid, contact_tol, name",
    "smartshapes.heightmap.png": "delete the chunk or save the heightmap again",
}

register_schema("smartshapes.world", WORLD, what="world JSON", fix=_FIX["smartshapes.world"])
register_schema("smartshapes.palette", PALETTE, what="palette", fix=_FIX["smartshapes.palette"])
register_schema("smartshapes.element", ELEMENT, what="element object", limits=ELEMENT_LIMITS, fix=_FIX["smartshapes.element"])
register_schema("smartshapes.waterfalls.scene", SCENE, what="waterfall scene", fix=_FIX["smartshapes.waterfalls.scene"])
register_schema("smartshapes.fluids.features", FEATURES, what="features file", fix=_FIX["smartshapes.fluids.features"])
register_schema("smartshapes.parts.graph", PARTS_GRAPH, what="shape graph", fix=_FIX["smartshapes.parts.graph"])
register_schema("smartshapes.parts.rules", PARTS_RULES, what="rule table", fix=_FIX["smartshapes.parts.rules"])
register_schema("smartshapes.parts.cuts", PARTS_CUTS, what="cuts file", fix=_FIX["smartshapes.parts.cuts"])
register_schema("smartshapes.parts.labels", PARTS_LABELS, what="labels sidecar", fix=_FIX["smartshapes.parts.labels"])
register_schema("smartshapes.heightmap.png", PNG_META, what="'smartshapes' text chunk", fix=_FIX["smartshapes.heightmap.png"])
