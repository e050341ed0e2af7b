"""The integration mesh M (thesis 4.2.2.4, Fig. 4.9): one water surface from all the parts.

Parts and how they are built:

* **contact ribbons**: each fine contact path extruded by ``epsilon / 2`` on both sides along its
  top-view normal, one cross-section (left bank, centre, right bank) per path vertex, flat
  across (the water surface is level across the stream). The centre line and the normals are
  the fine path low-passed over about one ribbon width: wiggles finer than the ribbon (the
  path's detail size is about one cell, the width several) would fold the inner bank over;
* **branch polygons**: where three or more arcs meet, each ribbon is trimmed back from the node
  by a radius chosen so that the ribbon ends do not overlap in angle, and the polygon is the fan
  from the node through all ribbon-end vertices sorted by angle;
* **pools**: the closed contour at the pool's level, triangulated (constrained Delaunay, GEOS);
* **free falls**: swept along the fall curve from the cross-section of their incoming segment.

Joins are **watertight** (shared vertices, no cracks):

* one-in one-out nodes (contact -> contact, contact -> free fall, free fall -> contact) share one
  cross-section, at the node, with the mean width and direction of the two arcs;
* branch polygons use the ribbon-end vertices themselves;
* a contact entering or leaving a pool is cut where its path crosses the contour; its end
  cross-section is snapped onto the contour and spliced into it (the contour samples in between
  are dropped), so the ribbon's last edge is a piece of the pool's boundary.

Not joined (documented limits): a free fall that ends inside a pool reaches the pool surface
(its bottom edge lies in the pool plane, a T-junction), and a free fall starting at a branch of
three or more arcs or at a pool starts on its own cross-section.

Per-vertex attributes: ``type`` (index into TYPES, :data:`~smartshapes.waterfalls.classification.POOL_TYPE`
for pools), ``flow``, ``speed`` (Eq. 4.7 across ribbons: the segment speed on the centre line,
0 on the banks; ballistic ``sqrt(v0^2 + 2 g drop)`` on falls; 0 on pools, whose speed comes from
the 2D fluid of the speed map), ``velocity`` (top-view vector), ``foam``, ``rocks``, ``waves``
(Table 4.1), ``halfwidth`` and ``depth`` (for the riverbed profile).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from smartshapes.waterfalls.classification import APPEARANCE, POOL_TYPE
from smartshapes.waterfalls.network import WaterfallNetwork
from smartshapes.waterfalls.slope import CorrectedNetwork

__all__ = ["PART_KINDS", "IntegrationMesh", "build_integration_mesh"]

PART_KINDS = ("contact", "branch", "pool", "free_fall")
GRAVITY = 9.81


@dataclass
class IntegrationMesh:
    """M: vertices, faces, per-vertex attributes and the part of each face.

    Attributes
    ----------
    vertices : (V, 3) float
    faces : (F, 3) int
        Counter-clockwise seen from above for the horizontal parts.
    attributes : dict name -> (V,) or (V, 2) array
        ``type, flow, speed, velocity, foam, rocks, waves, halfwidth, depth``.
    face_part : (F,) int
        Index into ``parts``.
    parts : list of (name, kind)
        ``kind`` in :data:`PART_KINDS`; name = controller id, node id or pool id.
    joins : dict
        Per join node: ``{"kind": "chain"|"branch"|"pool", "watertight": bool}``.
    """

    vertices: np.ndarray
    faces: np.ndarray
    attributes: dict[str, np.ndarray]
    face_part: np.ndarray
    parts: list[tuple[str, str]]
    joins: dict[str, dict] = field(default_factory=dict)

    def part_faces(self, kind: str) -> np.ndarray:
        """Bool (F,) of faces in parts of one kind."""
        kinds = np.array([k for _, k in self.parts] or ["contact"])
        return kinds[self.face_part] == kind if self.faces.size else np.zeros(0, bool)

    def trimesh(self):
        """A ``trimesh.Trimesh`` with the attributes as glTF custom vertex attributes (``_TYPE``...)."""
        import trimesh

        m = trimesh.Trimesh(vertices=self.vertices, faces=self.faces, process=False)
        for k, v in self.attributes.items():
            if v.ndim == 1:
                m.vertex_attributes[f"_{k.upper()}"] = v.astype(np.float32)
            else:
                for j in range(v.shape[1]):
                    m.vertex_attributes[f"_{k.upper()}_{'XY'[j]}"] = v[:, j].astype(np.float32)
        return m


class _Builder:
    def __init__(self) -> None:
        self.V: list[np.ndarray] = []
        self.A: dict[str, list] = {k: [] for k in ("type", "flow", "speed", "vx", "vy", "halfwidth", "depth")}
        self.F: list[np.ndarray] = []
        self.FP: list[np.ndarray] = []
        self.parts: list[tuple[str, str]] = []
        self.n = 0

    def add(self, xyz: np.ndarray, *, type_, flow, speed, vel, halfwidth, depth) -> np.ndarray:
        xyz = np.atleast_2d(np.asarray(xyz, dtype=np.float64))
        k = xyz.shape[0]
        idx = np.arange(self.n, self.n + k)
        self.n += k
        self.V.append(xyz)
        b = lambda v: np.broadcast_to(np.asarray(v, dtype=np.float64), (k,))  # noqa: E731
        vel = np.broadcast_to(np.asarray(vel, dtype=np.float64), (k, 2))
        self.A["type"].append(b(type_))
        self.A["flow"].append(b(flow))
        self.A["speed"].append(b(speed))
        self.A["vx"].append(vel[:, 0])
        self.A["vy"].append(vel[:, 1])
        self.A["halfwidth"].append(b(halfwidth))
        self.A["depth"].append(b(depth))
        return idx

    def positions(self) -> np.ndarray:
        """All vertices as one array, kept as the builder's storage (edit it in place)."""
        if len(self.V) != 1:
            self.V = [np.vstack(self.V) if self.V else np.zeros((0, 3))]
        return self.V[0]

    def attr(self, name: str, ids: np.ndarray) -> np.ndarray:
        return np.concatenate(self.A[name])[ids]

    def part(self, name: str, kind: str) -> int:
        self.parts.append((name, kind))
        return len(self.parts) - 1

    def faces(self, F: np.ndarray, part: int) -> None:
        F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
        if F.size:
            self.F.append(F)
            self.FP.append(np.full(F.shape[0], part, dtype=np.int64))

    def finish(self, joins: dict) -> IntegrationMesh:
        V = np.vstack(self.V) if self.V else np.zeros((0, 3))
        F = np.vstack(self.F) if self.F else np.zeros((0, 3), dtype=np.int64)
        FP = np.concatenate(self.FP) if self.FP else np.zeros(0, dtype=np.int64)
        cat = {k: (np.concatenate(v) if v else np.zeros(0)) for k, v in self.A.items()}
        t = cat["type"].astype(np.int64)
        app = APPEARANCE[np.clip(t, 0, POOL_TYPE)] if t.size else np.zeros((0, 4))
        attrs = {
            "type": t,
            "flow": cat["flow"],
            "speed": cat["speed"],
            "velocity": np.column_stack([cat["vx"], cat["vy"]]) if t.size else np.zeros((0, 2)),
            "foam": app[:, 0].copy(),
            "rocks": app[:, 1].copy(),
            "waves": app[:, 2].copy(),
            "halfwidth": cat["halfwidth"],
            "depth": cat["depth"],
        }
        return IntegrationMesh(V, F, attrs, FP, self.parts, joins)


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(n > 1e-12, v / np.maximum(n, 1e-12), 0.0)


def _tangents(P: np.ndarray) -> np.ndarray:
    """Top-view unit tangents (m, 2) at path vertices (mean of adjacent segment directions)."""
    d = _unit(np.diff(P[:, :2], axis=0))
    t = np.empty((P.shape[0], 2))
    t[0], t[-1] = d[0], d[-1]
    t[1:-1] = _unit(d[:-1] + d[1:])
    bad = np.linalg.norm(t, axis=1) < 0.5
    if bad.any():
        t[bad] = d[np.minimum(np.flatnonzero(bad), d.shape[0] - 1)]
    return t


def _smooth_tangents(P: np.ndarray, halfwidth: float) -> np.ndarray:
    """Tangents averaged over about one ribbon width of path on each side.

    Offsetting a polyline by more than its radius of curvature folds the inner bank over;
    averaging the directions over the ribbon width keeps the offset curve regular.
    """
    t = _tangents(P)
    seg = np.linalg.norm(np.diff(P[:, :2], axis=0), axis=1)
    step = float(np.median(seg)) if seg.size else 1.0
    k = int(np.clip(np.ceil(2.0 * halfwidth / max(step, 1e-9)), 0, (P.shape[0] - 1) // 2))
    if k < 1:
        return t
    pad = np.pad(t, ((k, k), (0, 0)), mode="edge")
    c = np.cumsum(np.vstack([np.zeros((1, 2)), pad]), axis=0)
    avg = (c[2 * k + 1 :] - c[: -2 * k - 1]) / (2 * k + 1)
    out = _unit(avg)
    bad = np.linalg.norm(out, axis=1) < 0.5
    out[bad] = t[bad]
    out[0], out[-1] = t[0], t[-1]  # ends keep their own direction (joins use it)
    return out


def _smooth_centre(P: np.ndarray, halfwidth: float) -> np.ndarray:
    """The path's top-view positions low-passed over about one half width (ends fixed, z kept)."""
    seg = np.linalg.norm(np.diff(P[:, :2], axis=0), axis=1)
    step = float(np.median(seg)) if seg.size else 1.0
    k = int(np.clip(np.ceil(halfwidth / max(step, 1e-9)), 0, (P.shape[0] - 1) // 2))
    if k < 1 or P.shape[0] < 3:
        return P
    pad = np.pad(P[:, :2], ((k, k), (0, 0)), mode="reflect", reflect_type="odd")
    c = np.cumsum(np.vstack([np.zeros((1, 2)), pad]), axis=0)
    out = P.copy()
    out[:, :2] = (c[2 * k + 1 :] - c[: -2 * k - 1]) / (2 * k + 1)
    out[0], out[-1] = P[0], P[-1]
    return out


def _cum(P: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])


def _cut_from_start(P: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray]:
    """Path with its first ``s`` metres (arc length) removed; returns (new path, kept index map)."""
    S = _cum(P)
    k = int(np.searchsorted(S, s, side="right"))
    if k >= P.shape[0]:
        return P[-2:].copy(), np.array([P.shape[0] - 2, P.shape[0] - 1])
    f = (s - S[k - 1]) / max(S[k] - S[k - 1], 1e-12)
    q = P[k - 1] + f * (P[k] - P[k - 1])
    return np.vstack([q, P[k:]]), np.concatenate([[k - 1], np.arange(k, P.shape[0])])


def _cut_to_end(P: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray]:
    Q, idx = _cut_from_start(P[::-1], s)
    return Q[::-1], (P.shape[0] - 1 - idx)[::-1]


def _seg_cross(a: np.ndarray, b: np.ndarray, Q: np.ndarray) -> tuple[float, float] | None:
    """First intersection of segment a->b with the closed polygon Q: (t along ab, param along Q)."""
    c = Q
    d = np.roll(Q, -1, axis=0)
    r = b - a
    s = d - c
    den = r[0] * s[:, 1] - r[1] * s[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((c[:, 0] - a[0]) * s[:, 1] - (c[:, 1] - a[1]) * s[:, 0]) / den
        u = ((c[:, 0] - a[0]) * r[1] - (c[:, 1] - a[1]) * r[0]) / den
    ok = (np.abs(den) > 1e-15) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    if not ok.any():
        return None
    k = np.flatnonzero(ok)[np.argmin(t[ok])]
    return float(t[k]), float(k + u[k])


def _project_on_polygon(Q: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, float]:
    """Nearest point of the closed polygon Q to p, and its parameter (edge index + fraction)."""
    a = Q
    b = np.roll(Q, -1, axis=0)
    ab = b - a
    L2 = np.maximum((ab**2).sum(axis=1), 1e-300)
    t = np.clip(((p[None] - a) * ab).sum(axis=1) / L2, 0, 1)
    proj = a + t[:, None] * ab
    k = int(np.argmin(((proj - p[None]) ** 2).sum(axis=1)))
    return proj[k], k + float(t[k])


_TRI_CACHE: dict[bytes, np.ndarray | None] = {}


def _triangulate_polygon(poly: np.ndarray) -> np.ndarray | None:
    """Constrained Delaunay triangles (indices into poly) of a simple polygon, CCW; None on failure.

    Results are cached by the polygon's coordinates (the editor re-triangulates unchanged pools).
    """
    key = np.ascontiguousarray(poly, dtype=np.float64).tobytes()
    if key in _TRI_CACHE:
        F = _TRI_CACHE[key]
        return None if F is None else F.copy()
    F = _triangulate_uncached(poly)
    if len(_TRI_CACHE) > 4096:
        _TRI_CACHE.clear()
    _TRI_CACHE[key] = F
    return None if F is None else F.copy()


def _triangulate_uncached(poly: np.ndarray) -> np.ndarray | None:
    import shapely

    try:
        P = shapely.Polygon(poly)
        if not P.is_valid or P.area <= 0:
            return None
        tris = shapely.constrained_delaunay_triangles(P)
    except Exception:  # GEOS topology errors on degenerate contours
        return None
    key = {(round(float(x), 9), round(float(y), 9)): i for i, (x, y) in enumerate(poly)}
    out = []
    for g in tris.geoms:
        co = list(g.exterior.coords)[:3]
        try:
            idx = [key[(round(float(x), 9), round(float(y), 9))] for x, y in co]
        except KeyError:
            return None
        out.append(idx)
    F = np.array(out, dtype=np.int64).reshape(-1, 3)
    a, b, c = poly[F[:, 0]], poly[F[:, 1]], poly[F[:, 2]]
    area = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    F[area < 0] = F[area < 0][:, ::-1]
    return F


def _strip_faces(L: np.ndarray, C: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Triangles between consecutive cross-sections (left, centre, right index arrays)."""
    l0, l1, c0, c1, r0, r1 = L[:-1], L[1:], C[:-1], C[1:], R[:-1], R[1:]
    return np.concatenate(
        [np.column_stack([c0, c1, l1]), np.column_stack([c0, l1, l0]), np.column_stack([r0, r1, c1]), np.column_stack([r0, c1, c0])]
    )


@dataclass
class _Section:
    L: int
    C: int
    R: int


def build_integration_mesh(corrected: CorrectedNetwork, W: WaterfallNetwork, *, min_halfwidth: float = 0.0) -> IntegrationMesh:
    """Assemble M from the waterfall network (see the module docstring).

    Parameters
    ----------
    corrected : CorrectedNetwork
        For pool contours and levels.
    W : WaterfallNetwork
    min_halfwidth : float
        Half width given to pool-bed profiles (metres); ribbons use their own.
    """
    net = corrected.network
    xyz = corrected.xyz
    B = _Builder()
    joins: dict[str, dict] = {}
    arcs = W.arcs
    incident: dict[str, list[tuple[str, str]]] = {}  # node -> [(controller, "in"/"out")]
    for a in arcs.values():
        incident.setdefault(a.end, []).append((a.controller, "in"))
        incident.setdefault(a.origin, []).append((a.controller, "out"))

    # ---- 1. centre paths after trims and pool cuts ---------------------------------------------
    paths: dict[str, np.ndarray] = {a.controller: a.xyz.copy() for a in arcs.values()}
    vmap: dict[str, np.ndarray] = {a.controller: np.arange(a.xyz.shape[0]) for a in arcs.values()}
    contours = {c.id: net.pool_contour(c.id, xyz) for c in net.controllers.values() if c.type == "pool"}
    for cid, Q in contours.items():
        area = 0.5 * np.sum(Q[:, 0] * np.roll(Q[:, 1], -1) - np.roll(Q[:, 0], -1) * Q[:, 1])
        if area < 0:
            contours[cid] = Q[::-1].copy()
    pool_cut: dict[str, dict] = {}  # controller -> {"pool", "end": "start"/"end"}
    for node_id, inc in incident.items():
        node = W.nodes[node_id]
        if node.type == "pool":
            Q = contours[node_id[5:]]
            for cid, role in inc:
                a = arcs[cid]
                if a.kind != "contact":
                    continue
                P = paths[cid]
                if role == "in":
                    hit = None
                    for k in range(P.shape[0] - 1):
                        h = _seg_cross(P[k, :2], P[k + 1, :2], Q)
                        if h is not None:
                            hit = (k, h[0])
                            break
                    if hit is None:
                        continue
                    k, t = hit
                    q = P[k] + t * (P[k + 1] - P[k])
                    if k == 0 and t < 1e-9:
                        continue
                    paths[cid] = np.vstack([P[: k + 1], q])
                    vmap[cid] = np.concatenate([vmap[cid][: k + 1], [min(k, a.segments - 1)]])
                    pool_cut[cid] = {"pool": node_id, "end": "end"}
                else:
                    hit = None
                    for k in range(P.shape[0] - 2, -1, -1):
                        h = _seg_cross(P[k + 1, :2], P[k, :2], Q)
                        if h is not None:
                            hit = (k, 1.0 - h[0])
                            break
                    if hit is None:
                        continue
                    k, t = hit
                    q = P[k] + t * (P[k + 1] - P[k])
                    paths[cid] = np.vstack([q, P[k + 1 :]])
                    vmap[cid] = np.concatenate([[k], vmap[cid][k + 1 :]])
                    pool_cut[cid] = {"pool": node_id, "end": "start"}
    fan_nodes = []
    for node_id, inc in incident.items():
        node = W.nodes[node_id]
        if node.type == "pool" or len(inc) < 3:
            continue
        fan_nodes.append(node_id)
        c = node.xyz[:2]
        hw = [0.5 * float(arcs[cid].vertex_width()[-1 if role == "in" else 0]) for cid, role in inc]
        dirs = []
        for cid, role in inc:
            P = paths[cid]
            far = P[-2] if role == "in" else P[1]
            dirs.append(np.arctan2(far[1] - c[1], far[0] - c[0]))
        dirs = np.sort(np.mod(dirs, 2 * np.pi))
        gaps = np.diff(np.concatenate([dirs, dirs[:1] + 2 * np.pi]))
        theta = max(float(gaps.min()), 1e-3)
        hmax = max(hw)
        # ribbon ends stop overlapping in angle when atan(h / r) < theta / 2; capped at 4 h
        r = float(np.clip(1.15 * hmax / np.tan(min(theta, 3.0) / 2), 1.2 * hmax, 4.0 * hmax))
        for cid, role in inc:
            P = paths[cid]
            Lp = _cum(P)[-1]
            rr = min(r, 0.4 * Lp)
            if arcs[cid].kind == "free_fall":
                continue
            if role == "in":
                paths[cid], keep = _cut_to_end(P, rr)
            else:
                paths[cid], keep = _cut_from_start(P, rr)
            vmap[cid] = vmap[cid][keep]

    # ---- 2. shared cross-sections at one-in one-out nodes --------------------------------------
    shared: dict[tuple[str, str], _Section] = {}  # (controller, "start"/"end") -> section
    chain_offsets: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for node_id, inc in incident.items():
        node = W.nodes[node_id]
        if node.type == "pool" or len(inc) != 2:
            continue
        (ca, ra), (cb, rb) = inc
        if ra == rb:
            continue
        cin, cout = (ca, cb) if ra == "in" else (cb, ca)
        A, Bp = arcs[cin], arcs[cout]
        PA, PB = paths[cin], paths[cout]
        tA = _tangents(PA)[-1] if A.kind == "contact" else _unit(PA[-1, :2] - PA[0, :2])
        tB = _tangents(PB)[0] if Bp.kind == "contact" else _unit(PB[-1, :2] - PB[0, :2])
        t = _unit(tA + tB) if np.linalg.norm(tA + tB) > 1e-6 else (tA if np.linalg.norm(tA) > 0 else np.array([1.0, 0.0]))
        if np.linalg.norm(t) < 0.5:
            t = np.array([1.0, 0.0])
        n = np.array([-t[1], t[0]])
        h = 0.25 * (A.vertex_width()[-1] + Bp.vertex_width()[0])
        p = node.xyz
        kA = A.vertex_segment()[vmap[cin][-1]] if A.kind == "contact" else 0
        kB = Bp.vertex_segment()[vmap[cout][0]] if Bp.kind == "contact" else 0
        speed = float(A.speed[kA])
        idx = B.add(
            np.array([[p[0] + h * n[0], p[1] + h * n[1], p[2]], p, [p[0] - h * n[0], p[1] - h * n[1], p[2]]]),
            type_=A.kappa[kA],
            flow=A.flow,
            speed=np.array([0.0, speed, 0.0]),
            vel=np.array([[0, 0], speed * t, [0, 0]]),
            halfwidth=h,
            depth=max(A.depth[kA], Bp.depth[kB]),
        )
        sec = _Section(int(idx[0]), int(idx[1]), int(idx[2]))
        shared[(cin, "end")] = sec
        shared[(cout, "start")] = sec
        chain_offsets[node_id] = (h * n, t)
        joins[node_id] = {"kind": "chain", "watertight": True}

    # ---- 3. arcs ----------------------------------------------------------------------------------
    ends: dict[tuple[str, str], _Section] = {}
    for a in arcs.values():
        cid = a.controller
        P = paths[cid]
        m = P.shape[0]
        segk = a.vertex_segment()[vmap[cid]] if a.kind == "contact" else np.zeros(m, dtype=np.int64)
        part = B.part(cid, a.kind)
        if a.kind == "contact":
            h = 0.5 * a.vertex_width()[vmap[cid]]
            P = _smooth_centre(P, float(np.median(h)))
            t = _smooth_tangents(P, float(np.median(h)))
            sp = a.speed[segk]
            kap = a.kappa[segk]
            dep = a.depth[segk]
        else:
            horiz = P[-1, :2] - P[0, :2]
            top = shared.get((cid, "start"))
            if top is not None:
                off, tt = chain_offsets[a.origin]
                t = np.broadcast_to(tt, (m, 2)).copy()
                h_off = off
            else:
                tt = _unit(horiz) if np.linalg.norm(horiz) > 1e-9 else np.array([1.0, 0.0])
                t = np.broadcast_to(tt, (m, 2)).copy()
                h_off = 0.5 * float(a.width[0]) * np.array([-tt[1], tt[0]])
            v0 = float(a.speed[0])
            drop = np.maximum(P[0, 2] - P[:, 2], 0.0)
            sp = np.sqrt(v0**2 + 2 * GRAVITY * drop)
            kap = np.full(m, a.kappa[0])
            dep = np.full(m, a.depth[0])
            h = np.full(m, float(np.linalg.norm(h_off)))
        n = np.column_stack([-t[:, 1], t[:, 0]])
        if a.kind == "free_fall":
            n = np.broadcast_to(h_off / max(np.linalg.norm(h_off), 1e-12), (m, 2))
        Lxyz = np.column_stack([P[:, :2] + h[:, None] * n, P[:, 2]])
        Rxyz = np.column_stack([P[:, :2] - h[:, None] * n, P[:, 2]])
        first = 1 if (cid, "start") in shared else 0
        last = m - 1 if (cid, "end") in shared else m
        rng = slice(first, last)
        Li = B.add(Lxyz[rng], type_=kap[rng], flow=a.flow, speed=0.0 if a.kind == "contact" else sp[rng], vel=0.0, halfwidth=h[rng], depth=dep[rng])
        Ci = B.add(P[rng], type_=kap[rng], flow=a.flow, speed=sp[rng], vel=sp[rng, None] * t[rng], halfwidth=h[rng], depth=dep[rng])
        Ri = B.add(Rxyz[rng], type_=kap[rng], flow=a.flow, speed=0.0 if a.kind == "contact" else sp[rng], vel=0.0, halfwidth=h[rng], depth=dep[rng])
        Ls, Cs, Rs = list(Li), list(Ci), list(Ri)
        if first:
            s = shared[(cid, "start")]
            Ls.insert(0, s.L)
            Cs.insert(0, s.C)
            Rs.insert(0, s.R)
        if last < m:
            s = shared[(cid, "end")]
            Ls.append(s.L)
            Cs.append(s.C)
            Rs.append(s.R)
        Ls, Cs, Rs = np.array(Ls), np.array(Cs), np.array(Rs)
        if Ls.size >= 2:
            B.faces(_strip_faces(Ls, Cs, Rs), part)
        ends[(cid, "start")] = _Section(int(Ls[0]), int(Cs[0]), int(Rs[0]))
        ends[(cid, "end")] = _Section(int(Ls[-1]), int(Cs[-1]), int(Rs[-1]))

    V = B.positions()

    # ---- 4. branch polygons ---------------------------------------------------------------------
    for node_id in fan_nodes:
        node = W.nodes[node_id]
        inc = incident[node_id]
        ring = [ends[(cid, "end" if role == "in" else "start")] for cid, role in inc if arcs[cid].kind == "contact"]
        if len(ring) < 2:
            continue
        c = node.xyz
        ids = np.array([i for s in ring for i in (s.L, s.C, s.R)])
        # polygon: ribbon ends in counter-clockwise order of their direction from the node, each
        # end's three vertices in counter-clockwise order too; a fan when that is not simple
        phi = np.array([np.arctan2(V[s.C, 1] - c[1], V[s.C, 0] - c[0]) for s in ring])
        poly_ids = []
        for k in np.argsort(phi, kind="stable"):
            s = ring[k]
            tri = np.array([s.L, s.C, s.R])
            rel = np.angle(np.exp(1j * (np.arctan2(V[tri, 1] - c[1], V[tri, 0] - c[0]) - phi[k])))
            poly_ids.extend(tri[np.argsort(rel, kind="stable")])
        poly_ids = np.array(poly_ids)
        Fl = _triangulate_polygon(V[poly_ids, :2])
        ok = Fl is not None
        if ok:
            Ffan = poly_ids[Fl]
        else:
            ang = np.arctan2(V[ids, 1] - c[1], V[ids, 0] - c[0])
            order = ids[np.argsort(ang, kind="stable")]
            Ffan = None
        nring = ids.size
        main = max(inc, key=lambda x: arcs[x[0]].flow)[0]
        ma = arcs[main]
        part = B.part(node_id, "branch")
        if Ffan is not None:
            B.faces(Ffan, part)
        else:
            ci = B.add(c, type_=ma.kappa[-1], flow=node.inflow, speed=0.0, vel=0.0, halfwidth=float(B.attr("halfwidth", ids).mean()), depth=node.depth)
            B.faces(np.column_stack([np.full(nring, ci[0]), order, np.roll(order, -1)]), part)
        joins[node_id] = {"kind": "branch", "watertight": bool(ok)}

    # ---- 5. pools -------------------------------------------------------------------------------
    for pool_id, Q in contours.items():
        V = B.positions()
        node_id = f"pool:{pool_id}"
        level = corrected.levels[pool_id]
        depth = W.pool_depth.get(pool_id, 1.0)
        nq = Q.shape[0]
        boundary: list[tuple[float, np.ndarray, int | None]] = [(float(k), Q[k], None) for k in range(nq)]
        taken: list[tuple[float, float]] = []
        spliced = 0
        for cid, info in pool_cut.items():
            if info["pool"] != node_id:
                continue
            s = ends[(cid, info["end"])]
            tri = (s.L, s.C, s.R)
            proj = [_project_on_polygon(Q, V[i, :2]) for i in tri]
            pars = np.array([p[1] for p in proj])
            if pars.max() - pars.min() > nq / 2:  # straddles the contour's first sample
                pars = np.where(pars < nq / 2, pars + nq, pars)
            lo, hi = float(pars.min()), float(pars.max())
            if any(not (hi < a0 or lo > a1) and not (hi + nq < a0 or lo + nq > a1) for a0, a1 in taken):
                continue  # overlaps another splice: leave this ribbon unjoined
            taken.append((lo, hi))
            kept = []
            for par, pt, vid in boundary:
                pp = par if par >= lo - 1e-9 else par + nq
                if vid is None and lo - 1e-9 < pp < hi + 1e-9:
                    continue
                kept.append((par, pt, vid))
            boundary = kept
            for i, (pt, _), par in zip(tri, proj, pars):
                V[i, :2] = pt
                V[i, 2] = level
                boundary.append((float(np.mod(par, nq)), pt, int(i)))
            spliced += 1
        boundary.sort(key=lambda b: b[0])
        poly = np.array([b[1] for b in boundary])
        dup = np.array([np.linalg.norm(poly[k] - poly[k - 1]) < 1e-9 and boundary[k][2] is None for k in range(len(boundary))])
        boundary = [b for b, d in zip(boundary, dup) if not d]
        poly = np.array([b[1] for b in boundary])
        F = _triangulate_polygon(poly)
        watertight = True
        if F is None and spliced:
            watertight = False
            boundary = [(float(k), Q[k], None) for k in range(nq)]
            poly = Q
            F = _triangulate_polygon(poly)
        if F is None:
            joins[node_id] = {"kind": "pool", "watertight": False}
            continue
        new = [k for k, b in enumerate(boundary) if b[2] is None]
        idx = np.empty(len(boundary), dtype=np.int64)
        inflow = W.nodes[node_id].inflow if node_id in W.nodes else 0.0
        if new:
            idx[new] = B.add(np.column_stack([poly[new], np.full(len(new), level)]), type_=POOL_TYPE, flow=inflow, speed=0.0, vel=0.0, halfwidth=min_halfwidth, depth=depth)
        for k, b in enumerate(boundary):
            if b[2] is not None:
                idx[k] = b[2]
        B.faces(idx[F], B.part(pool_id, "pool"))
        joins[node_id] = {"kind": "pool", "watertight": watertight}
    B.positions()
    return B.finish(joins)
