"""Sculpting tools (thesis 4.3.5): paste with space-time transforms and fades, cut, trajectory edits."""

from __future__ import annotations

import numpy as np
import pytest

from smartshapes.core.sequence import MeshSequence
from smartshapes.errors import BadInput
from smartshapes.examples.liquid import bump_animation
from smartshapes.fluids import CutReport, PasteReport, SpaceTimeTransform, copy_feature, cut_frames, paste_frames, write_frames_like
from smartshapes.fluids import operators as ops
from smartshapes.fluids.patch import part_border, smooth_part
from smartshapes.fluids.tools import fade_weight, timeline


@pytest.fixture(scope="module")
def flat(tmp_path_factory):
    return bump_animation(bumps=(), frames=40).save(tmp_path_factory.mktemp("flat"))


@pytest.fixture(scope="module")
def bump_rep(bumps, bumps_features):
    return copy_feature(bumps[0], bumps_features, 0)


def test_a_pasted_bump_has_the_source_height_and_trajectory(flat, bump_rep):
    rep = bump_rep
    tr = SpaceTimeTransform((0.1, 0.0, 0.2), start_frame=3)
    rp = PasteReport()
    out = list(paste_frames(flat, [(rep, tr)], report=rp))
    src = rep.max_displacements()
    assert [e["target_frame"] for e in rp.entries] == list(range(3, 33))
    for e in rp.entries:
        V = out[e["target_frame"]][0]
        top = V[np.argmax(V[:, 1])]
        assert abs(top[1] - src[e["k"]]) < 0.03 * src[e["k"]]  # the height is the source displacement (3 %)
        expect = np.array([0.1, 0.2]) + rep.centres()[e["k"]][:2] - rep.anchor()[:2]  # (u, v) = (x, -z) here
        assert np.hypot(top[0] - expect[0], top[2] - (0.2 - (rep.centres()[e["k"]][1] - rep.anchor()[1]))) < 0.02
    for t in list(range(3)) + list(range(33, 40)):
        assert np.array_equal(out[t][0], MeshSequence(flat)[t].vertices)  # frames outside the paste are untouched


def test_fades_blend_the_displacement_linearly(flat, bump_rep):
    tr = SpaceTimeTransform((0.0, 0.0, 0.0), start_frame=0, fade_in=4, fade_out=5)
    rp = PasteReport()
    list(paste_frames(flat, [(bump_rep, tr)], report=rp))
    w = [e["weight"] for e in rp.entries]
    assert w[:5] == [0.0, 0.25, 0.5, 0.75, 1.0] and w[-6:] == [1.0, 0.8, 0.6, 0.4, 0.2, 0.0]
    full = bump_rep.max_displacements()
    for e in rp.entries[1:4]:
        assert abs(e["max_displacement"] - e["weight"] * full[e["k"]]) < 0.03 * full[e["k"]]
    assert fade_weight(0, 10, 0, 0) == 1.0


def test_time_scale_stretches_the_feature_and_resamples_between_frames():
    tr = SpaceTimeTransform((0, 0, 0), start_frame=2, time_scale=2.5)
    plan = timeline(5, tr, 100)
    assert len(plan) == tr.duration(5) == 11 and plan[0].target_frame == 2 and plan[-1].k == 4
    mid = plan[1]
    assert mid.k == 0 and mid.blend == (1, pytest.approx(0.4))
    assert len(timeline(5, tr, 6)) == 4  # truncated at the target's end
    with pytest.raises(BadInput, match="time scale"):
        SpaceTimeTransform((0, 0, 0), time_scale=0)
    with pytest.raises(BadInput, match="position"):
        SpaceTimeTransform((0, float("nan"), 0))


def test_the_crown_pasted_twice_into_the_ocean_keeps_its_displacement_magnitudes(ocean, crown_rep, tmp_path):
    folder, _ = ocean
    rep = crown_rep
    pastes = [
        (rep, SpaceTimeTransform((-0.8, 0.0, -0.6), start_frame=2, time_scale=2.0, fade_out=8)),
        (rep, SpaceTimeTransform((0.9, 0.0, 0.7), rotation=(0, 45, 0), scale=1.3, start_frame=15, fade_in=4)),
    ]
    rp = PasteReport()
    out = write_frames_like(MeshSequence(folder), paste_frames(folder, pastes, report=rp), tmp_path / "out")
    assert len(out) == 60
    res = MeshSequence(tmp_path / "out")
    first = {0: 2, 1: 15}
    checked = 0
    for e in rp.entries:
        tr = pastes[e["paste"]][1]
        f = rep.frames[e["k"]]
        assert e["target_frame"] - first[e["paste"]] < tr.duration(len(rep))  # at the right frames
        if f.kind == "mesh":
            assert e["added"] == len(f.vertices) or e["weight"] == 0  # the falling drop is copied in
            continue
        if e["blend"] is not None or e["weight"] == 0:
            continue
        s = tr.scale * e["weight"]
        ratio = e["p90_displacement"] / (s * f.displacement_quantile(0.9))
        assert 0.85 < ratio < 1.15, (e, ratio)  # magnitudes match the source within 15 %
        checked += 1
    assert checked >= 20
    # fades: the first paste's last frames shrink to 0, the second starts from 0
    last0 = [e for e in rp.entries if e["paste"] == 0][-1]
    first1 = [e for e in rp.entries if e["paste"] == 1][0]
    assert last0["weight"] == 0.0 and first1["weight"] == 0.0
    ocean_frame = MeshSequence(folder)[0]
    assert np.array_equal(res[0].vertices, ocean_frame.vertices)  # nothing pasted before frame 2


def _ratios(rp: PasteReport, pastes, rep) -> np.ndarray:
    """(k, 4) target frame, paste, peak ratio and p90 ratio of each full-weight, unblended texture entry."""
    rows = []
    for e in rp.entries:
        tr, f = pastes[e["paste"]][1], rep.frames[e["k"]]
        if f.kind == "mesh" or e["blend"] is not None or e["weight"] == 0:
            continue
        s = tr.scale * e["weight"]
        rows.append(
            (
                e["target_frame"],
                e["paste"],
                e["max_displacement"] / (s * f.max_displacement()),
                e["p90_displacement"] / (s * f.displacement_quantile(0.9)),
            )
        )
    return np.array(rows)


def _edge_counts(F):
    E = np.sort(F[:, [[0, 1], [1, 2], [2, 0]]].reshape(-1, 2), axis=1)
    return np.unique(E, axis=0, return_counts=True)


def test_refining_the_patch_keeps_the_crowns_peaks_in_the_coarse_ocean(ocean, crown_rep):
    """Π refined to the texel size (insertion.py's ``refine``, our addition): the crown's 5-10 mm fingers
    survive in a 3 cm ocean. Measured: peak ratio min 0.60 -> 0.83, median 0.76 -> 0.94; p90 0.86-1.11 -> 0.91-1.03."""
    folder, _ = ocean
    rep = crown_rep
    pastes = [
        (rep, SpaceTimeTransform((-0.8, 0.0, -0.6), start_frame=2, time_scale=2.0, fade_out=8)),
        (rep, SpaceTimeTransform((0.9, 0.0, 0.7), rotation=(0, 45, 0), scale=1.3, start_frame=15, fade_in=4)),
    ]
    plain_rp = PasteReport()
    list(paste_frames(folder, pastes, report=plain_rp, refine=False))
    rp = PasteReport()
    out = list(paste_frames(folder, pastes, report=rp))  # refine=True is the default
    plain, ref = _ratios(plain_rp, pastes, rep), _ratios(rp, pastes, rep)
    assert len(ref) >= 20 and np.array_equal(plain[:, :2], ref[:, :2])
    assert (ref[:, 2] >= plain[:, 2] - 1e-12).all()  # never lower: the target's own vertices move as before
    assert ref[:, 2].min() >= 0.8 and np.median(ref[:, 2]) >= 0.9, ref[:, 2]
    assert np.median(ref[:, 2]) - np.median(plain[:, 2]) >= 0.1
    assert ((0.85 < ref[:, 3]) & (ref[:, 3] < 1.15)).all(), ref[:, 3]  # the p90 magnitudes still match within 15 %
    seq = MeshSequence(folder)
    for t in (0, 1, *range(47, 60)):  # frames no paste touches are byte-identical
        assert np.array_equal(out[t][0], seq[t].vertices) and np.array_equal(out[t][1], seq[t].faces)
    V, F = out[30]  # both pastes are texture frames here: refined, still a conforming manifold
    V0, F0 = seq[30].vertices, seq[30].faces
    moved = np.abs(V[: len(V0)] - V0).max(axis=1) > 0
    assert len(V) > len(V0) + 1000 and 0 < moved.sum() < 0.2 * len(V0)  # new vertices appended; the ocean's own move only in Π
    E, c = _edge_counts(F)
    E0, c0 = _edge_counts(F0)
    assert c.max() == 2 and (c == 1).sum() >= (c0 == 1).sum()
    assert len(np.unique(F)) - len(E) + len(F) == len(np.unique(F0)) - len(E0) + len(F0)  # Euler characteristic
    bl = lambda V, E: np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1).sum()
    assert bl(V, E[c == 1]) == pytest.approx(bl(V0.astype(np.float64), E0[c0 == 1]), rel=1e-6)  # the same open border


def test_a_cut_crown_leaves_a_smooth_surface(splash_path, splash_features, crown_rep, tmp_path):
    fs = splash_features
    fid = crown_rep.feature_id
    rp = CutReport()
    seq = MeshSequence(splash_path)
    cut = list(cut_frames(seq, fs, fid, report=rp))
    assert len(cut) == len(seq) and rp.frames == list(range(0, 23))
    assert rp.deleted[:9] == [ff.n_vertices for ff in fs.members(fid)[:9]]  # the drop is removed
    assert len(cut[4][0]) == len(seq[4].vertices) - fs.members(fid)[4].n_vertices
    # stored like the input (float32 NPZ): the check runs on what a reader gets back
    from smartshapes.core.sequence import save_sequence

    save_sequence([cut[t] for t in (12, 16, 20)], tmp_path / "cut")
    out = MeshSequence(tmp_path / "cut")
    worst = 0.0
    for j, t in enumerate((12, 16, 20)):
        V, F = out[j].vertices, out[j].faces
        ip, ix, fc = ops.vertex_neighbours(F, len(V))
        ff = fs.frame_feature(t, dict(fs.feature(fid).nodes)[t])
        from smartshapes.fluids.representation import feature_patch

        p = feature_patch(seq[t].vertices, seq[t].faces, ff)
        mask = np.zeros(len(V), dtype=bool)
        mask[p.ids] = True
        inner = p.ids[~part_border(ip, ix, mask, ops.mesh_boundary_vertices(ip, fc))[p.ids]]
        # distance of each smoothed vertex from the mean of its neighbours: 0 on a harmonic (smooth) surface
        mean = np.array([V[ix[ip[v] : ip[v + 1]]].mean(axis=0) for v in inner])
        worst = max(worst, float(np.linalg.norm(V[inner] - mean, axis=1).max()))
        # and an independent smoothing of the cut region does not move it either
        again = smooth_part(V, ip, ix, p.ids, part_border(ip, ix, mask, ops.mesh_boundary_vertices(ip, fc)), solver="cg", rtol=1e-12)
        worst = max(worst, float(np.linalg.norm(again - V[p.ids], axis=1).max()))
        assert V[p.ids, 1].max() < seq[t].vertices[p.ids, 1].max() - 0.02  # the crown's rim is gone
    assert worst < 1e-9  # no vertex off the smoothed surface by more than 1 nm
    assert max(rp.max_removed) > 0.05
    assert np.array_equal(cut[40][0], seq[40].vertices)  # frames without the feature are untouched


def test_trajectory_edits_move_a_frame_of_the_feature(flat, crown_rep):
    import copy

    rep = copy.deepcopy(crown_rep)
    rep.move_frame(3, (0.0, 0.0, 0.1))  # raise the drop by 10 cm at its 4th frame
    tr = SpaceTimeTransform((0.0, 0.0, 0.0), start_frame=0)
    a = list(paste_frames(flat, [(crown_rep, tr)]))
    b = list(paste_frames(flat, [(rep, tr)]))
    n0 = len(MeshSequence(flat)[3].vertices)
    np.testing.assert_allclose(b[3][0][n0:] - a[3][0][n0:], [[0.0, 0.1, 0.0]] * (len(a[3][0]) - n0), atol=1e-6)
    np.testing.assert_allclose(b[4][0], a[4][0])
    with pytest.raises(BadInput, match="trajectory"):
        rep.move_frame(99, (0, 0, 1))
