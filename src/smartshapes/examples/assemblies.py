"""Procedural segmented assemblies of the kinds thesis 3.2.4 varies: ball tracks, racetracks, castles, playgrounds.

Each generator returns a :class:`smartshapes.parts.assembly.Assembly`: typed parts (simple boxes,
cylinders, cones and spheres in metres, z up) and their connections, listed by the generator (the
parts also touch, so contact detection finds the same graph). Everything is a function of the
seed (one ``numpy.random.Generator``) and of ``size``.

``ball_track(seed, size)`` (Figs 3.12, 3.16)
    A marble run descending a random walk: an ``Entry`` funnel, ``Track`` (straight) and ``Curve``
    segments, an ``Exit`` cup, a ``Support`` pillar under every joint standing on the ``Base``
    board, and a few ``Ball`` s resting on segments. A segment touches the next one and the
    supports at both its ends, so segment, next segment and the support under their joint form a
    triangle of the shape graph. ``size`` = number of segments.
``racetrack(seed, size)`` (Fig. 3.14)
    A closed loop of ``Road`` and ``Curve`` pieces (one ``Start``) around a random rectangle with
    bumps, each on a ground ``Tile``; tiles of consecutive pieces touch; ``Barrier`` s stand on
    the outside of curves, touching their piece and tile. ``size`` ~ number of road pieces.
``castle(seed, size)`` (Figs 3.14, 3.15)
    ``Tower`` s at the corners of a random polygon (each with a ``Roof``, some with a ``Flag``),
    ``Wall`` s between consecutive towers (one is a ``Gate``) carrying ``Crenel`` s in a row, a
    central ``Keep``; towers, walls and keep stand on the ``Ground``. ``size`` = number of towers.
``playground(seed, size)`` (Fig. 3.14)
    ``Platform`` s on two ``Post`` s each, joined by ``Bridge`` s along a random chain, with
    ``Slide`` s and ``Ladder`` s down to the ``Ground`` and some ``Roof`` s. ``size`` = platforms.

Rigid parts (moved rigidly by the skinning, thesis 3.2.3.2): balls, roofs, flags and crenels.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from smartshapes.errors import BadInput

if TYPE_CHECKING:
    from smartshapes.parts.assembly import Assembly

__all__ = ["ball_track", "racetrack", "castle", "playground", "GENERATORS", "TYPE_COLORS", "generate"]

#: colour of each part type (RGB 0-255)
TYPE_COLORS: dict[str, tuple[int, int, int]] = {
    "Base": (150, 120, 90),
    "Support": (110, 130, 165),
    "Track": (230, 120, 40),
    "Curve": (240, 170, 40),
    "Entry": (40, 160, 70),
    "Exit": (200, 50, 60),
    "Ball": (60, 110, 220),
    "Road": (70, 70, 75),
    "Start": (235, 235, 235),
    "Tile": (110, 170, 90),
    "Barrier": (220, 40, 40),
    "Tower": (170, 160, 150),
    "Wall": (190, 180, 160),
    "Gate": (130, 90, 60),
    "Crenel": (160, 150, 140),
    "Roof": (150, 40, 40),
    "Flag": (250, 210, 40),
    "Keep": (150, 145, 140),
    "Ground": (120, 160, 90),
    "Platform": (200, 140, 70),
    "Post": (120, 80, 50),
    "Bridge": (180, 120, 60),
    "Slide": (40, 140, 220),
    "Ladder": (150, 100, 60),
}
RIGID_TYPES = frozenset({"Ball", "Roof", "Flag", "Crenel"})


def _rng(seed: int) -> np.random.Generator:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise BadInput(f"seed must be a non-negative integer, got {seed!r}")
    return np.random.default_rng(int(seed))


def _size(size: int, lo: int, hi: int, what: str) -> int:
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or not lo <= size <= hi:
        raise BadInput(f"{what} size must be an integer in {lo}..{hi}, got {size!r}")
    return int(size)


class _Builder:
    def __init__(self, name: str):
        self.name = name
        self.parts: list[tuple[str, str, np.ndarray, np.ndarray]] = []
        self.edges: list[tuple[str, str]] = []
        self._count: dict[str, int] = {}

    def add(self, typ: str, VF: tuple[np.ndarray, np.ndarray]) -> str:
        k = self._count.get(typ, 0)
        self._count[typ] = k + 1
        pid = f"{typ.lower()}{k}"
        self.parts.append((pid, typ, np.asarray(VF[0], dtype=np.float64), np.asarray(VF[1], dtype=np.int64)))
        return pid

    def link(self, a: str, b: str) -> None:
        if a != b:
            self.edges.append((a, b))

    def build(self):
        from smartshapes.parts.assembly import assembly_from_parts

        colors = {pid: TYPE_COLORS.get(t, (170, 170, 170)) for pid, t, _, _ in self.parts}
        asm = assembly_from_parts(
            self.parts, connections=self.edges, name=self.name, source="smartshapes.examples.assemblies", units="m", rigid=RIGID_TYPES, colors=colors
        )
        asm.meta["generator"] = self.name
        return asm


# --- primitives -------------------------------------------------------------------------------------
def _box(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    from smartshapes.parts.assembly import box_mesh

    return box_mesh(lo, hi)


def _oriented_box(p, q, width: float, height: float, *, up=(0.0, 0.0, 1.0)) -> tuple[np.ndarray, np.ndarray]:
    """A box from p to q (its axis), ``width`` across and ``height`` thick, its top face through p-q."""
    from smartshapes.core.transforms import frame_axes

    p, q = np.asarray(p, dtype=np.float64), np.asarray(q, dtype=np.float64)
    length = float(np.linalg.norm(q - p))
    R = frame_axes(q - p, up)  # columns X (along), Y, Z
    V, F = _box([0.0, -width / 2, -height], [length, width / 2, 0.0])
    return V @ R.T + p, F


def _cylinder(p0, p1, radius: float, sections: int = 12) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    m = trimesh.creation.cylinder(radius=radius, segment=np.array([p0, p1], dtype=np.float64), sections=sections)
    return np.asarray(m.vertices), np.asarray(m.faces)


def _cone(base, height: float, radius: float, sections: int = 12) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    m = trimesh.creation.cone(radius=radius, height=height, sections=sections)
    return np.asarray(m.vertices) + np.asarray(base, dtype=np.float64), np.asarray(m.faces)


def _sphere(centre, radius: float) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=1, radius=radius)
    return np.asarray(m.vertices) + np.asarray(centre, dtype=np.float64), np.asarray(m.faces)


# --- ball track -------------------------------------------------------------------------------------
def ball_track(seed: int = 0, size: int = 10) -> Assembly:
    """A marble run of ``size`` segments (see the module docstring)."""
    rng = _rng(seed)
    n = _size(size, 2, 400, "ball_track")
    b = _Builder(f"ball_track_s{seed}")
    step = 0.5
    dirs = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]])
    d = int(rng.integers(4))
    xy = [np.zeros(2)]
    seen = {(0, 0)}
    kinds = []
    for i in range(n):
        turn = 0 if i == 0 else int(rng.choice([-1, 0, 0, 1]))
        for attempt in range(4):
            nd = (d + turn) % 4
            nxt = xy[-1] + step * dirs[nd]
            key = tuple(np.round(nxt / step).astype(int))
            if key not in seen:
                break
            turn = [1, -1, 2, 0][attempt]
        d = nd
        seen.add(key)
        xy.append(nxt)
        kinds.append("Curve" if turn != 0 else "Track")
    drop = rng.uniform(0.05, 0.12, size=n)
    z = 0.25 + np.concatenate([[0.0], np.cumsum(drop)])[::-1]  # joints descend from the entry
    joints = np.column_stack([np.array(xy), z])
    lo_xy = joints[:, :2].min(axis=0) - 0.4
    hi_xy = joints[:, :2].max(axis=0) + 0.4
    base = b.add("Base", _box([lo_xy[0], lo_xy[1], -0.04], [hi_xy[0], hi_xy[1], 0.0]))
    supports = []
    for j in range(n + 1):
        p = joints[j]
        s = b.add("Support", _cylinder([p[0], p[1], 0.0], [p[0], p[1], p[2] - 0.03], 0.035))
        b.link(s, base)
        supports.append(s)
    segs = []
    for i in range(n):
        typ = "Entry" if i == 0 else ("Exit" if i == n - 1 else kinds[i])
        width = 0.16 if typ in ("Entry", "Exit") else 0.09
        segs.append(b.add(typ, _oriented_box(joints[i], joints[i + 1], width, 0.03)))
        b.link(segs[-1], supports[i])
        b.link(segs[-1], supports[i + 1])
        if i:
            b.link(segs[i - 1], segs[i])
    for i in sorted(rng.choice(np.arange(1, n - 1), size=min(2, max(n - 2, 0)), replace=False).tolist()) if n > 2 else []:
        m = 0.5 * (joints[i] + joints[i + 1])
        ball = b.add("Ball", _sphere(m + [0, 0, 0.03], 0.03))
        b.link(ball, segs[i])
    return b.build()


# --- racetrack --------------------------------------------------------------------------------------
def racetrack(seed: int = 0, size: int = 16) -> Assembly:
    """A closed loop of about ``size`` road pieces on tiles (see the module docstring)."""
    rng = _rng(seed)
    n = _size(size, 8, 400, "racetrack")
    b = _Builder(f"racetrack_s{seed}")
    cell = 1.0
    w = max(2, n // 4 + int(rng.integers(-1, 2)))
    h = max(2, n // 2 - w)
    # the loop: a w x h rectangle of cells, with random outward bumps on the long sides
    loop = (
        [(x, 0) for x in range(w)]
        + [(w - 1, y) for y in range(1, h)]
        + [(x, h - 1) for x in range(w - 2, -1, -1)]
        + [(0, y) for y in range(h - 2, 0, -1)]
    )
    cells = list(loop)
    for _ in range(int(rng.integers(0, 3))):
        # push an inner straight stretch of the bottom side one cell down: x..x+1 become a notch
        x = int(rng.integers(1, max(2, w - 2)))
        if (x, 0) in cells and (x + 1, 0) in cells and (x, -1) not in cells:
            i = cells.index((x, 0))
            if i + 1 < len(cells) and cells[i + 1] == (x + 1, 0):
                cells[i : i + 2] = [(x, 0), (x, -1), (x + 1, -1), (x + 1, 0)]
    m = len(cells)
    P = np.array(cells, dtype=np.float64) * cell
    half = 0.5 * cell

    def arms(k: int, r: float, width: float, z0: float, z1: float, arm_z1: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """A square of half-size r on cell k plus two arms to the edges shared with the previous and next cells."""
        c = P[k]
        Vs, Fs, off = [], [], 0
        boxes = [(c - r, c + r, z1)]
        for nb in (P[k - 1], P[(k + 1) % m]):
            d = (nb - c) / cell
            tip = c + d * half
            lo = np.minimum(c - (1 - np.abs(d)) * width / 2, tip - (1 - np.abs(d)) * width / 2)
            hi = np.maximum(c + (1 - np.abs(d)) * width / 2, tip + (1 - np.abs(d)) * width / 2)
            boxes.append((lo, hi, z1 if arm_z1 is None else arm_z1))
        for lo, hi, top in boxes:
            V, F = _box([lo[0], lo[1], z0], [hi[0], hi[1], top])
            Vs.append(V)
            Fs.append(F + off)
            off += len(V)
        return np.concatenate(Vs), np.concatenate(Fs)

    tiles, roads = [], []
    for k in range(m):
        # the tiles' arms run 3 cm below the road level, so a road touches only its own tile
        tiles.append(b.add("Tile", arms(k, 0.46 * cell, 0.3 * cell, -0.06, 0.0, arm_z1=-0.03)))
    start = int(rng.integers(m))
    for k in range(m):
        prev, nxt = P[k - 1], P[(k + 1) % m]
        u, v = P[k] - prev, nxt - P[k]
        turn = abs(u[0] * v[1] - u[1] * v[0]) > 1e-9
        typ = "Start" if k == start and not turn else ("Curve" if turn else "Road")
        roads.append(b.add(typ, arms(k, 0.36 * cell, 0.6 * cell, 0.0, 0.03)))
        b.link(roads[-1], tiles[k])
    for k in range(m):
        b.link(roads[k], roads[(k + 1) % m])
        b.link(tiles[k], tiles[(k + 1) % m])
    centre = P.mean(axis=0)
    for k in range(m):
        if b.parts[len(tiles) + k][1] == "Curve" and rng.random() < 0.8:
            # on the outer corner of the curve's cell, touching the road's square and standing on the tile
            sx, sy = np.sign(P[k] - centre + 1e-9)
            cx, cy = P[k] + np.array([sx, sy]) * 0.41 * cell
            bar = b.add("Barrier", _box([cx - 0.06, cy - 0.06, 0.0], [cx + 0.06, cy + 0.06, 0.12]))
            b.link(bar, roads[k])
            b.link(bar, tiles[k])
    return b.build()


# --- castle -----------------------------------------------------------------------------------------
def castle(seed: int = 0, size: int = 5) -> Assembly:
    """A castle with ``size`` towers (see the module docstring)."""
    rng = _rng(seed)
    n = _size(size, 3, 60, "castle")
    b = _Builder(f"castle_s{seed}")
    R = 3.0 + 0.5 * n
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False) + rng.uniform(-0.2, 0.2, n) * (2 * np.pi / n)
    rad = R * rng.uniform(0.9, 1.1, n)
    T = np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])
    ground = b.add("Ground", _box([T[:, 0].min() - 2.5, T[:, 1].min() - 2.5, -0.2], [T[:, 0].max() + 2.5, T[:, 1].max() + 2.5, 0.0]))
    towers = []
    heights = rng.uniform(3.0, 4.8, n)
    tr = 0.75
    for i in range(n):
        t = b.add("Tower", _cylinder([T[i, 0], T[i, 1], 0.0], [T[i, 0], T[i, 1], heights[i]], tr))
        b.link(t, ground)
        towers.append(t)
        roof = b.add("Roof", _cone([T[i, 0], T[i, 1], heights[i]], 1.4, tr * 1.15))
        b.link(roof, t)
        if rng.random() < 0.4:
            flag = b.add("Flag", _box([T[i, 0] - 0.03, T[i, 1] - 0.03, heights[i] + 1.35], [T[i, 0] + 0.03, T[i, 1] + 0.03, heights[i] + 2.0]))
            b.link(flag, roof)
    gate = int(rng.integers(n))
    for i in range(n):
        j = (i + 1) % n
        p, q = T[i], T[j]
        u = (q - p) / np.linalg.norm(q - p)
        a, c = p + u * tr * 0.8, q - u * tr * 0.8
        wh = 2.2 + rng.uniform(-0.3, 0.3)
        typ = "Gate" if i == gate else "Wall"
        wall = b.add(typ, _oriented_box(np.r_[a, wh], np.r_[c, wh], 0.5, wh))
        b.link(wall, ground)
        b.link(wall, towers[i])
        b.link(wall, towers[j])
        if typ == "Wall":
            k = int(rng.integers(2, 6))
            for s_ in range(k):
                f0, f1 = 0.12 + 0.76 * (s_ + 0.15) / k, 0.12 + 0.76 * (s_ + 0.85) / k
                m0, m1 = a + (c - a) * f0, a + (c - a) * f1
                cren = b.add("Crenel", _oriented_box(np.r_[m0, wh + 0.35], np.r_[m1, wh + 0.35], 0.5, 0.35))
                b.link(cren, wall)
    kh = heights.max() + 1.0
    keep = b.add("Keep", _box([-0.9, -0.9, 0.0], [0.9, 0.9, kh]))
    b.link(keep, ground)
    kroof = b.add("Roof", _cone([0.0, 0.0, kh], 1.6, 1.25))
    b.link(kroof, keep)
    return b.build()


# --- playground -------------------------------------------------------------------------------------
def playground(seed: int = 0, size: int = 4) -> Assembly:
    """A playground with ``size`` platforms (see the module docstring)."""
    rng = _rng(seed)
    n = _size(size, 2, 100, "playground")
    b = _Builder(f"playground_s{seed}")
    pos = [np.zeros(2)]
    for i in range(1, n):
        a = rng.uniform(-0.7, 0.7) + (0 if i % 2 else 0.3)
        pos.append(pos[-1] + 2.4 * np.array([np.cos(a), np.sin(a)]))
    P = np.array(pos)
    H = rng.uniform(1.0, 1.8, n)
    ground = b.add("Ground", _box([P[:, 0].min() - 4.5, P[:, 1].min() - 4.5, -0.1], [P[:, 0].max() + 4.5, P[:, 1].max() + 4.5, 0.0]))
    plats = []
    for i in range(n):
        x, y = P[i]
        pl = b.add("Platform", _box([x - 0.6, y - 0.6, H[i] - 0.08], [x + 0.6, y + 0.6, H[i]]))
        plats.append(pl)
        for dx in (-0.35, 0.35):
            post = b.add("Post", _box([x + dx - 0.06, y - 0.06, 0.0], [x + dx + 0.06, y + 0.06, H[i] - 0.08]))
            b.link(post, pl)
            b.link(post, ground)
        if rng.random() < 0.45:
            roof = b.add("Roof", _cone([x, y, H[i]], 0.9, 0.5))
            b.link(roof, pl)
    for i in range(n - 1):
        d = P[i + 1] - P[i]
        d = d / np.linalg.norm(d)
        br = b.add("Bridge", _oriented_box(np.r_[P[i] + 0.6 * d, H[i]], np.r_[P[i + 1] - 0.6 * d, H[i + 1]], 0.5, 0.04))
        b.link(br, plats[i])
        b.link(br, plats[i + 1])
    for i in range(n):
        r = rng.random()
        if r < 0.75:
            # away from the bridges: the direction that bisects the largest free angle around the platform
            used = [np.arctan2(*(P[j] - P[i])[::-1]) for j in (i - 1, i + 1) if 0 <= j < n]
            if len(used) == 1:
                a = used[0] + np.pi
            else:
                v = -(np.array([np.cos(used[0]), np.sin(used[0])]) + np.array([np.cos(used[1]), np.sin(used[1])]))
                a = np.arctan2(v[1], v[0]) if np.linalg.norm(v) > 1e-6 else used[0] + np.pi / 2
            a += rng.uniform(-0.3, 0.3)
            d = np.array([np.cos(a), np.sin(a)])
            top = np.r_[P[i] + 0.6 * d, H[i]]
            if r < 0.4:
                foot = np.r_[P[i] + (0.6 + 1.6 * H[i]) * d, 0.0]
                s = b.add("Slide", _oriented_box(top, foot, 0.45, 0.06))
            else:
                foot = np.r_[P[i] + (0.6 + 0.35 * H[i]) * d, 0.0]
                s = b.add("Ladder", _oriented_box(top, foot, 0.4, 0.05))
            b.link(s, plats[i])
            b.link(s, ground)
    return b.build()


#: name -> generator(seed, size)
GENERATORS = {"ball_track": ball_track, "racetrack": racetrack, "castle": castle, "playground": playground}


def generate(kind: str, seed: int = 0, size: int | None = None):
    """``GENERATORS[kind](seed, size)`` with the kind's default size when ``size`` is None."""
    if kind not in GENERATORS:
        raise BadInput(f"unknown assembly kind {kind!r}; choose one of {', '.join(GENERATORS)}")
    fn = GENERATORS[kind]
    return fn(seed) if size is None else fn(seed, size)
