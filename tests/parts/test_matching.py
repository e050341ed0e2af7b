"""Matching cuts: Algorithm 1 against brute-force typed-cycle enumeration, the Fig. 1 toy, the cut rules."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from parts.helpers import fig1_toy_pair, graph_from_points

from smartshapes.errors import BadInput
from smartshapes.examples.assemblies import ball_track, castle, racetrack
from smartshapes.parts.dual_graph import dual_graph
from smartshapes.parts.matching import brute_force_matching_cuts, brute_force_matching_cycles, matching_cuts, matching_cycles


def _raw_dfs(D1, D2, **kw):
    c1, c2, l, v, tr = matching_cycles(D1, D2, prune=False, **kw)
    assert not tr
    return {(tuple(c1[k, : l[k]].tolist()), tuple(c2[k, : l[k]].tolist()), int(v[k, 0]), int(v[k, 1])) for k in range(len(l))}


def _reference_cuts(g1, g2, same, max_length, q):
    return brute_force_matching_cuts(g1, None if same else g2, q=q, max_length=max_length)


def _keys(search):
    return {c.key() for c in search.cuts}


def test_the_fig1_toy_has_exactly_one_matching_cut_and_it_removes_five_dual_nodes():
    g1, g2 = fig1_toy_pair()
    for L in (5, 6, 8):
        s = matching_cuts(g1, g2, q=0, max_length=L)
        assert len(s.cuts) == 1
        c = s.cuts[0]
        assert c.length == 5 and c.violations == 0
        assert c.s1.tolist() == [0] and c.s2.tolist() == [0]  # the hubs
        assert [g1.types[i] for i in c.outside1] == [g2.types[i] for i in c.outside2]
    assert len(matching_cuts(g1, g2, q=0, max_length=4).cuts) == 0  # too short for the only cut
    assert _keys(matching_cuts(g1, g2, q=0, max_length=8)) == _reference_cuts(g1, g2, False, 8, 0)


@pytest.mark.slow
@pytest.mark.parametrize("q", [0, 1])
@pytest.mark.parametrize("same", [False, True])
def test_algorithm1_finds_exactly_the_typed_cycle_pairs_networkx_enumerates(ldraw_pair, q, same):
    a, b = ldraw_pair
    D1, D2 = dual_graph(a.graph), dual_graph(b.graph)
    D2 = D1 if same else D2
    assert _raw_dfs(D1, D2, max_length=5, q=q, same=same) == brute_force_matching_cycles(D1, D2, max_length=5, q=q, same=same)


@pytest.mark.parametrize("q", [0, 1])
def test_matching_cuts_equal_the_brute_force_cuts_on_the_ldraw_tractors(ldraw_pair, q):
    a, b = ldraw_pair
    ref = _reference_cuts(a.graph, b.graph, False, 5, q)
    assert _keys(matching_cuts(a.graph, b.graph, q=q, max_length=5)) == ref
    assert _keys(matching_cuts(a.graph, b.graph, q=q, max_length=5, method="dfs")) == ref
    assert len(ref) > 0


def test_matching_cuts_equal_the_brute_force_cuts_with_two_violations(ldraw_pair):
    a, _ = ldraw_pair
    ref = _reference_cuts(a.graph, a.graph, True, 5, 2)
    assert _keys(matching_cuts(a.graph, q=2, max_length=5)) == ref == _keys(matching_cuts(a.graph, q=2, max_length=5, method="dfs"))
    assert len(ref) > len(_reference_cuts(a.graph, a.graph, True, 5, 1))


@pytest.mark.parametrize("make", [ball_track, castle, racetrack])
def test_join_and_lockstep_searches_agree_cross_and_in_object(make):
    a, b = make(0), make(1)
    for q in (0, 1):
        assert _keys(matching_cuts(a.graph, b.graph, q=q, max_length=6)) == _keys(matching_cuts(a.graph, b.graph, q=q, max_length=6, method="dfs"))
    assert _keys(matching_cuts(a.graph, q=1, max_length=5)) == _keys(matching_cuts(a.graph, q=1, max_length=5, method="dfs"))
    assert _keys(matching_cuts(a.graph, q=1, max_length=5)) == _reference_cuts(a.graph, a.graph, True, 5, 1)


def test_every_cut_encloses_a_connected_replaceable_subgraph(ldraw_pair):
    a, b = ldraw_pair
    g1, g2 = a.graph, b.graph
    s = matching_cuts(g1, g2, q=1, max_length=8)
    assert len(s.cuts) > 10
    for c in s.cuts:
        for g, S, cut, ins, outs in ((g1, c.s1, c.cut1, c.inside1, c.outside1), (g2, c.s2, c.cut2, c.inside2, c.outside2)):
            inS = np.zeros(g.n, bool)
            inS[S] = True
            assert inS[ins].all() and not inS[outs].any()
            assert nx.is_connected(g.to_networkx().subgraph(S.tolist()))
            # the cut is every connection leaving S
            leaving = {k for k, (x, y) in enumerate(g.edges.tolist()) if inS[x] != inS[y]}
            assert leaving == set(cut.tolist())
        assert [g1.types[i] for i in c.inside1] == [g2.types[i] for i in c.inside2]
        assert c.violations <= 1 and c.length <= 8


def test_in_object_cuts_never_pair_a_subgraph_with_itself():
    a = castle(2)
    s = matching_cuts(a.graph, q=1)
    assert len(s.cuts) > 0 and all(not np.array_equal(c.s1, c.s2) for c in s.cuts)


def test_search_parameters_are_validated():
    g1, g2 = fig1_toy_pair()
    with pytest.raises(BadInput, match="max_length"):
        matching_cuts(g1, g2, max_length=2)
    with pytest.raises(BadInput, match="q"):
        matching_cuts(g1, g2, q=-1)
    with pytest.raises(BadInput, match="method"):
        matching_cuts(g1, g2, method="magic")


@st.composite
def _graphs(draw):
    n = draw(st.integers(4, 8))
    pts = draw(st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-0.2, 0.2)), min_size=n, max_size=n))
    types = draw(st.lists(st.sampled_from("AB"), min_size=n, max_size=n))
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    edges = draw(st.lists(st.sampled_from(pairs), min_size=n - 1, max_size=min(len(pairs), 3 * n // 2), unique=True))
    return graph_from_points(types, np.array(pts) + 1e-3 * np.arange(n)[:, None], edges)


@settings(max_examples=25, deadline=None)
@given(_graphs(), _graphs(), st.integers(0, 1))
def test_property_lockstep_join_and_brute_force_agree_on_random_graphs(g1, g2, q):
    D1, D2 = dual_graph(g1), dual_graph(g2)
    assert _raw_dfs(D1, D2, max_length=5, q=q) == brute_force_matching_cycles(D1, D2, max_length=5, q=q)
    ref = _reference_cuts(g1, g2, False, 5, q)
    assert _keys(matching_cuts(g1, g2, q=q, max_length=5)) == ref == _keys(matching_cuts(g1, g2, q=q, max_length=5, method="dfs"))
    assert _keys(matching_cuts(g1, q=q, max_length=5)) == _reference_cuts(g1, g1, True, 5, q)
