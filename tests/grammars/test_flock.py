"""The flock grammar (thesis 3.4.4.4, Fig. 3.39): merged on contact, never interpenetrating."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull
from scipy.spatial.distance import pdist, squareform

from smartshapes.objects.flock import flock
from smartshapes.grammars import Scale, Translate, deform, get_grammar, naive_deform
from smartshapes.grammars.library.flock import MERGE_CAP, PACK_REACH, contacts, flock_state, merged_size, resolve_contacts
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


def test_a_merge_keeps_the_volume_up_to_the_cap():
    P = np.array([[0.0, 0, 0], [0.3, 0, 0], [5.0, 0, 0]])
    H = np.array([[1.0, 0, 0], [0, 1.0, 0], [1.0, 0, 0]])
    S = np.array([1.0, 1.0, 1.0])
    P2, H2, S2, alive = resolve_contacts(P, H, S, 0.3, np.zeros(3, dtype=bool), reach=0.0)
    assert alive.tolist() == [True, False, True]
    assert S2[0] ** 3 == pytest.approx(2.0)
    np.testing.assert_allclose(P2[0], [0.15, 0, 0])
    assert np.linalg.norm(H2[0]) == pytest.approx(1.0)
    # past the cap the merge loses volume, so a merged bird never outgrows its flock
    assert merged_size(np.array([1.0, 1.0, 1.0, 1.0, 1.0])) == pytest.approx(MERGE_CAP)
    assert merged_size(np.array([1.4, 1.3])) == pytest.approx(MERGE_CAP)
    assert merged_size(np.array([2.0, 1.0])) == pytest.approx(2.0)  # an old, bigger bird is not shrunk


def test_two_birds_in_light_contact_are_pushed_apart_not_merged():
    P = np.array([[0.0, 0, 0], [0.5, 0, 0]])
    H = np.array([[1.0, 0, 0], [1.0, 0, 0]])
    P2, _, S2, alive = resolve_contacts(P, H, np.ones(2), 0.3, np.zeros(2, dtype=bool))
    assert alive.all() and S2.tolist() == [1.0, 1.0]
    assert np.linalg.norm(P2[1] - P2[0]) >= 0.6
    assert np.abs(P2 - P).max() <= PACK_REACH * 0.3 + 1e-12  # each within its reach


def _squeezed(seed: int, s: float):
    g = get_grammar("flock")
    f = flock(200, seed=seed)
    birds0, P, _, S = flock_state(f)
    c = P.mean(axis=0)
    out = deform(g, f, Scale([s, s, s], c)).root
    assert g.checks.violations(out) == []
    birds, P2, _, S2 = flock_state(out)
    where = {b.id: c + s * (p - c) for b, p in zip(birds0, P)}  # where the squeeze put each bird
    off = np.array([np.linalg.norm(p - where[b.id]) for b, p, z in zip(birds, P2, S2) if z == 1.0])
    return P, S, P2, S2, off


@pytest.mark.parametrize("s", [0.5, 0.6, 0.8])
@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_a_squeezed_flock_packs_denser_and_its_birds_stay_similar(seed, s):
    P, S, P2, S2, off = _squeezed(seed, s)
    # the starting point: by 0.6, 12 birds were left, the largest 4.5-5.7x the median
    assert S2.max() / np.median(S2) <= MERGE_CAP + 1e-9
    assert S2.max() / S2.min() <= MERGE_CAP + 1e-9
    assert len(S2) >= {0.5: 0.75, 0.6: 0.95, 0.8: 1.0}[s] * len(S)  # merges only where packing cannot fit
    assert np.sum(S2**3) >= 0.97 * np.sum(S**3)
    # packed, not spread back: every bird within one contact radius of where the squeeze put it ...
    assert off.max() <= PACK_REACH * 0.3 * 1.5 + 1e-9
    # ... so the flock is denser: birds per convex-hull volume
    dens = len(P2) / ConvexHull(P2).volume / (len(P) / ConvexHull(P).volume)
    assert dens >= 0.55 / s**3


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_squeeze_too_hard_to_pack_merges_but_keeps_birds_similar(seed):
    P, S, P2, S2, _ = _squeezed(seed, 0.35)
    assert len(S2) < len(S)
    assert S2.max() / S2.min() <= MERGE_CAP + 1e-9
    assert len(S2) >= 0.15 * len(S)  # the first version kept 1 bird at 0.5


def test_birds_merge_only_where_packing_cannot_fit_them():
    f = flock(400, seed=5)  # lattice spacing 1.5 m
    _, P, H, S = flock_state(f)
    r0 = float(f.params["bird_radius"])
    cx = float(np.median(P[:, 0]))
    Q = P.copy()
    left = P[:, 0] < cx
    Q[left, 0] = cx + 0.15 * (P[left, 0] - cx)  # crush the left half along x only
    P2, _, S2, alive = resolve_contacts(Q, H, S, r0, np.zeros(len(P), dtype=bool))
    assert (~alive[left]).sum() >= 0.05 * left.sum()
    assert alive[~left].all() and np.all(S2[~left] == 1.0)  # no merge in the right half
    far_right = P[:, 0] > cx + 3.0  # two spacings from the crush: not even pushed
    np.testing.assert_allclose(P2[far_right], Q[far_right])
    assert S2[alive].max() / S2[alive].min() <= MERGE_CAP + 1e-9
    assert contacts(P2[alive], r0 * S2[alive])[0].size == 0


def test_squeezed_flock_stays_coherent_and_naive_interpenetrates():
    g = get_grammar("flock")
    f = flock(200, seed=1)
    _, P, _, S = flock_state(f)
    d = Scale([0.5, 0.5, 0.5], P.mean(axis=0))
    out = deform(g, f, d).root
    assert g.checks.violations(out) == []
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
