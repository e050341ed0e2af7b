"""A virtual world as a multi-level complex object (thesis 3.3.1.1): typed elements, graphs and maps.

The world is the top of the hierarchy; its children are *distributions* (one per element type),
each a set of elements with a position and optionally an orientation, a radius and a numeric
mark; *graphs* are typed polylines (roads, rivers); *maps* are raster fields over an extent
(elevation, humidity). The list of types is ordered from low to high (as the list of 3.3.1.1:
ground, island, mountain, ..., grass): synthesis runs in that order, and a type's correlation
functions look only at itself and at lower types.

Large worlds (10^5 elements) are stored as flat arrays, one row per element with an integer
type index, never as one Python object per element:

``xy (N, 2) float64``
    positions (world units);
``kind (N,) int32``
    index into :attr:`World.types`;
``angle (N,) float64``
    orientation in radians, counter-clockwise from +x, NaN when absent;
``radius (N,) float64``
    footprint radius, NaN when absent;
``mark (N,) float64``
    a numeric mark (e.g. a tree's diameter), NaN when absent;
``ids (N,) int64``
    stable element identities: an edit that keeps an element keeps its id, new elements get
    fresh ids (:attr:`World.next_id`), so the move tool can report how many kept theirs.

Worlds are values: every edit returns a new :class:`World` (the arrays are copied), which is
what the editor's undo history needs.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from smartshapes.core.heightmap import Heightmap
from smartshapes.errors import BadInput

__all__ = ["World", "Graph", "Extent", "as_extent", "check_world", "DEFAULT_TYPE"]

#: type given to CSV rows without a type column
DEFAULT_TYPE = "point"

Extent = tuple[float, float, float, float]


def as_extent(extent, what: str = "extent") -> Extent:
    """``(xmin, xmax, ymin, ymax)`` as floats with xmin < xmax and ymin < ymax, else BadInput."""
    try:
        e = tuple(float(v) for v in extent)
    except (TypeError, ValueError):
        raise BadInput(f"{what}: expected four numbers xmin,xmax,ymin,ymax, got {extent!r}") from None
    if len(e) != 4:
        raise BadInput(f"{what}: expected four numbers xmin,xmax,ymin,ymax, got {len(e)}")
    if not all(math.isfinite(v) for v in e):
        raise BadInput(f"{what}: values must be finite, got {list(e)}")
    if not (e[0] < e[1] and e[2] < e[3]):
        raise BadInput(f"{what}: need xmin < xmax and ymin < ymax, got {list(e)}")
    return e  # type: ignore[return-value]


@dataclass
class Graph:
    """A typed polyline of the world (a road, a river): vertices (m, 2), optionally closed.

    Parameters
    ----------
    type : str
        Its semantic type; graph correlation functions (GCF) measure the distance from elements
        to the nearest graph of a type.
    points : (m, 2) float array, m >= 2
    closed : bool
        Whether the last vertex connects back to the first.
    """

    type: str
    points: np.ndarray
    closed: bool = False

    def __post_init__(self) -> None:
        p = np.asarray(self.points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2 or len(p) < 2:
            raise BadInput(f"graph of type {self.type!r}: points must be an (m, 2) array with m >= 2, got shape {p.shape}")
        if not np.isfinite(p).all():
            raise BadInput(f"graph of type {self.type!r}: points must be finite")
        if not isinstance(self.type, str) or not self.type:
            raise BadInput(f"graph type must be a non-empty string, got {self.type!r}")
        self.points = p
        self.closed = bool(self.closed)

    def segments(self) -> np.ndarray:
        """(s, 2, 2) float array of the polyline's segments."""
        p = self.points
        if self.closed:
            p = np.vstack([p, p[:1]])
        return np.stack([p[:-1], p[1:]], axis=1)

    def copy(self) -> Graph:
        return Graph(self.type, self.points.copy(), self.closed)


def _column(values, n: int, name: str, dtype=np.float64) -> np.ndarray:
    if values is None:
        return np.full(n, np.nan, dtype=dtype)
    a = np.asarray(values, dtype=dtype).reshape(-1)
    if a.shape[0] != n:
        raise BadInput(f"world element column {name!r} has {a.shape[0]} values for {n} elements")
    return a.copy()


@dataclass(eq=False)
class World:
    """A 2D world: extent, ordered element types, typed elements (arrays), graphs and maps.

    Parameters
    ----------
    extent : (xmin, xmax, ymin, ymax)
        The world's rectangle, in world units.
    types : sequence of str
        Element types, ordered from low to high (the synthesis order of 3.3.1.1).
    xy : (N, 2) float array
    kind : (N,) int array
        Index of each element's type in ``types``.
    angle, radius, mark : (N,) float arrays or None
        Optional attributes (NaN where absent).
    ids : (N,) int array or None
        Stable identities (default 0..N-1).
    graphs : list of Graph
    maps : dict name -> Heightmap
        Raster maps (any scalar field) with their own extent; ``Heightmap`` conventions (row 0
        north, origin at the south-west corner).

    Examples
    --------
    >>> w = World((0, 1, 0, 1), ["house", "tree"], [[0.2, 0.3], [0.5, 0.5]], [0, 1])
    >>> w.count("tree"), w.points("house").tolist()
    (1, [[0.2, 0.3]])
    """

    extent: Extent
    types: list[str]
    xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    kind: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    angle: np.ndarray | None = None
    radius: np.ndarray | None = None
    mark: np.ndarray | None = None
    ids: np.ndarray | None = None
    graphs: list[Graph] = field(default_factory=list)
    maps: dict[str, Heightmap] = field(default_factory=dict)
    next_id: int | None = None

    def __post_init__(self) -> None:
        self.extent = as_extent(self.extent, "world extent")
        types = [str(t) for t in self.types]
        if any(not t for t in types):
            raise BadInput("world types must be non-empty names")
        if len(set(types)) != len(types):
            dup = sorted({t for t in types if types.count(t) > 1})
            raise BadInput(f"world types must be distinct, {dup} appear more than once")
        self.types = types
        xy = np.asarray(self.xy, dtype=np.float64)
        if xy.size == 0:
            xy = np.zeros((0, 2))
        if xy.ndim != 2 or xy.shape[1] != 2:
            raise BadInput(f"world positions must be an (N, 2) array, got shape {xy.shape}")
        if not np.isfinite(xy).all():
            bad = int(np.flatnonzero(~np.isfinite(xy).all(axis=1))[0])
            raise BadInput(f"world element {bad} has a non-finite position {xy[bad].tolist()}")
        n = len(xy)
        kind = np.asarray(self.kind).reshape(-1)
        if kind.size and kind.dtype.kind not in "iu":
            raise BadInput(f"world element types must be integer indices, got dtype {kind.dtype}")
        kind = kind.astype(np.int32)
        if kind.shape[0] != n:
            raise BadInput(f"world has {n} positions but {kind.shape[0]} type indices")
        if n and (kind.min() < 0 or kind.max() >= len(types)):
            raise BadInput(f"world type indices must be in 0..{len(types) - 1}, got {int(kind.min())}..{int(kind.max())}")
        self.xy = np.ascontiguousarray(xy.copy())
        self.kind = kind.copy()
        self.angle = _column(self.angle, n, "angle")
        self.radius = _column(self.radius, n, "radius")
        self.mark = _column(self.mark, n, "mark")
        if self.ids is None:
            ids = np.arange(n, dtype=np.int64)
        else:
            ids = np.asarray(self.ids).reshape(-1)
            if ids.size and ids.dtype.kind not in "iu":
                raise BadInput(f"world element ids must be integers, got dtype {ids.dtype}")
            ids = ids.astype(np.int64)
            if ids.shape[0] != n:
                raise BadInput(f"world has {n} elements but {ids.shape[0]} ids")
            if len(np.unique(ids)) != n:
                raise BadInput("world element ids must be distinct")
        self.ids = ids.copy()
        top = int(ids.max()) + 1 if n else 0
        self.next_id = max(top, int(self.next_id) if self.next_id is not None else 0)
        self.graphs = [g if isinstance(g, Graph) else Graph(**g) for g in self.graphs]
        for name, m in self.maps.items():
            if not isinstance(m, Heightmap):
                raise BadInput(f"world map {name!r} must be a Heightmap, got {type(m).__name__}")

    # --- sizes and lookups -------------------------------------------------------------------
    def __len__(self) -> int:
        return int(self.xy.shape[0])

    def __repr__(self) -> str:
        counts = ", ".join(f"{t}={c}" for t, c in self.counts().items())
        return f"World(extent={list(self.extent)}, {len(self)} elements: {counts or 'none'}; {len(self.graphs)} graphs, {len(self.maps)} maps)"

    @property
    def area(self) -> float:
        x0, x1, y0, y1 = self.extent
        return (x1 - x0) * (y1 - y0)

    def type_index(self, name: str) -> int:
        """Index of type ``name`` in :attr:`types` (BadInput listing the known types otherwise)."""
        try:
            return self.types.index(name)
        except ValueError:
            known = ", ".join(self.types) or "none"
            raise BadInput(f"unknown element type {name!r}; this world has: {known}") from None

    def mask(self, name: str) -> np.ndarray:
        """(N,) bool: the elements of type ``name``."""
        return self.kind == self.type_index(name)

    def points(self, name: str) -> np.ndarray:
        """(n, 2) positions of the elements of type ``name`` (a copy)."""
        return self.xy[self.mask(name)].copy()

    def count(self, name: str) -> int:
        return int(np.count_nonzero(self.mask(name)))

    def counts(self) -> dict[str, int]:
        """Number of elements of each type, in type order."""
        c = np.bincount(self.kind, minlength=len(self.types))
        return {t: int(c[i]) for i, t in enumerate(self.types)}

    def graph_types(self) -> list[str]:
        """Types of the graphs, in order of first appearance."""
        out: list[str] = []
        for g in self.graphs:
            if g.type not in out:
                out.append(g.type)
        return out

    def segments(self, graph_type: str | None = None) -> np.ndarray:
        """(s, 2, 2) segments of every graph (of one type)."""
        segs = [g.segments() for g in self.graphs if graph_type is None or g.type == graph_type]
        if graph_type is not None and not segs:
            known = ", ".join(self.graph_types()) or "none"
            raise BadInput(f"unknown graph type {graph_type!r}; this world has graphs of type: {known}")
        return np.concatenate(segs) if segs else np.zeros((0, 2, 2))

    def map(self, name: str) -> Heightmap:
        if name not in self.maps:
            known = ", ".join(self.maps) or "none"
            raise BadInput(f"unknown map {name!r}; this world has maps: {known}")
        return self.maps[name]

    # --- editing (every method returns a new World) ----------------------------------------------
    def copy(self) -> World:
        return World(
            self.extent,
            list(self.types),
            self.xy,
            self.kind,
            self.angle,
            self.radius,
            self.mark,
            self.ids,
            [g.copy() for g in self.graphs],
            dict(self.maps),
            self.next_id,
        )

    def __deepcopy__(self, memo) -> World:
        return self.copy()

    def subset(self, keep: np.ndarray) -> World:
        """The world with only the elements where ``keep`` (bool (N,) or indices) is true."""
        keep = np.asarray(keep)
        if keep.dtype == bool and keep.shape != (len(self),):
            raise BadInput(f"subset mask must have shape ({len(self)},), got {keep.shape}")
        # by construction: __post_init__ fills in every column
        assert self.angle is not None and self.radius is not None and self.mark is not None and self.ids is not None
        return World(
            self.extent,
            list(self.types),
            self.xy[keep],
            self.kind[keep],
            self.angle[keep],
            self.radius[keep],
            self.mark[keep],
            self.ids[keep],
            [g.copy() for g in self.graphs],
            dict(self.maps),
            self.next_id,
        )

    def with_types(self, types: Iterable[str]) -> World:
        """The world whose type list also holds ``types`` (new ones appended at the top, in order)."""
        new = list(self.types)
        for t in types:
            if t not in new:
                new.append(str(t))
        w = self.copy()
        w.types = new
        return w

    def reorder_types(self, order: Sequence[str]) -> World:
        """The same elements with the type list reordered (low to high); ``order`` must list every type."""
        order = [str(t) for t in order]
        if sorted(order) != sorted(self.types):
            missing = sorted(set(self.types) - set(order))
            extra = sorted(set(order) - set(self.types))
            raise BadInput(f"type order must list exactly this world's types; missing {missing}, unknown {extra}")
        remap = np.array([order.index(t) for t in self.types], dtype=np.int32)
        w = self.copy()
        w.types = order
        w.kind = remap[self.kind] if len(self) else w.kind
        return w

    def added(self, xy, kind, *, angle=None, radius=None, mark=None) -> World:
        """The world with new elements appended (fresh ids); ``kind`` an int or (n,) type indices."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        n = len(xy)
        kind = np.broadcast_to(np.asarray(kind, dtype=np.int32), (n,))
        assert self.next_id is not None  # by construction: __post_init__ sets it
        ids = np.arange(self.next_id, self.next_id + n, dtype=np.int64)
        w = World(
            self.extent,
            list(self.types),
            np.vstack([self.xy, xy]),
            np.concatenate([self.kind, kind]),
            np.concatenate([self.angle, _column(angle, n, "angle")]),
            np.concatenate([self.radius, _column(radius, n, "radius")]),
            np.concatenate([self.mark, _column(mark, n, "mark")]),
            np.concatenate([self.ids, ids]),
            [g.copy() for g in self.graphs],
            dict(self.maps),
            self.next_id + n,
        )
        return w

    def with_extent(self, extent) -> World:
        w = self.copy()
        w.extent = as_extent(extent, "world extent")
        return w

    # --- comparison ---------------------------------------------------------------------------
    def same_as(self, other: World) -> bool:
        """Exactly the same content (extent, types, element arrays, graphs, map arrays)."""
        if not isinstance(other, World):
            return False
        if tuple(self.extent) != tuple(other.extent) or self.types != other.types or len(self) != len(other):
            return False
        # by construction: __post_init__ fills in every column
        assert self.ids is not None and other.ids is not None
        assert self.angle is not None and self.radius is not None and self.mark is not None
        assert other.angle is not None and other.radius is not None and other.mark is not None
        for a, b in ((self.xy, other.xy), (self.kind, other.kind), (self.ids, other.ids)):
            if not np.array_equal(a, b):
                return False
        for a, b in ((self.angle, other.angle), (self.radius, other.radius), (self.mark, other.mark)):
            if not np.array_equal(a, b, equal_nan=True):
                return False
        if len(self.graphs) != len(other.graphs) or any(
            g.type != h.type or g.closed != h.closed or not np.array_equal(g.points, h.points) for g, h in zip(self.graphs, other.graphs)
        ):
            return False
        if sorted(self.maps) != sorted(other.maps):
            return False
        return all(np.array_equal(self.maps[k].z, other.maps[k].z, equal_nan=True) and self.maps[k].extent == other.maps[k].extent for k in self.maps)


def check_world(world) -> World:
    """``world`` itself when it is a :class:`World`, else BadInput (what every painting tool takes first)."""
    if not isinstance(world, World):
        raise BadInput(f"expected a World, got {type(world).__name__}")
    return world
