"""Replaceable substructures: part-based synthesis of new assemblies (thesis 3.2; Liu et al., EG 2015).

A segmented assembly (LDraw model, GLB/OBJ with one node or group per part, a mesh whose
components are the parts, or a procedural one from :mod:`smartshapes.examples.assemblies`) is a
2-level complex object: its **shape graph** G (one typed node per part, one edge per connection)
carries its coherency as the **rule table** R of allowed type pairs. Two circuits of the **dual
graph** G* with the same sequence of types (found by the depth-first search of Algorithm 1, with
up to q **dummy edges**) cut out replaceable subgraphs S1 and S2; substituting them keeps every
rule, and **boundary frames** plus **linear blend skinning** fit the geometry.

Typical use::

    from smartshapes.parts import load_assembly, matching_cuts, swap, learn_rules, check
    a = load_assembly("tractor.mpd")
    b = load_assembly("4096 - Micro Wheels - EB Tractor and Trailer.mpd")
    cuts = matching_cuts(a.graph, b.graph, q=1).cuts
    a2, b2 = swap(a, b, cuts[0])                # A', B' with their geometry
    assert not check(a2.assembly.graph, learn_rules([a.graph, b.graph]))

Modules: :mod:`.ldraw` (LDraw parser, sub-model tree, counted expansion, part cache),
:mod:`.ldraw_write` (results as ``.mpd``), :mod:`.connectors` (studs, anti-studs, pins, holes),
:mod:`.connections` (LDraw connection graph), :mod:`.assembly` (loading, saving),
:mod:`.contact` (connections by contact), :mod:`.shape_graph` (G, R, check),
:mod:`.substructures` (sub-models, classes, level graphs), :mod:`.dual_graph` (G*),
:mod:`.matching` (Algorithm 1, cuts), :mod:`.candidates` (S1/S2 pairs at every level),
:mod:`.docking` (rigid placement by connectors), :mod:`.skinning` (frames, LBS, distortion),
:mod:`.substitute` (the three modes), :mod:`.occupancy` (voxel solids), :mod:`.plausibility`
(would a builder accept it), :mod:`.variation` (vary), :mod:`.batch` (vary over many pairs, here or
on an executor), :mod:`.validators` (global coherency),
:mod:`.render` (PNG pictures).
"""

from __future__ import annotations

from smartshapes.core.lazy import lazy_package

# the names below are imported on first use (PEP 562), so "smartshapes parts graph" does not
# load the matching machinery
_LAZY = {
    "Assembly": "assembly",
    "assembly_from_parts": "assembly",
    "load_assembly": "assembly",
    "save_assembly": "assembly",
    "DualGraph": "dual_graph",
    "dual_graph": "dual_graph",
    "find_library": "ldraw",
    "read_ldraw": "ldraw",
    "CutSearch": "matching",
    "MatchingCut": "matching",
    "brute_force_matching_cycles": "matching",
    "matching_cuts": "matching",
    "matching_cycles": "matching",
    "RuleTable": "shape_graph",
    "ShapeGraph": "shape_graph",
    "check": "shape_graph",
    "learn_rules": "shape_graph",
    "load_graph": "shape_graph",
    "load_rules": "shape_graph",
    "save_graph": "shape_graph",
    "save_rules": "shape_graph",
    "boundary_frame": "skinning",
    "skin_parts": "skinning",
    "SwapResult": "substitute",
    "in_object_swap": "substitute",
    "replace_substructure": "substitute",
    "swap": "substitute",
    "VALIDATORS": "validators",
    "register_validator": "validators",
    "Variation": "variation",
    "VariationReport": "variation",
    "vary": "variation",
    "vary_many": "batch",
    "Bounds": "plausibility",
    "assess": "plausibility",
    "save_mpd": "ldraw_write",
    "assembly_mpd": "ldraw_write",
    "render_views": "render",
}


__getattr__, __dir__ = lazy_package(__name__, _LAZY, globals())


__all__ = [
    "Assembly",
    "load_assembly",
    "save_assembly",
    "assembly_from_parts",
    "read_ldraw",
    "find_library",
    "ShapeGraph",
    "RuleTable",
    "learn_rules",
    "check",
    "load_graph",
    "save_graph",
    "load_rules",
    "save_rules",
    "DualGraph",
    "dual_graph",
    "MatchingCut",
    "CutSearch",
    "matching_cuts",
    "matching_cycles",
    "brute_force_matching_cycles",
    "boundary_frame",
    "skin_parts",
    "SwapResult",
    "swap",
    "in_object_swap",
    "replace_substructure",
    "vary",
    "vary_many",
    "Variation",
    "VariationReport",
    "VALIDATORS",
    "register_validator",
    "Bounds",
    "assess",
    "save_mpd",
    "assembly_mpd",
    "render_views",
]


def _describe_graph(obj: dict, path) -> dict:
    from smartshapes.parts.shape_graph import graph_from_dict

    g = graph_from_dict(obj, where=str(path))
    return {"kind": "shape graph", "name": g.name, "parts": g.n, "connections": int(len(g.edges)), "types": g.type_set(), "mesh": g.mesh}


def _register_describers() -> None:
    from smartshapes.core import io as _io

    _io.JSON_DESCRIBERS.setdefault("smartshapes.parts.graph", _describe_graph)


_register_describers()
