"""The integration mesh M: watertight joins, ribbon widths, attributes (Fig. 4.9)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
import shapely
from scipy.sparse.csgraph import connected_components

from waterfalls.waterfall_scenes import (
    cliff_fall_network,
    cliff_terrain,
    exploradores_branch_fall_network,
    exploradores_network,
    exploradores_pool_fall_network,
    hugo_acute_network,
    hugo_network,
    net_from,
    plane_terrain,
)
from smartshapes.waterfalls.classification import APPEARANCE, POOL_TYPE
from smartshapes.waterfalls.params import WaterfallParams
from smartshapes.waterfalls.pipeline import build_scene


def topology(M):
    """(components, Euler characteristic per component, non-manifold edge count)."""
    F = M.faces
    E = np.sort(np.vstack([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    Eu, cnt = np.unique(E, axis=0, return_counts=True)
    n = M.vertices.shape[0]
    A = sp.coo_matrix((np.ones(len(Eu)), (Eu[:, 0], Eu[:, 1])), shape=(n, n))
    _, lab = connected_components(A, directed=False)
    used = np.unique(F)
    chis = []
    for comp in np.unique(lab[used]):
        vs = used[lab[used] == comp]
        es = Eu[lab[Eu[:, 0]] == comp]
        fs = F[lab[F[:, 0]] == comp]
        chis.append(len(vs) - len(es) + len(fs))
    return len(chis), chis, int((cnt > 2).sum())


def edge_table(F):
    """Unique edges (E, 2), how many faces use each, and one face using it."""
    E = np.sort(np.vstack([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    owner = np.tile(np.arange(F.shape[0]), 3)
    Eu, inv, cnt = np.unique(E, axis=0, return_inverse=True, return_counts=True)
    face = np.empty(len(Eu), dtype=np.int64)
    face[inv.ravel()] = owner
    return Eu, cnt, face


def fall_feet_in_pools(R):
    """Sorted edges (k, 2) of the bottom cross-sections of the falls that land inside a pool."""
    M, W = R.mesh, R.waterfall
    out = []
    for a in W.arcs.values():
        if a.kind != "free_fall" or not a.end.startswith("pool:"):
            continue
        pi = [i for i, (n, k) in enumerate(M.parts) if n == a.controller][0]
        ids = np.unique(M.faces[M.face_part == pi])
        foot = ids[np.isclose(M.vertices[ids, 2], M.vertices[ids, 2].min(), atol=1e-9)]
        if foot.size == 3:
            C = foot[np.argsort(np.linalg.norm(M.vertices[foot, :2] - M.vertices[foot, :2].mean(axis=0), axis=1))[0]]
            out += [sorted((int(C), int(v))) for v in foot if v != C]
    return np.array(out, dtype=np.int64).reshape(-1, 2)


def cracks_per_node(R):
    """Boundary edges of M near each node of the hydraulic graph that are not on an outer bank.

    An edge used by one face is legitimately open on the outer boundary of the water's top
    view (ribbon banks, source and well ends, pool contours, branch-polygon rims) and along the
    sides of a free fall. It is a crack when it lies inside the top view of the horizontal
    parts (a T-junction, an overlap, a gap closed by a tiny buffer), or when it is a horizontal
    cross-section edge of a fall (its top or foot) away from a source or well. Counted within
    one half width of sources and wells, three of branch nodes (or the branch polygon's
    extent), two of a pool's contour.
    """
    M, W = R.mesh, R.waterfall
    V, F = M.vertices, M.faces
    cell = R.terrain.cell
    Eu, cnt, face = edge_table(F)
    bE, bf = Eu[cnt == 1], face[cnt == 1]
    fall = M.part_faces("free_fall")
    mid = V[bE].mean(axis=1)
    eps = 1e-3 * cell
    U = shapely.union_all(shapely.polygons(V[F[~fall]][:, :, :2])).buffer(eps, quad_segs=2).buffer(-eps, quad_segs=2)
    pts = shapely.points(mid[:, :2])
    inside = shapely.contains(U, pts) & (shapely.distance(U.boundary, pts) > 0.1 * eps)
    crack_h = ~fall[bf] & inside
    dz = np.abs(V[bE[:, 0], 2] - V[bE[:, 1], 2])
    crack_f = fall[bf] & (dz < 1e-9 * np.maximum(1.0, np.abs(mid[:, 2])))
    out = {}
    for nid, n in W.nodes.items():
        adj = [a for a in W.arcs.values() if nid in (a.origin, a.end)]
        hmax = max((0.5 * float(a.width.max()) for a in adj), default=cell)
        if n.type == "pool":
            d = shapely.distance(shapely.Polygon(R.corrected.network.pool_contour(nid[5:], R.corrected.xyz)), pts)
            rad = 2.0 * hmax
        else:
            d = np.linalg.norm(mid[:, :2] - n.xyz[:2], axis=1)
            rad = 3.0 * hmax if n.type == "branch" else hmax
            bp = [i for i, (name, kind) in enumerate(M.parts) if name == nid and kind == "branch"]
            if bp:
                ids = np.unique(F[np.isin(M.face_part, bp)])
                rad = max(rad, float(np.linalg.norm(V[ids, :2] - n.xyz[:2], axis=1).max()) + cell)
        c = crack_h & (d <= rad)
        if n.type not in ("source", "well"):
            c |= crack_f & (d <= rad)
        out[nid] = int(c.sum())
    return out


def assert_no_cracks(R):
    M = R.mesh
    assert M.joins and all(j["watertight"] for j in M.joins.values()), M.joins
    cracks = cracks_per_node(R)
    assert not any(cracks.values()), {k: v for k, v in cracks.items() if v}
    # what is used by three faces is exactly the feet of the falls landing inside pools
    Eu, cnt, _ = edge_table(M.faces)
    feet = fall_feet_in_pools(R)
    assert (cnt <= 3).all()
    np.testing.assert_array_equal(Eu[cnt == 3], feet[np.lexsort(feet.T[::-1])] if feet.size else np.zeros((0, 2), np.int64))
    ncomp, chis, _ = topology(M)
    assert all(c == 1 for c in chis)  # each connected piece is a disk, falls glued along their foot
    return ncomp


def test_valley_mesh_parts_join_without_cracks(valley_result):
    M = valley_result.mesh
    kinds = {j["kind"] for j in M.joins.values()}
    assert kinds == {"chain", "branch", "pool"}
    # one piece: the fall's foot is spliced into the pool surface as constrained edges
    assert assert_no_cracks(valley_result) == 1
    assert len(fall_feet_in_pools(valley_result)) == 2


@pytest.mark.parametrize(
    "make, name",
    [
        (hugo_network, "hugo"),
        (exploradores_network, "exploradores"),
        (exploradores_branch_fall_network, "exploradores"),
        (exploradores_pool_fall_network, "exploradores"),
        (hugo_acute_network, "hugo"),
    ],
)
def test_hand_placed_real_scenes_have_no_cracks_at_any_node(dem, make, name):
    R = build_scene(make(), dem(name))
    assert assert_no_cracks(R) == 1


@pytest.mark.parametrize("kind", ["branch", "split", "pool_lip", "into_pool", "acute", "fall"])
def test_cliff_scenes_have_no_cracks_at_any_node(kind):
    R = build_scene(cliff_fall_network(kind), cliff_terrain())
    assert assert_no_cracks(R) == 1


def _part_vertices(M, name, kind):
    pi = [i for i, (n, k) in enumerate(M.parts) if n == name and k == kind]
    return set(np.unique(M.faces[np.isin(M.face_part, pi)]).tolist())


def _fall_section(M, name, which):
    """Vertex ids of a fall's top (``"top"``) or foot cross-section (the three at its highest / lowest z)."""
    ids = np.array(sorted(_part_vertices(M, name, "free_fall")))
    z = M.vertices[ids, 2]
    return set(ids[np.isclose(z, z.max() if which == "top" else z.min(), atol=1e-9)].tolist())


def test_fall_from_a_three_arc_branch_starts_on_the_branch_polygon(dem):
    for R in (build_scene(exploradores_branch_fall_network(), dem("exploradores")), build_scene(cliff_fall_network("branch"), cliff_terrain())):
        M = R.mesh
        fall = [a for a in R.waterfall.arcs.values() if a.kind == "free_fall"][0]
        top = _fall_section(M, fall.controller, "top")
        assert len(top) == 3 and top <= _part_vertices(M, fall.origin, "branch")
        assert M.joins[fall.origin] == {"kind": "branch", "watertight": True}


def test_fall_over_a_pool_lip_starts_on_the_pool_contour(dem):
    for R in (build_scene(exploradores_pool_fall_network(), dem("exploradores")), build_scene(cliff_fall_network("pool_lip"), cliff_terrain())):
        M = R.mesh
        fall = [a for a in R.waterfall.arcs.values() if a.kind == "free_fall"][0]
        pool = fall.origin[5:]
        top = _fall_section(M, fall.controller, "top")
        assert len(top) == 3 and top <= _part_vertices(M, pool, "pool")
        np.testing.assert_allclose(M.vertices[list(top), 2], R.corrected.levels[pool])
        # the lip is on the contour: every top vertex is a boundary vertex of the pool
        Q = R.corrected.network.pool_contour(pool, R.corrected.xyz)
        d = shapely.distance(shapely.LinearRing(Q), shapely.points(M.vertices[list(top), :2]))
        assert d.max() < 1e-6


def test_fall_landing_in_a_pool_is_spliced_into_its_surface(dem):
    for R in (build_scene(exploradores_network(), dem("exploradores")), build_scene(cliff_fall_network("into_pool"), cliff_terrain())):
        M = R.mesh
        fall = [a for a in R.waterfall.arcs.values() if a.kind == "free_fall"][0]
        foot = _fall_section(M, fall.controller, "foot")
        assert len(foot) == 3 and foot <= _part_vertices(M, fall.end[5:], "pool")
        Eu, cnt, _ = edge_table(M.faces)
        used = {tuple(e): c for e, c in zip(Eu.tolist(), cnt)}
        feet = fall_feet_in_pools(R)
        assert len(feet) == 2 and all(used[tuple(e)] == 3 for e in feet.tolist())  # pool on both sides + the fall


@pytest.mark.parametrize("angle", [3.0, 5.0, 10.0, 20.0, 45.0, 90.0])
def test_acute_confluences_join_watertight_at_any_angle(angle):
    """Long enough arms: the trims grow until the ribbon ends separate (at 3 degrees their facing banks merge)."""
    a, j = np.radians(angle), np.array([50.0, 20.0])
    arm = min(170.0, 44.0 / np.sin(a / 2))  # inside the 100 m x 200 m plane
    pts = {"j": tuple(j), "o": (50.0, 3.0)}
    for name, s in (("a", 1.0), ("b", -1.0)):
        d = np.array([s * np.sin(a / 2), np.cos(a / 2)])
        pts[f"{name}0"], pts[f"{name}1"] = tuple(j + arm * d), tuple(j + 0.5 * arm * d)
    net = net_from(
        pts,
        [("a", "contact", ["a0", "a1", "j"], {"flow": 2.0}), ("b", "contact", ["b0", "b1", "j"], {"flow": 2.0}), ("o", "contact", ["j", "o"])],
        WaterfallParams(max_width_cells=6.0),
    )
    R = build_scene(net, plane_terrain((200, 100), slope=(0.0, 0.05)))
    assert assert_no_cracks(R) == 1
    assert R.mesh.joins["j"]["kind"] == "branch"


def test_ten_degree_confluence_on_a_real_dem_is_trimmed_not_merged(dem):
    R = build_scene(hugo_acute_network(10.0), dem("hugo"))
    assert R.mesh.joins["j"] == {"kind": "branch", "watertight": True}
    M = R.mesh
    ids = np.array(sorted(_part_vertices(M, "j", "branch")))
    h = 0.5 * max(float(a.width.max()) for a in R.waterfall.arcs.values())
    # the ends had to go back about h / tan(5 deg) from the node to stop overlapping
    assert np.linalg.norm(M.vertices[ids, :2] - R.waterfall.nodes["j"].xyz[:2], axis=1).max() > 0.8 * h / np.tan(np.radians(5.0))


def test_ribbons_have_the_segment_width_and_a_flat_cross_section(valley_result):
    R = valley_result
    M, W = R.mesh, R.waterfall
    part = [i for i, (n, k) in enumerate(M.parts) if n == "main.2"][0]
    ids = np.unique(M.faces[M.face_part == part])
    hw = M.attributes["halfwidth"][ids]
    assert hw.min() >= 0.5 * W.arcs["main.2"].width.min() - 1e-9
    # speed is the segment speed on the centre line and zero on both banks (Eq. 4.7 profile)
    sp_ = M.attributes["speed"][ids]
    assert sp_.min() == 0.0 and sp_.max() == pytest.approx(W.arcs["main.2"].speed.max())


def test_pool_vertices_lie_on_the_pool_plane(valley_result):
    R = valley_result
    M = R.mesh
    part = [i for i, (n, k) in enumerate(M.parts) if k == "pool"][0]
    ids = np.unique(M.faces[M.face_part == part])
    np.testing.assert_allclose(M.vertices[ids, 2], R.corrected.levels["pool"])
    assert (M.attributes["type"][ids] == POOL_TYPE).mean() > 0.5


def test_faces_of_horizontal_parts_face_up(valley_result):
    M = valley_result.mesh
    sel = ~M.part_faces("free_fall")
    V = M.vertices[M.faces[sel]]
    nz = np.cross(V[:, 1] - V[:, 0], V[:, 2] - V[:, 0])[:, 2]
    assert (nz > -1e-9).mean() > 0.99


def test_glb_export_carries_the_vertex_attributes(valley_result, tmp_path):
    import trimesh

    tm = valley_result.mesh.trimesh()
    p = tmp_path / "w.glb"
    tm.export(p)
    back = trimesh.load(p, process=False, force="mesh")
    names = set(back.vertex_attributes)
    assert {"_TYPE", "_FLOW", "_SPEED", "_FOAM", "_ROCKS", "_WAVES", "_PARTICLES"} <= names


def test_particles_attribute_is_the_table_4_1_value_of_each_vertex_type(valley_result):
    a = valley_result.mesh.attributes
    np.testing.assert_array_equal(a["particles"], APPEARANCE[np.clip(a["type"], 0, POOL_TYPE), 3])
    # a cross-section shared by a fall and the contact below it keeps the contact's 0
    R = build_scene(cliff_fall_network("fall", flow=5.0), cliff_terrain())
    M, p = R.mesh, R.mesh.attributes["particles"]
    fall = M.part_faces("free_fall")
    shared = np.intersect1d(M.faces[fall], M.faces[~fall])
    assert shared.size == 6 and (p[shared] == 0).all()
    rest = np.setdiff1d(np.arange(M.vertices.shape[0]), shared)
    np.testing.assert_array_equal(p[rest], APPEARANCE[M.attributes["type"][rest], 3])
    assert (p[np.setdiff1d(M.faces[fall], shared)] == 0.5).all()  # a ledge
    M = valley_result.mesh
    fall = np.setdiff1d(np.unique(M.faces[M.part_faces("free_fall")]), M.faces[~M.part_faces("free_fall")])  # not its shared top
    assert fall.size and (a["particles"][fall] == APPEARANCE[valley_result.waterfall.arcs["fall"].kappa[0], 3]).all()
