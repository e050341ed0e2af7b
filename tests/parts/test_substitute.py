"""Substitution in the three modes: results keep every rule, frames land, rigid parts stay rigid."""

from __future__ import annotations

import numpy as np
import pytest

from smartshapes.examples.assemblies import ball_track, racetrack
from smartshapes.parts.matching import matching_cuts
from smartshapes.parts.shape_graph import ShapeGraph, check, learn_rules
from smartshapes.parts.substitute import in_object_swap, replace_substructure, swap


def _rigid_ok(res, donor, s_donor) -> float:
    """Worst singular-value error of the rigid inserted parts' motions (least-squares fit)."""
    worst = 0.0
    g = res.assembly.graph
    for pid, i in zip(res.inserted, np.asarray(s_donor).tolist()):
        if not donor.graph.rigid[i]:
            continue
        V0 = donor.vertices[i]
        V1 = res.assembly.vertices[g.index(pid)]
        X, Y = V0 - V0.mean(axis=0), V1 - V1.mean(axis=0)
        A, *_ = np.linalg.lstsq(X, Y, rcond=None)
        worst = max(worst, float(np.abs(np.linalg.svd(A, compute_uv=False) - 1).max()))
    return worst


def test_every_cross_swap_of_the_ldraw_tractors_passes_check_and_keeps_lego_parts_rigid(ldraw_pair):
    a, b = ldraw_pair
    R = learn_rules([a.graph, b.graph])
    cuts = matching_cuts(a.graph, b.graph, q=1).cuts
    assert len(cuts) > 20
    for c in cuts:
        ra, rb = swap(a, b, c)
        for res, donor, s in ((ra, b, c.s2), (rb, a, c.s1)):
            assert check(res.assembly.graph, R) == []
            assert _rigid_ok(res, donor, s) < 1e-9
        assert ra.assembly.n == a.n - len(c.s1) + len(c.s2) and rb.assembly.n == b.n - len(c.s2) + len(c.s1)


def test_skinned_boundary_frames_land_on_the_host_frames():
    a, b = ball_track(0), ball_track(1)
    cuts = matching_cuts(a.graph, b.graph, q=1).cuts
    errs = []
    for c in cuts[:60]:
        ra, rb = swap(a, b, c)
        for res in (ra, rb):
            e = res.errors["mapped"]
            skinned = not any(res.assembly.graph.rigid[res.assembly.graph.index(p)] for p in res.inserted)
            if skinned:
                errs.append(e["origin_rel_max"])
                assert e["origin_rel_max"] < 1e-9 and e["axis_deg_max"] < 1e-6
            assert np.isfinite(res.errors["recomputed"]["origin_max"])
    assert errs  # some swaps insert only deformable parts


def test_in_object_swap_copies_s2_over_s1_and_can_grow_when_s1_is_inside_s2():
    a = racetrack(0)
    R = learn_rules([a.graph])
    cuts = matching_cuts(a.graph, q=2).cuts
    nested = [c for c in cuts if set(c.s1.tolist()) < set(c.s2.tolist())]
    assert nested, "a stretch of road lies inside a longer matching stretch"
    c = nested[0]
    r1 = in_object_swap(a, c)
    assert check(r1.assembly.graph, R) == []
    assert r1.assembly.n == a.n - len(c.s1) + len(c.s2) > a.n
    # the copy of S2 brought a new copy of S1: the same kind of swap applies again
    again = [d for d in matching_cuts(r1.assembly.graph, q=2).cuts if set(d.s1.tolist()) < set(d.s2.tolist())]
    r2 = in_object_swap(r1.assembly, again[0], tag="c2")
    assert check(r2.assembly.graph, R) == [] and r2.assembly.n > r1.assembly.n


def test_structural_variation_uses_only_the_hosts_own_part_shapes(ldraw_pair):
    a, b = ldraw_pair
    R = learn_rules([a.graph, b.graph])
    c = next(c for c in matching_cuts(a.graph, b.graph, q=1).cuts if len(c.s2) >= 2)
    res, _ = swap(a, b, c, structural=True)
    assert check(res.assembly.graph, R) == []
    host_shapes = {(len(v), round(float(np.linalg.norm(v - v.mean(axis=0), axis=1).sum()), 4)) for v in a.vertices}
    for pid in res.inserted:
        V = res.assembly.vertices[res.assembly.graph.index(pid)]
        sig = (len(V), round(float(np.linalg.norm(V - V.mean(axis=0), axis=1).sum()), 4))
        assert sig in host_shapes or res.info["shapes_from"][res.inserted.index(pid)].endswith("(donor)")


def test_a_naive_swap_that_ignores_the_cut_types_is_caught_by_check(ldraw_pair):
    a, b = ldraw_pair
    R = learn_rules([a.graph, b.graph])
    g = a.graph
    # replace a tyre by a brick: same connections, wrong type
    t = g.types.index("Tyre")
    bad = ShapeGraph(g.ids, [x if i != t else "Brick" for i, x in enumerate(g.types)], g.bboxes, g.edges, name="naive")
    assert any(v["kind"] in ("rule", "dangling") for v in check(bad, R))


def test_mismatched_cut_connections_are_refused(ldraw_pair):
    a, b = ldraw_pair
    c = matching_cuts(a.graph, b.graph, q=0).cuts[0]
    with pytest.raises(Exception, match="one part inside S and one outside"):
        replace_substructure(a, c.s1, c.outside1, c.inside1, b, c.s2, c.inside2, c.outside2)
