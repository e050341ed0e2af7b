"""The dual graph G* (Fig. 3.8): local ordering by PCA plane, links, dummy edges."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
from scipy.spatial import Delaunay

from parts.helpers import graph_from_points

from smartshapes.parts.dual_graph import dual_graph, local_ordering


def _cyclic_equal(a, b) -> bool:
    a, b = list(a), list(b)
    if sorted(a) != sorted(b):
        return False
    n = len(a)
    k = a.index(b[0])
    rot = a[k:] + a[:k]
    rev = [a[(k - i) % n] for i in range(n)]
    return rot == b or rev == b


def _delaunay_graph(seed: int, tilt: bool):
    rng = np.random.default_rng(seed)
    P = rng.random((25, 2))
    tri = Delaunay(P)
    edges = {tuple(sorted((int(s[i]), int(s[(i + 1) % 3])))) for s in tri.simplices for i in range(3)}
    P3 = np.column_stack([P, np.zeros(len(P))])
    if tilt:  # the same drawing on a tilted plane: the PCA plane must find it
        from smartshapes.core.transforms import axis_angle

        R = axis_angle(rng.normal(size=3), 0.9)[:3, :3]
        P3 = P3 @ R.T + [3.0, -2.0, 1.0]
    return graph_from_points(["T"] * len(P), P3, sorted(edges)), P


@pytest.mark.parametrize("tilt", [False, True])
def test_local_ordering_is_the_angular_order_of_the_neighbours_in_their_plane(tilt):
    g, P = _delaunay_graph(4, tilt)
    nb = g.neighbours()
    C = g.centres
    for v in range(g.n):
        if len(nb[v]) < 3:
            continue
        ours = [nb[v][i] for i in local_ordering(C[v], C[nb[v]])]
        ang = np.arctan2(P[nb[v], 1] - P[v, 1], P[nb[v], 0] - P[v, 0])
        truth = [nb[v][i] for i in np.argsort(-ang)]  # clockwise in the drawing
        assert _cyclic_equal(ours, truth), f"node {v}"


def test_on_a_wheel_graph_the_rings_are_networkx_s_planar_embedding():
    # a wheel is 3-connected: its planar embedding is unique up to mirroring (Whitney)
    k = 7
    ang = 2 * np.pi * np.arange(k) / k
    P = np.vstack([[0, 0], np.column_stack([np.cos(ang), np.sin(ang)])])
    edges = [(0, i) for i in range(1, k + 1)] + [(i, i % k + 1) for i in range(1, k + 1)]
    g = graph_from_points(["T"] * (k + 1), P, edges)
    ok, emb = nx.check_planarity(g.to_networkx())
    assert ok
    nb = g.neighbours()
    ours = {v: [nb[v][i] for i in local_ordering(g.centres[v], g.centres[nb[v]])] for v in range(g.n)}
    theirs = {v: list(emb.neighbors_cw_order(v)) for v in range(g.n)}
    same = all(ours[v] == theirs[v][theirs[v].index(ours[v][0]) :] + theirs[v][: theirs[v].index(ours[v][0])] for v in range(g.n))
    mirrored = all(_cyclic_equal(ours[v], theirs[v]) for v in range(g.n))
    assert same or mirrored


def test_dual_nodes_links_and_dummy_edges_follow_the_definitions():
    g, _ = _delaunay_graph(1, False)
    D = dual_graph(g)
    assert D.n == len(g.edges)
    deg = g.degree()
    expected_links = sum(int(d) if d >= 3 else (1 if d == 2 else 0) for d in deg)
    assert len(D.links) == expected_links
    # every link joins two edges sharing its pivot node (a sub-graph of the line graph)
    for a, b, p in D.links:
        assert p in g.edges[a] and p in g.edges[b]
    G = D.to_networkx()
    dist = dict(nx.all_pairs_shortest_path_length(G, cutoff=2))
    at2 = {tuple(sorted((u, v))) for u in dist for v, d in dist[u].items() if d == 2}
    assert {tuple(x) for x in D.dummy.tolist()} == at2
    # types are the sorted end types
    assert all(t == tuple(sorted((g.types[a], g.types[b]))) for t, (a, b) in zip(D.type_pairs, g.edges.tolist()))


def test_a_centre_projecting_on_the_node_gets_a_deterministic_place():
    # a wheel inside its tyre: the same centre
    order = local_ordering(np.zeros(3), np.array([[0, 0, 0.0], [1, 0, 0], [0, 1, 0], [-1, 0, 0]]))
    assert sorted(order.tolist()) == [0, 1, 2, 3]
    assert np.array_equal(order, local_ordering(np.zeros(3), np.array([[0, 0, 0.0], [1, 0, 0], [0, 1, 0], [-1, 0, 0]])))
