"""The integration mesh M (thesis 4.2.2.4, Fig. 4.9): one water surface from all the parts.

Parts and how they are built:

* **contact ribbons**: each fine contact path extruded by ``epsilon / 2`` on both sides along its
  top-view normal, one cross-section (left bank, centre, right bank) per path vertex, flat
  across (the water surface is level across the stream). The centre line and the normals are
  the fine path low-passed over about one ribbon width: wiggles finer than the ribbon (the
  path's detail size is about one cell, the width several) would fold the inner bank over.
  At a free end the normal is the chord over one half width, blended into the low-passed
  ones over two half widths; where consecutive half cross-sections still cross (the inner
  bank of a bend tighter than the half width) they stop short of the crossing;
* **branch polygons**: where two or more arcs meet other than one-in one-out, each arc end is
  pulled back from the node by its own radius (ribbons are trimmed along their path, a free
  fall's end is moved along its top-view direction, its curve re-aimed at its other end), and
  the polygon is the ribbon-end vertices in counter-clockwise order, triangulated;
* **pools**: the closed contour at the pool's level, triangulated (constrained Delaunay, GEOS);
* **free falls**: swept along the fall curve, the cross-section turning from the direction of
  its top join to that of its foot join.

Joins are **watertight** (shared vertices, no cracks):

* one-in one-out nodes (contact -> contact, contact -> free fall, free fall -> contact) share one
  cross-section, at the node, with the mean width and direction of the two arcs;
* branch polygons (contacts and free falls alike, any angle) use the arc-end vertices
  themselves. The radii start at ``1.15 h / tan(gap / 2)`` (``gap`` the angle to the
  neighbouring arc, at least ``1.2 h_max``) and grow until the polygon is simple, the ends
  are angularly apart, no rim edge cuts into a ribbon's first strip and no ribbon hooks within
  three half widths of its end; a ribbon gives at most 80 % of its length (45 % when its other
  end is a branch too), a fall's end moves at most six half widths. When even that cannot
  separate two nearly parallel ribbons, their two facing bank vertices are merged into one
  (``joins[node]["merged_banks"]``): the join is watertight, but the two ribbons overlap
  behind it, as their arcs do. A vertical fall leaves
  through the widest gap between the other arcs, so its curve then leans by the radius;
* a contact entering or leaving a pool is cut where its path crosses the contour; its end
  cross-section is snapped onto the contour and spliced into it (the contour samples in between
  are dropped), so the ribbon's last edge is a piece of the pool's boundary;
* a free fall leaving a pool starts on the lip: its top moves to where its run leaves the
  contour (the nearest contour point when it does not cross), at the pool's level, and its
  top cross-section is spliced into the contour like a contact's;
* a free fall landing inside a pool is joined along its foot: the pool's polygon is cut along
  ``A - L - C - R - B`` (``L, C, R`` the foot's vertices, ``A, B`` contour vertices seen from
  ``L`` and ``R``) and each piece triangulated, so the foot's two edges are constrained edges
  of the pool, used by the pool on both sides and by the fall (three faces: the only
  non-manifold edges of M). A foot within 2 % of its width of the contour is spliced into the
  contour instead.

Still open (reported in ``joins[node]["note"]`` with ``"watertight": False``): a branch whose
polygon is not simple even after the trims and the merge (arcs shorter than the overlap of
their ends) gets a fan from the node; a fall foot inside a pool that no cut from existing
contour vertices reaches stays a T-junction; an arc end that overlaps another one on a pool
contour, or a pool contour that is not simple, is not spliced. Away from the joins, a ribbon
whose path hooks tighter than its half width can still overlap itself (the unfolding above only
separates consecutive cross-sections), and parts at different heights may overlap in top view
(a pool or ribbon under a fall).

Per-vertex attributes: ``type`` (index into TYPES, :data:`~smartshapes.waterfalls.classification.POOL_TYPE`
for pools), ``flow``, ``speed`` (Eq. 4.7 across ribbons: the segment speed on the centre line,
0 on the banks; ballistic ``sqrt(v0^2 + 2 g drop)`` on falls; 0 on pools, whose speed comes from
the 2D fluid of the speed map), ``velocity`` (top-view vector), ``foam``, ``rocks``, ``waves``,
``particles`` (Table 4.1; a cross-section shared by a fall and a contact takes the smaller
Particles value, so that the particles stay on the fall), ``halfwidth`` and ``depth`` (for the
riverbed profile) and ``section``, the relative depth of the triangular cross-section of
Fig. 4.7 (1 on the centre line, 0 on the banks; interpolated across a ribbon it is
``1 - |lateral position|``, so the riverbed under a point is ``depth * section``; 0 on pools,
whose bed profile the terrain adaptation draws from the distance to the shore).

``emitters`` (:class:`SplashEmitters`): one splash emitter per free fall at its end, with the
incoming velocity and a rate of flow times the Particles value of its type (4.2.4: "splashes at
the bottom of the falls are rendered using particles emitted from the free-fall ends").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from smartshapes.waterfalls.classification import APPEARANCE, POOL_TYPE
from smartshapes.waterfalls.network import ArcPath, WaterfallNetwork
from smartshapes.waterfalls.slope import CorrectedNetwork

__all__ = ["PART_KINDS", "IntegrationMesh", "SplashEmitters", "build_integration_mesh"]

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
        ``type, flow, speed, velocity, foam, rocks, waves, particles, halfwidth, depth``.
    face_part : (F,) int
        Index into ``parts``.
    parts : list of (name, kind)
        ``kind`` in :data:`PART_KINDS`; name = controller id, node id or pool id.
    joins : dict
        Per join node: ``{"kind": "chain"|"branch"|"pool", "watertight": bool}``, plus
        ``"note"`` (what stays open) when not watertight and ``"merged_banks"`` when the bank
        vertices of nearly parallel ribbon ends were merged.
    emitters : SplashEmitters
        One splash emitter per free fall, at its end (4.2.4).
    """

    vertices: np.ndarray
    faces: np.ndarray
    attributes: dict[str, np.ndarray]
    face_part: np.ndarray
    parts: list[tuple[str, str]]
    joins: dict[str, dict] = field(default_factory=dict)
    emitters: "SplashEmitters" = field(default_factory=lambda: SplashEmitters())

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
        self.A: dict[str, list] = {k: [] for k in ("type", "flow", "speed", "vx", "vy", "halfwidth", "depth", "section")}
        self.F: list[np.ndarray] = []
        self.FP: list[np.ndarray] = []
        self.parts: list[tuple[str, str]] = []
        self.alias: dict[int, int] = {}  # vertex merged into another one
        self.particles: dict[int, float] = {}  # vertex -> Particles value other than its type's
        self.n = 0

    def add(self, xyz: np.ndarray, *, type_, flow, speed, vel, halfwidth, depth, section=0.0) -> np.ndarray:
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
        self.A["section"].append(b(section))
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

    def finish(self, joins: dict, emitters: "SplashEmitters") -> IntegrationMesh:
        V = np.vstack(self.V) if self.V else np.zeros((0, 3))
        F = np.vstack(self.F) if self.F else np.zeros((0, 3), dtype=np.int64)
        if self.alias:
            remap = np.arange(V.shape[0])
            remap[list(self.alias)] = list(self.alias.values())
            F = remap[F]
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
            "particles": app[:, 3].copy(),
            "halfwidth": cat["halfwidth"],
            "depth": cat["depth"],
            "section": cat["section"],
        }
        if self.particles:
            attrs["particles"][list(self.particles)] = list(self.particles.values())
        return IntegrationMesh(V, F, attrs, FP, self.parts, joins, emitters)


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


def _path_crossing(P: np.ndarray, Q: np.ndarray, *, last: bool = False) -> tuple[int, float] | None:
    """Where the top-view path P (m, >=2) first (or ``last``) crosses the closed polygon Q.

    Returns (segment k, t along P[k] -> P[k + 1]): the first crossing of the first segment
    that crosses, or the last crossing of the last one; None when the path never crosses.
    """
    a, b = P[:-1, None, :2], P[1:, None, :2]
    c, d = Q[None], np.roll(Q, -1, axis=0)[None]
    r, s = b - a, d - c
    den = r[..., 0] * s[..., 1] - r[..., 1] * s[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((c[..., 0] - a[..., 0]) * s[..., 1] - (c[..., 1] - a[..., 1]) * s[..., 0]) / den
        u = ((c[..., 0] - a[..., 0]) * r[..., 1] - (c[..., 1] - a[..., 1]) * r[..., 0]) / den
    ok = (np.abs(den) > 1e-15) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    rows = np.flatnonzero(ok.any(axis=1))
    if rows.size == 0:
        return None
    k = int(rows[-1] if last else rows[0])
    tk = t[k][ok[k]]
    return k, float(tk.max() if last else tk.min())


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


@dataclass
class SplashEmitters:
    """Splash particle emitters at the free-fall ends (thesis 4.2.4, "Rendering").

    "Splashes at the bottom of the falls are rendered using particles emitted from the
    free-fall ends": one emitter per free fall, where its centre line ends in the mesh.

    Attributes
    ----------
    controller : list of str
        The free fall of each emitter.
    position : (n, 3) float
        The fall's end (metres).
    velocity : (n, 3) float
        Incoming velocity there (m/s): the ballistic speed ``sqrt(v0^2 + 2 g drop)`` along the
        fall's last segment.
    rate : (n,) float
        ``flow * particles``: the fall's flow (m^3/s) times the Particles value of its type
        (Table 4.1), in particle units per second.
    type : (n,) int
        Index into :data:`~smartshapes.waterfalls.classification.TYPES`.
    flow : (n,) float
        m^3/s.
    """

    controller: list[str] = field(default_factory=list)
    position: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    velocity: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    rate: np.ndarray = field(default_factory=lambda: np.zeros(0))
    type: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    flow: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __len__(self) -> int:
        return len(self.controller)

    def to_json(self) -> list[dict]:
        """One dict per emitter (``controller, type, position, velocity, rate, flow``), JSON-ready."""
        from smartshapes.waterfalls.classification import TYPES

        return [
            {
                "controller": c,
                "type": TYPES[int(t)],
                "position": [float(v) for v in p],
                "velocity": [float(v) for v in d],
                "rate": float(r),
                "flow": float(f),
            }
            for c, t, p, d, r, f in zip(self.controller, self.type, self.position, self.velocity, self.rate, self.flow)
        ]


def _perp(t: np.ndarray) -> np.ndarray:
    return np.array([-t[1], t[0]])


def _end_tangent(P: np.ndarray, role: str, h: float) -> np.ndarray:
    """Top-view unit flow direction at one end of a path: the chord over about ``h`` metres of it.

    ``role`` ``"out"``: the path's start (the arc leaves the node), ``"in"``: its end.
    """
    Q = P if role == "out" else P[::-1]
    S = _cum(Q[:, :2])
    k = int(np.clip(np.searchsorted(S, max(h, 1e-9)), 1, Q.shape[0] - 1))
    d = _unit(Q[k, :2] - Q[0, :2])
    if np.linalg.norm(d) < 0.5:
        d = _unit(Q[-1, :2] - Q[0, :2])
    if np.linalg.norm(d) < 0.5:
        d = np.array([1.0, 0.0])
    return d if role == "out" else -d


def _hooked(P: np.ndarray, role: str, h: float, *, max_turn_deg: float = 45.0) -> bool:
    """The path turns by more than ``max_turn_deg`` within three half widths of one end (its
    banks would fold over each other there: better inside the branch polygon)."""
    Q = P if role == "out" else P[::-1]
    S = _cum(Q[:, :2])
    if S[-1] < 3.0 * h:
        return False
    i1, i3 = (int(np.clip(np.searchsorted(S, f * h), 1, Q.shape[0] - 1)) for f in (1.0, 3.0))
    if i3 <= i1:
        return False
    d1 = _unit(Q[i1, :2] - Q[0, :2])
    d2 = _unit(Q[i3, :2] - Q[i1, :2])
    return float(d1 @ d2) < np.cos(np.radians(max_turn_deg))


def _ring_order(c: np.ndarray, secs: list[np.ndarray]) -> tuple[list[tuple[int, int]], np.ndarray, np.ndarray, np.ndarray]:
    """Branch-polygon ring of ribbon-end sections (each (3, >=2): L, C, R) around the node ``c``.

    Ends in counter-clockwise order of their centre's direction, each end's three vertices in
    counter-clockwise order too. Returns ``(keys, phi, lo, hi)``: the ring as (end, slot) pairs,
    each end's direction and the angular extent of its vertices around that direction.
    """
    phi = np.array([np.arctan2(s[1, 1] - c[1], s[1, 0] - c[0]) for s in secs])
    keys: list[tuple[int, int]] = []
    lo = np.zeros(len(secs))
    hi = np.zeros(len(secs))
    for e in np.argsort(phi, kind="stable"):
        s = secs[e]
        rel = np.angle(np.exp(1j * (np.arctan2(s[:, 1] - c[1], s[:, 0] - c[0]) - phi[e])))
        keys.extend((int(e), int(j)) for j in np.argsort(rel, kind="stable"))
        lo[e], hi[e] = rel.min(), rel.max()
    return keys, phi, lo, hi


def _ring_overlaps(keys: list[tuple[int, int]], phi: np.ndarray, lo: np.ndarray, hi: np.ndarray, *, margin: float = 0.02) -> list[tuple[int, int]]:
    """Pairs (i, j) of ring-consecutive ends whose angular extents overlap (or come within ``margin`` radians)."""
    order = [k[0] for k in keys[::3]]
    n = len(order)
    out = []
    for a in range(n):
        i, j = order[a], order[(a + 1) % n]
        if i == j:
            continue
        gap = float(np.mod(phi[j] - phi[i], 2 * np.pi))
        if n == 2 and a == 1 and gap == 0.0:
            gap = 2 * np.pi
        if hi[i] - lo[j] > gap - margin:
            out.append((i, j))
    return out


def _ring_shadowed(c: np.ndarray, keys: list[tuple[int, int]], secs: list[np.ndarray], ribbon: list[bool]) -> set[int]:
    """Ribbon ends that a ring edge would cut into: the neighbour's facing vertex lies beyond the
    end's cross-section line (on the ribbon's side), so the polygon would cover its first strip."""
    out = set()
    n = len(keys)
    for k in range(n):
        (ei, si), (ej, sj) = keys[k], keys[(k + 1) % n]
        if ei == ej:
            continue
        for e, other in ((ei, secs[ej][sj]), (ej, secs[ei][si])):
            if not ribbon[e]:
                continue
            C = secs[e][1]
            lc = secs[e][0, :2] - C[:2]
            u = np.array([lc[1], -lc[0]])  # along the arc at its end, away from the node
            if float(u @ (C[:2] - c[:2])) < 0:
                u = -u
            if float((other[:2] - C[:2]) @ u) > -1e-9 * max(1.0, float(np.abs(C[:2]).max())):
                out.add(e)
    return out


def _inside_polygon(Q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Bool (k,) of points p (k, 2) strictly inside the closed polygon Q (m, 2) (GEOS, as the pools' triangulation)."""
    import shapely

    if len(p) == 0:
        return np.zeros(0, dtype=bool)
    return np.asarray(shapely.contains_xy(shapely.Polygon(Q), p[:, 0], p[:, 1]), dtype=bool)


def _split_piece(pts: np.ndarray, pieces: list[list[int]], sec: tuple[int, int, int]) -> bool:
    """Insert a section (iL, iC, iR) lying inside a polygon partition as constrained edges.

    The piece (a list of indices into ``pts``, a simple polygon) that holds the section is cut
    along ``A - L - C - R - B``, with ``A`` and ``B`` existing vertices of the piece seen from
    ``L`` and ``R`` on the far side of the section (no new boundary vertex, so no T-junction
    with what is spliced into the boundary). Edits ``pieces`` in place; False when no such cut
    exists (the piece is left as it was).
    """
    import shapely

    iL, iC, iR = sec
    line = shapely.LineString(pts[[iL, iC, iR]])
    for pi, piece in enumerate(pieces):
        poly = shapely.Polygon(pts[piece])
        if not poly.is_valid or not poly.contains_properly(line):
            continue
        cand = np.asarray(piece)

        def anchor(ia: int, ib: int, exclude: int | None) -> int | None:
            p = pts[ia]
            dd = pts[cand] - p
            ok = (dd @ (p - pts[ib])) > 0
            dist = np.linalg.norm(dd, axis=1)
            for k in cand[ok][np.argsort(dist[ok], kind="stable")][:32]:
                if k == exclude:
                    continue
                q = pts[k]
                seg = shapely.LineString([p + 1e-7 * (q - p), q - 1e-7 * (q - p)])
                if poly.contains_properly(seg) and not seg.intersects(line):
                    return int(k)
            return None

        A = anchor(iL, iC, None)
        B = anchor(iR, iC, A) if A is not None else None
        if A is None or B is None:
            return False
        if shapely.LineString(pts[[iL, A]]).intersects(shapely.LineString(pts[[iR, B]])):
            return False
        n = len(piece)
        ia, ib = piece.index(A), piece.index(B)
        p1 = [piece[(ia + k) % n] for k in range((ib - ia) % n + 1)] + [iR, iC, iL]
        p2 = [piece[(ib + k) % n] for k in range((ia - ib) % n + 1)] + [iL, iC, iR]
        if _triangulate_polygon(pts[p1]) is None or _triangulate_polygon(pts[p2]) is None:
            return False
        pieces[pi : pi + 1] = [p1, p2]
        return True
    return False


def _unfold_side(C: np.ndarray, N: np.ndarray, H: np.ndarray, fixed: np.ndarray) -> np.ndarray:
    """Extent factors (m,) in (0, 1] of one bank: where consecutive half cross-sections
    ``C_k -> C_k + H_k N_k`` cross (the inner bank of a bend tighter than the half width), both
    stop short of the crossing (``fixed`` sections keep their length and the other one gives way).
    """
    e = np.ones(C.shape[0])
    for _ in range(6):
        He = H * e
        Bv, D = He[:-1, None] * N[:-1], He[1:, None] * N[1:]
        rhs = C[1:] - C[:-1]
        det = D[:, 0] * Bv[:, 1] - Bv[:, 0] * D[:, 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            a = (D[:, 0] * rhs[:, 1] - rhs[:, 0] * D[:, 1]) / det
            b = (Bv[:, 0] * rhs[:, 1] - Bv[:, 1] * rhs[:, 0]) / det
        hit = (np.abs(det) > 1e-12 * np.maximum(He[:-1] * He[1:], 1e-300)) & (a > 0) & (a < 1) & (b > 0) & (b < 1)
        if not hit.any():
            break
        k = np.flatnonzero(hit)
        fa, fb = fixed[k], fixed[k + 1]
        sa = np.where(fa, 1.0, 0.9 * a[k])
        sb = np.where(fb, 1.0, 0.9 * b[k])
        np.minimum.at(e, k, e[k] * sa)
        np.minimum.at(e, k + 1, e[k + 1] * sb)
    return e


def _shear_fall(P: np.ndarray, d_top: np.ndarray | None, d_bot: np.ndarray | None) -> np.ndarray:
    """Fall curve with its top moved by ``d_top`` and its foot by ``d_bot`` (3-vectors), the
    samples in between by the linear blend (a fall curve from the new top to the new foot)."""
    s = np.linspace(0.0, 1.0, P.shape[0])[:, None]
    out = P.copy()
    if d_top is not None:
        out += (1.0 - s) * d_top[None]
    if d_bot is not None:
        out += s * d_bot[None]
    return out


_END = {"in": "end", "out": "start"}  # an arc's role at a node -> which of its ends sits there


class _IntegrationAssembly:
    """The assembly of M (thesis 4.2.2.4, Fig. 4.9) as six stages sharing their state as attributes.

    :func:`build_integration_mesh` runs the stages in order (see the module docstring for the
    parts and the joins they make):

    1. :meth:`cut_at_pools`: centre paths after the pool cuts (a contact is cut where it crosses
       its pool's contour, a free fall leaving a pool starts on the lip);
    1b. :meth:`plan_branches`: per-end trim radii that separate the ribbon ends of each branch
       polygon, and the predicted ring vertices;
    2. :meth:`share_chain_sections`: one shared cross-section at each one-in one-out node;
    3. :meth:`build_arcs`: contact ribbons and free falls;
    4. :meth:`build_branches`: branch polygons;
    5. :meth:`build_pools`: pools, with the arc ends spliced into their contours and the fall
       feet as constrained edges;
    6. :meth:`emit_splashes`: splash emitters at the fall ends (4.2.4).

    Keys ``(controller, "start"/"end")`` name one end of an arc; positions are metres, ``(k, 3)``
    arrays ``x, y, z`` (top-view quantities ``(k, 2)``).
    """

    def __init__(self, corrected: CorrectedNetwork, W: WaterfallNetwork, *, min_halfwidth: float = 0.0) -> None:
        self.corrected = corrected
        self.W = W
        self.min_halfwidth = min_halfwidth  # half width of the pool-bed profiles (metres)
        self.net = corrected.network
        self.xyz = corrected.xyz
        self.B = _Builder()
        self.joins: dict[str, dict] = {}
        self.arcs = W.arcs
        self.incident: dict[str, list[tuple[str, str]]] = {}  # node -> [(controller, "in"/"out")]
        for a in self.arcs.values():
            self.incident.setdefault(a.end, []).append((a.controller, "in"))
            self.incident.setdefault(a.origin, []).append((a.controller, "out"))
        # stage 1
        self.paths: dict[str, np.ndarray] = {}  # controller -> (m, 3) centre path
        self.vmap: dict[str, np.ndarray] = {}  # controller -> (m,) index of each path vertex in the arc's own samples
        self.contours: dict[str, np.ndarray] = {}  # pool id -> (nq, 2) contour, counter-clockwise
        self.pool_cut: dict[tuple[str, str], str] = {}  # (controller, "start"/"end") -> pool node spliced into its contour
        self.unjoined: dict[str, list[str]] = {}  # node -> what stays open there
        self.fall_shift: dict[tuple[str, str], np.ndarray] = {}  # (fall, "start"/"end") -> 3D move of that end
        self.fall_dir: dict[str, np.ndarray] = {}  # fall -> top-view direction when its own run is ~0
        # stage 1b
        self.fan_nodes: list[str] = []
        self.fan_set: set[str] = set()
        self.base_len: dict[str, float] = {}  # controller -> path length before the trims (metres)
        self.fan_pred: dict[tuple[str, str], np.ndarray] = {}  # (controller, "start"/"end") -> (3, 3) L, C, R
        self.fan_plan: dict[str, dict] = {}
        # stage 2
        self.shared: dict[tuple[str, str], _Section] = {}  # (controller, "start"/"end") -> section
        self.chain_offsets: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # chain node -> (h n, t), (2,) each
        self.shared_xyz: dict[str, np.ndarray] = {}  # chain node -> (3, 2) L, C, R
        # stage 3
        self.ends: dict[tuple[str, str], _Section] = {}
        # stage 6
        self.emitters = SplashEmitters()

    def run(self) -> IntegrationMesh:
        """All stages in order, then M."""
        self.cut_at_pools()
        self.plan_branches()
        self.share_chain_sections()
        self.build_arcs()
        self.build_branches()
        self.build_pools()
        self.emit_splashes()
        return self.B.finish(self.joins, self.emitters)

    def _is_chain(self, node_id: str) -> bool:
        """A one-in one-out node other than a pool (its two arcs share one cross-section)."""
        inc = self.incident[node_id]
        return self.W.nodes[node_id].type != "pool" and len(inc) == 2 and inc[0][1] != inc[1][1]

    # ---- 1. centre paths after pool cuts --------------------------------------------------------
    def cut_at_pools(self) -> None:
        """Stage 1: the centre paths, the pool contours (counter-clockwise) and the cuts at the pools."""
        arcs = self.arcs
        self.paths = {a.controller: a.xyz.copy() for a in arcs.values()}
        self.vmap = {a.controller: np.arange(a.xyz.shape[0]) for a in arcs.values()}
        contours = {c.id: self.net.pool_contour(c.id, self.xyz) for c in self.net.controllers.values() if c.type == "pool"}
        for cid, Q in contours.items():
            area = 0.5 * np.sum(Q[:, 0] * np.roll(Q[:, 1], -1) - np.roll(Q[:, 0], -1) * Q[:, 1])
            if area < 0:
                contours[cid] = Q[::-1].copy()
        self.contours = contours
        for node_id, inc in self.incident.items():
            node = self.W.nodes[node_id]
            if node.type != "pool":
                continue
            Q = contours[node_id[5:]]
            level = float(self.corrected.levels[node_id[5:]])
            for cid, role in inc:
                if arcs[cid].kind == "free_fall":
                    if role == "out":
                        self._fall_over_lip(node_id, cid, Q, level)
                    continue  # a fall landing in a pool is joined in step 5 (constrained edges or splice)
                self._cut_contact(node_id, cid, role, Q)

    def _fall_over_lip(self, node_id: str, cid: str, Q: np.ndarray, level: float) -> None:
        """Over the lip: the fall's top moves to where its run leaves the contour ``Q`` (at ``level``)."""
        P = self.paths[cid]
        h = _seg_cross(P[-1, :2], P[0, :2], Q)
        q = P[-1, :2] + h[0] * (P[0, :2] - P[-1, :2]) if h is not None else _project_on_polygon(Q, P[0, :2])[0]
        self.fall_shift[(cid, "start")] = np.array([q[0] - P[0, 0], q[1] - P[0, 1], level - P[0, 2]])
        run = P[-1, :2] - q
        if np.linalg.norm(run) < 1e-6 * max(1.0, abs(P[0, 2] - P[-1, 2])):
            self.fall_dir[cid] = _unit(q - Q.mean(axis=0))
        self.pool_cut[(cid, "start")] = node_id

    def _cut_contact(self, node_id: str, cid: str, role: str, Q: np.ndarray) -> None:
        """A contact entering (``role`` ``"in"``) or leaving a pool: its path cut where it crosses ``Q``."""
        a = self.arcs[cid]
        P = self.paths[cid]
        if role == "in":
            hit = _path_crossing(P, Q)
            if hit is None:
                self.unjoined.setdefault(node_id, []).append(f"{cid} never crosses the contour")
                return
            k, t = hit
            q = P[k] + t * (P[k + 1] - P[k])
            if k == 0 and t < 1e-9:
                self.unjoined.setdefault(node_id, []).append(f"{cid} starts on the contour")
                return
            self.paths[cid] = np.vstack([P[: k + 1], q])
            self.vmap[cid] = np.concatenate([self.vmap[cid][: k + 1], [min(k, a.segments - 1)]])
            self.pool_cut[(cid, "end")] = node_id
        else:
            hit = _path_crossing(P, Q, last=True)
            if hit is None:
                self.unjoined.setdefault(node_id, []).append(f"{cid} never crosses the contour")
                return
            k, t = hit
            q = P[k] + t * (P[k + 1] - P[k])
            self.paths[cid] = np.vstack([q, P[k + 1 :]])
            self.vmap[cid] = np.concatenate([[k], self.vmap[cid][k + 1 :]])
            self.pool_cut[(cid, "start")] = node_id

    # ---- 1b. branch polygons: per-end trim radii that separate the ribbon ends ------------------
    def plan_branches(self) -> None:
        """Stage 1b: the trim radii and predicted ring vertices of every branch polygon, then the falls sheared."""
        incident, W = self.incident, self.W
        self.fan_nodes = [n for n, inc in incident.items() if W.nodes[n].type != "pool" and len(inc) >= 2 and not self._is_chain(n)]
        self.fan_set = set(self.fan_nodes)
        self.base_len = {cid: float(_cum(P)[-1]) for cid, P in self.paths.items()}
        for node_id in self.fan_nodes:
            self._plan_branch(node_id)
        for a in self.arcs.values():  # falls: move the ends that sit on a pool lip or on a branch polygon's rim
            if a.kind == "free_fall" and ((a.controller, "start") in self.fall_shift or (a.controller, "end") in self.fall_shift):
                self.paths[a.controller] = _shear_fall(
                    self.paths[a.controller], self.fall_shift.get((a.controller, "start")), self.fall_shift.get((a.controller, "end"))
                )

    def _branch_ends(self, node_id: str) -> list[dict]:
        """One dict per arc end at a branch node: ``cid, role, kind``, half width ``h`` (metres), top-view
        direction ``d`` away from the node (2,) and the longest trim ``cap`` (metres)."""
        info = []
        for cid, role in self.incident[node_id]:
            a = self.arcs[cid]
            other = a.origin if role == "in" else a.end
            P = self.paths[cid]
            if a.kind == "contact":
                h = 0.5 * float(a.vertex_width()[self.vmap[cid][-1 if role == "in" else 0]])
                d = _end_tangent(P, role, 2.0 * h) * (-1.0 if role == "in" else 1.0)  # away from the node
                frac = 0.45 if other in self.fan_set else 0.8
                cap = frac * self.base_len[cid]
            else:
                h = 0.5 * float(a.width[0])
                run = P[-1, :2] - P[0, :2]
                vertical = np.linalg.norm(run) < 1e-6 * max(1.0, abs(P[0, 2] - P[-1, 2]))
                d = None if vertical else _unit(run if role == "out" else -run)
                cap = np.inf
            info.append({"cid": cid, "role": role, "kind": a.kind, "h": h, "d": d, "cap": cap})
        hmax = max(e["h"] for e in info)
        known = [e["d"] for e in info if e["d"] is not None]
        for e in info:  # a vertical fall leaves through the widest gap between the other arcs
            if e["d"] is None:
                ang = np.sort(np.mod([np.arctan2(d[1], d[0]) for d in known], 2 * np.pi)) if known else np.zeros(1)
                gaps = np.diff(np.concatenate([ang, ang[:1] + 2 * np.pi]))
                k = int(np.argmax(gaps))
                b = ang[k] + 0.5 * gaps[k]
                e["d"] = np.array([np.cos(b), np.sin(b)])
            if e["kind"] == "free_fall":
                e["cap"] = 6.0 * hmax
        return info

    @staticmethod
    def _initial_radii(info: list[dict]) -> dict[int, float]:
        """Start radii ``1.15 h / tan(gap / 2)`` (at least ``1.2 h_max``, at most the cap) of each end (metres)."""
        hmax = max(e["h"] for e in info)
        ang = np.array([np.arctan2(e["d"][1], e["d"][0]) for e in info])
        order = np.argsort(ang, kind="stable")
        n = len(info)
        r = {}
        for a_ in range(n):
            i = order[a_]
            need = 1.2 * hmax
            for j in (order[(a_ - 1) % n], order[(a_ + 1) % n]):
                if j == i:
                    continue
                gap = abs(float(np.angle(np.exp(1j * (ang[j] - ang[i])))))
                hh = max(info[i]["h"], info[j]["h"])
                need = max(need, 1.15 * hh / np.tan(max(min(gap, 3.0), 1e-3) / 2))  # atan(h / r) < gap / 2
            r[i] = float(min(need, info[i]["cap"]))
        return r

    def _predict(self, c: np.ndarray, e: dict, rr: float) -> tuple[np.ndarray, tuple | None]:
        """The (3, 3) L, C, R ring vertices of end ``e`` pulled back by ``rr`` metres from the node ``c``,
        and for a contact ``(trimmed path, its vmap, hooked)``."""
        cid, role = e["cid"], e["role"]
        P = self.paths[cid]
        if e["kind"] == "contact":
            Pc, keep = _cut_to_end(P, rr) if role == "in" else _cut_from_start(P, rr)
            vm = self.vmap[cid][keep]
            h = 0.5 * float(self.arcs[cid].vertex_width()[vm[-1 if role == "in" else 0]])
            C = Pc[-1] if role == "in" else Pc[0]
            nn = _perp(_end_tangent(Pc, role, h))
            extra: tuple | None = (Pc, vm, _hooked(Pc, role, h))
        else:
            C = np.array([c[0] + rr * e["d"][0], c[1] + rr * e["d"][1], P[0, 2] if role == "out" else P[-1, 2]])
            h = e["h"]
            nn = _perp(e["d"])
            extra = None
        sec = np.array([[C[0] + h * nn[0], C[1] + h * nn[1], C[2]], C, [C[0] - h * nn[0], C[1] - h * nn[1], C[2]]])
        return sec, extra

    def _plan_branch(self, node_id: str) -> None:
        """Grow the trims of one branch node until its polygon is valid (else merge facing banks), and record the plan."""
        c = self.W.nodes[node_id].xyz
        info = self._branch_ends(node_id)
        r = self._initial_radii(info)
        n = len(info)
        merges: list[tuple[tuple[int, int], tuple[int, int]]] = []
        valid = False
        for _ in range(24):
            pred = [self._predict(c, info[i], r[i]) for i in range(n)]
            secs = [p[0] for p in pred]
            keys, phi, lo, hi = _ring_order(c, secs)
            over = _ring_overlaps(keys, phi, lo, hi)
            poly = np.array([secs[e][s, :2] for e, s in keys])
            short = _ring_shadowed(c, keys, secs, [e["kind"] == "contact" for e in info])
            short |= {i for i, (_, extra) in enumerate(pred) if extra is not None and extra[2] and r[i] < info[i]["cap"]}
            if not over and not short and _triangulate_polygon(poly) is not None:
                valid = True
                break
            grow = {i for pair in over for i in pair} | short or set(range(n))
            grown = False
            for i in grow:
                nr = min(r[i] * 1.25, info[i]["cap"])
                if nr > r[i] * (1 + 1e-9):
                    r[i], grown = nr, True
            if not grown:
                break
        if not valid and not over and _triangulate_polygon(poly) is not None:
            valid = True  # a rim edge or a hook that the longest trims leave: still a simple polygon
        if not valid:
            merges, valid = self._merge_banks(secs, keys, over)
        for i, e in enumerate(info):
            cid, role = e["cid"], e["role"]
            self.fan_pred[(cid, _END[role])] = secs[i]
            if e["kind"] == "contact":
                extra = pred[i][1]
                assert extra is not None  # by construction: _predict returns the trimmed path of every contact end
                self.paths[cid], self.vmap[cid] = extra[:2]
            else:
                q = secs[i][1]
                end = 0 if role == "out" else -1
                self.fall_shift[(cid, _END[role])] = q - self.paths[cid][end]
                if (cid not in self.fall_dir) and np.linalg.norm(self.paths[cid][-1, :2] - self.paths[cid][0, :2]) < 1e-6 * max(
                    1.0, abs(self.paths[cid][0, 2] - self.paths[cid][-1, 2])
                ):
                    self.fall_dir[cid] = e["d"] if role == "out" else -e["d"]
        self.fan_plan[node_id] = {"ends": [(e["cid"], e["role"]) for e in info], "merges": merges, "valid": valid}

    @staticmethod
    def _merge_banks(
        secs: list[np.ndarray], keys: list[tuple[int, int]], over: list[tuple[int, int]]
    ) -> tuple[list[tuple[tuple[int, int], tuple[int, int]]], bool]:
        """The trims cannot separate some nearly parallel ends (arcs too short): merge the two facing
        bank vertices of each overlapping pair into their midpoint (``secs`` edited when it works).

        Returns ``(merges, valid)``: the merged ``(kept, dropped)`` ring keys, empty when the merged
        ring is still not a simple polygon.
        """
        merges = []
        pos = {(e, s): secs[e][s].copy() for e, s in keys}
        ring = list(keys)
        for i, j in over:
            ki = [k for k in ring if k[0] == i][-1]
            kj = [k for k in ring if k[0] == j][0]
            m = 0.5 * (pos[ki] + pos[kj])
            pos[ki] = m
            ring.remove(kj)
            merges.append((ki, kj))
        poly = np.array([pos[k][:2] for k in ring])
        if len(ring) >= 3 and _triangulate_polygon(poly) is not None:
            for ki, kj in merges:
                secs[ki[0]][ki[1]] = pos[ki]
                secs[kj[0]][kj[1]] = pos[ki]
            return merges, True
        return [], False

    # ---- 2. shared cross-sections at one-in one-out nodes --------------------------------------
    def share_chain_sections(self) -> None:
        """Stage 2: one cross-section at each one-in one-out node, shared by its two arcs."""
        for node_id, inc in self.incident.items():
            if self._is_chain(node_id):
                self._share_chain_section(node_id, inc)

    def _share_chain_section(self, node_id: str, inc: list[tuple[str, str]]) -> None:
        """The shared section at a chain node: the mean direction and width of the two arcs."""
        B, arcs, paths, vmap = self.B, self.arcs, self.paths, self.vmap
        node = self.W.nodes[node_id]
        (ca, ra), (cb, rb) = inc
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
            section=np.array([0.0, 1.0, 0.0]),
        )
        sec = _Section(int(idx[0]), int(idx[1]), int(idx[2]))
        # a section shared by a fall and a contact takes the smaller Particles value: the splash
        # particles stay on the fall (its foot is the emitter), not on the contact below it
        pmin = min(float(APPEARANCE[int(A.kappa[kA]), 3]), float(APPEARANCE[int(Bp.kappa[kB]), 3]))
        if pmin != float(APPEARANCE[int(A.kappa[kA]), 3]):
            B.particles.update({int(i): pmin for i in idx})
        self.shared_xyz[node_id] = np.array([[p[0] + h * n[0], p[1] + h * n[1]], p[:2], [p[0] - h * n[0], p[1] - h * n[1]]])
        self.shared[(cin, "end")] = sec
        self.shared[(cout, "start")] = sec
        self.chain_offsets[node_id] = (h * n, t)
        self.joins[node_id] = {"kind": "chain", "watertight": True}

    # ---- 3. arcs ----------------------------------------------------------------------------------
    def build_arcs(self) -> None:
        """Stage 3: every arc's strip of cross-sections (contact ribbons, free falls)."""
        for a in self.arcs.values():
            self._build_arc(a)

    def _contact_frame(self, a: ArcPath, P: np.ndarray) -> tuple[np.ndarray, ...]:
        """A ribbon's low-passed centre line and frame: ``(P, t, n, h, speed, kappa, depth)``,
        ``P`` (m, 3), ``t, n`` (m, 2) unit tangents and normals, the rest (m,)."""
        cid = a.controller
        segk = a.vertex_segment()[self.vmap[cid]]
        h = 0.5 * a.vertex_width()[self.vmap[cid]]
        Ps = _smooth_centre(P, float(np.median(h)))
        t = _smooth_tangents(Ps, float(np.median(h)))
        for role, end in (("out", 0), ("in", -1)):
            if (cid, _END[role]) in self.shared:
                continue
            # the end's own direction (the chord over one half width, what the branch rings
            # were planned with), blended into the smoothed tangents over two half widths so
            # that the banks do not fold where the two differ
            te = _end_tangent(P, role, float(h[end]))
            S = _cum(Ps[:, :2]) if end == 0 else (_cum(Ps[::-1, :2])[::-1])
            w = np.clip(1.0 - S / max(2.0 * float(h[end]), 1e-9), 0.0, 1.0)[:, None]
            sel = w[:, 0] > 0
            t[sel] = _unit(w[sel] * te[None] + (1.0 - w[sel]) * t[sel])
            t[end] = te
        sp = a.speed[segk]
        kap = a.kappa[segk]
        dep = a.depth[segk]
        n = np.column_stack([-t[:, 1], t[:, 0]])
        return Ps, t, n, h, sp, kap, dep

    def _fall_frame(self, a: ArcPath, P: np.ndarray) -> tuple[np.ndarray, ...]:
        """A free fall's frame: ``(t, n, h, speed, kappa, depth)``, the cross-section turning from the
        direction of its top join to that of its foot join; ballistic speed ``sqrt(v0^2 + 2 g drop)``."""
        cid = a.controller
        m = P.shape[0]
        horiz = P[-1, :2] - P[0, :2]
        if np.linalg.norm(horiz) > 1e-6 * max(1.0, abs(P[0, 2] - P[-1, 2])):
            tt = _unit(horiz)
        else:
            tt = self.fall_dir.get(cid, np.array([1.0, 0.0]))
        n_own = _perp(tt)
        w0 = 0.5 * float(a.width[0])
        top, bot = (cid, "start") in self.shared, (cid, "end") in self.shared
        co = self.chain_offsets
        n_top, h_top = (co[a.origin][0] / max(np.linalg.norm(co[a.origin][0]), 1e-12), float(np.linalg.norm(co[a.origin][0]))) if top else (n_own, w0)
        n_bot, h_bot = (co[a.end][0] / max(np.linalg.norm(co[a.end][0]), 1e-12), float(np.linalg.norm(co[a.end][0]))) if bot else (n_own, w0)
        if float(n_top @ n_bot) < 0:
            if bot and not top:
                n_top = -n_top
            else:
                n_bot = -n_bot
        s = np.linspace(0.0, 1.0, m)[:, None]
        n = (1.0 - s) * n_top[None] + s * n_bot[None]
        n = np.where(np.linalg.norm(n, axis=1, keepdims=True) > 1e-9, _unit(n), n_top[None])
        t = np.broadcast_to(tt, (m, 2)).copy()
        v0 = float(a.speed[0])
        drop = np.maximum(P[0, 2] - P[:, 2], 0.0)
        sp = np.sqrt(v0**2 + 2 * GRAVITY * drop)
        kap = np.full(m, a.kappa[0])
        dep = np.full(m, a.depth[0])
        h = (1.0 - s[:, 0]) * h_top + s[:, 0] * h_bot
        return t, n, h, sp, kap, dep

    def _unfold_banks(self, a: ArcPath, P: np.ndarray, Lxyz: np.ndarray, Rxyz: np.ndarray) -> None:
        """Banks that would fold on tight bends stop short (ends shared with other parts stay); edits ``Lxyz, Rxyz``."""
        cid = a.controller
        m = P.shape[0]
        C2, Ls2, Rs2 = P[:, :2].copy(), Lxyz[:, :2].copy(), Rxyz[:, :2].copy()
        fixed = np.zeros(m, dtype=bool)
        for role, end in (("out", 0), ("in", -1)):
            key = (cid, _END[role])
            if key in self.fan_pred:
                fixed[end] = True
            elif key in self.shared:
                node_id = a.origin if role == "out" else a.end
                sx = self.shared_xyz[node_id]
                C2[end], Ls2[end], Rs2[end] = sx[1], sx[0], sx[2]
                fixed[end] = True
        for Bs, Bx in ((Ls2, Lxyz), (Rs2, Rxyz)):
            off = Bs - C2
            H = np.linalg.norm(off, axis=1)
            Nn = off / np.maximum(H, 1e-300)[:, None]
            e = _unfold_side(C2, Nn, H, fixed)
            moved = e < 1.0
            if moved.any():
                Bx[moved, :2] = P[moved, :2] + (e[moved, None] * H[moved, None]) * Nn[moved]

    def _build_arc(self, a: ArcPath) -> None:
        """One arc: its cross-sections (left bank, centre, right bank) and strip faces; its end sections in ``ends``."""
        B, shared = self.B, self.shared
        cid = a.controller
        P = self.paths[cid]
        m = P.shape[0]
        part = B.part(cid, a.kind)
        if a.kind == "contact":
            P, t, n, h, sp, kap, dep = self._contact_frame(a, P)
        else:
            t, n, h, sp, kap, dep = self._fall_frame(a, P)
        Lxyz = np.column_stack([P[:, :2] + h[:, None] * n, P[:, 2]])
        Rxyz = np.column_stack([P[:, :2] - h[:, None] * n, P[:, 2]])
        for role, end in (("out", 0), ("in", -1)):  # exactly the predicted branch-ring vertices
            sec = self.fan_pred.get((cid, _END[role]))
            if sec is not None:
                if float((sec[0, :2] - sec[1, :2]) @ n[end]) < 0:
                    sec = sec[::-1]
                Lxyz[end], P[end], Rxyz[end] = sec[0], sec[1], sec[2]
        if a.kind == "contact" and m >= 2:
            self._unfold_banks(a, P, Lxyz, Rxyz)
        first = 1 if (cid, "start") in shared else 0
        last = m - 1 if (cid, "end") in shared else m
        rng = slice(first, last)
        Li = B.add(Lxyz[rng], type_=kap[rng], flow=a.flow, speed=0.0 if a.kind == "contact" else sp[rng], vel=0.0, halfwidth=h[rng], depth=dep[rng])
        Ci = B.add(P[rng], type_=kap[rng], flow=a.flow, speed=sp[rng], vel=sp[rng, None] * t[rng], halfwidth=h[rng], depth=dep[rng], section=1.0)
        Ri = B.add(Rxyz[rng], type_=kap[rng], flow=a.flow, speed=0.0 if a.kind == "contact" else sp[rng], vel=0.0, halfwidth=h[rng], depth=dep[rng])
        Ls, Cs, Rs = list(Li), list(Ci), list(Ri)
        if first:
            s_ = shared[(cid, "start")]
            Ls.insert(0, s_.L)
            Cs.insert(0, s_.C)
            Rs.insert(0, s_.R)
        if last < m:
            s_ = shared[(cid, "end")]
            Ls.append(s_.L)
            Cs.append(s_.C)
            Rs.append(s_.R)
        La, Ca, Ra = np.array(Ls), np.array(Cs), np.array(Rs)
        if La.size >= 2:
            B.faces(_strip_faces(La, Ca, Ra), part)
        self.ends[(cid, "start")] = _Section(int(La[0]), int(Ca[0]), int(Ra[0]))
        self.ends[(cid, "end")] = _Section(int(La[-1]), int(Ca[-1]), int(Ra[-1]))
        self.paths[cid] = P

    # ---- 4. branch polygons ---------------------------------------------------------------------
    def build_branches(self) -> None:
        """Stage 4: the polygon of every branch node, from the arc-end vertices (a fan from the node when it fails)."""
        self.B.positions()
        for node_id in self.fan_nodes:
            self._build_branch(node_id)

    def _build_branch(self, node_id: str) -> None:
        """One branch polygon: the ring of arc-end vertices, merged banks made one vertex, triangulated."""
        B, arcs = self.B, self.arcs
        V = B.positions()
        node = self.W.nodes[node_id]
        plan = self.fan_plan[node_id]
        inc = plan["ends"]
        ring = [self.ends[(cid, _END[role])] for cid, role in inc]
        c = node.xyz
        sec_ids = [np.array([s.L, s.C, s.R]) for s in ring]
        alias = {}
        if plan["valid"]:
            for (ei, si), (ej, sj) in plan["merges"]:  # merged bank vertices (step 1b): one vertex
                pi = self.fan_pred[(inc[ei][0], _END[inc[ei][1]])][si]
                keep_id = int(sec_ids[ei][_slot(V, sec_ids[ei], pi)])
                drop_id = int(sec_ids[ej][_slot(V, sec_ids[ej], self.fan_pred[(inc[ej][0], _END[inc[ej][1]])][sj])])
                V[keep_id] = pi
                alias[drop_id] = keep_id
        secs = [V[ids] for ids in sec_ids]
        keys, _, _, _ = _ring_order(c, secs)
        poly_ids: list[int] = []
        for e, s in keys:
            vid = int(sec_ids[e][s])
            vid = alias.get(vid, vid)
            if not poly_ids or poly_ids[-1] != vid:
                poly_ids.append(vid)
        if len(poly_ids) > 1 and poly_ids[0] == poly_ids[-1]:
            poly_ids.pop()
        ids_ring = np.array(poly_ids)
        Fl = _triangulate_polygon(V[ids_ring, :2]) if plan["valid"] else None
        main = max(inc, key=lambda x: arcs[x[0]].flow)[0]
        part = B.part(node_id, "branch")
        if Fl is not None:
            B.alias.update(alias)
            B.faces(ids_ring[Fl], part)
            self.joins[node_id] = {"kind": "branch", "watertight": True}
            if plan["merges"]:
                self.joins[node_id]["merged_banks"] = len(plan["merges"])
            return
        ids = np.concatenate(sec_ids)
        ang = np.arctan2(V[ids, 1] - c[1], V[ids, 0] - c[0])
        order = ids[np.argsort(ang, kind="stable")]
        ci = B.add(
            c,
            type_=arcs[main].kappa[-1],
            flow=node.inflow,
            speed=0.0,
            vel=0.0,
            halfwidth=float(B.attr("halfwidth", ids).mean()),
            depth=node.depth,
            section=1.0,
        )
        B.faces(np.column_stack([np.full(ids.size, ci[0]), order, np.roll(order, -1)]), part)
        self.joins[node_id] = {
            "kind": "branch",
            "watertight": False,
            "note": "ribbon ends overlap even at the longest trims (arcs too short): fan from the node",
        }

    # ---- 5. pools -------------------------------------------------------------------------------
    def build_pools(self) -> None:
        """Stage 5: every pool's contour at its level, triangulated, with the arc ends spliced in and the fall feet cut in."""
        for pool_id, Q in self.contours.items():
            self._build_pool(pool_id, Q)
        self.B.positions()

    def _feet(self, node_id: str, Q: np.ndarray, V: np.ndarray) -> tuple[list[str], list[tuple[str, str]]]:
        """The falls landing in a pool: ``(holes, splices)``, the falls whose foot lies inside the contour
        (more than 2 % of its width from it) and the ``(fall, "end")`` keys of those landing on the rim."""
        holes, splices = [], []
        for cid, role in self.incident.get(node_id, []):
            if self.arcs[cid].kind != "free_fall" or role != "in":
                continue
            s = self.ends[(cid, "end")]
            tri = np.array([s.L, s.C, s.R])
            p2 = V[tri, :2]
            margin = 0.02 * max(float(np.linalg.norm(p2[0] - p2[2])), 1e-9)
            dist = np.array([np.linalg.norm(_project_on_polygon(Q, p)[0] - p) for p in p2])
            if _inside_polygon(Q, p2).all() and (dist > margin).all():
                holes.append(cid)  # lands inside: its foot becomes constrained edges of the pool
            else:
                splices.append((cid, "end"))  # lands on the rim: spliced into the contour
        return holes, splices

    def _splice(
        self, Q: np.ndarray, level: float, V: np.ndarray, splices: list[tuple[str, str]], notes: list[str]
    ) -> tuple[list[tuple[float, np.ndarray, int | None]], int]:
        """The pool's boundary with each arc end's section snapped onto the contour and spliced in (the
        contour samples in between dropped); ``V`` edited, ``notes`` extended.

        Returns ``(boundary, spliced)``: ``(contour parameter, (2,) point, vertex id or None)`` per
        boundary vertex, in contour order, and the number of ends spliced.
        """
        nq = Q.shape[0]
        boundary: list[tuple[float, np.ndarray, int | None]] = [(float(k), Q[k], None) for k in range(nq)]
        taken: list[tuple[float, float]] = []
        spliced = 0
        for cid, end in splices:
            s = self.ends[(cid, end)]
            tri = (s.L, s.C, s.R)
            proj = [_project_on_polygon(Q, V[i, :2]) for i in tri]
            pars = np.array([p[1] for p in proj])
            if pars.max() - pars.min() > nq / 2:  # straddles the contour's first sample
                pars = np.where(pars < nq / 2, pars + nq, pars)
            lo, hi = float(pars.min()), float(pars.max())
            if any(not (hi < a0 or lo > a1) and not (hi + nq < a0 or lo + nq > a1) for a0, a1 in taken):
                notes.append(f"{cid} overlaps another arc on the contour")
                continue
            taken.append((lo, hi))
            kept = []
            tol = 0.1  # contour samples within a tenth of a contour edge of the splice go too (no slivers)
            for par, pt, vid in boundary:
                pp = par if par >= lo - tol else par + nq
                if vid is None and lo - tol < pp < hi + tol:
                    continue
                kept.append((par, pt, vid))
            boundary = kept
            for i, (pt, _), par in zip(tri, proj, pars):
                V[i, :2] = pt
                V[i, 2] = level
                boundary.append((float(np.mod(par, nq)), pt, int(i)))
            spliced += 1
        boundary.sort(key=lambda b: b[0])
        return boundary, spliced

    def _cut_along_feet(self, poly: np.ndarray, level: float, V: np.ndarray, holes: list[str], vids: list, notes: list[str]) -> np.ndarray:
        """Falls landing inside: the pool's polygon (nb, 2) cut along each foot, ``A - L - C - R - B``, each
        piece triangulated; the foot vertices appended to ``vids`` and set to the pool's level.
        Returns the faces (k, 3), indices into the boundary then the feet."""
        nb = poly.shape[0]
        pts = [poly]
        pieces = [list(range(nb))]
        for cid in holes:
            s = self.ends[(cid, "end")]
            tri = [s.L, s.C, s.R]
            base = nb + 3 * (len(pts) - 1)
            cand = np.vstack(pts + [V[tri, :2]])
            if _split_piece(cand, pieces, (base, base + 1, base + 2)):
                pts.append(V[tri, :2])
                vids.extend(tri)
                V[tri, 2] = level
            else:
                notes.append(f"{cid} lands where no cut of the pool reaches its foot (T-junction)")
        allpts = np.vstack(pts)
        return np.vstack([np.asarray(pc)[_triangulate_polygon(allpts[pc])] for pc in pieces])

    def _build_pool(self, pool_id: str, Q: np.ndarray) -> None:
        """One pool: the closed contour ``Q`` (nq, 2) at the pool's level, triangulated, joined to its arcs."""
        B, W = self.B, self.W
        V = B.positions()
        node_id = f"pool:{pool_id}"
        level = self.corrected.levels[pool_id]
        depth = W.pool_depth.get(pool_id, 1.0)
        nq = Q.shape[0]
        notes = list(self.unjoined.get(node_id, []))
        splices = [(cid, end) for (cid, end), nid in self.pool_cut.items() if nid == node_id]
        holes, rim = self._feet(node_id, Q, V)
        splices += rim
        boundary, spliced = self._splice(Q, level, V, splices, notes)
        poly = np.array([b[1] for b in boundary])
        dup = np.array([np.linalg.norm(poly[k] - poly[k - 1]) < 1e-9 and boundary[k][2] is None for k in range(len(boundary))])
        boundary = [b for b, d in zip(boundary, dup) if not d]
        poly = np.array([b[1] for b in boundary])
        F = _triangulate_polygon(poly)
        if F is None and spliced:
            notes.append("the spliced contour is not simple: arcs left unspliced")
            boundary = [(float(k), Q[k], None) for k in range(nq)]
            poly = Q
            F = _triangulate_polygon(poly)
        if F is None:
            self.joins[node_id] = {"kind": "pool", "watertight": False, "note": "the contour is not a simple polygon"}
            return
        nb = len(boundary)
        vids = [b[2] for b in boundary]
        if holes:
            F = self._cut_along_feet(poly, level, V, holes, vids, notes)
        new = [k for k in range(nb) if vids[k] is None]
        idx = np.empty(len(vids), dtype=np.int64)
        inflow = W.nodes[node_id].inflow if node_id in W.nodes else 0.0
        if new:
            idx[new] = B.add(
                np.column_stack([poly[new], np.full(len(new), level)]),
                type_=POOL_TYPE,
                flow=inflow,
                speed=0.0,
                vel=0.0,
                halfwidth=self.min_halfwidth,
                depth=depth,
            )
        for k, vid in enumerate(vids):
            if vid is not None:
                idx[k] = vid
        B.faces(idx[F], B.part(pool_id, "pool"))
        self.joins[node_id] = {"kind": "pool", "watertight": not notes}
        if notes:
            self.joins[node_id]["note"] = "; ".join(notes)

    # ---- 6. splash emitters at the fall ends (4.2.4) --------------------------------------------
    def emit_splashes(self) -> None:
        """Stage 6: one splash emitter per free fall at its end, rate ``flow * particles`` (Table 4.1)."""
        V = self.B.positions()
        em = self.emitters
        for a in self.arcs.values():
            if a.kind != "free_fall":
                continue
            P = self.paths[a.controller]
            s = self.ends[(a.controller, "end")]
            spd = float(np.sqrt(float(a.speed[0]) ** 2 + 2 * GRAVITY * max(float(P[0, 2] - P[-1, 2]), 0.0)))
            d = P[-1] - P[-2] if P.shape[0] > 1 else np.array([0.0, 0.0, -1.0])
            d = d / max(float(np.linalg.norm(d)), 1e-12)
            em.controller.append(a.controller)
            em.position = np.vstack([em.position, V[s.C][None]])
            em.velocity = np.vstack([em.velocity, spd * d[None]])
            em.type = np.append(em.type, int(a.kappa[0]))
            em.flow = np.append(em.flow, float(a.flow))
            em.rate = np.append(em.rate, float(a.flow) * float(APPEARANCE[int(a.kappa[0]), 3]))


def build_integration_mesh(corrected: CorrectedNetwork, W: WaterfallNetwork, *, min_halfwidth: float = 0.0) -> IntegrationMesh:
    """Assemble M from the waterfall network (see the module docstring).

    Runs the stages of :class:`_IntegrationAssembly` in order.

    Parameters
    ----------
    corrected : CorrectedNetwork
        For pool contours and levels.
    W : WaterfallNetwork
    min_halfwidth : float
        Half width given to pool-bed profiles (metres); ribbons use their own.
    """
    return _IntegrationAssembly(corrected, W, min_halfwidth=min_halfwidth).run()


def _slot(V: np.ndarray, ids: np.ndarray, p: np.ndarray) -> int:
    """Which of a section's three vertices sits at the predicted position p."""
    return int(np.argmin(np.linalg.norm(V[ids] - p[None], axis=1)))
