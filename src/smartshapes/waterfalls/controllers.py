"""The controller network U (thesis 4.2.2.1): cardinal-spline controllers over shared control points.

A controller ``V_i`` is a cardinal spline through control points with a type ``alpha_i`` in
``{contact, free_fall, pool}``. Contacts and free falls are **oriented by the order of their
points** (the first is upstream); a free fall has exactly two points (top, bottom); a pool is a
closed contour on a flat plane at ``level``. Control points are shared by id: a controller that
starts where another ends makes a junction (the first *precedes* the second). A point used
inside a controller and at an end of another is a junction too: :meth:`ControllerNetwork.normalized`
cuts the first there. A contact or free-fall end that lies on or inside a pool contour (or is
one of its points) is **attached** to the pool.

Heights: a point stores an absolute ``z``, or an ``offset`` above the terrain (then
``z = terrain(x, y) + offset``). :meth:`ControllerNetwork.project_to_terrain` sets every point on the
terrain (plus its offset) and each pool's level to the mean projected height of its contour.

SCENE.json (``format: smartshapes.waterfalls.scene``, ``version: 1``)::

    {
      "format": "smartshapes.waterfalls.scene", "version": 1,
      "params": {"min_slope": 0.02, ...},              # optional, see WaterfallParams
      "points": {"p1": {"xy": [x, y], "z": 812.5},     # absolute height, or
                 "p2": {"xy": [x, y], "offset": 0.5}}, # height above the terrain (default 0)
      "controllers": [
        {"id": "c1", "type": "contact", "points": ["p1", "p2", "p3"], "flow": 2.0},
        {"id": "f1", "type": "free_fall", "points": ["p3", "p4"], "strength": 1.0},
        {"id": "lake", "type": "pool", "points": ["q1", "q2", "q3", "q4"], "level": 700.0}
      ]
    }

Coordinates are terrain coordinates in metres (see :mod:`smartshapes.waterfalls.grid`); ``flow``
(m^3/s) is the flow of an arc that leaves a source, ``strength`` its relative share where flows
split, ``level`` the pool's plane height (default: mean height of its contour points).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from smartshapes.errors import BadFile, BadInput
from smartshapes.waterfalls.params import WaterfallParams

if TYPE_CHECKING:
    from smartshapes.core.element import Element

__all__ = [
    "CONTROLLER_TYPES",
    "SCENE_FORMAT",
    "ControlPoint",
    "Controller",
    "ControllerNetwork",
    "cardinal_spline",
    "polygon_contains",
    "load_scene",
    "save_scene",
]

CONTROLLER_TYPES = ("contact", "free_fall", "pool")
SCENE_FORMAT = "smartshapes.waterfalls.scene"
SCENE_VERSION = 1


# ==========================================================================================
# Cardinal splines
# ==========================================================================================


def cardinal_spline(P: np.ndarray, samples_per_span: int = 8, *, tension: float = 0.0, closed: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Sample the cardinal spline through control points.

    Parameters
    ----------
    P : (n, d) float
        Control points (n >= 2; n >= 3 when ``closed``).
    samples_per_span : int
        Pieces per span; the control points are samples.
    tension : float
        ``c`` in ``[0, 1)``; tangents ``m_i = (1 - c)(P[i+1] - P[i-1]) / 2``, one-sided at open ends.
    closed : bool
        Wrap around (pool contours); the first point is not repeated at the end.

    Returns
    -------
    points : (m, d) float
        ``(n - 1) * samples_per_span + 1`` samples (``n * samples_per_span`` when closed).
    span : (m,) float
        Spline parameter of each sample: span index plus the fraction along it.
    """
    P = np.asarray(P, dtype=np.float64)
    n = P.shape[0]
    if n < (3 if closed else 2):
        raise BadInput(f"a {'closed' if closed else 'open'} spline needs at least {3 if closed else 2} points, got {n}")
    k = max(int(samples_per_span), 1)
    if closed:
        M = (1 - tension) * (np.roll(P, -1, axis=0) - np.roll(P, 1, axis=0)) / 2
        A, B = P, np.roll(P, -1, axis=0)
        MA, MB = M, np.roll(M, -1, axis=0)
    else:
        M = np.empty_like(P)
        M[1:-1] = (1 - tension) * (P[2:] - P[:-2]) / 2
        M[0] = (1 - tension) * (P[1] - P[0])
        M[-1] = (1 - tension) * (P[-1] - P[-2])
        A, B, MA, MB = P[:-1], P[1:], M[:-1], M[1:]
    t = np.arange(k) / k
    h00 = 2 * t**3 - 3 * t**2 + 1
    h10 = t**3 - 2 * t**2 + t
    h01 = -2 * t**3 + 3 * t**2
    h11 = t**3 - t**2
    pts = h00[None, :, None] * A[:, None] + h10[None, :, None] * MA[:, None] + h01[None, :, None] * B[:, None] + h11[None, :, None] * MB[:, None]
    pts = pts.reshape(-1, P.shape[1])
    span = (np.arange(A.shape[0])[:, None] + t[None, :]).ravel()
    if not closed:
        pts = np.vstack([pts, P[-1:]])
        span = np.append(span, float(n - 1))
    return pts, span


def polygon_contains(poly: np.ndarray, xy: np.ndarray, *, tol: float = 0.0) -> np.ndarray:
    """Points (m, 2) inside the closed polygon (n, 2) or within ``tol`` of its boundary: (m,) bool."""
    poly = np.asarray(poly, dtype=np.float64)
    xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))
    x, y = xy[:, 0:1], xy[:, 1:2]
    a = poly
    b = np.roll(poly, -1, axis=0)
    cond = (a[None, :, 1] > y) != (b[None, :, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xint = a[None, :, 0] + (y - a[None, :, 1]) * (b[None, :, 0] - a[None, :, 0]) / (b[None, :, 1] - a[None, :, 1])
    inside = (cond & (x < xint)).sum(axis=1) % 2 == 1
    if tol > 0:
        ab = b - a
        L2 = np.maximum((ab**2).sum(axis=1), 1e-300)
        t = np.clip(((xy[:, None, :] - a[None]) * ab[None]).sum(axis=2) / L2[None], 0, 1)
        proj = a[None] + t[..., None] * ab[None]
        d = np.sqrt(((xy[:, None, :] - proj) ** 2).sum(axis=2)).min(axis=1)
        inside |= d <= tol
    return inside


# ==========================================================================================
# Data
# ==========================================================================================


@dataclass
class ControlPoint:
    """A control point: horizontal position ``xy`` (metres), and ``z`` or an ``offset`` above the terrain."""

    id: str
    xy: np.ndarray
    z: float | None = None
    offset: float | None = None

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"xy": [float(self.xy[0]), float(self.xy[1])]}
        if self.z is not None:
            d["z"] = float(self.z)
        if self.offset is not None:
            d["offset"] = float(self.offset)
        return d


@dataclass
class Controller:
    """A controller: ``type`` in :data:`CONTROLLER_TYPES` and the ids of its points, upstream first.

    ``flow`` (m^3/s) sets the flow of an arc leaving a source; ``strength`` its relative share
    at a split (branch or pool); ``level`` the plane height of a pool.
    """

    id: str
    type: str
    points: tuple[str, ...]
    flow: float | None = None
    strength: float | None = None
    level: float | None = None

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"id": self.id, "type": self.type, "points": list(self.points)}
        for k in ("flow", "strength", "level"):
            v = getattr(self, k)
            if v is not None:
                d[k] = float(v)
        return d

    @property
    def is_arc(self) -> bool:
        """Contacts and free falls are arcs of the hydraulic graph; pools are nodes."""
        return self.type != "pool"


def _number(v: Any, where: str, *, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise BadInput(f"{where} must be a finite number, got {v!r}")
    if positive and v <= 0:
        raise BadInput(f"{where} must be positive, got {v!r}")
    return float(v)


class ControllerNetwork:
    """The controller network U: named control points and typed controllers referencing them.

    Parameters
    ----------
    points : iterable of ControlPoint
    controllers : iterable of Controller
        In creation order (the order decides which controller of a loop is removed).
    params : WaterfallParams, optional
    """

    def __init__(self, points: Iterable[ControlPoint] = (), controllers: Iterable[Controller] = (), params: WaterfallParams | None = None):
        self.points: dict[str, ControlPoint] = {}
        self.controllers: dict[str, Controller] = {}
        self.params = params if params is not None else WaterfallParams()
        for p in points:
            self.add_point(p.id, p.xy, z=p.z, offset=p.offset)
        for c in controllers:
            self.add_controller(c)

    # --- editing ----------------------------------------------------------------------------
    def copy(self) -> "ControllerNetwork":
        """Deep copy (points and controllers are copied; params are immutable)."""
        out = ControllerNetwork.__new__(ControllerNetwork)
        out.params = self.params
        out.points = {k: ControlPoint(p.id, p.xy.copy(), p.z, p.offset) for k, p in self.points.items()}
        out.controllers = {k: replace(c) for k, c in self.controllers.items()}
        return out

    def add_point(self, pid: str, xy: Any, *, z: float | None = None, offset: float | None = None) -> ControlPoint:
        """Add (or replace) a control point; returns it."""
        if not isinstance(pid, str) or not pid:
            raise BadInput(f"a control point id must be a non-empty string, got {pid!r}")
        try:
            a = np.asarray(xy, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise BadInput(f"point {pid!r}: xy must be two numbers, got {xy!r}") from None
        if a.size != 2 or not np.all(np.isfinite(a)):
            raise BadInput(f"point {pid!r}: xy must be two finite numbers, got {xy!r}")
        if z is not None:
            z = _number(z, f"point {pid!r}: z")
        if offset is not None:
            offset = _number(offset, f"point {pid!r}: offset")
        p = ControlPoint(pid, a.copy(), z, offset)
        self.points[pid] = p
        return p

    def new_point_id(self, prefix: str = "p") -> str:
        """An unused point id ``<prefix><n>``."""
        k = len(self.points) + 1
        while f"{prefix}{k}" in self.points:
            k += 1
        return f"{prefix}{k}"

    def new_controller_id(self, prefix: str = "c") -> str:
        """An unused controller id ``<prefix><n>``."""
        k = len(self.controllers) + 1
        while f"{prefix}{k}" in self.controllers:
            k += 1
        return f"{prefix}{k}"

    def add_controller(self, c: Controller) -> Controller:
        """Add a controller (validated against the known points)."""
        if not isinstance(c.id, str) or not c.id:
            raise BadInput(f"a controller id must be a non-empty string, got {c.id!r}")
        if c.id in self.controllers:
            raise BadInput(f"controller id {c.id!r} is used twice")
        if c.type not in CONTROLLER_TYPES:
            raise BadInput(f"controller {c.id!r}: type must be one of {', '.join(CONTROLLER_TYPES)}, got {c.type!r}")
        pts = tuple(c.points)
        for pid in pts:
            if pid not in self.points:
                known = ", ".join(sorted(self.points)[:12]) + (" ..." if len(self.points) > 12 else "")
                raise BadInput(f"controller {c.id!r} references unknown point {pid!r} (known points: {known or 'none'})")
        if c.type == "pool":
            if len(pts) < 3 or len(set(pts)) < 3:
                raise BadInput(f"pool {c.id!r} needs a contour of at least 3 distinct points, got {len(set(pts))}")
        elif c.type == "free_fall":
            if len(pts) != 2 or pts[0] == pts[1]:
                raise BadInput(f"free fall {c.id!r} needs exactly 2 distinct points (top, bottom), got {list(pts)}")
        else:
            if len(pts) < 2:
                raise BadInput(f"contact {c.id!r} needs at least 2 points, got {len(pts)}")
            if any(a == b for a, b in zip(pts, pts[1:])):
                raise BadInput(f"contact {c.id!r} repeats a point consecutively: {list(pts)}")
            if pts[0] == pts[-1]:
                raise BadInput(f"contact {c.id!r} is closed (starts and ends at {pts[0]!r}); water cannot flow in a loop")
        flow = None if c.flow is None else _number(c.flow, f"controller {c.id!r}: flow", positive=True)
        strength = None if c.strength is None else _number(c.strength, f"controller {c.id!r}: strength", positive=True)
        level = None if c.level is None else _number(c.level, f"pool {c.id!r}: level")
        c = Controller(c.id, c.type, pts, flow, strength, level)
        self.controllers[c.id] = c
        return c

    def remove_controller(self, cid: str) -> Controller:
        """Remove a controller (its points stay); returns it."""
        if cid not in self.controllers:
            raise BadInput(f"no controller {cid!r}")
        return self.controllers.pop(cid)

    def move_point(self, pid: str, xy: Any, *, z: float | None = None) -> None:
        """Move a point horizontally (and set its height when ``z`` is given)."""
        if pid not in self.points:
            raise BadInput(f"no control point {pid!r}")
        p = self.points[pid]
        self.add_point(pid, xy, z=p.z if z is None else z, offset=p.offset if z is None else None)

    def cut(self, cid: str, pid: str) -> tuple[str, str]:
        """Cut controller ``cid`` at its interior point ``pid`` into two controllers sharing it.

        The downstream half gets the id ``<cid>.2`` (or the next free suffix); returns both ids.
        """
        c = self.controllers.get(cid)
        if c is None:
            raise BadInput(f"no controller {cid!r}")
        if not c.is_arc:
            raise BadInput(f"pool {cid!r} cannot be cut; cut contacts and free falls")
        if pid not in c.points[1:-1]:
            raise BadInput(f"{pid!r} is not an interior point of {cid!r} (its points: {list(c.points)})")
        k = c.points.index(pid, 1)
        suffix = 2
        while f"{cid}.{suffix}" in self.controllers:
            suffix += 1
        new_id = f"{cid}.{suffix}"
        items = list(self.controllers.items())
        first = replace(c, points=c.points[: k + 1])
        second = Controller(new_id, c.type, c.points[k:], None, c.strength, None)
        out: dict[str, Controller] = {}
        for key, val in items:
            if key == cid:
                out[cid] = first
                out[new_id] = second
            else:
                out[key] = val
        self.controllers = out
        return cid, new_id

    def merge(self, a: str, b: str) -> str:
        """Merge controller ``b`` into ``a`` when ``a`` ends where ``b`` starts (same type); returns ``a``."""
        ca, cb = self.controllers.get(a), self.controllers.get(b)
        if ca is None or cb is None:
            raise BadInput(f"no controller {a if ca is None else b!r}")
        if ca.type != cb.type or not ca.is_arc:
            raise BadInput(f"only two contacts can be merged, got {ca.type} {a!r} and {cb.type} {b!r}")
        if ca.type != "contact":
            raise BadInput("free falls have exactly two points and cannot be merged")
        if ca.points[-1] != cb.points[0]:
            raise BadInput(f"{a!r} must end where {b!r} starts to merge them ({ca.points[-1]!r} != {cb.points[0]!r})")
        self.controllers[a] = replace(ca, points=ca.points + cb.points[1:])
        del self.controllers[b]
        return a

    # --- geometry ---------------------------------------------------------------------------
    def used_points(self) -> list[str]:
        """Ids of the points some controller uses, in first-use order."""
        seen: dict[str, None] = {}
        for c in self.controllers.values():
            for pid in c.points:
                seen.setdefault(pid, None)
        return list(seen)

    def resolve(self, terrain) -> dict[str, np.ndarray]:
        """xyz (3,) of every used point: ``z``, or terrain height + ``offset`` (default 0)."""
        ids = self.used_points()
        if not ids:
            return {}
        pts = [self.points[pid] for pid in ids]
        xy = np.array([p.xy for p in pts])
        rel = [i for i, p in enumerate(pts) if p.z is None]
        h = terrain.height(xy[rel]) if rel else np.zeros(0)
        z = np.array([p.z if p.z is not None else np.nan for p in pts], dtype=np.float64)
        if rel:
            z[rel] = h + np.array([pts[i].offset or 0.0 for i in rel])
        return {pid: np.array([xy[i, 0], xy[i, 1], z[i]]) for i, pid in enumerate(ids)}

    def pool_levels(self, xyz: dict[str, np.ndarray]) -> dict[str, float]:
        """Plane height of every pool: its ``level``, else the mean height of its contour points."""
        return {
            c.id: (float(c.level) if c.level is not None else float(np.mean([xyz[p][2] for p in c.points])))
            for c in self.controllers.values()
            if c.type == "pool"
        }

    def pool_contour(self, cid: str, xyz: dict[str, np.ndarray]) -> np.ndarray:
        """Closed cardinal-spline contour (m, 2) of a pool."""
        c = self.controllers[cid]
        P = np.array([xyz[p][:2] for p in c.points])
        pts, _ = cardinal_spline(P, self.params.samples_per_span, tension=self.params.tension, closed=True)
        return pts

    def attachments(self, xyz: dict[str, np.ndarray], *, tol: float = 1e-6) -> dict[str, str]:
        """Arc extremity point id -> pool id, for ends on/inside a pool contour or on its points."""
        pools = [c for c in self.controllers.values() if c.type == "pool"]
        if not pools:
            return {}
        contours = {c.id: self.pool_contour(c.id, xyz) for c in pools}
        boxes = {k: (Q[:, 0].min() - tol, Q[:, 0].max() + tol, Q[:, 1].min() - tol, Q[:, 1].max() + tol) for k, Q in contours.items()}
        members = {c.id: set(c.points) for c in pools}
        out: dict[str, str] = {}
        for c in self.controllers.values():
            if not c.is_arc:
                continue
            for pid in (c.points[0], c.points[-1]):
                if pid in out:
                    continue
                x, y = xyz[pid][0], xyz[pid][1]
                for pool in pools:
                    b = boxes[pool.id]
                    if pid in members[pool.id] or (
                        b[0] <= x <= b[1] and b[2] <= y <= b[3] and polygon_contains(contours[pool.id], xyz[pid][None, :2], tol=tol)[0]
                    ):
                        out[pid] = pool.id
                        break
        return out

    def project_to_terrain(self, terrain) -> "ControllerNetwork":
        """A copy with every point on the terrain plus its offset and pools at their contours' mean height."""
        net = self.copy()
        for pid, p in net.points.items():
            off = p.offset or 0.0
            h = float(terrain.height(p.xy[None])[0])
            if np.isfinite(h):
                net.points[pid] = ControlPoint(pid, p.xy.copy(), None, off if off else None)
        xyz = net.resolve(terrain)
        for cid, c in list(net.controllers.items()):
            if c.type == "pool":
                net.controllers[cid] = replace(c, level=float(np.mean([xyz[p][2] for p in c.points])))
        return net

    # --- normalisation and validation -------------------------------------------------------
    def normalized(self) -> tuple["ControllerNetwork", list[str]]:
        """A copy where every junction is at controller extremities (interior junction points cut).

        Returns the network and a list of notes (one per cut).
        """
        net = self.copy()
        notes = []
        changed = True
        while changed:
            changed = False
            ends: set[Any] = set()
            for c in net.controllers.values():
                if c.is_arc:
                    ends.update((c.points[0], c.points[-1]))
            for c in list(net.controllers.values()):
                if c.type != "contact":
                    continue
                for pid in c.points[1:-1]:
                    if pid in ends:
                        a, b = net.cut(c.id, pid)
                        notes.append(f"controller {c.id!r} was cut at {pid!r}, a junction with another controller ({b!r} is its downstream part)")
                        changed = True
                        break
                if changed:
                    break
        return net, notes

    def as_complex_object(self, terrain=None) -> "Element":
        """This network as a complex object of thesis 3.1: ``controller_network`` -> ``controller`` -> ``control_point``.

        With a terrain, points are resolved on it (``xyz``: the heights as written, before any
        correction) and every controller carries its sampled curve and the terrain under it, so
        the terrain checks apply. See :mod:`smartshapes.waterfalls.complex_object` for the
        hierarchy and :data:`~smartshapes.waterfalls.complex_object.NETWORK_CHECKS`.
        """
        from smartshapes.waterfalls.complex_object import network_object

        xyz = self.resolve(terrain) if terrain is not None else None
        return network_object(self.controllers.values(), self.points, self.params, terrain=terrain, xyz=xyz)

    def validate_on(self, terrain) -> None:
        """Raise BadInput if the network is empty or a controller lies off the terrain or over nodata.

        Checks every used control point, then the sampled curve of every controller, through the
        core coherency checks of :data:`~smartshapes.waterfalls.complex_object.TERRAIN_CHECKS`;
        the message is the first violation's.
        """
        from smartshapes.waterfalls.complex_object import NETWORK_CHECKS, TERRAIN_CHECKS, network_object

        root = network_object(self.controllers.values(), self.points, self.params, terrain=terrain)
        found = [v for v in NETWORK_CHECKS.violations(root) if v.check in TERRAIN_CHECKS]
        for name in TERRAIN_CHECKS[:2]:  # an empty scene, then points (first-use order) before curves
            first = next((v for v in found if v.check == name), None)
            if first is not None:
                raise BadInput(first.detail)
        if found:
            raise BadInput(found[0].detail)

    # --- serialisation ------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The SCENE.json content."""
        return {
            "format": SCENE_FORMAT,
            "version": SCENE_VERSION,
            "params": self.params.to_dict(),
            "points": {pid: p.to_dict() for pid, p in self.points.items()},
            "controllers": [c.to_dict() for c in self.controllers.values()],
        }

    @classmethod
    def from_dict(cls, d: Any, *, where: str = "scene") -> "ControllerNetwork":
        """Parse and validate SCENE.json content (errors name the field)."""
        if not isinstance(d, dict):
            raise BadInput(f"{where}: expected a JSON object with 'points' and 'controllers', got {type(d).__name__}")
        fmt = d.get("format", SCENE_FORMAT)
        if fmt != SCENE_FORMAT:
            raise BadInput(f"{where}: format is {fmt!r}, expected {SCENE_FORMAT!r}")
        ver = d.get("version", SCENE_VERSION)
        if ver != SCENE_VERSION:
            raise BadInput(f"{where}: version {ver!r} is not supported (this smartshapes reads version {SCENE_VERSION})")
        unknown = sorted(set(d) - {"format", "version", "params", "points", "controllers", "meta"})
        if unknown:
            raise BadInput(f"{where}: unknown key(s) {', '.join(unknown)} (expected format, version, params, points, controllers)")
        params = WaterfallParams.from_dict(d.get("params"), where=f"{where}: params")
        pts = d.get("points")
        if not isinstance(pts, dict):
            raise BadInput(f"{where}: 'points' must be an object mapping point ids to {{'xy': [x, y], 'z' or 'offset'}}")
        net = cls(params=params)
        for pid, pd in pts.items():
            if isinstance(pd, (list, tuple)):
                pd = {"xy": pd[:2], "z": pd[2]} if len(pd) == 3 else {"xy": pd}
            if not isinstance(pd, dict) or "xy" not in pd:
                raise BadInput(f"{where}: point {pid!r} must be {{'xy': [x, y]}} with optional 'z' or 'offset'")
            extra = sorted(set(pd) - {"xy", "z", "offset"})
            if extra:
                raise BadInput(f"{where}: point {pid!r} has unknown key(s) {', '.join(extra)} (xy, z, offset)")
            if pd.get("z") is not None and pd.get("offset") is not None:
                raise BadInput(f"{where}: point {pid!r} gives both 'z' and 'offset'; give one")
            net.add_point(str(pid), pd["xy"], z=pd.get("z"), offset=pd.get("offset"))
        ctrls = d.get("controllers")
        if not isinstance(ctrls, list):
            raise BadInput(f"{where}: 'controllers' must be a list of {{'id', 'type', 'points'}}")
        for i, cd in enumerate(ctrls):
            if not isinstance(cd, dict):
                raise BadInput(f"{where}: controllers[{i}] must be an object")
            extra = sorted(set(cd) - {"id", "type", "points", "flow", "strength", "level", "contour"})
            if extra:
                raise BadInput(f"{where}: controllers[{i}] has unknown key(s) {', '.join(extra)}")
            cid = cd.get("id", f"c{i + 1}")
            ids = cd.get("points", cd.get("contour"))
            if not isinstance(ids, list) or not all(isinstance(p, str) for p in ids):
                raise BadInput(
                    f"{where}: controller {cid!r} needs 'points': a list of point ids"
                    + (" (a pool without a contour)" if cd.get("type") == "pool" else "")
                )
            net.add_controller(Controller(str(cid), str(cd.get("type")), tuple(ids), cd.get("flow"), cd.get("strength"), cd.get("level")))
        return net


def load_scene(path: str | os.PathLike[str]) -> ControllerNetwork:
    """Read SCENE.json (errors start with the file name)."""
    from smartshapes.core.io import check_input_file, load_json
    from smartshapes.core.validate import guarded

    p = check_input_file(path, formats=(".json",), what="waterfall scene")
    d = load_json(p, format=SCENE_FORMAT)  # bounded parse + schema (smartshapes.core.schemas.SCENE)
    try:
        return guarded(p, "waterfall scene", lambda: ControllerNetwork.from_dict(d, where=str(p)), doc=d)
    except BadInput as e:
        msg = str(e)
        raise BadFile(
            p, msg[len(str(p)) + 2 :] if msg.startswith(str(p)) else msg, "see the SCENE.json schema in smartshapes.waterfalls.controllers"
        ) from None


def save_scene(net: ControllerNetwork, path: str | os.PathLike[str]) -> Path:
    """Write SCENE.json atomically."""
    from smartshapes.core.io import write_json_atomic

    return write_json_atomic(path, net.to_dict())


def _describe_scene(obj: dict, path: Path) -> dict[str, Any]:
    """``smartshapes info SCENE.json``: counts of points and controllers by type, and the scene as a
    complex object (element counts per type, violations of the checks that need no terrain)."""
    from smartshapes.core.coherency import summarize
    from smartshapes.waterfalls.complex_object import NETWORK_CHECKS

    net = ControllerNetwork.from_dict(obj, where=str(path))
    kinds = [c.type for c in net.controllers.values()]
    return {
        "kind": "waterfall scene",
        "points": len(net.points),
        "controllers": {t: kinds.count(t) for t in CONTROLLER_TYPES},
        "params_changed": {k: v for k, v in net.params.to_dict().items() if v != getattr(WaterfallParams, k)},
        "complex_object": summarize(net.as_complex_object(), NETWORK_CHECKS),
    }


def _describe_network(obj: dict, path: Path) -> dict[str, Any]:
    """``smartshapes info network.json`` (a build's waterfall network): counts, and the network as a
    complex object with the violations of its coherency checks (flow conservation, downhill, types)."""
    from collections import Counter

    from smartshapes.core.coherency import summarize
    from smartshapes.waterfalls.complex_object import NETWORK_CHECKS, network_object_from_json

    root = network_object_from_json(obj, where=str(path))
    segs = obj.get("segments", []) if isinstance(obj.get("segments"), list) else []
    return {
        "kind": "waterfall network",
        "nodes": dict(sorted(Counter(str(n.get("type")) for n in obj.get("nodes", [])).items())),
        "arcs": len(obj.get("arcs", [])),
        "segments": len(segs),
        "complex_object": summarize(root, NETWORK_CHECKS),
    }


NETWORK_FORMAT = "smartshapes.waterfalls.network"


def _register_describer() -> None:
    from smartshapes.core.io import JSON_DESCRIBERS

    JSON_DESCRIBERS.setdefault(SCENE_FORMAT, _describe_scene)
    JSON_DESCRIBERS.setdefault(NETWORK_FORMAT, _describe_network)


_register_describer()
