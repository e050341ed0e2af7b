"""Feature groups (thesis 4.3.5, Fig. 4.29): the crown splash -- drop, crown and droplets -- copied, pasted and cut as one."""

from __future__ import annotations

import numpy as np
import pytest

from smartshapes.core.sequence import MeshSequence
from smartshapes.errors import BadInput
from smartshapes.examples.liquid import bump_animation
from smartshapes.fluids import PasteReport, SpaceTimeTransform, paste_frames
from smartshapes.fluids.fileformat import feature_from_bytes, feature_to_bytes
from smartshapes.fluids.groups import FeatureGroup, copy_group, parse_feature_ids
from smartshapes.fluids.tools import CutReport, cut_edits, euler_matrix


def splash_ids(fs):
    """The crown splash of the shared drop splash: (crown, crater, droplets) feature ids.

    The crown's feature begins with the falling drop (a mixed feature); the crater is the open
    feature inside the crown, on the pool's floor; droplets are closed and fly above the pool.
    """
    crown = fs.feature_of(16, CROWN_OF[0](fs, 16).index)
    inner = [ff for ff in fs.frame_features[20] if not ff.closed and ff.n_vertices > 300 and np.hypot(ff.centroid[0], ff.centroid[2]) < 0.1]
    crater = fs.feature_of(20, min(inner, key=lambda ff: ff.centroid[1]).index)
    droplets = []
    for f in fs.features:
        m = fs.members(f.id)
        if all(x.closed for x in m) and 12 <= f.first_frame <= 35 and max(x.centroid[1] for x in m) > 0.1:
            droplets.append(f.id)
    return crown, crater, droplets


CROWN_OF: list = []


@pytest.fixture(scope="module")
def splash_group(splash_path, splash_features, crown_of):
    CROWN_OF[:] = [crown_of]
    crown, crater, droplets = splash_ids(splash_features)
    return copy_group(splash_path, splash_features, [crown, crater, *droplets], fps=60.0)


@pytest.fixture(scope="module")
def flat(tmp_path_factory):
    return bump_animation(bumps=(), frames=60, resolution=96).save(tmp_path_factory.mktemp("flat"))


def test_the_crown_splash_is_many_features_and_one_group(splash_features, splash_group):
    crown, crater, droplets = splash_ids(splash_features)
    # the finding: the splash is the crown (with the drop it grows from), its crater and about 20 droplets
    assert crown != crater and len(droplets) >= 15 and splash_features.members(crown)[0].closed
    g = splash_group
    assert isinstance(g, FeatureGroup) and g.feature_ids == [crown, crater, *droplets]
    assert g.first_frame == 0 and g.last_frame >= 40
    # one local frame: every member's centres map back onto its source frame features' centroids
    for m in g.members:
        src = np.array([ff.centroid for ff in splash_features.members(m.feature_id)])
        np.testing.assert_allclose(m.to_world(m.centres()), src, atol=1e-9)
        assert np.array_equal(m.axes, g.axes) and np.array_equal(m.origin, g.origin)
    assert np.allclose(g.axes[2], [0, 1, 0], atol=0.05)  # the normal axis is the pool's
    np.testing.assert_allclose(g.anchor(), g.member(crown).anchor())  # the crown's first texture frame anchors it


def test_a_group_round_trips_through_one_stf(splash_group):
    back = feature_from_bytes(feature_to_bytes(splash_group), where="splash.stf")
    assert isinstance(back, FeatureGroup) and back.feature_ids == splash_group.feature_ids and back.fps == 60.0
    for a, b in zip(back.members, splash_group.members):
        assert a.kinds == b.kinds and [f.frame for f in a.frames] == [f.frame for f in b.frames]
        np.testing.assert_array_equal(a.centres(), b.centres())
        for fa, fb in zip(a.frames, b.frames):
            if fa.kind == "mesh":
                np.testing.assert_array_equal(fa.vertices, fb.vertices)
            else:
                np.testing.assert_array_equal(fa.disp, fb.disp)


def _placed(rp: PasteReport) -> dict[tuple[int, int], np.ndarray]:
    """{(feature, target frame): placed centre} of a paste's report (frames where the member sits on a source frame)."""
    return {(e["feature"], e["target_frame"]): np.array(e["centre"]) for e in rp.entries if e["blend"] is None}


def test_a_pasted_group_keeps_its_members_relative_positions_and_timing(flat, splash_group):
    g = splash_group
    s, ts, start = 1.4, 2.0, 3
    tr = SpaceTimeTransform((0.2, 0.0, -0.1), rotation=(0.0, 90.0, 0.0), scale=s, start_frame=start, time_scale=ts, align=False)
    rp = PasteReport()
    out = list(paste_frames(flat, [(g, tr)], report=rp))
    placed = _placed(rp)
    crown = g.feature_ids[0]
    R = euler_matrix(tr.rotation)
    checked = 0
    for m, off in zip(g.members, g.offsets_in_time()):
        first = min(t for (f, t) in placed if f == m.feature_id)
        assert first == start + int(np.ceil(off * ts - 1e-9))  # each member starts on the group's clock
        for k, fr in enumerate(m.frames):
            t = start + round((fr.frame - g.first_frame) * ts)
            if (crown, t) not in placed or (m.feature_id, t) not in placed or m.feature_id == crown:
                continue
            kc = next(i for i, f in enumerate(g.member(crown).frames) if f.frame == fr.frame)
            src = m.to_world(m.centres()[k]) - g.member(crown).to_world(g.member(crown).centres()[kc])
            got = placed[(m.feature_id, t)] - placed[(crown, t)]
            np.testing.assert_allclose(got, s * (R @ src), atol=1e-6)  # rigidly placed together
            checked += 1
    assert checked > 50
    # the droplets land in the target as separate closed meshes, as many as the source had at that frame
    base = MeshSequence(flat)
    t = start + round(20 * ts)
    assert len(out[t][0]) > len(base[t].vertices)


def test_a_group_fade_out_fades_the_whole_splash_at_its_end(flat, splash_group):
    tr = SpaceTimeTransform((0.0, 0.0, 0.0), start_frame=0, fade_out=10)
    rp = PasteReport()
    list(paste_frames(flat, [(splash_group, tr)], report=rp))
    D = tr.duration(len(splash_group))
    for e in rp.entries:
        assert e["weight"] == pytest.approx(min(1.0, (D - 1 - e["target_frame"]) / 10))


def test_a_path_moves_the_droplets_and_not_the_crown(flat, splash_group):
    g = splash_group
    crown, crater, *droplets = g.feature_ids
    base = SpaceTimeTransform((0.0, 0.0, 0.0), start_frame=0, align=False)
    rp0 = PasteReport()
    list(paste_frames(flat, [(g, base)], report=rp0))
    p0 = _placed(rp0)
    # Fig. 4.29: "we edited the trajectory of the droplets to change the height of their fall"
    lift = SpaceTimeTransform(
        (0.0, 0.0, 0.0),
        start_frame=0,
        align=False,
        path=((18, (0.0, 0.0, 0.0)), (30, (0.0, 0.15, 0.0))),
        path_features=tuple(droplets),
        path_relative=True,
    )
    rp1 = PasteReport()
    list(paste_frames(flat, [(g, lift)], report=rp1))
    p1 = _placed(rp1)
    for (f, t), c in p1.items():
        dy = c - p0[(f, t)]
        want = 0.0 if f not in droplets else 0.15 * float(np.clip((t - 18) / 12, 0, 1))
        np.testing.assert_allclose(dy, [0.0, want, 0.0], atol=1e-9)
    # absolute keys: the droplets' mean centre passes through the given points
    c20 = np.mean([c for (f, t), c in p0.items() if f in droplets and t == 20], axis=0)
    c26 = np.mean([c for (f, t), c in p0.items() if f in droplets and t == 26], axis=0)
    keys = ((20, tuple(c20 + [0.05, 0.1, 0.0])), (26, tuple(c26 + [0.0, 0.2, 0.0])))
    rp2 = PasteReport()
    list(paste_frames(flat, [(g, SpaceTimeTransform((0.0, 0.0, 0.0), align=False, path=keys, path_features=tuple(droplets)))], report=rp2))
    p2 = _placed(rp2)
    for t, want in keys:
        got = np.mean([c for (f, tt), c in p2.items() if f in droplets and tt == t], axis=0)
        np.testing.assert_allclose(got, want, atol=1e-9)
    with pytest.raises(BadInput, match="trajectory of feature"):
        list(paste_frames(flat, [(g, SpaceTimeTransform((0, 0, 0), path=keys, path_features=(999,)))]))
    with pytest.raises(BadInput, match="trajectory key at frame 59"):
        list(paste_frames(flat, [(g, SpaceTimeTransform((0, 0, 0), path=((59, (0, 0, 0)),), path_features=tuple(droplets)))]))


def test_cutting_the_group_removes_the_drop_the_crown_and_the_droplets(splash_path, splash_features, splash_group):
    seq = MeshSequence(splash_path)
    rp = CutReport()
    edits = cut_edits(seq, splash_features, splash_group.feature_ids, report=rp)
    crown, crater, *droplets = splash_group.feature_ids
    # the falling drop is gone: nothing is left above the pool before the impact
    assert seq[4].vertices[:, 1].max() > 0.5 and edits[4][0][:, 1].max() < 0.12
    # every droplet of the group is deleted: the frame has that many fewer vertices
    t = 22
    gone = sum(
        splash_features.frame_feature(t, k).n_vertices
        for fid in droplets + [crown]
        for (tt, k) in splash_features.feature(fid).nodes
        if tt == t and splash_features.frame_feature(t, k).closed
    )
    assert len(seq[t].vertices) - len(edits[t][0]) == gone > 0
    # and the crown's sheet is smoothed down towards the pool: the body of water is flat again
    from smartshapes.fluids import operators as ops

    k = splash_features.feature(crown).index_at(t)
    top = seq[t].vertices[splash_features.frame_feature(t, k).vertex_ids, 1].max()
    V, F = edits[t]
    ip, ix, _ = ops.vertex_neighbours(F, len(V))
    _, lab = ops.region_components(ip, ix, np.ones(len(V), dtype=bool))
    body = lab == np.bincount(lab).argmax()
    assert top > 0.15 and V[body, 1].max() < 0.65 * top  # (the sheet outside the feature's margin stays)


def test_feature_ids_parse_lists_and_ranges():
    assert parse_feature_ids("2,3,7") == [2, 3, 7]
    assert parse_feature_ids("4-6, 2, 5") == [4, 5, 6, 2]
    with pytest.raises(BadInput, match="--feature"):
        parse_feature_ids("2,x")
    with pytest.raises(BadInput, match="--feature"):
        parse_feature_ids("5-3")
