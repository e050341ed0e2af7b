"""The flock grammar (thesis 3.4.4.4, Fig. 3.39): merged on contact, never interpenetrating."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.distance import pdist, squareform

from smartshapes.examples.flock import flock
from smartshapes.grammars import Scale, Translate, deform, get_grammar, naive_deform
from smartshapes.grammars.library.flock import contacts, flock_state, resolve_contacts
from smartshapes.grammars.testing import edit_strategy, make_deformation, pick_element


def test_grid_contacts_match_brute_force():
    rng = np.random.default_rng(0)
    P = rng.uniform(0, 10, (400, 3))
    r = rng.uniform(0.1, 0.4, 400)
    pr, depth = contacts(P, r)
    D = squareform(pdist(P))
    want = {(i, j) for i in range(400) for j in range(i + 1, 400) if D[i, j] < r[i] + r[j]}
    assert {tuple(p) for p in pr.tolist()} == want
    np.testing.assert_allclose(depth, [r[i] + r[j] - D[i, j] for i, j in pr.tolist()])


def test_merging_keeps_the_volume_and_removes_every_contact():
    P = np.array([[0.0, 0, 0], [0.5, 0, 0], [5.0, 0, 0]])
    H = np.array([[1.0, 0, 0], [0, 1.0, 0], [1.0, 0, 0]])
    S = np.array([1.0, 2.0, 1.0])
    P2, H2, S2, alive = resolve_contacts(P, H, S, 0.3, np.zeros(3, dtype=bool))
    assert alive.tolist() == [True, False, True]
    assert S2[0] ** 3 == pytest.approx(1 + 8)
    np.testing.assert_allclose(P2[0], [(0 + 8 * 0.5) / 9, 0, 0])
    assert np.linalg.norm(H2[0]) == pytest.approx(1.0)


def test_squeezed_flock_merges_and_naive_interpenetrates():
    g = get_grammar("flock")
    f = flock(200, seed=1)
    _, P, _, S = flock_state(f)
    vol = float(np.sum(S**3))
    d = Scale([0.6, 0.6, 0.6], P.mean(axis=0))
    out = deform(g, f, d).root
    assert g.checks.violations(out) == []
    assert len(out.children) < len(f.children)
    assert float(np.sum(flock_state(out)[3] ** 3)) == pytest.approx(vol)
    assert "flock.no_contact" in {x.check for x in g.checks.violations(naive_deform(g, f, d))}


def test_headings_turn_with_the_deformation():
    g = get_grammar("flock")
    f = flock(50, seed=2)
    M = np.eye(4)
    M[:2, :2] = [[0.0, -1.0], [1.0, 0.0]]
    from smartshapes.grammars import Affine

    out = deform(g, f, Affine(M)).root
    h0 = f.children[0].params["heading"]
    np.testing.assert_allclose(out.find(f.children[0].id).params["heading"], [-h0[1], h0[0], h0[2]], atol=1e-12)


def test_a_bird_dragged_onto_another_absorbs_it():
    g = get_grammar("flock")
    f = flock(60, seed=3)
    a, b = f.children[0], f.children[1]
    out = deform(g, f, Translate(b.params["position"] - a.params["position"]), element=a.id).root
    assert g.checks.violations(out) == []
    ids = {c.id for c in out.children}
    assert a.id in ids and b.id not in ids


@settings(max_examples=15)
@given(seed=st.integers(0, 30), edits=st.lists(edit_strategy(("sculpt", "affine", "translate", "scale")), min_size=1, max_size=4))
def test_random_edit_sequences_keep_the_flock_coherent(seed, edits):
    g = get_grammar("flock")
    state = flock(80, seed=seed)
    for tool, which, u in edits:
        ids = [c.id for c in state.children]
        eid = pick_element(ids, which)
        target = state if eid is None else state.find(eid)
        d = make_deformation(tool, g.anchor(target), u, 4.0)
        state = deform(g, state, d, element=eid).root
        v = g.checks.violations(state)
        assert v == [], f"after {tool} on {eid or 'the flock'}: {[str(x) for x in v[:3]]}"
