"""Aggregation (thesis 4.3.3.4): Eq. 4.22 costs, the threshold reading, Algorithm 3's path cover."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from smartshapes.errors import BadInput
from smartshapes.fluids.aggregation import aggregate, edge_costs, path_cover
from smartshapes.fluids.segmentation import FrameFeature


def ff(t, k, c, area=1.0, volume=float("nan"), closed=False):
    return FrameFeature(t, k, np.arange(3), np.asarray(c, dtype=float), float(area), float(volume), closed)


def test_edge_cost_is_eq_4_22_with_the_volume_term_only_between_closed_features():
    l = 2.0
    a = [ff(0, 0, [0, 0, 0], area=1.0, volume=0.5, closed=True)]
    b = [ff(1, 0, [0.2, 0, 0], area=1.5, volume=0.2, closed=True), ff(1, 1, [0.2, 0, 0], area=1.5, volume=0.2, closed=False)]
    w = edge_costs(a, b, l)
    closed = 0.6 * (0.2 / l) ** 2 + 0.2 * (0.5 / l**2) ** 2 + 0.2 * (0.3 / l**3) ** 2
    opened = 0.6 * (0.2 / l) ** 2 + 0.2 * (0.5 / l**2) ** 2
    np.testing.assert_allclose(w, [[closed, opened]], rtol=1e-12)
    with pytest.raises(BadInput, match="weights"):
        edge_costs(a, b, l, weights=(1, 2))


def test_edges_above_the_threshold_are_dropped():
    frames = [[ff(0, 0, [0, 0, 0])], [ff(1, 0, [0.1, 0, 0])], [ff(2, 0, [0.9, 0, 0])]]
    feats = aggregate(frames, 1.0, epsilon=0.01)  # 0.6*0.01 = 0.006 kept; 0.6*0.64 dropped
    assert [f.nodes for f in feats] == [((0, 0), (1, 0)), ((2, 0),)]
    assert len(aggregate(frames, 1.0, epsilon=1.0)) == 1


def test_one_feature_never_links_to_two_features_of_the_next_frame():
    # the literal "both endpoints have degree < 2" would accept both cheap edges out of (0, 0)
    frames = [[ff(0, 0, [0, 0, 0]), ff(0, 1, [5, 0, 0])], [ff(1, 0, [0.01, 0, 0]), ff(1, 1, [-0.01, 0, 0])]]
    feats = aggregate(frames, 10.0, epsilon=1.0)
    succ = {}
    for f in feats:
        for a, b in zip(f.nodes, f.nodes[1:]):
            assert a not in succ
            succ[a] = b
    assert sum(1 for a in succ if a == (0, 0)) == 1
    assert sorted(f.nodes for f in feats)[0][0] == (0, 0)
    # (0, 1) is far: it takes the remaining feature only if the threshold allows it
    assert len(feats) == 2


def test_greedy_cover_takes_the_cheapest_edges_first():
    #   0 -> 2 (1.0), 0 -> 3 (0.1), 1 -> 3 (0.2), 1 -> 2 (5.0)
    succ = path_cover(np.array([0, 0, 1, 1]), np.array([2, 3, 3, 2]), np.array([1.0, 0.1, 0.2, 5.0]), 4)
    assert succ.tolist() == [3, 2, -1, -1]


def test_the_drop_splash_threshold_reading_keeps_the_falling_drop_in_one_feature(splash_features):
    fs = splash_features
    drop = [next(ff for ff in fs.frame_features[t] if ff.closed and ff.centroid[1] > 0.15) for t in range(9)]
    ids = {fs.feature_of(t, d.index) for t, d in enumerate(drop)}
    assert len(ids) == 1  # frames 0..8: the free-falling drop is one space-time feature
    # the text's literal "discard edges whose cost is below ε" would keep only the bad matches:
    # consecutive drop frames (cost ~1e-3 < ε) could then never be linked
    w = [edge_costs(fs.frame_features[t], fs.frame_features[t + 1], fs.characteristic_length)[drop[t].index, drop[t + 1].index] for t in range(8)]
    assert max(w) < fs.epsilon


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 6), st.integers(1, 5), st.floats(0.001, 0.5))
def test_the_cover_is_vertex_disjoint_forward_paths_and_maximal(seed, T, kmax, eps):
    rng = np.random.default_rng(seed)
    frames = [
        [
            ff(t, k, rng.random(3), area=rng.random(), volume=rng.random(), closed=bool(rng.random() < 0.5))
            for k in range(int(rng.integers(0, kmax + 1)))
        ]
        for t in range(T)
    ]
    feats = aggregate(frames, 1.0, epsilon=eps)
    nodes = [n for f in feats for n in f.nodes]
    assert sorted(nodes) == sorted((t, k) for t in range(T) for k in range(len(frames[t])))  # a cover, disjoint
    has_succ = set()
    has_pred = set()
    for f in feats:
        for (t0, k0), (t1, k1) in zip(f.nodes, f.nodes[1:]):
            assert t1 == t0 + 1
            assert edge_costs([frames[t0][k0]], [frames[t1][k1]], 1.0)[0, 0] <= eps
            has_succ.add((t0, k0))
            has_pred.add((t1, k1))
    for t in range(T - 1):  # greedy maximality: no admissible edge is left between free endpoints
        w = edge_costs(frames[t], frames[t + 1], 1.0)
        for i in range(len(frames[t])):
            for j in range(len(frames[t + 1])):
                if w[i, j] <= eps:
                    assert (t, i) in has_succ or (t + 1, j) in has_pred
