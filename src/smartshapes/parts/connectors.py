"""Connectors: where LEGO parts attach, from LDraw connection geometry, and which pairs mate.

A *connector* is a docking site (thesis 3.2.1.1) with a kind, a position and an axis. LDraw part
files draw most connection geometry with shared primitives, so a connector is found wherever a
part (through any depth of sub-files) references one of them:

=============  ===========================================================  ==============
kind           LDraw primitives (by their description)                      mates with
=============  ===========================================================  ==============
``stud``       ``Stud ...`` (``stud.dat``, ``stud2.dat`` open, ``stud10``,   ``antistud``
               ``studp01``, the studs of ``stug-*`` groups, ``hipstud``)
``antistud``   computed (no primitive draws them): cells of the part's      ``stud``
               bottom where a stud fits, see :func:`antistud_cells`
``pin``        ``Technic Pin ...`` / ``Technic Connector ...``               ``pinhole``
``pinhole``    ``Technic Peg Hole`` / ``Pin Hole`` / ``Connector Hole`` /    ``pin``, ``axle``
               ``Beam Hole``
``axle``       ``Technic Axle ...`` (not a hole)                             ``axlehole``, ``pinhole``
``axlehole``   ``Technic Axle Hole ...``                                     ``axle``
``wheelpin``   ``Wheel Holding Pin ...``                                     ``wheelhole``
``wheelhole``  ``Wheel Hole ...``                                            ``wheelpin``
``clip``       ``... Clip ...``                                              ``bar``
``bar``        ``... Bar ...`` primitives                                    ``clip``
=============  ===========================================================  ==============

Studs and anti-studs are *points* (the centre of the stud's base; the axis points out of the
stud's part, i.e. up for a stud on top of a brick and up, into the part, for an anti-stud under
it); a stud and an anti-stud mate when their points are within ``pos_tol`` (1 LDU) and their axes
within ``angle_tol`` (2 degrees). Pins, axles, holes, wheel pins, clips and bars are *segments*
(the extent of the primitive along its own y axis); two mate when their axes are parallel within
``angle_tol``, the distance between the axis lines is within ``pos_tol`` and the segments overlap.

Anti-studs. LDraw draws the underside of a brick as walls and tubes, not as a primitive per
receptor, so :func:`antistud_cells` finds them from the part's own triangles (local frame, LDraw
``-y`` up, bottom plane ``y = y_max``): a point of the 10-LDU grid of the bottom plane is an
anti-stud when (1) the part has material on the bottom plane within 11 LDU (walls or a tube to
grip a stud), (2) no surface crosses the stud's volume (radius 4.5 LDU, heights 0.5 to 3.5 LDU
above the plane: a stud has radius 6, so a wall or tube at 6 LDU still lets it in), (3) the bottom
is open there (no surface on the plane within 4.5 LDU) and (4) there is material above it within
the part (a ceiling). Condition (1) rejects arch openings, (3) solid bottoms such as baseplates.

The connector kind of a *connection* (shape-graph edge) is the name of its male side (``stud``,
``pin``, ``axle``, ``wheelpin``, ``bar``); parts whose surfaces touch without any mating
connector are joined by a ``contact`` edge (:mod:`.contact`), which is also what plain meshes
(no connection geometry) get.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numba
import numpy as np

__all__ = [
    "KINDS",
    "MATES",
    "POINT_KINDS",
    "CONNECTION_PRIORITY",
    "Connectors",
    "classify_primitive",
    "antistud_cells",
    "find_mates",
    "DEFAULT_POS_TOL",
    "DEFAULT_ANGLE_TOL",
]

KINDS = ("stud", "antistud", "pin", "pinhole", "axle", "axlehole", "wheelpin", "wheelhole", "clip", "bar")
_CODE = {k: i for i, k in enumerate(KINDS)}
#: male kind -> the female kinds it enters
MATES = {"stud": ("antistud",), "pin": ("pinhole",), "axle": ("axlehole", "pinhole"), "wheelpin": ("wheelhole",), "bar": ("clip",)}
#: kinds that are points (the others are segments)
POINT_KINDS = frozenset({"stud", "antistud"})
#: when two parts mate through several kinds, the edge is labelled with the first in this order
CONNECTION_PRIORITY = ("axle", "pin", "wheelpin", "bar", "stud", "hinge", "clip", "contact")
DEFAULT_POS_TOL = 1.0  # LDU
DEFAULT_ANGLE_TOL = 2.0  # degrees


def classify_primitive(name: str, description: str) -> str | None:
    """The connector kind a referenced LDraw file stands for, or None (plain geometry).

    ``name`` is the reference as written (``stud.dat``, ``48\\axlehole.dat``); ``description`` the
    file's first line. Stud *groups* and *tubes* are not connectors themselves (a group's studs
    are found inside it; tubes are part of the anti-stud test).
    """
    base = name.replace("\\", "/").split("/")[-1].lower()
    d = " ".join(description.split()).lower()
    if d.startswith("~moved") or d.startswith("stud group") or "tube" in d:
        return None
    if d.startswith("stud") or base.startswith("hipstud"):
        return "stud" if re.match(r"^(stud|hipstud)", base) else None
    if d.startswith("technic axle hole") or base.startswith("axlehol") or re.match(r"^axl\dho", base):
        return "axlehole"
    if d.startswith("technic axle") and "hole" not in d:
        return "axle"
    if re.match(r"^technic (peg|pin|connector|beam) hole", d) or base.startswith(("peghole", "connhole", "beamhole", "npeghol")):
        return "pinhole"
    if re.match(r"^technic (pin|connector|peg)\b", d) and "hole" not in d:
        return "pin"
    if d.startswith("wheel holding pin"):
        return "wheelpin"
    if d.startswith("wheel hole"):
        return "wheelhole"
    if "clip" in d and "edge" not in d:
        return "clip"
    if re.match(r"^(bar|technic bar)\b", d):
        return "bar"
    return None


@dataclass
class Connectors:
    """Connectors of one part (or of many), in one frame.

    Attributes
    ----------
    kinds : (k,) int array of indices into :data:`KINDS`
    pos : (k, 3) float: a stud's base centre; a segment's start
    axis : (k, 3) float, unit: out of a stud (into the part for an anti-stud); a segment's direction
    length : (k,) float: 0 for points; a segment's length
    owner : (k,) int: the part each connector belongs to (0 for a single part)
    """

    kinds: np.ndarray
    pos: np.ndarray
    axis: np.ndarray
    length: np.ndarray
    owner: np.ndarray

    @classmethod
    def empty(cls) -> "Connectors":
        return cls(np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0, np.int64))

    @classmethod
    def concat(cls, items: list["Connectors"]) -> "Connectors":
        items = [c for c in items if len(c)]
        if not items:
            return cls.empty()
        return cls(*(np.concatenate([getattr(c, f) for c in items]) for f in ("kinds", "pos", "axis", "length", "owner")))

    def __len__(self) -> int:
        return len(self.kinds)

    def transformed(self, M: np.ndarray, owner: int | None = None) -> "Connectors":
        """The connectors moved by the affine ``M`` (4, 4) (axes renormalised, lengths rescaled)."""
        R, t = M[:3, :3], M[:3, 3]
        ax = self.axis @ R.T
        s = np.linalg.norm(ax, axis=1)
        s = np.where(s > 0, s, 1.0)
        own = self.owner if owner is None else np.full(len(self), owner, dtype=np.int64)
        return Connectors(self.kinds.copy(), self.pos @ R.T + t, ax / s[:, None], self.length * s, own)

    def select(self, mask: np.ndarray) -> "Connectors":
        return Connectors(self.kinds[mask], self.pos[mask], self.axis[mask], self.length[mask], self.owner[mask])

    def kind_names(self) -> list[str]:
        return [KINDS[k] for k in self.kinds.tolist()]


def point_connector(kind: str, M: np.ndarray) -> Connectors:
    """A point connector at the origin of the (3, 4) or (4, 4) placement ``M``, axis ``M (0, -1, 0)``."""
    M = np.asarray(M, dtype=np.float64)
    p = M[:3, 3]
    a = -M[:3, 1]
    n = float(np.linalg.norm(a)) or 1.0
    return Connectors(np.array([_CODE[kind]]), p[None, :], (a / n)[None, :], np.zeros(1), np.zeros(1, np.int64))


def segment_connector(kind: str, M: np.ndarray, y0: float, y1: float) -> Connectors:
    """A segment connector from ``M (0, y0, 0)`` to ``M (0, y1, 0)`` (the primitive's y extent)."""
    M = np.asarray(M, dtype=np.float64)
    a = M[:3, :3] @ np.array([0.0, y0, 0.0]) + M[:3, 3]
    b = M[:3, :3] @ np.array([0.0, y1, 0.0]) + M[:3, 3]
    d = b - a
    n = float(np.linalg.norm(d))
    if n <= 1e-9:
        return Connectors.empty()
    return Connectors(np.array([_CODE[kind]]), a[None, :], (d / n)[None, :], np.array([n]), np.zeros(1, np.int64))


# --- anti-studs from the part's own triangles ----------------------------------------------------
@numba.njit(cache=True)
def _raster_heights(tris, Y, x0, z0, nx, nz, cell):  # pragma: no cover - compiled
    """Flags (nx, nz) of surface samples: bit 1 on the plane, 2 in the stud's slab, 4 above it."""
    g = np.zeros((nx, nz), dtype=np.uint8)
    for t in range(tris.shape[0]):
        ax, ay, az = tris[t, 0, 0], tris[t, 0, 1], tris[t, 0, 2]
        bx, by, bz = tris[t, 1, 0], tris[t, 1, 1], tris[t, 1, 2]
        cx, cy, cz = tris[t, 2, 0], tris[t, 2, 1], tris[t, 2, 2]
        hmax = Y - min(ay, min(by, cy))
        hmin = Y - max(ay, max(by, cy))
        if hmax < -0.25:
            continue  # wholly below the plane
        e = max(np.sqrt((bx - ax) ** 2 + (bz - az) ** 2 + (by - ay) ** 2), np.sqrt((cx - ax) ** 2 + (cz - az) ** 2 + (cy - ay) ** 2))
        e = max(e, np.sqrt((cx - bx) ** 2 + (cz - bz) ** 2 + (cy - by) ** 2))
        k = int(np.ceil(e / (0.7 * cell))) if hmin <= 3.5 else int(np.ceil(e / (2.0 * cell)))
        k = max(k, 1)
        for i in range(k + 1):
            for j in range(k + 1 - i):
                u = i / k
                v = j / k
                px = ax + u * (bx - ax) + v * (cx - ax)
                py = ay + u * (by - ay) + v * (cy - ay)
                pz = az + u * (bz - az) + v * (cz - az)
                h = Y - py
                if h < -0.25:
                    continue
                xi = int(np.floor((px - x0) / cell))
                zi = int(np.floor((pz - z0) / cell))
                if xi < 0 or zi < 0 or xi >= nx or zi >= nz:
                    continue
                if h <= 0.25:
                    g[xi, zi] |= 1
                elif h >= 0.5 and h <= 3.5:
                    g[xi, zi] |= 2
                elif h > 3.5:
                    g[xi, zi] |= 4
    return g


@numba.njit(cache=True)
def _cell_tests(g, cx, cz, x0, z0, cell):  # pragma: no cover - compiled
    """The four anti-stud tests of the module doc for each candidate centre (see :func:`antistud_cells`)."""
    n = cx.shape[0]
    ok = np.zeros(n, dtype=np.bool_)
    nx, nz = g.shape
    r_grip = 11.0
    r_in = 4.5
    for c in range(n):
        grip = False
        blocked = False
        ceiling = False
        i0 = int(np.floor((cx[c] - r_grip - x0) / cell))
        i1 = int(np.floor((cx[c] + r_grip - x0) / cell))
        j0 = int(np.floor((cz[c] - r_grip - z0) / cell))
        j1 = int(np.floor((cz[c] + r_grip - z0) / cell))
        for i in range(max(i0, 0), min(i1, nx - 1) + 1):
            for j in range(max(j0, 0), min(j1, nz - 1) + 1):
                f = g[i, j]
                if f == 0:
                    continue
                qx = x0 + (i + 0.5) * cell - cx[c]
                qz = z0 + (j + 0.5) * cell - cz[c]
                d = np.sqrt(qx * qx + qz * qz)
                if (f & 1) and d <= r_grip:
                    grip = True
                if d <= r_in - 0.5 * cell:
                    if f & 3:
                        blocked = True  # a surface on the plane (closed bottom) or in the stud's slab
                    if f & 4:
                        ceiling = True
            if blocked:
                break
        ok[c] = grip and ceiling and not blocked
    return ok


def antistud_cells(tris: np.ndarray, *, max_levels: int = 4) -> Connectors:
    """Anti-studs of a part from its triangles (t, 3, 3) in its own LDraw frame (see the module doc).

    The bottom planes tried are the ``max_levels`` lowest (largest LDraw y) heights of the part's
    horizontal triangles, at least 3 LDU apart (a plate with wheel holders below it has its
    anti-studs above its lowest point). The surface is sampled into a 1-LDU grid of the plane
    (numba). Returns point connectors at ``(x, y, z)``, axis ``(0, -1, 0)`` (LDraw up, into the part).
    """
    if not len(tris):
        return Connectors.empty()
    tris = np.ascontiguousarray(tris, dtype=np.float64)
    ys = tris[:, :, 1]
    flat = np.ptp(ys, axis=1) <= 1e-6
    levels = np.unique(np.round(ys[flat, 0], 3))[::-1] if flat.any() else np.array([ys.max()])
    chosen: list[float] = []
    for y in levels.tolist():
        if all(abs(y - c) >= 3.0 for c in chosen):
            chosen.append(y)
        if len(chosen) >= max_levels:
            break
    P = tris.reshape(-1, 3)
    lo, hi = P.min(axis=0), P.max(axis=0)
    cell = 1.0
    x0, z0 = float(lo[0]) - 1.0, float(lo[2]) - 1.0
    nx = int(np.ceil((hi[0] - x0) / cell)) + 2
    nz = int(np.ceil((hi[2] - z0) / cell)) + 2
    gx = np.arange(np.ceil((lo[0] + 6) / 10.0) * 10.0, hi[0] - 6 + 1e-9, 10.0)
    gz = np.arange(np.ceil((lo[2] + 6) / 10.0) * 10.0, hi[2] - 6 + 1e-9, 10.0)
    if not len(gx) or not len(gz):
        return Connectors.empty()
    X, Z = np.meshgrid(gx, gz, indexing="ij")
    cx, cz = np.ascontiguousarray(X.ravel()), np.ascontiguousarray(Z.ravel())
    out = []
    for Y in chosen:
        g = _raster_heights(tris, float(Y), x0, z0, nx, nz, cell)
        ok = _cell_tests(g, cx, cz, x0, z0, cell)
        k = int(ok.sum())
        if k:
            pos = np.column_stack([cx[ok], np.full(k, Y), cz[ok]])
            out.append(Connectors(np.full(k, _CODE["antistud"]), pos, np.tile([0.0, -1.0, 0.0], (k, 1)), np.zeros(k), np.zeros(k, np.int64)))
    return Connectors.concat(out)


# --- mating ---------------------------------------------------------------------------------------
def find_mates(
    c: Connectors, *, pos_tol: float = DEFAULT_POS_TOL, angle_tol: float = DEFAULT_ANGLE_TOL, same_owner: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Mating connector pairs among ``c`` (world frame).

    Returns ``(male, female, pos_err, angle_err)``: indices into ``c`` and the errors (LDU,
    degrees) of each mating pair; pairs of one owner are dropped unless ``same_owner``.
    """
    from scipy.spatial import cKDTree

    cos_tol = np.cos(np.radians(angle_tol))
    males, females, perr, aerr = [], [], [], []
    kinds = c.kinds
    for male, fems in MATES.items():
        mi = np.flatnonzero(kinds == _CODE[male])
        fi = np.flatnonzero(np.isin(kinds, [_CODE[f] for f in fems]))
        if not len(mi) or not len(fi):
            continue
        if male in POINT_KINDS:
            tree = cKDTree(c.pos[fi])
            pairs = tree.query_ball_point(c.pos[mi], r=pos_tol)
            a = np.repeat(mi, [len(p) for p in pairs])
            b = fi[np.concatenate([np.asarray(p, dtype=np.int64) for p in pairs])] if len(a) else np.zeros(0, np.int64)
            if not len(a):
                continue
            dots = np.einsum("ij,ij->i", c.axis[a], c.axis[b])
            d = np.linalg.norm(c.pos[a] - c.pos[b], axis=1)
            keep = dots >= cos_tol
        else:
            mid_m = c.pos[mi] + 0.5 * c.length[mi, None] * c.axis[mi]
            mid_f = c.pos[fi] + 0.5 * c.length[fi, None] * c.axis[fi]
            reach = 0.5 * (c.length[mi].max() + c.length[fi].max()) + pos_tol
            tree = cKDTree(mid_f)
            pairs = tree.query_ball_point(mid_m, r=reach)
            a = np.repeat(mi, [len(p) for p in pairs])
            if not len(a):
                continue
            b = fi[np.concatenate([np.asarray(p, dtype=np.int64) for p in pairs])]
            dots = np.einsum("ij,ij->i", c.axis[a], c.axis[b])
            par = np.abs(dots) >= cos_tol
            # distance between the two axis lines (parallel): the offset's part across the axis
            off = c.pos[b] - c.pos[a]
            across = off - np.einsum("ij,ij->i", off, c.axis[a])[:, None] * c.axis[a]
            d = np.linalg.norm(across, axis=1)
            # overlap of the two segments along the male's axis
            t0 = np.einsum("ij,ij->i", off, c.axis[a])
            t1 = t0 + np.sign(dots) * c.length[b]
            lo_f, hi_f = np.minimum(t0, t1), np.maximum(t0, t1)
            overlap = np.minimum(hi_f, c.length[a]) - np.maximum(lo_f, 0.0)
            keep = par & (d <= pos_tol) & (overlap > 0.25)
            dots = np.abs(dots)
        if not same_owner:
            keep &= c.owner[a] != c.owner[b]
        males.append(a[keep])
        females.append(b[keep])
        perr.append(d[keep])
        aerr.append(np.degrees(np.arccos(np.clip(dots[keep], -1.0, 1.0))))
    if not males:
        z = np.zeros(0, np.int64)
        return z, z, np.zeros(0), np.zeros(0)
    return np.concatenate(males), np.concatenate(females), np.concatenate(perr), np.concatenate(aerr)


def connection_kind(kinds: set[str]) -> str:
    """The label of an edge whose parts mate through the male ``kinds`` (see :data:`CONNECTION_PRIORITY`)."""
    for k in CONNECTION_PRIORITY:
        if k in kinds:
            return k
    return "contact"
